//! Leg geometry without limits: frame changes, forward kinematics and the thesis's closed-form
//! inverse kinematics (section 3.5, equations 3.2 to 3.10).
//!
//! This file knows nothing about ticks or servo limits; [`crate::ik`] adds those. It is the IK's
//! own view of the robot, kept apart from the IK's state (last good solution, smoothing). Its
//! forward kinematics serves the IK's own unit tests; everything else (the plant, the recorder's
//! 3D view, the IK's workspace and property tests) uses the independent
//! [`hexapod_types::chain::KinematicChain`], and `tests/workspace.rs` checks that the two agree.
//!
//! Frames:
//! - body: x forward, y left, z up, origin at the body centre in the plane of the femur joints;
//! - leg: origin on the coxa axis at the femur joint's height, x outward along the mount yaw, y to
//!   the left of x, z up;
//! - the thesis's IK frame (used only inside [`Kinematics::planar_ik`] and its comments): y outward,
//!   z down, and so (right-handed) x along our leg-frame y. Converted here, at the edge.
//!
//! Joint angles are relative to the servo's centre (tick 512), in radians, with the thesis's signs
//! (that is what [`hexapod_types::RobotDescription::angle_to_tick`] expects):
//! - coxa: the thesis's `gamma = -atan2(x1, y1)`, which in our leg frame is minus the foot's
//!   bearing: a positive coxa angle turns the leg clockwise seen from above;
//! - femur and tibia: `gamma_femur - 150 deg` and `gamma_tibia - 150 deg` of equations 3.9 and
//!   3.10; a positive angle moves the foot down (the thesis's +z).

use hexapod_types::{LEGS, RobotDescription};

/// Segment lengths and offsets of one leg (thesis Table 3.4), in metres and radians.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegGeometry {
    /// Coxa axis to femur axis, metres.
    pub coxa_m: f64,
    /// Femur axis to tibia axis, metres.
    pub femur_m: f64,
    /// Tibia axis to the foot, metres.
    pub tibia_m: f64,
    /// offset_Femur of equation 3.9, radians.
    pub femur_offset_rad: f64,
    /// offset_Tibia of equation 3.10, radians.
    pub tibia_offset_rad: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Mount {
    x_m: f64,
    y_m: f64,
    cos_yaw: f64,
    sin_yaw: f64,
}

/// The legs' geometry and frames, from a robot description.
#[derive(Debug, Clone, PartialEq)]
pub struct Kinematics {
    geometry: LegGeometry,
    mounts: [Mount; LEGS],
}

impl Kinematics {
    /// The kinematics of the robot `desc` describes (validated, so six legs).
    pub fn new(desc: &RobotDescription) -> Self {
        let g = &desc.geometry;
        let geometry = LegGeometry {
            coxa_m: g.coxa_m,
            femur_m: g.femur_m,
            tibia_m: g.tibia_m,
            femur_offset_rad: g.femur_offset_deg.to_radians(),
            tibia_offset_rad: g.tibia_offset_deg.to_radians(),
        };
        let mounts = core::array::from_fn(|leg| {
            let ([x_m, y_m], yaw) = desc.mount(leg);
            Mount {
                x_m,
                y_m,
                cos_yaw: yaw.cos(),
                sin_yaw: yaw.sin(),
            }
        });
        Self { geometry, mounts }
    }

    /// The segment lengths and offsets.
    pub fn geometry(&self) -> &LegGeometry {
        &self.geometry
    }

    /// A body-frame point in `leg`'s frame. Panics if `leg >= 6` (an index, not data).
    pub fn body_to_leg(&self, leg: usize, p_body: [f64; 3]) -> [f64; 3] {
        let m = &self.mounts[leg];
        self.body_vector_to_leg(leg, [p_body[0] - m.x_m, p_body[1] - m.y_m, p_body[2]])
    }

    /// A body-frame vector (a direction, a velocity: no translation) in `leg`'s frame. Panics if
    /// `leg >= 6`.
    pub fn body_vector_to_leg(&self, leg: usize, v_body: [f64; 3]) -> [f64; 3] {
        let m = &self.mounts[leg];
        [
            m.cos_yaw * v_body[0] + m.sin_yaw * v_body[1],
            -m.sin_yaw * v_body[0] + m.cos_yaw * v_body[1],
            v_body[2],
        ]
    }

    /// The coxa axis of `leg` in the body frame `(x, y)`, metres. Panics if `leg >= 6`.
    pub fn mount_m(&self, leg: usize) -> [f64; 2] {
        let m = &self.mounts[leg];
        [m.x_m, m.y_m]
    }

    /// A point of `leg`'s frame in the body frame. Panics if `leg >= 6`.
    pub fn leg_to_body(&self, leg: usize, p_leg: [f64; 3]) -> [f64; 3] {
        let m = &self.mounts[leg];
        [
            m.x_m + m.cos_yaw * p_leg[0] - m.sin_yaw * p_leg[1],
            m.y_m + m.sin_yaw * p_leg[0] + m.cos_yaw * p_leg[1],
            p_leg[2],
        ]
    }

    /// The femur-tibia plane's forward kinematics: `[xi, h]` of the foot from the femur joint,
    /// `xi` outward along the leg's bearing, `h` up, for femur and tibia angles (radians).
    pub fn planar_fk(&self, femur_rad: f64, tibia_rad: f64) -> [f64; 2] {
        self.planar_points(femur_rad, tibia_rad)[1]
    }

    /// Knee and foot in the femur-tibia plane (see [`Kinematics::planar_fk`]).
    fn planar_points(&self, femur_rad: f64, tibia_rad: f64) -> [[f64; 2]; 2] {
        let g = &self.geometry;
        // Elevation of the femur above the horizontal: eq. 3.9 solved for alpha2 - alpha.
        let phi = -femur_rad - g.femur_offset_rad;
        // Interior angle at the knee: the arccos term of eq. 3.10.
        let beta = g.tibia_offset_rad - tibia_rad;
        let knee = [g.femur_m * phi.cos(), g.femur_m * phi.sin()];
        let foot = [
            knee[0] - g.tibia_m * (phi + beta).cos(),
            knee[1] - g.tibia_m * (phi + beta).sin(),
        ];
        [knee, foot]
    }

    /// The thesis's femur and tibia equations (3.5 to 3.10) in the femur-tibia plane, without
    /// limits: `[femur, tibia]` angles (radians) that put the foot at `[xi, h]` from the femur
    /// joint, or `None` when the point is out of the segments' reach (or not finite).
    pub fn planar_ik(&self, xi_m: f64, h_m: f64) -> Option<[f64; 2]> {
        let g = &self.geometry;
        let (f, t) = (g.femur_m, g.tibia_m);
        // Thesis notation: L1 along the leg from the femur joint, z1 down.
        let l1 = xi_m;
        let z1 = -h_m;
        let l2 = l1.hypot(z1); // eq. 3.6
        const TOL: f64 = 1e-12;
        if !l2.is_finite() || l2 < TOL || l2 > f + t + TOL || l2 < (f - t).abs() - TOL {
            return None;
        }
        let alpha = z1.atan2(l1); // eq. 3.7
        let alpha2 = ((f * f + l2 * l2 - t * t) / (2.0 * f * l2))
            .clamp(-1.0, 1.0)
            .acos(); // eq. 3.8
        let beta = ((t * t + f * f - l2 * l2) / (2.0 * t * f))
            .clamp(-1.0, 1.0)
            .acos();
        let femur = wrap_pi(alpha - alpha2 - g.femur_offset_rad); // eq. 3.9 minus 150 deg
        let tibia = g.tibia_offset_rad - beta; // eq. 3.10 minus 150 deg
        Some([femur, tibia])
    }

    /// The thesis's IK in `leg`'s frame without limits: `[coxa, femur, tibia]` (radians), or
    /// `None` when the point is out of reach, on the coxa axis (no bearing) or not finite.
    pub fn ik_leg_frame(&self, p_leg: [f64; 3]) -> Option<[f64; 3]> {
        let r = p_leg[0].hypot(p_leg[1]);
        // `r` is NaN for NaN input: the comparison is written so that NaN returns too.
        if r.is_nan() || r <= 1e-12 || !r.is_finite() || !p_leg[2].is_finite() {
            return None;
        }
        let coxa = coxa_from_bearing(p_leg[1].atan2(p_leg[0])); // eqs. 3.2, 3.3
        let [femur, tibia] = self.planar_ik(r - self.geometry.coxa_m, p_leg[2])?; // eq. 3.5
        Some([coxa, femur, tibia])
    }

    /// The foot in `leg`'s frame for joint angles (radians, relative to the servo centres).
    /// The same for every leg: the frame carries the mounting.
    pub fn fk_leg_frame(&self, _leg: usize, angles_rad: [f64; 3]) -> [f64; 3] {
        self.leg_points_leg_frame(angles_rad)[3]
    }

    /// The foot in the body frame for joint angles. Panics if `leg >= 6`.
    pub fn fk_body(&self, leg: usize, angles_rad: [f64; 3]) -> [f64; 3] {
        self.leg_to_body(leg, self.fk_leg_frame(leg, angles_rad))
    }

    /// Coxa joint, femur joint, tibia joint and foot in the leg frame.
    pub fn leg_points_leg_frame(&self, angles_rad: [f64; 3]) -> [[f64; 3]; 4] {
        let bearing = bearing_from_coxa(angles_rad[0]);
        let (s, c) = bearing.sin_cos();
        let coxa = self.geometry.coxa_m;
        let [knee, foot] = self.planar_points(angles_rad[1], angles_rad[2]);
        let out = |radial: f64, h: f64| [radial * c, radial * s, h];
        [
            [0.0, 0.0, 0.0],
            out(coxa, 0.0),
            out(coxa + knee[0], knee[1]),
            out(coxa + foot[0], foot[1]),
        ]
    }

    /// Coxa joint, femur joint, tibia joint and foot in the body frame, for drawing and collision
    /// checks. Panics if `leg >= 6`.
    pub fn leg_points_body(&self, leg: usize, angles_rad: [f64; 3]) -> [[f64; 3]; 4] {
        self.leg_points_leg_frame(angles_rad)
            .map(|p| self.leg_to_body(leg, p))
    }
}

/// The coxa angle that points the leg at `bearing_rad` (eq. 3.2: `gamma = -atan2(x1, y1)` with the
/// thesis's x1 along our leg-frame y and y1 along our x).
pub fn coxa_from_bearing(bearing_rad: f64) -> f64 {
    -bearing_rad
}

/// The bearing (counter-clockwise from the leg frame's x, seen from above) of a coxa angle.
pub fn bearing_from_coxa(coxa_rad: f64) -> f64 {
    -coxa_rad
}

/// `a` wrapped into `(-pi, pi]`.
pub fn wrap_pi(a: f64) -> f64 {
    use core::f64::consts::{PI, TAU};
    let w = a - TAU * ((a + PI) / TAU).floor();
    // floor puts exactly -pi at -pi; the interval is half-open the other way.
    if w <= -PI { w + TAU } else { w }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kin() -> Kinematics {
        Kinematics::new(&RobotDescription::phantomx())
    }

    fn close(a: [f64; 3], b: [f64; 3], tol: f64) -> bool {
        a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol)
    }

    #[test]
    fn frames_round_trip_and_point_outward() {
        let k = kin();
        for leg in 0..LEGS {
            let p = [0.31, -0.07, -0.05];
            let back = k.leg_to_body(leg, k.body_to_leg(leg, p));
            assert!(close(back, p, 1e-12), "leg {leg}: {back:?}");
            // A vector turns like a point but does not move with the mount.
            let [mx, my] = k.mount_m(leg);
            let v = k.body_vector_to_leg(leg, [p[0] - mx, p[1] - my, p[2]]);
            assert!(close(v, k.body_to_leg(leg, p), 1e-12), "leg {leg}: {v:?}");
        }
        // LM points along body +y; RM along -y; LF at 45 degrees.
        let lm = k.leg_to_body(1, [0.1, 0.0, -0.02]);
        assert!(close(lm, [0.0, 0.2, -0.02], 1e-12), "{lm:?}");
        let rm = k.leg_to_body(4, [0.1, 0.02, 0.0]);
        assert!(close(rm, [0.02, -0.2, 0.0], 1e-12), "{rm:?}");
        let lf = k.leg_to_body(0, [2f64.sqrt() * 0.1, 0.0, 0.0]);
        assert!(close(lf, [0.22, 0.16, 0.0], 1e-12), "{lf:?}");
    }

    /// Thesis section 3.5: all servos at 150 degrees put the foot at 209.4 mm out and 111.4 mm
    /// below the coxa axis (CAD). Table 3.4's rounded constants land within a fraction of a mm.
    #[test]
    fn centred_servos_put_the_foot_where_the_cad_model_says() {
        let foot = kin().fk_leg_frame(1, [0.0; 3]);
        assert!(close(foot, [0.2094, 0.0, -0.1114], 0.0005), "{foot:?}");
    }

    #[test]
    fn positive_coxa_turns_clockwise_from_above_and_positive_femur_lowers_the_foot() {
        let k = kin();
        let turned = k.fk_leg_frame(0, [0.2, 0.0, 0.0]);
        assert!(turned[1] < -0.03, "{turned:?}");
        let lowered = k.fk_leg_frame(0, [0.0, 0.2, 0.0]);
        assert!(lowered[2] < -0.1114 - 0.005, "{lowered:?}");
        let tibia_down = k.fk_leg_frame(0, [0.0, 0.0, 0.2]);
        assert!(tibia_down[2] < -0.1114 - 0.005, "{tibia_down:?}");
    }

    #[test]
    fn planar_ik_inverts_planar_fk_on_the_thesis_branch() {
        let k = kin();
        for femur_deg in (-90..=90).step_by(15) {
            for tibia_deg in (-30..=120).step_by(15) {
                let (f, t) = (
                    f64::from(femur_deg).to_radians(),
                    f64::from(tibia_deg).to_radians(),
                );
                let [xi, h] = k.planar_fk(f, t);
                let [f2, t2] = k.planar_ik(xi, h).expect("reachable by construction");
                assert!(
                    (f2 - f).abs() < 1e-9 && (t2 - t).abs() < 1e-9,
                    "{femur_deg} {tibia_deg}: {f2} {t2}"
                );
            }
        }
    }

    #[test]
    fn unreachable_or_undefined_points_have_no_unlimited_solution() {
        let k = kin();
        assert_eq!(k.planar_ik(0.3, 0.0), None);
        assert_eq!(k.planar_ik(0.01, 0.0), None);
        assert_eq!(k.planar_ik(f64::NAN, 0.0), None);
        assert_eq!(k.ik_leg_frame([0.0, 0.0, -0.1]), None);
        assert_eq!(k.ik_leg_frame([f64::INFINITY, 0.0, -0.1]), None);
    }

    #[test]
    fn leg_points_form_the_segments() {
        let k = kin();
        let g = *k.geometry();
        let q = [0.3, -0.4, 0.5];
        let pts = k.leg_points_body(2, q);
        let dist = |a: [f64; 3], b: [f64; 3]| {
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
        };
        assert!((dist(pts[0], pts[1]) - g.coxa_m).abs() < 1e-12);
        assert!((dist(pts[1], pts[2]) - g.femur_m).abs() < 1e-12);
        assert!((dist(pts[2], pts[3]) - g.tibia_m).abs() < 1e-12);
        assert!(close(pts[3], k.fk_body(2, q), 1e-12));
        assert!(close(pts[0], [-0.12, 0.06, 0.0], 1e-12));
    }

    #[test]
    fn wrap_pi_is_half_open() {
        use core::f64::consts::PI;
        assert!((wrap_pi(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_pi(-PI) - PI).abs() < 1e-12);
        assert!((wrap_pi(0.5) - 0.5).abs() < 1e-15);
        assert!((wrap_pi(-0.5 - 4.0 * PI) + 0.5).abs() < 1e-12);
    }
}
