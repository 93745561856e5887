//! The run's story for the summary's "restarts" part: what the launcher said happened to its
//! processes (its [`LaunchEvent`]s on `hexapod/launch/events`) and what that did to the
//! simulated world (its [`BodyTruth`]s).
//!
//! - Each process that ended by itself other than as planned (a code other than 0, a signal,
//!   or any end its policy restarts) at run time t; its restart and how long after the end it
//!   was started again, or that the launcher gave up on it, or that it was not restarted.
//! - The simulated world was reset where the sim time goes back between two truths or the body
//!   moves more than [`RESET_JUMP_M`] in one sample; it resumed where the truth publisher started
//!   again (its sequence numbers begin anew) after a process's restart and the sim time and the
//!   position carried on.
//!
//! A restarted recorder gets the launcher's recent events from the service's history, some of
//! which its predecessor had recorded: each sequence number counts once. Memory is bounded by
//! the number of processes and [`MAX_LINES`], not by the recording's length.

use std::collections::BTreeMap;
use std::fmt;

use hexapod_types::{BodyTruth, LaunchEvent, launch_event, read_fixed_text};

/// A body that moves more than this between two truths was put somewhere, not walked there.
pub const RESET_JUMP_M: f64 = 0.05;
/// Process ends and world changes listed; more are counted in one line.
pub const MAX_LINES: usize = 256;

/// How a process ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ending {
    /// It exited with this code.
    Code(i32),
    /// This signal killed it.
    Signal(i32),
}

impl Ending {
    fn of(e: &LaunchEvent) -> Ending {
        if e.signal != 0 {
            Ending::Signal(e.signal)
        } else {
            Ending::Code(e.exit_code)
        }
    }
}

/// Linux's names of the signals a process is commonly ended by.
const SIGNAL_NAMES: [(i32, &str); 12] = [
    (1, "SIGHUP"),
    (2, "SIGINT"),
    (3, "SIGQUIT"),
    (4, "SIGILL"),
    (6, "SIGABRT"),
    (7, "SIGBUS"),
    (8, "SIGFPE"),
    (9, "SIGKILL"),
    (11, "SIGSEGV"),
    (13, "SIGPIPE"),
    (14, "SIGALRM"),
    (15, "SIGTERM"),
];

impl fmt::Display for Ending {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Ending::Code(c) => write!(f, "exit code {c}"),
            Ending::Signal(s) => match SIGNAL_NAMES.iter().find(|(n, _)| n == s) {
                Some((_, name)) => write!(f, "killed by {name}"),
                None => write!(f, "killed by signal {s}"),
            },
        }
    }
}

/// A restart the launcher scheduled after an end.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Restart {
    /// Its number (1 = the first restart of the process).
    pub number: u32,
    /// The restarts the process's policy allows.
    pub of: u32,
    /// Seconds from the end to the new start; `None` when the set ended before it.
    pub after_s: Option<f64>,
}

/// One end of a process that was not the plan.
#[derive(Debug, Clone, PartialEq)]
pub struct ProcessEnd {
    /// The process's name in the launch file.
    pub process: String,
    /// When it ended, seconds from the start of the recording.
    pub at_s: f64,
    /// How it ended.
    pub how: Ending,
    /// The restart that followed, if one was scheduled.
    pub restart: Option<Restart>,
    /// The launcher gave up on it (no restarts left, or it could not be started).
    pub gave_up: bool,
    /// It never ran: the launcher could not start it.
    pub not_started: bool,
}

/// What happened to the simulated world.
#[derive(Debug, Clone, PartialEq)]
pub enum World {
    /// The sim time went back or the body jumped; the process restarted just before, if one did.
    Reset {
        /// The process whose restart came right before, if any.
        after_restart_of: Option<String>,
    },
    /// The truth publisher came back after this process's restart, sim time and pose carried on.
    Resumed {
        /// The restarted process.
        process: String,
    },
}

/// A change of the simulated world at a time.
#[derive(Debug, Clone, PartialEq)]
pub struct WorldChange {
    /// When, seconds from the start of the recording (the first truth after it).
    pub at_s: f64,
    /// What.
    pub what: World,
}

/// The story of a run, for the summary.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Story {
    /// Launcher events read (each sequence number once).
    pub launch_events: u64,
    /// Process ends that were not the plan, in time order.
    pub ends: Vec<ProcessEnd>,
    /// Resets and resumptions of the simulated world, in time order.
    pub world: Vec<WorldChange>,
    /// Processes whose readiness did not come within their timeout: (seconds, name).
    pub not_ready: Vec<(f64, String)>,
    /// Lines left out past [`MAX_LINES`].
    pub left_out: u64,
}

#[derive(Debug, Clone)]
struct EndAcc {
    ns: u64,
    process: String,
    how: Ending,
    restart: Option<(u32, u32, Option<u64>)>,
    gave_up: bool,
    not_started: bool,
}

#[derive(Debug, Clone, Copy)]
struct TruthAcc {
    ns: u64,
    position_m: [f64; 3],
    sim_time_s: f64,
    seq: u64,
    floor_rpy_rad: [f64; 3],
}

/// Gathers the [`Story`] message by message.
#[derive(Debug, Clone, Default)]
pub struct StoryAcc {
    last_seq: u64,
    events: u64,
    ends: Vec<EndAcc>,
    /// Per process, its latest end still waiting for a restart or a give-up.
    open: BTreeMap<String, usize>,
    /// Per process, the end whose scheduled restart has not started yet.
    restarting: BTreeMap<String, usize>,
    /// The latest start of a restarted process: when, which.
    last_restart: Option<(u64, String)>,
    truth: Option<TruthAcc>,
    world: Vec<(u64, World)>,
    not_ready: Vec<(u64, String)>,
    left_out: u64,
}

impl StoryAcc {
    /// Takes one launcher event logged at `ns`.
    pub fn launch(&mut self, ns: u64, e: &LaunchEvent) {
        let seq = e.header.seq;
        // Recorded twice: the history a restarted recorder got holds events its predecessor had.
        if seq != 0 && seq <= self.last_seq {
            return;
        }
        self.last_seq = seq;
        self.events += 1;
        let name = read_fixed_text(&e.process);
        match e.kind {
            launch_event::EXITED | launch_event::KILLED => {
                self.restarting.remove(&name);
                if let Some(i) = self.push_end(ns, &name, Ending::of(e), false) {
                    self.open.insert(name, i);
                }
            }
            launch_event::RESTART_SCHEDULED => {
                if let Some(i) = self.open.remove(&name) {
                    self.ends[i].restart = Some((e.restarts, e.max_restarts, None));
                    self.restarting.insert(name, i);
                }
            }
            launch_event::STARTED if e.restarts > 0 => {
                if let Some(i) = self.restarting.remove(&name)
                    && let Some((_, _, started)) = &mut self.ends[i].restart
                {
                    *started = Some(ns);
                }
                self.last_restart = Some((ns, name));
            }
            launch_event::GAVE_UP => match self.open.remove(&name) {
                Some(i) => self.ends[i].gave_up = true,
                None => {
                    if let Some(i) = self.push_end(ns, &name, Ending::of(e), e.pid == 0) {
                        self.ends[i].gave_up = true;
                    }
                }
            },
            launch_event::NOT_READY => {
                if self.not_ready.len() < MAX_LINES {
                    self.not_ready.push((ns, name));
                } else {
                    self.left_out += 1;
                }
            }
            _ => {}
        }
    }

    fn push_end(&mut self, ns: u64, name: &str, how: Ending, not_started: bool) -> Option<usize> {
        if self.ends.len() >= MAX_LINES {
            self.left_out += 1;
            return None;
        }
        self.ends.push(EndAcc {
            ns,
            process: name.to_string(),
            how,
            restart: None,
            gave_up: false,
            not_started,
        });
        Some(self.ends.len() - 1)
    }

    /// Takes one ground truth logged at `ns`; returns whether the body moved there from the
    /// previous truth (false after a reset, so the walked path does not count the jump).
    pub fn truth(&mut self, ns: u64, t: &BodyTruth) -> bool {
        let now = TruthAcc {
            ns,
            position_m: t.position_m,
            sim_time_s: t.sim_time_s,
            seq: t.header.seq,
            floor_rpy_rad: t.floor_rpy_rad,
        };
        let Some(prev) = self.truth.replace(now) else {
            return true;
        };
        let d = [0, 1, 2].map(|i| now.position_m[i] - prev.position_m[i]);
        // A floor step turns the floor about the world's origin and carries the standing body
        // with it (0.09 m for a 10 degree step half a metre out): moved, not put there.
        let floor_moved = now.floor_rpy_rad != prev.floor_rpy_rad;
        let jump = if floor_moved {
            0.0
        } else {
            (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
        };
        let back = now.sim_time_s < prev.sim_time_s;
        // A new publisher numbers from 1 again: the truth's process was started anew, and the
        // restart the launcher told of between the two truths was its.
        let restarted = self
            .last_restart
            .as_ref()
            .filter(|(at, _)| now.seq <= prev.seq && *at > prev.ns && *at <= ns)
            .map(|(_, name)| name.clone());
        let change = if back || jump > RESET_JUMP_M {
            Some(World::Reset {
                after_restart_of: restarted,
            })
        } else {
            restarted.map(|process| World::Resumed { process })
        };
        if let Some(what) = change {
            if self.world.len() < MAX_LINES {
                self.world.push((ns, what));
            } else {
                self.left_out += 1;
            }
        }
        !(back || jump > RESET_JUMP_M)
    }

    /// The story, times in seconds from the recording's start (`secs`).
    pub fn finish(self, secs: &dyn Fn(u64) -> f64) -> Story {
        let mut ends: Vec<ProcessEnd> = self
            .ends
            .into_iter()
            // An exit 0 that no restart follows is a process finishing as planned.
            .filter(|e| e.how != Ending::Code(0) || e.restart.is_some() || e.gave_up)
            .map(|e| ProcessEnd {
                at_s: secs(e.ns),
                restart: e.restart.map(|(number, of, started)| Restart {
                    number,
                    of,
                    after_s: started.map(|s| s.saturating_sub(e.ns) as f64 / 1e9),
                }),
                process: e.process,
                how: e.how,
                gave_up: e.gave_up,
                not_started: e.not_started,
            })
            .collect();
        ends.sort_by(|a, b| a.at_s.total_cmp(&b.at_s));
        let mut world: Vec<WorldChange> = self
            .world
            .into_iter()
            .map(|(ns, what)| WorldChange {
                at_s: secs(ns),
                what,
            })
            .collect();
        world.sort_by(|a, b| a.at_s.total_cmp(&b.at_s));
        Story {
            launch_events: self.events,
            ends,
            world,
            not_ready: self
                .not_ready
                .into_iter()
                .map(|(ns, n)| (secs(ns), n))
                .collect(),
            left_out: self.left_out,
        }
    }
}

impl fmt::Display for ProcessEnd {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.not_started {
            return write!(f, "{}: could not be started; gave up", self.process);
        }
        write!(f, "{}: {}; ", self.process, self.how)?;
        match (&self.restart, self.gave_up) {
            (Some(r), _) => match r.after_s {
                Some(s) => write!(
                    f,
                    "restarted {s:.2} s later (restart {} of {})",
                    r.number, r.of
                ),
                None => write!(
                    f,
                    "restart {} of {} scheduled, the set ended first",
                    r.number, r.of
                ),
            },
            (None, true) => write!(f, "no restarts left: gave up"),
            (None, false) => write!(f, "not restarted"),
        }
    }
}

impl fmt::Display for WorldChange {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.what {
            World::Reset { after_restart_of } => {
                write!(f, "the simulated world was reset at {:.1} s", self.at_s)?;
                match after_restart_of {
                    Some(p) => write!(f, " (after {p}'s restart)"),
                    None => Ok(()),
                }
            }
            World::Resumed { process } => write!(
                f,
                "the simulated world resumed after the plant's restart ({process})"
            ),
        }
    }
}

impl Story {
    /// The lines of the summary's "restarts" part, in time order: `(seconds, text)`.
    pub fn lines(&self) -> Vec<(f64, String)> {
        let mut lines: Vec<(f64, String)> = self
            .ends
            .iter()
            .map(|e| (e.at_s, e.to_string()))
            .chain(self.world.iter().map(|w| (w.at_s, w.to_string())))
            .collect();
        lines.sort_by(|a, b| a.0.total_cmp(&b.0));
        lines
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hexapod_types::write_fixed_text;

    fn ev(seq: u64, kind: u8, name: &str) -> LaunchEvent {
        let mut e = LaunchEvent {
            kind,
            ..LaunchEvent::default()
        };
        e.header.seq = seq;
        write_fixed_text(&mut e.process, name);
        e
    }

    const S: u64 = 1_000_000_000;

    #[test]
    fn an_exit_its_restart_and_a_give_up() {
        let mut a = StoryAcc::default();
        let mut exit = ev(1, launch_event::EXITED, "gait");
        exit.exit_code = 3;
        a.launch(2 * S, &exit);
        let mut sched = ev(2, launch_event::RESTART_SCHEDULED, "gait");
        (sched.restarts, sched.max_restarts) = (1, 1);
        a.launch(2 * S, &sched);
        let mut start = ev(3, launch_event::STARTED, "gait");
        start.restarts = 1;
        a.launch(2 * S + S / 4, &start);
        // The same events again, as a restarted recorder gets them: counted once.
        a.launch(2 * S, &exit);
        let mut exit2 = ev(4, launch_event::EXITED, "gait");
        exit2.exit_code = 3;
        a.launch(5 * S, &exit2);
        a.launch(5 * S, &ev(5, launch_event::GAVE_UP, "gait"));
        // A planned end: not a story.
        a.launch(6 * S, &ev(6, launch_event::EXITED, "remote"));
        let s = a.finish(&|ns| ns as f64 / 1e9);
        assert_eq!(s.launch_events, 6);
        let lines: Vec<String> = s.lines().into_iter().map(|l| l.1).collect();
        assert_eq!(
            lines,
            [
                "gait: exit code 3; restarted 0.25 s later (restart 1 of 1)",
                "gait: exit code 3; no restarts left: gave up",
            ]
        );
    }

    /// A floor step carries the body 9 cm with the floor (half a metre out, 10 degrees): no
    /// reset, and it counts as motion; the same jump on a still floor, or the sim time going
    /// back, is a reset.
    #[test]
    fn a_floor_step_moves_the_body_but_resets_nothing() {
        let truth = |seq: u64, sim: f64, z: f64, roll_deg: f64| BodyTruth {
            header: hexapod_types::Header {
                seq,
                ..hexapod_types::Header::default()
            },
            sim_time_s: sim,
            position_m: [0.5, 0.0, z],
            floor_rpy_rad: [roll_deg.to_radians(), 0.0, 0.0],
            ..BodyTruth::default()
        };
        let mut a = StoryAcc::default();
        assert!(a.truth(S, &truth(1, 1.0, 0.09, 0.0)));
        assert!(a.truth(S + S / 100, &truth(2, 1.01, 0.18, 10.0)), "carried");
        assert!(a.truth(S + S / 50, &truth(3, 1.02, 0.181, 10.0)));
        assert!(!a.truth(2 * S, &truth(4, 1.03, 0.27, 10.0)), "put there");
        assert!(
            !a.truth(3 * S, &truth(5, 0.01, 0.27, 10.0)),
            "time went back"
        );
        let s = a.finish(&|ns| ns as f64 / 1e9);
        let lines: Vec<String> = s.lines().into_iter().map(|l| l.1).collect();
        assert_eq!(lines.len(), 2, "{lines:?}");
        assert!(
            lines.iter().all(|l| l.contains("was reset at")),
            "{lines:?}"
        );
    }

    #[test]
    fn signals_are_named() {
        assert_eq!(Ending::Signal(9).to_string(), "killed by SIGKILL");
        assert_eq!(Ending::Signal(6).to_string(), "killed by SIGABRT");
        assert_eq!(Ending::Signal(40).to_string(), "killed by signal 40");
        assert_eq!(Ending::Code(2).to_string(), "exit code 2");
    }
}
