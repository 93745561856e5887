//! The servo bus's behaviour: start-up, one cycle per JointTargets, fault handling, watchdog
//! hold, sit-down. The driver owns a [`ServoLink`] (the [`Bus`](crate::Bus) on the wire, an
//! in-memory link in the unit tests) and takes the time as an argument, so it has no port and no
//! clock of its own. [`crate::core`] turns the process's events into calls of this driver.
//!
//! A cycle ([`Driver::cycle`]): work out this period's goals (following the targets, catching up
//! at a limited speed where a joint would otherwise jump, holding, or sitting down), send them in
//! one SYNC_WRITE, then read present position, load, voltage and temperature of as many servos
//! as the bus-time budget allows, round-robin, and return the [`ServoStates`] to publish with the
//! events (faults, recoveries) of this cycle.
//!
//! Catching up: at start, after a watchdog hold, and for a servo that comes back, the goal
//! moves from where the servo is to the target at `catch_up_ticks_s` and only then follows the
//! targets directly. So the robot never jumps, and normal walking is not slowed.
//!
//! Where a servo "is" ([`Driver::start`], a servo back online): the goal it holds when its
//! torque is on (its goal register, read once), else its present position. A loaded AX-12A sits
//! up to ~20 ticks short of its goal (its compliance): a restarted bus that took the present
//! position as the goal would let every loaded joint sag by that much at once. A servo whose
//! torque was cut (overload, overheating) or turned off (low voltage) holds nothing and is
//! taken from its present position.
//!
//! [`ServoStates::goal_ticks`] carries, per servo, the goal last written to it while it answered
//! (after the speed limit), before the first write the goal register read, 0 while neither. Once
//! a servo is offline it is the goal written before its last answer: the goals written while its
//! misses added up may never have reached it.

use std::time::Duration;

use hexapod_types::{JOINTS, JointTargets, RobotDescription, ServoStates, servo_error};

use hexapod_dynamixel::limit::{GoalLimiter, SlewLimit};
use hexapod_dynamixel::reg;

use crate::bus::{BusCounters, BusError, Reply, Transport};
use crate::link::ServoLink;
use crate::timing::{self, BusTiming, STATE_BLOCK_LEN};

/// Settings of the driver (the binary maps its arguments onto these).
#[derive(Debug, Clone, PartialEq)]
pub struct DriverConfig {
    /// The rate at which JointTargets arrive, Hz: sets the period the reads must fit in.
    pub rate_hz: f64,
    /// Bus time kept free each period, microseconds.
    pub margin_us: f64,
    /// Speed of a catching-up joint, ticks per second.
    pub catch_up_ticks_s: f64,
    /// A target further than this from the last goal (ticks) is caught up to, not jumped to:
    /// an AX-12A at full speed covers about 47 ticks in a 50 Hz period, so a bigger step is a
    /// glitch upstream, not a motion the servo could follow.
    pub max_step_ticks: f64,
    /// Speed of the sit-down, ticks per second.
    pub sit_ticks_s: f64,
    /// Missed answers in a row after which a servo is marked offline.
    pub offline_after: u32,
    /// An offline servo is tried again once every this many cycles (one servo per cycle).
    pub retry_every: u32,
    /// Cycles in a row with a low supply before the robot sits down and relaxes.
    pub low_voltage_cycles: u32,
    /// The return delay register to set (None: one byte time at the servo bus's speed).
    pub return_delay: Option<u8>,
    /// Probe attempts per servo at start-up.
    pub start_attempts: u32,
    /// Direct: silent servos per cycle after which the cycle's reads stop (bounds a dead bus's
    /// cost to this many reply timeouts per cycle).
    pub max_timeouts_per_cycle: u32,
}

impl Default for DriverConfig {
    fn default() -> Self {
        Self {
            rate_hz: 50.0,
            margin_us: 2_000.0,
            // ~90 deg/s: a visible, calm motion.
            catch_up_ticks_s: 300.0,
            max_step_ticks: 60.0,
            sit_ticks_s: 200.0,
            offline_after: 3,
            retry_every: 10,
            low_voltage_cycles: 10,
            return_delay: None,
            start_attempts: 3,
            max_timeouts_per_cycle: 2,
        }
    }
}

/// Why the driver refused to start.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    /// Servos did not answer; each is named by its joint.
    #[error("{} of 18 servos did not answer: {}; {}", .0.len(), .0.join(", "), missing_hint(.0.len()))]
    Missing(Vec<String>),
    /// A servo is not the model the description expects.
    #[error("{joint} (ID {id}) reports model {model}, the description expects {expected}")]
    WrongModel {
        /// The joint's label.
        joint: String,
        /// Its ID.
        id: u8,
        /// The model it reported.
        model: u16,
        /// The model expected.
        expected: u16,
    },
    /// The supply is too low to enable torque.
    #[error(
        "supply too low to enable torque: {joint} reads {volts:.1} V, at least {min_v:.1} V is needed; charge or change the battery"
    )]
    LowVoltage {
        /// The servo with the lowest reading.
        joint: String,
        /// Its reading, volts.
        volts: f64,
        /// The minimum (servo.min_voltage_v).
        min_v: f64,
    },
    /// The port failed.
    #[error("the bus failed during start-up: {0}")]
    Bus(#[from] BusError),
}

fn missing_hint(n: usize) -> &'static str {
    if n >= JOINTS {
        "none answered: check that the servos have battery power (USB alone does not power them), \
         the --transport and --baud (`hexapod-servo-bus scan`), and for an FTDI USB adapter its \
         latency timer (echo 1 > /sys/bus/usb-serial/devices/ttyUSB0/latency_timer) or a longer \
         --reply-timeout-ms"
    } else {
        "check their cables and IDs (`hexapod-servo-bus scan`; a servo that reset to ID 1 after a \
         brownout is fixed with `set-id 1 <ID>`)"
    }
}

/// What the driver is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Torque on, holding the pose found at start, waiting for the first targets.
    Waiting,
    /// Following the targets (catching up where needed).
    Following,
    /// No targets for the watchdog's time: holding the last pose.
    Holding,
    /// Sitting down: moving to the rest pose, then relaxing.
    Sitting(SitReason),
    /// Torque off.
    Relaxed(SitReason),
}

/// Why the robot sits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SitReason {
    /// The supply is below `servo.min_voltage_v`.
    LowVoltage,
    /// The process is stopping.
    Shutdown,
}

/// Something that happened on the bus this cycle, for diagnostics and faults.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// Joint `index` stopped answering.
    Offline(usize),
    /// Joint `index` answers again (torque and goal restored).
    Online(usize),
    /// Joint `index` reported new error bits.
    ErrorBits(usize, u8),
    /// Joint `index`'s error cleared; torque re-enabled if it had been cut.
    ErrorCleared(usize),
    /// Joint `index`'s overload bit stayed set with its torque cut for this many seconds: torque
    /// enabled again from where it stands (the AX-12A clears a latched overload then; a load it
    /// still cannot hold cuts it again).
    OverloadRetry(usize, f64),
    /// The supply fell below the minimum: sitting down, then relaxing.
    LowVoltage(f64),
    /// The supply is back above the resume voltage: torque on again.
    VoltageRecovered(f64),
    /// No targets for the watchdog's time: holding the last pose.
    Hold,
    /// Targets again after a hold: catching up.
    Resume,
    /// The sit-down finished and torque is off.
    Relaxed,
    /// The port failed during a write or a read (the cycle went on).
    PortError(String),
    /// The goal register of these joints could not be read (start-up, or back online): they
    /// start from their present positions.
    GoalUnread {
        /// The joints' indices.
        joints: Vec<usize>,
        /// The first error.
        error: String,
    },
}

/// Where a joint's goal started (at start-up, or when its servo came back online).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum GoalSource {
    /// The goal the servo held (torque on): its goal register as read.
    Held,
    /// Not found at start-up, in a restart (see [`Driver::start`]): nothing is written to it
    /// until it answers, and then it is taken up as any servo that comes back.
    Unseen,
    /// The servo's present position: torque off, or its goal register could not be read.
    #[default]
    Present,
}

/// The block read to take up a servo's goal: TORQUE_ENABLE (0x18) through GOAL_POSITION
/// (0x1E..0x1F), so that one read per servo says both whether it holds torque and what goal.
pub const HELD_BLOCK_LEN: u8 = reg::GOAL_POSITION + 2 - reg::TORQUE_ENABLE;

/// What one read of [`HELD_BLOCK_LEN`] said about a servo.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Held {
    /// Torque on, holding this goal.
    Goal(u16),
    /// Torque off: it holds nothing.
    TorqueOff,
    /// The read failed (or answered nonsense).
    Unread(String),
}

impl Held {
    fn from_reply(r: &Reply, max_tick: u16) -> Self {
        let goal = r.u16_at(usize::from(reg::GOAL_POSITION - reg::TORQUE_ENABLE));
        match r.u8_at(0) {
            0 => Held::TorqueOff,
            1 if goal <= max_tick => Held::Goal(goal),
            t => Held::Unread(format!(
                "torque enable {t}, goal {goal}: not a valid register"
            )),
        }
    }
}

/// Per-servo bookkeeping.
#[derive(Debug, Clone, Copy, Default)]
struct Joint {
    id: u8,
    online: bool,
    misses: u32,
    error: u8,
    /// Overload or overheating seen: the servo cut its torque (shutdown mask) until told again.
    torque_cut: bool,
    /// When the overload that holds the torque cut was first seen, or last retried, seconds.
    overload_since_s: Option<f64>,
    /// Torque retries of a latched overload since the servo was last healthy for
    /// [`OVERLOAD_RETRY_RESET_S`].
    overload_retries: u32,
    /// Since when the servo has read no error, seconds (resets the retries' back-off).
    healthy_since_s: Option<f64>,
    torque_on: bool,
    /// The goal last written to the servo (by the goal SYNC_WRITE, a take-up or a torque
    /// recovery), whether it answered since or not.
    written_goal: Option<u16>,
    /// [`Joint::written_goal`] at the servo's last answer: the last goal known to have reached
    /// it, what it holds once it stops answering.
    answered_goal: Option<u16>,
    goal: f64,
    target: u16,
    speed: u16,
    catching_up: bool,
    seen: bool,
}

/// The servo bus's behaviour over one [`ServoLink`].
#[derive(Debug)]
pub struct Driver<L: ServoLink> {
    bus: L,
    cfg: DriverConfig,
    timing: BusTiming,
    min_voltage_dv: u8,
    resume_voltage_dv: u8,
    joints: [Joint; JOINTS],
    labels: Vec<String>,
    limits: [[u16; 2]; JOINTS],
    rest_pose: [u16; JOINTS],
    states: ServoStates,
    phase: Phase,
    last_cycle_s: Option<f64>,
    /// Smoothed time between cycles while following, seconds: targets faster than `rate_hz`
    /// shrink the read budget with them.
    cycle_ema_s: f64,
    cursor: usize,
    retry_cursor: usize,
    error_cursor: usize,
    cycles: u64,
    low_cycles: u32,
    origin_ns: u64,
    /// The servo's speed limit over every goal written in a cycle (defence in depth: whatever the
    /// targets, no goal moves further than the servo can in the time since the last write).
    limiter: GoalLimiter<JOINTS>,
    /// The highest tick of the servo model.
    max_tick: u16,
    /// Where each joint's goal started at start-up.
    start_sources: [GoalSource; JOINTS],
    /// Events of the start-up, returned by the first cycle.
    pending: Vec<Event>,
}

/// The servos' speed limit from the robot description: `servo.model.saturation_deg_s` over the
/// size of a tick, goals nominally every `1 / rate_hz`.
pub fn slew_limit(robot: &RobotDescription, rate_hz: f64) -> SlewLimit {
    SlewLimit::from_deg(
        robot.servo.model.saturation_deg_s,
        robot.rad_per_tick().to_degrees(),
        1.0 / rate_hz.max(1.0),
        robot.servo.ticks.saturating_sub(1),
    )
}

/// The errors that stop a servo on the AX-12A's default shutdown mask.
const SHUTDOWN_BITS: u8 = servo_error::OVERLOAD | servo_error::OVERHEAT;

/// The first torque retry of a servo whose overload bit stays set after its alarm shutdown,
/// seconds after the overload was seen. Whether an AX-12A's overload bit clears by itself once the
/// joint is limp, or only when torque is enabled again, differs between manuals and firmware; the
/// bus recovers the servo either way: when the bit clears (at once), or by this retry.
pub const OVERLOAD_RETRY_FIRST_S: f64 = 1.0;
/// The retries' back-off doubles up to this, seconds: a joint pushing against something for
/// good is tried twice a minute, not hammered.
pub const OVERLOAD_RETRY_MAX_S: f64 = 30.0;
/// Error-free this long, a servo's retries start from the first delay again, seconds.
pub const OVERLOAD_RETRY_RESET_S: f64 = 10.0;

/// The wait before torque retry `retries + 1` of a latched overload, seconds.
pub fn overload_retry_delay_s(retries: u32) -> f64 {
    (OVERLOAD_RETRY_FIRST_S * 2f64.powi(retries.min(16) as i32)).min(OVERLOAD_RETRY_MAX_S)
}

/// Converts the load register (bit 10 = clockwise) into the signed contract value (+ = CCW).
pub fn signed_load(raw: u16) -> i16 {
    let magnitude = (raw & 0x3FF) as i16;
    if raw & 0x400 != 0 {
        -magnitude
    } else {
        magnitude
    }
}

impl<L: ServoLink> Driver<L> {
    /// Finds all 18 servos, checks model and voltage, configures them, enables torque holding
    /// each where it is: the goal it holds when its torque is on, else its present position (see
    /// the module docs). Fails naming each missing servo by its joint, except in a restart.
    ///
    /// A restart: some servos do not answer, but every one that answers holds torque. Only a bus
    /// that did not shut down leaves torque on (the sit-down turns it off, a brownout resets
    /// it), so the robot is standing on its servos and a servo that died under the last bus
    /// is still dead: refusing to start would leave the robot frozen on goals nobody updates,
    /// and take the whole set down with it. The bus goes on without the missing servos, offline
    /// ([`GoalSource::Unseen`]): no goal and no torque is written to them until they answer
    /// (their goal is unknown: a servo that still hears would be sent to tick 0), then each is
    /// taken up as a servo that came back, and its sit-down pose is where it was taken up. The
    /// gait takes the leg out on the offline servo as it did under the last bus.
    pub fn start(
        mut bus: L,
        robot: &RobotDescription,
        cfg: DriverConfig,
    ) -> Result<Self, StartError> {
        let ids = robot.servo_ids();
        let labels: Vec<String> = (0..JOINTS)
            .map(|j| format!("{} (ID {})", robot.joint_label(j), ids[j]))
            .collect();

        // 1. Return delay and status return level for this bus, first: a servo left at status
        //    return level 0 answers PING but not READ, and would look missing. A SYNC_WRITE is
        //    never answered, so this is safe on any bus.
        let delay = cfg.return_delay.unwrap_or_else(|| {
            timing::return_delay_register(match bus.transport() {
                Transport::Direct => bus.baud(),
                Transport::Arbotix => timing::RELAY_SERVO_BAUD,
            })
        });
        bus.write_byte_all(&ids, reg::RETURN_DELAY, delay)?;
        bus.write_byte_all(&ids, reg::STATUS_RETURN_LEVEL, timing::STATUS_RETURN_LEVEL)?;

        // 2. Everyone there, and the right model.
        let mut model = [None::<u16>; JOINTS];
        for _ in 0..cfg.start_attempts.max(1) {
            let missing: Vec<usize> = (0..JOINTS).filter(|j| model[*j].is_none()).collect();
            if missing.is_empty() {
                break;
            }
            match bus.transport() {
                Transport::Direct => {
                    for j in missing {
                        match bus.probe(ids[j]) {
                            Ok(m) => model[j] = Some(m),
                            Err(BusError::Io(e)) => return Err(BusError::Io(e).into()),
                            Err(_) => {}
                        }
                    }
                }
                Transport::Arbotix => {
                    let want: Vec<u8> = missing.iter().map(|j| ids[*j]).collect();
                    bus.read_each(&want, reg::MODEL_NUMBER, 2, &mut |i, r| {
                        if let Ok(r) = r {
                            model[missing[i]] = Some(r.u16_at(0));
                        }
                        true
                    })?;
                }
            }
        }
        // A servo missing is named below, after the state reads (one that answered the probe
        // may still not answer those).
        for j in 0..JOINTS {
            let Some(m) = model[j] else { continue };
            if m != robot.servo.model_number {
                return Err(StartError::WrongModel {
                    joint: robot.joint_label(j),
                    id: ids[j],
                    model: m,
                    expected: robot.servo.model_number,
                });
            }
        }

        let timing = BusTiming::new(bus.transport(), bus.baud(), delay);
        let mut d = Self {
            bus,
            timing,
            min_voltage_dv: (robot.servo.min_voltage_v * 10.0).round().clamp(0.0, 255.0) as u8,
            resume_voltage_dv: (robot.servo.resume_voltage_v * 10.0)
                .round()
                .clamp(0.0, 255.0) as u8,
            joints: [Joint::default(); JOINTS],
            labels,
            limits: std::array::from_fn(|j| robot.tick_limits(j / 3, j % 3)),
            rest_pose: [0; JOINTS],
            states: ServoStates::default(),
            phase: Phase::Waiting,
            last_cycle_s: None,
            cycle_ema_s: 1.0 / cfg.rate_hz.max(1.0),
            cursor: 0,
            retry_cursor: 0,
            error_cursor: 0,
            cycles: 0,
            low_cycles: 0,
            origin_ns: 0,
            limiter: GoalLimiter::new(slew_limit(robot, cfg.rate_hz), [0; JOINTS]),
            max_tick: robot.servo.ticks.saturating_sub(1),
            start_sources: [GoalSource::Present; JOINTS],
            pending: Vec::new(),
            cfg,
        };
        for (j, joint) in d.joints.iter_mut().enumerate() {
            joint.id = ids[j];
        }

        // 3. The present pose and the supply, from every servo found.
        for _ in 0..d.cfg.start_attempts.max(1) {
            let want: Vec<usize> = (0..JOINTS)
                .filter(|j| model[*j].is_some() && !d.joints[*j].seen)
                .collect();
            if want.is_empty() {
                break;
            }
            d.read_states(&want, None)?;
        }
        let unseen: Vec<usize> = (0..JOINTS).filter(|j| !d.joints[*j].seen).collect();
        let missing =
            |d: &Self| StartError::Missing(unseen.iter().map(|j| d.labels[*j].clone()).collect());
        if unseen.len() == JOINTS {
            return Err(missing(&d));
        }
        let (low_j, low_dv) = (0..JOINTS)
            .filter(|j| d.joints[*j].seen)
            .map(|j| (j, d.states.voltage_dv[j]))
            .min_by_key(|(_, v)| *v)
            .unwrap_or((0, 0));
        if low_dv < d.min_voltage_dv {
            return Err(StartError::LowVoltage {
                joint: robot.joint_label(low_j),
                volts: f64::from(low_dv) / 10.0,
                min_v: robot.servo.min_voltage_v,
            });
        }

        // 4. Each goal where its servo is: the goal it holds when its torque is on (a restarted
        //    bus goes on from what the servos were told, not from where they sag under load),
        //    else its present position; then torque on: nothing moves. One read per servo.
        //    A failed read is tried again, as the probe and the state reads are (a late answer
        //    on a loaded host or a noisy line would otherwise cost that joint its sag).
        let mut held = vec![Held::Unread("not read".into()); JOINTS];
        for _ in 0..d.cfg.start_attempts.max(1) {
            let want: Vec<usize> = (0..JOINTS)
                .filter(|j| d.joints[*j].seen && matches!(held[*j], Held::Unread(_)))
                .collect();
            if want.is_empty() {
                break;
            }
            for (j, h) in want.iter().zip(d.read_held(&want)) {
                held[*j] = h;
            }
        }
        // A servo missing is only gone on from in a restart (see above).
        let restart = (0..JOINTS)
            .filter(|j| d.joints[*j].seen)
            .all(|j| matches!(held[j], Held::Goal(_)));
        if !unseen.is_empty() && !restart {
            return Err(missing(&d));
        }
        let mut unread = Vec::new();
        let mut first_error = None;
        for (j, h) in held.into_iter().enumerate() {
            if !d.joints[j].seen {
                d.start_sources[j] = GoalSource::Unseen;
                d.pending.push(Event::Offline(j));
                continue;
            }
            if let Held::Unread(e) = &h {
                unread.push(j);
                first_error.get_or_insert_with(|| e.clone());
            }
            let (start, source) = d.take_up(j, &h);
            d.start_sources[j] = source;
            d.rest_pose[j] = start;
            d.joints[j].target = start;
            d.joints[j].online = true;
        }
        if let Some(error) = first_error {
            d.pending.push(Event::GoalUnread {
                joints: unread,
                error,
            });
        }
        d.write_goals()?;
        d.set_torque_all(true)?;
        Ok(d)
    }

    /// Where each joint's goal started at start-up: the goal its servo held, or its present
    /// position; for a servo missing at a restart's start-up, [`GoalSource::Unseen`] until it
    /// first answers, then where it was taken up from.
    pub fn start_sources(&self) -> [GoalSource; JOINTS] {
        self.start_sources
    }

    /// The current phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// The bus's timing model.
    pub fn timing(&self) -> BusTiming {
        self.timing
    }

    /// The line counters.
    pub fn counters(&self) -> BusCounters {
        self.bus.counters()
    }

    /// The pose found at start-up (the goals held, else the present positions), which the
    /// sit-down returns to.
    pub fn rest_pose(&self) -> [u16; JOINTS] {
        self.rest_pose
    }

    /// The goals sent last, ticks.
    pub fn goals(&self) -> [u16; JOINTS] {
        let mut g = [0; JOINTS];
        for (j, joint) in self.joints.iter().enumerate() {
            g[j] = joint.goal.round() as u16;
        }
        g
    }

    /// "LF femur (ID 3)" for joint `index`.
    pub fn label(&self, index: usize) -> &str {
        self.labels.get(index).map_or("?", String::as_str)
    }

    /// The link, for tests and tools.
    pub fn bus_mut(&mut self) -> &mut L {
        &mut self.bus
    }

    /// New targets arrived. Returns [`Event::Resume`] when they end a hold.
    pub fn set_targets(&mut self, t: &JointTargets) -> Option<Event> {
        let resumed = match self.phase {
            Phase::Waiting | Phase::Holding => {
                let was_holding = self.phase == Phase::Holding;
                self.phase = Phase::Following;
                for j in &mut self.joints {
                    j.catching_up = true;
                }
                was_holding
            }
            Phase::Following => false,
            // Sitting or relaxed: targets are not followed until the cause is gone.
            Phase::Sitting(_) | Phase::Relaxed(_) => return None,
        };
        self.origin_ns = hexapod_types::time::carried_origin(&t.header);
        for (j, joint) in self.joints.iter_mut().enumerate() {
            // The IK clamps already; this is the last line of defence for the hardware.
            let [lo, hi] = self.limits[j];
            joint.target = t.goal_ticks[j].clamp(lo.min(hi), hi.max(lo));
            joint.speed = t.moving_speed[j].min(1023);
        }
        resumed.then_some(Event::Resume)
    }

    /// The watchdog expired: hold the last pose. Returns [`Event::Hold`] when this starts a hold.
    pub fn watchdog_expired(&mut self) -> Option<Event> {
        if self.phase != Phase::Following {
            return None;
        }
        self.phase = Phase::Holding;
        for j in self.joints.iter_mut().filter(|j| j.seen) {
            j.target = j.goal.round() as u16;
        }
        Some(Event::Hold)
    }

    /// Starts the shutdown: sit down, then relax. Drive with [`Driver::cycle`] until
    /// [`Driver::is_relaxed`].
    pub fn sit_down(&mut self) {
        if !matches!(self.phase, Phase::Relaxed(_)) {
            self.phase = Phase::Sitting(SitReason::Shutdown);
        }
    }

    /// True once torque is off.
    pub fn is_relaxed(&self) -> bool {
        matches!(self.phase, Phase::Relaxed(_))
    }

    /// Turns torque off at once (the end of a shutdown, or a sit that took too long).
    pub fn relax_now(&mut self) -> Result<(), BusError> {
        let reason = match self.phase {
            Phase::Sitting(r) | Phase::Relaxed(r) => r,
            _ => SitReason::Shutdown,
        };
        self.phase = Phase::Relaxed(reason);
        self.set_torque_all(false)
    }

    /// One bus cycle at time `now_s`: goals out, states in. See the module docs.
    pub fn cycle(&mut self, now_s: f64) -> (ServoStates, Vec<Event>) {
        let dt = match self.last_cycle_s {
            Some(t) => (now_s - t).clamp(0.0, 0.1),
            None => 1.0 / self.cfg.rate_hz.max(1.0),
        };
        self.last_cycle_s = Some(now_s);
        self.cycles += 1;
        if self.phase == Phase::Following && dt > 0.0 {
            self.cycle_ema_s = 0.9 * self.cycle_ema_s + 0.1 * dt;
        }
        // The start-up's events come out with the first cycle's.
        let mut events = std::mem::take(&mut self.pending);

        self.advance_goals(now_s, dt, &mut events);
        if !matches!(self.phase, Phase::Relaxed(_))
            && let Err(e) = self.write_goals()
        {
            events.push(Event::PortError(e.to_string()));
        }

        let (chosen, retries) = self.choose_reads();
        let online = self.joints.iter().filter(|j| j.online).count();
        let before: Vec<(bool, u8)> = self.joints.iter().map(|j| (j.online, j.error)).collect();
        match self.read_states(&chosen, Some(self.cfg.max_timeouts_per_cycle.max(1))) {
            // The round-robin goes on from the first servo not read, so a cut cycle starves nobody.
            Ok(attempted) if online > 0 => {
                self.cursor = (self.cursor + attempted.saturating_sub(retries)) % online;
            }
            Ok(_) => {}
            Err(e) => events.push(Event::PortError(e.to_string())),
        }
        if self.bus.transport() == Transport::Arbotix {
            self.poll_error_bits();
        }
        for (j, (was_online, was_error)) in before.into_iter().enumerate() {
            self.after_read(j, was_online, was_error, &mut events);
            self.retry_overload(j, now_s, &mut events);
        }
        self.check_voltage(&mut events);

        self.states.header.origin_ns = self.origin_ns;
        for (j, joint) in self.joints.iter().enumerate() {
            self.states.online[j] = u8::from(joint.online);
            self.states.error_bits[j] = joint.error;
            self.states.torque_enabled[j] = u8::from(joint.torque_on && !joint.torque_cut);
        }
        (self.states, events)
    }

    fn advance_goals(&mut self, now_s: f64, dt: f64, events: &mut Vec<Event>) {
        match self.phase {
            Phase::Waiting | Phase::Relaxed(_) => {}
            Phase::Following | Phase::Holding => {
                let step = self.cfg.catch_up_ticks_s * dt;
                let max_step = self.cfg.max_step_ticks;
                // a servo never seen has no goal to move: it is taken up where it answers
                for j in self.joints.iter_mut().filter(|j| j.seen) {
                    let target = f64::from(j.target);
                    if (target - j.goal).abs() > max_step {
                        j.catching_up = true;
                    }
                    if j.catching_up {
                        j.goal = toward(j.goal, target, step);
                        if (j.goal - target).abs() < 0.5 {
                            j.catching_up = false;
                        }
                    } else {
                        j.goal = target;
                    }
                }
                self.limit_goals(now_s);
            }
            Phase::Sitting(reason) => {
                let step = self.cfg.sit_ticks_s * dt;
                for (j, joint) in self.joints.iter_mut().enumerate().filter(|(_, j)| j.seen) {
                    joint.goal = toward(joint.goal, f64::from(self.rest_pose[j]), step);
                    joint.catching_up = true;
                }
                self.limit_goals(now_s);
                let done = self.joints.iter().zip(self.rest_pose).all(|(joint, rest)| {
                    (joint.goal - f64::from(rest)).abs() < 0.5 || !joint.online
                });
                if done {
                    // Write the final goals before letting go.
                    let _ = self.write_goals();
                    self.phase = Phase::Relaxed(reason);
                    match self.set_torque_all(false) {
                        Ok(()) => events.push(Event::Relaxed),
                        Err(e) => events.push(Event::PortError(e.to_string())),
                    }
                }
            }
        }
    }

    /// Bounds this cycle's goals by the servos' speed since the last write ([`SlewLimit`]); a
    /// goal cut short goes on from where it was cut.
    fn limit_goals(&mut self, now_s: f64) {
        let wanted: [u16; JOINTS] = std::array::from_fn(|j| write_tick(self.joints[j].goal));
        let allowed = self.limiter.limit(now_s, &wanted);
        for (joint, (w, a)) in self.joints.iter_mut().zip(wanted.into_iter().zip(allowed)) {
            if w != a {
                joint.goal = f64::from(a);
            }
        }
    }

    /// Joint `j`'s goal is set to `tick`: the speed limit goes on from there.
    fn goal_from(&mut self, j: usize, tick: u16) {
        self.joints[j].goal = f64::from(tick);
        self.limiter.reset(j, tick);
    }

    /// Joint `j`'s goal is set to where the servo is (torque restored after it was cut or turned
    /// off: it held nothing, so where it stands is where it is).
    fn goal_at_present(&mut self, j: usize) {
        self.goal_from(j, self.states.present_ticks[j]);
    }

    /// Joint `j`'s goal from what a read of its held block said: the goal it holds (also
    /// published as its goal register until the first write), else its present position.
    fn take_up(&mut self, j: usize, held: &Held) -> (u16, GoalSource) {
        match held {
            Held::Goal(g) => {
                self.goal_from(j, *g);
                self.states.goal_ticks[j] = *g;
                // what it holds is the goal it took last
                self.joints[j].written_goal = Some(*g);
                (*g, GoalSource::Held)
            }
            Held::TorqueOff | Held::Unread(_) => {
                self.goal_at_present(j);
                (self.states.present_ticks[j], GoalSource::Present)
            }
        }
    }

    /// Reads torque enable and goal of each of `chosen` (one read each; one SYNC_READ through
    /// the relay). A failed read, or a port error, is [`Held::Unread`]: never fatal.
    fn read_held(&mut self, chosen: &[usize]) -> Vec<Held> {
        let ids: Vec<u8> = chosen.iter().map(|j| self.joints[*j].id).collect();
        let max_tick = self.max_tick;
        let mut held = vec![Held::Unread("not read".into()); chosen.len()];
        let r = self
            .bus
            .read_each(&ids, reg::TORQUE_ENABLE, HELD_BLOCK_LEN, &mut |k, r| {
                if let Some(h) = held.get_mut(k) {
                    *h = match r {
                        Ok(r) => Held::from_reply(&r, max_tick),
                        Err(e) => Held::Unread(e.to_string()),
                    };
                }
                true
            });
        if let Err(e) = r {
            for h in &mut held {
                if let Held::Unread(text) = h {
                    *text = e.to_string();
                }
            }
        }
        held
    }

    /// Sends every joint's goal in one SYNC_WRITE; once sent, the goals of the servos that
    /// answer are what [`ServoStates::goal_ticks`] carries (an offline servo's stays the last
    /// one it was known to take: the goal written before its last answer).
    fn write_goals(&mut self) -> Result<(), BusError> {
        let with_speed = self.phase == Phase::Following
            && self.joints.iter().any(|j| j.speed != 0 && !j.catching_up);
        // A servo never seen has no known goal: writing one would send it to tick 0.
        let goals: Vec<(u8, u16, u16)> = self
            .joints
            .iter()
            .filter(|j| j.seen)
            .map(|j| {
                let g = write_tick(j.goal);
                // A catching-up joint moves at the rate of its goal, not a commanded speed.
                let s = if j.catching_up { 0 } else { j.speed };
                (j.id, g, s)
            })
            .collect();
        self.bus.write_goals(&goals, with_speed)?;
        let seen = self.joints.iter_mut().enumerate().filter(|(_, j)| j.seen);
        for ((j, joint), (_, g, _)) in seen.zip(goals) {
            joint.written_goal = Some(g);
            if joint.online {
                self.states.goal_ticks[j] = g;
            }
        }
        Ok(())
    }

    /// Torque on for every servo seen (one never seen would hold its stale goal register), off
    /// for all.
    fn set_torque_all(&mut self, on: bool) -> Result<(), BusError> {
        let ids: Vec<u8> = self
            .joints
            .iter()
            .filter(|j| j.seen || !on)
            .map(|j| j.id)
            .collect();
        self.bus
            .write_byte_all(&ids, reg::TORQUE_ENABLE, u8::from(on))?;
        for j in self.joints.iter_mut().filter(|j| j.seen || !on) {
            j.torque_on = on;
        }
        Ok(())
    }

    /// Which joints to read this cycle: online ones round-robin within the budget, plus at most
    /// one offline one whose retry is due (a silent servo costs a whole reply timeout).
    fn choose_reads(&mut self) -> (Vec<usize>, usize) {
        let period_us = 1e6 * self.cycle_ema_s.min(1.0 / self.cfg.rate_hz.max(1.0));
        let mut budget =
            timing::read_budget_us(&self.timing, period_us, JOINTS, self.cfg.margin_us);
        if self.bus.transport() == Transport::Arbotix {
            budget -= self.timing.read_us_single(1);
        }
        let mut chosen = Vec::with_capacity(JOINTS);
        let offline: Vec<usize> = (0..JOINTS).filter(|j| !self.joints[*j].online).collect();
        let retry_due = self
            .cycles
            .is_multiple_of(u64::from(self.cfg.retry_every.max(1)));
        if retry_due && !offline.is_empty() {
            let j = offline[self.retry_cursor % offline.len()];
            self.retry_cursor = self.retry_cursor.wrapping_add(1);
            chosen.push(j);
            budget -= match self.bus.transport() {
                Transport::Direct => self.bus.reply_timeout().as_secs_f64() * 1e6,
                Transport::Arbotix => timing::RELAY_SILENT_SERVO_US,
            };
        }
        let retries = chosen.len();
        let online: Vec<usize> = (0..JOINTS).filter(|j| self.joints[*j].online).collect();
        if online.is_empty() {
            return (chosen, retries);
        }
        let n = self
            .timing
            .servos_readable_in(budget, STATE_BLOCK_LEN, online.len())
            .max(1);
        let start = self.cursor % online.len();
        for k in 0..n {
            chosen.push(online[(start + k) % online.len()]);
        }
        (chosen, retries)
    }

    /// Reads the state block of `chosen`. Direct, the reads stop after `max_timeouts` silent
    /// servos, so a bus that died costs a cycle at most that many reply timeouts (the rest are
    /// read in later cycles, round-robin).
    fn read_states(
        &mut self,
        chosen: &[usize],
        max_timeouts: Option<u32>,
    ) -> Result<usize, BusError> {
        if chosen.is_empty() {
            return Ok(0);
        }
        let ids: Vec<u8> = chosen.iter().map(|j| self.joints[*j].id).collect();
        let mut results: Vec<(usize, Option<Reply>)> = Vec::with_capacity(chosen.len());
        let mut timeouts = 0;
        self.bus
            .read_each(&ids, reg::PRESENT_POSITION, STATE_BLOCK_LEN, &mut |k, r| {
                if matches!(r, Err(BusError::Timeout { .. })) {
                    timeouts += 1;
                }
                results.push((chosen[k], r.ok()));
                max_timeouts.is_none_or(|m| timeouts < m)
            })?;
        let attempted = results.len();
        for (j, r) in results {
            let joint = &mut self.joints[j];
            match r {
                Some(r) => {
                    joint.seen = true;
                    joint.misses = 0;
                    joint.answered_goal = joint.written_goal;
                    if self.bus.transport() == Transport::Direct {
                        joint.error = r.error;
                    }
                    self.states.present_ticks[j] = r.u16_at(0);
                    self.states.load[j] = signed_load(r.u16_at(4));
                    self.states.voltage_dv[j] = r.u8_at(6);
                    self.states.temperature_c[j] = r.u8_at(7);
                }
                None => joint.misses += 1,
            }
        }
        Ok(attempted)
    }

    /// Through the relay, SYNC_READ carries no error bits: read one servo's error byte per cycle
    /// with a plain READ (relayed with the servo's status); `choose_reads` keeps its
    /// bus time free.
    fn poll_error_bits(&mut self) {
        let online: Vec<usize> = (0..JOINTS).filter(|j| self.joints[*j].online).collect();
        if online.is_empty() {
            return;
        }
        let j = online[self.error_cursor % online.len()];
        self.error_cursor = self.error_cursor.wrapping_add(1);
        if let Ok(r) = self.bus.read(self.joints[j].id, reg::PRESENT_VOLTAGE, 1) {
            self.joints[j].error = r.error;
        }
    }

    fn after_read(&mut self, j: usize, was_online: bool, was_error: u8, events: &mut Vec<Event>) {
        let offline_after = self.cfg.offline_after.max(1);
        let joint = self.joints[j];
        if was_online && joint.misses >= offline_after {
            self.joints[j].online = false;
            // the goals written since its last answer may never have reached it (directly
            // `offline_after` of them; through the ArbotiX, which reads a few servos a cycle in
            // turn, more): it holds the one before (a gait parking the leg plans on it)
            if let Some(g) = joint.answered_goal {
                self.states.goal_ticks[j] = g;
            }
            events.push(Event::Offline(j));
            return;
        }
        if !was_online && joint.misses == 0 && joint.seen {
            // It answered: take up the goal it holds if its torque is on (it only stopped
            // answering, and holds what was written to it: its present position is its sag),
            // else (it reset, torque off) its present position; then torque on, so it does not
            // jump. One read, only when a servo comes back.
            self.joints[j].online = true;
            let held = self.read_held(&[j]).pop().unwrap_or(Held::TorqueOff);
            if let Held::Unread(error) = &held {
                events.push(Event::GoalUnread {
                    joints: vec![j],
                    error: error.clone(),
                });
            }
            let (start, source) = self.take_up(j, &held);
            if self.start_sources[j] == GoalSource::Unseen {
                self.start_sources[j] = source;
                self.rest_pose[j] = start;
                // not following targets (a hold, waiting): it holds where it answered, not a
                // target it never had
                if self.phase != Phase::Following {
                    self.joints[j].target = start;
                }
            }
            self.joints[j].catching_up = true;
            if self.torque_wanted() {
                self.restore_torque(j, events);
            }
            events.push(Event::Online(j));
        }
        let now = self.joints[j].error;
        if now & !was_error != 0 {
            events.push(Event::ErrorBits(j, now));
        }
        if now & SHUTDOWN_BITS != 0 {
            self.joints[j].torque_cut = true;
        }
        if was_error != 0 && now == 0 {
            if self.joints[j].torque_cut && self.torque_wanted() {
                // The AX-12A set its torque limit to 0: restore it, then enable torque, from
                // the present pose. Not from its goal register: limp, it held nothing, and its
                // torque enable still reads 1, so a read would wrongly say it holds its goal.
                self.goal_at_present(j);
                self.joints[j].catching_up = true;
                self.restore_torque(j, events);
            }
            self.joints[j].torque_cut = false;
            events.push(Event::ErrorCleared(j));
        }
    }

    /// A servo whose torque an overload cut and whose overload bit stays set gets its torque
    /// back from where it stands after [`overload_retry_delay_s`]; not while overheating (that
    /// bit clears by itself as it cools, and then the servo is recovered as any other), not while
    /// the bus relaxes the robot.
    fn retry_overload(&mut self, j: usize, now_s: f64, events: &mut Vec<Event>) {
        let wanted = self.torque_wanted();
        let joint = &mut self.joints[j];
        if joint.error == 0 {
            let since = *joint.healthy_since_s.get_or_insert(now_s);
            if now_s - since >= OVERLOAD_RETRY_RESET_S {
                joint.overload_retries = 0;
            }
            joint.overload_since_s = None;
            return;
        }
        joint.healthy_since_s = None;
        let latched = joint.online
            && joint.torque_cut
            && joint.error & servo_error::OVERLOAD != 0
            && joint.error & servo_error::OVERHEAT == 0;
        if !latched {
            joint.overload_since_s = None;
            return;
        }
        let since = *joint.overload_since_s.get_or_insert(now_s);
        let waited = now_s - since;
        if waited < overload_retry_delay_s(joint.overload_retries) || !wanted {
            return;
        }
        joint.overload_retries = joint.overload_retries.saturating_add(1);
        joint.overload_since_s = Some(now_s);
        self.goal_at_present(j);
        self.joints[j].catching_up = true;
        self.restore_torque(j, events);
        events.push(Event::OverloadRetry(j, waited));
    }

    fn torque_wanted(&self) -> bool {
        !matches!(self.phase, Phase::Relaxed(_))
    }

    fn restore_torque(&mut self, j: usize, events: &mut Vec<Event>) {
        let id = self.joints[j].id;
        let goal = write_tick(self.joints[j].goal);
        let r = self
            .bus
            .write(id, reg::GOAL_POSITION, &goal.to_le_bytes())
            .inspect(|()| {
                self.states.goal_ticks[j] = goal;
                self.joints[j].written_goal = Some(goal);
            })
            .and_then(|()| {
                self.bus
                    .write(id, reg::TORQUE_LIMIT, &1023u16.to_le_bytes())
            })
            .and_then(|()| self.bus.write(id, reg::TORQUE_ENABLE, &[1]));
        match r {
            Ok(()) => {
                self.joints[j].torque_on = true;
                self.joints[j].torque_cut = false;
            }
            Err(e) => events.push(Event::PortError(format!("{}: {e}", self.labels[j]))),
        }
    }

    fn check_voltage(&mut self, events: &mut Vec<Event>) {
        let mut v: Vec<u8> = (0..JOINTS)
            .filter(|j| self.joints[*j].online)
            .map(|j| self.states.voltage_dv[j])
            .collect();
        if v.is_empty() {
            return;
        }
        v.sort_unstable();
        let median = v[v.len() / 2];
        match self.phase {
            Phase::Relaxed(SitReason::LowVoltage) => {
                if median >= self.resume_voltage_dv {
                    self.low_cycles = 0;
                    // Torque was off: the servos held nothing, so where they stand is where
                    // they are (their goal registers are the sit-down's last goals).
                    for j in 0..JOINTS {
                        self.goal_at_present(j);
                        self.joints[j].target = self.states.present_ticks[j];
                        self.joints[j].catching_up = true;
                    }
                    self.phase = Phase::Waiting;
                    let r = self.write_goals().and_then(|()| self.set_torque_all(true));
                    if let Err(e) = r {
                        events.push(Event::PortError(e.to_string()));
                    }
                    events.push(Event::VoltageRecovered(f64::from(median) / 10.0));
                }
            }
            Phase::Sitting(_) | Phase::Relaxed(SitReason::Shutdown) => {}
            _ => {
                if median < self.min_voltage_dv {
                    self.low_cycles += 1;
                } else {
                    self.low_cycles = 0;
                }
                if self.low_cycles >= self.cfg.low_voltage_cycles.max(1) {
                    self.phase = Phase::Sitting(SitReason::LowVoltage);
                    events.push(Event::LowVoltage(f64::from(median) / 10.0));
                }
            }
        }
    }

    /// A line of text for an event, naming the joint.
    pub fn describe(&self, e: &Event) -> String {
        match e {
            Event::Offline(j) => format!(
                "{} stopped answering: marked offline, retrying",
                self.label(*j)
            ),
            Event::Online(j) => format!("{} answers again", self.label(*j)),
            Event::ErrorBits(j, bits) => {
                format!(
                    "{} reports {}",
                    self.label(*j),
                    servo_error::describe(*bits)
                )
            }
            Event::ErrorCleared(j) => format!("{} error cleared", self.label(*j)),
            Event::OverloadRetry(j, s) => format!(
                "{} still reports overload {s:.1} s after its torque was cut: torque on again \
                 where it stands",
                self.label(*j)
            ),
            Event::LowVoltage(v) => format!("supply {v:.1} V is low: sitting down, then relaxing"),
            Event::VoltageRecovered(v) => format!("supply {v:.1} V recovered: torque on"),
            Event::Hold => "no joint targets: holding the last pose".into(),
            Event::Resume => "joint targets again: catching up".into(),
            Event::Relaxed => "sat down, torque off".into(),
            Event::PortError(t) => format!("serial port error: {t}"),
            Event::GoalUnread { joints, error } => {
                let names: Vec<&str> = joints.iter().map(|j| self.label(*j)).collect();
                format!(
                    "goal register of {} not read ({error}): taken from the present position",
                    names.join(", ")
                )
            }
        }
    }
}

fn toward(from: f64, to: f64, step: f64) -> f64 {
    if (to - from).abs() <= step {
        to
    } else {
        from + step.copysign(to - from)
    }
}

/// The register value of a goal.
fn write_tick(goal: f64) -> u16 {
    goal.round().clamp(0.0, 1023.0) as u16
}

/// The watchdog time: no targets for this long holds the last pose.
pub const WATCHDOG: Duration = Duration::from_millis(250);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn load_sign_follows_bit_10() {
        assert_eq!(signed_load(300), 300);
        assert_eq!(signed_load(0x400 | 300), -300);
        assert_eq!(signed_load(0x7FF), -1023);
    }

    #[test]
    fn toward_never_overshoots() {
        assert_eq!(toward(0.0, 10.0, 3.0), 3.0);
        assert_eq!(toward(9.0, 10.0, 3.0), 10.0);
        assert_eq!(toward(10.0, 0.0, 4.0), 6.0);
    }
}
