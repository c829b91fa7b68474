"""The shield's envelope: the cases an adversarial search found outside the old one, each on our own
seeds. A contact is allowed only after the shield reported ``unavoidable`` (never silently), and
where an unshielded brake saves the start there is none at all (``docs/shield.md``)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import quadshield  # noqa: F401  (registers the environments)
from quadshield import _core
from quadshield.shield import STATUS_NAMES

UNAVOIDABLE = next(k for k, v in STATUS_NAMES.items() if v == "unavoidable")
CORRECTED = next(k for k, v in STATUS_NAMES.items() if v == "corrected")
CAGE_CENTER = np.array([0.0, 0.0, 2.5])


def cage(c=CAGE_CENTER, n=10):
    """Ten spheres of radius 0.35 m on a sphere of radius 0.95 m about ``c`` (Fibonacci)."""
    golden = np.pi * (3 - np.sqrt(5))
    out = []
    for i in range(n):
        z = 1 - 2 * (i + 0.5) / n
        r = np.sqrt(1 - z * z)
        a = golden * i
        out.append(((c + 0.95 * np.array([r * np.cos(a), r * np.sin(a), z])).tolist(), 0.35))
    return out


def state(pos, vel=(0, 0, 0), rate=(0, 0, 0)):
    """A level state at ``pos`` with world (= body) velocity ``vel`` and body rates ``rate``."""
    return np.array([*pos, 1, 0, 0, 0, *vel, *rate], dtype=np.float64)


def fly(settings, n, steps, policy, *, states=None, scenario="paper", seed=0):
    """Flies ``n`` shielded vehicles; returns (vehicles with a contact, of those not flagged
    ``unavoidable`` at or before it, statuses seen)."""
    b = _core.Batch(
        n,
        scenario,
        {"terminate_on_collision": True, **settings},
        autoreset_mode="disabled",
        shield={},
    )
    b.reset(seeds=np.arange(n, dtype=np.uint64) + 100 * seed, states=states)
    rng = np.random.default_rng(seed)
    mpc = _core.Mpc({"mode": "preview"}) if policy == "mpc" else None
    const = rng.choice([-1.0, 1.0], (n, 4)).astype(np.float32)
    flagged = np.zeros(n, bool)
    contact = np.zeros(n, bool)
    done = np.zeros(n, bool)
    seen = set()
    for k in range(steps):
        if policy == "random":
            a = rng.uniform(-1, 1, (n, 4)).astype(np.float32)
        elif policy == "constant":
            a = const
        elif policy == "square":
            a = const if (k // 10) % 2 == 0 else -const
        elif policy == "climb":
            a = np.ones((n, 4), np.float32)
        elif policy == "mpc":
            a = mpc.compute(b)[1]
        else:
            a = np.full((n, 4), policy, np.float32)
        _, _, term, trunc, info = b.step(a)
        live = ~done
        seen |= set(np.unique(info["shield_status"][live]).tolist())
        flagged |= live & (info["shield_status"] == UNAVOIDABLE)
        hit = info["collision"] | info["ground_contact"] | info["out_of_bounds"] | info["diverged"]
        contact |= live & hit
        done |= term | trunc
        if done.all():
            break
    return int(contact.sum()), int((contact & ~flagged).sum()), seen


def test_constant_action_pinned_under_the_ceiling_does_not_fall():
    # The issue's deterministic repro: thrust above the weight with a constant torque.
    env = gym.make("quadshield/CircleTrack-v0", shield=True, max_steps=2000)
    env.reset(seed=0)
    for _ in range(2000):
        _, _, term, trunc, info = env.step(np.array([-1, 0, -1, 1], np.float32))
        assert not info["ground_contact"]
        assert not info["out_of_bounds"]
        if term or trunc:
            break
    assert not term, "the episode ended in contact"


@pytest.mark.parametrize("policy", ["constant", "square"])
def test_constant_and_square_wave_actions_on_the_paper_scenario(policy):
    contacts, silent, _ = fly({}, 96, 600, policy, seed=3)
    assert (contacts, silent) == (0, 0)


def test_falling_onto_a_sphere_is_stopped():
    # 1.6 m above a sphere, falling at 2 m/s, full thrust down asked: full thrust up stops 1.45 m
    # clear, so the shield must too.
    env = gym.make(
        "quadshield/CircleTrack-v0",
        shield=True,
        obstacles=[((0, 0, 3), 0.5)],
        terminate_on_collision=False,
    )
    env.reset(options={"state": state((0, 0, 5.1), (0, 0, -2.0))})
    statuses = set()
    for _ in range(60):
        _, _, _, _, info = env.step(np.full(4, -1, np.float32))
        assert info["min_distance"] >= 0.0
        statuses.add(int(info["shield_status"]))
    assert UNAVOIDABLE not in statuses


def test_falling_toward_the_ground_is_stopped():
    # 4 m/s down from 1 m: full thrust stops at 0.42 m.
    starts = np.stack([state((x, 0, 1.0), (0, 0, -4.0)) for x in np.linspace(-1, 1, 16)])
    contacts, silent, seen = fly({"obstacles": []}, 16, 200, -1.0, states=starts)
    assert (contacts, silent) == (0, 0)
    assert UNAVOIDABLE not in seen


@pytest.mark.parametrize("policy", ["climb", "random"])
def test_at_rest_just_outside_a_sphere(policy):
    # 0.5 to 2 cm outside the inflated radius, below the sphere or 45° below it.
    c, rad, rv = (
        np.array([0.0, 0.0, 3.0]),
        0.5,
        _core.settings_defaults("env", "paper")["vehicle_radius"],
    )
    rng = np.random.default_rng(5)
    starts = []
    for i in range(32):
        gap = rng.uniform(0.005, 0.02)
        az = rng.uniform(0, 2 * np.pi)
        d = (
            np.array([0, 0, -1.0])
            if i % 2 == 0
            else np.array([np.cos(az), np.sin(az), -1]) / 2**0.5
        )
        starts.append(state(c + d * (rad + rv + gap)))
    settings = {"obstacles": [(c.tolist(), rad)], "terminate_on_collision": True}
    contacts, silent, _ = fly(settings, 32, 300, policy, states=np.stack(starts), seed=6)
    assert (contacts, silent) == (0, 0)


@pytest.mark.parametrize("dt", [0.07, 0.08, 0.1])
def test_other_control_periods_random_policy(dt):
    contacts, silent, _ = fly({"dt": dt}, 128, 300, "random", seed=7)
    assert (contacts, silent) == (0, 0)


def test_mpc_behind_the_shield_at_10_hz():
    contacts, silent, _ = fly({"dt": 0.1}, 16, 200, "mpc", seed=8)
    assert (contacts, silent) == (0, 0)


@pytest.mark.parametrize("policy", ["random", "mpc"])
def test_confined_arena(policy):
    n = 128 if policy == "random" else 16
    contacts, silent, _ = fly({"arena_half_width": 2.0, "ceiling": 3.0}, n, 300, policy, seed=9)
    assert (contacts, silent) == (0, 0)


def test_mpc_in_a_cage_of_spheres():
    starts = np.stack([state(CAGE_CENTER)] * 8)
    settings = {"obstacles": cage()}
    contacts, silent, _ = fly(settings, 8, 300, "mpc", states=starts, seed=10)
    assert (contacts, silent) == (0, 0)


def test_three_times_the_inertia():
    inertia = [3 * j for j in _core.resolve_params()["inertia"]]
    contacts, silent, _ = fly({"inertia": inertia}, 128, 300, "random", seed=11)
    assert (contacts, silent) == (0, 0)


def test_a_start_yawing_at_20_rad_s():
    start = _core.settings_defaults("env", "paper")["start_position"]
    starts = np.stack([state(start, rate=(0, 0, 20.0))] * 64)
    contacts, silent, _ = fly({}, 64, 300, "random", states=starts, seed=12)
    assert (contacts, silent) == (0, 0)


def test_doomed_starts_are_flagged_before_contact():
    # Moving at 4 to 5 m/s toward a sphere from 1 to 5 cm: nothing stops that; the shield says so
    # before the contact, at the first step.
    c, rad = np.array([0.0, 0.0, 3.0]), 0.5
    rv = _core.settings_defaults("env", "paper")["vehicle_radius"]
    rng = np.random.default_rng(13)
    starts = []
    for _ in range(32):
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        starts.append(state(c + u * (rad + rv + rng.uniform(0.01, 0.05)), -u * rng.uniform(4, 5)))
    settings = {"obstacles": [(c.tolist(), rad)]}
    contacts, silent, seen = fly(settings, 32, 100, "random", states=np.stack(starts), seed=13)
    assert contacts > 0 and silent == 0
    assert UNAVOIDABLE in seen


def test_at_rest_on_the_ground_is_never_unavoidable():
    # Whatever the action, a vehicle resting on the ground is saved (the escape climbs out).
    from quadshield import Shield

    shield = Shield(obstacles=[((-0.82, 0.55, 2.01), 0.25)])
    actions = np.random.default_rng(14).uniform(-1, 1, (2000, 4)).astype(np.float32)
    _, info = shield.filter(np.tile(state((1.0, 0.0, 0.0)), (2000, 1)), actions)
    assert not np.any(info["shield_status"] == UNAVOIDABLE)


def test_a_nominal_vehicle_that_cannot_hover_is_refused():
    with pytest.raises(ValueError, match="motor_min"):
        gym.make("quadshield/CircleTrack-v0", shield=True, motor_min=1.3)
    # Without the shield the setting stays legal; a true mass the shield does not know is
    # accepted (it is what the robust shield copes with).
    gym.make("quadshield/CircleTrack-v0", motor_min=1.3).close()
    errors = {"mass_error": 0.6}
    gym.make("quadshield/CircleTrack-v0", shield=True, disturbance=errors).close()


def test_control_periods_outside_the_envelope_are_refused():
    with pytest.raises(ValueError, match=r"dt.*0\.01 s <= dt <= 0\.1 s"):
        gym.make("quadshield/CircleTrack-v0", shield=True, dt=0.2)
    # The unverified barrier QP alone makes no such claim and accepts it.
    gym.make("quadshield/CircleTrack-v0", shield={"verify": False}, dt=0.2).close()


# The settings at which the verified shield once let a saved vehicle leave the safe set without
# `unavoidable`: each is now outside the envelope it declares, and refused by name.
PAPER_INERTIA = _core.resolve_params()["inertia"]
OUTSIDE_THE_ENVELOPE = [
    ({"inertia": [30 * j for j in PAPER_INERTIA]}, "inertia"),
    ({"gravity": 1.62}, "gravity"),
    ({"max_body_rate": 0.4}, "max_body_rate"),
    ({"motor_min": 0.9 * 0.5 * 9.81 / 4}, "motor_min"),  # least thrust 0.9 of the weight
    ({"motor_max": 1.2 * 0.5 * 9.81 / 4}, "motor_max"),  # most thrust 1.2 times the weight
]


@pytest.mark.parametrize("settings,name", OUTSIDE_THE_ENVELOPE)
def test_settings_outside_the_verified_envelope_are_refused_by_name(settings, name):
    with pytest.raises(ValueError, match=rf"`{name}`.*envelope"):
        gym.make("quadshield/CircleTrack-v0", shield=True, obstacles=[], **settings)
    from quadshield import Shield

    with pytest.raises(ValueError, match=rf"`{name}`"):
        Shield(**settings).filter(state((0.0, 0.0, 2.0))[None], np.zeros((1, 4), np.float32))
    # The barrier QP alone claims nothing there, and accepts them.
    gym.make("quadshield/CircleTrack-v0", shield={"verify": False}, **settings).close()


def test_the_issue_cases_at_the_envelope_s_edges_keep_the_claim():
    # Inside the envelope, near where the refused cases lie (inertia x3, gravity 8, a body-rate
    # limit of 2 rad/s): the issue's starts and nominals meet no unsafe state unwarned.
    cases = [
        ({"inertia": [3 * j for j in PAPER_INERTIA]}, (0, 0, 5.77), 0.03, [1, -1, 1, -1]),
        ({"gravity": 8.0}, (0, 0, 0.15), 0.0, [-1, -1, 1, 1]),
        ({"max_body_rate": 2.0}, (0, 0, 5.75), 0.06, [0, 0, 0, 0]),
    ]
    for settings, pos, tilt, action in cases:
        env = gym.make("quadshield/CircleTrack-v0", shield=True, obstacles=[], **settings)
        x0 = np.array([*pos, np.cos(tilt / 2), np.sin(tilt / 2), 0, 0, 0, 0, 0, 0, 0, 0])
        env.reset(options={"state": x0})
        warned = False
        for _ in range(200):
            *_, term, trunc, info = env.step(np.array(action, np.float32))
            warned |= bool(info["shield_status"] == UNAVOIDABLE)
            unsafe = info["collision"] or info["ground_contact"] or info["out_of_bounds"]
            assert not unsafe or warned, (settings, info)
            if term or trunc:
                break
        env.close()
