//! The sim survives its own restart (issue 14): `services --snapshot FILE` killed with SIGKILL
//! and started again with the same FILE resumes the world it had (sim time, body, floor, servo
//! registers), with the outage not simulated; a malformed FILE is reported and the world starts
//! fresh. Real binaries in a private domain, hard time limits.

// Test code: a failed step is a failed test.
#![allow(clippy::expect_used, clippy::unwrap_used)]

use std::path::Path;
use std::time::{Duration, Instant};

use hexapod_sim_plant::{Plant, PlantConfig, SnapshotFile};
use hexapod_test_support::{Proc, TestDomain};
use hexapod_types::ipc::{Ipc, Subscriber};
use hexapod_types::{
    BodyTruth, JointTargets, RobotDescription, ServoStates, SimControl, services, sim_command,
};
use nix::sys::signal::Signal;

const LIMIT: Duration = Duration::from_secs(60);
/// The plant's default publish period (`--rate-hz 100`).
const PERIOD_S: f64 = 0.01;

fn plant(domain: &TestDomain, snapshot: &Path) -> Proc {
    let mut cmd = domain.command(env!("CARGO_BIN_EXE_hexapod-sim-plant"));
    cmd.arg("services")
        .arg("--no-noise")
        .arg("--snapshot")
        .arg(snapshot);
    Proc::spawn(&mut cmd, LIMIT)
}

/// The first truth that arrives within `limit`.
fn next_truth(truth: &Subscriber<BodyTruth>, p: &Proc, limit: Duration) -> BodyTruth {
    let end = Instant::now() + limit;
    loop {
        let mut got = None;
        truth
            .drain(|t| {
                got.get_or_insert(t);
            })
            .expect("receive truth");
        if let Some(t) = got {
            return t;
        }
        assert!(Instant::now() < end, "no truth:\n{}", p.output());
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f64>().sqrt()
}

#[test]
fn a_plant_killed_and_restarted_resumes_its_world_from_the_snapshot() {
    let domain = TestDomain::new("plant-restart");
    let dir = tempfile::tempdir().expect("temp dir");
    let file = dir.path().join("plant-snapshot.json");
    let mut first = plant(&domain, &file);
    let ipc = Ipc::open("test", &domain).expect("test node");
    let truth = ipc
        .subscriber::<BodyTruth>(services::SIM_TRUTH)
        .expect("truth subscriber");
    let states = ipc
        .subscriber::<ServoStates>(services::SERVO_STATE)
        .expect("servo state subscriber");
    domain.wait_for_service(services::SERVO_STATE, Duration::from_secs(20));

    // a world unlike a fresh one: the floor rolled 6 degrees, LM coxa (index 3) turned 60 ticks
    let roll = 6f64.to_radians();
    let d = RobotDescription::phantomx();
    let mut targets = JointTargets {
        goal_ticks: Plant::new(&d, PlantConfig::without_noise()).stance_ticks(),
        ..JointTargets::default()
    };
    targets.goal_ticks[3] -= 60;
    let goal = targets.goal_ticks[3];
    {
        let mut joints = ipc
            .publisher::<JointTargets>(services::IK_JOINTS)
            .expect("joints publisher");
        let mut control = ipc
            .publisher::<SimControl>(services::SIM_CONTROL)
            .expect("control publisher");
        let floor = SimControl {
            command: sim_command::FLOOR_STEP,
            floor_rpy_rad: [roll, 0.0, 0.0],
            ..SimControl::default()
        };
        let end = Instant::now() + Duration::from_secs(20);
        let (mut tilted, mut turned) = (false, false);
        while !(tilted && turned) {
            assert!(
                Instant::now() < end,
                "the world did not change:\n{}",
                first.output()
            );
            joints.publish(targets, 0).expect("publish joints");
            if !tilted {
                control.publish(floor, 0).expect("publish control");
            }
            std::thread::sleep(Duration::from_millis(20));
            truth
                .drain(|t| tilted |= (t.floor_rpy_rad[0] - roll).abs() < 1e-12)
                .expect("receive truth");
            states
                .drain(|s| turned = s.present_ticks[3].abs_diff(goal) <= 3)
                .expect("receive states");
        }
        // the publishers go before the kill: whatever the restarted plant knows of this world
        // comes from its snapshot, not from a sample kept for late subscribers
    }
    std::thread::sleep(Duration::from_millis(500));
    assert!(!first.stderr().contains("resuming"), "{}", first.output());
    assert!(
        !first.stderr().contains("world reset"),
        "{}",
        first.output()
    );
    first.signal(Signal::SIGKILL);
    let status = first.wait(Duration::from_secs(10));
    assert!(!status.success(), "killed: {status}");
    // the last truth the plant published before it died
    let mut last = None;
    truth.drain(|t| last = Some(t)).expect("receive truth");
    let last = last.expect("truths before the kill");
    assert!(file.is_file(), "the snapshot is on disk");
    states.drain(|_| {}).expect("receive states");

    // down for two seconds: a world that went on meanwhile would be 2 s later
    std::thread::sleep(Duration::from_secs(2));
    let second = plant(&domain, &file);
    // the line's end: stderr is unbuffered, a line may arrive in pieces
    let line = second.wait_for_line("is not simulated)", Duration::from_secs(20));
    assert!(line.contains("resuming the world of"), "{line}");
    assert!(line.contains(&file.display().to_string()), "{line}");
    let t = next_truth(&truth, &second, Duration::from_secs(20));
    assert!(
        t.sim_time_s >= last.sim_time_s - PERIOD_S - 1e-9,
        "sim time went back: {} after {}",
        t.sim_time_s,
        last.sim_time_s
    );
    assert!(
        t.sim_time_s < last.sim_time_s + 1.0,
        "the outage was simulated: {} after {}",
        t.sim_time_s,
        last.sim_time_s
    );
    assert!(
        distance(t.position_m, last.position_m) < 1e-3,
        "the body moved: {:?} -> {:?}",
        last.position_m,
        t.position_m
    );
    assert!(
        (t.floor_rpy_rad[0] - roll).abs() < 1e-12 && t.floor_rpy_rad[1] == 0.0,
        "the floor kept: {:?}",
        t.floor_rpy_rad
    );
    assert_eq!(t.contact, last.contact);
    let end = Instant::now() + Duration::from_secs(20);
    let mut state = None;
    while state.is_none() {
        assert!(
            Instant::now() < end,
            "no servo states:\n{}",
            second.output()
        );
        states.drain(|s| state = Some(s)).expect("receive states");
        std::thread::sleep(Duration::from_millis(10));
    }
    let s = state.expect("states");
    assert!(
        s.present_ticks[3].abs_diff(goal) <= 3,
        "LM coxa still at its goal: {s:?}"
    );
    assert!(!second.stderr().contains("panicked"), "{}", second.output());
    drop(second);
}

/// A snapshot cut short.
const BAD: &[u8] = b"{\"format\":\"hexapod-sim-plant snapshot\",\"version\":1,\"sim";

#[test]
fn a_malformed_snapshot_is_reported_and_the_world_starts_fresh() {
    let domain = TestDomain::new("plant-badsnap");
    let dir = tempfile::tempdir().expect("temp dir");
    let file = dir.path().join("plant-snapshot.json");
    std::fs::write(&file, BAD).expect("write");
    let p = plant(&domain, &file);
    // the fault line's end (the banner ends in `world reset` too)
    let line = p.wait_for_line("): world reset", Duration::from_secs(20));
    assert!(line.contains("refused"), "{line}");
    let aside = dir.path().join("plant-snapshot.json.refused");
    assert!(line.contains(&aside.display().to_string()), "{line}");
    assert_eq!(
        std::fs::read(&aside).expect("the refused snapshot put aside"),
        BAD,
        "kept as it was"
    );
    assert!(line.contains(&file.display().to_string()), "{line}");
    let ipc = Ipc::open("test", &domain).expect("test node");
    let truth = ipc
        .subscriber::<BodyTruth>(services::SIM_TRUTH)
        .expect("truth subscriber");
    let t = next_truth(&truth, &p, Duration::from_secs(20));
    assert!(t.sim_time_s < 5.0, "a fresh world: {t:?}");
    assert_eq!(t.floor_rpy_rad, [0.0; 3]);
    assert_eq!(t.fallen, 0);
    // and it keeps its own world in the file from now on
    let end = Instant::now() + Duration::from_secs(20);
    loop {
        if let Ok(Some(s)) = SnapshotFile::new(&file).load() {
            assert!(s.sim_time_s < t.sim_time_s + 5.0, "{}", s.sim_time_s);
            break;
        }
        assert!(Instant::now() < end, "no snapshot written:\n{}", p.output());
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(p.try_status().is_none(), "still running:\n{}", p.output());
    assert!(!p.stderr().contains("panicked"), "{}", p.output());
    drop(p);
}
