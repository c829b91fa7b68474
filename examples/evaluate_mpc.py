"""Evaluate the MPC baseline with stable-baselines3's `evaluate_policy`, shield off and on."""

from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import VecMonitor

from quadshield import MPCPolicy
from quadshield.sb3 import SB3VecEnv

if __name__ == "__main__":
    for shield in (False, True):
        env = VecMonitor(SB3VecEnv("quadshield/ObstacleField-v0", num_envs=8, shield=shield))
        env.seed(0)
        policy = MPCPolicy(env)
        mean, std = evaluate_policy(policy, env, n_eval_episodes=8)
        print(f"shield={shield}: return {mean:.1f} ± {std:.1f}")
