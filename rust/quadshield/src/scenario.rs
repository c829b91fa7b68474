//! What the vehicles fly: the reference trajectory and the obstacles (DESIGN.md §2).

use crate::error::{finite, non_negative, positive, Error, Result};
use crate::rng::Rng;

/// A spherical obstacle in the world frame N.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sphere {
    /// Centre in N (m).
    pub center: [f64; 3],
    /// Radius (m), > 0.
    pub radius: f64,
}

impl Sphere {
    pub fn validate(&self, name: &str) -> Result<()> {
        for (i, c) in self.center.iter().enumerate() {
            finite(&format!("{name}.center[{i}]"), *c)?;
        }
        positive(&format!("{name}.radius"), self.radius)
    }

    /// Signed distance from `p` to the surface (negative inside).
    #[inline]
    pub fn signed_distance(&self, p: &[f64; 3]) -> f64 {
        let d = [
            p[0] - self.center[0],
            p[1] - self.center[1],
            p[2] - self.center[2],
        ];
        (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt() - self.radius
    }
}

/// Horizontal circle flown at constant speed, counter-clockwise seen from above:
/// `r_ref(t) = c + R [cos φ(t), sin φ(t), 0] + [0, 0, z]`, `φ(t) = φ0 + 2π t / T`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CircleReference {
    /// Centre (x, y) in N (m).
    pub center: [f64; 2],
    /// Radius R (m).
    pub radius: f64,
    /// Altitude z (m).
    pub altitude: f64,
    /// Period T of one revolution (s).
    pub period: f64,
    /// Phase φ0 at t = 0 (rad).
    pub phase: f64,
}

impl Default for CircleReference {
    /// The paper's circle: radius 1 m about the origin at z = 2 m, one revolution in 50 s.
    fn default() -> Self {
        CircleReference {
            center: [0.0, 0.0],
            radius: 1.0,
            altitude: 2.0,
            period: 50.0,
            phase: 0.0,
        }
    }
}

impl CircleReference {
    pub fn validate(&self) -> Result<()> {
        finite("reference.center[0]", self.center[0])?;
        finite("reference.center[1]", self.center[1])?;
        non_negative("reference.radius", self.radius)?;
        finite("reference.altitude", self.altitude)?;
        positive("reference.period", self.period)?;
        finite("reference.phase", self.phase)
    }

    fn angle(&self, t: f64) -> f64 {
        self.phase + std::f64::consts::TAU * t / self.period
    }

    /// Reference position and velocity in N at time `t` (one `sin_cos`).
    #[inline]
    pub fn position_velocity(&self, t: f64) -> ([f64; 3], [f64; 3]) {
        let (sa, ca) = self.angle(t).sin_cos();
        let w = std::f64::consts::TAU / self.period;
        (
            [
                self.center[0] + self.radius * ca,
                self.center[1] + self.radius * sa,
                self.altitude,
            ],
            [-self.radius * w * sa, self.radius * w * ca, 0.0],
        )
    }

    /// Reference position in N at time `t` (s).
    #[inline]
    pub fn position(&self, t: f64) -> [f64; 3] {
        let a = self.angle(t);
        [
            self.center[0] + self.radius * a.cos(),
            self.center[1] + self.radius * a.sin(),
            self.altitude,
        ]
    }

    /// Reference velocity in N at time `t` (m/s).
    #[inline]
    pub fn velocity(&self, t: f64) -> [f64; 3] {
        let a = self.angle(t);
        let w = std::f64::consts::TAU / self.period;
        [-self.radius * w * a.sin(), self.radius * w * a.cos(), 0.0]
    }
}

/// How random obstacle fields are drawn, per vehicle and per episode, from the vehicle's stream.
///
/// Each sphere's centre lies on the reference circle at a uniformly random phase in
/// `[phase_min, phase_max]` turns, moved radially and vertically by up to `jitter` (m); its radius is
/// uniform in `[radius_min, radius_max]`. A sphere whose surface comes closer than `start_clearance`
/// to the start position or to the reference's starting point is drawn again.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObstacleField {
    pub count_min: usize,
    pub count_max: usize,
    pub radius_min: f64,
    pub radius_max: f64,
    pub jitter: f64,
    pub phase_min: f64,
    pub phase_max: f64,
    pub start_clearance: f64,
}

impl Default for ObstacleField {
    fn default() -> Self {
        ObstacleField {
            count_min: 1,
            count_max: 4,
            radius_min: 0.2,
            radius_max: 0.45,
            jitter: 0.2,
            phase_min: 0.12,
            phase_max: 0.95,
            start_clearance: 0.3,
        }
    }
}

/// Largest number of spheres one vehicle may have.
pub const MAX_OBSTACLES: usize = 64;

impl ObstacleField {
    pub fn validate(&self) -> Result<()> {
        if self.count_max > MAX_OBSTACLES {
            return Err(Error::invalid(
                "obstacle_field.count_max",
                format!("at most {MAX_OBSTACLES}, got {}", self.count_max),
            ));
        }
        if self.count_min > self.count_max {
            return Err(Error::invalid(
                "obstacle_field.count_min",
                format!(
                    "must be <= count_max ({} > {})",
                    self.count_min, self.count_max
                ),
            ));
        }
        positive("obstacle_field.radius_min", self.radius_min)?;
        positive("obstacle_field.radius_max", self.radius_max)?;
        if self.radius_min > self.radius_max {
            return Err(Error::invalid(
                "obstacle_field.radius_min",
                "must be <= radius_max",
            ));
        }
        non_negative("obstacle_field.jitter", self.jitter)?;
        finite("obstacle_field.phase_min", self.phase_min)?;
        finite("obstacle_field.phase_max", self.phase_max)?;
        if self.phase_min > self.phase_max {
            return Err(Error::invalid(
                "obstacle_field.phase_min",
                "must be <= phase_max",
            ));
        }
        non_negative("obstacle_field.start_clearance", self.start_clearance)
    }

    /// Draws one field into `out` (cleared first).
    pub fn sample(
        &self,
        rng: &mut Rng,
        reference: &CircleReference,
        start: &[f64; 3],
        out: &mut Vec<Sphere>,
    ) {
        out.clear();
        let count = rng.int_inclusive(self.count_min, self.count_max);
        let ref_start = reference.position(0.0);
        for _ in 0..count {
            // Rejection sampling, bounded: after 100 tries the sphere is dropped.
            for _ in 0..100 {
                let turns = rng.range(self.phase_min, self.phase_max);
                let a = reference.phase + std::f64::consts::TAU * turns;
                let dr = rng.range(-self.jitter, self.jitter);
                let dz = rng.range(-self.jitter, self.jitter);
                let radius = rng.range(self.radius_min, self.radius_max);
                let rr = reference.radius + dr;
                let s = Sphere {
                    center: [
                        reference.center[0] + rr * a.cos(),
                        reference.center[1] + rr * a.sin(),
                        reference.altitude + dz,
                    ],
                    radius,
                };
                if s.signed_distance(start) >= self.start_clearance
                    && s.signed_distance(&ref_start) >= self.start_clearance
                {
                    out.push(s);
                    break;
                }
            }
        }
    }
}

/// Where a vehicle's obstacles come from at each reset.
#[derive(Debug, Clone, PartialEq)]
pub enum Obstacles {
    /// The same spheres for every vehicle and episode (possibly none).
    Fixed(Vec<Sphere>),
    /// A fresh random field per vehicle and episode.
    Random(ObstacleField),
}

impl Obstacles {
    /// The paper's single sphere: centre (0, 1, 2), radius 0.5.
    pub fn paper() -> Self {
        Obstacles::Fixed(vec![Sphere {
            center: [0.0, 1.0, 2.0],
            radius: 0.5,
        }])
    }

    pub fn validate(&self) -> Result<()> {
        match self {
            Obstacles::Fixed(spheres) => {
                if spheres.len() > MAX_OBSTACLES {
                    return Err(Error::invalid(
                        "obstacles",
                        format!("at most {MAX_OBSTACLES} spheres, got {}", spheres.len()),
                    ));
                }
                for (i, s) in spheres.iter().enumerate() {
                    s.validate(&format!("obstacles[{i}]"))?;
                }
                Ok(())
            }
            Obstacles::Random(field) => field.validate(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn field_keeps_clear_of_start_and_is_reproducible() {
        let field = ObstacleField::default();
        let reference = CircleReference::default();
        let start = [1.0, 0.0, 0.0];
        let mut a = Vec::new();
        let mut b = Vec::new();
        for seed in 0..200 {
            field.sample(&mut Rng::new(seed), &reference, &start, &mut a);
            field.sample(&mut Rng::new(seed), &reference, &start, &mut b);
            assert_eq!(a, b);
            assert!(!a.is_empty() && a.len() <= field.count_max);
            for s in &a {
                assert!(s.signed_distance(&start) >= field.start_clearance);
                assert!(s.signed_distance(&reference.position(0.0)) >= field.start_clearance);
            }
        }
    }

    #[test]
    fn circle_velocity_is_derivative_of_position() {
        let c = CircleReference::default();
        let (t, h) = (7.3, 1e-6);
        let (p1, p0, v) = (c.position(t + h), c.position(t - h), c.velocity(t));
        for i in 0..3 {
            assert!(((p1[i] - p0[i]) / (2.0 * h) - v[i]).abs() < 1e-8);
        }
    }
}
