//! What random bytes on the Commander link turn into, with the frame filter and without it.
//!
//! The 8-bit checksum lets about one candidate frame in 256 through, so noise on the XBee link
//! makes false frames now and then. This test feeds a fixed-seed stream through the whole remote
//! (decoder, frame filter, mapping, as `CommanderLink` does for the `serial` subcommand): genuine
//! frames every 33 ms from a simulated operator (sticks moving no faster than a thumb, RT / LT held
//! now and then, one of the six side buttons (what the sticks do, the gait, three modes and sit)
//! pressed for four frames every three seconds), with bursts
//! of uniformly random bytes between them, so the decoder falls out of sync and back in. Bytes are
//! fed one at a time, so the command after every decoded frame is seen.
//!
//! It counts what no genuine frame asked for, comparing with the genuine frames alone mapped
//! without noise (what the operator asked for): a change of the gait mode to another than the
//! operator's, a sit while the operator's robot stands, a stand while it sits, a change of the
//! height rate to a value none of the latest three genuine frames held, a change of what the
//! sticks do (walk, translate, rotate, single leg) or of the gait that the operator's did not
//! make, and a stick jump (a step of the commanded velocity or yaw rate larger than the filter's
//! rate limit allows, while the sticks keep their meaning). Run with `--nocapture` to see the counts; the README quotes them.

use hexapod_remote::commander::CommanderFrame;
use hexapod_remote::frame_filter::{FrameFilter, STICK_STEP_MAX};
use hexapod_remote::mapping::{CommanderLink, Mapper, MappingConfig};
use hexapod_types::{MotionCommand, buttons, link, motion_flags};

const SEED: u64 = 0x5EED_0014_C0DE_F00D;
/// Random bytes in the stream (the issue asks for at least 10^6).
const NOISE_BYTES: u64 = 4_000_000;
const FRAME_NS: u64 = 33_000_000;
/// The operator's largest stick step per frame: a quick thumb (see `STICK_STEP_MAX`).
const THUMB_STEP: i64 = 30;
const PRESS_EVERY: u64 = 90;
const PRESS_FRAMES: u64 = 4;

/// xorshift64*: small, fixed, and the same on every machine.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

#[derive(Debug, Default, Clone, Copy)]
struct Counts {
    noise_bytes: u64,
    genuine_frames: u64,
    decoded_frames: u64,
    false_frames: u64,
    false_modes: u64,
    false_sits: u64,
    false_stands: u64,
    false_heights: u64,
    stick_jumps: u64,
    max_velocity_step: f64,
    max_yaw_step: f64,
    presses: u64,
    presses_missed: u64,
    /// Changes of what the sticks do, or of the gait or the held leg, that the operator's
    /// mapper did not make.
    false_controls: u64,
}

fn run(filter: FrameFilter) -> Counts {
    let config = MappingConfig::default();
    // The largest command step a stick moving STICK_STEP_MAX per frame can give: the axis map's
    // slope is 1 / (full_scale - dead_band), and the two left-stick axes add up at most as a
    // diagonal (the projection onto the unit disc only shortens steps).
    let slope = 1.0 / f64::from(config.full_scale - config.dead_band);
    let step = f64::from(STICK_STEP_MAX) * slope;
    let velocity_bound = config.max_speed_m_s * step * 2f64.sqrt() + 1e-9;
    let yaw_bound = config.max_yaw_rate_rad_s * step + 1e-9;

    let mut rng = Rng(SEED);
    let mut link = CommanderLink::with_filter(config, filter);
    // What the operator asks for: the genuine frames alone, mapped without noise.
    let mut operator = Mapper::new(config);
    let mut c = Counts::default();
    let mut sticks = [0i64; 4];
    let mut top = 0u8;
    let mut press = 0u8;
    let mut asked = operator.map(&CommanderFrame::default());
    let mut asked_heights = [0.0f64; 3];
    let mut last = link.poll(0).command;
    let mut last_control = link.control();
    let mut t = 0u64;
    let side = [
        buttons::R1,
        buttons::R2,
        buttons::R3,
        buttons::L4,
        buttons::L5,
        buttons::L6,
    ];
    while c.noise_bytes < NOISE_BYTES {
        let k = c.genuine_frames;
        t += FRAME_NS;
        // The operator's next frame.
        for s in &mut sticks {
            let d = rng.below(2 * THUMB_STEP as u64 + 1) as i64 - THUMB_STEP;
            *s = (*s + d).clamp(-100, 100);
        }
        if rng.below(60) == 0 {
            top = [0, buttons::RT, buttons::LT][rng.below(3) as usize];
        }
        if k % PRESS_EVERY == 0 {
            press = side[rng.below(side.len() as u64) as usize];
            c.presses += 1;
        }
        if k % PRESS_EVERY == PRESS_FRAMES {
            press = 0;
        }
        if k % PRESS_EVERY == PRESS_FRAMES + 4
            && (last.mode, last.flags, last.gait, link.control())
                != (asked.mode, asked.flags, asked.gait, operator.control())
        {
            c.presses_missed += 1;
        }
        let genuine = CommanderFrame::new(
            sticks[0] as i8,
            sticks[1] as i8,
            sticks[2] as i8,
            sticks[3] as i8,
            top | press,
            0,
        );
        asked = operator.map(&genuine);
        asked_heights = [asked_heights[1], asked_heights[2], asked.height_rate_m_s];
        // Noise first, in about half the gaps, then the frame; one byte at a time.
        let mut bytes = Vec::new();
        if rng.below(2) == 0 {
            let n = 1 + rng.below(64);
            bytes.extend((0..n).map(|_| rng.next() as u8));
            c.noise_bytes += n;
        }
        bytes.extend_from_slice(&genuine.raw);
        c.genuine_frames += 1;
        for b in bytes {
            if link.feed(&[b], t) == 0 {
                continue;
            }
            c.decoded_frames += 1;
            let state = link.poll(t);
            let f = state.frame;
            let raw =
                CommanderFrame::new(f.right_v, f.right_h, f.left_v, f.left_h, f.buttons, f.ext);
            if raw != genuine {
                c.false_frames += 1;
            }
            let now = state.command;
            tally(&mut c, &last, &now, &asked, &asked_heights);
            let control = link.control();
            if (control, now.gait) != (last_control, last.gait)
                && (control, now.gait) != (operator.control(), asked.gait)
            {
                c.false_controls += 1;
            }
            // a genuine press of R1 changes what the sticks mean: the command then jumps by
            // design, once (its press is checked as the modes' are)
            let same_meaning = control == last_control;
            last_control = control;
            let dv = (now.velocity_m_s[0] - last.velocity_m_s[0])
                .hypot(now.velocity_m_s[1] - last.velocity_m_s[1]);
            let dyaw = (now.yaw_rate_rad_s - last.yaw_rate_rad_s).abs();
            c.max_velocity_step = c.max_velocity_step.max(dv);
            c.max_yaw_step = c.max_yaw_step.max(dyaw);
            if same_meaning && (dv > velocity_bound || dyaw > yaw_bound) {
                c.stick_jumps += 1;
            }
            last = now;
        }
        assert_eq!(link.poll(t).frame.link, link::OK, "frame {k}: link lost");
    }
    c
}

fn tally(
    c: &mut Counts,
    last: &MotionCommand,
    now: &MotionCommand,
    asked: &MotionCommand,
    asked_heights: &[f64; 3],
) {
    if now.mode != last.mode && now.mode != asked.mode {
        c.false_modes += 1;
    }
    let sits = |m: &MotionCommand| m.flags & motion_flags::SIT != 0;
    let (was, is, wanted) = (sits(last), sits(now), sits(asked));
    if !was && is && !wanted {
        c.false_sits += 1;
    }
    if was && !is && wanted {
        c.false_stands += 1;
    }
    if now.height_rate_m_s != last.height_rate_m_s && !asked_heights.contains(&now.height_rate_m_s)
    {
        c.false_heights += 1;
    }
}

fn per_million(n: u64, of: u64) -> f64 {
    n as f64 * 1e6 / of as f64
}

fn show(name: &str, c: &Counts) {
    println!(
        "{name}: {} noise bytes, {} genuine frames, {} decoded ({} false); per 10^6 noise bytes: \
         mode {:.1}, sit {:.1}, stand {:.1}, height {:.1}, stick jumps {:.1}, controls {:.1} \
         (totals {} {} {} {} {} {}); largest step {:.3} m/s, {:.3} rad/s; {} presses, {} missed",
        c.noise_bytes,
        c.genuine_frames,
        c.decoded_frames,
        c.false_frames,
        per_million(c.false_modes, c.noise_bytes),
        per_million(c.false_sits, c.noise_bytes),
        per_million(c.false_stands, c.noise_bytes),
        per_million(c.false_heights, c.noise_bytes),
        per_million(c.stick_jumps, c.noise_bytes),
        per_million(c.false_controls, c.noise_bytes),
        c.false_modes,
        c.false_sits,
        c.false_stands,
        c.false_heights,
        c.stick_jumps,
        c.false_controls,
        c.max_velocity_step,
        c.max_yaw_step,
        c.presses,
        c.presses_missed,
    );
}

#[test]
fn random_bytes_change_no_mode_no_sit_no_stand_and_make_no_stick_jump() {
    let before = run(FrameFilter::passthrough());
    let after = run(FrameFilter::new());
    show("before (no filter)", &before);
    show("after (frame filter)", &after);
    // The stream is the same: the filter changes what frames mean, not which are decoded.
    assert_eq!(
        (before.noise_bytes, before.decoded_frames),
        (after.noise_bytes, after.decoded_frames)
    );
    assert!(before.noise_bytes >= 1_000_000);
    // The test sees the problem: unfiltered, false frames do become commands.
    assert!(
        before.decoded_frames > before.genuine_frames,
        "no false frame got through: the test proves nothing"
    );
    assert!(
        before.false_modes > 0 && before.false_sits > 0,
        "{before:?}"
    );
    assert!(before.stick_jumps > 0, "{before:?}");
    assert!(before.false_controls > 0, "{before:?}");
    // With the filter: nothing that no genuine frame asked for.
    assert_eq!(
        (
            after.false_modes,
            after.false_sits,
            after.false_stands,
            after.false_heights,
            after.stick_jumps,
            after.false_controls
        ),
        (0, 0, 0, 0, 0, 0),
        "{after:?}"
    );
    // And the genuine presses still get through the noise.
    assert_eq!(after.presses_missed, 0, "{after:?}");
}
