//! Forward kinematics for drawing the legs: joint angles (or servo ticks) to the four points of
//! each leg in the body frame.
//!
//! The geometry is shared-types' kinematic chain ([`hexapod_types::chain::KinematicChain`]: the
//! robot description's mounts, segment lengths and joint directions as a chain of rigid
//! transforms), the same model the sim-plant moves and the IK is tested against, so the 3D view
//! shows what the servos were told, not what the IK's own equations believe. This module adds
//! the tick-to-angle step through the robot description and the all-legs shape the Foxglove
//! scene and the recorder's plots use.

use hexapod_types::RobotDescription;
use hexapod_types::chain::KinematicChain;
use hexapod_types::messages::{JOINTS, LEGS};

/// The points of one leg in the body frame: coxa joint, femur joint, tibia joint, foot (metres).
pub type LegPoints = [[f64; 3]; 4];

/// Forward kinematics of all six legs.
#[derive(Debug, Clone)]
pub struct LegModel {
    desc: RobotDescription,
    chain: KinematicChain,
}

impl LegModel {
    /// The model of `desc`'s legs.
    pub fn new(desc: &RobotDescription) -> Self {
        Self {
            desc: desc.clone(),
            chain: KinematicChain::new(desc),
        }
    }

    /// The robot description this model draws.
    pub fn description(&self) -> &RobotDescription {
        &self.desc
    }

    /// The four points of `leg` (0..6; a larger index draws the last leg) in the body frame for
    /// joint angles relative to the servo centres.
    pub fn leg_points_body(&self, leg: usize, angles_rad: [f64; 3]) -> LegPoints {
        self.chain.leg_points_body(leg.min(LEGS - 1), angles_rad)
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

    /// The points the 3D view drew before it moved to the shared chain (computed by the IK's
    /// forward kinematics, `hexapod_ik::Kinematics::leg_points_body`, for these angles): the
    /// switch must not move a drawn joint by more than a nanometre.
    #[test]
    fn the_view_draws_what_it_drew_with_the_iks_model() {
        #[rustfmt::skip]
        const BEFORE: [LegPoints; 12] = [
            [[0.12, 0.06, 0.0], [0.166877930349828, 0.0847277100863924, 0.0], [0.2232788152537519, 0.11447869781371922, 0.017024068588406816], [0.2863826983787056, 0.1477654601685161, -0.09522071474911609]],
            [[0.0, 0.1, 0.0], [0.015662570953051, 0.15063283392365712, 0.0], [0.034506893964546995, 0.21155140727313423, 0.017024068588406816], [0.05559078225658315, 0.2797098863348143, -0.09522071474911609]],
            [[-0.12, 0.06, 0.0], [-0.1447277100863924, 0.10687793034982801, 0.0], [-0.17447869781371922, 0.1632788152537519, 0.017024068588406816], [-0.2077654601685161, 0.2263826983787056, -0.09522071474911609]],
            [[0.12, -0.06, 0.0], [0.1447277100863924, -0.10687793034982801, 0.0], [0.17447869781371925, -0.16327881525375187, 0.017024068588406816], [0.20776546016851613, -0.22638269837870562, -0.09522071474911609]],
            [[0.0, -0.1, 0.0], [-0.015662570953050993, -0.15063283392365712, 0.0], [-0.03450689396454698, -0.21155140727313423, 0.017024068588406816], [-0.05559078225658312, -0.2797098863348143, -0.09522071474911609]],
            [[-0.12, -0.06, 0.0], [-0.166877930349828, -0.0847277100863924, 0.0], [-0.22327881525375187, -0.11447869781371925, 0.017024068588406816], [-0.2863826983787056, -0.14776546016851613, -0.09522071474911609]],
            [[0.12, 0.06, 0.0], [0.13992419058159253, 0.10911238774146885, 0.0], [0.15650121643164472, 0.14997413907907536, -0.04910722443378685], [0.1744041359147207, 0.19410416884146114, -0.17328864795257828]],
            [[0.0, 0.1, 0.0], [-0.020639172142358473, 0.1488162326821529, 0.0], [-0.037811066213861926, 0.18943158153460957, -0.04910722443378685], [-0.056356433743289296, 0.23329550060307652, -0.17328864795257828]],
            [[-0.12, 0.06, 0.0], [-0.16911238774146883, 0.07992419058159252, 0.0], [-0.20997413907907536, 0.09650121643164472, -0.04910722443378685], [-0.25410416884146114, 0.1144041359147207, -0.17328864795257828]],
            [[0.12, -0.06, 0.0], [0.16911238774146883, -0.07992419058159252, 0.0], [0.20997413907907536, -0.0965012164316447, -0.04910722443378685], [0.25410416884146114, -0.11440413591472069, -0.17328864795257828]],
            [[0.0, -0.1, 0.0], [0.02063917214235848, -0.1488162326821529, 0.0], [0.03781106621386194, -0.18943158153460957, -0.04910722443378685], [0.05635643374328931, -0.23329550060307652, -0.17328864795257828]],
            [[-0.12, -0.06, 0.0], [-0.13992419058159253, -0.10911238774146885, 0.0], [-0.15650121643164472, -0.14997413907907536, -0.04910722443378685], [-0.1744041359147207, -0.19410416884146114, -0.17328864795257828]],
        ];
        let m = LegModel::new(&RobotDescription::phantomx());
        for (i, q) in [[0.3, -0.5, 0.7], [-0.4, 0.6, -0.2]]
            .into_iter()
            .enumerate()
        {
            for leg in 0..LEGS {
                let now = m.leg_points_body(leg, q);
                for (p, (a, b)) in now.iter().zip(&BEFORE[i * LEGS + leg]).enumerate() {
                    assert!(
                        close(*a, *b, 1e-9),
                        "leg {leg} point {p} at {q:?}: {a:?} vs {b:?}"
                    );
                }
            }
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
        // The description's tick-to-angle step and the chain's own tick path agree on the feet.
        ticks[7] = 430;
        ticks[17] = 700;
        let chain = KinematicChain::new(&d);
        for (leg, (a, b)) in m
            .from_ticks(&ticks)
            .iter()
            .zip(chain.feet_from_ticks(&ticks))
            .enumerate()
        {
            assert!(close(a[3], b, 1e-12), "leg {leg}: {:?} vs {b:?}", a[3]);
        }
    }

    #[test]
    fn an_index_past_the_last_leg_draws_the_last_leg() {
        let m = LegModel::new(&RobotDescription::phantomx());
        assert_eq!(
            m.leg_points_body(9, [0.1; 3]),
            m.leg_points_body(5, [0.1; 3])
        );
    }
}
