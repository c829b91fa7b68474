"""The MPC baseline (``docs/mpc.md``) as a policy with stable-baselines3's ``predict`` signature.

The controller itself lives in the Rust engine (``quadshield._core.Mpc``): a linear MPC on the hover
linearisation, solved with Clarabel, batched over the vehicles with one reused solver per thread.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, cast

import numpy as np

from quadshield import _core
from quadshield.policies import core_of, observation_rows

if TYPE_CHECKING:
    from quadshield._core import _MpcDict

__all__ = ["MODES", "STATUS_NAMES", "MPCPolicy"]

#: The two modes: ``"paper"`` tracks the current reference point at every stage (the paper's
#: reference implementation: horizon 50, Q = 1e7·I, R = I, Q_f = Q); ``"preview"`` (the default)
#: tracks the reference along the horizon, r_ref(t + k·dt) with its velocity.
MODES = ("paper", "preview")

#: Meaning of the status codes (``uint8``) returned per vehicle. Only 0 is a success; every other
#: code applied the fallback (the reduced-accuracy input for 1, else the hover input, clipped).
STATUS_NAMES = {
    0: "solved",
    1: "almost_solved",
    2: "max_iterations",
    3: "max_time",
    4: "numerical_error",
    5: "insufficient_progress",
    6: "infeasible",
    7: "invalid_state",
    8: "other",
}


class MPCPolicy:
    """Linear MPC tracking the reference, as a policy for one environment or a batch of them.

    **It reads the true state of every vehicle** (and its physical parameters, episode time and the
    reference) straight from the environment's engine, not from the observation: it is a
    privileged, model-based baseline. The observation passed to :meth:`predict` only fixes the
    output shape.

    Parameters
    ----------
    env:
        A quadshield environment: a single env (``gymnasium.make(...)``, possibly wrapped), a
        Gymnasium vector env (``gymnasium.make_vec(...)``), ``quadshield.sb3.SB3VecEnv``, or an
        engine batch ``quadshield._core.Batch`` itself.
    mode:
        ``"preview"`` (default) or ``"paper"`` (see :data:`MODES`).
    num_threads:
        ``None`` uses rayon's global pool; an integer gives the MPC its own pool. Results are
        bit-identical either way.
    **settings:
        Overrides of the mode's preset: ``horizon``, ``q_diag`` (12 or a number), ``q_scale``,
        ``r_diag`` (4 or a number), ``terminal`` (``"riccati"`` or a multiple of Q), ``max_iter``,
        ``tolerance``, ``unconstrained_first``. A value of the wrong type raises ``TypeError``, a value
        out of range ``ValueError``, naming the setting.
    """

    def __init__(
        self, env: Any, mode: str = "preview", num_threads: int | None = None, **settings: Any
    ):
        if mode not in MODES:
            raise ValueError(f"invalid value for `mode`: expected one of {MODES}, got {mode!r}")
        self.core = env if isinstance(env, _core.Batch) else core_of(env)
        self.mpc = _core.Mpc(cast("_MpcDict", {"mode": mode, **settings}), num_threads)
        n = self.core.num_envs
        #: Status code per vehicle of the last :meth:`predict` (see :data:`STATUS_NAMES`).
        self.last_status = np.zeros(n, np.uint8)
        #: Motor inputs (N) per vehicle of the last :meth:`predict`, shape (N, 4).
        self.last_inputs = np.zeros((n, 4), np.float64)

    @property
    def settings(self) -> dict[str, Any]:
        """The resolved settings (preset of the mode plus overrides)."""
        return self.mpc.settings

    @property
    def solves(self) -> int:
        """Vehicle solves since creation or :meth:`reset_counters`."""
        return int(self.mpc.solves)

    @property
    def infeasible_count(self) -> int:
        """Solves that did not end ``Solved`` (each one applied the fallback)."""
        return int(self.mpc.not_solved)

    def reset_counters(self) -> None:
        self.mpc.reset_stats()

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, None]:
        """Normalised actions in [-1, 1]: shape (4,) for one observation of shape (obs_dim,),
        (N, 4) for a batch of N. ``state``, ``episode_start`` and ``deterministic`` are accepted
        for SB3 compatibility and ignored (the MPC is deterministic and keeps no memory)."""
        single, _ = observation_rows(observation, self.core.num_envs)
        inputs, actions, status = self.mpc.compute(self.core)
        self.last_inputs = inputs
        self.last_status = status
        return (actions[0] if single else actions), None
