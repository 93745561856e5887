//! The real binary end to end over a pseudo-terminal: `hexapod-servo-bus run` finds the fake
//! servos, follows JointTargets published on its domain, publishes ServoStates, holds when the
//! targets stop, and on SIGINT or SIGTERM sits down (back to the start pose), disables torque and
//! leaves nothing of its domain in /dev/shm.
//! The child has a private domain, whose iceoryx2 files go with the test, and a hard time limit
//! (hexapod-test-support).

// Helpers outside #[test] fns panic on purpose: a failed set-up is a failed test.
#![allow(clippy::expect_used, clippy::unwrap_used)]

mod common;

use std::time::{Duration, Instant};

use common::{FakeBus, PtyPeer};
use hexapod_dynamixel::reg;
use hexapod_test_support::{Proc, TestDomain};
use hexapod_types::ipc::Ipc;
use hexapod_types::{JointTargets, ServoStates, services};

#[test]
fn binary_follows_targets_holds_and_sits_down_on_sigint() {
    follow_hold_and_stop("sbproci", nix::sys::signal::Signal::SIGINT);
}

#[test]
fn binary_sits_down_on_sigterm_too() {
    follow_hold_and_stop("sbproct", nix::sys::signal::Signal::SIGTERM);
}

fn follow_hold_and_stop(tag: &str, sig: nix::sys::signal::Signal) {
    let peer = PtyPeer::start(FakeBus::phantomx(500));
    let domain = TestDomain::new(tag);
    let mut child = Proc::spawn(
        domain
            .command(env!("CARGO_BIN_EXE_hexapod-servo-bus"))
            .args([
                "run",
                "--port",
                &peer.slave_path,
                "--reply-timeout-ms",
                "30",
            ]),
        Duration::from_secs(60),
    );
    let ipc = Ipc::open("sbtest", &domain).unwrap();
    let mut joints = ipc.publisher::<JointTargets>(services::IK_JOINTS).unwrap();
    let states = ipc
        .subscriber::<ServoStates>(services::SERVO_STATE)
        .unwrap();
    let targets = JointTargets {
        goal_ticks: [540; 18],
        ..JointTargets::default()
    };

    let limit = Instant::now() + Duration::from_secs(20);
    let mut followed = false;
    while Instant::now() < limit {
        joints.publish(targets, 0).unwrap();
        std::thread::sleep(Duration::from_millis(20));
        if let Some(s) = states.latest().unwrap()
            && s.present_ticks == [540; 18]
            && s.online == [1; 18]
        {
            followed = true;
            break;
        }
        if let Some(status) = child.try_status() {
            panic!(
                "hexapod-servo-bus exited early: {status}\n{}",
                child.output()
            );
        }
    }
    assert!(followed, "the servos never reached the targets");
    // Stop the targets: the watchdog holds; states keep coming.
    std::thread::sleep(Duration::from_millis(400));
    let s = states
        .latest()
        .unwrap()
        .expect("states still published while holding");
    assert_eq!(s.present_ticks, [540; 18]);

    // The test's node goes first, so the servo-bus is the domain's last node: a clean exit must
    // then leave nothing of the domain behind (checked below, before the TestDomain's cleanup).
    drop((joints, states, ipc));
    child.signal(sig);
    // (panics with the output when it has not stopped within 10 s of the signal)
    let status = child.wait(Duration::from_secs(10));
    let stderr = child.stderr();
    assert!(status.success(), "{status}: {stderr}");
    assert!(stderr.contains("holding the last pose"), "{stderr}");
    let bus = peer.bus.lock().unwrap();
    for (id, s) in &bus.servos {
        assert_eq!(
            s.u8(reg::TORQUE_ENABLE),
            0,
            "ID {id} torque after exit: {stderr}"
        );
        assert_eq!(
            s.u16(reg::GOAL_POSITION),
            500,
            "ID {id} sat down to its start pose"
        );
    }
    assert_eq!(
        domain.files(),
        Vec::<std::path::PathBuf>::new(),
        "hexapod-servo-bus left files of its domain after a clean exit"
    );
}
