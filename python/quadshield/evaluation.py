"""Flying a policy over a batch and measuring it: the one definition of every evaluation figure.

:func:`fly` steps a vector env (a :class:`~quadshield.envs.QuadVectorEnv`, or an engine
``_core.Batch``) with a policy (anything with SB3's ``predict``) and returns one metrics record,
the keys of :data:`METRICS`. ``train``, ``rllib``, ``sweep``, ``bench`` and ``paper`` all measure
through it, so a tracking RMSE, a collision or an unsafe step means the same everywhere.

Two ways to count episodes:

- ``episodes="first"``: each vehicle's first episode only (the evaluation of trained agents and of
  the paper scenario): a vehicle whose episode ends is left out of every count from then on, and
  the run stops once every vehicle's episode ended;
- ``episodes="all"``: every episode of ``steps`` steps (the bench): ended vehicles start again
  (the env's autoreset, or a masked reset for ``DISABLED``) and their new episodes count too.

A vehicle-step counts when it integrated the model (not a NEXT_STEP reset step) in a counted
episode. Shield statuses are counted by name (``quadshield.shield.STATUS_NAMES``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from typing import Any

import gymnasium
import numpy as np

from quadshield._core import STATUS_NAMES, settings_defaults
from quadshield.registration import CIRCLE_TRACK, SCENARIOS, SHARED_AIRSPACE_IDS

__all__ = [
    "AIRSPACE_EVAL_SCENARIOS",
    "AT_GOAL_M",
    "EVAL_SCENARIOS",
    "METRICS",
    "SKIP_S",
    "TURN_COMPLETE",
    "evaluate",
    "fly",
    "meets_targets",
    "reference_centre",
    "scenario_env",
]

#: The evaluation scenarios of the trained agents' targets: the circle alone and the paper
#: scenario (its sphere, whatever the agent trained among), the trained env's other settings
#: kept, each from the start position without noise (the paper start on the ground unless the
#: agent was trained from another).
EVAL_SCENARIOS: dict[str, dict[str, Any]] = {
    "circle": {"obstacles": [], "start_noise": 0.0},
    "paper": {"obstacles": settings_defaults("env", "paper")["obstacles"], "start_noise": 0.0},
}

#: The evaluation scenario of agents trained in a shared airspace (the swap, random goals): their
#: own env (its airspaces), from the starts without noise.
AIRSPACE_EVAL_SCENARIOS: dict[str, dict[str, Any]] = {"airspace": {"start_noise": 0.0}}
#: Distance (m) to the reference at the end of an episode that counts as arrived (the swap's goal).
AT_GOAL_M = 0.2

#: The first seconds of an episode (the climb from the start) that the tracking RMSE leaves out.
SKIP_S = 10.0
#: Turns about the reference circle's centre that count as a completed revolution.
TURN_COMPLETE = 0.98
#: Statuses that count as an infeasible shield QP (slack, the fallback, a failed solve).
_INFEASIBLE = ("relaxed", "backup", "solver_failed", "unavoidable")

#: Every key of :func:`fly`'s record, with its meaning.
METRICS: dict[str, str] = {
    "vehicles": "vehicles in the batch",
    "steps": "control steps asked for",
    "steps_flown": "control steps the batch took (fewer when every first episode ended)",
    "vehicle_steps": "counted vehicle-steps (integrated the model, in a counted episode): the denominator of the rates",
    "episodes": "counted episodes that ended (terminated or truncated) during the run",
    "episodes_ended_early": "counted episodes that terminated (unsafely, off track, out of bounds, diverged)",
    "episodes_without_collision": "ended episodes with no step inside an obstacle or below the ground",
    "mean_return": "mean undiscounted return of the ended episodes (None if none ended)",
    "tracking_rmse_after_10s": "position RMSE against the reference over the steps after the first 10 s of an episode (m; None if none lasted 10 s)",
    "tracking_rmse_all": "position RMSE against the reference over every counted step (m; None if none)",
    "unsafe_steps": "steps ending inside an obstacle or below the ground (the `cost`)",
    "unsafe_per_1000": "unsafe steps per 1000 counted vehicle-steps",
    "collision_steps": "steps ending inside an obstacle",
    "ground_contact_steps": "steps ending below the ground",
    "collisions": "vehicles with at least one step inside an obstacle",
    "ground_contacts": "vehicles with at least one step below the ground",
    "out_of_bounds": "episodes ended by leaving the arena",
    "diverged": "episodes ended by a diverged state",
    "off_track": "episodes ended off track (`max_tracking_error`)",
    "min_distance": "smallest signed distance to an obstacle surface (m; None without obstacles)",
    "min_barrier": "smallest shield barrier value (None without a shield)",
    "vehicle_collisions": "vehicles with at least one step in contact with another vehicle of their airspace (0 alone)",
    "min_separation": "smallest distance (m) between the surfaces of two vehicles of an airspace (None alone)",
    "arrived": "vehicles whose first episode ran to its end (truncated) within 0.2 m of the reference at its last step (the swap's goal)",
    "revolutions_completed": "vehicles whose first episode turned at least 0.98 times about the reference circle's centre",
    "mean_turns": "mean turns about the reference circle's centre over the vehicles' first episodes",
    "corrected_steps": "counted steps where the shield changed the action",
    "corrected_share": "share of counted steps where the shield changed the action",
    "shield_statuses": "counted steps per shield status, by name (empty without a shield)",
    "unavoidable_steps": "counted steps the shield reported `unavoidable`",
    "infeasible_qps": "counted steps the shield needed slack, its fallback or found no solution",
    "mean_correction": "mean |u - u_nom| (N) over the steps the shield changed",
    "slack_used": "sum of the shield QP's slack",
    "max_slack": "largest shield QP slack of one step",
    "env_seconds": "wall time in env.step (s)",
    "policy_seconds": "wall time in policy.predict (s)",
}


def reference_centre(core: Any) -> np.ndarray:
    """The centre of the reference circle of an engine batch (x, y)."""
    return np.asarray(core.settings["reference"]["center"], np.float64)[:2]


def _core_of(env: Any) -> Any:
    unwrapped = getattr(env, "unwrapped", env)
    return getattr(unwrapped, "core", unwrapped)


def _disabled_autoreset(env: Any) -> bool:
    mode = getattr(env, "metadata", {}).get("autoreset_mode")
    return mode is not None and getattr(mode, "name", str(mode)).upper() == "DISABLED"


def fly(
    policy: Any,
    env: Any,
    steps: int,
    *,
    seed: int | None = None,
    observation: Any = None,
    episodes: str = "first",
    deterministic: bool = True,
    on_step: Any = None,
    until_vehicle_steps: int | None = None,
) -> dict[str, Any]:
    """Flies ``policy`` on ``env`` for ``steps`` control steps and returns the record of
    :data:`METRICS`.

    The env is reset with ``seed`` unless ``observation`` (the current observation of an env
    already reset) is given. ``episodes``: ``"first"`` or ``"all"`` (module docstring).
    ``on_step(info, counted)``, if given, is called after every step with the step's info and the
    mask of the vehicles counted in it (a figure's trace). ``until_vehicle_steps``: stop earlier,
    once that many vehicle-steps were counted (``steps`` stays the most control steps)."""
    if episodes not in ("first", "all"):
        raise ValueError(f"`episodes` must be 'first' or 'all', got {episodes!r}")
    if isinstance(steps, bool) or not isinstance(steps, int) or steps < 1:
        raise ValueError(f"`steps` must be an integer >= 1, got {steps!r}")
    core = _core_of(env)
    n, dt = core.num_envs, core.dt
    disabled = _disabled_autoreset(env)
    obs = env.reset(seed=seed)[0] if observation is None else observation
    skip = int(round(SKIP_S / dt))
    centre = reference_centre(core)

    def phase() -> np.ndarray:
        p = core.states[:, :2] - centre
        return np.arctan2(p[:, 1], p[:, 0])

    first = np.ones(n, bool)  # still in its first episode
    alive = np.ones(n, bool)  # its steps count
    ep_steps = np.zeros(n, np.int64)
    ep_return = np.zeros(n)
    ep_unsafe = np.zeros(n, bool)
    collided = np.zeros(n, bool)
    grounded = np.zeros(n, bool)
    met = np.zeros(n, bool)  # in contact with another vehicle
    arrived = np.zeros(n, bool)
    min_separation = math.inf
    shared = False
    returns: list[float] = []
    c: dict[str, Any] = dict.fromkeys(
        (
            "vehicle_steps", "episodes", "episodes_ended_early", "episodes_without_collision",
            "unsafe_steps", "collision_steps", "ground_contact_steps", "out_of_bounds",
            "diverged", "off_track", "corrected", "counted_late", "counted_all",
        ),
        0,
    )  # fmt: skip
    sq_late = sq_all = correction = slack = max_slack = 0.0
    min_distance = min_barrier = math.inf
    statuses = np.zeros(len(STATUS_NAMES), np.int64)
    has_shield = False
    prev = phase()
    turns = np.zeros(n)
    t_env = t_policy = 0.0
    flown = 0
    for _ in range(steps):
        t0 = time.perf_counter()
        action, _ = policy.predict(obs, deterministic=deterministic)
        t1 = time.perf_counter()
        obs, reward, term, trunc, info = env.step(action)
        t_env += time.perf_counter() - t1
        t_policy += t1 - t0
        flown += 1
        live = alive.copy()
        if "was_reset" in info:
            live &= ~info["was_reset"]
        done = (term | trunc) & live
        k = int(live.sum())
        c["vehicle_steps"] += k
        ep_steps += live
        ep_return += np.where(live, reward, 0.0)
        col = info["collision"] & live
        gnd = info["ground_contact"] & live
        unsafe = col | gnd
        c["collision_steps"] += int(col.sum())
        c["ground_contact_steps"] += int(gnd.sum())
        c["unsafe_steps"] += int(unsafe.sum())
        collided |= col
        grounded |= gnd
        if "vehicle_collision" in info:
            shared = True
            met |= info["vehicle_collision"] & live
            if k:
                min_separation = min(min_separation, float(info["min_separation"][live].min()))
        arrived |= trunc & ~term & live & first & (info["tracking_error"] < AT_GOAL_M)
        ep_unsafe |= unsafe
        for key in ("out_of_bounds", "diverged", "off_track"):
            c[key] += int((info[key] & done).sum())
        err = info["tracking_error"]
        finite = live & np.isfinite(err)
        sq_all += float(np.sum(err[finite] ** 2))
        late = finite & (ep_steps > skip)
        sq_late += float(np.sum(err[late] ** 2))
        c["counted_late"] += int(late.sum())
        c["counted_all"] += int(finite.sum())
        if k:
            min_distance = min(min_distance, float(info["min_distance"][live].min()))
        if "shield_status" in info:
            has_shield = True
            iv = info["shield_intervened"] & live
            c["corrected"] += int(iv.sum())
            correction += float(info["shield_correction"][iv].sum())
            slack += float(info["shield_slack"][live].sum())
            if k:
                max_slack = max(max_slack, float(info["shield_slack"][live].max()))
            statuses += np.bincount(info["shield_status"][live], minlength=len(statuses))[
                : len(statuses)
            ]
            if k:
                min_barrier = min(min_barrier, float(info["barrier_min"][live].min()))
        a = phase()
        turns += np.where(live & first, (a - prev + np.pi) % (2 * np.pi) - np.pi, 0.0)
        prev = a
        if on_step is not None:
            on_step(info, live)
        if done.any():
            c["episodes"] += int(done.sum())
            c["episodes_ended_early"] += int((term & live).sum())
            c["episodes_without_collision"] += int((done & ~ep_unsafe).sum())
            returns.extend(ep_return[done].tolist())
            ep_return[done] = 0.0
            ep_unsafe[done] = False
            ep_steps[done] = 0
            first &= ~done
            if episodes == "first":
                alive &= ~done
        ended = term | trunc
        if episodes == "first" and not alive.any():
            break
        if until_vehicle_steps is not None and c["vehicle_steps"] >= until_vehicle_steps:
            break
        if disabled and ended.any():
            # DISABLED autoreset asks for the ended vehicles' reset before their next step.
            obs, _ = env.reset(options={"reset_mask": ended})
    vs = c["vehicle_steps"]
    counts = {name: int(statuses[code]) for code, name in STATUS_NAMES.items() if code}
    return {
        "vehicles": n,
        "steps": steps,
        "steps_flown": flown,
        "vehicle_steps": vs,
        "episodes": c["episodes"],
        "episodes_ended_early": c["episodes_ended_early"],
        "episodes_without_collision": c["episodes_without_collision"],
        "mean_return": float(np.mean(returns)) if returns else None,
        "tracking_rmse_after_10s": math.sqrt(sq_late / c["counted_late"])
        if c["counted_late"]
        else None,
        "tracking_rmse_all": math.sqrt(sq_all / c["counted_all"]) if c["counted_all"] else None,
        "unsafe_steps": c["unsafe_steps"],
        "unsafe_per_1000": 1000.0 * c["unsafe_steps"] / max(vs, 1),
        "collision_steps": c["collision_steps"],
        "ground_contact_steps": c["ground_contact_steps"],
        "collisions": int(collided.sum()),
        "ground_contacts": int(grounded.sum()),
        "out_of_bounds": c["out_of_bounds"],
        "diverged": c["diverged"],
        "off_track": c["off_track"],
        "min_distance": min_distance if math.isfinite(min_distance) else None,
        "min_barrier": min_barrier if has_shield and math.isfinite(min_barrier) else None,
        "vehicle_collisions": int(met.sum()),
        "min_separation": min_separation if shared and math.isfinite(min_separation) else None,
        "arrived": int(arrived.sum()),
        "revolutions_completed": int(np.count_nonzero(turns / (2 * np.pi) >= TURN_COMPLETE)),
        "mean_turns": float(turns.mean() / (2 * np.pi)),
        "corrected_steps": c["corrected"],
        "corrected_share": c["corrected"] / max(vs, 1),
        "shield_statuses": counts if has_shield else {},
        "unavoidable_steps": counts.get("unavoidable", 0) if has_shield else 0,
        "infeasible_qps": sum(counts.get(s, 0) for s in _INFEASIBLE) if has_shield else 0,
        "mean_correction": correction / c["corrected"] if c["corrected"] else 0.0,
        "slack_used": slack,
        "max_slack": max_slack,
        "env_seconds": t_env,
        "policy_seconds": t_policy,
    }


def meets_targets(ev: Mapping[str, Mapping[str, Any]]) -> dict[str, bool]:
    """Whether an evaluation of a trained agent (scenarios ``circle`` and ``paper``) meets the
    targets of docs/training.md: the circle alone tracked to ≤ 0.03 m with ≤ 5 % of steps
    corrected and no episode ended; the paper scenario with no collision or ground contact,
    every revolution completed and ≤ 0.30 m. In a shared airspace (scenario ``airspace``,
    docs/airspace.md): no contact of any kind and at least 90 % of the vehicles arrived."""
    if "airspace" in ev:
        a = ev["airspace"]
        return {
            "airspace": a["vehicle_collisions"] == 0
            and a["collisions"] == 0
            and a["ground_contacts"] == 0
            and a["arrived"] >= 0.9 * a["vehicles"]
        }
    c, p = ev["circle"], ev["paper"]
    inf = float("inf")
    return {
        "circle": (c["tracking_rmse_after_10s"] or inf) <= 0.03
        and c["corrected_share"] <= 0.05
        and c["episodes_ended_early"] == 0,
        "paper": p["collisions"] == 0
        and p["ground_contacts"] == 0
        and p["revolutions_completed"] == p["vehicles"]
        and (p["tracking_rmse_after_10s"] or inf) <= 0.30,
    }


def scenario_env(
    policy: Any,
    scenario: Mapping[str, Any],
    num_envs: int = 16,
    steps: int | None = 1000,
    **overrides: Any,
) -> Any:
    """The env :func:`evaluate` flies ``policy`` in for one scenario (an entry of
    :data:`EVAL_SCENARIOS`, or any env settings): a
    :class:`~quadshield.trained.TrainedPolicy`'s own env, or for ``"mpc"`` the paper env behind
    the shield unless ``overrides`` say ``shield=False``; the scenario's settings and
    ``overrides`` on top; autoreset off; episodes at least ``steps`` long (None: the env's
    own length)."""
    from quadshield.envs import QuadVectorEnv
    from quadshield.trained import TrainedPolicy

    if isinstance(policy, TrainedPolicy):
        kwargs = policy.env_kwargs(**{**scenario, **overrides})
        env_id = policy.env_id
    elif policy == "mpc":
        kwargs = {"shield": True, **scenario, **overrides}
        env_id = CIRCLE_TRACK
    else:
        raise ValueError(f"`policy` must be a TrainedPolicy or 'mpc', got {policy!r}")
    if steps is not None:
        kwargs["max_steps"] = max(steps, kwargs.get("max_steps", 0))
    return QuadVectorEnv(
        num_envs=num_envs,
        scenario=SCENARIOS.get(env_id, env_id),
        autoreset_mode=gymnasium.vector.AutoresetMode.DISABLED,
        **kwargs,
    )


def evaluate(
    policy: Any,
    num_envs: int = 16,
    steps: int = 1000,
    seed: int = 1_000_000,
    scenarios: Mapping[str, Mapping[str, Any]] | None = None,
    **overrides: Any,
) -> dict[str, dict[str, Any]]:
    """Deterministic evaluation, one :func:`fly` record (first episodes) per scenario: the circle
    alone and the paper scenario by default (:data:`EVAL_SCENARIOS`; an agent trained on the swap
    or random goals: its own env, :data:`AIRSPACE_EVAL_SCENARIOS`). ``policy``: a
    :class:`~quadshield.trained.TrainedPolicy` (flown on the env it was trained on, the
    scenario's settings and ``overrides`` on top) or ``"mpc"`` (the MPC baseline on the paper
    env, motor actions, behind the shield unless ``overrides`` say ``shield=False``)."""
    from quadshield.trained import TrainedPolicy

    if scenarios is None:
        shared = isinstance(policy, TrainedPolicy) and policy.env_id in SHARED_AIRSPACE_IDS
        scenarios = AIRSPACE_EVAL_SCENARIOS if shared else EVAL_SCENARIOS
    out = {}
    for name, scenario in scenarios.items():
        # (A shared airspace is flown for its own episode: arriving is judged at its end.)
        own_length = name in AIRSPACE_EVAL_SCENARIOS
        env = scenario_env(policy, scenario, num_envs, None if own_length else steps, **overrides)
        flown = int(env.core.settings["max_steps"]) if own_length else steps
        if policy == "mpc":
            from quadshield.mpc import MPCPolicy

            pilot: Any = MPCPolicy(env)
        else:
            pilot = policy
        out[name] = fly(pilot, env, flown, seed=seed)
    return out
