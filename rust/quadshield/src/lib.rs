//! quadshield engine: batched quadrotor simulation, a linear MPC baseline and an exponential-CBF
//! safety shield. No Python in this crate; the bindings (`quadshield-py`) only convert.
//!
//! One concept per module:
//! - [`model`]: the 13-state rigid-body model, its control-affine split and RK4;
//! - [`QuadParams`] (`params`): the vehicle; [`EnvSettings`] (`settings`): a batch's episodes;
//! - `scenario`: the reference circle, spheres and random obstacle fields;
//! - [`disturbance`]: the plant's effects (wind, drag, motors, errors, noise, delay), off by default;
//! - [`action`]: the action modes (motors, collective thrust and body rates) and their inner loop;
//! - [`observation`]: the documented observation layout and its options;
//! - [`Batch`] (`batch`): N vehicles stepped in parallel with rayon;
//! - [`airspace`]: vehicles sharing one arena, their separations and starts;
//! - [`barrier`]: the barrier functions and their exact Lie derivatives;
//! - [`qp`]: the shield's small QPs, the dense solver and the Clarabel glue;
//! - [`shield`]: the safety filter;
//! - `tracking`: the motor mixer and the acceleration tracker the shield's backup flies;
//! - [`mpc`]: the MPC baseline;
//! - [`schema`]: how every settings struct is declared once (keys, types, defaults, ranges, docs);
//! - [`snapshot`]: a batch as plain data and bytes, restored bit for bit (pickling, resuming);
//! - `simd`: the one AVX2 dispatch; `threads`: the worker pools; `rng`: per-vehicle streams.
//!
//! Frames and units: positions in the world frame N (m, z up), velocities and rates in the body
//! frame B, quaternions scalar first (body → world), motor inputs in input units (N for kT = 1).

#![warn(missing_docs)]

pub mod action;
pub mod airspace;
pub mod barrier;
mod batch;
pub mod disturbance;
mod error;
pub mod model;
pub mod mpc;
pub mod observation;
mod params;
pub mod qp;
mod rng;
mod scenario;
pub mod schema;
mod settings;
pub mod shield;
mod simd;
pub mod snapshot;
#[cfg(feature = "testing")]
pub mod testing;
mod threads;
mod tracking;

pub use action::{Action, ActionMode, ActionSettings};
pub use barrier::{Barrier, BarrierEval, Kinematics};
pub use batch::{Batch, StepReport, Vehicle, MAX_ENVS};
pub use disturbance::{DisturbanceSettings, Plant};
pub use error::{Error, Result};
pub use model::{Input, State, INPUT_DIM, STATE_DIM};
pub use mpc::{
    Avoid, Mpc, MpcController, MpcMode, MpcOutput, MpcSettings, MpcStats, MpcStatus, QpExport,
    SparseCsc, TerminalCost,
};
pub use params::QuadParams;
pub use rng::Rng;
pub use scenario::{
    CircleReference, GoalSettings, Leg, ObstacleField, Obstacles, Path, Reference, Sphere,
    SwapSettings, Task, GOAL_TRIES, MAX_OBSTACLES,
};
pub use schema::{FieldSpec, Settings, Value};
pub use settings::{Autoreset, EnvSettings, RewardSettings};
pub use shield::{
    InfeasibleMode, Shield, ShieldReport, ShieldSettings, ShieldSolver, ShieldStatus, World,
};
pub use snapshot::{Snapshot, FORMAT_VERSION as SNAPSHOT_FORMAT_VERSION};
pub use tracking::{mix, track_acceleration};
