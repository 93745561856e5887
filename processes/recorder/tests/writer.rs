//! The MCAP writer through the library: every message type of the contract round trips, splitting
//! by duration and size, flushed data readable before the file is finished, metadata, and the
//! topic filter.

// Test helpers outside #[test] functions panic on purpose: a failed setup fails the test.
#![allow(clippy::expect_used)]

use hexapod_recorder::read::read_bytes;
use hexapod_recorder::writer::{run_parts, split_path, unused_path};
use hexapod_recorder::{AnyMessage, Kind, Recorder, RecorderOptions, TopicFilter, read_recording};
use hexapod_types::{Header, ImuSample, services};

fn imu(i: u64) -> AnyMessage {
    let mut s = ImuSample {
        temperature_c: 20.0 + i as f64 * 0.01,
        ..ImuSample::default()
    };
    s.accel_m_s2 = [0.01 * i as f64, -0.02, 9.81];
    s.header = Header {
        seq: i + 1,
        stamp_ns: 1_000_000_000 + i * 10_000_000,
        origin_ns: 0,
    };
    s.into()
}

/// Every kind of shared-types' table of the messages, on its own service, is written with its
/// schema and read back unchanged: a message type added to the table is recorded with no change
/// to the recorder.
#[test]
fn every_message_type_of_the_contract_round_trips() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("all.mcap");
    let mut rec = Recorder::create(&path, RecorderOptions::default()).expect("create");
    let mut sent: Vec<(String, AnyMessage)> = Vec::new();
    for (i, kind) in Kind::ALL.iter().enumerate() {
        let info = kind.info();
        let topic = if info.per_process() {
            // a service of process `tester` under the type's prefix (diagnostics, clock answers)
            format!("{}tester", info.service)
        } else {
            info.service.to_string()
        };
        assert_eq!(Kind::for_service(&topic), Some(*kind), "{topic}");
        for n in 0..3u64 {
            let mut m = kind.default_message();
            *m.header_mut() = Header {
                seq: n + 1,
                stamp_ns: 1_000_000_000 + (i as u64 * 3 + n) * 1_000_000,
                origin_ns: 999_000_000,
            };
            rec.write(&topic, &m, 0).expect("write");
            sent.push((topic.clone(), m));
        }
    }
    rec.finish().expect("finish");
    let r = read_recording(&path, &TopicFilter::all()).expect("read");
    let got: Vec<(String, AnyMessage)> = r
        .messages
        .iter()
        .filter(|m| !m.topic.starts_with("foxglove/"))
        .map(|m| (m.topic.to_string(), m.message))
        .collect();
    assert_eq!(got, sent);
    for kind in Kind::ALL {
        assert!(
            r.topics.values().any(|t| t.schema == kind.type_name()),
            "no {} channel: {:?}",
            kind.type_name(),
            r.topics
        );
    }
}

#[test]
fn split_by_duration_gives_complete_files_in_order() {
    let dir = tempfile::tempdir().expect("tempdir");
    let base = dir.path().join("run.mcap");
    let opts = RecorderOptions {
        split_duration_ns: Some(1_000_000_000),
        robot: None,
        ..RecorderOptions::default()
    };
    let mut rec = Recorder::create(&base, opts).expect("create");
    let sent: Vec<AnyMessage> = (0..350).map(imu).collect(); // 3.5 s at 100 Hz
    for m in &sent {
        rec.write(services::IMU_SAMPLE, m, 0).expect("write");
    }
    let stats = rec.finish().expect("finish");
    assert_eq!(
        stats.files,
        (0..4).map(|i| split_path(&base, i)).collect::<Vec<_>>()
    );
    let mut got = Vec::new();
    for f in &stats.files {
        let r = read_recording(f, &TopicFilter::all()).expect("read");
        assert!(r.has_summary, "{} is not finished", f.display());
        let span =
            r.messages.last().map(|m| m.log_time_ns).unwrap_or(0) - r.messages[0].log_time_ns;
        assert!(span < 1_000_000_000, "{} spans {span} ns", f.display());
        got.extend(r.messages.into_iter().map(|m| m.message));
    }
    assert_eq!(got, sent);
    assert_eq!(
        split_path(&base, 7).file_name().and_then(|n| n.to_str()),
        Some("run_007.mcap")
    );
}

#[test]
fn split_by_size_starts_new_files() {
    let dir = tempfile::tempdir().expect("tempdir");
    let base = dir.path().join("big.mcap");
    let opts = RecorderOptions {
        split_size_bytes: Some(20_000),
        robot: None,
        ..RecorderOptions::default()
    };
    let mut rec = Recorder::create(&base, opts).expect("create");
    for i in 0..3_000 {
        rec.write(services::IMU_SAMPLE, &imu(i), 0).expect("write");
        if i % 100 == 99 {
            rec.flush().expect("flush");
        }
    }
    let stats = rec.finish().expect("finish");
    assert!(stats.files.len() >= 2, "{:?}", stats.files);
    let total: usize = stats
        .files
        .iter()
        .map(|f| {
            read_recording(f, &TopicFilter::all())
                .expect("read")
                .messages
                .len()
        })
        .sum();
    assert_eq!(total, 3_000);
}

#[test]
fn flushed_messages_are_readable_before_finish_and_metadata_is_kept() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("open.mcap");
    let mut opts = RecorderOptions {
        robot: None,
        ..RecorderOptions::default()
    };
    opts.metadata.insert("domain".into(), "robot1".into());
    let mut rec = Recorder::create(&path, opts).expect("create");
    for i in 0..50 {
        rec.write(services::IMU_SAMPLE, &imu(i), 0).expect("write");
    }
    rec.flush().expect("flush");
    for i in 50..60 {
        rec.write(services::IMU_SAMPLE, &imu(i), 0).expect("write");
    }
    // The recorder is still open: the first 50 are on disk, the last 10 in the open chunk.
    let bytes = std::fs::read(&path).expect("read");
    let r = read_bytes(&bytes, &TopicFilter::all()).expect("stream");
    assert!(!r.has_summary);
    assert_eq!(r.messages.len(), 50);
    assert_eq!(r.metadata.get("domain").map(String::as_str), Some("robot1"));
    // The same through the streaming file reader.
    let r = read_recording(&path, &TopicFilter::all()).expect("read");
    assert!(!r.has_summary);
    assert_eq!(r.messages.len(), 50);
    assert_eq!(r.metadata.get("domain").map(String::as_str), Some("robot1"));
    drop(rec); // not finished: a crash, as far as the file knows
}

#[test]
fn topic_filter_and_unstamped_messages() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("filtered.mcap");
    let opts = RecorderOptions {
        filter: TopicFilter::new(["hexapod/imu/*"]),
        ..RecorderOptions::default()
    };
    let mut rec = Recorder::create(&path, opts).expect("create");
    let mut unstamped = ImuSample::default();
    unstamped.header.seq = 1;
    rec.write(services::IMU_SAMPLE, &unstamped.into(), 77)
        .expect("write");
    rec.write(
        services::GAIT_FEET,
        &hexapod_types::FootTargets::default().into(),
        78,
    )
    .expect("write");
    rec.write(
        services::IK_JOINTS,
        &hexapod_types::JointTargets::default().into(),
        79,
    )
    .expect("write");
    let stats = rec.finish().expect("finish");
    assert_eq!(stats.service_messages, 1);
    let r = read_recording(&path, &TopicFilter::all()).expect("read");
    assert_eq!(
        r.topics.keys().collect::<Vec<_>>(),
        vec![services::IMU_SAMPLE]
    );
    // Never stamped: the receive time stands in as log time.
    assert_eq!(r.messages[0].log_time_ns, 77);
}

#[test]
fn an_existing_recording_is_never_overwritten_by_default() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("run.mcap");
    let opts = || RecorderOptions {
        robot: None,
        ..RecorderOptions::default()
    };
    let mut first = Recorder::create(&path, opts()).expect("create");
    first
        .write(services::IMU_SAMPLE, &imu(0), 0)
        .expect("write");
    first.finish().expect("finish");
    let mut second = Recorder::create(&path, opts()).expect("create");
    assert_eq!(
        second.current_path(),
        Some(dir.path().join("run-1.mcap").as_path())
    );
    second
        .write(services::IMU_SAMPLE, &imu(1), 0)
        .expect("write");
    second.finish().expect("finish");
    let r = read_recording(&path, &TopicFilter::all()).expect("read");
    assert_eq!(r.messages.len(), 1);
    assert_eq!(
        r.messages[0].message,
        imu(0),
        "the first recording is intact"
    );
    let replaced = Recorder::create(
        &path,
        RecorderOptions {
            overwrite: true,
            ..opts()
        },
    )
    .expect("create");
    assert_eq!(replaced.current_path(), Some(path.as_path()));
}

#[test]
fn the_parts_of_a_restarted_recorder_are_found_in_their_order() {
    let dir = tempfile::tempdir().expect("temp dir");
    let run = dir.path().join("run.mcap");
    assert!(run_parts(&run).is_empty(), "nothing written yet");
    // What the recorder does on each (re)start: the first free name.
    let mut written = Vec::new();
    for _ in 0..12 {
        let p = unused_path(&run);
        std::fs::write(&p, b"x").expect("write");
        written.push(p);
    }
    // Neighbours that are not parts of this run: another stem, an empty file, a split file.
    for other in ["run2.mcap", "run-x.mcap", "run_000.mcap", "other-1.mcap"] {
        std::fs::write(dir.path().join(other), b"x").expect("write");
    }
    std::fs::write(dir.path().join("run-13.mcap"), b"").expect("write");
    assert_eq!(
        run_parts(&run),
        written,
        "run, run-1 .. run-11 in numeric order"
    );
    assert_eq!(
        written[10].file_name().and_then(|n| n.to_str()),
        Some("run-10.mcap")
    );
}
