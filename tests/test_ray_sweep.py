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


@pytest.mark.slow
def test_two_by_two_cartpole_sweep_table_has_every_cell(tmp_path, capsys):
    grid = tmp_path / "grid.yaml"
    grid.write_text(GRID)
    out = tmp_path / "sweep"
    argv = ["sweep", "cartpole", "--grid", str(grid), "--out", str(out), "--verbose", "0"]
    assert cli.main(argv) == 0
    with open(out / "results.csv") as f:
        rows = list(csv.DictReader(f))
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
