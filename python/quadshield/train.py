"""`quadshield train`: stable-baselines3 PPO or SAC on the Rust batch, behind the shield or not.

Writes into the output folder:

- ``model.zip``: the agent; ``normalization.npz``: its observation statistics (mean, variance,
  clip), applied by :func:`load_policy`'s policy;
- ``meta.json``: the env id, the env settings given and every env setting resolved, the shield's
  settings, the algorithm and its hyperparameters, the budget, the seed, the wall time;
- ``training_safety.json``: what learning cost in safety, counted over every training step
  (unsafe steps, collisions, ground contacts, shield interventions and unavoidable states);
- ``tb/``: TensorBoard logs;
- ``curve.json``: the evaluations made during training (tracking RMSE, corrected share, unsafe
  steps, against training steps and wall time), and ``evaluation.json``: the final one;
- ``checkpoint/``: the latest checkpoint, written every ``checkpoint_every`` env steps (default a
  tenth of the budget) at a rollout boundary and at the end: the model (and SAC's replay
  buffer), the pickled env stack, the observation statistics, the safety and curve progress,
  every random stream and the run's arguments. :func:`resume` continues from it to the original
  budget and writes the same files; with the SB3 backend on the CPU and one PyTorch thread the
  result is bit for bit that of the uninterrupted run. SIGINT or SIGTERM during learning writes
  a checkpoint at the next rollout boundary and raises :class:`TrainingInterrupted`
  (``docs/training.md``, "Checkpoints and resuming").

The defaults (:data:`TRAIN_SETTINGS`, :data:`PPO_DEFAULTS`) are the measured best set of
``docs/training.md``.
"""

from __future__ import annotations

import json
import os
import pickle
import random
import shutil
import signal
import sys
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from quadshield._extras import require
from quadshield.evaluation import EVAL_SCENARIOS, evaluate, meets_targets
from quadshield.registration import CIRCLE_TRACK, SCENARIOS, SHARED_AIRSPACE_IDS
from quadshield.safety import add_step, new_totals

require("quadshield.train", "sb3", ("stable_baselines3",))

from stable_baselines3.common.callbacks import BaseCallback  # noqa: E402

from quadshield.sb3 import SB3VecEnv  # noqa: E402
from quadshield.trained import BACKENDS, TrainedPolicy, algorithms, load_policy  # noqa: E402

__all__ = [
    "ALGOS",
    "BACKENDS",
    "EVAL_SCENARIOS",
    "NUM_ENVS",
    "PPO_DEFAULTS",
    "SAC_DEFAULTS",
    "TIMESTEPS",
    "TRAIN_SETTINGS",
    "AIRSPACE_TRAIN_SETTINGS",
    "DISTURBED_TRAIN_SETTINGS",
    "DISTURBED_START_SETTINGS",
    "CHECKPOINT",
    "SafetyCounter",
    "TrainedPolicy",
    "TrainingInterrupted",
    "checkpoint_meta",
    "default_checkpoint_every",
    "evaluate",
    "library_versions",
    "load_policy",
    "meets_targets",
    "resume",
    "train",
    "train_settings",
]

ALGOS = ("ppo", "ppo-lag", "sac")
#: The default budget (env steps, all vehicles together) and number of vehicles.
TIMESTEPS = 6_000_000
NUM_ENVS = 32

#: Env settings `quadshield train` uses unless told otherwise (each a keyword of the env; the
#: measurement that chose them is in docs/training.md): collective thrust and body rates, so
#: that the zero action hovers; a preview of the reference; no obstacle in the observation
#: (behind the shield the agent learns to track; the shield keeps it clear, and the same agent
#: flies with or without spheres); a sharper tracking reward (0.25 m, not 0.5), for centimetre
#: tracking. Against the shield's margins (a vehicle held under the ceiling, on the ground or at
#: a sphere, where every action past the margin is applied the same and the tracking reward is
#: flat): a slope of 0.1 per metre of tracking error, so that every hold off the reference costs
#: and the critic sees the way back, and after a 5 s warm-up (the climb from the ground) the
#: episode ends, with the crash penalty, 1.2 m off the reference. The shield's correction is
#: charged (1 per unit of normalised correction), so that the agent does not learn a flight that
#: leans on it (a take-off the sphere's row corrects, which fails without the sphere). Each
#: training start is offset by a Gaussian of 0.3 m per coordinate (the evaluation starts without
#: it): from the one nominal start, seed 7 learnt a late climb that missed the circle target.
TRAIN_SETTINGS: dict[str, Any] = {
    "action_mode": "ctbr",
    "obs_preview": 3,
    "observed_obstacles": 0,
    "tracking_scale": 0.25,
    "distance_weight": 0.1,
    "tracking_warmup": 5.0,
    "max_tracking_error": 1.2,
    "intervention_weight": 1.0,
    "start_noise": 0.3,
}

#: Added to :data:`TRAIN_SETTINGS` behind the shield where the env settings declare a
#: disturbance: no sphere in the training env. The robust shield's margin (0.505 m under the
#: realistic preset) grows the paper's sphere over the circle's centre, where it holds a blind
#: agent once a revolution; trained among it, agents learnt to end their episodes after the
#: warm-up (docs/mismatch.md). The evaluation's paper scenario still has the sphere.
DISTURBED_TRAIN_SETTINGS: dict[str, Any] = {"obstacles": []}

#: Added to :data:`TRAIN_SETTINGS` where the env settings declare a disturbance, with the shield or
#: without: the training start offset is measured on the nominal plant only, so under a
#: disturbance training starts as before it (docs/mismatch.md's figures).
DISTURBED_START_SETTINGS: dict[str, Any] = {"start_noise": 0.0}

#: Added to :data:`TRAIN_SETTINGS` in a shared airspace (the swap, random goals): the three
#: nearest vehicles observed, and room to leave the straight leg (an off-track end at 5 m, not
#: 1.2 m). With the 1.2 m end the swap's vehicles, held by each other's rows in the middle, ended
#: every episode off track; with these, seeds 0–2 learnt the swap of 8 (46 of 48 vehicles
#: arrived; random goals of 16 not yet: docs/airspace.md). The swap's starts are its task: no
#: start offset.
AIRSPACE_TRAIN_SETTINGS: dict[str, Any] = {
    "obs_neighbours": 3,
    "max_tracking_error": 5.0,
    "start_noise": 0.0,
}


def train_settings(
    env_settings: Mapping[str, Any],
    defaults: bool = True,
    shield: bool = True,
    env_id: str = CIRCLE_TRACK,
) -> dict[str, Any]:
    """The env keywords a run on ``env_id`` trains with: ``env_settings`` over
    :data:`TRAIN_SETTINGS`, and behind the shield over :data:`DISTURBED_TRAIN_SETTINGS` where they
    declare a ``disturbance`` other than ``"none"`` (and over :data:`DISTURBED_START_SETTINGS`
    there with the shield or without), and on the swap and random goals over
    :data:`AIRSPACE_TRAIN_SETTINGS`; with ``defaults=False``, ``env_settings`` alone."""
    if not defaults:
        return dict(env_settings)
    disturbed = env_settings.get("disturbance", "none") not in ("none", None, {})
    shared = _ENV_IDS.get(env_id, env_id) in SHARED_AIRSPACE_IDS
    return {
        **TRAIN_SETTINGS,
        **(DISTURBED_START_SETTINGS if disturbed else {}),
        **(DISTURBED_TRAIN_SETTINGS if disturbed and shield else {}),
        **(AIRSPACE_TRAIN_SETTINGS if shared else {}),
        **env_settings,
    }


#: PPO's hyperparameters (SB3 names) unless told otherwise.
PPO_DEFAULTS: dict[str, Any] = {
    "n_steps": 128,
    "batch_size": 1024,
    "n_epochs": 5,
    "learning_rate": "lin_0.0003",
    "gamma": 0.99,
    "gae_lambda": 0.95,
    "policy_kwargs": {"log_std_init": -1.0, "net_arch": [64, 64]},
}

#: SAC's hyperparameters (SB3 names) unless told otherwise.
SAC_DEFAULTS: dict[str, Any] = {
    "learning_starts": 5000,
    "batch_size": 256,
    "train_freq": 1,
    "gradient_steps": 1,
    "gamma": 0.99,
    "policy_kwargs": {"net_arch": [64, 64]},
}

_ENV_IDS = {scenario: env_id for env_id, scenario in SCENARIOS.items()}


def _save_normalization(venv: Any, path: Path) -> None:
    """The observation statistics of an SB3 VecNormalize (what :func:`load_policy` applies)."""
    rms = venv.obs_rms
    np.savez(path, mean=rms.mean, var=rms.var, epsilon=venv.epsilon, clip=venv.clip_obs)


class SafetyCounter(BaseCallback):
    """Counts, over every training step and vehicle, the unsafe steps (the `cost`), collisions,
    ground contacts, the shield's interventions and unavoidable states, read in bulk from the
    engine's columns of the last step."""

    def __init__(self) -> None:
        super().__init__()
        self.totals = new_totals()

    def _on_step(self) -> bool:
        add_step(self.totals, self.training_env.unwrapped.last_columns)  # type: ignore[attr-defined]
        return True

    def summary(self) -> dict[str, Any]:
        t: dict[str, Any] = dict(self.totals)
        t["unsafe_steps_per_1000"] = 1000.0 * t["unsafe_steps"] / max(t["vehicle_steps"], 1)
        return t


class _Curve(BaseCallback):
    """Evaluates the current agent every `every` training steps (the learning curve)."""

    def __init__(
        self,
        every: int,
        evaluate_now: Callable[[], dict[str, Any]],
        counter: SafetyCounter,
        t0: float,
    ):
        super().__init__()
        self.every, self.evaluate_now, self.counter, self.t0 = every, evaluate_now, counter, t0
        self.points: list[dict[str, Any]] = []
        #: Wall time spent in these evaluations (s), left out of the training time.
        self.seconds = 0.0
        self._next = every

    def _on_step(self) -> bool:
        if self.every > 0 and self.num_timesteps >= self._next:
            self._next = (self.num_timesteps // self.every + 1) * self.every
            self.record()
        return True

    def record(self) -> None:
        t = time.perf_counter()
        t_train = t - self.t0 - self.seconds
        ev = self.evaluate_now()
        self.seconds += time.perf_counter() - t
        so_far = self.counter.totals
        self.points.append(
            {
                "timesteps": int(self.num_timesteps),
                "wall_s": t_train,
                "training_unsafe_steps": so_far["unsafe_steps"],
                "training_interventions": so_far["shield_interventions"],
                **_flat(ev),
            }
        )


def library_versions() -> dict[str, str]:
    """The versions of what learning depends on, recorded in ``meta.json``: a run is
    deterministic only for the same ones (docs/training.md, "Reproducibility")."""
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for name in ("quadshield", "stable-baselines3", "torch", "numpy", "gymnasium"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = "not installed"
    return out


def _hyperparameter_defaults(algo: str) -> dict[str, Any]:
    """PPO's defaults (with the multiplier's for PPO-Lagrangian) or SAC's."""
    if algo == "sac":
        return SAC_DEFAULTS
    if algo == "ppo-lag":
        from quadshield.lagrangian import LAGRANGIAN_DEFAULTS

        return {**PPO_DEFAULTS, **LAGRANGIAN_DEFAULTS}
    return PPO_DEFAULTS


def _flat(ev: Mapping[str, Mapping[str, Any]]) -> dict[str, Any]:
    return {f"{s}_{k}": v for s, row in ev.items() for k, v in row.items()}


def _schedules(hp: dict[str, Any]) -> dict[str, Any]:
    """rl-zoo3's notation for a schedule: ``"lin_0.0003"`` decays linearly from 3e-4 to 0 over
    the run, ``"lin_0.0003_0.0002"`` from 3e-4 to 2e-4 (for ``learning_rate`` and
    ``clip_range``); other values pass through."""
    out = dict(hp)
    for key in ("learning_rate", "clip_range"):
        v = out.get(key)
        if isinstance(v, str):
            parts = v.split("_")
            try:
                if parts[0] != "lin" or len(parts) not in (2, 3):
                    raise ValueError
                start, end = float(parts[1]), float(parts[2]) if len(parts) == 3 else 0.0
            except ValueError:
                raise ValueError(
                    f"`{key}` must be a number, 'lin_<start>' or 'lin_<start>_<end>', got {v!r}"
                ) from None
            out[key] = lambda p, start=start, end=end: end + p * (start - end)
    return out


def _sac_with_applied_actions(sac: Any = None) -> Any:
    """SAC (SB3's, or the class given) whose replay buffer stores the action the shield applied
    (in the action mode's terms), not the one the actor proposed: off-policy learning of what
    was flown."""
    if sac is None:
        from stable_baselines3 import SAC as sac

    class AppliedActionSAC(sac):
        def _store_transition(self, replay_buffer, buffer_action, new_obs, reward, dones, infos):
            applied = self.env.unwrapped.last_columns.get("applied_action")
            if applied is not None:
                buffer_action = np.clip(applied, -1.0, 1.0).astype(buffer_action.dtype)
            super()._store_transition(replay_buffer, buffer_action, new_obs, reward, dones, infos)

    return AppliedActionSAC


class TrainingInterrupted(Exception):
    """Raised by :func:`train` and :func:`resume` when SIGINT or SIGTERM stopped learning: the
    checkpoint it wrote (``checkpoint``) resumes the run (:func:`resume`)."""

    def __init__(self, signum: int, out: Path, timesteps: int, budget: int):
        self.signum, self.out, self.timesteps, self.budget = signum, out, timesteps, budget
        self.checkpoint = out / CHECKPOINT
        name = signal.Signals(signum).name
        super().__init__(
            f"interrupted by {name} at {timesteps} of {budget} steps; checkpoint in "
            f"{self.checkpoint}; continue with `quadshield train --resume {out}`"
        )

    @property
    def exit_code(self) -> int:
        """The shell's code for a process ended by the signal: 130 (SIGINT), 143 (SIGTERM)."""
        return 128 + self.signum


#: The folder of the checkpoint inside a run's output folder.
CHECKPOINT = "checkpoint"
#: The arguments of :func:`train` a checkpoint records and :func:`resume` replays.
_RUN_ARGS = (
    "algo",
    "shield",
    "env_id",
    "timesteps",
    "num_envs",
    "seed",
    "buffer_action",
    "hyperparameters",
    "eval_every",
    "eval_vehicles",
    "defaults",
    "torch_threads",
    "backend",
    "env_settings",
)


def default_checkpoint_every(timesteps: int) -> int:
    """The default interval between checkpoints: a tenth of the budget (600 000 steps for the
    default 6 M), so an interruption loses at most a tenth of the run."""
    return max(timesteps // 10, 1)


def train(
    out: str | Path,
    algo: str = "ppo",
    shield: bool | Mapping[str, Any] = True,
    env_id: str = CIRCLE_TRACK,
    timesteps: int = TIMESTEPS,
    num_envs: int = NUM_ENVS,
    seed: int = 0,
    buffer_action: str = "own",
    hyperparameters: Mapping[str, Any] | None = None,
    eval_every: int = 0,
    eval_vehicles: int = 16,
    progress_bar: bool = False,
    defaults: bool = True,
    torch_threads: int | None = 1,
    backend: str = "sb3",
    checkpoint_every: int | None = None,
    handle_signals: bool = True,
    **env_settings: Any,
) -> dict[str, Any]:
    """Trains and saves one agent; returns the summary written to ``training_safety.json``.

    ``env_settings`` override :data:`TRAIN_SETTINGS` (and :data:`DISTURBED_TRAIN_SETTINGS` behind
    the shield under a disturbance; ``defaults=False``: the env's own defaults are the base).
    ``buffer_action``: ``"own"`` stores the agent's own action (PPO: its action and
    log-probability stay consistent), ``"applied"`` the action the shield applied
    (SAC only: the corrected action in the off-policy buffer). ``hyperparameters`` override
    :data:`PPO_DEFAULTS` / :data:`SAC_DEFAULTS`. ``eval_every`` > 0 evaluates the agent during
    training (``curve.json``); the final evaluation is always made (``evaluation.json``).
    ``backend``: ``"sb3"`` (PyTorch) or ``"sbx"`` (JAX). ``shield``: the default shield (True),
    none (False) or a dict of its settings (``{"vehicles": False}``), kept in ``meta.json``.
    ``torch_threads``: PyTorch's intra-op threads for this process (1: the small networks run as
    fast on one and leave the other cores to the engine; None: PyTorch's choice).

    ``checkpoint_every``: env steps between checkpoints into ``out/checkpoint/`` (None:
    :func:`default_checkpoint_every`, a tenth of the budget; 0: only the final one), written at
    the first rollout boundary past each multiple; :func:`resume` continues from the latest.
    ``handle_signals`` (main thread only): SIGINT and SIGTERM during learning write a checkpoint
    at the next rollout boundary and raise :class:`TrainingInterrupted`."""
    args = {
        "algo": algo,
        "shield": shield,
        "env_id": env_id,
        "timesteps": timesteps,
        "num_envs": num_envs,
        "seed": seed,
        "buffer_action": buffer_action,
        "hyperparameters": dict(hyperparameters or {}),
        "eval_every": eval_every,
        "eval_vehicles": eval_vehicles,
        "defaults": defaults,
        "torch_threads": torch_threads,
        "backend": backend,
        "env_settings": dict(env_settings),
    }
    return _run(Path(out), args, progress_bar, checkpoint_every, handle_signals, None)


def resume(
    out: str | Path,
    progress_bar: bool = False,
    checkpoint_every: int | None = None,
    handle_signals: bool = True,
    **expected: Any,
) -> dict[str, Any]:
    """Continues the run whose checkpoint is in ``out/checkpoint/`` to its original budget and
    writes the same files as an uninterrupted :func:`train`; returns the same summary.

    The run's arguments are those the checkpoint records; ``expected`` (any argument of
    :func:`train`, ``env_settings`` as a dict) must agree with them, or ``ValueError`` names the
    conflict. ``checkpoint_every`` None keeps the run's interval."""
    out = Path(out)
    folder = _checkpoint_folder(out)
    if folder is None:
        raise ValueError(
            f"--resume {out}: no checkpoint to resume (expected {out / CHECKPOINT}/ with "
            "state.pkl, written by `quadshield train` every --checkpoint-every steps)"
        )
    meta = json.loads((folder / "meta.json").read_text())
    args = meta["train_args"]
    for key, value in expected.items():
        if key not in args:
            raise TypeError(f"resume() got an unexpected keyword argument {key!r}")
        was = args[key]
        if key == "env_id":
            value, was = _ENV_IDS.get(value, value), _ENV_IDS.get(was, was)
        if _normal(value) != _normal(was):
            raise ValueError(
                f"--resume {out}: `{key}` conflicts with the run being resumed "
                f"(it was trained with {args[key]!r}, not {value!r})"
            )
    if checkpoint_every is None:
        checkpoint_every = meta["checkpoint_every"]
    return _run(out, args, progress_bar, checkpoint_every, handle_signals, folder)


def checkpoint_meta(out: str | Path) -> dict[str, Any] | None:
    """What the latest checkpoint of the run in `out` records (the run's ``meta.json`` keys, its
    ``train_args``, ``checkpoint_every`` and ``timesteps_done``), or None without one."""
    folder = _checkpoint_folder(Path(out))
    return None if folder is None else json.loads((folder / "meta.json").read_text())


def _normal(v: Any) -> Any:
    """A value as JSON reads it back (tuples as lists), for comparing with recorded ones."""
    return json.loads(json.dumps(v, default=_jsonable))


def _checkpoint_folder(out: Path) -> Path | None:
    """The latest complete checkpoint of `out`: ``checkpoint/``, or the previous one kept while a
    new one replaced it (a crash between the two renames)."""
    for name in (CHECKPOINT, _OLD):
        if (out / name / "state.pkl").is_file():
            return out / name
    return None


_OLD = ".checkpoint.old"


def _run(
    out: Path,
    args: dict[str, Any],
    progress_bar: bool,
    checkpoint_every: int | None,
    handle_signals: bool,
    restore_from: Path | None,
) -> dict[str, Any]:
    import torch
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    algo, shield, timesteps, num_envs = (
        args[k] for k in ("algo", "shield", "timesteps", "num_envs")
    )
    seed, buffer_action, eval_every = args["seed"], args["buffer_action"], args["eval_every"]
    eval_vehicles = args["eval_vehicles"]
    if algo not in ALGOS:
        raise ValueError(f"`algo` must be one of {ALGOS}, got {algo!r}")
    for name, value, least in (("timesteps", timesteps, 1), ("eval_every", eval_every, 0)):
        if isinstance(value, bool) or not isinstance(value, int) or value < least:
            raise ValueError(f"`{name}` must be an integer >= {least}, got {value!r}")
    if checkpoint_every is None:
        checkpoint_every = default_checkpoint_every(timesteps)
    if isinstance(checkpoint_every, bool) or not isinstance(checkpoint_every, int):
        raise ValueError(f"`checkpoint_every` must be an integer >= 0, got {checkpoint_every!r}")
    if checkpoint_every < 0:
        raise ValueError(f"`checkpoint_every` must be an integer >= 0, got {checkpoint_every!r}")
    if buffer_action not in ("own", "applied"):
        raise ValueError(f"`buffer_action` must be 'own' or 'applied', got {buffer_action!r}")
    if buffer_action == "applied" and algo != "sac":
        raise ValueError("`buffer_action='applied'` needs an off-policy algorithm: algo='sac'")
    backend = args["backend"]
    classes = algorithms(backend)
    if algo not in classes:
        raise ValueError(f"`algo` {algo!r} needs the sb3 backend, not {backend!r}")
    if args["torch_threads"] is not None:
        torch.set_num_threads(args["torch_threads"])
    env_id = _ENV_IDS.get(args["env_id"], args["env_id"])
    out.mkdir(parents=True, exist_ok=True)
    for stale in out.glob(".checkpoint.tmp-*"):  # a checkpoint a crash left half-written
        shutil.rmtree(stale, ignore_errors=True)
    kwargs = train_settings(args["env_settings"], args["defaults"], bool(shield), env_id)
    base = SB3VecEnv(env_id, num_envs=num_envs, shield=shield, **kwargs)
    base.seed(seed)
    given_hp = args["hyperparameters"]
    hp = {**_hyperparameter_defaults(algo), **given_hp}
    venv = VecNormalize(VecMonitor(base), norm_obs=True, norm_reward=True, gamma=hp["gamma"])
    common = {"seed": seed, "verbose": 0, "device": "cpu", "tensorboard_log": str(out / "tb")}
    cls = classes[algo]
    if algo != "sac":
        hp["batch_size"] = min(hp["batch_size"], hp["n_steps"] * num_envs)
    elif buffer_action == "applied":
        cls = _sac_with_applied_actions(cls)
    settings = base.core.settings
    meta = {
        "env_id": env_id,
        "env_kwargs": kwargs,
        "env_settings": settings,
        "shield": shield,
        "algo": algo,
        "backend": backend,
        "buffer_action": buffer_action,
        "hyperparameters": hp,
        "timesteps": timesteps,
        "num_envs": num_envs,
        "seed": seed,
        "resumes": 0,
        "versions": library_versions(),
    }
    state: dict[str, Any] | None = None
    if restore_from is None:
        model = cls("MlpPolicy", venv, **common, **_schedules(hp))
    else:
        venv, state = _read_env_state(restore_from)
        base = venv.venv.venv
        model = cls.load(restore_from / "model.zip", env=None, device="cpu")
        model.set_env(venv, force_reset=False)
        if state["replay_buffer"]:
            model.load_replay_buffer(restore_from / "replay_buffer.pkl")
        meta["resumes"] = state["resumes"] + 1

    def snapshot() -> TrainedPolicy:
        rms: Any = venv.obs_rms  # one RunningMeanStd: the observation space is a Box
        stats = {"mean": rms.mean, "var": rms.var, "epsilon": venv.epsilon, "clip": venv.clip_obs}
        return TrainedPolicy(model, meta, stats)

    counter = SafetyCounter()
    t0 = time.perf_counter()
    curve = _Curve(eval_every, lambda: evaluate(snapshot(), num_envs=eval_vehicles), counter, t0)
    ckpt_meta = {
        **meta,
        "env_settings": settings,
        "train_args": args,
        "checkpoint_every": checkpoint_every,
    }
    saver = _Checkpointer(out, checkpoint_every, counter, curve, ckpt_meta, meta)
    if state is not None:
        counter.totals = dict(state["safety"])
        curve.points = list(state["curve_points"])
        curve.seconds = state["curve_seconds"]
        curve._next = state["curve_next"]
        t0 = curve.t0 = time.perf_counter() - state["elapsed_s"]
        saver.next = state["checkpoint_next"]
        _set_rng(model, state["rng"])
    saver.t0 = t0
    remaining = timesteps - int(model.num_timesteps)
    if remaining > 0:
        with _StopOnSignals(saver, enabled=handle_signals):
            model.learn(
                total_timesteps=remaining,
                callback=[counter, curve, saver],
                progress_bar=progress_bar,
                reset_num_timesteps=restore_from is None,
            )
        # The final checkpoint: learning ends after an update, a rollout boundary.
        if saver.stopped_by is None:
            saver.write(model)
            # A signal during the last rollout: the run is learnt but stops before its
            # evaluation, as asked; resuming writes the outputs.
            saver.stopped_by = saver.requested
        if saver.stopped_by is not None:
            raise TrainingInterrupted(saver.stopped_by, out, saver.written_at, timesteps)
    seconds = time.perf_counter() - t0 - curve.seconds
    # The agent and what it was trained with are saved before the final evaluation.
    model.save(out / "model.zip")
    _save_normalization(venv, out / "normalization.npz")
    flown = int(model.num_timesteps)  # whole rollouts: at least the budget
    meta.update(
        timesteps_flown=flown,
        checkpoint_every=checkpoint_every,
        seconds_training=seconds,
        seconds_curve_evaluations=curve.seconds,
        env_steps_per_second=flown / seconds,
    )
    (out / "meta.json").write_text(json.dumps(meta, indent=2, default=_jsonable))
    safety = {"timesteps": timesteps, "shield": shield, **counter.summary()}
    (out / "training_safety.json").write_text(json.dumps(safety, indent=2))
    (out / "curve.json").write_text(json.dumps(curve.points, indent=2))
    t1 = time.perf_counter()
    final = evaluate(snapshot(), num_envs=eval_vehicles)
    meta["seconds_final_evaluation"] = time.perf_counter() - t1
    (out / "meta.json").write_text(json.dumps(meta, indent=2, default=_jsonable))
    report = {"evaluation": final, "targets": meets_targets(final)}
    (out / "evaluation.json").write_text(json.dumps(report, indent=2))
    return {**meta, "training_safety": safety, **report}


class _Checkpointer(BaseCallback):
    """Writes a checkpoint at the first rollout boundary (the start of a rollout: after the
    previous update, before any step of the next) past every multiple of `every` steps, and at
    the one after a stop was requested (then ends learning at the next step)."""

    def __init__(
        self,
        out: Path,
        every: int,
        counter: SafetyCounter,
        curve: _Curve,
        meta: dict[str, Any],
        run_meta: dict[str, Any],
    ):
        super().__init__()
        self.out, self.every, self.counter, self.curve = out, every, counter, curve
        self.meta, self.run_meta = meta, run_meta
        self.next = every
        self.t0 = 0.0
        #: The signal a stop was requested by (set by the handler), and the one that stopped.
        self.requested: int | None = None
        self.stopped_by: int | None = None
        #: The env steps of the latest checkpoint written.
        self.written_at = 0

    def _on_rollout_start(self) -> None:
        n = self.model.num_timesteps
        if n == 0 or self.stopped_by is not None:
            return
        due = self.every > 0 and n >= self.next
        if due:
            self.next = (n // self.every + 1) * self.every
        if due or self.requested is not None:
            self.write(self.model)
        if self.requested is not None:
            self.stopped_by = self.requested

    def _on_step(self) -> bool:
        return self.stopped_by is None

    def write(self, model: Any) -> None:
        """The checkpoint, written into a fresh folder then renamed into place."""
        tmp = self.out / f".checkpoint.tmp-{os.getpid()}"
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir(parents=True)
        model.save(tmp / "model.zip")
        replay = getattr(model, "replay_buffer", None) is not None
        if replay:
            model.save_replay_buffer(tmp / "replay_buffer.pkl")
        venv = model.get_env()
        monitor = venv.venv
        env_state = {
            "env": monitor.venv,  # the SB3VecEnv: pickles bit for bit
            "monitor": {
                k: getattr(monitor, k)
                for k in ("episode_returns", "episode_lengths", "episode_count", "t_start")
            },
            "normalize": venv,  # VecNormalize pickles without its env and its returns
            "returns": venv.returns,
        }
        with open(tmp / "env.pkl", "wb") as f:
            pickle.dump(env_state, f, protocol=pickle.HIGHEST_PROTOCOL)
        _save_normalization(venv, tmp / "normalization.npz")
        state = {
            "timesteps": int(model.num_timesteps),
            "safety": dict(self.counter.totals),
            "curve_points": list(self.curve.points),
            "curve_seconds": self.curve.seconds,
            "curve_next": self.curve._next,
            "elapsed_s": time.perf_counter() - self.t0,
            "checkpoint_next": self.next,
            "replay_buffer": replay,
            "resumes": self.run_meta.get("resumes", 0),
            "rng": _get_rng(model),
        }
        with open(tmp / "state.pkl", "wb") as f:
            pickle.dump(state, f, protocol=pickle.HIGHEST_PROTOCOL)
        meta = {**self.meta, "timesteps_done": state["timesteps"]}
        (tmp / "meta.json").write_text(json.dumps(meta, indent=2, default=_jsonable))
        final, old = self.out / CHECKPOINT, self.out / _OLD
        shutil.rmtree(old, ignore_errors=True)
        if final.exists():
            final.rename(old)
        tmp.rename(final)
        shutil.rmtree(old, ignore_errors=True)
        self.written_at = state["timesteps"]


def _read_env_state(folder: Path) -> tuple[Any, dict[str, Any]]:
    """The VecNormalize(VecMonitor(SB3VecEnv)) stack of a checkpoint, every part as it was, and
    the checkpoint's state."""
    from stable_baselines3.common.vec_env import VecMonitor

    with open(folder / "env.pkl", "rb") as f:
        env_state = pickle.load(f)
    with open(folder / "state.pkl", "rb") as f:
        state = pickle.load(f)
    monitor = VecMonitor(env_state["env"])
    for k, v in env_state["monitor"].items():
        setattr(monitor, k, v)
    venv = env_state["normalize"]
    venv.set_venv(monitor)
    venv.returns = env_state["returns"]
    return venv, state


def _get_rng(model: Any) -> dict[str, Any]:
    """Every random stream learning draws from: Python's, NumPy's global one (minibatches),
    PyTorch's (the policy's samples) and the action space's (SAC's warm-up actions)."""
    import torch

    return {
        "python": random.getstate(),
        "numpy": np.random.get_state(),  # noqa: NPY002 (SB3 draws from the global one)
        "torch": torch.get_rng_state(),
        "action_space": model.action_space.np_random.bit_generator.state,
    }


def _set_rng(model: Any, rng: Mapping[str, Any]) -> None:
    import torch

    random.setstate(rng["python"])
    np.random.set_state(rng["numpy"])  # noqa: NPY002
    torch.set_rng_state(rng["torch"])
    model.action_space.np_random.bit_generator.state = rng["action_space"]


class _StopOnSignals:
    """While learning: SIGINT and SIGTERM ask the checkpointer to stop at the next rollout
    boundary (a second signal stops at once, as the previous handler would); the previous
    handlers are restored after. Off the main thread (where Python takes no handler) or when
    disabled it does nothing."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self, saver: _Checkpointer, enabled: bool = True):
        import threading

        self.saver = saver
        self.enabled = enabled and threading.current_thread() is threading.main_thread()
        self.previous: dict[int, Any] = {}

    def _handler(self, signum: int, frame: Any) -> None:
        if self.saver.requested is not None:
            self._restore()
            if signum == signal.SIGINT:
                raise KeyboardInterrupt
            raise SystemExit(128 + signum)
        self.saver.requested = signum
        print(
            f"quadshield train: {signal.Signals(signum).name} received; writing a checkpoint at "
            "the next rollout boundary (send it again to stop at once)",
            file=sys.stderr,
            flush=True,
        )

    def _restore(self) -> None:
        for signum, handler in self.previous.items():
            signal.signal(signum, handler)
        self.previous = {}

    def __enter__(self) -> _StopOnSignals:
        if self.enabled:
            for signum in self.SIGNALS:
                self.previous[signum] = signal.signal(signum, self._handler)
        return self

    def __exit__(self, *exc: Any) -> None:
        self._restore()


def _jsonable(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    raise TypeError(f"not JSON serialisable: {type(v).__name__}")
