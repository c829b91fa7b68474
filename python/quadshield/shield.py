"""The ECBF safety shield (DESIGN.md §3) from Python.

The shield lives in the Rust engine (``quadshield._core``): every control step it solves, per
vehicle, ``min ½‖u − u_nom‖²`` subject to exponential-CBF rows for each sphere, the ground, the
ceiling and the walls, a tilt limit and body-rate limits, within the motor limits. This module gives

* :class:`ShieldSettings`: the shield's settings (a frozen dataclass mirroring the engine's), with
  :meth:`ShieldSettings.to_dict` for ``_core.Batch(..., shield=...)`` and the environments'
  ``shield=`` keyword (which also takes ``True`` for the defaults or a plain dict);
* :class:`Shield`: filters given states and actions outside any environment.

Angles are in radians, lengths in metres, inputs in the engine's input units (N for kT = 1).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from quadshield import _core
from quadshield.settings import shield_dict

__all__ = ["STATUS_NAMES", "Shield", "ShieldSettings", "shield_settings_dict"]

#: Meaning of the ``shield_status`` codes (``uint8``) in ``info``.
STATUS_NAMES = {
    0: "off",
    1: "clear",  # the nominal action satisfied every row: passed through
    2: "corrected",  # the QP changed the action
    3: "relaxed",  # rows and motor limits conflicted: relaxed problem with slack (reported)
    4: "backup",  # conflict with on_infeasible="backup": the braking backup policy was applied
    5: "solver_failed",  # the solver failed: the backup policy was applied
}


@dataclasses.dataclass(frozen=True)
class ShieldSettings:
    """Settings of the shield; the defaults are the engine's (``_core.shield_defaults()``).

    Every barrier enforces ``ḧ ≥ −k1 h − k2 ḣ`` (gains ``[k1, k2]``, real poles needed: k2² ≥ 4 k1).
    See the module documentation of ``rust/quadshield/src/shield/mod.rs`` for why each default.
    """

    #: ``"dense"`` (exact active-set solver, the default) or ``"clarabel"`` (for comparison).
    solver: str = "dense"
    #: Sphere barrier gains: the paper's k1 = 1.65, critically damped (the paper's [1.65, 1.65]
    #: has complex poles and lets the vehicle into the sphere).
    sphere_gains: tuple[float, float] = (1.65, 2.57)
    #: Margin (m) added to every sphere radius (besides the vehicle radius).
    sphere_margin: float = 0.05
    #: Keep above the ground (``z ≥ ground_height + ground_margin``).
    ground: bool = True
    #: Gains of the ground, ceiling and wall half-spaces.
    plane_gains: tuple[float, float] = (1.65, 2.57)
    #: Margin (m) of the ground.
    ground_margin: float = 0.05
    #: Keep below the ceiling of the arena.
    ceiling: bool = True
    #: Keep inside the arena walls ``|x|, |y| ≤ arena_half_width``.
    walls: bool = True
    #: Margin (m) of the ceiling and the walls.
    arena_margin: float = 0.1
    #: Tilt limit (rad) of the thrust axis from the vertical; ``None`` disables it.
    tilt_max: float | None = math.radians(30.0)
    #: Gains of the tilt limit (the attitude is fast: high gains).
    tilt_gains: tuple[float, float] = (100.0, 20.0)
    #: Roll/pitch rate limit (rad/s) on the predicted rates of the next step; ``None`` disables it.
    rate_max: float | None = 3.0
    #: Yaw rate limit (rad/s); ``None`` disables it.
    yaw_rate_max: float | None = 1.0
    #: Look-ahead time (s) of the position barriers (they act on ``r + ½gT²(n − e3)``, which gives
    #: the roll and pitch torques authority); 0 gives the plain barriers of DESIGN.md §3.
    lookahead_time: float = 0.2
    #: Penalty of the slack of the position rows in the relaxed problem.
    slack_penalty: float = 1e6
    #: Penalty of the slack of the attitude rows (lower: they give way first).
    attitude_slack_penalty: float = 1e3
    #: ``"relax"`` (slack, reported) or ``"backup"`` (braking backup policy) when infeasible.
    on_infeasible: str = "relax"
    #: Corrections ``‖u − u_nom‖`` (N) at or below this are not counted as interventions.
    intervention_tol: float = 1e-9

    @classmethod
    def paper(cls) -> ShieldSettings:
        """The paper's plain ECBF: spheres only, K = [1.65, 1.65], no margin, look-ahead or limits."""
        return cls.from_dict(_core.shield_defaults("paper"))

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> ShieldSettings:
        """Settings from a dict of the engine's keys; unknown keys raise ``ValueError``."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ValueError(
                f"unknown shield setting `{unknown[0]}`; expected one of {', '.join(sorted(names))}"
            )
        kw = {k: (tuple(v) if k.endswith("_gains") else v) for k, v in d.items()}
        return cls(**kw)

    def to_dict(self) -> dict[str, Any]:
        """The dict the engine reads (``_core.Batch(..., shield=...)``, ``_core.Shield``)."""
        d = dataclasses.asdict(self)
        for k in ("sphere_gains", "plane_gains", "tilt_gains"):
            d[k] = list(d[k])
        return d

    def validate(self) -> ShieldSettings:
        """Checks the settings in the engine: a value out of range raises ``ValueError``, a value
        of the wrong type ``TypeError``, naming the bad key."""
        _core.Shield(settings=self.to_dict())
        return self

    def replace(self, **changes: Any) -> ShieldSettings:
        """A copy with some fields changed."""
        return dataclasses.replace(self, **changes)


#: ``shield=`` as the engine reads it: ``None``/``False`` → off, ``True`` → the defaults, a dict
#: (engine keys) or a :class:`ShieldSettings`; anything else is a ``TypeError``.
shield_settings_dict = shield_dict


Sphere = tuple[Sequence[float], float]


class Shield:
    """The shield for given states and actions, outside any environment.

    Parameters
    ----------
    obstacles:
        Spheres to avoid: ``[((x, y, z), radius), ...]`` or dicts ``{"center", "radius"}``.
    settings:
        ``None``/``True`` (defaults), a :class:`ShieldSettings` or a dict of engine keys.
    params:
        The vehicle's physical parameters (a dict of ``_core.resolve_params`` keys); the paper's
        vehicle by default.
    dt, ground_height, ceiling, arena_half_width, vehicle_radius:
        The world the ground, ceiling and wall barriers refer to and the control period; the
        defaults are those of the environments.

    Example
    -------
    >>> shield = Shield(obstacles=[((0.0, 1.0, 2.0), 0.5)])
    >>> safe, info = shield.filter(states, actions)   # (N, 13), (N, 4) in [-1, 1]
    """

    def __init__(
        self,
        obstacles: Sequence[Sphere | Mapping[str, Any]] | None = None,
        settings: ShieldSettings | Mapping[str, Any] | bool | None = None,
        params: Mapping[str, Any] | None = None,
        *,
        dt: float = 0.05,
        ground_height: float = 0.0,
        ceiling: float = 6.0,
        arena_half_width: float = 5.0,
        vehicle_radius: float = 0.0,
    ) -> None:
        d = shield_settings_dict(True if settings is None else settings)
        if d is None:
            raise ValueError("`settings` must not be False: a Shield always filters")
        spheres = []
        for i, s in enumerate(obstacles or []):
            if isinstance(s, Mapping):
                spheres.append({"center": tuple(s["center"]), "radius": s["radius"]})
            else:
                try:
                    center, radius = s
                except (TypeError, ValueError):
                    raise ValueError(
                        f"`obstacles[{i}]` must be ((x, y, z), radius), got {s!r}"
                    ) from None
                spheres.append(((*map(float, center),), float(radius)))
        self._core = _core.Shield(
            obstacles=spheres,
            settings=d,
            params=dict(params) if params is not None else None,
            dt=dt,
            ground_height=ground_height,
            ceiling=ceiling,
            arena_half_width=arena_half_width,
            vehicle_radius=vehicle_radius,
        )

    @property
    def settings(self) -> ShieldSettings:
        return ShieldSettings.from_dict(self._core.settings)

    @property
    def obstacles(self) -> list[tuple[tuple[float, float, float], float]]:
        return self._core.obstacles

    def filter(
        self, states: np.ndarray, actions: np.ndarray
    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Filters normalised ``actions`` in [-1, 1] at ``states``.

        ``states``: (N, 13) or (13,); ``actions``: (N, 4) or (4,). Returns the safe actions (same
        shape and float dtype as ``actions``; within the motor limits) and ``info`` with one entry
        per row: ``shield_intervened``, ``shield_correction`` (‖u − u_nom‖, N), ``shield_slack``,
        ``shield_attitude_slack``, ``shield_status`` (see :data:`STATUS_NAMES`), ``barrier_min``
        (smallest plain barrier value at the state) and ``applied_input`` (N × 4 motor inputs). For
        a single state the entries are scalars (``applied_input`` of shape (4,)).
        """
        x = np.asarray(states, dtype=np.float64)
        a_in = np.asarray(actions)
        single = x.ndim == 1
        if single != (a_in.ndim == 1):
            raise ValueError(
                f"`states` {x.shape} and `actions` {a_in.shape} must both be single or batched"
            )
        x2 = np.ascontiguousarray(x.reshape(1, -1) if single else x)
        a2 = np.ascontiguousarray(
            np.asarray(a_in, dtype=np.float64).reshape(1, -1) if single else a_in,
            dtype=np.float64,
        )
        if x2.ndim != 2 or a2.ndim != 2:
            raise ValueError(f"`states` must be (N, 13) or (13,), got {x.shape}")
        safe, info = self._core.filter(x2, a2)
        dtype = a_in.dtype if np.issubdtype(a_in.dtype, np.floating) else np.float64
        safe = safe.astype(dtype, copy=False)
        if single:
            return safe[0], {k: v[0] for k, v in info.items()}
        return safe, info

    def __repr__(self) -> str:
        return f"Shield(obstacles={self.obstacles!r}, settings={self.settings!r})"
