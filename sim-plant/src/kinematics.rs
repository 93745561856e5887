//! Leg kinematics as the plant needs them: joint angles to the leg's points in the body frame
//! (forward), and the default stance to joint angles (inverse, only at start and on reset).
//!
//! The stack has one kinematics library, `hexapod_ik`; the plant uses its `Kinematics` (forward)
//! and `Ik::solve_leg` (inverse) so that the simulated robot and the controller agree on every
//! convention (angles relative to tick 512, thesis signs: coxa positive turns the leg clockwise
//! seen from above, femur and tibia positive move the foot down). This file is only the adapter,
//! so the rest of the plant does not depend on the IK's types.

use hexapod_types::RobotDescription;

/// The points of one leg in the body frame: coxa joint, femur joint, tibia joint, foot.
pub type LegPoints = [[f64; 3]; 4];

/// Forward and inverse kinematics of the six legs.
#[derive(Debug, Clone)]
pub struct LegKinematics {
    fk: hexapod_ik::Kinematics,
    ik: hexapod_ik::Ik,
}

impl LegKinematics {
    /// Kinematics of the robot `desc`.
    pub fn new(desc: &RobotDescription) -> Self {
        Self {
            fk: hexapod_ik::Kinematics::new(desc),
            ik: hexapod_ik::Ik::new(desc, hexapod_ik::IkOptions::default()),
        }
    }

    /// The foot of `leg` (0..6) in the body frame for joint angles relative to the servo centres.
    pub fn foot_body(&self, leg: usize, angles_rad: [f64; 3]) -> [f64; 3] {
        self.fk.fk_body(leg, angles_rad)
    }

    /// Coxa joint, femur joint, tibia joint and foot of `leg` (0..6) in the body frame.
    pub fn points_body(&self, leg: usize, angles_rad: [f64; 3]) -> LegPoints {
        self.fk.leg_points_body(leg, angles_rad)
    }

    /// Joint angles that put the foot of `leg` (0..6) at `foot_body_m`, as the IK solves them
    /// (inside the servos' tick limits).
    pub fn solve(&mut self, leg: usize, foot_body_m: [f64; 3]) -> [f64; 3] {
        self.ik.solve_leg(leg, foot_body_m).angles_rad
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hexapod_types::LEGS;

    #[test]
    fn centred_servos_put_the_foot_where_the_thesis_measured_it() {
        let d = RobotDescription::phantomx();
        let k = LegKinematics::new(&d);
        // LM points along +y: 209.4 mm out from its mount, 111.4 mm below.
        let p = k.foot_body(1, [0.0; 3]);
        assert!(p[0].abs() < 1e-3, "{p:?}");
        assert!((p[1] - (0.100 + 0.2094)).abs() < 1e-3, "{p:?}");
        assert!((p[2] + 0.1114).abs() < 1e-3, "{p:?}");
    }

    #[test]
    fn inverse_undoes_forward_and_points_end_at_the_foot() {
        let d = RobotDescription::phantomx();
        let mut k = LegKinematics::new(&d);
        for leg in 0..LEGS {
            let a = [0.2, -0.5, 0.8];
            let p = k.foot_body(leg, a);
            let b = k.solve(leg, p);
            for j in 0..3 {
                assert!((a[j] - b[j]).abs() < 1e-6, "leg {leg}: {a:?} vs {b:?}");
            }
            let pts = k.points_body(leg, a);
            for i in 0..3 {
                assert!((pts[3][i] - p[i]).abs() < 1e-12);
            }
        }
    }
}
