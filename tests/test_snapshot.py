"""Snapshots: every env pickles and deep-copies, and a copy continues bit for bit as the
original does (states, random streams, episode times, pending autoresets, the shield's memory,
the settings, the Python side's state); a damaged blob is a ValueError; a copy is independent."""

from __future__ import annotations

import copy
import pickle
import subprocess
import sys

import gymnasium
import numpy as np
import pytest
from conftest import CIRCLE, ENV_IDS, FIELD
from gymnasium.vector import AutoresetMode

from quadshield import _core, disturbance_preset
from quadshield.sb3 import SB3VecEnv

#: Realistic disturbance with a control delay of 2, short episodes flown from the air, so that
#: every test crosses episode ends (truncations at 25 steps, crashes of the random actions).
SETTINGS = {
    "disturbance": {**disturbance_preset("realistic"), "delay": 2},
    "max_steps": 25,
    "start_position": (1.0, 0.0, 2.0),
    "start_noise": 0.2,
    "obs_previous_action": True,
    "obs_shield_correction": True,
}
#: Before the copy, after it.
BEFORE, AFTER = 13, 40
COPIES = {"pickle": lambda env: pickle.loads(pickle.dumps(env)), "deepcopy": copy.deepcopy}


def assert_same(a, b, where="out"):
    """`a` and `b` are bit for bit the same: arrays (dtype, shape and bytes), nested dicts,
    lists, object arrays and scalars."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), where
        for k in a:
            assert_same(a[k], b[k], f"{where}[{k!r}]")
    elif isinstance(a, (list, tuple)):
        assert type(a) is type(b) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"{where}[{i}]")
    elif isinstance(a, np.ndarray) and a.dtype == object:
        assert isinstance(b, np.ndarray) and b.dtype == object and a.shape == b.shape, where
        assert_same(a.tolist(), b.tolist(), where)
    elif isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray), where
        assert (a.dtype, a.shape) == (b.dtype, b.shape), where
        assert a.tobytes() == b.tobytes(), where
    elif a is None:
        assert b is None, where
    else:
        assert type(a) is type(b), where
        assert np.asarray(a).tobytes() == np.asarray(b).tobytes(), f"{where}: {a} != {b}"


def _actions(rng, shape):
    # Around hover (-0.75 per motor) with enough spread to crash now and then.
    return np.clip(-0.75 + rng.normal(0.0, 0.35, shape), -1, 1).astype(np.float32)


def _fly_single(env, rng, steps):
    """`steps` steps of a single env (reset without a seed at each episode end: the streams go
    on); returns everything it gave, and how many episodes ended."""
    out, ends = [], 0
    for _ in range(steps):
        o, r, te, tr, info = env.step(_actions(rng, (4,)))
        out.append((o, r, te, tr, info, env.unwrapped.state, env.unwrapped.time))
        if te or tr:
            ends += 1
            out.append(env.reset())
    return out, ends


@pytest.mark.parametrize("how", sorted(COPIES))
@pytest.mark.parametrize("shield", [False, True])
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_single_env_copy_continues_bit_for_bit(env_id, shield, how):
    env = gymnasium.make(env_id, shield=shield, **SETTINGS)
    env.reset(seed=5)
    env.action_space.seed(2)
    _fly_single(env, np.random.default_rng(0), BEFORE)
    twin = COPIES[how](env)
    assert_same(twin.unwrapped.state, env.unwrapped.state)
    assert twin.unwrapped.time == env.unwrapped.time > 0
    a, ends = _fly_single(env, np.random.default_rng(1), AFTER)
    b, _ = _fly_single(twin, np.random.default_rng(1), AFTER)
    assert ends >= 1
    assert_same(a, b)
    # The Python side too: the action space's stream and the env's own generator.
    assert_same(env.action_space.sample(), twin.action_space.sample())
    assert env.unwrapped.np_random.integers(2**62) == twin.unwrapped.np_random.integers(2**62)


def _fly_vector(env, rng, steps):
    out, ends = [], 0
    for _ in range(steps):
        step = env.step(_actions(rng, (env.num_envs, 4)))
        out.append(step)
        ends += int(np.count_nonzero(step[2] | step[3]))
        if env.autoreset_mode == AutoresetMode.DISABLED and (step[2] | step[3]).any():
            out.append(env.reset(options={"reset_mask": step[2] | step[3]}))
    return out, ends


@pytest.mark.parametrize("how", sorted(COPIES))
@pytest.mark.parametrize(
    "mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP, AutoresetMode.DISABLED]
)
@pytest.mark.parametrize("shield", [False, True])
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_vector_env_copy_continues_bit_for_bit(env_id, shield, mode, how):
    env = gymnasium.make_vec(env_id, num_envs=3, autoreset_mode=mode, shield=shield, **SETTINGS)
    env.reset(seed=7)
    _fly_vector(env, np.random.default_rng(0), BEFORE)
    twin = COPIES[how](env)
    assert_same(twin.unwrapped.states, env.unwrapped.states)
    assert_same(twin.unwrapped.times, env.unwrapped.times)
    a, ends = _fly_vector(env, np.random.default_rng(1), AFTER)
    b, _ = _fly_vector(twin, np.random.default_rng(1), AFTER)
    assert ends >= 3
    assert_same(a, b)


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.DISABLED])
def test_a_pending_end_is_copied(mode):
    """Copied on the step that ends an episode: the copy resets (NEXT_STEP) or refuses to step
    (DISABLED) exactly as the original does."""
    env = gymnasium.make_vec(FIELD, num_envs=2, autoreset_mode=mode, shield=True, **SETTINGS)
    env.reset(seed=1)
    rng = np.random.default_rng(3)
    while True:
        _, _, te, tr, _ = env.step(_actions(rng, (2, 4)))
        if (te | tr).any():
            break
    twin = pickle.loads(pickle.dumps(env))
    a = _actions(rng, (2, 4))
    if mode == AutoresetMode.DISABLED:
        for e in (env, twin):
            with pytest.raises(RuntimeError, match="ended their episodes"):
                e.step(a)
        return
    x, y = env.step(a), twin.step(a)
    assert x[4]["was_reset"].any()
    assert_same(x, y)


@pytest.mark.parametrize("how", sorted(COPIES))
@pytest.mark.parametrize("shield", [False, True])
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_sb3_vec_env_copy_continues_bit_for_bit(env_id, shield, how):
    env = SB3VecEnv(env_id, num_envs=3, shield=shield, **SETTINGS)
    env.seed(11)
    env.reset()
    rng = np.random.default_rng(0)
    for _ in range(BEFORE):
        env.step(_actions(rng, (3, 4)))
    twin = COPIES[how](env)
    out = {}
    for name, e in (("original", env), ("copy", twin)):
        rng = np.random.default_rng(1)
        steps = [(e.step(_actions(rng, (3, 4))), dict(e.last_columns)) for _ in range(AFTER)]
        out[name] = steps
    assert sum(int(s[0][2].sum()) for s in out["original"]) >= 3
    assert_same(out["original"], out["copy"])


def test_copy_before_the_first_reset_and_seeded_resets():
    env = gymnasium.make(CIRCLE, shield=True, **SETTINGS)
    twin = copy.deepcopy(env)
    a, b = env.reset(seed=3), twin.reset(seed=3)
    assert_same(a, b)
    assert_same(
        _fly_single(env, np.random.default_rng(0), 30),
        _fly_single(twin, np.random.default_rng(0), 30),
    )


def test_episode_statistics_wrappers_are_copied():
    """Gymnasium's RecordEpisodeStatistics (single and vector): the copy's returns and lengths
    go on from the original's (the wall time `t` is the clock's, not the env's)."""
    single = gymnasium.wrappers.RecordEpisodeStatistics(gymnasium.make(FIELD, **SETTINGS))
    vector = gymnasium.wrappers.vector.RecordEpisodeStatistics(
        gymnasium.make_vec(FIELD, num_envs=3, **SETTINGS)
    )
    single.reset(seed=0)
    vector.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(BEFORE):
        single.step(_actions(rng, (4,)))
        vector.step(_actions(rng, (3, 4)))
    for env, shape in ((single, (4,)), (vector, (3, 4))):
        twin = pickle.loads(pickle.dumps(env))
        episodes = {id(env): [], id(twin): []}
        for e in (env, twin):
            rng = np.random.default_rng(1)
            for _ in range(AFTER):
                *_, te, tr, info = e.step(_actions(rng, shape))
                if "episode" in info:
                    ep = info["episode"]
                    episodes[id(e)].append((ep["r"], ep["l"], info.get("_episode")))
                if shape == (4,) and (te or tr):
                    e.reset()
        assert episodes[id(env)]
        assert_same(episodes[id(env)], episodes[id(twin)])
        assert_same(list(env.return_queue), list(twin.return_queue))
        assert_same(list(env.length_queue), list(twin.length_queue))


def test_results_do_not_depend_on_the_threads():
    """300 vehicles (the parallel path): one thread, three threads and a copy of the first."""
    kw = dict(num_envs=300, disturbance="realistic", max_steps=25, start_noise=0.2)
    one = gymnasium.make_vec(FIELD, num_threads=1, **kw)
    three = gymnasium.make_vec(FIELD, num_threads=3, **kw)
    for e in (one, three):
        e.reset(seed=2)
        rng = np.random.default_rng(0)
        for _ in range(5):
            e.step(_actions(rng, (300, 4)))
    twin = pickle.loads(pickle.dumps(one))
    out = []
    for e in (one, three, twin):
        rng = np.random.default_rng(1)
        out.append([e.step(_actions(rng, (300, 4)))[:4] for _ in range(30)])
    assert_same(out[0], out[1])
    assert_same(out[0], out[2])


def test_a_copy_is_independent():
    env = gymnasium.make_vec(FIELD, num_envs=2, shield=True, **SETTINGS)
    env.reset(seed=0)
    env.step(np.full((2, 4), -0.75, np.float32))
    twin = copy.deepcopy(env)
    assert twin.core is not env.core
    before = env.states
    rng = np.random.default_rng(0)
    for _ in range(10):
        twin.step(_actions(rng, (2, 4)))
    assert_same(env.states, before)
    assert not np.array_equal(twin.states, before)
    env.step(_actions(rng, (2, 4)))
    assert not np.array_equal(twin.states, env.states)
    # The Python side's arrays are the copy's own, and the shared masks still read-only.
    _, _, _, _, info = twin.step(_actions(rng, (2, 4)))
    assert not info["_cost"].flags.writeable
    assert twin._done is not env._done


def test_the_settings_are_copied():
    env = gymnasium.make(FIELD, shield={"tilt_max": 0.4}, mass=0.55, **SETTINGS)
    twin = pickle.loads(pickle.dumps(env))
    assert twin.unwrapped.core.settings == env.unwrapped.core.settings
    assert twin.unwrapped.core.settings["mass"] == 0.55
    assert twin.unwrapped.env_kwargs == env.unwrapped.env_kwargs
    assert twin.unwrapped.core.params(0) == env.unwrapped.core.params(0)


def _core_batch() -> _core.Batch:
    b = _core.Batch(2, "obstacle_field", SETTINGS, "next_step", shield={})
    b.reset(seeds=np.array([1, 2], dtype=np.uint64))
    b.step(np.full((2, 4), -0.7, np.float32))
    return b


def test_damaged_blobs_are_value_errors():
    b = _core_batch()
    blob = b.snapshot()
    assert blob[:6] == b"QSSNAP"
    with pytest.raises(ValueError, match="not a quadshield snapshot"):
        _core.Batch.from_snapshot(b"hello")
    wrong = bytearray(blob)
    wrong[8:12] = (2).to_bytes(4, "little")
    with pytest.raises(ValueError, match="snapshot format version 2.*reads version 1"):
        _core.Batch.from_snapshot(bytes(wrong))
    layout = bytearray(blob)
    layout[12] ^= 0xFF
    with pytest.raises(ValueError, match="another layout"):
        _core.Batch.from_snapshot(bytes(layout))
    with pytest.raises(ValueError, match="truncated"):
        _core.Batch.from_snapshot(blob[:-1])
    with pytest.raises(ValueError, match="truncated|padded"):
        _core.Batch.from_snapshot(blob + b"\0")
    # A flipped bit anywhere in the payload, also when it arrives through pickle.
    data = pickle.dumps(b)
    at = data.find(blob)
    assert at > 0
    for offset in (len(blob) // 2, len(blob) - 3):
        bad = bytearray(data)
        bad[at + offset] ^= 0x04
        with pytest.raises(ValueError, match="snapshot.*checksum"):
            pickle.loads(bytes(bad))
    with pytest.raises(TypeError):
        _core.Batch.from_snapshot("QSSNAP")


def test_the_snapshot_of_a_copy_is_the_same_bytes():
    b = _core_batch()
    for twin in (copy.copy(b), copy.deepcopy(b), pickle.loads(pickle.dumps(b))):
        assert twin.snapshot() == b.snapshot()
        assert twin is not b


def test_a_snapshot_continues_in_another_process(tmp_path):
    """Nothing of the process (the thread pools, the shield's QP buffers) is in the state: a
    pickle flown on in a fresh interpreter gives the same outputs."""
    env = gymnasium.make_vec(FIELD, num_envs=3, shield=True, **SETTINGS)
    env.reset(seed=4)
    rng = np.random.default_rng(0)
    for _ in range(BEFORE):
        env.step(_actions(rng, (3, 4)))
    path = tmp_path / "env.pkl"
    path.write_bytes(pickle.dumps(env))
    script = f"""
import pickle, numpy as np, quadshield
env = pickle.loads(open({str(path)!r}, "rb").read())
rng = np.random.default_rng(1)
out = []
for _ in range(20):
    a = np.clip(-0.75 + rng.normal(0.0, 0.35, (3, 4)), -1, 1).astype(np.float32)
    out.append(env.step(a)[:4])
open({str(tmp_path / "out.pkl")!r}, "wb").write(pickle.dumps(out))
"""
    subprocess.run([sys.executable, "-c", script], check=True)
    theirs = pickle.loads((tmp_path / "out.pkl").read_bytes())
    rng = np.random.default_rng(1)
    ours = [env.step(_actions(rng, (3, 4)))[:4] for _ in range(20)]
    assert_same(ours, theirs)
