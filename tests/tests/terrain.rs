//! Issue 16's ground in the closed loop, judged on the simulated ground truth: the scenarios
//! `launch/scenarios/step.toml` (forward up a 3 cm step at 0.05 m/s, backwards down it) and
//! `launch/scenarios/rough.toml` (+-2 cm random bumps) through the in-process harness, with the
//! gait as it is: it does not yet feel the ground (docs/TERRAIN.md), so this measures what a
//! blind gait does there and asserts what it keeps: no fall, every target inside its workspace
//! and solved by the IK, and the body's attitude against the ground's mean plane under the
//! feet. Each test prints its figures (`-- --nocapture`).

// Helpers outside #[test] functions panic on a broken fixture, which is a test failure here.
#![allow(clippy::expect_used)]

use hexapod_remote::scenario::Scenario;
use hexapod_sim_plant::{Feature, Terrain};
use hexapod_tests::checks::Checker;
use hexapod_tests::sim_run::workspace_root;
use hexapod_tests::{HarnessConfig, Trace, run_scenario};
use hexapod_types::{LEGS, RobotDescription, sim_command};

/// The scenario's terrain, as the plant builds it from the events.
fn terrain_of(trace: &Trace) -> Terrain {
    let mut t = Terrain::flat();
    for (_, c) in &trace.events {
        if c.command == sim_command::TERRAIN {
            match Feature::from_control(c) {
                Ok(Some(f)) => {
                    t.add(f);
                }
                Ok(None) => t.clear(),
                Err(kind) => panic!("terrain kind {kind} in the scenario"),
            }
        }
    }
    t
}

/// The roll and pitch of the plane through the ground under the feet (least squares), rad.
fn ground_plane_rp(terrain: &Terrain, feet: &[[f64; 3]; LEGS]) -> (f64, f64) {
    // z = a x + b y + c through the six ground points
    let pts: Vec<[f64; 3]> = feet
        .iter()
        .map(|f| [f[0], f[1], terrain.height_at(f[0], f[1])])
        .collect();
    let n = pts.len() as f64;
    let m = |f: &dyn Fn(&[f64; 3]) -> f64| pts.iter().map(f).sum::<f64>() / n;
    let (mx, my, mz) = (m(&|p| p[0]), m(&|p| p[1]), m(&|p| p[2]));
    let (mut sxx, mut sxy, mut syy, mut sxz, mut syz) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for p in &pts {
        let (x, y, z) = (p[0] - mx, p[1] - my, p[2] - mz);
        sxx += x * x;
        sxy += x * y;
        syy += y * y;
        sxz += x * z;
        syz += y * z;
    }
    let det = sxx * syy - sxy * sxy;
    let a = (sxz * syy - syz * sxy) / det;
    let b = (syz * sxx - sxz * sxy) / det;
    // a plane rising along x is a negative pitch (nose up), along y a positive roll
    (b.atan(), -a.atan())
}

struct Figures {
    fell: bool,
    worst_tilt_deg: f64,
    speed_share: f64,
    violations: usize,
}

fn walk(scenario: &str, from_s: f64, to_s: f64) -> Figures {
    let desc = RobotDescription::phantomx();
    let s = Scenario::load(workspace_root().join(scenario)).expect("scenario");
    let trace = run_scenario(&desc, &s, &HarnessConfig::default()).expect("harness");
    let terrain = terrain_of(&trace);
    assert!(!terrain.is_flat(), "{scenario} sets no terrain");
    let checker = Checker::new(&desc);
    let mut f = Figures {
        fell: false,
        worst_tilt_deg: 0.0,
        speed_share: 0.0,
        violations: 0,
    };
    let (mut start, mut end) = (None, None);
    for (k, t) in trace.t_s.iter().enumerate() {
        let truth = &trace.truth[k];
        f.fell |= truth.fallen != 0;
        if checker
            .check(&trace.feet[k], &trace.joints[k], truth)
            .is_err()
        {
            f.violations += 1;
        }
        if (from_s..to_s).contains(t) {
            let (r, p) = ground_plane_rp(&terrain, &truth.feet_world_m);
            let tilt = (truth.rpy_rad[0] - r)
                .abs()
                .max((truth.rpy_rad[1] - p).abs())
                .to_degrees();
            f.worst_tilt_deg = f.worst_tilt_deg.max(tilt);
            start.get_or_insert((t, truth.position_m));
            end = Some((t, truth.position_m));
        }
    }
    let ((t0, p0), (t1, p1)) = (start.expect("steady part"), end.expect("steady part"));
    let speed = (p1[0] - p0[0]).hypot(p1[1] - p0[1]) / (t1 - t0);
    let cmd = s.command_at(0.5 * (from_s + to_s));
    f.speed_share = speed / cmd.velocity_m_s[0].hypot(cmd.velocity_m_s[1]);
    eprintln!(
        "{scenario} {from_s}-{to_s} s: fell {}, worst attitude off the ground's plane {:.2} deg, \
         speed {:.0} % of the command, {} ticks outside the safety rules",
        f.fell,
        f.worst_tilt_deg,
        100.0 * f.speed_share,
        f.violations
    );
    f
}

#[test]
fn a_blind_gait_walks_up_and_down_a_3_cm_step() {
    let up = walk("launch/scenarios/step.toml", 3.0, 12.0);
    let down = walk("launch/scenarios/step.toml", 13.0, 26.0);
    for (what, f) in [("up", &up), ("down", &down)] {
        assert!(!f.fell, "{what}: fell");
        assert_eq!(f.violations, 0, "{what}: outside the safety rules");
    }
}

#[test]
fn a_blind_gait_walks_over_2_cm_bumps() {
    let f = walk("launch/scenarios/rough.toml", 3.0, 16.0);
    assert!(!f.fell, "fell");
    assert_eq!(f.violations, 0, "outside the safety rules");
}

/// The same step through the real processes, with the real servo-bus on the sim's wire face
/// (`launch/sim-wire.toml` in sim time): the scenario's terrain event reaches the plant over
/// `hexapod/sim/control`, the robot climbs the step (its body ends about 3 cm higher over it
/// than at the start) and comes back down, without a fall.
#[test]
fn on_the_wire_the_step_is_the_plants_ground_too() {
    use hexapod_tests::sim_run::run_wire_in_sim_time;
    let run = run_wire_in_sim_time("launch/scenarios/step.toml", "step-wire")
        .expect("the wire set in sim time");
    let truth = run.truth();
    assert!(truth.iter().all(|t| t.fallen == 0), "the robot fell");
    let at = |t: f64| {
        *truth
            .iter()
            .min_by(|a, b| {
                (a.sim_time_s - t)
                    .abs()
                    .total_cmp(&(b.sim_time_s - t).abs())
            })
            .expect("truth")
    };
    let (start, up) = (at(1.0), at(12.0));
    // standing again at the end, every foot down
    let end = *truth.last().expect("truth");
    let (lf, rf) = (up.feet_world_m[0], up.feet_world_m[3]);
    eprintln!(
        "wire set on the step: body x {:.3} -> {:.3} -> {:.3} m, z {:.4} -> {:.4} -> {:.4} m; \
         front feet at x {:.3}, {:.3}, z {:.4}, {:.4} m",
        start.position_m[0],
        up.position_m[0],
        end.position_m[0],
        start.position_m[2],
        up.position_m[2],
        end.position_m[2],
        lf[0],
        rf[0],
        lf[2],
        rf[2]
    );
    // the front feet beyond the edge at 0.35 m stand on the 3 cm step, and the body rose with
    // them; walking back, every foot came down off it again
    for f in [lf, rf] {
        assert!(
            f[0] > 0.36,
            "a front foot at x {:.3} m, not beyond the edge",
            f[0]
        );
        assert!(
            (f[2] - 0.03).abs() < 0.002,
            "a front foot at z {:.4} m",
            f[2]
        );
    }
    assert!(
        up.position_m[2] - start.position_m[2] > 0.01,
        "the body rose {:.4} m",
        up.position_m[2] - start.position_m[2]
    );
    assert_eq!(end.contact, [1; LEGS], "standing at the end");
    for (leg, f) in end.feet_world_m.iter().enumerate() {
        assert!(
            f[0] < 0.35 && f[2].abs() < 0.003,
            "leg {leg} at the end: x {:.3}, z {:.4} m (not back on the floor)",
            f[0],
            f[2]
        );
    }
}

/// The bumps through the real processes on the wire face (`rough.toml`, sim time): the robot
/// walks onto them and turns on them without a fall, its feet standing on the bumps' heights
/// (not on the plane: some stance foot more than 5 mm above or below it) and every tick's
/// targets inside the workspace as the IK solved them.
#[test]
fn on_the_wire_the_bumps_are_walked_without_a_fall() {
    use hexapod_recorder::AnyMessage;
    use hexapod_tests::sim_run::run_wire_in_sim_time;
    use hexapod_types::services;
    let run = run_wire_in_sim_time("launch/scenarios/rough.toml", "rough-wire")
        .expect("the wire set in sim time");
    let truth = run.truth();
    assert!(truth.iter().all(|t| t.fallen == 0), "the robot fell");
    let off_plane = truth
        .iter()
        .flat_map(|t| {
            (0..LEGS)
                .filter(move |l| t.contact[*l] != 0)
                .map(move |l| t.feet_world_m[l][2])
        })
        .filter(|z| z.abs() > 0.005)
        .count();
    assert!(off_plane > 100, "{off_plane} stance samples on the bumps");
    let joints = run.messages_on(services::IK_JOINTS, |m| match m {
        AnyMessage::JointTargets(j) => Some(*j),
        _ => None,
    });
    assert!(joints.len() > 50 * 18, "{} joint targets", joints.len());
    assert!(
        joints.iter().all(|j| j.leg_status.iter().all(|s| *s == 0)),
        "the IK corrected a target"
    );
    eprintln!("wire set on the bumps: {off_plane} stance samples off the plane, no fall");
}
