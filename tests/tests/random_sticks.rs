//! Random stick input (issue 9): no fall, no workspace or lift-rule violation, no IK
//! correction, no joint kick, tick after tick (`hexapod_tests::checks`).
//!
//! CI runs five simulated minutes with the sticks changing every sample (the case: the
//! gait's acceleration limits see pure noise) and five with them held for random spells of about
//! half a second (so the body really walks, turns and changes height between jumps), mode
//! buttons pressed now and then in both: the gait modes, the gaits, and what the sticks do (walk,
//! body translate and rotate, single leg). In a debug build each takes about 8 s here, well under
//! a minute on a loaded 2-core machine. The simulated hour is `hexapod-soak` (release, results in
//! docs/SOAK.md). Each run is seeded: a failure names the seed and the tick to replay.

use hexapod_tests::HarnessConfig;
use hexapod_tests::sticks::{RandomSticks, SoakResult, soak};
use hexapod_types::{GaitChoice, GaitMode, RobotDescription};

fn run(seed: u64, change_p: f64, sim_s: f64) -> SoakResult {
    let desc = RobotDescription::phantomx();
    let sticks = RandomSticks::new(seed).with_change_p(change_p);
    let r = soak(&desc, &HarnessConfig::default(), sticks, sim_s)
        .unwrap_or_else(|e| panic!("cannot build the loop: {e}"));
    eprintln!("seed {seed:#x}, change_p {change_p}: {r:#?}");
    if let Some((tick, why)) = &r.violation {
        panic!("seed {seed:#x}, change_p {change_p}, tick {tick}: {why}");
    }
    assert!((r.sim_s - sim_s).abs() < 0.03, "ran {} s", r.sim_s);
    // Every walking mode and a balancing one were in force for a while.
    for mode in [
        GaitMode::FurthestBehind,
        GaitMode::TimeToBoundary,
        GaitMode::Combined,
    ] {
        assert!(
            r.mode_ticks[mode as usize] > 0,
            "{mode:?} never ran: {:?}",
            r.mode_ticks
        );
    }
    assert!(
        r.mode_ticks[GaitMode::BalanceStand as usize]
            + r.mode_ticks[GaitMode::BalanceWalk as usize]
            > 0,
        "no balancing mode ran: {:?}",
        r.mode_ticks
    );
    // Phoenix's modes and every gait were in force for a while.
    assert!(r.posed_ticks > 0, "the body was never posed");
    assert!(r.single_leg_ticks > 0, "no leg was ever held up");
    for gait in GaitChoice::ALL {
        assert!(
            r.gait_ticks[gait as usize] > 0,
            "{gait:?} never ran: {:?}",
            r.gait_ticks
        );
    }
    r
}

#[test]
fn sticks_changing_every_sample_for_five_simulated_minutes_break_no_rule() {
    let r = run(0x5EED_0001, 1.0, 300.0);
    // Noise averages out under the acceleration limits, but the legs still step (the sticks
    // walk about a quarter of the time: R1 turns them to translate, rotate and single leg).
    assert!(r.lifts > 150, "{} lifts", r.lifts);
    assert!(r.path_m > 2.0, "walked only {:.2} m", r.path_m);
}

#[test]
fn sticks_jumping_every_half_second_for_five_simulated_minutes_break_no_rule() {
    let r = run(0x5EED_0002, 1.0 / 25.0, 300.0);
    assert!(r.lifts > 500, "{} lifts", r.lifts);
    assert!(r.path_m > 6.0, "walked only {:.2} m", r.path_m);
    assert!(r.turned_deg > 1000.0, "turned only {:.0} deg", r.turned_deg);
    assert!(r.ticks_three_in_air > 0, "never three legs in the air");
}
