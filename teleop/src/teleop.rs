//! Keyboard teleoperation as a virtual Commander: keys move virtual sticks and press buttons.
//!
//! Both the `keyboard` subcommand (keys to MotionCommands in this process) and the
//! `virtual-commander` subcommand (keys to Commander frames on an XBee, the thesis's computer
//! remote) use this one state machine, so a key means the same thing in both. Its output is a
//! [`CommanderFrame`]: `keyboard` (and `hexapod-top --teleop`) runs it through the same
//! [`crate::mapping::Mapper`] as the real remote, so dead band, limits and buttons behave as on the Commander.
//!
//! A terminal reports key presses but no releases, so sticks step and stay (w/s, a/d, q/e move
//! them by a step; space centres everything), while buttons are held for a short time after each
//! press (a held key auto-repeats, which keeps a top button held for height changes).
//!
//! | key | action |
//! |---|---|
//! | w / s | left stick up / down (forward / back) |
//! | a / d | left stick left / right (sidestep) |
//! | q / e | right stick left / right (turn left / right; body yaw in translate and rotate) |
//! | t / g | right stick up / down (the held foot up / down in single-leg mode) |
//! | r / f | RT / LT held: body up / down |
//! | 1 2 3 4 5 6 | side buttons R1 R2 R3 L4 L5 L6 (R1 walk / translate / rotate / single leg, R2 next gait or leg, R3 L4 L5 modes, L6 sit) |
//! | space | centre the sticks, release everything |
//! | Ctrl-C, Ctrl-D, Esc | quit |

use hexapod_types::buttons;

use crate::commander::CommanderFrame;

/// How far one key press moves a stick, in stick units.
pub const STICK_STEP: i8 = 20;
/// The largest stick value the teleop sends (the real remote reaches about 102).
pub const STICK_MAX: i8 = 100;
/// How long a button stays held after its key, nanoseconds (longer than the terminal's
/// auto-repeat interval, shorter than its initial delay plus a release's worth of reaction).
pub const BUTTON_HOLD_NS: u64 = 200_000_000;

/// What a key did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KeyEffect {
    /// The sticks or buttons changed.
    Changed,
    /// The key has no meaning.
    Ignored,
    /// The user asked to quit.
    Quit,
}

/// The virtual remote's state.
#[derive(Debug, Clone, Default)]
pub struct Teleop {
    left_v: i8,
    left_h: i8,
    right_h: i8,
    right_v: i8,
    /// Per button bit, the time until which it is held.
    held_until_ns: [u64; 8],
}

fn step(v: i8, by: i8) -> i8 {
    (i16::from(v) + i16::from(by)).clamp(-i16::from(STICK_MAX), i16::from(STICK_MAX)) as i8
}

impl Teleop {
    /// Sticks centred, nothing held.
    pub fn new() -> Self {
        Self::default()
    }

    /// One key byte read at `now_ns`.
    pub fn key(&mut self, key: u8, now_ns: u64) -> KeyEffect {
        let press = |s: &mut Self, bit: u8| {
            s.held_until_ns[bit.trailing_zeros() as usize] = now_ns + BUTTON_HOLD_NS;
        };
        match key.to_ascii_lowercase() {
            b'w' => self.left_v = step(self.left_v, STICK_STEP),
            b's' => self.left_v = step(self.left_v, -STICK_STEP),
            b'a' => self.left_h = step(self.left_h, -STICK_STEP),
            b'd' => self.left_h = step(self.left_h, STICK_STEP),
            b'q' => self.right_h = step(self.right_h, -STICK_STEP),
            b'e' => self.right_h = step(self.right_h, STICK_STEP),
            b't' => self.right_v = step(self.right_v, STICK_STEP),
            b'g' => self.right_v = step(self.right_v, -STICK_STEP),
            b'r' => press(self, buttons::RT),
            b'f' => press(self, buttons::LT),
            b'1' => press(self, buttons::R1),
            b'2' => press(self, buttons::R2),
            b'3' => press(self, buttons::R3),
            b'4' => press(self, buttons::L4),
            b'5' => press(self, buttons::L5),
            b'6' => press(self, buttons::L6),
            b' ' => *self = Self::default(),
            0x03 | 0x04 | 0x1b => return KeyEffect::Quit,
            _ => return KeyEffect::Ignored,
        }
        KeyEffect::Changed
    }

    /// The left stick's vertical axis (forward +), stick units.
    pub fn left_v(&self) -> i8 {
        self.left_v
    }

    /// The left stick's horizontal axis (right +), stick units.
    pub fn left_h(&self) -> i8 {
        self.left_h
    }

    /// The right stick's horizontal axis (right +, a right turn), stick units.
    pub fn right_h(&self) -> i8 {
        self.right_h
    }

    /// The right stick's vertical axis (up +), stick units.
    pub fn right_v(&self) -> i8 {
        self.right_v
    }

    /// The button bits held at `now_ns`.
    pub fn buttons(&self, now_ns: u64) -> u8 {
        self.held_until_ns
            .iter()
            .enumerate()
            .filter(|(_, until)| **until > now_ns)
            .fold(0, |acc, (bit, _)| acc | (1 << bit))
    }

    /// The Commander frame the virtual remote sends at `now_ns`.
    pub fn frame(&self, now_ns: u64) -> CommanderFrame {
        CommanderFrame::new(
            self.right_v,
            self.right_h,
            self.left_v,
            self.left_h,
            self.buttons(now_ns),
            0,
        )
    }

    /// A one-line description of the state, for the terminal.
    pub fn status(&self, now_ns: u64) -> String {
        format!(
            "left stick v {:+4} h {:+4}  right stick v {:+4} h {:+4}  buttons {:08b}",
            self.left_v,
            self.left_h,
            self.right_v,
            self.right_h,
            self.buttons(now_ns)
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mapping::{Mapper, MappingConfig};

    #[test]
    fn keys_move_sticks_in_steps_and_space_centres() {
        let mut t = Teleop::new();
        for _ in 0..10 {
            assert_eq!(t.key(b'w', 0), KeyEffect::Changed);
        }
        t.key(b'd', 0);
        t.key(b'Q', 0);
        let f = t.frame(0);
        assert_eq!(
            (f.left_v(), f.left_h(), f.right_h()),
            (STICK_MAX, STICK_STEP, -STICK_STEP)
        );
        assert!(f.checksum_ok());
        t.key(b' ', 0);
        let f = t.frame(0);
        assert_eq!(
            (f.left_v(), f.left_h(), f.right_h(), f.buttons()),
            (0, 0, 0, 0)
        );
        assert_eq!(t.key(b'z', 0), KeyEffect::Ignored);
        assert_eq!(t.key(0x03, 0), KeyEffect::Quit);
    }

    #[test]
    fn buttons_are_held_briefly_after_their_key() {
        let mut t = Teleop::new();
        t.key(b'r', 1_000);
        assert_eq!(t.buttons(1_000), buttons::RT);
        assert_eq!(t.buttons(1_000 + BUTTON_HOLD_NS - 1), buttons::RT);
        assert_eq!(t.buttons(1_000 + BUTTON_HOLD_NS), 0);
        let later = 1_000 + BUTTON_HOLD_NS;
        t.key(b'4', later);
        t.key(b'6', later);
        assert_eq!(t.buttons(later), buttons::L4 | buttons::L6);
    }

    #[test]
    fn through_the_mapper_keys_mean_what_the_remote_means() {
        let mut t = Teleop::new();
        let mut m = Mapper::new(MappingConfig::default());
        for _ in 0..5 {
            t.key(b'w', 0);
        }
        t.key(b'q', 0);
        t.key(b'5', 0);
        let c = m.map(&t.frame(0));
        assert!((c.velocity_m_s[0] - 0.1).abs() < 1e-9, "{c:?}");
        assert!(c.yaw_rate_rad_s > 0.0, "q turns left");
        assert_eq!(c.mode, hexapod_types::GaitMode::BalanceWalk as u8);
    }
}
