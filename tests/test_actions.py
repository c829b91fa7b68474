"""Action modes and observation options: what each means, its limits, its layout."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import quadshield
from quadshield import _core

MG = 0.5 * 9.81
HOVER = MG / 4
U_MIN, U_MAX = 0.2 * MG, 0.6 * MG


def batch(**settings):
    shield = settings.pop("shield", None)
    extra = {"shield": shield} if shield is not None else {}
    return _core.Batch(len_or(settings), "paper", settings, "disabled", **extra)


def len_or(settings, default=1):
    return settings.pop("num_envs", default)


def mid_air(n=1, z=2.0):
    x = np.zeros((n, 13))
    x[:, 0], x[:, 2], x[:, 3] = 1.0, z, 1.0
    return x


def test_zero_ctbr_action_hovers_in_place():
    core = batch(action_mode="ctbr", obstacles=[])
    core.reset(seeds=np.zeros(1, np.uint64), states=mid_air())
    for _ in range(40):
        _, _, term, _, info = core.step(np.zeros((1, 4), np.float32))
        assert not term[0]
    np.testing.assert_allclose(info["applied_input"][0], HOVER, rtol=1e-12)
    np.testing.assert_allclose(core.states[0, :3], [1.0, 0.0, 2.0], atol=1e-9)
    assert np.allclose(core.states[0, 10:], 0.0, atol=1e-12)


def test_ctbr_collective_limits_are_the_motor_limits():
    core = batch(action_mode="ctbr", obstacles=[])
    core.reset(states=mid_air())
    _, _, _, _, info = core.step(np.array([[1, 0, 0, 0]], np.float32))
    np.testing.assert_allclose(info["applied_input"][0], U_MAX, rtol=1e-12)
    _, _, _, _, info = core.step(np.array([[-3, 0, 0, 0]], np.float32))  # clipped to -1
    np.testing.assert_allclose(info["applied_input"][0], U_MIN, rtol=1e-12)


@pytest.mark.parametrize("axis,limit", [(1, 2.0), (2, 2.0), (3, 1.0)])
def test_ctbr_rate_step_response(axis: int, limit: float):
    """A rate command of half the limit: each 50 ms period leaves half the error (k·dt = 0.5), so
    after 8 periods the rate is within 1 % of the command, and it does not overshoot."""
    core = batch(action_mode="ctbr", obstacles=[], ceiling=50.0, arena_half_width=50.0)
    core.reset(states=mid_air(z=20.0))
    a = np.zeros((1, 4), np.float32)
    a[0, axis] = 0.5
    rates = []
    for _ in range(8):
        core.step(a)
        rates.append(core.states[0, 9 + axis])
    rates = np.array(rates)
    target = 0.5 * limit
    assert np.all(rates <= target * (1 + 1e-9)) and np.all(np.diff(rates) > 0)
    assert abs(rates[0] - 0.5 * target) < 0.02 * target
    assert abs(rates[-1] - target) < 0.01 * target


def test_ctbr_rate_loop_gain_and_period_refused_together():
    with pytest.raises(ValueError, match="ctbr_rate_gain"):
        batch(action_mode="ctbr", ctbr_rate_gain=25.0)  # 25 · 0.05 > 1
    batch(action_mode="ctbr", ctbr_rate_gain=20.0)  # 20 · 0.05 = 1: allowed
    batch(action_mode="motors", ctbr_rate_gain=25.0)  # unused in motors mode
    with pytest.raises(ValueError, match="k_moment"):
        batch(action_mode="ctbr", k_moment=0.0)  # no yaw authority for the yaw-rate command
    core = batch(action_mode="ctbr")
    with pytest.raises(ValueError, match="k_moment"):
        core.set_params(0, {"k_moment": 0.0})
    with pytest.raises(ValueError, match="action_mode"):
        batch(action_mode="attitude")


@pytest.mark.parametrize("mode", ["motors", "ctbr"])
def test_applied_actions_are_in_the_action_space_and_match_without_a_shield(mode: str):
    core = batch(action_mode=mode, num_envs=64)
    core.reset(seeds=np.arange(64, dtype=np.uint64))
    rng = np.random.default_rng(0)
    for _ in range(30):
        a = rng.uniform(-1, 1, (64, 4)).astype(np.float32) * 0.3
        if mode == "ctbr":
            a[:, 0] = rng.uniform(-0.05, 0.3, 64)  # clear of the mixer's saturation
        _, _, _, _, info = core.step(a)
        applied = info["applied_action"]
        assert applied.shape == (64, 4) and np.all(np.abs(applied) <= 1.0)
        np.testing.assert_allclose(applied, a, atol=1e-6)


def test_the_mpc_refuses_a_ctbr_env():
    env = gym.make_vec(quadshield.CIRCLE_TRACK, num_envs=2, action_mode="ctbr")
    obs, _ = env.reset(seed=0)
    with pytest.raises(ValueError, match="action_mode"):
        quadshield.MPCPolicy(env).predict(obs)


def test_hover_policy_hovers_in_both_modes():
    for mode in ("motors", "ctbr"):
        env = quadshield.QuadVectorEnv(2, action_mode=mode, start_position=[1, 0, 2], obstacles=[])
        obs, _ = env.reset(seed=0)
        policy = quadshield.HoverPolicy(env)
        for _ in range(20):
            obs, *_ = env.step(policy.predict(obs)[0])
        np.testing.assert_allclose(env.states[:, 2], 2.0, atol=1e-9)


def test_default_observation_layout_is_unchanged():
    assert batch().obs_dim == 22 + 4 * 2
    assert batch(observed_obstacles=0).obs_dim == 22


def test_observation_options_layout():
    core = batch(
        observed_obstacles=1,
        obs_preview=3,
        obs_preview_interval=0.25,
        obs_previous_action=True,
        obs_shield_correction=True,
        shield={},
        num_envs=2,
    )
    assert core.obs_dim == 22 + 4 + 9 + 4 + 4
    obs = core.reset(seeds=np.arange(2, dtype=np.uint64))
    # On the first step, no previous action and no correction.
    np.testing.assert_array_equal(obs[:, 35:], 0.0)
    a = np.array([[0.9, -0.9, 0.9, -0.9], [-0.75, -0.75, -0.75, -0.75]], np.float32)
    for k in range(1, 6):
        obs, _, _, _, info = core.step(a)
        r = core.states[:, :3]
        t = k * core.dt
        for j in range(3):
            point = np.array(core.reference(t + (j + 1) * 0.25)[0])
            np.testing.assert_allclose(obs[:, 26 + 3 * j : 29 + 3 * j], point - r, atol=1e-5)
        np.testing.assert_allclose(obs[:, 35:39], info["applied_action"], atol=1e-6)
        # Motors mode: the correction is the applied minus the own (clipped) action.
        np.testing.assert_allclose(obs[:, 39:43], info["applied_action"] - a, atol=1e-6)
    assert info["shield_intervened"][0]  # the wild action was corrected
    assert np.any(np.abs(obs[0, 39:43]) > 1e-3)
    # A reset clears both blocks.
    obs = core.reset()
    np.testing.assert_array_equal(obs[:, 35:], 0.0)


def test_error_integral_block_is_the_leaky_integral_of_the_position_error():
    tau, dt = 2.0, 0.05
    core = batch(
        action_mode="ctbr",
        observed_obstacles=0,
        obs_previous_action=True,
        obs_error_integral=tau,
        obstacles=[],
        disturbance={"noise_position": 0.01, "wind_speed": 1.0, "drag": 0.4},
        num_envs=3,
    )
    assert core.obs_dim == 22 + 4 + 3
    # Vehicle 0 on the ground 2 m below the reference, 1 and 2 in the air off it.
    x = mid_air(3)
    x[0, 2] = 0.0
    x[2, :3] = [0.5, 0.3, 2.4]
    obs = core.reset(seeds=np.arange(3, dtype=np.uint64), states=x)
    np.testing.assert_array_equal(obs[:, 26:], 0.0)  # nothing integrated at a reset
    integral = np.zeros((3, 3))
    rng = np.random.default_rng(0)
    for _ in range(40):
        a = rng.uniform(-0.05, 0.05, (3, 4)).astype(np.float32)
        a[0] = [-1.0, 0.0, 0.0, 0.0]  # the least collective: held on the ground
        obs, _, term, trunc, _ = core.step(a)
        assert not np.any(term | trunc)
        # The observed position error (with its noise) is what it integrates.
        integral = np.clip(np.exp(-dt / tau) * integral + dt * obs[:, 0:3], -2.0, 2.0)
        np.testing.assert_allclose(obs[:, 26:29], integral, atol=2e-5)
    assert integral[0, 2] == -2.0  # at its bound
    assert np.abs(integral[1:]).max() > 0.05
    # A reset clears it.
    obs = core.reset()
    np.testing.assert_array_equal(obs[:, 26:29], 0.0)


def test_observation_options_are_bounded_settings():
    with pytest.raises(ValueError, match="obs_error_integral"):
        batch(obs_error_integral=-1.0)
    with pytest.raises(ValueError, match="obs_preview"):
        batch(obs_preview=17)
    with pytest.raises(ValueError, match="obs_preview_interval"):
        batch(obs_preview=2, obs_preview_interval=0.0)
    with pytest.raises(TypeError, match="obs_previous_action"):
        batch(obs_previous_action="yes")


def test_max_tracking_error_ends_the_episode_off_track():
    core = batch(max_tracking_error=1.0, obstacles=[], crash_penalty=7.0)
    core.reset()  # on the ground, 2 m below the reference's start
    _, reward, term, _, info = core.step(np.full((1, 4), -0.75, np.float32))
    assert term[0] and info["off_track"][0] and not info["ground_contact"][0]
    assert reward[0] < -6.0
    core = batch(obstacles=[])
    core.reset()
    _, _, term, _, info = core.step(np.full((1, 4), -0.75, np.float32))
    assert not term[0] and not info["off_track"][0]


def test_tracking_warmup_delays_the_off_track_end():
    # 2 m below the reference on the ground: within the warm-up the bound does not apply, past
    # it the same vehicle ends off track on the first step.
    core = batch(max_tracking_error=1.0, tracking_warmup=0.5, obstacles=[])
    core.reset()
    hold = np.full((1, 4), -0.75, np.float32)  # stays on the ground
    for _ in range(9):  # 9 steps of 0.05 s: 0.45 s, still warming up
        _, _, term, _, info = core.step(hold)
        assert not term[0] and not info["off_track"][0]
    _, _, term, _, info = core.step(hold)  # 0.5 s
    assert term[0] and info["off_track"][0]
    with pytest.raises(ValueError, match="tracking_warmup"):
        batch(tracking_warmup=-1.0)


def test_distance_weight_charges_the_tracking_error():
    # On the ground, 2 m below the reference: the reward is lower by distance_weight × 2 m.
    rewards = []
    for w in (0.0, 0.5):
        core = batch(distance_weight=w, obstacles=[])
        core.reset()
        _, reward, _, _, info = core.step(np.full((1, 4), -0.75, np.float32))
        rewards.append((float(reward[0]), float(info["tracking_error"][0])))
    (r0, e0), (r1, e1) = rewards
    assert e0 == e1 and abs(e0 - 2.0) < 1e-3
    assert r0 - r1 == pytest.approx(0.5 * e0, rel=1e-6)
    with pytest.raises(ValueError, match="distance_weight"):
        batch(distance_weight=-0.1)
