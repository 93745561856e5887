//! The plant's side of simulated time ([`hexapod_types::clock`]): which phase of which tick the
//! set is in, and when it is complete. No I/O: the binary publishes [`Lockstep::clock`], hands
//! in the followers' answers and the ik's joint targets, and does each stage's work when
//! [`Lockstep::advance`] enters it.
//!
//! Rules:
//! - before the first tick the set is in [`Stage::Hello`] until every follower named at start
//!   has said which phases it answers;
//! - [`Stage::Input`] of tick `k` is complete when every follower of
//!   [`clock_phase::INPUT`] has answered tick `k`'s INPUT;
//! - [`Stage::Control`] is complete when every follower of [`clock_phase::CONTROL`] has answered,
//!   and, when the gait's answer names foot targets (`seq` not 0), the ik's joint targets of that
//!   sequence number have come (they may come before the gait's answer: the ik is quick);
//! - [`Stage::Bus`] (the servo-bus on the wire face) is complete when every follower of
//!   [`clock_phase::BUS`] has answered: the joint targets are on the wire and the states read;
//! - an ik that dies between the gait's targets and its answer never answers them (a restarted
//!   ik only hears targets published after it): when nothing but those joint targets has been
//!   awaited for [`IK_GIVE_UP_S`] of wall time, the tick goes on without them (the world steps
//!   on the goals it has; the gait holds for its silent ik and publishes again, which the new
//!   ik answers);
//! - a phase nobody follows is complete at once (on the services face nobody follows BUS);
//!   answers to another tick or phase, and from processes not named, change nothing.

use std::collections::{BTreeMap, BTreeSet};

use hexapod_types::time::SIM_EPOCH_NS;
use hexapod_types::{ClockAck, SimClock, clock_phase};

/// How long the lockstep waits for joint targets an ik may never send (wall time, seconds).
pub const IK_GIVE_UP_S: f64 = 1.0;

/// Where the set is in its tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// Waiting for every follower to say hello.
    Hello,
    /// The tick's inputs (remote, imu, recorder).
    Input,
    /// The control tick (gait, then ik).
    Control,
    /// The bus cycle (servo-bus).
    Bus,
}

/// Why simulated time cannot run as asked.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LockstepError {
    /// The control rate is not a number of Hz the gait runs at.
    #[error("a control rate of {0} Hz is not between 20 and 1000")]
    Rate(f64),
    /// A follower's name is empty or given twice.
    #[error("follower `{0}` is empty or named twice")]
    Follower(String),
}

/// The lockstep state.
#[derive(Debug, Clone)]
pub struct Lockstep {
    /// Each follower's phases, once it said hello.
    followers: BTreeMap<String, Option<u8>>,
    period_ns: u64,
    period_s: f64,
    tick: u64,
    stage: Stage,
    answered: BTreeSet<String>,
    feet_seq: Option<u64>,
    joints_seq: u64,
}

impl Lockstep {
    /// Lockstep for a gait at `rate_hz`, with `followers` (their iceoryx2 node names: `remote`,
    /// `imu`, `gait`, `recorder`).
    pub fn new(
        followers: impl IntoIterator<Item = String>,
        rate_hz: f64,
    ) -> Result<Self, LockstepError> {
        if !(rate_hz.is_finite() && (20.0..=1000.0).contains(&rate_hz)) {
            return Err(LockstepError::Rate(rate_hz));
        }
        let mut map = BTreeMap::new();
        for f in followers {
            if f.is_empty() || map.contains_key(&f) {
                return Err(LockstepError::Follower(f));
            }
            map.insert(f, None);
        }
        Ok(Self {
            followers: map,
            // the gait's own period: whole nanoseconds of 1/rate, as its core counts
            period_ns: (1e9 / rate_hz).round() as u64,
            // the harness steps its plant by exactly this
            period_s: 1.0 / rate_hz,
            tick: 0,
            stage: Stage::Hello,
            answered: BTreeSet::new(),
            feet_seq: None,
            joints_seq: 0,
        })
    }

    /// The stage the set is in.
    pub fn stage(&self) -> Stage {
        self.stage
    }

    /// The tick's number.
    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// The tick's simulated time.
    pub fn now_ns(&self) -> u64 {
        SIM_EPOCH_NS + self.tick * self.period_ns
    }

    /// The control period the world is stepped by, seconds.
    pub fn period_s(&self) -> f64 {
        self.period_s
    }

    /// The clock message of the present stage (to publish on entering it, and again to a
    /// follower that may have missed it).
    pub fn clock(&self) -> SimClock {
        SimClock {
            now_ns: self.now_ns(),
            tick: self.tick,
            period_ns: self.period_ns,
            phase: match self.stage {
                Stage::Hello => clock_phase::HELLO,
                Stage::Input => clock_phase::INPUT,
                Stage::Control => clock_phase::CONTROL,
                Stage::Bus => clock_phase::BUS,
            },
            ..SimClock::default()
        }
    }

    /// An answer from follower `from`.
    pub fn on_ack(&mut self, from: &str, ack: &ClockAck) {
        let Some(phases) = self.followers.get_mut(from) else {
            return;
        };
        if ack.phase == clock_phase::HELLO {
            *phases = Some(ack.phases);
            return;
        }
        let current = self.clock();
        if ack.tick != current.tick || ack.phase != current.phase || self.stage == Stage::Hello {
            return;
        }
        self.answered.insert(from.to_string());
        if ack.phase == clock_phase::CONTROL {
            self.feet_seq = Some(self.feet_seq.unwrap_or(0).max(ack.seq));
        }
    }

    /// The present stage has waited `stalled_s` of wall time: past [`IK_GIVE_UP_S`] with only
    /// the ik's answer missing, the tick goes on without it. Returns whether it gave up.
    pub fn on_stall(&mut self, stalled_s: f64) -> bool {
        let only_ik = self.ik_owes() && !self.followers.iter().any(|(n, p)| self.owes(n, *p));
        if only_ik && stalled_s >= IK_GIVE_UP_S {
            self.feet_seq = Some(0);
            return true;
        }
        false
    }

    /// Joint targets from the ik with sequence number `seq`.
    pub fn on_joints(&mut self, seq: u64) {
        self.joints_seq = seq;
    }

    /// Whether `name` (answering `phases`) still owes the present stage an answer.
    fn owes(&self, name: &str, phases: Option<u8>) -> bool {
        match self.stage {
            Stage::Hello => phases.is_none(),
            _ => {
                phases.is_some_and(|p| p & clock_phase::bit(self.clock().phase) != 0)
                    && !self.answered.contains(name)
            }
        }
    }

    /// Whether the ik's joint targets for the gait's foot targets have not come yet.
    fn ik_owes(&self) -> bool {
        self.stage == Stage::Control
            && self
                .feet_seq
                .is_some_and(|seq| seq != 0 && self.joints_seq != seq)
    }

    /// The followers the present stage still waits for (`ik` for joint targets not come).
    pub fn waiting(&self) -> Vec<String> {
        let mut w: Vec<String> = self
            .followers
            .iter()
            .filter(|(n, p)| self.owes(n, **p))
            .map(|(n, _)| n.clone())
            .collect();
        if self.ik_owes() {
            w.push("ik".to_string());
        }
        w
    }

    /// Whether the present stage is complete (called on every wake-up: no allocation).
    pub fn complete(&self) -> bool {
        !self.ik_owes() && !self.followers.iter().any(|(n, p)| self.owes(n, *p))
    }

    /// Enters the next stage (Hello -> Input of tick 0 -> Control -> Bus -> Input of the next
    /// tick) and returns it. Called only when [`Lockstep::complete`].
    pub fn advance(&mut self) -> Stage {
        self.answered.clear();
        self.stage = match self.stage {
            Stage::Hello => Stage::Input,
            Stage::Input => {
                self.feet_seq = None;
                Stage::Control
            }
            Stage::Control => Stage::Bus,
            Stage::Bus => {
                self.tick += 1;
                Stage::Input
            }
        };
        self.stage
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ack(tick: u64, phase: u8, seq: u64) -> ClockAck {
        ClockAck {
            tick,
            phase,
            seq,
            ..ClockAck::default()
        }
    }

    fn hello(phases: u8) -> ClockAck {
        ClockAck {
            phase: clock_phase::HELLO,
            phases,
            ..ClockAck::default()
        }
    }

    const IN: u8 = clock_phase::bit(clock_phase::INPUT);
    const CTL: u8 = clock_phase::bit(clock_phase::CONTROL);

    fn set() -> Lockstep {
        let mut l =
            Lockstep::new(["remote", "imu", "gait"].map(String::from), 50.0).expect("lockstep");
        assert_eq!(l.stage(), Stage::Hello);
        l.on_ack("remote", &hello(IN));
        l.on_ack("imu", &hello(IN));
        assert_eq!(l.waiting(), vec!["gait".to_string()]);
        l.on_ack("gait", &hello(CTL));
        assert!(l.complete());
        assert_eq!(l.advance(), Stage::Input);
        l
    }

    #[test]
    fn bad_rates_and_followers_are_refused() {
        for r in [0.0, 19.9, 1000.1, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                Lockstep::new(Vec::<String>::new(), r),
                Err(LockstepError::Rate(_))
            ));
        }
        assert!(Lockstep::new(Vec::<String>::new(), 20.0).is_ok());
        assert!(Lockstep::new(Vec::<String>::new(), 1000.0).is_ok());
        for names in [vec!["a", "a"], vec![""]] {
            assert!(matches!(
                Lockstep::new(names.into_iter().map(String::from), 50.0),
                Err(LockstepError::Follower(_))
            ));
        }
    }

    #[test]
    fn a_tick_waits_for_every_input_then_the_gait_then_its_joints() {
        let mut l = set();
        assert_eq!((l.tick(), l.clock().phase), (0, clock_phase::INPUT));
        assert_eq!(l.now_ns(), SIM_EPOCH_NS);
        l.on_ack("remote", &ack(0, clock_phase::INPUT, 0));
        assert!(!l.complete(), "the imu has not answered");
        // answers to another phase, another tick or from a stranger do not count
        l.on_ack("imu", &ack(0, clock_phase::CONTROL, 0));
        l.on_ack("imu", &ack(1, clock_phase::INPUT, 0));
        l.on_ack("stranger", &ack(0, clock_phase::INPUT, 0));
        assert_eq!(l.waiting(), vec!["imu".to_string()]);
        l.on_ack("imu", &ack(0, clock_phase::INPUT, 0));
        assert!(l.complete());
        assert_eq!(l.advance(), Stage::Control);
        assert_eq!(l.waiting(), vec!["gait".to_string()]);
        // the ik's answer may come first
        l.on_joints(7);
        l.on_ack("gait", &ack(0, clock_phase::CONTROL, 8));
        assert_eq!(
            l.waiting(),
            vec!["ik".to_string()],
            "joints 7 are not the targets 8"
        );
        l.on_joints(8);
        assert!(l.complete());
        assert_eq!(l.advance(), Stage::Bus);
        assert!(l.complete(), "nobody follows the bus on the services face");
        assert_eq!(l.advance(), Stage::Input);
        assert_eq!(l.tick(), 1);
        assert_eq!(l.now_ns(), SIM_EPOCH_NS + 20_000_000);
        assert!(!l.complete(), "a new tick needs new answers");
    }

    #[test]
    fn joint_targets_a_dead_ik_never_sends_are_given_up_after_a_second_and_only_those() {
        let mut l = set();
        l.on_ack("remote", &ack(0, clock_phase::INPUT, 0));
        // a stall in another stage, or of another follower, is waited out
        assert!(!l.on_stall(5.0), "the imu still owes INPUT");
        l.on_ack("imu", &ack(0, clock_phase::INPUT, 0));
        l.advance();
        assert!(!l.on_stall(5.0), "the gait still owes CONTROL");
        l.on_ack("gait", &ack(0, clock_phase::CONTROL, 4));
        assert_eq!(l.waiting(), vec!["ik".to_string()]);
        assert!(!l.on_stall(0.99), "under a second");
        assert!(!l.complete());
        assert!(l.on_stall(1.0));
        assert!(l.complete(), "the tick goes on without the joints");
        l.advance();
        l.advance();
        assert_eq!(l.tick(), 1);
    }

    #[test]
    fn a_gait_that_published_nothing_is_not_waited_for_by_the_ik() {
        let mut l = set();
        l.on_ack("remote", &ack(0, clock_phase::INPUT, 0));
        l.on_ack("imu", &ack(0, clock_phase::INPUT, 0));
        l.advance();
        l.on_ack("gait", &ack(0, clock_phase::CONTROL, 0));
        assert!(l.complete());
    }

    #[test]
    fn with_a_servo_bus_the_tick_waits_for_its_bus_cycle() {
        let mut l = Lockstep::new(["gait", "servo-bus"].map(String::from), 50.0).expect("ls");
        l.on_ack("gait", &hello(CTL));
        l.on_ack("servo-bus", &hello(clock_phase::bit(clock_phase::BUS)));
        l.advance();
        assert!(l.complete(), "nobody answers INPUT");
        l.advance();
        l.on_ack("gait", &ack(0, clock_phase::CONTROL, 1));
        l.on_joints(1);
        assert!(l.complete());
        assert_eq!(l.advance(), Stage::Bus);
        assert_eq!(l.clock().phase, clock_phase::BUS);
        assert_eq!(l.waiting(), vec!["servo-bus".to_string()]);
        l.on_ack("servo-bus", &ack(0, clock_phase::CONTROL, 1));
        assert!(!l.complete(), "an answer to another phase");
        l.on_ack("servo-bus", &ack(0, clock_phase::BUS, 1));
        assert!(l.complete());
        assert_eq!(l.advance(), Stage::Input);
        assert_eq!(l.tick(), 1);
    }

    #[test]
    fn a_phase_nobody_follows_is_complete_at_once() {
        let mut l = Lockstep::new(["gait".to_string()], 100.0).expect("lockstep");
        l.on_ack("gait", &hello(CTL));
        l.advance();
        assert!(l.complete(), "nobody answers INPUT");
        l.advance();
        assert!(!l.complete());
        assert_eq!(l.clock().period_ns, 10_000_000);
    }

    #[test]
    fn the_clock_counts_whole_periods_at_every_rate() {
        for rate in [20.0, 50.0, 100.0, 200.0, 500.0, 1000.0] {
            let mut l = Lockstep::new(Vec::<String>::new(), rate).expect("lockstep");
            for _ in 0..(3 * 1000 + 1) {
                l.advance();
            }
            // Hello -> Input 0, then 1000 ticks of three stages
            assert_eq!(l.tick(), 1000, "{rate} Hz");
            assert_eq!(
                l.now_ns() - SIM_EPOCH_NS,
                1000 * (1e9 / rate).round() as u64,
                "{rate} Hz"
            );
            assert_eq!(l.period_s(), 1.0 / rate);
        }
    }
}
