//! The body on the ground: which feet stand, where the body is, and when it falls.
//!
//! A quasi-static, kinematic model (the robot is slow and its legs are position controlled, so
//! this is what decides where the body goes):
//! - A foot that reaches the floor is in stance and is pinned where it touched (stored in the
//!   floor's own frame, so a tilting table carries it along). It does not slide unless the legs
//!   disagree by more than `slip_tolerance_m`, when it is re-pinned where the fit puts it.
//! - The body's pose is the weighted least-squares rigid fit (Kabsch, SVD of the 3x3 covariance)
//!   that maps the stance feet in the body frame onto their pins, with a faint pull towards the
//!   predicted pose so that the fit stays defined with fewer than three feet.
//! - A stance foot the fit holds above the floor has been lifted: it leaves stance. A swing foot
//!   (or a point of the body's hull) the fit puts below the floor touches down.
//! - With fewer than three supports, or the centre of mass outside their polygon (seen along
//!   gravity), the body tips about the nearest edge of the support (or the single support point),
//!   accelerating like a pendulum, until something else touches down; with no support it drops.
//!   When the hull touches the floor, or the body tilts past `fallen_tilt_rad` from the floor, the
//!   fall is reported (and latched until reset).

use nalgebra::{Matrix3, Rotation3, Unit, UnitQuaternion, Vector3};

use hexapod_types::LEGS;

use crate::snapshot::{BodySnapshot, MotionSnapshot, quat_from_xyzw, quat_xyzw};
use crate::terrain::Terrain;
use hexapod_types::geometry::{convex_hull, cross};

/// Gravity, m/s^2.
pub const GRAVITY: f64 = 9.81;
/// Points of the body's hull (bottom and top plate corners at the mounts).
pub const HULL: usize = 12;
const PRIOR: usize = 4;
const MAX_PAIRS: usize = LEGS + HULL + PRIOR;

/// Tuning of the contact model.
#[derive(Debug, Clone, PartialEq)]
pub struct BodyParams {
    /// A stance foot held higher than this above the floor has lifted off, metres.
    pub lift_off_m: f64,
    /// A pinned foot further than this from where the legs put it is re-pinned (it slipped), metres.
    pub slip_tolerance_m: f64,
    /// Relative weight of the predicted pose in the fit.
    pub prior_weight: f64,
    /// Tilt from the floor beyond which the body has fallen over, rad.
    pub fallen_tilt_rad: f64,
    /// Whether a stance foot grips where it is pinned: the joints of its leg are back-driven so
    /// that the foot stays on its pin (the plant closes the chain after each fit). It slides
    /// only while it carries none of the weight, or beyond `slip_tolerance_m`. Off by default:
    /// without a friction limit a loaded foot is never dragged (a coxa pushed far off its goal
    /// strains instead of sliding the foot), so the default keeps the fit's residual as a slide
    /// of the foot that no joint shows (docs/CLOSED_LOOP.md measures both).
    pub grip: bool,
}

impl Default for BodyParams {
    fn default() -> Self {
        Self {
            lift_off_m: 0.001,
            slip_tolerance_m: 0.01,
            prior_weight: 1e-3,
            fallen_tilt_rad: 60f64.to_radians(),
            grip: false,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Motion {
    /// Supported: the fit alone decides.
    Resting,
    /// Rotating about `axis` through `pivot` (world) at `rate` rad/s.
    Tipping {
        pivot: Vector3<f64>,
        axis: Unit<Vector3<f64>>,
        rate: f64,
    },
    /// Nothing holds the body: it drops at `speed` m/s.
    Dropping { speed: f64 },
}

/// The body's pose, contacts and fall state.
#[derive(Debug, Clone)]
pub struct Body {
    rotation: UnitQuaternion<f64>,
    position: Vector3<f64>,
    /// Pins of stance feet, floor frame.
    feet_pins: [Option<Vector3<f64>>; LEGS],
    /// Pins of hull points resting on the floor, floor frame.
    hull_pins: [Option<Vector3<f64>>; HULL],
    hull_body: [Vector3<f64>; HULL],
    feet_world: [Vector3<f64>; LEGS],
    motion: Motion,
    fallen: bool,
}

/// What the body needs from the legs each step.
#[derive(Debug, Clone, Copy)]
pub struct BodyInput<'a> {
    /// Feet in the body frame.
    pub feet_body: &'a [Vector3<f64>; LEGS],
    /// Centre of mass in the body frame.
    pub com_body: Vector3<f64>,
    /// World from floor rotation.
    pub floor: &'a UnitQuaternion<f64>,
    /// The ground on the floor ([`Terrain`]).
    pub terrain: &'a Terrain,
}

/// How high a world point is above the ground (along the floor's normal): above the plane when
/// the floor is flat, above the terrain's height at the point's place on the floor otherwise.
fn above_ground(
    w: &Vector3<f64>,
    floor_inv: &UnitQuaternion<f64>,
    normal: &Vector3<f64>,
    terrain: &Terrain,
) -> f64 {
    if terrain.is_flat() {
        w.dot(normal)
    } else {
        let p = floor_inv * w;
        p.z - terrain.height_at(p.x, p.y)
    }
}

/// The pin (floor frame) of a world point `h` above the ground: the ground under it.
fn pin_under(
    w: &Vector3<f64>,
    h: f64,
    floor_inv: &UnitQuaternion<f64>,
    normal: &Vector3<f64>,
    terrain: &Terrain,
) -> Vector3<f64> {
    if terrain.is_flat() {
        let mut pin = floor_inv * (w - normal * h);
        pin.z = 0.0;
        pin
    } else {
        let mut p = floor_inv * w;
        p.z = terrain.height_at(p.x, p.y);
        p
    }
}

#[derive(Debug)]
struct Pairs {
    body: [Vector3<f64>; MAX_PAIRS],
    world: [Vector3<f64>; MAX_PAIRS],
    weight: [f64; MAX_PAIRS],
    len: usize,
}

impl Pairs {
    fn new() -> Self {
        Self {
            body: [Vector3::zeros(); MAX_PAIRS],
            world: [Vector3::zeros(); MAX_PAIRS],
            weight: [0.0; MAX_PAIRS],
            len: 0,
        }
    }

    fn push(&mut self, body: Vector3<f64>, world: Vector3<f64>, weight: f64) {
        if self.len < MAX_PAIRS {
            self.body[self.len] = body;
            self.world[self.len] = world;
            self.weight[self.len] = weight;
            self.len += 1;
        }
    }

    /// The weighted rigid transform (rotation, translation) mapping body points onto world points.
    fn fit(&self) -> Option<(UnitQuaternion<f64>, Vector3<f64>)> {
        let n = self.len;
        let wsum: f64 = self.weight[..n].iter().sum();
        if n == 0 || wsum <= 0.0 {
            return None;
        }
        let mut pc = Vector3::zeros();
        let mut qc = Vector3::zeros();
        for i in 0..n {
            pc += self.body[i] * self.weight[i];
            qc += self.world[i] * self.weight[i];
        }
        pc /= wsum;
        qc /= wsum;
        let mut h = Matrix3::zeros();
        for i in 0..n {
            h += (self.body[i] - pc) * (self.world[i] - qc).transpose() * self.weight[i];
        }
        let svd = h.svd(true, true);
        let (u, v_t) = (svd.u?, svd.v_t?);
        let v = v_t.transpose();
        let d = (v * u.transpose()).determinant().signum();
        let r = v * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * u.transpose();
        if !r.iter().all(|x| x.is_finite()) {
            return None;
        }
        let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
        Some((rot, qc - rot * pc))
    }
}

impl Body {
    /// The body standing on a floor of attitude `floor`, parallel to it, its origin above the world
    /// origin, with every foot of `feet_body` pinned where it stands. `hull_body` are the body's
    /// outline points (see [`HULL`]).
    pub fn standing(
        feet_body: &[Vector3<f64>; LEGS],
        hull_body: [Vector3<f64>; HULL],
        floor: &UnitQuaternion<f64>,
    ) -> Self {
        let mean_z = feet_body.iter().map(|f| f.z).sum::<f64>() / LEGS as f64;
        let position = floor * Vector3::new(0.0, 0.0, -mean_z);
        let feet_pins =
            core::array::from_fn(|i| Some(Vector3::new(feet_body[i].x, feet_body[i].y, 0.0)));
        let feet_world = core::array::from_fn(|i| floor * feet_body[i] + position);
        Self {
            rotation: *floor,
            position,
            feet_pins,
            hull_pins: [None; HULL],
            hull_body,
            feet_world,
            motion: Motion::Resting,
            fallen: false,
        }
    }

    /// The body's whole dynamic state (pose, pins, feet, motion, the fall latch), as plain data.
    pub(crate) fn to_snapshot(&self) -> BodySnapshot {
        let v = |p: &Vector3<f64>| [p.x, p.y, p.z];
        BodySnapshot {
            rotation_xyzw: quat_xyzw(&self.rotation),
            position_m: v(&self.position),
            feet_pins_m: self.feet_pins.map(|p| p.as_ref().map(v)),
            hull_pins_m: self.hull_pins.map(|p| p.as_ref().map(v)),
            feet_world_m: self.feet_world.map(|p| v(&p)),
            motion: match &self.motion {
                Motion::Resting => MotionSnapshot::Resting,
                Motion::Tipping { pivot, axis, rate } => MotionSnapshot::Tipping {
                    pivot_m: v(pivot),
                    axis: v(axis),
                    rate_rad_s: *rate,
                },
                Motion::Dropping { speed } => MotionSnapshot::Dropping { speed_m_s: *speed },
            },
            fallen: self.fallen,
        }
    }

    /// Puts the state of `s` back (checked by `crate::snapshot`: finite, unit rotation and
    /// axis); the hull's outline stays this body's, from the description.
    pub(crate) fn restore(&mut self, s: &BodySnapshot) {
        let v = Vector3::from;
        self.rotation = quat_from_xyzw(s.rotation_xyzw);
        self.position = v(s.position_m);
        self.feet_pins = s.feet_pins_m.map(|p| p.map(v));
        self.hull_pins = s.hull_pins_m.map(|p| p.map(v));
        self.feet_world = s.feet_world_m.map(v);
        self.motion = match s.motion {
            MotionSnapshot::Resting => Motion::Resting,
            MotionSnapshot::Tipping {
                pivot_m,
                axis,
                rate_rad_s,
            } => Motion::Tipping {
                pivot: v(pivot_m),
                axis: Unit::new_unchecked(v(axis)),
                rate: rate_rad_s,
            },
            MotionSnapshot::Dropping { speed_m_s } => Motion::Dropping { speed: speed_m_s },
        };
        self.fallen = s.fallen;
    }

    /// Body origin in the world, metres.
    pub fn position(&self) -> Vector3<f64> {
        self.position
    }

    /// World from body rotation.
    pub fn rotation(&self) -> UnitQuaternion<f64> {
        self.rotation
    }

    /// Feet in the world.
    pub fn feet_world(&self) -> &[Vector3<f64>; LEGS] {
        &self.feet_world
    }

    /// Each stance foot's pin in the world, for a floor of attitude `floor`.
    pub fn pins_world(&self, floor: &UnitQuaternion<f64>) -> [Option<Vector3<f64>>; LEGS] {
        self.feet_pins.map(|p| p.map(|p| floor * p))
    }

    /// Moves a stance foot's pin to `world` (the foot slid there, onto the ground under it), on
    /// a floor of attitude `floor` with `terrain` on it.
    pub fn slide_pin(
        &mut self,
        leg: usize,
        world: &Vector3<f64>,
        floor: &UnitQuaternion<f64>,
        terrain: &Terrain,
    ) {
        if let Some(pin) = self.feet_pins.get_mut(leg).and_then(Option::as_mut) {
            let mut at = floor.inverse() * world;
            at.z = terrain.height_at(at.x, at.y);
            *pin = at;
        }
    }

    /// Puts the feet where the legs now put them (after the plant moved the joints), at the
    /// body's present pose.
    pub fn place_feet(&mut self, feet_body: &[Vector3<f64>; LEGS]) {
        for (w, f) in self.feet_world.iter_mut().zip(feet_body) {
            *w = self.rotation * f + self.position;
        }
    }

    /// Whether each foot is in stance.
    pub fn contacts(&self) -> [bool; LEGS] {
        core::array::from_fn(|i| self.feet_pins[i].is_some())
    }

    /// Whether the body has fallen (tipped over or sat on the floor) since start or reset.
    pub fn fallen(&self) -> bool {
        self.fallen
    }

    /// Whether the body is tipping or dropping right now.
    pub fn unsupported(&self) -> bool {
        !matches!(self.motion, Motion::Resting)
    }

    /// One step of `dt_s`.
    pub fn step(&mut self, input: BodyInput<'_>, params: &BodyParams, dt_s: f64) {
        let floor = input.floor;
        let normal = floor * Vector3::z();
        let (prior_rot, prior_pos) = self.predicted(dt_s);
        let prior_points = [
            Vector3::zeros(),
            Vector3::new(0.1, 0.0, 0.0),
            Vector3::new(0.0, 0.1, 0.0),
            Vector3::new(0.0, 0.0, 0.1),
        ];
        let (mut rot, mut pos) = (prior_rot, prior_pos);
        for _ in 0..2 * LEGS + 2 {
            let mut pairs = Pairs::new();
            for (leg, pin) in self.feet_pins.iter().enumerate() {
                if let Some(pin) = pin {
                    pairs.push(input.feet_body[leg], floor * pin, 1.0);
                }
            }
            for (k, pin) in self.hull_pins.iter().enumerate() {
                if let Some(pin) = pin {
                    pairs.push(self.hull_body[k], floor * pin, 1.0);
                }
            }
            for q in prior_points {
                pairs.push(q, prior_rot * q + prior_pos, params.prior_weight);
            }
            if let Some((r, t)) = pairs.fit() {
                (rot, pos) = (r, t);
            }
            if !self.update_contacts(input, params, &rot, &pos, &normal) {
                break;
            }
        }
        self.rotation = rot;
        self.position = pos;
        for leg in 0..LEGS {
            self.feet_world[leg] = rot * input.feet_body[leg] + pos;
        }
        self.re_pin_slipped(input, params);
        self.update_motion(rot * input.com_body + pos, floor, dt_s);
        let tilt = (self.rotation * Vector3::z())
            .dot(&normal)
            .clamp(-1.0, 1.0)
            .acos();
        if tilt > params.fallen_tilt_rad || self.hull_pins.iter().any(Option::is_some) {
            self.fallen = true;
        }
    }

    /// The pose the current motion leads to after `dt_s`, if nothing touched.
    fn predicted(&mut self, dt_s: f64) -> (UnitQuaternion<f64>, Vector3<f64>) {
        match &mut self.motion {
            Motion::Resting => (self.rotation, self.position),
            Motion::Tipping { pivot, axis, rate } => {
                let turn = UnitQuaternion::from_axis_angle(axis, *rate * dt_s);
                (
                    turn * self.rotation,
                    turn * (self.position - *pivot) + *pivot,
                )
            }
            Motion::Dropping { speed } => {
                *speed += GRAVITY * dt_s;
                (
                    self.rotation,
                    self.position - Vector3::z() * (*speed * dt_s),
                )
            }
        }
    }

    /// Touches down the lowest point below the floor, or else lifts the highest stance foot above
    /// it. Returns whether anything changed.
    fn update_contacts(
        &mut self,
        input: BodyInput<'_>,
        params: &BodyParams,
        rot: &UnitQuaternion<f64>,
        pos: &Vector3<f64>,
        normal: &Vector3<f64>,
    ) -> bool {
        let floor_inv = input.floor.inverse();
        // lowest free point below the floor: a swing foot or a hull point
        let mut lowest: Option<(f64, bool, usize, Vector3<f64>)> = None;
        for leg in 0..LEGS {
            if self.feet_pins[leg].is_none() {
                let w = rot * input.feet_body[leg] + pos;
                let h = above_ground(&w, &floor_inv, normal, input.terrain);
                if h < 0.0 && lowest.is_none_or(|l| h < l.0) {
                    lowest = Some((h, true, leg, w));
                }
            }
        }
        for k in 0..HULL {
            if self.hull_pins[k].is_none() {
                let w = rot * self.hull_body[k] + pos;
                let h = above_ground(&w, &floor_inv, normal, input.terrain);
                if h < 0.0 && lowest.is_none_or(|l| h < l.0) {
                    lowest = Some((h, false, k, w));
                }
            }
        }
        if let Some((h, is_foot, i, w)) = lowest {
            let pin = pin_under(&w, h, &floor_inv, normal, input.terrain);
            if is_foot {
                self.feet_pins[i] = Some(pin);
            } else {
                self.hull_pins[i] = Some(pin);
            }
            return true;
        }
        // highest held point above the floor
        let mut highest: Option<(f64, bool, usize)> = None;
        for leg in 0..LEGS {
            if self.feet_pins[leg].is_some() {
                let w = rot * input.feet_body[leg] + pos;
                let h = above_ground(&w, &floor_inv, normal, input.terrain);
                if h > params.lift_off_m && highest.is_none_or(|x| h > x.0) {
                    highest = Some((h, true, leg));
                }
            }
        }
        for k in 0..HULL {
            if self.hull_pins[k].is_some() {
                let w = rot * self.hull_body[k] + pos;
                let h = above_ground(&w, &floor_inv, normal, input.terrain);
                if h > params.lift_off_m && highest.is_none_or(|x| h > x.0) {
                    highest = Some((h, false, k));
                }
            }
        }
        match highest {
            Some((_, true, leg)) => {
                self.feet_pins[leg] = None;
                true
            }
            Some((_, false, k)) => {
                self.hull_pins[k] = None;
                true
            }
            None => false,
        }
    }

    fn re_pin_slipped(&mut self, input: BodyInput<'_>, params: &BodyParams) {
        let floor_inv = input.floor.inverse();
        for leg in 0..LEGS {
            if let Some(pin) = self.feet_pins[leg] {
                let mut at = floor_inv * self.feet_world[leg];
                at.z = input.terrain.height_at(at.x, at.y);
                if (at - pin).norm() > params.slip_tolerance_m {
                    self.feet_pins[leg] = Some(at);
                }
            }
        }
    }

    /// Decides from the supports and the centre of mass whether the body rests, tips or drops.
    fn update_motion(&mut self, com: Vector3<f64>, floor: &UnitQuaternion<f64>, dt_s: f64) {
        let mut support = [Vector3::zeros(); LEGS + HULL];
        let mut n = 0;
        for pin in self.feet_pins.iter().chain(self.hull_pins.iter()).flatten() {
            support[n] = floor * pin;
            n += 1;
        }
        if n == 0 {
            if !matches!(self.motion, Motion::Dropping { .. }) {
                self.motion = Motion::Dropping { speed: 0.0 };
            }
            return;
        }
        let c = [com.x, com.y];
        let mut pts: [[f64; 2]; LEGS + HULL] =
            core::array::from_fn(|i| [support[i].x, support[i].y]);
        let mut hull = [[0.0; 2]; LEGS + HULL + 1];
        let m = convex_hull(&mut pts[..n], &mut hull);
        // the tipping edge: the nearest hull edge that has the centre of mass outside it
        let (a, b) = if m >= 3 {
            let mut best: Option<(f64, usize)> = None;
            for i in 0..m {
                let (p, q) = (hull[i], hull[(i + 1) % m]);
                if cross(p, q, c) < 0.0 {
                    let d = segment_distance(p, q, c);
                    if best.is_none_or(|x| d < x.0) {
                        best = Some((d, i));
                    }
                }
            }
            match best {
                None => {
                    self.motion = Motion::Resting;
                    return;
                }
                Some((_, i)) => (hull[i], hull[(i + 1) % m]),
            }
        } else if m == 2 {
            (hull[0], hull[1])
        } else {
            (hull[0], hull[0])
        };
        let lift = |p: [f64; 2]| {
            // the support point's world height: take it from the nearest support
            let mut z = 0.0;
            let mut best = f64::INFINITY;
            for s in &support[..n] {
                let d = (s.x - p[0]).hypot(s.y - p[1]);
                if d < best {
                    best = d;
                    z = s.z;
                }
            }
            Vector3::new(p[0], p[1], z)
        };
        let (pa, pb) = (lift(a), lift(b));
        let down = Vector3::new(0.0, 0.0, -1.0);
        let (pivot, axis_raw) = if (pb - pa).norm() > 1e-6 {
            // closest point of the edge to the centre of mass
            let e = pb - pa;
            let t = ((com - pa).dot(&e) / e.norm_squared()).clamp(0.0, 1.0);
            let p = pa + e * t;
            let torque = (com - p).cross(&down);
            let sign = if torque.dot(&e) >= 0.0 { 1.0 } else { -1.0 };
            (p, e * sign)
        } else {
            (pa, (com - pa).cross(&down))
        };
        let Some(axis) = Unit::try_new(axis_raw, 1e-9) else {
            // centre of mass exactly above a single support: balanced, if only for a moment
            self.motion = Motion::Resting;
            return;
        };
        let arm = com - pivot;
        let horizontal = {
            let off = arm - axis.into_inner() * arm.dot(&axis);
            Vector3::new(off.x, off.y, 0.0).norm()
        };
        let length2 = (arm - axis.into_inner() * arm.dot(&axis))
            .norm_squared()
            .max(1e-4);
        let accel = GRAVITY * horizontal / length2;
        let rate = match self.motion {
            Motion::Tipping { rate, .. } => rate,
            _ => 0.0,
        } + accel * dt_s;
        // supports that are not on the tipping axis leave the floor as the body turns
        let off_axis = |p: &Vector3<f64>| {
            let r = p - pivot;
            (r - axis.into_inner() * r.dot(&axis)).norm() > 1e-3
        };
        for pin in self.feet_pins.iter_mut().chain(self.hull_pins.iter_mut()) {
            if pin.is_some_and(|p| off_axis(&(floor * p))) {
                *pin = None;
            }
        }
        self.motion = Motion::Tipping { pivot, axis, rate };
    }
}

fn segment_distance(p: [f64; 2], q: [f64; 2], c: [f64; 2]) -> f64 {
    let e = [q[0] - p[0], q[1] - p[1]];
    let len2 = e[0] * e[0] + e[1] * e[1];
    let t = if len2 > 0.0 {
        (((c[0] - p[0]) * e[0] + (c[1] - p[1]) * e[1]) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (c[0] - p[0] - t * e[0]).hypot(c[1] - p[1] - t * e[1])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fit_recovers_a_rigid_motion() {
        let rot = UnitQuaternion::from_euler_angles(0.1, -0.2, 0.7);
        let t = Vector3::new(0.3, -0.1, 0.09);
        let mut pairs = Pairs::new();
        for p in [
            Vector3::new(0.2, 0.1, -0.09),
            Vector3::new(-0.2, 0.1, -0.08),
            Vector3::new(0.0, -0.25, -0.1),
            Vector3::new(0.1, -0.1, -0.05),
        ] {
            pairs.push(p, rot * p + t, 1.0);
        }
        let (r, tt) = pairs.fit().expect("fit");
        assert!(r.angle_to(&rot) < 1e-9);
        assert!((tt - t).norm() < 1e-9);
    }
}
