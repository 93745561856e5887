//! Leg kinematics as the plant needs them: joint angles to the leg's points in the body frame
//! (forward, every model sample), and a foot position to joint angles (inverse, only for the
//! default stance at start and on reset).
//!
//! Forward kinematics is `hexapod_types::chain::KinematicChain`, the robot's chain of rigid
//! transforms built from the description, which is *not* the controller's model: the IK solves
//! the thesis's closed-form equations, and the plant must not share them, or a sign or offset
//! error in the IK would move the simulated robot exactly as the controller believes and never
//! show up in a simulation.
//!
//! For the same reason the inverse is not the IK's either: [`LegKinematics::solve`] is a small
//! damped Gauss-Newton search over the chain's own forward kinematics (a numerical Jacobian,
//! starting from the servos' centres), run once per leg when the plant stands up. It is slow
//! compared with a closed form (tens of chain evaluations per leg) but it runs only at start and
//! reset, and it needs nothing but the chain. A standing pose written in ticks into the
//! description was the other choice; it would be one more contract fact to keep in step with the
//! stance table by hand.

use hexapod_types::RobotDescription;
use hexapod_types::chain::KinematicChain;
use nalgebra::{Matrix3, Vector3};

/// The points of one leg in the body frame: coxa joint, femur joint, tibia joint, foot.
pub type LegPoints = [[f64; 3]; 4];

/// Forward and inverse kinematics of the six legs.
#[derive(Debug, Clone)]
pub struct LegKinematics {
    chain: KinematicChain,
}

/// How close the numeric inverse gets the foot to its target, metres.
pub const SOLVE_TOLERANCE_M: f64 = 1e-9;

impl LegKinematics {
    /// Kinematics of the robot `desc`.
    pub fn new(desc: &RobotDescription) -> Self {
        Self {
            chain: KinematicChain::new(desc),
        }
    }

    /// The foot of `leg` (0..6) in the body frame for joint angles relative to the servo centres.
    pub fn foot_body(&self, leg: usize, angles_rad: [f64; 3]) -> [f64; 3] {
        self.chain.foot_body(leg, angles_rad)
    }

    /// The points of [`Self::points_body`] and the foot's Jacobian in the body frame (column `j`:
    /// metres per radian of joint `j`), from one evaluation of the chain.
    pub fn points_and_foot_jacobian(
        &self,
        leg: usize,
        angles_rad: [f64; 3],
    ) -> (LegPoints, [[f64; 3]; 3]) {
        self.chain.leg_points_and_foot_jacobian(leg, angles_rad)
    }

    /// Coxa joint, femur joint, tibia joint and foot of `leg` (0..6) in the body frame.
    pub fn points_body(&self, leg: usize, angles_rad: [f64; 3]) -> LegPoints {
        self.chain.leg_points_body(leg, angles_rad)
    }

    /// Joint angles that put the foot of `leg` (0..6) at `foot_body_m` (or as close as the leg
    /// reaches), found from the servos' centres by damped Gauss-Newton on the chain. Non-finite
    /// targets give the centres.
    pub fn solve(&self, leg: usize, foot_body_m: [f64; 3]) -> [f64; 3] {
        let mut a = Vector3::zeros();
        if !foot_body_m.iter().all(|v| v.is_finite()) {
            return a.into();
        }
        let target = Vector3::from(foot_body_m);
        let fk = |a: &Vector3<f64>| Vector3::from(self.chain.foot_body(leg, (*a).into()));
        const H: f64 = 1e-7;
        // Damping keeps a step bounded near a stretched-out (singular) leg.
        const LAMBDA: f64 = 1e-6;
        for _ in 0..100 {
            let p = fk(&a);
            let err = target - p;
            if err.norm() < SOLVE_TOLERANCE_M {
                break;
            }
            let mut jac = Matrix3::zeros();
            for j in 0..3 {
                let mut b = a;
                b[j] += H;
                jac.set_column(j, &((fk(&b) - p) / H));
            }
            let jt = jac.transpose();
            let Some(inv) = (jt * jac + Matrix3::identity() * LAMBDA).try_inverse() else {
                break;
            };
            let step = inv * jt * err;
            // at most ~20 degrees per joint and iteration: no jump to the other knee solution
            let scale = (0.35 / step.amax()).min(1.0);
            a += step * scale;
        }
        a.into()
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
    fn the_numeric_inverse_undoes_forward_and_points_end_at_the_foot() {
        let d = RobotDescription::phantomx();
        let k = LegKinematics::new(&d);
        for leg in 0..LEGS {
            for a in [
                [0.2, -0.5, 0.8],
                [-0.4, 0.3, 0.2],
                [0.0, -0.9, 1.2],
                [0.5, 0.6, -0.3],
            ] {
                let p = k.foot_body(leg, a);
                let b = k.solve(leg, p);
                let q = k.foot_body(leg, b);
                for j in 0..3 {
                    assert!((a[j] - b[j]).abs() < 1e-6, "leg {leg}: {a:?} vs {b:?}");
                    assert!((p[j] - q[j]).abs() < 1e-8, "leg {leg}: {p:?} vs {q:?}");
                }
                let pts = k.points_body(leg, a);
                for i in 0..3 {
                    assert!((pts[3][i] - p[i]).abs() < 1e-12);
                }
            }
        }
    }

    #[test]
    fn an_unreachable_or_bad_target_gives_a_finite_answer() {
        let d = RobotDescription::phantomx();
        let k = LegKinematics::new(&d);
        let far = k.solve(0, [3.0, 3.0, -1.0]);
        assert!(far.iter().all(|v| v.is_finite()), "{far:?}");
        assert_eq!(k.solve(0, [f64::NAN, 0.0, 0.0]), [0.0; 3]);
    }
}
