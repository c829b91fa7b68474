//! Model-based controllers the engine uses itself: the motor mixer and an acceleration tracker
//! with a geometric attitude loop (the shield's braking backup flies it; the tests' and benches'
//! PD tracking policy too).

use nalgebra::{Matrix3, Vector3};

use crate::model::{self, Input, State};
use crate::params::QuadParams;

/// Clips every motor into its limits (a non-finite input becomes `motor_min`).
#[inline]
pub(crate) fn clip_input(p: &QuadParams, u: &Input) -> Input {
    u.map(|v| {
        if v.is_finite() {
            v.clamp(p.motor_min, p.motor_max)
        } else {
            p.motor_min
        }
    })
}

/// Motor inputs that produce the collective `sum_u` (input units) and the body torques `tau`,
/// giving roll and pitch priority over the collective and the collective over yaw when the
/// motor limits bind. Always within the limits.
#[inline(always)]
pub fn mix(p: &QuadParams, sum_u: f64, tau: &Vector3<f64>) -> Input {
    let lk = p.arm_length * p.k_thrust;
    let (lo, hi) = (p.motor_min, p.motor_max);
    let span = hi - lo;
    // u1 = S/4 − B/2 + C/4, u2 = S/4 + A/2 − C/4, u3 = S/4 + B/2 + C/4, u4 = S/4 − A/2 − C/4,
    // A = τx/(ℓkT), B = τy/(ℓkT), C = τz/km.
    let mut a = tau[0] / lk;
    let mut b = tau[1] / lk;
    let mut c = if p.k_moment > 0.0 {
        tau[2] / p.k_moment
    } else {
        0.0
    };
    // Roll/pitch differences fit the span first, then the collective takes the base nearest its
    // request that they allow, and yaw takes what is left around that base.
    let rp = a.abs().max(b.abs());
    if rp > span {
        a *= span / rp;
        b *= span / rp;
    }
    let (ha, hb) = (0.5 * a.abs(), 0.5 * b.abs());
    let rp_half = ha.max(hb);
    let (base_lo, base_hi) = (lo + rp_half, hi - rp_half);
    let base = if base_lo < base_hi {
        (0.25 * sum_u).clamp(base_lo, base_hi)
    } else {
        0.5 * (lo + hi)
    };
    // Motors 1 and 3 carry +C/4, motors 2 and 4 −C/4.
    let c_hi = 4.0 * (hi - base - hb).min(base - lo - ha);
    let c_lo = -4.0 * (base - lo - hb).min(hi - base - ha);
    c = c.clamp(c_lo.min(0.0), c_hi.max(0.0));
    let d = [
        -0.5 * b + 0.25 * c,
        0.5 * a - 0.25 * c,
        0.5 * b + 0.25 * c,
        -0.5 * a - 0.25 * c,
    ];
    clip_input(p, &[base + d[0], base + d[1], base + d[2], base + d[3]])
}

/// Gains of the discrete attitude loop: angular acceleration `α = kθ e − kω ω`, which places both
/// poles of the sampled double integrator (zero-order hold over `dt`) at `pole`.
fn attitude_gains(dt: f64, pole: f64) -> (f64, f64) {
    let q = 1.0 - pole;
    (q * q / (dt * dt), q * (1.5 + 0.5 * pole) / dt)
}

/// The attitude loop's pole for the control period `dt`: the same time constant at every period
/// (half of an attitude error is left after 50 ms, the paper's period: the pole is 0.5 there), so
/// that a short period does not ask for torques a heavier vehicle does not have.
fn attitude_pole(dt: f64) -> f64 {
    0.5f64.powf(dt / 0.05)
}

/// How much slower the attitude loop is per second of motor time constant: with motors of
/// time constant τ, half of an attitude error is left after `50 ms + LAG_SLOWDOWN · τ` (the
/// loop tuned for instant motors oscillates against a 30 ms lag; measured in `docs/shield.md`).
const LAG_SLOWDOWN: f64 = 3.0;

/// The specific thrust (m/s², world) that asks the acceleration `acc_des` (gravity excluded),
/// kept pointing up and within `tilt_limit` of the vertical (its horizontal part scaled down).
pub(crate) fn specific_thrust(
    p: &QuadParams,
    acc_des: &Vector3<f64>,
    tilt_limit: f64,
) -> Vector3<f64> {
    specific_thrust_within(p, acc_des, tilt_limit.tan())
}

/// [`specific_thrust`] with the tangent of the tilt limit given (a rollout asks it at every
/// step of one limit).
#[inline(always)]
pub(crate) fn specific_thrust_within(
    p: &QuadParams,
    acc_des: &Vector3<f64>,
    tan_tilt_limit: f64,
) -> Vector3<f64> {
    let mut f = acc_des + Vector3::new(0.0, 0.0, p.gravity);
    f[2] = f[2].max(0.1 * p.gravity);
    let horiz = (f[0] * f[0] + f[1] * f[1]).sqrt();
    let max_h = f[2] * tan_tilt_limit;
    if horiz > max_h {
        f[0] *= max_h / horiz;
        f[1] *= max_h / horiz;
    }
    f
}

/// The body torques that give the body angular acceleration `alpha` at body rate `w` (Euler's
/// equation: `J α + ω × J ω`).
#[inline(always)]
pub(crate) fn torques_for(p: &QuadParams, w: &Vector3<f64>, alpha: &Vector3<f64>) -> Vector3<f64> {
    let j = Vector3::from(p.inertia);
    j.component_mul(alpha) + w.cross(&j.component_mul(w))
}

/// Motor inputs that track a desired world acceleration `acc_des` (m/s², gravity excluded, i.e.
/// `r̈ = acc_des` is asked), with the thrust axis kept within `tilt_limit` of the vertical and no
/// yaw rate. A geometric attitude loop tuned for the sampled rate `dt`; always within limits.
pub fn track_acceleration(
    p: &QuadParams,
    x: &State,
    acc_des: &Vector3<f64>,
    dt: f64,
    tilt_limit: f64,
) -> Input {
    track_acceleration_lagged(p, x, acc_des, dt, tilt_limit, 0.0, &Vector3::zeros())
}

/// [`track_acceleration`] for motors of time constant `motor_time_constant` (s), the attitude
/// loop slowed to keep its margin against the lag (the same loop for 0), against a known
/// angular acceleration `angular` (rad/s², body) that the torques cancel.
pub fn track_acceleration_lagged(
    p: &QuadParams,
    x: &State,
    acc_des: &Vector3<f64>,
    dt: f64,
    tilt_limit: f64,
    motor_time_constant: f64,
    angular: &Vector3<f64>,
) -> Input {
    let rot = model::rotation(x);
    let f = specific_thrust(p, acc_des, tilt_limit);
    let attitude = AttitudeLoop::new(dt, motor_time_constant);
    track_thrust(p, x, &rot, &f, &attitude, angular)
}

/// The gains of the attitude loop of [`track_acceleration_lagged`] for a control period and a
/// motor time constant, computed once for the many steps of a rollout.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct AttitudeLoop {
    k_att: f64,
    k_rate: f64,
}

impl AttitudeLoop {
    /// The loop for the control period `dt` (s) and motors of time constant
    /// `motor_time_constant` (s; 0: instant).
    pub(crate) fn new(dt: f64, motor_time_constant: f64) -> Self {
        let pole = if motor_time_constant > 0.0 {
            0.5f64.powf(dt / (0.05 + LAG_SLOWDOWN * motor_time_constant))
        } else {
            attitude_pole(dt)
        };
        let (k_att, k_rate) = attitude_gains(dt, pole);
        AttitudeLoop { k_att, k_rate }
    }
}

/// Motor inputs that give the specific thrust `f` (m/s², world): the thrust axis turned toward
/// it by the attitude loop `attitude`, the collective its projection on
/// the current axis; `rot` is `x`'s rotation.
#[inline(always)]
pub(crate) fn track_thrust(
    p: &QuadParams,
    x: &State,
    rot: &Matrix3<f64>,
    f: &Vector3<f64>,
    attitude: &AttitudeLoop,
    angular: &Vector3<f64>,
) -> Input {
    let n = rot.column(2).into_owned();
    let fnorm = f.norm();
    let n_des = f / fnorm;
    // Collective: the projection of the requested specific force on the current axis.
    let proj = f.dot(&n).max(0.0);
    let sum_u = p.mass * proj / p.k_thrust;
    track_axis(p, x, rot, &n_des, sum_u, attitude, angular)
}

/// Motor inputs that turn the thrust axis toward the unit vector `n_des` (world) by the
/// attitude loop `attitude`, no yaw rate, at the collective `sum_u`
/// (input units, as far as the torques leave room for it); `rot` is `x`'s rotation.
#[inline(always)]
pub(crate) fn track_axis(
    p: &QuadParams,
    x: &State,
    rot: &Matrix3<f64>,
    n_des: &Vector3<f64>,
    sum_u: f64,
    attitude: &AttitudeLoop,
    angular: &Vector3<f64>,
) -> Input {
    let n = rot.column(2).into_owned();
    let w = model::rate_body(x);
    // Attitude error as a rotation vector (world), then in the body frame.
    let cross = n.cross(n_des);
    let sin = cross.norm();
    let cos = n.dot(n_des);
    let angle = sin.atan2(cos);
    let err_world = if sin > 1e-12 {
        cross * (angle / sin)
    } else if cos < 0.0 {
        // Upside down: rotate about the body x axis.
        rot.column(0) * std::f64::consts::PI
    } else {
        Vector3::zeros()
    };
    let err_body = rot.transpose() * err_world;
    let AttitudeLoop { k_att, k_rate } = *attitude;
    let alpha = Vector3::new(
        k_att * err_body[0] - k_rate * w[0],
        k_att * err_body[1] - k_rate * w[1],
        -k_rate * w[2],
    ) - angular;
    mix(p, sum_u, &torques_for(p, &w, &alpha))
}
