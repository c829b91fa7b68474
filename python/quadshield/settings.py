"""Keyword arguments of the environments, split into engine settings and Python-side options.

Every engine setting has its default in the Rust engine (the paper's values); an absent keyword
keeps it. See the README's "Settings" table for the meaning of each keyword.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from quadshield import _core

#: Keywords handled in Python (not engine settings).
ENV_OPTIONS = ("shield", "render_mode", "num_threads", "max_episode_steps")

#: Engine setting keywords, physical parameters included (the engine's lists).
PARAM_KEYS = tuple(_core.PARAM_KEYS)
SETTING_KEYS = tuple(_core.SETTING_KEYS) + PARAM_KEYS

SCENARIOS = ("paper", "obstacle_field")


def split_kwargs(env_id: str, kwargs: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """Returns (engine settings, env options); an unknown keyword is a TypeError naming it."""
    settings: dict[str, Any] = {}
    options: dict[str, Any] = {}
    for key, value in kwargs.items():
        if key in ENV_OPTIONS:
            options[key] = value
        elif key in SETTING_KEYS:
            settings[key] = value
        else:
            raise TypeError(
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
    """`shield=` as the engine reads it: None/False (off), True (defaults), a dict or settings."""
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
