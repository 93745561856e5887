//! The arithmetic every stick source shares (the Commander's sticks, a gamepad's axes): the dead
//! band, and a planar velocity no faster on a diagonal than straight ahead.

/// `x` with a dead band of `dead_band` out of a full scale of `full` (same units as `x`): exactly
/// 0 inside the band, growing from 0 at its edge to exactly ±1 at `full`, ±1 beyond.
pub fn dead_band(x: f64, dead_band: f64, full: f64) -> f64 {
    if x.abs() <= dead_band {
        return 0.0;
    }
    (x.signum() * (x.abs() - dead_band) / (full - dead_band)).clamp(-1.0, 1.0)
}

/// The velocity of stick deflections `x` (forward) and `y` (left), each -1..1, at `max_speed`:
/// the pair is limited to length 1 first, so a full diagonal is `max_speed`, not 1.41 times it.
pub fn planar_velocity(x: f64, y: f64, max_speed: f64) -> [f64; 2] {
    let n = x.hypot(y);
    let (x, y) = if n > 1.0 { (x / n, y / n) } else { (x, y) };
    [x * max_speed, y * max_speed]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_dead_band_is_zero_inside_continuous_at_its_edge_and_full_at_full_scale() {
        for (db, full) in [(8.0, 100.0), (0.15, 1.0), (0.0, 1.0), (0.9, 1.0)] {
            for k in -300..=300 {
                let x = f64::from(k) / 200.0 * full;
                let y = dead_band(x, db, full);
                assert!((-1.0..=1.0).contains(&y), "{x}: {y}");
                if x.abs() <= db {
                    assert_eq!(y, 0.0);
                } else {
                    assert_eq!(y.signum(), x.signum());
                }
                if x.abs() >= full {
                    assert_eq!(y.abs(), 1.0, "{x}");
                }
            }
            // just past the edge, just above 0; monotonic outwards
            let e = dead_band(db + 1e-9 * full, db, full);
            assert!(e > 0.0 && e < 1e-6, "{db}: {e}");
            let mut last = 0.0;
            for k in 0..=100 {
                let y = dead_band(full * f64::from(k) / 100.0, db, full);
                assert!(y >= last);
                last = y;
            }
        }
    }

    #[test]
    fn no_direction_is_faster_than_straight_ahead() {
        for k in 0..360 {
            let a = f64::from(k).to_radians();
            for r in [0.0, 0.3, 1.0, 1.5] {
                let v = planar_velocity(r * a.cos(), r * a.sin(), 0.1);
                let speed = v[0].hypot(v[1]);
                assert!(speed <= 0.1 + 1e-12, "{k} deg, {r}: {speed}");
                if r <= 1.0 {
                    assert!((speed - 0.1 * r).abs() < 1e-12, "{k} deg, {r}: {speed}");
                }
                // the direction is kept
                if r > 0.0 {
                    assert!((v[1].atan2(v[0]) - a.sin().atan2(a.cos())).abs() < 1e-9);
                }
            }
        }
    }
}
