"""leglab/Biped3Link-v0: DDPG/TD3 torques for the three-link biped (the three-link biped study, section 2.2), and its CLI task.

Env: observation (q1, q2, q3, q1', q2', q3') [rad, rad/s] (float32); action the two torques in
[-1, 1], scaled by ``torque_limit`` [N m] inside the diagram; one agent step = one control period
(10 ms) with the action held. Reward (the study's eq. 14 and its optional terms eqs. 15-18)::

    Q = r_sp - p_t + r_su - p_zh - p_zswf - p_q1q2  [- p_effort + r_stl - p_imp - p_mimic]

    r_sp   = 0.5 min(x_hip', max_speed)        p_t    = 0.125 (q3 - torso_target)^2
    r_su   = 0.5                               p_zh   = 1.5 |z_hip - z_target|
    p_zswf = 3 z_swf                           p_q1q2 = 4 |q1 + q2|
    p_effort = w_effort sum u^2 (the study's 0.002, u in N m)
    r_stl  = w_step (length of a completed step, at its heel strike) (the study: 25)
    p_imp  = w_impact [heel strike this agent step] (the study: 0.5)
    p_mimic = w_mimic sqrt(sum (u - u_PD)^2 / 2): the seed writes actions^2 - u_PD^2 under the
              root; we use the squared difference so the term is a distance and never negative.

Termination (the study: 2.2.3): success after ``success_steps`` heel strikes (10 in training) -- reported
as *truncated* with ``info["reason"] = "success"`` so that the critic bootstraps (walking on is not a
terminal state); failure if the hip is below the ground or any |q_i| > pi/2 ("fall: ..."), or no
heel strike for ``stall_time_sec`` ("stall"); ``episode_time_sec`` -> truncated "time_limit".
Reset: a state of the PD limit cycle (sampled along one step, the phase drawn with the env's
seeded generator) plus Gaussian noise of ``reset_noise`` -- "initializing near the PD limit cycle".

    leglab train biped3 --algo td3 --steps 60000 --out runs/biped3_td3
    leglab eval biped3 --report out/ --controller pd|agent|both [--policy PATH] [--quick]
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, SimulatorConfig

from leglab.config import Check, replace_fields, validate_config
from leglab.diagrams.biped3 import (Biped3Config, fall_reason, make_biped3,
                                    simulate_walk)
from leglab.systems.biped3.pd_controller import virtual_constraint_torques
from leglab.training import sb3_runner
from leglab.training.drake_env import DrakeEnv
from leglab.training.policies import shipped_policy_dir
from leglab.training.sb3_runner import TrainConfig

ENV_ID = "leglab/Biped3Link-v0"
OBSERVATION_SPACE = gym.spaces.Box(-np.inf, np.inf, (6,), np.float32)
"""(q, q') of the biped [rad, rad/s]."""
ACTION_SPACE = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
"""The torques u1 (stance hip) and u2 (swing hip) in [-1, 1], times the torque limit."""
POLICY_DIR = shipped_policy_dir("biped3")
DEFAULT_POLICY = os.path.join(POLICY_DIR, "policy.zip")


@dataclass
class Biped3RewardConfig:
    """Weights of the study's eq. 14 (defaults: the study's standard reward) and the optional terms."""

    max_speed: float = 1.0
    """Cap of the speed reward r_sp [m/s]."""
    w_speed: float = 0.5
    """Weight of r_sp [1/(m/s)]."""
    torso_target: float = math.pi / 6
    """Torso angle target of p_t [rad] (seed pi/6)."""
    w_torso: float = 0.125
    """Weight of p_t [1/rad^2]."""
    survival: float = 0.5
    """r_su per agent step [-]."""
    z_target: float = 0.48
    """Hip height target of p_zh [m]."""
    w_hip_height: float = 1.5
    """Weight of p_zh [1/m]."""
    w_swing_height: float = 3.0
    """Weight of p_zswf [1/m]."""
    w_symmetry: float = 4.0
    """Weight of p_q1q2 [1/rad]."""
    w_effort: float = 0.0
    """Weight of p_effort [1/(N m)^2] (the study's eq. 15: 0.002)."""
    w_step: float = 0.0
    """Weight of r_stl [1/m] (the study's eq. 16: 25)."""
    w_impact: float = 0.0
    """Weight of p_imp [-] (the study's eq. 17: 0.5)."""
    w_mimic: float = 0.0
    """Weight of p_mimic [1/(N m)] (the study's eq. 18: 0.002)."""

    def validate(self, check: Check) -> None:
        check.range("max_speed", 0.0, 100.0)
        check.range("torso_target", -math.pi, math.pi)
        check.range("z_target", 0.0, 10.0)
        check.bounded("w_speed", "survival", "w_torso", "w_hip_height", "w_swing_height", "w_symmetry", "w_effort",
                      "w_step", "w_impact", "w_mimic")


@dataclass
class Biped3EnvConfig:
    """Env around the biped diagram."""

    model: Biped3Config = field(default_factory=Biped3Config)
    """Walker, PD controller (for mimic and the reset limit cycle), integrator."""
    reward: Biped3RewardConfig = field(default_factory=Biped3RewardConfig)
    """Reward weights."""
    success_steps: int = 10
    """Heel strikes that end an episode as a success (truncated, reason "success"); 0 = never."""
    episode_time_sec: float = 20.0
    """Episode time limit [s] -> truncated "time_limit"."""
    reset_noise: list[float] = field(default_factory=lambda: [0.01, 0.01, 0.01, 0.05, 0.05, 0.05])
    """Std of the noise added to the reset state, q [rad] and q' [rad/s]."""
    reset_on_limit_cycle: bool = True
    """Reset at a random phase of the PD limit cycle (False: at the walker's initial state)."""

    def validate(self, check: Check) -> None:
        check.range("success_steps", 0, 1_000_000)
        check.range("episode_time_sec", 0.1, 1e5)
        check.range("reset_noise", 0.0, 10.0)
        if len(self.reset_noise) != 6:
            check.fail("reset_noise", f"needs 6 entries (q1..q3, q1'..q3'), got {len(self.reset_noise)}")


def reward_terms(x, p_hip, v_hip, p_swf, u, u_pd, impact: bool, step_length: float,
                 cfg: Biped3RewardConfig) -> dict:
    """The reward terms (signed as they enter Q) for one agent step; sum them for the reward.

    x: (q, q') [rad, rad/s]; p_hip, v_hip, p_swf: (x, z) [m, m/s]; u, u_pd: torques [N m];
    impact: a heel strike happened during the step; step_length: its length [m] (0 if none).
    """
    q1, q2, q3 = float(x[0]), float(x[1]), float(x[2])
    u, u_pd = np.asarray(u, float), np.asarray(u_pd, float)
    return {
        "speed": cfg.w_speed * min(float(v_hip[0]), cfg.max_speed),
        "torso": -cfg.w_torso * (q3 - cfg.torso_target) ** 2,
        "survival": cfg.survival,
        "hip_height": -cfg.w_hip_height * abs(float(p_hip[1]) - cfg.z_target),
        "swing_height": -cfg.w_swing_height * float(p_swf[1]),
        "symmetry": -cfg.w_symmetry * abs(q1 + q2),
        "effort": -cfg.w_effort * float(np.sum(u ** 2)),
        "step_length": cfg.w_step * (step_length if impact else 0.0),
        "impact": -cfg.w_impact * (1.0 if impact else 0.0),
        "mimic": -cfg.w_mimic * math.sqrt(float(np.sum((u - u_pd) ** 2)) / 2.0),
    }


class Biped3Task:
    """Reward, termination and reset of one env (shares the step counter between them)."""

    def __init__(self, handles, config: Biped3EnvConfig, cycle: np.ndarray):
        self.handles = handles
        self.config = config
        self.cycle = cycle
        w = handles.walker
        self._wc = None
        self._last_steps = 0
        self.last_terms: dict = {}
        self._ports = {name: handles.diagram.GetOutputPort(name) for name in
                       ("state", "p_WHip", "v_WHip", "p_WSw", "step_count", "impact", "u")}
        self._walker = w

    def reset(self, simulator, context, rng: np.random.Generator) -> None:
        c = self.config
        if c.reset_on_limit_cycle and len(self.cycle):
            x = self.cycle[int(rng.integers(len(self.cycle)))].copy()
        else:
            x = np.concatenate([c.model.walker.initial_q, c.model.walker.initial_dq])
        x = x + rng.normal(0.0, 1.0, 6) * np.asarray(c.reset_noise, float)
        wc = self._walker.GetMyMutableContextFromRoot(context)
        self._walker.set_state(wc, x[:3], x[3:])
        apply_sim_config(simulator, c.model.sim)  # fresh integrator: same step sizes after every reset
        context.SetAccuracy(c.model.sim.accuracy)
        self._last_steps = 0
        self.last_terms = {}

    def reward(self, diagram, context) -> float:
        P = self._ports
        x = P["state"].Eval(context)
        steps = int(round(P["step_count"].Eval(context)[0]))
        impact = steps > self._last_steps
        step_length = float(P["impact"].Eval(context)[4]) if impact else 0.0
        self._last_steps = steps
        u = P["u"].Eval(context)
        u_pd = virtual_constraint_torques(x, self.config.model.pd)
        self.last_terms = reward_terms(x, P["p_WHip"].Eval(context), P["v_WHip"].Eval(context),
                                       P["p_WSw"].Eval(context), u, u_pd, impact, step_length, self.config.reward)
        return float(sum(self.last_terms.values()))

    def termination(self, diagram, context) -> str | None:
        P = self._ports
        x = P["state"].Eval(context)
        why = fall_reason(x, self.config.model.walker.biped.l1)
        if why:
            return why
        steps = int(round(P["step_count"].Eval(context)[0]))
        if self.config.success_steps and steps >= self.config.success_steps:
            return "success"
        t_last = float(P["impact"].Eval(context)[0])
        if context.get_time() - t_last > self.config.model.sim.stall_time_sec:
            return "stall"
        return None

    def info(self, diagram, context) -> dict:
        P = self._ports
        return {"steps": int(round(P["step_count"].Eval(context)[0])), "x_hip": float(P["p_WHip"].Eval(context)[0]),
                "reward_terms": dict(self.last_terms)}


def pd_limit_cycle(config: Biped3Config, *, warmup_steps: int = 8, samples: int = 40) -> np.ndarray:
    """States (q, q') sampled along one step of the PD gait after ``warmup_steps`` steps."""
    handles = make_biped3(config)
    result = simulate_walk(handles, warmup_steps + 1)
    if not result.success or len(result.impacts) < warmup_steps + 1:
        return np.zeros((0, 6))
    t, hx = result.logs["hybrid_state"]
    t0, t1 = result.impacts[warmup_steps - 1, 0], result.impacts[warmup_steps, 0]
    sel = np.nonzero((t > t0 + 1e-6) & (t < t1 - 1e-6))[0]
    idx = sel[np.linspace(0, len(sel) - 1, min(samples, len(sel))).astype(int)]
    return hx[idx, :6].copy()


def apply_sim_config(simulator, sc) -> None:
    """Error-controlled integrator of Biped3SimConfig ``sc`` (replaces the integrator)."""
    ApplySimulatorConfig(SimulatorConfig(integration_scheme=sc.integration_scheme, accuracy=sc.accuracy,
                                         max_step_size=sc.max_step_size, use_error_control=True), simulator)


def make_env(config: Biped3EnvConfig | None = None, *, meshcat=None, render_mode: str | None = None, **overrides):
    """Builds a Biped3Link DrakeEnv. ``overrides`` replace Biped3EnvConfig or Biped3RewardConfig
    fields by name (e.g. ``make_env(w_mimic=0.05, success_steps=0)``)."""
    config = config or Biped3EnvConfig()
    config = replace_fields(config, overrides, nested="reward")
    validate_config(config)
    model = config.model
    cycle = pd_limit_cycle(model) if config.reset_on_limit_cycle else np.zeros((0, 6))

    # walker + action scaling (the handles' "controller" is the Gain, output "u"); no loggers, no noise
    handles = make_biped3(dataclasses.replace(model, noise_sigma=[0.0] * 6), controller="action", meshcat=meshcat,
                          log=False)
    handles.config = model
    diagram, meshcat, visualizer = handles.diagram, handles.meshcat, handles.visualizer
    task = Biped3Task(handles, config, cycle)
    # "success" (N heel strikes) is a truncation: the critic bootstraps through it
    env = DrakeEnv(diagram, action_port="action", observation_port="state", reward=task.reward,
                   control_period_sec=model.control_period_sec, episode_time_sec=config.episode_time_sec,
                   termination=task.termination, reset_handler=task.reset, info_handler=task.info,
                   observation_space=OBSERVATION_SPACE, truncation_reasons=("success",),
                   render_mode=render_mode, meshcat=meshcat, visualizer=visualizer, handles=handles, task=task)
    apply_sim_config(env.simulator, model.sim)
    env.context.SetAccuracy(model.sim.accuracy)
    return env


# --- training: the task config of `leglab train biped3` and the behaviour-cloned PD warm start ----------
def _default_train():
    return TrainConfig(algo="td3", total_steps=60_000, out="runs/biped3", eval_every=10_000, eval_episodes=3,
                       checkpoint_every=10_000, learning_rate=1e-3, gamma=0.99, net_arch=[256, 256],
                       batch_size=256, learning_starts=2_000, action_noise=0.1, buffer_size=200_000)


def _default_train_env():
    # Training env: the study's standard reward plus the mimic-PD term (eq. 18) with a weight that
    # matters (the study's 0.002 is negligible against r_su = 0.5 with torques in N m).
    return Biped3EnvConfig(reward=Biped3RewardConfig(w_mimic=0.02))


@dataclass
class Biped3TaskConfig:
    """What ``--config`` / ``--set`` address for ``leglab train|eval biped3``."""

    train: TrainConfig = field(default_factory=_default_train)
    """Training run (see leglab.training.sb3_runner.TrainConfig)."""
    env: Biped3EnvConfig = field(default_factory=_default_train_env)
    """Environment and reward."""
    bc_init_episodes: int = 0
    """Warm start: behaviour-clone the actor on this many noisy PD episodes before TD3/DDPG (0 = off)."""
    bc_epochs: int = 60
    """Epochs of the behaviour-cloning regression (Adam, MSE on the tanh actions)."""

    def validate(self, check: Check) -> None:
        check.range("bc_init_episodes", 0, 100_000)
        check.range("bc_epochs", 1, 100_000)


def pd_demonstrations(config: Biped3EnvConfig, episodes: int, *, action_noise: float = 0.15, seed: int = 0):
    """(observations, PD actions in [-1, 1]) from env episodes driven by the PD plus Gaussian noise.

    The executed action is noisy (so the states cover the neighbourhood of the PD gait); the label
    is the clean PD action at that state.
    """
    env = make_env(config)
    pd = config.model.pd
    rng = np.random.default_rng(seed)
    obs_list, act_list = [], []
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed + ep)
        while True:
            a = np.clip(np.array(virtual_constraint_torques(obs, pd)) / pd.torque_limit, -1, 1)
            obs_list.append(obs.copy())
            act_list.append(a)
            obs, _, terminated, truncated, _ = env.step(np.clip(a + action_noise * rng.standard_normal(2), -1, 1))
            if terminated or truncated:
                break
    env.close()
    return np.asarray(obs_list, np.float32), np.asarray(act_list, np.float32)


def behaviour_clone(model, obs, act, *, epochs: int = 60, lr: float = 1e-3, batch_size: int = 256, seed: int = 0) -> float:
    """Fits ``model.actor`` (and its target) to (obs, act) by MSE; returns the final loss."""
    import torch

    torch.manual_seed(seed)
    actor = model.actor
    opt = torch.optim.Adam(actor.parameters(), lr=lr)
    o, a = torch.as_tensor(obs), torch.as_tensor(act)
    loss = torch.tensor(0.0)
    for _ in range(epochs):
        perm = torch.randperm(len(o))
        for i in range(0, len(o), batch_size):
            idx = perm[i:i + batch_size]
            loss = torch.mean((actor(o[idx]) - a[idx]) ** 2)
            opt.zero_grad()
            loss.backward()
            opt.step()
    model.actor_target.load_state_dict(actor.state_dict())
    return float(loss.detach())


def behaviour_cloned_model(config: Biped3TaskConfig, venv, tensorboard_log: str | None):
    """A fresh TD3/DDPG model whose actor is behaviour-cloned on noisy PD episodes (the warm start)."""
    t0 = time.time()
    model = sb3_runner.make_model(config.train, venv, tensorboard_log)
    obs, act = pd_demonstrations(config.env, config.bc_init_episodes, seed=config.train.seed)
    loss = behaviour_clone(model, obs, act, epochs=config.bc_epochs, seed=config.train.seed)
    print(f"behaviour cloning: {len(obs)} PD samples, {config.bc_epochs} epochs, MSE {loss:.4f} "
          f"({time.time() - t0:.0f} s)", flush=True)
    return model
