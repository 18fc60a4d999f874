"""DrakeEnv: gymnasium/SB3 API conformance, seeding, episode ends, failures, vector envs."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder, LeafSystem

import leglab  # noqa: F401  registers leglab/... ids
from leglab.training.drake_env import DrakeEnv
from leglab.training.tasks.cartpole import make_env

ENV_ID = "leglab/CartPole-v0"


class _Integrator(LeafSystem):
    """x[n+1] = x[n] + u every 0.01 s; raises RuntimeError once x exceeds ``fail_above``."""

    def __init__(self, fail_above: float):
        super().__init__()
        self._fail_above = fail_above
        self._u = self.DeclareVectorInputPort("u", 1)
        state = self.DeclareDiscreteState(1)
        self.DeclarePeriodicDiscreteUpdateEvent(0.01, 0.0, self.Update)
        self.DeclareStateOutputPort("x", state)
        self.updates = 0

    def Update(self, context, discrete_state):
        x = context.get_discrete_state_vector().GetAtIndex(0)
        if x > self._fail_above:
            raise RuntimeError("integrator blew up\nsecond line")
        self.updates += 1
        discrete_state.get_mutable_vector().SetAtIndex(0, x + self._u.Eval(context)[0])


def _toy_env(fail_above=np.inf, **kwargs):
    builder = DiagramBuilder()
    integ = builder.AddNamedSystem("integ", _Integrator(fail_above))
    builder.ExportInput(integ.get_input_port(), "u")
    builder.ExportOutput(integ.get_output_port(), "x")
    diagram = builder.Build()
    out_port = diagram.GetOutputPort("x")

    def reward(diagram, context):
        return -abs(float(out_port.Eval(context)[0]))

    def reset(simulator, context, rng):
        ctx = integ.GetMyMutableContextFromRoot(context)
        ctx.get_mutable_discrete_state_vector().SetAtIndex(0, rng.uniform(-0.1, 0.1))

    defaults = dict(action_port="u", observation_port="x", reward=reward, control_period_sec=0.01,
                    reset_handler=reset, info_handler=lambda d, c: {"x_info": float(out_port.Eval(c)[0])})
    defaults.update(kwargs)
    return DrakeEnv(diagram, **defaults), integ


def test_gymnasium_check_env():
    from gymnasium.utils.env_checker import check_env

    check_env(make_env(), skip_render_check=True)


def test_sb3_check_env():
    from stable_baselines3.common.env_checker import check_env

    check_env(make_env(), warn=True)


def test_seeded_resets_repeat_exactly():
    env = make_env()
    actions = np.random.default_rng(1).uniform(-1, 1, (30, 1)).astype(np.float32)

    def rollout(seed):
        obs, _ = env.reset(seed=seed)
        traj = [obs]
        for a in actions:
            obs, r, term, trunc, _ = env.step(a)
            traj.append(np.append(obs, r))
            if term or trunc:
                break
        return traj

    a, b = rollout(7), rollout(7)
    assert len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b))
    c = rollout(8)
    assert not np.array_equal(a[0], c[0])
    # Unseeded reset continues the generator: a new initial state.
    env.reset(seed=7)
    obs2, _ = env.reset()
    assert not np.array_equal(obs2, a[0])


def test_time_limit_truncates_and_action_repeat():
    env, integ = _toy_env(episode_time_sec=0.1, action_repeat=2)
    obs, info = env.reset(seed=0)
    assert info["reason"] == "" and info["time"] == 0.0 and "x_info" in info
    x0 = float(obs[0])
    steps = 0
    while True:
        obs, reward, term, trunc, info = env.step(np.array([0.5], dtype=np.float32))
        steps += 1
        if term or trunc:
            break
    assert steps == 5 and trunc and not term and info["reason"] == "time_limit"
    assert info["time"] == pytest.approx(0.1)
    assert obs[0] == pytest.approx(x0 + 0.5 * 10)  # 10 periods of 0.01 s, action held
    assert reward == pytest.approx(-abs(x0 + 5.0), rel=1e-6)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(1, dtype=np.float32))


def test_action_is_clipped_to_space():
    env, _ = _toy_env(episode_time_sec=0.05)
    obs, _ = env.reset(seed=0)
    obs2, *_ = env.step(np.array([7.0]))
    assert obs2[0] == pytest.approx(obs[0] + 1.0, abs=1e-6)


def test_termination_function_reason():
    env, _ = _toy_env(termination=lambda d, c: "too_far" if c.get_discrete_state_vector()[0] > 0.35 else None)
    env.reset(seed=0)
    for k in range(10):
        obs, r, term, trunc, info = env.step(np.array([1.0], dtype=np.float32))
        if term:
            break
    assert term and not trunc and info["reason"] == "too_far" and k == 0


def test_sim_failure_is_truncation_not_crash():
    env, _ = _toy_env(fail_above=0.3)
    obs0, _ = env.reset(seed=0)
    obs, reward, term, trunc, info = env.step(np.array([1.0], dtype=np.float32))
    assert not term and not trunc
    obs, reward, term, trunc, info = env.step(np.array([1.0], dtype=np.float32))
    assert trunc and not term and reward == 0.0
    assert info["reason"] == "sim_failure" and info["message"] == "integrator blew up"
    assert obs[0] == pytest.approx(obs0[0] + 1.0)  # last good observation
    obs, _ = env.reset(seed=0)  # the same simulator recovers
    assert obs[0] == pytest.approx(obs0[0])


def test_cartpole_episode_ends_with_reason():
    env = make_env()
    env.reset(seed=0)
    for _ in range(1000):
        obs, r, term, trunc, info = env.step(np.array([1.0], dtype=np.float32))
        if term or trunc:
            break
    assert term and info["reason"] in ("fall", "cart_limit") and r == -10.0


def test_bad_port_names_say_what_exists():
    env, _ = _toy_env()
    with pytest.raises(ValueError, match="exported: u"):
        DrakeEnv(env.diagram, action_port="nope", observation_port="x", reward="x", control_period_sec=0.01)


def test_gymnasium_make_and_async_vector_env():
    import gymnasium as gym

    env = gym.make(ENV_ID, episode_time_sec=1.0)
    assert env.reset(seed=0)[0].shape == (4,)
    # forkserver: each worker builds its own env from the id; nothing Drake is pickled.
    # "leglab:<id>" makes gymnasium import leglab (and so register the ids) in the fresh worker.
    venv = gym.vector.AsyncVectorEnv([lambda: gym.make("leglab:" + ENV_ID) for _ in range(2)], context="forkserver")
    try:
        obs, info = venv.reset(seed=3)
        assert obs.shape == (2, 4) and not np.array_equal(obs[0], obs[1])
        obs, rew, term, trunc, info = venv.step(np.zeros((2, 1), dtype=np.float32))
        assert obs.shape == (2, 4) and rew.shape == (2,)
    finally:
        venv.close()


def test_sb3_subproc_vec_env():
    from stable_baselines3.common.vec_env import SubprocVecEnv

    from leglab.training.sb3_runner import make_vec_env

    venv = make_vec_env(ENV_ID, 2, seed=5, env_kwargs={"episode_time_sec": 0.05})
    try:
        assert isinstance(venv, SubprocVecEnv)
        obs = venv.reset()
        assert obs.shape == (2, 4) and not np.array_equal(obs[0], obs[1])
        for _ in range(5):
            obs, rew, done, infos = venv.step(np.zeros((2, 1), dtype=np.float32))
        assert done.all() and all(i["reason"] == "time_limit" for i in infos)
        assert all(i.get("TimeLimit.truncated") for i in infos)
    finally:
        venv.close()


def test_a_non_finite_observation_is_a_sim_failure():
    """A NaN state reached past every config check ends the episode as truncated "sim_failure"."""
    from leglab.diagrams.monitors import NON_FINITE_MESSAGE
    from leglab.training.tasks.cartpole import make_env

    env = make_env()
    env.reset(seed=0)
    state = env.context.get_mutable_discrete_state_vector()
    state.SetFromVector(np.full(state.size(), np.nan))
    obs, reward, terminated, truncated, info = env.step(np.zeros(1))
    assert truncated and not terminated and info["reason"] == "sim_failure"
    assert NON_FINITE_MESSAGE in info.get("message", "") or "NaN" in info.get("message", "")


def test_episode_end_handler_is_called_once_per_episode_with_the_reason():
    ends = []
    env, _ = _toy_env(fail_above=0.5, episode_time_sec=0.05, episode_end_handler=ends.append)
    env.reset(seed=0)
    for _ in range(5):
        *_, terminated, truncated, info = env.step([0.0])
    assert (terminated, truncated, ends) == (False, True, ["time_limit"])
    env.reset(seed=1)
    done = False
    while not done:  # +1 per period: the integrator raises past 0.5, a sim_failure
        *_, terminated, truncated, info = env.step([1.0])
        done = terminated or truncated
    assert info["reason"] == "sim_failure" and ends == ["time_limit", "sim_failure"]
