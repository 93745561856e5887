//! The IK against the robot description's own tables, over dense grids: FK(IK(p)) = p across
//! every leg's workspace, IK(FK(q)) = q across the joint limits, and every workspace point solves
//! exactly (this validates `launch/robots/phantomx-mk2.toml`'s workspace rows against the IK and
//! the hard limits).
//!
//! The forward kinematics here is the shared-types [`KinematicChain`] (nalgebra isometries from
//! the description), not the IK's own [`hexapod_ik::Kinematics`]: a sign, offset or frame error in
//! the thesis's equations as the IK implements them cannot cancel against the same error in its
//! own FK. Targets go from the leg frame to the body through the chain's mount too.

// Test code: a failed expectation in a helper is the test failing, with its message.
#![allow(clippy::expect_used)]

use hexapod_ik::{Ik, IkOptions, Kinematics};
use hexapod_types::chain::KinematicChain;
use hexapod_types::{LEGS, RobotDescription, leg_status};

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// Every point of the workspace grid in the leg frame: each table depth and the midpoints between
/// rows (every 5 mm of depth), radii every 2.5 mm from inner to outer, bearings every 2.5 degrees
/// across the interval (about 8 mm at the outer radius).
fn workspace_grid(desc: &RobotDescription) -> Vec<[f64; 3]> {
    let rows = &desc.workspace.rows;
    let (b_lo, b_hi) = desc.bearing_limits_rad();
    let mut depths = Vec::new();
    for w in rows.windows(2) {
        depths.push(w[0][0]);
        depths.push(0.5 * (w[0][0] + w[1][0]));
    }
    depths.push(rows[rows.len() - 1][0]);
    let mut points = Vec::new();
    for depth in depths {
        let (inner, outer) = desc.workspace_at(depth);
        let n_r = ((outer - inner) / 0.0025).ceil() as usize;
        let n_b = ((b_hi - b_lo) / 2.5f64.to_radians()).ceil() as usize;
        for i in 0..=n_r {
            let r = inner + (outer - inner) * i as f64 / n_r as f64;
            for k in 0..=n_b {
                let b = b_lo + (b_hi - b_lo) * k as f64 / n_b as f64;
                points.push([r * b.cos(), r * b.sin(), -depth]);
            }
        }
    }
    points
}

#[test]
fn every_workspace_point_solves_exactly_without_clamping() {
    let desc = RobotDescription::phantomx();
    let mut ik = Ik::new(&desc, IkOptions::default());
    let chain = KinematicChain::new(&desc);
    let grid = workspace_grid(&desc);
    assert!(grid.len() > 3000, "grid too sparse: {}", grid.len());
    let mut failures = Vec::new();
    for leg in 0..LEGS {
        for p in &grid {
            let s = ik.solve_leg(leg, chain.leg_to_body(leg, *p));
            if s.status != leg_status::OK {
                failures.push(format!(
                    "{} depth {:.4} r {:.4} bearing {:.1} deg: status {} ticks {:?}",
                    desc.legs[leg].name,
                    -p[2],
                    p[0].hypot(p[1]),
                    p[1].atan2(p[0]).to_degrees(),
                    s.status,
                    s.ticks
                ));
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} workspace points do not solve exactly, e.g.:\n{}",
        failures.len(),
        failures[..failures.len().min(20)].join("\n")
    );
}

#[test]
fn fk_of_ik_returns_the_target_over_the_workspace() {
    let desc = RobotDescription::phantomx();
    let mut ik = Ik::new(&desc, IkOptions::default());
    let chain = KinematicChain::new(&desc);
    let mut worst_angles: f64 = 0.0;
    let mut worst_ticks: f64 = 0.0;
    let grid = workspace_grid(&desc);
    let mut checked = 0;
    for leg in 0..LEGS {
        // The workspace and, on top, the leg's default stance every 1 mm of body height, standing
        // and lifted by a swing's 30 mm.
        let (lo, hi) = desc.height_range_m();
        let n = ((hi - lo) / 0.001).round() as usize;
        let stance = (0..=n).flat_map(|i| {
            let h = lo + (hi - lo) * i as f64 / n as f64;
            let (r, b) = desc.stance_at(leg, h);
            [0.0, 0.03].map(|lift| [r * b.cos(), r * b.sin(), -h + lift])
        });
        for p_leg in grid.iter().copied().chain(stance) {
            checked += 1;
            let target = chain.leg_to_body(leg, p_leg);
            let s = ik.solve_leg(leg, target);
            worst_angles = worst_angles.max(dist(chain.foot_body(leg, s.angles_rad), target));
            // What the servos will do: the rounded ticks, each servo turning about its own axis.
            let mut ticks = [desc.servo.center_tick; 18];
            ticks[leg * 3..leg * 3 + 3].copy_from_slice(&s.ticks);
            worst_ticks = worst_ticks.max(dist(chain.feet_from_ticks(&ticks)[leg], target));
        }
    }
    assert!(checked > 20_000, "only {checked} targets checked");
    // The IK's equations and the chain agree to rounding: anything above a micrometre is a
    // convention or offset error, not arithmetic.
    assert!(worst_angles < 1e-6, "FK(IK(p)) off by {worst_angles} m");
    // Half a tick (0.15 deg) on each of three joints over a 0.25 m leg: about a millimetre.
    assert!(
        worst_ticks < 0.0015,
        "FK of the rounded ticks off by {worst_ticks} m"
    );
}

#[test]
fn ik_of_fk_returns_the_ticks_inside_the_limits() {
    let desc = RobotDescription::phantomx();
    let mut ik = Ik::new(&desc, IkOptions::default());
    let chain = KinematicChain::new(&desc);
    let tibia_offset = desc.geometry.tibia_offset_deg.to_radians();
    let mut checked = 0;
    for leg in 0..LEGS {
        let lim: [[u16; 2]; 3] = core::array::from_fn(|j| desc.tick_limits(leg, j));
        let mut coxa = lim[0][0];
        while coxa <= lim[0][1] {
            let mut femur = lim[1][0];
            while femur <= lim[1][1] {
                let mut tibia = lim[2][0];
                while tibia <= lim[2][1] {
                    let ticks = [coxa, femur, tibia];
                    let q: [f64; 3] =
                        core::array::from_fn(|j| desc.tick_to_angle(leg, j, f64::from(ticks[j])));
                    let p_leg = chain.foot_leg(leg, q);
                    // The thesis's IK has one knee branch (interior angle 0..180 deg) and no
                    // answer behind the coxa axis: only joints on that branch, foot in front.
                    let beta = tibia_offset - q[2];
                    let bearing = -q[0];
                    let radial = p_leg[0] * bearing.cos() + p_leg[1] * bearing.sin();
                    let on_branch = beta > 2f64.to_radians() && beta < 178f64.to_radians();
                    if on_branch && radial > 0.01 && q[0].abs() < 89f64.to_radians() {
                        let s = ik.solve_leg(leg, chain.leg_to_body(leg, p_leg));
                        assert_eq!(s.status, leg_status::OK, "{leg} {ticks:?}");
                        for j in 0..3 {
                            assert!(
                                s.ticks[j].abs_diff(ticks[j]) <= 1,
                                "leg {leg}: {ticks:?} came back as {:?}",
                                s.ticks
                            );
                        }
                        checked += 1;
                    }
                    tibia += 15;
                }
                femur += 15;
            }
            coxa += 40;
        }
    }
    assert!(checked > 10_000, "only {checked} joint sets checked");
}

/// The thesis's check, through the public API only: the CAD point of section 3.5 is 512/512/512
/// (+-1) on every leg, left and right.
#[test]
fn thesis_cad_point_is_centred_servos_on_every_leg() {
    let desc = RobotDescription::phantomx();
    let mut ik = Ik::new(&desc, IkOptions::default());
    let chain = KinematicChain::new(&desc);
    for leg in 0..LEGS {
        let s = ik.solve_leg(leg, chain.leg_to_body(leg, [0.2094, 0.0, -0.1114]));
        assert_eq!(s.status, leg_status::OK);
        assert!(
            s.ticks.iter().all(|t| t.abs_diff(512) <= 1),
            "{}: {:?}",
            desc.legs[leg].name,
            s.ticks
        );
    }
}

/// The default stance over the whole height table solves exactly on every leg, also lifted by
/// the 30 mm of a swing.
#[test]
fn default_stance_solves_exactly_at_every_height() {
    let desc = RobotDescription::phantomx();
    let mut ik = Ik::new(&desc, IkOptions::default());
    let chain = KinematicChain::new(&desc);
    let (lo, hi) = desc.height_range_m();
    for leg in 0..LEGS {
        for i in 0..=60 {
            let h = lo + (hi - lo) * f64::from(i) / 60.0;
            let (r, b) = desc.stance_at(leg, h);
            let p = chain.leg_to_body(leg, [r * b.cos(), r * b.sin(), -h]);
            let s = ik.solve_leg(leg, p);
            assert_eq!(s.status, leg_status::OK, "leg {leg} height {h}");
            assert!(dist(chain.foot_body(leg, s.angles_rad), p) < 1e-9);
            // The robot file's promise: a leg standing at its default can lift by a swing's 30 mm.
            let lifted = [p[0], p[1], p[2] + 0.03];
            let s = ik.solve_leg(leg, lifted);
            assert_eq!(s.status, leg_status::OK, "leg {leg} height {h} lifted");
        }
    }
}

/// The description's workspace rows against the IK's own reach, measured as the robot file says
/// they were (8 ticks inside the limits on every leg, then 10 mm added inside and 15 mm taken off
/// outside): every row lies inside that band, and no more than a millimetre inside it (so the
/// table does not waste reach either). Rows whose inner radius is the table's floor are only
/// checked to lie outside the measured inner radius.
#[test]
fn workspace_rows_match_the_ik_reach_with_the_stated_margins() {
    let desc = RobotDescription::phantomx();
    let floor = desc
        .workspace
        .rows
        .iter()
        .map(|r| r[1])
        .fold(f64::INFINITY, f64::min);
    for row in &desc.workspace.rows {
        let [depth, inner, outer] = *row;
        let (reach_in, reach_out) =
            hexapod_ik::reach::radial_reach(&desc, depth, 8.0).expect("every row is reachable");
        let (want_in, want_out) = (reach_in + 0.010, reach_out - 0.015);
        // 0.1 mm: the scan's resolution.
        assert!(
            inner >= want_in - 0.0001,
            "depth {depth}: inner {inner} < {want_in}"
        );
        assert!(
            outer <= want_out + 0.0001,
            "depth {depth}: outer {outer} > {want_out}"
        );
        assert!(
            outer >= want_out - 0.001,
            "depth {depth}: outer {outer} wastes reach ({want_out})"
        );
        if inner > floor {
            assert!(
                inner <= want_in + 0.001,
                "depth {depth}: inner {inner} wastes reach ({want_in})"
            );
        }
    }
}

/// The workspace keeps the legs away from the stretched (singular) pose: inside it, 1 mm of foot
/// motion, outward or down, never needs more than 10 ticks (3 deg) on any servo, so a foot
/// trajectory inside the workspace never turns into a servo jump. (Outside it, near full stretch,
/// the same millimetre can take 40 ticks.)
#[test]
fn small_foot_motions_inside_the_workspace_are_small_servo_motions() {
    let desc = RobotDescription::phantomx();
    let mut ik = Ik::new(&desc, IkOptions::default());
    let chain = KinematicChain::new(&desc);
    let rows = &desc.workspace.rows;
    let (d_lo, d_hi) = (rows[0][0], rows[rows.len() - 1][0]);
    let (b_lo, b_hi) = desc.bearing_limits_rad();
    let mut worst = 0;
    for leg in 0..LEGS {
        for b in [b_lo, 0.0, b_hi] {
            let mut depth = d_lo;
            while depth <= d_hi - 0.001 {
                let (inner, outer) = desc.workspace_at(depth);
                let (inner2, outer2) = desc.workspace_at(depth + 0.001);
                let mut r = inner.max(inner2);
                while r <= outer.min(outer2) - 0.001 {
                    let at =
                        |r: f64, d: f64| chain.leg_to_body(leg, [r * b.cos(), r * b.sin(), -d]);
                    let here = ik.solve_leg(leg, at(r, depth)).ticks;
                    let out = ik.solve_leg(leg, at(r + 0.001, depth)).ticks;
                    let down = ik.solve_leg(leg, at(r, depth + 0.001)).ticks;
                    for j in 0..3 {
                        worst = worst
                            .max(here[j].abs_diff(out[j]))
                            .max(here[j].abs_diff(down[j]));
                    }
                    r += 0.001;
                }
                depth += 0.001;
            }
        }
    }
    assert!(
        worst <= 10,
        "1 mm of foot motion moved a servo {worst} ticks"
    );
}

/// The IK's own forward kinematics (its frames and the thesis's planar equations) agrees with the
/// chain over the whole joint range of every leg, so either can draw a leg; the chain is the one
/// to use outside the IK.
#[test]
fn the_iks_own_fk_agrees_with_the_chain_everywhere() {
    let desc = RobotDescription::phantomx();
    let kin = Kinematics::new(&desc);
    let chain = KinematicChain::new(&desc);
    let mut worst: f64 = 0.0;
    for leg in 0..LEGS {
        for c in -8..=8 {
            for f in -12..=12 {
                for t in -12..=12 {
                    let q = [0.2 * f64::from(c), 0.25 * f64::from(f), 0.25 * f64::from(t)];
                    let a = kin.leg_points_body(leg, q);
                    let b = chain.leg_points_body(leg, q);
                    for k in 0..4 {
                        worst = worst.max(dist(a[k], b[k]));
                    }
                }
            }
        }
    }
    assert!(
        worst < 1e-12,
        "the IK's FK and the chain differ by {worst} m"
    );
}
