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
import time
import zipfile
from dataclasses import dataclass, field
from typing import Any, Callable

import gymnasium as gym
import numpy as np

from leglab.config import Check, add_config_flag, config_yaml, int_at_least, load_config, resolve_config, validate_config
from leglab.errors import UsageError, WorkerFailure
from leglab.files import atomic_write
from leglab.provenance import git_sha
from leglab.training import checkpoints
from leglab.training.envs import ENV_IDS_BY_POLICY_FOLDER
from leglab.training.watched_vec_env import watch_workers

ALGOS = ("sac", "ppo", "td3", "ddpg")
OFF_POLICY = ("sac", "td3", "ddpg")
MAX_STEPS = 10_000_000_000
"""Upper bound of step counts in a config (1e10 agent steps)."""
MAX_SEED = 2**32 - 1
"""Seeds are 32-bit unsigned (numpy, SB3)."""
RESUMABLE_KEYS = ("train.total_steps", "train.progress", "train.eval_every", "train.eval_episodes",
                  "train.checkpoint_every", "train.worker_timeout_sec")
"""Config keys a --resume may change; every other key comes from the run's saved config."""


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
    keep_checkpoints: int = 2
    """Newest complete checkpoints kept (0: all of them, e.g. for a learning curve over checkpoints)."""
    init_from: str = ""
    """Warm start of a new run (e.g. fine-tuning a policy pretrained on a reduced-order model): a checkpoint folder
    (its model.zip, and vecnormalize.pkl when there is one) or a model .zip whose policy weights start this run; this
    run's own settings apply and its agent steps count from 0. Same algorithm and spaces. A resumed run continues
    from its own newest checkpoint (its saved init_from is then only a record of where it started)."""
    init_pad_observation: bool = False
    """With init_from: this run's observation is the init policy's with entries appended (e.g. privileged critic
    inputs such as a Go2's ``env.critic_heights``). Every network input layer gets zero weights for the new entries,
    so policy and value start exactly as the init's; the VecNormalize statistics get mean 0 and variance 1 for them,
    and their shared count is capped at 1e4 so that the new entries' statistics settle within about 1e4 steps. An init
    with this run's observation (e.g. a padded run, started from its own config) is a plain init."""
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
    worker_timeout_sec: float = 600.0
    """With envs > 1: the longest a vector env's worker may take to answer (one step, reset or close), s; a worker
    that dies or stays silent longer stops the run with one line naming it (``training.watched_vec_env``), the
    newest checkpoint kept for ``--resume``."""
    fused_optimizer: bool = False
    """Adam as torch's fused CPU kernel (torch >= 2.4): the same update rule in one kernel over all parameters,
    equal to the default implementation up to rounding. `leglab bench sb3` (the Ant study's Table 3 settings, on the
    shared 2-core machine): gradient steps 1.12-1.23x faster for SAC, TD3 and PPO. Off by default so that runs made
    before it repeat exactly."""

    def validate(self, check: Check) -> None:
        check.choice("algo", ALGOS)
        check.range("total_steps", 1, MAX_STEPS)
        check.range("envs", 1, 256)
        check.range("seed", 0, MAX_SEED)
        check.range("eval_every", 0, MAX_STEPS)
        check.range("eval_episodes", 1, 100_000)
        check.range("checkpoint_every", 0, MAX_STEPS)
        check.range("keep_checkpoints", 0, 1_000_000)
        check.range("worker_timeout_sec", 1.0, 1e6)
        check.range("net_arch", 1, 65_536)
        if not self.net_arch:
            check.fail("net_arch", "needs one or more positive layer sizes, e.g. [64, 64]")
        check.range("learning_rate", 1e-12, 1.0)
        check.range("gamma", 0.0, 1.0)
        check.range("buffer_size", 1, 100_000_000)
        check.range("learning_starts", 0, MAX_STEPS)
        check.range("train_freq", 1, 1_000_000)
        check.range("gradient_steps", 1, 10_000)
        check.range("n_steps", 2, 1_000_000)
        check.range("n_epochs", 1, 10_000)
        if self.algo == "ppo":
            # SB3's PPO draws minibatches from one rollout of n_steps * envs transitions.
            check.range("batch_size", 2, self.n_steps * self.envs)
        else:
            check.range("batch_size", 1, self.buffer_size)
        check.range("ent_coef", 0.0, 10.0)
        check.range("action_noise", 0.0, 10.0)
        check.range("torch_threads", 1, 64)
        if self.fused_optimizer and not fused_adam_available():
            check.fail("fused_optimizer", "needs torch >= 2.4 (fused Adam on the CPU); allowed here: false")
        if self.normalize_rewards and not self.normalize_observations:
            check.fail("normalize_rewards", "needs normalize_observations=true (one VecNormalize does both)")
        if self.init_pad_observation and not self.init_from:
            check.fail("init_pad_observation", "needs train.init_from (the policy whose observation it extends)")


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
    env = gym.make(env_id, **env_kwargs)
    return gym.wrappers.RecordEpisodeStatistics(env)  # info["episode"] = {"r", "l", "t"} for SB3


class EnvFactory:
    """Picklable thunk ``EnvFactory(env_id, env_kwargs)()`` -> env (kwargs must pickle)."""

    def __init__(self, env_id: str, env_kwargs: dict | None = None):
        self.env_id = env_id
        self.env_kwargs = dict(env_kwargs or {})

    def __call__(self) -> gym.Env:
        return _make_one(self.env_id, self.env_kwargs)


def make_vec_env(env_id: str, n_envs: int, seed: int, env_kwargs: dict | None = None,
                 worker_timeout_sec: float = 600.0):
    """SB3 VecEnv of n_envs copies (SubprocVecEnv when n_envs > 1, its workers watched: a dead or silent one raises
    ``WorkerFailure``, see ``watch_workers``); env i seeded seed + i."""
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    factories = [EnvFactory(env_id, env_kwargs) for _ in range(n_envs)]
    if n_envs > 1:
        venv = SubprocVecEnv(factories)
        watch_workers(venv, worker_timeout_sec)
    else:
        venv = DummyVecEnv(factories)
    venv.seed(seed)
    return venv


# --- models ----------------------------------------------------------------------------------
def _algo_class(algo: str):
    import stable_baselines3 as sb3

    return {"sac": sb3.SAC, "ppo": sb3.PPO, "td3": sb3.TD3, "ddpg": sb3.DDPG}[algo]


def fused_adam_available() -> bool:
    """Whether this torch has a fused Adam for CPU tensors (torch >= 2.4)."""
    import torch

    major, minor = (int(p) for p in torch.__version__.split("+")[0].split(".")[:2])
    return (major, minor) >= (2, 4)


def optimizer_kwargs(config: TrainConfig) -> dict[str, Any] | None:
    """SB3 ``policy_kwargs["optimizer_kwargs"]`` for ``config`` (None: SB3's defaults). PPO keeps SB3's Adam eps of
    1e-5 (set by its policy only when no optimizer_kwargs are given)."""
    if not config.fused_optimizer:
        return None
    return {"fused": True, **({"eps": 1e-5} if config.algo == "ppo" else {})}


def make_model(config: TrainConfig, venv, tensorboard_log: str | None):
    """A fresh SB3 model for ``config.algo`` on ``venv``."""
    from stable_baselines3.common.noise import NormalActionNoise

    cls = _algo_class(config.algo)
    common: dict[str, Any] = dict(learning_rate=config.learning_rate, gamma=config.gamma, seed=config.seed,
                                  tensorboard_log=tensorboard_log, verbose=0, device="cpu")
    arch = [int(n) for n in config.net_arch]
    opt = optimizer_kwargs(config)
    extra = {} if opt is None else {"optimizer_kwargs": opt}
    if config.algo == "ppo":
        ent = 0.0 if config.ent_coef is None else float(config.ent_coef)
        return cls("MlpPolicy", venv, n_steps=config.n_steps, batch_size=config.batch_size,
                   n_epochs=config.n_epochs, ent_coef=ent,
                   policy_kwargs=dict(net_arch=dict(pi=arch, vf=arch), **extra), **common)
    off = dict(buffer_size=config.buffer_size, learning_starts=config.learning_starts,
               batch_size=config.batch_size, train_freq=config.train_freq, gradient_steps=config.gradient_steps,
               policy_kwargs=dict(net_arch=arch, **extra))
    if config.algo == "sac":
        ent = "auto" if config.ent_coef is None else float(config.ent_coef)
        return cls("MlpPolicy", venv, ent_coef=ent, **off, **common)
    n_act = int(np.prod(venv.action_space.shape))
    noise = NormalActionNoise(np.zeros(n_act), config.action_noise * np.ones(n_act))
    return cls("MlpPolicy", venv, action_noise=noise, **off, **common)


def _read_zip_data(path: str) -> dict:
    """The "data" JSON of an SB3 zip; UsageError naming the file if it is not one."""
    if not os.path.isfile(path):
        raise UsageError(f"policy {path!r}: no such file")
    try:
        with zipfile.ZipFile(path) as z:
            data = json.loads(z.read("data").decode())
    except (zipfile.BadZipFile, KeyError, ValueError, OSError, EOFError):
        raise UsageError(f"policy {path!r}: not an SB3 model zip") from None
    if not isinstance(data, dict):
        raise UsageError(f"policy {path!r}: not an SB3 model zip")
    return data


def _space_shape(data: dict, key: str) -> tuple | None:
    space = data.get(key)
    shape = space.get("_shape") if isinstance(space, dict) else None
    return tuple(shape) if isinstance(shape, list) else None


def trained_for(path: str) -> str | None:
    """The env id a policy zip was trained for: from the ``# env_id:`` line of its run's config.yaml (next to it,
    or the run's for a checkpoint), or the shipped-policy folder it sits in; None if unknown."""
    folder = os.path.dirname(os.path.abspath(path))
    config = checkpoints.run_config_path(path)
    if config is not None:
        with open(config) as f:
            for line in f:
                if line.startswith("# ") and "env_id:" in line:
                    return line.split("env_id:", 1)[1].split()[0]

    parts = os.path.normpath(folder).split(os.sep)
    if "policies" in parts:
        tail = parts[parts.index("policies") + 1:]
        if tail:
            return ENV_IDS_BY_POLICY_FOLDER.get(tail[0])
    return None


def check_policy_spaces(path: str, observation_space: gym.Space, action_space: gym.Space,
                        data: dict | None = None) -> None:
    """UsageError unless the zip's saved observation/action spaces match the env's (by shape)."""
    data = data if data is not None else _read_zip_data(path)
    saved_obs, saved_act = _space_shape(data, "observation_space"), _space_shape(data, "action_space")
    if saved_obs is None or saved_act is None:
        raise UsageError(f"policy {path!r}: the zip records no observation/action spaces (not a usable SB3 model)")
    want_obs, want_act = tuple(observation_space.shape), tuple(action_space.shape)
    if (saved_obs, saved_act) != (want_obs, want_act):
        task = trained_for(path)
        origin = f"; it was trained for {task}" if task else ""
        raise UsageError(f"policy {path!r} has observations {saved_obs} and actions {saved_act}, this task has "
                         f"{want_obs} and {want_act}: not a policy of this task{origin}")


def load_model(path: str, env=None, *, observation_space: gym.Space | None = None,
               action_space: gym.Space | None = None, custom_objects: dict | None = None):
    """Loads an SB3 zip saved by this runner (algorithm read from the zip). A missing file, a zip that is
    not an SB3 model, or one whose spaces differ from ``env``'s (or the given spaces) -> UsageError."""
    data = _read_zip_data(path)
    algo = _saved_algo(data)
    if algo is None:
        module = data.get("policy_class", {}).get("__module__", "") if isinstance(data.get("policy_class"), dict) else ""
        raise UsageError(f"policy {path!r}: not an SB3 SAC/PPO/TD3/DDPG model (policy module {module!r})")
    if env is not None:
        observation_space, action_space = env.observation_space, env.action_space
    if observation_space is not None and action_space is not None:
        check_policy_spaces(path, observation_space, action_space, data)
    try:
        return _algo_class(algo).load(path, env=env, device="cpu", custom_objects=custom_objects)
    except (ValueError, KeyError, EOFError, OSError, RuntimeError, TypeError, AttributeError, ImportError) as e:
        raise UsageError(f"policy {path!r}: cannot load the {algo.upper()} model ({type(e).__name__})") from None


def _saved_algo(data: dict) -> str | None:
    """The algorithm of a saved model, from its policy class and hyperparameters (SB3's zip "data")."""
    policy_class = data.get("policy_class")
    module = policy_class.get("__module__", "") if isinstance(policy_class, dict) else ""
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
def save_model(model, path: str) -> None:
    """Saves an SB3 model atomically to ``path`` (a .zip)."""
    atomic_write(path, lambda tmp: model.save(tmp), suffix=".zip")


def _write_text(path: str, text: str) -> None:
    def write(tmp):
        with open(tmp, "w") as f:
            f.write(text)
    atomic_write(path, write)


TRAINING_STATE = "training_state"
"""Env method -> a JSON-able dict of the env's own state that must outlive a training process (a curriculum's level).
Envs that have it (and ``set_training_state(state)``) get it saved in every checkpoint's manifest
(``env_training_states``, one per env) and restored on resume."""


def env_training_states(venv) -> list[dict] | None:
    """``training_state()`` of every env of ``venv``, or None when its envs have none."""
    return venv.env_method(TRAINING_STATE) if venv.has_attr(TRAINING_STATE) else None


def restore_env_training_states(venv, states: list[dict] | None) -> None:
    """Gives env i ``states[i]`` (cyclically when the run now has more envs than it saved)."""
    if not states or not venv.has_attr(TRAINING_STATE):
        return
    for i in range(venv.num_envs):
        venv.env_method("set_training_state", states[i % len(states)], indices=[i])


def save_checkpoint(model, out: str, config: TrainConfig, wall_s: float, extra: dict | None = None) -> str:
    """One atomic checkpoint directory (``leglab.training.checkpoints``): model.zip, and the replay buffer
    (off-policy) and VecNormalize statistics when the run has them; the envs' `TRAINING_STATE` in the manifest.
    Returns its path."""
    from stable_baselines3.common.vec_env import VecNormalize

    parts: dict[str, Callable[[str], None]] = {"model.zip": model.save}
    if config.algo in OFF_POLICY:
        parts["replay_buffer.pkl"] = model.save_replay_buffer
    venv = model.get_env()
    if isinstance(venv, VecNormalize):
        parts["vecnormalize.pkl"] = venv.save
    meta = {"seed": config.seed, "algo": config.algo, "git_sha": git_sha(), "wall_s": round(wall_s, 1),
            "time_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    if config.algo in OFF_POLICY:
        meta["replay_buffer_transitions"] = int(model.replay_buffer.size())
    states = env_training_states(venv)
    if states is not None:
        meta["env_training_states"] = states
    meta.update(extra or {})
    return checkpoints.save(out, int(model.num_timesteps), parts, meta, keep=config.keep_checkpoints)


def load_checkpoint(out: str, venv, *, tensorboard_log: str | None, custom_objects: dict | None = None):
    """(model with replay buffer, manifest) of the newest checkpoint of run ``out``; UsageError naming the
    file when there is none or it is broken."""
    ckpt = checkpoints.latest(out)
    if ckpt is None:
        raise UsageError(f"--resume: no checkpoint in {out!r} (expected {checkpoints.folder(out)}/step_*/)")
    algo = ckpt.meta["algo"]
    if algo not in ALGOS:
        raise UsageError(f"checkpoint {ckpt.path!r}: algo {algo!r} is not one of {', '.join(ALGOS)}")
    path = ckpt.file("model.zip")
    try:
        model = _algo_class(algo).load(path, env=venv, device="cpu", tensorboard_log=tensorboard_log,
                                       custom_objects=custom_objects)
    except Exception as e:  # a model the manifest vouches for but SB3 cannot read
        raise UsageError(f"checkpoint {path!r}: cannot load the {algo.upper()} model ({type(e).__name__})") from None
    rb = ckpt.file("replay_buffer.pkl")
    if algo in OFF_POLICY and rb is not None:
        try:
            model.load_replay_buffer(rb)
        except Exception as e:
            raise UsageError(f"checkpoint {rb!r}: cannot load the replay buffer ({type(e).__name__})") from None
    return model, ckpt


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
            return True

        def _on_rollout_end(self) -> None:
            # Here (not in _on_step, which SB3 calls before it stores the step's transition) the replay
            # buffer holds exactly num_timesteps transitions: a checkpoint is one consistent state.
            n = self.model.num_timesteps
            if self.next_ckpt is not None and n >= self.next_ckpt:
                while self.next_ckpt <= n:
                    self.next_ckpt += config.checkpoint_every
                save_checkpoint(self.model, out, config, wall_before + time.time() - t_start)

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
PADDED_COUNT_CAP = 1e4
"""The VecNormalize count of a run whose observation extends its init policy's (``train.init_pad_observation``)."""


def normalized_vec_env(config: TrainConfig, venv, vecnormalize_path: str | None = None, *, pad: bool = False):
    """``venv`` wrapped in VecNormalize per ``config`` (observations, and rewards with normalize_rewards):
    the statistics of ``vecnormalize_path`` when resuming, fresh ones otherwise; ``venv`` itself without
    normalize_observations. ``pad``: the statistics are of a shorter observation that ``venv``'s extends; the new
    entries get mean 0, variance 1 and the count is capped at PADDED_COUNT_CAP."""
    from stable_baselines3.common.vec_env import VecNormalize

    if not config.normalize_observations:
        return venv
    if vecnormalize_path is not None:
        try:
            if not pad:
                return VecNormalize.load(vecnormalize_path, venv)
            with open(vecnormalize_path, "rb") as f:
                normalizer = pickle.load(f)
        except Exception as e:
            raise UsageError(f"checkpoint {vecnormalize_path!r}: cannot load the VecNormalize statistics "
                             f"({type(e).__name__})") from None
        rms, n_new = normalizer.obs_rms, venv.observation_space.shape[0]
        extra = n_new - rms.mean.shape[0]
        rms.mean = np.concatenate([rms.mean, np.zeros(extra)])
        rms.var = np.concatenate([rms.var, np.ones(extra)])
        rms.count = min(rms.count, PADDED_COUNT_CAP)
        normalizer.observation_space = venv.observation_space
        normalizer.set_venv(venv)
        return normalizer
    return VecNormalize(venv, norm_obs=True, norm_reward=config.normalize_rewards, gamma=config.gamma)


ModelFactory = Callable[[TrainConfig, Any, "str | None"], Any]
"""(train config, vector env, TensorBoard folder) -> a fresh SB3 model (default: ``make_model``)."""


def train(config: TrainConfig, env_id: str, *, env_kwargs: dict | None = None, resume: bool = False,
          task_config: Any = None, eval_env_kwargs: dict | None = None,
          success_reasons: tuple[str, ...] = ("time_limit",), model_factory: ModelFactory | None = None,
          callbacks: list | None = None, custom_objects: dict | None = None, extra_meta: dict | None = None) -> str:
    """Trains (or resumes) ``config.algo`` on ``env_id``; returns the path of final.zip.

    :param env_kwargs: keyword arguments of ``gymnasium.make(env_id, ...)`` for every worker
        (must pickle: plain dataclasses/numbers).
    :param resume: continue from the newest checkpoint of ``config.out`` (UsageError if there is none,
        or if it is broken or of another algorithm; nothing is written before these checks).
    :param task_config: the task's whole config dataclass, dumped into config.yaml.
    :param eval_env_kwargs: kwargs of the evaluation env (default: env_kwargs).
    :param model_factory: builds a fresh model (a task's own policy class, a warm start); default make_model.
    :param callbacks: extra SB3 callbacks (e.g. a task's TensorBoard logger).
    :param custom_objects: passed to SB3's ``load`` on resume.
    :param extra_meta: extra fields of every checkpoint manifest.
    """
    import torch
    from stable_baselines3.common.callbacks import CallbackList
    from stable_baselines3.common.utils import set_random_seed

    validate_config(config, "train.")
    torch.set_num_threads(config.torch_threads)
    out = config.out
    ckpt = checkpoints.latest(out) if resume else None
    init = _init_source(config) if config.init_from and not resume else None
    if resume:
        if ckpt is None:
            raise UsageError(f"--resume: no checkpoint in {out!r} (expected {checkpoints.folder(out)}/step_*/)")
        if ckpt.meta["algo"] != config.algo:
            raise UsageError(f"--resume: the checkpoint in {out!r} is {ckpt.meta['algo']!r}, the config asks for "
                             f"{config.algo!r}")
    _check_writable_dir(out, "train.out")

    set_random_seed(config.seed)
    venv = make_vec_env(env_id, config.envs, config.seed, env_kwargs, config.worker_timeout_sec)
    tb = os.path.join(out, "tb")
    try:
        stats = ckpt.file("vecnormalize.pkl") if ckpt else (init[1] if init else None)
        pad = (init is not None and config.init_pad_observation
               and check_padded_observation(init[0], venv.observation_space, venv.action_space))
        if init is not None and not pad:
            try:
                check_policy_spaces(init[0], venv.observation_space, venv.action_space)
            except UsageError as e:
                raise UsageError(f"train.init_from: {e} (an observation with entries appended to the init "
                                 f"policy's: train.init_pad_observation=true)") from None
        venv = normalized_vec_env(config, venv, stats, pad=pad)
        if ckpt is not None:
            model, _ = load_checkpoint(out, venv, tensorboard_log=tb, custom_objects=custom_objects)
            wall_before = float(ckpt.meta.get("wall_s", 0.0))
            restore_env_training_states(venv, ckpt.meta.get("env_training_states"))
        else:
            model = (model_factory or make_model)(config, venv, tb)
            if init is not None:
                load_weights(model, init[0], custom_objects, pad=pad)
            wall_before = 0.0
        _write_text(os.path.join(out, "config.yaml"), _config_yaml(config, task_config, env_id))

        remaining = config.total_steps - model.num_timesteps
        t_start = time.time()
        ekw = env_kwargs if eval_env_kwargs is None else eval_env_kwargs
        eval_factory = EnvFactory(env_id, ekw) if config.eval_every else None
        callback = CallbackList([_callbacks(config, out, eval_factory, t_start, wall_before, success_reasons)]
                                + list(callbacks or []))
        if remaining > 0:
            try:
                model.learn(total_timesteps=remaining, callback=callback, reset_num_timesteps=not resume,
                            tb_log_name="run", progress_bar=False)
            except WorkerFailure as e:
                newest = checkpoints.latest(out)
                where = (f"--resume continues from {newest.path}" if newest is not None else
                         "no checkpoint was written yet")
                raise WorkerFailure(f"training stopped at step {model.num_timesteps}: {e}; {where}") from None
        save_checkpoint(model, out, config, wall_before + time.time() - t_start, extra_meta)
        final = os.path.join(out, "final.zip")
        save_model(model, final)
    finally:
        venv.close()
    return final


def _init_source(config: TrainConfig) -> tuple[str, str | None]:
    """(model.zip, vecnormalize.pkl or None) of ``train.init_from``; UsageError naming it when it is neither a
    complete checkpoint folder nor a model zip, or is of another algorithm."""
    path = config.init_from
    if os.path.isdir(path):
        ckpt = checkpoints.read(path) if os.path.isfile(os.path.join(path, checkpoints.MANIFEST)) else None
        model = ckpt.file("model.zip") if ckpt else None
        if model is None:
            raise UsageError(f"train.init_from={path!r}: not a checkpoint folder (expected {checkpoints.MANIFEST} "
                             f"and model.zip in it)")
        stats = ckpt.file("vecnormalize.pkl")
    elif os.path.isfile(path):
        model = path
        stats = os.path.join(os.path.dirname(os.path.abspath(path)), "vecnormalize.pkl")
        stats = stats if os.path.isfile(stats) else None
    else:
        raise UsageError(f"train.init_from={path!r}: no such checkpoint folder or model zip")
    algo = _saved_algo(_read_zip_data(model))
    if algo != config.algo:
        raise UsageError(f"train.init_from={path!r}: a {algo or 'non-SB3'} model, this run trains {config.algo!r}")
    return model, stats


def check_padded_observation(path: str, observation_space: gym.Space, action_space: gym.Space) -> bool:
    """Whether the zip's observation must be padded (``train.init_pad_observation``): True when it is a shorter
    vector than ``observation_space``'s, False when it is the same (a plain init, e.g. from a run that was itself
    padded, with its config); UsageError for other observations or other actions than ``action_space``'s."""
    data = _read_zip_data(path)
    saved_obs, saved_act = _space_shape(data, "observation_space"), _space_shape(data, "action_space")
    want_obs, want_act = tuple(observation_space.shape), tuple(action_space.shape)
    if saved_act == want_act and saved_obs == want_obs:
        return False
    if (saved_act != want_act or saved_obs is None or len(saved_obs) != 1 or len(want_obs) != 1
            or saved_obs[0] > want_obs[0]):
        raise UsageError(f"train.init_pad_observation=true: the init policy {path!r} has observations {saved_obs} "
                         f"and actions {saved_act}; this run has observations {want_obs} and actions {want_act} "
                         f"(allowed: the same actions and the same or a shorter observation vector)")
    return True


def load_weights(model, path: str, custom_objects: dict | None, *, key: str = "train.init_from",
                 pad: bool = False) -> None:
    """Copies the policy parameters of the model zip at ``path`` into ``model`` (spaces checked; a network that
    does not fit -> UsageError naming ``key``). ``pad``: the model's observation appends entries to the zip's
    (``check_padded_observation``); an input layer whose input grew keeps the zip's weights for the old entries
    and gets zeros for the new ones, so the model computes what the zip's did."""
    if not pad:
        check_policy_spaces(path, model.observation_space, model.action_space)
    source = _algo_class(_saved_algo(_read_zip_data(path))).load(path, device="cpu", custom_objects=custom_objects)
    state = source.policy.state_dict()
    if pad:
        target = model.policy.state_dict()
        n_old, n_new = source.observation_space.shape[0], model.observation_space.shape[0]
        for name, value in state.items():
            want = target.get(name)
            if (want is not None and value.ndim == 2 and want.ndim == 2 and value.shape[0] == want.shape[0]
                    and (value.shape[1], want.shape[1]) == (n_old, n_new)):
                grown = want.new_zeros(want.shape)
                grown[:, :value.shape[1]] = value
                state[name] = grown
    try:
        model.policy.load_state_dict(state)
    except RuntimeError as e:
        raise UsageError(f"{key}={path!r}: its network does not fit this run's "
                         f"({str(e).splitlines()[0]})") from None


def _check_writable_dir(path: str, name: str) -> None:
    """UsageError unless ``path`` is (or can be made) a writable directory; checked before any work."""
    try:
        os.makedirs(path, exist_ok=True)
    except OSError as e:
        raise UsageError(f"{name}={path!r}: cannot create the directory ({e.strerror})") from None
    if not os.path.isdir(path) or not os.access(path, os.W_OK | os.X_OK):
        raise UsageError(f"{name}={path!r}: not a writable directory")


def _config_yaml(config: TrainConfig, task_config: Any, env_id: str) -> str:
    text = config_yaml(task_config if task_config is not None and dataclasses.is_dataclass(task_config) else config)
    return f"# env_id: {env_id}  seed: {config.seed}  git_sha: {git_sha()}\n" + text


# --- CLI helpers -----------------------------------------------------------------------------
def _train_flag(parser, option: str, key: str, help: str, type=str, example: str | None = None, **kw) -> None:
    def to_sets(value):
        return [f"train.{key}={value}"]

    add_config_flag(parser, option, to_sets=to_sets, example=example, help=f"{help} (train.{key})", type=type, **kw)


def add_train_arguments(parser, *, default_out: str = "runs/default") -> None:
    """Generic flags, each an alias of one ``train.*`` config key (applied only when given), and --resume."""
    _train_flag(parser, "--algo", "algo", "RL algorithm", choices=ALGOS, example="ppo")
    _train_flag(parser, "--steps", "total_steps", "total environment steps", type=int, example="1234")
    _train_flag(parser, "--envs", "envs", "parallel environments (SubprocVecEnv when > 1)", type=int, example="2")
    _train_flag(parser, "--seed", "seed", "root seed (env i gets seed + i)", type=int, example="7")
    _train_flag(parser, "--out", "out", f"run directory (e.g. {default_out})", metavar="DIR", example="runs/x")
    _train_flag(parser, "--eval-every", "eval_every", "env steps between evaluations (0: none)", type=int,
                example="500")
    _train_flag(parser, "--checkpoint-every", "checkpoint_every", "env steps between checkpoints", type=int,
                example="500")
    _train_flag(parser, "--init-from", "init_from", "start a new run from the weights of a checkpoint folder or "
                "model zip (a warm start, e.g. fine-tuning a pretrained policy)", metavar="PATH",
                example="runs/x/checkpoints/step_000001000")
    add_config_flag(parser, "--no-progress", to_sets=lambda _: ["train.progress=false"], example=None,
                    help="no progress bar (train.progress=false)", takes_value=False)
    parser.add_argument("--resume", action="store_true",
                        help="continue from the newest checkpoint of the run directory, with its saved config")


positive_int = int_at_least(1)
"""An argparse ``type``: an integer >= 1."""


def load_task_config(cls, args):
    """The task config (with a ``train: TrainConfig`` field) a train command line describes.

    With ``--resume`` the run's saved config.yaml is the base (so nothing that shaped the run is lost by not
    repeating it); a command-line value that contradicts it is an error, except RESUMABLE_KEYS."""
    config = resolve_config(cls, args)
    if not getattr(args, "resume", False):
        return config
    saved_path = os.path.join(config.train.out, "config.yaml")
    if not os.path.isfile(saved_path):
        raise UsageError(f"--resume: no run in {config.train.out!r} (expected {saved_path})")
    saved = load_config(cls, saved_path)
    resumed = resolve_config(cls, args, base=saved)
    for key in _differing_keys(saved, resumed):
        if key not in RESUMABLE_KEYS:
            raise UsageError(f"--resume: {key}={_get(resumed, key)!r} conflicts with the run's saved config "
                             f"({_get(saved, key)!r} in {saved_path}); resume takes the saved config")
    return resumed


def _differing_keys(a: Any, b: Any, prefix: str = "") -> list[str]:
    if dataclasses.is_dataclass(a) and dataclasses.is_dataclass(b):
        keys: list[str] = []
        for f in dataclasses.fields(a):
            keys += _differing_keys(getattr(a, f.name), getattr(b, f.name), f"{prefix}{f.name}.")
        return keys
    return [] if a == b else [prefix.rstrip(".")]


def _get(config: Any, key: str) -> Any:
    for part in key.split("."):
        config = getattr(config, part)
    return config
