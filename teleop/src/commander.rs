//! The ArbotiX Commander frame: a streaming decoder that never blocks and never panics.
//!
//! The Commander sends one 8-byte frame about every 33 ms at 38400 baud over the XBee
//! (`reference/hardware.md`): `FF, right V, right H, left V, left H, buttons, ext, checksum`, with
//! `sum(bytes 1..=7) mod 256 == 255`. The decoder takes whatever bytes a non-blocking read returned
//! (one byte, half a frame, three frames and some noise) and hands out every valid frame.
//!
//! Like the stock firmware parser it waits for 0xFF, skips extra 0xFF bytes before the first data
//! byte, and drops a frame with a bad checksum. Unlike it, a rejected frame is not thrown away whole:
//! the decoder looks for the next 0xFF inside the rejected bytes and starts again there, so a noise
//! byte that looked like a start byte costs at most that one frame, not the real frame behind it.

/// The start byte of every frame.
pub const START: u8 = 0xFF;
/// The length of a frame including the start byte.
pub const FRAME_LEN: usize = 8;

/// One valid Commander frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CommanderFrame {
    /// The eight bytes as received (start byte first).
    pub raw: [u8; FRAME_LEN],
}

impl CommanderFrame {
    /// A frame with the given signed stick values, buttons and ext byte (checksum computed).
    pub fn new(right_v: i8, right_h: i8, left_v: i8, left_h: i8, buttons: u8, ext: u8) -> Self {
        let mut raw = [
            START,
            stick_byte(right_v),
            stick_byte(right_h),
            stick_byte(left_v),
            stick_byte(left_h),
            buttons,
            ext,
            0,
        ];
        raw[7] = checksum(&raw[1..7]);
        Self { raw }
    }

    /// Right stick vertical, signed (byte - 128; up is positive).
    pub fn right_v(&self) -> i8 {
        signed(self.raw[1])
    }
    /// Right stick horizontal, signed (right is positive).
    pub fn right_h(&self) -> i8 {
        signed(self.raw[2])
    }
    /// Left stick vertical, signed (up is positive).
    pub fn left_v(&self) -> i8 {
        signed(self.raw[3])
    }
    /// Left stick horizontal, signed (right is positive).
    pub fn left_h(&self) -> i8 {
        signed(self.raw[4])
    }
    /// Button bits (see `hexapod_types::buttons`).
    pub fn buttons(&self) -> u8 {
        self.raw[5]
    }
    /// The extended byte (0 on the stock remote).
    pub fn ext(&self) -> u8 {
        self.raw[6]
    }
    /// True when the checksum of `raw` is valid (always, for frames the decoder hands out).
    pub fn checksum_ok(&self) -> bool {
        self.raw[0] == START && sum(&self.raw[1..8]) == 255
    }
}

/// The byte a signed stick value is sent as.
pub fn stick_byte(v: i8) -> u8 {
    (i16::from(v) + 128) as u8
}

fn signed(b: u8) -> i8 {
    (i16::from(b) - 128) as i8
}

fn sum(bytes: &[u8]) -> u8 {
    bytes.iter().fold(0u8, |a, b| a.wrapping_add(*b))
}

/// The checksum byte for data bytes 1..=6.
pub fn checksum(data: &[u8]) -> u8 {
    255u8.wrapping_sub(sum(data))
}

/// What the decoder has seen since it was created.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DecoderStats {
    /// Valid frames handed out.
    pub frames_ok: u32,
    /// Frames dropped for a bad checksum.
    pub frames_bad: u32,
    /// Bytes thrown away while looking for a start byte (including rejected frames' bytes).
    pub bytes_skipped: u32,
}

/// The streaming decoder.
#[derive(Debug, Clone, Default)]
pub struct Decoder {
    buf: [u8; FRAME_LEN],
    len: usize,
    stats: DecoderStats,
}

impl Decoder {
    /// A decoder waiting for a start byte.
    pub fn new() -> Self {
        Self::default()
    }

    /// The counters so far.
    pub fn stats(&self) -> DecoderStats {
        self.stats
    }

    /// Feeds bytes; calls `on_frame` for every valid frame completed by them, in order.
    pub fn feed(&mut self, bytes: &[u8], mut on_frame: impl FnMut(CommanderFrame)) {
        for &b in bytes {
            self.push_byte(b, &mut on_frame);
        }
    }

    /// Feeds bytes and returns the valid frames completed by them.
    pub fn feed_collect(&mut self, bytes: &[u8]) -> Vec<CommanderFrame> {
        let mut out = Vec::new();
        self.feed(bytes, |f| out.push(f));
        out
    }

    fn push_byte(&mut self, b: u8, on_frame: &mut impl FnMut(CommanderFrame)) {
        match self.len {
            0 => {
                if b == START {
                    self.buf[0] = b;
                    self.len = 1;
                } else {
                    self.skip(1);
                }
            }
            // Extra start bytes before the first data byte are the stock protocol's padding.
            1 if b == START => self.skip(1),
            _ => {
                self.buf[self.len] = b;
                self.len += 1;
                if self.len == FRAME_LEN {
                    self.finish(on_frame);
                }
            }
        }
    }

    fn finish(&mut self, on_frame: &mut impl FnMut(CommanderFrame)) {
        let frame = CommanderFrame { raw: self.buf };
        self.len = 0;
        if frame.checksum_ok() {
            self.stats.frames_ok = self.stats.frames_ok.saturating_add(1);
            on_frame(frame);
            return;
        }
        self.stats.frames_bad = self.stats.frames_bad.saturating_add(1);
        // Resync inside the rejected bytes: the real frame may start at a later 0xFF. Replaying at
        // most seven bytes, each replay shorter than the last, so this ends.
        let rest = frame.raw;
        match rest[1..].iter().position(|b| *b == START) {
            Some(p) => {
                self.skip(p as u32 + 1);
                for &b in &rest[p + 1..] {
                    self.push_byte(b, on_frame);
                }
            }
            None => self.skip(FRAME_LEN as u32),
        }
    }

    fn skip(&mut self, n: u32) {
        self.stats.bytes_skipped = self.stats.bytes_skipped.saturating_add(n);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn frame(rv: i8, rh: i8, lv: i8, lh: i8, b: u8) -> CommanderFrame {
        CommanderFrame::new(rv, rh, lv, lh, b, 0)
    }

    #[test]
    fn a_valid_frame_decodes_with_signed_sticks_and_buttons() {
        // Hand-built bytes: sticks 228/28/128/200, buttons RT|R1, ext 0.
        let data = [228u8, 28, 128, 200, 0x41, 0];
        let chk = 255u8.wrapping_sub(data.iter().fold(0u8, |a, b| a.wrapping_add(*b)));
        let mut bytes = vec![0xFF];
        bytes.extend_from_slice(&data);
        bytes.push(chk);
        let mut d = Decoder::new();
        let got = d.feed_collect(&bytes);
        assert_eq!(got.len(), 1);
        let f = got[0];
        assert_eq!(
            (f.right_v(), f.right_h(), f.left_v(), f.left_h()),
            (100, -100, 0, 72)
        );
        assert_eq!((f.buttons(), f.ext()), (0x41, 0));
        assert_eq!(
            d.stats(),
            DecoderStats {
                frames_ok: 1,
                frames_bad: 0,
                bytes_skipped: 0
            }
        );
    }

    #[test]
    fn extremes_of_the_stick_range_round_trip() {
        let f = frame(-128, 127, 0, -1, 0xFF);
        assert_eq!(f.raw[1..5], [0, 255, 128, 127]);
        let got = Decoder::new().feed_collect(&f.raw);
        assert_eq!(got, vec![f]);
        assert_eq!((got[0].right_v(), got[0].right_h()), (-128, 127));
    }

    #[test]
    fn frames_split_across_reads_decode_once() {
        let a = frame(10, -20, 30, -40, 0x08);
        let b = frame(-5, 5, 0, 0, 0x80);
        let mut stream = a.raw.to_vec();
        stream.extend_from_slice(&b.raw);
        for cut in 0..stream.len() {
            let mut d = Decoder::new();
            let mut got = d.feed_collect(&stream[..cut]);
            got.extend(d.feed_collect(&stream[cut..]));
            assert_eq!(got, vec![a, b], "cut at {cut}");
        }
        // One byte per read, as a slow UART gives them.
        let mut d = Decoder::new();
        let got: Vec<_> = stream.iter().flat_map(|b| d.feed_collect(&[*b])).collect();
        assert_eq!(got, vec![a, b]);
    }

    #[test]
    fn garbage_before_and_between_frames_is_skipped() {
        let a = frame(1, 2, 3, 4, 0);
        let mut stream = vec![0x00, 0x13, 0x80, 0x7F];
        stream.extend_from_slice(&a.raw);
        stream.extend_from_slice(&[0x55, 0xAA]);
        stream.extend_from_slice(&a.raw);
        let mut d = Decoder::new();
        assert_eq!(d.feed_collect(&stream), vec![a, a]);
        assert_eq!(d.stats().bytes_skipped, 6);
        assert_eq!(d.stats().frames_bad, 0);
    }

    #[test]
    fn a_wrong_checksum_is_dropped_and_the_next_frame_still_decodes() {
        let a = frame(10, 20, 30, 40, 0x01);
        let mut bad = a.raw;
        bad[7] = bad[7].wrapping_add(1);
        let mut stream = bad.to_vec();
        stream.extend_from_slice(&a.raw);
        let mut d = Decoder::new();
        assert_eq!(d.feed_collect(&stream), vec![a]);
        assert_eq!(d.stats().frames_bad, 1);
        assert_eq!(d.stats().frames_ok, 1);
        // A corrupted data byte, too.
        let mut bad = a.raw;
        bad[3] ^= 0x10;
        assert!(d.feed_collect(&bad).is_empty());
        assert_eq!(d.stats().frames_bad, 2);
    }

    #[test]
    fn runs_of_start_bytes_are_skipped() {
        let a = frame(0, 0, 50, -50, 0x20);
        let mut stream = vec![0xFF; 9];
        stream.extend_from_slice(&a.raw[1..]);
        let mut d = Decoder::new();
        assert_eq!(d.feed_collect(&stream), vec![a]);
        assert_eq!(d.stats().bytes_skipped, 8);
    }

    #[test]
    fn a_false_start_byte_does_not_swallow_the_real_frame() {
        // A noise 0xFF three bytes before the real frame: the first candidate frame fails its
        // checksum, and the decoder finds the real one inside the rejected bytes.
        let a = frame(12, -34, 56, -78, 0x02);
        let mut stream = vec![0xFF, 0x01, 0x02];
        stream.extend_from_slice(&a.raw);
        let mut d = Decoder::new();
        assert_eq!(d.feed_collect(&stream), vec![a]);
        assert_eq!(d.stats().frames_bad, 1);
        assert_eq!(d.stats().bytes_skipped, 3);
    }

    proptest! {
        #[test]
        fn random_bytes_never_panic_and_accepted_frames_are_valid(
            bytes in proptest::collection::vec(any::<u8>(), 0..600),
            cuts in proptest::collection::vec(0usize..600, 0..10),
        ) {
            let mut d = Decoder::new();
            let mut cuts = cuts;
            cuts.push(bytes.len());
            cuts.sort_unstable();
            let mut start = 0;
            let mut got = Vec::new();
            for c in cuts {
                let c = c.min(bytes.len());
                if c < start { continue; }
                got.extend(d.feed_collect(&bytes[start..c]));
                start = c;
            }
            for f in &got {
                prop_assert!(f.checksum_ok());
            }
            prop_assert_eq!(got.len() as u32, d.stats().frames_ok);
        }

        #[test]
        fn valid_frames_inside_noise_are_all_found(
            frames in proptest::collection::vec((any::<i8>(), any::<i8>(), any::<i8>(), any::<i8>(), any::<u8>()), 1..20),
            noise in proptest::collection::vec(0u8..0xFF, 0..8),
        ) {
            // Noise without 0xFF between frames must never cost a frame. A right_v of 127 is sent as
            // 0xFF, which the protocol cannot tell from padding: the stock remote never sends it.
            let frames: Vec<CommanderFrame> = frames
                .into_iter()
                .map(|(a, b, c, e, bt)| frame(a.min(126), b, c, e, bt))
                .collect();
            let mut stream = Vec::new();
            for f in &frames {
                stream.extend_from_slice(&noise);
                stream.extend_from_slice(&f.raw);
            }
            let got = Decoder::new().feed_collect(&stream);
            prop_assert_eq!(got, frames);
        }
    }
}
