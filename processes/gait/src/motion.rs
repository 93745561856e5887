//! The thesis's equations of leg motion, as plain functions: stance update (3.1), the position
//! ahead of the default stance (3.12, and 4.2's queue distance), stand time and the default stance.
//!
//! Rotation sign: the thesis writes `P R_z(theta / f)` with row vectors; here stance feet turn by
//! `-yaw_rate / f` about the body centre (the body turns left, the feet sweep right in its frame),
//! and the positions "ahead" of the default stance turn by `+s * yaw_rate`, the way the feet will
//! come from. That is the reading in which turning on the spot steps each leg forward of its
//! default, as the thesis's robot does.

use hexapod_types::RobotDescription;

use crate::workspace::LegFrame;

/// Rotates `p` by `angle` about the body's z axis.
#[inline]
pub fn rotate(p: [f64; 2], angle: f64) -> [f64; 2] {
    let (s, c) = angle.sin_cos();
    [c * p[0] - s * p[1], s * p[0] + c * p[1]]
}

/// Equation 3.1: one control period of a stance foot, `R_z(-yaw/f) (P - v/f)`.
#[inline]
pub fn stance_update(p: [f64; 2], velocity: [f64; 2], yaw_rate: f64, dt: f64) -> [f64; 2] {
    rotate(
        [p[0] - velocity[0] * dt, p[1] - velocity[1] * dt],
        -yaw_rate * dt,
    )
}

/// Equation 3.12: the position `s1` seconds of velocity and `s2` seconds of rotation ahead of the
/// default position `d`, `R_z(s2 * yaw) (D + s1 * v)`.
#[inline]
pub fn ahead_of(d: [f64; 2], velocity: [f64; 2], yaw_rate: f64, s1: f64, s2: f64) -> [f64; 2] {
    rotate(
        [d[0] + s1 * velocity[0], d[1] + s1 * velocity[1]],
        s2 * yaw_rate,
    )
}

/// Equation 4.2: how far behind its future default position a foot is.
#[inline]
pub fn queue_distance(
    p: [f64; 2],
    d: [f64; 2],
    velocity: [f64; 2],
    yaw_rate: f64,
    s1: f64,
    s2: f64,
) -> f64 {
    let a = ahead_of(d, velocity, yaw_rate, s1, s2);
    (a[0] - p[0]).hypot(a[1] - p[1])
}

/// How long a leg stands between two swings when `quota` legs swing at a time, each for
/// `lift_s`: six swings per cycle, `quota` at once (thesis: 1 s swings, one leg, every 5th second).
#[inline]
pub fn stand_time_s(quota: u8, lift_s: f64) -> f64 {
    let q = f64::from(quota.clamp(1, 3));
    (6.0 / q - 1.0) * lift_s
}

/// The default stance of `leg` at body height `height_m`, body frame `(x, y)`: the description's
/// per-leg table (cylindrical around the mount, interpolated and clamped) turned into Cartesian.
#[inline]
pub fn default_stance_xy(
    desc: &RobotDescription,
    frame: &LegFrame,
    leg: usize,
    height_m: f64,
) -> [f64; 2] {
    let (r, b) = desc.stance_at(leg, height_m);
    frame.from_polar(r, b)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: [f64; 2], b: [f64; 2]) -> bool {
        (a[0] - b[0]).abs() < 1e-12 && (a[1] - b[1]).abs() < 1e-12
    }

    #[test]
    fn stance_update_translates_by_minus_v_over_f() {
        let p = stance_update([0.2, 0.1], [0.1, -0.05], 0.0, 1.0 / 50.0);
        assert!(close(p, [0.2 - 0.002, 0.1 + 0.001]), "{p:?}");
    }

    #[test]
    fn stance_update_rotates_about_the_body_centre() {
        // Turning left at 0.5 rad/s for 1/50 s: the foot turns by -0.01 rad about the origin,
        // so its distance from the centre is kept and its angle drops by 0.01.
        let p0 = [0.2, 0.1];
        let p = stance_update(p0, [0.0, 0.0], 0.5, 0.02);
        let r0 = p0[0].hypot(p0[1]);
        assert!((p[0].hypot(p[1]) - r0).abs() < 1e-12);
        let da = p[1].atan2(p[0]) - p0[1].atan2(p0[0]);
        assert!((da + 0.01).abs() < 1e-12, "{da}");
    }

    #[test]
    fn stance_update_translates_then_rotates() {
        let (v, w, dt) = ([0.1, 0.02], 0.7, 0.02);
        let p = stance_update([0.15, -0.2], v, w, dt);
        let (x, y) = (0.15 - 0.1 * dt, -0.2 - 0.02 * dt);
        let a = -w * dt;
        let expect = [a.cos() * x - a.sin() * y, a.sin() * x + a.cos() * y];
        assert!(close(p, expect));
    }

    #[test]
    fn ahead_and_queue_distance_follow_eq_4_2() {
        let d = [0.0, 0.276];
        // walking forward at 0.05 m/s: the comparison point is 3 s * 0.05 = 0.15 m ahead of D
        let a = ahead_of(d, [0.05, 0.0], 0.0, 3.0, 1.0);
        assert!(close(a, [0.15, 0.276]));
        // a foot 0.05 m behind its default is 0.2 m behind that point, one 0.05 m ahead 0.1 m
        let behind = queue_distance([-0.05, 0.276], d, [0.05, 0.0], 0.0, 3.0, 1.0);
        let ahead = queue_distance([0.05, 0.276], d, [0.05, 0.0], 0.0, 3.0, 1.0);
        assert!((behind - 0.2).abs() < 1e-12 && (ahead - 0.1).abs() < 1e-12);
        // turning only: the point is rotated by s2 * yaw about the centre
        let a = ahead_of([0.3, 0.0], [0.0, 0.0], 0.2, 3.0, 1.0);
        assert!(close(a, [0.3 * 0.2f64.cos(), 0.3 * 0.2f64.sin()]));
    }

    #[test]
    fn stand_time_matches_the_thesis_example() {
        // 1 s swings: every 5th second with one leg, every 2nd with two, every second with three.
        assert_eq!(stand_time_s(1, 1.0), 5.0);
        assert_eq!(stand_time_s(2, 1.0), 2.0);
        assert_eq!(stand_time_s(3, 1.0), 1.0);
    }

    #[test]
    fn default_stance_interpolates_the_table() {
        let desc = RobotDescription::phantomx();
        let (m, yaw) = desc.mount(1);
        let f = LegFrame::new(m, yaw);
        // LM rows: 0.090 -> 0.176 m, 0.100 -> 0.169 m; half-way 0.1725 m, straight out along +y
        let p = default_stance_xy(&desc, &f, 1, 0.095);
        assert!(close(p, [0.0, 0.1 + 0.1725]), "{p:?}");
        // heights outside the table clamp to its ends
        let low = default_stance_xy(&desc, &f, 1, 0.01);
        assert!(close(low, [0.0, 0.1 + 0.195]), "{low:?}");
        // LF at 45 degrees
        let (m, yaw) = desc.mount(0);
        let p = default_stance_xy(&desc, &LegFrame::new(m, yaw), 0, 0.09);
        let k = 0.176 * std::f64::consts::FRAC_1_SQRT_2;
        assert!(close(p, [0.12 + k, 0.06 + k]), "{p:?}");
    }
}
