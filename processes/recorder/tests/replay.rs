//! `hexapod-replay` as a process: a recording written by the library is published again into a
//! unique domain; the stream received equals the recorded one, in order, and its timing follows
//! the recording. Timing tolerance: the received span of a pass is within 0.5 s of the recorded
//! span divided by the rate (lenient: the machine is shared and loaded).

// Test helpers outside #[test] functions panic on purpose: a failed setup fails the test.
#![allow(clippy::expect_used)]

mod common;

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use common::{Proc, unique_domain};
use hexapod_recorder::live::AnySubscriber;
use hexapod_recorder::{AnyMessage, Kind, Recorder, RecorderOptions};
use hexapod_types::ipc::Ipc;
use hexapod_types::time::monotonic_ns;
use hexapod_types::{FootTargets, Header, ImuRaw, SimControl, services};
use nix::sys::signal::Signal;

const LIMIT: Duration = Duration::from_secs(30);
const TOLERANCE_S: f64 = 0.5;

/// A recording of `span_s` seconds: FootTargets every 20 ms, raw IMU readings every 100 ms and
/// a SimControl every 0.5 s. Returns the file and its messages by topic.
fn synthetic(
    dir: &std::path::Path,
    span_s: f64,
) -> (std::path::PathBuf, BTreeMap<String, Vec<AnyMessage>>) {
    let path = dir.join("input.mcap");
    let mut rec = Recorder::create(&path, RecorderOptions::default()).expect("create");
    let mut by: BTreeMap<String, Vec<AnyMessage>> = BTreeMap::new();
    let base = 5_000_000_000u64;
    let n = (span_s / 0.02).round() as u64;
    for i in 0..=n {
        let stamp = base + i * 20_000_000;
        let mut f = FootTargets {
            body_height_m: 0.09 + i as f64 * 1e-4,
            ..FootTargets::default()
        };
        f.feet_m[0] = [0.15, 0.1 + i as f64 * 1e-3, -0.09];
        f.header = Header {
            seq: i + 1,
            stamp_ns: stamp,
            origin_ns: stamp - 1_000_000,
        };
        let m = AnyMessage::from(f);
        rec.write(services::GAIT_FEET, &m, 0).expect("write");
        by.entry(services::GAIT_FEET.to_string())
            .or_default()
            .push(m);
        if i % 5 == 0 {
            let mut r = ImuRaw {
                accel_m_s2: [0.1, -0.2, 9.7 + i as f64 * 1e-3],
                gyro_rad_s: [1e-3, 0.0, -2e-3],
                mag_ut: [21.0, -4.0, -40.0],
                temperature_c: 30.0,
                mag_fresh: u8::from(i % 10 == 0),
                ..ImuRaw::default()
            };
            r.header = Header {
                seq: i / 5 + 1,
                stamp_ns: stamp,
                origin_ns: stamp,
            };
            let m = AnyMessage::from(r);
            rec.write(services::SIM_IMU_RAW, &m, 0).expect("write");
            by.entry(services::SIM_IMU_RAW.to_string())
                .or_default()
                .push(m);
        }
        if i % 25 == 0 {
            let mut c = SimControl {
                command: 1,
                floor_rpy_rad: [i as f64 * 1e-3, 0.0, 0.0],
                ..SimControl::default()
            };
            c.header = Header {
                seq: i / 25 + 1,
                stamp_ns: stamp,
                origin_ns: 0,
            };
            let m = AnyMessage::from(c);
            rec.write(services::SIM_CONTROL, &m, 0).expect("write");
            by.entry(services::SIM_CONTROL.to_string())
                .or_default()
                .push(m);
        }
    }
    rec.finish().expect("finish");
    (path, by)
}

/// Messages received per topic, with their arrival times.
type Received = BTreeMap<String, Vec<(u64, AnyMessage)>>;

/// Subscribes in `domain`, runs the replay, and collects until `enough` says so or the replay
/// exits (then a last drain).
fn run_replay(domain: &str, args: &[&str], enough: impl Fn(&Received) -> bool) -> (Received, Proc) {
    let ipc = Ipc::open("tester", domain).expect("node");
    let subs: Vec<AnySubscriber> = [
        services::GAIT_FEET,
        services::SIM_CONTROL,
        services::SIM_IMU_RAW,
    ]
    .into_iter()
    .map(|s| {
        let kind = Kind::for_service(s).expect("a contract service");
        AnySubscriber::open(&ipc, kind, s, false).expect("sub")
    })
    .collect();
    let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_hexapod-replay"));
    cmd.args(["--domain", domain]).args(args);
    let mut proc = Proc::spawn(&mut cmd);
    let mut got: Received = BTreeMap::new();
    let end = Instant::now() + LIMIT;
    loop {
        let now = monotonic_ns();
        for sub in &subs {
            sub.drain(|m| got.entry(sub.service().into()).or_default().push((now, m)))
                .expect("rx");
        }
        if enough(&got) {
            break;
        }
        if let Ok(Some(_)) = proc.child.try_wait() {
            break;
        }
        assert!(
            Instant::now() < end,
            "replay did not finish in time:\n{}",
            proc.output()
        );
        std::thread::sleep(Duration::from_millis(1));
    }
    (got, proc)
}

fn messages(r: &Received, topic: &str) -> Vec<AnyMessage> {
    r.get(topic)
        .map(|v| v.iter().map(|(_, m)| *m).collect())
        .unwrap_or_default()
}

fn span_s(r: &Received, topic: &str, n: usize) -> f64 {
    let v = &r[topic];
    (v[n - 1].0 - v[0].0) as f64 / 1e9
}

fn check_pass(rate: f64, tag: &str) {
    let dir = tempfile::tempdir().expect("tempdir");
    let (path, want) = synthetic(dir.path(), 2.0);
    let domain = unique_domain(tag);
    let total: usize = want.values().map(Vec::len).sum();
    let (got, mut proc) = run_replay(
        &domain,
        &[path.to_str().expect("path"), "--rate", &rate.to_string()],
        |g| g.values().map(Vec::len).sum::<usize>() >= total,
    );
    let status = proc.wait(LIMIT);
    assert!(status.success(), "{}", proc.output());
    for (topic, msgs) in &want {
        assert_eq!(
            &messages(&got, topic),
            msgs,
            "{topic}: the replayed stream differs from the recording"
        );
    }
    let feet = want[services::GAIT_FEET].len();
    let expected = 2.0 / rate;
    let span = span_s(&got, services::GAIT_FEET, feet);
    assert!(
        (span - expected).abs() <= TOLERANCE_S,
        "at rate {rate} the pass took {span:.3} s, the recording spans {expected:.3} s (tolerance {TOLERANCE_S} s)"
    );
}

#[test]
fn replay_equals_the_recording_with_original_timing() {
    check_pass(1.0, "replay1");
}

#[test]
fn replay_rate_factor_scales_the_timing() {
    check_pass(2.0, "replay2");
}

#[test]
fn replay_topic_filter_sends_only_selected_topics() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (path, want) = synthetic(dir.path(), 1.0);
    let domain = unique_domain("replayf");
    let (got, mut proc) = run_replay(
        &domain,
        &[
            path.to_str().expect("path"),
            "--rate",
            "4",
            "--topics",
            services::SIM_CONTROL,
        ],
        |_| false,
    );
    assert!(proc.wait(LIMIT).success(), "{}", proc.output());
    assert_eq!(
        messages(&got, services::SIM_CONTROL),
        want[services::SIM_CONTROL]
    );
    for topic in [services::GAIT_FEET, services::SIM_IMU_RAW] {
        assert!(
            messages(&got, topic).is_empty(),
            "filtered topic {topic} was sent"
        );
    }
}

#[test]
fn replay_loop_repeats_the_recording_until_stopped() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (path, want) = synthetic(dir.path(), 0.5);
    let n = want[services::GAIT_FEET].len();
    let domain = unique_domain("replayl");
    let (got, mut proc) = run_replay(
        &domain,
        &[path.to_str().expect("path"), "--rate", "4", "--loop"],
        |g| g.get(services::GAIT_FEET).map_or(0, Vec::len) > 2 * n,
    );
    proc.signal(Signal::SIGINT);
    assert!(proc.wait(LIMIT).success(), "{}", proc.output());
    let feet = messages(&got, services::GAIT_FEET);
    assert_eq!(&feet[..n], &want[services::GAIT_FEET][..]);
    assert_eq!(
        &feet[n..2 * n],
        &want[services::GAIT_FEET][..],
        "the second pass differs"
    );
}

#[test]
fn replay_refuses_a_bad_rate_and_a_missing_file() {
    let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_hexapod-replay"));
    cmd.args(["/no/such/file.mcap", "--domain", &unique_domain("replaye")]);
    let mut p = Proc::spawn(&mut cmd);
    assert_eq!(p.wait(LIMIT).code(), Some(1));
    assert!(
        p.output().contains("cannot read /no/such/file.mcap"),
        "{}",
        p.output()
    );
    let dir = tempfile::tempdir().expect("tempdir");
    let (path, _) = synthetic(dir.path(), 0.2);
    let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_hexapod-replay"));
    cmd.arg(&path)
        .args(["--rate", "0", "--domain", &unique_domain("replayr")]);
    let mut p = Proc::spawn(&mut cmd);
    assert_eq!(p.wait(LIMIT).code(), Some(1));
    assert!(p.output().contains("positive number"), "{}", p.output());
}

#[test]
fn replay_restamp_gives_fresh_headers_and_keeps_the_origin() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (path, want) = synthetic(dir.path(), 0.2);
    let domain = unique_domain("replays");
    let n = want[services::GAIT_FEET].len();
    let before = monotonic_ns();
    let (got, mut proc) = run_replay(&domain, &[path.to_str().expect("path"), "--restamp"], |g| {
        g.get(services::GAIT_FEET).map_or(0, Vec::len) >= n
    });
    assert!(proc.wait(LIMIT).success(), "{}", proc.output());
    let feet = messages(&got, services::GAIT_FEET);
    assert_eq!(feet.len(), n);
    for (i, (m, w)) in feet.iter().zip(&want[services::GAIT_FEET]).enumerate() {
        let (h, wh) = (m.header(), w.header());
        assert_eq!(h.seq, i as u64 + 1, "fresh sequence numbers");
        assert!(h.stamp_ns >= before, "stamped at replay time");
        assert_eq!(h.origin_ns, wh.origin_ns, "the recorded origin is carried");
        if let (AnyMessage::FootTargets(a), AnyMessage::FootTargets(b)) = (m, w) {
            assert_eq!(a.feet_m, b.feet_m, "payload unchanged");
        }
    }
}
