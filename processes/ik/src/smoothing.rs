//! Movement smoothing (thesis section 2.2): a moving speed per servo so that the three servos of a
//! leg reach their new goals together, at the next sample, and the foot moves on a straight line
//! between set points instead of a curve with a jerk at each end.
//!
//! The AX-12A moving-speed register counts about 0.111 rpm per unit, 1..1023 in joint mode; 0 means
//! "no limit", which is exactly what smoothing must never send, so the smallest value is 1. When a
//! leg's fastest servo would need more than the servo can do (the identified model's speed
//! saturation, thesis Table A.1: 336.88 deg/s, about 506 units; or the register's 1023), the leg's
//! three speeds are scaled down together: the leg arrives late, but its servos still arrive
//! together (a register value above what the motor does would let the slower two arrive first).

use hexapod_types::JOINTS;

/// Degrees per second of one moving-speed unit (0.111 rpm, AX-12A manual).
pub const DEG_S_PER_UNIT: f64 = 0.111 * 360.0 / 60.0;
/// The largest moving-speed register value in joint mode.
pub const MAX_SPEED: u16 = 1023;
/// The smallest value smoothing sends (0 would mean "no limit").
pub const MIN_SPEED: u16 = 1;

/// Moving-speed register values for the move from `previous` to `next` goal ticks in `period_s`,
/// for servos that turn at most `max_deg_s`. Without a previous goal (the first sample) the
/// servos' start is unknown: full speed, which is what they would do without smoothing. A period
/// that is not a positive number also gives full speed rather than a nonsense limit.
pub fn moving_speeds(
    previous: Option<&[u16; JOINTS]>,
    next: &[u16; JOINTS],
    period_s: f64,
    deg_per_tick: f64,
    max_deg_s: f64,
) -> [u16; JOINTS] {
    let mut out = [MAX_SPEED; JOINTS];
    let Some(previous) = previous else {
        return out;
    };
    if !(period_s > 0.0 && period_s.is_finite() && deg_per_tick > 0.0) {
        return out;
    }
    // What the motor can do, in register units (NaN or nonsense: the register's own limit).
    let cap = (max_deg_s / DEG_S_PER_UNIT).clamp(f64::from(MIN_SPEED), f64::from(MAX_SPEED));
    let cap = if cap.is_nan() {
        f64::from(MAX_SPEED)
    } else {
        cap
    };
    for leg in 0..JOINTS / 3 {
        let units: [f64; 3] = core::array::from_fn(|j| {
            let i = leg * 3 + j;
            let delta_deg = f64::from(next[i].abs_diff(previous[i])) * deg_per_tick;
            delta_deg / period_s / DEG_S_PER_UNIT
        });
        let fastest = units.iter().fold(0.0f64, |m, u| m.max(*u));
        let scale = if fastest > cap { cap / fastest } else { 1.0 };
        for (j, u) in units.iter().enumerate() {
            // ceil: a servo a hair too slow would still be moving when the next goal arrives.
            let v = (u * scale)
                .ceil()
                .clamp(f64::from(MIN_SPEED), f64::from(MAX_SPEED));
            out[leg * 3 + j] = v as u16;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const DEG_PER_TICK: f64 = 300.0 / 1024.0;
    /// The identified AX-12A's speed saturation (thesis Table A.1).
    const MAX_DEG_S: f64 = 336.88;

    #[test]
    fn speeds_make_a_legs_servos_arrive_together() {
        let prev = [512; JOINTS];
        let mut next = prev;
        next[0] = 522; // 10 ticks
        next[1] = 532; // 20 ticks
        next[2] = 512; // still
        let s = moving_speeds(Some(&prev), &next, 0.02, DEG_PER_TICK, MAX_DEG_S);
        // 10 ticks = 2.93 deg in 20 ms = 146.5 deg/s = 220 units.
        let expect = (10.0 * DEG_PER_TICK / 0.02 / DEG_S_PER_UNIT).ceil() as u16;
        assert_eq!(s[0], expect);
        assert!((i32::from(s[1]) - 2 * i32::from(s[0])).abs() <= 1, "{s:?}");
        assert_eq!(
            s[2], MIN_SPEED,
            "a still servo holds with the smallest limit, never 0"
        );
        // Time to arrive = distance / speed: the same for both moving servos (to a unit's rounding).
        let t0 = 10.0 * DEG_PER_TICK / (f64::from(s[0]) * DEG_S_PER_UNIT);
        let t1 = 20.0 * DEG_PER_TICK / (f64::from(s[1]) * DEG_S_PER_UNIT);
        assert!(
            t0 <= 0.02 && t1 <= 0.02 && (t0 - t1).abs() < 0.0002,
            "{t0} {t1}"
        );
        assert_eq!(s[3..], [MIN_SPEED; JOINTS - 3]);
    }

    #[test]
    fn too_fast_legs_are_scaled_together_to_what_the_servo_can_do() {
        let prev = [512; JOINTS];
        let mut next = prev;
        next[3] = 812; // 300 ticks in 20 ms: far beyond the servo
        next[4] = 662; // 150 ticks
        let s = moving_speeds(Some(&prev), &next, 0.02, DEG_PER_TICK, MAX_DEG_S);
        // 336.88 deg/s / 0.666 deg/s per unit = 505.8: the fastest runs flat out...
        assert_eq!(s[3], 506, "{s:?}");
        // ...and the other at half of it, so both still arrive together.
        assert!((i32::from(s[4]) - 253).abs() <= 1, "{s:?}");
        // A servo model faster than the register: the register's 1023 is the cap.
        let s = moving_speeds(Some(&prev), &next, 0.02, DEG_PER_TICK, 5000.0);
        assert_eq!(s[3], MAX_SPEED);
        assert!((i32::from(s[4]) - 512).abs() <= 1, "{s:?}");
    }

    #[test]
    fn no_previous_goal_or_bad_period_gives_full_speed() {
        let next = [600; JOINTS];
        assert_eq!(
            moving_speeds(None, &next, 0.02, DEG_PER_TICK, MAX_DEG_S),
            [MAX_SPEED; JOINTS]
        );
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let s = moving_speeds(Some(&[512; JOINTS]), &next, bad, DEG_PER_TICK, MAX_DEG_S);
            assert_eq!(s, [MAX_SPEED; JOINTS], "period {bad}");
        }
    }
}
