//! The gait process's whole behaviour as one event-driven core: [`GaitCore::handle`] takes an
//! [`Event`] (a motion command or an IMU sample with its arrival time, the command deadline, a
//! control tick with its time) and returns an [`Output`] (the foot targets to publish with the
//! origin to carry, and the [`Notice`]s to report as faults). No clock, no I/O, no iceoryx2: the
//! `hexapod-gait` binary turns its WaitSet wake-ups into events, the in-process harness and the
//! equivalence test of the `tests` crate feed the same events from a simulated clock or a
//! recording, so all three run these rules and no copy of them exists.
//!
//! The rules (each pinned by a unit test below):
//! - **Stale command**: a command older than [`COMMAND_TIMEOUT_NS`] (500 ms) at a tick, or a
//!   missed command deadline ([`Event::CommandDeadline`]) since the last command, means the source
//!   is gone: the tick runs [`MotionCommand::to_stop`] of the last command (its mode kept), until a
//!   new command arrives. Said once per silence ([`Notice::CommandStale`]). Before any command the
//!   tick runs [`MotionCommand::stop`]. A command exactly 500 ms old still counts.
//! - **IMU age**: the latest IMU sample is used while it is at most [`IMU_TIMEOUT_NS`] (200 ms)
//!   old at the tick; older, the gait balances on nothing new (it keeps its estimate).
//! - **Origin**: the targets carry [`carried_origin`] of the command they were computed from (the
//!   stale command's too, so a log shows which input the stop followed); 0 before any command.
//! - **Reports**: an unknown mode value is said once per value, a non-finite command once per
//!   burst ([`Notice::UnknownMode`], [`Notice::UnknownGait`], [`Notice::UnknownLeg`],
//!   [`Notice::NonFiniteCommand`]); the counts are in
//!   [`crate::GaitStats`].
//! - **Late ticks**: every tick is one control period of motion, whatever time passed since the
//!   previous one. The gait's every bound is per period (the most a joint may turn, a swing's
//!   periods, the acceleration limits), so integrating a longer real interval would let a foot
//!   jump further than the servos can follow, and catching up with extra steps would do the same
//!   in a burst. A tick later than [`LATE_TICK_PERIODS`] periods after the previous one is
//!   counted ([`CoreStats::late_ticks`], and the periods it skipped in
//!   [`CoreStats::missed_periods`]): the robot then walks slower than commanded in real time,
//!   never faster than its servos. The tick's time still decides the command's and the IMU
//!   sample's age, so a late tick sees a stale command as stale.
//! - **Start from the legs** ([`Event::ServoStates`]): until the gait has started, its ticks
//!   publish nothing; the first servo states that tell every leg (each servo online, or silent
//!   with the reading the bus kept from before) start it from the feet they give (servo by
//!   servo, the goal it holds when the states carry it and its torque is on, else its present
//!   position, `ServoStates::held_ticks`; the shared forward kinematics,
//!   [`KinematicChain::feet_from_ticks`]), taken up
//!   by [`Gait::take_up`] (the body height from the feet's mean depth, then the feet settled
//!   and stepped to the stance within the per-period joint bound; a pose within the servos'
//!   compliance of the gait's own is kept as it is). With no such states
//!   [`STARTUP_WAIT_NS`] (500 ms) after the first tick, the gait starts from its default stance
//!   and says so once ([`Notice::StartedWithoutServoStates`]). [`GaitCore::on_tick`], for a
//!   caller without servo states (the in-process harness), starts from the default stance at
//!   once.
//! - **Hold while the servos are silent**: once servo states have come, a tick more than
//!   [`SERVO_STATES_TIMEOUT_NS`] (100 ms, five periods at the default 50 Hz) after the latest
//!   one holds: it publishes the last targets again with [`feet_flags::HOLDING`] (the body's
//!   motion set to zero, no walking on blind), said once per silence
//!   ([`Notice::ServoStatesSilent`]); when the last states carried the servos' goals (of every
//!   leg but a failed one: its targets are the gait's own, `legs_holding`), the hold
//!   goes back to the gait's state of those targets first (it holds what the servos hold, not
//!   the periods it walked on blind). The first servo states after the silence end the hold;
//!   when they tell every leg, the gait resumes from where they say the feet are (the same take-up as
//!   at the start), unless they carry the goals the servos hold: a plant or bus that died (or
//!   starved) while the gait walked on for the timeout holds targets some periods old, so the
//!   gait goes back to its own state of those targets when one of the last [`REWIND_S`]
//!   (0.3 s) is within [`START_TOLERANCE_RAD`] of them ([`Gait::restore`]), and walks on from
//!   exactly what the servos hold; goals within [`RESUME_TOLERANCE_RAD`] (30 degrees) of its
//!   targets but none of its states go on with its own state; only further off does it take
//!   them up (taking up an old pose mid-swing settles it onto the plane: a measured 81-tick goal
//!   step after a plant's restart). The timeout is a time, not a count of the gait's periods: the states come at
//!   the bus's rate, whatever the gait's.
//! - **Hold while the ik is silent** ([`Event::Joints`]): the servo states keep coming from the
//!   bus when the ik between them is dead, so they cannot tell. The ik answers each foot target
//!   within a millisecond; once it has answered, a tick at which published targets have gone
//!   unanswered for more than [`JOINTS_ANSWER_NS`] (10 ms: at rates under 100 Hz, any target
//!   still unanswered at the next tick) holds the same way ([`Notice::JointsSilent`], once per
//!   silence). The gait walks on blind for at most that long, so the first joint targets of a
//!   restarted ik are no further from the servos' goals than one ordinary period (or 10 ms) of
//!   motion; an ik merely late by a period costs one paused period ([`Gait::pause`]: the
//!   targets again, the gait's own motion kept for the next period). The held targets keep being
//!   published, a restarted ik answers them, and its first answer ends the hold; the gait's own
//!   state never moved, so nothing is taken up.

use std::fmt;

use hexapod_types::chain::KinematicChain;
use hexapod_types::time::carried_origin;
use hexapod_types::{
    FootTargets, ImuSample, LEGS, MotionCommand, Odometry, ServoStates, feet_flags, imu_status,
    odometry_flags, phase,
};

use std::collections::VecDeque;

use crate::closed_loop::Corrector;
use crate::gait::{Gait, GaitState, GaitStats, START_TOLERANCE_RAD, dist3};
use crate::odometry::{Estimator, Increment, TickInput};

/// A command older than this at a tick means its source is gone: stop, nanoseconds.
pub const COMMAND_TIMEOUT_NS: u64 = 500_000_000;
/// An IMU sample older than this at a tick is not used for balancing, nanoseconds.
pub const IMU_TIMEOUT_NS: u64 = 200_000_000;
/// A tick that comes more than this many control periods after the previous one is late.
pub const LATE_TICK_PERIODS: f64 = 1.5;
/// How long after its first tick the gait waits for servo states before it starts from its
/// default stance, nanoseconds.
pub const STARTUP_WAIT_NS: u64 = 500_000_000;
/// Servo states older than this at a tick (after they had been coming) mean the servos' bus or
/// the plant is down: the gait holds, nanoseconds.
pub const SERVO_STATES_TIMEOUT_NS: u64 = 100_000_000;
/// Published foot targets unanswered by joint targets for longer than this at a tick (once the
/// ik has answered) mean the ik is down: the gait holds, nanoseconds.
pub const JOINTS_ANSWER_NS: u64 = 10_000_000;
/// After a hold for silent servo states, states whose goals put every joint within this angle
/// of the gait's own targets (and none of its kept states) mean the servos hold roughly what the
/// gait sent: a plant resumed from a snapshot written a few periods before it died, its goals
/// then slewing towards the gait's held targets (a measured 63 ticks, 18 degrees, behind), and
/// the gait goes on with its own state, the servos' goal limit closing the rest, rad (30
/// degrees, 102 AX-12A ticks). Further off (a world reset, a bus that sat the robot down), it
/// takes the pose up.
pub const RESUME_TOLERANCE_RAD: f64 = 30.0 * std::f64::consts::PI / 180.0;
/// How far back the core keeps the gait's states to go back to, seconds: the servo states'
/// timeout and then some, for a plant or bus that died (or starved) that long behind the gait.
pub const REWIND_S: f64 = 0.3;

// A take-up starts servo by servo from `ServoStates::held_ticks`: the goal a servo holds when
// the states know it and its torque is on (a restarted gait then goes on from exactly what the
// servos were told, with no step), else where it is. A limp servo (an overload's or
// overheating's alarm shutdown) is taken up where it hangs while the others keep their goals:
// a measured 26-tick step of the loaded femurs when one limp servo made the whole take-up use
// present positions. A silent servo's states are its last reading, kept by the bus: it holds
// its last goal as far as anyone knows (a loose cable does not drop a leg; one that still hears
// but cannot answer has followed the goals since, so its leg's pose is approximate, and the leg
// is parked from there).

/// The legs whose servos are healthy and hold goals the states know (`ServoStates::holds_goal`): the legs
/// a hold and a resume compare with the gait's own targets. A failed leg (a servo offline, limp
/// or in error: [`crate::leg_faults`]) is parked, its servos hold nothing the states can tell,
/// and its targets are the gait's own: left out, or one leg out would cost the hold and the
/// rewind (a restarted plant then stepped the targets back by 41 ticks).
fn legs_holding(states: &ServoStates) -> [bool; LEGS] {
    let faulty = crate::leg_faults(states);
    core::array::from_fn(|leg| !faulty[leg] && (leg * 3..leg * 3 + 3).all(|i| states.holds_goal(i)))
}

/// Whether `legs` are enough to go back by: all six, or five with one leg out (with two out the
/// gait only stands).
fn enough_legs(legs: &[bool; LEGS]) -> bool {
    legs.iter().filter(|l| **l).count() + 1 >= LEGS
}

/// How much a held park point's shortfall in height weighs against its distance from the free
/// park point ([`GaitCore::held_park_ticks`]): the park point is for the foot's clearance.
const HELD_PARK_HEIGHT_WEIGHT: f64 = 10.0;

/// How far the free park point may move before a held park point is refined for it, metres.
const HELD_PARK_REFIND_M: f64 = 0.003;

/// The held park search's coarse step and the refine's window about the last best, ticks.
const HELD_PARK_WINDOW: u16 = 32;

/// A leg's held park point as last found ([`GaitCore::update_held_parks`]).
#[derive(Debug, Clone, Copy, Default)]
struct HeldPark {
    /// The leg's servos that stopped answering, with the tick each holds.
    servos: [Option<u16>; 3],
    /// The free park point it was found for.
    free: [f64; 3],
    /// Its servos' ticks, if one was found.
    ticks: Option<[u16; 3]>,
}

/// Whether the states know nothing of servo `i`: offline with no reading kept (one the
/// servo-bus never saw: it restarted while the servo was dead, and writes nothing to it).
fn unread(states: &ServoStates, i: usize) -> bool {
    states.online[i] == 0 && states.goal_ticks[i] == 0 && states.present_ticks[i] == 0
}

/// Whether the states tell where the legs are: each servo online, or silent with a reading the
/// bus kept from before; but one leg at most with a servo never read. That leg has failed (its
/// servo is offline), it is parked, and its unread servos are taken up at its park point
/// (`GaitCore::take_up_pose`): before, a gait restarted after a servo-bus that went on
/// without a dead servo waited 500 ms and started from its default stance (a 94-tick step).
/// Two such legs, or states of a bus that has read nothing, tell nothing.
fn pose_known(states: &ServoStates) -> bool {
    (0..LEGS)
        .filter(|leg| (leg * 3..leg * 3 + 3).any(|i| unread(states, i)))
        .count()
        <= 1
}

/// What happens to the gait process, in the order it happens.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Event {
    /// A motion command arrived at `received_ns` (CLOCK_MONOTONIC-like).
    Command {
        /// The command as received.
        command: MotionCommand,
        /// When it arrived, nanoseconds.
        received_ns: u64,
    },
    /// An IMU sample arrived at `received_ns`.
    Imu {
        /// The sample as received.
        sample: ImuSample,
        /// When it arrived, nanoseconds.
        received_ns: u64,
    },
    /// Servo states arrived at `received_ns` (the servo bus's or the plant's).
    ServoStates {
        /// The states as received.
        states: ServoStates,
        /// When they arrived, nanoseconds.
        received_ns: u64,
    },
    /// Joint targets from the ik arrived at `received_ns` (that they come is what counts: the
    /// ik is alive and answers the foot targets).
    Joints {
        /// When they arrived (or were found at a tick), nanoseconds.
        received_ns: u64,
    },
    /// No command came for [`COMMAND_TIMEOUT_NS`] (the shell's WaitSet deadline on the command
    /// listener): the source is silent until the next command.
    CommandDeadline,
    /// The control tick at `now_ns`: run one period and publish.
    Tick {
        /// The tick's time, nanoseconds (CLOCK_MONOTONIC-like, the same clock as the arrivals).
        now_ns: u64,
    },
}

/// Something to report as a fault (the shell passes `to_string()` to the diagnostics).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Notice {
    /// The command source went silent or the last command is stale: stopping.
    CommandStale,
    /// A command's mode value is no gait mode; it was ignored.
    UnknownMode(u8),
    /// A command's gait value is no gait; it was ignored.
    UnknownGait(u8),
    /// A command's single-leg value is no leg; it was ignored (the body walks).
    UnknownLeg(u8),
    /// A command had a non-finite number: stopping.
    NonFiniteCommand,
    /// No servo states that tell every leg came in the start-up wait: started from the
    /// default stance.
    StartedWithoutServoStates,
    /// The servo states went silent: holding the targets.
    ServoStatesSilent,
    /// The ik's joint targets went silent: holding the targets.
    JointsSilent,
    /// A servo of this leg (0-based) failed: the leg is parked, the other five walk on.
    LegParked(u8),
    /// The parked leg (0-based) is healthy again and stands in the gait.
    LegRejoined(u8),
    /// Servos of this many legs failed: the body stands where it is.
    LegsFaulty(u8),
}

impl fmt::Display for Notice {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::CommandStale => write!(
                f,
                "no motion command for {} ms: stopping",
                COMMAND_TIMEOUT_NS / 1_000_000
            ),
            Self::UnknownMode(m) => write!(f, "unknown gait mode {m} ignored"),
            Self::UnknownGait(g) => write!(f, "unknown gait {g} ignored"),
            Self::UnknownLeg(l) => write!(f, "single leg {l} is no leg (1 to 6): ignored"),
            Self::NonFiniteCommand => write!(f, "non-finite motion command: stopping"),
            Self::StartedWithoutServoStates => write!(
                f,
                "no servo states in {} ms: started from the default stance",
                STARTUP_WAIT_NS / 1_000_000
            ),
            Self::ServoStatesSilent => write!(
                f,
                "no servo states for {} ms: holding",
                SERVO_STATES_TIMEOUT_NS / 1_000_000
            ),
            Self::JointsSilent => write!(
                f,
                "the ik did not answer the foot targets within {} ms: holding",
                JOINTS_ANSWER_NS / 1_000_000
            ),
            Self::LegParked(l) => write!(
                f,
                "a servo of leg {} failed: the leg is parked, walking on five legs",
                leg_name(*l)
            ),
            Self::LegRejoined(l) => write!(
                f,
                "leg {}'s servos are healthy again: the leg rejoined the gait",
                leg_name(*l)
            ),
            Self::LegsFaulty(n) => write!(
                f,
                "servos of {n} legs failed: standing where it is (five legs are the least it walks on)"
            ),
        }
    }
}

fn leg_name(leg: u8) -> &'static str {
    hexapod_types::robot::LEG_NAMES
        .get(usize::from(leg))
        .copied()
        .unwrap_or("?")
}

/// The notices of one event: at most one of each kind, no allocation.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Notices {
    items: [Option<Notice>; 6],
}

impl Notices {
    fn push(&mut self, n: Notice) {
        if let Some(slot) = self.items.iter_mut().find(|s| s.is_none()) {
            *slot = Some(n);
        }
    }

    /// The notices, in the order they arose.
    pub fn iter(&self) -> impl Iterator<Item = Notice> + '_ {
        self.items.iter().flatten().copied()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.items.iter().all(Option::is_none)
    }
}

/// Foot targets to publish and the origin stamp they carry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Publish {
    /// The targets (header left for the publisher to fill).
    pub targets: FootTargets,
    /// The origin to carry forward (0: no input caused them).
    pub origin_ns: u64,
}

/// What the core gives back for one event.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Output {
    /// On a tick: the targets to publish.
    pub publish: Option<Publish>,
    /// On a tick that publishes targets: the estimate of the body's motion to publish next to
    /// them (its header's `origin_ns` is the one to carry: the servo states' it stands on).
    pub odometry: Option<Odometry>,
    /// Faults to report.
    pub notices: Notices,
}

/// Counters of the shell-level rules, next to the controller's [`GaitStats`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CoreStats {
    /// Ticks run.
    pub ticks: u64,
    /// Ticks that ran a stop because no command had come or the last one was stale.
    pub stale_ticks: u64,
    /// Ticks without a usable-age IMU sample (none yet, or older than [`IMU_TIMEOUT_NS`]).
    pub imu_stale_ticks: u64,
    /// Ticks later than [`LATE_TICK_PERIODS`] after the previous one.
    pub late_ticks: u64,
    /// Control periods the late ticks skipped (a tick 3 periods after the previous: 2).
    pub missed_periods: u64,
    /// Ticks before the gait started (waiting for servo states), which published nothing.
    pub waiting_ticks: u64,
    /// Ticks that held the targets while the servo states or the ik's joint targets were silent.
    pub held_ticks: u64,
    /// Servo states received.
    pub servo_states: u64,
    /// Ticks whose estimate measured the body's motion with the legs.
    pub odometry_measured: u64,
    /// Ticks at which the closed loop changed the command.
    pub corrected_ticks: u64,
    /// Standing feet that slipped (further from their footholds than the odometry allows).
    pub feet_rejected: u64,
}

/// The gait process as an event-driven core. See the module docs for its rules.
#[derive(Debug, Clone)]
pub struct GaitCore {
    gait: Gait,
    period_ns: u64,
    command: Option<(MotionCommand, u64)>,
    imu: Option<(ImuSample, u64)>,
    silent: bool,
    reported_mode: Option<u8>,
    reported_gait: Option<u8>,
    reported_leg: Option<u8>,
    reported_bad: bool,
    /// Whether two or more faulty legs were said.
    reported_faulty: bool,
    /// The leg parked last (for the rejoin notice).
    last_parked: Option<usize>,
    last_tick_ns: Option<u64>,
    chain: KinematicChain,
    /// Per leg, the held park point as last found ([`GaitCore::update_held_parks`]).
    held_parks: [HeldPark; LEGS],
    started: bool,
    first_tick_ns: Option<u64>,
    states_at: Option<u64>,
    /// The ik has answered since the start (the hold for it is armed).
    ik_answered: bool,
    /// The tick of the oldest published targets not answered yet.
    unanswered_since: Option<u64>,
    /// Joint targets came in since the last tick ([`odometry_flags::IK_ANSWERED`]).
    answered_since_tick: bool,
    /// Holding because the servo states went silent (ended by their return, with a take-up).
    held_for_states: bool,
    /// Holding because the ik's joint targets went silent (ended by their return).
    held_for_joints: bool,
    /// The goals the latest servo states said the servos hold (all 18 online, torque on).
    last_goals: Option<([u16; hexapod_types::JOINTS], [bool; LEGS])>,
    /// The gait's states after its last walking ticks, oldest first, at most `rewind_len`.
    history: VecDeque<GaitState>,
    rewind_len: usize,
    /// The body's motion from the legs and the IMU ([`crate::odometry`]), always run.
    estimator: Estimator,
    /// The closed loop on velocity and heading ([`crate::closed_loop`]), when enabled.
    corrector: Corrector,
    /// The newest servo states since the last tick, with their arrival (the estimator's input).
    fresh_states: Option<(ServoStates, u64)>,
    /// The servo states the last tick with new ones took in, and the ticks since (how fast the
    /// legs move: counted in ticks, so a replay of the same inputs judges it the same).
    states_before: Option<(ServoStates, u32)>,
    /// Arrival of the states the estimator last took in.
    taken_states: Option<u64>,
    /// Header of the newest servo states received (what the estimate names as its input).
    states_header: hexapod_types::Header,
    /// An IMU sample arrived since the last tick.
    fresh_imu: bool,
    /// Per leg, the control periods it has been in the air in the published targets.
    swing_periods: [u32; LEGS],
    /// The estimate published with the last targets.
    odometry: Option<Odometry>,
    stats: CoreStats,
}

impl GaitCore {
    /// A core around `gait` (its configuration's rate is the tick period).
    pub fn new(gait: Gait) -> Self {
        let period_ns = (1e9 / gait.config().rate_hz).round() as u64;
        let rewind_len = (REWIND_S * gait.config().rate_hz).ceil() as usize + 1;
        let gait_cl = gait.config().closed_loop;
        Self {
            history: VecDeque::with_capacity(rewind_len),
            last_goals: None,
            rewind_len,
            period_ns,
            command: None,
            imu: None,
            silent: false,
            reported_mode: None,
            reported_gait: None,
            reported_leg: None,
            reported_bad: false,
            reported_faulty: false,
            last_parked: None,
            last_tick_ns: None,
            chain: KinematicChain::new(gait.description()),
            held_parks: [HeldPark::default(); LEGS],
            gait,
            started: false,
            first_tick_ns: None,
            states_at: None,
            ik_answered: false,
            unanswered_since: None,
            answered_since_tick: false,
            held_for_states: false,
            held_for_joints: false,
            estimator: Estimator::new(gait_cl.odometry),
            corrector: Corrector::new(gait_cl),
            fresh_states: None,
            states_before: None,
            taken_states: None,
            states_header: hexapod_types::Header::default(),
            fresh_imu: false,
            swing_periods: [0; LEGS],
            odometry: None,
            stats: CoreStats::default(),
        }
    }

    /// Handles one event.
    pub fn handle(&mut self, event: Event) -> Output {
        let mut out = Output::default();
        match event {
            Event::Command {
                command,
                received_ns,
            } => {
                self.command = Some((command, received_ns));
                self.silent = false;
            }
            Event::Imu {
                sample,
                received_ns,
            } => {
                self.imu = Some((sample, received_ns));
                self.fresh_imu = true;
            }
            Event::ServoStates {
                states,
                received_ns,
            } => self.servo_states(&states, received_ns),
            Event::Joints { .. } => {
                self.ik_answered = true;
                self.answered_since_tick = true;
                self.unanswered_since = None;
                self.held_for_joints = false;
            }
            Event::CommandDeadline => self.silence(&mut out.notices),
            Event::Tick { now_ns } => {
                self.count_tick(now_ns);
                if self.started || self.start_wait_over(now_ns, &mut out.notices) {
                    out.publish = Some(self.tick(now_ns, &mut out.notices));
                    out.odometry = self.odometry;
                } else {
                    self.stats.waiting_ticks += 1;
                }
                self.answered_since_tick = false;
            }
        }
        out
    }

    /// [`Event::Tick`] for a caller that only ticks here and has no servo states to wait for
    /// (a harness that hands the inputs over with [`GaitCore::handle`] first): a gait not yet
    /// started starts from its default stance at once; the targets to publish, always, and the
    /// notices.
    pub fn on_tick(&mut self, now_ns: u64) -> (Publish, Notices) {
        let mut notices = Notices::default();
        self.count_tick(now_ns);
        self.started = true;
        let publish = self.tick(now_ns, &mut notices);
        (publish, notices)
    }

    /// Whether the gait has started (from the servos' pose or its default stance).
    pub fn started(&self) -> bool {
        self.started
    }

    /// Whether the gait holds because the servo states or the ik's joint targets went silent.
    pub fn holding(&self) -> bool {
        self.held_for_states || self.held_for_joints
    }

    /// The start-up wait at a tick: true (and started, said once) when it is over.
    fn start_wait_over(&mut self, now_ns: u64, notices: &mut Notices) -> bool {
        let first = *self.first_tick_ns.get_or_insert(now_ns);
        if now_ns.saturating_sub(first) >= STARTUP_WAIT_NS {
            self.started = true;
            notices.push(Notice::StartedWithoutServoStates);
        }
        self.started
    }

    /// Servo states: they keep the hold away; before the start, or in a hold, the pose they
    /// give is taken up when they tell every leg ([`pose_known`]).
    fn servo_states(&mut self, states: &ServoStates, received_ns: u64) {
        self.stats.servo_states += 1;
        self.states_at = Some(received_ns);
        self.fresh_states = Some((*states, received_ns));
        self.states_header = states.header;
        self.gait.set_leg_faults(crate::leg_faults(states));
        self.update_held_parks(states);
        let ground = self.gait.config().ground;
        let forces = crate::foot_forces(
            &self.chain,
            self.gait.description(),
            states,
            ground.stall_torque_nm,
        );
        self.gait.set_foot_forces(forces);
        let legs = legs_holding(states);
        self.last_goals = enough_legs(&legs).then_some((states.goal_ticks, legs));
        let resuming = self.held_for_states;
        if resuming {
            // the downstream answers again: resume (from the servos' pose if it is known)
            self.held_for_states = false;
        } else if self.started || !pose_known(states) {
            return;
        }
        if pose_known(states) {
            let feet = self.take_up_pose(states);
            let held = resuming && enough_legs(&legs);
            if held && self.rewind_to(&feet, &legs) {
                // the gait is back at the targets the servos hold
            } else if !(held && self.gait.is_near_of(&feet, RESUME_TOLERANCE_RAD, &legs)) {
                self.gait.take_up(&feet);
                self.history.clear();
            }
            // a new estimate begins from these states
            self.restart_closed_loop();
            self.started = true;
        }
    }

    /// Where the states put the feet (`ServoStates::held_ticks`), a servo never read ([`unread`]) at
    /// the tick that puts its foot nearest its leg's park point, the leg's other servos where
    /// they are: nothing was written to it, so its target only needs to be one the parking goes
    /// on from. A search over the servo's range through the forward kinematics (no IK: the gait
    /// plans feet, and this runs once, at a take-up).
    fn take_up_pose(&self, states: &ServoStates) -> [[f64; 3]; LEGS] {
        let mut ticks = states.held_ticks();
        let desc = self.gait.description();
        for leg in 0..LEGS {
            let joints: Vec<usize> = (leg * 3..leg * 3 + 3)
                .filter(|i| unread(states, *i))
                .collect();
            if joints.is_empty() {
                continue;
            }
            let park = self.gait.park_point(leg);
            // two passes: with more than one servo unread, each is placed given the others
            for _ in 0..2 {
                for &i in &joints {
                    let [lo, hi] = desc.tick_limits(leg, i % 3);
                    let (lo, hi) = (lo.min(hi), hi.max(lo));
                    let off = |t: u16| {
                        let mut k = ticks;
                        k[i] = t;
                        let q = self
                            .chain
                            .foot_from_ticks(leg, core::array::from_fn(|j| k[leg * 3 + j]));
                        (0..3).map(|a| (q[a] - park[a]).powi(2)).sum::<f64>()
                    };
                    let best = |from: u16, to: u16, step: usize| {
                        (from..=to)
                            .step_by(step)
                            .min_by(|a, b| off(*a).total_cmp(&off(*b)))
                            .unwrap_or(from)
                    };
                    let coarse = best(lo, hi, 16);
                    ticks[i] = best(coarse.saturating_sub(16).max(lo), (coarse + 16).min(hi), 1);
                }
            }
        }
        self.chain.feet_from_ticks(&ticks)
    }

    /// A femur or tibia servo that stopped answering with a reading kept holds its last goal
    /// ([`ServoStates::held_ticks`]): its leg parks where its other servos can take the foot
    /// with it there ([`Gait::set_held_park`]). Found again when which servos are held, or
    /// where, changes, and refined from the last one when the free park point has moved by
    /// [`HELD_PARK_REFIND_M`] (a new height, a take-up, the ground under the leg).
    ///
    /// A held coxa keeps the free park point: the femur and tibia lift the foot there as they
    /// would, the foot only stays turned by the stride's share. Parking it at the held coxa's
    /// own angle instead (36 mm back for RM) halted the five-legged walk at rest, on the flat
    /// and on the bumps, for every leg. A coxa held with the femur or tibia stays where it
    /// holds in the search. A servo limp when it went silent is taken as held where it hung
    /// (it is the best reading there is); an unread one as free (its leg is parked from its
    /// take-up, `take_up_pose`).
    fn update_held_parks(&mut self, states: &ServoStates) {
        let held = states.held_ticks();
        for leg in 0..LEGS {
            let servos: [Option<u16>; 3] = core::array::from_fn(|j| {
                let i = leg * 3 + j;
                (states.online[i] == 0 && !unread(states, i)).then_some(held[i])
            });
            let lifting_held = servos[1].is_some() || servos[2].is_some();
            let free = self.gait.free_park_point(leg);
            let h = &self.held_parks[leg];
            let same_servos = servos == h.servos;
            if same_servos && (!lifting_held || dist3(free, h.free) < HELD_PARK_REFIND_M) {
                continue;
            }
            let start = if same_servos { h.ticks } else { None };
            let ticks = if lifting_held {
                let now = core::array::from_fn(|j| held[leg * 3 + j]);
                match start {
                    Some(last) => {
                        let near = self.held_park_ticks(leg, servos, free, last, false);
                        // at the edge of the refine's window (a take-up, a height step): the
                        // best may be further, search the whole range again
                        let edge = |t: [u16; 3]| {
                            (0..3).any(|j| t[j].abs_diff(last[j]) >= HELD_PARK_WINDOW - 4)
                        };
                        match near {
                            Some(t) if !edge(t) => Some(t),
                            _ => self.held_park_ticks(leg, servos, free, now, true),
                        }
                    }
                    None => self.held_park_ticks(leg, servos, free, now, true),
                }
            } else {
                None
            };
            self.held_parks[leg] = HeldPark {
                servos,
                free,
                ticks,
            };
            let point = ticks.map(|t| self.chain.foot_from_ticks(leg, t));
            self.gait.set_held_park(leg, point);
        }
    }

    /// The ticks of `leg`'s servos whose foot is nearest `goal` (its free park point), every
    /// millimetre short of that point's height counting as [`HELD_PARK_HEIGHT_WEIGHT`] of
    /// distance, inside its workspace, with the servos of `servos` at their ticks and the others
    /// anywhere in their tick range; `None` if no such foot is inside. A grid over the free servos' ticks (the
    /// whole range when `whole`, else around `centre`), refined around the best (no IK: the
    /// gait plans feet, and this runs once per fault, or per move of the free point).
    fn held_park_ticks(
        &self,
        leg: usize,
        servos: [Option<u16>; 3],
        goal: [f64; 3],
        mut centre: [u16; 3],
        whole: bool,
    ) -> Option<[u16; 3]> {
        let desc = self.gait.description();
        let ws = self.gait.workspace();
        let limits: [(u16, u16); 3] = core::array::from_fn(|j| {
            let [lo, hi] = desc.tick_limits(leg, j);
            (lo.min(hi), hi.max(lo))
        });
        let passes: &[(u16, u16)] = if whole {
            &[(u16::MAX, HELD_PARK_WINDOW), (HELD_PARK_WINDOW, 4), (4, 1)]
        } else {
            &[(HELD_PARK_WINDOW, 4), (4, 1)]
        };
        let mut best: Option<([u16; 3], f64)> = None;
        for &(span, step) in passes {
            // per servo: the ticks tried, as (from, to, step)
            let range: [(u16, u16, usize); 3] = core::array::from_fn(|j| match servos[j] {
                Some(t) => (t, t, 1),
                None => {
                    let (lo, hi) = limits[j];
                    let from = centre[j].saturating_sub(span).max(lo);
                    let to = centre[j].saturating_add(span).min(hi);
                    (from, to.max(from), usize::from(step))
                }
            });
            let ticks = |j: usize| (range[j].0..=range[j].1).step_by(range[j].2);
            for a in ticks(0) {
                for b in ticks(1) {
                    for c in ticks(2) {
                        let q = self.chain.foot_from_ticks(leg, [a, b, c]);
                        if !ws.contains(leg, q) {
                            continue;
                        }
                        // clearance first: a held femur lets the foot up only by swinging it
                        // out, and the point merely nearest went in and down, onto the ground
                        let d =
                            dist3(q, goal) + HELD_PARK_HEIGHT_WEIGHT * (goal[2] - q[2]).max(0.0);
                        if best.is_none_or(|(_, bd)| d < bd) {
                            best = Some(([a, b, c], d));
                        }
                    }
                }
            }
            centre = best?.0;
        }
        best.map(|(t, _)| t)
    }

    /// Goes back to the kept state whose targets are closest to `feet` (the servos' goals), when
    /// one is within [`START_TOLERANCE_RAD`]: a plant or bus that died (or starved) behind the
    /// gait holds targets some periods old, and walking on from those is walking on without a
    /// step. True when a state matched (the newest: nothing to do).
    fn rewind_to(&mut self, feet: &[[f64; 3]; LEGS], legs: &[bool; LEGS]) -> bool {
        let best = self
            .history
            .iter()
            .enumerate()
            .filter_map(|(i, st)| Some((i, self.gait.joint_distance_of(st.feet(), feet, legs)?)))
            .min_by(|a, b| a.1.total_cmp(&b.1));
        match best {
            Some((i, d)) if d <= START_TOLERANCE_RAD => {
                if i + 1 < self.history.len() {
                    let state = self.history[i];
                    self.gait.restore(&state);
                    self.history.truncate(i + 1);
                }
                true
            }
            _ => false,
        }
    }

    /// The controller.
    pub fn gait(&self) -> &Gait {
        &self.gait
    }

    /// The estimate published with the last targets (`None` before the first).
    pub fn odometry(&self) -> Option<&Odometry> {
        self.odometry.as_ref()
    }

    /// The estimator of the body's motion.
    pub fn estimator(&self) -> &Estimator {
        &self.estimator
    }

    /// The closed loop's corrector.
    pub fn corrector(&self) -> &Corrector {
        &self.corrector
    }

    /// Which legs still turn from a swing, from the servo states this tick takes in against the
    /// ones an earlier tick took in (none new: as it was).
    fn feel_leg_motion(&mut self) {
        if let Some((_, ticks)) = self.states_before.as_mut() {
            *ticks = ticks.saturating_add(1);
        }
        let Some((now, _)) = self.fresh_states else {
            return;
        };
        let moving = self.states_before.map_or([false; LEGS], |(before, ticks)| {
            let dt = f64::from(ticks) / self.gait.config().rate_hz;
            crate::legs_moving(
                self.gait.description(),
                &before,
                &now,
                dt,
                self.gait.config().ground.still_rad_s,
            )
        });
        self.gait.set_legs_moving(moving);
        self.states_before = Some((now, 0));
    }

    /// Forgets the estimate's last feet and the correction (a hold, a take-up, a rewind, a
    /// settling pose: nothing is differenced or corrected across it).
    fn restart_closed_loop(&mut self) {
        self.estimator.restart();
        self.corrector.reset();
        self.swing_periods = [0; LEGS];
    }

    /// The estimator's tick: the newest servo states since the previous tick (the stance feet
    /// the gait's phases allow, on servos that answer with torque on) and the IMU's yaw.
    fn estimate(&mut self, imu: Option<&ImuSample>) -> Option<Increment> {
        let states = self.fresh_states.take();
        let fresh_imu = std::mem::take(&mut self.fresh_imu);
        if self.gait.settling() {
            self.restart_closed_loop();
            return None;
        }
        let grace = self.estimator.config().swing_grace_periods;
        // a foot still reaching for the ground it has not felt carries nothing to measure by
        let reaching = self.gait.reaching();
        let mut may_stand: [bool; LEGS] =
            std::array::from_fn(|l| self.swing_periods[l] <= grace && !reaching[l]);
        let feet = states.map(|(s, at)| {
            for (l, ok) in may_stand.iter_mut().enumerate() {
                let i = 3 * l;
                *ok &= (i..i + 3).all(|j| s.online[j] != 0 && s.torque_enabled[j] != 0);
            }
            let interval = self
                .taken_states
                .map_or(0.0, |prev| at.saturating_sub(prev) as f64 * 1e-9);
            self.taken_states = Some(at);
            (self.chain.feet_from_ticks(&s.present_ticks), interval)
        });
        let imu_ok = imu.filter(|s| {
            (s.status == imu_status::OK || s.status == imu_status::RETRIED)
                && s.rpy_rad[2].is_finite()
        });
        let imu_yaw_rad = imu_ok.filter(|_| fresh_imu).map(|s| s.rpy_rad[2]);
        let inc = self.estimator.update(&TickInput {
            dt_s: 1.0 / self.gait.config().rate_hz,
            feet: feet.as_ref().map(|(f, i)| (f, *i)),
            may_stand,
            imu_yaw_rad,
            imu_usable: imu_ok.is_some(),
        });
        if inc.measured {
            self.stats.odometry_measured += 1;
        }
        if let Some(f) = self.estimator.last_fit() {
            self.stats.feet_rejected += u64::from(f.slipped.count_ones());
        }
        Some(inc)
    }

    /// The estimate as published, after the tick's step at `now_ns`.
    fn odometry_message(&self, now_ns: u64) -> Odometry {
        let e = &self.estimator;
        let fit = e.last_fit();
        let (dv, dw) = self.corrector.correction();
        let rejected = fit.map_or(0, |f| f.slipped);
        let mut flags = self.corrector.flags();
        if rejected != 0 {
            flags |= odometry_flags::FOOT_REJECTED;
        }
        if self.answered_since_tick {
            flags |= odometry_flags::IK_ANSWERED;
        }
        let header = self.states_header;
        Odometry {
            header: hexapod_types::Header {
                origin_ns: carried_origin(&header),
                ..hexapod_types::Header::default()
            },
            velocity_m_s: e.velocity_m_s(),
            yaw_rate_rad_s: e.yaw_rate_rad_s(),
            position_m: e.position_m(),
            yaw_rad: e.yaw_rad(),
            leg_yaw_rad: e.leg_yaw_rad(),
            gyro_bias_rad_s: e.implied_gyro_bias_rad_s(),
            correction_velocity_m_s: dv,
            correction_yaw_rate_rad_s: dw,
            residual_m: fit.map_or(0.0, |f| f.residual_m),
            servo_stamp_ns: header.stamp_ns,
            imu_stamp_ns: self.imu.map_or(0, |(s, _)| s.header.stamp_ns),
            tick_ns: now_ns,
            stance_legs: fit.map_or(0, |f| f.used),
            rejected_legs: rejected,
            status: e.status(),
            flags,
            ..Odometry::default()
        }
    }

    /// What the shell-level rules did so far.
    pub fn stats(&self) -> &CoreStats {
        &self.stats
    }

    /// The control period, nanoseconds.
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// The command a tick at `now_ns` runs and the origin it carries: the latest, or a stop
    /// when it is stale (or none came).
    pub fn effective_command(&self, now_ns: u64) -> (MotionCommand, u64) {
        match self.command {
            Some((c, at)) if !self.stale(at, now_ns) => (c, carried_origin(&c.header)),
            Some((c, _)) => (c.to_stop(), carried_origin(&c.header)),
            None => (MotionCommand::stop(), 0),
        }
    }

    /// The IMU sample a tick at `now_ns` uses, if it is young enough.
    pub fn usable_imu(&self, now_ns: u64) -> Option<ImuSample> {
        self.imu
            .filter(|(_, at)| now_ns.saturating_sub(*at) <= IMU_TIMEOUT_NS)
            .map(|(s, _)| s)
    }

    fn stale(&self, received_ns: u64, now_ns: u64) -> bool {
        self.silent || now_ns.saturating_sub(received_ns) > COMMAND_TIMEOUT_NS
    }

    fn silence(&mut self, notices: &mut Notices) {
        if !self.silent {
            self.silent = true;
            notices.push(Notice::CommandStale);
        }
    }

    /// Counts a tick and whether it came late.
    fn count_tick(&mut self, now_ns: u64) {
        self.stats.ticks += 1;
        if let Some(prev) = self.last_tick_ns {
            let gap = now_ns.saturating_sub(prev) as f64 / self.period_ns as f64;
            if gap > LATE_TICK_PERIODS {
                self.stats.late_ticks += 1;
                self.stats.missed_periods += (gap.round() as u64).saturating_sub(1);
            }
        }
        self.last_tick_ns = Some(now_ns);
    }

    /// One tick of a started gait: a hold while the servo states or the ik are silent, else one
    /// period; what it publishes waits for the ik's answer.
    fn tick(&mut self, now_ns: u64, notices: &mut Notices) -> Publish {
        let publish = self.tick_targets(now_ns, notices);
        if self.ik_answered && self.unanswered_since.is_none() {
            self.unanswered_since = Some(now_ns);
        }
        publish
    }

    fn tick_targets(&mut self, now_ns: u64, notices: &mut Notices) -> Publish {
        let (cmd, origin_ns) = self.effective_command(now_ns);
        let older =
            |at: Option<u64>, limit: u64| at.is_some_and(|at| now_ns.saturating_sub(at) > limit);
        if older(self.states_at, SERVO_STATES_TIMEOUT_NS) && !self.held_for_states {
            self.held_for_states = true;
            notices.push(Notice::ServoStatesSilent);
            // hold what the servos last said they hold, not what the gait planned blind since
            if let Some((goals, legs)) = self.last_goals {
                let feet = self.chain.feet_from_ticks(&goals);
                self.rewind_to(&feet, &legs);
            }
        }
        if older(self.unanswered_since, JOINTS_ANSWER_NS) && !self.held_for_joints {
            self.held_for_joints = true;
            notices.push(Notice::JointsSilent);
        }
        if self.holding() {
            self.stats.held_ticks += 1;
            self.restart_closed_loop();
            self.fresh_states = None;
            self.fresh_imu = false;
            self.odometry = Some(self.odometry_message(now_ns));
            // silent servos may be a dead bus or plant: start again from rest; a silent ik is a
            // pause (often of a period, an ik late on a loaded core)
            let targets = if self.held_for_states {
                self.gait.hold(feet_flags::HOLDING)
            } else {
                self.gait.pause(feet_flags::HOLDING)
            };
            return Publish { targets, origin_ns };
        }
        match self.command {
            Some((_, at)) if self.stale(at, now_ns) => {
                self.stats.stale_ticks += 1;
                self.silence(notices);
            }
            None => self.stats.stale_ticks += 1,
            Some(_) => {}
        }
        let imu = self.usable_imu(now_ns);
        if imu.is_none() {
            self.stats.imu_stale_ticks += 1;
        }
        let before = *self.gait.stats();
        self.feel_leg_motion();
        let inc = self.estimate(imu.as_ref());
        let asked = self.corrector.command(&cmd, inc.as_ref(), &self.gait);
        if self.corrector.flags() & odometry_flags::CORRECTING != 0 {
            self.stats.corrected_ticks += 1;
        }
        let targets = self.gait.step(&asked, imu.as_ref());
        let made = self.gait.made_fraction();
        self.corrector.body_posed(self.gait.pose_motion());
        self.corrector.after_step(made, made);
        for (n, p) in self.swing_periods.iter_mut().zip(targets.phase) {
            *n = if p == phase::SWING {
                n.saturating_add(1)
            } else {
                0
            };
        }
        self.odometry = Some(self.odometry_message(now_ns));
        let after = *self.gait.stats();
        self.report(&before, &after, &cmd, notices);
        if self.history.len() == self.rewind_len {
            self.history.pop_front();
        }
        self.history.push_back(self.gait.state());
        Publish { targets, origin_ns }
    }

    /// Says once (per new value, per burst) what the controller ignored.
    fn report(
        &mut self,
        before: &GaitStats,
        after: &GaitStats,
        cmd: &MotionCommand,
        notices: &mut Notices,
    ) {
        let mut once = |reported: &mut Option<u8>, grew: bool, value: u8, notice: Notice| {
            if grew {
                if *reported != Some(value) {
                    *reported = Some(value);
                    notices.push(notice);
                }
            } else if value != 0 {
                *reported = None;
            }
        };
        once(
            &mut self.reported_mode,
            after.unknown_modes > before.unknown_modes,
            cmd.mode,
            Notice::UnknownMode(cmd.mode),
        );
        once(
            &mut self.reported_gait,
            after.unknown_gaits > before.unknown_gaits,
            cmd.gait,
            Notice::UnknownGait(cmd.gait),
        );
        once(
            &mut self.reported_leg,
            after.unknown_legs > before.unknown_legs,
            cmd.single_leg,
            Notice::UnknownLeg(cmd.single_leg),
        );
        if after.parked > before.parked
            && let Some(leg) = self.gait.parked_leg()
        {
            notices.push(Notice::LegParked(leg as u8));
        }
        if after.rejoined > before.rejoined
            && let Some(leg) = self.last_parked
        {
            notices.push(Notice::LegRejoined(leg as u8));
        }
        self.last_parked = self.gait.parked_leg().or(self.last_parked);
        let faulty = self.gait.leg_faults().iter().filter(|f| **f).count() as u8;
        if faulty >= 2 && !self.reported_faulty {
            notices.push(Notice::LegsFaulty(faulty));
        }
        self.reported_faulty = faulty >= 2;
        if after.bad_commands > before.bad_commands {
            if !self.reported_bad {
                self.reported_bad = true;
                notices.push(Notice::NonFiniteCommand);
            }
        } else {
            self.reported_bad = false;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::GaitConfig;
    use hexapod_types::{GaitMode, Header, RobotDescription, feet_flags, motion_flags};

    const MS: u64 = 1_000_000;
    /// Not zero, so no time looks "never stamped".
    const T0: u64 = 10_000 * MS;

    /// A started core (these rules are a started gait's; the start is `restart_tests`'s).
    fn core_at(rate_hz: f64) -> GaitCore {
        let g =
            Gait::new(&RobotDescription::phantomx(), GaitConfig::at_rate(rate_hz)).expect("gait");
        let mut core = GaitCore::new(g);
        core.started = true;
        core
    }

    fn walk() -> MotionCommand {
        MotionCommand {
            header: Header {
                seq: 7,
                stamp_ns: T0 - MS,
                origin_ns: 4242,
            },
            velocity_m_s: [0.05, 0.0],
            mode: GaitMode::FurthestBehind as u8,
            ..MotionCommand::default()
        }
    }

    fn command(c: MotionCommand, at: u64) -> Event {
        Event::Command {
            command: c,
            received_ns: at,
        }
    }

    fn tick(core: &mut GaitCore, now_ns: u64) -> (Publish, Vec<Notice>) {
        let out = core.handle(Event::Tick { now_ns });
        let p = out.publish.expect("a tick publishes");
        (p, out.notices.iter().collect())
    }

    /// A command 499 ms old still walks; 500 ms too; 501 ms is a stop of that command, said once.
    #[test]
    fn a_command_older_than_500_ms_at_the_tick_is_a_stop_said_once() {
        for rate in [20.0, 50.0, 100.0, 333.0, 1000.0] {
            let mut core = core_at(rate);
            core.handle(command(walk(), T0));
            for age in [0, 499 * MS, 500 * MS] {
                assert_eq!(
                    core.effective_command(T0 + age).0,
                    walk(),
                    "{rate} Hz, {age}"
                );
            }
            let (p, notices) = tick(&mut core, T0 + 499 * MS);
            assert!(
                p.targets.flags & feet_flags::STOPPED == 0,
                "{rate} Hz: walks"
            );
            assert!(notices.is_empty());
            let (p, notices) = tick(&mut core, T0 + 501 * MS);
            assert!(
                p.targets.flags & feet_flags::STOPPED != 0,
                "{rate} Hz: stops"
            );
            assert_eq!(notices, [Notice::CommandStale]);
            assert_eq!(p.origin_ns, 4242, "the stale command's origin is carried");
            // the stop keeps the command's mode
            let (stop, _) = core.effective_command(T0 + 501 * MS);
            assert_eq!(stop, walk().to_stop());
            assert_eq!(core.gait().mode(), GaitMode::FurthestBehind);
            // said once per silence
            let (_, notices) = tick(&mut core, T0 + 600 * MS);
            assert!(notices.is_empty());
            assert_eq!(core.stats().stale_ticks, 2);
            // a new command walks again, and the next silence is said again
            core.handle(command(walk(), T0 + 700 * MS));
            let (p, _) = tick(&mut core, T0 + 710 * MS);
            assert!(p.targets.flags & feet_flags::STOPPED == 0);
            let (_, notices) = tick(&mut core, T0 + 1201 * MS);
            assert_eq!(notices, [Notice::CommandStale], "{rate} Hz");
        }
    }

    #[test]
    fn a_missed_deadline_stops_until_the_next_command() {
        let mut core = core_at(50.0);
        core.handle(command(walk(), T0));
        let out = core.handle(Event::CommandDeadline);
        assert_eq!(
            out.notices.iter().collect::<Vec<_>>(),
            [Notice::CommandStale]
        );
        assert!(out.publish.is_none(), "only a tick publishes");
        // even a young command counts as stale once the source went silent, and it is not
        // said again at the tick
        let (p, notices) = tick(&mut core, T0 + 100 * MS);
        assert!(p.targets.flags & feet_flags::STOPPED != 0);
        assert!(notices.is_empty());
        assert!(core.handle(Event::CommandDeadline).notices.is_empty());
        core.handle(command(walk(), T0 + 200 * MS));
        let (p, _) = tick(&mut core, T0 + 220 * MS);
        assert!(p.targets.flags & feet_flags::STOPPED == 0);
    }

    #[test]
    fn before_any_command_the_tick_runs_a_plain_stop_with_no_origin() {
        let mut core = core_at(50.0);
        let (p, notices) = tick(&mut core, T0);
        assert_eq!(core.effective_command(T0).0, MotionCommand::stop());
        assert_eq!(p.origin_ns, 0);
        assert!(p.targets.flags & feet_flags::STOPPED != 0);
        assert!(notices.is_empty(), "no source has gone silent yet");
        assert_eq!(core.gait().mode(), GaitMode::DEFAULT);
    }

    #[test]
    fn the_origin_is_the_command_s_origin_or_else_its_stamp() {
        let mut core = core_at(50.0);
        core.handle(command(walk(), T0));
        assert_eq!(tick(&mut core, T0 + MS).0.origin_ns, 4242);
        let mut c = walk();
        c.header.origin_ns = 0;
        core.handle(command(c, T0 + 2 * MS));
        assert_eq!(tick(&mut core, T0 + 3 * MS).0.origin_ns, T0 - MS);
    }

    /// An IMU sample 199 ms old is used, one 201 ms old is not.
    #[test]
    fn an_imu_sample_older_than_200_ms_is_not_used() {
        let sample = ImuSample {
            rpy_rad: [0.05, 0.0, 0.0],
            ..ImuSample::default()
        };
        for rate in [20.0, 50.0, 100.0, 333.0, 1000.0] {
            let run = |age: u64| {
                let mut core = core_at(rate);
                core.handle(command(
                    MotionCommand {
                        mode: GaitMode::BalanceStand as u8,
                        ..walk()
                    },
                    T0 + age,
                ));
                core.handle(Event::Imu {
                    sample,
                    received_ns: T0,
                });
                assert_eq!(core.usable_imu(T0 + age).is_some(), age <= 200 * MS);
                let (p, _) = tick(&mut core, T0 + age);
                (
                    p.targets.floor_roll_pitch_rad[0],
                    core.stats().imu_stale_ticks,
                )
            };
            let (young, stale_young) = run(199 * MS);
            let (old, stale_old) = run(201 * MS);
            assert!(
                young > 0.0,
                "{rate} Hz: a 199 ms old sample levels the body"
            );
            assert_eq!(old, 0.0, "{rate} Hz: a 201 ms old one is not read");
            assert_eq!((stale_young, stale_old), (0, 1));
        }
    }

    #[test]
    fn unknown_modes_are_said_once_per_value_and_bad_numbers_once_per_burst() {
        let mut core = core_at(50.0);
        let mut t = T0;
        let mut said = Vec::new();
        let mut send = |core: &mut GaitCore, c: MotionCommand| {
            t += 20 * MS;
            core.handle(command(c, t));
            said.extend(tick(core, t).1);
        };
        let odd = MotionCommand { mode: 42, ..walk() };
        send(&mut core, odd);
        send(&mut core, odd);
        send(&mut core, MotionCommand { mode: 43, ..odd });
        let nan = MotionCommand {
            velocity_m_s: [f64::NAN, 0.0],
            ..walk()
        };
        send(&mut core, nan);
        send(&mut core, nan);
        send(&mut core, walk());
        send(&mut core, nan);
        // every number of the command counts, the body pose's and the held foot's too
        send(&mut core, walk());
        send(
            &mut core,
            MotionCommand {
                body_rpy_rad: [0.0, f64::INFINITY, 0.0],
                ..walk()
            },
        );
        send(&mut core, walk());
        send(
            &mut core,
            MotionCommand {
                foot_offset_m: [0.0, 0.0, f64::NAN],
                ..walk()
            },
        );
        // gaits and legs that are none: once per value, as modes
        let odd_gait = MotionCommand { gait: 9, ..walk() };
        send(&mut core, odd_gait);
        send(&mut core, odd_gait);
        send(
            &mut core,
            MotionCommand {
                single_leg: 7,
                ..walk()
            },
        );
        send(
            &mut core,
            MotionCommand {
                single_leg: 7,
                ..walk()
            },
        );
        send(
            &mut core,
            MotionCommand {
                single_leg: 255,
                ..walk()
            },
        );
        assert_eq!(
            said,
            [
                Notice::UnknownMode(42),
                Notice::UnknownMode(43),
                Notice::NonFiniteCommand,
                Notice::NonFiniteCommand,
                Notice::NonFiniteCommand,
                Notice::NonFiniteCommand,
                Notice::UnknownGait(9),
                Notice::UnknownLeg(7),
                Notice::UnknownLeg(255),
            ]
        );
        assert_eq!(core.gait().stats().unknown_gaits, 2);
        assert_eq!(core.gait().stats().unknown_legs, 3);
        assert_eq!(core.gait().stats().unknown_modes, 3);
        assert_eq!(core.gait().stats().bad_commands, 5);
        assert_eq!(
            Notice::CommandStale.to_string(),
            "no motion command for 500 ms: stopping"
        );
    }

    /// The late-tick decision: a late tick is one nominal period of motion (the same targets
    /// as an on-time tick) and is counted with the periods it skipped.
    #[test]
    fn a_late_tick_integrates_one_nominal_period_and_is_counted() {
        for rate in [20.0, 50.0, 100.0, 333.0, 1000.0] {
            let mut on_time = core_at(rate);
            let mut late = core_at(rate);
            let p = on_time.period_ns();
            let c = MotionCommand {
                velocity_m_s: [0.08, 0.0],
                yaw_rate_rad_s: 0.2,
                ..MotionCommand::default()
            };
            let mut t_late = T0;
            for k in 0..100u64 {
                let t = T0 + k * p;
                // every tenth tick of `late` comes 3 periods after the one before it
                t_late += if k > 0 && k % 10 == 0 {
                    3 * p
                } else if k > 0 {
                    p
                } else {
                    0
                };
                on_time.handle(command(c, t));
                late.handle(command(c, t_late));
                let (a, _) = tick(&mut on_time, t);
                let (b, _) = tick(&mut late, t_late);
                assert_eq!(a.targets, b.targets, "{rate} Hz, tick {k}");
            }
            assert_eq!(on_time.stats().late_ticks, 0);
            assert_eq!(late.stats().late_ticks, 9, "{rate} Hz");
            assert_eq!(late.stats().missed_periods, 18, "{rate} Hz");
            // a jitter of under half a period is not late
            let mut core = core_at(rate);
            tick(&mut core, T0);
            tick(&mut core, T0 + p + p * 2 / 5);
            assert_eq!(core.stats().late_ticks, 0);
        }
        // ... while the tick's own time decides a command's age: 25 on-time ticks at 50 Hz
        // keep a command young, one tick 600 ms late finds it stale
        let mut core = core_at(50.0);
        core.handle(command(walk(), T0));
        let (p, _) = tick(&mut core, T0 + 20 * MS);
        assert!(p.targets.flags & feet_flags::STOPPED == 0);
        let (p, notices) = tick(&mut core, T0 + 620 * MS);
        assert!(p.targets.flags & feet_flags::STOPPED != 0);
        assert_eq!(notices, [Notice::CommandStale]);
        assert_eq!(core.stats().late_ticks, 1);
    }

    /// ... for a started gait (before the start, `on_tick` does not wait for servo states).
    #[test]
    fn on_tick_is_the_tick_event() {
        let mut a = core_at(50.0);
        let mut b = core_at(50.0);
        for core in [&mut a, &mut b] {
            core.handle(command(walk(), T0));
        }
        let (p, n) = a.on_tick(T0 + 600 * MS);
        let out = b.handle(Event::Tick {
            now_ns: T0 + 600 * MS,
        });
        assert_eq!(out.publish, Some(p));
        assert_eq!(out.notices, n);
        assert_eq!(n.iter().collect::<Vec<_>>(), [Notice::CommandStale]);
    }

    #[test]
    fn stop_flags_from_the_source_are_not_stale() {
        let mut core = core_at(50.0);
        let stop = MotionCommand {
            flags: motion_flags::STOP,
            ..walk()
        };
        core.handle(command(stop, T0));
        let (p, notices) = tick(&mut core, T0 + 20 * MS);
        assert!(p.targets.flags & feet_flags::STOPPED != 0);
        assert!(notices.is_empty());
        assert_eq!(core.stats().stale_ticks, 0);
    }
}

/// The start from the servos' pose and the hold while they are silent, over their ranges: every
/// published foot step within the servos' per-period bound.
#[cfg(test)]
mod restart_tests {
    use super::*;
    use crate::GaitConfig;
    use crate::workspace::leg_angles;
    use hexapod_types::{JOINTS, LEGS, RobotDescription, feet_flags};

    const MS: u64 = 1_000_000;
    const T0: u64 = 10_000 * MS;

    /// A core with the closed loop off: these are the start and hold rules, which the closed
    /// loop leaves alone (it is reset by them: `closed_loop_tests`), compared exactly between
    /// cores fed different servo states.
    fn core_at(rate_hz: f64) -> GaitCore {
        let mut cfg = GaitConfig::at_rate(rate_hz);
        cfg.closed_loop.enabled = false;
        let g = Gait::new(&RobotDescription::phantomx(), cfg).expect("gait");
        GaitCore::new(g)
    }

    /// A cheap seeded generator (xorshift), so the poses are the same on every run.
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> f64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }
        fn within(&mut self, lo: f64, hi: f64) -> f64 {
            lo + (hi - lo) * self.next()
        }
    }

    /// The ticks servos at `feet` report: the IK's goal ticks for them.
    fn ticks_for(core: &GaitCore, feet: &[[f64; 3]; LEGS]) -> [u16; JOINTS] {
        let mut ik =
            hexapod_ik::Ik::new(core.gait().description(), hexapod_ik::IkOptions::default());
        let mut ticks = [0; JOINTS];
        for (leg, p) in feet.iter().enumerate() {
            ticks[leg * 3..leg * 3 + 3].copy_from_slice(&ik.solve_leg(leg, *p).ticks);
        }
        ticks
    }

    fn states(ticks: [u16; JOINTS]) -> ServoStates {
        ServoStates {
            present_ticks: ticks,
            online: [1; JOINTS],
            torque_enabled: [1; JOINTS],
            ..ServoStates::default()
        }
    }

    /// A femur or tibia that stops answering holds its last goal: its leg's park point is one
    /// the other two servos reach with it there (the IK puts the held servo at the tick it
    /// holds), inside the workspace, never lower than the foot is and, held where it stands, at
    /// least 15 mm above the standing foot; once the servo answers again the park point is the
    /// free one. A coxa held alone keeps the free point (its femur and tibia lift the foot as
    /// they would). Every servo of every leg, held where it stands and 40 ticks either way.
    #[test]
    fn a_held_femur_or_tibia_parks_its_leg_where_the_other_servos_can_lift_it() {
        let mut core = core_at(50.0);
        let stand = *core.gait().feet();
        let ticks = ticks_for(&core, &stand);
        let mut ik =
            hexapod_ik::Ik::new(core.gait().description(), hexapod_ik::IkOptions::default());
        let mut at = T0;
        // held where it stands, and turned 40 ticks either way (a servo cut off mid-stride)
        for (i, turn) in (0..JOINTS).flat_map(|i| [(i, 0i32), (i, 40), (i, -40)]) {
            let (leg, joint) = (i / 3, i % 3);
            let mut held = ticks;
            held[i] = u16::try_from(i32::from(ticks[i]) + turn).expect("tick");
            let mut st = states(held);
            st.goal_ticks = held;
            st.online[i] = 0;
            at += 20 * MS;
            core.handle(Event::ServoStates {
                states: st,
                received_ns: at,
            });
            let g = core.gait();
            let (p, free) = (g.park_point(leg), g.free_park_point(leg));
            if joint == 0 {
                assert_eq!(p, free, "servo {i}: a held coxa moved the park point");
            } else {
                assert!(g.workspace().contains(leg, p), "servo {i}: {p:?} outside");
                let sol = ik.solve_leg(leg, p);
                assert!(
                    sol.ticks[joint].abs_diff(held[i]) <= 1,
                    "servo {i} {turn:+}: the park point needs tick {} of a servo holding {}",
                    sol.ticks[joint],
                    held[i]
                );
                // never lower than the foot is, and clear of the ground from a stance
                let now = core.chain.feet_from_ticks(&held)[leg];
                assert!(p[2] >= now[2] - 1e-3, "servo {i} {turn:+}: parked lower");
                if turn == 0 {
                    assert!(
                        p[2] - stand[leg][2] >= 0.015,
                        "servo {i}: parked {:.1} mm above the stance",
                        (p[2] - stand[leg][2]) * 1e3
                    );
                }
            }
            // it answers again
            at += 20 * MS;
            core.handle(servo_event(ticks, at));
            let g = core.gait();
            assert_eq!(
                g.park_point(leg),
                g.free_park_point(leg),
                "servo {i}: healed"
            );
        }
    }

    fn servo_event(ticks: [u16; JOINTS], at: u64) -> Event {
        Event::ServoStates {
            states: states(ticks),
            received_ns: at,
        }
    }

    /// The largest joint turn (planar leg model) between two sets of feet, rad.
    fn largest_turn(core: &GaitCore, a: &[[f64; 3]; LEGS], b: &[[f64; 3]; LEGS]) -> f64 {
        let g = core.gait();
        let mut worst: f64 = 0.0;
        for leg in 0..LEGS {
            let x = leg_angles(g.description(), g.workspace(), leg, a[leg]).expect("reachable");
            let y = leg_angles(g.description(), g.workspace(), leg, b[leg]).expect("reachable");
            for j in 0..3 {
                worst = worst.max((x[j] - y[j]).abs());
            }
        }
        worst
    }

    /// The servos' own per-period bound: their saturation speed over the rate (the gait plans
    /// at `servo_speed_fraction` of it and lets swings use headroom up to 95 % of it).
    fn servo_bound(core: &GaitCore) -> f64 {
        let g = core.gait();
        g.description().servo.model.saturation_deg_s.to_radians() / g.config().rate_hz
    }

    fn command(velocity: [f64; 2], yaw: f64, at: u64) -> Event {
        Event::Command {
            command: MotionCommand {
                velocity_m_s: velocity,
                yaw_rate_rad_s: yaw,
                ..MotionCommand::default()
            },
            received_ns: at,
        }
    }

    /// A random pose with every foot anywhere in its workspace.
    fn random_pose(core: &GaitCore, rng: &mut Rng) -> [[f64; 3]; LEGS] {
        let ws = core.gait().workspace();
        std::array::from_fn(|leg| {
            loop {
                let (d_lo, d_hi) = ws.depth_range();
                let depth = rng.within(d_lo, d_hi);
                let bx = ws.point_box(leg, depth);
                let r = rng.within(bx.r_lo, bx.r_hi);
                let b = rng.within(bx.b_lo, bx.b_hi);
                let xy = ws.frame(leg).from_polar(r, b);
                let p = [xy[0], xy[1], -depth];
                if ws.contains(leg, p) {
                    break p;
                }
            }
        })
    }

    /// Runs `core` from the servos' pose `ticks` for `periods` ticks under `cmd` (the servos
    /// following perfectly: states from each published target), checking every step; returns
    /// the last targets.
    fn run_checked(
        core: &mut GaitCore,
        ticks: [u16; JOINTS],
        periods: u64,
        cmd: ([f64; 2], f64),
        label: &str,
    ) -> FootTargets {
        let p = core.period_ns();
        let bound = servo_bound(core) * (1.0 + 1e-9);
        let plan = core.gait().joint_step_bound_rad() * (1.0 + 1e-9);
        let mut prev = core.chain.feet_from_ticks(&ticks);
        let mut last = FootTargets::default();
        let t0 = core.last_tick_ns.map_or(T0, |t| t + p);
        core.handle(servo_event(ticks, t0));
        for k in 0..periods {
            let t = t0 + k * p;
            core.handle(command(cmd.0, cmd.1, t));
            let settling = core.gait().settling();
            let out = core.handle(Event::Tick { now_ns: t });
            let f = out.publish.expect("started: every tick publishes").targets;
            let turn = largest_turn(core, &prev, &f.feet_m);
            let limit = if settling { plan } else { bound };
            assert!(
                turn <= limit,
                "{label}, period {k} (settling {settling}): a joint turns {:.2} deg, bound {:.2}",
                turn.to_degrees(),
                limit.to_degrees()
            );
            for (leg, q) in f.feet_m.iter().enumerate() {
                assert!(
                    core.gait().workspace().contains(leg, *q),
                    "{label}, period {k}: leg {leg} at {q:?}"
                );
            }
            prev = f.feet_m;
            last = f;
            core.handle(servo_event(ticks_for(core, &f.feet_m), t + p / 2));
        }
        assert_eq!(core.gait().stats().workspace_corrections, 0, "{label}");
        last
    }

    #[test]
    fn a_gait_restarted_while_a_leg_is_out_stands_on_the_others_and_parks_it_again() {
        // The states a restarted gait finds while a leg is out: its foot up (parked) with one
        // servo limp (overloaded: torque off, the bit set) or silent (the reading the bus
        // kept). Each leg, each fault, each of its servos: the body is taken up on the other
        // five (their feet stay, within the ticks' rounding), the failed foot is not put down,
        // and it is parked from the first targets on.
        let core0 = core_at(50.0);
        let stance = *core0.gait().feet();
        let h = -stance[0][2];
        let mut cases = 0;
        for leg in 0..LEGS {
            for servo in leg * 3..leg * 3 + 3 {
                for silent in [false, true] {
                    let mut core = core_at(50.0);
                    let mut pose = stance;
                    pose[leg][2] += 0.04;
                    let ticks = ticks_for(&core, &pose);
                    let mut s = states(ticks);
                    s.goal_ticks = ticks;
                    if silent {
                        s.online[servo] = 0;
                    } else {
                        s.torque_enabled[servo] = 0;
                        s.error_bits[servo] = hexapod_types::servo_error::OVERLOAD;
                        // what its register last said, not where it hangs
                        s.goal_ticks[servo] = ticks[servo].saturating_sub(60);
                    }
                    core.handle(Event::ServoStates {
                        states: s,
                        received_ns: T0,
                    });
                    assert!(core.started());
                    let what = format!("leg {leg}, servo {servo}, silent {silent}");
                    let from = core.chain.feet_from_ticks(&ticks);
                    let mut out = core.handle(Event::Tick { now_ns: T0 + MS });
                    let f = out.publish.expect("started").targets;
                    assert_eq!(usize::from(f.parked_leg), leg + 1, "{what}");
                    assert_ne!(f.flags & feet_flags::LEG_PARKED, 0, "{what}");
                    assert!(
                        (f.body_height_m - h).abs() < 1e-3,
                        "{what}: {}",
                        f.body_height_m
                    );
                    for l in (0..LEGS).filter(|l| *l != leg) {
                        let d = (0..3)
                            .map(|i| (f.feet_m[l][i] - from[l][i]).powi(2))
                            .sum::<f64>();
                        assert!(d.sqrt() < 1e-3, "{what}: foot {l} moved {:.4} m", d.sqrt());
                    }
                    // (parked: where the fault found it, or at its park point, 3 cm up at least)
                    let up = from[leg][2].min(-h + 0.03);
                    for k in 0..50 {
                        let t = T0 + (2 + k) * core.period_ns();
                        out = core.handle(Event::Tick { now_ns: t });
                        let f = out.publish.expect("published").targets;
                        assert_eq!(usize::from(f.parked_leg), leg + 1, "{what}, tick {k}");
                        assert!(
                            f.feet_m[leg][2] >= up - 1e-6,
                            "{what}, tick {k}: the failed foot went down to {:.4} (floor {:.4})",
                            f.feet_m[leg][2],
                            -h
                        );
                    }
                    cases += 1;
                }
            }
        }
        assert_eq!(cases, 36);
    }

    #[test]
    fn a_gait_restarted_with_two_legs_out_parks_none_and_settles_every_foot_within_the_bound() {
        // Two legs failed (LM limp, RF silent), LM's foot up: nothing is parked (the body
        // stands on six), the states say so, and every foot, LM's too, settles onto the plane
        // no faster than the per-period joint bound.
        let mut core = core_at(50.0);
        let mut pose = *core.gait().feet();
        pose[1][2] += 0.04;
        let ticks = ticks_for(&core, &pose);
        let mut s = states(ticks);
        s.goal_ticks = ticks;
        s.torque_enabled[4] = 0;
        s.error_bits[4] = hexapod_types::servo_error::OVERLOAD;
        s.online[9] = 0;
        core.handle(Event::ServoStates {
            states: s,
            received_ns: T0,
        });
        assert!(core.started());
        let mut prev = core.chain.feet_from_ticks(&ticks);
        for k in 0..100 {
            let out = core.handle(Event::Tick {
                now_ns: T0 + (1 + k) * core.period_ns(),
            });
            let f = out.publish.expect("started").targets;
            assert_eq!(f.parked_leg, 0, "tick {k}");
            assert_ne!(f.flags & feet_flags::LEGS_FAULTY, 0, "tick {k}");
            let turn = largest_turn(&core, &prev, &f.feet_m);
            assert!(
                turn <= core.gait().joint_step_bound_rad() * (1.0 + 1e-9),
                "tick {k}: a joint turned {turn} rad"
            );
            prev = f.feet_m;
        }
        // LM's foot is down on the plane with the others
        let h = -prev.iter().map(|q| q[2]).sum::<f64>() / LEGS as f64;
        assert!(
            (prev[1][2] + h).abs() < 2e-3,
            "LM at {} against {}",
            prev[1][2],
            -h
        );
    }

    #[test]
    fn before_the_first_servo_states_nothing_is_published_and_their_pose_starts_the_gait() {
        let mut core = core_at(50.0);
        let p = core.period_ns();
        for k in 0..5 {
            let out = core.handle(Event::Tick { now_ns: T0 + k * p });
            assert_eq!(out.publish, None, "tick {k}: not started");
        }
        assert_eq!(core.stats().waiting_ticks, 5);
        // states with servos of two legs that never answered (offline, nothing read), or of a
        // bus that read nothing, do not tell where the legs are: still waiting
        let pose = random_pose(&core, &mut Rng(7));
        let ticks = ticks_for(&core, &pose);
        for j in 0..JOINTS {
            let mut unread = states(ticks);
            for i in [j, (j + 3) % JOINTS] {
                unread.online[i] = 0;
                unread.present_ticks[i] = 0;
            }
            core.handle(Event::ServoStates {
                states: unread,
                received_ns: T0 + 5 * p,
            });
            assert!(
                !core.started(),
                "servos {j} and {} never read",
                (j + 3) % JOINTS
            );
        }
        core.handle(Event::ServoStates {
            states: ServoStates::default(),
            received_ns: T0 + 5 * p,
        });
        assert!(!core.started(), "nothing read");
        assert!(
            core.handle(Event::Tick { now_ns: T0 + 6 * p })
                .publish
                .is_none()
        );
        // a silent servo with the reading the bus kept from before (a gait restarted while a
        // servo is out): it holds its last goal, so its leg is known; started from their pose,
        // the first targets one bounded step from it
        let mut silent = states(ticks);
        silent.online[4] = 0;
        core.handle(Event::ServoStates {
            states: silent,
            received_ns: T0 + 6 * p,
        });
        assert!(core.started());
        assert_eq!(core.gait().stats().taken_up, 1);
        let out = core.handle(Event::Tick { now_ns: T0 + 7 * p });
        let f = out.publish.expect("started").targets;
        // the silent servo's leg (LM) is out: parked from rest at once
        assert_eq!(
            out.notices.iter().collect::<Vec<_>>(),
            vec![Notice::LegParked(1)]
        );
        let from = core.chain.feet_from_ticks(&ticks);
        let turn = largest_turn(&core, &from, &f.feet_m);
        assert!(turn <= core.gait().joint_step_bound_rad() * (1.0 + 1e-9));
        // the body height is the standing feet's mean depth (inside the height range): the
        // silent servo's leg is out
        let mean = -from
            .iter()
            .enumerate()
            .filter(|(l, _)| *l != 1)
            .map(|(_, q)| q[2])
            .sum::<f64>()
            / 5.0;
        let (lo, hi) = core.gait().description().height_range_m();
        assert!(
            (f.body_height_m - mean).abs() < 1e-12 || mean < lo || mean > hi,
            "{} against {mean}",
            f.body_height_m
        );
    }

    /// A servo the states never read (a servo-bus restarted while it was dead goes on without
    /// it and writes nothing to it), each of the 18 in turn: the gait starts from the others'
    /// pose at once, the servo's leg parked; the other legs' first targets are one bounded step
    /// from where they stand, and the unread servo's target is its park point's. Before, it
    /// waited 500 ms and started from its default stance (a 94-tick step).
    #[test]
    fn a_servo_never_read_starts_the_gait_with_its_leg_parked() {
        for j in 0..JOINTS {
            let leg = j / 3;
            let mut core = core_at(50.0);
            let p = core.period_ns();
            let pose = random_pose(&core, &mut Rng(11 + j as u64));
            let ticks = ticks_for(&core, &pose);
            let mut unread = states(ticks);
            unread.online[j] = 0;
            unread.present_ticks[j] = 0;
            // the park point of the gait as it is before the take-up (its default stance)
            let park_at = core.gait().park_point(leg);
            let park = ticks_for(&core, &[park_at; LEGS]);
            core.handle(Event::ServoStates {
                states: unread,
                received_ns: T0,
            });
            assert!(core.started(), "servo {j} never read");
            // taken up: every servo read where it is, the unread one at the park point's angle
            let taken = *core.gait().feet();
            let taken_ticks = ticks_for(&core, &taken);
            for i in (0..JOINTS).filter(|i| *i != j) {
                assert!(
                    taken_ticks[i].abs_diff(ticks[i]) <= 1,
                    "servo {j} unread: servo {i} taken up at {} against {}",
                    taken_ticks[i],
                    ticks[i]
                );
            }
            // the unread servo as near the park point as the IK's own angle for it would be
            let near = |k: u16| {
                let mut t = ticks;
                t[j] = k;
                let q = core.chain.feet_from_ticks(&t)[leg];
                (0..3)
                    .map(|a| (q[a] - park_at[a]).powi(2))
                    .sum::<f64>()
                    .sqrt()
            };
            assert!(
                near(taken_ticks[j]) <= near(park[j]) + 1e-3,
                "servo {j}: taken up {} m from its park point, the IK's tick {} m",
                near(taken_ticks[j]),
                near(park[j])
            );
            let out = core.handle(Event::Tick { now_ns: T0 + p });
            let f = out.publish.expect("started").targets;
            assert_eq!(f.parked_leg as usize, leg + 1, "servo {j}");
            assert!(
                out.notices
                    .iter()
                    .any(|n| n == Notice::LegParked(leg as u8)),
                "servo {j}"
            );
            let turn = largest_turn(&core, &taken, &f.feet_m);
            assert!(
                turn <= core.gait().joint_step_bound_rad() * (1.0 + 1e-9),
                "servo {j}: a joint turned {turn} rad"
            );
        }
    }

    #[test]
    fn without_servo_states_the_gait_starts_from_its_default_stance_after_half_a_second() {
        for rate in [20.0, 50.0, 333.0] {
            let mut core = core_at(rate);
            let mut fresh = core_at(rate);
            let p = core.period_ns();
            let mut said = Vec::new();
            let mut first = None;
            for k in 0..(STARTUP_WAIT_NS / p + 3) {
                let out = core.handle(Event::Tick { now_ns: T0 + k * p });
                said.extend(out.notices.iter());
                if let Some(f) = out.publish {
                    first.get_or_insert((k, f));
                }
            }
            let (k, f) = first.expect("started after the wait");
            assert_eq!(k * p, STARTUP_WAIT_NS.div_ceil(p) * p, "{rate} Hz");
            assert_eq!(said, [Notice::StartedWithoutServoStates], "{rate} Hz: once");
            // the default stance, as a fresh gait (and on_tick, which does not wait) has it
            let (g, notices) = fresh.on_tick(T0 + k * p);
            assert_eq!(f.targets, g.targets, "{rate} Hz");
            assert!(notices.is_empty());
            assert_eq!(core.gait().stats().taken_up, 0);
            // servo states after the start change nothing
            core.handle(servo_event([512; JOINTS], T0 + (k + 3) * p));
            assert_eq!(core.gait().stats().taken_up, 0);
        }
    }

    /// Servos at the default stance, each lagging a few ticks (a servo holding weight): the
    /// gait keeps its own state, exactly as if it had started without them.
    #[test]
    fn a_pose_within_the_servos_compliance_of_the_stance_is_the_gait_own() {
        let mut core = core_at(50.0);
        let mut blind = core_at(50.0);
        let stance = *core.gait().feet();
        let mut ticks = ticks_for(&core, &stance);
        for (i, t) in ticks.iter_mut().enumerate() {
            *t = t.wrapping_add_signed([-9, 0, 9, 5, -5][i % 5]);
        }
        core.handle(servo_event(ticks, T0));
        assert!(core.started());
        assert_eq!(core.gait().stats().taken_up, 0);
        for k in 0..50 {
            let t = T0 + k * core.period_ns();
            core.handle(command([0.08, 0.0], 0.2, t));
            blind.handle(command([0.08, 0.0], 0.2, t));
            let a = core.handle(Event::Tick { now_ns: t }).publish;
            let (b, _) = blind.on_tick(t);
            assert_eq!(a, Some(b), "tick {k}");
            core.handle(servo_event(ticks, t + 1));
        }
        // ... while 30 ticks off on one joint is a pose to take up
        let mut far = ticks_for(&core, &stance);
        far[4] += 30;
        let mut core = core_at(50.0);
        core.handle(servo_event(far, T0));
        assert_eq!(core.gait().stats().taken_up, 1);
    }

    #[test]
    fn feet_anywhere_in_the_workspace_at_start_step_home_within_the_servos_bound() {
        let mut rng = Rng(0x5eed_1234_abcd);
        for rate in [50.0, 100.0] {
            for case in 0..12 {
                let mut core = core_at(rate);
                let pose = random_pose(&core, &mut rng);
                let ticks = ticks_for(&core, &pose);
                let periods = (12.0 * rate) as u64;
                let label = format!("{rate} Hz, pose {case}");
                let last = run_checked(&mut core, ticks, periods, ([0.0; 2], 0.0), &label);
                assert!(core.gait().stats().taken_up == 1, "{label}");
                assert!(!core.gait().settling(), "{label}: settled");
                // standing: every foot back on the default stance at the body's height
                let home = core.gait().default_stance();
                for (leg, (f, h)) in last.feet_m.iter().zip(home).enumerate() {
                    let d = (f[0] - h[0]).hypot(f[1] - h[1]);
                    assert!(
                        d <= core.gait().config().min_step_m + 1e-9,
                        "{label}: leg {leg} {:.1} mm from its stance",
                        d * 1e3
                    );
                    assert!(
                        (f[2] + last.body_height_m).abs() < 1e-9,
                        "{label}: on the plane"
                    );
                }
            }
        }
    }

    /// A walking gait killed mid-walk (legs in the air, far from the stance) and a new one
    /// started from its pose: the new one walks on from there, every step within the bound.
    #[test]
    fn a_restart_mid_walk_goes_on_from_the_pose_within_the_bound() {
        for (v, w) in [([0.12, 0.0], 0.0), ([0.0, 0.1], 0.4), ([-0.08, 0.05], -0.6)] {
            let mut old = core_at(50.0);
            let p = old.period_ns();
            let mut last = None;
            for k in 0..150 {
                let t = T0 + k * p;
                old.handle(command(v, w, t));
                last = old.handle(Event::Tick { now_ns: t }).publish;
            }
            let killed = last.expect("published").targets;
            assert!(
                killed.phase.contains(&hexapod_types::phase::SWING),
                "{v:?}: a leg in the air"
            );
            let mut new = core_at(50.0);
            let ticks = ticks_for(&new, &killed.feet_m);
            let label = format!("restart walking {v:?} {w}");
            run_checked(&mut new, ticks, 400, (v, w), &label);
            assert_eq!(new.gait().stats().taken_up, 1, "{label}");
            assert!(new.gait().stats().moved_path_m > 0.5 * v[0].hypot(v[1]) * 6.0);
            // and then, stopped, the feet go home as after any walk
            let here = ticks_for(&new, new.gait().feet());
            let last = run_checked(&mut new, here, 600, ([0.0; 2], 0.0), &label);
            assert!(last.body_velocity_m_s == [0.0; 2], "{label}");
        }
    }

    /// Servo states stop for 1..=8 periods at 50 Hz and 1..=12 at 100 Hz: up to 100 ms of silence
    /// changes nothing; from the first tick past it the gait holds (same feet, HOLDING, no
    /// motion, said once) until states come back.
    #[test]
    fn silent_servo_states_hold_the_targets_after_100_ms() {
        for rate in [50.0, 100.0] {
            let n_max = if rate == 50.0 { 8 } else { 12 };
            for silent in 1..=n_max {
                let mut core = core_at(rate);
                let mut reference = core_at(rate);
                let p = core.period_ns();
                let stance = *core.gait().feet();
                let ticks = ticks_for(&core, &stance);
                core.handle(servo_event(ticks, T0));
                reference.handle(servo_event(ticks, T0));
                let mut said = Vec::new();
                let mut before = None;
                for k in 0..(60 + silent) {
                    let t = T0 + k * p;
                    for c in [&mut core, &mut reference] {
                        c.handle(command([0.1, 0.0], 0.0, t));
                    }
                    // states at every tick, stopping after tick 40 for `silent` periods (core)
                    let quiet = k > 40 && k <= 40 + silent;
                    let a = core.handle(Event::Tick { now_ns: t });
                    let b = reference.handle(Event::Tick { now_ns: t });
                    said.extend(a.notices.iter());
                    let a = a.publish.expect("started").targets;
                    let b = b.publish.expect("started").targets;
                    // the latest states before tick k > 40 came just after tick 40, until the
                    // ones just after tick 41 + silent
                    let age = (k.saturating_sub(40) * p).saturating_sub(1);
                    let held_now = k > 40 && age > SERVO_STATES_TIMEOUT_NS && k <= 41 + silent;
                    if !held_now {
                        if k <= 40 || core.stats().held_ticks == 0 {
                            assert_eq!(a, b, "{rate} Hz, {silent} silent, tick {k}");
                        }
                    } else {
                        let held: FootTargets = before.expect("a tick before");
                        assert_eq!(a.feet_m, held.feet_m, "{rate} Hz, tick {k}: held");
                        assert_eq!(a.flags, feet_flags::HOLDING);
                        assert_eq!(a.body_velocity_m_s, [0.0; 2]);
                    }
                    before = Some(a);
                    let s = servo_event(ticks_for(&core, &a.feet_m), t + 1);
                    if !quiet {
                        core.handle(s);
                    }
                    reference.handle(servo_event(ticks_for(&reference, &b.feet_m), t + 1));
                }
                // ticks 41..=41 + silent see the states of tick 40, (k - 40) periods old
                let holds = (41..=41 + silent)
                    .filter(|k| (k - 40) * p - 1 > SERVO_STATES_TIMEOUT_NS)
                    .count() as u64;
                assert_eq!(core.stats().held_ticks, holds, "{rate} Hz, {silent} silent");
                let expected: Vec<Notice> = if holds > 0 {
                    vec![Notice::ServoStatesSilent]
                } else {
                    vec![]
                };
                assert_eq!(said, expected, "{rate} Hz, {silent} silent");
                assert!(!core.holding(), "resumed");
            }
        }
    }

    /// States back after a hold: at the held pose the gait goes on with its own state (a swing
    /// in the air resumes); from another pose (the servos moved meanwhile) it takes that up,
    /// every step within the bound.
    #[test]
    fn states_resuming_after_a_hold_resume_from_where_the_servos_are() {
        let mut core = core_at(50.0);
        let p = core.period_ns();
        let ticks = ticks_for(&core, core.gait().feet());
        core.handle(servo_event(ticks, T0));
        let mut t = T0;
        let mut last = None;
        for _ in 0..100 {
            core.handle(command([0.1, 0.0], 0.0, t));
            let f = core
                .handle(Event::Tick { now_ns: t })
                .publish
                .expect("started");
            core.handle(servo_event(ticks_for(&core, &f.targets.feet_m), t + 1));
            last = Some(f.targets);
            t += p;
        }
        // silence for a second: held from the first tick more than 100 ms after the last states
        let mut held: Option<FootTargets> = None;
        let resume_at = t + 50 * p;
        while t < resume_at {
            core.handle(command([0.1, 0.0], 0.0, t));
            let f = core
                .handle(Event::Tick { now_ns: t })
                .publish
                .expect("held");
            if core.holding() {
                let h = *held.get_or_insert(last.expect("a tick before"));
                assert_eq!(f.targets.feet_m, h.feet_m);
            }
            last = Some(f.targets);
            t += p;
        }
        assert!(core.holding());
        let held = held.expect("held");
        // back at the held pose: the gait's own state goes on
        let mut same = core.clone();
        same.handle(servo_event(ticks_for(&same, &held.feet_m), t));
        assert!(!same.holding());
        assert_eq!(same.gait().stats().taken_up, 0);
        let f = same
            .handle(Event::Tick { now_ns: t })
            .publish
            .expect("resumed");
        assert_eq!(f.targets.flags & feet_flags::HOLDING, 0);
        let turn = largest_turn(&same, &held.feet_m, &f.targets.feet_m);
        assert!(turn <= servo_bound(&same));
        // the servos elsewhere (a pose far from the held one): taken up, within the bound
        let far = random_pose(&core, &mut Rng(99));
        let ticks = ticks_for(&core, &far);
        core.handle(servo_event(ticks, t));
        assert!(!core.holding());
        assert_eq!(core.gait().stats().taken_up, 1);
        run_checked(&mut core, ticks, 300, ([0.1, 0.0], 0.0), "resumed far");
    }

    /// The ik dies while the bus goes on answering: at every rate a user can set (20 to 1000 Hz)
    /// and for silences from under the limit to a second, the gait walks on while its oldest
    /// unanswered targets (those of the first tick after the ik's last answer) are at most 10 ms
    /// old, holds (same feet, HOLDING, said once) from the first tick past that although the
    /// servo states keep coming, and the first answer after the silence ends the hold with the
    /// gait's state where it stopped: the next targets are one ordinary period on from the held
    /// ones.
    #[test]
    fn a_silent_ik_holds_the_targets_while_the_servo_states_go_on() {
        for rate in [20.0, 50.0, 100.0, 500.0, 1000.0] {
            for silent_ms in [5, 10, 20, 30, 100, 250, 1000] {
                let label = format!("{rate} Hz, ik silent {silent_ms} ms");
                let mut core = core_at(rate);
                let p = core.period_ns();
                let ticks = ticks_for(&core, core.gait().feet());
                core.handle(servo_event(ticks, T0));
                let walk_ticks = (2.0 * rate) as u64;
                let quiet_from = T0 + walk_ticks * p;
                let quiet_until = quiet_from + silent_ms * MS;
                let end = quiet_until + 400 * MS;
                // the ik answers each tick's targets 1 ns after the tick
                let (mut t, mut answered_tick) = (T0, T0);
                let (mut said, mut held, mut expected_held) = (Vec::new(), 0u64, 0u64);
                let mut prev: Option<FootTargets> = None;
                let mut largest_walk_step: f64 = 0.0;
                let mut after_resume = None;
                let mut answered_since_tick = false;
                while t < end {
                    core.handle(command([0.1, 0.0], 0.0, t));
                    let out = core.handle(Event::Tick { now_ns: t });
                    said.extend(out.notices.iter());
                    // the estimate says whether this tick found an answer (a replay's only way
                    // to know it), holding or not
                    let o = out.odometry.expect("an estimate with every targets");
                    assert_eq!(
                        o.flags & odometry_flags::IK_ANSWERED != 0,
                        answered_since_tick,
                        "{label}, t {}",
                        t - T0
                    );
                    answered_since_tick = false;
                    let f = out.publish.expect("started").targets;
                    let oldest_unanswered = answered_tick + p;
                    let should_hold = t.saturating_sub(oldest_unanswered) > JOINTS_ANSWER_NS;
                    assert_eq!(core.holding(), should_hold, "{label}, t {}", t - T0);
                    if let Some(b) = prev {
                        let step = (0..LEGS)
                            .map(|l| {
                                (0..3)
                                    .map(|i| (f.feet_m[l][i] - b.feet_m[l][i]).abs())
                                    .fold(0.0, f64::max)
                            })
                            .fold(0.0, f64::max);
                        if should_hold {
                            expected_held += 1;
                            assert_eq!(f.feet_m, b.feet_m, "{label}: held");
                            assert_eq!(f.flags, feet_flags::HOLDING, "{label}");
                        } else if t < quiet_from {
                            largest_walk_step = largest_walk_step.max(step);
                        } else if b.flags == feet_flags::HOLDING {
                            after_resume = Some(step);
                        }
                    }
                    if should_hold {
                        held += 1;
                    }
                    prev = Some(f);
                    // the bus answers every tick; the ik only outside its silence
                    core.handle(servo_event(ticks_for(&core, &f.feet_m), t + 1));
                    if !(quiet_from..quiet_until).contains(&t) {
                        core.handle(Event::Joints { received_ns: t + 1 });
                        answered_tick = t;
                        answered_since_tick = true;
                    }
                    t += p;
                }
                assert_eq!(held, expected_held, "{label}");
                assert_eq!(core.stats().held_ticks, held, "{label}");
                let want: Vec<Notice> = if held > 0 {
                    vec![Notice::JointsSilent]
                } else {
                    vec![]
                };
                assert_eq!(said, want, "{label}");
                if silent_ms >= 100 {
                    assert!(held > 0, "{label}: a long silence holds");
                }
                if held > 0 {
                    let step = after_resume.expect("walked on after the hold");
                    assert!(
                        step <= largest_walk_step + 1e-9 && step > 0.0,
                        "{label}: resumed with a step of {step} m (walking: {largest_walk_step})"
                    );
                }
                assert!(!core.holding(), "{label}: resumed");
            }
        }
    }

    /// A gait killed mid-walk while its servos sag under load (each present position up to 25
    /// ticks short of its goal, in either direction): with the goals in the states, the new
    /// gait's first targets are exactly those of a gait that found the servos at their goals (the
    /// sag changes nothing); with the goals unknown (all 0, a bus that has not read them), exactly
    /// those of one that found them where they sag (and so with a servo limp).
    #[test]
    fn a_restart_takes_up_the_goals_the_servos_hold_not_where_they_sag() {
        let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
        let first_targets = |s: ServoStates, v: [f64; 2], w: f64| {
            let mut new = core_at(50.0);
            new.handle(Event::ServoStates {
                states: s,
                received_ns: T0,
            });
            assert!(new.started());
            new.handle(command(v, w, T0));
            new.handle(Event::Tick { now_ns: T0 })
                .publish
                .expect("started")
                .targets
        };
        for (v, w) in [
            ([0.1, 0.0], 0.0),
            ([0.0, -0.08], 0.3),
            ([-0.05, 0.05], -0.5),
        ] {
            let mut old = core_at(50.0);
            let p = old.period_ns();
            let mut last = None;
            for k in 0..120 {
                let t = T0 + k * p;
                old.handle(command(v, w, t));
                last = old.handle(Event::Tick { now_ns: t }).publish;
            }
            let killed = last.expect("published").targets;
            let goals = ticks_for(&old, &killed.feet_m);
            let sagged: [u16; JOINTS] = core::array::from_fn(|i| {
                let sag = (rng.next() * 50.0 - 25.0).round() as i32;
                (i32::from(goals[i]) + sag).clamp(0, 1023) as u16
            });
            assert_ne!(sagged, goals);
            let mut known = states(sagged);
            known.goal_ticks = goals;
            assert_eq!(known.held_ticks(), goals);
            assert_eq!(states(sagged).held_ticks(), sagged);
            // a limp servo holds nothing, whatever its goal register says: it is taken up
            // where it is, every other servo at its goal
            for limp_joint in 0..JOINTS {
                let mut limp = known;
                limp.torque_enabled[limp_joint] = 0;
                let want: [u16; JOINTS] =
                    core::array::from_fn(|i| if i == limp_joint { sagged[i] } else { goals[i] });
                assert_eq!(limp.held_ticks(), want, "joint {limp_joint} limp");
            }
            let from_goals = first_targets(known, v, w);
            assert_eq!(
                from_goals.feet_m,
                first_targets(states(goals), v, w).feet_m,
                "{v:?}"
            );
            let from_present = first_targets(states(sagged), v, w);
            assert_ne!(
                from_present.feet_m, from_goals.feet_m,
                "{v:?}: the sag matters without goals"
            );
        }
    }

    /// The plant dies while the gait walks on blind until the states' timeout: the hold holds
    /// the targets whose goals the last states carried (not the blind ones). States back with the
    /// goals of those or of targets up to 8 periods older (a plant resumed from an older
    /// snapshot) take the gait back to the state that published them, and it walks on one
    /// ordinary period from what the servos hold; goals newer than the held ones (a bus that
    /// wrote once more after its last states) or near them go on without a take-up; goals far
    /// from them all (the robot sat down meanwhile) are taken up.
    ///
    /// The same with a leg out (LM femur limp, hanging 80 ticks off its goal register): the
    /// other five legs tell the hold and the rewind (before, one failed servo cost both, and a
    /// restarted plant stepped the targets back by 41 ticks).
    #[test]
    fn the_hold_holds_what_the_servos_hold_and_states_back_rewind_to_their_goals() {
        for limp in [None, Some(4)] {
            hold_and_rewind(limp);
        }
    }

    fn hold_and_rewind(limp: Option<usize>) {
        // what the servos hold when the states come back: the goals of the targets j periods
        // before the last reported; of the first blind ones; 8 mm off the last reported; far
        #[derive(Debug, Clone, Copy)]
        enum Back {
            Older(usize),
            Newer,
            Near,
            Far,
        }
        let cases = (0..=8)
            .map(Back::Older)
            .chain([Back::Newer, Back::Near, Back::Far]);
        for back in cases {
            let label = format!("{back:?}, limp {limp:?}");
            let mut core = core_at(50.0);
            let p = core.period_ns();
            let mut t = T0;
            let mut walked: Vec<FootTargets> = Vec::new();
            let with_goals = |core: &GaitCore, feet: &[[f64; 3]; LEGS]| {
                let ticks = ticks_for(core, feet);
                let mut s = states(ticks);
                s.goal_ticks = ticks;
                if let Some(j) = limp {
                    s.torque_enabled[j] = 0;
                    s.present_ticks[j] = s.present_ticks[j].saturating_add(80);
                }
                s
            };
            let s0 = with_goals(&core, core.gait().feet());
            core.handle(Event::ServoStates {
                states: s0,
                received_ns: t,
            });
            let mut largest: f64 = 0.0;
            let mut held = None;
            for k in 0..170 {
                core.handle(command([0.1, 0.0], 0.0, t));
                let f = core
                    .handle(Event::Tick { now_ns: t })
                    .publish
                    .expect("started");
                if f.targets.flags & feet_flags::HOLDING != 0 {
                    held.get_or_insert(f.targets);
                    t += p;
                    continue;
                }
                if let Some(b) = walked.last() {
                    largest = largest.max(feet_step(&b.feet_m, &f.targets.feet_m));
                }
                walked.push(f.targets);
                // the plant dies after answering tick 149
                if k < 150 {
                    core.handle(Event::ServoStates {
                        states: with_goals(&core, &f.targets.feet_m),
                        received_ns: t + 1,
                    });
                }
                t += p;
            }
            assert!(core.holding(), "{label}");
            assert!(
                walked.len() > 151,
                "{label}: walked on blind for the timeout"
            );
            let reported = walked[149];
            let held = held.expect("held");
            assert_eq!(
                held.feet_m, reported.feet_m,
                "{label}: holds what the servos hold"
            );
            let stats = *core.gait().stats();
            let servos = match back {
                Back::Older(j) => walked[149 - j].feet_m,
                Back::Newer => walked[150].feet_m,
                Back::Near => {
                    let mut off = reported.feet_m;
                    for foot in &mut off {
                        foot[0] += 0.008;
                    }
                    off
                }
                Back::Far => {
                    // sat down: the feet drawn in and up by the body's weight on limp legs
                    let mut crouch = reported.feet_m;
                    for foot in &mut crouch {
                        foot[0] *= 0.85;
                        foot[1] *= 0.85;
                        foot[2] += 0.05;
                    }
                    crouch
                }
            };
            core.handle(Event::ServoStates {
                states: with_goals(&core, &servos),
                received_ns: t,
            });
            assert!(!core.holding(), "{label}");
            core.handle(command([0.1, 0.0], 0.0, t));
            let next = core.handle(Event::Tick { now_ns: t }).publish.expect("on");
            let after = core.gait().stats();
            let (taken, rewound) = match back {
                Back::Older(j) => (0, u64::from(j > 0)),
                Back::Newer | Back::Near => (0, 0),
                Back::Far => (1, 0),
            };
            assert_eq!(after.taken_up, stats.taken_up + taken, "{label}");
            assert_eq!(after.rewound, stats.rewound + rewound, "{label}");
            if matches!(back, Back::Older(_) | Back::Newer) {
                let step = feet_step(&servos, &next.targets.feet_m);
                assert!(
                    step <= largest + 1e-9,
                    "{label}: resumed with a step of {step} m from what the servos hold (walking: {largest} m)"
                );
            }
        }
    }

    /// The largest coordinate change of any foot between two sets of targets, metres.
    fn feet_step(a: &[[f64; 3]; LEGS], b: &[[f64; 3]; LEGS]) -> f64 {
        (0..LEGS)
            .flat_map(|l| (0..3).map(move |i| (a[l][i] - b[l][i]).abs()))
            .fold(0.0, f64::max)
    }
}

/// The closed loop through the core: servo states and IMU samples in, the corrected walk out.
#[cfg(test)]
mod closed_loop_tests {
    use super::*;
    use crate::GaitConfig;
    use hexapod_types::{JOINTS, RobotDescription, imu_status, odometry_status};

    const MS: u64 = 1_000_000;
    const T0: u64 = 10_000 * MS;

    /// A core with the closed loop on (the velocity corrected too) or off.
    fn core(closed_loop: bool) -> GaitCore {
        let mut cfg = GaitConfig::default();
        cfg.closed_loop.enabled = closed_loop;
        cfg.closed_loop.correct_velocity = true;
        GaitCore::new(Gait::new(&RobotDescription::phantomx(), cfg).expect("gait"))
    }

    /// A body that makes `ratio` of the motion the targets ask for and turns by itself at
    /// `drift_rad_s`, on feet that stay where they land, its legs following their targets two
    /// periods late (the servos' lag): what its servos and IMU report.
    struct Body {
        ratio: f64,
        drift_rad_s: f64,
        pose: [f64; 3],
        holds: [Option<[f64; 2]>; LEGS],
        ik: hexapod_ik::Ik,
        late: VecDeque<FootTargets>,
    }

    /// The servos' lag of [`Body`], periods.
    const LAG: usize = 2;

    impl Body {
        fn new(core: &GaitCore, ratio: f64, drift_rad_s: f64) -> Self {
            Self {
                ratio,
                drift_rad_s,
                pose: [0.0; 3],
                holds: core.gait().feet().map(|p| Some([p[0], p[1]])),
                ik: hexapod_ik::Ik::new(
                    core.gait().description(),
                    hexapod_ik::IkOptions::default(),
                ),
                late: VecDeque::new(),
            }
        }

        /// One period of the targets `f`: the body moves, and where its feet are (body frame).
        fn step(&mut self, targets: &FootTargets) -> [u16; JOINTS] {
            self.late.push_back(*targets);
            if self.late.len() > LAG + 1 {
                self.late.pop_front();
            }
            let f = self.late.front().copied().unwrap_or(*targets);
            let dt = 0.02;
            let [x, y, psi] = self.pose;
            let (s, c) = psi.sin_cos();
            let v = f.body_velocity_m_s;
            let k = self.ratio;
            self.pose = [
                x + k * (c * v[0] - s * v[1]) * dt,
                y + k * (s * v[0] + c * v[1]) * dt,
                psi + (k * f.body_yaw_rate_rad_s + self.drift_rad_s) * dt,
            ];
            let [x, y, psi] = self.pose;
            let (s, c) = psi.sin_cos();
            let mut ticks = [0u16; JOINTS];
            for leg in 0..LEGS {
                let t = f.feet_m[leg];
                let foot = if f.phase[leg] == phase::SWING {
                    self.holds[leg] = None;
                    t
                } else {
                    // a landing foot stays where its target put it in the world
                    let w = *self.holds[leg]
                        .get_or_insert([x + c * t[0] - s * t[1], y + s * t[0] + c * t[1]]);
                    let (dx, dy) = (w[0] - x, w[1] - y);
                    [c * dx + s * dy, -s * dx + c * dy, t[2]]
                };
                ticks[leg * 3..leg * 3 + 3].copy_from_slice(&self.ik.solve_leg(leg, foot).ticks);
            }
            ticks
        }
    }

    /// Walks `cmd` for `ticks` periods on a [`Body`]; the body's pose over the second half, and
    /// the estimates published.
    fn walk(
        closed_loop: bool,
        ratio: f64,
        drift: f64,
        cmd: MotionCommand,
        ticks: u64,
    ) -> ([f64; 3], [f64; 3], Vec<Odometry>) {
        let mut core = core(closed_loop);
        let mut body = Body::new(&core, ratio, drift);
        let p = core.period_ns();
        let mut ticks_now = body.step(&core.gait().pause(0));
        let mut half = [0.0; 3];
        let mut published = Vec::new();
        for k in 0..ticks {
            let t = T0 + k * p;
            let mut states = ServoStates {
                present_ticks: ticks_now,
                online: [1; JOINTS],
                torque_enabled: [1; JOINTS],
                ..ServoStates::default()
            };
            states.header.stamp_ns = t - 1;
            core.handle(Event::ServoStates {
                states,
                received_ns: t - 1,
            });
            let mut sample = ImuSample {
                status: imu_status::OK,
                ..ImuSample::default()
            };
            sample.rpy_rad[2] = body.pose[2];
            sample.header.stamp_ns = t - 1;
            core.handle(Event::Imu {
                sample,
                received_ns: t - 1,
            });
            core.handle(Event::Command {
                command: cmd,
                received_ns: t,
            });
            let out = core.handle(Event::Tick { now_ns: t });
            let f = out.publish.expect("started").targets;
            let o = out.odometry.expect("an estimate with every targets");
            published.push(o);
            ticks_now = body.step(&f);
            if k == ticks / 2 {
                half = body.pose;
            }
        }
        (half, body.pose, published)
    }

    fn per_second(a: [f64; 3], b: [f64; 3], seconds: f64) -> [f64; 3] {
        [0, 1, 2].map(|i| (b[i] - a[i]) / seconds)
    }

    /// A body that makes 90 % of its motion: open-loop it walks at 90 % of the command,
    /// closed-loop at the command (within 2 %), asking the planner for about a ninth more.
    #[test]
    fn a_body_that_falls_short_walks_at_the_command_closed_loop() {
        let cmd = MotionCommand {
            velocity_m_s: [0.06, 0.0],
            ..MotionCommand::default()
        };
        let (a, b, _) = walk(false, 0.9, 0.0, cmd, 600);
        let open = per_second(a, b, 6.0);
        assert!((open[0] - 0.054).abs() < 0.002, "open loop {open:?}");
        let (a, b, odo) = walk(true, 0.9, 0.0, cmd, 600);
        let closed = per_second(a, b, 6.0);
        assert!(
            (closed[0] - 0.06).abs() < 0.06 * 0.02,
            "closed loop {closed:?}"
        );
        let last = odo.last().expect("published");
        assert_eq!(last.status, odometry_status::OK);
        assert_ne!(last.flags & odometry_flags::CLOSED_LOOP, 0);
        assert!(
            (last.correction_velocity_m_s[0] - 0.06 / 9.0).abs() < 0.003,
            "{last:?}"
        );
        // the estimate's speed is the body's
        assert!((last.velocity_m_s[0] - 0.06).abs() < 0.006, "{last:?}");
    }

    /// A body that turns by itself at 0.01 rad/s (0.57 degrees per second): open-loop its
    /// heading goes with it, closed-loop it is held (within half a degree), by the IMU's yaw.
    #[test]
    fn the_heading_is_held_against_a_pull_to_one_side() {
        let cmd = MotionCommand {
            velocity_m_s: [0.05, 0.0],
            ..MotionCommand::default()
        };
        let (_, b, _) = walk(false, 1.0, 0.01, cmd, 500);
        assert!((b[2] - 0.1).abs() < 0.01, "open loop turned {} rad", b[2]);
        let (a, b, odo) = walk(true, 1.0, 0.01, cmd, 500);
        assert!(a[2].abs() < 0.5f64.to_radians(), "{a:?}");
        assert!(b[2].abs() < 0.5f64.to_radians(), "{b:?}");
        let last = odo.last().expect("published");
        assert!(
            (last.correction_yaw_rate_rad_s + 0.01).abs() < 0.003,
            "{last:?}"
        );
    }

    /// Off, the estimate is made and published all the same, and the targets are those of a
    /// core that never saw a servo state or an IMU sample.
    #[test]
    fn switched_off_the_walk_is_the_open_loop_one_and_the_estimate_is_still_published() {
        let cmd = MotionCommand {
            velocity_m_s: [0.05, 0.02],
            yaw_rate_rad_s: 0.1,
            ..MotionCommand::default()
        };
        let (_, b, odo) = walk(false, 0.9, 0.0, cmd, 200);
        let mut blind = core(false);
        let mut body = Body::new(&blind, 0.9, 0.0);
        body.step(&blind.gait().pause(0));
        for k in 0..200u64 {
            let t = T0 + k * blind.period_ns();
            blind.handle(Event::Command {
                command: cmd,
                received_ns: t,
            });
            let (f, _) = blind.on_tick(t);
            body.step(&f.targets);
        }
        assert_eq!(b, body.pose);
        assert_eq!(odo.len(), 200);
        assert!(
            odo.iter()
                .all(|o| o.flags & odometry_flags::CLOSED_LOOP == 0)
        );
        assert!(odo.iter().all(|o| o.correction_velocity_m_s == [0.0; 2]));
        assert_eq!(odo[0].status, odometry_status::WAITING);
        // measured on three feet or more nearly always (a tripod's change can leave two)
        let statuses: Vec<u8> = odo.iter().map(|o| o.status).collect();
        let ok = statuses
            .iter()
            .filter(|s| **s == odometry_status::OK)
            .count();
        assert!(ok > 180, "{statuses:?}");
        assert!(
            statuses[1..]
                .iter()
                .all(|s| *s == odometry_status::OK || *s == odometry_status::FEW_FEET),
            "{statuses:?}"
        );
        // the estimate follows the body: 0.9 of (0.05, 0.02) m/s
        let o = odo.last().expect("published");
        assert!((o.velocity_m_s[0] - 0.045).abs() < 0.005, "{o:?}");
    }

    /// A hold (the servo states silent) resets the correction and starts the estimate anew from
    /// the states that end it: no correction is carried across, nothing differenced over it.
    #[test]
    fn a_hold_resets_the_closed_loop() {
        let mut core = core(true);
        let p = core.period_ns();
        let stance = *core.gait().feet();
        let mut ik =
            hexapod_ik::Ik::new(core.gait().description(), hexapod_ik::IkOptions::default());
        let mut ticks = [0u16; JOINTS];
        for (leg, f) in stance.iter().enumerate() {
            ticks[leg * 3..leg * 3 + 3].copy_from_slice(&ik.solve_leg(leg, *f).ticks);
        }
        let states = ServoStates {
            present_ticks: ticks,
            online: [1; JOINTS],
            torque_enabled: [1; JOINTS],
            ..ServoStates::default()
        };
        let cmd = MotionCommand {
            velocity_m_s: [0.05, 0.0],
            ..MotionCommand::default()
        };
        // the servos report a body that does not move at all: the correction grows
        let mut t = T0;
        for _ in 0..100 {
            core.handle(Event::ServoStates {
                states,
                received_ns: t - 1,
            });
            core.handle(Event::Command {
                command: cmd,
                received_ns: t,
            });
            core.handle(Event::Tick { now_ns: t });
            t += p;
        }
        assert!(core.corrector().correction().0[0] > 0.005);
        // silent for 200 ms: held, the correction gone, the estimate waiting
        for _ in 0..10 {
            core.handle(Event::Command {
                command: cmd,
                received_ns: t,
            });
            let out = core.handle(Event::Tick { now_ns: t });
            t += p;
            if core.holding() {
                let o = out.odometry.expect("published while holding too");
                assert_eq!(o.status, odometry_status::WAITING);
                assert_eq!(o.correction_velocity_m_s, [0.0; 2]);
            }
        }
        assert!(core.holding());
        assert_eq!(core.corrector().error(), ([0.0; 2], 0.0));
    }
}
