"""What training costs in safety: the counts every training backend keeps over its steps.

Read in bulk from the engine's columns of one step (``info`` of the vector env, or an SB3
VecEnv's ``last_columns``), one entry per vehicle.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = ["SAFETY_KEYS", "add_step", "new_totals"]

#: The counts of ``training_safety.json``, in its order.
SAFETY_KEYS = (
    "vehicle_steps",
    "unsafe_steps",
    "collision_steps",
    "ground_contact_steps",
    "out_of_bounds_ends",
    "off_track_ends",
    "shield_interventions",
    "shield_unavoidable",
)

#: The shield's `unavoidable` status code (``quadshield.shield.STATUS_NAMES``).
_UNAVOIDABLE = 6


def new_totals() -> dict[str, int]:
    """Every count at zero."""
    return dict.fromkeys(SAFETY_KEYS, 0)


def add_step(totals: dict[str, int], cols: Mapping[str, Any]) -> None:
    """Adds one step's columns to ``totals``: the unsafe steps (the ``cost``), collisions, ground
    contacts, exits, off-track ends, and with a shield its interventions and unavoidable states."""
    totals["vehicle_steps"] += len(cols["cost"])
    totals["unsafe_steps"] += int(np.count_nonzero(cols["cost"]))
    totals["collision_steps"] += int(np.count_nonzero(cols["collision"]))
    totals["ground_contact_steps"] += int(np.count_nonzero(cols["ground_contact"]))
    totals["out_of_bounds_ends"] += int(np.count_nonzero(cols["out_of_bounds"]))
    totals["off_track_ends"] += int(np.count_nonzero(cols["off_track"]))
    if "shield_intervened" in cols:
        totals["shield_interventions"] += int(np.count_nonzero(cols["shield_intervened"]))
        totals["shield_unavoidable"] += int(np.count_nonzero(cols["shield_status"] == _UNAVOIDABLE))
