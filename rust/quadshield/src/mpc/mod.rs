//! Linear MPC on the hover linearisation (DESIGN.md §2, §4), solved with Clarabel, batched.
//!
//! - [`linear`]: the 12-dim error state, the hover linearisation, its exact zero-order-hold
//!   discretisation at the control period and the Riccati terminal weight.
//! - The QP (sparse, stage-interleaved states and inputs, dynamics as zero-cone rows, motor limits
//!   as non-negative rows; see `qp.rs`) is built once per solver with a fixed sparsity pattern; per
//!   step only `q` and `b` change (and P, A when a vehicle's parameters differ from the last one
//!   the solver held).
//! - [`MpcController`]: one solver, for one vehicle at a time. [`Mpc`]: a pool of solvers, one per
//!   worker thread, over the vehicles of a [`Batch`] with rayon. Results are bit-identical for any
//!   number of threads and any assignment of vehicles to solvers.
//!
//! **Modes.** [`MpcMode::Paper`] reproduces the reference implementation: every stage tracks the
//! *current* reference point `[r_ref(t), 0, 0, 0]`. [`MpcMode::Preview`] (the default) tracks the
//! reference along the horizon, stage k aiming at `r_ref(t + k·dt)`, the reference velocity and the
//! level-flight attitude that produces the reference acceleration.
//!
//! **Model.** Error state `[r, φ, v_body, ω]` (φ: vector part of the quaternion with a
//! non-negative scalar part), input `u − u_hover`, exact zero-order-hold discretisation at the
//! control period (matrix exponential), per vehicle parameters.
//!
//! **Solving.** With [`MpcSettings::unconstrained_first`] (default) the unconstrained optimum is
//! computed first by a Riccati recursion (µs); when every predicted input lies within the motor
//! limits it *is* the QP's optimum and Clarabel is skipped. Otherwise Clarabel solves the QP
//! (tolerance 1e-10 by default: at 1e-8 its solution can be 1e-5 away from the exact optimum on
//! far-off states; 1e-10 costs about one more iteration).
//!
//! **Fallback.** A solve that ends in any status other than `Solved` is reported
//! ([`MpcStatus`], per vehicle) and counted. If Clarabel reports `AlmostSolved` with a finite
//! first input, that input (reduced accuracy) is applied; otherwise, and for a non-finite state,
//! the hover input `m g / (4 kT)` is applied. Inputs are always clipped to `[u_min, u_max]`.

pub mod linear;
mod lq;
mod qp;

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use clarabel::solver::SolverStatus;
use nalgebra::SVector;
use rayon::prelude::*;

use crate::batch::Batch;
use crate::error::{positive, Error, Result};
use crate::model::{Input, State, INPUT_DIM};
use crate::params::QuadParams;
use crate::scenario::CircleReference;

use linear::{error_state, VecX, NU, NX};
pub use qp::SparseCsc;
use qp::{Plant, QpSolver, Targets, Terminal, Weights};

/// Which reference the stages of the horizon track.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MpcMode {
    /// The paper's reference implementation: every stage tracks the current reference point.
    Paper,
    /// The reference along the horizon (position, velocity and the attitude of its acceleration).
    Preview,
}

/// The terminal weight `Q_f` on the last predicted state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TerminalCost {
    /// The solution of the discrete algebraic Riccati equation of (A_d, B_d, Q, R): the cost-to-go
    /// of the unconstrained infinite-horizon LQR, computed per vehicle parameters.
    Riccati,
    /// `Q_f = f · Q`.
    StageMultiple(f64),
}

/// Settings of the MPC. The motor limits come from each vehicle's [`QuadParams`].
///
/// Error-state order of `q_diag`: position (3, m), attitude error φ (3, vector part of the
/// quaternion, ≈ half the angle in rad), body velocity (3, m/s), body rate (3, rad/s). `r_diag` is
/// per motor, on the deviation from hover. The stage cost is
/// `q_scale · Σ_i q_diag[i] (x̃_i − x̃ʳ_i)² + Σ_j r_diag[j] ũ_j²`.
#[derive(Debug, Clone, PartialEq)]
pub struct MpcSettings {
    pub mode: MpcMode,
    /// Prediction horizon N in control periods (1..=500).
    pub horizon: usize,
    /// Relative state weights (12, each > 0).
    pub q_diag: [f64; NX],
    /// Scale of the state weight (> 0): Q = q_scale · diag(q_diag).
    pub q_scale: f64,
    /// Input weights (4, each > 0): R = diag(r_diag).
    pub r_diag: [f64; NU],
    pub terminal: TerminalCost,
    /// Clarabel iteration limit (1..=1000).
    pub max_iter: u32,
    /// Clarabel's absolute/relative gap and feasibility tolerance (in (0, 1e-3]). Default 1e-10:
    /// measured against an exact active-set solve, 1e-8 leaves errors up to 4e-5 in the solution
    /// on far-off states, 1e-10 below 3e-7, for about one more iteration.
    pub tolerance: f64,
    /// First compute the unconstrained optimum (Riccati recursion, a few µs); when it satisfies
    /// every motor limit over the horizon it is the QP's exact optimum and Clarabel is skipped.
    /// `false`: Clarabel solves every step.
    pub unconstrained_first: bool,
}

impl Default for MpcSettings {
    /// [`MpcSettings::preview`].
    fn default() -> Self {
        MpcSettings::preview()
    }
}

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
        }
    }

    /// The default: preview tracking over 1 s (N = 20) with the Riccati cost-to-go as terminal
    /// weight. Tuned by measurement on the paper circle from the paper's start (on the ground,
    /// 2 m below the reference): any of the weights tried tracks the circle to ≤ 10 µm RMSE after
    /// the climb (the reference velocity and acceleration are fed forward), so the choice is
    /// about the climb: it settles within 2 cm after 2.5 s with the motors at their limit, a
    /// body-rate weight of 0.1 keeps the tilt under 3° on the way (6° with 0.001, 40° with a
    /// velocity weight of 1), and N = 10 settles later (3.5 s) with 16° of tilt. The overall
    /// scale barely matters (R ≪ Q): 1e4.
    pub fn preview() -> Self {
        MpcSettings {
            mode: MpcMode::Preview,
            horizon: 20,
            q_diag: [
                1.0, 1.0, 1.0, // position
                0.1, 0.1, 0.1, // attitude
                0.1, 0.1, 0.1, // velocity
                0.1, 0.1, 0.1, // body rate
            ],
            q_scale: 1e4,
            r_diag: [1.0; NU],
            terminal: TerminalCost::Riccati,
            max_iter: 100,
            tolerance: 1e-10,
            unconstrained_first: true,
        }
    }

    /// The preset of a mode.
    pub fn for_mode(mode: MpcMode) -> Self {
        match mode {
            MpcMode::Paper => MpcSettings::paper(),
            MpcMode::Preview => MpcSettings::preview(),
        }
    }

    /// Checks every field; the error names the offending field.
    pub fn validate(&self) -> Result<()> {
        if self.horizon == 0 || self.horizon > 500 {
            return Err(Error::invalid(
                "horizon",
                format!("expected an integer in 1..=500, got {}", self.horizon),
            ));
        }
        for (i, &v) in self.q_diag.iter().enumerate() {
            positive(&format!("q_diag[{i}]"), v)?;
        }
        positive("q_scale", self.q_scale)?;
        for (i, &v) in self.r_diag.iter().enumerate() {
            positive(&format!("r_diag[{i}]"), v)?;
        }
        if let TerminalCost::StageMultiple(f) = self.terminal {
            if !(f.is_finite() && f >= 0.0) {
                return Err(Error::invalid(
                    "terminal",
                    format!("a multiple of Q must be a finite number >= 0, got {f}"),
                ));
            }
        }
        if self.max_iter == 0 || self.max_iter > 1000 {
            return Err(Error::invalid(
                "max_iter",
                format!("expected an integer in 1..=1000, got {}", self.max_iter),
            ));
        }
        if !(self.tolerance.is_finite() && self.tolerance > 0.0 && self.tolerance <= 1e-3) {
            return Err(Error::invalid(
                "tolerance",
                format!("expected a number in (0, 1e-3], got {}", self.tolerance),
            ));
        }
        Ok(())
    }

    fn weights(&self) -> Weights {
        Weights {
            horizon: self.horizon,
            q: VecX::from_column_slice(&self.q_diag) * self.q_scale,
            r: SVector::<f64, NU>::from_column_slice(&self.r_diag),
            terminal: match self.terminal {
                TerminalCost::Riccati => Terminal::Riccati,
                TerminalCost::StageMultiple(f) => Terminal::StageMultiple(f),
            },
            max_iter: self.max_iter,
            tolerance: self.tolerance,
        }
    }
}

/// Outcome of one MPC solve (a code per vehicle; only `Solved` is a success).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u8)]
pub enum MpcStatus {
    #[default]
    Solved = 0,
    /// Reduced accuracy; its first input is applied (fallback 1).
    AlmostSolved = 1,
    MaxIterations = 2,
    MaxTime = 3,
    NumericalError = 4,
    InsufficientProgress = 5,
    /// (Almost) primal or dual infeasible: cannot happen for this QP (its inputs are only boxed),
    /// kept for completeness.
    Infeasible = 6,
    /// The vehicle's state is not finite: nothing was solved.
    InvalidState = 7,
    /// Any other solver outcome.
    Other = 8,
}

impl MpcStatus {
    /// The numeric code (as in the Python `status` arrays).
    pub fn code(self) -> u8 {
        self as u8
    }
    pub fn is_solved(self) -> bool {
        self == MpcStatus::Solved
    }
    fn of(s: SolverStatus) -> Self {
        match s {
            SolverStatus::Solved => MpcStatus::Solved,
            SolverStatus::AlmostSolved => MpcStatus::AlmostSolved,
            SolverStatus::MaxIterations => MpcStatus::MaxIterations,
            SolverStatus::MaxTime => MpcStatus::MaxTime,
            SolverStatus::NumericalError => MpcStatus::NumericalError,
            SolverStatus::InsufficientProgress => MpcStatus::InsufficientProgress,
            SolverStatus::PrimalInfeasible
            | SolverStatus::DualInfeasible
            | SolverStatus::AlmostPrimalInfeasible
            | SolverStatus::AlmostDualInfeasible => MpcStatus::Infeasible,
            _ => MpcStatus::Other,
        }
    }
}

/// The MPC's answer for one vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MpcOutput {
    /// Motor inputs to apply (within `[u_min, u_max]`; the fallback where not `Solved`).
    pub input: Input,
    pub status: MpcStatus,
    /// Interior-point iterations of the solve (0 when Clarabel did not run).
    pub iterations: u32,
    /// Whether Clarabel ran (false: the unconstrained optimum satisfied the limits).
    pub used_clarabel: bool,
}

impl MpcOutput {
    /// The normalised action in [−1, 1]^4 (see [`QuadParams::input_to_action`]).
    pub fn action(&self, p: &QuadParams) -> [f32; INPUT_DIM] {
        self.input
            .map(|u| p.input_to_action(u).clamp(-1.0, 1.0) as f32)
    }
}

/// Counters of an [`Mpc`] or [`MpcController`] since creation (or the last reset).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct MpcStats {
    /// Solves attempted.
    pub solves: u64,
    /// Solves that did not end `Solved` (each one applied the fallback).
    pub not_solved: u64,
    /// Solves where Clarabel ran.
    pub clarabel_solves: u64,
}

/// One QP exactly as the engine solves it, and the engine's solution (for independent checks).
///
/// `min ½ zᵀ P z + qᵀ z  s.t.  A z + s = b`, s in `{0}^zero_rows × R₊^nonneg_rows` (Clarabel's
/// form). Layout of z and of the rows: see the engine's `mpc/qp.rs`; `z[0..4]` is the first input
/// minus the hover input.
#[derive(Debug, Clone, PartialEq)]
pub struct QpExport {
    /// P (n×n), upper triangle.
    pub p: SparseCsc,
    pub q: Vec<f64>,
    /// A (m×n).
    pub a: SparseCsc,
    pub b: Vec<f64>,
    pub zero_rows: usize,
    pub nonneg_rows: usize,
    /// The engine's primal solution z (n).
    pub primal: Vec<f64>,
    /// The engine's dual solution y (m).
    pub dual: Vec<f64>,
    /// The engine's slacks s (m).
    pub slack: Vec<f64>,
    /// The hover input added to z[0..4] to give the motor inputs.
    pub u_hover: f64,
    /// What the controller applies for this vehicle (possibly from the unconstrained optimum).
    pub output: MpcOutput,
    /// Status and iterations of the Clarabel solve that produced `primal`, `dual`, `slack`.
    pub clarabel_status: MpcStatus,
    pub clarabel_iterations: u32,
}

impl MpcStats {
    fn record(&mut self, o: &MpcOutput) {
        self.solves += 1;
        self.not_solved += u64::from(!o.status.is_solved());
        self.clarabel_solves += u64::from(o.used_clarabel);
    }
}

type ParamsKey = [u64; 10];

fn key_of(p: &QuadParams) -> ParamsKey {
    [
        p.mass.to_bits(),
        p.arm_length.to_bits(),
        p.k_thrust.to_bits(),
        p.k_moment.to_bits(),
        p.inertia[0].to_bits(),
        p.inertia[1].to_bits(),
        p.inertia[2].to_bits(),
        p.gravity.to_bits(),
        p.motor_min.to_bits(),
        p.motor_max.to_bits(),
    ]
}

/// Plants (discrete model, terminal weight, P and A values) per distinct vehicle parameters.
struct PlantCache {
    dt: f64,
    nominal: Arc<Plant>,
    plants: HashMap<ParamsKey, Arc<Plant>>,
}

/// Distinct parameter sets kept before the cache is emptied (domain randomisation makes one per
/// vehicle and episode).
const MAX_CACHED_PLANTS: usize = 512;

impl PlantCache {
    fn new(w: &Weights, nominal: &QuadParams, dt: f64) -> Result<Self> {
        positive("dt", dt)?;
        let nominal = Arc::new(Plant::new(nominal, dt, w)?);
        let mut plants = HashMap::new();
        plants.insert(key_of(&nominal.params), nominal.clone());
        Ok(PlantCache {
            dt,
            nominal,
            plants,
        })
    }

    fn get(&mut self, w: &Weights, p: &QuadParams) -> Result<Arc<Plant>> {
        let key = key_of(p);
        if let Some(pl) = self.plants.get(&key) {
            return Ok(pl.clone());
        }
        if self.plants.len() >= MAX_CACHED_PLANTS {
            self.plants.clear();
            self.plants
                .insert(key_of(&self.nominal.params), self.nominal.clone());
        }
        let pl = Arc::new(Plant::new(p, self.dt, w)?);
        self.plants.insert(key, pl.clone());
        Ok(pl)
    }
}

/// Reference acceleration of the circle at time `t` (world frame, m/s²).
fn circle_acceleration(c: &CircleReference, t: f64) -> [f64; 3] {
    let p = c.position(t);
    let w = std::f64::consts::TAU / c.period;
    [
        -w * w * (p[0] - c.center[0]),
        -w * w * (p[1] - c.center[1]),
        0.0,
    ]
}

/// The stage targets of one solve.
fn targets(
    mode: MpcMode,
    horizon: usize,
    p: &QuadParams,
    t: f64,
    dt: f64,
    reference: &CircleReference,
) -> Targets {
    let mut x = Vec::with_capacity(horizon + 1);
    let mut u = Vec::with_capacity(horizon);
    match mode {
        MpcMode::Paper => {
            let r = reference.position(t);
            let mut v = VecX::zeros();
            v.fixed_rows_mut::<3>(linear::eidx::POS).copy_from_slice(&r);
            x.resize(horizon + 1, v);
            u.resize(horizon, SVector::<f64, NU>::zeros());
        }
        MpcMode::Preview => {
            for k in 0..=horizon {
                let tk = t + k as f64 * dt;
                let r = reference.position(tk);
                let vel = reference.velocity(tk);
                let acc = circle_acceleration(reference, tk);
                let mut v = VecX::zeros();
                v.fixed_rows_mut::<3>(linear::eidx::POS).copy_from_slice(&r);
                v.fixed_rows_mut::<3>(linear::eidx::VEL)
                    .copy_from_slice(&vel);
                if p.gravity > 0.0 {
                    // Level-flight tilt of the acceleration (v̇_x = 2g φ_y, v̇_y = −2g φ_x).
                    v[linear::eidx::ATT] = -acc[1] / (2.0 * p.gravity);
                    v[linear::eidx::ATT + 1] = acc[0] / (2.0 * p.gravity);
                }
                x.push(v);
                if k < horizon {
                    let du = p.mass * acc[2] / (4.0 * p.k_thrust);
                    u.push(SVector::<f64, NU>::from_element(du));
                }
            }
        }
    }
    Targets { x, u }
}

fn hover_fallback(p: &QuadParams) -> Input {
    [p.hover_input().clamp(p.motor_min, p.motor_max); INPUT_DIM]
}

/// Solves for one vehicle (the unconstrained optimum first when the settings allow and
/// `force_clarabel` is false, else or then Clarabel) and applies the fallback.
#[allow(clippy::too_many_arguments)]
fn solve_one(
    settings: &MpcSettings,
    w: &Weights,
    solver: &mut QpSolver,
    plant: &Arc<Plant>,
    x: &State,
    t: f64,
    dt: f64,
    reference: &CircleReference,
    force_clarabel: bool,
) -> MpcOutput {
    let p = &plant.params;
    if !x.iter().all(|v| v.is_finite()) || !t.is_finite() {
        return MpcOutput {
            input: hover_fallback(p),
            status: MpcStatus::InvalidState,
            iterations: 0,
            used_clarabel: false,
        };
    }
    let e0 = error_state(x);
    let tg = targets(settings.mode, w.horizon, p, t, dt, reference);
    if settings.unconstrained_first && !force_clarabel {
        let QpSolver { lq_u, lq_x, .. } = solver;
        lq::solve(
            &plant.lq,
            &plant.model,
            &w.q,
            &plant.q_terminal,
            &e0,
            &tg,
            lq_u,
            lq_x,
        );
        let lo = p.motor_min - plant.u_hover;
        let hi = p.motor_max - plant.u_hover;
        if lq_u.iter().all(|u| u.iter().all(|&v| v >= lo && v <= hi)) {
            return MpcOutput {
                input: std::array::from_fn(|j| plant.u_hover + lq_u[0][j]),
                status: MpcStatus::Solved,
                iterations: 0,
                used_clarabel: false,
            };
        }
    }
    {
        let QpSolver { q, b, .. } = solver;
        qp::fill_vectors(w, plant, &e0, &tg, q, b);
    }
    let sol = solver.solve(plant);
    let status = MpcStatus::of(sol.status);
    let first = [sol.x[0], sol.x[1], sol.x[2], sol.x[3]];
    let usable = matches!(status, MpcStatus::Solved | MpcStatus::AlmostSolved)
        && first.iter().all(|v| v.is_finite());
    let input = if usable {
        first.map(|du| (plant.u_hover + du).clamp(p.motor_min, p.motor_max))
    } else {
        hover_fallback(p)
    };
    MpcOutput {
        input,
        status,
        iterations: sol.iterations,
        used_clarabel: true,
    }
}

/// The MPC for one vehicle at a time, with one reused solver.
pub struct MpcController {
    settings: MpcSettings,
    weights: Weights,
    cache: PlantCache,
    solver: QpSolver,
    stats: MpcStats,
}

impl MpcController {
    /// `nominal`: the parameters the solver is built (and scaled) for; vehicles with other
    /// parameters are handled too. `dt`: the control period (s).
    pub fn new(settings: MpcSettings, nominal: &QuadParams, dt: f64) -> Result<Self> {
        settings.validate()?;
        let weights = settings.weights();
        let cache = PlantCache::new(&weights, nominal, dt)?;
        let solver = QpSolver::new(&weights, &cache.nominal)?;
        Ok(MpcController {
            settings,
            weights,
            cache,
            solver,
            stats: MpcStats::default(),
        })
    }

    pub fn settings(&self) -> &MpcSettings {
        &self.settings
    }
    pub fn dt(&self) -> f64 {
        self.cache.dt
    }
    pub fn stats(&self) -> MpcStats {
        self.stats
    }

    /// The inputs for a vehicle with parameters `params` in state `x` at episode time `t` (s).
    pub fn solve(
        &mut self,
        x: &State,
        params: &QuadParams,
        t: f64,
        reference: &CircleReference,
    ) -> Result<MpcOutput> {
        let plant = self.cache.get(&self.weights, params)?;
        let out = solve_one(
            &self.settings,
            &self.weights,
            &mut self.solver,
            &plant,
            x,
            t,
            self.cache.dt,
            reference,
            false,
        );
        self.stats.record(&out);
        Ok(out)
    }

    /// Like [`MpcController::solve`], and returns the QP and the solver's full solution.
    pub fn export_qp(
        &mut self,
        x: &State,
        params: &QuadParams,
        t: f64,
        reference: &CircleReference,
    ) -> Result<QpExport> {
        let output = self.solve(x, params, t, reference)?;
        let plant = self.cache.get(&self.weights, params)?;
        // The full solution always comes from Clarabel (the same QP, so the same optimum).
        let full = solve_one(
            &self.settings,
            &self.weights,
            &mut self.solver,
            &plant,
            x,
            t,
            self.cache.dt,
            reference,
            true,
        );
        let n_h = self.weights.horizon;
        let sol = &self.solver;
        let (primal, dual, slack) = sol.solution();
        Ok(QpExport {
            p: plant.p.clone(),
            q: sol.q.clone(),
            a: plant.a.clone(),
            b: sol.b.clone(),
            zero_rows: NX * n_h,
            nonneg_rows: 2 * NU * n_h,
            primal: primal.to_vec(),
            dual: dual.to_vec(),
            slack: slack.to_vec(),
            u_hover: plant.u_hover,
            output,
            clarabel_status: full.status,
            clarabel_iterations: full.iterations,
        })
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
            weights: settings.weights(),
            settings,
            pool,
            state: None,
            stats: MpcStats::default(),
            plants: Vec::new(),
        })
    }

    pub fn settings(&self) -> &MpcSettings {
        &self.settings
    }
    pub fn stats(&self) -> MpcStats {
        self.stats
    }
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

    /// Solves for every vehicle of `batch` (its true states, own parameters, episode times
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
        let dt = s.dt;
        self.prepare(&s.params, dt)?;
        let state = self.state.as_mut().expect("prepared");
        self.plants.clear();
        for v in batch.vehicles() {
            let pl = state.cache.get(&self.weights, &v.params)?;
            self.plants.push(pl);
        }
        let state = self.state.as_ref().expect("prepared");
        let (settings, w, plants) = (&self.settings, &self.weights, &self.plants);
        let nominal = &state.cache.nominal;
        let reference = &s.reference;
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
                &v.state,
                v.steps as f64 * dt,
                dt,
                reference,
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
        let x = state.copied().unwrap_or(v.state);
        let t = time.unwrap_or(v.steps as f64 * s.dt);
        let mut c = MpcController::new(self.settings.clone(), &s.params, s.dt)?;
        c.export_qp(&x, &v.params, t, &s.reference)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::state_at_rest;
    use crate::rng::Rng;

    fn random_state(rng: &mut Rng, spread: f64) -> State {
        let mut x = state_at_rest([
            rng.range(-1.5, 1.5),
            rng.range(-1.5, 1.5),
            rng.range(1.0, 3.0),
        ]);
        for v in &mut x[4..7] {
            *v = spread * rng.range(-0.2, 0.2);
        }
        crate::model::normalize_quaternion(&mut x);
        for v in &mut x[7..13] {
            *v = spread * rng.range(-0.5, 0.5);
        }
        x
    }

    #[test]
    fn settings_validation_names_the_field() {
        assert!(MpcSettings::default().validate().is_ok());
        assert!(MpcSettings::paper().validate().is_ok());
        let bad = |s: MpcSettings, name: &str| {
            let e = s.validate().unwrap_err().to_string();
            assert!(e.contains(&format!("`{name}`")), "{e}");
            assert!(Mpc::new(s, None).is_err());
        };
        let d = MpcSettings::default;
        bad(MpcSettings { horizon: 0, ..d() }, "horizon");
        bad(
            MpcSettings {
                horizon: 501,
                ..d()
            },
            "horizon",
        );
        let mut q = d().q_diag;
        q[4] = 0.0;
        bad(MpcSettings { q_diag: q, ..d() }, "q_diag[4]");
        q[4] = f64::NAN;
        bad(MpcSettings { q_diag: q, ..d() }, "q_diag[4]");
        bad(
            MpcSettings {
                q_scale: -1.0,
                ..d()
            },
            "q_scale",
        );
        bad(
            MpcSettings {
                r_diag: [1.0, 1.0, 0.0, 1.0],
                ..d()
            },
            "r_diag[2]",
        );
        bad(
            MpcSettings {
                terminal: TerminalCost::StageMultiple(-1.0),
                ..d()
            },
            "terminal",
        );
        bad(MpcSettings { max_iter: 0, ..d() }, "max_iter");
        bad(
            MpcSettings {
                tolerance: 0.0,
                ..d()
            },
            "tolerance",
        );
        bad(
            MpcSettings {
                tolerance: 0.1,
                ..d()
            },
            "tolerance",
        );
        assert!(MpcController::new(d(), &QuadParams::default(), 0.0).is_err());
    }

    #[test]
    fn unconstrained_shortcut_matches_clarabel() {
        let p = QuadParams::default();
        let reference = CircleReference::default();
        let mut rng = Rng::new(7);
        for settings in [MpcSettings::preview(), MpcSettings::paper()] {
            let mut c = MpcController::new(settings.clone(), &p, 0.05).unwrap();
            let mut shortcuts = 0;
            for i in 0..40 {
                let t = rng.range(0.0, 50.0);
                let mut x = random_state(&mut rng, if i % 2 == 0 { 0.02 } else { 1.0 });
                if i % 2 == 0 {
                    // Near the reference: the limits are inactive.
                    let r = reference.position(t);
                    for a in 0..3 {
                        x[a] = r[a] + rng.range(-0.02, 0.02);
                    }
                }
                let fast = c.solve(&x, &p, t, &reference).unwrap();
                let full = c.export_qp(&x, &p, t, &reference).unwrap();
                assert_eq!(full.output, fast);
                assert!(
                    full.output.status.is_solved(),
                    "{:?} {:?} i={i}",
                    settings.mode,
                    full.output
                );
                let zu: Vec<f64> = full.primal[..4].iter().map(|v| v + full.u_hover).collect();
                for j in 0..4 {
                    assert!(
                        (zu[j].clamp(p.motor_min, p.motor_max) - fast.input[j]).abs() < 1e-6,
                        "{:?}: {zu:?} vs {:?}",
                        settings.mode,
                        fast.input
                    );
                }
                shortcuts += usize::from(!fast.used_clarabel);
            }
            // Both paths were exercised.
            assert!(
                shortcuts > 0 && shortcuts < 40,
                "{:?}: {shortcuts}",
                settings.mode
            );
        }
    }

    #[test]
    fn any_solver_gives_bit_identical_results() {
        // A solver that has held other vehicles (other parameters, other states) answers exactly as
        // a fresh one: the solve depends only on its data.
        let nominal = QuadParams::default();
        let other = QuadParams {
            mass: 0.6,
            inertia: [0.0025, 0.0021, 0.0043],
            ..nominal
        }
        .with_paper_motor_limits();
        let reference = CircleReference::default();
        let settings = MpcSettings {
            unconstrained_first: false,
            ..MpcSettings::preview()
        };
        let mut rng = Rng::new(3);
        let mut used = MpcController::new(settings.clone(), &nominal, 0.05).unwrap();
        for k in 0..30 {
            let x = random_state(&mut rng, 1.0);
            let t = rng.range(0.0, 50.0);
            let params = if k % 3 == 0 { other } else { nominal };
            let mut fresh = MpcController::new(settings.clone(), &nominal, 0.05).unwrap();
            let a = fresh.solve(&x, &params, t, &reference).unwrap();
            let b = used.solve(&x, &params, t, &reference).unwrap();
            assert!(a.used_clarabel);
            assert_eq!(a.input.map(f64::to_bits), b.input.map(f64::to_bits));
            assert_eq!(a, b);
        }
    }

    #[test]
    fn non_finite_state_gets_the_hover_fallback() {
        let p = QuadParams::default();
        let mut c = MpcController::new(MpcSettings::default(), &p, 0.05).unwrap();
        let mut x = state_at_rest([0.0, 0.0, 1.0]);
        x[8] = f64::NAN;
        let o = c.solve(&x, &p, 0.0, &CircleReference::default()).unwrap();
        assert_eq!(o.status, MpcStatus::InvalidState);
        assert_eq!(o.input, [p.hover_input(); 4]);
        assert_eq!(c.stats().not_solved, 1);
    }
}
