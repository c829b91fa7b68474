"""Gymnasium faces of the Rust batch: `QuadEnv` (one vehicle) and `QuadVectorEnv` (N vehicles).

Both are thin: every step is one call into `quadshield._core.Batch`, which steps the vehicles in
parallel with the GIL released and returns fresh NumPy arrays.

The environments' spec (spaces, reward, episode end, info, version history) is the docstring of
:class:`QuadEnv`; ``docs/model.md`` derives it and ``docs/settings.md`` lists every keyword.

Seeding rule
    `QuadVectorEnv.reset(seed=s)` seeds vehicle i with `s + i`, exactly as `QuadEnv.reset(seed=s + i)`
    seeds a single environment, so N single environments seeded that way fly the same trajectories.
    A list of N seeds is also accepted. Unseeded resets continue each vehicle's own stream.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, cast

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from quadshield import _core
from quadshield.settings import shield_dict, split_kwargs

if TYPE_CHECKING:
    from quadshield._core import _EnvDict

STATE_DIM = _core.STATE_DIM
INPUT_DIM = _core.INPUT_DIM

_AUTORESET_NAMES = {
    AutoresetMode.NEXT_STEP: "next_step",
    AutoresetMode.SAME_STEP: "same_step",
    AutoresetMode.DISABLED: "disabled",
}


def make_core(
    env_id: str,
    scenario: str,
    num_envs: int,
    autoreset_mode: str,
    kwargs: dict[str, Any],
) -> tuple[_core.Batch, dict[str, Any]]:
    """Builds the engine batch from environment keywords; returns it and the Python options."""
    if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)):
        raise TypeError(f"`num_envs` must be an int, got {type(num_envs).__name__}")
    if num_envs < 1:
        raise ValueError(f"`num_envs` must be >= 1, got {num_envs}")
    settings, options = split_kwargs(env_id, kwargs)
    num_threads = options.get("num_threads")
    if num_threads is not None and (
        isinstance(num_threads, bool) or not isinstance(num_threads, (int, np.integer))
    ):
        raise TypeError(f"`num_threads` must be an int or None, got {type(num_threads).__name__}")
    extra: dict[str, Any] = {}
    shield = shield_dict(options.get("shield"))
    if shield is not None:
        extra["shield"] = shield
    threads = None if num_threads is None else int(num_threads)
    # (The engine checks every key and value of the dict it is given.)
    env = cast("_EnvDict", settings)
    core = _core.Batch(int(num_envs), scenario, env, autoreset_mode, threads, **extra)
    return core, options


def _asarray(name: str, value: Any) -> np.ndarray:
    try:
        return np.asarray(value)
    except (ValueError, TypeError) as e:
        raise ValueError(f"`{name}` must be a rectangular array of numbers: {e}") from None


def as_actions(actions: Any, shape: tuple[int, ...]) -> np.ndarray:
    """Actions as a C-contiguous float32 array of `shape`, or a TypeError/ValueError.

    Clipping to [-1, 1] and the finiteness check happen in the engine (refused before any vehicle
    moves); values too large for float32 are clipped here first so that they are not refused.
    """
    if (
        type(actions) is np.ndarray
        and actions.dtype == np.float32
        and actions.shape == shape
        and actions.flags.c_contiguous
    ):
        return actions
    a = _asarray("action", actions)
    if a.dtype.kind not in "fiu":
        raise TypeError(f"`action` must hold real numbers, got dtype {a.dtype}")
    if a.shape != shape:
        raise ValueError(f"`action` must have shape {shape}, got {a.shape}")
    if a.dtype.kind == "f" and a.dtype.itemsize > 4:
        if not np.isfinite(a).all():
            raise ValueError("`action` must be finite (no NaN or infinity)")
        a = np.clip(a, -1.0, 1.0)
    return np.ascontiguousarray(a, dtype=np.float32)


def as_states(state: Any, num_envs: int) -> np.ndarray:
    """Start states of shape (13,) (broadcast) or (N, 13) as a float64 (N, 13) array."""
    x = _asarray("state", state)
    if x.dtype.kind not in "fiu":
        raise TypeError(f"`state` must hold real numbers, got dtype {x.dtype}")
    if x.shape == (STATE_DIM,):
        x = np.broadcast_to(x, (num_envs, STATE_DIM))
    if x.shape != (num_envs, STATE_DIM):
        raise ValueError(
            f"`state` must have shape ({STATE_DIM},) or ({num_envs}, {STATE_DIM}), got {x.shape}"
        )
    return np.ascontiguousarray(x, dtype=np.float64)


def as_seeds(seed: Any, num_envs: int) -> np.ndarray:
    """`seed` (an int, or a list of N ints) as the N per-vehicle seeds: vehicle i gets seed + i."""
    if isinstance(seed, (list, tuple, np.ndarray)):
        if len(seed) != num_envs:
            raise ValueError(f"`seed` must be an int or a list of {num_envs} ints, got {len(seed)}")
        seeds = [_check_seed(s) for s in seed]
    else:
        base = _check_seed(seed)
        seeds = [base + i for i in range(num_envs)]
    return np.array([s % 2**64 for s in seeds], dtype=np.uint64)


def _check_seed(s: Any) -> int:
    if isinstance(s, bool) or not isinstance(s, (int, np.integer)):
        raise TypeError(f"`seed` must be an int, got {type(s).__name__}")
    if s < 0:
        raise ValueError(f"`seed` must be >= 0, got {s}")
    return int(s)


def _spaces(obs_dim: int) -> tuple[spaces.Box, spaces.Box]:
    obs = spaces.Box(-np.inf, np.inf, (obs_dim,), np.float32)
    act = spaces.Box(-1.0, 1.0, (INPUT_DIM,), np.float32)
    return obs, act


def _reference_points(core: _core.Batch, count: int = 240) -> np.ndarray:
    horizon = core.max_steps * core.dt
    return np.array([core.reference(t)[0] for t in np.linspace(0.0, horizon, count)])


def _render(core: _core.Batch, states: np.ndarray, trail: list[np.ndarray] | None) -> np.ndarray:
    from quadshield import render

    ref = _reference_points(core)
    center = (float(ref[:, 0].mean()), float(ref[:, 1].mean()), float(ref[:, 2].mean()))
    half = max(2.0, float(np.abs(ref[:, :2] - center[:2]).max()) + 1.0)
    return render.draw(
        states,
        core.obstacles(0),
        ref,
        trail=None if not trail else np.array(trail),
        view_half_width=half,
        reference_center=center,
    )


class QuadEnv(gymnasium.Env):
    """One quadrotor: a batch of one. ``gymnasium.make("quadshield/CircleTrack-v0", **kwargs)``.

    ## Description

    A quadrotor of the paper "Safe MPC for Quadrotors using Control Barrier Functions" tracks a
    reference circle among spherical obstacles. ``quadshield/CircleTrack-v0`` is the paper's
    scenario: a circle of radius 1 m about the origin at z = 2 m, one revolution in 50 s, one
    sphere of radius 0.5 at (0, 1, 2) on it. ``quadshield/ObstacleField-v0`` puts 1–4 random
    spheres along the same circle, drawn anew per episode. With ``shield=True`` an
    exponential-CBF QP filters every action before it reaches the motors (``docs/shield.md``).

    ## Action Space

    ``Box(-1, 1, (4,), float32)``, its meaning set by ``action_mode``. ``"motors"`` (the
    default, the paper's input): one normalised input per motor, mapped affinely onto
    ``[motor_min, motor_max]`` (0.2·mg to 0.6·mg per motor by default; hover is −0.75).
    ``"ctbr"``: collective thrust (0 is hover, −1 and +1 the motors' least and most) and roll,
    pitch and yaw rate commands (±``ctbr_max_rates``, rad/s, body frame) tracked by a rate loop in
    the engine (``docs/model.md``). The shield filters the motor inputs in every mode. Finite
    values outside [−1, 1] are clipped; NaN or infinite values raise ``ValueError`` and nothing
    moves.

    ## Observation Space

    ``Box(-inf, inf, (22 + 4K,), float32)``, K = ``observed_obstacles`` (2 for CircleTrack,
    3 for ObstacleField), world frame unless noted: ``0:3`` position error r − r_ref (m),
    ``3:6`` reference velocity (m/s), ``6:15`` rotation matrix body→world (row-major),
    ``15:18`` world velocity (m/s), ``18:21`` body rates (rad/s, body frame), ``21`` height above
    the ground (m), then per nearest obstacle: centre − r (3, m) and the distance to its surface
    (m); absent ones are (0, 0, 0, 10). Options append, in this order: ``obs_preview`` future
    reference points r_ref(t + j·``obs_preview_interval``) − r (3 each, m), the previous applied
    action (``obs_previous_action``, 4), the shield's last correction
    (``obs_shield_correction``, 4; both in the action mode's terms) and the leaky integral of the
    position error (``obs_error_integral`` = its time constant in s, 3, m·s). The raw 13-dim state ``[r,
    q (scalar first), v_body, ω_body]`` is ``env.unwrapped.state``.

    ## Rewards

    ``exp(−‖r − r_ref‖ / tracking_scale) − effort_weight · ‖a‖²/4
    − intervention_weight · ‖u − u_nom‖ / (u_max − u_min)`` per step (0.5, 0.01, 0 by default),
    minus ``crash_penalty`` (10) on a step that ends the episode unsafely.

    ## Starting State

    Level and at rest at ``start_position`` ((1, 0, 0), on the ground), plus a Gaussian offset of
    ``start_noise`` (0) m; ``reset(options={"state": x})`` starts from any 13-dim state.

    ## Episode End

    Terminated on entering an obstacle (unless ``terminate_on_collision=False``), going below the
    ground, leaving the arena (|x|, |y| > 5 m or z > 6 m), diverging (a non-finite state or a
    body rate above 50 rad/s) or, when ``max_tracking_error`` is set, losing track (``off_track``:
    farther than that from the reference); truncated after ``max_steps`` (1000 steps, 50 s at 20 Hz).

    ## Info

    ``cost`` (1.0 when inside an obstacle or another vehicle or below the ground after the step, as in
    Safety-Gymnasium), ``collision``, ``ground_contact``, ``out_of_bounds``, ``diverged``, ``off_track``,
    ``tracking_error`` (m), ``min_distance`` (m), ``was_reset``, ``applied_input`` (the motor
    inputs after the shield), ``applied_action`` (those inputs as an action of the action mode:
    what the agent's action became); with a shield also the columns of
    ``quadshield.shield.SHIELD_INFO_KEYS`` (``shield_status``, ``shield_manoeuvre``, the slacks,
    ...: ``docs/shield.md``); with ``airspace_size`` > 1 (vehicles sharing an arena,
    ``docs/airspace.md``) also ``vehicle_collision`` and ``min_separation`` (m).

    ## Arguments

    Every engine setting as a keyword (``dt``, ``mass``, ``obstacles``, ``reference``, ...: the
    tables of ``docs/settings.md``), plus ``shield``, ``render_mode`` (``"rgb_array"``),
    ``num_threads`` and ``max_episode_steps``. An unknown keyword raises
    ``quadshield.UnknownSettingError``, a wrong type ``TypeError``, a value out of range
    ``ValueError``, each naming the keyword.

    ## Version History

    - v0: the paper's model and scenario, the exact ECBF shield, the MPC baseline.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(self, scenario: str = "paper", render_mode: str | None = None, **kwargs: Any):
        env_id = f"QuadEnv({scenario})"
        self.core, self._options = make_core(env_id, scenario, 1, "disabled", kwargs)
        self.scenario = scenario
        #: The keyword arguments this env was made with (its settings; the shield included).
        self.env_kwargs = dict(kwargs)
        self.observation_space, self.action_space = _spaces(self.core.obs_dim)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"`render_mode` must be one of {self.metadata['render_modes']} or None, "
                f"got {render_mode!r}"
            )
        self.render_mode = render_mode
        self._trail: list[np.ndarray] = []

    def render(self) -> np.ndarray | None:
        """With `render_mode="rgb_array"`: a (320, 640, 3) uint8 top and side view."""
        if self.render_mode != "rgb_array":
            return None
        return _render(self.core, self.core.states, self._trail)

    @property
    def state(self) -> np.ndarray:
        """The 13-dim state `[r_world, q (scalar first), v_body, ω_body]` (a copy)."""
        return self.core.states[0]

    @property
    def time(self) -> float:
        """Time (s) since the episode began."""
        return float(self.core.episode_steps[0]) * self.core.dt

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        seeds = None if seed is None else as_seeds(seed, 1)
        super().reset(seed=None if seed is None else int(seed))
        options = dict(options or {})
        states = options.pop("state", None)
        if options:
            raise ValueError(f"unknown reset option(s) {sorted(options)}; expected 'state'")
        if seeds is None and not getattr(self, "_seeded", False):
            seeds = np.array([self.np_random.integers(2**63)], dtype=np.uint64)
        self._seeded = True
        x = None if states is None else as_states(states, 1)
        obs = self.core.reset(seeds=seeds, states=x)
        if self.render_mode is not None:
            self._trail = [self.core.states[0, :3]]
        return obs[0], {}

    def step(self, action: Any):
        if not getattr(self, "_seeded", False):
            raise gymnasium.error.ResetNeeded("call reset() before step()")
        a = as_actions(action, (INPUT_DIM,)).reshape(1, INPUT_DIM)
        obs, reward, terminated, truncated, info = self.core.step(a)
        out = {
            k: info[k][0].item() if info[k].ndim == 1 else info[k][0]
            for k in info
            if k != "final_obs"
        }
        if self.render_mode is not None:
            self._trail.append(self.core.states[0, :3])
        return obs[0], float(reward[0]), bool(terminated[0]), bool(truncated[0]), out


class QuadVectorEnv(gymnasium.vector.VectorEnv):
    """N quadrotors in one Rust batch. ``gymnasium.make_vec(id, num_envs=N, **kwargs)``.

    The same task, spaces, reward and episode end as :class:`QuadEnv` (whose docstring is the
    spec), batched: actions (N, 4), observations (N, 22 + 4K), ``info`` columns of shape (N,) with
    Gymnasium's ``_key`` masks, the raw states as ``states`` (N, 13). ``reset(seed=s)`` seeds
    vehicle i with s + i (or takes a list of N seeds); ``options={"state": x}`` takes (13,) or
    (N, 13); with DISABLED autoreset ``options={"reset_mask": mask}`` resets some vehicles.

    ``autoreset_mode``: Gymnasium's ``AutoresetMode`` (NEXT_STEP by default, SAME_STEP, DISABLED),
    declared in ``metadata["autoreset_mode"]``. ``num_threads``: None uses rayon's global pool;
    results do not depend on it. One vehicle's end never affects the others.
    """

    metadata = {
        "render_modes": ["rgb_array"],
        "render_fps": 20,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 1,
        scenario: str = "paper",
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
        **kwargs: Any,
    ):
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            raise ValueError(
                f"`autoreset_mode` must be an AutoresetMode, got {autoreset_mode!r}"
            ) from None
        env_id = f"QuadVectorEnv({scenario})"
        self.core, self._options = make_core(
            env_id, scenario, num_envs, _AUTORESET_NAMES[mode], kwargs
        )
        self.scenario = scenario
        #: The keyword arguments this env was made with (its settings; the shield included).
        self.env_kwargs = dict(kwargs)
        self.num_envs = int(num_envs)
        self.metadata = dict(self.metadata, autoreset_mode=mode)
        self.autoreset_mode = mode
        self._disabled = mode == AutoresetMode.DISABLED
        self.single_observation_space, self.single_action_space = _spaces(self.core.obs_dim)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"`render_mode` must be one of {self.metadata['render_modes']}")
        self.render_mode = render_mode
        self._seeded = False
        self._done = np.zeros(self.num_envs, dtype=bool)
        self._all_true = np.ones(self.num_envs, dtype=bool)
        self._all_true.flags.writeable = False
        self._masks: dict[str, np.ndarray] | None = None

    @property
    def states(self) -> np.ndarray:
        """The states, shape (N, 13) (a copy)."""
        return self.core.states

    @property
    def times(self) -> np.ndarray:
        """Time (s) since each vehicle's episode began, shape (N,)."""
        return self.core.episode_steps * self.core.dt

    def __setstate__(self, state: dict[str, Any]) -> None:
        # Pickling and copying keep every attribute (the batch through its snapshot); NumPy
        # brings arrays back writeable, so the all-True mask shared by every info is made
        # read-only again.
        self.__dict__.update(state)
        self._all_true.flags.writeable = False

    def render(self) -> np.ndarray | None:  # type: ignore[override]  # one image, not a tuple
        """With `render_mode="rgb_array"`: one (320, 640, 3) uint8 image of all vehicles (the
        obstacles drawn are vehicle 0's)."""
        if self.render_mode != "rgb_array":
            return None
        return _render(self.core, self.core.states, None)

    def reset(self, *, seed: Any = None, options: dict[str, Any] | None = None):
        given = None if seed is None else as_seeds(seed, self.num_envs)
        single = isinstance(seed, (int, np.integer)) and not isinstance(seed, bool)
        super().reset(seed=int(seed) if single else None)
        options = dict(options or {})
        states = options.pop("state", None)
        mask = options.pop("reset_mask", None)
        if options:
            raise ValueError(
                f"unknown reset option(s) {sorted(options)}; expected 'state', 'reset_mask'"
            )
        if given is not None:
            seeds = given
        elif not self._seeded:
            seeds = self.np_random.integers(2**63, size=self.num_envs).astype(np.uint64)
        else:
            seeds = None
        self._seeded = True
        if mask is not None:
            mask = np.asarray(mask)
            if mask.dtype != np.bool_:
                raise TypeError(f"`reset_mask` must be a bool array, got dtype {mask.dtype}")
            if mask.shape != (self.num_envs,):
                raise ValueError(
                    f"`reset_mask` must have shape ({self.num_envs},), got {mask.shape}"
                )
            mask = np.ascontiguousarray(mask)
        x = None if states is None else as_states(states, self.num_envs)
        obs = self.core.reset(seeds=seeds, states=x, mask=mask)
        if mask is None:
            self._done[:] = False
        else:
            self._done[mask] = False
        return obs, {}

    def step(self, actions: Any):
        if not self._seeded:
            raise gymnasium.error.ResetNeeded("call reset() before step()")
        a = as_actions(actions, (self.num_envs, INPUT_DIM))
        if self._disabled and np.count_nonzero(self._done):
            raise RuntimeError(
                "vehicles "
                f"{np.flatnonzero(self._done).tolist()} ended their episodes: with "
                "AutoresetMode.DISABLED call reset(options={'reset_mask': ...}) first"
            )
        obs, reward, terminated, truncated, raw = self.core.step(a)
        if self._disabled:
            self._done = terminated | truncated
        final = raw.pop("final_obs", None)
        has = raw.pop("has_final", None)
        infos: dict[str, Any] = dict(raw)
        # Every vehicle reports every key (the same keys every step), so every mask is one
        # read-only all-True array.
        if self._masks is None:
            self._masks = {f"_{k}": self._all_true for k in raw}
        reset_now = raw["was_reset"]
        if np.count_nonzero(reset_now):
            # As in Gymnasium's NEXT_STEP, a vehicle reset in this step reports its (empty)
            # reset info: its top-level masks are False.
            live = ~reset_now
            infos.update({k: live for k in self._masks})
        else:
            infos.update(self._masks)
        if final is not None:
            # As in Gymnasium, a vehicle reset in this step reports its (empty) reset info at
            # the top level: its values are under `final_info`, and its top-level masks are False.
            assert has is not None  # present exactly when final_obs is
            live = ~has
            for key in list(infos):
                if key.startswith("_"):
                    infos[key] = live
            final_obs = np.full(self.num_envs, None, dtype=object)
            for i in np.flatnonzero(has):
                final_obs[i] = final[i]
            infos["final_obs"] = final_obs
            infos["_final_obs"] = has
            infos["final_info"] = {
                k: v for k, v in infos.items() if not k.startswith("_") and k != "final_obs"
            }
            for k in list(infos["final_info"]):
                infos["final_info"][f"_{k}"] = has.copy()
            infos["_final_info"] = has.copy()
        return obs, reward, terminated, truncated, infos
