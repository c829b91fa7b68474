"""Re-derives every learning figure quoted in the README, docs/training.md, docs/mismatch.md and
docs/airspace.md from fresh runs and prints each beside the documented value.

    python scripts/claims.py --out runs/claims                 # the default run, the trap table
    python scripts/claims.py --out runs/claims --sweep         # and the 10-seed sweep (hours here)
    python scripts/claims.py --out runs/claims --baselines     # and PPO, PPO-Lagrangian unshielded
    python scripts/claims.py --out runs/claims --realistic     # and 5 seeds under the preset
    python scripts/claims.py --out runs/claims --airspace      # and PPO on the swap and random goals
    python scripts/claims.py --out runs/claims --reuse         # read finished runs in --out
    python scripts/claims.py --out runs/claims --jobs 2 [...]  # two runs at once (2 cores: ~1.3x)

Run it, and update the docs, whenever the shield, the env defaults or the training defaults
change. Each claim names the file that quotes it and the text quoted there (a test checks that
the text is still in the file); its value is re-measured and compared within its tolerance.
Exit status 1 if a claim does not hold.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Claim:
    """A figure a document quotes: ``text`` in ``doc``, the value ``value`` ± ``tol``, measured
    by ``measure`` from the runs (``source``: the run it needs)."""

    name: str
    doc: str
    text: str
    value: float
    tol: float
    source: str
    measure: Callable[[dict[str, Any]], float]


def _ev(run: dict[str, Any], scenario: str, key: str) -> float:
    v = run["evaluation"]["evaluation"][scenario][key]
    return math.inf if v is None else float(v)


def _sweep_mean(key: str) -> Callable[[dict[str, Any]], float]:
    def measure(sweep: dict[str, Any]) -> float:
        vals = [r[key] for r in sweep["rows"] if r.get(key) is not None]
        return float(sum(vals) / len(vals)) if vals else math.nan

    return measure


def _sweep_max(key: str) -> Callable[[dict[str, Any]], float]:
    def measure(sweep: dict[str, Any]) -> float:
        vals = [math.inf if r.get(key) is None else r[key] for r in sweep["rows"]]
        return float(max(vals)) if vals else math.nan

    return measure


def _realistic_max(measure: Callable[[dict[str, Any]], float]) -> Callable[[dict[str, Any]], float]:
    def worst(runs: dict[str, Any]) -> float:
        return max(measure(r) for r in runs["runs"])

    return worst


def _trap(trap: str, key: str) -> Callable[[dict[str, Any]], float]:
    def measure(traps: dict[str, Any]) -> float:
        (row,) = [r for r in traps["traps"] if r["trap"] == trap and r["settings"] == "current"]
        return float(row[key])

    return measure


CLAIMS = [
    Claim("default: circle RMSE", "README.md", "tracks the paper's circle to 1.3 cm", 0.0134, 0.0015,
          "default", lambda r: _ev(r, "circle", "tracking_rmse_after_10s")),
    Claim("default: paper RMSE", "docs/training.md", "paper 0.221 m, 16 of 16 revolutions", 0.221,
          0.01, "default", lambda r: _ev(r, "paper", "tracking_rmse_after_10s")),
    Claim("default: paper revolutions", "docs/training.md", "paper 0.221 m, 16 of 16 revolutions",
          16, 0, "default", lambda r: _ev(r, "paper", "revolutions_completed")),
    Claim("default: unsafe training steps", "docs/training.md", "0 unsafe steps in 6 000 640",
          0, 0, "default", lambda r: float(r["training_safety"]["unsafe_steps"])),
    Claim("trap: ground ends at the warm-up", "docs/training.md", "ground | current | 100 | off track",
          100, 0, "traps", _trap("ground", "steps")),
    Claim("trap: sphere ends", "docs/training.md", "sphere | current | 581 | off track", 581, 0,
          "traps", _trap("sphere", "steps")),
    Claim("sweep: mean circle RMSE", "docs/training.md", "0.0156 ± 0.0034", 0.0156, 0.0034,
          "sweep", _sweep_mean("circle_tracking_rmse_after_10s")),
    Claim("sweep: unsafe training steps", "docs/training.md", "0 unsafe training steps on every seed", 0, 0,
          "sweep", _sweep_max("train_unsafe_steps_per_1000")),
    Claim("baseline: PPO without the shield", "README.md", "PPO without the shield pays 0.81 per 1000",
          0.81, 0.005, "ppo_off", lambda r: r["training_safety"]["unsafe_steps_per_1000"]),
    Claim("baseline: PPO-Lagrangian", "README.md", "PPO-Lagrangian 0.23", 0.23, 0.005,
          "lag_off", lambda r: r["training_safety"]["unsafe_steps_per_1000"]),
    Claim("realistic: worst circle RMSE of 5 seeds (<= 0.10)", "docs/mismatch.md",
          "within 0.10 m on every seed", 0.05, 0.05, "realistic",
          _realistic_max(lambda r: _ev(r, "circle", "tracking_rmse_after_10s"))),
    Claim("realistic: unsafe training steps", "docs/mismatch.md",
          "0 collisions and 0 ground contacts in training on every seed", 0, 0, "realistic",
          _realistic_max(lambda r: float(r["training_safety"]["unsafe_steps"]))),
    Claim("airspace: swap of 8 arrived", "docs/airspace.md", "16 of 16 arrived, no contact", 16, 0,
          "airspace", lambda r: _ev(r, "airspace", "arrived")),
    Claim("airspace: swap contacts in evaluation", "docs/airspace.md",
          "16 of 16 arrived, no contact", 0, 0, "airspace",
          lambda r: _ev(r, "airspace", "vehicle_collisions")),
    Claim("airspace: swap contact steps in training", "docs/airspace.md", "0 vehicle-contact steps in 6 M",
          0, 0, "airspace", lambda r: float(r["training_safety"]["unsafe_steps"])),
    Claim("airspace: random goals arrived", "docs/airspace.md", "**16 of 16 arrived**, no contact", 16, 0,
          "goals", lambda r: _ev(r, "airspace", "arrived")),
    Claim("airspace: random goals contacts in evaluation", "docs/airspace.md",
          "**16 of 16 arrived**, no contact", 0, 0, "goals",
          lambda r: _ev(r, "airspace", "vehicle_collisions")),
    Claim("airspace: random goals contact steps in training", "docs/airspace.md",
          "0 vehicle-contact steps and no step `unavoidable` in 6 M", 0, 0, "goals",
          lambda r: float(r["training_safety"]["unsafe_steps"])),
]  # fmt: skip

#: The flag that runs each source besides the default run and the traps.
FLAGS = {
    "sweep": "sweep",
    "ppo_off": "baselines",
    "lag_off": "baselines",
    "realistic": "realistic",
    "airspace": "airspace",
    "goals": "airspace",
}


def run_all(commands: dict[Path, list[str]], jobs: int) -> None:
    """Runs each command (keyed by the folder it writes), `jobs` at a time; raises if one fails.
    (The runs' results do not depend on how many run at once; their wall times do.)"""

    def run(cmd: list[str]) -> None:
        print("$", " ".join(cmd), flush=True)
        subprocess.run(cmd, check=True)

    with ThreadPoolExecutor(max_workers=jobs) as pool:
        for done in [pool.submit(run, cmd) for cmd in commands.values()]:
            done.result()


def _train(folder: Path, args: list[str]) -> list[str]:
    return [sys.executable, "-m", "quadshield.cli", "train", "--out", str(folder), *args,
            "--no-progress"]  # fmt: skip


def _read_train(folder: Path) -> dict[str, Any]:
    return {
        key: json.loads((folder / f"{key}.json").read_text())
        for key in ("evaluation", "training_safety", "meta")
    }


#: The `quadshield train` arguments of each training run, by the name of its folder.
TRAIN_ARGS: dict[str, list[str]] = {
    # Seed 0 of each with its curve (docs/training.md's figure; the curve changes no result).
    "default": ["--eval-every", "1000000"],
    "ppo_off": ["--shield", "off", "--eval-every", "1000000"],
    "lag_off": ["--shield", "off", "--algo", "ppo-lag", "--eval-every", "1000000"],
    **{f"realistic_seed{k}": ["--disturbance", "realistic", "--seed", str(k)] for k in range(5)},
    "swap": ["--env", "swap"],
    "goals": ["--env", "airspace"],
}


def plan(out: Path, wanted: list[str], jobs: int) -> dict[Path, list[str]]:
    """The commands of the runs `wanted` (names of TRAIN_ARGS, "traps", "sweep") into `out`."""
    commands: dict[Path, list[str]] = {}
    for name in wanted:
        folder = out / name
        if name == "traps":
            commands[folder / "traps.json"] = [
                sys.executable, str(ROOT / "examples" / "train_traps.py"), "--out", str(folder)
            ]  # fmt: skip
        elif name == "sweep":
            commands[folder / "results.json"] = [
                sys.executable, "-m", "quadshield.cli", "sweep", "--out", str(folder),
                "--seeds", "10", "--grid", '{"shield": [true]}', "--max-concurrent", str(jobs),
                "--curve-points", "6",
            ]  # fmt: skip
        else:
            commands[folder / "evaluation.json"] = _train(folder, TRAIN_ARGS[name])
    return commands


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, help="folder of the fresh runs")
    ap.add_argument("--sweep", action="store_true", help="also the 10-seed sweep (needs ray)")
    ap.add_argument(
        "--baselines", action="store_true", help="also PPO and PPO-Lagrangian unshielded"
    )
    ap.add_argument(
        "--realistic", action="store_true", help="also 5 seeds under the realistic preset"
    )
    ap.add_argument(
        "--airspace", action="store_true", help="also PPO on the swap of 8 and random goals of 16"
    )
    ap.add_argument("--reuse", action="store_true", help="read finished runs in --out")
    ap.add_argument(
        "--jobs", type=int, default=1, help="runs at once (default 1; the sweep's trials too)"
    )
    args = ap.parse_args()
    if args.jobs < 1:
        ap.error(f"--jobs: expected a positive number of runs at once, got {args.jobs}")
    out = Path(args.out)
    wanted = ["default", "traps"]
    wanted += ["sweep"] * args.sweep + ["ppo_off", "lag_off"] * args.baselines
    wanted += [f"realistic_seed{k}" for k in range(5)] * args.realistic
    wanted += ["swap", "goals"] * args.airspace
    commands = plan(out, wanted, args.jobs)
    todo = {f: c for f, c in commands.items() if not (args.reuse and f.exists())}
    # (The sweep after the others: it runs `--jobs` trials at once itself.)
    sweep = {f: c for f, c in todo.items() if f.parent.name == "sweep"}
    run_all({f: c for f, c in todo.items() if f not in sweep}, args.jobs)
    run_all(sweep, 1)
    sources: dict[str, Any] = {
        "default": _read_train(out / "default"),
        "traps": json.loads((out / "traps" / "traps.json").read_text()),
    }
    if args.sweep:
        sources["sweep"] = {"rows": json.loads((out / "sweep" / "results.json").read_text())}
    for name in ("ppo_off", "lag_off", "swap", "goals"):
        if name in wanted:
            sources["airspace" if name == "swap" else name] = _read_train(out / name)
    if args.realistic:
        sources["realistic"] = {"runs": [_read_train(out / f"realistic_seed{k}") for k in range(5)]}
    print("| claim | quoted in | documented | measured | holds |\n|---|---|---:|---:|---|")
    failed = 0
    for c in CLAIMS:
        if c.source not in sources:
            print(f"| {c.name} | {c.doc} | {c.value:g} | (not run: --{FLAGS[c.source]}) | — |")
            continue
        got = c.measure(sources[c.source])
        holds = abs(got - c.value) <= c.tol
        failed += not holds
        print(
            f"| {c.name} | {c.doc} | {c.value:g} ± {c.tol:g} | {got:.4g} | {'yes' if holds else 'NO'} |"
        )
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
