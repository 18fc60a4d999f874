"""Cart-pole balance task (RoboCup one-leg thesis): diagram, reward, termination, pushes, CLI train/eval/run."""

from __future__ import annotations

import json
import math
import os

import numpy as np
import pytest

from leglab import cli
from leglab.diagrams.cart_pole import POLE_LENGTH_M, CartPoleConfig, make_cart_pole
from leglab.training.tasks.cartpole import DEFAULT_POLICY, make_env
from leglab.training import checkpoints

BALANCE_GAINS = np.array([1.0, -20.0, 1.0, -3.0]) / 5.0  # linear controller (see test_recording)


def _contexts(config=None):
    handles = make_cart_pole(config or CartPoleConfig())
    context = handles.diagram.CreateDefaultContext()
    return handles, context, handles.plant.GetMyMutableContextFromRoot(context)


def test_model_loads_offline_with_named_ports():
    handles, context, _ = _contexts()
    d = handles.diagram
    assert d.GetInputPort("action").size() == 1
    assert d.GetOutputPort("observation").size() == 4 and d.GetOutputPort("state").size() == 4
    assert handles.plant.GetBodyByName("Pole").default_mass() == 1.0
    assert handles.plant.num_positions() == 2


@pytest.mark.parametrize("phi_deg", [-11.0, -3.0, 0.0, 5.0, 11.5])
def test_observation_and_reward_match_the_plant(phi_deg):
    cfg = CartPoleConfig()
    handles, context, plant_context = _contexts(cfg)
    plant = handles.plant
    phi, x = math.radians(phi_deg), 0.1
    plant.SetPositionsAndVelocities(plant_context, [x, math.pi + phi, 0.2, -0.3])
    handles.diagram.GetInputPort("action").FixValue(context, [0.0])
    obs = handles.diagram.GetOutputPort("observation").Eval(context)
    np.testing.assert_allclose(obs, [x, phi, 0.2, -0.3], atol=1e-12)
    # Horizontal offset of the pole's centre of mass from the pin, from the plant's kinematics.
    p_WPole = plant.EvalBodyPoseInWorld(plant_context, plant.GetBodyByName("Pole")).translation()
    p_WCart = plant.EvalBodyPoseInWorld(plant_context, plant.GetBodyByName("Cart")).translation()
    offset = abs(p_WPole[0] - p_WCart[0])
    assert offset == pytest.approx(POLE_LENGTH_M * abs(math.sin(phi)), abs=1e-12)
    assert p_WPole[2] > p_WCart[2]  # upright
    reward = handles.diagram.GetOutputPort("reward").Eval(context)[0]
    assert reward == pytest.approx(cfg.alive_bonus - cfg.com_weight * offset - cfg.x_weight * abs(x))


def test_failure_reward_and_reasons():
    env = make_env()
    env.reset(seed=0)
    handles_plant = env.diagram.GetSubsystemByName("plant")
    pc = handles_plant.GetMyMutableContextFromRoot(env.context)
    handles_plant.SetPositions(pc, [0.0, math.pi + math.radians(12.5)])
    assert env.diagram.GetOutputPort("reward").Eval(env.context)[0] == -10.0
    obs, r, term, trunc, info = env.step(np.zeros(1, dtype=np.float32))
    assert term and info["reason"] == "fall" and r == -10.0
    env.reset(seed=0)
    handles_plant.SetPositions(pc, [0.41, math.pi])
    obs, r, term, trunc, info = env.step(np.zeros(1, dtype=np.float32))
    assert term and info["reason"] == "cart_limit"


def test_action_commands_cart_speed():
    handles, context, plant_context = _contexts()
    from pydrake.systems.analysis import Simulator

    handles.plant.SetPositions(plant_context, [0.0, 0.0])  # pole hanging down: stable
    handles.diagram.GetInputPort("action").FixValue(context, [0.2])
    sim = Simulator(handles.diagram, context)
    sim.AdvanceTo(1.0)
    assert handles.plant.GetVelocities(plant_context)[0] == pytest.approx(0.2 * 5.0, rel=0.02)


def test_linear_controller_balances_full_episode():
    env = make_env()
    obs, _ = env.reset(seed=1)
    total, n = 0.0, 0
    while True:
        obs, r, term, trunc, info = env.step(np.clip(BALANCE_GAINS @ obs, -1, 1).astype(np.float32)[None])
        total, n = total + r, n + 1
        if term or trunc:
            break
    assert trunc and info["reason"] == "time_limit" and n == 1000 and info["time"] == pytest.approx(10.0)
    assert 500 < total <= 1000


def test_pushes_seeded_once_a_second():
    env = make_env(pushes=True)
    push = env.diagram.GetSubsystemByName("push")

    def magnitudes(seed):
        env.reset(seed=seed)
        return np.array([p.force_W[0] for p in push.pushes(push.GetMyContextFromRoot(env.context))])

    m1, m2, m3 = magnitudes(4), magnitudes(4), magnitudes(5)
    assert np.array_equal(m1, m2) and not np.array_equal(m1, m3)
    assert np.all(np.abs(m1) <= 25.0) and np.std(m1) > 5.0
    env.reset(seed=4)
    ctx = push.GetMyContextFromRoot(env.context)
    forces = {}
    for t in (0.0, 0.5, 0.999, 1.0, 1.005, 1.0101, 2.0, 2.009):
        env.context.SetTime(t)
        forces[t] = push.get_force_output_port().Eval(ctx)[0]
        applied = push.get_spatial_forces_output_port().Eval(ctx)
        f = applied[0].F_Bq_W.translational() if applied else np.zeros(3)
        assert f[0] == forces[t] and f[1] == f[2] == 0.0
    assert forces[0.0] == forces[0.5] == forces[0.999] == forces[1.0101] == 0.0
    assert forces[1.0] == forces[1.005] == m1[0] and forces[2.0] == forces[2.009] == m1[1]


def test_pushes_disturb_the_pole():
    quiet = make_env(initial_state_range=0.0)
    pushed = make_env(pushes=True, initial_state_range=0.0)
    for env in (quiet, pushed):
        env.reset(seed=2)
        for _ in range(102):
            obs, *_ = env.step(np.zeros(1, dtype=np.float32))
        env.obs = obs
    assert abs(quiet.obs[3]) < 1e-9 and abs(pushed.obs[3]) > 0.1


def test_shipped_policy_balances():
    from leglab.training import sb3_runner

    assert os.path.getsize(DEFAULT_POLICY) < 2 * 1024 * 1024
    model = sb3_runner.load_model(DEFAULT_POLICY)
    result = sb3_runner.evaluate(model, make_env(), episodes=2, seed=100)
    assert result.success_rate == 1.0 and result.mean_length == 1000


def test_eval_cli_prints_summary_and_records(tmp_path, capsys):
    html = tmp_path / "ep.html"
    rc = cli.main(["eval", "cartpole", "--episodes", "2", "--pushes", "--record", str(html)])
    out = capsys.readouterr().out
    assert rc == 0 and "success" in out and "±" in out and "pushes" in out
    assert html.stat().st_size > 1_000_000


def test_run_cli_default_writes_html_and_plots(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc = cli.main(["run", "cartpole", "--plots", "plots", "--duration", "2"])
    out = capsys.readouterr().out
    assert rc == 0 and "balanced" in out
    assert (tmp_path / "out" / "cartpole.html").stat().st_size > 1_000_000
    assert (tmp_path / "plots" / "cartpole.png").stat().st_size > 1000


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["sac", "ppo"])
def test_train_checkpoint_and_resume(tmp_path, algo):
    out = tmp_path / algo
    common = ["train", "cartpole", "--algo", algo, "--out", str(out), "--no-progress", "--eval-every", "0",
              "--checkpoint-every", "150", "--set", "train.learning_starts=100", "--set", "train.n_steps=128",
              "--set", "train.batch_size=64", "--set", "train.n_epochs=1", "--set", "train.buffer_size=1000"]
    assert cli.main(common + ["--steps", "300"]) == 0
    ckpt = checkpoints.latest(str(out))
    assert ckpt.timesteps >= 300 and ckpt.meta["algo"] == algo and ckpt.meta["seed"] == 0
    assert (out / "config.yaml").read_text().count("algo: " + algo) == 1
    assert (ckpt.file("replay_buffer.pkl") is not None) == (algo == "sac")
    assert cli.main(common + ["--steps", "600", "--resume"]) == 0
    ckpt2 = checkpoints.latest(str(out))
    assert 600 <= ckpt2.timesteps < 600 + 256  # continued the same counter, not restarted
    assert (out / "final.zip").exists() and (out / "tb").is_dir()
    kept = sorted((out / "checkpoints").glob("step_*"))
    assert len(kept) == checkpoints.KEEP
    if algo == "sac":  # every checkpoint, periodic or final, holds exactly its step count of transitions
        for path in kept:
            meta = json.loads((path / "manifest.json").read_text())
            assert meta["replay_buffer_transitions"] == meta["timesteps"], meta
