//! `gamepad`: a Linux joystick (evdev) to MotionCommands, the shell around [`GamepadCore`],
//! which holds every rule (frames, republishing, stale input, link loss, the reopen back-off,
//! arming, the last stop). This file finds and opens the device, reads its bytes, waits on a
//! WaitSet, turns what wakes it into events and carries out the core's actions.
//!
//! The device is an evdev node (`/dev/input/eventN`, found through the udev links
//! `/dev/input/by-id/*-event-joystick` or by asking every event node for its capabilities) or a
//! FIFO carrying the same `struct input_event` records (a test, a replayed capture). Both are
//! read the same way: raw bytes, non-blocking, whenever the file descriptor wakes the WaitSet,
//! decoded by the core. The `evdev` crate does only the ioctls a real device answers (name,
//! capabilities, axis ranges, the state now); a FIFO answers none, so the mapping file's ranges
//! apply there. A 10 ms interval is the tick, whether or not a device is open.
//!
//! Whatever ends the process (a signal, an error, a panic that unwinds), the guard's drop gives
//! the core its shutdown, so the last command published is a stop.

use std::collections::VecDeque;
use std::fs::{File, OpenOptions};
use std::io::ErrorKind;
use std::os::fd::{AsFd, AsRawFd, BorrowedFd};
use std::os::unix::fs::{FileTypeExt, OpenOptionsExt};
use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::Context;
use evdev::PropType;
use evdev::raw_stream::RawDevice;
use hexapod_remote::gamepad::{AxisRange, GamepadMapping};
use hexapod_remote::gamepad_core::{
    DeviceSnapshot, GamepadAction, GamepadCore, GamepadEvent, TICK_NS,
};
use hexapod_remote::input_event::{RecordLayout, is_joystick};
use hexapod_types::ipc::{Ipc, Publisher, Shutdown};
use hexapod_types::time::monotonic_ns;
use hexapod_types::{MotionCommand, services};
use iceoryx2::prelude::CallbackProgression;
use nix::errno::Errno;
use nix::fcntl::{FcntlArg, OFlag, fcntl};

use crate::fdwait::Readable;

const TICK: Duration = Duration::from_nanos(TICK_NS);
/// How long the publisher stays after the last stop: a dropped publisher takes its unread
/// samples with it, and the gait (woken by the stop's notification) reads within a millisecond.
const LAST_WORD_LINGER: Duration = Duration::from_millis(100);
const BY_ID: &str = "/dev/input/by-id";
const INPUT: &str = "/dev/input";

/// An open device: an evdev node (with its ioctls) or a FIFO of records.
enum Source {
    Evdev(RawDevice),
    Fifo(File),
}

impl Source {
    fn fd(&self) -> BorrowedFd<'_> {
        match self {
            Source::Evdev(d) => d.as_fd(),
            Source::Fifo(f) => f.as_fd(),
        }
    }

    /// The ranges and the state now, for an evdev node; `None` for a FIFO.
    fn snapshot(&self) -> Option<DeviceSnapshot> {
        let Source::Evdev(dev) = self else {
            return None;
        };
        let mut snap = DeviceSnapshot::default();
        // An ioctl that fails leaves its part empty: the core falls back to the mapping file.
        if let Ok(axes) = dev.get_absinfo() {
            for (code, info) in axes {
                snap.ranges.push(AxisRange {
                    code: code.0,
                    min: info.minimum(),
                    max: info.maximum(),
                    flat: info.flat(),
                });
                snap.values.push((code.0, info.value()));
            }
        }
        if let Ok(keys) = dev.get_key_state() {
            snap.keys_down = keys.iter().map(|k| k.0).collect();
        }
        Some(snap)
    }
}

/// Why an open failed, and whether it is absence (wait for the pad) or refusal.
struct OpenError {
    text: String,
    missing: bool,
}

fn joystick(dev: &RawDevice) -> bool {
    let abs: Vec<u16> = dev
        .supported_absolute_axes()
        .map(|s| s.iter().map(|a| a.0).collect())
        .unwrap_or_default();
    let keys: Vec<u16> = dev
        .supported_keys()
        .map(|s| s.iter().map(|k| k.0).collect())
        .unwrap_or_default();
    is_joystick(
        &abs,
        &keys,
        dev.properties().contains(PropType::ACCELEROMETER),
    )
}

fn open_evdev(path: &Path) -> Result<RawDevice, OpenError> {
    let dev = RawDevice::open(path).map_err(|e| OpenError {
        // Gone between listing and opening, or unplugged: absence, not refusal.
        missing: matches!(
            e.raw_os_error().map(Errno::from_raw),
            Some(Errno::ENOENT | Errno::ENODEV | Errno::ENXIO)
        ),
        text: match e.kind() {
            ErrorKind::PermissionDenied => format!(
                "cannot open {}: permission denied (add the user to the `input` group, or run \
                 as a user who can read /dev/input)",
                path.display()
            ),
            _ => format!("cannot open {}: {e}", path.display()),
        },
    })?;
    fcntl(&dev, FcntlArg::F_SETFL(OFlag::O_NONBLOCK)).map_err(|e| OpenError {
        text: format!("cannot make {} non-blocking: {e}", path.display()),
        missing: false,
    })?;
    Ok(dev)
}

fn not_a_device(path: &Path) -> String {
    format!(
        "--device {} is neither an input device nor a FIFO (to replay a capture of raw \
         input_event records: `mkfifo pad.fifo`, `--device pad.fifo`, `cat capture > pad.fifo`)",
        path.display()
    )
}

/// Opens `path` as given on the command line: an evdev node or a FIFO.
fn open_path(path: &Path) -> Result<(Source, String), OpenError> {
    let meta = std::fs::metadata(path).map_err(|e| OpenError {
        missing: e.kind() == ErrorKind::NotFound,
        text: format!("cannot open --device {}: {e}", path.display()),
    })?;
    let kind = meta.file_type();
    if kind.is_fifo() {
        // Non-blocking: the open returns at once with no writer yet, and the WaitSet wakes when
        // one writes (or, once one has come and gone, on its hang-up: the end of the stream).
        let file = OpenOptions::new()
            .read(true)
            .custom_flags(OFlag::O_NONBLOCK.bits())
            .open(path)
            .map_err(|e| OpenError {
                missing: e.kind() == ErrorKind::NotFound,
                text: format!("cannot open FIFO {}: {e}", path.display()),
            })?;
        return Ok((Source::Fifo(file), path.display().to_string()));
    }
    if !kind.is_char_device() {
        return Err(OpenError {
            text: not_a_device(path),
            missing: false,
        });
    }
    let dev = open_evdev(path)?;
    let name = dev.name().unwrap_or("unnamed").to_string();
    if !joystick(&dev) {
        eprintln!(
            "[remote] warning: {} ({name}) does not look like a joystick (no ABS_X/ABS_Y with \
             gamepad buttons); using it as told",
            path.display()
        );
    }
    Ok((Source::Evdev(dev), format!("{name} ({})", path.display())))
}

/// The event node's number, for ordering `event2` before `event10`.
fn event_number(path: &Path) -> u32 {
    path.file_name()
        .and_then(|n| n.to_str())
        .and_then(|n| n.strip_prefix("event"))
        .and_then(|n| n.parse().ok())
        .unwrap_or(u32::MAX)
}

/// Every event node with whether it could be opened and is a joystick, in node order: the
/// udev joystick links first (they name the pad), then every `/dev/input/event*`.
fn candidates() -> Vec<PathBuf> {
    let mut by_id: Vec<PathBuf> = std::fs::read_dir(BY_ID)
        .map(|d| {
            d.filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| {
                    p.file_name()
                        .and_then(|n| n.to_str())
                        .is_some_and(|n| n.ends_with("-event-joystick"))
                })
                .collect()
        })
        .unwrap_or_default();
    by_id.sort();
    let mut nodes: Vec<PathBuf> = std::fs::read_dir(INPUT)
        .map(|d| {
            d.filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| event_number(p) != u32::MAX)
                .collect()
        })
        .unwrap_or_default();
    nodes.sort_by_key(|p| event_number(p));
    by_id.extend(nodes);
    by_id
}

/// The first joystick found, opened.
fn discover() -> Result<(Source, String), OpenError> {
    let mut refused = 0;
    for path in candidates() {
        match open_evdev(&path) {
            Ok(dev) if joystick(&dev) => {
                let name = dev.name().unwrap_or("unnamed").to_string();
                let real = std::fs::canonicalize(&path).unwrap_or(path);
                return Ok((Source::Evdev(dev), format!("{name} ({})", real.display())));
            }
            Ok(_) => {}
            Err(e) if !e.missing => refused += 1,
            Err(_) => {}
        }
    }
    Err(OpenError {
        text: if refused > 0 {
            format!(
                "no gamepad found; {refused} input devices could not be opened (permission: add \
                 the user to the `input` group)"
            )
        } else {
            "no gamepad found (no /dev/input/by-id/*-event-joystick, no joystick among \
             /dev/input/event*): plug one in"
                .to_string()
        },
        missing: true,
    })
}

/// `gamepad --list`: every input device, whether it is a joystick, the one that would be used.
pub fn list() -> anyhow::Result<()> {
    let paths = candidates();
    if paths.is_empty() {
        println!("no input devices under {INPUT}");
        return Ok(());
    }
    let mut chosen = None;
    for path in paths {
        match open_evdev(&path) {
            Ok(dev) => {
                let pad = joystick(&dev);
                let mark = if pad && chosen.is_none() {
                    chosen = Some(path.clone());
                    "  <- used by default"
                } else {
                    ""
                };
                println!(
                    "{}  {}  {}{mark}",
                    path.display(),
                    dev.name().unwrap_or("unnamed"),
                    if pad { "joystick" } else { "-" }
                );
            }
            Err(e) => println!("{}  ({})", path.display(), e.text),
        }
    }
    if chosen.is_none() {
        println!("no joystick found");
    }
    Ok(())
}

/// How a read of the device ended.
enum ReadEnd {
    /// Everything available was read; the device is still there.
    Open,
    /// The device is gone: the reason.
    Gone(String),
}

/// Reads everything the device has now, without blocking.
fn read_available(fd: BorrowedFd<'_>, buf: &mut Vec<u8>) -> ReadEnd {
    let mut chunk = [0u8; 64 * 24];
    // Bounded, so a device that never stops cannot starve the tick.
    for _ in 0..64 {
        match nix::unistd::read(fd, &mut chunk) {
            // An evdev node never reads 0 bytes; a FIFO does when its writer has gone.
            Ok(0) => return ReadEnd::Gone("end of the stream (the FIFO's writer closed)".into()),
            Ok(n) => buf.extend_from_slice(&chunk[..n]),
            Err(Errno::EAGAIN) => break,
            Err(Errno::EINTR) => {}
            Err(Errno::ENODEV) => return ReadEnd::Gone("unplugged (ENODEV)".into()),
            Err(e) => return ReadEnd::Gone(format!("read failed: {e}")),
        }
    }
    ReadEnd::Open
}

/// The core and its publisher. Dropped without the core's own end (an error, a panic), it
/// gives the core its shutdown and publishes the stop it returns.
struct Shell<'a> {
    ipc: &'a Ipc,
    core: GamepadCore,
    commands: Publisher<MotionCommand>,
    /// A command went out: someone may be reading, so the last one is given time to be read.
    published: bool,
}

impl Shell<'_> {
    fn on_event(&mut self, event: GamepadEvent<'_>, pending: &mut VecDeque<GamepadAction>) {
        let actions = self.core.on_event(event);
        self.carry_out(actions, pending);
    }

    /// Carries out what needs no device; queues the rest, in order.
    fn carry_out(&mut self, actions: Vec<GamepadAction>, pending: &mut VecDeque<GamepadAction>) {
        for action in actions {
            match action {
                GamepadAction::PublishCommand { command, origin_ns } => {
                    match self.commands.publish(command, origin_ns) {
                        Ok(_) => self.published = true,
                        Err(e) => self.ipc.fault(&format!("cannot publish command: {e}")),
                    }
                }
                GamepadAction::Notice(text) => eprintln!("[remote] {text}"),
                GamepadAction::Fault(text) => self.ipc.fault(&text),
                other => pending.push_back(other),
            }
        }
    }
}

impl Drop for Shell<'_> {
    fn drop(&mut self) {
        let actions = self.core.on_event(GamepadEvent::Shutdown {
            now_ns: monotonic_ns(),
        });
        let mut ignored = VecDeque::new();
        self.carry_out(actions, &mut ignored);
        if self.published {
            std::thread::sleep(LAST_WORD_LINGER);
        }
    }
}

/// Refuses a `--device` that exists but can never be a pad (a regular file, a directory), before
/// anything is published: a mistake on the command line, one line.
pub fn check_device(device: Option<&Path>) -> anyhow::Result<()> {
    if let Some(path) = device
        && let Ok(meta) = std::fs::metadata(path)
    {
        let kind = meta.file_type();
        if !kind.is_fifo() && !kind.is_char_device() {
            return Err(anyhow::anyhow!("{}", not_a_device(path)));
        }
    }
    Ok(())
}

pub fn run(ipc: &Ipc, device: Option<&Path>, mapping: GamepadMapping) -> anyhow::Result<()> {
    let commands = ipc
        .publisher(services::MOTION_COMMAND)
        .with_context(|| format!("opening the publisher of {}", services::MOTION_COMMAND))?;
    eprintln!(
        "[remote] gamepad {}, domain `{}`; {}; max {:.3} m/s, {:.2} rad/s, {:.3} m/s height, stale after {} ms",
        device.map_or_else(
            || "(the first joystick found)".to_string(),
            |p| p.display().to_string()
        ),
        ipc.domain(),
        mapping.describe(),
        mapping.max_speed_m_s,
        mapping.max_yaw_rate_rad_s,
        mapping.height_rate_m_s,
        mapping.stale_ms
    );
    let mut core = GamepadCore::new(mapping, RecordLayout::native());
    let mut pending: VecDeque<GamepadAction> = core.start().into();
    let mut shell = Shell {
        ipc,
        core,
        commands,
        published: false,
    };
    let mut source: Option<Source> = None;
    let mut open_error: Option<String> = None;
    loop {
        while let Some(action) = pending.pop_front() {
            let now_ns = monotonic_ns();
            match action {
                GamepadAction::OpenDevice => {
                    let opened = match device {
                        Some(path) => open_path(path),
                        None => discover(),
                    };
                    match opened {
                        Ok((src, name)) => {
                            let snapshot = src.snapshot();
                            source = Some(src);
                            shell.on_event(
                                GamepadEvent::Opened {
                                    name: &name,
                                    snapshot: snapshot.as_ref(),
                                    now_ns,
                                },
                                &mut pending,
                            );
                        }
                        Err(e) => {
                            shell.on_event(
                                GamepadEvent::OpenFailed {
                                    error: &e.text,
                                    missing: e.missing,
                                    now_ns,
                                },
                                &mut pending,
                            );
                            open_error = Some(e.text);
                        }
                    }
                }
                GamepadAction::CloseDevice => source = None,
                GamepadAction::Resync => {
                    let snapshot = source.as_ref().and_then(Source::snapshot);
                    shell.on_event(
                        GamepadEvent::Resynced {
                            snapshot: snapshot.as_ref(),
                            now_ns,
                        },
                        &mut pending,
                    );
                }
                GamepadAction::GiveUp => {
                    return Err(anyhow::anyhow!(
                        "{}",
                        open_error
                            .take()
                            .unwrap_or_else(|| "cannot open the gamepad".into())
                    ));
                }
                GamepadAction::Exit => return Ok(()),
                other => shell.carry_out(vec![other], &mut pending),
            }
        }
        let shutdown = wait(ipc, source.as_ref(), &mut shell, &mut pending)?;
        if shutdown != Shutdown::Stopped {
            shell.on_event(
                GamepadEvent::Shutdown {
                    now_ns: monotonic_ns(),
                },
                &mut pending,
            );
        }
    }
}

/// Waits on the device (if open) and the tick until the core asks for a device action or a
/// signal ends the loop.
fn wait(
    ipc: &Ipc,
    source: Option<&Source>,
    shell: &mut Shell<'_>,
    pending: &mut VecDeque<GamepadAction>,
) -> anyhow::Result<Shutdown> {
    let waitset = ipc.waitset().context("creating the WaitSet")?;
    let tick = waitset
        .attach_interval(TICK)
        .map_err(|e| anyhow::anyhow!("cannot attach the tick: {e:?}"))?;
    let readable = match source {
        Some(s) => Some(
            Readable::new(s.fd().as_raw_fd())
                .context("the device has no usable file descriptor")?,
        ),
        None => None,
    };
    let on_device = match &readable {
        Some(r) => Some(
            waitset
                .attach_notification(r)
                .map_err(|e| anyhow::anyhow!("cannot wait on the device: {e:?}"))?,
        ),
        None => None,
    };
    let mut buf = Vec::with_capacity(4096);
    let shutdown = ipc.run(&waitset, |id| {
        let now_ns = monotonic_ns();
        if let (Some(src), Some(guard)) = (source, &on_device)
            && id.has_event_from(guard)
        {
            buf.clear();
            let end = read_available(src.fd(), &mut buf);
            shell.on_event(
                GamepadEvent::Bytes {
                    bytes: &buf,
                    now_ns,
                },
                pending,
            );
            if let ReadEnd::Gone(error) = end {
                shell.on_event(
                    GamepadEvent::DeviceGone {
                        error: &error,
                        now_ns,
                    },
                    pending,
                );
            }
        }
        if pending.is_empty() && id.has_event_from(&tick) {
            shell.on_event(GamepadEvent::Tick { now_ns }, pending);
        }
        if pending.is_empty() {
            CallbackProgression::Continue
        } else {
            CallbackProgression::Stop
        }
    })?;
    Ok(shutdown)
}
