"""A table of bad inputs across every verb: each exits 2 with one line on stderr naming the bad key or value,
before any work, with no traceback and no hang (each case runs under a time limit)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import zipfile

import pytest

from leglab import cli

CARTPOLE_POLICY = os.path.join(os.path.dirname(cli.__file__), "training", "policies", "cartpole", "policy.zip")
BIPED_POLICY = os.path.join(os.path.dirname(cli.__file__), "training", "policies", "biped3", "policy.zip")
UNWRITABLE_DIR = "/proc/leglab-out"  # /proc refuses new entries, even to root


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    root = tmp_path_factory.mktemp("bad")
    bad_yaml = root / "bad.yaml"
    bad_yaml.write_text("walker: [1, 2\n  - oops: {\n")
    nan_yaml = root / "nan.yaml"
    nan_yaml.write_text("walker:\n  biped:\n    m3: .nan\n")
    unknown_yaml = root / "unknown.yaml"
    unknown_yaml.write_text("stepz: 3\n")
    garbage_zip = root / "garbage.zip"
    garbage_zip.write_bytes(b"not a zip at all" * 10)
    no_spaces_zip = root / "no_spaces.zip"
    with zipfile.ZipFile(no_spaces_zip, "w") as z:
        z.writestr("data", json.dumps({"policy_class": {"__module__": "stable_baselines3.sac.policies"}}))
    return {"bad_yaml": str(bad_yaml), "nan_yaml": str(nan_yaml), "unknown_yaml": str(unknown_yaml),
            "garbage_zip": str(garbage_zip), "no_spaces_zip": str(no_spaces_zip)}


# (argv, text the one error line must contain); {name} is filled from the files fixture
CASES = [
    # the command line itself
    (["list", "extra-arg"], "extra-arg"),
    (["list", "--bogus"], "--bogus"),
    (["nope"], "'nope'"),
    (["run"], "needs a diagram name"),
    (["run", "nope"], "'nope'"),
    (["train", "nope"], "'nope'"),
    (["eval", "nope"], "'nope'"),
    (["bench", "nope"], "'nope'"),
    # run biped3: NaN, inf, zero, negative, wrong type, unknown key, bad YAML, paths
    (["run", "biped3", "--set", "walker.biped.m3=nan"], "walker.biped.m3=nan"),
    (["run", "biped3", "--set", "walker.biped.m3=.inf"], "walker.biped.m3=inf"),
    (["run", "biped3", "--set", "walker.biped.m3=-1"], "walker.biped.m3=-1"),
    (["run", "biped3", "--set", "walker.biped.l1=0"], "walker.biped.l1=0"),
    (["run", "biped3", "--set", "walker=5"], "'walker' is a group of settings"),
    (["run", "biped3", "--set", "sim.integration_scheme=foo"], "sim.integration_scheme='foo'"),
    (["run", "biped3", "--set", "sim.accuracy=abc"], "sim.accuracy"),
    (["run", "biped3", "--set", "nope=1"], "unknown key 'nope'"),
    (["run", "biped3", "--set", "walker.biped.nope=1"], "unknown key 'nope' in walker.biped"),
    (["run", "biped3", "--set", "pd.k1p=[1"], "cannot parse value"),
    (["run", "biped3", "--set", "pd.k1p"], "expected key=value"),
    (["run", "biped3", "--set", "noise_sigma=[1, 2]"], "noise_sigma"),
    (["run", "biped3", "--set", "seed=-1"], "seed=-1"),
    (["run", "biped3", "--set", "control_period_sec=0"], "control_period_sec=0"),
    (["run", "biped3", "--set", "walker.initial_q=[0, 0]"], "walker.initial_q"),
    (["run", "biped3", "--steps", "0"], "--steps=0"),
    (["run", "biped3", "--steps", "x"], "--steps"),
    (["run", "biped3", "--push-step", "-1"], "--push-step=-1"),
    (["run", "biped3", "--push", "nan"], "--push=nan"),
    (["run", "biped3", "--push-duration", "-1"], "--push-duration=-1"),
    (["run", "biped3", "--record", UNWRITABLE_DIR + "/b.html"], "--record"),
    (["run", "biped3", "--record", "out.txt"], ".html"),
    (["run", "biped3", "--plots", UNWRITABLE_DIR], "--plots"),
    (["run", "biped3", "--config", "{bad_yaml}"], "not valid YAML"),
    (["run", "biped3", "--config", "{nan_yaml}"], "walker.biped.m3=nan"),
    (["run", "biped3", "--config", "{unknown_yaml}"], "stepz"),
    (["run", "biped3", "--config", "/nonexistent/c.yaml"], "no such file"),
    # run humanoid-walk
    (["run", "humanoid-walk", "--slope", "1"], "--slope"),
    (["run", "humanoid-walk", "--slope", "a,b"], "--slope"),
    (["run", "humanoid-walk", "--slope=nan,0"], "g1.slope_x_rad=nan"),
    (["run", "humanoid-walk", "--speed", "nan"], "planner.velocity_segments"),
    (["run", "humanoid-walk", "--forces", "maybe"], "maybe"),
    (["run", "humanoid-walk", "--seed", "-1"], "random_forces.seed=-1"),
    (["run", "humanoid-walk", "--push", "1,2"], "--push"),
    (["run", "humanoid-walk", "--push", "0,40,0", "--push-time", "-1"], "--push-time=-1"),
    (["run", "humanoid-walk", "--push", "0,40,0", "--push-duration", "nan"], "--push-duration=nan"),
    (["run", "humanoid-walk", "--duration", "0"], "--duration=0"),
    (["run", "humanoid-walk", "--record", UNWRITABLE_DIR + "/w.html"], "--record"),
    (["run", "humanoid-walk", "--scenario", "nope"], "--scenario 'nope'"),
    (["run", "humanoid-walk", "--set", "random_forces.probability_per_period=2"],
     "random_forces.probability_per_period=2"),
    (["run", "humanoid-walk", "--set", "random_forces.magnitude_max_N=inf"], "random_forces.magnitude_max_N=inf"),
    (["run", "humanoid-walk", "--set", "pushes=[{{start_sec: .nan}}]"], "pushes[0].start_sec=nan"),
    # run humanoid-push-study
    (["run", "humanoid-push-study"], "nothing to do"),
    (["run", "humanoid-push-study", "--pushes", "--push-step", "-1"], "--push-step=-1"),
    (["run", "humanoid-push-study", "--seeds", "-1"], "--seeds=-1"),
    (["run", "humanoid-push-study", "--pushes", "--max-force", "inf"], "--max-force=inf"),
    (["run", "humanoid-push-study", "--pushes", "--out", UNWRITABLE_DIR], "--out"),
    # run cartpole
    (["run", "cartpole", "--duration", "nan"], "env.episode_time_sec=nan"),
    (["run", "cartpole", "--seed", "-1"], "--seed=-1"),
    (["run", "cartpole", "--policy", "/nonexistent/p.zip"], "no such file"),
    (["run", "cartpole", "--policy", "{garbage_zip}"], "not an SB3 model zip"),
    (["run", "cartpole", "--policy", BIPED_POLICY], "trained for leglab/Biped3Link-v0"),
    (["run", "cartpole", "--set", "env.control_period_sec=0"], "env.control_period_sec=0"),
    (["run", "cartpole", "--set", "env.episode_time_sec=-1"], "env.episode_time_sec=-1"),
    # train cartpole
    (["train", "cartpole", "--steps", "0"], "train.total_steps=0"),
    (["train", "cartpole", "--seed", "-1"], "train.seed=-1"),
    (["train", "cartpole", "--envs", "0"], "train.envs=0"),
    (["train", "cartpole", "--algo", "a2c"], "a2c"),
    (["train", "cartpole", "--set", "train.batch_size=100000000"], "train.batch_size=100000000"),
    (["train", "cartpole", "--set", "train.learning_rate=nan"], "train.learning_rate=nan"),
    (["train", "cartpole", "--set", "train.gamma=.inf"], "train.gamma=inf"),
    (["train", "cartpole", "--set", "train.net_arch=[]"], "train.net_arch"),
    (["train", "cartpole", "--set", "train.normalize_rewards=true"], "train.normalize_rewards"),
    (["train", "cartpole", "--out", UNWRITABLE_DIR], "train.out"),
    (["train", "cartpole", "--resume", "--out", "/nonexistent/run"], "--resume"),
    (["train", "cartpole", "--config", "{bad_yaml}"], "not valid YAML"),
    # eval cartpole
    (["eval", "cartpole", "--episodes", "0"], "--episodes"),
    (["eval", "cartpole", "--seed", "-5"], "--seed=-5"),
    (["eval", "cartpole", "--policy", "{no_spaces_zip}"], "no observation/action spaces"),
    (["eval", "cartpole", "--policy", BIPED_POLICY], "not a policy of this task"),
    (["eval", "cartpole", "--record", UNWRITABLE_DIR + "/c.html"], "--record"),
    (["eval", "cartpole", "--set", "env.model.max_pole_angle_deg=nan"], "env.model.max_pole_angle_deg=nan"),
    # biped3 and humanoid-footstep tasks
    (["eval", "biped3", "--seed", "-1"], "--seed=-1"),
    (["eval", "biped3", "--policy", CARTPOLE_POLICY], "trained for leglab/CartPole-v0"),
    (["run", "biped3", "--policy", CARTPOLE_POLICY], "trained for leglab/CartPole-v0"),
    (["eval", "biped3", "--report", UNWRITABLE_DIR], "--report"),
    (["train", "biped3", "--set", "env.reset_noise=[1]"], "env.reset_noise"),
    (["train", "humanoid-footstep", "--approach", "4"], "--approach"),
    # the quadruped, one-leg and Ant tasks
    (["run", "go2-walk", "--set", "env.command_vx=nan"], "'env.command_vx' is a list"),
    (["run", "go2-walk", "--record", UNWRITABLE_DIR + "/g.html"], "--record"),
    (["train", "go2", "--set", "env.nope=1"], "unknown key 'nope' in env"),
    (["run", "g1-one-leg", "--seed", "-1"], "--seed=-1"),
    (["train", "g1-one-leg", "--set", "train.seed=-1"], "train.seed=-1"),
    (["eval", "ant", "--policy", CARTPOLE_POLICY], "trained for leglab/CartPole-v0"),
    (["eval", "g1-one-leg", "--controller", "both", "--policy", CARTPOLE_POLICY], "trained for leglab/CartPole-v0"),
    (["run", "humanoid-walk", "--set", "pushes=5"], "'pushes' is a list"),
    (["train", "humanoid-footstep", "--set", "env.xi=2"], "env.xi=2"),
    (["train", "humanoid-footstep", "--frame-stack", "0"], "env.frame_stack=0"),
    (["eval", "humanoid-footstep", "--conditions", "foo"], "'foo'"),
    (["eval", "humanoid-footstep", "--plan", "foo"], "'foo'"),
    (["eval", "humanoid-footstep", "--seed", "-1"], "--seed=-1"),
    (["eval", "humanoid-footstep", "--episodes", "0"], "--episodes"),
    (["eval", "humanoid-footstep", "--slope-range", "3"], "--slope-range"),
]


class _Hang(Exception):
    pass


def _alarm(signum, frame):
    raise _Hang()


@pytest.mark.parametrize("argv, needle", CASES, ids=[" ".join(a)[:60] for a, _ in CASES])
def test_bad_input_is_one_line_exit_2(argv, needle, files, capsys):
    argv = [a.format(**files) for a in argv]
    previous = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(60)
    try:
        rc = cli.main(argv)
    except SystemExit as e:  # argparse's own errors (one line, exit code 2)
        rc = e.code
    except _Hang:
        pytest.fail(f"leglab {' '.join(argv)} hung")
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
    captured = capsys.readouterr()
    lines = [line for line in captured.err.strip().splitlines() if not line.startswith("INFO:drake")]
    assert rc == 2, captured.err
    assert len(lines) == 1 and lines[0].startswith("leglab: error: "), captured.err
    assert needle in lines[0], lines[0]
    assert "Traceback" not in captured.err


def test_the_table_is_large_and_covers_every_verb():
    assert len(CASES) >= 60
    assert {a[0] for a, _ in CASES} == {"list", "run", "train", "eval", "bench", "nope"}


def test_negative_values_in_both_spellings(capsys):
    for argv in (["--slope", "-3,0"], ["--slope=-3,0"]):
        assert cli.main(["run", "humanoid-walk", *argv, "--print-config"]) == 0
        assert "slope_x_rad: -0.0523598775598298" in capsys.readouterr().out


def wait_for_cpu_seconds(pid: int, seconds: float, timeout_sec: float = 300.0) -> None:
    """Waits until process ``pid`` has used ``seconds`` of CPU time (user + system), at most ``timeout_sec`` of
    wall time: how far a child got, whatever else loads the machine (a fixed sleep was too short on a loaded one)."""
    tick = os.sysconf("SC_CLK_TCK")
    deadline = time.monotonic() + timeout_sec
    while time.monotonic() < deadline:
        try:
            with open(f"/proc/{pid}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except FileNotFoundError:  # it ended
            return
        if (int(fields[11]) + int(fields[12])) / tick >= seconds:
            return
        time.sleep(0.2)
    raise AssertionError(f"process {pid} used less than {seconds} s of CPU in {timeout_sec} s")


@pytest.mark.slow
@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="reads a child's CPU time from /proc")
def test_ctrl_c_exits_130_without_traceback(tmp_path):
    """SIGINT in the middle of a walk: exit code 130 (128 + SIGINT), one line, no traceback."""
    proc = subprocess.Popen([sys.executable, "-m", "leglab.cli", "run", "biped3", "--steps", "100000"],
                            stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True, cwd=tmp_path,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))  # not the runner's
    try:
        wait_for_cpu_seconds(proc.pid, 8.0)  # past the imports (about 5 s of CPU time with the set-up): walking
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "interrupted" in err


def test_ctrl_c_turned_into_another_error_still_exits_130(monkeypatch, capsys):
    """pybind11 reports a KeyboardInterrupt raised inside an argument conversion as a TypeError (seen in CI): an
    error after a Ctrl-C is the interruption; the same error without one is still raised."""

    def handler_interrupted_in_conversion(args):
        try:
            os.kill(os.getpid(), signal.SIGINT)
        except KeyboardInterrupt:
            raise TypeError("SetFromVector(): incompatible function arguments") from None

    def handler_with_bug(args):
        raise TypeError("a real bug")

    # Python's own SIGINT handler, as in a fresh `leglab` process: in a full-suite run a test before this one left
    # another, and the CLI leaves the signal to a handler it did not install
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        for handler, interrupted in ((handler_interrupted_in_conversion, True), (handler_with_bug, False)):
            monkeypatch.setattr(cli, "verb_parser",
                                lambda verb, name, rest, h=handler: (cli.argparse.ArgumentParser(), h))
            if interrupted:
                assert cli.main(["run", "biped3"]) == cli.EXIT_INTERRUPTED
                assert "leglab: interrupted" in capsys.readouterr().err
            else:
                with pytest.raises(TypeError, match="a real bug"):
                    cli.main(["run", "biped3"])
            assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # the CLI put it back
    finally:
        signal.signal(signal.SIGINT, previous)
