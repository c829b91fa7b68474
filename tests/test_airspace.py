"""Shared airspaces through the Python faces: the swap, vehicle collisions in `info` and `cost`,
clear errors for bad sizes, snapshots and thread independence (docs/airspace.md)."""

from __future__ import annotations

import copy
import pickle

import gymnasium as gym
import numpy as np
import pytest
from conftest import ROOT, load_example

import quadshield  # noqa: F401  (registers the ids)
from quadshield.mpc import MPCPolicy

DISABLED = gym.vector.AutoresetMode.DISABLED


def _swap(num_envs: int = 16, **kwargs):
    return gym.make_vec("quadshield/Swap-v0", num_envs=num_envs, **kwargs)


def test_the_swap_starts_each_airspace_on_its_circle_and_aims_at_the_opposite_point():
    env = _swap(16)
    env.reset(seed=0)
    xyz = env.unwrapped.states[:, :3]
    angles = 2 * np.pi * np.arange(8) / 8
    ring = np.stack([3 * np.cos(angles), 3 * np.sin(angles), np.full(8, 2.0)], axis=1)
    np.testing.assert_allclose(xyz[:8], ring, atol=1e-12)
    np.testing.assert_array_equal(xyz[:8], xyz[8:])  # two airspaces, the same layout
    core = env.unwrapped.core
    for i in range(8):
        start, v0 = core.reference(0.0, i)
        goal, v1 = core.reference(10.0, i)
        np.testing.assert_allclose(start, ring[i], atol=1e-12)
        np.testing.assert_allclose(goal, -ring[i] + [0, 0, 4.0], atol=1e-12)
        np.testing.assert_allclose(np.array(v0) * 10.0, -2 * ring[i] * [1, 1, 0], atol=1e-9)
        assert list(v1) == [0.0, 0.0, 0.0]
    # The swap of 32 on the same circle (0.59 m between starts) starts where it is placed.
    env = _swap(32, airspace_size=32)
    env.reset(seed=0)
    core = env.unwrapped.core
    starts = np.array([core.reference(0.0, i)[0] for i in range(32)])
    np.testing.assert_allclose(env.unwrapped.states[:, :3], starts, atol=1e-12)


def test_the_mpc_flies_every_vehicle_into_the_middle_without_a_shield_and_collisions_count():
    env = _swap(8, autoreset_mode=DISABLED)
    obs, _ = env.reset(seed=0)
    policy = MPCPolicy(env)
    collided = np.zeros(8, bool)
    for _ in range(400):
        obs, _r, terminated, _t, info = env.step(policy.predict(obs)[0])
        hit = info["vehicle_collision"]
        assert np.all(info["cost"][hit] == 1.0)
        assert np.all(terminated[hit])
        np.testing.assert_array_equal(hit, info["min_separation"] < 0)
        collided |= hit
        if collided.all():
            break
    assert collided.all()


@pytest.mark.parametrize("vehicles", [8, 16])
def test_behind_the_shield_the_mpc_swap_has_no_collision_and_blind_to_the_others_it_has(vehicles):
    def collided(shield):
        env = _swap(vehicles, airspace_size=vehicles, autoreset_mode=DISABLED, shield=shield)
        obs, _ = env.reset(seed=0)
        policy = MPCPolicy(env)
        hit = np.zeros(vehicles, bool)
        least = np.inf
        for _ in range(400):
            obs, _r, terminated, truncated, info = env.step(policy.predict(obs)[0])
            hit |= info["vehicle_collision"]
            least = min(least, info["min_separation"].min())
            if (terminated | truncated).all():
                break
        return int(hit.sum()), least

    count, least = collided(True)
    assert count == 0 and least > 0, (count, least)
    # The airspace-wide verification alone keeps them apart too; with neither it, nor the
    # pairwise rows, every vehicle meets another.
    count, least = collided({"vehicles": False})
    assert count == 0 and least >= 0, (count, least)
    assert collided({"vehicles": False, "verify_vehicles": False})[0] == vehicles


def _mpc_swap(k: int, shield: dict, heading_frame: bool = False) -> tuple[int, int]:
    """One airspace of the swap of `k` flown 400 steps by the MPC behind `shield`, without an
    autoreset: (vehicles in a collision, vehicles within 0.2 m of their goal at the end)."""
    env = _swap(k, airspace_size=k, autoreset_mode=DISABLED, shield=shield)
    obs, _ = env.reset(seed=0)
    policy = MPCPolicy(env, heading_frame=heading_frame)
    hit = np.zeros(k, bool)
    for _ in range(400):
        obs, _r, terminated, truncated, info = env.step(policy.predict(obs)[0])
        hit |= info["vehicle_collision"]
    arrived = np.linalg.norm(obs[:, :3], axis=1) < 0.2
    return int(hit.sum()), int(arrived.sum())


def test_one_pairwise_row_lets_the_heading_frame_mpc_through_the_swap_of_16():
    # The measured case of docs/airspace_shield.md: with one pairwise row per vehicle (not 8) the
    # MPC in its heading frame brings all 16 to their goals without a contact; with 8 the rows
    # jam the crowd. A bad count names the setting.
    def flown(rows):
        return _mpc_swap(16, {"vehicle_rows": rows}, heading_frame=True)

    assert flown(1) == (0, 16)
    assert flown(None) == flown(1)  # the default behind the airspace-wide verification
    assert flown(8)[1] < 16
    with pytest.raises(ValueError, match="shield.vehicle_rows"):
        _swap(16, airspace_size=16, shield={"vehicle_rows": 0})
    with pytest.raises(TypeError, match="shield.vehicle_rows.*integer or None"):
        _swap(16, airspace_size=16, shield={"vehicle_rows": 1.5})


def test_blends_let_more_of_the_mpcs_swap_of_8_through_and_a_bad_count_names_the_setting():
    # The measured case of docs/airspace_shield.md: the MPC (hover frame) behind the default
    # shield brings 5 of 8 to their goals, with two blends 7; neither meets another vehicle.
    def flown(blend):
        return _mpc_swap(8, {"blend": blend})

    assert flown(0) == (0, 5)
    assert flown(2) == (0, 7)
    for bad in (-1, 9):
        with pytest.raises(ValueError, match="shield.blend"):
            _swap(8, airspace_size=8, shield={"blend": bad})
    with pytest.raises(TypeError, match="shield.blend"):
        _swap(8, airspace_size=8, shield={"blend": 1.5})


def test_without_the_airspace_wide_verification_the_default_is_eight_rows():
    # verify_vehicles=False: the rows are all that steers the vehicles apart, so the default
    # gives each eight (one lets the MPC's swap of 16 meet; docs/airspace_shield.md).
    def hits(rows):
        shield = {"verify_vehicles": False, "vehicle_rows": rows}
        env = _swap(
            16,
            airspace_size=16,
            autoreset_mode=DISABLED,
            terminate_on_collision=False,
            shield=shield,
        )
        obs, _ = env.reset(seed=0)
        policy = MPCPolicy(env)
        hit = np.zeros(16, bool)
        for _ in range(400):
            obs, _r, terminated, truncated, info = env.step(policy.predict(obs)[0])
            hit |= info["vehicle_collision"]
        return int(hit.sum())

    assert hits(None) == hits(8)
    assert hits(1) > hits(8)


def test_alone_the_info_has_no_airspace_columns():
    env = gym.make_vec("quadshield/CircleTrack-v0", num_envs=2)
    env.reset(seed=0)
    info = env.step(np.zeros((2, 4), np.float32))[4]
    assert "vehicle_collision" not in info and "min_separation" not in info
    single = gym.make("quadshield/Swap-v0")  # one vehicle flying its leg alone
    single.reset(seed=0)
    assert "vehicle_collision" not in single.step(np.zeros(4, np.float32))[4]


@pytest.mark.parametrize(
    "env_id, num_envs, size, error",
    [
        ("quadshield/CircleTrack-v0", 4, 0, ValueError),
        ("quadshield/CircleTrack-v0", 10, 3, ValueError),
        ("quadshield/CircleTrack-v0", 4, 8, ValueError),
        ("quadshield/ObstacleField-v0", 4, 2, ValueError),
        ("quadshield/CircleTrack-v0", 4, "2", TypeError),
        ("quadshield/Swap-v0", 12, None, ValueError),  # the swap's 8 does not divide 12
    ],
)
def test_a_bad_airspace_size_names_the_setting(env_id, num_envs, size, error):
    kwargs = {} if size is None else {"airspace_size": size}
    with pytest.raises(error, match="airspace_size"):
        gym.make_vec(env_id, num_envs=num_envs, **kwargs)


def _run(env, steps: int = 40, seed: int = 1):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(steps):
        obs, r, te, tr, info = env.step(rng.uniform(-1, 1, (env.num_envs, 4)).astype(np.float32))
        out.append((obs, r, te, info["min_separation"], info["vehicle_collision"]))
    return out


def _same(a, b):
    for x, y in zip(a, b, strict=True):
        for u, v in zip(x, y, strict=True):
            np.testing.assert_array_equal(u, v)


@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
def test_a_copied_airspace_continues_bit_for_bit(how):
    env = _swap(16, shield=True)
    env.reset(seed=2)
    _run(env, 15)
    twin = pickle.loads(pickle.dumps(env)) if how == "pickle" else copy.deepcopy(env)
    _same(_run(env), _run(twin))


@pytest.mark.parametrize("shield", [False, True])
def test_airspaces_do_not_depend_on_the_thread_count(shield):
    runs = []
    for threads in (1, 2):
        env = gym.make_vec(
            "quadshield/CircleTrack-v0",
            num_envs=512,
            airspace_size=64,
            obstacles=[],
            vehicle_radius=0.15,
            start_noise=1.0,
            num_threads=threads,
            shield=shield,
        )
        env.reset(seed=3)
        runs.append(_run(env, 60))
    if not shield:
        assert any(step[4].any() for step in runs[0]), "vehicles meet under random actions"
    _same(*runs)


def test_the_observation_lists_the_nearest_vehicles_of_the_airspace():
    plain = _swap(8)
    env = _swap(8, obs_neighbours=2)
    assert env.single_observation_space.shape[0] == plain.single_observation_space.shape[0] + 14
    obs, _ = env.reset(seed=0)
    xyz = env.unwrapped.states[:, :3]
    first = obs[0, -14:-7]
    # Vehicles 1 and 7 are equally near vehicle 0: the lower index comes first.
    np.testing.assert_allclose(first[:3], xyz[1] - xyz[0], atol=1e-6)
    np.testing.assert_allclose(first[3:6], 0.0)
    np.testing.assert_allclose(first[6], np.linalg.norm(xyz[1] - xyz[0]) - 0.3, atol=1e-6)
    np.testing.assert_allclose(obs[0, -7:-4], xyz[7] - xyz[0], atol=1e-6)
    # Alone, the slots are absent: zeros and the far distance.
    alone = gym.make("quadshield/Swap-v0", obs_neighbours=1)
    o, _ = alone.reset(seed=0)
    np.testing.assert_array_equal(o[-7:], [0, 0, 0, 0, 0, 0, 10.0])


def test_the_pettingzoo_face_passes_the_parallel_api_test():
    pytest.importorskip("pettingzoo")
    from pettingzoo.test import parallel_api_test

    from quadshield.airspace import parallel_env

    parallel_api_test(parallel_env(num_vehicles=8), num_cycles=200)
    parallel_api_test(parallel_env(num_vehicles=8, shield=True), num_cycles=50)
    parallel_api_test(parallel_env(num_vehicles=16, scenario="airspace"), num_cycles=100)
    parallel_api_test(
        parallel_env(
            num_vehicles=4,
            scenario="paper",
            obstacles=[],
            vehicle_radius=0.15,
            start_spread=[2.0, 2.0, 0.0],
        )
    )


def test_the_pettingzoo_face_flies_the_engine_and_drops_ended_agents():
    pytest.importorskip("pettingzoo")
    from quadshield.airspace import parallel_env

    env = parallel_env(num_vehicles=8, obs_neighbours=2)
    obs, infos = env.reset(seed=0)
    assert sorted(obs) == sorted(env.possible_agents) and obs["vehicle_0"].shape == (36,)
    policy = MPCPolicy(env.core)
    collided = set()
    while env.agents:
        # (The MPC reads the engine's states; the observation only fixes the shape.)
        actions = policy.predict(np.zeros((8, env.core.obs_dim), np.float32))[0]
        live = list(env.agents)
        obs, rewards, terms, truncs, infos = env.step(
            {a: actions[int(a.split("_")[1])] for a in live}
        )
        assert set(obs) == set(live) and set(env.agents) <= set(live)
        collided |= {a for a in live if infos[a]["vehicle_collision"]}
        if len(live) >= 2:  # an agent's last observation still lists its nearest neighbour
            assert all(obs[a][-8] < 10.0 for a in live)
        for a in collided & set(live):
            assert terms[a] and rewards[a] < 0 and infos[a]["cost"] == 1.0
    assert len(collided) == 8  # the MPC flies every vehicle into the middle
    with pytest.raises(ValueError, match="actions"):
        env.step({"vehicle_0": np.zeros(4)})
    for bad, error in ((0, ValueError), ("8", TypeError)):
        with pytest.raises(error, match="num_vehicles"):
            parallel_env(num_vehicles=bad)
    with pytest.raises(ValueError, match="airspace_size"):
        parallel_env(num_vehicles=8, airspace_size=4)


def test_the_airspace_bench_measures_behind_the_shield_too():
    from quadshield.bench import airspace

    rows = [
        r
        for shield in (False, True)
        for r in airspace.measure(num_envs=32, sizes=(1, 16), steps=3, blocks=1, shield=shield)
    ]
    assert [(r["shield"], r["airspace_size"]) for r in rows] == [
        (False, 1),
        (False, 16),
        (True, 1),
        (True, 16),
    ]
    assert all(r["interventions_per_1000"] is None for r in rows[:2])
    assert all(r["interventions_per_1000"] >= 0 for r in rows[2:])
    assert all(r["unflagged_collisions_per_1000"] is None for r in rows[:2])
    assert all(
        0 <= r["unflagged_collisions_per_1000"] <= r["vehicle_collisions_per_1000"]
        for r in rows[2:]
    )
    assert rows[0]["ratio_to_alone"] == 1.0 and rows[2]["ratio_to_alone"] == 1.0
    table = airspace.format_table(rows)
    assert table.count("| on |") == 2 and table.count("| off |") == 2


def _goals(env) -> np.ndarray:
    """Each vehicle's goal: where its reference holds."""
    core = env.unwrapped.core
    return np.array([core.reference(1e6, i)[0] for i in range(env.num_envs)])


def _separations(goals: np.ndarray, k: int) -> np.ndarray:
    """The least distance between two goals of each airspace of `k`."""
    out = []
    for a in range(len(goals) // k):
        g = goals[a * k : (a + 1) * k]
        d = np.linalg.norm(g[:, None] - g[None], axis=-1) + np.eye(k) * 1e9
        out.append(d.min())
    return np.array(out)


def test_random_goals_each_vehicle_flies_a_leg_of_its_own_to_a_goal_in_the_box():
    env = gym.make_vec("quadshield/Airspace-v0", num_envs=32)
    env.reset(seed=0)
    core, xyz = env.unwrapped.core, env.unwrapped.states[:, :3]
    goals = _goals(env)
    assert (goals >= [-4, -4, 1]).all() and (goals <= [4, 4, 3]).all()
    assert (_separations(goals, 16) >= 1.0).all()
    assert len(np.unique(goals.round(9), axis=0)) == 32
    for i in range(32):
        start, v0 = core.reference(0.0, i)
        np.testing.assert_array_equal(start, xyz[i])  # the leg starts at the (placed) start
        leg = goals[i] - xyz[i]
        if np.linalg.norm(leg) > 0.1:
            np.testing.assert_allclose(np.linalg.norm(v0), 1.0, rtol=1e-12)  # at 1 m/s
            np.testing.assert_allclose(v0, leg / np.linalg.norm(leg), rtol=1e-9, atol=1e-12)
    # The same seed draws the same goals; another seed others.
    env.reset(seed=0)
    np.testing.assert_array_equal(_goals(env), goals)
    env.reset(seed=1)
    assert not np.allclose(_goals(env), goals)


def test_random_goals_are_drawn_again_at_every_reset_apart_from_the_others():
    env = gym.make_vec(
        "quadshield/Airspace-v0", num_envs=16, max_steps=20, goals={"separation": 1.5}
    )
    env.reset(seed=4)
    first = _goals(env)
    rng = np.random.default_rng(0)
    for _ in range(45):  # two autoresets of every vehicle
        env.step(rng.uniform(-0.2, 0.2, (16, 4)).astype(np.float32))
        assert _separations(_goals(env), 16).min() >= 1.5
    assert not np.isin(_goals(env), first).any()


def test_a_copied_random_goals_airspace_continues_bit_for_bit():
    env = gym.make_vec("quadshield/Airspace-v0", num_envs=16, shield=True, max_steps=30)
    env.reset(seed=2)
    _run(env, 35)  # past an autoreset: its goals drawn anew
    twin = pickle.loads(pickle.dumps(env))
    np.testing.assert_array_equal(_goals(twin), _goals(env))
    _same(_run(env), _run(twin))


def test_random_goals_do_not_depend_on_the_thread_count():
    runs = []
    for threads in (1, 2):
        env = gym.make_vec(
            "quadshield/Airspace-v0", num_envs=256, num_threads=threads, max_steps=25
        )
        env.reset(seed=6)
        runs.append(_run(env, 60) + [(_goals(env),)])
    _same(*runs)


def test_the_mpc_flies_each_vehicle_alone_to_its_own_goal():
    env = gym.make_vec(
        "quadshield/Airspace-v0", num_envs=8, airspace_size=1, autoreset_mode=DISABLED
    )
    obs, _ = env.reset(seed=5)
    goals, mpc = _goals(env), MPCPolicy(env)
    for _ in range(400):
        obs, *_ = env.step(mpc.predict(obs)[0])
    err = np.linalg.norm(env.unwrapped.states[:, :3] - goals, axis=1)
    assert err.max() < 0.2, err


def test_bad_goals_name_the_setting():
    with pytest.raises(ValueError, match=r"goals\.high"):
        gym.make_vec("quadshield/Airspace-v0", num_envs=16, goals={"high": [0, 0, 0]})
    with pytest.raises(ValueError, match=r"goals\.speed"):
        gym.make_vec("quadshield/Airspace-v0", num_envs=16, goals={"speed": 0})
    with pytest.raises(ValueError, match="task"):
        gym.make_vec("quadshield/Airspace-v0", num_envs=16, airspace_size=1, obstacles="random")


def test_the_random_airspace_example_counts_contacts_and_flags():
    example = load_example("airspace_random")
    assert example.arena(1024)["arena_half_width"] == 33.0  # 64 × 64 × 2 m: 8 m³ per vehicle
    bare, shielded = (example.run(64, shield, 5000) for shield in (False, True))
    assert bare["vehicle_steps"] >= 5000 and bare["contacts"] > 0 and bare["flagged"] == 0
    assert 0 <= shielded["flagged"] <= shielded["contacts"] < bare["contacts"]
    assert shielded["ground_contacts"] == 0 and shielded["out_of_bounds"] == 0


def test_the_swap_example_flies_turned_circles_and_names_a_bad_shield():
    import subprocess
    import sys

    example = load_example("swap")
    path = ROOT / "examples" / "swap.py"
    turned = example.fly(4, False, steps=40, phase=0.3)
    assert turned["phase"] == 0.3 and turned["vehicles"] == 4
    # (What it sets: vehicle 0 starts at the phase's angle on the 3 m circle.)
    env = gym.make_vec("quadshield/Swap-v0", num_envs=4, airspace_size=4, swap={"phase": 0.3})
    start = env.core.reference(0.0, 0)[0]
    assert np.allclose(start[:2], [3 * np.cos(0.3), 3 * np.sin(0.3)])
    assert "phase" not in example.fly(4, False, steps=40)
    wide = example.fly(4, False, steps=40, phase=0.3, radius=4.0)
    assert wide["radius"] == 4.0 and wide["phase"] == 0.3
    assert wide["least_separation_m"] > turned["least_separation_m"]  # (farther apart: applied)
    # The swap of 4 jams for good in the heading frame: every vehicle is a miss, held in backup;
    # the swap of 8 arrives, none missed.
    jam = example.fly(4, True, heading_frame=True, misses=True)
    assert jam["at_goal_without_collision"] == 0 and len(jam["misses"]) == 4
    for miss in jam["misses"]:
        assert miss["error_m"] >= 0.2 and miss["longest_backup_steps"] > 100
        assert miss["last_100_statuses"]["backup"] > 50 and miss["speed_m_s"] < 0.1
    assert example.fly(8, True, heading_frame=True, misses=True)["misses"] == []
    bad = subprocess.run(
        [sys.executable, str(path), "--shields", "shield,nope", "--vehicles", "4"],
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2 and "--shields" in bad.stderr and "nope" in bad.stderr
