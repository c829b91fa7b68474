"""Typed surface of the compiled engine bindings (`quadshield._core`). Hand-written."""

from typing import Any

import numpy as np
import numpy.typing as npt

STATE_DIM: int
INPUT_DIM: int
SETTING_KEYS: list[str]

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
        """actions (N, 4) in [-1, 1] → (obs, reward, terminated, truncated, info columns)."""
    def obstacles(self, index: int) -> list[Sphere]: ...
    def params(self, index: int) -> dict[str, Any]: ...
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
