//! The exponential-CBF safety shield: the QP that filters any policy's motor inputs.
//!
//! For each vehicle at each control step the shield solves
//!
//! ```text
//!     min_u ½‖u − u_nom‖²   s.t.   L_f²h_i + L_gL_fh_i · u ≥ −k1 h_i − k2 ḣ_i   (every barrier i)
//!                                  |ω⁺_j(u)| ≤ ω_max,j                       (rate rows)
//!                                  u_min ≤ u ≤ u_max
//! ```
//!
//! with the exact barriers of [`crate::barrier`]: one per sphere of the vehicle's obstacles
//! (radius + vehicle radius + margin), the ground, the ceiling and the four walls of the arena
//! (half-spaces), and a tilt limit. The QP is solved by the exact dense active-set solver of
//! [`crate::qp`] (default) or by Clarabel ([`ShieldSolver`]); rows that every input within the
//! motor limits satisfies are left out first. When the rows and the motor limits conflict the
//! shield solves a relaxed problem with two slacks (position rows, and the cheaper attitude rows)
//! or applies a declared backup policy, and always reports it ([`ShieldStatus`], slack): the
//! nominal input is never passed through silently.
//!
//! Why each element of the default is there (the look-ahead point against the loss of
//! authority, the critically damped gains and margins against sampling, the tilt and rate rows,
//! the two slacks), the measurements that chose them and the ablation that defeats each one are
//! in `docs/shield.md`.
//!
//! The parts, one per module: [`ShieldSettings`] (`settings`), [`World`] (`world`), the rows of
//! one vehicle-step (`rows`), the QP and its relaxed twin (`problem`), the braking backup
//! (`backup`), the [`Shield`] that puts them together (`filter`) and what it reports
//! ([`ShieldReport`], `report`).

mod filter;
mod problem;
mod report;
mod rows;
mod settings;
mod verify;
mod world;

pub use filter::Shield;
#[cfg(feature = "testing")]
pub use problem::ShieldQp;
pub use report::{ShieldReport, ShieldStatus};
#[cfg(feature = "testing")]
pub use rows::RowBuilder;
pub use settings::{Gains, InfeasibleMode, ShieldSettings, ShieldSolver};
pub use verify::{Manoeuvre, Plan, Rollout, ShieldMemory, Verdict, Verifier};
pub use world::World;
