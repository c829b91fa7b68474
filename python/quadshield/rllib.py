"""`quadshield train --backend rllib`: RLlib PPO (new API stack, EnvRunners) on the Rust batch.

The env is not re-vectorised: each EnvRunner builds one :class:`~quadshield.envs.QuadVectorEnv`
of ``num_envs`` vehicles through Gymnasium's vector entry point
(``gym_env_vectorize_mode="vector_entry_point"``), so a runner steps its whole batch in one call
into the engine. The env's NEXT_STEP autoreset is the one RLlib's SingleAgentEnvRunner expects.

:func:`train_rllib` writes what the stable-baselines3 path writes (``meta.json``,
``training_safety.json`` with :class:`~quadshield.train.SafetyCounter`'s keys, ``curve.json``,
``evaluation.json``), plus ``policy.npz``: the RLModule's actor network (the deterministic mean
action) exported to NumPy, which :func:`quadshield.trained.load_policy` wraps, so ``quadshield
bench --policies sb3:<out>`` flies it without Ray or PyTorch; and ``rllib_checkpoint/``:
RLlib's own checkpoint of the algorithm. ``pip install 'quadshield[ray]'``.
"""

from __future__ import annotations

import json
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from quadshield._extras import require
from quadshield.envs import QuadVectorEnv
from quadshield.evaluation import evaluate, meets_targets
from quadshield.registration import SCENARIOS
from quadshield.safety import add_step, new_totals
from quadshield.trained import MLPPolicy, TrainedPolicy

__all__ = [
    "PPO_RLLIB_DEFAULTS",
    "RLLIB_ENV",
    "export_module",
    "make_env",
    "train_rllib",
]

#: The name the env creator is registered under with Tune (on every process that builds one).
RLLIB_ENV = "quadshield-rllib"

#: PPO's settings (RLlib names) unless told otherwise; the SB3 defaults of
#: :data:`quadshield.train.PPO_DEFAULTS` translated (128-step rollouts per vehicle, minibatches
#: of 1024, 5 epochs, 3e-4 decaying linearly to 0, the same discount and GAE, 64 × 64 tanh).
PPO_RLLIB_DEFAULTS: dict[str, Any] = {
    "rollout_fragment_length": 128,
    "minibatch_size": 1024,
    "num_epochs": 5,
    "lr": "lin_0.0003",
    "gamma": 0.99,
    "lambda_": 0.95,
    "fcnet_hiddens": [64, 64],
}


class _CountingVectorEnv(QuadVectorEnv):
    """The vector env, counting what :class:`quadshield.train.SafetyCounter` counts over every
    step it takes (read from the engine's info columns in bulk)."""

    def __init__(self, *args: Any, **kwargs: Any):
        super().__init__(*args, **kwargs)
        self.safety_totals = new_totals()

    def step(self, actions: Any):
        out = super().step(actions)
        add_step(self.safety_totals, out[4])
        return out


def make_env(config: Mapping[str, Any]) -> QuadVectorEnv:
    """RLlib's env creator: ``config`` holds ``env_id`` (a registered id or a scenario),
    ``num_envs`` (added by the EnvRunner) and the env's keywords (settings, ``shield``)."""
    cfg = dict(config)
    num_envs = int(cfg.pop("num_envs", 1))
    env_id = cfg.pop("env_id", "paper")
    return _CountingVectorEnv(num_envs=num_envs, scenario=SCENARIOS.get(env_id, env_id), **cfg)


def _linear_layers(state: Mapping[str, Any], prefix: str) -> list[tuple[np.ndarray, np.ndarray]]:
    """The (weight, bias) pairs under `prefix` (``...mlp.<i>.weight``), in layer order."""
    idx = sorted(
        {int(k[len(prefix) :].split(".")[0]) for k in state if k.startswith(prefix)},
    )
    return [
        (
            np.asarray(state[f"{prefix}{i}.weight"], np.float32),
            np.asarray(state[f"{prefix}{i}.bias"], np.float32),
        )
        for i in idx
    ]


def export_module(module: Any, model_config: Mapping[str, Any], path: str | Path) -> MLPPolicy:
    """Writes the actor of RLlib's default PPO torch RLModule (encoder then pi head) to
    `path` (npz) and returns it as an :class:`MLPPolicy`."""
    state = {k: v.detach().cpu().numpy() for k, v in module.state_dict().items()}
    enc = "encoder.actor_encoder.net.mlp."
    if not any(k.startswith(enc) for k in state):
        enc = "encoder.encoder.net.mlp."  # shared value layers
    encoder = _linear_layers(state, enc)
    head = _linear_layers(state, "pi.net.mlp.")
    if not encoder or not head:
        raise ValueError(f"not RLlib's default PPO module: {sorted(state)}")
    enc_act = model_config.get("fcnet_activation", "tanh")
    head_act = model_config.get("head_fcnet_activation", "relu")
    acts = [enc_act] * len(encoder) + [head_act] * (len(head) - 1) + ["linear"]
    layers = [(w, b, a) for (w, b), a in zip(encoder + head, acts, strict=True)]
    action_dim = head[-1][0].shape[0] // 2
    arrays: dict[str, Any] = {"activations": np.array(acts), "action_dim": action_dim}
    for i, (w, b, _) in enumerate(layers):
        arrays[f"w{i}"], arrays[f"b{i}"] = w, b
    np.savez(path, **arrays)
    return MLPPolicy(layers, action_dim)


def _lr(value: Any, timesteps: int) -> Any:
    """``"lin_<start>"`` as RLlib's piecewise schedule (start to 0 over the budget)."""
    if isinstance(value, str):
        if not value.startswith("lin_"):
            raise ValueError(f"`lr` must be a number or 'lin_<start>', got {value!r}")
        return [[0, float(value[4:])], [int(timesteps), 0.0]]
    return value


def train_rllib(
    env_id: str,
    shield: bool,
    timesteps: int,
    seed: int,
    out: str | Path,
    num_env_runners: int = 1,
    num_envs: int = 32,
    hyperparameters: Mapping[str, Any] | None = None,
    eval_every: int = 0,
    eval_vehicles: int = 16,
    defaults: bool = True,
    checkpoint: bool = True,
    progress: bool = False,
    **settings: Any,
) -> dict[str, Any]:
    """Trains RLlib PPO with `num_env_runners` EnvRunners (0: sampling in this process), each
    stepping one batch of `num_envs` vehicles, until `timesteps` env steps (all vehicles
    together) were sampled; saves and evaluates the agent like :func:`quadshield.train.train`
    and returns the same summary. Starts a local Ray (``num_env_runners + 1`` CPUs) unless one
    is running or connected. ``settings`` override the training defaults (:func:`quadshield.train.train_settings`);
    ``hyperparameters`` override :data:`PPO_RLLIB_DEFAULTS` (any keyword of
    ``PPOConfig.training``, plus ``rollout_fragment_length`` and ``fcnet_hiddens``)."""
    require("quadshield train --backend rllib", "ray", ("ray", "torch"))
    import ray
    import torch
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.tune.registry import register_env

    from quadshield.train import _ENV_IDS, _flat, _jsonable, library_versions, train_settings

    for name, value, least in (
        ("timesteps", timesteps, 1),
        ("eval_every", eval_every, 0),
        ("num_env_runners", num_env_runners, 0),
        ("num_envs", num_envs, 1),
    ):
        if isinstance(value, bool) or not isinstance(value, int) or value < least:
            raise ValueError(f"`{name}` must be an integer >= {least}, got {value!r}")
    env_id = _ENV_IDS.get(env_id, env_id)
    if env_id not in SCENARIOS:
        raise ValueError(f"`env_id` must be one of {sorted(SCENARIOS)}, got {env_id!r}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    kwargs = train_settings(settings, defaults, bool(shield), env_id)
    probe = QuadVectorEnv(num_envs=1, scenario=SCENARIOS[env_id], shield=shield, **kwargs)
    hp = {**PPO_RLLIB_DEFAULTS, **(hyperparameters or {})}
    runners = max(num_env_runners, 1)
    fragment = int(hp.pop("rollout_fragment_length"))
    hidden = list(hp.pop("fcnet_hiddens"))
    batch = int(hp.pop("train_batch_size_per_learner", fragment * num_envs * runners))
    hp["minibatch_size"] = min(int(hp["minibatch_size"]), batch)
    model_config = {"fcnet_hiddens": hidden, "fcnet_activation": "tanh"}
    torch.set_num_threads(1)

    started = not ray.is_initialized()
    if started:
        ray.init(num_cpus=num_env_runners + 1, include_dashboard=False, log_to_driver=False)
    register_env(RLLIB_ENV, make_env)
    config = (
        PPOConfig()
        .environment(env=RLLIB_ENV, env_config={"env_id": env_id, "shield": shield, **kwargs})
        .env_runners(
            num_env_runners=num_env_runners,
            num_envs_per_env_runner=num_envs,
            gym_env_vectorize_mode="vector_entry_point",
            rollout_fragment_length=fragment,
            num_cpus_per_env_runner=1,
        )
        .training(
            train_batch_size_per_learner=batch,
            **{k: _lr(v, timesteps) if k == "lr" else v for k, v in hp.items()},
        )
        .rl_module(model_config=model_config)
        .debugging(seed=seed, log_level="ERROR")
    )
    meta = {
        "env_id": env_id,
        "env_kwargs": kwargs,
        "env_settings": probe.core.settings,
        "shield": shield,
        "algo": "ppo",
        "backend": "rllib",
        "buffer_action": "own",
        "hyperparameters": {
            **hp,
            "rollout_fragment_length": fragment,
            "train_batch_size_per_learner": batch,
            "fcnet_hiddens": hidden,
        },
        "timesteps": timesteps,
        "num_envs": num_envs,
        "num_env_runners": num_env_runners,
        "seed": seed,
        "versions": {**library_versions(), "ray": ray.__version__},
    }
    algo = config.build_algo()
    try:
        policy_file = out / "policy.npz"

        def snapshot() -> TrainedPolicy:
            return TrainedPolicy(
                export_module(algo.get_module(), model_config, policy_file), meta, None
            )

        def totals() -> dict[str, int]:
            parts = algo.env_runner_group.foreach_env_runner(
                lambda r: dict(r.env.unwrapped.safety_totals) if r.env is not None else None
            )
            summed = new_totals()
            for p in parts:
                for k, v in (p or {}).items():
                    summed[k] += v
            return summed

        points: list[dict[str, Any]] = []
        t0 = time.perf_counter()
        eval_seconds = 0.0
        flown = 0
        next_eval = eval_every
        iterations = 0
        while flown < timesteps:
            result = algo.train()
            iterations += 1
            flown = int(result["env_runners"]["num_env_steps_sampled_lifetime"])
            if progress:
                ret = result["env_runners"].get("episode_return_mean", float("nan"))
                print(f"rllib: {flown}/{timesteps} steps, episode return {ret:.4g}", flush=True)
            if eval_every > 0 and (flown >= next_eval or flown >= timesteps):
                next_eval = (flown // eval_every + 1) * eval_every
                t = time.perf_counter()
                so_far = totals()
                ev = evaluate(snapshot(), num_envs=eval_vehicles)
                points.append(
                    {
                        "timesteps": flown,
                        "wall_s": t - t0 - eval_seconds,
                        "training_unsafe_steps": so_far["unsafe_steps"],
                        "training_interventions": so_far["shield_interventions"],
                        "episode_return_mean": result["env_runners"].get("episode_return_mean"),
                        **_flat(ev),
                    }
                )
                eval_seconds += time.perf_counter() - t
        seconds = time.perf_counter() - t0 - eval_seconds
        policy = snapshot()
        counts: dict[str, Any] = totals()
        if checkpoint:
            algo.save_to_path(str((out / "rllib_checkpoint").resolve()))
    finally:
        algo.stop()
        if started:
            ray.shutdown()
    meta.update(
        iterations=iterations,
        timesteps_flown=flown,
        seconds_training=seconds,
        seconds_curve_evaluations=eval_seconds,
        env_steps_per_second=flown / seconds,
    )
    (out / "meta.json").write_text(json.dumps(meta, indent=2, default=_jsonable))
    counts["unsafe_steps_per_1000"] = (
        1000.0 * counts["unsafe_steps"] / max(counts["vehicle_steps"], 1)
    )
    safety = {"timesteps": timesteps, "shield": shield, **counts}
    (out / "training_safety.json").write_text(json.dumps(safety, indent=2))
    (out / "curve.json").write_text(json.dumps(points, indent=2, default=_jsonable))
    t1 = time.perf_counter()
    final = evaluate(policy, num_envs=eval_vehicles)
    meta["seconds_final_evaluation"] = time.perf_counter() - t1
    (out / "meta.json").write_text(json.dumps(meta, indent=2, default=_jsonable))
    report = {"evaluation": final, "targets": meets_targets(final)}
    (out / "evaluation.json").write_text(json.dumps(report, indent=2, default=_jsonable))
    return {**meta, "training_safety": safety, **report}
