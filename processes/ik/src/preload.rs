//! Leading the servos by the sag the body's weight will give them.
//!
//! An AX-12A holds its goal like a spring: under an external torque `tau` its horn stands
//! `tau / K` off the goal, with `K` the stall torque over the compliance slope (1.5 N m at 32
//! ticks, the register's default; thesis Figures 4.2 and 4.3). On a PhantomX's stance femur that
//! is about 8 ticks with six feet down and about twice that on a tripod: it moves from leg to leg
//! with every lift, and the body tips by a degree or two within each stride (measured in the
//! simulator, whose servos sag as the thesis's do: the body's tilt while walking on the level
//! fell from 2.5 to 0.3 degrees with servos 32 times stiffer).
//!
//! So the IK sends each stance servo its goal less the sag it predicts: the weight shared among
//! the feet the gait has on the ground (vertical forces balancing the weight and its moments about
//! the centre of mass, [`hexapod_types::geometry::support_forces`], the model the simulator's loads
//! come from too), each foot's force through its leg's Jacobian to joint torques, over the
//! stiffness. The horn then stands where the IK wanted it; the joint angles the IK publishes stay
//! those (where the horn stands), the goal ticks carry the lead.
//!
//! A model, not a measurement: the servos' present load would answer a tick late and carry the
//! servos' own tracking error, while the gait knows which feet stand as it plans them. What it
//! cannot know (a foot on a bump carrying more, the weight on a slope pushing sideways) stays a
//! sag, as before.

use hexapod_types::geometry::{centre_of_mass, support_forces};
use hexapod_types::{JOINTS, LEGS, RobotDescription};

use crate::Kinematics;

/// Standard gravity, m/s^2.
const GRAVITY: f64 = 9.80665;

/// The servos' compliance the lead is computed for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Preload {
    /// Torque at full output, N m (AX-12A: 1.5 at 12 V).
    pub stall_torque_nm: f64,
    /// Position error at which a servo gives its stall torque, ticks (the AX-12A's default
    /// compliance slope, 32).
    pub full_torque_error_ticks: f64,
    /// How much of the predicted sag to lead by (1: all of it; 0: none).
    pub gain: f64,
    /// How fast a joint's lead may change, ticks per second: a foot that lifts or lands moves the
    /// weight over the servos' lag, not at once, and the goals must not step further than the
    /// servo bus's limiter lets through (the planned steps already use most of it).
    pub rate_ticks_s: f64,
}

impl Default for Preload {
    /// The AX-12A's: 1.5 N m reached 32 ticks off the goal, the whole sag led, changing by at
    /// most 150 ticks/s (3 ticks in a 50 Hz period: a tripod's lift moves about 7 ticks of lead).
    fn default() -> Self {
        Self {
            stall_torque_nm: 1.5,
            full_torque_error_ticks: 32.0,
            gain: 1.0,
            rate_ticks_s: 150.0,
        }
    }
}

impl Preload {
    /// Whether the numbers make sense (finite, a positive stiffness, a gain in 0..=1).
    pub fn is_valid(&self) -> bool {
        self.stall_torque_nm.is_finite()
            && self.stall_torque_nm > 0.0
            && self.full_torque_error_ticks.is_finite()
            && self.full_torque_error_ticks > 0.0
            && (0.0..=1.0).contains(&self.gain)
            && self.rate_ticks_s.is_finite()
            && self.rate_ticks_s > 0.0
    }

    /// `target` as the lead may reach it from `last` in `period_s` ([`Preload::rate_ticks_s`]).
    pub fn ramp(
        &self,
        desc: &RobotDescription,
        last: &[f64; JOINTS],
        target: &[f64; JOINTS],
        period_s: f64,
    ) -> [f64; JOINTS] {
        let step = self.rate_ticks_s * period_s * desc.rad_per_tick();
        core::array::from_fn(|i| target[i].clamp(last[i] - step, last[i] + step))
    }

    /// The servos' holding stiffness, N m per radian of joint angle.
    pub fn stiffness_nm_per_rad(&self, desc: &RobotDescription) -> f64 {
        self.stall_torque_nm / (self.full_torque_error_ticks * desc.rad_per_tick())
    }

    /// The lead of every joint, radians (`leg * 3 + joint`, to add to the goal's angle), for the
    /// legs at `angles` (where the horns are to stand) with the feet `standing` on the ground,
    /// the weight along the body's -z.
    pub fn lead_rad(
        &self,
        desc: &RobotDescription,
        kin: &Kinematics,
        angles: &[[f64; 3]; LEGS],
        standing: &[bool; LEGS],
    ) -> [f64; JOINTS] {
        let mut lead = [0.0; JOINTS];
        if self.gain == 0.0 || !standing.iter().any(|s| *s) {
            return lead;
        }
        let legs: [[[f64; 3]; 4]; LEGS] =
            core::array::from_fn(|leg| kin.leg_points_body(leg, angles[leg]));
        let com = centre_of_mass(&desc.mass, &legs);
        let feet = legs.map(|p| [p[3][0], p[3][1]]);
        let weight = desc.mass.total_kg * GRAVITY;
        let forces = support_forces(&feet, standing, [com[0], com[1]], weight);
        let k = self.stiffness_nm_per_rad(desc);
        let max = self.full_torque_error_ticks * desc.rad_per_tick();
        for leg in (0..LEGS).filter(|l| forces[*l] > 0.0) {
            for j in 0..3 {
                // The torque of the ground's push (up the body's z) about the joint: the
                // foot's height change per radian of the joint, by central differences.
                const H: f64 = 1e-6;
                let mut a = angles[leg];
                a[j] += H;
                let up = kin.fk_body(leg, a)[2];
                a[j] -= 2.0 * H;
                let down = kin.fk_body(leg, a)[2];
                let torque = forces[leg] * (up - down) / (2.0 * H);
                // The horn yields along the torque: lead against it. No further than the
                // stall's error: past the stall torque the servo gives way whatever its goal.
                lead[leg * 3 + j] = (-self.gain * torque / k).clamp(-max, max);
            }
        }
        lead
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn standing_angles(desc: &RobotDescription, kin: &Kinematics) -> [[f64; 3]; LEGS] {
        let h = desc.stance.default_height_m;
        core::array::from_fn(|leg| {
            let (r, b) = desc.stance_at(leg, h);
            kin.ik_leg_frame([r * b.cos(), r * b.sin(), -h])
                .expect("the default stance is reachable")
        })
    }

    #[test]
    fn the_lead_is_the_torque_over_the_stiffness_against_the_weight() {
        let desc = RobotDescription::phantomx();
        let kin = Kinematics::new(&desc);
        let angles = standing_angles(&desc, &kin);
        let p = Preload::default();
        let all = p.lead_rad(&desc, &kin, &angles, &[true; LEGS]);
        let k = p.stiffness_nm_per_rad(&desc);
        // The leads' torques, through each foot's vertical lever, carry the whole weight: the
        // sum over the legs of (femur torque / femur lever) is the weight.
        let weight = desc.mass.total_kg * GRAVITY;
        let mut carried = 0.0;
        for leg in 0..LEGS {
            let mut a = angles[leg];
            a[1] += 1e-6;
            let dz = (kin.fk_body(leg, a)[2] - kin.fk_body(leg, angles[leg])[2]) / 1e-6;
            carried += -all[leg * 3 + 1] * k / dz;
            // a vertical push turns no coxa about its vertical axis
            assert!(all[leg * 3].abs() < 1e-9, "{:?}", all);
        }
        assert!(
            (carried - weight).abs() < 1e-3 * weight,
            "{carried} N of {weight}"
        );
        // Every stance femur leads by some ticks, as a 1.8 kg PhantomX's sag is (about 8 ticks
        // with six feet down).
        for leg in 0..LEGS {
            let ticks = all[leg * 3 + 1].abs() / desc.rad_per_tick();
            assert!((2.0..20.0).contains(&ticks), "leg {leg}: {ticks} ticks");
        }
    }

    #[test]
    fn a_tripod_leads_by_twice_six_feet_and_a_foot_in_the_air_by_nothing() {
        let desc = RobotDescription::phantomx();
        let kin = Kinematics::new(&desc);
        let angles = standing_angles(&desc, &kin);
        let p = Preload::default();
        let six = p.lead_rad(&desc, &kin, &angles, &[true; LEGS]);
        let tripod = [true, false, true, false, true, false];
        let three = p.lead_rad(&desc, &kin, &angles, &tripod);
        for leg in 0..LEGS {
            let (a, b) = (three[leg * 3 + 1], six[leg * 3 + 1]);
            if tripod[leg] {
                // the middle foot of a tripod carries more than a third, the corners less:
                // together twice what they carried with six down
                assert!(a.abs() > b.abs(), "leg {leg}: {a} against {b}");
            } else {
                assert_eq!(&three[leg * 3..leg * 3 + 3], &[0.0; 3]);
            }
        }
        let sum =
            |l: &[f64; JOINTS], legs: &[usize]| legs.iter().map(|g| l[g * 3 + 1]).sum::<f64>();
        let ratio = sum(&three, &[0, 2, 4]) / sum(&six, &[0, 2, 4]);
        assert!((1.6..2.4).contains(&ratio), "{ratio}");
        // no foot down, or no gain: no lead
        assert_eq!(
            p.lead_rad(&desc, &kin, &angles, &[false; LEGS]),
            [0.0; JOINTS]
        );
        let off = Preload { gain: 0.0, ..p };
        assert_eq!(
            off.lead_rad(&desc, &kin, &angles, &[true; LEGS]),
            [0.0; JOINTS]
        );
    }

    #[test]
    fn nonsense_numbers_are_not_valid() {
        assert!(Preload::default().is_valid());
        for bad in [
            Preload {
                stall_torque_nm: 0.0,
                ..Preload::default()
            },
            Preload {
                full_torque_error_ticks: f64::NAN,
                ..Preload::default()
            },
            Preload {
                gain: 1.5,
                ..Preload::default()
            },
            Preload {
                gain: -0.1,
                ..Preload::default()
            },
            Preload {
                rate_ticks_s: 0.0,
                ..Preload::default()
            },
        ] {
            assert!(!bad.is_valid(), "{bad:?}");
        }
    }

    #[test]
    fn the_lead_moves_towards_its_target_by_the_rate_at_most() {
        let desc = RobotDescription::phantomx();
        let p = Preload::default();
        let tick = desc.rad_per_tick();
        let last = [0.0; JOINTS];
        let mut target = [0.0; JOINTS];
        target[1] = -7.0 * tick;
        target[2] = 1.0 * tick;
        let next = p.ramp(&desc, &last, &target, 0.02);
        // 150 ticks/s over 20 ms: 3 ticks; a target closer than that is reached
        assert!((next[1] + 3.0 * tick).abs() < 1e-12, "{}", next[1] / tick);
        assert!((next[2] - tick).abs() < 1e-12);
        assert_eq!(next[0], 0.0);
        let mut lead = last;
        for _ in 0..3 {
            lead = p.ramp(&desc, &lead, &target, 0.02);
        }
        assert_eq!(lead, target);
    }
}
