//! quadshield engine: batched quadrotor simulation (DESIGN.md §1–2, §5). No Python in this crate.
//!
//! - [`model`]: the 13-state rigid-body model, its control-affine split and RK4.
//! - [`scenario`]: the reference circle, spheres and random obstacle fields.
//! - [`settings`]: the validated settings of a batch.
//! - [`observation`]: the documented observation layout.
//! - [`batch`]: N vehicles stepped in parallel with rayon.

pub mod batch;
pub mod error;
pub mod model;
pub mod observation;
pub mod params;
pub mod rng;
pub mod scenario;
pub mod settings;

pub use batch::{Batch, StepReport, Vehicle};
pub use error::{Error, Result};
pub use model::{Input, State, INPUT_DIM, STATE_DIM};
pub use params::QuadParams;
pub use scenario::{CircleReference, ObstacleField, Obstacles, Sphere};
pub use settings::{Autoreset, EnvSettings, RewardSettings};
