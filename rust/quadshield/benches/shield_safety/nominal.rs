//! The nominal plant: the design's ablation, the long random run and the adversarial search.

use std::time::Instant;

use quadshield::testing::{self, pd_tracking_actions, Policy};
use quadshield::*;

use super::run;

/// The paper scenario (one vehicle, 1000 steps, no termination on collision) with PD tracking.
pub(crate) fn paper_run(shield: Option<ShieldSettings>, kp: f64, kd: f64) {
    let s = EnvSettings {
        terminate_on_collision: false,
        ..EnvSettings::default()
    };
    let mut b = Batch::new(s, 1, Autoreset::Disabled, None).unwrap();
    b.set_shield(shield).unwrap();
    let d = b.obs_dim();
    let (mut obs, mut fo) = (vec![0f32; d], vec![0f32; d]);
    let mut rep = vec![StepReport::default(); 1];
    b.reset(Some(&[0]), None, None, &mut obs).unwrap();
    let mut acts = vec![0.0f32; 4];
    let (mut min_d, mut inter, mut relaxed, mut max_err) = (f64::INFINITY, 0, 0, 0.0f64);
    for k in 0..1000 {
        pd_tracking_actions(&b, kp, kd, &mut acts);
        b.step(&acts, &mut obs, &mut rep, &mut fo).unwrap();
        let r = &rep[0];
        min_d = min_d.min(r.min_distance);
        inter += r.shield.intervened as u32;
        relaxed += (r.shield.status == ShieldStatus::Relaxed) as u32;
        if k > 100 {
            max_err = max_err.max(r.tracking_error);
        }
        if r.terminated {
            println!("  paper: terminated at step {k}");
            return;
        }
    }
    let x = b.vehicles()[0].state;
    println!(
        "  {:>11}: min distance {min_d:.4} interventions {inter} relaxed {relaxed} \
         max tracking error {max_err:.3} final position ({:.3}, {:.3}, {:.3})",
        "paper", x[0], x[1], x[2]
    );
}

pub(crate) fn exp() {
    let d = ShieldSettings::default();
    let variants: Vec<(&str, Option<ShieldSettings>)> = vec![
        ("no shield", None),
        ("paper ECBF", Some(ShieldSettings::paper())),
        (
            "paper + envelope",
            Some(ShieldSettings {
                lookahead_time: 0.0,
                sphere_gains: [1.65, 1.65],
                plane_gains: [1.65, 1.65],
                ..d
            }),
        ),
        (
            "default, K paper",
            Some(ShieldSettings {
                sphere_gains: [1.65, 1.65],
                plane_gains: [1.65, 1.65],
                ..d
            }),
        ),
        (
            "default, no look-ahead",
            Some(ShieldSettings {
                lookahead_time: 0.0,
                ..d
            }),
        ),
        (
            "default, tilt K paper",
            Some(ShieldSettings {
                tilt_gains: [1.65, 1.65],
                ..d
            }),
        ),
        (
            "default, no rate rows",
            Some(ShieldSettings {
                rate_max: None,
                yaw_rate_max: None,
                ..d
            }),
        ),
        (
            "default, backup",
            Some(ShieldSettings {
                on_infeasible: InfeasibleMode::Backup,
                ..d
            }),
        ),
        (
            "default, penalties ×100",
            Some(ShieldSettings {
                slack_penalty: 100.0 * d.slack_penalty,
                arena_slack_penalty: 100.0 * d.arena_slack_penalty,
                tilt_slack_penalty: 100.0 * d.tilt_slack_penalty,
                rate_slack_penalty: 100.0 * d.rate_slack_penalty,
                ..d
            }),
        ),
        (
            "default, tilt 35°",
            Some(ShieldSettings {
                tilt_max: Some(35f64.to_radians()),
                ..d
            }),
        ),
        (
            "default, no verification",
            Some(ShieldSettings { verify: false, ..d }),
        ),
        (
            "paper ECBF, verified",
            Some(ShieldSettings {
                verify: true,
                ..ShieldSettings::paper()
            }),
        ),
        ("default", Some(d)),
    ];
    let f = testing::field(1, 8);
    let mut layer = f.clone();
    layer.start_position = [1.0, 0.0, 2.0];
    layer.start_noise = 0.3;
    for (name, sh) in &variants {
        println!("== {name}");
        paper_run(*sh, 16.0, 8.0);
        run(&f, *sh, 256, 1000, Policy::Random, 1).line("random");
        run(&layer, *sh, 256, 1000, Policy::Random, 3).line("random mid");
        run(&f, *sh, 256, 1000, Policy::Pd(4.0, 4.0), 2).line("pd soft");
        run(&f, *sh, 256, 1000, Policy::Pd(16.0, 8.0), 4).line("pd stiff");
        run(&layer, *sh, 256, 1000, Policy::Pd(16.0, 8.0), 5).line("pd mid");
    }
}

pub(crate) fn long() {
    let f = testing::field(1, 8);
    let t = Instant::now();
    let shielded = run(
        &f,
        Some(ShieldSettings::default()),
        2048,
        500,
        Policy::Random,
        11,
    );
    let secs = t.elapsed().as_secs_f64();
    shielded.line("shielded");
    println!(
        "  ({:.1} s, {:.2} M vehicle-steps/s)",
        secs,
        shielded.steps as f64 / secs * 1e-6
    );
    run(&f, None, 2048, 500, Policy::Random, 11).line("unshielded");
}

/// The adversarial search: `vehicles` per group, `steps` steps each.
pub(crate) fn adversarial(vehicles: usize, steps: usize) {
    use quadshield::testing::adversarial::{cases, fly, groups, Start, Totals};
    let dts = [0.01, 0.02, 0.05, 0.08, 0.1];
    let mut all = Totals::default();
    let mut by_speed = std::collections::BTreeMap::new();
    let mut avoidable = vec![];
    let t = Instant::now();
    println!(
        "| group | vehicles | vehicle-steps | starts saved | contacts | flagged first | avoidable | \
         backup steps | model steps per step |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|");
    for (gi, g) in groups(&dts, 3).iter().enumerate() {
        let mut rng = Rng::new(1000 + gi as u64);
        let cs = cases(g, vehicles, &mut rng);
        let out = fly(g, &cs, steps, ShieldSettings::default(), 77 * gi as u64);
        let mut tot = Totals::default();
        for (o, c) in out.iter().zip(&cs) {
            if let (Some(_), Some(by)) = (o.contact, o.avoided_by) {
                avoidable.push(format!(
                    "{}: {:?}, {:?}, from {:?}: avoided by the {by}",
                    g.name,
                    o.start,
                    o.nominal,
                    &c.1[..]
                ));
            }
        }
        for o in &out {
            tot.add(o);
            all.add(o);
            if let Start::Approach { speed, distance } = o.start {
                let key = (speed.floor() as i64, (2.0 * distance).floor() as i64);
                let e: &mut Totals = by_speed.entry(key).or_default();
                e.add(o);
            }
        }
        println!(
            "| {} | {} | {} | {:.1} % | {} | {} | {} | {:.1} % | {:.1} |",
            g.name,
            tot.vehicles,
            tot.steps,
            100.0 * tot.saved_at_start as f64 / tot.vehicles as f64,
            tot.contacts,
            tot.flagged,
            tot.avoidable,
            100.0 * tot.backup_steps as f64 / tot.steps.max(1) as f64,
            tot.verify_steps as f64 / tot.steps.max(1) as f64
        );
    }
    let secs = t.elapsed().as_secs_f64();
    println!(
        "total: {} vehicles, {} vehicle-steps in {secs:.0} s; {} contacts, {} flagged `unavoidable` \
         first, {} avoidable; starts saved {:.1} %; backup on {:.1} % of steps",
        all.vehicles,
        all.steps,
        all.contacts,
        all.flagged,
        all.avoidable,
        100.0 * all.saved_at_start as f64 / all.vehicles as f64,
        100.0 * all.backup_steps as f64 / all.steps.max(1) as f64
    );
    for line in &avoidable {
        println!("avoidable: {line}");
    }
    println!("\nstarts moving toward a sphere, all groups:\n");
    println!("| speed (m/s) | distance to the surface (m) | starts | saved at the start | contacts | flagged first | avoidable |");
    println!("|---|---|---:|---:|---:|---:|---:|");
    for ((v, d), t) in &by_speed {
        println!(
            "| {}–{} | {:.1}–{:.1} | {} | {:.1} % | {} | {} | {} |",
            v,
            v + 1,
            *d as f64 / 2.0,
            (*d + 1) as f64 / 2.0,
            t.vehicles,
            100.0 * t.saved_at_start as f64 / t.vehicles as f64,
            t.contacts,
            t.flagged,
            t.avoidable
        );
    }
}

/// The avoidability oracle over its family (`quadshield::testing::oracle::family`) at control
/// periods 0.02, 0.05 and 0.1 s, behind the default shield and behind it without its escape
/// search: per kind of start, the first `unavoidable` reports and how many of them the oracle
/// saves (target 0).
pub(crate) fn oracle() {
    use quadshield::shield::ShieldSettings;
    use quadshield::testing::adversarial::Start;
    use quadshield::testing::oracle::{avoid_report, family, OracleSettings};
    use rayon::prelude::*;
    let shields = [
        (
            "the default shield (its manoeuvres, then its escape search)",
            ShieldSettings::default(),
        ),
        (
            "without the escape search (`escape_search=False`)",
            ShieldSettings {
                escape_search: false,
                ..ShieldSettings::default()
            },
        ),
    ];
    for (title, shield) in shields {
        let t = Instant::now();
        let (groups, reports) = family(&[0.02, 0.05, 0.1], 300, 150, 23, shield);
        let flown = t.elapsed().as_secs_f64();
        let saved: Vec<bool> = reports
            .par_iter()
            .map(|r| avoid_report(&groups, r, &OracleSettings::default()).is_some())
            .collect();
        println!("## {title}");
        println!("| start | first `unavoidable` reports | the oracle saves |");
        println!("|---|---:|---:|");
        let kind = |s: &Start| match s {
            Start::Approach { .. } => "approaching a sphere",
            Start::Rising { .. } => "rising toward the ceiling",
            _ => "at rest",
        };
        for name in [
            "approaching a sphere",
            "rising toward the ceiling",
            "at rest",
        ] {
            let (n, k) = reports
                .iter()
                .zip(&saved)
                .filter(|(r, _)| kind(&r.start) == name)
                .fold((0, 0), |(n, k), (_, s)| (n + 1, k + *s as usize));
            println!("| {name} | {n} | {k} |");
        }
        println!(
            "total: {} reports, the oracle saves {}, over {} groups; the family flown in {:.0} s, \
             the oracle in {:.0} s",
            reports.len(),
            saved.iter().filter(|s| **s).count(),
            groups.len(),
            flown,
            t.elapsed().as_secs_f64() - flown
        );
    }
}
