//! Between the Commander decoder and the mapping: one bad frame must change nothing that matters.
//!
//! The frame's checksum is one byte (`sum mod 256 == 255`), so about one candidate in 256 that the
//! decoder assembles from noise passes it: on a noisy XBee link roughly one false frame per 10^5
//! random bytes. Unfiltered, such a frame is a command like any other: a random mode button
//! changes the gait mode, a random L6 sits the robot down (or stands it up), random stick bytes
//! make the body speed jump to anything. A false frame is a single frame, though, and the real
//! remote sends a new one every 33 ms, so the filter asks the next frame for a second opinion:
//!
//! - **Buttons (and the ext byte) need two consecutive frames that agree**: the buttons byte
//!   takes the latest frame's value only when the frame before carried the same byte. A genuine
//!   press is accepted on its second frame (one frame period, ~33 ms, later than before); a value
//!   seen in one frame only, the false one, never becomes a press or a release. Of two frames in
//!   a row at most one is false, so every accepted byte is one a genuine frame sent, whole: not
//!   bit by bit, which could combine a genuine RT with a false frame's LT into a value no frame
//!   sent. The Commander holds a button for as long as the thumb is on it, at least two or three
//!   frames for the quickest tap, and the virtual Commander holds it 200 ms.
//! - **Sticks follow at once, but never faster than [`STICK_STEP_MAX`] units per frame**: each
//!   axis moves towards the frame's value by at most that much, so a genuine move is followed
//!   with no added latency, and a false frame moves a stick by at most that much for one frame,
//!   after which the next genuine frame pulls it back.
//!
//! After a link loss (the caller calls [`FrameFilter::reset`]) the sticks start again from centre
//! (the command was the stop) and no button counts as held, as the mapper forgets its held
//! buttons then too. The rate limit is per frame, not per second: frames read in one chunk share
//! one arrival time, and the Commander's own period is what bounds a thumb between two frames.

use crate::commander::CommanderFrame;

/// The largest change of one stick axis from one frame to the next, in stick units.
///
/// Why 48. The Commander sends a frame every 33 ms (30 Hz); its sticks span about -102..102
/// around centre and the mapping commands the full rate at 100 (`full_scale`). The quickest
/// deliberate thumb movement, a flick from centre to the stop, takes about 100 ms, three frame
/// periods, so a real thumb moves a stick by at most about 100 / 3 = 33 units per frame (the
/// virtual Commander's keys step by 20). 48 is that with half again as margin: a real thumb never
/// reaches it and is followed exactly. A stick held at full deflection from centre (a step, which
/// no thumb makes) is reached on the third frame (48, 96, 100: 67 ms after the first frame); the
/// spring's snap back to centre on release is followed at the same rate (the stop completes at
/// most two frames, 67 ms, later than the raw frames said, well inside the gait's own deceleration).
/// A false frame can move a stick by at most 48 units, about half the full rate, for one frame.
pub const STICK_STEP_MAX: i16 = 48;

/// The filter's state: the sticks as last passed on, and the bits the previous frame carried.
#[derive(Debug, Clone)]
pub struct FrameFilter {
    enabled: bool,
    /// right V, right H, left V, left H, as last passed on.
    sticks: [i8; 4],
    /// Buttons and ext as last passed on (accepted values).
    buttons: u8,
    ext: u8,
    /// The previous frame's raw buttons and ext, if there was a frame since the reset.
    previous: Option<(u8, u8)>,
}

impl Default for FrameFilter {
    fn default() -> Self {
        Self::new()
    }
}

/// `raw` if the frame before sent the same, else what is held.
fn agreed(held: u8, previous: u8, raw: u8) -> u8 {
    if previous == raw { raw } else { held }
}

fn step_towards(from: i8, to: i8) -> i8 {
    let d = (i16::from(to) - i16::from(from)).clamp(-STICK_STEP_MAX, STICK_STEP_MAX);
    // Within -128..=127: `from + d` lies between `from` and `to`.
    (i16::from(from) + d) as i8
}

impl FrameFilter {
    /// The filter in force: two-frame agreement for buttons, rate-limited sticks.
    pub fn new() -> Self {
        Self {
            enabled: true,
            sticks: [0; 4],
            buttons: 0,
            ext: 0,
            previous: None,
        }
    }

    /// A filter that passes every frame through unchanged: the behaviour before the filter, for
    /// measuring what it prevents (not for the robot).
    pub fn passthrough() -> Self {
        Self {
            enabled: false,
            ..Self::new()
        }
    }

    /// True unless made by [`FrameFilter::passthrough`].
    pub fn enabled(&self) -> bool {
        self.enabled
    }

    /// The link was lost: sticks back to centre, no button held, no previous frame.
    pub fn reset(&mut self) {
        *self = Self {
            enabled: self.enabled,
            ..Self::new()
        };
    }

    /// The frame to map for the valid frame `raw` (the next one in arrival order).
    pub fn filter(&mut self, raw: &CommanderFrame) -> CommanderFrame {
        if !self.enabled {
            return *raw;
        }
        let targets = [raw.right_v(), raw.right_h(), raw.left_v(), raw.left_h()];
        for (s, t) in self.sticks.iter_mut().zip(targets) {
            *s = step_towards(*s, t);
        }
        if let Some((buttons, ext)) = self.previous {
            self.buttons = agreed(self.buttons, buttons, raw.buttons());
            self.ext = agreed(self.ext, ext, raw.ext());
        }
        self.previous = Some((raw.buttons(), raw.ext()));
        let [rv, rh, lv, lh] = self.sticks;
        CommanderFrame::new(rv, rh, lv, lh, self.buttons, self.ext)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hexapod_types::buttons;

    fn f(lv: i8, lh: i8, b: u8) -> CommanderFrame {
        CommanderFrame::new(0, 0, lv, lh, b, 0)
    }

    #[test]
    fn a_genuine_press_is_accepted_on_its_second_frame_and_a_release_likewise() {
        let mut ff = FrameFilter::new();
        assert_eq!(ff.filter(&f(0, 0, 0)).buttons(), 0);
        assert_eq!(ff.filter(&f(0, 0, buttons::R1)).buttons(), 0, "first frame");
        assert_eq!(ff.filter(&f(0, 0, buttons::R1)).buttons(), buttons::R1);
        assert_eq!(ff.filter(&f(0, 0, buttons::R1)).buttons(), buttons::R1);
        assert_eq!(
            ff.filter(&f(0, 0, 0)).buttons(),
            buttons::R1,
            "held one more"
        );
        assert_eq!(ff.filter(&f(0, 0, 0)).buttons(), 0);
        // RT held throughout is never dropped while L6 comes and goes.
        let rt = buttons::RT;
        ff.filter(&f(0, 0, rt));
        assert_eq!(ff.filter(&f(0, 0, rt)).buttons(), rt);
        assert_eq!(ff.filter(&f(0, 0, rt | buttons::L6)).buttons(), rt);
        assert_eq!(
            ff.filter(&f(0, 0, rt | buttons::L6)).buttons(),
            rt | buttons::L6
        );
    }

    #[test]
    fn a_false_frame_cannot_combine_with_a_genuine_change_into_a_value_none_sent() {
        // RT held, then the operator moves to LT; a false frame with both in between. Bit by bit,
        // LT would agree (false, then genuine) while RT is still held: RT|LT, which no frame sent.
        let mut ff = FrameFilter::new();
        let (rt, lt) = (buttons::RT, buttons::LT);
        ff.filter(&f(0, 0, rt));
        assert_eq!(ff.filter(&f(0, 0, rt)).buttons(), rt);
        assert_eq!(
            ff.filter(&f(0, 0, rt | lt)).buttons(),
            rt,
            "the false frame"
        );
        assert_eq!(ff.filter(&f(0, 0, lt)).buttons(), rt);
        assert_eq!(ff.filter(&f(0, 0, lt)).buttons(), lt);
    }

    #[test]
    fn one_false_frame_between_genuine_ones_changes_no_button_and_moves_sticks_one_step() {
        let mut ff = FrameFilter::new();
        let genuine = f(30, -20, buttons::RT);
        for _ in 0..3 {
            ff.filter(&genuine);
        }
        let before = ff.filter(&genuine);
        assert_eq!(before, genuine);
        // Every bit flipped and the sticks at the far stops.
        let false_frame = CommanderFrame::new(-128, 127, -128, 127, !buttons::RT, 0xFF);
        let out = ff.filter(&false_frame);
        assert_eq!((out.buttons(), out.ext()), (buttons::RT, 0));
        assert_eq!(
            [out.right_v(), out.right_h(), out.left_v(), out.left_h()],
            [-48, 48, 30 - 48, -20 + 48]
        );
        // The next genuine frame: back where it was, and still no button changed.
        let out = ff.filter(&genuine);
        assert_eq!(out, genuine);
        assert_eq!(ff.filter(&genuine), genuine);
    }

    #[test]
    fn a_genuine_stick_move_is_followed_without_delay_up_to_the_rate_limit() {
        let mut ff = FrameFilter::new();
        // A thumb sweeping at the limit and below, both ways, on all four axes.
        let mut v: i16 = 0;
        for d in [48i16, 30, 10, -48, -48, -33, 1, 0, 48, 48] {
            v = (v + d).clamp(-128, 127);
            let x = v as i8;
            let raw = CommanderFrame::new(x, -x, x / 2, x, 0, 0);
            assert_eq!(ff.filter(&raw), raw, "the frame's value in the same frame");
        }
    }

    #[test]
    fn a_held_stick_at_full_deflection_is_reached_on_the_third_frame() {
        for full in [100i8, 127, -128, -102] {
            let mut ff = FrameFilter::new();
            let raw = f(full, 0, 0);
            let got: Vec<i8> = (0..4).map(|_| ff.filter(&raw).left_v()).collect();
            let s = i16::from(full).signum() * STICK_STEP_MAX;
            assert_eq!(got[0] as i16, s, "{full}: moves at once");
            assert_eq!(got[1] as i16, 2 * s, "{full}");
            assert_eq!(
                (got[2], got[3]),
                (full, full),
                "{full}: reached in 3 frames"
            );
        }
        // And back to centre (the spring) likewise.
        let mut ff = FrameFilter::new();
        for _ in 0..3 {
            ff.filter(&f(100, 0, 0));
        }
        let got: Vec<i8> = (0..3).map(|_| ff.filter(&f(0, 0, 0)).left_v()).collect();
        assert_eq!(got, vec![52, 4, 0]);
    }

    #[test]
    fn reset_starts_from_centre_with_nothing_held() {
        let mut ff = FrameFilter::new();
        let walk = f(100, 0, buttons::R3);
        for _ in 0..5 {
            ff.filter(&walk);
        }
        assert_eq!(ff.filter(&walk), walk);
        ff.reset();
        assert!(ff.enabled());
        let out = ff.filter(&walk);
        assert_eq!(
            (out.left_v(), out.buttons()),
            (48, 0),
            "as after a fresh start"
        );
        assert_eq!(ff.filter(&walk).buttons(), buttons::R3);
    }

    #[test]
    fn passthrough_changes_nothing() {
        let mut ff = FrameFilter::passthrough();
        assert!(!ff.enabled());
        for raw in [
            f(0, 0, 0),
            CommanderFrame::new(-128, 127, 100, -100, 0xFF, 0x12),
            f(0, 0, buttons::L6),
        ] {
            assert_eq!(ff.filter(&raw), raw);
        }
        ff.reset();
        assert!(!ff.enabled(), "reset keeps the setting");
    }
}
