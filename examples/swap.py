"""The antipodal swap (or the random goals) flown by the MPC, alone and behind the shield, for
docs/airspace.md.

    python examples/swap.py [--vehicles 8,16,32] [--out results/airspace/swap.json]
    python examples/swap.py --env quadshield/Airspace-v0 --vehicles 16 --steps 600
    python examples/swap.py --heading-frame [...]   (the MPC linearised at each vehicle's heading)
    python examples/swap.py --phases 0,0.05,0.1,0.15,0.2 --shields shield   (the circle turned)
    python examples/swap.py --radius 4 [...]   (the swap's circle 4 m across rather than 3)

One airspace of each of ``--vehicles`` on ``--env`` (``quadshield/Swap-v0`` unless given; seed 0,
``--steps`` steps, 400 unless given): per vehicle, its first episode only (a vehicle that
collided is not counted again after its reset).
Prints and writes, for each size and each of "none" (no shield), "alone" (the shield verified
against each vehicle's world alone: ``verify_vehicles`` off), "no_pairs" (the shield without its
pairwise rows) and "shield" (the default shield) — or those of ``--shields``, which may also name
"blend" (the default with two blends, ``shield.blend``) — the vehicles in a collision, those within
0.2 m of their goal at the end without one, and the least separation: `quadshield.evaluation.fly`'s
``vehicle_collisions``, ``arrived`` and ``min_separation``. With ``--phases`` (the swap only) each
size and shield is flown once per phase of the circle (``swap.phase``, rad: the same swap turned,
so that no pair lies on an axis by construction), a list of the records in the phases' order.
``--radius`` sets the swap's circle (``swap.radius``: the goals of K vehicles are 2πR/K apart).
With ``--misses`` each record also lists the vehicles that end off their goal (``misses``): how
far off, how fast, how far from the nearest other vehicle at the end, the lowest and highest
altitude and the fastest speed of the episode, the longest run of steps the shield flew its
backup (and the step it began) and the shield's statuses over the last 100 steps; the swap's
diagnosis in docs/airspace.md.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import quadshield  # noqa: F401  (registers the ids)
from quadshield import evaluation
from quadshield.mpc import MPCPolicy
from quadshield.shield import STATUS_NAMES

#: The shields compared: none, the default verified against each vehicle's world alone, the
#: default without its pairwise rows, the default, the default with two blends (``shield.blend``).
SHIELDS: dict[str, Any] = {
    "none": False,
    "alone": {"verify_vehicles": False},
    "no_pairs": {"vehicles": False},
    "shield": True,
    "blend": {"blend": 2},
}


def fly(
    vehicles: int,
    shield: Any,
    steps: int = 400,
    seed: int = 0,
    env_id: str = "quadshield/Swap-v0",
    heading_frame: bool = False,
    phase: float | None = None,
    misses: bool = False,
    radius: float | None = None,
) -> dict[str, Any]:
    swap = {"phase": phase, "radius": radius}
    swap = {key: value for key, value in swap.items() if value is not None}
    extra = {"swap": swap} if swap else {}
    env = gym.make_vec(
        env_id, num_envs=vehicles, airspace_size=vehicles, shield=shield, max_steps=steps, **extra
    )
    trace: list[dict[str, np.ndarray]] = []

    def on_step(info: dict[str, Any], counted: np.ndarray) -> None:
        x = env.core.states
        trace.append(
            {
                "error": info["tracking_error"].copy(),
                "status": info.get("shield_status", np.zeros(vehicles, np.uint8)).copy(),
                "separation": info["min_separation"].copy(),
                "z": x[:, 2].copy(),
                "speed": np.linalg.norm(x[:, 7:10], axis=1),
            }
        )

    pilot = MPCPolicy(env, heading_frame=heading_frame)
    m = evaluation.fly(pilot, env, steps, seed=seed, on_step=on_step if misses else None)
    return {
        "vehicles": vehicles,
        "collided": m["vehicle_collisions"],
        "at_goal_without_collision": m["arrived"],
        "least_separation_m": m["min_separation"],
        **({} if phase is None else {"phase": phase}),
        **({} if radius is None else {"radius": radius}),
        **({"misses": missed(trace, shield is not False)} if misses else {}),
    }


def missed(trace: list[dict[str, np.ndarray]], shielded: bool) -> list[dict[str, Any]]:
    """What each vehicle that ends off its goal did (see the module docstring)."""
    t = {key: np.array([step[key] for step in trace]) for key in trace[0]}
    backup = next(c for c, name in STATUS_NAMES.items() if name == "backup")
    out = []
    for i in np.flatnonzero(t["error"][-1] >= evaluation.AT_GOAL_M):
        held = t["status"][:, i] == backup
        run, longest, began = 0, 0, None
        for k, h in enumerate(held):
            run = run + 1 if h else 0
            if run > longest:
                longest, began = run, k - run + 1
        last = t["status"][-100:, i]
        out.append(
            {
                "vehicle": int(i),
                "error_m": round(float(t["error"][-1, i]), 3),
                "speed_m_s": round(float(t["speed"][-1, i]), 3),
                "separation_m": round(float(t["separation"][-1, i]), 3),
                "altitude_range_m": [round(float(f(t["z"][:, i])), 3) for f in (np.min, np.max)],
                "fastest_m_s": round(float(t["speed"][:, i].max()), 2),
                "longest_backup_steps": longest if shielded else None,
                "longest_backup_from_step": began if shielded else None,
                "last_100_statuses": {
                    STATUS_NAMES[c]: int((last == c).sum()) for c in np.unique(last)
                }
                if shielded
                else None,
            }
        )
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vehicles", default="8,16,32", help="airspace sizes, comma-separated")
    ap.add_argument("--env", default="quadshield/Swap-v0", help="the scenario's id")
    ap.add_argument("--steps", type=int, default=400, help="steps flown (the episode's length)")
    ap.add_argument(
        "--heading-frame",
        action="store_true",
        help="the MPC linearised at each vehicle's heading (MPC setting heading_frame)",
    )
    ap.add_argument(
        "--phases", default=None, help="phases of the swap's circle (rad), comma-separated"
    )
    ap.add_argument(
        "--shields", default="none,alone,no_pairs,shield", help="some of " + ", ".join(SHIELDS)
    )
    ap.add_argument(
        "--misses", action="store_true", help="also what each vehicle off its goal did (docstring)"
    )
    ap.add_argument(
        "--radius", type=float, default=None, help="the swap's circle radius (m; preset: 3)"
    )
    ap.add_argument("--out", default=None, help="write the figures as JSON")
    args = ap.parse_args()
    names = args.shields.split(",")
    unknown = sorted(set(names) - set(SHIELDS))
    if unknown:
        ap.error(f"--shields: unknown {unknown}, expected some of {list(SHIELDS)}")
    phases = None if args.phases is None else [float(p) for p in args.phases.split(",")]

    def run(k: int, shield: Any) -> Any:
        kw = {
            "env_id": args.env,
            "heading_frame": args.heading_frame,
            "misses": args.misses,
            "radius": args.radius,
        }
        if phases is None:
            return fly(k, shield, args.steps, **kw)
        return [fly(k, shield, args.steps, phase=p, **kw) for p in phases]

    result = {
        str(k): {name: run(k, SHIELDS[name]) for name in names}
        for k in map(int, args.vehicles.split(","))
    }
    print(json.dumps(result, indent=1))
    if args.out:
        Path(args.out).write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
