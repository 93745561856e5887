//! Where each foot may be: the legs' workspace in cylindrical coordinates around each coxa axis.
//!
//! Thesis section 3.6 (Figures 3.21 and 3.22): an inner and an outer radius per depth (from the
//! robot description, measured from the IK's reach inside the tick limits), an interval of bearings
//! around the mount direction, and a constraint along the body's length against the neighbouring
//! legs of the same side.
//!
//! Two choices make the region easy to keep to:
//! - The neighbour constraint is a fixed boundary half-way (along body x) between two neighbours'
//!   default stance, each leg staying `neighbour_margin_m / 2` from it. Two neighbours' feet are
//!   then always at least the margin apart, whatever either does. That boundary is turned into a
//!   tighter bearing limit for the legs it binds, so each leg's region is a box in
//!   (radius, bearing, depth): a swing interpolated in those coordinates cannot leave it and the
//!   nearest allowed point is a clamp.
//! - A stance foot must stay liftable: its radius must be inside the workspace at its depth *and*
//!   at every depth up to the swing's rise above it ([`Workspace::stance_box`]).
//!
//! The planar leg model at the bottom ([`leg_angles`], [`Workspace::foot_speed_bound_m_s`]) turns
//! the servos' saturation speed into a bound on the foot's Cartesian speed.

use hexapod_types::{LEGS, RobotDescription};

use crate::config::GaitError;

/// Legs that are neighbours on one side, `(front, rear)`: LF-LM, LM-LR, RF-RM, RM-RR.
pub const SIDE_NEIGHBOURS: [(usize, usize); 4] = [(0, 1), (1, 2), (3, 4), (4, 5)];

/// A leg's mount: coxa axis position and the direction it points at rest.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegFrame {
    /// Coxa axis in the body frame, metres.
    pub mount: [f64; 2],
    /// Mount yaw, rad.
    pub yaw: f64,
    cos: f64,
    sin: f64,
}

impl LegFrame {
    /// The frame of a mount at `mount` pointing at `yaw`.
    pub fn new(mount: [f64; 2], yaw: f64) -> Self {
        Self {
            mount,
            yaw,
            cos: yaw.cos(),
            sin: yaw.sin(),
        }
    }

    /// A body-frame point in the leg's horizontal frame (x out along the mount yaw, y to its left).
    #[inline]
    pub fn local(&self, p: [f64; 2]) -> [f64; 2] {
        let dx = p[0] - self.mount[0];
        let dy = p[1] - self.mount[1];
        [
            dx * self.cos + dy * self.sin,
            -dx * self.sin + dy * self.cos,
        ]
    }

    /// `(radius, bearing)` of a body-frame point around this coxa axis, bearing from the mount yaw.
    #[inline]
    pub fn polar(&self, p: [f64; 2]) -> (f64, f64) {
        let l = self.local(p);
        (l[0].hypot(l[1]), l[1].atan2(l[0]))
    }

    /// The body-frame point at `radius` and `bearing` around this coxa axis.
    #[inline]
    pub fn from_polar(&self, radius: f64, bearing: f64) -> [f64; 2] {
        let (s, c) = bearing.sin_cos();
        // rotate (c, s) by the mount yaw
        [
            self.mount[0] + radius * (c * self.cos - s * self.sin),
            self.mount[1] + radius * (c * self.sin + s * self.cos),
        ]
    }
}

/// A region in one leg's cylindrical coordinates at one depth: radius and bearing intervals.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PolarBox {
    /// Inner radius, metres.
    pub r_lo: f64,
    /// Outer radius, metres.
    pub r_hi: f64,
    /// Lowest bearing, rad (from the mount yaw).
    pub b_lo: f64,
    /// Highest bearing, rad.
    pub b_hi: f64,
    tan_lo: f64,
    tan_hi: f64,
}

impl PolarBox {
    fn new(r_lo: f64, r_hi: f64, b_lo: f64, b_hi: f64) -> Self {
        Self {
            r_lo,
            r_hi,
            b_lo,
            b_hi,
            tan_lo: b_lo.tan(),
            tan_hi: b_hi.tan(),
        }
    }

    /// The same box shrunk by `dr` radially and `db` in bearing (never inverted).
    pub fn shrunk(&self, dr: f64, db: f64) -> Self {
        let (mut r_lo, mut r_hi) = (self.r_lo + dr, self.r_hi - dr);
        if r_lo > r_hi {
            let mid = 0.5 * (self.r_lo + self.r_hi);
            (r_lo, r_hi) = (mid, mid);
        }
        let (mut b_lo, mut b_hi) = (self.b_lo + db, self.b_hi - db);
        if b_lo > b_hi {
            let mid = 0.5 * (self.b_lo + self.b_hi);
            (b_lo, b_hi) = (mid, mid);
        }
        Self::new(r_lo, r_hi, b_lo, b_hi)
    }

    /// Whether a point in the leg's horizontal frame lies in the box (no trigonometry: the bearing
    /// interval is narrower than 180 degrees, so it is two half-planes).
    #[inline]
    pub fn contains_local(&self, l: [f64; 2]) -> bool {
        let r2 = l[0] * l[0] + l[1] * l[1];
        l[0] > 0.0
            && r2 >= self.r_lo * self.r_lo
            && r2 <= self.r_hi * self.r_hi
            && l[1] >= self.tan_lo * l[0]
            && l[1] <= self.tan_hi * l[0]
    }

    /// The nearest `(radius, bearing)` inside the box, coordinate-wise (a hair inside the edges,
    /// so that rounding cannot put the result outside).
    #[inline]
    pub fn clamp(&self, radius: f64, bearing: f64) -> (f64, f64) {
        const IN: f64 = 1e-9;
        let inside = |v: f64, lo: f64, hi: f64| {
            if hi - lo > 2.0 * IN {
                v.clamp(lo + IN, hi - IN)
            } else {
                0.5 * (lo + hi)
            }
        };
        (
            inside(radius, self.r_lo, self.r_hi),
            inside(bearing, self.b_lo, self.b_hi),
        )
    }
}

/// Where a standing foot is, relative to the region it may stand in ([`Workspace::stand_fault`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StandFault {
    /// Inside.
    None,
    /// Too high (above the table or inside the inner radius): a higher body would help.
    TooHigh,
    /// Too deep (below the table or beyond the outer radius): a lower body would help.
    TooDeep,
    /// Outside the bearing interval: the height does not help.
    Bearing,
}

/// The six legs' workspaces, built once from the robot description.
#[derive(Debug, Clone)]
pub struct Workspace {
    frames: [LegFrame; LEGS],
    bearing: [(f64, f64); LEGS],
    rows: Vec<[f64; 3]>,
    lift_m: f64,
    neighbour_boundary_x: [f64; 4],
    margin_m: f64,
}

impl Workspace {
    /// Builds the workspace of `desc` for swings that rise `lift_m` above the stance.
    pub fn new(desc: &RobotDescription, lift_m: f64) -> Result<Self, GaitError> {
        let frames: [LegFrame; LEGS] = std::array::from_fn(|leg| {
            let (m, yaw) = desc.mount(leg);
            LegFrame::new(m, yaw)
        });
        let rows = desc.workspace.rows.clone();
        let margin_m = desc.workspace.neighbour_margin_m;
        let h0 = desc.stance.default_height_m;
        let default_x = |leg: usize| {
            let (r, b) = desc.stance_at(leg, h0);
            frames[leg].from_polar(r, b)[0]
        };
        let neighbour_boundary_x =
            SIDE_NEIGHBOURS.map(|(f, r)| 0.5 * (default_x(f) + default_x(r)));
        let (b_lo, b_hi) = desc.bearing_limits_rad();
        let r_min = rows.iter().map(|r| r[1]).fold(f64::INFINITY, f64::min);
        let r_max = rows.iter().map(|r| r[2]).fold(0.0, f64::max);
        let mut bearing = [(b_lo, b_hi); LEGS];
        for (leg, frame) in frames.iter().enumerate() {
            // Along a ray x is linear in the radius, so checking both ends of the radius range
            // shows the band holds on the whole ray.
            let ok = |b: f64| {
                [r_min, r_max].iter().all(|&r| {
                    let x = frame.from_polar(r, b)[0];
                    band_ok(&neighbour_boundary_x, margin_m, leg, x)
                })
            };
            if !ok(0.0) {
                return Err(GaitError::NoBearingRoom {
                    leg: desc.legs[leg].name.clone(),
                });
            }
            let step = 0.05f64.to_radians();
            let mut hi = 0.0;
            while hi + step <= b_hi && ok(hi + step) {
                hi += step;
            }
            let mut lo = 0.0;
            while lo - step >= b_lo && ok(lo - step) {
                lo -= step;
            }
            bearing[leg] = (lo, hi);
        }
        Ok(Self {
            frames,
            bearing,
            rows,
            lift_m,
            neighbour_boundary_x,
            margin_m,
        })
    }

    /// A leg's frame.
    #[inline]
    pub fn frame(&self, leg: usize) -> &LegFrame {
        &self.frames[leg]
    }

    /// A leg's bearing interval after the neighbour constraint, rad.
    pub fn bearing_limits(&self, leg: usize) -> (f64, f64) {
        self.bearing[leg]
    }

    /// The depths the workspace table covers, metres below the coxa axes.
    pub fn depth_range(&self) -> (f64, f64) {
        (self.rows[0][0], self.rows[self.rows.len() - 1][0])
    }

    /// The depths a stance foot may have: a swing rises `lift_m` above it and must stay in the table.
    pub fn stance_depth_range(&self) -> (f64, f64) {
        self.rise_depth_range(self.lift_m)
    }

    /// The full swing height the workspace was built for, metres.
    #[inline]
    pub fn lift_m(&self) -> f64 {
        self.lift_m
    }

    /// The depths of a foot that can still rise by `rise_m` inside the table.
    pub fn rise_depth_range(&self, rise_m: f64) -> (f64, f64) {
        let (lo, hi) = self.depth_range();
        (lo + rise_m, hi)
    }

    /// `(inner, outer)` radius at a depth, clamped to the table (the description's interpolation).
    #[inline]
    pub fn reach_at(&self, depth: f64) -> (f64, f64) {
        let rows = &self.rows;
        let first = rows[0];
        let last = rows[rows.len() - 1];
        if depth.is_nan() || depth <= first[0] {
            return (first[1], first[2]);
        }
        if depth >= last[0] {
            return (last[1], last[2]);
        }
        let i = rows.partition_point(|r| r[0] <= depth);
        let (a, b) = (rows[i - 1], rows[i]);
        let t = (depth - a[0]) / (b[0] - a[0]);
        (a[1] + t * (b[1] - a[1]), a[2] + t * (b[2] - a[2]))
    }

    /// The workspace of `leg` at exactly `depth`.
    pub fn point_box(&self, leg: usize, depth: f64) -> PolarBox {
        let (lo, hi) = self.reach_at(depth);
        let (b_lo, b_hi) = self.bearing[leg];
        PolarBox::new(lo, hi, b_lo, b_hi)
    }

    /// Where a stance foot at `depth` may be: inside the workspace at every depth from `depth`
    /// up to the swing's rise above it, so that it can always lift.
    pub fn stance_box(&self, leg: usize, depth: f64) -> PolarBox {
        self.rise_box(leg, depth, self.lift_m)
    }

    /// Where a foot at `depth` may be and still rise by `rise_m`: inside the workspace at every
    /// depth from `depth` up to `rise_m` above it (with 0, the workspace at `depth`).
    pub fn rise_box(&self, leg: usize, depth: f64, rise_m: f64) -> PolarBox {
        let top = depth - rise_m;
        let (mut lo, mut hi) = self.reach_at(depth);
        let (lo2, hi2) = self.reach_at(top);
        lo = lo.max(lo2);
        hi = hi.min(hi2);
        for r in &self.rows {
            if r[0] > top && r[0] < depth {
                lo = lo.max(r[1]);
                hi = hi.min(r[2]);
            }
        }
        let (b_lo, b_hi) = self.bearing[leg];
        PolarBox::new(lo, hi, b_lo, b_hi)
    }

    /// Whether a body-frame foot position is inside `leg`'s workspace (depth, radius, bearing and
    /// the neighbour band).
    pub fn contains(&self, leg: usize, p: [f64; 3]) -> bool {
        let depth = -p[2];
        let (d_lo, d_hi) = self.depth_range();
        depth >= d_lo - 1e-12
            && depth <= d_hi + 1e-12
            && self
                .point_box(leg, depth)
                .contains_local(self.frames[leg].local([p[0], p[1]]))
    }

    /// Whether a stance foot is where it may stand (and still lift).
    pub fn stance_contains(&self, leg: usize, p: [f64; 3]) -> bool {
        self.stands(leg, p, self.lift_m)
    }

    /// Whether a standing foot is where it may stand and still rise by `rise_m`: the stance
    /// region with the full swing height ([`Workspace::lift_m`]), anywhere in the workspace with
    /// 0 (balancing in place, where a foot high up steps with a lower swing,
    /// [`Workspace::swing_fits`]), or in between (walking while balancing).
    #[inline]
    pub fn stands(&self, leg: usize, p: [f64; 3], rise_m: f64) -> bool {
        let depth = -p[2];
        let (d_lo, d_hi) = self.rise_depth_range(rise_m);
        depth >= d_lo - 1e-12
            && depth <= d_hi + 1e-12
            && self
                .rise_box(leg, depth, rise_m)
                .contains_local(self.frames[leg].local([p[0], p[1]]))
    }

    /// How far a standing foot is outside the region of [`Workspace::stands`], metres (0 inside):
    /// the distances outside in depth, in radius and along the arc of the bearing, added. A foot
    /// that is outside (after a change of mode) may move as long as this does not grow.
    pub fn stand_excess(&self, leg: usize, p: [f64; 3], rise_m: f64) -> f64 {
        if self.stands(leg, p, rise_m) {
            return 0.0;
        }
        let depth = -p[2];
        if !depth.is_finite() || !p[0].is_finite() || !p[1].is_finite() {
            return f64::INFINITY;
        }
        let (d_lo, d_hi) = self.rise_depth_range(rise_m);
        let bx = self.rise_box(leg, depth, rise_m);
        let (r, b) = self.frames[leg].polar([p[0], p[1]]);
        let out = |v: f64, lo: f64, hi: f64| (lo - v).max(v - hi).max(0.0);
        out(depth, d_lo, d_hi) + out(r, bx.r_lo, bx.r_hi) + r * out(b, bx.b_lo, bx.b_hi)
    }

    /// Which way the body's height would have to move a standing foot at `p` to bring it back
    /// into the region of [`Workspace::stands`]. The tables shrink with depth (inner and outer
    /// radius both fall), so a foot inside the inner radius or above the table is too high (the
    /// body rises to lower it), one beyond the outer radius or below the table too deep.
    pub fn stand_fault(&self, leg: usize, p: [f64; 3], rise_m: f64) -> StandFault {
        let depth = -p[2];
        let (d_lo, d_hi) = self.rise_depth_range(rise_m);
        if depth < d_lo {
            return StandFault::TooHigh;
        }
        if depth > d_hi {
            return StandFault::TooDeep;
        }
        let bx = self.rise_box(leg, depth, rise_m);
        let l = self.frames[leg].local([p[0], p[1]]);
        let r2 = l[0] * l[0] + l[1] * l[1];
        if r2 < bx.r_lo * bx.r_lo {
            StandFault::TooHigh
        } else if r2 > bx.r_hi * bx.r_hi {
            StandFault::TooDeep
        } else if bx.contains_local(l) {
            StandFault::None
        } else {
            StandFault::Bearing
        }
    }

    /// Whether a swing stays inside the workspace all the way (24 points of its ellipse, with the
    /// ground as at lift-off).
    pub fn swing_fits(&self, leg: usize, swing: &crate::swing::Swing) -> bool {
        const M: u32 = 24;
        let g = swing.ground_at_liftoff;
        let f = &self.frames[leg];
        (0..=M).all(|k| {
            let th = std::f64::consts::PI * f64::from(k) / f64::from(M);
            let [r, b, z] = swing.point_at(th, g);
            let xy = f.from_polar(r, b);
            self.contains(leg, [xy[0], xy[1], z])
        })
    }

    /// The nearest point of the workspace (depth first, then radius and bearing).
    pub fn clamp(&self, leg: usize, p: [f64; 3]) -> [f64; 3] {
        let (d_lo, d_hi) = self.depth_range();
        let depth = if p[2].is_finite() {
            (-p[2]).clamp(d_lo, d_hi)
        } else {
            d_hi
        };
        let bx = self.point_box(leg, depth);
        let f = &self.frames[leg];
        let (r, b) = if p[0].is_finite() && p[1].is_finite() {
            f.polar([p[0], p[1]])
        } else {
            (bx.r_lo, 0.0)
        };
        let (r, b) = bx.clamp(r, b);
        let xy = f.from_polar(r, b);
        [xy[0], xy[1], -depth]
    }

    /// Whether body-x `x` respects `leg`'s neighbour band.
    pub fn band_ok(&self, leg: usize, x: f64) -> bool {
        band_ok(&self.neighbour_boundary_x, self.margin_m, leg, x)
    }

    /// The fastest a foot may move anywhere in the workspace so that no joint needs more than
    /// `joint_rate_rad_s`: the rate divided by the largest joint rate per unit foot speed.
    pub fn foot_speed_bound_m_s(&self, desc: &RobotDescription, joint_rate_rad_s: f64) -> f64 {
        let (d_lo, d_hi) = self.depth_range();
        let mut worst: f64 = 0.0;
        let n = 60;
        for i in 0..=n {
            let depth = d_lo + (d_hi - d_lo) * f64::from(i) / f64::from(n);
            let (lo, hi) = self.reach_at(depth);
            for j in 0..=n {
                let r = lo + (hi - lo) * f64::from(j) / f64::from(n);
                worst = worst.max(joint_rate_per_foot_speed(desc, r, depth));
            }
        }
        joint_rate_rad_s / worst.max(1e-9)
    }
}

/// The fastest the foot may move in any direction at `(radius, depth)` so that no joint needs
/// more than `joint_rate_rad_s`.
pub fn foot_speed_at_m_s(
    desc: &RobotDescription,
    radius: f64,
    depth: f64,
    joint_rate_rad_s: f64,
) -> f64 {
    joint_rate_rad_s / joint_rate_per_foot_speed(desc, radius, depth).max(1e-9)
}

fn band_ok(boundary_x: &[f64; 4], margin: f64, leg: usize, x: f64) -> bool {
    SIDE_NEIGHBOURS
        .iter()
        .zip(boundary_x)
        .all(|(&(front, rear), &bx)| {
            if leg == front {
                x >= bx + 0.5 * margin
            } else if leg == rear {
                x <= bx - 0.5 * margin
            } else {
                true
            }
        })
}

/// Joint angles `[coxa bearing, femur elevation, knee]` of the planar leg model for a foot at
/// `radius` from the coxa axis and `depth` below it, or `None` out of reach. The servo offsets are
/// constants added to these, so rates computed from them are the servos' rates.
pub fn planar_angles(desc: &RobotDescription, radius: f64, depth: f64) -> Option<[f64; 2]> {
    let g = &desc.geometry;
    let (f, t) = (g.femur_m, g.tibia_m);
    let l1 = radius - g.coxa_m;
    let l2 = l1.hypot(depth);
    let cos_hip = (f * f + l2 * l2 - t * t) / (2.0 * f * l2);
    let cos_knee = (f * f + t * t - l2 * l2) / (2.0 * f * t);
    if !(cos_hip.abs() <= 1.0 && cos_knee.abs() <= 1.0 && l2 > 1e-9) {
        return None;
    }
    let femur = (-depth).atan2(l1) + cos_hip.acos();
    let knee = -(std::f64::consts::PI - cos_knee.acos());
    Some([femur, knee])
}

/// Joint angles `[coxa, femur, knee]` (rad, the coxa from the mount yaw) of `leg`'s planar model
/// for a body-frame foot position; `None` out of reach.
pub fn leg_angles(
    desc: &RobotDescription,
    ws: &Workspace,
    leg: usize,
    p: [f64; 3],
) -> Option<[f64; 3]> {
    let (r, b) = ws.frame(leg).polar([p[0], p[1]]);
    let [femur, knee] = planar_angles(desc, r, -p[2])?;
    Some([b, femur, knee])
}

/// The largest joint rate (rad/s) one m/s of foot speed needs at `(radius, depth)`: the coxa turns
/// at `v / radius` for tangential motion, femur and knee at `|J^-1| v` in the leg's plane.
fn joint_rate_per_foot_speed(desc: &RobotDescription, radius: f64, depth: f64) -> f64 {
    let g = &desc.geometry;
    let (f, t) = (g.femur_m, g.tibia_m);
    let Some([qf, qk]) = planar_angles(desc, radius, depth) else {
        return f64::INFINITY;
    };
    let (s1, c1) = qf.sin_cos();
    let (s12, c12) = (qf + qk).sin_cos();
    // Jacobian of (radius, height) over (femur, knee)
    let j = [[-f * s1 - t * s12, -t * s12], [f * c1 + t * c12, t * c12]];
    let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
    let frob2 = j.iter().flatten().map(|v| v * v).sum::<f64>();
    // smallest singular value of a 2x2: sqrt((F - sqrt(F^2 - 4 det^2)) / 2)
    let disc = (frob2 * frob2 - 4.0 * det * det).max(0.0).sqrt();
    let sigma_min = (0.5 * (frob2 - disc)).max(0.0).sqrt();
    let planar = if sigma_min > 1e-12 {
        1.0 / sigma_min
    } else {
        f64::INFINITY
    };
    planar.max(1.0 / radius)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ws() -> (RobotDescription, Workspace) {
        let d = RobotDescription::phantomx();
        let w = Workspace::new(&d, 0.03).expect("workspace");
        (d, w)
    }

    #[test]
    fn polar_round_trips_around_each_mount() {
        let (_, w) = ws();
        for leg in 0..LEGS {
            let f = w.frame(leg);
            let p = f.from_polar(0.17, 0.3);
            let (r, b) = f.polar(p);
            assert!((r - 0.17).abs() < 1e-12 && (b - 0.3).abs() < 1e-12);
        }
        // LM points along +y: bearing 0 at radius 0.1 is 0.1 m further left.
        let p = w.frame(1).from_polar(0.1, 0.0);
        assert!((p[0]).abs() < 1e-12 && (p[1] - 0.2).abs() < 1e-12);
    }

    #[test]
    fn stance_box_is_the_intersection_over_the_swing() {
        let (_, w) = ws();
        // depth 0.09 and 0.06 from the table: inner 0.0935 / 0.137, outer 0.215 / 0.2275
        let b = w.stance_box(1, 0.09);
        assert!((b.r_lo - 0.137).abs() < 1e-12, "{b:?}");
        assert!((b.r_hi - 0.215).abs() < 1e-12, "{b:?}");
        let p = w.point_box(1, 0.09);
        assert!((p.r_lo - 0.0935).abs() < 1e-12);
    }

    #[test]
    fn neighbour_band_keeps_same_side_feet_apart() {
        let (d, w) = ws();
        let m = d.workspace.neighbour_margin_m;
        // Any two points of neighbouring legs' regions are at least the margin apart along x.
        for &(front, rear) in &SIDE_NEIGHBOURS {
            let (flo, fhi) = w.bearing_limits(front);
            let (rlo, rhi) = w.bearing_limits(rear);
            let mut min_front = f64::INFINITY;
            let mut max_rear = f64::NEG_INFINITY;
            for i in 0..=40 {
                let r = 0.07 + (0.2345 - 0.07) * f64::from(i) / 40.0;
                for b in [flo, fhi, 0.0] {
                    min_front = min_front.min(w.frame(front).from_polar(r, b)[0]);
                }
                for b in [rlo, rhi, 0.0] {
                    max_rear = max_rear.max(w.frame(rear).from_polar(r, b)[0]);
                }
            }
            assert!(min_front - max_rear >= m - 1e-9, "{front}-{rear}");
        }
        // The middle legs are the ones the band binds.
        let (lo, hi) = w.bearing_limits(1);
        assert!(hi < 40f64.to_radians() && lo > -40f64.to_radians());
    }

    #[test]
    fn clamp_lands_inside() {
        let (_, w) = ws();
        for leg in 0..LEGS {
            for p in [[0.0, 0.0, 0.0], [1.0, -1.0, -0.5], [f64::NAN, 0.1, -0.09]] {
                let c = w.clamp(leg, p);
                assert!(w.contains(leg, c), "{leg} {p:?} -> {c:?}");
            }
        }
    }

    #[test]
    fn foot_speed_bound_is_plausible() {
        let (d, w) = ws();
        let sat = d.servo.model.saturation_deg_s.to_radians();
        let v = w.foot_speed_bound_m_s(&d, sat);
        // The coxa alone at the innermost radius (70 mm) carries 0.41 m/s; the bound is lower.
        assert!(v > 0.05 && v <= 0.07 * sat + 1e-9, "{v}");
    }
}
