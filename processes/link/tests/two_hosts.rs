//! The two-host test on one machine: the robot's side (the sim: imu sim, sim-plant services,
//! gait, ik, and its link) in one domain, the laptop's side (its link and the scripted remote
//! playing launch/scenarios/smoke.toml) in another, joined only by the two links over Zenoh on
//! loopback. The laptop's commands walk the robot's sim; then the laptop's link is killed
//! (SIGKILL, no goodbye), and the robot's gait must publish stop targets (the STOPPED flag) by its
//! own stale-command deadline: within 500 ms of the last command that arrived, plus at most one
//! control period for the tick that runs the stop. Nothing else on the robot acts on the link's
//! loss; the stop targets still carry the origin of that last command, stamped on the laptop's
//! clock, as it crossed.
//!
//! Twice: over loopback with explicit endpoints, and with each link in a network namespace of
//! its own joined by a veth pair (a robot and a laptop on one LAN) with no endpoint given, found
//! by multicast scouting: the defaults a user gets.

// A setup step that fails is a failed test: it panics with the error.
#![allow(clippy::unwrap_used)]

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
    let robot_link = || common::robot_link(&robot, port, &["--sim"]);
    let laptop_link = || common::laptop_link(&laptop, port, &["--sim"]);
    walk_then_lose_the_link(&robot, &laptop, robot_link, laptop_link);
}

/// The same over a real network path with the defaults a user gets: each link in a network
/// namespace of its own (a robot and a laptop on one LAN, a veth pair between them), with no
/// endpoint given at all: they find each other by Zenoh's multicast scouting over the veth.
/// Needs root (or CAP_NET_ADMIN) for `ip netns`; elsewhere it says so and checks nothing.
#[test]
fn over_a_lan_in_two_network_namespaces_the_default_links_find_each_other() {
    let Some(lan) = common::Lan::create() else {
        return;
    };
    let robot = TestDomain::new("2n-robot");
    let laptop = TestDomain::new("2n-laptop");
    let robot_link = || lan.robot_link(&robot, &["--sim"]);
    let laptop_link = || lan.laptop_link(&laptop, &["--sim"]);
    walk_then_lose_the_link(&robot, &laptop, robot_link, laptop_link);
}

/// The robot's sim in `robot` and its link; the laptop's link and scripted remote in `laptop`.
/// The laptop walks the robot; then its link is killed and the robot must stop by the gait's own
/// deadline.
fn walk_then_lose_the_link(
    robot: &TestDomain,
    laptop: &TestDomain,
    robot_link: impl FnOnce() -> Proc,
    laptop_link: impl FnOnce() -> Proc,
) {
    let scenario = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../launch/scenarios/smoke.toml"
    );

    let _imu = spawn(
        robot,
        "hexapod-imu",
        &["sim", "--no-mag", "--bias-seconds", "0.5"],
    );
    let _plant = spawn(robot, "hexapod-sim-plant", &["services"]);
    let _ik = spawn(robot, "hexapod-ik", &[]);
    let _gait = spawn(robot, "hexapod-gait", &[]);
    let robot_link = robot_link();
    let laptop_link = laptop_link();

    let r = Ipc::open("test-robot", robot.name()).unwrap();
    let feet = r.subscriber::<FootTargets>(services::GAIT_FEET).unwrap();
    let cmds = r
        .subscriber::<MotionCommand>(services::MOTION_COMMAND)
        .unwrap();

    // The link is up when the robot's servo states appear on the laptop's side.
    laptop.wait_for_service(services::SERVO_STATE, Duration::from_secs(60));
    let remote = spawn(laptop, "hexapod-remote", &["script", scenario]);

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

    // Every feet message from now on, and every command that still arrives (samples already on
    // their way when the link died, or held up by a slow discovery cycle in a debug build on a
    // loaded machine, may land after the kill).
    let mut after: Vec<FootTargets> = Vec::new();
    let wait = Instant::now();
    while wait.elapsed() < Duration::from_secs(3) {
        std::thread::sleep(Duration::from_millis(5));
        cmds.drain(|c| {
            last_cmd_arrival = monotonic_ns();
            last_cmd_origin = c.header.origin_ns;
        })
        .unwrap();
        feet.drain(|f| after.push(f)).unwrap();
    }
    // By the deadline after the last command of all (plus the tick that runs the stop) the
    // robot is stopped, and stays so: every target from then on has STOPPED. (It may have
    // stopped sooner: a stall of the link before the kill lets the deadline pass earlier.)
    // HOLDING (the servo states went quiet: on a loaded machine the plant can lag) holds the
    // last targets, not walking either.
    let stopped = |f: &FootTargets| f.flags & (feet_flags::STOPPED | feet_flags::HOLDING) != 0;
    let by = last_cmd_arrival + COMMAND_TIMEOUT_NS + PERIOD_NS + SLACK_NS;
    let late: Vec<&FootTargets> = after.iter().filter(|f| f.header.stamp_ns > by).collect();
    assert!(
        late.len() > 50,
        "the gait went quiet after the link died ({} targets)\nrobot link:\n{}",
        late.len(),
        robot_link.output()
    );
    let walking = late.iter().filter(|f| !stopped(f)).count();
    assert_eq!(
        walking,
        0,
        "the robot still walked after the deadline: {:?}",
        late.iter().map(|f| f.flags).collect::<Vec<_>>()
    );
    let first_stop = after
        .iter()
        .find(|f| stopped(f) && f.header.stamp_ns > killed_ns)
        .copied()
        .unwrap_or_else(|| panic!("no stop after the kill"));
    eprintln!(
        "stopped {:.0} ms after the kill; last command arrived {:.0} ms after the kill",
        first_stop.header.stamp_ns.saturating_sub(killed_ns) as f64 / 1e6,
        last_cmd_arrival as f64 / 1e6 - killed_ns as f64 / 1e6,
    );
    assert!(
        last_cmd_arrival < killed_ns + 1_000_000_000,
        "commands kept coming a second after the laptop's link died"
    );
    // The stop is the gait's stale stop of the last command that crossed (nothing else on the
    // robot acted): it carries that command's origin, stamped on the laptop's clock.
    let stop = late[0];
    assert_eq!(stop.header.origin_ns, last_cmd_origin);
}
