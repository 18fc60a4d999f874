"""The footstep-imitation expert: a shadow adaptive IS-MPC beside the walking controller, and the agent action that
puts the next footstep where it places it (`ExpertFootstepAction`), on the LIP footstep env."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from leglab.diagrams.humanoid_footstep import FootstepMpcConfig
from leglab.errors import ConfigError, UsageError
from leglab.examples import footstep_battery as fb
from leglab.systems.disturbances.scheduled_push import Push
from leglab.systems.planners.footstep_planner import FootstepPlannerConfig, plan_footsteps
from leglab.systems.policies.expert_footstep_action import ExpertCandidatePlan, ExpertFootstepAction
from leglab.systems.policies.footstep_displacement import FootstepDisplacementConfig
from leglab.training.tasks.humanoid_footstep import HumanoidFootstepEnvConfig
from leglab.training.tasks.humanoid_footstep_lip import make_env


def test_expert_action_is_the_live_displacement_to_the_expert_footstep():
    plan = plan_footsteps(FootstepPlannerConfig())
    dc = FootstepDisplacementConfig()
    system = ExpertFootstepAction(dc, plan, num_expert_footsteps=3)
    context = system.CreateDefaultContext()
    t = plan.initial_ds_duration + 0.5 * plan.ss_duration  # mid single support of step 1
    context.SetTime(t)
    i = plan.first_unlanded(t)
    expert = np.tile(plan.footsteps[i], 3)
    expert[:2] += [0.05, 0.02]
    system.get_expert_footsteps_input_port().FixValue(context, expert)
    system.get_expert_first_index_input_port().FixValue(context, [i])
    sent = np.zeros((6, 3))
    sent[0], sent[1] = [0.03, 0.01, 0.1], [0.04, -0.02, 0.05]
    system.get_footstep_displacements_input_port().FixValue(context, sent.ravel())
    system.get_next_index_input_port().FixValue(context, [i])
    system.get_next_delta_input_port().FixValue(context, [0.01, 0.0, 0.0])  # committed D_1 = (0.02, 0.01, 0.1)
    a = system.get_action_output_port().Eval(context)
    assert a == pytest.approx([0.03 / dc.max_dx, 0.01 / dc.max_dy, -0.1 / dc.max_dtheta])
    # a touchdown tick: the inputs (their last updates) still count footstep k - 1 as the next one, the action goes
    # to footstep k: the expert's entry for k places it, with the offset committed to it in the shift (S_1)
    k = i + 1
    t_land = next(tt for tt in np.arange(t, t + 2.0, 1e-3) if plan.first_unlanded(tt) == k)
    context.SetTime(t_land)
    touchdown = np.concatenate([plan.footsteps[k - 1], plan.footsteps[k], plan.footsteps[k]])
    touchdown[4:6] += [0.05, 0.02]
    system.get_expert_footsteps_input_port().FixValue(context, touchdown)
    system.get_expert_first_index_input_port().FixValue(context, [k - 1])
    system.get_next_index_input_port().FixValue(context, [k - 1])
    a = system.get_action_output_port().Eval(context)
    assert a == pytest.approx([0.01 / dc.max_dx, 0.04 / dc.max_dy, -0.05 / dc.max_dtheta])
    system.get_next_index_input_port().FixValue(context, [k])  # the displacement has shifted: D_1 from next_delta
    a = system.get_action_output_port().Eval(context)
    assert a == pytest.approx([0.03 / dc.max_dx, 0.01 / dc.max_dy, -0.1 / dc.max_dtheta])
    context.SetTime(t)
    system.get_expert_first_index_input_port().FixValue(context, [i])
    system.get_next_index_input_port().FixValue(context, [i])
    expert[:2] += 1.0  # far beyond the scale: clipped
    system.get_expert_footsteps_input_port().FixValue(context, expert)
    assert system.get_action_output_port().Eval(context)[:2] == pytest.approx([1.0, 1.0])
    with pytest.raises(UsageError, match="learn_xi"):
        ExpertFootstepAction(dataclasses.replace(dc, learn_xi=True), plan, 3)
    with pytest.raises(ConfigError, match="expert"):
        make_env(plans=["forward"], expert=True, learn_xi=True)


@pytest.mark.parametrize("approach", [1, 3])
def test_the_expert_label_has_no_jump_at_touchdowns(approach):
    """Nominal walking on the LIP with the expert acting: every label, the touchdown ticks included, stays near zero
    (the label once took the just-landed footstep for the next one there and jumped by about a step length)."""
    from leglab.examples.humanoid_footstep import expert_policy

    env = make_env(plans=["forward"], expert=True, approach=approach, max_rate_xy=3.0, action_repeat=1,
                   random_forces=False, slope="none")
    expert = expert_policy(env)
    obs, _ = env.reset(seed=0)
    labels, landed = [], 0
    while True:
        a = expert(obs)
        labels.append(np.abs(a).max())
        obs, _, terminated, truncated, info = env.step(a)
        landed = info["footsteps_landed"]
        if terminated or truncated:
            break
    assert info["reason"] == "plan_finished" and landed >= 8
    assert max(labels) < 0.2, np.sort(labels)[-5:]


def test_the_expert_plans_from_the_landed_footsteps_and_the_nominal_ones_ahead():
    plan = plan_footsteps(FootstepPlannerConfig())
    system = ExpertCandidatePlan(plan)
    context = system.CreateDefaultContext()
    walked = plan.with_footsteps(np.asarray(plan.footsteps) + [0.05, -0.03, 0.0, 0.1])
    system.get_walked_plan_input_port().FixValue(context, walked)
    t = plan.initial_ds_duration + 2.5 * (plan.ss_duration + plan.ds_duration)
    context.SetTime(t)
    landed = plan.first_unlanded(t)
    F = system.get_candidate_plan_output_port().Eval(context).footsteps
    np.testing.assert_array_equal(F[:landed], walked.footsteps[:landed])
    np.testing.assert_array_equal(F[landed:], plan.footsteps[landed:])


def _pushed_env(magnitude: float, angle_deg: float, **overrides):
    env = make_env(dataclasses.replace(fb.battery_env_config(HumanoidFootstepEnvConfig()), plans=["validation"],
                                       mpc=FootstepMpcConfig(failure_sec=1.0), expert=True, **overrides))
    env.reset(seed=5000, options={"plan": "validation"})
    pe = env.unwrapped.current
    t_push = fb.push_time(pe.h.nominal_plan, 6, "mid")
    src = pe.h.walking.pushes
    src.set_pushes(src.GetMyMutableContextFromRoot(pe.env.context),
                   [Push(start_sec=t_push, body_name=fb.PUSH_BODY, duration_sec=fb.PUSH_DURATION,
                            force_W=fb.push_force(pe.h.nominal_plan, t_push, angle_deg, magnitude))])
    return env, pe, t_push


def test_the_shadow_expert_walks_nothing_and_steps_towards_a_push():
    """With zero actions the robot walks the fixed plan; the shadow's landed footsteps are the plan's (not its own
    choices), its action is near zero before the push and points along a lateral push right after it."""
    env, pe, t_push = _pushed_env(40.0, 270.0)
    zero = np.zeros(3, np.float32)
    shadow = pe.h.diagram.GetSubsystemByName("expert_mpc")
    before, after, offsets, landed_checked = [], [], [], 0
    while True:
        _, _, term, trunc, info = env.step(zero)
        ctx = pe.env.context
        t = float(info["time"])
        a = pe.out("expert_action", ctx)
        if t_push - 1.0 < t < t_push:
            before.append(a)
            offsets.append(pe.out("next_offset", ctx))
        if t_push + 0.05 < t < t_push + 0.2:
            after.append(a)
        sctx = shadow.GetMyContextFromRoot(ctx)
        walked = shadow.get_footstep_plan_input_port().Eval(sctx)
        landed = walked.first_unlanded(t) - 1  # landed at the shadow's last tick too (a touchdown since: one more)
        chosen = shadow.chosen_plan(sctx).footsteps
        np.testing.assert_array_equal(chosen[:landed], walked.footsteps[:landed])
        landed_checked += landed > 2
        if term or trunc:
            break
    assert landed_checked > 0
    assert np.max(np.abs(before)) < 0.1, np.max(np.abs(before), axis=0)
    # nominal walking: the expert's footsteps stay on the plan (planning from its own corrections, they drifted)
    assert np.max(np.abs(np.asarray(offsets)[:, :2])) < 0.01, np.max(np.abs(offsets), axis=0)
    # the push is -y in the support sole's frame of a left turn: the expert moves the next footstep that way
    direction = fb.push_force(pe.h.nominal_plan, t_push, 270.0, 1.0)[:2]
    assert float(np.mean(after, axis=0)[:2] @ direction) / np.linalg.norm(direction) > 0.1, after


def test_the_expert_through_a_fast_displacement_channel_recovers_a_push_fixed_is_mpc_does_not():
    from leglab.examples.humanoid_footstep import expert_policy

    env = make_env(dataclasses.replace(fb.battery_env_config(HumanoidFootstepEnvConfig()), plans=["validation"],
                                       mpc=FootstepMpcConfig(failure_sec=1.0), expert=True, max_rate_xy=3.0,
                                       action_repeat=1))  # the fast channel: 100 Hz, 3 m/s
    kwargs = dict(plan="validation", seed=5000, step=6, phase="mid", angle_deg=90.0, magnitude=50.0)
    assert not fb.recovers(env, None, **kwargs)[0]  # 50 N: IS-MPC fixed recovers up to 28.1 N there
    assert fb.recovers(env, expert_policy(env), **kwargs) == (True, "plan_finished")


def test_the_live_offset_in_the_observation_separates_the_committed_one():
    """``observe_next_delta``: the last three observation entries are `next_delta` in the support frame. After a
    push the next footstep carries an offset committed at the touchdown before (D_1 = next_offset - next_delta)
    besides the live one, which the other entries alone cannot tell apart; the expert's label moves the next footstep
    to p*, so it depends on both (`ExpertFootstepAction`)."""
    from leglab.examples.humanoid_footstep import expert_policy

    env, pe, t_push = _pushed_env(40.0, 270.0, observe_next_delta=True, max_rate_xy=3.0, action_repeat=1)
    expert = expert_policy(env)
    obs = env.unwrapped.current.env.observation_port.Eval(pe.env.context)
    assert obs.size == 28
    committed = 0
    while True:
        obs, _, term, trunc, info = env.step(expert(obs))
        ctx = pe.env.context
        yaw = float(pe.wval("support_sole_pose", ctx)[3])
        delta_W = pe.out("next_delta", ctx)
        c, s = np.cos(yaw), np.sin(yaw)
        np.testing.assert_allclose(obs[-3:], [c * delta_W[0] + s * delta_W[1], -s * delta_W[0] + c * delta_W[1],
                                              delta_W[2]], atol=1e-9)
        D1 = pe.out("next_offset", ctx) - delta_W
        committed += bool(np.linalg.norm(D1[:2]) > 0.005 and np.linalg.norm(delta_W[:2]) > 0.005)
        assert not (term or trunc), info["reason"]
        if info["time"] > t_push + 1.5:  # two touchdowns after the push
            break
    assert committed > 0
