//! One MPC solve for one vehicle: the unconstrained shortcut, Clarabel, the fallback and what
//! is reported ([`MpcOutput`], [`MpcStatus`], [`MpcStats`]); [`MpcController`] holds one reused
//! solver.

use std::collections::HashMap;
use std::sync::Arc;

use clarabel::solver::SolverStatus;

use super::linear::{error_state, NU, NX};
use super::problem::{fill_vectors, Plant, SparseCsc, Weights};
use super::riccati;
use super::settings::MpcSettings;
use super::solver::QpSolver;
use super::targets::{targets, Avoid};
use crate::error::Result;
use crate::model::{Input, State, INPUT_DIM};
use crate::params::QuadParams;
use crate::scenario::Path;
use crate::schema::{Range, Settings};

/// Outcome of one MPC solve (a code per vehicle; only `Solved` is a success).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u8)]
pub enum MpcStatus {
    /// Solved to the tolerance.
    #[default]
    Solved = 0,
    /// Reduced accuracy; its first input is applied (fallback 1).
    AlmostSolved = 1,
    /// Clarabel's iteration limit.
    MaxIterations = 2,
    /// Clarabel's time limit.
    MaxTime = 3,
    /// Clarabel reported a numerical error.
    NumericalError = 4,
    /// Clarabel made insufficient progress.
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
    /// Whether the solve succeeded.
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
    /// How the solve ended.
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

/// Counters of an [`Mpc`](super::Mpc) or [`MpcController`] since creation (or the last reset).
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
/// form). Layout of z and of the rows: see the engine's `mpc/problem.rs`; `z[0..4]` is the first input
/// minus the hover input.
#[derive(Debug, Clone, PartialEq)]
pub struct QpExport {
    /// P (n×n), upper triangle.
    pub p: SparseCsc,
    /// q (n).
    pub q: Vec<f64>,
    /// A (m×n).
    pub a: SparseCsc,
    /// b (m).
    pub b: Vec<f64>,
    /// Rows of the zero cone (the dynamics), first.
    pub zero_rows: usize,
    /// Rows of the non-negative cone (the motor limits), after them.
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
    /// Iterations of that Clarabel solve.
    pub clarabel_iterations: u32,
}

impl MpcStats {
    pub(crate) fn record(&mut self, o: &MpcOutput) {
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
pub(crate) struct PlantCache {
    pub(crate) dt: f64,
    pub(crate) nominal: Arc<Plant>,
    plants: HashMap<ParamsKey, Arc<Plant>>,
}

/// Distinct parameter sets kept before the cache is emptied (domain randomisation makes one per
/// vehicle and episode).
const MAX_CACHED_PLANTS: usize = 512;

impl PlantCache {
    pub(crate) fn new(w: &Weights, nominal: &QuadParams, dt: f64) -> Result<Self> {
        Range::Positive.check_f64("dt", dt)?;
        let nominal = Arc::new(Plant::new(nominal, dt, w)?);
        let mut plants = HashMap::new();
        plants.insert(key_of(&nominal.params), nominal.clone());
        Ok(PlantCache {
            dt,
            nominal,
            plants,
        })
    }

    pub(crate) fn get(&mut self, w: &Weights, p: &QuadParams) -> Result<Arc<Plant>> {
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

fn hover_fallback(p: &QuadParams) -> Input {
    [p.hover_input().clamp(p.motor_min, p.motor_max); INPUT_DIM]
}

/// The error state of `x` and the targets `tg` in the frame turned by the vehicle's heading
/// (its yaw ψ about the world's z): positions, velocities and the targets' tilts turned by −ψ,
/// the attitude's roll and pitch those of the vehicle with its heading taken out, and its yaw
/// error ψ itself (the reference's heading is 0) as the attitude's z: the hover linearisation
/// holds at any heading.
fn in_heading_frame(
    x: &State,
    mut tg: super::targets::Targets,
) -> (super::linear::VecX, super::targets::Targets) {
    use super::linear::eidx;
    let mut e0 = error_state(x);
    // The unit quaternion with a non-negative scalar part, whose vector part is the error
    // state's attitude.
    let (qx, qy, qz) = (e0[eidx::ATT], e0[eidx::ATT + 1], e0[eidx::ATT + 2]);
    let qw = (1.0 - (qx * qx + qy * qy + qz * qz)).max(0.0).sqrt();
    let psi = (2.0 * (qw * qz + qx * qy)).atan2(1.0 - 2.0 * (qy * qy + qz * qz));
    let (s, c) = psi.sin_cos();
    let (hs, hc) = (0.5 * psi).sin_cos();
    // q' = q_z(−ψ) ⊗ q, q_z(−ψ) = (cos ψ/2, 0, 0, −sin ψ/2).
    let (aw, az) = (hc, -hs);
    let vx = aw * qx - az * qy;
    let vy = aw * qy + az * qx;
    let turn = |v: &mut [f64]| {
        let (a, b) = (v[0], v[1]);
        v[0] = c * a + s * b;
        v[1] = -s * a + c * b;
    };
    turn(&mut e0.as_mut_slice()[eidx::POS..eidx::POS + 2]);
    e0[eidx::ATT] = vx;
    e0[eidx::ATT + 1] = vy;
    e0[eidx::ATT + 2] = hs;
    for v in tg.x.iter_mut() {
        turn(&mut v.as_mut_slice()[eidx::POS..eidx::POS + 2]);
        turn(&mut v.as_mut_slice()[eidx::VEL..eidx::VEL + 2]);
        // The level-flight tilt (φx, φy) = (−a_y, a_x)/2g: (φy, −φx) turns as the acceleration.
        let mut a = [v[eidx::ATT + 1], -v[eidx::ATT]];
        turn(&mut a);
        v[eidx::ATT + 1] = a[0];
        v[eidx::ATT] = -a[1];
    }
    (e0, tg)
}

/// Solves for one vehicle (the unconstrained optimum first when the settings allow and
/// `force_clarabel` is false, else or then Clarabel) and applies the fallback.
#[allow(clippy::too_many_arguments)]
pub(crate) fn solve_one(
    settings: &MpcSettings,
    w: &Weights,
    solver: &mut QpSolver,
    plant: &Arc<Plant>,
    x: &State,
    t: f64,
    dt: f64,
    reference: &dyn Path,
    avoid: &Avoid<'_>,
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
    let tg = targets(settings.mode, w.horizon, p, t, dt, reference, avoid);
    let (e0, tg) = if settings.heading_frame {
        in_heading_frame(x, tg)
    } else {
        (error_state(x), tg)
    };
    if settings.unconstrained_first && !force_clarabel {
        let QpSolver { lq_u, lq_x, .. } = solver;
        riccati::solve(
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
        fill_vectors(w, plant, &e0, &tg, q, b);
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
        let weights = Weights::of(&settings);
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

    /// The settings.
    pub fn settings(&self) -> &MpcSettings {
        &self.settings
    }
    /// The control period (s).
    pub fn dt(&self) -> f64 {
        self.cache.dt
    }
    /// The counters since creation.
    pub fn stats(&self) -> MpcStats {
        self.stats
    }

    /// The inputs for a vehicle with parameters `params` in state `x` at episode time `t` (s);
    /// its targets go round the obstacles of `avoid` ([`Avoid::NONE`]: the reference's targets;
    /// the batched [`crate::mpc::Mpc`] builds it from the `detour` setting).
    pub fn solve(
        &mut self,
        x: &State,
        params: &QuadParams,
        t: f64,
        reference: &dyn Path,
        avoid: &Avoid<'_>,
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
            avoid,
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
        reference: &dyn Path,
        avoid: &Avoid<'_>,
    ) -> Result<QpExport> {
        let output = self.solve(x, params, t, reference, avoid)?;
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
            avoid,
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::state_at_rest;
    use crate::mpc::{Mpc, MpcStatus, TerminalCost};
    use crate::rng::Rng;
    use crate::scenario::CircleReference;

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
                let fast = c.solve(&x, &p, t, &reference, &Avoid::NONE).unwrap();
                let full = c.export_qp(&x, &p, t, &reference, &Avoid::NONE).unwrap();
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
            let a = fresh
                .solve(&x, &params, t, &reference, &Avoid::NONE)
                .unwrap();
            let b = used
                .solve(&x, &params, t, &reference, &Avoid::NONE)
                .unwrap();
            assert!(a.used_clarabel);
            assert_eq!(a.input.map(f64::to_bits), b.input.map(f64::to_bits));
            assert_eq!(a, b);
        }
    }

    /// Flies `settings` on the model for 10 s from a hover turned `yaw` (rad) about z, 1 m in x
    /// and y off a held point: the distance to it at the end and the yaw left (rad).
    fn from_a_turned_hover(settings: &MpcSettings, yaw: f64) -> (f64, f64) {
        from_a_turned_hover_for(settings, yaw, 200)
    }

    /// [`from_a_turned_hover`] for `steps` control periods of 0.05 s.
    fn from_a_turned_hover_for(settings: &MpcSettings, yaw: f64, steps: usize) -> (f64, f64) {
        let p = QuadParams::default();
        let dt = 0.05;
        let mut c = MpcController::new(settings.clone(), &p, dt).unwrap();
        let goal = [0.0, 0.0, 2.0];
        let hold = crate::scenario::Leg {
            from: goal,
            to: goal,
            duration: 1.0,
        };
        let mut x = state_at_rest([1.0, 1.0, 2.0]);
        x[3] = (0.5 * yaw).cos();
        x[6] = (0.5 * yaw).sin();
        for k in 0..steps {
            let o = c.solve(&x, &p, k as f64 * dt, &hold, &Avoid::NONE).unwrap();
            x = crate::model::step(&p, &x, &o.input, dt, 1);
        }
        let d = (0..3).map(|i| (x[i] - goal[i]).powi(2)).sum::<f64>().sqrt();
        let yaw_left =
            (2.0 * (x[3] * x[6] + x[4] * x[5])).atan2(1.0 - 2.0 * (x[5] * x[5] + x[6] * x[6]));
        (d, yaw_left)
    }

    #[test]
    fn in_the_heading_frame_a_vehicle_turned_far_in_yaw_is_still_tracked() {
        let heading = MpcSettings {
            heading_frame: true,
            ..MpcSettings::preview()
        };
        for yaw in [0.0, 0.5, 1.6, 2.6] {
            let (d, left) = from_a_turned_hover(&heading, yaw);
            assert!(
                d < 0.01 && left.abs() < 0.05,
                "yaw {yaw}: {d} m off, yaw {left} left"
            );
        }
        // Turned 150°, the hover linearisation at yaw 0 first flies away from the point (its
        // roll and pitch move the vehicle the wrong way until the yaw is back); in the heading
        // frame it is there within 1.5 s.
        let start = 2f64.sqrt();
        let (plain, _) = from_a_turned_hover_for(&MpcSettings::preview(), 2.6, 30);
        let (turned, _) = from_a_turned_hover_for(&heading, 2.6, 30);
        assert!(plain > start && turned < 0.1, "{plain} m, {turned} m");
    }

    #[test]
    fn non_finite_state_gets_the_hover_fallback() {
        let p = QuadParams::default();
        let mut c = MpcController::new(MpcSettings::default(), &p, 0.05).unwrap();
        let mut x = state_at_rest([0.0, 0.0, 1.0]);
        x[8] = f64::NAN;
        let o = c
            .solve(&x, &p, 0.0, &CircleReference::default(), &Avoid::NONE)
            .unwrap();
        assert_eq!(o.status, MpcStatus::InvalidState);
        assert_eq!(o.input, [p.hover_input(); 4]);
        assert_eq!(c.stats().not_solved, 1);
    }
}
