"""The antipodal swap (or the random goals) flown by the MPC, alone and behind the shield, for
docs/airspace.md.

    python examples/swap.py [--vehicles 8,16,32] [--out results/airspace/swap.json]
    python examples/swap.py --env quadshield/Airspace-v0 --vehicles 16 --steps 600
    python examples/swap.py --heading-frame [...]   (the MPC linearised at each vehicle's heading)
    python examples/swap.py --phases 0,0.05,0.1,0.15,0.2 --shields shield   (the circle turned)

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
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import gymnasium as gym

import quadshield  # noqa: F401  (registers the ids)
from quadshield import evaluation
from quadshield.mpc import MPCPolicy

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
) -> dict[str, Any]:
    extra = {} if phase is None else {"swap": {"phase": phase}}
    env = gym.make_vec(
        env_id, num_envs=vehicles, airspace_size=vehicles, shield=shield, max_steps=steps, **extra
    )
    m = evaluation.fly(MPCPolicy(env, heading_frame=heading_frame), env, steps, seed=seed)
    return {
        "vehicles": vehicles,
        "collided": m["vehicle_collisions"],
        "at_goal_without_collision": m["arrived"],
        "least_separation_m": m["min_separation"],
        **({} if phase is None else {"phase": phase}),
    }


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
    ap.add_argument("--out", default=None, help="write the figures as JSON")
    args = ap.parse_args()
    names = args.shields.split(",")
    unknown = sorted(set(names) - set(SHIELDS))
    if unknown:
        ap.error(f"--shields: unknown {unknown}, expected some of {list(SHIELDS)}")
    phases = None if args.phases is None else [float(p) for p in args.phases.split(",")]

    def run(k: int, shield: Any) -> Any:
        if phases is None:
            return fly(k, shield, args.steps, env_id=args.env, heading_frame=args.heading_frame)
        return [
            fly(k, shield, args.steps, env_id=args.env, heading_frame=args.heading_frame, phase=p)
            for p in phases
        ]

    result = {
        str(k): {name: run(k, SHIELDS[name]) for name in names}
        for k in map(int, args.vehicles.split(","))
    }
    print(json.dumps(result, indent=1))
    if args.out:
        Path(args.out).write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
