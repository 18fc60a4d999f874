"""The `leglab` command: list, run NAME, train TASK, eval TASK, bench.

Bad input exits with code 2 and one line on stderr naming the bad value and what is allowed.
"""

from __future__ import annotations

import argparse
import importlib
import re
import signal
import sys
import threading
from types import ModuleType
from typing import Callable, Sequence

from leglab.bench import format_results
from leglab.config import ConfigPrinted, add_config_arguments
from leglab.errors import ResourceUnavailable, UsageError, WorkerFailure
from leglab.registry import BENCHES, RUNS, TASKS, Entry
from leglab.training import rllib_runner  # light: Ray itself is imported by --backend rllib only

VERBS = ("list", "run", "train", "eval", "bench", "sweep", "report")


def _module(kind: str, name: str, table: dict[str, Entry]) -> ModuleType:
    if name not in table:
        raise UsageError(f"unknown {kind} {name!r}; allowed: {', '.join(table)}")
    try:
        return importlib.import_module(table[name].module)
    except ModuleNotFoundError as e:
        if e.name and table[name].module.startswith(e.name):
            raise UsageError(f"{kind} {name!r} is not available in this build ({table[name].module} missing)") from None
        raise


EXIT_USAGE = 2
"""Exit code of bad input (one line on stderr names the bad value and what is allowed)."""
EXIT_UNAVAILABLE = 3
"""Exit code when a resource outside leglab did not come up (``errors.ResourceUnavailable``: one line on stderr)."""
EXIT_WORKER_FAILED = 4
"""Exit code when a vector env's worker process died or hung (``errors.WorkerFailure``: one line on stderr)."""
EXIT_INTERRUPTED = 130
"""Exit code after Ctrl-C (128 + SIGINT), as shells report it."""


def _fail(message: str) -> int:
    print(f"leglab: error: {' '.join(message.split())}", file=sys.stderr)
    return EXIT_USAGE


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        # A value that starts with '-' and a digit is a value, not an option: `--slope -3,0`.
        self._negative_number_matcher = re.compile(r"^-\.?\d")

    def error(self, message: str) -> None:  # one line, exit code 2
        self.exit(EXIT_USAGE, f"leglab: error: {message}\n")


def _list(argv: Sequence[str]) -> int:
    _Parser(prog="leglab list", description="Show the diagrams, tasks and benchmarks.").parse_args(argv)
    for title, table in (("diagrams (leglab run NAME)", RUNS), ("tasks (leglab train|eval TASK)", TASKS),
                         ("benchmarks (leglab bench [NAME ...])", BENCHES)):
        print(title)
        for name, entry in table.items():
            print(f"  {name:20s} {entry.summary}")
    return 0


def _bench(argv: Sequence[str]) -> int:
    parser = _Parser(prog="leglab bench", description="Measure speed; prints medians and ratios.")
    parser.add_argument("names", nargs="*", help=f"benchmarks to run (default all): {', '.join(BENCHES)}")
    parser.add_argument("--quick", action="store_true", help="fewer repetitions")
    args = parser.parse_args(argv)
    names = args.names or list(BENCHES)
    modules = [(n, _module("benchmark", n, BENCHES)) for n in names]
    for name, module in modules:
        print(f"== {name}: {BENCHES[name].summary}", flush=True)
        print(format_results(module.bench(quick=args.quick)), flush=True)
    return 0


def verb_parser(verb: str, name: str, rest: Sequence[str] = ()) -> tuple[argparse.ArgumentParser, Callable]:
    """The argument parser of ``leglab VERB NAME`` (run, train or eval) and the function that runs the parsed
    arguments. ``rest`` (the remaining command line) picks the training backend."""
    table = RUNS if verb == "run" else TASKS
    module = _module("diagram" if verb == "run" else "task", name, table)
    parser = _Parser(prog=f"leglab {verb} {name}", description=table[name].summary)
    add_config_arguments(parser)
    if verb == "run":
        module.add_run_arguments(parser)
        return parser, module.run
    if verb == "train":
        rllib_runner.add_backend_argument(parser)
        module.add_train_arguments(parser)
        if rllib_runner.backend_of(rest) == "rllib":
            rllib_runner.add_rllib_arguments(parser)
            return parser, lambda args: rllib_runner.train_task(module, args)
        return parser, module.train
    module.add_eval_arguments(parser)
    return parser, module.evaluate


class _InterruptWatch:
    """Remembers a Ctrl-C while a command runs.

    Python raises KeyboardInterrupt in whatever it is running when SIGINT arrives; inside a pybind11 argument
    conversion (a LeafSystem callback handing numpy an array, say) pybind reports that as a TypeError instead.
    Any error raised after a Ctrl-C is therefore the interruption, not a bug to print a traceback for.
    """

    def __init__(self) -> None:
        self.seen = threading.Event()
        self._previous = None

    def __enter__(self) -> "_InterruptWatch":
        main_thread = threading.current_thread() is threading.main_thread()
        if main_thread and signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            self._previous = signal.signal(signal.SIGINT, self._on_sigint)
        return self

    def _on_sigint(self, signum, frame) -> None:
        self.seen.set()
        raise KeyboardInterrupt

    def __exit__(self, *exc) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    with _InterruptWatch() as interrupt:
        return _dispatch(argv, interrupt)


def _dispatch(argv: list[str], interrupt: _InterruptWatch) -> int:
    try:
        if not argv or argv[0] in ("-h", "--help"):
            print(f"usage: leglab {{{','.join(VERBS)}}} ...\n  leglab list   shows what exists")
            return 0 if argv else 2
        verb, rest = argv[0], argv[1:]
        if verb not in VERBS:
            raise UsageError(f"unknown command {verb!r}; allowed: {', '.join(VERBS)}")
        if verb == "list":
            return _list(rest)
        if verb == "bench":
            return _bench(rest)
        if verb == "report":
            return int(importlib.import_module("leglab.examples.report").main(rest) or 0)
        if verb == "sweep":
            return int(importlib.import_module("leglab.examples.sweep").main(rest) or 0)
        table = RUNS if verb == "run" else TASKS
        kind = "diagram" if verb == "run" else "task"
        if not rest or rest[0].startswith("-"):
            raise UsageError(f"leglab {verb} needs a {kind} name; allowed: {', '.join(table)}")
        parser, handler = verb_parser(verb, rest[0], rest[1:])
        return int(handler(parser.parse_args(rest[1:])) or 0)
    except ConfigPrinted:
        return 0
    except UsageError as e:
        return _fail(str(e))
    except ResourceUnavailable as e:
        print(f"leglab: unavailable: {' '.join(str(e).split())}", file=sys.stderr)
        return EXIT_UNAVAILABLE
    except WorkerFailure as e:
        print(f"leglab: failed: {' '.join(str(e).split())}", file=sys.stderr)
        return EXIT_WORKER_FAILED
    except KeyboardInterrupt:
        print("leglab: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception:
        if not interrupt.seen.is_set():
            raise
        print("leglab: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
