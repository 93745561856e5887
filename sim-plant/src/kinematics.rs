//! Leg kinematics as the plant needs them: joint angles to the leg's points in the body frame
//! (forward), and the default stance to joint angles (inverse, only at start and on reset).
//!
//! The stack's kinematics library is `hexapod_ik`; until it is in the tree this is a private copy
//! of the same conventions (thesis equations 3.2-3.10 turned into the z-up leg frame of the
//! robot description), so the plant can be switched to `hexapod_ik` without changing its callers.
//! Conventions: angles relative to the servo centre (tick 512); coxa positive turns the leg
//! counter-clockwise seen from above; femur and tibia positive move the foot down (thesis: "increasing
//! gamma_Femur and gamma_Tibia makes p1 move in positive z", its z pointing down). At 0/0/0 the foot
//! is 209.4 mm out and 111.4 mm below the coxa axis.

use hexapod_types::{LEGS, RobotDescription};

/// The points of one leg in the body frame: coxa joint, femur joint, tibia joint, foot.
pub type LegPoints = [[f64; 3]; 4];

#[derive(Debug, Clone, Copy)]
struct Mount {
    x: f64,
    y: f64,
    cos_yaw: f64,
    sin_yaw: f64,
}

/// Forward and inverse kinematics of the six legs.
#[derive(Debug, Clone)]
pub struct LegKinematics {
    coxa: f64,
    femur: f64,
    tibia: f64,
    femur_offset: f64,
    tibia_offset: f64,
    mounts: [Mount; LEGS],
}

impl LegKinematics {
    /// Kinematics of the robot `desc`.
    pub fn new(desc: &RobotDescription) -> Self {
        let g = &desc.geometry;
        let mounts = core::array::from_fn(|leg| {
            let ([x, y], yaw) = desc.mount(leg);
            Mount {
                x,
                y,
                cos_yaw: yaw.cos(),
                sin_yaw: yaw.sin(),
            }
        });
        Self {
            coxa: g.coxa_m,
            femur: g.femur_m,
            tibia: g.tibia_m,
            femur_offset: g.femur_offset_deg.to_radians(),
            tibia_offset: g.tibia_offset_deg.to_radians(),
            mounts,
        }
    }

    fn leg_to_body(&self, leg: usize, p: [f64; 3]) -> [f64; 3] {
        let m = &self.mounts[leg];
        [
            m.x + m.cos_yaw * p[0] - m.sin_yaw * p[1],
            m.y + m.sin_yaw * p[0] + m.cos_yaw * p[1],
            p[2],
        ]
    }

    fn body_to_leg(&self, leg: usize, p: [f64; 3]) -> [f64; 3] {
        let m = &self.mounts[leg];
        let (dx, dy) = (p[0] - m.x, p[1] - m.y);
        [
            m.cos_yaw * dx + m.sin_yaw * dy,
            -m.sin_yaw * dx + m.cos_yaw * dy,
            p[2],
        ]
    }

    /// Radii and heights (in the leg's vertical plane) of femur joint, tibia joint and foot.
    fn planar(&self, angles_rad: [f64; 3]) -> [(f64, f64); 3] {
        let femur_elev = -(angles_rad[1] + self.femur_offset);
        let knee = self.tibia_offset - angles_rad[2];
        let tibia_elev = femur_elev - (core::f64::consts::PI - knee);
        let r1 = self.coxa;
        let r2 = r1 + self.femur * femur_elev.cos();
        let z2 = self.femur * femur_elev.sin();
        let r3 = r2 + self.tibia * tibia_elev.cos();
        let z3 = z2 + self.tibia * tibia_elev.sin();
        [(r1, 0.0), (r2, z2), (r3, z3)]
    }

    /// The foot of `leg` in the body frame for joint angles relative to the servo centres.
    pub fn foot_body(&self, leg: usize, angles_rad: [f64; 3]) -> [f64; 3] {
        let (r, z) = self.planar(angles_rad)[2];
        let (s, c) = angles_rad[0].sin_cos();
        self.leg_to_body(leg, [r * c, r * s, z])
    }

    /// Coxa joint, femur joint, tibia joint and foot of `leg` in the body frame.
    pub fn points_body(&self, leg: usize, angles_rad: [f64; 3]) -> LegPoints {
        let [(r1, z1), (r2, z2), (r3, z3)] = self.planar(angles_rad);
        let (s, c) = angles_rad[0].sin_cos();
        let m = &self.mounts[leg];
        [
            [m.x, m.y, 0.0],
            self.leg_to_body(leg, [r1 * c, r1 * s, z1]),
            self.leg_to_body(leg, [r2 * c, r2 * s, z2]),
            self.leg_to_body(leg, [r3 * c, r3 * s, z3]),
        ]
    }

    /// Joint angles that put the foot of `leg` at `foot_body_m` (body frame); an unreachable
    /// point is moved to the nearest reachable distance on the same line from the femur joint.
    pub fn solve(&mut self, leg: usize, foot_body_m: [f64; 3]) -> [f64; 3] {
        let [x, y, z] = self.body_to_leg(leg, foot_body_m);
        let coxa = y.atan2(x);
        let l1 = x.hypot(y) - self.coxa;
        let reach_min = (self.tibia - self.femur).abs() + 1e-9;
        let reach_max = self.femur + self.tibia - 1e-9;
        let l2 = l1.hypot(z).clamp(reach_min, reach_max);
        let alpha = (-z).atan2(l1);
        let (f, t) = (self.femur, self.tibia);
        let alpha2 = ((f * f + l2 * l2 - t * t) / (2.0 * f * l2))
            .clamp(-1.0, 1.0)
            .acos();
        let knee = ((t * t + f * f - l2 * l2) / (2.0 * t * f))
            .clamp(-1.0, 1.0)
            .acos();
        [
            coxa,
            alpha - alpha2 - self.femur_offset,
            self.tibia_offset - knee,
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centred_servos_put_the_foot_where_the_thesis_measured_it() {
        let d = RobotDescription::phantomx();
        let k = LegKinematics::new(&d);
        // LM points along +y: 209.4 mm out from its mount, 111.4 mm below.
        let p = k.foot_body(1, [0.0; 3]);
        assert!((p[0] - 0.0).abs() < 1e-3, "{p:?}");
        assert!((p[1] - (0.100 + 0.2094)).abs() < 1e-3, "{p:?}");
        assert!((p[2] + 0.1114).abs() < 1e-3, "{p:?}");
    }

    #[test]
    fn inverse_undoes_forward_and_feet_go_down_with_positive_femur_and_tibia() {
        let d = RobotDescription::phantomx();
        let mut k = LegKinematics::new(&d);
        for leg in 0..LEGS {
            let a = [0.2, -0.5, 0.8];
            let p = k.foot_body(leg, a);
            let b = k.solve(leg, p);
            for j in 0..3 {
                assert!((a[j] - b[j]).abs() < 1e-9, "leg {leg}: {a:?} vs {b:?}");
            }
            let down = k.foot_body(leg, [0.2, -0.4, 0.8]);
            assert!(down[2] < p[2]);
            let down = k.foot_body(leg, [0.2, -0.5, 0.9]);
            assert!(down[2] < p[2]);
            let pts = k.points_body(leg, a);
            assert_eq!(pts[3], p);
        }
    }
}
