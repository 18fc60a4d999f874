"""The push battery's bookkeeping: resuming an interrupted run, and the summary of its cells."""

from __future__ import annotations

import json

from leglab.examples import push_battery
from leglab.examples.humanoid_walk import load_scenario


def _fake_bisect(calls):
    def bisect(config, plan, t_push, angle, high, iterations):
        calls.append((config.mpc.footsteps, angle))
        return {"recovered_N": float(angle), "failed_N": None, "failure": None,
                "probes": [[0.5 * high, "plan_finished"]] * iterations}

    return bisect


def test_resume_takes_only_the_cells_run_with_the_same_settings(monkeypatch, tmp_path):
    calls: list = []
    monkeypatch.setattr(push_battery, "bisect", _fake_bisect(calls))
    base = load_scenario("straight")
    kwargs = dict(controllers=["fixed", "adaptive"], scenarios=["straight"], phases=["mid"], directions=(90, 270),
                  high=200.0, iterations=3, log=lambda m: None)
    partial = str(tmp_path / "push_battery.partial.json")
    first = push_battery.run_battery(base, partial=partial, **kwargs)
    assert len(calls) == 4
    with open(partial) as f:
        assert json.load(f) == first
    previous = json.loads(json.dumps(first))
    del previous["adaptive"]["straight"]["mid"]["270"]  # interrupted before this cell
    previous["fixed"]["straight"]["mid"]["90"]["probes"].pop()  # run with other settings: run again
    calls.clear()
    again = push_battery.run_battery(base, previous=previous, **kwargs)
    assert sorted(calls) == [("adaptive", 270), ("fixed", 90)]
    assert again == first
    calls.clear()
    push_battery.run_battery(base, previous=first, **dict(kwargs, high=100.0))  # another bound: nothing reused
    assert len(calls) == 4


def test_summary_names_each_controllers_goal_cells_and_weakest_cell():
    def cell(n):
        return {"recovered_N": n, "failed_N": n + 3.1, "failure": "mpc_failure", "probes": []}

    results = {"fixed": {"straight": {"mid": {"90": cell(25.0), "270": cell(21.9)}, "ds": {"90": cell(15.6)}}},
               "adaptive": {"straight": {"mid": {"90": cell(56.2), "270": cell(59.4)}, "ds": {"90": cell(37.5)}}}}
    lines = push_battery.summary_markdown(results)
    assert lines[2] == "| fixed | 21.9 | 15.6 (straight ds 90 deg) | 21.9 | 3 |"
    assert lines[3] == "| adaptive | 56.2 | 37.5 (straight ds 90 deg) | 56.2 | 3 |"
