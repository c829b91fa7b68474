"""What helps an agent learn behind the shield: each remedy switched off (or on) against the
defaults of `quadshield train`, one seed each, the same budget, then the same evaluation.

    python examples/train_ablation.py --out results/training --jobs 2

Writes DIR/runs/<variant>/ (each run's files, as `quadshield train` writes them; the defaults
and the unshielded run are train_compare.py's seed-0 runs, shared) and DIR/ablation.json,
DIR/ablation.md (the table of docs/training.md). `--jobs 2` trains two variants at a time (the
results do not depend on it; the wall times do: they are those of runs sharing the machine).
A finished run is read, not retrained; `--only a,b` limits the table to some variants.
"""

from __future__ import annotations

import argparse
import json
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from train_compare import train_or_load

#: Each variant: what differs from the defaults (`train.train` keywords), and what it tests.
VARIANTS: dict[str, tuple[dict, str]] = {
    "defaults": (
        {},
        "ctbr, preview 3, no obstacle observed, off-track end at 3 m, tracking scale 0.25 m, "
        "PPO with a linear learning-rate decay",
    ),
    "motors": ({"action_mode": "motors"}, "motor actions instead of ctbr"),
    "no_off_track_end": ({"max_tracking_error": None}, "no episode end off track"),
    "no_preview": ({"obs_preview": 0}, "no reference preview"),
    "obstacles_observed": ({"observed_obstacles": 2}, "the two nearest spheres observed"),
    "previous_action": (
        {"obs_previous_action": True, "obs_shield_correction": True},
        "previous action and shield correction observed",
    ),
    "reward_scale_0.5": ({"tracking_scale": 0.5}, "the env's tracking scale, 0.5 m"),
    "constant_lr": (
        {"hyperparameters": {"learning_rate": 3e-4}},
        "a constant learning rate 3e-4",
    ),
    "correction_penalty": ({"intervention_weight": 1.0}, "reward charged for the correction"),
    "random_starts": ({"start_noise": 0.5}, "starts spread by 0.5 m (Gaussian) around the paper's"),
    "sb3_exploration": (
        {"hyperparameters": {"policy_kwargs": {"log_std_init": 0.0, "net_arch": [64, 64]}}},
        "SB3's initial exploration (log std 0, not -1)",
    ),
    "env_defaults": (
        {"defaults": False},
        "the env's own defaults (motors, obstacles observed, no end)",
    ),
    "sac_own": (
        {"algo": "sac", "timesteps": 1_000_000},
        "SAC, own action in the buffer (1 M steps)",
    ),
    "sac_applied": (
        {"algo": "sac", "buffer_action": "applied", "timesteps": 1_000_000},
        "SAC, the applied action in the buffer (1 M steps)",
    ),
    "unshielded": ({"shield": False}, "the defaults without the shield"),
    "unshielded_obstacles_observed": (
        {"shield": False, "observed_obstacles": 2},
        "without the shield, the two nearest spheres observed",
    ),
}

COLUMNS = (
    ("circle RMSE (m)", "circle", "tracking_rmse_after_10s"),
    ("circle corrected", "circle", "corrected_share"),
    ("paper RMSE (m)", "paper", "tracking_rmse_after_10s"),
    ("paper collisions", "paper", "collisions"),
    ("paper ground", "paper", "ground_contacts"),
    ("paper revolutions", "paper", "revolutions_completed"),
)


#: Runs shared with train_compare.py (its seed-0 folders).
SHARED = {"defaults": "ppo_shield_on_seed0", "unshielded": "ppo_shield_off_seed0"}


def run(name: str, runs: Path, timesteps: int, seed: int, eval_every: int) -> dict:
    kwargs = {"shield": True, "seed": seed, "timesteps": timesteps, "eval_every": eval_every}
    kwargs.update(VARIANTS[name][0])
    return train_or_load(runs / SHARED.get(name, name), **kwargs)


def fmt(v) -> str:
    if v is None:
        return "—"
    if isinstance(v, float):
        return f"{v:.3f}"
    return str(v)


def table(results: dict[str, dict]) -> str:
    head = ["variant", "what differs", "steps", "train s", "unsafe training steps"]
    head += [c[0] for c in COLUMNS] + ["targets met"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, r in results.items():
        ev = r["evaluation"]
        met = [k for k, ok in r["targets"].items() if ok]
        row = [
            f"`{name}`",
            VARIANTS[name][1],
            f"{r['timesteps'] / 1e6:g} M",
            f"{r['seconds_training']:.0f}",
            fmt(r["training_safety"]["unsafe_steps"]),
        ]
        row += [fmt(ev[s][k]) for _, s, k in COLUMNS]
        row.append(", ".join(met) if met else "none")
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="results/training")
    ap.add_argument("--timesteps", type=int, default=6_000_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--eval-every", type=int, default=1_000_000)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--only", default=None, help="comma-separated variants")
    args = ap.parse_args()
    out = Path(args.out)
    names = args.only.split(",") if args.only else list(VARIANTS)
    results = {}
    with ThreadPoolExecutor(args.jobs) as pool:
        futures = {
            n: pool.submit(run, n, out / "runs", args.timesteps, args.seed, args.eval_every)
            for n in names
        }
        for n, f in futures.items():
            results[n] = f.result()
            print(n, json.dumps(results[n]["targets"]), flush=True)
    keep = ("timesteps", "seconds_training", "training_safety", "evaluation", "targets")
    (out / "ablation.json").write_text(
        json.dumps({n: {k: r[k] for k in keep} for n, r in results.items()}, indent=2)
    )
    (out / "ablation.md").write_text(table(results))
    print(table(results))
