//! The `hexapod-sim-plant` process's whole behaviour as an event core: joint targets, sim control
//! and ticks come in, each with the time it was seen (CLOCK_MONOTONIC in the binary, anything in
//! tests); what to publish and what to report come out. No clock, no I/O: the binary turns WaitSet
//! wake-ups into [`Event`]s and publishes the [`Output`]; the tests below drive the same rules.
//!
//! The rules:
//!
//! - **Real time.** Every event first runs the plant up to its time: the time since the previous
//!   event, in whole model samples (the plant keeps the remainder), so the simulation keeps pace
//!   with the wall clock whatever the wake-up period. A wake-up after a stall runs at most
//!   [`MAX_CATCH_UP_S`] of simulation: a process stopped for minutes (a debugger, a suspended
//!   laptop) resumes where it was instead of running minutes of simulation in one go. Time that
//!   goes backwards runs nothing.
//! - **Joint targets** are applied after the plant has run up to their arrival (the newest of a
//!   wake-up wins; the shell passes only that one). **Sim control** likewise, in arrival order.
//!   A servo fault (`sim_command::SERVO_FAULT`, [`crate::fault`]) is told as a note (the shell
//!   prints it); one the plant cannot apply (an ID the robot does not have, an unknown fault
//!   code or command) is a fault and changes nothing.
//! - **The servos' speed limit** (defence in depth, as the servo-bus does on the robot): no goal
//!   applied moves further from the last one than the servo can move in the time since
//!   (`servo.model.saturation_deg_s`, [`hexapod_dynamixel::limit`], the time capped at two
//!   [`JOINT_TARGETS_PERIOD_S`]); the first goals after start, and after a RESET, are bounded
//!   from where the servos are, and a healed servo's from the goal it holds (where it stood when
//!   it got its torque back, or the goal it kept while silent), as the servo-bus catches a servo
//!   up. Whatever arrives from upstream (a restarted gait or ik), the simulated robot moves no
//!   faster than the real one could be told to.
//! - **A tick** publishes: the ground truth; the servo states (services face only: on the wire
//!   the servos answer for themselves); and every raw IMU reading the plant took since the
//!   previous tick, each once, so the IMU is read at the model's 100 Hz whatever the tick rate
//!   and a tick that ran no model sample repeats nothing. Each reading's origin stamp is its
//!   simulated read mapped onto the event clock.
//! - **Snapshots** (when [`SimCore::keep_snapshots`] is on, the binary's `--snapshot FILE`): a
//!   tick also returns the plant's [`Snapshot`], taken after its readings were handed out (a
//!   resumed plant does not publish them again), for the shell to write, whenever the world
//!   changed since the last one: a model sample ran, or targets, sim control or the bus
//!   ([`SimCore::plant_mut`]) reached the plant. A process killed loses at most one publish
//!   period of its world; a tick faster than the model (`--rate-hz` above 100) that changed
//!   nothing writes nothing.
//! - **Faults** a person should read: a servo going into overload by the model (an injected one
//!   is told as a note instead), the robot falling (once each, when it starts).

use hexapod_types::{
    BodyTruth, ImuRaw, JOINTS, JointTargets, ServoStates, SimControl, servo_error, servo_fault,
    sim_command,
};

use hexapod_dynamixel::limit::{GoalLimiter, SlewLimit};

use crate::Plant;
use crate::snapshot::Snapshot;

/// The nominal time between joint targets (the chain's 50 Hz), seconds: sets the cap of the
/// servos' speed limit (two of these).
pub const JOINT_TARGETS_PERIOD_S: f64 = 0.02;

/// The most simulation one wake-up runs, seconds (see the module documentation).
pub const MAX_CATCH_UP_S: f64 = 1.0;

/// Which face the process shows: it decides whether servo states are published.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Face {
    /// On services: servo states are published on every tick.
    Services,
    /// On the wire: the servos answer on the pseudo-terminal; no servo states on services.
    Wire,
}

/// Something that happened, at the time given to [`SimCore::handle`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Event {
    /// The newest joint targets of a wake-up.
    Joints(JointTargets),
    /// One sim control message.
    Control(SimControl),
    /// The publishing interval fired.
    Tick,
}

/// What one event produced, to publish in this order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Output {
    /// Servo states to publish, with the origin stamp to carry.
    pub servo_states: Option<(ServoStates, u64)>,
    /// Ground truth to publish, with the origin stamp to carry.
    pub truth: Option<(BodyTruth, u64)>,
    /// Raw IMU readings to publish, oldest first, each with its origin stamp (its read time).
    pub imu_raw: Vec<(ImuRaw, u64)>,
    /// Faults to report.
    pub faults: Vec<String>,
    /// What happened that is no fault of the process (an injected servo fault), for its log.
    pub notes: Vec<String>,
    /// The world after this tick, to keep (ticks only, when snapshots are kept).
    pub snapshot: Option<Snapshot>,
}

/// The real-time rule: how much simulation a wake-up at `now_ns` runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RealTime {
    last_ns: u64,
}

impl RealTime {
    /// A clock started at `now_ns`.
    pub fn new(now_ns: u64) -> Self {
        Self { last_ns: now_ns }
    }

    /// Seconds of simulation to run for a wake-up at `now_ns`: the time since the previous one,
    /// at most [`MAX_CATCH_UP_S`], 0 if time went backwards.
    pub fn elapsed_s(&mut self, now_ns: u64) -> f64 {
        self.advance(now_ns).0
    }

    /// [`RealTime::elapsed_s`] and the nanoseconds the cap left out (time the simulation skips).
    pub fn advance(&mut self, now_ns: u64) -> (f64, u64) {
        let gap_ns = now_ns.saturating_sub(self.last_ns);
        self.last_ns = self.last_ns.max(now_ns);
        let max_ns = (MAX_CATCH_UP_S * 1e9) as u64;
        (
            gap_ns.min(max_ns) as f64 * 1e-9,
            gap_ns.saturating_sub(max_ns),
        )
    }
}

/// Turns the plant's state changes into faults a person reads.
#[derive(Debug, Clone, Default)]
struct Watch {
    overloaded: [bool; JOINTS],
    fallen: bool,
}

impl Watch {
    fn check(&mut self, plant: &Plant, faults: &mut Vec<String>) {
        for (i, was) in self.overloaded.iter_mut().enumerate() {
            // the model's own overload (an injected one is told when it is injected)
            let bits = plant.servo(i).map_or(0, |s| s.error_bits());
            let now = bits & servo_error::OVERLOAD != 0;
            if now && !*was {
                faults.push(format!(
                    "{} overload: limp until torque is enabled",
                    plant.description().joint_label(i)
                ));
            }
            *was = now;
        }
        let fallen = plant.truth().fallen != 0;
        if fallen && !self.fallen {
            faults.push("the robot fell (send RESET on hexapod/sim/control)".to_string());
        }
        self.fallen = fallen;
    }
}

/// The plant with its real-time clock and publishing rules.
#[derive(Debug, Clone)]
pub struct SimCore {
    plant: Plant,
    face: Face,
    clock: RealTime,
    /// The event clock's time at simulated time 0 (moved on by time a stall skipped): maps a
    /// reading's simulated time to its read time.
    sim_epoch_ns: u64,
    watch: Watch,
    /// The servos' speed limit, from their present positions at the first targets.
    limit: SlewLimit,
    limiter: Option<GoalLimiter<JOINTS>>,
    snapshots: bool,
    /// The sample count of the last snapshot (`None`: none yet) and whether an input reached the
    /// plant since.
    snapshot_samples: Option<u64>,
    touched: bool,
}

/// The plant's servos' speed limit: the description's saturation speed over the size of a tick,
/// for joint targets every [`JOINT_TARGETS_PERIOD_S`].
pub fn slew_limit(plant: &Plant) -> SlewLimit {
    slew_limit_every(plant, JOINT_TARGETS_PERIOD_S)
}

/// [`slew_limit`] for joint targets every `period_s` (the gait's control period).
pub fn slew_limit_every(plant: &Plant, period_s: f64) -> SlewLimit {
    let d = plant.description();
    SlewLimit::from_deg(
        d.servo.model.saturation_deg_s,
        d.rad_per_tick().to_degrees(),
        period_s,
        d.servo.ticks.saturating_sub(1),
    )
}

impl SimCore {
    /// The core for `plant` showing `face`, started at `now_ns`. Readings the plant took before
    /// (the one at standing up) are published with the first tick.
    pub fn new(plant: Plant, face: Face, now_ns: u64) -> Self {
        let sim_ns = (plant.sim_time_s() * 1e9).round() as u64;
        Self {
            limit: slew_limit(&plant),
            limiter: None,
            plant,
            face,
            clock: RealTime::new(now_ns),
            sim_epoch_ns: now_ns.saturating_sub(sim_ns),
            watch: Watch::default(),
            snapshots: false,
            snapshot_samples: None,
            touched: false,
        }
    }

    /// Joint targets come every `period_s` (the gait's control period; [`JOINT_TARGETS_PERIOD_S`]
    /// unless set): the servos' speed limit allows up to two of these between two targets, so a
    /// gait slower than 50 Hz is not cut where its own per-period bound allows the step.
    pub fn set_targets_period(&mut self, period_s: f64) {
        self.limit = slew_limit_every(&self.plant, period_s);
        self.limiter = None;
    }

    /// Whether every tick returns the plant's snapshot ([`Output::snapshot`]); off at start.
    pub fn keep_snapshots(&mut self, on: bool) {
        self.snapshots = on;
    }

    /// The plant.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// The plant, for the wire face's bus (run [`SimCore::advance`] first).
    pub fn plant_mut(&mut self) -> &mut Plant {
        self.touched = true;
        &mut self.plant
    }

    /// Runs the plant up to `now_ns` (the real-time rule), for input that is not an [`Event`]
    /// (bytes on the wire).
    pub fn advance(&mut self, now_ns: u64) {
        let (dt, skipped_ns) = self.clock.advance(now_ns);
        self.sim_epoch_ns += skipped_ns;
        self.plant.step(dt);
    }

    /// Steps the plant by exactly `dt_s` and moves the real-time clock to `now_ns` without
    /// running anything more: simulated time in lockstep, where the step is the control period
    /// the in-process harness steps its plant by (`1 / rate`, not the nanoseconds between two
    /// ticks, whose rounding would change the number of model samples some tick runs).
    pub fn step_exact(&mut self, dt_s: f64, now_ns: u64) {
        let _ = self.clock.advance(now_ns);
        self.plant.step(dt_s);
    }

    /// After an applied servo fault: its note, and for a heal the speed limit taken up from the
    /// goal the servo holds.
    fn servo_fault(&mut self, c: &SimControl, out: &mut Output) {
        let Some(i) = self.plant.servo_index(c.servo_id) else {
            return;
        };
        let label = self.plant.description().joint_label(i);
        let what = match c.fault {
            servo_fault::SILENT => "silent: answers nothing, holds its goal".to_string(),
            servo_fault::OVERLOAD => "overloaded: torque off, limp".to_string(),
            servo_fault::OVERHEAT => format!(
                "overheated: {} C, torque off, limp",
                crate::fault::OVERHEAT_TEMPERATURE_C
            ),
            _ => "healed".to_string(),
        };
        out.notes.push(format!(
            "sim event: servo ID {} ({label}) {what}",
            c.servo_id
        ));
        if c.fault == servo_fault::NONE
            && let (Some(l), Some(s)) = (&mut self.limiter, self.plant.servo(i))
        {
            l.reset(i, s.written_goal_tick());
        }
    }

    /// One event seen at `now_ns`.
    pub fn handle(&mut self, event: &Event, now_ns: u64) -> Output {
        self.advance(now_ns);
        let mut out = Output::default();
        if !matches!(event, Event::Tick) {
            self.touched = true;
        }
        match event {
            Event::Joints(t) => {
                let limiter = match &mut self.limiter {
                    Some(l) => l,
                    None => {
                        // The speed limit starts from the goals the servos hold, where they
                        // hold torque (a limp one holds nothing: from where it is). A plant
                        // resumed mid-walk has its swinging servos tens of ticks behind their
                        // goals: seeded from their present positions, its first goals pulled
                        // back by up to 39 ticks, the gait took that for an older pose and
                        // rewound its targets by one or two periods (a 32-tick step).
                        let from = self.plant.servo_states().held_ticks();
                        self.limiter.insert(GoalLimiter::new(self.limit, from))
                    }
                };
                let limited = JointTargets {
                    goal_ticks: limiter.limit(now_ns as f64 * 1e-9, &t.goal_ticks),
                    ..*t
                };
                self.plant.apply_joint_targets(&limited);
            }
            Event::Control(c) => {
                if c.command == sim_command::RESET {
                    // the servos stand at the stance again: bound the next goals from there
                    self.limiter = None;
                }
                match self.plant.apply_control(c) {
                    Ok(()) if c.command == sim_command::SERVO_FAULT => {
                        self.servo_fault(c, &mut out)
                    }
                    Ok(()) => {}
                    Err(e) => out.faults.push(e.to_string()),
                }
            }
            Event::Tick => {
                self.watch.check(&self.plant, &mut out.faults);
                let origin = self.plant.origin_ns();
                if self.face == Face::Services {
                    out.servo_states = Some((self.plant.servo_states(), origin));
                }
                out.truth = Some((self.plant.truth(), origin));
                let epoch = self.sim_epoch_ns;
                out.imu_raw = self
                    .plant
                    .take_imu_raw()
                    .map(|r| {
                        let read_ns = epoch + (r.sim_time_s.max(0.0) * 1e9).round() as u64;
                        (r.raw, read_ns.min(now_ns))
                    })
                    .collect();
                let samples = self.plant.samples();
                if self.snapshots && (self.touched || self.snapshot_samples != Some(samples)) {
                    out.snapshot = Some(self.plant.snapshot());
                    self.snapshot_samples = Some(samples);
                    self.touched = false;
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::PlantConfig;
    use hexapod_types::RobotDescription;

    const MS: u64 = 1_000_000;
    const T0: u64 = 5_000 * MS;

    fn core(face: Face) -> SimCore {
        let d = RobotDescription::phantomx();
        let mut core = SimCore::new(Plant::new(&d, PlantConfig::without_noise()), face, T0);
        // the reading taken at standing up
        assert_eq!(core.handle(&Event::Tick, T0).imu_raw.len(), 1);
        core
    }

    #[test]
    fn the_clock_runs_the_time_since_the_last_wake_up_in_whole_samples() {
        let mut c = RealTime::new(T0);
        assert!((c.elapsed_s(T0 + 25 * MS) - 0.025).abs() < 1e-12);
        assert_eq!(c.elapsed_s(T0 + 25 * MS), 0.0);
        let mut core = core(Face::Services);
        core.handle(&Event::Tick, T0 + 25 * MS);
        assert!(
            (core.plant().sim_time_s() - 0.02).abs() < 1e-9,
            "two whole samples"
        );
        core.handle(&Event::Tick, T0 + 30 * MS);
        assert!(
            (core.plant().sim_time_s() - 0.03).abs() < 1e-9,
            "the remainder kept"
        );
    }

    #[test]
    fn a_stalled_wake_up_of_several_seconds_runs_at_most_one_second() {
        let mut c = RealTime::new(T0);
        assert_eq!(c.elapsed_s(T0 + 7_000 * MS), MAX_CATCH_UP_S);
        let mut core = core(Face::Services);
        core.handle(&Event::Tick, T0 + 10 * MS);
        let out = core.handle(&Event::Tick, T0 + 6_010 * MS);
        assert!(
            (core.plant().sim_time_s() - 1.01).abs() < 1e-9,
            "{}",
            core.plant().sim_time_s()
        );
        assert_eq!(out.imu_raw.len(), 100, "every reading of the capped second");
        // and it goes on at real pace afterwards
        core.handle(&Event::Tick, T0 + 6_020 * MS);
        assert!((core.plant().sim_time_s() - 1.02).abs() < 1e-9);
    }

    #[test]
    fn time_going_backwards_runs_nothing() {
        let mut core = core(Face::Services);
        core.handle(&Event::Tick, T0 + 100 * MS);
        let t = core.plant().sim_time_s();
        let out = core.handle(&Event::Tick, T0 + 50 * MS);
        assert_eq!(core.plant().sim_time_s(), t);
        assert!(out.imu_raw.is_empty());
        core.handle(&Event::Tick, T0 + 110 * MS);
        assert!((core.plant().sim_time_s() - t - 0.01).abs() < 1e-9);
    }

    #[test]
    fn over_the_whole_range_of_wake_up_periods_the_imu_is_read_at_100_hz_each_reading_once() {
        // 1 ms to 1 s (--rate-hz 1000 to 1), and odd periods that do not divide 10 ms
        for period_ms in [1u64, 3, 7, 10, 13, 20, 33, 50, 100, 250, 999, 1000] {
            let mut core = core(Face::Services);
            let mut now = T0;
            let mut times = Vec::new();
            let mut ticks = 0;
            while now < T0 + 10_000 * MS {
                now += period_ms * MS;
                let out = core.handle(&Event::Tick, now);
                ticks += 1;
                assert!(out.truth.is_some() && out.servo_states.is_some());
                for (_, origin) in out.imu_raw {
                    assert!(origin <= now && origin + period_ms * MS + 10 * MS >= now);
                    times.push(origin);
                }
            }
            let sim = core.plant().sim_time_s();
            let real = (now - T0) as f64 * 1e-9;
            assert!(
                (sim - real).abs() <= 0.01 + 1e-9,
                "period {period_ms} ms: sim {sim} vs real {real}"
            );
            assert_eq!(
                times.len() as f64,
                (sim / 0.01).round(),
                "period {period_ms} ms: one reading per model sample"
            );
            assert!(
                times.windows(2).all(|w| w[0] < w[1]),
                "period {period_ms} ms: no reading twice, in order"
            );
            assert!(ticks > 0);
        }
    }

    #[test]
    fn a_tick_that_ran_no_model_sample_publishes_truth_but_no_reading() {
        let mut core = core(Face::Services);
        let out = core.handle(&Event::Tick, T0 + 4 * MS);
        assert!(out.imu_raw.is_empty());
        assert!(out.truth.is_some());
        let out = core.handle(&Event::Tick, T0 + 11 * MS);
        assert_eq!(out.imu_raw.len(), 1);
        assert_eq!(out.imu_raw[0].1, T0 + 11 * MS - MS, "read at 10 ms");
    }

    #[test]
    fn the_wire_face_publishes_no_servo_states() {
        let mut core = core(Face::Wire);
        let out = core.handle(&Event::Tick, T0 + 20 * MS);
        assert_eq!(out.servo_states, None);
        assert!(out.truth.is_some());
        assert_eq!(out.imu_raw.len(), 2);
    }

    #[test]
    fn joint_targets_apply_after_the_plant_ran_up_to_them_and_carry_their_origin() {
        let mut core = core(Face::Services);
        let mut t = JointTargets {
            goal_ticks: core.plant().stance_ticks(),
            ..JointTargets::default()
        };
        t.goal_ticks[3] -= 60;
        t.header.origin_ns = 777;
        core.handle(&Event::Joints(t), T0 + 200 * MS);
        assert!((core.plant().sim_time_s() - 0.2).abs() < 1e-9, "ran first");
        // 60 ticks are more than an AX-12A turns in a period: 22 a period, from where it stands
        let present = core.plant().servo_states().present_ticks[3];
        let goal = |c: &SimCore| c.plant().servo(3).map(|s| s.goal_tick);
        assert_eq!(
            goal(&core),
            Some(present - 22),
            "the first goals from the present pose"
        );
        core.handle(&Event::Joints(t), T0 + 220 * MS);
        assert_eq!(goal(&core), Some(present - 44));
        core.handle(&Event::Joints(t), T0 + 240 * MS);
        assert_eq!(goal(&core), Some(t.goal_ticks[3]), "reached, not overshot");
        assert_eq!(goal(&core).map(|g| present - g), Some(60));
        let out = core.handle(&Event::Tick, T0 + 700 * MS);
        let (states, origin) = out.servo_states.expect("states");
        assert_eq!(origin, 777);
        assert_eq!(out.truth.map(|t| t.1), Some(777));
        assert!(
            states.present_ticks[3].abs_diff(t.goal_ticks[3]) <= 3,
            "{states:?}"
        );
    }

    /// A plant resumed while its servos swing: the first targets go on from the goals they
    /// hold, not from where they lag behind them; a limp one from where it hangs.
    #[test]
    fn a_resumed_plant_goes_on_from_the_goals_its_servos_hold() {
        let d = RobotDescription::phantomx();
        let mut a = core(Face::Services);
        let stance = a.plant().stance_ticks();
        a.handle(
            &Event::Joints(JointTargets {
                goal_ticks: stance,
                ..JointTargets::default()
            }),
            T0 + 300 * MS,
        );
        // every servo swings: goals 20 ticks a period away from the stance for 3 periods
        let mut goal = stance;
        for k in 1..=3u64 {
            for (j, g) in goal.iter_mut().enumerate() {
                *g = if j % 2 == 0 { *g + 20 } else { *g - 20 };
            }
            a.handle(
                &Event::Joints(JointTargets {
                    goal_ticks: goal,
                    ..JointTargets::default()
                }),
                T0 + (300 + 20 * k) * MS,
            );
        }
        a.handle(&Event::Tick, T0 + 370 * MS);
        let held = a.plant().servo_states();
        let lag = (0..JOINTS)
            .map(|j| held.goal_ticks[j].abs_diff(held.present_ticks[j]))
            .max();
        assert!(lag > Some(22), "the servos lag their goals: {lag:?}");
        for limp in [None, Some(4usize)] {
            let mut snap = a.plant().snapshot();
            if let Some(j) = limp {
                snap.servos[j].torque_enabled = false;
            }
            let plant = Plant::resume(&d, PlantConfig::without_noise(), &snap).expect("resume");
            let mut b = SimCore::new(plant, Face::Services, T0 + 370 * MS);
            b.handle(&Event::Tick, T0 + 380 * MS);
            let present = b.plant().servo_states().present_ticks;
            // the gait's next targets: one more period of the same swing
            let next: [u16; JOINTS] = std::array::from_fn(|j| {
                if j % 2 == 0 {
                    goal[j] + 20
                } else {
                    goal[j] - 20
                }
            });
            b.handle(
                &Event::Joints(JointTargets {
                    goal_ticks: next,
                    ..JointTargets::default()
                }),
                T0 + 380 * MS,
            );
            let applied = b.plant().servo_states().goal_ticks;
            for j in 0..JOINTS {
                let from = if limp == Some(j) { present[j] } else { goal[j] };
                let want = if from.abs_diff(next[j]) <= 22 {
                    next[j]
                } else if next[j] > from {
                    from + 22
                } else {
                    from - 22
                };
                assert_eq!(applied[j], want, "joint {j}, limp {limp:?}");
            }
        }
    }

    #[test]
    fn the_speed_limit_follows_the_targets_period_at_every_gait_rate() {
        for rate in [20.0, 25.0, 50.0, 100.0, 500.0] {
            let period = 1.0 / rate;
            let mut core = core(Face::Services);
            core.set_targets_period(period);
            let limit = slew_limit_every(core.plant(), period);
            let start = core.plant().servo_states().present_ticks[3];
            let mut now = T0;
            let mut last = start;
            for k in 1..=5u64 {
                let t = JointTargets {
                    goal_ticks: [0; JOINTS],
                    ..JointTargets::default()
                };
                now += (period * 1e9).round() as u64;
                core.handle(&Event::Joints(t), now);
                let g = core.plant().servo(3).map_or(0, |s| s.goal_tick);
                // a whole period's worth each time: what a gait at this rate may plan
                assert_eq!(
                    last - g,
                    limit.max_step(period).min(last),
                    "{rate} Hz, message {k}"
                );
                last = g;
            }
            // the 50 Hz limit would have cut a 20 Hz gait's period to two of its own
            if rate < 25.0 {
                assert!(
                    limit.max_step(period) > slew_limit(core.plant()).max_step(period),
                    "{rate} Hz"
                );
            }
        }
    }

    #[test]
    fn whatever_the_targets_no_goal_moves_faster_than_the_servo_and_a_reset_starts_over() {
        let mut core = core(Face::Services);
        let limit = slew_limit(core.plant());
        // from the goals the standing servos hold (their present positions sag below them)
        let mut last = core.plant().servo_states().goal_ticks;
        let mut now = T0;
        // whole-range jumps every message, at periods from 1 to 100 ms
        for (k, ms) in (1..=100u64).cycle().take(400).enumerate() {
            let t = JointTargets {
                goal_ticks: [if k % 3 == 0 { 0 } else { 1023 }; JOINTS],
                ..JointTargets::default()
            };
            let dt = if k == 0 {
                JOINT_TARGETS_PERIOD_S
            } else {
                ms as f64 * 1e-3
            };
            now += ms * MS;
            core.handle(&Event::Joints(t), now);
            for (i, was) in last.iter_mut().enumerate() {
                let g = core.plant().servo(i).map_or(0, |s| s.goal_tick);
                let bound = limit.max_step(dt);
                assert!(
                    g.abs_diff(*was) <= bound,
                    "message {k}, joint {i}: {was} -> {g}"
                );
                *was = g;
            }
        }
        core.handle(
            &Event::Control(SimControl {
                command: sim_command::RESET,
                ..SimControl::default()
            }),
            now + 10 * MS,
        );
        let stance = core.plant().servo_states().goal_ticks;
        let t = JointTargets {
            goal_ticks: [1023; JOINTS],
            ..JointTargets::default()
        };
        core.handle(&Event::Joints(t), now + 5_000 * MS);
        for (i, p) in stance.iter().enumerate() {
            let g = core.plant().servo(i).map_or(0, |s| s.goal_tick);
            assert!(
                g.abs_diff(*p) <= 22,
                "after RESET joint {i}: from {p} to {g}"
            );
        }
    }

    #[test]
    fn sim_control_steps_the_floor_and_a_fall_is_reported_once() {
        let mut core = core(Face::Services);
        core.handle(
            &Event::Control(SimControl {
                command: sim_command::FLOOR_STEP,
                floor_rpy_rad: [0.1, 0.0, 0.0],
                ..SimControl::default()
            }),
            T0 + 10 * MS,
        );
        assert_eq!(core.plant().truth().floor_rpy_rad, [0.1, 0.0, 0.0]);
        // the left legs fold up and in, as high as they go: it tips over to the left
        let d = core.plant().description().clone();
        let kin = crate::kinematics::LegKinematics::new(&d);
        let mut t = JointTargets {
            goal_ticks: core.plant().stance_ticks(),
            ..JointTargets::default()
        };
        for leg in 0..3 {
            let f = kin.foot_body(leg, [0.0; 3]);
            let ([mx, my], _) = d.mount(leg);
            let folded = [mx + (f[0] - mx) * 0.5, my + (f[1] - my) * 0.5, 0.06];
            let a = kin.solve(leg, folded);
            for (j, angle) in a.into_iter().enumerate() {
                t.goal_ticks[leg * 3 + j] = d.angle_to_tick(leg, j, angle).round() as u16;
            }
        }
        let mut falls = 0;
        for k in 1..=300 {
            // the goals go out with every tick: the servos' speed limit takes them there
            core.handle(&Event::Joints(t), T0 + k * 10 * MS);
            let out = core.handle(&Event::Tick, T0 + 10 * MS + k * 10 * MS);
            falls += out.faults.iter().filter(|f| f.contains("fell")).count();
        }
        assert!(
            core.plant().truth().fallen != 0,
            "{:?}",
            core.plant().truth()
        );
        assert_eq!(falls, 1, "told once");
        core.handle(
            &Event::Control(SimControl {
                command: sim_command::RESET,
                ..SimControl::default()
            }),
            T0 + 4_000 * MS,
        );
        assert_eq!(core.plant().truth().fallen, 0);
    }

    #[test]
    fn with_snapshots_kept_a_tick_returns_the_world_after_it_when_it_changed() {
        let mut core = core(Face::Services);
        assert_eq!(
            core.handle(&Event::Tick, T0 + 10 * MS).snapshot,
            None,
            "off"
        );
        core.keep_snapshots(true);
        let t = JointTargets {
            goal_ticks: core.plant().stance_ticks(),
            ..JointTargets::default()
        };
        assert_eq!(core.handle(&Event::Joints(t), T0 + 15 * MS).snapshot, None);
        let out = core.handle(&Event::Tick, T0 + 30 * MS);
        let snap = out.snapshot.expect("a tick's snapshot");
        let (truth, _) = out.truth.expect("truth");
        assert_eq!(snap.sim_time_s, truth.sim_time_s);
        assert_eq!(snap.samples, 3);
        assert_eq!(out.imu_raw.len(), 2);
        assert!(
            snap.imu_unread.is_empty(),
            "the readings handed out are not in it"
        );
        // the world it holds is the one the core goes on with
        let resumed = Plant::resume(
            core.plant().description(),
            core.plant().config().clone(),
            &snap,
        )
        .expect("resume");
        assert_eq!(resumed.truth(), core.plant().truth());
        // ticks faster than the model: a tick that changed nothing writes nothing
        let out = core.handle(&Event::Tick, T0 + 31 * MS);
        assert!(
            out.truth.is_some() && out.snapshot.is_none(),
            "no sample ran"
        );
        let out = core.handle(&Event::Tick, T0 + 40 * MS);
        assert_eq!(out.snapshot.map(|s| s.samples), Some(4), "a sample ran");
        core.handle(&Event::Joints(t), T0 + 41 * MS);
        let out = core.handle(&Event::Tick, T0 + 42 * MS);
        assert!(out.snapshot.is_some(), "new goals reached the plant");
        assert!(core.handle(&Event::Tick, T0 + 43 * MS).snapshot.is_none());
        core.plant_mut().set_torque_limit(0, 500);
        let out = core.handle(&Event::Tick, T0 + 44 * MS);
        assert_eq!(
            out.snapshot.map(|s| s.servos[0].torque_limit),
            Some(500),
            "a register written on the bus"
        );
    }

    fn servo_fault(id: u8, code: u8) -> Event {
        Event::Control(SimControl {
            command: sim_command::SERVO_FAULT,
            servo_id: id,
            fault: code,
            ..SimControl::default()
        })
    }

    #[test]
    fn a_servo_fault_is_a_note_naming_the_servo_and_a_bad_one_a_fault_that_changes_nothing() {
        let mut core = core(Face::Services);
        let out = core.handle(&servo_fault(7, servo_fault::OVERHEAT), T0 + 10 * MS);
        assert_eq!(out.faults, Vec::<String>::new());
        assert_eq!(
            out.notes,
            ["sim event: servo ID 7 (LR coxa) overheated: 75 C, torque off, limp"]
        );
        // the injected shutdown is not reported again as the model's own overload
        let out = core.handle(&Event::Tick, T0 + 20 * MS);
        assert!(out.faults.is_empty() && out.notes.is_empty(), "{out:?}");
        let (states, _) = out.servo_states.expect("states");
        assert_eq!(states.temperature_c[6], 75);
        for (event, expected) in [
            (servo_fault(19, servo_fault::SILENT), "ID 19"),
            (servo_fault(0, servo_fault::OVERLOAD), "ID 0"),
            (servo_fault(7, 4), "code 4"),
            (
                Event::Control(SimControl {
                    command: 0,
                    ..SimControl::default()
                }),
                "sim command 0",
            ),
        ] {
            let before = core.plant().servo_states();
            let out = core.handle(&event, T0 + 30 * MS);
            assert_eq!(out.faults.len(), 1, "{event:?}");
            assert!(
                out.faults[0].contains(expected) && out.faults[0].contains("ignored"),
                "{:?}",
                out.faults
            );
            assert!(out.notes.is_empty());
            assert_eq!(core.plant().servo_states(), before, "{event:?}");
        }
        let out = core.handle(&servo_fault(7, servo_fault::NONE), T0 + 40 * MS);
        assert_eq!(out.notes, ["sim event: servo ID 7 (LR coxa) healed"]);
    }

    #[test]
    fn a_healed_servo_is_caught_up_from_the_goal_it_held_not_jumped_to_the_target() {
        let mut core = core(Face::Services);
        let stance = core.plant().stance_ticks();
        let mut t = JointTargets {
            goal_ticks: stance,
            ..JointTargets::default()
        };
        let mut now = T0;
        for _ in 0..5 {
            now += 20 * MS;
            core.handle(&Event::Joints(t), now);
        }
        // LM coxa (ID 13) goes silent; meanwhile its target moves 200 ticks away
        core.handle(&servo_fault(13, servo_fault::SILENT), now + MS);
        t.goal_ticks[3] = stance[3] - 200;
        for _ in 0..50 {
            now += 20 * MS;
            core.handle(&Event::Joints(t), now);
        }
        let goal = |c: &SimCore| c.plant().servo(3).map_or(0, |s| s.goal_tick);
        assert_eq!(goal(&core), stance[3], "it kept the goal it had");
        core.handle(&servo_fault(13, servo_fault::NONE), now + MS);
        now += 20 * MS;
        core.handle(&Event::Joints(t), now);
        let first = goal(&core);
        assert!(
            first < stance[3] && stance[3] - first <= 22,
            "from its goal {}: {first}",
            stance[3]
        );
        for _ in 0..10 {
            now += 20 * MS;
            core.handle(&Event::Joints(t), now);
        }
        assert_eq!(goal(&core), t.goal_ticks[3], "caught up");
    }

    #[test]
    fn an_overload_is_reported_once_when_it_starts() {
        let mut core = core(Face::Services);
        // LM coxa (index 3) pushed far beyond its stop: it strains, then overloads and goes limp
        let mut t = JointTargets {
            goal_ticks: core.plant().stance_ticks(),
            ..JointTargets::default()
        };
        t.goal_ticks[3] = 1023;
        let mut reports = Vec::new();
        for k in 1..=300 {
            core.handle(&Event::Joints(t), T0 + k * 10 * MS);
            let out = core.handle(&Event::Tick, T0 + 10 * MS + k * 10 * MS);
            reports.extend(out.faults);
        }
        let bits = core.plant().servo_states().error_bits[3];
        assert_eq!(bits & servo_error::OVERLOAD, servo_error::OVERLOAD);
        assert_eq!(reports.len(), 1, "{reports:?}");
        assert!(reports[0].contains("overload"), "{reports:?}");
    }
}
