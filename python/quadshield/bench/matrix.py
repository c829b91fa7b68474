"""`quadshield bench`: policies × shield off/on × scenarios × seeds on the Rust batch.

Every combination runs `num_envs` vehicles for `steps` control steps (NEXT_STEP autoreset, so a
vehicle that crashes starts a new episode) and reports the columns of `COLUMNS`. Results go to
stdout (a markdown table) and to `bench.csv`, `bench.json` and `bench_*.png` in the output folder.

JSON schema of `bench.json`: `{"columns": {name: meaning}, "config": {...}, "rows": [{name: value}]}`
with one row per combination and every column of `COLUMNS` in each row.
"""

from __future__ import annotations

import csv
import importlib.util
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from quadshield.envs import QuadVectorEnv
from quadshield.evaluation import fly
from quadshield.policies import HoverPolicy, RandomPolicy
from quadshield.trained import load_policy

COLUMNS = {
    "policy": "random, hover, mpc, or sb3:<path>",
    "shield": "off or on",
    "scenario": "paper or obstacle_field",
    "seed": "seed of the batch (vehicle i gets seed + i)",
    "vehicle_steps": "vehicles × control steps",
    "flown_steps": "vehicle-steps that integrated the model (vehicle_steps minus NEXT_STEP reset steps); the denominator of the rates below",
    "episodes": "episodes ended (terminated or truncated) during the run",
    "mean_return": "mean undiscounted return of the ended episodes (NaN if none ended)",
    "episodes_without_collision": "ended episodes with no step inside an obstacle or the ground",
    "collisions_per_1000": "steps ending inside an obstacle or below the ground, per 1000 flown steps",
    "min_distance": "smallest signed distance to an obstacle surface over the run (m)",
    "min_barrier": "smallest shield barrier value over the run (m² for spheres, m for planes; NaN with the shield off)",
    "tracking_rmse": "position RMSE against the reference, steps after the first 10 s of an episode (m; NaN if no episode lasted 10 s)",
    "tracking_rmse_all": "position RMSE against the reference over every step (m), the climb from the start included",
    "intervention_rate": "fraction of flown steps where the shield changed the action",
    "mean_correction": "mean |u - u_nom| (N) over the steps where the shield intervened",
    "slack_used": "sum of the shield QP slack over the run",
    "infeasible_qps": "shield solves that needed slack or the fallback",
    "vehicle_steps_per_s": "vehicle-steps per second of env.step alone (policy time excluded)",
    "shield_us_per_step": "env.step time per vehicle-step minus that of the same policy, scenario and seed with the shield off (µs); an estimate, since the two runs fly different trajectories",
    "policy_ms_per_step": "policy.predict time per vehicle-step (ms)",
}


def make_policy(name: str, env: QuadVectorEnv, seed: int):
    if name == "random":
        return RandomPolicy(env, seed=seed)
    if name == "hover":
        return HoverPolicy(env)
    if name == "mpc":
        from quadshield.mpc import MPCPolicy

        return MPCPolicy(env)
    raise ValueError(f"unknown policy {name!r}; expected random, hover, mpc or sb3:<path>")


def run_one(
    policy_name: str,
    shield: bool,
    scenario: str,
    seed: int,
    num_envs: int,
    steps: int,
    progress=None,
    **env_kwargs: Any,
) -> dict[str, Any]:
    """One combination: :func:`quadshield.evaluation.fly` over every episode of `steps` steps,
    its record in the bench's columns."""
    if policy_name.startswith("sb3:"):
        # A trained agent flies the env it was trained on (action mode, observation options),
        # in this scenario, with this shield.
        policy = load_policy(policy_name[4:])
        env_kwargs = {**policy.meta["env_kwargs"], **env_kwargs}
        env = QuadVectorEnv(num_envs=num_envs, scenario=scenario, shield=shield, **env_kwargs)
    else:
        env = QuadVectorEnv(num_envs=num_envs, scenario=scenario, shield=shield, **env_kwargs)
        policy = make_policy(policy_name, env, seed)
    on_step = None if progress is None else (lambda info, counted: progress.update(1))
    m = fly(policy, env, steps, seed=seed, episodes="all", on_step=on_step)
    vs = num_envs * steps
    flown = m["vehicle_steps"]

    def number(v: float | None, absent: float = math.nan) -> float:
        return absent if v is None else v

    return {
        "policy": policy_name,
        "shield": "on" if shield else "off",
        "scenario": scenario,
        "seed": seed,
        "vehicle_steps": vs,
        "flown_steps": flown,
        "episodes": m["episodes"],
        "mean_return": number(m["mean_return"]),
        "episodes_without_collision": m["episodes_without_collision"],
        "collisions_per_1000": m["unsafe_per_1000"],
        "min_distance": number(m["min_distance"], math.inf),
        "min_barrier": number(m["min_barrier"]),
        "tracking_rmse": number(m["tracking_rmse_after_10s"]),
        "tracking_rmse_all": number(m["tracking_rmse_all"]),
        "intervention_rate": m["corrected_share"],
        "mean_correction": m["mean_correction"],
        "slack_used": m["slack_used"],
        "infeasible_qps": m["infeasible_qps"],
        "vehicle_steps_per_s": vs / m["env_seconds"],
        "shield_us_per_step": math.nan,
        "policy_ms_per_step": 1e3 * m["policy_seconds"] / vs,
        "_env_seconds": m["env_seconds"],
    }


def run_matrix(
    policies: list[str],
    shields: list[bool],
    scenarios: list[str],
    seeds: list[int],
    num_envs: int,
    steps: int,
    out: Path | None = None,
    show_progress: bool = True,
    **env_kwargs: Any,
) -> list[dict[str, Any]]:
    combos = [(p, s, sc, sd) for p in policies for sc in scenarios for sd in seeds for s in shields]
    bar = None
    # The progress bar comes with tqdm (in the sb3 extra); without it the bench runs silently.
    if show_progress and importlib.util.find_spec("tqdm") is not None:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(combos) * steps, desc="bench", unit="step")
    rows = []
    for p, s, sc, sd in combos:
        if bar is not None:
            bar.set_postfix_str(f"{p} shield={'on' if s else 'off'} {sc} seed={sd}")
        rows.append(run_one(p, s, sc, sd, num_envs, steps, progress=bar, **env_kwargs))
    if bar is not None:
        bar.close()
    # Shield cost: same policy, scenario and seed with the shield off, measured in this run.
    off = {(r["policy"], r["scenario"], r["seed"]): r for r in rows if r["shield"] == "off"}
    for r in rows:
        base = off.get((r["policy"], r["scenario"], r["seed"]))
        if r["shield"] == "on" and base is not None:
            r["shield_us_per_step"] = (
                1e6 * (r["_env_seconds"] - base["_env_seconds"]) / r["vehicle_steps"]
            )
    for r in rows:
        del r["_env_seconds"]
    if out is not None:
        write(rows, out, config=dict(num_envs=num_envs, steps=steps, **env_kwargs))
    return rows


def format_table(rows: list[dict[str, Any]]) -> str:
    cols = list(COLUMNS)
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in rows:
        cells = []
        for c in cols:
            v = r[c]
            cells.append(f"{v:.4g}" if isinstance(v, float) else str(v))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write(rows: list[dict[str, Any]], out: Path, config: dict[str, Any]) -> None:
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "bench.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(COLUMNS))
        w.writeheader()
        w.writerows(rows)
    (out / "bench.json").write_text(
        json.dumps({"columns": COLUMNS, "config": config, "rows": rows}, indent=2)
    )
    (out / "bench.md").write_text(format_table(rows) + "\n")
    plot(rows, out)


def plot(rows: list[dict[str, Any]], out: Path) -> None:
    """`bench_safety.png`: collisions per 1000 steps; `bench_tracking.png`: tracking RMSE."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = [
        f"{r['policy']}\n{r['scenario']}\nshield {r['shield']}\nseed {r['seed']}" for r in rows
    ]
    for key, fname, ylabel in (
        ("collisions_per_1000", "bench_safety.png", "collisions per 1000 vehicle-steps"),
        ("tracking_rmse", "bench_tracking.png", "tracking RMSE (m)"),
    ):
        fig, ax = plt.subplots(figsize=(8, 4.5), dpi=100)
        vals = [r[key] if np.isfinite(r[key]) else 0.0 for r in rows]
        colors = ["tab:green" if r["shield"] == "on" else "tab:red" for r in rows]
        ax.bar(range(len(rows)), vals, color=colors)
        ax.set_xticks(range(len(rows)), labels, fontsize=6)
        ax.set_ylabel(ylabel)
        fig.tight_layout()
        fig.savefig(out / fname)
        plt.close(fig)
