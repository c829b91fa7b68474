"""PPO-Lagrangian: stable-baselines3's PPO on the reward minus a multiplier times the safety cost,
the multiplier raised while the cost rate is above a limit (the constrained-RL baseline of the
Safety-Gymnasium and OmniSafe tables, in its penalty form).

The cost is each step's ``info["cost"]`` (1 on a step inside an obstacle or below the ground).
After every rollout the multiplier takes one projected gradient-ascent step on the constraint,

    λ ← max(0, λ + lagrangian_lr · (J_c − cost_limit)),

where ``J_c`` is the rollout's cost per 1000 vehicle-steps; then the rollout's rewards are charged
``λ · cost`` (in the reward's units: divided by VecNormalize's return scale when rewards are
normalised) and its returns and advantages recomputed before PPO's update. One critic learns the
penalised return (no separate cost critic).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from quadshield._extras import require

require("quadshield.lagrangian", "sb3", ("stable_baselines3",))

import torch as th  # noqa: E402
from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.utils import obs_as_tensor  # noqa: E402
from stable_baselines3.common.vec_env import VecEnvWrapper, VecNormalize  # noqa: E402

__all__ = ["LAGRANGIAN_DEFAULTS", "PPOLagrangian"]

#: The multiplier's settings unless told otherwise: no unsafe step allowed (the shield's own
#: record), a step of 0.05 per unit of cost rate per rollout, starting at 0.
LAGRANGIAN_DEFAULTS: dict[str, float] = {
    "cost_limit": 0.0,
    "lagrangian_lr": 0.05,
    "lagrangian_init": 0.0,
}


def _check(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value >= 0:
        raise ValueError(f"`{name}` must be a number >= 0, got {value!r}")
    return float(value)


class PPOLagrangian(PPO):
    """SB3's PPO with a Lagrange multiplier on the safety cost (module docstring).

    ``cost_limit``: the allowed cost per 1000 vehicle-steps (unsafe steps per 1000);
    ``lagrangian_lr``: the multiplier's step per rollout per unit of cost rate above the limit;
    ``lagrangian_init``: its first value. ``lagrangian`` holds the current value (saved with the
    model); the logger records it as ``lagrangian/multiplier`` with ``lagrangian/cost_rate``."""

    def __init__(
        self,
        policy: Any,
        env: Any,
        cost_limit: float = LAGRANGIAN_DEFAULTS["cost_limit"],
        lagrangian_lr: float = LAGRANGIAN_DEFAULTS["lagrangian_lr"],
        lagrangian_init: float = LAGRANGIAN_DEFAULTS["lagrangian_init"],
        **kwargs: Any,
    ):
        self.cost_limit = _check("cost_limit", cost_limit)
        self.lagrangian_lr = _check("lagrangian_lr", lagrangian_lr)
        self.lagrangian = _check("lagrangian_init", lagrangian_init)
        self._rollout_costs: list[np.ndarray] = []
        super().__init__(policy, env, **kwargs)

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "_rollout_costs"]

    def _update_info_buffer(self, infos: list[dict[str, Any]], dones: Any = None) -> None:
        # Called once per rollout step with the step's infos (SB3's OnPolicyAlgorithm).
        self._rollout_costs.append(np.array([info.get("cost", 0.0) for info in infos]))
        super()._update_info_buffer(infos, dones)

    def collect_rollouts(self, env: Any, callback: Any, rollout_buffer: Any, n_rollout_steps: int):
        self._rollout_costs = []
        if not super().collect_rollouts(env, callback, rollout_buffer, n_rollout_steps):
            return False
        costs = np.asarray(self._rollout_costs, dtype=np.float64)  # (n_steps, n_envs)
        rate = 1000.0 * float(costs.mean())
        self.lagrangian = max(0.0, self.lagrangian + self.lagrangian_lr * (rate - self.cost_limit))
        rollout_buffer.rewards -= (self.lagrangian * _reward_scale(env) * costs).astype(np.float32)
        with th.no_grad():
            assert self._last_obs is not None  # set by collect_rollouts
            values = self.policy.predict_values(obs_as_tensor(self._last_obs, self.device))
        rollout_buffer.compute_returns_and_advantage(
            last_values=values, dones=self._last_episode_starts
        )
        self.logger.record("lagrangian/multiplier", self.lagrangian)
        self.logger.record("lagrangian/cost_rate", rate)
        return True


def _reward_scale(env: Any) -> float:
    """What one unit of raw reward is in the rollout buffer: 1, or VecNormalize's division by its
    running return scale."""
    while isinstance(env, VecEnvWrapper):
        if isinstance(env, VecNormalize) and env.norm_reward:
            return float(1.0 / np.sqrt(env.ret_rms.var + env.epsilon))
        env = env.venv
    return 1.0
