//! `keyboard` and `virtual-commander`: this terminal as a remote, the shells around
//! [`KeyboardCore`] and [`VirtualCommander`] (which hold the rules: the repeat, what ends a
//! session, the last stop or centred frame).
//!
//! The terminal is put in raw mode (no echo, no line buffering, no signals from Ctrl-C) through
//! nix termios and restored when the guard drops: on quit, on SIGTERM (iceoryx2 ends the WaitSet
//! loop) and on error. Key bytes wake the WaitSet through the terminal's file descriptor; the
//! library's `Teleop` turns them into virtual sticks and buttons.
//! `keyboard` maps those through the same `Mapper` as the real Commander and publishes
//! MotionCommands; `virtual-commander` sends them as Commander frames at 30 Hz to a serial port.

use std::io::Write;
use std::os::fd::{AsFd, AsRawFd};
use std::time::Duration;

use anyhow::Context;
use hexapod_remote::keyboard_core::{
    COMMANDER_TICK_NS, CommanderAction, KEYBOARD_TICK_NS, KeyEvent, KeyboardAction, KeyboardCore,
    VirtualCommander,
};
use hexapod_remote::mapping::MappingConfig;
use hexapod_types::ipc::Ipc;
use hexapod_types::time::monotonic_ns;
use hexapod_types::{MotionCommand, services};
use iceoryx2::prelude::CallbackProgression;
use nix::sys::termios::{self, SetArg, SpecialCharacterIndices, Termios};

use crate::fdwait::Readable;

const HELP: &str = "w/s forward/back  a/d sidestep  q/e turn  t/g foot up/down  \
r/f body up/down  1 sticks: walk/translate/rotate/single leg  2 next gait (or leg)  \
3 combined  4 balance  5 balance-walk  6 sit  space: centre  Ctrl-C: quit";

/// Raw mode for the terminal while alive; the saved settings are restored on drop.
struct RawTerminal {
    saved: Termios,
}

impl RawTerminal {
    fn enter() -> anyhow::Result<Self> {
        let stdin = std::io::stdin();
        let saved = termios::tcgetattr(stdin.as_fd())
            .context("the keyboard teleop needs a terminal on stdin (not a pipe or a file)")?;
        let mut raw = saved.clone();
        termios::cfmakeraw(&mut raw);
        // Reads return at once with what is there: the WaitSet says when there is something.
        raw.control_chars[SpecialCharacterIndices::VMIN as usize] = 0;
        raw.control_chars[SpecialCharacterIndices::VTIME as usize] = 0;
        termios::tcsetattr(stdin.as_fd(), SetArg::TCSANOW, &raw)
            .context("cannot put the terminal in raw mode")?;
        Ok(Self { saved })
    }
}

impl Drop for RawTerminal {
    fn drop(&mut self) {
        let _ = termios::tcsetattr(std::io::stdin().as_fd(), SetArg::TCSANOW, &self.saved);
        eprintln!();
    }
}

fn read_keys(buf: &mut [u8]) -> usize {
    nix::unistd::read(std::io::stdin().as_fd(), buf).unwrap_or(0)
}

/// Redraws the status line (raw mode: carriage return by hand).
fn status(line: &str) {
    let mut err = std::io::stderr();
    let _ = write!(err, "\r{line}\x1b[K");
    let _ = err.flush();
}

/// The shared loop: keys wake it and a `period` interval ticks it; each wake-up becomes a
/// [`KeyEvent`] for `on_event`, which carries out its core's actions and says when the session is
/// over. A signal (or a failing loop) is a [`KeyEvent::Shutdown`], so the core always has the
/// last word.
fn key_loop(
    ipc: &Ipc,
    period: Duration,
    mut on_event: impl FnMut(KeyEvent<'_>) -> bool,
) -> anyhow::Result<()> {
    let _raw = RawTerminal::enter()?;
    eprint!("{HELP}\r\n");
    let stdin = std::io::stdin();
    let keys = Readable::new(stdin.as_raw_fd()).context("stdin has no file descriptor")?;
    let waitset = ipc.waitset().context("creating the WaitSet")?;
    let on_keys = waitset
        .attach_notification(&keys)
        .map_err(|e| anyhow::anyhow!("cannot wait on the terminal: {e:?}"))?;
    let tick = waitset
        .attach_interval(period)
        .map_err(|e| anyhow::anyhow!("cannot attach the tick: {e:?}"))?;
    let mut ended = false;
    let result = ipc.run(&waitset, |id| {
        let now_ns = monotonic_ns();
        if id.has_event_from(&on_keys) {
            let mut buf = [0u8; 64];
            let n = read_keys(&mut buf);
            ended = on_event(KeyEvent::Keys {
                bytes: &buf[..n],
                now_ns,
            });
        }
        // Keys and the tick can wake the loop together: the tick is handled too, or a held key
        // (autorepeat near the frame period) would eat the virtual Commander's frames.
        if !ended && id.has_event_from(&tick) {
            ended = on_event(KeyEvent::Tick { now_ns });
        }
        if ended {
            CallbackProgression::Stop
        } else {
            CallbackProgression::Continue
        }
    });
    if !ended {
        on_event(KeyEvent::Shutdown {
            now_ns: monotonic_ns(),
        });
    }
    result?;
    Ok(())
}

pub fn run_keyboard(ipc: &Ipc, config: MappingConfig) -> anyhow::Result<()> {
    let mut commands = ipc
        .publisher::<MotionCommand>(services::MOTION_COMMAND)
        .with_context(|| format!("opening the publisher of {}", services::MOTION_COMMAND))?;
    let mut core = KeyboardCore::new(config);
    key_loop(ipc, Duration::from_nanos(KEYBOARD_TICK_NS), |event| {
        let mut ended = false;
        for action in core.on_event(event) {
            match action {
                KeyboardAction::PublishCommand { command, origin_ns } => {
                    if let Err(e) = commands.publish(command, origin_ns) {
                        ipc.fault(&format!("cannot publish command: {e}"));
                    }
                }
                KeyboardAction::Status(line) => status(&line),
                KeyboardAction::Exit => ended = true,
            }
        }
        ended
    })
}

pub fn run_virtual_commander(ipc: &Ipc, port: &str, baud: u32) -> anyhow::Result<()> {
    let mut serial = serialport::new(port, baud)
        .timeout(Duration::from_millis(5))
        .open_native()
        .with_context(|| {
            format!("cannot open serial port `{port}` for the sending XBee (check --port)")
        })?;
    let mut core = VirtualCommander::new();
    let mut sent = 0u64;
    let mut last_line = String::new();
    key_loop(ipc, Duration::from_nanos(COMMANDER_TICK_NS), |event| {
        let now_ns = match event {
            KeyEvent::Keys { now_ns, .. }
            | KeyEvent::Tick { now_ns }
            | KeyEvent::Shutdown { now_ns } => now_ns,
        };
        let mut ended = false;
        for action in core.on_event(event) {
            match action {
                CommanderAction::Send(frame) => match serial.write_all(&frame.raw) {
                    Ok(()) => sent += 1,
                    Err(e) => ipc.fault(&format!("cannot write to {port}: {e}")),
                },
                CommanderAction::Exit => ended = true,
            }
        }
        let line = format!("{}  frames sent {sent}", core.status(now_ns));
        if !ended && line != last_line {
            status(&line);
            last_line = line;
        }
        ended
    })
}
