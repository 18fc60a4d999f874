"""A vector env's worker that dies or hangs is reported in one line, never waited on forever
(``leglab.training.watched_vec_env``); SB3's close still stops the other workers."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from leglab.errors import WorkerFailure
from leglab.training.sb3_runner import make_vec_env
from leglab.training.watched_vec_env import describe_exit

ENV_ID = "leglab/CartPole-v0"
ZERO = np.zeros((2, 1), dtype=np.float32)


def _venv(timeout_sec: float = 600.0):
    venv = make_vec_env(ENV_ID, 2, seed=5, env_kwargs={"episode_time_sec": 1.0}, worker_timeout_sec=timeout_sec)
    venv.reset()
    venv.step(ZERO)
    return venv


def test_describe_exit():
    assert describe_exit(-signal.SIGSEGV) == "killed by SIGSEGV"
    assert describe_exit(1) == "exited with code 1"
    assert describe_exit(None) == "still running"


def test_a_worker_killed_by_a_segfault_is_named_and_the_others_are_closed():
    venv = _venv()
    dead, alive = venv.processes[1], venv.processes[0]
    os.kill(dead.pid, signal.SIGSEGV)
    dead.join(timeout=10.0)
    t0 = time.monotonic()
    with pytest.raises(WorkerFailure, match=rf"env worker 1 \(pid {dead.pid}\) killed by SIGSEGV"):
        venv.step(ZERO)
    assert time.monotonic() - t0 < 5.0
    venv.close()  # SB3's close: the dead pipe is spent, the live worker gets its close message and exits
    assert venv.closed and not alive.is_alive() and alive.exitcode == 0


def test_a_worker_that_dies_in_the_middle_of_a_step_is_named_and_close_does_not_wait_on_the_others():
    """The failure of a training run: the step was sent to every worker, one dies before answering; the answer of
    the live one was read (or not) and SB3's close must not wait for a second one."""
    venv = _venv()
    dead, alive = venv.processes[1], venv.processes[0]
    os.kill(dead.pid, signal.SIGSTOP)  # it gets the step, but does not answer ...
    venv.step_async(ZERO)
    os.kill(dead.pid, signal.SIGKILL)  # ... and dies
    with pytest.raises(WorkerFailure, match=r"env worker 1 .* killed by SIGKILL"):
        venv.step_wait()
    assert venv.waiting  # SB3 still waits for answers: close reads every pipe once more
    t0 = time.monotonic()
    venv.close()
    assert time.monotonic() - t0 < 10.0
    assert venv.closed and not alive.is_alive() and alive.exitcode == 0


def test_a_silent_worker_is_killed_after_the_timeout():
    venv = _venv(timeout_sec=1.0)
    hung = venv.processes[0]
    os.kill(hung.pid, signal.SIGSTOP)  # alive, but it never answers
    try:
        t0 = time.monotonic()
        with pytest.raises(WorkerFailure, match=r"env worker 0 .* sent nothing in 1 s and was killed"):
            venv.step(ZERO)
        assert 1.0 <= time.monotonic() - t0 < 10.0
        assert not hung.is_alive()
    finally:
        if hung.is_alive():
            os.kill(hung.pid, signal.SIGKILL)
        venv.close()
    assert not venv.processes[1].is_alive()


def _children(pid: int) -> list[int]:
    out = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as f:
                    ppid = int(f.read().rsplit(")", 1)[1].split()[1])
            except OSError:
                continue
            if ppid == pid:
                out.append(int(entry))
    return out


@pytest.mark.slow
def test_training_whose_worker_segfaults_exits_with_one_line_naming_the_checkpoint(tmp_path):
    """`leglab train` with 2 envs: a worker killed by SIGSEGV mid-run ends the command (exit 4) with one line that
    names the worker, the step and the checkpoint --resume continues from; no traceback, no hang."""
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "leglab.cli", "train", "cartpole", "--envs", "2", "--steps",
                             "10000000", "--out", str(out), "--no-progress", "--set", "train.checkpoint_every=200",
                             "--set", "train.eval_every=0"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    try:
        deadline = time.monotonic() + 240.0
        while not list((out / "checkpoints").glob("step_*")) and time.monotonic() < deadline:
            time.sleep(0.5)
        workers = [w for server in _children(proc.pid) for w in _children(server)]  # forkserver -> workers
        assert workers, "no env workers found"
        os.kill(workers[-1], signal.SIGSEGV)
        _, err = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == 4, err
    assert "Traceback" not in err
    line = err.strip().splitlines()[-1]
    assert line.startswith("leglab: failed: training stopped at step ") and "killed by SIGSEGV" in line, err
    assert f"--resume continues from {out}" in line, err
