"""Trained agents: the folder `quadshield train` writes, loaded as a policy that flies.

:func:`load_policy` reads a run's folder (``meta.json``, ``model.zip`` and ``normalization.npz``
of the SB3 and sbx backends, or ``policy.npz``, RLlib's actor exported to NumPy) and returns a
:class:`TrainedPolicy`: SB3's ``predict`` signature, observations normalised by itself, and
:meth:`TrainedPolicy.make_env`, the env it was trained on. Loading an SB3 or sbx agent needs the
``sb3`` (or ``sbx``) extra; an RLlib agent needs NumPy only.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np

from quadshield._extras import require

__all__ = ["BACKENDS", "MLPPolicy", "TrainedPolicy", "algorithms", "load_mlp", "load_policy"]

#: Where the algorithms come from: stable-baselines3 (PyTorch) or sbx (its JAX port, same API;
#: ``pip install sbx-rl``). The measurement that chose the default is in docs/training.md.
BACKENDS = ("sb3", "sbx")


class TrainedPolicy:
    """A trained agent with SB3's ``predict`` signature that normalises its observations itself,
    and builds the env it was trained on (:meth:`make_env`)."""

    def __init__(self, model: Any, meta: dict[str, Any], obs_stats: Mapping[str, Any] | None):
        self.model = model
        #: What `meta.json` records (env id, settings, algorithm, budget).
        self.meta = meta
        self._stats = None
        if obs_stats is not None:
            self._stats = (
                np.asarray(obs_stats["mean"], np.float64),
                np.sqrt(np.asarray(obs_stats["var"], np.float64) + float(obs_stats["epsilon"])),
                float(obs_stats["clip"]),
            )

    @property
    def env_id(self) -> str:
        return self.meta["env_id"]

    def normalize(self, observation: Any) -> np.ndarray:
        """The observation as the network sees it (float32)."""
        obs = np.asarray(observation, dtype=np.float32)
        if self._stats is None:
            return obs
        mean, std, clip = self._stats
        return np.clip((obs - mean) / std, -clip, clip).astype(np.float32)

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """Actions for one observation (shape (obs_dim,)) or a batch (N, obs_dim)."""
        return self.model.predict(
            self.normalize(observation),
            state=state,
            episode_start=episode_start,
            deterministic=deterministic,
        )

    def env_kwargs(self, **overrides: Any) -> dict[str, Any]:
        """The keywords the env was trained with (settings and ``shield``), overridden."""
        kwargs = dict(self.meta["env_kwargs"])
        kwargs["shield"] = self.meta["shield"]
        kwargs.update(overrides)
        return kwargs

    def make_env(self, num_envs: int = 1, **overrides: Any) -> gymnasium.vector.VectorEnv:
        """The vector env it was trained on (same action mode and observation options), with
        ``overrides`` applied (for example ``shield=False``, ``obstacles=[]``)."""
        return gymnasium.make_vec(self.env_id, num_envs=num_envs, **self.env_kwargs(**overrides))


def algorithms(backend: str) -> dict[str, Any]:
    """The algorithm classes of `backend` ("sb3": PPO, PPO-Lagrangian and SAC; "sbx": PPO and
    SAC)."""
    if backend == "sb3":
        from stable_baselines3 import PPO, SAC

        from quadshield.lagrangian import PPOLagrangian

        return {"ppo": PPO, "ppo-lag": PPOLagrangian, "sac": SAC}
    if backend == "sbx":
        require("the sbx backend", "sbx", ("sbx",))
        import sbx

        return {"ppo": sbx.PPO, "sac": sbx.SAC}
    raise ValueError(f"`backend` must be one of {BACKENDS}, got {backend!r}")


def load_policy(path: str | Path) -> TrainedPolicy:
    """The agent `quadshield train` wrote into the folder `path`."""
    folder = Path(path)
    meta = json.loads((folder / "meta.json").read_text())
    if meta.get("backend") == "rllib":
        # RLlib's actor, exported to NumPy by quadshield.rllib (no Ray needed to fly it).
        return TrainedPolicy(load_mlp(folder / "policy.npz"), meta, None)
    algo = algorithms(meta.get("backend", "sb3"))[meta["algo"]]
    model = algo.load(folder / "model.zip", device="cpu")
    stats_file = folder / "normalization.npz"
    stats = dict(np.load(stats_file)) if stats_file.exists() else None
    return TrainedPolicy(model, meta, stats)


class MLPPolicy:
    """The exported actor: dense layers in NumPy, the deterministic action (the Gaussian's mean)
    clipped to the action box; SB3's ``predict`` signature."""

    def __init__(self, layers: list[tuple[np.ndarray, np.ndarray, str]], action_dim: int):
        self.layers = layers
        self.action_dim = action_dim

    def forward(self, obs: np.ndarray) -> np.ndarray:
        """The action distribution's inputs (mean and log std), shape (N, 2 × action_dim)."""
        x = np.asarray(obs, np.float32)
        for w, b, act in self.layers:
            x = x @ w.T + b
            if act == "tanh":
                x = np.tanh(x)
            elif act == "relu":
                x = np.maximum(x, 0.0)
            elif act not in ("linear", "none"):
                raise ValueError(f"unsupported activation {act!r}")
        return x

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        obs = np.asarray(observation, np.float32)
        single = obs.ndim == 1
        out = self.forward(obs[None] if single else obs)[:, : self.action_dim]
        action = np.clip(out, -1.0, 1.0).astype(np.float32)
        return (action[0] if single else action), state


def load_mlp(path: str | Path) -> MLPPolicy:
    """The :class:`MLPPolicy` :func:`export_module` wrote (NumPy only)."""
    with np.load(path) as f:
        acts = [str(a) for a in f["activations"]]
        layers = [(f[f"w{i}"], f[f"b{i}"], a) for i, a in enumerate(acts)]
        return MLPPolicy(layers, int(f["action_dim"]))
