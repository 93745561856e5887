//! The servo-bus process as one event-driven core: the binary turns its wake-ups into
//! [`Input`]s, calls [`ServoCore::handle`], and publishes and prints what the [`Output`] holds.
//!
//! The rules that used to live in the binary are here, each with a unit test:
//! - **Cycle scheduling**: JointTargets start a bus cycle at once (their goals go out while they
//!   are fresh); without targets (waiting, holding, sitting, low voltage) the tick runs a cycle
//!   only when none ran for [`IDLE_CYCLE_AFTER_PERIODS`] periods, so states keep flowing at about
//!   the target rate and a tick never doubles a cycle the targets just ran.
//! - **Watchdog**: the targets' deadline passing ([`Input::TargetsLate`]) holds the last pose.
//! - **Line reports**: timeouts and bad frames are counted by the link and reported at most once
//!   per [`LINE_REPORT_EVERY_S`], as the counts of that interval, so a noisy line cannot flood the
//!   diagnostics.
//! - **Shutdown**: [`Input::Shutdown`] starts the sit-down (to the start-up pose); each tick after
//!   it runs a cycle until the driver has relaxed, or [`SIT_DOWN_TIMEOUT_S`] passed, and then
//!   torque goes off whatever happened ([`Output::finished`]).
//! - **What is a fault**: [`report`] decides which driver events are faults (a servo offline,
//!   error bits, low voltage, a port error) and which are news (back online, resumed, relaxed).
//!
//! The per-cycle rules (catching up, goal writes, which servos to read, offline and retry, error
//! bits and torque recovery, low voltage, torque refusal below the minimum at start-up) are the
//! [`Driver`]'s, which the core owns. The core has no clock (every input carries its time) and no
//! port (the bus is a [`ServoLink`]: each call is one bus operation, its return value the reply or
//! the error).

use hexapod_types::{JointTargets, RobotDescription, ServoStates};

use crate::bus::{BusCounters, BusError};
use crate::driver::{Driver, DriverConfig, Event, StartError};
use crate::link::ServoLink;

/// Without targets, a tick runs a cycle once none ran for this many periods.
pub const IDLE_CYCLE_AFTER_PERIODS: f64 = 1.5;
/// The longest the sit-down may take before torque goes off anyway, seconds.
pub const SIT_DOWN_TIMEOUT_S: f64 = 6.0;
/// Line trouble is reported at most once per this many seconds.
pub const LINE_REPORT_EVERY_S: f64 = 1.0;

/// What the process saw.
#[derive(Debug, Clone, Copy)]
pub enum Input<'a> {
    /// New joint targets (the latest of those waiting) at `now_s`.
    Targets {
        /// The targets.
        targets: &'a JointTargets,
        /// When they were taken, seconds on the process's monotonic clock.
        now_s: f64,
    },
    /// No targets arrived for the watchdog time ([`crate::driver::WATCHDOG`]).
    TargetsLate,
    /// The periodic tick at `now_s`.
    Tick {
        /// Seconds on the process's monotonic clock.
        now_s: f64,
    },
    /// Stop (a signal, or the wait loop failed) at `now_s`: sit down, then relax.
    Shutdown {
        /// Seconds on the process's monotonic clock.
        now_s: f64,
    },
}

/// A line for the operator: a fault (published as a diagnostic) or news (printed).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Report {
    /// Something is wrong: a servo offline, error bits, low voltage, port or line trouble.
    Fault(String),
    /// Something got better or finished: online again, resumed, recovered, relaxed.
    Info(String),
}

/// The end of a shutdown: torque is off (or could not be turned off).
#[derive(Debug)]
pub struct Finish {
    /// The sit-down reached the rest pose before the timeout.
    pub sat_down: bool,
    /// Turning torque off: `Err` when the port failed.
    pub torque_off: Result<(), BusError>,
    /// The line counters over the whole run.
    pub counters: BusCounters,
}

impl Finish {
    /// One line with the run's line counters.
    pub fn summary(&self) -> String {
        let c = &self.counters;
        format!(
            "line: {} requests, {} timeouts, {} bad checksums, {} framing errors, {} bytes skipped",
            c.requests, c.timeouts, c.checksum_errors, c.framing_errors, c.bytes_skipped
        )
    }
}

/// What the binary does after one input.
#[derive(Debug, Default)]
pub struct Output {
    /// States to publish on `hexapod/servo/state` (a cycle ran).
    pub states: Option<ServoStates>,
    /// Lines for the operator, in order.
    pub reports: Vec<Report>,
    /// Set once, when a shutdown is complete: the process may exit.
    pub finished: Option<Finish>,
}

/// The fault or news line of a driver event.
pub fn report<L: ServoLink>(driver: &Driver<L>, e: &Event) -> Report {
    let text = driver.describe(e);
    match e {
        Event::Online(_)
        | Event::ErrorCleared(_)
        | Event::Resume
        | Event::VoltageRecovered(_)
        | Event::Relaxed => Report::Info(text),
        Event::Offline(_)
        | Event::ErrorBits(..)
        | Event::OverloadRetry(..)
        | Event::LowVoltage(_)
        | Event::Hold
        | Event::PortError(_)
        | Event::GoalUnread { .. } => Report::Fault(text),
    }
}

/// Rate limit of line reports: the counts since the last report, once per interval.
#[derive(Debug, Clone, Default)]
pub struct LineReport {
    last_s: f64,
    timeouts: u64,
    bad: u64,
}

impl LineReport {
    /// A line when at least [`LINE_REPORT_EVERY_S`] passed since the last check that reported
    /// (or since 0) and the counters moved in between.
    pub fn check(&mut self, now_s: f64, c: BusCounters) -> Option<String> {
        if now_s - self.last_s < LINE_REPORT_EVERY_S {
            return None;
        }
        self.last_s = now_s;
        let bad = c.checksum_errors + c.framing_errors;
        let (dt, db) = (
            c.timeouts.saturating_sub(self.timeouts),
            bad.saturating_sub(self.bad),
        );
        self.timeouts = c.timeouts;
        self.bad = bad;
        (dt + db > 0).then(|| format!("line: {dt} timeouts, {db} bad frames in the last second"))
    }
}

/// The servo bus process's behaviour, driven by [`Input`]s.
#[derive(Debug)]
pub struct ServoCore<L: ServoLink> {
    driver: Driver<L>,
    period_s: f64,
    last_cycle_s: f64,
    line: LineReport,
    stopping_since: Option<f64>,
    finished: bool,
}

impl<L: ServoLink> ServoCore<L> {
    /// Starts the driver on `link` (finds the servos, checks model and voltage, torque on where
    /// they are: the goals they hold, else their present positions; see [`Driver::start`]).
    pub fn start(link: L, robot: &RobotDescription, cfg: DriverConfig) -> Result<Self, StartError> {
        let period_s = 1.0 / cfg.rate_hz.max(1.0);
        Ok(Self::new(Driver::start(link, robot, cfg)?, period_s))
    }

    /// A core around a started driver, whose targets come every `period_s`.
    pub fn new(driver: Driver<L>, period_s: f64) -> Self {
        Self {
            driver,
            period_s,
            last_cycle_s: f64::NEG_INFINITY,
            line: LineReport::default(),
            stopping_since: None,
            finished: false,
        }
    }

    /// The driver (phase, goals, labels, counters).
    pub fn driver(&self) -> &Driver<L> {
        &self.driver
    }

    /// The driver, for tests and tools.
    pub fn driver_mut(&mut self) -> &mut Driver<L> {
        &mut self.driver
    }

    /// True once a shutdown finished (torque off).
    pub fn is_finished(&self) -> bool {
        self.finished
    }

    /// True while sitting down for a shutdown.
    pub fn is_stopping(&self) -> bool {
        self.stopping_since.is_some() && !self.finished
    }

    /// Handles one input. See the module docs for the rules.
    pub fn handle(&mut self, input: Input<'_>) -> Output {
        let mut out = Output::default();
        if self.finished {
            return out;
        }
        match input {
            Input::Targets { targets, now_s } => {
                // While stopping the targets are not followed, and the ticks pace the sit-down.
                if self.stopping_since.is_none() {
                    if let Some(e) = self.driver.set_targets(targets) {
                        out.reports.push(report(&self.driver, &e));
                    }
                    self.cycle(now_s, &mut out);
                }
            }
            Input::TargetsLate => {
                if let Some(e) = self.driver.watchdog_expired() {
                    out.reports.push(report(&self.driver, &e));
                }
            }
            Input::Tick { now_s } => match self.stopping_since {
                Some(since) => self.sit_down_step(now_s, since, &mut out),
                None => {
                    if now_s - self.last_cycle_s > IDLE_CYCLE_AFTER_PERIODS * self.period_s {
                        self.cycle(now_s, &mut out);
                    }
                }
            },
            Input::Shutdown { now_s } => {
                if self.stopping_since.is_none() {
                    self.stopping_since = Some(now_s);
                    self.driver.sit_down();
                    self.sit_down_step(now_s, now_s, &mut out);
                }
            }
        }
        out
    }

    fn cycle(&mut self, now_s: f64, out: &mut Output) {
        let (states, events) = self.driver.cycle(now_s);
        out.reports
            .extend(events.iter().map(|e| report(&self.driver, e)));
        out.states = Some(states);
        self.last_cycle_s = now_s;
        if let Some(text) = self.line.check(now_s, self.driver.counters()) {
            out.reports.push(Report::Fault(text));
        }
    }

    fn sit_down_step(&mut self, now_s: f64, since: f64, out: &mut Output) {
        if !self.driver.is_relaxed() {
            if now_s - since >= SIT_DOWN_TIMEOUT_S {
                out.reports.push(Report::Fault(format!(
                    "the sit-down did not finish in {SIT_DOWN_TIMEOUT_S} s: torque off now"
                )));
            } else {
                self.cycle(now_s, out);
                if !self.driver.is_relaxed() {
                    return;
                }
            }
        }
        let sat_down = self.driver.is_relaxed();
        // Torque off again even after a finished sit-down: the last word on the bus is "off".
        let torque_off = self.driver.relax_now();
        self.finished = true;
        out.finished = Some(Finish {
            sat_down,
            torque_off,
            counters: self.driver.counters(),
        });
    }
}

#[cfg(test)]
mod tests {
    use hexapod_types::{JOINTS, servo_error};

    use super::*;
    use crate::bus::Transport;
    use crate::driver::{HELD_BLOCK_LEN, Phase, SitReason};
    use crate::mock::MockLink;
    use hexapod_dynamixel::reg;

    const DT: f64 = 0.02;

    fn robot() -> RobotDescription {
        RobotDescription::phantomx()
    }

    fn start_at(position: u16, transport: Transport) -> ServoCore<MockLink> {
        start_link(MockLink::robot(&robot(), transport, position))
    }

    fn start_link(link: MockLink) -> ServoCore<MockLink> {
        match ServoCore::start(link, &robot(), DriverConfig::default()) {
            Ok(c) => c,
            Err(e) => panic!("start: {e}"),
        }
    }

    fn targets(ticks: u16) -> JointTargets {
        JointTargets {
            goal_ticks: [ticks; JOINTS],
            ..JointTargets::default()
        }
    }

    fn link(c: &mut ServoCore<MockLink>) -> &mut MockLink {
        c.driver_mut().bus_mut()
    }

    /// Feeds targets every DT from `t0` for `n` cycles; returns the time after and every report.
    fn follow(c: &mut ServoCore<MockLink>, ticks: u16, t0: f64, n: usize) -> (f64, Vec<Report>) {
        let (mut t, mut reports) = (t0, Vec::new());
        let tg = targets(ticks);
        for _ in 0..n {
            t += DT;
            let out = c.handle(Input::Targets {
                targets: &tg,
                now_s: t,
            });
            assert!(out.states.is_some(), "targets run a cycle");
            reports.extend(out.reports);
        }
        (t, reports)
    }

    fn faults(r: &[Report]) -> Vec<&str> {
        r.iter()
            .filter_map(|r| match r {
                Report::Fault(t) => Some(t.as_str()),
                Report::Info(_) => None,
            })
            .collect()
    }

    fn infos(r: &[Report]) -> Vec<&str> {
        r.iter()
            .filter_map(|r| match r {
                Report::Info(t) => Some(t.as_str()),
                Report::Fault(_) => None,
            })
            .collect()
    }

    // --- cycle scheduling ---

    #[test]
    fn every_targets_message_runs_one_cycle_with_one_goal_write() {
        let mut c = start_at(512, Transport::Direct);
        let before = link(&mut c).goal_writes.len();
        follow(&mut c, 512, 0.0, 25);
        assert_eq!(link(&mut c).goal_writes.len(), before + 25);
    }

    #[test]
    fn a_tick_runs_a_cycle_only_after_one_and_a_half_periods_without_one() {
        // Ticks from 0 to 3 periods after the last cycle, in tenths of a period.
        // (Exactly 1.5 periods is left out: on which side it falls is float rounding.)
        for tenths in (0..=30u32).filter(|t| *t != 15) {
            let mut c = start_at(512, Transport::Direct);
            follow(&mut c, 512, 0.0, 1);
            let since = f64::from(tenths) * DT / 10.0;
            let out = c.handle(Input::Tick { now_s: DT + since });
            assert_eq!(
                out.states.is_some(),
                tenths > 15,
                "tick {tenths}/10 of a period after the last cycle"
            );
        }
    }

    #[test]
    fn without_targets_the_ticks_keep_states_flowing_at_about_the_rate() {
        let mut c = start_at(512, Transport::Direct);
        // The interval fires every period; a cycle runs on every second one (2 periods > 1.5).
        let n = (1..=100)
            .filter(|k| {
                c.handle(Input::Tick {
                    now_s: f64::from(*k) * DT,
                })
                .states
                .is_some()
            })
            .count();
        assert_eq!(n, 50);
    }

    // --- watchdog ---

    #[test]
    fn late_targets_hold_once_and_targets_again_resume() {
        let mut c = start_at(512, Transport::Direct);
        let (t, _) = follow(&mut c, 600, 0.0, 10);
        let out = c.handle(Input::TargetsLate);
        assert_eq!(faults(&out.reports).len(), 1);
        assert!(faults(&out.reports)[0].contains("holding the last pose"));
        assert_eq!(c.driver().phase(), Phase::Holding);
        assert!(
            c.handle(Input::TargetsLate).reports.is_empty(),
            "one hold report"
        );
        let (_, r) = follow(&mut c, 600, t, 1);
        assert!(infos(&r).iter().any(|t| t.contains("catching up")));
        assert_eq!(c.driver().phase(), Phase::Following);
    }

    #[test]
    fn late_targets_before_the_first_ones_are_no_fault() {
        let mut c = start_at(512, Transport::Direct);
        assert!(c.handle(Input::TargetsLate).reports.is_empty());
        assert_eq!(c.driver().phase(), Phase::Waiting);
    }

    // --- the servo's speed limit (defence in depth) ---

    /// The goal of servo `id` in every goal write so far.
    fn goal_track(c: &mut ServoCore<MockLink>, id: u8) -> Vec<u16> {
        link(c)
            .goal_writes
            .iter()
            .filter_map(|w| w.iter().find(|(i, _, _)| *i == id).map(|(_, g, _)| *g))
            .collect()
    }

    #[test]
    fn whatever_arrives_no_goal_moves_further_than_the_servo_can_in_the_time_since_the_last() {
        let limit = crate::driver::slew_limit(&robot(), DriverConfig::default().rate_hz);
        let id = robot().servo_ids()[1];
        // periods 1..100 ms; targets 55 ticks apart every message (below the driver's 60, so
        // followed directly), then jumping across the whole tick range (caught up to)
        for ms in [1u32, 7, 13, 20, 33, 50, 100] {
            let mut c = start_at(512, Transport::Direct);
            let dt = f64::from(ms) * 1e-3;
            let mut now_s = 0.0;
            let mut times = vec![f64::NAN];
            for k in 0..200u32 {
                now_s += dt;
                let ticks = match (k / 50, k % 2) {
                    (0 | 2, 0) => 512,
                    (0 | 2, _) => 567,
                    _ if (k / 7) % 2 == 0 => 1023,
                    _ => 0,
                };
                c.handle(Input::Targets {
                    targets: &targets(ticks),
                    now_s,
                });
                times.push(now_s);
            }
            let g = goal_track(&mut c, id);
            assert_eq!(g.len(), times.len(), "one write at start, one per message");
            let [lo, hi] = robot().tick_limits(0, 1);
            for (k, w) in g.windows(2).enumerate() {
                let bound = if k == 0 {
                    limit.max_step(limit.nominal_period_s())
                } else {
                    limit.max_step(times[k + 1] - times[k])
                };
                assert!(
                    w[0].abs_diff(w[1]) <= bound,
                    "{ms} ms, write {k}: {} -> {} beyond {bound}",
                    w[0],
                    w[1]
                );
                assert!((lo..=hi).contains(&w[1]), "inside the joint's limits");
            }
        }
    }

    #[test]
    fn a_step_upstream_beyond_the_servos_speed_is_cut_to_it_and_a_walk_is_not() {
        let id = robot().servo_ids()[4];
        let mut c = start_at(512, Transport::Direct);
        let (t, _) = follow(&mut c, 512, 0.0, 3);
        // 55 ticks in one message: below the driver's catch-up threshold (60, a bigger step is
        // caught up to at 300 ticks/s), and so before this limit written in one go
        follow(&mut c, 567, t, 3);
        let g = goal_track(&mut c, id);
        assert_eq!(&g[g.len() - 3..], [534, 556, 567], "22 ticks a period");
        // a walk at the gait's 0.8 of the servo's speed (18 ticks a period) is followed exactly
        let mut t = t + 3.0 * DT;
        for k in 1..=10u16 {
            t += DT;
            c.handle(Input::Targets {
                targets: &targets(567 - 18 * k),
                now_s: t,
            });
            assert_eq!(goal_track(&mut c, id).last(), Some(&(567 - 18 * k)));
        }
    }

    #[test]
    fn the_first_goal_after_start_is_bounded_from_the_present_position() {
        let id = robot().servo_ids()[1];
        let mut c = start_at(400, Transport::Direct);
        // long after start, and the driver's catch-up (300 ticks/s) would allow 30 ticks in the
        // 0.1 s it grants: the servo's speed from where it stands allows one period's 22
        let _ = c.handle(Input::Tick { now_s: 5.0 });
        c.driver_mut().set_targets(&targets(700));
        let (states, _) = c.driver_mut().cycle(5.1);
        assert!(states.online[1] == 1);
        let g = goal_track(&mut c, id);
        assert_eq!(g.first(), Some(&400), "start-up: the present pose");
        assert_eq!(g.last(), Some(&422), "{g:?}");
    }

    // --- restarts: the goals the servos hold ---

    /// The robot's servos as a killed bus left them: torque on, each holding goal `goal(j)` and
    /// sagging `sag(j)` ticks from it under load (the servos do not move by themselves here).
    fn sagging(
        transport: Transport,
        goal: impl Fn(usize) -> u16,
        sag: impl Fn(usize) -> i32,
    ) -> MockLink {
        let mut l = MockLink::robot(&robot(), transport, 512);
        l.follow = false;
        for (j, id) in robot().servo_ids().into_iter().enumerate() {
            let s = l.servo(id);
            s.torque = true;
            s.goal = goal(j);
            s.position = (i32::from(goal(j)) + sag(j)).clamp(0, 1023) as u16;
        }
        l
    }

    /// Goals across the range and sags of -25..=25 ticks (both signs, every size, over the
    /// rounds).
    fn held_goal(j: usize) -> u16 {
        300 + 23 * j as u16
    }

    fn sag(round: usize) -> impl Fn(usize) -> i32 {
        move |j| ((j * 7 + round * 11) % 51) as i32 - 25
    }

    /// The goals of the first write after start, by joint.
    fn first_write(c: &mut ServoCore<MockLink>) -> [u16; JOINTS] {
        let ids = robot().servo_ids();
        let w = link(c).goal_writes.first().cloned().unwrap_or_default();
        std::array::from_fn(|j| {
            w.iter()
                .find(|(i, _, _)| *i == ids[j])
                .map_or(0, |(_, g, _)| *g)
        })
    }

    #[test]
    fn a_restart_goes_on_from_the_goals_the_servos_hold_not_where_they_sag() {
        let goals: [u16; JOINTS] = std::array::from_fn(held_goal);
        for transport in [Transport::Direct, Transport::Arbotix] {
            for round in 0..5 {
                let mut c = start_link(sagging(transport, held_goal, sag(round)));
                assert_eq!(first_write(&mut c), goals, "{transport:?} round {round}");
                assert_eq!(
                    c.driver().start_sources(),
                    [crate::driver::GoalSource::Held; JOINTS]
                );
                assert_eq!(c.driver().rest_pose(), goals, "the sit-down's pose too");
                // Waiting, then targets at the held goals: the goals never move.
                let out = c.handle(Input::Tick { now_s: 1.0 });
                let s = out.states.unwrap_or_default();
                assert_eq!(s.goal_ticks, goals, "{transport:?} round {round}");
                assert_ne!(s.present_ticks, goals, "the servos do sag");
                assert!(faults(&out.reports).is_empty(), "{:?}", out.reports);
                let tg = JointTargets {
                    goal_ticks: goals,
                    ..JointTargets::default()
                };
                for k in 1..=10 {
                    let out = c.handle(Input::Targets {
                        targets: &tg,
                        now_s: 1.0 + f64::from(k) * DT,
                    });
                    assert_eq!(out.states.unwrap_or_default().goal_ticks, goals);
                }
                assert!(
                    link(&mut c)
                        .goal_writes
                        .iter()
                        .all(|w| w.iter().zip(goals).all(|((_, g, _), want)| *g == want)),
                    "{transport:?} round {round}: a goal moved"
                );
                // One read of the held block per servo, at start-up only.
                let held_reads = link(&mut c)
                    .reads
                    .iter()
                    .filter(|(_, a, n)| *a == reg::TORQUE_ENABLE && *n == HELD_BLOCK_LEN)
                    .count();
                assert_eq!(held_reads, JOINTS);
            }
        }
    }

    /// A restart with a servo dead, for each of the 18 on both transports: the others hold
    /// torque, so the bus goes on without it (offline, nothing written to it), and when it
    /// answers it is taken up from the goal it holds, which is also where it sits down to;
    /// back during a watchdog hold, it holds there (not a target it never had).
    #[test]
    fn a_restart_goes_on_without_a_servo_that_does_not_answer_and_takes_it_up_when_it_does() {
        let ids = robot().servo_ids();
        for (transport, in_hold) in [
            (Transport::Direct, false),
            (Transport::Arbotix, false),
            (Transport::Direct, true),
        ] {
            for (dead, dead_id) in ids.iter().copied().enumerate() {
                let what = format!(
                    "{transport:?}, {} dead, back {}",
                    robot().joint_label(dead),
                    if in_hold { "in a hold" } else { "walking" }
                );
                let mut l = sagging(transport, held_goal, sag(dead));
                l.servo(dead_id).silent = true;
                let mut c = match ServoCore::start(l, &robot(), DriverConfig::default()) {
                    Ok(c) => c,
                    Err(e) => panic!("{what}: {e}"),
                };
                let sources = c.driver().start_sources();
                for (j, src) in sources.into_iter().enumerate() {
                    let want = if j == dead {
                        crate::driver::GoalSource::Unseen
                    } else {
                        crate::driver::GoalSource::Held
                    };
                    assert_eq!(src, want, "{what}: joint {j}");
                }
                let out = c.handle(Input::Tick { now_s: 1.0 });
                let s = out.states.unwrap_or_default();
                assert_eq!((s.online[dead], s.torque_enabled[dead]), (0, 0), "{what}");
                for j in (0..JOINTS).filter(|j| *j != dead) {
                    assert_eq!(s.goal_ticks[j], held_goal(j), "{what}: joint {j}");
                    assert_eq!(s.online[j], 1, "{what}: joint {j}");
                }
                let label = robot().joint_label(dead);
                assert!(
                    faults(&out.reports).iter().any(|f| f.contains(&label)),
                    "{what}: the dead servo is not reported: {:?}",
                    out.reports
                );
                // Walking on: nothing is written to it, the others follow.
                let (t, _) = follow(&mut c, 600, 1.0, 60);
                let written_to = |c: &mut ServoCore<MockLink>| {
                    link(c)
                        .goal_writes
                        .iter()
                        .flatten()
                        .any(|(id, _, _)| *id == dead_id)
                };
                assert!(!written_to(&mut c), "{what}: a goal went to the dead servo");
                // only the start's bus settings (return delay, status level) reach it
                let others: Vec<(u8, u8)> = link(&mut c)
                    .writes
                    .iter()
                    .filter(|(id, a)| {
                        *id == dead_id && ![reg::RETURN_DELAY, reg::STATUS_RETURN_LEVEL].contains(a)
                    })
                    .copied()
                    .collect();
                assert!(others.is_empty(), "{what}: written to it: {others:?}");
                let mut t = t;
                if in_hold {
                    // the ik went quiet for the watchdog time (its goal ramped nowhere meanwhile)
                    c.handle(Input::TargetsLate);
                    assert_eq!(c.driver().phase(), Phase::Holding, "{what}");
                }
                // It answers again, holding its goal (it only went silent).
                let s = link(&mut c).servo(dead_id);
                s.silent = false;
                s.torque = true;
                s.goal = held_goal(dead);
                let writes_before = link(&mut c).goal_writes.len();
                let reports = if in_hold {
                    let mut reports = Vec::new();
                    for _ in 0..30 {
                        t += DT;
                        reports.extend(c.handle(Input::Tick { now_s: t }).reports);
                    }
                    let goals: Vec<u16> = link(&mut c).goal_writes[writes_before..]
                        .iter()
                        .flatten()
                        .filter(|(id, _, _)| *id == dead_id)
                        .map(|(_, g, _)| *g)
                        .collect();
                    assert!(
                        !goals.is_empty() && goals.iter().all(|g| *g == held_goal(dead)),
                        "{what}: in the hold it moved: {goals:?}"
                    );
                    reports
                } else {
                    follow(&mut c, 600, t, 30).1
                };
                assert!(
                    infos(&reports).iter().any(|i| i.contains(&label)),
                    "{what}: not back: {reports:?}"
                );
                let first = link(&mut c).goal_writes[writes_before..]
                    .iter()
                    .flatten()
                    .find(|(id, _, _)| *id == dead_id)
                    .map(|(_, g, _)| *g);
                let held = held_goal(dead);
                let step = first.map(|g| g.abs_diff(held));
                assert!(
                    step.is_some_and(|d| d <= 10),
                    "{what}: its first goal {first:?}, it held {held}"
                );
                assert_eq!(
                    c.driver().rest_pose()[dead],
                    held,
                    "{what}: its sit-down pose"
                );
                assert_eq!(
                    c.driver().start_sources()[dead],
                    crate::driver::GoalSource::Held,
                    "{what}"
                );
            }
        }
    }

    /// A servo missing at a cold start (some servo without torque: nothing was standing on the
    /// servos) is refused, naming it; so is a bus where none answers. (That a refused start
    /// gives nobody torque: `tests/driver.rs`, `start_names_a_missing_servo_by_its_joint`.)
    #[test]
    fn a_start_with_a_servo_missing_is_refused_unless_every_other_holds_torque() {
        let ids = robot().servo_ids();
        for transport in [Transport::Direct, Transport::Arbotix] {
            for dead in 0..JOINTS {
                // one other servo without torque, then all of them
                for limp in [vec![(dead + 7) % JOINTS], (0..JOINTS).collect()] {
                    let mut l = sagging(transport, held_goal, sag(1));
                    for j in &limp {
                        l.servo(ids[*j]).torque = false;
                    }
                    l.servo(ids[dead]).silent = true;
                    let what = format!("{transport:?}, joint {dead} dead, {} limp", limp.len());
                    match ServoCore::start(l, &robot(), DriverConfig::default()) {
                        Ok(_) => panic!("{what}: started"),
                        Err(StartError::Missing(m)) => {
                            assert_eq!(
                                m,
                                [format!("{} (ID {})", robot().joint_label(dead), ids[dead])],
                                "{what}"
                            )
                        }
                        Err(e) => panic!("{what}: {e}"),
                    }
                }
            }
            let mut l = sagging(transport, held_goal, sag(0));
            for s in l.servos.values_mut() {
                s.silent = true;
            }
            match ServoCore::start(l, &robot(), DriverConfig::default()) {
                Err(StartError::Missing(m)) => assert_eq!(m.len(), JOINTS),
                Ok(_) => panic!("{transport:?}: started with none"),
                Err(e) => panic!("{transport:?}: {e}"),
            }
        }
    }

    #[test]
    fn servos_without_torque_start_from_where_they_stand() {
        for round in 0..3 {
            let mut l = sagging(Transport::Direct, held_goal, sag(round));
            // Every third servo without torque (it holds nothing: its goal is a stale register).
            let ids = robot().servo_ids();
            for j in (round..JOINTS).step_by(3) {
                l.servo(ids[j]).torque = false;
            }
            let present: [u16; JOINTS] = std::array::from_fn(|j| l.servos[&ids[j]].position);
            let mut c = start_link(l);
            let want: [u16; JOINTS] = std::array::from_fn(|j| {
                if j % 3 == round % 3 {
                    present[j]
                } else {
                    held_goal(j)
                }
            });
            assert_eq!(first_write(&mut c), want, "round {round}");
            let s = c
                .handle(Input::Tick { now_s: 1.0 })
                .states
                .unwrap_or_default();
            assert_eq!(s.goal_ticks, want, "round {round}");
            for (j, src) in c.driver().start_sources().into_iter().enumerate() {
                let held = j % 3 != round % 3;
                assert_eq!(src == crate::driver::GoalSource::Held, held, "joint {j}");
            }
        }
    }

    #[test]
    fn a_goal_that_cannot_be_read_starts_from_present_and_is_reported_once() {
        for transport in [Transport::Direct, Transport::Arbotix] {
            let mut l = sagging(transport, held_goal, sag(1));
            let ids = robot().servo_ids();
            let bad = [4usize, 13];
            for j in bad {
                l.servo(ids[j]).goal_unreadable = u32::MAX;
            }
            let present: [u16; JOINTS] = std::array::from_fn(|j| l.servos[&ids[j]].position);
            let mut c = start_link(l);
            let want: [u16; JOINTS] = std::array::from_fn(|j| {
                if bad.contains(&j) {
                    present[j]
                } else {
                    held_goal(j)
                }
            });
            assert_eq!(first_write(&mut c), want, "{transport:?}");
            assert_ne!(present[4], held_goal(4));
            let mut reported = Vec::new();
            for k in 1..=50 {
                let out = c.handle(Input::Targets {
                    targets: &JointTargets {
                        goal_ticks: want,
                        ..JointTargets::default()
                    },
                    now_s: f64::from(k) * DT,
                });
                assert_eq!(out.states.unwrap_or_default().goal_ticks, want);
                reported.extend(
                    faults(&out.reports)
                        .into_iter()
                        .filter(|t| t.contains("goal register"))
                        .map(|t| (k, t.to_owned())),
                );
            }
            assert_eq!(reported.len(), 1, "{transport:?}: {reported:?}");
            let (k, text) = &reported[0];
            assert_eq!(*k, 1, "with the first cycle");
            for j in bad {
                assert!(text.contains(&robot().joint_label(j)), "{text}");
            }
            assert!(text.contains("corrupted"), "{text}");
        }
    }

    #[test]
    fn a_goal_read_that_fails_is_tried_again_up_to_the_start_attempts() {
        let attempts = DriverConfig::default().start_attempts;
        let j = 9; // RF coxa
        let id = robot().servo_ids()[j];
        for fails in 0..=attempts + 1 {
            let mut l = sagging(Transport::Direct, held_goal, sag(2));
            l.servo(id).goal_unreadable = fails;
            let present = l.servos[&id].position;
            assert_ne!(present, held_goal(j));
            let mut c = start_link(l);
            let out = c.handle(Input::Tick { now_s: 1.0 });
            let reported = faults(&out.reports)
                .iter()
                .any(|t| t.contains("goal register") && t.contains("RF coxa"));
            let read = fails < attempts;
            assert_eq!(reported, !read, "{fails} failed reads");
            let want = if read { held_goal(j) } else { present };
            assert_eq!(first_write(&mut c)[j], want, "{fails} failed reads");
            let tries = link(&mut c)
                .reads
                .iter()
                .filter(|(i, a, _)| *i == id && *a == reg::TORQUE_ENABLE)
                .count() as u32;
            assert_eq!(tries, (fails + 1).min(attempts), "{fails} failed reads");
        }
    }

    #[test]
    fn goal_ticks_are_the_goals_written_even_when_the_speed_limit_cut_them_short() {
        let mut c = start_at(512, Transport::Direct);
        let (t, _) = follow(&mut c, 512, 0.0, 3);
        // 55 ticks: followed directly (under the catch-up threshold), cut to 22 a period.
        let tg = targets(567);
        let mut seen = Vec::new();
        for k in 1..=4 {
            let out = c.handle(Input::Targets {
                targets: &tg,
                now_s: t + f64::from(k) * DT,
            });
            let s = out.states.unwrap_or_default();
            let ids = robot().servo_ids();
            let written = link(&mut c).goal_writes.last().cloned().unwrap_or_default();
            for (j, id) in ids.iter().enumerate() {
                let w = written.iter().find(|(i, _, _)| i == id).map(|w| w.1);
                assert_eq!(Some(s.goal_ticks[j]), w, "cycle {k} joint {j}");
            }
            seen.push(s.goal_ticks[1]);
        }
        assert_eq!(
            seen,
            [534, 556, 567, 567],
            "short of the target, then at it"
        );
    }

    #[test]
    fn an_offline_servo_keeps_the_goal_it_last_took_and_back_holding_torque_goes_on_from_it() {
        let j = 7; // LR femur
        let id = robot().servo_ids()[j];
        let mut l = sagging(Transport::Direct, |_| 512, |_| 0);
        l.follow = true;
        let mut c = start_link(l);
        let (t, _) = follow(&mut c, 540, 0.0, 20);
        let held = link(&mut c).servos[&id].goal;
        assert_eq!(held, 540);
        link(&mut c).servo(id).silent = true;
        let (t, r) = follow(&mut c, 540, t, 5);
        assert!(faults(&r).iter().any(|t| t.contains("stopped answering")));
        let (t, _) = follow(&mut c, 560, t, 5);
        // Goals went on to the others; its goal_ticks stayed at what it last took.
        let s = c
            .handle(Input::Targets {
                targets: &targets(560),
                now_s: t + DT,
            })
            .states
            .unwrap_or_default();
        assert_eq!(s.goal_ticks[j], 540);
        assert_eq!(s.goal_ticks[j + 1], 560);
        // Back (it was only mute: the cycle's SYNC_WRITE reaches it before the read), holding
        // its goal with torque, sagging 40 ticks under load.
        link(&mut c).follow = false;
        let servo = link(&mut c).servo(id);
        servo.silent = false;
        servo.position = 520;
        let mut t = t + DT;
        let mut back = None;
        for _ in 0..12 {
            t += DT;
            let out = c.handle(Input::Targets {
                targets: &targets(560),
                now_s: t,
            });
            if infos(&out.reports)
                .iter()
                .any(|t| t.contains("answers again"))
            {
                back = out.states;
                break;
            }
        }
        let s = back.unwrap_or_else(|| panic!("the servo did not come back"));
        // Its goal went on from the 560 it holds, not the 520 where it sags.
        assert_eq!(s.present_ticks[j], 520);
        assert_eq!(link(&mut c).servos[&id].goal, 560);
        assert_eq!(s.goal_ticks[j], 560);
        assert_eq!(s.torque_enabled[j], 1);
        follow(&mut c, 560, t, 3);
        assert_eq!(goal_track(&mut c, id).last(), Some(&560));
        assert!(link(&mut c).servos[&id].goal == 560, "no step to the sag");
    }

    #[test]
    fn a_servo_back_without_torque_or_with_its_torque_cut_goes_on_from_where_it_stands() {
        let j = 10; // RF femur
        let id = robot().servo_ids()[j];
        // Back after a reset: torque off, its goal register stale.
        let mut c = start_at(512, Transport::Direct);
        let (t, _) = follow(&mut c, 512, 0.0, 5);
        link(&mut c).servo(id).silent = true;
        let (t, _) = follow(&mut c, 512, t, 5);
        link(&mut c).follow = false;
        let servo = link(&mut c).servo(id);
        servo.silent = false;
        servo.torque = false;
        servo.goal = 512;
        servo.position = 470;
        let (t, r) = follow(&mut c, 512, t, 11);
        assert!(infos(&r).iter().any(|t| t.contains("answers again")));
        let s = c
            .handle(Input::Targets {
                targets: &targets(512),
                now_s: t + DT,
            })
            .states
            .unwrap_or_default();
        assert!(link(&mut c).servos[&id].torque);
        // Caught up from 470 (300 ticks/s, 6 a period), not from the stale 512.
        assert!(s.goal_ticks[j] < 500, "{}", s.goal_ticks[j]);

        // Torque cut by an overload: limp, its torque enable still 1 and its goal still 512.
        let mut c = start_at(512, Transport::Direct);
        let (t, _) = follow(&mut c, 512, 0.0, 5);
        link(&mut c).follow = false;
        link(&mut c).servo(id).error = servo_error::OVERLOAD;
        let (t, _) = follow(&mut c, 512, t, 2);
        let servo = link(&mut c).servo(id);
        servo.error = 0;
        servo.position = 470;
        assert!(servo.torque && servo.goal == 512);
        let (_, r) = follow(&mut c, 512, t, 1);
        assert!(infos(&r).iter().any(|t| t.contains("error cleared")));
        assert_eq!(
            link(&mut c).servos[&id].goal,
            470,
            "torque back where it stands"
        );
    }

    /// An overload bit that stays set after the alarm cut the torque (a servo that latches it
    /// until torque is enabled, or a joint still pushing against something): torque on again
    /// where the joint stands after 1 s, then 2, 4, 8, 16 and every 30 s while it lasts, on both
    /// transports; never while overheating; once the bit clears, the servo is simply back.
    #[test]
    fn a_latched_overload_gets_its_torque_back_with_a_back_off_and_an_overheat_does_not() {
        for transport in [Transport::Direct, Transport::Arbotix] {
            for bits in [
                servo_error::OVERLOAD,
                servo_error::OVERLOAD | servo_error::OVERHEAT,
            ] {
                let label = format!("{transport:?}, bits {bits:#04x}");
                let j = 4; // LM femur
                let id = robot().servo_ids()[j];
                let mut c = start_at(512, transport);
                let (mut t, _) = follow(&mut c, 512, 0.0, 5);
                link(&mut c).follow = false;
                let servo = link(&mut c).servo(id);
                servo.error = bits;
                servo.torque = false; // the alarm shutdown
                servo.position = 470;
                let cut_at = t;
                let mut retries = Vec::new();
                while t < cut_at + 75.0 {
                    let (t2, r) = follow(&mut c, 512, t, 1);
                    t = t2;
                    if faults(&r)
                        .iter()
                        .any(|f| f.contains("still reports overload"))
                    {
                        retries.push(t);
                        let servo = link(&mut c).servo(id);
                        assert!(servo.torque, "{label}: torque enabled");
                        assert_eq!(servo.goal, 470, "{label}: where it stands");
                        // the load is still too much: the alarm cuts it again
                        servo.torque = false;
                    }
                }
                if bits & servo_error::OVERHEAT != 0 {
                    assert!(retries.is_empty(), "{label}: {retries:?}");
                    assert!(!link(&mut c).servos[&id].torque, "{label}");
                    continue;
                }
                let mut gaps = Vec::new();
                let mut last = cut_at;
                for r in &retries {
                    gaps.push(r - last);
                    last = *r;
                }
                let want = [1.0, 2.0, 4.0, 8.0, 16.0, 30.0];
                assert!(gaps.len() >= want.len(), "{label}: {gaps:?}");
                for (k, (g, w)) in gaps
                    .iter()
                    .zip(want.iter().chain(std::iter::repeat(&30.0)))
                    .enumerate()
                {
                    // the bit is read within a cycle of being set (round-robin through the
                    // relay: up to 18 cycles)
                    assert!(
                        *g >= *w - 1e-9 && *g <= *w + 19.0 * DT,
                        "{label}: retry {k} after {g} s, want {w} s: {gaps:?}"
                    );
                }
                // the bit clears: the servo is back and no retry follows
                let servo = link(&mut c).servo(id);
                servo.error = 0;
                servo.torque = true;
                let (t2, r) = follow(&mut c, 512, t, 40);
                assert!(
                    infos(&r).iter().any(|i| i.contains("error cleared")),
                    "{label}"
                );
                assert!(
                    !faults(&r).iter().any(|f| f.contains("still reports")),
                    "{label}"
                );
                // healthy for 10 s, the back-off starts again from 1 s
                let (t3, _) = follow(&mut c, 512, t2, (10.0 / DT) as usize);
                link(&mut c).servo(id).error = servo_error::OVERLOAD;
                link(&mut c).servo(id).torque = false;
                let (t4, r) = follow(&mut c, 512, t3, (1.0 / DT) as usize + 20);
                let _ = t4;
                assert!(
                    faults(&r)
                        .iter()
                        .any(|f| f.contains("still reports overload")),
                    "{label}: first delay again"
                );
            }
        }
    }

    // --- line reports ---

    #[test]
    fn line_trouble_is_reported_once_a_second_with_that_seconds_counts() {
        // Every error rate from none to one per 20 ms cycle, checked every cycle for 5 s.
        for per_s in 0..=50u64 {
            let mut line = LineReport::default();
            let mut c = BusCounters::default();
            let mut lines = Vec::new();
            for k in 1..=250u64 {
                // `per_s` timeouts and as many bad frames spread over each second.
                let due = |k: u64| k * per_s / 50;
                c.timeouts = due(k);
                c.checksum_errors = due(k);
                if let Some(text) = line.check(k as f64 * DT, c) {
                    lines.push(text);
                }
            }
            if per_s == 0 {
                assert!(lines.is_empty(), "a clean line says nothing");
                continue;
            }
            assert_eq!(lines.len(), 5, "{per_s}/s: one line per second");
            let total: u64 = lines
                .iter()
                .map(|l| {
                    l.split_whitespace()
                        .nth(1)
                        .and_then(|n| n.parse::<u64>().ok())
                        .unwrap_or(0)
                })
                .sum();
            assert_eq!(total, 5 * per_s, "{per_s}/s: every timeout counted once");
        }
    }

    #[test]
    fn a_silent_servo_gives_one_line_report_a_second_not_one_a_cycle() {
        let mut c = start_at(512, Transport::Direct);
        link(&mut c).servo(5).silent = true;
        let tg = targets(512);
        let mut at = Vec::new();
        for k in 1..=250 {
            let now_s = f64::from(k) * DT;
            let out = c.handle(Input::Targets {
                targets: &tg,
                now_s,
            });
            if out
                .reports
                .iter()
                .any(|r| matches!(r, Report::Fault(t) if t.starts_with("line:")))
            {
                at.push(now_s);
            }
        }
        // A timeout every cycle, 50 a second: one line a second, each 1 s after the last.
        assert_eq!(at.len(), 5, "{at:?}");
        assert!(at.windows(2).all(|w| w[1] - w[0] >= LINE_REPORT_EVERY_S));
    }

    // --- a silent servo ---

    #[test]
    fn a_servo_silent_for_fewer_than_three_cycles_stays_online() {
        let offline_after = DriverConfig::default().offline_after as usize;
        for silent in 1..=8usize {
            let mut c = start_at(512, Transport::Direct);
            let j = 2; // LF tibia
            let id = robot().servo_ids()[j];
            follow(&mut c, 512, 0.0, 5);
            link(&mut c).servo(id).silent = true;
            let (t, r1) = follow(&mut c, 512, 1.0, silent);
            let went_offline = faults(&r1).iter().any(|t| t.contains("stopped answering"));
            assert_eq!(
                went_offline,
                silent >= offline_after,
                "silent {silent} cycles"
            );
            link(&mut c).servo(id).silent = false;
            // Back: at once if it never went offline, else at its next retry (every 10 cycles).
            let (_, r2) = follow(&mut c, 512, t, 11);
            let back = infos(&r2).iter().any(|t| t.contains("answers again"));
            assert_eq!(back, went_offline, "silent {silent} cycles");
            let out = c.handle(Input::Targets {
                targets: &targets(512),
                now_s: t + 12.0 * DT,
            });
            let s = out.states.unwrap_or_default();
            assert_eq!(s.online[j], 1, "silent {silent} cycles: online again");
            assert_eq!(s.torque_enabled[j], 1);
        }
    }

    #[test]
    fn an_offline_servo_is_retried_one_cycle_in_ten() {
        let mut c = start_at(512, Transport::Direct);
        let id = robot().servo_ids()[0];
        link(&mut c).servo(id).silent = true;
        let (t, _) = follow(&mut c, 512, 0.0, 5);
        link(&mut c).state_reads.clear();
        follow(&mut c, 512, t, 40);
        let tries = link(&mut c)
            .state_reads
            .iter()
            .filter(|i| **i == id)
            .count();
        assert_eq!(tries, 4);
    }

    #[test]
    fn a_dead_bus_costs_at_most_two_timeouts_a_cycle() {
        let mut c = start_at(512, Transport::Direct);
        for s in link(&mut c).servos.values_mut() {
            s.silent = true;
        }
        let before = link(&mut c).counters.timeouts;
        follow(&mut c, 512, 0.0, 2);
        assert_eq!(link(&mut c).counters.timeouts - before, 4);
    }

    // --- voltage ---

    #[test]
    fn start_refuses_torque_below_the_minimum_voltage_and_accepts_it_at_the_minimum() {
        let min_dv = (robot().servo.min_voltage_v * 10.0).round() as u8;
        for dv in min_dv - 3..=min_dv + 3 {
            let mut l = MockLink::robot(&robot(), Transport::Direct, 512);
            // One low servo is enough to refuse: the lowest reading counts at start.
            l.servo(robot().servo_ids()[7]).voltage_dv = dv;
            let r = ServoCore::start(l, &robot(), DriverConfig::default());
            match r {
                Ok(mut c) => {
                    assert!(dv >= min_dv, "{dv} dV started");
                    assert!(link(&mut c).servos.values().all(|s| s.torque));
                }
                Err(StartError::LowVoltage { joint, volts, .. }) => {
                    assert!(dv < min_dv, "{dv} dV refused");
                    assert_eq!(joint, "LR femur");
                    assert!((volts - f64::from(dv) / 10.0).abs() < 1e-9);
                }
                Err(e) => panic!("{dv} dV: {e}"),
            }
        }
    }

    #[test]
    fn a_low_supply_for_ten_cycles_sits_down_and_nine_do_not() {
        let min_dv = (robot().servo.min_voltage_v * 10.0).round() as u8;
        let need = DriverConfig::default().low_voltage_cycles as usize;
        for (dv, cycles) in [
            (min_dv - 1, need),
            (min_dv - 1, need - 1),
            (min_dv, 3 * need),
            (min_dv - 20, need),
        ] {
            let mut c = start_at(512, Transport::Direct);
            follow(&mut c, 512, 0.0, 5);
            link(&mut c).set_voltage_dv(dv);
            let (_, r) = follow(&mut c, 512, 1.0, cycles);
            let low = faults(&r)
                .iter()
                .any(|t| t.contains("is low: sitting down"));
            let want = dv < min_dv && cycles >= need;
            assert_eq!(low, want, "{dv} dV for {cycles} cycles");
            assert_eq!(
                matches!(c.driver().phase(), Phase::Sitting(SitReason::LowVoltage)),
                want
            );
        }
    }

    #[test]
    fn after_a_low_voltage_sit_torque_returns_only_at_the_resume_voltage() {
        let min_dv = (robot().servo.min_voltage_v * 10.0).round() as u8;
        let resume_dv = (robot().servo.resume_voltage_v * 10.0).round() as u8;
        let mut c = start_at(400, Transport::Direct);
        let (t, _) = follow(&mut c, 500, 0.0, 100);
        link(&mut c).set_voltage_dv(min_dv - 5);
        let (t, r) = follow(&mut c, 500, t, 200);
        assert!(infos(&r).iter().any(|t| t.contains("sat down, torque off")));
        assert_eq!(c.driver().phase(), Phase::Relaxed(SitReason::LowVoltage));
        assert!(link(&mut c).servos.values().all(|s| !s.torque));
        // Targets while relaxed are ignored: no goals move.
        let goals = c.driver().goals();
        assert_eq!(goals, c.driver().rest_pose(), "sat on the start-up pose");
        // Just below the resume voltage: still relaxed.
        link(&mut c).set_voltage_dv(resume_dv - 1);
        let (t, r) = follow(&mut c, 800, t, 20);
        assert!(!infos(&r).iter().any(|t| t.contains("recovered")));
        assert!(link(&mut c).servos.values().all(|s| !s.torque));
        assert_eq!(c.driver().goals(), goals);
        // At the resume voltage: torque on, holding where it is.
        link(&mut c).set_voltage_dv(resume_dv);
        let (_, r) = follow(&mut c, 800, t, 1);
        assert!(infos(&r).iter().any(|t| t.contains("recovered: torque on")));
        assert!(link(&mut c).servos.values().all(|s| s.torque));
        assert_eq!(c.driver().goals(), goals, "torque back without a jump");
    }

    // --- error bits ---

    #[test]
    fn every_error_bit_is_a_fault_named_by_joint_and_bit() {
        for (bit, name) in servo_error::NAMES {
            let mut c = start_at(512, Transport::Direct);
            let id = robot().servo_ids()[4];
            link(&mut c).servo(id).error = bit;
            let (t, r) = follow(&mut c, 512, 0.0, 2);
            let f = faults(&r);
            assert_eq!(f.len(), 1, "bit {bit:#04x} reported once: {f:?}");
            assert!(f[0].contains("LM femur") && f[0].contains(name), "{}", f[0]);
            link(&mut c).servo(id).error = 0;
            let (_, r) = follow(&mut c, 512, t, 1);
            assert!(infos(&r).iter().any(|t| t.contains("error cleared")));
        }
    }

    // --- shutdown ---

    #[test]
    fn shutdown_sits_down_to_the_start_pose_without_a_jump_then_relaxes() {
        let mut c = start_at(400, Transport::Direct);
        let (mut t, _) = follow(&mut c, 700, 0.0, 150);
        assert_eq!(c.driver().goals(), [700; JOINTS]);
        let sit = DriverConfig::default().sit_ticks_s;
        let mut out = c.handle(Input::Shutdown { now_s: t });
        let mut last = c.driver().goals();
        let mut ticks = 0;
        while out.finished.is_none() {
            assert!(c.is_stopping());
            // Targets while stopping are not followed.
            assert!(
                c.handle(Input::Targets {
                    targets: &targets(900),
                    now_s: t,
                })
                .states
                .is_none()
            );
            t += DT;
            ticks += 1;
            assert!(ticks < 1000, "the sit-down ends");
            out = c.handle(Input::Tick { now_s: t });
            let g = c.driver().goals();
            for j in 0..JOINTS {
                let step = f64::from(last[j].abs_diff(g[j]));
                assert!(step <= sit * DT + 1.0, "joint {j} stepped {step} ticks");
            }
            last = g;
        }
        let f = out.finished.unwrap_or_else(|| unreachable!());
        assert!(f.sat_down);
        assert!(f.torque_off.is_ok());
        assert_eq!(
            c.driver().goals(),
            [400; JOINTS],
            "sat on the start-up pose"
        );
        assert!(
            link(&mut c).servos.values().all(|s| !s.torque),
            "torque off"
        );
        // 300 ticks at 200 ticks/s: 1.5 s of 20 ms ticks.
        assert!((74..=77).contains(&ticks), "{ticks} ticks");
        assert!(c.is_finished());
        assert!(c.handle(Input::Tick { now_s: t + 1.0 }).states.is_none());
    }

    #[test]
    fn a_sit_down_that_takes_too_long_ends_with_torque_off_at_the_timeout() {
        let mut c = start_at(0, Transport::Direct);
        let (t0, _) = follow(&mut c, 1000, 0.0, 300);
        // Ticks one second apart: a cycle integrates at most 0.1 s, so the sit-down crawls.
        let mut out = c.handle(Input::Shutdown { now_s: t0 });
        let mut k = 0.0;
        while out.finished.is_none() {
            k += 1.0;
            assert!(k < 20.0);
            out = c.handle(Input::Tick { now_s: t0 + k });
        }
        assert_eq!(k, SIT_DOWN_TIMEOUT_S);
        assert!(
            faults(&out.reports)
                .iter()
                .any(|t| t.contains("did not finish"))
        );
        let f = out.finished.unwrap_or_else(|| unreachable!());
        assert!(!f.sat_down);
        assert!(
            link(&mut c).servos.values().all(|s| !s.torque),
            "torque off"
        );
    }

    #[test]
    fn shutdown_when_already_relaxed_finishes_at_once() {
        let mut c = start_at(512, Transport::Direct);
        link(&mut c).set_voltage_dv(50);
        follow(&mut c, 512, 0.0, 100);
        assert!(c.driver().is_relaxed());
        let out = c.handle(Input::Shutdown { now_s: 3.0 });
        assert!(out.states.is_none(), "no cycle needed");
        assert!(out.finished.is_some_and(|f| f.sat_down));
    }

    #[test]
    fn a_dead_port_at_shutdown_is_reported_not_hidden() {
        let mut c = start_at(512, Transport::Direct);
        follow(&mut c, 512, 0.0, 5);
        link(&mut c).port_dead = true;
        let mut out = c.handle(Input::Shutdown { now_s: 1.0 });
        let mut t = 1.0;
        while out.finished.is_none() {
            t += DT;
            out = c.handle(Input::Tick { now_s: t });
        }
        assert!(
            out.finished
                .is_some_and(|f| matches!(f.torque_off, Err(BusError::Io(_))))
        );
    }

    // --- the ArbotiX relay ---

    #[test]
    fn through_the_relay_a_cycle_reads_what_fits_and_still_finds_error_bits() {
        let mut c = start_at(512, Transport::Arbotix);
        let id = robot().servo_ids()[9];
        link(&mut c).servo(id).error = servo_error::OVERHEAT;
        link(&mut c).state_reads.clear();
        let (_, r) = follow(&mut c, 512, 0.0, 18);
        // 9 servos fit a 50 Hz period at 115200 (README figures): each read every 2 cycles.
        assert_eq!(link(&mut c).state_reads.len(), 18 * 9);
        assert!(faults(&r).iter().any(|t| t.contains("overheating")));
    }

    // --- what is a fault ---

    #[test]
    fn faults_and_news_are_told_apart() {
        let c = start_at(512, Transport::Direct);
        let d = c.driver();
        for (e, fault) in [
            (Event::Offline(0), true),
            (Event::ErrorBits(0, servo_error::OVERLOAD), true),
            (Event::OverloadRetry(0, 1.0), true),
            (Event::LowVoltage(9.8), true),
            (Event::Hold, true),
            (Event::PortError("x".into()), true),
            (Event::Online(0), false),
            (Event::ErrorCleared(0), false),
            (Event::Resume, false),
            (Event::VoltageRecovered(11.2), false),
            (Event::Relaxed, false),
        ] {
            assert_eq!(matches!(report(d, &e), Report::Fault(_)), fault, "{e:?}");
        }
    }
}
