"""The RLlib backend's command line without a cluster: missing Ray, bad flags, sweep cells and tables."""

from __future__ import annotations

import sys

import pytest

from leglab import cli
from leglab.config import load_config
from leglab.errors import UsageError


@pytest.fixture
def no_ray(monkeypatch):
    """Simulates an install without the ray extra: ``import ray`` raises ImportError."""
    for name in list(sys.modules):
        if name == "ray" or name.startswith("ray."):
            monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "ray", None)


def test_rllib_backend_without_ray_exits_2_saying_how_to_install(no_ray, tmp_path, capsys):
    code = cli.main(["train", "cartpole", "--backend", "rllib", "--steps", "10", "--out", str(tmp_path / "r")])
    err = capsys.readouterr().err
    assert code == 2
    assert "needs Ray" in err and "pip install 'leglab[ray]'" in err
    assert len(err.strip().splitlines()) == 1


def test_sweep_without_ray_exits_2(no_ray, tmp_path, capsys):
    grid = tmp_path / "g.yaml"
    grid.write_text("grid: {train.learning_rate: [0.001]}\n")
    assert cli.main(["sweep", "cartpole", "--grid", str(grid), "--out", str(tmp_path / "s")]) == 2
    assert "pip install 'leglab[ray]'" in capsys.readouterr().err


def _exit_code(argv) -> int:
    try:
        return cli.main(argv)
    except SystemExit as e:  # argparse's own errors exit through the parser
        return int(e.code)


def test_sb3_stays_the_default_backend_and_rejects_rllib_flags(capsys):
    assert _exit_code(["train", "cartpole", "--workers", "2"]) == 2
    assert "--workers" in capsys.readouterr().err
    assert _exit_code(["train", "cartpole", "--backend", "tf"]) == 2
    assert "invalid choice: 'tf'" in capsys.readouterr().err


def test_rllib_rejects_algorithms_off_its_new_api_stack(tmp_path):
    pytest.importorskip("ray.rllib")
    from leglab.training import rllib_runner
    from leglab.training.sb3_runner import TrainConfig

    with pytest.raises(UsageError, match="td3.*allowed with --backend rllib: ppo, sac"):
        rllib_runner.algorithm_config(TrainConfig(algo="td3"), "leglab/CartPole-v0", {},
                                      rllib_runner.ClusterConfig())


def test_sweep_cells_grid_and_random_and_the_table():
    from leglab.examples.sweep import CellResult, SweepConfig, cells_of, results_table

    grid = load_config(SweepConfig, None, ["algorithms=[ppo, sac]", "grid={train.gamma: ['0.9', '0.99']}"])
    assert [c.name for c in cells_of(grid)] == ["ppo train.gamma=0.9", "ppo train.gamma=0.99",
                                               "sac train.gamma=0.9", "sac train.gamma=0.99"]
    rand = load_config(SweepConfig, None, ["search=random", "num_samples=5", "sample_seed=3",
                                           "random={train.learning_rate: {kind: loguniform, low: 0.0001, high: 0.01}}"])
    first, again = cells_of(rand), cells_of(rand)
    assert first == again and len(first) == 5  # drawn up front from sample_seed: a resume sees the same cells
    rates = [float(c.sets[0].split("=")[1]) for c in first]
    assert all(1e-4 <= r <= 1e-2 for r in rates)
    table = results_table([CellResult("ppo a=1", {0: 1.0, 1: 3.0}, {})], "rollout/ep_rew_mean", 100)
    assert "| `ppo a=1` | 2 | 2.00 ± 1.00 |" in table
    with pytest.raises(UsageError, match="search is random but no random axes"):
        load_config(SweepConfig, None, ["search=random"])


def test_grid_file_takes_plain_yaml_numbers(tmp_path):
    from leglab.examples.sweep import cells_of, load_sweep_config

    path = tmp_path / "g.yaml"
    path.write_text("seeds: [0, 1]\ngrid:\n  train.learning_rate: [0.001, 0.0003]\n"
                    "  train.normalize_observations: [true]\n")
    cells = cells_of(load_sweep_config(str(path)))
    assert [c.sets for c in cells] == [("train.learning_rate=0.001", "train.normalize_observations=true"),
                                      ("train.learning_rate=0.0003", "train.normalize_observations=true")]
    path.write_text("budget_steps: 0\n")
    with pytest.raises(UsageError, match=f"{path}.*budget_steps"):
        load_sweep_config(str(path))


def test_a_local_ray_node_that_does_not_start_is_one_line_exit_3(monkeypatch, tmp_path, capsys):
    """Under heavy load Ray's raylet can time out at start: a reported outcome, not a stack trace."""
    ray = pytest.importorskip("ray")

    def timed_out(*args, **kwargs):
        raise Exception("The current node timed out during startup.\nmore lines")

    monkeypatch.setattr(ray, "init", timed_out)
    code = cli.main(["train", "cartpole", "--backend", "rllib", "--steps", "10", "--out", str(tmp_path / "r")])
    err = capsys.readouterr().err
    assert code == 3 and len(err.strip().splitlines()) == 1
    assert "a local Ray node did not start (The current node timed out during startup.)" in err
