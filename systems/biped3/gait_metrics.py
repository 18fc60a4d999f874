"""Gait metrics of the three-link biped study as pure functions on sampled trajectories and per-step records.

Inputs are plain arrays: times t (N,) [s], hip position/velocity (N, 2) [m, m/s], torques u (N, 2)
[N m], joint state x (N, 6) [rad, rad/s], and heel-strike records (times [s], step lengths [m]).
Nothing here simulates.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np


def _trapz(y, x) -> float:
    y = np.asarray(y, dtype=float)
    x = np.asarray(x, dtype=float)
    if len(x) < 2:
        return 0.0
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(x)))


def mean_velocity(t, x_hip) -> float:
    """Average forward hip velocity (x_end - x_start) / (t_end - t_start) [m/s]."""
    t, x_hip = np.asarray(t, float), np.asarray(x_hip, float)
    if len(t) < 2 or t[-1] <= t[0]:
        return 0.0
    return float((x_hip[-1] - x_hip[0]) / (t[-1] - t[0]))


def step_frequencies(impact_times) -> np.ndarray:
    """Per-step frequency 1 / (t_k - t_{k-1}) [steps/s] (one less than the number of impacts)."""
    dt = np.diff(np.asarray(impact_times, dtype=float))
    return 1.0 / dt[dt > 0] if len(dt) else np.zeros(0)


def step_velocities(impact_times, stance_x) -> np.ndarray:
    """Mean velocity of each step: stance-foot advance / step duration [m/s]."""
    t, x = np.asarray(impact_times, float), np.asarray(stance_x, float)
    dt = np.diff(t)
    return np.diff(x) / np.where(dt > 0, dt, np.nan) if len(t) > 1 else np.zeros(0)


def mechanical_work(t, u, x) -> float:
    """Absolute actuator work sum_i int |u_i theta_i'| dt with theta1' = q1' - q3', theta2' = q2' - q3' [J]."""
    u, x = np.asarray(u, float), np.asarray(x, float)
    rel = np.stack([x[:, 3] - x[:, 5], x[:, 4] - x[:, 5]], axis=1)
    return _trapz(np.abs(u * rel).sum(axis=1), t)


def cost_of_transport(t, u, x, x_hip, total_mass: float, g: float = 9.81) -> float:
    """Mechanical cost of transport W / (m g d) [-] (d: hip distance travelled)."""
    d = float(np.asarray(x_hip, float)[-1] - np.asarray(x_hip, float)[0])
    if d <= 1e-9:
        return float("inf")
    return mechanical_work(t, u, x) / (total_mass * g * d)


def effort_per_distance(t, u, x_hip, u_max: float = 30.0) -> float:
    """Seed eq. 13's CoT: effort / distance, effort = int sum (u_i / U_max)^2 dt / 2 [s/m]."""
    u = np.asarray(u, float)
    d = float(np.asarray(x_hip, float)[-1] - np.asarray(x_hip, float)[0])
    effort = _trapz(((u / u_max) ** 2).sum(axis=1) / 2.0, t)
    return effort / d if d > 1e-9 else float("inf")


def normalized_mean_effort(u, u_max: float = 30.0) -> float:
    """Mean over time of sum_i (u_i / U_max)^2 / 2 [-] (the study's 3.2, U_max = 30 N m)."""
    u = np.asarray(u, float)
    return float(np.mean(((u / u_max) ** 2).sum(axis=1) / 2.0)) if len(u) else 0.0


def steps_to_steady_state(values, rel_tol: float = 0.02, window: int = 3) -> int | None:
    """First step index k from which every value stays within rel_tol of the final mean.

    ``values`` is a per-step series (e.g. step length or step velocity). The reference is the mean
    of the last ``window`` values; None if the series never settles.
    """
    v = np.asarray(values, dtype=float)
    if len(v) < window + 1:
        return None
    ref = float(np.mean(v[-window:]))
    tol = rel_tol * max(abs(ref), 1e-9)
    outside = np.nonzero(np.abs(v - ref) > tol)[0]
    if len(outside) == 0:
        return 0
    k = int(outside[-1]) + 1
    return k if k < len(v) else None


def dominant_period(t, y) -> float:
    """Period of the strongest oscillation of y(t) (FFT peak, mean removed) [s]."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    dt = float(np.median(np.diff(t)))
    spectrum = np.abs(np.fft.rfft(y - y.mean()))
    freqs = np.fft.rfftfreq(len(y), dt)
    k = int(np.argmax(spectrum[1:]) + 1)
    return 1.0 / freqs[k]


def limit_cycle_spread(post_impact_states, joint: int) -> float:
    """Max distance of the post-impact points (q_j, q_j') from the last one [rad, rad/s].

    ``post_impact_states`` (K, 6) are the states right after each heel strike (a Poincare section):
    values near zero mean the (q_j, q_j') loops lie on top of each other (a limit cycle).
    """
    pts = np.asarray(post_impact_states, float)[:, [joint, joint + 3]]
    if len(pts) < 2:
        return float("nan")
    return float(np.max(np.linalg.norm(pts - pts[-1], axis=1)))


@dataclass
class GaitSummary:
    """Steady-state gait quality of one walk."""

    steps: int
    mean_velocity: float
    """[m/s] over the steady-state part (after the settling steps)."""
    step_length: float
    """[m] mean over the steady-state part."""
    step_frequency: float
    """[steps/s] mean over the steady-state part."""
    cost_of_transport: float
    """Mechanical CoT [-] over the whole walk."""
    effort_per_distance: float
    """Seed eq. 13 CoT [s/m] over the whole walk."""
    mean_abs_torque: float
    """[N m] mean of |u1| + |u2| over 2."""
    max_abs_torque: float
    """[N m]."""
    steps_to_steady_state: int | None
    """Steps before the step length settles within 2 %."""
    impact_loss_fraction: float
    """Mean fraction of kinetic energy lost per impact [-]."""

    def as_dict(self) -> dict:
        return asdict(self)


def summarize(t, x, x_hip, u, impacts, total_mass: float, g: float = 9.81, *, settle_steps: int | None = None) -> GaitSummary:
    """Summary from logs (t, x (N,6), x_hip (N,), u (N,2)) and impacts (K, 6: time, KE-, KE+, frac, length, x_St)."""
    t, x, x_hip, u = (np.asarray(a, float) for a in (t, x, x_hip, u))
    impacts = np.asarray(impacts, float)
    impacts = impacts.reshape(-1, impacts.shape[-1] if impacts.ndim == 2 else 6)[:, :6]
    k = len(impacts)
    lengths = impacts[:, 4] if k else np.zeros(0)
    settle = steps_to_steady_state(lengths) if k else None
    start = settle if settle_steps is None else settle_steps
    start = 0 if start is None else min(start, max(k - 2, 0))
    if k >= 2:
        t0, t1 = impacts[start, 0], impacts[-1, 0]
        mv = (impacts[-1, 5] - impacts[start, 5]) / (t1 - t0) if t1 > t0 else 0.0
        freq = float(np.mean(step_frequencies(impacts[start:, 0]))) if k - start >= 2 else float("nan")
        sl = float(np.mean(lengths[start + 1:])) if k - start >= 2 else float(lengths[-1])
    else:
        mv, freq, sl = mean_velocity(t, x_hip), float("nan"), float(lengths[-1]) if k else float("nan")
    return GaitSummary(
        steps=k, mean_velocity=float(mv), step_length=sl, step_frequency=freq,
        cost_of_transport=cost_of_transport(t, u, x, x_hip, total_mass, g) if len(t) > 1 else float("nan"),
        effort_per_distance=effort_per_distance(t, u, x_hip) if len(t) > 1 else float("nan"),
        mean_abs_torque=float(np.mean(np.abs(u))) if len(u) else float("nan"),
        max_abs_torque=float(np.max(np.abs(u))) if len(u) else float("nan"),
        steps_to_steady_state=settle,
        impact_loss_fraction=float(np.mean(impacts[:, 3])) if k else float("nan"))
