"""The Ant study (examples/ant_study.py): grid files, run names, the report on whatever runs exist."""

from __future__ import annotations

import json
import os
import re

import numpy as np
import pytest

from leglab.errors import UsageError
from leglab.examples import ant_study
from leglab.examples.ant_study import FULL_GRID, AntStudyConfig, PAPER, REDUCED_GRID, Run, load_grid, run_sets


def test_grid_files():
    full = load_grid(FULL_GRID)
    assert len(full) == 3 * 7 * 2 * 5 and {r.steps for r in full} == {3_000_000}
    reduced = load_grid(REDUCED_GRID)
    names = [r.name for r in reduced]
    assert names[:3] == ["ppo_v2_dr0_s0", "ppo_v6_dr0_s0", "sac_v2_dr0_s0"]  # the decisive cells first
    assert {"td3_v2_dr0_s0", "sac_v6_dr0_s0", "ppo_v0_dr0_s0", "sac_v2_dr1_s0"} <= set(names)
    assert len(names) == len(set(names))


def test_run_sets_are_the_train_command():
    sets = run_sets(Run("sac", "v4", True, 2, 1000), "runs/x")
    assert sets == ["train.algo=sac", "env.sensors=v4", "env.randomize=true", "train.seed=2", "train.total_steps=1000",
                    "train.out=runs/x"]


def test_bad_grid_is_a_usage_error(tmp_path):
    path = tmp_path / "g.yaml"
    path.write_text("blocks:\n  - {algos: [a2c]}\n")
    with pytest.raises(UsageError, match="a2c"):
        load_grid(str(path))
    path.write_text("blocks:\n  - {sensor: [v1]}\n")
    with pytest.raises(UsageError, match="unknown key"):
        load_grid(str(path))
    with pytest.raises(UsageError, match="no such file"):
        load_grid(str(tmp_path / "missing.yaml"))


def _fake_run(runs, name, vx, curve_steps, curve=lambda s: 100 + s / 1000):
    folder = runs / name
    folder.mkdir(parents=True)
    algo, sensors, dr, seed = name.split("_")
    metrics = dict(vx=vx, vx_var=0.01, vy=0.0, vy_var=0.001, quaternion_rmsd=0.03, **{"return": 700.0}, length=1000.0,
                   episodes=3, flips=0, algo=algo, sensors=sensors, randomize=dr == "dr1", seed=int(seed[1:]),
                   timesteps=curve_steps[-1])
    (folder / "metrics.json").write_text(json.dumps(metrics))
    (folder / "final.zip").write_text("not read by the report when metrics.json exists")
    lines = ["env_steps,return,length,reason,mean_vx"] + [f"{s},{curve(s):.1f},1000,time_limit,0.1"
                                                         for s in curve_steps]
    (folder / "episodes.csv").write_text("\n".join(lines) + "\n")


def test_report_on_existing_runs(tmp_path):
    runs = tmp_path / "runs"
    steps = list(range(1000, 21000, 1000))
    _fake_run(runs, "ppo_v2_dr0_s0", 0.45, steps)
    _fake_run(runs, "ppo_v2_dr0_s1", 0.35, steps)
    _fake_run(runs, "ppo_v6_dr0_s0", 0.02, steps)
    args = AntStudyConfig(runs=str(runs), report=str(tmp_path / "report"), episodes=1, seed=0)
    assert ant_study.evaluate(args) == 0
    text = (tmp_path / "report" / "report.md").read_text()
    assert "Table 4: PPO" in text and "Table 9: SAC with domain randomization" in text
    # Ours (mean of two repeats) beside the paper's Table 4 value.
    assert f"0.40000 / {PAPER[('ppo', False)]['v2'][0]:.5f}" in text
    assert "| v2 | 2, 20k |" in text
    assert "PPO v6: does not walk" in text
    assert os.path.isfile(tmp_path / "report" / "curves_ppo_dr0.png")


def test_imu_claim_verdict(tmp_path):
    """Claim 2 (only SAC walks with IMU inputs) gets a verdict once every algorithm has a v5/v6 run."""
    def claim_two(cells):
        runs = tmp_path / f"runs{len(list(tmp_path.iterdir()))}"
        for name, vx in cells.items():
            _fake_run(runs, name, vx, [1000, 2000])
        args = AntStudyConfig(runs=str(runs), report=str(runs / "report"), episodes=1, seed=0)
        assert ant_study.evaluate(args) == 0
        text = (runs / "report" / "report.md").read_text()
        return next(line for line in text.splitlines() if line.startswith("2. "))

    line = claim_two({"sac_v6_dr0_s0": 0.45, "ppo_v6_dr0_s0": 0.02})
    assert "No v5/v6 runs of TD3" in line and "the claim holds" not in line
    assert "the claim holds" in claim_two({"sac_v6_dr0_s0": 0.45, "ppo_v6_dr0_s0": 0.02, "td3_v6_dr0_s0": 0.1})
    assert "not supported: SAC does not walk" in claim_two({"sac_v6_dr0_s0": 0.01, "ppo_v6_dr0_s0": 0.02,
                                                           "td3_v6_dr0_s0": 0.1})
    assert "does not hold" in claim_two({"sac_v6_dr0_s0": 0.45, "ppo_v6_dr0_s0": 0.4, "td3_v6_dr0_s0": 0.1})


def test_steps_to_reach():
    steps, values = np.array([10, 20, 30, 40]), np.array([1.0, 3.0, 2.0, 5.0])
    assert ant_study.steps_to_reach(steps, values, 2.5) == 20
    assert ant_study.steps_to_reach(steps, values, 5.0) == 40
    assert ant_study.steps_to_reach(steps, values, 6.0) is None


def test_convergence_claims_from_the_learning_curves(tmp_path):
    """Claim 4 (TD3 slowest) and claim 5 (DR slows learning) are measured on the training curves: env steps until
    the running-mean return covers 90 % of its own rise (claim 4), or reaches 90 % of the lowest best among the
    compared runs (claim 5)."""
    runs = tmp_path / "runs"
    steps = list(range(1000, 101000, 1000))
    _fake_run(runs, "sac_v2_dr0_s0", 0.45, steps, lambda s: min(s / 100, 500.0))  # reaches 500 at 50 k
    _fake_run(runs, "td3_v2_dr0_s0", 0.45, steps, lambda s: min(s / 200, 500.0))  # at 100 k
    _fake_run(runs, "ppo_v2_dr0_s0", 0.45, steps, lambda s: min(s / 100, 500.0))
    _fake_run(runs, "ppo_v2_dr1_s0", 0.40, steps, lambda s: min(max(s - 30_000, 0) / 100, 400.0))  # 30 k later
    rows = [dict(algo=n.split("_")[0], sensors="v2", randomize=n.endswith("dr1_s0"), folder=str(runs / n))
            for n in ("sac_v2_dr0_s0", "td3_v2_dr0_s0", "ppo_v2_dr0_s0", "ppo_v2_dr1_s0")]
    level, per = ant_study.convergence(rows, [("sac", False, "v2"), ("td3", False, "v2")])
    td3_best = np.mean([min(s / 200, 500.0) for s in steps[-20:]])  # its last 20 episodes: its best running mean
    assert level == pytest.approx(0.9 * td3_best)
    assert per[("sac", False, "v2")]["steps"] < per[("td3", False, "v2")]["steps"]
    sac, td3 = ant_study.plateau(rows, ("sac", False, "v2")), ant_study.plateau(rows, ("td3", False, "v2"))
    assert sac["steps"] < td3["steps"] and sac["best"] == pytest.approx(500.0)
    # a run that only falls has its best at its start: it converged at once
    _fake_run(runs, "td3_v6_dr0_s0", 0.0, steps, lambda s: -s / 1000)
    row = dict(algo="td3", sensors="v6", randomize=False, folder=str(runs / "td3_v6_dr0_s0"))
    assert ant_study.plateau([row], ("td3", False, "v6"))["steps"] == steps[19]
    level, per = ant_study.convergence(rows, [("ppo", False, "v2"), ("ppo", True, "v2")])
    assert level == pytest.approx(0.9 * 400.0)
    delay = per[("ppo", True, "v2")]["steps"] - per[("ppo", False, "v2")]["steps"]
    assert delay == pytest.approx(30_000, abs=1000)
    args = AntStudyConfig(runs=str(runs), report=str(tmp_path / "report"), episodes=1, seed=0)
    assert ant_study.evaluate(args) == 0
    text = (tmp_path / "report" / "report.md").read_text()
    assert "slowest TD3: the claim holds" in text
    assert re.search(r"\(DR slower by (29|30|31) k\)", text)


def test_report_without_runs_folder_is_a_usage_error(tmp_path):
    args = AntStudyConfig(runs=str(tmp_path / "none"), report=str(tmp_path / "r"), episodes=1, seed=0)
    with pytest.raises(UsageError, match="no such folder"):
        ant_study.evaluate(args)


@pytest.mark.slow
def test_train_one_tiny_run_and_report_it(tmp_path):
    """End to end: a short SAC run of the study (100-step episodes), its metrics and the report."""
    runs = tmp_path / "runs"
    run = Run("sac", "v1", False, 0, 300)
    kw = dict(eval_episodes=1, env_changes={"episode_steps": 100},
              train_changes={"train_freq": 100, "gradient_steps": 20, "batch_size": 64})
    folder = ant_study.train_run(run, str(runs), upto=200, **kw)  # a first slice, then resumed to the end
    assert not ant_study.is_finished(folder) and ant_study.checkpoint_steps(folder) == 200
    ant_study.train_run(run, str(runs), **kw)
    metrics = json.loads((tmp_path / "runs" / "sac_v1_dr0_s0" / "metrics.json").read_text())
    # SAC collects whole train_freq rounds (100 steps, here one short episode) and updates after each.
    assert metrics["timesteps"] == 300 and metrics["episodes"] == 1
    assert np.isfinite(metrics["vx"]) and 0 < metrics["quaternion_rmsd"] < 1 and metrics["length"] <= 100
    rows = (runs / "sac_v1_dr0_s0" / "episodes.csv").read_text().strip().splitlines()
    assert rows[0].startswith("env_steps") and len(rows) == 1 + 3  # 3 training episodes of 100 steps
    assert [int(r.split(",")[0]) for r in rows[1:]] == [100, 200, 300]  # the curve continues across the resume
    assert os.path.isfile(os.path.join(folder, "final.zip"))
    report = AntStudyConfig(runs=str(runs), report=str(tmp_path / "report"), episodes=1, seed=0)
    assert ant_study.evaluate(report) == 0
    assert "| v1 | 1, 300 |" in (tmp_path / "report" / "report.md").read_text()


@pytest.mark.slow
def test_grid_on_a_local_ray(tmp_path, capsys):
    """`leglab train ant-study --address local` trains each run of the grid as a Ray task in a worker process, with
    the same SB3 code as the local runner (TD3 included, which RLlib lacks); finished runs are skipped."""
    runs = [Run("td3", "v1", False, 0, 200), Run("sac", "v1", False, 1, 200)]
    config = AntStudyConfig(runs=str(tmp_path / "runs"), address="local", episodes=1)
    kw = dict(env_changes={"episode_steps": 100}, train_changes={"train_freq": 100, "gradient_steps": 10,
                                                                "batch_size": 32, "learning_starts": 50})
    assert ant_study.train_on_ray(runs, config, **kw) == []
    out = capsys.readouterr().out
    pids = set()
    for r in runs:
        metrics = json.loads((tmp_path / "runs" / r.name / "metrics.json").read_text())
        assert metrics["timesteps"] == 200 and np.isfinite(metrics["vx"])
        line = next(line for line in out.splitlines() if f"{r.name} finished" in line)
        pids.add(int(line.rsplit("pid ", 1)[1].rstrip(")")))
    assert os.getpid() not in pids  # trained in Ray workers, not here
    assert ant_study.train_on_ray(runs, config, **kw) == []
    assert "0 of 2 runs to train" in capsys.readouterr().out


def test_ray_address_and_round_robin_exclude_each_other():
    from leglab.config import validate_config

    with pytest.raises(UsageError, match="slice_steps"):
        validate_config(AntStudyConfig(address="auto", slice_steps=50_000))
