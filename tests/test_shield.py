"""The shield's contract from Python (issue 4): settings, info columns, the standalone Shield, and
zero collisions in fact — the paper scenario with the MPC, obstacle fields with a random policy,
a PD tracking controller and the MPC."""

from __future__ import annotations

import numpy as np
import pytest

from quadshield import _core
from quadshield.shield import (
    SHIELD_INFO_KEYS,
    STATUS_NAMES,
    Shield,
    ShieldSettings,
    shield_settings_dict,
)

FIELD = {"obstacle_field": {"count_min": 1, "count_max": 8}}
PARAMS = _core.resolve_params()


def rotation(q: np.ndarray) -> np.ndarray:
    """Body→world rotation matrices (N, 3, 3) of unit quaternions (N, 4), scalar first."""
    s, a, b, c = q.T
    d = s * s - (a * a + b * b + c * c)
    return np.stack(
        [
            np.stack([d + 2 * a * a, 2 * (a * b - s * c), 2 * (a * c + s * b)], -1),
            np.stack([2 * (a * b + s * c), d + 2 * b * b, 2 * (b * c - s * a)], -1),
            np.stack([2 * (a * c - s * b), 2 * (b * c + s * a), d + 2 * c * c], -1),
        ],
        -2,
    )


def reference(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The default circle: radius 1 about the origin at z = 2, one turn in 50 s."""
    w = 2 * np.pi / 50.0
    ph = w * t
    pos = np.stack([np.cos(ph), np.sin(ph), np.full_like(ph, 2.0)], -1)
    vel = np.stack([-w * np.sin(ph), w * np.cos(ph), np.zeros_like(ph)], -1)
    return pos, vel


def pd_actions(states: np.ndarray, t: np.ndarray, kp: float = 16.0, kd: float = 8.0) -> np.ndarray:
    """A PD position tracking controller with a geometric attitude loop: normalised actions."""
    p = PARAMS
    dt, g, m = 0.05, p["gravity"], p["mass"]
    rot = rotation(states[:, 3:7])
    vel = np.einsum("nij,nj->ni", rot, states[:, 7:10])
    w = states[:, 10:13]
    r_ref, v_ref = reference(t)
    f = kp * (r_ref - states[:, :3]) + kd * (v_ref - vel)
    f[:, 2] = np.maximum(f[:, 2] + g, 0.1 * g)
    horiz = np.linalg.norm(f[:, :2], axis=1)
    limit = f[:, 2] * np.tan(0.5)
    scale = np.where(horiz > limit, limit / np.maximum(horiz, 1e-12), 1.0)
    f[:, :2] *= scale[:, None]
    n = rot[:, :, 2]
    n_des = f / np.linalg.norm(f, axis=1, keepdims=True)
    sum_u = m * np.maximum((f * n).sum(1), 0.0) / p["k_thrust"]
    cross = np.cross(n, n_des)
    sin = np.linalg.norm(cross, axis=1)
    angle = np.arctan2(sin, (n * n_des).sum(1))
    err = cross * (angle / np.maximum(sin, 1e-12))[:, None]
    err_b = np.einsum("nji,nj->ni", rot, err)
    pole = 0.5
    k_att, k_rate = (1 - pole) ** 2 / dt**2, (1 - pole) * (1.5 + 0.5 * pole) / dt
    alpha = np.stack(
        [
            k_att * err_b[:, 0] - k_rate * w[:, 0],
            k_att * err_b[:, 1] - k_rate * w[:, 1],
            -k_rate * w[:, 2],
        ],
        -1,
    )
    j = np.asarray(p["inertia"])
    tau = alpha * j + np.cross(w, w * j)
    lk = p["arm_length"] * p["k_thrust"]
    a_, b_, c_ = tau[:, 0] / lk, tau[:, 1] / lk, tau[:, 2] / p["k_moment"]
    s4 = sum_u / 4
    u = np.stack(
        [s4 - b_ / 2 + c_ / 4, s4 + a_ / 2 - c_ / 4, s4 + b_ / 2 + c_ / 4, s4 - a_ / 2 - c_ / 4],
        -1,
    )
    lo, hi = p["motor_min"], p["motor_max"]
    return (2 * (np.clip(u, lo, hi) - lo) / (hi - lo) - 1).astype(np.float32)


def run_field(policy: str, n: int, steps: int, shield, seed: int, start=None) -> dict[str, float]:
    settings = dict(FIELD)
    if start is not None:
        settings.update(start_position=start, start_noise=0.3)
    b = _core.Batch(n, "obstacle_field", settings, shield=shield)
    b.reset(seeds=np.arange(n, dtype=np.uint64) + 1000 * seed)
    rng = np.random.default_rng(seed)
    mpc = _core.Mpc({"mode": "preview"}) if policy == "mpc" else None
    out = dict(steps=0, collisions=0, ground=0, intervened=0, relaxed=0, min_barrier=np.inf)
    lo, hi = PARAMS["motor_min"], PARAMS["motor_max"]
    for _ in range(steps):
        if policy == "random":
            a = rng.uniform(-1, 1, (n, 4)).astype(np.float32)
        elif policy == "pd":
            a = pd_actions(b.states, b.episode_steps * 0.05)
        else:
            a = mpc.compute(b)[1]
        _, _, _, _, info = b.step(a)
        live = ~info["was_reset"]
        out["steps"] += int(live.sum())
        out["collisions"] += int(info["collision"][live].sum())
        out["ground"] += int(info["ground_contact"][live].sum())
        if shield is not None:
            out["intervened"] += int(info["shield_intervened"][live].sum())
            out["relaxed"] += int((info["shield_status"][live] >= 3).sum())
            u = info["applied_input"][live]
            assert np.all((u >= lo - 1e-12) & (u <= hi + 1e-12))
            out["min_barrier"] = min(out["min_barrier"], float(info["barrier_min"][live].min()))
    return out


def test_settings_mirror_the_engine():
    assert ShieldSettings().to_dict() == _core.shield_defaults()
    assert ShieldSettings.paper().to_dict() == _core.shield_defaults("paper")
    assert set(ShieldSettings().to_dict()) == set(_core.SHIELD_SETTING_KEYS)
    s = ShieldSettings(tilt_max=0.4, solver="clarabel")
    assert ShieldSettings.from_dict(s.to_dict()) == s
    assert s.validate() is s
    assert shield_settings_dict(True) == {}
    assert shield_settings_dict(False) is None and shield_settings_dict(None) is None
    assert shield_settings_dict(s) == s.to_dict()
    assert s.replace(rate_max=None).rate_max is None


@pytest.mark.parametrize(
    ("settings", "key"),
    [
        ({"sphere_gains": [-1.0, 1.0]}, "sphere_gains"),
        ({"sphere_gains": [1.0]}, "sphere_gains"),
        ({"tilt_max": 2.0}, "tilt_max"),
        ({"rate_max": 0.0}, "rate_max"),
        ({"lookahead_time": -0.1}, "lookahead_time"),
        ({"solver": "osqp"}, "solver"),
        ({"on_infeasible": "pray"}, "on_infeasible"),
        ({"slack_penalty": float("nan")}, "slack_penalty"),
        ({"not_a_setting": 1}, "not_a_setting"),
    ],
)
def test_bad_settings_raise_value_error_naming_the_key(settings, key):
    with pytest.raises(ValueError, match=key):
        _core.Batch(2, "paper", {}, shield=settings)
    with pytest.raises(ValueError, match=key):
        Shield(settings=settings)


@pytest.mark.parametrize(
    ("settings", "key"),
    [
        ({"ground": "yes"}, "shield.ground"),
        ({"sphere_margin": "big"}, "shield.sphere_margin"),
        ({"tilt_gains": 2.0}, "shield.tilt_gains"),
        ({"solver": 1}, "shield.solver"),
        ({"rate_max": [3.0]}, "shield.rate_max"),
    ],
)
def test_settings_of_the_wrong_type_raise_type_error_naming_the_key(settings, key):
    with pytest.raises(TypeError, match=key):
        _core.Batch(2, "paper", {}, shield=settings)


def test_bad_dataclass_settings_raise_clear_errors():
    with pytest.raises(ValueError, match="tilt_gains"):
        ShieldSettings(tilt_gains=(-1.0, 2.0)).validate()
    with pytest.raises(ValueError, match="nope"):
        ShieldSettings.from_dict({"nope": 1})
    with pytest.raises(ValueError, match="obstacles"):
        Shield(obstacles=[((0.0, 0.0, 1.0), -0.5)])
    with pytest.raises(TypeError, match="shield"):
        shield_settings_dict(3)


def test_info_columns_with_and_without_shield():
    for shield in (None, {}):
        b = _core.Batch(8, "obstacle_field", FIELD, shield=shield)
        b.reset(seeds=np.arange(8, dtype=np.uint64))
        a = np.random.default_rng(0).uniform(-1, 1, (8, 4)).astype(np.float32)
        _, _, _, _, info = b.step(a)  # NEXT_STEP: the first step after reset steps
        _, _, _, _, info = b.step(a)
        cols = list(SHIELD_INFO_KEYS)
        if shield is None:
            # Without a shield the batch reports no shield columns at all.
            assert not any(c in info for c in cols)
            continue
        # Exactly the declared columns, one entry per vehicle each.
        assert {k for k in info if k.startswith("shield_") or k == "barrier_min"} == set(cols)
        for c in cols:
            three = c in ("shield_estimate", "shield_angular")
            assert info[c].shape == ((8, 3) if three else (8,))
        # Without disturbance the robust elements are idle and the true barrier is the one seen.
        for c in (
            "shield_estimate",
            "shield_angular",
            "shield_margin",
            "shield_mass",
            "shield_push",
        ):
            assert not info[c].any(), c
        np.testing.assert_array_equal(info["barrier_true"], info["barrier_min"])
        assert info["shield_intervened"].dtype == np.bool_
        assert info["shield_status"].dtype == np.uint8
        assert np.all(np.isin(info["shield_status"], [1, 2, 3, 4, 5, 6]))
        assert set(STATUS_NAMES) == {0, 1, 2, 3, 4, 5, 6}
        # The applied input is what the shield chose, within the motor limits.
        assert np.all(info["applied_input"] >= PARAMS["motor_min"])
        assert np.all(info["applied_input"] <= PARAMS["motor_max"])


def test_standalone_shield_matches_the_batch_shield():
    spheres = [((0.0, 1.0, 2.0), 0.5), ((0.5, -0.5, 1.5), 0.3)]
    n = 64
    settings = {"obstacles": spheres, "start_position": [0.3, 0.4, 1.8], "start_noise": 0.3}
    b = _core.Batch(n, "paper", settings, autoreset_mode="disabled", shield={})
    b.reset(seeds=np.arange(n, dtype=np.uint64))
    rng = np.random.default_rng(1)
    shield = Shield(obstacles=spheres)
    for _ in range(20):
        x = b.states
        a = rng.uniform(-1, 1, (n, 4)).astype(np.float32)
        safe, info = shield.filter(x, a)
        assert safe.dtype == np.float32 and safe.shape == (n, 4)
        assert np.all(np.abs(safe) <= 1.0)
        _, _, _, _, binfo = b.step(a)
        np.testing.assert_allclose(info["applied_input"], binfo["applied_input"], atol=1e-9)
        np.testing.assert_array_equal(info["shield_status"], binfo["shield_status"])
    # A single state.
    s1, i1 = shield.filter(b.states[0], np.zeros(4))
    assert s1.shape == (4,) and s1.dtype == np.float64
    assert np.ndim(i1["shield_status"]) == 0 and i1["applied_input"].shape == (4,)
    with pytest.raises(ValueError, match="action"):
        shield.filter(b.states, np.zeros((n, 3)))
    with pytest.raises(ValueError):
        shield.filter(b.states[0], np.zeros((1, 4)))


def test_standalone_shield_keeps_actions_within_limits_on_wild_inputs():
    rng = np.random.default_rng(2)
    n = 2000
    x = np.zeros((n, 13))
    x[:, :3] = rng.uniform(-3, 3, (n, 3)) + [0, 0, 2]
    q = rng.normal(size=(n, 4))
    x[:, 3:7] = q / np.linalg.norm(q, axis=1, keepdims=True)
    x[:, 7:10] = rng.uniform(-4, 4, (n, 3))
    x[:, 10:13] = rng.uniform(-10, 10, (n, 3))
    a = rng.uniform(-3, 3, (n, 4))  # out of range: clipped first
    spheres = [((rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(1, 3)), 0.4) for _ in range(8)]
    for solver in ("dense", "clarabel"):
        m = n if solver == "dense" else 200
        safe, info = Shield(spheres, ShieldSettings(solver=solver)).filter(x[:m], a[:m])
        assert np.all(np.abs(safe) <= 1.0)
        assert np.all(info["applied_input"] >= PARAMS["motor_min"])
        assert np.all(info["applied_input"] <= PARAMS["motor_max"])
        assert np.all(info["shield_status"] >= 1)
        assert np.all(info["shield_slack"][info["shield_status"] != 3] == 0)


def test_paper_scenario_mpc_with_shield_never_enters_and_completes_the_circle():
    for shield in (None, {}):
        b = _core.Batch(
            1, "paper", {"terminate_on_collision": False}, autoreset_mode="disabled", shield=shield
        )
        b.reset(seeds=np.zeros(1, dtype=np.uint64))
        mpc = _core.Mpc({"mode": "preview"})
        h_min, turns, last = np.inf, 0.0, 0.0
        for _ in range(1000):
            _, a, _ = mpc.compute(b)
            _, _, term, _, info = b.step(a)
            assert not term[0]
            x = b.states[0]
            h_min = min(h_min, x[0] ** 2 + (x[1] - 1) ** 2 + (x[2] - 2) ** 2 - 0.25)
            ang = np.arctan2(x[1], x[0])
            turns += ((ang - last + np.pi) % (2 * np.pi) - np.pi) / (2 * np.pi)
            last = ang
        if shield is None:
            assert h_min < 0, "without the shield the MPC flies through the sphere"
        else:
            assert h_min >= 0, f"the shielded vehicle entered the sphere (h = {h_min})"
            assert turns > 0.99
            assert np.linalg.norm(b.states[0][:3] - [1.0, 0.0, 2.0]) < 0.05


def test_obstacle_fields_random_policy_zero_collisions():
    on = run_field("random", 256, 400, {}, seed=1)
    assert on["steps"] >= 100_000
    assert (on["collisions"], on["ground"]) == (0, 0)
    assert on["intervened"] > on["steps"] // 2
    mid = run_field("random", 128, 300, {}, seed=2, start=[1.0, 0.0, 2.0])
    assert (mid["collisions"], mid["ground"]) == (0, 0)
    off = run_field("random", 128, 300, None, seed=1)
    assert off["collisions"] + off["ground"] > 1000


def test_obstacle_fields_tracking_controller_zero_collisions():
    on = run_field("pd", 256, 400, {}, seed=3)
    assert on["steps"] >= 100_000
    assert (on["collisions"], on["ground"]) == (0, 0)
    off = run_field("pd", 256, 400, None, seed=3)
    assert off["collisions"] >= 10  # every vehicle that reaches a sphere on the circle


def test_obstacle_fields_mpc_zero_collisions():
    on = run_field("mpc", 48, 400, {}, seed=4)
    assert (on["collisions"], on["ground"]) == (0, 0)
    off = run_field("mpc", 48, 400, None, seed=4)
    assert off["collisions"] > 0


def test_intervention_weight_charges_exactly_the_shield_correction():
    # The penalty changes rewards only: same trajectories, rewards lower by w·|u - u_nom| / range.
    w = 0.7
    runs = []
    for weight in (0.0, w):
        b = _core.Batch(
            16, "obstacle_field", dict(FIELD, intervention_weight=weight), "disabled", shield={}
        )
        b.reset(seeds=np.arange(16, dtype=np.uint64))
        rng = np.random.default_rng(3)
        rewards, corrections, states = [], [], []
        for _ in range(30):
            _, r, _, _, info = b.step(rng.uniform(-1, 1, (16, 4)).astype(np.float32))
            rewards.append(r)
            corrections.append(info["shield_correction"])
            states.append(b.states)
        runs.append((np.array(rewards), np.array(corrections), np.array(states)))
    (r0, c0, x0), (r1, c1, x1) = runs
    np.testing.assert_array_equal(x0, x1)
    assert c0.max() > 0
    span = PARAMS["motor_max"] - PARAMS["motor_min"]
    np.testing.assert_allclose(r0 - r1, w * c0 / span, rtol=1e-12, atol=1e-12)
