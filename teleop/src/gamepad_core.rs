//! The event core of `hexapod-remote gamepad`: a Linux joystick's input events in, motion
//! commands and device actions out. No clock, no device: every event carries its time.
//!
//! It exists so that the stops a gamepad needs are unit tested here, as the Commander's are in
//! `hexapod_remote::serial_core`, and not only through a FIFO in a process test. The binary
//! opens the device (an evdev node, or a FIFO of the same records), reads its bytes without
//! blocking, turns WaitSet wake-ups into [`GamepadEvent`]s and carries out the
//! [`GamepadAction`]s.
//!
//! Rules:
//! - **frames**: evdev events take effect together at their `SYN_REPORT` (the kernel's unit of a
//!   consistent device state); after a `SYN_DROPPED` (the kernel's buffer overflowed) everything
//!   up to the next `SYN_REPORT` is dropped, the axes go to rest and the buttons are released
//!   (a stop, not a guess), and the core asks the binary for the device's state again
//!   ([`GamepadAction::Resync`]);
//! - **republish**: a command goes out on change, no sooner than [`MIN_GAP_NS`] after the last
//!   (a pad reports a few hundred times a second; a stop is never held back), and at least
//!   every [`REPEAT_NS`]; with the binary's tick every [`TICK_NS`] the gap is at most 100 ms
//!   (>= 10 Hz, as the gait's stale-command rule needs);
//! - **stale input**: evdev reports only changes and sends no heartbeat, so silence is normal
//!   for a pad at rest. Silence while a walking input (the left stick, the right stick's yaw) is
//!   deflected, for longer than the mapping's `stale_ms` (1 s by default), is what a wireless
//!   pad out of range looks like (the driver keeps the last state until the link's supervision
//!   timeout, seconds later): the command becomes the stop until the next input event. A thumb
//!   on a stick makes events all the time; a stick held dead still (at its stop, where the
//!   reading saturates) for the whole `stale_ms` stops too, and any movement resumes. The
//!   triggers alone (height) are not subject to it: the gait bounds the height;
//! - **link loss**: a read error, `ENODEV` (unplugged) or the end of a FIFO's stream is link
//!   loss: the stop at once (keeping the selected mode), repeated at >= 10 Hz while the pad is
//!   gone; the device is asked for again at once, then after a back-off of 250 ms doubling up to
//!   2 s (hot-plug: the pad comes back when it is plugged in again), each distinct open error
//!   reported once. A first open that fails because the device is not there (no pad yet) waits
//!   the same way; one that fails otherwise (no permission, not an input device) is a
//!   configuration error: the core gives up;
//! - **arming**: when a device opens, its sticks and triggers must be seen at rest once before
//!   they drive (a pad plugged in with a stick pushed, or a stuck stick, does not walk off);
//!   the stop button's latch lets go the same way;
//! - **buttons**: a mode, sit or stop button acts on its press (not while held, not on
//!   autorepeat); a button held when the device opens is not a press;
//! - **shutdown**: one last stop that keeps the mode, whatever ended the process.

use hexapod_types::{GaitMode, MotionCommand, link};

use crate::gamepad::{
    AxisRange, GamepadMapping, PadButton, PadInputs, RangeSource, ResolvedAxis, Role, with_mode,
};
use crate::gate::CommandGate;
use crate::input_event::{
    ABS_NAMES, EV_ABS, EV_KEY, EV_SYN, InputEvent, RecordDecoder, RecordLayout, SYN_DROPPED,
    SYN_REPORT, code_name,
};
use crate::sticks::Selection;

use crate::reopen::{Failed, Reopen};
pub use crate::reopen::{REOPEN_FIRST_NS, REOPEN_MAX_NS, REPEAT_NS, TICK_NS};

/// Changes go out no sooner than this after the last command (at most 100 a second).
pub const MIN_GAP_NS: u64 = 10_000_000;

/// What the binary could read from a real device by ioctl: its axes' ranges and the state now.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DeviceSnapshot {
    /// The driver's range of each absolute axis it has.
    pub ranges: Vec<AxisRange>,
    /// The value of each absolute axis now.
    pub values: Vec<(u16, i32)>,
    /// The buttons held now.
    pub keys_down: Vec<u16>,
}

/// Something that happened, with its time (ns, monotonic).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GamepadEvent<'a> {
    /// The device was opened. `snapshot` is `None` when it cannot be asked (a FIFO): the mapping
    /// file's ranges apply and the link counts as up from the first record.
    Opened {
        /// The device's name, for messages.
        name: &'a str,
        /// Its ranges and state, from the ioctls.
        snapshot: Option<&'a DeviceSnapshot>,
        /// When.
        now_ns: u64,
    },
    /// Opening failed for the reason given (one line). `missing` when there is no device to
    /// open (the path does not exist, no joystick found): the pad is not plugged in yet.
    OpenFailed {
        /// What the open said.
        error: &'a str,
        /// Nothing there (as opposed to refused).
        missing: bool,
        /// When.
        now_ns: u64,
    },
    /// Bytes read from the device (raw `struct input_event` records, any split).
    Bytes {
        /// The bytes.
        bytes: &'a [u8],
        /// When they were read.
        now_ns: u64,
    },
    /// The answer to [`GamepadAction::Resync`]: the state now, or `None` if it cannot be read.
    Resynced {
        /// The state.
        snapshot: Option<&'a DeviceSnapshot>,
        /// When.
        now_ns: u64,
    },
    /// Time passed (the binary's tick).
    Tick {
        /// Now.
        now_ns: u64,
    },
    /// Reading failed (ENODEV: unplugged; any other error) or the stream ended: the pad is gone.
    DeviceGone {
        /// What the read said.
        error: &'a str,
        /// When.
        now_ns: u64,
    },
    /// SIGINT or SIGTERM, an error or a panic in the binary: end.
    Shutdown {
        /// When.
        now_ns: u64,
    },
}

/// What the binary does, in order.
#[derive(Debug, Clone, PartialEq)]
pub enum GamepadAction {
    /// Publish on `hexapod/motion/command` with this origin stamp.
    PublishCommand {
        /// The command (header left for the publisher).
        command: MotionCommand,
        /// The latest input's arrival while the pad is live; now otherwise.
        origin_ns: u64,
    },
    /// Open the device now and report [`GamepadEvent::Opened`] or [`GamepadEvent::OpenFailed`].
    OpenDevice,
    /// Close the device (stop waiting on it).
    CloseDevice,
    /// Read the device's state again and report [`GamepadEvent::Resynced`].
    Resync,
    /// A line for the operator (stderr).
    Notice(String),
    /// A fault for the diagnostics (and stderr).
    Fault(String),
    /// A first open failed for a reason other than absence: a configuration error. End with it.
    GiveUp,
    /// Shutdown is complete: end cleanly.
    Exit,
}

/// Why the command is held at the stop while the pad is live.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Hold {
    /// Until every stick and trigger is seen at rest (after an open, or the stop's release).
    Arming,
    /// The stop button latched it.
    StopButton,
}

/// The `gamepad` subcommand's state.
#[derive(Debug, Clone)]
pub struct GamepadCore {
    mapping: GamepadMapping,
    axes: [ResolvedAxis; 5],
    decoder: RecordDecoder,
    gate: CommandGate,
    /// Raw values per role as of the last SYN_REPORT, and those waiting for the next.
    raw: [i32; 5],
    pending_raw: [Option<i32>; 5],
    pending_keys: Vec<(u16, bool)>,
    /// Mapped buttons held as of the last SYN_REPORT.
    held: Vec<u16>,
    dropping: bool,
    mode: u8,
    sit: bool,
    selection: Selection,
    hold: Option<Hold>,
    link: u8,
    last_link: u8,
    last_input_ns: u64,
    stale: bool,
    device: Reopen,
    last_command: MotionCommand,
    done: bool,
}

impl GamepadCore {
    /// The core with `mapping`, reading records of `layout` ([`RecordLayout::native`] in the
    /// binary). The first action is [`GamepadAction::OpenDevice`], from [`GamepadCore::start`].
    pub fn new(mapping: GamepadMapping, layout: RecordLayout) -> Self {
        let axes = Role::ALL.map(|r| ResolvedAxis::resolve(r, mapping.axis(r), &[]));
        Self {
            raw: axes.map(|a| a.rest()),
            axes,
            mapping,
            decoder: RecordDecoder::new(layout),
            gate: CommandGate::with_min_gap(REPEAT_NS, MIN_GAP_NS),
            pending_raw: [None; 5],
            pending_keys: Vec::new(),
            held: Vec::new(),
            dropping: false,
            mode: 0,
            sit: false,
            selection: Selection::default(),
            hold: None,
            link: link::WAITING,
            last_link: link::WAITING,
            last_input_ns: 0,
            stale: false,
            device: Reopen::new(),
            last_command: MotionCommand::stop(),
            done: false,
        }
    }

    /// The first actions: open the device.
    pub fn start(&mut self) -> Vec<GamepadAction> {
        self.device.start();
        vec![GamepadAction::OpenDevice]
    }

    /// The link status (see `hexapod_types::link`): OK while a device is open and live.
    pub fn link(&self) -> u8 {
        self.link
    }

    /// True while the device is open (the binary waits on it then, on its tick otherwise).
    pub fn device_open(&self) -> bool {
        self.device.is_open()
    }

    /// When the next reopen is due, while the device is closed after a failed open.
    pub fn reopen_at_ns(&self) -> Option<u64> {
        self.device.reopen_at_ns()
    }

    /// The hold in force, if any.
    pub fn hold(&self) -> Option<Hold> {
        self.hold
    }

    /// The axes with their ranges as resolved at the last open.
    pub fn axes(&self) -> &[ResolvedAxis; 5] {
        &self.axes
    }

    /// The command last computed (header default).
    pub fn command(&self) -> MotionCommand {
        self.last_command
    }

    /// The inputs as of the last `SYN_REPORT`, scaled.
    pub fn inputs(&self) -> PadInputs {
        let mut inputs = PadInputs::default();
        for role in Role::ALL {
            inputs.axes[role.index()] = self.axes[role.index()].normalise(self.raw[role.index()]);
        }
        for code in &self.held {
            match self.mapping.action(*code) {
                Some(PadButton::Up) => inputs.up_held = true,
                Some(PadButton::Down) => inputs.down_held = true,
                _ => {}
            }
        }
        inputs
    }

    /// Handles one event; returns what to do, in order. After [`GamepadAction::Exit`] or
    /// [`GamepadAction::GiveUp`] every event gives nothing.
    pub fn on_event(&mut self, event: GamepadEvent<'_>) -> Vec<GamepadAction> {
        let mut out = Vec::new();
        if self.done {
            return out;
        }
        match event {
            GamepadEvent::Opened {
                name,
                snapshot,
                now_ns,
            } => {
                self.device.opened();
                self.opened(&mut out, name, snapshot, now_ns);
                self.publish(&mut out, now_ns);
            }
            GamepadEvent::OpenFailed {
                error,
                missing,
                now_ns,
            } => {
                match self.device.failed(error, missing, now_ns) {
                    Failed::GiveUp => {
                        self.done = true;
                        out.push(GamepadAction::GiveUp);
                        return out;
                    }
                    Failed::Retry { fault } => out.extend(fault.map(GamepadAction::Fault)),
                }
                self.publish(&mut out, now_ns);
            }
            GamepadEvent::Bytes { bytes, now_ns } => {
                let mut events = Vec::new();
                self.decoder.feed(bytes, |e| events.push(e));
                if !events.is_empty() {
                    self.last_input_ns = now_ns;
                    if self.link != link::OK {
                        self.link = link::OK;
                    }
                }
                for e in events {
                    self.input(&mut out, e);
                }
                self.publish(&mut out, now_ns);
            }
            GamepadEvent::Resynced { snapshot, now_ns } => {
                match snapshot {
                    Some(s) => {
                        self.take_state(s);
                        out.push(GamepadAction::Notice(
                            "events were lost (SYN_DROPPED): state read again from the device"
                                .into(),
                        ));
                    }
                    None => out.push(GamepadAction::Notice(
                        "events were lost (SYN_DROPPED) and the device cannot be asked: sticks at \
                         rest, buttons released until they move"
                            .into(),
                    )),
                }
                self.publish(&mut out, now_ns);
            }
            GamepadEvent::Tick { now_ns } => {
                self.publish(&mut out, now_ns);
                if self.device.due(now_ns) {
                    out.push(GamepadAction::OpenDevice);
                }
            }
            GamepadEvent::DeviceGone { error, now_ns } => {
                out.push(GamepadAction::Fault(format!(
                    "gamepad lost: {error}; commanding stop"
                )));
                self.link = link::LOST;
                self.go_to_rest();
                self.decoder.reset();
                self.publish(&mut out, now_ns);
                out.push(GamepadAction::CloseDevice);
                self.device.lost();
                out.push(GamepadAction::OpenDevice);
            }
            GamepadEvent::Shutdown { now_ns } => {
                let command = self.stop();
                self.last_command = command;
                out.push(GamepadAction::PublishCommand {
                    command,
                    origin_ns: now_ns,
                });
                out.push(GamepadAction::Notice(format!(
                    "stopped (last mode {})",
                    GaitMode::wire_name(command.mode)
                )));
                self.done = true;
                out.push(GamepadAction::Exit);
            }
        }
        out
    }

    fn opened(
        &mut self,
        out: &mut Vec<GamepadAction>,
        name: &str,
        snapshot: Option<&DeviceSnapshot>,
        now_ns: u64,
    ) {
        let ranges = snapshot.map_or(&[][..], |s| &s.ranges[..]);
        self.axes = Role::ALL.map(|r| ResolvedAxis::resolve(r, self.mapping.axis(r), ranges));
        self.go_to_rest();
        self.decoder.reset();
        self.hold = Some(Hold::Arming);
        let described: Vec<String> = self
            .axes
            .iter()
            .filter_map(|a| {
                a.code.map(|c| {
                    format!(
                        "{} {} {}..{}{} dead band {:.0} %",
                        a.role.name(),
                        code_name(c, ABS_NAMES),
                        a.min,
                        a.max,
                        match a.source {
                            RangeSource::Device => "",
                            RangeSource::FileFallback => " (mapping file)",
                            RangeSource::File => " (mapping file, range = \"file\")",
                        },
                        a.dead_band * 100.0
                    )
                })
            })
            .collect();
        out.push(GamepadAction::Notice(format!(
            "gamepad `{name}` open; {}",
            described.join(", ")
        )));
        match snapshot {
            Some(s) => {
                self.take_state(s);
                self.link = link::OK;
                self.last_input_ns = now_ns;
                if self
                    .axes
                    .iter()
                    .any(|a| a.code.is_some() && a.source == RangeSource::FileFallback)
                {
                    out.push(GamepadAction::Notice(
                        "the device has no range for some mapped axes: the mapping file's apply"
                            .into(),
                    ));
                }
            }
            None => out.push(GamepadAction::Notice(
                "not an evdev device (a FIFO): its axis ranges cannot be asked, the mapping \
                 file's apply; live from the first event"
                    .into(),
            )),
        }
    }

    /// Axes at rest, no button held, nothing pending (a closed device, lost events).
    fn go_to_rest(&mut self) {
        self.raw = self.axes.map(|a| a.rest());
        self.pending_raw = [None; 5];
        self.pending_keys.clear();
        self.held.clear();
        self.dropping = false;
    }

    /// The device's state as read by ioctl: values and held buttons, no press.
    fn take_state(&mut self, s: &DeviceSnapshot) {
        for role in Role::ALL {
            let a = &self.axes[role.index()];
            if let Some((_, v)) = s.values.iter().find(|(c, _)| Some(*c) == a.code) {
                self.raw[role.index()] = *v;
            }
        }
        self.held = s
            .keys_down
            .iter()
            .copied()
            .filter(|c| self.mapping.action(*c).is_some())
            .collect();
        self.pending_raw = [None; 5];
        self.pending_keys.clear();
        self.dropping = false;
    }

    fn input(&mut self, out: &mut Vec<GamepadAction>, e: InputEvent) {
        match (e.kind, e.code) {
            (EV_SYN, SYN_DROPPED) => {
                self.go_to_rest();
                self.dropping = true;
            }
            (EV_SYN, SYN_REPORT) if self.dropping => {
                self.dropping = false;
                out.push(GamepadAction::Resync);
            }
            (EV_SYN, SYN_REPORT) => self.commit(out),
            _ if self.dropping => {}
            (EV_ABS, code) => {
                for role in Role::ALL {
                    if self.axes[role.index()].code == Some(code) {
                        self.pending_raw[role.index()] = Some(e.value);
                    }
                }
            }
            (EV_KEY, code) if self.mapping.action(code).is_some() => {
                self.pending_keys.push((code, e.value != 0));
            }
            _ => {}
        }
    }

    /// A `SYN_REPORT`: the pending values take effect, and buttons newly down act.
    fn commit(&mut self, out: &mut Vec<GamepadAction>) {
        for (raw, pending) in self.raw.iter_mut().zip(self.pending_raw.iter_mut()) {
            if let Some(v) = pending.take() {
                *raw = v;
            }
        }
        // Seen at rest in any frame, not only in the last of a read: a read often carries
        // several frames.
        if self.link == link::OK && self.hold == Some(Hold::Arming) && !self.inputs().active() {
            self.hold = None;
        }
        let keys = std::mem::take(&mut self.pending_keys);
        for (code, down) in keys {
            let was_down = self.held.contains(&code);
            if down && !was_down {
                self.held.push(code);
                if let Some(action) = self.mapping.action(code) {
                    self.press(out, action);
                }
            } else if !down {
                self.held.retain(|c| *c != code);
            }
        }
    }

    fn press(&mut self, out: &mut Vec<GamepadAction>, action: PadButton) {
        if let Some(mode) = action.mode() {
            self.mode = mode as u8;
            self.sit = false;
            out.push(GamepadAction::Notice(format!("mode {}", mode.name())));
            return;
        }
        match action {
            PadButton::ControlMode => {
                let c = self.selection.cycle_control();
                out.push(GamepadAction::Notice(format!("sticks: {}", c.name())));
            }
            PadButton::NextGait => {
                out.push(GamepadAction::Notice(self.selection.next_gait_or_leg()));
            }
            PadButton::Sit => {
                self.sit = !self.sit;
                out.push(GamepadAction::Notice(
                    if self.sit { "sit" } else { "stand" }.into(),
                ));
            }
            PadButton::Stop => {
                self.hold = match self.hold {
                    Some(Hold::StopButton) => {
                        out.push(GamepadAction::Notice(
                            "stop released: drives once the sticks and triggers are at rest".into(),
                        ));
                        Some(Hold::Arming)
                    }
                    _ => {
                        out.push(GamepadAction::Notice(
                            "stop (the stop button again releases it)".into(),
                        ));
                        Some(Hold::StopButton)
                    }
                };
            }
            _ => {}
        }
    }

    /// The stop with the selected mode.
    fn stop(&self) -> MotionCommand {
        MotionCommand {
            mode: self.mode,
            gait: self.selection.gait,
            ..MotionCommand::stop()
        }
    }

    /// The command now, and what changed about the link, the hold and staleness.
    fn evaluate(&mut self, out: &mut Vec<GamepadAction>, now_ns: u64) -> MotionCommand {
        let inputs = self.inputs();
        if self.link == link::OK && self.hold == Some(Hold::Arming) && !inputs.active() {
            self.hold = None;
        }
        let stale_ns = u64::from(self.mapping.stale_ms) * 1_000_000;
        let stale = self.link == link::OK
            && self.hold.is_none()
            && inputs.walking()
            && now_ns.saturating_sub(self.last_input_ns) > stale_ns;
        if stale && !self.stale {
            out.push(GamepadAction::Fault(format!(
                "no input from the gamepad for {} ms with a stick deflected: commanding stop until \
                 it moves",
                self.mapping.stale_ms
            )));
        }
        self.stale = stale;
        if self.link != link::OK || self.hold.is_some() || stale {
            self.stop()
        } else {
            with_mode(
                inputs.command(&self.mapping, &self.selection),
                self.mode,
                self.sit,
            )
        }
    }

    fn publish(&mut self, out: &mut Vec<GamepadAction>, now_ns: u64) {
        let command = self.evaluate(out, now_ns);
        self.last_command = command;
        if self.link != self.last_link {
            out.push(GamepadAction::Notice(format!(
                "gamepad link {}",
                match self.link {
                    link::OK => "OK",
                    link::LOST => "LOST: commanding stop",
                    _ => "WAITING for the first event",
                }
            )));
            self.last_link = self.link;
        }
        let origin_ns = if self.link == link::OK && !self.stale && self.last_input_ns > 0 {
            self.last_input_ns
        } else {
            now_ns
        };
        if self.gate.due(&command, now_ns) {
            out.push(GamepadAction::PublishCommand { command, origin_ns });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::input_event::{EV_MSC, InputEvent as Ev};
    use hexapod_types::motion_flags;

    const MS: u64 = 1_000_000;
    const LAYOUT: RecordLayout = RecordLayout::Time32;
    const ABS_X: u16 = 0x00;
    const ABS_Y: u16 = 0x01;
    const ABS_Z: u16 = 0x02;
    const ABS_RX: u16 = 0x03;
    const ABS_RZ: u16 = 0x05;
    const BTN_SOUTH: u16 = 0x130;
    const BTN_EAST: u16 = 0x131;
    const BTN_NORTH: u16 = 0x133;
    const BTN_WEST: u16 = 0x134;
    const BTN_TL: u16 = 0x136;
    const BTN_TR: u16 = 0x137;
    const BTN_SELECT: u16 = 0x13a;

    fn commands(actions: &[GamepadAction]) -> Vec<(MotionCommand, u64)> {
        actions
            .iter()
            .filter_map(|a| match a {
                GamepadAction::PublishCommand { command, origin_ns } => {
                    Some((*command, *origin_ns))
                }
                _ => None,
            })
            .collect()
    }

    fn faults(actions: &[GamepadAction]) -> Vec<String> {
        actions
            .iter()
            .filter_map(|a| match a {
                GamepadAction::Fault(f) => Some(f.clone()),
                _ => None,
            })
            .collect()
    }

    /// The Xbox pad's driver ranges (xpad): sticks -32768..32767, triggers 0..255 (the
    /// default dead bands are larger than its `flat`).
    fn xpad() -> DeviceSnapshot {
        let stick = |code| AxisRange {
            code,
            min: -32768,
            max: 32767,
            flat: 128,
        };
        let trigger = |code| AxisRange {
            code,
            min: 0,
            max: 255,
            flat: 0,
        };
        DeviceSnapshot {
            ranges: vec![
                stick(ABS_X),
                stick(ABS_Y),
                trigger(ABS_Z),
                stick(ABS_RX),
                stick(0x04),
                trigger(ABS_RZ),
            ],
            values: vec![
                (ABS_X, 0),
                (ABS_Y, -1),
                (ABS_Z, 0),
                (ABS_RX, 12),
                (ABS_RZ, 0),
            ],
            keys_down: vec![],
        }
    }

    fn core_with(mapping: GamepadMapping) -> GamepadCore {
        let mut core = GamepadCore::new(mapping, LAYOUT);
        assert_eq!(core.start(), vec![GamepadAction::OpenDevice]);
        core
    }

    /// A core whose Xbox pad opened at `now_ns`, at rest.
    fn opened(now_ns: u64) -> GamepadCore {
        let mut core = core_with(GamepadMapping::default());
        let snap = xpad();
        let out = core.on_event(GamepadEvent::Opened {
            name: "Xbox 360 pad",
            snapshot: Some(&snap),
            now_ns,
        });
        assert!(core.device_open() && core.link() == link::OK);
        assert_eq!(core.hold(), None, "at rest: armed at once");
        let c = commands(&out);
        assert_eq!(c.len(), 1, "{out:?}");
        assert!(!c[0].0.is_stop() && c[0].0.velocity_m_s == [0.0; 2]);
        core
    }

    /// One frame: the events and their SYN_REPORT, as bytes.
    fn frame(events: &[Ev]) -> Vec<u8> {
        let mut all = events.to_vec();
        all.push(Ev::syn());
        LAYOUT.encode_all(&all)
    }

    fn send(core: &mut GamepadCore, events: &[Ev], now_ns: u64) -> Vec<GamepadAction> {
        core.on_event(GamepadEvent::Bytes {
            bytes: &frame(events),
            now_ns,
        })
    }

    fn press(core: &mut GamepadCore, code: u16, now_ns: u64) -> Vec<GamepadAction> {
        let mut out = send(core, &[Ev::key(code, true)], now_ns);
        out.extend(send(core, &[Ev::key(code, false)], now_ns + 20 * MS));
        out
    }

    #[test]
    fn events_take_effect_at_their_syn_report_not_before() {
        let mut core = opened(0);
        let half = LAYOUT.encode(Ev::abs(ABS_Y, -32768));
        let out = core.on_event(GamepadEvent::Bytes {
            bytes: &half,
            now_ns: 10 * MS,
        });
        assert!(commands(&out).is_empty(), "no SYN_REPORT yet: {out:?}");
        assert_eq!(core.command().velocity_m_s, [0.0; 2]);
        let out = core.on_event(GamepadEvent::Bytes {
            bytes: &LAYOUT.encode(Ev::syn()),
            now_ns: 20 * MS,
        });
        let (c, origin) = commands(&out)[0];
        assert_eq!(c.velocity_m_s, [0.1, 0.0], "stick up: full speed forward");
        assert_eq!(origin, 20 * MS, "the origin is the input's arrival");
        // Scan codes, unknown types and unmapped axes change nothing.
        let out = send(
            &mut core,
            &[
                Ev::new(EV_MSC, 4, 0x90001),
                Ev::abs(0x04, 32767),
                Ev::new(0x15, 0, 1),
            ],
            40 * MS,
        );
        assert!(commands(&out).is_empty(), "{out:?}");
    }

    /// Every Xbox stick value from -32768 to 32767, sent as a frame on each of the three
    /// walking roles in turn: the command is the mapping's, exactly 0 inside the dead band and
    /// never past the limits, and every role has its sign (up forward, left left, left turn).
    #[test]
    fn every_stick_value_on_every_role_gives_the_mappings_command() {
        let m = GamepadMapping::default();
        for (code, role) in [
            (ABS_Y, Role::Forward),
            (ABS_X, Role::Left),
            (ABS_RX, Role::Yaw),
        ] {
            let mut core = opened(0);
            let axis = core.axes()[role.index()];
            let mut t = 0;
            for v in -32768..=32767i32 {
                t += MIN_GAP_NS;
                send(&mut core, &[Ev::abs(code, v)], t);
                let c = core.command();
                let want = axis.normalise(v);
                let got = match role {
                    Role::Forward => c.velocity_m_s[0] / m.max_speed_m_s,
                    Role::Left => c.velocity_m_s[1] / m.max_speed_m_s,
                    _ => c.yaw_rate_rad_s / m.max_yaw_rate_rad_s,
                };
                assert!((got - want).abs() < 1e-12, "{role:?} {v}: {got} vs {want}");
                assert!(!c.is_stop());
                // Stick left / up is negative on evdev: forward, left, a left turn.
                if v < -4916 {
                    assert!(got > 0.0, "{role:?} {v}");
                } else if v > 4915 {
                    assert!(got < 0.0, "{role:?} {v}");
                }
            }
        }
    }

    /// Every trigger value 0..=255 on both triggers: up raises, down lowers, at rest nothing,
    /// both fully pulled cancel.
    #[test]
    fn every_trigger_value_moves_the_body_by_its_pull() {
        let mut core = opened(0);
        let mut t = 0;
        for (code, sign) in [(ABS_RZ, 1.0), (ABS_Z, -1.0)] {
            for v in 0..=255 {
                t += MIN_GAP_NS;
                send(&mut core, &[Ev::abs(code, v)], t);
                let h = core.command().height_rate_m_s;
                if v <= 25 {
                    assert_eq!(h, 0.0, "{code} {v}: inside the dead band");
                } else {
                    assert!(h * sign > 0.0 && h.abs() <= 0.02, "{code} {v}: {h}");
                }
            }
            assert_eq!(core.command().height_rate_m_s, sign * 0.02);
            t += MIN_GAP_NS;
            send(&mut core, &[Ev::abs(code, 0)], t);
        }
        send(
            &mut core,
            &[Ev::abs(ABS_Z, 255), Ev::abs(ABS_RZ, 255)],
            t + MIN_GAP_NS,
        );
        assert_eq!(core.command().height_rate_m_s, 0.0);
    }

    /// Every default button: its press does what the mapping says, holding it does nothing more,
    /// its autorepeat (value 2) is not a press, and any other button code does nothing.
    #[test]
    fn every_button_acts_on_its_press() {
        let mut t = 100 * MS;
        let mut core = opened(0);
        for (code, mode) in [
            (BTN_WEST, GaitMode::Combined),
            (BTN_TL, GaitMode::BalanceStand),
            (BTN_TR, GaitMode::BalanceWalk),
        ] {
            t += 100 * MS;
            press(&mut core, code, t);
            let c = core.command();
            assert_eq!(c.mode, mode as u8, "{code:#x}");
            assert!(!c.is_stop() && c.flags == 0);
        }
        // Sit toggles on each press, not while held or repeated; a mode press stands it up.
        t += 100 * MS;
        send(&mut core, &[Ev::key(BTN_SELECT, true)], t);
        assert_eq!(core.command().flags, motion_flags::SIT);
        send(&mut core, &[Ev::new(EV_KEY, BTN_SELECT, 2)], t + 30 * MS);
        send(&mut core, &[Ev::new(EV_KEY, BTN_SELECT, 2)], t + 60 * MS);
        assert_eq!(core.command().flags, motion_flags::SIT, "autorepeat");
        send(&mut core, &[Ev::key(BTN_SELECT, false)], t + 90 * MS);
        press(&mut core, BTN_SELECT, t + 200 * MS);
        assert_eq!(core.command().flags, 0);
        press(&mut core, BTN_SELECT, t + 300 * MS);
        press(&mut core, BTN_TL, t + 400 * MS);
        assert_eq!((core.command().flags, core.command().mode), (0, 6));
        // The mode button cycles what the sticks do, the gait button the gaits (the stick
        // forward walks, then shifts the body, then tips it, then moves LF's foot)
        t += 1000 * MS;
        press(&mut core, BTN_WEST, t);
        send(&mut core, &[Ev::abs(ABS_Y, -32768)], t + 50 * MS);
        assert!(core.command().velocity_m_s[0] > 0.09);
        press(&mut core, BTN_SOUTH, t + 100 * MS);
        let c = core.command();
        assert_eq!(c.velocity_m_s, [0.0; 2]);
        assert!(c.body_offset_m[0] > 0.03, "{c:?}");
        press(&mut core, BTN_SOUTH, t + 200 * MS);
        let c = core.command();
        assert_eq!(c.body_offset_m, [0.0; 2]);
        assert!(c.body_rpy_rad[1] > 0.1, "{c:?}");
        press(&mut core, BTN_SOUTH, t + 300 * MS);
        let c = core.command();
        assert_eq!((c.single_leg, c.body_rpy_rad), (1, [0.0; 3]));
        assert!(c.foot_offset_m[0] > 0.04, "{c:?}");
        press(&mut core, BTN_NORTH, t + 400 * MS);
        assert_eq!(
            core.command().single_leg,
            2,
            "the gait button picks the next leg"
        );
        press(&mut core, BTN_SOUTH, t + 500 * MS);
        press(&mut core, BTN_NORTH, t + 600 * MS);
        let c = core.command();
        assert_eq!(
            (c.single_leg, c.gait),
            (0, hexapod_types::GaitChoice::Tripod as u8)
        );
        assert!(c.velocity_m_s[0] > 0.09, "walking again");
        send(&mut core, &[Ev::abs(ABS_Y, 0)], t + 700 * MS);
        // Every other code from BTN_TRIGGER to BTN_THUMBR and a d-pad button: nothing.
        let before = core.command();
        t += 1000 * MS;
        for code in (0x120..=0x13e).chain([0x220, 0x2c0]) {
            if GamepadMapping::default().action(code).is_some() {
                continue;
            }
            t += 100 * MS;
            press(&mut core, code, t);
            assert_eq!(core.command(), before, "{code:#x}");
        }
        assert_eq!(core.hold(), None);
    }

    #[test]
    fn the_stop_button_latches_and_lets_go_only_with_the_sticks_at_rest() {
        let mut core = opened(0);
        press(&mut core, BTN_TL, 10 * MS);
        send(&mut core, &[Ev::abs(ABS_Y, -32768)], 100 * MS);
        assert!(core.command().velocity_m_s[0] > 0.09);
        let out = send(&mut core, &[Ev::key(BTN_EAST, true)], 200 * MS);
        let (c, _) = commands(&out)[0];
        assert!(c.is_stop() && c.velocity_m_s == [0.0; 2]);
        assert_eq!(c.mode, GaitMode::BalanceStand as u8, "the mode is kept");
        send(&mut core, &[Ev::key(BTN_EAST, false)], 250 * MS);
        // Sticks, triggers and mode buttons do not release it.
        send(&mut core, &[Ev::abs(ABS_Y, 0)], 300 * MS);
        send(
            &mut core,
            &[Ev::abs(ABS_Y, -32768), Ev::abs(ABS_RZ, 255)],
            350 * MS,
        );
        press(&mut core, BTN_WEST, 400 * MS);
        assert!(core.command().is_stop());
        assert_eq!(core.command().mode, 3, "a mode can be chosen while stopped");
        // Pressed again with the stick still pushed: still stopped, until it is at rest.
        press(&mut core, BTN_EAST, 500 * MS);
        assert_eq!(core.hold(), Some(Hold::Arming));
        assert!(core.command().is_stop());
        send(&mut core, &[Ev::abs(ABS_Y, 0)], 600 * MS);
        assert!(core.command().is_stop(), "the trigger is still pulled");
        send(&mut core, &[Ev::abs(ABS_RZ, 0)], 650 * MS);
        assert_eq!(core.hold(), None);
        assert!(!core.command().is_stop());
        send(&mut core, &[Ev::abs(ABS_Y, -32768)], 700 * MS);
        assert!(core.command().velocity_m_s[0] > 0.09);
    }

    #[test]
    fn a_pad_opened_with_a_stick_pushed_does_not_walk_until_it_is_centred() {
        let mut core = core_with(GamepadMapping::default());
        let mut snap = xpad();
        snap.values = vec![(ABS_Y, -32768)];
        snap.keys_down = vec![BTN_SELECT];
        let out = core.on_event(GamepadEvent::Opened {
            name: "pad",
            snapshot: Some(&snap),
            now_ns: 0,
        });
        assert_eq!(core.hold(), Some(Hold::Arming));
        assert!(commands(&out)[0].0.is_stop());
        // Ticks do not arm it; a button held at open is no press (no sit).
        core.on_event(GamepadEvent::Tick { now_ns: 500 * MS });
        assert!(core.command().is_stop());
        send(&mut core, &[Ev::abs(ABS_Y, -20000)], 600 * MS);
        assert!(core.command().is_stop());
        send(&mut core, &[Ev::abs(ABS_Y, -3000)], 700 * MS);
        assert_eq!(core.hold(), None, "inside the dead band: armed");
        send(
            &mut core,
            &[Ev::abs(ABS_Y, -32768), Ev::key(BTN_SELECT, false)],
            800 * MS,
        );
        let c = core.command();
        assert_eq!((c.velocity_m_s[0], c.flags), (0.1, 0));
    }

    /// A stick pushed and then silence: up to and at `stale_ms` the robot walks, one tick past
    /// it the command is the stop (reported once, origin now), and the next event resumes. At
    /// rest, or with only a trigger pulled, silence is no fault.
    #[test]
    fn silence_with_a_stick_deflected_stops_after_stale_ms_and_input_resumes() {
        let stale = u64::from(GamepadMapping::default().stale_ms) * MS;
        let mut core = opened(0);
        send(&mut core, &[Ev::abs(ABS_RX, 32767)], 100 * MS);
        assert_eq!(core.command().yaw_rate_rad_s, -0.6);
        let mut t = 100 * MS;
        while t < 100 * MS + stale {
            t += TICK_NS;
            let out = core.on_event(GamepadEvent::Tick { now_ns: t });
            assert!(faults(&out).is_empty() && !core.command().is_stop(), "{t}");
        }
        assert_eq!(t, 100 * MS + stale);
        let out = core.on_event(GamepadEvent::Tick { now_ns: t + 1 });
        let (c, origin) = commands(&out)[0];
        assert!(c.is_stop() && c.yaw_rate_rad_s == 0.0);
        assert_eq!(origin, t + 1);
        assert_eq!(faults(&out).len(), 1);
        for k in 1..100 {
            let out = core.on_event(GamepadEvent::Tick {
                now_ns: t + k * TICK_NS,
            });
            assert!(faults(&out).is_empty() && core.command().is_stop());
        }
        send(&mut core, &[Ev::abs(ABS_RX, 32000)], t + 2000 * MS);
        assert!(core.command().yaw_rate_rad_s < -0.5, "any input resumes");
        // At rest: silence for a minute is normal.
        let mut core = opened(0);
        for k in 1..=6000 {
            core.on_event(GamepadEvent::Tick {
                now_ns: k * TICK_NS,
            });
        }
        assert!(!core.command().is_stop());
        // A trigger alone: the gait bounds the height, no stale stop.
        send(&mut core, &[Ev::abs(ABS_RZ, 255)], 60_000 * MS);
        core.on_event(GamepadEvent::Tick {
            now_ns: 60_000 * MS + 10 * stale,
        });
        assert_eq!(core.command().height_rate_m_s, 0.02);
    }

    #[test]
    fn the_stale_time_comes_from_the_mapping() {
        let m = GamepadMapping::from_toml_str("stale_ms = 300").expect("valid");
        let mut core = core_with(m);
        let snap = xpad();
        core.on_event(GamepadEvent::Opened {
            name: "pad",
            snapshot: Some(&snap),
            now_ns: 0,
        });
        send(&mut core, &[Ev::abs(ABS_X, 32767)], 0);
        core.on_event(GamepadEvent::Tick { now_ns: 300 * MS });
        assert!(!core.command().is_stop());
        core.on_event(GamepadEvent::Tick { now_ns: 301 * MS });
        assert!(core.command().is_stop());
    }

    /// Events every 1 to 600 ms (a stick sweeping), ticks every 10 ms: commands never go more
    /// than 100 ms apart, never closer than 10 ms unless a stop, and each change is out within
    /// one tick of the minimum gap.
    #[test]
    fn commands_go_out_on_change_at_most_100_per_second_and_at_least_10() {
        for period_ms in 1..=600u64 {
            let mut core = opened(0);
            let mut last = 0u64;
            let mut last_sent = core.command();
            let (mut worst, mut closest) = (0u64, u64::MAX);
            let mut t = 0;
            let mut v = 0i32;
            while t <= 3000 * MS {
                let out = if t % (period_ms * MS) == 0 {
                    v = (v + 997) % 30000;
                    send(&mut core, &[Ev::abs(ABS_Y, -v)], t)
                } else {
                    core.on_event(GamepadEvent::Tick { now_ns: t })
                };
                for (c, _) in commands(&out) {
                    last_sent = c;
                    if t > 0 {
                        worst = worst.max(t - last);
                        if !c.is_stop() {
                            closest = closest.min(t - last);
                        }
                    }
                    last = t;
                }
                let next_tick = (t / TICK_NS + 1) * TICK_NS;
                let next_event = (t / (period_ms * MS) + 1) * period_ms * MS;
                t = next_tick.min(next_event);
            }
            assert!(worst <= 100 * MS, "{period_ms} ms: gap {worst}");
            assert!(closest >= MIN_GAP_NS, "{period_ms} ms: {closest}");
            // No change is left waiting: one tick later the last one sent is the state's.
            let out = core.on_event(GamepadEvent::Tick {
                now_ns: t + TICK_NS,
            });
            if let Some((c, _)) = commands(&out).last() {
                last_sent = *c;
            }
            let stick = core.axes()[Role::Forward.index()].normalise(-v) * 0.1;
            assert_eq!(last_sent, core.command(), "{period_ms} ms");
            assert!((last_sent.velocity_m_s[0] - stick).abs() < 1e-12);
        }
    }

    /// Unplugged while walking: the stop at once (mode kept), the device asked for again at
    /// once, then every 250 ms, 500 ms, 1 s, 2 s, 2 s... with stops at >= 10 Hz all along; when
    /// it comes back, it drives again (after being seen at rest).
    #[test]
    fn an_unplugged_pad_stops_at_once_keeps_stopping_and_is_reopened_with_a_back_off() {
        let mut core = opened(0);
        press(&mut core, BTN_WEST, 10 * MS);
        send(&mut core, &[Ev::abs(ABS_Y, -32768)], 100 * MS);
        let out = core.on_event(GamepadEvent::DeviceGone {
            error: "No such device (os error 19)",
            now_ns: 150 * MS,
        });
        let (stop, origin) = commands(&out)[0];
        assert!(stop.is_stop() && stop.velocity_m_s == [0.0; 2]);
        assert_eq!(stop.mode, GaitMode::Combined as u8, "the mode survives");
        assert_eq!(origin, 150 * MS);
        assert_eq!(faults(&out).len(), 1);
        let tail: Vec<_> = out.iter().rev().take(2).rev().cloned().collect();
        assert_eq!(
            tail,
            vec![GamepadAction::CloseDevice, GamepadAction::OpenDevice]
        );
        assert_eq!(core.link(), link::LOST);
        let mut t = 150 * MS;
        let mut delays = Vec::new();
        let mut last_cmd = t;
        let mut all_faults = Vec::new();
        for n in 0..6 {
            let failed_at = t;
            let out = core.on_event(GamepadEvent::OpenFailed {
                error: "no gamepad found",
                missing: true,
                now_ns: t,
            });
            all_faults.extend(faults(&out));
            loop {
                t += TICK_NS;
                let out = core.on_event(GamepadEvent::Tick { now_ns: t });
                if let Some((c, _)) = commands(&out).first() {
                    assert!(c.is_stop() && c.mode == 3);
                    assert!(t - last_cmd <= 100 * MS);
                    last_cmd = t;
                }
                assert!(t - last_cmd <= 100 * MS, "stops keep coming at {n}");
                if out.contains(&GamepadAction::OpenDevice) {
                    delays.push((t - failed_at) / MS);
                    break;
                }
            }
        }
        assert_eq!(delays, vec![250, 500, 1000, 2000, 2000, 2000]);
        assert_eq!(all_faults.len(), 1, "one fault per distinct error");
        // Plugged in again, stick pushed: it waits to be seen at rest.
        let mut snap = xpad();
        snap.values = vec![(ABS_Y, -32768)];
        core.on_event(GamepadEvent::Opened {
            name: "pad",
            snapshot: Some(&snap),
            now_ns: t,
        });
        assert_eq!(core.link(), link::OK);
        assert!(core.command().is_stop());
        send(&mut core, &[Ev::abs(ABS_Y, 0)], t + 10 * MS);
        send(&mut core, &[Ev::abs(ABS_Y, -32768)], t + 20 * MS);
        let c = core.command();
        assert_eq!((c.velocity_m_s[0], c.mode, c.flags), (0.1, 3, 0));
        // The back-off starts over after an open.
        core.on_event(GamepadEvent::DeviceGone {
            error: "EIO",
            now_ns: t + 30 * MS,
        });
        core.on_event(GamepadEvent::OpenFailed {
            error: "no gamepad found",
            missing: true,
            now_ns: t + 30 * MS,
        });
        assert_eq!(core.reopen_at_ns(), Some(t + 30 * MS + REOPEN_FIRST_NS));
    }

    #[test]
    fn the_back_off_doubles_from_250_ms_and_stays_at_2_s() {
        let d = Reopen::delay_ns;
        assert_eq!(
            [d(0), d(1), d(2), d(3), d(4), d(5), d(u32::MAX)].map(|v| v / MS),
            [250, 250, 500, 1000, 2000, 2000, 2000]
        );
    }

    /// A FIFO: no ranges (the file's apply), the link up from the first record, and the end of
    /// the stream (its writer closed) is link loss like an unplugged pad.
    #[test]
    fn a_fifo_is_live_from_its_first_record_and_its_end_is_link_loss() {
        let mut core = core_with(GamepadMapping::default());
        let out = core.on_event(GamepadEvent::Opened {
            name: "/tmp/pad.fifo",
            snapshot: None,
            now_ns: 0,
        });
        assert!(
            out.iter().any(
                |a| matches!(a, GamepadAction::Notice(n) if n.contains("mapping file's apply"))
            )
        );
        assert_eq!(core.link(), link::WAITING);
        assert!(commands(&out)[0].0.is_stop(), "nothing heard yet: stop");
        assert!(
            core.axes()
                .iter()
                .all(|a| a.source == RangeSource::FileFallback)
        );
        // Live from the first record; it drives once the sticks were seen at rest.
        send(&mut core, &[Ev::abs(ABS_Y, -32768)], 30 * MS);
        assert_eq!(core.link(), link::OK);
        assert!(core.command().is_stop(), "not yet seen at rest");
        // At rest in one frame and pushed in the next, both in one read: seen at rest.
        let mut two = frame(&[Ev::abs(ABS_Y, 0)]);
        two.extend(frame(&[Ev::abs(ABS_Y, -32768)]));
        core.on_event(GamepadEvent::Bytes {
            bytes: &two,
            now_ns: 50 * MS,
        });
        assert_eq!(core.command().velocity_m_s, [0.1, 0.0]);
        let out = core.on_event(GamepadEvent::DeviceGone {
            error: "end of stream",
            now_ns: 100 * MS,
        });
        assert!(commands(&out)[0].0.is_stop());
        // Reopened at once (a FIFO is always there): still LOST until a writer sends.
        core.on_event(GamepadEvent::Opened {
            name: "/tmp/pad.fifo",
            snapshot: None,
            now_ns: 100 * MS,
        });
        for k in 1..=30 {
            core.on_event(GamepadEvent::Tick {
                now_ns: 100 * MS + k * TICK_NS,
            });
            assert_eq!(core.link(), link::LOST);
            assert!(core.command().is_stop());
        }
        send(&mut core, &[Ev::abs(ABS_Y, 0)], 490 * MS);
        assert_eq!(core.link(), link::OK);
        send(&mut core, &[Ev::abs(ABS_Y, -32768)], 500 * MS);
        assert_eq!(core.command().velocity_m_s, [0.1, 0.0]);
    }

    #[test]
    fn lost_events_drop_to_the_next_report_stop_and_ask_for_the_state() {
        let mut core = opened(0);
        send(&mut core, &[Ev::abs(ABS_Y, -32768)], 10 * MS);
        let mut bytes = LAYOUT.encode_all(&[
            Ev::abs(ABS_X, 20000),
            Ev::new(EV_SYN, SYN_DROPPED, 0),
            Ev::abs(ABS_Y, -20000),
            Ev::key(BTN_SELECT, true),
        ]);
        let out = core.on_event(GamepadEvent::Bytes {
            bytes: &bytes,
            now_ns: 20 * MS,
        });
        assert!(
            commands(&out)
                .iter()
                .all(|(c, _)| c.velocity_m_s == [0.0; 2])
        );
        assert_eq!(
            core.command().velocity_m_s,
            [0.0; 2],
            "at rest, not a guess"
        );
        bytes = LAYOUT.encode(Ev::syn());
        let out = core.on_event(GamepadEvent::Bytes {
            bytes: &bytes,
            now_ns: 21 * MS,
        });
        assert!(out.contains(&GamepadAction::Resync));
        assert_eq!(core.command().flags, 0, "the dropped press did not count");
        let mut snap = xpad();
        snap.values = vec![(ABS_Y, -32768), (ABS_X, 0)];
        snap.keys_down = vec![BTN_SELECT];
        core.on_event(GamepadEvent::Resynced {
            snapshot: Some(&snap),
            now_ns: 22 * MS,
        });
        let c = core.command();
        assert_eq!(
            (c.velocity_m_s, c.flags),
            ([0.1, 0.0], 0),
            "held, not pressed"
        );
        send(&mut core, &[Ev::key(BTN_SELECT, false)], 40 * MS);
        press(&mut core, BTN_SELECT, 60 * MS);
        assert_eq!(core.command().flags, motion_flags::SIT);
        // A FIFO cannot be asked: the state stays at rest.
        send(&mut core, &[Ev::abs(ABS_Y, -32768)], 100 * MS);
        core.on_event(GamepadEvent::Bytes {
            bytes: &LAYOUT.encode_all(&[Ev::new(EV_SYN, SYN_DROPPED, 0), Ev::syn()]),
            now_ns: 110 * MS,
        });
        core.on_event(GamepadEvent::Resynced {
            snapshot: None,
            now_ns: 110 * MS,
        });
        assert_eq!(core.command().velocity_m_s, [0.0; 2]);
    }

    #[test]
    fn a_first_open_refused_gives_up_but_an_absent_pad_is_waited_for() {
        let mut core = core_with(GamepadMapping::default());
        let out = core.on_event(GamepadEvent::OpenFailed {
            error: "permission denied",
            missing: false,
            now_ns: 0,
        });
        assert_eq!(out, vec![GamepadAction::GiveUp]);
        assert!(core.on_event(GamepadEvent::Tick { now_ns: MS }).is_empty());
        let mut core = core_with(GamepadMapping::default());
        let out = core.on_event(GamepadEvent::OpenFailed {
            error: "no gamepad found",
            missing: true,
            now_ns: 0,
        });
        assert!(!out.contains(&GamepadAction::GiveUp));
        assert!(commands(&out)[0].0.is_stop());
        assert_eq!(core.reopen_at_ns(), Some(REOPEN_FIRST_NS));
        // Once it was open, a refusal is retried too (udev sets permissions after the node).
        let mut core = opened(0);
        core.on_event(GamepadEvent::DeviceGone {
            error: "ENODEV",
            now_ns: MS,
        });
        let out = core.on_event(GamepadEvent::OpenFailed {
            error: "permission denied",
            missing: false,
            now_ns: MS,
        });
        assert!(!out.contains(&GamepadAction::GiveUp));
    }

    #[test]
    fn shutdown_sends_one_last_stop_that_keeps_the_mode_and_ends() {
        for walking in [false, true] {
            let mut core = opened(0);
            press(&mut core, BTN_TR, 10 * MS);
            if walking {
                send(&mut core, &[Ev::abs(ABS_Y, -32768)], 100 * MS);
            }
            let out = core.on_event(GamepadEvent::Shutdown { now_ns: 200 * MS });
            let c = commands(&out);
            assert_eq!(c.len(), 1);
            assert!(c[0].0.is_stop() && c[0].0.velocity_m_s == [0.0; 2]);
            assert_eq!(
                (c[0].0.mode, c[0].1),
                (GaitMode::BalanceWalk as u8, 200 * MS)
            );
            assert_eq!(out.last(), Some(&GamepadAction::Exit));
            assert!(
                core.on_event(GamepadEvent::Tick { now_ns: 300 * MS })
                    .is_empty()
            );
        }
    }

    #[derive(Debug, Clone)]
    enum Step {
        Axis(u16, i32),
        Button(u16, bool),
        Garbage(Vec<u8>),
        Dropped,
        Tick,
        Gone,
    }

    fn step() -> impl proptest::strategy::Strategy<Value = (u64, Step)> {
        use proptest::prelude::*;
        let code = prop_oneof![
            Just(ABS_X),
            Just(ABS_Y),
            Just(ABS_RX),
            Just(ABS_Z),
            Just(ABS_RZ)
        ];
        (
            0u64..=10,
            prop_oneof![
                6 => (code, any::<i32>()).prop_map(|(c, v)| Step::Axis(c, v)),
                2 => (0x120u16..=0x13e, any::<bool>()).prop_map(|(c, d)| Step::Button(c, d)),
                1 => proptest::collection::vec(any::<u8>(), 0..40).prop_map(Step::Garbage),
                1 => Just(Step::Dropped),
                6 => Just(Step::Tick),
                1 => Just(Step::Gone),
            ],
        )
    }

    proptest::proptest! {
        /// Whatever the pad does (any values, any buttons, garbage bytes, lost events, silence,
        /// unplugging, opens that fail or succeed), with an event at least every 10 ms: a
        /// command goes out at least every 100 ms, none is past the mapping's limits, and
        /// without a link every command is a stop.
        #[test]
        fn any_event_sequence_keeps_the_stream_the_limits_and_the_stop(
            steps in proptest::collection::vec(step(), 1..300),
            opens_fail in proptest::collection::vec(proptest::prelude::any::<bool>(), 32),
        ) {
            let m = GamepadMapping::default();
            let mut core = opened(0);
            let snap = xpad();
            let (mut t, mut last_cmd, mut opens) = (0u64, 0u64, 0usize);
            let mut queue: Vec<GamepadAction> = Vec::new();
            for (dt_ms, step) in steps {
                t += dt_ms * MS;
                let bytes;
                let event = match &step {
                    Step::Axis(c, v) => {
                        bytes = frame(&[Ev::abs(*c, *v)]);
                        GamepadEvent::Bytes { bytes: &bytes, now_ns: t }
                    }
                    Step::Button(c, d) => {
                        bytes = frame(&[Ev::key(*c, *d)]);
                        GamepadEvent::Bytes { bytes: &bytes, now_ns: t }
                    }
                    Step::Garbage(b) => GamepadEvent::Bytes { bytes: b, now_ns: t },
                    Step::Dropped => {
                        bytes = LAYOUT.encode(Ev::new(EV_SYN, SYN_DROPPED, 0));
                        GamepadEvent::Bytes { bytes: &bytes, now_ns: t }
                    }
                    Step::Tick => GamepadEvent::Tick { now_ns: t },
                    Step::Gone if core.device_open() => GamepadEvent::DeviceGone { error: "ENODEV", now_ns: t },
                    Step::Gone => GamepadEvent::Tick { now_ns: t },
                };
                queue.extend(core.on_event(event));
                let mut i = 0;
                while i < queue.len() {
                    let answer = match queue[i] {
                        GamepadAction::OpenDevice => {
                            let fail = opens_fail[opens % opens_fail.len()];
                            opens += 1;
                            if fail {
                                core.on_event(GamepadEvent::OpenFailed { error: "ENOENT", missing: true, now_ns: t })
                            } else {
                                core.on_event(GamepadEvent::Opened { name: "pad", snapshot: Some(&snap), now_ns: t })
                            }
                        }
                        GamepadAction::Resync => core.on_event(GamepadEvent::Resynced { snapshot: Some(&snap), now_ns: t }),
                        _ => Vec::new(),
                    };
                    proptest::prop_assert!(!answer.contains(&GamepadAction::GiveUp));
                    queue.extend(answer);
                    i += 1;
                }
                for (c, _) in commands(&queue) {
                    proptest::prop_assert!(t - last_cmd <= 100 * MS, "gap {} ms", (t - last_cmd) / MS);
                    last_cmd = t;
                    let speed = c.velocity_m_s[0].hypot(c.velocity_m_s[1]);
                    proptest::prop_assert!(speed <= m.max_speed_m_s + 1e-12);
                    proptest::prop_assert!(c.yaw_rate_rad_s.abs() <= m.max_yaw_rate_rad_s + 1e-12);
                    proptest::prop_assert!(c.height_rate_m_s.abs() <= m.height_rate_m_s + 1e-12);
                    if core.link() != link::OK {
                        proptest::prop_assert!(c.is_stop() && c.velocity_m_s == [0.0; 2], "{c:?}");
                    }
                }
                proptest::prop_assert!(t - last_cmd <= 100 * MS, "silent for {} ms", (t - last_cmd) / MS);
                queue.clear();
            }
        }
    }
}
