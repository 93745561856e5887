//! The recorder as a process: live services in a unique domain are recorded by the real
//! `hexapod-record` binary and read back with the mcap crate and with the independent Python
//! `mcap` reader (the 3D view's protobuf decoded there from its own descriptors); kill -9 loses nothing flushed; an unwritable path and a full file are clear
//! errors that keep what was written.

// Test helpers outside #[test] functions panic on purpose: a failed setup fails the test.
#![allow(clippy::expect_used)]

mod common;

use std::collections::BTreeMap;
use std::process::Command;
use std::time::Duration;

use common::{Proc, eventually, recorder, unique_domain};
use hexapod_recorder::{AnyMessage, Kind};
use hexapod_types::ipc::Ipc;
use hexapod_types::{
    Diagnostics, FootTargets, ImuRaw, JointTargets, LaunchEvent, SimControl, services,
    write_fixed_text,
};
use nix::sys::signal::Signal;

const LIMIT: Duration = Duration::from_secs(20);

/// Every message of the hexapod topics in a file, decoded, by topic, read with the mcap crate
/// (streaming: works with or without a summary; stops at a cut-off tail).
fn read_topics(path: &std::path::Path) -> BTreeMap<String, Vec<AnyMessage>> {
    let bytes = std::fs::read(path).expect("read file");
    let mut out: BTreeMap<String, Vec<AnyMessage>> = BTreeMap::new();
    let Ok(stream) =
        mcap::MessageStream::new_with_options(&bytes, mcap::read::Options::IgnoreEndMagic.into())
    else {
        return out;
    };
    for m in stream {
        let Ok(m) = m else { break };
        let schema = m
            .channel
            .schema
            .as_ref()
            .map(|s| s.name.clone())
            .unwrap_or_default();
        if let Some(kind) = Kind::from_type_name(&schema) {
            let msg = kind
                .decode_json(&m.data)
                .expect("message decodes as its schema's type");
            assert_eq!(m.log_time, msg.header().stamp_ns, "log time is the stamp");
            assert_eq!(
                m.publish_time,
                msg.header().stamp_ns,
                "publish time is the stamp"
            );
            out.entry(m.channel.topic.clone()).or_default().push(msg);
        }
    }
    out
}

/// Equal message lists, or a short message naming the first difference.
fn assert_same(topic: &str, got: Option<&Vec<AnyMessage>>, want: &[AnyMessage]) {
    let got = got.map(Vec::as_slice).unwrap_or(&[]);
    if let Some(i) = (0..got.len().max(want.len())).find(|&i| got.get(i) != want.get(i)) {
        panic!(
            "{topic}: {} messages recorded, {} published; first difference at {i}:\n got  {:?}\n want {:?}",
            got.len(),
            want.len(),
            got.get(i),
            want.get(i)
        );
    }
}

fn feet(i: u64) -> FootTargets {
    let mut f = FootTargets::default();
    for leg in 0..6 {
        f.feet_m[leg] = [0.1 + i as f64 * 1e-3, leg as f64 * 0.01, -0.09];
    }
    f.phase[(i % 6) as usize] = 1;
    f.body_height_m = 0.09;
    f.mode = 3;
    f
}

fn joints(i: u64) -> JointTargets {
    let mut j = JointTargets::default();
    for k in 0..18 {
        j.angles_rad[k] = (i as f64 * 0.01 + k as f64 * 0.1).sin() * 0.5;
        j.goal_ticks[k] = 400 + (i as u16 + k as u16) % 200;
    }
    j
}

fn diag(name: &str, i: u64) -> Diagnostics {
    let mut d = Diagnostics {
        msgs_in: i,
        period_median_us: 20_000.5,
        wakeups: 50,
        ..Diagnostics::default()
    };
    write_fixed_text(&mut d.process, name);
    d
}

type Expected = BTreeMap<String, Vec<AnyMessage>>;

/// Records live services: four fixed ones (the sim's raw IMU among them), a diagnostics service that exists before the
/// recorder starts, and one that appears while it runs. Returns what was published.
fn record_live(tag: &str, dir: &std::path::Path) -> (std::path::PathBuf, Expected) {
    let domain = unique_domain(tag);
    let path = dir.join(format!("{tag}.mcap"));
    let ipc = Ipc::open("tester", &domain).expect("node");
    let mut p_feet = ipc
        .publisher::<FootTargets>(services::GAIT_FEET)
        .expect("pub");
    let mut p_joints = ipc
        .publisher::<JointTargets>(services::IK_JOINTS)
        .expect("pub");
    let mut p_ctl = ipc
        .publisher::<SimControl>(services::SIM_CONTROL)
        .expect("pub");
    let mut p_early = ipc
        .publisher::<Diagnostics>(&services::diag("early"))
        .expect("pub");
    let mut p_raw = ipc.publisher::<ImuRaw>(services::SIM_IMU_RAW).expect("pub");
    let mut p_launch = ipc
        .publisher::<LaunchEvent>(services::LAUNCH_EVENTS)
        .expect("pub");
    let mut rec = Proc::spawn(&mut recorder(&domain, &path));
    rec.wait_for_line("hexapod-record: recording", LIMIT);
    let mut expected: Expected = BTreeMap::new();
    let mut push =
        |topic: &str, m: AnyMessage| expected.entry(topic.to_string()).or_default().push(m);
    for i in 0..40u64 {
        let mut f = feet(i);
        f.header = p_feet.publish(f, 1_000 + i).expect("send");
        push(services::GAIT_FEET, f.into());
        let mut j = joints(i);
        j.header = p_joints.publish(j, 1_000 + i).expect("send");
        push(services::IK_JOINTS, j.into());
        if i % 4 == 0 {
            let mut r = ImuRaw {
                accel_m_s2: [0.2, -0.1, 9.8 + i as f64 * 1e-3],
                gyro_rad_s: [0.01, -0.02, 0.003],
                mag_ut: [20.0, -3.5, -41.0],
                temperature_c: 31.25,
                mag_fresh: u8::from(i % 8 == 0),
                ..ImuRaw::default()
            };
            r.header = p_raw.publish(r, 2_000 + i).expect("send");
            push(services::SIM_IMU_RAW, r.into());
        }
        if i % 10 == 0 {
            let mut c = SimControl {
                command: 1,
                floor_rpy_rad: [0.1, -0.05, 0.0],
                ..SimControl::default()
            };
            c.header = p_ctl.publish(c, 0).expect("send");
            push(services::SIM_CONTROL, c.into());
            let mut d = diag("early", i);
            d.header = p_early.publish(d, 0).expect("send");
            push(&services::diag("early"), d.into());
            let mut e = LaunchEvent {
                kind: hexapod_types::launch_event::KILLED,
                pid: 4_000 + i as i32,
                signal: 9,
                restarts: 1,
                max_restarts: 3,
                ..LaunchEvent::default()
            };
            write_fixed_text(&mut e.process, "plant");
            e.header = p_launch.publish(e, 0).expect("send");
            push(services::LAUNCH_EVENTS, e.into());
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    // A service that appears after the recorder started is found and recorded.
    let late = services::diag("late");
    let mut p_late = ipc.publisher::<Diagnostics>(&late).expect("pub");
    rec.wait_for_line("new service hexapod/diag/late", LIMIT);
    for i in 0..5u64 {
        let mut d = diag("late", i);
        d.header = p_late.publish(d, 0).expect("send");
        push(&late, d.into());
        std::thread::sleep(Duration::from_millis(2));
    }
    // Publishers stay alive until the recorder has drained them (a dropped publisher takes its
    // unread samples with it): SIGINT, then wait for the clean exit.
    std::thread::sleep(Duration::from_millis(200));
    rec.signal(Signal::SIGINT);
    let status = rec.wait(LIMIT);
    assert!(status.success(), "recorder failed: {}", rec.output());
    drop((p_feet, p_joints, p_ctl, p_early, p_raw, p_late));
    (path, expected)
}

#[test]
fn live_services_round_trip_through_the_recorder() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (path, expected) = record_live("roundtrip", dir.path());
    let got = read_topics(&path);
    for (topic, msgs) in &expected {
        assert_same(topic, got.get(topic), msgs);
    }
    // The file is complete: summary with statistics, one channel per service, JSON + jsonschema.
    let bytes = std::fs::read(&path).expect("read");
    let summary = mcap::Summary::read(&bytes)
        .expect("summary parses")
        .expect("summary present");
    let stats = summary.stats.as_ref().expect("statistics");
    assert!(stats.chunk_count >= 1);
    let mut topics: Vec<&str> = summary
        .channels
        .values()
        .map(|c| c.topic.as_str())
        .collect();
    topics.sort_unstable();
    for t in expected.keys() {
        assert!(
            topics.contains(&t.as_str()),
            "no channel for {t}: {topics:?}"
        );
    }
    for c in summary.channels.values() {
        let s = c.schema.as_ref().expect("every channel has a schema");
        if c.topic.starts_with("foxglove/") {
            // The 3D view: protobuf with the FileDescriptorSet Foxglove's SDK ships.
            assert_eq!(c.message_encoding, "protobuf", "{}", c.topic);
            assert_eq!(s.encoding, "protobuf", "{}", c.topic);
            assert!(!s.data.is_empty(), "{}", c.topic);
        } else {
            assert_eq!(c.message_encoding, "json", "{}", c.topic);
            assert_eq!(s.encoding, "jsonschema", "{}", c.topic);
            let _: serde_json::Value = serde_json::from_slice(&s.data).expect("schema is JSON");
        }
    }
    // The 3D view is derived from the joint targets.
    assert!(
        topics.contains(&"foxglove/tf") && topics.contains(&"foxglove/scene"),
        "{topics:?}"
    );
    let schemas: Vec<&str> = summary.schemas.values().map(|s| s.name.as_str()).collect();
    assert!(
        schemas.contains(&"foxglove.FrameTransforms") && schemas.contains(&"foxglove.SceneUpdate")
    );
}

const PY_CHECK: &str = r#"
import json, struct, sys
from mcap.reader import make_reader

def check(schema, value, where):
    t = schema.get("type")
    if t == "object":
        assert isinstance(value, dict), where
        for k in schema.get("required", []):
            assert k in value, f"{where}: missing {k}"
        for k, s in schema.get("properties", {}).items():
            if k in value:
                check(s, value[k], f"{where}.{k}")
    elif t == "array":
        assert isinstance(value, list), where
        if "minItems" in schema:
            assert schema["minItems"] <= len(value) <= schema["maxItems"], where
        for i, v in enumerate(value):
            check(schema.get("items", {}), v, f"{where}[{i}]")
    elif t == "number":
        assert isinstance(value, (int, float)) and not isinstance(value, bool), where
    elif t == "integer":
        assert isinstance(value, int) and not isinstance(value, bool), where
    elif t == "string":
        assert isinstance(value, str), where
    elif t == "boolean":
        assert isinstance(value, bool), where

# Protobuf from its published wire format and descriptor.proto, with no protobuf library: the
# schema (a FileDescriptorSet) is itself decoded, then each message by the descriptor it names.
def varint(b, i):
    v = s = 0
    while True:
        c = b[i]; i += 1
        v |= (c & 0x7F) << s; s += 7
        if c < 0x80:
            return v, i

def fields(b):
    i, out = 0, []
    while i < len(b):
        key, i = varint(b, i)
        num, wt = key >> 3, key & 7
        if wt == 0:
            v, i = varint(b, i)
        elif wt == 1:
            v = b[i:i + 8]; i += 8
        elif wt == 2:
            n, i = varint(b, i); v = b[i:i + n]; i += n
        elif wt == 5:
            v = b[i:i + 4]; i += 4
        else:
            raise ValueError(f"wire type {wt}")
        assert i <= len(b), "truncated"
        out.append((num, wt, v))
    return out

def descriptors(fds):
    types = {}
    def message(pkg, d):
        name, flds, nested = None, [], []
        for n, _, v in fields(d):
            if n == 1: name = v.decode()
            elif n == 2: flds.append(v)
            elif n == 3: nested.append(v)
        full = f"{pkg}.{name}"
        spec = {}
        for f in flds:
            fd = {n: v for n, _, v in fields(f)}
            spec[fd[3]] = (fd[1].decode(), fd.get(4, 1), fd[5], fd.get(6, b"").decode().lstrip("."))
        types[full] = spec
        for d2 in nested:
            message(full, d2)
    for n, _, f in fields(fds):
        assert n == 1
        fd = fields(f)
        pkg = next((v.decode() for n2, _, v in fd if n2 == 2), "")
        for n2, _, v in fd:
            if n2 == 4:
                message(pkg, v)
    return types

SCALAR = {1: ("<d", 1), 2: ("<f", 5), 6: ("<Q", 1), 7: ("<I", 5), 15: ("<i", 5), 16: ("<q", 1)}
VARINT = {3, 4, 5, 8, 13, 14, 17, 18}

def decode(types, name, b):
    spec, out = types[name], {}
    for num, wt, v in fields(b):
        assert num in spec, f"{name}: field {num} is not in the schema"
        fname, label, ftype, tname = spec[num]
        if ftype in SCALAR and wt == 2:
            fmt, _ = SCALAR[ftype]; size = struct.calcsize(fmt)
            vals = [struct.unpack(fmt, v[k:k + size])[0] for k in range(0, len(v), size)]
        elif ftype in VARINT and wt == 2:
            vals, k = [], 0
            while k < len(v):
                x, k = varint(v, k); vals.append(x)
        elif ftype in SCALAR:
            fmt, want = SCALAR[ftype]
            assert wt == want, f"{name}.{fname}: wire type {wt}"
            vals = [struct.unpack(fmt, v)[0]]
        elif ftype in VARINT:
            assert wt == 0, f"{name}.{fname}: wire type {wt}"
            vals = [v]
        elif ftype == 9:
            assert wt == 2; vals = [v.decode()]
        elif ftype == 12:
            assert wt == 2; vals = [bytes(v)]
        elif ftype == 11:
            assert wt == 2; vals = [decode(types, tname, v)]
        else:
            raise ValueError(f"{name}.{fname}: type {ftype}")
        if label == 3:
            out.setdefault(fname, []).extend(vals)
        else:
            out[fname] = vals[-1]
    return out

with open(sys.argv[1], "rb") as f:
    reader = make_reader(f, validate_crcs=True)
    summary = reader.get_summary()
    assert summary is not None, "no summary"
    assert summary.statistics is not None, "no statistics"
    schemas, protos = {}, {}
    for sid, s in summary.schemas.items():
        if s.encoding == "protobuf":
            protos[sid] = descriptors(s.data)
            assert s.name in protos[sid], s.name
        else:
            assert s.encoding == "jsonschema", s.name
            schemas[sid] = json.loads(s.data)
            assert schemas[sid]["type"] == "object", s.name
    assert summary.chunk_indexes, "no chunk indexes"
    for ci in summary.chunk_indexes:
        assert ci.compression == "zstd", ci.compression
    counts, frames, entities = {}, set(), set()
    for schema, channel, message in reader.iter_messages():
        if channel.message_encoding == "protobuf":
            value = decode(protos[schema.id], schema.name, message.data)
            for t in value.get("transforms", []):
                frames.add((t["parent_frame_id"], t["child_frame_id"]))
                q = t["rotation"]
                norm = sum(q.get(k, 0.0) ** 2 for k in "xyzw")
                assert abs(norm - 1) < 1e-9, f"{channel.topic}: rotation {q}"
            for e in value.get("entities", []):
                entities.add((e["id"], e["frame_id"]))
        else:
            assert channel.message_encoding == "json"
            value = json.loads(message.data)
            check(schemas[schema.id], value, channel.topic)
        counts[channel.topic] = counts.get(channel.topic, 0) + 1
    assert sum(counts.values()) == summary.statistics.message_count
    for cid, n in summary.statistics.channel_message_counts.items():
        assert counts[summary.channels[cid].topic] == n
    print(json.dumps({
        "topics": counts,
        "schemas": sorted(s.name for s in summary.schemas.values()),
        "frames": sorted(frames),
        "entities": sorted(entities),
    }))
"#;

#[test]
fn python_mcap_reader_validates_file_schemas_and_summary() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (path, expected) = record_live("python", dir.path());
    let out = Command::new("python3")
        .args(["-c", PY_CHECK])
        .arg(&path)
        .output()
        .expect("python3 runs (scripts/ensure_python_tools.py installs the mcap package)");
    assert!(
        out.status.success(),
        "the Python mcap reader refused the file:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("checker prints JSON");
    for (topic, msgs) in &expected {
        assert_eq!(
            v["topics"][topic].as_u64(),
            Some(msgs.len() as u64),
            "{topic}: {v}"
        );
    }
    let schemas = v["schemas"].as_array().expect("schemas");
    for name in [
        "hexapod::FootTargets",
        "hexapod::JointTargets",
        "hexapod::Diagnostics",
        "hexapod::ImuRaw",
        "foxglove.FrameTransforms",
        "foxglove.SceneUpdate",
    ] {
        assert!(schemas.iter().any(|s| s == name), "{name} missing: {v}");
    }
    // The 3D view, decoded from its protobuf by its own descriptors: the joint targets drew the
    // legs (no truth in this recording: `world -> body` comes with them), the robot and its floor.
    let pairs = |key: &str| -> Vec<(String, String)> {
        serde_json::from_value(v[key].clone()).expect("pairs of strings")
    };
    let frames = pairs("frames");
    assert!(
        frames.contains(&("world".into(), "body".into())),
        "{frames:?}"
    );
    for leg in hexapod_types::robot::LEG_NAMES {
        for seg in ["coxa", "femur", "tibia", "foot"] {
            let child = format!("{leg}_{seg}");
            assert!(
                frames.contains(&("body".into(), child.clone())),
                "{child}: {frames:?}"
            );
        }
    }
    assert_eq!(
        pairs("entities"),
        [
            ("floor".to_string(), "world".to_string()),
            ("hexapod".to_string(), "body".to_string())
        ]
    );
}

#[test]
fn sigkill_loses_nothing_that_was_flushed() {
    let dir = tempfile::tempdir().expect("tempdir");
    let domain = unique_domain("kill");
    let path = dir.path().join("killed.mcap");
    let ipc = Ipc::open("tester", &domain).expect("node");
    let mut p = ipc
        .publisher::<FootTargets>(services::GAIT_FEET)
        .expect("pub");
    let mut rec = Proc::spawn(&mut recorder(&domain, &path));
    rec.wait_for_line("hexapod-record: recording", LIMIT);
    let mut sent = Vec::new();
    for i in 0..30u64 {
        let mut f = feet(i);
        f.header = p.publish(f, 0).expect("send");
        sent.push(AnyMessage::from(f));
        std::thread::sleep(Duration::from_millis(3));
    }
    // The periodic flush puts them on disk without any help from the recorder's shutdown.
    eventually(LIMIT, "all messages flushed to the file", || {
        (read_topics(&path).get(services::GAIT_FEET).map(Vec::len) == Some(sent.len()))
            .then_some(())
    });
    rec.signal(Signal::SIGKILL);
    let status = rec.wait(LIMIT);
    assert!(!status.success());
    let got = read_topics(&path);
    assert_same(services::GAIT_FEET, got.get(services::GAIT_FEET), &sent);
    let bytes = std::fs::read(&path).expect("read");
    assert!(
        matches!(mcap::Summary::read(&bytes), Ok(None) | Err(_)),
        "a killed file has no summary"
    );
    let r = hexapod_recorder::read::read_bytes(&bytes, &hexapod_recorder::TopicFilter::all())
        .expect("readable");
    assert!(!r.has_summary);
    assert_eq!(r.of_topic(services::GAIT_FEET).count(), sent.len());
}

#[test]
fn unwritable_path_is_a_clear_error() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("no_such_folder").join("x.mcap");
    let mut rec = Proc::spawn(&mut recorder(&unique_domain("nopath"), &path));
    let status = rec.wait(LIMIT);
    assert_eq!(status.code(), Some(1));
    let out = rec.output();
    assert!(
        out.contains("cannot create") && out.contains("no_such_folder"),
        "{out}"
    );
}

#[test]
fn full_file_is_a_clear_error_and_keeps_what_was_flushed() {
    let dir = tempfile::tempdir().expect("tempdir");
    let domain = unique_domain("full");
    let path = dir.path().join("full.mcap");
    let ipc = Ipc::open("tester", &domain).expect("node");
    let mut p = ipc
        .publisher::<JointTargets>(services::IK_JOINTS)
        .expect("pub");
    // A file size limit stands in for a full disk: writes past it fail with EFBIG (the signal
    // that would kill the process is ignored, as a shell does with `trap '' XFSZ`).
    let script = "trap '' XFSZ; ulimit -f 1024; exec \"$0\" \"$@\"";
    let mut cmd = Command::new("sh");
    cmd.arg("-c")
        .arg(script)
        .arg(env!("CARGO_BIN_EXE_hexapod-record"));
    cmd.args([
        "--domain",
        &domain,
        "--flush-ms",
        "50",
        "--progress-s",
        "0",
        "-o",
    ])
    .arg(&path);
    let mut rec = Proc::spawn(&mut cmd);
    rec.wait_for_line("hexapod-record: recording", LIMIT);
    let mut sent = Vec::new();
    let status = eventually(
        Duration::from_secs(60),
        "the recorder stops at the size limit",
        || {
            for _ in 0..20 {
                let i = sent.len() as u64;
                let mut j = joints(i);
                j.header = p.publish(j, 0).expect("send");
                sent.push(AnyMessage::from(j));
            }
            std::thread::sleep(Duration::from_millis(5));
            rec.child.try_wait().expect("try_wait")
        },
    );
    assert_eq!(status.code(), Some(1), "{}", rec.output());
    let out = rec.output();
    assert!(
        out.contains("cannot write") && out.contains("up to the last flush"),
        "{out}"
    );
    // What is in the file is an unbroken prefix of what was sent, readable to its end.
    let bytes = std::fs::read(&path).expect("read");
    let r = hexapod_recorder::read::read_bytes(&bytes, &hexapod_recorder::TopicFilter::all())
        .expect("readable");
    let got: Vec<AnyMessage> = r.of_topic(services::IK_JOINTS).map(|m| m.message).collect();
    assert!(!got.is_empty(), "nothing kept: {out}");
    // In order and unaltered (under load the recorder may skip some; it never reorders or corrupts).
    let mut last_seq = 0;
    for m in &got {
        let seq = m.header().seq;
        assert!(seq > last_seq, "out of order at seq {seq}");
        assert_eq!(
            Some(m),
            sent.get(seq as usize - 1),
            "seq {seq} differs from what was sent"
        );
        last_seq = seq;
    }
    let safe: u64 = out
        .split("keeps the ")
        .nth(1)
        .and_then(|s| s.split(' ').next())
        .and_then(|n| n.parse().ok())
        .expect("the error says how many messages are safe");
    assert!(r.messages.len() as u64 >= safe.min(1));
}

#[test]
fn a_service_of_another_type_is_a_fault_not_the_end_of_the_recording() {
    let dir = tempfile::tempdir().expect("tempdir");
    let domain = unique_domain("wrongtype");
    let path = dir.path().join("wrongtype.mcap");
    let ipc = Ipc::open("tester", &domain).expect("node");
    // Someone publishes IMU samples under the foot-target service's name.
    let _odd = ipc
        .publisher::<hexapod_types::ImuSample>(services::GAIT_FEET)
        .expect("pub");
    let mut p = ipc
        .publisher::<JointTargets>(services::IK_JOINTS)
        .expect("pub");
    let mut rec = Proc::spawn(&mut recorder(&domain, &path));
    rec.wait_for_line("hexapod-record: recording", LIMIT);
    let mut sent = Vec::new();
    for i in 0..10 {
        let mut j = joints(i);
        j.header = p.publish(j, 0).expect("send");
        sent.push(AnyMessage::from(j));
    }
    std::thread::sleep(Duration::from_millis(200));
    rec.signal(Signal::SIGINT);
    assert!(rec.wait(LIMIT).success(), "{}", rec.output());
    assert!(
        rec.output().contains("not recording hexapod/gait/feet"),
        "{}",
        rec.output()
    );
    assert_same(
        services::IK_JOINTS,
        read_topics(&path).get(services::IK_JOINTS),
        &sent,
    );
}

#[test]
fn sigterm_finishes_the_file_like_sigint() {
    let dir = tempfile::tempdir().expect("tempdir");
    let domain = unique_domain("term");
    let path = dir.path().join("term.mcap");
    let ipc = Ipc::open("tester", &domain).expect("node");
    let mut p = ipc
        .publisher::<FootTargets>(services::GAIT_FEET)
        .expect("pub");
    let mut rec = Proc::spawn(&mut recorder(&domain, &path));
    rec.wait_for_line("hexapod-record: recording", LIMIT);
    let mut sent = Vec::new();
    for i in 0..5 {
        let mut f = feet(i);
        f.header = p.publish(f, 0).expect("send");
        sent.push(AnyMessage::from(f));
    }
    std::thread::sleep(Duration::from_millis(200));
    rec.signal(Signal::SIGTERM);
    assert!(rec.wait(LIMIT).success(), "{}", rec.output());
    assert!(
        rec.output().contains("finished: wrote 5 messages"),
        "{}",
        rec.output()
    );
    let bytes = std::fs::read(&path).expect("read");
    assert!(
        matches!(mcap::Summary::read(&bytes), Ok(Some(_))),
        "finished with a summary"
    );
    assert_same(
        services::GAIT_FEET,
        read_topics(&path).get(services::GAIT_FEET),
        &sent,
    );
}
