//! The robot in 3D: Foxglove's well-known `foxglove.FrameTransforms` and `foxglove.SceneUpdate`
//! built from the stack's messages as the `foxglove` crate's typed structs, so a recording opened
//! in Foxglove's 3D panel, and the live view, show the hexapod walking on its floor.
//!
//! Frames: `world` -> `body` from [`BodyTruth`] (the simulator's ground truth) when present, else
//! the IMU's orientation at the commanded body height; `body` -> `<leg>_coxa|femur|tibia|foot`
//! from the measured servo ticks ([`ServoStates`]) through forward kinematics, or from the
//! commanded joint angles ([`JointTargets`]) while no servo state has been seen. The scene draws
//! the body plate, each leg as a line strip, feet coloured by ground contact, and the floor plane
//! tilted as the simulator tilts it. Output is rate-limited (by message stamps, not a clock).
//!
//! The messages are kept between updates and changed in place (their frame names, entity ids
//! and primitives are made once): an update only writes numbers, so building the view costs no
//! allocation, and it is encoded (protobuf, with the schema the crate ships) only where someone
//! reads it.

use foxglove::Encode;
use foxglove::messages::{
    Color, CubePrimitive, FrameTransform, FrameTransforms, LinePrimitive, Point3, Pose, Quaternion,
    SceneEntity, SceneUpdate, SpherePrimitive, Timestamp, Vector3, line_primitive,
};
use hexapod_types::messages::{BodyTruth, LEGS};
use hexapod_types::robot::LEG_NAMES;
use hexapod_types::{JointTargets, RobotDescription, ServoStates};

use crate::fk::{LegModel, LegPoints};
use crate::kinds::AnyMessage;

/// The topic of the frame transforms.
pub const TF_TOPIC: &str = "foxglove/tf";
/// The topic of the scene.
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
/// The scene entity of the robot (in the body frame).
pub const ROBOT_ENTITY: &str = "hexapod";
/// The scene entity of the floor (in the world frame).
pub const FLOOR_ENTITY: &str = "floor";

/// The two channels of the 3D view.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ViewChannel {
    /// `foxglove/tf`: `foxglove.FrameTransforms`.
    Transforms,
    /// `foxglove/scene`: `foxglove.SceneUpdate`.
    Scene,
}

impl ViewChannel {
    /// Both channels.
    pub const ALL: [ViewChannel; 2] = [ViewChannel::Transforms, ViewChannel::Scene];

    /// The channel's topic.
    pub fn topic(self) -> &'static str {
        match self {
            ViewChannel::Transforms => TF_TOPIC,
            ViewChannel::Scene => SCENE_TOPIC,
        }
    }

    /// Foxglove's schema name of the channel's messages.
    pub fn schema_name(self) -> &'static str {
        match self {
            ViewChannel::Transforms => FRAME_TRANSFORMS_SCHEMA,
            ViewChannel::Scene => SCENE_UPDATE_SCHEMA,
        }
    }

    /// The channel whose topic is `topic`.
    pub fn from_topic(topic: &str) -> Option<ViewChannel> {
        ViewChannel::ALL.into_iter().find(|c| c.topic() == topic)
    }
}

/// One message of the 3D view, borrowed from the [`Scene`] that made it.
#[derive(Debug, Clone, Copy)]
pub enum View<'a> {
    /// Frame transforms.
    Transforms {
        /// The stamp of the message it was made from, nanoseconds (also its timestamps).
        stamp_ns: u64,
        /// The transforms.
        message: &'a FrameTransforms,
    },
    /// A scene update.
    Scene {
        /// The stamp of the message it was made from, nanoseconds.
        stamp_ns: u64,
        /// The scene.
        message: &'a SceneUpdate,
    },
}

impl View<'_> {
    /// The channel it goes on.
    pub fn channel(&self) -> ViewChannel {
        match self {
            View::Transforms { .. } => ViewChannel::Transforms,
            View::Scene { .. } => ViewChannel::Scene,
        }
    }

    /// The stamp of the message it was made from, nanoseconds.
    pub fn stamp_ns(&self) -> u64 {
        match self {
            View::Transforms { stamp_ns, .. } | View::Scene { stamp_ns, .. } => *stamp_ns,
        }
    }

    /// Appends the message's protobuf encoding (the channel's message encoding) to `out`.
    pub fn encode(&self, out: &mut Vec<u8>) {
        let start = out.len();
        let r = match self {
            View::Transforms { message, .. } => {
                out.reserve(Encode::encoded_len(*message).unwrap_or(0));
                Encode::encode(*message, out)
            }
            View::Scene { message, .. } => {
                out.reserve(Encode::encoded_len(*message).unwrap_or(0));
                Encode::encode(*message, out)
            }
        };
        // prost fails only when the buffer cannot grow, which a Vec always can; should that
        // change, an empty message (valid protobuf: no transforms, no entities) is written.
        if r.is_err() {
            out.truncate(start);
        }
    }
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
    /// `world -> body` alone, sent with each (rate-limited) ground truth.
    world_tf: FrameTransforms,
    /// The 24 segment frames, after `world -> body` while there is no ground truth.
    legs_tf: FrameTransforms,
    scene: SceneUpdate,
}

const IDENTITY: [f64; 4] = [0.0, 0.0, 0.0, 1.0];
const BODY_SIZE_M: [f64; 3] = [0.22, 0.11, 0.03];
const BODY_COLOR: [f64; 4] = [0.3, 0.3, 0.35, 0.8];
const FOOT_SIZE_M: f64 = 0.018;
const FOOT_IN_CONTACT: [f64; 4] = [0.1, 0.9, 0.2, 1.0];
const FOOT_IN_AIR: [f64; 4] = [0.9, 0.1, 0.1, 1.0];
const FOOT_UNKNOWN: [f64; 4] = [0.8, 0.8, 0.8, 1.0];
const LEFT_LEG_COLOR: [f64; 4] = [0.2, 0.6, 1.0, 1.0];
const RIGHT_LEG_COLOR: [f64; 4] = [1.0, 0.5, 0.1, 1.0];
const LEG_THICKNESS_M: f64 = 0.008;
const PLATE_COLOR: [f64; 4] = [0.9, 0.9, 0.9, 1.0];
const PLATE_THICKNESS_M: f64 = 0.006;
/// The body plate's outline: through the coxa joints, front left round to front right.
const PLATE_RING: [usize; LEGS] = [0, 1, 2, 5, 4, 3];
const FLOOR_SIZE_M: [f64; 3] = [3.0, 3.0, 0.002];
const FLOOR_Z_M: f64 = -0.001;
const FLOOR_COLOR: [f64; 4] = [0.55, 0.55, 0.5, 0.6];

impl Scene {
    /// A scene of `desc`'s robot, emitting at most `max_rate_hz` updates per second of stream time.
    pub fn new(desc: &RobotDescription, max_rate_hz: f64) -> Self {
        let min_period_ns = if max_rate_hz > 0.0 && max_rate_hz.is_finite() {
            (1e9 / max_rate_hz) as u64
        } else {
            0
        };
        let mut legs_tf = FrameTransforms {
            transforms: Vec::with_capacity(1 + LEGS * SEGMENT_FRAMES.len()),
        };
        for leg in LEG_NAMES {
            for seg in SEGMENT_FRAMES {
                legs_tf
                    .transforms
                    .push(frame(BODY_FRAME, &format!("{leg}_{seg}")));
            }
        }
        Self {
            model: LegModel::new(desc),
            min_period_ns,
            last_legs_ns: None,
            last_truth_ns: None,
            truth: None,
            imu_xyzw: None,
            body_height_m: desc.stance.default_height_m,
            seen_servo_state: false,
            world_tf: FrameTransforms {
                transforms: vec![frame(WORLD_FRAME, BODY_FRAME)],
            },
            legs_tf,
            scene: scene_template(),
        }
    }

    /// Feeds one message of the stream; `emit` receives the view's messages it gives rise to
    /// (none, the `world -> body` transform, or the leg transforms and the scene).
    pub fn update(&mut self, msg: &AnyMessage, mut emit: impl FnMut(View<'_>)) {
        match msg {
            AnyMessage::BodyTruth(t) => {
                self.truth = Some(*t);
                let stamp = t.header.stamp_ns;
                if due(self.last_truth_ns, stamp, self.min_period_ns) {
                    self.last_truth_ns = Some(stamp);
                    let (pos, q) = self.world_body();
                    if let Some(tf) = self.world_tf.transforms.first_mut() {
                        set_transform(tf, stamp, pos, q);
                    }
                    emit(View::Transforms {
                        stamp_ns: stamp,
                        message: &self.world_tf,
                    });
                }
            }
            AnyMessage::ImuSample(s) => self.imu_xyzw = Some(s.orientation_xyzw),
            AnyMessage::FootTargets(f) if f.body_height_m.is_finite() && f.body_height_m > 0.0 => {
                self.body_height_m = f.body_height_m;
            }
            AnyMessage::ServoStates(s) => {
                self.seen_servo_state = true;
                self.legs_from_servos(s, &mut emit);
            }
            AnyMessage::JointTargets(j) if !self.seen_servo_state => {
                self.legs_from_joints(j, &mut emit);
            }
            _ => {}
        }
    }

    fn legs_from_servos(&mut self, s: &ServoStates, emit: &mut impl FnMut(View<'_>)) {
        let stamp = s.header.stamp_ns;
        if due(self.last_legs_ns, stamp, self.min_period_ns) {
            self.last_legs_ns = Some(stamp);
            let legs = self.model.from_ticks(&s.present_ticks);
            self.legs_output(stamp, &legs, emit);
        }
    }

    fn legs_from_joints(&mut self, j: &JointTargets, emit: &mut impl FnMut(View<'_>)) {
        let stamp = j.header.stamp_ns;
        if due(self.last_legs_ns, stamp, self.min_period_ns) {
            self.last_legs_ns = Some(stamp);
            let legs = self.model.from_angles(&j.angles_rad);
            self.legs_output(stamp, &legs, emit);
        }
    }

    fn legs_output(
        &mut self,
        stamp: u64,
        legs: &[LegPoints; LEGS],
        emit: &mut impl FnMut(View<'_>),
    ) {
        let segments = LEGS * SEGMENT_FRAMES.len();
        let (pos, q) = self.world_body();
        let tfs = &mut self.legs_tf.transforms;
        // Without ground truth the body frame moves with the leg updates: `world -> body` leads.
        match (self.truth.is_none(), tfs.len() > segments) {
            (true, false) => tfs.insert(0, frame(WORLD_FRAME, BODY_FRAME)),
            (false, true) => {
                tfs.remove(0);
            }
            _ => {}
        }
        let first_leg_frame = tfs.len() - segments;
        if first_leg_frame > 0 {
            set_transform(&mut tfs[0], stamp, pos, q);
        }
        for (leg, points) in legs.iter().enumerate() {
            for seg in 0..SEGMENT_FRAMES.len() {
                let from = points[seg.min(2)];
                let to = points[(seg + 1).min(3)];
                if let Some(tf) = tfs.get_mut(first_leg_frame + leg * SEGMENT_FRAMES.len() + seg) {
                    set_transform(tf, stamp, points[seg], along(from, to));
                }
            }
        }
        let contact = self.truth.map(|t| t.contact);
        let floor_rpy = self.truth.map(|t| t.floor_rpy_rad).unwrap_or([0.0; 3]);
        update_scene(&mut self.scene, stamp, legs, contact, floor_rpy);
        emit(View::Transforms {
            stamp_ns: stamp,
            message: &self.legs_tf,
        });
        emit(View::Scene {
            stamp_ns: stamp,
            message: &self.scene,
        });
    }

    fn world_body(&self) -> ([f64; 3], [f64; 4]) {
        match &self.truth {
            Some(t) => (t.position_m, normalised(t.orientation_xyzw)),
            None => (
                [0.0, 0.0, self.body_height_m],
                normalised(self.imu_xyzw.unwrap_or(IDENTITY)),
            ),
        }
    }
}

fn due(last: Option<u64>, stamp: u64, min_period_ns: u64) -> bool {
    match last {
        None => true,
        // A stamp going backwards is a restarted publisher or a replay: start again.
        Some(l) => stamp < l || stamp - l >= min_period_ns,
    }
}

/// A stamp as Foxglove's timestamp (seconds past its clock's zero; CLOCK_MONOTONIC here).
fn timestamp(ns: u64) -> Timestamp {
    let sec = u32::try_from(ns / 1_000_000_000).unwrap_or(u32::MAX);
    Timestamp::new_checked(sec, (ns % 1_000_000_000) as u32).unwrap_or(Timestamp::MAX)
}

/// A number Foxglove can draw: a non-finite value (a broken sensor, a bad solve) is drawn as 0.
fn finite(v: f64) -> f64 {
    if v.is_finite() { v } else { 0.0 }
}

fn vector3([x, y, z]: [f64; 3]) -> Vector3 {
    Vector3 {
        x: finite(x),
        y: finite(y),
        z: finite(z),
    }
}

fn point3([x, y, z]: [f64; 3]) -> Point3 {
    Point3 {
        x: finite(x),
        y: finite(y),
        z: finite(z),
    }
}

fn quaternion([x, y, z, w]: [f64; 4]) -> Quaternion {
    Quaternion {
        x: finite(x),
        y: finite(y),
        z: finite(z),
        w: finite(w),
    }
}

fn color([r, g, b, a]: [f64; 4]) -> Color {
    Color { r, g, b, a }
}

fn pose(p: [f64; 3], q: [f64; 4]) -> Pose {
    Pose {
        position: Some(vector3(p)),
        orientation: Some(quaternion(q)),
    }
}

/// A transform from `parent` to `child` at the identity, to be moved by [`set_transform`].
fn frame(parent: &str, child: &str) -> FrameTransform {
    FrameTransform {
        timestamp: Some(timestamp(0)),
        parent_frame_id: parent.to_string(),
        child_frame_id: child.to_string(),
        translation: Some(vector3([0.0; 3])),
        rotation: Some(quaternion(IDENTITY)),
    }
}

fn set_transform(tf: &mut FrameTransform, stamp: u64, t: [f64; 3], q: [f64; 4]) {
    tf.timestamp = Some(timestamp(stamp));
    tf.translation = Some(vector3(t));
    tf.rotation = Some(quaternion(q));
}

fn line(kind: line_primitive::Type, thickness: f64, points: usize, c: [f64; 4]) -> LinePrimitive {
    LinePrimitive {
        r#type: kind as i32,
        pose: Some(pose([0.0; 3], IDENTITY)),
        thickness,
        scale_invariant: false,
        points: vec![point3([0.0; 3]); points],
        color: Some(color(c)),
        colors: Vec::new(),
        indices: Vec::new(),
    }
}

/// The scene's two entities with every primitive in place: the robot (body cube, six feet, six
/// legs, the plate) in the body frame and the floor in the world frame.
fn scene_template() -> SceneUpdate {
    let mut lines: Vec<LinePrimitive> = (0..LEGS)
        .map(|leg| {
            let c = if leg < 3 {
                LEFT_LEG_COLOR
            } else {
                RIGHT_LEG_COLOR
            };
            line(line_primitive::Type::LineStrip, LEG_THICKNESS_M, 4, c)
        })
        .collect();
    lines.push(line(
        line_primitive::Type::LineLoop,
        PLATE_THICKNESS_M,
        PLATE_RING.len(),
        PLATE_COLOR,
    ));
    let robot = SceneEntity {
        timestamp: Some(timestamp(0)),
        frame_id: BODY_FRAME.to_string(),
        id: ROBOT_ENTITY.to_string(),
        // No lifetime: an entity stays until the next update replaces it.
        lifetime: None,
        frame_locked: true,
        cubes: vec![CubePrimitive {
            pose: Some(pose([0.0; 3], IDENTITY)),
            size: Some(vector3(BODY_SIZE_M)),
            color: Some(color(BODY_COLOR)),
        }],
        spheres: vec![
            SpherePrimitive {
                pose: Some(pose([0.0; 3], IDENTITY)),
                size: Some(vector3([FOOT_SIZE_M; 3])),
                color: Some(color(FOOT_UNKNOWN)),
            };
            LEGS
        ],
        lines,
        ..SceneEntity::default()
    };
    let floor = SceneEntity {
        timestamp: Some(timestamp(0)),
        frame_id: WORLD_FRAME.to_string(),
        id: FLOOR_ENTITY.to_string(),
        lifetime: None,
        frame_locked: false,
        cubes: vec![CubePrimitive {
            pose: Some(pose([0.0, 0.0, FLOOR_Z_M], IDENTITY)),
            size: Some(vector3(FLOOR_SIZE_M)),
            color: Some(color(FLOOR_COLOR)),
        }],
        ..SceneEntity::default()
    };
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![robot, floor],
    }
}

/// Moves the template's primitives to the legs' points, colours the feet by contact (grey
/// without ground truth) and tilts the floor.
fn update_scene(
    scene: &mut SceneUpdate,
    stamp: u64,
    legs: &[LegPoints; LEGS],
    contact: Option<[u8; LEGS]>,
    floor_rpy: [f64; 3],
) {
    let [robot, floor] = scene.entities.as_mut_slice() else {
        return;
    };
    robot.timestamp = Some(timestamp(stamp));
    for (leg, (sphere, pts)) in robot.spheres.iter_mut().zip(legs).enumerate() {
        sphere.pose = Some(pose(pts[3], IDENTITY));
        sphere.color = Some(color(match contact.map(|c| c[leg] != 0) {
            Some(true) => FOOT_IN_CONTACT,
            Some(false) => FOOT_IN_AIR,
            None => FOOT_UNKNOWN,
        }));
    }
    for (l, pts) in robot.lines.iter_mut().zip(legs) {
        for (p, q) in l.points.iter_mut().zip(pts) {
            *p = point3(*q);
        }
    }
    if let Some(plate) = robot.lines.get_mut(LEGS) {
        for (p, &leg) in plate.points.iter_mut().zip(&PLATE_RING) {
            *p = point3(legs[leg][0]);
        }
    }
    floor.timestamp = Some(timestamp(stamp));
    if let Some(cube) = floor.cubes.first_mut() {
        cube.pose = Some(pose([0.0, 0.0, FLOOR_Z_M], quat_from_rpy(floor_rpy)));
    }
}

/// A unit quaternion (identity for a zero or non-finite input).
fn normalised(q: [f64; 4]) -> [f64; 4] {
    let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    if n.is_finite() && n > 1e-9 {
        q.map(|v| v / n)
    } else {
        IDENTITY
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

#[cfg(test)]
mod tests {
    use super::*;
    use hexapod_types::messages::JOINTS;
    use prost::Message as _;

    /// The view's messages for `msg`, decoded back from their protobuf as a reader would.
    fn views(s: &mut Scene, msg: AnyMessage) -> Vec<(ViewChannel, u64, Decoded)> {
        let mut out = Vec::new();
        s.update(&msg, |v| {
            let mut bytes = Vec::new();
            v.encode(&mut bytes);
            let d = match v.channel() {
                ViewChannel::Transforms => {
                    Decoded::Tf(FrameTransforms::decode(bytes.as_slice()).expect("decodes"))
                }
                ViewChannel::Scene => {
                    Decoded::Scene(SceneUpdate::decode(bytes.as_slice()).expect("decodes"))
                }
            };
            out.push((v.channel(), v.stamp_ns(), d));
        });
        out
    }

    #[derive(Debug)]
    enum Decoded {
        Tf(FrameTransforms),
        Scene(SceneUpdate),
    }

    fn tf(d: &Decoded) -> &FrameTransforms {
        match d {
            Decoded::Tf(t) => t,
            Decoded::Scene(_) => panic!("a scene, not transforms"),
        }
    }

    fn scene(d: &Decoded) -> &SceneUpdate {
        match d {
            Decoded::Scene(s) => s,
            Decoded::Tf(_) => panic!("transforms, not a scene"),
        }
    }

    fn translation(t: &FrameTransform) -> Vector3 {
        t.translation.expect("translation")
    }

    #[test]
    fn joints_give_transforms_for_every_segment_and_a_scene() {
        let d = RobotDescription::phantomx();
        let mut s = Scene::new(&d, 0.0);
        let mut j = JointTargets::default();
        j.header.stamp_ns = 3_500_000_000;
        let out = views(&mut s, AnyMessage::JointTargets(j));
        assert_eq!(
            out.iter().map(|(c, ..)| *c).collect::<Vec<_>>(),
            [ViewChannel::Transforms, ViewChannel::Scene]
        );
        assert!(out.iter().all(|(_, stamp, _)| *stamp == 3_500_000_000));
        let t = &tf(&out[0].2).transforms;
        // world->body (no truth yet) + 6 legs x 4 frames
        assert_eq!(t.len(), 1 + 24);
        assert_eq!(t[0].parent_frame_id, "world");
        assert_eq!(t[0].child_frame_id, "body");
        assert_eq!(t[0].timestamp, Some(Timestamp::new(3, 500_000_000)));
        // No truth: the body stands at the default height, level.
        assert!((translation(&t[0]).z - d.stance.default_height_m).abs() < 1e-12);
        let foot = t
            .iter()
            .find(|v| v.child_frame_id == "RM_foot")
            .expect("RM foot");
        assert_eq!(foot.parent_frame_id, "body");
        assert!((translation(foot).z + 0.1114).abs() < 1e-3);
        let sc = scene(&out[1].2);
        assert_eq!(sc.entities.len(), 2);
        let robot = &sc.entities[0];
        assert_eq!(
            (robot.id.as_str(), robot.frame_id.as_str()),
            ("hexapod", "body")
        );
        assert!(robot.frame_locked);
        assert_eq!(robot.lines.len(), 7);
        assert_eq!(robot.lines[0].points.len(), 4);
        assert_eq!(
            robot.lines[0].r#type,
            line_primitive::Type::LineStrip as i32
        );
        assert_eq!(robot.lines[6].r#type, line_primitive::Type::LineLoop as i32);
        assert_eq!(robot.spheres.len(), 6);
        // A leg's line ends at its foot sphere.
        let foot_sphere = robot.spheres[4]
            .pose
            .and_then(|p| p.position)
            .expect("pose");
        let last = robot.lines[4].points[3];
        assert_eq!(
            (foot_sphere.x, foot_sphere.y, foot_sphere.z),
            (last.x, last.y, last.z)
        );
        // Feet are grey while nobody knows the contacts.
        assert_eq!(robot.spheres[0].color, Some(color(FOOT_UNKNOWN)));
        let floor = &sc.entities[1];
        assert_eq!(
            (floor.id.as_str(), floor.frame_id.as_str()),
            ("floor", "world")
        );
        assert_eq!(floor.timestamp, Some(Timestamp::new(3, 500_000_000)));
    }

    #[test]
    fn servo_states_take_over_and_truth_moves_the_body() {
        let d = RobotDescription::phantomx();
        let mut s = Scene::new(&d, 0.0);
        let mut st = ServoStates {
            present_ticks: [512; JOINTS],
            ..ServoStates::default()
        };
        st.header.stamp_ns = 10;
        assert_eq!(views(&mut s, AnyMessage::ServoStates(st)).len(), 2);
        // Once servo states are seen, joint targets no longer draw the legs.
        assert!(views(&mut s, AnyMessage::JointTargets(JointTargets::default())).is_empty());
        let mut t = BodyTruth::default();
        t.header.stamp_ns = 20;
        t.position_m = [1.0, 2.0, 0.1];
        t.orientation_xyzw = [0.0, 0.0, 0.0, 2.0];
        t.contact = [1, 0, 1, 0, 1, 0];
        t.floor_rpy_rad = [0.1, 0.0, 0.0];
        let out = views(&mut s, AnyMessage::BodyTruth(t));
        assert_eq!(out.len(), 1);
        let world = &tf(&out[0].2).transforms;
        assert_eq!(world.len(), 1);
        assert_eq!(translation(&world[0]).x, 1.0);
        assert_eq!(world[0].rotation.map(|q| q.w), Some(1.0));
        st.header.stamp_ns = 30;
        let out = views(&mut s, AnyMessage::ServoStates(st));
        // With truth, leg updates carry only the body's own frames.
        let legs = &tf(&out[0].2).transforms;
        assert_eq!(legs.len(), 24);
        assert!(legs.iter().all(|t| t.parent_frame_id == "body"));
        let robot = &scene(&out[1].2).entities[0];
        assert_eq!(robot.spheres[0].color, Some(color(FOOT_IN_CONTACT)));
        assert_eq!(robot.spheres[1].color, Some(color(FOOT_IN_AIR)));
        // The floor tilts by the truth's roll.
        let floor_q = scene(&out[1].2).entities[1].cubes[0]
            .pose
            .and_then(|p| p.orientation)
            .expect("orientation");
        assert!((floor_q.x - (0.05f64).sin()).abs() < 1e-12, "{floor_q:?}");
    }

    #[test]
    fn the_view_without_truth_follows_the_imu_and_the_commanded_height() {
        let d = RobotDescription::phantomx();
        let mut s = Scene::new(&d, 0.0);
        let imu = hexapod_types::ImuSample {
            orientation_xyzw: [0.0, 0.0, (0.2f64).sin(), (0.2f64).cos()],
            ..Default::default()
        };
        assert!(views(&mut s, AnyMessage::ImuSample(imu)).is_empty());
        let feet = hexapod_types::FootTargets {
            body_height_m: 0.07,
            ..hexapod_types::FootTargets::default()
        };
        assert!(views(&mut s, AnyMessage::FootTargets(feet)).is_empty());
        let out = views(&mut s, AnyMessage::JointTargets(JointTargets::default()));
        let world = &tf(&out[0].2).transforms[0];
        assert_eq!(translation(world).z, 0.07);
        assert!((world.rotation.map(|q| q.z).unwrap_or(0.0) - (0.2f64).sin()).abs() < 1e-12);
    }

    #[test]
    fn non_finite_numbers_are_drawn_at_zero() {
        let d = RobotDescription::phantomx();
        let mut s = Scene::new(&d, 0.0);
        let t = BodyTruth {
            position_m: [f64::NAN, f64::INFINITY, 0.1],
            ..Default::default()
        };
        let out = views(&mut s, AnyMessage::BodyTruth(t));
        let p = translation(&tf(&out[0].2).transforms[0]);
        assert_eq!((p.x, p.y, p.z), (0.0, 0.0, 0.1));
        let mut j = JointTargets::default();
        j.angles_rad[0] = f64::NAN;
        let out = views(&mut s, AnyMessage::JointTargets(j));
        for t in &tf(&out[0].2).transforms {
            let v = translation(t);
            assert!(
                v.x.is_finite() && v.y.is_finite() && v.z.is_finite(),
                "{t:?}"
            );
        }
    }

    #[test]
    fn rate_limit_uses_stamps() {
        let d = RobotDescription::phantomx();
        let mut s = Scene::new(&d, 10.0);
        let mut j = JointTargets::default();
        let mut emitted = 0;
        for i in 0..50u64 {
            j.header.stamp_ns = i * 20_000_000; // 50 Hz for one second
            if !views(&mut s, AnyMessage::JointTargets(j)).is_empty() {
                emitted += 1;
            }
        }
        assert_eq!(emitted, 10);
        // A stamp going back (a replay, a restarted publisher) starts again at once.
        j.header.stamp_ns = 5;
        assert_eq!(views(&mut s, AnyMessage::JointTargets(j)).len(), 2);
    }

    #[test]
    fn quaternion_of_yaw_and_segment_direction() {
        let q = quat_from_rpy([0.0, 0.0, core::f64::consts::FRAC_PI_2]);
        assert!((q[2] - (0.5f64).sqrt()).abs() < 1e-12 && (q[3] - (0.5f64).sqrt()).abs() < 1e-12);
        let q = along([0.0; 3], [0.0, 0.0, -1.0]);
        // x axis pointing down: pitch +90 deg
        assert!((q[1] - (0.5f64).sqrt()).abs() < 1e-12, "{q:?}");
    }

    #[test]
    fn view_channels_name_their_topics_and_schemas() {
        assert_eq!(
            ViewChannel::from_topic("foxglove/tf"),
            Some(ViewChannel::Transforms)
        );
        assert_eq!(
            ViewChannel::from_topic("foxglove/scene"),
            Some(ViewChannel::Scene)
        );
        assert_eq!(ViewChannel::from_topic("hexapod/ik/joints"), None);
        assert_eq!(
            <FrameTransforms as Encode>::get_schema().map(|s| s.name),
            Some(ViewChannel::Transforms.schema_name().to_string())
        );
        assert_eq!(
            <SceneUpdate as Encode>::get_schema().map(|s| s.name),
            Some(ViewChannel::Scene.schema_name().to_string())
        );
    }
}
