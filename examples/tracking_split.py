"""Where a trained agent's tracking error is: across the circle, along it and vertically, over time.

    python examples/tracking_split.py runs/ppo [--scenario circle] [--every 2.5]

Flies the run's agent (a `quadshield train` folder) as `quadshield.evaluation.evaluate` does (8
vehicles, the scenario's settings over the trained env's, seed 1 000 000) and splits each step's
position error after the first 10 s into radial (outward from the circle's centre), along-track
(positive ahead of the reference) and vertical parts, in m. Prints the RMSE after 10 s, each
part's mean, spread and RMS over the vehicles and steps, and vehicle 0's parts every ``--every``
seconds: a steady offset, an oscillation and a late catch-up read differently there.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

import numpy as np

from quadshield import evaluation
from quadshield.trained import load_policy


def split(
    run: str, scenario: str = "circle", vehicles: int = 8, steps: int = 1000, **overrides: Any
) -> dict[str, Any]:
    """The error parts of `run`'s agent on `scenario` (an entry of ``EVAL_SCENARIOS``; env
    settings in ``overrides`` on top); each statistic None when no step after 10 s counted."""
    policy = load_policy(run)
    env = evaluation.scenario_env(
        policy, evaluation.EVAL_SCENARIOS[scenario], vehicles, steps, **overrides
    )
    core = env.core
    positions: list[np.ndarray] = []
    counted: list[np.ndarray] = []

    def on_step(info: dict[str, Any], mask: np.ndarray) -> None:
        positions.append(core.states[:, :3].copy())
        counted.append(mask.copy())

    m = evaluation.fly(policy, env, steps, seed=1_000_000, on_step=on_step)
    centre = evaluation.reference_centre(core)
    parts, times = [], []
    for k, p in enumerate(positions):
        t = (k + 1) * core.dt
        if t <= evaluation.SKIP_S:
            continue
        ref = [core.reference(t, i) for i in range(vehicles)]
        r = np.array([q[0] for q in ref])
        v = np.array([q[1] for q in ref])[:, :2]
        out = r[:, :2] - centre
        out /= np.linalg.norm(out, axis=1, keepdims=True)
        ahead = v / np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-12)
        d = p - r
        d[~counted[k]] = np.nan  # (a vehicle whose first episode ended counts no more)
        parts.append(np.stack([(d[:, :2] * out).sum(1), (d[:, :2] * ahead).sum(1), d[:, 2]], 1))
        times.append(t)
    e = np.array(parts).reshape(-1, vehicles, 3)  # steps × vehicles × (radial, along, vertical)
    names = ("radial", "along_track", "vertical")
    empty = not np.isfinite(e).any()
    return {
        "tracking_rmse_after_10s": m["tracking_rmse_after_10s"],
        **{
            stat: None if empty else dict(zip(names, map(float, f(e)), strict=True))
            for stat, f in (
                ("mean_m", lambda e: np.nanmean(e, (0, 1))),
                ("spread_m", lambda e: np.nanstd(e, (0, 1))),
                ("rms_m", lambda e: np.sqrt(np.nanmean(e**2, (0, 1)))),
            )
        },
        "times_s": times,
        "vehicle_0_m": e[:, 0, :].tolist(),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", help="a `quadshield train` output folder")
    ap.add_argument("--scenario", default="circle", choices=sorted(evaluation.EVAL_SCENARIOS))
    ap.add_argument("--every", type=float, default=2.5, help="seconds between vehicle 0's rows")
    args = ap.parse_args()
    s = split(args.run, args.scenario)
    if s["rms_m"] is None:
        print("no vehicle flew past 10 s")
        return
    print(f"RMSE after 10 s: {s['tracking_rmse_after_10s']:.4f} m")
    for stat in ("mean_m", "spread_m", "rms_m"):
        print(f"{stat:9s}", json.dumps({k: round(v, 4) for k, v in s[stat].items()}))
    print("t (s)  radial  along-track  vertical (m), vehicle 0")
    last = -np.inf
    for t, row in zip(s["times_s"], s["vehicle_0_m"], strict=True):
        if t - last >= args.every - 1e-9:
            print(f"{t:5.1f}  " + "  ".join(f"{x:+.4f}" for x in row))
            last = t


if __name__ == "__main__":
    main()
