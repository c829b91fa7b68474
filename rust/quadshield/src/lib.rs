//! quadshield engine: batched quadrotor simulation (DESIGN.md §1–2, §5). No Python in this crate.
//!
//! - [`model`]: the 13-state rigid-body model, its control-affine split and RK4.
//! - [`scenario`]: the reference circle, spheres and random obstacle fields.
//! - [`settings`]: the validated settings of a batch.
//! - [`observation`]: the documented observation layout.
//! - [`batch`]: N vehicles stepped in parallel with rayon.
//! - [`barrier`], [`dense_qp`], [`shield`]: the ECBF safety shield.

pub mod barrier;
pub mod batch;
pub mod dense_qp;
pub mod error;
pub mod model;
pub mod mpc;
pub mod observation;
pub mod params;
pub mod rng;
pub mod scenario;
pub mod settings;
pub mod shield;
mod threads;

pub use barrier::{Barrier, BarrierEval, Kinematics};
pub use batch::{Batch, StepReport, Vehicle};
pub use dense_qp::{DenseQp, QpResult, QpStatus};
pub use error::{Error, Result};
pub use model::{Input, State, INPUT_DIM, STATE_DIM};
pub use mpc::{
    Mpc, MpcController, MpcMode, MpcOutput, MpcSettings, MpcStats, MpcStatus, QpExport, SparseCsc,
    TerminalCost,
};
pub use params::QuadParams;
pub use scenario::{CircleReference, ObstacleField, Obstacles, Sphere};
pub use settings::{Autoreset, EnvSettings, RewardSettings};
pub use shield::{
    InfeasibleMode, Shield, ShieldQp, ShieldReport, ShieldSettings, ShieldSolver, ShieldStatus,
    World,
};
