"""Benchmark of the shield: its cost per vehicle-step, dense solver vs Clarabel on the same QPs,
the throughput of a shielded batch against an unshielded one in the same run, and a run of at
least a million shielded vehicle-steps of a random policy in obstacle fields with the collision
count.

``bench_shield()`` returns a dict (printable as JSON); ``quadshield bench shield`` calls it. The
Rust-side counterparts are ``cargo bench -p quadshield --bench shield_cost`` (and
``shield_throughput``, ``shield_safety``).
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

import numpy as np

from quadshield import _core, evaluation
from quadshield.shield import STATUS_NAMES, Shield, ShieldSettings

if TYPE_CHECKING:
    from quadshield._core import _EnvDict, _ShieldDict

__all__ = ["THROUGHPUT_SHIELDS", "bench_shield", "format_summary", "throughput_table"]

FIELD_8: _EnvDict = {"obstacle_field": {"count_min": 8, "count_max": 8}}
FIELD_1_8: _EnvDict = {"obstacle_field": {"count_min": 1, "count_max": 8}}
#: Below this many rows `Shield.filter` runs on the calling thread (one QP after another).
SEQUENTIAL_ROWS = 255


def _record(num: int, seed: int) -> tuple[list, np.ndarray, np.ndarray]:
    """States and random actions a shielded random policy meets among 8 fixed spheres."""
    probe = _core.Batch(1, "obstacle_field", FIELD_8)
    probe.reset(seeds=np.array([seed], dtype=np.uint64))
    spheres = probe.obstacles(0)
    n = 512
    settings: _EnvDict = {
        "obstacles": spheres,
        "start_position": [1.0, 0.0, 2.0],
        "start_noise": 0.3,
    }
    b = _core.Batch(n, "paper", settings, shield={})
    b.reset(seeds=np.arange(n, dtype=np.uint64) + seed)
    rng = np.random.default_rng(seed)
    states: list[np.ndarray] = []
    actions: list[np.ndarray] = []
    while sum(len(s) for s in states) < num:
        a = rng.uniform(-1, 1, (n, 4))
        states.append(b.states)
        actions.append(a)
        b.step(a.astype(np.float32))
    return spheres, np.concatenate(states)[:num], np.concatenate(actions)[:num]


def _time_filter(shield: Shield, states: np.ndarray, actions: np.ndarray, repeats: int) -> float:
    """Median seconds per row of `shield.filter` on chunks small enough to run sequentially."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for i in range(0, len(states), SEQUENTIAL_ROWS):
            shield.filter(states[i : i + SEQUENTIAL_ROWS], actions[i : i + SEQUENTIAL_ROWS])
        times.append((time.perf_counter() - t0) / len(states))
    return float(np.median(times))


#: The shield configurations of the throughput figures: the default shield, and the speed
#: benchmark configuration (8 spheres, the ground and the tilt limit: no ceiling, walls or rate
#: rows).
THROUGHPUT_SHIELDS: dict[str, _ShieldDict] = {
    "default": {},
    "spheres_ground_tilt": {
        "ceiling": False,
        "walls": False,
        "rate_max": None,
        "yaw_rate_max": None,
    },
}


def _throughput(
    num_envs: int,
    steps: int,
    policy: str,
    seed: int,
    num_threads: int | None,
    shield: _ShieldDict | None = None,
    repeats: int = 3,
) -> dict[str, Any]:
    params = _core.resolve_params()
    hover = (
        2
        * (params["mass"] * params["gravity"] / 4 - params["motor_min"])
        / (params["motor_max"] - params["motor_min"])
        - 1
    )
    rng = np.random.default_rng(seed)
    if policy == "random":
        acts = rng.uniform(-1, 1, (steps, num_envs, 4)).astype(np.float32)
    else:
        acts = np.full((steps, num_envs, 4), hover, dtype=np.float32)
    settings: _EnvDict = {**FIELD_8, "start_position": [1.0, 0.0, 2.0], "start_noise": 0.3}
    rates: dict[str, list[float]] = {"off": [], "on": []}
    for _ in range(repeats):
        for key, sh in (("off", None), ("on", shield if shield is not None else {})):
            b = _core.Batch(
                num_envs, "obstacle_field", settings, num_threads=num_threads, shield=sh
            )
            b.reset(seeds=np.arange(num_envs, dtype=np.uint64) + seed)
            t0 = time.perf_counter()
            for k in range(steps):
                b.step(acts[k])
            rates[key].append(num_envs * steps / (time.perf_counter() - t0))
    off, on = float(np.median(rates["off"])), float(np.median(rates["on"]))
    return {
        "policy": policy,
        "unshielded_steps_per_s": off,
        "shielded_steps_per_s": on,
        "ratio": on / off,
        "shield_ns_per_vehicle_step": 1e9 * (1 / on - 1 / off),
    }


def throughput_table(
    num_envs: int = 4096,
    steps: int = 100,
    seed: int = 0,
    runs: int = 5,
    num_threads: int | None = None,
) -> list[dict[str, Any]]:
    """Shielded against unshielded throughput, ``runs`` independent measurements (each the median
    of 3 alternating repeats) per policy (random, hover) and shield configuration
    (:data:`THROUGHPUT_SHIELDS`); each row has the per-run ratios and their median."""
    rows = []
    for name, shield in THROUGHPUT_SHIELDS.items():
        for policy in ("random", "hover"):
            per_run = [
                _throughput(num_envs, steps, policy, seed, num_threads, shield) for _ in range(runs)
            ]
            ratios = [r["ratio"] for r in per_run]
            rows.append(
                {
                    "shield": name,
                    "policy": policy,
                    "num_envs": num_envs,
                    "num_threads": num_threads,
                    "ratios": ratios,
                    "median_ratio": float(np.median(ratios)),
                    "median_unshielded_steps_per_s": float(
                        np.median([r["unshielded_steps_per_s"] for r in per_run])
                    ),
                    "median_shielded_steps_per_s": float(
                        np.median([r["shielded_steps_per_s"] for r in per_run])
                    ),
                    "median_shield_ns_per_vehicle_step": float(
                        np.median([r["shield_ns_per_vehicle_step"] for r in per_run])
                    ),
                }
            )
    return rows


class _Uniform:
    """Uniform random actions in [-1, 1] for every vehicle, one draw of the generator a step."""

    def __init__(self, seed: int):
        self.rng = np.random.default_rng(seed)

    def predict(self, obs: Any, deterministic: bool = True) -> tuple[np.ndarray, None]:
        return self.rng.uniform(-1, 1, (len(obs), 4)).astype(np.float32), None


def _long_run(num_envs: int, total: int, seed: int, shield: _ShieldDict | None) -> dict[str, Any]:
    b = _core.Batch(num_envs, "obstacle_field", FIELD_1_8, shield=shield)
    obs = b.reset(seeds=np.arange(num_envs, dtype=np.uint64) + 10_000 + seed)
    t0 = time.perf_counter()
    m = evaluation.fly(
        _Uniform(seed + 1), b, total, observation=obs, episodes="all", until_vehicle_steps=total
    )
    statuses = m["shield_statuses"]
    out = {
        "vehicle_steps": m["vehicle_steps"],
        "collisions": m["collision_steps"],
        "ground_contacts": m["ground_contact_steps"],
        "out_of_bounds": m["out_of_bounds"],
        "diverged": m["diverged"],
        "episodes": m["episodes"],
        "min_distance": m["min_distance"],
        "seconds": time.perf_counter() - t0,
    }
    if shield is not None:
        out.update(
            interventions=m["corrected_steps"],
            relaxed=statuses["relaxed"],
            backup=statuses["backup"],
            solver_failed=statuses["solver_failed"],
            unavoidable=statuses["unavoidable"],
            min_barrier=m["min_barrier"],
            max_slack=m["max_slack"],
        )
    return out


def bench_shield(
    num_envs: int = 4096,
    steps: int = 100,
    seed: int = 0,
    *,
    qp_cases: int = 20_000,
    clarabel_cases: int = 2_000,
    long_steps: int = 1_000_000,
    long_envs: int = 1024,
    num_threads: int | None = None,
    repeats: int = 15,
    runs: int = 5,
) -> dict[str, Any]:
    """Runs the shield benchmark and returns its figures.

    - ``qp``: the shield on ``qp_cases`` states met by a shielded random policy among 8 spheres
      (with the ground, ceiling, walls, tilt and rate rows): time per vehicle-step of the barrier
      QP layer (``verify=False``: rows + solve, sequential; median of ``repeats`` passes) with the
      dense solver and with Clarabel on the same states and actions (``clarabel_cases`` of them,
      ``repeats // 5`` passes), and the ratio; then the verified default on the same states.
      ``Shield.filter`` keeps no memory between calls, so each state is verified from scratch
      (the manoeuvres are searched at the state and at the next one): an upper bound on the
      cost inside an environment, where the plan in flight is remembered.
    - ``throughput``: ``num_envs`` vehicles × ``steps`` steps in fields of 8 spheres, with and
      without the shield in the same run, for a random policy and a hover policy, with the default
      shield and 8 spheres + ground + tilt (:func:`throughput_table`, ``runs`` runs each);
      ``num_threads`` as for ``_core.Batch``.
    - ``long_run``: at least ``long_steps`` shielded vehicle-steps of a random policy in fields of
      1 to 8 spheres (``long_envs`` vehicles, so whole 1000-step episodes with resets), with the
      collision, ground and other counts, and the same run unshielded.
    """
    spheres, states, actions = _record(qp_cases, seed)
    dense = Shield(spheres, ShieldSettings(solver="dense", verify=False))
    clar = Shield(spheres, ShieldSettings(solver="clarabel", verify=False))
    verified = Shield(spheres, ShieldSettings())
    m = min(clarabel_cases, len(states))
    t_dense = _time_filter(dense, states, actions, repeats)
    t_dense_sub = _time_filter(dense, states[:m], actions[:m], repeats)
    t_clar = _time_filter(clar, states[:m], actions[:m], max(1, repeats // 5))
    t_verified = _time_filter(verified, states[:m], actions[:m], max(1, repeats // 5))
    _, info = verified.filter(states, actions)
    st = info["shield_status"]
    qp = {
        "cases": len(states),
        "spheres": len(spheres),
        "dense_ns_per_vehicle_step": 1e9 * t_dense,
        "clarabel_cases": m,
        "dense_ns_same_cases": 1e9 * t_dense_sub,
        "clarabel_ns_per_vehicle_step": 1e9 * t_clar,
        "clarabel_over_dense": t_clar / t_dense_sub,
        "verified_ns_same_cases": 1e9 * t_verified,
        "status_fractions": {
            name: float((st == code).mean()) for code, name in STATUS_NAMES.items() if code
        },
    }
    throughput = throughput_table(num_envs, steps, seed, runs, num_threads)
    shielded = _long_run(long_envs, long_steps, seed, {})
    unshielded = _long_run(long_envs, long_steps, seed, None)
    return {
        "qp": qp,
        "throughput": throughput,
        "long_run": {"shielded": shielded, "unshielded": unshielded},
    }


def format_summary(result: dict[str, Any]) -> str:
    """A short markdown summary of :func:`bench_shield`'s result."""
    qp, lr = result["qp"], result["long_run"]
    lines = [
        f"barrier QP, dense solver: {qp['dense_ns_per_vehicle_step']:.0f} ns per vehicle-step "
        f"({qp['cases']} states of a shielded random policy, {qp['spheres']} spheres); "
        f"Clarabel {qp['clarabel_ns_per_vehicle_step']:.0f} ns on {qp['clarabel_cases']} of them "
        f"({qp['clarabel_over_dense']:.0f}x the dense solver's time there); verified, each state "
        f"from scratch, {qp['verified_ns_same_cases']:.0f} ns",
        "",
        "| shield | policy | median ratio shielded/unshielded | runs | shield ns per vehicle-step |",
        "|---|---|---:|---|---:|",
    ]
    for r in result["throughput"]:
        runs = ", ".join(f"{x:.2f}" for x in r["ratios"])
        lines.append(
            f"| {r['shield']} | {r['policy']} | {r['median_ratio']:.2f} | {runs} | "
            f"{r['median_shield_ns_per_vehicle_step']:.0f} |"
        )
    sh, un = lr["shielded"], lr["unshielded"]
    lines += [
        "",
        f"long run: {sh['vehicle_steps']} shielded random-policy vehicle-steps: "
        f"{sh['collisions']} collisions, {sh['ground_contacts']} ground contacts, "
        f"{sh['out_of_bounds']} out of the arena, {sh['unavoidable']} steps reported "
        f"unavoidable; unshielded {un['vehicle_steps']}: "
        f"{un['collisions']} collisions, {un['ground_contacts']} ground contacts",
    ]
    return "\n".join(lines)
