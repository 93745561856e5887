//! Two processes: this test publishes FootTargets on its own domain, the real `hexapod-ik` binary
//! answers, and every answer must equal the library's result for the same input, with the input's
//! seq and origin stamp carried. The child is always stopped (SIGTERM, then SIGKILL) and must
//! exit cleanly on SIGTERM; its domain's iceoryx2 files go with the test (hexapod-test-support),
//! pass or fail.

// Test code: a failed expectation in a helper is the test failing, with its message.
#![allow(clippy::expect_used)]

use std::time::{Duration, Instant};

use hexapod_ik::{Ik, IkOptions, Kinematics};
use hexapod_test_support::{Proc, TestDomain};
use hexapod_types::ipc::Ipc;
use hexapod_types::{
    Diagnostics, FootTargets, Header, JointTargets, LEGS, RobotDescription, leg_status, services,
};
use iceoryx2::prelude::CallbackProgression;
use nix::sys::signal::Signal;

const BIN: &str = env!("CARGO_BIN_EXE_hexapod-ik");

/// A hard limit for the child: past it, it is killed and the test fails with its output.
const LIMIT: Duration = Duration::from_secs(60);

/// `hexapod-ik` in `domain` (stopped, SIGTERM then SIGKILL, however the test ends).
fn spawn(domain: &TestDomain, extra: &[&str]) -> Proc {
    Proc::spawn(domain.command(BIN).args(extra), LIMIT)
}

/// SIGTERM, and the exit status within 5 s (None, and SIGKILL when the Proc drops, after that).
fn stop(child: &mut Proc) -> Option<std::process::ExitStatus> {
    child.signal(Signal::SIGTERM);
    let deadline = Instant::now() + Duration::from_secs(5);
    while Instant::now() < deadline {
        if let Some(status) = child.try_status() {
            return Some(status);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    None
}

fn targets(desc: &RobotDescription) -> FootTargets {
    let kin = Kinematics::new(desc);
    let mut t = FootTargets::default();
    for leg in 0..LEGS {
        t.feet_m[leg] = kin.leg_to_body(leg, [0.16 + 0.005 * leg as f64, 0.01, -0.09]);
    }
    // One leg out of reach (projected) and one unsolvable (kept at its start pose): the
    // binary's handling of both must match the library's.
    t.feet_m[2] = kin.leg_to_body(2, [0.4, 0.0, 0.0]);
    t.feet_m[5] = [f64::NAN, 0.0, 0.0];
    t
}

/// Publishes `input` (with fresh seq and origin each time) until answers come, for at most 10 s;
/// returns the (sent header, answer) pairs matched by seq.
fn exchange(domain: &str, input: FootTargets, wanted: usize) -> Vec<(Header, JointTargets)> {
    let ipc = Ipc::open("iktest", domain).expect("test node");
    let mut feet = ipc
        .publisher::<FootTargets>(services::GAIT_FEET)
        .expect("feet publisher");
    let joints = ipc
        .subscriber::<JointTargets>(services::IK_JOINTS)
        .expect("joints subscriber");
    let ws = ipc.waitset().expect("waitset");
    let on_joints = ws.attach_notification(joints.listener()).expect("attach");
    let tick = ws
        .attach_interval(Duration::from_millis(50))
        .expect("interval");
    let mut sent: Vec<Header> = Vec::new();
    let mut answers = Vec::new();
    let mut ticks = 0;
    ipc.run(&ws, |id| {
        if id.has_event_from(&tick) {
            ticks += 1;
            let mut msg = input;
            msg.header = Header {
                seq: 100 + sent.len() as u64,
                stamp_ns: 1_000 + sent.len() as u64,
                origin_ns: 5_000_000 + sent.len() as u64,
            };
            feet.send_as_is(msg).expect("send");
            sent.push(msg.header);
        }
        if id.has_event_from(&on_joints) {
            joints
                .drain(|j| {
                    let h = sent.iter().find(|h| h.seq == j.header.seq).copied();
                    answers.push((h.expect("answer to a seq that was sent"), j));
                })
                .expect("receive");
        }
        if answers.len() >= wanted || ticks >= 200 {
            CallbackProgression::Stop
        } else {
            CallbackProgression::Continue
        }
    })
    .expect("run");
    answers
}

/// The first Diagnostics of process `ik` on `domain` within 5 s.
fn diagnostics(domain: &str) -> Option<Diagnostics> {
    let ipc = Ipc::open("iktestdiag", domain).expect("test node");
    let diag = ipc
        .subscriber::<Diagnostics>(&services::diag("ik"))
        .expect("diag subscriber");
    let ws = ipc.waitset().expect("waitset");
    let tick = ws
        .attach_interval(Duration::from_millis(50))
        .expect("interval");
    let mut got = None;
    let mut ticks = 0;
    ipc.run(&ws, |id| {
        if id.has_event_from(&tick) {
            ticks += 1;
            got = got.or(diag.latest().expect("receive"));
        }
        if got.is_some() || ticks >= 100 {
            CallbackProgression::Stop
        } else {
            CallbackProgression::Continue
        }
    })
    .expect("run");
    got
}

#[test]
fn binary_answers_foot_targets_like_the_library() {
    let domain = TestDomain::new("ikproc");
    let desc = RobotDescription::phantomx();
    let input = targets(&desc);
    let mut child = spawn(&domain, &[]);
    let answers = exchange(&domain, input, 3);
    let diag = diagnostics(&domain);
    let status = stop(&mut child);
    assert!(
        answers.len() >= 3,
        "hexapod-ik answered {} times in 10 s",
        answers.len()
    );
    // Two legs entered a bad state once each (projected, kept), however many samples followed.
    let diag = diag.expect("hexapod-ik publishes diagnostics within 5 s");
    assert_eq!(diag.faults, 2, "{diag:?}");
    assert!(diag.msgs_in >= 3 && diag.msgs_out >= 3, "{diag:?}");
    let mut ik = Ik::new(&desc, IkOptions::default());
    let expected = ik.solve(&input);
    assert_eq!(expected.leg_status[2], leg_status::PROJECTED);
    assert_eq!(expected.leg_status[5], leg_status::KEPT_LAST);
    for (sent, got) in &answers {
        assert_eq!(got.header.seq, sent.seq);
        assert_eq!(got.header.origin_ns, sent.origin_ns, "origin carried");
        assert!(got.header.stamp_ns > 0);
        let mut body = *got;
        body.header = Header::default();
        assert_eq!(body, expected);
    }
    let status = status.expect("hexapod-ik stops within 5 s of SIGTERM");
    assert!(
        status.success(),
        "hexapod-ik exited with {status}: {}",
        child.output()
    );
}

#[test]
fn binary_with_smoothing_sends_moving_speeds() {
    let domain = TestDomain::new("iksmooth");
    let desc = RobotDescription::phantomx();
    let input = targets(&desc);
    let mut child = spawn(&domain, &["--smoothing"]);
    let answers = exchange(&domain, input, 3);
    stop(&mut child);
    assert!(
        answers.len() >= 3,
        "hexapod-ik answered {} times in 10 s",
        answers.len()
    );
    for (_, got) in &answers {
        assert!(
            got.moving_speed.iter().all(|v| *v >= 1),
            "{:?}",
            got.moving_speed
        );
    }
    // The same target again: nothing moves, every servo holds at the smallest speed.
    let (_, last) = answers[answers.len() - 1];
    assert_eq!(last.moving_speed, [1; 18]);
}
