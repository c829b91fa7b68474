"""Registers the Gymnasium ids `quadshield/CircleTrack-v0` and `quadshield/ObstacleField-v0`
(called on `import quadshield`)."""

from __future__ import annotations

from typing import Any

import gymnasium

from quadshield.envs import QuadEnv, QuadVectorEnv

CIRCLE_TRACK = "quadshield/CircleTrack-v0"
OBSTACLE_FIELD = "quadshield/ObstacleField-v0"
#: The engine scenario (preset) of each registered id.
SCENARIOS = {CIRCLE_TRACK: "paper", OBSTACLE_FIELD: "obstacle_field"}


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


def register_envs() -> None:
    for env_id, single, vector in (
        (CIRCLE_TRACK, circle_track, circle_track_vector),
        (OBSTACLE_FIELD, obstacle_field, obstacle_field_vector),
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
