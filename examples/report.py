"""``leglab report [--quick] [NAME ...]``: re-runs the experiments behind the README's results tables.

Each section runs leglab's own verbs (the command is printed with its table), writes
``docs/results/<name>.md`` stamped with the commit and date, and copies it verbatim into the README between
``<!-- report:<name> -->`` and ``<!-- /report:<name> -->``: a figure there is never typed by hand, and
``tests/test_report.py`` checks that the README holds exactly those files. ``--quick`` runs a small version
of every section into ``--out`` (default out/report_quick) and leaves docs/ and the README alone; the test
suite runs it.

    leglab report                      # every section, in full (tens of minutes on 2 cores)
    leglab report cartpole push-table  # some sections
    leglab report --quick --out /tmp/r # the smoke test
    leglab report --jobs 2             # two sections at a time (a quiet 2-core machine: about half the time)
"""

from __future__ import annotations

import json
import multiprocessing
import os
import re
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from typing import Callable, Sequence

from leglab import cli
from leglab.bench import BenchResult
from leglab.config import int_at_least
from leglab.examples import report_sections as tables
from leglab.examples.report_sections import leglab
from leglab.errors import UsageError, check_output_dir
from leglab.provenance import stamp
from leglab.registry import BENCHES

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RESULTS_DIR = os.path.join(ROOT, "docs", "results")
README = os.path.join(ROOT, "README.md")


@dataclass(frozen=True)
class Section:
    """One results table: how to make it in full and quickly."""

    name: str
    """File name (docs/results/<name>.md) and README marker."""
    make: Callable[[bool, str], tuple[list[str], str]]
    """(quick, scratch folder) -> (the commands run, the markdown table)."""


def _command(argv: Sequence[str]) -> str:
    """The command as a user types it in the repository root (shipped files by their relative path)."""
    return "`leglab " + " ".join(a.replace(ROOT + os.sep, "") for a in argv) + "`"


def _cartpole(quick: bool, scratch: str) -> tuple[list[str], str]:
    episodes = "2" if quick else "20"
    rows, commands = [], []
    for extra, label in (([], "no pushes"), (["--pushes"], "±25 N on the pole once a second")):
        argv = ["eval", "cartpole", "--episodes", episodes, "--seed", "0", *extra]
        commands.append(argv)
        line = next(x for x in leglab(argv).splitlines() if x.startswith("episodes "))
        ret = re.search(r"return (\S+) ± (\S+)", line)
        succ = re.search(r"success (\d+)%", line)
        n = int(line.split()[1])
        rows.append(f"| {_command(argv)} | {label} | {float(ret.group(1)):.1f} ± {float(ret.group(2)):.1f} | "
                    f"{succ.group(1)} % ({round(int(succ.group(1)) * n / 100)}/{n}) |")
    table = ["| command | condition | return (mean ± std) | success |", "|---|---|---|---|", *rows]
    return commands, "\n".join(table)


def _push_table(quick: bool, scratch: str) -> tuple[list[str], str]:
    out = os.path.join(scratch, "push_study")
    argv = ["run", "humanoid-push-study", "--pushes", "--out", out]
    if quick:
        argv += ["--iterations", "1", "--max-force", "20", "--push-steps", "5"]
    leglab(argv)
    with open(os.path.join(out, "push_study.md")) as f:
        text = f.read().strip()
    return [argv], re.sub(r"^## .*\n\n", "", text)  # the README gives the heading


SEED_STUDY_CONTROLLERS = {"fixed": [], "adaptive": ["--set", "mpc.footsteps=adaptive"],
                          "adaptive+timing": ["--set", "mpc.footsteps=adaptive", "--set", "mpc.step_timing.enabled=true"]}
"""IS-MPC variants of the seed studies: the extra arguments of `leglab run humanoid-push-study`."""


def _seed_study_rows(quick: bool, scratch: str, controllers: Sequence[str]) -> tuple[list[list[str]], list, list]:
    """Runs the seed study of each scenario and controller (in 2 processes when there are several runs); (the
    commands, [(scenario, controller, rows of push_study.json)])."""
    scenarios = ("walk_on_spot",) if quick else ("straight", "walk_on_spot", "validation_route")
    runs = []
    for scenario in scenarios:
        for controller in controllers:
            suffix = "" if controller == "fixed" else "_" + controller.replace("+", "_")
            out = os.path.join(scratch, f"seed_study_{scenario}{suffix}")
            argv = ["run", "humanoid-push-study", "--seeds", "1" if quick else "20", "--scenario", scenario,
                    *SEED_STUDY_CONTROLLERS[controller], "--out", out]
            runs.append((scenario, controller, argv, out))
    commands = [argv for _, _, argv, _ in runs]
    if len(runs) > 1 and not quick:
        with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as pool:
            list(pool.map(leglab, commands))
    else:
        for argv in commands:
            leglab(argv)
    results = []
    for scenario, controller, _, out in runs:
        with open(os.path.join(out, "push_study.json")) as f:
            results.append((scenario, controller, json.load(f)["seed_study"]["rows"]))
    return commands, results


def _seed_study_cells(study: dict, quick: bool) -> list[str]:
    cells = []
    for r in study.values():
        fails = ", ".join(f"{v} {k}" for k, v in r["causes"].items() if k != "success")
        det = " (deterministic)" if r["runs"] == 1 and not quick else ""
        cells.append(f"{r['success']}/{r['runs']}{det}" + (f" ({fails})" if fails else ""))
    return cells


def _seed_study(quick: bool, scratch: str) -> tuple[list[list[str]], str]:
    commands, results = _seed_study_rows(quick, scratch, ["fixed"])
    rows = [f"| {scenario.replace('_', ' ')} | " + " | ".join(_seed_study_cells(study, quick)) + " |"
            for scenario, _, study in results]
    head = "| scenario | " + " | ".join(results[0][2]) + " |"
    return commands, "\n".join([head, "|---|" + "---|" * len(results[0][2]), *rows])


def _seed_study_adaptive(quick: bool, scratch: str) -> tuple[list[list[str]], str]:
    """The seed study with adaptive footsteps, and with step timing too (issue #12: each stays at 20/20)."""
    commands, results = _seed_study_rows(quick, scratch, ["adaptive", "adaptive+timing"])
    rows = [f"| {scenario.replace('_', ' ')} | {controller} | " + " | ".join(_seed_study_cells(study, quick)) + " |"
            for scenario, controller, study in results]
    head = "| scenario | IS-MPC | " + " | ".join(results[0][2]) + " |"
    return commands, "\n".join([head, "|---|---|" + "---|" * len(results[0][2]), *rows])


def _bench_table(name: str) -> Callable[[bool, str], tuple[list[str], str]]:
    def make(quick: bool, scratch: str) -> tuple[list[str], str]:
        module = cli._module("benchmark", name, BENCHES)
        results: list[BenchResult] = module.bench(quick=quick)
        lines = ["| benchmark | median | p95 | ratio | note |", "|---|---|---|---|---|"]
        for r in results:
            p95 = f"{r.p95:.4g}" if r.p95 is not None else ""
            ratio = f"{r.ratio:.2f}x" if r.ratio is not None else ""
            note = (f"vs {r.baseline}; " if r.baseline else "") + r.note
            lines.append(f"| {r.name} | {r.value:.4g} {r.unit} | {p95} | {ratio} | {note.rstrip('; ')} |")
        return [["bench", name] + (["--quick"] if quick else [])], "\n".join(lines)
    return make


SECTIONS = {s.name: s for s in (
    Section("cartpole", _cartpole),
    Section("bench-adapter", _bench_table("adapter")),
    Section("bench-walking", _bench_table("walking")),
    Section("push-table", _push_table),
    Section("seed-study", _seed_study),
    Section("seed-study-adaptive", _seed_study_adaptive),
    Section("biped3", tables.biped3),
    Section("footstep-agent", tables.footstep_agent),
    Section("bench-footstep", _bench_table("footstep")),
    Section("go2", tables.go2),
    Section("go2-high-speed", tables.go2_high_speed),
    Section("bench-go2", _bench_table("go2")),
    Section("go2-course", tables.go2_course),
    Section("go2-falls", tables.go2_falls),
    Section("bench-ray", _bench_table("ray")),
    Section("bench-sb3", _bench_table("sb3")),
    Section("push-battery", tables.push_battery),
    Section("strong-pushes", tables.strong_pushes),
    Section("ant-study", tables.ant_study),
    Section("one-leg", tables.one_leg),
)}


def render(section: Section, quick: bool, scratch: str, made_at: str) -> str:
    """The markdown file of one section: the table, then the commands that made it and ``made_at`` (the commit
    and date when the report started: the code this process runs)."""
    t0 = time.perf_counter()
    commands, table = section.make(quick, scratch)
    made = ", ".join(_command(c) for c in commands)
    return (f"{table}\n\n<sub>Made by `leglab report {section.name}` ({made}; {time.perf_counter() - t0:.0f} s), "
            f"{made_at}{', QUICK (not the real figures)' if quick else ''}.</sub>\n")


def markers(name: str) -> tuple[str, str]:
    return f"<!-- report:{name} -->", f"<!-- /report:{name} -->"


def readme_section(text: str, name: str) -> str | None:
    """What the README holds between a section's markers (None without them)."""
    begin, end = markers(name)
    if begin not in text or end not in text:
        return None
    return text.split(begin, 1)[1].split(end, 1)[0].strip("\n") + "\n"


def sync_readme(name: str, body: str, path: str = README) -> None:
    """Replaces the README text between the section's markers by ``body`` (the markers must exist)."""
    with open(path) as f:
        text = f.read()
    begin, end = markers(name)
    if readme_section(text, name) is None:
        raise UsageError(f"report: README.md has no {begin} ... {end} markers for section {name!r}")
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    with open(path, "w") as f:
        f.write(f"{head}{begin}\n{body}{end}{tail}")


def _render_by_name(name: str, quick: bool, scratch: str, made_at: str) -> tuple[str, str]:
    """(name, markdown) of one section: the work of a ``--jobs`` worker process."""
    return name, render(SECTIONS[name], quick, scratch, made_at)


def main(argv: Sequence[str]) -> int:
    parser = cli._Parser(prog="leglab report", description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", help=f"sections (default all): {', '.join(SECTIONS)}")
    parser.add_argument("--quick", action="store_true", help="small runs into --out; docs/ and README untouched")
    parser.add_argument("--out", help="folder of a --quick report (default out/report_quick) and of the runs' own "
                                       "outputs (default out/report)")
    parser.add_argument("--jobs", type=int_at_least(1), default=1,
                        help="sections run in this many worker processes at once (default 1); the files and the "
                             "README are written by this process as each section finishes")
    args = parser.parse_args(argv)
    args.out = args.out or os.path.join("out", "report_quick" if args.quick else "report")
    made_at = stamp()
    for name in args.names:
        if name not in SECTIONS:
            raise UsageError(f"unknown report section {name!r}; allowed: {', '.join(SECTIONS)}")
    folder = check_output_dir("--out", args.out) if args.quick else check_output_dir("docs/results", RESULTS_DIR)
    scratch = check_output_dir("--out", os.path.join(args.out, "scratch"))
    names = args.names or list(SECTIONS)

    def write(name: str, body: str) -> None:
        path = os.path.join(folder, f"{name}.md")
        with open(path, "w") as f:
            f.write(body)
        if not args.quick:
            sync_readme(name, body)
        print(body, flush=True)
        print(f"wrote {path}{'' if args.quick else ' and README.md'}", flush=True)

    if args.jobs == 1:
        for name in names:
            print(f"== report {name}", flush=True)
            write(*_render_by_name(name, args.quick, scratch, made_at))
        return 0
    print(f"== report {', '.join(names)} ({args.jobs} processes)", flush=True)
    with ProcessPoolExecutor(args.jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = [pool.submit(_render_by_name, name, args.quick, scratch, made_at) for name in names]
        for future in as_completed(futures):
            write(*future.result())
    return 0
