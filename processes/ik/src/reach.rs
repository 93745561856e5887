//! The legs' radial reach at a foot depth, measured the way the thesis measures its workspace
//! (section 3.6: "pushing the leg IK to its limit for discrete heights of 10 mm"): the IK's
//! solutions whose femur and tibia ticks stay a margin inside the hard limits on every leg.
//!
//! It exists so that a robot description's `[workspace] rows` can be produced for a new robot
//! (`hexapod-ik reach`) and checked against the IK, instead of being copied by hand.

use hexapod_types::{LEGS, RobotDescription};

use crate::kinematics::Kinematics;

/// Radial step of the scan, metres.
const STEP_M: f64 = 0.0001;

/// The band of horizontal distances from the coxa axis `(inner, outer)`, metres, at which a foot
/// `depth_m` below the coxa axis solves on every leg with femur and tibia at least
/// `margin_ticks` inside their limits: the outermost reachable radius and every radius inward
/// that stays reachable. `None` if no radius does. Scanned every 0.1 mm.
pub fn radial_reach(
    desc: &RobotDescription,
    depth_m: f64,
    margin_ticks: f64,
) -> Option<(f64, f64)> {
    let kin = Kinematics::new(desc);
    let g = *kin.geometry();
    let max_r = g.coxa_m + g.femur_m + g.tibia_m;
    let n = (max_r / STEP_M).ceil() as usize;
    let feasible = |r: f64| {
        kin.planar_ik(r - g.coxa_m, -depth_m)
            .is_some_and(|[femur, tibia]| {
                (0..LEGS).all(|leg| {
                    [(1, femur), (2, tibia)].iter().all(|&(joint, angle)| {
                        let [lo, hi] = desc.tick_limits(leg, joint);
                        let t = desc.angle_to_tick(leg, joint, angle);
                        t >= f64::from(lo) + margin_ticks && t <= f64::from(hi) - margin_ticks
                    })
                })
            })
    };
    // From the outside in: the outermost reachable radius, then inward while it stays reachable.
    // Deep feet may also be reachable again right under the coxa; that separate patch is not a
    // place to walk (the body is above it), so it is not part of the band.
    let outer = (1..=n)
        .rev()
        .map(|i| i as f64 * STEP_M)
        .find(|r| feasible(*r))?;
    let mut inner = outer;
    while inner - STEP_M > 0.0 && feasible(inner - STEP_M) {
        inner -= STEP_M;
    }
    Some((inner, outer))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reach_shrinks_with_the_margin_and_stays_inside_the_segments() {
        let desc = RobotDescription::phantomx();
        let (a_in, a_out) = radial_reach(&desc, 0.09, 0.0).expect("reachable at 90 mm");
        let (b_in, b_out) = radial_reach(&desc, 0.09, 30.0).expect("reachable at 90 mm");
        assert!(
            a_in <= b_in && b_out <= a_out,
            "{a_in} {a_out} {b_in} {b_out}"
        );
        assert!(a_out < 0.053 + 0.066 + 0.133);
        assert_eq!(
            radial_reach(&desc, 0.5, 0.0),
            None,
            "0.5 m is below any foot"
        );
    }
}
