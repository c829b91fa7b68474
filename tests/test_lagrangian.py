"""PPO-Lagrangian: the multiplier's update, the penalty in the rollout, its settings and its CLI."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3 import PPO  # noqa: E402

from quadshield import train  # noqa: E402
from quadshield.cli import main  # noqa: E402
from quadshield.lagrangian import PPOLagrangian  # noqa: E402
from quadshield.sb3 import SB3VecEnv  # noqa: E402

#: A start inside a sphere: every step collides (cost 1) and ends, so the cost rate is 1000.
UNSAFE = {"obstacles": [((1.0, 0.0, 0.5), 1.0)], "action_mode": "ctbr"}
SMALL = {"n_steps": 8, "batch_size": 32, "n_epochs": 1, "seed": 0, "device": "cpu"}


def venv() -> SB3VecEnv:
    env = SB3VecEnv("quadshield/CircleTrack-v0", num_envs=4, shield=False, **UNSAFE)
    env.seed(0)
    return env


def test_the_multiplier_rises_with_the_cost_and_the_rollout_pays_it():
    model = PPOLagrangian("MlpPolicy", venv(), lagrangian_lr=0.001, **SMALL)
    model.learn(32)  # one rollout of 4 vehicles × 8 steps
    assert model.lagrangian == pytest.approx(0.001 * (1000.0 - 0.0))
    plain = PPO("MlpPolicy", venv(), **SMALL)
    plain.learn(32)
    # The same first rollout (same seed), every step charged λ · cost = 1.
    assert np.array_equal(model.rollout_buffer.observations, plain.rollout_buffer.observations)
    diff = plain.rollout_buffer.rewards - model.rollout_buffer.rewards
    assert np.allclose(diff, model.lagrangian)
    assert not np.allclose(model.rollout_buffer.returns, plain.rollout_buffer.returns)


def test_below_the_limit_the_multiplier_stays_at_zero_and_is_saved(tmp_path: Path):
    model = PPOLagrangian("MlpPolicy", venv(), cost_limit=2000.0, lagrangian_init=0.5, **SMALL)
    model.learn(64)  # two rollouts at 1000 per 1000 against a limit of 2000: 0.5 - 2 × 50 -> 0
    assert model.lagrangian == 0.0
    model.lagrangian = 0.25
    model.save(tmp_path / "m.zip")
    loaded = PPOLagrangian.load(tmp_path / "m.zip", device="cpu")
    assert loaded.lagrangian == 0.25 and loaded.cost_limit == 2000.0


@pytest.mark.parametrize("name", ["cost_limit", "lagrangian_lr", "lagrangian_init"])
@pytest.mark.parametrize("value", [-1.0, float("nan"), "1"])
def test_bad_multiplier_settings_are_value_errors(name: str, value: object):
    with pytest.raises(ValueError, match=name):
        PPOLagrangian("MlpPolicy", venv(), **{name: value}, **SMALL)


def test_train_runs_ppo_lag_and_records_its_settings(tmp_path: Path):
    summary = train.train(
        tmp_path, algo="ppo-lag", shield=False, timesteps=256, num_envs=4, eval_vehicles=2,
        hyperparameters={"n_steps": 32, "cost_limit": 1.5},
    )  # fmt: skip
    hp = json.loads((tmp_path / "meta.json").read_text())["hyperparameters"]
    assert hp["cost_limit"] == 1.5 and hp["lagrangian_lr"] > 0
    assert summary["algo"] == "ppo-lag"
    policy = train.load_policy(tmp_path)
    assert isinstance(policy.model, PPOLagrangian)


def test_the_cli_names_a_bad_cost_limit(tmp_path: Path, capsys):
    with pytest.raises(SystemExit, match="--cost-limit must be a number >= 0"):
        main(["train", "--out", str(tmp_path), "--algo", "ppo-lag", "--cost-limit", "-1"])
    with pytest.raises(SystemExit, match="--cost-limit is a setting of --algo ppo-lag"):
        main(["train", "--out", str(tmp_path), "--cost-limit", "1"])
    with pytest.raises(SystemExit):
        main(["train", "--out", str(tmp_path), "--algo", "ppo-lagrange"])
    assert "invalid choice: 'ppo-lagrange'" in capsys.readouterr().err
