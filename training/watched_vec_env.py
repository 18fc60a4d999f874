"""Worker watch for SB3's SubprocVecEnv: a dead or silent worker is reported, instead of waited on forever.

A worker of ``SubprocVecEnv`` is a process of its own; when one dies (a segfault inside Drake) or stops answering,
the main process can block in ``Connection.recv`` with no end: a Go2 training run hung that way for hours after
one of its workers segfaulted. ``watch_workers`` replaces the main process's ends of the worker pipes: every read
polls its pipe and, between polls, checks that the worker is alive and has answered within ``timeout_sec``. Either
failure raises ``WorkerFailure`` with one line naming the worker, its pid and how it ended (a silent worker is
killed first). From then on that pipe is spent (sends to it are dropped, reads return None), and a read from any
other pipe only drains what its worker already sent and returns None: SB3's own ``close`` then still stops the other
workers, also when the failure came in the middle of a step (a live worker's answer may be read already or not).
"""

from __future__ import annotations

import signal
import time
from multiprocessing.connection import Connection

from leglab.errors import WorkerFailure

POLL_SEC = 0.5
"""How often a waiting read checks that its worker is alive, s."""
DRAIN_SEC = 2.0
"""After a failure: how long a read from a live worker waits for an answer still on its way, s."""


class _Watch:
    """What the pipes of one vector env share: whether one of its workers failed."""

    def __init__(self):
        self.failed = False


def describe_exit(exitcode: int | None) -> str:
    """'killed by SIGSEGV', 'exited with code 1' or 'still running' for a ``multiprocessing`` exit code."""
    if exitcode is None:
        return "still running"
    if exitcode < 0:
        try:
            return f"killed by {signal.Signals(-exitcode).name}"
        except ValueError:
            return f"killed by signal {-exitcode}"
    return f"exited with code {exitcode}"


class WatchedPipe:
    """The main process's end of one worker's pipe (see the module docstring)."""

    def __init__(self, conn: Connection, process, index: int, timeout_sec: float, watch: _Watch):
        self._conn, self._process, self._index, self._timeout = conn, process, index, float(timeout_sec)
        self._watch = watch
        self.failed = False
        """True once a failure of this worker was raised."""

    def _fail(self, how: str) -> WorkerFailure:
        self.failed = self._watch.failed = True
        return WorkerFailure(f"env worker {self._index} (pid {self._process.pid}) {how}")

    def _died(self) -> WorkerFailure:
        self._process.join(timeout=1.0)
        return self._fail(describe_exit(self._process.exitcode))

    def send(self, obj) -> None:
        if self.failed:
            return
        try:
            self._conn.send(obj)
        except (BrokenPipeError, ConnectionResetError, EOFError):
            raise self._died() from None

    def recv(self):
        if self.failed:
            return None
        if self._watch.failed:  # another worker failed: drain this one's answer, if any, for a clean close
            if self._conn.poll(DRAIN_SEC):
                try:
                    self._conn.recv()
                except (EOFError, ConnectionResetError):
                    pass
            return None
        deadline = time.monotonic() + self._timeout
        while not self._conn.poll(min(POLL_SEC, self._timeout)):
            if not self._process.is_alive():
                raise self._died()
            if time.monotonic() > deadline:
                self._process.kill()
                self._process.join(timeout=5.0)
                raise self._fail(f"sent nothing in {self._timeout:g} s and was killed (hung; "
                                 "train.worker_timeout_sec sets the limit)")
        try:
            return self._conn.recv()
        except (EOFError, ConnectionResetError):
            raise self._died() from None

    def poll(self, timeout: float = 0.0) -> bool:
        return True if self.failed else self._conn.poll(timeout)

    def close(self) -> None:
        self._conn.close()


def watch_workers(venv, timeout_sec: float) -> None:
    """Replaces the worker pipes of an SB3 ``SubprocVecEnv`` (after its construction) by ``WatchedPipe``s."""
    watch = _Watch()
    venv.remotes = [WatchedPipe(remote, process, i, timeout_sec, watch)
                    for i, (remote, process) in enumerate(zip(venv.remotes, venv.processes))]
