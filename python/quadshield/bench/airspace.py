"""The cost of shared airspaces: the step of N vehicles in airspaces of K, unshielded or behind the
default shield (its airspace-wide verification and pairwise rows keeping the vehicles of an
airspace apart), against the same N flying alone (K = 1), measured in one run in alternating
blocks (a fair ratio on a shared, noisy machine); medians of the blocks per vehicle-step.

Every K flies at the same density: vehicles of radius 0.15 m in an arena of 4 m² of floor per
vehicle (half width √(4K)/2, at least the default 5 m), started level and at rest uniformly over
it at 1.5–4.5 m, flying the hover thrust with roll and pitch rates drawn uniformly in
[−0.2, 0.2] of their range each step (vehicles that wander, meet and end their episodes: the
resets' search for a free start is in the cost); restarted uniformly over the same volume
(`start_spread`); SAME_STEP autoreset.
"""

from __future__ import annotations

import statistics
import time
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from quadshield import _core
from quadshield.shield import STATUS_NAMES

if TYPE_CHECKING:
    from quadshield._core import _EnvDict, _ShieldDict

#: The scenario of every row (engine settings; the arena and the restarts scale with K).
SCENARIO: dict[str, Any] = {
    "obstacles": [],
    "vehicle_radius": 0.15,
    "action_mode": "ctbr",
}
#: The `unavoidable` status code.
UNAVOIDABLE = next(code for code, name in STATUS_NAMES.items() if name == "unavoidable")
#: Floor area (m²) per vehicle.
AREA_PER_VEHICLE = 4.0


def settings_of(k: int) -> dict[str, Any]:
    """The engine settings of airspaces of `k` vehicles."""
    half_width = max(5.0, (AREA_PER_VEHICLE * k) ** 0.5 / 2)
    return {
        **SCENARIO,
        "airspace_size": k,
        "arena_half_width": half_width,
        "start_position": [0.0, 0.0, 3.0],
        "start_spread": [half_width - 1.0, half_width - 1.0, 1.5],
    }


def _starts(num_envs: int, k: int, rng: np.random.Generator) -> np.ndarray:
    w = settings_of(k)["arena_half_width"] - 1.0
    x = np.zeros((num_envs, 13))
    x[:, 0:2] = rng.uniform(-w, w, (num_envs, 2))
    x[:, 2] = rng.uniform(1.5, 4.5, num_envs)
    x[:, 3] = 1.0
    return x


def measure(
    num_envs: int = 4096,
    sizes: tuple[int, ...] = (1, 16, 64, 256, 1024, 4096),
    steps: int = 40,
    blocks: int = 7,
    num_threads: int | None = None,
    seed: int = 0,
    shield: bool | dict[str, Any] = False,
) -> list[dict[str, Any]]:
    """One row per airspace size K: µs per vehicle-step (median of `blocks` blocks of `steps`
    steps, the sizes' blocks interleaved), its ratio to K = 1, and the vehicle collisions per
    1000 vehicle-steps; `shield`: behind the default shield, or a dict of shield settings (and
    its interventions per 1000)."""
    batches = {}
    rng = np.random.default_rng(seed)
    for k in sizes:
        b = _core.Batch(
            num_envs,
            "paper",
            cast("_EnvDict", settings_of(k)),
            autoreset_mode="same_step",
            num_threads=num_threads,
            shield=cast(
                "_ShieldDict | None",
                dict(shield) if isinstance(shield, dict) else ({} if shield else None),
            ),
        )
        b.reset(seeds=np.arange(num_envs, dtype=np.uint64) + seed, states=_starts(num_envs, k, rng))
        batches[k] = b
    actions = []
    for _ in range(steps):
        a = np.zeros((num_envs, 4), np.float32)  # hover thrust, random roll and pitch rates
        a[:, 1:3] = rng.uniform(-0.2, 0.2, (num_envs, 2))
        actions.append(a)
    times: dict[int, list[float]] = {k: [] for k in sizes}
    collisions = dict.fromkeys(sizes, 0)
    interventions = dict.fromkeys(sizes, 0)
    # Contacts of a vehicle its shield had not reported `unavoidable` at or before that step of
    # its episode.
    unflagged = dict.fromkeys(sizes, 0)
    warned = {k: np.zeros(num_envs, bool) for k in sizes}
    for block in range(blocks):
        order = sizes if block % 2 == 0 else tuple(reversed(sizes))
        for k in order:
            b = batches[k]
            t = 0.0
            for a in actions:
                t0 = time.perf_counter()
                _obs, _r, _te, _tr, info = b.step(a)
                t += time.perf_counter() - t0
                hit = info.get("vehicle_collision", np.zeros(num_envs, bool))
                collisions[k] += int(hit.sum())
                if shield:
                    interventions[k] += int(info["shield_intervened"].sum())
                    warned[k] |= info["shield_status"] == UNAVOIDABLE
                    unflagged[k] += int((hit & ~warned[k]).sum())
                    warned[k] &= ~info.get("has_final", np.zeros(num_envs, bool))
            times[k].append(t / (steps * num_envs))
    alone = statistics.median(times[sizes[0]])
    vehicle_steps = blocks * steps * num_envs
    return [
        {
            "airspace_size": k,
            "airspaces": num_envs // k,
            "us_per_vehicle_step": statistics.median(times[k]) * 1e6,
            "ratio_to_alone": statistics.median(times[k]) / alone,
            "vehicle_collisions_per_1000": 1000 * collisions[k] / vehicle_steps,
            "shield": shield,
            "interventions_per_1000": 1000 * interventions[k] / vehicle_steps if shield else None,
            "unflagged_collisions_per_1000": (
                1000 * unflagged[k] / vehicle_steps if shield else None
            ),
        }
        for k in sizes
    ]


def format_table(rows: list[dict[str, Any]]) -> str:
    lines = [
        "| shield | K (vehicles per airspace) | airspaces | µs per vehicle-step | × alone "
        "| vehicle collisions per 1000 vehicle-steps | of them not flagged `unavoidable` first "
        "| interventions per 1000 |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        iv, uf = r["interventions_per_1000"], r["unflagged_collisions_per_1000"]
        lines.append(
            f"| {'on' if r['shield'] else 'off'} | {r['airspace_size']} | {r['airspaces']} "
            f"| {r['us_per_vehicle_step']:.3f} | {r['ratio_to_alone']:.2f} "
            f"| {r['vehicle_collisions_per_1000']:.2f} | {'—' if uf is None else f'{uf:.3f}'} "
            f"| {'—' if iv is None else f'{iv:.1f}'} |"
        )
    return "\n".join(lines)
