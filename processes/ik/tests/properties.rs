//! Property tests: whatever the foot targets (f64 or f32 values, NaN, infinities, huge, tiny), the
//! IK's ticks stay inside the description's hard limits, nothing is NaN, the status tells the
//! truth (OK reaches the target, PROJECTED stays on its bearing and is the nearest reachable
//! point, KEPT_LAST repeats the previous answer), and smoothing never sends 0.
//!
//! "Reaches" is measured with the shared-types [`KinematicChain`], not the IK's own FK, so the
//! IK's equations are checked against an independent model of the robot.

// Test code: a failed expectation in a helper is the test failing, with its message.
#![allow(clippy::expect_used)]

use hexapod_ik::{Ik, IkOptions, LegSolution, Preload};
use hexapod_types::chain::KinematicChain;
use hexapod_types::{FootTargets, JOINTS, LEGS, RobotDescription, leg_status, phase};
use proptest::prelude::*;

fn any_coordinate() -> impl Strategy<Value = f64> {
    prop_oneof![
        // Every f64 bit pattern class: NaN, infinities, subnormals, huge.
        proptest::num::f64::ANY,
        // Every f32 widened, as a sender in single precision would produce.
        proptest::num::f32::ANY.prop_map(f64::from),
        // Plausible values, where statuses other than PROJECTED live.
        -0.4f64..0.4,
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(f64::MAX),
        Just(f64::MIN),
        Just(0.0),
    ]
}

fn any_point() -> impl Strategy<Value = [f64; 3]> {
    [any_coordinate(), any_coordinate(), any_coordinate()]
}

fn check_in_limits(
    desc: &RobotDescription,
    leg: usize,
    s: &LegSolution,
) -> Result<(), TestCaseError> {
    for j in 0..3 {
        let [lo, hi] = desc.tick_limits(leg, j);
        prop_assert!(
            (lo..=hi).contains(&s.ticks[j]),
            "leg {leg} joint {j}: tick {} outside [{lo}, {hi}]",
            s.ticks[j]
        );
        prop_assert!(s.angles_rad[j].is_finite(), "angle {j} not finite: {s:?}");
        // Angles and ticks describe the same pose (to the rounding).
        let t = desc.angle_to_tick(leg, j, s.angles_rad[j]);
        prop_assert!((t - f64::from(s.ticks[j])).abs() <= 0.5 + 1e-9, "{s:?}");
    }
    prop_assert!(
        s.status <= leg_status::CLAMPED,
        "unknown status {}",
        s.status
    );
    Ok(())
}

/// The foot in the femur-tibia plane at coxa 0, `[out from the femur joint, up]`, by the chain.
fn planar(
    chain: &KinematicChain,
    desc: &RobotDescription,
    leg: usize,
    femur: f64,
    tibia: f64,
) -> [f64; 2] {
    let p = chain.foot_leg(leg, [0.0, femur, tibia]);
    [p[0] - desc.geometry.coxa_m, p[2]]
}

/// `([femur, tibia] rad, [out from the femur joint, up] m)` pairs of one leg.
type LimitGrid = Vec<([f64; 2], [f64; 2])>;

/// Per leg, a 121 x 121 grid of femur and tibia angles over the limits (on the IK's knee branch:
/// interior knee angle 0..180 deg) with the foot in the plane, leaving out feet behind the coxa
/// axis (not a place the IK answers with). Computed once: the chain is not cheap in a debug build.
fn limit_grids() -> &'static [LimitGrid; LEGS] {
    static GRIDS: std::sync::OnceLock<[LimitGrid; LEGS]> = std::sync::OnceLock::new();
    GRIDS.get_or_init(|| {
        let desc = RobotDescription::phantomx();
        let chain = KinematicChain::new(&desc);
        let tibia_offset_rad = desc.geometry.tibia_offset_deg.to_radians();
        core::array::from_fn(|leg| {
            let lim = |j| {
                let [lo, hi] = desc.tick_limits(leg, j);
                let a = desc.tick_to_angle(leg, j, f64::from(lo));
                let b = desc.tick_to_angle(leg, j, f64::from(hi));
                (a.min(b), a.max(b))
            };
            let (f_lo, f_hi) = lim(1);
            let (t_lo, t_hi) = lim(2);
            let t_lo = t_lo.max(tibia_offset_rad - core::f64::consts::PI);
            let t_hi = t_hi.min(tibia_offset_rad);
            let n = 120;
            let mut grid = Vec::new();
            for i in 0..=n {
                for k in 0..=n {
                    let f = f_lo + (f_hi - f_lo) * f64::from(i) / f64::from(n);
                    let t = t_lo + (t_hi - t_lo) * f64::from(k) / f64::from(n);
                    let p = planar(&chain, &desc, leg, f, t);
                    if p[0] >= -desc.geometry.coxa_m {
                        grid.push(([f, t], p));
                    }
                }
            }
            grid
        })
    })
}

fn dist2(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn every_tick_is_inside_the_limits_and_nothing_is_nan(
        feet in proptest::array::uniform6(any_point()),
        smoothing in any::<bool>(),
        standing in proptest::array::uniform6(any::<bool>()),
    ) {
        let desc = RobotDescription::phantomx();
        let mut ik = Ik::new(&desc, IkOptions { smoothing, period_s: 0.02, preload: None });
        // the same with the sag led, on the feet `standing`
        // (at once: the rate limit would keep the lead under its stall bound on two calls)
        let fast = Preload { rate_ticks_s: 1e6, ..Preload::default() };
        let mut led = Ik::new(&desc, IkOptions { smoothing, preload: Some(fast), ..IkOptions::default() });
        let t = FootTargets { feet_m: feet, ..Default::default() };
        let phases = standing.map(|s| if s { phase::STANCE } else { phase::SWING });
        let t_led = FootTargets { phase: phases, ..t };
        // Twice: the second answer also exercises KEPT_LAST after a first answer and smoothing
        // with a previous goal.
        for _ in 0..2 {
            let out = ik.solve(&t);
            let out_led = led.solve(&t_led);
            // the lead changes the goals only, of the standing legs, by less than the stall's
            // error, and keeps them inside the limits
            prop_assert_eq!(out_led.angles_rad, out.angles_rad);
            for i in 0..JOINTS {
                let [lo, hi] = desc.tick_limits(i / 3, i % 3);
                let g = out_led.goal_ticks[i];
                prop_assert!((lo..=hi).contains(&g), "{i}: {g}");
                let d = g.abs_diff(out.goal_ticks[i]);
                prop_assert!(d <= 33 && (standing[i / 3] || d == 0), "{i}: {d} ticks");
            }
            for leg in 0..LEGS {
                let s = LegSolution {
                    angles_rad: core::array::from_fn(|j| out.angles_rad[leg * 3 + j]),
                    ticks: core::array::from_fn(|j| out.goal_ticks[leg * 3 + j]),
                    status: out.leg_status[leg],
                };
                check_in_limits(&desc, leg, &s)?;
            }
            if smoothing {
                prop_assert!(out.moving_speed.iter().all(|v| (1..=1023).contains(v)), "{:?}", out.moving_speed);
            } else {
                prop_assert_eq!(out.moving_speed, [0u16; JOINTS]);
            }
        }
    }

    #[test]
    fn the_status_tells_the_truth(leg in 0usize..LEGS, p_leg in any_point()) {
        let desc = RobotDescription::phantomx();
        let chain = KinematicChain::new(&desc);
        let mut ik = Ik::new(&desc, IkOptions::default());
        let before = ik.last_solution(leg);
        let target = chain.leg_to_body(leg, p_leg);
        let s = ik.solve_leg(leg, target);
        check_in_limits(&desc, leg, &s)?;
        let reached = chain.foot_body(leg, s.angles_rad);
        match s.status {
            leg_status::OK => {
                let d = (0..3).map(|i| (reached[i] - target[i]).powi(2)).sum::<f64>().sqrt();
                prop_assert!(d < 1e-6, "OK but {d} m off: {target:?} -> {reached:?}");
            }
            leg_status::PROJECTED => {
                // The coxa keeps the target's bearing (the target itself may have been huge),
                // and the foot lies in that bearing's vertical plane.
                let r_target = p_leg[0].hypot(p_leg[1]);
                if r_target > 1e-6 {
                    let coxa_bearing = -s.angles_rad[0];
                    let target_bearing = p_leg[1].atan2(p_leg[0]);
                    let diff = hexapod_ik::kinematics::wrap_pi(coxa_bearing - target_bearing);
                    prop_assert!(diff.abs() < 1e-6, "bearing moved by {diff} rad");
                }
                let foot = chain.foot_leg(leg, s.angles_rad);
                let (sb, cb) = (-s.angles_rad[0]).sin_cos();
                prop_assert!((foot[1] * cb - foot[0] * sb).abs() < 1e-9, "foot off the plane: {foot:?}");
                // Projecting is idempotent: the reached point is reachable and solves to itself.
                let again = ik.solve_leg(leg, reached);
                prop_assert!(again.status == leg_status::OK || again.status == leg_status::PROJECTED);
                for j in 0..3 {
                    prop_assert!(again.ticks[j].abs_diff(s.ticks[j]) <= 1, "{again:?} vs {s:?}");
                }
                let d = (0..3).map(|i| (chain.foot_body(leg, again.angles_rad)[i] - reached[i]).powi(2)).sum::<f64>().sqrt();
                prop_assert!(d < 1e-6, "re-solving the projected point moved it by {d} m");
            }
            leg_status::KEPT_LAST => {
                prop_assert_eq!(s.ticks, before.ticks);
                prop_assert_eq!(s.angles_rad, before.angles_rad);
            }
            _ => prop_assert!(false, "CLAMPED cannot happen on the PhantomX (coxa range > +-90 deg): {s:?}"),
        }
    }

}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    /// The answer is the nearest reachable point of the bearing's plane (the target itself when
    /// it is reachable): no joint pair on a fine grid of the limits (on the IK's knee branch, foot
    /// not behind the coxa axis) comes closer to the target.
    #[test]
    fn projection_is_the_nearest_reachable_point(
        leg in 0usize..LEGS,
        radial in prop_oneof![Just(0.0), 0.0f64..0.06, 0.0f64..0.45],
        h in -0.35f64..0.35,
    ) {
        let desc = RobotDescription::phantomx();
        let chain = KinematicChain::new(&desc);
        let mut ik = Ik::new(&desc, IkOptions::default());
        let target = chain.leg_to_body(leg, [radial, 0.0, h]);
        let s = ik.solve_leg(leg, target);
        prop_assert!(s.status == leg_status::OK || s.status == leg_status::PROJECTED, "{s:?}");
        let coxa_m = desc.geometry.coxa_m;
        let xi_target = [radial - coxa_m, h];
        let got = planar(&chain, &desc, leg, s.angles_rad[1], s.angles_rad[2]);
        let best = dist2(got, xi_target);
        for &([f, t], p) in &limit_grids()[leg] {
            let d = dist2(p, xi_target);
            prop_assert!(d >= best - 1e-12, "({f}, {t}) is closer: {} < {}", d.sqrt(), best.sqrt());
        }
    }
}
