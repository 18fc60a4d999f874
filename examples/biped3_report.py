"""The three-link biped study experiments on the three-link biped and the markdown/PNG report (``leglab eval biped3``).

Each experiment runs for the virtual-constraint PD controller and/or a trained agent:

* gait quality (figures like the study's panels: limit cycles q_j vs q_j', hip velocity, step
  length and frequency per step, torques, angles);
* a 1000-step stability run (the study: 2.2.4);
* steady-state velocity and step length reached for different velocity targets (PD: re-tuned per
  target with the study's eq. 13; agent: its single gait);
* an external horizontal push/pull at the hip at the 10th step for 0.2 s, bisected to the largest
  force survived for 20 more steps (the study: 2.3.1);
* Gaussian noise on each measured coordinate, bisected to the largest sigma tolerated for 20 steps
  (the study's 2.3.2; all noise seeds must survive).
"""

from __future__ import annotations

import dataclasses
import math
import os
import time

import numpy as np

from leglab.diagrams.biped3 import Biped3Config, StepPush, make_biped3, simulate_walk
from leglab.errors import UsageError
from leglab.models.biped3 import impact_map
from leglab.systems.biped3.gait_metrics import limit_cycle_spread, step_frequencies, summarize
from leglab.systems.biped3.policy import MlpActor
from leglab.training import rllib_runner
from leglab.training.tasks.biped3 import ACTION_SPACE, OBSERVATION_SPACE
from leglab.examples.bisection import largest_passing
from leglab.examples.biped3_tuning import tune_pd, tuned_config

COORDS = ("q1", "q2", "q3", "dq1", "dq2", "dq3")


def _summary(result, config: Biped3Config, settle_steps=None):
    t, hx = result.logs["hybrid_state"]
    _, hip = result.logs["p_WHip"]
    _, u = result.logs["u"]
    p = config.walker.biped
    return summarize(t, hx[:, :6], hip[:, 0], u, result.impacts, p.m1 + p.m2 + p.m3, p.g, settle_steps=settle_steps)


def _build(config: Biped3Config, controller: str, actor):
    return make_biped3(config, controller=controller, actor=actor)


def walks(config: Biped3Config, controller: str, actor, n_steps: int, **kwargs):
    return simulate_walk(_build(config, controller, actor), n_steps, **kwargs)


def bisect_survival(survives, low: float, high: float, iterations: int) -> tuple[float, float]:
    """Largest x in [low, high] with survives(x) (assumed monotone): (last survived, first failed; inf if none)."""
    r = largest_passing(lambda x: (bool(survives(x)), "failed"), high, iterations, low=low)
    return r.passed, (float("inf") if r.failed is None else r.failed)


def push_limits(config, controller, actor, *, at_step=10, duration=0.2, after_steps=20, max_force=400.0,
                iterations=7):
    handles = _build(config, controller, actor)
    n = at_step + after_steps
    out = {}
    for sign, name in ((1.0, "push"), (-1.0, "pull")):
        def survives(f, sign=sign):
            return simulate_walk(handles, n, push=StepPush(sign * f, at_step, duration)).success

        ok, bad = bisect_survival(survives, 0.0, max_force, iterations)
        out[name] = (sign * ok, sign * bad)
    return out


def noise_limits(config, controller, actor, *, steps=20, seeds=(0, 1, 2), iterations=6, quick=False):
    highs = (0.4, 0.4, 0.8, 4.0, 8.0, 8.0)
    out = {}
    for i, name in enumerate(COORDS):
        def survives(s, i=i):
            sigma = [0.0] * 6
            sigma[i] = s
            for seed in seeds:
                c = dataclasses.replace(config, noise_sigma=sigma, seed=seed)
                if not walks(c, controller, actor, steps).success:
                    return False
            return True

        out[name] = bisect_survival(survives, 0.0, highs[i], iterations)
    return out


def velocity_range(config, controller, actor, *, targets, max_evals):
    """Rows (target, velocity, step length, frequency, CoT, ok) for each target (PD: tuned per target)."""
    rows = []
    if controller != "pd":
        r = walks(config, controller, actor, 30)
        s = _summary(r, config, settle_steps=10) if r.steps >= 12 else None
        rows.append(("(trained gait)", s, r.success))
        return rows

    for target in targets:
        res = tune_pd(config, target, max_evals=max_evals, n_steps=30)
        c = tuned_config(config, res)
        r = walks(c, "pd", None, 30)
        s = _summary(r, c, settle_steps=10) if r.steps >= 12 else None
        rows.append((f"{target:.2f}", s, r.success, res.params))
    return rows


# --- figures ----------------------------------------------------------------------------------
def gait_figure(result, config, title: str, path: str, *, window_sec: float | None = None) -> str:
    """3x3 panels like the study's figures; time-series panels show the last ``window_sec`` only."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t, hx = result.logs["hybrid_state"]
    _, vhip = result.logs["v_WHip"]
    _, u = result.logs["u"]
    imp = result.impacts
    ts = slice(None) if window_sec is None else slice(int(np.searchsorted(t, t[-1] - window_sec)), None)
    fig, ax = plt.subplots(3, 3, figsize=(14, 10))
    for j in range(3):
        ax[0, j].plot(hx[:, j], hx[:, j + 3], lw=0.6)
        ax[0, j].set_xlabel(f"q{j + 1} [rad]")
        ax[0, j].set_ylabel(f"q{j + 1}' [rad/s]")
        ax[0, j].set_title(f"limit cycle q{j + 1}")
    ax[1, 0].plot(t[ts], vhip[ts, 0], lw=0.6, label="hip x'")
    if len(imp) > 1:
        s = summarize(t, hx[:, :6], result.logs["p_WHip"][1][:, 0], u, imp, 1.0)
        ax[1, 0].axhline(s.mean_velocity, color="k", ls="--", label=f"mean {s.mean_velocity:.2f} m/s")
    ax[1, 0].set(xlabel="t [s]", ylabel="[m/s]", title="hip velocity")
    ax[1, 0].legend()
    ax[1, 1].plot(np.arange(1, len(imp) + 1), imp[:, 4], ".-")
    ax[1, 1].set(xlabel="step", ylabel="[m]", title="step length")
    ax[1, 2].plot(np.arange(2, len(imp) + 1), step_frequencies(imp[:, 0]), ".-")
    ax[1, 2].set(xlabel="step", ylabel="[steps/s]", title="step frequency")
    ax[2, 0].plot(t[ts], u[ts, 0], lw=0.6, label="u1")
    ax[2, 0].plot(t[ts], u[ts, 1], lw=0.6, label="u2")
    ax[2, 0].set(xlabel="t [s]", ylabel="[N m]", title="torques")
    ax[2, 0].legend()
    for j in range(3):
        ax[2, 1].plot(t[ts], hx[ts, j], lw=0.6, label=f"q{j + 1}")
    ax[2, 1].set(xlabel="t [s]", ylabel="[rad]", title="angles")
    ax[2, 1].legend()
    if len(imp) > 1:
        dt = np.diff(imp[:, 0])
        ax[2, 2].plot(np.arange(2, len(imp) + 1), np.diff(imp[:, 5]) / dt, ".-")
    ax[2, 2].set(xlabel="step", ylabel="[m/s]", title="mean velocity per step")
    for a in ax.flat:
        a.ticklabel_format(useOffset=False, axis="y")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def impact_loss_figure(config, path: str) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt


    p = config.walker.biped
    a = np.linspace(0.01, math.pi / 4, 200)
    loss = [100 * impact_map([x, -x, 0.0], [1.0, 0.2, 0.0], p).ke_loss_fraction for x in a]
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(a, loss)
    ax.plot([math.pi / 6], [100 * impact_map([math.pi / 6, -math.pi / 6, 0], [1, 0.2, 0], p).ke_loss_fraction], "ro",
            label="q- = (pi/6, -pi/6, 0)")
    ax.set_xlabel("half inter-leg angle a [rad], q- = (a, -a, 0), q'- = (1, 0.2, 0)")
    ax.set_ylabel("kinetic energy lost [%]")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


# --- report -----------------------------------------------------------------------------------
def _fmt(v, nd=3):
    if v is None:
        return "-"
    if isinstance(v, float) and (math.isnan(v) or math.isinf(v)):
        return "-" if math.isnan(v) else "inf"
    return f"{v:.{nd}f}" if isinstance(v, float) else str(v)


def load_actor(policy: str):
    """obs -> normalized torques of a trained agent: an SB3 TD3/DDPG zip (as a numpy MLP) or an RLlib run."""
    if rllib_runner.is_rllib_checkpoint(policy):  # a `leglab train biped3 --backend rllib` run
        return rllib_runner.load_policy_fn(policy, observation_space=OBSERVATION_SPACE, action_space=ACTION_SPACE)
    return MlpActor.load(policy)


def run_report(config: Biped3Config, out_dir: str, *, controller: str = "both", policy: str | None = None,
               quick: bool = False, seed: int = 0, log=print) -> str:
    """Runs the experiments and writes ``out_dir/report.md`` plus figures; returns the report path."""
    os.makedirs(out_dir, exist_ok=True)
    controllers = ["pd", "agent"] if controller == "both" else [controller]
    actor = None
    if "agent" in controllers:
        if policy is None:
            raise UsageError("--controller agent needs --policy")
        actor = load_actor(policy)
    long_steps = 100 if quick else 1000
    t_start = time.time()
    lines = ["# Three-link biped: PD vs trained agent", ""]
    lines.append(f"Command: `leglab eval biped3 --report {out_dir} --controller {controller}"
                 + (f" --policy {policy}" if actor is not None else "") + (" --quick" if quick else "") + "`")
    lines.append("")
    p = config.walker.biped
    lines.append(f"Model: m1 = m2 = {p.m1} kg, m3 = {p.m3} kg, l1 = l2 = {p.l1} m, l3 = {p.l3} m, g = {p.g}; "
                 f"integrator {config.sim.integration_scheme}, accuracy {config.sim.accuracy:g}; "
                 f"torque limit {config.pd.torque_limit} N m; agent control period {config.control_period_sec} s.")
    lines.append("")
    r_seed = impact_map([math.pi / 6, -math.pi / 6, 0.0], [1.0, 0.2, 0.0], p)
    r_course = impact_map([math.pi / 6, -math.pi / 6, math.pi / 10], [1.0, 0.2, 0.0], p)
    lines += ["## Impact energy loss", "",
              "| pre-impact state | KE before [J] | KE after [J] | lost |", "|---|---|---|---|",
              f"| q = (pi/6, -pi/6, 0), q' = (1, 0.2, 0) | {r_seed.ke_minus:.3f} | {r_seed.ke_plus:.3f} | {100 * r_seed.ke_loss_fraction:.1f} % |",
              f"| q = (pi/6, -pi/6, pi/10), q' = (1, 0.2, 0) | {r_course.ke_minus:.3f} | {r_course.ke_plus:.3f} | {100 * r_course.ke_loss_fraction:.1f} % |",
              "", "The three-link biped study reports 39.4 %. ![impact loss](impact_energy_loss.png)", ""]
    impact_loss_figure(config, os.path.join(out_dir, "impact_energy_loss.png"))

    gait_rows, long_rows, vel_rows, push_rows, noise_rows = [], [], [], [], []
    for ctrl in controllers:
        a = actor if ctrl == "agent" else None
        log(f"[{ctrl}] gait quality (30 steps)")
        r = walks(config, ctrl, a, 30)
        gait_figure(r, config, f"{ctrl}: 30 steps ({r.reason})", os.path.join(out_dir, f"{ctrl}_gait.png"))
        s = _summary(r, config, settle_steps=10) if r.steps >= 12 else None
        gait_rows.append((ctrl, r, s))

        log(f"[{ctrl}] {long_steps}-step stability run")
        r = walks(config, ctrl, a, long_steps, max_time_sec=2.0 * long_steps + 10)
        s = _summary(r, config) if r.steps >= 5 else None
        spreads = []
        if r.steps > 20:
            spreads = [limit_cycle_spread(r.impacts[-20:, 6:12], j) for j in range(3)]
        long_rows.append((ctrl, r, s, spreads))
        if r.steps > 20:
            gait_figure(r, config, f"{ctrl}: {long_steps}-step run ({r.reason}); time series: last 5 s",
                        os.path.join(out_dir, f"{ctrl}_long_run.png"), window_sec=5.0)

        log(f"[{ctrl}] velocity targets")
        targets = (0.6, 1.0) if quick else (0.4, 0.6, 0.8, 1.0, 1.2)
        vel_rows.append((ctrl, velocity_range(config, ctrl, a, targets=targets, max_evals=16 if quick else 48)))

        log(f"[{ctrl}] push/pull at step 10")
        push_rows.append((ctrl, push_limits(config, ctrl, a, iterations=3 if quick else 7)))

        log(f"[{ctrl}] measurement noise")
        noise_rows.append((ctrl, noise_limits(config, ctrl, a, seeds=(seed,) if quick else (seed, seed + 1, seed + 2),
                                              iterations=3 if quick else 6)))

    lines += ["## Gait quality (30 steps; steady state = steps 10-30)", "",
              "| controller | outcome | mean velocity [m/s] | step length [m] | step frequency [steps/s] | CoT (mech.) | effort/distance [s/m] | mean abs torque [N m] | max abs torque [N m] | steps to steady state | KE lost per impact |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
    for ctrl, r, s in gait_rows:
        if s is None:
            lines.append(f"| {ctrl} | {r.reason} after {r.steps} steps | - | - | - | - | - | - | - | - | - |")
        else:
            lines.append(f"| {ctrl} | {r.reason} ({r.steps}) | {_fmt(s.mean_velocity)} | {_fmt(s.step_length)} | {_fmt(s.step_frequency, 2)} | "
                         f"{_fmt(s.cost_of_transport)} | {_fmt(s.effort_per_distance)} | {_fmt(s.mean_abs_torque, 2)} | {_fmt(s.max_abs_torque, 1)} | "
                         f"{_fmt(s.steps_to_steady_state)} | {100 * s.impact_loss_fraction:.1f} % |")
    lines += [""] + [f"![{c} gait]({c}_gait.png)" for c, _, _ in gait_rows] + [""]

    lines += [f"## Stability: {long_steps} steps", "",
              "| controller | steps reached | outcome | sim time [s] | wall [s] | mean velocity [m/s] | step length [m] | step frequency [steps/s] | CoT | limit-cycle spread of the last 20 post-impact states (q1, q2, q3) |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for ctrl, r, s, spreads in long_rows:
        sp = ", ".join(f"{v:.1e}" for v in spreads) if spreads else "-"
        if s is None:
            lines.append(f"| {ctrl} | {r.steps} | {r.reason} | {r.sim_time_sec:.1f} | {r.wall_time_sec:.1f} | - | - | - | - | - |")
        else:
            lines.append(f"| {ctrl} | {r.steps} | {r.reason} | {r.sim_time_sec:.1f} | {r.wall_time_sec:.1f} | {_fmt(s.mean_velocity)} | "
                         f"{_fmt(s.step_length)} | {_fmt(s.step_frequency, 2)} | {_fmt(s.cost_of_transport)} | {sp} |")
    lines += [""] + [f"![{c} long run]({c}_long_run.png)" for c, r, _, _ in long_rows if r.steps > 20] + [""]

    lines += ["## Steady-state velocity and step length for different targets", "",
              "PD: re-tuned per target velocity with the study's eq. 13 (CMA-ES, w1 = w2 = 1), then 30 steps; steady state = steps 10-30. "
              "A target the search cannot reach keeps the best walk it found, so several targets can share one gait. "
              "Agent: the single trained gait (one reward, one agent).", "",
              "| controller | target [m/s] | outcome | velocity [m/s] | step length [m] | step frequency [steps/s] | CoT | tuned (alpha, a, k1P, k2P, k2D) |",
              "|---|---|---|---|---|---|---|---|"]
    for ctrl, rows in vel_rows:
        vs, ls = [], []
        for row in rows:
            target, s, ok = row[0], row[1], row[2]
            params = row[3] if len(row) > 3 else None
            ptxt = ", ".join(f"{params[k]:.3g}" for k in ("alpha", "step_angle", "k1p", "k2p", "k2d")) if params else "-"
            if s is None:
                lines.append(f"| {ctrl} | {target} | failed | - | - | - | - | {ptxt} |")
                continue
            vs.append(s.mean_velocity)
            ls.append(s.step_length)
            lines.append(f"| {ctrl} | {target} | {'ok' if ok else 'failed'} | {_fmt(s.mean_velocity)} | {_fmt(s.step_length)} | "
                         f"{_fmt(s.step_frequency, 2)} | {_fmt(s.cost_of_transport)} | {ptxt} |")
        if vs:
            lines.append(f"| **{ctrl} min/max** | | | **{min(vs):.3f} / {max(vs):.3f}** | **{min(ls):.3f} / {max(ls):.3f}** | | | |")
    lines.append("")

    lines += ["## External push at the hip (step 10, 0.2 s, survive 20 more steps)", "",
              "Bisection on the horizontal force; the bracket is (largest survived, smallest failed) in N.", "",
              "| controller | largest push survived [N] | first push failed [N] | largest pull survived [N] | first pull failed [N] |",
              "|---|---|---|---|---|"]
    for ctrl, res in push_rows:
        lines.append(f"| {ctrl} | {res['push'][0]:.1f} | {_fmt(res['push'][1], 1)} | {res['pull'][0]:.1f} | {_fmt(res['pull'][1], 1)} |")
    lines += ["", "The three-link biped study (its agents): push 21 N / 102 N, pull -150 N / -250 N.", ""]

    nseeds = 1 if quick else 3
    lines += ["## Measurement noise (Gaussian on one coordinate, held 10 ms, 20 steps)", "",
              f"Largest sigma with all {nseeds} noise seed(s) walking 20 steps (bisection; units rad and rad/s).", "",
              "| controller | " + " | ".join(COORDS) + " |", "|---|" + "---|" * 6]
    for ctrl, res in noise_rows:
        lines.append(f"| {ctrl} | " + " | ".join(f"{res[c][0]:.3g}" for c in COORDS) + " |")
    lines += ["", "The three-link biped study (robot 1 / robot 2): q 0.022/0.11, 0.021/0.13, 0.07/0.25; dq 0.35/0.7, 0.5/1.6, 0.35/1.7.", "",
              f"Report wall time: {time.time() - t_start:.0f} s.", ""]
    path = os.path.join(out_dir, "report.md")
    with open(path, "w") as f:
        f.write("\n".join(lines))
    return path
