//! The controller: one [`Gait::step`] per control period turns a motion command (and the latest
//! IMU sample) into six foot targets.
//!
//! [`Gait::step`] reads top-down, one call per stage; each stage is its own module with its own
//! unit tests:
//! 1. the mode from the command (0 keeps it, unknown values are counted and ignored) and what
//!    the command asks for ([`command`]); while a pose taken up from the servos settles onto the
//!    plane, that settling is the whole period ([`start`]);
//! 2. the command, limited to what the legs can follow: speed and yaw-rate caps, the rotation
//!    limit while walking and turning, the stance feet's speed, then acceleration limits
//!    ([`command`]); the body pose the command asks for, clamped, and this period's move
//!    towards it ([`pose`]);
//! 3. the body height (at the description's height rate, inside the stance table) and the floor
//!    estimate (balancing modes) as targets for this period, and what is left of the legs'
//!    reach for the body's roll and pitch ([`height`]);
//! 4. swings that end land ([`swings`]);
//! 5. the stance feet move by eq. 3.1 (the walking motion and the pose's change) with their
//!    heights on the floor estimate, scaled down
//!    (slowed, or halted) so that no stance foot leaves its workspace and none moves faster than
//!    the servos can carry it ([`stance`]);
//! 6. which legs lift: the queue of the mode (eq. 4.2, time to the boundary, or both), the quota
//!    of Table 4.1 (or the chosen gait's: tripod 3, ripple 2, wave 1) and the lift rules; in
//!    single-leg mode the held leg follows the sticks instead ([`single_leg`]); with the sticks released the legs return to the default
//!    stance one at a time, the furthest first ([`lifts`]);
//! 7. swinging feet move along their ellipses; every target is checked against the workspace
//!    ([`swings`]).
//!
//! The stages share the controller's state (the feet, the swings, the body's motion, height and
//! floor estimate), so each is an `impl Gait` block in its module rather than a free function;
//! where a stage is a pure rule (the caps and acceleration limits) it is a free function.

mod command;
mod fault;
mod ground;
mod height;
mod lifts;
mod pose;
mod single_leg;
mod stance;
mod start;
mod swings;

use hexapod_types::{
    FootTargets, GaitChoice, GaitMode, ImuSample, LEGS, MotionCommand, RobotDescription,
    feet_flags, phase,
};

pub use fault::{FAULT_BITS, leg_faults, support_margin_m};
pub use ground::{GroundConfig, expected_forces, foot_forces, legs_moving};
pub use pose::BodyPose;
pub use start::{GaitState, START_TOLERANCE_RAD};

use crate::balance::gain_at_rate;
use crate::config::{GaitConfig, GaitError};
use crate::motion::default_stance_xy;
use crate::quota::quota;
use crate::swing::Swing;
use crate::workspace::Workspace;

/// The distance between two points, metres.
#[inline]
pub(crate) fn dist3(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// The largest `x` in `[0, hi]` that `ok` holds for, to `steps` halvings of the interval, given
/// that it holds at 0 (0 when it holds nowhere in between): the gait's scales (how far a motion,
/// a swing or an offset may go this period) are each the edge of a region it is inside at 0.
fn largest_passing(hi: f64, steps: u32, ok: impl Fn(f64) -> bool) -> f64 {
    let (mut lo, mut hi) = (0.0, hi);
    for _ in 0..steps {
        let mid = 0.5 * (lo + hi);
        if ok(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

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
    /// Commands with a gait value that is not a [`GaitChoice`].
    pub unknown_gaits: u64,
    /// Commands with a single-leg value that is no leg (above 6).
    pub unknown_legs: u64,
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
    /// Poses taken up from the servos ([`Gait::take_up`]).
    pub taken_up: u64,
    /// Times the core went back to an earlier state ([`Gait::restore`]): the servos turned out
    /// to hold older targets than the latest.
    pub rewound: u64,
    /// Periods spent settling a taken-up pose onto the plane.
    pub settle_periods: u64,
    /// Legs parked for a servo fault ([`fault`]).
    pub parked: u64,
    /// Parked legs that rejoined the gait.
    pub rejoined: u64,
    /// Foot-periods spent reaching down for ground not found where a swing ended ([`ground`]).
    pub reaching_periods: u64,
    /// Landings that found no ground within reach (the foot stood where its reach ended).
    pub ground_missed: u64,
}

/// The gait planner. See the module docs for what one step does.
#[derive(Debug, Clone)]
pub struct Gait {
    desc: RobotDescription,
    cfg: GaitConfig,
    ws: Workspace,
    dt: f64,
    mode: GaitMode,
    gait: GaitChoice,
    /// The body pose over the feet the gait holds now ([`pose`]).
    pose: BodyPose,
    /// The body-frame velocity and yaw rate of the last period's change of pose.
    pose_motion: ([f64; 2], f64),
    /// The leg held up in single-leg mode ([`single_leg`]).
    held: Option<usize>,
    /// The legs whose servos failed, as last set ([`fault`]).
    faulty: [bool; LEGS],
    /// Where a leg with a servo that holds still can park its foot, as last set
    /// ([`Gait::set_held_park`]); `None`: [`Gait::free_park_point`].
    held_park: [Option<[f64; 3]>; LEGS],
    /// The leg parked for a fault ([`fault`]).
    parked: Option<usize>,
    /// Periods the parked leg's servos have been healthy.
    healthy_periods: u32,
    /// The parked leg is coming back.
    rejoining: bool,
    /// How far the pose was from it last period, metres.
    shift_gap_m: f64,
    /// The feet step home one at a time before the walk goes on: the five standing once a leg
    /// is parked, and the six once it has rejoined ([`fault`]).
    homing: bool,
    /// The leg a cover step made room for: it steps home next ([`Gait::cover_step`]).
    covered: Option<usize>,
    /// Cover steps made since the leg was parked, or walking since the last foot one of them
    /// freed lifted: bounded by [`fault::MAX_COVER_STEPS`], so a cycle of them ends the homing
    /// (or leaves the stuck foot to halt the walk) instead of stepping in place for good.
    cover_steps: u8,
    height_m: f64,
    height_range: (f64, f64),
    floor: [f64; 2],
    floor_seen: [f64; 2],
    floor_follow: f64,
    velocity: [f64; 2],
    yaw_rate: f64,
    feet: [[f64; 3]; LEGS],
    /// What each foot feels of the ground and the offset it stands at ([`ground`]).
    ground: ground::GroundState,
    /// The targets last published: the feet with their ground offsets.
    published: [[f64; 3]; LEGS],
    swings: [Option<Swing>; LEGS],
    /// While settling a taken-up pose: each foot's goal on the plane ([`start`]).
    settle: Option<[[f64; 3]; LEGS]>,
    defaults: [[f64; 2]; LEGS],
    foot_speed_m_s: f64,
    joint_step_rad: f64,
    reach_radius_m: f64,
    balance_gain: f64,
    balance_walk_gain: f64,
    quota: u8,
    /// The fraction of the limited command's motion the last period made (1 unless slowed or
    /// halted).
    made: f64,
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
        // (the operator's rate: the balancing one is a wish the stance stage scales down to
        // what the servos follow, `safe_scale`)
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
            gait: cfg.initial_gait,
            pose: BodyPose::NEUTRAL,
            pose_motion: ([0.0; 2], 0.0),
            held: None,
            faulty: [false; LEGS],
            held_park: [None; LEGS],
            parked: None,
            healthy_periods: 0,
            rejoining: false,
            shift_gap_m: f64::INFINITY,
            homing: false,
            covered: None,
            cover_steps: 0,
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
            ground: ground::GroundState::FLAT,
            published: [[0.0; 3]; LEGS],
            swings: [None; LEGS],
            settle: None,
            defaults: [[0.0; 2]; LEGS],
            foot_speed_m_s,
            reach_radius_m,
            quota: 1,
            made: 1.0,
            stats: GaitStats::default(),
        };
        g.update_defaults();
        for leg in 0..LEGS {
            let d = g.defaults[leg];
            g.feet[leg] = [d[0], d[1], -height_m];
        }
        g.published = g.feet;
        Ok(g)
    }

    /// The active mode.
    pub fn mode(&self) -> GaitMode {
        self.mode
    }

    /// The active gait (how many legs swing together).
    pub fn gait_choice(&self) -> GaitChoice {
        self.gait
    }

    /// The body pose over the feet the gait holds now.
    pub fn pose(&self) -> &BodyPose {
        &self.pose
    }

    /// The body-frame velocity and yaw rate of the last period's change of pose (zero once the
    /// pose is reached): body motion a velocity estimate sees that the walking command did not
    /// ask for.
    pub fn pose_motion(&self) -> ([f64; 2], f64) {
        self.pose_motion
    }

    /// The body height, metres.
    pub fn height_m(&self) -> f64 {
        self.height_m
    }

    /// The current foot targets (body frame, metres): the last published, each foot at its
    /// ground offset ([`Gait::ground_offsets_m`]).
    pub fn feet(&self) -> &[[f64; 3]; LEGS] {
        &self.published
    }

    /// Which legs are in the air.
    pub fn in_air(&self) -> [bool; LEGS] {
        std::array::from_fn(|l| self.swings[l].is_some() || self.is_held(l))
    }

    /// The phase of every leg: swinging, or held up in single-leg mode, is [`phase::SWING`].
    pub(super) fn phases(&self) -> [u8; LEGS] {
        self.in_air()
            .map(|up| if up { phase::SWING } else { phase::STANCE })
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

    /// The velocity and yaw rate of `(v, w)` the gait can follow: its speed and yaw caps, the
    /// rotation limit while walking and turning, and the stance feet's speed under the servos'
    /// bound (what step 2 makes of a command before its acceleration limits).
    pub fn followable(&self, v: [f64; 2], w: f64) -> ([f64; 2], f64) {
        let (v, w, _) = command::cap(&self.cfg, self.reach_radius_m, self.foot_speed_m_s, v, w);
        (v, w)
    }

    /// The fraction of the limited command's motion the last period moved the body by: 1, or
    /// less when it was slowed or halted to keep a foot in its workspace (0).
    pub fn made_fraction(&self) -> f64 {
        self.made
    }

    /// The body's velocity the last period moved it at (after every limit), m/s, body frame.
    pub fn velocity_m_s(&self) -> [f64; 2] {
        self.velocity
    }

    /// The body's yaw rate the last period turned it at, rad/s.
    pub fn yaw_rate_rad_s(&self) -> f64 {
        self.yaw_rate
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

    /// How many legs may be in the air at `(v, w)`: the chosen gait's count, or Table 4.1's.
    fn legs_allowed_up(&self, v: [f64; 2], w: f64) -> u8 {
        self.gait
            .legs_in_air()
            .unwrap_or_else(|| quota(v[0].hypot(v[1]), w))
    }

    /// The default stance of every leg at the current height, body frame `(x, y)`.
    pub fn default_stance(&self) -> &[[f64; 2]; LEGS] {
        &self.defaults
    }

    /// The default stances at the current height, moved under the body's pose.
    fn update_defaults(&mut self) {
        // walking in BalanceWalk only: standing needs no room to step, and each fitted foot's
        // step home would tip the body it has just levelled. Per axis, the floor's tan beyond
        // the threshold's (signed).
        let slope = if self.mode == GaitMode::BalanceWalk {
            let from = self.cfg.slope_from_rad.tan();
            self.floor
                .map(|a| a.tan().signum() * (a.tan().abs() - from).max(0.0))
        } else {
            [0.0; 2]
        };
        let turn = self.cfg.slope_turn_gain * slope[1].abs();
        let depth_gain = self.cfg.slope_depth_gain;
        for leg in 0..LEGS {
            let frame = self.ws.frame(leg);
            let (mut r, mut b) = self.desc.stance_at(leg, self.height_m);
            if turn > 0.0 && frame.mount[0] != 0.0 {
                // On a pitched floor the level body's front and rear feet stand at depths
                // `x tan(pitch)` above and below it: 86 mm apart on 10 degrees, of the 90 a
                // stance foot may stand at (0.06-0.15 m), which left walking uphill no room to
                // step (60 % of 0.05 m/s). The corner feet turn towards the sides about their
                // mounts (their reach kept), closer together along x.
                let side = (frame.mount[0] * frame.mount[1]).signum();
                let (lo, hi) = self.ws.bearing_limits(leg);
                let m = self.cfg.end_margin_rad;
                b = (b + side * turn).clamp(lo + m, hi - m);
            }
            if slope != [0.0; 2] && depth_gain > 0.0 {
                // On a tilted floor the level body's feet stand at their own depths: across 10
                // degrees 37 mm above and below the body's height at the middle feet. The
                // uphill foot, shallow, has little of the workspace left for its swing's lift
                // (walking across at 0.041 m/s: LM ran out of room to lift, slowing the body);
                // the stance table's radius at its own depth is the middle of that room. Two
                // passes: the radius moves the foot along the slope (after the turn, which
                // moves it too).
                for _ in 0..2 {
                    let xy = frame.from_polar(r, b);
                    // (`floor_offset` of the plane, with the tangents beyond the threshold)
                    let offset = xy[1] * slope[0] - xy[0] * slope[1];
                    r = self
                        .desc
                        .stance_at(leg, self.height_m - depth_gain * offset)
                        .0;
                }
            }
            self.defaults[leg] = self.pose.apply(frame.from_polar(r, b));
        }
        self.cover_parked();
    }

    /// One control period: the seven stages of the module docs, in order.
    pub fn step(&mut self, cmd: &MotionCommand, imu: Option<&ImuSample>) -> FootTargets {
        self.stats.steps += 1;
        self.pose_motion = ([0.0; 2], 0.0);
        let mut flags = 0u8;

        // 1. mode, flags and the sticks; bad numbers are a stop; a failed leg is parked and the
        // other five walk on
        let mut req = self.read_command(cmd);
        self.apply_leg_faults(&mut req);
        if self.parked.is_some() {
            flags |= feet_flags::LEG_PARKED;
        }
        if self.too_many_faults() {
            flags |= feet_flags::LEGS_FAULTY;
        }
        if req.stop || req.sit {
            flags |= feet_flags::STOPPED;
        }
        // a pose taken up from the servos settles first; the command waits
        if let Some(goal) = self.settle {
            return self.settle_step(goal, flags);
        }

        // 2. what the legs can follow
        let (v, w, limited) = self.limited_motion(&req);
        if limited {
            flags |= feet_flags::COMMAND_LIMITED;
            self.stats.command_limited += 1;
        }

        // ... and the pose this period moves to
        let pose_next = self.pose.towards(&req.pose, &self.cfg, self.dt);

        // 3. height and floor targets for this period, and the attitude the legs leave room for
        let (h_target, floor_target, tilt) =
            self.height_and_floor_targets(&req, imu, pose_next.tilt());
        let pose_next = BodyPose {
            rpy_rad: [tilt[0], tilt[1], pose_next.rpy_rad[2]],
            ..pose_next
        };

        // 4. swings move on, those that reached their end land
        let air_before = self.in_air();
        self.advance_swings();
        self.quota = if self.parked.is_some() {
            // on five legs the stance plans for one swing at a time (slowing ahead of a foot's
            // boundary while one swings, [`Gait::anticipate`]): a second swing is taken where
            // the support lets it ([`Gait::second_swing_allowed`]), not waited for
            1
        } else {
            self.legs_allowed_up(v, w)
        };

        // 5. stance feet, slowed or halted so none leaves its workspace or outruns the servos
        let made = self.move_stance(v, w, pose_next, h_target, floor_target);
        self.made = made;
        if made < 1.0 {
            if made <= 0.0 {
                flags |= feet_flags::HALTED;
                self.stats.halted += 1;
            } else {
                flags |= feet_flags::SLOWED;
                self.stats.slowed += 1;
            }
        }

        // 6. lifts, after the stance motion: a leg starts its swing from where the stance left
        // it, a point the scale above has already kept inside; planned on the motion the
        // command asks for (before slowing), so a halted body still steps
        self.plan_lifts(v, w);

        // 6b. the leg held up in single-leg mode follows its offset, or goes down
        self.move_held(&req);
        // 6c. a parked leg goes to its park point, or rejoins
        self.move_parked();

        // 7. swings, and the last check
        let phase = self.phases();
        self.place_swings();
        // 7b. ... and each foot at the ground it feels
        self.published = self.follow_ground(air_before);
        if self.ground.reaching.iter().any(|r| *r) {
            flags |= feet_flags::REACHING;
        }

        FootTargets {
            phase,
            ..self.targets(flags)
        }
    }
}
