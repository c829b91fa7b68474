"""Train a shielded and an unshielded PPO agent, then compare them with `quadshield bench`.

    python examples/train_compare.py --timesteps 200000

Writes runs/ppo_shield_off, runs/ppo_shield_on (models, TensorBoard logs, the collisions counted
during training) and runs/compare (the benchmark table, CSV, JSON and plots).
"""

import argparse
import json
from pathlib import Path

from quadshield import bench, train

if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--timesteps", type=int, default=1_000_000)
    ap.add_argument("--num-envs", type=int, default=16)
    ap.add_argument("--scenario", default="paper")
    ap.add_argument("--eval-steps", type=int, default=1000)
    args = ap.parse_args()
    runs = Path("runs")
    summaries = {}
    for shield in (False, True):
        name = f"ppo_shield_{'on' if shield else 'off'}"
        summaries[name] = train.train(
            runs / name,
            shield=shield,
            scenario=args.scenario,
            timesteps=args.timesteps,
            num_envs=args.num_envs,
        )
    print(json.dumps(summaries, indent=2))
    rows = bench.run_matrix(
        policies=[f"sb3:{runs / 'ppo_shield_off'}", f"sb3:{runs / 'ppo_shield_on'}", "mpc"],
        shields=[False, True],
        scenarios=[args.scenario],
        seeds=[0],
        num_envs=32,
        steps=args.eval_steps,
        out=runs / "compare",
    )
    print(bench.format_table(rows))
