//! Levelling the body (thesis mode 6, eq. 2.9 and 3.13) and the floor-angle estimate.
//!
//! The feet stand on a plane that, in the body frame, has roll and pitch equal to the estimate of
//! the floor's angle; a foot at `(x, y)` is raised by `y tan(roll) - x tan(pitch)` (eq. 2.9 on
//! both axes). If the body is not level the IMU reads the difference between the real floor and
//! the estimate, and the estimate moves by `gain` times that reading each period (the thesis's
//! gain of 0.2, which settled in about half a second). The estimate is also what walking on a
//! slope uses (BalanceWalk), through the stance feet's heights.
//!
//! The reading the gait corrects by is the IMU's minus the part of the estimate's last change the
//! body has not taken up yet (a first-order model of the servos' lag, `balance_lag_s`; see the
//! controller's `floor_wanted`), which keeps eq. 2.9 from overshooting behind that lag. Which
//! slopes the legs can take (the workspace, and the body's height) is the controller's part.

/// Height of the floor plane `(roll, pitch)` under body point `(x, y)`, relative to the centre.
#[inline]
pub fn floor_offset(x: f64, y: f64, floor_roll_pitch: [f64; 2]) -> f64 {
    y * floor_roll_pitch[0].tan() - x * floor_roll_pitch[1].tan()
}

/// The gain per period at `rate_hz` that gives the same time constant as `gain` at `reference_hz`.
pub fn gain_at_rate(gain: f64, reference_hz: f64, rate_hz: f64) -> f64 {
    let g = gain.clamp(0.0, 1.0);
    1.0 - (1.0 - g).powf(reference_hz / rate_hz)
}

/// One balancing step: the estimate moves towards levelling the body by `gain` (per axis) times
/// the body's measured roll and pitch, at most `max_step` per axis, kept within `max_angle`.
pub fn balance_step(
    estimate: [f64; 2],
    body_roll_pitch: [f64; 2],
    gain: [f64; 2],
    max_step: f64,
    max_angle: f64,
) -> [f64; 2] {
    std::array::from_fn(|i| {
        let step = (gain[i] * body_roll_pitch[i]).clamp(-max_step, max_step);
        (estimate[i] + step).clamp(-max_angle, max_angle)
    })
}

/// The balancing gain while walking for a tilt `off` (rad) the IMU reads: `slow` up to `from`,
/// `fast` from `to`, linear between. A walk rocks the body by a degree or two as its legs lift
/// and land, which a slow gain keeps out of the estimate; a floor that moved (a step of several
/// degrees) is levelled at the fast one. Both gains are per period.
pub fn walking_gain(off: f64, slow: f64, fast: f64, from: f64, to: f64) -> f64 {
    let a = off.abs();
    if a.is_nan() || a <= from {
        return slow;
    }
    if a >= to || to <= from {
        return fast;
    }
    slow + (fast - slow) * (a - from) / (to - from)
}

/// Moves the estimate back towards level by at most `max_step` per axis (when not balancing).
pub fn relax_step(estimate: [f64; 2], max_step: f64) -> [f64; 2] {
    estimate.map(|e| e - e.clamp(-max_step, max_step))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eq_2_9_raises_the_uphill_feet() {
        let a = 0.1f64;
        // floor rolled left side up: a foot 0.2 m left is raised by 0.2 tan(a)
        assert!((floor_offset(0.0, 0.2, [a, 0.0]) - 0.2 * a.tan()).abs() < 1e-12);
        assert!((floor_offset(0.0, -0.2, [a, 0.0]) + 0.2 * a.tan()).abs() < 1e-12);
        // floor pitched nose down (positive pitch): the front feet go lower
        assert!((floor_offset(0.25, 0.0, [0.0, a]) + 0.25 * a.tan()).abs() < 1e-12);
    }

    #[test]
    fn balancing_converges_on_a_tilted_floor_like_the_thesis() {
        // Closed loop with an ideal plant: the body's roll is the floor's minus the estimate.
        let floor = [0.12, -0.08];
        let mut est = [0.0, 0.0];
        let rate = 80.0; // the thesis's Figure 4.10 rate
        let g = gain_at_rate(0.2, 80.0, rate);
        let mut settled_at = None;
        for k in 0..200 {
            let body = [floor[0] - est[0], floor[1] - est[1]];
            if settled_at.is_none() && body.iter().all(|b: &f64| b.abs() < 0.05 * 0.12) {
                settled_at = Some(k);
            }
            est = balance_step(est, body, [g, g], 1.0, 0.3);
        }
        let k = settled_at.expect("settles");
        // gain 0.2 per period: 0.8^k below 5 % after 14 periods, 0.17 s at 80 Hz (< 0.5 s)
        assert_eq!(k, 14);
        assert!((est[0] - floor[0]).abs() < 1e-9 && (est[1] - floor[1]).abs() < 1e-9);
    }

    #[test]
    fn the_walking_gain_is_slow_for_a_walks_rocking_and_fast_for_a_floor_step() {
        let (slow, fast, from, to) = (0.05, 0.2, 0.02, 0.06);
        for k in 0..=200 {
            let off = -0.1 + 0.2 * f64::from(k) / 200.0;
            let g = walking_gain(off, slow, fast, from, to);
            let a = off.abs();
            if a <= from {
                assert_eq!(g, slow, "{off}");
            } else if a >= to {
                assert_eq!(g, fast, "{off}");
            } else {
                assert!(g > slow && g < fast, "{off}: {g}");
                // symmetric, and growing with the tilt
                assert_eq!(g, walking_gain(-off, slow, fast, from, to));
                assert!(walking_gain(a + 1e-4, slow, fast, from, to) >= g);
            }
        }
        assert_eq!(walking_gain(f64::NAN, slow, fast, from, to), slow);
    }

    #[test]
    fn gain_keeps_its_time_constant_across_rates() {
        assert!((gain_at_rate(0.2, 50.0, 50.0) - 0.2).abs() < 1e-12);
        let g100 = gain_at_rate(0.2, 50.0, 100.0);
        assert!(((1.0 - g100).powi(2) - 0.8).abs() < 1e-12);
    }

    #[test]
    fn steps_and_angles_are_limited() {
        let e = balance_step([0.0, 0.0], [1.0, -1.0], [0.2; 2], 0.01, 0.3);
        assert_eq!(e, [0.01, -0.01]);
        let e = balance_step([0.29, 0.0], [1.0, 0.0], [0.2; 2], 0.1, 0.3);
        assert_eq!(e[0], 0.3);
        let r = relax_step([0.05, -0.001], 0.01);
        assert!((r[0] - 0.04).abs() < 1e-12 && r[1] == 0.0);
    }
}
