//! Single-leg mode (Phoenix's; step 6b of [`super::Gait::step`]): one leg held up and moved by
//! the command's foot offset while the other five hold the body.
//!
//! - A leg goes up only from rest: the body stopped (the request's sticks are zero while single
//!   leg is asked for, so a walking body first comes to rest at its stopping deceleration) and
//!   every foot down. No other leg lifts while one is held (the lift rules hold trivially; the
//!   five standing legs keep the centre of the body inside their support, 0.1 m from its edge
//!   at the PhantomX's default stance).
//! - The held foot's goal is its default stance raised by the lift height, plus the offset
//!   (each axis within `foot_offset_max_m`): offset 0 holds it just above its home.
//! - It moves in a straight line towards the goal at most `foot_rate_m_s`, no joint faster
//!   than the servos' bound, and never out of its workspace: asked beyond, it stops at the edge.
//! - Asked for no leg (or another, or by a stop, a sit, a command that is not finite), it goes
//!   back down to its landing point the same way and stands; another leg then goes up.
//!
//! The held leg's phase is SWING in the targets (it bears no weight: the odometry leaves it
//! out), and its number is in [`hexapod_types::FootTargets::single_leg`].

use hexapod_types::LEGS;

use super::command::Request;
use super::{Gait, dist3};

/// A held foot this close to its landing point has landed, metres.
const LANDED_M: f64 = 1e-4;

impl Gait {
    /// Whether `leg` is held up: in single-leg mode, or parked for a fault ([`super::fault`]).
    #[inline]
    pub(super) fn is_held(&self, leg: usize) -> bool {
        self.held == Some(leg) || self.parked == Some(leg)
    }

    /// The leg held up in single-leg mode, if any (0-based).
    pub fn held_leg(&self) -> Option<usize> {
        self.held
    }

    /// Step 6b: the held leg moves towards its goal, or lands; a leg asked for goes up when the
    /// body is at rest.
    pub(super) fn move_held(&mut self, req: &Request) {
        let want = req.single_leg;
        let leg = match self.held {
            Some(leg) => leg,
            None => {
                let Some((leg, _)) = want else { return };
                let at_rest = self.velocity == [0.0; 2]
                    && self.yaw_rate == 0.0
                    && self.swings.iter().all(Option::is_none);
                if !at_rest || leg >= LEGS {
                    return;
                }
                self.held = Some(leg);
                self.stats.lifts += 1;
                leg
            }
        };
        let home = self.landing(leg, self.defaults[leg]);
        let (goal, down) = match want {
            Some((l, offset)) if l == leg => {
                let m = self.cfg.foot_offset_max_m;
                let o = offset.map(|v| if v.is_finite() { v.clamp(-m, m) } else { 0.0 });
                (
                    [
                        home[0] + o[0],
                        home[1] + o[1],
                        home[2] + self.cfg.lift_height_m + o[2],
                    ],
                    false,
                )
            }
            _ => (home, true),
        };
        let q = self.held_step(leg, goal);
        self.feet[leg] = q;
        if down && dist3(q, home) < LANDED_M {
            self.feet[leg] = home;
            self.held = None;
        }
    }

    /// The held foot's next point on the straight line to `goal`: as far as the foot rate, the
    /// servos' bound and the workspace allow this period (a bisection on the fraction).
    pub(super) fn held_step(&self, leg: usize, goal: [f64; 3]) -> [f64; 3] {
        let p = self.feet[leg];
        let d = [goal[0] - p[0], goal[1] - p[1], goal[2] - p[2]];
        let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        if len == 0.0 || !len.is_finite() {
            return p;
        }
        let reach = (self.cfg.foot_rate_m_s * self.dt / len).min(1.0);
        let now = self.angles(leg, p);
        let at = |s: f64| [p[0] + s * d[0], p[1] + s * d[1], p[2] + s * d[2]];
        let ok = |s: f64| {
            let q = at(s);
            self.ws.contains(leg, q)
                && match (now, self.angles(leg, q)) {
                    (Some(a), Some(b)) => {
                        (0..3).all(|j| (a[j] - b[j]).abs() <= self.joint_step_rad)
                    }
                    _ => false,
                }
        };
        if ok(reach) {
            return at(reach);
        }
        let lo = super::largest_passing(reach, 20, ok);
        at(lo)
    }
}

#[cfg(test)]
mod tests {
    use crate::Gait;
    use crate::config::GaitConfig;
    use hexapod_types::{LEGS, MotionCommand, RobotDescription, motion_flags, phase};

    fn gait() -> Gait {
        Gait::new(&RobotDescription::phantomx(), GaitConfig::default()).expect("gait")
    }

    fn single(leg: u8, offset: [f64; 3]) -> MotionCommand {
        MotionCommand {
            single_leg: leg,
            foot_offset_m: offset,
            ..MotionCommand::default()
        }
    }

    #[test]
    fn every_leg_goes_up_follows_its_offset_and_comes_back_down_where_it_stood() {
        for leg in 0..LEGS {
            let mut g = gait();
            let home = g.feet()[leg];
            let others: Vec<[f64; 3]> = (0..LEGS)
                .filter(|l| *l != leg)
                .map(|l| g.feet()[l])
                .collect();
            let offset = [0.02, -0.015, 0.01];
            let cmd = single(leg as u8 + 1, offset);
            let mut out = g.step(&cmd, None);
            for _ in 0..100 {
                out = g.step(&cmd, None);
            }
            assert_eq!(out.single_leg, leg as u8 + 1);
            assert_eq!(out.phase[leg], phase::SWING);
            assert_eq!(out.phase.iter().filter(|p| **p == phase::SWING).count(), 1);
            let lift = g.config().lift_height_m;
            let p = out.feet_m[leg];
            let want = [
                home[0] + offset[0],
                home[1] + offset[1],
                home[2] + lift + offset[2],
            ];
            for i in 0..3 {
                assert!(
                    (p[i] - want[i]).abs() < 1e-6,
                    "leg {leg}: {p:?} against {want:?}"
                );
            }
            // the other five stood still
            let still: Vec<[f64; 3]> = (0..LEGS)
                .filter(|l| *l != leg)
                .map(|l| out.feet_m[l])
                .collect();
            assert_eq!(still, others, "leg {leg}");
            // asked for no leg: down to where it stood, then standing
            for _ in 0..100 {
                out = g.step(&MotionCommand::default(), None);
            }
            assert_eq!(out.single_leg, 0);
            assert!(out.phase.iter().all(|p| *p == phase::STANCE));
            let landed = out.feet_m[leg];
            assert!(
                landed.iter().zip(&home).all(|(a, b)| (a - b).abs() < 1e-9),
                "leg {leg} landed at {landed:?}"
            );
        }
    }

    #[test]
    fn the_held_foot_moves_within_its_rate_and_the_servos_and_stops_at_the_workspace() {
        let mut g = gait();
        let cfg = g.config().clone();
        // far beyond the limit in every axis: clamped, and the workspace stops it anyway
        let cmd = single(2, [1.0, 1.0, -1.0]);
        let mut prev = g.feet()[1];
        for _ in 0..200 {
            let out = g.step(&cmd, None);
            let p = out.feet_m[1];
            let step =
                ((p[0] - prev[0]).powi(2) + (p[1] - prev[1]).powi(2) + (p[2] - prev[2]).powi(2))
                    .sqrt();
            assert!(
                step <= cfg.foot_rate_m_s / cfg.rate_hz + 1e-12,
                "{step} m in a period"
            );
            assert!(g.workspace().contains(1, p), "{p:?} outside");
            prev = p;
        }
        assert_eq!(g.stats().workspace_corrections, 0);
    }

    #[test]
    fn a_walking_body_stops_first_and_a_stop_puts_the_leg_down() {
        let mut g = gait();
        let walk = MotionCommand {
            velocity_m_s: [0.05, 0.0],
            ..MotionCommand::default()
        };
        for _ in 0..100 {
            g.step(&walk, None);
        }
        // single leg asked while walking: the sticks are ignored, the body comes to rest and
        // the swings land before the leg goes up
        let cmd = MotionCommand {
            single_leg: 4,
            ..walk
        };
        let mut up_at = None;
        for k in 0..200 {
            let out = g.step(&cmd, None);
            if out.single_leg != 0 && up_at.is_none() {
                up_at = Some(k);
                assert_eq!(out.body_velocity_m_s, [0.0; 2], "went up while moving");
            }
        }
        assert!(up_at.is_some(), "never went up");
        assert_eq!(g.held_leg(), Some(3));
        // a stop keeps the offset's leg number but stops: the leg comes down
        let stop = MotionCommand {
            flags: motion_flags::STOP,
            ..cmd
        };
        for _ in 0..100 {
            g.step(&stop, None);
        }
        assert_eq!(g.held_leg(), None);
        // a value that is no leg is counted and ignored
        g.step(&single(7, [0.0; 3]), None);
        assert_eq!(g.stats().unknown_legs, 1);
        assert_eq!(g.held_leg(), None);
    }
}
