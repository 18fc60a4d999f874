"""leglab: legged robots in Drake, model-based controllers and learned policies in one diagram.

Subpackages:
  leglab.systems   LeafSystems (controllers, estimators, planners, policies, disturbances)
  leglab.diagrams  builders that wire systems into Diagrams
  leglab.models    robot descriptions and plant builders
  leglab.training  gymnasium adapter over Drake's Simulator, tasks, training and evaluation
"""

__version__ = "0.1.0"

try:  # registers the leglab/... gymnasium ids (string entry points only; cheap)
    from leglab.training import envs as _envs  # noqa: F401
except ImportError:  # gymnasium not installed
    pass
