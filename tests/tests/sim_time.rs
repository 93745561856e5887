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
use hexapod_tests::sim_run::{
    SimRun, pids_of, run_set_args, run_sim_args, run_wire_in_sim_time, workspace_root,
};
use hexapod_tests::{HarnessConfig, run_scenario};
use hexapod_types::{JointTargets, RobotDescription, ServoStates, services};
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;

fn joints_of(run: &SimRun) -> Vec<JointTargets> {
    let mut j = run.messages_on(services::IK_JOINTS, |m| match m {
        AnyMessage::JointTargets(j) => Some(*j),
        _ => None,
    });
    j.sort_by_key(|j| j.header.seq);
    j
}

/// The launched set in sim time and the harness on one scenario: every joint target of the
/// harness's run, in order, equal to the process set's.
fn equal_to_the_harness(scenario: &str, tag: &str, rate_hz: u32) {
    let path = workspace_root().join(scenario);
    let rate = format!("gait_rate={rate_hz}");
    let run = run_sim_args(
        &path,
        tag,
        120.0,
        Duration::from_secs(120),
        &["--var", "clock=sim", "--disable", "live", "--var", &rate],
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
        &HarnessConfig {
            rate_hz: f64::from(rate_hz),
            ..HarnessConfig::default()
        },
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
    let period_ns = (1e9 / f64::from(rate_hz)).round() as u64;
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
        launched.len() as f64 / f64::from(rate_hz),
        run.wall.as_secs_f64()
    );
}

#[test]
fn the_smoke_scenario_in_sim_time_gives_the_harness_joint_targets_exactly() {
    equal_to_the_harness("launch/scenarios/smoke.toml", "simtime-smoke", 50);
}

/// The lockstep at the gait's other rates, down to its slowest and up to where the sim runs
/// several control ticks per model sample: the world stepped by each rate's own period.
#[test]
fn at_20_100_and_250_hz_the_set_in_sim_time_gives_the_harness_joint_targets_exactly() {
    for rate in [100, 250, 20] {
        equal_to_the_harness(
            "launch/scenarios/smoke.toml",
            &format!("simtime-smoke-{rate}"),
            rate,
        );
    }
}

#[test]
fn the_demo_in_sim_time_gives_the_harness_joint_targets_exactly() {
    equal_to_the_harness("launch/scenarios/demo.toml", "simtime-demo", 50);
}

/// The set with the real servo-bus on the plant's wire face (`launch/sim-wire.toml`) in sim
/// time: one bus cycle per tick, every joint target written to the emulated servos before the
/// world steps (the servo states the bus reads back at that tick carry exactly those goals), the
/// states stamped with the tick's simulated time, and the robot walks the smoke scenario
/// without a fall.
#[test]
fn the_wire_set_in_sim_time_writes_every_tick_s_targets_before_the_world_steps() {
    let run = run_wire_in_sim_time("launch/scenarios/smoke.toml", "simtime-wire")
        .expect("the wire set in sim time");
    let joints = joints_of(&run);
    let mut states: Vec<ServoStates> = run.messages_on(services::SERVO_STATE, |m| match m {
        AnyMessage::ServoStates(s) => Some(*s),
        _ => None,
    });
    states.sort_by_key(|s| s.header.seq);
    // the scenario is 8 s and a 1 s grace; the gait starts within its first ticks
    assert!(joints.len() >= 8 * 50, "{} joint targets", joints.len());
    let period_ns = 20_000_000;
    let mut matched = 0;
    for j in &joints {
        // the bus cycle of the tick the targets were computed at
        let tick = (j.header.stamp_ns - hexapod_types::time::SIM_EPOCH_NS) / period_ns;
        let s = states
            .iter()
            .find(|s| s.header.stamp_ns == j.header.stamp_ns)
            .unwrap_or_else(|| panic!("no servo states at tick {tick}"));
        assert_eq!(
            s.goal_ticks, j.goal_ticks,
            "tick {tick}: the bus did not write the tick's targets before the world stepped"
        );
        matched += 1;
    }
    assert_eq!(matched, joints.len());
    for s in &states {
        assert_eq!(
            (s.header.stamp_ns - hexapod_types::time::SIM_EPOCH_NS) % period_ns,
            0,
            "servo states stamped off the simulated clock"
        );
    }
    let (moved, fell) = run.travel().expect("ground truth in the recording");
    assert!(moved > 0.08, "the body moved only {moved:.3} m");
    assert!(!fell, "the robot fell");
    eprintln!(
        "wire set in sim time: {} ticks written, {:.1} s simulated in {:.1} s of wall time",
        joints.len(),
        joints.len() as f64 * 0.02,
        run.wall.as_secs_f64()
    );
}

/// Every follower the launcher restarts, SIGKILLed in turn in the middle of the demo in sim
/// time: the plant's clock waits for the dead one, repeats the phase to its restart, and the set
/// plays the demo to its end without a fall, the summary naming each restart.
#[test]
fn gait_ik_and_imu_killed_in_sim_time_are_waited_for_and_the_demo_ends() {
    let path = workspace_root().join("launch/scenarios/demo.toml");
    let mut kills: Vec<(&str, Duration, Option<i32>)> = vec![
        ("hexapod-gait", Duration::from_millis(1500), None),
        ("hexapod-ik", Duration::from_millis(2500), None),
        ("hexapod-imu", Duration::from_millis(3500), None),
    ];
    let run = run_set_args(
        "launch/sim.toml",
        &path,
        "simtime-kills",
        120.0,
        Duration::from_secs(120),
        &["--var", "clock=sim", "--disable", "live"],
        |elapsed, domain| {
            for (program, at, killed) in kills.iter_mut() {
                if killed.is_none()
                    && elapsed >= *at
                    && let Some(pid) = pids_of(program, domain).first()
                {
                    kill(Pid::from_raw(*pid), Signal::SIGKILL).expect("SIGKILL");
                    *killed = Some(*pid);
                }
            }
        },
    )
    .expect("the set in sim time");
    assert!(
        run.status.success(),
        "the set failed: {}\n{}",
        run.status,
        run.output
    );
    for (program, _, killed) in &kills {
        assert!(
            killed.is_some(),
            "{program} was not found to kill:\n{}",
            run.output
        );
    }
    let summary = run.summary_txt.as_deref().expect("summary.txt");
    for name in ["gait", "ik", "imu"] {
        assert!(
            summary.contains(&format!("{name}: killed by SIGKILL; restarted")),
            "{name}'s restart not in the summary:\n{summary}"
        );
    }
    // the demo played to its end (61 s and the grace) in simulated time, and the robot stood
    let plant_line = run
        .output
        .lines()
        .find(|l| l.contains("of simulated time in"))
        .expect("the plant's last line");
    let sim_s: f64 = plant_line
        .split_whitespace()
        .zip(plant_line.split_whitespace().skip(3))
        .find(|(_, w)| *w == "simulated")
        .and_then(|(v, _)| v.parse().ok())
        .expect("the simulated time");
    assert!(sim_s >= 61.0, "only {sim_s} s simulated:\n{plant_line}");
    let (moved, fell) = run.travel().expect("ground truth");
    assert!(!fell, "the robot fell");
    assert!(moved > 0.2, "the body moved only {moved:.3} m");
}
