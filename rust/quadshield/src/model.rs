//! Rigid-body quadrotor dynamics: the vector field, its control-affine split and the RK4
//! integrator used for one control period (the equations are in `docs/model.md`).
//!
//! State layout `x ∈ R^13` (see [`State`]):
//! `[r (0..3, world N), q (3..7, unit quaternion scalar first, body→world), v (7..10, body B),
//!  ω (10..13, body B)]`. Input `u ∈ R^4`: one input per motor (thrust kT·u_i).

use nalgebra::{Matrix3, Vector3};

use crate::params::QuadParams;
use crate::simd::multiversion;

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
    /// Position `r` in N (3).
    pub const POS: usize = 0;
    /// Quaternion `q`, scalar first (4).
    pub const QUAT: usize = 3;
    /// Velocity `v` in B (3).
    pub const VEL: usize = 7;
    /// Body rates `ω` in B (3).
    pub const RATE: usize = 10;
}

/// A level vehicle at rest at `pos_world`.
pub fn state_at_rest(pos_world: [f64; 3]) -> State {
    let mut x = [0.0; STATE_DIM];
    x[..3].copy_from_slice(&pos_world);
    x[idx::QUAT] = 1.0;
    x
}

/// Position `r` in N.
#[inline]
pub fn position(x: &State) -> Vector3<f64> {
    Vector3::new(x[0], x[1], x[2])
}
/// Velocity `v` in B.
#[inline]
pub fn vel_body(x: &State) -> Vector3<f64> {
    Vector3::new(x[7], x[8], x[9])
}
/// Body rates `ω` in B.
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

/// Time derivative `ẋ = f(x) + g(x) u` of the full model (`rotation` documents Q).
///
/// One vector field serves every path: this is [`step_lanes`]'s, on a single lane.
#[inline]
pub fn derivative(p: &QuadParams, x: &State, u: &Input) -> State {
    let lanes = LaneCoeffs::new(&[Coeffs::new(p)], &[*u]);
    let x1: Lanes<1> = std::array::from_fn(|i| [x[i]]);
    let d = lanes.derivative::<false>(&x1);
    std::array::from_fn(|i| d[i][0])
}

/// The parameters in the form the vector field uses them (reciprocals precomputed once per step).
#[derive(Clone, Copy)]
struct Coeffs {
    gravity: f64,
    thrust_per_mass: f64,
    arm_thrust: f64,
    k_moment: f64,
    j: [f64; 3],
    inv_j: [f64; 3],
}

impl Coeffs {
    #[inline]
    fn new(p: &QuadParams) -> Self {
        Coeffs {
            gravity: p.gravity,
            thrust_per_mass: p.k_thrust / p.mass,
            arm_thrust: p.arm_length * p.k_thrust,
            k_moment: p.k_moment,
            j: p.inertia,
            inv_j: [1.0 / p.inertia[0], 1.0 / p.inertia[1], 1.0 / p.inertia[2]],
        }
    }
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

/// Divides the quaternion by its norm (no-op for a zero or non-finite norm; those are caught as
/// divergence by the caller).
#[inline]
pub fn normalize_quaternion(x: &mut State) {
    let n = (x[3] * x[3] + x[4] * x[4] + x[5] * x[5] + x[6] * x[6]).sqrt();
    if n > 0.0 && n.is_finite() {
        let inv = 1.0 / n;
        for v in &mut x[3..7] {
            *v *= inv;
        }
    }
}

/// One classical RK4 step of length `h` with `u` held, then the quaternion renormalised.
#[inline]
pub fn rk4_step(p: &QuadParams, x: &State, u: &Input, h: f64) -> State {
    step_lanes_portable([p], [x], &[*u], h, 1)[0]
}

/// Advances one control period `dt` under zero-order hold, split into `substeps` RK4 steps.
#[inline(always)]
pub fn step(p: &QuadParams, x: &State, u: &Input, dt: f64, substeps: usize) -> State {
    step_lanes_portable([p], [x], &[*u], dt, substeps)[0]
}

multiversion! {
    /// Advances `L` vehicles at once, laid out across lanes so that the compiler vectorises it
    /// (structure of arrays). [`step`] is the same code on one lane, so every lane's result is
    /// bit-identical to `step` on that vehicle alone: each lane performs the same IEEE operations
    /// in the same order (see `crate::simd`; the AVX2 build is picked at run time).
    pub fn step_lanes / step_lanes_avx2 [const L: usize] (
        params: [&QuadParams; L],
        xs: [&State; L],
        us: &[Input; L],
        dt: f64,
        substeps: usize,
    ) -> [State; L] => step_lanes_portable
}

#[inline(always)]
fn step_lanes_portable<const L: usize>(
    params: [&QuadParams; L],
    xs: [&State; L],
    us: &[Input; L],
    dt: f64,
    substeps: usize,
) -> [State; L] {
    let c: [Coeffs; L] = std::array::from_fn(|l| Coeffs::new(params[l]));
    let mut x = [[0.0; L]; STATE_DIM];
    for l in 0..L {
        for i in 0..STATE_DIM {
            x[i][l] = xs[l][i];
        }
    }
    let lanes = LaneCoeffs::new(&c, us);
    let h = dt / substeps as f64;
    for _ in 0..substeps {
        x = lanes.rk4::<false>(&x, h);
    }
    std::array::from_fn(|l| std::array::from_fn(|i| x[i][l]))
}

/// [`Coeffs`] and the held input's thrust and torque, one entry per lane; with the forcing of
/// the plant's effects (drag, air velocity, an external acceleration) when stepped forced.
struct LaneCoeffs<const L: usize> {
    gravity: [f64; L],
    thrust: [f64; L],
    torque: [[f64; L]; 3],
    j: [[f64; L]; 3],
    inv_j: [[f64; L]; 3],
    drag: [[f64; L]; 3],
    air: [[f64; L]; 3],
    accel: [[f64; L]; 3],
    angular: [[f64; L]; 3],
}

/// What acts on a vehicle besides its motors and gravity over one control period, and how its
/// motors respond (the plant's effects, `crate::disturbance`; the robust shield's model too).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Forcing {
    /// Drag coefficients (1/s) along the body axes: the aerodynamic acceleration is
    /// `−D (v − Qᵀ w_air)` in B.
    pub drag: [f64; 3],
    /// Air velocity `w_air` in N (m/s), held over the period.
    pub air: [f64; 3],
    /// An external acceleration in N (m/s²), held over the period.
    pub accel: [f64; 3],
    /// An external angular acceleration in B (rad/s²), held over the period.
    pub angular: [f64; 3],
    /// Time constant τ (s) of the first-order motors (0: they follow the command at once).
    pub motor_time_constant: f64,
    /// Each motor's thrust per unit of its state (1 for the model's motors).
    pub thrust_gain: [f64; INPUT_DIM],
}

impl Forcing {
    /// No forcing: the model's own motors, no drag, still air.
    pub const NONE: Forcing = Forcing {
        drag: [0.0; 3],
        air: [0.0; 3],
        accel: [0.0; 3],
        angular: [0.0; 3],
        motor_time_constant: 0.0,
        thrust_gain: [1.0; INPUT_DIM],
    };
}

/// One forced step of one vehicle: `x` with its motors in state `motors` (input units) under
/// the command `u` held over `dt` (see [`step_lanes_forced`]). Returns the state and the motors.
#[inline(always)]
pub fn step_forced(
    p: &QuadParams,
    x: &State,
    motors: &Input,
    u: &Input,
    forcing: &Forcing,
    dt: f64,
    substeps: usize,
) -> (State, Input) {
    let (x, m) = step_lanes_forced_portable([p], [x], [motors], &[*u], [forcing], dt, substeps);
    (x[0], m[0])
}

multiversion! {
    /// [`step_lanes`] with each lane's [`Forcing`]: drag against the air, an external
    /// acceleration and first-order motors. Each motor's state `m` follows the command `u` as
    /// `ṁ = (u − m)/τ`, solved exactly; over each RK4 sub-step of length `h` the thrust is the
    /// motor's exact mean over it, `u + (m₀ − u)·(τ/h)(1 − e^{−h/τ})`, times its thrust gain.
    /// Returns the states and the motors' states after `dt`. Bit-identical across lanes and
    /// builds, as [`step_lanes`] is.
    pub fn step_lanes_forced / step_lanes_forced_avx2 [const L: usize] (
        params: [&QuadParams; L],
        xs: [&State; L],
        motors: [&Input; L],
        us: &[Input; L],
        forcing: [&Forcing; L],
        dt: f64,
        substeps: usize,
    ) -> ([State; L], [Input; L]) => step_lanes_forced_portable
}

#[inline(always)]
#[allow(clippy::needless_range_loop)] // lanes index several arrays alike: the layout that vectorises
fn step_lanes_forced_portable<const L: usize>(
    params: [&QuadParams; L],
    xs: [&State; L],
    motors: [&Input; L],
    us: &[Input; L],
    forcing: [&Forcing; L],
    dt: f64,
    substeps: usize,
) -> ([State; L], [Input; L]) {
    let c: [Coeffs; L] = std::array::from_fn(|l| Coeffs::new(params[l]));
    let mut x = [[0.0; L]; STATE_DIM];
    for l in 0..L {
        for i in 0..STATE_DIM {
            x[i][l] = xs[l][i];
        }
    }
    let h = dt / substeps as f64;
    // Per lane: the fraction of the motor's initial offset left at the end of a sub-step, and
    // its mean over the sub-step (both 0 for instant motors).
    let lag: [(f64, f64); L] = std::array::from_fn(|l| {
        let tau = forcing[l].motor_time_constant;
        if tau > 0.0 {
            let decay = (-h / tau).exp();
            (decay, tau / h * (1.0 - decay))
        } else {
            (0.0, 0.0)
        }
    });
    let mut motor: [Input; L] = std::array::from_fn(|l| *motors[l]);
    let mut lanes = LaneCoeffs::new(&c, us);
    for a in 0..3 {
        for l in 0..L {
            lanes.drag[a][l] = forcing[l].drag[a];
            lanes.air[a][l] = forcing[l].air[a];
            lanes.accel[a][l] = forcing[l].accel[a];
            lanes.angular[a][l] = forcing[l].angular[a];
        }
    }
    // The motor state through a sub-step: its value at the end (`decay`) or its mean (`mean`).
    let through = |motor: &[Input; L], pick: fn(&(f64, f64)) -> f64| -> [Input; L] {
        std::array::from_fn(|l| {
            std::array::from_fn(|k| {
                let u = us[l][k];
                u + (motor[l][k] - u) * pick(&lag[l])
            })
        })
    };
    for _ in 0..substeps {
        let mean = through(&motor, |&(_, m)| m);
        let thrust: [Input; L] = std::array::from_fn(|l| {
            std::array::from_fn(|k| forcing[l].thrust_gain[k] * mean[l][k])
        });
        lanes.set_input(&c, &thrust);
        x = lanes.rk4::<true>(&x, h);
        motor = through(&motor, |&(d, _)| d);
    }
    (
        std::array::from_fn(|l| std::array::from_fn(|i| x[i][l])),
        motor,
    )
}

type Lanes<const L: usize> = [[f64; L]; STATE_DIM];

// Lane loops index several arrays by the same lane on purpose: that is the layout that vectorises.
#[allow(clippy::needless_range_loop)]
impl<const L: usize> LaneCoeffs<L> {
    fn new(c: &[Coeffs; L], u: &[Input; L]) -> Self {
        let mut lanes = LaneCoeffs {
            gravity: std::array::from_fn(|l| c[l].gravity),
            thrust: [0.0; L],
            torque: [[0.0; L]; 3],
            j: std::array::from_fn(|a| std::array::from_fn(|l| c[l].j[a])),
            inv_j: std::array::from_fn(|a| std::array::from_fn(|l| c[l].inv_j[a])),
            drag: [[0.0; L]; 3],
            air: [[0.0; L]; 3],
            accel: [[0.0; L]; 3],
            angular: [[0.0; L]; 3],
        };
        lanes.set_input(c, u);
        lanes
    }

    /// The held input's thrust and torque (constant over an RK4 step: computed once for it).
    #[inline(always)]
    fn set_input(&mut self, c: &[Coeffs; L], u: &[Input; L]) {
        self.thrust =
            std::array::from_fn(|l| c[l].thrust_per_mass * (u[l][0] + u[l][1] + u[l][2] + u[l][3]));
        self.torque = [
            std::array::from_fn(|l| c[l].arm_thrust * (u[l][1] - u[l][3])),
            std::array::from_fn(|l| c[l].arm_thrust * (u[l][2] - u[l][0])),
            std::array::from_fn(|l| c[l].k_moment * (u[l][0] - u[l][1] + u[l][2] - u[l][3])),
        ];
    }

    /// The vector field; with `FORCED`, plus the drag against the air and the external
    /// acceleration, both rotated into B (without it, the model's field exactly).
    #[inline(always)]
    fn derivative<const FORCED: bool>(&self, x: &Lanes<L>) -> Lanes<L> {
        let mut out = [[0.0; L]; STATE_DIM];
        for l in 0..L {
            let (s, a, b, c) = (x[3][l], x[4][l], x[5][l], x[6][l]);
            let (vx, vy, vz) = (x[7][l], x[8][l], x[9][l]);
            let (wx, wy, wz) = (x[10][l], x[11][l], x[12][l]);
            let d = s * s - (a * a + b * b + c * c);
            let (q00, q01, q02) = (
                d + 2.0 * a * a,
                2.0 * (a * b - s * c),
                2.0 * (a * c + s * b),
            );
            let (q10, q11, q12) = (
                2.0 * (a * b + s * c),
                d + 2.0 * b * b,
                2.0 * (b * c - s * a),
            );
            let (q20, q21, q22) = (
                2.0 * (a * c - s * b),
                2.0 * (b * c + s * a),
                d + 2.0 * c * c,
            );
            out[0][l] = q00 * vx + q01 * vy + q02 * vz;
            out[1][l] = q10 * vx + q11 * vy + q12 * vz;
            out[2][l] = q20 * vx + q21 * vy + q22 * vz;
            out[3][l] = -0.5 * (a * wx + b * wy + c * wz);
            out[4][l] = 0.5 * (s * wx + b * wz - c * wy);
            out[5][l] = 0.5 * (s * wy + c * wx - a * wz);
            out[6][l] = 0.5 * (s * wz + a * wy - b * wx);
            let g = self.gravity[l];
            out[7][l] = -g * q20 - (wy * vz - wz * vy);
            out[8][l] = -g * q21 - (wz * vx - wx * vz);
            out[9][l] = -g * q22 + self.thrust[l] - (wx * vy - wy * vx);
            let (jx, jy, jz) = (self.j[0][l], self.j[1][l], self.j[2][l]);
            out[10][l] = (self.torque[0][l] - (jz - jy) * wy * wz) * self.inv_j[0][l];
            out[11][l] = (self.torque[1][l] - (jx - jz) * wz * wx) * self.inv_j[1][l];
            out[12][l] = (self.torque[2][l] - (jy - jx) * wx * wy) * self.inv_j[2][l];
            if FORCED {
                // Qᵀ w_air and Qᵀ a_ext: the columns of Q dotted with the world vectors.
                let (a0, a1, a2) = (self.air[0][l], self.air[1][l], self.air[2][l]);
                let (e0, e1, e2) = (self.accel[0][l], self.accel[1][l], self.accel[2][l]);
                let air_b = [
                    q00 * a0 + q10 * a1 + q20 * a2,
                    q01 * a0 + q11 * a1 + q21 * a2,
                    q02 * a0 + q12 * a1 + q22 * a2,
                ];
                let acc_b = [
                    q00 * e0 + q10 * e1 + q20 * e2,
                    q01 * e0 + q11 * e1 + q21 * e2,
                    q02 * e0 + q12 * e1 + q22 * e2,
                ];
                let v = [vx, vy, vz];
                for a in 0..3 {
                    out[7 + a][l] += acc_b[a] - self.drag[a][l] * (v[a] - air_b[a]);
                    out[10 + a][l] += self.angular[a][l];
                }
            }
        }
        out
    }

    #[inline(always)]
    fn rk4<const FORCED: bool>(&self, x: &Lanes<L>, h: f64) -> Lanes<L> {
        let axpy = |k: &Lanes<L>, f: f64| -> Lanes<L> {
            let mut o = *x;
            for i in 0..STATE_DIM {
                for l in 0..L {
                    o[i][l] += f * k[i][l];
                }
            }
            o
        };
        let k1 = self.derivative::<FORCED>(x);
        let k2 = self.derivative::<FORCED>(&axpy(&k1, 0.5 * h));
        let k3 = self.derivative::<FORCED>(&axpy(&k2, 0.5 * h));
        let k4 = self.derivative::<FORCED>(&axpy(&k3, h));
        let mut out = *x;
        for i in 0..STATE_DIM {
            for l in 0..L {
                out[i][l] += h / 6.0 * (k1[i][l] + 2.0 * k2[i][l] + 2.0 * k3[i][l] + k4[i][l]);
            }
        }
        for l in 0..L {
            let n = (out[3][l] * out[3][l]
                + out[4][l] * out[4][l]
                + out[5][l] * out[5][l]
                + out[6][l] * out[6][l])
                .sqrt();
            if n > 0.0 && n.is_finite() {
                let inv = 1.0 / n;
                for i in 3..7 {
                    out[i][l] *= inv;
                }
            }
        }
        out
    }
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

    /// The scalar `derivative` against the same equations in nalgebra form.
    #[test]
    fn scalar_derivative_matches_matrix_form() {
        let p = QuadParams::default();
        let mut x = state_at_rest([0.2, 0.1, 1.0]);
        x[3..7].copy_from_slice(&[0.8, 0.3, -0.4, 0.2]);
        normalize_quaternion(&mut x);
        x[7..13].copy_from_slice(&[0.4, -0.2, 0.1, 1.0, -2.0, 0.5]);
        let u = [1.0, 1.5, 2.0, 0.7];
        let rot = rotation(&x);
        let (v, w) = (vel_body(&x), rate_body(&x));
        let r_dot = rot * v;
        let v_dot = rot.transpose() * Vector3::new(0.0, 0.0, -p.gravity)
            + Vector3::new(0.0, 0.0, (u[0] + u[1] + u[2] + u[3]) * p.k_thrust / p.mass)
            - w.cross(&v);
        let j = Vector3::from(p.inertia);
        let w_dot = (torque(&p, &u) - w.cross(&j.component_mul(&w))).component_div(&j);
        let d = derivative(&p, &x, &u);
        for i in 0..3 {
            assert!((d[i] - r_dot[i]).abs() < 1e-12);
            assert!((d[7 + i] - v_dot[i]).abs() < 1e-12);
            assert!((d[10 + i] - w_dot[i]).abs() < 1e-12);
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
    fn lanes_are_bit_identical_to_single_steps() {
        let p2 = QuadParams {
            mass: 0.61,
            inertia: [0.002, 0.0031, 0.005],
            ..QuadParams::default()
        };
        let params = [&QuadParams::default(), &p2, &QuadParams::default(), &p2];
        let mut xs = [state_at_rest([0.0; 3]); 4];
        for (l, x) in xs.iter_mut().enumerate() {
            let f = l as f64 + 1.0;
            x[3..7].copy_from_slice(&[0.9, 0.1 * f, -0.2, 0.05 * f]);
            normalize_quaternion(x);
            x[7..13].copy_from_slice(&[0.3 * f, -0.1, 0.2, 1.5 / f, -0.7, 0.4 * f]);
        }
        let us = [
            [1.0, 1.4, 2.1, 0.9],
            [2.0, 1.0, 1.2, 1.3],
            [0.0; 4],
            [2.9, 2.9, 1.0, 1.0],
        ];
        for substeps in [1, 3] {
            let out = step_lanes(
                params,
                [&xs[0], &xs[1], &xs[2], &xs[3]],
                &us,
                0.05,
                substeps,
            );
            for l in 0..4 {
                assert_eq!(out[l], step(params[l], &xs[l], &us[l], 0.05, substeps));
            }
        }
    }

    /// Without forcing the forced step is the model's step; with it, each lane is bit-identical
    /// to the same vehicle stepped alone.
    #[test]
    fn forced_step_reduces_to_the_model_and_lanes_match() {
        let p = QuadParams::default();
        let mut x = state_at_rest([0.2, -0.1, 1.5]);
        x[3..7].copy_from_slice(&[0.95, 0.1, -0.2, 0.05]);
        normalize_quaternion(&mut x);
        x[7..13].copy_from_slice(&[0.5, -0.3, 0.2, 1.0, -0.5, 0.3]);
        let u = [1.0, 1.6, 2.0, 0.9];
        for substeps in [1, 4] {
            let (y, m) = step_forced(&p, &x, &u, &u, &Forcing::NONE, 0.05, substeps);
            let z = step(&p, &x, &u, 0.05, substeps);
            for i in 0..STATE_DIM {
                assert!((y[i] - z[i]).abs() < 1e-14, "{i}");
            }
            assert_eq!(m, u);
        }
        let f = Forcing {
            drag: [0.4, 0.3, 0.2],
            air: [2.0, -1.0, 0.3],
            accel: [0.1, 0.2, -0.4],
            angular: [0.5, -1.0, 0.2],
            motor_time_constant: 0.03,
            thrust_gain: [1.05, 0.97, 1.0, 0.99],
        };
        let f2 = Forcing {
            motor_time_constant: 0.0,
            ..f
        };
        let m0 = [1.2; 4];
        let out = step_lanes_forced(
            [&p, &p, &p, &p],
            [&x, &x, &x, &x],
            [&m0, &u, &m0, &u],
            &[u, u, [2.0; 4], u],
            [&f, &f2, &f, &f],
            0.05,
            3,
        );
        for (l, (m, uu, ff)) in [(m0, u, f), (u, u, f2), (m0, [2.0; 4], f), (u, u, f)]
            .into_iter()
            .enumerate()
        {
            let (y, mm) = step_forced(&p, &x, &m, &uu, &ff, 0.05, 3);
            assert_eq!(out.0[l], y);
            assert_eq!(out.1[l], mm);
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
