"""Learning curves: PPO trained with `quadshield train`'s defaults behind the shield and without
it, three seeds each, evaluated during training; then the same evaluation for the MPC.

    python examples/train_compare.py --out results/training --jobs 2

Writes DIR/runs/ppo_shield_{on,off}_seed{k}/ (each run's files), DIR/compare.json and
DIR/compare.md (final evaluations, training safety, speed and the wall time to each target; the
MPC behind the shield and without it, evaluated the same way) and DIR/curves.png (tracking
RMSE, corrected share and unsafe training steps against training steps: mean and range over the
seeds). A run folder that already holds a finished run with the same settings is read, not
retrained (so an interrupted sweep resumes, and train_ablation.py shares the seed-0 runs).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any


def train_or_load(folder: Path, **kwargs: Any) -> dict[str, Any]:
    """`quadshield.train.train(folder, **kwargs)` in a fresh interpreter, unless `folder` holds a
    finished run made with the same keywords; returns the run's summary either way."""
    asked = folder / "asked.json"
    done = folder / "evaluation.json"
    if done.exists() and asked.exists() and json.loads(asked.read_text()) == kwargs:
        return load(folder)
    code = (
        "import json, sys; from quadshield import train; "
        f"train.train({str(folder)!r}, **json.loads(sys.argv[1]))"
    )
    res = subprocess.run(
        [sys.executable, "-c", code, json.dumps(kwargs)], capture_output=True, text=True
    )
    if res.returncode != 0:
        raise RuntimeError(f"{folder.name} failed:\n{res.stderr[-3000:]}")
    asked.write_text(json.dumps(kwargs, indent=2))
    return load(folder)


def load(folder: Path) -> dict[str, Any]:
    meta = json.loads((folder / "meta.json").read_text())
    return {
        "timesteps": meta["timesteps"],
        "seconds_training": meta["seconds_training"],
        "env_steps_per_second": meta["env_steps_per_second"],
        "training_safety": json.loads((folder / "training_safety.json").read_text()),
        "curve": json.loads((folder / "curve.json").read_text()),
        **json.loads((folder / "evaluation.json").read_text()),
    }


def time_to_targets(curve: list[dict[str, Any]]) -> dict[str, float | None]:
    """Training wall time (s) and steps at the first curve point where each target held."""
    from quadshield.train import meets_targets

    out: dict[str, float | None] = {}
    for point in curve:
        ev = {
            s: {k[len(s) + 1 :]: v for k, v in point.items() if k.startswith(s + "_")}
            for s in ("circle", "paper")
        }
        for name, ok in meets_targets(ev).items():
            if ok and f"{name}_s" not in out:
                out[f"{name}_s"] = point["wall_s"]
                out[f"{name}_steps"] = point["timesteps"]
    return out


def table(summary: dict[str, Any]) -> str:
    """The final evaluations as a markdown table (one row per run, then the MPC)."""
    head = [
        "agent",
        "trained",
        "circle RMSE (m)",
        "circle corrected",
        "paper RMSE (m)",
        "paper corrected",
        "paper collisions / ground",
        "revolutions",
        "unsafe training steps",
        "train s",
        "steps/s",
        "time to circle / paper target",
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]

    def num(v: Any, f: str = ".3f") -> str:
        return "—" if v is None else format(v, f)

    for name, r in summary.items():
        c, p = r["evaluation"]["circle"], r["evaluation"]["paper"]
        tt = r.get("time_to_targets") or {}
        to = " / ".join(
            f"{tt[k + '_s']:.0f} s ({tt[k + '_steps'] / 1e6:g} M)" if k + "_s" in tt else "—"
            for k in ("circle", "paper")
        )
        row = [
            f"`{name}`",
            r.get("trained", "—"),
            num(c["tracking_rmse_after_10s"], ".3g"),
            num(c["corrected_share"]),
            num(p["tracking_rmse_after_10s"], ".3g"),
            num(p["corrected_share"]),
            f"{p['collisions']} / {p['ground_contacts']}",
            f"{p['revolutions_completed']} / {p['vehicles']}",
            num(r.get("training_safety", {}).get("unsafe_steps"), "d"),
            num(r.get("seconds_training"), ".0f"),
            num(r.get("env_steps_per_second"), ".0f"),
            to if "trained" in r else "—",
        ]
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


def plot(runs: dict[str, list[dict[str, Any]]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    # (key, title, log scale, the target's bound)
    panels = (
        ("paper_tracking_rmse_after_10s", "paper scenario: RMSE after 10 s (m)", True, 0.35),
        ("circle_tracking_rmse_after_10s", "circle alone: RMSE after 10 s (m)", True, 0.05),
        ("circle_corrected_share", "circle alone: share of steps corrected", False, 0.10),
        ("paper_corrected_share", "paper scenario: share of steps corrected", False, None),
        ("training_unsafe_steps", "unsafe steps during training (cumulative)", False, None),
    )
    fig, axes = plt.subplots(1, len(panels), figsize=(4.4 * len(panels), 3.6))
    for ax, (key, title, log, bound) in zip(axes, panels, strict=True):
        for label, curves in runs.items():
            steps = np.array([p["timesteps"] for p in curves[0]]) / 1e6
            vals = np.array(
                [[np.nan if p[key] is None else p[key] for p in c] for c in curves], float
            )
            mean = np.nanmean(vals, axis=0)
            ax.plot(steps, mean, marker="o", label=label)
            ax.fill_between(steps, np.nanmin(vals, axis=0), np.nanmax(vals, axis=0), alpha=0.2)
        if bound is not None:
            ax.axhline(bound, color="k", linestyle="--", linewidth=0.8, label="target")
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("training steps (M)")
        if log:
            ax.set_yscale("log")
    axes[0].legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="results/training")
    ap.add_argument("--timesteps", type=int, default=6_000_000)
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--eval-every", type=int, default=1_000_000)
    ap.add_argument("--jobs", type=int, default=1)
    args = ap.parse_args()
    out = Path(args.out)
    seeds = [int(s) for s in args.seeds.split(",")]
    jobs = {
        (shield, seed): out / "runs" / f"ppo_shield_{'on' if shield else 'off'}_seed{seed}"
        for shield in (True, False)
        for seed in seeds
    }
    with ThreadPoolExecutor(args.jobs) as pool:
        futures = {
            key: pool.submit(
                train_or_load,
                folder,
                shield=key[0],
                seed=key[1],
                timesteps=args.timesteps,
                eval_every=args.eval_every,
            )
            for key, folder in jobs.items()
        }
        results = {key: f.result() for key, f in futures.items()}
    from quadshield.train import evaluate

    summary: dict[str, Any] = {}
    curves: dict[str, list] = {}
    for (shield, seed), r in results.items():
        name = f"ppo_shield_{'on' if shield else 'off'}_seed{seed}"
        curves.setdefault("behind the shield" if shield else "no shield", []).append(r["curve"])
        summary[name] = {
            "trained": "behind the shield" if shield else "no shield",
            "evaluation": r["evaluation"],
            "targets": r["targets"],
            "training_safety": r["training_safety"],
            "seconds_training": r["seconds_training"],
            "env_steps_per_second": r["env_steps_per_second"],
            "time_to_targets": time_to_targets(r["curve"]),
        }
    summary["mpc"] = {"evaluation": evaluate("mpc"), "shield": True}
    summary["mpc_unshielded"] = {"evaluation": evaluate("mpc", shield=False), "shield": False}
    out.mkdir(parents=True, exist_ok=True)
    (out / "compare.json").write_text(json.dumps(summary, indent=2))
    (out / "compare.md").write_text(table(summary))
    plot(curves, out / "curves.png")
    print(table(summary))
