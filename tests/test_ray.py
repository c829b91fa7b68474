"""Ray: `quadshield sweep` (Tune trials, interruption and resume, the statistics over seeds) and
`quadshield train --backend rllib` (RLlib PPO on the Rust batch). Skipped without the `ray`
extra (scripts/test.sh runs them in .venv-ray, with RLlib's Gymnasium 1.2.2)."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

ray = pytest.importorskip("ray")
pytest.importorskip("ray.rllib")
pytest.importorskip("ray.tune")
pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

import quadshield  # noqa: E402
from quadshield import sweep  # noqa: E402

#: A trial small enough for CI: 4 vehicles, one SB3 rollout, a short bench.
TINY = dict(
    timesteps=512, num_envs=4, curve_points=2, curve_vehicles=2, eval_vehicles=4, eval_steps=100
)


def _runs(out: Path) -> dict[str, int]:
    """How many times each trial trained (the `train` lines of its runs.log)."""
    logs = (out / "trials").glob("*/runs.log")
    return {p.parent.name: p.read_text().split().count("train") for p in logs}


def _finished(out: Path) -> set[str]:
    return {p.parent.name for p in (out / "trials").glob("*/result.json")}


def _sweep_cmd(out: Path, *extra: str) -> list[str]:
    return [
        sys.executable, "-m", "quadshield.cli", "sweep", "--out", str(out),
        "--grid", '{"shield": [false, true]}', "--seeds", "2", "--num-cpus", "2",
        "--timesteps", "1024", "--num-envs", "4", "--curve-points", "2",
        "--eval-vehicles", "4", "--eval-steps", "100", "--max-concurrent", "1", *extra,
    ]  # fmt: skip


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["sigint", "sigterm"])
def test_sweep_interrupted_then_resumed_redoes_no_finished_trial(tmp_path, sig):
    # Runs before any test starts a Ray here: the sweep's process starts its own.
    out = tmp_path / "sweep"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(
        _sweep_cmd(out), env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT
    )
    try:
        deadline = time.monotonic() + 180
        while not _finished(out) and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.1)
        assert _finished(out), proc.communicate(timeout=60)[0].decode()[-3000:]
        proc.send_signal(sig)  # Ctrl-C (Tune stops and saves its state) or a kill
        log = proc.communicate(timeout=120)[0].decode()
    finally:
        if proc.poll() is None:
            proc.kill()
    before = _finished(out)
    assert 1 <= len(before) < 4, log[-3000:]
    assert proc.returncode != 0, log[-3000:]  # incomplete: it says so
    runs_before = _runs(out)
    done = subprocess.run(
        _sweep_cmd(out, "--resume"), env=env, capture_output=True, text=True, timeout=240
    )
    assert done.returncode == 0, (done.stdout + done.stderr)[-3000:]
    assert "sweep: resuming" in done.stdout
    assert len(_finished(out)) == 4
    runs = _runs(out)
    for key in before:
        assert runs[key] == 1, (key, runs)  # finished before: not run again
    for key in set(runs) - before:
        assert runs[key] >= runs_before.get(key, 0)
    assert len(json.loads((out / "results.json").read_text())) == 4


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def test_sweep_2x2_statistics_and_curves(local_ray, tmp_path):
    out = tmp_path / "sweep"
    result = sweep.run_sweep(out, grid={"shield": [False, True]}, seeds=2, **TINY)
    assert result["complete"]
    assert len(result["rows"]) == 4
    assert all(n == 1 for n in _runs(out).values()) and len(_runs(out)) == 4
    summary = json.loads((out / "summary.json").read_text())
    assert sorted(s["config"]["shield"] for s in summary) == [False, True]
    for s in summary:
        assert s["seeds"] == [0, 1]
        col = s["columns"]["circle_mean_return"]
        assert col["n"] == 2 and math.isfinite(col["mean"]) and math.isfinite(col["ci95"])
        assert "train_unsafe_steps_per_1000" in s["columns"]
    on = next(s for s in summary if s["config"]["shield"])
    assert on["columns"]["bench_corrected_share"]["mean"] > 0
    assert "±" in (out / "summary.md").read_text()
    seeds = (out / "seeds.md").read_text().splitlines()
    assert "targets met" in seeds[0] and len(seeds) == 2 + 4  # header, rule, 2 × 2 trials
    assert (out / "curves.png").stat().st_size > 1000
    # Every trial's agent is bench-loadable and its run folder complete.
    for row in result["rows"]:
        run = out / "trials" / row["trial"] / "run"
        for name in ("meta.json", "training_safety.json", "curve.json", "evaluation.json"):
            assert (run / name).exists()


def test_aggregate_is_the_t_interval_over_seeds():
    rows = [{"shield": True, "seed": s, "x": v} for s, v in enumerate([1.0, 2.0, 3.0, 6.0])]
    rows.append({"shield": False, "seed": 0, "x": 5.0})
    by = {s["config"]["shield"]: s for s in sweep.aggregate(rows, ["shield", "seed"])}
    x = np.array([1.0, 2.0, 3.0, 6.0])
    assert by[True]["columns"]["x"]["mean"] == pytest.approx(3.0)
    half = 3.182 * x.std(ddof=1) / 2.0  # t(0.975, 3 df)
    assert by[True]["columns"]["x"]["ci95"] == pytest.approx(half)
    assert math.isnan(by[False]["columns"]["x"]["ci95"])  # one seed: no interval
    assert len(sweep.expand_grid({"algo": ["ppo", "sac"], "shield": [False, True]}, 3)) == 12


@pytest.mark.parametrize("shield", [False, True], ids=["shield-off", "shield-on"])
@pytest.mark.parametrize("env_id", [quadshield.CIRCLE_TRACK, quadshield.OBSTACLE_FIELD])
def test_rllib_ppo_two_iterations(local_ray, tmp_path, env_id, shield):
    from ray.rllib.core.rl_module.rl_module import RLModule

    from quadshield.rllib import train_rllib
    from quadshield.train import SafetyCounter, load_policy

    out = tmp_path / "rllib"
    summary = train_rllib(
        env_id,
        shield=shield,
        timesteps=256,
        seed=3,
        out=out,
        num_env_runners=1,
        num_envs=4,
        hyperparameters={"rollout_fragment_length": 32, "num_epochs": 1},
    )
    meta = json.loads((out / "meta.json").read_text())
    assert meta["iterations"] == 2 and meta["backend"] == "rllib" and meta["timesteps_flown"] >= 256
    safety = json.loads((out / "training_safety.json").read_text())
    assert set(safety) == {"timesteps", "shield", *SafetyCounter().summary()}
    assert safety["vehicle_steps"] >= 256
    assert (safety["shield_interventions"] > 0) == shield
    assert summary["evaluation"]["circle"]["vehicles"] == 16
    # The exported actor is RLlib's: the same action-distribution inputs as the module.
    policy = load_policy(out)
    module = RLModule.from_checkpoint(
        out / "rllib_checkpoint" / "learner_group" / "learner" / "rl_module" / "default_policy"
    )
    import torch

    obs = np.random.default_rng(0).normal(size=(5, policy.model.layers[0][0].shape[1]))
    with torch.no_grad():
        ref = module.forward_inference({"obs": torch.as_tensor(obs, dtype=torch.float32)})
    np.testing.assert_allclose(
        policy.model.forward(obs), ref["action_dist_inputs"].numpy(), rtol=1e-5, atol=1e-5
    )
    env = policy.make_env(num_envs=3)
    obs, _ = env.reset(seed=0)
    action, _ = policy.predict(obs)
    assert action.shape == (3, 4) and np.all(np.abs(action) <= 1.0)


def test_rllib_policy_runs_in_the_bench(local_ray, tmp_path):
    from quadshield.cli import main

    out = tmp_path / "rllib"
    assert main(
        [
            "train", "--backend", "rllib", "--out", str(out), "--timesteps", "128",
            "--num-envs", "4", "--env-runners", "0", "--no-progress",
        ]
    ) == 0  # fmt: skip
    bench = tmp_path / "bench"
    assert main(
        [
            "bench", "--policies", f"sb3:{out}", "--shield", "on", "--scenarios", "paper",
            "--num-envs", "2", "--steps", "20", "--no-progress", "--out", str(bench),
        ]
    ) == 0  # fmt: skip
    rows = json.loads((bench / "bench.json").read_text())["rows"]
    assert rows[0]["policy"] == f"sb3:{out}" and rows[0]["vehicle_steps"] == 40


def test_sweep_trains_rllib_trials(local_ray, tmp_path):
    out = tmp_path / "sweep"
    result = sweep.run_sweep(out, grid={"backend": ["rllib"], "shield": [True]}, seeds=1, **TINY)
    assert result["complete"] and len(result["rows"]) == 1
    row = result["rows"][0]
    meta = json.loads((out / "trials" / row["trial"] / "run" / "meta.json").read_text())
    assert meta["backend"] == "rllib" and meta["num_env_runners"] == 0
    assert row["bench_corrected_share"] > 0
