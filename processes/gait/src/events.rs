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
//!   burst ([`Notice::UnknownMode`], [`Notice::NonFiniteCommand`]); the counts are in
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

use std::fmt;

use hexapod_types::time::carried_origin;
use hexapod_types::{FootTargets, ImuSample, MotionCommand};

use crate::gait::{Gait, GaitStats};

/// A command older than this at a tick means its source is gone: stop, nanoseconds.
pub const COMMAND_TIMEOUT_NS: u64 = 500_000_000;
/// An IMU sample older than this at a tick is not used for balancing, nanoseconds.
pub const IMU_TIMEOUT_NS: u64 = 200_000_000;
/// A tick that comes more than this many control periods after the previous one is late.
pub const LATE_TICK_PERIODS: f64 = 1.5;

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
    /// A command had a non-finite number: stopping.
    NonFiniteCommand,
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
            Self::NonFiniteCommand => write!(f, "non-finite motion command: stopping"),
        }
    }
}

/// The notices of one event: at most one of each kind, no allocation.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Notices {
    items: [Option<Notice>; 3],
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
    reported_bad: bool,
    last_tick_ns: Option<u64>,
    stats: CoreStats,
}

impl GaitCore {
    /// A core around `gait` (its configuration's rate is the tick period).
    pub fn new(gait: Gait) -> Self {
        let period_ns = (1e9 / gait.config().rate_hz).round() as u64;
        Self {
            gait,
            period_ns,
            command: None,
            imu: None,
            silent: false,
            reported_mode: None,
            reported_bad: false,
            last_tick_ns: None,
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
            } => self.imu = Some((sample, received_ns)),
            Event::CommandDeadline => self.silence(&mut out.notices),
            Event::Tick { now_ns } => out.publish = Some(self.tick(now_ns, &mut out.notices)),
        }
        out
    }

    /// [`Event::Tick`] for a caller that only ticks here (a harness that hands the inputs over
    /// with [`GaitCore::handle`] first): the targets to publish, always, and the notices.
    pub fn on_tick(&mut self, now_ns: u64) -> (Publish, Notices) {
        let mut notices = Notices::default();
        let publish = self.tick(now_ns, &mut notices);
        (publish, notices)
    }

    /// The controller.
    pub fn gait(&self) -> &Gait {
        &self.gait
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

    fn tick(&mut self, now_ns: u64, notices: &mut Notices) -> Publish {
        self.stats.ticks += 1;
        if let Some(prev) = self.last_tick_ns {
            let gap = now_ns.saturating_sub(prev) as f64 / self.period_ns as f64;
            if gap > LATE_TICK_PERIODS {
                self.stats.late_ticks += 1;
                self.stats.missed_periods += (gap.round() as u64).saturating_sub(1);
            }
        }
        self.last_tick_ns = Some(now_ns);
        let (cmd, origin_ns) = self.effective_command(now_ns);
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
        let targets = self.gait.step(&cmd, imu.as_ref());
        let after = *self.gait.stats();
        self.report(&before, &after, &cmd, notices);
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
        if after.unknown_modes > before.unknown_modes {
            if self.reported_mode != Some(cmd.mode) {
                self.reported_mode = Some(cmd.mode);
                notices.push(Notice::UnknownMode(cmd.mode));
            }
        } else if cmd.mode != 0 {
            self.reported_mode = None;
        }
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

    fn core_at(rate_hz: f64) -> GaitCore {
        let g =
            Gait::new(&RobotDescription::phantomx(), GaitConfig::at_rate(rate_hz)).expect("gait");
        GaitCore::new(g)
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
        assert_eq!(
            said,
            [
                Notice::UnknownMode(42),
                Notice::UnknownMode(43),
                Notice::NonFiniteCommand,
                Notice::NonFiniteCommand
            ]
        );
        assert_eq!(core.gait().stats().unknown_modes, 3);
        assert_eq!(core.gait().stats().bad_commands, 3);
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
