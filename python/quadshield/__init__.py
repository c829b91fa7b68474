"""quadshield: vectorized quadrotor environments with an MPC baseline and an ECBF safety shield.

`import quadshield` registers `quadshield/CircleTrack-v0`, `quadshield/ObstacleField-v0` and
`quadshield/Swap-v0`.
"""

from quadshield._core import __version__
from quadshield.envs import QuadEnv, QuadVectorEnv
from quadshield.mpc import MPCPolicy
from quadshield.policies import HoverPolicy, RandomPolicy
from quadshield.registration import CIRCLE_TRACK, OBSTACLE_FIELD, register_envs
from quadshield.settings import UnknownSettingError, disturbance_preset
from quadshield.shield import Shield, ShieldSettings


def load_policy(path):  # noqa: ANN001, ANN201 (typed in quadshield.trained)
    """The agent `quadshield train` wrote into the folder `path`: SB3's ``predict`` signature,
    its own observation normalisation, and ``make_env(num_envs, **overrides)`` for the env it
    was trained on (see :func:`quadshield.trained.load_policy`; needs the ``sb3`` extra)."""
    from quadshield.trained import load_policy as load

    return load(path)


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
    "disturbance_preset",
    "load_policy",
]
