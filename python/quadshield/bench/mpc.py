"""Speed of the MPC: the engine against OSQP on the same QPs, and batched throughput.

``bench_mpc()`` flies the paper circle (no obstacle) from the paper's start (on the ground, 2 m below
the reference, with a seeded start offset) and measures, in one run:

- per horizon, the median wall time per vehicle and control step on one thread of
  ``_core.Mpc.compute`` on a batch of one: ``engine`` (the default: the unconstrained optimum when it
  satisfies the motor limits, Clarabel otherwise) and ``clarabel`` (Clarabel at every step);
- the same QPs (exported from the engine at each visited state) solved by OSQP through its Python
  package, set up once and then updated (``q``, ``l``, ``u``) and solved warm-started, as the paper's
  reference implementation did: only the ``update`` and ``solve`` calls are timed, at OSQP's
  default tolerances (1e-3) and at 1e-6 with polishing; the ratios OSQP / Clarabel;
- the batched throughput of ``batch`` vehicles on one thread and on all of rayon's threads, over
  ``steps // 4`` steps: during the climb from the paper's start (motors at their limits, Clarabel
  needed nearly every step), for the default and for Clarabel every step, and while tracking
  (started on the circle) for the default. The first call of each includes building its solvers.

Timing only; nothing is asserted. Run ``quadshield bench mpc`` (needs ``quadshield[bench]``).
"""

from __future__ import annotations

import os
import time
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from quadshield import _core

if TYPE_CHECKING:
    from quadshield._core import _EnvDict, _MpcDict

__all__ = ["bench_mpc", "format_summary"]

SCENARIO: _EnvDict = {"obstacles": [], "terminate_on_collision": False, "start_noise": 0.1}


def _batch(n: int, seed: int, num_threads: int | None = 1) -> _core.Batch:
    core = _core.Batch(n, "paper", SCENARIO, "disabled", num_threads)
    core.reset(seeds=np.arange(seed, seed + n, dtype=np.uint64))
    return core


def _osqp_problem(qp: dict[str, Any]):
    import scipy.sparse as sp

    P = sp.csc_matrix((qp["P_data"], qp["P_indices"], qp["P_indptr"]), shape=qp["P_shape"])
    A = sp.csc_matrix((qp["A_data"], qp["A_indices"], qp["A_indptr"]), shape=qp["A_shape"])
    lower = qp["b"].copy()
    lower[qp["zero_rows"] :] = -np.inf  # A z + s = b, s ∈ {0}ⁿ × R₊ᵐ  ⇔  l ≤ A z ≤ u
    return P, A, lower, qp["b"]


class _Osqp:
    """OSQP set up once on the first QP, then updated and warm-started."""

    def __init__(self, qp: dict[str, Any], **settings: Any):
        import osqp

        P, A, lower, upper = _osqp_problem(qp)
        self.solver = osqp.OSQP()
        self.solver.setup(P, qp["q"], A, lower, upper, verbose=False, **settings)
        self.first = True

    def solve(self, qp: dict[str, Any]) -> tuple[float, np.ndarray, str]:
        _, _, lower, upper = _osqp_problem(qp)
        t0 = time.perf_counter()
        if not self.first:
            self.solver.update(q=qp["q"], l=lower, u=upper)
        # A failed solve is counted by the caller (its status), not raised.
        res = self.solver.solve(raise_error=False)
        dt = time.perf_counter() - t0
        self.first = False
        return dt, np.asarray(res.x[:4]) + qp["u_hover"], str(res.info.status)


def _single(horizon: int, steps: int, seed: int, mode: str) -> dict[str, Any]:
    core = _batch(1, seed)
    settings = cast("_MpcDict", {"mode": mode, "horizon": horizon})
    engine = _core.Mpc(settings, num_threads=1)
    clarabel = _core.Mpc({**settings, "unconstrained_first": False}, num_threads=1)
    exporter = _core.Mpc(settings, num_threads=1)
    times: dict[str, list[float]] = {"engine": [], "clarabel": [], "osqp": [], "osqp_tight": []}
    osqp_solvers: dict[str, _Osqp] = {}
    worst = {"osqp": 0.0, "osqp_tight": 0.0}
    osqp_failed = {"osqp": 0, "osqp_tight": 0}
    for _ in range(steps):
        t0 = time.perf_counter()
        _, actions, _ = engine.compute(core)
        times["engine"].append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        inputs, _, _ = clarabel.compute(core)
        times["clarabel"].append(time.perf_counter() - t0)
        qp = exporter.export_qp(core, 0)
        for name, kw in (
            ("osqp", {}),
            ("osqp_tight", {"eps_abs": 1e-6, "eps_rel": 1e-6, "polishing": True}),
        ):
            if name not in osqp_solvers:
                osqp_solvers[name] = _Osqp(qp, **kw)
            dt, u, status = osqp_solvers[name].solve(qp)
            times[name].append(dt)
            if status != "solved":
                osqp_failed[name] += 1
            worst[name] = max(worst[name], float(np.abs(u - inputs[0]).max()))
        core.step(actions)
    med = {k: float(np.median(v)) * 1e3 for k, v in times.items()}
    return {
        "median_ms": med,
        "osqp_over_clarabel": med["osqp"] / med["clarabel"],
        "osqp_tight_over_clarabel": med["osqp_tight"] / med["clarabel"],
        "osqp_over_engine": med["osqp"] / med["engine"],
        "clarabel_fraction": engine.clarabel_solves / engine.solves,
        "engine_not_solved": int(engine.not_solved + clarabel.not_solved),
        "osqp_not_solved": osqp_failed,
        "max_input_difference_to_osqp": worst,
    }


def _throughput(horizon: int, n: int, steps: int, seed: int, mode: str) -> dict[str, Any]:
    """Vehicle-steps per second of `n` vehicles: during the climb from the paper's start (the
    motors at their limits, Clarabel nearly always needed) for both variants, and while tracking
    (started on the circle with seeded offsets of 2 cm) for the default."""
    rng = np.random.default_rng(seed)
    on_circle = np.zeros((n, 13))
    on_circle[:, 0:3] = (1.0, 0.0, 2.0) + rng.normal(0.0, 0.02, (n, 3))
    on_circle[:, 3] = 1.0
    out: dict[str, Any] = {}
    runs = [
        ("climb", variant, uf, label, threads)
        for variant, uf in (("engine", True), ("clarabel", False))
        for label, threads in (("1_thread", 1), ("all_threads", None))
    ] + [
        ("tracking", "engine", True, label, t)
        for label, t in (("1_thread", 1), ("all_threads", None))
    ]
    for phase, variant, uf, label, threads in runs:
        core = _batch(n, seed, None)
        if phase == "tracking":
            core.reset(states=on_circle)
        mpc_settings = cast(
            "_MpcDict", {"mode": mode, "horizon": horizon, "unconstrained_first": uf}
        )
        mpc = _core.Mpc(mpc_settings, num_threads=threads)
        total = 0.0
        for _ in range(steps):
            t0 = time.perf_counter()
            _, actions, _ = mpc.compute(core)
            total += time.perf_counter() - t0
            core.step(actions)
        out[f"{phase}_{variant}_{label}"] = {
            "threads": mpc.num_threads,
            "vehicle_steps_per_s": n * steps / total,
            "us_per_vehicle_step": total / (n * steps) * 1e6,
            "clarabel_fraction": mpc.clarabel_solves / mpc.solves,
        }
    return out


def bench_mpc(
    horizons: tuple[int, ...] = (20, 50),
    steps: int = 200,
    batch: int = 64,
    seed: int = 0,
    mode: str = "preview",
) -> dict[str, Any]:
    """Times the MPC (see the module documentation); returns a dict of the figures."""
    result: dict[str, Any] = {
        "mode": mode,
        "steps": steps,
        "batch": batch,
        "cpu_count": os.cpu_count(),
        "targets_ms": {"20": 0.5, "50": 1.5},
        "single_thread": {},
        "batched": {},
    }
    for h in horizons:
        result["single_thread"][str(h)] = _single(h, steps, seed, mode)
        result["batched"][str(h)] = _throughput(h, batch, max(1, steps // 4), seed, mode)
    return result


def format_summary(r: dict[str, Any]) -> str:
    """The figures of :func:`bench_mpc` as text."""
    lines = [f"MPC benchmark ({r['mode']} mode, {r['steps']} steps, {r['cpu_count']} CPUs)"]
    for h, s in r["single_thread"].items():
        m = s["median_ms"]
        lines.append(
            f"  N={h}: one thread, median ms per vehicle-step: engine {m['engine']:.4f} "
            f"(Clarabel on {100 * s['clarabel_fraction']:.0f}% of steps), Clarabel every step "
            f"{m['clarabel']:.3f}, OSQP warm {m['osqp']:.3f} (x{s['osqp_over_clarabel']:.2f}), "
            f"OSQP 1e-6+polish {m['osqp_tight']:.3f} (x{s['osqp_tight_over_clarabel']:.2f})"
        )
        for k, b in r["batched"][h].items():
            lines.append(
                f"    {r['batch']} vehicles, {k} ({b['threads']}): "
                f"{b['vehicle_steps_per_s']:.0f} vehicle-steps/s "
                f"({b['us_per_vehicle_step']:.1f} µs, Clarabel on "
                f"{100 * b['clarabel_fraction']:.0f}%)"
            )
    return "\n".join(lines)
