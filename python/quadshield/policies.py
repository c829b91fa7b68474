"""Simple reference policies with SB3's `predict` signature (usable with `evaluate_policy`).

Each is built from an environment (single, Gymnasium vector, or `SB3VecEnv`) and returns
normalised actions in [-1, 1]: shape (4,) for one observation of shape (obs_dim,), (N, 4) for N.
"""

from __future__ import annotations

from typing import Any

import numpy as np


def core_of(env: Any):
    """The engine batch behind `env` (a quadshield env, possibly wrapped)."""
    for candidate in (env, getattr(env, "unwrapped", None), getattr(env, "venv", None)):
        core = getattr(candidate, "core", None)
        if core is not None:
            return core
    venv = getattr(env, "venv", None)
    if venv is not None:
        return core_of(venv)
    raise TypeError(f"{type(env).__name__} is not a quadshield environment (no `core`)")


def observation_rows(observation: Any, num_envs: int) -> tuple[bool, int]:
    """Whether `observation` is a single one (shape (obs_dim,)) and how many vehicles it holds;
    a `ValueError` unless that is the environment's `num_envs`."""
    obs = np.asarray(observation)
    single = obs.ndim == 1
    n = 1 if single else obs.shape[0]
    if n != num_envs:
        raise ValueError(f"`observation` holds {n} vehicles, the environment {num_envs}")
    return single, n


class _BatchPolicy:
    def __init__(self, env: Any):
        self.core = core_of(env)

    def _shape(self, observation: Any) -> tuple[bool, int]:
        return observation_rows(observation, self.core.num_envs)

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, None]:
        single, n = self._shape(observation)
        actions = self._actions(n)
        return (actions[0] if single else actions), None

    def _actions(self, n: int) -> np.ndarray:
        raise NotImplementedError


class HoverPolicy(_BatchPolicy):
    """Each motor at its vehicle's hover input m·g/(4·kT) (per-vehicle parameters respected); in
    the ``"ctbr"`` action mode the zero action (hover thrust, no rates)."""

    def __init__(self, env: Any):
        super().__init__(env)

    def _actions(self, n: int) -> np.ndarray:
        out = np.empty((n, 4), np.float32)
        if self.core.action_mode == "ctbr":
            out[:] = 0.0
            return out
        for i in range(n):
            p = self.core.params(i)
            hover = p["mass"] * p["gravity"] / (4 * p["k_thrust"])
            out[i] = 2 * (hover - p["motor_min"]) / (p["motor_max"] - p["motor_min"]) - 1
        return out


class RandomPolicy(_BatchPolicy):
    """Uniformly random actions in [-1, 1]^4 from its own seeded generator."""

    def __init__(self, env: Any, seed: int | None = None):
        super().__init__(env)
        self.rng = np.random.default_rng(seed)

    def _actions(self, n: int) -> np.ndarray:
        return self.rng.uniform(-1.0, 1.0, (n, 4)).astype(np.float32)
