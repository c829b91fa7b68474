//! The MPC's settings: a preset per mode, then any key overridden.

use super::linear::{NU, NX};
use crate::error::{Error, Result};
use crate::schema::{choice, settings, type_error, Range, Setting, Settings, SettingsCheck, Value};

choice! {
    /// Which reference the stages of the horizon track.
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    pub enum MpcMode {
        /// The paper's reference implementation: every stage tracks the current reference point.
        Paper = "paper",
        /// The reference along the horizon (position, velocity and the attitude of its
        /// acceleration).
        Preview = "preview",
    }
}

/// The terminal weight `Q_f` on the last predicted state.
///
/// As a setting: `"riccati"` or a number (the multiple of Q).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TerminalCost {
    /// The solution of the discrete algebraic Riccati equation of (A_d, B_d, Q, R): the cost-to-go
    /// of the unconstrained infinite-horizon LQR, computed per vehicle parameters.
    Riccati,
    /// `Q_f = f · Q`.
    StageMultiple(f64),
}

impl Setting for TerminalCost {
    fn py_type() -> String {
        "Literal[\"riccati\"] | float".into()
    }
    fn to_value(&self) -> Value {
        match *self {
            TerminalCost::Riccati => Value::Str("riccati".into()),
            TerminalCost::StageMultiple(f) => Value::Float(f),
        }
    }
    fn read(&mut self, key: &str, v: &Value) -> Result<()> {
        *self = match v {
            Value::Str(_) => {
                crate::schema::read_choice(key, v, &[(TerminalCost::Riccati, "riccati")])?
            }
            _ => TerminalCost::StageMultiple(
                v.as_f64()
                    .ok_or_else(|| type_error(key, "'riccati' or a multiple of Q (a number)", v))?,
            ),
        };
        Ok(())
    }
    fn check(&self, key: &str, _range: &Range) -> Result<()> {
        match *self {
            TerminalCost::StageMultiple(f) if !(f.is_finite() && f >= 0.0) => Err(Error::invalid(
                key,
                format!("a multiple of Q must be a finite number >= 0, got {f}"),
            )),
            _ => Ok(()),
        }
    }
}

settings! {
    /// Settings of the MPC. The motor limits come from each vehicle's parameters.
    ///
    /// Error-state order of `q_diag`: position (3, m), attitude error φ (3, vector part of the
    /// quaternion, ≈ half the angle in rad), body velocity (3, m/s), body rate (3, rad/s).
    /// `r_diag` is per motor, on the deviation from hover. The stage cost is
    /// `q_scale · Σ_i q_diag[i] (x̃_i − x̃ʳ_i)² + Σ_j r_diag[j] ũ_j²`. `Default` is
    /// [`MpcSettings::preview`].
    #[derive(Debug, Clone, PartialEq)]
    pub struct MpcSettings: "mpc", "MPC setting" {
        /// "preview" (the reference along the horizon) or "paper" (the current point); the preset.
        mode: MpcMode = MpcMode::Preview;
        /// Prediction horizon N in control periods.
        horizon: usize = 20, range = Range::Count { lo: 1, hi: 500 };
        /// Relative state weights (12: position, attitude, body velocity, body rate).
        q_diag: [f64; NX] = [
            1.0, 1.0, 1.0, // position
            0.1, 0.1, 0.1, // attitude
            0.1, 0.1, 0.1, // velocity
            0.1, 0.1, 0.1, // body rate
        ], range = Range::Positive, broadcast = true;
        /// Scale of the state weight: Q = q_scale · diag(q_diag).
        q_scale: f64 = 1e4, range = Range::Positive;
        /// Input weights (4, per motor): R = diag(r_diag).
        r_diag: [f64; NU] = [1.0; NU], range = Range::Positive, broadcast = true;
        /// Terminal weight: "riccati" (the LQR cost-to-go) or a multiple of Q.
        terminal: TerminalCost = TerminalCost::Riccati;
        /// Clarabel iteration limit.
        max_iter: u32 = 100, range = Range::Count { lo: 1, hi: 1000 };
        /// Clarabel's gap and feasibility tolerance (1e-8 leaves errors up to 4e-5, 1e-10 < 3e-7).
        tolerance: f64 = 1e-10, range = Range::open_closed(0.0, 1e-3);
        /// Try the unconstrained optimum (Riccati, µs) first; it is exact when no limit binds.
        unconstrained_first: bool = true;
        /// Clearance (m) of the detour: stage targets closer than this to an obstacle (its radius and the vehicle's grown by it) are moved out to that distance, across the reference's path, on the side of the obstacle's centre away from the target (where the path runs through the centre: away from the path's centre of curvature, else up); None: the targets ignore the obstacles.
        detour: Option<f64> = None, range = Range::NonNegative;
        /// Linearise at the vehicle's heading: positions, velocities and targets turned by its yaw about the world's z, the yaw error to the reference's heading (0) regulated, so that a vehicle turned far in yaw (as corrections in a crowded airspace turn it) is still tracked; false: the hover linearisation at yaw 0 (the paper's).
        heading_frame: bool = false;
    }
}

impl SettingsCheck for MpcSettings {}

impl MpcSettings {
    /// The paper's controller: point tracking, horizon 50 (2.5 s at 20 Hz), Q = 1e7·I against
    /// R = I, and Q_f = Q (the paper gives no terminal weight; the stage weight is the plainest
    /// reading of its equal-weight cost).
    pub fn paper() -> Self {
        MpcSettings {
            mode: MpcMode::Paper,
            horizon: 50,
            q_diag: [1.0; NX],
            q_scale: 1e7,
            r_diag: [1.0; NU],
            terminal: TerminalCost::StageMultiple(1.0),
            max_iter: 100,
            tolerance: 1e-10,
            unconstrained_first: true,
            detour: None,
            heading_frame: false,
        }
    }

    /// The default: preview tracking over 1 s (N = 20) with the Riccati cost-to-go as terminal
    /// weight (why these weights: `docs/mpc.md`).
    pub fn preview() -> Self {
        MpcSettings::default()
    }

    /// The preset of a mode.
    pub fn for_mode(mode: MpcMode) -> Self {
        match mode {
            MpcMode::Paper => MpcSettings::paper(),
            MpcMode::Preview => MpcSettings::preview(),
        }
    }

    /// The presets of [`MpcSettings::preset`] (the modes), the default first.
    pub const PRESETS: &'static [&'static str] = &["preview", "paper"];

    /// The preset of a mode's name.
    pub fn preset(name: &str) -> Result<Self> {
        let mut mode = MpcMode::Preview;
        mode.read("preset", &Value::Str(name.to_string()))?;
        Ok(Self::for_mode(mode))
    }

    /// The preset of the map's `mode` (preview when absent) with every key of `v` applied,
    /// validated.
    pub fn from_value(v: &Value) -> Result<Self> {
        let mut mode = MpcMode::Preview;
        if let Some(m) = v.get("mode") {
            mode.read("mode", m)?;
        }
        Self::from_value_on(Self::for_mode(mode), "", v)
    }
}
