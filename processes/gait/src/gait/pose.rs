//! The body pose over the feet (Phoenix's body translate and rotate; step 2b of
//! [`super::Gait::step`]): where the command wants the body, clamped to the configured limits,
//! and this period's move towards it at the configured rates.
//!
//! How a pose is made, without a second kinematic chain: a change of pose is a motion of the
//! body over its stance feet, exactly what walking is, so it goes through the stance stage with
//! the walking motion and under the same rules (no foot out of its workspace, no joint faster
//! than the servos; when a foot runs out of reach the pose stops there):
//! - **offset and yaw** move the stance feet as eq. 3.1 moves them, by the body-frame motion
//!   that takes the old pose to the new ([`BodyPose::motion_to`]); the default stance moves with
//!   the pose ([`BodyPose::apply`]), so the feet do not step back under a shifted body;
//! - **roll and pitch** tilt the plane the feet stand on: the plane is the floor estimate minus
//!   the body's wanted attitude (the balancing modes level the body to gravity plus that
//!   attitude; the others to the feet's plane plus it). The floor keeps the first claim on the
//!   legs' reach; the attitude takes what is left ([`super::height`]).
//!
//! The walking command stays in the body frame: forward is where the body's nose points, also
//! with a yaw pose. A stop, a sit and a command that is not finite bring the pose back to
//! neutral; the body height is the command's height rate, as before (no z offset).

use hexapod_types::MotionCommand;

use crate::config::GaitConfig;
use crate::motion::rotate;

/// A body pose over the feet: offset (x forward, y left), metres, and roll, pitch, yaw, rad.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BodyPose {
    /// Offset of the body over its feet, metres.
    pub offset_m: [f64; 2],
    /// Roll, pitch and yaw of the body over its feet, rad.
    pub rpy_rad: [f64; 3],
}

impl BodyPose {
    /// The neutral pose.
    pub const NEUTRAL: BodyPose = BodyPose {
        offset_m: [0.0; 2],
        rpy_rad: [0.0; 3],
    };

    /// The pose `cmd` asks for, inside the configured limits (each axis on its own; the offset
    /// by its length, so its direction is kept).
    pub fn commanded(cmd: &MotionCommand, cfg: &GaitConfig) -> BodyPose {
        let [x, y] = cmd.body_offset_m;
        let len = x.hypot(y);
        let k = if len > cfg.body_offset_max_m {
            cfg.body_offset_max_m / len
        } else {
            1.0
        };
        BodyPose {
            offset_m: [x * k, y * k],
            rpy_rad: std::array::from_fn(|i| {
                cmd.body_rpy_rad[i].clamp(-cfg.body_rpy_max_rad[i], cfg.body_rpy_max_rad[i])
            }),
        }
    }

    /// One period's move from `self` towards `target`: the offset by at most
    /// `body_offset_rate_m_s` along the straight line, each angle by at most
    /// `body_rotate_rate_rad_s`.
    pub fn towards(&self, target: &BodyPose, cfg: &GaitConfig, dt: f64) -> BodyPose {
        let d = [
            target.offset_m[0] - self.offset_m[0],
            target.offset_m[1] - self.offset_m[1],
        ];
        let step = cfg.body_offset_rate_m_s * dt;
        let len = d[0].hypot(d[1]);
        let k = if len > step { step / len } else { 1.0 };
        let turn = cfg.body_rotate_rate_rad_s * dt;
        BodyPose {
            offset_m: [self.offset_m[0] + k * d[0], self.offset_m[1] + k * d[1]],
            rpy_rad: std::array::from_fn(|i| {
                self.rpy_rad[i] + (target.rpy_rad[i] - self.rpy_rad[i]).clamp(-turn, turn)
            }),
        }
    }

    /// A point of the unposed body frame (a default stance) as the posed body sees it.
    #[inline]
    pub fn apply(&self, p: [f64; 2]) -> [f64; 2] {
        rotate(
            [p[0] - self.offset_m[0], p[1] - self.offset_m[1]],
            -self.rpy_rad[2],
        )
    }

    /// The body-frame velocity and yaw rate that move the body from `self` to `next` in `dt`
    /// (eq. 3.1's `v` and `w` of that motion: the stance feet then keep their ground points).
    pub fn motion_to(&self, next: &BodyPose, dt: f64) -> ([f64; 2], f64) {
        let d = rotate(
            [
                next.offset_m[0] - self.offset_m[0],
                next.offset_m[1] - self.offset_m[1],
            ],
            -self.rpy_rad[2],
        );
        (
            [d[0] / dt, d[1] / dt],
            (next.rpy_rad[2] - self.rpy_rad[2]) / dt,
        )
    }

    /// `self` moved by the fraction `s` of the way to `next` (what a scaled period made).
    pub fn lerp(&self, next: &BodyPose, s: f64) -> BodyPose {
        BodyPose {
            offset_m: std::array::from_fn(|i| {
                self.offset_m[i] + s * (next.offset_m[i] - self.offset_m[i])
            }),
            rpy_rad: std::array::from_fn(|i| {
                self.rpy_rad[i] + s * (next.rpy_rad[i] - self.rpy_rad[i])
            }),
        }
    }

    /// Roll and pitch.
    #[inline]
    pub fn tilt(&self) -> [f64; 2] {
        [self.rpy_rad[0], self.rpy_rad[1]]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::stance_update;

    fn cmd(offset: [f64; 2], rpy: [f64; 3]) -> MotionCommand {
        MotionCommand {
            body_offset_m: offset,
            body_rpy_rad: rpy,
            ..MotionCommand::default()
        }
    }

    #[test]
    fn the_commanded_pose_is_clamped_axis_by_axis_and_the_offset_keeps_its_direction() {
        let cfg = GaitConfig::default();
        let max = cfg.body_offset_max_m;
        // every direction of an offset twice the limit ends on the limit, in that direction
        for k in 0..16 {
            let a = f64::from(k) * std::f64::consts::PI / 8.0;
            let p = BodyPose::commanded(
                &cmd([2.0 * max * a.cos(), 2.0 * max * a.sin()], [0.0; 3]),
                &cfg,
            );
            assert!((p.offset_m[0].hypot(p.offset_m[1]) - max).abs() < 1e-12);
            assert!((p.offset_m[1].atan2(p.offset_m[0]) - a.sin().atan2(a.cos())).abs() < 1e-9);
        }
        // inside the limits it is the command, exactly
        let inside = cmd([0.3 * max, -0.2 * max], [0.01, -0.02, 0.03]);
        assert_eq!(
            BodyPose::commanded(&inside, &cfg),
            BodyPose {
                offset_m: [0.3 * max, -0.2 * max],
                rpy_rad: [0.01, -0.02, 0.03]
            }
        );
        // each angle on its own limit, both signs
        for sign in [1.0, -1.0] {
            let p = BodyPose::commanded(&cmd([0.0; 2], [sign * 9.0; 3]), &cfg);
            for i in 0..3 {
                assert_eq!(p.rpy_rad[i], sign * cfg.body_rpy_max_rad[i]);
            }
        }
    }

    #[test]
    fn the_pose_moves_at_its_rates_and_arrives_exactly() {
        let cfg = GaitConfig::default();
        let dt = 0.02;
        let target = BodyPose {
            offset_m: [0.03, -0.04],
            rpy_rad: [0.1, -0.2, 0.25],
        };
        let mut p = BodyPose::NEUTRAL;
        let mut periods = 0;
        while p != target {
            let next = p.towards(&target, &cfg, dt);
            let d = (next.offset_m[0] - p.offset_m[0]).hypot(next.offset_m[1] - p.offset_m[1]);
            assert!(
                d <= cfg.body_offset_rate_m_s * dt + 1e-15,
                "offset step {d}"
            );
            for i in 0..3 {
                assert!(
                    (next.rpy_rad[i] - p.rpy_rad[i]).abs()
                        <= cfg.body_rotate_rate_rad_s * dt + 1e-15
                );
            }
            p = next;
            periods += 1;
            assert!(periods < 1000, "never arrived: {p:?}");
        }
        // the slowest axis sets the time: 0.05 m at the offset rate, or 0.25 rad at the turn rate
        let need = (0.05 / cfg.body_offset_rate_m_s).max(0.25 / cfg.body_rotate_rate_rad_s) / dt;
        assert!(
            (f64::from(periods) - need.ceil()).abs() <= 1.0,
            "{periods} against {need}"
        );
    }

    #[test]
    fn the_motion_between_two_poses_keeps_every_stance_foot_on_its_ground_point() {
        // a foot on the ground seen from pose a, moved by eq. 3.1 with the motion from a to b,
        // is that ground point seen from pose b: for offsets and yaws all around
        let dt = 0.02;
        let ground = [0.21, -0.13];
        for i in 0..8 {
            for j in 0..8 {
                let a = BodyPose {
                    offset_m: [0.01 * f64::from(i) - 0.04, -0.005 * f64::from(j)],
                    rpy_rad: [0.0, 0.0, 0.05 * f64::from(i) - 0.2],
                };
                let b = BodyPose {
                    offset_m: [a.offset_m[0] + 0.001, a.offset_m[1] - 0.0007],
                    rpy_rad: [0.0, 0.0, a.rpy_rad[2] + 0.01 * f64::from(j) - 0.04],
                };
                let (v, w) = a.motion_to(&b, dt);
                let moved = stance_update(a.apply(ground), v, w, dt);
                let want = b.apply(ground);
                assert!(
                    (moved[0] - want[0]).abs() < 1e-12 && (moved[1] - want[1]).abs() < 1e-12,
                    "{a:?} -> {b:?}: {moved:?} against {want:?}"
                );
            }
        }
    }
}
