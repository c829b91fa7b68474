"""Environment throughput from Python: the Rust batch against SyncVectorEnv over plain NumPy.

Measured in one run so that the ratio is fair on a shared, noisy machine: for each N, repeated timed
blocks of `step` calls with fixed random actions; medians are reported.
"""

from __future__ import annotations

import statistics
import time
from typing import Any

import gymnasium
import numpy as np

from quadshield.bench.numpy_env import NumpyQuadEnv
from quadshield.envs import QuadVectorEnv


def _median_step_seconds(step, actions: np.ndarray, calls: int, blocks: int) -> float:
    step(actions)  # warm up
    samples = []
    for _ in range(blocks):
        t0 = time.perf_counter()
        for _ in range(calls):
            step(actions)
        samples.append((time.perf_counter() - t0) / calls)
    return statistics.median(samples)


def measure(
    sizes: tuple[int, ...] = (1, 64, 1024, 4096),
    vehicle_steps: int = 2_000_000,
    baseline_vehicle_steps: int = 20_000,
    blocks: int = 7,
    seed: int = 0,
    num_threads: int | None = None,
) -> list[dict[str, Any]]:
    """One row per N: Rust env steps/s, core-call steps/s, µs per call, NumPy baseline, ratio."""
    rows = []
    rng = np.random.default_rng(seed)
    for n in sizes:
        env = QuadVectorEnv(
            num_envs=n, obstacles=[], terminate_on_collision=False, num_threads=num_threads
        )
        env.reset(seed=seed)
        actions = rng.uniform(-1, 1, (n, 4)).astype(np.float32)
        calls = max(vehicle_steps // (n * blocks), 20)
        t_env = _median_step_seconds(env.step, actions, calls, blocks)
        t_core = _median_step_seconds(env.core.step, actions, calls, blocks)
        base = gymnasium.vector.SyncVectorEnv([NumpyQuadEnv for _ in range(n)])
        base.reset(seed=seed)
        base_calls = max(baseline_vehicle_steps // (n * blocks), 3)
        t_base = _median_step_seconds(base.step, actions, base_calls, blocks)
        rows.append(
            {
                "num_envs": n,
                "env_steps_per_s": n / t_env,
                "core_steps_per_s": n / t_core,
                "env_us_per_call": t_env * 1e6,
                "core_us_per_call": t_core * 1e6,
                "numpy_sync_steps_per_s": n / t_base,
                "speedup_vs_numpy": t_base / t_env,
            }
        )
    return rows


def format_table(rows: list[dict[str, Any]]) -> str:
    lines = [
        "| N | env steps/s | µs per env.step | core steps/s | µs per core.step "
        "| NumPy SyncVectorEnv steps/s | speed-up |",
        "|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r['num_envs']} | {r['env_steps_per_s']:.3g} | {r['env_us_per_call']:.2f} "
            f"| {r['core_steps_per_s']:.3g} | {r['core_us_per_call']:.2f} "
            f"| {r['numpy_sync_steps_per_s']:.3g} | {r['speedup_vs_numpy']:.0f}× |"
        )
    return "\n".join(lines)
