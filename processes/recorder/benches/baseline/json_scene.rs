//! The baseline of `benches/record.rs`: the 3D view as the recorder built it before it moved to
//! the `foxglove` crate's typed messages (`hexapod_viz::Scene`): JSON written by hand with
//! `push_str`, kept here unchanged (but for its paths and its tests) so that both are measured in
//! the same run. Not used by any binary.
//!
//! What it built: Foxglove's well-known `foxglove.FrameTransforms` and `foxglove.SceneUpdate`
//! messages from the recorded stream.
//!
//! Frames: `world` -> `body` from [`BodyTruth`] (the simulator's ground truth) when present, else
//! the IMU's orientation at the commanded body height; `body` -> `<leg>_coxa|femur|tibia|foot`
//! from the measured servo ticks ([`ServoStates`]) through forward kinematics, or from the
//! commanded joint angles ([`JointTargets`]) while no servo state has been seen. The scene draws
//! the body plate, each leg as a line strip, feet coloured by ground contact, and the floor plane
//! tilted as the simulator tilts it. Output is rate-limited (by message stamps, not a clock).

use core::fmt::Write as _;
use hexapod_types::messages::{BodyTruth, LEGS};
use hexapod_types::robot::LEG_NAMES;
use hexapod_types::{JointTargets, RobotDescription, ServoStates};

use serde_json::{Value, json};

use hexapod_recorder::AnyMessage;
use hexapod_recorder::fk::{LegModel, LegPoints};

/// The MCAP topic of the frame transforms.
pub const TF_TOPIC: &str = "foxglove/tf";
/// The MCAP topic of the scene.
pub const SCENE_TOPIC: &str = "foxglove/scene";
/// Foxglove's schema name for frame transforms.
pub const FRAME_TRANSFORMS_SCHEMA: &str = "foxglove.FrameTransforms";
/// Foxglove's schema name for scene updates.
pub const SCENE_UPDATE_SCHEMA: &str = "foxglove.SceneUpdate";
/// The fixed frame.
pub const WORLD_FRAME: &str = "world";
/// The body frame.
pub const BODY_FRAME: &str = "body";
/// The segment frames' suffixes, parented to `body`.
pub const SEGMENT_FRAMES: [&str; 4] = ["coxa", "femur", "tibia", "foot"];

/// One Foxglove message to write.
#[derive(Debug, Clone, PartialEq)]
pub struct FoxgloveMessage {
    /// [`TF_TOPIC`] or [`SCENE_TOPIC`].
    pub topic: &'static str,
    /// [`FRAME_TRANSFORMS_SCHEMA`] or [`SCENE_UPDATE_SCHEMA`].
    pub schema: &'static str,
    /// The source message's stamp, nanoseconds.
    pub stamp_ns: u64,
    /// The message as JSON.
    pub json: Vec<u8>,
}

/// Builds the 3D view from the stream.
#[derive(Debug, Clone)]
pub struct Scene {
    model: LegModel,
    min_period_ns: u64,
    last_legs_ns: Option<u64>,
    last_truth_ns: Option<u64>,
    truth: Option<BodyTruth>,
    imu_xyzw: Option<[f64; 4]>,
    body_height_m: f64,
    seen_servo_state: bool,
    segment_frames: [[String; 4]; LEGS],
}

impl Scene {
    /// A scene of `desc`'s robot, emitting at most `max_rate_hz` updates per second of stream time.
    pub fn new(desc: &RobotDescription, max_rate_hz: f64) -> Self {
        let min_period_ns = if max_rate_hz > 0.0 && max_rate_hz.is_finite() {
            (1e9 / max_rate_hz) as u64
        } else {
            0
        };
        Self {
            model: LegModel::new(desc),
            min_period_ns,
            last_legs_ns: None,
            last_truth_ns: None,
            truth: None,
            imu_xyzw: None,
            body_height_m: desc.stance.default_height_m,
            seen_servo_state: false,
            segment_frames: core::array::from_fn(|leg| {
                SEGMENT_FRAMES.map(|seg| format!("{}_{seg}", LEG_NAMES[leg]))
            }),
        }
    }

    /// Feeds one recorded message; returns the Foxglove messages it gives rise to.
    pub fn update(&mut self, msg: &AnyMessage) -> Vec<FoxgloveMessage> {
        match msg {
            AnyMessage::BodyTruth(t) => {
                self.truth = Some(*t);
                let stamp = t.header.stamp_ns;
                if due(self.last_truth_ns, stamp, self.min_period_ns) {
                    self.last_truth_ns = Some(stamp);
                    return vec![self.world_body_tf(stamp)];
                }
                Vec::new()
            }
            AnyMessage::ImuSample(s) => {
                self.imu_xyzw = Some(s.orientation_xyzw);
                Vec::new()
            }
            AnyMessage::FootTargets(f) => {
                if f.body_height_m.is_finite() && f.body_height_m > 0.0 {
                    self.body_height_m = f.body_height_m;
                }
                Vec::new()
            }
            AnyMessage::ServoStates(s) => {
                self.seen_servo_state = true;
                self.legs_from_servos(s)
            }
            AnyMessage::JointTargets(j) if !self.seen_servo_state => self.legs_from_joints(j),
            _ => Vec::new(),
        }
    }

    fn legs_from_servos(&mut self, s: &ServoStates) -> Vec<FoxgloveMessage> {
        let stamp = s.header.stamp_ns;
        if !due(self.last_legs_ns, stamp, self.min_period_ns) {
            return Vec::new();
        }
        self.last_legs_ns = Some(stamp);
        let legs = self.model.from_ticks(&s.present_ticks);
        self.legs_output(stamp, &legs)
    }

    fn legs_from_joints(&mut self, j: &JointTargets) -> Vec<FoxgloveMessage> {
        let stamp = j.header.stamp_ns;
        if !due(self.last_legs_ns, stamp, self.min_period_ns) {
            return Vec::new();
        }
        self.last_legs_ns = Some(stamp);
        let legs = self.model.from_angles(&j.angles_rad);
        self.legs_output(stamp, &legs)
    }

    fn legs_output(&self, stamp: u64, legs: &[LegPoints; LEGS]) -> Vec<FoxgloveMessage> {
        let mut tf = String::with_capacity(6 * 1024);
        tf.push_str(r#"{"transforms":["#);
        if self.truth.is_none() {
            // Without ground truth the body frame moves with the leg updates.
            self.world_body_into(&mut tf, stamp);
            tf.push(',');
        }
        for (leg, points) in legs.iter().enumerate() {
            for (seg, name) in self.segment_frames[leg].iter().enumerate() {
                let from = points[seg.min(2)];
                let to = points[(seg + 1).min(3)];
                if leg + seg > 0 {
                    tf.push(',');
                }
                transform_into(
                    &mut tf,
                    stamp,
                    BODY_FRAME,
                    name,
                    points[seg],
                    along(from, to),
                );
            }
        }
        tf.push_str("]}");
        vec![
            FoxgloveMessage {
                topic: TF_TOPIC,
                schema: FRAME_TRANSFORMS_SCHEMA,
                stamp_ns: stamp,
                json: tf.into_bytes(),
            },
            FoxgloveMessage {
                topic: SCENE_TOPIC,
                schema: SCENE_UPDATE_SCHEMA,
                stamp_ns: stamp,
                json: self.scene(stamp, legs).into_bytes(),
            },
        ]
    }

    fn world_body_tf(&self, stamp: u64) -> FoxgloveMessage {
        let mut tf = String::with_capacity(256);
        tf.push_str(r#"{"transforms":["#);
        self.world_body_into(&mut tf, stamp);
        tf.push_str("]}");
        FoxgloveMessage {
            topic: TF_TOPIC,
            schema: FRAME_TRANSFORMS_SCHEMA,
            stamp_ns: stamp,
            json: tf.into_bytes(),
        }
    }

    fn world_body_into(&self, out: &mut String, stamp: u64) {
        let (pos, q) = match &self.truth {
            Some(t) => (t.position_m, normalised(t.orientation_xyzw)),
            None => (
                [0.0, 0.0, self.body_height_m],
                normalised(self.imu_xyzw.unwrap_or([0.0, 0.0, 0.0, 1.0])),
            ),
        };
        transform_into(out, stamp, WORLD_FRAME, BODY_FRAME, pos, q);
    }

    /// The scene as JSON, written directly (no intermediate `Value` tree: this runs at the
    /// scene rate and is most of the recorder's cost).
    fn scene(&self, stamp: u64, legs: &[LegPoints; LEGS]) -> String {
        const IDENTITY: [f64; 4] = [0.0, 0.0, 0.0, 1.0];
        const EMPTY: &str =
            r#""metadata":[],"arrows":[],"cylinders":[],"triangles":[],"texts":[],"models":[]"#;
        let mut o = String::with_capacity(4 * 1024);
        let contact = self.truth.map(|t| t.contact);
        let line = |o: &mut String,
                    kind: u8,
                    thickness: f64,
                    pts: &mut dyn Iterator<Item = [f64; 3]>,
                    color: [f64; 4]| {
            let _ = write!(o, r#"{{"type":{kind},"pose":"#);
            pose_into(o, [0.0; 3], IDENTITY);
            o.push_str(r#","thickness":"#);
            num(o, thickness);
            o.push_str(r#","scale_invariant":false,"points":["#);
            for (i, p) in pts.enumerate() {
                if i > 0 {
                    o.push(',');
                }
                xyz_into(o, p);
            }
            o.push_str(r#"],"color":"#);
            rgba_into(o, color);
            o.push_str(r#","colors":[],"indices":[]}"#);
        };
        o.push_str(r#"{"deletions":[],"entities":[{"timestamp":"#);
        time_into(&mut o, stamp);
        let _ = write!(
            o,
            r#","frame_id":"{BODY_FRAME}","id":"hexapod","lifetime":"#
        );
        time_into(&mut o, 0);
        let _ = write!(o, r#","frame_locked":true,{EMPTY},"cubes":[{{"pose":"#);
        pose_into(&mut o, [0.0; 3], IDENTITY);
        o.push_str(r#","size":"#);
        xyz_into(&mut o, [0.22, 0.11, 0.03]);
        o.push_str(r#","color":"#);
        rgba_into(&mut o, [0.3, 0.3, 0.35, 0.8]);
        o.push_str(r#"}],"spheres":["#);
        for (leg, pts) in legs.iter().enumerate() {
            if leg > 0 {
                o.push(',');
            }
            let color = match contact.map(|c| c[leg] != 0) {
                Some(true) => [0.1, 0.9, 0.2, 1.0],
                Some(false) => [0.9, 0.1, 0.1, 1.0],
                None => [0.8, 0.8, 0.8, 1.0],
            };
            o.push_str(r#"{"pose":"#);
            pose_into(&mut o, pts[3], IDENTITY);
            o.push_str(r#","size":"#);
            xyz_into(&mut o, [0.018; 3]);
            o.push_str(r#","color":"#);
            rgba_into(&mut o, color);
            o.push('}');
        }
        o.push_str(r#"],"lines":["#);
        for (leg, pts) in legs.iter().enumerate() {
            let color = if leg < 3 {
                [0.2, 0.6, 1.0, 1.0]
            } else {
                [1.0, 0.5, 0.1, 1.0]
            };
            line(&mut o, 0, 0.008, &mut pts.iter().copied(), color);
            o.push(',');
        }
        // The body plate: through the coxa joints, front left round to front right.
        let ring = [0usize, 1, 2, 5, 4, 3];
        line(
            &mut o,
            1,
            0.006,
            &mut ring.iter().map(|&l| legs[l][0]),
            [0.9, 0.9, 0.9, 1.0],
        );
        o.push_str(r#"]},{"timestamp":"#);
        time_into(&mut o, stamp);
        let _ = write!(o, r#","frame_id":"{WORLD_FRAME}","id":"floor","lifetime":"#);
        time_into(&mut o, 0);
        let _ = write!(
            o,
            r#","frame_locked":false,{EMPTY},"spheres":[],"lines":[],"cubes":[{{"pose":"#
        );
        let floor_rpy = self.truth.map(|t| t.floor_rpy_rad).unwrap_or([0.0; 3]);
        pose_into(&mut o, [0.0, 0.0, -0.001], quat_from_rpy(floor_rpy));
        o.push_str(r#","size":"#);
        xyz_into(&mut o, [3.0, 3.0, 0.002]);
        o.push_str(r#","color":"#);
        rgba_into(&mut o, [0.55, 0.55, 0.5, 0.6]);
        o.push_str("}]}]}");
        o
    }
}

fn due(last: Option<u64>, stamp: u64, min_period_ns: u64) -> bool {
    match last {
        None => true,
        // A stamp going backwards is a restarted publisher or a replay: start again.
        Some(l) => stamp < l || stamp - l >= min_period_ns,
    }
}

fn time_into(out: &mut String, ns: u64) {
    let _ = write!(
        out,
        r#"{{"sec":{},"nsec":{}}}"#,
        ns / 1_000_000_000,
        ns % 1_000_000_000
    );
}

/// A JSON number: Rust prints the shortest text that reads back as the same f64, never with an
/// exponent; a non-finite value (not JSON) is written as 0.
fn num(out: &mut String, v: f64) {
    let v = if v.is_finite() { v } else { 0.0 };
    let _ = write!(out, "{v}");
}

/// `v` rounded to `1 / scale`: the view needs 10 um and 1e-6 of a quaternion, and shortest
/// float printing then halves the JSON (the services' own topics keep full precision).
fn round_to(v: f64, scale: f64) -> f64 {
    if v.is_finite() {
        (v * scale).round() / scale
    } else {
        0.0
    }
}

fn fields_into(out: &mut String, names: &[&str], values: &[f64]) {
    out.push('{');
    for (i, (n, v)) in names.iter().zip(values).enumerate() {
        if i > 0 {
            out.push(',');
        }
        let _ = write!(out, r#""{n}":"#);
        num(out, *v);
    }
    out.push('}');
}

fn xyz_into(out: &mut String, p: [f64; 3]) {
    fields_into(out, &["x", "y", "z"], &p.map(|v| round_to(v, 1e5)));
}

fn quat_into(out: &mut String, q: [f64; 4]) {
    fields_into(out, &["x", "y", "z", "w"], &q.map(|v| round_to(v, 1e6)));
}

fn rgba_into(out: &mut String, c: [f64; 4]) {
    fields_into(out, &["r", "g", "b", "a"], &c);
}

fn pose_into(out: &mut String, p: [f64; 3], q: [f64; 4]) {
    out.push_str(r#"{"position":"#);
    xyz_into(out, p);
    out.push_str(r#","orientation":"#);
    quat_into(out, q);
    out.push('}');
}

/// One `foxglove.FrameTransform`; frame names are this module's own (no escaping needed).
fn transform_into(
    out: &mut String,
    stamp: u64,
    parent: &str,
    child: &str,
    t: [f64; 3],
    q: [f64; 4],
) {
    out.push_str(r#"{"timestamp":"#);
    time_into(out, stamp);
    let _ = write!(
        out,
        r#","parent_frame_id":"{parent}","child_frame_id":"{child}","translation":"#
    );
    xyz_into(out, t);
    out.push_str(r#","rotation":"#);
    quat_into(out, q);
    out.push('}');
}

/// A unit quaternion (identity for a zero or non-finite input).
fn normalised(q: [f64; 4]) -> [f64; 4] {
    let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    if n.is_finite() && n > 1e-9 {
        q.map(|v| v / n)
    } else {
        [0.0, 0.0, 0.0, 1.0]
    }
}

/// Quaternion x, y, z, w of roll, pitch, yaw (rotation z, then y, then x).
pub fn quat_from_rpy([r, p, y]: [f64; 3]) -> [f64; 4] {
    let (sr, cr) = (r / 2.0).sin_cos();
    let (sp, cp) = (p / 2.0).sin_cos();
    let (sy, cy) = (y / 2.0).sin_cos();
    [
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    ]
}

/// The rotation whose x axis points from `from` to `to` (no roll).
fn along(from: [f64; 3], to: [f64; 3]) -> [f64; 4] {
    let d = [to[0] - from[0], to[1] - from[1], to[2] - from[2]];
    let yaw = d[1].atan2(d[0]);
    let pitch = -d[2].atan2(d[0].hypot(d[1]));
    quat_from_rpy([0.0, pitch, yaw])
}

/// The JSON schema of `foxglove.FrameTransforms` (the fields Foxglove reads).
pub fn frame_transforms_schema() -> Value {
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": FRAME_TRANSFORMS_SCHEMA,
        "type": "object",
        "properties": {
            "transforms": {"type": "array", "items": frame_transform_schema()}
        }
    })
}

fn time_schema() -> Value {
    json!({"type": "object", "properties": {"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}}})
}

fn xyz_schema() -> Value {
    json!({"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}}})
}

fn quat_schema() -> Value {
    json!({"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}, "w": {"type": "number"}}})
}

fn color_schema() -> Value {
    json!({"type": "object", "properties": {"r": {"type": "number"}, "g": {"type": "number"}, "b": {"type": "number"}, "a": {"type": "number"}}})
}

fn pose_schema() -> Value {
    json!({"type": "object", "properties": {"position": xyz_schema(), "orientation": quat_schema()}})
}

fn frame_transform_schema() -> Value {
    json!({
        "title": "foxglove.FrameTransform",
        "type": "object",
        "properties": {
            "timestamp": time_schema(),
            "parent_frame_id": {"type": "string"},
            "child_frame_id": {"type": "string"},
            "translation": xyz_schema(),
            "rotation": quat_schema()
        }
    })
}

/// The JSON schema of `foxglove.SceneUpdate` (the primitives this recorder writes, and the
/// other entity fields as arrays).
pub fn scene_update_schema() -> Value {
    let sized = json!({"type": "object", "properties": {"pose": pose_schema(), "size": xyz_schema(), "color": color_schema()}});
    let line = json!({
        "type": "object",
        "properties": {
            "type": {"type": "integer", "enum": [0, 1, 2]},
            "pose": pose_schema(),
            "thickness": {"type": "number"},
            "scale_invariant": {"type": "boolean"},
            "points": {"type": "array", "items": xyz_schema()},
            "color": color_schema(),
            "colors": {"type": "array", "items": color_schema()},
            "indices": {"type": "array", "items": {"type": "integer", "minimum": 0}}
        }
    });
    let any_array = json!({"type": "array"});
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": SCENE_UPDATE_SCHEMA,
        "type": "object",
        "properties": {
            "deletions": {"type": "array", "items": {"type": "object", "properties": {
                "timestamp": time_schema(), "type": {"type": "integer"}, "id": {"type": "string"}}}},
            "entities": {"type": "array", "items": {
                "type": "object",
                "properties": {
                    "timestamp": time_schema(),
                    "frame_id": {"type": "string"},
                    "id": {"type": "string"},
                    "lifetime": time_schema(),
                    "frame_locked": {"type": "boolean"},
                    "metadata": {"type": "array", "items": {"type": "object", "properties": {
                        "key": {"type": "string"}, "value": {"type": "string"}}}},
                    "arrows": any_array,
                    "cubes": {"type": "array", "items": sized},
                    "spheres": {"type": "array", "items": sized},
                    "cylinders": any_array,
                    "lines": {"type": "array", "items": line},
                    "triangles": any_array,
                    "texts": any_array,
                    "models": any_array
                }
            }}
        }
    })
}
