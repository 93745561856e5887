//! Swing motion (steps 4 and 7 of [`super::Gait::step`]): how long a planned swing takes, how
//! far it may move on this period, where its foot is now, and its landing.
//!
//! A swing gets enough periods that no joint exceeds the servos' planning speed
//! ([`Gait::swing_samples`]) and slows its pace when the ground under it moved so that the next
//! point would need more ([`Gait::swing_pace`]). It follows the ground as the body rises or tilts,
//! only as far as keeps the foot inside the workspace ([`Gait::swing_point`]), and its landing is
//! kept inside the stance region at the landing's depth now ([`Gait::keep_landing_inside`]).

use hexapod_types::LEGS;

use super::Gait;
use crate::balance::floor_offset;
use crate::swing::Swing;

impl Gait {
    /// Step 4: swings move on (slower than planned if the servos could not follow, e.g. when
    /// the ground under the landing moved), and those that reached their end land.
    pub(super) fn advance_swings(&mut self) {
        for leg in 0..LEGS {
            let pace = self.swing_pace(leg);
            if let Some(s) = self.swings[leg].as_mut()
                && s.advance_by(pace)
            {
                self.feet[leg] = self.swing_point(leg);
                self.swings[leg] = None;
            } else {
                self.keep_landing_inside(leg);
            }
        }
    }

    /// Step 7: the swinging feet take their points on the ellipses, and every target is checked
    /// against the workspace (a correction is counted; it should never happen).
    pub(super) fn place_swings(&mut self) {
        for leg in 0..LEGS {
            if self.swings[leg].is_some() {
                self.feet[leg] = self.swing_point(leg);
            }
            if !self.ws.contains(leg, self.feet[leg]) {
                self.stats.workspace_corrections += 1;
                self.feet[leg] = self.ws.clamp(leg, self.feet[leg]);
            }
        }
    }

    /// Periods a swing needs: at least the lift duration, and long enough that no joint turns
    /// faster than the servos can (the path sampled at 24 points of the ellipse).
    pub(super) fn swing_samples(&self, leg: usize, swing: &Swing) -> u32 {
        const M: u32 = 24;
        let frame = self.ws.frame(leg);
        let g = swing.ground_at_liftoff;
        let mut worst: f64 = 0.0;
        let mut prev: Option<[f64; 3]> = None;
        for k in 0..=M {
            let th = std::f64::consts::PI * f64::from(k) / f64::from(M);
            let [r, b, z] = swing.point_at(th, g);
            let xy = frame.from_polar(r, b);
            let Some(a) = self.angles(leg, [xy[0], xy[1], z]) else {
                continue;
            };
            if let Some(p) = prev {
                for j in 0..3 {
                    worst = worst.max((a[j] - p[j]).abs());
                }
            }
            prev = Some(a);
        }
        // per period the ellipse moves pi / n; between two of the M points it moved pi / M
        let n_speed = f64::from(M) * worst / self.joint_step_rad;
        let n_min = self.cfg.lift_duration_s * self.cfg.rate_hz;
        let n = n_speed.max(n_min).ceil();
        if n.is_finite() {
            n.clamp(2.0, 1e6) as u32
        } else {
            2
        }
    }

    /// How far (in planned periods, 0..=1) a swing may move on this period without any joint
    /// turning faster than the servos allow.
    pub(super) fn swing_pace(&self, leg: usize) -> f64 {
        let Some(sw) = self.swings[leg] else {
            return 1.0;
        };
        let Some(now) = self.angles(leg, self.feet[leg]) else {
            return 1.0;
        };
        let limit = 0.95 * self.joint_step_rad / self.cfg.servo_speed_fraction;
        let ground = self.swing_ground(leg, &sw);
        let frame = self.ws.frame(leg);
        let ok = |dp: f64| {
            let mut t = sw;
            t.advance_by(dp);
            let [r, b, z] = t.point(ground);
            let xy = frame.from_polar(r, b);
            self.angles(leg, [xy[0], xy[1], z])
                .is_none_or(|a| (0..3).all(|j| (a[j] - now[j]).abs() <= limit))
        };
        if ok(1.0) {
            return 1.0;
        }
        super::largest_passing(1.0, 8, ok)
    }

    /// The ground under a swing's start and end now (body z), from the height and floor estimate.
    pub(super) fn swing_ground(&self, leg: usize, s: &Swing) -> [f64; 2] {
        self.swing_ground_at(leg, s, self.height_m, self.floor)
    }

    /// The same for a body at `height` on a floor estimate `floor`.
    pub(super) fn swing_ground_at(
        &self,
        leg: usize,
        s: &Swing,
        height: f64,
        floor: [f64; 2],
    ) -> [f64; 2] {
        let frame = self.ws.frame(leg);
        let a = frame.from_polar(s.start[0], s.start[1]);
        let b = frame.from_polar(s.end[0], s.end[1]);
        [
            -height + floor_offset(a[0], a[1], floor),
            -height + floor_offset(b[0], b[1], floor),
        ]
    }

    /// Keeps a swing's end inside the stance region at the landing's depth now (the body may have
    /// risen or tilted since lift-off).
    pub(super) fn keep_landing_inside(&mut self, leg: usize) {
        let Some(s) = self.swings[leg] else { return };
        let ground = self.swing_ground(leg, &s);
        let depth = -(s.end[2] + ground[1] - s.ground_at_liftoff[1]);
        let (r, b) = self.ws.stance_box(leg, depth).clamp(s.end[0], s.end[1]);
        if let Some(sw) = self.swings[leg].as_mut() {
            sw.end[0] = r;
            sw.end[1] = b;
        }
    }

    /// The swing's point now. It follows the ground under it as the body rises or tilts, but
    /// only as far as keeps it inside the workspace: near the top of the table the inner radius
    /// grows quickly with height, so a swing carried up by a sinking body could otherwise clip
    /// it between the points [`Gait::safe_scale`] looks at.
    pub(super) fn swing_point(&self, leg: usize) -> [f64; 3] {
        let Some(s) = self.swings[leg] else {
            return self.feet[leg];
        };
        let frame = self.ws.frame(leg);
        let at = |g: [f64; 2]| {
            let [r, b, z] = s.point(g);
            let xy = frame.from_polar(r, b);
            [xy[0], xy[1], z]
        };
        let ground = self.swing_ground(leg, &s);
        let p = at(ground);
        if self.ws.contains(leg, p) {
            return p;
        }
        let g0 = s.ground_at_liftoff;
        if !self.ws.contains(leg, at(g0)) {
            return p;
        }
        let part = |k: f64| {
            [
                g0[0] + k * (ground[0] - g0[0]),
                g0[1] + k * (ground[1] - g0[1]),
            ]
        };
        let lo = super::largest_passing(1.0, 12, |m| self.ws.contains(leg, at(part(m))));
        at(part(lo))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::GaitConfig;
    use hexapod_types::RobotDescription;

    fn gait_with_swing(leg: usize, forward_m: f64) -> Gait {
        let mut g = Gait::new(&RobotDescription::phantomx(), GaitConfig::default()).expect("gait");
        let d = g.defaults[leg];
        let end = g.landing(leg, [d[0] + forward_m, d[1]]);
        assert!(g.lift(leg, end));
        g
    }

    #[test]
    fn a_swing_lasts_at_least_the_lift_duration_and_longer_when_the_servos_need_it() {
        let g = gait_with_swing(1, 0.02);
        let n_min = (g.cfg.lift_duration_s * g.cfg.rate_hz).ceil() as u32;
        let short = g.swings[1].expect("swing");
        assert_eq!(short.samples, n_min, "a short step: the lift duration");
        // a long one (the whole region) at a low servo speed needs more periods
        let cfg = GaitConfig {
            servo_speed_fraction: 0.2,
            ..GaitConfig::default()
        };
        let mut g = Gait::new(&RobotDescription::phantomx(), cfg).expect("gait");
        let d = g.defaults[1];
        let end = g.landing(1, [d[0] + 0.06, d[1]]);
        assert!(g.lift(1, end));
        assert!(g.swings[1].expect("swing").samples > n_min);
    }

    #[test]
    fn a_swing_starts_where_the_foot_stood_and_lands_after_its_periods() {
        let mut g = gait_with_swing(1, 0.02);
        let start = g.feet[1];
        let p = g.swing_point(1);
        for i in 0..3 {
            assert!((p[i] - start[i]).abs() < 1e-12, "{p:?} {start:?}");
        }
        let n = g.swings[1].expect("swing").samples;
        for k in 0..n {
            assert_eq!(g.swing_pace(1), 1.0, "nothing moved: the planned pace");
            g.advance_swings();
            assert!(
                g.swings[1].is_some(),
                "still in the air after {} periods",
                k + 1
            );
            g.place_swings();
        }
        let end = g.swings[1].expect("swing").end;
        g.advance_swings();
        assert!(
            g.swings[1].is_none(),
            "down one period after its end was published"
        );
        let (r, b) = g.ws.frame(1).polar([g.feet[1][0], g.feet[1][1]]);
        assert!((r - end[0]).abs() < 1e-12 && (b - end[1]).abs() < 1e-12);
        assert_eq!(g.stats.workspace_corrections, 0);
    }

    #[test]
    fn a_swing_follows_the_ground_when_the_body_rises() {
        let mut g = gait_with_swing(1, 0.02);
        let before = g.swing_point(1);
        g.height_m += 0.004;
        let after = g.swing_point(1);
        assert!(
            (after[2] - (before[2] - 0.004)).abs() < 1e-12,
            "{before:?} {after:?}"
        );
    }

    #[test]
    fn a_landing_moved_out_of_the_stance_region_is_brought_back() {
        let mut g = gait_with_swing(1, 0.02);
        if let Some(s) = g.swings[1].as_mut() {
            s.end[0] += 0.2; // far beyond the outer radius
        }
        g.keep_landing_inside(1);
        let s = g.swings[1].expect("swing");
        let depth = -s.end[2];
        let bx = g.ws.stance_box(1, depth);
        assert!(
            (s.end[0] - bx.r_hi).abs() < 1e-6,
            "{} against {}",
            s.end[0],
            bx.r_hi
        );
    }
}
