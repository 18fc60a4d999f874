"""CLI bad input: exit code 2 and one line on stderr naming the bad value, never a traceback."""

from __future__ import annotations

import subprocess
import sys

import pytest

from leglab import cli


def _run(argv, capsys):
    try:
        rc = cli.main(argv)
    except SystemExit as e:  # argparse errors exit through the parser
        rc = e.code
    captured = capsys.readouterr()
    return rc, captured.err


@pytest.mark.parametrize("argv, needle", [
    (["frobnicate"], "unknown command 'frobnicate'"),
    (["run", "nope"], "unknown diagram 'nope'"),
    (["train", "nope"], "unknown task 'nope'"),
    (["bench", "nope"], "unknown benchmark 'nope'"),
    (["train", "cartpole", "--set", "train.nope=1"], "unknown key 'nope'"),
    (["train", "cartpole", "--set", "env.model.bogus=1"], "unknown key 'bogus'"),
    (["train", "cartpole", "--set", "train.total_steps=abc"], "total_steps"),
    (["train", "cartpole", "--set", "train.envs=0"], "envs=0 is out of range"),
    (["train", "cartpole", "--set", "train.algo=a2c"], "algo='a2c' is not known"),
    (["eval", "cartpole", "--set", "env.model.max_pole_angle_deg=200"], "max_pole_angle_deg=200"),
    (["train", "cartpole", "--steps", "0"], "--steps"),
    (["train", "cartpole", "--algo", "a2c"], "--algo"),
    (["eval", "cartpole", "--episodes", "many"], "--episodes"),
    (["eval", "cartpole", "--config", "/nonexistent/x.yaml"], "no such file"),
    (["eval", "cartpole", "--policy", "/nonexistent/p.zip"], "no such file"),
    (["run", "cartpole", "--policy", "/nonexistent/p.zip"], "no such file"),
    (["run", "cartpole", "--duration", "-1"], "--duration -1: env.episode_time_sec"),
    (["train", "cartpole", "--resume", "--out", "/nonexistent/run"], "--resume: no run"),
])
def test_bad_input_exits_2_with_one_line(argv, needle, capsys):
    rc, err = _run(argv, capsys)
    assert rc == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and lines[0].startswith("leglab: error: "), err
    assert "Traceback" not in err


def test_bad_yaml_file_exits_2(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("train:\n  seed: [1, 2]\n")
    rc, err = _run(["eval", "cartpole", "--config", str(bad)], capsys)
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_not_a_policy_file_exits_2(tmp_path, capsys):
    junk = tmp_path / "junk.zip"
    junk.write_text("not a zip")
    rc, err = _run(["eval", "cartpole", "--policy", str(junk)], capsys)
    assert rc == 2 and "not an SB3 model zip" in err


def test_end_to_end_process_has_no_traceback():
    proc = subprocess.run([sys.executable, "-m", "leglab.cli", "train", "cartpole", "--set", "train.nope=1"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.strip().splitlines() == [proc.stderr.strip()]
