//! The servo-side goal limit (`hexapod_dynamixel::limit`, applied by the servo-bus and the sim's
//! services face) is defence in depth: it must never cut what the controller plans for a normal
//! walk, or the robot would lag its plan and the gait's workspace checks would no longer hold.
//! This runs the demo, the stick storm and the body-control scenario through the very gait and IK cores at several control
//! rates and checks every per-period goal step against the limit the servo-bus builds from the
//! robot description for that rate.

// Test helpers: a failed set-up is a failed test.
#![allow(clippy::expect_used)]

use hexapod_dynamixel::limit::SlewLimit;
use hexapod_remote::scenario::Scenario;
use hexapod_tests::sim_run::workspace_root;
use hexapod_tests::{HarnessConfig, run_scenario};
use hexapod_types::RobotDescription;

/// The limit as the servo-bus builds it (`hexapod_servo_bus::driver::slew_limit`): the servo
/// model's saturation speed, the tick size, the control period.
fn servo_limit(desc: &RobotDescription, rate_hz: f64) -> SlewLimit {
    SlewLimit::from_deg(
        desc.servo.model.saturation_deg_s,
        desc.rad_per_tick().to_degrees(),
        1.0 / rate_hz,
        desc.servo.ticks.saturating_sub(1),
    )
}

fn largest_goal_step(scenario: &str, rate_hz: f64) -> (u16, u16) {
    let desc = RobotDescription::phantomx();
    let path = workspace_root().join("launch/scenarios").join(scenario);
    let scenario = Scenario::load(&path).expect("shipped scenario");
    let config = HarnessConfig {
        rate_hz,
        ..HarnessConfig::default()
    };
    let trace = run_scenario(&desc, &scenario, &config).expect("harness");
    assert!(trace.joints.len() > 100, "{} ticks", trace.joints.len());
    let largest = trace
        .joints
        .windows(2)
        .flat_map(|w| {
            w[0].goal_ticks
                .iter()
                .zip(&w[1].goal_ticks)
                .map(|(a, b)| a.abs_diff(*b))
        })
        .max()
        .unwrap_or(0);
    let limit = servo_limit(&desc, rate_hz).max_step(1.0 / rate_hz);
    (largest, limit)
}

#[test]
fn the_servo_limit_never_cuts_a_planned_walk_at_any_control_rate() {
    for scenario in ["demo.toml", "stick-storm.toml", "body.toml"] {
        for rate_hz in [20.0, 50.0, 100.0, 200.0, 500.0, 1000.0] {
            let (largest, limit) = largest_goal_step(scenario, rate_hz);
            eprintln!("{scenario} at {rate_hz} Hz: largest goal step {largest}, limit {limit}");
            // Something moves (the check is not vacuous) and nothing outruns the servo.
            assert!(largest > 0, "{scenario} at {rate_hz} Hz: nothing moved");
            assert!(
                largest <= limit,
                "{scenario} at {rate_hz} Hz: a planned goal step of {largest} ticks, the \
                 servo-side limit is {limit}: the limiter would cut a normal walk"
            );
        }
    }
}
