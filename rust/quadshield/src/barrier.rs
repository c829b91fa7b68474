//! Control barrier functions of the shield with their exact Lie derivatives (the derivation is
//! in `docs/barriers.md`).
//!
//! Every barrier here has relative degree 2 with respect to the motor inputs `u`:
//! `ḣ = L_f h(x)` does not depend on `u`, and `ḧ = L_f² h(x) + L_g L_f h(x) · u` is affine in `u`.
//! [`Barrier::eval`] returns the four quantities exactly (no approximation of the attitude, unlike
//! the paper's published code); `tests/shield.rs` checks them against finite differences of
//! [`crate::model::derivative`].
//!
//! Notation (all vectors in the world frame N unless said otherwise): `r` position, `Q` the
//! rotation body→world, `n = Q e3` the thrust axis, `w = Q v` the world velocity, `ω` the body
//! rates, `f_c = (kT/m) Σu` the collective acceleration, so that `ẇ = g_N + f_c n`,
//! `ṅ = Q (ω × e3)` and `n̈ = Q (ω × (ω × e3) + ω̇ × e3)` with `ω̇ = J⁻¹ (M u − ω × J ω)`.
//!
//! Position barriers (spheres and half-spaces) are written on the *look-ahead point*
//! `s = r + λ (n − e3)`, where `λ ≥ 0` is a length (m). With `λ = 0`, `s = r` and the barriers are
//! exactly the paper's (`h = pᵀp − ρ²`, `h = νᵀr − d`): their `L_g L_f h` only sees the
//! collective thrust, through `pᵀ n`, and vanishes when the thrust axis is perpendicular to `p`
//! (failure mode 1). With `λ > 0`, `s` moves with the attitude: `s̈` contains `λ Q (ω̇ × e3)`, so the
//! roll and pitch torques enter `L_g L_f h` and the barrier keeps authority whatever the attitude.
//! `λ (n − e3)` is where a vehicle starting at rest would be after a time `T = √(2λ/g)` holding its
//! attitude at hover thrust, which is why the shield calls `T` the look-ahead time. Since
//! `‖n − e3‖ = 2 sin(θ/2)` at tilt θ, a look-ahead barrier inflated by `λ · 2 sin(θ_max/2)` implies
//! the plain barrier whenever the tilt stays within θ_max ([`inflation`]).

use nalgebra::{Matrix3, Vector3};

use crate::model::{self, State, INPUT_DIM};
use crate::params::QuadParams;

/// `h`, `L_f h`, `L_f² h` and `L_g L_f h` of one barrier at one state.
/// The barrier's second derivative under input `u` is `lf2_h + lg_lf_h · u`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BarrierEval {
    /// The barrier value `h(x)` (≥ 0 is safe).
    pub h: f64,
    /// `ḣ = L_f h(x)` (no input: relative degree 2).
    pub lf_h: f64,
    /// `L_f² h(x)`: the drift part of `ḧ`.
    pub lf2_h: f64,
    /// `L_g L_f h(x)`, one entry per motor: the input part of `ḧ`.
    pub lg_lf_h: [f64; INPUT_DIM],
}

impl BarrierEval {
    /// `ḧ` under input `u`.
    #[inline]
    pub fn h_ddot(&self, u: &[f64; INPUT_DIM]) -> f64 {
        self.lf2_h + (0..INPUT_DIM).map(|k| self.lg_lf_h[k] * u[k]).sum::<f64>()
    }
}

/// One barrier function of the state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Barrier {
    /// Outside a sphere: `h = ‖s − c‖² − ρ²` with the look-ahead point `s = r + λ (n − e3)`.
    Sphere {
        /// Centre `c` in N (m).
        center: [f64; 3],
        /// Radius `ρ` (m), including any vehicle radius and margin.
        radius: f64,
        /// Look-ahead length `λ` (m); 0 gives the paper's plain sphere.
        lookahead: f64,
    },
    /// On the positive side of a plane: `h = νᵀ s − d`, `ν` a unit normal pointing to the safe side.
    /// The ground `z ≥ z_g` is `ν = e3, d = z_g`; a ceiling `z ≤ z_c` is `ν = −e3, d = −z_c`.
    HalfSpace {
        /// Unit normal `ν` in N, towards the safe side.
        normal: [f64; 3],
        /// Offset `d` (m).
        offset: f64,
        /// Look-ahead length `λ` (m).
        lookahead: f64,
    },
    /// Tilt limit: `h = e3ᵀ Q e3 − cos θ_max` (the cosine of the angle between the thrust axis and
    /// the world vertical stays above `cos θ_max`).
    Tilt {
        /// `cos θ_max`.
        cos_max: f64,
    },
}

/// The per-state quantities every barrier needs, computed once per vehicle and step.
#[derive(Debug, Clone, Copy)]
pub struct Kinematics {
    /// Position `r` in N.
    pub pos: Vector3<f64>,
    /// Rotation body→world `Q`.
    pub rot: Matrix3<f64>,
    /// Thrust axis `n = Q e3` in N.
    pub thrust_axis: Vector3<f64>,
    /// World velocity `w = Q v`.
    pub vel_world: Vector3<f64>,
    /// Body rates `ω` in B.
    pub rate_body: Vector3<f64>,
    /// Drift of the body angular acceleration: `J⁻¹ (−ω × J ω)` in B.
    pub rate_dot_drift: Vector3<f64>,
    /// Input matrix of the body angular acceleration, `J⁻¹ M` (3 × 4, B): `ω̇ = drift + J⁻¹M u`.
    pub rate_dot_input: [[f64; INPUT_DIM]; 3],
    /// Collective acceleration per unit input, `kT / m` (m/s² per input unit).
    pub thrust_per_input: f64,
    /// Gravity `g_N = [0, 0, −g]`.
    pub gravity: Vector3<f64>,
    /// `n̈` without the input: `Q (ω × (ω × e3) + drift × e3)` in N.
    pub axis_ddot_drift: Vector3<f64>,
    /// `ṅ = Q (ω × e3)` in N.
    pub axis_dot: Vector3<f64>,
}

impl Kinematics {
    /// The quantities of state `x` of a vehicle with parameters `p`.
    #[inline(always)]
    pub fn new(p: &QuadParams, x: &State) -> Self {
        let rot = model::rotation(x);
        let e3 = Vector3::z();
        let v = model::vel_body(x);
        let w = model::rate_body(x);
        let j = Vector3::new(p.inertia[0], p.inertia[1], p.inertia[2]);
        let inv_j = Vector3::new(1.0 / j[0], 1.0 / j[1], 1.0 / j[2]);
        let drift = (-w.cross(&j.component_mul(&w))).component_mul(&inv_j);
        let lk = p.arm_length * p.k_thrust;
        let (ax, ay, az) = (lk * inv_j[0], lk * inv_j[1], p.k_moment * inv_j[2]);
        let rate_dot_input = [[0.0, ax, 0.0, -ax], [-ay, 0.0, ay, 0.0], [az, -az, az, -az]];
        let axis_dot = rot * w.cross(&e3);
        let axis_ddot_drift = rot * (w.cross(&w.cross(&e3)) + drift.cross(&e3));
        Kinematics {
            pos: model::position(x),
            rot,
            thrust_axis: rot.column(2).into(),
            vel_world: rot * v,
            rate_body: w,
            rate_dot_drift: drift,
            rate_dot_input,
            thrust_per_input: p.k_thrust / p.mass,
            gravity: Vector3::new(0.0, 0.0, -p.gravity),
            axis_ddot_drift,
            axis_dot,
        }
    }

    /// The quantities with a forcing's drag (against still air) and external acceleration
    /// added to the drift of the world acceleration, at this state's velocity.
    #[inline]
    pub fn forced(mut self, f: &crate::model::Forcing) -> Self {
        // −D (v − Qᵀ w_air) in B, rotated into N.
        let v_body = self.rot.transpose() * self.vel_world;
        let air = Vector3::from(f.air);
        let drag = Vector3::from_fn(|i, _| f.drag[i] * (air.dot(&self.rot.column(i)) - v_body[i]));
        self.gravity += self.rot * drag + Vector3::from(f.accel);
        self.rate_dot_drift += Vector3::from(f.angular);
        self
    }

    /// `σᵀ Q (y × e3)` as a row over the motors, `y = J⁻¹ M u`: the torque part of `σᵀ n̈`.
    #[inline]
    fn torque_row(&self, sigma: &Vector3<f64>) -> [f64; INPUT_DIM] {
        // y × e3 = (y2, −y1, 0) ⇒ σᵀ Q (y × e3) = σ_b1 y2 − σ_b2 y1, σ_b = Qᵀ σ (first two
        // entries: the first two columns of Q dotted with σ).
        let sb0 = self.rot.column(0).dot(sigma);
        let sb1 = self.rot.column(1).dot(sigma);
        let mut row = [0.0; INPUT_DIM];
        for (k, r) in row.iter_mut().enumerate() {
            *r = sb0 * self.rate_dot_input[1][k] - sb1 * self.rate_dot_input[0][k];
        }
        row
    }

    /// The look-ahead point `s = r + λ (n − e3)` with `ṡ` and the drift of `s̈` (shared by every
    /// position barrier of the same `λ`).
    #[inline(always)]
    pub fn lookahead(&self, lambda: f64) -> LookaheadPoint {
        let s = self.pos + lambda * (self.thrust_axis - Vector3::z());
        let s_dot = self.vel_world + lambda * self.axis_dot;
        let s_ddot_drift = self.gravity + lambda * self.axis_ddot_drift;
        LookaheadPoint {
            lambda,
            s,
            s_dot,
            s_ddot_drift,
            s_dot_sq: s_dot.norm_squared(),
        }
    }
}

/// The look-ahead point of a state for one `λ` (see [`Kinematics::lookahead`]).
#[derive(Debug, Clone, Copy)]
pub struct LookaheadPoint {
    /// The look-ahead length `λ` (m).
    pub lambda: f64,
    /// The point `s = r + λ (n − e3)` in N.
    pub s: Vector3<f64>,
    /// `ṡ` in N.
    pub s_dot: Vector3<f64>,
    /// The drift of `s̈` (its part without the input) in N.
    pub s_ddot_drift: Vector3<f64>,
    /// `‖ṡ‖²`.
    pub s_dot_sq: f64,
}

impl Barrier {
    /// Exact `h`, `L_f h`, `L_f² h` and `L_g L_f h` at the state of `kin`.
    #[inline]
    pub fn eval(&self, kin: &Kinematics) -> BarrierEval {
        let lambda = match *self {
            Barrier::Sphere { lookahead, .. } | Barrier::HalfSpace { lookahead, .. } => lookahead,
            Barrier::Tilt { .. } => 0.0,
        };
        self.eval_at(kin, &kin.lookahead(lambda))
    }

    /// [`Barrier::eval`] with the look-ahead point precomputed; `la.lambda` must be this
    /// barrier's look-ahead length (tilt barriers ignore `la`).
    #[inline]
    pub fn eval_at(&self, kin: &Kinematics, la: &LookaheadPoint) -> BarrierEval {
        match *self {
            Barrier::Sphere {
                center,
                radius,
                lookahead,
            } => {
                debug_assert_eq!(lookahead, la.lambda);
                let sigma = la.s - Vector3::from(center);
                let torque = kin.torque_row(&sigma);
                let axial = 2.0 * kin.thrust_per_input * sigma.dot(&kin.thrust_axis);
                let mut lg = [0.0; INPUT_DIM];
                for k in 0..INPUT_DIM {
                    lg[k] = axial + 2.0 * lookahead * torque[k];
                }
                BarrierEval {
                    h: sigma.norm_squared() - radius * radius,
                    lf_h: 2.0 * sigma.dot(&la.s_dot),
                    lf2_h: 2.0 * la.s_dot_sq + 2.0 * sigma.dot(&la.s_ddot_drift),
                    lg_lf_h: lg,
                }
            }
            Barrier::HalfSpace {
                normal,
                offset,
                lookahead,
            } => {
                debug_assert_eq!(lookahead, la.lambda);
                let (s, s_dot, s_ddot_drift) = (la.s, la.s_dot, la.s_ddot_drift);
                let nu = Vector3::from(normal);
                let torque = kin.torque_row(&nu);
                let axial = kin.thrust_per_input * nu.dot(&kin.thrust_axis);
                let mut lg = [0.0; INPUT_DIM];
                for k in 0..INPUT_DIM {
                    lg[k] = axial + lookahead * torque[k];
                }
                BarrierEval {
                    h: nu.dot(&s) - offset,
                    lf_h: nu.dot(&s_dot),
                    lf2_h: nu.dot(&s_ddot_drift),
                    lg_lf_h: lg,
                }
            }
            Barrier::Tilt { cos_max } => {
                // h = e3ᵀ n = z_bᵀ e3 with z_b = Qᵀ e3 (world up in B); ż_b = z_b × ω.
                // ḣ = ωᵀ (e3 × z_b);  ḧ = ω̇ᵀ (e3 × z_b) + ωᵀ (e3 × (z_b × ω)).
                let zb: Vector3<f64> = kin.rot.row(2).transpose();
                let axis = Vector3::z().cross(&zb);
                let w = &kin.rate_body;
                let mut lg = [0.0; INPUT_DIM];
                for (k, l) in lg.iter_mut().enumerate() {
                    *l = (0..3).map(|i| axis[i] * kin.rate_dot_input[i][k]).sum();
                }
                BarrierEval {
                    h: kin.thrust_axis[2] - cos_max,
                    lf_h: w.dot(&axis),
                    lf2_h: kin.rate_dot_drift.dot(&axis) + w.dot(&Vector3::z().cross(&zb.cross(w))),
                    lg_lf_h: lg,
                }
            }
        }
    }

    /// The barrier value alone (cheaper than [`Barrier::eval`]).
    #[inline]
    pub fn value(&self, kin: &Kinematics) -> f64 {
        match *self {
            Barrier::Sphere {
                center,
                radius,
                lookahead,
            } => {
                let s = kin.pos + lookahead * (kin.thrust_axis - Vector3::z());
                (s - Vector3::from(center)).norm_squared() - radius * radius
            }
            Barrier::HalfSpace {
                normal,
                offset,
                lookahead,
            } => {
                let s = kin.pos + lookahead * (kin.thrust_axis - Vector3::z());
                Vector3::from(normal).dot(&s) - offset
            }
            Barrier::Tilt { cos_max } => kin.thrust_axis[2] - cos_max,
        }
    }
}

/// Distance (m) between the look-ahead point and the position at tilt ≤ θ_max:
/// `λ ‖n − e3‖ ≤ λ · 2 sin(θ_max / 2)`. Inflating a look-ahead barrier by it makes it imply the
/// plain barrier while the tilt limit holds.
pub fn inflation(lookahead: f64, tilt_max: f64) -> f64 {
    lookahead * 2.0 * (0.5 * tilt_max.min(std::f64::consts::PI)).sin()
}

/// Look-ahead length `λ = ½ g T²` (m) of a look-ahead time `T` (s).
pub fn lookahead_length(p: &QuadParams, time: f64) -> f64 {
    0.5 * p.gravity * time * time
}
