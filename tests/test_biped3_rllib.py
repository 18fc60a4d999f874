"""The biped's run and eval verbs load an RLlib run as they load an SB3 zip."""

from __future__ import annotations

import pytest

from leglab import cli

pytest.importorskip("ray")


@pytest.mark.slow
def test_biped3_verbs_walk_an_rllib_policy(tmp_path, capsys):
    run = str(tmp_path / "rllib_run")
    assert cli.main(["train", "biped3", "--backend", "rllib", "--algo", "ppo", "--workers", "1", "--steps", "200",
                     "--out", run, "--no-progress", "--eval-every", "0", "--set", "train.n_steps=100",
                     "--set", "train.batch_size=50"]) == 0
    capsys.readouterr()
    assert cli.main(["run", "biped3", "--policy", run, "--steps", "2"]) in (0, 1)
    assert f"biped3 (agent {run})" in capsys.readouterr().out
