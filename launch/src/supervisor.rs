//! The launcher's decisions, without any I/O: which process to start next, when one is ready,
//! whether an exited one is restarted (and after what backoff), when the set ends, and the
//! stop sequence (reverse start order, stop signal, SIGKILL after the timeout).
//!
//! The shell (`crate::run`) feeds [`Event`]s and the current time into [`Supervisor::step`] and
//! carries out the [`Action`]s it returns; tests drive the same API with hand-made events.
//! Every happening of the story (started, ready, exited, killed, restart scheduled, gave up,
//! stopped) is also an [`Action::Publish`] of the [`LaunchEvent`] the shell sends on
//! `hexapod/launch/events`.

use std::fmt;
use std::time::Duration;

use hexapod_types::{LaunchEvent, launch_event, write_fixed_text};
use nix::sys::signal::Signal;

use crate::config::{ProcessPlan, Readiness, RestartPolicy};

/// The longest backoff between restarts, however many there were.
pub const MAX_BACKOFF: Duration = Duration::from_secs(10);
/// How long to wait for a SIGKILLed process to be reaped before giving up on it.
pub const KILL_GRACE: Duration = Duration::from_secs(5);

/// How a process ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExitKind {
    /// It exited with this code.
    Code(i32),
    /// A signal killed it.
    Signal(i32),
}

impl ExitKind {
    /// Exit code 0.
    pub fn success(self) -> bool {
        self == ExitKind::Code(0)
    }
}

impl fmt::Display for ExitKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ExitKind::Code(c) => write!(f, "exit code {c}"),
            ExitKind::Signal(s) => match Signal::try_from(*s) {
                Ok(sig) => write!(f, "killed by {}", sig.as_str()),
                Err(_) => write!(f, "killed by signal {s}"),
            },
        }
    }
}

/// What the supervisor needs to know of a process.
#[derive(Debug, Clone)]
pub struct Policy {
    /// Its name, for messages.
    pub name: String,
    /// When it is ready.
    pub ready: ReadyKind,
    /// Restart policy.
    pub restart: RestartPolicy,
    /// Restarts allowed.
    pub max_restarts: u32,
    /// First restart delay (doubles each time, up to [`MAX_BACKOFF`]).
    pub backoff: Duration,
    /// Stop signal.
    pub stop_signal: Signal,
    /// Time from the stop signal to SIGKILL.
    pub stop_timeout: Duration,
    /// Its final failure fails the set.
    pub required: bool,
    /// Its success ends the set.
    pub ends_set: bool,
}

/// Readiness as the supervisor sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ReadyKind {
    /// Ready once started.
    Started,
    /// Ready after a delay.
    Delay(Duration),
    /// Ready when the shell reports [`Event::Ready`] (a service or a file), or after the timeout.
    External(Duration),
}

impl From<&ProcessPlan> for Policy {
    fn from(p: &ProcessPlan) -> Self {
        Policy {
            name: p.name.clone(),
            ready: match p.ready {
                Readiness::Started => ReadyKind::Started,
                Readiness::Delay(d) => ReadyKind::Delay(d),
                Readiness::Service(_) | Readiness::File(_) => ReadyKind::External(p.ready_timeout),
            },
            restart: p.restart,
            max_restarts: p.max_restarts,
            backoff: p.backoff,
            stop_signal: p.stop_signal,
            stop_timeout: p.stop_timeout,
            required: p.required,
            ends_set: p.ends_set,
        }
    }
}

/// What happened, as the shell tells it.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// A [`Action::Spawn`] succeeded.
    Spawned {
        /// The process.
        idx: usize,
        /// Its pid.
        pid: i32,
    },
    /// A [`Action::Spawn`] failed.
    SpawnFailed {
        /// The process.
        idx: usize,
        /// Why.
        error: String,
    },
    /// Its readiness condition holds.
    Ready {
        /// The process.
        idx: usize,
    },
    /// It was reaped.
    Exited {
        /// The process.
        idx: usize,
        /// How.
        how: ExitKind,
    },
    /// SIGINT / SIGTERM / SIGHUP reached the launcher.
    StopRequested(Signal),
}

/// What the shell must do.
#[derive(Debug, Clone, PartialEq)]
pub enum Action {
    /// Start the process (answer with [`Event::Spawned`] or [`Event::SpawnFailed`]).
    Spawn(usize),
    /// Send the signal to the process (its process group).
    Signal(usize, Signal),
    /// SIGKILL the process (its process group).
    Kill(usize),
    /// Tell the user.
    Note(String),
    /// Publish this event on `hexapod/launch/events` (header left to the publisher).
    Publish(LaunchEvent),
}

/// Why the set ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Outcome {
    /// A process marked `ends_set` exited successfully.
    EndedBy(String),
    /// `--duration` elapsed.
    Duration,
    /// The launcher was asked to stop.
    Signal(Signal),
    /// Every process exited by itself.
    AllExited,
    /// A required process failed for good.
    RequiredFailed(String),
}

impl Outcome {
    /// The launcher's exit code: 0 for a set that ended as planned, 1 when a required process
    /// failed, 128 + signal when the launcher was stopped by a signal (as a shell expects).
    pub fn exit_code(&self) -> i32 {
        match self {
            Outcome::EndedBy(_) | Outcome::Duration | Outcome::AllExited => 0,
            Outcome::RequiredFailed(_) => 1,
            Outcome::Signal(s) => 128 + *s as i32,
        }
    }
}

impl fmt::Display for Outcome {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Outcome::EndedBy(n) => write!(f, "`{n}` finished"),
            Outcome::Duration => write!(f, "the --duration elapsed"),
            Outcome::Signal(s) => write!(f, "{} received", s.as_str()),
            Outcome::AllExited => write!(f, "every process exited"),
            Outcome::RequiredFailed(n) => write!(f, "required process `{n}` failed"),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum State {
    NotStarted,
    Spawning,
    Running {
        pid: i32,
        ready_at: Option<Duration>,
    },
    Backoff {
        until: Duration,
    },
    /// Stop signal sent; SIGKILL at `kill_at`.
    StopSent {
        kill_at: Duration,
    },
    /// SIGKILL sent; given up at `give_up_at`.
    Killed {
        give_up_at: Duration,
    },
    /// Ended for good (by itself, or stopped).
    Ended,
}

#[derive(Debug, Clone)]
struct Proc {
    policy: Policy,
    state: State,
    ready: bool,
    restarts: u32,
    last_exit: Option<ExitKind>,
    /// The pid of its latest start (0 before the first).
    pid: i32,
}

#[derive(Debug, Clone, PartialEq)]
enum Phase {
    Starting,
    Running,
    Stopping(Outcome),
    Done(Outcome),
}

/// The state of a process set.
#[derive(Debug, Clone)]
pub struct Supervisor {
    procs: Vec<Proc>,
    next: usize,
    phase: Phase,
    duration: Option<Duration>,
}

impl Supervisor {
    /// A set to start in the given order; `duration` stops it after that long.
    pub fn new(policies: Vec<Policy>, duration: Option<Duration>) -> Self {
        let procs = policies
            .into_iter()
            .map(|policy| Proc {
                policy,
                state: State::NotStarted,
                ready: false,
                restarts: 0,
                last_exit: None,
                pid: 0,
            })
            .collect();
        Self {
            procs,
            next: 0,
            phase: Phase::Starting,
            duration,
        }
    }

    /// Takes what happened up to `now` (time since the launch) and returns what to do.
    pub fn step(&mut self, now: Duration, events: &[Event]) -> Vec<Action> {
        let mut out = Vec::new();
        for e in events {
            self.on_event(now, e, &mut out);
        }
        self.on_time(now, &mut out);
        if matches!(self.phase, Phase::Starting) {
            self.start_next(&mut out);
        }
        if matches!(self.phase, Phase::Starting | Phase::Running) && self.all_ended() {
            self.phase = Phase::Done(Outcome::AllExited);
        }
        if matches!(self.phase, Phase::Stopping(_)) {
            self.advance_stop(now, &mut out);
        }
        out
    }

    /// The earliest time at which [`Supervisor::step`] has something to do without an event.
    pub fn next_deadline(&self) -> Option<Duration> {
        let mut best: Option<Duration> = None;
        let mut consider = |t: Duration| best = Some(best.map_or(t, |b| b.min(t)));
        for p in &self.procs {
            match p.state {
                State::Running {
                    ready_at: Some(t), ..
                } if !p.ready => consider(t),
                State::Backoff { until } => consider(until),
                State::StopSent { kill_at } => consider(kill_at),
                State::Killed { give_up_at } => consider(give_up_at),
                _ => {}
            }
        }
        if let (Some(d), Phase::Starting | Phase::Running) = (self.duration, &self.phase) {
            consider(d);
        }
        best
    }

    /// The processes whose service/file readiness the shell should check now.
    pub fn awaiting_readiness(&self) -> Vec<usize> {
        self.procs
            .iter()
            .enumerate()
            .filter(|(_, p)| {
                !p.ready
                    && matches!(p.state, State::Running { .. })
                    && matches!(p.policy.ready, ReadyKind::External(_))
            })
            .map(|(i, _)| i)
            .collect()
    }

    /// Why the set ended, once it has completely stopped.
    pub fn outcome(&self) -> Option<&Outcome> {
        match &self.phase {
            Phase::Done(o) => Some(o),
            _ => None,
        }
    }

    /// Whether the stop sequence has begun.
    pub fn is_stopping(&self) -> bool {
        matches!(self.phase, Phase::Stopping(_) | Phase::Done(_))
    }

    /// The pid of a running process.
    pub fn pid(&self, idx: usize) -> Option<i32> {
        match self.procs.get(idx)?.state {
            State::Running { pid, .. } => Some(pid),
            _ => None,
        }
    }

    /// Restarts so far of a process.
    pub fn restarts(&self, idx: usize) -> u32 {
        self.procs.get(idx).map_or(0, |p| p.restarts)
    }

    fn name(&self, idx: usize) -> &str {
        &self.procs[idx].policy.name
    }

    /// The event of `kind` for process `idx` (which exists), with its pid and restart counts.
    fn event(&self, idx: usize, kind: u8) -> LaunchEvent {
        let p = &self.procs[idx];
        let mut e = LaunchEvent {
            kind,
            pid: p.pid,
            restarts: p.restarts,
            max_restarts: p.policy.max_restarts,
            ..LaunchEvent::default()
        };
        write_fixed_text(&mut e.process, &p.policy.name);
        e
    }

    /// The event of `kind` saying how process `idx` ended.
    fn ended(&self, idx: usize, kind: u8, how: ExitKind) -> LaunchEvent {
        let mut e = self.event(idx, kind);
        match how {
            ExitKind::Code(c) => e.exit_code = c,
            ExitKind::Signal(s) => e.signal = s,
        }
        e
    }

    fn on_event(&mut self, now: Duration, e: &Event, out: &mut Vec<Action>) {
        match *e {
            Event::Spawned { idx, pid } => {
                let Some(p) = self.procs.get_mut(idx) else {
                    return;
                };
                let ready_at = match p.policy.ready {
                    ReadyKind::Started => {
                        p.ready = true;
                        None
                    }
                    ReadyKind::Delay(d) | ReadyKind::External(d) => Some(now + d),
                };
                p.state = State::Running { pid, ready_at };
                p.pid = pid;
                let ready = p.ready;
                out.push(Action::Publish(self.event(idx, launch_event::STARTED)));
                if ready {
                    out.push(Action::Publish(self.event(idx, launch_event::READY)));
                }
            }
            Event::SpawnFailed { idx, ref error } => {
                if idx >= self.procs.len() {
                    return;
                }
                out.push(Action::Note(format!(
                    "{}: cannot start: {error}",
                    self.name(idx)
                )));
                self.procs[idx].pid = 0;
                out.push(Action::Publish(self.ended(
                    idx,
                    launch_event::GAVE_UP,
                    ExitKind::Code(127),
                )));
                // Starting again would fail the same way: this is final.
                self.finish(idx, ExitKind::Code(127), out);
            }
            Event::Ready { idx } => {
                if let Some(p) = self.procs.get_mut(idx)
                    && matches!(p.state, State::Running { .. })
                    && !p.ready
                {
                    p.ready = true;
                    out.push(Action::Publish(self.event(idx, launch_event::READY)));
                }
            }
            Event::Exited { idx, how } => self.on_exit(now, idx, how, out),
            Event::StopRequested(sig) => match &self.phase {
                Phase::Starting | Phase::Running => {
                    out.push(Action::Note(format!("{} received: stopping", sig.as_str())));
                    self.begin_stop(Outcome::Signal(sig));
                }
                Phase::Stopping(_) => {
                    out.push(Action::Note(format!(
                        "{} received again: killing everything now",
                        sig.as_str()
                    )));
                    for i in 0..self.procs.len() {
                        if matches!(
                            self.procs[i].state,
                            State::Running { .. } | State::StopSent { .. }
                        ) {
                            out.push(Action::Kill(i));
                            self.procs[i].state = State::Killed {
                                give_up_at: now + KILL_GRACE,
                            };
                        }
                    }
                }
                Phase::Done(_) => {}
            },
        }
    }

    fn on_exit(&mut self, now: Duration, idx: usize, how: ExitKind, out: &mut Vec<Action>) {
        let Some(p) = self.procs.get_mut(idx) else {
            return;
        };
        p.last_exit = Some(how);
        if matches!(self.phase, Phase::Stopping(_) | Phase::Done(_)) {
            p.state = State::Ended;
            out.push(Action::Note(format!("{}: stopped ({how})", p.policy.name)));
            out.push(Action::Publish(self.ended(idx, launch_event::STOPPED, how)));
            return;
        }
        let kind = match how {
            ExitKind::Code(_) => launch_event::EXITED,
            ExitKind::Signal(_) => launch_event::KILLED,
        };
        out.push(Action::Publish(self.ended(idx, kind, how)));
        let p = &mut self.procs[idx];
        let ok = how.success();
        if ok && p.policy.ends_set {
            p.state = State::Ended;
            let name = p.policy.name.clone();
            out.push(Action::Note(format!("{name}: finished; stopping the set")));
            self.begin_stop(Outcome::EndedBy(name));
            return;
        }
        let wanted = match p.policy.restart {
            RestartPolicy::Never => false,
            RestartPolicy::OnFailure => !ok,
            RestartPolicy::Always => true,
        };
        if wanted && p.restarts < p.policy.max_restarts {
            p.restarts += 1;
            let delay = backoff(p.policy.backoff, p.restarts);
            p.state = State::Backoff { until: now + delay };
            out.push(Action::Note(format!(
                "{}: {how}; restart {} of {} in {:.1} s",
                p.policy.name,
                p.restarts,
                p.policy.max_restarts,
                delay.as_secs_f64()
            )));
            let mut e = self.event(idx, launch_event::RESTART_SCHEDULED);
            e.pid = 0;
            e.backoff_s = delay.as_secs_f64();
            out.push(Action::Publish(e));
            return;
        }
        if wanted {
            out.push(Action::Note(format!(
                "{}: {how}; no restarts left ({} used)",
                p.policy.name, p.restarts
            )));
            out.push(Action::Publish(self.ended(idx, launch_event::GAVE_UP, how)));
        } else {
            out.push(Action::Note(format!("{}: {how}", p.policy.name)));
        }
        self.finish(idx, how, out);
    }

    /// A process ended for good.
    fn finish(&mut self, idx: usize, how: ExitKind, out: &mut Vec<Action>) {
        let p = &mut self.procs[idx];
        p.state = State::Ended;
        p.last_exit = Some(how);
        if !how.success() && p.policy.required && !matches!(self.phase, Phase::Stopping(_)) {
            let name = p.policy.name.clone();
            out.push(Action::Note(format!(
                "{name} is required and failed for good: stopping the set"
            )));
            self.begin_stop(Outcome::RequiredFailed(name));
        }
    }

    fn on_time(&mut self, now: Duration, out: &mut Vec<Action>) {
        for i in 0..self.procs.len() {
            let p = &mut self.procs[i];
            match p.state {
                State::Running {
                    ready_at: Some(t), ..
                } if !p.ready && now >= t => {
                    p.ready = true;
                    let kind = if let ReadyKind::External(d) = p.policy.ready {
                        out.push(Action::Note(format!(
                            "{}: not ready after {:.1} s; going on",
                            p.policy.name,
                            d.as_secs_f64()
                        )));
                        launch_event::NOT_READY
                    } else {
                        launch_event::READY
                    };
                    out.push(Action::Publish(self.event(i, kind)));
                }
                State::Backoff { until } if now >= until => {
                    if matches!(self.phase, Phase::Starting | Phase::Running) {
                        p.state = State::Spawning;
                        out.push(Action::Spawn(i));
                    }
                }
                _ => {}
            }
        }
        if let (Some(d), Phase::Starting | Phase::Running) = (self.duration, &self.phase)
            && now >= d
        {
            out.push(Action::Note(format!(
                "--duration {:.1} s elapsed: stopping",
                d.as_secs_f64()
            )));
            self.begin_stop(Outcome::Duration);
        }
    }

    fn start_next(&mut self, out: &mut Vec<Action>) {
        if let Some(last) = self.next.checked_sub(1) {
            let p = &self.procs[last];
            let settled = p.ready || p.state == State::Ended;
            if !settled {
                return;
            }
        }
        if self.next == self.procs.len() {
            self.phase = Phase::Running;
            return;
        }
        self.procs[self.next].state = State::Spawning;
        out.push(Action::Spawn(self.next));
        self.next += 1;
    }

    fn all_ended(&self) -> bool {
        self.next == self.procs.len() && self.procs.iter().all(|p| p.state == State::Ended)
    }

    fn begin_stop(&mut self, outcome: Outcome) {
        if matches!(self.phase, Phase::Stopping(_) | Phase::Done(_)) {
            return;
        }
        for p in &mut self.procs {
            if matches!(p.state, State::NotStarted | State::Backoff { .. }) {
                p.state = State::Ended;
            }
        }
        self.phase = Phase::Stopping(outcome);
    }

    fn advance_stop(&mut self, now: Duration, out: &mut Vec<Action>) {
        // One process at a time, newest first: a consumer stops before its producers.
        for i in (0..self.procs.len()).rev() {
            let p = &mut self.procs[i];
            match p.state {
                State::Ended | State::NotStarted | State::Backoff { .. } => continue,
                // Its Spawned event is still to come; stop it then.
                State::Spawning => return,
                State::Running { .. } => {
                    p.state = State::StopSent {
                        kill_at: now + p.policy.stop_timeout,
                    };
                    out.push(Action::Signal(i, p.policy.stop_signal));
                    return;
                }
                State::StopSent { kill_at } => {
                    if now >= kill_at {
                        out.push(Action::Note(format!(
                            "{}: still running {:.1} s after {}; SIGKILL",
                            p.policy.name,
                            p.policy.stop_timeout.as_secs_f64(),
                            p.policy.stop_signal.as_str()
                        )));
                        out.push(Action::Kill(i));
                        p.state = State::Killed {
                            give_up_at: now + KILL_GRACE,
                        };
                    }
                    return;
                }
                State::Killed { give_up_at } => {
                    if now >= give_up_at {
                        out.push(Action::Note(format!(
                            "{}: not reaped {:.0} s after SIGKILL; giving up on it",
                            p.policy.name,
                            KILL_GRACE.as_secs_f64()
                        )));
                        p.state = State::Ended;
                        let e = self.ended(i, launch_event::GAVE_UP, ExitKind::Signal(9));
                        out.push(Action::Publish(e));
                        continue;
                    }
                    return;
                }
            }
        }
        if let Phase::Stopping(o) = &self.phase {
            self.phase = Phase::Done(o.clone());
        }
    }
}

/// The delay before restart number `n` (1-based): `base * 2^(n-1)`, at most [`MAX_BACKOFF`].
pub fn backoff(base: Duration, n: u32) -> Duration {
    let factor = 1u32 << n.saturating_sub(1).min(16);
    base.saturating_mul(factor).min(MAX_BACKOFF.max(base))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn policy(name: &str) -> Policy {
        Policy {
            name: name.into(),
            ready: ReadyKind::Started,
            restart: RestartPolicy::Never,
            max_restarts: 3,
            backoff: Duration::from_millis(500),
            stop_signal: Signal::SIGTERM,
            stop_timeout: Duration::from_secs(5),
            required: false,
            ends_set: false,
        }
    }

    fn ms(v: u64) -> Duration {
        Duration::from_millis(v)
    }

    fn spawns(actions: &[Action]) -> Vec<usize> {
        actions
            .iter()
            .filter_map(|a| match a {
                Action::Spawn(i) => Some(*i),
                _ => None,
            })
            .collect()
    }

    /// Starts every process of `sup` (all `Started` readiness), pids 100 + index.
    fn start_all(sup: &mut Supervisor, n: usize) {
        let mut events = vec![];
        for i in 0..n {
            let a = sup.step(ms(0), &events);
            assert_eq!(spawns(&a), vec![i], "one at a time, in order");
            events = vec![Event::Spawned {
                idx: i,
                pid: 100 + i as i32,
            }];
        }
        assert!(spawns(&sup.step(ms(0), &events)).is_empty());
    }

    #[test]
    fn starts_in_order_waiting_for_readiness() {
        let mut b = policy("b");
        b.ready = ReadyKind::External(ms(2000));
        let mut c = policy("c");
        c.ready = ReadyKind::Delay(ms(300));
        let mut sup = Supervisor::new(vec![policy("a"), b, c, policy("d")], None);
        assert_eq!(spawns(&sup.step(ms(0), &[])), [0]);
        let a = sup.step(ms(0), &[Event::Spawned { idx: 0, pid: 1 }]);
        assert_eq!(spawns(&a), [1]);
        let a = sup.step(ms(10), &[Event::Spawned { idx: 1, pid: 2 }]);
        assert!(spawns(&a).is_empty(), "b is not ready yet");
        assert_eq!(sup.awaiting_readiness(), [1]);
        assert_eq!(sup.next_deadline(), Some(ms(2010)));
        let a = sup.step(ms(500), &[Event::Ready { idx: 1 }]);
        assert_eq!(spawns(&a), [2]);
        let a = sup.step(ms(600), &[Event::Spawned { idx: 2, pid: 3 }]);
        assert!(spawns(&a).is_empty(), "c waits its delay");
        assert_eq!(sup.next_deadline(), Some(ms(900)));
        assert_eq!(spawns(&sup.step(ms(900), &[])), [3]);
    }

    #[test]
    fn readiness_timeout_goes_on_with_a_note() {
        let mut a = policy("a");
        a.ready = ReadyKind::External(ms(1000));
        let mut sup = Supervisor::new(vec![a, policy("b")], None);
        sup.step(ms(0), &[]);
        sup.step(ms(0), &[Event::Spawned { idx: 0, pid: 1 }]);
        let out = sup.step(ms(1000), &[]);
        assert_eq!(spawns(&out), [1]);
        assert!(
            out.iter()
                .any(|a| matches!(a, Action::Note(n) if n.contains("not ready")))
        );
    }

    #[test]
    fn crashing_process_restarts_with_growing_backoff_while_others_run() {
        let mut crashy = policy("crashy");
        crashy.restart = RestartPolicy::OnFailure;
        crashy.max_restarts = 2;
        let mut sup = Supervisor::new(vec![policy("steady"), crashy], None);
        start_all(&mut sup, 2);
        let crash = Event::Exited {
            idx: 1,
            how: ExitKind::Signal(6),
        };
        let a = sup.step(ms(1000), std::slice::from_ref(&crash));
        assert!(spawns(&a).is_empty());
        assert!(
            !a.iter()
                .any(|x| matches!(x, Action::Signal(..) | Action::Kill(_)))
        );
        assert_eq!(sup.next_deadline(), Some(ms(1500)));
        assert_eq!(spawns(&sup.step(ms(1500), &[])), [1]);
        sup.step(ms(1500), &[Event::Spawned { idx: 1, pid: 7 }]);
        sup.step(ms(2000), std::slice::from_ref(&crash));
        assert_eq!(sup.next_deadline(), Some(ms(3000)), "backoff doubled");
        assert_eq!(spawns(&sup.step(ms(3000), &[])), [1]);
        sup.step(ms(3000), &[Event::Spawned { idx: 1, pid: 8 }]);
        let a = sup.step(ms(3100), std::slice::from_ref(&crash));
        assert!(spawns(&a).is_empty(), "no restarts left");
        assert_eq!(sup.restarts(1), 2);
        assert_eq!(sup.pid(0), Some(100), "the other process keeps running");
        assert!(sup.outcome().is_none() && !sup.is_stopping());
    }

    #[test]
    fn restart_policies() {
        for (policy_kind, how, restarts) in [
            (RestartPolicy::Never, ExitKind::Code(1), false),
            (RestartPolicy::OnFailure, ExitKind::Code(0), false),
            (RestartPolicy::OnFailure, ExitKind::Code(2), true),
            (RestartPolicy::Always, ExitKind::Code(0), true),
        ] {
            let mut p = policy("p");
            p.restart = policy_kind;
            let mut sup = Supervisor::new(vec![p, policy("other")], None);
            start_all(&mut sup, 2);
            sup.step(ms(0), &[Event::Exited { idx: 0, how }]);
            let again = spawns(&sup.step(ms(600), &[])) == [0];
            assert_eq!(again, restarts, "{policy_kind:?} after {how}");
        }
    }

    #[test]
    fn required_failure_stops_in_reverse_order_and_fails() {
        let mut r = policy("r");
        r.required = true;
        let mut sup = Supervisor::new(vec![policy("a"), r, policy("c")], None);
        start_all(&mut sup, 3);
        let a = sup.step(
            ms(100),
            &[Event::Exited {
                idx: 1,
                how: ExitKind::Code(3),
            }],
        );
        assert!(a.contains(&Action::Signal(2, Signal::SIGTERM)), "{a:?}");
        assert!(
            !a.contains(&Action::Signal(0, Signal::SIGTERM)),
            "one at a time"
        );
        let a = sup.step(
            ms(200),
            &[Event::Exited {
                idx: 2,
                how: ExitKind::Signal(15),
            }],
        );
        assert!(a.contains(&Action::Signal(0, Signal::SIGTERM)));
        sup.step(
            ms(300),
            &[Event::Exited {
                idx: 0,
                how: ExitKind::Signal(15),
            }],
        );
        let o = sup.outcome().unwrap();
        assert_eq!(o, &Outcome::RequiredFailed("r".into()));
        assert_eq!(o.exit_code(), 1);
    }

    #[test]
    fn stop_escalates_to_sigkill_after_the_timeout() {
        let mut sup = Supervisor::new(vec![policy("a")], None);
        start_all(&mut sup, 1);
        let a = sup.step(ms(0), &[Event::StopRequested(Signal::SIGINT)]);
        assert!(a.contains(&Action::Signal(0, Signal::SIGTERM)));
        assert_eq!(sup.next_deadline(), Some(ms(5000)));
        assert!(!sup.step(ms(4999), &[]).contains(&Action::Kill(0)));
        assert!(sup.step(ms(5000), &[]).contains(&Action::Kill(0)));
        sup.step(
            ms(5010),
            &[Event::Exited {
                idx: 0,
                how: ExitKind::Signal(9),
            }],
        );
        assert_eq!(sup.outcome().map(Outcome::exit_code), Some(130));
    }

    #[test]
    fn second_signal_kills_at_once() {
        let mut sup = Supervisor::new(vec![policy("a"), policy("b")], None);
        start_all(&mut sup, 2);
        sup.step(ms(0), &[Event::StopRequested(Signal::SIGINT)]);
        let a = sup.step(ms(10), &[Event::StopRequested(Signal::SIGINT)]);
        assert!(
            a.contains(&Action::Kill(0)) && a.contains(&Action::Kill(1)),
            "{a:?}"
        );
    }

    #[test]
    fn ends_set_and_duration_end_the_set_successfully() {
        let mut remote = policy("remote");
        remote.ends_set = true;
        remote.restart = RestartPolicy::Always;
        let mut sup = Supervisor::new(vec![policy("gait"), remote], None);
        start_all(&mut sup, 2);
        let a = sup.step(
            ms(100),
            &[Event::Exited {
                idx: 1,
                how: ExitKind::Code(0),
            }],
        );
        assert!(spawns(&a).is_empty(), "ends_set wins over restart");
        assert!(a.contains(&Action::Signal(0, Signal::SIGTERM)));
        sup.step(
            ms(200),
            &[Event::Exited {
                idx: 0,
                how: ExitKind::Code(0),
            }],
        );
        assert_eq!(sup.outcome(), Some(&Outcome::EndedBy("remote".into())));

        let mut sup = Supervisor::new(vec![policy("a")], Some(ms(1500)));
        start_all(&mut sup, 1);
        assert_eq!(sup.next_deadline(), Some(ms(1500)));
        assert!(
            sup.step(ms(1500), &[])
                .contains(&Action::Signal(0, Signal::SIGTERM))
        );
        sup.step(
            ms(1600),
            &[Event::Exited {
                idx: 0,
                how: ExitKind::Signal(15),
            }],
        );
        assert_eq!(sup.outcome(), Some(&Outcome::Duration));
        assert_eq!(Outcome::Duration.exit_code(), 0);
    }

    #[test]
    fn all_exited_ends_and_spawn_failure_is_final() {
        let mut sup = Supervisor::new(vec![policy("a"), policy("b")], None);
        sup.step(ms(0), &[]);
        let a = sup.step(
            ms(0),
            &[Event::SpawnFailed {
                idx: 0,
                error: "no such file".into(),
            }],
        );
        assert_eq!(
            spawns(&a),
            [1],
            "an optional process that cannot start is skipped"
        );
        sup.step(ms(0), &[Event::Spawned { idx: 1, pid: 5 }]);
        sup.step(
            ms(10),
            &[Event::Exited {
                idx: 1,
                how: ExitKind::Code(0),
            }],
        );
        assert_eq!(sup.outcome(), Some(&Outcome::AllExited));
    }

    /// The published events of `actions` as (process, kind, pid, code, signal, restarts).
    fn told(actions: &[Action]) -> Vec<(String, u8, i32, i32, i32, u32)> {
        actions
            .iter()
            .filter_map(|a| match a {
                Action::Publish(e) => Some((
                    hexapod_types::read_fixed_text(&e.process),
                    e.kind,
                    e.pid,
                    e.exit_code,
                    e.signal,
                    e.restarts,
                )),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn every_happening_is_published_once() {
        use launch_event::*;
        let mut coder = policy("coder");
        coder.restart = RestartPolicy::OnFailure;
        coder.max_restarts = 1;
        let mut victim = policy("victim");
        victim.ready = ReadyKind::External(ms(1000));
        let mut sup = Supervisor::new(vec![coder, victim, policy("calm")], None);
        let mut all = Vec::new();
        let mut go = |sup: &mut Supervisor, t: u64, e: &[Event]| {
            let a = sup.step(ms(t), e);
            all.extend(told(&a));
            a
        };
        go(&mut sup, 0, &[]);
        go(&mut sup, 0, &[Event::Spawned { idx: 0, pid: 10 }]);
        go(&mut sup, 0, &[Event::Spawned { idx: 1, pid: 11 }]);
        go(&mut sup, 50, &[Event::Ready { idx: 1 }]);
        go(&mut sup, 60, &[Event::Ready { idx: 1 }]); // said once only
        go(&mut sup, 60, &[Event::Spawned { idx: 2, pid: 12 }]);
        let exit3 = |idx| Event::Exited {
            idx,
            how: ExitKind::Code(3),
        };
        let a = go(&mut sup, 100, &[exit3(0)]);
        let scheduled: Vec<f64> = a
            .iter()
            .filter_map(|a| match a {
                Action::Publish(e) if e.kind == RESTART_SCHEDULED => Some(e.backoff_s),
                _ => None,
            })
            .collect();
        assert_eq!(scheduled, [0.5], "the policy's first backoff");
        assert_eq!(spawns(&go(&mut sup, 600, &[])), [0]);
        go(&mut sup, 600, &[Event::Spawned { idx: 0, pid: 20 }]);
        go(&mut sup, 700, &[exit3(0)]);
        let kill = Event::Exited {
            idx: 1,
            how: ExitKind::Signal(9),
        };
        go(&mut sup, 800, &[kill]);
        go(&mut sup, 900, &[Event::StopRequested(Signal::SIGTERM)]);
        go(
            &mut sup,
            950,
            &[Event::Exited {
                idx: 2,
                how: ExitKind::Signal(15),
            }],
        );
        assert!(sup.outcome().is_some());
        let of = |name: &str| -> Vec<(u8, i32, i32, i32, u32)> {
            all.iter()
                .filter(|e| e.0 == name)
                .map(|e| (e.1, e.2, e.3, e.4, e.5))
                .collect()
        };
        assert_eq!(
            of("coder"),
            [
                (STARTED, 10, 0, 0, 0),
                (READY, 10, 0, 0, 0),
                (EXITED, 10, 3, 0, 0),
                (RESTART_SCHEDULED, 0, 0, 0, 1),
                (STARTED, 20, 0, 0, 1),
                (READY, 20, 0, 0, 1),
                (EXITED, 20, 3, 0, 1),
                (GAVE_UP, 20, 3, 0, 1),
            ]
        );
        assert_eq!(
            of("victim"),
            [
                (STARTED, 11, 0, 0, 0),
                (READY, 11, 0, 0, 0),
                (KILLED, 11, 0, 9, 0)
            ]
        );
        assert_eq!(
            of("calm"),
            [
                (STARTED, 12, 0, 0, 0),
                (READY, 12, 0, 0, 0),
                (STOPPED, 12, 0, 15, 0)
            ]
        );
    }

    #[test]
    fn a_readiness_timeout_and_a_failed_start_are_published() {
        let mut slow = policy("slow");
        slow.ready = ReadyKind::External(ms(1000));
        let mut sup = Supervisor::new(vec![slow, policy("missing")], None);
        sup.step(ms(0), &[]);
        sup.step(ms(0), &[Event::Spawned { idx: 0, pid: 5 }]);
        let a = sup.step(ms(1000), &[]);
        assert_eq!(
            told(&a),
            [("slow".into(), launch_event::NOT_READY, 5, 0, 0, 0)]
        );
        let a = sup.step(
            ms(1000),
            &[Event::SpawnFailed {
                idx: 1,
                error: "no such file".into(),
            }],
        );
        assert_eq!(
            told(&a),
            [("missing".into(), launch_event::GAVE_UP, 0, 127, 0, 0)]
        );
    }

    #[test]
    fn backoff_doubles_and_is_capped() {
        let b = ms(500);
        assert_eq!(backoff(b, 1), ms(500));
        assert_eq!(backoff(b, 3), ms(2000));
        assert_eq!(backoff(b, 30), MAX_BACKOFF);
        assert_eq!(backoff(Duration::ZERO, 5), Duration::ZERO);
    }
}
