"""The Gymnasium faces: `QuadEnv` (gymnasium.make) and `QuadVectorEnv` (gymnasium.make_vec)."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
import reference_model as ref
from conftest import CIRCLE, ENV_IDS, FIELD, HOVER_ACTION, hover_actions, quiet, rest_state
from gymnasium.vector import AutoresetMode, SyncVectorEnv

from quadshield import QuadEnv, QuadVectorEnv, disturbance_preset

#: Start in the air so that random actions fly a while before the ground ends the episode.
AIR = {"start_position": (1.0, 0.0, 2.0)}
REALISTIC = disturbance_preset("realistic")


def random_actions(rng: np.random.Generator, n: int, spread: float = 0.35) -> np.ndarray:
    """Actions around hover, so that episodes last tens of steps and some end."""
    a = HOVER_ACTION + spread * rng.normal(size=(n, 4))
    return np.clip(a, -1.0, 1.0).astype(np.float32)


# -- checkers ------------------------------------------------------------------------------------


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_gymnasium_check_env(env_id):
    from gymnasium.utils.env_checker import check_env

    env = gymnasium.make(env_id)
    assert isinstance(env.unwrapped, QuadEnv)
    quiet(check_env, env.unwrapped)
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_sb3_check_env(env_id):
    from stable_baselines3.common.env_checker import check_env

    env = gymnasium.make(env_id)
    quiet(check_env, env.unwrapped, warn=True)
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_make_vec_gives_the_rust_batch(env_id, make_vec):
    env = make_vec(env_id, 3)
    assert isinstance(env, QuadVectorEnv)
    assert env.num_envs == 3
    obs, info = env.reset(seed=0)
    assert obs.shape == (3, env.single_observation_space.shape[0])
    assert env.states.shape == (3, 13)
    assert env.single_action_space.shape == (4,)
    assert env.single_action_space.dtype == np.float32
    np.testing.assert_array_equal(env.single_action_space.low, -1.0)
    np.testing.assert_array_equal(env.single_action_space.high, 1.0)


# -- the raw state ---------------------------------------------------------------------------------


def test_state_readable_and_settable_at_reset(make_env, make_vec):
    env = make_env(CIRCLE)
    env.reset(seed=0)
    np.testing.assert_array_equal(env.state, rest_state(pos=(1.0, 0.0, 0.0)))
    x = ref.random_state(np.random.default_rng(0))
    env.reset(seed=1, options={"state": x})
    np.testing.assert_allclose(env.state, x, rtol=0, atol=1e-15)

    venv = make_vec(CIRCLE, 3)
    xs = np.stack([ref.random_state(np.random.default_rng(i)) for i in range(3)])
    venv.reset(seed=0, options={"state": xs})
    np.testing.assert_allclose(venv.states, xs, atol=1e-15)
    venv.reset(seed=0, options={"state": xs[1]})  # (13,) broadcasts to every vehicle
    np.testing.assert_allclose(venv.states, np.broadcast_to(xs[1], (3, 13)), atol=1e-15)


def test_observation_layout(make_env):
    """Observation entries against the documented layout, computed from the raw state."""
    env = make_env(CIRCLE, obstacles=[((0.0, 1.0, 2.0), 0.5), ((3.0, 0.0, 2.0), 0.25)])
    rng = np.random.default_rng(3)
    x = ref.random_state(rng)
    x[0:3] = (0.4, -0.3, 1.5)
    obs, _ = env.reset(seed=0, options={"state": x})
    for k in range(3):
        x = env.state
        t = k * env.core.dt
        r_ref, v_ref = env.core.reference(t)
        Q = ref.rotation(x[3:7])
        np.testing.assert_allclose(obs[0:3], x[0:3] - np.array(r_ref), rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(obs[3:6], v_ref, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(obs[6:15], Q.reshape(-1), atol=1e-6)
        np.testing.assert_allclose(obs[15:18], Q @ x[7:10], rtol=1e-6, atol=1e-5)
        np.testing.assert_allclose(obs[18:21], x[10:13], rtol=1e-6, atol=1e-6)
        assert obs[21] == pytest.approx(x[2], abs=1e-6)
        # Nearest obstacle first: centre − r and the distance to its surface.
        d0 = np.linalg.norm(np.array([0.0, 1.0, 2.0]) - x[0:3]) - 0.5
        d1 = np.linalg.norm(np.array([3.0, 0.0, 2.0]) - x[0:3]) - 0.25
        (c_near, r_near, d_near), (c_far, _, d_far) = sorted(
            [((0.0, 1.0, 2.0), 0.5, d0), ((3.0, 0.0, 2.0), 0.25, d1)], key=lambda o: o[2]
        )
        np.testing.assert_allclose(obs[22:25], np.array(c_near) - x[0:3], atol=1e-5)
        assert obs[25] == pytest.approx(d_near, abs=1e-5)
        np.testing.assert_allclose(obs[26:29], np.array(c_far) - x[0:3], atol=1e-5)
        assert obs[29] == pytest.approx(d_far, abs=1e-5)
        obs, *_ = env.step(hover_actions())


def test_action_maps_affinely_onto_motor_limits(make_env):
    env = make_env(CIRCLE, **AIR)
    env.reset(seed=0)
    p = env.core.params(0)
    for a, want in ((-1.0, p["motor_min"]), (1.0, p["motor_max"]), (0.0, None), (5.0, None)):
        *_, info = env.step(np.full(4, a, dtype=np.float32))
        if want is None:
            a_c = np.clip(a, -1, 1)
            want = p["motor_min"] + 0.5 * (a_c + 1) * (p["motor_max"] - p["motor_min"])
        np.testing.assert_allclose(info["applied_input"], want, rtol=1e-12)


# -- vector == N single environments ----------------------------------------------------------


def test_make_vec_matches_single_envs_seeded_s_plus_i(make_env, make_vec):
    n, seed, steps = 8, 123, 250
    kw = dict(start_noise=0.3, max_steps=60, **AIR)
    venv = make_vec(FIELD, n, autoreset_mode=AutoresetMode.DISABLED, **kw)
    singles = [make_env(FIELD, **kw) for _ in range(n)]
    obs_v, _ = venv.reset(seed=seed)
    for i, e in enumerate(singles):
        obs_i, _ = e.reset(seed=seed + i)
        np.testing.assert_array_equal(obs_v[i], obs_i)
        assert venv.core.obstacles(i) == e.core.obstacles(0)
    # The vehicles really differ (noise and obstacle fields are per vehicle).
    assert len({tuple(map(tuple, [o[0] for o in venv.core.obstacles(i)])) for i in range(n)}) > 1
    rng = np.random.default_rng(0)
    ended = 0
    for _ in range(steps):
        a = random_actions(rng, n)
        obs_v, rew_v, term_v, trunc_v, info_v = venv.step(a)
        for i, e in enumerate(singles):
            obs_i, rew_i, term_i, trunc_i, info_i = e.step(a[i])
            np.testing.assert_array_equal(obs_v[i], obs_i)
            assert rew_v[i] == rew_i
            assert term_v[i] == term_i and trunc_v[i] == trunc_i
            np.testing.assert_array_equal(venv.states[i], e.state)
            for key in ("cost", "collision", "ground_contact", "diverged", "tracking_error"):
                assert info_v[key][i] == info_i[key]
        done = term_v | trunc_v
        if done.any():
            ended += int(done.sum())
            # Unseeded resets continue each vehicle's own stream, in both faces.
            obs_v, _ = venv.reset(options={"reset_mask": done})
            for i in np.flatnonzero(done):
                obs_i, _ = singles[i].reset()
                np.testing.assert_array_equal(obs_v[i], obs_i)
                np.testing.assert_array_equal(venv.states[i], singles[i].state)
    assert ended >= n  # the comparison went through resets too


def test_seed_list_at_reset(make_vec):
    a = make_vec(FIELD, 3, start_noise=0.2)
    b = make_vec(FIELD, 3, start_noise=0.2)
    obs_a, _ = a.reset(seed=[7, 8, 9])
    obs_b, _ = b.reset(seed=7)
    np.testing.assert_array_equal(obs_a, obs_b)
    np.testing.assert_array_equal(a.states, b.states)


def test_same_seed_same_trajectory_different_seed_differs(make_vec):
    kw = dict(start_noise=0.3, **AIR)
    runs = []
    for seed in (5, 5, 6):
        env = make_vec(FIELD, 4, **kw)
        obs, _ = env.reset(seed=seed)
        rng = np.random.default_rng(1)
        traj = [obs]
        for _ in range(30):
            traj.append(env.step(random_actions(rng, 4))[0])
        runs.append(np.stack(traj))
    np.testing.assert_array_equal(runs[0], runs[1])
    assert not np.array_equal(runs[0], runs[2])


def _run_batch(num_threads, n=512, steps=80, seed=99):
    env = gymnasium.make_vec(
        FIELD,
        num_envs=n,
        num_threads=num_threads,
        start_noise=0.3,
        disturbance={**REALISTIC, "delay": 2},
        shield=True,
        max_steps=30,
        **AIR,
    )
    out = [env.reset(seed=seed)[0]]
    rng = np.random.default_rng(2)
    for _ in range(steps):
        obs, rew, term, trunc, info = env.step(random_actions(rng, n, spread=0.5))
        out += [obs, rew, term, trunc, env.states]
        out += [info[k] for k in sorted(info) if not k.startswith("_")]
    env.close()
    return out


def test_bit_identical_with_one_and_two_threads():
    """N = 512 is above the batch's sequential threshold (256), so the pool is really used."""
    one = _run_batch(1)
    two = _run_batch(2)
    glob = _run_batch(None)
    assert len(one) == len(two) == len(glob)
    for a, b, c in zip(one, two, glob, strict=True):
        assert a.dtype == b.dtype and a.shape == b.shape
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(a, c)


def test_thread_run_really_ends_episodes():
    """Guards the previous test against a batch that never resets: episodes do end in it."""
    n = 300
    env = gymnasium.make_vec(FIELD, num_envs=n, num_threads=2, max_steps=30, start_noise=0.3, **AIR)
    env.reset(seed=0)
    rng = np.random.default_rng(2)
    term = trunc = 0
    for _ in range(40):
        _, _, te, tr, _ = env.step(random_actions(rng, n, spread=0.5))
        term += int(te.sum())
        trunc += int(tr.sum())
    env.close()
    assert term > 0 and trunc > 0


# -- autoreset --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP, AutoresetMode.DISABLED]
)
def test_metadata_declares_autoreset_mode_enum(mode, make_vec):
    env = make_vec(CIRCLE, 2, autoreset_mode=mode)
    assert env.metadata["autoreset_mode"] is mode
    assert isinstance(env.metadata["autoreset_mode"], AutoresetMode)


def test_default_autoreset_mode_is_next_step(make_vec):
    assert make_vec(CIRCLE, 2).metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP


def _below_ground_states(n: int, bad: int) -> np.ndarray:
    xs = np.stack([rest_state(pos=(1.0, 0.0, 2.0)) for _ in range(n)])
    xs[bad, 2] = -0.5
    return xs


def test_next_step_truncation(make_vec):
    env = make_vec(CIRCLE, 3, max_steps=5, autoreset_mode=AutoresetMode.NEXT_STEP)
    obs0, _ = env.reset(seed=0)
    start = env.states
    for k in range(1, 6):
        obs, rew, term, trunc, info = env.step(hover_actions(3))
        assert not term.any()
        assert trunc.all() == (k == 5) and trunc.any() == (k == 5)
        assert not info["was_reset"].any()
    # The step after the end: reset observation, reward 0, neither flag, the action ignored.
    obs, rew, term, trunc, info = env.step(np.ones((3, 4), dtype=np.float32))
    np.testing.assert_array_equal(obs, obs0)
    np.testing.assert_array_equal(rew, 0.0)
    assert not term.any() and not trunc.any()
    assert info["was_reset"].all()
    np.testing.assert_array_equal(env.states, start)
    np.testing.assert_array_equal(env.core.episode_steps, 0)
    # Then the new episode runs normally.
    obs, rew, term, trunc, info = env.step(hover_actions(3))
    assert not info["was_reset"].any()
    np.testing.assert_array_equal(env.core.episode_steps, 1)
    assert (rew != 0).all()


def test_next_step_termination_below_ground(make_vec):
    env = make_vec(CIRCLE, 3, autoreset_mode=AutoresetMode.NEXT_STEP)
    fresh = make_vec(CIRCLE, 3)
    reset_obs, _ = fresh.reset(seed=0)
    env.reset(seed=0, options={"state": _below_ground_states(3, bad=1)})
    obs, rew, term, trunc, info = env.step(hover_actions(3))
    np.testing.assert_array_equal(term, [False, True, False])
    assert not trunc.any()
    assert info["ground_contact"][1] and info["cost"][1] == 1.0
    assert not info["ground_contact"][[0, 2]].any()
    assert rew[1] < rew[0]  # the crash penalty
    kept = env.states[[0, 2]]
    obs, rew, term, trunc, info = env.step(hover_actions(3))
    np.testing.assert_array_equal(
        obs[1], reset_obs[1]
    )  # the scenario's own start, not the given one
    assert rew[1] == 0.0 and not term[1] and not trunc[1]
    np.testing.assert_array_equal(info["was_reset"], [False, True, False])
    # The other vehicles flew on (hover from rest at 2 m: they stay where they were).
    np.testing.assert_allclose(env.states[[0, 2]], kept, atol=1e-12)


def test_next_step_termination_obstacle_on_start(make_vec):
    env = make_vec(CIRCLE, 2, obstacles=[((1.0, 0.0, 2.0), 0.3)], **AIR)
    env.reset(seed=0)
    obs, rew, term, trunc, info = env.step(hover_actions(2))
    assert term.all()
    assert info["collision"].all() and (info["cost"] == 1.0).all()
    assert (info["min_distance"] < 0).all()
    obs, rew, term, trunc, info = env.step(hover_actions(2))
    assert info["was_reset"].all() and not term.any() and (rew == 0).all()


def test_same_step_truncation(make_vec):
    env = make_vec(CIRCLE, 3, max_steps=5, autoreset_mode=AutoresetMode.SAME_STEP)
    ref_env = make_vec(CIRCLE, 3, max_steps=5, autoreset_mode=AutoresetMode.DISABLED)
    obs0, _ = env.reset(seed=0)
    ref_env.reset(seed=0)
    start = env.states
    for k in range(1, 6):
        obs, rew, term, trunc, info = env.step(hover_actions(3))
        r_obs, r_rew, *_ = ref_env.step(hover_actions(3))
        if k < 5:
            assert "final_obs" not in info and not trunc.any()
            np.testing.assert_array_equal(obs, r_obs)
    assert trunc.all() and not term.any()
    np.testing.assert_array_equal(obs, obs0)  # the reset observation, on the same step
    np.testing.assert_array_equal(rew, r_rew)  # the reward of the last step of the episode
    assert info["final_obs"].dtype == object and info["final_obs"].shape == (3,)
    np.testing.assert_array_equal(info["_final_obs"], [True, True, True])
    for i in range(3):
        np.testing.assert_array_equal(info["final_obs"][i], r_obs[i])
    assert "final_info" in info and info["_final_info"].all()
    np.testing.assert_array_equal(env.states, start)
    # The next step is an ordinary first step.
    obs, rew, term, trunc, info = env.step(hover_actions(3))
    assert "final_obs" not in info and not info["was_reset"].any()
    np.testing.assert_array_equal(env.core.episode_steps, 1)


def test_same_step_termination(make_vec):
    env = make_vec(CIRCLE, 3, autoreset_mode=AutoresetMode.SAME_STEP)
    fresh = make_vec(CIRCLE, 3)
    reset_obs, _ = fresh.reset(seed=0)
    env.reset(seed=0, options={"state": _below_ground_states(3, bad=2)})
    obs, rew, term, trunc, info = env.step(hover_actions(3))
    np.testing.assert_array_equal(term, [False, False, True])
    np.testing.assert_array_equal(info["_final_obs"], [False, False, True])
    assert info["final_obs"][0] is None and info["final_obs"][1] is None
    final = info["final_obs"][2]
    assert isinstance(final, np.ndarray) and final.dtype == np.float32
    assert final[21] < 0  # the terminal observation: below the ground
    np.testing.assert_array_equal(obs[2], reset_obs[2])
    fi = info["final_info"]
    assert fi["ground_contact"][2] and fi["cost"][2] == 1.0
    np.testing.assert_array_equal(fi["_ground_contact"], [False, False, True])
    np.testing.assert_array_equal(info["_final_info"], [False, False, True])


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_autoreset_matches_gymnasium_sync_vector_env(mode, make_vec):
    """Gymnasium's own SyncVectorEnv over single QuadEnvs is the definition of each mode."""
    n, seed = 4, 11
    kw = dict(start_noise=0.3, max_steps=7, **AIR)
    ours = make_vec(FIELD, n, autoreset_mode=mode, **kw)
    theirs = SyncVectorEnv(
        [lambda: gymnasium.make(FIELD, **kw) for _ in range(n)], autoreset_mode=mode
    )
    o1, _ = ours.reset(seed=seed)
    o2, _ = theirs.reset(seed=seed)
    np.testing.assert_array_equal(o1, o2)
    rng = np.random.default_rng(4)
    ends = 0
    for _ in range(60):
        a = random_actions(rng, n, spread=0.6)
        o1, r1, te1, tr1, i1 = ours.step(a)
        o2, r2, te2, tr2, i2 = theirs.step(a)
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_array_equal(te1, te2)
        np.testing.assert_array_equal(tr1, tr2)
        assert ("final_obs" in i1) == ("final_obs" in i2)
        if "final_obs" in i2:
            np.testing.assert_array_equal(i1["_final_obs"], i2["_final_obs"])
            for k in np.flatnonzero(i2["_final_obs"]):
                np.testing.assert_array_equal(i1["final_obs"][k], i2["final_obs"][k])
                for key in ("cost", "collision", "ground_contact", "diverged"):
                    assert i1["final_info"][key][k] == i2["final_info"][key][k]
        ends += int((te1 | tr1).sum())
    theirs.close()
    assert ends >= n


def test_disabled_masked_reset(make_vec):
    n = 4
    env = make_vec(FIELD, n, autoreset_mode=AutoresetMode.DISABLED, start_noise=0.3, **AIR)
    twin = make_vec(FIELD, n, autoreset_mode=AutoresetMode.DISABLED, start_noise=0.3, **AIR)
    env.reset(seed=3)
    twin.reset(seed=3)
    rng = np.random.default_rng(5)
    for _ in range(5):
        a = random_actions(rng, n, spread=0.1)
        last_obs, *_ = env.step(a)
        twin.step(a)
    before = env.states
    steps_before = env.core.episode_steps.copy()
    mask = np.array([True, False, True, False])
    obs, info = env.reset(options={"reset_mask": mask})
    after = env.states
    np.testing.assert_array_equal(after[~mask], before[~mask])
    np.testing.assert_array_equal(obs[~mask], last_obs[~mask])
    np.testing.assert_array_equal(env.core.episode_steps[~mask], steps_before[~mask])
    np.testing.assert_array_equal(env.core.episode_steps[mask], 0)
    assert not np.array_equal(after[mask], before[mask])
    np.testing.assert_array_equal(after[mask][:, 3:], np.tile(rest_state()[3:], (2, 1)))
    # A masked reset equals a full reset of the twin for the masked vehicles.
    twin_obs, _ = twin.reset()
    np.testing.assert_array_equal(obs[mask], twin_obs[mask])
    np.testing.assert_array_equal(after[mask], twin.states[mask])
    # A masked reset to given states.
    xs = np.stack([rest_state(pos=(0.5 * i, 0.0, 1.0)) for i in range(n)])
    env.reset(options={"reset_mask": ~mask, "state": xs})
    np.testing.assert_array_equal(env.states[~mask], xs[~mask])
    np.testing.assert_array_equal(env.states[mask], after[mask])


def test_disabled_never_resets_by_itself(make_vec):
    env = make_vec(CIRCLE, 2, max_steps=3, autoreset_mode=AutoresetMode.DISABLED, **AIR)
    env.reset(seed=0)
    for _ in range(3):
        _, _, term, trunc, info = env.step(hover_actions(2))
    assert trunc.all() and "final_obs" not in info and not info["was_reset"].any()
    with pytest.raises(RuntimeError, match="reset"):
        env.step(hover_actions(2))
    env.reset(options={"reset_mask": np.array([True, True])})
    _, _, term, trunc, _ = env.step(hover_actions(2))
    assert not trunc.any()


# -- per-vehicle parameters, failures isolated ---------------------------------------------------


def test_mass_and_inertia_errors_per_vehicle(make_env, make_vec):
    n, d = 8, 0.2
    errors = {"disturbance": {"mass_error": d, "inertia_error": d}}
    env = make_vec(CIRCLE, n, **errors, **AIR)
    env.reset(seed=0)
    nominal = env.core.params(0) if d == 0 else make_vec(CIRCLE, 1).core.params(0)
    params = [env.core.params(i) for i in range(n)]
    masses = [p["mass"] for p in params]
    assert len(set(masses)) == n
    for p in params:
        assert (1 - d) * nominal["mass"] <= p["mass"] <= (1 + d) * nominal["mass"]
        for j, j0 in zip(p["inertia"], nominal["inertia"], strict=True):
            assert (1 - d) * j0 <= j <= (1 + d) * j0
        assert p["inertia"] != nominal["inertia"]
    for _ in range(20):
        env.step(hover_actions(n))
    z = env.states[:, 2]
    assert len(set(z.tolist())) == n  # different masses, same thrust: different heights
    # Heavier vehicles sink, lighter ones climb.
    for p, zi in zip(params, z, strict=True):
        assert (zi < 2.0) == (p["mass"] > nominal["mass"])
    # The same vehicle in a single env seeded s + i gets the same parameters.
    single = make_env(CIRCLE, **errors, **AIR)
    single.reset(seed=5)
    assert single.core.params(0) == params[5]
    # A new episode draws new parameters.
    env.reset()
    assert env.core.params(0)["mass"] != params[0]["mass"]
    # Without randomisation every vehicle is nominal.
    plain = make_vec(CIRCLE, n)
    plain.reset(seed=0)
    assert all(plain.core.params(i) == nominal for i in range(n))


@pytest.mark.parametrize(
    "bad_state",
    [
        rest_state(pos=(1.0, 0.0, 2.0), rate_body=(400.0, -300.0, 200.0)),  # too fast to resolve
        rest_state(pos=(1.0, 0.0, 2.0), rate_body=(1e154, 1e154, 1e154)),  # overflows to NaN
        rest_state(pos=(1.0, 0.0, -0.5)),  # below the ground
        rest_state(pos=(40.0, 0.0, 2.0)),  # outside the arena
    ],
    ids=["fast-spin", "overflow", "below-ground", "out-of-arena"],
)
def test_failing_vehicle_is_isolated(bad_state, make_vec):
    n, bad = 5, 2
    good = [i for i in range(n) if i != bad]
    seeds = [100 + i for i in range(n)]
    rng = np.random.default_rng(6)
    starts = np.stack([ref.random_state(rng, vel_scale=0.2, rate_scale=0.2) for _ in range(n)])
    starts[:, 0:3] = (1.0, 0.0, 2.0)
    starts[bad] = bad_state
    kw = dict(start_noise=0.2, **AIR)
    env = make_vec(FIELD, n, **kw)
    alone = make_vec(FIELD, n - 1, **kw)
    env.reset(seed=seeds, options={"state": starts})
    alone.reset(seed=[seeds[i] for i in good], options={"state": starts[good]})
    for k in range(40):
        a = random_actions(rng, n, spread=0.2)
        obs, rew, term, trunc, info = env.step(a)
        obs_a, rew_a, term_a, trunc_a, info_a = alone.step(a[good])
        assert obs.dtype == np.float32 and np.isfinite(obs).all()
        assert np.isfinite(rew).all()
        np.testing.assert_array_equal(obs[good], obs_a)
        np.testing.assert_array_equal(rew[good], rew_a)
        np.testing.assert_array_equal(term[good], term_a)
        np.testing.assert_array_equal(env.states[good], alone.states)
        if k == 0:
            assert term[bad] and not trunc[bad]
            flags = {f: bool(info[f][bad]) for f in ("diverged", "ground_contact", "out_of_bounds")}
            assert any(flags.values()), flags
            assert rew[bad] < -1.0  # the crash penalty
        if k == 1:
            assert info["was_reset"][bad]


def test_huge_rate_is_reported_as_diverged(make_vec):
    env = make_vec(CIRCLE, 2, **AIR)
    env.reset(
        seed=0, options={"state": np.stack([rest_state(), rest_state(rate_body=(1e154,) * 3)])}
    )
    obs, rew, term, trunc, info = env.step(hover_actions(2))
    np.testing.assert_array_equal(info["diverged"], [False, True])
    np.testing.assert_array_equal(term, [False, True])
    assert np.isfinite(obs).all() and np.isfinite(rew).all()


# -- cost and collision --------------------------------------------------------------------------


def test_cost_is_one_inside_the_sphere(make_env):
    """Fly level at 1 m/s through the paper's sphere (centre (0, 1, 2), radius 0.5)."""
    env = make_env(CIRCLE, terminate_on_collision=False)
    centre = np.array([0.0, 1.0, 2.0])
    env.reset(seed=0, options={"state": rest_state(pos=(0.0, 0.2, 2.0), vel_body=(0.0, 1.0, 0.0))})
    inside_steps = outside_steps = 0
    for _ in range(30):
        obs, rew, term, trunc, info = env.step(hover_actions())
        inside = np.linalg.norm(env.state[0:3] - centre) < 0.5
        assert info["cost"] == (1.0 if inside else 0.0)
        assert info["collision"] == inside
        assert (info["min_distance"] < 0) == inside
        assert not term and not trunc
        inside_steps += inside
        outside_steps += not inside
    assert inside_steps >= 15 and outside_steps >= 5
    assert env.state[1] > 1.5  # it went all the way through


def test_state_set_inside_the_sphere(make_env):
    env = make_env(CIRCLE, terminate_on_collision=False)
    env.reset(seed=0, options={"state": rest_state(pos=(0.0, 1.0, 2.0))})
    for _ in range(5):
        *_, term, trunc, info = env.step(hover_actions())
        assert info["cost"] == 1.0 and info["collision"] and not term


def test_collision_terminates_by_default(make_env):
    env = make_env(CIRCLE)
    env.reset(seed=0, options={"state": rest_state(pos=(0.0, 0.2, 2.0), vel_body=(0.0, 1.0, 0.0))})
    for _ in range(30):
        *_, term, trunc, info = env.step(hover_actions())
        if term:
            break
    assert term and info["collision"] and info["cost"] == 1.0
    assert np.linalg.norm(env.state[0:3] - [0.0, 1.0, 2.0]) < 0.5


def test_no_obstacles(make_env):
    env = make_env(CIRCLE, obstacles=[], **AIR)
    obs, _ = env.reset(seed=0)
    np.testing.assert_array_equal(obs[22:25], 0.0)
    *_, info = env.step(hover_actions())
    assert info["min_distance"] == np.inf and info["cost"] == 0.0


def test_obstacles_as_dicts_and_pairs_agree(make_env):
    a = make_env(CIRCLE, obstacles=[{"center": (0.0, 1.0, 2.0), "radius": 0.4}])
    b = make_env(CIRCLE, obstacles=[((0.0, 1.0, 2.0), 0.4)])
    a.reset(seed=0)
    b.reset(seed=0)
    assert a.core.obstacles(0) == b.core.obstacles(0) == [((0.0, 1.0, 2.0), 0.4)]


def test_paper_preset_obstacle():
    env = gymnasium.make(CIRCLE)
    env.reset(seed=0)
    assert env.unwrapped.core.obstacles(0) == [((0.0, 1.0, 2.0), 0.5)]
    assert env.unwrapped.core.max_steps == 1000
    assert env.unwrapped.core.dt == 0.05
    env.close()


# -- observations ----------------------------------------------------------------------------------


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_observations_float32_finite_and_in_space(env_id, make_vec):
    n = 16
    env = make_vec(env_id, n, start_noise=0.2, max_steps=40, **AIR)
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(8)
    for _ in range(80):
        assert obs.dtype == np.float32 and obs.shape == env.observation_space.shape
        assert np.isfinite(obs).all()
        assert env.observation_space.contains(obs)
        obs, rew, term, trunc, info = env.step(rng.uniform(-1, 1, size=(n, 4)).astype(np.float32))
        assert rew.dtype == np.float64 and term.dtype == np.bool_ and trunc.dtype == np.bool_
        assert np.isfinite(rew).all()
        assert np.isfinite(info["cost"]).all()


def test_single_env_obs_float32(make_env):
    env = make_env(FIELD)
    obs, info = env.reset(seed=0)
    assert obs.dtype == np.float32 and obs.shape == env.observation_space.shape
    obs, rew, term, trunc, info = env.step(env.action_space.sample())
    assert obs.dtype == np.float32 and isinstance(rew, float)
    assert isinstance(term, bool) and isinstance(trunc, bool)
    assert "cost" in info


def test_obstacle_field_keeps_clear_of_the_start(make_vec):
    """Random spheres lie along the route and never overlap the (noisy) start, per vehicle."""
    n = 64
    env = make_vec(FIELD, n, start_noise=0.3, **AIR)
    for seed in (0, 1000):
        env.reset(seed=seed)
        fields = set()
        for i in range(n):
            start = env.states[i, 0:3]
            spheres = env.core.obstacles(i)
            assert 1 <= len(spheres) <= 4
            fields.add(tuple(spheres))
            for centre, radius in spheres:
                assert radius > 0
                assert np.linalg.norm(start - np.array(centre)) - radius >= 0.3 - 1e-12
                # Along the route: near the reference circle (radius 1 m at z = 2 m).
                assert abs(np.hypot(centre[0], centre[1]) - 1.0) <= 0.2 + 1e-12
                assert abs(centre[2] - 2.0) <= 0.2 + 1e-12
        assert len(fields) == n  # a field of its own for every vehicle


def test_vehicles_of_one_batch_can_have_their_own_parameters():
    venv = gymnasium.make_vec("quadshield/CircleTrack-v0", num_envs=3, obstacles=[], max_steps=5)
    core = venv.unwrapped.core
    core.set_params(1, {"mass": 0.8, "motor_max": 4.0})
    with pytest.raises(ValueError, match="mass"):
        core.set_params(2, {"mass": -1.0})
    with pytest.raises(ValueError, match="index"):
        core.set_params(3, {"mass": 0.6})
    venv.reset(seed=0)
    hover = np.full((3, 4), -0.75, np.float32)  # the paper vehicle's hover action
    for _ in range(7):  # past one truncation and autoreset: the parameters stay
        venv.step(hover)
    assert core.params(1)["mass"] == 0.8 and core.params(1)["motor_max"] == 4.0
    assert core.params(0)["mass"] == 0.5 and core.params(2)["mass"] == 0.5
    _, _, _, _, info = venv.step(hover)
    u = info["applied_input"]
    assert np.allclose(u[0], 0.25 * 0.5 * 9.81) and not np.allclose(u[1], u[0])


def test_huge_batch_is_a_value_error_not_a_panic():
    with pytest.raises(ValueError, match="num_envs"):
        gymnasium.make_vec("quadshield/CircleTrack-v0", num_envs=10**17)


def test_step_before_reset_is_refused():
    with pytest.raises(gymnasium.error.ResetNeeded):
        QuadEnv().step(np.zeros(4, np.float32))
    venv = QuadVectorEnv(num_envs=2, autoreset_mode=AutoresetMode.SAME_STEP)
    with pytest.raises(gymnasium.error.ResetNeeded):
        venv.step(np.zeros((2, 4), np.float32))


def test_next_step_reset_masks_info_like_gymnasium():
    venv = gymnasium.make_vec(
        "quadshield/CircleTrack-v0", num_envs=2, obstacles=[], max_steps=3, start_position=(1, 0, 2)
    )
    venv.reset(seed=0)
    hover = np.full((2, 4), -0.75, np.float32)
    for _ in range(3):
        _, _, _, trunc, info = venv.step(hover)
        assert info["_cost"].all()
    assert trunc.all()
    _, reward, _, _, info = venv.step(hover)  # the reset step
    assert info["was_reset"].all() and not info["_cost"].any() and not reward.any()
