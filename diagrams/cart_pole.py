"""Drake's cart-pole as the balance task of the RoboCup one-leg thesis: velocity-commanded cart, pole upright.

Model: ``package://drake/examples/multibody/cart_pole/cart_pole.sdf`` (ships in the drake wheel):
a 10 kg cart on the prismatic joint ``CartSlider`` (x along W_x) and a 1 kg point mass at the end
of a 0.5 m massless pole on the revolute joint ``PolePin`` (axis -W_y; theta = 0 hangs down,
theta = pi is upright).

Frames: W world, C cart, P pole body (origin at the point mass).

Diagram (``make_cart_pole``), exported ports:
  input  ``action``       1  normalized cart-speed command in [-1, 1]
                             (x ``max_cart_speed`` -> desired cart velocity [m/s], tracked by a
                             velocity servo f = velocity_gain (v_desired - xdot) [N] on the cart)
  output ``observation``  4  [x (m), phi (rad), xdot (m/s), phidot (rad/s)], phi = theta - pi:
                             the pole angle from upright (not wrapped: episodes end at 12 deg)
  output ``reward``       1  the RoboCup one-leg thesis reward (see ``CartPoleReward``)
  output ``state``        4  plant state [x, theta, xdot, thetadot]
With ``config.pushes``: a ``ScheduledPushSource`` applies horizontal pushes at the pole's point mass, push k
(k = 1, 2, ...) from t = k * push_period_sec for push_duration_sec, its force along W_x drawn per episode.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Adder, ConstantVectorSource, Gain, MatrixGain

from leglab.config import Check, validate_config
from leglab.diagrams.recording import add_meshcat
from leglab.systems.disturbances.scheduled_push import Push, ScheduledPushSource
from leglab.systems.rewards.cart_pole_reward import CartPoleReward

CART_POLE_URL = "package://drake/examples/multibody/cart_pole/cart_pole.sdf"
POLE_LENGTH_M = 0.5  # pin to point mass (cart_pole.sdf)
POLE_BODY = "Pole"  # the pushed body (its origin is the point mass)


@dataclass
class CartPoleConfig:
    """Cart-pole balance task (RoboCup one-leg thesis, section 3.4)."""

    plant_time_step_sec: float = 0.002
    """Discrete MultibodyPlant step [s]."""
    max_cart_speed: float = 5.0
    """Cart speed for action = +-1 [m/s] (the thesis: maximum cart velocity 5 m/s)."""
    velocity_gain: float = 300.0
    """Velocity-servo gain of the cart actuator [N/(m/s)] (explicit; 10 kg cart)."""
    max_pole_angle_deg: float = 12.0
    """The pole has fallen beyond this angle from upright [deg] (the thesis: 12 deg)."""
    max_cart_position: float = 0.4
    """The cart has left its track beyond |x| > this [m] (the thesis: 0.4 m)."""
    com_weight: float = 10.0
    """Multiplier of the pole-COM horizontal offset from the pin [1/m] (the thesis: 10)."""
    x_weight: float = 1.0
    """Multiplier of the cart's distance from the origin [1/m] (the thesis's final run: 1)."""
    alive_bonus: float = 1.0
    """Constant reward per step while balanced (ours: keeps per-step reward positive)."""
    fail_penalty: float = -10.0
    """Reward of the step on which the pole falls or the cart leaves the track (the thesis's P_fail)."""
    initial_state_range: float = 0.05
    """Initial x [m], phi [rad], xdot [m/s], phidot [rad/s] uniform in +-this (reset)."""
    pushes: bool = False
    """Apply horizontal pushes at the pole's point mass (RoboCup one-leg thesis, section 4.2.2)."""
    push_force_N: float = 25.0
    """Push force uniform in [-push_force_N, push_force_N] [N]."""
    push_period_sec: float = 1.0
    """One push every push_period_sec, first at t = push_period_sec [s]."""
    push_duration_sec: float = 0.01
    """Each push lasts this long [s] (the thesis: one time step; here one 10 ms control period)."""
    max_pushes: int = 60
    """Push slots sampled at reset (pushes after the last slot are zero)."""

    def validate(self, check: Check) -> None:
        check.range("plant_time_step_sec", 1e-5, 0.05)
        check.range("max_cart_speed", 1e-3, 1e3)
        check.range("velocity_gain", 0.0, 1e6)
        check.range("max_pole_angle_deg", 0.1, 90.0)
        check.range("max_cart_position", 1e-3, 1e3)
        check.range("initial_state_range", 0.0, 1.0)
        check.range("push_force_N", 0.0, 1e5)
        check.range("push_period_sec", 1e-3, 1e4)
        check.range("push_duration_sec", 0.0, 1e4)
        check.range("max_pushes", 0, 100000)
        check.bounded("alive_bonus", "com_weight", "x_weight", "fail_penalty")


@dataclass
class CartPoleHandles:
    diagram: Diagram
    plant: MultibodyPlant
    scene_graph: object
    observation: Adder
    reward: CartPoleReward
    push: ScheduledPushSource | None
    meshcat: object = None
    visualizer: object = None
    action_port: str = "action"
    observation_port: str = "observation"
    reward_port: str = "reward"
    state_port: str = "state"


def make_cart_pole(config: CartPoleConfig, *, meshcat=None) -> CartPoleHandles:
    """Builds the cart-pole balance diagram (ports in the module docstring)."""
    validate_config(config)
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, config.plant_time_step_sec)
    (model,) = Parser(plant).AddModelsFromUrl(CART_POLE_URL)
    plant.Finalize()

    # Action scaling and cart velocity servo, all in C++ primitives (the plant's implicit PD costs
    # 5x per step here): f = k (v_max a - xdot) = (k v_max) a + [0, 0, -k, 0] state  [N].
    k = config.velocity_gain
    scale = builder.AddNamedSystem("action_scale", Gain(k * config.max_cart_speed, 1))
    damping = builder.AddNamedSystem("velocity_feedback", MatrixGain(np.array([[0.0, 0.0, -k, 0.0]])))
    servo = builder.AddNamedSystem("velocity_servo", Adder(2, 1))
    builder.Connect(scale.get_output_port(), servo.get_input_port(0))
    builder.Connect(plant.get_state_output_port(model), damping.get_input_port())
    builder.Connect(damping.get_output_port(), servo.get_input_port(1))
    builder.Connect(servo.get_output_port(), plant.get_actuation_input_port(model))
    builder.ExportInput(scale.get_input_port(), "action")

    # Observation in C++ primitives (evaluated every agent step): state - [0, pi, 0, 0].
    observation = builder.AddNamedSystem("observation", Adder(2, 4))
    offset = builder.AddNamedSystem("upright_offset", ConstantVectorSource(np.array([0.0, -math.pi, 0.0, 0.0])))
    builder.Connect(plant.get_state_output_port(model), observation.get_input_port(0))
    builder.Connect(offset.get_output_port(), observation.get_input_port(1))
    reward = builder.AddNamedSystem("reward", CartPoleReward(
        pole_length=POLE_LENGTH_M, alive_bonus=config.alive_bonus, com_weight=config.com_weight,
        x_weight=config.x_weight, fail_penalty=config.fail_penalty,
        max_pole_angle_rad=math.radians(config.max_pole_angle_deg), max_cart_position=config.max_cart_position))
    builder.Connect(observation.get_output_port(), reward.get_observation_input_port())
    builder.ExportOutput(observation.get_output_port(), "observation")
    builder.ExportOutput(reward.get_output_port(), "reward")
    builder.ExportOutput(plant.get_state_output_port(model), "state")

    push = None
    if config.pushes:
        push = builder.AddNamedSystem("push", ScheduledPushSource(
            plant=plant, slots=config.max_pushes, body_names=[POLE_BODY]))
        builder.Connect(push.get_spatial_forces_output_port(), plant.get_applied_spatial_force_input_port())

    visualizer = None
    if meshcat is not None:
        meshcat, visualizer = add_meshcat(builder, scene_graph, meshcat)
    diagram = builder.Build()
    diagram.set_name("cart_pole")
    return CartPoleHandles(diagram, plant, scene_graph, observation, reward, push, meshcat, visualizer)


class CartPoleReset:
    """Reset hook: uniform random initial state in +-initial_state_range, random pushes.

    Called as ``reset(simulator, root_context, rng)`` by ``DrakeEnv.reset``.
    """

    def __init__(self, handles: CartPoleHandles, config: CartPoleConfig):
        self._plant = handles.plant
        self._push = handles.push
        self._diagram = handles.diagram
        self._range = config.initial_state_range
        self._push_force = config.push_force_N
        self._n_push = config.max_pushes
        self._push_period = config.push_period_sec
        self._push_duration = config.push_duration_sec

    def __call__(self, simulator, context, rng: np.random.Generator) -> None:
        r = self._range
        x, phi, xdot, phidot = rng.uniform(-r, r, 4) if r > 0 else np.zeros(4)
        plant_context = self._plant.GetMyMutableContextFromRoot(context)
        self._plant.SetPositionsAndVelocities(plant_context, np.array([x, math.pi + phi, xdot, phidot]))
        if self._push is not None:
            push_context = self._push.GetMyMutableContextFromRoot(context)
            magnitudes = rng.uniform(-self._push_force, self._push_force, self._n_push)
            self._push.set_pushes(push_context, [
                Push(start_sec=(k + 1) * self._push_period, body_name=POLE_BODY, force_W=[float(f), 0.0, 0.0],
                     duration_sec=self._push_duration) for k, f in enumerate(magnitudes)])


class CartPoleTermination:
    """Termination: ``"fall"`` when |phi| > max_pole_angle, ``"cart_limit"`` when |x| > max_cart_position."""

    def __init__(self, handles: CartPoleHandles, config: CartPoleConfig):
        self._obs = handles.diagram.GetOutputPort("observation")
        self._max_phi = math.radians(config.max_pole_angle_deg)
        self._max_x = config.max_cart_position

    def __call__(self, diagram, context) -> str | None:
        x, phi, _, _ = self._obs.Eval(context)
        if abs(phi) > self._max_phi:
            return "fall"
        if abs(x) > self._max_x:
            return "cart_limit"
        return None
