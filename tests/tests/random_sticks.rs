//! Random stick input changing every sample (issue 9): no fall, no workspace or lift-rule
//! violation, no IK correction, no joint kick, tick after tick.
//!
//! CI runs five simulated minutes (in a debug build about 20-40 s on a loaded 2-core machine);
//! the simulated hour is `hexapod-soak` (release, results in docs/SOAK.md). Each run is seeded,
//! so a failure names the seed and the tick to replay.

use hexapod_tests::HarnessConfig;
use hexapod_tests::sticks::soak;
use hexapod_types::RobotDescription;

#[test]
fn five_simulated_minutes_of_random_sticks_break_no_rule() {
    let desc = RobotDescription::phantomx();
    let seed = 0x5EED_0001;
    let r = soak(&desc, &HarnessConfig::default(), seed, 300.0).expect("loop");
    eprintln!("{r:#?}");
    if let Some((tick, why)) = &r.violation {
        panic!("seed {seed:#x}, tick {tick}: {why}");
    }
    assert!((r.sim_s - 300.0).abs() < 0.03, "ran {} s", r.sim_s);
    // The input did exercise the controller: it walked, turned, lifted legs at the full quota,
    // and saw several modes.
    assert!(r.path_m > 2.0, "walked only {:.2} m", r.path_m);
    assert!(r.turned_deg > 90.0, "turned only {:.0} deg", r.turned_deg);
    assert!(r.lifts > 1000, "{} lifts", r.lifts);
    assert!(r.ticks_three_in_air > 0, "never three legs in the air");
    let modes = r.mode_ticks.iter().filter(|n| **n > 0).count();
    assert!(modes >= 3, "modes seen: {:?}", r.mode_ticks);
}
