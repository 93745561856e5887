//! Leg faults (issue 16; steps 1b and 6c of [`super::Gait::step`]): a leg whose servo failed is
//! parked and the other five walk on.
//!
//! Which legs are faulty comes from outside ([`Gait::set_leg_faults`]: the core reads it from
//! the servo states, [`leg_faults`]). The rules, in order:
//! - **Parking.** A faulty leg is taken out only from rest: the sticks are ignored, the body
//!   comes to rest at its stopping deceleration, swings land and a leg held in single-leg mode
//!   goes down. Then the leg goes up, as single-leg mode lifts one (five feet down, no other leg
//!   in the air), to its park point: above its default stance, pulled in towards its mount. It
//!   moves there at the single-leg foot rate, no joint faster than the servos, never out of its
//!   workspace. A servo that does not move (silent, limp) leaves the foot where it can get.
//! - **Five legs.** While a leg is parked its phase is SWING (the odometry leaves it out), the
//!   body stands `shift_m` further from it over the other five (on top of the command's pose),
//!   the command is scaled down to `speed_m_s` and `yaw_rate_rad_s`, and one leg swings at a
//!   time, or two where the three left standing hold the body ([`Gait::second_swing_allowed`]).
//!   A leg lifts only if the body's centre is `support_margin_m` inside the polygon of the
//!   feet left standing (in place of the six-legged lift rules, whose neighbour rule would keep
//!   the parked leg's neighbours down for good), and while legs swing the body walks only as
//!   far as keeps it there ([`Gait::safe_scale`]). The parked leg's neighbours cover the corner
//!   it leaves, or gather towards a parked middle leg ([`Gait::cover_parked`]). Before the walk
//!   goes on, the five standing feet step home one at a time; a foot that may not (left at the
//!   edge of its reach, where it also stops the shift) is helped by a cover step of another
//!   ([`Gait::cover_step`]), walking too when it halts the walk.
//! - **Rejoining.** A parked leg whose servos have been healthy for `rejoin_after_s` comes back:
//!   the body comes to rest, the swings land (no new one starts), the leg goes down to its
//!   landing point, the six feet step home one at a time and the six-legged gait goes on.
//! - **Two or more faulty legs**: no gait is left that keeps the body up on what remains while
//!   a leg swings, so the body stands where it is (sticks ignored), with a parked leg kept up.

use hexapod_types::{JOINTS, LEGS, ServoStates, servo_error};

use super::command::Request;
use super::{Gait, dist3};

/// LM and RM.
const MIDDLE_LEGS: [usize; 2] = [1, 4];

/// Each leg's two neighbours on the ring LF, LM, LR, RR, RM, RF.
const RING_NEIGHBOURS: [[usize; 2]; LEGS] = [[1, 3], [0, 2], [1, 5], [0, 4], [3, 5], [2, 4]];

/// A parked foot this close to its landing point has landed, metres.
const LANDED_M: f64 = 1e-4;

/// The cover steps one parking may make ([`Gait::cover_step`]), or a walk until the foot one
/// of them freed lifts: one for each of the five standing feet, twice. Each helps a stuck foot, so
/// more is a cycle (a cover step leaving another foot stuck, and so on): the homing then ends
/// and the walk goes on from the feet as they stand (walking, the stuck foot halts it), the
/// lift rules still keeping every step supported.
pub(super) const MAX_COVER_STEPS: u8 = 2 * (LEGS as u8 - 1);

/// The error bits that take a servo's leg out: it cannot hold its load (overload), it cut its
/// torque for heat (overheating) or for its supply (input voltage).
pub const FAULT_BITS: u8 = servo_error::OVERLOAD | servo_error::OVERHEAT | servo_error::VOLTAGE;

/// Which legs have a servo that cannot carry its share: not answering (`online` 0), with an
/// alarm bit of [`FAULT_BITS`], or with its torque off.
pub fn leg_faults(states: &ServoStates) -> [bool; LEGS] {
    let bad = |i: usize| {
        states.online[i] == 0
            || states.error_bits[i] & FAULT_BITS != 0
            || states.torque_enabled[i] == 0
    };
    core::array::from_fn(|leg| (leg * 3..leg * 3 + 3).take_while(|i| *i < JOINTS).any(bad))
}

/// How far `point` is inside the convex polygon around `feet` (negative: outside), metres; minus
/// infinity with fewer than three feet.
pub fn support_margin_m(feet: &[[f64; 2]], point: [f64; 2]) -> f64 {
    hexapod_types::geometry::depth_inside(feet, point)
}

impl Gait {
    /// The legs whose servos failed, from the latest servo states ([`leg_faults`]); the next
    /// [`Gait::step`] acts on them.
    pub fn set_leg_faults(&mut self, faulty: [bool; LEGS]) {
        self.faulty = faulty;
    }

    /// The legs last set faulty.
    pub fn leg_faults(&self) -> [bool; LEGS] {
        self.faulty
    }

    /// The leg parked for a fault, if any (0-based).
    pub fn parked_leg(&self) -> Option<usize> {
        self.parked
    }

    /// Whether two or more legs are faulty: the body stands.
    pub fn too_many_faults(&self) -> bool {
        self.faulty.iter().filter(|f| **f).count() >= 2
    }

    /// Whether the faults keep every leg down: one waits to be parked or to rejoin (the swings
    /// land, the body rests, then it goes up or down), or two or more failed.
    pub(super) fn fault_holds_lifts(&self) -> bool {
        (self.parked.is_none() && self.faulty.iter().any(|f| *f))
            || self.rejoining
            || self.too_many_faults()
    }

    /// Whether the body is at rest with no leg swinging (a leg may be held or parked).
    fn at_rest(&self) -> bool {
        self.velocity == [0.0; 2] && self.yaw_rate == 0.0 && self.swings.iter().all(Option::is_none)
    }

    /// Step 1b: what the faults make of the request (see the module docs), and a faulty leg
    /// parked once the body is at rest.
    pub(super) fn apply_leg_faults(&mut self, req: &mut Request) {
        let faulty = self.faulty.iter().filter(|f| **f).count();
        let rest = |req: &mut Request| {
            req.velocity = [0.0; 2];
            req.yaw_rate = 0.0;
        };
        match self.parked {
            None => {
                if faulty == 0 {
                    if self.homing {
                        // rejoined: the six feet step home first
                        req.single_leg = None;
                        rest(req);
                    }
                    return;
                }
                req.single_leg = None;
                rest(req);
                let leg = self.faulty.iter().position(|f| *f);
                if let (1, Some(leg), None) = (faulty, leg, self.held)
                    && self.at_rest()
                {
                    self.park(leg);
                }
            }
            Some(p) => {
                req.single_leg = None;
                self.healthy_periods = if self.faulty[p] {
                    0
                } else {
                    self.healthy_periods.saturating_add(1)
                };
                let others = (0..LEGS).any(|l| l != p && self.faulty[l]);
                let due =
                    f64::from(self.healthy_periods) * self.dt >= self.cfg.leg_fault.rejoin_after_s;
                self.rejoining = due && !others;
                // shifted: there, or as near as the legs' reach lets the pose come
                let shift = self.shift_from(p);
                let gap =
                    (self.pose.offset_m[0] - shift[0]).hypot(self.pose.offset_m[1] - shift[1]);
                let shifted = gap < 1e-3 || gap >= self.shift_gap_m - 1e-6;
                self.shift_gap_m = gap;
                if others || self.rejoining || !shifted || self.homing {
                    // (the body shifts over the five standing and the feet step home: walking
                    // starts once they have)
                    rest(req);
                } else {
                    let c = &self.cfg.leg_fault;
                    let speed = req.velocity[0].hypot(req.velocity[1]);
                    if speed > c.speed_m_s {
                        let k = c.speed_m_s / speed;
                        req.velocity = req.velocity.map(|v| v * k);
                    }
                    req.yaw_rate = req.yaw_rate.clamp(-c.yaw_rate_rad_s, c.yaw_rate_rad_s);
                }
                // the body over the other five, away from the parked leg (the command's own
                // offset is not made on five legs)
                req.pose.offset_m = shift;
            }
        }
    }

    /// Takes `leg` out of the gait: it is lifted and parked, the body shifts over the other
    /// five and their feet step home before the walk goes on.
    fn park(&mut self, leg: usize) {
        self.parked = Some(leg);
        self.healthy_periods = 0;
        self.shift_gap_m = f64::INFINITY;
        self.clear_five_legged_homing();
        self.homing = true;
        self.stats.parked += 1;
    }

    /// Forgets the five-legged homing: no feet stepping home, no cover step pending or made.
    pub(super) fn clear_five_legged_homing(&mut self) {
        self.homing = false;
        self.covered = None;
        self.cover_steps = 0;
    }

    /// The body's offset away from `leg` by the five-legged shift (the middle legs' own).
    fn shift_from(&self, leg: usize) -> [f64; 2] {
        let (m, _) = self.desc.mount(leg);
        let len = m[0].hypot(m[1]);
        let shift = if MIDDLE_LEGS.contains(&leg) {
            self.cfg.leg_fault.middle_shift_m
        } else {
            self.cfg.leg_fault.shift_m
        };
        if len > 0.0 {
            let s = shift / len;
            [-m[0] * s, -m[1] * s]
        } else {
            [0.0; 2]
        }
    }

    /// Step 6c: the parked foot moves to its park point, or (rejoining, the body at rest) down
    /// to its landing point, where the leg stands again.
    pub(super) fn move_parked(&mut self) {
        let Some(p) = self.parked else { return };
        let home = self.landing(p, self.defaults[p]);
        if self.rejoining {
            if !self.at_rest() {
                return;
            }
            let q = self.held_step(p, home);
            self.feet[p] = q;
            if dist3(q, home) < LANDED_M {
                self.feet[p] = home;
                self.parked = None;
                self.rejoining = false;
                self.clear_five_legged_homing();
                // the six feet step home before the walk goes on: the five-legged walk left
                // them where its own rules put them, and a foot left far out caps the
                // six-legged command through its joints' speed while it is not due to lift
                // (0.1 m/s crawled at 0.007 for 3 s after a rejoin)
                self.homing = true;
                self.healthy_periods = 0;
                self.stats.rejoined += 1;
            }
            return;
        }
        let goal = self.park_point(p);
        self.feet[p] = self.held_step(p, goal);
    }

    /// Where a parked `leg`'s foot goes: the point set for it by [`Gait::set_held_park`] when
    /// one of its servos holds still, else [`Gait::free_park_point`].
    pub fn park_point(&self, leg: usize) -> [f64; 3] {
        self.held_park[leg].unwrap_or_else(|| self.free_park_point(leg))
    }

    /// Where `leg`'s foot parks for a servo of it that stopped answering and holds its last goal
    /// (a cable or ID fault: the servo is powered, only cut off): the point nearest
    /// [`Gait::free_park_point`] that its other servos reach with that one where it holds
    /// (`GaitCore` finds it from the servo states). `None` clears it.
    ///
    /// Why: the free park point needs all three joints. A middle leg's femur held at its stance
    /// angle while the coxa and tibia went where the free point's angles put them pressed the
    /// foot onto the ground, and five legs dragged it at 0.014-0.016 m/s of the 0.05 commanded
    /// (docs/LEG_FAULTS.md has the figures with this point). Only a point inside the workspace
    /// is taken.
    pub fn set_held_park(&mut self, leg: usize, point: Option<[f64; 3]>) {
        if let Some(slot) = self.held_park.get_mut(leg) {
            *slot = point.filter(|q| self.ws.contains(leg, *q));
        }
    }

    /// Where a parked `leg`'s foot goes with all its servos moving: above its landing point by the
    /// lift height, pulled in towards its mount by `park_pull_in_m`.
    pub fn free_park_point(&self, leg: usize) -> [f64; 3] {
        let home = self.landing(leg, self.defaults[leg]);
        let (m, _) = self.desc.mount(leg);
        let (dx, dy) = (home[0] - m[0], home[1] - m[1]);
        let r = dx.hypot(dy);
        let k = if r > 0.0 {
            (r - self.cfg.leg_fault.park_pull_in_m).max(0.0) / r
        } else {
            1.0
        };
        [
            m[0] + dx * k,
            m[1] + dy * k,
            home[2] + self.cfg.lift_height_m,
        ]
    }

    /// On five legs, the default stances of a parked corner leg's two neighbours on the ring of
    /// legs move by `cover_fraction` of their way to its own (or as far as their stance region
    /// allows), covering the corner it leaves: the support polygon then holds the body's centre
    /// further inside when one of them lifts. A parked middle leg's neighbours (the front and
    /// rear legs of its side) gather along the body by `middle_cover_fraction` of their way to
    /// its stance, keeping their distance out from the body: each is left alone on that side
    /// while the other lifts, and its foot nearer the middle holds the diagonal that lift needs
    /// (moving them all the way to its stance, outwards too, moved each foot off that diagonal:
    /// walks away from the side stuck at rest; measured in docs/LEG_FAULTS.md).
    pub(super) fn cover_parked(&mut self) {
        let Some(p) = self.parked else { return };
        let middle = MIDDLE_LEGS.contains(&p);
        for n in RING_NEIGHBOURS[p] {
            let d = self.defaults[n];
            let own = self.defaults[p];
            let target = if middle {
                [own[0], d[1]]
            } else {
                [own[0], own[1]]
            };
            let at = |f: f64| [d[0] + f * (target[0] - d[0]), d[1] + f * (target[1] - d[1])];
            let fits = |f: f64| {
                let q = at(f);
                self.ws
                    .stance_box(n, self.height_m)
                    .shrunk(self.cfg.end_margin_m, self.cfg.end_margin_rad)
                    .contains_local(self.ws.frame(n).local(q))
            };
            let c = &self.cfg.leg_fault;
            let mut f = if middle {
                c.middle_cover_fraction
            } else {
                c.cover_fraction
            };
            for _ in 0..12 {
                if fits(f) {
                    break;
                }
                f *= 0.5;
            }
            if fits(f) {
                self.defaults[n] = at(f);
            }
        }
    }

    /// On five legs: how long until lifting `leg` would leave the body's centre short of the
    /// support margin, walking on at `(v, w)` (linear in the feet's motion over 0.2 s;
    /// infinite when the margin grows or holds, zero when it is short already).
    pub(super) fn time_to_lose_support(
        &self,
        parked: usize,
        leg: usize,
        v: [f64; 2],
        w: f64,
    ) -> f64 {
        const DT: f64 = 0.2;
        let margin = |t: f64| self.margin_landed(parked, leg, None, v, w, t);
        let (now, then) = (margin(0.0), margin(DT));
        let want = self.cfg.leg_fault.support_margin_m;
        if now < want {
            0.0
        } else if then >= now {
            f64::INFINITY
        } else {
            (now - want) / ((now - then) / DT)
        }
    }

    /// On five legs: the margin of the body's centre inside the feet left standing when `leg`
    /// lifts, every swing landed (and `landing`, a leg and where it lands, landed too), the feet
    /// walked `t` seconds at `(v, w)`, metres.
    pub(super) fn margin_landed(
        &self,
        parked: usize,
        leg: usize,
        landing: Option<(usize, [f64; 3])>,
        v: [f64; 2],
        w: f64,
        t: f64,
    ) -> f64 {
        let mut feet = [([0.0; 3], true); LEGS];
        let mut n = 0;
        for l in (0..LEGS).filter(|l| *l != parked && *l != leg) {
            feet[n] = match (landing, &self.swings[l]) {
                // it lands there at the end of the `t` seconds: it has not walked
                (Some((k, q)), _) if k == l => (q, false),
                // a swinging leg stands where it lands by the time `leg` goes
                (_, Some(sw)) => {
                    let [r, b, z] = sw.point_at(std::f64::consts::PI, self.swing_ground(l, sw));
                    let xy = self.ws.frame(l).from_polar(r, b);
                    ([xy[0], xy[1], z], true)
                }
                _ => (self.feet[l], true),
            };
            n += 1;
        }
        self.margin_of(&feet[..n], v, w, t)
    }

    /// How far the body's centre is inside the polygon of `feet` (where each stands, and
    /// whether it walks on with the body) after `t` seconds at `(v, w)`, metres.
    fn margin_of(&self, feet: &[([f64; 3], bool)], v: [f64; 2], w: f64, t: f64) -> f64 {
        // (`moved` makes one period's motion: `t` seconds of it is `t / dt` periods)
        let k = t / self.dt;
        let mut xy = [[0.0; 2]; LEGS];
        for (i, (p, walks)) in feet.iter().enumerate() {
            let q = if *walks && t != 0.0 {
                self.moved(*p, [v[0] * k, v[1] * k], w * k, self.height_m, self.floor)
            } else {
                *p
            };
            xy[i] = [q[0], q[1]];
        }
        support_margin_m(&xy[..feet.len()], [0.0; 2])
    }

    /// On five legs: whether `leg` landing at `end` would leave a standing leg that is due to
    /// lift soon (its workspace boundary within two swings) unable to, where without this lift
    /// it could: the centre short of the margin inside the feet it would leave, once this swing
    /// has landed. Such a lift traps the other foot at its boundary, and the body halts until a
    /// step frees it.
    pub(super) fn traps_another(&self, leg: usize, end: [f64; 3], v: [f64; 2], w: f64) -> bool {
        let Some(parked) = self.parked else {
            return false;
        };
        let t = self.cfg.lift_duration_s;
        let want = self.cfg.leg_fault.support_margin_m;
        (0..LEGS)
            .filter(|l| *l != parked && *l != leg && self.swings[*l].is_none())
            .any(|other| {
                self.time_to_exit(other, v, w) < 2.0 * t
                    && self.margin_landed(parked, other, None, v, w, 0.0) >= want
                    && self.margin_landed(parked, other, None, v, w, t) >= want
                    && self.margin_landed(parked, other, Some((leg, end)), v, w, t) < want
            })
    }

    /// How far the body's centre is inside the polygon of the feet not in `in_air` (a mask),
    /// one of them standing at `placed` instead where given, after the feet walked on at
    /// `(v, w)` for `t` seconds, metres.
    pub(super) fn walked_margin(
        &self,
        in_air: u8,
        placed: Option<(usize, [f64; 2])>,
        v: [f64; 2],
        w: f64,
        t: f64,
    ) -> f64 {
        let mut feet = [([0.0; 3], true); LEGS];
        let mut n = 0;
        for leg in (0..LEGS).filter(|l| in_air & (1 << l) == 0) {
            feet[n].0 = match placed {
                Some((j, q)) if j == leg => [q[0], q[1], self.feet[leg][2]],
                _ => self.feet[leg],
            };
            n += 1;
        }
        self.margin_of(&feet[..n], v, w, t)
    }

    /// On five legs: whether lifting the legs of `in_air` (a mask, the parked leg in it) leaves
    /// the body's centre inside the standing feet's polygon by the margin plus `travel_m`.
    pub(super) fn supported_without(&self, in_air: u8, travel_m: f64) -> bool {
        self.walked_margin(in_air, None, [0.0; 2], 0.0, 0.0)
            >= self.cfg.leg_fault.support_margin_m + travel_m
    }

    /// On five legs at rest, when `stuck` is off its home and may not lift (the centre is not
    /// inside the other four by the margin): steps another standing leg, one that may lift, to
    /// the point of its stance region that puts the centre deepest inside the polygon `stuck`
    /// would leave, if that is by the margin. Returns whether a leg lifted.
    ///
    /// This undoes the one stand the steps home cannot: a foot at the edge of its reach (left
    /// there by the walk when the servo failed, or pushed there by the body's shift) is both
    /// what stops the shift and the foot that needs the shift to lift.
    pub(super) fn cover_step(&mut self, parked: usize, stuck: usize) -> bool {
        // a grid over each candidate's stance region: 5 radii by 7 bearings
        const RADII: usize = 5;
        const BEARINGS: usize = 7;
        if self.cover_steps >= MAX_COVER_STEPS {
            return false;
        }
        let want = self.cfg.leg_fault.support_margin_m;
        let mut best: Option<(usize, [f64; 3], f64)> = None;
        for k in (0..LEGS).filter(|l| *l != parked && *l != stuck) {
            if self.swings[k].is_some() || !self.supported_without((1 << parked) | (1 << k), 0.0) {
                continue;
            }
            let bx = self
                .ws
                .stance_box(k, self.height_m)
                .shrunk(self.cfg.end_margin_m, self.cfg.end_margin_rad);
            let frame = *self.ws.frame(k);
            for i in 0..RADII {
                for j in 0..BEARINGS {
                    let r = bx.r_lo + (bx.r_hi - bx.r_lo) * i as f64 / (RADII - 1) as f64;
                    let b = bx.b_lo + (bx.b_hi - bx.b_lo) * j as f64 / (BEARINGS - 1) as f64;
                    let q = self.landing(k, frame.from_polar(r, b));
                    if dist3(self.feet[k], q) < self.cfg.min_step_m {
                        continue;
                    }
                    let m = self.walked_margin(
                        (1 << parked) | (1 << stuck),
                        Some((k, [q[0], q[1]])),
                        [0.0; 2],
                        0.0,
                        0.0,
                    );
                    if m >= want && best.is_none_or(|(_, _, bm)| m > bm) {
                        best = Some((k, q, m));
                    }
                }
            }
        }
        let lifted = best.is_some_and(|(k, q, _)| self.lift(k, q));
        if lifted {
            self.covered = Some(stuck);
            self.cover_steps += 1;
        }
        lifted
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::GaitConfig;
    use crate::quota::lift_allowed;
    use hexapod_types::{GaitChoice, MotionCommand, RobotDescription, feet_flags, phase};

    fn gait() -> Gait {
        Gait::new(&RobotDescription::phantomx(), GaitConfig::default()).expect("gait")
    }

    fn healthy() -> ServoStates {
        ServoStates {
            online: [1; JOINTS],
            torque_enabled: [1; JOINTS],
            ..ServoStates::default()
        }
    }

    #[test]
    fn every_servo_and_every_failure_marks_its_own_leg_only() {
        assert_eq!(leg_faults(&healthy()), [false; LEGS]);
        for i in 0..JOINTS {
            let mut cases = Vec::new();
            let mut s = healthy();
            s.online[i] = 0;
            cases.push(("silent", s));
            let mut s = healthy();
            s.torque_enabled[i] = 0;
            cases.push(("torque off", s));
            for bit in [
                servo_error::OVERLOAD,
                servo_error::OVERHEAT,
                servo_error::VOLTAGE,
            ] {
                let mut s = healthy();
                s.error_bits[i] = bit;
                cases.push(("alarm", s));
            }
            for (what, s) in cases {
                let want: [bool; LEGS] = core::array::from_fn(|l| l == i / 3);
                assert_eq!(leg_faults(&s), want, "servo {i} {what}");
            }
            // the bits of a bad instruction are the master's fault, not the servo's
            for bit in [
                servo_error::ANGLE_LIMIT,
                servo_error::RANGE,
                servo_error::CHECKSUM,
                servo_error::INSTRUCTION,
            ] {
                let mut s = healthy();
                s.error_bits[i] = bit;
                assert_eq!(leg_faults(&s), [false; LEGS], "servo {i} bit {bit:#x}");
            }
        }
    }

    /// What a run of the gait did, period by period.
    struct Run {
        parked_at: Option<usize>,
        walked_m: f64,
        rejoined_at: Option<usize>,
        /// Periods on five legs with two legs swinging besides the parked one.
        pairs: usize,
        /// The first period after the rejoin that the body moved in.
        walking_again_at: Option<usize>,
    }

    /// Walks with `cmd`; `faulty` from period `from` to period `to`; checks every period's rules.
    fn run(leg: usize, cmd: &MotionCommand, from: usize, to: usize, periods: usize) -> Run {
        let mut g = gait();
        let margin = g.config().leg_fault.support_margin_m;
        let dt = 1.0 / g.config().rate_hz;
        let mut r = Run {
            parked_at: None,
            walked_m: 0.0,
            rejoined_at: None,
            pairs: 0,
            walking_again_at: None,
        };
        for k in 0..periods {
            let mut f = [false; LEGS];
            f[leg] = (from..to).contains(&k);
            g.set_leg_faults(f);
            let was_parked = g.parked_leg().is_some();
            let out = g.step(cmd, None);
            let up: Vec<usize> = (0..LEGS)
                .filter(|l| out.phase[*l] == phase::SWING)
                .collect();
            match g.parked_leg() {
                Some(p) => {
                    assert_eq!(p, leg);
                    assert_eq!(out.parked_leg, leg as u8 + 1);
                    assert_ne!(out.flags & feet_flags::LEG_PARKED, 0);
                    r.parked_at.get_or_insert(k);
                    assert!(up.contains(&leg), "period {k}: the parked leg stands");
                    // two may swing besides it, never a pair the six-legged rules forbid
                    assert!(up.len() <= 3, "period {k}: {up:?} in the air");
                    let swinging: [bool; LEGS] =
                        std::array::from_fn(|l| l != leg && up.contains(&l));
                    assert!(lift_allowed(&swinging), "period {k}: {up:?} in the air");
                    r.pairs += usize::from(up.len() == 3);
                    if up.len() >= 2 {
                        let feet: Vec<[f64; 2]> = (0..LEGS)
                            .filter(|l| !up.contains(l))
                            .map(|l| [out.feet_m[l][0], out.feet_m[l][1]])
                            .collect();
                        let m = support_margin_m(&feet, [0.0; 2]);
                        assert!(m >= margin - 1e-9, "period {k}: {up:?} up, margin {m}");
                    }
                    if !was_parked {
                        assert_eq!(out.body_velocity_m_s, [0.0; 2], "parked while moving");
                    }
                    let v = out.body_velocity_m_s;
                    assert!(v[0].hypot(v[1]) <= g.config().leg_fault.speed_m_s + 1e-12);
                    r.walked_m += v[0].hypot(v[1]) * dt;
                }
                None => {
                    if was_parked {
                        r.rejoined_at = Some(k);
                        assert!(up.is_empty(), "period {k}: rejoined with {up:?} up");
                    }
                    let v = out.body_velocity_m_s;
                    if r.rejoined_at.is_some()
                        && r.walking_again_at.is_none()
                        && (v != [0.0; 2] || out.body_yaw_rate_rad_s != 0.0)
                    {
                        r.walking_again_at = Some(k);
                    }
                    if r.parked_at.is_none() && (from..to).contains(&k) {
                        assert!(up.len() <= 3);
                    }
                }
            }
            assert!(
                g.feet()
                    .iter()
                    .enumerate()
                    .all(|(l, p)| g.workspace().contains(l, *p)),
                "period {k}: a foot outside its workspace"
            );
        }
        assert_eq!(g.stats().workspace_corrections, 0);
        r
    }

    /// The least a 0.05 m/s walk of `a_failed_leg_is_parked...` covers on five legs, metres
    /// (measured 0.37 m and more; one swing at a time at up to 0.035 m/s made 0.24-0.31 m).
    const WALKED_M: f64 = 0.3;

    #[test]
    fn a_failed_leg_is_parked_from_rest_and_the_other_five_walk_on_then_it_rejoins() {
        let walk = |v: [f64; 2], w: f64| MotionCommand {
            velocity_m_s: v,
            yaw_rate_rad_s: w,
            ..MotionCommand::default()
        };
        for leg in 0..LEGS {
            let mut cmds: Vec<(MotionCommand, String)> = (0..8)
                .map(|k| {
                    let a = f64::from(k) * std::f64::consts::FRAC_PI_4;
                    (
                        walk([0.05 * a.cos(), 0.05 * a.sin()], 0.0),
                        format!("at {} deg", k * 45),
                    )
                })
                .collect();
            for w in [0.3, -0.3] {
                cmds.push((walk([0.0, 0.0], w), format!("turning at {w} rad/s")));
                cmds.push((walk([0.04, 0.0], w), format!("walking and turning at {w}")));
            }
            for (cmd, what) in cmds {
                // faulty from 2 s to 12 s at 50 Hz, then healthy for 6 s
                let r = run(leg, &cmd, 100, 600, 900);
                let parked = r
                    .parked_at
                    .unwrap_or_else(|| panic!("leg {leg} {what}: never parked"));
                assert!(parked < 150, "leg {leg} {what}: parked at period {parked}");
                let rejoined = r
                    .rejoined_at
                    .unwrap_or_else(|| panic!("leg {leg} {what}: never rejoined"));
                // healthy for the rejoin time (1 s), then at rest (the other legs back at their
                // default stance, one at a time) and down: within 2 s
                assert!(
                    (650..750).contains(&rejoined),
                    "leg {leg} {what}: rejoined at {rejoined}"
                );
                // the six feet home (one at a time), then the walk goes on
                let again = r
                    .walking_again_at
                    .unwrap_or_else(|| panic!("leg {leg} {what}: never walked after the rejoin"));
                eprintln!(
                    "leg {leg} {what}: {:.3} m on five legs, {} periods with a pair up, walking \
                     again {} periods after the rejoin",
                    r.walked_m,
                    r.pairs,
                    again - rejoined
                );
                assert!(
                    again - rejoined < 150,
                    "leg {leg} {what}: walking at {again}"
                );
                if cmd.yaw_rate_rad_s == 0.0 {
                    // ~9.8 s on five legs at up to 0.05 m/s is 0.49 m without a halt (the steps
                    // home before the walk cost a few centimetres)
                    assert!(
                        r.walked_m > WALKED_M,
                        "leg {leg} {what}: walked {} m",
                        r.walked_m
                    );
                }
            }
        }
    }

    #[test]
    fn a_parked_middle_legs_side_neighbours_gather_towards_it_along_the_body() {
        let f = GaitConfig::default().leg_fault.middle_cover_fraction;
        for (middle, front, rear) in [(1usize, 0usize, 2usize), (4, 3, 5)] {
            let mut g = gait();
            let before = *g.default_stance();
            let mut faults = [false; LEGS];
            faults[middle] = true;
            g.set_leg_faults(faults);
            for _ in 0..100 {
                g.step(&MotionCommand::default(), None);
            }
            assert_eq!(g.parked_leg(), Some(middle));
            let after = *g.default_stance();
            let own_x = after[middle][0];
            for n in [front, rear] {
                // along the body: at most `f` of the way to the parked leg's x, and at least a
                // quarter of that (the region may end first)
                let (x0, x1) = (before[n][0] - own_x, after[n][0] - own_x);
                assert!(x1.signum() == x0.signum(), "leg {n}: {x0} -> {x1}");
                let moved = 1.0 - x1 / x0;
                assert!(
                    moved <= f + 1e-9 && moved >= 0.25 * f,
                    "leg {n}: moved {moved} of its way"
                );
                // out from the body: only the body's shift away from the parked leg (along y:
                // a middle leg's mount is on the body's y axis)
                let shift = after[middle][1] - before[middle][1];
                let dy = after[n][1] - before[n][1];
                assert!((dy - shift).abs() < 1e-9, "leg {n}: {dy} against {shift}");
            }
            // the legs of the other side keep theirs (but for the shift)
            for n in (0..LEGS).filter(|l| ![middle, front, rear].contains(l)) {
                assert!((after[n][0] - before[n][0]).abs() < 1e-9, "leg {n}");
            }
        }
    }

    #[test]
    fn five_legs_swing_one_at_a_time_in_the_wave_gait_and_barely_moving() {
        // the wave gait keeps one leg in the air, and so does Table 4.1 below 5 mm/s
        for (choice, speed) in [(GaitChoice::Wave, 0.1), (GaitChoice::Free, 0.004)] {
            for leg in 0..LEGS {
                let cmd = MotionCommand {
                    velocity_m_s: [speed, 0.0],
                    gait: choice as u8,
                    ..MotionCommand::default()
                };
                let mut g = gait();
                let mut walked = 0.0;
                for p in 0..600 {
                    let mut f = [false; LEGS];
                    f[leg] = p >= 100;
                    g.set_leg_faults(f);
                    let out = g.step(&cmd, None);
                    let up = out.phase.iter().filter(|p| **p == phase::SWING).count();
                    if g.parked_leg().is_some() {
                        assert!(
                            up <= 2,
                            "{choice:?} at {speed}, leg {leg}, period {p}: {up} up"
                        );
                        let v = out.body_velocity_m_s;
                        walked += v[0].hypot(v[1]) / g.config().rate_hz;
                    }
                }
                assert!(
                    walked > 0.0,
                    "{choice:?} at {speed}, leg {leg}: never walked"
                );
            }
        }
    }

    #[test]
    fn five_legs_walk_at_least_40_percent_of_a_fast_command() {
        // 0.1 m/s in 8 directions with each leg failed from 2 s: parked, shifted, stepped home,
        // then measured over 7 to 12 s. Two legs may swing together (the standing three holding
        // the centre by the margin, as `run` checks), so five legs make more than the
        // 0.035 m/s one swing at a time made (27-37 % of this command), and a parked middle
        // leg's side neighbours gather (before: 7-25 % walking away from its side).
        let speed = 0.1;
        let cfg = GaitConfig::default().leg_fault;
        let mut worst = (f64::INFINITY, 0, 0);
        // walks in which two legs swung together besides the parked one
        let mut with_pairs = 0;
        for leg in 0..LEGS {
            for k in 0..8 {
                let a = f64::from(k) * std::f64::consts::FRAC_PI_4;
                let cmd = MotionCommand {
                    velocity_m_s: [speed * a.cos(), speed * a.sin()],
                    ..MotionCommand::default()
                };
                let mut g = gait();
                let mut along = 0.0;
                let mut pairs = 0usize;
                let (from, to) = (350, 600);
                for p in 0..to {
                    let mut f = [false; LEGS];
                    f[leg] = p >= 100;
                    g.set_leg_faults(f);
                    let out = g.step(&cmd, None);
                    let v = out.body_velocity_m_s;
                    if g.parked_leg().is_some() {
                        assert!(v[0].hypot(v[1]) <= cfg.speed_m_s + 1e-12, "{v:?}");
                        pairs += usize::from(
                            out.phase.iter().filter(|p| **p == phase::SWING).count() == 3,
                        );
                    }
                    if p >= from {
                        along += (v[0] * a.cos() + v[1] * a.sin()) / g.config().rate_hz;
                    }
                }
                let share = along / ((to - from) as f64 / g.config().rate_hz) / speed;
                eprintln!(
                    "leg {leg} at {} deg: {:.0} %, {pairs} periods with a pair up",
                    k * 45,
                    100.0 * share
                );
                with_pairs += usize::from(pairs > 0);
                if share < worst.0 {
                    worst = (share, leg, k * 45);
                }
            }
        }
        assert!(worst.0 >= 0.4, "worst {worst:?}");
        // one swing at a time made at most 0.035 m/s: most walks need a pair now and then
        eprintln!("{with_pairs} of 48 walks with a pair up");
        assert!(with_pairs >= 44, "{with_pairs} of 48 walks with a pair up");
    }

    /// The support margin of `feet` without `parked` and `leg`, the feet walked `t` seconds at
    /// body velocity `v` (a stance foot moves by `-v t` in the body frame).
    fn margin_after(
        feet: &[[f64; 3]; LEGS],
        parked: usize,
        leg: usize,
        v: [f64; 2],
        t: f64,
    ) -> f64 {
        let standing: Vec<[f64; 2]> = (0..LEGS)
            .filter(|l| *l != parked && *l != leg)
            .map(|l| [feet[l][0] - v[0] * t, feet[l][1] - v[1] * t])
            .collect();
        support_margin_m(&standing, [0.0; 2])
    }

    #[test]
    fn the_time_to_lose_support_is_when_the_walk_takes_the_margin() {
        // every parked leg, every other leg's lift, walks in 8 directions at 0.01 to 0.05 m/s,
        // from the six feet's default stance and from a stance the walk has moved
        let want = gait().config().leg_fault.support_margin_m;
        let mut checked = 0;
        for parked in 0..LEGS {
            for moved_s in [0.0, 0.6] {
                for k in 0..8 {
                    let a = f64::from(k) * std::f64::consts::FRAC_PI_4;
                    for speed in [0.01, 0.02, 0.035, 0.05] {
                        let v = [speed * a.cos(), speed * a.sin()];
                        let mut g = gait();
                        g.parked = Some(parked);
                        for f in g.feet.iter_mut() {
                            f[0] -= v[0] * moved_s;
                            f[1] -= v[1] * moved_s;
                        }
                        let feet = g.feet;
                        for leg in (0..LEGS).filter(|l| *l != parked) {
                            let t = g.time_to_lose_support(parked, leg, v, 0.0);
                            let now = margin_after(&feet, parked, leg, v, 0.0);
                            let what = format!("parked {parked}, lift {leg}, v {v:?}");
                            if now < want {
                                assert_eq!(t, 0.0, "{what}: short now");
                                continue;
                            }
                            if !t.is_finite() {
                                // the margin holds or grows over the 0.2 s looked ahead
                                let later = margin_after(&feet, parked, leg, v, 0.2);
                                assert!(later >= now - 1e-9, "{what}: {now} then {later}");
                                continue;
                            }
                            // Translated feet: each edge's distance is linear in time and the
                            // margin is their minimum, a concave function the estimate follows
                            // along its chord over 0.2 s. Past the chord the margin is at or below
                            // the line, within it at or above; exact where one edge stays nearest.
                            let then = margin_after(&feet, parked, leg, v, t);
                            if t >= 0.2 {
                                assert!(then <= want + 1e-9, "{what}: {then} at {t} s");
                            } else {
                                assert!(then >= want - 1e-9, "{what}: {then} at {t} s");
                            }
                            let end = t.max(0.2);
                            let mid = margin_after(&feet, parked, leg, v, 0.5 * end);
                            let last = margin_after(&feet, parked, leg, v, end);
                            if (mid - 0.5 * (now + last)).abs() < 1e-9 {
                                assert!((then - want).abs() < 1e-6, "{what}: {then} at {t} s");
                                checked += 1;
                            }
                        }
                    }
                }
            }
        }
        assert!(checked > 100, "{checked} cases with a finite time");
    }

    #[test]
    fn a_foot_left_at_the_edge_of_its_reach_does_not_stop_the_five_legged_walk() {
        // A walk that halts with a foot at its reach and no leg allowed to lift (the walk cannot
        // undo that) comes to rest, steps the feet home, a cover step first where the foot at
        // the edge may not lift, and walks on. Every parked middle leg (a corner's neighbours
        // cover it, so its five stand wider) and a corner, each other leg's foot at three
        // points of the rim of its stance region, walks in 8 directions.
        let cmd = |a: f64| MotionCommand {
            velocity_m_s: [0.035 * a.cos(), 0.035 * a.sin()],
            ..MotionCommand::default()
        };
        let mut cases = 0;
        for parked in [1, 4, 0] {
            for leg in (0..LEGS).filter(|l| *l != parked) {
                for side in 0..3 {
                    for k in 0..8 {
                        let a = f64::from(k) * std::f64::consts::FRAC_PI_4;
                        // the foot where a walk left it when the servo failed: the leg is
                        // parked from there
                        let mut g = gait();
                        let bx =
                            g.ws.stance_box(leg, g.height_m)
                                .shrunk(g.cfg.end_margin_m, g.cfg.end_margin_rad);
                        let b = [bx.b_lo, 0.5 * (bx.b_lo + bx.b_hi), bx.b_hi][side];
                        let q = g.landing(leg, g.ws.frame(leg).from_polar(bx.r_hi, b));
                        g.feet[leg] = q;
                        let mut f = [false; LEGS];
                        f[parked] = true;
                        g.set_leg_faults(f);
                        let mut walked = 0.0;
                        let mut lifted = false;
                        for _ in 0..400 {
                            let out = g.step(&cmd(a), None);
                            let v = out.body_velocity_m_s;
                            walked += v[0].hypot(v[1]) * g.dt;
                            lifted |= out.phase[leg] == phase::SWING;
                            assert!(
                                g.feet()
                                    .iter()
                                    .enumerate()
                                    .all(|(l, p)| g.ws.contains(l, *p)),
                                "a foot outside its workspace"
                            );
                        }
                        // 8 s at up to 0.035 m/s is 0.28 m
                        let what = format!("parked {parked}, leg {leg} at {b:.2} rad, {k}x45 deg");
                        assert!(lifted, "{what}: the foot never stepped");
                        assert!(walked > 0.12, "{what}: walked {walked:.3} m");
                        cases += 1;
                    }
                }
            }
        }
        assert_eq!(cases, 3 * 5 * 3 * 8);
    }

    /// A gait with `parked` failed and `leg`'s foot at the outer rim of its stance region at
    /// bearing `side` (0, 1, 2: low, middle, high), as a walk may leave it.
    fn parked_with_foot_at_rim(parked: usize, leg: usize, side: usize) -> Gait {
        let mut g = gait();
        let bx =
            g.ws.stance_box(leg, g.height_m)
                .shrunk(g.cfg.end_margin_m, g.cfg.end_margin_rad);
        let b = [bx.b_lo, 0.5 * (bx.b_lo + bx.b_hi), bx.b_hi][side];
        g.feet[leg] = g.landing(leg, g.ws.frame(leg).from_polar(bx.r_hi, b));
        let mut f = [false; LEGS];
        f[parked] = true;
        g.set_leg_faults(f);
        g
    }

    #[test]
    fn the_cover_steps_of_one_parking_are_bounded() {
        // A cycle of cover steps would step in place for good: once a parking has made
        // MAX_COVER_STEPS, no more are made and the homing ends. Each case that needs a cover
        // step is run with the bound spent.
        let mut needing = 0;
        for parked in 0..LEGS {
            for leg in (0..LEGS).filter(|l| *l != parked) {
                for side in 0..3 {
                    let mut g = parked_with_foot_at_rim(parked, leg, side);
                    let mut first_cover = None;
                    for t in 0..300 {
                        g.step(&MotionCommand::default(), None);
                        if g.cover_steps > 0 && first_cover.is_none() {
                            first_cover = Some(t);
                        }
                    }
                    assert!(!g.homing, "parked {parked}, leg {leg}: homing never ended");
                    let Some(first_cover) = first_cover else {
                        continue;
                    };
                    needing += 1;
                    // the same parking with the bound spent: its first cover step comes as
                    // soon as tick 0, the parking's own, so the leg is parked by hand
                    let mut g = parked_with_foot_at_rim(parked, leg, side);
                    for _ in 0..first_cover {
                        g.step(&MotionCommand::default(), None);
                    }
                    if g.parked.is_none() {
                        g.park(parked);
                    }
                    g.cover_steps = MAX_COVER_STEPS;
                    let mut ended = false;
                    for _ in 0..300 {
                        g.step(&MotionCommand::default(), None);
                        ended |= !g.homing;
                    }
                    assert_eq!(
                        g.cover_steps, MAX_COVER_STEPS,
                        "a cover step past the bound"
                    );
                    assert!(ended, "parked {parked}, leg {leg}: the homing did not end");
                }
            }
        }
        assert!(
            needing > 0,
            "no case needed a cover step: the test tests nothing"
        );
    }

    #[test]
    fn from_any_stance_the_five_legged_homing_ends_and_the_walk_goes_on() {
        // Every foot at a random point of its stance region, a random leg failing, a random
        // direction: the five step home (within two cover steps: 3000 such cases in release
        // needed at most 2, well inside the bound) and walk.
        use rand::{Rng, SeedableRng, rngs::SmallRng};
        let mut rng = SmallRng::seed_from_u64(16);
        for case in 0..200 {
            let mut g = gait();
            for leg in 0..LEGS {
                let bx =
                    g.ws.stance_box(leg, g.height_m)
                        .shrunk(g.cfg.end_margin_m, g.cfg.end_margin_rad);
                let r = rng.random_range(bx.r_lo..=bx.r_hi);
                let b = rng.random_range(bx.b_lo..=bx.b_hi);
                g.feet[leg] = g.landing(leg, g.ws.frame(leg).from_polar(r, b));
            }
            let parked = rng.random_range(0..LEGS);
            let a: f64 = rng.random_range(0.0..std::f64::consts::TAU);
            let mut f = [false; LEGS];
            f[parked] = true;
            g.set_leg_faults(f);
            let cmd = MotionCommand {
                velocity_m_s: [0.035 * a.cos(), 0.035 * a.sin()],
                ..MotionCommand::default()
            };
            let mut homed = false;
            let mut walked = 0.0;
            // the cover steps of the homing (the walk may reset the count later)
            let mut homing_steps = 0;
            for _ in 0..500 {
                let out = g.step(&cmd, None);
                let v = out.body_velocity_m_s;
                walked += v[0].hypot(v[1]) * g.dt;
                if g.homing {
                    homing_steps = homing_steps.max(g.cover_steps);
                }
                homed |= g.parked == Some(parked) && !g.homing;
            }
            let what = format!("case {case}: parked {parked}, {a:.2} rad");
            assert!(homed, "{what}: the homing never ended");
            assert!(homing_steps <= 2, "{what}: {homing_steps} cover steps");
            // 10 s at 0.035 m/s is 0.35 m; the homing takes a few seconds of it
            assert!(walked > 0.1, "{what}: walked {walked:.3} m");
        }
    }

    #[test]
    fn with_two_failed_legs_the_body_stands() {
        let mut g = gait();
        let cmd = MotionCommand {
            velocity_m_s: [0.05, 0.0],
            ..MotionCommand::default()
        };
        for _ in 0..50 {
            g.step(&cmd, None);
        }
        let mut f = [false; LEGS];
        f[0] = true;
        f[4] = true;
        g.set_leg_faults(f);
        let mut out = g.step(&cmd, None);
        for _ in 0..200 {
            out = g.step(&cmd, None);
        }
        assert_eq!(out.body_velocity_m_s, [0.0; 2]);
        assert!(
            out.phase.iter().all(|p| *p == phase::STANCE),
            "{:?}",
            out.phase
        );
        assert_ne!(out.flags & feet_flags::LEGS_FAULTY, 0);
        assert_eq!(g.parked_leg(), None);
    }
}
