//! The stage targets of one MPC solve: the reference along the horizon (preview mode) or the
//! current reference point at every stage (paper mode), in the error state of [`super::linear`].

use nalgebra::SVector;

use super::linear::{eidx, VecX, NU};
use super::settings::MpcMode;
use crate::params::QuadParams;
use crate::scenario::CircleReference;

/// The targets of one solve: the error-state reference of stages 0..=N and the input reference.
pub(crate) struct Targets {
    /// x̃ʳ_k for k = 0..=N (entry 0 unused by the cost).
    pub x: Vec<VecX>,
    /// ũʳ_k for k = 0..N.
    pub u: Vec<SVector<f64, NU>>,
}

/// Reference acceleration of the circle at time `t` (world frame, m/s²).
fn circle_acceleration(c: &CircleReference, t: f64) -> [f64; 3] {
    let p = c.position(t);
    let w = std::f64::consts::TAU / c.period;
    [
        -w * w * (p[0] - c.center[0]),
        -w * w * (p[1] - c.center[1]),
        0.0,
    ]
}

/// The stage targets of one solve.
pub(crate) fn targets(
    mode: MpcMode,
    horizon: usize,
    p: &QuadParams,
    t: f64,
    dt: f64,
    reference: &CircleReference,
) -> Targets {
    let mut x = Vec::with_capacity(horizon + 1);
    let mut u = Vec::with_capacity(horizon);
    match mode {
        MpcMode::Paper => {
            let r = reference.position(t);
            let mut v = VecX::zeros();
            v.fixed_rows_mut::<3>(eidx::POS).copy_from_slice(&r);
            x.resize(horizon + 1, v);
            u.resize(horizon, SVector::<f64, NU>::zeros());
        }
        MpcMode::Preview => {
            for k in 0..=horizon {
                let tk = t + k as f64 * dt;
                let r = reference.position(tk);
                let vel = reference.velocity(tk);
                let acc = circle_acceleration(reference, tk);
                let mut v = VecX::zeros();
                v.fixed_rows_mut::<3>(eidx::POS).copy_from_slice(&r);
                v.fixed_rows_mut::<3>(eidx::VEL).copy_from_slice(&vel);
                if p.gravity > 0.0 {
                    // Level-flight tilt of the acceleration (v̇_x = 2g φ_y, v̇_y = −2g φ_x).
                    v[eidx::ATT] = -acc[1] / (2.0 * p.gravity);
                    v[eidx::ATT + 1] = acc[0] / (2.0 * p.gravity);
                }
                x.push(v);
                if k < horizon {
                    let du = p.mass * acc[2] / (4.0 * p.k_thrust);
                    u.push(SVector::<f64, NU>::from_element(du));
                }
            }
        }
    }
    Targets { x, u }
}
