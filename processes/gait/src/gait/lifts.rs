//! Lift planning (step 6 of [`super::Gait::step`]): which legs lift this period, where their
//! swings end, and how high they may rise.
//!
//! The queue of the mode ranks the stance legs worth lifting (eq. 4.2's distance behind the
//! future default stance, mode 2's time to the workspace boundary, or the combined score), the
//! quota of Table 4.1 and the lift rules bound the set, and the chosen set holds the head of the
//! queue, then as many legs as allowed (so tripods form), then the better ranked. With the
//! sticks released the legs go back to the default stance one at a time, the furthest first.
//! A swing ends ahead of the default stance by eq. 3.12 ([`Gait::end_position`]) and rises by
//! the lift height, or less where the foot stands high ([`Gait::lift`]).

use hexapod_types::{GaitChoice, GaitMode, LEGS};

use super::{Gait, dist3};
use crate::balance::floor_offset;
use crate::motion::{ahead_of, queue_distance, stand_time_s};
use crate::quota::{STILL_SPEED_M_S, STILL_YAW_RAD_S, lift_allowed_mask};
use crate::swing::Swing;

/// The two tripods: LF, LR, RM and LM, RF, RR (the only sets of three the lift rules allow).
const TRIPODS: [[usize; 3]; 2] = [[0, 2, 4], [1, 3, 5]];

/// The lowest swing worth making, metres (below it the foot would drag).
const MIN_LIFT_M: f64 = 0.01;
/// A lowered swing's top stays this far below the top of the workspace table, metres.
const LIFT_TOP_MARGIN_M: f64 = 0.002;

impl Gait {
    /// Chooses legs to lift this period and plans their swings. `v` and `w` are the motion the
    /// command asks for (after limiting, before any slowing), so a halted body still steps.
    pub(super) fn plan_lifts(&mut self, v: [f64; 2], w: f64) {
        if self.held.is_some() {
            // a leg held up in single-leg mode: the other five hold the body
            return;
        }
        if self.fault_holds_lifts() {
            // a failed leg waits to be parked, or too many failed: the swings land, none starts
            return;
        }
        let moving = v[0].hypot(v[1]) >= STILL_SPEED_M_S || w.abs() >= STILL_YAW_RAD_S;
        if self.parked.is_some() && moving {
            self.plan_five_legged_lift(v, w);
            return;
        }
        let in_air = self.in_air();
        let air_mask = mask(&in_air);
        // on five legs the parked leg is up for good: it takes no room of the quota, and the
        // support polygon stands in for the lift rules ([`super::fault`])
        let parked_mask = self.parked.map_or(0u8, |p| 1 << p);
        let swinging = air_mask & !parked_mask;
        if !moving {
            // sticks released: back to the default stance one leg at a time, the furthest first
            if swinging != 0 {
                return;
            }
            // (a foot standing too high for any swing stays, and the next furthest steps)
            let mut tried = 0u8;
            loop {
                let mut best = None;
                let mut best_d = self.cfg.min_step_m;
                // the furthest from home of those that may not lift now
                let mut held_back = None;
                let mut held_d = self.cfg.min_step_m;
                for leg in (0..LEGS).filter(|l| (tried | parked_mask) & (1 << l) == 0) {
                    let end = self.landing(leg, self.defaults[leg]);
                    let d = dist3(self.feet[leg], end);
                    if !self.lift_set_allowed(air_mask | (1 << leg)) {
                        if d >= held_d {
                            held_d = d;
                            held_back = Some(leg);
                        }
                        continue;
                    }
                    if d >= best_d {
                        best_d = d;
                        best = Some((leg, end));
                    }
                }
                // the leg a cover step made room for goes first, before the room is stepped away
                if let Some(c) = self.covered.take()
                    && (tried | parked_mask) & (1 << c) == 0
                    && self.lift_set_allowed(air_mask | (1 << c))
                {
                    let end = self.landing(c, self.defaults[c]);
                    if dist3(self.feet[c], end) >= self.cfg.min_step_m {
                        best = Some((c, end));
                    }
                }
                match best {
                    Some((leg, end)) if !self.lift(leg, end) => tried |= 1 << leg,
                    Some(_) => return,
                    None => {
                        // on five legs, a foot that may not go home is helped by a step of
                        // another that covers its lift ([`Gait::cover_step`])
                        if let (Some(p), Some(stuck)) = (self.parked, held_back)
                            && self.cover_step(p, stuck)
                        {
                            return;
                        }
                        // every foot is home (or as near as may be): a five-legged walk
                        // waiting on that goes on
                        self.homing = false;
                        return;
                    }
                }
            }
        }
        let room = usize::from(self.quota).saturating_sub(swinging.count_ones() as usize);
        if room == 0 {
            return;
        }
        // The queue: a priority per stance leg that is worth lifting.
        let (s1, s2) = (self.cfg.queue_s1_s, self.cfg.queue_s2_s);
        let s_nom = self.end_time_s();
        let mut score = [f64::NEG_INFINITY; LEGS];
        let mut eligible = 0u8;
        for leg in 0..LEGS {
            if in_air[leg] {
                continue; // legs in the air go last: they are not candidates
            }
            let p = self.feet[leg];
            let nominal_end = ahead_of(self.defaults[leg], v, w, s_nom, s_nom);
            if (nominal_end[0] - p[0]).hypot(nominal_end[1] - p[1]) < self.cfg.min_step_m {
                continue;
            }
            let dist = || queue_distance([p[0], p[1]], self.defaults[leg], v, w, s1, s2);
            score[leg] = match self.mode {
                GaitMode::FurthestBehind => dist(),
                GaitMode::TimeToBoundary => {
                    let t = self.time_to_exit(leg, v, w);
                    if t > self.cfg.lift_lookahead_s {
                        continue;
                    }
                    -t
                }
                GaitMode::Combined | GaitMode::BalanceWalk | GaitMode::BalanceStand => {
                    let t = self.time_to_exit(leg, v, w);
                    if t > self.cfg.combined_lookahead_s {
                        continue;
                    }
                    let urgency = (1.0 - t / self.cfg.urgency_time_s).max(0.0);
                    dist() + self.cfg.urgency_weight_m * urgency
                }
            };
            eligible |= 1 << leg;
        }
        if eligible == 0 {
            return;
        }
        if self.gait == GaitChoice::Tripod && parked_mask == 0 {
            // a tripod lifts whole: the legs of a tripod with a leg due go with it, each as far
            // as its own step (a leg with less than the smallest step to make stays down)
            for group in TRIPODS {
                if group.iter().any(|l| eligible & (1 << l) != 0) {
                    for &leg in &group {
                        let p = self.feet[leg];
                        let end = ahead_of(self.defaults[leg], v, w, s_nom, s_nom);
                        if !in_air[leg]
                            && eligible & (1 << leg) == 0
                            && (end[0] - p[0]).hypot(end[1] - p[1]) >= self.cfg.min_step_m
                        {
                            eligible |= 1 << leg;
                            score[leg] =
                                queue_distance([p[0], p[1]], self.defaults[leg], v, w, s1, s2);
                        }
                    }
                }
            }
        }
        // Rank the candidates; the set to lift must hold the head of the queue if any allowed
        // set does, then as many legs as the quota and the lift rules allow, then the better
        // ranked ones (so a tripod is preferred over two legs that block the third).
        let mut order: [usize; LEGS] = [0, 1, 2, 3, 4, 5];
        order.sort_by(|a, b| score[*b].total_cmp(&score[*a]));
        let mut weight = [0u32; LEGS];
        for (rank, &leg) in order.iter().enumerate() {
            weight[leg] = 1 << (LEGS - rank);
        }
        let head = order[0];
        let mut best: Option<(bool, u32, u32, u8)> = None;
        for set in 1u8..64 {
            if set & !eligible != 0 || set.count_ones() as usize > room {
                continue;
            }
            if !self.lift_set_allowed(set | air_mask) {
                continue;
            }
            let w_sum: u32 = (0..LEGS)
                .filter(|i| set & (1 << i) != 0)
                .map(|i| weight[i])
                .sum();
            let key = (set & (1 << head) != 0, set.count_ones(), w_sum, set);
            if best.is_none_or(|b| (key.0, key.1, key.2) > (b.0, b.1, b.2)) {
                best = Some(key);
            }
        }
        if let Some((_, _, _, set)) = best {
            for leg in 0..LEGS {
                if set & (1 << leg) != 0 {
                    let end = self.end_position(leg, v, w);
                    self.lift(leg, end);
                }
            }
        }
    }

    /// On five legs, walking: the most urgent leg (nearest its boundary at the present motion)
    /// that the support lets go, and a second while one swings where
    /// [`Gait::second_swing_allowed`] lets it ([`super::fault`]).
    fn plan_five_legged_lift(&mut self, v: [f64; 2], w: f64) {
        let Some(parked) = self.parked else { return };
        let parked_mask = 1u8 << parked;
        let swinging = mask(&self.in_air()) & !parked_mask;
        // two at most, and one where the chosen gait (wave) or Table 4.1 (barely moving) has one
        let most = self.legs_allowed_up(v, w).min(2);
        if swinging.count_ones() >= u32::from(most) {
            return;
        }
        let mut ranked = [(0usize, 0.0f64); LEGS];
        let mut n = 0;
        for leg in (0..LEGS).filter(|l| (parked_mask | swinging) & (1 << l) == 0) {
            let p = self.feet[leg];
            // where the swing would land (inside the region), not the unclipped end: a foot
            // already there would swing in place for ever
            let end = self.end_position(leg, v, w);
            if (end[0] - p[0]).hypot(end[1] - p[1]) >= self.cfg.min_step_m {
                let urgency = self
                    .time_to_exit(leg, v, w)
                    .min(self.time_to_lose_support(parked, leg, v, w));
                ranked[n] = (leg, urgency);
                n += 1;
            }
        }
        let ranked = &mut ranked[..n];
        // the most urgent first: the foot nearest its boundary is the one that halts the body,
        // and a leg whose lift the walk is about to make unsupported must go while it may
        ranked.sort_by(|a, b| a.1.total_cmp(&b.1));
        // (while it swings, the stance stage keeps the margin: [`Gait::safe_scale`])
        for &(leg, urgency) in ranked.iter() {
            let set = parked_mask | swinging | (1 << leg);
            let may = if swinging == 0 {
                self.supported_without(set, 0.0)
            } else {
                self.second_swing_allowed(set, urgency, v, w)
            };
            if may {
                let end = self.end_position(leg, v, w);
                // a foot not itself about to stop the walk gives way to one its landing traps
                if urgency > self.cfg.lift_duration_s && self.traps_another(leg, end, v, w) {
                    continue;
                }
                if self.lift(leg, end) {
                    if self.covered == Some(leg) {
                        // the foot a walking cover step freed goes: those steps were no cycle
                        self.cover_steps = 0;
                        self.covered = None;
                    }
                    return;
                }
            }
        }
        // a foot at its boundary that may not lift halts the walk: a step of another frees it
        if swinging == 0 {
            let stuck = (0..LEGS)
                .filter(|l| *l != parked)
                .map(|l| (l, self.time_to_exit(l, v, w)))
                .filter(|(l, t)| {
                    *t < self.dt && !self.supported_without(parked_mask | (1 << l), 0.0)
                })
                .min_by(|a, b| a.1.total_cmp(&b.1));
            if let Some((stuck, _)) = stuck {
                // (`covered` names the stuck foot: its lift ends the count of cover steps)
                self.cover_step(parked, stuck);
            }
        }
    }

    /// On five legs with one leg swinging: whether a second may lift with it (the set `set`,
    /// the parked leg in it). Only a leg that would otherwise stop the walk before it could go
    /// after the first (its `urgency`, seconds, shorter than the swing's remaining time plus a
    /// swing of its own),
    /// only a pair the six-legged rules allow (never side neighbours, nor both front or both
    /// rear legs: they reach into each other's room), and only while the three feet left
    /// standing hold the body's centre by the margin for a whole swing of the walk.
    fn second_swing_allowed(&self, set: u8, urgency: f64, v: [f64; 2], w: f64) -> bool {
        let parked_mask = self.parked.map_or(0, |p| 1u8 << p);
        let pair = set & !parked_mask;
        if !lift_allowed_mask(pair) {
            return false;
        }
        let remaining = (0..LEGS)
            .filter_map(|l| self.swings[l].as_ref().filter(|_| pair & (1 << l) != 0))
            .map(|sw| sw.remaining_periods() * self.dt)
            .fold(0.0, f64::max);
        if urgency > remaining + self.cfg.lift_duration_s {
            return false;
        }
        let want = self.cfg.leg_fault.support_margin_m;
        self.supported_without(set, 0.0)
            && self.walked_margin(set, None, v, w, self.cfg.lift_duration_s) >= want
    }

    /// Whether the legs of `all` (a mask) may be in the air together: the lift rules, or on five
    /// legs the support polygon ([`super::fault`]).
    fn lift_set_allowed(&self, all: u8) -> bool {
        if self.parked.is_none() {
            lift_allowed_mask(all)
        } else {
            self.supported_without(all, 0.0)
        }
    }

    /// Equation 3.12's `s`: half the stand time at the current quota (mode 2: all of it).
    pub(super) fn end_time_s(&self) -> f64 {
        let stand = stand_time_s(self.quota, self.cfg.lift_duration_s);
        match self.mode {
            GaitMode::FurthestBehind => 0.5 * stand,
            GaitMode::TimeToBoundary => stand,
            _ => self.cfg.combined_end_fraction * stand,
        }
    }

    /// Where a swing ends (eq. 3.12): ahead of the default stance by half the stand time at the
    /// current quota (mode 2: the whole stand time, the start of the longest path inside the
    /// workspace), brought closer to the default stance until it is inside with margin.
    pub(super) fn end_position(&self, leg: usize, v: [f64; 2], w: f64) -> [f64; 3] {
        let s_nom = self.end_time_s();
        let d = self.defaults[leg];
        let inside = |s: f64| {
            let a = ahead_of(d, v, w, s, s);
            let z = -self.height_m + floor_offset(a[0], a[1], self.floor);
            self.ws
                .stance_box(leg, -z)
                .shrunk(self.cfg.end_margin_m, self.cfg.end_margin_rad)
                .contains_local(self.ws.frame(leg).local(a))
        };
        let s = if inside(s_nom) {
            s_nom
        } else {
            super::largest_passing(s_nom, 10, inside)
        };
        self.landing(leg, ahead_of(d, v, w, s, s))
    }

    /// A landing point at body `(x, y)`: on the floor estimate, inside the stance region with margin.
    pub(super) fn landing(&self, leg: usize, xy: [f64; 2]) -> [f64; 3] {
        let frame = self.ws.frame(leg);
        let z = -self.height_m + floor_offset(xy[0], xy[1], self.floor);
        let bx = self
            .ws
            .stance_box(leg, -z)
            .shrunk(self.cfg.end_margin_m, self.cfg.end_margin_rad);
        if bx.contains_local(frame.local(xy)) {
            return [xy[0], xy[1], z];
        }
        let (r, b) = frame.polar(xy);
        let (r, b) = bx.clamp(r, b);
        let q = frame.from_polar(r, b);
        [
            q[0],
            q[1],
            -self.height_m + floor_offset(q[0], q[1], self.floor),
        ]
    }

    /// Starts a swing of `leg` to `end`; false (and no swing) when no swing of at least
    /// [`MIN_LIFT_M`] fits in the workspace. The swing rises by the configured height, or less
    /// when the foot stands so high (balancing in place on a steep floor) that the full height
    /// would leave the workspace.
    pub(super) fn lift(&mut self, leg: usize, end: [f64; 3]) -> bool {
        let frame = self.ws.frame(leg);
        let p = self.feet[leg];
        let (r0, b0) = frame.polar([p[0], p[1]]);
        let (r1, b1) = frame.polar([end[0], end[1]]);
        let start = [r0, b0, p[2]];
        let goal = [r1, b1, end[2]];
        let (d_top, _) = self.ws.depth_range();
        // the top of the ellipse is the start raised by the lift height
        let room = -p[2] - d_top - LIFT_TOP_MARGIN_M;
        let mut lift_m = self.cfg.lift_height_m.min(room);
        let swing = loop {
            if lift_m < MIN_LIFT_M {
                return false;
            }
            let s = Swing::new(start, goal, lift_m, 2);
            if self.ws.swing_fits(leg, &s) {
                break s;
            }
            lift_m -= 0.005;
        };
        let mut swing = swing;
        swing.samples = self.swing_samples(leg, &swing);
        self.swings[leg] = Some(swing);
        self.stats.lifts += 1;
        true
    }
}

/// Legs as bits, leg `i` at bit `i`.
#[inline]
fn mask(legs: &[bool; LEGS]) -> u8 {
    legs.iter()
        .enumerate()
        .fold(0, |m, (i, a)| if *a { m | (1 << i) } else { m })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::GaitConfig;
    use crate::quota::lift_allowed;
    use hexapod_types::RobotDescription;

    fn gait() -> Gait {
        Gait::new(&RobotDescription::phantomx(), GaitConfig::default()).expect("gait")
    }

    #[test]
    fn standing_at_the_default_stance_nothing_lifts() {
        let mut g = gait();
        g.plan_lifts([0.0; 2], 0.0);
        assert!(g.swings.iter().all(Option::is_none));
    }

    #[test]
    fn released_sticks_step_the_furthest_foot_home_first_and_one_at_a_time() {
        let mut g = gait();
        g.feet[2][0] += 0.03; // LR 30 mm forward
        g.feet[4][0] -= 0.01; // RM 10 mm back
        g.plan_lifts([0.0; 2], 0.0);
        assert!(g.swings[2].is_some(), "the furthest");
        assert_eq!(g.swings.iter().filter(|s| s.is_some()).count(), 1);
        // its swing ends on the default stance
        let end = g.swings[2].map(|s| s.end).expect("swing");
        let home = g.ws.frame(2).polar(g.defaults[2]);
        assert!((end[0] - home.0).abs() < 1e-12 && (end[1] - home.1).abs() < 1e-12);
        assert_eq!(g.stats.lifts, 1);
    }

    #[test]
    fn walking_fast_lifts_a_tripod_under_the_quota_and_the_rules() {
        let mut g = gait();
        g.mode = GaitMode::FurthestBehind; // every leg a candidate (no lookahead)
        g.quota = 3;
        // every foot well behind where it should be for a fast walk forward
        for leg in 0..LEGS {
            g.feet[leg][0] -= 0.04;
        }
        g.plan_lifts([0.1, 0.0], 0.0);
        let up: [bool; LEGS] = g.swings.map(|s| s.is_some());
        assert_eq!(up.iter().filter(|a| **a).count(), 3, "{up:?}");
        assert!(lift_allowed(&up), "{up:?}");
    }

    #[test]
    fn a_swing_ends_ahead_of_the_default_by_eq_3_12_inside_with_margin() {
        let g = gait();
        let v = [0.05, 0.0];
        for leg in 0..LEGS {
            let end = g.end_position(leg, v, 0.0);
            let d = g.defaults[leg];
            // forward of the default stance, by at most s * v
            let ahead = end[0] - d[0];
            assert!(
                ahead > 0.0 && ahead <= g.end_time_s() * v[0] + 1e-12,
                "leg {leg}"
            );
            let bx =
                g.ws.stance_box(leg, -end[2])
                    .shrunk(0.999 * g.cfg.end_margin_m, 0.999 * g.cfg.end_margin_rad);
            assert!(bx.contains_local(g.ws.frame(leg).local([end[0], end[1]])));
        }
    }

    #[test]
    fn a_foot_standing_too_high_for_any_swing_does_not_lift() {
        let mut g = gait();
        let (d_top, _) = g.ws.depth_range();
        // standing 5 mm below the top of the table: less than the lowest swing's 10 mm fits
        g.feet[1][2] = -(d_top + 0.005);
        let end = g.feet[1];
        assert!(!g.lift(1, end));
        assert!(g.swings[1].is_none() && g.stats.lifts == 0);
        // lower down it lifts by the full height
        let mut g = gait();
        let end = g.landing(1, g.defaults[1]);
        assert!(g.lift(1, end));
        assert_eq!(g.swings[1].map(|s| s.b1), Some(g.cfg.lift_height_m));
    }

    #[test]
    fn bits_and_distances() {
        assert_eq!(mask(&[true, false, true, false, false, true]), 0b100101);
        assert_eq!(dist3([0.0; 3], [1.0, 2.0, 2.0]), 3.0);
    }
}
