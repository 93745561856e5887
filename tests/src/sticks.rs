//! A seeded random Commander: new stick positions every control sample, the height triggers and
//! now and then a mode button, turned into motion commands by the remote's own mapping
//! ([`hexapod_remote::mapping::Mapper`]), exactly as frames from the XBee would be.
//!
//! The sit button is never pressed: sitting down ends on the floor, which the checks count as a
//! fall. The generator is SplitMix64, so a seed names a run on every machine.

use hexapod_remote::commander::CommanderFrame;
use hexapod_remote::mapping::{Mapper, MappingConfig};
use hexapod_types::{MotionCommand, buttons};

/// The Commander's stick range (signed byte - 128, about +-102 on the stock remote).
pub const STICK_MAX: i64 = 102;

/// A random remote.
#[derive(Debug, Clone)]
pub struct RandomSticks {
    state: u64,
    mapper: Mapper,
    /// Chance per sample that one mode button is pressed.
    pub mode_press_p: f64,
}

impl RandomSticks {
    /// A remote whose inputs are fixed by `seed`, with the PhantomX mapping.
    pub fn new(seed: u64) -> Self {
        Self {
            state: seed,
            mapper: Mapper::new(MappingConfig::default()),
            // about one mode change every 10 s at 50 Hz
            mode_press_p: 1.0 / 500.0,
        }
    }

    fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    fn stick(&mut self) -> i8 {
        let span = 2 * STICK_MAX as u64 + 1;
        // the range fits an i8 by construction
        let v = (self.next_u64() % span) as i64 - STICK_MAX;
        i8::try_from(v).unwrap_or(0)
    }

    /// The next frame: all four sticks new, triggers random, sometimes a mode button.
    pub fn frame(&mut self) -> CommanderFrame {
        let (rv, rh, lv, lh) = (self.stick(), self.stick(), self.stick(), self.stick());
        let mut b = 0u8;
        let trig = self.next_u64() % 3;
        if trig == 1 {
            b |= buttons::RT;
        } else if trig == 2 {
            b |= buttons::LT;
        }
        if self.unit() < self.mode_press_p {
            const MODES: [u8; 5] = [buttons::R1, buttons::R2, buttons::R3, buttons::L4, buttons::L5];
            b |= MODES[(self.next_u64() % MODES.len() as u64) as usize];
        }
        CommanderFrame::new(rv, rh, lv, lh, b, 0)
    }

    /// The next motion command (header default).
    pub fn command(&mut self) -> MotionCommand {
        let f = self.frame();
        self.mapper.map(&f)
    }
}
