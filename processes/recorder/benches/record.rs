//! Recording throughput: the encode + write path of `hexapod-record` (JSON encoding, the
//! Foxglove scene, zstd chunks, the periodic flush) for one second of the stack's own traffic.
//!
//! One simulated second is what the sim process set publishes in a second: foot targets, joint
//! targets and servo states at 50 Hz, IMU samples and ground truth at 100 Hz, motion commands at
//! 10 Hz and five processes' diagnostics: 365 messages. `divan` reports items/s (messages) and
//! bytes/s (JSON bytes before compression); divided by 365 this is how many times faster than
//! real time the recorder can write.
//!
//! The 3D view is measured twice in the same run: as the recorder writes it now (the `foxglove`
//! crate's typed messages, protobuf: `second_with_foxglove`, `view_update_typed`) and as it wrote
//! it before (JSON by hand, `baseline/json_scene.rs`: `second_with_json_view_baseline`,
//! `view_update_json_baseline`), the baseline's messages written through
//! `Recorder::write_encoded` beside the services, so both files hold the same messages.
//!
//! Run: `cargo bench -p hexapod-recorder --bench record`.

#![allow(clippy::expect_used)]

// The pre-typed view, for comparison only; not all of its API is used here.
#[allow(dead_code)]
#[path = "baseline/json_scene.rs"]
mod json_scene;

use divan::counter::{BytesCount, ItemsCount};
use divan::{Bencher, black_box};
use hexapod_recorder::{AnyMessage, Kind, Recorder, RecorderOptions};
use hexapod_types::messages::JOINTS;
use hexapod_types::{
    BodyTruth, Diagnostics, FootTargets, Header, ImuSample, JointTargets, MotionCommand,
    ServoStates, services, write_fixed_text,
};
use hexapod_viz::{ChannelSpec, Scene};

fn main() {
    divan::main();
}

/// The messages of simulated second `sec`, in publish order, with their topics.
fn one_second(sec: u64) -> Vec<(&'static str, AnyMessage)> {
    let mut out = Vec::with_capacity(365);
    let base = 1_000_000_000 + sec * 1_000_000_000;
    for tick in 0..100u64 {
        let stamp = base + tick * 10_000_000;
        let t = stamp as f64 / 1e9;
        let hdr = |seq: u64| Header {
            seq,
            stamp_ns: stamp,
            origin_ns: stamp - 3_000_000,
        };
        let seq = sec * 100 + tick + 1;
        let mut imu = ImuSample {
            header: hdr(seq),
            temperature_c: 31.5,
            ..ImuSample::default()
        };
        imu.accel_m_s2 = [0.1 * t.sin(), 0.05 * t.cos(), 9.81];
        imu.gyro_rad_s = [0.01 * t.cos(), 0.02, -0.003];
        imu.orientation_xyzw = [0.01, 0.02, 0.0, 0.9997];
        imu.rpy_rad = [0.02, 0.04, 0.1 * t];
        out.push((services::IMU_SAMPLE, imu.into()));
        let mut truth = BodyTruth {
            header: hdr(seq),
            sim_time_s: t,
            ..BodyTruth::default()
        };
        truth.position_m = [0.05 * t, 0.001 * t, 0.09];
        truth.orientation_xyzw = [0.0, 0.0, (0.05 * t).sin(), (0.05 * t).cos()];
        truth.rpy_rad = [0.001, -0.002, 0.1 * t];
        for leg in 0..6 {
            truth.feet_world_m[leg] = [0.05 * t + 0.1 * leg as f64, 0.15, 0.0];
        }
        truth.contact = [1, 0, 1, 0, 1, 0];
        out.push((services::SIM_TRUTH, truth.into()));
        if tick % 2 == 0 {
            let seq = sec * 50 + tick / 2 + 1;
            let mut feet = FootTargets {
                header: hdr(seq),
                body_height_m: 0.09,
                mode: 3,
                legs_allowed_in_air: 2,
                ..FootTargets::default()
            };
            for leg in 0..6 {
                feet.feet_m[leg] = [
                    0.1 + 0.02 * (t + leg as f64).sin(),
                    0.15,
                    -0.09 + 0.01 * (t * 3.0).sin().max(0.0),
                ];
            }
            out.push((services::GAIT_FEET, feet.into()));
            let mut joints = JointTargets {
                header: hdr(seq),
                ..JointTargets::default()
            };
            let mut servo = ServoStates {
                header: hdr(seq),
                ..ServoStates::default()
            };
            for j in 0..JOINTS {
                joints.angles_rad[j] = 0.3 * (t + j as f64).sin();
                joints.goal_ticks[j] = (512.0 + 100.0 * (t + j as f64).sin()) as u16;
                servo.present_ticks[j] = joints.goal_ticks[j].saturating_sub(3);
                servo.load[j] = 120 - j as i16;
                servo.voltage_dv[j] = 118;
                servo.temperature_c[j] = 38;
                servo.online[j] = 1;
                servo.torque_enabled[j] = 1;
            }
            out.push((services::IK_JOINTS, joints.into()));
            out.push((services::SERVO_STATE, servo.into()));
        }
        if tick % 10 == 0 {
            let c = MotionCommand {
                header: hdr(sec * 10 + tick / 10 + 1),
                velocity_m_s: [0.05, 0.0],
                yaw_rate_rad_s: 0.1,
                mode: 3,
                ..MotionCommand::default()
            };
            out.push((services::MOTION_COMMAND, c.into()));
        }
        if tick % 20 == 0 {
            let mut d = Diagnostics {
                header: hdr(sec + 1),
                msgs_in: 1000 * sec,
                period_median_us: 20_000.0,
                wakeups: 50,
                ..Diagnostics::default()
            };
            write_fixed_text(&mut d.process, "gait");
            out.push(("hexapod/diag/gait", d.into()));
        }
    }
    out
}

fn json_bytes(msgs: &[(&str, AnyMessage)]) -> usize {
    msgs.iter().map(|(_, m)| m.to_json().len()).sum()
}

fn stream_second(bencher: Bencher, foxglove: bool, sync: bool) {
    let dir = tempfile::tempdir().expect("tempdir");
    let opts = RecorderOptions {
        robot: foxglove.then(hexapod_types::RobotDescription::phantomx),
        sync_on_flush: sync,
        ..RecorderOptions::default()
    };
    let mut rec = Recorder::create(dir.path().join("bench.mcap"), opts).expect("create");
    let seconds: Vec<_> = (0..8).map(one_second).collect();
    let n = seconds[0].len();
    let bytes = json_bytes(&seconds[0]);
    let mut i = 0usize;
    bencher
        .counter(ItemsCount::new(n))
        .counter(BytesCount::new(bytes))
        .bench_local(|| {
            let sec = &seconds[i % seconds.len()];
            i += 1;
            for (topic, m) in sec {
                rec.write(topic, m, 0).expect("write");
            }
            // The binary flushes twice a second; once per simulated second here is the cheaper side.
            rec.flush().expect("flush");
        });
    black_box(rec.stats());
}

/// One simulated second (365 messages) with the Foxglove 3D view, no fsync.
#[divan::bench(sample_count = 30)]
fn second_with_foxglove(bencher: Bencher) {
    stream_second(bencher, true, false);
}

/// The same second with the 3D view as it was written before the typed messages: hand-written
/// JSON, the old schemas.
#[divan::bench(sample_count = 30)]
fn second_with_json_view_baseline(bencher: Bencher) {
    let dir = tempfile::tempdir().expect("tempdir");
    let opts = RecorderOptions {
        robot: None,
        sync_on_flush: false,
        ..RecorderOptions::default()
    };
    let mut rec = Recorder::create(dir.path().join("bench.mcap"), opts).expect("create");
    let desc = hexapod_types::RobotDescription::phantomx();
    let mut scene = json_scene::Scene::new(&desc, RecorderOptions::default().scene_rate_hz);
    let spec = |topic: &str, schema: &str, value: serde_json::Value| ChannelSpec {
        topic: topic.to_string(),
        message_encoding: "json",
        schema_name: schema.to_string(),
        schema_encoding: "jsonschema".to_string(),
        schema: serde_json::to_vec(&value).expect("schema").into(),
        metadata: Default::default(),
    };
    let tf = spec(
        json_scene::TF_TOPIC,
        json_scene::FRAME_TRANSFORMS_SCHEMA,
        json_scene::frame_transforms_schema(),
    );
    let sc = spec(
        json_scene::SCENE_TOPIC,
        json_scene::SCENE_UPDATE_SCHEMA,
        json_scene::scene_update_schema(),
    );
    let seconds: Vec<_> = (0..8).map(one_second).collect();
    let n = seconds[0].len();
    let bytes = json_bytes(&seconds[0]);
    let mut i = 0usize;
    bencher
        .counter(ItemsCount::new(n))
        .counter(BytesCount::new(bytes))
        .bench_local(|| {
            let sec = &seconds[i % seconds.len()];
            i += 1;
            for (topic, m) in sec {
                rec.write(topic, m, 0).expect("write");
                for v in scene.update(m) {
                    let spec = if v.topic == json_scene::TF_TOPIC {
                        &tf
                    } else {
                        &sc
                    };
                    rec.write_encoded(spec, 0, v.stamp_ns, &v.json)
                        .expect("write");
                }
            }
            rec.flush().expect("flush");
        });
    black_box(rec.stats());
}

/// One simulated second without the Foxglove topics: the raw services alone.
#[divan::bench(sample_count = 30)]
fn second_services_only(bencher: Bencher) {
    stream_second(bencher, false, false);
}

/// One simulated second with the Foxglove view and the fsync the binary does on each flush.
#[divan::bench(sample_count = 30)]
fn second_with_foxglove_and_fsync(bencher: Bencher) {
    stream_second(bencher, true, true);
}

/// A servo state's leg update of the 3D view (transforms and scene) built and encoded as the
/// recorder does now: the typed messages changed in place, then protobuf.
#[divan::bench]
fn view_update_typed(bencher: Bencher) {
    let desc = hexapod_types::RobotDescription::phantomx();
    let mut scene = Scene::new(&desc, 0.0);
    let msgs = view_inputs();
    let mut out = Vec::with_capacity(8192);
    let mut i = 0usize;
    bencher.bench_local(|| {
        let m = &msgs[i % msgs.len()];
        i += 1;
        out.clear();
        scene.update(m, |v| v.encode(&mut out));
        black_box(out.len())
    });
}

/// The same update as the recorder built it before: JSON written by hand.
#[divan::bench]
fn view_update_json_baseline(bencher: Bencher) {
    let desc = hexapod_types::RobotDescription::phantomx();
    let mut scene = json_scene::Scene::new(&desc, 0.0);
    let msgs = view_inputs();
    let mut i = 0usize;
    bencher.bench_local(|| {
        let m = &msgs[i % msgs.len()];
        i += 1;
        black_box(scene.update(m).iter().map(|v| v.json.len()).sum::<usize>())
    });
}

/// Servo states of a walk after one ground truth (so the feet carry contacts), each a leg update.
fn view_inputs() -> Vec<AnyMessage> {
    let mut sec = one_second(0);
    let truth = sec
        .iter()
        .position(|(_, m)| m.kind() == Kind::BodyTruth)
        .expect("truth");
    let mut msgs = vec![sec.swap_remove(truth).1];
    msgs.extend(
        sec.into_iter()
            .map(|(_, m)| m)
            .filter(|m| m.kind() == Kind::ServoStates),
    );
    msgs
}

/// JSON encoding alone, per message kind.
#[divan::bench(args = [Kind::FootTargets, Kind::JointTargets, Kind::ServoStates, Kind::BodyTruth, Kind::ImuSample])]
fn encode_json(bencher: Bencher, kind: Kind) {
    let msg = one_second(0)
        .into_iter()
        .map(|(_, m)| m)
        .find(|m| m.kind() == kind)
        .expect("kind in the stream");
    let mut buf = Vec::with_capacity(4096);
    bencher
        .counter(BytesCount::new(msg.to_json().len()))
        .bench_local(|| {
            buf.clear();
            black_box(&msg).write_json(&mut buf);
            black_box(buf.len())
        });
}
