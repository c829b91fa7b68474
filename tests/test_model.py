"""The engine's model (`quadshield._core`) against the independent NumPy reference of its equations
(docs/model.md), and its forced step, the plant's drag, external acceleration, motor lag and
thrust gains (docs/disturbance.md), against the reference's."""

from __future__ import annotations

import numpy as np
import pytest
import reference_model as ref
from conftest import rest_state

from quadshield import _core

PAPER = ref.Params()
#: A vehicle unlike the paper's, with an asymmetric inertia so that every gyroscopic term matters.
OTHER = {
    "mass": 0.73,
    "arm_length": 0.21,
    "k_thrust": 1.3,
    "k_moment": 0.031,
    "inertia": [0.0031, 0.0024, 0.0052],
    "gravity": 9.7,
}
#: No gravity; motor_min = 0 so that u = 0 is within the (irrelevant here) limits.
NO_GRAVITY = {"gravity": 0.0, "motor_min": 0.0, "motor_max": 1.0}
N_RANDOM = 250


def random_cases(seed: int, n: int = N_RANDOM):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield ref.random_state(rng), rng.uniform(0.0, 3.0, size=4)


# -- the reference itself ------------------------------------------------------------------------


def test_reference_rotation_is_a_rotation_and_maps_body_z_to_thrust_axis():
    rng = np.random.default_rng(0)
    for _ in range(50):
        q = ref.random_unit_quaternion(rng)
        Q = ref.rotation(q)
        np.testing.assert_allclose(Q.T @ Q, np.eye(3), atol=1e-14)
        assert np.linalg.det(Q) == pytest.approx(1.0, abs=1e-14)
    # A rotation by +90° about z (body→world) takes body x to world y.
    c = np.sqrt(0.5)
    np.testing.assert_allclose(
        ref.rotation(np.array([c, 0, 0, c])) @ [1, 0, 0], [0, 1, 0], atol=1e-15
    )


def test_engine_parameters_are_the_papers():
    p = _core.resolve_params()
    assert p["mass"] == 0.5
    assert p["arm_length"] == 0.175
    assert p["k_thrust"] == 1.0
    assert p["k_moment"] == 0.0245
    assert list(p["inertia"]) == [0.0023, 0.0023, 0.004]
    assert p["gravity"] == 9.81
    mg = 0.5 * 9.81
    assert p["motor_min"] == pytest.approx(0.2 * mg, rel=1e-15)
    assert p["motor_max"] == pytest.approx(0.6 * mg, rel=1e-15)


# -- the vector field ----------------------------------------------------------------------------


@pytest.mark.parametrize("params", [None, OTHER], ids=["paper", "other"])
def test_derivative_matches_reference(params):
    p = ref.Params.from_dict(params)
    for x, u in random_cases(1):
        got = _core.derivative(x, u, params=params)
        want = ref.derivative(x, u, p)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * max(1.0, np.abs(want).max()))


@pytest.mark.parametrize("params", [None, OTHER], ids=["paper", "other"])
def test_control_affine_split_reproduces_derivative(params):
    rng = np.random.default_rng(2)
    for x, u in random_cases(2, 100):
        f, g = _core.control_affine(x, params=params)
        assert f.shape == (13,) and g.shape == (13, 4)
        np.testing.assert_allclose(f, _core.derivative(x, np.zeros(4), params=params), atol=1e-12)
        np.testing.assert_allclose(f + g @ u, _core.derivative(x, u, params=params), atol=1e-12)
        # And against the reference: g is the input part of the reference vector field.
        p = ref.Params.from_dict(params)
        e = rng.uniform(0.0, 3.0, size=4)
        want_g = ref.derivative(x, e, p) - ref.derivative(x, np.zeros(4), p)
        np.testing.assert_allclose(g @ e, want_g, atol=1e-11)


# -- one control step (RK4, zero-order hold) ----------------------------------------------------


@pytest.mark.parametrize(
    ("substeps", "params"),
    [(1, None), (3, None), (1, OTHER), (3, OTHER)],
    ids=["paper-1", "paper-3", "other-1", "other-3"],
)
def test_one_control_step_matches_reference(substeps, params):
    p = ref.Params.from_dict(params)
    worst = 0.0
    for x, u in random_cases(10 + substeps):
        got = _core.step(x, u, dt=0.05, substeps=substeps, params=params)
        want = ref.step(x, u, dt=0.05, substeps=substeps, p=p)
        err = np.abs(got - want).max() / max(1.0, np.abs(want).max())
        worst = max(worst, err)
        assert err < 1e-9, f"state {x}, input {u}: engine {got} vs reference {want}"
    assert worst < 1e-9


def test_substeps_are_not_ignored():
    """Sub-stepping must change the result of a fast-spinning step (else the last test is vacuous)."""
    x = ref.random_state(np.random.default_rng(5), rate_scale=8.0)
    u = np.array([0.5, 2.5, 1.0, 2.0])
    one = _core.step(x, u, substeps=1)
    three = _core.step(x, u, substeps=3)
    assert np.abs(one - three).max() > 1e-6


def test_step_with_other_dt():
    for x, u in random_cases(20, 50):
        got = _core.step(x, u, dt=0.013, substeps=2)
        np.testing.assert_allclose(got, ref.step(x, u, dt=0.013, substeps=2), rtol=1e-9, atol=1e-9)


# -- hover, free fall ----------------------------------------------------------------------------


def test_hover_is_an_equilibrium():
    rng = np.random.default_rng(3)
    u = np.full(4, PAPER.mass * PAPER.gravity / (4 * PAPER.k_thrust))
    for _ in range(10):
        yaw = rng.uniform(-np.pi, np.pi)
        x = np.zeros(13)
        x[0:3] = rng.uniform(-2.0, 2.0, size=3)
        x[3], x[6] = np.cos(yaw / 2), np.sin(yaw / 2)  # any heading, level
        np.testing.assert_allclose(_core.derivative(x, u), 0.0, atol=1e-12)
        y = x.copy()
        for _ in range(100):
            y = _core.step(y, u)
        np.testing.assert_allclose(y, x, atol=1e-12)


def test_hover_input_of_other_vehicle_is_an_equilibrium():
    p = _core.resolve_params(OTHER)
    u = np.full(4, p["mass"] * p["gravity"] / (4 * p["k_thrust"]))
    x = np.zeros(13)
    x[2], x[3] = 1.0, 1.0
    np.testing.assert_allclose(_core.derivative(x, u, params=OTHER), 0.0, atol=1e-12)


def test_free_fall_matches_closed_form():
    z0 = 10.0
    x = np.zeros(13)
    x[0:3] = (0.3, -0.4, z0)
    x[3] = 1.0
    g = PAPER.gravity
    dt = 0.05
    for k in range(1, 21):  # one second
        x = _core.step(x, np.zeros(4), dt=dt)
        t = k * dt
        assert x[2] == pytest.approx(z0 - 0.5 * g * t * t, abs=1e-9)
        assert x[9] == pytest.approx(-g * t, abs=1e-9)
        np.testing.assert_allclose(x[0:2], (0.3, -0.4), atol=1e-12)
        np.testing.assert_allclose(x[3:7], (1.0, 0.0, 0.0, 0.0), atol=1e-12)
        np.testing.assert_allclose(x[7:9], 0.0, atol=1e-12)
        np.testing.assert_allclose(x[10:13], 0.0, atol=1e-12)


def test_free_fall_of_a_tilted_vehicle_falls_along_world_z():
    """Gravity acts along world −z whatever the attitude: Q v follows −g t."""
    rng = np.random.default_rng(4)
    x = np.zeros(13)
    x[2] = 5.0
    x[3:7] = ref.random_unit_quaternion(rng)
    dt = 0.05
    for k in range(1, 21):
        x = _core.step(x, np.zeros(4), dt=dt)
        t = k * dt
        w = ref.rotation(x[3:7]) @ x[7:10]
        np.testing.assert_allclose(w, (0.0, 0.0, -PAPER.gravity * t), atol=1e-9)
        assert x[2] == pytest.approx(5.0 - 0.5 * PAPER.gravity * t * t, abs=1e-9)


# -- torque-free motion: conserved quantities ----------------------------------------------------

CONSERVATION_STEPS = 200
CONSERVATION_SUBSTEPS = 10
#: Measured: angular momentum ~2e-9, energies ~5e-8, linear momentum ~1e-6 relative (|ω| ≤ 8.7).
TOL_ANGULAR_MOMENTUM = 1e-7
TOL_ENERGY = 1e-6
TOL_LINEAR_MOMENTUM = 1e-5


def _spinning_states(n: int = 5):
    rng = np.random.default_rng(7)
    return [ref.random_state(rng, vel_scale=2.0, rate_scale=5.0) for _ in range(n)]


def _drift(x0, x1, p):
    """Relative drifts of (world angular momentum, rotational energy, translational energy,
    world linear momentum)."""
    h0, h1 = ref.angular_momentum_world(x0, p), ref.angular_momentum_world(x1, p)
    w0, w1 = x0[10:13], x1[10:13]
    er0, er1 = 0.5 * w0 @ p.J @ w0, 0.5 * w1 @ p.J @ w1
    et0, et1 = 0.5 * p.mass * x0[7:10] @ x0[7:10], 0.5 * p.mass * x1[7:10] @ x1[7:10]
    m0 = ref.rotation(x0[3:7]) @ x0[7:10]
    m1 = ref.rotation(x1[3:7]) @ x1[7:10]
    return (
        np.linalg.norm(h1 - h0) / np.linalg.norm(h0),
        abs(er1 - er0) / er0,
        abs(et1 - et0) / et0,
        np.linalg.norm(m1 - m0) / np.linalg.norm(m0),
    )


def _fly(x, stepper):
    for _ in range(CONSERVATION_STEPS):
        x = stepper(x)
    return x


def test_torque_free_motion_conserves_momentum_and_energy():
    p = ref.Params(gravity=0.0)
    u = np.zeros(4)
    for x0 in _spinning_states():
        x1 = _fly(x0, lambda x: _core.step(x, u, 0.05, CONSERVATION_SUBSTEPS, NO_GRAVITY))
        dh, der, det, dm = _drift(x0, x1, p)
        assert dh < TOL_ANGULAR_MOMENTUM
        assert der < TOL_ENERGY
        assert det < TOL_ENERGY
        assert dm < TOL_LINEAR_MOMENTUM
        # Also the total kinetic energy of the brief.
        e0, e1 = ref.kinetic_energy(x0, p), ref.kinetic_energy(x1, p)
        assert abs(e1 - e0) / e0 < TOL_ENERGY
        # Symmetric top (Jx = Jy): the body rate about the symmetry axis is constant.
        assert x1[12] == pytest.approx(x0[12], rel=1e-9, abs=1e-12)
        # It really moved (a frozen state would conserve everything).
        assert np.abs(x1[3:7] - x0[3:7]).max() > 0.1


@pytest.mark.parametrize("variant", ["gyro_sign", "quat_right", "euler"])
def test_conservation_checks_catch_wrong_dynamics(variant):
    """The tolerances above are tight enough to fail for plausible mistakes."""
    p = ref.Params(gravity=0.0)
    u = np.zeros(4)
    h = 0.05 / CONSERVATION_SUBSTEPS

    def euler(x):
        for _ in range(CONSERVATION_SUBSTEPS):
            x = x + h * ref.derivative(x, u, p)
            x[3:7] /= np.linalg.norm(x[3:7])
        return x

    def wrong_model(x):
        return ref.step(x, u, 0.05, CONSERVATION_SUBSTEPS, p, variant)

    stepper = euler if variant == "euler" else wrong_model
    failures = 0
    for x0 in _spinning_states(3):
        dh, der, det, dm = _drift(x0, _fly(x0, stepper), p)
        if variant == "euler":
            failures += det > TOL_ENERGY
        else:
            failures += dh > TOL_ANGULAR_MOMENTUM
    assert failures == 3


def test_reference_conserves_as_well():
    """The reference itself obeys the same tolerances (so the checks are not tuned to the engine)."""
    p = ref.Params(gravity=0.0)
    u = np.zeros(4)
    for x0 in _spinning_states(2):
        x1 = _fly(x0, lambda x: ref.step(x, u, 0.05, CONSERVATION_SUBSTEPS, p))
        dh, der, det, dm = _drift(x0, x1, p)
        assert dh < TOL_ANGULAR_MOMENTUM and der < TOL_ENERGY and det < TOL_ENERGY
        assert dm < TOL_LINEAR_MOMENTUM


# -- the quaternion stays unit -------------------------------------------------------------------


@pytest.mark.parametrize("substeps", [1, 4])
def test_quaternion_stays_unit_over_long_random_runs(substeps):
    rng = np.random.default_rng(8 + substeps)
    hover = PAPER.mass * PAPER.gravity / 4
    for _ in range(4):
        x = ref.random_state(rng)
        for _ in range(1000):
            u = hover + rng.uniform(-0.05, 0.05, size=4)
            x = _core.step(x, u, substeps=substeps)
            assert np.all(np.isfinite(x))
            assert abs(np.linalg.norm(x[3:7]) - 1.0) < 1e-12


def test_quaternion_is_renormalised_after_each_step():
    """A non-unit quaternion in the state comes out unit after one step (renormalisation)."""
    x = ref.random_state(np.random.default_rng(9))
    x[3:7] *= 1.7
    y = _core.step(x, np.full(4, 1.2))
    assert abs(np.linalg.norm(y[3:7]) - 1.0) < 1e-14


# -- the plant's forced step (docs/disturbance.md) ----------------------------------------------

#: The forcing each case turns on (random values); "all" turns every one on, on another vehicle.
FORCED_CASES = {
    "drag": ("drag", "air"),
    "accel": ("accel",),
    "motors": ("motor_time_constant",),
    "gain": ("thrust_gain",),
    "all": ("drag", "air", "accel", "motor_time_constant", "thrust_gain"),
}
#: The case each wrong reference (`ref.FORCED_VARIANTS`) must be caught on.
VARIANT_CASE = {
    "drag_sign": "drag",
    "air_body": "drag",
    "drag_world": "drag",
    "accel_body": "accel",
    "instant_motors": "motors",
    "motor_held": "motors",
    "motor_period_mean": "motors",
    "gain_thrust_only": "gain",
}
N_FORCED = 40
#: Measured: the engine's forced step agrees with the reference to ~1e-15 (relative); the wrong
#: references are off by 1e-4 or more.
TOL_FORCED = 1e-9


def random_forcing(rng: np.random.Generator, effects) -> ref.Forcing:
    """Random values of the effects named: anisotropic drag up to 1/s, air up to 5 m/s on each
    world axis, external accelerations up to 2 m/s², τ in 10..100 ms, thrust gains of ±10 %."""
    values = {
        "drag": tuple(rng.uniform(0.05, 1.0, size=3)),
        "air": tuple(rng.uniform(-5.0, 5.0, size=3)),
        "accel": tuple(rng.uniform(-2.0, 2.0, size=3)),
        "motor_time_constant": float(rng.uniform(0.01, 0.1)),
        "thrust_gain": tuple(rng.uniform(0.9, 1.1, size=4)),
    }
    return ref.Forcing(**{k: values[k] for k in effects})


def forced_cases(seed: int, case: str, n: int = N_FORCED):
    """(state, motors' state, command, forcing): motors and command apart, so that the lag acts."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        x = ref.random_state(rng)
        yield (
            x,
            rng.uniform(0.0, 3.0, size=4),
            rng.uniform(0.0, 3.0, size=4),
            random_forcing(rng, FORCED_CASES[case]),
        )


def engine_step_forced(x, motors, u, f: ref.Forcing, dt=0.05, substeps=1, params=None):
    return _core.step_forced(
        x,
        motors,
        u,
        drag=f.drag,
        air=f.air,
        accel=f.accel,
        motor_time_constant=f.motor_time_constant,
        thrust_gain=f.thrust_gain,
        dt=dt,
        substeps=substeps,
        params=params,
    )


def forced_error(x, motors, u, f, substeps, params=None, variant="") -> float:
    """The engine's forced step against the reference's: the largest difference of the states
    (relative to the state's size, as for the plain step) and of the motors' states."""
    got, got_m = engine_step_forced(x, motors, u, f, substeps=substeps, params=params)
    want, want_m = ref.step_forced(
        x, motors, u, f, substeps=substeps, p=ref.Params.from_dict(params), variant=variant
    )
    return max(
        np.abs(got - want).max() / max(1.0, np.abs(want).max()),
        np.abs(got_m - want_m).max() / max(1.0, np.abs(want_m).max()),
    )


def test_reference_motors_are_the_exact_solution_and_its_mean():
    """The reference's motors themselves: m(t) solves ṁ = (u − m)/τ, composes over time, and
    `motor_mean` is its mean over a sub-step (Gauss–Legendre quadrature)."""
    rng = np.random.default_rng(30)
    nodes, weights = np.polynomial.legendre.leggauss(12)
    for _ in range(20):
        m0, u = rng.uniform(0.0, 3.0, size=4), rng.uniform(0.0, 3.0, size=4)
        tau, h, t = rng.uniform(0.005, 0.2), rng.uniform(0.005, 0.05), rng.uniform(0.0, 0.1)
        e = 1e-6
        slope = (ref.motor_state(m0, u, tau, t + e) - ref.motor_state(m0, u, tau, t - e)) / (2 * e)
        np.testing.assert_allclose(slope, (u - ref.motor_state(m0, u, tau, t)) / tau, atol=1e-6)
        np.testing.assert_allclose(
            ref.motor_state(ref.motor_state(m0, u, tau, t), u, tau, h),
            ref.motor_state(m0, u, tau, t + h),
            atol=1e-14,
        )
        quad = sum(
            wk * ref.motor_state(m0, u, tau, 0.5 * h * (sk + 1.0))
            for sk, wk in zip(nodes, weights, strict=True)
        )
        np.testing.assert_allclose(ref.motor_mean(m0, u, tau, h), 0.5 * quad, atol=1e-13)
    # Instant motors: the command at once.
    np.testing.assert_array_equal(ref.motor_mean(np.zeros(4), np.ones(4), 0.0, 0.05), np.ones(4))


def test_reference_forced_step_without_forcing_is_the_model():
    for x, u in random_cases(31, 10):
        y, m = ref.step_forced(x, u, u, ref.Forcing(), substeps=2)
        np.testing.assert_allclose(y, ref.step(x, u, substeps=2), atol=1e-14)
        np.testing.assert_array_equal(m, u)


@pytest.mark.parametrize("substeps", [1, 4])
def test_forced_step_without_forcing_is_the_model(substeps):
    """`_core.step_forced` with its defaults (still air, instant motors, unit gains) is `step`."""
    for x, u in random_cases(32, 50):
        y, m = _core.step_forced(x, u, u, substeps=substeps)
        np.testing.assert_allclose(y, _core.step(x, u, substeps=substeps), rtol=0, atol=1e-14)
        np.testing.assert_array_equal(m, u)


@pytest.mark.parametrize("substeps", [1, 3])
@pytest.mark.parametrize("case", list(FORCED_CASES))
def test_forced_step_matches_reference(case, substeps):
    """Each effect alone on the paper's vehicle, then all of them at once on another one."""
    params = OTHER if case == "all" else None
    for x, motors, u, f in forced_cases(40 + substeps, case):
        err = forced_error(x, motors, u, f, substeps, params)
        assert err < TOL_FORCED, f"{case}: state {x}, motors {motors}, input {u}, {f}: {err}"


@pytest.mark.parametrize("variant", list(ref.FORCED_VARIANTS))
def test_forced_comparison_catches_wrong_references(variant):
    """The same comparison fails for every plausible mistake of `ref.FORCED_VARIANTS` (so it
    would fail for the engine making it), on the case of the effect concerned."""
    assert set(VARIANT_CASE) == set(ref.FORCED_VARIANTS)
    case = VARIANT_CASE[variant]
    for x, motors, u, f in forced_cases(50, case, 10):
        err = forced_error(x, motors, u, f, 3, variant=variant)
        assert err > 1e3 * TOL_FORCED, f"{variant} ({ref.FORCED_VARIANTS[variant]}) not caught"


@pytest.mark.parametrize("tau", [0.0, 0.01, 0.03, 1.0])
def test_motors_after_the_step_are_the_exact_solution(tau):
    """The motors' state returned is u + (m0 − u) e^{−dt/τ} whatever the sub-steps (the command
    itself for instant motors), and sub-stepping does not change where they go."""
    rng = np.random.default_rng(33)
    x = ref.random_state(rng)
    for _ in range(10):
        m0, u = rng.uniform(0.0, 3.0, size=4), rng.uniform(0.0, 3.0, size=4)
        for substeps in (1, 2, 5):
            _, m = _core.step_forced(x, m0, u, motor_time_constant=tau, dt=0.05, substeps=substeps)
            np.testing.assert_allclose(m, ref.motor_state(m0, u, tau, 0.05), rtol=1e-14, atol=0)
        if tau == 0.0:
            np.testing.assert_array_equal(m, u)


def test_drag_carries_the_vehicle_along_with_the_air():
    """A level vehicle at hover in wind and under an external acceleration reaches the terminal
    velocity w_air + D⁻¹ a_ext (N; level, so B = N): the drag acts on the velocity relative to the
    air, not on the ground speed. Independent of the reference: the equations' steady state."""
    drag, air, accel = (
        np.array([2.0, 3.0, 2.5]),
        np.array([3.0, -2.0, 0.5]),
        np.array([0.4, 0.0, -1.0]),
    )
    u = np.full(4, ref.hover_input())
    x = rest_state(pos=(0.0, 0.0, 2.0))
    for _ in range(400):  # 20 s: every axis within e^{−40} of its terminal velocity
        x, _ = _core.step_forced(x, u, u, drag=drag, air=air, accel=accel)
    np.testing.assert_allclose(x[3:7], (1.0, 0.0, 0.0, 0.0), atol=1e-15)
    np.testing.assert_allclose(x[7:10], air + accel / drag, atol=1e-12)
