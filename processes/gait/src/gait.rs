//! The controller: one [`Gait::step`] per control period turns a motion command (and the latest
//! IMU sample) into six foot targets.
//!
//! Each period, in order:
//! 1. the mode from the command (0 keeps it, unknown values are counted and ignored);
//! 2. the command, limited to what the legs can follow: speed and yaw-rate caps, the rotation
//!    limit while walking and turning, the stance feet's speed, then acceleration limits;
//! 3. the body height (at the description's height rate, inside the stance table) and the floor
//!    estimate (balancing modes) as targets for this period;
//! 4. swings that end land;
//! 5. the stance feet move by eq. 3.1 with their heights on the floor estimate, scaled down
//!    (slowed, or halted) so that no stance foot leaves its workspace and none moves faster than
//!    the servos can carry it;
//! 6. which legs lift: the queue of the mode (eq. 4.2, time to the boundary, or both), the quota
//!    of Table 4.1 and the lift rules; with the sticks released the legs return to the default
//!    stance one at a time, the furthest first;
//! 7. swinging feet move along their ellipses; every target is checked against the workspace.

use hexapod_types::{
    FootTargets, GaitMode, ImuSample, LEGS, MotionCommand, RobotDescription, feet_flags,
    imu_status, motion_flags, phase,
};

use crate::balance::{balance_step, floor_offset, gain_at_rate, relax_step};
use crate::config::{GaitConfig, GaitError};
use crate::motion::{ahead_of, default_stance_xy, queue_distance, stance_update, stand_time_s};
use crate::quota::{STILL_SPEED_M_S, STILL_YAW_RAD_S, lift_allowed, quota};
use crate::swing::Swing;
use crate::workspace::{StandFault, Workspace};

/// While balancing, the body starts rising or sinking when a standing foot comes this close to
/// the depths it may stand at, metres (so the legs keep some room for noise and the next step).
const ROOM_MARGIN_M: f64 = 0.005;
/// ... and, with both sides near their limits, stops when their room differs by less than this.
const ROOM_TOLERANCE_M: f64 = 0.001;
/// The lowest swing worth making, metres (below it the foot would drag).
const MIN_LIFT_M: f64 = 0.01;
/// A lowered swing's top stays this far below the top of the workspace table, metres.
const LIFT_TOP_MARGIN_M: f64 = 0.002;

/// Counters of what the controller did, for diagnostics and for comparing modes.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct GaitStats {
    /// Periods run.
    pub steps: u64,
    /// Swings started.
    pub lifts: u64,
    /// Periods in which the body was slowed to keep a stance foot inside its workspace.
    pub slowed: u64,
    /// Periods in which the body was halted for the same reason.
    pub halted: u64,
    /// Periods in which the command was limited (caps or acceleration).
    pub command_limited: u64,
    /// Commands with a mode value that is not a [`GaitMode`].
    pub unknown_modes: u64,
    /// Commands with a non-finite number (treated as a stop).
    pub bad_commands: u64,
    /// Targets that had to be moved back into the workspace before publishing (should stay 0).
    pub workspace_corrections: u64,
    /// IMU samples not used (status not OK, or not finite) in a balancing mode.
    pub imu_ignored: u64,
    /// Distance the limited command asked the body to travel, metres (before slowing).
    pub wanted_path_m: f64,
    /// Distance the body was moved, metres.
    pub moved_path_m: f64,
    /// Turn the limited command asked for, rad (before slowing).
    pub wanted_turn_rad: f64,
    /// Turn the body was given, rad.
    pub moved_turn_rad: f64,
}

/// The gait planner. See the module docs for what one step does.
#[derive(Debug, Clone)]
pub struct Gait {
    desc: RobotDescription,
    cfg: GaitConfig,
    ws: Workspace,
    dt: f64,
    mode: GaitMode,
    height_m: f64,
    height_range: (f64, f64),
    floor: [f64; 2],
    floor_seen: [f64; 2],
    floor_follow: f64,
    velocity: [f64; 2],
    yaw_rate: f64,
    feet: [[f64; 3]; LEGS],
    swings: [Option<Swing>; LEGS],
    defaults: [[f64; 2]; LEGS],
    foot_speed_m_s: f64,
    joint_step_rad: f64,
    reach_radius_m: f64,
    balance_gain: f64,
    balance_walk_gain: f64,
    quota: u8,
    stats: GaitStats,
}

impl Gait {
    /// A controller for `desc`, standing at the default height and stance.
    pub fn new(desc: &RobotDescription, cfg: GaitConfig) -> Result<Self, GaitError> {
        cfg.validate()?;
        let ws = Workspace::new(desc, cfg.lift_height_m)?;
        let (t_lo, t_hi) = desc.height_range_m();
        let (d_lo, d_hi) = ws.stance_depth_range();
        let height_range = (t_lo.max(d_lo), t_hi.min(d_hi));
        if height_range.0 > height_range.1 {
            return Err(GaitError::Config {
                field: "lift_height_m",
                problem: format!(
                    "a {} m lift leaves no body height in the stance table inside the workspace",
                    cfg.lift_height_m
                ),
            });
        }
        // Every default stance of the table must leave room to lift and to land with margin.
        for leg in 0..LEGS {
            let (m, yaw) = desc.mount(leg);
            let frame = crate::workspace::LegFrame::new(m, yaw);
            let mut h = height_range.0;
            while h <= height_range.1 + 1e-9 {
                let bx = ws
                    .stance_box(leg, h)
                    .shrunk(cfg.end_margin_m, cfg.end_margin_rad);
                let p = default_stance_xy(desc, &frame, leg, h);
                if !bx.contains_local(frame.local(p)) {
                    return Err(GaitError::StanceOutsideWorkspace {
                        leg: desc.legs[leg].name.clone(),
                        height_m: h,
                        radius_m: desc.stance_at(leg, h).0,
                        lo_m: bx.r_lo,
                        hi_m: bx.r_hi,
                    });
                }
                h += 0.0025;
            }
        }
        let joint_rate = desc.servo.model.saturation_deg_s.to_radians() * cfg.servo_speed_fraction;
        // The nominal foot speed: the slowest direction at the default stance (and a lift above
        // it) over the height range. Commands are limited by it; the exact per-period check is
        // in joint space ([`Gait::safe_scale`], [`Gait::lift`]).
        let mut foot_speed_m_s = f64::INFINITY;
        let mut h = height_range.0;
        while h <= height_range.1 + 1e-9 {
            for leg in 0..LEGS {
                let (r, _) = desc.stance_at(leg, h);
                for depth in [h, h - cfg.lift_height_m] {
                    foot_speed_m_s = foot_speed_m_s.min(crate::workspace::foot_speed_at_m_s(
                        desc, r, depth, joint_rate,
                    ));
                }
            }
            h += 0.005;
        }
        if foot_speed_m_s < 2.0 * desc.stance.height_rate_m_s {
            return Err(GaitError::ServosTooSlow { foot_speed_m_s });
        }
        let reach_radius_m = (0..LEGS)
            .map(|l| {
                let (m, _) = desc.mount(l);
                m[0].hypot(m[1])
            })
            .fold(0.0, f64::max)
            + desc.workspace.rows.iter().map(|r| r[2]).fold(0.0, f64::max);
        let height_m = desc
            .stance
            .default_height_m
            .clamp(height_range.0, height_range.1);
        // the body's share of the estimate's change per period (first-order lag)
        let floor_follow = if cfg.balance_lag_s > 0.0 {
            1.0 - (-1.0 / (cfg.rate_hz * cfg.balance_lag_s)).exp()
        } else {
            1.0
        };
        let mut g = Self {
            desc: desc.clone(),
            dt: 1.0 / cfg.rate_hz,
            mode: cfg.initial_mode,
            balance_gain: gain_at_rate(cfg.balance_gain, cfg.balance_reference_hz, cfg.rate_hz),
            balance_walk_gain: gain_at_rate(
                cfg.balance_walk_gain,
                cfg.balance_reference_hz,
                cfg.rate_hz,
            ),
            joint_step_rad: joint_rate / cfg.rate_hz,
            cfg,
            ws,
            height_m,
            height_range,
            floor: [0.0; 2],
            floor_seen: [0.0; 2],
            floor_follow,
            velocity: [0.0; 2],
            yaw_rate: 0.0,
            feet: [[0.0; 3]; LEGS],
            swings: [None; LEGS],
            defaults: [[0.0; 2]; LEGS],
            foot_speed_m_s,
            reach_radius_m,
            quota: 1,
            stats: GaitStats::default(),
        };
        g.update_defaults();
        for leg in 0..LEGS {
            let d = g.defaults[leg];
            g.feet[leg] = [d[0], d[1], -height_m];
        }
        Ok(g)
    }

    /// The active mode.
    pub fn mode(&self) -> GaitMode {
        self.mode
    }

    /// The body height, metres.
    pub fn height_m(&self) -> f64 {
        self.height_m
    }

    /// The current foot targets (body frame, metres).
    pub fn feet(&self) -> &[[f64; 3]; LEGS] {
        &self.feet
    }

    /// Which legs are in the air.
    pub fn in_air(&self) -> [bool; LEGS] {
        self.swings.map(|s| s.is_some())
    }

    /// The floor estimate, roll and pitch, rad.
    pub fn floor_roll_pitch_rad(&self) -> [f64; 2] {
        self.floor
    }

    /// What the controller did so far.
    pub fn stats(&self) -> &GaitStats {
        &self.stats
    }

    /// The workspace the controller keeps to.
    pub fn workspace(&self) -> &Workspace {
        &self.ws
    }

    /// The configuration in use.
    pub fn config(&self) -> &GaitConfig {
        &self.cfg
    }

    /// The nominal foot speed, m/s: the servos' saturation speed (times `servo_speed_fraction`)
    /// through the leg's Jacobian in its slowest direction at the default stance. The command is
    /// limited so no stance foot needs more; the exact check is per joint and period.
    pub fn foot_speed_bound_m_s(&self) -> f64 {
        self.foot_speed_m_s
    }

    /// The most any joint may turn in one period, rad (saturation speed times
    /// `servo_speed_fraction`, over the rate).
    pub fn joint_step_bound_rad(&self) -> f64 {
        self.joint_step_rad
    }

    /// Joint angles `[coxa, femur, knee]` of the planar leg model for a foot target.
    fn angles(&self, leg: usize, p: [f64; 3]) -> Option<[f64; 3]> {
        crate::workspace::leg_angles(&self.desc, &self.ws, leg, p)
    }

    /// The default stance of every leg at the current height, body frame `(x, y)`.
    pub fn default_stance(&self) -> &[[f64; 2]; LEGS] {
        &self.defaults
    }

    fn update_defaults(&mut self) {
        for leg in 0..LEGS {
            self.defaults[leg] =
                default_stance_xy(&self.desc, self.ws.frame(leg), leg, self.height_m);
        }
    }

    /// One control period.
    pub fn step(&mut self, cmd: &MotionCommand, imu: Option<&ImuSample>) -> FootTargets {
        let dt = self.dt;
        self.stats.steps += 1;
        let mut flags = 0u8;

        // 1. mode and flags; bad numbers are a stop
        if cmd.mode != 0 {
            match GaitMode::from_u8(cmd.mode) {
                Some(m) => self.mode = m,
                None => self.stats.unknown_modes += 1,
            }
        }
        let stop = cmd.flags & motion_flags::STOP != 0;
        let sit = cmd.flags & motion_flags::SIT != 0;
        if stop || sit {
            flags |= feet_flags::STOPPED;
        }
        let finite = cmd.velocity_m_s.iter().all(|v| v.is_finite())
            && cmd.yaw_rate_rad_s.is_finite()
            && cmd.height_rate_m_s.is_finite();
        if !finite {
            self.stats.bad_commands += 1;
        }
        let sticks = finite && !stop && !sit && self.mode != GaitMode::BalanceStand;
        let (v_cmd, w_cmd) = if sticks {
            (cmd.velocity_m_s, cmd.yaw_rate_rad_s)
        } else {
            ([0.0; 2], 0.0)
        };

        // 2. what the legs can follow
        let (v_lim, w_lim, mut limited) = self.limit_command(v_cmd, w_cmd);
        let stopping = stop || sit || !finite;
        let (acc, yacc) = if stopping {
            (self.cfg.stop_decel_m_s2, self.cfg.stop_decel_m_s2)
        } else {
            (self.cfg.max_accel_m_s2, self.cfg.max_yaw_accel_rad_s2)
        };
        let dv = [v_lim[0] - self.velocity[0], v_lim[1] - self.velocity[1]];
        let dv_len = dv[0].hypot(dv[1]);
        let dv_max = acc * dt;
        let v = if dv_len > dv_max {
            limited = true;
            let k = dv_max / dv_len;
            [self.velocity[0] + dv[0] * k, self.velocity[1] + dv[1] * k]
        } else {
            v_lim
        };
        let dw = w_lim - self.yaw_rate;
        let w = if dw.abs() > yacc * dt {
            limited = true;
            self.yaw_rate + dw.signum() * yacc * dt
        } else {
            w_lim
        };
        if limited {
            flags |= feet_flags::COMMAND_LIMITED;
            self.stats.command_limited += 1;
        }

        // 3. height and floor targets for this period; while balancing with the height left
        // alone, the body moves up or down to give the legs room for the floor's slope
        let hr_max = self.desc.stance.height_rate_m_s;
        let floor_wanted = self.floor_wanted(imu);
        let balancing = matches!(self.mode, GaitMode::BalanceStand | GaitMode::BalanceWalk);
        let hr = if sit {
            -hr_max
        } else if !finite {
            0.0
        } else if cmd.height_rate_m_s != 0.0 || !balancing {
            cmd.height_rate_m_s.clamp(-hr_max, hr_max)
        } else {
            self.room_direction(floor_wanted) * hr_max
        };
        let h_target = (self.height_m + hr * dt).clamp(self.height_range.0, self.height_range.1);
        let floor_target = self.clamp_floor(floor_wanted, h_target);

        // 4. swings move on (slower than planned if the servos could not follow, e.g. when the
        // ground under the landing moved), and those that reached their end land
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
        self.quota = quota(v[0].hypot(v[1]), w);

        // 5. stance feet, scaled so none leaves its workspace or outruns the servos: slowed ahead
        // of time when a foot would reach its boundary before it may lift, and exactly so that
        // no foot leaves this period
        let (v_wanted, w_wanted) = (v, w);
        let ahead = self.anticipate(v, w);
        let v = [v[0] * ahead, v[1] * ahead];
        let w = w * ahead;
        let (mut h_target, mut floor_target) = (h_target, floor_target);
        let mut s_exact = self.safe_scale(v, w, h_target, floor_target);
        if s_exact <= 0.0 && (v[0] != 0.0 || v[1] != 0.0 || w != 0.0) {
            // the body's height or tilt would take a foot out however little the body walks
            // (at the limit of the legs' reach, where a noisy estimate pushes every period):
            // hold them this period and walk, rather than halt for good
            let s_hold = self.safe_scale(v, w, self.height_m, self.floor);
            if s_hold > 0.0 {
                (h_target, floor_target, s_exact) = (self.height_m, self.floor, s_hold);
            }
        }
        let s = ahead * s_exact;
        if s < 1.0 {
            if s <= 0.0 {
                flags |= feet_flags::HALTED;
                self.stats.halted += 1;
            } else {
                flags |= feet_flags::SLOWED;
                self.stats.slowed += 1;
            }
        }
        let v = [v[0] * s_exact, v[1] * s_exact];
        let w = w * s_exact;
        let h = self.height_m + s_exact * (h_target - self.height_m);
        let floor = [
            self.floor[0] + s_exact * (floor_target[0] - self.floor[0]),
            self.floor[1] + s_exact * (floor_target[1] - self.floor[1]),
        ];
        for leg in 0..LEGS {
            if self.swings[leg].is_none() {
                self.feet[leg] = self.moved(self.feet[leg], v, w, h, floor);
            }
        }
        self.stats.wanted_path_m += v_wanted[0].hypot(v_wanted[1]) * dt;
        self.stats.moved_path_m += v[0].hypot(v[1]) * dt;
        self.stats.wanted_turn_rad += w_wanted.abs() * dt;
        self.stats.moved_turn_rad += w.abs() * dt;
        self.velocity = v;
        self.yaw_rate = w;
        self.height_m = h;
        self.floor = floor;
        // what of the estimate the body has taken up by the next IMU reading
        for (seen, f) in self.floor_seen.iter_mut().zip(floor) {
            *seen += self.floor_follow * (f - *seen);
        }
        self.update_defaults();
        // 6. lifts, after the stance motion: a leg starts its swing from where the stance left
        // it, a point the scale above has already kept inside.
        self.plan_lifts(v_wanted, w_wanted);

        // 7. swings, and the last check
        let phases = self.swings.map(|s| {
            if s.is_some() {
                phase::SWING
            } else {
                phase::STANCE
            }
        });
        for leg in 0..LEGS {
            if self.swings[leg].is_some() {
                self.feet[leg] = self.swing_point(leg);
            }
            if !self.ws.contains(leg, self.feet[leg]) {
                self.stats.workspace_corrections += 1;
                self.feet[leg] = self.ws.clamp(leg, self.feet[leg]);
            }
        }

        FootTargets {
            feet_m: self.feet,
            body_velocity_m_s: self.velocity,
            body_yaw_rate_rad_s: self.yaw_rate,
            body_height_m: self.height_m,
            floor_roll_pitch_rad: self.floor,
            phase: phases,
            legs_allowed_in_air: self.quota,
            mode: self.mode as u8,
            flags,
            ..FootTargets::default()
        }
    }

    /// Speed and yaw caps, the rotation limit while walking, and the stance feet's speed.
    fn limit_command(&self, v: [f64; 2], w: f64) -> ([f64; 2], f64, bool) {
        let c = &self.cfg;
        let mut limited = false;
        let mut v = v;
        let mut w = w;
        let speed = v[0].hypot(v[1]);
        if speed > c.max_speed_m_s {
            let k = c.max_speed_m_s / speed;
            v = [v[0] * k, v[1] * k];
            limited = true;
        }
        let speed = v[0].hypot(v[1]);
        let frac_v = if c.max_speed_m_s > 0.0 {
            speed / c.max_speed_m_s
        } else {
            0.0
        };
        let w_max = c.max_yaw_rate_rad_s * (c.walk_turn_limit - frac_v).clamp(0.0, 1.0);
        if w.abs() > w_max {
            w = w.clamp(-w_max, w_max);
            limited = true;
        }
        let foot = speed + w.abs() * self.reach_radius_m;
        if foot > self.foot_speed_m_s {
            let k = self.foot_speed_m_s / foot;
            v = [v[0] * k, v[1] * k];
            w *= k;
            limited = true;
        }
        (v, w, limited)
    }

    /// The floor estimate wanted for this period: balancing modes level the body from the IMU,
    /// the others let the estimate relax to level ([`Gait::clamp_floor`] then keeps the default
    /// stance at depths the workspace allows).
    fn floor_wanted(&mut self, imu: Option<&ImuSample>) -> [f64; 2] {
        let max_step = self.cfg.max_floor_rate_rad_s * self.dt;
        let gain = match self.mode {
            GaitMode::BalanceStand => Some(self.balance_gain),
            // standing still in BalanceWalk, nothing disturbs the reading: level as mode 6 does
            GaitMode::BalanceWalk if self.walking() => Some(self.balance_walk_gain),
            GaitMode::BalanceWalk => Some(self.balance_gain),
            _ => None,
        };
        match (gain, imu) {
            (Some(g), Some(s)) => {
                let usable = (s.status == imu_status::OK || s.status == imu_status::RETRIED)
                    && s.rpy_rad[0].is_finite()
                    && s.rpy_rad[1].is_finite();
                if usable {
                    // the reading minus the part of the estimate still on its way to the body
                    let in_flight = [
                        self.floor[0] - self.floor_seen[0],
                        self.floor[1] - self.floor_seen[1],
                    ];
                    balance_step(
                        self.floor,
                        [s.rpy_rad[0] - in_flight[0], s.rpy_rad[1] - in_flight[1]],
                        g,
                        max_step,
                        self.cfg.max_floor_angle_rad,
                    )
                } else {
                    self.stats.imu_ignored += 1;
                    self.floor
                }
            }
            (Some(_), None) => self.floor,
            (None, _) => relax_step(self.floor, max_step),
        }
    }

    /// Whether the body moves or a leg is in the air (the IMU then reads the steps too).
    fn walking(&self) -> bool {
        self.velocity[0].hypot(self.velocity[1]) >= STILL_SPEED_M_S
            || self.yaw_rate.abs() >= STILL_YAW_RAD_S
            || self.swings.iter().any(Option::is_some)
    }

    /// Whether standing feet must stay where they can lift by the full swing height. Balancing
    /// in place (mode 6) uses the whole workspace instead: a 10 degree floor needs about 97 mm
    /// between the middle legs' feet, more than the stance region's 90 mm of depth, while the
    /// workspace has 120 mm; a foot up there steps with a lower swing ([`Gait::lift`]).
    #[inline]
    fn liftable(&self) -> bool {
        self.mode != GaitMode::BalanceStand
    }

    /// Where feet stand on the floor plane: the default stance (where swings land) and the stance
    /// feet now, as `(leg, body (x, y), is the default)`.
    fn standing_points(&self) -> impl Iterator<Item = (usize, [f64; 2], bool)> + '_ {
        let stance_feet = (0..LEGS)
            .filter(|l| self.swings[*l].is_none())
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
                let floor = self.clamp_floor(floor, self.height_m);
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
        let liftable = self.liftable();
        let walking = self.mode != GaitMode::BalanceStand;
        let (d_lo, d_hi) = if liftable {
            self.ws.stance_depth_range()
        } else {
            self.ws.depth_range()
        };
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
                f(&|dz: f64| self.ws.stand_fault(leg, [d[0], d[1], z + dz], liftable));
            }
        }
    }

    /// Scales the floor estimate's slope down until every default stance foot, and every foot
    /// standing now, is where it may stand ([`Workspace::stands`]: depth, radius and bearing).
    fn clamp_floor(&self, floor: [f64; 2], height: f64) -> [f64; 2] {
        let liftable = self.liftable();
        let scaled = |k: f64| floor.map(|a| (k * a.tan()).atan());
        let fits = |f: [f64; 2]| {
            self.standing_points().all(|(leg, d, _)| {
                let z = -height + floor_offset(d[0], d[1], f);
                self.ws.stands(leg, [d[0], d[1], z], liftable)
            })
        };
        if fits(floor) {
            return floor;
        }
        if !fits([0.0; 2]) {
            // a foot is out of place even on a level plane (just after a change of mode): keep
            // the estimate and let the stance motion bring it back ([`Gait::safe_scale`])
            return self.floor;
        }
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..14 {
            let mid = 0.5 * (lo + hi);
            if fits(scaled(mid)) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        scaled(lo)
    }

    /// A stance foot after one period of motion (eq. 3.1) standing on the floor estimate.
    #[inline]
    fn moved(&self, p: [f64; 3], v: [f64; 2], w: f64, height: f64, floor: [f64; 2]) -> [f64; 3] {
        let xy = stance_update([p[0], p[1]], v, w, self.dt);
        [xy[0], xy[1], -height + floor_offset(xy[0], xy[1], floor)]
    }

    /// The largest fraction of this period's motion (velocity, yaw, height and floor changes
    /// together) that keeps every stance foot liftable and within the servos' speed.
    fn safe_scale(&self, v: [f64; 2], w: f64, h: f64, floor: [f64; 2]) -> f64 {
        let step_max = self.joint_step_rad;
        // Swings are planned within `step_max`; what the body's rising or tilting adds to them
        // may use the servos' headroom, never more.
        let swing_max = 0.95 * step_max / self.cfg.servo_speed_fraction;
        let now: [Option<[f64; 3]>; LEGS] =
            std::array::from_fn(|leg| self.angles(leg, self.feet[leg]));
        let liftable = self.liftable();
        let ok = |s: f64| {
            let vs = [v[0] * s, v[1] * s];
            let hs = self.height_m + s * (h - self.height_m);
            let fs = [
                self.floor[0] + s * (floor[0] - self.floor[0]),
                self.floor[1] + s * (floor[1] - self.floor[1]),
            ];
            (0..LEGS).all(|leg| {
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
                    if !self.ws.stands(leg, at(pi, ground), liftable)
                        && self.ws.stands(leg, at(pi, ground_now), liftable)
                    {
                        return false;
                    }
                    return match (now[leg], self.angles(leg, q)) {
                        (Some(a), Some(b)) => (0..3).all(|j| (a[j] - b[j]).abs() <= swing_max),
                        _ => true,
                    };
                }
                let q = self.moved(self.feet[leg], vs, w * s, hs, fs);
                if !self.ws.stands(leg, q, liftable) {
                    // a foot already outside (just after a change of mode) may move, as long
                    // as it does not get further out
                    let p = self.feet[leg];
                    let before = self.ws.stand_excess(leg, p, liftable);
                    if before == 0.0 || self.ws.stand_excess(leg, q, liftable) > before + 1e-12 {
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
        let (mut lo, mut hi) = (0.0, 1.0);
        if !ok(0.0) {
            return 0.0;
        }
        for _ in 0..12 {
            let mid = 0.5 * (lo + hi);
            if ok(mid) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        // a sliver of motion is not worth a flag of "slowed": call it halted
        if lo < 1e-3 { 0.0 } else { lo }
    }

    /// Time until a stance foot would leave its workspace at this motion (mode 2's virtual steps
    /// of eq. 3.1, one every `virtual_step_s`), up to the horizon.
    fn time_to_exit(&self, leg: usize, v: [f64; 2], w: f64) -> f64 {
        let p = self.feet[leg];
        let bx = self.ws.stance_box(leg, -p[2]);
        let frame = self.ws.frame(leg);
        let step = self.cfg.virtual_step_s;
        let n = (self.cfg.horizon_s / step).ceil() as u32;
        let mut xy = [p[0], p[1]];
        for k in 1..=n {
            let next = stance_update(xy, v, w, step);
            if !bx.contains_local(frame.local(next)) {
                // refine inside the last virtual step
                let (mut lo, mut hi) = (0.0, step);
                for _ in 0..5 {
                    let mid = 0.5 * (lo + hi);
                    if bx.contains_local(frame.local(stance_update(xy, v, w, mid))) {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                return f64::from(k - 1) * step + lo;
            }
            xy = next;
        }
        self.cfg.horizon_s
    }

    /// Slows the body ahead of time when a stance foot would reach its boundary before it can
    /// lift (a neighbour or the other front or rear leg is in the air, or the quota is full):
    /// the fraction of the motion at which it reaches the boundary just as it may lift.
    fn anticipate(&self, v: [f64; 2], w: f64) -> f64 {
        let in_air = self.in_air();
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

    /// Chooses legs to lift this period and plans their swings. `v` and `w` are the motion the
    /// command asks for (after limiting, before any slowing), so a halted body still steps.
    fn plan_lifts(&mut self, v: [f64; 2], w: f64) {
        let moving = v[0].hypot(v[1]) >= STILL_SPEED_M_S || w.abs() >= STILL_YAW_RAD_S;
        let in_air = self.in_air();
        let air_mask = mask(&in_air);
        if !moving {
            // sticks released: back to the default stance one leg at a time, the furthest first
            if air_mask != 0 {
                return;
            }
            // (a foot standing too high for any swing stays, and the next furthest steps)
            let mut tried = 0u8;
            loop {
                let mut best = None;
                let mut best_d = self.cfg.min_step_m;
                for leg in (0..LEGS).filter(|l| tried & (1 << l) == 0) {
                    let end = self.landing(leg, self.defaults[leg]);
                    let d = dist3(self.feet[leg], end);
                    if d >= best_d {
                        best_d = d;
                        best = Some((leg, end));
                    }
                }
                match best {
                    Some((leg, end)) if !self.lift(leg, end) => tried |= 1 << leg,
                    _ => return,
                }
            }
        }
        let room = usize::from(self.quota).saturating_sub(air_mask.count_ones() as usize);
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
            let all = set | air_mask;
            let legs: [bool; LEGS] = std::array::from_fn(|i| all & (1 << i) != 0);
            if !lift_allowed(&legs) {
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

    /// Equation 3.12's `s`: half the stand time at the current quota (mode 2: all of it).
    fn end_time_s(&self) -> f64 {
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
    fn end_position(&self, leg: usize, v: [f64; 2], w: f64) -> [f64; 3] {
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
            let (mut lo, mut hi) = (0.0, s_nom);
            for _ in 0..10 {
                let mid = 0.5 * (lo + hi);
                if inside(mid) {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            lo
        };
        self.landing(leg, ahead_of(d, v, w, s, s))
    }

    /// A landing point at body `(x, y)`: on the floor estimate, inside the stance region with margin.
    fn landing(&self, leg: usize, xy: [f64; 2]) -> [f64; 3] {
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
    fn lift(&mut self, leg: usize, end: [f64; 3]) -> bool {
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

    /// Periods a swing needs: at least the lift duration, and long enough that no joint turns
    /// faster than the servos can (the path sampled at 24 points of the ellipse).
    fn swing_samples(&self, leg: usize, swing: &Swing) -> u32 {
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
    fn swing_pace(&self, leg: usize) -> f64 {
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
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..8 {
            let mid = 0.5 * (lo + hi);
            if ok(mid) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        lo
    }

    /// The ground under a swing's start and end now (body z), from the height and floor estimate.
    fn swing_ground(&self, leg: usize, s: &Swing) -> [f64; 2] {
        self.swing_ground_at(leg, s, self.height_m, self.floor)
    }

    /// The same for a body at `height` on a floor estimate `floor`.
    fn swing_ground_at(&self, leg: usize, s: &Swing, height: f64, floor: [f64; 2]) -> [f64; 2] {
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
    fn keep_landing_inside(&mut self, leg: usize) {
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
    fn swing_point(&self, leg: usize) -> [f64; 3] {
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
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..12 {
            let mid = 0.5 * (lo + hi);
            if self.ws.contains(leg, at(part(mid))) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        at(part(lo))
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

/// Legs as bits, leg `i` at bit `i`.
#[inline]
fn mask(legs: &[bool; LEGS]) -> u8 {
    legs.iter()
        .enumerate()
        .fold(0, |m, (i, a)| if *a { m | (1 << i) } else { m })
}

#[inline]
fn dist3(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}
