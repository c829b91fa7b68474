//! Linear MPC on the hover linearisation, solved with Clarabel, batched (the formulation is in
//! `docs/mpc.md`).
//!
//! One concept per module:
//! - [`linear`]: the 12-dim error state, the hover linearisation, its exact zero-order-hold
//!   discretisation at the control period and the Riccati terminal weight;
//! - `settings`: [`MpcSettings`], a preset per [`MpcMode`];
//! - `targets`: the stage targets of one solve from the reference, detoured round the obstacles
//!   with the `detour` setting ([`Avoid`]);
//! - `problem`: the sparse, stage-interleaved QP (dynamics as zero-cone rows, motor limits as
//!   non-negative rows) with a fixed sparsity pattern, and the per-vehicle [`SparseCsc`] data;
//! - `riccati`: the unconstrained optimum (a Riccati recursion), exact when no limit binds;
//! - `solver`: the reused Clarabel solver (per step only `q` and `b` change, and P, A when a
//!   vehicle's parameters differ from the last ones the solver held);
//! - `controller`: one solve with its fallback, [`MpcController`] for one vehicle at a time;
//! - [`Mpc`] (here): a pool of solvers, one per worker thread, over the vehicles of a [`Batch`]
//!   with rayon. Results are bit-identical for any number of threads and any assignment of
//!   vehicles to solvers.
//!
//! **Modes.** [`MpcMode::Paper`] reproduces the reference implementation: every stage tracks the
//! *current* reference point `[r_ref(t), 0, 0, 0]`. [`MpcMode::Preview`] (the default) tracks the
//! reference along the horizon, stage k aiming at `r_ref(t + k·dt)`, the reference velocity and
//! the level-flight attitude that produces the reference acceleration.
//!
//! **Fallback.** A solve that ends in any status other than `Solved` is reported
//! ([`MpcStatus`], per vehicle) and counted. If Clarabel reports `AlmostSolved` with a finite
//! first input, that input (reduced accuracy) is applied; otherwise, and for a non-finite state,
//! the hover input `m g / (4 kT)` is applied. Inputs are always clipped to `[u_min, u_max]`.

mod controller;
pub mod linear;
mod problem;
mod riccati;
mod settings;
mod solver;
mod targets;

use std::sync::{Arc, Mutex};

use rayon::prelude::*;

use crate::action::ActionMode;
use crate::batch::{Batch, Vehicle};
use crate::error::{Error, Result};
use crate::model::State;
use crate::params::QuadParams;
use crate::schema::Settings;
use crate::settings::EnvSettings;

use controller::{solve_one, PlantCache};
pub use controller::{MpcController, MpcOutput, MpcStats, MpcStatus, QpExport};
pub use problem::SparseCsc;
use problem::{Plant, Weights};
pub use settings::{MpcMode, MpcSettings, TerminalCost};
use solver::QpSolver;
pub use targets::Avoid;

/// What the targets of vehicle `v` detour around: its obstacles grown by the environment's
/// vehicle radius and the `detour` clearance, or nothing when the setting is off.
fn avoid<'a>(settings: &MpcSettings, env: &EnvSettings, v: &'a Vehicle) -> Avoid<'a> {
    match settings.detour {
        Some(c) => Avoid {
            spheres: &v.obstacles,
            grow: env.vehicle_radius + c,
        },
        None => Avoid::NONE,
    }
}

/// One solver slot of the pool (created on first use, always from the canonical data).
type Slot = Mutex<Option<QpSolver>>;

struct PoolState {
    cache: PlantCache,
    slots: Vec<Slot>,
}

/// The MPC over all the vehicles of a batch: one reused solver per worker thread, rayon over the
/// vehicles. The solvers are built for the batch's nominal parameters and control period (rebuilt
/// if a batch with others is given); per-vehicle parameters (domain randomisation) are handled
/// through a cache of plants.
pub struct Mpc {
    settings: MpcSettings,
    weights: Weights,
    pool: Option<rayon::ThreadPool>,
    state: Option<PoolState>,
    stats: MpcStats,
    plants: Vec<Arc<Plant>>,
}

impl Mpc {
    /// `num_threads`: `None` uses rayon's global pool, `Some(n)` a pool of its own with n threads
    /// (results are bit-identical either way).
    pub fn new(settings: MpcSettings, num_threads: Option<usize>) -> Result<Self> {
        settings.validate()?;
        let pool = crate::threads::pool(num_threads)?;
        Ok(Mpc {
            weights: Weights::of(&settings),
            settings,
            pool,
            state: None,
            stats: MpcStats::default(),
            plants: Vec::new(),
        })
    }

    /// The settings.
    pub fn settings(&self) -> &MpcSettings {
        &self.settings
    }
    /// The counters since creation or the last [`Mpc::reset_stats`].
    pub fn stats(&self) -> MpcStats {
        self.stats
    }
    /// Zeroes the counters.
    pub fn reset_stats(&mut self) {
        self.stats = MpcStats::default();
    }
    /// Worker threads the batched solve uses.
    pub fn num_threads(&self) -> usize {
        match &self.pool {
            Some(p) => p.current_num_threads(),
            None => rayon::current_num_threads(),
        }
    }

    fn prepare(&mut self, nominal: &QuadParams, dt: f64) -> Result<()> {
        let fresh = match &self.state {
            Some(s) => s.cache.nominal.params != *nominal || s.cache.dt != dt,
            None => true,
        };
        if fresh {
            let cache = PlantCache::new(&self.weights, nominal, dt)?;
            let slots = (0..self.num_threads().max(1))
                .map(|_| Mutex::new(None))
                .collect();
            self.state = Some(PoolState { cache, slots });
        }
        Ok(())
    }

    /// Solves for every vehicle of `batch` (what its controllers know of it, [`Vehicle::known`]:
    /// the observed state and the nominal parameters unless `privileged`; episode times
    /// `steps · dt` and the batch's reference) and writes one output per vehicle.
    pub fn compute(&mut self, batch: &Batch, out: &mut [MpcOutput]) -> Result<()> {
        let n = batch.len();
        if out.len() != n {
            return Err(Error::shape(
                "out",
                format!("{n}"),
                format!("{}", out.len()),
            ));
        }
        let s = batch.settings();
        if s.action.action_mode != ActionMode::Motors {
            return Err(Error::invalid(
                "action_mode",
                format!(
                    "the MPC's actions are motor inputs: give it an env with action_mode='motors', \
                     got '{}'",
                    s.action.action_mode.name()
                ),
            ));
        }
        let dt = s.dt;
        self.prepare(&s.params, dt)?;
        let state = self.state.as_mut().expect("prepared");
        self.plants.clear();
        for v in batch.vehicles() {
            let pl = state.cache.get(&self.weights, v.known(s.privileged).0)?;
            self.plants.push(pl);
        }
        let state = self.state.as_ref().expect("prepared");
        let (settings, w, plants) = (&self.settings, &self.weights, &self.plants);
        let nominal = &state.cache.nominal;
        let vehicles = batch.vehicles();
        let slots = &state.slots;
        let work = |slot: usize, i: usize, o: &mut MpcOutput| -> Result<()> {
            let mut guard = slots[slot % slots.len()]
                .lock()
                .unwrap_or_else(|e| e.into_inner());
            if guard.is_none() {
                *guard = Some(QpSolver::new(w, nominal)?);
            }
            let solver = guard.as_mut().expect("created");
            let v = &vehicles[i];
            *o = solve_one(
                settings,
                w,
                solver,
                &plants[i],
                v.known(s.privileged).1,
                v.steps as f64 * dt,
                dt,
                &v.reference,
                &avoid(settings, s, v),
                false,
            );
            Ok(())
        };
        if n == 1 || self.num_threads() == 1 {
            for (i, o) in out.iter_mut().enumerate() {
                work(0, i, o)?;
            }
        } else {
            let mut run = || {
                out.par_iter_mut()
                    .enumerate()
                    .try_for_each(|(i, o)| work(rayon::current_thread_index().unwrap_or(0), i, o))
            };
            match &self.pool {
                Some(p) => p.install(run)?,
                None => run()?,
            }
        }
        for o in out.iter() {
            self.stats.record(o);
        }
        Ok(())
    }

    /// The QP of vehicle `index` of `batch` (optionally at another state and time) as the engine
    /// solves it, with the engine's solution. Does not change the counters.
    pub fn export_qp(
        &mut self,
        batch: &Batch,
        index: usize,
        state: Option<&State>,
        time: Option<f64>,
    ) -> Result<QpExport> {
        let v = batch.vehicles().get(index).ok_or_else(|| {
            Error::invalid(
                "index",
                format!("must be below {}, got {index}", batch.len()),
            )
        })?;
        let s = batch.settings();
        let (p, known) = v.known(s.privileged);
        let x = state.copied().unwrap_or(*known);
        let t = time.unwrap_or(v.steps as f64 * s.dt);
        let mut c = MpcController::new(self.settings.clone(), &s.params, s.dt)?;
        c.export_qp(&x, p, t, &v.reference, &avoid(&self.settings, s, v))
    }
}
