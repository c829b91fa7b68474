"""Registers the Gymnasium ids `quadshield/CircleTrack-v0`, `quadshield/ObstacleField-v0`,
`quadshield/Swap-v0` and `quadshield/Airspace-v0` (called on `import quadshield`)."""

from __future__ import annotations

from typing import Any

import gymnasium

from quadshield.envs import QuadEnv, QuadVectorEnv

CIRCLE_TRACK = "quadshield/CircleTrack-v0"
OBSTACLE_FIELD = "quadshield/ObstacleField-v0"
SWAP = "quadshield/Swap-v0"
AIRSPACE = "quadshield/Airspace-v0"
#: The ids whose vehicles share airspaces by default (trained and evaluated as such).
SHARED_AIRSPACE_IDS = (SWAP, AIRSPACE)
#: The engine scenario (preset) of each registered id.
SCENARIOS = {
    CIRCLE_TRACK: "paper",
    OBSTACLE_FIELD: "obstacle_field",
    SWAP: "swap",
    AIRSPACE: "airspace",
}


def circle_track(**kwargs: Any) -> QuadEnv:
    """The paper scenario: circle of radius 1 m at z = 2 m in 50 s, one sphere on it."""
    return QuadEnv(scenario="paper", **kwargs)


def circle_track_vector(num_envs: int = 1, **kwargs: Any) -> QuadVectorEnv:
    return QuadVectorEnv(num_envs=num_envs, scenario="paper", **kwargs)


def obstacle_field(**kwargs: Any) -> QuadEnv:
    """The paper's circle with a random field of spheres along it, new for every episode."""
    return QuadEnv(scenario="obstacle_field", **kwargs)


def obstacle_field_vector(num_envs: int = 1, **kwargs: Any) -> QuadVectorEnv:
    return QuadVectorEnv(num_envs=num_envs, scenario="obstacle_field", **kwargs)


def swap(**kwargs: Any) -> QuadEnv:
    """The antipodal swap flown by one vehicle alone (``airspace_size=1``: its leg from the
    circle's first point to the opposite one); the vector face flies airspaces of 8."""
    return QuadEnv(scenario="swap", **{"airspace_size": 1, **kwargs})


def swap_vector(num_envs: int = 8, **kwargs: Any) -> QuadVectorEnv:
    """The antipodal swap: ``num_envs`` vehicles in airspaces of ``airspace_size`` (8 unless
    given), each airspace's vehicles starting evenly on a circle of 3 m and flying to the
    opposite point in 10 s (``docs/airspace.md``)."""
    return QuadVectorEnv(num_envs=num_envs, scenario="swap", **kwargs)


def airspace(**kwargs: Any) -> QuadEnv:
    """Random goals flown by one vehicle alone (``airspace_size=1``): a random start in the box
    about (0, 0, 2) m, a random goal, the reference from one to the other at 1 m/s."""
    return QuadEnv(scenario="airspace", **{"airspace_size": 1, **kwargs})


def airspace_vector(num_envs: int = 16, **kwargs: Any) -> QuadVectorEnv:
    """Random goals in a shared arena: ``num_envs`` vehicles in airspaces of ``airspace_size``
    (16 unless given), each drawing a start and a goal of its own at every reset, the goals of
    an airspace at least 1 m apart (``docs/airspace.md``)."""
    return QuadVectorEnv(num_envs=num_envs, scenario="airspace", **kwargs)


def register_envs() -> None:
    for env_id, single, vector in (
        (CIRCLE_TRACK, circle_track, circle_track_vector),
        (OBSTACLE_FIELD, obstacle_field, obstacle_field_vector),
        (SWAP, swap, swap_vector),
        (AIRSPACE, airspace, airspace_vector),
    ):
        if env_id in gymnasium.registry:
            continue
        gymnasium.register(
            id=env_id,
            entry_point=single,
            vector_entry_point=vector,
            # The engine truncates at `max_steps` itself (1000 = 50 s by default), so no TimeLimit.
            max_episode_steps=None,
        )
