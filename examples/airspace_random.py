"""Random actions in one large airspace of random goals, behind the shield, behind it verified
against each vehicle's world alone, and without it: the vehicle contacts, and how many a shield
flagged `unavoidable` first (docs/airspace_shield.md).

    python examples/airspace_random.py [--vehicles 1024] [--vehicle-steps 1000000] \\
        [--out results/airspace/random_1024.json]

One airspace of ``--vehicles`` on ``quadshield/Airspace-v0`` at the preset's density (8 m³ per
vehicle: the boxes of starts and goals grown with √K across, 1–3 m up as the preset's; the walls
1 m beyond them),
uniformly random actions, NEXT_STEP autoreset, every episode counted until ``--vehicle-steps``.
A contact is *flagged* when its vehicle's shield reported `unavoidable` at or before that step of
the episode.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import quadshield  # noqa: F401  (registers the ids)
from quadshield.evaluation import fly
from quadshield.policies import RandomPolicy
from quadshield.shield import STATUS_NAMES

UNAVOIDABLE = next(code for code, name in STATUS_NAMES.items() if name == "unavoidable")


def arena(vehicles: int) -> dict[str, Any]:
    """Settings of one airspace of ``vehicles`` at the Airspace-v0 preset's density."""
    half = max(5.0, 4.0 * math.sqrt(vehicles / 16.0)) + 1.0
    box = half - 1.0
    return {
        "airspace_size": vehicles,
        "arena_half_width": half,
        "start_position": [0.0, 0.0, 2.0],
        "start_spread": [box, box, 1.0],
        "goals": {"low": [-box, -box, 1.0], "high": [box, box, 3.0]},
    }


#: The shields compared: none, each vehicle verified against its world alone, the default.
SHIELDS: dict[str, Any] = {"none": False, "alone": {"verify_vehicles": False}, "shield": True}


def run(vehicles: int, shield: Any, vehicle_steps: int, seed: int = 0) -> dict[str, Any]:
    env = gym.make_vec(
        "quadshield/Airspace-v0", num_envs=vehicles, shield=shield, **arena(vehicles)
    )
    warned = np.zeros(vehicles, bool)  # unavoidable reported earlier in this episode
    tally = {"contacts": 0, "flagged": 0}

    def on_step(info: dict[str, Any], counted: np.ndarray) -> None:
        if "shield_status" in info:
            warned[:] |= info["shield_status"] == UNAVOIDABLE
        hit = info["vehicle_collision"] & counted
        tally["contacts"] += int(hit.sum())
        tally["flagged"] += int((hit & warned).sum())
        warned[:] &= ~(info.get("was_reset", np.zeros(vehicles, bool)) | hit)

    m = fly(
        RandomPolicy(env, seed=seed),
        env,
        steps=10**7,
        seed=seed,
        episodes="all",
        on_step=on_step,
        until_vehicle_steps=vehicle_steps,
    )
    keys = ("vehicle_steps", "episodes", "collisions", "ground_contacts", "out_of_bounds",
            "unavoidable_steps", "corrected_share", "min_separation")  # fmt: skip
    return {**{k: m[k] for k in keys}, **tally, "vehicles": vehicles, "shield": shield}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vehicles", type=int, default=1024)
    ap.add_argument("--vehicle-steps", type=int, default=1_000_000)
    ap.add_argument("--out", default=None, help="write the figures as JSON")
    args = ap.parse_args()
    result = [
        {**run(args.vehicles, shield, args.vehicle_steps), "shield": name}
        for name, shield in SHIELDS.items()
    ]
    print(json.dumps(result, indent=1))
    if args.out:
        Path(args.out).write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
