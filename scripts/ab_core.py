"""Interleaved A/B timing of two builds of the engine through the bindings, in one process.

    python scripts/ab_core.py --base OTHER/_core.abi3.so [--out ab.json] [--only airspace]

``main`` is the installed ``quadshield._core``; ``base`` another build of it, for example the
previous commit's: ``git worktree add ../base HEAD~1``, ``(cd ../base && maturin build --release
-o /tmp/w)``, then unzip ``quadshield/_core.abi3.so`` from the wheel. Both step the same batches
with the same actions in short alternating blocks (15 rounds, the order swapped every round);
only ``Batch.step`` is timed; the medians per vehicle-step and their ratio are printed. On a
shared machine this is the fair comparison: both builds meet the same load.
"""

import argparse
import importlib.util
import json
import statistics
import time

import numpy as np

from quadshield import _core as main_core
from quadshield.bench.airspace import settings_of

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--base", required=True, help="the other build's _core shared library")
ap.add_argument("--out", default=None, help="write the figures as JSON")
ap.add_argument("--only", default="", help="only the cases whose name contains this")
args = ap.parse_args()
spec = importlib.util.spec_from_file_location("quadshield_base._core", args.base)
base_core = importlib.util.module_from_spec(spec)
spec.loader.exec_module(base_core)


def block(core, acts, calls):
    t0 = time.perf_counter()
    for a in acts[:calls]:
        core.step(a)
    return (time.perf_counter() - t0) / calls


def make(mod, n, settings, shield, threads=None, autoreset="next_step"):
    b = mod.Batch(n, "paper", dict(settings), autoreset, threads, shield)
    b.reset(seeds=np.arange(n, dtype=np.uint64))
    return b


out = {}
rng = np.random.default_rng(0)
cases = [
    ("env N=1", 1, {"obstacles": []}, None, 4000),
    ("env N=64", 64, {"obstacles": []}, None, 2000),
    ("env N=1024", 1024, {"obstacles": []}, None, 300),
    ("env N=4096", 4096, {"obstacles": []}, None, 80),
    (
        "shield default, random, 8 spheres, N=4096",
        4096,
        {
            "obstacle_field": {"count_min": 8, "count_max": 8},
            "start_position": [1.0, 0.0, 2.0],
            "start_noise": 0.3,
        },
        {},
        20,
    ),
    (
        "shield default, hover, 8 spheres, N=4096",
        4096,
        {
            "obstacle_field": {"count_min": 8, "count_max": 8},
            "start_position": [1.0, 0.0, 2.0],
            "start_noise": 0.3,
        },
        {},
        20,
    ),
    (
        "robust shield, random, realistic preset, 8 spheres, N=1024",
        1024,
        {
            "obstacle_field": {"count_min": 8, "count_max": 8},
            "start_position": [1.0, 0.0, 2.0],
            "start_noise": 0.3,
            "disturbance": "realistic",
        },
        {},
        6,
    ),
    # Shared airspaces as `quadshield bench airspace` flies them (hover thrust, random roll and
    # pitch rates), unshielded, on one thread and on two, NEXT_STEP and (as the bench) SAME_STEP
    # autoreset; K = 1 is the independent step.
    *(
        (
            f"airspace K={k}, unshielded, {t} thread{'s' * (t > 1)}{m}",
            4096,
            settings_of(k),
            None,
            40,
            t,
            a,
        )
        for a, m in (("next_step", ""), ("same_step", ", same_step"))
        for t in (1, 2)
        for k in (1, 1024, 4096)
    ),
]


def actions(name, n, calls):
    if "hover" in name:
        return [np.full((n, 4), -0.75, np.float32) for _ in range(calls)]
    if "airspace" in name:
        acts = [np.zeros((n, 4), np.float32) for _ in range(calls)]
        for a in acts:
            a[:, 1:3] = rng.uniform(-0.2, 0.2, (n, 2))
        return acts
    return [rng.uniform(-1, 1, (n, 4)).astype(np.float32) for _ in range(calls)]


for name, n, settings, shield, calls, *threads in cases:
    if args.only not in name:
        continue
    acts = actions(name, n, calls)
    res = {"main": [], "base": []}
    for r in range(15):
        for label, mod in (
            (("main", main_core), ("base", base_core))
            if r % 2 == 0
            else (("base", base_core), ("main", main_core))
        ):
            b = make(mod, n, settings, shield, *threads)
            block(b, acts, min(5, calls))  # warm up
            res[label].append(block(b, acts, calls) / n)
    m, b = statistics.median(res["main"]), statistics.median(res["base"])
    out[name] = {
        "main_ns_per_vehicle_step": m * 1e9,
        "base_ns_per_vehicle_step": b * 1e9,
        "main_over_base": m / b,
        "main_iqr": [float(np.percentile(res["main"], q) * 1e9) for q in (25, 75)],
        "base_iqr": [float(np.percentile(res["base"], q) * 1e9) for q in (25, 75)],
    }
    print(
        f"{name:48s} main {m * 1e9:8.1f} ns  base {b * 1e9:8.1f} ns  ratio {m / b:.3f}  "
        f"IQR main {out[name]['main_iqr'][0]:.1f}-{out[name]['main_iqr'][1]:.1f} base {out[name]['base_iqr'][0]:.1f}-{out[name]['base_iqr'][1]:.1f}",
        flush=True,
    )
if args.out:
    with open(args.out, "w") as f:
        json.dump(out, f, indent=1)
