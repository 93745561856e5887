//! The run summary on synthetic recordings with known content: distances, headings, balance,
//! latency percentiles, loop timing, faults and counts are the numbers put in; the binary
//! prints the summary and draws the plots.

// Test helpers outside #[test] functions panic on purpose: a failed setup fails the test.
#![allow(clippy::expect_used)]

mod common;

use std::path::{Path, PathBuf};
use std::time::Duration;

use common::Proc;
use hexapod_recorder::report::{Report, analyse};
use hexapod_recorder::{AnyMessage, Recorder, RecorderOptions, TopicFilter, read_recording};
use hexapod_types::messages::{launch_event, motion_flags, sim_command};
use hexapod_types::{
    BodyTruth, Diagnostics, FootTargets, Header, JointTargets, LaunchEvent, MotionCommand,
    SimControl, services, write_fixed_text,
};

const BASE: u64 = 10_000_000_000;
const MS: u64 = 1_000_000;

fn hdr(seq: u64, stamp: u64, origin: u64) -> Header {
    Header {
        seq,
        stamp_ns: stamp,
        origin_ns: origin,
    }
}

/// 12 s: walk forward at 0.1 m/s commanded for 10 s then STOP; the truth moves 0.08 m/s and
/// turns 0.05 rad/s for 10 s; a 10 degree floor step at 5 s tilts the body 4 deg roll and
/// -2 deg pitch, levelling linearly over 2 s; foot-target latencies cycle 1..100 ms; joint
/// latency 5 ms; the gait reports 12 diagnostics and a fault at 8 s.
fn straight_walk(dir: &Path) -> PathBuf {
    let path = dir.join("walk.mcap");
    let mut rec = Recorder::create(&path, RecorderOptions::default()).expect("create");
    let mut w = |topic: &str, m: AnyMessage| rec.write(topic, &m, 0).expect("write");
    let mut events: Vec<(u64, &str, AnyMessage)> = Vec::new();
    for i in 0..=100u64 {
        let stamp = BASE + i * 100 * MS;
        let mut c = MotionCommand {
            velocity_m_s: [0.1, 0.0],
            ..MotionCommand::default()
        };
        if i == 100 {
            c.velocity_m_s = [0.5, 0.0]; // ignored: STOP
            c.flags = motion_flags::STOP;
        }
        c.header = hdr(i + 1, stamp, 0);
        events.push((stamp, services::MOTION_COMMAND, c.into()));
    }
    for i in 0..=600u64 {
        let ns = i * 20 * MS;
        let stamp = BASE + ns;
        let t = (ns.min(10_000 * MS)) as f64 / 1e9;
        let mut b = BodyTruth {
            position_m: [0.08 * t, 0.0, 0.09],
            orientation_xyzw: [0.0, 0.0, 0.0, 1.0],
            ..BodyTruth::default()
        };
        b.rpy_rad[2] = 0.05 * t;
        if ns >= 5_000 * MS {
            let k = (1.0 - (ns - 5_000 * MS) as f64 / 2e9).max(0.0);
            b.rpy_rad[0] = (4.0 * k).to_radians();
            b.rpy_rad[1] = (-2.0 * k).to_radians();
            b.floor_rpy_rad[0] = 10f64.to_radians();
        }
        b.contact = [1; 6];
        b.header = hdr(i + 1, stamp, 0);
        events.push((stamp, services::SIM_TRUTH, b.into()));
        if i < 600 {
            let mut f = FootTargets {
                body_height_m: 0.09,
                ..FootTargets::default()
            };
            f.header = hdr(i + 1, stamp, stamp - ((i % 100) + 1) * MS);
            events.push((stamp, services::GAIT_FEET, f.into()));
            let j = JointTargets {
                header: hdr(i + 1, stamp, stamp - 5 * MS),
                ..JointTargets::default()
            };
            events.push((stamp, services::IK_JOINTS, j.into()));
        }
    }
    let mut s = SimControl {
        command: sim_command::FLOOR_STEP,
        ..SimControl::default()
    };
    s.floor_rpy_rad[0] = 10f64.to_radians();
    s.header = hdr(1, BASE + 5_000 * MS, 0);
    events.push((s.header.stamp_ns, services::SIM_CONTROL, s.into()));
    for i in 0..12u64 {
        let mut d = Diagnostics {
            period_median_us: 20_000.0,
            period_max_us: 25_000.0 + i as f32 * 100.0,
            exec_median_us: 150.0,
            exec_max_us: 400.0,
            wakeups: 50,
            msgs_dropped: i,
            ..Diagnostics::default()
        };
        write_fixed_text(&mut d.process, "gait");
        if i >= 8 {
            d.faults = 1;
            write_fixed_text(&mut d.last_fault, "servo 3 timeout");
        }
        d.header = hdr(i + 1, BASE + i * 1_000 * MS + 1, 0);
        events.push((d.header.stamp_ns, "hexapod/diag/gait", d.into()));
    }
    events.sort_by_key(|e| e.0);
    for (_, topic, m) in events {
        w(topic, m);
    }
    rec.finish().expect("finish");
    path
}

fn report_of(path: &Path) -> Report {
    analyse(&read_recording(path, &TopicFilter::all()).expect("read"))
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

#[test]
fn summary_numbers_are_those_put_in() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = straight_walk(dir.path());
    let r = report_of(&path);
    assert!(r.complete);
    assert!(close(r.duration_s, 12.0, 1e-6), "{}", r.duration_s);
    let m = &r.motion;
    assert!(
        close(m.achieved_distance_m.expect("truth"), 0.8, 1e-9),
        "{m:?}"
    );
    assert!(close(m.achieved_path_m.expect("truth"), 0.8, 1e-9), "{m:?}");
    assert!(
        close(
            m.achieved_heading_deg.expect("truth"),
            0.5f64.to_degrees(),
            1e-9
        ),
        "{m:?}"
    );
    assert!(
        close(m.commanded_distance_m.expect("commands"), 1.0, 1e-9),
        "{m:?}"
    );
    assert!(
        close(m.commanded_heading_deg.expect("commands"), 0.0, 1e-12),
        "{m:?}"
    );
    assert_eq!(m.fell_at_s, None);

    assert_eq!(r.balance.len(), 1);
    let b = &r.balance[0];
    assert!(close(b.at_s, 5.0, 1e-9));
    assert!(close(b.floor_roll_pitch_deg[0], 10.0, 1e-9));
    assert!(
        close(b.max_abs_roll_pitch_deg[0], 4.0, 1e-9)
            && close(b.max_abs_roll_pitch_deg[1], 2.0, 1e-9),
        "{b:?}"
    );
    assert!(
        close(b.time_to_level_s.expect("levels"), 1.5, 0.021),
        "{b:?}"
    );

    assert_eq!(
        r.latency.len(),
        2,
        "no servo states in this file: {:?}",
        r.latency
    );
    let feet = &r.latency[0];
    assert_eq!(
        (feet.topic.as_str(), feet.count),
        (services::GAIT_FEET, 600)
    );
    assert!(
        close(feet.median_ms, 50.5, 1e-9)
            && close(feet.p99_ms, 99.0, 1e-9)
            && close(feet.max_ms, 100.0, 1e-9),
        "{feet:?}"
    );
    let joints = &r.latency[1];
    assert!(
        close(joints.median_ms, 5.0, 1e-9) && close(joints.max_ms, 5.0, 1e-9),
        "{joints:?}"
    );

    assert_eq!(r.loops.len(), 1);
    let l = &r.loops[0];
    assert_eq!(
        (l.process.as_str(), l.reports, l.dropped, l.faults),
        ("gait", 12, 11, 1)
    );
    assert!(
        close(l.period_median_us, 20_000.0, 1e-6) && close(l.period_max_us, 26_100.0, 1e-3),
        "{l:?}"
    );
    assert!(close(l.wakeups_per_s, 50.0, 1e-9));

    assert!(
        r.faults
            .iter()
            .any(|f| f.contains("gait: servo 3 timeout") && f.starts_with("8.0 s")),
        "{:?}",
        r.faults
    );
    // seq gaps: none were put in.
    assert!(
        !r.faults.iter().any(|f| f.contains("missing")),
        "{:?}",
        r.faults
    );

    let count = |t: &str| r.topics.iter().find(|c| c.topic == t).map(|c| c.count);
    assert_eq!(count(services::MOTION_COMMAND), Some(101));
    assert_eq!(count(services::SIM_TRUTH), Some(601));
    assert_eq!(count(services::GAIT_FEET), Some(600));
    assert_eq!(count(services::SIM_CONTROL), Some(1));
    assert_eq!(count("hexapod/diag/gait"), Some(12));
    let truth_rate = r
        .topics
        .iter()
        .find(|c| c.topic == services::SIM_TRUTH)
        .map(|c| c.rate_hz);
    assert!(close(truth_rate.expect("rate"), 50.0, 1e-6));

    let text = r.to_string();
    for needle in [
        "Run summary",
        "walked     0.800 m",
        "commanded 1.000 m",
        "80% of commanded",
        "level within 1 deg 1.50 s after the tilt",
        "servo 3 timeout",
        "hexapod/gait/feet",
    ] {
        assert!(text.contains(needle), "`{needle}` not in:\n{text}");
    }
}

#[test]
fn commanded_arc_is_integrated_exactly() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("arc.mcap");
    let mut rec = Recorder::create(
        &path,
        RecorderOptions {
            robot: None,
            ..RecorderOptions::default()
        },
    )
    .expect("create");
    // A quarter turn at 0.1 m/s: radius 0.1 / (pi/20) m, chord 2 r sin(45 deg).
    let w = core::f64::consts::PI / 20.0;
    for i in 0..=10u64 {
        let mut c = MotionCommand {
            velocity_m_s: [0.1, 0.0],
            yaw_rate_rad_s: w,
            ..MotionCommand::default()
        };
        c.header = hdr(i + 1, BASE + i * 1_000 * MS, 0);
        rec.write(services::MOTION_COMMAND, &c.into(), 0)
            .expect("write");
    }
    rec.finish().expect("finish");
    let r = report_of(&path);
    let chord = 2.0 * (0.1 / w) * (45f64.to_radians()).sin();
    assert!(
        close(r.motion.commanded_distance_m.expect("cmd"), chord, 1e-9),
        "{:?}",
        r.motion
    );
    assert!(close(
        r.motion.commanded_heading_deg.expect("cmd"),
        90.0,
        1e-9
    ));
    assert_eq!(
        r.motion.achieved_distance_m, None,
        "no truth, no achieved distance"
    );
    assert!(r.to_string().contains("no floor tilt"));
}

#[test]
fn report_binary_prints_the_summary_and_draws_the_plots() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = straight_walk(dir.path());
    let plots = dir.path().join("plots");
    let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_hexapod-report"));
    cmd.arg(&path).arg("-o").arg(&plots);
    let mut p = Proc::spawn(&mut cmd);
    let status = p.wait(Duration::from_secs(60));
    let out = p.output();
    assert!(status.success(), "{out}");
    assert!(
        out.contains("Run summary") && out.contains(&path.display().to_string()),
        "{out}"
    );
    for name in [
        "feet.png",
        "feet_lf.png",
        "balance.png",
        "loop_timing.png",
        "latency.png",
    ] {
        let f = plots.join(name);
        let bytes = std::fs::read(&f).unwrap_or_else(|e| panic!("{name}: {e}\n{out}"));
        assert!(
            bytes.starts_with(b"\x89PNG\r\n\x1a\n"),
            "{name} is not a PNG"
        );
        assert!(
            out.contains(&f.display().to_string()),
            "{name} not listed:\n{out}"
        );
    }
}

#[test]
fn report_of_a_file_that_is_not_mcap_is_a_clear_error() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("junk.mcap");
    std::fs::write(&path, b"this is not mcap").expect("write");
    let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_hexapod-report"));
    cmd.arg(&path);
    let mut p = Proc::spawn(&mut cmd);
    assert_eq!(p.wait(Duration::from_secs(20)).code(), Some(1));
    assert!(
        p.output().contains("is not a readable MCAP file"),
        "{}",
        p.output()
    );
}

#[test]
fn messages_that_do_not_decode_are_counted_not_fatal() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("foreign.mcap");
    {
        let file = std::io::BufWriter::new(std::fs::File::create(&path).expect("create"));
        let mut w = mcap::Writer::new(file).expect("writer");
        let schema = w
            .add_schema("hexapod::FootTargets", "jsonschema", b"{}")
            .expect("schema");
        let ch = w
            .add_channel(schema, services::GAIT_FEET, "json", &Default::default())
            .expect("channel");
        let good = serde_json::to_vec(&FootTargets {
            header: hdr(1, BASE, 0),
            ..FootTargets::default()
        })
        .expect("json");
        for (i, data) in [&good[..], b"{\"not\": \"feet\"}", b"garbage"]
            .into_iter()
            .enumerate()
        {
            let header = mcap::records::MessageHeader {
                channel_id: ch,
                sequence: i as u32,
                log_time: BASE + i as u64,
                publish_time: 0,
            };
            w.write_to_known_channel(&header, data).expect("write");
        }
        w.finish().expect("finish");
    }
    let r = report_of(&path);
    assert_eq!(
        r.topics
            .iter()
            .find(|t| t.topic == services::GAIT_FEET)
            .map(|t| t.count),
        Some(3)
    );
    assert!(
        r.faults
            .iter()
            .any(|f| f.starts_with("2 messages on hexapod/gait/feet do not decode")),
        "{:?}",
        r.faults
    );
}

/// The report streamed from the file equals the one computed on the recording in memory; on a
/// long file (beyond the exact quantile cap, a floor event written 0.3 s after samples of its
/// window) only the latency percentiles may differ, within the buckets' precision.
#[test]
fn the_streamed_report_equals_the_in_memory_one() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = straight_walk(dir.path());
    let streamed = hexapod_recorder::report::analyse_file(&path).expect("stream");
    assert_eq!(streamed, report_of(&path));

    let path = dir.path().join("long.mcap");
    let mut rec = Recorder::create(&path, RecorderOptions::default()).expect("create");
    let n = 3 * hexapod_recorder::stats::EXACT_CAP as u64;
    let mut s = 99u64;
    for i in 0..n {
        let stamp = BASE + i * 20 * MS;
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let latency = 1_000_000 + (s >> 40) % 30_000_000;
        let f = FootTargets {
            header: hdr(i + 1, stamp, stamp - latency),
            ..FootTargets::default()
        };
        rec.write(services::GAIT_FEET, &f.into(), 0).expect("write");
        let mut b = BodyTruth {
            position_m: [1e-3 * i as f64, 0.0, 0.09],
            ..BodyTruth::default()
        };
        b.rpy_rad[0] = if i > 1_000 && i < 1_050 { 0.1 } else { 0.0 };
        b.header = hdr(i + 1, stamp, 0);
        rec.write(services::SIM_TRUTH, &b.into(), 0).expect("write");
        if i == 1_015 {
            // Logged at sample 1_000's time, but written 15 samples (0.3 s) later.
            let mut c = SimControl {
                command: sim_command::FLOOR_STEP,
                ..SimControl::default()
            };
            c.floor_rpy_rad[0] = 0.1;
            c.header = hdr(1, BASE + 1_000 * 20 * MS, 0);
            rec.write(services::SIM_CONTROL, &c.into(), 0)
                .expect("write");
        }
    }
    rec.finish().expect("finish");
    let mut streamed = hexapod_recorder::report::analyse_file(&path).expect("stream");
    let memory = report_of(&path);
    assert_eq!(streamed.balance.len(), 1);
    let b = &streamed.balance[0];
    assert!(
        close(b.max_abs_roll_pitch_deg[0], 0.1f64.to_degrees(), 1e-9),
        "{b:?}"
    );
    assert!(
        close(b.time_to_level_s.expect("levels"), 1.0, 1e-9),
        "{b:?}"
    );
    let (s, m) = (&streamed.latency[0], &memory.latency[0]);
    assert_eq!((s.count, s.max_ms), (m.count, m.max_ms));
    for (a, e) in [(s.median_ms, m.median_ms), (s.p99_ms, m.p99_ms)] {
        assert!((a - e).abs() <= e * 2f64.powi(-12), "{a} against {e}");
    }
    streamed.latency = memory.latency.clone();
    assert_eq!(streamed, memory);
}

/// Two files of one run (a restarted recorder's `run.mcap` and `run-1.mcap`, 0.4 s apart, the
/// second opening with the launcher's replayed history) read as one: counts add up, the sequence gap is the messages the gap lost, the files and the gap
/// are named; the binary takes both.
#[test]
fn the_files_of_a_restarted_recorder_are_one_report() {
    let dir = tempfile::tempdir().expect("tempdir");
    let write = |name: &str, from: u64, to: u64| {
        let path = dir.path().join(name);
        let opts = RecorderOptions {
            metadata: [(
                "monotonic_ns_at_start".to_string(),
                (BASE + from * 20 * MS).to_string(),
            )]
            .into(),
            ..RecorderOptions::default()
        };
        let mut rec = Recorder::create(&path, opts).expect("create");
        if from > 0 {
            // the launcher's events of the run so far and the last truth, handed again to the
            // restarted recorder with their old stamps: they do not open its file
            let e = hexapod_types::LaunchEvent {
                header: hdr(1, BASE + 100 * MS, 0),
                ..hexapod_types::LaunchEvent::default()
            };
            rec.write(services::LAUNCH_EVENTS, &e.into(), 0)
                .expect("write");
            let b = BodyTruth {
                header: hdr(500, BASE + 499 * 20 * MS, 0),
                position_m: [0.499, 0.0, 0.09],
                ..BodyTruth::default()
            };
            rec.write(services::SIM_TRUTH, &b.into(), 0).expect("write");
        }
        for i in from..to {
            let stamp = BASE + i * 20 * MS;
            let mut b = BodyTruth {
                position_m: [1e-3 * i as f64, 0.0, 0.09],
                ..BodyTruth::default()
            };
            b.header = hdr(i + 1, stamp, 0);
            rec.write(services::SIM_TRUTH, &b.into(), 0).expect("write");
        }
        rec.finish().expect("finish");
        path
    };
    // 0 .. 9.98 s, then 10.4 .. 20 s: 20 messages lost in the gap.
    let files = vec![write("run.mcap", 0, 500), write("run-1.mcap", 520, 1001)];
    let mut seen = 0;
    let r = hexapod_recorder::report::analyse_files(&files, |_| seen += 1).expect("read");
    assert_eq!(seen, 983);
    assert!(close(r.duration_s, 20.0, 1e-9), "{}", r.duration_s);
    assert!(close(
        r.motion.achieved_distance_m.expect("truth"),
        1.0,
        1e-9
    ));
    assert_eq!(r.files.len(), 2);
    assert!(close(r.files[0].last_s, 9.98, 1e-9) && close(r.files[1].first_s, 10.4, 1e-9));
    assert!(
        r.faults.contains(&format!(
            "20 messages missing on {} (sequence gaps)",
            services::SIM_TRUTH
        )),
        "{:?}",
        r.faults
    );
    let text = r.to_string();
    assert!(
        text.contains("2 files, 1 gaps") && text.contains("gap 0.42 s"),
        "{text}"
    );
    let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_hexapod-report"));
    cmd.args(&files);
    let mut p = Proc::spawn(&mut cmd);
    assert!(p.wait(Duration::from_secs(30)).success(), "{}", p.output());
    assert!(
        p.output()
            .contains("run-1.mcap 10.4 s to 20.0 s (complete)"),
        "{}",
        p.output()
    );
    // What the launcher's summary runs: the first file only, the rest found next to it.
    let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_hexapod-report"));
    cmd.arg("--all-parts").arg(&files[0]);
    let mut p = Proc::spawn(&mut cmd);
    assert!(p.wait(Duration::from_secs(30)).success(), "{}", p.output());
    assert!(
        p.output().contains("2 files, 1 gaps")
            && p.output()
                .contains("run-1.mcap 10.4 s to 20.0 s (complete)"),
        "{}",
        p.output()
    );
    // Without it, the first file alone.
    let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_hexapod-report"));
    cmd.arg(&files[0]);
    let mut p = Proc::spawn(&mut cmd);
    assert!(p.wait(Duration::from_secs(30)).success(), "{}", p.output());
    assert!(!p.output().contains("run-1.mcap"), "{}", p.output());
}

/// A launcher event: `kind` of `process` at `at_ms` after BASE, sequence number `seq`.
fn launch(seq: u64, at_ms: u64, kind: u8, process: &str) -> LaunchEvent {
    let mut e = LaunchEvent {
        kind,
        pid: 100 + seq as i32,
        max_restarts: 2,
        ..LaunchEvent::default()
    };
    e.header = hdr(seq, BASE + at_ms * MS, 0);
    write_fixed_text(&mut e.process, process);
    e
}

/// 12 s of a run told by its launcher: the plant SIGKILLed at 4 s and started again 0.5 s later
/// (restart 1 of 2), its truth back at 4.6 s with the sim time carried on; the gait exiting
/// with 3 at 7 s, restarted 0.2 s later (1 of 1), exiting with 3 again at 8 s and given up;
/// the sim time back to 0 (and the body to the origin) at 10 s; the remote finishing (exit 0)
/// and the others stopped at 12 s. Written as one file, or as a restarted recorder's two, the
/// second beginning with the history the launcher's service gave it (events 3 to 8 again).
fn told_run(dir: &Path, split: bool) -> Vec<PathBuf> {
    let mut msgs: Vec<(u64, &str, AnyMessage)> = Vec::new();
    let mut seq = 0;
    let mut next = |at_ms: u64, kind: u8, process: &str, f: &dyn Fn(&mut LaunchEvent)| {
        seq += 1;
        let mut e = launch(seq, at_ms, kind, process);
        f(&mut e);
        (
            e.header.stamp_ns,
            services::LAUNCH_EVENTS,
            AnyMessage::from(e),
        )
    };
    use launch_event::*;
    let none = |_: &mut LaunchEvent| {};
    let events = vec![
        next(0, STARTED, "plant", &none),
        next(0, READY, "plant", &none),
        next(4_000, KILLED, "plant", &|e| e.signal = 9),
        next(4_000, RESTART_SCHEDULED, "plant", &|e| {
            e.restarts = 1;
            e.backoff_s = 0.5;
        }),
        next(4_500, STARTED, "plant", &|e| e.restarts = 1),
        next(7_000, EXITED, "gait", &|e| e.exit_code = 3),
        next(7_000, RESTART_SCHEDULED, "gait", &|e| {
            (e.restarts, e.max_restarts) = (1, 1);
        }),
        next(7_200, STARTED, "gait", &|e| {
            (e.restarts, e.max_restarts) = (1, 1);
        }),
        next(8_000, EXITED, "gait", &|e| {
            (e.exit_code, e.restarts, e.max_restarts) = (3, 1, 1);
        }),
        next(8_000, GAVE_UP, "gait", &|e| {
            (e.exit_code, e.restarts, e.max_restarts) = (3, 1, 1);
        }),
        next(12_000, EXITED, "remote", &none),
        next(12_000, STOPPED, "plant", &|e| e.signal = 15),
    ];
    msgs.extend(events.iter().cloned());
    let mut truth_seq = 0;
    for i in 0..=600u64 {
        let ms = i * 20;
        if ms > 4_000 && ms < 4_600 {
            continue; // the plant is down
        }
        if ms == 4_600 {
            truth_seq = 0; // a new publisher numbers from 1
        }
        truth_seq += 1;
        // The sim time and the walk carry on through the restart; at 10 s both start again.
        let t = if ms >= 10_000 { ms - 10_000 } else { ms } as f64 / 1e3;
        let mut b = BodyTruth {
            sim_time_s: t,
            position_m: [0.01 * t, 0.0, 0.09],
            ..BodyTruth::default()
        };
        b.header = hdr(truth_seq, BASE + ms * MS, 0);
        msgs.push((b.header.stamp_ns, services::SIM_TRUTH, b.into()));
    }
    msgs.sort_by_key(|m| m.0);
    let write = |name: &str, msgs: &[(u64, &str, AnyMessage)]| {
        let path = dir.join(name);
        let mut rec = Recorder::create(&path, RecorderOptions::default()).expect("create");
        for (_, topic, m) in msgs {
            rec.write(topic, m, 0).expect("write");
        }
        rec.finish().expect("finish");
        path
    };
    if !split {
        return vec![write("run.mcap", &msgs)];
    }
    // The first recorder dies at 7.5 s; the second hears the history, then the rest.
    let cut = BASE + 7_500 * MS;
    let first: Vec<_> = msgs.iter().filter(|m| m.0 < cut).cloned().collect();
    let mut second: Vec<_> = events[2..8].to_vec();
    second.extend(msgs.iter().filter(|m| m.0 >= cut + 300 * MS).cloned());
    vec![write("run.mcap", &first), write("run-1.mcap", &second)]
}

/// The restarts part, from the inputs of [`told_run`].
const TOLD: [&str; 5] = [
    "  restarts   4.0 s  plant: killed by SIGKILL; restarted 0.50 s later (restart 1 of 2)",
    "             4.6 s  the simulated world resumed after the plant's restart (plant)",
    "             7.0 s  gait: exit code 3; restarted 0.20 s later (restart 1 of 1)",
    "             8.0 s  gait: exit code 3; no restarts left: gave up",
    "             10.0 s  the simulated world was reset at 10.0 s",
];

#[test]
fn the_summary_names_every_restart_give_up_and_reset() {
    let dir = tempfile::tempdir().expect("tempdir");
    let one = told_run(dir.path(), false);
    let r = report_of(&one[0]);
    let text = r.to_string();
    let lines: Vec<&str> = text.lines().filter(|l| l.contains(" s  ")).collect();
    let start = lines
        .iter()
        .position(|l| l.starts_with("  restarts"))
        .unwrap_or_else(|| panic!("no restarts part:\n{text}"));
    assert_eq!(lines[start..start + TOLD.len()], TOLD, "{text}");
    assert_eq!(r.story.launch_events, 12);
    // The jump back to the origin at 10 s is a reset, not a walk: 0.0998 m up to the truth at
    // 9.98 s, 0.02 m after.
    assert!(
        close(
            r.motion.achieved_path_m.expect("truth"),
            0.0998 + 0.02,
            1e-9
        ),
        "{:?}",
        r.motion
    );
    assert!(
        !text.contains("remote:"),
        "a planned end is no story: {text}"
    );

    // A restarted recorder's two files, the second with events the first had (the history):
    // the same story, each event once.
    let sub = dir.path().join("split");
    std::fs::create_dir(&sub).expect("dir");
    let two = told_run(&sub, true);
    let r2 = hexapod_recorder::report::analyse_files(&two, |_| {}).expect("read");
    assert_eq!(r2.story, r.story);
    let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_hexapod-report"));
    cmd.arg("--all-parts").arg(&two[0]);
    let mut p = Proc::spawn(&mut cmd);
    assert!(p.wait(Duration::from_secs(30)).success(), "{}", p.output());
    let out = p.output();
    for line in TOLD {
        assert!(out.contains(line), "`{line}` missing:\n{out}");
    }
    assert!(out.contains("2 files, 1 gaps"), "{out}");
}

#[test]
fn a_run_without_restarts_says_so() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = straight_walk(dir.path());
    assert!(
        report_of(&path)
            .to_string()
            .contains("  restarts   no restarts (no launcher events recorded)")
    );
    let path = dir.path().join("calm.mcap");
    let mut rec = Recorder::create(&path, RecorderOptions::default()).expect("create");
    for (seq, kind) in [
        launch_event::STARTED,
        launch_event::READY,
        launch_event::STOPPED,
    ]
    .into_iter()
    .enumerate()
    {
        let e = launch(seq as u64 + 1, seq as u64 * 100, kind, "gait");
        rec.write(services::LAUNCH_EVENTS, &e.into(), 0)
            .expect("write");
    }
    rec.finish().expect("finish");
    let text = report_of(&path).to_string();
    assert!(text.contains("  restarts   no restarts\n"), "{text}");
}
