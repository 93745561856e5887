//! The safety rules every control tick must keep, checked from the messages alone (DESIGN.md:
//! "no leg kicks, folds, collisions or out-of-workspace targets under any stick input").
//!
//! Written against the robot description, not against the gait's own workspace code, so a bug
//! in the gait's region cannot hide itself: a foot must lie inside its leg's depth range, between
//! the inner and outer radius the description gives at its depth, and inside the description's
//! bearing interval around the mount yaw; side neighbours' feet keep the description's margin
//! along the body; the lift rules of the thesis (at most three legs in the air, never two side
//! neighbours, never both front or both rear legs) hold, or on five legs (a leg parked for a
//! fault) at most two legs swing besides the parked one, never a pair those rules forbid, and
//! the body's centre stays inside the feet standing; the IK solved every leg exactly; the
//! body did not fall; and from one tick to the next no joint target jumps further than the
//! servo model's saturation speed can carry it in one period (a kick).

use hexapod_types::{BodyTruth, FootTargets, JointTargets, LEGS, RobotDescription, phase};

/// Pairs of legs that must never be in the air together: side neighbours LF-LM, LM-LR, RF-RM,
/// RM-RR, both front LF-RF, both rear LR-RR.
pub const NOT_TOGETHER: [(usize, usize); 6] = [(0, 1), (1, 2), (3, 4), (4, 5), (0, 3), (2, 5)];

/// Side neighbours `(front, rear)` whose feet keep the description's margin along body x.
pub const SIDE_NEIGHBOURS: [(usize, usize); 4] = [(0, 1), (1, 2), (3, 4), (4, 5)];

/// Float dust allowed on the region's edges (a foot placed exactly on the boundary), metres or
/// radians.
pub const EDGE_EPS: f64 = 1e-9;

/// The rules, built once from a robot description.
#[derive(Debug, Clone)]
pub struct Checker {
    desc: RobotDescription,
    depth_range: (f64, f64),
    bearing: (f64, f64),
}

impl Checker {
    /// The rules for `desc`.
    pub fn new(desc: &RobotDescription) -> Self {
        let rows = &desc.workspace.rows;
        let depth_range = (
            rows.first().map_or(0.0, |r| r[0]),
            rows.last().map_or(0.0, |r| r[0]),
        );
        Self {
            desc: desc.clone(),
            depth_range,
            bearing: desc.bearing_limits_rad(),
        }
    }

    /// `(depth, radius, bearing)` of a body-frame foot position around `leg`'s coxa axis.
    pub fn polar(&self, leg: usize, p: [f64; 3]) -> (f64, f64, f64) {
        let (m, yaw) = self.desc.mount(leg);
        let (dx, dy) = (p[0] - m[0], p[1] - m[1]);
        let (s, c) = yaw.sin_cos();
        let lx = dx * c + dy * s;
        let ly = -dx * s + dy * c;
        (-p[2], lx.hypot(ly), ly.atan2(lx))
    }

    /// Why foot `p` of `leg` is outside the description's workspace, if it is.
    pub fn outside_workspace(&self, leg: usize, p: [f64; 3]) -> Option<String> {
        if !p.iter().all(|v| v.is_finite()) {
            return Some(format!("non-finite foot {p:?}"));
        }
        let (depth, r, b) = self.polar(leg, p);
        let (d_lo, d_hi) = self.depth_range;
        if depth < d_lo - EDGE_EPS || depth > d_hi + EDGE_EPS {
            return Some(format!("depth {depth:.4} m outside {d_lo:.3}..{d_hi:.3} m"));
        }
        let (inner, outer) = self.desc.workspace_at(depth);
        if r < inner - EDGE_EPS || r > outer + EDGE_EPS {
            return Some(format!(
                "radius {r:.4} m outside {inner:.4}..{outer:.4} m at depth {depth:.4} m"
            ));
        }
        let (b_lo, b_hi) = self.bearing;
        if b < b_lo - EDGE_EPS || b > b_hi + EDGE_EPS {
            return Some(format!(
                "bearing {:.2} deg outside {:.1}..{:.1} deg",
                b.to_degrees(),
                b_lo.to_degrees(),
                b_hi.to_degrees()
            ));
        }
        None
    }

    /// The most a joint target may move in one control period, rad: the servo model's
    /// saturation speed (what an AX-12A can follow) times the period.
    pub fn joint_step_limit_rad(&self, period_s: f64) -> f64 {
        self.desc.servo.model.saturation_deg_s.to_radians() * period_s
    }

    /// Whether any joint target jumped further than the servos can follow from `prev` to `cur`
    /// (a kick); the largest step as text.
    pub fn check_step(
        &self,
        prev: &JointTargets,
        cur: &JointTargets,
        period_s: f64,
    ) -> Result<(), String> {
        let limit = self.joint_step_limit_rad(period_s);
        let (i, step) = prev
            .angles_rad
            .iter()
            .zip(&cur.angles_rad)
            .map(|(a, b)| (b - a).abs())
            .enumerate()
            .fold((0, 0.0f64), |m, (i, d)| if d > m.1 { (i, d) } else { m });
        if step > limit + EDGE_EPS || !step.is_finite() {
            return Err(format!(
                "{} target jumped {:.2} deg in one period (the servo follows {:.2} deg)",
                self.desc.joint_label(i),
                step.to_degrees(),
                limit.to_degrees()
            ));
        }
        Ok(())
    }

    /// Every rule for one tick; the first broken one as text.
    pub fn check(
        &self,
        feet: &FootTargets,
        joints: &JointTargets,
        truth: &BodyTruth,
    ) -> Result<(), String> {
        if truth.fallen != 0 {
            return Err("the body fell".into());
        }
        let air: Vec<usize> = (0..LEGS)
            .filter(|l| feet.phase[*l] == phase::SWING)
            .collect();
        if feet.parked_leg != 0 {
            self.check_five_legs(feet, &air)?;
            return self.check_places(feet, joints);
        }
        if air.len() > 3 {
            return Err(format!("{} legs in the air: {air:?}", air.len()));
        }
        self.check_pairs(&air, None)?;
        self.check_places(feet, joints)
    }

    /// No two legs of [`NOT_TOGETHER`] in the air, but for pairs with `except` (the parked leg).
    fn check_pairs(&self, air: &[usize], except: Option<usize>) -> Result<(), String> {
        for (a, b) in NOT_TOGETHER {
            if Some(a) != except && Some(b) != except && air.contains(&a) && air.contains(&b) {
                return Err(format!(
                    "{} and {} in the air together",
                    self.desc.legs[a].name, self.desc.legs[b].name
                ));
            }
        }
        Ok(())
    }

    /// On five legs (a leg parked for a fault): the parked leg up, at most two other legs in
    /// the air and never two the six-legged rules keep apart (side neighbours, both front or
    /// both rear legs), and the body's centre inside the standing feet: inside one of the
    /// triangles of three of them (the convex hull is their union), found here without the
    /// gait's polygon.
    fn check_five_legs(&self, feet: &FootTargets, air: &[usize]) -> Result<(), String> {
        let parked = usize::from(feet.parked_leg) - 1;
        if parked >= LEGS || !air.contains(&parked) {
            return Err(format!("parked leg {} is not up", feet.parked_leg));
        }
        if air.len() > 3 {
            return Err(format!("on five legs, {air:?} in the air"));
        }
        self.check_pairs(air, Some(parked))
            .map_err(|e| format!("on five legs, {e}"))?;
        let down: Vec<[f64; 2]> = (0..LEGS)
            .filter(|l| !air.contains(l))
            .map(|l| [feet.feet_m[l][0], feet.feet_m[l][1]])
            .collect();
        let inside = |a: [f64; 2], b: [f64; 2], c: [f64; 2]| {
            let side = |p: [f64; 2], q: [f64; 2]| p[0] * q[1] - p[1] * q[0];
            let (ab, bc, ca) = (
                side([b[0] - a[0], b[1] - a[1]], [-a[0], -a[1]]),
                side([c[0] - b[0], c[1] - b[1]], [-b[0], -b[1]]),
                side([a[0] - c[0], a[1] - c[1]], [-c[0], -c[1]]),
            );
            (ab > 0.0 && bc > 0.0 && ca > 0.0) || (ab < 0.0 && bc < 0.0 && ca < 0.0)
        };
        let n = down.len();
        let held = (0..n)
            .any(|i| (i + 1..n).any(|j| (j + 1..n).any(|k| inside(down[i], down[j], down[k]))));
        if !held {
            return Err(format!(
                "on five legs with {air:?} up, the body's centre is outside the feet standing"
            ));
        }
        Ok(())
    }

    /// The workspace, the side neighbours' margin and the IK's status of one tick.
    fn check_places(&self, feet: &FootTargets, joints: &JointTargets) -> Result<(), String> {
        for leg in 0..LEGS {
            if let Some(why) = self.outside_workspace(leg, feet.feet_m[leg]) {
                return Err(format!("{} foot {why}", self.desc.legs[leg].name));
            }
        }
        let margin = self.desc.workspace.neighbour_margin_m;
        for (f, r) in SIDE_NEIGHBOURS {
            let gap = feet.feet_m[f][0] - feet.feet_m[r][0];
            if gap < margin - EDGE_EPS {
                return Err(format!(
                    "{} and {} feet {:.4} m apart along the body (margin {margin} m)",
                    self.desc.legs[f].name, self.desc.legs[r].name, gap
                ));
            }
        }
        if let Some(leg) = joints.leg_status.iter().position(|s| *s != 0) {
            return Err(format!(
                "IK status {} on {} (the target needed correcting)",
                joints.leg_status[leg], self.desc.legs[leg].name
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{ClosedLoop, HarnessConfig};
    use hexapod_types::MotionCommand;

    fn standing() -> (Checker, FootTargets, JointTargets, BodyTruth) {
        let desc = RobotDescription::phantomx();
        let mut lp = ClosedLoop::new(&desc, &HarnessConfig::default()).expect("loop");
        let (f, j, t) = lp.step(&MotionCommand::default());
        (Checker::new(&desc), f, j, t)
    }

    #[test]
    fn the_default_stance_keeps_every_rule() {
        let (c, f, j, t) = standing();
        assert_eq!(c.check(&f, &j, &t), Ok(()));
        assert_eq!(c.check_step(&j, &j, 0.02), Ok(()));
    }

    #[test]
    fn each_broken_rule_is_caught_and_named() {
        let (c, f, j, t) = standing();
        let err = |f: &FootTargets, j: &JointTargets, t: &BodyTruth| {
            c.check(f, j, t).expect_err("a broken rule")
        };
        // a foot pushed out along its leg, past the outer radius
        let mut far = f;
        let (m, yaw) = RobotDescription::phantomx().mount(4);
        far.feet_m[4] = [
            m[0] + 0.30 * yaw.cos(),
            m[1] + 0.30 * yaw.sin(),
            f.feet_m[4][2],
        ];
        assert!(
            err(&far, &j, &t).contains("RM foot radius"),
            "{}",
            err(&far, &j, &t)
        );
        let mut deep = f;
        deep.feet_m[0][2] = -1.0;
        assert!(err(&deep, &j, &t).contains("depth"));
        // a foot swung round past the bearing limit (same radius, 60 degrees off the mount yaw)
        let mut side = f;
        let (m0, yaw0) = RobotDescription::phantomx().mount(1);
        let r = (f.feet_m[1][0] - m0[0]).hypot(f.feet_m[1][1] - m0[1]);
        let b = yaw0 + 60f64.to_radians();
        side.feet_m[1] = [m0[0] + r * b.cos(), m0[1] + r * b.sin(), f.feet_m[1][2]];
        let e = err(&side, &j, &t);
        assert!(e.contains("bearing") || e.contains("apart"), "{e}");
        let air = |legs: &[usize]| {
            let mut g = f;
            for l in legs {
                g.phase[*l] = phase::SWING;
            }
            g
        };
        assert!(err(&air(&[0, 4, 2, 3]), &j, &t).contains("4 legs"));
        assert!(err(&air(&[0, 1]), &j, &t).contains("LF and LM"));
        assert!(err(&air(&[4, 5]), &j, &t).contains("RM and RR"));
        assert!(err(&air(&[0, 3]), &j, &t).contains("LF and RF"));
        assert!(err(&air(&[2, 5]), &j, &t).contains("LR and RR"));
        assert_eq!(
            c.check(&air(&[0, 4, 2]), &j, &t),
            Ok(()),
            "a tripod may lift"
        );
        // on five legs (LF parked): two may swing besides it, never side neighbours, never three
        let five = |legs: &[usize]| {
            let mut g = air(&[0]);
            g.parked_leg = 1;
            for l in legs {
                g.phase[*l] = phase::SWING;
            }
            g
        };
        assert_eq!(
            c.check(&five(&[2, 4]), &j, &t),
            Ok(()),
            "LR and RM may swing with LF parked (LM, RF and RR hold the centre)"
        );
        let e = err(&five(&[1, 2]), &j, &t);
        assert!(e.contains("on five legs, LM and LR"), "{e}");
        let e = err(&five(&[2, 3, 4]), &j, &t);
        assert!(e.contains("on five legs"), "{e}");
        // the parked leg is up for good: its neighbours may swing
        assert_eq!(c.check_pairs(&[0, 1], Some(0)), Ok(()));
        assert!(c.check_pairs(&[0, 1], None).is_err());
        let mut bad_ik = j;
        bad_ik.leg_status[2] = hexapod_types::leg_status::CLAMPED;
        assert!(err(&f, &bad_ik, &t).contains("LR"));
        let mut fell = t;
        fell.fallen = 1;
        assert!(err(&f, &j, &fell).contains("fell"));
        let mut kick = j;
        kick.angles_rad[7] += c.joint_step_limit_rad(0.02) * 1.5;
        let e = c.check_step(&j, &kick, 0.02).expect_err("a kick");
        assert!(e.contains("LR femur"), "{e}");
        let mut fast = j;
        fast.angles_rad[7] += c.joint_step_limit_rad(0.02) * 0.9;
        assert_eq!(c.check_step(&j, &fast, 0.02), Ok(()));
    }
}
