//! The benches' and examples' command line: modes, options and `--set key=value`, read by the
//! settings' declarations with their errors.

use quadshield::testing::BenchModes;
use quadshield::*;

fn args(a: &[&str]) -> BenchModes {
    BenchModes::parse(a.iter().map(|s| s.to_string()), "long")
}

#[test]
fn modes_options_and_flags_are_told_apart() {
    let m = args(&["--bench", "disturbed", "--seed", "2", "--summary", "circle"]);
    assert!(m.want("disturbed") && m.want("circle") && !m.want("long"));
    assert_eq!(m.number("--seed", 1u64), 2);
    assert_eq!(m.number("--circle-n", 100u64), 100);
    assert!(m.flag("--summary") && m.flag("--bench"));
    assert!(args(&[]).want("long"));
}

#[test]
fn set_applies_environment_nested_and_shield_keys() {
    let m = args(&[
        "--set",
        "privileged=true",
        "--set",
        "disturbance.delay=2",
        "--set",
        "shield.robust_margin=0.3",
        "--set",
        "inertia=[0.003,0.003,0.005]",
        "--set",
        "disturbance.wind_speed=1.5",
        "--set",
        "disturbance.drag=[0.4,0.4,0.2]",
    ]);
    let (mut env, mut shield) = (EnvSettings::default(), ShieldSettings::default());
    m.apply_sets(&mut env, &mut shield).unwrap();
    assert!(env.privileged);
    assert_eq!(env.disturbance.delay, 2);
    assert_eq!(env.disturbance.wind_speed, 1.5);
    assert_eq!(env.disturbance.drag, [0.4, 0.4, 0.2]);
    assert_eq!(shield.robust_margin, Some(0.3));
    assert_eq!(env.params.inertia, [0.003, 0.003, 0.005]);
}

#[test]
fn set_errors_follow_the_settings_rule() {
    let fail = |a: &[&str]| {
        let (mut env, mut shield) = (EnvSettings::default(), ShieldSettings::default());
        args(a).apply_sets(&mut env, &mut shield).unwrap_err()
    };
    assert!(
        matches!(fail(&["--set", "no_such_key=1"]), Error::UnknownKey { name, .. } if name == "no_such_key")
    );
    assert!(matches!(
        fail(&["--set", "shield.nope=1"]),
        Error::UnknownKey { .. }
    ));
    assert!(
        matches!(fail(&["--set", "dt=-1"]), Error::InvalidArgument { name, .. } if name == "dt")
    );
    assert!(
        matches!(fail(&["--set", "privileged"]), Error::InvalidArgument { name, .. } if name == "--set")
    );
    assert!(matches!(fail(&["--set", "dt=fast"]), Error::Type { .. }));
    // The rules between fields hold too: wind without drag.
    let wind = fail(&["--set", "disturbance.wind_speed=2"]);
    assert!(matches!(wind, Error::InvalidArgument { name, .. } if name == "disturbance.drag"));
}
