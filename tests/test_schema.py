"""The settings come from one declaration each, in the engine, and follow one error rule.

Every declared key of every settings dict is tried here: a value of the wrong type is a
``TypeError``, a value outside its declared range a ``ValueError``, an unknown key an
``UnknownSettingError`` (both); each names the key as typed. What is generated from the
declarations (the docs tables, the typed dicts of ``_core.pyi``, ``ShieldSettings``) is checked
against them.
"""

from __future__ import annotations

import importlib.util
import math
import re
from pathlib import Path

import gymnasium
import numpy as np
import pytest

import quadshield
from quadshield import MPCPolicy, ShieldSettings, UnknownSettingError, _core
from quadshield.settings import SETTING_KEYS, schema

ROOT = Path(__file__).resolve().parents[1]


def _gen():
    spec = importlib.util.spec_from_file_location("gen_settings", ROOT / "scripts/gen_settings.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


#: How a settings dict is handed to the engine, and the prefix its error names carry.
APPLY = {
    "env": (lambda d: _core.Batch(1, "paper", d), ""),
    "shield": (lambda d: _core.Batch(1, "paper", {}, shield=d), "shield."),
    "mpc": (lambda d: _core.Mpc(d), ""),
    "params": (lambda d: _core.resolve_params(d), ""),
}


def wrong_type(t: str):
    """A value of a type that a field of stub type `t` does not take."""
    if t == "bool":
        return 1
    if t == "int":
        return 2.5
    if t in ("float", "float | None", "Sequence[float]", "float | Sequence[float]"):
        return "a string"
    return 1j  # no setting takes a complex number


def out_of_range(f: dict):
    """A value of the right type outside the declared range of field `f`, or None."""
    r, t = f["range"], f["type"]
    bad = None
    if r == "> 0":
        bad = 0.0
    elif r == "≥ 0":
        bad = -1.0
    elif r == "finite":
        bad = math.nan
    elif m := re.fullmatch(r"([\[(])(.+), (.+)([\])])", r):
        lo, hi = float(m[2]), float(m[3])
        bad = hi if m[4] == ")" else hi + 1.0
        if m[1] == "(":
            bad = lo
    elif m := re.fullmatch(r"(\d+)\.\.=(\d+)", r):
        bad = int(m[2]) + 1
    elif m := re.fullmatch(r"≥ (\d+)", r):
        bad = int(m[1]) - 1 if int(m[1]) > 0 else -1
    if bad is None:
        return None
    if t == "int" and isinstance(bad, float):
        bad = int(bad)
    default = f["default"]
    if isinstance(default, list):
        return [bad] + default[1:] if len(default) > 1 else [bad]
    return bad


def fields(name):
    for f in schema(name):
        if f["fields"] is None:
            yield f["key"], f
        else:
            for g in f["fields"]:
                yield f"{f['key']}.{g['key']}", g


def nest(key: str, value):
    head, _, rest = key.partition(".")
    return {head: nest(rest, value)} if rest else {head: value}


CASES = [(name, key, f) for name in APPLY for key, f in fields(name)]


@pytest.mark.parametrize(("name", "key", "f"), CASES, ids=[f"{n}:{k}" for n, k, _ in CASES])
def test_every_declared_key_follows_the_error_rule(name, key, f):
    apply, prefix = APPLY[name]
    with pytest.raises(TypeError, match=re.escape(f"`{prefix}{key}")):
        apply(nest(key, wrong_type(f["type"])))
    bad = out_of_range(f)
    if bad is not None:
        with pytest.raises(ValueError, match=re.escape(f"`{prefix}{key}")) as e:
            apply(nest(key, bad))
        assert not isinstance(e.value, TypeError)
    # The default itself is accepted.
    if f["default"] is not None or "None" in f["type"]:
        apply(nest(key, f["default"]))


@pytest.mark.parametrize("name", list(APPLY))
def test_unknown_keys_are_both_type_and_value_errors_naming_the_key(name):
    apply, prefix = APPLY[name]
    with pytest.raises(UnknownSettingError, match=re.escape(f"`{prefix}no_such_key`")) as e:
        apply({"no_such_key": 1})
    assert isinstance(e.value, TypeError) and isinstance(e.value, ValueError)
    assert UnknownSettingError.__module__ == "quadshield"


def test_nested_and_sphere_keys_follow_the_same_rule():
    for bad, exc, key in [
        ({"reference": {"speed": 1.0}}, UnknownSettingError, "reference.speed"),
        ({"obstacle_field": {"wobble": 1}}, UnknownSettingError, "obstacle_field.wobble"),
        (
            {"obstacles": [{"centre": (0, 0, 1), "radius": 0.3}]},
            UnknownSettingError,
            "obstacles[0].centre",
        ),
        ({"obstacles": [5]}, TypeError, "obstacles[0]"),
        ({"obstacles": [((0, 0, 1), "big")]}, TypeError, "obstacles[0].radius"),
        ({"obstacles": [((0, 1), 0.3)]}, ValueError, "obstacles[0].center"),
        ({"obstacles": [{"center": (0, 0, 1)}]}, ValueError, "obstacles[0]"),
    ]:
        with pytest.raises(exc, match=re.escape(f"`{key}`")):
            _core.Batch(1, "paper", bad)
    # The standalone shield reads its spheres with the same rule.
    with pytest.raises(TypeError, match=re.escape("`obstacles[0]`")):
        quadshield.Shield(obstacles=[5])
    with pytest.raises(ValueError, match=re.escape("`obstacles[0].radius`")):
        quadshield.Shield(obstacles=[((0.0, 0.0, 1.0), -0.5)])


def test_messages_use_the_spelling_typed():
    with pytest.raises(ValueError, match="`tracking_scale`") as e:
        gymnasium.make(quadshield.CIRCLE_TRACK, tracking_scale=0.0)
    assert "reward" not in str(e.value)
    with pytest.raises(UnknownSettingError, match="'msas'"):
        gymnasium.make(quadshield.CIRCLE_TRACK, msas=0.5)
    with pytest.raises(TypeError, match=re.escape("`shield.ground`")):
        gymnasium.make_vec(quadshield.CIRCLE_TRACK, num_envs=2, shield={"ground": "yes"})
    with pytest.raises(ValueError, match=re.escape("`horizon`")):
        MPCPolicy(_core.Batch(1, "paper", {}), horizon=0)


@pytest.mark.parametrize("name", ["env", "params", "shield", "mpc"])
def test_defaults_resolve_to_themselves_for_every_preset(name):
    for preset in _core.settings_presets()[name]:
        d = _core.settings_defaults(name, preset)
        assert _core.resolve_settings(name, d, preset) == d
        assert [f["key"] for f in schema(name, preset)] == list(d)
        assert {f["key"]: f["default"] for f in schema(name, preset)} == d


def test_key_lists_come_from_the_declarations():
    assert list(_core.SETTING_KEYS) == [f["key"] for f in schema("env")]
    assert set(_core.PARAM_KEYS) <= set(SETTING_KEYS)
    assert list(_core.SHIELD_SETTING_KEYS) == [f["key"] for f in schema("shield")]
    assert list(_core.MPC_SETTING_KEYS) == [f["key"] for f in schema("mpc")]
    # Every key the environments take is a declared setting or a documented Python option.
    doc = (ROOT / "docs" / "settings.md").read_text()
    for key in quadshield.settings.ENV_OPTIONS:
        assert f"| `{key}`" in doc


def test_shield_settings_class_is_built_from_the_declaration():
    specs = schema("shield")
    assert ShieldSettings.KEYS == tuple(f["key"] for f in specs)
    s = ShieldSettings()
    for f in specs:
        value = getattr(s, f["key"])
        expected = tuple(f["default"]) if isinstance(f["default"], list) else f["default"]
        assert value == expected, f["key"]
    assert f["doc"] in ShieldSettings.__doc__
    assert ShieldSettings.paper().to_dict() == _core.settings_defaults("shield", "paper")
    with pytest.raises(UnknownSettingError):
        ShieldSettings.from_dict({"tilt": 0.1})
    with pytest.raises(ValueError, match="tilt_max"):
        ShieldSettings(tilt_max=2.0).validate()


def test_generated_tables_and_stubs_are_up_to_date():
    gen = _gen()
    for path, text in gen.outputs().items():
        assert path.read_text() == text, f"{path} is stale: run python scripts/gen_settings.py"
    stub = (ROOT / "python" / "quadshield" / "_core.pyi").read_text()
    for name in ("env", "params", "shield", "mpc"):
        assert f"class {_core.settings_type_name(name)}(TypedDict, total=False):" in stub
    for f in schema("env"):
        if f["dict"] is not None:
            assert f"class {f['type'].split('|')[-1].strip()}(TypedDict, total=False):" in stub
    doc = (ROOT / "docs" / "settings.md").read_text()
    for key, _ in fields("shield"):
        assert f"| `{key}` |" in doc


def test_numpy_values_are_read_like_python_ones():
    a = _core.resolve_settings(
        "env",
        {
            "dt": np.float32(0.04),
            "max_steps": np.int64(12),
            "terminate_on_collision": np.bool_(False),
            "start_position": np.array([0.5, 0.0, 1.0]),
        },
    )
    assert a["max_steps"] == 12 and a["terminate_on_collision"] is False
    assert a["start_position"] == [0.5, 0.0, 1.0] and abs(a["dt"] - 0.04) < 1e-7


def test_the_standalone_shield_reads_only_its_world_and_vehicle():
    assert _core.Shield().obstacles == []  # no spheres unless given
    s = quadshield.Shield(obstacles=[((0, 1, 2), 0.5)], dt=0.02, mass=0.6, ceiling=4.0)
    assert s.obstacles == [((0.0, 1.0, 2.0), 0.5)]
    with pytest.raises(UnknownSettingError, match="`max_steps`"):
        quadshield.Shield(max_steps=5)
    with pytest.raises(ValueError, match="obstacles"):
        quadshield.Shield(obstacles="random")


def test_other_number_types_are_read_as_numbers():
    from decimal import Decimal
    from fractions import Fraction

    d = _core.resolve_settings("env", {"dt": Fraction(1, 25), "start_noise": Decimal("0.1")})
    assert d["dt"] == 0.04 and d["start_noise"] == 0.1
