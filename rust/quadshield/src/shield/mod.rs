//! The exponential-CBF safety shield: the QP that filters any policy's motor inputs, and the
//! verification that makes it sound.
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
//! (radius + vehicle radius + margin), in a shared airspace one per nearby vehicle (each vehicle
//! of a pair taking half the pair's condition: [`World::neighbours`]), the ground, the ceiling
//! and the four walls of the arena (half-spaces), and a tilt limit. The QP is solved by the exact dense active-set solver of
//! [`crate::qp`] (default) or by Clarabel ([`ShieldSolver`]); rows that every input within the
//! motor limits satisfies are left out first. When the rows and the motor limits conflict the
//! shield solves a relaxed problem with one slack per class of rows ([`RowClass`]), or applies a
//! declared backup, and always reports it ([`ShieldStatus`], slacks).
//!
//! Then the QP's input is verified on the engine's own model (`verify`): it is applied only if
//! the state it leads to is one a backup manoeuvre brings to rest without meeting an unsafe
//! state; otherwise the manoeuvre that saves the current state flies, and a state that none
//! saves is reported `unavoidable`. The argument, its assumptions and the measurements are in
//! `docs/shield.md`, with the ablation that removes each element of the design in turn.
//!
//! The parts, one per module: [`ShieldSettings`] (`settings`), [`World`] (`world`), the rows of
//! one vehicle-step (`rows`), the QP and its relaxed twin (`problem`), the backup manoeuvres and
//! the verification ([`Verifier`], `verify`), the escape search of its last resort (`search`),
//! the [`Shield`] that puts them together (`filter`) and what it reports ([`ShieldReport`],
//! `report`).

mod estimate;
mod filter;
mod flight;
mod problem;
mod report;
mod rows;
pub mod search;
mod settings;
mod verify;
mod world;

pub use estimate::Estimates;
pub use filter::{Apart, Fallback, Shield};
pub use flight::{first_meeting, Flight};
pub use problem::{RowClass, SLACKS};
#[cfg(feature = "testing")]
pub use problem::{ShieldQp, RELAXED_DIM};
pub use report::{ShieldReport, ShieldStatus};
#[cfg(feature = "testing")]
pub use rows::RowBuilder;
pub use settings::PAIR_CANDIDATES;
pub use settings::{Gains, InfeasibleMode, ShieldSettings, ShieldSolver};
pub use verify::{Manoeuvre, Plan, Script, ShieldMemory, Verdict, Verifier, SCRIPT_KNOTS};
pub use world::{Neighbour, World};
