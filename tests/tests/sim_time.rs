//! A process set in simulated time (`hexapod-launch launch/sim.toml --var clock=sim`,
//! hexapod_types::clock): the real processes in lockstep with the sim-plant's clock compute
//! exactly the in-process harness's joint targets, sample for sample, with the gait's closed
//! loop and balancing on (what the plant measures feeds back into every target, so one
//! difference anywhere, in order, time or rounding, would grow); and the set runs much faster
//! than real time (the figure is hexapod-simtime-bench's).

// A failed run is the test's failure, with the set's output in the message.
#![allow(clippy::expect_used)]

use std::time::Duration;

use hexapod_recorder::AnyMessage;
use hexapod_remote::scenario::Scenario;
use hexapod_tests::sim_run::{SimRun, run_sim_args, workspace_root};
use hexapod_tests::{HarnessConfig, run_scenario};
use hexapod_types::{JointTargets, RobotDescription, services};

fn joints_of(run: &SimRun) -> Vec<JointTargets> {
    let mut j: Vec<JointTargets> = run
        .recording
        .messages
        .iter()
        .filter(|m| &*m.topic == services::IK_JOINTS)
        .filter_map(|m| match &m.message {
            AnyMessage::JointTargets(j) => Some(*j),
            _ => None,
        })
        .collect();
    j.sort_by_key(|j| j.header.seq);
    j
}

/// The launched set in sim time and the harness on one scenario: every joint target of the
/// harness's run, in order, equal to the process set's.
fn equal_to_the_harness(scenario: &str, tag: &str) {
    let path = workspace_root().join(scenario);
    let run = run_sim_args(
        &path,
        tag,
        120.0,
        Duration::from_secs(120),
        &["--var", "clock=sim", "--disable", "live"],
    )
    .expect("the set in sim time");
    assert!(
        run.status.success(),
        "the set failed: {}\n{}",
        run.status,
        run.output
    );
    let scenario = Scenario::load(&path).expect("scenario");
    let harness = run_scenario(
        &RobotDescription::phantomx(),
        &scenario,
        &HarnessConfig::default(),
    )
    .expect("harness");
    let launched = joints_of(&run);
    assert!(
        launched.len() >= harness.joints.len(),
        "the set published {} joint targets, the harness {}",
        launched.len(),
        harness.joints.len()
    );
    for (k, (h, p)) in harness.joints.iter().zip(&launched).enumerate() {
        assert_eq!(
            p.header.seq,
            k as u64 + 1,
            "the set's joint targets skip a tick before {k}"
        );
        assert_eq!(
            h.goal_ticks, p.goal_ticks,
            "tick {k} ({:.2} s): the set's goals differ from the harness's",
            harness.t_s[k]
        );
        assert_eq!(
            h.angles_rad, p.angles_rad,
            "tick {k}: the angles differ bit for bit"
        );
    }
    // The whole scenario ran in simulated time: every stamp of the joint targets is a tick's.
    let period_ns = 20_000_000;
    for (k, p) in launched.iter().enumerate() {
        assert_eq!(
            p.header.stamp_ns,
            hexapod_types::time::SIM_EPOCH_NS + k as u64 * period_ns,
            "joint targets {k} are not stamped with their tick's simulated time"
        );
    }
    eprintln!(
        "{}: {} ticks equal; the set ran {:.1} s of simulated time in {:.1} s of wall time",
        scenario.name,
        harness.joints.len(),
        launched.len() as f64 * 0.02,
        run.wall.as_secs_f64()
    );
}

#[test]
fn the_smoke_scenario_in_sim_time_gives_the_harness_joint_targets_exactly() {
    equal_to_the_harness("launch/scenarios/smoke.toml", "simtime-smoke");
}

#[test]
fn the_demo_in_sim_time_gives_the_harness_joint_targets_exactly() {
    equal_to_the_harness("launch/scenarios/demo.toml", "simtime-demo");
}
