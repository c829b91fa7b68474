//! The hover linearisation of the model in a 12-dim error state, its exact zero-order-hold
//! discretisation and the discrete algebraic Riccati equation (the preview mode's terminal cost).
//!
//! Error state `x̃ ∈ R^12 = [r (0..3, world N, m), φ (3..6), v (6..9, body B, m/s), ω (9..12, B, rad/s)]`.
//! The attitude error `φ` is the vector part of the unit quaternion taken with a non-negative scalar
//! part, `φ = sign(s)·q_v` (so `q = [√(1 − |φ|²); φ]`, |φ| = sin(θ/2) for a rotation by θ). The
//! reference attitude is level with zero yaw, so `φ` is also the attitude error. At hover
//! `φ̇ = ½ ω` and the tilt couples into the body acceleration as `v̇_x = 2g φ_y`, `v̇_y = −2g φ_x`.
//! Input `ũ = u − u_hover` (4, per motor, in input units).

use nalgebra::{SMatrix, SVector};

use crate::model::State;
use crate::params::QuadParams;

/// Dimension of the error state.
pub const NX: usize = 12;
/// Dimension of the input.
pub const NU: usize = 4;

/// 12×12 matrix (error state × error state).
pub type MatX = SMatrix<f64, NX, NX>;
/// 12×4 matrix (error state × input).
pub type MatXU = SMatrix<f64, NX, NU>;
/// Error-state vector.
pub type VecX = SVector<f64, NX>;

/// Offsets of the blocks of the error state.
pub mod eidx {
    /// Position (3).
    pub const POS: usize = 0;
    /// Attitude error φ (3).
    pub const ATT: usize = 3;
    /// Body velocity (3).
    pub const VEL: usize = 6;
    /// Body rate (3).
    pub const RATE: usize = 9;
}

/// The error state `x̃` of a full state `x` (see the module documentation).
pub fn error_state(x: &State) -> VecX {
    let sign = if x[3] < 0.0 { -1.0 } else { 1.0 };
    let n = (x[3] * x[3] + x[4] * x[4] + x[5] * x[5] + x[6] * x[6]).sqrt();
    let inv = if n > 0.0 { sign / n } else { 0.0 };
    VecX::from_column_slice(&[
        x[0],
        x[1],
        x[2],
        x[4] * inv,
        x[5] * inv,
        x[6] * inv,
        x[7],
        x[8],
        x[9],
        x[10],
        x[11],
        x[12],
    ])
}

/// The full state of an error state with |φ| ≤ 1 (inverse of [`error_state`] there).
pub fn full_state(e: &VecX) -> State {
    let phi2 = e[3] * e[3] + e[4] * e[4] + e[5] * e[5];
    let s = (1.0 - phi2).max(0.0).sqrt();
    [
        e[0], e[1], e[2], s, e[3], e[4], e[5], e[6], e[7], e[8], e[9], e[10], e[11],
    ]
}

/// The continuous-time hover linearisation `d x̃/dt = A_c x̃ + B_c ũ` (A_c 12×12, B_c 12×4).
pub fn hover_linearization(p: &QuadParams) -> (MatX, MatXU) {
    let mut a = MatX::zeros();
    let mut b = MatXU::zeros();
    for i in 0..3 {
        a[(eidx::POS + i, eidx::VEL + i)] = 1.0; // ṙ = Q v ≈ v
        a[(eidx::ATT + i, eidx::RATE + i)] = 0.5; // φ̇ = ½ ω
    }
    // v̇ = Qᵀ g_N + ...,  Qᵀ ≈ I − 2[φ]×  ⇒  v̇_x = 2g φ_y, v̇_y = −2g φ_x.
    a[(eidx::VEL, eidx::ATT + 1)] = 2.0 * p.gravity;
    a[(eidx::VEL + 1, eidx::ATT)] = -2.0 * p.gravity;
    let lk = p.arm_length * p.k_thrust;
    for k in 0..NU {
        b[(eidx::VEL + 2, k)] = p.k_thrust / p.mass;
    }
    // ω̇ = J⁻¹ τ, τ = [[0, ℓkT, 0, −ℓkT], [−ℓkT, 0, ℓkT, 0], [km, −km, km, −km]] u.
    let torque = [
        [0.0, lk, 0.0, -lk],
        [-lk, 0.0, lk, 0.0],
        [p.k_moment, -p.k_moment, p.k_moment, -p.k_moment],
    ];
    for (axis, row) in torque.iter().enumerate() {
        for k in 0..NU {
            b[(eidx::RATE + axis, k)] = row[k] / p.inertia[axis];
        }
    }
    (a, b)
}

/// Exact zero-order-hold discretisation at period `dt`:
/// `exp([[A_c, B_c], [0, 0]] dt) = [[A_d, B_d], [0, I]]`.
pub fn discretize(a: &MatX, b: &MatXU, dt: f64) -> (MatX, MatXU) {
    let mut m = SMatrix::<f64, { NX + NU }, { NX + NU }>::zeros();
    m.fixed_view_mut::<NX, NX>(0, 0).copy_from(&(a * dt));
    m.fixed_view_mut::<NX, NU>(0, NX).copy_from(&(b * dt));
    let e = m.exp();
    (
        e.fixed_view::<NX, NX>(0, 0).into_owned(),
        e.fixed_view::<NX, NU>(0, NX).into_owned(),
    )
}

/// The discrete hover model of a vehicle at control period `dt`.
#[derive(Debug, Clone, PartialEq)]
pub struct DiscreteModel {
    /// `A_d` (12×12): error state → next error state.
    pub a: MatX,
    /// `B_d` (12×4): input deviation → next error state.
    pub b: MatXU,
}

impl DiscreteModel {
    /// The exact zero-order-hold discretisation at `dt` of the hover linearisation of `p`.
    pub fn new(p: &QuadParams, dt: f64) -> Self {
        let (ac, bc) = hover_linearization(p);
        let (a, b) = discretize(&ac, &bc, dt);
        DiscreteModel { a, b }
    }
}

/// The stabilising solution `S` (12×12, symmetric) of the discrete algebraic Riccati equation
/// `S = Q + Aᵀ S A − Aᵀ S B (R + Bᵀ S B)⁻¹ Bᵀ S A` for diagonal `Q ⪰ 0` and `R ≻ 0`, by the
/// structure-preserving doubling algorithm (quadratic convergence). Returns `None` when it does not
/// converge (the pair is then not stabilisable/detectable, which the hover model never is).
pub fn dare(m: &DiscreteModel, q: &VecX, r: &SVector<f64, NU>) -> Option<MatX> {
    let mut a = m.a;
    let mut g = m.b * SMatrix::<f64, NU, NU>::from_diagonal(&r.map(|x| 1.0 / x)) * m.b.transpose();
    let mut h = MatX::from_diagonal(q);
    let eye = MatX::identity();
    for _ in 0..64 {
        let w = (eye + g * h).lu();
        let wa = w.solve(&a)?;
        let wg = w.solve(&g)?;
        let h_next = h + a.transpose() * h * wa;
        let g_next = g + a * wg * a.transpose();
        let a_next = a * wa;
        let delta = (h_next - h).abs().max();
        let scale = h_next.abs().max().max(f64::MIN_POSITIVE);
        h = 0.5 * (h_next + h_next.transpose());
        g = 0.5 * (g_next + g_next.transpose());
        a = a_next;
        if !h.iter().all(|v| v.is_finite()) {
            return None;
        }
        if delta <= 1e-13 * scale {
            return Some(h);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model;

    /// Error-state derivative of the full model, through the maps of this module.
    fn error_derivative(p: &QuadParams, e: &VecX, du: &[f64; NU]) -> VecX {
        let x = full_state(e);
        let h = p.hover_input();
        let u = [h + du[0], h + du[1], h + du[2], h + du[3]];
        let d = model::derivative(p, &x, &u);
        // d φ / dt = d q_v / dt for s > 0 (φ = q_v).
        VecX::from_column_slice(&[
            d[0], d[1], d[2], d[4], d[5], d[6], d[7], d[8], d[9], d[10], d[11], d[12],
        ])
    }

    fn odd_params() -> QuadParams {
        QuadParams {
            mass: 0.7,
            arm_length: 0.21,
            k_thrust: 1.3,
            k_moment: 0.031,
            inertia: [0.0031, 0.0027, 0.0052],
            gravity: 9.7,
            ..QuadParams::default()
        }
        .with_paper_motor_limits()
    }

    #[test]
    fn linearization_matches_finite_differences_of_the_model() {
        for p in [QuadParams::default(), odd_params()] {
            let (a, b) = hover_linearization(&p);
            let mut e0 = VecX::zeros();
            e0[0] = 0.3;
            e0[1] = -1.0;
            e0[2] = 2.0;
            let eps = 1e-6;
            for j in 0..NX {
                let mut ep = e0;
                let mut em = e0;
                ep[j] += eps;
                em[j] -= eps;
                let col = (error_derivative(&p, &ep, &[0.0; 4])
                    - error_derivative(&p, &em, &[0.0; 4]))
                    / (2.0 * eps);
                for i in 0..NX {
                    assert!(
                        (col[i] - a[(i, j)]).abs() < 1e-6,
                        "A[{i},{j}]: {} vs {}",
                        col[i],
                        a[(i, j)]
                    );
                }
            }
            for k in 0..NU {
                let mut dp = [0.0; NU];
                let mut dm = [0.0; NU];
                dp[k] = eps;
                dm[k] = -eps;
                let col =
                    (error_derivative(&p, &e0, &dp) - error_derivative(&p, &e0, &dm)) / (2.0 * eps);
                for i in 0..NX {
                    assert!((col[i] - b[(i, k)]).abs() < 1e-6, "B[{i},{k}]");
                }
            }
        }
    }

    #[test]
    fn discretization_is_the_jacobian_of_the_sampled_flow() {
        // Exact ZOH: A_d, B_d are the Jacobians of one control period of the nonlinear flow
        // (finely integrated) at hover.
        let p = odd_params();
        let dt = 0.05;
        let m = DiscreteModel::new(&p, dt);
        let h = p.hover_input();
        let flow = |e: &VecX, du: &[f64; NU]| {
            let x = full_state(e);
            let u = [h + du[0], h + du[1], h + du[2], h + du[3]];
            error_state(&model::step(&p, &x, &u, dt, 200))
        };
        let e0 = VecX::zeros();
        let eps = 1e-5;
        for j in 0..NX {
            let mut ep = e0;
            let mut em = e0;
            ep[j] += eps;
            em[j] -= eps;
            let col = (flow(&ep, &[0.0; 4]) - flow(&em, &[0.0; 4])) / (2.0 * eps);
            for i in 0..NX {
                assert!(
                    (col[i] - m.a[(i, j)]).abs() < 1e-6,
                    "Ad[{i},{j}]: {} vs {}",
                    col[i],
                    m.a[(i, j)]
                );
            }
        }
        for k in 0..NU {
            let mut dp = [0.0; NU];
            let mut dm = [0.0; NU];
            dp[k] = eps;
            dm[k] = -eps;
            let col = (flow(&e0, &dp) - flow(&e0, &dm)) / (2.0 * eps);
            for i in 0..NX {
                assert!(
                    (col[i] - m.b[(i, k)]).abs() < 1e-6,
                    "Bd[{i},{k}]: {} vs {}",
                    col[i],
                    m.b[(i, k)]
                );
            }
        }
    }

    #[test]
    fn error_state_round_trips_and_ignores_quaternion_sign() {
        let mut x = model::state_at_rest([0.1, 0.2, 0.3]);
        x[3..7].copy_from_slice(&[0.9, 0.1, -0.3, 0.2]);
        model::normalize_quaternion(&mut x);
        x[7..13].copy_from_slice(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        let e = error_state(&x);
        let y = full_state(&e);
        for i in 0..13 {
            assert!((x[i] - y[i]).abs() < 1e-12);
        }
        let mut xn = x;
        for v in &mut xn[3..7] {
            *v = -*v;
        }
        assert_eq!(error_state(&xn), e);
    }

    #[test]
    fn dare_solves_the_riccati_equation() {
        let p = QuadParams::default();
        let m = DiscreteModel::new(&p, 0.05);
        for (qs, rs) in [(1.0, 1.0), (1e7, 1.0), (1e3, 0.1)] {
            let q = VecX::from_element(qs);
            let r = SVector::<f64, NU>::from_element(rs);
            let s = dare(&m, &q, &r).expect("converges");
            let bsb = SMatrix::<f64, NU, NU>::from_diagonal(&r) + m.b.transpose() * s * m.b;
            let k = bsb.lu().solve(&(m.b.transpose() * s * m.a)).unwrap();
            let rhs =
                MatX::from_diagonal(&q) + m.a.transpose() * s * m.a - m.a.transpose() * s * m.b * k;
            let err = (rhs - s).abs().max() / s.abs().max();
            assert!(err < 1e-9, "relative residual {err}");
            // Closed loop A − B K is stable.
            let cl = m.a - m.b * k;
            let mut v = MatX::identity();
            for _ in 0..2000 {
                v = cl * v;
            }
            assert!(v.abs().max() < 1e-6);
        }
    }
}
