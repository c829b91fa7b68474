//! What the shield did at one vehicle-step: a status and the sizes of its correction.

#[cfg(doc)]
use super::problem::RowClass;
use super::problem::SLACKS;
use super::verify::Manoeuvre;

/// What the shield did, as a code (the `shield_status` info column).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u8)]
pub enum ShieldStatus {
    /// No shield.
    #[default]
    Off = 0,
    /// The nominal input satisfied every row: passed through unchanged.
    Clear = 1,
    /// The QP was solved and changed the input.
    Corrected = 2,
    /// The rows and the motor limits conflicted: the relaxed problem was solved (slack > 0).
    Relaxed = 3,
    /// A backup manoeuvre was applied: the QP's input would have led to a state that no
    /// manoeuvre saves (the verification), or the rows and the motor limits conflicted with
    /// `on_infeasible = Backup`.
    Backup = 4,
    /// The solver failed (Clarabel error or iteration cap, on the relaxed problem too): the
    /// backup policy was applied.
    SolverFailed = 5,
    /// No backup manoeuvre saves the state, as far as the shield can tell: the one that stays
    /// safe the longest is flown (of those that meet no constraint within the horizon, the one
    /// that keeps farthest from them). Reported before any contact that follows.
    Unavoidable = 6,
}

impl ShieldStatus {
    /// Every status, in code order.
    pub const ALL: [ShieldStatus; 7] = [
        ShieldStatus::Off,
        ShieldStatus::Clear,
        ShieldStatus::Corrected,
        ShieldStatus::Relaxed,
        ShieldStatus::Backup,
        ShieldStatus::SolverFailed,
        ShieldStatus::Unavoidable,
    ];

    /// The numeric code (the `shield_status` column).
    pub fn code(self) -> u8 {
        self as u8
    }

    /// The status's name (snake case).
    pub fn name(self) -> &'static str {
        match self {
            ShieldStatus::Off => "off",
            ShieldStatus::Clear => "clear",
            ShieldStatus::Corrected => "corrected",
            ShieldStatus::Relaxed => "relaxed",
            ShieldStatus::Backup => "backup",
            ShieldStatus::SolverFailed => "solver_failed",
            ShieldStatus::Unavoidable => "unavoidable",
        }
    }
}

/// One vehicle-step of the shield.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ShieldReport {
    /// What the shield did.
    pub status: ShieldStatus,
    /// The applied input differs from the nominal by more than `intervention_tol`.
    pub intervened: bool,
    /// `‖u − u_nom‖` (input units, N when kT = 1), with `u_nom` clipped to the motor limits.
    pub correction: f64,
    /// The slacks of the relaxed problem, one per class of rows in [`RowClass`] order
    /// (collision, arena, tilt, rates), each in the units of its rows' barrier condition (0
    /// unless `status` is `Relaxed`).
    pub slacks: [f64; SLACKS],
    /// Smallest plain position barrier value at the filtered state (the state before the step),
    /// without margins or look-ahead: spheres `‖r − c‖² − (ρ + r_v)²` (m²), ground, ceiling and
    /// walls `νᵀr − d` (m); +inf if none. Negative means inside an obstacle or out of the arena.
    pub barrier_min: f64,
    /// The backup manoeuvre known to save the state after this step (with `Backup` and
    /// `Unavoidable`: the manoeuvre flown); `None` without verification or when none saves it.
    pub manoeuvre: Option<Manoeuvre>,
    /// Steps of the model the verification flew for this vehicle-step (its cost).
    pub verify_steps: u32,
    /// The robust shield's disturbance estimate (m/s², N) used at this step (0 otherwise).
    pub estimate: [f64; 3],
    /// The robust shield's angular acceleration estimate (rad/s², body) used at this step (0
    /// otherwise).
    pub angular: [f64; 3],
    /// The robust shield's margin (m) used at this step (0 otherwise).
    pub margin: f64,
    /// The robust shield's push (m/s²) used at this step (0 otherwise).
    pub push: f64,
    /// The mass (kg) of the vehicle the robust shield believes in at this step (its estimate, or
    /// the nominal mass; 0 for the plain shield).
    pub mass: f64,
}
