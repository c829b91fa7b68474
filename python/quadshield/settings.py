"""Settings across the boundary, built from the engine's one declaration of each.

Every settings struct is declared once, in the Rust engine: each field's key, type, default,
range and one line of documentation. This module reads those declarations
(``_core.settings_schema``) instead of repeating them: the keyword lists of the environments,
:class:`ShieldSettings` and the documentation tables all come from them.

The error rule, the same for every settings dict, nested dict and sphere: a key the settings do
not have raises :class:`UnknownSettingError` (a ``TypeError``, as Python raises for an unexpected
keyword argument; also a ``ValueError``, as earlier releases did); a value of the wrong type a
``TypeError``; a value out of its range a ``ValueError``. Each names the key as typed, with its
path (``reference.radius``, ``obstacles[2].center``, ``shield.tilt_max``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, ClassVar, Literal

from quadshield import _core

__all__ = [
    "ENV_OPTIONS",
    "PARAM_KEYS",
    "SETTING_KEYS",
    "ShieldSettings",
    "UnknownSettingError",
    "schema",
    "settings_class",
    "shield_dict",
    "split_kwargs",
]

#: A key the settings do not have (a ``TypeError`` and a ``ValueError``).
UnknownSettingError: type[TypeError] = _core.UnknownSettingError

#: Keywords of the environments handled in Python (not engine settings).
ENV_OPTIONS = ("shield", "render_mode", "num_threads", "max_episode_steps")

#: Engine setting keywords of the environments, the vehicle's parameters included.
SETTING_KEYS = tuple(_core.SETTING_KEYS)
#: The vehicle's parameters (a part of :data:`SETTING_KEYS`; also ``params=`` dicts).
PARAM_KEYS = tuple(_core.PARAM_KEYS)


#: Keywords that were replaced, with what replaced them (the error says so; from the engine).
RENAMED: dict[str, str] = dict(_core.RENAMED_SETTINGS)


def disturbance_preset(name: str) -> dict[str, Any]:
    """The keys of the disturbance preset ``name`` ("none", "realistic") as a dict, to modify:
    ``disturbance={**disturbance_preset("realistic"), "delay": 2}``."""
    return _core.settings_defaults("disturbance", name)


def schema(name: str, preset: str | None = None) -> list[dict[str, Any]]:
    """The declared fields of the settings ``name`` ("env", "params", "shield", "mpc",
    "disturbance"): dicts
    with ``key``, ``type``, ``default`` (the preset's), ``range``, ``doc`` and, for nested dicts,
    ``dict`` and ``fields``."""
    return _core.settings_schema(name, preset)


def split_kwargs(env_id: str, kwargs: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """Returns (engine settings, env options); an unknown keyword is an
    :class:`UnknownSettingError` naming it."""
    settings: dict[str, Any] = {}
    options: dict[str, Any] = {}
    for key, value in kwargs.items():
        if key in ENV_OPTIONS:
            options[key] = value
        elif key in SETTING_KEYS:
            settings[key] = value
        elif key in RENAMED:
            raise UnknownSettingError(f"{env_id}: {key!r} was replaced by {RENAMED[key]}")
        else:
            raise UnknownSettingError(
                f"{env_id}: unknown keyword argument {key!r}; expected one of "
                f"{', '.join(SETTING_KEYS + ENV_OPTIONS)}"
            )
    steps = options.pop("max_episode_steps", None)
    if steps is not None:
        if "max_steps" in settings and settings["max_steps"] != steps:
            raise ValueError("give max_steps or max_episode_steps, not both")
        settings["max_steps"] = steps
    return settings, options


def shield_dict(shield: Any) -> dict[str, Any] | None:
    """``shield=`` as the engine reads it: ``None``/``False`` (off), ``True`` (defaults), a dict
    of shield settings or a :class:`ShieldSettings`; anything else is a ``TypeError``."""
    if shield is None or shield is False:
        return None
    if shield is True:
        return {}
    if isinstance(shield, Mapping):
        return dict(shield)
    to_dict = getattr(shield, "to_dict", None)
    if callable(to_dict):
        return dict(to_dict())
    raise TypeError(
        f"`shield` must be a bool, a dict or a ShieldSettings, got {type(shield).__name__}"
    )


def _frozen(value: Any) -> Any:
    """A default as a dataclass field holds it: lists become tuples (hashable, immutable)."""
    if isinstance(value, list):
        return tuple(_frozen(v) for v in value)
    return value


def _thawed(value: Any) -> Any:
    """A field as the engine's dicts hold it: tuples become lists."""
    if isinstance(value, tuple):
        return [_thawed(v) for v in value]
    return value


def settings_class(
    name: str, class_name: str, doc: str, extra: Mapping[str, Any] | None = None
) -> type:
    """A frozen dataclass with one field per key of the declared settings ``name``, its
    defaults the engine's, each field documented by its declaration; with ``to_dict``,
    ``from_dict``, ``validate``, ``replace``, ``preset`` and the methods of ``extra``."""
    specs = schema(name)
    fields = [
        (
            s["key"],
            s["type"],
            dataclasses.field(
                default=_frozen(s["default"]),
                metadata={"doc": s["doc"], "range": s["range"]},
            ),
        )
        for s in specs
    ]
    keys = tuple(s["key"] for s in specs)
    lines = [doc, "", "Fields (the engine's declarations):", ""]
    lines += [f"* ``{s['key']}`` ({s['type']}, {s['range']}): {s['doc']}" for s in specs]

    def to_dict(self) -> dict[str, Any]:
        """The dict the engine reads (every key)."""
        return {k: _thawed(getattr(self, k)) for k in keys}

    @classmethod  # type: ignore[misc]  # (attached to the class made below)
    def from_dict(cls, d: Mapping[str, Any]):
        """Settings from a dict of the engine's keys (absent keys keep their defaults); an
        unknown key raises :class:`UnknownSettingError`."""
        unknown = [k for k in d if k not in keys]
        if unknown:
            raise UnknownSettingError(
                f"unknown {name} setting `{unknown[0]}`; expected one of {', '.join(keys)}"
            )
        return cls(**{k: _frozen(v) for k, v in d.items()})

    @classmethod  # type: ignore[misc]  # (attached to the class made below)
    def preset(cls, preset: str):
        """The engine's preset of that name (see ``_core.settings_presets()``)."""
        return cls.from_dict(_core.settings_defaults(name, preset))

    def validate(self):
        """Checks the settings in the engine (the error rule of the module documentation);
        returns them."""
        _core.resolve_settings(name, self.to_dict())
        return self

    def replace(self, **changes: Any):
        """A copy with some fields changed."""
        return dataclasses.replace(self, **{k: _frozen(v) for k, v in changes.items()})

    cls = dataclasses.make_dataclass(
        class_name,
        fields,
        frozen=True,
        namespace={
            "__doc__": "\n".join(lines),
            "__module__": __name__,
            "to_dict": to_dict,
            "from_dict": from_dict,
            "preset": preset,
            "validate": validate,
            "replace": replace,
            "KEYS": keys,
            **(extra or {}),
        },
    )
    return cls


def _paper(cls):
    """The paper's plain ECBF: spheres only, K = [1.65, 1.65], no margin, look-ahead or limits."""
    return cls.preset("paper")


if TYPE_CHECKING:
    # What type checkers see of ShieldSettings: the class built below from the engine's
    # declaration, its fields written out by scripts/gen_settings.py (a test checks them).
    @dataclasses.dataclass(frozen=True)
    class ShieldSettings:
        """Settings of the shield (built from the engine's declaration at import)."""

        KEYS: ClassVar[tuple[str, ...]]
        # BEGIN GENERATED: ShieldSettings fields (python scripts/gen_settings.py)
        solver: Literal["dense", "clarabel"] = "dense"
        """The QP solver: "dense" (exact active set, the default) or "clarabel" (comparison)."""
        sphere_gains: tuple[float, ...] = (1.65, 2.57)
        """ECBF gains [k1, k2] of the sphere barriers: the paper's k1, critically damped."""
        sphere_margin: float = 0.05
        """Margin (m) added to every sphere radius (besides the vehicle radius)."""
        ground: bool = True
        """Keep above the ground: z ≥ ground_height + ground_margin."""
        plane_gains: tuple[float, ...] = (1.65, 2.57)
        """ECBF gains of the ground, ceiling and wall half-spaces."""
        ground_margin: float = 0.05
        """Margin (m) of the ground."""
        ceiling: bool = True
        """Keep below the ceiling: z ≤ ceiling − arena_margin."""
        walls: bool = True
        """Keep inside the walls: |x|, |y| ≤ arena_half_width − arena_margin."""
        arena_margin: float = 0.1
        """Margin (m) of the ceiling and the walls."""
        vehicles: bool = True
        """In a shared airspace (`airspace_size` > 1): a pairwise barrier row for each of the `vehicle_rows` most urgent of the 24 nearest other vehicles, each vehicle taking half of each pair's condition."""
        vehicle_margin: float = 0.05
        """Margin (m) kept between two vehicles' surfaces by the pairwise rows."""
        vehicle_rows: int | None = None
        """The pairwise rows per vehicle: its most urgent neighbours (of the 24 nearest) that get one. None: 1 behind the airspace-wide verification (which keeps the vehicles apart; more rows jam a crowd), 8 without it (the robust shield, `verify_vehicles=False`: the rows are then all that steers them apart); `docs/airspace_shield.md`."""
        verify_vehicles: bool = True
        """In a shared airspace on the nominal plant, with `verify`: an input is accepted only if its saving flight meets none of the other vehicles' committed flights, and of two accepted inputs whose flights meet the later vehicle's is refused (the airspace-wide verification, `docs/shield.md`); off: each vehicle is verified against its world alone."""
        tilt_max: float | None = 0.5235987755982988
        """Tilt limit θ_max (rad) of the thrust axis from the vertical; None disables it."""
        tilt_gains: tuple[float, ...] = (100.0, 20.0)
        """ECBF gains of the tilt limit (the attitude is fast: much higher gains)."""
        rate_max: float | None = 3.0
        """Roll and pitch rate limit (rad/s) on the predicted rates of the next step; None: off."""
        yaw_rate_max: float | None = 1.0
        """Yaw rate limit (rad/s) on the predicted rate of the next step; None: off."""
        lookahead_time: float = 0.2
        """Look-ahead time T (s) of the sphere and wall barriers (length ½gT²); 0: plain barriers."""
        slack_penalty: float = 1000000.0
        """Penalty of the slack of the collision rows (spheres, ground) in the relaxed problem."""
        arena_slack_penalty: float = 1000000.0
        """Penalty of the slack of the arena rows (ceiling, walls): leaving the arena ends the episode as a contact does, so as high as the collision rows' by default."""
        tilt_slack_penalty: float = 1000.0
        """Penalty of the slack of the tilt row (lower: it gives way before the position rows)."""
        rate_slack_penalty: float = 100.0
        """Penalty of the slack of the rate rows (lowest: they give way first)."""
        on_infeasible: Literal["relax", "backup"] = "relax"
        """When the QP is infeasible: "relax" (slack, reported) or "backup" (braking policy)."""
        intervention_tol: float = 1e-09
        """Corrections ‖u − u_nom‖ (input units) at or below this are not interventions."""
        verify: bool = True
        """Verify every input on the engine's model with the backup manoeuvres (the sound layer)."""
        backup_horizon: float = 5.0
        """Longest flight (s) of a backup manoeuvre when verifying."""
        backup_brake_rate: float = 2.0
        """Braking rate k (1/s) of the backup manoeuvres: they ask r̈ = −k (w − w*) horizontally and four times that vertically."""
        backup_tilt_max: float = 0.6
        """Tilt limit (rad) of the brake and the escape (the hard brake and the dodge take up to 1.2 rad)."""
        escape_distance: float = 0.5
        """Clearance (m) below which the escape manoeuvre moves away from a constraint."""
        escape_speed: float = 1.0
        """Speed (m/s) of the escape manoeuvre away from close constraints."""
        blend: int = 0
        """When the verification refuses the QP's input, the inputs 1/2, 1/4, … of the way from the backup's input toward it are tried first (`blend` of them) and the first whose successor is saved flies (status `backup`), so that a vehicle held at a margin makes what progress a verified input allows; 0: the backup's input (measured in crowds, not adopted: `docs/airspace_shield.md`)."""
        escape_search: bool = True
        """With `verify`, on the nominal plant, `airspace_size` 1: before reporting `unavoidable`, search for an open-loop input sequence that meets no unsafe state and ends in a state a manoeuvre saves (the escape search: once per stretch of unsaved states, at most about 0.1 s of one thread), and fly it (status `backup`) if one is found (`docs/oracle.md`)."""
        estimate_gain: float = 0.2
        """Robust shield (under disturbance only): weight of each step's prediction error in the disturbance estimate, an acceleration its model adds (0: no estimate)."""
        estimate_max: float = 5.0
        """Robust shield: largest norm (m/s²) of the disturbance estimate."""
        estimate_vehicle: bool = True
        """Robust shield: the prediction errors also estimate the vehicle's mass (along the thrust axis) and its inertia (the body rates), within 1/1.5 to 1.5 times the nominal values."""
        mass_interval: bool = True
        """Robust shield: every input is verified on the lightest and the heaviest vehicle of the mass interval the declared mass and thrust errors leave around the estimate (the lag and the noise aside, the vertical authority of a light vehicle on the nominal motors is what runs out first)."""
        robust_margin: float | None = None
        """Robust shield: clearance (m) kept from every constraint besides the margins above; None: derived from the declared disturbance."""
        robust_push: float | None = None
        """Robust shield: an acceleration (m/s²) toward the nearest constraint that the verification's rollouts add over their first `robust_push_time` seconds (what its model cannot predict: the attitude that the motors' thrust noise knocks about); None: derived from the declared disturbance."""
        robust_push_time: float = 1.0
        """Robust shield: how long (s) the push lasts from the start of each rollout, when the rollout starts at `robust_push_speed` or faster."""
        robust_push_speed: float = 0.0
        """Robust shield: 0 (the default): the push lasts its whole time from any start; a speed (m/s): the push lasts its whole time from starts at this speed or faster, in proportion to the speed from slower ones, and not at all from rest (less room asked of slow vehicles, so more of them pass obstacles, at a measured cost in contacts: `docs/disturbance.md`)."""
        robust_tilt_max: float | None = 1.2
        """Robust shield: the most tilt (rad) of a state the QP's input may lead to, else the input is refused and a backup manoeuvre flies (beyond it what the model cannot predict, the torques of the motors' thrust noise, lag and inertia error, grows faster than the margin and the push cover); None: no bound."""
        robust_rate_max: float | None = 6.0
        """Robust shield: the most body rate (rad/s) of a state the QP's input may lead to, as `robust_tilt_max`; None: no bound."""
        delay_compensation: bool = True
        """Robust shield: under a control delay, filter the state predicted after the inputs in flight."""
        model_plant: bool = True
        """Robust shield: its model includes the declared rotor drag (against still air) and motor time constant, and its manoeuvres' attitude loop is slowed for the motors' lag."""
        reverify: bool = True
        """Robust shield: when the input is refused, check that the remembered manoeuvre still saves the observed state (else look for another, or report it unavoidable)."""
        # END GENERATED: ShieldSettings fields

        def to_dict(self) -> dict[str, Any]: ...
        @classmethod
        def from_dict(cls, d: Mapping[str, Any]) -> ShieldSettings: ...
        @classmethod
        def preset(cls, preset: str) -> ShieldSettings: ...
        @classmethod
        def paper(cls) -> ShieldSettings: ...
        def validate(self) -> ShieldSettings: ...
        def replace(self, **changes: Any) -> ShieldSettings: ...

else:
    ShieldSettings = settings_class(
        "shield",
        "ShieldSettings",
        "Settings of the shield; the defaults are the engine's. ``ShieldSettings.paper()`` is the "
        "paper's plain ECBF. Every barrier enforces ``ḧ ≥ −k1 h − k2 ḣ`` (gains ``[k1, k2]``); "
        "angles are in radians, lengths in metres, inputs in input units (N for kT = 1).",
        extra={"paper": classmethod(_paper)},
    )
