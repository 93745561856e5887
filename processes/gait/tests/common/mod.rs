//! Independent checks of the gait's output, shared by the randomized tests and the mode
//! comparison example: written from the robot description and the IK, not from the gait's code.

// Test helpers: a panic is the failure report; indices are leg numbers.
#![allow(dead_code, clippy::expect_used, clippy::needless_range_loop)]

use hexapod_gait::motion::stance_update;
use hexapod_gait::{Gait, GaitConfig};
use hexapod_ik::{Ik, IkOptions};
use hexapod_types::{
    FootTargets, GaitMode, ImuSample, LEGS, MotionCommand, RobotDescription, leg_status, phase,
};

/// Same-side neighbours (front, rear).
pub const NEIGHBOURS: [(usize, usize); 4] = [(0, 1), (1, 2), (3, 4), (4, 5)];

/// What went wrong, counted over a run.
#[derive(Debug, Default, Clone)]
pub struct Violations {
    pub outside_workspace: u64,
    pub neighbours_too_close: u64,
    pub forbidden_lift: u64,
    pub ik_not_ok: u64,
    pub too_fast: u64,
    pub stance_slipped: u64,
    pub non_finite: u64,
    pub first: Vec<String>,
}

impl Violations {
    pub fn total(&self) -> u64 {
        self.outside_workspace
            + self.neighbours_too_close
            + self.forbidden_lift
            + self.ik_not_ok
            + self.too_fast
            + self.stance_slipped
            + self.non_finite
    }

    fn note(&mut self, s: String) {
        if self.first.len() < 5 {
            self.first.push(s);
        }
    }
}

/// Figures of a run.
#[derive(Debug, Default, Clone)]
pub struct RunFigures {
    pub steps: u64,
    pub halted: u64,
    pub slowed: u64,
    pub lifts: u64,
    pub commanded_speed_sum: f64,
    pub achieved_speed_sum: f64,
    pub commanded_yaw_sum: f64,
    pub achieved_yaw_sum: f64,
    pub wanted_path_m: f64,
    pub moved_path_m: f64,
    pub wanted_turn_rad: f64,
    pub moved_turn_rad: f64,
}

/// Checks consecutive outputs of one gait.
pub struct Checker {
    pub desc: RobotDescription,
    ik: Ik,
    dt: f64,
    prev: Option<(FootTargets, [[f64; 3]; LEGS])>,
    pub v: Violations,
}

impl Checker {
    pub fn new(desc: &RobotDescription, rate_hz: f64) -> Self {
        Self {
            desc: desc.clone(),
            ik: Ik::new(
                desc,
                IkOptions {
                    smoothing: false,
                    period_s: 1.0 / rate_hz,
                    preload: None,
                },
            ),
            dt: 1.0 / rate_hz,
            prev: None,
            v: Violations::default(),
        }
    }

    pub fn check(&mut self, out: &FootTargets) {
        let d = &self.desc;
        let sat = d.servo.model.saturation_deg_s.to_radians();
        let mut angles = [[0.0; 3]; LEGS];
        if !out.feet_m.iter().flatten().all(|v| v.is_finite()) {
            self.v.non_finite += 1;
            return;
        }
        for leg in 0..LEGS {
            let p = out.feet_m[leg];
            let (m, yaw) = d.mount(leg);
            let (dx, dy) = (p[0] - m[0], p[1] - m[1]);
            let r = dx.hypot(dy);
            let mut bearing = dy.atan2(dx) - yaw;
            while bearing > std::f64::consts::PI {
                bearing -= 2.0 * std::f64::consts::PI;
            }
            while bearing < -std::f64::consts::PI {
                bearing += 2.0 * std::f64::consts::PI;
            }
            let depth = -p[2];
            let rows = &d.workspace.rows;
            let (d_lo, d_hi) = (rows[0][0], rows[rows.len() - 1][0]);
            let (inner, outer) = d.workspace_at(depth);
            let (b_lo, b_hi) = d.bearing_limits_rad();
            let eps = 1e-9;
            if !(depth >= d_lo - eps
                && depth <= d_hi + eps
                && r >= inner - eps
                && r <= outer + eps
                && bearing >= b_lo - eps
                && bearing <= b_hi + eps)
            {
                self.v.outside_workspace += 1;
                self.v.note(format!(
                    "leg {leg} outside: r {r:.4} ({inner:.4}..{outer:.4}) bearing {:.1} deg depth {depth:.4}",
                    bearing.to_degrees()
                ));
            }
            let sol = self.ik.solve_leg(leg, p);
            if sol.status != leg_status::OK {
                self.v.ik_not_ok += 1;
                self.v
                    .note(format!("leg {leg} IK status {} at {p:?}", sol.status));
            }
            angles[leg] = sol.angles_rad;
        }
        for &(f, r) in &NEIGHBOURS {
            if out.feet_m[f][0] - out.feet_m[r][0] < d.workspace.neighbour_margin_m - 1e-9 {
                self.v.neighbours_too_close += 1;
                self.v.note(format!(
                    "legs {f} and {r} {:.4} m apart along x",
                    out.feet_m[f][0] - out.feet_m[r][0]
                ));
            }
        }
        let air: Vec<bool> = out.phase.iter().map(|p| *p == phase::SWING).collect();
        let n = air.iter().filter(|a| **a).count();
        let bad_pair = NEIGHBOURS.iter().any(|&(a, b)| air[a] && air[b]);
        if n > 3 || bad_pair || (air[0] && air[3]) || (air[2] && air[5]) {
            self.v.forbidden_lift += 1;
            self.v.note(format!("forbidden lift {:?}", out.phase));
        }
        if let Some((prev, prev_angles)) = &self.prev {
            for leg in 0..LEGS {
                for j in 0..3 {
                    let da = (angles[leg][j] - prev_angles[leg][j]).abs();
                    if da > sat * self.dt + 1e-9 {
                        self.v.too_fast += 1;
                        self.v.note(format!(
                            "leg {leg} joint {j} moved {:.2} deg in one period (max {:.2})",
                            da.to_degrees(),
                            (sat * self.dt).to_degrees()
                        ));
                    }
                }
                // A foot on the ground in both periods moves exactly with the body (eq. 3.1).
                if prev.phase[leg] == phase::STANCE && out.phase[leg] == phase::STANCE {
                    let p0 = prev.feet_m[leg];
                    let e = stance_update(
                        [p0[0], p0[1]],
                        out.body_velocity_m_s,
                        out.body_yaw_rate_rad_s,
                        self.dt,
                    );
                    let p1 = out.feet_m[leg];
                    if (e[0] - p1[0]).hypot(e[1] - p1[1]) > 1e-9 {
                        self.v.stance_slipped += 1;
                        self.v.note(format!("leg {leg} slipped: {e:?} vs {p1:?}"));
                    }
                }
            }
        }
        self.prev = Some((*out, angles));
    }
}

/// One segment of a stick sequence: a command held for some periods.
#[derive(Debug, Clone, Copy)]
pub struct Segment {
    pub velocity: [f64; 2],
    pub yaw_rate: f64,
    pub height_rate: f64,
    pub periods: u32,
    /// Flip the command's sign every period (full reversals every sample).
    pub reverse_every_sample: bool,
    pub stop: bool,
}

/// An ideal plant for the balancing modes: the body's roll and pitch are the floor's minus the
/// gait's floor estimate.
pub fn imu_for(floor: [f64; 2], out: &FootTargets) -> ImuSample {
    ImuSample {
        rpy_rad: [
            floor[0] - out.floor_roll_pitch_rad[0],
            floor[1] - out.floor_roll_pitch_rad[1],
            0.0,
        ],
        ..ImuSample::default()
    }
}

/// Runs `segments` through a fresh gait in `mode`, checking every output.
pub fn run(
    mode: GaitMode,
    cfg: GaitConfig,
    segments: &[Segment],
    floor: [f64; 2],
) -> (Violations, RunFigures, Gait) {
    let desc = RobotDescription::phantomx();
    let rate = cfg.rate_hz;
    let mut gait = Gait::new(&desc, cfg).expect("gait");
    let mut checker = Checker::new(&desc, rate);
    let mut fig = RunFigures::default();
    let mut last: Option<FootTargets> = None;
    let mut first = true;
    for seg in segments {
        for k in 0..seg.periods {
            let sign = if seg.reverse_every_sample && k % 2 == 1 {
                -1.0
            } else {
                1.0
            };
            let cmd = MotionCommand {
                velocity_m_s: [seg.velocity[0] * sign, seg.velocity[1] * sign],
                yaw_rate_rad_s: seg.yaw_rate * sign,
                height_rate_m_s: seg.height_rate,
                mode: if first { mode as u8 } else { 0 },
                flags: if seg.stop {
                    hexapod_types::motion_flags::STOP
                } else {
                    0
                },
                ..MotionCommand::default()
            };
            first = false;
            let imu = last.as_ref().map(|o| imu_for(floor, o));
            let out = gait.step(&cmd, imu.as_ref());
            checker.check(&out);
            fig.steps += 1;
            if out.flags & hexapod_types::feet_flags::HALTED != 0 {
                fig.halted += 1;
            }
            if out.flags & hexapod_types::feet_flags::SLOWED != 0 {
                fig.slowed += 1;
            }
            let cmd_speed = if seg.stop {
                0.0
            } else {
                seg.velocity[0].hypot(seg.velocity[1])
            };
            fig.commanded_speed_sum += cmd_speed;
            fig.achieved_speed_sum += out.body_velocity_m_s[0].hypot(out.body_velocity_m_s[1]);
            fig.commanded_yaw_sum += if seg.stop { 0.0 } else { seg.yaw_rate.abs() };
            fig.achieved_yaw_sum += out.body_yaw_rate_rad_s.abs();
            last = Some(out);
        }
    }
    let st = gait.stats();
    fig.lifts = st.lifts;
    fig.wanted_path_m = st.wanted_path_m;
    fig.moved_path_m = st.moved_path_m;
    fig.wanted_turn_rad = st.wanted_turn_rad;
    fig.moved_turn_rad = st.moved_turn_rad;
    (checker.v, fig, gait)
}
