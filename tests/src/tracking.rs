//! How well the body follows a constant command, measured from the simulated ground truth: the
//! closed-loop grid of issue 15 (speeds in eight directions, turns both ways, walk plus turn).
//!
//! [`run_case`] stands the robot for a moment, then holds one command for
//! [`CASE_COMMAND_S`] and measures over the steady part ([`STEADY_FROM_S`] after the command
//! started, to its end) what the body did in the world: its mean velocity in its own frame (the
//! world displacement of every tick turned into the body's frame of that tick, so a curve is
//! measured along itself), its turn, and for straight commands its heading drift; each as the
//! least-squares slope over the steady part (the body sways and its heading wobbles by about
//! a degree within each stride, which two end points alone would take for drift). [`grid`] is
//! the set of commands; [`Tracking`] the figures of one, with the bounds in
//! [`Tracking::within_bounds`].

use hexapod_types::{MotionCommand, RobotDescription};

use crate::{ClosedLoop, HarnessConfig, HarnessError};

/// How long the robot stands before the command, seconds.
pub const CASE_LEAD_S: f64 = 1.0;
/// How long one command is held, seconds (the 10 s).
pub const CASE_COMMAND_S: f64 = 10.0;
/// Where the steady part starts, seconds after the command started: the acceleration ramp, the
/// first strides and the correction's settling are over by then.
pub const STEADY_FROM_S: f64 = 3.0;
/// Speed bound: within this fraction of the command.
pub const SPEED_TOLERANCE: f64 = 0.03;
/// Yaw-rate bound: within this fraction of the command.
pub const YAW_RATE_TOLERANCE: f64 = 0.03;
/// Heading drift bound on straight commands, degrees per 10 s.
pub const DRIFT_LIMIT_DEG_PER_10S: f64 = 1.0;

/// One command of the grid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Case {
    /// Body velocity, m/s (body frame).
    pub velocity_m_s: [f64; 2],
    /// Yaw rate, rad/s.
    pub yaw_rate_rad_s: f64,
}

impl Case {
    /// A walk at `speed_m_s` towards `heading_deg` (0 ahead, 90 to the left), turning at `yaw`.
    pub fn walk(speed_m_s: f64, heading_deg: f64, yaw_rad_s: f64) -> Self {
        let (s, c) = heading_deg.to_radians().sin_cos();
        Self {
            velocity_m_s: [speed_m_s * c, speed_m_s * s],
            yaw_rate_rad_s: yaw_rad_s,
        }
    }

    /// The commanded speed, m/s.
    pub fn speed_m_s(&self) -> f64 {
        self.velocity_m_s[0].hypot(self.velocity_m_s[1])
    }

    /// The commanded direction in the body frame, degrees (0 ahead, 90 to the left).
    pub fn heading_deg(&self) -> f64 {
        self.velocity_m_s[1]
            .atan2(self.velocity_m_s[0])
            .to_degrees()
    }

    /// The command the remote would send.
    pub fn command(&self) -> MotionCommand {
        MotionCommand {
            velocity_m_s: self.velocity_m_s,
            yaw_rate_rad_s: self.yaw_rate_rad_s,
            ..MotionCommand::default()
        }
    }

    /// A short label: `0.08 m/s @ 45 deg, -0.20 rad/s`.
    pub fn label(&self) -> String {
        format!(
            "{:.2} m/s @ {:4.0} deg, {:+.2} rad/s",
            self.speed_m_s(),
            self.heading_deg(),
            self.yaw_rate_rad_s
        )
    }
}

/// The grid: speeds 0.02 to 0.12 m/s in 8 directions, yaw rates 0.1 to 0.8 rad/s both
/// ways, and walks with a turn.
pub fn grid() -> Vec<Case> {
    let mut cases = Vec::new();
    for speed in [0.02, 0.05, 0.08, 0.12] {
        for k in 0..8 {
            cases.push(Case::walk(speed, f64::from(k) * 45.0, 0.0));
        }
    }
    for yaw in [0.1, 0.2, 0.4, 0.8] {
        for sign in [1.0, -1.0] {
            cases.push(Case::walk(0.0, 0.0, sign * yaw));
        }
    }
    for (speed, heading, yaw) in [
        (0.05, 0.0, 0.3),
        (0.05, 0.0, -0.3),
        (0.08, 45.0, 0.2),
        (0.08, -135.0, -0.2),
        (0.03, 90.0, 0.4),
        (0.10, 0.0, 0.2),
    ] {
        cases.push(Case::walk(speed, heading, yaw));
    }
    cases
}

/// What the body did over the steady part of one case (ground truth).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tracking {
    /// The command.
    pub case: Case,
    /// The body's mean velocity in its own frame, m/s.
    pub velocity_m_s: [f64; 2],
    /// Its mean yaw rate, rad/s.
    pub yaw_rate_rad_s: f64,
    /// The gait's estimate of that velocity (its published odometry), m/s.
    pub estimated_velocity_m_s: [f64; 2],
    /// The gait's estimate of that yaw rate, rad/s.
    pub estimated_yaw_rate_rad_s: f64,
    /// The yaw rate of the legs' heading alone (before the fusion with the IMU), rad/s.
    pub leg_yaw_rate_rad_s: f64,
    /// The body's heading change over the steady part, scaled to 10 s, degrees.
    pub drift_deg_per_10s: f64,
    /// Whether the body fell.
    pub fell: bool,
    /// Largest leg status the IK reported (0: every target solved exactly).
    pub worst_leg_status: u8,
    /// The speed the gait moved its stance feet at (its own plan, after every limit of the
    /// planner), m/s: what the body would do on servos without lag or compliance.
    pub planned_speed_m_s: f64,
    /// The yaw rate the gait turned its stance feet at, rad/s.
    pub planned_yaw_rate_rad_s: f64,
    /// Ticks of the steady part the planner limited the command, slowed or halted the body.
    pub limited_ticks: [usize; 3],
}

impl Tracking {
    /// Achieved speed over commanded speed (1 for a turn on the spot: nothing commanded).
    pub fn speed_ratio(&self) -> f64 {
        let want = self.case.speed_m_s();
        if want > 0.0 {
            self.velocity_m_s[0].hypot(self.velocity_m_s[1]) / want
        } else {
            1.0
        }
    }

    /// The gait's estimate of the speed over the commanded speed (1 for a turn on the spot).
    pub fn estimated_speed_ratio(&self) -> f64 {
        let want = self.case.speed_m_s();
        if want > 0.0 {
            self.estimated_velocity_m_s[0].hypot(self.estimated_velocity_m_s[1]) / want
        } else {
            1.0
        }
    }

    /// How far the gait's estimate of the speed is from the truth, as a fraction of the truth
    /// (0 for a turn on the spot).
    pub fn estimate_error(&self) -> f64 {
        let truth = self.velocity_m_s[0].hypot(self.velocity_m_s[1]);
        if self.case.speed_m_s() == 0.0 || truth == 0.0 {
            return 0.0;
        }
        let e = self.estimated_velocity_m_s;
        (e[0] - self.velocity_m_s[0]).hypot(e[1] - self.velocity_m_s[1]) / truth
    }

    /// The angle between the achieved and the commanded direction, degrees (0 without one).
    pub fn direction_error_deg(&self) -> f64 {
        if self.case.speed_m_s() == 0.0 {
            return 0.0;
        }
        let got = self.velocity_m_s[1].atan2(self.velocity_m_s[0]);
        let want = self.case.velocity_m_s[1].atan2(self.case.velocity_m_s[0]);
        wrap(got - want).to_degrees()
    }

    /// Achieved yaw rate over commanded (1 on straight commands).
    pub fn yaw_ratio(&self) -> f64 {
        if self.case.yaw_rate_rad_s != 0.0 {
            self.yaw_rate_rad_s / self.case.yaw_rate_rad_s
        } else {
            1.0
        }
    }

    /// The speed the body drifted at while turning on the spot, m/s (0 otherwise).
    pub fn spot_drift_m_s(&self) -> f64 {
        if self.case.speed_m_s() == 0.0 {
            self.velocity_m_s[0].hypot(self.velocity_m_s[1])
        } else {
            0.0
        }
    }

    /// The bounds: the speed within 3 %, the yaw rate within 3 %, on straight commands a
    /// heading drift under 1 degree per 10 s; no fall, every target solved. `None` when all
    /// hold, else what failed.
    pub fn within_bounds(&self) -> Option<String> {
        let mut bad = Vec::new();
        if self.fell {
            bad.push("fell".to_string());
        }
        if self.worst_leg_status != 0 {
            bad.push(format!("leg status {}", self.worst_leg_status));
        }
        if self.case.speed_m_s() > 0.0 && (self.speed_ratio() - 1.0).abs() > SPEED_TOLERANCE {
            bad.push(format!("speed {:.1} %", 100.0 * self.speed_ratio()));
        }
        if self.case.yaw_rate_rad_s != 0.0 && (self.yaw_ratio() - 1.0).abs() > YAW_RATE_TOLERANCE {
            bad.push(format!("yaw rate {:.1} %", 100.0 * self.yaw_ratio()));
        }
        if self.case.yaw_rate_rad_s == 0.0
            && self.drift_deg_per_10s.abs() >= DRIFT_LIMIT_DEG_PER_10S
        {
            bad.push(format!("drift {:+.2} deg/10 s", self.drift_deg_per_10s));
        }
        (!bad.is_empty()).then(|| bad.join(", "))
    }

    /// One row of the grid's table.
    pub fn row(&self) -> String {
        let plan_v = if self.case.speed_m_s() > 0.0 {
            100.0 * self.planned_speed_m_s / self.case.speed_m_s()
        } else {
            100.0
        };
        let plan_w = if self.case.yaw_rate_rad_s != 0.0 {
            100.0 * self.planned_yaw_rate_rad_s / self.case.yaw_rate_rad_s.abs()
        } else {
            100.0
        };
        format!(
            "{:<32} plan {plan_v:5.1} % {plan_w:5.1} % {:?} est {:6.1} % (err {:4.1} %) speed {:6.1} %  dir {:+5.1} deg  yaw {:6.1} %  drift {:+5.2} deg/10s (legs {:+5.2}){}",
            self.case.label(),
            self.limited_ticks,
            100.0 * self.estimated_speed_ratio(),
            100.0 * self.estimate_error(),
            100.0 * self.speed_ratio(),
            self.direction_error_deg(),
            100.0 * self.yaw_ratio(),
            self.drift_deg_per_10s,
            (self.leg_yaw_rate_rad_s - self.yaw_rate_rad_s).to_degrees() * 10.0,
            self.within_bounds()
                .map_or(String::new(), |w| format!("  [{w}]"))
        )
    }
}

/// The least-squares slope of `f` of the samples over their time.
fn slope(samples: &[(f64, [f64; 2], f64)], f: impl Fn(&(f64, [f64; 2], f64)) -> f64) -> f64 {
    let n = samples.len() as f64;
    if n < 2.0 {
        return 0.0;
    }
    let (mt, my) = samples
        .iter()
        .fold((0.0, 0.0), |(a, b), s| (a + s.0 / n, b + f(s) / n));
    let (mut sty, mut stt) = (0.0, 0.0);
    for s in samples {
        sty += (s.0 - mt) * (f(s) - my);
        stt += (s.0 - mt) * (s.0 - mt);
    }
    if stt > 0.0 { sty / stt } else { 0.0 }
}

fn wrap(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI
}

/// Runs one case through a fresh closed loop (stand [`CASE_LEAD_S`], the command for
/// [`CASE_COMMAND_S`]) and measures its steady part from the ground truth.
pub fn run_case(
    desc: &RobotDescription,
    config: &HarnessConfig,
    case: Case,
) -> Result<Tracking, HarnessError> {
    let mut lp = ClosedLoop::new(desc, config)?;
    let period = lp.period_s();
    let stand = MotionCommand::default();
    let lead = (CASE_LEAD_S / period).round() as usize;
    let steady_from = lead + (STEADY_FROM_S / period).round() as usize;
    let end = lead + (CASE_COMMAND_S / period).round() as usize;
    let cmd = case.command();
    let (mut fell, mut worst) = (false, 0u8);
    let mut prev: Option<hexapod_types::BodyTruth> = None;
    // the body-frame path and the unwrapped heading over the steady part, tick by tick
    let (mut path, mut heading) = ([0.0f64; 2], 0.0f64);
    let mut samples: Vec<(f64, [f64; 2], f64)> = Vec::new();
    // the same of the gait's own estimate (its odometry frame)
    let (mut est_path, mut est_heading, mut leg_heading) = ([0.0f64; 2], 0.0f64, 0.0f64);
    let mut leg_samples: Vec<(f64, [f64; 2], f64)> = Vec::new();
    let mut est_samples: Vec<(f64, [f64; 2], f64)> = Vec::new();
    let mut prev_odo: Option<hexapod_types::Odometry> = None;
    let mut limited = [0usize; 3];
    let mut stats_from = *lp.gait().stats();
    for k in 0..end {
        let c = if k < lead { stand } else { cmd };
        if k == steady_from {
            stats_from = *lp.gait().stats();
        }
        let (feet, joints, truth) = lp.step(&c);
        if k >= steady_from {
            use hexapod_types::feet_flags as f;
            for (i, bit) in [f::COMMAND_LIMITED, f::SLOWED, f::HALTED]
                .iter()
                .enumerate()
            {
                limited[i] += usize::from(feet.flags & bit != 0);
            }
        }
        fell |= truth.fallen != 0;
        if k >= lead {
            worst = worst.max(joints.leg_status.iter().copied().max().unwrap_or(0));
        }
        if k >= steady_from
            && let Some(p) = prev
        {
            let d = [
                truth.position_m[0] - p.position_m[0],
                truth.position_m[1] - p.position_m[1],
            ];
            // the displacement in the body's frame of the middle of the step
            let dyaw = wrap(truth.rpy_rad[2] - p.rpy_rad[2]);
            let yaw = p.rpy_rad[2] + 0.5 * dyaw;
            let (s, c) = yaw.sin_cos();
            path[0] += c * d[0] + s * d[1];
            path[1] += -s * d[0] + c * d[1];
            heading += dyaw;
            samples.push((k as f64 * period, path, heading));
        }
        let odo = lp.odometry().copied();
        if k >= steady_from
            && let (Some(o), Some(p)) = (odo, prev_odo)
        {
            let d = [
                o.position_m[0] - p.position_m[0],
                o.position_m[1] - p.position_m[1],
            ];
            let (s, c) = p.yaw_rad.sin_cos();
            est_path[0] += c * d[0] + s * d[1];
            est_path[1] += -s * d[0] + c * d[1];
            est_heading += wrap(o.yaw_rad - p.yaw_rad);
            leg_heading += wrap(o.leg_yaw_rad - p.leg_yaw_rad);
            est_samples.push((k as f64 * period, est_path, est_heading));
            leg_samples.push((k as f64 * period, est_path, leg_heading));
        }
        prev_odo = odo;
        prev = Some(truth);
    }
    // least-squares slopes: the body sways and its heading wobbles within each stride (by
    // about a degree at a tripod's change), which the end points alone would take for drift
    let velocity = [slope(&samples, |s| s.1[0]), slope(&samples, |s| s.1[1])];
    let yaw_rate = slope(&samples, |s| s.2);
    let est_velocity = [
        slope(&est_samples, |s| s.1[0]),
        slope(&est_samples, |s| s.1[1]),
    ];
    let stats = lp.gait().stats();
    let planned_t = (end - steady_from) as f64 * period;
    Ok(Tracking {
        planned_speed_m_s: (stats.moved_path_m - stats_from.moved_path_m) / planned_t,
        planned_yaw_rate_rad_s: (stats.moved_turn_rad - stats_from.moved_turn_rad) / planned_t,
        limited_ticks: limited,
        case,
        velocity_m_s: velocity,
        estimated_velocity_m_s: est_velocity,
        estimated_yaw_rate_rad_s: slope(&est_samples, |s| s.2),
        leg_yaw_rate_rad_s: slope(&leg_samples, |s| s.2),
        yaw_rate_rad_s: yaw_rate,
        drift_deg_per_10s: yaw_rate.to_degrees() * 10.0,
        fell,
        worst_leg_status: worst,
    })
}
