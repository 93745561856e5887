//! The plant's world as plain data, so that a sim-plant killed and restarted resumes the world it
//! had instead of a fresh one (issue 14).
//!
//! A [`Snapshot`] holds every piece of the plant's dynamic state: simulated time, samples and the
//! unrun remainder; each servo's registers, horn, controller, strain timer and queued goals; the
//! loads on the joints; the body's pose, pins, feet, motion and fall latch; the floor and its ramp;
//! the IMU model's biases, filters and motion history; the last and the unread raw readings; the
//! origin stamp being carried; each servo's injected fault ([`crate::fault`]: a servo broken
//! before a restart is broken after it), with the reading a silent one is frozen at. What follows from the robot description and the configuration (the
//! kinematics, the servo parameters, the stance, the hull, the sensor's mount) is not in it: it is
//! rebuilt from them, and the snapshot names them by fingerprint so that a snapshot of another
//! robot or another configuration is refused ([`SnapshotError::OtherRobot`],
//! [`SnapshotError::OtherConfig`]) rather than half applied.
//!
//! The format is ours, not nalgebra's: arrays of `f64` (quaternions as `[x, y, z, w]`), JSON with a
//! [`VERSION`]. Floats survive the round trip bit for bit (serde_json's `float_roundtrip`), so a
//! resumed plant with the noise off continues exactly as the original would have. The IMU's noise
//! RNG is reseeded from the seed and the sample count (see `ImuModel::restore`): with noise on,
//! the resumed noise is another repeatable draw, everything else identical.
//!
//! The injected faults came after version 1 and did not need a new one: `servo_faults` is read as
//! all healthy from a snapshot without it (the only world such a snapshot can hold).
//!
//! [`SnapshotFile`] keeps one on disk: written atomically (a temporary file in the same folder,
//! then a rename, so a reader or a restart sees the old snapshot or the new one, never half of
//! one), read as `Ok(None)` when missing and a typed error when malformed.

use std::io::Write;
use std::path::{Path, PathBuf};

use nalgebra::{Quaternion, UnitQuaternion};
use serde::{Deserialize, Serialize};

use hexapod_types::{JOINTS, LEGS};

use crate::IMU_READINGS_KEPT;
use crate::body::HULL;
use crate::fault::{Fault, ServoFault};
use crate::servo::PENDING;

/// The snapshot format's version; a snapshot of another version is refused.
pub const VERSION: u32 = 1;

/// What `format` says in every snapshot (a file that is JSON but not ours is refused by it).
pub const FORMAT: &str = "hexapod-sim-plant snapshot";

/// Why a snapshot was not taken up (or not written).
#[derive(Debug, thiserror::Error)]
pub enum SnapshotError {
    /// Not JSON, cut short, or a field missing or of the wrong type.
    #[error("not a readable sim-plant snapshot: {0}")]
    Malformed(#[source] serde_json::Error),
    /// Could not be put into JSON (not expected of plain numbers; kept typed rather than hidden).
    #[error("encoding the snapshot: {0}")]
    Encode(#[source] serde_json::Error),
    /// JSON, but not a sim-plant snapshot.
    #[error("not a sim-plant snapshot (format `{0}`)")]
    NotASnapshot(String),
    /// Another version of the format.
    #[error("snapshot format version {found}, this sim-plant reads version {expected}")]
    Version {
        /// The snapshot's version.
        found: u32,
        /// The version this build reads.
        expected: u32,
    },
    /// Taken of another robot description.
    #[error(
        "snapshot of another robot description (fingerprint {found}, this one's is {expected})"
    )]
    OtherRobot {
        /// The snapshot's robot fingerprint.
        found: String,
        /// This plant's.
        expected: String,
    },
    /// Taken with another plant configuration (seed, noise, floor at start, model tuning).
    #[error(
        "snapshot of another plant configuration (fingerprint {found}, this one's is {expected})"
    )]
    OtherConfig {
        /// The snapshot's configuration fingerprint.
        found: String,
        /// This plant's.
        expected: String,
    },
    /// A value no plant could have (not finite, out of range, too many queued items).
    #[error("snapshot value out of range: {0}")]
    Invalid(String),
    /// The file could not be read.
    #[error("reading {path}: {source}")]
    Read {
        /// The snapshot file.
        path: PathBuf,
        /// What the system said.
        #[source]
        source: std::io::Error,
    },
    /// The file could not be written.
    #[error("writing {path}: {source}")]
    Write {
        /// The file being written (the temporary one or the snapshot).
        path: PathBuf,
        /// What the system said.
        #[source]
        source: std::io::Error,
    },
}

/// The plant's whole dynamic state; see the module documentation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Snapshot {
    /// Always [`FORMAT`].
    pub format: String,
    /// Always [`VERSION`] when written by this build.
    pub version: u32,
    /// Fingerprint of the robot description (FNV-1a 64 of its full text form).
    pub robot_fingerprint: String,
    /// Fingerprint of the plant configuration in force (after its defaults were applied).
    pub config_fingerprint: String,
    /// Simulated time, seconds.
    pub sim_time_s: f64,
    /// Model samples run.
    pub samples: u64,
    /// Time asked for but not yet run (less than a sample), seconds.
    pub pending_s: f64,
    /// The origin stamp of the last applied joint targets.
    pub origin_ns: u64,
    /// The 18 servos, `leg * 3 + joint`.
    pub servos: [ServoSnapshot; JOINTS],
    /// The body's load on each joint, N m.
    pub external_torque_nm: [f64; JOINTS],
    /// The body on the floor.
    pub body: BodySnapshot,
    /// The floor's attitude and ramp.
    pub floor: FloorSnapshot,
    /// The ground on the floor (absent from snapshots of a build before it: flat).
    #[serde(default)]
    pub terrain: crate::terrain::Terrain,
    /// The IMU model.
    pub imu: ImuSnapshot,
    /// The latest raw reading.
    pub imu_last: ImuReadSnapshot,
    /// Readings taken but not yet taken away by the reader, oldest first.
    pub imu_unread: Vec<ImuReadSnapshot>,
    /// The servos' injected faults, `leg * 3 + joint` (all healthy when absent).
    #[serde(default)]
    pub servo_faults: [ServoFault; JOINTS],
}

/// One servo's whole state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ServoSnapshot {
    /// Goal position register, ticks.
    pub goal_tick: u16,
    /// Moving speed register.
    pub moving_speed: u16,
    /// Torque limit register.
    pub torque_limit: u16,
    /// Torque enable register.
    pub torque_enabled: bool,
    /// Horn position, ticks, continuous.
    pub position_ticks: f64,
    /// Horn speed, deg/s.
    pub speed_deg_s: f64,
    /// The PID's integrator.
    pub integral: f64,
    /// The PID's filtered derivative.
    pub derivative: f64,
    /// The previous sample's position error, ticks.
    pub last_error_ticks: f64,
    /// How long it has strained without moving, seconds.
    pub strained_s: f64,
    /// The motor's torque, N m.
    pub motor_torque_nm: f64,
    /// Latched error bits.
    pub error_bits: u8,
    /// Goals waiting out the speed-limit delay: tick and seconds left, oldest first.
    pub pending_goals: Vec<(u16, f64)>,
}

/// How the body moves.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum MotionSnapshot {
    /// Supported.
    Resting,
    /// Tipping about `axis` (unit, world) through `pivot_m` at `rate_rad_s`.
    Tipping {
        /// A point of the axis, world, metres.
        pivot_m: [f64; 3],
        /// The axis, a unit vector.
        axis: [f64; 3],
        /// Rate, rad/s.
        rate_rad_s: f64,
    },
    /// Dropping at `speed_m_s`.
    Dropping {
        /// Speed, m/s downwards.
        speed_m_s: f64,
    },
}

/// The body's state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BodySnapshot {
    /// World from body rotation, `[x, y, z, w]`.
    pub rotation_xyzw: [f64; 4],
    /// Body origin in the world, metres.
    pub position_m: [f64; 3],
    /// Stance feet's pins, floor frame, metres (`None`: in swing).
    pub feet_pins_m: [Option<[f64; 3]>; LEGS],
    /// Hull points resting on the floor, floor frame, metres.
    pub hull_pins_m: [Option<[f64; 3]>; HULL],
    /// Feet in the world, metres.
    pub feet_world_m: [[f64; 3]; LEGS],
    /// Resting, tipping or dropping.
    pub motion: MotionSnapshot,
    /// The fall latch.
    pub fallen: bool,
}

/// The floor's state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FloorSnapshot {
    /// Roll, pitch, yaw now, radians.
    pub rpy_rad: [f64; 3],
    /// A ramp in progress.
    pub ramp: Option<RampSnapshot>,
}

/// A floor ramp in progress.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RampSnapshot {
    /// Where it started, radians.
    pub from_rpy_rad: [f64; 3],
    /// Where it goes, radians.
    pub to_rpy_rad: [f64; 3],
    /// How long it takes, seconds.
    pub duration_s: f64,
    /// How long it has run, seconds.
    pub elapsed_s: f64,
}

/// The IMU model's state (without its RNG, see the module documentation).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ImuSnapshot {
    /// Accelerometer turn-on bias, m/s^2.
    pub accel_bias_m_s2: [f64; 3],
    /// Gyroscope turn-on bias, rad/s.
    pub gyro_bias_rad_s: [f64; 3],
    /// Magnetometer hard-iron bias, microtesla.
    pub mag_bias_ut: [f64; 3],
    /// Time since the sensor started (the drift's warm-up), seconds.
    pub elapsed_s: f64,
    /// The body's last two positions, newest first, metres.
    pub last_positions_m: [[f64; 3]; 2],
    /// The body's last rotation, `[x, y, z, w]`.
    pub last_rotation_xyzw: [f64; 4],
    /// Readings taken.
    pub samples: u64,
    /// The low-pass filter's accelerometer state, m/s^2.
    pub accel_filtered_m_s2: [f64; 3],
    /// The low-pass filter's gyroscope state, rad/s.
    pub gyro_filtered_rad_s: [f64; 3],
}

/// One raw reading and its simulated time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ImuReadSnapshot {
    /// Simulated time of the read, seconds.
    pub sim_time_s: f64,
    /// Specific force, m/s^2.
    pub accel_m_s2: [f64; 3],
    /// Angular rate, rad/s.
    pub gyro_rad_s: [f64; 3],
    /// Magnetic field, microtesla.
    pub mag_ut: [f64; 3],
    /// Die temperature, degrees Celsius.
    pub temperature_c: f64,
    /// 1 when the magnetometer's value is new.
    pub mag_fresh: u8,
}

/// Only the fields read before the rest, so a wrong version or another format is named as such
/// rather than as a missing field.
#[derive(Deserialize)]
struct Head {
    format: String,
    version: u32,
}

impl Snapshot {
    /// The snapshot as JSON (compact: it is written every publish period).
    pub fn to_json(&self) -> Result<Vec<u8>, SnapshotError> {
        serde_json::to_vec(self).map_err(SnapshotError::Encode)
    }

    /// A snapshot from JSON: its format and version checked first, then every field.
    pub fn from_json(bytes: &[u8]) -> Result<Self, SnapshotError> {
        let head: Head = serde_json::from_slice(bytes).map_err(SnapshotError::Malformed)?;
        if head.format != FORMAT {
            return Err(SnapshotError::NotASnapshot(head.format));
        }
        if head.version != VERSION {
            return Err(SnapshotError::Version {
                found: head.version,
                expected: VERSION,
            });
        }
        serde_json::from_slice(bytes).map_err(SnapshotError::Malformed)
    }

    /// Refuses values no plant could have had: not finite, quaternions and axes not of unit
    /// length, ticks and registers out of range, more queued goals or unread readings than a
    /// plant keeps, a ramp without a positive duration. `max_tick` is the servos' last tick.
    pub(crate) fn check(&self, max_tick: u16) -> Result<(), SnapshotError> {
        let bad = |what: &str| Err(SnapshotError::Invalid(what.to_string()));
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        let unit = |v: &[f64]| {
            finite(v) && (v.iter().map(|x| x * x).sum::<f64>().sqrt() - 1.0).abs() < 1e-6
        };
        if !(self.sim_time_s.is_finite() && self.sim_time_s >= 0.0) {
            return bad("sim_time_s");
        }
        if !(self.pending_s.is_finite() && (0.0..=crate::MAX_STEP_S).contains(&self.pending_s)) {
            return bad("pending_s");
        }
        for (i, s) in self.servos.iter().enumerate() {
            let floats = [
                s.position_ticks,
                s.speed_deg_s,
                s.integral,
                s.derivative,
                s.last_error_ticks,
                s.strained_s,
                s.motor_torque_nm,
            ];
            if !finite(&floats) || s.pending_goals.iter().any(|g| !g.1.is_finite()) {
                return bad(&format!("servo {i}: a value is not finite"));
            }
            if s.goal_tick > max_tick
                || s.moving_speed > 1023
                || s.torque_limit > 1023
                || s.pending_goals.iter().any(|g| g.0 > max_tick)
            {
                return bad(&format!("servo {i}: a register is out of range"));
            }
            if !(0.0..=f64::from(max_tick)).contains(&s.position_ticks) {
                return bad(&format!("servo {i}: position_ticks"));
            }
            if s.pending_goals.len() > PENDING {
                return bad(&format!(
                    "servo {i}: {} queued goals (at most {PENDING})",
                    s.pending_goals.len()
                ));
            }
        }
        for (i, f) in self.servo_faults.iter().enumerate() {
            match (f.fault, f.frozen) {
                (Fault::Silent, Some(r)) => {
                    if r.present_tick > max_tick || r.goal_tick > max_tick || r.torque_enabled > 1 {
                        return bad(&format!("servo {i}: its frozen reading is out of range"));
                    }
                }
                (Fault::Silent, None) => {
                    return bad(&format!("servo {i}: silent without a frozen reading"));
                }
                (_, Some(_)) => {
                    return bad(&format!("servo {i}: a frozen reading but not silent"));
                }
                (_, None) => {}
            }
        }
        if !finite(&self.external_torque_nm) {
            return bad("external_torque_nm");
        }
        let b = &self.body;
        let pins_finite = b
            .feet_pins_m
            .iter()
            .chain(b.hull_pins_m.iter())
            .flatten()
            .all(|p| finite(p));
        if !(unit(&b.rotation_xyzw)
            && finite(&b.position_m)
            && pins_finite
            && b.feet_world_m.iter().all(|p| finite(p)))
        {
            return bad("body pose, pins or feet");
        }
        match b.motion {
            MotionSnapshot::Resting => {}
            MotionSnapshot::Tipping {
                pivot_m,
                axis,
                rate_rad_s,
            } => {
                if !(finite(&pivot_m) && unit(&axis) && rate_rad_s.is_finite()) {
                    return bad("body tipping motion");
                }
            }
            MotionSnapshot::Dropping { speed_m_s } => {
                if !speed_m_s.is_finite() {
                    return bad("body dropping speed");
                }
            }
        }
        let quarter = core::f64::consts::FRAC_PI_2;
        let tilt_ok = |v: &[f64; 3]| finite(v) && v.iter().all(|x| x.abs() <= quarter);
        let f = &self.floor;
        if !tilt_ok(&f.rpy_rad) {
            return bad("floor rpy_rad");
        }
        if let Some(r) = &f.ramp
            && !(tilt_ok(&r.from_rpy_rad)
                && tilt_ok(&r.to_rpy_rad)
                && r.duration_s.is_finite()
                && r.duration_s > 0.0
                && r.elapsed_s.is_finite())
        {
            return bad("floor ramp");
        }
        let m = &self.imu;
        if !(finite(&m.accel_bias_m_s2)
            && finite(&m.gyro_bias_rad_s)
            && finite(&m.mag_bias_ut)
            && m.elapsed_s.is_finite()
            && m.last_positions_m.iter().all(|p| finite(p))
            && unit(&m.last_rotation_xyzw)
            && finite(&m.accel_filtered_m_s2)
            && finite(&m.gyro_filtered_rad_s))
        {
            return bad("imu model");
        }
        if self.imu_unread.len() > IMU_READINGS_KEPT {
            return bad("more unread IMU readings than the plant keeps");
        }
        let read_ok = |r: &ImuReadSnapshot| {
            r.sim_time_s.is_finite()
                && finite(&r.accel_m_s2)
                && finite(&r.gyro_rad_s)
                && finite(&r.mag_ut)
                && r.temperature_c.is_finite()
        };
        if !(read_ok(&self.imu_last) && self.imu_unread.iter().all(read_ok)) {
            return bad("an IMU reading");
        }
        Ok(())
    }
}

/// `[x, y, z, w]` of a rotation.
pub(crate) fn quat_xyzw(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.i, q.j, q.k, q.w]
}

/// The rotation of `[x, y, z, w]` as stored (not renormalised, so it is the same to the bit; the
/// snapshot's check has made sure it is of unit length).
pub(crate) fn quat_from_xyzw(v: [f64; 4]) -> UnitQuaternion<f64> {
    UnitQuaternion::new_unchecked(Quaternion::new(v[3], v[0], v[1], v[2]))
}

/// A stable fingerprint of a text (FNV-1a, 64 bits, as 16 hex digits): the same on every build
/// and machine, unlike the standard library's hasher.
pub(crate) fn fingerprint(text: &str) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// One snapshot file on disk.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SnapshotFile {
    path: PathBuf,
    temp: PathBuf,
}

impl SnapshotFile {
    /// The snapshot at `path`; it is written through `path` with `.tmp` appended, in the same
    /// folder (a rename is atomic only within one file system).
    pub fn new(path: impl Into<PathBuf>) -> Self {
        let path = path.into();
        let mut temp = path.clone().into_os_string();
        temp.push(".tmp");
        Self {
            path,
            temp: PathBuf::from(temp),
        }
    }

    /// Where the snapshot is.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The snapshot in the file: `Ok(None)` when there is no file (a first start), an error when
    /// it cannot be read or is not a snapshot of this format and version.
    pub fn load(&self) -> Result<Option<Snapshot>, SnapshotError> {
        match std::fs::read(&self.path) {
            Ok(bytes) => Snapshot::from_json(&bytes).map(Some),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(source) => Err(SnapshotError::Read {
                path: self.path.clone(),
                source,
            }),
        }
    }

    /// Replaces the file by `snapshot`: written whole to the temporary file, then renamed over the
    /// snapshot, so the file always holds a whole snapshot. Not synced to the disk: what this
    /// guards against is the process dying (the written pages survive it), not the machine
    /// losing power, and a sync every publish period would cost more than the simulation.
    pub fn store(&self, snapshot: &Snapshot) -> Result<(), SnapshotError> {
        let write_err = |path: &Path| {
            let path = path.to_path_buf();
            move |source| SnapshotError::Write { path, source }
        };
        let json = snapshot.to_json()?;
        let mut f = std::fs::File::create(&self.temp).map_err(write_err(&self.temp))?;
        f.write_all(&json).map_err(write_err(&self.temp))?;
        drop(f);
        std::fs::rename(&self.temp, &self.path).map_err(write_err(&self.path))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::LegKinematics;
    use crate::{Plant, PlantConfig};
    use hexapod_types::{JointTargets, RobotDescription, SimControl, sim_command};

    /// A tripod-like walk in place: legs lift and swing every 20 ms goal, with a moving speed set
    /// (so goals wait out the speed-limit delay).
    fn walk_targets(p: &Plant, k: u32) -> JointTargets {
        let stance = p.stance_ticks();
        let phase = f64::from(k % 50) / 50.0 * std::f64::consts::TAU;
        let mut t = JointTargets {
            goal_ticks: stance,
            moving_speed: [300; JOINTS],
            ..JointTargets::default()
        };
        for leg in 0..LEGS {
            let s = if leg % 2 == 0 { 1.0 } else { -1.0 };
            let lift = (s * phase.sin()).max(0.0) * 60.0;
            let swing = s * phase.cos() * 25.0;
            let i = leg * 3;
            t.goal_ticks[i] = (f64::from(stance[i]) + swing) as u16;
            let dir = if leg < 3 { -1.0 } else { 1.0 };
            t.goal_ticks[i + 1] = (f64::from(stance[i + 1]) + dir * lift) as u16;
        }
        t.header.origin_ns = 1_000 + u64::from(k);
        t
    }

    /// Through the JSON text, as the file has it.
    fn resumed(p: &Plant) -> Plant {
        let json = p.snapshot().to_json().expect("encode");
        let snap = Snapshot::from_json(&json).expect("decode");
        assert_eq!(snap, p.snapshot(), "the round trip keeps every bit");
        Plant::resume(p.description(), p.config().clone(), &snap).expect("resume")
    }

    /// Steps both plants alike for `samples` samples with `drive` before each step, asserting
    /// after each that everything they show is the same (the IMU's too when `imu_equal`).
    fn assert_same_course(
        a: &mut Plant,
        b: &mut Plant,
        samples: u32,
        imu_equal: bool,
        mut drive: impl FnMut(u32, &mut Plant),
    ) {
        for k in 0..samples {
            drive(k, a);
            drive(k, b);
            // an odd step: whole samples and a remainder carried over
            a.step(0.0125);
            b.step(0.0125);
            assert_eq!(a.truth(), b.truth(), "truth after step {k}");
            assert_eq!(a.servo_states(), b.servo_states(), "servos after step {k}");
            if imu_equal {
                assert_eq!(a.imu_raw(), b.imu_raw(), "imu after step {k}");
                let ra: Vec<_> = a.take_imu_raw().collect();
                let rb: Vec<_> = b.take_imu_raw().collect();
                assert_eq!(ra, rb, "readings after step {k}");
            }
        }
    }

    #[test]
    fn a_plant_resumed_mid_walk_and_mid_ramp_goes_on_exactly_as_the_original() {
        let d = RobotDescription::phantomx();
        let mut a = Plant::new(&d, PlantConfig::without_noise());
        a.control(&SimControl {
            command: sim_command::FLOOR_RAMP,
            floor_rpy_rad: [0.08, -0.05, 0.0],
            duration_s: 3.0,
            ..SimControl::default()
        });
        let drive = |k: u32, p: &mut Plant| {
            if k.is_multiple_of(2) {
                let t = walk_targets(p, k / 2);
                p.apply_joint_targets(&t);
            }
        };
        let mut k = 0;
        // to a point where goals are queued and a leg is in the air
        loop {
            drive(k, &mut a);
            let snap = a.snapshot();
            let queued = snap.servos.iter().any(|s| !s.pending_goals.is_empty());
            let swing = snap.body.feet_pins_m.iter().any(Option::is_none);
            if k > 120 && k.is_multiple_of(2) && queued && swing && snap.pending_s > 0.0 {
                break;
            }
            a.step(0.0125);
            k += 1;
            assert!(k < 1_000, "never a leg in the air with goals queued");
        }
        let snap = a.snapshot();
        assert!(snap.floor.ramp.is_some(), "the ramp is still running");
        assert!(snap.samples > 100);
        let mut b = resumed(&a);
        assert_eq!(b.sim_time_s(), a.sim_time_s());
        assert_eq!(b.origin_ns(), a.origin_ns());
        // the targets of sample k were applied already: go on from the next one
        assert_same_course(&mut a, &mut b, 300, true, |j, p| drive(k + 1 + j, p));
        assert!(
            a.snapshot().floor.ramp.is_none(),
            "the ramp ended meanwhile"
        );
        let moved = a.truth().floor_rpy_rad;
        assert_eq!(moved, [0.08, -0.05, 0.0]);
    }

    /// The left legs folded up and in: the body tips over to the left (as in the events tests).
    fn fold_left(p: &Plant) -> JointTargets {
        let d = p.description();
        let kin = LegKinematics::new(d);
        let mut t = JointTargets {
            goal_ticks: p.stance_ticks(),
            ..JointTargets::default()
        };
        for leg in 0..3 {
            let f = kin.foot_body(leg, [0.0; 3]);
            let ([mx, my], _) = d.mount(leg);
            let folded = [mx + (f[0] - mx) * 0.5, my + (f[1] - my) * 0.5, 0.06];
            for (j, angle) in kin.solve(leg, folded).into_iter().enumerate() {
                t.goal_ticks[leg * 3 + j] = d.angle_to_tick(leg, j, angle).round() as u16;
            }
        }
        t
    }

    #[test]
    fn a_plant_resumed_while_falling_and_tipping_moves_exactly_as_the_original() {
        let d = RobotDescription::phantomx();
        let mut a = Plant::new(&d, PlantConfig::without_noise());
        a.control(&SimControl {
            command: sim_command::FLOOR_STEP,
            floor_rpy_rad: [0.1, 0.0, 0.0],
            ..SimControl::default()
        });
        let t = fold_left(&a);
        a.apply_joint_targets(&t);
        let mut n = 0;
        while !matches!(a.snapshot().body.motion, MotionSnapshot::Tipping { .. }) {
            a.step(0.01);
            n += 1;
            assert!(n < 500, "never tipped: {:?}", a.truth());
        }
        let snap = a.snapshot();
        // it sat down on its belly (the fall latched) and tips about it on the right feet
        assert!(snap.body.fallen);
        let before = a.truth();
        let mut b = resumed(&a);
        assert_eq!(b.truth().fallen, 1, "the latch kept");
        assert_same_course(&mut a, &mut b, 200, true, |_, _| {});
        let turned = (a.truth().rpy_rad[0] - before.rpy_rad[0]).abs();
        assert!(turned > 0.005, "the body went on moving: {turned} rad");
    }

    #[test]
    fn a_plant_resumed_while_a_servo_strains_overloads_at_the_same_sample() {
        let d = RobotDescription::phantomx();
        let mut a = Plant::new(&d, PlantConfig::without_noise());
        // RM coxa pushed far beyond its stop: it strains, and after 0.5 s it overloads
        let mut t = JointTargets {
            goal_ticks: a.stance_ticks(),
            ..JointTargets::default()
        };
        t.goal_ticks[12] = 1023;
        a.apply_joint_targets(&t);
        let mut n = 0;
        while a.snapshot().servos[12].strained_s < 0.2 {
            a.step(0.01);
            n += 1;
            assert!(n < 500, "never strained: {:?}", a.servo_states());
        }
        let overload = hexapod_types::servo_error::OVERLOAD;
        assert_eq!(a.servo_states().error_bits[12] & overload, 0, "not yet");
        let mut b = resumed(&a);
        assert_same_course(&mut a, &mut b, 100, true, |_, _| {});
        assert_eq!(b.servo_states().error_bits[12] & overload, overload);
        assert_eq!(b.servo_states().torque_enabled[12], 0, "limp");
    }

    #[test]
    fn with_noise_the_world_goes_on_exactly_and_the_imu_keeps_its_biases_with_fresh_noise() {
        let d = RobotDescription::phantomx();
        let mut a = Plant::new(&d, PlantConfig::default());
        let drive = |k: u32, p: &mut Plant| {
            if k.is_multiple_of(2) {
                let t = walk_targets(p, k / 2);
                p.apply_joint_targets(&t);
            }
        };
        for k in 0..100 {
            drive(k, &mut a);
            a.step(0.0125);
        }
        a.take_imu_raw().for_each(drop);
        let mut b = resumed(&a);
        let mut c = resumed(&a);
        assert_same_course(&mut b, &mut c, 50, true, |j, p| drive(100 + j, p));
        let mut b = resumed(&a);
        let mut diff = [0.0; 6];
        let mut differs = 0;
        let n = 400;
        for j in 0..n {
            drive(100 + j, &mut a);
            drive(100 + j, &mut b);
            a.step(0.01);
            b.step(0.01);
            assert_eq!(a.truth(), b.truth());
            assert_eq!(a.servo_states(), b.servo_states());
            let (ra, rb) = (a.imu_raw(), b.imu_raw());
            differs += usize::from(ra != rb);
            for i in 0..3 {
                diff[i] += (ra.accel_m_s2[i] - rb.accel_m_s2[i]) / f64::from(n);
                diff[3 + i] += (ra.gyro_rad_s[i] - rb.gyro_rad_s[i]) / f64::from(n);
            }
        }
        assert_eq!(differs, n as usize, "the noise is drawn afresh");
        // the same biases: the mean difference is the noise's alone, a few of its standard errors
        // (accel 0.033 m/s^2, gyro 0.04 deg/s per reading; biases 0.05 m/s^2 and 0.5 deg/s)
        let se = |sigma: f64| 5.0 * sigma * (2.0 / f64::from(n)).sqrt();
        for (i, m) in diff.iter().enumerate() {
            let bound = if i < 3 {
                se(0.033)
            } else {
                se(0.04f64.to_radians())
            };
            assert!(
                m.abs() < bound,
                "axis {i}: mean difference {m} (bound {bound})"
            );
        }
    }

    fn plant_and_json() -> (RobotDescription, Plant, Vec<u8>) {
        let d = RobotDescription::phantomx();
        let mut p = Plant::new(&d, PlantConfig::without_noise());
        p.step(0.5);
        let json = p.snapshot().to_json().expect("encode");
        (d, p, json)
    }

    #[test]
    fn corrupted_truncated_and_foreign_json_are_malformed_or_not_a_snapshot() {
        let (_, _, json) = plant_and_json();
        for cut in [0, 1, json.len() / 3, json.len() / 2, json.len() - 1] {
            assert!(
                matches!(
                    Snapshot::from_json(&json[..cut]),
                    Err(SnapshotError::Malformed(_))
                ),
                "cut at {cut}"
            );
        }
        let mut flipped = json.clone();
        let at = flipped.len() / 2;
        flipped[at] = b'#';
        assert!(matches!(
            Snapshot::from_json(&flipped),
            Err(SnapshotError::Malformed(_))
        ));
        for text in [&b"not json"[..], b"{}", b"[1,2]", b"\xff\xfe"] {
            assert!(matches!(
                Snapshot::from_json(text),
                Err(SnapshotError::Malformed(_))
            ));
        }
        // the head right but a field of the wrong type
        let text = String::from_utf8(json.clone()).expect("utf-8");
        let wrong = text.replacen("\"samples\":50", "\"samples\":\"fifty\"", 1);
        assert_ne!(wrong, text);
        assert!(matches!(
            Snapshot::from_json(wrong.as_bytes()),
            Err(SnapshotError::Malformed(_))
        ));
        assert!(matches!(
            Snapshot::from_json(br#"{"format":"a recording","version":1}"#),
            Err(SnapshotError::NotASnapshot(f)) if f == "a recording"
        ));
    }

    #[test]
    fn another_version_robot_or_configuration_is_refused_with_its_error() {
        let (d, p, _) = plant_and_json();
        let mut snap = p.snapshot();
        snap.version = VERSION + 1;
        let json = snap.to_json().expect("encode");
        assert!(matches!(
            Snapshot::from_json(&json),
            Err(SnapshotError::Version { found, expected }) if found == VERSION + 1 && expected == VERSION
        ));
        let snap = p.snapshot();
        let mut other = d.clone();
        other.mass.body_kg += 0.1;
        let e = Plant::resume(&other, PlantConfig::without_noise(), &snap).map(|_| ());
        assert!(matches!(e, Err(SnapshotError::OtherRobot { .. })), "{e:?}");
        let mut other = d.clone();
        other.name.push_str(" (copy)");
        let e = Plant::resume(&other, PlantConfig::without_noise(), &snap).map(|_| ());
        assert!(matches!(e, Err(SnapshotError::OtherRobot { .. })), "{e:?}");
        for config in [
            PlantConfig::default(),
            PlantConfig {
                seed: 2,
                ..PlantConfig::without_noise()
            },
            PlantConfig {
                floor_rpy_rad: [0.1, 0.0, 0.0],
                ..PlantConfig::without_noise()
            },
        ] {
            let e = Plant::resume(&d, config, &snap).map(|_| ());
            assert!(matches!(e, Err(SnapshotError::OtherConfig { .. })), "{e:?}");
        }
        assert!(Plant::resume(&d, PlantConfig::without_noise(), &snap).is_ok());
    }

    #[test]
    fn values_no_plant_could_have_are_refused_not_applied() {
        let (d, p, _) = plant_and_json();
        let good = p.snapshot();
        type Spoil = Box<dyn Fn(&mut Snapshot)>;
        let cases: Vec<(&str, Spoil)> = vec![
            (
                "queued goals",
                Box::new(|s| s.servos[4].pending_goals = vec![(512, 0.01); PENDING + 1]),
            ),
            ("goal tick", Box::new(|s| s.servos[0].goal_tick = 5_000)),
            (
                "position",
                Box::new(|s| s.servos[1].position_ticks = f64::NAN),
            ),
            ("stops", Box::new(|s| s.servos[0].position_ticks = 1023.0)),
            ("rotation", Box::new(|s| s.body.rotation_xyzw = [0.0; 4])),
            (
                "axis",
                Box::new(|s| {
                    s.body.motion = MotionSnapshot::Tipping {
                        pivot_m: [0.0; 3],
                        axis: [0.0, 0.0, 2.0],
                        rate_rad_s: 0.1,
                    }
                }),
            ),
            (
                "ramp",
                Box::new(|s| {
                    s.floor.ramp = Some(RampSnapshot {
                        from_rpy_rad: [0.0; 3],
                        to_rpy_rad: [0.1, 0.0, 0.0],
                        duration_s: 0.0,
                        elapsed_s: 0.0,
                    })
                }),
            ),
            ("floor", Box::new(|s| s.floor.rpy_rad = [4.0, 0.0, 0.0])),
            (
                "unread",
                Box::new(|s| s.imu_unread = vec![s.imu_last; IMU_READINGS_KEPT + 1]),
            ),
            ("time", Box::new(|s| s.sim_time_s = -1.0)),
            (
                "imu",
                Box::new(|s| s.imu.last_rotation_xyzw = [f64::INFINITY, 0.0, 0.0, 1.0]),
            ),
        ];
        for (what, spoil) in cases {
            let mut s = good.clone();
            spoil(&mut s);
            let e = Plant::resume(&d, PlantConfig::without_noise(), &s).map(|_| ());
            assert!(matches!(e, Err(SnapshotError::Invalid(_))), "{what}: {e:?}");
        }
    }

    #[test]
    fn the_file_is_replaced_whole_missing_is_none_and_malformed_is_an_error() {
        let temp = tempfile::tempdir().expect("temp dir");
        let dir = temp.path();
        let file = SnapshotFile::new(dir.join("plant-snapshot.json"));
        assert!(matches!(file.load(), Ok(None)), "missing: a first start");
        let (_, mut p, _) = plant_and_json();
        file.store(&p.snapshot()).expect("store");
        assert_eq!(file.load().expect("load"), Some(p.snapshot()));
        p.step(0.3);
        file.store(&p.snapshot()).expect("store over it");
        assert_eq!(file.load().expect("load"), Some(p.snapshot()));
        let names: Vec<_> = std::fs::read_dir(dir)
            .expect("list")
            .map(|e| e.expect("entry").file_name())
            .collect();
        assert_eq!(names, ["plant-snapshot.json"], "no temporary file left");
        std::fs::write(file.path(), b"{\"format\":").expect("spoil");
        assert!(matches!(file.load(), Err(SnapshotError::Malformed(_))));
        let folder = SnapshotFile::new(dir);
        assert!(matches!(folder.load(), Err(SnapshotError::Read { .. })));
        let nowhere = SnapshotFile::new(dir.join("no-such-folder").join("s.json"));
        assert!(matches!(
            nowhere.store(&p.snapshot()),
            Err(SnapshotError::Write { .. })
        ));
    }
}
