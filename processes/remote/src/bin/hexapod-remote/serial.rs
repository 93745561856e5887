//! `serial`: Commander frames from the XBee's serial port to RemoteFrame and MotionCommand.
//!
//! The shell around [`SerialCore`], which holds every rule (republishing, link loss, the port's
//! reopen back-off, the last stop). This file opens and reads the port, waits on a WaitSet, turns
//! what wakes it into events and carries out the core's actions.
//!
//! While the port is open its file descriptor is attached to the WaitSet with a 10 ms deadline:
//! bytes wake the loop as they arrive and are read without blocking, and the deadline is the tick
//! when nothing arrives. While it is closed a plain 10 ms interval is the tick.

use std::collections::VecDeque;
use std::io::Read;
use std::os::fd::AsRawFd;
use std::time::Duration;

use anyhow::Context;
use hexapod_remote::mapping::MappingConfig;
use hexapod_remote::serial_core::{SerialAction, SerialCore, SerialEvent, TICK_NS};
use hexapod_types::ipc::{Ipc, Publisher, Shutdown};
use hexapod_types::time::monotonic_ns;
use hexapod_types::{MotionCommand, RemoteFrame, services};
use iceoryx2::prelude::CallbackProgression;
use serialport::TTYPort;

use crate::fdwait::Readable;

const TICK: Duration = Duration::from_nanos(TICK_NS);

struct Outputs {
    frames: Publisher<RemoteFrame>,
    commands: Publisher<MotionCommand>,
}

impl Outputs {
    /// Carries out the actions that need no port; queues the others (in order) on `pending`.
    fn carry_out(
        &mut self,
        ipc: &Ipc,
        actions: Vec<SerialAction>,
        pending: &mut VecDeque<SerialAction>,
    ) {
        for action in actions {
            match action {
                SerialAction::PublishFrame { frame, origin_ns } => {
                    if let Err(e) = self.frames.publish(frame, origin_ns) {
                        ipc.fault(&format!("cannot publish frame: {e}"));
                    }
                }
                SerialAction::PublishCommand { command, origin_ns } => {
                    if let Err(e) = self.commands.publish(command, origin_ns) {
                        ipc.fault(&format!("cannot publish command: {e}"));
                    }
                }
                SerialAction::Notice(text) => eprintln!("[remote] {text}"),
                SerialAction::Fault(text) => ipc.fault(&text),
                other => pending.push_back(other),
            }
        }
    }
}

pub fn run(ipc: &Ipc, port_name: &str, baud: u32, config: MappingConfig) -> anyhow::Result<()> {
    let mut outputs = Outputs {
        frames: ipc
            .publisher(services::REMOTE_FRAME)
            .with_context(|| format!("opening the publisher of {}", services::REMOTE_FRAME))?,
        commands: ipc
            .publisher(services::MOTION_COMMAND)
            .with_context(|| format!("opening the publisher of {}", services::MOTION_COMMAND))?,
    };
    eprintln!(
        "[remote] serial {port_name} at {baud} baud, domain `{}`; dead band {}, max {:.3} m/s, {:.2} rad/s, link timeout {} ms",
        ipc.domain(),
        config.dead_band,
        config.max_speed_m_s,
        config.max_yaw_rate_rad_s,
        config.link_timeout_ms
    );
    let mut core = SerialCore::new(port_name, config);
    let mut pending: VecDeque<SerialAction> = core.start().into();
    let mut port: Option<TTYPort> = None;
    let mut open_error: Option<anyhow::Error> = None;
    loop {
        while let Some(action) = pending.pop_front() {
            match action {
                SerialAction::OpenPort => {
                    let now_ns = monotonic_ns();
                    let actions = match open_port(port_name, baud) {
                        Ok(p) => {
                            port = Some(p);
                            core.on_event(SerialEvent::Opened { now_ns })
                        }
                        Err(e) => {
                            let error = format!("{e:#}");
                            open_error = Some(e);
                            core.on_event(SerialEvent::OpenFailed {
                                error: &error,
                                now_ns,
                            })
                        }
                    };
                    outputs.carry_out(ipc, actions, &mut pending);
                }
                SerialAction::ClosePort => port = None,
                SerialAction::GiveUp => {
                    return Err(open_error
                        .take()
                        .unwrap_or_else(|| anyhow::anyhow!("cannot open `{port_name}`")));
                }
                SerialAction::Exit => return Ok(()),
                other => outputs.carry_out(ipc, vec![other], &mut pending),
            }
        }
        let shutdown = match port.as_mut() {
            Some(p) => session(ipc, p, &mut core, &mut outputs, &mut pending)?,
            None => pause(ipc, &mut core, &mut outputs, &mut pending)?,
        };
        if shutdown != Shutdown::Stopped {
            let actions = core.on_event(SerialEvent::Shutdown {
                now_ns: monotonic_ns(),
            });
            outputs.carry_out(ipc, actions, &mut pending);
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

/// Reads everything the port has now, without blocking. `Err` means the port is gone (the bytes
/// read before the error are in `buf`).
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

/// Waits on the open port until the core asks for a port action or a signal ends the loop.
fn session(
    ipc: &Ipc,
    port: &mut TTYPort,
    core: &mut SerialCore,
    outputs: &mut Outputs,
    pending: &mut VecDeque<SerialAction>,
) -> anyhow::Result<Shutdown> {
    let readable =
        Readable::new(port.as_raw_fd()).context("the serial port has no usable file descriptor")?;
    let waitset = ipc.waitset().context("creating the WaitSet")?;
    let on_port = waitset
        .attach_deadline(&readable, TICK)
        .map_err(|e| anyhow::anyhow!("cannot wait on the serial port: {e:?}"))?;
    let mut buf = Vec::with_capacity(1024);
    let shutdown = ipc.run(&waitset, |id| {
        if id.has_event_from(&on_port) || id.has_missed_deadline(&on_port) {
            let now_ns = monotonic_ns();
            buf.clear();
            let read = read_available(port, &mut buf);
            let actions = core.on_event(SerialEvent::Chunk {
                bytes: &buf,
                now_ns,
            });
            outputs.carry_out(ipc, actions, pending);
            if let Err(e) = read {
                let error = e.to_string();
                let actions = core.on_event(SerialEvent::PortError {
                    error: &error,
                    now_ns,
                });
                outputs.carry_out(ipc, actions, pending);
            }
            if !pending.is_empty() {
                return CallbackProgression::Stop;
            }
        }
        CallbackProgression::Continue
    })?;
    Ok(shutdown)
}

/// Ticks while the port is closed, until the core asks to open it or a signal ends the loop.
fn pause(
    ipc: &Ipc,
    core: &mut SerialCore,
    outputs: &mut Outputs,
    pending: &mut VecDeque<SerialAction>,
) -> anyhow::Result<Shutdown> {
    let waitset = ipc.waitset().context("creating the WaitSet")?;
    let tick = waitset
        .attach_interval(TICK)
        .map_err(|e| anyhow::anyhow!("cannot attach the retry tick: {e:?}"))?;
    let shutdown = ipc.run(&waitset, |id| {
        if id.has_event_from(&tick) {
            let actions = core.on_event(SerialEvent::Tick {
                now_ns: monotonic_ns(),
            });
            outputs.carry_out(ipc, actions, pending);
            if !pending.is_empty() {
                return CallbackProgression::Stop;
            }
        }
        CallbackProgression::Continue
    })?;
    Ok(shutdown)
}
