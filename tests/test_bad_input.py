"""Bad input gets a ValueError or TypeError naming what was wrong, and leaves the env usable.

A refused call must leave no trace: the states, the step counters and the random streams are as
before, which the tests check by comparing with a twin environment that never saw the bad input.
"""

from __future__ import annotations

import warnings

import gymnasium
import hypothesis.extra.numpy as hnp
import numpy as np
import pytest
from conftest import CIRCLE, FIELD, hover_actions, rest_state
from gymnasium.vector import AutoresetMode
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from quadshield import _core
from quadshield.sb3 import SB3VecEnv

N = 3
AIR = {"start_position": (1.0, 0.0, 2.0), "start_noise": 0.2}
ALLOWED = (ValueError, TypeError)


def _pair_single():
    a = gymnasium.make(FIELD, **AIR).unwrapped
    b = gymnasium.make(FIELD, **AIR).unwrapped
    a.reset(seed=1)
    b.reset(seed=1)
    return a, b


def _pair_vector(mode=AutoresetMode.NEXT_STEP):
    a = gymnasium.make_vec(FIELD, num_envs=N, autoreset_mode=mode, max_steps=4, **AIR)
    b = gymnasium.make_vec(FIELD, num_envs=N, autoreset_mode=mode, max_steps=4, **AIR)
    a.reset(seed=1)
    b.reset(seed=1)
    return a, b


def _states(env):
    return env.states if hasattr(env, "states") else env.state


def _steps(env):
    return env.core.episode_steps.copy()


def assert_twins(a, b, steps: int = 6):
    """`a` (which saw bad input) and `b` (which did not) are indistinguishable from now on."""
    np.testing.assert_array_equal(_states(a), _states(b))
    np.testing.assert_array_equal(_steps(a), _steps(b))
    n = a.num_envs if hasattr(a, "num_envs") else None
    rng = np.random.default_rng(0)
    for _ in range(steps):
        act = np.clip(-0.75 + 0.2 * rng.normal(size=(n or 1, 4)), -1, 1).astype(np.float32)
        act = act if n else act[0]
        oa, ra, ta, ua, _ = a.step(act)
        ob, rb, tb, ub, _ = b.step(act)
        np.testing.assert_array_equal(oa, ob)
        np.testing.assert_array_equal(ra, rb)
        np.testing.assert_array_equal(ta, tb)
        np.testing.assert_array_equal(ua, ub)
        np.testing.assert_array_equal(_states(a), _states(b))
        assert np.isfinite(oa).all()


# -- actions -------------------------------------------------------------------------------------

BAD_SHAPES_SINGLE = [
    pytest.param(np.zeros(3), id="(3,)"),
    pytest.param(np.zeros(5), id="(5,)"),
    pytest.param(np.zeros((2, 4)), id="(2,4)"),
    pytest.param(np.zeros((1, 4)), id="(1,4)"),
    pytest.param(np.float32(0.0), id="scalar"),
    pytest.param([], id="empty"),
    pytest.param([0.0, [0.0], 0.0, 0.0], id="ragged"),
]
BAD_SHAPES_VECTOR = [
    pytest.param(np.zeros((N, 3)), id="(N,3)"),
    pytest.param(np.zeros((N + 1, 4)), id="(N+1,4)"),
    pytest.param(np.zeros(4), id="(4,)"),
    pytest.param(np.zeros((N, 4, 1)), id="(N,4,1)"),
    pytest.param(np.zeros(N * 4), id="(4N,)"),
    pytest.param([[0.0] * 4, [0.0] * 3, [0.0] * 4], id="ragged"),
]
BAD_DTYPES = [
    ["a", "b", "c", "d"],
    "abcd",
    np.array([0.0, 0.1, 0.2, 0.3], dtype=object),
    np.array([0.0, 0.1, 0.2, 0.3], dtype=complex),
    np.array([True, False, True, False]),
    None,
    {"a": 1},
    np.array([b"a", b"b", b"c", b"d"]),
]
NON_FINITE = [np.nan, np.inf, -np.inf]


def _vectorise(a, n=N):
    """A bad single action as the batch's (N, 4): the same trouble in vehicle 1 only."""
    arr = np.asarray(a) if not isinstance(a, (dict, type(None), str)) else a
    if isinstance(arr, np.ndarray) and arr.shape == (4,):
        out = np.zeros((n, 4), dtype=arr.dtype)
        out[1] = arr
        return out
    return arr


@pytest.mark.parametrize("action", BAD_SHAPES_SINGLE)
def test_single_wrong_shape(action):
    a, b = _pair_single()
    with pytest.raises(ValueError, match="action"):
        a.step(action)
    assert_twins(a, b)


@pytest.mark.parametrize("action", BAD_SHAPES_VECTOR)
def test_vector_wrong_shape(action):
    a, b = _pair_vector()
    with pytest.raises(ValueError, match="action"):
        a.step(action)
    assert_twins(a, b)


@pytest.mark.parametrize(
    "action", BAD_DTYPES, ids=lambda a: type(a).__name__ + str(np.asarray(a).dtype)
)
@pytest.mark.parametrize("face", ["single", "vector"])
def test_wrong_dtype(action, face):
    a, b = _pair_single() if face == "single" else _pair_vector()
    bad = action if face == "single" else _vectorise(action)
    with pytest.raises(TypeError, match="action"):
        a.step(bad)
    assert_twins(a, b)


@pytest.mark.parametrize("value", NON_FINITE, ids=str)
@pytest.mark.parametrize("dtype", [np.float32, np.float64, np.float16])
@pytest.mark.parametrize("face", ["single", "vector"])
def test_non_finite_action(value, dtype, face):
    a, b = _pair_single() if face == "single" else _pair_vector()
    act = np.full(4, -0.75, dtype=dtype)
    act[2] = value
    bad = act if face == "single" else _vectorise(act)
    with pytest.raises(ValueError, match="action"):
        a.step(bad)
    assert_twins(a, b)


def test_refused_step_moves_no_vehicle():
    """One NaN in one vehicle's action: no vehicle of the batch moves, no step is counted."""
    n = 300  # above the sequential threshold: the parallel path
    env = gymnasium.make_vec(FIELD, num_envs=n, **AIR)
    env.reset(seed=0)
    env.step(hover_actions(n))
    before, steps = env.states, _steps(env)
    act = hover_actions(n)
    act[n - 1, 3] = np.nan
    with pytest.raises(ValueError, match="finite"):
        env.step(act)
    np.testing.assert_array_equal(env.states, before)
    np.testing.assert_array_equal(_steps(env), steps)
    env.close()


def test_engine_refuses_non_finite_actions_itself():
    """The core batch checks too (it does not rely on the Python face)."""
    env = gymnasium.make_vec(CIRCLE, num_envs=2)
    env.reset(seed=0)
    before = env.states
    act = hover_actions(2)
    act[0, 0] = np.inf
    with pytest.raises(ValueError, match="action"):
        env.core.step(act)
    with pytest.raises(ValueError, match="action"):
        env.core.step(hover_actions(3))
    np.testing.assert_array_equal(env.states, before)
    env.close()


def test_finite_out_of_range_actions_are_clipped():
    a, b = _pair_single()
    a.step(np.full(4, 1e30))
    b.step(np.ones(4, dtype=np.float32))
    assert_twins(a, b)


# -- states at reset -----------------------------------------------------------------------------

BAD_STATE_SHAPES = [
    pytest.param(np.zeros(12), id="(12,)"),
    pytest.param(np.zeros(14), id="(14,)"),
    pytest.param(np.zeros((2, 13)), id="(2,13)"),
    pytest.param(np.zeros((13, 1)), id="(13,1)"),
    pytest.param(np.float64(1.0), id="scalar"),
    pytest.param([1.0, [0.0] * 12], id="ragged"),
]


def _good_state():
    return rest_state(pos=(0.5, 0.5, 1.5))


@pytest.mark.parametrize("state", BAD_STATE_SHAPES)
def test_single_state_wrong_shape(state):
    a, b = _pair_single()
    with pytest.raises(ValueError, match="state"):
        a.reset(options={"state": state})
    assert_twins(a, b)


@pytest.mark.parametrize("shape", [(N - 1, 13), (N + 1, 13), (N, 12), (N * 13,)])
def test_vector_state_wrong_shape(shape):
    a, b = _pair_vector()
    with pytest.raises(ValueError, match="state"):
        a.reset(options={"state": np.zeros(shape)})
    assert_twins(a, b)


def _non_finite_states():
    out = []
    for k, v in [(0, np.nan), (2, np.inf), (3, np.nan), (8, -np.inf), (12, np.nan)]:
        x = _good_state()
        x[k] = v
        out.append(x)
    zero_q = _good_state()
    zero_q[3:7] = 0.0
    out.append(zero_q)
    return out


@pytest.mark.parametrize("state", _non_finite_states(), ids=lambda s: str(s.tolist()))
@pytest.mark.parametrize("face", ["single", "vector"])
def test_non_finite_state(state, face):
    a, b = _pair_single() if face == "single" else _pair_vector()
    bad = state
    if face == "vector":
        bad = np.stack([_good_state()] * N)
        bad[N - 1] = state  # only the last vehicle's state is bad: none is reset
    with pytest.raises(ValueError, match="state"):
        a.reset(seed=5, options={"state": bad})
    assert_twins(a, b)


@pytest.mark.parametrize(
    "state",
    [["a"] * 13, np.zeros(13, dtype=complex), np.zeros(13, dtype=object), "state", {"x": 1}],
    ids=["str", "complex", "object", "string", "dict"],
)
def test_state_wrong_dtype(state):
    a, b = _pair_single()
    with pytest.raises(TypeError, match="state"):
        a.reset(options={"state": state})
    assert_twins(a, b)


def test_unknown_reset_option_and_bad_mask():
    a, b = _pair_vector()
    with pytest.raises(ValueError, match="bogus"):
        a.reset(options={"bogus": 1})
    with pytest.raises(TypeError, match="reset_mask"):
        a.reset(options={"reset_mask": np.array([1, 0, 1])})
    with pytest.raises(ValueError, match="reset_mask"):
        a.reset(options={"reset_mask": np.array([True, False])})
    assert_twins(a, b)
    s, t = _pair_single()
    with pytest.raises(ValueError, match="reset_mask"):
        s.reset(options={"reset_mask": np.array([True])})
    assert_twins(s, t)


# -- seeds -----------------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", [-1, 1.5, "3"], ids=["negative", "float", "str"])
@pytest.mark.parametrize("face", ["single", "vector"])
def test_bad_seed_is_value_or_type_error(seed, face):
    a, b = _pair_single() if face == "single" else _pair_vector()
    with pytest.raises(ALLOWED, match="[Ss]eed"):
        a.reset(seed=seed)
    assert_twins(a, b)


@pytest.mark.parametrize("face", ["single", "vector"])
def test_numpy_integer_seed_is_accepted(face):
    """The seeding code accepts NumPy integers (`_check_seed`); reset(seed=np.int64(s)) == seed=s."""
    a, b = _pair_single() if face == "single" else _pair_vector()
    obs_a, _ = a.reset(seed=np.int64(42))
    obs_b, _ = b.reset(seed=42)
    np.testing.assert_array_equal(obs_a, obs_b)
    assert_twins(a, b)


def test_bad_seed_lists():
    a, b = _pair_vector()
    with pytest.raises(ValueError, match="seed"):
        a.reset(seed=[1, 2])
    with pytest.raises(ValueError, match="seed"):
        a.reset(seed=[1, -2, 3])
    with pytest.raises(TypeError, match="seed"):
        a.reset(seed=[1, 2.5, 3])
    assert_twins(a, b)


# -- settings ------------------------------------------------------------------------------------

BAD_SETTINGS = [
    # (kwargs, exception, text the message must contain)
    ({"mass": 0.0}, ValueError, "mass"),
    ({"mass": -1.0}, ValueError, "mass"),
    ({"mass": float("nan")}, ValueError, "mass"),
    ({"mass": float("inf")}, ValueError, "mass"),
    ({"mass": "a"}, TypeError, "mass"),
    ({"mass": None}, TypeError, "mass"),
    ({"mass": [0.5]}, TypeError, "mass"),
    ({"mass": True}, TypeError, "mass"),
    ({"mass": 1 + 2j}, TypeError, "mass"),
    ({"obstacles": [((0.0, 0.0, 1.0), 0.0)]}, ValueError, "radius"),
    ({"obstacles": [((0.0, 0.0, 1.0), -0.2)]}, ValueError, "radius"),
    ({"obstacles": [{"center": (0.0, 0.0, 1.0), "radius": 0.0}]}, ValueError, "radius"),
    ({"obstacles": [((0.0, 0.0, 1.0), float("nan"))]}, ValueError, "radius"),
    ({"obstacles": [((0.0, 0.0, 1.0), "big")]}, TypeError, "radius"),
    ({"obstacles": [((0.0, 1.0), 0.3)]}, ValueError, "center"),
    ({"obstacles": [((0.0, float("inf"), 1.0), 0.3)]}, ValueError, "center"),
    ({"obstacles": [{"centre": (0.0, 0.0, 1.0), "radius": 0.3}]}, ValueError, "centre"),
    ({"obstacles": [{"center": (0.0, 0.0, 1.0)}]}, ValueError, "radius"),
    ({"obstacles": [{1: 2}]}, TypeError, "obstacles"),
    ({"obstacles": 5}, TypeError, "obstacles"),
    ({"obstacles": "lots"}, ValueError, "obstacles"),
    ({"obstacles": [5]}, TypeError, "obstacles[0]"),
    ({"foo": 1}, TypeError, "foo"),
    ({"Mass": 0.5}, TypeError, "Mass"),
    ({"substeps": 0}, ValueError, "substeps"),
    ({"substeps": -1}, ValueError, "substeps"),
    ({"substeps": 2.5}, TypeError, "substeps"),
    ({"substeps": 10**6}, ValueError, "substeps"),
    ({"motor_min": 2.0, "motor_max": 1.0}, ValueError, "motor_min"),
    ({"motor_min": 1.0, "motor_max": 1.0}, ValueError, "motor_min"),
    ({"motor_min": -1.0}, ValueError, "motor_min"),
    ({"motor_max": 0.0}, ValueError, "motor_max"),
    ({"inertia": [0.1, 0.2]}, ValueError, "inertia"),
    ({"inertia": [0.1, 0.0, 0.1]}, ValueError, "inertia[1]"),
    ({"inertia": "abc"}, TypeError, "inertia"),
    ({"dt": 0.0}, ValueError, "dt"),
    ({"dt": -0.05}, ValueError, "dt"),
    ({"max_steps": 0}, ValueError, "max_steps"),
    ({"max_steps": -5}, ValueError, "max_steps"),
    ({"max_steps": 10.0}, TypeError, "max_steps"),
    ({"max_steps": 2**70}, ALLOWED, "max_steps"),
    ({"terminate_on_collision": "yes"}, TypeError, "terminate_on_collision"),
    ({"start_noise": -0.1}, ValueError, "start_noise"),
    ({"start_position": (1.0, 2.0)}, ValueError, "start_position"),
    ({"start_position": "abc"}, TypeError, "start_position"),
    ({"domain_randomization": 0.1}, TypeError, "domain_randomization"),
    ({"disturbance": "windy"}, ValueError, "disturbance"),
    ({"disturbance": 3}, TypeError, "disturbance"),
    (
        {"disturbance": {"motor_time_constant": -0.03}},
        ValueError,
        "disturbance.motor_time_constant",
    ),
    ({"disturbance": {"delay": 5}, "max_steps": 5}, ValueError, "disturbance.delay"),
    ({"disturbance": {"delay": 50}}, ValueError, "disturbance.delay"),
    ({"disturbance": {"delay": 1.5}}, TypeError, "disturbance.delay"),
    (
        {"disturbance": {"wind_speed": float("nan"), "drag": 0.4}},
        ValueError,
        "disturbance.wind_speed",
    ),
    ({"disturbance": {"wind_speed": 3.0}}, ValueError, "disturbance.drag"),
    ({"disturbance": {"drag": [0.4, 0.4]}}, ValueError, "disturbance.drag"),
    ({"disturbance": {"mass_error": 1.0}}, ValueError, "disturbance.mass_error"),
    ({"disturbance": {"gusts": 1.0}}, TypeError, "disturbance.gusts"),
    ({"privileged": 1}, TypeError, "privileged"),
    ({"observed_obstacles": 100}, ValueError, "observed_obstacles"),
    ({"gravity": -9.81}, ValueError, "gravity"),
    ({"ceiling": -1.0}, ValueError, "ceiling"),
    ({"arena_half_width": 0.0}, ValueError, "arena_half_width"),
    ({"max_body_rate": 0.0}, ValueError, "max_body_rate"),
    ({"tracking_scale": 0.0}, ValueError, "tracking_scale"),
    ({"reference": {"radius": -1.0}}, ValueError, "reference.radius"),
    ({"reference": {"period": 0.0}}, ValueError, "reference.period"),
    ({"reference": {"speed": 1.0}}, ValueError, "reference.speed"),
    ({"reference": {1: 2}}, TypeError, "reference"),
    ({"reference": 3}, TypeError, "reference"),
    ({"obstacle_field": {"count_min": 5, "count_max": 2}}, ValueError, "count_min"),
    ({"obstacle_field": {"radius_min": 0.0}}, ValueError, "radius_min"),
    ({"obstacle_field": {"count_max": -1}}, ValueError, "count_max"),
    ({"obstacle_field": {"count_max": 1000}}, ValueError, "count_max"),
    ({"obstacle_field": {"wobble": 1}}, ValueError, "wobble"),
    ({"num_threads": 0}, ValueError, "num_threads"),
    ({"num_threads": "2"}, TypeError, "num_threads"),
    ({"render_mode": "human"}, ValueError, "render_mode"),
    ({"shield": "on"}, TypeError, "shield"),
]


def _ids(case):
    return "-".join(f"{k}={v!r}"[:40] for k, v in case[0].items())


@pytest.mark.parametrize("case", BAD_SETTINGS, ids=[_ids(c) for c in BAD_SETTINGS])
@pytest.mark.parametrize("face", ["make", "make_vec", "sb3"])
def test_invalid_settings(case, face):
    kwargs, exc, name = case
    with pytest.raises(exc) as info:
        if face == "make":
            gymnasium.make(CIRCLE, **kwargs)
        elif face == "make_vec":
            gymnasium.make_vec(CIRCLE, num_envs=2, **kwargs)
        else:
            SB3VecEnv(CIRCLE, 2, **kwargs)
    assert name in str(info.value), f"message does not name {name!r}: {info.value}"


@pytest.mark.parametrize("num_envs", [0, -1])
def test_num_envs_must_be_positive(num_envs):
    with pytest.raises(ValueError, match="num_envs"):
        gymnasium.make_vec(CIRCLE, num_envs=num_envs)
    with pytest.raises(ValueError, match="num_envs"):
        SB3VecEnv(CIRCLE, num_envs)


@pytest.mark.parametrize("num_envs", [2.0, "2", None, True])
def test_num_envs_must_be_an_int(num_envs):
    with pytest.raises(TypeError, match="num_envs"):
        gymnasium.make_vec(CIRCLE, num_envs=num_envs)


def test_bad_autoreset_mode():
    with pytest.raises(ValueError, match="autoreset_mode"):
        gymnasium.make_vec(CIRCLE, num_envs=2, autoreset_mode="sometimes")


def test_settings_errors_leave_other_envs_alone():
    a, b = _pair_vector()
    for kwargs, exc, _ in BAD_SETTINGS:
        with pytest.raises(exc):
            gymnasium.make_vec(FIELD, num_envs=N, **kwargs)
    assert_twins(a, b)
    # And a good env can still be made after all those errors.
    c = gymnasium.make_vec(FIELD, num_envs=N, max_steps=4, **AIR)
    c.reset(seed=1)
    b2 = gymnasium.make_vec(FIELD, num_envs=N, max_steps=4, **AIR)
    b2.reset(seed=1)
    assert_twins(c, b2)


# -- the model functions of _core ---------------------------------------------------------------


def test_core_model_functions_bad_input():
    x, u = rest_state(), np.ones(4)
    with pytest.raises(ValueError, match="state"):
        _core.step(np.zeros(12), u)
    with pytest.raises(ValueError, match="input"):
        _core.step(x, np.ones(5))
    with pytest.raises(ValueError, match="dt"):
        _core.step(x, u, dt=0.0)
    with pytest.raises(ValueError, match="dt"):
        _core.step(x, u, dt=float("nan"))
    with pytest.raises(ValueError, match="substeps"):
        _core.step(x, u, substeps=0)
    with pytest.raises(ValueError, match="foo"):
        _core.step(x, u, params={"foo": 1.0})
    with pytest.raises(ValueError, match="mass"):
        _core.derivative(x, u, params={"mass": 0.0})
    with pytest.raises(ValueError, match="state"):
        _core.control_affine(np.zeros(14))
    with pytest.raises(TypeError, match="mass"):
        _core.resolve_params({"mass": "heavy"})
    with pytest.raises(ValueError, match="motor_min"):
        _core.resolve_params({"motor_min": 3.0, "motor_max": 1.0})


def test_core_step_forced_bad_input_names_the_argument():
    x, u = rest_state(), np.ones(4)
    for kwargs, name in [
        ({"drag": (0.1, 0.2)}, "drag"),
        ({"drag": (-0.1, 0.2, 0.3)}, "drag"),
        ({"drag": (float("nan"), 0.2, 0.3)}, "drag"),
        ({"air": (1.0, float("inf"), 0.0)}, "air"),
        ({"air": np.zeros(4)}, "air"),
        ({"accel": (0.0, 0.0, float("nan"))}, "accel"),
        ({"thrust_gain": (1.0, 1.0, 1.0)}, "thrust_gain"),
        ({"thrust_gain": (1.0, 1.0, float("nan"), 1.0)}, "thrust_gain"),
        ({"motor_time_constant": -0.01}, "motor_time_constant"),
        ({"motor_time_constant": float("nan")}, "motor_time_constant"),
        ({"dt": 0.0}, "dt"),
        ({"substeps": 0}, "substeps"),
        ({"params": {"mass": -1.0}}, "mass"),
    ]:
        with pytest.raises(ValueError, match=name):
            _core.step_forced(x, u, u, **kwargs)
    with pytest.raises(ValueError, match="state"):
        _core.step_forced(np.zeros(12), u, u)
    with pytest.raises(ValueError, match="state"):
        _core.step_forced(np.full(13, np.nan), u, u)
    with pytest.raises(ValueError, match="motors"):
        _core.step_forced(x, np.ones(3), u)
    with pytest.raises(ValueError, match="motors"):
        _core.step_forced(x, np.array([1.0, np.nan, 1.0, 1.0]), u)
    with pytest.raises(ValueError, match="input"):
        _core.step_forced(x, u, np.array([1.0, 1.0, np.inf, 1.0]))
    with pytest.raises(TypeError):
        _core.step_forced(x, u, u, 0.1)  # the forcing is keyword-only


def test_core_negative_substeps_is_value_error():
    with pytest.raises(ALLOWED, match="substeps"):
        _core.step(rest_state(), np.ones(4), substeps=-1)


def test_core_params_non_string_key_names_params():
    with pytest.raises(ALLOWED, match="param"):
        _core.step(rest_state(), np.ones(4), params={1: 2.0})


# -- property tests: random input never panics ---------------------------------------------------

DTYPES = st.sampled_from(
    [
        np.bool_,
        np.int8,
        np.int64,
        np.uint64,
        np.float16,
        np.float32,
        np.float64,
        np.complex64,
        np.complex128,
    ]
)
FLOATS = st.floats(allow_nan=True, allow_infinity=True, width=64) | st.sampled_from(
    [0.0, -0.0, 1e300, -1e300, 1e-310, 3.4e38, 65504.0, 1e154]
)
SHAPES = st.one_of(
    st.sampled_from([(4,), (N, 4), (13,), (N, 13), (), (0,), (1, 4), (N, 4, 1)]),
    hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=5),
)


@st.composite
def numeric_arrays(draw):
    dtype = np.dtype(draw(DTYPES))
    shape = draw(SHAPES)
    if dtype.kind == "b":
        elements = st.booleans()
    elif dtype.kind in "iu":
        info = np.iinfo(dtype)
        elements = st.integers(int(info.min), int(info.max))
    elif dtype.kind == "c":
        elements = st.complex_numbers(allow_nan=True, allow_infinity=True, width=dtype.itemsize * 8)
    else:
        elements = st.floats(allow_nan=True, allow_infinity=True, width=dtype.itemsize * 8)
    return draw(hnp.arrays(dtype, shape, elements=elements))


SCALARS = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(),
    FLOATS,
    st.text(max_size=4),
    st.binary(max_size=4),
    st.complex_numbers(),
)
OBJECT_ARRAYS = st.lists(SCALARS, min_size=0, max_size=13).map(
    lambda xs: np.array(xs + [None], dtype=object)[:-1] if xs else np.array([], dtype=object)
)
ANYTHING = st.one_of(
    numeric_arrays(),
    OBJECT_ARRAYS,
    SCALARS,
    st.lists(FLOATS, max_size=14),
    st.lists(st.lists(FLOATS, max_size=5), max_size=4),
    st.dictionaries(st.text(max_size=3), SCALARS, max_size=2),
    st.builds(lambda a: np.asarray(a, dtype=np.float64)[::2], st.lists(FLOATS, max_size=26)),
)
#: Actions that are valid-shaped but carry random values (the interesting ones for the engine).
ACTION_LIKE = st.one_of(
    hnp.arrays(np.float32, (4,), elements=st.floats(width=32)),
    hnp.arrays(np.float64, (N, 4), elements=FLOATS),
    hnp.arrays(np.float16, (N, 4), elements=st.floats(width=16)),
    hnp.arrays(np.int64, (N, 4), elements=st.integers(-(2**63), 2**63 - 1)),
)
STATE_LIKE = st.one_of(
    hnp.arrays(np.float64, (13,), elements=FLOATS),
    hnp.arrays(np.float64, (N, 13), elements=FLOATS),
    hnp.arrays(np.float64, (13,), elements=st.floats(-1e6, 1e6)),
)

PROPERTY = settings(
    max_examples=150,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


class Faces:
    """One env of each face, reused across examples (making them is not what is tested here)."""

    def __init__(self):
        self.single = gymnasium.make(FIELD, **AIR).unwrapped
        self.vector = gymnasium.make_vec(FIELD, num_envs=N, max_steps=6, **AIR)
        self.same = gymnasium.make_vec(
            FIELD, num_envs=N, max_steps=6, autoreset_mode=AutoresetMode.SAME_STEP, **AIR
        )
        self.sb3 = SB3VecEnv(FIELD, N, max_steps=6, **AIR)
        self.single.reset(seed=0)
        self.vector.reset(seed=0)
        self.same.reset(seed=0)
        self.sb3.reset()

    def all(self):
        return [self.single, self.vector, self.same, self.sb3]


_FACES: Faces | None = None


def faces() -> Faces:
    global _FACES
    if _FACES is None:
        _FACES = Faces()
    return _FACES


def _n(env):
    return getattr(env, "num_envs", None)


def _ok_step(env):
    n = _n(env)
    out = env.step(hover_actions(n) if n else hover_actions())
    assert np.isfinite(out[0]).all()
    assert np.all(np.isfinite(out[1]))


@PROPERTY
@given(action=st.one_of(ANYTHING, ACTION_LIKE))
def test_property_random_actions(action):
    for env in faces().all():
        before = _states(env)
        try:
            out = env.step(action)
        except ALLOWED:
            np.testing.assert_array_equal(_states(env), before)
        else:
            assert np.isfinite(out[0]).all()
            assert not np.isnan(out[1]).any()
        _ok_step(env)


@PROPERTY
@given(
    state=st.one_of(st.none(), ANYTHING, STATE_LIKE),
    # Non-negative int seeds only: negative and NumPy seeds hit a known bug (test_bad_seed_*).
    seed=st.one_of(st.none(), st.integers(0, 2**70), st.lists(st.integers(-5, 2**64), max_size=4)),
    mask=st.one_of(st.none(), numeric_arrays(), hnp.arrays(np.bool_, (N,))),
    extra=st.one_of(st.none(), st.sampled_from(["bogus", "seed", "STATE"])),
)
def test_property_random_resets(state, seed, mask, extra):
    f = faces()
    for env in (f.single, f.vector, f.same):
        options = {}
        if state is not None:
            options["state"] = state
        if mask is not None and env is not f.single:
            options["reset_mask"] = mask
        if extra is not None:
            options[extra] = 1
        s = seed
        if env is f.single and isinstance(s, list):
            s = s[0] if s and s[0] >= 0 else None
        before = _states(env)
        try:
            obs, info = env.reset(seed=s, options=options or None)
        except ALLOWED:
            np.testing.assert_array_equal(_states(env), before)
            env.reset(seed=0)
        else:
            assert obs.dtype == np.float32 and np.isfinite(obs).all()
        _ok_step(env)
        _ok_step(env)


#: Every keyword the environments read, and some they do not.
KEYS = [
    "dt",
    "substeps",
    "max_steps",
    "disturbance",
    "privileged",
    "reference",
    "start_position",
    "start_noise",
    "obstacles",
    "obstacle_field",
    "observed_obstacles",
    "terminate_on_collision",
    "ground_height",
    "arena_half_width",
    "ceiling",
    "vehicle_radius",
    "max_body_rate",
    "tracking_scale",
    "effort_weight",
    "crash_penalty",
    "mass",
    "arm_length",
    "k_thrust",
    "k_moment",
    "inertia",
    "gravity",
    "motor_min",
    "motor_max",
    "max_episode_steps",
    "render_mode",
    "shield",
    "unknown_key",
]
SMALL_INTS = st.integers(-3, 40)
VALUES = st.one_of(
    FLOATS,
    st.floats(0.01, 10.0),
    SMALL_INTS,
    st.integers(),
    st.booleans(),
    st.none(),
    st.text(max_size=4),
    st.lists(st.one_of(FLOATS, SMALL_INTS), max_size=4),
    st.lists(
        st.tuples(st.lists(st.floats(-3, 3), max_size=4), st.one_of(FLOATS, SMALL_INTS)), max_size=3
    ),
    st.lists(
        st.dictionaries(
            st.sampled_from(["center", "radius", "r"]),
            st.one_of(FLOATS, st.lists(FLOATS, max_size=3)),
            max_size=3,
        ),
        max_size=2,
    ),
    st.dictionaries(
        st.sampled_from(
            [
                "center",
                "radius",
                "altitude",
                "period",
                "phase",
                "count_min",
                "count_max",
                "radius_min",
                "radius_max",
                "jitter",
                "phase_min",
                "phase_max",
                "start_clearance",
                "other",
            ]
        ),
        st.one_of(FLOATS, SMALL_INTS, st.lists(FLOATS, max_size=3)),
        max_size=3,
    ),
    numeric_arrays(),
)


def _floats(lo, hi):
    return st.floats(lo, hi, allow_nan=False)


def _vec(k, lo, hi):
    return st.lists(_floats(lo, hi), min_size=k, max_size=k)


#: Values a user might plausibly pass, per keyword (so that many examples build an env and fly).
PLAUSIBLE = {
    "dt": _floats(1e-4, 0.5),
    "substeps": st.integers(1, 20),
    "max_steps": st.integers(1, 10),
    "max_episode_steps": st.integers(1, 10),
    "disturbance": st.one_of(
        st.sampled_from(["none", "realistic"]),
        st.fixed_dictionaries(
            {},
            optional={
                "mass_error": _floats(0.0, 0.5),
                "noise_position": _floats(0.0, 0.05),
                "motor_time_constant": _floats(0.0, 0.1),
                "delay": st.integers(0, 3),
            },
        ),
    ),
    "privileged": st.booleans(),
    "reference": st.fixed_dictionaries(
        {},
        optional={
            "center": _vec(2, -3, 3),
            "radius": _floats(0.0, 3.0),
            "altitude": _floats(-1.0, 5.0),
            "period": _floats(0.05, 100.0),
            "phase": _floats(-10.0, 10.0),
        },
    ),
    "start_position": _vec(3, -6.0, 6.0),
    "start_noise": _floats(0.0, 2.0),
    "obstacles": st.one_of(
        st.just("random"),
        st.lists(st.tuples(_vec(3, -3.0, 3.0), _floats(0.01, 2.0)), max_size=5),
        st.lists(
            st.fixed_dictionaries({"center": _vec(3, -3.0, 3.0), "radius": _floats(0.01, 2.0)}),
            max_size=3,
        ),
    ),
    "obstacle_field": st.fixed_dictionaries(
        {},
        optional={
            "count_min": st.integers(0, 3),
            "count_max": st.integers(3, 20),
            "radius_min": _floats(0.01, 0.3),
            "radius_max": _floats(0.3, 3.0),
            "jitter": _floats(0.0, 1.0),
            "phase_min": _floats(-1.0, 0.5),
            "phase_max": _floats(0.5, 2.0),
            "start_clearance": _floats(0.0, 5.0),
        },
    ),
    "observed_obstacles": st.integers(0, 16),
    "terminate_on_collision": st.booleans(),
    "ground_height": _floats(-1.0, 1.0),
    "arena_half_width": _floats(0.1, 10.0),
    "ceiling": _floats(0.5, 10.0),
    "vehicle_radius": _floats(0.0, 1.0),
    "max_body_rate": _floats(0.1, 200.0),
    "tracking_scale": _floats(1e-3, 5.0),
    "effort_weight": _floats(0.0, 10.0),
    "crash_penalty": _floats(0.0, 100.0),
    "mass": _floats(0.05, 5.0),
    "arm_length": _floats(0.01, 1.0),
    "k_thrust": _floats(0.1, 5.0),
    "k_moment": _floats(0.0, 0.1),
    "inertia": _vec(3, 1e-4, 0.1),
    "gravity": _floats(0.0, 20.0),
    "motor_min": _floats(0.0, 3.0),
    "motor_max": _floats(0.1, 10.0),
    "shield": st.sampled_from([None, False]),
}


@st.composite
def env_kwargs(draw, face):
    keys = draw(st.lists(st.sampled_from(KEYS), unique=True, max_size=5))
    out = {}
    for key in keys:
        if face == "make" and key == "max_episode_steps":
            continue  # gymnasium.make's own keyword (its TimeLimit wrapper asserts on it)
        plausible = PLAUSIBLE.get(key, VALUES)
        out[key] = draw(st.one_of(plausible, plausible, plausible, VALUES))  # mostly plausible
    return out


@PROPERTY
@given(
    face=st.sampled_from(["make", "make_vec", "sb3"]),
    num_envs=st.one_of(st.integers(1, 3), st.sampled_from([0, -1, 2.0, "2", None])),
    scenario=st.sampled_from([CIRCLE, FIELD]),
    steps=st.integers(1, 8),
    data=st.data(),
)
def test_property_random_settings(face, num_envs, scenario, steps, data):
    kwargs = data.draw(env_kwargs(face), label="kwargs")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            if face == "make":
                env = gymnasium.make(scenario, **kwargs).unwrapped
            elif face == "make_vec":
                env = gymnasium.make_vec(scenario, num_envs=num_envs, **kwargs)
            else:
                env = SB3VecEnv(scenario, num_envs, **kwargs)
        except ALLOWED as e:
            event(f"refused: {type(e).__name__}")
            return
    event("built and flown")
    n = _n(env)
    if isinstance(env, SB3VecEnv):
        obs = env.reset()
    else:
        obs, _ = env.reset(seed=data.draw(st.integers(0, 2**64), label="seed"))
    assert obs.dtype == np.float32 and np.isfinite(obs).all()
    shape = (n, 4) if n else (4,)
    for _ in range(steps):
        act = data.draw(hnp.arrays(np.float32, shape, elements=st.floats(-1, 1, width=32)))
        out = env.step(act)
        assert np.isfinite(out[0]).all(), "observations must stay finite"
        assert not np.isnan(out[1]).any(), "rewards must not be NaN"
    env.close()


@PROPERTY
@given(
    state=st.one_of(ANYTHING, STATE_LIKE),
    inp=st.one_of(ANYTHING, ACTION_LIKE),
    dt=st.one_of(FLOATS, SMALL_INTS),
    substeps=st.integers(0, 4),
    params=st.one_of(
        st.none(),
        st.dictionaries(
            st.sampled_from(
                ["mass", "inertia", "gravity", "motor_min", "motor_max", "k_thrust", "x"]
            ),
            VALUES,
            max_size=3,
        ),
    ),
)
def test_property_core_model_functions(state, inp, dt, substeps, params):
    """The raw model functions: any input is a result or a ValueError/TypeError."""
    for call in (
        lambda: _core.step(state, inp, dt=dt, substeps=substeps, params=params),
        lambda: _core.step_forced(
            state, inp, inp, drag=inp, motor_time_constant=dt, dt=dt, substeps=substeps
        ),
        lambda: _core.derivative(state, inp, params=params),
        lambda: _core.control_affine(state, params=params),
        lambda: _core.resolve_params(params),
    ):
        try:
            call()
        except ALLOWED:
            pass


def test_a_finite_start_far_out_steps_to_a_finite_reward():
    # Found by test_property_random_resets: squares of its error past f64's range made the
    # tracking error infinite and the reward exp(-inf) - 0 * inf = NaN.
    f = faces()
    state = np.ones(13)
    state[0] = 1.34078079e154
    for env in (f.single, f.vector, f.same):
        env.reset(seed=0, options={"state": state if env is f.single else np.tile(state, (N, 1))})
        _ok_step(env)
