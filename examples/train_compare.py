"""Train a shielded and an unshielded PPO agent, then compare them with `quadshield bench`.

    python examples/train_compare.py --timesteps 200000

Writes runs/ppo_shield_off, runs/ppo_shield_on, runs/ppo_shield_on_penalty (models, TensorBoard
logs, the collisions counted during training) and runs/compare (the benchmark table, CSV, JSON and
plots). The third agent learns behind the shield with `intervention_weight=1`: its reward is
charged for the corrections the shield makes.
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
    # Unshielded; shielded; shielded with the reward charging the shield's corrections.
    agents = {
        "ppo_shield_off": dict(shield=False),
        "ppo_shield_on": dict(shield=True),
        "ppo_shield_on_penalty": dict(shield=True, intervention_weight=1.0),
    }
    for name, kw in agents.items():
        summaries[name] = train.train(
            runs / name,
            scenario=args.scenario,
            timesteps=args.timesteps,
            num_envs=args.num_envs,
            **kw,
        )
    print(json.dumps(summaries, indent=2))
    rows = bench.run_matrix(
        policies=[f"sb3:{runs / name}" for name in agents] + ["mpc"],
        shields=[False, True],
        scenarios=[args.scenario],
        seeds=[0],
        num_envs=32,
        steps=args.eval_steps,
        out=runs / "compare",
    )
    print(bench.format_table(rows))
