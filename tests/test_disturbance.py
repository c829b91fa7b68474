"""The plant's effects (``disturbance=``): off by default, drawn per vehicle from a stream of its
own, what the controllers see, and what the info columns report; then the plant against the NumPy
reference (tests/reference_model.py): its trajectories under the deterministic effects, and the
laws of its random ones (wind, gusts, thrust errors and noise, mass and inertia errors,
observation noise), recovered from the motion and the observation."""

from __future__ import annotations

import numpy as np
import pytest
import reference_model as ref
from conftest import hover_actions

from quadshield import ShieldSettings, _core, disturbance_preset

AIR = {"start_position": (1.0, 0.0, 2.0), "obstacles": []}
REALISTIC = disturbance_preset("realistic")


def _fly(n: int, steps: int, shield=None, **settings):
    b = _core.Batch(n, "paper", {**AIR, **settings}, "disabled", shield=shield)
    obs = b.reset(seeds=np.arange(n, dtype=np.uint64))
    out = [obs]
    infos = []
    # Off hover, so that the vehicles move (drag, lag and delay act on a changing motion).
    actions = hover_actions(n) + np.array([0.1, -0.05, 0.05, 0.0], np.float32)
    for _ in range(steps):
        obs, _, _, _, info = b.step(actions)
        out.append(obs)
        infos.append(info)
    return b, out, infos


def test_the_realistic_preset_holds_what_it_says():
    r = REALISTIC
    assert r["wind_speed"] == 3.0 and r["gust_std"] == 1.0 and r["motor_time_constant"] == 0.03
    assert r["thrust_error"] == 0.05 and r["thrust_noise"] == 0.05
    assert r["mass_error"] == 0.2 and r["inertia_error"] == 0.2
    assert r["noise_position"] == 0.01 and r["noise_velocity"] == 0.02
    assert r["noise_attitude"] == pytest.approx(np.radians(0.5)) and r["noise_rate"] == 0.02
    # The preset by name is the dict of its keys.
    a, _, _ = _fly(4, 5, disturbance="realistic")
    b, _, _ = _fly(4, 5, disturbance=REALISTIC)
    np.testing.assert_array_equal(a.states, b.states)


def test_off_by_default_and_none_is_the_model():
    a, oa, _ = _fly(6, 20)
    b, ob, _ = _fly(6, 20, disturbance="none")
    np.testing.assert_array_equal(a.states, b.states)
    for x, y in zip(oa, ob, strict=True):
        np.testing.assert_array_equal(x, y)


def test_each_effect_moves_the_plant_and_the_episodes_stay_paired():
    base, _, _ = _fly(4, 20)
    for key, value in [
        ("wind_speed", 3.0),
        ("gust_std", 1.0),
        ("drag", 0.4),
        ("motor_time_constant", 0.03),
        ("thrust_error", 0.05),
        ("thrust_noise", 0.05),
        ("mass_error", 0.2),
        ("inertia_error", 0.2),
        ("delay", 2),
    ]:
        d = {key: value}
        if key in ("wind_speed", "gust_std"):
            d["drag"] = 0.4
        b, _, _ = _fly(4, 20, disturbance=d)
        assert not np.array_equal(b.states, base.states), key
    # The plant draws from its own stream: the random fields (and starts) are those of the plain
    # engine with the same seeds.
    f = {"obstacles": "random", "start_noise": 0.3}
    plain = _core.Batch(8, "obstacle_field", f, "disabled")
    real = _core.Batch(8, "obstacle_field", {**f, "disturbance": "realistic"}, "disabled")
    seeds = np.arange(8, dtype=np.uint64)
    plain.reset(seeds=seeds)
    real.reset(seeds=seeds)
    for i in range(8):
        assert plain.obstacles(i) == real.obstacles(i)
    np.testing.assert_array_equal(plain.states[:, :3], real.states[:, :3])


def test_observation_noise_reaches_the_observation_not_the_state():
    sd = 0.01
    b, obs, _ = _fly(2000, 1, disturbance={"noise_position": sd})
    # Observation entries 0..3 are r - r_ref; the truth's r - r_ref is the noiseless batch's.
    clean, cobs, _ = _fly(2000, 1)
    np.testing.assert_array_equal(b.states, clean.states)
    err = obs[-1][:, :3] - cobs[-1][:, :3]
    assert abs(err.std() - sd) < 0.1 * sd and abs(err.mean()) < 0.1 * sd


def test_the_true_and_observed_barriers_are_reported():
    _, _, infos = _fly(64, 10, shield={}, disturbance={"noise_position": 0.05})
    info = infos[-1]
    assert "barrier_true" in info and "shield_estimate" in info and "shield_margin" in info
    assert info["shield_estimate"].shape == (64, 3)
    # The shield saw the noisy state: its barrier differs from the true one.
    assert np.any(info["barrier_true"] != info["barrier_min"])
    assert np.all(info["shield_margin"] > 0)  # derived from the declared noise
    # The push is derived from the thrust noise: none declared, none pushed; 6 σ_T g with it.
    assert not info["shield_push"].any()
    _, _, infos = _fly(8, 3, shield={}, disturbance={"thrust_noise": 0.05})
    np.testing.assert_allclose(infos[-1]["shield_push"], 6 * 0.05 * 9.81)
    _, _, infos = _fly(8, 3, shield={"robust_push": 1.5}, disturbance={"thrust_noise": 0.05})
    np.testing.assert_allclose(infos[-1]["shield_push"], 1.5)
    # Privileged, it sees the truth.
    _, _, infos = _fly(64, 10, shield={}, disturbance={"noise_position": 0.05}, privileged=True)
    np.testing.assert_array_equal(infos[-1]["barrier_true"], infos[-1]["barrier_min"])


def test_the_attitude_bound_refuses_inputs_that_lead_beyond_it():
    # Random actions under the realistic preset: a tight bound (0.3 rad of tilt, 1.5 rad/s)
    # refuses many more of the QP's inputs (status backup) than no bound; the plain preset has
    # none.
    n, steps = 64, 80

    def backups(shield):
        b = _core.Batch(n, "paper", {"disturbance": "realistic"}, "disabled", shield=shield)
        b.reset(seeds=np.arange(n, dtype=np.uint64))
        rng = np.random.default_rng(3)
        count = 0
        for _ in range(steps):
            info = b.step(rng.uniform(-1, 1, (n, 4)).astype(np.float32))[4]
            count += int(np.sum(info["shield_status"] == 4))
        return count

    unbounded = backups({"robust_tilt_max": None, "robust_rate_max": None})
    tight = backups({"robust_tilt_max": 0.3, "robust_rate_max": 1.5})
    assert tight > 1.5 * unbounded > 0, (tight, unbounded)
    plain = ShieldSettings.preset("plain")
    assert plain.robust_tilt_max is None and plain.robust_rate_max is None
    assert ShieldSettings().robust_tilt_max == 1.2 and ShieldSettings().robust_rate_max == 6.0


def test_the_mpc_reads_the_nominal_vehicle_unless_privileged():
    n = 16
    settings = {**AIR, "disturbance": {"mass_error": 0.3}}
    out = {}
    for privileged in (False, True):
        b = _core.Batch(n, "paper", {**settings, "privileged": privileged}, "disabled")
        b.reset(seeds=np.arange(n, dtype=np.uint64))
        out[privileged] = _core.Mpc({"mode": "preview"}, num_threads=1).compute(b)[0]
    # Nominal: the same input for every vehicle (same state, same book values); privileged: each
    # vehicle's own mass.
    assert np.all(out[False] == out[False][0])
    assert len({tuple(r) for r in out[True]}) == n


# -- the plant against the NumPy reference (tests/reference_model.py) ----------------------------

NOMINAL = ref.Params()
DT = 0.05


def _motor_inputs(actions: np.ndarray, p: dict) -> np.ndarray:
    """The "motors" action mode (docs/model.md): u = u_min + ½ (a + 1)(u_max − u_min), on the
    nominal vehicle's limits."""
    a = np.clip(actions.astype(np.float64), -1.0, 1.0)
    return p["motor_min"] + 0.5 * (a + 1.0) * (p["motor_max"] - p["motor_min"])


def _tilted_states(rng: np.random.Generator, n: int) -> np.ndarray:
    """In the air, tilted by up to ~0.5 rad, moving and turning (so that drag and lag act)."""
    x = np.zeros((n, 13))
    x[:, 0:3] = rng.uniform([-1.0, -1.0, 2.5], [1.0, 1.0, 3.5], size=(n, 3))
    half = rng.uniform(-0.15, 0.15, size=(n, 3))
    x[:, 3] = 1.0
    x[:, 4:7] = half
    x[:, 3:7] /= np.linalg.norm(x[:, 3:7], axis=1, keepdims=True)
    x[:, 7:10] = rng.uniform(-1.0, 1.0, size=(n, 3))
    x[:, 10:13] = rng.uniform(-1.0, 1.0, size=(n, 3))
    return x


def _level_at_rest(n: int) -> np.ndarray:
    x = np.zeros((n, 13))
    x[:, 2] = 3.0
    x[:, 3] = 1.0
    return x


#: Deterministic effects (no random draw but the mass and inertia, which the batch reports), with
#: the sub-steps of each case: the delay alone flies the engine's plain integrator, the others its
#: forced one.
PLANT_CASES = {
    "delay": ({"delay": 3}, 1),
    "lag": ({"motor_time_constant": 0.03}, 3),
    "all": (
        {
            "delay": 2,
            "motor_time_constant": 0.04,
            "drag": [0.3, 0.5, 0.2],
            "mass_error": 0.2,
            "inertia_error": 0.2,
        },
        2,
    ),
}
#: What each wrong plant gets wrong (every one must be caught by the comparison of its cases).
PLANT_VARIANTS = {
    "no_delay": "the command reaches the motors at once",
    "delay_from_first": "the delay line starts full of the first command, not of hover",
    "instant_motors": "the motors follow the command at once",
    "motors_from_zero": "the motors start at 0, not at the nominal hover input",
    "nominal_vehicle": "the plant flies the nominal mass and inertia",
}


def _reference_plant(x0, params, disturbance, actions, substeps, variant=""):
    """The states a vehicle goes through under the deterministic effects, from the reference: the
    command of each action sent into the delay line (nominal hover before the first), the motors
    starting at hover, the forced step with the vehicle's true parameters."""
    hover = ref.hover_input(NOMINAL)
    delay = 0 if variant == "no_delay" else disturbance.get("delay", 0)
    line = ref.DelayLine(delay, hover)
    nominal = _core.resolve_params()
    if variant == "delay_from_first":
        for queued in line.queue:
            queued[:] = _motor_inputs(actions[0], nominal)
    tau = 0.0 if variant == "instant_motors" else disturbance.get("motor_time_constant", 0.0)
    f = ref.Forcing(drag=tuple(disturbance.get("drag", (0.0, 0.0, 0.0))), motor_time_constant=tau)
    p = NOMINAL if variant == "nominal_vehicle" else ref.Params.from_dict(params)
    motors = np.zeros(4) if variant == "motors_from_zero" else np.full(4, hover)
    x, out = x0, []
    for a in actions:
        u = line.send(_motor_inputs(a, nominal))
        x, motors = ref.step_forced(x, motors, u, f, DT, substeps, p)
        out.append(x)
    return np.array(out)


def _engine_plant(case: str, n: int = 3, steps: int = 16):
    """The batch under a case's effects from tilted, moving states, random actions about hover:
    (start states, each vehicle's true parameters, actions (steps, n, 4), states (steps, n, 13))."""
    disturbance, substeps = PLANT_CASES[case]
    rng = np.random.default_rng(60)
    x0 = _tilted_states(rng, n)
    b = _core.Batch(
        n, "paper", {**AIR, "disturbance": disturbance, "substeps": substeps}, "disabled"
    )
    b.reset(seeds=np.arange(n, dtype=np.uint64), states=x0)
    actions = rng.uniform(-0.85, -0.65, size=(steps, n, 4)).astype(np.float32)
    states = []
    nominal = _core.resolve_params()
    for a in actions:
        _, _, terminated, _, info = b.step(a)
        assert not terminated.any()
        np.testing.assert_allclose(info["applied_input"], _motor_inputs(a, nominal), rtol=1e-15)
        states.append(b.states)
    return x0, [b.params(i) for i in range(n)], actions, np.array(states)


def _plant_error(case: str, variant: str = "") -> float:
    disturbance, substeps = PLANT_CASES[case]
    x0, params, actions, states = _engine_plant(case)
    worst = 0.0
    for i in range(len(x0)):
        want = _reference_plant(x0[i], params[i], disturbance, actions[:, i], substeps, variant)
        worst = max(worst, float(np.abs(states[:, i] - want).max() / max(1.0, np.abs(want).max())))
    return worst


@pytest.mark.parametrize("case", list(PLANT_CASES))
def test_the_plant_flies_as_the_reference(case):
    """The batch's trajectories under the delay, the motor lag, the drag and the mass and inertia
    errors are the reference's, step by step, to rounding."""
    assert _plant_error(case) < 1e-9


@pytest.mark.parametrize(
    ("case", "variant"),
    [
        ("delay", "no_delay"),
        ("delay", "delay_from_first"),
        ("all", "no_delay"),
        ("lag", "instant_motors"),
        ("lag", "motors_from_zero"),
        ("all", "instant_motors"),
        ("all", "nominal_vehicle"),
    ],
)
def test_the_plant_comparison_catches_wrong_plants(case, variant):
    """The same comparison fails for each wrong plant of `PLANT_VARIANTS`."""
    assert variant in PLANT_VARIANTS
    assert _plant_error(case, variant) > 1e-6, PLANT_VARIANTS[variant]


def test_mass_and_inertia_errors_are_drawn_per_episode_in_their_range():
    """Each episode scales the mass and each inertia entry by its own U[1 − e, 1 + e]; everything
    else, the motor limits included, stays the nominal vehicle's."""
    n, em, ej = 400, 0.2, 0.1
    settings = {**AIR, "disturbance": {"mass_error": em, "inertia_error": ej}}
    b = _core.Batch(n, "paper", settings, "disabled")
    b.reset(seeds=np.arange(n, dtype=np.uint64))
    nominal = _core.resolve_params()
    drawn = [b.params(i) for i in range(n)]
    mass = np.array([p["mass"] for p in drawn]) / nominal["mass"]
    inertia = np.array([p["inertia"] for p in drawn]) / np.array(nominal["inertia"])
    for ratio, e in [(mass, em)] + [(inertia[:, a], ej) for a in range(3)]:
        assert ratio.min() >= 1.0 - e and ratio.max() <= 1.0 + e
        # Uniform: the largest distance of the empirical CDF from U's (Kolmogorov–Smirnov, 1 %).
        u = np.sort((ratio - (1.0 - e)) / (2.0 * e))
        assert np.abs(u - np.arange(1, n + 1) / n).max() < 1.63 / np.sqrt(n)
    assert np.abs(np.corrcoef(inertia.T) - np.eye(3)).max() < 0.15  # each entry its own draw
    for p in drawn:
        for key in ("arm_length", "k_thrust", "k_moment", "gravity", "motor_min", "motor_max"):
            assert p[key] == nominal[key], key
    # Per episode: the same seeds draw the same vehicles again, other seeds others.
    b.reset(seeds=np.arange(n, dtype=np.uint64))
    assert [b.params(i) for i in range(n)] == drawn
    b.reset(seeds=np.arange(n, 2 * n, dtype=np.uint64))
    assert all(b.params(i)["mass"] != drawn[i]["mass"] for i in range(n))


# -- wind and gusts, recovered from the motion --------------------------------------------------


def _air_velocity(disturbance: dict, n: int, steps: int) -> np.ndarray:
    """The air velocity (N) each vehicle flew in at each step, (n, steps, 3), recovered exactly
    from its motion: level at rest and at hover, a vehicle stays level and does not turn, and its
    velocity obeys v̇ = c − D (v − w_air) on each axis, so a step is affine in (v, w_air) with
    coefficients the same for every vehicle (found from `_core.step_forced`, itself checked
    against the reference in test_model.py)."""
    b = _core.Batch(n, "paper", {**AIR, "disturbance": disturbance}, "disabled")
    b.reset(seeds=np.arange(n, dtype=np.uint64), states=_level_at_rest(n))
    drag = np.broadcast_to(np.asarray(disturbance["drag"], dtype=float), 3)
    u = _motor_inputs(hover_actions(1)[0], _core.resolve_params())
    x = _level_at_rest(1)[0]

    def vel_after(v, w):
        y = x.copy()
        y[7:10] = v
        return _core.step_forced(y, u, u, drag=drag, air=w)[0][7:10]

    base = vel_after(np.zeros(3), np.zeros(3))
    by_v = np.array([vel_after(e, np.zeros(3)) for e in np.eye(3)]) - base  # rows: v = e_a
    by_w = np.array([vel_after(np.zeros(3), e) for e in np.eye(3)]) - base
    # Each axis on its own (the vehicle is level): diagonal maps.
    np.testing.assert_allclose(by_v - np.diag(np.diag(by_v)), 0.0, atol=1e-15)
    np.testing.assert_allclose(by_w - np.diag(np.diag(by_w)), 0.0, atol=1e-15)
    out = np.empty((n, steps, 3))
    actions = hover_actions(n)
    for k in range(steps):
        before = b.states
        _, _, terminated, _, info = b.step(actions)
        after = b.states
        assert not terminated.any()
        np.testing.assert_array_equal(info["applied_input"], np.broadcast_to(u, (n, 4)))
        np.testing.assert_array_equal(after[:, 3:7], before[:, 3:7])  # level
        np.testing.assert_array_equal(after[:, 10:13], 0.0)  # not turning
        out[:, k] = (after[:, 7:10] - base - before[:, 7:10] * np.diag(by_v)) / np.diag(by_w)
    return out


def _ou_misfits(g: np.ndarray, dt: float, gust_time: float, gust_std: float) -> list[str]:
    """What in the samples g (vehicles, steps, axes) does not fit the exact discretisation of
    the Ornstein–Uhlenbeck gusts (`ref.gust_step`): the stationary law N(0, s²) from the start,
    the one-step regression g⁺ = a g + s √(1 − a²) n with a = e^{−dt/T}, innovations independent
    of g and across axes. Tolerances: ~5 standard errors for the sizes used here."""
    a = np.exp(-dt / gust_time)
    misfits = []
    if abs(g[:, 0].std() / gust_std - 1.0) > 0.1:
        misfits.append(f"initial std {g[:, 0].std():.3f}, not {gust_std}")
    if abs(g.std() / gust_std - 1.0) > 0.05:
        misfits.append(f"std {g.std():.3f}, not {gust_std}")
    if abs(g.mean()) > 0.1 * gust_std:
        misfits.append(f"mean {g.mean():.3f}")
    now, nxt = g[:, :-1].reshape(-1, 3), g[:, 1:].reshape(-1, 3)
    slope = (now * nxt).sum(axis=0) / (now * now).sum(axis=0)
    if np.abs(slope - a).max() > 0.02:
        misfits.append(f"one-step slope {slope}, not {a:.4f}")
    innovation = nxt - a * now
    if np.abs(innovation.std(axis=0) / (gust_std * np.sqrt(1.0 - a * a)) - 1.0).max() > 0.05:
        misfits.append(f"innovation std {innovation.std(axis=0)}")
    c = np.corrcoef(np.hstack([innovation, now]).T)
    if np.abs(c - np.eye(6))[:3].max() > 0.05:
        misfits.append("innovations correlated across axes or with the gust")
    return misfits


GUSTS = {"gust_std": 0.8, "gust_time": 0.2, "drag": [0.2, 0.3, 0.4]}
N_GUST, STEPS_GUST = 300, 30


def test_gusts_are_the_exact_ornstein_uhlenbeck_process():
    """The air velocity each vehicle flies in, without mean wind, is the exact discretisation
    of its gusts (docs/disturbance.md), advanced once per control step."""
    w = _air_velocity(GUSTS, N_GUST, STEPS_GUST)
    assert _ou_misfits(w, DT, GUSTS["gust_time"], GUSTS["gust_std"]) == []
    # Each vehicle its own gusts.
    assert len({tuple(r) for r in w[:, 0]}) == N_GUST


@pytest.mark.parametrize("variant", ["", "euler", "no_scale", "twice"])
def test_the_gust_check_fits_the_reference_and_rejects_wrong_discretisations(variant):
    """The same check on gusts of the reference's `gust_step`, of the engine's sizes: the exact
    discretisation fits, Euler's, a noise not scaled by √(1 − a²) and a double advance do not."""
    rng = np.random.default_rng(61)
    s, T = GUSTS["gust_std"], GUSTS["gust_time"]
    g = np.empty((N_GUST, STEPS_GUST, 3))
    g[:, 0] = s * rng.standard_normal((N_GUST, 3))
    for k in range(1, STEPS_GUST):
        g[:, k] = ref.gust_step(g[:, k - 1], rng.standard_normal((N_GUST, 3)), DT, T, s, variant)
    misfits = _ou_misfits(g, DT, T, s)
    assert (misfits == []) == (variant == ""), misfits


def test_mean_wind_is_horizontal_with_uniform_speed_and_direction():
    """Without gusts the air velocity is one draw per episode: horizontal, its speed uniform in
    [0, wind_speed] and its direction uniform (Kolmogorov–Smirnov at 1 %; the speed's law is not
    that of a point uniform in the disc, which the same check rejects)."""
    n, speed = 400, 3.0
    w = _air_velocity({"wind_speed": speed, "drag": [0.2, 0.3, 0.4]}, n, 3)
    np.testing.assert_allclose(w, np.broadcast_to(w[:, :1], w.shape), atol=1e-9)  # held
    np.testing.assert_allclose(w[..., 2], 0.0, atol=1e-9)
    mean = w[:, 0]
    speeds = np.sort(np.hypot(mean[:, 0], mean[:, 1]) / speed)
    angles = np.sort(np.arctan2(mean[:, 1], mean[:, 0]) % (2.0 * np.pi) / (2.0 * np.pi))
    cdf, ks = np.arange(1, n + 1) / n, 1.63 / np.sqrt(n)
    assert speeds.max() <= 1.0 + 1e-9
    assert np.abs(speeds - cdf).max() < ks
    assert np.abs(angles - cdf).max() < ks
    assert np.abs(speeds**2 - cdf).max() > ks  # uniform in the disc: rejected


# -- thrust errors and noise, identified from the motion -----------------------------------------


def _thrust_gains(disturbance: dict, n: int, steps: int) -> np.ndarray:
    """Each motor's thrust gain at each step, (n, steps, 4), identified from the motion: the gains
    for which `_core.step_forced` (checked against the reference in test_model.py) takes the
    vehicle from its state before the step to its state after (Gauss–Newton on v and ω)."""
    b = _core.Batch(n, "paper", {**AIR, "disturbance": disturbance}, "disabled")
    b.reset(seeds=np.arange(n, dtype=np.uint64), states=_level_at_rest(n))
    actions = hover_actions(n)
    out = np.empty((n, steps, 4))
    for k in range(steps):
        before = b.states
        _, _, terminated, _, info = b.step(actions)
        after = b.states
        assert not terminated.any()
        for i in range(n):
            x, u = before[i], info["applied_input"][i]

            def moved(gain, x=x, u=u):
                return _core.step_forced(x, u, u, thrust_gain=gain)[0][7:13]

            gain = np.ones(4)
            for _ in range(3):
                r = moved(gain) - after[i, 7:13]
                jac = np.array([(moved(gain + 1e-6 * e) - moved(gain)) / 1e-6 for e in np.eye(4)]).T
                gain = gain - np.linalg.lstsq(jac, r, rcond=None)[0]
            np.testing.assert_allclose(moved(gain), after[i, 7:13], atol=1e-12)
            out[i, k] = gain
    return out


def test_thrust_errors_scale_each_motor_by_its_own_uniform_draw_per_episode():
    n, e = 100, 0.1
    g = _thrust_gains({"thrust_error": e}, n, 3)
    np.testing.assert_allclose(g, np.broadcast_to(g[:, :1], g.shape), atol=1e-8)  # held
    first = g[:, 0]
    assert first.min() >= 1.0 - e and first.max() <= 1.0 + e
    u = np.sort(((first - (1.0 - e)) / (2.0 * e)).ravel())
    assert np.abs(u - np.arange(1, u.size + 1) / u.size).max() < 1.63 / np.sqrt(u.size)
    assert np.abs(np.corrcoef(first.T) - np.eye(4)).max() < 0.3  # each motor its own draw


def test_thrust_noise_scales_each_motor_anew_every_step():
    n, sd = 100, 0.05
    g = _thrust_gains({"thrust_noise": sd}, n, 4)
    z = (g - 1.0) / sd  # standard normal, independent across motors and steps
    assert abs(z.mean()) < 0.2 and abs(z.std() - 1.0) < 0.08
    flat = z.reshape(-1, 4)
    assert np.abs(np.corrcoef(flat.T) - np.eye(4)).max() < 0.15
    lag = np.corrcoef(z[:, :-1].ravel(), z[:, 1:].ravel())[0, 1]
    assert abs(lag) < 0.1


# -- observation noise: the observation against the true state -----------------------------------


def test_observation_noise_per_entry_against_the_true_state():
    """Read back from the observation (docs/model.md's layout) against the true state: Gaussian
    noise of the declared standard deviation on the position, the body velocity and the body rates,
    and a rotation about the body axes of the declared standard deviation per axis; all twelve
    independent, drawn anew at every observation (the reset's and each step's)."""
    n = 1500
    sd = {
        "noise_position": 0.02,
        "noise_velocity": 0.05,
        "noise_attitude": 0.04,
        "noise_rate": 0.03,
    }
    x0 = _tilted_states(np.random.default_rng(62), n)
    b = _core.Batch(n, "paper", {**AIR, "disturbance": sd}, "disabled")
    draws = []
    obs = b.reset(seeds=np.arange(n, dtype=np.uint64), states=x0)
    for k in range(2):
        if k:
            obs, *_ = b.step(hover_actions(n))
        x = b.states
        r_ref, _ = b.reference(k * b.dt)
        o = obs.astype(np.float64)
        Q_obs = o[:, 6:15].reshape(n, 3, 3)
        noise = np.empty((n, 12))
        noise[:, 0:3] = (o[:, 0:3] + np.asarray(r_ref) - x[:, 0:3]) / sd["noise_position"]
        v_obs = np.einsum("nji,nj->ni", Q_obs, o[:, 15:18])  # Q_obsᵀ (world velocity)
        noise[:, 3:6] = (v_obs - x[:, 7:10]) / sd["noise_velocity"]
        noise[:, 6:9] = [
            ref.attitude_error(ref.rotation(x[i, 3:7]), Q_obs[i]) / sd["noise_attitude"]
            for i in range(n)
        ]
        noise[:, 9:12] = (o[:, 18:21] - x[:, 10:13]) / sd["noise_rate"]
        np.testing.assert_allclose(noise.mean(axis=0), 0.0, atol=0.12)
        np.testing.assert_allclose(noise.std(axis=0), 1.0, atol=0.06)
        assert np.abs(np.corrcoef(noise.T) - np.eye(12)).max() < 0.12
        draws.append(noise)
    assert abs(np.corrcoef(draws[0].ravel(), draws[1].ravel())[0, 1]) < 0.05
