//! The stage targets of one MPC solve: the reference along the horizon (preview mode) or the
//! current reference point at every stage (paper mode), in the error state of [`super::linear`].

use nalgebra::{SVector, Vector3};

use super::linear::{eidx, VecX, NU};
use super::settings::MpcMode;
use crate::params::QuadParams;
use crate::scenario::{Path, Sphere};

/// The obstacles the stage targets detour around (the MPC's `detour` setting): the vehicle's
/// spheres, each grown by the vehicle's radius and the detour's clearance.
#[derive(Debug, Clone, Copy)]
pub struct Avoid<'a> {
    /// The spheres.
    pub spheres: &'a [Sphere],
    /// What each sphere's radius grows by (m): the vehicle's radius and the clearance.
    pub grow: f64,
}

impl Avoid<'_> {
    /// Nothing to avoid: the targets are the reference's.
    pub const NONE: Avoid<'static> = Avoid {
        spheres: &[],
        grow: 0.0,
    };
}

/// The targets of one solve: the error-state reference of stages 0..=N and the input reference.
pub(crate) struct Targets {
    /// x̃ʳ_k for k = 0..=N (entry 0 unused by the cost).
    pub x: Vec<VecX>,
    /// ũʳ_k for k = 0..N.
    pub u: Vec<SVector<f64, NU>>,
}

/// The detour of a reference point `r` (velocity `v`, acceleration `a`) around the grown
/// spheres of `avoid`: a point inside one is moved out to its surface across the path (normal to
/// `v`), on the side of the sphere's centre away from the point, or where the path runs through
/// the centre, away from the path's centre of curvature, or else up. `None` when `r` is clear.
fn detour(avoid: &Avoid<'_>, r: [f64; 3], v: [f64; 3], a: [f64; 3]) -> Option<[f64; 3]> {
    let mut p = Vector3::from(r);
    let (v, a) = (Vector3::from(v), Vector3::from(a));
    let along_v = v.try_normalize(1e-9);
    let mut moved = false;
    for s in avoid.spheres {
        let c = Vector3::from(s.center);
        let rho = s.radius + avoid.grow;
        let d = p - c;
        if d.norm() >= rho {
            continue;
        }
        let (along, across) = match along_v {
            Some(u) => (d.dot(&u), d - u * d.dot(&u)),
            None => (0.0, d),
        };
        let side = across
            .try_normalize(1e-6)
            .or_else(|| along_v.and_then(|u| (-(a - u * a.dot(&u))).try_normalize(1e-9)))
            .unwrap_or(Vector3::z());
        let base = along_v.map_or(c, |u| c + u * along);
        p = base + side * (rho * rho - along * along).max(0.0).sqrt();
        moved = true;
    }
    moved.then(|| p.into())
}

/// The reference's position, velocity and acceleration at `t`, detoured around `avoid` (the
/// velocity and the acceleration of a detoured point by central differences over `h`).
fn course(
    reference: &dyn Path,
    avoid: &Avoid<'_>,
    t: f64,
    h: f64,
) -> ([f64; 3], [f64; 3], [f64; 3]) {
    let plain = |t: f64| {
        (
            reference.position(t),
            reference.velocity(t),
            reference.acceleration(t),
        )
    };
    let (r, v, a) = plain(t);
    if avoid.spheres.is_empty() {
        return (r, v, a);
    }
    // Each point detoured (Some) or not, with the reference's own position.
    let at = |t: f64| {
        let (r, v, a) = plain(t);
        (detour(avoid, r, v, a), r)
    };
    let (before, here, after) = (at(t - h), at(t), at(t + h));
    if before.0.is_none() && here.0.is_none() && after.0.is_none() {
        return (r, v, a);
    }
    let pos = |(moved, r): (Option<[f64; 3]>, [f64; 3])| Vector3::from(moved.unwrap_or(r));
    let (p0, p1, p2) = (pos(before), pos(here), pos(after));
    let vel = (p2 - p0) / (2.0 * h);
    let acc = (p2 - 2.0 * p1 + p0) / (h * h);
    (p1.into(), vel.into(), acc.into())
}

/// The stage targets of one solve.
pub(crate) fn targets(
    mode: MpcMode,
    horizon: usize,
    p: &QuadParams,
    t: f64,
    dt: f64,
    reference: &dyn Path,
    avoid: &Avoid<'_>,
) -> Targets {
    let mut x = Vec::with_capacity(horizon + 1);
    let mut u = Vec::with_capacity(horizon);
    match mode {
        MpcMode::Paper => {
            let r = course(reference, avoid, t, dt).0;
            let mut v = VecX::zeros();
            v.fixed_rows_mut::<3>(eidx::POS).copy_from_slice(&r);
            x.resize(horizon + 1, v);
            u.resize(horizon, SVector::<f64, NU>::zeros());
        }
        MpcMode::Preview => {
            for k in 0..=horizon {
                let tk = t + k as f64 * dt;
                let (r, vel, acc) = course(reference, avoid, tk, dt);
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::{CircleReference, Path};

    const PAPER_SPHERE: [Sphere; 1] = [Sphere {
        center: [0.0, 1.0, 2.0],
        radius: 0.5,
    }];

    fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
        Vector3::from(a).metric_distance(&Vector3::from(b))
    }

    /// Without obstacles to avoid the targets are the reference's, bit for bit.
    #[test]
    fn nothing_to_avoid_leaves_the_reference() {
        let reference = CircleReference::default();
        let off = Avoid {
            spheres: &[],
            grow: 1.0,
        };
        for k in 0..1000 {
            let t = 0.05 * k as f64;
            let (r, v, a) = course(&reference, &off, t, 0.05);
            assert_eq!(r, reference.position(t));
            assert_eq!(v, reference.velocity(t));
            assert_eq!(a, reference.acceleration(t));
        }
    }

    /// The paper's circle runs through its sphere's centre: the detour keeps every target at the
    /// grown radius or beyond, leaves the targets already clear where they are, goes round the
    /// outside of the circle (away from its centre), and moves by no more than a step's worth
    /// from one control period to the next (no jump where the circle enters the sphere).
    #[test]
    fn the_detour_goes_round_the_outside_of_the_paper_circle() {
        let reference = CircleReference::default();
        let grow = 1.0;
        let avoid = Avoid {
            spheres: &PAPER_SPHERE,
            grow,
        };
        let rho = PAPER_SPHERE[0].radius + grow;
        let c = PAPER_SPHERE[0].center;
        let dt = 0.05;
        let mut last: Option<[f64; 3]> = None;
        let mut moved = 0;
        for k in 0..1000 {
            let t = dt * k as f64;
            let r = course(&reference, &avoid, t, dt).0;
            let plain = reference.position(t);
            assert!(dist(r, c) >= rho - 1e-9, "t = {t}: {r:?} inside");
            if dist(plain, c) >= rho {
                assert_eq!(r, plain, "t = {t}: a clear target moved");
            } else {
                moved += 1;
                assert!(r[2] == plain[2], "t = {t}: the detour left the plane");
            }
            if let Some(p) = last {
                assert!(dist(r, p) < 0.05, "t = {t}: a jump of {} m", dist(r, p));
            }
            last = Some(r);
        }
        // The sphere covers a good part of the circle, and its centre's point is detoured to
        // the far side of the sphere from the circle's centre.
        assert!(moved > 300, "{moved}");
        let top = course(&reference, &avoid, reference.period / 4.0, dt).0;
        assert!(dist(top, [0.0, 1.0 + rho, 2.0]) < 1e-9, "{top:?}");
    }

    /// A path straight through a sphere's centre has no side of its own: the detour goes over.
    #[test]
    fn a_path_through_the_centre_goes_over() {
        let avoid = Avoid {
            spheres: &PAPER_SPHERE,
            grow: 0.0,
        };
        let r = detour(&avoid, [0.0, 1.0, 2.0], [1.0, 0.0, 0.0], [0.0; 3]).unwrap();
        assert!(dist(r, [0.0, 1.0, 2.5]) < 1e-12, "{r:?}");
        assert!(detour(&avoid, [0.0, 1.0, 2.6], [1.0, 0.0, 0.0], [0.0; 3]).is_none());
    }
}
