//! `serial`: Commander frames from the XBee's serial port to RemoteFrame and MotionCommand.
//!
//! The port's file descriptor is attached to the WaitSet with a 10 ms deadline: bytes wake the
//! loop as they arrive and are read without blocking; the deadline keeps the link watchdog and the
//! 10 Hz minimum rate going when nothing arrives. If the port disappears (a USB XBee unplugged),
//! the process keeps publishing the stop and LOST, and opens the port again every second.

use std::io::Read;
use std::os::fd::AsRawFd;
use std::time::Duration;

use anyhow::Context;
use hexapod_remote::gate::CommandGate;
use hexapod_remote::mapping::{CommanderLink, MappingConfig, mode_name};
use hexapod_types::ipc::{Ipc, Publisher, Shutdown};
use hexapod_types::time::monotonic_ns;
use hexapod_types::{MotionCommand, RemoteFrame, link, services};
use iceoryx2::prelude::CallbackProgression;
use serialport::TTYPort;

use crate::fdwait::Readable;

/// The longest the loop waits without input: the watchdog's and the repeat's resolution.
const TICK: Duration = Duration::from_millis(10);
/// Unchanged commands and frames are repeated after this long; with the tick's resolution the
/// gap is at most 100 ms (>= 10 Hz).
const REPEAT_NS: u64 = 90_000_000;

struct Outputs {
    frames: Publisher<RemoteFrame>,
    commands: Publisher<MotionCommand>,
    gate: CommandGate,
    last_frame_pub_ns: u64,
    last_link: u8,
}

impl Outputs {
    /// Publishes what is due after an input or a tick at `now`.
    fn publish(&mut self, ipc: &Ipc, remote: &mut CommanderLink, new_frames: usize, now: u64) {
        let state = remote.poll(now);
        let link_changed = state.frame.link != self.last_link;
        if link_changed {
            eprintln!(
                "[remote] link {} (frames ok {}, bad {}, bytes skipped {})",
                match state.frame.link {
                    link::OK => "OK",
                    link::LOST => "LOST: no valid frame, commanding stop",
                    _ => "WAITING for the first frame",
                },
                state.frame.frames_ok,
                state.frame.frames_bad,
                state.frame.bytes_skipped
            );
            if state.frame.link == link::LOST {
                ipc.fault("remote link lost");
            }
            self.last_link = state.frame.link;
        }
        let origin = if state.frame.link == link::OK {
            state.last_frame_ns
        } else {
            now
        };
        if new_frames > 0 || link_changed || now.saturating_sub(self.last_frame_pub_ns) >= REPEAT_NS
        {
            if let Err(e) = self.frames.publish(state.frame, origin) {
                ipc.fault(&format!("cannot publish frame: {e}"));
            }
            self.last_frame_pub_ns = now;
        }
        if self.gate.due(&state.command, now)
            && let Err(e) = self.commands.publish(state.command, origin)
        {
            ipc.fault(&format!("cannot publish command: {e}"));
        }
    }
}

/// Why a session with the port ended.
enum Ended {
    Shutdown,
    PortLost,
}

pub fn run(ipc: &Ipc, port: &str, baud: u32, config: MappingConfig) -> anyhow::Result<()> {
    let mut outputs = Outputs {
        frames: ipc.publisher(services::REMOTE_FRAME)?,
        commands: ipc.publisher(services::MOTION_COMMAND)?,
        gate: CommandGate::new(REPEAT_NS),
        last_frame_pub_ns: 0,
        last_link: link::WAITING,
    };
    let mut remote = CommanderLink::new(config);
    eprintln!(
        "[remote] serial {port} at {baud} baud, domain `{}`; dead band {}, max {:.3} m/s, {:.2} rad/s, link timeout {} ms",
        ipc.domain(),
        config.dead_band,
        config.max_speed_m_s,
        config.max_yaw_rate_rad_s,
        config.link_timeout_ms
    );
    let mut first = true;
    let mut last_open_error = String::new();
    loop {
        let ended = match open_port(port, baud) {
            Ok(p) => {
                last_open_error.clear();
                eprintln!("[remote] {port} open, waiting for Commander frames");
                session(ipc, p, &mut remote, &mut outputs)?
            }
            Err(e) => {
                if first {
                    // A wrong path at start-up is a configuration error: say so and stop.
                    return Err(e);
                }
                // Once per distinct error, not every second.
                let text = format!("{e:#}");
                if text != last_open_error {
                    ipc.fault(&format!("{text}; retrying every second"));
                    last_open_error = text;
                }
                retry_pause(ipc, &mut remote, &mut outputs)?
            }
        };
        first = false;
        if let Ended::Shutdown = ended {
            let stop = remote.poll(monotonic_ns());
            let mut cmd = stop.command;
            cmd.flags |= hexapod_types::motion_flags::STOP;
            cmd.velocity_m_s = [0.0; 2];
            cmd.yaw_rate_rad_s = 0.0;
            cmd.height_rate_m_s = 0.0;
            let _ = outputs.commands.publish(cmd, monotonic_ns());
            eprintln!("[remote] stopped (last mode {})", mode_name(cmd.mode));
            return Ok(());
        }
    }
}

fn open_port(port: &str, baud: u32) -> anyhow::Result<TTYPort> {
    serialport::new(port, baud)
        .timeout(Duration::ZERO)
        .open_native()
        .with_context(|| {
            format!(
                "cannot open serial port `{port}` (check --port: the XBee is usually /dev/ttyS1 on \
                 the BeagleBone's UART1 or /dev/ttyUSB0 on a USB adapter, and the user needs the \
                 `dialout` group)"
            )
        })
}

/// Reads everything the port has now, without blocking. `Err` means the port is gone.
fn read_available(port: &mut TTYPort, buf: &mut Vec<u8>) -> std::io::Result<()> {
    let mut chunk = [0u8; 256];
    // Bounded, so a babbling port cannot starve the watchdog.
    for _ in 0..64 {
        match port.read(&mut chunk) {
            Ok(0) => break,
            Ok(n) => buf.extend_from_slice(&chunk[..n]),
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::TimedOut
                        | std::io::ErrorKind::WouldBlock
                        | std::io::ErrorKind::Interrupted
                ) =>
            {
                break;
            }
            Err(e) => return Err(e),
        }
    }
    Ok(())
}

fn session(
    ipc: &Ipc,
    mut port: TTYPort,
    remote: &mut CommanderLink,
    outputs: &mut Outputs,
) -> anyhow::Result<Ended> {
    let readable =
        Readable::new(port.as_raw_fd()).context("the serial port has no usable file descriptor")?;
    let waitset = ipc.waitset()?;
    let on_port = waitset
        .attach_deadline(&readable, TICK)
        .map_err(|e| anyhow::anyhow!("cannot wait on the serial port: {e:?}"))?;
    let mut lost = false;
    let mut buf = Vec::with_capacity(1024);
    let shutdown = ipc.run(&waitset, |id| {
        if id.has_event_from(&on_port) || id.has_missed_deadline(&on_port) {
            let now = monotonic_ns();
            buf.clear();
            if let Err(e) = read_available(&mut port, &mut buf) {
                ipc.fault(&format!("serial port lost: {e}; commanding stop"));
                lost = true;
            }
            let n = remote.feed(&buf, now);
            if lost {
                remote.port_lost();
            }
            outputs.publish(ipc, remote, n, now);
            if lost {
                return CallbackProgression::Stop;
            }
        }
        CallbackProgression::Continue
    })?;
    Ok(match shutdown {
        Shutdown::Stopped if lost => Ended::PortLost,
        _ => Ended::Shutdown,
    })
}

/// One second without a port: keep the stop going at >= 10 Hz, then try again.
fn retry_pause(
    ipc: &Ipc,
    remote: &mut CommanderLink,
    outputs: &mut Outputs,
) -> anyhow::Result<Ended> {
    let waitset = ipc.waitset()?;
    let tick = waitset
        .attach_interval(TICK)
        .map_err(|e| anyhow::anyhow!("cannot attach the retry tick: {e:?}"))?;
    let start = monotonic_ns();
    let shutdown = ipc.run(&waitset, |id| {
        if id.has_event_from(&tick) {
            let now = monotonic_ns();
            outputs.publish(ipc, remote, 0, now);
            if now.saturating_sub(start) >= 1_000_000_000 {
                return CallbackProgression::Stop;
            }
        }
        CallbackProgression::Continue
    })?;
    Ok(match shutdown {
        Shutdown::Stopped => Ended::PortLost,
        _ => Ended::Shutdown,
    })
}
