//! Stance (step 5 of [`super::Gait::step`]): the feet on the ground move by eq. 3.1 with their
//! heights on the floor estimate, scaled so none leaves its workspace or outruns the servos.
//!
//! Two scales: ahead of time ([`Gait::anticipate`]) when a foot would reach its boundary before
//! it may lift (a neighbour or the other front or rear leg is in the air, or the quota is full),
//! and exactly ([`Gait::safe_scale`]) so that no stance foot leaves the region from which it can
//! still lift this period and no joint turns faster than the servos can. The body's height and
//! tilt move with the same fraction; when they alone would take a foot out, they hold for the
//! period and the body walks ([`Gait::move_stance`]).

use hexapod_types::LEGS;

use super::{BodyPose, Gait};
use crate::balance::floor_offset;
use crate::motion::stance_update;
use crate::quota::lift_allowed;

impl Gait {
    /// Step 5: moves the stance feet by the limited motion `(v, w)` and the change to the pose
    /// `pose_next` ([`super::pose`]), and towards this period's height and floor targets,
    /// scaled as the module docs say, and keeps what was made as the body's velocity, yaw rate,
    /// pose, height and floor estimate. Returns the fraction of the command's motion made (1:
    /// all of it; 0: halted).
    pub(super) fn move_stance(
        &mut self,
        v: [f64; 2],
        w: f64,
        pose_next: BodyPose,
        h_target: f64,
        floor_target: [f64; 2],
    ) -> f64 {
        let dt = self.dt;
        let (v_wanted, w_wanted) = (v, w);
        let ahead = self.anticipate(v, w);
        let v = [v[0] * ahead, v[1] * ahead];
        let w = w * ahead;
        let (pv, pw) = self.pose.motion_to(&pose_next, dt);
        let (mut h_target, mut floor_target, mut pose_next) = (h_target, floor_target, pose_next);
        let (tv, tw) = ([v[0] + pv[0], v[1] + pv[1]], w + pw);
        let posing = pose_next != self.pose;
        let mut s_exact = self.safe_scale(tv, tw, h_target, floor_target, posing);
        if s_exact <= 0.0 && (v[0] != 0.0 || v[1] != 0.0 || w != 0.0) {
            // the body's height, tilt or pose would take a foot out however little the body
            // walks (at the limit of the legs' reach, where a noisy estimate pushes every
            // period): hold them this period and walk, rather than halt for good
            let s_hold = self.safe_scale(v, w, self.height_m, self.floor, false);
            if s_hold > 0.0 {
                (h_target, floor_target, pose_next, s_exact) =
                    (self.height_m, self.floor, self.pose, s_hold);
            }
        }
        let (pv, pw) = self.pose.motion_to(&pose_next, dt);
        let (v, w) = ([v[0] * s_exact, v[1] * s_exact], w * s_exact);
        let moved_v = [v[0] + s_exact * pv[0], v[1] + s_exact * pv[1]];
        let moved_w = w + s_exact * pw;
        let h = self.height_m + s_exact * (h_target - self.height_m);
        let floor = [
            self.floor[0] + s_exact * (floor_target[0] - self.floor[0]),
            self.floor[1] + s_exact * (floor_target[1] - self.floor[1]),
        ];
        for leg in 0..LEGS {
            if self.swings[leg].is_none() && !self.is_held(leg) {
                self.feet[leg] = self.moved(self.feet[leg], moved_v, moved_w, h, floor);
            }
        }
        self.stats.wanted_path_m += v_wanted[0].hypot(v_wanted[1]) * dt;
        self.stats.moved_path_m += v[0].hypot(v[1]) * dt;
        self.stats.wanted_turn_rad += w_wanted.abs() * dt;
        self.stats.moved_turn_rad += w.abs() * dt;
        self.velocity = v;
        self.yaw_rate = w;
        self.pose_motion = ([s_exact * pv[0], s_exact * pv[1]], s_exact * pw);
        self.pose = self.pose.lerp(&pose_next, s_exact);
        self.height_m = h;
        self.floor = floor;
        // what of the estimate the body has taken up by the next IMU reading
        for (seen, f) in self.floor_seen.iter_mut().zip(floor) {
            *seen += self.floor_follow * (f - *seen);
        }
        self.update_defaults();
        ahead * s_exact
    }

    /// A stance foot after one period of motion (eq. 3.1) standing on the floor estimate.
    #[inline]
    pub(super) fn moved(
        &self,
        p: [f64; 3],
        v: [f64; 2],
        w: f64,
        height: f64,
        floor: [f64; 2],
    ) -> [f64; 3] {
        let xy = stance_update([p[0], p[1]], v, w, self.dt);
        [xy[0], xy[1], -height + floor_offset(xy[0], xy[1], floor)]
    }

    /// The largest fraction of this period's motion (velocity, yaw, height and floor changes
    /// together) that keeps every stance foot liftable and within the servos' speed.
    /// `posing`: the motion holds a change of the body's pose.
    pub(super) fn safe_scale(
        &self,
        v: [f64; 2],
        w: f64,
        h: f64,
        floor: [f64; 2],
        posing: bool,
    ) -> f64 {
        let step_max = self.joint_step_rad;
        // Swings are planned within `step_max`; what the body's rising or tilting adds to them
        // may use the servos' headroom, never more. A change of pose is asked for, not a
        // correction the floor forces: it keeps the swings within the planning bound (its
        // tilting while a leg swings took the headroom to the servo-side limit at 200 Hz).
        let swing_max = if posing {
            step_max
        } else {
            0.95 * step_max / self.cfg.servo_speed_fraction
        };
        let now: [Option<[f64; 3]>; LEGS] =
            std::array::from_fn(|leg| self.angles(leg, self.feet[leg]));
        let rise = self.stand_rise();
        let support_now = self.five_legged_support(v, w, 0.0, h, floor);
        let ok = |s: f64| {
            let vs = [v[0] * s, v[1] * s];
            let hs = self.height_m + s * (h - self.height_m);
            let fs = [
                self.floor[0] + s * (floor[0] - self.floor[0]),
                self.floor[1] + s * (floor[1] - self.floor[1]),
            ];
            // on five legs with a leg swinging, the body walks only as far as the feet standing
            // keep its centre inside by the margin (or, already short of it, no further out)
            if let Some(now) = support_now {
                let then = self.five_legged_support(v, w, s, h, floor).unwrap_or(now);
                if then < self.cfg.leg_fault.support_margin_m && then < now - 1e-12 {
                    return false;
                }
            }
            (0..LEGS).all(|leg| {
                if self.is_held(leg) {
                    // the held leg moves on its own ([`Gait::move_held`]), not with the body
                    return true;
                }
                if let Some(sw) = &self.swings[leg] {
                    let ground = self.swing_ground_at(leg, sw, hs, fs);
                    let [r, b, z] = sw.point(ground);
                    let xy = self.ws.frame(leg).from_polar(r, b);
                    let q = [xy[0], xy[1], z];
                    // the ground under a swing moves with the body; it must not carry the
                    // swing out of the workspace now (a foot standing high lifts by less than
                    // the full height, close to the top) ...
                    if !self.ws.contains(leg, q) && self.ws.contains(leg, self.feet[leg]) {
                        return false;
                    }
                    // ... nor its top still to come, nor the landing (where it will stand)
                    let at = |theta: f64, g: [f64; 2]| {
                        let [r, b, z] = sw.point_at(theta, g);
                        let xy = self.ws.frame(leg).from_polar(r, b);
                        [xy[0], xy[1], z]
                    };
                    let ground_now = self.swing_ground(leg, sw);
                    let half = std::f64::consts::FRAC_PI_2;
                    if sw.theta() < half
                        && !self.ws.contains(leg, at(half, ground))
                        && self.ws.contains(leg, at(half, ground_now))
                    {
                        return false;
                    }
                    let pi = std::f64::consts::PI;
                    if !self.ws.stands(leg, at(pi, ground), rise)
                        && self.ws.stands(leg, at(pi, ground_now), rise)
                    {
                        return false;
                    }
                    return match (now[leg], self.angles(leg, q)) {
                        (Some(a), Some(b)) => (0..3).all(|j| (a[j] - b[j]).abs() <= swing_max),
                        _ => true,
                    };
                }
                let q = self.moved(self.feet[leg], vs, w * s, hs, fs);
                if !self.ws.stands(leg, q, rise) {
                    // a foot already outside (just after a change of mode) may move, as long
                    // as it does not get further out
                    let p = self.feet[leg];
                    let before = self.ws.stand_excess(leg, p, rise);
                    if before == 0.0 || self.ws.stand_excess(leg, q, rise) > before + 1e-12 {
                        return false;
                    }
                }
                match (now[leg], self.angles(leg, q)) {
                    (Some(a), Some(b)) => (0..3).all(|j| (a[j] - b[j]).abs() <= step_max),
                    _ => false,
                }
            })
        };
        if ok(1.0) {
            return 1.0;
        }
        if !ok(0.0) {
            return 0.0;
        }
        let lo = super::largest_passing(1.0, 12, ok);
        // a sliver of motion is not worth a flag of "slowed": call it halted
        if lo < 1e-3 { 0.0 } else { lo }
    }

    /// On five legs with a leg swinging: the margin of the body's centre inside the feet standing
    /// after a fraction `s` of this period's motion ([`super::fault`]); none otherwise.
    fn five_legged_support(
        &self,
        v: [f64; 2],
        w: f64,
        s: f64,
        h: f64,
        floor: [f64; 2],
    ) -> Option<f64> {
        let parked = self.parked?;
        if !self.swings.iter().any(Option::is_some) {
            return None;
        }
        let hs = self.height_m + s * (h - self.height_m);
        let fs = [
            self.floor[0] + s * (floor[0] - self.floor[0]),
            self.floor[1] + s * (floor[1] - self.floor[1]),
        ];
        let mut feet = [[0.0; 2]; LEGS];
        let mut n = 0;
        for leg in (0..LEGS).filter(|l| *l != parked && self.swings[*l].is_none()) {
            let q = self.moved(self.feet[leg], [v[0] * s, v[1] * s], w * s, hs, fs);
            feet[n] = [q[0], q[1]];
            n += 1;
        }
        Some(super::support_margin_m(&feet[..n], [0.0; 2]))
    }

    /// Time until a stance foot would leave its workspace at this motion (mode 2's virtual steps
    /// of eq. 3.1, one every `virtual_step_s`), up to the horizon. The foot keeps to the floor
    /// plane as it goes: on a slope it rises or sinks, and leaving the stance region's depths
    /// is leaving it too (a rear foot walking up the plane reaches the top of the region while
    /// its box at the old depth still holds it, and would never be due to lift).
    pub(super) fn time_to_exit(&self, leg: usize, v: [f64; 2], w: f64) -> f64 {
        let p = self.feet[leg];
        let above_plane = p[2] - floor_offset(p[0], p[1], self.floor);
        let rise = self.walking_rise();
        let (d_lo, d_hi) = self.ws.rise_depth_range(rise);
        let depth_now = -p[2];
        let frame = self.ws.frame(leg);
        let inside = |xy: [f64; 2]| {
            let depth = -(above_plane + floor_offset(xy[0], xy[1], self.floor));
            // a foot already outside the region's depths (just after a change of mode) only
            // exits by going further out
            let depth_ok = (depth >= d_lo - 1e-12 || depth >= depth_now)
                && (depth <= d_hi + 1e-12 || depth <= depth_now);
            depth_ok
                && self
                    .ws
                    .rise_box(leg, depth, rise)
                    .contains_local(frame.local(xy))
        };
        let step = self.cfg.virtual_step_s;
        let n = (self.cfg.horizon_s / step).ceil() as u32;
        let mut xy = [p[0], p[1]];
        for k in 1..=n {
            let next = stance_update(xy, v, w, step);
            if !inside(next) {
                // refine inside the last virtual step
                let lo = super::largest_passing(step, 5, |m| inside(stance_update(xy, v, w, m)));
                return f64::from(k - 1) * step + lo;
            }
            xy = next;
        }
        self.cfg.horizon_s
    }

    /// Slows the body ahead of time when a stance foot would reach its boundary before it can
    /// lift (a neighbour or the other front or rear leg is in the air, or the quota is full):
    /// the fraction of the motion at which it reaches the boundary just as it may lift.
    pub(super) fn anticipate(&self, v: [f64; 2], w: f64) -> f64 {
        // a parked leg is no swing to wait for: on five legs the support decides
        // ([`super::fault`]), and a foot it keeps down halts the body at its boundary
        let mut in_air = self.in_air();
        if let Some(p) = self.parked {
            in_air[p] = false;
        }
        if !in_air.iter().any(|a| *a) {
            return 1.0;
        }
        let remaining = |leg: usize| {
            // the foot is down one period after the end is published
            self.swings[leg].map_or(0.0, |s| s.remaining_periods() * self.dt)
        };
        let air_count = in_air.iter().filter(|a| **a).count();
        let t_quota = if air_count >= usize::from(self.quota) {
            (0..LEGS)
                .filter(|l| in_air[*l])
                .map(remaining)
                .fold(f64::INFINITY, f64::min)
        } else {
            0.0
        };
        let mut scale: f64 = 1.0;
        for leg in 0..LEGS {
            if in_air[leg] {
                continue;
            }
            let mut t_free = t_quota;
            for (other, up) in in_air.iter().enumerate() {
                if *up && conflicts(leg, other) {
                    t_free = t_free.max(remaining(other));
                }
            }
            if t_free <= 0.0 {
                continue;
            }
            let need = t_free + 2.0 * self.dt;
            let t_exit = self.time_to_exit(leg, v, w);
            if t_exit < need {
                scale = scale.min(t_exit / need);
            }
        }
        scale.clamp(0.0, 1.0)
    }
}

/// Whether two legs may not be in the air together (the lift rules for a pair).
#[inline]
fn conflicts(a: usize, b: usize) -> bool {
    let mut legs = [false; LEGS];
    legs[a] = true;
    legs[b] = true;
    a != b && !lift_allowed(&legs)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::GaitConfig;
    use crate::swing::Swing;
    use hexapod_types::RobotDescription;

    fn gait() -> Gait {
        Gait::new(&RobotDescription::phantomx(), GaitConfig::default()).expect("gait")
    }

    #[test]
    fn a_stance_foot_moves_by_eq_3_1_on_the_floor_plane() {
        let g = gait();
        let p = g.feet[0];
        let (v, w, floor) = ([0.1, 0.02], 0.3, [0.05, -0.02]);
        let q = g.moved(p, v, w, 0.1, floor);
        let xy = stance_update([p[0], p[1]], v, w, g.dt);
        assert_eq!([q[0], q[1]], xy);
        assert!((q[2] - (-0.1 + floor_offset(xy[0], xy[1], floor))).abs() < 1e-15);
    }

    #[test]
    fn the_exact_scale_keeps_every_foot_inside_and_within_the_servos() {
        let g = gait();
        // a small motion from the default stance is made whole
        assert_eq!(
            g.safe_scale([0.05, 0.0], 0.0, g.height_m, g.floor, false),
            1.0
        );
        // a foot at the rear edge of its region cannot go further back: halted ...
        let mut g = gait();
        let xy = {
            let bx = g.ws.stance_box(1, g.height_m);
            let frame = g.ws.frame(1);
            let (r, b) = frame.polar([g.feet[1][0], g.feet[1][1]]);
            // LM looks along +y: its rear edge is the bearing limit further towards -x
            let rear = if frame.from_polar(r, bx.b_lo)[0] < frame.from_polar(r, bx.b_hi)[0] {
                bx.b_lo
            } else {
                bx.b_hi
            };
            frame.from_polar(r, rear + (b - rear) * 1e-6)
        };
        g.feet[1] = [xy[0], xy[1], g.feet[1][2]];
        let s = g.safe_scale([0.1, 0.0], 0.0, g.height_m, g.floor, false);
        assert_eq!(s, 0.0, "walking forward carries LM's foot further back");
        // ... and going the other way is free
        assert_eq!(
            g.safe_scale([-0.05, 0.0], 0.0, g.height_m, g.floor, false),
            1.0
        );
        // a motion faster than the servos (0.5 m in one period) is cut to what they can follow
        let g = gait();
        let s = g.safe_scale([25.0, 0.0], 0.0, g.height_m, g.floor, false);
        assert!(s > 0.0 && s < 0.05, "{s}");
    }

    #[test]
    fn time_to_exit_shrinks_with_speed_and_reaches_the_horizon_standing_still() {
        let g = gait();
        assert_eq!(g.time_to_exit(0, [0.0; 2], 0.0), g.cfg.horizon_s);
        let slow = g.time_to_exit(0, [0.04, 0.0], 0.0);
        let fast = g.time_to_exit(0, [0.08, 0.0], 0.0);
        assert!(fast < slow && slow < g.cfg.horizon_s, "{fast} {slow}");
        // twice as soon at twice the speed (the refinement is to 1/32 of a virtual step)
        assert!((slow / fast - 2.0).abs() < 0.05, "{}", slow / fast);
    }

    #[test]
    fn on_a_slope_a_foot_exits_where_the_plane_carries_it_out_of_the_region_s_depths() {
        // the floor pitched 7 degrees nose down: walking forward carries the rear feet back and
        // up the plane; LR standing at the top of the stance region's depths exits at once
        let mut g = gait();
        g.floor = [0.0, 7f64.to_radians()];
        let (d_top, _) = g.ws.stance_depth_range();
        let p = g.feet[2];
        let z_here = floor_offset(p[0], p[1], g.floor);
        // on the plane, just below the region's top
        g.height_m = d_top + 1e-4 + z_here;
        for leg in 0..LEGS {
            let q = g.feet[leg];
            g.feet[leg] = [q[0], q[1], -g.height_m + floor_offset(q[0], q[1], g.floor)];
        }
        assert!(g.ws.stance_contains(2, g.feet[2]), "{:?}", g.feet[2]);
        let t = g.time_to_exit(2, [0.05, 0.0], 0.0);
        // 0.1 mm of depth at 0.05 m/s * tan(7 deg) of rise: about 16 ms
        assert!(t < 0.05, "LR exits after {t} s");
        // on a level floor the same foot at the same depth has room to walk (which is all the
        // box at its depth knew, on the slope too)
        g.floor = [0.0; 2];
        let q = g.feet[2];
        g.feet[2] = [q[0], q[1], -(d_top + 1e-4)];
        assert!(g.time_to_exit(2, [0.05, 0.0], 0.0) > 0.5);
    }

    #[test]
    fn anticipation_slows_only_when_a_foot_would_arrive_before_it_may_lift() {
        let mut g = gait();
        assert_eq!(g.anticipate([0.1, 0.0], 0.0), 1.0, "no leg in the air");
        // LM in the air for a long swing: LF and LR (its neighbours) cannot lift meanwhile
        let p = g.feet[1];
        let (r, b) = g.ws.frame(1).polar([p[0], p[1]]);
        g.swings[1] = Some(Swing::new([r, b, p[2]], [r, b, p[2]], 0.03, 30));
        let k = g.anticipate([0.1, 0.0], 0.0);
        assert!(k < 1.0 && k > 0.0, "{k}");
        // with the quota (1) full every stance leg waits for LM's landing: slowed so the first
        // of them reaches its boundary two periods after it
        let need = g.swings[1].map_or(0.0, |s| s.remaining_periods()) * g.dt + 2.0 * g.dt;
        let v = [0.1 * k, 0.0];
        let first = [0, 2, 3, 4, 5]
            .map(|l| g.time_to_exit(l, v, 0.0))
            .into_iter()
            .fold(f64::INFINITY, f64::min);
        assert!((first - need).abs() < 0.03, "{first} against {need}");
    }

    #[test]
    fn conflicting_pairs_are_the_lift_rules() {
        assert!(conflicts(0, 1) && conflicts(1, 2) && conflicts(0, 3) && conflicts(2, 5));
        assert!(!conflicts(0, 4) && !conflicts(0, 5) && !conflicts(2, 2));
    }
}
