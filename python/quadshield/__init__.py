"""quadshield: vectorized quadrotor environments with an MPC baseline and an ECBF safety shield.

`import quadshield` registers `quadshield/CircleTrack-v0` and `quadshield/ObstacleField-v0`.
"""

from quadshield.envs import QuadEnv, QuadVectorEnv
from quadshield.mpc import MPCPolicy
from quadshield.policies import HoverPolicy, RandomPolicy
from quadshield.registration import CIRCLE_TRACK, OBSTACLE_FIELD, register_envs
from quadshield.settings import UnknownSettingError
from quadshield.shield import Shield, ShieldSettings

__version__ = "0.1.0"

register_envs()

__all__ = [
    "CIRCLE_TRACK",
    "OBSTACLE_FIELD",
    "HoverPolicy",
    "MPCPolicy",
    "RandomPolicy",
    "Shield",
    "ShieldSettings",
    "QuadEnv",
    "QuadVectorEnv",
    "UnknownSettingError",
    "__version__",
]
