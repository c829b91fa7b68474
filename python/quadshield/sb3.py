"""`SB3VecEnv`: the Rust batch as a stable-baselines3 `VecEnv`.

Autoreset follows SB3 (Gymnasium's SAME_STEP): on the step that ends an episode the returned
observation is the first of the next episode, and `infos[i]` holds `terminal_observation` and
`TimeLimit.truncated`. Seeds set with `seed()` and options set with `set_options()` apply at the
next `reset()`; vehicle i gets `seed + i`, the same rule as `QuadVectorEnv`.

Every info dict carries the step's safety `cost`; episodes that end carry the reason too.

Needs stable-baselines3: ``pip install 'quadshield[sb3]'``.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import gymnasium
import numpy as np

from quadshield._extras import require
from quadshield.envs import (
    INPUT_DIM,
    QuadEnv,
    QuadVectorEnv,
    _spaces,
    as_actions,
    as_seeds,
    as_states,
    make_core,
)
from quadshield.registration import CIRCLE_TRACK, SCENARIOS

require("quadshield.sb3", "sb3", ("stable_baselines3",))

from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices  # noqa: E402

_END_KEYS = (
    "collision",
    "ground_contact",
    "out_of_bounds",
    "diverged",
    "off_track",
    "tracking_error",
)


def _source(env: Any, num_envs: int | None, kwargs: dict[str, Any]) -> tuple[str, int, dict]:
    """`(env id, num_envs, settings)` of what `SB3VecEnv` was given: an id, a scenario name, or a
    quadshield env (its id or scenario and its settings; `kwargs` override them)."""
    unwrapped = getattr(env, "unwrapped", env)
    if isinstance(unwrapped, (QuadVectorEnv, QuadEnv)):
        n = getattr(unwrapped, "num_envs", 1) if num_envs is None else num_envs
        spec = getattr(env, "spec", None) or getattr(unwrapped, "spec", None)
        env_id = spec.id if spec is not None and spec.id in SCENARIOS else unwrapped.scenario
        return env_id, n, {**unwrapped.env_kwargs, **kwargs}
    if isinstance(env, str):
        return env, 1 if num_envs is None else num_envs, kwargs
    raise TypeError(
        "SB3VecEnv takes a quadshield env id (e.g. 'quadshield/CircleTrack-v0'), a scenario name "
        f"('paper', 'obstacle_field') or a quadshield env (QuadVectorEnv, QuadEnv), got "
        f"{type(env).__name__}"
    )


class SB3VecEnv(VecEnv):
    """N vehicles as an SB3 VecEnv.

    ``env_id``: a registered quadshield id (``"quadshield/CircleTrack-v0"``), a scenario name, or
    a quadshield env such as ``gymnasium.make_vec(id, num_envs=8)``; from an env, its id (or
    scenario), number of vehicles and settings are taken (keyword arguments override them) and a
    batch of its own is built, with the autoreset SB3 expects.
    """

    def __init__(self, env_id: Any = CIRCLE_TRACK, num_envs: int | None = None, **kwargs: Any):
        env_id, num_envs, kwargs = _source(env_id, num_envs, kwargs)
        scenario = SCENARIOS.get(env_id, env_id)
        if kwargs.pop("render_mode", None) is not None:
            raise ValueError("`render_mode`: SB3VecEnv does not render; use QuadVectorEnv")
        self.render_mode = None  # read by VecEnv.__init__ through get_attr
        self.core, self._env_options = make_core(env_id, scenario, num_envs, "same_step", kwargs)
        self.env_id = env_id
        self.scenario = scenario
        obs_space, act_space = _spaces(self.core.obs_dim)
        self._actions: np.ndarray | None = None
        #: The engine's info columns of the last step (arrays over the vehicles: `cost`,
        #: `applied_action`, the shield's columns, ...), for callbacks that count in bulk.
        self.last_columns: dict[str, np.ndarray] = {}
        self._seeded = False
        super().__init__(int(num_envs), obs_space, act_space)

    # -- the engine's view -------------------------------------------------------------------
    @property
    def states(self) -> np.ndarray:
        """The states, shape (N, 13) (a copy)."""
        return self.core.states

    @property
    def times(self) -> np.ndarray:
        return self.core.episode_steps * self.core.dt

    # -- VecEnv --------------------------------------------------------------------------------
    def reset(self) -> np.ndarray:
        n = self.num_envs
        if any(s is not None for s in self._seeds):
            if any(s is None for s in self._seeds):
                raise ValueError("seed all vehicles or none")
            seeds = as_seeds(list(self._seeds), n)
        elif not self._seeded:
            seeds = np.random.default_rng().integers(2**63, size=n).astype(np.uint64)
        else:
            seeds = None
        self._seeded = True
        states = None
        opts = [dict(o) for o in self._options]
        if any(opts):
            given = [o.pop("state", None) for o in opts]
            if any(o for o in opts):
                raise ValueError(f"unknown reset option(s) {sorted(opts[0])}; expected 'state'")
            if any(g is None for g in given) and any(g is not None for g in given):
                raise ValueError("give a start `state` for all vehicles or none")
            if given[0] is not None:
                states = as_states(np.stack([np.asarray(g) for g in given]), n)
        obs = self.core.reset(seeds=seeds, states=states)
        self.reset_infos = [{} for _ in range(n)]
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        if not self._seeded:
            raise RuntimeError("call reset() before step()")
        self._actions = as_actions(actions, (self.num_envs, INPUT_DIM))

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_wait() called without step_async()")
        obs, reward, terminated, truncated, raw = self.core.step(self._actions)
        self._actions = None
        self.last_columns = raw
        dones = terminated | truncated
        infos: list[dict[str, Any]] = [{"cost": c} for c in raw["cost"].tolist()]
        if dones.any():
            final = raw["final_obs"]
            for i in np.flatnonzero(dones):
                info = infos[i]
                info["terminal_observation"] = final[i]
                info["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
                for key in _END_KEYS:
                    info[key] = raw[key][i].item()
                if "vehicle_collision" in raw:
                    info["vehicle_collision"] = bool(raw["vehicle_collision"][i])
        return obs, reward.astype(np.float32), dones, infos

    def close(self) -> None:
        pass

    def _indices(self, indices: VecEnvIndices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        if isinstance(indices, (int, np.integer)):
            return [int(indices)]
        return list(indices if isinstance(indices, Iterable) else [indices])

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        value = getattr(self, attr_name)
        return [value for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        setattr(self, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **kwargs: Any
    ) -> list[Any]:
        # The vehicles share one engine batch: the method runs once, its result is given to each.
        result = getattr(self, method_name)(*method_args, **kwargs)
        return [result for _ in self._indices(indices)]

    def env_is_wrapped(
        self, wrapper_class: type[gymnasium.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        # The vehicles are not Gymnasium envs, so no Gymnasium wrapper sits on any of them.
        return [False for _ in self._indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None for _ in range(self.num_envs)]
