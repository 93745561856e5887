//! The robot's kinematic chain: forward kinematics as a chain of rigid transforms, built from the
//! robot description alone.
//!
//! It exists so that the plant (the simulated robot), the recorder's 3D view and the IK's tests
//! share one model of the robot that is *not* the controller's own: the IK solves the thesis's
//! closed-form equations (section 3.5), and a sign or offset error there must show up against this
//! chain instead of being repeated by it. The chain therefore uses no IK equation: each leg is
//! body -> coxa joint -> femur joint -> tibia joint -> foot, a product of nalgebra isometries made
//! of the mount point and yaw, the segment lengths, the fixed bends (the IK offsets) and one
//! rotation per servo about its own axis.
//!
//! Frames (the description's, see `launch/robots/phantomx-mk2.toml`):
//! - body: x forward, y left, z up, origin at the body centre in the plane of the femur joints;
//! - leg: origin on the coxa axis at the femur joint's height, x outward along the mount yaw, z up;
//! - each joint's link frame (what [`KinematicChain::leg_frames`] returns): origin at the joint,
//!   x along the link that the joint drives, y along the femur and tibia axes (horizontal,
//!   to the left of the leg), z completing a right-handed frame.
//!
//! Angles are the contract's joint angles ([`crate::JointTargets::angles_rad`]): relative to each
//! servo's centre tick, with the same sign on both sides of the robot. A servo turns about its own
//! axis by `direction * angle` (`direction` of the description's side, the sign
//! [`RobotDescription::angle_to_tick`] applies); the right side's femur and tibia servos are
//! mounted mirrored, so their own axes point the other way and the two signs cancel in the leg.
//! The chain keeps both so that a servo's rotation reads as what the servo does.

use nalgebra::{Isometry3, Point3, Translation3, Unit, UnitQuaternion, Vector3};

use crate::messages::LEGS;
use crate::robot::RobotDescription;

/// One revolute joint: where it sits on its parent link and how its servo turns.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Joint {
    /// From the parent's link frame to this joint's frame at the servo's centre tick (the link's
    /// length along the parent's x and the fixed bend of the bracket).
    rest: Isometry3<f64>,
    /// The axis the servo turns about when its tick grows, in this joint's frame.
    servo_axis: Unit<Vector3<f64>>,
    /// `+1` or `-1`: the servo's rotation per unit of contract angle.
    direction: f64,
}

impl Joint {
    /// This joint's link frame with its servo turned `servo_rad` from the centre tick.
    fn frame(&self, parent: &Isometry3<f64>, servo_rad: f64) -> Isometry3<f64> {
        let turn = UnitQuaternion::from_axis_angle(&self.servo_axis, servo_rad);
        parent * self.rest * Isometry3::from_parts(Translation3::identity(), turn)
    }
}

/// One leg: its mount on the body, three joints and the foot's place on the tibia.
#[derive(Debug, Clone, Copy, PartialEq)]
struct LegChain {
    /// Body frame to leg frame (mount point and yaw).
    mount: Isometry3<f64>,
    joints: [Joint; 3],
    /// Tibia joint frame to foot.
    foot: Isometry3<f64>,
}

/// The forward kinematics of all six legs, from a robot description.
#[derive(Debug, Clone, PartialEq)]
pub struct KinematicChain {
    legs: [LegChain; LEGS],
    /// The servos' centre tick and radians per tick, to turn ticks into servo rotations.
    center_tick: f64,
    rad_per_tick: f64,
}

impl KinematicChain {
    /// The chain of the robot `desc` describes (validated, so six legs and signs of +-1).
    pub fn new(desc: &RobotDescription) -> Self {
        let g = &desc.geometry;
        let along_x = |m: f64| Translation3::new(m, 0.0, 0.0);
        let bend = |rad: f64| UnitQuaternion::from_axis_angle(&Vector3::y_axis(), rad);
        // A positive contract angle turns the coxa clockwise seen from above (about -z) and moves
        // the femur and tibia down (about the leg's left-pointing y): that is the contract's sign,
        // and a servo with direction -1 is one whose own axis is the opposite one.
        let down = Vector3::y_axis();
        let clockwise = -Vector3::z_axis();
        let legs = core::array::from_fn(|leg| {
            let ([x, y], yaw) = desc.mount(leg);
            let mount = Isometry3::from_parts(
                Translation3::new(x, y, 0.0),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
            );
            let servo_axis = |joint: usize, axis: Unit<Vector3<f64>>| {
                let d = desc.direction(leg, joint);
                (Unit::new_unchecked(axis.into_inner() * d), d)
            };
            let joint = |joint: usize, rest: Isometry3<f64>, axis| {
                let (servo_axis, direction) = servo_axis(joint, axis);
                Joint {
                    rest,
                    servo_axis,
                    direction,
                }
            };
            let joints = [
                joint(0, Isometry3::identity(), clockwise),
                // The femur bracket is bent: at the centre tick the femur (femur joint to tibia
                // joint) points `femur_offset` below the coxa link.
                joint(
                    1,
                    Isometry3::from_parts(along_x(g.coxa_m), bend(g.femur_offset_deg.to_radians())),
                    down,
                ),
                // At the centre tick the tibia makes the interior angle `tibia_offset` with the
                // femur at the knee, so it points `180 deg - tibia_offset` below the femur's line.
                joint(
                    2,
                    Isometry3::from_parts(
                        along_x(g.femur_m),
                        bend(core::f64::consts::PI - g.tibia_offset_deg.to_radians()),
                    ),
                    down,
                ),
            ];
            LegChain {
                mount,
                joints,
                foot: Isometry3::from_parts(along_x(g.tibia_m), UnitQuaternion::identity()),
            }
        });
        Self {
            legs,
            center_tick: f64::from(desc.servo.center_tick),
            rad_per_tick: desc.rad_per_tick(),
        }
    }

    /// The frames of the coxa joint, femur joint, tibia joint and foot in the body frame (see the
    /// module's doc for their axes). Panics if `leg >= 6` (an index, not data).
    pub fn leg_frames(&self, leg: usize, angles_rad: [f64; 3]) -> [Isometry3<f64>; 4] {
        let l = &self.legs[leg];
        self.frames_for_servos(
            leg,
            core::array::from_fn(|j| l.joints[j].direction * angles_rad[j]),
        )
    }

    /// [`KinematicChain::leg_frames`] for the servos' own rotations from their centre ticks.
    fn frames_for_servos(&self, leg: usize, servo_rad: [f64; 3]) -> [Isometry3<f64>; 4] {
        let l = &self.legs[leg];
        let coxa = l.joints[0].frame(&l.mount, servo_rad[0]);
        let femur = l.joints[1].frame(&coxa, servo_rad[1]);
        let tibia = l.joints[2].frame(&femur, servo_rad[2]);
        [coxa, femur, tibia, tibia * l.foot]
    }

    /// The leg's points as [`Self::leg_points_body`] gives them, and the foot's Jacobian: column
    /// `j` is how the foot moves in the body frame per radian of joint angle `j` (metres per
    /// radian), from the same frames, so it costs three cross products instead of three more
    /// chain evaluations (the plant needs it every model sample to turn foot forces into joint
    /// torques).
    pub fn leg_points_and_foot_jacobian(
        &self,
        leg: usize,
        angles_rad: [f64; 3],
    ) -> ([[f64; 3]; 4], [[f64; 3]; 3]) {
        let l = &self.legs[leg];
        let frames = self.leg_frames(leg, angles_rad);
        let foot = frames[3].translation.vector;
        let columns = core::array::from_fn(|j| {
            // A servo turns by `direction * angle` about `servo_axis` = `direction * axis`, which
            // is a turn by `angle` about `axis`; the joint's own turn leaves that axis in place,
            // so the frame's rotation carries it to the body frame.
            let joint = &l.joints[j];
            let axis = frames[j].rotation * (joint.servo_axis.into_inner() * joint.direction);
            axis.cross(&(foot - frames[j].translation.vector)).into()
        });
        (frames.map(|f| f.translation.vector.into()), columns)
    }

    /// Coxa joint, femur joint, tibia joint and foot in the body frame, metres (for drawing and
    /// collision checks). Panics if `leg >= 6`.
    pub fn leg_points_body(&self, leg: usize, angles_rad: [f64; 3]) -> [[f64; 3]; 4] {
        self.leg_frames(leg, angles_rad)
            .map(|f| f.translation.vector.into())
    }

    /// The foot in the body frame, metres. Panics if `leg >= 6`.
    pub fn foot_body(&self, leg: usize, angles_rad: [f64; 3]) -> [f64; 3] {
        self.leg_frames(leg, angles_rad)[3]
            .translation
            .vector
            .into()
    }

    /// The foot in `leg`'s own frame (origin on the coxa axis, x along the mount yaw), metres.
    /// Panics if `leg >= 6`.
    pub fn foot_leg(&self, leg: usize, angles_rad: [f64; 3]) -> [f64; 3] {
        let foot = Point3::from(self.foot_body(leg, angles_rad));
        self.legs[leg]
            .mount
            .inverse_transform_point(&foot)
            .coords
            .into()
    }

    /// A point of `leg`'s frame in the body frame (the mount alone, no joint). Panics if
    /// `leg >= 6`.
    pub fn leg_to_body(&self, leg: usize, p_leg: [f64; 3]) -> [f64; 3] {
        self.legs[leg]
            .mount
            .transform_point(&Point3::from(p_leg))
            .coords
            .into()
    }

    /// The six feet in the body frame for 18 goal or present ticks (`leg * 3 + joint` order).
    ///
    /// Each servo turns about its own axis by its ticks from the centre; the description's
    /// `direction` is not applied here but is part of the axis, so this agrees with
    /// [`RobotDescription::tick_to_angle`] followed by [`KinematicChain::foot_body`] only if the
    /// chain and the description agree on the mirroring (a unit test checks that they do).
    pub fn feet_from_ticks(&self, ticks: &[u16; 18]) -> [[f64; 3]; LEGS] {
        core::array::from_fn(|leg| {
            self.foot_from_ticks(leg, core::array::from_fn(|joint| ticks[leg * 3 + joint]))
        })
    }

    /// One leg's foot in the body frame for its three servos' ticks (coxa, femur, tibia), as
    /// [`KinematicChain::feet_from_ticks`] gives it. Panics if `leg >= 6`.
    pub fn foot_from_ticks(&self, leg: usize, ticks: [u16; 3]) -> [f64; 3] {
        let servo_rad = ticks.map(|t| (f64::from(t) - self.center_tick) * self.rad_per_tick);
        self.frames_for_servos(leg, servo_rad)[3]
            .translation
            .vector
            .into()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn desc() -> RobotDescription {
        RobotDescription::phantomx()
    }

    fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
        (Vector3::from(a) - Vector3::from(b)).norm()
    }

    /// Thesis section 3.5: all servos at 150 degrees (tick 512) put the foot 209.4 mm out and
    /// 111.4 mm below the coxa axis (CAD); Table 3.4's rounded lengths and offsets land within half
    /// a millimetre.
    #[test]
    fn centred_servos_put_every_foot_where_the_cad_model_says() {
        let c = KinematicChain::new(&desc());
        for leg in 0..LEGS {
            let foot = c.foot_leg(leg, [0.0; 3]);
            assert!(
                dist(foot, [0.2094, 0.0, -0.1114]) < 0.0005,
                "leg {leg}: {foot:?}"
            );
        }
    }

    #[test]
    fn the_mount_puts_each_coxa_at_its_mount_point_and_yaw() {
        let d = desc();
        let c = KinematicChain::new(&d);
        for leg in 0..LEGS {
            let ([x, y], yaw) = d.mount(leg);
            let [coxa, femur, ..] = c.leg_points_body(leg, [0.0; 3]);
            assert!(dist(coxa, [x, y, 0.0]) < 1e-12, "leg {leg}: {coxa:?}");
            let out = [
                x + d.geometry.coxa_m * yaw.cos(),
                y + d.geometry.coxa_m * yaw.sin(),
                0.0,
            ];
            assert!(dist(femur, out) < 1e-12, "leg {leg}: {femur:?}");
        }
        // The mount alone: LF's leg-frame x is 45 degrees left of body x.
        let lf = c.leg_to_body(0, [2f64.sqrt() * 0.1, 0.0, -0.02]);
        assert!(dist(lf, [0.22, 0.16, -0.02]) < 1e-12, "{lf:?}");
        for leg in 0..LEGS {
            let q = [0.2, -0.1, 0.3];
            let via_leg = c.leg_to_body(leg, c.foot_leg(leg, q));
            assert!(dist(via_leg, c.foot_body(leg, q)) < 1e-12, "leg {leg}");
        }
        // LM points along body +y and RM along -y, whatever the IK thinks.
        let lm = c.foot_body(1, [0.0; 3]);
        assert!(lm[0].abs() < 1e-12 && lm[1] > 0.3, "{lm:?}");
        let rm = c.foot_body(4, [0.0; 3]);
        assert!(rm[0].abs() < 1e-12 && rm[1] < -0.3, "{rm:?}");
    }

    #[test]
    fn coxa_turns_about_z_clockwise_from_above_for_a_positive_angle() {
        let c = KinematicChain::new(&desc());
        for leg in 0..LEGS {
            let rest = c.foot_leg(leg, [0.0; 3]);
            let turned = c.foot_leg(leg, [0.3, 0.0, 0.0]);
            // Same height and radius: a turn about the vertical coxa axis.
            assert!((turned[2] - rest[2]).abs() < 1e-12, "leg {leg}");
            assert!(
                (turned[0].hypot(turned[1]) - rest[0]).abs() < 1e-12,
                "leg {leg}"
            );
            let bearing = turned[1].atan2(turned[0]);
            assert!(
                (bearing + 0.3).abs() < 1e-12,
                "leg {leg}: bearing {bearing}"
            );
        }
    }

    #[test]
    fn femur_and_tibia_move_the_foot_in_the_legs_vertical_plane_and_down_when_positive() {
        let c = KinematicChain::new(&desc());
        for leg in 0..LEGS {
            for coxa in [-0.5, 0.0, 0.4] {
                let rest = c.foot_leg(leg, [coxa, 0.0, 0.0]);
                for q in [[coxa, 0.2, 0.0], [coxa, 0.0, 0.2]] {
                    let moved = c.foot_leg(leg, q);
                    // The plane through the coxa axis at bearing -coxa holds every position.
                    let across = -moved[0] * (-coxa).sin() + moved[1] * (-coxa).cos();
                    assert!(across.abs() < 1e-12, "leg {leg} {q:?}: {moved:?}");
                    assert!(moved[2] < rest[2] - 0.005, "leg {leg} {q:?}: {moved:?}");
                }
            }
            // Both joints' axes are horizontal and across the leg.
            let frames = c.leg_frames(leg, [0.3, -0.2, 0.4]);
            let mount_y = frames[0].rotation * Vector3::y();
            for f in &frames[1..3] {
                let axis = f.rotation * Vector3::y();
                assert!(axis.z.abs() < 1e-12, "leg {leg}: {axis:?}");
                assert!((axis - mount_y).norm() < 1e-12, "leg {leg}: {axis:?}");
            }
        }
    }

    #[test]
    fn mirrored_servos_turn_the_other_way_for_the_same_tick_offset() {
        let d = desc();
        let c = KinematicChain::new(&d);
        // The same tick on LM and RM: their femurs are mirrored, so the feet differ in height.
        let mut ticks = [512u16; 18];
        ticks[3 + 1] = 600; // LM femur
        ticks[4 * 3 + 1] = 600; // RM femur
        let feet = c.feet_from_ticks(&ticks);
        let centred = c.feet_from_ticks(&[512; 18]);
        assert!(
            feet[1][2] < centred[1][2] - 0.005,
            "LM femur +88 ticks lowers the foot"
        );
        assert!(
            feet[4][2] > centred[4][2] + 0.005,
            "RM femur +88 ticks lifts the foot"
        );
        // And the contract angle is the same motion on both sides.
        let lm = c.foot_leg(1, [0.0, 0.3, 0.0]);
        let rm = c.foot_leg(4, [0.0, 0.3, 0.0]);
        assert!(dist(lm, rm) < 1e-12, "{lm:?} {rm:?}");
    }

    #[test]
    fn the_foot_jacobian_is_the_chains_own_derivative() {
        let c = KinematicChain::new(&desc());
        const H: f64 = 1e-6;
        for leg in 0..LEGS {
            for q in [
                [0.0; 3],
                [0.4, -0.3, 0.5],
                [-0.7, 0.6, -0.2],
                [1.0, 0.9, 1.1],
            ] {
                let (points, jac) = c.leg_points_and_foot_jacobian(leg, q);
                assert_eq!(points, c.leg_points_body(leg, q));
                for (j, column) in jac.iter().enumerate() {
                    let (mut up, mut down) = (q, q);
                    up[j] += H;
                    down[j] -= H;
                    let diff = (Vector3::from(c.foot_body(leg, up))
                        - Vector3::from(c.foot_body(leg, down)))
                        / (2.0 * H);
                    assert!(
                        (diff - Vector3::from(*column)).norm() < 1e-6,
                        "leg {leg} joint {j} at {q:?}: {column:?} against {diff:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn feet_from_ticks_follow_the_description_conversion() {
        let d = desc();
        let c = KinematicChain::new(&d);
        let q = [0.1, -0.2, 0.3];
        let mut ticks = [512u16; 18];
        for joint in 0..3 {
            ticks[5 * 3 + joint] = d.angle_to_tick(5, joint, q[joint]).round() as u16;
        }
        let feet = c.feet_from_ticks(&ticks);
        // One tick is 0.29 deg; the feet are within a tick's motion of the exact angles.
        assert!(dist(feet[5], c.foot_body(5, q)) < 0.002, "{:?}", feet[5]);
        assert!(dist(feet[0], c.foot_body(0, [0.0; 3])) < 1e-12);
        // Any ticks on any leg: the servo's own rotation equals the description's conversion.
        let ticks: [u16; 18] = core::array::from_fn(|i| 200 + 37 * i as u16);
        let feet = c.feet_from_ticks(&ticks);
        for (leg, foot) in feet.iter().enumerate() {
            let angles = core::array::from_fn(|joint| {
                d.tick_to_angle(leg, joint, f64::from(ticks[leg * 3 + joint]))
            });
            assert!(dist(*foot, c.foot_body(leg, angles)) < 1e-12, "leg {leg}");
        }
    }

    proptest! {
        #[test]
        fn links_keep_their_lengths_under_any_angles(
            leg in 0usize..LEGS,
            q in prop::array::uniform3(-3.2f64..3.2),
        ) {
            let d = desc();
            let g = &d.geometry;
            let c = KinematicChain::new(&d);
            let p = c.leg_points_body(leg, q);
            prop_assert!((dist(p[0], p[1]) - g.coxa_m).abs() < 1e-12);
            prop_assert!((dist(p[1], p[2]) - g.femur_m).abs() < 1e-12);
            prop_assert!((dist(p[2], p[3]) - g.tibia_m).abs() < 1e-12);
            // The femur joint stays in the plane of the coxa joint, whatever the coxa does.
            prop_assert!((p[1][2] - p[0][2]).abs() < 1e-12);
            prop_assert!(dist(p[3], c.foot_body(leg, q)) < 1e-15);
        }
    }
}
