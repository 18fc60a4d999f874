"""DrakeEnv: a gymnasium adapter over one reused Drake `Simulator`.

Usage (a task module's ``make_env(**kwargs) -> DrakeEnv``)::

    diagram = ...  # exports an input port "action" and output ports "observation", "reward"
    env = DrakeEnv(
        diagram,
        action_port="action",              # exported input port (normalized to [-1, 1])
        observation_port="observation",    # exported vector output port
        reward="reward",                   # output port name, or fn(diagram, context) -> float
        control_period_sec=0.01,           # one control period
        action_repeat=1,                   # agent step = action_repeat control periods
        episode_time_sec=10.0,             # -> truncated, info["reason"] = "time_limit"
        termination=lambda diagram, context: "fall" if ... else None,
        reset_handler=lambda simulator, context, rng: ...,   # randomize the initial state
        info_handler=lambda diagram, context: {"x": ...},
    )
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

What it does and where it departs from ``pydrake.gym.DrakeGymEnv``:

* One Simulator and one Context for the env's life: the diagram is never rebuilt. ``reset``
  restores the Context saved at construction (time, state, parameters) with
  ``SetTimeStateAndParametersFrom``, calls ``reset_handler(simulator, context, rng)`` with the
  env's seeded ``np.random.Generator`` (``self.np_random``; ``reset(seed=s)`` repeats exactly),
  then ``Simulator.Initialize()``.
* The action is held (``FixValue`` on the action port) for ``action_repeat`` control periods of
  ``control_period_sec``; termination is checked after each period and ends the step early.
* ``terminated`` is a reason from ``termination(diagram, context) -> str | None`` or a Drake
  monitor (``EventStatus.ReachedTermination(system, "reason")``); ``truncated`` is the time limit
  (``"time_limit"``) or a failed ``AdvanceTo`` (``"sim_failure"``, ``info["message"]`` holds
  Drake's message; the observation is the last good one and the reward 0). Nothing raises.
* ``info`` always carries ``"time"`` (s) and ``"reason"`` ("" while the episode runs) plus what
  ``info_handler(diagram, context)`` returns (DrakeGymEnv silently drops its info handler).
* Observations are float32 (``observation_space`` defaults to an unbounded Box); actions default
  to ``Box(-1, 1)`` and are clipped to the action space: scale them inside the diagram.
* Drake objects never cross processes: vector envs must build the env in each worker (register a
  string entry point, see ``leglab.training.envs``; ``gymnasium.make("leglab:leglab/<Id>")`` in a
  fresh worker). Tested under ``gymnasium.vector.AsyncVectorEnv`` (forkserver) and SB3
  ``SubprocVecEnv``.
* Recording: pass ``visualizer`` (a ``MeshcatVisualizer`` in the diagram, see
  ``leglab.diagrams.recording``), then ``env.start_recording()`` before an episode and
  ``env.save_recording(path)`` after it; ``render_mode="human"`` force-publishes each step.
"""

from __future__ import annotations

from typing import Any, Callable

import gymnasium as gym
import numpy as np
from pydrake.systems.analysis import Simulator, SimulatorStatus
from pydrake.systems.framework import Context, Diagram, PortDataType

from leglab.diagrams.monitors import NON_FINITE_MESSAGE, finite_state_monitor
from leglab.diagrams.recording import save_recording, start_recording

RewardFn = Callable[[Diagram, Context], float]
TerminationFn = Callable[[Diagram, Context], "str | None"]
ResetHandler = Callable[[Simulator, Context, np.random.Generator], None]
InfoHandler = Callable[[Diagram, Context], dict]

_TERMINATION = SimulatorStatus.ReturnReason.kReachedTerminationCondition


class DrakeEnv(gym.Env):
    """Gymnasium env over a Drake Diagram simulated by one reused Simulator.

    :param diagram: the Diagram to simulate (owned by the env afterwards).
    :param action_port: name of an exported vector input port of ``diagram``.
    :param observation_port: name of an exported vector output port of ``diagram``.
    :param reward: output port name (scalar vector port) or ``fn(diagram, context) -> float``,
        evaluated once per agent step, after the step.
    :param control_period_sec: duration of one control period [s].
    :param action_repeat: control periods per agent step (the action is held); an agent step
        lasts ``control_period_sec * action_repeat`` seconds.
    :param episode_time_sec: episode length [s]; ``None`` for no time limit. Reaching it gives
        ``truncated=True`` and ``info["reason"] = "time_limit"``.
    :param termination: ``fn(diagram, context) -> reason | None`` checked after every control
        period; a reason ends the episode (``terminated=True``, ``info["reason"] = reason``).
    :param truncation_reasons: termination reasons that end the episode as ``truncated`` instead (an
        ending that is not a terminal state of the MDP, e.g. "success" after N steps: the critic bootstraps).
    :param monitor: optional Drake monitor ``fn(root_context) -> EventStatus`` installed on the
        Simulator; ``ReachedTermination`` ends the episode with its message as the reason.
    :param reset_handler: ``fn(simulator, context, rng)`` that sets the initial state after the
        default context has been restored (randomize here, with ``rng`` only).
    :param info_handler: ``fn(diagram, context) -> dict`` merged into every ``info``.
    :param episode_end_handler: ``fn(reason)`` called once when an episode ends (terminated or truncated, a
        ``sim_failure`` too), e.g. to close the task's episode log.
    :param action_space: defaults to ``Box(-1, 1, (n,), float32)``; actions are clipped to it.
    :param observation_space: defaults to ``Box(-inf, inf, (m,), float32)``.
    :param render_mode: ``None``, ``"human"`` (ForcedPublish: visualizers in the diagram draw)
        or ``"ansi"`` (text of the observation and time).
    :param visualizer: optional ``MeshcatVisualizer`` in ``diagram``, for recordings.
    :param meshcat: the ``Meshcat`` of ``visualizer``.
    :param handles: the builder's handles of ``diagram`` (``env.handles``: systems and ports for runs, plots).
    :param task: the task object whose hooks the env calls (``env.task``: its episode draws, for runs and tests).
    """

    metadata = {"render_modes": ["human", "ansi"], "render_fps": 30}

    def __init__(
        self,
        diagram: Diagram,
        *,
        action_port: str,
        observation_port: str,
        reward: str | RewardFn,
        control_period_sec: float,
        action_repeat: int = 1,
        episode_time_sec: float | None = None,
        termination: TerminationFn | None = None,
        monitor: Callable | None = None,
        reset_handler: ResetHandler | None = None,
        info_handler: InfoHandler | None = None,
        episode_end_handler: Callable[[str], None] | None = None,
        action_space: gym.spaces.Box | None = None,
        observation_space: gym.spaces.Box | None = None,
        render_mode: str | None = None,
        visualizer: Any = None,
        meshcat: Any = None,
        truncation_reasons: tuple[str, ...] = (),
        handles: Any = None,
        task: Any = None,
    ):
        super().__init__()
        if not control_period_sec > 0:
            raise ValueError(f"control_period_sec={control_period_sec!r} must be > 0")
        if int(action_repeat) != action_repeat or action_repeat < 1:
            raise ValueError(f"action_repeat={action_repeat!r} must be an integer >= 1")
        if episode_time_sec is not None and not episode_time_sec > 0:
            raise ValueError(f"episode_time_sec={episode_time_sec!r} must be > 0 or None")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode={render_mode!r}; allowed: None, {', '.join(self.metadata['render_modes'])}")
        self.diagram = diagram
        self.control_period_sec = float(control_period_sec)
        self.action_repeat = int(action_repeat)
        self.episode_time_sec = None if episode_time_sec is None else float(episode_time_sec)
        self.render_mode = render_mode
        self.visualizer = visualizer
        self.meshcat = meshcat
        self._termination = termination
        self._truncation_reasons = tuple(truncation_reasons)
        self.handles, self.task = handles, task
        self._reset_handler = reset_handler
        self._info_handler = info_handler
        self._episode_end_handler = episode_end_handler

        self.action_port = _port(diagram, action_port, "input")
        self.observation_port = _port(diagram, observation_port, "output")
        if isinstance(reward, str):
            reward_port = _port(diagram, reward, "output")
            self._reward = lambda _diagram, context: float(reward_port.Eval(context)[0])
        elif callable(reward):
            self._reward = reward
        else:
            raise TypeError(f"reward must be an output port name or a callable, not {type(reward).__name__}")

        n_act, n_obs = self.action_port.size(), self.observation_port.size()
        self.action_space = action_space or gym.spaces.Box(-1.0, 1.0, (n_act,), np.float32)
        self.observation_space = observation_space or gym.spaces.Box(-np.inf, np.inf, (n_obs,), np.float32)
        if tuple(self.action_space.shape) != (n_act,):
            raise ValueError(f"action_space shape {self.action_space.shape} != action port size {n_act}")
        if tuple(self.observation_space.shape) != (n_obs,):
            raise ValueError(f"observation_space shape {self.observation_space.shape} != observation port size {n_obs}")
        self._act_low = self.action_space.low.astype(np.float64)
        self._act_high = self.action_space.high.astype(np.float64)
        self._obs_dtype = self.observation_space.dtype

        self.simulator = Simulator(diagram)
        self.simulator.set_target_realtime_rate(0.0)
        self._has_monitor = monitor is not None
        self.context = self.simulator.get_mutable_context()
        if self.context.num_continuous_states() > 0:
            # An error-controlled integrator can shrink its step forever on a NaN state: fail instead.
            self.simulator.set_monitor(finite_state_monitor(diagram, monitor))
        elif monitor is not None:
            self.simulator.set_monitor(monitor)
        self.action_port.FixValue(self.context, np.zeros(n_act))
        # Saved once: reset restores time, state and parameters from it (no diagram rebuild).
        self._default_context = self.context.Clone()
        self._last_obs = np.zeros(n_obs, dtype=self._obs_dtype)
        self._needs_reset = True
        self._t0 = 0.0
        self._periods = 0

    # --- gymnasium API ------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)  # seeds self.np_random when seed is given
        context = self.context
        context.SetTimeStateAndParametersFrom(self._default_context)
        self.action_port.FixValue(context, np.zeros(self.action_port.size()))
        if self._reset_handler is not None:
            self._reset_handler(self.simulator, context, self.np_random)
        self.simulator.Initialize()
        self._needs_reset = False
        self._t0 = context.get_time()
        self._periods = 0
        obs = self._observe()
        if self.render_mode == "human":
            self.diagram.ForcedPublish(context)
        return obs, self._info("")

    def step(self, action):
        if self._needs_reset:
            raise RuntimeError("DrakeEnv.step() called before reset() (or after the episode ended)")
        context = self.context
        u = np.array(action, dtype=np.float64, copy=True).ravel().clip(self._act_low, self._act_high)
        self.action_port.FixValue(context, u)
        terminated = truncated = False
        reason = ""
        for _ in range(self.action_repeat):
            # Target times from an integer period count: accumulating floats would drift past
            # sample times of the diagram's discrete events.
            self._periods += 1
            t_next = self._t0 + self._periods * self.control_period_sec
            try:
                status = self.simulator.AdvanceTo(t_next)
            except RuntimeError as e:  # Drake solver/integrator failure: report, never crash
                self._needs_reset = True
                info = self._safe_info("sim_failure")
                info["message"] = str(e).strip().splitlines()[0] if str(e).strip() else repr(e)
                self._episode_ended("sim_failure")
                return self._last_obs.copy(), 0.0, False, True, info  # the last good observation
            if self._has_monitor and status.reason() == _TERMINATION:
                terminated, reason = True, status.message() or "monitor"
                break
            if self._termination is not None:
                why = self._termination(self.diagram, context)
                if why:
                    terminated, reason = True, str(why)
                    break
        if terminated and reason in self._truncation_reasons:
            terminated, truncated = False, True
        if not terminated and not truncated and self.episode_time_sec is not None:
            if self._periods * self.control_period_sec >= self.episode_time_sec - 1e-9:
                truncated, reason = True, "time_limit"
        obs = self._observe()
        reward = float(self._reward(self.diagram, context))
        if not (np.isfinite(obs).all() and np.isfinite(reward)):  # a NaN/inf state: a failure, never a hang
            self._needs_reset = True
            info = self._safe_info("sim_failure")
            info["message"] = NON_FINITE_MESSAGE
            self._episode_ended("sim_failure")
            return self._last_obs.copy(), 0.0, False, True, info
        self._needs_reset = terminated or truncated
        if self.render_mode == "human":
            self.diagram.ForcedPublish(context)
        info = self._info(reason)
        if self._needs_reset:
            self._episode_ended(reason)
        return obs, reward, terminated, truncated, info

    def render(self):
        if self.render_mode == "human":
            self.diagram.ForcedPublish(self.context)
            return None
        if self.render_mode == "ansi":
            return f"t={self.context.get_time():.3f} obs={np.array2string(self._last_obs, precision=4)}"
        return None

    def close(self):
        pass

    # --- recording ----------------------------------------------------------------------------
    def start_recording(self) -> None:
        """Starts a fresh Meshcat recording (needs ``visualizer``); call after ``reset``."""
        if self.visualizer is None:
            raise RuntimeError("this env was built without a MeshcatVisualizer (pass visualizer=...)")

        start_recording(self.visualizer)
        self.diagram.ForcedPublish(self.context)

    def save_recording(self, path: str) -> str:
        """Publishes the recording and writes a self-contained HTML replay to ``path``."""
        if self.visualizer is None or self.meshcat is None:
            raise RuntimeError("this env was built without Meshcat (pass meshcat=..., visualizer=...)")

        return save_recording(self.meshcat, self.visualizer, path)

    record_html = save_recording

    # --- helpers ------------------------------------------------------------------------------
    @property
    def step_duration_sec(self) -> float:
        """Simulated seconds per agent step."""
        return self.control_period_sec * self.action_repeat

    def _observe(self) -> np.ndarray:
        # Eval returns a fresh array; astype copies it again into the space's dtype.
        obs = self.observation_port.Eval(self.context).astype(self._obs_dtype)
        self._last_obs = obs
        return obs

    def _info(self, reason: str) -> dict:
        info = {"time": self.context.get_time(), "reason": reason}
        if self._info_handler is not None:
            info.update(self._info_handler(self.diagram, self.context))
        return info

    def _episode_ended(self, reason: str) -> None:
        if self._episode_end_handler is not None:
            self._episode_end_handler(reason)

    def _safe_info(self, reason: str) -> dict:
        try:
            return self._info(reason)
        except RuntimeError:
            return {"time": self.context.get_time(), "reason": reason}


def _port(diagram: Diagram, name: str, kind: str):
    has = diagram.HasInputPort if kind == "input" else diagram.HasOutputPort
    if not isinstance(name, str) or not has(name):
        n = diagram.num_input_ports() if kind == "input" else diagram.num_output_ports()
        get = diagram.get_input_port if kind == "input" else diagram.get_output_port
        names = [get(i).get_name() for i in range(n)]
        raise ValueError(f"{kind} port {name!r} not exported by the diagram; exported: {', '.join(names)}")
    port = diagram.GetInputPort(name) if kind == "input" else diagram.GetOutputPort(name)
    if port.get_data_type() != PortDataType.kVectorValued:
        raise ValueError(f"{kind} port {name!r} must be vector-valued")
    return port
