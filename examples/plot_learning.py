"""Learning curves of finished runs: the episode return (SB3's monitor, the env's reward) and
the unsafe training steps per 1000 vehicle-steps, against training steps.

    python examples/plot_learning.py --out docs/figures/training_baselines.png \\
        "behind the shield=runs/ppo" "PPO, no shield=runs/ppo_off" "PPO-Lagrangian, no shield=runs/lag"

Each run is ``LABEL=FOLDER`` (a `quadshield train` folder trained with ``--eval-every``: the
unsafe counts come from its ``curve.json``, the return from its TensorBoard log).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def returns(folder: Path) -> tuple[np.ndarray, np.ndarray]:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    (events,) = sorted(folder.glob("tb/*/events.*"))[-1:]
    acc = EventAccumulator(str(events))
    acc.Reload()
    points = acc.Scalars("rollout/ep_rew_mean")
    return np.array([p.step for p in points]), np.array([p.value for p in points])


def cost_rate(folder: Path) -> tuple[np.ndarray, np.ndarray]:
    points = json.loads((folder / "curve.json").read_text())
    steps = np.array([0] + [p["timesteps"] for p in points], float)
    unsafe = np.array([0] + [p["training_unsafe_steps"] for p in points], float)
    return steps[1:], 1000.0 * np.diff(unsafe) / np.diff(steps)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, help="the PNG to write")
    ap.add_argument("runs", nargs="+", help="LABEL=FOLDER")
    args = ap.parse_args()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.6), dpi=110)
    for item in args.runs:
        label, _, folder = item.partition("=")
        x, y = returns(Path(folder))
        a.plot(x / 1e6, y, label=label)
        x, y = cost_rate(Path(folder))
        b.plot(x / 1e6, y, marker="o", label=label)
    a.set_xlabel("training steps (M)")
    a.set_ylabel("episode return")
    a.set_title("return (the env's reward)")
    b.set_xlabel("training steps (M)")
    b.set_ylabel("unsafe steps per 1000")
    b.set_title("training cost rate, per million steps")
    a.legend(fontsize=8)
    fig.tight_layout()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out)


if __name__ == "__main__":
    main()
