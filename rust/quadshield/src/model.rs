//! Rigid-body quadrotor dynamics of DESIGN.md §1: the vector field, its control-affine split and
//! the RK4 integrator used for one control period.
//!
//! State layout `x ∈ R^13` (see [`State`]):
//! `[r (0..3, world N), q (3..7, unit quaternion scalar first, body→world), v (7..10, body B),
//!  ω (10..13, body B)]`. Input `u ∈ R^4`: one input per motor (thrust kT·u_i).

use nalgebra::{Matrix3, Vector3};

use crate::params::QuadParams;

/// Dimension of the state.
pub const STATE_DIM: usize = 13;
/// Dimension of the input.
pub const INPUT_DIM: usize = 4;

/// The 13-dim state `[r_world(3), q(4, scalar first, body→world), v_body(3), ω_body(3)]`.
pub type State = [f64; STATE_DIM];
/// One input per motor.
pub type Input = [f64; INPUT_DIM];

/// Indices of the state blocks.
pub mod idx {
    pub const POS: usize = 0;
    pub const QUAT: usize = 3;
    pub const VEL: usize = 7;
    pub const RATE: usize = 10;
}

/// A level vehicle at rest at `pos_world`.
pub fn state_at_rest(pos_world: [f64; 3]) -> State {
    let mut x = [0.0; STATE_DIM];
    x[..3].copy_from_slice(&pos_world);
    x[idx::QUAT] = 1.0;
    x
}

#[inline]
pub fn position(x: &State) -> Vector3<f64> {
    Vector3::new(x[0], x[1], x[2])
}
#[inline]
pub fn vel_body(x: &State) -> Vector3<f64> {
    Vector3::new(x[7], x[8], x[9])
}
#[inline]
pub fn rate_body(x: &State) -> Vector3<f64> {
    Vector3::new(x[10], x[11], x[12])
}

/// Rotation matrix `Q(q) = R(q)ᵀ L(q)` (lower-right block), body→world, as in the paper:
/// `Q = (s² − vᵀv) I + 2 v vᵀ + 2 s [v]×`. For a unit quaternion this is the usual rotation matrix.
#[inline]
pub fn rotation(x: &State) -> Matrix3<f64> {
    let (s, a, b, c) = (x[3], x[4], x[5], x[6]);
    let d = s * s - (a * a + b * b + c * c);
    Matrix3::new(
        d + 2.0 * a * a,
        2.0 * (a * b - s * c),
        2.0 * (a * c + s * b),
        2.0 * (a * b + s * c),
        d + 2.0 * b * b,
        2.0 * (b * c - s * a),
        2.0 * (a * c - s * b),
        2.0 * (b * c + s * a),
        d + 2.0 * c * c,
    )
}

/// Body torque `τ = M u` (N·m) of the motor inputs.
#[inline]
pub fn torque(p: &QuadParams, u: &Input) -> Vector3<f64> {
    let lk = p.arm_length * p.k_thrust;
    Vector3::new(
        lk * (u[1] - u[3]),
        lk * (u[2] - u[0]),
        p.k_moment * (u[0] - u[1] + u[2] - u[3]),
    )
}

/// Time derivative `ẋ = f(x) + g(x) u` of the full model.
#[inline]
pub fn derivative(p: &QuadParams, x: &State, u: &Input) -> State {
    let rot = rotation(x);
    let v = vel_body(x);
    let w = rate_body(x);
    let (s, qa, qb, qc) = (x[3], x[4], x[5], x[6]);
    let r_dot = rot * v;
    // q̇ = ½ L(q) H ω = ½ [−q_vᵀ ω ; s ω + q_v × ω]
    let qv = Vector3::new(qa, qb, qc);
    let qv_dot = 0.5 * (s * w + qv.cross(&w));
    let s_dot = -0.5 * qv.dot(&w);
    let thrust = p.k_thrust * (u[0] + u[1] + u[2] + u[3]) / p.mass;
    let g_body = rot.transpose() * Vector3::new(0.0, 0.0, -p.gravity);
    let v_dot = g_body + Vector3::new(0.0, 0.0, thrust) - w.cross(&v);
    let j = Vector3::new(p.inertia[0], p.inertia[1], p.inertia[2]);
    let jw = j.component_mul(&w);
    let tau = torque(p, u);
    let w_dot = (tau - w.cross(&jw)).component_div(&j);
    [
        r_dot[0], r_dot[1], r_dot[2], s_dot, qv_dot[0], qv_dot[1], qv_dot[2], v_dot[0], v_dot[1],
        v_dot[2], w_dot[0], w_dot[1], w_dot[2],
    ]
}

/// The control-affine split: `f(x)` (drift, 13) and `g(x)` (13×4, row-major `g[row][motor]`).
/// Only the rows of v_z and ω depend on u, and `g` is constant in x for this model.
pub fn control_affine(p: &QuadParams, x: &State) -> (State, [[f64; INPUT_DIM]; STATE_DIM]) {
    let f = derivative(p, x, &[0.0; INPUT_DIM]);
    let mut g = [[0.0; INPUT_DIM]; STATE_DIM];
    for (k, gk) in (0..INPUT_DIM).map(|k| {
        let mut e = [0.0; INPUT_DIM];
        e[k] = 1.0;
        (k, input_column(p, &e))
    }) {
        for row in 0..STATE_DIM {
            g[row][k] = gk[row];
        }
    }
    (f, g)
}

/// `g(x) e` for an input direction `e` (exact: the model is affine in u).
fn input_column(p: &QuadParams, e: &Input) -> State {
    let mut col = [0.0; STATE_DIM];
    col[idx::VEL + 2] = p.k_thrust * (e[0] + e[1] + e[2] + e[3]) / p.mass;
    let tau = torque(p, e);
    for a in 0..3 {
        col[idx::RATE + a] = tau[a] / p.inertia[a];
    }
    col
}

#[inline]
fn axpy(x: &State, k: &State, h: f64) -> State {
    let mut out = *x;
    for i in 0..STATE_DIM {
        out[i] += h * k[i];
    }
    out
}

/// Divides the quaternion by its norm (no-op for a zero or non-finite norm; those are caught as
/// divergence by the caller).
#[inline]
pub fn normalize_quaternion(x: &mut State) {
    let n = (x[3] * x[3] + x[4] * x[4] + x[5] * x[5] + x[6] * x[6]).sqrt();
    if n > 0.0 && n.is_finite() {
        for v in &mut x[3..7] {
            *v /= n;
        }
    }
}

/// One classical RK4 step of length `h` with `u` held, then the quaternion renormalised.
#[inline]
pub fn rk4_step(p: &QuadParams, x: &State, u: &Input, h: f64) -> State {
    let k1 = derivative(p, x, u);
    let k2 = derivative(p, &axpy(x, &k1, 0.5 * h), u);
    let k3 = derivative(p, &axpy(x, &k2, 0.5 * h), u);
    let k4 = derivative(p, &axpy(x, &k3, h), u);
    let mut out = *x;
    for i in 0..STATE_DIM {
        out[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    normalize_quaternion(&mut out);
    out
}

/// Advances one control period `dt` under zero-order hold, split into `substeps` RK4 steps.
#[inline]
pub fn step(p: &QuadParams, x: &State, u: &Input, dt: f64, substeps: usize) -> State {
    let h = dt / substeps as f64;
    let mut out = *x;
    for _ in 0..substeps {
        out = rk4_step(p, &out, u, h);
    }
    out
}

/// True when every entry is finite.
#[inline]
pub fn is_finite(x: &State) -> bool {
    x.iter().all(|v| v.is_finite())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hover_is_an_equilibrium() {
        let p = QuadParams::default();
        let x = state_at_rest([0.3, -0.2, 2.0]);
        let u = [p.hover_input(); 4];
        let d = derivative(&p, &x, &u);
        assert!(d.iter().all(|v| v.abs() < 1e-12), "{d:?}");
        let y = step(&p, &x, &u, 0.05, 1);
        for i in 0..STATE_DIM {
            assert!((y[i] - x[i]).abs() < 1e-12);
        }
    }

    #[test]
    fn control_affine_split_reproduces_derivative() {
        let p = QuadParams::default();
        let mut x = state_at_rest([0.0, 0.0, 1.0]);
        x[3..7].copy_from_slice(&[0.9, 0.1, -0.3, 0.2]);
        normalize_quaternion(&mut x);
        x[7..13].copy_from_slice(&[0.4, -0.2, 0.1, 1.0, -2.0, 0.5]);
        let u = [1.0, 1.5, 2.0, 0.7];
        let (f, g) = control_affine(&p, &x);
        let d = derivative(&p, &x, &u);
        for i in 0..STATE_DIM {
            let gu: f64 = (0..4).map(|k| g[i][k] * u[k]).sum();
            assert!((f[i] + gu - d[i]).abs() < 1e-12);
        }
    }

    #[test]
    fn rotation_is_orthonormal_for_unit_quaternion() {
        let mut x = state_at_rest([0.0; 3]);
        x[3..7].copy_from_slice(&[0.5, 0.5, -0.5, 0.5]);
        let r = rotation(&x);
        let e = r.transpose() * r - Matrix3::identity();
        assert!(e.norm() < 1e-12);
        assert!((r.determinant() - 1.0).abs() < 1e-12);
    }
}
