"""quadshield: vectorized quadrotor environments with an MPC baseline and an ECBF safety shield."""

from quadshield import _core
from quadshield.registration import register_envs

__version__ = "0.1.0"

register_envs()

__all__ = ["_core", "__version__"]
