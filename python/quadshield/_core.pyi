"""Typed surface of the compiled engine bindings (`quadshield._core`). Hand-written."""

from typing import Any

import numpy as np
import numpy.typing as npt

STATE_DIM: int
INPUT_DIM: int
SETTING_KEYS: list[str]
PARAM_KEYS: list[str]

Sphere = tuple[tuple[float, float, float], float]

class Batch:
    """N vehicles stepped in parallel (rayon, GIL released).

    scenario: "paper" or "obstacle_field" (the preset the settings start from).
    settings: engine settings by name (see the README's table); unknown names are a ValueError.
    autoreset_mode: "next_step", "same_step" or "disabled".
    shield: None (off) or a dict of shield settings ({} for the defaults).
    """

    def __init__(
        self,
        num_envs: int,
        scenario: str,
        settings: dict[str, Any],
        autoreset_mode: str = "next_step",
        num_threads: int | None = None,
        shield: dict[str, Any] | None = None,
    ) -> None: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def obs_dim(self) -> int: ...
    @property
    def dt(self) -> float: ...
    @property
    def max_steps(self) -> int: ...
    @property
    def states(self) -> npt.NDArray[np.float64]:
        """(N, 13) copy: [r_world(3), q(4, scalar first, body→world), v_body(3), ω_body(3)]."""
    @property
    def episode_steps(self) -> npt.NDArray[np.uint64]: ...
    def reset(
        self,
        seeds: npt.NDArray[np.uint64] | None = None,
        states: npt.NDArray[np.float64] | None = None,
        mask: npt.NDArray[np.bool_] | None = None,
    ) -> npt.NDArray[np.float32]:
        """Resets all vehicles (or those in `mask`); returns the (N, obs_dim) observations."""
    def step(
        self, actions: npt.NDArray[np.float32]
    ) -> tuple[
        npt.NDArray[np.float32],
        npt.NDArray[np.float64],
        npt.NDArray[np.bool_],
        npt.NDArray[np.bool_],
        dict[str, npt.NDArray[Any]],
    ]:
        """actions (N, 4) in [-1, 1] → (obs, reward, terminated, truncated, info columns).

        info always has `cost`, `collision`, `ground_contact`, `out_of_bounds`, `diverged`,
        `tracking_error`, `min_distance`, `was_reset`, `applied_input` (N, 4); with SAME_STEP
        autoreset and an ended episode also `final_obs` (N, obs_dim) and `has_final`.
        With a shield, info also has `shield_intervened`, `shield_correction`, `shield_slack`,
        `shield_attitude_slack`, `shield_status` and `barrier_min`.
        """
    def obstacles(self, index: int) -> list[Sphere]: ...
    def params(self, index: int) -> dict[str, Any]: ...
    def set_params(self, index: int, params: dict[str, Any]) -> None:
        """Vehicle `index`'s own nominal parameters, kept across resets."""
    def reference(
        self, t: float
    ) -> tuple[tuple[float, float, float], tuple[float, float, float]]: ...

def step(
    state: npt.NDArray[np.float64],
    input: npt.NDArray[np.float64],
    dt: float = 0.05,
    substeps: int = 1,
    params: dict[str, Any] | None = None,
) -> npt.NDArray[np.float64]: ...
def derivative(
    state: npt.NDArray[np.float64],
    input: npt.NDArray[np.float64],
    params: dict[str, Any] | None = None,
) -> npt.NDArray[np.float64]: ...
def control_affine(
    state: npt.NDArray[np.float64], params: dict[str, Any] | None = None
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
def resolve_params(params: dict[str, Any] | None = None) -> dict[str, Any]: ...

MPC_SETTING_KEYS: list[str]

class Mpc:
    """Linear MPC on the hover linearisation (Clarabel), batched over a `Batch`'s vehicles.

    It reads the true states, per-vehicle parameters, episode times and the reference from the
    batch. Status codes: 0 Solved, 1 AlmostSolved, 2 MaxIterations, 3 MaxTime, 4 NumericalError,
    5 InsufficientProgress, 6 Infeasible, 7 InvalidState, 8 Other.
    """

    def __init__(
        self, settings: dict[str, Any] | None = None, num_threads: int | None = None
    ) -> None: ...
    def compute(
        self, batch: Batch
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float32], npt.NDArray[np.uint8]]:
        """→ (motor inputs (N, 4), normalised actions (N, 4), status (N,))."""
    def export_qp(
        self,
        batch: Batch,
        index: int = 0,
        state: npt.NDArray[np.float64] | None = None,
        time: float | None = None,
    ) -> dict[str, Any]: ...
    @property
    def settings(self) -> dict[str, Any]: ...
    @property
    def solves(self) -> int: ...
    @property
    def not_solved(self) -> int: ...
    @property
    def clarabel_solves(self) -> int: ...
    @property
    def last_iterations(self) -> npt.NDArray[np.uint32]: ...
    @property
    def num_threads(self) -> int: ...
    def reset_stats(self) -> None: ...

SHIELD_SETTING_KEYS: list[str]

def shield_defaults(preset: str = "default") -> dict[str, Any]:
    """The engine's shield settings: "default" (quadshield's safe design) or "paper"."""

class Shield:
    """The ECBF shield for given states and actions, outside any environment.

    `filter` returns the safe actions (same shape and float dtype) and info columns
    (`shield_intervened`, `shield_correction`, `shield_slack`, `shield_attitude_slack`,
    `shield_status`, `barrier_min`, `applied_input`).
    """

    def __init__(
        self,
        obstacles: list[Sphere] | None = None,
        settings: dict[str, Any] | None = None,
        params: dict[str, Any] | None = None,
        dt: float = 0.05,
        ground_height: float = 0.0,
        ceiling: float = 6.0,
        arena_half_width: float = 5.0,
        vehicle_radius: float = 0.0,
    ) -> None: ...
    def filter(
        self, states: npt.NDArray[np.float64], actions: npt.NDArray[np.float64]
    ) -> tuple[npt.NDArray[np.float64], dict[str, npt.NDArray[Any]]]:
        """states (N, 13), actions (N, 4), both float64 (`quadshield.Shield` converts)."""
    @property
    def settings(self) -> dict[str, Any]: ...
    @property
    def obstacles(self) -> list[Sphere]: ...
