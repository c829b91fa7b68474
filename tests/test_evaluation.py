"""The one evaluation path (quadshield.evaluation) and the Python module graph around it."""

from __future__ import annotations

import ast
import math
from pathlib import Path

import gymnasium
import pytest

from quadshield import evaluation
from quadshield.envs import QuadVectorEnv
from quadshield.policies import HoverPolicy, RandomPolicy
from quadshield.shield import STATUS_NAMES

PACKAGE = Path(__file__).resolve().parents[1] / "python" / "quadshield"


def env(num_envs: int = 4, autoreset: str = "DISABLED", **settings) -> QuadVectorEnv:
    mode = getattr(gymnasium.vector.AutoresetMode, autoreset)
    return QuadVectorEnv(num_envs=num_envs, scenario="paper", autoreset_mode=mode, **settings)


def test_every_key_of_the_record_is_declared():
    m = evaluation.fly(HoverPolicy(e := env(shield=True)), e, 30, seed=0)
    assert set(m) == set(evaluation.METRICS)
    assert set(m["shield_statuses"]) == {n for c, n in STATUS_NAMES.items() if c}
    assert m["vehicle_steps"] == 4 * 30 and m["steps_flown"] == 30
    assert sum(m["shield_statuses"].values()) == m["vehicle_steps"]


def test_first_episodes_stop_counting_and_all_episodes_go_on():
    # Hovering 2 m below the reference with an off-track end at 1 m: every episode lasts one step.
    settings = {"action_mode": "ctbr", "max_tracking_error": 1.0, "obstacles": []}
    first = evaluation.fly(HoverPolicy(e := env(**settings)), e, 50, seed=0)
    assert first["episodes"] == first["episodes_ended_early"] == first["off_track"] == 4
    assert first["vehicle_steps"] == 4 and first["steps_flown"] == 1
    for autoreset in ("DISABLED", "NEXT_STEP"):
        e = env(autoreset=autoreset, **settings)
        every = evaluation.fly(HoverPolicy(e), e, 50, seed=0, episodes="all")
        # DISABLED: a masked reset before every step, 50 one-step episodes per vehicle;
        # NEXT_STEP: every other step is the reset step, which is not counted.
        per_vehicle = 50 if autoreset == "DISABLED" else 25
        assert every["episodes"] == every["vehicle_steps"] == 4 * per_vehicle
        assert every["mean_return"] < -9.0  # the crash penalty of the off-track end


def test_tracking_rmse_leaves_out_the_first_10_s():
    e = env(num_envs=2, action_mode="ctbr", obstacles=[])
    short = evaluation.fly(HoverPolicy(e), e, 200, seed=0)  # 10 s exactly: nothing after
    assert short["tracking_rmse_after_10s"] is None and short["tracking_rmse_all"] > 1.0
    e = env(num_envs=2, action_mode="ctbr", obstacles=[])
    longer = evaluation.fly(HoverPolicy(e), e, 201, seed=0)
    assert longer["tracking_rmse_after_10s"] == pytest.approx(
        math.dist([1.0, 0.0, 0.0], [math.cos(2 * math.pi * 201 * 0.05 / 50), math.sin(2 * math.pi * 201 * 0.05 / 50), 2.0]),
        abs=0.05,
    )  # fmt: skip


def test_unsafe_steps_are_the_cost_and_vehicles_are_counted_once():
    # Random motor inputs without the shield crash; each vehicle's first episode counts once.
    e = env(num_envs=16, shield=False)
    m = evaluation.fly(RandomPolicy(e, seed=0), e, 400, seed=0)
    assert m["unsafe_steps"] == m["collision_steps"] + m["ground_contact_steps"] > 0
    assert m["collisions"] + m["ground_contacts"] <= 16
    assert m["unsafe_per_1000"] == pytest.approx(1000 * m["unsafe_steps"] / m["vehicle_steps"])
    assert m["min_barrier"] is None and m["shield_statuses"] == {}


def test_bad_arguments_are_value_errors():
    e = env()
    with pytest.raises(ValueError, match="episodes"):
        evaluation.fly(HoverPolicy(e), e, 10, episodes="some")
    with pytest.raises(ValueError, match="steps"):
        evaluation.fly(HoverPolicy(e), e, 0)


def test_in_a_shared_airspace_contacts_and_arrivals_are_counted():
    from quadshield.mpc import MPCPolicy

    disabled = gymnasium.vector.AutoresetMode.DISABLED
    # The swap of 8: the MPC alone drives every vehicle into the middle.
    e = QuadVectorEnv(num_envs=8, scenario="swap", autoreset_mode=disabled)
    m = evaluation.fly(MPCPolicy(e), e, 400, seed=0)
    assert m["vehicle_collisions"] == 8 and m["min_separation"] < 0 and m["arrived"] == 0
    # Random goals flown alone: every vehicle arrives, none meets another.
    e = QuadVectorEnv(num_envs=8, scenario="airspace", airspace_size=1, autoreset_mode=disabled)
    m = evaluation.fly(MPCPolicy(e), e, 600, seed=5)
    assert m["arrived"] == 8 and m["vehicle_collisions"] == 0 and m["min_separation"] is None
    assert evaluation.meets_targets({"airspace": m}) == {"airspace": True}
    assert not evaluation.meets_targets({"airspace": {**m, "arrived": 7}})["airspace"]


def _imports(path: Path) -> set[str]:
    """The quadshield modules `path` imports, at any depth (lazy imports included)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        else:
            continue
        found |= {n for n in names if n.startswith("quadshield.")}
    return found


def _modules() -> dict[str, set[str]]:
    mods = {}
    for path in PACKAGE.rglob("*.py"):
        rel = path.relative_to(PACKAGE.parent).with_suffix("")
        name = ".".join(rel.parts).removesuffix(".__init__")
        mods[name] = path
    return {m: {i for i in _imports(p) if i in mods and i != m} for m, p in mods.items()}


def test_the_python_modules_import_without_a_cycle():
    graph = _modules()
    state: dict[str, int] = {}

    def visit(m: str, path: list[str]) -> None:
        state[m] = 1
        for dep in graph[m]:
            if dep == "quadshield":  # the package's __init__ re-exports; it imports no command
                continue
            assert state.get(dep) != 1, f"import cycle: {' -> '.join([*path, m, dep])}"
            if dep not in state:
                visit(dep, [*path, m])
        state[m] = 2

    for m in graph:
        if m not in state:
            visit(m, [])


def test_no_command_but_bench_imports_the_bench():
    graph = _modules()
    for m, deps in graph.items():
        if m.startswith("quadshield.bench") or m == "quadshield.cli":
            continue
        assert not any(d.startswith("quadshield.bench") for d in deps), m


def test_the_evaluation_record_is_the_one_every_command_uses():
    graph = _modules()
    for m in ("quadshield.train", "quadshield.rllib", "quadshield.sweep", "quadshield.paper",
              "quadshield.bench.matrix"):  # fmt: skip
        assert "quadshield.evaluation" in graph[m], m
