"""The reduced-order footstep env leglab/HumanoidFootstepLip-v0: the LipPlant against the closed-form LIP, the ZMP
clamp, an external force against F / m, and the env (check_env, seeded resets, nominal plans finish, a large push
fails, the G1 env's spaces)."""

from __future__ import annotations

import dataclasses
import math
import os

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pydrake.common.value import AbstractValue
from pydrake.systems.analysis import Simulator

from leglab.config import validate_config
from leglab.diagrams.humanoid_footstep import FootstepDiagramConfig, FootstepMpcConfig, walking_config
from leglab.diagrams.humanoid_lip_walking import (HumanoidLipWalkingConfig, LipWalkingConfig, make_humanoid_lip_walking,
                                                walking_at_period)
from leglab.errors import ConfigError
from leglab.systems.controllers.lip import lip_closed_form, lip_eta
from leglab.systems.disturbances.scheduled_push import Push, StrongPushConfig, strong_push_schedule
from leglab.systems.planners.footstep_plan import FootstepPlan
from leglab.systems.plants.lip_plant import LipPlant, LipPlantConfig
from leglab.systems.plants.lip_support import convex_hull, nearest_in_polygon, sole_box, support_polygon
from leglab.training.tasks.humanoid_footstep import FAILURE_REASONS
from leglab.training.tasks.humanoid_footstep import make_env as make_g1_env
from leglab.training.tasks.humanoid_footstep_lip import ENV_ID, make_env

H = 0.66
PLAN = FootstepPlan(np.array([[0.0, 0.12, 0.0, 0.0], [0.0, -0.12, 0.0, 0.0], [0.2, 0.12, 0.0, 0.0],
                              [0.2, -0.12, 0.0, 0.0]]))
"""Initial double support on F_0 (left), F_1 (right) until 2 s, then single support on F_1 (right) in [2, 2.7)."""


def _plant(config: LipPlantConfig | None = None):
    plant = LipPlant(config or LipPlantConfig(), com_height_m=H)
    ctx = plant.CreateDefaultContext()
    plant.get_footstep_plan_input_port().FixValue(ctx, AbstractValue.Make(PLAN))
    plant.get_external_force_input_port().FixValue(ctx, np.zeros(3))
    return plant, ctx


def _command(plant, ctx, z0, zdot, tau):
    """The IS-MPC command ramp started at t_k = time - tau: position at the context time, velocity."""
    plant.get_zmp_command_input_port().FixValue(ctx, np.array([*(np.asarray(z0) + np.asarray(zdot) * tau), 0.0]))
    plant.get_zmp_velocity_command_input_port().FixValue(ctx, np.array([*zdot, 0.0]))


def test_lip_plant_matches_closed_form_over_a_period():
    plant, ctx = _plant()
    p0, v0, z0, zdot, T = np.array([0.02, -0.01]), np.array([0.1, -0.05]), np.array([0.0, 0.01]), \
        np.array([0.3, -0.2]), 0.01
    plant.set_state(ctx, p0, v0, z0)  # at t = 0
    ctx.SetTime(T)
    _command(plant, ctx, z0, zdot, T)
    com = plant.get_com_output_port().Eval(ctx)
    eta = lip_eta(H)
    for axis in range(2):
        c, v, z = lip_closed_form(np.array([p0[axis], v0[axis], z0[axis]]), zdot[axis], eta, T)
        assert com[axis] == pytest.approx(c, abs=1e-12) and com[3 + axis] == pytest.approx(v, abs=1e-12)
        assert plant.get_zmp_output_port().Eval(ctx)[axis] == pytest.approx(z, abs=1e-12)
    assert com[2] == pytest.approx(H)
    # the update stores that state (and the time)
    state = plant.AllocateDiscreteVariables()
    plant.CalcForcedDiscreteVariableUpdate(ctx, state)
    x = state.get_vector(0).get_value()
    np.testing.assert_allclose(x[:4], [com[0], com[1], com[3], com[4]], atol=1e-15)
    assert x[8] == pytest.approx(T)


def test_zmp_is_clamped_to_the_support_polygon():
    plant, ctx = _plant()
    # single support on F_1 (right sole at y = -0.12): a command far outside ends on the sole box's corner
    ctx.SetTime(2.0)
    plant.set_state(ctx, [0.0, -0.12], [0.0, 0.0], [0.0, -0.12])
    ctx.SetTime(2.01)
    _command(plant, ctx, [0.5, 0.3], [0.0, 0.0], 0.01)
    zmp = plant.get_zmp_output_port().Eval(ctx)
    np.testing.assert_allclose(zmp[:2], [0.085, -0.12 + 0.0275], atol=1e-12)
    # double support: the convex hull of both soles (a point between them stays, one beyond is clamped)
    hull = support_polygon(PLAN, 1.0, 0.085, 0.0275)
    np.testing.assert_allclose(nearest_in_polygon(np.array([0.05, 0.0]), hull), [0.05, 0.0])
    np.testing.assert_allclose(nearest_in_polygon(np.array([0.3, 0.0]), hull), [0.085, 0.0])
    assert len(convex_hull(np.vstack([sole_box([0, 0.12, 0], 0.085, 0.0275), sole_box([0, -0.12, 0], 0.085, 0.0275)]))) == 4


def test_external_force_moves_the_com_as_f_over_m():
    """CoM at rest on its ZMP, 30 N along x for 0.1 s: dp = F/m t^2/2 (1 + eta^2 t^2/12 + ...), dv = F/m t (...)."""
    config = LipPlantConfig()
    plant, ctx = _plant(config)
    F, t = 30.0, 0.1
    plant.get_external_force_input_port().FixValue(ctx, np.array([F, 0.0, 0.0]))
    plant.set_state(ctx, [0.0, 0.0], [0.0, 0.0], [0.0, 0.0])
    _command(plant, ctx, [0.0, 0.0], [0.0, 0.0], 0.0)
    sim = Simulator(plant, ctx)
    sim.AdvanceTo(t)
    com = plant.get_com_output_port().Eval(sim.get_context())
    a, eta = F / config.mass_kg, lip_eta(H)
    assert com[0] == pytest.approx(a * t**2 / 2, rel=0.02)  # F / m over a short horizon (LIP term ~1 %)
    assert com[0] == pytest.approx(a / eta**2 * (math.cosh(eta * t) - 1.0), rel=1e-9)  # the exact LIP
    assert com[3] == pytest.approx(a / eta * math.sinh(eta * t), rel=1e-9)
    assert abs(com[1]) < 1e-12


def test_slope_pushes_downhill_and_noise_is_seeded():
    plant, ctx = _plant(LipPlantConfig(zmp_noise_std_m=0.002, slope_gravity_gain=1.0))
    plant.set_slope(ctx, 0.0, math.radians(3.4))
    acc = plant.slope_acceleration(ctx)
    assert np.linalg.norm(acc) == pytest.approx(9.81 * math.sin(math.radians(3.4)) * math.cos(math.radians(3.4)),
                                                rel=1e-9)
    n = plant.ground_normal(ctx)
    assert acc @ n[:2] > 0  # downhill: the normal leans downhill
    plant.set_state(ctx, [0.0, 0.0])
    ctx.SetTime(0.01)
    _command(plant, ctx, [0.0, 0.0], [0.0, 0.0], 0.01)
    z1 = np.array(plant.get_zmp_output_port().Eval(ctx))
    plant.set_seed(ctx, 3)
    z2 = np.array(plant.get_zmp_output_port().Eval(ctx))
    plant.set_seed(ctx, 0)
    np.testing.assert_array_equal(z1, plant.get_zmp_output_port().Eval(ctx))
    assert 0 < np.linalg.norm(z1[:2] - z2[:2]) < 0.02


def test_lip_walking_diagram_exports_the_footstep_diagrams_inputs():
    h = make_humanoid_lip_walking(HumanoidLipWalkingConfig(walking=walking_config(FootstepDiagramConfig(), "spot")))
    names = {h.diagram.get_output_port(i).get_name() for i in range(h.diagram.num_output_ports())}
    assert {"support_foot", "remaining_swing_time", "com", "support_sole_pose", "zmp", "desired_com_velocity",
            "desired_zmp_position", "angular_momentum_support", "upcoming_footsteps", "feet_poses",
            "termination_reason", "mpc_status", "phase", "com_in_support", "step_index", "plan_finished"} <= names
    assert h.random_forces is not None


@pytest.fixture(scope="module")
def lip_env():
    return make_env(plans=["spot", "forward"], random_forces=False, slope="none")


def test_check_env_and_seeded_resets_repeat(lip_env):
    env = lip_env
    check_env(env.unwrapped, skip_render_check=True)
    a = np.array([0.3, -0.2, 0.1], np.float32)
    o1, _ = env.reset(seed=7)
    s1 = [env.step(a)[0] for _ in range(3)]
    o2, _ = env.reset(seed=7)
    s2 = [env.step(a)[0] for _ in range(3)]
    np.testing.assert_array_equal(o1, o2)
    np.testing.assert_allclose(np.array(s1), np.array(s2), atol=1e-5)  # IS-MPC warm starts live in the system
    assert np.linalg.norm(s1[-1][17:19] - s1[-1][21:23]) > 0.01  # the action moved the next footstep


@pytest.mark.parametrize("plan", ["spot", "forward"])
@pytest.mark.parametrize("period", [0.01, 0.05])
def test_nominal_walking_finishes(lip_env, plan, period):
    env = lip_env if period == 0.01 else make_env(plans=[plan], random_forces=False, slope="none",
                                                  lip=LipWalkingConfig(period_sec=period))
    env.reset(seed=0, options={"plan": plan})
    zero = np.zeros(env.action_space.shape, np.float32)
    while True:
        _, _, term, trunc, info = env.step(zero)
        if term or trunc:
            break
    assert info["reason"] == "plan_finished" and info["footsteps_landed"] >= 8


@pytest.mark.parametrize("force_N", [20.0, 300.0])
def test_small_push_recovered_large_push_fails(lip_env, force_N):
    """0.1 s lateral pushes at 3 s on the forward plan: 2 N s is recovered by IS-MPC alone (the G1 recovers about
    2.5 N s), 30 N s ends the episode with a failure."""
    env = lip_env
    env.reset(seed=0, options={"plan": "forward"})
    walking = env.unwrapped.current.h.walking
    ctx = env.unwrapped.drake_env.context
    walking.pushes.set_pushes(walking.pushes.GetMyMutableContextFromRoot(ctx),
                              [Push(start_sec=3.0, force_W=[0.0, force_N, 0.0], duration_sec=0.1)])
    zero = np.zeros(env.action_space.shape, np.float32)
    while True:
        _, _, term, trunc, info = env.step(zero)
        if term or trunc:
            break
    if force_N < 100.0:
        assert info["reason"] == "plan_finished"
    else:
        assert term and info["reason"] in FAILURE_REASONS and info["time"] < 6.0


def test_spaces_equal_the_g1_envs_and_registered_id():
    for kwargs in ({}, {"policy_type": "hybrid", "learned_angular_momentum": False}):
        lip = make_env(plans=["spot"], **kwargs)
        g1 = make_g1_env(plans=["spot"], **kwargs)
        assert lip.observation_space == g1.observation_space and lip.action_space == g1.action_space
    env = gymnasium.make(ENV_ID, plans=["spot"])
    assert env.unwrapped.config.model == "lip"
    with pytest.raises(TypeError):
        make_env(model="g1")


def test_random_forces_resampled_at_a_coarser_period():
    wc = walking_config(FootstepDiagramConfig(), "forward")
    coarse = walking_at_period(wc, 0.05)
    rf, rc = wc.random_forces, coarse.random_forces
    assert coarse.mpc.dt == 0.05 and coarse.mpc.horizon * 0.05 == pytest.approx(wc.mpc.horizon * wc.mpc.dt)
    assert rc.magnitude_max_N * rc.duration_sec == pytest.approx(rf.magnitude_max_N * rf.duration_sec)  # impulse
    # the probability that a force starts within 0.05 s is unchanged
    assert rc.probability_per_period == pytest.approx(1 - (1 - rf.probability_per_period) ** 5)
    assert dataclasses.replace(wc) == wc and walking_at_period(wc, 0.01) is wc


def _walk_pushed(wc, force_y_n: float, *, step_sec: float) -> tuple[str, float]:
    """(termination reason, time s) of the LIP walk of ``wc`` with a lateral 0.1 s push of ``force_y_n`` N at 3 s,
    advanced in steps of ``step_sec`` until it ends or 1 s past the plan."""
    wc = dataclasses.replace(wc, pushes=[Push(start_sec=3.0, force_W=[0.0, force_y_n, 0.0], duration_sec=0.1)])
    h = make_humanoid_lip_walking(HumanoidLipWalkingConfig(walking=wc))
    sim = Simulator(h.diagram)
    ctx = sim.get_mutable_context()
    h.set_initial_state(ctx)
    sim.Initialize()
    t = 0.0
    while t < h.planner.nominal_plan.t_end + 1.0 and h.termination_name(ctx) == "none":
        t += step_sec
        sim.AdvanceTo(t)
    return h.termination_name(ctx), t


@pytest.mark.parametrize("footsteps", ["fixed", "adaptive"])
def test_adaptive_footsteps_recover_a_push_fixed_ones_lose(footsteps):
    """The LIP diagram runs IS-MPC in the footstep mode of the env config (``env.mpc.footsteps``): a 40 N, 0.1 s
    lateral push at 3 s on the forward plan is lost with fixed footsteps and recovered with adaptive ones."""
    wc = walking_config(FootstepDiagramConfig(random_forces=False, mpc=FootstepMpcConfig(footsteps=footsteps)),
                        "forward")
    assert wc.mpc.footsteps == footsteps and not wc.mpc.step_timing.enabled and wc.mpc.h == H
    reason, _ = _walk_pushed(wc, 40.0, step_sec=0.1)
    assert reason == ("plan_finished" if footsteps == "adaptive" else "mpc_failure")


def test_env_mpc_config_reaches_is_mpc_and_bad_values_are_refused():
    wc = walking_config(FootstepDiagramConfig(mpc=FootstepMpcConfig(footsteps="adaptive", step_timing=True)), "spot")
    assert wc.mpc.footsteps == "adaptive" and wc.mpc.step_timing.enabled
    assert walking_config(FootstepDiagramConfig(), "spot").mpc == walking_config(FootstepDiagramConfig(), "spot").mpc
    with pytest.raises(ConfigError, match="mpc.footsteps.*'sometimes'"):
        validate_config(FootstepDiagramConfig(mpc=FootstepMpcConfig(footsteps="sometimes")), "env.")


def test_failure_sec_lets_is_mpc_walk_its_softened_plan_before_the_episode_ends():
    """``env.mpc.failure_sec``: with 0 a 70 N lateral push ends the LIP walk as mpc_failure at the first infeasible
    solve; with 1 s IS-MPC walks its softened plan on, and the walk ends later (as a fall or a later failure)."""
    ends = {}
    for failure_sec in (0.0, 1.0):
        wc = walking_config(FootstepDiagramConfig(random_forces=False, mpc=FootstepMpcConfig(failure_sec=failure_sec)),
                            "forward")
        assert wc.monitor.mpc_failure_duration == failure_sec
        ends[failure_sec] = _walk_pushed(wc, 70.0, step_sec=0.05)
    assert ends[0.0][0] == "mpc_failure" and 3.0 < ends[0.0][1] < 3.3
    assert ends[1.0][1] > ends[0.0][1] + 0.3


def test_strong_push_schedule_follows_the_protocol():
    c = StrongPushConfig()
    draws = [strong_push_schedule(22.8, np.random.default_rng(seed), c) for seed in range(20)]
    assert draws[3] == strong_push_schedule(22.8, np.random.default_rng(3), c)  # seeded
    assert draws[3] != draws[4]
    for pushes in draws:
        assert 0 < len(pushes) <= c.max_pushes(22.8)
        for k, p in enumerate(pushes):
            lo = c.first_sec + k * c.period_sec
            assert lo <= p.start_sec <= lo + c.jitter_sec and p.start_sec + p.duration_sec < 22.8 - 0.5
            assert c.low_n <= np.hypot(*p.force_W[:2]) <= c.high_n and p.force_W[2] == 0.0
            assert p.body_name == "torso_link" and p.duration_sec == 0.1


def test_env_draws_a_strong_push_schedule_per_episode():
    env = make_env(plans=["forward"], random_forces=False, strong_pushes=StrongPushConfig(enabled=True))
    schedules = []
    for seed in (0, 0, 1):
        env.reset(seed=seed)
        walking = env.unwrapped.current.h.walking
        ctx = env.unwrapped.drake_env.context
        schedules.append(walking.pushes.pushes(walking.pushes.GetMyContextFromRoot(ctx)))
    assert schedules[0] == schedules[1] and schedules[0] != schedules[2] and len(schedules[0]) >= 2
    first = schedules[2][0]
    zero = np.zeros(env.action_space.shape, np.float32)
    force = walking.pushes.get_force_output_port()
    while env.unwrapped.drake_env.context.get_time() < first.start_sec + 0.05:
        _, _, term, trunc, info = env.step(zero)
        assert not (term or trunc), info
    applied = force.Eval(walking.pushes.GetMyContextFromRoot(env.unwrapped.drake_env.context))
    assert np.allclose(applied, first.force_W)


def test_push_curriculum_caps_the_magnitudes_at_the_level():
    from leglab.training.footstep_reward import CurriculumConfig

    sp = StrongPushConfig(enabled=True)
    env = make_env(plans=["validation"], random_forces=False, strong_pushes=sp,
                   curriculum=CurriculumConfig(push_start_fraction=0.25))
    cap = sp.low_n + 0.25 * (sp.high_n - sp.low_n)
    mags = []
    for seed in range(5):
        env.reset(seed=seed)
        walking = env.unwrapped.current.h.walking
        pushes = walking.pushes.pushes(walking.pushes.GetMyContextFromRoot(env.unwrapped.drake_env.context))
        mags += [np.hypot(*p.force_W[:2]) for p in pushes]
    assert len(mags) > 20 and sp.low_n <= min(mags) and max(mags) <= cap + 1e-9
    env.unwrapped.curriculum.level = 100
    env.reset(seed=0)
    walking = env.unwrapped.current.h.walking
    pushes = walking.pushes.pushes(walking.pushes.GetMyContextFromRoot(env.unwrapped.drake_env.context))
    assert max(np.hypot(*p.force_W[:2]) for p in pushes) > cap


def test_curve_evaluates_every_kept_checkpoint(tmp_path, capsys):
    """``eval humanoid-footstep --curve RUN``: a short LIP run (checkpoints at 32, 64, 96 steps, the rotation keeps
    two; a copy of the first in RUN/kept) gives one CSV row per checkpoint and condition beside IS-MPC alone."""
    import csv
    import shutil

    from leglab import cli
    from leglab.training import checkpoints

    out = str(tmp_path / "run")
    assert cli.main(["train", "humanoid-footstep", "--model", "lip", "--set", "train.n_steps=32",
                     "--set", "train.batch_size=32", "--checkpoint-every", "32", "--set", "env.plans=[spot]",
                     "--envs", "1", "--out", out, "--no-progress", "--policy-type", "hybrid",
                     "--steps", "32"]) == 0
    shutil.copytree(checkpoints.latest(out).path, os.path.join(out, "kept", "step_000000032"))
    assert cli.main(["train", "humanoid-footstep", "--model", "lip", "--set", "train.n_steps=32",
                     "--set", "train.batch_size=32", "--checkpoint-every", "32", "--set", "env.plans=[spot]",
                     "--envs", "1", "--out", out, "--no-progress", "--policy-type", "hybrid",
                     "--steps", "96", "--resume"]) == 0
    report = str(tmp_path / "curve")
    assert cli.main(["eval", "humanoid-footstep", "--curve", out, "--plan", "spot", "--conditions",
                     "strong_pushes,forces", "--episodes", "2", "--seed", "7", "--report", report]) == 0
    with open(os.path.join(report, "learning_curve.csv")) as f:
        rows = list(csv.DictReader(f))
    for cond in ("strong_pushes", "forces"):
        mine = [r for r in rows if r["condition"] == cond]
        assert [(r["controller"], int(r["agent_steps"])) for r in mine] == [
            ("IS-MPC", 0), ("agent", 32), ("agent", 64), ("agent", 96)]
        assert all(0 <= int(r["successes"]) <= int(r["episodes"]) == 2 for r in mine)
        assert all(float(r["wall_s"]) > 0 for r in mine if r["controller"] == "agent")
    assert os.path.getsize(os.path.join(report, "learning_curve.png")) > 0
    assert "IS-MPC alone" in capsys.readouterr().out
    assert cli.main(["eval", "humanoid-footstep", "--curve", str(tmp_path / "none"), "--report", report]) == 2

    # a run started from a checkpoint (train.init_from): its curve starts with that policy at 0 steps
    started = str(tmp_path / "started")
    assert cli.main(["train", "humanoid-footstep", "--model", "lip", "--set", "train.n_steps=32",
                     "--set", "train.batch_size=32", "--checkpoint-every", "32", "--set", "env.plans=[spot]",
                     "--envs", "1", "--out", started, "--no-progress", "--policy-type", "hybrid", "--steps", "32",
                     "--init-from", os.path.join(out, "kept", "step_000000032")]) == 0
    report2 = str(tmp_path / "curve2")
    assert cli.main(["eval", "humanoid-footstep", "--curve", started, "--plan", "spot", "--conditions", "forces",
                     "--episodes", "1", "--seed", "7", "--report", report2]) == 0
    with open(os.path.join(report2, "learning_curve.csv")) as f:
        rows2 = list(csv.DictReader(f))
    assert [(r["controller"], int(r["agent_steps"]), float(r["wall_s"]) > 0) for r in rows2] == [
        ("IS-MPC", 0, False), ("agent", 0, False), ("agent", 32, True)]
    # both runs on one figure, the second's wall axis shifted
    compared = str(tmp_path / "compared")
    assert cli.main(["eval", "humanoid-footstep", "--compare", os.path.join(report, "learning_curve.csv") + ":first",
                     "--compare", os.path.join(report2, "learning_curve.csv") + ":started:120", "--conditions",
                     "forces", "--report", compared]) == 0
    assert os.path.getsize(os.path.join(compared, "learning_curves_compared.png")) > 0
    capsys.readouterr()
    assert cli.main(["eval", "humanoid-footstep", "--compare", "missing.csv:x", "--report", compared]) == 2
    assert "missing.csv" in capsys.readouterr().err


def test_eval_counts_where_the_agent_acts_around_pushes(tmp_path):
    """`run_episode`'s act shares: the disturbance onsets are the episode's scheduled push starts, and with the
    residual gate the energy observer's flag (the steps in which the agent acts) is on far more often right after a
    strong push than in nominal walking; the profile around the onsets (the p(act) plot's data) shows it too."""
    from leglab.examples.humanoid_footstep import (AFTER_PUSH_SEC, act_around_onsets, disturbance_onsets, run_episode,
                                                   write_act_plot)

    sp = StrongPushConfig(enabled=True, low_n=60.0, high_n=60.0)
    zero = np.zeros(3, np.float32)
    pushed_env = make_env(plans=["forward"], random_forces=False, strong_pushes=sp, residual_gate=True)
    pushed = run_episode(pushed_env, lambda obs: zero, 3, "forward")
    walking = pushed_env.unwrapped.current.h.walking
    ctx = pushed_env.unwrapped.drake_env.context
    starts = [p.start_sec for p in walking.pushes.pushes(walking.pushes.GetMyContextFromRoot(ctx))]
    assert disturbance_onsets(walking, ctx, pushed.end_time) == [s for s in starts if s <= pushed.end_time]
    assert disturbance_onsets(walking, ctx, pushed.end_time), pushed
    nominal = run_episode(make_env(plans=["forward"], random_forces=False, residual_gate=True), lambda obs: zero,
                          3, "forward")
    assert math.isnan(nominal.act_share_after_push) and nominal.success
    assert 0.0 <= nominal.act_share < 0.2 < 0.5 < pushed.act_share_after_push <= 1.0, (nominal, pushed, AFTER_PUSH_SEC)
    t, share, p, counts = act_around_onsets([pushed], before_sec=0.5, after_sec=1.5, bin_sec=0.1)
    assert t.size == 20 and np.allclose(t[:2], [-0.45, -0.35])
    in_window = sum(int(np.sum((pushed.decision_times - s > -0.5) & (pushed.decision_times - s <= 1.5)))
                    for s in pushed.onsets)
    assert counts.sum() == in_window > 0
    after = (t > 0) & (t < AFTER_PUSH_SEC)
    assert np.nanmean(share[after]) > 0.5 > np.nanmean(share[t < 0]), share
    assert np.all(np.isnan(p[counts > 0])), "no p(act) without a hybrid policy"
    path = write_act_plot({"strong_pushes": [pushed], "nominal": [nominal]}, str(tmp_path), "zero action")
    assert path and os.path.getsize(path) > 0
    assert write_act_plot({"nominal": [nominal]}, str(tmp_path), "zero action") is None


def test_battery_trial_recovers_a_small_push_and_not_a_large_one(capsys):
    """`footstep_battery.recovers`: the one push is the episode's only disturbance (at the phase's time); 5 N is
    walked through, 150 N at mid single support is not. The eval verb's table has IS-MPC alone and the agent."""
    from leglab import cli
    from leglab.examples import footstep_battery
    from leglab.examples.push_battery import push_time
    from leglab.training.tasks.humanoid_footstep import HumanoidFootstepEnvConfig

    config = footstep_battery.battery_env_config(dataclasses.replace(HumanoidFootstepEnvConfig(), model="lip",
                                                                     plans=["forward"]))
    env = make_env(config)
    assert footstep_battery.recovers(env, None, "forward", 0, 3, "mid", 90, 5.0) == (True, "plan_finished")
    pe = env.unwrapped.current
    pushes = pe.h.walking.pushes.pushes(pe.h.walking.pushes.GetMyContextFromRoot(pe.env.context))
    assert len(pushes) == 1 and abs(pushes[0].start_sec - push_time(pe.h.nominal_plan, 3, "mid")) < 1e-12
    ok, reason = footstep_battery.recovers(env, None, "forward", 0, 3, "mid", 90, 150.0)
    assert not ok and reason in FAILURE_REASONS
    assert cli.main(["eval", "humanoid-footstep", "--model", "lip", "--constant-action", "0,0,0", "--battery",
                     "--battery-iterations", "4", "--battery-phases", "mid", "--battery-directions", "270",
                     "--plan", "forward", "--battery-step", "3"]) == 0
    out = capsys.readouterr().out
    assert "| mid | 270 | " in out and "1.00x" in out, out
    assert cli.main(["eval", "humanoid-footstep", "--model", "lip", "--constant-action", "0,0,0", "--battery",
                     "--battery-phases", "swing"]) == 2
    assert "--battery-phases 'swing'" in capsys.readouterr().err


def test_resume_restores_the_curriculum_of_each_env(tmp_path):
    """The slope curriculum outlives the training process: every checkpoint's manifest holds each env's level and
    points, and a resumed run starts from them (it used to restart at level 0)."""
    import json

    from leglab import cli
    from leglab.training import checkpoints

    out = str(tmp_path / "run")
    common = ["train", "humanoid-footstep", "--model", "lip", "--set", "train.n_steps=32", "--set",
              "train.batch_size=32", "--checkpoint-every", "32", "--set", "env.plans=[spot]", "--envs", "2", "--out",
              out, "--no-progress"]
    assert cli.main(common + ["--steps", "64"]) == 0
    ckpt = checkpoints.latest(out)
    states = ckpt.meta["env_training_states"]
    assert len(states) == 2 and all(set(s["curriculum"]) == {"level", "points"} for s in states)
    # a run that had climbed: levels 40 and 41 (written into the newest manifest, as a long run would have them)
    path = os.path.join(ckpt.path, checkpoints.MANIFEST)
    with open(path) as f:
        meta = json.load(f)
    meta["env_training_states"] = [{"curriculum": {"level": 40, "points": 0}}, {"curriculum": {"level": 41,
                                                                                                "points": 0}}]
    with open(path, "w") as f:
        json.dump(meta, f)
    assert cli.main(common + ["--steps", "96", "--resume"]) == 0
    levels = [s["curriculum"]["level"] for s in checkpoints.latest(out).meta["env_training_states"]]
    assert levels[0] >= 40 and levels[1] >= 41, levels  # a failure costs a point, never a level


@pytest.mark.slow
def test_rllib_resume_restores_the_curriculum_of_each_env(tmp_path):
    """The same on the RLlib backend, two remote env runners: the checkpoint's json holds each env's curriculum
    state, in worker order, and a resumed run gives it back to the env it came from."""
    pytest.importorskip("ray.rllib")
    import json

    from leglab import cli
    from leglab.training import rllib_runner

    out = str(tmp_path / "run")
    common = ["train", "humanoid-footstep", "--backend", "rllib", "--workers", "2", "--model", "lip", "--set",
              "train.n_steps=32", "--set", "train.batch_size=32", "--set", "train.n_epochs=1", "--eval-every", "0",
              "--checkpoint-every", "0", "--set", "env.plans=[spot]", "--out", out, "--no-progress"]
    assert cli.main(common + ["--steps", "64"]) == 0
    path = os.path.join(out, rllib_runner.CHECKPOINT_META)
    with open(path) as f:
        meta = json.load(f)
    states = meta["env_training_states"]
    assert len(states) == 2 and all(set(s["curriculum"]) == {"level", "points"} for s in states)
    meta["env_training_states"] = [{"curriculum": {"level": 40, "points": 0}}, {"curriculum": {"level": 41,
                                                                                                "points": 0}}]
    with open(path, "w") as f:
        json.dump(meta, f)
    assert cli.main(common + ["--steps", "128", "--resume"]) == 0
    with open(path) as f:
        levels = [s["curriculum"]["level"] for s in json.load(f)["env_training_states"]]
    assert levels[0] >= 40 and levels[1] >= 41, levels  # a failure costs a point, never a level
