"""DAgger of the model-based one-leg QP into a policy for the thesis's velocity-command task (an experiment).

    python -m leglab.examples.g1_one_leg_dagger --out out/g1_one_leg_dagger --velocity-fraction 0.03

The demonstrator is the QP acting through the agent's interface (``QpVelocityExpert``: normalized joint
velocity commands of the thesis's 10 action joints). Round 0 rolls it out with Gaussian noise on its
actions (``--noise`` times 0, 1, 2, 0, 1, 2, ... per episode: DART); every later round rolls the learner,
taking the expert's action instead with probability ``beta`` at each step (``--betas``, one per round),
labels every visited state with the expert's action, and refits on all the data so far (DAgger). Each
round prints and appends to ``OUT/rounds.csv`` the data size, the fit's loss, the rollouts' durations and
ends, and the RMS gap between the learner's and the expert's actions along them; at the end the learner
alone runs ``--eval-episodes`` held-out seeds (1000 + i) for up to ``--eval-sec`` s.

Learner: an MLP [256, 256] (ReLU) with a tanh output, the shape of an SB3 SAC actor's mean, fit by mean squared
error on the standardized observation plus the PD targets' offsets from the joint angles, q_d - q (the
integrator state the expert acts on, which the thesis's observation lacks; scaled by 5 /rad and clipped to
[-1, 1]). What it outputs (``--output``): ``velocity``, the expert's normalized velocity command itself; or
``target``, the QP's PD target offsets q* - q (scaled by 10 /rad, clipped), which a fixed last layer turns into
the velocity command as the expert does, a = clip(((q* - q) - (q_d - q)) / dt / v_cap): the network then
says where the targets should be, and its errors do not integrate into the targets step after step. With
``--clock`` the input also holds the QP schedule's clock, min(t / t_hold, 1) (t_hold: the time the lifted foot
reaches its height, 3.3 s): the expert follows a timed schedule (shift, dwell, lift), and without the clock the
same standing state has different labels at different times. With ``--base-state`` (a diagnostic: privileged
information the thesis's agent lacks) the input also holds the pelvis's projected gravity and linear velocity in
its own frame (exact, from the plant state). Saved as
``OUT/policy.pt`` (state dict, input statistics, output kind). Episodes end as the env's do (fall, support lift,
time limit ``--episode-sec``).
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
import time
from dataclasses import dataclass

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RotationMatrix

from leglab.errors import UsageError, check_range
from leglab.training.tasks.g1_one_leg import G1OneLegTaskEnvConfig, make_env
from leglab.training.tasks.g1_one_leg_expert import QpVelocityExpert

OFFSET_SCALE = 5.0
"""Target offsets q_d - q of +-1 in the learner's input [1/rad] (clipped): +-0.2 rad."""
TARGET_SCALE = 10.0
"""PD target offsets q* - q of +-1 in the ``target`` learner's output [1/rad] (clipped): +-0.1 rad, about +-100 N m
of PD torque at the env's kp of 1000 N m/rad."""
OUTPUTS = ("velocity", "target")
"""What the learner outputs (``--output``; module docstring)."""
HELD_OUT_SEED = 1000
"""First seed of the final evaluation episodes (training rollouts use ``--seed`` onwards)."""
CSV_FIELDS = ("round", "beta", "samples", "loss", "episodes", "mean_sec", "min_sec", "ends", "rms_gap")


@dataclass
class DaggerConfig:
    """One DAgger experiment."""

    out: str = "out/g1_one_leg_dagger"
    velocity_fraction: float = 0.03
    seed: int = 0
    expert_episodes: int = 10
    noise: float = 0.03
    betas: tuple[float, ...] = (0.5, 0.25, 0.1, 0.0, 0.0, 0.0)
    episodes_per_round: int = 4
    episode_sec: float = 20.0
    epochs: int = 60
    batch_size: int = 256
    learning_rate: float = 1e-3
    eval_episodes: int = 5
    eval_sec: float = 60.0
    output: str = "velocity"
    clock: bool = False
    base_state: bool = False

    def validate(self) -> None:
        if self.output not in OUTPUTS:
            raise UsageError(f"--output {self.output!r}: one of {', '.join(OUTPUTS)}")
        check_range("--velocity-fraction", self.velocity_fraction, 1e-3, 1.0)
        check_range("--expert-episodes", self.expert_episodes, 1, 10_000)
        check_range("--noise", self.noise, 0.0, 1.0)
        for beta in self.betas:
            check_range("--betas", beta, 0.0, 1.0)
        check_range("--episodes-per-round", self.episodes_per_round, 1, 10_000)
        check_range("--episode-sec", self.episode_sec, 0.02, 3600.0)
        check_range("--epochs", self.epochs, 1, 100_000)
        check_range("--batch-size", self.batch_size, 1, 1_000_000)
        check_range("--eval-episodes", self.eval_episodes, 0, 10_000)
        check_range("--eval-sec", self.eval_sec, 0.02, 3600.0)


class Learner:
    """The MLP policy (module docstring) and its input statistics."""

    def __init__(self, n_in: int, n_out: int, config: DaggerConfig):
        import torch

        torch.manual_seed(config.seed)
        self._torch = torch
        self.output = config.output
        self.net = torch.nn.Sequential(torch.nn.Linear(n_in, 256), torch.nn.ReLU(), torch.nn.Linear(256, 256),
                                       torch.nn.ReLU(), torch.nn.Linear(256, n_out), torch.nn.Tanh())
        self._optimizer = torch.optim.Adam(self.net.parameters(), lr=config.learning_rate)
        self.mean = np.zeros(n_in)
        self.std = np.ones(n_in)

    def act(self, x: np.ndarray) -> np.ndarray:
        torch = self._torch
        with torch.no_grad():
            z = torch.as_tensor(((x - self.mean) / self.std)[None], dtype=torch.float32)
            return self.net(z)[0].numpy().astype(float)

    def fit(self, inputs: np.ndarray, targets: np.ndarray, epochs: int, batch_size: int,
            rng: np.random.Generator) -> float:
        """Refits on all the data (standardized anew); returns the last epoch's mean squared error."""
        torch = self._torch
        self.mean, self.std = inputs.mean(axis=0), np.maximum(inputs.std(axis=0), 1e-3)
        x = torch.as_tensor((inputs - self.mean) / self.std, dtype=torch.float32)
        y = torch.as_tensor(np.clip(targets, -0.999, 0.999), dtype=torch.float32)
        loss_sum = 0.0
        for _ in range(epochs):
            order = torch.as_tensor(rng.permutation(len(x)))
            loss_sum = 0.0
            for start in range(0, len(x), batch_size):
                batch = order[start:start + batch_size]
                loss = ((self.net(x[batch]) - y[batch]) ** 2).mean()
                self._optimizer.zero_grad()
                loss.backward()
                self._optimizer.step()
                loss_sum += float(loss.detach()) * len(batch)
        return loss_sum / len(x)

    def save(self, path: str) -> None:
        self._torch.save({"state_dict": self.net.state_dict(), "mean": self.mean, "std": self.std,
                          "offset_scale": OFFSET_SCALE, "output": self.output, "target_scale": TARGET_SCALE}, path)


class Rollouts:
    """The env, the expert, the aggregated data and the rollout loop."""

    def __init__(self, config: DaggerConfig):
        env_config = G1OneLegTaskEnvConfig(episode_time_sec=config.episode_sec)
        env_config.model.velocity_fraction = config.velocity_fraction
        self.env = make_env(env_config)
        self.expert = QpVelocityExpert(self.env, env_config)
        self.output = config.output
        self._clock_sec = env_config.qp.balance.hold_start_sec if config.clock else None
        self._base_state = config.base_state
        self._state_port = self.env.handles.diagram.GetOutputPort("plant_state")
        self.inputs: list[np.ndarray] = []
        self.labels: list[np.ndarray] = []

    def learner_input(self, obs: np.ndarray) -> np.ndarray:
        parts = [obs, np.clip(OFFSET_SCALE * self.expert.target_offsets(), -1.0, 1.0)]
        if self._clock_sec is not None:
            parts.append([min(self.env.simulator.get_context().get_time() / self._clock_sec, 1.0)])
        if self._base_state:
            x = np.asarray(self._state_port.Eval(self.env.simulator.get_context()))
            nq = self.env.handles.plant.num_positions()
            R = RotationMatrix(Quaternion(x[:4] / np.linalg.norm(x[:4]))).matrix()
            parts += [R.T @ np.array([0.0, 0.0, -1.0]), R.T @ x[nq + 3:nq + 6]]
        return np.concatenate(parts)

    @property
    def input_size(self) -> int:
        return (self.env.observation_space.shape[0] + len(self.expert.action_actuators)
                + (self._clock_sec is not None) + 6 * self._base_state)

    def episode(self, seed: int, rng: np.random.Generator, *, learner: Learner | None = None, beta: float = 1.0,
                noise: float = 0.0, record: bool = True) -> tuple[float, str, list[np.ndarray]]:
        """(seconds, end reason, learner-minus-expert gaps in the learner's output). ``learner`` None: the expert acts
        (plus noise on its velocity command)."""
        obs, _ = self.env.reset(seed=seed)
        self.expert.reset()
        gaps = []
        while True:
            x = self.learner_input(obs)
            offsets = self.expert.pd_target_offsets()
            a_expert = self.expert.velocity_action(offsets)
            label = a_expert if self.output == "velocity" else np.clip(TARGET_SCALE * offsets, -1.0, 1.0)
            if record:
                self.inputs.append(x)
                self.labels.append(label)
            if learner is None:
                a = np.clip(a_expert + noise * rng.standard_normal(a_expert.shape), -1.0, 1.0)
            else:
                out = learner.act(x)
                gaps.append(out - label)
                a_learner = out if self.output == "velocity" else self.expert.velocity_action(out / TARGET_SCALE)
                a = a_expert if rng.uniform() < beta else a_learner
            obs, _, terminated, truncated, info = self.env.step(a)
            if terminated or truncated:
                return self.env.simulator.get_context().get_time(), str(info.get("reason")), gaps


def _summary(results: list[tuple[float, str, list]]) -> dict:
    secs = [r[0] for r in results]
    ends: dict[str, int] = {}
    for r in results:
        ends[r[1]] = ends.get(r[1], 0) + 1
    gaps = [g for r in results for g in r[2]]
    rms = np.sqrt(np.mean(np.square(gaps))) if gaps else float("nan")
    return {"episodes": len(results), "mean_sec": float(np.mean(secs)), "min_sec": float(np.min(secs)),
            "ends": " ".join(f"{k}:{v}" for k, v in sorted(ends.items())), "rms_gap": float(rms)}


def run(config: DaggerConfig, log=print) -> dict:
    """Runs the experiment (module docstring); returns the final evaluation's summary."""
    import torch

    config.validate()
    torch.set_num_threads(1)
    os.makedirs(config.out, exist_ok=True)
    rng = np.random.default_rng(config.seed)
    rollouts = Rollouts(config)
    learner = Learner(rollouts.input_size, len(rollouts.expert.action_actuators), config)
    csv_path = os.path.join(config.out, "rounds.csv")
    t0 = time.time()
    seed = config.seed
    with open(csv_path, "w", newline="") as f:
        writer = csv.DictWriter(f, CSV_FIELDS)
        writer.writeheader()
        results = []
        for e in range(config.expert_episodes):
            results.append(rollouts.episode(seed, rng, noise=config.noise * (e % 3)))
            seed += 1
        row = {"round": 0, "beta": 1.0, "samples": len(rollouts.inputs), "loss": float("nan"), **_summary(results)}
        writer.writerow(row)
        log(f"round 0 (expert, noise up to {2 * config.noise:g}): {row} ({time.time() - t0:.0f} s)")
        for k, beta in enumerate(config.betas, start=1):
            loss = learner.fit(np.array(rollouts.inputs), np.array(rollouts.labels), config.epochs,
                               config.batch_size, rng)
            results = []
            for _ in range(config.episodes_per_round):
                results.append(rollouts.episode(seed, rng, learner=learner, beta=beta))
                seed += 1
            row = {"round": k, "beta": beta, "samples": len(rollouts.inputs), "loss": loss, **_summary(results)}
            writer.writerow(row)
            f.flush()
            log(f"round {k} (beta {beta:g}): {row} ({time.time() - t0:.0f} s)")
    learner.fit(np.array(rollouts.inputs), np.array(rollouts.labels), config.epochs, config.batch_size, rng)
    learner.save(os.path.join(config.out, "policy.pt"))
    rollouts.env.episode_time_sec = config.eval_sec  # the same env, the evaluation's episode length
    final = [rollouts.episode(HELD_OUT_SEED + i, rng, learner=learner, beta=0.0, record=False)
             for i in range(config.eval_episodes)]
    summary = _summary(final) if final else {}
    log(f"learner alone, seeds {HELD_OUT_SEED}-{HELD_OUT_SEED + config.eval_episodes - 1}, "
        f"up to {config.eval_sec:g} s: {summary} ({time.time() - t0:.0f} s)")
    return summary


def _betas(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(b) for b in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected comma-separated numbers in [0, 1], e.g. 0.5,0.25,0") from None


def main(argv=None) -> int:
    d = DaggerConfig()
    p = argparse.ArgumentParser(prog="python -m leglab.examples.g1_one_leg_dagger", description=__doc__.split("\n")[0])
    p.add_argument("--out", default=d.out)
    p.add_argument("--velocity-fraction", type=float, default=d.velocity_fraction)
    p.add_argument("--seed", type=int, default=d.seed)
    p.add_argument("--expert-episodes", type=int, default=d.expert_episodes)
    p.add_argument("--noise", type=float, default=d.noise)
    p.add_argument("--betas", type=_betas, default=d.betas)
    p.add_argument("--episodes-per-round", type=int, default=d.episodes_per_round)
    p.add_argument("--episode-sec", type=float, default=d.episode_sec)
    p.add_argument("--epochs", type=int, default=d.epochs)
    p.add_argument("--eval-episodes", type=int, default=d.eval_episodes)
    p.add_argument("--eval-sec", type=float, default=d.eval_sec)
    p.add_argument("--output", choices=OUTPUTS, default=d.output,
                   help="the learner outputs the velocity command, or the QP's PD target offsets (module docstring)")
    p.add_argument("--clock", action="store_true", help="the QP schedule's clock in the learner's input")
    p.add_argument("--base-state", action="store_true",
                   help="the pelvis's projected gravity and linear velocity in the learner's input (privileged)")
    a = p.parse_args(argv)
    config = DaggerConfig(out=a.out, velocity_fraction=a.velocity_fraction, seed=a.seed,
                          expert_episodes=a.expert_episodes, noise=a.noise, betas=a.betas,
                          episodes_per_round=a.episodes_per_round, episode_sec=a.episode_sec, epochs=a.epochs,
                          eval_episodes=a.eval_episodes, eval_sec=a.eval_sec, output=a.output,
                          clock=a.clock, base_state=a.base_state)
    try:
        run(config)
    except UsageError as e:
        print(f"g1_one_leg_dagger: error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
