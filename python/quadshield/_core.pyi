"""Typed surface of the compiled engine bindings (`quadshield._core`).

Hand-written, but for the settings dicts, which `scripts/gen_settings.py` writes from the engine's
declarations; `scripts/lint.sh` checks the whole against the compiled module (stubtest).
"""

from collections.abc import Mapping, Sequence
from typing import Any, Literal, TypedDict, final

import numpy as np
import numpy.typing as npt
from typing_extensions import Self

__all__ = [
    "INPUT_DIM",
    "MPC_SETTING_KEYS",
    "PARAM_KEYS",
    "MANOEUVRE_NAMES",
    "RENAMED_SETTINGS",
    "SETTING_KEYS",
    "SHIELD_INFO_KEYS",
    "SHIELD_SETTING_KEYS",
    "STATE_DIM",
    "STATUS_NAMES",
    "Batch",
    "Mpc",
    "Shield",
    "UnknownSettingError",
    "__version__",
    "control_affine",
    "derivative",
    "resolve_params",
    "resolve_settings",
    "settings_defaults",
    "settings_presets",
    "settings_schema",
    "settings_type_name",
    "shield_defaults",
    "step",
    "step_forced",
]

STATE_DIM: int
__version__: str
INPUT_DIM: int
#: Every environment setting keyword (the vehicle's parameters included).
SETTING_KEYS: list[str]
#: The vehicle's parameters.
PARAM_KEYS: list[str]
#: Keywords that are no longer there, each with what replaced them.
RENAMED_SETTINGS: list[tuple[str, str]]
#: The shield settings' keys.
SHIELD_SETTING_KEYS: list[str]
#: The MPC settings' keys.
MPC_SETTING_KEYS: list[str]
#: The info columns a shield adds (one entry per vehicle each; `docs/shield.md`).
SHIELD_INFO_KEYS: list[str]
#: `{code: name}` of the `shield_status` column.
STATUS_NAMES: dict[int, str]
#: `{code: name}` of the backup manoeuvres (the `shield_manoeuvre` column; -1: none).
MANOEUVRE_NAMES: dict[int, str]

class UnknownSettingError(TypeError, ValueError):
    """A key the settings do not have: a TypeError, and a ValueError as raised before."""

# BEGIN GENERATED: settings dicts (python scripts/gen_settings.py)
#: A sphere: `((x, y, z), radius)` or `{'center': (x, y, z), 'radius': r}`.
_Sphere = tuple[Sequence[float], float] | Mapping[str, Any]

class _ParamsDict(TypedDict, total=False):
    """The keys of a `params` settings dict (all optional)."""

    mass: float
    """Mass m (kg)."""
    arm_length: float
    """Arm length ℓ from the centre of mass to a motor (m)."""
    k_thrust: float
    """Thrust coefficient kT: the thrust of a motor is kT·u_i (N per input unit)."""
    k_moment: float
    """Drag-moment coefficient km: the yaw moment of a motor is ±km·u_i (N·m per input unit)."""
    inertia: Sequence[float]
    """Diagonal of the inertia J in B (kg·m²)."""
    gravity: float
    """Gravitational acceleration g (m/s²), along −z of the world frame N."""
    motor_min: float
    """Lower motor limit u_min (input units; N when kT = 1); 0.2·mg/kT unless given."""
    motor_max: float
    """Upper motor limit u_max; 0.6·mg/kT unless given (with motor_min: follows the mass)."""

class _ReferenceDict(TypedDict, total=False):
    """The keys of a `reference` settings dict (all optional)."""

    center: Sequence[float]
    """Centre (x, y) in N (m)."""
    radius: float
    """Radius R (m)."""
    altitude: float
    """Altitude z (m)."""
    period: float
    """Period T of one revolution (s)."""
    phase: float
    """Phase φ0 at t = 0 (rad)."""

class _SwapDict(TypedDict, total=False):
    """The keys of a `swap` settings dict (all optional)."""

    center: Sequence[float]
    """Centre (x, y) in N (m)."""
    radius: float
    """Radius (m) of the circle of starts."""
    altitude: float
    """Altitude z (m) of the starts and the goals."""
    duration: float
    """Time (s) each reference takes to its opposite point."""
    phase: float
    """Angle (rad) of the first vehicle's start."""

class _GoalsDict(TypedDict, total=False):
    """The keys of a `goals` settings dict (all optional)."""

    low: Sequence[float]
    """Least corner (x, y, z) of the box of goals (m, N)."""
    high: Sequence[float]
    """Greatest corner (x, y, z) of the box of goals (m, N)."""
    speed: float
    """Speed (m/s) of the reference from the start to the goal."""
    separation: float
    """Least distance (m) of a goal to another goal of its airspace and to a sphere's surface."""

class _ObstacleFieldDict(TypedDict, total=False):
    """The keys of a `obstacle_field` settings dict (all optional)."""

    count_min: int
    """Fewest spheres per field."""
    count_max: int
    """Most spheres per field."""
    radius_min: float
    """Smallest sphere radius (m)."""
    radius_max: float
    """Largest sphere radius (m)."""
    jitter: float
    """Largest radial and vertical offset of a centre from the circle (m)."""
    phase_min: float
    """Earliest phase of a centre along the circle (turns)."""
    phase_max: float
    """Latest phase of a centre along the circle (turns)."""
    start_clearance: float
    """Smallest distance (m) from a surface to the start and to the reference's first point."""

class _DisturbanceDict(TypedDict, total=False):
    """The keys of a `disturbance` settings dict (all optional)."""

    wind_speed: float
    """Largest mean wind speed (m/s): each episode draws its speed uniformly in [0, wind_speed], in a uniformly random horizontal direction."""
    gust_std: float
    """Standard deviation (m/s) of the gusts on each world axis: a stationary Ornstein–Uhlenbeck process added to the mean wind."""
    gust_time: float
    """Correlation time (s) of the gusts."""
    drag: float | Sequence[float]
    """Rotor drag coefficients D (1/s) along the body axes: the aerodynamic acceleration is −D (v − Qᵀ w_air) in B. The wind acts through it."""
    motor_time_constant: float
    """Time constant τ (s) of first-order motors: ṁ = (u − m)/τ (0: the motors follow the command at once)."""
    thrust_error: float
    """Thrust coefficient error: each episode scales each motor's thrust by U[1 − e, 1 + e]."""
    thrust_noise: float
    """Thrust noise: each motor's thrust is scaled by 1 + σ·n at every control step (n standard normal)."""
    mass_error: float
    """Mass error: each episode scales the mass by U[1 − e, 1 + e] (the motors stay the nominal vehicle's)."""
    inertia_error: float
    """Inertia error: each episode scales each inertia entry by U[1 − e, 1 + e]."""
    noise_position: float
    """Observation noise (m): standard deviation added to each position coordinate."""
    noise_velocity: float
    """Observation noise (m/s): standard deviation added to each body velocity entry."""
    noise_attitude: float
    """Observation noise (rad): standard deviation of a small rotation about each body axis applied to the attitude."""
    noise_rate: float
    """Observation noise (rad/s): standard deviation added to each body rate."""
    delay: int
    """Control delay (control steps): the motors receive the input sent `delay` steps before (hover before the first)."""

class _EnvDict(TypedDict, total=False):
    """The keys of a `env` settings dict (all optional)."""

    dt: float
    """Control period h (s): inputs are held over it (zero-order hold)."""
    substeps: int
    """RK4 sub-steps per control period."""
    max_steps: int
    """Episode length in control steps, then truncation (1000 = 50 s)."""
    task: Literal["circle", "swap", "goals"]
    """What the vehicles fly: "circle" (the reference circle, from `start_position`), "swap" (the antipodal swap of each airspace, `swap`) or "goals" (a random goal per vehicle and episode, `goals`)."""
    reference: _ReferenceDict
    """The reference circle."""
    swap: _SwapDict
    """The swap's circle of starts, its altitude and its duration (`task="swap"`)."""
    goals: _GoalsDict
    """The box the random goals are drawn in, the reference's speed and the goals' spacing (`task="goals"`)."""
    start_position: Sequence[float]
    """Start position in N (m), level and at rest."""
    start_noise: float
    """Standard deviation (m) of a Gaussian offset of each start coordinate (z kept ≥ ground)."""
    start_spread: Sequence[float]
    """Half extents (m) of a uniform offset of the start along x, y and z (after `start_noise`; z kept ≥ ground): starts spread through a box."""
    obstacles: Literal["random"] | Sequence[_Sphere]
    """The spheres to avoid: a list (`[]` for none) or `"random"` (drawn per episode)."""
    obstacle_field: _ObstacleFieldDict
    """How random fields are drawn; giving it without `obstacles` makes them random."""
    observed_obstacles: int
    """How many nearest obstacles the observation lists."""
    obs_preview: int
    """How many future reference points the observation lists (a preview; 0: none)."""
    obs_preview_interval: float
    """Time (s) between the preview's points: point k is r_ref(t + k · obs_preview_interval) − r."""
    obs_previous_action: bool
    """The observation ends with the previous step's applied action (after the shield, in the action mode's terms)."""
    obs_shield_correction: bool
    """The observation ends with the shield's last correction (applied − own action, in the action mode's terms)."""
    obs_error_integral: float
    """Time constant τ (s) of a leaky integral of the position error that the observation ends with (∫(r − r_ref) dt in the world frame, forgetting as e^(−t/τ), each entry within ±2 m·s; what a policy needs to cancel a steady push, docs/model.md); 0: not listed."""
    obs_neighbours: int
    """How many nearest other vehicles of its airspace the observation lists (their relative positions and velocities and the surface distance; docs/airspace.md)."""
    terminate_on_collision: bool
    """End the episode when the vehicle enters an obstacle (False: fly on, as in Fig. 1)."""
    ground_height: float
    """Height of the ground plane (m); below it the episode ends."""
    arena_half_width: float
    """Half width of the arena (m): |x|, |y| beyond it end the episode."""
    ceiling: float
    """Height of the arena's ceiling (m): above it the episode ends."""
    vehicle_radius: float
    """Radius of the vehicle (m), added to every obstacle (the paper's vehicle is a point)."""
    airspace_size: int
    """Vehicles per shared arena: consecutive vehicles of the batch, this many at a time, fly in one airspace and collide when closer than twice `vehicle_radius` (1: every vehicle alone)."""
    max_body_rate: float
    """Body rate (rad/s) beyond which the vehicle counts as diverged."""
    max_tracking_error: float | None
    """Tracking error (m) beyond which the episode ends as lost (`off_track`; None: never)."""
    tracking_warmup: float
    """Time (s) from an episode's start before `max_tracking_error` applies (the climb from a start off the reference)."""
    disturbance: Literal["none", "realistic"] | _DisturbanceDict
    """The plant's effects (wind, drag, motors, thrust errors, mass and inertia errors, noise, delay): a dict or a preset ("none", "realistic")."""
    privileged: bool
    """The shield, the MPC and the inner loop read the true state and the true parameters (an upper bound) rather than the observed state and the nominal parameters."""
    mass: float
    """Mass m (kg)."""
    arm_length: float
    """Arm length ℓ from the centre of mass to a motor (m)."""
    k_thrust: float
    """Thrust coefficient kT: the thrust of a motor is kT·u_i (N per input unit)."""
    k_moment: float
    """Drag-moment coefficient km: the yaw moment of a motor is ±km·u_i (N·m per input unit)."""
    inertia: Sequence[float]
    """Diagonal of the inertia J in B (kg·m²)."""
    gravity: float
    """Gravitational acceleration g (m/s²), along −z of the world frame N."""
    motor_min: float
    """Lower motor limit u_min (input units; N when kT = 1); 0.2·mg/kT unless given."""
    motor_max: float
    """Upper motor limit u_max; 0.6·mg/kT unless given (with motor_min: follows the mass)."""
    tracking_scale: float
    """Length scale (m) of the tracking term exp(−‖r − r_ref‖ / tracking_scale)."""
    distance_weight: float
    """Weight (per m) of the tracking error itself: a slope toward the reference however far off (0: none)."""
    effort_weight: float
    """Weight of the squared normalised action ‖a‖²/4 (a ∈ [−1, 1]⁴)."""
    crash_penalty: float
    """Subtracted once when an episode terminates (unsafely, or off track)."""
    intervention_weight: float
    """Weight of the shield's correction ‖u − u_nom‖ / (u_max − u_min) (0: not charged)."""
    action_mode: Literal["motors", "ctbr"]
    """What an action is: "motors" (one thrust per motor) or "ctbr" (collective thrust, 0 = hover, and body rates)."""
    ctbr_max_rates: Sequence[float]
    """Body rates (rad/s, roll, pitch, yaw) commanded by a ctbr action of ±1."""
    ctbr_rate_gain: float
    """Gain k (1/s) of the ctbr rate loop τ = J k (ω_c − ω) + ω × Jω; k·dt must be at most 1."""

class _ShieldDict(TypedDict, total=False):
    """The keys of a `shield` settings dict (all optional)."""

    solver: Literal["dense", "clarabel"]
    """The QP solver: "dense" (exact active set, the default) or "clarabel" (comparison)."""
    sphere_gains: Sequence[float]
    """ECBF gains [k1, k2] of the sphere barriers: the paper's k1, critically damped."""
    sphere_margin: float
    """Margin (m) added to every sphere radius (besides the vehicle radius)."""
    ground: bool
    """Keep above the ground: z ≥ ground_height + ground_margin."""
    plane_gains: Sequence[float]
    """ECBF gains of the ground, ceiling and wall half-spaces."""
    ground_margin: float
    """Margin (m) of the ground."""
    ceiling: bool
    """Keep below the ceiling: z ≤ ceiling − arena_margin."""
    walls: bool
    """Keep inside the walls: |x|, |y| ≤ arena_half_width − arena_margin."""
    arena_margin: float
    """Margin (m) of the ceiling and the walls."""
    vehicles: bool
    """In a shared airspace (`airspace_size` > 1): a pairwise barrier row for each of the `vehicle_rows` most urgent of the 24 nearest other vehicles, each vehicle taking half of each pair's condition."""
    vehicle_margin: float
    """Margin (m) kept between two vehicles' surfaces by the pairwise rows."""
    vehicle_rows: int | None
    """The pairwise rows per vehicle: its most urgent neighbours (of the 24 nearest) that get one. None: 1 behind the airspace-wide verification (which keeps the vehicles apart; more rows jam a crowd), 8 without it (the robust shield, `verify_vehicles=False`: the rows are then all that steers them apart); `docs/airspace_shield.md`."""
    verify_vehicles: bool
    """In a shared airspace on the nominal plant, with `verify`: an input is accepted only if its saving flight meets none of the other vehicles' committed flights, and of two accepted inputs whose flights meet the later vehicle's is refused (the airspace-wide verification, `docs/shield.md`); off: each vehicle is verified against its world alone."""
    tilt_max: float | None
    """Tilt limit θ_max (rad) of the thrust axis from the vertical; None disables it."""
    tilt_gains: Sequence[float]
    """ECBF gains of the tilt limit (the attitude is fast: much higher gains)."""
    rate_max: float | None
    """Roll and pitch rate limit (rad/s) on the predicted rates of the next step; None: off."""
    yaw_rate_max: float | None
    """Yaw rate limit (rad/s) on the predicted rate of the next step; None: off."""
    lookahead_time: float
    """Look-ahead time T (s) of the sphere and wall barriers (length ½gT²); 0: plain barriers."""
    slack_penalty: float
    """Penalty of the slack of the collision rows (spheres, ground) in the relaxed problem."""
    arena_slack_penalty: float
    """Penalty of the slack of the arena rows (ceiling, walls): leaving the arena ends the episode as a contact does, so as high as the collision rows' by default."""
    tilt_slack_penalty: float
    """Penalty of the slack of the tilt row (lower: it gives way before the position rows)."""
    rate_slack_penalty: float
    """Penalty of the slack of the rate rows (lowest: they give way first)."""
    on_infeasible: Literal["relax", "backup"]
    """When the QP is infeasible: "relax" (slack, reported) or "backup" (braking policy)."""
    intervention_tol: float
    """Corrections ‖u − u_nom‖ (input units) at or below this are not interventions."""
    verify: bool
    """Verify every input on the engine's model with the backup manoeuvres (the sound layer)."""
    backup_horizon: float
    """Longest flight (s) of a backup manoeuvre when verifying."""
    backup_brake_rate: float
    """Braking rate k (1/s) of the backup manoeuvres: they ask r̈ = −k (w − w*) horizontally and four times that vertically."""
    backup_tilt_max: float
    """Tilt limit (rad) of the brake and the escape (the hard brake and the dodge take up to 1.2 rad)."""
    escape_distance: float
    """Clearance (m) below which the escape manoeuvre moves away from a constraint."""
    escape_speed: float
    """Speed (m/s) of the escape manoeuvre away from close constraints."""
    blend: int
    """When the verification refuses the QP's input, the inputs 1/2, 1/4, … of the way from the backup's input toward it are tried first (`blend` of them) and the first whose successor is saved flies (status `backup`), so that a vehicle held at a margin makes what progress a verified input allows; 0: the backup's input (measured in crowds, not adopted: `docs/airspace_shield.md`)."""
    escape_search: bool
    """With `verify`, on the nominal plant, `airspace_size` 1: before reporting `unavoidable`, search for an open-loop input sequence that meets no unsafe state and ends in a state a manoeuvre saves (the escape search: once per stretch of unsaved states, at most about 0.1 s of one thread), and fly it (status `backup`) if one is found (`docs/oracle.md`)."""
    estimate_gain: float
    """Robust shield (under disturbance only): weight of each step's prediction error in the disturbance estimate, an acceleration its model adds (0: no estimate)."""
    estimate_max: float
    """Robust shield: largest norm (m/s²) of the disturbance estimate."""
    estimate_vehicle: bool
    """Robust shield: the prediction errors also estimate the vehicle's mass (along the thrust axis) and its inertia (the body rates), within 1/1.5 to 1.5 times the nominal values."""
    mass_interval: bool
    """Robust shield: every input is verified on the lightest and the heaviest vehicle of the mass interval the declared mass and thrust errors leave around the estimate (the lag and the noise aside, the vertical authority of a light vehicle on the nominal motors is what runs out first)."""
    robust_margin: float | None
    """Robust shield: clearance (m) kept from every constraint besides the margins above; None: derived from the declared disturbance."""
    robust_push: float | None
    """Robust shield: an acceleration (m/s²) toward the nearest constraint that the verification's rollouts add over their first `robust_push_time` seconds (what its model cannot predict: the attitude that the motors' thrust noise knocks about); None: derived from the declared disturbance."""
    robust_push_time: float
    """Robust shield: how long (s) the push lasts from the start of each rollout, when the rollout starts at `robust_push_speed` or faster."""
    robust_push_speed: float
    """Robust shield: 0 (the default): the push lasts its whole time from any start; a speed (m/s): the push lasts its whole time from starts at this speed or faster, in proportion to the speed from slower ones, and not at all from rest (less room asked of slow vehicles, so more of them pass obstacles, at a measured cost in contacts: `docs/disturbance.md`)."""
    robust_tilt_max: float | None
    """Robust shield: the most tilt (rad) of a state the QP's input may lead to, else the input is refused and a backup manoeuvre flies (beyond it what the model cannot predict, the torques of the motors' thrust noise, lag and inertia error, grows faster than the margin and the push cover); None: no bound."""
    robust_rate_max: float | None
    """Robust shield: the most body rate (rad/s) of a state the QP's input may lead to, as `robust_tilt_max`; None: no bound."""
    delay_compensation: bool
    """Robust shield: under a control delay, filter the state predicted after the inputs in flight."""
    model_plant: bool
    """Robust shield: its model includes the declared rotor drag (against still air) and motor time constant, and its manoeuvres' attitude loop is slowed for the motors' lag."""
    reverify: bool
    """Robust shield: when the input is refused, check that the remembered manoeuvre still saves the observed state (else look for another, or report it unavoidable)."""

class _MpcDict(TypedDict, total=False):
    """The keys of a `mpc` settings dict (all optional)."""

    mode: Literal["paper", "preview"]
    """"preview" (the reference along the horizon) or "paper" (the current point); the preset."""
    horizon: int
    """Prediction horizon N in control periods."""
    q_diag: float | Sequence[float]
    """Relative state weights (12: position, attitude, body velocity, body rate)."""
    q_scale: float
    """Scale of the state weight: Q = q_scale · diag(q_diag)."""
    r_diag: float | Sequence[float]
    """Input weights (4, per motor): R = diag(r_diag)."""
    terminal: Literal["riccati"] | float
    """Terminal weight: "riccati" (the LQR cost-to-go) or a multiple of Q."""
    max_iter: int
    """Clarabel iteration limit."""
    tolerance: float
    """Clarabel's gap and feasibility tolerance (1e-8 leaves errors up to 4e-5, 1e-10 < 3e-7)."""
    unconstrained_first: bool
    """Try the unconstrained optimum (Riccati, µs) first; it is exact when no limit binds."""
    detour: float | None
    """Clearance (m) of the detour: stage targets closer than this to an obstacle (its radius and the vehicle's grown by it) are moved out to that distance, across the reference's path, on the side of the obstacle's centre away from the target (where the path runs through the centre: away from the path's centre of curvature, else up); None: the targets ignore the obstacles."""
    heading_frame: bool
    """Linearise at the vehicle's heading: positions, velocities and targets turned by its yaw about the world's z, the yaw error to the reference's heading (0) regulated, so that a vehicle turned far in yaw (as corrections in a crowded airspace turn it) is still tracked; false: the hover linearisation at yaw 0 (the paper's)."""

# END GENERATED: settings dicts

def settings_schema(name: str, preset: str | None = None) -> list[dict[str, Any]]:
    """The declared fields of "env", "params", "shield" or "mpc": `key`, `type`, `default` (the
    preset's), `range`, `doc`, and `dict`, `fields` for nested dicts."""

def settings_defaults(name: str, preset: str | None = None) -> dict[str, Any]:
    """The settings `name` of a preset as a dict."""

def settings_type_name(name: str) -> str:
    """The name of the typed dict of the settings `name` in this stub (`_ShieldDict`)."""

def settings_presets() -> dict[str, list[str]]:
    """Every settings name and its presets (the default first)."""

def resolve_settings(
    name: str, settings: Mapping[str, Any] | None = None, preset: str | None = None
) -> dict[str, Any]:
    """A preset with the keys of `settings` applied and checked, every key filled in."""

def shield_defaults(preset: str = "default") -> dict[str, Any]:
    """The shield settings of a preset ("default" or "paper")."""

_SphereTuple = tuple[tuple[float, float, float], float]

@final
class Batch:
    """N vehicles stepped in parallel (rayon, GIL released).

    scenario: "paper" or "obstacle_field" (the preset the settings start from).
    settings: environment settings (see `docs/settings.md`).
    autoreset_mode: "next_step", "same_step" or "disabled".
    shield: None (off) or shield settings ({} for the defaults).
    """

    def __new__(
        cls,
        num_envs: int,
        scenario: str,
        settings: _EnvDict,
        autoreset_mode: str = "next_step",
        num_threads: int | None = None,
        shield: _ShieldDict | None = None,
    ) -> Self: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def obs_dim(self) -> int: ...
    @property
    def dt(self) -> float: ...
    @property
    def max_steps(self) -> int: ...
    @property
    def settings(self) -> dict[str, Any]:
        """Every env setting of the batch, resolved (the preset with the given keys)."""
    @property
    def action_mode(self) -> Literal["motors", "ctbr"]: ...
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

        info always has `cost`, `collision`, `ground_contact`, `out_of_bounds`, `diverged`, `off_track`,
        `tracking_error`, `min_distance`, `was_reset`, `applied_input` (N, 4), `applied_action` (N, 4); with SAME_STEP
        autoreset and an ended episode also `final_obs` (N, obs_dim; zeros in the rows without
        `has_final`) and `has_final`.
        With a shield, info also has the columns of `SHIELD_INFO_KEYS`; with `airspace_size` > 1
        `vehicle_collision` and `min_separation` (m, to the nearest other vehicle's surface).
        """
    def snapshot(self) -> bytes:
        """Everything the batch's future depends on, as bytes (`docs/usage.md`, Snapshots)."""
    @classmethod
    def from_snapshot(cls, snapshot: bytes) -> Self:
        """The batch of `snapshot()`'s bytes, continuing bit for bit; ValueError saying what is
        wrong for a blob of another format version or layout, or a damaged one."""
    def __reduce__(self) -> tuple[Any, tuple[bytes]]: ...
    def __copy__(self) -> Self: ...
    def __deepcopy__(self, memo: Any, /) -> Self: ...
    def obstacles(self, index: int) -> list[_SphereTuple]: ...
    def params(self, index: int) -> dict[str, Any]: ...
    def set_params(self, index: int, params: _ParamsDict) -> None:
        """Vehicle `index`'s own nominal parameters, kept across resets."""
    def reference(
        self, t: float, index: int = 0
    ) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """Vehicle `index`'s reference position and velocity at time `t` (s)."""

def step(
    state: npt.NDArray[np.float64],
    input: npt.NDArray[np.float64],
    dt: float = 0.05,
    substeps: int = 1,
    params: _ParamsDict | None = None,
) -> npt.NDArray[np.float64]: ...
def step_forced(
    state: npt.NDArray[np.float64],
    motors: npt.NDArray[np.float64],
    input: npt.NDArray[np.float64],
    *,
    drag: npt.ArrayLike | None = None,
    air: npt.ArrayLike | None = None,
    accel: npt.ArrayLike | None = None,
    motor_time_constant: float = 0.0,
    thrust_gain: npt.ArrayLike | None = None,
    dt: float = 0.05,
    substeps: int = 1,
    params: _ParamsDict | None = None,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """One control period of the plant (docs/disturbance.md) → (state (13,), motors (4,)).

    `state` (13,) as for `step`; `motors` (4,) the motors' state and `input` (4,) their command,
    held over `dt` (input units). `drag` (3,) D, per body axis (1/s; default 0): the acceleration
    −D (v − Qᵀ air) in B, with `air` (3,) the air velocity in N (m/s; default still air);
    `accel` (3,) an external acceleration in N (m/s²; default 0). Each motor's state follows its
    command as ṁ = (u − m)/τ, τ = `motor_time_constant` (s; 0: at once), solved exactly; over
    each of the `substeps` RK4 sub-steps a motor acts with its exact mean times its
    `thrust_gain` (4,) (default 1). Returns the state and the motors' state after `dt`.
    Non-finite entries, wrong lengths, negative drag or τ are a `ValueError` naming the argument.
    """

def derivative(
    state: npt.NDArray[np.float64],
    input: npt.NDArray[np.float64],
    params: _ParamsDict | None = None,
) -> npt.NDArray[np.float64]: ...
def control_affine(
    state: npt.NDArray[np.float64], params: _ParamsDict | None = None
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
def resolve_params(params: _ParamsDict | None = None) -> dict[str, Any]: ...

@final
class Mpc:
    """Linear MPC on the hover linearisation (Clarabel), batched over a `Batch`'s vehicles.

    It reads the true states, per-vehicle parameters, episode times and the reference from the
    batch. Status codes: 0 Solved, 1 AlmostSolved, 2 MaxIterations, 3 MaxTime, 4 NumericalError,
    5 InsufficientProgress, 6 Infeasible, 7 InvalidState, 8 Other.
    """

    def __new__(cls, settings: _MpcDict | None = None, num_threads: int | None = None) -> Self: ...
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

@final
class Shield:
    """The ECBF shield for given states and actions, outside any environment.

    settings: shield settings (the defaults when None). env: the world and the vehicle
    (`obstacles`, `dt`, `ground_height`, `ceiling`, `arena_half_width`, `vehicle_radius` and the
    vehicle's parameters; the environments' defaults and no obstacles when absent).
    `filter` returns the safe actions and info columns (those of `SHIELD_INFO_KEYS`, and
    `applied_input`).
    """

    def __new__(cls, settings: _ShieldDict | None = None, env: _EnvDict | None = None) -> Self: ...
    def filter(
        self, states: npt.NDArray[np.float64], actions: npt.NDArray[np.float64]
    ) -> tuple[npt.NDArray[np.float64], dict[str, npt.NDArray[Any]]]:
        """states (N, 13), actions (N, 4), both float64 (`quadshield.Shield` converts)."""
    @property
    def settings(self) -> dict[str, Any]: ...
    @property
    def obstacles(self) -> list[_SphereTuple]: ...
