"""The plant's effects (``disturbance=``): off by default, drawn per vehicle from a stream of its
own, what the controllers see, and what the info columns report."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import hover_actions

from quadshield import _core, disturbance_preset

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
    # Privileged, it sees the truth.
    _, _, infos = _fly(64, 10, shield={}, disturbance={"noise_position": 0.05}, privileged=True)
    np.testing.assert_array_equal(infos[-1]["barrier_true"], infos[-1]["barrier_min"])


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
