//! `keyboard` and `virtual-commander`: this terminal as a remote.
//!
//! The terminal is put in raw mode (no echo, no line buffering, no signals from Ctrl-C) through
//! nix termios and restored when the guard drops: on quit, on SIGTERM (iceoryx2 ends the WaitSet
//! loop) and on error. Key bytes wake the WaitSet through the terminal's file descriptor; the
//! library's [`Teleop`] turns them into virtual sticks and buttons.
//! `keyboard` maps those through the same [`Mapper`] as the real Commander and publishes
//! MotionCommands; `virtual-commander` sends them as Commander frames at 30 Hz to a serial port.

use std::io::Write;
use std::os::fd::{AsFd, AsRawFd};
use std::time::Duration;

use anyhow::Context;
use hexapod_remote::gate::CommandGate;
use hexapod_remote::mapping::{Mapper, MappingConfig, mode_name};
use hexapod_remote::teleop::{KeyEffect, Teleop};
use hexapod_types::ipc::Ipc;
use hexapod_types::time::monotonic_ns;
use hexapod_types::{MotionCommand, motion_flags, services};
use iceoryx2::prelude::CallbackProgression;
use nix::sys::termios::{self, SetArg, SpecialCharacterIndices, Termios};

use crate::fdwait::Readable;

const HELP: &str = "w/s forward/back  a/d sidestep  q/e turn  r/f body up/down  \
1-6 buttons R1 R2 R3 L4 L5 L6 (modes 1, 2, combined, balance, balance-walk, sit)  \
space: centre  Ctrl-C: quit";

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

/// The shared loop: keys wake it, `tick` runs it at `period`; `on_tick` publishes or sends.
fn key_loop(
    ipc: &Ipc,
    period: Duration,
    mut on_tick: impl FnMut(&Teleop, u64) -> String,
) -> anyhow::Result<()> {
    let _raw = RawTerminal::enter()?;
    eprint!("{HELP}\r\n");
    let stdin = std::io::stdin();
    let keys = Readable::new(stdin.as_raw_fd()).context("stdin has no file descriptor")?;
    let waitset = ipc.waitset()?;
    let on_keys = waitset
        .attach_notification(&keys)
        .map_err(|e| anyhow::anyhow!("cannot wait on the terminal: {e:?}"))?;
    let tick = waitset
        .attach_interval(period)
        .map_err(|e| anyhow::anyhow!("cannot attach the tick: {e:?}"))?;
    let mut teleop = Teleop::new();
    let mut last_line = String::new();
    ipc.run(&waitset, |id| {
        let now = monotonic_ns();
        if id.has_event_from(&on_keys) {
            let mut buf = [0u8; 64];
            let n = read_keys(&mut buf);
            if n == 0 {
                // Readable but empty: the terminal hung up.
                return CallbackProgression::Stop;
            }
            for b in &buf[..n] {
                if teleop.key(*b, now) == KeyEffect::Quit {
                    return CallbackProgression::Stop;
                }
            }
        }
        if id.has_event_from(&on_keys) || id.has_event_from(&tick) {
            let line = on_tick(&teleop, now);
            if line != last_line {
                status(&line);
                last_line = line;
            }
        }
        CallbackProgression::Continue
    })?;
    Ok(())
}

pub fn run_keyboard(ipc: &Ipc, config: MappingConfig) -> anyhow::Result<()> {
    let mut commands = ipc.publisher::<MotionCommand>(services::MOTION_COMMAND)?;
    let mut mapper = Mapper::new(config);
    // Ticks of 20 ms and a 45 ms repeat: unchanged commands every 60 ms at most (> 10 Hz).
    let mut gate = CommandGate::new(45_000_000);
    let result = key_loop(ipc, Duration::from_millis(20), |teleop, now| {
        let cmd = mapper.map(&teleop.frame(now));
        if gate.due(&cmd, now)
            && let Err(e) = commands.publish(cmd, now)
        {
            ipc.fault(&format!("cannot publish command: {e}"));
        }
        format!(
            "v [{:+.3}, {:+.3}] m/s  yaw {:+.2} rad/s  height {:+.3} m/s  mode {}{}",
            cmd.velocity_m_s[0],
            cmd.velocity_m_s[1],
            cmd.yaw_rate_rad_s,
            cmd.height_rate_m_s,
            mode_name(cmd.mode),
            if cmd.flags & motion_flags::SIT != 0 {
                "  SIT"
            } else {
                ""
            }
        )
    });
    // Whatever ended the loop, the robot is left with a stop.
    let stop = MotionCommand {
        flags: motion_flags::STOP,
        mode: mapper.stop().mode,
        ..MotionCommand::default()
    };
    let _ = commands.publish(stop, monotonic_ns());
    result
}

pub fn run_virtual_commander(ipc: &Ipc, port: &str, baud: u32) -> anyhow::Result<()> {
    let mut serial = serialport::new(port, baud)
        .timeout(Duration::from_millis(5))
        .open_native()
        .with_context(|| {
            format!("cannot open serial port `{port}` for the sending XBee (check --port)")
        })?;
    let mut sent = 0u64;
    let result = key_loop(ipc, Duration::from_millis(33), |teleop, now| {
        let frame = teleop.frame(now);
        match std::io::Write::write_all(&mut serial, &frame.raw) {
            Ok(()) => sent += 1,
            Err(e) => ipc.fault(&format!("cannot write to {port}: {e}")),
        }
        format!("{}  frames sent {sent}", teleop.status(now))
    });
    // Leave the receiver with centred sticks rather than the last deflection.
    let _ = std::io::Write::write_all(&mut serial, &Teleop::new().frame(0).raw);
    result
}
