"""SB3 (PyTorch) against sbx (SB3's JAX port, the same API) end to end on this env: the training
defaults, the same seed and budget, one backend after the other on an otherwise idle machine.

    pip install '.[sbx]'
    python examples/train_backends.py --out results/training --timesteps 2000000

Writes DIR/backends/<backend>/ (each run's files) and DIR/backends.json: env steps consumed per
second (training alone, evaluations excluded), the wall time, the final evaluation and targets.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from quadshield import train

if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="results/training")
    ap.add_argument("--timesteps", type=int, default=2_000_000)
    ap.add_argument("--backends", default="sb3,sbx")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    out = Path(args.out)
    results = {}
    for backend in args.backends.split(","):
        r = train.train(
            out / "backends" / backend,
            backend=backend,
            timesteps=args.timesteps,
            seed=args.seed,
        )
        results[backend] = {
            "timesteps": args.timesteps,
            "seconds_training": r["seconds_training"],
            "env_steps_per_second": r["env_steps_per_second"],
            "evaluation": r["evaluation"],
            "targets": r["targets"],
        }
        print(backend, f"{r['env_steps_per_second']:.0f} steps/s", r["targets"], flush=True)
    if len(results) == 2:
        a, b = (results[k]["env_steps_per_second"] for k in ("sb3", "sbx"))
        results["sbx_over_sb3"] = b / a
    (out / "backends.json").write_text(json.dumps(results, indent=2))
