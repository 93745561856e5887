//! Command limiting (step 2 of [`super::Gait::step`]): what a motion command asks for, cut down
//! to what the legs can follow before any foot moves.
//!
//! Two stages, each a plain function so its limits are tested on their own: the caps
//! ([`cap`]: speed, yaw rate, the thesis's rotation limit while walking and turning, and the
//! stance feet's speed under the servos' bound) and the acceleration limits ([`accelerate`]:
//! the change from last period's velocity and yaw rate). Either one limiting sets the period's
//! `COMMAND_LIMITED` flag.

use hexapod_types::{GaitChoice, GaitMode, MotionCommand, motion_flags};

use super::{BodyPose, Gait};
use crate::config::GaitConfig;

/// What one command asks for this period, read once at the top of the step.
#[derive(Debug, Clone, Copy)]
pub(super) struct Request {
    /// The STOP flag.
    pub stop: bool,
    /// The SIT flag.
    pub sit: bool,
    /// Every number of the command is finite (otherwise it counts as a stop).
    pub finite: bool,
    /// The sticks' velocity and yaw rate, zero when stopping, sitting, not finite or in mode 6.
    pub velocity: [f64; 2],
    /// See `velocity`.
    pub yaw_rate: f64,
    /// The height rate as commanded (the height stage decides what to make of it).
    pub height_rate: f64,
    /// The body pose asked for, inside the limits; neutral when stopping, sitting or not finite.
    pub pose: BodyPose,
    /// The leg single-leg mode asks to hold up (0-based), and its foot's offset; none when
    /// stopping, sitting, not finite or for a value that is no leg.
    pub single_leg: Option<(usize, [f64; 3])>,
}

impl Request {
    /// Whether the body is to come to rest at the stopping deceleration.
    pub fn stopping(&self) -> bool {
        self.stop || self.sit || !self.finite
    }
}

impl Gait {
    /// Step 1: takes the command's mode and gait (0 keeps each, an unknown value is counted and
    /// ignored) and reads what it asks for (a non-finite command is counted and becomes a stop).
    pub(super) fn read_command(&mut self, cmd: &MotionCommand) -> Request {
        if cmd.mode != 0 {
            match GaitMode::from_u8(cmd.mode) {
                Some(m) => self.mode = m,
                None => self.stats.unknown_modes += 1,
            }
        }
        if cmd.gait != 0 {
            match GaitChoice::from_u8(cmd.gait) {
                Some(g) => self.gait = g,
                None => self.stats.unknown_gaits += 1,
            }
        }
        let stop = cmd.flags & motion_flags::STOP != 0;
        let sit = cmd.flags & motion_flags::SIT != 0;
        let finite = cmd.is_finite();
        if !finite {
            self.stats.bad_commands += 1;
        }
        let single_leg = match cmd.single_leg {
            0 => None,
            n if usize::from(n) <= hexapod_types::LEGS => Some(usize::from(n) - 1),
            _ => {
                self.stats.unknown_legs += 1;
                None
            }
        }
        .filter(|_| finite && !stop && !sit)
        .map(|leg| (leg, cmd.foot_offset_m));
        // the body stands while a leg is held up or about to be
        let sticks = finite
            && !stop
            && !sit
            && self.mode != GaitMode::BalanceStand
            && single_leg.is_none()
            && self.held.is_none();
        let (velocity, yaw_rate) = if sticks {
            (cmd.velocity_m_s, cmd.yaw_rate_rad_s)
        } else {
            ([0.0; 2], 0.0)
        };
        let pose = if finite && !stop && !sit {
            BodyPose::commanded(cmd, &self.cfg)
        } else {
            BodyPose::NEUTRAL
        };
        Request {
            stop,
            sit,
            finite,
            velocity,
            yaw_rate,
            height_rate: cmd.height_rate_m_s,
            pose,
            single_leg,
        }
    }

    /// Step 2: the request's motion after the caps and the acceleration limits, and whether
    /// either limited it.
    pub(super) fn limited_motion(&self, req: &Request) -> ([f64; 2], f64, bool) {
        let (v_lim, w_lim, capped) = cap(
            &self.cfg,
            self.reach_radius_m,
            self.foot_speed_m_s,
            req.velocity,
            req.yaw_rate,
        );
        let (acc, yacc) = if req.stopping() {
            (self.cfg.stop_decel_m_s2, self.cfg.stop_decel_m_s2)
        } else {
            (self.cfg.max_accel_m_s2, self.cfg.max_yaw_accel_rad_s2)
        };
        let (v, w, accel_limited) = accelerate(
            (self.velocity, self.yaw_rate),
            (v_lim, w_lim),
            (acc, yacc),
            self.dt,
        );
        (v, w, capped || accel_limited)
    }
}

/// Speed and yaw caps, the rotation limit while walking (`|v|/v_max + |w|/w_max <=
/// walk_turn_limit`), and the stance feet's speed (`|v| + |w| reach_radius <= foot_speed`):
/// the velocity and yaw rate the legs can follow, and whether any cap applied.
pub(super) fn cap(
    c: &GaitConfig,
    reach_radius_m: f64,
    foot_speed_m_s: f64,
    v: [f64; 2],
    w: f64,
) -> ([f64; 2], f64, bool) {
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
    let foot = speed + w.abs() * reach_radius_m;
    if foot > foot_speed_m_s {
        let k = foot_speed_m_s / foot;
        v = [v[0] * k, v[1] * k];
        w *= k;
        limited = true;
    }
    (v, w, limited)
}

/// The acceleration limits: from `(velocity, yaw rate)` now towards `target`, changing the
/// velocity by at most `limits.0 * dt` (along the change, so the direction of the change is
/// kept) and the yaw rate by at most `limits.1 * dt`; and whether either limit applied.
pub(super) fn accelerate(
    now: ([f64; 2], f64),
    target: ([f64; 2], f64),
    limits: (f64, f64),
    dt: f64,
) -> ([f64; 2], f64, bool) {
    let ((v0, w0), (v1, w1), (acc, yacc)) = (now, target, limits);
    let mut limited = false;
    let dv = [v1[0] - v0[0], v1[1] - v0[1]];
    let dv_len = dv[0].hypot(dv[1]);
    let dv_max = acc * dt;
    let v = if dv_len > dv_max {
        limited = true;
        let k = dv_max / dv_len;
        [v0[0] + dv[0] * k, v0[1] + dv[1] * k]
    } else {
        v1
    };
    let dw = w1 - w0;
    let w = if dw.abs() > yacc * dt {
        limited = true;
        w0 + dw.signum() * yacc * dt
    } else {
        w1
    };
    (v, w, limited)
}

#[cfg(test)]
mod tests {
    use super::*;

    const REACH: f64 = 0.3;
    const FOOT: f64 = 10.0; // out of the way unless a test wants it

    #[test]
    fn speed_is_capped_keeping_the_direction() {
        let c = GaitConfig::default();
        let (v, w, limited) = cap(&c, REACH, FOOT, [0.3, 0.4], 0.0);
        assert!(limited);
        assert!((v[0].hypot(v[1]) - c.max_speed_m_s).abs() < 1e-12, "{v:?}");
        assert!((v[1] / v[0] - 0.4 / 0.3).abs() < 1e-12);
        assert_eq!(w, 0.0);
        // inside every cap: untouched
        let (v, w, limited) = cap(&c, REACH, FOOT, [0.05, 0.0], 0.1);
        assert!(!limited);
        assert_eq!((v, w), ([0.05, 0.0], 0.1));
    }

    #[test]
    fn turning_while_walking_is_limited_by_the_rotation_rule() {
        let c = GaitConfig::default();
        // at full speed only (1.3 - 1) of the yaw cap is left; on the spot all of it (not more)
        let (_, w, limited) = cap(&c, REACH, FOOT, [c.max_speed_m_s, 0.0], 2.0);
        assert!(limited);
        let left = c.max_yaw_rate_rad_s * (c.walk_turn_limit - 1.0);
        assert!((w - left).abs() < 1e-12, "{w}");
        let (_, w, _) = cap(&c, REACH, FOOT, [0.0, 0.0], -2.0);
        assert!((w + c.max_yaw_rate_rad_s).abs() < 1e-12, "{w}");
    }

    #[test]
    fn the_stance_feet_speed_scales_walk_and_turn_together() {
        let c = GaitConfig::default();
        // 0.1 m/s and 0.5 rad/s at 0.3 m: 0.25 m/s of foot speed against 0.2 allowed
        let (v, w, limited) = cap(&c, REACH, 0.2, [0.1, 0.0], 0.5);
        assert!(limited);
        assert!((v[0] + w * REACH - 0.2).abs() < 1e-12, "{v:?} {w}");
        assert!((v[0] / w - 0.2).abs() < 1e-12, "the ratio is kept");
    }

    #[test]
    fn acceleration_is_limited_along_the_change() {
        let dt = 0.02;
        let (v, w, limited) = accelerate(([0.0, 0.0], 0.0), ([0.3, 0.4], 0.0), (0.4, 2.0), dt);
        assert!(limited);
        assert!((v[0].hypot(v[1]) - 0.4 * dt).abs() < 1e-12, "{v:?}");
        assert!((v[1] / v[0] - 0.4 / 0.3).abs() < 1e-12);
        assert_eq!(w, 0.0);
        // the yaw rate: at most 2 rad/s^2 * 20 ms, either way
        let (_, w, limited) = accelerate(([0.0, 0.0], 0.1), ([0.0, 0.0], -1.0), (0.4, 2.0), dt);
        assert!(limited);
        assert!((w - (0.1 - 2.0 * dt)).abs() < 1e-12, "{w}");
        // within the limits the target is reached at once
        let (v, w, limited) = accelerate(([0.1, 0.0], 0.2), ([0.105, 0.0], 0.21), (0.4, 2.0), dt);
        assert!(!limited);
        assert_eq!((v, w), ([0.105, 0.0], 0.21));
    }

    #[test]
    fn stop_sit_and_bad_numbers_zero_the_sticks_and_pick_the_stop_deceleration() {
        let desc = hexapod_types::RobotDescription::phantomx();
        let mut g = Gait::new(&desc, GaitConfig::default()).expect("gait");
        let walk = MotionCommand {
            velocity_m_s: [0.1, 0.0],
            yaw_rate_rad_s: 0.2,
            ..MotionCommand::default()
        };
        let r = g.read_command(&walk);
        assert!(!r.stopping() && r.velocity == [0.1, 0.0] && r.yaw_rate == 0.2);
        for flags in [motion_flags::STOP, motion_flags::SIT] {
            let r = g.read_command(&MotionCommand { flags, ..walk });
            assert!(r.stopping() && r.velocity == [0.0; 2] && r.yaw_rate == 0.0);
        }
        let r = g.read_command(&MotionCommand {
            yaw_rate_rad_s: f64::NAN,
            ..walk
        });
        assert!(r.stopping() && !r.finite && r.velocity == [0.0; 2]);
        assert_eq!(g.stats().bad_commands, 1);
        // a stopping body decelerates at the stop rate: 1.5 m/s^2 * 20 ms from 0.1 m/s
        g.velocity = [0.1, 0.0];
        let stop = g.read_command(&MotionCommand::stop());
        let (v, _, limited) = g.limited_motion(&stop);
        assert!(limited);
        let expect = 0.1 - GaitConfig::default().stop_decel_m_s2 * g.dt;
        assert!((v[0] - expect).abs() < 1e-12, "{v:?}");
    }

    #[test]
    fn mode_zero_keeps_the_mode_and_unknown_values_are_counted() {
        let desc = hexapod_types::RobotDescription::phantomx();
        let mut g = Gait::new(&desc, GaitConfig::default()).expect("gait");
        g.read_command(&MotionCommand {
            mode: GaitMode::FurthestBehind as u8,
            ..MotionCommand::default()
        });
        assert_eq!(g.mode(), GaitMode::FurthestBehind);
        g.read_command(&MotionCommand::default());
        assert_eq!(g.mode(), GaitMode::FurthestBehind);
        g.read_command(&MotionCommand {
            mode: 99,
            ..MotionCommand::default()
        });
        assert_eq!(g.mode(), GaitMode::FurthestBehind);
        assert_eq!(g.stats().unknown_modes, 1);
    }
}
