"""`quadshield train`: stable-baselines3 PPO or SAC on the Rust batch, shield on or off.

Writes into the output folder: `model.zip` (the agent), `vecnormalize.pkl` (observation
normalisation statistics, PPO only), `training_safety.json` (the safety cost of learning: collisions,
ground contacts and cost summed over every training step) and TensorBoard logs under `tb/`.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from quadshield.registration import CIRCLE_TRACK, OBSTACLE_FIELD
from quadshield.sb3 import SB3VecEnv

ALGOS = ("ppo", "sac")


class SafetyCounter(BaseCallback):
    """Counts unsafe vehicle-steps during training from `infos[i]["cost"]` and episode ends."""

    def __init__(self) -> None:
        super().__init__()
        self.cost = 0.0
        self.collision_ends = 0
        self.ground_ends = 0
        self.episodes = 0
        self.vehicle_steps = 0

    def _on_step(self) -> bool:
        for info in self.locals["infos"]:
            self.cost += info.get("cost", 0.0)
            self.vehicle_steps += 1
            if "terminal_observation" in info:
                self.episodes += 1
                self.collision_ends += int(bool(info.get("collision", False)))
                self.ground_ends += int(bool(info.get("ground_contact", False)))
        return True

    def summary(self) -> dict[str, Any]:
        return {
            "vehicle_steps": self.vehicle_steps,
            "unsafe_steps": self.cost,
            "episodes": self.episodes,
            "episodes_ended_in_collision": self.collision_ends,
            "episodes_ended_on_ground": self.ground_ends,
            "unsafe_steps_per_1000": 1000.0 * self.cost / max(self.vehicle_steps, 1),
        }


class _NormalizedPolicy:
    """An SB3 model together with its VecNormalize statistics, with SB3's predict signature."""

    def __init__(self, model: Any, normalizer: Any | None):
        self.model, self.normalizer = model, normalizer

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = observation
        if self.normalizer is not None:
            obs = self.normalizer.normalize_obs(np.asarray(observation, dtype=np.float32))
        return self.model.predict(
            obs, state=state, episode_start=episode_start, deterministic=deterministic
        )


def load_model(path: str | Path) -> _NormalizedPolicy:
    """Loads `model.zip` (PPO or SAC, as written in `meta.json`) and its normaliser if present."""
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.vec_env import VecNormalize

    p = Path(path)
    folder = p if p.is_dir() else p.parent
    meta = json.loads((folder / "meta.json").read_text()) if (folder / "meta.json").exists() else {}
    algo = {"ppo": PPO, "sac": SAC}[meta.get("algo", "ppo")]
    model = algo.load(folder / "model.zip" if p.is_dir() else p, device="cpu")
    normalizer = None
    if (folder / "vecnormalize.pkl").exists():
        import pickle

        with open(folder / "vecnormalize.pkl", "rb") as f:
            normalizer = pickle.load(f)
        assert isinstance(normalizer, VecNormalize)
        normalizer.training = False
    return _NormalizedPolicy(model, normalizer)


def train(
    out: Path,
    algo: str = "ppo",
    shield: bool = False,
    scenario: str = "paper",
    timesteps: int = 100_000,
    num_envs: int = 16,
    seed: int = 0,
    progress_bar: bool = True,
    **env_kwargs: Any,
) -> dict[str, Any]:
    """Trains and saves one agent; `env_kwargs` are environment settings (for example
    `intervention_weight=`, the reward's charge for the shield's corrections)."""
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    if algo not in ALGOS:
        raise ValueError(f"`algo` must be one of {ALGOS}, got {algo!r}")
    env_id = {"paper": CIRCLE_TRACK, "obstacle_field": OBSTACLE_FIELD}.get(scenario, scenario)
    out.mkdir(parents=True, exist_ok=True)
    venv = VecMonitor(SB3VecEnv(env_id, num_envs=num_envs, shield=shield, **env_kwargs))
    venv.seed(seed)
    counter = SafetyCounter()
    tb = str(out / "tb")
    if algo == "ppo":
        venv = VecNormalize(venv, norm_obs=True, norm_reward=True, gamma=0.99)
        model = PPO(
            "MlpPolicy",
            venv,
            n_steps=256,
            batch_size=1024,
            n_epochs=5,
            gamma=0.99,
            learning_rate=3e-4,
            seed=seed,
            tensorboard_log=tb,
            verbose=0,
            device="cpu",
        )
    else:
        model = SAC(
            "MlpPolicy",
            venv,
            learning_starts=1000,
            batch_size=256,
            seed=seed,
            tensorboard_log=tb,
            verbose=0,
            device="cpu",
        )
    t0 = time.perf_counter()
    model.learn(total_timesteps=timesteps, callback=counter, progress_bar=progress_bar)
    seconds = time.perf_counter() - t0
    model.save(out / "model.zip")
    if isinstance(venv, VecNormalize):
        venv.save(str(out / "vecnormalize.pkl"))
    meta = {
        "algo": algo,
        "shield": shield,
        "scenario": scenario,
        "timesteps": timesteps,
        "num_envs": num_envs,
        "seed": seed,
        "seconds": seconds,
        "env_kwargs": env_kwargs,
    }
    (out / "meta.json").write_text(json.dumps(meta, indent=2))
    safety = dict(meta, **counter.summary())
    (out / "training_safety.json").write_text(json.dumps(safety, indent=2))
    return safety
