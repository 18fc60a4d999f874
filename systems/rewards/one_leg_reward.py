"""The reward of the RoboCup one-leg thesis's task, on the features of ``OneLegBalanceFeatures``.

Terms (each times a config multiplier, ``TERM_NAMES`` order): foot height (y up to the 5 cm target, then
2 target - y), (support contacts / 4)^2, CoM over the shrunken support polygon (binary), -CoM distance to its
centre, cos(torso tilt)^3. A failing step ("fall": torso tilt past 30 deg, "support_lift": the support sole
2 cm up) is worth ``fail_penalty`` instead.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import LeafSystem

from leglab.systems.estimators.one_leg_balance_features import FEATURE, FEATURE_NAMES

TERM_NAMES = ("foot_height", "contact_points", "com_above_support", "com_distance", "torso_upright")
"""Reward terms, in the order of the ``reward_terms`` output."""


@dataclass
class OneLegRewardConfig:
    """Multipliers and thresholds of the thesis's one-leg reward (defaults: its runs faithful-universe-363 and
    clear-dragon-362, table 4.4, with the contact and CoM-above-support rewards on as in table 4.6, except
    ``com_distance``, scaled to the G1)."""

    foot_height: float = 15.0
    """Multiplier of the foot-height term [1/m]."""
    contact_points: float = 1.0
    """Multiplier of (support sensors in contact / 4)^2 [-]."""
    com_above_support: float = 1.0
    """Multiplier of the binary CoM-over-the-shrunken-support-polygon term [-]."""
    com_distance: float = 8.0
    """Multiplier of the CoM distance penalty [1/m]. The thesis's 20 scaled by the stance widths: the G1's
    CoM starts 12 cm from its support sole centre, the Nao's about 5 cm, so 20 would make standing still
    cost -2.4 per step (more than the other terms pay) and an early fall (-10 once) the best policy."""
    torso_upright: float = 0.5
    """Multiplier of cos(torso tilt)^3 [-]."""
    foot_target_height_m: float = 0.05
    """Foot height of the largest foot-height reward [m]; the reward falls above it (thesis: 5 cm)."""
    fail_penalty: float = -10.0
    """Reward of the step that fails (replaces the sum) [-]."""
    max_tilt_deg: float = 30.0
    """The robot has fallen when the torso z axis tilts more than this from W z [deg]."""
    max_support_lift_m: float = 0.02
    """The support sole may rise at most this far above its start (z = 0) [m]."""
    support_shrink: float = 0.5
    """Scale of the support polygon about its centre for the CoM-above-support term, in (0, 1]."""
    contact_threshold_N: float = 1.0
    """A sole sensor is in contact above this normal force [N]."""

    def validate(self, check) -> None:
        for name in ("foot_height", "contact_points", "com_above_support", "com_distance", "torso_upright"):
            check.range(name, 0.0, 1e4)
        check.range("foot_target_height_m", 0.0, 0.5)
        check.range("fail_penalty", -1e4, 0.0)
        check.range("max_tilt_deg", 1.0, 90.0)
        check.range("max_support_lift_m", 1e-4, 0.5)
        check.range("support_shrink", 0.01, 1.0)
        check.range("contact_threshold_N", 0.0, 1e3)


def foot_height_reward(y: float, target: float) -> float:
    """The thesis's foot-height term: y up to the target, then 2 target - y (0.1 - y for 5 cm) [m]."""
    return y if y <= target else 2.0 * target - y


def reward_terms(features: np.ndarray, config: OneLegRewardConfig) -> np.ndarray:
    """The weighted reward terms (``TERM_NAMES`` order) of one step from the features."""
    f = np.asarray(features, float)
    cos_tilt = f[FEATURE["torso_cos_tilt"]]
    raw = np.array([
        foot_height_reward(f[FEATURE["lift_foot_height"]], config.foot_target_height_m),
        (f[FEATURE["support_contacts"]] / 4.0) ** 2,
        f[FEATURE["com_in_support"]],
        -f[FEATURE["com_distance"]],
        max(cos_tilt, 0.0) ** 3,
    ])
    weights = np.array([config.foot_height, config.contact_points, config.com_above_support, config.com_distance,
                        config.torso_upright])
    return weights * raw


def failure_reason(features: np.ndarray, config: OneLegRewardConfig) -> str | None:
    """"fall" (torso tilt past max_tilt_deg), "support_lift" (support sole risen too far) or None."""
    f = np.asarray(features, float)
    if f[FEATURE["torso_cos_tilt"]] < math.cos(math.radians(config.max_tilt_deg)):
        return "fall"
    if f[FEATURE["support_foot_height"]] > config.max_support_lift_m:
        return "support_lift"
    return None


def reward(features: np.ndarray, config: OneLegRewardConfig) -> float:
    """The thesis's R_final: the sum of the weighted terms, or fail_penalty on failure."""
    if failure_reason(features, config) is not None:
        return float(config.fail_penalty)
    return float(np.sum(reward_terms(features, config)))


class OneLegReward(LeafSystem):
    """Reward of the one-leg task from the features.

    Ports:
      input  ``features``      7  ``OneLegBalanceFeatures`` output.
      output ``reward``        1  R_final [-].
      output ``reward_terms``  5  the weighted terms (``TERM_NAMES``), also on a failing step.
    """

    def __init__(self, config: OneLegRewardConfig):
        super().__init__()
        self._config = config
        self._features = self.DeclareVectorInputPort("features", len(FEATURE_NAMES))
        self.DeclareVectorOutputPort("reward", 1, lambda c, o: o.SetAtIndex(0, reward(self._features.Eval(c), config)))
        self.DeclareVectorOutputPort("reward_terms", len(TERM_NAMES),
                                     lambda c, o: o.SetFromVector(reward_terms(self._features.Eval(c), config)))

    def get_features_input_port(self):
        return self._features
