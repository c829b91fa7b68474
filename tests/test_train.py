"""The training machinery: meta.json, load_policy/make_env, the buffer's actions, the evaluation,
and a short run that learns."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import quadshield

pytest.importorskip("stable_baselines3")

from quadshield import train  # noqa: E402


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("tiny")
    train.train(out, timesteps=1024, num_envs=4, eval_vehicles=2, seed=3, tracking_scale=0.8)
    return out


def test_meta_records_the_env_and_every_setting(tiny: Path):
    meta = json.loads((tiny / "meta.json").read_text())
    assert meta["env_id"] == quadshield.CIRCLE_TRACK and meta["shield"] is True
    assert meta["env_kwargs"] == {**train.TRAIN_SETTINGS, "tracking_scale": 0.8}
    settings = meta["env_settings"]
    assert set(quadshield.settings.SETTING_KEYS) <= set(settings)
    assert settings["action_mode"] == "ctbr" and settings["tracking_scale"] == 0.8
    assert meta["algo"] == "ppo" and meta["timesteps"] == 1024 and meta["seed"] == 3
    for name in ("model.zip", "normalization.npz", "training_safety.json", "evaluation.json"):
        assert (tiny / name).is_file(), name
    safety = json.loads((tiny / "training_safety.json").read_text())
    assert safety["vehicle_steps"] >= 1024 and safety["unsafe_steps"] == 0
    report = json.loads((tiny / "evaluation.json").read_text())
    assert set(report["evaluation"]) == {"circle", "paper"}


def test_load_policy_round_trip(tiny: Path):
    policy = quadshield.load_policy(tiny)
    env = policy.make_env(num_envs=3)
    assert env.unwrapped.core.settings == policy.meta["env_settings"]
    obs, _ = env.reset(seed=0)
    actions, _ = policy.predict(obs)
    assert actions.shape == (3, 4) and np.all(np.abs(actions) <= 1)
    single, _ = policy.predict(obs[0])
    np.testing.assert_allclose(single, actions[0], atol=1e-6)
    # It normalises its observations itself, with the statistics it was trained with.
    stats = np.load(tiny / "normalization.npz")
    want = np.clip((obs - stats["mean"]) / np.sqrt(stats["var"] + stats["epsilon"]), -10, 10)
    np.testing.assert_allclose(policy.normalize(obs), want, rtol=1e-5, atol=1e-5)
    raw, _ = policy.model.predict(want.astype(np.float32), deterministic=True)
    np.testing.assert_allclose(actions, raw, atol=1e-6)
    # Overrides: everything else stays as trained.
    other = policy.make_env(num_envs=2, shield=False, obstacles=[])
    s = other.unwrapped.core.settings
    assert s["obstacles"] == [] and s["action_mode"] == "ctbr" and s["obs_preview"] == 3
    obs, _ = other.reset(seed=0)
    _, _, _, _, info = other.step(policy.predict(obs)[0])
    assert "shield_status" not in info


def test_sac_buffer_stores_the_applied_action(tmp_path: Path):
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import VecNormalize

    from quadshield.sb3 import SB3VecEnv

    venv = VecNormalize(SB3VecEnv(quadshield.CIRCLE_TRACK, num_envs=2, shield=True))
    venv.seed(0)
    cls = train._sac_with_applied_actions()
    model = cls("MlpPolicy", venv, learning_starts=50, buffer_size=1000, seed=0, device="cpu")

    class Record(BaseCallback):
        def __init__(self):
            super().__init__()
            self.applied = []

        def _on_step(self):
            self.applied.append(venv.venv.last_columns["applied_action"].copy())
            return True

    rec = Record()
    model.learn(120, callback=rec)
    stored = model.replay_buffer.actions[: len(rec.applied)]
    np.testing.assert_allclose(stored, np.array(rec.applied), atol=1e-6)
    # The shield corrected the random exploration on the ground: what was stored is not the
    # actor's own action on every step.
    assert np.any(np.abs(stored) < 1.0)


def test_buffer_action_applied_needs_sac(tmp_path: Path):
    with pytest.raises(ValueError, match="buffer_action"):
        train.train(tmp_path, algo="ppo", buffer_action="applied", timesteps=10)
    with pytest.raises(ValueError, match="algo"):
        train.train(tmp_path, algo="dqn", timesteps=10)


def test_evaluate_counts_what_the_mpc_does():
    ev = train.evaluate("mpc", num_envs=2, steps=400)
    paper = ev["paper"]
    # The MPC behind the shield: no contact, and 400 steps are 0.4 turns (its detour around the
    # sphere, at a quarter turn, is in the 10-20 s window).
    assert paper["collisions"] == 0 and paper["ground_contacts"] == 0
    assert paper["episodes_ended_early"] == 0 and 0.3 < paper["mean_turns"] < 0.5
    assert paper["tracking_rmse_after_10s"] < 1.0 and paper["corrected_share"] > 0
    assert ev["circle"]["corrected_share"] < 0.05  # only during the climb from the ground
    assert ev["circle"]["tracking_rmse_after_10s"] < 0.01
    targets = train.meets_targets(ev)
    assert targets["paper"] is False  # 0.4 turns is not the revolution


def test_a_short_run_learns(tmp_path: Path):
    """A hovering start next to the reference, shield on: a short PPO run flies closer to the
    reference than the untrained agent it started from (same seed, same evaluation)."""
    # The env's reward scale and a constant learning rate, which learn sooner than the defaults
    # on so short a budget; judged by the return (the untrained agent's episodes end off track).
    settings = {"start_position": [1.0, 0.0, 2.0], "obstacles": [], "tracking_scale": 0.5}
    kw = {"num_envs": 8, "eval_vehicles": 2, "hyperparameters": {"learning_rate": 3e-4}}
    untrained = train.train(tmp_path / "a", timesteps=512, **kw, **settings)
    trained = train.train(tmp_path / "b", timesteps=150_000, **kw, **settings)

    def score(summary):
        return summary["evaluation"]["circle"]["mean_return"]

    assert score(trained) > 2 * score(untrained)  # 116 against 26 here; at most 1000
    assert trained["training_safety"]["unsafe_steps"] == 0


def test_learning_rate_schedules_in_rl_zoo_notation():
    hp = train._schedules({"learning_rate": "lin_0.001", "clip_range": 0.2, "n_steps": 8})
    assert hp["learning_rate"](1.0) == pytest.approx(0.001)
    assert hp["learning_rate"](0.25) == pytest.approx(0.00025)
    assert hp["clip_range"] == 0.2 and hp["n_steps"] == 8
    with pytest.raises(ValueError, match="learning_rate"):
        train._schedules({"learning_rate": "cosine_0.001"})


def test_the_learning_curve_script_runs_and_resumes(tmp_path: Path):
    """examples/train_compare.py end to end on a tiny budget: runs, curves, table; a second call
    reads the finished runs instead of training them again."""
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[1]
    args = [sys.executable, str(root / "examples" / "train_compare.py"), "--out", str(tmp_path)]
    # One PPO rollout is 32 vehicles × 128 steps = 4096 steps: two curve points.
    args += ["--timesteps", "512", "--seeds", "0", "--eval-every", "2048"]
    res = subprocess.run(args, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    summary = json.loads((tmp_path / "compare.json").read_text())
    assert {"ppo_shield_on_seed0", "ppo_shield_off_seed0", "mpc"} <= set(summary)
    assert (tmp_path / "curves.png").stat().st_size > 10_000
    assert "| `mpc` |" in (tmp_path / "compare.md").read_text()
    curve = json.loads((tmp_path / "runs" / "ppo_shield_on_seed0" / "curve.json").read_text())
    assert [p["timesteps"] for p in curve] == [2048, 4096]
    stamp = (tmp_path / "runs" / "ppo_shield_on_seed0" / "model.zip").stat().st_mtime
    res = subprocess.run(args, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    assert (tmp_path / "runs" / "ppo_shield_on_seed0" / "model.zip").stat().st_mtime == stamp


def test_backends_are_named_and_a_missing_one_names_its_extra():
    import importlib.util

    from quadshield._extras import MissingDependency

    assert train.algorithms("sb3")["ppo"].__module__.startswith("stable_baselines3")
    with pytest.raises(ValueError, match="backend"):
        train.algorithms("tf")
    if importlib.util.find_spec("sbx") is None:
        with pytest.raises(MissingDependency, match=r"quadshield\[sbx\]"):
            train.algorithms("sbx")


def test_bad_budgets_and_unknown_cli_settings_are_named(tmp_path: Path):
    from quadshield.cli import main

    with pytest.raises(ValueError, match="timesteps"):
        train.train(tmp_path, timesteps=0)
    with pytest.raises(ValueError, match="eval_every"):
        train.train(tmp_path, timesteps=10, eval_every=-1)
    with pytest.raises(ValueError, match="num_envs"):
        main(["train", "--out", str(tmp_path), "--num-envs", "0", "--timesteps", "64"])
    with pytest.raises(quadshield.UnknownSettingError, match="seed"):
        main(["train", "--out", str(tmp_path), "--set", "seed=3"])


def test_evaluation_goes_on_when_vehicles_end_at_different_steps():
    """Hovering in place from noisy mid-air starts, each vehicle goes off track (0.5 m) when the
    reference has moved far enough from it, each at its own step: the ended vehicles are
    restarted and left out, the rest fly on (DISABLED autoreset would refuse otherwise)."""
    meta = {
        "env_id": quadshield.CIRCLE_TRACK,
        "env_kwargs": {"action_mode": "ctbr", "max_tracking_error": 0.5, "obstacles": []},
        "shield": True,
    }
    policy = train.TrainedPolicy(_Zero(), meta, None)
    scenario = {"start_position": [1.0, 0.0, 2.0], "start_noise": 0.15}
    ev = train.evaluate(policy, num_envs=6, steps=120, scenarios={"noisy": scenario})["noisy"]
    assert ev["episodes_ended_early"] == 6 and ev["collisions"] == 0


class _Zero:
    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.zeros((len(obs), 4), np.float32), None
