"""Generic stable-baselines3 training, evaluation, checkpoints and resume for leglab tasks.

A task module reuses it like this::

    from leglab.training import sb3_runner as runner

    @dataclass
    class MyTaskConfig:                      # what --config / --set address
        train: runner.TrainConfig = field(default_factory=lambda: runner.TrainConfig(algo="ppo"))
        env: MyEnvConfig = field(default_factory=MyEnvConfig)   # passed as make_env(config=...)

    def add_train_arguments(parser):
        runner.add_train_arguments(parser)   # --algo --steps --envs --seed --out --resume ...

    def train(args):
        config = runner.load_task_config(MyTaskConfig, args)          # file, --set, then flags
        runner.train(config.train, "leglab/My-v0", env_kwargs={"config": config.env},
                     task_config=config)

    def evaluate(args):
        model = runner.load_model(args.policy)
        env = gymnasium.make("leglab/My-v0", config=...)              # or the task's make_env
        result = runner.evaluate(model, env, episodes=20, seed=0)
        print(result.summary())

Run directory (``TrainConfig.out``)::

    config.yaml          resolved task config (yaml_dump_typed) + train config
    checkpoint.zip       last checkpoint (SB3 model; written to a temp file, then os.replace)
    checkpoint.json      {"timesteps", "seed", "algo", "git_sha", "wall_s", ...}
    replay_buffer.pkl    off-policy algorithms (SAC, TD3, DDPG): for --resume
    vecnormalize.pkl     when TrainConfig.normalize_observations
    best.zip             best periodic-evaluation model;  final.zip  at the end
    tb/                  TensorBoard logs (rollout/*, train/*, eval/*)

Vector envs: ``envs > 1`` uses SB3 ``SubprocVecEnv``; each worker builds its env from the
registered gymnasium id (no Drake object is pickled), env *i* is seeded ``seed + i``.
``--resume`` reloads checkpoint.zip (same timestep counter), the replay buffer and the
VecNormalize statistics, and trains up to ``total_steps``.
"""

from __future__ import annotations

import dataclasses
import json
import os
import pickle
import tempfile
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import gymnasium as gym
import numpy as np

from leglab.errors import UsageError, check_choice, check_range

ALGOS = ("sac", "ppo", "td3", "ddpg")
OFF_POLICY = ("sac", "td3", "ddpg")


@dataclass
class TrainConfig:
    """Generic SB3 training run."""

    algo: str = "sac"
    """One of sac, ppo, td3, ddpg."""
    total_steps: int = 50_000
    """Environment steps in total (all vector envs together)."""
    envs: int = 1
    """Parallel environments (SubprocVecEnv when > 1)."""
    seed: int = 0
    """Root seed: torch/numpy/SB3 and env i gets seed + i."""
    eval_every: int = 10_000
    """Periodic evaluation every this many env steps (0 = never)."""
    eval_episodes: int = 5
    """Episodes per periodic evaluation."""
    checkpoint_every: int = 10_000
    """Checkpoint every this many env steps (0 = only at the end)."""
    net_arch: list[int] = field(default_factory=lambda: [64, 64])
    """Hidden layer sizes of actor and critic."""
    learning_rate: float = 1e-3
    """Adam learning rate."""
    gamma: float = 0.99
    """Discount factor."""
    batch_size: int = 256
    """Minibatch size (PPO: per gradient step)."""
    buffer_size: int = 200_000
    """Replay buffer size (off-policy)."""
    learning_starts: int = 1_000
    """Random-action steps before learning (off-policy)."""
    train_freq: int = 1
    """Env steps (per env) between gradient updates (off-policy)."""
    gradient_steps: int = 1
    """Gradient steps per update (off-policy)."""
    n_steps: int = 1024
    """Rollout length per env (PPO); a PPO batch is n_steps * envs."""
    n_epochs: int = 10
    """Epochs per PPO update."""
    ent_coef: float | None = None
    """Entropy coefficient; None: SAC tunes it ("auto"), PPO uses 0."""
    action_noise: float = 0.1
    """Gaussian exploration noise std (TD3, DDPG), in normalized action units."""
    normalize_observations: bool = False
    """Wrap the vector env in VecNormalize (observations); stats saved with checkpoints."""
    normalize_rewards: bool = False
    """Also scale rewards by the running std of the discounted return (VecNormalize norm_reward; needs
    normalize_observations). Keeps PPO's value loss O(1) so the global gradient clip does not starve the
    policy gradient when returns are in the hundreds."""
    out: str = "runs/default"
    """Run directory."""
    progress: bool = True
    """Show a tqdm progress bar."""
    torch_threads: int = 1
    """torch.set_num_threads."""

    def validate(self) -> None:
        check_choice("algo", self.algo, ALGOS)
        check_range("total_steps", self.total_steps, 1, None)
        check_range("envs", self.envs, 1, 256)
        check_range("eval_every", self.eval_every, 0, None)
        check_range("eval_episodes", self.eval_episodes, 1, None)
        check_range("checkpoint_every", self.checkpoint_every, 0, None)
        check_range("learning_rate", self.learning_rate, 0.0, 1.0)
        check_range("gamma", self.gamma, 0.0, 1.0)
        check_range("batch_size", self.batch_size, 1, None)
        check_range("torch_threads", self.torch_threads, 1, 64)
        if not self.net_arch or any(int(n) < 1 for n in self.net_arch):
            raise UsageError(f"net_arch={self.net_arch!r}: needs one or more positive layer sizes")
        if self.ent_coef is not None:
            check_range("ent_coef", self.ent_coef, 0.0, None)
        if self.normalize_rewards and not self.normalize_observations:
            raise UsageError("normalize_rewards=True needs normalize_observations=True (one VecNormalize does both)")


@dataclass
class EvalResult:
    """Outcome of ``evaluate``: returns, lengths and end reasons per episode."""

    returns: list[float]
    lengths: list[int]
    reasons: list[str]
    success_reasons: tuple[str, ...] = ("time_limit",)

    @property
    def mean_return(self) -> float:
        return float(np.mean(self.returns))

    @property
    def std_return(self) -> float:
        return float(np.std(self.returns))

    @property
    def success_rate(self) -> float:
        return float(np.mean([r in self.success_reasons for r in self.reasons]))

    @property
    def mean_length(self) -> float:
        return float(np.mean(self.lengths))

    def summary(self) -> str:
        counts: dict[str, int] = {}
        for r in self.reasons:
            counts[r] = counts.get(r, 0) + 1
        ends = ", ".join(f"{k}: {v}" for k, v in sorted(counts.items()))
        return (f"episodes {len(self.returns)}  return {self.mean_return:.2f} ± {self.std_return:.2f}  "
                f"success {100 * self.success_rate:.0f}%  length {self.mean_length:.1f} ± "
                f"{float(np.std(self.lengths)):.1f} steps  ends: {ends}")


# --- env construction (picklable: workers build their own env) -------------------------------
def _make_one(env_id: str, env_kwargs: dict) -> gym.Env:
    import leglab  # noqa: F401  registers the leglab/... ids in a fresh worker process

    env = gym.make(env_id, **env_kwargs)
    return gym.wrappers.RecordEpisodeStatistics(env)  # info["episode"] = {"r", "l", "t"} for SB3


class EnvFactory:
    """Picklable thunk ``EnvFactory(env_id, env_kwargs)()`` -> env (kwargs must pickle)."""

    def __init__(self, env_id: str, env_kwargs: dict | None = None):
        self.env_id = env_id
        self.env_kwargs = dict(env_kwargs or {})

    def __call__(self) -> gym.Env:
        return _make_one(self.env_id, self.env_kwargs)


def make_vec_env(env_id: str, n_envs: int, seed: int, env_kwargs: dict | None = None):
    """SB3 VecEnv of n_envs copies (SubprocVecEnv when n_envs > 1); env i seeded seed + i."""
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    factories = [EnvFactory(env_id, env_kwargs) for _ in range(n_envs)]
    venv = SubprocVecEnv(factories) if n_envs > 1 else DummyVecEnv(factories)
    venv.seed(seed)
    return venv


# --- models ----------------------------------------------------------------------------------
def _algo_class(algo: str):
    import stable_baselines3 as sb3

    return {"sac": sb3.SAC, "ppo": sb3.PPO, "td3": sb3.TD3, "ddpg": sb3.DDPG}[algo]


def make_model(config: TrainConfig, venv, tensorboard_log: str | None):
    """A fresh SB3 model for ``config.algo`` on ``venv``."""
    from stable_baselines3.common.noise import NormalActionNoise

    cls = _algo_class(config.algo)
    common: dict[str, Any] = dict(learning_rate=config.learning_rate, gamma=config.gamma, seed=config.seed,
                                  tensorboard_log=tensorboard_log, verbose=0, device="cpu")
    arch = [int(n) for n in config.net_arch]
    if config.algo == "ppo":
        ent = 0.0 if config.ent_coef is None else float(config.ent_coef)
        return cls("MlpPolicy", venv, n_steps=config.n_steps, batch_size=config.batch_size,
                   n_epochs=config.n_epochs, ent_coef=ent, policy_kwargs=dict(net_arch=dict(pi=arch, vf=arch)),
                   **common)
    off = dict(buffer_size=config.buffer_size, learning_starts=config.learning_starts,
               batch_size=config.batch_size, train_freq=config.train_freq, gradient_steps=config.gradient_steps,
               policy_kwargs=dict(net_arch=arch))
    if config.algo == "sac":
        ent = "auto" if config.ent_coef is None else float(config.ent_coef)
        return cls("MlpPolicy", venv, ent_coef=ent, **off, **common)
    n_act = int(np.prod(venv.action_space.shape))
    noise = NormalActionNoise(np.zeros(n_act), config.action_noise * np.ones(n_act))
    return cls("MlpPolicy", venv, action_noise=noise, **off, **common)


def load_model(path: str, env=None):
    """Loads an SB3 zip saved by this runner (algorithm read from the zip). Missing file -> UsageError."""
    if not os.path.isfile(path):
        raise UsageError(f"policy {path!r}: no such file")
    import zipfile

    try:
        with zipfile.ZipFile(path) as z:
            data = json.loads(z.read("data").decode())
    except (zipfile.BadZipFile, KeyError, ValueError):
        raise UsageError(f"policy {path!r}: not an SB3 model zip") from None
    algo = _saved_algo(data)
    if algo is None:
        module = data.get("policy_class", {}).get("__module__", "")
        raise UsageError(f"policy {path!r}: not an SB3 SAC/PPO/TD3/DDPG model (policy module {module!r})")
    return _algo_class(algo).load(path, env=env, device="cpu")


def _saved_algo(data: dict) -> str | None:
    """The algorithm of a saved model, from its policy class and hyperparameters (SB3's zip "data")."""
    module = data.get("policy_class", {}).get("__module__", "")
    if module == "stable_baselines3.sac.policies":
        return "sac"
    if module == "stable_baselines3.td3.policies":
        # DDPG is TD3 with policy_delay 1 and no target-policy smoothing (SB3's DDPG.__init__).
        ddpg = data.get("policy_delay") == 1 and data.get("target_noise_clip") == 0.0
        return "ddpg" if ddpg else "td3"
    if module == "stable_baselines3.common.policies" or (module.startswith("leglab.") and "n_epochs" in data):
        return "ppo"  # ActorCriticPolicy, or a leglab subclass of it (e.g. the hybrid policy)
    return None


def policy_fn(model, vecnormalize_path: str | None = None, *, deterministic: bool = True) -> Callable:
    """obs -> action function for ``evaluate`` (applies saved VecNormalize stats when given)."""
    norm = None
    if vecnormalize_path and os.path.isfile(vecnormalize_path):
        with open(vecnormalize_path, "rb") as f:
            norm = pickle.load(f)

    def act(obs):
        if norm is not None:
            obs = norm.normalize_obs(obs)
        action, _ = model.predict(obs, deterministic=deterministic)
        return action

    return act


def evaluate(policy, env: gym.Env, episodes: int, seed: int = 0, *, deterministic: bool = True,
             success_reasons: tuple[str, ...] = ("time_limit",), on_step: Callable | None = None) -> EvalResult:
    """Runs ``episodes`` episodes (episode i reset with seed + i) and collects returns and reasons.

    ``policy`` is an SB3 model or a function obs -> action. An episode is a success when it ends
    with ``info["reason"]`` in ``success_reasons``. ``on_step(env, obs, info)`` is called after
    every step (plots, recording).
    """
    act = policy if callable(policy) and not hasattr(policy, "predict") else policy_fn(policy, deterministic=deterministic)
    returns, lengths, reasons = [], [], []
    for i in range(episodes):
        obs, info = env.reset(seed=seed + i)
        total, n = 0.0, 0
        while True:
            obs, reward, terminated, truncated, info = env.step(act(obs))
            total += float(reward)
            n += 1
            if on_step is not None:
                on_step(env, obs, info)
            if terminated or truncated:
                break
        returns.append(total)
        lengths.append(n)
        reasons.append(str(info.get("reason", "terminated" if terminated else "truncated")))
    return EvalResult(returns, lengths, reasons, tuple(success_reasons))


# --- files -----------------------------------------------------------------------------------
def git_sha() -> str | None:
    """The repository's HEAD commit, read from .git (no subprocess); None if unavailable."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    head = os.path.join(root, ".git", "HEAD")
    try:
        with open(head) as f:
            ref = f.read().strip()
        if not ref.startswith("ref: "):
            return ref
        ref_path = os.path.join(root, ".git", ref[5:])
        if os.path.isfile(ref_path):
            with open(ref_path) as f:
                return f.read().strip()
        with open(os.path.join(root, ".git", "packed-refs")) as f:
            for line in f:
                if line.strip().endswith(ref[5:]):
                    return line.split()[0]
    except OSError:
        return None
    return None


def _atomic(path: str, write: Callable[[str], None], suffix: str = "") -> None:
    """write(tmp_path) then os.replace(tmp_path, path)."""
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".tmp_", suffix=suffix)
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def save_model(model, path: str) -> None:
    """Saves an SB3 model atomically to ``path`` (a .zip)."""
    _atomic(path, lambda tmp: model.save(tmp), suffix=".zip")


def _write_text(path: str, text: str) -> None:
    def write(tmp):
        with open(tmp, "w") as f:
            f.write(text)
    _atomic(path, write)


def save_checkpoint(model, out: str, config: TrainConfig, wall_s: float, extra: dict | None = None) -> None:
    """checkpoint.zip (+ replay_buffer.pkl, vecnormalize.pkl) and checkpoint.json, each atomic.

    checkpoint.json is written last: it names a complete checkpoint.
    """
    save_model(model, os.path.join(out, "checkpoint.zip"))
    if config.algo in OFF_POLICY:
        _atomic(os.path.join(out, "replay_buffer.pkl"), lambda tmp: model.save_replay_buffer(tmp), suffix=".pkl")
    venv = model.get_env()
    from stable_baselines3.common.vec_env import VecNormalize

    if isinstance(venv, VecNormalize):
        _atomic(os.path.join(out, "vecnormalize.pkl"), lambda tmp: venv.save(tmp), suffix=".pkl")
    meta = {"timesteps": int(model.num_timesteps), "seed": config.seed, "algo": config.algo,
            "git_sha": git_sha(), "wall_s": round(wall_s, 1), "time_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    meta.update(extra or {})
    _write_text(os.path.join(out, "checkpoint.json"), json.dumps(meta, indent=2) + "\n")


def read_checkpoint_meta(out: str) -> dict | None:
    path = os.path.join(out, "checkpoint.json")
    if not os.path.isfile(path):
        return None
    with open(path) as f:
        return json.load(f)


# --- callbacks -------------------------------------------------------------------------------
def _callbacks(config: TrainConfig, out: str, eval_env_factory: Callable[[], gym.Env] | None,
               t_start: float, wall_before: float, success_reasons: tuple[str, ...]):
    from stable_baselines3.common.callbacks import BaseCallback

    class Periodic(BaseCallback):
        """Checkpoints, periodic evaluation (eval/* in TensorBoard, best.zip) and a tqdm bar."""

        def __init__(self):
            super().__init__()
            self.next_ckpt = self.next_eval = 0
            self.bar = None
            self.eval_env = None
            self.best = -np.inf

        def _on_training_start(self) -> None:
            n = self.model.num_timesteps
            self.next_ckpt = n + config.checkpoint_every if config.checkpoint_every else None
            self.next_eval = n + config.eval_every if config.eval_every else None
            if config.progress:
                from tqdm import tqdm

                self.bar = tqdm(total=config.total_steps, initial=n, unit="step", dynamic_ncols=True,
                                desc=f"{config.algo} {os.path.basename(os.path.normpath(out))}")

        def _on_step(self) -> bool:
            n = self.model.num_timesteps
            if self.bar is not None:
                self.bar.update(n - self.bar.n)
            if self.next_eval is not None and n >= self.next_eval:
                self.next_eval += config.eval_every
                self._evaluate()
            if self.next_ckpt is not None and n >= self.next_ckpt:
                self.next_ckpt += config.checkpoint_every
                save_checkpoint(self.model, out, config, wall_before + time.time() - t_start)
            return True

        def _evaluate(self) -> None:
            if eval_env_factory is None:
                return
            if self.eval_env is None:
                self.eval_env = eval_env_factory()
            venv = self.model.get_env()
            norm = getattr(venv, "normalize_obs", None) if hasattr(venv, "obs_rms") else None

            def act(obs):
                o = norm(obs) if norm is not None else obs
                return self.model.predict(o, deterministic=True)[0]

            result = evaluate(act, self.eval_env, config.eval_episodes, seed=10_000 + config.seed,
                              success_reasons=success_reasons)
            self.logger.record("eval/mean_return", result.mean_return)
            self.logger.record("eval/success_rate", result.success_rate)
            self.logger.record("eval/mean_length", result.mean_length)
            self.logger.dump(self.model.num_timesteps)
            line = f"[{self.model.num_timesteps}] eval {result.summary()}"
            if self.bar is not None:
                self.bar.write(line)
            else:
                print(line, flush=True)
            if result.mean_return > self.best:
                self.best = result.mean_return
                save_model(self.model, os.path.join(out, "best.zip"))

        def _on_training_end(self) -> None:
            if self.bar is not None:
                self.bar.close()
            if self.eval_env is not None:
                self.eval_env.close()

    return Periodic()


# --- training --------------------------------------------------------------------------------
def normalized_vec_env(config: TrainConfig, venv, out: str, resume: bool):
    """``venv`` wrapped in VecNormalize per ``config`` (observations, and rewards with normalize_rewards):
    the statistics saved in ``out`` when resuming, fresh ones otherwise; ``venv`` itself without
    normalize_observations."""
    from stable_baselines3.common.vec_env import VecNormalize

    if not config.normalize_observations:
        return venv
    path = os.path.join(out, "vecnormalize.pkl")
    if resume:
        return VecNormalize.load(path, venv) if os.path.isfile(path) else venv
    return VecNormalize(venv, norm_obs=True, norm_reward=config.normalize_rewards, gamma=config.gamma)


def train(config: TrainConfig, env_id: str, *, env_kwargs: dict | None = None, resume: bool = False,
          task_config: Any = None, eval_env_kwargs: dict | None = None,
          success_reasons: tuple[str, ...] = ("time_limit",)) -> str:
    """Trains (or resumes) ``config.algo`` on ``env_id``; returns the path of final.zip.

    :param env_kwargs: keyword arguments of ``gymnasium.make(env_id, ...)`` for every worker
        (must pickle: plain dataclasses/numbers).
    :param resume: continue from ``config.out``/checkpoint.zip (UsageError if there is none).
    :param task_config: the task's whole config dataclass, dumped into config.yaml.
    :param eval_env_kwargs: kwargs of the evaluation env (default: env_kwargs).
    """
    import torch
    from stable_baselines3.common.utils import set_random_seed

    config.validate()
    torch.set_num_threads(config.torch_threads)
    out = config.out
    meta = read_checkpoint_meta(out) if resume else None
    if resume and (meta is None or not os.path.isfile(os.path.join(out, "checkpoint.zip"))):
        raise UsageError(f"--resume: no checkpoint in {out!r} (expected checkpoint.zip and checkpoint.json)")
    os.makedirs(out, exist_ok=True)
    _write_text(os.path.join(out, "config.yaml"), _config_yaml(config, task_config))

    set_random_seed(config.seed)
    venv = make_vec_env(env_id, config.envs, config.seed, env_kwargs)
    tb = os.path.join(out, "tb")
    venv = normalized_vec_env(config, venv, out, resume)
    if resume:
        model = _algo_class(meta["algo"]).load(os.path.join(out, "checkpoint.zip"), env=venv, device="cpu",
                                               tensorboard_log=tb)
        rb = os.path.join(out, "replay_buffer.pkl")
        if meta["algo"] in OFF_POLICY and os.path.isfile(rb):
            model.load_replay_buffer(rb)
        if meta["algo"] != config.algo:
            raise UsageError(f"--resume: checkpoint is {meta['algo']!r}, config asks for {config.algo!r}")
        wall_before = float(meta.get("wall_s", 0.0))
    else:
        model = make_model(config, venv, tb)
        wall_before = 0.0

    remaining = config.total_steps - model.num_timesteps
    t_start = time.time()
    ekw = env_kwargs if eval_env_kwargs is None else eval_env_kwargs
    eval_factory = EnvFactory(env_id, ekw) if config.eval_every else None
    callback = _callbacks(config, out, eval_factory, t_start, wall_before, success_reasons)
    try:
        if remaining > 0:
            model.learn(total_timesteps=remaining, callback=callback, reset_num_timesteps=not resume,
                        tb_log_name="run", progress_bar=False)
        save_checkpoint(model, out, config, wall_before + time.time() - t_start)
        final = os.path.join(out, "final.zip")
        save_model(model, final)
    finally:
        venv.close()
    return final


def _config_yaml(config: TrainConfig, task_config: Any) -> str:
    from pydrake.common.yaml import yaml_dump_typed

    if task_config is not None and dataclasses.is_dataclass(task_config):
        text = yaml_dump_typed(task_config)
    else:
        text = yaml_dump_typed(config)
    return f"# seed: {config.seed}  git_sha: {git_sha()}\n" + text


# --- CLI helpers -----------------------------------------------------------------------------
def add_train_arguments(parser, *, default_out: str = "runs/default") -> None:
    """Generic flags; each overrides the matching TrainConfig field when given."""
    parser.add_argument("--algo", choices=ALGOS, help="RL algorithm")
    parser.add_argument("--steps", type=positive_int, help="total environment steps (TrainConfig.total_steps)")
    parser.add_argument("--envs", type=positive_int, help="parallel environments (SubprocVecEnv when > 1)")
    parser.add_argument("--seed", type=int, help="root seed (env i gets seed + i)")
    parser.add_argument("--out", metavar="DIR", help=f"run directory (default from config, e.g. {default_out})")
    parser.add_argument("--eval-every", type=int, dest="eval_every", help="env steps between evaluations (0: none)")
    parser.add_argument("--checkpoint-every", type=int, dest="checkpoint_every", help="env steps between checkpoints")
    parser.add_argument("--resume", action="store_true", help="continue from DIR/checkpoint.zip")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def positive_int(text: str) -> int:
    import argparse

    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid int value: {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} is out of range; allowed: >= 1")
    return value


def apply_train_flags(config: TrainConfig, args) -> TrainConfig:
    """TrainConfig with the CLI flags of ``add_train_arguments`` applied (never mutates config)."""
    changes = {}
    for flag, name in (("algo", "algo"), ("steps", "total_steps"), ("envs", "envs"), ("seed", "seed"),
                       ("out", "out"), ("eval_every", "eval_every"), ("checkpoint_every", "checkpoint_every")):
        value = getattr(args, flag, None)
        if value is not None:
            changes[name] = value
    if getattr(args, "no_progress", False):
        changes["progress"] = False
    config = dataclasses.replace(config, **changes)
    config.validate()
    return config


def load_task_config(cls, args):
    """Loads a task config (with a ``train: TrainConfig`` field) from --config/--set, then flags."""
    from leglab.config import load_config

    config = load_config(cls, getattr(args, "config", None), getattr(args, "sets", ()))
    return dataclasses.replace(config, train=apply_train_flags(config.train, args))
