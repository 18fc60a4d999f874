"""Checkpoints are one atomic unit: interrupted writes leave the previous or the new checkpoint, whole; broken
files are refused with one line naming them; resume takes the run's saved config."""

from __future__ import annotations

import json
import multiprocessing
import os
import random
import shutil
import signal
import time

import numpy as np
import pytest

from leglab import cli
from leglab.errors import UsageError
from leglab.training import checkpoints, sb3_runner
from leglab.training.sb3_runner import TrainConfig

TRIALS = 24


def _sac_model():
    import gymnasium as gym
    import torch
    from stable_baselines3 import SAC

    torch.set_num_threads(1)
    return SAC("MlpPolicy", gym.make("Pendulum-v1"), buffer_size=20_000, learning_starts=0, seed=0, device="cpu",
               policy_kwargs=dict(net_arch=[32, 32]))


def _write_forever(out: str, ready) -> None:
    """Child process: adds transitions and checkpoints the model, over and over, until interrupted."""
    signal.signal(signal.SIGINT, signal.default_int_handler)  # Ctrl-C as in a shell, not the test runner's disposition
    model = _sac_model()
    config = TrainConfig(algo="sac", seed=0)
    rb = model.replay_buffer
    obs = np.zeros((1, 3), np.float32)
    step = 0
    while True:
        for _ in range(200):
            rb.add(obs + step, obs, np.zeros((1, 1), np.float32), np.zeros(1), np.zeros(1), [{}])
            step += 1
        model.num_timesteps = step
        sb3_runner.save_checkpoint(model, out, config, wall_s=0.0)
        ready.set()


def _check_whole(out: str) -> int:
    """The newest checkpoint verifies and its parts agree on the step count; returns it."""
    ckpt = checkpoints.latest(out)
    assert ckpt is not None
    from stable_baselines3 import SAC

    model = SAC.load(ckpt.file("model.zip"), device="cpu")
    model.load_replay_buffer(ckpt.file("replay_buffer.pkl"))
    assert model.num_timesteps == ckpt.timesteps == model.replay_buffer.size() == ckpt.meta["replay_buffer_transitions"]
    # the newest transition is the last one written before that checkpoint (not a mixture of two writes)
    assert model.replay_buffer.observations[ckpt.timesteps - 1, 0, 0] == ckpt.timesteps - 1
    return ckpt.timesteps


@pytest.mark.slow
def test_sigint_at_random_moments_never_leaves_a_mixture(tmp_path):
    # forkserver, not fork: the test process has threads (torch, earlier tests), and a child forked from it can
    # deadlock on a lock some thread held at the fork (one did, once in a few suite runs, with no traceback)
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(["numpy", "torch", "stable_baselines3", "leglab.training.sb3_runner"])
    rng = random.Random(0)
    survived = mid_write = 0
    for trial in range(TRIALS):
        out = str(tmp_path / f"run{trial}")
        ready = ctx.Event()
        child = ctx.Process(target=_write_forever, args=(out, ready))
        child.start()
        assert ready.wait(60), "the child wrote no checkpoint"
        time.sleep(rng.uniform(0.0, 0.6))  # lands inside a write most of the time: writing is all the child does
        os.kill(child.pid, signal.SIGINT)
        child.join(90)
        assert child.exitcode is not None
        mid_write += any(n.startswith(".") for n in os.listdir(checkpoints.folder(out)))
        before = _check_whole(out)
        survived += 1
        # a later writer (the resumed run) cleans up what the interrupted one left and keeps two checkpoints
        model = _sac_model()
        model.num_timesteps = before + 1
        for _ in range(before + 1):
            model.replay_buffer.add(*[np.zeros((1, 3), np.float32)] * 2, np.zeros((1, 1), np.float32),
                                    np.zeros(1), np.zeros(1), [{}])
        sb3_runner.save_checkpoint(model, out, TrainConfig(algo="sac"), wall_s=0.0)
        names = os.listdir(checkpoints.folder(out))
        assert not [n for n in names if n.startswith(".")] and len(names) == checkpoints.KEEP
    assert survived == TRIALS
    print(f"interrupted writes survived: {mid_write} of {mid_write} interrupted inside a write; "
          f"{survived}/{TRIALS} trials whole")
    assert mid_write >= TRIALS // 4  # the interrupts did land inside writes


def _two_checkpoints(out: str) -> list[str]:
    for step in (100, 200):
        checkpoints.save(out, step, {"model.zip": lambda p, s=step: open(p, "wb").write(b"PK" + bytes(s)),
                                     "replay_buffer.pkl": lambda p: open(p, "wb").write(b"\x80" * 64)},
                         {"algo": "sac"})
    return sorted(os.path.join(checkpoints.folder(out), n) for n in os.listdir(checkpoints.folder(out)))


def _truncate(path):
    with open(path, "r+b") as f:
        f.truncate(os.path.getsize(path) // 2)


def _garbage(path):
    with open(path, "wb") as f:
        f.write(b"garbage")


CORRUPTIONS = {
    "truncated zip": ("model.zip", _truncate),
    "garbage zip": ("model.zip", _garbage),
    "garbage replay buffer": ("replay_buffer.pkl", _garbage),
    "bad JSON": ("manifest.json", lambda p: open(p, "w").write("{not json")),
    "JSON without its algorithm": ("manifest.json",
                                   lambda p: open(p, "w").write(json.dumps({"timesteps": 200, "files": {}}))),
    "missing part": ("replay_buffer.pkl", os.unlink),
}


@pytest.mark.parametrize("what", list(CORRUPTIONS))
def test_a_broken_checkpoint_is_refused_naming_the_file_and_the_previous_one(tmp_path, what):
    out = str(tmp_path / "run")
    previous, newest = _two_checkpoints(out)
    name, corrupt = CORRUPTIONS[what]
    corrupt(os.path.join(newest, name))
    with pytest.raises(UsageError) as e:
        checkpoints.latest(out)
    message = str(e.value)
    assert len(message.splitlines()) == 1
    assert os.path.join(newest, name) in message or newest in message
    assert f"the previous checkpoint {previous!r} is intact" in message
    shutil.rmtree(newest)  # as the message says: then the previous one resumes
    assert checkpoints.latest(out).timesteps == 100


def test_no_previous_checkpoint_is_said(tmp_path):
    out = str(tmp_path / "run")
    checkpoints.save(out, 5, {"model.zip": lambda p: open(p, "wb").write(b"x")}, {"algo": "ppo"})
    _garbage(os.path.join(checkpoints.folder(out), "step_000000005", "model.zip"))
    with pytest.raises(UsageError, match="no intact earlier checkpoint is kept"):
        checkpoints.latest(out)


@pytest.mark.parametrize("keep", [0, 2])
def test_rotation_keeps_the_newest_or_all(tmp_path, keep):
    out = str(tmp_path / "run")
    for step in (10, 20, 30, 40):
        checkpoints.save(out, step, {"model.zip": lambda p: open(p, "wb").write(b"x")}, {"algo": "ppo"}, keep=keep)
    names = sorted(os.listdir(checkpoints.folder(out)))
    assert names == ([f"step_{s:09d}" for s in (10, 20, 30, 40)] if keep == 0 else ["step_000000030", "step_000000040"])
    assert checkpoints.latest(out).timesteps == 40


def _train(argv, capsys):
    try:
        rc = cli.main(argv)
    except SystemExit as e:
        rc = e.code
    return rc, capsys.readouterr().err


@pytest.mark.slow
def test_resume_takes_the_saved_config_and_refuses_conflicts_before_writing(tmp_path, capsys):
    out = str(tmp_path / "run")
    base = ["train", "cartpole", "--algo", "sac", "--out", out, "--no-progress", "--eval-every", "0",
            "--checkpoint-every", "100", "--set", "train.learning_starts=50", "--set", "train.buffer_size=1000"]
    assert _train(base + ["--steps", "200", "--set", "train.normalize_observations=true"], capsys)[0] == 0
    config_yaml = os.path.join(out, "config.yaml")
    saved = open(config_yaml).read()
    assert "normalize_observations: true" in saved
    # a resume that contradicts the saved config is refused, and nothing is written
    for conflict in (["--set", "train.normalize_observations=false"], ["--algo", "ppo"], ["--set", "train.gamma=0.5"]):
        rc, err = _train(base + ["--steps", "300", "--resume", *conflict], capsys)
        assert rc == 2 and "conflicts with the run's saved config" in err, err
        assert open(config_yaml).read() == saved
    # without repeating the override it resumes with it (VecNormalize statistics included)
    assert _train(base + ["--steps", "300", "--resume"], capsys)[0] == 0
    ckpt = checkpoints.latest(out)
    assert ckpt.timesteps >= 300 and ckpt.file("vecnormalize.pkl") is not None
    assert "normalize_observations: true" in open(config_yaml).read()
    # a broken newest checkpoint: one line naming the file, exit 2
    _garbage(ckpt.file("model.zip"))
    rc, err = _train(base + ["--steps", "400", "--resume"], capsys)
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "model.zip" in err and "previous checkpoint" in err


def test_html_replay_follows_the_umask(tmp_path):
    from leglab.diagrams.recording import make_meshcat
    from leglab.training.tasks.cartpole import make_env

    old = os.umask(0o022)
    try:
        env = make_env(meshcat=make_meshcat())
        env.reset(seed=0)
        env.start_recording()
        env.step(np.zeros(1))
        path = env.save_recording(str(tmp_path / "r.html"))
        assert os.stat(path).st_mode & 0o777 == 0o644
    finally:
        os.umask(old)


def test_run_config_path_finds_the_runs_config_for_a_checkpoint(tmp_path):
    run = tmp_path / "run"
    step = run / "checkpoints" / "step_000000100"
    step.mkdir(parents=True)
    (step / "model.zip").write_bytes(b"")
    (run / "final.zip").write_bytes(b"")
    assert checkpoints.run_config_path(str(step / "model.zip")) is None
    assert checkpoints.run_config_path(str(run / "final.zip")) is None
    (run / "config.yaml").write_text("train: {}\n")
    assert checkpoints.run_config_path(str(step / "model.zip")) == str(run / "config.yaml")
    assert checkpoints.run_config_path(str(run / "final.zip")) == str(run / "config.yaml")
    (step / "config.yaml").write_text("train: {}\n")  # one next to the file wins (a shipped policy folder)
    assert checkpoints.run_config_path(str(step / "model.zip")) == str(step / "config.yaml")
    other = tmp_path / "elsewhere" / "x"
    other.mkdir(parents=True)
    (tmp_path / "config.yaml").write_text("train: {}\n")  # two levels up, but not a checkpoints folder
    assert checkpoints.run_config_path(str(other / "model.zip")) is None
