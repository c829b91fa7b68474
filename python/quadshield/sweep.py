"""`quadshield sweep`: a grid of training runs as Ray Tune trials, then the statistics over seeds.

The grid is algorithm × shield × any env setting × seeds (``--grid '{"algo": ["ppo"], "shield":
[false, true], "action_mode": ["ctbr", "motors"]}'``, ``--seeds K``). Each trial trains one agent
(:func:`quadshield.train.train`, or :func:`quadshield.rllib.train_rllib` with ``"backend":
"rllib"``), with evaluations during training for the learning curve, then flies it over every
episode of ``--eval-steps`` steps in the trained scenario with the trained shield
(:func:`quadshield.evaluation.fly`, the ``bench_*`` columns).

Written into ``--out``:

- ``trials/<key>/``: each trial's run folder (``meta.json``, ``training_safety.json``,
  ``curve.json``, ``evaluation.json``, the agent) and ``result.json`` (its row) once finished;
  ``runs.log`` gets a ``start`` line each time Tune starts the trial and a ``train`` line each
  time it trains (how many times it was run);
- ``tune/``: Tune's experiment state and per-trial checkpoints (a finished trial's folder);
- ``results.json``: every finished trial's row;
- ``summary.md`` / ``summary.json``: per configuration (the grid point without the seed), the
  mean and 95 % confidence interval (Student t over the seeds) of every numeric column;
- ``curves.png``: the learning curve of each configuration, mean and 95 % band over seeds.

Interrupted (Ctrl-C, or a killed driver), ``--resume`` restores the Tune experiment: finished
trials are not run again, unfinished ones restart from their checkpoint (and a finished trial's
``result.json`` is reused even where Tune's state was lost). Local by default (Ray started here);
``--address`` joins a running cluster (``ray start --head``), docs/scaling.md.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "DEFAULT_GRID",
    "TRIAL_KEYS",
    "aggregate",
    "expand_grid",
    "format_rows",
    "format_summary",
    "run_sweep",
    "t_quantile",
]

#: The grid unless told otherwise: PPO with the shield off and on.
DEFAULT_GRID: dict[str, list[Any]] = {"algo": ["ppo"], "shield": [False, True]}
#: Grid keys that are not env settings; every other key is passed to the env.
TRIAL_KEYS = ("algo", "backend", "shield", "env_id", "seed", "timesteps", "num_envs")

#: Two-sided 95 % Student t quantiles (0.975) for 1..30 degrees of freedom.
_T975 = (
    12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228,
    2.201, 2.179, 2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086,
    2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042,
)  # fmt: skip


def t_quantile(df: int) -> float:
    """The 0.975 quantile of Student's t with `df` degrees of freedom (the normal's past 30)."""
    if df < 1:
        return math.nan
    return _T975[df - 1] if df <= len(_T975) else 1.96


def expand_grid(grid: Mapping[str, Sequence[Any]], seeds: int) -> list[dict[str, Any]]:
    """Every combination of the grid's values, times seeds 0..seeds-1 (unless the grid names
    ``seed`` itself)."""
    grid = {k: list(v) if isinstance(v, (list, tuple)) else [v] for k, v in grid.items()}
    if "seed" not in grid:
        grid["seed"] = list(range(seeds))
    keys = list(grid)
    return [dict(zip(keys, values, strict=True)) for values in itertools.product(*grid.values())]


def trial_key(config: Mapping[str, Any]) -> str:
    """A readable, stable folder name for one grid point."""
    parts = []
    for k in sorted(config):
        v = config[k]
        text = json.dumps(v, sort_keys=True) if isinstance(v, (dict, list)) else str(v)
        parts.append(f"{k}={text}")
    name = ",".join(parts)
    safe = "".join(c if c.isalnum() or c in "=,._-" else "_" for c in name)
    if len(safe) > 120:
        safe = safe[:100] + "-" + hashlib.sha1(name.encode()).hexdigest()[:12]
    return safe


def _evaluate_trial(run: Path, shield: bool, env_id: str, seed: int, opts: Mapping[str, Any]):
    """The trained agent over every episode of ``eval_steps`` steps in its own scenario, with its
    shield, seeded apart from training (:func:`quadshield.evaluation.fly`)."""
    from quadshield.evaluation import fly
    from quadshield.trained import load_policy

    policy = load_policy(run)
    env = policy.make_env(num_envs=int(opts["eval_vehicles"]), shield=shield)
    row = fly(policy, env, int(opts["eval_steps"]), seed=1_000_000 + seed, episodes="all")
    row.pop("shield_statuses")
    return row


def _trial(config: dict[str, Any], sweep_dir: str, opts: dict[str, Any]) -> None:
    """One Tune trial: train (unless a checkpoint holds the trained agent), evaluate, report."""
    from ray import tune

    from quadshield.registration import CIRCLE_TRACK

    cfg = dict(config["trial"])
    key = trial_key(cfg)
    folder = Path(sweep_dir) / "trials" / key
    folder.mkdir(parents=True, exist_ok=True)
    log = folder / "runs.log"
    with open(log, "a") as f:
        f.write(f"start {time.time():.3f}\n")
    done = folder / "result.json"
    if done.exists():
        # Finished before (Tune's state lost or not yet written): reported again, not redone.
        earlier = json.loads(done.read_text())
        tune.report(earlier, checkpoint=tune.Checkpoint.from_directory(str(folder / "run")))
        return
    run = folder / "run"
    algo = cfg.pop("algo", "ppo")
    backend = cfg.pop("backend", "rllib" if opts.get("backend") == "rllib" else "sb3")
    shield = bool(cfg.pop("shield", True))
    env_id = cfg.pop("env_id", CIRCLE_TRACK)
    seed = int(cfg.pop("seed", 0))
    timesteps = int(cfg.pop("timesteps", opts["timesteps"]))
    num_envs = int(cfg.pop("num_envs", opts["num_envs"]))
    settings = cfg  # what is left: env settings
    eval_every = max(timesteps // max(int(opts["curve_points"]), 1), 1)
    checkpoint = tune.get_checkpoint()
    trained = None
    if checkpoint is not None:
        with checkpoint.as_directory() as d:
            if (Path(d) / "meta.json").exists() and (Path(d) / "evaluation.json").exists():
                trained = d
                if not (run / "evaluation.json").exists():
                    import shutil

                    shutil.copytree(d, run, dirs_exist_ok=True)
    t0 = time.perf_counter()
    if trained is None:
        with open(log, "a") as f:
            f.write(f"train {time.time():.3f}\n")
        common: dict[str, Any] = dict(
            shield=shield,
            timesteps=timesteps,
            seed=seed,
            num_envs=num_envs,
            eval_every=eval_every,
            eval_vehicles=int(opts["curve_vehicles"]),
        )
        if backend == "rllib":
            from quadshield.rllib import train_rllib

            if algo != "ppo":
                raise ValueError("the rllib backend trains PPO only")
            train_rllib(env_id, out=run, num_env_runners=0, checkpoint=False, **common, **settings)
        else:
            from quadshield.train import checkpoint_meta, resume, train

            if checkpoint_meta(run) is not None:
                # An earlier attempt was interrupted mid-training: on from its checkpoint.
                resume(run, handle_signals=False)
            else:
                train(run, algo=algo, env_id=env_id, backend=backend, **common, **settings)
        # The trained agent is the trial's checkpoint: a restart evaluates it without training.
        tune.report({"phase": "trained"}, checkpoint=tune.Checkpoint.from_directory(str(run)))
    seconds = time.perf_counter() - t0
    safety = json.loads((run / "training_safety.json").read_text())
    final = json.loads((run / "evaluation.json").read_text())["evaluation"]
    meta = json.loads((run / "meta.json").read_text())
    row: dict[str, Any] = {
        **config["trial"],
        "trial": key,
        "phase": "done",
        "seconds_trial": seconds,
        "seconds_training": meta.get("seconds_training"),
        **{f"train_{k}": v for k, v in safety.items() if k not in ("timesteps", "shield")},
        **{f"{s}_{k}": v for s, r in final.items() for k, v in r.items()},
        **{f"bench_{k}": v for k, v in _evaluate_trial(run, shield, env_id, seed, opts).items()},
    }
    done.write_text(json.dumps(row, indent=2, default=_jsonable))
    tune.report(row, checkpoint=tune.Checkpoint.from_directory(str(run)))


def _jsonable(v: Any) -> Any:
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    raise TypeError(f"not JSON serialisable: {type(v).__name__}")


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)


def aggregate(rows: Sequence[Mapping[str, Any]], grid_keys: Sequence[str]) -> list[dict[str, Any]]:
    """Per configuration (the values of `grid_keys` but the seed): the number of seeds and, for
    every numeric column, ``{"mean", "ci95", "n"}`` (the half-width of the t interval over the
    finite values; NaN with fewer than two)."""
    keys = [k for k in grid_keys if k != "seed"]
    groups: dict[str, list[Mapping[str, Any]]] = {}
    configs: dict[str, dict[str, Any]] = {}
    for r in rows:
        cfg = {k: r.get(k) for k in keys}
        name = json.dumps(cfg, sort_keys=True, default=str)
        groups.setdefault(name, []).append(r)
        configs[name] = cfg
    out = []
    skip = set(grid_keys) | {"seed"}
    for name, members in groups.items():
        cols: dict[str, dict[str, float]] = {}
        numeric = [k for k in members[0] if k not in skip and _is_number(members[0][k])]
        for k in numeric:
            vals = np.array(
                [float(m[k]) for m in members if _is_number(m.get(k))], dtype=np.float64
            )
            vals = vals[np.isfinite(vals)]
            n = len(vals)
            mean = float(vals.mean()) if n else math.nan
            ci = float(t_quantile(n - 1) * vals.std(ddof=1) / math.sqrt(n)) if n >= 2 else math.nan
            cols[k] = {"mean": mean, "ci95": ci, "n": n}
        seeds = sorted(int(m["seed"]) for m in members)
        out.append({"config": configs[name], "seeds": seeds, "columns": cols})
    return out


#: The columns of the markdown summary (all are in summary.json).
SUMMARY_COLUMNS = (
    "circle_tracking_rmse_after_10s",
    "circle_corrected_share",
    "paper_tracking_rmse_after_10s",
    "paper_collisions",
    "paper_ground_contacts",
    "paper_revolutions_completed",
    "train_unsafe_steps_per_1000",
    "train_collision_steps",
    "train_ground_contact_steps",
    "bench_unsafe_per_1000",
    "bench_tracking_rmse_after_10s",
    "bench_mean_return",
    "seconds_training",
)


def format_summary(summary: Sequence[Mapping[str, Any]], columns: Sequence[str] = SUMMARY_COLUMNS):
    """A markdown table: one row per configuration, ``mean ± ci95`` per column."""
    if not summary:
        return "(no finished trial)\n"
    cfg_keys = list(summary[0]["config"])
    cols = [c for c in columns if any(c in s["columns"] for s in summary)]
    lines = [
        "| " + " | ".join([*cfg_keys, "seeds", *cols]) + " |",
        "|" + "---|" * (len(cfg_keys) + 1 + len(cols)),
    ]
    for s in summary:
        cells = [json.dumps(s["config"][k]) for k in cfg_keys] + [str(len(s["seeds"]))]
        for c in cols:
            v = s["columns"].get(c)
            if v is None:
                cells.append("")
            elif math.isnan(v["ci95"]):
                cells.append(f"{v['mean']:.4g}")
            else:
                cells.append(f"{v['mean']:.4g} ± {v['ci95']:.2g}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def format_rows(
    rows: Sequence[Mapping[str, Any]],
    grid_keys: Sequence[str],
    columns: Sequence[str] = SUMMARY_COLUMNS,
) -> str:
    """A markdown table of every trial (one row per grid point and seed), the columns of the
    summary and whether the trained targets (:func:`quadshield.evaluation.meets_targets`) held."""
    from quadshield.evaluation import meets_targets

    keys = [k for k in grid_keys if any(k in r for r in rows)]
    cols = [c for c in columns if any(c in r for r in rows)]
    lines = [
        "| " + " | ".join([*keys, *cols, "targets met"]) + " |",
        "|" + "---|" * (len(keys) + len(cols) + 1),
    ]
    for r in sorted(rows, key=lambda r: [json.dumps(r.get(k)) for k in keys]):
        cells = [json.dumps(r.get(k)) for k in keys]
        for c in cols:
            v = r.get(c)
            if c.endswith("revolutions_completed") and v is not None:
                v = f"{v} of {r.get(c.replace('revolutions_completed', 'vehicles'))}"
            cells.append("—" if v is None else f"{v:.4g}" if isinstance(v, float) else str(v))
        ev = {
            s: {k[len(s) + 1 :]: v for k, v in r.items() if k.startswith(s + "_")}
            for s in ("circle", "paper")
        }
        try:
            met = [name for name, ok in meets_targets(ev).items() if ok]
        except KeyError:
            met = []
        cells.append(", ".join(met) or "none")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def plot_curves(
    out: Path, rows: Sequence[Mapping[str, Any]], grid_keys: Sequence[str], metric: str
) -> Path | None:
    """``curves.png``: `metric` of the evaluations during training against training steps, one
    line per configuration (mean over seeds, on the steps all share), a 95 % band."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = [k for k in grid_keys if k != "seed"]
    groups: dict[str, list[list[tuple[float, float]]]] = {}
    for r in rows:
        points = json.loads((out / "trials" / r["trial"] / "run" / "curve.json").read_text())
        curve = [(p["timesteps"], p[metric]) for p in points if _is_number(p.get(metric))]
        if curve:
            label = ", ".join(f"{k}={r.get(k)}" for k in keys)
            groups.setdefault(label, []).append(curve)
    if not groups:
        return None
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for label, curves in groups.items():
        grid = np.unique(np.concatenate([[t for t, _ in c] for c in curves]))
        ys = np.array([np.interp(grid, *np.array(c).T) for c in curves])
        mean = ys.mean(axis=0)
        (line,) = ax.plot(grid, mean, label=f"{label} ({len(curves)} seeds)")
        if len(curves) >= 2:
            half = t_quantile(len(curves) - 1) * ys.std(axis=0, ddof=1) / math.sqrt(len(curves))
            ax.fill_between(grid, mean - half, mean + half, color=line.get_color(), alpha=0.2)
    ax.set_xlabel("training steps (all vehicles)")
    ax.set_ylabel(metric)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    path = out / "curves.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _progress_callback(total: int):
    from ray.tune import Callback

    class Progress(Callback):
        """One line per trial started, finished or failed, with the count of finished ones."""

        def __init__(self) -> None:
            self.finished = 0
            self.t0 = time.perf_counter()

        def _say(self, text: str) -> None:
            print(f"sweep [{time.perf_counter() - self.t0:7.1f} s] {text}", flush=True)

        def on_trial_start(self, iteration, trials, trial, **info):
            self._say(f"start  {trial.config['trial']}")

        def on_trial_complete(self, iteration, trials, trial, **info):
            self.finished += 1
            r = trial.last_result or {}
            self._say(
                f"done   {self.finished}/{total} {trial.config['trial']}: "
                f"circle RMSE {r.get('circle_tracking_rmse_after_10s') or float('nan'):.3g} m, "
                f"paper RMSE {r.get('paper_tracking_rmse_after_10s') or float('nan'):.3g} m, "
                f"training unsafe/1000 {r.get('train_unsafe_steps_per_1000', float('nan')):.3g}"
            )

        def on_trial_error(self, iteration, trials, trial, **info):
            self._say(f"FAILED {trial.config['trial']} (rerun with --resume)")

    return Progress()


def run_sweep(
    out: str | Path,
    grid: Mapping[str, Sequence[Any]] | None = None,
    seeds: int = 3,
    timesteps: int | None = None,
    num_envs: int = 32,
    address: str | None = None,
    resume: bool = False,
    num_cpus: int | None = None,
    cpus_per_trial: float = 1.0,
    max_concurrent: int = 0,
    curve_points: int = 5,
    curve_vehicles: int = 8,
    eval_vehicles: int = 16,
    eval_steps: int = 1000,
    curve_metric: str = "circle_mean_return",
    verbose: int = 1,
) -> dict[str, Any]:
    """Runs (or with ``resume``, continues) the sweep into `out` and writes the summary; returns
    ``{"rows", "summary", "complete"}``. ``address``: a Ray cluster to join (None: a local Ray
    with ``num_cpus``, all of this machine's by default). ``cpus_per_trial``: the CPUs Tune
    reserves for each trial (trials in parallel = CPUs / this, or ``max_concurrent``).
    ``timesteps`` None: the training default, :data:`quadshield.train.TIMESTEPS`."""
    from quadshield._extras import require

    require("quadshield sweep", "ray", ("ray",))
    import ray
    from ray import tune

    # Tune warns at every experiment-state write that takes over 5 s (a loaded 2-core machine).
    os.environ.setdefault("TUNE_WARN_EXCESSIVE_EXPERIMENT_CHECKPOINT_SYNC_THRESHOLD_S", "0")
    out = Path(out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    grid = dict(grid or DEFAULT_GRID)
    trials = expand_grid(grid, seeds)
    if timesteps is None:
        from quadshield.train import TIMESTEPS as timesteps
    opts = {
        "timesteps": timesteps,
        "num_envs": num_envs,
        "curve_points": curve_points,
        "curve_vehicles": curve_vehicles,
        "eval_vehicles": eval_vehicles,
        "eval_steps": eval_steps,
    }
    spec_file = out / "sweep.json"
    if resume and spec_file.exists():
        # The grid and options of the interrupted sweep, not the ones given now.
        spec = json.loads(spec_file.read_text())
        trials, opts, grid = spec["trials"], spec["options"], spec["grid"]
    else:
        spec_file.write_text(
            json.dumps({"grid": grid, "trials": trials, "options": opts}, indent=2)
        )

    started = not ray.is_initialized()
    if started:
        if address:
            ray.init(address=address, log_to_driver=verbose > 1)
        else:
            ray.init(num_cpus=num_cpus, include_dashboard=False, log_to_driver=verbose > 1)
    try:
        trainable = tune.with_resources(
            tune.with_parameters(_trial, sweep_dir=str(out), opts=opts), {"cpu": cpus_per_trial}
        )
        path = out / "tune"
        progress = _progress_callback(len(trials))
        if resume and tune.Tuner.can_restore(str(path)):
            print(f"sweep: resuming {path}", flush=True)
            tuner = tune.Tuner.restore(
                str(path), trainable=trainable, resume_unfinished=True, restart_errored=True
            )
        else:
            tuner = tune.Tuner(
                trainable,
                param_space={"trial": tune.grid_search(trials)},
                tune_config=tune.TuneConfig(max_concurrent_trials=max_concurrent or None),
                run_config=tune.RunConfig(
                    name="tune",
                    storage_path=str(out),
                    verbose=0,
                    callbacks=[progress],
                    failure_config=tune.FailureConfig(max_failures=1),
                    checkpoint_config=tune.CheckpointConfig(num_to_keep=1),
                ),
            )
        tuner.fit()
    finally:
        if started:
            ray.shutdown()
    return write_summary(out, trials, grid, curve_metric)


def write_summary(
    out: Path, trials: Sequence[Mapping[str, Any]], grid: Mapping[str, Any], curve_metric: str
) -> dict[str, Any]:
    """``results.json``, ``summary.json``, ``summary.md`` and ``curves.png`` from the finished
    trials' ``result.json``."""
    rows = []
    for cfg in trials:
        f = out / "trials" / trial_key(cfg) / "result.json"
        if f.exists():
            rows.append(json.loads(f.read_text()))
    grid_keys = [*grid, "seed"]
    summary = aggregate(rows, grid_keys)
    (out / "results.json").write_text(json.dumps(rows, indent=2, default=_jsonable))
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=_jsonable))
    table = format_summary(summary)
    complete = len(rows) == len(trials)
    note = "" if complete else f"\n{len(rows)} of {len(trials)} trials finished (--resume).\n"
    (out / "summary.md").write_text(table + note)
    (out / "seeds.md").write_text(format_rows(rows, grid_keys))
    if rows:
        plot_curves(out, rows, grid_keys, curve_metric)
    return {"rows": rows, "summary": summary, "complete": complete, "table": table}
