"""`leglab report`: the README's generated tables are exactly the files it wrote; --quick leaves them alone."""

from __future__ import annotations

import hashlib
import os

import pytest

from leglab import cli
from leglab.examples import report


def test_every_section_has_readme_markers_and_the_readme_holds_its_file_verbatim():
    text = open(report.README).read()
    for name in report.SECTIONS:
        held = report.readme_section(text, name)
        assert held is not None, f"README.md lacks the markers of report section {name!r}"
        path = os.path.join(report.RESULTS_DIR, f"{name}.md")
        if os.path.isfile(path):  # a section not yet run in full shows nothing rather than a stale table
            assert held == open(path).read(), f"README's {name} table differs from {path}: re-run leglab report {name}"
            assert "Made by `leglab report" in held and "commit " in held and "QUICK" not in held
        else:
            assert held.strip() == "", f"README's {name} table was typed by hand"


def test_sync_replaces_only_between_the_markers(tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text("before\n<!-- report:x -->\nold\n<!-- /report:x -->\nafter\n")
    report.sync_readme("x", "new table\n", str(readme))
    assert readme.read_text() == "before\n<!-- report:x -->\nnew table\n<!-- /report:x -->\nafter\n"


def test_unknown_section_is_one_line(capsys):
    assert cli.main(["report", "nope"]) == 2
    assert "unknown report section 'nope'" in capsys.readouterr().err


@pytest.mark.slow
def test_quick_report_writes_stamped_tables_and_leaves_docs_and_readme(tmp_path, capsys):
    def digest(path):
        return hashlib.sha256(open(path, "rb").read()).hexdigest() if os.path.isfile(path) else None

    before = {p: digest(p) for p in [report.README] + [os.path.join(report.RESULTS_DIR, f"{n}.md")
                                                         for n in report.SECTIONS]}
    assert cli.main(["report", "--quick", "--out", str(tmp_path), "cartpole", "push-table"]) == 0
    for name in ("cartpole", "push-table"):
        text = (tmp_path / f"{name}.md").read_text()
        assert "\n| " in "\n" + text and "QUICK" in text and "commit " in text
    assert "| lateral +y |" in (tmp_path / "push-table.md").read_text()
    assert before == {p: digest(p) for p in before}


@pytest.mark.slow
def test_quick_report_of_every_experiment_section_parses_its_verbs_output(tmp_path):
    """Each table is built from what its verbs print or write: a quick run of every section (the benches and the
    biped's half-hour report aside, they have their own tests) yields a table with data rows."""
    names = ["footstep-agent", "go2", "go2-high-speed", "go2-course", "go2-falls", "ant-study", "strong-pushes",
             "push-battery", "one-leg"]
    assert cli.main(["report", "--quick", "--out", str(tmp_path), *names]) == 0
    for name in names:
        text = (tmp_path / f"{name}.md").read_text()
        rows = [line for line in text.splitlines() if line.startswith("| ") and not line.startswith("| ---")]
        assert len(rows) >= 2 or "No Ant study runs" in text, (name, text)
        assert "QUICK" in text and "Made by `leglab report " + name in text


def test_biped_table_is_read_from_the_report_files():
    """The shipped biped reports (written by `leglab eval biped3 --report`) parse into the side-by-side table."""
    from leglab.examples import report_sections
    from leglab.training.policies import shipped_policy_dir

    folder = shipped_policy_dir("biped3")
    reports = {label: report_sections.markdown_tables(open(os.path.join(folder, name)).read())
               for label, name in (("TD3 agent", "report_pd_td3.md"), ("DDPG agent", "report_ddpg.md"))}
    rows = {line.split(" | ")[0].strip("| "): line.split(" | ")[1:] for line in
            report_sections.biped3_table(reports).splitlines()[2:]}
    assert len(rows) == 6 and all(len(cells) == 3 for cells in rows.values())
    push = rows["largest hip push / pull (step 10, 0.2 s, 20 more steps)"]
    assert all(c.strip(" |").endswith(" N") and " / −" in c for c in push)


@pytest.mark.slow
def test_jobs_run_sections_in_worker_processes(tmp_path):
    """--jobs 2 (in a fresh interpreter: worker pools and forking test processes do not mix)."""
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-m", "leglab.cli", "report", "--quick", "--jobs", "2", "--out",
                           str(tmp_path), "cartpole", "ant-study"], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert "(2 processes)" in done.stdout
    for name in ("cartpole", "ant-study"):
        assert "Made by `leglab report " + name in (tmp_path / f"{name}.md").read_text()
