"""Linear inverted pendulum (LIP) math used by IS-MPC, per horizontal axis.

Model (one axis, dynamic extension: the ZMP is a state, its velocity the input)::

    d/dt [c, cdot, z] = [[0, 1, 0], [eta^2, 0, -eta^2], [0, 0, 0]] [c, cdot, z] + [0, 0, 1] zdot,
    eta = sqrt(g / h)

c: CoM position (m), cdot: CoM velocity (m/s), z: ZMP position (m), zdot: ZMP velocity (m/s),
h: CoM height above the ZMP plane (m), g: gravity (m/s^2).

With zdot held constant over a sampling interval dt the exact discretisation is
``x+ = A_d x + B_d zdot`` with (ch = cosh(eta dt), sh = sinh(eta dt))::

    A_d = [[ch, sh/eta, 1-ch], [eta sh, ch, -eta sh], [0, 0, 1]],  B_d = [dt - sh/eta, 1 - ch, dt]

Divergent component of motion (DCM / "unstable component"): ``x_u = c + cdot/eta``; it obeys
``d/dt x_u = eta (x_u - z)``. Its bounded solution is ``x_u(t) = eta int_t^inf e^{-eta(s-t)} z(s) ds``,
which, integrated by parts with zdot piecewise constant on intervals of length dt, gives the IS-MPC
stability condition (Scianca et al., IEEE T-RO 2020)::

    x_u(t_k) - z(t_k) = sum_{i>=0} w_i zdot_{k+i},   w_i = e^{-eta i dt} (1 - e^{-eta dt}) / eta
"""

from __future__ import annotations

import numpy as np

GRAVITY = 9.81
"""Gravity magnitude used by the LIP, m/s^2."""


def lip_eta(h: float, g: float = GRAVITY) -> float:
    """Natural frequency eta = sqrt(g / h) of the LIP, 1/s (h in m)."""
    return float(np.sqrt(g / h))


def lip_continuous_matrices(eta: float) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of the continuous dynamic-extension LIP for one axis: state [c, cdot, z], input zdot."""
    A = np.array([[0.0, 1.0, 0.0], [eta**2, 0.0, -(eta**2)], [0.0, 0.0, 0.0]])
    B = np.array([0.0, 0.0, 1.0])
    return A, B


def lip_discrete_matrices(eta: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation (A_d (3x3), B_d (3,)) for a sampling interval dt (s)."""
    ch, sh = np.cosh(eta * dt), np.sinh(eta * dt)
    A = np.array([[ch, sh / eta, 1.0 - ch], [eta * sh, ch, -eta * sh], [0.0, 0.0, 1.0]])
    B = np.array([dt - sh / eta, 1.0 - ch, dt])
    return A, B


def lip_closed_form(x0: np.ndarray, zdot: float, eta: float, t: float | np.ndarray) -> np.ndarray:
    """State [c, cdot, z] at time(s) t from x0 = [c0, cdot0, z0] with constant ZMP velocity zdot.

    Returns shape (3,) for scalar t, (len(t), 3) for an array.
    """
    t = np.asarray(t, dtype=float)
    c0, v0, z0 = x0
    e0, de0 = c0 - z0, v0 - zdot  # e = c - z obeys e'' = eta^2 e
    ch, sh = np.cosh(eta * t), np.sinh(eta * t)
    z = z0 + zdot * t
    c = z + e0 * ch + de0 / eta * sh
    v = zdot + e0 * eta * sh + de0 * ch
    return np.stack([c, v, z], axis=-1)


def lip_predict(x0: np.ndarray, zdots: np.ndarray, eta: float, dt: float) -> np.ndarray:
    """States (len(zdots)+1, 3) of the discrete LIP from x0 under the ZMP velocity sequence zdots."""
    A, B = lip_discrete_matrices(eta, dt)
    out = np.empty((len(zdots) + 1, 3))
    out[0] = x0
    for k, u in enumerate(zdots):
        out[k + 1] = A @ out[k] + B * u
    return out


def com_acceleration(c: np.ndarray, z: np.ndarray, eta: float) -> np.ndarray:
    """LIP CoM acceleration eta^2 (c - z), m/s^2 (elementwise)."""
    return eta**2 * (np.asarray(c) - np.asarray(z))


def divergent_component(c: np.ndarray, cdot: np.ndarray, eta: float) -> np.ndarray:
    """x_u = c + cdot / eta (m), the LIP's unstable (divergent) component of motion."""
    return np.asarray(c) + np.asarray(cdot) / eta


def stability_weights(eta: float, dt: float, n: int) -> np.ndarray:
    """w_i = e^{-eta i dt} (1 - e^{-eta dt}) / eta for i = 0..n-1 (s): weight of zdot_{k+i} in x_u - z."""
    return np.exp(-eta * dt * np.arange(n)) * (1.0 - np.exp(-eta * dt)) / eta


def bounded_divergent_component(z0: float, zdots: np.ndarray, eta: float, dt: float, tail: float = 0.0) -> float:
    """x_u that keeps the CoM bounded for the ZMP z0 + piecewise-linear motion zdots (then tail).

    ``tail`` is the contribution sum_{i>=n} w_i zdot_i of the samples after the given ones.
    """
    return float(z0 + stability_weights(eta, dt, len(zdots)) @ np.asarray(zdots) + tail)
