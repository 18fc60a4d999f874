"""`leglab run|train|eval g1-one-leg`: the G1 stands on one leg, by model (QP) or by a learned policy (SAC).

    leglab train g1-one-leg --out runs/g1_one_leg          # SAC, the RoboCup one-leg thesis's defaults
"""

from __future__ import annotations

from leglab.training.tasks.g1_one_leg import add_train_arguments, train  # noqa: F401  the train verb
