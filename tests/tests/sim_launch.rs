//! The default process set end to end (issue 8, "Shown by"): the real `hexapod-launch
//! launch/sim.toml`, playing the smoke scenario, with a private log folder and domain. The set
//! must end by itself with exit 0, its recording must hold every service the set uses and the
//! diagnostics of every process, and the body must have walked. The in-process harness playing
//! the same scenario must give the same summary within stated tolerances.
//!
//! One launcher run serves every test of this file (`OnceLock`); the binaries come from the
//! workspace's target folder, built by `cargo build --workspace --bins` (scripts/test) or by
//! `cargo test --workspace` itself (`hexapod_tests::sim_run` says why they are not built here).

use std::sync::OnceLock;
use std::time::Duration;

use hexapod_recorder::report::analyse;
use hexapod_remote::scenario::Scenario;
use hexapod_tests::sim_run::{SimRun, run_sim, workspace_root};
use hexapod_tests::{HarnessConfig, run_scenario};
use hexapod_types::{RobotDescription, services};

fn smoke_path() -> std::path::PathBuf {
    workspace_root().join("launch/scenarios/smoke.toml")
}

fn run() -> &'static SimRun {
    static RUN: OnceLock<Result<SimRun, String>> = OnceLock::new();
    match RUN.get_or_init(|| {
        run_sim(&smoke_path(), "simlaunch", 30.0, Duration::from_secs(150))
            .map_err(|e| format!("{e:#}"))
    }) {
        Ok(r) => r,
        Err(e) => panic!("the sim set did not run: {e}"),
    }
}

#[test]
fn sim_set_ends_by_itself_and_records_every_service() {
    let r = run();
    eprintln!(
        "sim set ran in {:.1} s, run folder {}",
        r.wall.as_secs_f64(),
        r.run_dir.display()
    );
    assert_eq!(
        r.status.code(),
        Some(0),
        "launcher exit status; output:\n{}",
        r.output
    );
    assert!(r.mcap.is_file(), "no recording at {}", r.mcap.display());
    assert!(
        r.recording.has_summary,
        "the recorder did not finish the file"
    );
    assert!(
        r.recording.stopped_early.is_none(),
        "{:?}",
        r.recording.stopped_early
    );
    // Every fixed service but the raw Commander frames (a script sends none) and the simulated
    // clock (a set in real time has none); the smoke scenario tilts the floor, so the sim
    // control service is used too.
    for (service, _) in services::ALL {
        if service == services::REMOTE_FRAME || service == services::SIM_CLOCK {
            continue;
        }
        let n = r.recording.topics.get(service).map_or(0, |t| t.count);
        assert!(n > 0, "no messages on {service} in {}", r.mcap.display());
    }
    for process in ["gait", "ik", "sim-plant", "remote", "recorder"] {
        let topic = services::diag(process);
        let n = r.recording.topics.get(&topic).map_or(0, |t| t.count);
        assert!(n >= 3, "{n} diagnostics on {topic} for a ~9 s run");
    }
    // One JointTargets per FootTargets, and at the control rate for the scenario's 8 s.
    let feet = r.recording.topics[services::GAIT_FEET].count;
    let joints = r.recording.topics[services::IK_JOINTS].count;
    assert_eq!(feet, joints, "IK answers every foot target");
    assert!(
        feet >= 8 * 50,
        "{feet} foot targets for an 8 s scenario at 50 Hz"
    );
    // The body moved: the scenario walks 3 s at 0.05 m/s.
    let (moved, fell) = r.travel().expect("ground truth in the recording");
    assert!(moved > 0.08, "the body moved only {moved:.3} m");
    assert!(!fell, "the robot fell");
    // The launcher printed hexapod-report's summary and kept it in the run folder.
    let summary = r
        .summary_txt
        .as_deref()
        .expect("summary.txt in the run folder");
    assert!(
        summary.contains("Run summary:") && summary.contains("walked"),
        "{summary}"
    );
    // nothing restarted, and the floor step carried the body without resetting the world
    assert!(
        summary.contains("restarts   no restarts") && !summary.contains("was reset"),
        "{summary}"
    );
    assert!(
        r.output.contains("Run summary:"),
        "the summary was not printed"
    );
}

#[test]
fn harness_summary_matches_the_launcher_summary() {
    let r = run();
    let launched = analyse(&r.recording);
    let desc = RobotDescription::phantomx();
    let scenario = Scenario::load(smoke_path()).expect("smoke.toml");
    let trace = run_scenario(&desc, &scenario, &HarnessConfig::default()).expect("harness run");
    let inproc = trace.summary("smoke");
    eprintln!("launcher:\n{launched}\n\nin-process:\n{inproc}");
    let (lm, im) = (&launched.motion, &inproc.motion);
    // Commanded: the same scenario; the real-time remote holds each command a few ms more or
    // less and sends its final stop for a 1 s grace, so within 2 %.
    let (lc, ic) = (
        lm.commanded_distance_m.expect("cmd"),
        im.commanded_distance_m.expect("cmd"),
    );
    assert!(
        (lc - ic).abs() <= 0.02 * ic,
        "commanded {lc:.4} m against {ic:.4} m"
    );
    let (lh, ih) = (
        lm.commanded_heading_deg.expect("cmd"),
        im.commanded_heading_deg.expect("cmd"),
    );
    assert!(
        (lh - ih).abs() <= 1.0,
        "commanded heading {lh:.2} against {ih:.2} deg"
    );
    // Achieved: the same controller and plant; command changes land on other ticks in real
    // time (see equivalence.rs), which moves the end pose by a few millimetres and a degree.
    let (la, ia) = (
        lm.achieved_distance_m.expect("truth"),
        im.achieved_distance_m.expect("truth"),
    );
    assert!(
        (la - ia).abs() <= 0.1 * ia,
        "walked {la:.4} m against {ia:.4} m in-process"
    );
    let (lah, iah) = (
        lm.achieved_heading_deg.expect("truth"),
        im.achieved_heading_deg.expect("truth"),
    );
    assert!(
        (lah - iah).abs() <= 3.0,
        "turned {lah:.2} against {iah:.2} deg in-process"
    );
    assert_eq!((lm.fell_at_s, im.fell_at_s), (None, None));
    // The floor step: both level again; peaks within 2 degrees. The smoke's step comes while
    // the legs step home from the turn, so the peak depends on which legs are in the air at
    // that moment, and a command landing a tick later in real time changes that (the process's
    // balance loop also reads IMU samples up to a period or two older, equivalence.rs).
    // Measured apart: 0.05-0.6 degrees on most runs, 1.52 on one CI run (4.01 against 5.53),
    // 2.0 on a loaded host; so the two agree within 2.5 degrees, and neither peak is past the
    // 5 degree step by more than 1.5 (the walk and the turn add their own roll and pitch).
    // That both level is the check of the balance itself.
    assert_eq!(launched.balance.len(), 1);
    assert_eq!(inproc.balance.len(), 1);
    let (lb, ib) = (&launched.balance[0], &inproc.balance[0]);
    for i in 0..2 {
        assert!((lb.floor_roll_pitch_deg[i] - ib.floor_roll_pitch_deg[i]).abs() < 1e-9);
    }
    for i in 0..2 {
        let (a, b) = (lb.max_abs_roll_pitch_deg[i], ib.max_abs_roll_pitch_deg[i]);
        assert!(
            (a - b).abs() <= 2.5,
            "peak attitude {a:.2} against {b:.2} deg"
        );
        assert!(a.max(b) <= 6.5, "peak attitude {a:.2} and {b:.2} deg");
    }
    assert!(lb.time_to_level_s.is_some() && ib.time_to_level_s.is_some());
    // The same summary: the same sections.
    let heads = |text: &str| -> Vec<String> {
        text.lines()
            .filter_map(|l| l.strip_prefix("  "))
            .filter_map(|l| l.split_whitespace().next().map(str::to_string))
            .filter(|w| {
                [
                    "duration", "walked", "balance", "latency", "loops", "faults", "topics", "file",
                ]
                .contains(&w.as_str())
            })
            .collect::<std::collections::BTreeSet<_>>()
            .into_iter()
            .collect()
    };
    assert_eq!(heads(&inproc.to_string()), heads(&launched.to_string()));
}
