//! Closed-loop locomotion checks against the simulated ground truth (issue 9's tolerances).
//!
//! Each test plays a short scenario through the in-process harness and compares what the body
//! did in the simulated world with what was commanded.

// Helpers outside #[test] functions panic on a broken fixture, which is a test failure here.
#![allow(clippy::expect_used)]

use hexapod_remote::scenario::Scenario;
use hexapod_tests::{ClosedLoop, HarnessConfig, Trace, run_scenario};
use hexapod_types::{MotionCommand, RobotDescription, feet_flags, phase};

fn run(toml: &str) -> Trace {
    let desc = RobotDescription::phantomx();
    let scenario = Scenario::from_toml_str(toml).expect("scenario");
    run_scenario(&desc, &scenario, &HarnessConfig::default()).expect("run")
}

fn yaw(q: [f64; 4]) -> f64 {
    let [x, y, z, w] = q;
    (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
}

fn wrap(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI
}

/// Index of the first tick at or after `t`.
fn at(trace: &Trace, t: f64) -> usize {
    trace.tick_at(t).expect("time inside the run")
}

fn no_fall_and_lift_rules(trace: &Trace) {
    for (k, (truth, feet)) in trace.truth.iter().zip(&trace.feet).enumerate() {
        assert_eq!(truth.fallen, 0, "fell at t = {:.2} s", trace.t_s[k]);
        let air: Vec<usize> = (0..6).filter(|l| feet.phase[*l] == phase::SWING).collect();
        assert!(air.len() <= 3, "{} legs in the air at tick {k}", air.len());
        for (a, b) in [(0, 1), (1, 2), (3, 4), (4, 5), (0, 3), (2, 5)] {
            assert!(
                !(air.contains(&a) && air.contains(&b)),
                "legs {a} and {b} in the air together at tick {k}"
            );
        }
    }
    for j in &trace.joints {
        assert!(
            j.leg_status.iter().all(|s| *s == 0),
            "IK had to correct a target: {:?}",
            j.leg_status
        );
    }
}

#[test]
fn straight_walk_matches_commanded_speed_and_heading() {
    let trace = run(r#"
name = "straight"
[[segment]]
duration_s = 3.0
[[segment]]
duration_s = 12.0
velocity_m_s = [0.05, 0.0]
"#);
    no_fall_and_lift_rules(&trace);
    // Measure 10 s of steady walking after the start-up transient.
    let (a, b) = (at(&trace, 4.5), at(&trace, 14.5));
    let pa = trace.truth[a].position_m;
    let pb = trace.truth[b].position_m;
    let dt = trace.t_s[b] - trace.t_s[a];
    let speed = ((pb[0] - pa[0]).powi(2) + (pb[1] - pa[1]).powi(2)).sqrt() / dt;
    assert!(
        (speed - 0.05).abs() <= 0.05 * 0.05,
        "achieved {speed:.4} m/s for 0.05 commanded"
    );
    let drift = wrap(yaw(trace.truth[b].orientation_xyzw) - yaw(trace.truth[a].orientation_xyzw));
    assert!(
        drift.abs().to_degrees() < 2.0,
        "heading drifted {:.2} deg",
        drift.to_degrees()
    );
}

#[test]
fn turning_on_the_spot_matches_commanded_yaw_rate() {
    let trace = run(r#"
name = "turn"
[[segment]]
duration_s = 3.0
[[segment]]
duration_s = 12.0
yaw_rate_rad_s = 0.3
"#);
    no_fall_and_lift_rules(&trace);
    let (a, b) = (at(&trace, 5.0), at(&trace, 14.5));
    let mut turned = 0.0;
    for k in a..b {
        turned +=
            wrap(yaw(trace.truth[k + 1].orientation_xyzw) - yaw(trace.truth[k].orientation_xyzw));
    }
    let rate = turned / (trace.t_s[b] - trace.t_s[a]);
    assert!(
        (rate - 0.3).abs() <= 0.3 * 0.05,
        "achieved {rate:.4} rad/s for 0.3 commanded"
    );
}

/// The gait process's stale-command rule, in the closed loop: the harness drives the process's
/// own event core, so when the command source goes silent the walk stops on the first tick more
/// than 500 ms after the last command (at 50 Hz the 26th silent tick, 520 ms), and the body
/// comes to rest. `hexapod-gait`'s binary test pins the same rule through the process.
#[test]
fn a_silent_command_source_stops_the_walk_on_the_first_tick_past_500_ms() {
    let desc = RobotDescription::phantomx();
    let mut lp = ClosedLoop::new(&desc, &HarnessConfig::default()).expect("loop");
    let walk = MotionCommand {
        velocity_m_s: [0.05, 0.0],
        ..MotionCommand::default()
    };
    for _ in 0..150 {
        lp.step(&walk);
    }
    let last_command_ns = lp.now_ns() - lp.core().period_ns();
    let mut first_stop = None;
    for k in 1..=100u64 {
        let imu = lp.imu_sample();
        let now = lp.now_ns();
        let (feet, _, truth) = lp.step_without_command(imu.as_ref());
        assert_eq!(truth.fallen, 0);
        if feet.flags & feet_flags::STOPPED != 0 {
            first_stop.get_or_insert((k, now - last_command_ns));
        } else {
            assert!(first_stop.is_none(), "walked again at silent tick {k}");
            assert!(
                feet.body_velocity_m_s[0] > 0.04,
                "still walking at tick {k}"
            );
        }
    }
    let (k, age_ns) = first_stop.expect("a silent source stops the walk");
    assert_eq!((k, age_ns), (26, 520_000_000), "stopped at silent tick {k}");
    assert_eq!(lp.core().stats().stale_ticks, 100 - 26 + 1);
    // 1.5 s of stopping at 1.5 m/s^2 brings the body to rest
    let speed = {
        let imu = lp.imu_sample();
        let (feet, _, _) = lp.step_without_command(imu.as_ref());
        feet.body_velocity_m_s[0].hypot(feet.body_velocity_m_s[1])
    };
    assert_eq!(speed, 0.0);
}
