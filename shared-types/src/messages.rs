//! The message contract: every payload that crosses a process boundary.
//!
//! These types are a wire contract shared by separately built processes (and by outside tools that
//! open the same iceoryx2 services or read our MCAP files), so each is `#[repr(C)]`, fixed size, free
//! of pointers and `usize`, and carries an explicit type name. Padding is spelled out as `_pad` fields
//! so the layout is the same on x86-64 and on the BeagleBone's armv7. The size tests at the bottom pin
//! every layout: a change to them must be deliberate.
//!
//! Units follow REP 103 (metres, radians, seconds; body frame x forward, y left, z up). Arrays of six
//! are per leg in the order LF, LM, LR, RF, RM, RR; arrays of 18 are `leg * 3 + joint` with joints
//! coxa, femur, tibia.

use iceoryx2::prelude::ZeroCopySend;
use serde::{Deserialize, Serialize};

/// Number of legs.
pub const LEGS: usize = 6;
/// Number of joints (servos).
pub const JOINTS: usize = 18;

/// The common header of every message.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend, Serialize, Deserialize)]
#[repr(C)]
#[type_name("hexapod::Header")]
pub struct Header {
    /// Per-publisher sequence number, starting at 1 (0 means "never published").
    pub seq: u64,
    /// CLOCK_MONOTONIC in nanoseconds when the message was published.
    pub stamp_ns: u64,
    /// CLOCK_MONOTONIC of the input that caused this message, carried along the pipeline, so the
    /// end-to-end latency can be read from any log as `stamp_ns - origin_ns`.
    pub origin_ns: u64,
}

/// Every message exposes its header, so the IPC layer can count gaps and carry stamps.
pub trait Message: ZeroCopySend + Copy + Default + core::fmt::Debug + 'static {
    /// The type's entry in the table of the messages: its name, iceoryx2 type name and service.
    const INFO: crate::catalog::MessageInfo;

    /// The header of the message.
    fn header(&self) -> &Header;
    /// The header of the message, for writing.
    fn header_mut(&mut self) -> &mut Header;
}

// The impls come from the table of the messages, so a new type cannot be left without one.
macro_rules! impl_message {
    ($($name:ident: $t:ty => $service:expr),* $(,)?) => {$(
        impl Message for $t {
            const INFO: crate::catalog::MessageInfo =
                crate::catalog::message_info!($name: $t => $service);
            fn header(&self) -> &Header { &self.header }
            fn header_mut(&mut self) -> &mut Header { &mut self.header }
        }
    )*};
}

/// The name of `code` in a code-to-name table, `"unknown"` when it is not there.
fn code_name(table: &[(u8, &'static str)], code: u8) -> &'static str {
    table
        .iter()
        .find(|(c, _)| *c == code)
        .map_or("unknown", |(_, n)| *n)
}

/// The names of the bits of `bits` that a bit-to-name table knows, lowest bit first.
fn bit_names(
    table: &'static [(u8, &'static str)],
    bits: u8,
) -> impl Iterator<Item = &'static str> + Clone {
    table
        .iter()
        .filter(move |(b, _)| bits & b != 0)
        .map(|(_, n)| *n)
}

/// Commander button bits as the remote sends them (1 = pressed).
pub mod buttons {
    /// Right button 1.
    pub const R1: u8 = 0x01;
    /// Right button 2.
    pub const R2: u8 = 0x02;
    /// Right button 3.
    pub const R3: u8 = 0x04;
    /// Left button 4.
    pub const L4: u8 = 0x08;
    /// Left button 5.
    pub const L5: u8 = 0x10;
    /// Left button 6.
    pub const L6: u8 = 0x20;
    /// Right top (trigger) button.
    pub const RT: u8 = 0x40;
    /// Left top (trigger) button.
    pub const LT: u8 = 0x80;
}

/// Link status values of [`RemoteFrame::link`].
pub mod link {
    /// Frames arrive.
    pub const OK: u8 = 0;
    /// No valid frame for the link-loss timeout: the remote commands a stop.
    pub const LOST: u8 = 1;
    /// No frame was ever received since start.
    pub const WAITING: u8 = 2;

    /// Every status with its name.
    pub const NAMES: [(u8, &str); 3] = [(OK, "ok"), (LOST, "lost"), (WAITING, "waiting")];

    /// The name of link status `code` (`"unknown"` for a value not listed above).
    pub fn name(code: u8) -> &'static str {
        super::code_name(&NAMES, code)
    }
}

/// One raw ArbotiX Commander frame, as decoded from the XBee link.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend, Serialize, Deserialize)]
#[repr(C)]
#[type_name("hexapod::RemoteFrame")]
pub struct RemoteFrame {
    /// Common header; `origin_ns` is the frame's arrival.
    pub header: Header,
    /// Frames accepted since start.
    pub frames_ok: u32,
    /// Frames dropped for a bad checksum since start.
    pub frames_bad: u32,
    /// Bytes skipped while resynchronising since start.
    pub bytes_skipped: u32,
    /// Right stick, vertical, signed (byte - 128).
    pub right_v: i8,
    /// Right stick, horizontal, signed.
    pub right_h: i8,
    /// Left stick, vertical, signed.
    pub left_v: i8,
    /// Left stick, horizontal, signed.
    pub left_h: i8,
    /// Button bits, see [`buttons`].
    pub buttons: u8,
    /// The extended byte (0 on the stock remote).
    pub ext: u8,
    /// Link status, see [`link`].
    pub link: u8,
    #[serde(skip)]
    pub _pad: [u8; 5],
}

/// Gait modes carried in [`MotionCommand::mode`] and echoed in [`FootTargets::mode`].
///
/// The numbers 1, 2 and 6 are the thesis's own mode numbers; 3 and 7 are ours.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[repr(u8)]
pub enum GaitMode {
    /// Thesis mode 1: lift the leg furthest behind its future default position first (eq. 4.2).
    FurthestBehind = 1,
    /// Thesis mode 2: lift the leg closest (in time) to leaving its workspace first.
    TimeToBoundary = 2,
    /// Ours: a weighted mix of modes 1 and 2.
    Combined = 3,
    /// Thesis mode 6: stand still and level the body from the IMU (eq. 2.9).
    BalanceStand = 6,
    /// Ours: walk with the combined queue while levelling with the floor-angle estimate.
    BalanceWalk = 7,
}

impl GaitMode {
    /// The default mode of a fresh controller.
    pub const DEFAULT: GaitMode = GaitMode::Combined;

    /// Every mode, for tools that list them.
    pub const ALL: [GaitMode; 5] = [
        GaitMode::FurthestBehind,
        GaitMode::TimeToBoundary,
        GaitMode::Combined,
        GaitMode::BalanceStand,
        GaitMode::BalanceWalk,
    ];

    /// The mode with wire value `v`, if any.
    pub fn from_u8(v: u8) -> Option<GaitMode> {
        GaitMode::ALL.into_iter().find(|m| *m as u8 == v)
    }

    /// The mode's name as scenario files, command lines and progress output spell it
    /// (`"balance-walk"`).
    pub fn name(self) -> &'static str {
        match self {
            GaitMode::FurthestBehind => "furthest-behind",
            GaitMode::TimeToBoundary => "time-to-boundary",
            GaitMode::Combined => "combined",
            GaitMode::BalanceStand => "balance-stand",
            GaitMode::BalanceWalk => "balance-walk",
        }
    }

    /// The mode named `name` (as [`GaitMode::name`] spells it), if any.
    pub fn from_name(name: &str) -> Option<GaitMode> {
        GaitMode::ALL.into_iter().find(|m| m.name() == name)
    }

    /// The name of wire value `v` of [`MotionCommand::mode`]: a mode's name, `"keep"` for 0
    /// (keep the current mode), `"unknown"` for any other value.
    pub fn wire_name(v: u8) -> &'static str {
        match GaitMode::from_u8(v) {
            Some(m) => m.name(),
            None if v == 0 => "keep",
            None => "unknown",
        }
    }
}

/// Gaits carried in [`MotionCommand::gait`] and echoed in [`FootTargets::gait`]: how many legs
/// may swing together. Which legs swing is still the mode's queue
/// under the lift rules (with three in the air those rules leave only the two tripods).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[repr(u8)]
pub enum GaitChoice {
    /// The thesis's Table 4.1: one, two or three legs by speed and yaw rate, seamlessly.
    Free = 1,
    /// Three legs at a time: the two tripods alternate, at any speed.
    Tripod = 2,
    /// Two legs at a time.
    Ripple = 3,
    /// One leg at a time.
    Wave = 4,
}

impl GaitChoice {
    /// The gait of a fresh controller.
    pub const DEFAULT: GaitChoice = GaitChoice::Free;

    /// Every gait, for tools that list them.
    pub const ALL: [GaitChoice; 4] = [
        GaitChoice::Free,
        GaitChoice::Tripod,
        GaitChoice::Ripple,
        GaitChoice::Wave,
    ];

    /// The gait with wire value `v`, if any.
    pub fn from_u8(v: u8) -> Option<GaitChoice> {
        GaitChoice::ALL.into_iter().find(|m| *m as u8 == v)
    }

    /// The gait's name as scenario files and command lines spell it.
    pub fn name(self) -> &'static str {
        match self {
            GaitChoice::Free => "free",
            GaitChoice::Tripod => "tripod",
            GaitChoice::Ripple => "ripple",
            GaitChoice::Wave => "wave",
        }
    }

    /// The gait named `name`, if any.
    pub fn from_name(name: &str) -> Option<GaitChoice> {
        GaitChoice::ALL.into_iter().find(|m| m.name() == name)
    }

    /// How many legs may be in the air together; `None` for the free gait (Table 4.1 decides).
    pub fn legs_in_air(self) -> Option<u8> {
        match self {
            GaitChoice::Free => None,
            GaitChoice::Tripod => Some(3),
            GaitChoice::Ripple => Some(2),
            GaitChoice::Wave => Some(1),
        }
    }
}

/// Bits of [`MotionCommand::flags`].
pub mod motion_flags {
    /// The source lost its link (or stopped): zero velocity, legs back to stance.
    pub const STOP: u8 = 0x01;
    /// Sit down (lowest height) and then relax.
    pub const SIT: u8 = 0x02;

    /// Every bit with its name.
    pub const NAMES: [(u8, &str); 2] = [(STOP, "stop"), (SIT, "sit")];

    /// The names of the bits set in `bits`, lowest first (unknown bits are left out).
    pub fn names(bits: u8) -> impl Iterator<Item = &'static str> + Clone {
        super::bit_names(&NAMES, bits)
    }
}

/// What the robot is asked to do: the output of any remote, script or teleop.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[repr(C)]
#[type_name("hexapod::MotionCommand")]
pub struct MotionCommand {
    /// Common header; `origin_ns` is the input's arrival (a remote frame, a script tick).
    pub header: Header,
    /// Body velocity in the body frame (x forward, y left), m/s.
    pub velocity_m_s: [f64; 2],
    /// Yaw rate about body z, rad/s (positive turns left).
    pub yaw_rate_rad_s: f64,
    /// Body height rate, m/s (positive raises the body).
    pub height_rate_m_s: f64,
    /// The body's pose over its feet (Phoenix's body translate), metres, x forward and y left of
    /// where the gait would hold it; absolute, not a rate: 0 is the neutral pose. The body height
    /// is the rate above. The gait clamps it to its limits and moves to it at its own rate.
    #[serde(default)]
    pub body_offset_m: [f64; 2],
    /// The body's attitude over its feet (Phoenix's body rotate), roll, pitch and yaw, rad;
    /// absolute, 0 is level (or, balancing, level to gravity). Clamped and rate-limited as
    /// `body_offset_m`.
    #[serde(default)]
    pub body_rpy_rad: [f64; 3],
    /// With [`MotionCommand::single_leg`]: the lifted foot's offset from above its default
    /// stance, metres (x forward, y left, z up of the lifted point), absolute.
    #[serde(default)]
    pub foot_offset_m: [f64; 3],
    /// Requested gait mode as a [`GaitMode`] value; 0 keeps the current mode.
    pub mode: u8,
    /// Bits of [`motion_flags`].
    pub flags: u8,
    /// Requested gait as a [`GaitChoice`] value (how many legs swing together); 0 keeps it.
    #[serde(default)]
    pub gait: u8,
    /// Single-leg mode (Phoenix's): 0 walks; 1 to 6 lift that leg (LF, LM, LR, RF, RM, RR) and
    /// move its foot by [`MotionCommand::foot_offset_m`] while the other five hold the body.
    #[serde(default)]
    pub single_leg: u8,
    #[serde(skip)]
    pub _pad: [u8; 4],
}

impl MotionCommand {
    /// The stop every source sends (link lost, end of a script, a silent source): no motion,
    /// legs back to stance, the current gait mode kept (mode 0). The one place a stop is built.
    pub fn stop() -> MotionCommand {
        MotionCommand {
            flags: motion_flags::STOP,
            ..MotionCommand::default()
        }
    }

    /// A stop that keeps this command's mode and header, for a consumer that turns a stale
    /// command into a stop (the header still names the input that caused it).
    /// The stop also takes the body back to its neutral pose and puts a single leg down: a
    /// stale source may have left the body leaning, which is no safe state to wait in.
    pub fn to_stop(&self) -> MotionCommand {
        MotionCommand {
            velocity_m_s: [0.0; 2],
            yaw_rate_rad_s: 0.0,
            height_rate_m_s: 0.0,
            body_offset_m: [0.0; 2],
            body_rpy_rad: [0.0; 3],
            foot_offset_m: [0.0; 3],
            single_leg: 0,
            flags: motion_flags::STOP,
            ..*self
        }
    }

    /// Whether every number of the command is finite (a command that is not is a stop).
    pub fn is_finite(&self) -> bool {
        self.velocity_m_s
            .iter()
            .chain(&[self.yaw_rate_rad_s, self.height_rate_m_s])
            .chain(&self.body_offset_m)
            .chain(&self.body_rpy_rad)
            .chain(&self.foot_offset_m)
            .all(|v| v.is_finite())
    }

    /// True when the command asks for a stop (the STOP flag).
    pub fn is_stop(&self) -> bool {
        self.flags & motion_flags::STOP != 0
    }
}

/// IMU sample status values of [`ImuSample::status`].
pub mod imu_status {
    /// A fresh, fused sample.
    pub const OK: u8 = 0;
    /// Still estimating the gyroscope bias; orientation is not yet trustworthy.
    pub const CALIBRATING: u8 = 1;
    /// A read failed and was retried (the sample is fresh if the retry worked, else it repeats
    /// the last good raw values).
    pub const RETRIED: u8 = 2;
    /// The sensor stopped answering and was initialised again.
    pub const REINITIALISED: u8 = 3;
    /// The sensor does not answer; values are stale.
    pub const FAULT: u8 = 4;

    /// Every status with its name.
    pub const NAMES: [(u8, &str); 5] = [
        (OK, "ok"),
        (CALIBRATING, "calibrating"),
        (RETRIED, "retried"),
        (REINITIALISED, "reinitialised"),
        (FAULT, "fault"),
    ];

    /// The name of IMU status `code` (`"unknown"` for a value not listed above).
    pub fn name(code: u8) -> &'static str {
        super::code_name(&NAMES, code)
    }
}

/// One IMU sample: raw values in SI units and the fused orientation.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[repr(C)]
#[type_name("hexapod::ImuSample")]
pub struct ImuSample {
    /// Common header; `origin_ns` is the time of the read.
    pub header: Header,
    /// Specific force in the body frame, m/s^2 (about +9.81 on z when level and still).
    pub accel_m_s2: [f64; 3],
    /// Angular rate in the body frame, rad/s.
    pub gyro_rad_s: [f64; 3],
    /// Magnetic field in the body frame, microtesla.
    pub mag_ut: [f64; 3],
    /// Fused orientation of the body in the world, quaternion x, y, z, w.
    pub orientation_xyzw: [f64; 4],
    /// The same as roll, pitch, yaw (rad).
    pub rpy_rad: [f64; 3],
    /// Die temperature, degrees Celsius.
    pub temperature_c: f64,
    /// See [`imu_status`].
    pub status: u8,
    #[serde(skip)]
    pub _pad: [u8; 7],
}

/// What a simulated MPU-9150 reads, in the sensor's own axes and SI units, before any
/// calibration, mounting rotation or fusion: the sim-plant emulates the sensor and the real
/// `hexapod-imu` (its `sim` source) turns these into [`ImuSample`]s exactly as it does the chip's.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[repr(C)]
#[type_name("hexapod::ImuRaw")]
pub struct ImuRaw {
    /// Common header; `origin_ns` is the simulated read's time.
    pub header: Header,
    /// Specific force in the sensor frame, m/s^2, with the sensor's bias and noise.
    pub accel_m_s2: [f64; 3],
    /// Angular rate in the sensor frame, rad/s, with the sensor's bias, drift and noise.
    pub gyro_rad_s: [f64; 3],
    /// Magnetic field in the sensor frame, microtesla (valid when `mag_fresh` is 1).
    pub mag_ut: [f64; 3],
    /// Die temperature, degrees Celsius.
    pub temperature_c: f64,
    /// 1 when the magnetometer has a new measurement in this sample (the AK8975 runs slower).
    pub mag_fresh: u8,
    #[serde(skip)]
    pub _pad: [u8; 7],
}

/// Leg phase values of [`FootTargets::phase`].
pub mod phase {
    /// The foot is on the ground and pushes the body.
    pub const STANCE: u8 = 0;
    /// The foot is in the air on its swing trajectory.
    pub const SWING: u8 = 1;

    /// Every phase with its name.
    pub const NAMES: [(u8, &str); 2] = [(STANCE, "stance"), (SWING, "swing")];

    /// The name of phase `code` (`"unknown"` for a value not listed above).
    pub fn name(code: u8) -> &'static str {
        super::code_name(&NAMES, code)
    }
}

/// Bits of [`FootTargets::flags`].
pub mod feet_flags {
    /// The body was slowed because a leg would leave its workspace and none could lift.
    pub const SLOWED: u8 = 0x01;
    /// The body was halted for the same reason.
    pub const HALTED: u8 = 0x02;
    /// The command was limited to what the legs can follow.
    pub const COMMAND_LIMITED: u8 = 0x04;
    /// The remote asked for a stop (link loss); legs return to stance.
    pub const STOPPED: u8 = 0x08;
    /// The servos' states went silent (their bus or the plant is down): the gait holds the
    /// last targets instead of walking on blind, until states come back.
    pub const HOLDING: u8 = 0x10;
    /// A leg's servo failed: that leg is parked and the other five walk
    /// ([`super::FootTargets::parked_leg`]).
    pub const LEG_PARKED: u8 = 0x20;
    /// Servos of two or more legs failed: the body stands where it is.
    pub const LEGS_FAULTY: u8 = 0x40;
    /// A foot that landed carries no load yet: it reaches down for the ground under it.
    pub const REACHING: u8 = 0x80;

    /// Every bit with its name.
    pub const NAMES: [(u8, &str); 8] = [
        (SLOWED, "slowed"),
        (HALTED, "halted"),
        (COMMAND_LIMITED, "command_limited"),
        (STOPPED, "stopped"),
        (HOLDING, "holding"),
        (LEG_PARKED, "leg_parked"),
        (LEGS_FAULTY, "legs_faulty"),
        (REACHING, "reaching"),
    ];

    /// The names of the bits set in `bits`, lowest first (unknown bits are left out).
    pub fn names(bits: u8) -> impl Iterator<Item = &'static str> + Clone {
        super::bit_names(&NAMES, bits)
    }
}

/// The gait planner's output: where each foot should be, in the body frame.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[repr(C)]
#[type_name("hexapod::FootTargets")]
pub struct FootTargets {
    /// Common header; `origin_ns` carried from the latest MotionCommand.
    pub header: Header,
    /// Foot positions in the body frame, metres.
    pub feet_m: [[f64; 3]; LEGS],
    /// The velocity the body is actually moved at after limiting, m/s (body frame).
    pub body_velocity_m_s: [f64; 2],
    /// The yaw rate the body is actually turned at after limiting, rad/s.
    pub body_yaw_rate_rad_s: f64,
    /// Body height above the ground (coxa axis to stance feet), metres.
    pub body_height_m: f64,
    /// The controller's estimate of the floor's roll and pitch, rad.
    pub floor_roll_pitch_rad: [f64; 2],
    /// The body pose the gait holds now (the command's, once reached): offset over the feet, m.
    #[serde(default)]
    pub body_offset_m: [f64; 2],
    /// ... and attitude over the feet, roll, pitch, yaw, rad.
    #[serde(default)]
    pub body_rpy_rad: [f64; 3],
    /// Per leg, see [`phase`].
    pub phase: [u8; LEGS],
    /// The lift quota in force (1, 2 or 3).
    pub legs_allowed_in_air: u8,
    /// The active [`GaitMode`] value.
    pub mode: u8,
    /// Bits of [`feet_flags`].
    pub flags: u8,
    /// The active [`GaitChoice`] value.
    #[serde(default)]
    pub gait: u8,
    /// The leg held up in single-leg mode, 1 to 6, or 0.
    #[serde(default)]
    pub single_leg: u8,
    /// The leg parked because a servo of it failed (the other five walk), 1 to 6, or 0.
    #[serde(default)]
    pub parked_leg: u8,
    #[serde(skip)]
    pub _pad: [u8; 4],
}

/// Status values of [`Odometry::status`]: what the estimate of this tick stood on.
pub mod odometry_status {
    /// The legs (three or more stance feet that agree) and the IMU's yaw both went in.
    pub const OK: u8 = 0;
    /// The legs only: no usable IMU sample (none, too old, or not OK).
    pub const LEGS_ONLY: u8 = 1;
    /// Fewer than three feet stood on their footholds: the translation is carried on at the
    /// last velocity, the IMU carries the heading.
    pub const FEW_FEET: u8 = 2;
    /// No new servo states since the previous tick: nothing measured this tick.
    pub const STALE: u8 = 3;
    /// Not estimating: before the first servo states, while the gait holds, settles a taken-up
    /// pose or has just started again (the next states begin a new estimate).
    pub const WAITING: u8 = 4;

    /// Every status with its name.
    pub const NAMES: [(u8, &str); 5] = [
        (OK, "ok"),
        (LEGS_ONLY, "legs_only"),
        (FEW_FEET, "few_feet"),
        (STALE, "stale"),
        (WAITING, "waiting"),
    ];

    /// The name of odometry status `code` (`"unknown"` for a value not listed above).
    pub fn name(code: u8) -> &'static str {
        super::code_name(&NAMES, code)
    }
}

/// Bits of [`Odometry::flags`]: what the closed loop did this tick.
pub mod odometry_flags {
    /// The closed loop is switched on (`hexapod-gait` without `--no-closed-loop`).
    pub const CLOSED_LOOP: u8 = 0x01;
    /// The correction changed the command this tick.
    pub const CORRECTING: u8 = 0x02;
    /// The correction is at its bound.
    pub const SATURATED: u8 = 0x04;
    /// The correction did not integrate this tick (the planner slowed, halted or capped the
    /// body, or the estimate stood on too little).
    pub const FROZEN: u8 = 0x08;
    /// A standing foot slipped (it was further from its foothold than the odometry allows) and
    /// was anchored again where it is.
    pub const FOOT_REJECTED: u8 = 0x10;
    /// The ik's joint targets had come in since the previous tick (the gait's hold for a
    /// silent ik counts from them). With the estimate's stamps, it says exactly what the tick
    /// took in: whether the ik's answer was in the queue at the tick is a race on a loaded
    /// machine, and a replay cannot tell it from the stamps.
    pub const IK_ANSWERED: u8 = 0x20;

    /// Every bit with its name.
    pub const NAMES: [(u8, &str); 6] = [
        (CLOSED_LOOP, "closed_loop"),
        (CORRECTING, "correcting"),
        (SATURATED, "saturated"),
        (FROZEN, "frozen"),
        (FOOT_REJECTED, "foot_rejected"),
        (IK_ANSWERED, "ik_answered"),
    ];

    /// The names of the bits set in `bits`, lowest first (unknown bits are left out).
    pub fn names(bits: u8) -> impl Iterator<Item = &'static str> + Clone {
        super::bit_names(&NAMES, bits)
    }
}

/// The gait's estimate of the body's motion over the ground, from leg odometry (the stance
/// feet's present positions through forward kinematics) fused with the IMU's yaw: what the
/// closed loop corrects the command with, published every control tick next to the foot
/// targets (the sim's [`BodyTruth`] is never an input to it).
///
/// The odometry frame is the body's pose when the estimate began (the gait's start, or its
/// last hold): x forward, y left, z up, yaw about z; it drifts as any odometry does.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[repr(C)]
#[type_name("hexapod::Odometry")]
pub struct Odometry {
    /// Common header; `origin_ns` carried from the newest servo states received.
    pub header: Header,
    /// The body's velocity over the ground in its own frame, m/s (low-passed, about 0.2 s).
    pub velocity_m_s: [f64; 2],
    /// The body's yaw rate, rad/s (low-passed like the velocity).
    pub yaw_rate_rad_s: f64,
    /// The body's position in the odometry frame, metres.
    pub position_m: [f64; 2],
    /// The body's heading in the odometry frame, rad (-pi..pi): the legs' and the IMU's fused.
    pub yaw_rad: f64,
    /// The heading from the legs alone, rad (-pi..pi), for comparing the two sources.
    pub leg_yaw_rad: f64,
    /// The IMU yaw rate's bias the fusion implies (the fused heading's offset from the legs'
    /// over the fusion's time constant), rad/s.
    pub gyro_bias_rad_s: f64,
    /// What the closed loop added to the commanded velocity this tick, m/s (body frame).
    pub correction_velocity_m_s: [f64; 2],
    /// What it added to the commanded yaw rate, rad/s.
    pub correction_yaw_rate_rad_s: f64,
    /// RMS distance of the standing feet from their footholds after this tick's fit, metres.
    pub residual_m: f64,
    /// `stamp_ns` of the newest servo states the gait had received at this tick (0: none yet):
    /// with `imu_stamp_ns`, what a replay hands the gait to reproduce the tick exactly.
    pub servo_stamp_ns: u64,
    /// `stamp_ns` of the newest IMU sample the gait had received at this tick (0: none).
    pub imu_stamp_ns: u64,
    /// The control tick's time (CLOCK_MONOTONIC) this estimate and the foot targets published
    /// with it were computed at: the time every age rule of the gait's core was judged at.
    pub tick_ns: u64,
    /// Bit per leg (bit 0 = LF ... bit 5 = RR): the feet standing on their footholds.
    pub stance_legs: u8,
    /// Bit per leg: standing feet that slipped this tick (anchored again where they are).
    pub rejected_legs: u8,
    /// See [`odometry_status`].
    pub status: u8,
    /// Bits of [`odometry_flags`].
    pub flags: u8,
    #[serde(skip)]
    pub _pad: [u8; 4],
}

/// Per-leg status values of [`JointTargets::leg_status`].
pub mod leg_status {
    /// Solved exactly.
    pub const OK: u8 = 0;
    /// Unreachable: moved to the nearest reachable point on the same bearing.
    pub const PROJECTED: u8 = 1;
    /// Not solvable (NaN, infinite, behind the coxa): the last good solution is kept.
    pub const KEPT_LAST: u8 = 2;
    /// Solved, but at least one tick was clamped to the servo's hard limits.
    pub const CLAMPED: u8 = 3;

    /// Every status with its name.
    pub const NAMES: [(u8, &str); 4] = [
        (OK, "ok"),
        (PROJECTED, "projected"),
        (KEPT_LAST, "kept_last"),
        (CLAMPED, "clamped"),
    ];

    /// The name of leg status `code` (`"unknown"` for a value not listed above).
    pub fn name(code: u8) -> &'static str {
        super::code_name(&NAMES, code)
    }
}

/// The IK's output: joint angles and servo ticks for all 18 servos.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[repr(C)]
#[type_name("hexapod::JointTargets")]
pub struct JointTargets {
    /// Common header; `seq`-for-`seq` one per FootTargets, `origin_ns` carried.
    pub header: Header,
    /// Joint angles relative to the servo's centre (tick 512), radians, per `leg * 3 + joint`.
    pub angles_rad: [f64; JOINTS],
    /// Goal positions in servo ticks (0..1023), inside the description's limits.
    pub goal_ticks: [u16; JOINTS],
    /// Moving speed register values (0 = no limit, the default).
    pub moving_speed: [u16; JOINTS],
    /// Per leg, see [`leg_status`].
    pub leg_status: [u8; LEGS],
    #[serde(skip)]
    pub _pad: [u8; 2],
}

/// Servo error bits as the AX-12A reports them in status packets.
pub mod servo_error {
    /// Input voltage out of range.
    pub const VOLTAGE: u8 = 0x01;
    /// Goal outside the angle limits.
    pub const ANGLE_LIMIT: u8 = 0x02;
    /// Overheating.
    pub const OVERHEAT: u8 = 0x04;
    /// Instruction parameter out of range.
    pub const RANGE: u8 = 0x08;
    /// Bad checksum in the instruction.
    pub const CHECKSUM: u8 = 0x10;
    /// Overload: the load could not be held.
    pub const OVERLOAD: u8 = 0x20;
    /// Unknown instruction.
    pub const INSTRUCTION: u8 = 0x40;

    /// Every bit with its name, as messages spell it.
    pub const NAMES: [(u8, &str); 7] = [
        (VOLTAGE, "input voltage"),
        (ANGLE_LIMIT, "angle limit"),
        (OVERHEAT, "overheating"),
        (RANGE, "range"),
        (CHECKSUM, "checksum"),
        (OVERLOAD, "overload"),
        (INSTRUCTION, "instruction"),
    ];

    /// The names of the bits set in `bits`, lowest first (bit 7 has no meaning and is left out).
    pub fn names(bits: u8) -> impl Iterator<Item = &'static str> + Clone {
        super::bit_names(&NAMES, bits)
    }

    /// The bits of `bits` as one text for a message: `"overheating, overload"`, or
    /// `"no error"` when none is set.
    pub fn describe(bits: u8) -> String {
        let names: Vec<&str> = names(bits).collect();
        if names.is_empty() {
            "no error".into()
        } else {
            names.join(", ")
        }
    }
}

/// The servos' reported state, from the servo bus or the sim-plant.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend, Serialize, Deserialize)]
#[repr(C)]
#[type_name("hexapod::ServoStates")]
pub struct ServoStates {
    /// Common header; `origin_ns` carried from the JointTargets that this cycle wrote.
    pub header: Header,
    /// Present position, ticks.
    pub present_ticks: [u16; JOINTS],
    /// The goal position each servo holds (its register as last written or read), ticks; 0 while
    /// unknown (a bus that has neither written nor read it yet). A process that takes the robot
    /// up after a restart starts from these, not from `present_ticks`: a servo under load sits
    /// short of its goal by its compliance, and commanding where it sags would drop the body.
    /// Absent from recordings made before it existed (read as all unknown).
    #[serde(default)]
    pub goal_ticks: [u16; JOINTS],
    /// Present load, signed, in the register's units (-1023..1023, positive = CCW).
    pub load: [i16; JOINTS],
    /// Present voltage, tenths of a volt.
    pub voltage_dv: [u8; JOINTS],
    /// Present temperature, degrees Celsius.
    pub temperature_c: [u8; JOINTS],
    /// Last status error bits, see [`servo_error`].
    pub error_bits: [u8; JOINTS],
    /// 1 when the servo answered recently.
    pub online: [u8; JOINTS],
    /// 1 when torque is enabled.
    pub torque_enabled: [u8; JOINTS],
    #[serde(skip)]
    pub _pad: [u8; 2],
}

impl ServoStates {
    /// Whether servo `i`'s goal is known and the servo holds it (torque on: a servo without
    /// torque holds nothing, whatever its register says).
    pub fn holds_goal(&self, i: usize) -> bool {
        self.goal_ticks[i] != 0 && self.torque_enabled[i] != 0
    }

    /// Where each servo holds itself: the goal it holds ([`Self::holds_goal`]), else where it
    /// is. What a process taking the robot up after a restart starts from (the gait's take-up,
    /// a resumed plant's speed limit): a loaded servo sits short of its goal by its compliance
    /// (about 18 ticks at half load on an AX-12A), and a limp one hangs where it is.
    pub fn held_ticks(&self) -> [u16; JOINTS] {
        core::array::from_fn(|i| {
            if self.holds_goal(i) {
                self.goal_ticks[i]
            } else {
                self.present_ticks[i]
            }
        })
    }
}

/// The simulated world's ground truth.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[repr(C)]
#[type_name("hexapod::BodyTruth")]
pub struct BodyTruth {
    /// Common header; `origin_ns` carried from the JointTargets last applied.
    pub header: Header,
    /// Simulated time since the plant started, seconds.
    pub sim_time_s: f64,
    /// Body origin in the world, metres.
    pub position_m: [f64; 3],
    /// Body orientation in the world, quaternion x, y, z, w.
    pub orientation_xyzw: [f64; 4],
    /// The same as roll, pitch, yaw (rad).
    pub rpy_rad: [f64; 3],
    /// The floor plane's roll, pitch, yaw (rad).
    pub floor_rpy_rad: [f64; 3],
    /// Foot positions in the world, metres.
    pub feet_world_m: [[f64; 3]; LEGS],
    /// 1 where the foot touches the floor.
    pub contact: [u8; LEGS],
    /// 1 once the body has fallen (tipped over or sat on the floor).
    pub fallen: u8,
    #[serde(skip)]
    pub _pad: [u8; 1],
}

/// Commands of [`SimControl::command`].
pub mod sim_command {
    /// Set the floor's roll and pitch at once (a step, thesis Figure 4.10).
    pub const FLOOR_STEP: u8 = 1;
    /// Move the floor's roll and pitch linearly to the target over `duration_s`.
    pub const FLOOR_RAMP: u8 = 2;
    /// Put the robot back at the origin, standing, on a level floor; every servo healthy again
    /// (heals every [`SERVO_FAULT`]).
    pub const RESET: u8 = 3;
    /// Break (or heal) the servo with Dynamixel ID [`SimControl::servo_id`] as
    /// [`SimControl::fault`] says ([`super::servo_fault`]), on both faces of the sim.
    pub const SERVO_FAULT: u8 = 4;
    /// Add a ground feature on the floor, or make it flat again ([`SimControl::terrain`],
    /// [`super::terrain_kind`]); a reset makes it flat too.
    pub const TERRAIN: u8 = 5;

    /// Every command with its name.
    pub const NAMES: [(u8, &str); 5] = [
        (FLOOR_STEP, "floor_step"),
        (FLOOR_RAMP, "floor_ramp"),
        (RESET, "reset"),
        (SERVO_FAULT, "servo_fault"),
        (TERRAIN, "terrain"),
    ];

    /// The name of simulator command `code` (`"unknown"` for a value not listed above).
    pub fn name(code: u8) -> &'static str {
        super::code_name(&NAMES, code)
    }
}

/// Faults of [`sim_command::SERVO_FAULT`] ([`SimControl::fault`]): what an AX-12A owner sees
/// fail most. A new fault replaces the servo's previous one; [`sim_command::RESET`] heals all.
pub mod servo_fault {
    /// Heal: the servo answers again, its temperature is normal and its injected error bits are
    /// clear. A servo whose torque an alarm shutdown cut gets it back as on an AX-12A: when a
    /// master writes torque enable 1 (the wire face; the servo-bus does), or at once from where
    /// it stands where the sim stands in for the bus too (the services face).
    pub const NONE: u8 = 0;
    /// The servo stops answering (a cable or ID fault): no status packet to anything addressed
    /// to it, writes never reach it, `ServoStates::online` 0 with its other readings frozen. It
    /// keeps holding the goal it had.
    pub const SILENT: u8 = 1;
    /// The servo cannot hold its load: the overload bit ([`super::servo_error::OVERLOAD`]) in its
    /// status and `ServoStates::error_bits`, and its torque off (the AX-12A's default alarm
    /// shutdown), so the joint goes limp under the body's weight.
    pub const OVERLOAD: u8 = 2;
    /// The servo is past its temperature limit (70 degrees C by default): it reports a hot
    /// temperature, the overheating bit ([`super::servo_error::OVERHEAT`]), and turns its torque
    /// off (alarm shutdown).
    pub const OVERHEAT: u8 = 3;

    /// Every fault with its name.
    pub const NAMES: [(u8, &str); 4] = [
        (NONE, "none"),
        (SILENT, "silent"),
        (OVERLOAD, "overload"),
        (OVERHEAT, "overheat"),
    ];

    /// The name of servo fault `code` (`"unknown"` for a value not listed above).
    pub fn name(code: u8) -> &'static str {
        super::code_name(&NAMES, code)
    }
}

/// A request to the simulator: floor tilt, resets, servo faults.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[repr(C)]
#[type_name("hexapod::SimControl")]
pub struct SimControl {
    /// Common header.
    pub header: Header,
    /// Target floor roll, pitch, yaw (rad).
    pub floor_rpy_rad: [f64; 3],
    /// Ramp duration for [`sim_command::FLOOR_RAMP`], seconds.
    pub duration_s: f64,
    /// See [`sim_command`].
    pub command: u8,
    /// For [`sim_command::SERVO_FAULT`]: the Dynamixel ID of the servo (from the robot
    /// description: 1..=18 on the PhantomX), not its array index. Absent from recordings made
    /// before it existed (read as 0).
    #[serde(default)]
    pub servo_id: u8,
    /// For [`sim_command::SERVO_FAULT`]: see [`servo_fault`]. Absent from recordings made
    /// before it existed (read as 0).
    #[serde(default)]
    pub fault: u8,
    /// For [`sim_command::TERRAIN`]: see [`terrain_kind`]. The `terrain_*` fields are absent
    /// from recordings made before they existed (read as 0).
    #[serde(default)]
    pub terrain: u8,
    /// For [`terrain_kind::BUMPS`]: which bumps.
    #[serde(default)]
    pub terrain_seed: u32,
    /// For [`sim_command::TERRAIN`]: a point of the line the feature starts at, in the floor's
    /// frame (x, y; the world's at a level floor), metres.
    #[serde(default)]
    pub terrain_at_m: [f64; 2],
    /// ... the direction it rises towards (into the bumps), rad from floor x.
    #[serde(default)]
    pub terrain_heading_rad: f64,
    /// ... its height (step, ramp rise; bumps' amplitude), metres; negative is down.
    #[serde(default)]
    pub terrain_height_m: f64,
    /// ... its length (ramp; bumps' cell), metres.
    #[serde(default)]
    pub terrain_length_m: f64,
}

/// The ground features of [`sim_command::TERRAIN`] ([`SimControl::terrain`]).
pub mod terrain_kind {
    /// Flat again: every feature removed (the floor's tilt stays).
    pub const FLAT: u8 = 0;
    /// A step of `terrain_height_m` beyond the line.
    pub const STEP: u8 = 1;
    /// A ramp rising by `terrain_height_m` over `terrain_length_m` beyond the line.
    pub const RAMP: u8 = 2;
    /// Random bumps of amplitude `terrain_height_m` on `terrain_length_m` cells beyond the line.
    pub const BUMPS: u8 = 3;

    /// Every kind with its name.
    pub const NAMES: [(u8, &str); 4] = [
        (FLAT, "flat"),
        (STEP, "step"),
        (RAMP, "ramp"),
        (BUMPS, "bumps"),
    ];

    /// The name of terrain kind `code` (`"unknown"` for a value not listed above).
    pub fn name(code: u8) -> &'static str {
        super::code_name(&NAMES, code)
    }
}

/// Phases of a simulated-time tick ([`SimClock::phase`], [`ClockAck::phase`]); see
/// [`crate::clock`].
pub mod clock_phase {
    /// Before the first tick: who is there? Every follower answers with the phases it acks.
    pub const HELLO: u8 = 0;
    /// The tick's inputs: the remote plays up to the tick's time, the imu fuses the readings of
    /// the last step, the recorder drains.
    pub const INPUT: u8 = 1;
    /// The control tick: the gait ticks at the tick's time (and the ik answers its targets).
    pub const CONTROL: u8 = 2;
    /// The bus cycle (a set with the servo-bus on the plant's wire face): the servo-bus writes
    /// the tick's joint targets to the servos and reads their states back.
    pub const BUS: u8 = 3;

    /// The bit of `phase` in [`super::ClockAck::phases`].
    pub const fn bit(phase: u8) -> u8 {
        1 << phase
    }
}

/// The simulated clock of a process set in sim time (`hexapod/sim/clock`, published by the
/// sim-plant, which steps the world once every follower has answered the phase; [`crate::clock`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[repr(C)]
#[type_name("hexapod::SimClock")]
pub struct SimClock {
    /// Common header (stamped with the simulated time).
    pub header: Header,
    /// The simulated time of the tick, CLOCK_MONOTONIC-like nanoseconds.
    pub now_ns: u64,
    /// The tick's number, 0 first.
    pub tick: u64,
    /// The control period, nanoseconds.
    pub period_ns: u64,
    /// See [`clock_phase`].
    pub phase: u8,
    #[serde(skip)]
    pub _pad: [u8; 7],
}

/// A follower's answer to a [`SimClock`] phase (`hexapod/sim/ack/<process>`).
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[repr(C)]
#[type_name("hexapod::ClockAck")]
pub struct ClockAck {
    /// Common header.
    pub header: Header,
    /// The tick answered.
    pub tick: u64,
    /// What the phase published that the plant must wait for: for the gait's
    /// [`clock_phase::CONTROL`], the sequence number of its foot targets (0: none published), so
    /// the plant waits for the ik's joint targets of that number.
    pub seq: u64,
    /// The phase answered ([`clock_phase`]).
    pub phase: u8,
    /// For [`clock_phase::HELLO`]: the phases this follower answers ([`clock_phase::bit`]).
    pub phases: u8,
    #[serde(skip)]
    pub _pad: [u8; 6],
}

/// Length of the fixed text fields of [`Diagnostics`].
pub const DIAG_TEXT: usize = 32;

/// Once a second, every process reports how its loop runs.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[repr(C)]
#[type_name("hexapod::Diagnostics")]
pub struct Diagnostics {
    /// Common header.
    pub header: Header,
    /// Messages received since start.
    pub msgs_in: u64,
    /// Messages published since start (not counting Diagnostics).
    pub msgs_out: u64,
    /// Messages missed since start (gaps in the publishers' sequence numbers).
    pub msgs_dropped: u64,
    /// Faults reported since start.
    pub faults: u64,
    /// Median time between loop wake-ups over the last second, microseconds.
    pub period_median_us: f32,
    /// Longest time between loop wake-ups over the last second, microseconds.
    pub period_max_us: f32,
    /// Median time spent handling a wake-up over the last second, microseconds.
    pub exec_median_us: f32,
    /// Longest time spent handling a wake-up over the last second, microseconds.
    pub exec_max_us: f32,
    /// Wake-ups handled in the last second.
    pub wakeups: u32,
    #[serde(skip)]
    pub _pad: [u8; 4],
    /// The process's name, NUL padded.
    #[serde(with = "fixed_text")]
    pub process: [u8; DIAG_TEXT],
    /// The latest fault's text, NUL padded (empty when none).
    #[serde(with = "fixed_text")]
    pub last_fault: [u8; DIAG_TEXT],
}

/// Kinds of [`LaunchEvent::kind`]: what happened to a process of the set, as the launcher saw it.
pub mod launch_event {
    /// The launcher started it (`pid`; `restarts` is how many restarts came before).
    pub const STARTED: u8 = 1;
    /// Its readiness condition holds (a publisher on its service, its file, its delay).
    pub const READY: u8 = 2;
    /// Its readiness condition did not hold within its timeout; the launcher went on.
    pub const NOT_READY: u8 = 3;
    /// It exited by itself with `exit_code`.
    pub const EXITED: u8 = 4;
    /// A signal it was not sent by the launcher's stop ended it (`signal`).
    pub const KILLED: u8 = 5;
    /// It is started again after `backoff_s`; `restarts` is this restart's number (1 = first).
    pub const RESTART_SCHEDULED: u8 = 6;
    /// It failed and no restart is left (or it cannot be started at all): the launcher gave up
    /// on it. `exit_code` / `signal` say how it last ended, `restarts` how many were used.
    pub const GAVE_UP: u8 = 7;
    /// It ended after the launcher's stop signal (or SIGKILL): the set is stopping.
    pub const STOPPED: u8 = 8;

    /// Every kind with its name.
    pub const NAMES: [(u8, &str); 8] = [
        (STARTED, "started"),
        (READY, "ready"),
        (NOT_READY, "not_ready"),
        (EXITED, "exited"),
        (KILLED, "killed"),
        (RESTART_SCHEDULED, "restart_scheduled"),
        (GAVE_UP, "gave_up"),
        (STOPPED, "stopped"),
    ];

    /// The name of launch event kind `code` (`"unknown"` for a value not listed above).
    pub fn name(code: u8) -> &'static str {
        super::code_name(&NAMES, code)
    }
}

/// One happening of the launcher's process set (`hexapod-launch` publishes it on
/// `hexapod/launch/events`), so a recording tells its own story: who started, crashed, was
/// restarted and when. Text fields are NUL padded like [`Diagnostics`]'s.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[repr(C)]
#[type_name("hexapod::LaunchEvent")]
pub struct LaunchEvent {
    /// Common header; `stamp_ns` is when the launcher saw it happen (CLOCK_MONOTONIC).
    pub header: Header,
    /// [`launch_event::RESTART_SCHEDULED`]: the delay before the restart, seconds (else 0).
    pub backoff_s: f64,
    /// The process's pid (0 when it has none: a restart scheduled, a start that failed).
    pub pid: i32,
    /// How it ended, when `signal` is 0 ([`launch_event::EXITED`], `GAVE_UP`, `STOPPED`).
    pub exit_code: i32,
    /// The signal that ended it, 0 when it exited with `exit_code` (or has not ended).
    pub signal: i32,
    /// Restarts so far; for [`launch_event::RESTART_SCHEDULED`] the number of this restart.
    pub restarts: u32,
    /// The restarts its policy allows over the run.
    pub max_restarts: u32,
    /// See [`launch_event`].
    pub kind: u8,
    #[serde(skip)]
    pub _pad: [u8; 3],
    /// The process's name in the launch file, NUL padded.
    #[serde(with = "fixed_text")]
    pub process: [u8; DIAG_TEXT],
}

crate::for_each_message!(impl_message);

/// Copies `text` into a fixed NUL-padded field, cutting it at a character boundary if too long.
pub fn write_fixed_text(field: &mut [u8; DIAG_TEXT], text: &str) {
    *field = [0; DIAG_TEXT];
    let mut end = text.len().min(DIAG_TEXT);
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    field[..end].copy_from_slice(&text.as_bytes()[..end]);
}

/// Reads a fixed NUL-padded field back as text (invalid UTF-8 is replaced).
pub fn read_fixed_text(field: &[u8; DIAG_TEXT]) -> String {
    let end = field.iter().position(|b| *b == 0).unwrap_or(DIAG_TEXT);
    String::from_utf8_lossy(&field[..end]).into_owned()
}

/// Serde for fixed text fields: a JSON string rather than 32 numbers, so logs stay readable.
mod fixed_text {
    use super::{DIAG_TEXT, read_fixed_text, write_fixed_text};
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &[u8; DIAG_TEXT], s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&read_fixed_text(v))
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<[u8; DIAG_TEXT], D::Error> {
        let text = String::deserialize(d)?;
        let mut field = [0; DIAG_TEXT];
        write_fixed_text(&mut field, &text);
        Ok(field)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::mem::{align_of, size_of};

    /// The layouts are a contract between separately built processes and outside readers:
    /// these numbers change only on purpose, together with every reader.
    #[test]
    fn layouts_are_pinned() {
        assert_eq!((size_of::<Header>(), align_of::<Header>()), (24, 8));
        assert_eq!(
            (size_of::<RemoteFrame>(), align_of::<RemoteFrame>()),
            (48, 8)
        );
        assert_eq!(
            (size_of::<MotionCommand>(), align_of::<MotionCommand>()),
            (128, 8)
        );
        assert_eq!((size_of::<ImuSample>(), align_of::<ImuSample>()), (168, 8));
        assert_eq!((size_of::<ImuRaw>(), align_of::<ImuRaw>()), (112, 8));
        assert_eq!(
            (size_of::<FootTargets>(), align_of::<FootTargets>()),
            (272, 8)
        );
        assert_eq!(
            (size_of::<JointTargets>(), align_of::<JointTargets>()),
            (248, 8)
        );
        assert_eq!(
            (size_of::<ServoStates>(), align_of::<ServoStates>()),
            (224, 8)
        );
        assert_eq!((size_of::<BodyTruth>(), align_of::<BodyTruth>()), (288, 8));
        assert_eq!(
            (size_of::<SimControl>(), align_of::<SimControl>()),
            (104, 8)
        );
        assert_eq!(
            (size_of::<Diagnostics>(), align_of::<Diagnostics>()),
            (144, 8)
        );
        assert_eq!(
            (size_of::<LaunchEvent>(), align_of::<LaunchEvent>()),
            (88, 8)
        );
        assert_eq!((size_of::<Odometry>(), align_of::<Odometry>()), (152, 8));
        assert_eq!((size_of::<SimClock>(), align_of::<SimClock>()), (56, 8));
        assert_eq!((size_of::<ClockAck>(), align_of::<ClockAck>()), (48, 8));
    }

    /// No implicit padding: the declared fields add up to the size, so the byte image is defined.
    #[test]
    fn no_hidden_padding() {
        assert_eq!(size_of::<RemoteFrame>(), 24 + 3 * 4 + 4 + 3 + 5);
        assert_eq!(size_of::<MotionCommand>(), 24 + 16 + 8 + 8 + 64 + 4 + 4);
        assert_eq!(size_of::<ImuSample>(), 24 + 72 + 32 + 24 + 8 + 1 + 7);
        assert_eq!(size_of::<ImuRaw>(), 24 + 72 + 8 + 1 + 7);
        // command, servo_id, fault, terrain, terrain_seed, then the terrain's five numbers
        assert_eq!(
            size_of::<SimControl>(),
            24 + 24 + 8 + 1 + 1 + 1 + 1 + 4 + 5 * 8
        );
        assert_eq!(size_of::<SimClock>(), 24 + 3 * 8 + 1 + 7);
        assert_eq!(size_of::<ClockAck>(), 24 + 2 * 8 + 1 + 1 + 6);
        assert_eq!(size_of::<Diagnostics>(), 24 + 32 + 16 + 4 + 4 + 32 + 32);
        assert_eq!(
            size_of::<LaunchEvent>(),
            24 + 8 + 3 * 4 + 2 * 4 + 1 + 3 + 32
        );
        assert_eq!(
            size_of::<FootTargets>(),
            24 + 18 * 8 + 16 + 8 + 8 + 16 + 40 + 6 + 3 + 2 + 5
        );
        assert_eq!(size_of::<JointTargets>(), 24 + 18 * 8 + 36 + 36 + 6 + 2);
        // twelve f64s (three pairs among them), three stamps, four u8s, padding
        assert_eq!(size_of::<Odometry>(), 24 + 12 * 8 + 3 * 8 + 4 + 4);
        assert_eq!(size_of::<ServoStates>(), 24 + 36 + 36 + 36 + 18 * 5 + 2);
        assert_eq!(
            size_of::<BodyTruth>(),
            24 + 8 + 24 + 32 + 24 + 24 + 144 + 6 + 1 + 1
        );
    }

    // The explicit type names are checked against the table of the messages (catalog.rs).

    #[test]
    fn body_truth_json_has_the_public_field_names() {
        let v = serde_json::to_value(BodyTruth::default()).expect("serialise");
        for key in [
            "position_m",
            "orientation_xyzw",
            "rpy_rad",
            "floor_rpy_rad",
            "feet_world_m",
            "contact",
            "fallen",
        ] {
            assert!(v.get(key).is_some(), "BodyTruth JSON lacks {key}: {v}");
        }
        assert!(v.get("_pad").is_none());
    }

    #[test]
    fn diagnostics_text_round_trips_and_cuts_at_char_boundary() {
        let mut d = Diagnostics::default();
        write_fixed_text(&mut d.process, "gait");
        let json = serde_json::to_string(&d).expect("serialise");
        assert!(json.contains("\"process\":\"gait\""), "{json}");
        let back: Diagnostics = serde_json::from_str(&json).expect("parse");
        assert_eq!(back.process, d.process);
        let long = "é".repeat(40);
        write_fixed_text(&mut d.last_fault, &long);
        assert_eq!(read_fixed_text(&d.last_fault), "é".repeat(16));
    }

    #[test]
    fn sim_control_reads_recordings_without_the_servo_fault_fields() {
        let c = SimControl {
            command: sim_command::SERVO_FAULT,
            servo_id: 7,
            fault: servo_fault::OVERHEAT,
            ..SimControl::default()
        };
        let json = serde_json::to_string(&c).expect("serialise");
        assert!(
            json.contains("\"servo_id\":7") && json.contains("\"fault\":3"),
            "{json}"
        );
        assert!(!json.contains("_pad"), "{json}");
        assert_eq!(serde_json::from_str::<SimControl>(&json).expect("parse"), c);
        // as a recording made before the fields existed has it
        let old = r#"{"header":{"seq":1,"stamp_ns":2,"origin_ns":0},"floor_rpy_rad":[0.1,0.0,0.0],"duration_s":0.0,"command":1}"#;
        let back: SimControl = serde_json::from_str(old).expect("old recording");
        assert_eq!((back.command, back.servo_id, back.fault), (1, 0, 0));
        assert_eq!(back.floor_rpy_rad[0], 0.1);
    }

    #[test]
    fn launch_event_json_names_the_process_as_text() {
        let mut e = LaunchEvent {
            kind: launch_event::KILLED,
            pid: 4242,
            signal: 9,
            restarts: 1,
            max_restarts: 3,
            ..LaunchEvent::default()
        };
        write_fixed_text(&mut e.process, "plant");
        let json = serde_json::to_string(&e).expect("serialise");
        assert!(json.contains("\"process\":\"plant\""), "{json}");
        assert!(!json.contains("_pad"), "{json}");
        let back: LaunchEvent = serde_json::from_str(&json).expect("parse");
        assert_eq!(back, e);
    }

    #[test]
    fn stops_carry_no_motion_and_keep_the_mode() {
        let stop = MotionCommand::stop();
        assert!(stop.is_stop());
        assert_eq!(
            (stop.velocity_m_s, stop.yaw_rate_rad_s, stop.mode),
            ([0.0; 2], 0.0, 0)
        );
        let walk = MotionCommand {
            header: Header {
                seq: 7,
                stamp_ns: 1,
                origin_ns: 2,
            },
            velocity_m_s: [0.1, -0.05],
            yaw_rate_rad_s: 0.4,
            height_rate_m_s: 0.01,
            mode: GaitMode::BalanceWalk as u8,
            flags: motion_flags::SIT,
            ..MotionCommand::default()
        };
        assert!(!walk.is_stop());
        let s = walk.to_stop();
        assert!(s.is_stop());
        assert_eq!(
            (s.velocity_m_s, s.yaw_rate_rad_s, s.height_rate_m_s),
            ([0.0; 2], 0.0, 0.0)
        );
        assert_eq!((s.mode, s.header), (walk.mode, walk.header));
        assert_eq!(s.flags & motion_flags::SIT, 0, "a stop is not a sit");
    }

    /// Every code-to-name table: each constant has its own name, unknown codes say so, and the
    /// bit tables name exactly the bits that are set.
    #[test]
    fn code_tables_name_every_code_once() {
        fn distinct(table: &[(u8, &str)]) {
            for (i, (c, n)) in table.iter().enumerate() {
                for (c2, n2) in &table[i + 1..] {
                    assert!(c != c2 && n != n2, "{table:?}");
                }
            }
        }
        for t in [
            &leg_status::NAMES[..],
            &imu_status::NAMES,
            &link::NAMES,
            &phase::NAMES,
            &sim_command::NAMES,
            &servo_fault::NAMES,
            &servo_error::NAMES,
            &feet_flags::NAMES,
            &motion_flags::NAMES,
            &launch_event::NAMES,
        ] {
            distinct(t);
        }
        assert_eq!(leg_status::name(leg_status::KEPT_LAST), "kept_last");
        assert_eq!(leg_status::name(leg_status::CLAMPED), "clamped");
        assert_eq!(leg_status::name(9), "unknown");
        assert_eq!(imu_status::name(imu_status::FAULT), "fault");
        assert_eq!(imu_status::name(imu_status::CALIBRATING), "calibrating");
        assert_eq!(link::name(link::LOST), "lost");
        assert_eq!(link::name(link::WAITING), "waiting");
        assert_eq!(phase::name(phase::SWING), "swing");
        assert_eq!(sim_command::name(sim_command::FLOOR_RAMP), "floor_ramp");
        assert_eq!(sim_command::name(0), "unknown");
        assert_eq!(sim_command::name(sim_command::SERVO_FAULT), "servo_fault");
        assert_eq!(servo_fault::name(servo_fault::NONE), "none");
        assert_eq!(servo_fault::name(servo_fault::OVERHEAT), "overheat");
        assert_eq!(servo_fault::name(9), "unknown");
        assert_eq!(launch_event::name(launch_event::GAVE_UP), "gave_up");
        assert_eq!(
            launch_event::name(launch_event::RESTART_SCHEDULED),
            "restart_scheduled"
        );
        assert_eq!(launch_event::name(0), "unknown");
        for (bit, _) in servo_error::NAMES {
            assert_eq!(bit.count_ones(), 1);
        }
        let bits = servo_error::OVERLOAD | servo_error::OVERHEAT | 0x80;
        assert_eq!(
            servo_error::names(bits).collect::<Vec<_>>(),
            ["overheating", "overload"]
        );
        assert_eq!(servo_error::describe(bits), "overheating, overload");
        assert_eq!(servo_error::describe(0), "no error");
        assert_eq!(servo_error::describe(servo_error::VOLTAGE), "input voltage");
        assert_eq!(
            feet_flags::names(feet_flags::HALTED | feet_flags::STOPPED).collect::<Vec<_>>(),
            ["halted", "stopped"]
        );
        assert_eq!(feet_flags::names(0).count(), 0);
        assert_eq!(
            motion_flags::names(motion_flags::SIT).collect::<Vec<_>>(),
            ["sit"]
        );
    }

    #[test]
    fn gait_mode_names_round_trip() {
        for m in GaitMode::ALL {
            assert_eq!(GaitMode::from_name(m.name()), Some(m));
            assert_eq!(GaitMode::wire_name(m as u8), m.name());
        }
        assert_eq!(GaitMode::BalanceWalk.name(), "balance-walk");
        assert_eq!(GaitMode::FurthestBehind.name(), "furthest-behind");
        assert_eq!(GaitMode::wire_name(0), "keep");
        assert_eq!(GaitMode::wire_name(4), "unknown");
        assert_eq!(GaitMode::from_name("walk"), None);
    }

    #[test]
    fn gait_modes_round_trip_and_reject_unknown() {
        for m in GaitMode::ALL {
            assert_eq!(GaitMode::from_u8(m as u8), Some(m));
        }
        assert_eq!(GaitMode::from_u8(0), None);
        assert_eq!(GaitMode::from_u8(4), None);
    }
}
