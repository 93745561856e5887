//! The `script` subcommand's event core: a scenario played against ticks that carry their time.
//!
//! It exists so that the playback's timing rules are unit tested here, not only by a real-time
//! process test. The binary turns its 10 ms WaitSet interval into [`ScriptEvent::Tick`] and a
//! signal into [`ScriptEvent::Shutdown`], and publishes what comes back.
//!
//! Rules:
//! - the scenario's clock starts at the first tick (whatever the process did before it);
//! - the [`Player`] decides the commands (on change and every [`REPEAT_S`]; with the 10 ms tick
//!   that is a gap of 50 ms at most) and the simulator events (each once, when its time passes);
//! - after the scenario's end the final stop keeps going for a grace period (so readers get the
//!   last samples before this publisher goes away), then playback is finished; a grace that is not
//!   a finite number is 1 s, and it is held to 0..60 s;
//! - interrupted (SIGINT, SIGTERM): one stop ([`MotionCommand::stop`]), not the last segment's
//!   command, is the last word.

use hexapod_types::{GaitMode, MotionCommand, SimControl};

use crate::scenario::{Player, Scenario};

/// The player's resolution: the binary ticks this often, nanoseconds.
pub const TICK_NS: u64 = 10_000_000;
/// Unchanged commands are repeated after this long (with the tick, gaps of 50 ms at most).
pub const REPEAT_S: f64 = 0.045;
/// Progress lines come this often, seconds of scenario time.
pub const PROGRESS_S: f64 = 10.0;

/// Something that happened, with its time (ns, monotonic).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScriptEvent {
    /// The binary's tick.
    Tick {
        /// Now.
        now_ns: u64,
    },
    /// SIGINT or SIGTERM.
    Shutdown {
        /// Now.
        now_ns: u64,
    },
}

/// What the binary does, in order.
#[derive(Debug, Clone, PartialEq)]
pub enum ScriptAction {
    /// Publish on `hexapod/motion/command` with this origin stamp.
    PublishCommand {
        /// The command (header left for the publisher).
        command: MotionCommand,
        /// The tick's time.
        origin_ns: u64,
    },
    /// Publish on `hexapod/sim/control` with this origin stamp.
    PublishSim {
        /// The simulator event.
        event: SimControl,
        /// The tick's time.
        origin_ns: u64,
    },
    /// A progress line for the operator (none with `quiet`).
    Notice(String),
    /// Played to the end and through the grace period, after `played_s` seconds: exit 0.
    Finished {
        /// Seconds from the first tick to this one.
        played_s: f64,
    },
    /// Interrupted; the stop has been sent: exit 0.
    Interrupted,
}

/// The `script` subcommand's state.
#[derive(Debug, Clone)]
pub struct ScriptCore {
    player: Player,
    grace_s: f64,
    quiet: bool,
    start_ns: Option<u64>,
    last_progress_s: f64,
    done: bool,
}

impl ScriptCore {
    /// Plays `scenario`, keeping the final stop going for `grace_s` after its end; `quiet` leaves
    /// out the progress lines.
    pub fn new(scenario: Scenario, grace_s: f64, quiet: bool) -> Self {
        Self {
            player: Player::new(scenario, REPEAT_S),
            grace_s: Self::grace(grace_s),
            quiet,
            start_ns: None,
            last_progress_s: 0.0,
            done: false,
        }
    }

    /// The grace period used for a requested one: non-finite is 1 s, held to 0..60 s.
    pub fn grace(requested_s: f64) -> f64 {
        if requested_s.is_finite() {
            requested_s.clamp(0.0, 60.0)
        } else {
            1.0
        }
    }

    /// The grace period in use, seconds.
    pub fn grace_s(&self) -> f64 {
        self.grace_s
    }

    /// The scenario being played.
    pub fn scenario(&self) -> &Scenario {
        self.player.scenario()
    }

    /// Handles one event; after [`ScriptAction::Finished`] or [`ScriptAction::Interrupted`] every
    /// event gives nothing.
    pub fn on_event(&mut self, event: ScriptEvent) -> Vec<ScriptAction> {
        let mut out = Vec::new();
        if self.done {
            return out;
        }
        let now_ns = match event {
            ScriptEvent::Shutdown { now_ns } => {
                self.done = true;
                out.push(ScriptAction::PublishCommand {
                    command: MotionCommand::stop(),
                    origin_ns: now_ns,
                });
                out.push(ScriptAction::Interrupted);
                return out;
            }
            ScriptEvent::Tick { now_ns } => now_ns,
        };
        let start = *self.start_ns.get_or_insert(now_ns);
        let t = now_ns.saturating_sub(start) as f64 / 1e9;
        let duration = self.player.scenario().duration_s();
        let step = self.player.tick(t);
        for event in step.events {
            if !self.quiet {
                out.push(ScriptAction::Notice(format!(
                    "{t:6.2} s  sim event: {}",
                    crate::scenario::describe_sim_control(&event)
                )));
            }
            out.push(ScriptAction::PublishSim {
                event,
                origin_ns: now_ns,
            });
        }
        if let Some(command) = step.command {
            out.push(ScriptAction::PublishCommand {
                command,
                origin_ns: now_ns,
            });
        }
        if let Some(i) = step.entered_segment
            && !self.quiet
        {
            let segments = &self.player.scenario().segments;
            let s = &segments[i];
            out.push(ScriptAction::Notice(format!(
                "{t:6.2}/{duration:.1} s  segment {}/{}: {}  v [{:+.3}, {:+.3}] m/s, yaw {:+.2} rad/s, height {:+.3} m/s, mode {}",
                i + 1,
                segments.len(),
                if s.label.is_empty() { "(no label)" } else { &s.label },
                s.velocity_m_s[0],
                s.velocity_m_s[1],
                s.yaw_rate_rad_s,
                s.height_rate_m_s,
                GaitMode::wire_name(s.mode.wire())
            )));
        }
        if !self.quiet && t - self.last_progress_s >= PROGRESS_S && !step.finished {
            self.last_progress_s = t;
            out.push(ScriptAction::Notice(format!(
                "{t:6.1}/{duration:.1} s  ({:.0} %)",
                100.0 * t / duration
            )));
        }
        if step.finished && t >= duration + self.grace_s {
            self.done = true;
            out.push(ScriptAction::Finished { played_s: t });
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hexapod_types::{motion_flags, sim_command};

    const MS: u64 = 1_000_000;

    fn scenario() -> Scenario {
        Scenario::from_toml_str(
            r#"
            name = "t"
            [[segment]]
            label = "walk"
            duration_s = 1.0
            velocity_m_s = [0.05, 0.0]
            mode = "combined"
            [[segment]]
            duration_s = 0.5
            yaw_rate_rad_s = 0.2
            [[event]]
            at_s = 0.5
            kind = "floor-step"
            roll_deg = 5.0
            "#,
        )
        .expect("test scenario")
    }

    fn commands(out: &[ScriptAction]) -> Vec<MotionCommand> {
        out.iter()
            .filter_map(|a| match a {
                ScriptAction::PublishCommand { command, .. } => Some(*command),
                _ => None,
            })
            .collect()
    }

    /// Ticks every 10 ms from `t0_ns` until the core finishes; the actions with their tick times.
    fn play(core: &mut ScriptCore, t0_ns: u64) -> Vec<(u64, ScriptAction)> {
        let mut all = Vec::new();
        for k in 0..100_000u64 {
            let now = t0_ns + k * TICK_NS;
            let out = core.on_event(ScriptEvent::Tick { now_ns: now });
            let finished = out
                .iter()
                .any(|a| matches!(a, ScriptAction::Finished { .. }));
            all.extend(out.into_iter().map(|a| (now, a)));
            if finished {
                return all;
            }
        }
        panic!("never finished");
    }

    #[test]
    fn the_clock_starts_at_the_first_tick_and_ends_after_the_grace() {
        let mut core = ScriptCore::new(scenario(), 0.3, true);
        let t0 = 7_000 * MS; // the process ran for 7 s before its first tick
        let all = play(&mut core, t0);
        let (end_ns, last) = all.last().expect("actions").clone();
        // 1.5 s of scenario plus 0.3 s of grace, on the 10 ms grid.
        assert_eq!(end_ns - t0, 1_800 * MS);
        assert_eq!(last, ScriptAction::Finished { played_s: 1.8 });
        assert!(
            core.on_event(ScriptEvent::Tick {
                now_ns: end_ns + TICK_NS
            })
            .is_empty()
        );
        // The first command goes out on the first tick, stamped with it.
        assert!(matches!(
            all[0],
            (t, ScriptAction::PublishCommand { origin_ns, .. }) if t == t0 && origin_ns == t0
        ));
    }

    #[test]
    fn commands_change_on_time_and_repeat_at_least_every_50_ms() {
        let mut core = ScriptCore::new(scenario(), 0.5, true);
        let all = play(&mut core, 0);
        let sent: Vec<(u64, MotionCommand)> = all
            .iter()
            .filter_map(|(t, a)| match a {
                ScriptAction::PublishCommand { command, .. } => Some((*t, *command)),
                _ => None,
            })
            .collect();
        for w in sent.windows(2) {
            assert!(w[1].0 - w[0].0 <= 50 * MS, "gap at {} ms", w[0].0 / MS);
        }
        let first_turn = sent.iter().find(|(_, c)| c.yaw_rate_rad_s > 0.0);
        assert_eq!(first_turn.map(|(t, _)| *t), Some(1_000 * MS));
        let first_stop = sent.iter().find(|(_, c)| c.is_stop());
        assert_eq!(first_stop.map(|(t, _)| *t), Some(1_500 * MS));
        // The grace period is all stops, still at >= 20 Hz.
        let after: Vec<_> = sent.iter().filter(|(t, _)| *t >= 1_500 * MS).collect();
        assert!(after.iter().all(|(_, c)| c.flags & motion_flags::STOP != 0));
        assert!(after.len() >= 10, "{}", after.len());
    }

    #[test]
    fn each_sim_event_is_published_once_at_its_time() {
        let mut core = ScriptCore::new(scenario(), 0.0, true);
        let all = play(&mut core, 0);
        let sims: Vec<_> = all
            .iter()
            .filter_map(|(t, a)| match a {
                ScriptAction::PublishSim { event, .. } => Some((*t, *event)),
                _ => None,
            })
            .collect();
        assert_eq!(sims.len(), 1);
        assert_eq!(sims[0].0, 500 * MS);
        assert_eq!(sims[0].1.command, sim_command::FLOOR_STEP);
    }

    #[test]
    fn interrupted_playback_ends_with_one_plain_stop() {
        let mut core = ScriptCore::new(scenario(), 1.0, true);
        core.on_event(ScriptEvent::Tick { now_ns: 0 });
        core.on_event(ScriptEvent::Tick { now_ns: 300 * MS });
        let out = core.on_event(ScriptEvent::Shutdown { now_ns: 310 * MS });
        assert_eq!(commands(&out), vec![MotionCommand::stop()]);
        assert_eq!(out.last(), Some(&ScriptAction::Interrupted));
        assert!(
            core.on_event(ScriptEvent::Tick { now_ns: 320 * MS })
                .is_empty()
        );
    }

    #[test]
    fn the_grace_is_held_to_0_to_60_s_and_defaults_to_1_s() {
        assert_eq!(ScriptCore::grace(0.25), 0.25);
        assert_eq!(ScriptCore::grace(-3.0), 0.0);
        assert_eq!(ScriptCore::grace(1e9), 60.0);
        assert_eq!(ScriptCore::grace(f64::NAN), 1.0);
        assert_eq!(ScriptCore::grace(f64::INFINITY), 1.0);
    }

    #[test]
    fn progress_lines_come_with_segments_and_events_unless_quiet() {
        let mut loud = ScriptCore::new(scenario(), 0.0, false);
        let notices: Vec<String> = play(&mut loud, 0)
            .into_iter()
            .filter_map(|(_, a)| match a {
                ScriptAction::Notice(n) => Some(n),
                _ => None,
            })
            .collect();
        assert_eq!(notices.len(), 3, "{notices:?}");
        assert!(notices[0].contains("segment 1/2: walk") && notices[0].contains("combined"));
        assert!(notices[1].contains("floor-step") && notices[1].contains("5.0"));
        assert!(notices[2].contains("segment 2/2: (no label)"));
        let mut quiet = ScriptCore::new(scenario(), 0.0, true);
        assert!(
            play(&mut quiet, 0)
                .iter()
                .all(|(_, a)| !matches!(a, ScriptAction::Notice(_)))
        );
    }
}
