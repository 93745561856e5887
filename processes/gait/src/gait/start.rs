//! Taking up the legs where they are: a gait that starts (or resumes after a hold) while the
//! servos already hold a pose must move on from that pose, never jump to its own idea of it.
//!
//! [`Gait::take_up`] is given the feet the servos report (through the shared forward
//! kinematics). When every joint of that pose is within [`START_TOLERANCE_RAD`] (and within one
//! period's bound) of the gait's own targets, the pose *is* the gait's: the difference is what a
//! servo holding the robot's weight lags behind its goal (its compliance), and the gait keeps its
//! state (at a first start, its default stance; after a hold, its swings go on). Otherwise the
//! gait takes the pose up:
//! - the body height is the feet's mean depth, kept inside the gait's height range (a foot in
//!   the air shifts it by its height over six, a few millimetres, which the settling evens
//!   out); the gait then stays at that height, as the operator had it, rather than going back
//!   to the description's default height;
//! - the floor estimate starts level, the body at rest, no leg in the air;
//! - **settling**: every foot moves towards its own point on that plane, or the nearest point
//!   of the stance region there (with the swings' end margins) if that is outside: a foot that
//!   stands where no swing fits (close in, or far out at the edge of the reach) could never
//!   step home, so it is brought to where it can along the ground; straight in its leg's cylindrical coordinates (radius,
//!   bearing, depth: the workspace's own, so the way stays inside where both ends are), no joint
//!   turning more than [`Gait::joint_step_bound_rad`] per period; the command is read for its
//!   mode only;
//! - then the gait runs as always, and its stop behaviour (the legs back to the default stance
//!   one at a time, by swings within the servos' limits) brings the feet to its stance.

use hexapod_types::{FootTargets, GaitChoice, GaitMode, LEGS, RobotDescription, feet_flags};

use crate::swing::Swing;

use super::{BodyPose, Gait};

/// A pose whose every joint is within this angle of the gait's targets is the gait's own, rad
/// (4 degrees, 14 AX-12A ticks: a servo holding a leg's share of the robot lags by up to about
/// 10 ticks at the compliance slope of 32).
pub const START_TOLERANCE_RAD: f64 = 4.0 * std::f64::consts::PI / 180.0;

/// What a control period changes in a [`Gait`] (a plain copy, a few hundred bytes): a core that
/// keeps the last ones can go back to the one whose targets the servos turn out to hold.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaitState {
    mode: GaitMode,
    gait: GaitChoice,
    pose: BodyPose,
    held: Option<usize>,
    parked: Option<usize>,
    healthy_periods: u32,
    rejoining: bool,
    shift_gap_m: f64,
    homing: bool,
    covered: Option<usize>,
    cover_steps: u8,
    height_m: f64,
    floor: [f64; 2],
    floor_seen: [f64; 2],
    velocity: [f64; 2],
    yaw_rate: f64,
    feet: [[f64; 3]; LEGS],
    ground: super::ground::GroundState,
    published: [[f64; 3]; LEGS],
    swings: [Option<Swing>; LEGS],
    settle: Option<[[f64; 3]; LEGS]>,
    defaults: [[f64; 2]; LEGS],
    quota: u8,
}

impl GaitState {
    /// The feet of the targets this state published.
    pub fn feet(&self) -> &[[f64; 3]; LEGS] {
        &self.published
    }
}

impl Gait {
    /// The robot description the gait was built for.
    pub fn description(&self) -> &RobotDescription {
        &self.desc
    }

    /// Whether the feet are still being settled onto the plane after [`Gait::take_up`].
    pub fn settling(&self) -> bool {
        self.settle.is_some()
    }

    /// Whether `feet` is where the gait has its feet, as far as servos can tell: every joint
    /// within [`START_TOLERANCE_RAD`] and one period's bound of the gait's targets.
    pub fn is_at(&self, feet: &[[f64; 3]; LEGS]) -> bool {
        self.is_near(feet, START_TOLERANCE_RAD.min(self.joint_step_rad))
    }

    /// Whether every joint of `feet` is within `tol_rad` of the gait's targets (false for a
    /// pose the legs cannot take).
    pub fn is_near(&self, feet: &[[f64; 3]; LEGS], tol_rad: f64) -> bool {
        self.is_near_of(feet, tol_rad, &[true; LEGS])
    }

    /// [`Gait::is_near`] over the legs of `legs` only.
    pub fn is_near_of(&self, feet: &[[f64; 3]; LEGS], tol_rad: f64, legs: &[bool; LEGS]) -> bool {
        self.joint_distance_of(&self.published, feet, legs)
            .is_some_and(|d| d <= tol_rad)
    }

    /// The largest joint angle between two poses (the gait's planar leg model), rad; `None` when
    /// a foot of either is out of reach.
    pub fn joint_distance(&self, a: &[[f64; 3]; LEGS], b: &[[f64; 3]; LEGS]) -> Option<f64> {
        self.joint_distance_of(a, b, &[true; LEGS])
    }

    /// [`Gait::joint_distance`] over the legs of `legs` only.
    pub fn joint_distance_of(
        &self,
        a: &[[f64; 3]; LEGS],
        b: &[[f64; 3]; LEGS],
        legs: &[bool; LEGS],
    ) -> Option<f64> {
        let mut worst: f64 = 0.0;
        for leg in (0..LEGS).filter(|l| legs[*l]) {
            let (x, y) = (self.angles(leg, a[leg])?, self.angles(leg, b[leg])?);
            for j in 0..3 {
                worst = worst.max((x[j] - y[j]).abs());
            }
        }
        Some(worst)
    }

    /// The gait's motion state (everything a period changes, not its counters), to go back to
    /// with [`Gait::restore`].
    pub fn state(&self) -> GaitState {
        GaitState {
            mode: self.mode,
            gait: self.gait,
            pose: self.pose,
            held: self.held,
            parked: self.parked,
            healthy_periods: self.healthy_periods,
            rejoining: self.rejoining,
            shift_gap_m: self.shift_gap_m,
            homing: self.homing,
            covered: self.covered,
            cover_steps: self.cover_steps,
            height_m: self.height_m,
            floor: self.floor,
            floor_seen: self.floor_seen,
            velocity: self.velocity,
            yaw_rate: self.yaw_rate,
            feet: self.feet,
            ground: self.ground,
            published: self.published,
            swings: self.swings,
            settle: self.settle,
            defaults: self.defaults,
            quota: self.quota,
        }
    }

    /// Goes back to a state [`Gait::state`] gave (of this gait: the description and
    /// configuration are not in it); the counters go on.
    pub fn restore(&mut self, state: &GaitState) {
        self.mode = state.mode;
        self.gait = state.gait;
        self.pose = state.pose;
        self.held = state.held;
        self.parked = state.parked;
        self.healthy_periods = state.healthy_periods;
        self.rejoining = state.rejoining;
        self.shift_gap_m = state.shift_gap_m;
        self.homing = state.homing;
        self.covered = state.covered;
        self.cover_steps = state.cover_steps;
        self.pose_motion = ([0.0; 2], 0.0);
        self.height_m = state.height_m;
        self.floor = state.floor;
        self.floor_seen = state.floor_seen;
        self.velocity = state.velocity;
        self.yaw_rate = state.yaw_rate;
        self.feet = state.feet;
        // the loads felt are the servos' latest, not the state's
        self.ground = super::ground::GroundState {
            force_n: self.ground.force_n,
            ..state.ground
        };
        self.published = state.published;
        self.swings = state.swings;
        self.settle = state.settle;
        self.defaults = state.defaults;
        self.quota = state.quota;
        self.stats.rewound += 1;
    }

    /// Takes up the pose `feet` (body frame, from the servos) as the module docs say. Returns
    /// whether it did (false: the pose is the gait's own, or not finite, and nothing changed).
    pub fn take_up(&mut self, feet: &[[f64; 3]; LEGS]) -> bool {
        if !feet.iter().flatten().all(|v| v.is_finite()) || self.is_at(feet) {
            return false;
        }
        // A failed leg's foot is not on the ground: parked in the air, or hanging from a limp
        // servo (a gait restarted while a leg was out). The body stands on the others, so the
        // height is theirs and that foot stays where it is until it is parked again (the first
        // period, from rest: [`super::fault`]); settling it onto the plane would put it down.
        // Only one: with two or more failed, nothing is parked and the body stands on all six,
        // so every foot settles onto the plane within the joint bound, as before.
        let faulty = self.faulty;
        let one_out = faulty.iter().filter(|f| **f).count() == 1;
        let out = move |leg: usize| one_out && faulty[leg];
        let standing = (0..LEGS).filter(|l| !out(*l));
        let mean_depth =
            -standing.clone().map(|l| feet[l][2]).sum::<f64>() / standing.count() as f64;
        let h = mean_depth.clamp(self.height_range.0, self.height_range.1);
        self.height_m = h;
        self.floor = [0.0; 2];
        self.floor_seen = [0.0; 2];
        self.velocity = [0.0; 2];
        self.yaw_rate = 0.0;
        // what pose the servos hold the body in is not known: it starts neutral, and the
        // command's pose is made from there
        self.pose = BodyPose::NEUTRAL;
        self.pose_motion = ([0.0; 2], 0.0);
        self.held = None;
        // a faulty leg is parked again from rest, once the pose has settled
        self.parked = None;
        self.rejoining = false;
        self.healthy_periods = 0;
        self.clear_five_legged_homing();
        self.swings = [None; LEGS];
        self.quota = 1;
        self.feet = *feet;
        self.published = *feet;
        // the servos' pose is where the feet stand: the offsets are in it
        self.ground = super::ground::GroundState {
            force_n: self.ground.force_n,
            ..super::ground::GroundState::FLAT
        };
        self.update_defaults();
        self.settle = Some(std::array::from_fn(|leg| {
            if out(leg) {
                return feet[leg];
            }
            let on_plane = [feet[leg][0], feet[leg][1], -h];
            if self.ws.stance_contains(leg, on_plane) {
                return on_plane;
            }
            let frame = self.ws.frame(leg);
            let (r, b) = frame.polar([on_plane[0], on_plane[1]]);
            let (r, b) = self
                .ws
                .stance_box(leg, h)
                .shrunk(self.cfg.end_margin_m, self.cfg.end_margin_rad)
                .clamp(r, b);
            let xy = frame.from_polar(r, b);
            [xy[0], xy[1], -h]
        }));
        self.stats.taken_up += 1;
        true
    }

    /// Pauses: the targets are the last ones again, flagged `flags`, with no body motion in
    /// them, but the gait keeps its motion for the next period (a pause of a period or two, for
    /// an ik late or restarting, costs no acceleration from rest).
    pub fn pause(&self, flags: u8) -> FootTargets {
        FootTargets {
            body_velocity_m_s: [0.0; 2],
            body_yaw_rate_rad_s: 0.0,
            ..self.targets(flags)
        }
    }

    /// Holds: the body's motion is dropped (a resumed gait accelerates from rest) and the targets
    /// are the last ones again, flagged `flags`.
    pub fn hold(&mut self, flags: u8) -> FootTargets {
        self.velocity = [0.0; 2];
        self.yaw_rate = 0.0;
        self.pose_motion = ([0.0; 2], 0.0);
        self.targets(flags)
    }

    /// The targets of the gait's state now. Every one says the legs' faults (also a hold's, a
    /// pause's and a settling's: a parked leg that read 0 there was told as a rejoin).
    pub(super) fn targets(&self, mut flags: u8) -> FootTargets {
        if self.parked.is_some() {
            flags |= feet_flags::LEG_PARKED;
        }
        if self.too_many_faults() {
            flags |= feet_flags::LEGS_FAULTY;
        }
        FootTargets {
            feet_m: self.published,
            body_velocity_m_s: self.velocity,
            body_yaw_rate_rad_s: self.yaw_rate,
            body_height_m: self.height_m,
            floor_roll_pitch_rad: self.floor,
            body_offset_m: self.pose.offset_m,
            body_rpy_rad: self.pose.rpy_rad,
            gait: self.gait as u8,
            single_leg: self.held.map_or(0, |l| l as u8 + 1),
            parked_leg: self.parked.map_or(0, |l| l as u8 + 1),
            phase: self.phases(),
            legs_allowed_in_air: self.quota,
            mode: self.mode as u8,
            flags,
            ..FootTargets::default()
        }
    }

    /// One period of settling: every foot a step towards its goal, no joint turning more than
    /// the per-period bound. Ends the settling when all feet are there.
    pub(super) fn settle_step(&mut self, goal: [[f64; 3]; LEGS], flags: u8) -> FootTargets {
        self.stats.settle_periods += 1;
        let mut done = true;
        for (leg, q) in goal.iter().enumerate() {
            let p = self.feet[leg];
            let frame = *self.ws.frame(leg);
            let (r0, b0) = frame.polar([p[0], p[1]]);
            let (r1, b1) = frame.polar([q[0], q[1]]);
            let at = |s: f64| -> [f64; 3] {
                if s >= 1.0 {
                    return *q;
                }
                let xy = frame.from_polar(r0 + s * (r1 - r0), b0 + s * (b1 - b0));
                let x = [xy[0], xy[1], p[2] + s * (q[2] - p[2])];
                // a foot that was inside is kept inside (a hair within the edges)
                if self.ws.contains(leg, p) && !self.ws.contains(leg, x) {
                    self.ws.clamp(leg, x)
                } else {
                    x
                }
            };
            let fits = |s: f64| match (self.angles(leg, p), self.angles(leg, at(s))) {
                (Some(a), Some(b)) => (0..3).all(|j| (a[j] - b[j]).abs() <= self.joint_step_rad),
                // outside the planar model's reach: the nominal foot speed instead
                _ => s * dist(p, *q) <= self.foot_speed_m_s * self.dt,
            };
            if fits(1.0) {
                self.feet[leg] = *q;
                continue;
            }
            done = false;
            let lo = super::largest_passing(1.0, 20, fits);
            self.feet[leg] = at(lo);
        }
        if done {
            self.settle = None;
        }
        self.published = self.feet;
        self.targets(flags)
    }
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}
