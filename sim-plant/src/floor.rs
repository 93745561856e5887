//! The floor: a plane through the world origin (the point under the robot's start) whose roll,
//! pitch and yaw change over time, as a step (thesis Figure 4.10: the robot on a tilted table) or a
//! linear ramp, commanded through `hexapod/sim/control`.

use nalgebra::{UnitQuaternion, Vector3};

use crate::snapshot::{FloorSnapshot, RampSnapshot};

#[derive(Debug, Clone, PartialEq)]
struct Ramp {
    from: [f64; 3],
    to: [f64; 3],
    duration_s: f64,
    elapsed_s: f64,
}

/// The floor's attitude and its motion.
#[derive(Debug, Clone, PartialEq)]
pub struct Floor {
    rpy_rad: [f64; 3],
    ramp: Option<Ramp>,
    rotation: UnitQuaternion<f64>,
}

impl Floor {
    /// A floor at `rpy_rad` (roll, pitch, yaw), at rest.
    pub fn new(rpy_rad: [f64; 3]) -> Self {
        let rpy = sanitise(rpy_rad, [0.0; 3]);
        Self {
            rpy_rad: rpy,
            ramp: None,
            rotation: rotation_of(rpy),
        }
    }

    /// Roll, pitch and yaw now, radians.
    pub fn rpy_rad(&self) -> [f64; 3] {
        self.rpy_rad
    }

    /// World from floor rotation.
    pub fn rotation(&self) -> &UnitQuaternion<f64> {
        &self.rotation
    }

    /// The floor's upward normal in the world.
    pub fn normal(&self) -> Vector3<f64> {
        self.rotation * Vector3::z()
    }

    /// Jumps to `rpy_rad` at once (non-finite values keep the current angle).
    pub fn step_to(&mut self, rpy_rad: [f64; 3]) {
        self.ramp = None;
        self.set(sanitise(rpy_rad, self.rpy_rad));
    }

    /// Moves linearly to `rpy_rad` over `duration_s` (a non-positive duration is a step).
    pub fn ramp_to(&mut self, rpy_rad: [f64; 3], duration_s: f64) {
        let to = sanitise(rpy_rad, self.rpy_rad);
        if !(duration_s.is_finite() && duration_s > 0.0) {
            self.step_to(to);
            return;
        }
        self.ramp = Some(Ramp {
            from: self.rpy_rad,
            to,
            duration_s,
            elapsed_s: 0.0,
        });
    }

    /// Advances a ramp by `dt_s`.
    pub fn advance(&mut self, dt_s: f64) {
        let Some(ramp) = &mut self.ramp else {
            return;
        };
        ramp.elapsed_s += dt_s;
        let t = (ramp.elapsed_s / ramp.duration_s).min(1.0);
        let rpy = core::array::from_fn(|i| ramp.from[i] + t * (ramp.to[i] - ramp.from[i]));
        if t >= 1.0 {
            self.ramp = None;
        }
        self.set(rpy);
    }

    /// The floor's attitude and its ongoing ramp, as plain data.
    pub(crate) fn to_snapshot(&self) -> FloorSnapshot {
        FloorSnapshot {
            rpy_rad: self.rpy_rad,
            ramp: self.ramp.as_ref().map(|r| RampSnapshot {
                from_rpy_rad: r.from,
                to_rpy_rad: r.to,
                duration_s: r.duration_s,
                elapsed_s: r.elapsed_s,
            }),
        }
    }

    /// The floor of a snapshot (checked by `crate::snapshot`: finite, a positive duration); the
    /// rotation is made from the angles as every step makes it.
    pub(crate) fn from_snapshot(s: &FloorSnapshot) -> Self {
        let mut f = Self::new(s.rpy_rad);
        f.set(s.rpy_rad);
        f.ramp = s.ramp.as_ref().map(|r| Ramp {
            from: r.from_rpy_rad,
            to: r.to_rpy_rad,
            duration_s: r.duration_s,
            elapsed_s: r.elapsed_s,
        });
        f
    }

    fn set(&mut self, rpy: [f64; 3]) {
        self.rpy_rad = rpy;
        self.rotation = rotation_of(rpy);
    }
}

fn rotation_of(rpy: [f64; 3]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2])
}

/// Keeps a tilt within a quarter turn and replaces non-finite values by `fallback`.
fn sanitise(rpy: [f64; 3], fallback: [f64; 3]) -> [f64; 3] {
    core::array::from_fn(|i| {
        if rpy[i].is_finite() {
            rpy[i].clamp(-core::f64::consts::FRAC_PI_2, core::f64::consts::FRAC_PI_2)
        } else {
            fallback[i]
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ramp_moves_linearly_then_holds() {
        let mut f = Floor::new([0.0; 3]);
        f.ramp_to([0.2, -0.1, 0.0], 1.0);
        f.advance(0.5);
        assert!((f.rpy_rad()[0] - 0.1).abs() < 1e-12);
        assert!((f.rpy_rad()[1] + 0.05).abs() < 1e-12);
        f.advance(0.7);
        assert_eq!(f.rpy_rad(), [0.2, -0.1, 0.0]);
        f.advance(1.0);
        assert_eq!(f.rpy_rad(), [0.2, -0.1, 0.0]);
    }

    #[test]
    fn bad_values_are_refused() {
        let mut f = Floor::new([f64::NAN, 0.1, 0.0]);
        assert_eq!(f.rpy_rad(), [0.0, 0.1, 0.0]);
        f.step_to([f64::INFINITY, 5.0, 0.0]);
        assert_eq!(f.rpy_rad()[0], 0.0);
        assert!((f.rpy_rad()[1] - core::f64::consts::FRAC_PI_2).abs() < 1e-12);
        f.ramp_to([0.3, 0.0, 0.0], f64::NAN);
        assert_eq!(f.rpy_rad()[0], 0.3);
    }
}
