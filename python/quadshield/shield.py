"""The exponential-CBF safety shield from Python (its design: ``docs/shield.md``).

The shield lives in the Rust engine (``quadshield._core``): every control step it solves, per
vehicle, ``min ½‖u − u_nom‖²`` subject to exponential-CBF rows for each sphere, the ground, the
ceiling and the walls, a tilt limit and body-rate limits, within the motor limits. This module gives

* :class:`ShieldSettings`: the shield's settings (a frozen dataclass built from the engine's
  declaration), with :meth:`ShieldSettings.to_dict` for the environments' ``shield=`` keyword
  (which also takes ``True`` for the defaults or a plain dict);
* :class:`Shield`: filters given states and actions outside any environment.

Angles are in radians, lengths in metres, inputs in the engine's input units (N for kT = 1).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from quadshield import _core
from quadshield.settings import ShieldSettings, shield_dict

if TYPE_CHECKING:
    from quadshield._core import _EnvDict, _ShieldDict

__all__ = [
    "MANOEUVRE_NAMES",
    "SHIELD_INFO_KEYS",
    "STATUS_NAMES",
    "Shield",
    "ShieldSettings",
    "shield_settings_dict",
]

#: Meaning of the ``shield_status`` codes (``uint8``) in ``info`` (``docs/shield.md``): off,
#: clear (passed through), corrected (the QP changed the action), relaxed (rows and motor limits
#: conflicted: the relaxed problem, slacks reported), backup (a backup manoeuvre was applied: the
#: QP's input would not have been saved), solver_failed (the escape manoeuvre was applied),
#: unavoidable (no backup manoeuvre saves the state: the one lasting longest is flown; of those
#: meeting no constraint within the horizon, the one keeping farthest from them).
STATUS_NAMES: dict[int, str] = dict(_core.STATUS_NAMES)

#: The backup manoeuvres (``shield_manoeuvre`` in ``info``; −1: none saves the state).
MANOEUVRE_NAMES: dict[int, str] = dict(_core.MANOEUVRE_NAMES)

#: The info columns a shield adds, one entry per vehicle each (``docs/shield.md``).
SHIELD_INFO_KEYS: tuple[str, ...] = tuple(_core.SHIELD_INFO_KEYS)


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
    **env:
        Environment settings the world comes from, as for the environments: ``dt``,
        ``ground_height``, ``ceiling``, ``arena_half_width``, ``vehicle_radius`` (the
        environments' defaults), or the vehicle's parameters (``mass=``, ...).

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
        **env: Any,
    ) -> None:
        d = shield_settings_dict(True if settings is None else settings)
        if d is None:
            raise ValueError("`settings` must not be False: a Shield always filters")
        world = {**dict(params or {}), **env, "obstacles": [] if obstacles is None else obstacles}
        # (The engine checks every key and value of the dicts it is given.)
        self._core = _core.Shield(settings=cast("_ShieldDict", d), env=cast("_EnvDict", world))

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
        per row: the columns of :data:`SHIELD_INFO_KEYS` (``shield_status`` coded as in
        :data:`STATUS_NAMES`, ``barrier_min`` the smallest plain barrier value at the state) and
        ``applied_input`` (N × 4 motor inputs). For a single state the entries are scalars
        (``applied_input`` of shape (4,)). Each state is verified on its own (the shield keeps no
        memory between calls, so it flies no escape: ``escape_search`` acts in an env only);
        ``backup`` and ``unavoidable`` otherwise mean what they mean in an env.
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
