//! The `hexapod-gait` binary: argument errors, and real runs in their own domains (commands in,
//! foot targets out with the command's origin, a stale command means stop and one fault; servo
//! states in: the start from their pose, the hold while they are silent). Every
//! run has a private domain, whose iceoryx2 files go with the test, and a hard time limit
//! (hexapod-test-support).

use std::process::Output;
use std::time::{Duration, Instant};

use hexapod_test_support::{Proc, TestDomain};
use hexapod_types::chain::KinematicChain;
use hexapod_types::ipc::Ipc;
use hexapod_types::{
    Diagnostics, FootTargets, MotionCommand, RobotDescription, ServoStates, feet_flags,
    read_fixed_text, services,
};

const BIN: &str = env!("CARGO_BIN_EXE_hexapod-gait");

/// A hard limit for one child: past it, it is killed and the test fails with its output.
const LIMIT: Duration = Duration::from_secs(60);

/// Runs the binary with `args` to its end in a domain of its own, within [`LIMIT`].
fn run(args: &[&str], backtrace: bool) -> Output {
    let domain = TestDomain::new("gaitcli");
    let mut cmd = domain.command(BIN);
    cmd.args(args);
    if backtrace {
        cmd.env("RUST_BACKTRACE", "1");
    }
    let mut p = Proc::spawn(&mut cmd, LIMIT);
    let status = p.wait(LIMIT);
    Output {
        status,
        stdout: p.stdout().into_bytes(),
        stderr: p.stderr().into_bytes(),
    }
}

#[test]
fn out_of_range_rate_is_a_clear_error() {
    let out = run(&["--rate", "10"], false);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--rate") && err.contains("20..=1000"), "{err}");
}

#[test]
fn help_names_the_options() {
    let out = run(&["--help"], false);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for opt in ["--domain", "--robot", "--rate"] {
        assert!(text.contains(opt), "{text}");
    }
}

#[test]
fn a_missing_robot_file_is_named() {
    let out = run(&["--robot", "/nonexistent/robot.toml"], true);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    // one line in the stack's error style, the file named, no anyhow report or backtrace
    assert!(
        err.starts_with(
            "hexapod-gait: error: cannot load the robot description /nonexistent/robot.toml"
        ),
        "{err}"
    );
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(
        !err.contains("Caused by") && !err.contains("backtrace"),
        "{err}"
    );
}

#[test]
fn walks_on_commands_and_stops_when_they_go_stale() {
    let domain = TestDomain::new("gaitbin");
    let _running = Proc::spawn(domain.command(BIN).args(["--rate", "100"]), LIMIT);
    let ipc = Ipc::open("gaittest", &domain).expect("ipc");
    let mut cmd_pub = ipc
        .publisher::<MotionCommand>(services::MOTION_COMMAND)
        .expect("publisher");
    let feet = ipc
        .subscriber::<FootTargets>(services::GAIT_FEET)
        .expect("subscriber");
    let diag = ipc
        .subscriber::<Diagnostics>(&services::diag("gait"))
        .expect("diag subscriber");
    let cmd = MotionCommand {
        velocity_m_s: [0.05, 0.0],
        ..MotionCommand::default()
    };
    // Walk for a while: commands at 20 Hz with a known origin.
    // (At least 2.5 s, so diagnostics tell how many faults there were before the silence.)
    let start = Instant::now();
    let mut last_command_ns = 0;
    let mut walked = false;
    let mut origin_seen = false;
    let mut faults_before = None;
    while start.elapsed() < Duration::from_secs(10)
        && !(walked
            && origin_seen
            && faults_before.is_some()
            && start.elapsed() > Duration::from_millis(2500))
    {
        last_command_ns = cmd_pub.publish(cmd, 4242).expect("publish").stamp_ns;
        std::thread::sleep(Duration::from_millis(50));
        feet.drain(|f| {
            origin_seen |= f.header.origin_ns == 4242;
            walked |= f.body_velocity_m_s[0] > 0.04;
        })
        .expect("receive");
        diag.drain(|d| faults_before = Some(d.faults))
            .expect("receive diagnostics");
    }
    let faults_before = faults_before.expect("the gait publishes diagnostics");
    assert!(origin_seen, "the command's origin is carried");
    assert!(walked, "the body walks at the commanded speed");
    // Go silent: more than 500 ms after the last command the gait stops on its own and says so
    // once. Judged on the stamps, not the test's clock: a stop's tick came after its stamp and
    // the command arrived after its own, so a stop stamped 500 ms or less after the last
    // command would break the rule (`hexapod_gait::events`; the in-process harness pins the same
    // rule tick for tick in the tests crate's locomotion test).
    let silent = Instant::now();
    let mut first_stop_ns = None;
    let mut fault = String::new();
    let mut faults_after = faults_before;
    while silent.elapsed() < Duration::from_secs(4) {
        std::thread::sleep(Duration::from_millis(50));
        feet.drain(|f| {
            if f.flags & feet_flags::STOPPED != 0 {
                first_stop_ns.get_or_insert(f.header.stamp_ns);
            }
        })
        .expect("receive");
        diag.drain(|d| {
            fault = read_fixed_text(&d.last_fault);
            faults_after = d.faults;
        })
        .expect("receive diagnostics");
    }
    let stop_ns = first_stop_ns.expect("a stale command stops the robot");
    let after_ms = stop_ns.saturating_sub(last_command_ns) as f64 / 1e6;
    assert!(
        after_ms > 500.0,
        "stopped {after_ms:.1} ms after the last command"
    );
    // (well before the 4 s of silence are up, however loaded the machine)
    assert!(
        after_ms < 2500.0,
        "stopped only {after_ms:.1} ms after the last command"
    );
    assert!(fault.contains("no motion command"), "{fault:?}");
    assert_eq!(faults_after, faults_before + 1, "said once");
}

/// The binary turns servo states into the core's events: it starts from their pose (its first
/// targets a bounded step from the feet they give), holds while they are silent (flagged) and
/// resumes when they come back. The rules themselves are pinned in the library
/// (`hexapod_gait::events`); this checks the wiring.
#[test]
fn starts_from_the_servo_states_and_holds_while_they_are_silent() {
    let domain = TestDomain::new("gaitservo");
    let ipc = Ipc::open("gaittest", &domain).expect("ipc");
    let mut states_pub = ipc
        .publisher::<ServoStates>(services::SERVO_STATE)
        .expect("publisher");
    let feet = ipc
        .subscriber::<FootTargets>(services::GAIT_FEET)
        .expect("subscriber");
    let _running = Proc::spawn(&mut domain.command(BIN), LIMIT);
    // every servo centred: the feet 209 mm out and 111 mm down, far from the stance
    let states = ServoStates {
        present_ticks: [512; 18],
        online: [1; 18],
        ..ServoStates::default()
    };
    let pose = KinematicChain::new(&RobotDescription::phantomx()).feet_from_ticks(&[512; 18]);
    let mut first: Option<FootTargets> = None;
    let start = Instant::now();
    while first.is_none() && start.elapsed() < Duration::from_secs(20) {
        states_pub.publish(states, 0).expect("publish");
        std::thread::sleep(Duration::from_millis(20));
        feet.drain(|f| {
            first.get_or_insert(f);
        })
        .expect("receive");
    }
    let first = first.expect("the gait publishes once servo states come");
    for (leg, (a, b)) in first.feet_m.iter().zip(&pose).enumerate() {
        let d = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
        assert!(
            d < 0.02,
            "leg {leg}: first target {a:?}, the servos' foot {b:?}"
        );
    }
    // silence: the gait holds, flagged
    let quiet = Instant::now();
    let mut held = false;
    while !held && quiet.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(20));
        feet.drain(|f| held |= f.flags & feet_flags::HOLDING != 0)
            .expect("receive");
    }
    assert!(held, "silent servo states hold the gait");
    // states again: the hold ends
    let back = Instant::now();
    let mut resumed = false;
    while !resumed && back.elapsed() < Duration::from_secs(10) {
        states_pub.publish(states, 0).expect("publish");
        std::thread::sleep(Duration::from_millis(20));
        feet.drain(|f| resumed |= f.flags & feet_flags::HOLDING == 0)
            .expect("receive");
    }
    assert!(resumed, "servo states back end the hold");
}
