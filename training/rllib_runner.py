"""RLlib backend: train and evaluate any leglab task on a Ray cluster (RLlib's new API stack).

    leglab train cartpole --backend rllib --workers 2                 # a local Ray on this machine
    leglab train cartpole --backend rllib --address HOST:6379 --workers 64   # an existing Ray cluster
    leglab train cartpole --backend rllib --resume                    # continue the last checkpoint
    leglab eval cartpole --policy runs/cartpole/rllib_checkpoint      # loads it as it loads an SB3 zip

The task is the same as with the SB3 backend: the same task config dataclass (``--config``/``--set``
address ``train.*`` and ``env.*``), the same registered gymnasium id and the same reward. RLlib is given
the id itself (``"leglab:leglab/CartPole-v0"``: gymnasium imports leglab in each env runner, which
registers the ids) with ``env_config={"config": <the task's env config>}``: every env runner builds its
own Drake diagram from the id; only plain dataclasses travel to the runners, no Drake object is pickled.

Mapping of ``leglab.training.sb3_runner.TrainConfig`` onto RLlib (SB3's defaults kept where RLlib's differ):

    algo            ppo -> PPOConfig, sac -> SACConfig (td3/ddpg: not on RLlib's new API stack -> exit 2)
    total_steps     agent steps sampled, all env runners together (``num_env_steps_sampled_lifetime``)
    envs            gymnasium sub-envs per env runner when ``--workers`` is given, else the number of runners
    net_arch        ``fcnet_hiddens`` (PPO: tanh, separate value network, state-independent log std as SB3)
    n_steps         PPO batch per iteration = n_steps x runners x envs per runner (SB3: n_steps x envs)
    batch_size      PPO minibatch / SAC batch; n_epochs -> num_epochs; ent_coef -> entropy_coeff
    normalize_observations -> RLlib's MeanStdFilter connector (state in the checkpoint, synced over runners)
    normalize_rewards      -> gymnasium's NormalizeReward wrapper in each sub-env (running std of the return)
    fused_optimizer SB3 only (true -> exit 2)

Run directory (``TrainConfig.out``)::

    config.yaml               resolved task config (as the SB3 backend writes it)
    rllib_checkpoint/         ``Algorithm.save_to_path`` (written to a temp dir, then renamed)
    rllib_checkpoint.json     {"backend": "rllib", "timesteps", "seed", "algo", "git_sha", "wall_s",
                               "env_runner_nodes": Ray node id of every env runner, "env_training_states":
                               each env's curriculum state where the envs have one (restored on resume), ...}
    tb/rllib_N/               TensorBoard: rollout/ep_rew_mean, rollout/ep_len_mean, time/fps, train/*, eval/*

Torch runs one thread in every env runner (set when its env is created) and ``TrainConfig.torch_threads``
in the driver, where the learner runs. Ray is an optional extra: without it ``--backend rllib`` raises
UsageError (exit 2) saying how to install it.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import importlib
import json
import logging
import os
import shutil
import time
from dataclasses import dataclass
from types import ModuleType
from typing import Any, Callable

import gymnasium
import numpy as np

from leglab.config import Check, config_yaml, int_at_least, validate_config
from leglab.errors import ResourceUnavailable, UsageError
from leglab.training import sb3_runner
from leglab.training.sb3_runner import TrainConfig

BACKENDS = ("sb3", "rllib")
"""Training backends of ``leglab train TASK --backend``."""
RLLIB_ALGOS = ("ppo", "sac")
"""TrainConfig.algo values RLlib's new API stack trains here."""
INSTALL_HINT = "pip install 'leglab[ray]'  (that is: pip install 'ray[rllib,tune]>=2.40')"
CHECKPOINT_DIR = "rllib_checkpoint"
CHECKPOINT_META = "rllib_checkpoint.json"
MODULE_PATH = os.path.join("learner_group", "learner", "rl_module", "default_policy")
"""Where a new-API-stack Algorithm checkpoint keeps the single-agent RLModule."""
CONNECTOR_PATH = os.path.join("env_runner", "env_to_module_connector")
"""Where it keeps the env-to-module connector pipeline (observation filter state)."""


@dataclass
class ClusterConfig:
    """Where and how wide an RLlib run samples."""

    address: str | None = None
    """Ray cluster address (``HOST:PORT`` or ``auto``); None starts a local Ray on this machine."""
    workers: int = 1
    """Env runner actors (0: sample in the driver process)."""
    envs_per_worker: int = 1
    """gymnasium sub-envs stepped by each env runner (SyncVectorEnv)."""
    cpus_per_worker: float = 1.0
    """Logical CPUs reserved for each env runner (Ray resources)."""
    sample_timeout_sec: float = 600.0
    """Seconds an iteration waits for an env runner's samples before failing [s]."""

    def validate(self, check: Check) -> None:
        check.range("workers", 0, 100_000)
        check.range("envs_per_worker", 1, 1024)
        if not self.cpus_per_worker > 0:
            check.fail("cpus_per_worker", f"cpus_per_worker={self.cpus_per_worker} is out of range; allowed: > 0")
        check.range("sample_timeout_sec", 1.0, None)


def require_ray() -> ModuleType:
    """``import ray`` with RLlib and Tune, or UsageError (exit 2) saying how to install them."""
    try:
        import ray
        import ray.rllib  # noqa: F401
        import ray.tune  # noqa: F401
    except ImportError as e:
        raise UsageError(f"--backend rllib needs Ray, which is not installed ({e}); install it with: "
                         f"{INSTALL_HINT}") from None
    return ray


def rllib_env_id(env_id: str) -> str:
    """``"leglab:leglab/X-v0"``: gymnasium imports leglab (registering the ids) in a fresh env runner."""
    return env_id if ":" in env_id else f"leglab:{env_id}"


def _pin_torch_threads(**kwargs) -> None:
    """RLlib ``on_environment_created`` callback: one torch thread in every env runner."""
    import torch

    torch.set_num_threads(1)


# --- the RLlib algorithm config --------------------------------------------------------------------
def algorithm_config(train: TrainConfig, env_id: str, env_kwargs: dict | None, cluster: ClusterConfig):
    """The RLlib ``AlgorithmConfig`` (PPOConfig / SACConfig) for a leglab task's TrainConfig.

    :param env_id: the registered gymnasium id, e.g. "leglab/CartPole-v0".
    :param env_kwargs: keyword arguments of ``gymnasium.make(env_id, ...)`` (plain dataclasses).
    """
    if train.algo not in RLLIB_ALGOS:
        raise UsageError(f"train.algo={train.algo!r} is not on RLlib's new API stack here; allowed with "
                         f"--backend rllib: {', '.join(RLLIB_ALGOS)} (td3/ddpg: use --backend sb3)")
    if train.fused_optimizer:
        raise UsageError("train.fused_optimizer=true is an SB3 option; allowed with --backend rllib: false")
    validate_config(cluster)
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig

    env_config: dict[str, Any] = dict(env_kwargs or {})
    if train.normalize_rewards:
        # gymnasium.make_vec(id, wrappers=...) wraps each sub-env; RLlib passes env_config on to make_vec.
        env_config["wrappers"] = [_RewardNormalizer(train.gamma)]
    arch = [int(n) for n in train.net_arch]
    runners = max(cluster.workers, 1)
    if train.algo == "ppo":
        from ray.rllib.algorithms.ppo import PPOConfig

        config = PPOConfig().training(
            lr=train.learning_rate, gamma=train.gamma,
            train_batch_size_per_learner=train.n_steps * runners * cluster.envs_per_worker,
            minibatch_size=train.batch_size, num_epochs=train.n_epochs,
            entropy_coeff=0.0 if train.ent_coef is None else float(train.ent_coef),
            # SB3 PPO's defaults (RLlib's: lambda 1.0, clip 0.3, KL penalty on, vf clip 10, no grad clip).
            lambda_=0.95, clip_param=0.2, use_kl_loss=False, vf_loss_coeff=0.5, vf_clip_param=float("inf"),
            grad_clip=0.5)
        model = DefaultModelConfig(fcnet_hiddens=arch, fcnet_activation="tanh", vf_share_layers=False,
                                   free_log_std=True)
    else:
        from ray.rllib.algorithms.sac import SACConfig

        config = SACConfig().training(
            actor_lr=train.learning_rate, critic_lr=train.learning_rate, alpha_lr=train.learning_rate,
            gamma=train.gamma, train_batch_size_per_learner=train.batch_size, tau=0.005,
            initial_alpha=1.0 if train.ent_coef is None else float(train.ent_coef),
            num_steps_sampled_before_learning_starts=train.learning_starts,
            replay_buffer_config={"type": "EpisodeReplayBuffer", "capacity": train.buffer_size})
        model = DefaultModelConfig(fcnet_hiddens=arch, fcnet_activation="relu")
    env_to_module = None
    if train.normalize_observations:
        env_to_module = _mean_std_filter
    config = (config
              .environment(rllib_env_id(env_id), env_config=env_config, clip_actions=True)
              .env_runners(num_env_runners=cluster.workers, num_envs_per_env_runner=cluster.envs_per_worker,
                           num_cpus_per_env_runner=cluster.cpus_per_worker, gym_env_vectorize_mode="sync",
                           rollout_fragment_length="auto", sample_timeout_s=cluster.sample_timeout_sec,
                           env_to_module_connector=env_to_module)
              .rl_module(model_config=model)
              .callbacks(on_environment_created=_pin_torch_threads)
              .debugging(seed=train.seed, log_level="ERROR")
              .reporting(metrics_num_episodes_for_smoothing=20))
    return config


def _mean_std_filter(env, spaces=None, device=None):
    """env-to-module connector factory: RLlib's running mean/std observation filter (clip +-10)."""
    from ray.rllib.connectors.env_to_module import MeanStdFilter

    return MeanStdFilter(clip_by_value=10.0)


class _RewardNormalizer:
    """Picklable ``wrappers`` entry: gymnasium's NormalizeReward (SB3 VecNormalize's norm_reward rule)."""

    def __init__(self, gamma: float):
        self.gamma = gamma

    def __call__(self, env):
        return gymnasium.wrappers.NormalizeReward(env, gamma=self.gamma)


# --- Ray start / stop ------------------------------------------------------------------------------
def quiet_rllib_logs() -> None:
    """RLlib's Python loggers at ERROR (its new-API-stack and deprecation notices are not ours to act on)."""
    for name in ("ray.rllib", "ray.tune", "ray.train"):
        logging.getLogger(name).setLevel(logging.ERROR)


def init_ray(cluster: ClusterConfig) -> bool:
    """Connects to ``cluster.address`` or starts a local Ray; returns True if this call started it.

    A local Ray gets as many logical CPUs as the run asks for (env runners + 1), at least the machine's.
    """
    ray = require_ray()
    quiet_rllib_logs()
    if ray.is_initialized():
        return False
    kwargs: dict[str, Any] = dict(include_dashboard=False, log_to_driver=False, configure_logging=True,
                                  logging_level="ERROR")
    if cluster.address:
        try:
            ray.init(address=cluster.address, **kwargs)
        except (ConnectionError, ValueError, RuntimeError) as e:
            raise UsageError(f"--address {cluster.address!r}: cannot connect to a Ray cluster ({e})") from None
    else:
        need = int(np.ceil(cluster.workers * cluster.cpus_per_worker)) + 1
        try:
            # address="local": always a new node of our own. With None, Ray joins whatever cluster
            # /tmp/ray/ray_current_cluster names (another process's local Ray) and rejects num_cpus.
            ray.init(address="local", num_cpus=max(need, os.cpu_count() or 1), object_store_memory=200 * 1024**2,
                     **kwargs)
        except Exception as e:  # Ray raises a bare Exception when its local node does not come up in time
            first = (str(e).strip().splitlines() or [repr(e)])[0]
            raise ResourceUnavailable(f"a local Ray node did not start ({first}); on an overloaded machine, "
                                    "retry when it is quieter") from None
    return True


def env_runner_nodes(algo) -> list[str]:
    """The Ray node id of every remote env runner of ``algo`` (the driver's node when there are none)."""
    import ray

    group = algo.env_runner_group
    if group.num_remote_env_runners() == 0:
        return [ray.get_runtime_context().get_node_id()]
    return list(group.foreach_env_runner(_node_id, local_env_runner=False))


def _node_id(runner) -> str:
    """The Ray node id of the process ``runner`` lives in (run inside each env runner)."""
    import ray

    return ray.get_runtime_context().get_node_id()


def _torch_threads(runner) -> int:
    """torch's intra-op thread count in the process ``runner`` lives in (run inside each env runner)."""
    import torch

    return torch.get_num_threads()


def env_runner_torch_threads(algo) -> list[int]:
    """``torch.get_num_threads()`` in every remote env runner of ``algo`` (empty when there are none)."""
    group = algo.env_runner_group
    if group.num_remote_env_runners() == 0:
        return []
    return list(group.foreach_env_runner(_torch_threads, local_env_runner=False))


# --- training --------------------------------------------------------------------------------------
@dataclass
class TrainResult:
    """What ``train`` did: where the checkpoint is, how many agent steps, and where the runners ran."""

    checkpoint: str
    """Path of the last checkpoint directory."""
    timesteps: int
    """Agent steps sampled in total (all runs of this directory)."""
    env_runner_nodes: list[str]
    """Ray node id of each env runner of the last run."""
    final_return: float | None
    """Mean episode return over the last episodes reported (None: no episode ended)."""


def _lifetime_steps(result: dict) -> int:
    for source in (result, result.get("env_runners", {})):
        if "num_env_steps_sampled_lifetime" in source:
            return int(source["num_env_steps_sampled_lifetime"])
    return 0


def _scalars(tree: dict, prefix: str = "") -> dict[str, float]:
    out: dict[str, float] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(_scalars(value, name + "/"))
        elif isinstance(value, (int, float, np.floating, np.integer)) and not isinstance(value, bool):
            out[name] = float(value)
    return out


def iteration_metrics(result: dict) -> dict[str, float]:
    """SB3-style names for one ``algo.train()`` result: rollout/*, time/*, train/* (finite scalars only)."""
    runners = result.get("env_runners", {})
    metrics = {"time/total_timesteps": float(_lifetime_steps(result))}
    if "episode_return_mean" in runners and np.isfinite(runners["episode_return_mean"]):
        metrics["rollout/ep_rew_mean"] = float(runners["episode_return_mean"])
    if "episode_len_mean" in runners and np.isfinite(runners["episode_len_mean"]):
        metrics["rollout/ep_len_mean"] = float(runners["episode_len_mean"])
    learner = result.get("learners", {}).get("default_policy", {})
    for key, value in _scalars(learner).items():
        if np.isfinite(value):
            metrics[f"train/{key}"] = value
    return metrics


def save_checkpoint(algo, out: str, config: TrainConfig, timesteps: int, wall_s: float, extra: dict) -> str:
    """``algo.save_to_path`` into ``out/rllib_checkpoint`` (temp dir, then rename) and its json, written last."""
    final = os.path.join(out, CHECKPOINT_DIR)
    tmp = os.path.join(out, f".{CHECKPOINT_DIR}.tmp{os.getpid()}")
    old = os.path.join(out, f".{CHECKPOINT_DIR}.old{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    algo.save_to_path(os.path.abspath(tmp))
    if os.path.isdir(final):
        os.replace(final, old)
    os.replace(tmp, final)
    shutil.rmtree(old, ignore_errors=True)
    meta = {"backend": "rllib", "timesteps": int(timesteps), "seed": config.seed, "algo": config.algo,
            "git_sha": sb3_runner.git_sha(), "wall_s": round(wall_s, 1),
            "time_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    meta.update(extra)
    states = env_runner_training_states(algo)
    if states is not None:
        meta["env_training_states"] = states
    _write_text(os.path.join(out, CHECKPOINT_META), json.dumps(meta, indent=2) + "\n")
    return final


def _runner_training_states(runner) -> tuple[int, list[dict]]:
    """(worker index, `sb3_runner.TRAINING_STATE` of each of the runner's envs): [] when the runner has no env (the
    local runner beside remote ones) or its envs have none."""
    env = getattr(runner, "env", None)
    if env is None:
        return runner.worker_index, []
    try:
        return runner.worker_index, [dict(s) for s in env.unwrapped.call(sb3_runner.TRAINING_STATE)]
    except AttributeError:
        return runner.worker_index, []


def env_runner_training_states(algo) -> list[dict] | None:
    """The envs' `sb3_runner.TRAINING_STATE` (a curriculum's level) over all env runners, in worker order, or None
    when the envs have none: saved in the checkpoint's json (``env_training_states``) as the SB3 backend does."""
    per_runner = sorted(algo.env_runner_group.foreach_env_runner(_runner_training_states))
    states = [s for _, runner_states in per_runner for s in runner_states]
    return states or None


def _set_runner_training_states(runner, states: list[dict]) -> None:
    """Env j of the runner of rank k (remote runners 1..W are ranks 0..W-1; the local runner samples only when
    there are none) gets ``states[(k * num_envs + j) % len(states)]``."""
    env = getattr(runner, "env", None)
    if env is None:
        return
    envs = env.unwrapped.envs  # gym_env_vectorize_mode="sync": a SyncVectorEnv
    rank = max(runner.worker_index - 1, 0)
    for j, sub in enumerate(envs):
        try:
            setter = sub.get_wrapper_attr("set_training_state")
        except AttributeError:
            return
        setter(states[(rank * len(envs) + j) % len(states)])


def restore_env_runner_training_states(algo, states: list[dict] | None) -> None:
    """Gives the envs of every env runner the states `env_runner_training_states` saved (cyclically when the run now
    has more envs than it saved)."""
    if states:
        algo.env_runner_group.foreach_env_runner(functools.partial(_set_runner_training_states, states=states))


def _write_text(path: str, text: str) -> None:
    tmp = f"{path}.tmp{os.getpid()}"
    with open(tmp, "w") as f:
        f.write(text)
    os.replace(tmp, path)


def _config_yaml(config: TrainConfig, task_config: Any, env_id: str) -> str:
    body = config_yaml(task_config if dataclasses.is_dataclass(task_config) else config)
    return f"# backend: rllib  env_id: {env_id}  seed: {config.seed}  git_sha: {sb3_runner.git_sha()}\n" + body


def read_checkpoint_meta(out: str) -> dict | None:
    path = os.path.join(out, CHECKPOINT_META)
    if not os.path.isfile(path):
        return None
    with open(path) as f:
        return json.load(f)


def train(config: TrainConfig, env_id: str, *, env_kwargs: dict | None = None,
          cluster: ClusterConfig | None = None, resume: bool = False, task_config: Any = None,
          success_reasons: tuple[str, ...] = ("time_limit",), eval_env_kwargs: dict | None = None) -> TrainResult:
    """Trains (or resumes) ``config.algo`` on ``env_id`` with RLlib until ``config.total_steps`` agent steps.

    Checkpoints every ``checkpoint_every`` agent steps and at the end; evaluates the deterministic policy
    every ``eval_every`` steps in the driver (eval/* in TensorBoard). Stops Ray again if it started it.
    """
    import torch

    validate_config(config, "train.")
    cluster = cluster or ClusterConfig()
    torch.set_num_threads(config.torch_threads)
    out = config.out
    meta = read_checkpoint_meta(out) if resume else None
    checkpoint = os.path.join(out, CHECKPOINT_DIR)
    if resume and (meta is None or not os.path.isdir(checkpoint)):
        raise UsageError(f"--resume: no RLlib checkpoint in {out!r} (expected {CHECKPOINT_DIR}/ and "
                         f"{CHECKPOINT_META})")
    if meta is not None and meta.get("algo") != config.algo:
        raise UsageError(f"--resume: checkpoint is {meta.get('algo')!r}, config asks for {config.algo!r}")
    algo_config = algorithm_config(config, env_id, env_kwargs, cluster)
    os.makedirs(out, exist_ok=True)
    _write_text(os.path.join(out, "config.yaml"), _config_yaml(config, task_config, env_id))
    started = init_ray(cluster)
    algo = None
    writer = None
    bar = None
    try:
        algo = algo_config.build_algo()
        wall_before = 0.0
        offset = 0
        if resume:
            algo.restore_from_path(os.path.abspath(checkpoint))
            restore_env_runner_training_states(algo, meta.get("env_training_states"))
            wall_before = float(meta.get("wall_s", 0.0))
            offset = int(meta["timesteps"])
        nodes = env_runner_nodes(algo)
        from torch.utils.tensorboard import SummaryWriter

        writer = SummaryWriter(_next_tb_dir(os.path.join(out, "tb")))
        if config.progress:
            from tqdm import tqdm

            bar = tqdm(total=config.total_steps, initial=min(offset, config.total_steps), unit="step",
                       dynamic_ncols=True, desc=f"rllib {config.algo} {os.path.basename(os.path.normpath(out))}")
        evaluator = _Evaluator(config, env_id, env_kwargs if eval_env_kwargs is None else eval_env_kwargs,
                               success_reasons, out)
        t_start = time.time()
        steps, last_return = offset, None
        next_ckpt = steps + config.checkpoint_every if config.checkpoint_every else None
        next_eval = steps + config.eval_every if config.eval_every else None
        base = None
        extra = {"env_id": env_id, "env_runner_nodes": nodes,
                 "env_runner_torch_threads": env_runner_torch_threads(algo), "workers": cluster.workers,
                 "envs_per_worker": cluster.envs_per_worker, "address": cluster.address}
        t_iter = time.time()
        while steps < config.total_steps:
            result = algo.train()
            lifetime = _lifetime_steps(result)
            if base is None:  # restored metrics may or may not carry the lifetime counter: count our own
                base = offset - (lifetime - _iteration_steps(result)) if resume else 0
            steps = base + lifetime
            metrics = iteration_metrics(result)
            metrics["time/total_timesteps"] = float(steps)
            now = time.time()
            metrics["time/fps"] = _iteration_steps(result) / max(now - t_iter, 1e-9)
            t_iter = now
            last_return = metrics.get("rollout/ep_rew_mean", last_return)
            for key, value in metrics.items():
                writer.add_scalar(key, value, steps)
            if bar is not None:
                bar.update(min(steps, config.total_steps) - bar.n)
                if last_return is not None:
                    bar.set_postfix(ep_rew_mean=f"{last_return:.1f}")
            if next_eval is not None and steps >= next_eval:
                next_eval += config.eval_every
                evaluator(algo, steps, writer, bar)
            if next_ckpt is not None and steps >= next_ckpt and steps < config.total_steps:
                next_ckpt += config.checkpoint_every
                save_checkpoint(algo, out, config, steps, wall_before + time.time() - t_start, extra)
        path = save_checkpoint(algo, out, config, steps, wall_before + time.time() - t_start, extra)
        return TrainResult(path, steps, nodes, last_return)
    finally:
        if bar is not None:
            bar.close()
        if writer is not None:
            writer.close()
        if algo is not None:
            algo.stop()
        if started:
            import ray

            ray.shutdown()


def _iteration_steps(result: dict) -> int:
    runners = result.get("env_runners", {})
    return int(runners.get("num_env_steps_sampled", result.get("num_env_steps_sampled", 0)) or 0)


def _next_tb_dir(root: str) -> str:
    os.makedirs(root, exist_ok=True)
    n = 1 + sum(1 for name in os.listdir(root) if name.startswith("rllib_"))
    return os.path.join(root, f"rllib_{n}")


class _Evaluator:
    """Periodic deterministic evaluation in the driver (eval/* in TensorBoard, a line in the log)."""

    def __init__(self, config: TrainConfig, env_id: str, env_kwargs: dict | None,
                 success_reasons: tuple[str, ...], out: str):
        self.config, self.env_id, self.env_kwargs = config, env_id, dict(env_kwargs or {})
        self.success_reasons, self.out = success_reasons, out
        self.env = None

    def __call__(self, algo, steps: int, writer, bar) -> None:
        if self.env is None:
            self.env = gymnasium.make(self.env_id, **self.env_kwargs)
        act = policy_from_algorithm(algo)
        result = sb3_runner.evaluate(act, self.env, self.config.eval_episodes, seed=10_000 + self.config.seed,
                                     success_reasons=self.success_reasons)
        writer.add_scalar("eval/mean_return", result.mean_return, steps)
        writer.add_scalar("eval/success_rate", result.success_rate, steps)
        writer.add_scalar("eval/mean_length", result.mean_length, steps)
        line = f"[{steps}] eval {result.summary()}"
        (bar.write if bar is not None else print)(line)


# --- policies from checkpoints ---------------------------------------------------------------------
def is_rllib_checkpoint(path: str) -> bool:
    """True for a run directory holding rllib_checkpoint/ or an RLlib Algorithm checkpoint directory."""
    return os.path.isdir(path) and (os.path.isdir(os.path.join(path, CHECKPOINT_DIR))
                                    or os.path.isdir(os.path.join(path, MODULE_PATH)))


def _checkpoint_root(path: str) -> str:
    if not os.path.isdir(path):
        raise UsageError(f"policy {path!r}: no such RLlib checkpoint directory")
    if os.path.isdir(os.path.join(path, CHECKPOINT_DIR)):
        path = os.path.join(path, CHECKPOINT_DIR)
    if not os.path.isdir(os.path.join(path, MODULE_PATH)):
        raise UsageError(f"policy {path!r}: not an RLlib Algorithm checkpoint (no {MODULE_PATH}/)")
    return path


def _act_fn(module, obs_filter: Callable | None, deterministic: bool) -> Callable:
    import torch
    from ray.rllib.core.columns import Columns

    dist_cls = module.get_inference_action_dist_cls() if deterministic else module.get_exploration_action_dist_cls()
    forward = module.forward_inference if deterministic else module.forward_exploration

    def act(obs):
        x = np.asarray(obs, np.float32)
        if obs_filter is not None:
            x = np.asarray(obs_filter(x), np.float32)
        with torch.no_grad():
            out = forward({Columns.OBS: torch.from_numpy(x[None])})
        dist = dist_cls.from_logits(out[Columns.ACTION_DIST_INPUTS])
        if deterministic:
            dist = dist.to_deterministic()
        action = dist.sample()[0].numpy()
        space = module.action_space
        return np.clip(action, space.low, space.high) if hasattr(space, "low") else action

    return act


def _filter_from_pipeline(pipeline) -> Callable | None:
    """obs -> filtered obs using the MeanStdFilter of an env-to-module pipeline (None when it has none)."""
    from ray.rllib.connectors.env_to_module import MeanStdFilter

    for connector in getattr(pipeline, "connectors", []):
        if isinstance(connector, MeanStdFilter):
            if connector._filters is None:
                return None
            (single,) = connector._filters.values()
            return lambda x: single(x, update=False)
    return None


def policy_from_algorithm(algo, *, deterministic: bool = True) -> Callable:
    """obs -> action of a live Algorithm (its RLModule and observation filter, as its env runners see)."""
    module = algo.get_module()
    runner = algo.env_runner
    pipeline = getattr(runner, "_env_to_module", None) or getattr(runner, "env_to_module", None)
    obs_filter = _filter_from_pipeline(pipeline)
    return _act_fn(module, obs_filter, deterministic)


def load_policy_fn(path: str, *, deterministic: bool = True, observation_space=None, action_space=None) -> Callable:
    """obs -> action from an RLlib checkpoint (a run directory or its rllib_checkpoint/), without Ray.

    Reads the RLModule and, when training normalized observations, the MeanStdFilter statistics. Given
    spaces are checked against the module's (UsageError naming both on a mismatch).
    """
    require_ray()
    import torch
    from ray.rllib.core.rl_module.rl_module import RLModule

    quiet_rllib_logs()
    torch.set_num_threads(1)
    root = _checkpoint_root(path)

    logging.disable(logging.WARNING)  # RLlib's own deprecation notice on loading its own checkpoint format
    try:
        module = RLModule.from_checkpoint(os.path.join(root, MODULE_PATH))
    finally:
        logging.disable(logging.NOTSET)
    module.eval()
    for name, space, theirs in (("observation", observation_space, module.observation_space),
                                ("action", action_space, module.action_space)):
        if space is not None and getattr(space, "shape", None) != getattr(theirs, "shape", None):
            raise UsageError(f"policy {path!r}: trained for {name} shape {getattr(theirs, 'shape', None)}, "
                             f"this env has {space.shape}")
    obs_filter = None
    connector = os.path.join(root, CONNECTOR_PATH)
    if os.path.isdir(connector):
        from ray.rllib.connectors.env_to_module import EnvToModulePipeline

        obs_filter = _filter_from_pipeline(EnvToModulePipeline.from_checkpoint(connector))
    return _act_fn(module, obs_filter, deterministic)


# --- CLI: leglab train TASK --backend rllib ----------------------------------------------------------
def add_backend_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--backend", choices=BACKENDS, default="sb3",
                        help="training backend: sb3 (default, this machine) or rllib (Ray, local or a cluster)")


def backend_of(argv: list[str]) -> str:
    """The ``--backend`` value in ``argv`` (default sb3), read before the task's parser is built."""
    peek = argparse.ArgumentParser(add_help=False)
    peek.add_argument("--backend", default="sb3")  # no choices here: the task's parser checks them
    known, _ = peek.parse_known_args(argv)
    return known.backend


def add_rllib_arguments(parser: argparse.ArgumentParser) -> None:
    """--address, --workers, --envs-per-worker (the task's own train flags are added by the task)."""
    parser.add_argument("--address", metavar="ADDR",
                        help="Ray cluster to join (HOST:PORT or auto); default: start a local Ray")
    parser.add_argument("--workers", type=_non_negative_int, metavar="N",
                        help="RLlib env runners (default: train.envs); 0 samples in the driver")
    parser.add_argument("--envs-per-worker", type=sb3_runner.positive_int, dest="envs_per_worker", metavar="K",
                        help="gymnasium sub-envs per env runner (default 1)")


_non_negative_int = int_at_least(0)


def task_config_class(module: ModuleType) -> type:
    """The task's config dataclass: ``TASK_CONFIG`` if the module names one, else its ``*TaskConfig`` with
    ``train`` and ``env`` fields (cartpole, humanoid-footstep, biped3 follow this)."""
    cls = getattr(module, "TASK_CONFIG", None)
    if cls is not None:
        return cls
    for name, value in vars(module).items():
        if name.endswith("TaskConfig") and dataclasses.is_dataclass(value) and isinstance(value, type):
            fields = {f.name for f in dataclasses.fields(value)}
            if {"train", "env"} <= fields:
                return value
    raise UsageError(f"task module {module.__name__} has no task config (a *TaskConfig dataclass with train and "
                     f"env fields) for --backend rllib")


def load_task(module: ModuleType, args) -> Any:
    """The task config from --config/--set and the train flags, with the task's own env flags when it has them."""
    resolve = getattr(module, "_resolve_hints", None)
    if resolve is not None:
        resolve()
    config = sb3_runner.load_task_config(task_config_class(module), args)
    apply_env_flags = getattr(module, "apply_env_flags", None) or getattr(module, "_apply_env_flags", None)
    if apply_env_flags is not None:
        config = dataclasses.replace(config, env=apply_env_flags(config.env, args))
    return config


def training_module(module: ModuleType) -> ModuleType:
    """The module that defines the task's env id and config: ``module`` itself, or the module its ``train``
    comes from when the registered module re-exports it (e.g. leglab.examples.g1_one_leg)."""
    if getattr(module, "ENV_ID", None) is not None:
        return module
    origin = getattr(getattr(module, "train", None), "__module__", None)
    if origin and origin != module.__name__:
        return importlib.import_module(origin)
    return module


def train_task(module: ModuleType, args) -> int:
    """``leglab train TASK --backend rllib``: the task's config, env id and reward, trained by RLlib."""
    require_ray()
    module = training_module(module)
    config = load_task(module, args)
    env_id = getattr(module, "ENV_ID", None)
    if env_id is None:
        raise UsageError(f"task module {module.__name__} names no ENV_ID (its registered gymnasium id)")
    workers = args.workers if getattr(args, "workers", None) is not None else config.train.envs
    cluster = ClusterConfig(address=getattr(args, "address", None), workers=workers,
                            envs_per_worker=getattr(args, "envs_per_worker", None) or 1)
    success = getattr(module, "SUCCESS_REASONS", ("time_limit",))
    result = train(config.train, env_id, env_kwargs={"config": config.env}, cluster=cluster,
                   resume=bool(getattr(args, "resume", False)), task_config=config, success_reasons=success)
    where = len(set(result.env_runner_nodes))
    ret = "" if result.final_return is None else f", episode return {result.final_return:.1f}"
    print(f"saved {result.checkpoint} ({result.timesteps} agent steps, {len(result.env_runner_nodes)} env "
          f"runner(s) on {where} node(s){ret})")
    return 0
