//! The two-host test on one machine: the robot's side (the sim: imu sim, sim-plant services,
//! gait, ik, and its link) in one domain, the laptop's side (its link and the scripted remote
//! playing launch/scenarios/smoke.toml) in another, joined only by the two links over Zenoh on
//! loopback. The laptop's commands walk the robot's sim; then the laptop's link is killed
//! (SIGKILL, no goodbye), and the robot's gait must publish stop targets (the STOPPED flag) by its
//! own stale-command deadline: within 500 ms of the last command that arrived, plus at most one
//! control period for the tick that runs the stop. Nothing else on the robot acts on the link's
//! loss; the stop targets still carry the origin of that last command, stamped on the laptop's
//! clock, as it crossed.

mod common;

use std::time::{Duration, Instant};

use hexapod_test_support::{Proc, TestDomain, bin};
use hexapod_types::ipc::Ipc;
use hexapod_types::messages::feet_flags;
use hexapod_types::time::monotonic_ns;
use hexapod_types::{FootTargets, MotionCommand, services};
use nix::sys::signal::Signal;

/// The gait's stale-command deadline (hexapod_gait::COMMAND_TIMEOUT_NS; the gait is not a
/// dependency of this crate, no process crate depends on another).
const COMMAND_TIMEOUT_NS: u64 = 500_000_000;
/// One control period at the gait's default 50 Hz, and scheduling slack on a loaded machine.
const PERIOD_NS: u64 = 20_000_000;
const SLACK_NS: u64 = 30_000_000;

fn spawn(domain: &TestDomain, name: &str, args: &[&str]) -> Proc {
    Proc::spawn(
        domain.command(bin(name)).args(args),
        Duration::from_secs(120),
    )
}

#[test]
fn the_laptop_walks_the_robot_and_losing_the_link_stops_it_within_the_deadline() {
    let robot = TestDomain::new("2h-robot");
    let laptop = TestDomain::new("2h-laptop");
    let port = common::free_port();
    let scenario = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../launch/scenarios/smoke.toml"
    );

    let _imu = spawn(
        &robot,
        "hexapod-imu",
        &["sim", "--no-mag", "--bias-seconds", "0.5"],
    );
    let _plant = spawn(&robot, "hexapod-sim-plant", &["services"]);
    let _ik = spawn(&robot, "hexapod-ik", &[]);
    let _gait = spawn(&robot, "hexapod-gait", &[]);
    let robot_link = common::robot_link(&robot, port, &["--sim"]);
    let laptop_link = common::laptop_link(&laptop, port, &["--sim"]);

    let r = Ipc::open("test-robot", robot.name()).unwrap();
    let feet = r.subscriber::<FootTargets>(services::GAIT_FEET).unwrap();
    let cmds = r
        .subscriber::<MotionCommand>(services::MOTION_COMMAND)
        .unwrap();

    // The link is up when the robot's servo states appear on the laptop's side.
    laptop.wait_for_service(services::SERVO_STATE, Duration::from_secs(60));
    let remote = spawn(&laptop, "hexapod-remote", &["script", scenario]);

    // Walk: feet published with a forward body velocity, not stopped.
    let start = Instant::now();
    let mut walking_since: Option<Instant> = None;
    let mut last_cmd_arrival = 0u64;
    let mut last_cmd_origin = 0u64;
    while walking_since.is_none_or(|t| t.elapsed() < Duration::from_millis(500)) {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "the robot did not walk on the laptop's commands\nrobot link:\n{}\nlaptop link:\n{}\nremote:\n{}",
            robot_link.output(),
            laptop_link.output(),
            remote.output()
        );
        std::thread::sleep(Duration::from_millis(10));
        cmds.drain(|c| {
            last_cmd_arrival = monotonic_ns();
            last_cmd_origin = c.header.origin_ns;
        })
        .unwrap();
        feet.drain(|f| {
            let walking = f.body_velocity_m_s[0] > 0.01 && f.flags & feet_flags::STOPPED == 0;
            if walking && walking_since.is_none() {
                walking_since = Some(Instant::now());
            }
        })
        .unwrap();
    }

    laptop_link.signal(Signal::SIGKILL);
    let killed_ns = monotonic_ns();

    // The first stop after the kill, and the last command that came before it.
    let mut stop: Option<FootTargets> = None;
    let mut after_stop_walking = 0;
    let wait = Instant::now();
    while wait.elapsed() < Duration::from_secs(3) {
        std::thread::sleep(Duration::from_millis(5));
        cmds.drain(|c| {
            last_cmd_arrival = monotonic_ns();
            last_cmd_origin = c.header.origin_ns;
        })
        .unwrap();
        feet.drain(|f| {
            let stopped = f.flags & feet_flags::STOPPED != 0;
            match stop {
                None if stopped && f.header.stamp_ns > killed_ns => stop = Some(f),
                Some(_) if !stopped => after_stop_walking += 1,
                _ => {}
            }
        })
        .unwrap();
    }
    let stop = stop.unwrap_or_else(|| {
        panic!(
            "no stop in 3 s after the laptop's link died\nrobot link:\n{}",
            robot_link.output()
        )
    });
    let since_last = stop.header.stamp_ns.saturating_sub(last_cmd_arrival);
    let since_kill = stop.header.stamp_ns.saturating_sub(killed_ns);
    eprintln!(
        "stop {:.0} ms after the kill, {:.0} ms after the last command arrived",
        since_kill as f64 / 1e6,
        since_last as f64 / 1e6
    );
    assert!(
        last_cmd_arrival < killed_ns + 50_000_000,
        "commands went on after the kill"
    );
    // It is the deadline that stopped it (not sooner, so nothing else acted) ...
    assert!(
        since_last + PERIOD_NS >= COMMAND_TIMEOUT_NS,
        "stopped {since_last} ns after the last command: before the deadline"
    );
    // ... and within it, plus the tick that runs the stop.
    assert!(
        since_last <= COMMAND_TIMEOUT_NS + PERIOD_NS + SLACK_NS,
        "stopped {since_last} ns after the last command"
    );
    assert_eq!(after_stop_walking, 0, "the robot walked again with no link");
    // The stop follows the last command that crossed, stamped on the laptop's clock.
    assert_eq!(stop.header.origin_ns, last_cmd_origin);
}
