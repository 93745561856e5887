//! The event cores of the keyboard teleop (`hexapod-remote keyboard`, `hexapod-top --teleop`) and
//! of `hexapod-remote virtual-commander`: key bytes and ticks in, commands or Commander frames
//! out. No clock, no terminal: every event carries its time.
//!
//! It exists so that what ends a keyboard session and what the robot is left with are unit tested
//! here, once for every shell. The shells own the terminal (raw bytes, or crossterm key events
//! translated to the same bytes) and the serial port; they turn WaitSet wake-ups into
//! [`KeyEvent`]s and carry out the actions.
//!
//! Rules:
//! - a quit key (Ctrl-C, Ctrl-D, Esc), a terminal that hangs up (readable but empty) or a signal
//!   ends the session;
//! - `keyboard`: the keys go through the same [`Mapper`] as the Commander; a command goes out on
//!   change and at least every [`KEYBOARD_REPEAT_NS`] (ticks every [`KEYBOARD_TICK_NS`]: a gap of
//!   60 ms at most, >= 10 Hz), and whatever ends the session, the last word is a stop that keeps
//!   the selected mode;
//! - `virtual-commander`: a Commander frame every [`COMMANDER_TICK_NS`] (the real remote's
//!   ~30 Hz), and centred sticks with no buttons as the last frame, so the receiving robot is not
//!   left with the last deflection.

use hexapod_types::MotionCommand;

use crate::commander::CommanderFrame;
use crate::gate::CommandGate;
use crate::mapping::{Mapper, MappingConfig};
use crate::teleop::{KeyEffect, Teleop};

/// The `keyboard` subcommand's tick, nanoseconds.
pub const KEYBOARD_TICK_NS: u64 = 20_000_000;
/// Unchanged keyboard commands are repeated after this long.
pub const KEYBOARD_REPEAT_NS: u64 = 45_000_000;
/// The `virtual-commander` subcommand's frame period, nanoseconds (about 30 Hz).
pub const COMMANDER_TICK_NS: u64 = 33_000_000;

/// Something that happened, with its time (ns, monotonic).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KeyEvent<'a> {
    /// Bytes read from the terminal; none means it hung up.
    Keys {
        /// The bytes.
        bytes: &'a [u8],
        /// When.
        now_ns: u64,
    },
    /// The tick.
    Tick {
        /// Now.
        now_ns: u64,
    },
    /// SIGINT or SIGTERM (or the loop failed): end.
    Shutdown {
        /// Now.
        now_ns: u64,
    },
}

/// What the `keyboard` shell does, in order.
#[derive(Debug, Clone, PartialEq)]
pub enum KeyboardAction {
    /// Publish on `hexapod/motion/command` with this origin stamp.
    PublishCommand {
        /// The command (header left for the publisher).
        command: MotionCommand,
        /// The event's time.
        origin_ns: u64,
    },
    /// Redraw the status line (only when it changed).
    Status(String),
    /// The session is over (the last stop has been returned before this).
    Exit,
}

/// What the keyboard teleop holds at one moment, for a screen to show.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TeleopView {
    /// The left stick's vertical axis (forward +), stick units (-100..100).
    pub left_v: i8,
    /// The left stick's horizontal axis (right +).
    pub left_h: i8,
    /// The right stick's horizontal axis (right +: a right turn).
    pub right_h: i8,
    /// The right stick's vertical axis (up +: the held foot up in single-leg mode).
    pub right_v: i8,
    /// What the sticks do (the Commander's R1).
    pub control: crate::mapping::Control,
    /// The Commander button bits held ([`hexapod_types::buttons`]).
    pub buttons: u8,
    /// The command those map to, as last computed (header default): after the session ended,
    /// the last stop.
    pub command: MotionCommand,
    /// True once the session has ended.
    pub done: bool,
}

/// The `keyboard` subcommand's state.
#[derive(Debug, Clone)]
pub struct KeyboardCore {
    teleop: Teleop,
    mapper: Mapper,
    gate: CommandGate,
    last_status: String,
    last_command: MotionCommand,
    done: bool,
}

impl KeyboardCore {
    /// Keys mapped with `config`, as the Commander's sticks would be.
    pub fn new(config: MappingConfig) -> Self {
        Self {
            teleop: Teleop::new(),
            mapper: Mapper::new(config),
            gate: CommandGate::new(KEYBOARD_REPEAT_NS),
            last_status: String::new(),
            last_command: MotionCommand::default(),
            done: false,
        }
    }

    /// The virtual sticks and buttons at `now_ns` and the command last computed.
    pub fn view(&self, now_ns: u64) -> TeleopView {
        TeleopView {
            left_v: self.teleop.left_v(),
            left_h: self.teleop.left_h(),
            right_h: self.teleop.right_h(),
            right_v: self.teleop.right_v(),
            control: self.mapper.control(),
            buttons: self.teleop.buttons(now_ns),
            command: self.last_command,
            done: self.done,
        }
    }

    /// True once the session has ended (its last stop returned).
    pub fn is_done(&self) -> bool {
        self.done
    }

    /// Handles one event; after [`KeyboardAction::Exit`] every event gives nothing.
    pub fn on_event(&mut self, event: KeyEvent<'_>) -> Vec<KeyboardAction> {
        let mut out = Vec::new();
        if self.done {
            return out;
        }
        let now_ns = match event {
            KeyEvent::Keys { bytes, now_ns } => {
                if bytes.is_empty() || !keys(&mut self.teleop, bytes, now_ns) {
                    self.finish(&mut out, now_ns);
                    return out;
                }
                now_ns
            }
            KeyEvent::Tick { now_ns } => now_ns,
            KeyEvent::Shutdown { now_ns } => {
                self.finish(&mut out, now_ns);
                return out;
            }
        };
        let command = self.mapper.map(&self.teleop.frame(now_ns));
        self.last_command = command;
        if self.gate.due(&command, now_ns) {
            out.push(KeyboardAction::PublishCommand {
                command,
                origin_ns: now_ns,
            });
        }
        let status = format!(
            "v [{:+.3}, {:+.3}] m/s  yaw {:+.2} rad/s  height {:+.3} m/s  mode {}{}",
            command.velocity_m_s[0],
            command.velocity_m_s[1],
            command.yaw_rate_rad_s,
            command.height_rate_m_s,
            hexapod_types::GaitMode::wire_name(command.mode),
            if command.flags & hexapod_types::motion_flags::SIT != 0 {
                "  SIT"
            } else {
                ""
            }
        );
        if status != self.last_status {
            out.push(KeyboardAction::Status(status.clone()));
            self.last_status = status;
        }
        out
    }

    fn finish(&mut self, out: &mut Vec<KeyboardAction>, now_ns: u64) {
        self.done = true;
        self.last_command = self.mapper.stop();
        out.push(KeyboardAction::PublishCommand {
            command: self.last_command,
            origin_ns: now_ns,
        });
        out.push(KeyboardAction::Exit);
    }
}

/// Feeds key bytes; false when one of them asks to quit (the rest are ignored).
fn keys(teleop: &mut Teleop, bytes: &[u8], now_ns: u64) -> bool {
    bytes
        .iter()
        .all(|b| teleop.key(*b, now_ns) != KeyEffect::Quit)
}

/// What the `virtual-commander` shell does, in order.
#[derive(Debug, Clone, PartialEq)]
pub enum CommanderAction {
    /// Write this frame to the sending XBee's port.
    Send(CommanderFrame),
    /// The session is over (the centred frame has been returned before this).
    Exit,
}

/// The `virtual-commander` subcommand's state.
#[derive(Debug, Clone, Default)]
pub struct VirtualCommander {
    teleop: Teleop,
    done: bool,
}

impl VirtualCommander {
    /// Sticks centred, nothing held.
    pub fn new() -> Self {
        Self::default()
    }

    /// A one-line description of the virtual remote at `now_ns`, for the terminal.
    pub fn status(&self, now_ns: u64) -> String {
        self.teleop.status(now_ns)
    }

    /// Handles one event; after [`CommanderAction::Exit`] every event gives nothing.
    pub fn on_event(&mut self, event: KeyEvent<'_>) -> Vec<CommanderAction> {
        if self.done {
            return Vec::new();
        }
        match event {
            KeyEvent::Keys { bytes, now_ns } => {
                if bytes.is_empty() || !keys(&mut self.teleop, bytes, now_ns) {
                    return self.finish();
                }
                Vec::new()
            }
            KeyEvent::Tick { now_ns } => vec![CommanderAction::Send(self.teleop.frame(now_ns))],
            KeyEvent::Shutdown { .. } => self.finish(),
        }
    }

    fn finish(&mut self) -> Vec<CommanderAction> {
        self.done = true;
        vec![
            CommanderAction::Send(Teleop::new().frame(0)),
            CommanderAction::Exit,
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hexapod_types::{GaitMode, motion_flags};

    const MS: u64 = 1_000_000;

    fn commands(out: &[KeyboardAction]) -> Vec<MotionCommand> {
        out.iter()
            .filter_map(|a| match a {
                KeyboardAction::PublishCommand { command, .. } => Some(*command),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn keys_become_commands_at_once_and_repeat_at_10_hz() {
        let mut core = KeyboardCore::new(MappingConfig::default());
        let out = core.on_event(KeyEvent::Keys {
            bytes: b"wwwww3",
            now_ns: 5 * MS,
        });
        let c = commands(&out);
        assert_eq!(c.len(), 1);
        assert!((c[0].velocity_m_s[0] - 0.1).abs() < 1e-9, "{:?}", c[0]);
        assert_eq!(c[0].mode, GaitMode::Combined as u8);
        assert!(matches!(out.last(), Some(KeyboardAction::Status(s)) if s.contains("combined")));
        let mut last = 5 * MS;
        for k in 1..=100 {
            let now = 5 * MS + k * KEYBOARD_TICK_NS;
            let out = core.on_event(KeyEvent::Tick { now_ns: now });
            if !commands(&out).is_empty() {
                assert!(now - last <= 60 * MS && now - last >= KEYBOARD_REPEAT_NS);
                last = now;
            }
            // The status line is only redrawn when it changes (here: the R3 hold ending).
            assert!(
                out.iter()
                    .filter(|a| matches!(a, KeyboardAction::Status(_)))
                    .count()
                    <= 1
            );
        }
        assert!(last > 5 * MS + 1_900 * MS);
    }

    #[test]
    fn every_way_out_ends_with_a_stop_that_keeps_the_mode() {
        for end in [
            KeyEvent::Keys {
                bytes: b"w\x03w",
                now_ns: 100 * MS,
            },
            KeyEvent::Keys {
                bytes: b"\x1b",
                now_ns: 100 * MS,
            },
            KeyEvent::Keys {
                bytes: b"",
                now_ns: 100 * MS,
            },
            KeyEvent::Shutdown { now_ns: 100 * MS },
        ] {
            let mut core = KeyboardCore::new(MappingConfig::default());
            core.on_event(KeyEvent::Keys {
                bytes: b"ww5",
                now_ns: 0,
            });
            let out = core.on_event(end);
            let c = commands(&out);
            assert_eq!(c.len(), 1, "{end:?}: {out:?}");
            assert!(c[0].flags & motion_flags::STOP != 0);
            assert_eq!(c[0].velocity_m_s, [0.0; 2]);
            assert_eq!(c[0].mode, GaitMode::BalanceWalk as u8, "{end:?}");
            assert_eq!(out.last(), Some(&KeyboardAction::Exit));
            assert!(
                core.on_event(KeyEvent::Tick { now_ns: 200 * MS })
                    .is_empty()
            );
        }
    }

    #[test]
    fn the_view_shows_the_sticks_the_buttons_and_the_command() {
        let mut core = KeyboardCore::new(MappingConfig::default());
        assert_eq!(core.view(0).command, MotionCommand::default());
        core.on_event(KeyEvent::Keys {
            bytes: b"wwaqr",
            now_ns: 10 * MS,
        });
        let v = core.view(10 * MS);
        assert_eq!((v.left_v, v.left_h, v.right_h), (40, -20, -20));
        assert_eq!(v.buttons, hexapod_types::buttons::RT);
        assert!(v.command.velocity_m_s[0] > 0.0 && v.command.velocity_m_s[1] > 0.0);
        assert!(v.command.yaw_rate_rad_s > 0.0 && v.command.height_rate_m_s > 0.0);
        assert!(!v.done);
        // The button's hold ends; the command follows on the next tick.
        let later = 10 * MS + crate::teleop::BUTTON_HOLD_NS;
        assert_eq!(core.view(later).buttons, 0);
        core.on_event(KeyEvent::Shutdown { now_ns: later });
        let v = core.view(later);
        assert!(v.done && core.is_done());
        assert!(v.command.flags & motion_flags::STOP != 0);
        assert_eq!(v.command.velocity_m_s, [0.0; 2]);
    }

    #[test]
    fn the_virtual_commander_sends_a_frame_per_tick_and_centres_at_the_end() {
        let mut vc = VirtualCommander::new();
        assert!(
            vc.on_event(KeyEvent::Keys {
                bytes: b"dd",
                now_ns: 0,
            })
            .is_empty()
        );
        let out = vc.on_event(KeyEvent::Tick {
            now_ns: COMMANDER_TICK_NS,
        });
        let [CommanderAction::Send(f)] = out[..] else {
            panic!("one frame per tick: {out:?}");
        };
        assert_eq!(f.left_h(), 40);
        assert!(f.checksum_ok());
        let out = vc.on_event(KeyEvent::Keys {
            bytes: b"\x04",
            now_ns: 2 * COMMANDER_TICK_NS,
        });
        assert_eq!(
            out,
            vec![
                CommanderAction::Send(CommanderFrame::new(0, 0, 0, 0, 0, 0)),
                CommanderAction::Exit
            ]
        );
        assert!(vc.on_event(KeyEvent::Shutdown { now_ns: 0 }).is_empty());
    }
}
