//! Forward kinematics for drawing the legs: joint angles (or servo ticks) to the four points of
//! each leg in the body frame.
//!
//! The recorder only draws, so it needs the points, not the IK. This is the thesis's leg model
//! (section 3.5, equations 3.5-3.10 read backwards) in the contract's z-up leg frame: with every
//! servo at its centre tick the foot is at (0.2094, 0, -0.1114) m in the leg frame, the CAD value
//! the thesis measured. It is kept beside `hexapod_ik::Kinematics` so the recorder keeps drawing
//! if the two disagree; a test pins that they agree.

use hexapod_types::RobotDescription;
use hexapod_types::messages::{JOINTS, LEGS};

/// The points of one leg in the body frame: coxa joint, femur joint, tibia joint, foot (metres).
pub type LegPoints = [[f64; 3]; 4];

/// Forward kinematics of all six legs.
#[derive(Debug, Clone)]
pub struct LegModel {
    desc: RobotDescription,
}

impl LegModel {
    /// The model of `desc`'s legs.
    pub fn new(desc: &RobotDescription) -> Self {
        Self { desc: desc.clone() }
    }

    /// The robot description this model draws.
    pub fn description(&self) -> &RobotDescription {
        &self.desc
    }

    /// The four points of `leg` in the body frame for joint angles relative to the servo centres.
    pub fn leg_points_body(&self, leg: usize, angles_rad: [f64; 3]) -> LegPoints {
        let g = &self.desc.geometry;
        let [q_coxa, q_femur, q_tibia] = angles_rad;
        // Thesis eq. 3.9: gamma_femur = 150 - (alpha2 - alpha + offset); the femur's elevation
        // above the leg's horizontal is therefore -(q_femur + offset).
        let femur_elev = -(q_femur + g.femur_offset_deg.to_radians());
        // Eq. 3.10: the inner angle between femur and tibia is offset_tibia - q_tibia.
        let inner = g.tibia_offset_deg.to_radians() - q_tibia;
        let tibia_elev = femur_elev - (core::f64::consts::PI - inner);
        let (s, c) = q_coxa.sin_cos();
        let radial = |r: f64, z: f64| [r * c, r * s, z];
        let p0 = [0.0, 0.0, 0.0];
        let p1 = radial(g.coxa_m, 0.0);
        let r2 = g.coxa_m + g.femur_m * femur_elev.cos();
        let z2 = g.femur_m * femur_elev.sin();
        let p2 = radial(r2, z2);
        let p3 = radial(
            r2 + g.tibia_m * tibia_elev.cos(),
            z2 + g.tibia_m * tibia_elev.sin(),
        );
        let ([mx, my], yaw) = self.desc.mount(leg);
        let (sy, cy) = yaw.sin_cos();
        [p0, p1, p2, p3].map(|[x, y, z]| [mx + cy * x - sy * y, my + sy * x + cy * y, z])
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
