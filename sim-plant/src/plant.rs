//! The whole plant: 18 servos, the legs' kinematics, the body on the floor, the floor's tilt and
//! the IMU, advanced together in the servo model's sample time (Ts = 0.01 s) by [`Plant::step`].
//!
//! One model sample runs, in order: the floor's ramp; every servo (with the load the body put on it
//! in the previous sample); forward kinematics of the legs; the body's contacts and pose; the
//! loads the body's weight puts on each stance leg's joints (vertical foot forces that balance the
//! weight about the centre of mass, mapped to joint torques through the legs' geometry); the IMU's
//! raw reading, kept for the caller (a model sample is one sensor read: 100 Hz).
//! No clock and no I/O: time comes in through `step`, so the plant runs as fast as the CPU allows
//! in-process and in real time in the binary.

use std::collections::VecDeque;

use hexapod_types::robot::ErrorUnit;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};

use hexapod_types::{
    BodyTruth, Header, ImuRaw, JOINTS, JointTargets, LEGS, RobotDescription, ServoStates,
    SimControl, sim_command, time::carried_origin,
};

use crate::fault::{
    ControlError, Fault, OVERHEAT_TEMPERATURE_C, Reading, ServoFault, TorqueRecovery, ids_text,
};

use crate::body::{Body, BodyInput, BodyParams, GRAVITY, HULL};
use crate::floor::Floor;
use crate::imu::{ImuModel, ImuParams, ImuReading};
use crate::kinematics::{LegKinematics, LegPoints};
use crate::servo::{Servo, ServoParams};
use crate::snapshot::{FORMAT, ImuReadSnapshot, Snapshot, SnapshotError, VERSION, fingerprint};
use crate::terrain::{Feature, Terrain};

/// The longest time one `step` call advances; a larger request (a stalled caller) is cut to it.
pub const MAX_STEP_S: f64 = 10.0;

/// How many raw IMU readings the plant keeps for [`Plant::take_imu_raw`] (1 s at 100 Hz, the
/// most the process runs in one wake-up); a caller that falls further behind loses the oldest,
/// as a reader of the chip would.
pub const IMU_READINGS_KEPT: usize = 100;

/// One raw IMU reading and the simulated time it was taken at.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuRead {
    /// Simulated time of the read, seconds since start.
    pub sim_time_s: f64,
    /// The reading, in the sensor frame; its header is the publisher's to fill.
    pub raw: ImuRaw,
}

/// Everything about the plant that is not in the robot description.
#[derive(Debug, Clone, PartialEq)]
pub struct PlantConfig {
    /// Seed of the sensor noise: the same seed gives the same run.
    pub seed: u64,
    /// The floor's roll, pitch, yaw at start (rad).
    pub floor_rpy_rad: [f64; 3],
    /// The IMU's noise, bias and drift (`imu.noise = false` for exact values).
    pub imu: ImuParams,
    /// The contact model's tuning.
    pub body: BodyParams,
    /// Supply voltage the servos report, volts (3S LiPo, charged).
    pub supply_voltage_v: f64,
    /// Temperature the servos report, degrees Celsius.
    pub servo_temperature_c: f64,
    /// AX-12A stall torque, N m (1.5 at 12 V).
    pub stall_torque_nm: f64,
    /// Position error at which a servo gives its stall torque, ticks (compliance slope 32).
    pub full_torque_error_ticks: f64,
    /// How long a servo strains at its torque limit without moving before it reports overload, s.
    pub overload_time_s: f64,
    /// Extra response delay of a servo with a moving speed of 100 set, s (thesis Figure 4.7: 50 ms
    /// in all, 10 ms of which the identified model has without a limit).
    pub speed_limit_delay_s: f64,
    /// The body's underside below the body origin (coxa axes' femur-joint plane), metres.
    pub belly_m: f64,
    /// The body's top above the body origin, metres.
    pub top_m: f64,
    /// Whether the servos hold torque at start (the plant starts standing).
    pub torque_enabled_at_start: bool,
}

impl Default for PlantConfig {
    fn default() -> Self {
        Self {
            seed: 1,
            floor_rpy_rad: [0.0; 3],
            imu: ImuParams::default(),
            body: BodyParams::default(),
            supply_voltage_v: 12.0,
            servo_temperature_c: 35.0,
            stall_torque_nm: 1.5,
            full_torque_error_ticks: 32.0,
            overload_time_s: 0.5,
            speed_limit_delay_s: 0.04,
            belly_m: 0.025,
            top_m: 0.035,
            torque_enabled_at_start: true,
        }
    }
}

impl PlantConfig {
    /// The default configuration without sensor noise and drift (exact IMU values).
    pub fn without_noise() -> Self {
        let mut c = Self::default();
        c.imu.noise = false;
        c.imu.drift = false;
        c
    }
}

/// The most one sample's grip moves a joint, ticks: what the joint travels in a sample at the
/// AX-12A's saturation speed (336.88 deg/s for 10 ms, 11.5 ticks).
const MAX_BACK_DRIVE_TICKS: f64 = 11.5;

/// The simulated robot.
#[derive(Debug, Clone)]
pub struct Plant {
    desc: RobotDescription,
    config: PlantConfig,
    kin: LegKinematics,
    params: ServoParams,
    servos: [Servo; JOINTS],
    stance_ticks: [u16; JOINTS],
    external_torque_nm: [f64; JOINTS],
    /// The share of the body's weight each stance foot carries, N (from the last sample).
    foot_load_n: [f64; LEGS],
    masses: hexapod_types::robot::Masses,
    legs: [LegPoints; LEGS],
    /// Each foot's Jacobian at the present joint angles (body frame, per radian of each joint),
    /// from the same chain evaluation as `legs`.
    foot_jacobians: [[[f64; 3]; 3]; LEGS],
    floor: Floor,
    /// The ground on the floor ([`crate::terrain`]).
    terrain: Terrain,
    body: Body,
    imu: ImuModel,
    imu_reads: VecDeque<ImuRead>,
    imu_last: ImuRead,
    sim_time_s: f64,
    samples: u64,
    pending_s: f64,
    origin_ns: u64,
    /// The servos' injected faults ([`crate::fault`]).
    faults: [ServoFault; JOINTS],
    /// Who gives a servo its torque back after an injected shutdown heals (not world state: the
    /// face the process shows decides it).
    torque_recovery: TorqueRecovery,
    /// Fingerprints of the description and of the configuration in force, for snapshots.
    fingerprints: [String; 2],
}

fn finite_or(v: f64, fallback: f64) -> f64 {
    if v.is_finite() { v } else { fallback }
}

impl Plant {
    /// The robot `desc` standing at its default stance (the description's stance table at
    /// `stance.default_height_m`, bearing from the table, solved on the kinematic chain and rounded
    /// to whole ticks), its servos already deflected by the body's weight, body parallel to the
    /// floor of `config` above the world origin. The IMU sits as the description's
    /// `imu.mount_rpy_deg` says (`config.imu.mount_rpy_rad` is replaced by it). Non-finite or
    /// out-of-range config values fall back to the defaults.
    pub fn new(desc: &RobotDescription, config: PlantConfig) -> Self {
        let d = PlantConfig::default();
        let mut config = config;
        config.supply_voltage_v =
            finite_or(config.supply_voltage_v, d.supply_voltage_v).clamp(0.0, 25.5);
        config.servo_temperature_c =
            finite_or(config.servo_temperature_c, d.servo_temperature_c).clamp(0.0, 255.0);
        if !(config.stall_torque_nm.is_finite() && config.stall_torque_nm > 0.0) {
            config.stall_torque_nm = d.stall_torque_nm;
        }
        if !(config.full_torque_error_ticks.is_finite() && config.full_torque_error_ticks > 0.0) {
            config.full_torque_error_ticks = d.full_torque_error_ticks;
        }
        config.overload_time_s = finite_or(config.overload_time_s, d.overload_time_s).max(0.0);
        config.speed_limit_delay_s =
            finite_or(config.speed_limit_delay_s, d.speed_limit_delay_s).clamp(0.0, 1.0);
        config.belly_m = finite_or(config.belly_m, d.belly_m);
        config.imu.mount_rpy_rad = desc.imu.mount_rpy_deg.map(f64::to_radians);
        config.top_m = finite_or(config.top_m, d.top_m);
        let m = &desc.servo.model;
        let params = ServoParams {
            p: m.p,
            i: m.i,
            d: m.d,
            n: m.n,
            saturation_deg_s: m.saturation_deg_s,
            ts_s: m.sample_time_s,
            deg_per_tick: desc.servo.range_deg / f64::from(desc.servo.ticks),
            error_per_tick: match m.error_unit {
                ErrorUnit::Tick => 1.0,
                ErrorUnit::Degree => desc.servo.range_deg / f64::from(desc.servo.ticks),
            },
            stall_torque_nm: config.stall_torque_nm,
            full_torque_error_ticks: config.full_torque_error_ticks,
            overload_time_s: config.overload_time_s,
            stall_speed_fraction: 0.05,
            max_tick: desc.servo.ticks - 1,
            speed_limit_delay_s: config.speed_limit_delay_s,
        };
        let kin = LegKinematics::new(desc);
        let stance_ticks = default_stance_ticks(desc, &kin);
        let servos = core::array::from_fn(|i| {
            Servo::new(
                stance_ticks[i],
                desc.tick_limits(i / 3, i % 3),
                config.torque_enabled_at_start,
            )
        });
        let floor = Floor::new(config.floor_rpy_rad);
        let ms = &desc.mass;
        let placeholder = Body::standing(
            &[Vector3::zeros(); LEGS],
            [Vector3::zeros(); HULL],
            floor.rotation(),
        );
        let imu = ImuModel::new(
            config.imu.clone(),
            config.seed,
            Vector3::zeros(),
            UnitQuaternion::identity(),
        );
        let mut plant = Self {
            desc: desc.clone(),
            kin,
            params,
            servos,
            stance_ticks,
            external_torque_nm: [0.0; JOINTS],
            foot_load_n: [0.0; LEGS],
            masses: ms.clone(),
            legs: [[[0.0; 3]; 4]; LEGS],
            foot_jacobians: [[[0.0; 3]; 3]; LEGS],
            floor,
            terrain: Terrain::flat(),
            body: placeholder,
            imu,
            imu_reads: VecDeque::with_capacity(IMU_READINGS_KEPT),
            imu_last: ImuRead {
                sim_time_s: 0.0,
                raw: ImuRaw::default(),
            },
            sim_time_s: 0.0,
            samples: 0,
            pending_s: 0.0,
            origin_ns: 0,
            faults: [ServoFault::default(); JOINTS],
            torque_recovery: TorqueRecovery::default(),
            fingerprints: [
                fingerprint(&format!("{desc:?}")),
                fingerprint(&format!("{config:?}")),
            ],
            config,
        };
        plant.stand_up();
        plant
    }

    /// Puts every servo at its stance tick, deflected by the load of standing, and the body on
    /// the floor above the world origin, at rest.
    fn stand_up(&mut self) {
        let torque_on = self.config.torque_enabled_at_start;
        for (i, s) in self.servos.iter_mut().enumerate() {
            s.goal_tick = self.stance_ticks[i];
            s.moving_speed = 0;
            s.torque_limit = 1023;
            s.set_torque_enabled(false);
            s.set_torque_enabled(torque_on);
            s.place(f64::from(self.stance_ticks[i]));
        }
        self.external_torque_nm = [0.0; JOINTS];
        // settle the servos' compliance under the body's weight before the first sample
        for _ in 0..4 {
            let (feet, _) = self.update_legs();
            self.body = Body::standing(&feet, self.hull(), self.floor.rotation());
            self.update_loads();
            if !torque_on {
                break;
            }
            let k = self.params.stiffness_nm_per_deg();
            for (i, s) in self.servos.iter_mut().enumerate() {
                let shift_ticks = self.external_torque_nm[i] / k / self.params.deg_per_tick;
                s.place(f64::from(self.stance_ticks[i]) + shift_ticks);
            }
        }
        let (feet, _) = self.update_legs();
        self.body = Body::standing(&feet, self.hull(), self.floor.rotation());
        self.update_loads();
        self.imu = ImuModel::new(
            self.config.imu.clone(),
            self.config.seed,
            self.body.position(),
            self.body.rotation(),
        );
        self.sample_imu();
    }

    fn hull(&self) -> [Vector3<f64>; HULL] {
        core::array::from_fn(|k| {
            let ([x, y], _) = self.desc.mount(k % LEGS);
            let z = if k < LEGS {
                -self.config.belly_m
            } else {
                self.config.top_m
            };
            Vector3::new(x, y, z)
        })
    }

    /// The robot description the plant was built from.
    pub fn description(&self) -> &RobotDescription {
        &self.desc
    }

    /// The configuration in force.
    pub fn config(&self) -> &PlantConfig {
        &self.config
    }

    /// The goal ticks of the default stance the plant starts (and resets) to.
    pub fn stance_ticks(&self) -> [u16; JOINTS] {
        self.stance_ticks
    }

    /// Simulated time since start, seconds.
    pub fn sim_time_s(&self) -> f64 {
        self.sim_time_s
    }

    /// Model samples run since start.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// The servo at `index` (`leg * 3 + joint`).
    pub fn servo(&self, index: usize) -> Option<&Servo> {
        self.servos.get(index)
    }

    /// The ground on the floor.
    pub fn terrain(&self) -> &Terrain {
        &self.terrain
    }

    /// Adds a feature to the ground (false, and nothing added, for one that is not valid).
    pub fn add_terrain(&mut self, feature: Feature) -> bool {
        self.terrain.add(feature)
    }

    /// Makes the floor flat again.
    pub fn clear_terrain(&mut self) {
        self.terrain.clear();
    }

    /// The load the body puts on each joint, N m, positive towards larger ticks.
    pub fn external_torque_nm(&self) -> &[f64; JOINTS] {
        &self.external_torque_nm
    }

    /// The servo at `index` as a bus reaches it: `None` when there is none or it is silent (a
    /// write to a silent servo never arrives).
    fn reachable(&mut self, index: usize) -> Option<&mut Servo> {
        if self.servo_silent(index) {
            return None;
        }
        self.servos.get_mut(index)
    }

    /// Sets a servo's goal position register (clamped to the servo's tick range); with a moving
    /// speed set, the servo acts on it after its speed-limit delay. Not for a silent servo.
    pub fn set_goal_tick(&mut self, index: usize, tick: u16) {
        if self.servo_silent(index) {
            return;
        }
        if let Some(s) = self.servos.get_mut(index) {
            s.command_goal(&self.params, tick);
        }
    }

    /// Sets a servo's moving speed register (0 = no limit). Not for a silent servo.
    pub fn set_moving_speed(&mut self, index: usize, speed: u16) {
        if let Some(s) = self.reachable(index) {
            s.moving_speed = speed.min(1023);
        }
    }

    /// Sets a servo's torque limit register (0..1023 of the stall torque). Not for a silent
    /// servo.
    pub fn set_torque_limit(&mut self, index: usize, limit: u16) {
        if let Some(s) = self.reachable(index) {
            s.torque_limit = limit.min(1023);
        }
    }

    /// Turns a servo's torque on or off; on clears a latched overload. Not for a silent servo;
    /// while an injected overload or overheating lasts, the alarm keeps the torque off.
    pub fn set_torque_enabled(&mut self, index: usize, on: bool) {
        let Some(f) = self.faults.get(index).copied() else {
            return;
        };
        if f.fault == Fault::Silent || (on && f.fault.shuts_down()) {
            return;
        }
        self.faults[index].torque_cut = false;
        self.servos[index].set_torque_enabled(on);
    }

    /// The index (`leg * 3 + joint`) of the servo with Dynamixel ID `id`.
    pub fn servo_index(&self, id: u8) -> Option<usize> {
        self.desc.servo_ids().iter().position(|i| *i == id)
    }

    /// The injected fault of the servo at `index` ([`Fault::None`] for no such servo).
    pub fn servo_fault(&self, index: usize) -> Fault {
        self.faults.get(index).map_or(Fault::None, |f| f.fault)
    }

    /// Whether the servo at `index` is silent (answers nothing, takes no write).
    pub fn servo_silent(&self, index: usize) -> bool {
        self.servo_fault(index) == Fault::Silent
    }

    /// The error bits the servo at `index` reports now: the model's latched overload and the
    /// injected fault's bits.
    pub fn servo_error_bits(&self, index: usize) -> u8 {
        self.servos.get(index).map_or(0, Servo::error_bits) | self.servo_fault(index).error_bits()
    }

    /// Who gives a servo its torque back after an injected shutdown heals; the plant itself
    /// unless told (the wire face sets [`TorqueRecovery::Master`]).
    pub fn set_torque_recovery(&mut self, recovery: TorqueRecovery) {
        self.torque_recovery = recovery;
    }

    /// See [`Plant::set_torque_recovery`].
    pub fn torque_recovery(&self) -> TorqueRecovery {
        self.torque_recovery
    }

    /// Breaks the servo at `index` with `fault`, or heals it with [`Fault::None`], as
    /// [`crate::fault`] describes. A new fault replaces the previous one. No such servo: nothing.
    pub fn set_servo_fault(&mut self, index: usize, fault: Fault) {
        let Some(prev) = self.faults.get(index).copied() else {
            return;
        };
        let mut next = ServoFault {
            fault,
            frozen: None,
            torque_cut: prev.torque_cut,
        };
        match fault {
            Fault::None => {
                if prev.torque_cut && self.torque_recovery == TorqueRecovery::Plant {
                    // as the servo-bus takes a recovered servo back: from where it stands
                    let s = &mut self.servos[index];
                    s.hold_where_it_stands();
                    s.set_torque_enabled(true);
                }
                next.torque_cut = false;
            }
            Fault::Silent => {
                next.frozen = prev.frozen.or_else(|| Some(self.live_reading(index)));
            }
            Fault::Overload | Fault::Overheat => {
                let s = &mut self.servos[index];
                next.torque_cut |= s.torque_enabled();
                s.shut_down();
            }
        }
        self.faults[index] = next;
    }

    /// Applies the IK's goal ticks and moving speeds to all 18 servos; its origin stamp is carried
    /// into the plant's outputs.
    pub fn apply_joint_targets(&mut self, targets: &JointTargets) {
        for i in 0..JOINTS {
            // the speed first: the AX-12A takes both from one SYNC_WRITE
            self.set_moving_speed(i, targets.moving_speed[i]);
            self.set_goal_tick(i, targets.goal_ticks[i]);
        }
        self.origin_ns = carried_origin(&targets.header);
    }

    /// The origin stamp of the last applied joint targets (0 before any).
    pub fn origin_ns(&self) -> u64 {
        self.origin_ns
    }

    /// Floor tilt steps and ramps, resets and servo faults; a message that cannot be applied is
    /// ignored ([`Plant::apply_control`] says why).
    pub fn control(&mut self, c: &SimControl) {
        // refused input changes nothing; the process reports it through apply_control
        let _ = self.apply_control(c);
    }

    /// [`Plant::control`], with the reason when the message was ignored: an unknown command, or
    /// a servo fault for an ID the description does not have or with an unknown fault code.
    pub fn apply_control(&mut self, c: &SimControl) -> Result<(), ControlError> {
        match c.command {
            sim_command::FLOOR_STEP => self.floor.step_to(c.floor_rpy_rad),
            sim_command::FLOOR_RAMP => self.floor.ramp_to(c.floor_rpy_rad, c.duration_s),
            sim_command::RESET => self.reset(),
            sim_command::SERVO_FAULT => {
                let index =
                    self.servo_index(c.servo_id)
                        .ok_or_else(|| ControlError::UnknownServo {
                            id: c.servo_id,
                            ids: ids_text(&self.desc.servo_ids()),
                        })?;
                let fault = Fault::from_code(c.fault).ok_or(ControlError::UnknownFault {
                    id: c.servo_id,
                    code: c.fault,
                })?;
                self.set_servo_fault(index, fault);
            }
            sim_command::TERRAIN => {
                let bad = ControlError::BadTerrain { kind: c.terrain };
                match Feature::from_control(c).map_err(|_| bad.clone())? {
                    None => self.terrain.clear(),
                    Some(f) if self.terrain.add(f) => {}
                    Some(_) => return Err(bad),
                }
            }
            other => return Err(ControlError::UnknownCommand(other)),
        }
        Ok(())
    }

    /// The whole dynamic state, to resume from with [`Plant::resume`].
    pub fn snapshot(&self) -> Snapshot {
        let read = |r: &ImuRead| ImuReadSnapshot {
            sim_time_s: r.sim_time_s,
            accel_m_s2: r.raw.accel_m_s2,
            gyro_rad_s: r.raw.gyro_rad_s,
            mag_ut: r.raw.mag_ut,
            temperature_c: r.raw.temperature_c,
            mag_fresh: r.raw.mag_fresh,
        };
        Snapshot {
            format: FORMAT.to_string(),
            version: VERSION,
            robot_fingerprint: self.fingerprints[0].clone(),
            config_fingerprint: self.fingerprints[1].clone(),
            sim_time_s: self.sim_time_s,
            samples: self.samples,
            pending_s: self.pending_s,
            origin_ns: self.origin_ns,
            servos: core::array::from_fn(|i| self.servos[i].to_snapshot()),
            external_torque_nm: self.external_torque_nm,
            body: self.body.to_snapshot(),
            floor: self.floor.to_snapshot(),
            terrain: self.terrain.clone(),
            imu: self.imu.to_snapshot(),
            imu_last: read(&self.imu_last),
            imu_unread: self.imu_reads.iter().map(read).collect(),
            servo_faults: self.faults,
        }
    }

    /// The plant of `desc` and `config` in the world of `snapshot`: what [`Plant::new`] builds
    /// from them, with every piece of dynamic state replaced by the snapshot's. Refused when the
    /// snapshot is of another description or configuration, or holds a value no plant could
    /// have. The IMU's noise is reseeded (see [`crate::snapshot`]).
    pub fn resume(
        desc: &RobotDescription,
        config: PlantConfig,
        snapshot: &Snapshot,
    ) -> Result<Self, SnapshotError> {
        let mut p = Self::new(desc, config);
        let [robot, config] = &p.fingerprints;
        if snapshot.robot_fingerprint != *robot {
            return Err(SnapshotError::OtherRobot {
                found: snapshot.robot_fingerprint.clone(),
                expected: robot.clone(),
            });
        }
        if snapshot.config_fingerprint != *config {
            return Err(SnapshotError::OtherConfig {
                found: snapshot.config_fingerprint.clone(),
                expected: config.clone(),
            });
        }
        snapshot.check(p.params.max_tick)?;
        for (i, (servo, s)) in p.servos.iter().zip(&snapshot.servos).enumerate() {
            let [lo, hi] = servo.stops();
            if !(f64::from(lo)..=f64::from(hi)).contains(&s.position_ticks) {
                return Err(SnapshotError::Invalid(format!(
                    "servo {i}: position {} outside its stops {lo}..{hi}",
                    s.position_ticks
                )));
            }
        }
        let read = |r: &ImuReadSnapshot| ImuRead {
            sim_time_s: r.sim_time_s,
            raw: ImuRaw {
                accel_m_s2: r.accel_m_s2,
                gyro_rad_s: r.gyro_rad_s,
                mag_ut: r.mag_ut,
                temperature_c: r.temperature_c,
                mag_fresh: r.mag_fresh,
                ..ImuRaw::default()
            },
        };
        p.sim_time_s = snapshot.sim_time_s;
        p.samples = snapshot.samples;
        p.pending_s = snapshot.pending_s;
        p.origin_ns = snapshot.origin_ns;
        for (servo, s) in p.servos.iter_mut().zip(&snapshot.servos) {
            servo.restore(s);
        }
        p.external_torque_nm = snapshot.external_torque_nm;
        p.floor = Floor::from_snapshot(&snapshot.floor);
        p.terrain = snapshot.terrain.clone();
        p.body.restore(&snapshot.body);
        p.imu.restore(&snapshot.imu, p.config.seed);
        p.imu_last = read(&snapshot.imu_last);
        p.imu_reads = snapshot.imu_unread.iter().map(read).collect();
        p.faults = snapshot.servo_faults;
        // the legs' points and Jacobians follow from the servos' positions, as after every sample,
        // and the feet's shares of the weight (the grip's friction) from the body; the torques
        // stay the snapshot's
        p.update_legs();
        p.update_loads();
        p.external_torque_nm = snapshot.external_torque_nm;
        Ok(p)
    }

    /// Back at the origin, standing, on a level floor, servos healthy and holding the stance
    /// (time goes on).
    pub fn reset(&mut self) {
        self.floor = Floor::new([0.0; 3]);
        self.terrain = Terrain::flat();
        self.faults = [ServoFault::default(); JOINTS];
        self.stand_up();
    }

    /// Advances the plant by `dt_s` seconds, in whole model samples (the remainder is kept for
    /// the next call). Non-finite or negative times are ignored.
    pub fn step(&mut self, dt_s: f64) {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return;
        }
        let ts = self.params.ts_s;
        self.pending_s += dt_s.min(MAX_STEP_S);
        while self.pending_s >= ts * (1.0 - 1e-9) {
            self.pending_s -= ts;
            self.sample();
        }
        self.pending_s = self.pending_s.max(0.0);
    }

    /// One model sample.
    fn sample(&mut self) {
        let ts = self.params.ts_s;
        self.floor.advance(ts);
        for (s, t) in self.servos.iter_mut().zip(self.external_torque_nm.iter()) {
            s.advance(&self.params, *t);
        }
        let (feet, com) = self.update_legs();
        let floor = *self.floor.rotation();
        self.body.step(
            BodyInput {
                feet_body: &feet,
                com_body: com,
                floor: &floor,
                terrain: &self.terrain,
            },
            &self.config.body,
            ts,
        );
        if self.config.body.grip {
            self.hold_pinned_feet(&floor);
        }
        for s in &mut self.servos {
            s.finish_sample(&self.params);
        }
        self.update_loads();
        self.samples += 1;
        self.sim_time_s = self.samples as f64 * ts;
        self.sample_imu();
    }

    fn joint_angles(&self, leg: usize) -> [f64; 3] {
        core::array::from_fn(|j| {
            self.desc
                .tick_to_angle(leg, j, self.servos[leg * 3 + j].position_ticks())
        })
    }

    /// Forward kinematics of all legs: feet and centre of mass in the body frame.
    fn update_legs(&mut self) -> ([Vector3<f64>; LEGS], Vector3<f64>) {
        let mut feet = [Vector3::zeros(); LEGS];
        for (leg, foot) in feet.iter_mut().enumerate() {
            let (pts, jac) = self
                .kin
                .points_and_foot_jacobian(leg, self.joint_angles(leg));
            self.legs[leg] = pts;
            self.foot_jacobians[leg] = jac;
            *foot = Vector3::from(pts[3]);
        }
        (feet, self.com_body())
    }

    /// Closes each stance leg's chain on its pin: the rigid fit leaves every foot a little off
    /// its pin (each leg lags and sags by its own load), and a foot that grips the ground stays
    /// put while its joints yield. One Newton step on the leg's Jacobian per sample: the offsets
    /// are a sample's worth of disagreement, micrometres to a millimetre. The ground only
    /// pushes: a foot held above its pin (being lifted) keeps its height and is held only along
    /// the floor. A foot that carries none of the weight has no friction to hold it: it slides
    /// with the fit instead (its pin follows it). There is no friction limit beyond that (see
    /// `BodyParams::grip`).
    fn hold_pinned_feet(&mut self, floor: &UnitQuaternion<f64>) {
        let rot = self.body.rotation();
        let pos = self.body.position();
        let to_body = rot.inverse();
        let normal = floor * Vector3::z();
        let pins = self.body.pins_world(floor);
        let mut moved = false;
        for (leg, pin) in pins.iter().enumerate() {
            let Some(pin) = pin else { continue };
            let foot = rot * Vector3::from(self.legs[leg][3]) + pos;
            let j = Matrix3::from_fn(|r, c| self.foot_jacobians[leg][c][r]);
            let Some(j_inv) = j.try_inverse() else {
                continue;
            };
            let mut off = pin - foot;
            let up = off.dot(&normal);
            if up < 0.0 {
                off -= normal * up;
            }
            if off.norm() < 1e-9 || off.norm() > self.config.body.slip_tolerance_m {
                continue;
            }
            let mut dq = j_inv * (to_body * off);
            if self.foot_load_n[leg] <= 0.0 {
                // only the floor's push holds it now
                self.body.slide_pin(leg, &foot, floor, &self.terrain);
                dq = j_inv * (to_body * (normal * off.dot(&normal)));
            }
            if let Some(ticks) = self.back_drive_ticks(leg, &dq) {
                for (k, t) in ticks.iter().enumerate() {
                    self.servos[leg * 3 + k].back_drive(&self.params, *t);
                }
                moved = true;
            }
        }
        if moved {
            let (feet, _) = self.update_legs();
            self.body.place_feet(&feet);
        }
    }

    /// The ticks that move the joints of `leg` by `dq` (rad), or none when one sample's grip would
    /// swing a joint further than it travels at full speed (near a singular pose; the re-pin of
    /// a slipped foot takes that case).
    fn back_drive_ticks(&self, leg: usize, dq: &Vector3<f64>) -> Option<[f64; 3]> {
        let rad_per_tick = self.desc.rad_per_tick();
        let ticks: [f64; 3] =
            core::array::from_fn(|k| self.desc.direction(leg, k) * dq[k] / rad_per_tick);
        ticks
            .iter()
            .all(|t| t.is_finite() && t.abs() <= MAX_BACK_DRIVE_TICKS)
            .then_some(ticks)
    }

    /// Centre of mass in the body frame: the body at its origin, each segment at its middle.
    fn com_body(&self) -> Vector3<f64> {
        Vector3::from(hexapod_types::geometry::centre_of_mass(
            &self.masses,
            &self.legs,
        ))
    }

    /// The body's weight shared among the stance feet, as torques on their joints.
    fn update_loads(&mut self) {
        self.external_torque_nm = [0.0; JOINTS];
        self.foot_load_n = [0.0; LEGS];
        let contacts = self.body.contacts();
        let stance: usize = contacts.iter().filter(|c| **c).count();
        if stance == 0 {
            return;
        }
        let rot = self.body.rotation();
        let pos = self.body.position();
        let m = &self.masses;
        let total_kg = m.body_kg + LEGS as f64 * (m.coxa_kg + m.femur_kg + m.tibia_kg);
        let weight = total_kg * GRAVITY;
        let com_body = self.com_body();
        let com = rot * com_body + pos;
        let feet = self.body.feet_world();
        let loads = hexapod_types::geometry::support_forces(
            &feet.map(|f| [f.x, f.y]),
            &contacts,
            [com.x, com.y],
            weight,
        );
        let up_body = rot.inverse() * Vector3::z();
        // Joint torque = J^T force, with the foot Jacobian of this sample's chain evaluation.
        for (leg, f) in loads.iter().enumerate() {
            if *f <= 0.0 {
                continue;
            }
            self.foot_load_n[leg] = *f;
            let force = up_body * self.foot_load_n[leg];
            for j in 0..3 {
                let q = force.dot(&Vector3::from(self.foot_jacobians[leg][j]));
                self.external_torque_nm[leg * 3 + j] = q * self.desc.direction(leg, j);
            }
        }
    }

    fn sample_imu(&mut self) {
        let r: ImuReading =
            self.imu
                .sample(self.body.position(), self.body.rotation(), self.params.ts_s);
        let read = ImuRead {
            sim_time_s: self.sim_time_s,
            raw: ImuRaw {
                accel_m_s2: r.accel_m_s2,
                gyro_rad_s: r.gyro_rad_s,
                mag_ut: r.mag_ut,
                temperature_c: r.temperature_c,
                mag_fresh: u8::from(r.mag_fresh),
                ..ImuRaw::default()
            },
        };
        if self.imu_reads.len() >= IMU_READINGS_KEPT {
            self.imu_reads.pop_front();
        }
        self.imu_reads.push_back(read);
        self.imu_last = read;
    }

    /// The servos' state as a bus reports it (header: `origin_ns` of the last targets): a
    /// silent servo offline, with the readings it had when it went silent.
    pub fn servo_states(&self) -> ServoStates {
        let mut s = self.live_servo_states();
        for (i, f) in self.faults.iter().enumerate() {
            if let (Fault::Silent, Some(r)) = (f.fault, f.frozen) {
                s.present_ticks[i] = r.present_tick;
                s.goal_ticks[i] = r.goal_tick;
                s.load[i] = r.load;
                s.voltage_dv[i] = r.voltage_dv;
                s.temperature_c[i] = r.temperature_c;
                s.error_bits[i] = r.error_bits;
                s.torque_enabled[i] = r.torque_enabled;
                s.online[i] = 0;
            }
        }
        s
    }

    /// What one servo's state is now (its column of [`Plant::live_servo_states`]).
    fn live_reading(&self, i: usize) -> Reading {
        let s = self.live_servo_states();
        Reading {
            present_tick: s.present_ticks[i],
            goal_tick: s.goal_ticks[i],
            load: s.load[i],
            voltage_dv: s.voltage_dv[i],
            temperature_c: s.temperature_c[i],
            error_bits: s.error_bits[i],
            torque_enabled: s.torque_enabled[i],
        }
    }

    /// The servos' state as it is, silent ones included (what their control tables hold, for the
    /// wire face): injected faults' temperatures and error bits in, every servo online.
    pub fn live_servo_states(&self) -> ServoStates {
        let mut s = ServoStates {
            header: Header {
                origin_ns: self.origin_ns,
                ..Header::default()
            },
            ..ServoStates::default()
        };
        let stall = self.params.stall_torque_nm;
        for (i, servo) in self.servos.iter().enumerate() {
            s.present_ticks[i] = servo.present_tick();
            s.goal_ticks[i] = servo.written_goal_tick();
            s.load[i] = (servo.motor_torque_nm() / stall * 1023.0)
                .round()
                .clamp(-1023.0, 1023.0) as i16;
            s.voltage_dv[i] = (self.config.supply_voltage_v * 10.0).round() as u8;
            s.temperature_c[i] = if self.faults[i].fault == Fault::Overheat {
                OVERHEAT_TEMPERATURE_C
            } else {
                self.config.servo_temperature_c.round() as u8
            };
            s.error_bits[i] = self.servo_error_bits(i);
            s.online[i] = 1;
            s.torque_enabled[i] = u8::from(servo.torque_enabled());
        }
        s
    }

    /// The latest raw IMU reading (one per model sample, 100 Hz), in the sensor frame.
    pub fn imu_raw(&self) -> ImuRaw {
        self.imu_last.raw
    }

    /// The raw IMU readings taken since the last call, oldest first (at most
    /// [`IMU_READINGS_KEPT`]): what a reader publishes or fuses, one per model sample.
    pub fn take_imu_raw(&mut self) -> std::collections::vec_deque::Drain<'_, ImuRead> {
        self.imu_reads.drain(..)
    }

    /// Ground truth: the body's pose, the floor, the feet, contacts and the fall flag.
    pub fn truth(&self) -> BodyTruth {
        let q = self.body.rotation();
        let p = self.body.position();
        let (roll, pitch, yaw) = q.euler_angles();
        let contacts = self.body.contacts();
        BodyTruth {
            header: Header {
                origin_ns: self.origin_ns,
                ..Header::default()
            },
            sim_time_s: self.sim_time_s,
            position_m: [p.x, p.y, p.z],
            orientation_xyzw: [q.i, q.j, q.k, q.w],
            rpy_rad: [roll, pitch, yaw],
            floor_rpy_rad: self.floor.rpy_rad(),
            feet_world_m: self.body.feet_world().map(|f| [f.x, f.y, f.z]),
            contact: contacts.map(u8::from),
            fallen: u8::from(self.body.fallen()),
            _pad: [0],
        }
    }
}

/// Goal ticks of the default stance: the stance table at the default height, solved on the
/// kinematic chain (see [`LegKinematics::solve`] for why not by the IK) and rounded to whole ticks
/// inside the limits.
fn default_stance_ticks(desc: &RobotDescription, kin: &LegKinematics) -> [u16; JOINTS] {
    let h = desc.stance.default_height_m;
    let mut ticks = [desc.servo.center_tick; JOINTS];
    for leg in 0..LEGS {
        let (r, bearing) = desc.stance_at(leg, h);
        let ([mx, my], yaw) = desc.mount(leg);
        let dir = yaw + bearing;
        let foot = [mx + r * dir.cos(), my + r * dir.sin(), -h];
        let angles = kin.solve(leg, foot);
        for j in 0..3 {
            let [lo, hi] = desc.tick_limits(leg, j);
            let t = desc.angle_to_tick(leg, j, angles[j]).round();
            ticks[leg * 3 + j] = if t.is_finite() {
                t.clamp(f64::from(lo), f64::from(hi)) as u16
            } else {
                desc.servo.center_tick
            };
        }
    }
    ticks
}
