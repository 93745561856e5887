//! Swing trajectories: the upper half of an ellipse (thesis eq. 2.8, Listing 3.1) from the foot's
//! position at lift-off to its end position, computed whole at lift-off.
//!
//! The ellipse's parameter `theta` runs from 0 to pi over the swing. Along the ground the foot
//! covers `(1 - cos theta) / 2` of the way (the ellipse's `x = a cos theta` from one end to the
//! other); upwards it rises `b1 sin theta` above the start in the first half and ends
//! `b2 sin theta` above the goal in the second, `b1` the lift height and `b2 = b1 + (z_start -
//! z_goal)` so both halves meet at the top.
//!
//! The way along the ground is interpolated in the leg's cylindrical coordinates (radius and
//! bearing around its coxa axis) rather than on a straight chord: the leg's workspace is a box in
//! those coordinates, so a swing between two points inside it stays inside it (a chord can cut
//! through the inner radius).

use std::f64::consts::PI;

/// One planned swing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Swing {
    /// Start `(radius, bearing)` around the coxa axis and body-frame z.
    pub start: [f64; 3],
    /// End `(radius, bearing, z)`.
    pub end: [f64; 3],
    /// Rise above the start in the first quarter of the ellipse, metres.
    pub b1: f64,
    /// Rise above the goal in the second quarter, metres.
    pub b2: f64,
    /// Control periods the swing lasts.
    pub samples: u32,
    /// Periods done so far (0 at lift-off); fractional when a period moved it on by less than
    /// one, because the servos could not have followed.
    pub done: f64,
    /// Ground height under the start and the end at lift-off (body z), so a body that rises or
    /// tilts during the swing carries the trajectory along.
    pub ground_at_liftoff: [f64; 2],
}

impl Swing {
    /// Plans a swing from `start` to `end` (both `(radius, bearing, z)`) over `samples` periods.
    pub fn new(start: [f64; 3], end: [f64; 3], lift_m: f64, samples: u32) -> Self {
        Self {
            start,
            end,
            b1: lift_m,
            b2: lift_m + (start[2] - end[2]),
            samples: samples.max(1),
            done: 0.0,
            ground_at_liftoff: [start[2], end[2]],
        }
    }

    /// The ellipse parameter now, 0..=pi.
    pub fn theta(&self) -> f64 {
        let n = f64::from(self.samples);
        PI * self.done.clamp(0.0, n) / n
    }

    /// Moves on one period; true once the end has been reached in an earlier period, so the
    /// foot touches down with no swing motion left (a landing that also took a stance step in
    /// the same period would add the two speeds).
    pub fn advance(&mut self) -> bool {
        self.advance_by(1.0)
    }

    /// Moves on by `periods` (0..=1) of the plan; true once the foot is down.
    pub fn advance_by(&mut self, periods: f64) -> bool {
        let n = f64::from(self.samples);
        self.done = (self.done + periods.clamp(0.0, 1.0)).min(n + 1.0);
        self.done > n + 0.5
    }

    /// Periods left until the foot is down, at the planned pace.
    pub fn remaining_periods(&self) -> f64 {
        (f64::from(self.samples) + 1.0 - self.done).max(0.0)
    }

    /// `(radius, bearing, z)` at parameter `theta`, with the ground now at `ground_now` under the
    /// start and the end (body z).
    pub fn point_at(&self, theta: f64, ground_now: [f64; 2]) -> [f64; 3] {
        let theta = theta.clamp(0.0, PI);
        let u = 0.5 * (1.0 - theta.cos());
        let (s, e) = (self.start, self.end);
        let z = if theta <= 0.5 * PI {
            s[2] + self.b1 * theta.sin()
        } else {
            e[2] + self.b2 * theta.sin()
        };
        let shift = (1.0 - u) * (ground_now[0] - self.ground_at_liftoff[0])
            + u * (ground_now[1] - self.ground_at_liftoff[1]);
        [
            s[0] + u * (e[0] - s[0]),
            s[1] + u * (e[1] - s[1]),
            z + shift,
        ]
    }

    /// The point now.
    pub fn point(&self, ground_now: [f64; 2]) -> [f64; 3] {
        self.point_at(self.theta(), ground_now)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const START: [f64; 3] = [0.15, -0.3, -0.09];
    const END: [f64; 3] = [0.19, 0.25, -0.08];

    #[test]
    fn starts_and_ends_where_planned() {
        let s = Swing::new(START, END, 0.03, 15);
        let g = s.ground_at_liftoff;
        let p0 = s.point_at(0.0, g);
        let p1 = s.point_at(PI, g);
        for i in 0..3 {
            assert!((p0[i] - START[i]).abs() < 1e-12);
            assert!((p1[i] - END[i]).abs() < 1e-12);
        }
    }

    #[test]
    fn is_the_upper_half_of_an_ellipse() {
        // b1 = 30 mm; b2 = 30 mm + (start z - end z) = 30 - 10 = 20 mm
        let s = Swing::new(START, END, 0.03, 15);
        assert!((s.b1 - 0.03).abs() < 1e-12 && (s.b2 - 0.02).abs() < 1e-12);
        let g = s.ground_at_liftoff;
        for k in 0..=100 {
            let th = PI * f64::from(k) / 100.0;
            let p = s.point_at(th, g);
            // fraction of the way along the ground, mapped to the ellipse's x in [-1, 1]
            let u = (p[1] - START[1]) / (END[1] - START[1]);
            let x = 1.0 - 2.0 * u; // x = a cos(theta) / a
            let (z0, b) = if th <= PI / 2.0 {
                (START[2], s.b1)
            } else {
                (END[2], s.b2)
            };
            let y = (p[2] - z0) / b;
            assert!((x * x + y * y - 1.0).abs() < 1e-9, "theta {th}: {x} {y}");
            assert!(y >= -1e-12, "upper half");
            // radius and bearing move together
            let ur = (p[0] - START[0]) / (END[0] - START[0]);
            assert!((ur - u).abs() < 1e-9);
        }
        // highest point: 30 mm above the start at the quarter
        let top = s.point_at(PI / 2.0, g);
        assert!((top[2] - (START[2] + 0.03)).abs() < 1e-12);
    }

    #[test]
    fn follows_the_ground_when_the_body_moves() {
        let s = Swing::new(START, END, 0.03, 10);
        let g = s.ground_at_liftoff;
        // the body rose 5 mm: the ground is 5 mm lower in the body frame, so is the landing
        let p = s.point_at(PI, [g[0] - 0.005, g[1] - 0.005]);
        assert!((p[2] - (END[2] - 0.005)).abs() < 1e-12);
    }

    #[test]
    fn advance_counts_to_the_end() {
        let mut s = Swing::new(START, END, 0.03, 3);
        assert!(!s.advance());
        assert!(!s.advance());
        assert!(!s.advance(), "the end is published as a swing point");
        assert!((s.theta() - PI).abs() < 1e-12);
        assert!(s.advance(), "then the foot is down");
    }

    #[test]
    fn a_slowed_pace_moves_part_of_a_period() {
        let mut a = Swing::new(START, END, 0.03, 10);
        let mut b = a;
        a.advance();
        b.advance_by(0.5);
        b.advance_by(0.5);
        assert!((a.theta() - b.theta()).abs() < 1e-12);
        assert!((a.remaining_periods() - 10.0).abs() < 1e-12);
        b.advance_by(0.0);
        assert!(
            (a.theta() - b.theta()).abs() < 1e-12,
            "pace 0 holds the foot"
        );
    }
}
