"""Guards of learning behind the shield: the training defaults leave no margin that holds an
agent, and a brief default run leaves the ground (docs/training.md, "Guards")."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import gymnasium
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from quadshield import evaluation, train  # noqa: E402
from quadshield.envs import QuadVectorEnv  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def _traps():
    spec = importlib.util.spec_from_file_location(
        "train_traps", ROOT / "examples" / "train_traps.py"
    )
    module = importlib.util.module_from_spec(spec)
    sys.modules["train_traps"] = module
    spec.loader.exec_module(module)
    return module


def test_no_margin_holds_a_vehicle_under_the_training_defaults():
    """Held under the ceiling, on the ground or at the sphere, a vehicle's episode ends early with
    the crash penalty and pays for every step off the reference; under the previous release's
    settings the ground and the sphere held it for the whole episode at no cost."""
    traps = _traps()
    rows = {(r["trap"], r["settings"]): r for r in traps.trap_table(None)}
    for trap in ("ceiling", "ground", "sphere"):
        now = rows[(trap, "current")]
        assert now["end"] == "off track" and now["steps"] < 1000, trap
        assert now["return_per_step"] < -0.05, trap
    for trap in ("ground", "sphere"):
        before = rows[(trap, "previous")]
        assert before["end"] == "time" and before["return"] > -1.0, trap


def test_a_brief_default_run_leaves_the_ground(tmp_path: Path):
    """The first third of the default run (2 M steps, the default learning-rate schedule's first
    third): the agent flies at the circle's altitude, not at a margin. A trapped agent (the ground
    margin at 0.05 m, the ceiling at 6 m) fails both checks. At 2 M steps of the default run,
    the 10 seeds of the sweep in docs/training.md flew the circle at 0.032-0.070 m."""
    train.train(
        tmp_path,
        timesteps=2_000_000,
        eval_vehicles=1,
        checkpoint_every=0,
        # The default schedule (3e-4 decaying linearly to 0 over 6 M steps) over its first 2 M.
        hyperparameters={"learning_rate": "lin_0.0003_0.0002"},
    )
    policy = train.load_policy(tmp_path)
    kwargs = policy.env_kwargs(obstacles=[], max_tracking_error=None, start_noise=0.0)
    env = QuadVectorEnv(
        num_envs=1,
        scenario="paper",
        autoreset_mode=gymnasium.vector.AutoresetMode.DISABLED,
        **kwargs,
    )
    z: list[float] = []
    m = evaluation.fly(
        policy, env, 1000, seed=0, on_step=lambda info, c: z.append(env.states[0, 2])
    )
    altitude_error = float(np.mean(np.abs(np.array(z[200:]) - 2.0)))  # after the first 10 s
    assert altitude_error <= 0.2, altitude_error
    assert m["corrected_share"] <= 0.5, m["corrected_share"]
