"""CartPoleReward: the cart-pole balance reward of the RoboCup one-leg thesis's validation task."""

from __future__ import annotations

import math

from pydrake.systems.framework import LeafSystem


class CartPoleReward(LeafSystem):
    """The RoboCup one-leg thesis's cart-pole reward (section 3.3/3.4.2).

    r = alive_bonus - com_weight * |p_PinPcm_x| - x_weight * |x| while balanced, where
    |p_PinPcm_x| = L |sin(phi)| is the horizontal offset of the pole's centre of mass from the pin;
    r = fail_penalty when |phi| > max_pole_angle or |x| > max_cart_position.

    Ports:
      input  ``observation``  4  [x (m), phi (rad), xdot (m/s), phidot (rad/s)], phi from upright
      output ``reward``       1  [-]
    """

    def __init__(self, *, pole_length: float, alive_bonus: float, com_weight: float, x_weight: float,
                 fail_penalty: float, max_pole_angle_rad: float, max_cart_position: float):
        """Lengths in m, angles in rad; weights per m (see the class docstring)."""
        super().__init__()
        self._length = float(pole_length)
        self._com_weight = com_weight
        self._x_weight = x_weight
        self._alive = alive_bonus
        self._fail = fail_penalty
        self._max_phi = float(max_pole_angle_rad)
        self._max_x = max_cart_position
        self._obs_port = self.DeclareVectorInputPort("observation", 4)
        self.DeclareVectorOutputPort("reward", 1, self.CalcReward)

    def get_observation_input_port(self):
        return self._obs_port

    def CalcReward(self, context, output):
        x, phi, _, _ = self._obs_port.Eval(context)
        if abs(phi) > self._max_phi or abs(x) > self._max_x:
            output.SetAtIndex(0, self._fail)
            return
        com_offset = self._length * abs(math.sin(phi))
        output.SetAtIndex(0, self._alive - self._com_weight * com_offset - self._x_weight * abs(x))
