//! Linux evdev input events as bytes: the `struct input_event` record, a streaming decoder, and
//! the event type and code names a gamepad mapping file uses.
//!
//! `hexapod-remote gamepad` reads a joystick's `/dev/input/event*` node (or a FIFO carrying the
//! same records, for tests and replays) as raw bytes and hands them to
//! [`crate::gamepad_core::GamepadCore`], so the same decoder sees the bytes of a real pad and of
//! a test. The `evdev` crate does the device's ioctls (names, axis ranges, current state) in the
//! binary; it cannot read a FIFO (its open asks the kernel for the device's capabilities, which
//! a FIFO does not have), and its read path is not the one a test could feed. So the record
//! format, 20 lines of arithmetic, is written here once for both.
//!
//! The record is `struct timeval time; __u16 type; __u16 code; __s32 value;` in the machine's
//! byte order. The kernel's timestamp is two `unsigned long` fields (`__sec`, `__usec`) on every
//! architecture since the y2038 work (linux/input.h), so the record is 24 bytes on 64-bit
//! (x86-64, aarch64) and 16 bytes on 32-bit (armv7 armhf, the BeagleBone), whatever the C
//! library's `time_t` is: Debian 12 armhf has a 32-bit `time_t` and a 16-byte record, and a
//! 64-bit `time_t` userland (Debian 13 armhf) reads the same 16 bytes through the header's
//! `__USE_TIME_BITS64` branch. [`RecordLayout::native`] picks it from the pointer width. The
//! kernel's timestamp is not used: the shell stamps each read with its own monotonic arrival
//! time, which is what every rule of the core measures.

/// `EV_SYN`: a frame boundary (`SYN_REPORT`) or a lost-events marker (`SYN_DROPPED`).
pub const EV_SYN: u16 = 0x00;
/// `EV_KEY`: a button (value 1 pressed, 0 released, 2 autorepeat).
pub const EV_KEY: u16 = 0x01;
/// `EV_ABS`: an absolute axis (stick, trigger, hat).
pub const EV_ABS: u16 = 0x03;
/// `EV_MSC`: miscellaneous (scan codes); carries no state here.
pub const EV_MSC: u16 = 0x04;

/// `SYN_REPORT`: the events since the last one form one consistent state of the device.
pub const SYN_REPORT: u16 = 0;
/// `SYN_DROPPED`: the kernel's buffer overflowed; events were lost until the next `SYN_REPORT`.
pub const SYN_DROPPED: u16 = 3;

/// The highest absolute axis code (`ABS_MAX`).
pub const ABS_MAX: u16 = 0x3f;
/// The highest key or button code (`KEY_MAX`).
pub const KEY_MAX: u16 = 0x2ff;

/// Absolute axis codes a mapping file may name (linux/input-event-codes.h).
pub const ABS_NAMES: &[(&str, u16)] = &[
    ("ABS_X", 0x00),
    ("ABS_Y", 0x01),
    ("ABS_Z", 0x02),
    ("ABS_RX", 0x03),
    ("ABS_RY", 0x04),
    ("ABS_RZ", 0x05),
    ("ABS_THROTTLE", 0x06),
    ("ABS_RUDDER", 0x07),
    ("ABS_WHEEL", 0x08),
    ("ABS_GAS", 0x09),
    ("ABS_BRAKE", 0x0a),
    ("ABS_HAT0X", 0x10),
    ("ABS_HAT0Y", 0x11),
    ("ABS_HAT1X", 0x12),
    ("ABS_HAT1Y", 0x13),
    ("ABS_HAT2X", 0x14),
    ("ABS_HAT2Y", 0x15),
    ("ABS_HAT3X", 0x16),
    ("ABS_HAT3Y", 0x17),
    ("ABS_PRESSURE", 0x18),
    ("ABS_MISC", 0x28),
];

/// Button codes a mapping file may name: the joystick and gamepad ranges with their aliases
/// (`BTN_A` is `BTN_SOUTH`; `BTN_X` is `BTN_NORTH` and `BTN_Y` is `BTN_WEST`, as the kernel
/// defines them), the d-pad buttons, and the first trigger-happy buttons. Any other code is
/// written as a number.
pub const BUTTON_NAMES: &[(&str, u16)] = &[
    ("BTN_TRIGGER", 0x120),
    ("BTN_THUMB", 0x121),
    ("BTN_THUMB2", 0x122),
    ("BTN_TOP", 0x123),
    ("BTN_TOP2", 0x124),
    ("BTN_PINKIE", 0x125),
    ("BTN_BASE", 0x126),
    ("BTN_BASE2", 0x127),
    ("BTN_BASE3", 0x128),
    ("BTN_BASE4", 0x129),
    ("BTN_BASE5", 0x12a),
    ("BTN_BASE6", 0x12b),
    ("BTN_DEAD", 0x12f),
    ("BTN_SOUTH", 0x130),
    ("BTN_A", 0x130),
    ("BTN_EAST", 0x131),
    ("BTN_B", 0x131),
    ("BTN_C", 0x132),
    ("BTN_NORTH", 0x133),
    ("BTN_X", 0x133),
    ("BTN_WEST", 0x134),
    ("BTN_Y", 0x134),
    ("BTN_Z", 0x135),
    ("BTN_TL", 0x136),
    ("BTN_TR", 0x137),
    ("BTN_TL2", 0x138),
    ("BTN_TR2", 0x139),
    ("BTN_SELECT", 0x13a),
    ("BTN_START", 0x13b),
    ("BTN_MODE", 0x13c),
    ("BTN_THUMBL", 0x13d),
    ("BTN_THUMBR", 0x13e),
    ("BTN_DPAD_UP", 0x220),
    ("BTN_DPAD_DOWN", 0x221),
    ("BTN_DPAD_LEFT", 0x222),
    ("BTN_DPAD_RIGHT", 0x223),
    ("BTN_TRIGGER_HAPPY1", 0x2c0),
    ("BTN_TRIGGER_HAPPY2", 0x2c1),
    ("BTN_TRIGGER_HAPPY3", 0x2c2),
    ("BTN_TRIGGER_HAPPY4", 0x2c3),
    ("BTN_TRIGGER_HAPPY5", 0x2c4),
    ("BTN_TRIGGER_HAPPY6", 0x2c5),
    ("BTN_TRIGGER_HAPPY7", 0x2c6),
    ("BTN_TRIGGER_HAPPY8", 0x2c7),
];

/// The first code of the joystick buttons (`BTN_JOYSTICK`).
pub const BTN_JOYSTICK: u16 = 0x120;
/// The last code of the gamepad buttons (`BTN_THUMBR`).
pub const BTN_GAMEPAD_LAST: u16 = 0x13e;
/// `BTN_TOUCH`: touchpads and touchscreens have it, joysticks do not.
pub const BTN_TOUCH: u16 = 0x14a;

/// Parses a code as a mapping file writes it: one of `names`, or a number (decimal or `0x` hex)
/// up to `max`.
pub fn parse_code(text: &str, names: &[(&str, u16)], max: u16) -> Option<u16> {
    if let Some((_, code)) = names.iter().find(|(n, _)| n.eq_ignore_ascii_case(text)) {
        return Some(*code);
    }
    let number = match text.strip_prefix("0x").or_else(|| text.strip_prefix("0X")) {
        Some(hex) => u16::from_str_radix(hex, 16).ok()?,
        None => text.parse::<u16>().ok()?,
    };
    (number <= max).then_some(number)
}

/// The first name of `code` in `names`, or the code in hex, for messages.
pub fn code_name(code: u16, names: &[(&str, u16)]) -> String {
    names
        .iter()
        .find(|(_, c)| *c == code)
        .map_or_else(|| format!("{code:#x}"), |(n, _)| (*n).to_string())
}

/// True for a device that has a joystick's sticks and buttons: `ABS_X` and `ABS_Y`, at least
/// one button in the joystick or gamepad range (`BTN_TRIGGER..=BTN_THUMBR`), no `BTN_TOUCH`
/// (a touchpad) and not an accelerometer (a pad's motion sensors are a device of their own with
/// `ABS_X`/`ABS_Y` too). The same test udev uses to mark `ID_INPUT_JOYSTICK`, the
/// `/dev/input/by-id/*-event-joystick` links.
pub fn is_joystick(abs: &[u16], keys: &[u16], accelerometer: bool) -> bool {
    abs.contains(&0x00)
        && abs.contains(&0x01)
        && keys
            .iter()
            .any(|k| (BTN_JOYSTICK..=BTN_GAMEPAD_LAST).contains(k))
        && !keys.contains(&BTN_TOUCH)
        && !accelerometer
}

/// One input event without its kernel timestamp.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct InputEvent {
    /// `EV_SYN`, `EV_KEY`, `EV_ABS`, ...
    pub kind: u16,
    /// The axis, button or sync code.
    pub code: u16,
    /// The axis value, 1/0/2 for a button, 0 for a sync.
    pub value: i32,
}

impl InputEvent {
    /// An event of `kind` with `code` and `value`.
    pub const fn new(kind: u16, code: u16, value: i32) -> Self {
        Self { kind, code, value }
    }
    /// An absolute axis at `value`.
    pub const fn abs(code: u16, value: i32) -> Self {
        Self::new(EV_ABS, code, value)
    }
    /// A button pressed (`true`) or released.
    pub const fn key(code: u16, pressed: bool) -> Self {
        Self::new(EV_KEY, code, pressed as i32)
    }
    /// The `SYN_REPORT` that ends a frame.
    pub const fn syn() -> Self {
        Self::new(EV_SYN, SYN_REPORT, 0)
    }
}

/// The size of the timestamp in a record, which is all that differs between machines.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RecordLayout {
    /// 32-bit `unsigned long` seconds and microseconds: 16-byte records (armv7).
    Time32,
    /// 64-bit: 24-byte records (x86-64, aarch64).
    Time64,
}

impl RecordLayout {
    /// The layout of the machine this runs on.
    pub const fn native() -> Self {
        if usize::BITS == 32 {
            RecordLayout::Time32
        } else {
            RecordLayout::Time64
        }
    }

    /// Bytes per record.
    pub const fn record_len(self) -> usize {
        match self {
            RecordLayout::Time32 => 16,
            RecordLayout::Time64 => 24,
        }
    }

    const fn time_len(self) -> usize {
        self.record_len() - 8
    }

    /// One record as the kernel writes it, with a zero timestamp (tests and replays).
    pub fn encode(self, event: InputEvent) -> Vec<u8> {
        let mut out = vec![0u8; self.time_len()];
        out.extend_from_slice(&event.kind.to_ne_bytes());
        out.extend_from_slice(&event.code.to_ne_bytes());
        out.extend_from_slice(&event.value.to_ne_bytes());
        out
    }

    /// Several records back to back.
    pub fn encode_all(self, events: &[InputEvent]) -> Vec<u8> {
        events.iter().flat_map(|e| self.encode(*e)).collect()
    }
}

/// Turns bytes, as any read returned them (whole records, half a record, many), into events.
#[derive(Debug, Clone)]
pub struct RecordDecoder {
    layout: RecordLayout,
    buf: [u8; 24],
    len: usize,
    records: u64,
}

impl RecordDecoder {
    /// A decoder for records of `layout`.
    pub fn new(layout: RecordLayout) -> Self {
        Self {
            layout,
            buf: [0; 24],
            len: 0,
            records: 0,
        }
    }

    /// The layout decoded.
    pub fn layout(&self) -> RecordLayout {
        self.layout
    }

    /// Records decoded since creation.
    pub fn records(&self) -> u64 {
        self.records
    }

    /// Bytes of an unfinished record held for the next feed.
    pub fn partial(&self) -> usize {
        self.len
    }

    /// Drops an unfinished record (the device was closed: its rest never comes).
    pub fn reset(&mut self) {
        self.len = 0;
    }

    /// Feeds bytes; calls `on_event` for every record they complete, in order.
    pub fn feed(&mut self, mut bytes: &[u8], mut on_event: impl FnMut(InputEvent)) {
        let n = self.layout.record_len();
        while !bytes.is_empty() {
            let take = (n - self.len).min(bytes.len());
            self.buf[self.len..self.len + take].copy_from_slice(&bytes[..take]);
            self.len += take;
            bytes = &bytes[take..];
            if self.len == n {
                self.len = 0;
                self.records += 1;
                let t = self.layout.time_len();
                let r = &self.buf;
                on_event(InputEvent {
                    kind: u16::from_ne_bytes([r[t], r[t + 1]]),
                    code: u16::from_ne_bytes([r[t + 2], r[t + 3]]),
                    value: i32::from_ne_bytes([r[t + 4], r[t + 5], r[t + 6], r[t + 7]]),
                });
            }
        }
    }

    /// Feeds bytes and returns the events they complete.
    pub fn feed_collect(&mut self, bytes: &[u8]) -> Vec<InputEvent> {
        let mut out = Vec::new();
        self.feed(bytes, |e| out.push(e));
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Vec<InputEvent> {
        vec![
            InputEvent::abs(0x01, -32768),
            InputEvent::abs(0x05, 255),
            InputEvent::key(0x130, true),
            InputEvent::new(EV_KEY, 0x131, 2),
            InputEvent::new(EV_MSC, 4, 0x90001),
            InputEvent::abs(0x00, i32::MAX),
            InputEvent::abs(0x00, i32::MIN),
            InputEvent::syn(),
        ]
    }

    #[test]
    fn records_are_16_bytes_on_32_bit_and_24_on_64_bit() {
        assert_eq!(RecordLayout::Time32.record_len(), 16);
        assert_eq!(RecordLayout::Time64.record_len(), 24);
        let native = RecordLayout::native();
        assert_eq!(
            native.record_len(),
            2 * std::mem::size_of::<usize>() + 8,
            "two unsigned longs of time, then type, code, value"
        );
        let r = RecordLayout::Time32.encode(InputEvent::abs(0x03, -2));
        assert_eq!(r.len(), 16);
        assert_eq!(&r[8..10], &EV_ABS.to_ne_bytes());
        assert_eq!(&r[10..12], &3u16.to_ne_bytes());
        assert_eq!(&r[12..16], &(-2i32).to_ne_bytes());
    }

    /// Both layouts, every split of the stream into two reads and byte by byte: the same events,
    /// in order, and nothing held at the end.
    #[test]
    fn any_split_of_the_stream_gives_the_same_events() {
        for layout in [RecordLayout::Time32, RecordLayout::Time64] {
            let events = sample();
            let bytes = layout.encode_all(&events);
            for cut in 0..=bytes.len() {
                let mut d = RecordDecoder::new(layout);
                let mut got = d.feed_collect(&bytes[..cut]);
                got.extend(d.feed_collect(&bytes[cut..]));
                assert_eq!(got, events, "{layout:?} cut at {cut}");
                assert_eq!(d.partial(), 0);
            }
            let mut d = RecordDecoder::new(layout);
            let got: Vec<_> = bytes.iter().flat_map(|b| d.feed_collect(&[*b])).collect();
            assert_eq!(got, events);
            assert_eq!(d.records(), events.len() as u64);
        }
    }

    #[test]
    fn a_partial_record_waits_and_a_reset_drops_it() {
        let layout = RecordLayout::Time32;
        let rec = layout.encode(InputEvent::abs(0x01, 7));
        let mut d = RecordDecoder::new(layout);
        assert!(d.feed_collect(&rec[..10]).is_empty());
        assert_eq!(d.partial(), 10);
        d.reset();
        assert_eq!(d.feed_collect(&rec), vec![InputEvent::abs(0x01, 7)]);
    }

    #[test]
    fn codes_parse_by_name_alias_or_number_and_refuse_the_rest() {
        assert_eq!(parse_code("ABS_RZ", ABS_NAMES, ABS_MAX), Some(5));
        assert_eq!(parse_code("abs_hat0y", ABS_NAMES, ABS_MAX), Some(0x11));
        assert_eq!(parse_code("BTN_A", BUTTON_NAMES, KEY_MAX), Some(0x130));
        assert_eq!(parse_code("BTN_X", BUTTON_NAMES, KEY_MAX), Some(0x133));
        assert_eq!(parse_code("BTN_NORTH", BUTTON_NAMES, KEY_MAX), Some(0x133));
        assert_eq!(parse_code("BTN_Y", BUTTON_NAMES, KEY_MAX), Some(0x134));
        assert_eq!(parse_code("304", BUTTON_NAMES, KEY_MAX), Some(0x130));
        assert_eq!(parse_code("0x2c0", BUTTON_NAMES, KEY_MAX), Some(0x2c0));
        assert_eq!(parse_code("0x40", ABS_NAMES, ABS_MAX), None, "past ABS_MAX");
        assert_eq!(parse_code("BTN_SOUTH", ABS_NAMES, ABS_MAX), None);
        assert_eq!(parse_code("", BUTTON_NAMES, KEY_MAX), None);
        assert_eq!(parse_code("-1", BUTTON_NAMES, KEY_MAX), None);
        assert_eq!(code_name(0x130, BUTTON_NAMES), "BTN_SOUTH");
        assert_eq!(code_name(0x2ff, BUTTON_NAMES), "0x2ff");
    }

    #[test]
    fn a_joystick_has_sticks_and_pad_buttons_and_is_no_touchpad_or_motion_sensor() {
        let pad_abs = [0x00, 0x01, 0x02, 0x03, 0x04, 0x05, 0x10, 0x11];
        let pad_keys = [0x130, 0x131, 0x133, 0x134, 0x136, 0x137, 0x13a, 0x13b];
        assert!(is_joystick(&pad_abs, &pad_keys, false));
        // A flight stick: joystick-range buttons.
        assert!(is_joystick(&[0x00, 0x01, 0x06], &[0x120, 0x121], false));
        // A pad's motion sensors: the same axes, no buttons, an accelerometer.
        assert!(!is_joystick(&[0x00, 0x01, 0x02], &[], true));
        assert!(!is_joystick(&pad_abs, &pad_keys, true));
        // A touchpad: ABS_X/Y, BTN_TOUCH, mouse buttons.
        assert!(!is_joystick(&[0x00, 0x01], &[0x110, 0x14a], false));
        assert!(!is_joystick(&[0x00, 0x01], &[0x130, 0x14a], false));
        // A keyboard, a mouse, half a stick.
        assert!(!is_joystick(&[], &[0x1e, 0x1f], false));
        assert!(!is_joystick(&[0x00], &pad_keys, false));
        assert!(!is_joystick(&[0x00, 0x01], &[0x11f, 0x13f], false));
    }
}
