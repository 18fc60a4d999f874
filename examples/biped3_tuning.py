"""Derivative-free tuning of the virtual-constraint PD controller (the three-link biped study, eq. 13).

    f(p) = w1 |mean hip velocity - target| + w2 CoT

over p = [alpha, step_angle, k1P, k2P, k2D, q1'(0)]: the study's [q0, q0', alpha, k1P, k2P, k2D]
with the initial condition parametrized by the gait itself (q0 = (-a, a, alpha) right after a heel
strike, q0' = (q1'(0), 0, 0)) and the step angle a of our clearance-shaped leg-symmetry output.
CoT is the mechanical cost of transport. A walk that falls before ``n_steps`` costs
``fail_cost + (n_steps - steps)``. Optimizer: CMA-ES (``cma``) or scipy Nelder-Mead.
"""

from __future__ import annotations

import argparse
import dataclasses
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from leglab.diagrams.biped3 import Biped3Config, make_biped3, simulate_walk
from leglab.errors import check_choice
from leglab.systems.biped3.gait_metrics import summarize

PARAM_NAMES = ("alpha", "step_angle", "k1p", "k2p", "k2d", "dq1_0")
LOWER = np.array([-0.2, 0.1, 20.0, 20.0, 1.0, 0.5])
UPPER = np.array([0.6, 0.45, 400.0, 400.0, 40.0, 3.0])


@dataclass
class TuneResult:
    params: dict
    """Best parameter values by name."""
    cost: float
    mean_velocity: float
    step_length: float
    cost_of_transport: float
    evaluations: int


def _configs(vector, base_config):
    v = np.clip(np.asarray(vector, float), LOWER, UPPER)
    pd = dataclasses.replace(base_config.pd, alpha=float(v[0]), step_angle=float(v[1]), k1p=float(v[2]),
                             k2p=float(v[3]), k2d=float(v[4]))
    q0 = [-float(v[1]), float(v[1]), float(v[0])]
    dq0 = [float(v[5]), 0.0, 0.0]
    walker = dataclasses.replace(base_config.walker, initial_q=q0, initial_dq=dq0)
    return dataclasses.replace(base_config, pd=pd, walker=walker)


def evaluate_params(vector, base_config, target_velocity: float, *, n_steps: int = 20, settle: int = 6,
                    w1: float = 1.0, w2: float = 1.0, fail_cost: float = 10.0):
    """(cost, GaitSummary | None) of one walk with the parameter vector (see PARAM_NAMES)."""
    config = _configs(vector, base_config)
    handles = make_biped3(config)
    result = simulate_walk(handles, n_steps)
    if not result.success:
        return fail_cost + (n_steps - result.steps), None
    t, hx = result.logs["hybrid_state"]
    _, hip = result.logs["p_WHip"]
    _, u = result.logs["u"]
    p = config.walker.biped
    summary = summarize(t, hx[:, :6], hip[:, 0], u, result.impacts, p.m1 + p.m2 + p.m3, p.g, settle_steps=settle)
    return w1 * abs(summary.mean_velocity - target_velocity) + w2 * summary.cost_of_transport, summary


def tune_pd(base_config=None, target_velocity: float = 0.8, *, method: str = "cma", max_evals: int = 80,
            seed: int = 0, n_steps: int = 20, w1: float = 1.0, w2: float = 1.0, x0=None,
            verbose: bool = False) -> TuneResult:
    """Minimizes f(p) from the config's current values; returns the best parameters found."""
    check_choice("method", method, ("cma", "nelder-mead"))
    base = base_config or Biped3Config()
    if x0 is None:
        x0 = [base.pd.alpha, base.pd.step_angle, base.pd.k1p, base.pd.k2p, base.pd.k2d, base.walker.initial_dq[0]]
    scale = UPPER - LOWER
    z0 = (np.asarray(x0, float) - LOWER) / scale  # optimize in [0, 1] per coordinate
    evals = {"n": 0}

    def f(z):
        evals["n"] += 1
        cost, _ = evaluate_params(LOWER + np.clip(z, 0, 1) * scale, base, target_velocity, n_steps=n_steps, w1=w1, w2=w2)
        if verbose:
            print(f"  eval {evals['n']:3d} cost {cost:.4f}", flush=True)
        return cost

    if method == "cma":
        import cma

        es = cma.CMAEvolutionStrategy(list(np.clip(z0, 0, 1)), 0.1,
                                      {"bounds": [0, 1], "maxfevals": max_evals, "seed": seed + 1, "verbose": -9,
                                       "popsize": 8})
        es.optimize(f)
        z_best = np.asarray(es.result.xbest if es.result.xbest is not None else z0)
    else:
        res = minimize(f, np.clip(z0, 0, 1), method="Nelder-Mead", options={"maxfev": max_evals, "xatol": 1e-3})
        z_best = res.x
    x_best = LOWER + np.clip(z_best, 0, 1) * scale
    cost, summary = evaluate_params(x_best, base, target_velocity, n_steps=n_steps, w1=w1, w2=w2)
    return TuneResult(params=dict(zip(PARAM_NAMES, (float(v) for v in x_best))), cost=float(cost),
                      mean_velocity=summary.mean_velocity if summary else float("nan"),
                      step_length=summary.step_length if summary else float("nan"),
                      cost_of_transport=summary.cost_of_transport if summary else float("nan"),
                      evaluations=evals["n"] + 1)


def tuned_config(base_config, result: TuneResult):
    """The base config with the tuned parameters applied (never mutates base_config)."""
    return _configs([result.params[n] for n in PARAM_NAMES], base_config)


def main(argv=None) -> int:
    """``python -m leglab.examples.biped3_tuning --target 0.8 --evals 80``: prints the tuned values."""
    parser = argparse.ArgumentParser(description="Tune the biped3 virtual-constraint PD (the study's eq. 13)")
    parser.add_argument("--target", type=float, default=0.8, help="target mean hip velocity [m/s]")
    parser.add_argument("--evals", type=int, default=80, help="walk evaluations (CMA-ES budget)")
    parser.add_argument("--method", choices=("cma", "nelder-mead"), default="cma")
    parser.add_argument("--steps", type=int, default=20, help="steps per evaluation walk")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    r = tune_pd(target_velocity=args.target, method=args.method, max_evals=args.evals, n_steps=args.steps,
                seed=args.seed)
    print(f"cost {r.cost:.4f} after {r.evaluations} walks: velocity {r.mean_velocity:.3f} m/s, "
          f"step length {r.step_length:.3f} m, CoT {r.cost_of_transport:.3f}")
    for name, value in r.params.items():
        print(f"  {name} = {value:.4g}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
