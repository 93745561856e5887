//! Forward kinematics for drawing the legs: joint angles (or servo ticks) to the four points of
//! each leg in the body frame.
//!
//! The geometry is `hexapod_ik::Kinematics` (the thesis's leg model, section 3.5, in the z-up leg
//! frame), so the recorder draws exactly what the IK solved; this module adds the tick-to-angle
//! step through the robot description and the all-legs shape the Foxglove scene and plots use.

use hexapod_ik::Kinematics;
use hexapod_types::RobotDescription;
use hexapod_types::messages::{JOINTS, LEGS};

/// The points of one leg in the body frame: coxa joint, femur joint, tibia joint, foot (metres).
pub type LegPoints = [[f64; 3]; 4];

/// Forward kinematics of all six legs.
#[derive(Debug, Clone)]
pub struct LegModel {
    desc: RobotDescription,
    kinematics: Kinematics,
}

impl LegModel {
    /// The model of `desc`'s legs.
    pub fn new(desc: &RobotDescription) -> Self {
        Self {
            desc: desc.clone(),
            kinematics: Kinematics::new(desc),
        }
    }

    /// The robot description this model draws.
    pub fn description(&self) -> &RobotDescription {
        &self.desc
    }

    /// The four points of `leg` (0..6) in the body frame for joint angles relative to the servo
    /// centres.
    pub fn leg_points_body(&self, leg: usize, angles_rad: [f64; 3]) -> LegPoints {
        self.kinematics
            .leg_points_body(leg.min(LEGS - 1), angles_rad)
    }

    /// The points of every leg from 18 joint angles (`leg * 3 + joint`).
    pub fn from_angles(&self, angles_rad: &[f64; JOINTS]) -> [LegPoints; LEGS] {
        core::array::from_fn(|leg| {
            self.leg_points_body(
                leg,
                [
                    angles_rad[leg * 3],
                    angles_rad[leg * 3 + 1],
                    angles_rad[leg * 3 + 2],
                ],
            )
        })
    }

    /// The joint angles of 18 servo ticks.
    pub fn angles_from_ticks(&self, ticks: &[u16; JOINTS]) -> [f64; JOINTS] {
        core::array::from_fn(|i| self.desc.tick_to_angle(i / 3, i % 3, f64::from(ticks[i])))
    }

    /// The points of every leg from 18 servo ticks.
    pub fn from_ticks(&self, ticks: &[u16; JOINTS]) -> [LegPoints; LEGS] {
        self.from_angles(&self.angles_from_ticks(ticks))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: [f64; 3], b: [f64; 3], tol: f64) -> bool {
        a.iter().zip(b).all(|(x, y)| (x - y).abs() < tol)
    }

    #[test]
    fn centred_servos_put_the_foot_at_the_cad_point() {
        let d = RobotDescription::phantomx();
        let m = LegModel::new(&d);
        // RM points straight to the right (mount yaw -90 deg) from (0, -0.1).
        let p = m.leg_points_body(4, [0.0; 3]);
        assert!(close(p[0], [0.0, -0.1, 0.0], 1e-12));
        assert!(close(p[1], [0.0, -0.153, 0.0], 1e-12));
        assert!(
            close(p[3], [0.0, -0.1 - 0.2094, -0.1114], 1e-3),
            "{:?}",
            p[3]
        );
    }

    #[test]
    fn segment_lengths_hold_for_any_angles() {
        let d = RobotDescription::phantomx();
        let m = LegModel::new(&d);
        let dist = |a: [f64; 3], b: [f64; 3]| {
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
        };
        for (i, q) in [[0.3, -0.5, 0.7], [-1.0, 0.2, -0.4], [0.0, 1.0, 1.0]]
            .into_iter()
            .enumerate()
        {
            let p = m.leg_points_body(i, q);
            assert!((dist(p[0], p[1]) - 0.053).abs() < 1e-12);
            assert!((dist(p[1], p[2]) - 0.066).abs() < 1e-12);
            assert!((dist(p[2], p[3]) - 0.133).abs() < 1e-12);
        }
    }

    #[test]
    fn fk_inverts_the_ik() {
        let d = RobotDescription::phantomx();
        let m = LegModel::new(&d);
        let k = Kinematics::new(&d);
        for leg in 0..LEGS {
            let foot_leg = [0.17, 0.04, -0.09];
            let q = k.ik_leg_frame(foot_leg).expect("reachable");
            let foot = m.leg_points_body(leg, q)[3];
            let want = k.leg_to_body(leg, foot_leg);
            assert!(close(foot, want, 1e-9), "{leg}: {foot:?} vs {want:?}");
        }
    }

    #[test]
    fn ticks_convert_through_the_description() {
        let d = RobotDescription::phantomx();
        let m = LegModel::new(&d);
        let mut ticks = [512u16; JOINTS];
        ticks[3 * 3 + 1] = 600;
        let a = m.angles_from_ticks(&ticks);
        assert!((d.angle_to_tick(3, 1, a[10]) - 600.0).abs() < 1e-9);
        assert_eq!(
            m.from_ticks(&[512; JOINTS])[0],
            m.leg_points_body(0, [0.0; 3])
        );
    }
}
