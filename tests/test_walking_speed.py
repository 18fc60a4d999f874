"""The CPU-time changes of the walking loop (issue 12, "a faster closed loop") keep every value: the shared scratch
plant Context, the persistent OSQP driven through its extension object, the vectorized plan keyframes and slot
weights, the one-port swing references, the selectable logged outputs, and the bench's old code path. Timing is the
bench's business (``leglab bench walking``), not a test's."""

from __future__ import annotations

import os
import shutil
import subprocess

import numpy as np
import osqp
import pytest
import scipy.sparse as sp
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import DiagramBuilder

from leglab.diagrams.humanoid_walking import HumanoidWalkingConfig, make_humanoid_walking
from leglab.errors import ConfigError
from leglab.examples.bench_walking import BASELINE_COMMIT, PREVIOUS_COMMIT
from leglab.models.g1 import G1PlantConfig, make_g1_plant
from leglab.systems.controllers.is_mpc_problem import PersistentOsqp
from leglab.systems.controllers.walking_reference import WalkingReference
from leglab.systems.estimators.walking_state_estimator import SharedPlantContext
from leglab.systems.planners.footstep_plan import FootstepPlan, _mid_pose, wrap_angle
from leglab.systems.planners.footstep_planner import FootstepPlannerConfig, plan_footsteps
from leglab.systems.planners.swing_foot_trajectory import SwingFootConfig, SwingFootTrajectory

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope="module")
def g1():
    builder = DiagramBuilder()
    handles = make_g1_plant(builder, G1PlantConfig())
    builder.Build()
    return handles


def test_shared_plant_context_writes_only_a_changed_state_and_matches_a_fresh_context(g1):
    plant = g1.plant
    shared = SharedPlantContext(plant)
    x = np.concatenate([g1.q0, np.linspace(-0.1, 0.1, plant.num_velocities())])
    ctx = shared.at(x)
    body = g1.foot_bodies[0]
    X1 = plant.EvalBodyPoseInWorld(ctx, body)
    assert shared.at(x.copy()) is ctx  # same values: the same Context, not written again
    fresh = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(fresh, x)
    np.testing.assert_array_equal(X1.GetAsMatrix4(), plant.EvalBodyPoseInWorld(fresh, body).GetAsMatrix4())
    np.testing.assert_array_equal(plant.CalcMassMatrix(ctx), plant.CalcMassMatrix(fresh))
    y = x.copy()
    y[4] += 0.01  # the pelvis x
    plant.SetPositionsAndVelocities(fresh, y)
    np.testing.assert_array_equal(plant.EvalBodyPoseInWorld(shared.at(y), body).GetAsMatrix4(),
                                  plant.EvalBodyPoseInWorld(fresh, body).GetAsMatrix4())


def _qp(seed: int):
    rng = np.random.default_rng(seed)
    n, m = 12, 9
    L = rng.normal(size=(n, n))
    P = sp.triu(sp.csc_matrix(L @ L.T + np.eye(n)), format="csc")
    A = sp.csc_matrix(rng.normal(size=(m, n)))
    l = -rng.uniform(0.1, 1.0, m)
    l[0] = -np.inf
    return P, rng.normal(size=n), A, l, rng.uniform(0.1, 1.0, m)


def test_persistent_osqp_repeats_the_wrapper_bit_for_bit():
    P, q, A, l, u = _qp(0)
    settings = dict(verbose=False, eps_abs=1e-6, eps_rel=1e-6, polishing=False, warm_starting=True)
    ours = PersistentOsqp(P.copy(), q, A.copy(), l, u, **settings)
    ref = osqp.OSQP()
    ref.setup(P.copy(), q, A.copy(), l, u, **settings)
    rng = np.random.default_rng(1)
    for k in range(5):
        q2, u2 = q + 0.1 * k, u + 0.05 * k
        Ax = A.data * (1.0 + 0.01 * k)
        ours.update(q=q2, l=l, u=u2, Ax=Ax)
        ref.update(q=q2, l=l, u=u2, Ax=Ax)
        x0, y0 = rng.normal(size=P.shape[0]), rng.normal(size=A.shape[0])
        ours.warm_start(x0, y0)
        ref.warm_start(x=x0, y=y0)
        status, iters, x, y = ours.solve()
        res = ref.solve(raise_error=False)
        assert (status, iters) == (res.info.status, res.info.iter)
        np.testing.assert_array_equal(x, res.x)
        np.testing.assert_array_equal(y, res.y)


def _reference_keyframes(plan: FootstepPlan):
    """The keyframes as the loop that built them before (times, poses and footstep weights)."""
    F = np.array(plan.footsteps, dtype=float)
    M = F.shape[0]
    times, poses = [plan.t_start, plan.t_first_step], [_mid_pose(F[0], F[1]), F[1]]
    rows = [np.eye(M)[0] * 0.5 + np.eye(M)[1] * 0.5, np.eye(M)[1]]
    for s in range(1, M - 2):
        ts = plan.step_start_time(s)
        times += [ts + plan.ss_duration, ts + plan.step_duration]
        poses += [F[s], F[s + 1]]
        rows += [np.eye(M)[s], np.eye(M)[s + 1]]
    ts = plan.step_start_time(M - 2)
    times += [ts + plan.ss_duration, ts + plan.ss_duration + plan.final_ds_duration]
    poses += [F[M - 2], _mid_pose(F[M - 2], F[M - 1])]
    rows += [np.eye(M)[M - 2], 0.5 * (np.eye(M)[M - 2] + np.eye(M)[M - 1])]
    poses = np.array(poses)
    poses[:, 3] = poses[0, 3] + np.concatenate([[0.0], np.cumsum(wrap_angle(np.diff(poses[:, 3])))])
    return np.array(times), poses, np.array(rows)


@pytest.mark.parametrize("M", [3, 4, 7, 22])
def test_vectorized_keyframes_equal_the_loop(M):
    rng = np.random.default_rng(M)
    F = rng.normal(size=(M, 4))
    F[:, 3] = rng.uniform(-4.0, 4.0, M)
    plan = FootstepPlan(F, np.arange(M) % 2, 0.6, 0.2, 2.0, 1.0, 0.3)
    times, poses, rows = _reference_keyframes(plan)
    kt, kp = plan._keyframes()
    np.testing.assert_array_equal(kt, times)
    np.testing.assert_array_equal(kp, poses)
    np.testing.assert_array_equal(plan._keyframe_sources(), rows)


def test_zmp_reference_slots_match_the_full_weights():
    plan = plan_footsteps(FootstepPlannerConfig(velocity_segments=[[6.0, 0.15, 0.0, 0.2]]))
    F = np.array(plan.footsteps)
    F[:, :2] += np.random.default_rng(0).normal(0.0, 0.03, (F.shape[0], 2))
    for t0 in (0.0, 2.35, 3.1, 4.75):
        t = t0 + 0.01 * np.arange(1, 151)
        A, theta = plan.zmp_reference_weights(t)
        slots = plan.first_unlanded(t0) + np.arange(3)
        slots = slots[slots < plan.num_footsteps]
        B, r, theta2 = plan.zmp_reference_slots(t, slots, F)
        np.testing.assert_array_equal(B, A[:, slots])
        np.testing.assert_allclose(r, A @ F[:, :3], atol=1e-12)
        np.testing.assert_array_equal(theta2, theta)
    assert plan.zmp_reference_height(3.3) == plan.zmp_reference(np.array([3.3]))[0, 2]


def test_walking_reference_reads_the_one_port_swing_references_as_the_eight(g1):
    plan = plan_footsteps(FootstepPlannerConfig(velocity_segments=[[4.0, 0.2, 0.0, 0.1]]))
    swing = SwingFootTrajectory(SwingFootConfig(step_height=0.06))
    sc = swing.CreateDefaultContext()
    swing.get_footstep_plan_input_port().FixValue(sc, AbstractValue.Make(plan))
    refs = [WalkingReference(g1.plant, g1.foot_bodies, 0.66) for _ in range(2)]
    x = np.concatenate([g1.q0, np.zeros(g1.plant.num_velocities())])
    for t in (0.5, 2.3, 2.55, 2.85):
        sc.SetTime(t)
        outs = []
        for k, ref in enumerate(refs):
            rc = ref.CreateDefaultContext()
            rc.SetTime(t)
            for name in ("com_position", "com_velocity", "com_acceleration"):
                ref.GetInputPort(name).FixValue(rc, np.array([0.1, 0.02, 0.66]))
            ref.GetInputPort("support_foot").FixValue(rc, [0.0])
            ref.GetInputPort("plant_state").FixValue(rc, x)
            if k == 0:
                ref.GetInputPort("foot_references").FixValue(rc, AbstractValue.Make(
                    swing.get_foot_references_output_port().Eval(sc)))
            else:
                for foot, side in ((0, "left"), (1, "right")):
                    for kind, port in (("pose", swing.get_foot_pose_output_port(foot)),
                                       ("velocity", swing.get_foot_velocity_output_port(foot)),
                                       ("acceleration", swing.get_foot_acceleration_output_port(foot)),
                                       ("in_contact", swing.get_foot_in_contact_output_port(foot))):
                        ref.GetInputPort(f"{side}_foot_{kind}").FixValue(rc, port.Eval(sc))
            outs.append([np.array(p.Eval(rc)) for p in (ref.get_com_desired_output_port(),
                                                        ref.get_foot_desired_output_port(0),
                                                        ref.get_foot_desired_output_port(1),
                                                        ref.get_contact_mode_output_port(),
                                                        ref.get_torso_desired_output_port())])
        for a, b in zip(*outs):
            np.testing.assert_array_equal(a, b)


def test_logged_outputs_are_selectable_and_checked():
    h = make_humanoid_walking(HumanoidWalkingConfig(), log_period_sec=0.01, logged_outputs=("mpc_solve_time",))
    assert list(h.loggers) == ["mpc_solve_time"]
    with pytest.raises(ConfigError, match="unknown output"):
        make_humanoid_walking(HumanoidWalkingConfig(), log_period_sec=0.01, logged_outputs=("no_such_output",))


@pytest.mark.skipif(shutil.which("git") is None or not os.path.isdir(os.path.join(ROOT, ".git")),
                    reason="needs git and this repository's history")
def test_the_bench_old_code_paths_are_commits_of_this_repository():
    for commit in (BASELINE_COMMIT, PREVIOUS_COMMIT):
        out = subprocess.run(["git", "-C", ROOT, "cat-file", "-t", commit], capture_output=True, text=True)
        assert out.stdout.strip() == "commit", (commit, out.stderr)
