"""`leglab sweep cartpole`: a 2x2 grid on Ray Tune (local, 2 CPUs) finishes and its table has every cell."""

from __future__ import annotations

import csv
import os

import pytest

pytest.importorskip("ray.tune")

from leglab import cli  # noqa: E402

GRID = """\
algorithms: [ppo]
seeds: [0]
budget_steps: 512
sets: [train.n_steps=256, train.batch_size=128, train.n_epochs=2]
grid:
  train.learning_rate: [0.001, 0.0003]
  train.gamma: [0.95, 0.99]
checkpoint_every_iterations: 1
keep_checkpoints: 1
"""


def run_cartpole_sweep(tmp_path, grid_text: str):
    """(out, argv, rows of results.csv) of ``leglab sweep cartpole`` on ``grid_text``, which must succeed."""
    grid = tmp_path / "grid.yaml"
    grid.write_text(grid_text)
    out = tmp_path / "sweep"
    argv = ["sweep", "cartpole", "--grid", str(grid), "--out", str(out), "--verbose", "0"]
    assert cli.main(argv) == 0
    with open(out / "results.csv") as f:
        return out, argv, list(csv.DictReader(f))


@pytest.mark.slow
def test_two_by_two_cartpole_sweep_table_has_every_cell(tmp_path, capsys):
    out, argv, rows = run_cartpole_sweep(tmp_path, GRID)
    cells = [r["cell"] for r in rows]
    # Drake's YAML loader gives the grid keys in alphabetical order; the values keep the file's order.
    assert cells == [f"ppo train.gamma={g} train.learning_rate={lr}" for g in ("0.95", "0.99")
                     for lr in ("0.001", "0.0003")]
    for row in rows:
        assert row["seeds"] == "1"
        assert row["rollout/ep_rew_mean mean"] not in ("", "nan")
    assert os.path.getsize(out / "learning_curves.png") > 10_000
    trials = [d for d in (out / "tune").iterdir() if d.is_dir()]
    assert len(trials) == 4  # two iterations, each checkpointed: only the newest is kept
    assert all(sorted(c.name for c in d.iterdir() if c.name.startswith("checkpoint_")) == ["checkpoint_000001"]
               for d in trials)
    table = (out / "results.md").read_text()
    assert all(f"`{c}`" in table for c in cells)
    # Every trial reached its budget: a --resume of the finished sweep runs nothing and writes the same table.
    capsys.readouterr()
    assert cli.main(argv + ["--resume"]) == 0
    with open(out / "results.csv") as f:
        assert [r["cell"] for r in csv.DictReader(f)] == cells
    assert cli.main(argv) == 2, "a second sweep into the same --out needs --resume"
    assert "already holds a sweep" in capsys.readouterr().err


SB3_GRID = """\
backend: sb3
algorithms: [ppo]
seeds: [0]
budget_steps: 512
sets: [train.n_steps=128, train.batch_size=64, train.n_epochs=1, train.checkpoint_every=256]
grid:
  train.learning_rate: [0.001, 0.0003]
report_every_sec: 1.0
"""


@pytest.mark.slow
def test_sb3_backend_trials_are_train_verb_runs_with_their_metric(tmp_path, capsys):
    """``backend: sb3``: each trial is a ``leglab train cartpole`` run (SB3 checkpoints and final.zip in the trial's
    folder under --out), its TensorBoard metric reported to Tune up to the budget; --resume of the finished sweep
    runs nothing."""
    from leglab.training import checkpoints

    out, argv, rows = run_cartpole_sweep(tmp_path, SB3_GRID)
    assert [r["cell"] for r in rows] == ["ppo train.learning_rate=0.001", "ppo train.learning_rate=0.0003"]
    assert all(r["rollout/ep_rew_mean mean"] not in ("", "nan") for r in rows)
    runs = sorted(d for d in (out / "sb3_runs").iterdir() if d.is_dir())
    assert len(runs) == 2 and len([d for d in (out / "tune").iterdir() if d.is_dir()]) == 2
    rates = set()
    for d in runs:
        assert (d / "final.zip").is_file() and (d / "train.log").is_file()
        assert checkpoints.latest(str(d)).timesteps >= 512
        rates |= {line.split(":")[1].strip() for line in (d / "config.yaml").read_text().splitlines()
                  if line.strip().startswith("learning_rate:")}
    assert rates == {"0.001", "0.0003"}, "each trial trained its own cell"
    capsys.readouterr()
    assert cli.main(argv + ["--resume"]) == 0


def test_sb3_backend_rejects_an_algorithm_it_does_not_train(tmp_path, capsys):
    grid = tmp_path / "grid.yaml"
    grid.write_text(SB3_GRID.replace("algorithms: [ppo]", "algorithms: [impala]"))
    assert cli.main(["sweep", "cartpole", "--grid", str(grid), "--out", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err
    assert "'impala'" in err and "ppo, sac, td3, ddpg" in err


def test_tensorboard_scalars_merge_the_runs_of_a_resumed_training(tmp_path):
    """SB3 writes run_1, run_2 ... as a run resumes from a checkpoint: the steps after the checkpoint are written
    twice, and the later run's values are the ones kept."""
    from torch.utils.tensorboard import SummaryWriter

    from leglab.examples.sweep import tensorboard_scalars

    for run, steps in (("run_1", (100, 200, 300)), ("run_2", (200, 400))):
        writer = SummaryWriter(str(tmp_path / "tb" / run))
        for step in steps:
            writer.add_scalar("rollout/ep_len_mean", step / 10 + (1000 if run == "run_2" else 0), step)
            writer.add_scalar("train/other", 0.0, step)
        writer.close()
    points = tensorboard_scalars(str(tmp_path / "tb"), "rollout/ep_len_mean")
    assert points == [(100.0, 10.0), (200.0, 1020.0), (300.0, 30.0), (400.0, 1040.0)]
    assert tensorboard_scalars(str(tmp_path / "missing"), "rollout/ep_len_mean") == []


def test_an_unknown_key_in_the_grid_file_is_named_with_the_grid_file(tmp_path, capsys):
    grid = tmp_path / "grid.yaml"
    grid.write_text(GRID + "planner: {}\n")
    assert cli.main(["sweep", "cartpole", "--grid", str(grid), "--out", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err
    assert f"--grid {grid}" in err and "'planner'" in err and "--config" not in err
