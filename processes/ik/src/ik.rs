//! The IK with limits: body-frame foot targets to joint angles and servo ticks that are always
//! inside the description's hard limits, whatever the input.
//!
//! Per leg: body frame -> leg frame -> bearing (coxa) -> the femur-tibia plane. A target the leg
//! can reach within its servo limits is solved exactly with the thesis's equations (status
//! [`leg_status::OK`]). Any other point with a bearing is moved to the nearest point of that
//! plane the leg can reach within its limits ([`leg_status::PROJECTED`]); NaN, infinite targets
//! and targets behind the coxa axis keep the leg's last good solution ([`leg_status::KEPT_LAST`]).
//! Ticks are rounded and clamped to the hard limits as the very last step; a tick that needed it
//! (only a coxa bearing beyond its limits, on a robot whose limits are narrower than +-90 deg)
//! gives [`leg_status::CLAMPED`], which wins over PROJECTED.
//!
//! The reachable set of the plane is the image of the femur x knee-angle rectangle of the limits
//! (the knee kept on the thesis's branch, interior angle 0..180 deg), cut at the coxa axis (the
//! foot never goes behind it, where the IK would not accept it again). So the nearest reachable
//! point lies on one of four circular arcs (the femur at a limit: the foot circles the knee; the
//! knee angle at a limit: the foot circles the femur joint) or on the cut. Every candidate is
//! closed form, so projection stays exact and cheap.

use core::f64::consts::PI;

use hexapod_types::{FootTargets, JOINTS, JointTargets, LEGS, RobotDescription, leg_status, phase};

use crate::kinematics::{Kinematics, LegGeometry, bearing_from_coxa, coxa_from_bearing, wrap_pi};
use crate::preload::Preload;
use crate::smoothing;

/// Options of the IK.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkOptions {
    /// Compute a moving speed per servo so a leg's three servos reach their goals together at the
    /// next sample (thesis section 2.2). Off: every moving speed is 0 (no limit).
    pub smoothing: bool,
    /// The control period the smoothing plans for, seconds (the gait's period).
    pub period_s: f64,
    /// Lead the stance servos' goals by the sag the body's weight gives them
    /// ([`crate::preload`]); `None` (the default): the goals are the joint angles.
    pub preload: Option<Preload>,
}

impl Default for IkOptions {
    /// Smoothing off, planned for the gait's default 50 Hz, no lead.
    fn default() -> Self {
        Self {
            smoothing: false,
            period_s: 0.02,
            preload: None,
        }
    }
}

/// One leg's answer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegSolution {
    /// Coxa, femur, tibia angles relative to the servo centres, radians (for a clamped tick, the
    /// angle of the clamped tick).
    pub angles_rad: [f64; 3],
    /// Goal ticks, inside the hard limits.
    pub ticks: [u16; 3],
    /// See [`leg_status`].
    pub status: u8,
}

/// A joint's allowed angle interval (from its tick limits), radians.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Range {
    lo: f64,
    hi: f64,
}

impl Range {
    fn contains(&self, a: f64) -> bool {
        a >= self.lo - 1e-12 && a <= self.hi + 1e-12
    }
}

/// The plane's limits: femur angle and knee interior angle (beta = tibia offset - tibia angle).
#[derive(Debug, Clone, Copy, PartialEq)]
struct PlaneLimits {
    femur: Range,
    beta: Range,
}

/// The IK: stateless geometry plus each leg's last good solution and the last goals (smoothing).
#[derive(Debug, Clone)]
pub struct Ik {
    desc: RobotDescription,
    kin: Kinematics,
    options: IkOptions,
    coxa: [Range; LEGS],
    plane: [PlaneLimits; LEGS],
    last: [LegSolution; LEGS],
    last_goal: Option<[u16; JOINTS]>,
    /// The lead of each joint sent last, radians ([`crate::preload`]).
    lead: [f64; JOINTS],
}

impl Ik {
    /// The IK for `desc`. Every leg's "last good solution" starts as its default stance at the
    /// default height, so a leg that never got a usable target stands rather than jumps.
    pub fn new(desc: &RobotDescription, options: IkOptions) -> Self {
        let kin = Kinematics::new(desc);
        let angle_range = |leg: usize, joint: usize| {
            let [lo, hi] = desc.tick_limits(leg, joint);
            let a = desc.tick_to_angle(leg, joint, f64::from(lo));
            let b = desc.tick_to_angle(leg, joint, f64::from(hi));
            Range {
                lo: a.min(b),
                hi: a.max(b),
            }
        };
        let g = *kin.geometry();
        let coxa = core::array::from_fn(|leg| angle_range(leg, 0));
        let plane = core::array::from_fn(|leg| {
            let tibia = angle_range(leg, 2);
            // The thesis's IK only produces interior knee angles in [0, pi]: keep to that branch.
            let mut beta = Range {
                lo: (g.tibia_offset_rad - tibia.hi).max(0.0),
                hi: (g.tibia_offset_rad - tibia.lo).min(PI),
            };
            if beta.lo > beta.hi {
                // A robot file whose tibia limits miss the branch: hold the nearest knee angle.
                let b = beta.lo.min(PI);
                beta = Range { lo: b, hi: b };
            }
            PlaneLimits {
                femur: angle_range(leg, 1),
                beta,
            }
        });
        let mut ik = Self {
            desc: desc.clone(),
            kin,
            options,
            coxa,
            plane,
            last: [LegSolution {
                angles_rad: [0.0; 3],
                ticks: [desc.servo.center_tick; 3],
                status: leg_status::OK,
            }; LEGS],
            last_goal: None,
            lead: [0.0; JOINTS],
        };
        for leg in 0..LEGS {
            let (radius, bearing) = desc.stance_at(leg, desc.stance.default_height_m);
            let (s, c) = bearing.sin_cos();
            let foot = ik
                .kin
                .leg_to_body(leg, [radius * c, radius * s, -desc.stance.default_height_m]);
            let start = ik.solve_leg(leg, foot);
            ik.last[leg] = LegSolution {
                status: leg_status::OK,
                ..start
            };
        }
        ik
    }

    /// The geometry this IK uses.
    pub fn kinematics(&self) -> &Kinematics {
        &self.kin
    }

    /// The description this IK uses.
    pub fn description(&self) -> &RobotDescription {
        &self.desc
    }

    /// The options this IK runs with.
    pub fn options(&self) -> IkOptions {
        self.options
    }

    /// The last solution of `leg` that was not KEPT_LAST (what a KEPT_LAST answer repeats): the
    /// pose the leg was last sent to, so holding it never moves the leg.
    pub fn last_solution(&self, leg: usize) -> LegSolution {
        self.last[leg]
    }

    /// Solves all six legs of `targets` (header left default for the caller to stamp), with
    /// moving speeds when smoothing is on.
    pub fn solve(&mut self, targets: &FootTargets) -> JointTargets {
        let mut out = JointTargets::default();
        for leg in 0..LEGS {
            let s = self.solve_leg(leg, targets.feet_m[leg]);
            out.angles_rad[leg * 3..leg * 3 + 3].copy_from_slice(&s.angles_rad);
            out.goal_ticks[leg * 3..leg * 3 + 3].copy_from_slice(&s.ticks);
            out.leg_status[leg] = s.status;
        }
        if let Some(preload) = self.options.preload {
            // the feet the gait has on the ground carry the weight; a leg held up (single-leg
            // mode) or parked after a fault is in the air whatever its phase says
            let standing: [bool; LEGS] = core::array::from_fn(|leg| {
                let one_based = u8::try_from(leg + 1).unwrap_or(u8::MAX);
                targets.phase[leg] == phase::STANCE
                    && targets.single_leg != one_based
                    && targets.parked_leg != one_based
            });
            let angles: [[f64; 3]; LEGS] =
                core::array::from_fn(|leg| [0, 1, 2].map(|j| out.angles_rad[leg * 3 + j]));
            let target = preload.lead_rad(&self.desc, &self.kin, &angles, &standing);
            let lead = preload.ramp(&self.desc, &self.lead, &target, self.options.period_s);
            self.lead = lead;
            for (i, l) in lead.iter().enumerate().filter(|(_, l)| **l != 0.0) {
                let (leg, joint) = (i / 3, i % 3);
                let [lo, hi] = self.desc.tick_limits(leg, joint);
                let raw = self
                    .desc
                    .angle_to_tick(leg, joint, out.angles_rad[i] + l)
                    .round();
                // inside the hard limits as every goal (a lead past a limit stops at it)
                out.goal_ticks[i] = if raw.is_finite() {
                    raw.clamp(f64::from(lo), f64::from(hi)) as u16
                } else {
                    out.goal_ticks[i]
                };
            }
        }
        if self.options.smoothing {
            out.moving_speed = smoothing::moving_speeds(
                self.last_goal.as_ref(),
                &out.goal_ticks,
                self.options.period_s,
                self.desc.servo.range_deg / f64::from(self.desc.servo.ticks),
                self.desc.servo.model.saturation_deg_s,
            );
        }
        self.last_goal = Some(out.goal_ticks);
        out
    }

    /// Solves one leg for a body-frame foot target (metres). Panics if `leg >= 6` (an index, not
    /// data); any target value is fine.
    pub fn solve_leg(&mut self, leg: usize, foot_body_m: [f64; 3]) -> LegSolution {
        match self.solve_angles(leg, foot_body_m) {
            None => LegSolution {
                status: leg_status::KEPT_LAST,
                ..self.last[leg]
            },
            Some((angles, projected, mut clamped)) => {
                let mut sol = LegSolution {
                    angles_rad: angles,
                    ticks: [0; 3],
                    status: leg_status::OK,
                };
                for (joint, angle) in angles.iter().enumerate() {
                    let [lo, hi] = self.desc.tick_limits(leg, joint);
                    let raw = self.desc.angle_to_tick(leg, joint, *angle).round();
                    // The last step: whatever happened above, the servo never sees a tick
                    // beyond its hard limits (NaN cannot reach here, but would map to `lo`).
                    let tick = if raw >= f64::from(lo) && raw <= f64::from(hi) {
                        raw as u16
                    } else {
                        clamped = true;
                        let t = if raw > f64::from(hi) { hi } else { lo };
                        sol.angles_rad[joint] = self.desc.tick_to_angle(leg, joint, f64::from(t));
                        t
                    };
                    sol.ticks[joint] = tick;
                }
                sol.status = if clamped {
                    leg_status::CLAMPED
                } else if projected {
                    leg_status::PROJECTED
                } else {
                    leg_status::OK
                };
                self.last[leg] = sol;
                sol
            }
        }
    }

    /// Angles within the limits for a target, with (projected, coxa clamped); `None` when the
    /// target has no usable bearing.
    fn solve_angles(&self, leg: usize, foot_body_m: [f64; 3]) -> Option<([f64; 3], bool, bool)> {
        // Subtract the mount before rotating, and take the bearing from the horizontal direction
        // normalised first: huge values neither overflow nor lose their bearing. Then shrink
        // absurd targets along their direction for the plane's arithmetic.
        let [mx, my] = self.kin.mount_m(leg);
        let d = [foot_body_m[0] - mx, foot_body_m[1] - my, foot_body_m[2]];
        if !d.iter().all(|v| v.is_finite()) {
            return None;
        }
        let horizontal = d[0].abs().max(d[1].abs());
        let u = if horizontal > 0.0 {
            let v = self
                .kin
                .body_vector_to_leg(leg, [d[0] / horizontal, d[1] / horizontal, 0.0]);
            [v[0], v[1]]
        } else {
            [0.0, 0.0]
        };
        let r = horizontal * u[0].hypot(u[1]);
        let bearing = if r < 1e-9 {
            // On the coxa axis every bearing reaches the point: keep the coxa where it is.
            bearing_from_coxa(self.last[leg].angles_rad[0])
        } else if u[0] < -1e-9 {
            // Behind the coxa axis: the thesis's IK has no solution there and the coxa cannot
            // turn round; hold the leg rather than swing it. (`u` is of order 1: the tolerance
            // keeps a foot exactly sideways, as a projection may put it, solvable.)
            return None;
        } else {
            u[1].atan2(u[0])
        };
        const FAR_M: f64 = 100.0;
        let biggest = d.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let shrunk = biggest > FAR_M;
        let scale = if shrunk { FAR_M / biggest } else { 1.0 };
        let p = self.kin.body_vector_to_leg(leg, d.map(|v| v * scale));
        let mut coxa = coxa_from_bearing(bearing);
        let range = self.coxa[leg];
        let clamped = !range.contains(coxa);
        if clamped {
            coxa = coxa.clamp(range.lo, range.hi);
        }
        let b = bearing_from_coxa(coxa);
        // The target's distance along the (possibly clamped) bearing: its nearest point in the plane.
        let radial = p[0] * b.cos() + p[1] * b.sin();
        let xi = radial - self.kin.geometry().coxa_m;
        let h = p[2];
        let (femur, tibia, projected) = self.solve_plane(leg, xi, h);
        Some(([coxa, femur, tibia], projected || shrunk, clamped))
    }

    /// `(femur, tibia, projected)` for a point `[xi, h]` of the femur-tibia plane (from the femur
    /// joint), inside the limits and with the foot not behind the coxa axis (`xi >= -coxa`, the
    /// thesis's "inner limit always positive"), so every answer is a pose the IK itself accepts.
    fn solve_plane(&self, leg: usize, xi: f64, h: f64) -> (f64, f64, bool) {
        let g = *self.kin.geometry();
        let lim = self.plane[leg];
        let min_xi = -g.coxa_m;
        let in_box = |femur: f64, tibia: f64| {
            lim.femur.contains(femur) && lim.beta.contains(g.tibia_offset_rad - tibia)
        };
        if xi >= min_xi
            && let Some([femur, tibia]) = self.kin.planar_ik(xi, h)
            && in_box(femur, tibia)
        {
            return (femur, tibia, false);
        }
        // The nearest point of (reachable set) n (xi >= min_xi) lies on a boundary arc (at the
        // arc's own nearest point, an arc end, or where the arc crosses xi = min_xi) or on the
        // line xi = min_xi (at the target's foot on it). Every candidate comes with its joints.
        let target = [xi, h];
        let mut best = Candidate::NONE;
        let mut best_anywhere = Candidate::NONE;
        let mut best_anywhere_in_front = false;
        let mut consider = |foot: [f64; 2], femur: f64, beta: f64| {
            let c = Candidate {
                d2: (foot[0] - target[0]).powi(2) + (foot[1] - target[1]).powi(2),
                femur,
                beta,
            };
            let in_front = foot[0] >= min_xi - 1e-12;
            if c.d2 < best_anywhere.d2 {
                best_anywhere = c;
                best_anywhere_in_front = in_front;
            }
            if in_front && c.d2 < best.d2 {
                best = c;
            }
            best_anywhere_in_front
        };
        let arcs = [
            Arc::femur_fixed(&g, &lim, lim.femur.lo),
            Arc::femur_fixed(&g, &lim, lim.femur.hi),
            Arc::beta_fixed(&g, &lim, lim.beta.lo),
            Arc::beta_fixed(&g, &lim, lim.beta.hi),
        ];
        // Each arc's own nearest point. The best of them is the nearest point of the whole
        // reachable set; if it is in front of the coxa axis, that is the answer (the usual case).
        let mut in_front = false;
        for arc in &arcs {
            let want = (target[1] - arc.centre[1]).atan2(target[0] - arc.centre[0]);
            let a = clamp_angle(want, arc.lo, arc.hi);
            let (femur, beta) = arc.joints(&g, a);
            in_front = consider(arc.point(a), femur, beta);
        }
        if !in_front {
            // The cut matters: arc ends, arcs crossing the cut, and the target's foot on the cut.
            for arc in &arcs {
                let mut angles = [arc.lo, arc.hi, f64::NAN, f64::NAN];
                let dx = min_xi - arc.centre[0];
                if dx.abs() <= arc.radius {
                    let dy = (arc.radius * arc.radius - dx * dx).sqrt();
                    for (k, sign) in [(2, 1.0), (3, -1.0)] {
                        let a = (sign * dy).atan2(dx);
                        let on_arc = clamp_angle(a, arc.lo, arc.hi);
                        if wrap_pi(on_arc - a).abs() < 1e-12 {
                            angles[k] = on_arc;
                        }
                    }
                }
                for a in angles.into_iter().filter(|a| !a.is_nan()) {
                    let (femur, beta) = arc.joints(&g, a);
                    consider(arc.point(a), femur, beta);
                }
            }
            if let Some([femur, tibia]) = self.kin.planar_ik(min_xi, h)
                && in_box(femur, tibia)
            {
                consider([min_xi, h], femur, g.tibia_offset_rad - tibia);
            }
        }
        // A robot whose limits keep every foot behind its coxa axis: nearest pose anyway.
        let c = if best.d2.is_finite() {
            best
        } else {
            best_anywhere
        };
        (
            c.femur.clamp(lim.femur.lo, lim.femur.hi),
            g.tibia_offset_rad - c.beta.clamp(lim.beta.lo, lim.beta.hi),
            true,
        )
    }
}

/// A candidate answer of the plane projection: squared distance and joints.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    d2: f64,
    femur: f64,
    beta: f64,
}

impl Candidate {
    const NONE: Candidate = Candidate {
        d2: f64::INFINITY,
        femur: 0.0,
        beta: 0.0,
    };
}

/// One boundary arc of the reachable set: a joint at a limit, the other free in its range.
#[derive(Debug, Clone, Copy)]
struct Arc {
    centre: [f64; 2],
    radius: f64,
    /// The arc's angle interval around `centre`.
    lo: f64,
    hi: f64,
    kind: ArcKind,
}

#[derive(Debug, Clone, Copy)]
enum ArcKind {
    /// The femur at this angle: the foot circles the knee, `psi = phi + beta + pi`.
    Femur { femur: f64, phi: f64 },
    /// The knee angle at this value: the foot circles the femur joint at a fixed distance,
    /// `sigma = phi - alpha2` with `phi = -femur - offset`.
    Beta { beta: f64, alpha2: f64 },
}

impl Arc {
    fn femur_fixed(g: &LegGeometry, lim: &PlaneLimits, femur: f64) -> Self {
        let phi = -femur - g.femur_offset_rad;
        Arc {
            centre: [g.femur_m * phi.cos(), g.femur_m * phi.sin()],
            radius: g.tibia_m,
            lo: phi + lim.beta.lo + PI,
            hi: phi + lim.beta.hi + PI,
            kind: ArcKind::Femur { femur, phi },
        }
    }

    fn beta_fixed(g: &LegGeometry, lim: &PlaneLimits, beta: f64) -> Self {
        let along = g.femur_m - g.tibia_m * beta.cos();
        let across = g.tibia_m * beta.sin();
        let alpha2 = across.atan2(along);
        Arc {
            centre: [0.0, 0.0],
            radius: along.hypot(across),
            lo: -lim.femur.hi - g.femur_offset_rad - alpha2,
            hi: -lim.femur.lo - g.femur_offset_rad - alpha2,
            kind: ArcKind::Beta { beta, alpha2 },
        }
    }

    fn point(&self, angle: f64) -> [f64; 2] {
        [
            self.centre[0] + self.radius * angle.cos(),
            self.centre[1] + self.radius * angle.sin(),
        ]
    }

    /// `(femur, beta)` at `angle` on the arc.
    fn joints(&self, g: &LegGeometry, angle: f64) -> (f64, f64) {
        match self.kind {
            ArcKind::Femur { femur, phi } => (femur, angle - phi - PI),
            ArcKind::Beta { beta, alpha2 } => (-angle - alpha2 - g.femur_offset_rad, beta),
        }
    }
}

/// The angle of the interval `[lo, hi]` (width below 2 pi) nearest to `a` on the circle.
fn clamp_angle(a: f64, lo: f64, hi: f64) -> f64 {
    let mid = 0.5 * (lo + hi);
    let half = 0.5 * (hi - lo);
    mid + wrap_pi(a - mid).clamp(-half, half)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ik() -> Ik {
        Ik::new(&RobotDescription::phantomx(), IkOptions::default())
    }

    /// The team's decision pinned (README "Decisions"): IK of (0.2094, 0, -0.1114) m in the leg
    /// frame is 512/512/512 +-1 for every leg, angles about 0.
    #[test]
    fn thesis_cad_point_solves_to_centred_servos_on_every_leg() {
        let mut ik = ik();
        for leg in 0..LEGS {
            let foot = ik.kinematics().leg_to_body(leg, [0.2094, 0.0, -0.1114]);
            let s = ik.solve_leg(leg, foot);
            assert_eq!(s.status, leg_status::OK, "leg {leg}");
            for j in 0..3 {
                assert!(
                    (i32::from(s.ticks[j]) - 512).abs() <= 1,
                    "leg {leg} joint {j}: {:?}",
                    s.ticks
                );
                assert!(
                    s.angles_rad[j].abs() < 0.5f64.to_radians(),
                    "{:?}",
                    s.angles_rad
                );
            }
        }
    }

    #[test]
    fn mirrored_legs_get_mirrored_femur_and_tibia_ticks() {
        let mut ik = ik();
        let p = [0.15, 0.02, -0.07];
        let kin = ik.kinematics().clone();
        let left = ik.solve_leg(1, kin.leg_to_body(1, p));
        let right = ik.solve_leg(4, kin.leg_to_body(4, p));
        assert_eq!(left.status, leg_status::OK);
        assert_eq!(left.ticks[0], right.ticks[0]);
        for j in 1..3 {
            let l = i32::from(left.ticks[j]) - 512;
            let r = i32::from(right.ticks[j]) - 512;
            assert!((l + r).abs() <= 1, "joint {j}: {l} vs {r}");
            assert!(l.abs() > 5, "the test point must turn joint {j}");
        }
    }

    #[test]
    fn too_far_is_projected_onto_the_same_bearing() {
        let mut ik = ik();
        let kin = ik.kinematics().clone();
        let target_leg = [0.5, 0.2, -0.05];
        let s = ik.solve_leg(0, kin.leg_to_body(0, target_leg));
        assert_eq!(s.status, leg_status::PROJECTED);
        let foot = kin.fk_leg_frame(0, s.angles_rad);
        let bearing = |p: [f64; 3]| p[1].atan2(p[0]);
        assert!((bearing(foot) - bearing(target_leg)).abs() < 1e-9);
        let r = foot[0].hypot(foot[1]);
        assert!(r > 0.2 && r < 0.053 + 0.066 + 0.133 + 1e-9, "{foot:?}");
    }

    #[test]
    fn nan_and_behind_the_coxa_keep_the_last_good_solution() {
        let mut ik = ik();
        let kin = ik.kinematics().clone();
        let good = ik.solve_leg(3, kin.leg_to_body(3, [0.16, 0.01, -0.08]));
        assert_eq!(good.status, leg_status::OK);
        for bad in [
            [f64::NAN, 0.0, 0.0],
            [0.0, f64::INFINITY, 0.0],
            kin.leg_to_body(3, [-0.05, 0.02, -0.08]),
        ] {
            let s = ik.solve_leg(3, bad);
            assert_eq!(s.status, leg_status::KEPT_LAST, "{bad:?}");
            assert_eq!((s.ticks, s.angles_rad), (good.ticks, good.angles_rad));
        }
    }

    #[test]
    fn solve_fills_every_leg_and_smoothing_is_off_by_default() {
        let mut ik = Ik::new(
            &RobotDescription::phantomx(),
            IkOptions {
                preload: Some(Preload {
                    rate_ticks_s: 1e6,
                    ..Preload::default()
                }),
                ..IkOptions::default()
            },
        );
        let mut t = FootTargets::default();
        for leg in 0..LEGS {
            t.feet_m[leg] = ik.kinematics().leg_to_body(leg, [0.17, 0.0, -0.09]);
        }
        let j = ik.solve(&t);
        assert_eq!(j.leg_status, [leg_status::OK; LEGS]);
        assert_eq!(j.moving_speed, [0; JOINTS]);
        let mut ik2 = self::ik();
        // the angles are the legs' own; the goals lead the femurs and tibias of the six feet
        // standing (the default phase) by their sag, and leave no coxa
        for leg in 0..LEGS {
            let s = ik2.solve_leg(leg, t.feet_m[leg]);
            assert_eq!(&j.angles_rad[leg * 3..leg * 3 + 3], &s.angles_rad);
            assert_eq!(j.goal_ticks[leg * 3], s.ticks[0]);
            for k in 1..3 {
                assert_ne!(j.goal_ticks[leg * 3 + k], s.ticks[k], "leg {leg} joint {k}");
            }
        }
        // without the lead the goals are the legs' own ticks
        let mut plain = Ik::new(
            &RobotDescription::phantomx(),
            IkOptions {
                preload: None,
                ..IkOptions::default()
            },
        );
        let j = plain.solve(&t);
        for leg in 0..LEGS {
            let s = ik2.solve_leg(leg, t.feet_m[leg]);
            assert_eq!(&j.goal_ticks[leg * 3..leg * 3 + 3], &s.ticks);
        }
    }

    /// A robot whose coxas turn only +-33 deg: a target at a 40 deg bearing gets the coxa at its
    /// limit (CLAMPED), the foot on the clamped bearing's plane, ticks still inside the limits.
    #[test]
    fn coxa_beyond_its_limits_is_clamped_and_says_so() {
        let text = hexapod_types::robot::PHANTOMX_MK2_TOML
            .replace("coxa = [180, 850]", "coxa = [400, 624]");
        let desc = RobotDescription::from_toml_str(&text).expect("narrow coxa description");
        let mut ik = Ik::new(&desc, IkOptions::default());
        let kin = ik.kinematics().clone();
        for (leg, bearing_deg) in [(0, 40.0f64), (3, -40.0)] {
            let b = bearing_deg.to_radians();
            let s = ik.solve_leg(
                leg,
                kin.leg_to_body(leg, [0.17 * b.cos(), 0.17 * b.sin(), -0.09]),
            );
            assert_eq!(s.status, leg_status::CLAMPED, "leg {leg}");
            let limit = if bearing_deg > 0.0 { 400 } else { 624 };
            assert_eq!(s.ticks[0], limit, "leg {leg}: {s:?}");
            let foot = kin.fk_leg_frame(leg, s.angles_rad);
            let reached = foot[1].atan2(foot[0]);
            assert!(
                (reached + s.angles_rad[0]).abs() < 1e-9,
                "foot on the coxa's bearing"
            );
            // The femur-tibia plane still solves exactly for the target's component on it.
            assert!((foot[2] + 0.09).abs() < 1e-9, "{foot:?}");
        }
    }

    #[test]
    fn projection_never_puts_the_foot_behind_the_coxa_axis() {
        let mut ik = ik();
        let kin = ik.kinematics().clone();
        for i in 0..=20 {
            for k in -30..=30 {
                let p = [0.0025 * f64::from(i), 0.0, 0.01 * f64::from(k)];
                let s = ik.solve_leg(1, kin.leg_to_body(1, p));
                assert_ne!(s.status, leg_status::KEPT_LAST, "{p:?}");
                let foot = kin.fk_leg_frame(1, s.angles_rad);
                assert!(foot[0] >= -1e-12, "{p:?} -> {foot:?}");
            }
        }
    }

    #[test]
    fn clamp_angle_picks_the_nearer_end_across_the_wrap() {
        assert!((clamp_angle(0.5, 0.0, 1.0) - 0.5).abs() < 1e-15);
        assert!((clamp_angle(1.5, 0.0, 1.0) - 1.0).abs() < 1e-15);
        assert!((clamp_angle(-0.2, 0.0, 1.0) - 0.0).abs() < 1e-15);
        // 3 pi / 2 is -pi / 2 on the circle: nearer to 0 than to 1.
        assert!((clamp_angle(1.5 * PI, 0.0, 1.0) - 0.0).abs() < 1e-15);
        assert!((clamp_angle(3.0, 2.0 * PI, 2.0 * PI + 1.0) - (2.0 * PI + 1.0)).abs() < 1e-12);
    }
}
