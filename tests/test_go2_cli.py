"""`leglab eval go2`, `leglab run go2-walk` and `leglab train go2` end to end (short)."""

import dataclasses
import os

import pytest

from leglab.cli import main


def test_eval_prior_prints_bins_and_plots(tmp_path, capsys):
    rc = main(["eval", "go2", "--policy-file", "prior", "--episodes", "2", "--episode-sec", "1.5", "--seed", "3",
               "--pushes", "1", "--plots", str(tmp_path)])
    out = capsys.readouterr().out
    assert rc == 0
    assert "overall" in out and "RMSE v_xy" in out and "pushes 2" in out
    assert os.path.isfile(tmp_path / "go2_velocity_tracking.png")


def test_eval_per_episode_names_each_episode_and_its_draw(capsys):
    rc = main(["eval", "go2", "--policy-file", "prior", "--episodes", "2", "--episode-sec", "0.5", "--seed", "7",
               "--per-episode", "--set", "env.terrain.kind=slope"])
    out = capsys.readouterr().out
    assert rc == 0
    lines = out.splitlines()
    header = next(i for i, line in enumerate(lines) if line.startswith("seed    command"))
    rows = lines[header + 1:header + 3]
    assert [row.split()[0] for row in rows] == ["7", "8"]
    for row in rows:
        friction = float(row.split()[8])
        assert 0.175 <= friction <= 0.9 and "slope" in row and "deg" in row  # the paper's contact friction


def test_goal_protocols_set_terrain_length_pushes_and_command():
    from leglab.examples.go2 import GOAL_PROTOCOLS, Go2TaskConfig, goal_env_config

    base = Go2TaskConfig().env
    by_name = {p.name: p for p in GOAL_PROTOCOLS}
    assert set(by_name) == {"flat", "pushes", "stairs", "slopes"}
    pushed = goal_env_config(base, by_name["pushes"])
    assert pushed.terrain.kind == "flat" and pushed.pushes_per_episode == 10 and pushed.episode_time_sec == 10.0
    assert pushed.command_vx == [0.3, 0.3] and pushed.idle_probability == 0.0
    stairs = goal_env_config(base, by_name["stairs"])
    assert stairs.terrain.kind == "steps" and stairs.pushes_per_episode == 0 and stairs.episode_time_sec == 8.0
    flat = goal_env_config(base, by_name["flat"])
    assert flat.command_vx == base.command_vx and flat.command_vy == [-0.5, 0.5]  # the goal's command ranges
    assert goal_env_config(base, by_name["slopes"]).terrain.kind == "slope"
    # the goal's geometry, whatever the policy trained on (a policy trained on 6.5 cm risers and 0-15 deg slopes)
    tall = dataclasses.replace(base, terrain=dataclasses.replace(base.terrain, step_height_m=0.065, slope_deg=[0, 15]))
    assert goal_env_config(tall, by_name["stairs"]).terrain.step_height_m == 0.05
    assert goal_env_config(tall, by_name["slopes"]).terrain.slope_deg == [0.0, 10.0]


def test_goal_table_counts_falls_and_those_at_low_friction():
    from leglab.examples.go2 import GOAL_PROTOCOLS, format_goal_table

    def row(fall, friction, pushes=0):
        return dict(fall=fall, rmse_xy=0.1, pushes=pushes, draw=dict(friction=friction))

    table = format_goal_table([(GOAL_PROTOCOLS[1], [row(False, 0.5, 10), row(True, 0.2, 10)]),
                               (GOAL_PROTOCOLS[2], [row(True, 0.3), row(True, 0.6), row(False, 0.2)])])
    lines = table.splitlines()
    assert lines[2] == "| pushes | 2 | 20 | 0.100 | 1 | 1 |"
    assert lines[3] == "| stairs | 3 | 0 | 0.100 | 2 | 0 |"


def test_eval_goal_runs_every_protocol_and_prints_one_table(monkeypatch, capsys):
    from leglab.examples import go2

    short = tuple(dataclasses.replace(p, episodes=1, episode_sec=0.3) for p in go2.GOAL_PROTOCOLS)
    monkeypatch.setattr(go2, "GOAL_PROTOCOLS", short)
    policy = "training/policies/go2/low_speed_stairs/model.zip"  # shipped: evaluated in its own config.yaml
    assert main(["eval", "go2", "--policy-file", policy, "--goal", "--seed", "4"]) == 0
    out = capsys.readouterr().out
    assert "seed 4" in out and "contact friction 0.175-0.650 (drawn 0.05-1, average)" in out  # as it trained
    assert [line.split("|")[1].strip() for line in out.splitlines() if line.startswith("| ")][1:] == \
        ["flat", "pushes", "stairs", "slopes"]


def test_bad_command_is_a_usage_error(capsys):
    assert main(["eval", "go2", "--policy-file", "prior", "--command", "1,2"]) == 2
    assert "vx,vy,wz" in capsys.readouterr().err


@pytest.mark.slow
def test_walk_records_html(tmp_path, capsys):
    path = tmp_path / "walk.html"
    assert main(["run", "go2-walk", "--duration", "1", "--record", str(path), "--no-randomization"]) == 0
    assert path.stat().st_size > 1_000_000
    assert "measured (mean after 1 s)" in capsys.readouterr().out


@pytest.mark.slow
def test_train_then_resume(tmp_path, capsys):
    out = str(tmp_path / "run")
    args = ["train", "go2", "--steps", "128", "--envs", "1", "--out", out, "--no-progress",
            "--set", "train.n_steps=64", "--set", "train.batch_size=32", "--set", "env.episode_time_sec=0.5",
            "--checkpoint-every", "64"]
    assert main(args) == 0
    import shutil

    shutil.rmtree(os.path.join(out, "checkpoints", "step_000000128"))  # resume from step 64: rollout 128 again
    assert main(["train", "go2", "--steps", "192", "--out", out, "--no-progress", "--resume"]) == 0
    with open(os.path.join(out, "learning_curve.csv")) as f:
        rows = f.read().strip().splitlines()
    assert rows[0].startswith("timesteps") and rows[-1].startswith("192,")
    steps = [int(r.split(",")[0]) for r in rows[1:]]
    walls = [float(r.split(",")[1]) for r in rows[1:]]
    assert steps == [64, 128, 192] and walls == sorted(walls)  # the rolled-back rollout once, the clock continued


def test_shipped_policy_loads_and_acts(capsys):
    rc = main(["eval", "go2", "--episodes", "1", "--episode-sec", "1", "--command", "0.3,0,0"])
    assert rc == 0
    assert "training/policies/go2/low_speed_tg.zip" in capsys.readouterr().out


def test_eval_of_a_policy_starts_from_its_run_config_and_applies_set_on_top(tmp_path, capsys):
    """A policy is evaluated in the config of its own config.yaml (here the shipped run's), and --set still applies
    (before this, --set was dropped for policies: terrain evaluations of a policy ran on flat ground)."""
    import shutil

    from leglab.training.policies import shipped_policy_dir

    shutil.copy(os.path.join(shipped_policy_dir("go2"), "config.yaml"), tmp_path / "config.yaml")
    policy = str(tmp_path / "policy.zip")  # not read: --print-config stops first
    assert main(["eval", "go2", "--policy-file", policy, "--set", "env.terrain.kind=slope", "--print-config"]) == 0
    text = capsys.readouterr().out
    assert "kind: slope" in text and "out: out/go2/low_speed_tg" in text
    assert main(["eval", "go2", "--policy-file", "prior", "--print-config"]) == 0
    text = capsys.readouterr().out
    assert "kind: flat" in text and "out: out/go2/low_speed_tg" not in text
    # a checkpoint of a run is evaluated in the run's config (RUN/checkpoints/step_N/model.zip; RUN/config.yaml)
    step = tmp_path / "checkpoints" / "step_000000064"
    step.mkdir(parents=True)
    assert main(["eval", "go2", "--policy-file", str(step / "model.zip"), "--print-config"]) == 0
    assert "out: out/go2/low_speed_tg" in capsys.readouterr().out


def test_eval_of_the_stationary_policy_reports_how_many_stood_up(capsys):
    """The recovery goal's measure: each episode starts fallen and ends "stood_up" or at the time limit."""
    rc = main(["eval", "go2", "--policy-file", "prior", "--policy", "stationary", "--episodes", "2",
               "--episode-sec", "1", "--seed", "0", "--set", "env.locomotion.prior=tg"])
    out = capsys.readouterr().out
    assert rc == 0
    ends = [line for line in out.splitlines() if line.startswith("ends: ")]
    stood = [line for line in out.splitlines() if line.startswith("stood up: ")]
    assert len(ends) == 1 and len(stood) == 1
    k = int(stood[0].split()[2].split("/")[0])
    assert stood[0].split()[2] == f"{k}/2" and ("stood_up" in ends[0]) == (k > 0)


def test_the_stationary_policy_is_paid_for_standing_up_and_the_walkers_pay_for_falls(capsys):
    """The training default's fall cost (1) is for the locomotion policies; the stationary policy's episodes end by
    standing up, which Table 4 pays +1, whether it is chosen by --policy or by --set env.policy alone; an explicit
    reward_weights.termination (the shipped runs' configs) still wins."""
    import yaml

    from leglab.training.policies import shipped_policy_dir
    from leglab.training.tasks.go2 import reward_weights

    def termination(*argv):
        assert main(["train", "go2", *argv, "--print-config"]) == 0
        env = yaml.safe_load(capsys.readouterr().out)["env"]
        return reward_weights(env["policy"], env["stage"], env["reward_weights"], env["fall_cost"])["termination"]

    assert termination("--policy", "stationary") == 1.0
    assert termination("--set", "env.policy=stationary") == 1.0
    assert termination("--policy", "low_speed") == -1.0
    assert termination("--set", "env.policy=high_speed") == -1.0
    assert termination("--set", "env.fall_cost=0") == 0.0
    shipped = os.path.join(shipped_policy_dir("go2"), "stationary", "config.yaml")
    assert termination("--config", shipped) == -1.0  # as it was trained (before the fall cost was locomotion-only)
