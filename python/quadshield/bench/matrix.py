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
import time
from pathlib import Path
from typing import Any

import numpy as np

from quadshield.envs import QuadVectorEnv
from quadshield.policies import HoverPolicy, RandomPolicy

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
    if policy_name.startswith("sb3:"):
        # A trained agent flies the env it was trained on (action mode, observation options),
        # in this scenario, with this shield.
        from quadshield.train import load_policy

        policy = load_policy(policy_name[4:])
        env_kwargs = {**policy.meta["env_kwargs"], **env_kwargs}
        env = QuadVectorEnv(num_envs=num_envs, scenario=scenario, shield=shield, **env_kwargs)
    else:
        env = QuadVectorEnv(num_envs=num_envs, scenario=scenario, shield=shield, **env_kwargs)
        policy = make_policy(policy_name, env, seed)
    obs, _ = env.reset(seed=seed)
    n = num_envs
    ep_return = np.zeros(n)
    ep_collided = np.zeros(n, dtype=bool)
    returns: list[float] = []
    clean = 0
    collisions = 0
    min_dist = math.inf
    min_barrier = math.inf
    sq_err, err_count = 0.0, 0
    sq_all, all_count = 0.0, 0
    flown = 0
    intervened = 0
    correction = 0.0
    slack = 0.0
    infeasible = 0
    t_env = t_policy = 0.0
    skip = 10.0
    for _ in range(steps):
        t0 = time.perf_counter()
        actions, _ = policy.predict(obs)
        t1 = time.perf_counter()
        obs, reward, term, trunc, info = env.step(actions)
        t2 = time.perf_counter()
        t_policy += t1 - t0
        t_env += t2 - t1
        live = ~info["was_reset"]
        flown += int(live.sum())
        bad = (info["collision"] | info["ground_contact"]) & live
        collisions += int(bad.sum())
        ep_collided |= bad
        ep_return += reward
        if live.any():
            min_dist = min(min_dist, float(info["min_distance"][live].min()))
        e_all = info["tracking_error"][live]
        e_all = e_all[np.isfinite(e_all)]
        sq_all += float((e_all**2).sum())
        all_count += len(e_all)
        times = env.times
        late = live & (times > skip)
        if late.any():
            e = info["tracking_error"][late]
            e = e[np.isfinite(e)]
            sq_err += float((e**2).sum())
            err_count += len(e)
        if "shield_intervened" in info:
            iv = info["shield_intervened"] & live
            intervened += int(iv.sum())
            correction += float(info["shield_correction"][iv].sum())
            slack += float(info["shield_slack"][live].sum())
            infeasible += int((info["shield_status"][live] >= 3).sum())
            if live.any():
                min_barrier = min(min_barrier, float(info["barrier_min"][live].min()))
        done = term | trunc
        for i in np.flatnonzero(done):
            returns.append(float(ep_return[i]))
            clean += int(not ep_collided[i])
        ep_return[done] = 0.0
        ep_collided[done] = False
        if progress is not None:
            progress.update(1)
    vs = n * steps
    return {
        "policy": policy_name,
        "shield": "on" if shield else "off",
        "scenario": scenario,
        "seed": seed,
        "vehicle_steps": vs,
        "flown_steps": flown,
        "episodes": len(returns),
        "mean_return": float(np.mean(returns)) if returns else math.nan,
        "episodes_without_collision": clean,
        "collisions_per_1000": 1000.0 * collisions / max(flown, 1),
        "min_distance": min_dist,
        "min_barrier": min_barrier if shield else math.nan,
        "tracking_rmse": math.sqrt(sq_err / err_count) if err_count else math.nan,
        "tracking_rmse_all": math.sqrt(sq_all / all_count) if all_count else math.nan,
        "intervention_rate": intervened / max(flown, 1) if shield else 0.0,
        "mean_correction": correction / intervened if intervened else 0.0,
        "slack_used": slack,
        "infeasible_qps": infeasible,
        "vehicle_steps_per_s": vs / t_env,
        "shield_us_per_step": math.nan,
        "policy_ms_per_step": 1e3 * t_policy / vs,
        "_env_seconds": t_env,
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
