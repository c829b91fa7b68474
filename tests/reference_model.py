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
"""

from __future__ import annotations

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
    x = np.asarray(x, dtype=float)
    k1 = derivative(x, u, p, variant)
    k2 = derivative(x + 0.5 * h * k1, u, p, variant)
    k3 = derivative(x + 0.5 * h * k2, u, p, variant)
    k4 = derivative(x + h * k3, u, p, variant)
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
