//! The rows of the shield QP of one vehicle-step.
//!
//! [`RowBuilder::build`] is the hot path: every barrier's row is written out for its own kind
//! (sphere, half-space, tilt, rate), with the quantities the rows share computed once per
//! vehicle-step. `RowBuilder::build_reference` (tests only) builds the same QP through the
//! generic [`Barrier::eval`] (the derivatives the tests check against finite differences of the
//! model); `tests/shield.rs` checks that the two agree to round-off.
//!
//! A row `a · u ≥ b` that every input in the motor box satisfies is left out: its minimum over
//! the box, `lo Σ a_k + (hi − lo) Σ min(a_k, 0)`, is exact. Leaving it out changes neither the
//! hard nor the relaxed problem (both keep the box hard). A row that no input in the box
//! satisfies (its maximum, `lo Σ a_k + (hi − lo) Σ max(a_k, 0)`, short of `b` by a clear margin)
//! makes the hard QP infeasible: it is recorded ([`ShieldQp::unreachable_row`]) so that the
//! filter goes to the relaxed problem without a hard solve that could only fail.

use nalgebra::Vector3;

use super::problem::{RowClass, ShieldQp, SLACKS};
use super::settings::{Gains, ShieldSettings};
use super::world::{MotorLag, Neighbour, World};
#[cfg(any(test, feature = "testing"))]
use crate::barrier::Barrier;
use crate::barrier::{lookahead_length, Kinematics};
use crate::model::{Forcing, Input, State, INPUT_DIM};
use crate::params::QuadParams;
use crate::qp::Rows;
use crate::simd::multiversion;

/// Spheres whose rows are computed together (SIMD lanes).
const SPHERE_LANES: usize = 4;

/// The minimum and the maximum of `a · u` over the motor box `lo ≤ u_k ≤ lo + span` (exact).
#[inline(always)]
fn box_range(lo: f64, span: f64, a: &[f64; INPUT_DIM]) -> (f64, f64) {
    let sum = a[0] + a[1] + a[2] + a[3];
    let neg0 = |v: f64| if v < 0.0 { v } else { 0.0 };
    let pos0 = |v: f64| if v > 0.0 { v } else { 0.0 };
    let neg = neg0(a[0]) + neg0(a[1]) + neg0(a[2]) + neg0(a[3]);
    let pos = pos0(a[0]) + pos0(a[1]) + pos0(a[2]) + pos0(a[3]);
    (lo * sum + span * neg, lo * sum + span * pos)
}

/// `min_box a · u ≥ b` (with a relative tolerance): the row holds on the whole box.
#[inline(always)]
fn redundant(min: f64, b: f64) -> bool {
    min >= b + 1e-9 * (1.0 + b.abs())
}

/// `max_box a · u < b` by a clear margin: no input within the motor limits satisfies the row, so
/// the hard QP is infeasible (no solve needed to prove it).
#[inline(always)]
fn unreachable(max: f64, b: f64) -> bool {
    max < b - 1e-6 * (1.0 + b.abs())
}

/// Appends `a · u ≥ b` unless it holds on the whole motor box; returns 1 if appended. Records
/// the first appended row that no input in the box satisfies in `unreachable_row`.
#[inline(always)]
fn push_row(
    rows: &mut Rows<INPUT_DIM>,
    unreachable_row: &mut Option<usize>,
    lo: f64,
    span: f64,
    a: [f64; INPUT_DIM],
    b: f64,
) -> usize {
    let (min, max) = box_range(lo, span, &a);
    let keep = !redundant(min, b);
    if keep {
        if unreachable_row.is_none() && unreachable(max, b) {
            *unreachable_row = Some(rows.len());
        }
        rows.push(&a, b);
    }
    keep as usize
}

/// A row `a · ū ≥ b` on the mean input over the period as a row on the command (unchanged
/// without a lag): `(1 − β) a · u ≥ b − β a · m₀` (see [`MotorLag`]).
#[inline(always)]
fn lagged_row(lag: &Option<MotorLag>, a: [f64; INPUT_DIM], b: f64) -> ([f64; INPUT_DIM], f64) {
    match lag {
        None => (a, b),
        Some(l) => {
            let am: f64 = (0..INPUT_DIM).map(|k| a[k] * l.motors[k]).sum();
            (a.map(|v| (1.0 - l.beta) * v), b - l.beta * am)
        }
    }
}

/// Largest `p · dt` of an ECBF pole p at control period dt.
///
/// Held over one control period, the critically damped condition `ḧ = −p² h − 2p ḣ` on a double
/// integrator gives the sampled loop `[h, ḣ]⁺ = A [h, ḣ]` with (a = p·dt) trace `2 − 2a − a²/2`
/// and determinant `1 − 2a + a²/2`: its eigenvalues are real for every a and both positive —
/// no mode alternates in sign — iff `a < 2 − √2 ≈ 0.586` (and from the edge of the barrier's
/// invariant set, `ḣ = −p h`, h first dips below zero between samples near a ≈ 0.9). Capping
/// a at 1/2 keeps a margin to both; the project's gains meet it at the paper's 20 Hz (the
/// tilt's pole of 10/s gives exactly 1/2 there), so they are unchanged at and below 50 ms.
pub const MAX_POLE_DT: f64 = 0.5;

/// The fastest pole (1/s) of ECBF gains `[k1, k2]`: the largest root magnitude of `s² + k2 s +
/// k1` (its real part when the roots are complex).
fn fastest_pole([k1, k2]: Gains) -> f64 {
    let disc = k2 * k2 - 4.0 * k1;
    0.5 * (k2 + disc.max(0.0).sqrt())
}

/// `gains` with both poles scaled by `σ = max_pole / p` when their fastest pole p exceeds
/// `max_pole` (`[σ² k1, σ k2]`), else unchanged.
#[inline]
pub fn capped_gains(gains: Gains, fastest_pole: f64, max_pole: f64) -> Gains {
    if fastest_pole <= max_pole {
        gains
    } else {
        let sigma = max_pole / fastest_pole;
        [sigma * sigma * gains[0], sigma * gains[1]]
    }
}

/// The fastest tilt pole (1/s) the vehicle's torque can follow: at the edge of its invariant set
/// (`ḣ = −p h`) the critically damped tilt condition asks an angular deceleration of about
/// `p² θ` at tilt θ ≤ θ_max; keeping it within half the roll/pitch authority
/// `α_max = ℓ kT (u_max − u_min) / J` (the other half left to the position rows) gives
/// `p ≤ √(α_max / (2 θ_max))`. For the paper's vehicle (α_max ≈ 149 rad/s², θ_max = 30°) that is
/// 11.9/s, above the default's 10/s: the cap binds for heavier or slower-turning vehicles.
pub fn tilt_authority_pole(p: &QuadParams, tilt_max: f64) -> f64 {
    let alpha =
        p.arm_length * p.k_thrust * (p.motor_max - p.motor_min) / p.inertia[0].max(p.inertia[1]);
    (alpha / (2.0 * tilt_max)).sqrt()
}

/// The barriers of a shield: its settings with the constants derived from them, and the row
/// builds of one vehicle-step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RowBuilder {
    pub(crate) settings: ShieldSettings,
    /// `cos θ_max` (or −1 without a tilt limit).
    cos_tilt: f64,
    /// `2 sin(θ_max / 2)` (2 without a tilt limit): the largest `‖n − e3‖` under the tilt limit.
    axis_offset_max: f64,
    /// The fastest poles of the sphere, plane and tilt gains.
    poles: [f64; 3],
}

impl RowBuilder {
    /// The builder of (validated) settings.
    pub(crate) fn new(settings: ShieldSettings) -> Self {
        let (cos_tilt, axis_offset_max) = match settings.tilt_max {
            Some(t) => (t.cos(), 2.0 * (0.5 * t).sin()),
            None => (-1.0, 2.0),
        };
        RowBuilder {
            settings,
            cos_tilt,
            axis_offset_max,
            poles: [
                fastest_pole(settings.sphere_gains),
                fastest_pole(settings.plane_gains),
                fastest_pole(settings.tilt_gains),
            ],
        }
    }

    /// How vehicle `p` in state `x` (radius `radius`) enters its neighbours' pairwise rows: its
    /// look-ahead point, that point's velocity and its reach (the radius inflated by the
    /// point's largest offset from the centre under the tilt limit, as for the spheres).
    pub fn neighbour(&self, p: &QuadParams, x: &State, radius: f64) -> Neighbour {
        let lambda = lookahead_length(p, self.settings.lookahead_time);
        let la = Kinematics::new(p, x).lookahead(lambda);
        Neighbour {
            point: la.s.into(),
            velocity: la.s_dot.into(),
            reach: radius + lambda * self.axis_offset_max,
        }
    }

    /// The sphere, plane and tilt gains used for vehicle `p` at control period `dt`: every
    /// pole capped at [`MAX_POLE_DT`]` / dt`, the tilt's also at [`tilt_authority_pole`].
    #[inline]
    pub fn gains_at(&self, p: &QuadParams, dt: f64) -> [Gains; 3] {
        let s = &self.settings;
        let sampled = MAX_POLE_DT / dt;
        let tilt_cap = match s.tilt_max {
            Some(t) => sampled.min(tilt_authority_pole(p, t)),
            None => sampled,
        };
        [
            capped_gains(s.sphere_gains, self.poles[0], sampled),
            capped_gains(s.plane_gains, self.poles[1], sampled),
            capped_gains(s.tilt_gains, self.poles[2], tilt_cap),
        ]
    }

    /// Calls `f(plain, used, gains, class)` for every barrier of `world`, in row order: `plain`
    /// without margins or look-ahead (what is reported), `used` as it enters the QP.
    #[cfg(any(test, feature = "testing"))]
    #[inline]
    fn for_each_barrier(
        &self,
        p: &QuadParams,
        world: &World<'_>,
        mut f: impl FnMut(Barrier, Barrier, Gains, RowClass),
    ) {
        let s = &self.settings;
        let [sphere_gains, plane_gains, tilt_gains] = self.gains_at(p, world.env.dt);
        let lambda = lookahead_length(p, s.lookahead_time);
        // With the tilt limit, ‖s − r‖ = λ‖n − e3‖ ≤ λ · 2 sin(θ_max/2): inflating by it makes the
        // look-ahead barrier imply the plain one.
        let infl = lambda * self.axis_offset_max;
        for sp in world.spheres {
            let plain = Barrier::Sphere {
                center: sp.center,
                radius: sp.radius + world.env.vehicle_radius,
                lookahead: 0.0,
            };
            let used = Barrier::Sphere {
                center: sp.center,
                radius: sp.radius + world.env.vehicle_radius + s.sphere_margin + infl,
                lookahead: lambda,
            };
            f(plain, used, sphere_gains, RowClass::Collision);
        }
        // The walls (vertical planes) use the look-ahead point like the spheres; the ground and
        // the ceiling do not: the collective thrust keeps its authority over them within the
        // tilt limit, and a look-ahead would let the QP tilt the vehicle to "lower" its
        // look-ahead point under the ceiling (measured: more relaxed QPs).
        let mut plane = |normal: [f64; 3], offset: f64, margin: f64, lookahead: bool, class| {
            let plain = Barrier::HalfSpace {
                normal,
                offset,
                lookahead: 0.0,
            };
            let (la, inf) = if lookahead {
                (lambda, infl)
            } else {
                (0.0, 0.0)
            };
            let used = Barrier::HalfSpace {
                normal,
                offset: offset + margin + inf,
                lookahead: la,
            };
            f(plain, used, plane_gains, class);
        };
        if s.ground {
            plane(
                [0.0, 0.0, 1.0],
                world.env.ground_height,
                s.ground_margin,
                false,
                RowClass::Collision,
            );
        }
        if s.ceiling {
            let arena = RowClass::Arena;
            plane(
                [0.0, 0.0, -1.0],
                -world.env.ceiling,
                s.arena_margin,
                false,
                arena,
            );
        }
        if s.walls {
            let w = world.env.arena_half_width;
            let (m, arena) = (s.arena_margin, RowClass::Arena);
            plane([1.0, 0.0, 0.0], -w, m, true, arena);
            plane([-1.0, 0.0, 0.0], -w, m, true, arena);
            plane([0.0, 1.0, 0.0], -w, m, true, arena);
            plane([0.0, -1.0, 0.0], -w, m, true, arena);
        }
        if s.tilt_max.is_some() {
            let b = Barrier::Tilt {
                cos_max: self.cos_tilt,
            };
            f(b, b, tilt_gains, RowClass::Tilt);
        }
    }

    /// The rate rows on the predicted rates `ω + dt (drift + J⁻¹M u)` at the next step:
    /// `−ω_max ≤ ω⁺_i ≤ ω_max` (roll, pitch, then yaw), shared by both builds.
    #[inline(always)]
    fn push_rate_rows(
        &self,
        kin: &Kinematics,
        dt: f64,
        (lo, span): (f64, f64),
        rows: &mut Rows<INPUT_DIM>,
        unreachable_row: &mut Option<usize>,
        lag: &Option<MotorLag>,
    ) {
        let s = &self.settings;
        let limits = [s.rate_max, s.rate_max, s.yaw_rate_max];
        for (i, limit) in limits.iter().enumerate() {
            if let Some(wmax) = *limit {
                let free = kin.rate_body[i] + dt * kin.rate_dot_drift[i];
                let row = kin.rate_dot_input[i].map(|v| dt * v);
                for (a, b) in [(row.map(|v| -v), free - wmax), (row, -wmax - free)] {
                    let (a, b) = lagged_row(lag, a, b);
                    push_row(rows, unreachable_row, lo, span, a, b);
                }
            }
        }
    }

    multiversion! {
        /// Builds the QP of one vehicle-step into `qp` (buffers reused, no allocation once
        /// warm). Where the processor has AVX2 the same code is compiled for the wider registers
        /// (four spheres per register, bit-identical rows; [`crate::simd`]).
        pub fn build / build_avx2 [] (
            self: &Self,
            p: &QuadParams,
            world: &World<'_>,
            x: &State,
            u_nom: &Input,
            qp: &mut ShieldQp,
        ) => build_portable
    }

    #[inline(always)]
    fn build_portable(
        &self,
        p: &QuadParams,
        world: &World<'_>,
        x: &State,
        u_nom: &Input,
        qp: &mut ShieldQp,
    ) {
        let s = &self.settings;
        let (lo, span) = (p.motor_min, p.motor_max - p.motor_min);
        qp.start(p, u_nom);
        let kin = Kinematics::new(p, x);
        let kin = if world.model == Forcing::NONE {
            kin
        } else {
            kin.forced(&world.model)
        };
        let lag = MotorLag::of(world);
        let rows = &mut qp.rows;
        let mut unreachable_row = None;
        // + the pairs, 6 planes, the tilt limit, 6 rate rows
        rows.reserve(world.spheres.len() + world.neighbours.len() + 13);
        let lambda = lookahead_length(p, s.lookahead_time);
        let infl = lambda * self.axis_offset_max;
        let la = kin.lookahead(lambda);
        let (q0, q1, n): (Vector3<f64>, Vector3<f64>, Vector3<f64>) = (
            kin.rot.column(0).into(),
            kin.rot.column(1).into(),
            kin.thrust_axis,
        );
        // Roll and pitch angular acceleration per input unit (`J⁻¹M`: rows [0, ax, 0, −ax] and
        // [−ay, 0, ay, 0]); the torque part of `σᵀ s̈` is `λ (σ·q0 · ω̇_y − σ·q1 · ω̇_x)`.
        let (ax, ay) = (kin.rate_dot_input[0][1], kin.rate_dot_input[1][2]);
        let kt = kin.thrust_per_input;
        let pos = kin.pos;
        let mut bmin = f64::INFINITY;
        let mut class_end = [0; SLACKS];

        // Spheres: h = ‖σ‖² − R², σ = s − c; four spheres at a time across SIMD lanes.
        let [sphere_gains, plane_gains, tilt_gains] = self.gains_at(p, world.env.dt);
        let [k1, k2] = sphere_gains;
        let sdot_sq2 = 2.0 * la.s_dot_sq;
        let (c0, c1, ca) = (2.0 * lambda * ay, 2.0 * lambda * ax, 2.0 * kt);
        let (sv, vv, dv) = (la.s, la.s_dot, la.s_ddot_drift);
        // The input row of `2σ·s̈` for σ = (x, y, z) from the look-ahead point: the collective
        // along the thrust axis and the roll and pitch torques through the look-ahead. (A macro
        // rather than a closure: it is inlined into the AVX2 build too.)
        macro_rules! input_row {
            ($x:expr, $y:expr, $z:expr) => {{
                let (x, y, z): (f64, f64, f64) = ($x, $y, $z);
                let axial = ca * (x * n[0] + y * n[1] + z * n[2]);
                let t0 = c0 * (x * q0[0] + y * q0[1] + z * q0[2]);
                let t1 = c1 * (x * q1[0] + y * q1[1] + z * q1[2]);
                [axial - t0, axial - t1, axial + t0, axial + t1]
            }};
        }
        for chunk in world.spheres.chunks(SPHERE_LANES) {
            // Lanes past the chunk repeat its first sphere (computed, never pushed).
            let sphere = |l: usize| chunk.get(l).unwrap_or(&chunk[0]);
            let c: [[f64; SPHERE_LANES]; 3] =
                std::array::from_fn(|i| std::array::from_fn(|l| sphere(l).center[i]));
            let rp: [f64; SPHERE_LANES] =
                std::array::from_fn(|l| sphere(l).radius + world.env.vehicle_radius);
            let mut a = [[0.0; SPHERE_LANES]; INPUT_DIM];
            let mut b = [0.0; SPHERE_LANES];
            let mut plain = [0.0; SPHERE_LANES];
            let mut keep = [false; SPHERE_LANES];
            let mut out_of_reach = [false; SPHERE_LANES];
            for l in 0..SPHERE_LANES {
                let (dx, dy, dz) = (pos[0] - c[0][l], pos[1] - c[1][l], pos[2] - c[2][l]);
                plain[l] = dx * dx + dy * dy + dz * dz - rp[l] * rp[l];
                let r = rp[l] + s.sphere_margin + world.margin + infl;
                let (x, y, z) = (sv[0] - c[0][l], sv[1] - c[1][l], sv[2] - c[2][l]);
                let h = x * x + y * y + z * z - r * r;
                let lf = 2.0 * (x * vv[0] + y * vv[1] + z * vv[2]);
                let lf2 = sdot_sq2 + 2.0 * (x * dv[0] + y * dv[1] + z * dv[2]);
                let (row, bl) = lagged_row(&lag, input_row!(x, y, z), -k1 * h - k2 * lf - lf2);
                for k in 0..INPUT_DIM {
                    a[k][l] = row[k];
                }
                b[l] = bl;
            }
            for l in 0..SPHERE_LANES {
                let row = [a[0][l], a[1][l], a[2][l], a[3][l]];
                let (min, max) = box_range(lo, span, &row);
                keep[l] = !redundant(min, b[l]);
                out_of_reach[l] = unreachable(max, b[l]);
            }
            for l in 0..chunk.len() {
                if plain[l] < bmin {
                    bmin = plain[l];
                }
                if keep[l] {
                    if unreachable_row.is_none() && out_of_reach[l] {
                        unreachable_row = Some(rows.len());
                    }
                    rows.push(&[a[0][l], a[1][l], a[2][l], a[3][l]], b[l]);
                }
            }
        }
        // Pairs: h = ‖σ‖² − R², σ = s − s_j, R = both reaches + the margins. The full condition
        // ḧ + k2 ḣ + k1 h ≥ 0 reads 2σ·s̈ − 2σ·s̈_j + B ≥ 0 with B = 2‖ṡ − ṡ_j‖² + k2 ḣ + k1 h;
        // each vehicle of the pair takes half (`2σ·s̈ + B/2 ≥ 0`, and its neighbour the mirror
        // row), so that the two rows together imply it whatever the other's input.
        if !world.neighbours.is_empty() {
            let own_reach = world.env.vehicle_radius + infl + s.vehicle_margin + world.margin;
            for nb in world.neighbours {
                let (x, y, z) = (
                    sv[0] - nb.point[0],
                    sv[1] - nb.point[1],
                    sv[2] - nb.point[2],
                );
                let (wx, wy, wz) = (
                    vv[0] - nb.velocity[0],
                    vv[1] - nb.velocity[1],
                    vv[2] - nb.velocity[2],
                );
                let r = own_reach + nb.reach;
                let h = x * x + y * y + z * z - r * r;
                let lf = 2.0 * (x * wx + y * wy + z * wz);
                let shared = 2.0 * (wx * wx + wy * wy + wz * wz) + k2 * lf + k1 * h;
                let own = 2.0 * (x * dv[0] + y * dv[1] + z * dv[2]);
                let (row, b) = lagged_row(&lag, input_row!(x, y, z), -0.5 * shared - own);
                push_row(rows, &mut unreachable_row, lo, span, row, b);
            }
        }
        // A macro rather than a closure: it is inlined into the AVX2 build too.
        macro_rules! push {
            ($a:expr, $b:expr) => {{
                let (a, b) = lagged_row(&lag, $a, $b);
                push_row(rows, &mut unreachable_row, lo, span, a, b)
            }};
        }

        // Half-spaces νᵀ s − d ≥ 0: the ground and the ceiling on the position itself, the walls
        // on the look-ahead point.
        // Every plane is axis-aligned, ν = ±e_i: the dot products are one signed component.
        let [k1, k2] = plane_gains;
        macro_rules! plane {
            ($i:expr, $sign:expr, $offset:expr, $margin:expr, $lookahead:expr) => {{
                let (i, sign, offset, margin): (usize, f64, f64, f64) =
                    ($i, $sign, $offset, $margin);
                let plain = sign * pos[i] - offset;
                if plain < bmin {
                    bmin = plain;
                }
                let (l, inf, pt, vel, acc) = if $lookahead {
                    (lambda, infl, la.s, la.s_dot, la.s_ddot_drift)
                } else {
                    (0.0, 0.0, pos, kin.vel_world, kin.gravity)
                };
                let h = sign * pt[i] - offset - margin - world.margin - inf;
                let axial = sign * kt * n[i];
                let t0 = sign * l * ay * q0[i];
                let t1 = sign * l * ax * q1[i];
                let a = [axial - t0, axial - t1, axial + t0, axial + t1];
                push!(a, -k1 * h - k2 * sign * vel[i] - sign * acc[i])
            }};
        }
        if s.ground {
            plane!(2, 1.0, world.env.ground_height, s.ground_margin, false);
        }
        class_end[RowClass::Collision as usize] = rows.len();
        if s.ceiling {
            plane!(2, -1.0, -world.env.ceiling, s.arena_margin, false);
        }
        if s.walls {
            let (w, m) = (-world.env.arena_half_width, s.arena_margin);
            plane!(0, 1.0, w, m, true);
            plane!(0, -1.0, w, m, true);
            plane!(1, 1.0, w, m, true);
            plane!(1, -1.0, w, m, true);
        }
        class_end[RowClass::Arena as usize] = rows.len();

        // Tilt: h = n_z − cos θ_max; with z_b = Qᵀ e3 and a = e3 × z_b (body frame, a_z = 0),
        // ḣ = ωᵀ a and ḧ = ω̇ᵀ a + ωᵀ (e3 × (z_b × ω)).
        if s.tilt_max.is_some() {
            let [k1, k2] = tilt_gains;
            let zb: Vector3<f64> = kin.rot.row(2).transpose();
            let axis = Vector3::new(-zb[1], zb[0], 0.0);
            let w = &kin.rate_body;
            let h = n[2] - self.cos_tilt;
            let lf = w.dot(&axis);
            let lf2 = kin.rate_dot_drift.dot(&axis) + w.dot(&Vector3::z().cross(&zb.cross(w)));
            let (ra, rb) = (axis[0] * ax, axis[1] * ay);
            push!([-rb, ra, rb, -ra], -k1 * h - k2 * lf - lf2);
        }
        class_end[RowClass::Tilt as usize] = rows.len();

        let motor_box = (lo, span);
        self.push_rate_rows(
            &kin,
            world.env.dt,
            motor_box,
            rows,
            &mut unreachable_row,
            &lag,
        );
        class_end[RowClass::Rate as usize] = rows.len();
        qp.unreachable_row = unreachable_row;
        qp.class_end = class_end;
        qp.barrier_min = bmin;
    }

    /// The QP of [`RowBuilder::build`] built through the generic [`Barrier::eval`]: slower, kept
    /// as the reference the fast build is tested against.
    #[cfg(any(test, feature = "testing"))]
    pub fn build_reference(
        &self,
        p: &QuadParams,
        world: &World<'_>,
        x: &State,
        u_nom: &Input,
        qp: &mut ShieldQp,
    ) {
        let (lo, span) = (p.motor_min, p.motor_max - p.motor_min);
        qp.start(p, u_nom);
        let kin = Kinematics::new(p, x);
        let mut bmin = f64::INFINITY;
        let mut class_end = [0; SLACKS];
        let lag = MotorLag::of(world);
        let rows = &mut qp.rows;
        let mut unreachable_row = None;
        self.for_each_barrier(p, world, |plain, used, k, class| {
            let is_tilt = matches!(used, Barrier::Tilt { .. });
            if !is_tilt {
                bmin = bmin.min(plain.value(&kin));
            }
            let e = used.eval(&kin);
            // L_f²h + L_gL_fh u ≥ −k1 h − k2 ḣ
            let (a, b) = lagged_row(&lag, e.lg_lf_h, -k[0] * e.h - k[1] * e.lf_h - e.lf2_h);
            push_row(rows, &mut unreachable_row, lo, span, a, b);
            class_end[class as usize..].fill(rows.len());
        });
        let motor_box = (lo, span);
        self.push_rate_rows(
            &kin,
            world.env.dt,
            motor_box,
            rows,
            &mut unreachable_row,
            &lag,
        );
        class_end[RowClass::Rate as usize] = rows.len();
        qp.unreachable_row = unreachable_row;
        qp.class_end = class_end;
        qp.barrier_min = bmin;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;
    use crate::scenario::Sphere;
    use crate::settings::EnvSettings;

    /// The sampled critically damped ECBF loop (the condition held over each period) from the
    /// edge of its invariant set, `h = 1, ḣ = −p`: the smallest h over `steps` periods, between
    /// the samples included.
    fn sampled_min(pole: f64, dt: f64, steps: usize) -> f64 {
        let (k1, k2) = (pole * pole, 2.0 * pole);
        let (mut h, mut hd, mut min) = (1.0f64, -pole, 1.0f64);
        for _ in 0..steps {
            let a = -k1 * h - k2 * hd;
            for i in 1..=20 {
                let t = dt * i as f64 / 20.0;
                min = min.min(h + hd * t + 0.5 * a * t * t);
            }
            h += dt * hd + 0.5 * dt * dt * a;
            hd += dt * a;
        }
        min
    }

    /// The eigenvalues of the sampled loop at `a = p dt` (real for every a).
    fn sampled_eigenvalues(a: f64) -> (f64, f64) {
        let (tr, det) = (2.0 - 2.0 * a - 0.5 * a * a, 1.0 - 2.0 * a + 0.5 * a * a);
        let r = (tr * tr - 4.0 * det).sqrt();
        (0.5 * (tr - r), 0.5 * (tr + r))
    }

    #[test]
    fn gains_are_capped_for_the_period_and_the_torque_authority() {
        // The derivation's bound: both eigenvalues positive below 2 − √2, one negative above.
        let edge = 2.0 - 2f64.sqrt();
        assert!(sampled_eigenvalues(MAX_POLE_DT).0 > 0.0);
        assert!(sampled_eigenvalues(edge - 1e-6).0 > 0.0);
        assert!(sampled_eigenvalues(edge + 1e-6).0 < 0.0);
        // From the edge of the invariant set the sampled barrier stays positive at the cap, and
        // goes below zero between samples at twice the cap.
        assert!(sampled_min(1.0, MAX_POLE_DT, 400) >= 0.0);
        assert!(sampled_min(1.0, 2.0 * MAX_POLE_DT, 400) < 0.0);
        let d = ShieldSettings::default();
        let b = RowBuilder::new(d);
        let p = QuadParams::default();
        // Unchanged for the paper's vehicle at and below the paper's period, scaled above it.
        for dt in [0.01, 0.02, 0.05] {
            assert_eq!(
                b.gains_at(&p, dt),
                [d.sphere_gains, d.plane_gains, d.tilt_gains]
            );
        }
        for dt in [0.07, 0.1] {
            let [_, _, tilt] = b.gains_at(&p, dt);
            let pole = fastest_pole(tilt);
            // (The scaled gains' discriminant is zero up to round-off, which the root amplifies.)
            assert!((pole * dt - MAX_POLE_DT).abs() < 1e-5, "{pole} at {dt}");
            assert!(sampled_min(pole, dt, 400) >= 0.0);
        }
        // Three times the inertia: the tilt pole follows the authority (1/√3 of it), the
        // position rows' gains do not change.
        let heavy = QuadParams {
            inertia: p.inertia.map(|j| 3.0 * j),
            ..p
        };
        let auth = tilt_authority_pole(&p, d.tilt_max.unwrap());
        assert!(auth > 10.0, "{auth}");
        let [sg, pg, tilt] = b.gains_at(&heavy, 0.05);
        assert_eq!((sg, pg), (d.sphere_gains, d.plane_gains));
        let pole = fastest_pole(tilt);
        assert!((pole - auth / 3f64.sqrt()).abs() < 1e-4, "{pole} vs {auth}");
        // At 10 Hz the unscaled tilt gains (a = 1) dip below zero between samples.
        assert!(sampled_min(fastest_pole(d.tilt_gains), 0.1, 400) < 0.0);
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_build_is_bit_identical_to_the_portable_one() {
        if !crate::simd::has_avx2() {
            return;
        }
        let p = QuadParams::default();
        let settings = EnvSettings::default();
        let shield = RowBuilder::new(ShieldSettings::default());
        let mut rng = Rng::new(8);
        let (mut a, mut b) = (ShieldQp::new(), ShieldQp::new());
        for case in 0..2000 {
            let spheres = Sphere::draw(&mut rng, case % 10, (0.0, 4.0), (0.1, 1.0));
            let world = World::of(&settings, &spheres);
            let mut x = [0.0; crate::model::STATE_DIM];
            x.iter_mut().for_each(|v| *v = rng.range(-2.0, 2.0));
            crate::model::normalize_quaternion(&mut x);
            let u: Input = std::array::from_fn(|_| rng.range(p.motor_min, p.motor_max));
            shield.build_portable(&p, &world, &x, &u, &mut a);
            // SAFETY: AVX2 checked above.
            unsafe { shield.build_avx2(&p, &world, &x, &u, &mut b) };
            assert_eq!(a.rows.len(), b.rows.len());
            assert_eq!(a.barrier_min.to_bits(), b.barrier_min.to_bits());
            for j in 0..a.rows.len() {
                assert_eq!(
                    a.rows.row(j).map(f64::to_bits),
                    b.rows.row(j).map(f64::to_bits)
                );
                assert_eq!(a.rows.rhs(j).to_bits(), b.rows.rhs(j).to_bits());
            }
        }
    }
}
