//! Ground contact (issue 16, step 7b of [`super::Gait::step`]): what each leg feels of the ground
//! through the AX-12A's present load, and the height each foot stands at because of it.
//!
//! The PhantomX has no foot sensors. What an AX-12A reports is its present load (the motor's
//! effort, signed, in 1/1023 of its stall torque) and its present position; through the leg's
//! Jacobian the three loads of a leg are the force its foot pushes with ([`foot_forces`]). The
//! position error carries the same information at rest (the servo's compliance slope turns a
//! load into an error), so the load is read and the error is not read twice.
//!
//! What the gait does with it, per foot, as an offset from the plane the stance stage puts every
//! foot on (the body's height and the floor estimate):
//! - **Late ground.** A swing ends where the ground is expected. After `settle_s` (the load is
//!   the swing's own motion until the servos have caught up with it), a foot that carries less
//!   than `contact_share` of what it would carry on a level floor ([`expected_forces`]) on
//!   every reading for `confirm_s` has found no ground: it reaches further down at `reach_speed_m_s` until it carries that much,
//!   or until `max_reach_m` below the plane or the edge of its workspace (it then stands where
//!   it is, and the miss is counted).
//! - **Early ground.** A foot that meets the ground before its swing ends stands on it: its leg
//!   carries the body there (the foot cannot go on down through the ground), and the body
//!   follows the plane of the feet (below). During a swing the AX-12A's load is its motion's (it
//!   saturates at 1023 for most of a 0.3 s swing, docs/TERRAIN.md), so touching a step mid-swing
//!   is not felt before the swing ends; a slower descent to feel it would cost a third of the
//!   speed.
//! - **The body follows the ground.** The plane through the stance feet's offsets (least squares)
//!   is handed to the body with the time constant `follow_s`, no foot faster than
//!   `follow_rate_m_s`: the body rises and tilts with the ground under its feet and stays
//!   at its height above it; what is not a plane (one foot in a hole) stays with that foot.
//!   In the balancing modes the floor estimate still levels the body from the IMU on top of it.
//! - A swing starts from its foot's offset and lands at the offset the plane predicts at its
//!   landing point, blended along the way.
//!
//! Every offset keeps its foot inside the workspace (shrunk towards the plane where it would not)
//! and within `max_reach_m` below and `max_raise_m` above the plane. Nothing is felt, and a
//! landed foot stands where its swing ended, without servo states, for a leg with a servo
//! offline or limp, for a foot expected to carry too little to tell (`min_expected_n`), and
//! while the standing feet's loads add up to less than `min_weight_n` (not a reading of the
//! ground: a bus that does not read the load register, or the robot held up in the air).
//! [`GroundConfig::enabled`] false is the blind gait.

use hexapod_types::chain::KinematicChain;
use hexapod_types::geometry::plane_fit;
use hexapod_types::{LEGS, RobotDescription, ServoStates};

use super::Gait;

/// Full scale of the AX-12A's present-load register.
const LOAD_FULL_SCALE: f64 = 1023.0;

/// Tuning of ground contact ([`super::Gait`]'s step 7b).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundConfig {
    /// Feel the ground (false: the blind gait, every foot on the plane).
    pub enabled: bool,
    /// A landed foot stands on the ground when it carries at least this share of what it would
    /// carry on a level floor (the body's weight, as the standing feet's loads add up, spread
    /// over them so it balances about the body's centre: [`expected_forces`]).
    pub contact_share: f64,
    /// A foot expected to carry less than this is not judged (its load says nothing either
    /// way), N; the PhantomX (1.8 kg) puts 2.9 N on each of six feet.
    pub min_expected_n: f64,
    /// The standing feet's loads are a reading of the ground only when they add up to at least
    /// this, N (a bus that does not read the load register, or the robot held up in the air,
    /// reads about 0).
    pub min_weight_n: f64,
    /// After a landing, how long the load is still the swing's motion and is not judged, s.
    pub settle_s: f64,
    /// ... and how long after that every reading must say the ground is missing before the
    /// foot reaches for it, s.
    pub confirm_s: f64,
    /// A leg whose joints turn faster than this is still moving from its swing, rad/s (a swing's
    /// servos turn at up to 5.5; a stance at the fastest walk at about 1, which leaves room for
    /// the readings' jitter through a real bus).
    pub still_rad_s: f64,
    /// The longest a landed foot waits for its leg to come to rest before it is judged, s.
    pub still_wait_s: f64,
    /// How fast a foot that found no ground reaches down for it, m/s.
    pub reach_speed_m_s: f64,
    /// The furthest a foot reaches below the plane, metres.
    pub max_reach_m: f64,
    /// The furthest a foot stands above the plane, metres.
    pub max_raise_m: f64,
    /// The time constant of the body following the plane of the feet's ground, s.
    pub follow_s: f64,
    /// ... and the fastest any foot moves for it, m/s (the description's height rate is the
    /// user's comfort; this is the legs' following of the ground, well inside the servos).
    pub follow_rate_m_s: f64,
    /// The servos' stall torque, N m (the load register's full scale; AX-12A at 12 V: 1.5).
    pub stall_torque_nm: f64,
}

impl Default for GroundConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            contact_share: 0.15,
            min_expected_n: 1.0,
            min_weight_n: 8.0,
            settle_s: 0.08,
            confirm_s: 0.06,
            still_rad_s: 3.0,
            still_wait_s: 0.3,
            reach_speed_m_s: 0.05,
            max_reach_m: 0.04,
            max_raise_m: 0.04,
            follow_s: 0.2,
            follow_rate_m_s: 0.05,
            stall_torque_nm: 1.5,
        }
    }
}

/// The upward force on each foot, N, from its three servos' present loads: the vertical force
/// whose joint torques through the leg's Jacobian best match the loads (least squares). `None`
/// for a leg with a servo offline or its torque off (its load says nothing about the ground).
pub fn foot_forces(
    chain: &KinematicChain,
    desc: &RobotDescription,
    states: &ServoStates,
    stall_torque_nm: f64,
) -> [Option<f64>; LEGS] {
    std::array::from_fn(|leg| {
        let i = 3 * leg;
        let live = (i..i + 3).all(|k| states.online[k] != 0 && states.torque_enabled[k] != 0);
        if !live {
            return None;
        }
        let angles: [f64; 3] = std::array::from_fn(|j| {
            desc.tick_to_angle(leg, j, f64::from(states.present_ticks[i + j]))
        });
        let (_, jacobian) = chain.leg_points_and_foot_jacobian(leg, angles);
        let (mut num, mut den) = (0.0, 0.0);
        for (j, column) in jacobian.iter().enumerate() {
            // the register is signed towards larger ticks; the joint angle turns by `direction`
            let motor = desc.direction(leg, j) * f64::from(states.load[i + j]) / LOAD_FULL_SCALE
                * stall_torque_nm;
            num += column[2] * motor;
            den += column[2] * column[2];
        }
        // the motor holds the foot against the ground's push: its torque is minus J^T F
        (den > 1e-12).then(|| -num / den).filter(|f| f.is_finite())
    })
}

/// Which legs' servos turned faster than `limit_rad_s` between two readings `dt_s` apart (any
/// joint; present positions). None for a non-positive interval.
pub fn legs_moving(
    desc: &RobotDescription,
    before: &ServoStates,
    now: &ServoStates,
    dt_s: f64,
    limit_rad_s: f64,
) -> [bool; LEGS] {
    if dt_s.is_nan() || dt_s <= 0.0 {
        return [false; LEGS];
    }
    let step = limit_rad_s * dt_s / desc.rad_per_tick();
    std::array::from_fn(|leg| {
        (3 * leg..3 * leg + 3).any(|i| {
            (f64::from(now.present_ticks[i]) - f64::from(before.present_ticks[i])).abs() > step
        })
    })
}

/// What each standing foot carries of `weight` on a level floor, N: the vertical forces of least
/// norm that balance it about the body's centre (the statics of a body on three or more feet
/// leave the split open; the least-norm one is what stiff legs on a level floor come to).
/// `None` when the standing feet do not span a support (fewer than three, or on a line).
pub fn expected_forces(
    feet_xy: &[[f64; 2]; LEGS],
    standing: &[bool; LEGS],
    weight: f64,
) -> Option<[f64; LEGS]> {
    hexapod_types::geometry::least_norm_forces(feet_xy, standing, [0.0; 2], weight)
}

/// A landed foot that has not felt the ground yet.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(super) struct Touchdown {
    /// Periods since it landed.
    since: u32,
    /// Readings in a row since it was first judged that said its ground is missing.
    missing: u32,
}

/// Each foot's ground, as the gait knows it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct GroundState {
    /// Each foot's offset above the plane, metres (the published target is the foot plus this).
    pub offset_m: [f64; LEGS],
    /// The offset a swinging foot lifted off from.
    pub lift_offset_m: [f64; LEGS],
    /// Periods since the foot landed, while it has not felt the ground yet.
    pub touchdown: [Option<Touchdown>; LEGS],
    /// The latest upward force on each foot, N ([`foot_forces`]).
    pub force_n: [Option<f64>; LEGS],
    /// The legs whose servos were still turning faster than a stance moves them at the latest
    /// reading ([`legs_moving`]): their load is their motion's.
    pub moving: [bool; LEGS],
    /// The feet that reached down for the ground this period.
    pub reaching: [bool; LEGS],
}

impl GroundState {
    pub(super) const FLAT: Self = Self {
        offset_m: [0.0; LEGS],
        lift_offset_m: [0.0; LEGS],
        touchdown: [None; LEGS],
        force_n: [None; LEGS],
        moving: [false; LEGS],
        reaching: [false; LEGS],
    };
}

#[inline]
fn plane_at(plane: [f64; 3], x: f64, y: f64) -> f64 {
    plane[0] + plane[1] * x + plane[2] * y
}

impl Gait {
    /// The latest servo states' feel of the ground ([`foot_forces`]), for the next periods.
    pub fn set_foot_forces(&mut self, forces: [Option<f64>; LEGS]) {
        self.ground.force_n = forces;
    }

    /// The legs whose servos are still catching up with a swing at the latest reading
    /// ([`legs_moving`]); a landed foot's load is judged once its leg is not.
    pub fn set_legs_moving(&mut self, moving: [bool; LEGS]) {
        self.ground.moving = moving;
    }

    /// Each foot's ground offset above the plane the stance stage uses, metres.
    pub fn ground_offsets_m(&self) -> &[f64; LEGS] {
        &self.ground.offset_m
    }

    /// The feet that reached down for ground they had not found in the last period.
    pub fn reaching(&self) -> [bool; LEGS] {
        self.ground.reaching
    }

    /// Step 7b: each foot's ground offset this period (the module docs), from which legs were in
    /// the air before this period's swings moved on (`air_before`). Returns the published
    /// targets: the feet with their offsets.
    pub(super) fn follow_ground(&mut self, air_before: [bool; LEGS]) -> [[f64; 3]; LEGS] {
        let cfg = self.cfg.ground;
        if !cfg.enabled {
            self.ground = GroundState {
                force_n: self.ground.force_n,
                moving: self.ground.moving,
                ..GroundState::FLAT
            };
            return self.feet;
        }
        let standing: [bool; LEGS] = std::array::from_fn(|l| {
            self.swings[l].is_none() && !self.is_held(l) && self.parked != Some(l)
        });
        // every period on the BeagleBone: no allocation, and nothing to fit on one plane
        let mut pts = [[0.0; 3]; LEGS];
        let mut n = 0;
        for l in (0..LEGS).filter(|l| standing[*l]) {
            pts[n] = [self.feet[l][0], self.feet[l][1], self.ground.offset_m[l]];
            n += 1;
        }
        let flat = pts[..n].iter().all(|p| p[2] == 0.0);
        let plane = if flat {
            [0.0; 3]
        } else {
            plane_fit(&pts[..n]).unwrap_or([0.0; 3])
        };
        let settle = (cfg.settle_s * self.cfg.rate_hz).round() as u32;
        let confirm = (cfg.confirm_s * self.cfg.rate_hz).round() as u32;
        let wait = (cfg.still_wait_s * self.cfg.rate_hz).round() as u32;
        self.ground.reaching = [false; LEGS];
        let weight: f64 = (0..LEGS)
            .filter(|l| standing[*l])
            .filter_map(|l| self.ground.force_n[l])
            .map(|f| f.max(0.0))
            .sum();
        let feet_xy: [[f64; 2]; LEGS] = std::array::from_fn(|l| [self.feet[l][0], self.feet[l][1]]);
        // only a landed foot past its settling is judged
        let judging = (0..LEGS).any(|l| {
            self.swings[l].is_none() && (air_before[l] || self.ground.touchdown[l].is_some())
        });
        let expected = (judging && weight >= cfg.min_weight_n)
            .then(|| expected_forces(&feet_xy, &standing, weight))
            .flatten();
        for leg in 0..LEGS {
            if self.is_held(leg) || self.parked == Some(leg) {
                // a foot in the air by the user's or the fault's will stands on no ground
                self.ground.offset_m[leg] = 0.0;
                self.ground.touchdown[leg] = None;
                continue;
            }
            if let Some(s) = self.swings[leg] {
                if !air_before[leg] {
                    self.ground.lift_offset_m[leg] = self.ground.offset_m[leg];
                }
                self.ground.touchdown[leg] = None;
                let end = self.ws.frame(leg).from_polar(s.end[0], s.end[1]);
                let landing =
                    plane_at(plane, end[0], end[1]).clamp(-cfg.max_reach_m, cfg.max_raise_m);
                let u = 0.5 * (1.0 - s.theta().cos());
                self.ground.offset_m[leg] =
                    (1.0 - u) * self.ground.lift_offset_m[leg] + u * landing;
                continue;
            }
            let missing = match (self.ground.force_n[leg], expected) {
                (Some(f), Some(e)) => {
                    e[leg] >= cfg.min_expected_n && f < cfg.contact_share * e[leg]
                }
                _ => false,
            };
            // Only a landing is felt for. A standing foot the ground left (the body tilted off
            // it) is not sought again until it lands: doing so after 0.24 to 0.5 s of no load
            // cost the step down 4 to 6 % of its speed and made its worst tilt worse, the
            // plant's contacts flickering as the body settled over the feet (docs/TERRAIN.md).
            if air_before[leg] {
                self.ground.touchdown[leg] = Some(Touchdown::default());
            }
            let Some(mut td) = self.ground.touchdown[leg] else {
                continue;
            };
            td.since += 1;
            // the load is the swing's motion until the servos have caught up with it: at least
            // `settle_s`, longer while the leg still turns (the states come later through a real
            // bus), but not for ever
            if td.since <= settle || (self.ground.moving[leg] && td.since <= settle + wait) {
                self.ground.touchdown[leg] = Some(td);
                continue;
            }
            if !missing {
                // felt it; or the servos say nothing (offline, limp, no states, no weight on
                // the feet, a share too small to tell): stand here
                self.ground.touchdown[leg] = None;
                continue;
            }
            td.missing += 1;
            self.ground.touchdown[leg] = Some(td);
            if td.missing <= confirm {
                // missing on every reading of the confirmation, not on one: a foot the body
                // is still settling onto reads low for a period now and then
                continue;
            }
            let down = self.ground.offset_m[leg] - cfg.reach_speed_m_s * self.dt;
            let p = self.feet[leg];
            if down >= -cfg.max_reach_m
                && self
                    .ws
                    .stands(leg, [p[0], p[1], p[2] + down], self.walking_rise())
            {
                self.ground.offset_m[leg] = down;
                self.ground.reaching[leg] = true;
                self.stats.reaching_periods += 1;
            } else {
                // no ground within reach: it stands where its reach ended until it lifts again
                self.ground.touchdown[leg] = None;
                self.stats.ground_missed += 1;
            }
        }
        self.hand_plane_to_body(plane, &standing);
        let mut out = self.feet;
        for (leg, foot) in out.iter_mut().enumerate() {
            let o = self.inside_workspace(leg, self.ground.offset_m[leg]);
            self.ground.offset_m[leg] = o;
            foot[2] += o;
        }
        out
    }

    /// The body follows the plane of the standing feet's offsets. Its tilt becomes the floor
    /// estimate's at once (the targets do not move: the feet stand where they stand, and the
    /// estimate now knows the plane they stand on); the estimate then does what it does in
    /// each mode: it relaxes to level in the walking modes, which tilts the body onto the
    /// ground's plane at `max_floor_rate_rad_s`, and the IMU keeps the body level in the
    /// balancing ones. Its height at the body's centre leaves the offsets by `follow_s`, no
    /// foot faster than `follow_rate_m_s`: the body rises or sinks with the ground.
    fn hand_plane_to_body(&mut self, plane: [f64; 3], standing: &[bool; LEGS]) {
        let cfg = self.cfg.ground;
        // feet on one plane (as far as doubles tell): nothing to hand over
        if plane.iter().all(|v| v.abs() < 1e-12) {
            return;
        }
        let limit = self.cfg.max_floor_angle_rad;
        // as much of the slope as keeps every foot the stance stage moves inside its region
        let moves = |k: f64| {
            (0..LEGS).all(|leg| {
                if self.is_held(leg) || self.parked == Some(leg) {
                    return true;
                }
                let p = self.feet[leg];
                let q = [p[0], p[1], p[2] + k * (plane[1] * p[0] + plane[2] * p[1])];
                let rise = if standing[leg] {
                    self.walking_rise()
                } else {
                    0.0
                };
                let inside = |r| self.ws.stands(leg, r, rise);
                inside(q) || !inside(p)
            })
        };
        let k = if moves(1.0) {
            1.0
        } else {
            super::largest_passing(1.0, 10, moves)
        };
        let roll = (self.floor[0].tan() + k * plane[2])
            .atan()
            .clamp(-limit, limit);
        let pitch = (self.floor[1].tan() - k * plane[1])
            .atan()
            .clamp(-limit, limit);
        // what the clamp left of the slope stays with the feet
        let (b, c) = (
            self.floor[1].tan() - pitch.tan(),
            roll.tan() - self.floor[0].tan(),
        );
        let moved = [roll - self.floor[0], pitch - self.floor[1]];
        self.floor = [roll, pitch];
        for (seen, m) in self.floor_seen.iter_mut().zip(moved) {
            *seen += m;
        }
        let share = if cfg.follow_s > 0.0 {
            (self.dt / cfg.follow_s).min(1.0)
        } else {
            1.0
        };
        let rise = if standing.iter().any(|s| *s) {
            let d = share * plane[0];
            let cap = cfg.follow_rate_m_s * self.dt;
            d.clamp(-cap, cap)
        } else {
            0.0
        };
        for leg in 0..LEGS {
            if self.is_held(leg) || self.parked == Some(leg) {
                continue;
            }
            let p = self.feet[leg];
            let d = rise + b * p[0] + c * p[1];
            self.ground.offset_m[leg] -= d;
            self.ground.lift_offset_m[leg] -= d;
            // the feet the stance stage keeps on the plane now carry the slope themselves
            self.feet[leg][2] += b * p[0] + c * p[1];
        }
    }

    /// `offset` for `leg`'s foot, within the reach limits and shrunk towards the plane until the
    /// foot is inside its workspace (a standing foot inside the region it can still lift from,
    /// as the stance stage keeps it).
    fn inside_workspace(&self, leg: usize, offset: f64) -> f64 {
        let cfg = self.cfg.ground;
        let offset = offset.clamp(-cfg.max_reach_m, cfg.max_raise_m);
        let p = self.feet[leg];
        let rise = if self.swings[leg].is_none() {
            self.walking_rise()
        } else {
            0.0
        };
        let inside = |o: f64| self.ws.stands(leg, [p[0], p[1], p[2] + o], rise);
        if inside(offset) {
            return offset;
        }
        if !inside(0.0) {
            return 0.0;
        }
        let lo = super::largest_passing(1.0, 10, |m| inside(m * offset));
        lo * offset
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::GaitConfig;
    use hexapod_types::{JOINTS, MotionCommand, feet_flags, phase};

    const WEIGHT_N: f64 = 22.0;

    fn gait(cfg: GaitConfig) -> Gait {
        Gait::new(&RobotDescription::phantomx(), cfg).expect("gait")
    }

    fn walk(v: [f64; 2]) -> MotionCommand {
        MotionCommand {
            velocity_m_s: v,
            ..MotionCommand::default()
        }
    }

    /// The loads a level floor gives the feet standing in `out` (the expected shares of the
    /// weight), with `holes` carrying nothing.
    fn level_floor(out: &hexapod_types::FootTargets, holes: &[usize]) -> [Option<f64>; LEGS] {
        let standing: [bool; LEGS] = std::array::from_fn(|l| out.phase[l] == phase::STANCE);
        let xy = out.feet_m.map(|p| [p[0], p[1]]);
        let on: [bool; LEGS] = std::array::from_fn(|l| standing[l] && !holes.contains(&l));
        // too few feet standing to carry the body: it falls, and nothing reads a load
        let e = expected_forces(&xy, &on, WEIGHT_N).unwrap_or([0.0; LEGS]);
        std::array::from_fn(|l| Some(e[l]))
    }

    #[test]
    fn the_expected_forces_balance_the_weight_about_the_centre() {
        let g = gait(GaitConfig::default());
        let xy = g.default_stance().map(|p| [p[0], p[1]]);
        // every support of three to six feet that spans a triangle
        for mask in 0u32..64 {
            let standing: [bool; LEGS] = std::array::from_fn(|l| mask & (1 << l) != 0);
            let Some(f) = expected_forces(&xy, &standing, WEIGHT_N) else {
                assert!(mask.count_ones() < 3, "{mask:06b}: no forces");
                continue;
            };
            let sum: f64 = f.iter().sum();
            let mx: f64 = (0..LEGS).map(|l| f[l] * xy[l][0]).sum();
            let my: f64 = (0..LEGS).map(|l| f[l] * xy[l][1]).sum();
            // a support the centre is outside of cannot balance with pushes only
            let inside = crate::support_margin_m(
                &(0..LEGS)
                    .filter(|l| standing[*l])
                    .map(|l| xy[l])
                    .collect::<Vec<_>>(),
                [0.0, 0.0],
            ) > 0.0;
            if inside && f.iter().all(|v| *v > 0.0 || !standing.iter().any(|s| *s)) {
                assert!((sum - WEIGHT_N).abs() < 1e-9, "{mask:06b}: {sum}");
                assert!(mx.abs() < 1e-9 && my.abs() < 1e-9, "{mask:06b}: {mx} {my}");
            }
            for l in 0..LEGS {
                assert!(f[l] >= 0.0, "{mask:06b}: a pull");
                if !standing[l] {
                    assert_eq!(f[l], 0.0);
                }
            }
        }
        let all = [true; LEGS];
        let f = expected_forces(&xy, &all, WEIGHT_N).expect("six feet");
        // the PhantomX's stance is symmetric left to right
        for (a, b) in [(0, 3), (1, 4), (2, 5)] {
            assert!((f[a] - f[b]).abs() < 1e-9, "{f:?}");
        }
    }

    #[test]
    fn the_loads_of_a_vertical_push_read_as_that_push_on_every_leg_and_pose() {
        let desc = RobotDescription::phantomx();
        let chain = KinematicChain::new(&desc);
        let stall = GroundConfig::default().stall_torque_nm;
        let g = gait(GaitConfig::default());
        for leg in 0..LEGS {
            for (dr, dz) in [(0.0, 0.0), (-0.03, 0.02), (0.03, -0.02), (0.02, 0.02)] {
                let d = g.default_stance()[leg];
                let r = d[0].hypot(d[1]);
                let k = (r + dr) / r;
                let p = [d[0] * k, d[1] * k, -g.height_m() + dz];
                let Some(q) = g.angles(leg, p) else { continue };
                let mut s = ServoStates {
                    online: [1; JOINTS],
                    torque_enabled: [1; JOINTS],
                    ..ServoStates::default()
                };
                for (j, a) in q.iter().enumerate() {
                    s.present_ticks[3 * leg + j] = desc.angle_to_tick(leg, j, *a).round() as u16;
                }
                let angles: [f64; 3] = std::array::from_fn(|j| {
                    desc.tick_to_angle(leg, j, f64::from(s.present_ticks[3 * leg + j]))
                });
                let (_, jac) = chain.leg_points_and_foot_jacobian(leg, angles);
                for push in [0.0, 0.5, 2.0, 3.6, 8.0] {
                    // the motor holds against the ground's push: minus J^T F, in register units
                    for (j, column) in jac.iter().enumerate() {
                        let motor = -column[2] * push * desc.direction(leg, j);
                        s.load[3 * leg + j] = (motor / stall * LOAD_FULL_SCALE).round() as i16;
                    }
                    let f = foot_forces(&chain, &desc, &s, stall)[leg].expect("a live leg");
                    // a register count is 1.5 mN m: a few mN at the foot
                    assert!((f - push).abs() < 0.05, "leg {leg}, {push} N: read {f}");
                }
                for (what, mut bad) in [("offline", s), ("limp", s)] {
                    if what == "offline" {
                        bad.online[3 * leg + 1] = 0;
                    } else {
                        bad.torque_enabled[3 * leg + 2] = 0;
                    }
                    assert_eq!(foot_forces(&chain, &desc, &bad, stall)[leg], None, "{what}");
                }
            }
        }
    }

    /// Walks `periods` at `v` on a level floor but for `holes` (no load ever), `seen` called
    /// after every step. Returns the gait and, per period, the published targets.
    fn walk_with_holes(
        cfg: GaitConfig,
        v: [f64; 2],
        holes: &[usize],
        periods: usize,
        mut seen: impl FnMut(&Gait),
    ) -> (Gait, Vec<hexapod_types::FootTargets>) {
        let mut g = gait(cfg);
        let mut outs = Vec::new();
        let mut last: Option<hexapod_types::FootTargets> = None;
        for _ in 0..periods {
            if let Some(out) = &last {
                g.set_foot_forces(level_floor(out, holes));
            }
            let out = g.step(&walk(v), None);
            seen(&g);
            outs.push(out);
            last = Some(out);
        }
        (g, outs)
    }

    #[test]
    fn on_a_level_floor_every_foot_stands_on_the_plane() {
        // 8 directions at the slowest and fastest walks, at the default and a high rate
        for rate in [50.0, 200.0] {
            for speed in [0.02, 0.12] {
                for k in 0..8 {
                    let a = std::f64::consts::FRAC_PI_4 * f64::from(k);
                    let v = [speed * a.cos(), speed * a.sin()];
                    level_floor_walk(GaitConfig::at_rate(rate), v, (4.0 * rate) as usize);
                }
            }
        }
    }

    fn level_floor_walk(cfg: GaitConfig, v: [f64; 2], periods: usize) {
        {
            let rate = cfg.rate_hz;
            let (g, outs) = walk_with_holes(cfg, v, &[], periods, |_| {});
            let v = (v, rate);
            assert_eq!(g.stats().reaching_periods, 0, "{v:?}");
            assert_eq!(g.stats().ground_missed, 0, "{v:?}");
            for out in &outs {
                assert_eq!(out.flags & feet_flags::REACHING, 0);
            }
            assert!(
                g.ground_offsets_m().iter().all(|o| o.abs() < 1e-12),
                "{v:?}"
            );
        }
    }

    #[test]
    fn a_foot_that_finds_no_ground_reaches_down_to_its_limit_and_stands_there() {
        for rate in [50.0, 200.0] {
            no_ground_under(rate);
        }
    }

    fn no_ground_under(rate: f64) {
        let mut cfg = GaitConfig::at_rate(rate);
        // a reach that ends within one stance
        cfg.ground.max_reach_m = 0.008;
        let gr = cfg.ground;
        for leg in 0..LEGS {
            let periods = (5.0 * rate) as usize;
            let mut offsets = Vec::with_capacity(periods);
            let (g, outs) =
                walk_with_holes(cfg.clone(), [0.05, 0.0], &[leg], periods, |g: &Gait| {
                    offsets.push(*g.ground_offsets_m())
                });
            assert!(g.stats().reaching_periods > 0, "leg {leg}: never reached");
            assert!(g.stats().ground_missed > 0, "leg {leg}: never gave up");
            let mut deepest: f64 = 0.0;
            for (k, out) in outs.iter().enumerate() {
                // below the plane the others stand on (the mean of the standing feet's depth
                // relative to the body, the plane being level here)
                let others: Vec<f64> = (0..LEGS)
                    .filter(|l| *l != leg && out.phase[*l] == phase::STANCE)
                    .map(|l| out.feet_m[l][2])
                    .collect();
                let plane = others.iter().sum::<f64>() / others.len() as f64;
                if out.phase[leg] == phase::STANCE {
                    deepest = deepest.max(plane - out.feet_m[leg][2]);
                }
                assert!(
                    offsets[k][leg] >= -gr.max_reach_m - 1e-12,
                    "leg {leg}, period {k}: {} m below the plane",
                    -offsets[k][leg]
                );
                assert!(
                    g.workspace().contains(leg, out.feet_m[leg]),
                    "leg {leg}, period {k}: outside the workspace"
                );
            }
            // reached most of the way (the body sinks towards a foot in a hole by its share
            // of the plane, so the foot ends less than the whole reach below the others)
            assert!(deepest > 0.5 * gr.max_reach_m, "leg {leg}: {deepest} m");
        }
    }

    #[test]
    fn a_foot_stops_reaching_once_it_carries_its_share() {
        let cfg = GaitConfig::default();
        let rate = cfg.rate_hz;
        let mut g = gait(cfg);
        let leg = 0;
        let mut last: Option<hexapod_types::FootTargets> = None;
        let (mut run, mut longest) = (0u32, 0u32);
        let mut after: Vec<f64> = Vec::new();
        for _ in 0..400 {
            if let Some(out) = &last {
                // the hole is 1 cm deep: the foot carries its share 1 cm below the others
                let mut f = level_floor(out, &[]);
                let others: Vec<f64> = (1..LEGS)
                    .filter(|l| out.phase[*l] == phase::STANCE)
                    .map(|l| out.feet_m[l][2])
                    .collect();
                let plane = others.iter().sum::<f64>() / others.len() as f64;
                if out.phase[leg] == phase::STANCE && out.feet_m[leg][2] > plane - 0.01 {
                    f[leg] = Some(0.0);
                }
                g.set_foot_forces(f);
            }
            // balancing without an IMU reading: the floor estimate holds the plane the feet
            // stand on instead of relaxing it to level, so the depths below the others stay as
            // this test's ground makes them (a tilting body would change them)
            let cmd = MotionCommand {
                mode: hexapod_types::GaitMode::BalanceWalk as u8,
                ..walk([0.05, 0.0])
            };
            let out = g.step(&cmd, None);
            if g.reaching()[leg] {
                run += 1;
                longest = longest.max(run);
            } else {
                if run > 0 && out.phase[leg] == phase::STANCE {
                    // where it stopped: about 1 cm below the others
                    let others: Vec<f64> = (1..LEGS)
                        .filter(|l| out.phase[*l] == phase::STANCE)
                        .map(|l| out.feet_m[l][2])
                        .collect();
                    let plane = others.iter().sum::<f64>() / others.len() as f64;
                    after.push(plane - out.feet_m[leg][2]);
                }
                run = 0;
            }
            last = Some(out);
        }
        assert!(longest > 0, "never reached");
        assert_eq!(g.stats().ground_missed, 0, "it found the ground every time");
        // 1 cm at the reach speed, less what the body sank towards it meanwhile
        let speed = GroundConfig::default().reach_speed_m_s;
        assert!(
            f64::from(longest) <= (0.01 / speed * rate).ceil() + 2.0,
            "{longest} periods for 1 cm"
        );
        assert!(!after.is_empty(), "never stopped on the ground");
        // about 1 cm below the others: they move as they land at the plane's prediction and the
        // body follows, so their mean is the hole's reference only to a few millimetres
        for d in &after {
            assert!((0.006..0.013).contains(d), "stopped {d} m below the others");
        }
    }

    #[test]
    fn a_leg_is_moving_when_a_joint_turns_faster_than_the_limit() {
        let desc = RobotDescription::phantomx();
        let before = ServoStates {
            present_ticks: [512; JOINTS],
            ..ServoStates::default()
        };
        let dt = 0.02;
        // 1.5 rad/s for 20 ms is 0.03 rad, 10.3 ticks
        let limit = 1.5;
        let ticks = limit * dt / desc.rad_per_tick();
        for i in 0..JOINTS {
            for (by, moving) in [(ticks.floor(), false), (ticks.ceil(), true)] {
                for sign in [1.0, -1.0] {
                    let mut now = before;
                    now.present_ticks[i] = (512.0 + sign * by) as u16;
                    let want: [bool; LEGS] = std::array::from_fn(|l| moving && l == i / 3);
                    assert_eq!(
                        legs_moving(&desc, &before, &now, dt, limit),
                        want,
                        "{i} {by}"
                    );
                }
            }
        }
        let mut now = before;
        now.present_ticks[0] = 900;
        assert_eq!(legs_moving(&desc, &before, &now, 0.0, limit), [false; LEGS]);
    }

    /// Periods from the first landing of `leg` to its first reach, its leg reported moving
    /// (or not) all the while.
    fn landing_to_reach(rate: f64, leg: usize, moving: bool) -> usize {
        let mut g = gait(GaitConfig::at_rate(rate));
        let mut last: Option<hexapod_types::FootTargets> = None;
        let mut landed = None;
        for k in 0..(8.0 * rate) as usize {
            if let Some(out) = &last {
                g.set_foot_forces(level_floor(out, &[leg]));
                let mut m = [false; LEGS];
                m[leg] = moving;
                g.set_legs_moving(m);
            }
            let out = g.step(&walk([0.05, 0.0]), None);
            if let Some(prev) = &last
                && prev.phase[leg] == phase::SWING
                && out.phase[leg] == phase::STANCE
                && landed.is_none()
            {
                landed = Some(k);
            }
            if g.reaching()[leg] {
                return k - landed.expect("a reach after a landing");
            }
            last = Some(out);
        }
        panic!("leg {leg} never reached");
    }

    #[test]
    fn a_landed_foot_is_judged_once_its_leg_is_still_or_the_wait_is_over() {
        let cfg = GroundConfig::default();
        // the times are the configuration's at every rate
        for rate in [50.0, 100.0, 200.0] {
            let periods = |s: f64| (s * rate).round() as usize;
            let (settle, confirm, wait) = (
                periods(cfg.settle_s),
                periods(cfg.confirm_s),
                periods(cfg.still_wait_s),
            );
            for leg in 0..LEGS {
                let still = landing_to_reach(rate, leg, false);
                let moving = landing_to_reach(rate, leg, true);
                assert_eq!(still, settle + confirm, "{rate} Hz, leg {leg}, still");
                assert_eq!(
                    moving,
                    settle + wait + confirm,
                    "{rate} Hz, leg {leg}, moving"
                );
            }
        }
    }

    #[test]
    fn loads_that_carry_no_body_are_not_a_reading() {
        // a bus that reads no load register: every foot 0 N
        let mut g = gait(GaitConfig::default());
        for _ in 0..300 {
            g.set_foot_forces([Some(0.0); LEGS]);
            g.step(&walk([0.05, 0.0]), None);
        }
        assert_eq!(g.stats().reaching_periods, 0);
        assert!(g.ground_offsets_m().iter().all(|o| *o == 0.0));
        // no servo states at all
        let mut g = gait(GaitConfig::default());
        for _ in 0..300 {
            g.step(&walk([0.05, 0.0]), None);
        }
        assert_eq!(g.stats().reaching_periods, 0);
    }

    #[test]
    fn switched_off_the_feet_stand_on_the_plane_whatever_they_feel() {
        let mut cfg = GaitConfig::default();
        cfg.ground.enabled = false;
        let (g, outs) = walk_with_holes(cfg, [0.05, 0.0], &[0, 4], 250, |_| {});
        assert_eq!(g.stats().reaching_periods, 0);
        for (k, out) in outs.iter().enumerate() {
            for leg in 0..LEGS {
                if out.phase[leg] == phase::STANCE {
                    let plane = -out.body_height_m;
                    assert!(
                        (out.feet_m[leg][2] - plane).abs() < 1e-9,
                        "period {k}, leg {leg}: {} off the plane",
                        out.feet_m[leg][2] - plane
                    );
                }
            }
        }
        assert!(g.ground_offsets_m().iter().all(|o| *o == 0.0));
    }

    #[test]
    fn the_slope_of_the_feet_becomes_the_floor_estimate_without_moving_a_foot() {
        let mut g = gait(GaitConfig::default());
        for _ in 0..5 {
            g.step(&MotionCommand::default(), None);
        }
        // the ground under the feet as if the floor rose by 0.1 rad towards +y (roll)
        for leg in 0..LEGS {
            g.ground.offset_m[leg] = 0.1f64.tan() * g.feet[leg][1];
        }
        let before = g.feet.map(|p| [p[0], p[1], p[2]]);
        let wanted: [f64; LEGS] = std::array::from_fn(|l| before[l][2] + g.ground.offset_m[l]);
        let out = g.follow_ground([false; LEGS]);
        for leg in 0..LEGS {
            assert!(
                (out[leg][2] - wanted[leg]).abs() < 1e-9,
                "leg {leg}: {} against {}",
                out[leg][2],
                wanted[leg]
            );
        }
        assert!((g.floor[0] - 0.1).abs() < 1e-9, "roll {}", g.floor[0]);
        assert!(g.ground.offset_m.iter().all(|o| o.abs() < 1e-9));
    }
}
