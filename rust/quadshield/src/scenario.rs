//! What the vehicles fly: the reference trajectory and the obstacles.

use crate::error::{Error, Result};
use crate::rng::Rng;
use crate::schema::{choice, settings, type_error, Range, Setting, SettingsCheck, Value};

/// A spherical obstacle in the world frame N.
///
/// As a setting it is written `{"center": (x, y, z), "radius": r}` or `((x, y, z), r)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sphere {
    /// Centre in N (m).
    pub center: [f64; 3],
    /// Radius (m), > 0.
    pub radius: f64,
}

impl Sphere {
    /// `count` spheres drawn from `rng` for the unit tests: centres in ±3 m horizontally and
    /// `z` (m) vertically, radii in `radius` (m).
    #[cfg(test)]
    pub(crate) fn draw(
        rng: &mut crate::rng::Rng,
        count: usize,
        z: (f64, f64),
        radius: (f64, f64),
    ) -> Vec<Sphere> {
        (0..count)
            .map(|_| Sphere {
                center: [
                    rng.range(-3.0, 3.0),
                    rng.range(-3.0, 3.0),
                    rng.range(z.0, z.1),
                ],
                radius: rng.range(radius.0, radius.1),
            })
            .collect()
    }

    /// Checks the centre (finite) and the radius (> 0); errors name `name.center[i]` or
    /// `name.radius`.
    pub fn validate(&self, name: &str) -> Result<()> {
        self.center
            .check(&format!("{name}.center"), &Range::Finite)?;
        Range::Positive.check_f64(&format!("{name}.radius"), self.radius)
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

impl Setting for Sphere {
    fn py_type() -> String {
        "_Sphere".into()
    }
    fn to_value(&self) -> Value {
        Value::Map(vec![
            ("center".into(), self.center.to_value()),
            ("radius".into(), Value::Float(self.radius)),
        ])
    }
    fn read(&mut self, key: &str, v: &Value) -> Result<()> {
        match v {
            Value::Map(items) => {
                let (mut center, mut radius) = (None, None);
                for (k, val) in items {
                    match k.as_str() {
                        "center" => {
                            let mut c = [0.0; 3];
                            c.read(&format!("{key}.center"), val)?;
                            center = Some(c);
                        }
                        "radius" => {
                            let mut r = 0.0;
                            r.read(&format!("{key}.radius"), val)?;
                            radius = Some(r);
                        }
                        other => {
                            return Err(Error::UnknownKey {
                                noun: "field".into(),
                                name: format!("{key}.{other}"),
                                expected: "center, radius".into(),
                            })
                        }
                    }
                }
                match (center, radius) {
                    (Some(center), Some(radius)) => {
                        *self = Sphere { center, radius };
                        Ok(())
                    }
                    _ => Err(Error::invalid(key, "needs both `center` and `radius`")),
                }
            }
            Value::List(items) if items.len() == 2 => {
                self.center.read(&format!("{key}.center"), &items[0])?;
                self.radius.read(&format!("{key}.radius"), &items[1])
            }
            _ => Err(type_error(
                key,
                "a sphere: {'center': (x, y, z), 'radius': r} or ((x, y, z), r)",
                v,
            )),
        }
    }
    fn check(&self, key: &str, _range: &Range) -> Result<()> {
        self.validate(key)
    }
}

settings! {
    /// Horizontal circle flown at constant speed, counter-clockwise seen from above:
    /// `r_ref(t) = c + R [cos φ(t), sin φ(t), 0] + [0, 0, z]`, `φ(t) = φ0 + 2π t / T`.
    /// The default is the paper's circle: radius 1 m about the origin at z = 2 m, one revolution
    /// in 50 s.
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub struct CircleReference: "reference", "field" {
        /// Centre (x, y) in N (m).
        center: [f64; 2] = [0.0, 0.0], range = Range::Finite;
        /// Radius R (m).
        radius: f64 = 1.0, range = Range::NonNegative;
        /// Altitude z (m).
        altitude: f64 = 2.0, range = Range::Finite;
        /// Period T of one revolution (s).
        period: f64 = 50.0, range = Range::Positive;
        /// Phase φ0 at t = 0 (rad).
        phase: f64 = 0.0, range = Range::Finite;
    }
}

impl SettingsCheck for CircleReference {}

impl CircleReference {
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

/// A reference trajectory `r_ref(t)` in N: what a vehicle tracks.
pub trait Path {
    /// Position and velocity (m, m/s) at time `t` (s).
    fn position_velocity(&self, t: f64) -> ([f64; 3], [f64; 3]);
    /// Position (m) at time `t` (s).
    fn position(&self, t: f64) -> [f64; 3];
    /// Velocity (m/s) at time `t` (s).
    fn velocity(&self, t: f64) -> [f64; 3];
    /// Acceleration (m/s²) at time `t` (s).
    fn acceleration(&self, t: f64) -> [f64; 3];
}

impl Path for CircleReference {
    #[inline]
    fn position_velocity(&self, t: f64) -> ([f64; 3], [f64; 3]) {
        CircleReference::position_velocity(self, t)
    }
    #[inline]
    fn position(&self, t: f64) -> [f64; 3] {
        CircleReference::position(self, t)
    }
    #[inline]
    fn velocity(&self, t: f64) -> [f64; 3] {
        CircleReference::velocity(self, t)
    }
    fn acceleration(&self, t: f64) -> [f64; 3] {
        let p = CircleReference::position(self, t);
        let w = std::f64::consts::TAU / self.period;
        [
            -w * w * (p[0] - self.center[0]),
            -w * w * (p[1] - self.center[1]),
            0.0,
        ]
    }
}

/// A straight leg: from `from` to `to` at constant speed over `duration` s, then held at `to`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Leg {
    /// Where it starts (m, N).
    pub from: [f64; 3],
    /// Where it ends and holds (m, N).
    pub to: [f64; 3],
    /// Time (s) from `from` to `to`, > 0.
    pub duration: f64,
}

impl Path for Leg {
    #[inline]
    fn position_velocity(&self, t: f64) -> ([f64; 3], [f64; 3]) {
        (self.position(t), self.velocity(t))
    }
    #[inline]
    fn position(&self, t: f64) -> [f64; 3] {
        let s = (t / self.duration).clamp(0.0, 1.0);
        std::array::from_fn(|k| self.from[k] + s * (self.to[k] - self.from[k]))
    }
    #[inline]
    fn velocity(&self, t: f64) -> [f64; 3] {
        if (0.0..self.duration).contains(&t) {
            std::array::from_fn(|k| (self.to[k] - self.from[k]) / self.duration)
        } else {
            [0.0; 3]
        }
    }
    fn acceleration(&self, _t: f64) -> [f64; 3] {
        [0.0; 3]
    }
}

/// What one vehicle of a batch tracks: the settings' circle, or (the swap) a leg of its own.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Reference {
    /// The reference circle (`reference` of the settings).
    Circle(CircleReference),
    /// A straight leg (the swap's, [`SwapSettings`]).
    Leg(Leg),
}

impl Default for Reference {
    fn default() -> Self {
        Reference::Circle(CircleReference::default())
    }
}

choice! {
    /// What the vehicles of a batch fly.
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    pub enum Task {
        /// The reference circle, from `start_position` (the paper's task).
        Circle = "circle",
        /// The antipodal swap of each airspace (`swap`).
        Swap = "swap",
        /// A goal point of its own per vehicle, drawn at each reset (`goals`).
        Goals = "goals",
    }
}

impl Path for Reference {
    #[inline]
    fn position_velocity(&self, t: f64) -> ([f64; 3], [f64; 3]) {
        match self {
            Reference::Circle(c) => Path::position_velocity(c, t),
            Reference::Leg(l) => l.position_velocity(t),
        }
    }
    #[inline]
    fn position(&self, t: f64) -> [f64; 3] {
        match self {
            Reference::Circle(c) => Path::position(c, t),
            Reference::Leg(l) => l.position(t),
        }
    }
    #[inline]
    fn velocity(&self, t: f64) -> [f64; 3] {
        match self {
            Reference::Circle(c) => Path::velocity(c, t),
            Reference::Leg(l) => l.velocity(t),
        }
    }
    fn acceleration(&self, t: f64) -> [f64; 3] {
        match self {
            Reference::Circle(c) => c.acceleration(t),
            Reference::Leg(l) => l.acceleration(t),
        }
    }
}

settings! {
    /// The antipodal swap (`task="swap"`), the multi-robot barrier papers' test: the K vehicles of
    /// an airspace start evenly on a horizontal circle, vehicle j of it at the angle `phase + 2πj/K`,
    /// level and at rest; each one's reference runs straight to the opposite point of the circle in
    /// `duration` s and holds there.
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub struct SwapSettings: "swap", "field" {
        /// Centre (x, y) in N (m).
        center: [f64; 2] = [0.0, 0.0], range = Range::Finite;
        /// Radius (m) of the circle of starts.
        radius: f64 = 3.0, range = Range::Positive;
        /// Altitude z (m) of the starts and the goals.
        altitude: f64 = 2.0, range = Range::Finite;
        /// Time (s) each reference takes to its opposite point.
        duration: f64 = 10.0, range = Range::Positive;
        /// Angle (rad) of the first vehicle's start.
        phase: f64 = 0.0, range = Range::Finite;
    }
}

impl SettingsCheck for SwapSettings {}

impl SwapSettings {
    /// The leg of vehicle `slot` of an airspace of `k`.
    pub fn leg(&self, slot: usize, k: usize) -> Leg {
        let a = self.phase + std::f64::consts::TAU * slot as f64 / k as f64;
        let (s, c) = a.sin_cos();
        let at = |sign: f64| {
            [
                self.center[0] + sign * self.radius * c,
                self.center[1] + sign * self.radius * s,
                self.altitude,
            ]
        };
        Leg {
            from: at(1.0),
            to: at(-1.0),
            duration: self.duration,
        }
    }
}

settings! {
    /// Random goals (`task="goals"`, `quadshield/Airspace-v0`): at each reset a vehicle draws a
    /// goal uniformly in the box `low`..`high` from its own stream, at least `separation` from
    /// every sphere's surface (vehicle radius included) and, in a shared airspace, from the goals
    /// of its airspace's other vehicles (at most [`GOAL_TRIES`] draws, then the last is kept); its
    /// reference runs straight from its start to the goal at `speed` and holds there.
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub struct GoalSettings: "goals", "field" {
        /// Least corner (x, y, z) of the box of goals (m, N).
        low: [f64; 3] = [-4.0, -4.0, 1.0], range = Range::Finite;
        /// Greatest corner (x, y, z) of the box of goals (m, N).
        high: [f64; 3] = [4.0, 4.0, 3.0], range = Range::Finite;
        /// Speed (m/s) of the reference from the start to the goal.
        speed: f64 = 1.0, range = Range::Positive;
        /// Least distance (m) of a goal to another goal of its airspace and to a sphere's surface.
        separation: f64 = 1.0, range = Range::NonNegative;
    }
}

impl SettingsCheck for GoalSettings {
    fn check_fields(&self, prefix: &str) -> Result<()> {
        if (0..3).any(|k| self.high[k] < self.low[k]) {
            return Err(Error::invalid(
                format!("{prefix}high"),
                format!(
                    "must be at least `low` on every axis, got low {:?} and high {:?}",
                    self.low, self.high
                ),
            ));
        }
        Ok(())
    }
}

/// Goal draws tried per reset before the last one is kept (see [`GoalSettings`]).
pub const GOAL_TRIES: usize = 64;

impl GoalSettings {
    /// A goal drawn from `rng` that passes `ok` (the first of [`GOAL_TRIES`] draws that does,
    /// else the last).
    pub fn draw(&self, rng: &mut Rng, ok: impl Fn(&[f64; 3]) -> bool) -> [f64; 3] {
        let mut g = self.low;
        for _ in 0..GOAL_TRIES {
            g = std::array::from_fn(|k| rng.range(self.low[k], self.high[k]));
            if ok(&g) {
                break;
            }
        }
        g
    }

    /// The leg from `start` to `goal` at this speed (at least `dt` long).
    pub fn leg(&self, start: [f64; 3], goal: [f64; 3], dt: f64) -> Leg {
        let d = (0..3)
            .map(|k| (goal[k] - start[k]).powi(2))
            .sum::<f64>()
            .sqrt();
        Leg {
            from: start,
            to: goal,
            duration: (d / self.speed).max(dt),
        }
    }
}

/// Largest number of spheres one vehicle may have.
pub const MAX_OBSTACLES: usize = 64;

settings! {
    /// How random obstacle fields are drawn, per vehicle and per episode, from the vehicle's
    /// stream.
    ///
    /// Each sphere's centre lies on the reference circle at a uniformly random phase in
    /// `[phase_min, phase_max]` turns, moved radially and vertically by up to `jitter` (m); its
    /// radius is uniform in `[radius_min, radius_max]`. A sphere whose surface comes closer than
    /// `start_clearance` to the start position or to the reference's starting point is drawn
    /// again (at most 100 times, then dropped).
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub struct ObstacleField: "obstacle_field", "field" {
        /// Fewest spheres per field.
        count_min: usize = 1, range = Range::at_least(0);
        /// Most spheres per field.
        count_max: usize = 4, range = Range::Count { lo: 0, hi: MAX_OBSTACLES };
        /// Smallest sphere radius (m).
        radius_min: f64 = 0.2, range = Range::Positive;
        /// Largest sphere radius (m).
        radius_max: f64 = 0.45, range = Range::Positive;
        /// Largest radial and vertical offset of a centre from the circle (m).
        jitter: f64 = 0.2, range = Range::NonNegative;
        /// Earliest phase of a centre along the circle (turns).
        phase_min: f64 = 0.12, range = Range::Finite;
        /// Latest phase of a centre along the circle (turns).
        phase_max: f64 = 0.95, range = Range::Finite;
        /// Smallest distance (m) from a surface to the start and to the reference's first point.
        start_clearance: f64 = 0.3, range = Range::NonNegative;
    }
}

impl SettingsCheck for ObstacleField {
    fn check_fields(&self, prefix: &str) -> Result<()> {
        let ordered = |lo: &str, hi: &str, ok: bool, detail: String| {
            if ok {
                Ok(())
            } else {
                Err(Error::invalid(
                    format!("{prefix}{lo}"),
                    format!("must be <= {hi}{detail}"),
                ))
            }
        };
        ordered(
            "count_min",
            "count_max",
            self.count_min <= self.count_max,
            format!(" ({} > {})", self.count_min, self.count_max),
        )?;
        ordered(
            "radius_min",
            "radius_max",
            self.radius_min <= self.radius_max,
            String::new(),
        )?;
        ordered(
            "phase_min",
            "phase_max",
            self.phase_min <= self.phase_max,
            String::new(),
        )
    }
}

impl ObstacleField {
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

/// Checks a list of spheres (at most [`MAX_OBSTACLES`], each valid); errors name `key[i]`.
pub fn validate_spheres(key: &str, spheres: &[Sphere]) -> Result<()> {
    if spheres.len() > MAX_OBSTACLES {
        return Err(Error::invalid(
            key,
            format!("at most {MAX_OBSTACLES} spheres, got {}", spheres.len()),
        ));
    }
    for (i, s) in spheres.iter().enumerate() {
        s.validate(&format!("{key}[{i}]"))?;
    }
    Ok(())
}

/// Where a vehicle's obstacles come from at each reset.
///
/// As a setting: a list of spheres (`[]` for none) or the string `"random"`.
#[derive(Debug, Clone, PartialEq)]
pub enum Obstacles {
    /// The same spheres for every vehicle and episode (possibly none).
    Fixed(Vec<Sphere>),
    /// A fresh random field per vehicle and episode, drawn as the settings' `obstacle_field`
    /// says.
    Random,
}

impl Obstacles {
    /// The paper's single sphere: centre (0, 1, 2), radius 0.5.
    pub fn paper() -> Self {
        Obstacles::Fixed(vec![Sphere {
            center: [0.0, 1.0, 2.0],
            radius: 0.5,
        }])
    }
}

impl Setting for Obstacles {
    fn py_type() -> String {
        "Literal[\"random\"] | Sequence[_Sphere]".into()
    }
    fn to_value(&self) -> Value {
        match self {
            Obstacles::Fixed(spheres) => {
                Value::List(spheres.iter().map(Sphere::to_value).collect())
            }
            Obstacles::Random => Value::Str("random".into()),
        }
    }
    fn read(&mut self, key: &str, v: &Value) -> Result<()> {
        *self = match v {
            Value::Str(s) if s == "random" => Obstacles::Random,
            Value::Str(s) => {
                return Err(Error::invalid(
                    key,
                    format!("must be a list of spheres or 'random', got '{s}'"),
                ))
            }
            Value::List(items) => {
                let mut spheres = vec![
                    Sphere {
                        center: [0.0; 3],
                        radius: 0.0
                    };
                    items.len()
                ];
                for (i, (s, item)) in spheres.iter_mut().zip(items).enumerate() {
                    s.read(&format!("{key}[{i}]"), item)?;
                }
                Obstacles::Fixed(spheres)
            }
            _ => return Err(type_error(key, "a list of spheres or 'random'", v)),
        };
        Ok(())
    }
    fn check(&self, key: &str, _range: &Range) -> Result<()> {
        match self {
            Obstacles::Fixed(spheres) => validate_spheres(key, spheres),
            Obstacles::Random => Ok(()),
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
