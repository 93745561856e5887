//! The arithmetic every stick source shares (the Commander's sticks, a gamepad's axes): the dead
//! band, a planar velocity no faster on a diagonal than straight ahead, and what the sticks
//! command in each of Phoenix's modes ([`Control`], [`Sticks::shape`]).

use hexapod_types::{GaitChoice, MotionCommand};

/// `x` with a dead band of `dead_band` out of a full scale of `full` (same units as `x`): exactly
/// 0 inside the band, growing from 0 at its edge to exactly ±1 at `full`, ±1 beyond.
pub fn dead_band(x: f64, dead_band: f64, full: f64) -> f64 {
    if x.abs() <= dead_band {
        return 0.0;
    }
    (x.signum() * (x.abs() - dead_band) / (full - dead_band)).clamp(-1.0, 1.0)
}

/// The velocity of stick deflections `x` (forward) and `y` (left), each -1..1, at `max_speed`:
/// the pair is limited to length 1 first, so a full diagonal is `max_speed`, not 1.41 times it.
pub fn planar_velocity(x: f64, y: f64, max_speed: f64) -> [f64; 2] {
    let n = x.hypot(y);
    let (x, y) = if n > 1.0 { (x / n, y / n) } else { (x, y) };
    [x * max_speed, y * max_speed]
}

/// What the sticks do (Phoenix's modes, cycled by the Commander's R1, [`crate::mapping::ButtonAction::ControlMode`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Control {
    /// Left stick walks in any direction, right stick (horizontal) turns.
    #[default]
    Walk,
    /// Left stick shifts the body over its feet (x, y), right stick (horizontal) yaws it;
    /// absolute: the body follows the sticks and comes back when they are let go.
    Translate,
    /// Left stick pitches (up: nose down) and rolls (right: right side down) the body over its
    /// feet, right stick (horizontal) yaws it; absolute like translate.
    Rotate,
    /// The selected leg is held up: left stick moves its foot forward, back and sideways,
    /// right stick (vertical) up and down; the other five hold the body.
    SingleLeg,
}

impl Control {
    /// The next mode of the cycle.
    pub fn next(self) -> Control {
        match self {
            Control::Walk => Control::Translate,
            Control::Translate => Control::Rotate,
            Control::Rotate => Control::SingleLeg,
            Control::SingleLeg => Control::Walk,
        }
    }

    /// The name the console and logs show.
    pub fn name(self) -> &'static str {
        match self {
            Control::Walk => "walk",
            Control::Translate => "translate",
            Control::Rotate => "rotate",
            Control::SingleLeg => "single-leg",
        }
    }
}

/// What full sticks command in each [`Control`] mode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StickLimits {
    /// Walk: body speed at full stick, m/s (in any direction).
    pub max_speed_m_s: f64,
    /// Walk: yaw rate at full stick, rad/s.
    pub max_yaw_rate_rad_s: f64,
    /// Translate: body offset at full stick, metres (in any direction).
    pub body_offset_m: f64,
    /// Rotate: body roll and pitch at full stick, rad.
    pub body_tilt_rad: f64,
    /// Translate and rotate: body yaw at full stick, rad.
    pub body_yaw_rad: f64,
    /// Single leg: the held foot's offset at full stick, metres (per axis).
    pub foot_offset_m: f64,
}

/// Stick deflections, each -1..1 after the dead band, in the robot's senses.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Sticks {
    /// Left stick up: forward.
    pub forward: f64,
    /// Left stick left: to the left.
    pub left: f64,
    /// Right stick left: a left turn.
    pub turn: f64,
    /// Right stick up: upwards.
    pub rise: f64,
}

impl Sticks {
    /// Fills the command's motion for `control` (velocity and yaw rate, body pose, or the held
    /// leg `leg` (0-based) and its foot offset); the rest of `cmd` is left as it is. Every value
    /// is within `limits`; only one of walking, posing and a held leg is non-zero.
    pub fn shape(&self, control: Control, leg: u8, limits: &StickLimits, cmd: &mut MotionCommand) {
        let l = limits;
        match control {
            Control::Walk => {
                cmd.velocity_m_s = planar_velocity(self.forward, self.left, l.max_speed_m_s);
                cmd.yaw_rate_rad_s = self.turn * l.max_yaw_rate_rad_s;
            }
            Control::Translate => {
                cmd.body_offset_m = planar_velocity(self.forward, self.left, l.body_offset_m);
                cmd.body_rpy_rad[2] = self.turn * l.body_yaw_rad;
            }
            Control::Rotate => {
                // stick up tips the nose down (positive pitch about y); stick right puts the
                // right side down (positive roll about x)
                cmd.body_rpy_rad = [
                    -self.left * l.body_tilt_rad,
                    self.forward * l.body_tilt_rad,
                    self.turn * l.body_yaw_rad,
                ];
            }
            Control::SingleLeg => {
                cmd.single_leg = leg % hexapod_types::LEGS as u8 + 1;
                cmd.foot_offset_m =
                    [self.forward, self.left, self.rise].map(|v| v * l.foot_offset_m);
            }
        }
    }
}

/// What a source's buttons selected for the sticks: the control mode, the gait and the leg of
/// single-leg mode (shared by the Commander's mapper and the gamepad, so a button means the same
/// on both).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Selection {
    /// What the sticks do.
    pub control: Control,
    /// The gait selected, as a wire value (0 until one is chosen: the controller keeps its own).
    pub gait: u8,
    /// The leg single-leg mode holds up, 0-based.
    pub leg: u8,
}

impl Selection {
    /// The mode button: the next control mode. Returns it.
    pub fn cycle_control(&mut self) -> Control {
        self.control = self.control.next();
        self.control
    }

    /// The gait button: in single-leg mode the next leg, else the next gait (free, tripod,
    /// ripple, wave, free). Returns what it selected, for a notice.
    pub fn next_gait_or_leg(&mut self) -> String {
        if self.control == Control::SingleLeg {
            self.leg = (self.leg + 1) % hexapod_types::LEGS as u8;
            return format!(
                "leg {}",
                hexapod_types::robot::LEG_NAMES[usize::from(self.leg)]
            );
        }
        let now = GaitChoice::from_u8(self.gait).unwrap_or(GaitChoice::DEFAULT);
        let at = GaitChoice::ALL.iter().position(|g| *g == now).unwrap_or(0);
        let next = GaitChoice::ALL[(at + 1) % GaitChoice::ALL.len()];
        self.gait = next as u8;
        format!("gait {}", next.name())
    }

    /// The command's gait and what `sticks` command in the selected mode ([`Sticks::shape`]).
    pub fn apply(&self, sticks: &Sticks, limits: &StickLimits, cmd: &mut MotionCommand) {
        cmd.gait = self.gait;
        sticks.shape(self.control, self.leg, limits, cmd);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_dead_band_is_zero_inside_continuous_at_its_edge_and_full_at_full_scale() {
        for (db, full) in [(8.0, 100.0), (0.15, 1.0), (0.0, 1.0), (0.9, 1.0)] {
            for k in -300..=300 {
                let x = f64::from(k) / 200.0 * full;
                let y = dead_band(x, db, full);
                assert!((-1.0..=1.0).contains(&y), "{x}: {y}");
                if x.abs() <= db {
                    assert_eq!(y, 0.0);
                } else {
                    assert_eq!(y.signum(), x.signum());
                }
                if x.abs() >= full {
                    assert_eq!(y.abs(), 1.0, "{x}");
                }
            }
            // just past the edge, just above 0; monotonic outwards
            let e = dead_band(db + 1e-9 * full, db, full);
            assert!(e > 0.0 && e < 1e-6, "{db}: {e}");
            let mut last = 0.0;
            for k in 0..=100 {
                let y = dead_band(full * f64::from(k) / 100.0, db, full);
                assert!(y >= last);
                last = y;
            }
        }
    }

    #[test]
    fn no_direction_is_faster_than_straight_ahead() {
        for k in 0..360 {
            let a = f64::from(k).to_radians();
            for r in [0.0, 0.3, 1.0, 1.5] {
                let v = planar_velocity(r * a.cos(), r * a.sin(), 0.1);
                let speed = v[0].hypot(v[1]);
                assert!(speed <= 0.1 + 1e-12, "{k} deg, {r}: {speed}");
                if r <= 1.0 {
                    assert!((speed - 0.1 * r).abs() < 1e-12, "{k} deg, {r}: {speed}");
                }
                // the direction is kept
                if r > 0.0 {
                    assert!((v[1].atan2(v[0]) - a.sin().atan2(a.cos())).abs() < 1e-9);
                }
            }
        }
    }
}
