//! Height and floor (step 3 of [`super::Gait::step`]): the body height and the floor estimate
//! this period aims for, and which slopes the legs can take.
//!
//! The height follows the command at the description's height rate inside the stance table; a
//! balancing mode with the height left alone moves the body up or down to give the legs room
//! for the floor's slope ([`Gait::room_direction`]), at that rate standing and at
//! `balance_height_rate_m_s` walking in BalanceWalk. The floor estimate levels the body from the
//! IMU in the balancing modes and relaxes to level in the others ([`Gait::floor_wanted`]), and is
//! then scaled down until every standing foot and default stance point can stand on it
//! ([`Gait::clamp_floor`]). The stance stage may still take only part of these targets.

use hexapod_types::{GaitMode, ImuSample, LEGS, imu_status};

use super::Gait;
use super::command::Request;
use crate::balance::{balance_step, floor_offset, relax_step, walking_gain};
use crate::quota::{STILL_SPEED_M_S, STILL_YAW_RAD_S};
use crate::workspace::StandFault;

/// While balancing, the body starts rising or sinking when a standing foot comes this close to
/// the depths it may stand at, metres (so the legs keep some room for noise and the next step).
const ROOM_MARGIN_M: f64 = 0.005;
/// ... and, with both sides near their limits, stops when their room differs by less than this.
const ROOM_TOLERANCE_M: f64 = 0.001;

impl Gait {
    /// Step 3: the height and the plane the feet stand on this period aims for, and the body's
    /// roll and pitch over the feet the legs' reach leaves of `tilt` (the pose's wanted
    /// attitude: the floor estimate has the first claim, see [`super::pose`]).
    pub(super) fn height_and_floor_targets(
        &mut self,
        req: &Request,
        imu: Option<&ImuSample>,
        tilt: [f64; 2],
    ) -> (f64, [f64; 2], [f64; 2]) {
        let hr_max = self.desc.stance.height_rate_m_s;
        let estimate = self.floor_wanted(imu);
        let balancing = matches!(self.mode, GaitMode::BalanceStand | GaitMode::BalanceWalk);
        let plane_wanted = [estimate[0] - tilt[0], estimate[1] - tilt[1]];
        let hr = if req.sit {
            -hr_max
        } else if !req.finite {
            0.0
        } else if req.height_rate != 0.0 || !balancing {
            req.height_rate.clamp(-hr_max, hr_max)
        } else {
            // walking, the room is needed before the next steps land; standing, the
            // description's rate keeps the levelling of a floor step as it was
            let rate = if self.mode == GaitMode::BalanceWalk && self.walking() {
                self.cfg.balance_height_rate_m_s
            } else {
                hr_max
            };
            self.room_direction(plane_wanted) * rate
        };
        let h_target =
            (self.height_m + hr * self.dt).clamp(self.height_range.0, self.height_range.1);
        let held = self.floor_estimate();
        let estimate = self.clamp_floor(estimate, h_target, held);
        let plane = self.clamp_floor(
            [estimate[0] - tilt[0], estimate[1] - tilt[1]],
            h_target,
            self.floor,
        );
        let tilt = [estimate[0] - plane[0], estimate[1] - plane[1]];
        (h_target, plane, tilt)
    }

    /// The floor estimate: the plane the feet stand on plus the body's roll and pitch over them.
    #[inline]
    fn floor_estimate(&self) -> [f64; 2] {
        [
            self.floor[0] + self.pose.rpy_rad[0],
            self.floor[1] + self.pose.rpy_rad[1],
        ]
    }

    /// The floor estimate wanted for this period: balancing modes level the body from the IMU
    /// (to the pose's attitude), the others let the estimate relax to level
    /// ([`Gait::clamp_floor`] then keeps the default stance at depths the workspace allows).
    fn floor_wanted(&mut self, imu: Option<&ImuSample>) -> [f64; 2] {
        let max_step = self.cfg.max_floor_rate_rad_s * self.dt;
        let estimate = self.floor_estimate();
        // balancing, and walking (standing still in BalanceWalk, nothing disturbs the reading:
        // it levels as mode 6 does)
        let balancing = match self.mode {
            GaitMode::BalanceStand => Some(false),
            GaitMode::BalanceWalk => Some(self.walking()),
            _ => None,
        };
        match (balancing, imu) {
            (Some(walking), Some(s)) => {
                let usable = (s.status == imu_status::OK || s.status == imu_status::RETRIED)
                    && s.rpy_rad[0].is_finite()
                    && s.rpy_rad[1].is_finite();
                if usable {
                    // the reading minus the part of the plane still on its way to the body,
                    // and minus the attitude the body is meant to have over its feet
                    let off = |i: usize| {
                        s.rpy_rad[i] - (self.floor[i] - self.floor_seen[i]) - self.pose.rpy_rad[i]
                    };
                    let off = [off(0), off(1)];
                    let g = off.map(|o| {
                        if walking {
                            walking_gain(
                                o,
                                self.balance_walk_gain,
                                self.balance_gain,
                                self.cfg.balance_walk_fast_from_rad,
                                self.cfg.balance_walk_fast_to_rad,
                            )
                        } else {
                            self.balance_gain
                        }
                    });
                    balance_step(estimate, off, g, max_step, self.cfg.max_floor_angle_rad)
                } else {
                    self.stats.imu_ignored += 1;
                    estimate
                }
            }
            (Some(_), None) => estimate,
            (None, _) => relax_step(estimate, max_step),
        }
    }

    /// Whether the body moves or a leg is in the air (the IMU then reads the steps too).
    fn walking(&self) -> bool {
        self.velocity[0].hypot(self.velocity[1]) >= STILL_SPEED_M_S
            || self.yaw_rate.abs() >= STILL_YAW_RAD_S
            || self.in_air().iter().any(|up| *up)
    }

    /// How far a foot standing now, and a default stance (where swings land), must still be able
    /// to rise, metres ([`Workspace::stands`]): the full swing height walking, so that it can lift.
    /// Balancing in place (mode 6) uses the whole workspace instead: a 10 degree floor needs
    /// about 97 mm between the middle legs' feet, more than the stance region's 90 mm of depth,
    /// while the workspace has 120 mm; a foot up there steps with a lower swing ([`Gait::lift`]).
    /// BalanceWalk keeps room for a low swing ([`GaitConfig::balance_walk_rise_m`]), so that the
    /// walking body levels a 10 degree step before the feet have stepped to their new defaults.
    #[inline]
    pub(super) fn stand_rise(&self) -> f64 {
        match self.mode {
            GaitMode::BalanceStand => 0.0,
            GaitMode::BalanceWalk => self.cfg.balance_walk_rise_m.min(self.ws.lift_m()),
            _ => self.ws.lift_m(),
        }
    }

    /// How far a foot standing must be able to rise for the walk: when it is due to lift
    /// ([`Gait::time_to_exit`]) and where the ground feel may put it ([`super::ground`]). As
    /// [`Gait::stand_rise`] in BalanceWalk; the full swing height in every other mode, balancing
    /// in place (mode 6) too: a foot standing above the stance region there is due to step
    /// back, and the ground feel keeps its feet where they can lift.
    #[inline]
    pub(super) fn walking_rise(&self) -> f64 {
        if self.mode == GaitMode::BalanceWalk {
            self.stand_rise()
        } else {
            self.ws.lift_m()
        }
    }

    /// Where feet stand on the floor plane: the default stance (where swings land) and the stance
    /// feet now, as `(leg, body (x, y), is the default)`.
    fn standing_points(&self) -> impl Iterator<Item = (usize, [f64; 2], bool)> + '_ {
        let stance_feet = (0..LEGS)
            .filter(|l| self.swings[*l].is_none() && !self.is_held(*l))
            .map(|l| (l, [self.feet[l][0], self.feet[l][1]], false));
        self.defaults
            .iter()
            .enumerate()
            .map(|(l, d)| (l, *d, true))
            .chain(stance_feet)
    }

    /// +1 when the floor estimate wants some standing foot higher than it may stand (or within
    /// [`ROOM_MARGIN_M`] of that) and none too deep: raising the body makes room; -1 the other way;
    /// when both, towards the side with more room (so the legs take the steepest slope they can,
    /// with the same room up and down); 0 otherwise. The default stance counts with its radius
    /// too (a foot beyond the outer radius at its depth is too deep); feet walking in BalanceWalk
    /// only with their depth, as they sweep their whole region between two steps.
    fn room_direction(&self, floor: [f64; 2]) -> f64 {
        let (mut up, mut down) = (false, false);
        self.each_standing_depth(floor, |fault| {
            up |= fault(ROOM_MARGIN_M) == StandFault::TooHigh;
            down |= fault(-ROOM_MARGIN_M) == StandFault::TooDeep;
        });
        match (up, down) {
            (true, false) => 1.0,
            (false, true) => -1.0,
            (false, false) => 0.0,
            (true, true) => {
                // judged on the slope the legs can take now: when the floor is steeper than
                // that, the side that limits it shows which way the height gains slope; the
                // room on each side to a fraction of a millimetre, up to twice the margin
                let floor = self.clamp_floor(floor, self.height_m, self.floor);
                let (mut room_up, mut room_down) = (f64::INFINITY, f64::INFINITY);
                let span = 2.0 * ROOM_MARGIN_M;
                self.each_standing_depth(floor, |fault| {
                    let room = |side: StandFault, sign: f64| {
                        let (mut lo, mut hi) = (0.0, span);
                        if fault(sign * hi) != side {
                            return hi;
                        }
                        for _ in 0..5 {
                            let mid = 0.5 * (lo + hi);
                            if fault(sign * mid) == side {
                                hi = mid;
                            } else {
                                lo = mid;
                            }
                        }
                        lo
                    };
                    room_up = room_up.min(room(StandFault::TooHigh, 1.0));
                    room_down = room_down.min(room(StandFault::TooDeep, -1.0));
                });
                if room_down > room_up + ROOM_TOLERANCE_M {
                    1.0
                } else if room_up > room_down + ROOM_TOLERANCE_M {
                    -1.0
                } else {
                    0.0
                }
            }
        }
    }

    /// Calls `f` for every standing point on the plane `floor` with a function that gives the
    /// point's [`StandFault`] with the foot raised by `dz` (for the walking feet of BalanceWalk,
    /// only their depth counts, see [`Gait::room_direction`]).
    fn each_standing_depth(&self, floor: [f64; 2], mut f: impl FnMut(&dyn Fn(f64) -> StandFault)) {
        let rise = self.stand_rise();
        let walking = self.mode != GaitMode::BalanceStand;
        let (d_lo, d_hi) = self.ws.rise_depth_range(rise);
        for (leg, d, is_default) in self.standing_points() {
            let z = -self.height_m + floor_offset(d[0], d[1], floor);
            if walking && !is_default {
                f(&|dz: f64| {
                    let depth = -(z + dz);
                    if depth < d_lo {
                        StandFault::TooHigh
                    } else if depth > d_hi {
                        StandFault::TooDeep
                    } else {
                        StandFault::None
                    }
                });
            } else {
                f(&|dz: f64| self.ws.stand_fault(leg, [d[0], d[1], z + dz], rise));
            }
        }
    }

    /// Scales a plane's slope down until every default stance foot, and every foot standing now,
    /// is where it may stand on it ([`Workspace::stands`]: depth, radius and bearing); `held`
    /// when a foot is out of place even on the level plane.
    fn clamp_floor(&self, floor: [f64; 2], height: f64, held: [f64; 2]) -> [f64; 2] {
        let rise = self.stand_rise();
        let scaled = |k: f64| floor.map(|a| (k * a.tan()).atan());
        // Walking, the default stance (where swings land) stands with ROOM_MARGIN_M of depth
        // above and below: a default at the very edge of the depths lets no walk away from it
        // (the foot lands there and the next period's motion takes it out). On 10 degrees of
        // roll the middle feet's depths span the stance table's whole range, and walking
        // diagonally or sideways halted for good (0 m/s) with a default at the edge.
        // (A default that has no such margin even on the level plane, at the bottom 5 mm of the
        // height range, keeps the plain rule: the margin must not stop the levelling there.)
        let balance_walk = self.mode == GaitMode::BalanceWalk;
        let stands_within = |leg: usize, d: [f64; 2], z: f64, m: f64| {
            if m == 0.0 {
                return self.ws.stands(leg, [d[0], d[1], z], rise);
            }
            self.ws.stands(leg, [d[0], d[1], z + m], rise)
                && self.ws.stands(leg, [d[0], d[1], z - m], rise)
        };
        let mut margin = [0.0; LEGS];
        if balance_walk {
            for (leg, d) in self.defaults.iter().enumerate() {
                if stands_within(leg, *d, -height, ROOM_MARGIN_M) {
                    margin[leg] = ROOM_MARGIN_M;
                }
            }
        }
        let fits = |f: [f64; 2]| {
            self.standing_points().all(|(leg, d, is_default)| {
                let z = -height + floor_offset(d[0], d[1], f);
                let m = if is_default { margin[leg] } else { 0.0 };
                stands_within(leg, d, z, m)
            })
        };
        if fits(floor) {
            return floor;
        }
        if !fits([0.0; 2]) {
            // a foot is out of place even on a level plane (just after a change of mode): keep
            // the estimate and let the stance motion bring it back ([`Gait::safe_scale`])
            return held;
        }
        let lo = super::largest_passing(1.0, 14, |m| fits(scaled(m)));
        scaled(lo)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::GaitConfig;
    use hexapod_types::{MotionCommand, RobotDescription};

    fn gait(mode: GaitMode) -> Gait {
        let mut g = Gait::new(&RobotDescription::phantomx(), GaitConfig::default()).expect("gait");
        g.mode = mode;
        g
    }

    fn request(g: &mut Gait, height_rate: f64) -> Request {
        g.read_command(&MotionCommand {
            height_rate_m_s: height_rate,
            ..MotionCommand::default()
        })
    }

    fn level_imu(rpy: [f64; 2], status: u8) -> ImuSample {
        ImuSample {
            rpy_rad: [rpy[0], rpy[1], 0.0],
            status,
            ..ImuSample::default()
        }
    }

    #[test]
    fn the_height_follows_the_command_at_the_description_rate_inside_the_table() {
        let mut g = gait(GaitMode::Combined);
        let rate = g.desc.stance.height_rate_m_s;
        let h0 = g.height_m;
        let req = request(&mut g, 10.0);
        let (h, _, _) = g.height_and_floor_targets(&req, None, [0.0; 2]);
        assert!((h - (h0 + rate * g.dt)).abs() < 1e-15, "{h} from {h0}");
        let req = request(&mut g, -0.001);
        let (h, _, _) = g.height_and_floor_targets(&req, None, [0.0; 2]);
        assert!((h - (h0 - 0.001 * g.dt)).abs() < 1e-15);
        // at the top of the range it stays there
        g.height_m = g.height_range.1;
        let req = request(&mut g, 10.0);
        assert_eq!(
            g.height_and_floor_targets(&req, None, [0.0; 2]).0,
            g.height_range.1
        );
        // sitting lowers at the full rate whatever the command's height rate
        let sit = g.read_command(&MotionCommand {
            flags: hexapod_types::motion_flags::SIT,
            height_rate_m_s: 0.01,
            ..MotionCommand::default()
        });
        let (h, _, _) = g.height_and_floor_targets(&sit, None, [0.0; 2]);
        assert!((h - (g.height_range.1 - rate * g.dt)).abs() < 1e-15);
    }

    #[test]
    fn outside_balancing_the_estimate_relaxes_to_level_at_its_rate() {
        let mut g = gait(GaitMode::Combined);
        g.floor = [0.05, -0.05];
        let step = g.cfg.max_floor_rate_rad_s * g.dt;
        // the IMU is not read outside the balancing modes
        let f = g.floor_wanted(Some(&level_imu([0.3, 0.3], imu_status::OK)));
        assert!((f[0] - (0.05 - step)).abs() < 1e-15 && (f[1] + 0.05 - step).abs() < 1e-15);
    }

    #[test]
    fn balancing_moves_the_estimate_by_the_gain_and_skips_unusable_samples() {
        let mut g = gait(GaitMode::BalanceStand);
        // a 0.01 rad roll read, nothing in flight: the estimate moves by gain * 0.01
        let f = g.floor_wanted(Some(&level_imu([0.01, 0.0], imu_status::OK)));
        assert!((f[0] - g.balance_gain * 0.01).abs() < 1e-15, "{f:?}");
        assert_eq!(f[1], 0.0);
        // a large reading: at most the rate limit per period
        let f = g.floor_wanted(Some(&level_imu([1.0, 0.0], imu_status::OK)));
        assert!((f[0] - g.cfg.max_floor_rate_rad_s * g.dt).abs() < 1e-15);
        // calibrating, not finite, or none: the estimate stays; the first two are counted
        g.floor = [0.02, 0.01];
        let bad = [
            level_imu([0.1, 0.0], imu_status::CALIBRATING),
            level_imu([f64::NAN, 0.0], imu_status::OK),
        ];
        for s in &bad {
            assert_eq!(g.floor_wanted(Some(s)), [0.02, 0.01]);
        }
        assert_eq!(g.floor_wanted(None), [0.02, 0.01]);
        assert_eq!(g.stats.imu_ignored, 2);
    }

    #[test]
    fn the_floor_is_clamped_to_the_slope_every_standing_foot_can_take() {
        let g = gait(GaitMode::Combined);
        // a small slope fits as it is
        let small = [0.02, -0.01];
        assert_eq!(g.clamp_floor(small, g.height_m, g.floor), small);
        // 30 degrees does not: it is scaled down (same direction) until every point stands
        let steep = [0.52, 0.0];
        let f = g.clamp_floor(steep, g.height_m, g.floor);
        assert!(f[0] > 0.02 && f[0] < 0.52 && f[1] == 0.0, "{f:?}");
        for (leg, d, _) in g.standing_points() {
            let z = -g.height_m + floor_offset(d[0], d[1], f);
            assert!(
                g.ws.stands(leg, [d[0], d[1], z], g.ws.lift_m()),
                "leg {leg} at {f:?}"
            );
        }
    }

    #[test]
    fn on_a_pitched_floor_the_corner_stances_turn_to_the_sides_keeping_their_reach() {
        // the turn alone: the radii's fit to the feet's depths has its own test
        let mut g = gait(GaitMode::BalanceWalk);
        g.cfg.slope_depth_gain = 0.0;
        g.update_defaults();
        let level = g.defaults;
        let cfg = g.cfg.clone();
        for deg in [
            -15.0f64, -10.0, -6.0, -4.0, -2.0, 0.0, 2.0, 4.0, 6.0, 10.0, 15.0,
        ] {
            for roll in [0.0, 0.1] {
                g.floor = [roll, deg.to_radians()];
                g.update_defaults();
                let turn = cfg.slope_turn_gain
                    * (deg.to_radians().tan().abs() - cfg.slope_from_rad.tan()).max(0.0);
                for (leg, &at_level) in level.iter().enumerate() {
                    let frame = *g.ws.frame(leg);
                    let (r0, b0) = frame.polar(at_level);
                    let (r, b) = frame.polar(g.defaults[leg]);
                    let what = format!("leg {leg} at {deg} deg pitch, roll {roll}");
                    // the roll does not turn them, nor does a pitch below the threshold
                    assert!((r - r0).abs() < 1e-9, "{what}: reach {r0} -> {r}");
                    if frame.mount[0] == 0.0 || turn == 0.0 {
                        assert!((b - b0).abs() < 1e-9, "{what}: turned {b0} -> {b}");
                        continue;
                    }
                    // towards the side (further from the x axis), as far as the bearing range
                    let (lo, hi) = g.ws.bearing_limits(leg);
                    let m = cfg.end_margin_rad;
                    let side = (frame.mount[0] * frame.mount[1]).signum();
                    let want = (b0 + side * turn).clamp(lo + m, hi - m);
                    assert!((b - want).abs() < 1e-9, "{what}: bearing {b}, want {want}");
                    assert!(
                        g.defaults[leg][0].abs() < at_level[0].abs(),
                        "{what}: not closer along x"
                    );
                    assert!(
                        g.ws.stance_box(leg, g.height_m)
                            .contains_local(frame.local(g.defaults[leg]))
                    );
                }
            }
        }
    }

    #[test]
    fn on_a_tilted_floor_each_foot_stands_where_its_own_depth_leaves_it_room_to_lift() {
        // BalanceWalk on floors of -15 to 15 degrees of roll and of pitch, and both: each
        // default foot, on the floor plane at its own depth, has at least the radial room to
        // lift (inside its stance region there) that the body height's radius leaves it, and
        // the uphill feet across 10 degrees gain (the case that walked at 83 % of the speed).
        // Standing (BalanceStand), nothing is fitted.
        let room = |g: &Gait, leg: usize| {
            let d = g.defaults[leg];
            let depth = g.height_m - floor_offset(d[0], d[1], g.floor);
            let bx = g.ws.stance_box(leg, depth);
            let (r, _) = g.ws.frame(leg).polar(d);
            (r - bx.r_lo).min(bx.r_hi - r)
        };
        let degs = [-15.0f64, -10.0, -6.0, -3.0, 0.0, 3.0, 6.0, 10.0, 15.0];
        let mut cases = 0;
        for roll in degs {
            for pitch in degs {
                let floor = [roll.to_radians(), pitch.to_radians()];
                let mut fitted = gait(GaitMode::BalanceWalk);
                let mut flat = gait(GaitMode::BalanceWalk);
                flat.cfg.slope_depth_gain = 0.0;
                for g in [&mut fitted, &mut flat] {
                    g.floor = floor;
                    g.update_defaults();
                }
                for leg in 0..LEGS {
                    let what = format!("leg {leg}, roll {roll}, pitch {pitch}");
                    let (a, b) = (room(&fitted, leg), room(&flat, leg));
                    assert!(a >= b - 1e-3, "{what}: room {a:.4} m against {b:.4}");
                    let below = roll.abs() < 4.0 && pitch.abs() < 4.0;
                    if below {
                        assert_eq!(fitted.defaults[leg], flat.defaults[leg], "{what}");
                    }
                    let y = fitted.ws.frame(leg).mount[1];
                    // uphill: the side the roll raises (floor_offset > 0)
                    if roll.abs() == 10.0 && pitch == 0.0 && y * roll > 0.0 {
                        assert!(a > b + 5e-3, "{what}: room {a:.4} m against {b:.4}");
                    }
                    cases += 1;
                }
                let mut standing = gait(GaitMode::BalanceStand);
                standing.floor = floor;
                standing.update_defaults();
                let level = gait(GaitMode::BalanceStand).defaults;
                assert_eq!(standing.defaults, level, "standing at {roll}, {pitch}");
            }
        }
        assert_eq!(cases, 9 * 9 * LEGS);
    }

    #[test]
    fn balancing_raises_or_lowers_the_body_only_when_a_foot_runs_out_of_room() {
        let mut g = gait(GaitMode::BalanceStand);
        assert_eq!(g.room_direction([0.0; 2]), 0.0, "level: room everywhere");
        // at the top of the height range, a steep roll wants the uphill feet higher than they
        // may stand: raising the body (or, if the downhill feet are also out, the roomier side)
        g.height_m = g.height_range.0;
        g.update_defaults();
        let d = g.room_direction([0.17, 0.0]);
        assert!(
            d != 0.0,
            "a 10 degree roll at the lowest height needs the height to move"
        );
        // with the height command given, the command wins
        let req = request(&mut g, -0.001);
        let (h, _, _) = g.height_and_floor_targets(&req, None, [0.0; 2]);
        assert!(h <= g.height_m);
    }

    #[test]
    fn at_the_lowest_height_balance_walk_still_levels_without_the_depth_margin() {
        // With the defaults keeping room for the full swing (`balance_walk_rise_m` at the lift
        // height), 3 mm above the bottom of the height range the level defaults stand 3 mm below
        // the top of their depths, not 5: the margin is then left out, and a small roll still
        // levels (with it the estimate stayed level however the body tilted). (With the
        // default rise of 15 mm the top of the height range leaves them 15 mm.)
        let full = GaitConfig {
            balance_walk_rise_m: GaitConfig::default().lift_height_m,
            ..GaitConfig::default()
        };
        let mut g = Gait::new(&RobotDescription::phantomx(), full).expect("gait");
        g.mode = GaitMode::BalanceWalk;
        g.height_m = g.height_range.0 + 0.003;
        g.update_defaults();
        let f = g.clamp_floor([0.01, 0.0], g.height_m, [0.0; 2]);
        assert!(f[0] > 0.0, "not levelled at all: {f:?}");
        // higher up the margin holds: no default closer than 5 mm to its depth limits
        let mut g = gait(GaitMode::BalanceWalk);
        g.update_defaults();
        let f = g.clamp_floor([0.3, 0.0], g.height_m, [0.0; 2]);
        for (leg, d, is_default) in g.standing_points() {
            if is_default {
                let z = -g.height_m + floor_offset(d[0], d[1], f);
                for dz in [-ROOM_MARGIN_M, ROOM_MARGIN_M] {
                    assert!(
                        g.ws.stands(leg, [d[0], d[1], z + dz], g.stand_rise()),
                        "leg {leg} at {f:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn walking_in_balance_walk_the_body_makes_room_at_its_own_rate_standing_at_the_descriptions() {
        // A 10 degree roll read by the IMU at the lowest height: the body moves by one period of
        // `balance_height_rate_m_s` when walking in BalanceWalk (a leg in the air), by the
        // description's `height_rate_m_s` standing, in either balancing mode.
        let imu = level_imu([0.17, 0.0], imu_status::OK);
        for (mode, walking) in [
            (GaitMode::BalanceWalk, true),
            (GaitMode::BalanceWalk, false),
            (GaitMode::BalanceStand, false),
        ] {
            let mut g = gait(mode);
            g.height_m = g.height_range.0;
            g.floor = [0.17, 0.0];
            g.update_defaults();
            if walking {
                g.swings[0] = Some(crate::swing::Swing::new(
                    [0.17, 0.0, -g.height_m],
                    [0.17, 0.0, -g.height_m],
                    0.03,
                    2,
                ));
            }
            let req = request(&mut g, 0.0);
            let (h, _, _) = g.height_and_floor_targets(&req, Some(&imu), [0.0; 2]);
            let rate = if walking {
                g.cfg.balance_height_rate_m_s
            } else {
                g.desc.stance.height_rate_m_s
            };
            let moved = (h - g.height_m).abs();
            assert!(
                (moved - rate * g.dt).abs() < 1e-12,
                "{mode:?}, walking {walking}: moved {moved} m in a period, want {}",
                rate * g.dt
            );
        }
    }
}
