"""One shared airspace as a PettingZoo ``ParallelEnv`` (``pip install 'quadshield[pettingzoo]'``).

    from quadshield.airspace import parallel_env
    env = parallel_env(num_vehicles=8)              # the swap of 8 (quadshield/Swap-v0's preset)
    obs, infos = env.reset(seed=0)
    while env.agents:
        actions = {a: env.action_space(a).sample() for a in env.agents}
        obs, rewards, terminations, truncations, infos = env.step(actions)

The agents are ``vehicle_0`` … ``vehicle_{K-1}``, the K vehicles of one airspace of the engine
(``airspace_size=K``, no autoreset); each agent's observation, action, reward and ``info`` are
its vehicle's, as in the Gymnasium faces (docs/model.md, docs/airspace.md). An agent whose episode
ends leaves ``agents`` and the airspace: it is no other vehicle's neighbour afterwards. The
episode is over when every agent has left; ``reset`` starts all of them again.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from quadshield import _core
from quadshield._extras import require
from quadshield.envs import _spaces, make_core

require("quadshield.airspace", "pettingzoo")

from pettingzoo import ParallelEnv  # noqa: E402


class AirspaceParallelEnv(ParallelEnv):
    """K vehicles sharing one arena, one agent each. Build it with :func:`parallel_env`."""

    metadata = {"name": "quadshield_airspace_v0", "render_modes": []}

    def __init__(self, num_vehicles: int, scenario: str, **settings: Any):
        if isinstance(num_vehicles, bool) or not isinstance(num_vehicles, (int, np.integer)):
            raise TypeError(f"`num_vehicles` must be an int, got {type(num_vehicles).__name__}")
        if num_vehicles < 1:
            raise ValueError(f"invalid value for `num_vehicles`: expected >= 1, got {num_vehicles}")
        if "airspace_size" in settings and settings["airspace_size"] != num_vehicles:
            raise ValueError(
                "invalid value for `airspace_size`: one airspace of `num_vehicles` "
                f"({num_vehicles}), got {settings['airspace_size']!r}"
            )
        settings = {**settings, "airspace_size": int(num_vehicles)}
        self.core: _core.Batch = make_core(
            "quadshield.airspace", scenario, int(num_vehicles), "disabled", settings
        )[0]
        self.possible_agents = [f"vehicle_{i}" for i in range(int(num_vehicles))]
        self.agents: list[str] = []
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        self._obs_space, self._act_space = _spaces(self.core.obs_dim)

    def observation_space(self, agent: str) -> spaces.Box:
        # (The same object for every agent and call, as PettingZoo asks.)
        return self._obs_space

    def action_space(self, agent: str) -> spaces.Box:
        return self._act_space

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
        n = len(self.possible_agents)
        seeds = None if seed is None else np.arange(n, dtype=np.uint64) + np.uint64(seed)
        obs = self.core.reset(seeds=seeds)
        self.agents = list(self.possible_agents)
        return {a: obs[i] for i, a in enumerate(self.agents)}, {a: {} for a in self.agents}

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        unknown = [a for a in actions if a not in self._index or a not in self.agents]
        if unknown:
            raise ValueError(f"invalid value for `actions`: not live agents: {unknown}")
        batch = np.zeros((len(self.possible_agents), 4), np.float32)
        for agent, a in actions.items():
            batch[self._index[agent]] = np.asarray(a, np.float32).reshape(4)
        obs, reward, terminated, truncated, info = self.core.step(batch)
        live = list(self.agents)
        out_obs, rewards, terms, truncs, infos = {}, {}, {}, {}, {}
        for agent in live:
            i = self._index[agent]
            out_obs[agent] = obs[i]
            rewards[agent] = float(reward[i])
            terms[agent] = bool(terminated[i])
            truncs[agent] = bool(truncated[i])
            infos[agent] = {
                k: v[i].item() if v.ndim == 1 else v[i]
                for k, v in info.items()
                if k not in ("final_obs", "has_final")
                and isinstance(v, np.ndarray)
                and v.ndim >= 1
                and v.shape[0] == len(batch)
            }
        self.agents = [a for a in live if not (terms[a] or truncs[a])]
        return out_obs, rewards, terms, truncs, infos

    def render(self) -> None:
        return None

    def close(self) -> None:
        pass

    def state(self) -> np.ndarray:
        """The engine states of every vehicle, (K, 13)."""
        return self.core.states


def parallel_env(
    num_vehicles: int = 8, scenario: str = "swap", **settings: Any
) -> AirspaceParallelEnv:
    """One airspace of ``num_vehicles`` as a PettingZoo ``ParallelEnv``: the engine's
    ``scenario`` (``"swap"``, the default; ``"airspace"``, random goals; ``"paper"``) with ``settings`` as keywords (every engine
    setting, ``shield=``, ``num_threads=``: as for the Gymnasium faces)."""
    return AirspaceParallelEnv(num_vehicles, scenario, **settings)
