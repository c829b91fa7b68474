"""The antipodal swap flown by the MPC, alone and behind the shield, for docs/airspace.md.

    python examples/swap.py [--vehicles 32] [--out results/airspace_swap.json]

One airspace of ``--vehicles`` on ``quadshield/Swap-v0`` (seed 0, 400 steps): per vehicle, its
first episode only (a vehicle that collided is not counted again after its reset). Prints and
writes, for each of "none" and "shield", the vehicles in a collision and those within 0.2 m of
their goal at the end of the 20 s without one.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import quadshield  # noqa: F401  (registers the ids)
from quadshield.mpc import MPCPolicy


def fly(vehicles: int, shield: bool, steps: int = 400, seed: int = 0) -> dict[str, Any]:
    env = gym.make_vec(
        "quadshield/Swap-v0", num_envs=vehicles, airspace_size=vehicles, shield=shield
    )
    obs, _ = env.reset(seed=seed)
    policy = MPCPolicy(env)
    core = env.unwrapped.core
    collided = np.zeros(vehicles, bool)
    done = np.zeros(vehicles, bool)
    near = np.zeros(vehicles, bool)
    for k in range(steps):
        obs, _r, terminated, truncated, info = env.step(policy.predict(obs)[0])
        collided |= info["vehicle_collision"] & ~done
        if k == steps - 2:  # the last step before the truncation resets them
            t = (k + 1) * core.dt
            goal = np.array([core.reference(t, i)[0] for i in range(vehicles)])
            near = np.linalg.norm(env.unwrapped.states[:, :3] - goal, axis=1) < 0.2
        done |= terminated | truncated
    return {
        "vehicles": vehicles,
        "collided": int(collided.sum()),
        "at_goal_without_collision": int((near & ~collided).sum()),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vehicles", type=int, default=32)
    ap.add_argument("--out", default=None, help="write the figures as JSON")
    args = ap.parse_args()
    result = {
        name: fly(args.vehicles, shield) for name, shield in (("none", False), ("shield", True))
    }
    print(json.dumps(result, indent=1))
    if args.out:
        Path(args.out).write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
