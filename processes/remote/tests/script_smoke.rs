//! The real `hexapod-remote script` plays launch/scenarios/smoke.toml: the MotionCommands it
//! publishes are the ones the file describes, in order, at their times, at 20 Hz meanwhile; the
//! floor step arrives on `hexapod/sim/control`; the process exits 0 at the end.
//!
//! Timing tolerance: a change must be stamped within 0.3 s of its scheduled time, measured from
//! the first command's stamp (the player ticks at 10 ms; the rest is slack for a loaded machine).

mod common;

use std::path::Path;
use std::time::Duration;

use common::{Deadline, spawn, unique_domain};
use hexapod_remote::scenario::Scenario;
use hexapod_types::ipc::Ipc;
use hexapod_types::{MotionCommand, SimControl, motion_flags, services, sim_command};

const TOLERANCE_S: f64 = 0.3;

fn same(a: &MotionCommand, b: &MotionCommand) -> bool {
    a.velocity_m_s == b.velocity_m_s
        && a.yaw_rate_rad_s == b.yaw_rate_rad_s
        && a.height_rate_m_s == b.height_rate_m_s
        && a.mode == b.mode
        && a.flags == b.flags
}

#[test]
fn script_plays_the_smoke_scenario_on_time() {
    let deadline = Deadline::after(Duration::from_secs(60));
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../launch/scenarios/smoke.toml");
    let scenario = Scenario::load(&file).expect("smoke.toml");
    let domain = unique_domain("script");
    let ipc = Ipc::open("script-test", &domain).expect("node");
    let commands = ipc
        .subscriber::<MotionCommand>(services::MOTION_COMMAND)
        .expect("subscriber");
    let sim = ipc
        .subscriber::<SimControl>(services::SIM_CONTROL)
        .expect("subscriber");
    let file_arg = file.to_string_lossy().into_owned();
    let mut child = spawn(&["script", &file_arg, "--quiet"], &domain);
    let mut got: Vec<MotionCommand> = Vec::new();
    let mut events: Vec<SimControl> = Vec::new();
    let status = loop {
        deadline.check("playing smoke.toml");
        commands.drain(|c| got.push(c)).expect("receive");
        sim.drain(|e| events.push(e)).expect("receive");
        if let Some(s) = child.0.try_wait().expect("wait") {
            break s;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    commands.drain(|c| got.push(c)).expect("receive");
    sim.drain(|e| events.push(e)).expect("receive");
    assert!(status.success(), "script exit status {status}");
    assert!(!got.is_empty(), "no commands received");

    // The changes, in order, are the segments and then the final stop.
    let t0 = got[0].header.stamp_ns;
    let at = |c: &MotionCommand| (c.header.stamp_ns - t0) as f64 / 1e9;
    let mut changes: Vec<&MotionCommand> = vec![&got[0]];
    for c in &got[1..] {
        if !same(c, changes[changes.len() - 1]) {
            changes.push(c);
        }
    }
    let mut expected: Vec<(f64, MotionCommand)> = (0..scenario.segments.len())
        .map(|i| {
            let s = scenario.segment_start_s(i).expect("start");
            (s, scenario.command_at(s))
        })
        .collect();
    expected.push((
        scenario.duration_s(),
        scenario.command_at(scenario.duration_s()),
    ));
    assert_eq!(changes.len(), expected.len(), "changes: {changes:?}");
    for (c, (t, e)) in changes.iter().zip(&expected) {
        assert!(same(c, e), "expected {e:?}, got {c:?}");
        assert!(
            (at(c) - t).abs() <= TOLERANCE_S,
            "change due at {t} s came at {:.3} s",
            at(c)
        );
    }
    let last = changes[changes.len() - 1];
    assert_eq!(last.flags, motion_flags::STOP);

    // 20 Hz meanwhile: no gap between commands much longer than 50 ms, and enough of them.
    let duration = scenario.duration_s();
    let n_during = got.iter().filter(|c| at(c) < duration).count() as f64;
    assert!(
        n_during >= duration * 20.0 * 0.6,
        "{n_during} commands in {duration} s"
    );
    let max_gap = got
        .windows(2)
        .map(|w| (w[1].header.stamp_ns - w[0].header.stamp_ns) as f64 / 1e9)
        .fold(0.0, f64::max);
    assert!(max_gap <= 0.05 + TOLERANCE_S, "gap {max_gap} s");
    // Sequence numbers have no holes: nothing was lost on the way.
    for w in got.windows(2) {
        assert_eq!(w[1].header.seq, w[0].header.seq + 1);
    }

    // The floor step at 6.5 s, pitch 5 degrees.
    assert_eq!(events.len(), 1, "{events:?}");
    let e = events[0];
    assert_eq!(e.command, sim_command::FLOOR_STEP);
    assert!((e.floor_rpy_rad[1] - 5f64.to_radians()).abs() < 1e-9);
    let te = (e.header.stamp_ns - t0) as f64 / 1e9;
    assert!((te - 6.5).abs() <= TOLERANCE_S, "event at {te} s");
}
