"""``leglab train|eval go2``: PPO with the asymmetric actor-critic on leglab/Go2Velocity-v0 (QRC 2024 Go2 paper).

    leglab train go2 --policy low_speed --prior tg --steps 1000000 --envs 2 --out runs/go2
    leglab eval go2 --episodes 20 --episode-sec 10 --seed 0 [--policy-file prior|PATH.zip] [--pushes N]
    leglab eval go2 --goal --seed 0 [--policy-file PATH.zip]      # the low-speed goal's four protocols, one table
"""

from __future__ import annotations

import csv
import dataclasses
import os
import time
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from leglab.config import Check, add_config_flag, load_config, resolve_config
from leglab.diagrams.go2 import PRIORS
from leglab.errors import UsageError, check_range
from leglab.examples.stats import wilson_interval
from leglab.training import checkpoints, rllib_runner, sb3_runner
from leglab.training.asymmetric_policy import AsymmetricActorCriticPolicy
from leglab.training.drake_env import DrakeEnv
from leglab.training.sb3_runner import TrainConfig
from leglab.training.tasks.go2 import (ENV_ID, POLICIES, POLICY_DIR, Go2EnvConfig, actor_observation_size,
                                       make_env)

def _default_train() -> TrainConfig:
    return TrainConfig(algo="ppo", total_steps=1_000_000, envs=2, out="runs/go2", eval_every=0,
                       checkpoint_every=20_000, net_arch=[128, 256, 128], learning_rate=1e-4, gamma=0.99,
                       batch_size=512, n_steps=1024, n_epochs=5, ent_coef=0.0, normalize_observations=True)


@dataclass
class Go2PolicyConfig:
    """The asymmetric actor-critic of the Go2 policies."""

    critic_arch: list[int] = field(default_factory=lambda: [256, 256])
    """Hidden layers of the critic (the actor's are train.net_arch; the paper: 128, 256, 128)."""
    log_std_init: float = -1.0
    """Initial log standard deviation of the Gaussian actions (std 0.37 in normalized action units)."""
    activation: str = "elu"
    """Hidden activation: elu (legged_gym) or tanh."""
    target_kl: float = 0.02
    """PPO stops an update's epochs once the approximate KL exceeds 1.5 x this (legged_gym adapts the learning
    rate to a KL of 0.01 instead); 0 = no limit."""

    def validate(self, check: Check) -> None:
        check.range("target_kl", 0.0, 1.0)
        check.range("critic_arch", 1, 65_536)
        check.range("log_std_init", -5.0, 2.0)
        check.choice("activation", ("elu", "tanh"))


def _default_env() -> Go2EnvConfig:
    env = Go2EnvConfig()
    env.locomotion.plant.time_step = 0.01  # passes the 5 ms tests too (tests/test_go2_model.py, test_go2_prior.py)
    # Falls end episodes here (the paper's locomotion policies run on): a fall costs 1 (Table 4: 0), else lying
    # down and falling early both earn the clipped 0 and the few samples of this budget teach nothing about it.
    # The stationary policy ignores it (Table 4's +1 for standing up).
    env.fall_cost = 1.0
    return env


@dataclass
class Go2TaskConfig:
    """What ``--config`` / ``--set`` address for ``leglab train|eval go2``."""

    train: TrainConfig = field(default_factory=_default_train)
    """Training run (leglab.training.sb3_runner.TrainConfig; PPO)."""
    env: Go2EnvConfig = field(default_factory=_default_env)
    """Environment, rewards and randomization (training default: 10 ms plant step)."""
    policy: Go2PolicyConfig = field(default_factory=Go2PolicyConfig)
    """The asymmetric actor-critic."""


def _env_flags(parser) -> None:
    add_config_flag(parser, "--policy", choices=POLICIES, example="low_speed",
                    to_sets=lambda v: [f"env.policy={v}"] + (["env.command_vx=[0.0, 0.0]", "env.command_vy=[0.0, 0.0]",
                                                              "env.command_wz=[0.0, 0.0]", "env.episode_time_sec=10.0"]
                                                             if v == "stationary" else []),
                    help="which of the paper's policies (env.policy; stationary also zeroes the commands, 10 s)")
    add_config_flag(parser, "--prior", choices=PRIORS, example="tg",
                    to_sets=lambda v: [f"env.locomotion.prior={v}"] + (["env.locomotion.action_scale=0.5"]
                                                                      if v == "none" else []),
                    help="trotting-generator prior under the residual, none, or the scripted recovery (stationary "
                         "policy only) (env.locomotion.prior; none also sets env.locomotion.action_scale=0.5 rad)")
    add_config_flag(parser, "--stage", type=int, choices=(1, 2), example="1",
                    to_sets=lambda v: [f"env.stage={v}"], help="training stage: Table 4/5 column (env.stage)")


def add_train_arguments(parser) -> None:
    sb3_runner.add_train_arguments(parser, default_out="runs/go2")
    _env_flags(parser)


def make_ppo(config: Go2TaskConfig, venv, tensorboard_log: str | None):
    """PPO with the asymmetric actor-critic (actor: actor_size entries; critic: all)."""
    import torch
    from stable_baselines3 import PPO

    t, p = config.train, config.policy
    actor_size = actor_observation_size(config.env)
    arch = dict(pi=[int(n) for n in t.net_arch], vf=[int(n) for n in p.critic_arch])
    kwargs = dict(actor_size=actor_size, net_arch=arch,
                  activation_fn=torch.nn.ELU if p.activation == "elu" else torch.nn.Tanh, log_std_init=p.log_std_init)
    if sb3_runner.optimizer_kwargs(t) is not None:
        kwargs["optimizer_kwargs"] = sb3_runner.optimizer_kwargs(t)
    return PPO(AsymmetricActorCriticPolicy, venv, n_steps=t.n_steps, batch_size=t.batch_size, n_epochs=t.n_epochs,
               ent_coef=0.0 if t.ent_coef is None else float(t.ent_coef), learning_rate=t.learning_rate,
               gamma=t.gamma, gae_lambda=0.95, clip_range=0.2, max_grad_norm=1.0, seed=t.seed,
               target_kl=p.target_kl if p.target_kl > 0 else None,
               tensorboard_log=tensorboard_log, verbose=0, device="cpu", policy_kwargs=kwargs)


def resume_learning_curve(path: str, steps: int) -> float:
    """Drops the rows of ``learning_curve.csv`` past ``steps`` (rollouts after the checkpoint a run resumes from:
    they are run again); the wall time [s] of the last row kept (0 when none)."""
    if not os.path.isfile(path):
        return 0.0
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    kept = [rows[0]] + [r for r in rows[1:] if int(r[0]) <= steps]
    with open(path, "w", newline="") as f:
        csv.writer(f).writerows(kept)
    return float(kept[-1][1]) if len(kept) > 1 else 0.0


def _logger_callback(out: str):
    from stable_baselines3.common.callbacks import BaseCallback

    class Go2Logger(BaseCallback):
        """reward/<term> and ends/<reason> means in TensorBoard, and learning_curve.csv (one row per rollout:
        timesteps, wall s, mean return and length of the episodes finished in it, fall fraction,
        mean velocity-tracking error)."""

        def __init__(self):
            super().__init__()
            self.returns, self.lengths, self.ends = [], [], []
            self.err = []
            self.t0 = time.time()
            self.path = os.path.join(out, "learning_curve.csv")

        def _on_training_start(self) -> None:  # a resumed run continues the curve of its checkpoint
            self.t0 = time.time() - resume_learning_curve(self.path, self.model.num_timesteps)

        def _on_step(self) -> bool:
            for info, done in zip(self.locals.get("infos", []), self.locals.get("dones", [])):
                for k, v in info.get("reward_terms", {}).items():
                    self.logger.record_mean(f"reward/{k}", float(v))
                if "command" in info:
                    e = np.asarray(info["command"][:2]) - np.asarray(info["base_velocity_B"][:2])
                    self.err.append(float(e @ e))
                if done:
                    ep = info.get("episode")
                    if ep is not None:
                        self.returns.append(float(ep["r"]))
                        self.lengths.append(int(ep["l"]))
                    self.ends.append(str(info.get("reason", "")))
            return True

        def _on_rollout_end(self) -> None:
            falls = float(np.mean([e in ("fall", "base_contact") for e in self.ends])) if self.ends else float("nan")
            for r in ("fall", "base_contact", "time_limit", "stood_up"):
                if self.ends:
                    self.logger.record(f"ends/{r}", float(np.mean([e == r for e in self.ends])))
            rmse = float(np.sqrt(np.mean(self.err))) if self.err else float("nan")
            self.logger.record("rollout/tracking_rmse_xy", rmse)
            new = not os.path.isfile(self.path)
            with open(self.path, "a", newline="") as f:
                w = csv.writer(f)
                if new:
                    w.writerow(["timesteps", "wall_s", "episodes", "mean_return", "mean_length", "fall_fraction",
                                "tracking_rmse_xy"])
                w.writerow([self.model.num_timesteps, round(time.time() - self.t0, 1), len(self.returns),
                            round(float(np.mean(self.returns)), 4) if self.returns else "",
                            round(float(np.mean(self.lengths)), 1) if self.lengths else "", round(falls, 3),
                            round(rmse, 4)])
            self.returns, self.lengths, self.ends, self.err = [], [], [], []

    return Go2Logger()


def train(args) -> int:
    config = sb3_runner.load_task_config(Go2TaskConfig, args)
    if config.train.algo != "ppo":
        raise UsageError(f"train.algo={config.train.algo!r}: go2 trains PPO only (the asymmetric actor-critic)")
    out = config.train.out
    os.makedirs(out, exist_ok=True)
    final = sb3_runner.train(config.train, ENV_ID, env_kwargs={"config": config.env}, resume=bool(args.resume),
                             task_config=config, model_factory=lambda t, venv, tb: make_ppo(config, venv, tb),
                             callbacks=[_logger_callback(out)],
                             extra_meta={"env": {"policy": config.env.policy, "prior": config.env.locomotion.prior,
                                                 "stage": config.env.stage}})
    print(f"saved {final}")
    return 0


# --- evaluation -------------------------------------------------------------------------------
SPEED_BINS = (0.0, 0.35, 0.7, 1.2, 1.7, 2.3)
"""Bins of the commanded planar speed |(vx, vy)|, m/s, for the per-bin tracking RMSE (the low-speed goal's commands
reach 1.12 m/s; the last two bins are the high-speed policy's, trained up to 2 m/s)."""


@dataclass(frozen=True)
class GoalProtocol:
    """One protocol of the low-speed goal (issue #14): terrain, episodes, their length, pushes, command."""

    name: str
    terrain: str
    episodes: int
    episode_sec: float
    pushes: int = 0
    command: tuple[float, float, float] | None = None
    """None: drawn per episode over the goal's ranges."""


GOAL_PROTOCOLS = (GoalProtocol("flat", "flat", 20, 10.0),
                  GoalProtocol("pushes", "flat", 10, 10.0, pushes=10, command=(0.3, 0.0, 0.0)),
                  GoalProtocol("stairs", "steps", 10, 8.0, command=(0.3, 0.0, 0.0)),
                  GoalProtocol("slopes", "slope", 10, 8.0, command=(0.3, 0.0, 0.0)))
"""The low-speed goal's protocols: flat ground over the goal's commands (RMSE at most 0.15 m/s, no fall); 100 random
0.1 s 50 N pushes (ten per episode) at 0.3 m/s; the 5 cm box stairs and the 0-10 deg slopes at 0.3 m/s."""

GOAL_STEP_HEIGHT_M = 0.05
"""Riser of the goal's stairs, m (whatever the policy trained on)."""
GOAL_SLOPE_DEG = (0.0, 10.0)
"""Slope magnitudes of the goal's slopes, deg."""

LOW_FRICTION = 0.25
"""Contact friction below which ``--goal`` counts falls apart: a 10 deg slope needs tan(10 deg) = 0.18 to stand."""


def add_eval_arguments(parser) -> None:
    parser.add_argument("--policy-file", metavar="PATH|prior", default=os.path.join(POLICY_DIR, "low_speed_tg.zip"),
                        help="SB3 zip of a trained Go2 policy, or 'prior' for the prior alone (zero action: the "
                             "trotting prior, or with --prior recovery the scripted recovery)")
    parser.add_argument("--episodes", type=int, default=20, help="episodes (default 20)")
    parser.add_argument("--seed", type=int, default=0, help="episode i is reset with seed + i")
    parser.add_argument("--episode-sec", type=float, default=10.0, help="episode length, s (default 10)")
    parser.add_argument("--pushes", type=int, default=0, help="random 0.1 s pushes of 50 N per episode (default 0)")
    parser.add_argument("--plots", metavar="DIR", help="write commanded vs measured velocity plots of episode 0")
    parser.add_argument("--command", metavar="VX,VY,WZ", help="one fixed command for every episode (default: drawn "
                                                              "per episode over the goal's ranges)")
    parser.add_argument("--per-episode", action="store_true",
                        help="also print each episode: its seed, command, end and randomization draw (contact "
                             "friction, added mass, payload, latency, terrain)")
    parser.add_argument("--goal", action="store_true",
                        help="run the low-speed goal's four protocols (flat 20 x 10 s over the goal's commands; 10 x 10 "
                             "s with ten 50 N pushes; 10 x 8 s on the 5 cm stairs and on 0-10 deg slopes, at 0.3 m/s) "
                             "in the evaluated config's randomization (the paper's friction: --set "
                             "'env.randomization.friction=[0.05,1.5]') and print one table; --seed is each protocol's "
                             "first seed; --episodes, --episode-sec, --pushes and --command do not apply")
    _env_flags(parser)


def parse_command(text: str) -> list[float]:
    """"vx,vy,wz" (m/s, m/s, rad/s) -> three floats; UsageError otherwise."""
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise UsageError(f"--command {text!r}: needs vx,vy,wz (m/s, m/s, rad/s), e.g. 0.5,0,0") from None
    if len(values) != 3 or not all(np.isfinite(values)):
        raise UsageError(f"--command {text!r}: needs three finite numbers vx,vy,wz")
    return values


def evaluation_env_config(config: Go2EnvConfig, episode_sec: float, pushes: int,
                          command: list[float] | None = None) -> Go2EnvConfig:
    """The goal's evaluation: vx in [-1, 1], vy in [-0.5, 0.5], wz in [-1, 1] (or one fixed ``command``), one
    command per episode, randomization as trained; a fall or base contact ends an episode and counts as a fall."""
    loco = dataclasses.replace(config.locomotion, command_count=1, push_slots=max(pushes, 0))
    ranges = dict(command_vy=[-0.5, 0.5])
    if command is not None:
        ranges = dict(command_vx=[command[0]] * 2, command_vy=[command[1]] * 2, command_wz=[command[2]] * 2)
    return dataclasses.replace(config, locomotion=loco, episode_time_sec=episode_sec, zero_command_probability=0.0,
                               idle_probability=0.0, pushes_per_episode=pushes, **ranges)


def evaluation_task_config(args) -> Go2TaskConfig:
    """The config ``leglab eval go2`` evaluates in: a policy's own run config (``config.yaml`` next to the policy
    file, or the run's for a checkpoint: it is evaluated in the env it was trained in), or the defaults for
    ``--policy-file prior``; then ``--config`` and ``--set`` on top."""
    base = None
    if args.policy_file != "prior":
        saved = checkpoints.run_config_path(args.policy_file)
        if saved is not None:
            base = load_config(Go2TaskConfig, saved)
    return resolve_config(Go2TaskConfig, args, base=base)


def evaluate(args) -> int:
    import torch

    torch.set_num_threads(1)
    prior_only = args.policy_file == "prior"
    env_config = base_config = evaluation_task_config(args).env
    check_range("--episodes", args.episodes, 1)
    check_range("--episode-sec", args.episode_sec, 1e-3)
    check_range("--pushes", args.pushes, 0)
    command = parse_command(args.command) if args.command else None
    env_config = evaluation_env_config(env_config, args.episode_sec, args.pushes, command)
    env = make_env(env_config)
    if prior_only:
        if env_config.locomotion.prior == "none":
            raise UsageError("--policy-file prior needs a prior (--prior tg, or --prior recovery for the stationary "
                             "policy); with --prior none there is none")
        act = lambda obs: np.zeros(env.action_space.shape, np.float32)  # noqa: E731
    elif rllib_runner.is_rllib_checkpoint(args.policy_file):  # a `leglab train go2 --backend rllib` run
        act = rllib_runner.load_policy_fn(args.policy_file, observation_space=env.observation_space,
                                          action_space=env.action_space)
    else:
        model = sb3_runner.load_model(args.policy_file, env)
        act = sb3_runner.policy_fn(model, vecnormalize_path(args.policy_file), deterministic=True)
    if args.goal:
        return _evaluate_goal(args, base_config, act)
    stats = run_evaluation(env, act, args.episodes, args.seed)
    print(f"{ENV_ID} {args.policy_file}  policy {env_config.policy}  prior {env_config.locomotion.prior}  "
          f"{args.episodes} episodes of {args.episode_sec:g} s, seed {args.seed}, pushes/episode {args.pushes}")
    print(format_evaluation(stats, stationary=env_config.policy == "stationary"))
    if args.per_episode:
        print(format_episodes(stats, args.seed))
    if args.plots:
        for path in write_plots(stats["trace"], args.plots):
            print(f"wrote {path}")
    return 0


def goal_env_config(config: Go2EnvConfig, protocol: GoalProtocol) -> Go2EnvConfig:
    """``config`` set up for one goal protocol (its terrain, with the goal's riser and slope range, length, pushes and
    command)."""
    config = dataclasses.replace(config, terrain=dataclasses.replace(
        config.terrain, kind=protocol.terrain, step_height_m=GOAL_STEP_HEIGHT_M, slope_deg=list(GOAL_SLOPE_DEG)))
    return evaluation_env_config(config, protocol.episode_sec, protocol.pushes,
                                 list(protocol.command) if protocol.command else None)


def _evaluate_goal(args, env_config: Go2EnvConfig, act) -> int:
    """``--goal``: every protocol of GOAL_PROTOCOLS from ``--seed``; the table, with the falls split by friction."""
    print(f"{ENV_ID} {args.policy_file}: the low-speed goal's protocols, seed {args.seed}, contact friction "
          f"{_friction_text(env_config)}")
    if args.per_episode:
        print()
    rows = []
    for protocol in GOAL_PROTOCOLS:
        env = make_env(goal_env_config(env_config, protocol))
        stats = run_evaluation(env, act, protocol.episodes, args.seed)
        if args.per_episode:
            print(f"{protocol.name}:\n{format_episodes(stats, args.seed)}\n")
        rows.append((protocol, stats["rows"]))
    print(format_goal_table(rows))
    return 0


def _friction_text(config: Go2EnvConfig) -> str:
    r = config.randomization
    if not r.enabled:
        return "1 (randomization off)"
    lo, hi = (r.contact_friction(v) for v in r.friction)
    return f"{lo:.3f}-{hi:.3f} (drawn {r.friction[0]:g}-{r.friction[1]:g}, {r.friction_combine})"


def format_goal_table(results: list[tuple[GoalProtocol, list[dict]]]) -> str:
    """Markdown: per protocol the episodes, pushes, RMSE v_xy after the first second and falls (those at contact
    friction below LOW_FRICTION apart)."""
    lines = [f"| protocol | episodes | pushes | RMSE v_xy [m/s] | falls | of them at contact friction < {LOW_FRICTION} |",
             "|---|---|---|---|---|---|"]
    for protocol, rows in results:
        falls = [r for r in rows if r["fall"]]
        low = sum(r["draw"]["friction"] < LOW_FRICTION for r in falls)
        lines.append(f"| {protocol.name} | {len(rows)} | {sum(r['pushes'] for r in rows)} | "
                     f"{_rms([r['rmse_xy'] for r in rows]):.3f} | {len(falls)} | {low} |")
    return "\n".join(lines)


def vecnormalize_path(policy_path: str) -> str | None:
    folder = os.path.dirname(os.path.abspath(policy_path))
    direct = os.path.join(folder, "vecnormalize.pkl")
    if os.path.isfile(direct):
        return direct
    ckpt = checkpoints.latest(folder)
    return ckpt.file("vecnormalize.pkl") if ckpt is not None else None


def run_evaluation(env: DrakeEnv, act, episodes: int, seed: int) -> dict:
    """Per episode: command, velocity errors after the first second, fall, pushes; plus episode 0's trace."""
    rows, trace = [], None
    for i in range(episodes):
        obs, info = env.reset(seed=seed + i)
        cmd = info["command"].copy()
        errs, falls, t_list, meas = [], False, [], []
        while True:
            obs, reward, terminated, truncated, info = env.step(act(obs))
            v = np.r_[info["base_velocity_B"][:2], info["yaw_rate"]]
            if info["time"] >= 1.0:
                errs.append(v - cmd)
            if i == 0:
                t_list.append(info["time"])
                meas.append(v)
            if terminated or truncated:
                falls = info["reason"] in ("fall", "base_contact")
                break
        e = np.array(errs) if errs else np.full((1, 3), np.nan)
        rows.append(dict(command=cmd, rmse_xy=float(np.sqrt(np.mean(np.sum(e[:, :2] ** 2, axis=1)))),
                         rmse_wz=float(np.sqrt(np.mean(e[:, 2] ** 2))), fall=falls, reason=info["reason"],
                         time=float(info["time"]), pushes=int(env.task.config.pushes_per_episode),
                         draw=dict(env.task.draw), terrain=env.task.terrain_kind))
        if i == 0:
            trace = dict(t=np.array(t_list), measured=np.array(meas), command=cmd)
    return dict(rows=rows, trace=trace)


def format_evaluation(stats: dict, stationary: bool = False) -> str:
    """The tracking table per speed bin, the episodes' end reasons and, for the stationary (recovery) policy, the
    share of episodes that stood up (95 % Wilson interval) and their mean time to stand [s]."""
    rows = stats["rows"]
    lines = ["speed bin |c_xy| m/s   episodes   RMSE v_xy (m/s)   RMSE w_z (rad/s)   falls"]
    speeds = np.array([np.linalg.norm(r["command"][:2]) for r in rows])
    for lo, hi in zip(SPEED_BINS[:-1], SPEED_BINS[1:]):
        sel = [r for r, s in zip(rows, speeds) if lo <= s < hi]
        if not sel:
            continue
        lines.append(f"[{lo:.2f}, {hi:.2f})            {len(sel):8d}   {_rms([r['rmse_xy'] for r in sel]):15.3f}   "
                     f"{_rms([r['rmse_wz'] for r in sel]):16.3f}   {sum(r['fall'] for r in sel):5d}")
    lines.append(f"overall                {len(rows):8d}   {_rms([r['rmse_xy'] for r in rows]):15.3f}   "
                 f"{_rms([r['rmse_wz'] for r in rows]):16.3f}   {sum(r['fall'] for r in rows):5d}")
    pushes = sum(r["pushes"] for r in rows)
    if pushes:
        lines.append(f"pushes {pushes}, episodes that fell {sum(r['fall'] for r in rows)}/{len(rows)}")
    ends = Counter(r["reason"] or "running" for r in rows)
    lines.append("ends: " + ", ".join(f"{reason} {n}" for reason, n in sorted(ends.items())))
    if stationary:
        up = [r["time"] for r in rows if r["reason"] == "stood_up"]
        lo, hi = wilson_interval(len(up), len(rows))
        when = f", mean time to stand {np.mean(up):.2f} s" if up else ""
        lines.append(f"stood up: {len(up)}/{len(rows)} = {100 * len(up) / len(rows):.0f} % "
                     f"[{100 * lo:.0f}, {100 * hi:.0f}] (95 % Wilson){when}")
    return "\n".join(lines)


def format_episodes(stats: dict, seed: int) -> str:
    """One line per episode: its reset seed, command, end (reason and time) and randomization draw."""
    lines = ["seed    command vx vy wz       end                RMSE v_xy   friction   mass+ kg   payload kg   "
             "latency ms   terrain"]
    for i, r in enumerate(stats["rows"]):
        d, c = r["draw"], r["command"]
        terrain = r["terrain"] + (f" {np.degrees(d['slope_rad']):.1f} deg" if "slope_rad" in d else "")
        lines.append(f"{seed + i:<7d} {c[0]:5.2f} {c[1]:5.2f} {c[2]:5.2f}     {r['reason'] or 'running':12s} "
                     f"{r['time']:5.2f} s  {r['rmse_xy']:9.3f}   {d['friction']:8.3f}   {d['added_mass_kg']:8.2f}   "
                     f"{d['payload_kg']:10.2f}   {1000 * d['latency_sec']:10.0f}   {terrain}")
    return "\n".join(lines)


def _rms(values) -> float:
    v = np.array(values, float)
    v = v[np.isfinite(v)]
    return float(np.sqrt(np.mean(v ** 2))) if len(v) else float("nan")


def write_plots(trace: dict, folder: str) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    os.makedirs(folder, exist_ok=True)
    fig, axes = plt.subplots(3, 1, figsize=(7, 6), sharex=True)
    for k, (ax, name) in enumerate(zip(axes, ("v_x (m/s)", "v_y (m/s)", "w_z (rad/s)"))):
        ax.plot(trace["t"], trace["measured"][:, k], label="measured")
        ax.axhline(trace["command"][k], color="k", ls="--", label="commanded")
        ax.set_ylabel(name)
    axes[0].legend(loc="best")
    axes[-1].set_xlabel("t (s)")
    fig.tight_layout()
    path = os.path.join(folder, "go2_velocity_tracking.png")
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return [path]
