//! End to end against the sim-plant's wire face: `hexapod-sim-plant wire` serves 18 emulated
//! AX-12A (or the ArbotiX relay in front of them) on a pseudo-terminal, `hexapod-servo-bus run`
//! drives them from JointTargets, and the positions it reports follow the targets.
//!
//! The sim-plant binary is another crate's: it is taken from the workspace's target directory
//! (`hexapod_test_support::bin`, which says how to build it when it is missing; a dev-dependency
//! cannot build another package's binary, and a test never runs a nested `cargo build`). Both
//! children share a private domain, whose iceoryx2 files go with the test, and have a hard time
//! limit (hexapod-test-support).

// Helpers outside #[test] fns panic on purpose: a failed set-up is a failed test.
#![allow(clippy::expect_used, clippy::unwrap_used)]

use std::path::Path;
use std::time::{Duration, Instant};

use hexapod_test_support::{Proc, TestDomain, bin};
use hexapod_types::ipc::Ipc;
use hexapod_types::{JOINTS, JointTargets, ServoStates, services};

/// A hard limit for each child: past it, it is killed and the test fails with its output.
const LIMIT: Duration = Duration::from_secs(120);

/// Starts the wire face and the servo bus, moves every coxa by 30 ticks from where the plant
/// stands, and checks that the reported positions follow.
fn drive_through_the_wire(tag: &str, arbotix: bool) {
    let domain = TestDomain::new(tag);
    let dir = std::env::temp_dir().join(format!("hx_servo_bus_{domain}"));
    std::fs::create_dir_all(&dir).unwrap();
    let pty = dir.join("pty");
    let mut sim_args = vec!["wire", "--pty", pty.to_str().unwrap()];
    if arbotix {
        sim_args.push("--arbotix");
    }
    let mut sim = Proc::spawn(
        domain.command(bin("hexapod-sim-plant")).args(&sim_args),
        LIMIT,
    );
    // The wire face prints the pty path once it serves (panics after 30 s).
    sim.wait_for_line(pty.to_str().unwrap(), Duration::from_secs(30));
    let stdout = sim.stdout();
    let first = stdout.lines().next().unwrap_or_default();
    assert_eq!(Path::new(first), pty);

    let transport = if arbotix { "arbotix" } else { "direct" };
    let mut bus = Proc::spawn(
        domain
            .command(env!("CARGO_BIN_EXE_hexapod-servo-bus"))
            .args([
                "run",
                "--port",
                pty.to_str().unwrap(),
                "--transport",
                transport,
            ]),
        LIMIT,
    );

    let ipc = Ipc::open("sbwiretest", &domain).unwrap();
    let mut joints = ipc.publisher::<JointTargets>(services::IK_JOINTS).unwrap();
    let states = ipc
        .subscriber::<ServoStates>(services::SERVO_STATE)
        .unwrap();

    let limit = Instant::now() + Duration::from_secs(30);
    let mut base = None;
    while base.is_none() && Instant::now() < limit {
        std::thread::sleep(Duration::from_millis(20));
        if let Some(s) = states.latest().unwrap()
            && s.online == [1; JOINTS]
            && s.present_ticks.iter().all(|t| *t > 0)
        {
            base = Some(s.present_ticks);
        }
        for c in [&sim, &bus] {
            if let Some(st) = c.try_status() {
                panic!("a process exited early: {st}\n{}", c.output());
            }
        }
    }
    let base = base.expect("no ServoStates with all 18 online within 30 s");
    let mut goal = base;
    for j in (0..JOINTS).step_by(3) {
        goal[j] = base[j] + 30;
    }
    let targets = JointTargets {
        goal_ticks: goal,
        ..JointTargets::default()
    };
    let mut last = None;
    let mut followed = false;
    while Instant::now() < limit {
        joints.publish(targets, 0).unwrap();
        std::thread::sleep(Duration::from_millis(20));
        if let Some(s) = states.latest().unwrap() {
            last = Some(s.present_ticks);
            // Coxae carry little load: within a few ticks. The others hold the body: their
            // compliance under load may leave a larger error.
            followed = (0..JOINTS).all(|j| {
                let err = (i32::from(s.present_ticks[j]) - i32::from(goal[j])).abs();
                err <= if j % 3 == 0 { 6 } else { 15 }
            });
            if followed {
                break;
            }
        }
    }
    assert!(
        followed,
        "positions did not follow: goal {goal:?}, last reported {last:?}"
    );
    bus.signal(nix::sys::signal::Signal::SIGINT);
    assert!(
        bus.wait(Duration::from_secs(15)).success(),
        "{}",
        bus.output()
    );
    sim.signal(nix::sys::signal::Signal::SIGTERM);
    sim.wait(Duration::from_secs(15));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn servo_bus_drives_the_sim_plant_wire_face_directly() {
    drive_through_the_wire("sbwire", false);
}

#[test]
fn servo_bus_drives_the_sim_plant_wire_face_through_the_arbotix() {
    drive_through_the_wire("sbwirea", true);
}
