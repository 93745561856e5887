//! The `serial` subcommand's event core: Commander bytes from the XBee's port in, RemoteFrame and
//! MotionCommand to publish and port actions out. No clock, no I/O: every event carries its time.
//!
//! It exists so that the rules that keep the robot safe when the remote misbehaves are unit tested
//! here, not only through a pty in a process test. The binary opens and reads the port, turns
//! WaitSet wake-ups into [`SerialEvent`]s and carries out the [`SerialAction`]s.
//!
//! Rules:
//! - republish: a RemoteFrame goes out on every valid frame, on a change of link status and at
//!   least every [`REPEAT_NS`]; a MotionCommand on change and at least every [`REPEAT_NS`]
//!   ([`CommandGate`]). With a tick at most every [`TICK_NS`], the gap is at most 100 ms (>= 10 Hz,
//!   the gait's stale-command rule needs a stream, not only changes);
//! - link loss: no valid frame for more than the mapping's `link_timeout_ms` gives link LOST and
//!   the stop (from [`CommanderLink`]); a vanished port gives them at once;
//! - one false frame (past the 8-bit checksum) changes no mode, sit or height and makes no stick
//!   jump: [`CommanderLink`] filters every frame ([`crate::frame_filter`]) before mapping it;
//! - the port: a read error closes it and asks for it again at once (a replugged USB XBee comes
//!   straight back); a failed open is retried after a back-off of 250 ms doubling up to 2 s, with
//!   the stop and LOST published meanwhile and each distinct open error reported once. The very
//!   first open failing is a configuration error (a wrong `--port`): the core gives up;
//! - shutdown: one last stop that keeps the selected mode ([`MotionCommand::to_stop`]).

use hexapod_types::{GaitMode, MotionCommand, RemoteFrame, link};

use crate::gate::CommandGate;
use crate::mapping::{CommanderLink, MappingConfig};

// Unchanged frames are repeated on the same REPEAT_NS as the commands.
use hexapod_teleop::reopen::{Failed, Reopen};
pub use hexapod_teleop::reopen::{REOPEN_FIRST_NS, REOPEN_MAX_NS, REPEAT_NS, TICK_NS};

/// Something that happened, with its time (ns, monotonic).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SerialEvent<'a> {
    /// The port was opened.
    Opened {
        /// When.
        now_ns: u64,
    },
    /// Opening the port failed, for the reason given (one line).
    OpenFailed {
        /// What the open said.
        error: &'a str,
        /// When.
        now_ns: u64,
    },
    /// Bytes read from the port.
    Chunk {
        /// The bytes, any length (none is fine).
        bytes: &'a [u8],
        /// When they were read.
        now_ns: u64,
    },
    /// Time passed without bytes (the binary's tick or deadline).
    Tick {
        /// Now.
        now_ns: u64,
    },
    /// Reading the port failed: it is gone.
    PortError {
        /// What the read said.
        error: &'a str,
        /// When.
        now_ns: u64,
    },
    /// SIGINT or SIGTERM: end.
    Shutdown {
        /// When.
        now_ns: u64,
    },
}

/// What the binary does, in order.
#[derive(Debug, Clone, PartialEq)]
pub enum SerialAction {
    /// Publish on `hexapod/remote/frame` with this origin stamp.
    PublishFrame {
        /// The frame (header left for the publisher).
        frame: RemoteFrame,
        /// The origin to stamp: the latest valid frame's arrival, or now without a link.
        origin_ns: u64,
    },
    /// Publish on `hexapod/motion/command` with this origin stamp.
    PublishCommand {
        /// The command (header left for the publisher).
        command: MotionCommand,
        /// As for frames.
        origin_ns: u64,
    },
    /// Close the port (stop waiting on it).
    ClosePort,
    /// Try to open the port now and report [`SerialEvent::Opened`] or [`SerialEvent::OpenFailed`].
    OpenPort,
    /// A line for the operator (stderr).
    Notice(String),
    /// A fault for the diagnostics (and stderr).
    Fault(String),
    /// The first open failed: a configuration error. End with that error.
    GiveUp,
    /// Shutdown is complete: end cleanly.
    Exit,
}

/// The `serial` subcommand's state.
#[derive(Debug, Clone)]
pub struct SerialCore {
    port_name: String,
    link: CommanderLink,
    gate: CommandGate,
    last_frame_pub_ns: Option<u64>,
    last_link: u8,
    port: Reopen,
    done: bool,
}

impl SerialCore {
    /// The core for the port called `port_name` (for messages) with `config`. The first action
    /// is [`SerialAction::OpenPort`], returned by [`SerialCore::start`].
    pub fn new(port_name: &str, config: MappingConfig) -> Self {
        Self {
            port_name: port_name.to_string(),
            link: CommanderLink::new(config),
            gate: CommandGate::new(REPEAT_NS),
            last_frame_pub_ns: None,
            last_link: link::WAITING,
            port: Reopen::new(),
            done: false,
        }
    }

    /// The first actions: open the port.
    pub fn start(&mut self) -> Vec<SerialAction> {
        self.port.start();
        vec![SerialAction::OpenPort]
    }

    /// The link status now (see `hexapod_types::link`).
    pub fn link(&self) -> u8 {
        self.link.link()
    }

    /// True while the port is open (the binary waits on it then, on a plain tick otherwise).
    pub fn port_open(&self) -> bool {
        self.port.is_open()
    }

    /// When the next reopen is due, while the port is closed after a failed open.
    pub fn reopen_at_ns(&self) -> Option<u64> {
        self.port.reopen_at_ns()
    }

    /// Handles one event; returns what to do, in order. After [`SerialAction::Exit`] or
    /// [`SerialAction::GiveUp`] every event gives nothing.
    pub fn on_event(&mut self, event: SerialEvent<'_>) -> Vec<SerialAction> {
        let mut out = Vec::new();
        if self.done {
            return out;
        }
        match event {
            SerialEvent::Opened { now_ns } => {
                self.port.opened();
                out.push(SerialAction::Notice(format!(
                    "{} open, waiting for Commander frames",
                    self.port_name
                )));
                self.publish(&mut out, 0, now_ns);
            }
            SerialEvent::OpenFailed { error, now_ns } => {
                // a port that never opened is a wrong `--port`: no retrying that
                match self.port.failed(error, false, now_ns) {
                    Failed::GiveUp => {
                        self.done = true;
                        out.push(SerialAction::GiveUp);
                        return out;
                    }
                    Failed::Retry { fault } => out.extend(fault.map(SerialAction::Fault)),
                }
                self.publish(&mut out, 0, now_ns);
            }
            SerialEvent::Chunk { bytes, now_ns } => {
                let frames = self.link.feed(bytes, now_ns);
                self.publish(&mut out, frames, now_ns);
            }
            SerialEvent::Tick { now_ns } => {
                self.publish(&mut out, 0, now_ns);
                if self.port.due(now_ns) {
                    out.push(SerialAction::OpenPort);
                }
            }
            SerialEvent::PortError { error, now_ns } => {
                out.push(SerialAction::Fault(format!(
                    "serial port lost: {error}; commanding stop"
                )));
                self.link.port_lost();
                self.publish(&mut out, 0, now_ns);
                out.push(SerialAction::ClosePort);
                self.port.lost();
                out.push(SerialAction::OpenPort);
            }
            SerialEvent::Shutdown { now_ns } => {
                let command = self.link.poll(now_ns).command.to_stop();
                out.push(SerialAction::PublishCommand {
                    command,
                    origin_ns: now_ns,
                });
                out.push(SerialAction::Notice(format!(
                    "stopped (last mode {})",
                    GaitMode::wire_name(command.mode)
                )));
                self.done = true;
                out.push(SerialAction::Exit);
            }
        }
        out
    }

    /// What is due after an input or a tick at `now_ns` that completed `frames` valid frames.
    fn publish(&mut self, out: &mut Vec<SerialAction>, frames: usize, now_ns: u64) {
        let state = self.link.poll(now_ns);
        let link_changed = state.frame.link != self.last_link;
        if link_changed {
            out.push(SerialAction::Notice(format!(
                "link {} (frames ok {}, bad {}, bytes skipped {})",
                match state.frame.link {
                    link::OK => "OK",
                    link::LOST => "LOST: no valid frame, commanding stop",
                    _ => "WAITING for the first frame",
                },
                state.frame.frames_ok,
                state.frame.frames_bad,
                state.frame.bytes_skipped
            )));
            if state.frame.link == link::LOST {
                out.push(SerialAction::Fault("remote link lost".to_string()));
            }
            self.last_link = state.frame.link;
        }
        let origin_ns = if state.frame.link == link::OK {
            state.last_frame_ns
        } else {
            now_ns
        };
        let repeat_due = self
            .last_frame_pub_ns
            .is_none_or(|at| now_ns.saturating_sub(at) >= REPEAT_NS);
        if frames > 0 || link_changed || repeat_due {
            out.push(SerialAction::PublishFrame {
                frame: state.frame,
                origin_ns,
            });
            self.last_frame_pub_ns = Some(now_ns);
        }
        if self.gate.due(&state.command, now_ns) {
            out.push(SerialAction::PublishCommand {
                command: state.command,
                origin_ns,
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::commander::CommanderFrame;
    use hexapod_types::{buttons, motion_flags};

    const MS: u64 = 1_000_000;

    fn commands(actions: &[SerialAction]) -> Vec<(MotionCommand, u64)> {
        actions
            .iter()
            .filter_map(|a| match a {
                SerialAction::PublishCommand { command, origin_ns } => Some((*command, *origin_ns)),
                _ => None,
            })
            .collect()
    }

    fn frames(actions: &[SerialAction]) -> Vec<RemoteFrame> {
        actions
            .iter()
            .filter_map(|a| match a {
                SerialAction::PublishFrame { frame, .. } => Some(*frame),
                _ => None,
            })
            .collect()
    }

    fn faults(actions: &[SerialAction]) -> Vec<String> {
        actions
            .iter()
            .filter_map(|a| match a {
                SerialAction::Fault(f) => Some(f.clone()),
                _ => None,
            })
            .collect()
    }

    /// A core whose port opened at `now_ns`.
    fn opened(now_ns: u64) -> SerialCore {
        let mut core = SerialCore::new("/dev/ttyTEST", MappingConfig::default());
        assert_eq!(core.start(), vec![SerialAction::OpenPort]);
        let out = core.on_event(SerialEvent::Opened { now_ns });
        assert!(core.port_open());
        assert_eq!(
            commands(&out).len(),
            1,
            "the stop goes out at once: {out:?}"
        );
        core
    }

    fn walk() -> CommanderFrame {
        CommanderFrame::new(0, 0, 100, 0, buttons::R3, 0)
    }

    /// `n` walk frames back to back.
    fn walks(n: usize) -> Vec<u8> {
        (0..n).flat_map(|_| walk().raw).collect()
    }

    #[test]
    fn a_first_open_that_fails_gives_up_and_then_nothing_happens() {
        let mut core = SerialCore::new("/dev/ttyNOPE", MappingConfig::default());
        assert_eq!(core.start(), vec![SerialAction::OpenPort]);
        let out = core.on_event(SerialEvent::OpenFailed {
            error: "no such file",
            now_ns: 0,
        });
        assert_eq!(out, vec![SerialAction::GiveUp]);
        assert!(core.on_event(SerialEvent::Tick { now_ns: MS }).is_empty());
    }

    /// A frame every 1 to 600 ms, ticks every 10 ms, three seconds each: frames and commands never
    /// go more than 100 ms without a publish, and the link is lost exactly when frames are further
    /// apart than the 500 ms timeout, to the tick's resolution (at 501..510 ms a tick may not fall
    /// between the timeout and the next frame, so the loss may go unseen; from 511 ms one always
    /// does).
    #[test]
    fn frames_and_commands_are_republished_at_10_hz_whatever_the_frame_period() {
        let timeout = u64::from(MappingConfig::default().link_timeout_ms);
        for period_ms in 1..=600u64 {
            let mut core = opened(0);
            let (mut last_frame, mut last_cmd) = (0u64, 0u64);
            let (mut worst_frame, mut worst_cmd) = (0u64, 0u64);
            let mut lost = false;
            let mut t = 0;
            while t <= 3000 * MS {
                let out = if t % (period_ms * MS) == 0 {
                    core.on_event(SerialEvent::Chunk {
                        bytes: &walk().raw,
                        now_ns: t,
                    })
                } else {
                    core.on_event(SerialEvent::Tick { now_ns: t })
                };
                if !frames(&out).is_empty() {
                    worst_frame = worst_frame.max(t - last_frame);
                    last_frame = t;
                }
                if !commands(&out).is_empty() {
                    worst_cmd = worst_cmd.max(t - last_cmd);
                    last_cmd = t;
                }
                lost |= core.link() == link::LOST;
                // The next event: the next tick or the next frame, whichever is first.
                let next_tick = (t / (10 * MS) + 1) * 10 * MS;
                let next_frame = (t / (period_ms * MS) + 1) * period_ms * MS;
                t = next_tick.min(next_frame);
            }
            assert!(
                worst_frame <= 100 * MS,
                "{period_ms} ms: frame gap {worst_frame}"
            );
            assert!(
                worst_cmd <= 100 * MS,
                "{period_ms} ms: command gap {worst_cmd}"
            );
            if period_ms <= timeout {
                assert!(!lost, "{period_ms} ms: the link must hold");
            } else if period_ms > timeout + 10 {
                assert!(lost, "{period_ms} ms: the link must be lost");
            }
        }
    }

    #[test]
    fn the_link_is_lost_one_nanosecond_after_the_timeout_not_at_it() {
        let timeout = u64::from(MappingConfig::default().link_timeout_ms) * MS;
        let mut core = opened(0);
        let t0 = 1000 * MS;
        // Three frames in one read: the frame filter has the mode and full stick by the third.
        let out = core.on_event(SerialEvent::Chunk {
            bytes: &walks(3),
            now_ns: t0,
        });
        let (walking, origin) = commands(&out)[0];
        assert!(walking.velocity_m_s[0] > 0.09 && !walking.is_stop());
        assert_eq!(origin, t0, "the origin is the frame's arrival");
        let at_edge = core.on_event(SerialEvent::Tick {
            now_ns: t0 + timeout,
        });
        assert_eq!(core.link(), link::OK);
        assert!(commands(&at_edge).iter().all(|(c, _)| !c.is_stop()));
        assert!(faults(&at_edge).is_empty());
        let past = core.on_event(SerialEvent::Tick {
            now_ns: t0 + timeout + 1,
        });
        assert_eq!(core.link(), link::LOST);
        let (stop, origin) = commands(&past)[0];
        assert!(stop.is_stop() && stop.velocity_m_s == [0.0; 2], "{stop:?}");
        assert_eq!(stop.mode, 3, "the selected mode survives the loss");
        assert_eq!(origin, t0 + timeout + 1, "no link: the origin is now");
        assert_eq!(frames(&past)[0].link, link::LOST);
        assert_eq!(faults(&past), vec!["remote link lost".to_string()]);
        // Reported once: later ticks repeat the stop without a new fault.
        for k in 1..50 {
            let out = core.on_event(SerialEvent::Tick {
                now_ns: t0 + timeout + k * 10 * MS,
            });
            assert!(faults(&out).is_empty());
            assert!(commands(&out).iter().all(|(c, _)| c.is_stop()));
        }
    }

    #[test]
    fn a_lost_port_stops_at_once_and_is_asked_for_again_at_once() {
        let mut core = opened(0);
        core.on_event(SerialEvent::Chunk {
            bytes: &walk().raw,
            now_ns: 10 * MS,
        });
        let out = core.on_event(SerialEvent::PortError {
            error: "EIO",
            now_ns: 20 * MS,
        });
        assert_eq!(
            faults(&out)[0],
            "serial port lost: EIO; commanding stop".to_string()
        );
        assert!(commands(&out)[0].0.is_stop(), "no waiting for the timeout");
        let tail: Vec<_> = out.iter().rev().take(2).rev().cloned().collect();
        assert_eq!(tail, vec![SerialAction::ClosePort, SerialAction::OpenPort]);
        assert!(!core.port_open());
    }

    /// The port fails to open N times in a row: the reopen waits 250 ms, 500 ms, 1 s, then 2 s
    /// each time; each distinct error is one fault; the stop keeps going at >= 10 Hz meanwhile;
    /// an open that succeeds resets the back-off.
    #[test]
    fn a_port_that_fails_n_times_backs_off_to_two_seconds() {
        let mut core = opened(0);
        let mut t = 100 * MS;
        core.on_event(SerialEvent::PortError {
            error: "EIO",
            now_ns: t,
        });
        let mut delays = Vec::new();
        let mut all_faults = Vec::new();
        let mut last_cmd = t;
        for n in 0..8 {
            let error = if n < 5 {
                "no such device"
            } else {
                "permission denied"
            };
            let failed_at = t;
            let out = core.on_event(SerialEvent::OpenFailed { error, now_ns: t });
            all_faults.extend(faults(&out));
            assert_eq!(
                core.reopen_at_ns(),
                Some(failed_at + Reopen::delay_ns(n + 1))
            );
            loop {
                t += 10 * MS;
                let out = core.on_event(SerialEvent::Tick { now_ns: t });
                if let Some((c, _)) = commands(&out).first() {
                    assert!(c.is_stop());
                    assert!(t - last_cmd <= 100 * MS, "stop gap {}", t - last_cmd);
                    last_cmd = t;
                }
                if out.contains(&SerialAction::OpenPort) {
                    delays.push((t - failed_at) / MS);
                    break;
                }
            }
        }
        assert_eq!(delays, vec![250, 500, 1000, 2000, 2000, 2000, 2000, 2000]);
        assert_eq!(all_faults.len(), 2, "{all_faults:?}");
        assert!(all_faults[0].starts_with("no such device; retrying"));
        assert!(all_faults[1].starts_with("permission denied; retrying"));
        // Open again: the back-off starts over.
        core.on_event(SerialEvent::Opened { now_ns: t });
        assert!(core.port_open());
        core.on_event(SerialEvent::PortError {
            error: "EIO",
            now_ns: t,
        });
        core.on_event(SerialEvent::OpenFailed {
            error: "no such device",
            now_ns: t,
        });
        assert_eq!(core.reopen_at_ns(), Some(t + REOPEN_FIRST_NS));
    }

    #[test]
    fn the_back_off_doubles_from_250_ms_and_stays_at_2_s() {
        let d = Reopen::delay_ns;
        assert_eq!(
            [d(0), d(1), d(2), d(3), d(4), d(5), d(u32::MAX)].map(|v| v / MS),
            [250, 250, 500, 1000, 2000, 2000, 2000]
        );
    }

    #[test]
    fn shutdown_sends_one_last_stop_that_keeps_the_mode_and_ends() {
        let mut core = opened(0);
        // Two frames: a mode button counts from its second frame (the frame filter).
        core.on_event(SerialEvent::Chunk {
            bytes: &walks(2),
            now_ns: 10 * MS,
        });
        let out = core.on_event(SerialEvent::Shutdown { now_ns: 20 * MS });
        let cmds = commands(&out);
        assert_eq!(cmds.len(), 1);
        let (stop, origin) = cmds[0];
        assert_eq!(stop.flags & motion_flags::STOP, motion_flags::STOP);
        assert_eq!(
            (stop.velocity_m_s, stop.yaw_rate_rad_s, stop.mode),
            ([0.0; 2], 0.0, 3)
        );
        assert_eq!(origin, 20 * MS);
        assert_eq!(out.last(), Some(&SerialAction::Exit));
        assert!(
            core.on_event(SerialEvent::Tick { now_ns: 30 * MS })
                .is_empty()
        );
    }

    #[test]
    fn every_valid_frame_is_published_with_its_counters() {
        let mut core = opened(0);
        let mut bytes = walk().raw.to_vec();
        bytes.extend_from_slice(&[0x00, 0x13]);
        bytes.extend_from_slice(&walk().raw);
        let out = core.on_event(SerialEvent::Chunk {
            bytes: &bytes,
            now_ns: 5 * MS,
        });
        let f = frames(&out);
        assert_eq!(f.len(), 1, "one publish per chunk, with the latest state");
        assert_eq!((f[0].frames_ok, f[0].bytes_skipped), (2, 2));
        assert_eq!(f[0].link, link::OK);
        // A chunk of only noise inside the repeat period: nothing new to say.
        let out = core.on_event(SerialEvent::Chunk {
            bytes: &[0x01],
            now_ns: 6 * MS,
        });
        assert!(
            frames(&out).is_empty() && commands(&out).is_empty(),
            "{out:?}"
        );
    }

    #[derive(Debug, Clone)]
    enum Step {
        Frame(i8),
        Noise(Vec<u8>),
        Tick,
        PortError,
    }

    fn step() -> impl proptest::strategy::Strategy<Value = (u64, Step)> {
        use proptest::prelude::*;
        (
            0u64..=10,
            prop_oneof![
                4 => any::<i8>().prop_map(Step::Frame),
                2 => proptest::collection::vec(any::<u8>(), 0..20).prop_map(Step::Noise),
                6 => Just(Step::Tick),
                1 => Just(Step::PortError),
            ],
        )
    }

    proptest::proptest! {
        /// Whatever the port does (frames, noise, silence, errors, opens that fail or succeed),
        /// with an event at least every 10 ms: a command goes out at least every 100 ms, every
        /// command without a link is a stop, and an open is never asked for twice unanswered.
        #[test]
        fn any_event_sequence_keeps_the_stream_and_the_stop(
            steps in proptest::collection::vec(step(), 1..400),
            opens_fail in proptest::collection::vec(proptest::prelude::any::<bool>(), 64),
        ) {
            let mut core = opened(0);
            let (mut t, mut last_cmd, mut opens) = (0u64, 0u64, 0usize);
            let mut queue: Vec<SerialAction> = Vec::new();
            for (dt_ms, step) in steps {
                t += dt_ms * MS;
                let bytes;
                let event = match &step {
                    Step::Frame(v) => {
                        bytes = CommanderFrame::new(0, 0, (*v).min(126), 0, 0, 0).raw.to_vec();
                        SerialEvent::Chunk { bytes: &bytes, now_ns: t }
                    }
                    Step::Noise(b) => SerialEvent::Chunk { bytes: b, now_ns: t },
                    Step::Tick => SerialEvent::Tick { now_ns: t },
                    Step::PortError if core.port_open() => SerialEvent::PortError { error: "EIO", now_ns: t },
                    Step::PortError => SerialEvent::Tick { now_ns: t },
                };
                queue.extend(core.on_event(event));
                // Answer the opens the core asks for, in order, as the binary does.
                let mut i = 0;
                while i < queue.len() {
                    if queue[i] == SerialAction::OpenPort {
                        let fail = opens_fail[opens % opens_fail.len()];
                        opens += 1;
                        let answer = if fail {
                            core.on_event(SerialEvent::OpenFailed { error: "ENOENT", now_ns: t })
                        } else {
                            core.on_event(SerialEvent::Opened { now_ns: t })
                        };
                        proptest::prop_assert!(
                            !answer.contains(&SerialAction::GiveUp),
                            "a port that was open once is never given up"
                        );
                        proptest::prop_assert!(
                            !queue[i + 1..].contains(&SerialAction::OpenPort),
                            "an open asked for twice: {queue:?}"
                        );
                        queue.extend(answer);
                    }
                    i += 1;
                }
                for (c, _) in commands(&queue) {
                    proptest::prop_assert!(t - last_cmd <= 100 * MS, "gap {} ms", (t - last_cmd) / MS);
                    last_cmd = t;
                    if core.link() != link::OK {
                        proptest::prop_assert!(c.is_stop() && c.velocity_m_s == [0.0; 2], "{c:?}");
                    }
                }
                // Also when this event sent nothing: a core that fell silent fails here.
                proptest::prop_assert!(
                    t - last_cmd <= 100 * MS,
                    "no command for {} ms at {} ms",
                    (t - last_cmd) / MS,
                    t / MS
                );
                queue.clear();
            }
        }
    }
}
