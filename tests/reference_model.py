"""An independent plain-NumPy reference of the quadrotor model (docs/model.md).

Written from the equations, not from the Rust code: every product is formed literally with the
4×4 quaternion matrices of the paper, so that an error in the engine's closed forms shows up.

State `x = [r (world N), q (scalar first, body→world), v (body B), ω (body B)]`, input `u` (4).

    ṙ = Q(q) v                      Q(q) = lower-right 3×3 block of R(q)ᵀ L(q)
    q̇ = ½ L(q) H ω                  H = [0; I3]
    v̇ = Q(q)ᵀ [0, 0, −g] + (1/m) [0, 0, kT Σu] − ω × v
    ω̇ = J⁻¹ (τ − ω × J ω)           τ = [[0, ℓkT, 0, −ℓkT], [−ℓkT, 0, ℓkT, 0], [km, −km, km, −km]] u

`variant` selects deliberately wrong models, used to show that the conservation tests can fail:
"gyro_sign" flips the sign of the gyroscopic term, "quat_right" uses R(q) instead of L(q) in the
quaternion kinematics (the world-frame rate convention), "j_not_inverted" multiplies by J where
J⁻¹ belongs.

The plant's effects (docs/disturbance.md), from their equations too, below the model: rotor drag
against the air and an external acceleration (`Forcing`, `derivative_forced`), first-order motors
solved exactly (`motor_state`, `motor_mean`, `step_forced`), the delay line (`DelayLine`), the
Ornstein–Uhlenbeck gusts (`gust_step`) and the attitude part of the observation noise
(`attitude_error`). Their wrong `variant`s are listed at `FORCED_VARIANTS` and `gust_step`.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Params:
    """The paper's vehicle (SI units)."""

    mass: float = 0.5
    arm_length: float = 0.175
    k_thrust: float = 1.0
    k_moment: float = 0.0245
    inertia: tuple[float, float, float] = (0.0023, 0.0023, 0.004)
    gravity: float = 9.81

    @classmethod
    def from_dict(cls, d: dict | None) -> Params:
        d = dict(d or {})
        kwargs = {
            k: d[k] for k in ("mass", "arm_length", "k_thrust", "k_moment", "gravity") if k in d
        }
        if "inertia" in d:
            kwargs["inertia"] = tuple(float(j) for j in d["inertia"])
        return cls(**kwargs)

    @property
    def J(self) -> np.ndarray:
        return np.diag(np.asarray(self.inertia, dtype=float))

    @property
    def M(self) -> np.ndarray:
        """The 3×4 torque map τ = M u."""
        lk = self.arm_length * self.k_thrust
        km = self.k_moment
        return np.array(
            [
                [0.0, lk, 0.0, -lk],
                [-lk, 0.0, lk, 0.0],
                [km, -km, km, -km],
            ]
        )


H = np.vstack([np.zeros((1, 3)), np.eye(3)])  # 4×3


def skew(a: np.ndarray) -> np.ndarray:
    """[a]×: skew(a) @ b == a × b."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def L(q: np.ndarray) -> np.ndarray:
    """Left-multiplication matrix: L(q) p = q ⊗ p."""
    s, v = q[0], q[1:]
    out = np.empty((4, 4))
    out[0, 0] = s
    out[0, 1:] = -v
    out[1:, 0] = v
    out[1:, 1:] = s * np.eye(3) + skew(v)
    return out


def R(q: np.ndarray) -> np.ndarray:
    """Right-multiplication matrix: R(q) p = p ⊗ q."""
    s, v = q[0], q[1:]
    out = np.empty((4, 4))
    out[0, 0] = s
    out[0, 1:] = -v
    out[1:, 0] = v
    out[1:, 1:] = s * np.eye(3) - skew(v)
    return out


def rotation(q: np.ndarray) -> np.ndarray:
    """Q(q), body→world: the lower-right 3×3 block of R(q)ᵀ L(q)."""
    return (R(q).T @ L(q))[1:, 1:]


def derivative(x: np.ndarray, u: np.ndarray, p: Params = Params(), variant: str = "") -> np.ndarray:
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)
    q, v, w = x[3:7], x[7:10], x[10:13]
    Q = rotation(q)
    r_dot = Q @ v
    quat_mat = R(q) if variant == "quat_right" else L(q)
    q_dot = 0.5 * quat_mat @ H @ w
    thrust = np.array([0.0, 0.0, p.k_thrust * np.sum(u)])
    v_dot = Q.T @ np.array([0.0, 0.0, -p.gravity]) + thrust / p.mass - np.cross(w, v)
    J = p.J
    tau = p.M @ u
    gyro = np.cross(w, J @ w)
    if variant == "gyro_sign":
        gyro = -gyro
    if variant == "j_not_inverted":
        w_dot = J @ (tau - gyro)
    else:
        w_dot = np.linalg.solve(J, tau - gyro)
    return np.concatenate([r_dot, q_dot, v_dot, w_dot])


def rk4(
    x: np.ndarray, u: np.ndarray, h: float, p: Params = Params(), variant: str = ""
) -> np.ndarray:
    """One classical RK4 step of length h with u held, then the quaternion renormalised."""
    return rk4_field(lambda y: derivative(y, u, p, variant), x, h)


def rk4_field(field: Callable[[np.ndarray], np.ndarray], x: np.ndarray, h: float) -> np.ndarray:
    """One classical RK4 step of length h of ẋ = field(x), then the quaternion renormalised."""
    x = np.asarray(x, dtype=float)
    k1 = field(x)
    k2 = field(x + 0.5 * h * k1)
    k3 = field(x + 0.5 * h * k2)
    k4 = field(x + h * k3)
    y = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    y[3:7] /= np.linalg.norm(y[3:7])
    return y


def step(
    x: np.ndarray,
    u: np.ndarray,
    dt: float = 0.05,
    substeps: int = 1,
    p: Params = Params(),
    variant: str = "",
) -> np.ndarray:
    """One control period under zero-order hold: `substeps` RK4 steps of dt / substeps."""
    h = dt / substeps
    y = np.asarray(x, dtype=float).copy()
    for _ in range(substeps):
        y = rk4(y, u, h, p, variant)
    return y


def angular_momentum_world(x: np.ndarray, p: Params = Params()) -> np.ndarray:
    """Q J ω, the angular momentum about the centre of mass in the world frame."""
    return rotation(x[3:7]) @ (p.J @ x[10:13])


def kinetic_energy(x: np.ndarray, p: Params = Params()) -> float:
    v, w = x[7:10], x[10:13]
    return 0.5 * p.mass * float(v @ v) + 0.5 * float(w @ (p.J @ w))


def random_unit_quaternion(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def random_state(
    rng: np.random.Generator, vel_scale: float = 2.0, rate_scale: float = 3.0
) -> np.ndarray:
    x = np.empty(13)
    x[0:3] = rng.uniform(-3.0, 3.0, size=3)
    x[3:7] = random_unit_quaternion(rng)
    x[7:10] = rng.uniform(-vel_scale, vel_scale, size=3)
    x[10:13] = rng.uniform(-rate_scale, rate_scale, size=3)
    return x


def hover_input(p: Params = Params()) -> float:
    """u_i = mg / (4 kT): the input of each motor that holds a level vehicle at rest."""
    return p.mass * p.gravity / (4.0 * p.k_thrust)


# -- the plant's effects (docs/disturbance.md) ---------------------------------------------------


@dataclass(frozen=True)
class Forcing:
    """What acts on the vehicle over one control period besides gravity and its motors, and how its
    motors respond (held over the period).

    drag: D (1/s), one coefficient per body axis; air: the air velocity w_air (m/s) in N; accel: an
    external acceleration (m/s²) in N; motor_time_constant: τ (s) of the first-order motors (0: they
    follow the command at once); thrust_gain: each motor's thrust per unit of its state.
    """

    drag: tuple[float, float, float] = (0.0, 0.0, 0.0)
    air: tuple[float, float, float] = (0.0, 0.0, 0.0)
    accel: tuple[float, float, float] = (0.0, 0.0, 0.0)
    motor_time_constant: float = 0.0
    thrust_gain: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)


#: The deliberately wrong plant models, each paired with what it gets wrong:
FORCED_VARIANTS = {
    "drag_sign": "the drag pushes along the relative velocity, +D (v − Qᵀ w_air)",
    "air_body": "the air velocity taken as given in B, −D (v − w_air)",
    "drag_world": "the drag coefficients applied along the world axes, −Qᵀ D (Q v − w_air)",
    "accel_body": "the external acceleration taken as given in B",
    "instant_motors": "the motors follow the command at once (τ ignored)",
    "motor_held": "each sub-step flies the motor state at its start, not its mean over it",
    "motor_period_mean": "every sub-step flies the motor's mean over the whole period",
    "gain_thrust_only": "the thrust gain scales the thrust but not the motor's yaw moment",
}


def motor_state(m0: np.ndarray, u: np.ndarray, tau: float, t: float) -> np.ndarray:
    """The exact solution of ṁ = (u − m)/τ from m(0) = m0 with u held: m(t) = u + (m0 − u) e^{−t/τ}
    (τ = 0: m(t) = u for t > 0)."""
    m0, u = np.asarray(m0, dtype=float), np.asarray(u, dtype=float)
    if tau == 0.0:
        return u.copy() if t > 0.0 else m0.copy()
    return u + (m0 - u) * np.exp(-t / tau)


def motor_mean(m0: np.ndarray, u: np.ndarray, tau: float, h: float) -> np.ndarray:
    """The mean of `motor_state` over [0, h]: (1/h) ∫₀ʰ m(t) dt = u + (m0 − u) (τ/h) (1 − e^{−h/τ})."""
    m0, u = np.asarray(m0, dtype=float), np.asarray(u, dtype=float)
    if tau == 0.0:
        return u.copy()
    return u - (m0 - u) * (tau / h) * np.expm1(-h / tau)


def derivative_forced(
    x: np.ndarray, m: np.ndarray, p: Params, f: Forcing, variant: str = ""
) -> np.ndarray:
    """ẋ of the plant with the motors in state m (4, held): the model's vector field with each
    motor's input γ_i m_i (its thrust kT γ_i m_i and its moment ±km γ_i m_i, γ the thrust gain),
    plus in B the external acceleration and the drag against the air:

        v̇ += Q(q)ᵀ a_ext − D (v − Q(q)ᵀ w_air)          D = diag(drag); a_ext, w_air in N
    """
    x = np.asarray(x, dtype=float)
    m = np.asarray(m, dtype=float)
    gm = np.asarray(f.thrust_gain, dtype=float) * m
    xdot = derivative(x, gm, p)
    if variant == "gain_thrust_only":
        # The yaw moment of the motors' own states: τ_z = km (m1 − m2 + m3 − m4); J is diagonal.
        xdot[12] += p.k_moment * float(np.array([1.0, -1.0, 1.0, -1.0]) @ (m - gm)) / p.inertia[2]
    Q = rotation(x[3:7])
    v = x[7:10]
    D = np.diag(np.asarray(f.drag, dtype=float))
    w_air = np.asarray(f.air, dtype=float)
    a_ext = np.asarray(f.accel, dtype=float)
    if variant == "drag_sign":
        drag = +D @ (v - Q.T @ w_air)
    elif variant == "air_body":
        drag = -D @ (v - w_air)
    elif variant == "drag_world":
        drag = -Q.T @ D @ (Q @ v - w_air)
    else:
        drag = -D @ (v - Q.T @ w_air)
    accel = a_ext if variant == "accel_body" else Q.T @ a_ext
    xdot[7:10] += accel + drag
    return xdot


def step_forced(
    x: np.ndarray,
    motors: np.ndarray,
    u: np.ndarray,
    f: Forcing = Forcing(),
    dt: float = 0.05,
    substeps: int = 1,
    p: Params = Params(),
    variant: str = "",
) -> tuple[np.ndarray, np.ndarray]:
    """One control period of the plant: the command u (4) held over dt, the motors starting in
    state `motors` (4). Each RK4 sub-step [t_j, t_j + δ] (δ = dt / substeps) flies the motors'
    exact mean over it, their state at t_j taken from the exact solution over the whole period.
    Returns (state after dt, the motors' state after dt)."""
    tau = 0.0 if variant == "instant_motors" else f.motor_time_constant
    h = dt / substeps
    y = np.asarray(x, dtype=float).copy()
    for j in range(substeps):
        m_start = motor_state(motors, u, tau, j * h)
        if variant == "motor_held":
            m = m_start
        elif variant == "motor_period_mean":
            m = motor_mean(motors, u, tau, dt)
        else:
            m = motor_mean(m_start, u, tau, h)
        y = rk4_field(lambda z, m=m: derivative_forced(z, m, p, f, variant), y, h)
    return y, motor_state(motors, u, tau, dt)


class DelayLine:
    """The motors receive the input sent `delay` control steps before; before the first, the
    nominal vehicle's hover input (`hover`, input units)."""

    def __init__(self, delay: int, hover: float):
        self.delay = delay
        self.queue: deque[np.ndarray] = deque(np.full(4, hover) for _ in range(delay))

    def send(self, u: np.ndarray) -> np.ndarray:
        """Sends u (4); returns the input that reaches the motors this step."""
        self.queue.append(np.asarray(u, dtype=float).copy())
        return self.queue.popleft()


def gust_step(
    g: np.ndarray, n: np.ndarray, dt: float, gust_time: float, gust_std: float, variant: str = ""
) -> np.ndarray:
    """One control period dt of the Ornstein–Uhlenbeck gusts g (any shape, one entry per world axis),
    exact discretisation with standard normal n of g's shape:

        g⁺ = a g + s √(1 − a²) n,     a = e^{−dt/T},  s = gust_std,  T = gust_time

    so that g keeps the stationary law N(0, s²) and the correlation e^{−|t|/T}. Wrong variants:
    "euler" (a = 1 − dt/T, noise s √(2 dt/T)), "no_scale" (noise s n: the variance grows to
    s²/(1 − a²)), "twice" (advanced twice per period)."""
    g, n = np.asarray(g, dtype=float), np.asarray(n, dtype=float)
    if variant == "euler":
        return (1.0 - dt / gust_time) * g + gust_std * np.sqrt(2.0 * dt / gust_time) * n
    if variant == "twice":
        # Two exact periods in a row are, in law, one exact step of 2 dt.
        return gust_step(g, n, 2.0 * dt, gust_time, gust_std)
    a = np.exp(-dt / gust_time)
    if variant == "no_scale":
        return a * g + gust_std * n
    return a * g + gust_std * np.sqrt(1.0 - a * a) * n


def attitude_error(Q_true: np.ndarray, Q_obs: np.ndarray) -> np.ndarray:
    """The rotation θ (rad, 3) about the body axes that turns the true attitude into the observed
    one, Q_obs = Q_true exp([θ]×): the rotation vector of Q_trueᵀ Q_obs (both body→world)."""
    E = np.asarray(Q_true, dtype=float).T @ np.asarray(Q_obs, dtype=float)
    axis_sin = 0.5 * np.array([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]])
    s = np.linalg.norm(axis_sin)
    if s == 0.0:
        return np.zeros(3)
    return np.arctan2(s, 0.5 * (np.trace(E) - 1.0)) * axis_sin / s
