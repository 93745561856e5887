//! Issue 16's ground in the closed loop, judged on the simulated ground truth: the scenarios
//! `launch/scenarios/step.toml` (forward up a 3 cm step at 0.05 m/s, backwards down it) and
//! `launch/scenarios/rough.toml` (+-2 cm random bumps) through the in-process harness, with the
//! gait feeling the ground through the servos' loads (`hexapod_gait::GroundConfig`,
//! docs/TERRAIN.md) and blind, for comparison. Both keep: no fall, every target inside its
//! workspace and solved by the IK. Feeling the ground, the issue's bounds are asserted: the body
//! within 3 degrees of the plane of the ground under its standing feet on 99 % of the ticks,
//! and the speed within 15 % of the command. Each test prints its figures, the worst tick's
//! attitude among them (`-- --nocapture`).

// Helpers outside #[test] functions panic on a broken fixture, which is a test failure here.
#![allow(clippy::expect_used)]

use hexapod_gait::GaitConfig;
use hexapod_remote::scenario::Scenario;
use hexapod_sim_plant::{Feature, Terrain};
use hexapod_tests::checks::Checker;
use hexapod_tests::sim_run::workspace_root;
use hexapod_tests::{HarnessConfig, Trace, run_scenario};
use hexapod_types::geometry::plane_fit;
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

/// The roll and pitch of the terrain's mean plane under the robot, rad: the least-squares plane
/// of the ground over the rectangle the six feet span (sampled every 1 cm), so the reference
/// moves smoothly with the robot instead of jumping when a swinging foot crosses an edge.
fn ground_plane_rp(terrain: &Terrain, feet: &[[f64; 3]; LEGS]) -> (f64, f64) {
    let lo = |k: usize| feet.iter().map(|f| f[k]).fold(f64::INFINITY, f64::min);
    let hi = |k: usize| feet.iter().map(|f| f[k]).fold(f64::NEG_INFINITY, f64::max);
    let (x0, x1, y0, y1) = (lo(0), hi(0), lo(1), hi(1));
    let (nx, ny) = (
        ((x1 - x0) / 0.01).ceil().max(1.0) as usize,
        ((y1 - y0) / 0.01).ceil().max(1.0) as usize,
    );
    let mut pts = Vec::with_capacity((nx + 1) * (ny + 1));
    for i in 0..=nx {
        for j in 0..=ny {
            let x = x0 + (x1 - x0) * i as f64 / nx as f64;
            let y = y0 + (y1 - y0) * j as f64 / ny as f64;
            pts.push([x, y, terrain.height_at(x, y)]);
        }
    }
    plane_rp(&pts)
}

/// The roll and pitch of the plane through the ground under the standing feet (the gait's
/// stance phase; least squares), rad.
fn support_plane_rp(terrain: &Terrain, feet: &[[f64; 3]; LEGS], phase: &[u8; LEGS]) -> (f64, f64) {
    let pts: Vec<[f64; 3]> = (0..LEGS)
        .filter(|l| phase[*l] == hexapod_types::phase::STANCE)
        .map(|l| {
            [
                feet[l][0],
                feet[l][1],
                terrain.height_at(feet[l][0], feet[l][1]),
            ]
        })
        .collect();
    plane_rp(&pts)
}

/// The roll and pitch of the least-squares plane through `pts`, rad.
fn plane_rp(pts: &[[f64; 3]]) -> (f64, f64) {
    let [_, along_x, along_y] = plane_fit(pts).expect("points");
    // a plane rising along x is a negative pitch (nose up), along y a positive roll
    (along_y.atan(), -along_x.atan())
}

struct Figures {
    fell: bool,
    worst_tilt_deg: f64,
    worst_footprint_tilt_deg: f64,
    /// The attitude off the support plane at the 99th percentile of the ticks, degrees.
    p99_tilt_deg: f64,
    /// The share of the ticks with the attitude more than 3 degrees off it.
    over_3_deg: f64,
    speed_share: f64,
    violations: usize,
}

fn walk(scenario: &str, from_s: f64, to_s: f64, feel: bool) -> Figures {
    let desc = RobotDescription::phantomx();
    let s = Scenario::load(workspace_root().join(scenario)).expect("scenario");
    let mut gait = GaitConfig::default();
    gait.ground.enabled = feel;
    let config = HarnessConfig {
        gait: Some(gait),
        ..HarnessConfig::default()
    };
    let trace = run_scenario(&desc, &s, &config).expect("harness");
    let terrain = terrain_of(&trace);
    assert!(!terrain.is_flat(), "{scenario} sets no terrain");
    let checker = Checker::new(&desc);
    let mut f = Figures {
        fell: false,
        worst_tilt_deg: 0.0,
        worst_footprint_tilt_deg: 0.0,
        p99_tilt_deg: 0.0,
        over_3_deg: 0.0,
        speed_share: 0.0,
        violations: 0,
    };
    let (mut start, mut end) = (None, None);
    let mut tilts = Vec::new();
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
            let off = |(r, p): (f64, f64)| {
                (truth.rpy_rad[0] - r)
                    .abs()
                    .max((truth.rpy_rad[1] - p).abs())
                    .to_degrees()
            };
            let footprint = off(ground_plane_rp(&terrain, &truth.feet_world_m));
            f.worst_footprint_tilt_deg = f.worst_footprint_tilt_deg.max(footprint);
            let tilt = off(support_plane_rp(
                &terrain,
                &truth.feet_world_m,
                &trace.feet[k].phase,
            ));
            f.worst_tilt_deg = f.worst_tilt_deg.max(tilt);
            tilts.push(tilt);
            start.get_or_insert((t, truth.position_m));
            end = Some((t, truth.position_m));
        }
    }
    tilts.sort_by(f64::total_cmp);
    f.p99_tilt_deg = tilts[(tilts.len() * 99) / 100];
    f.over_3_deg = tilts.iter().filter(|t| **t > 3.0).count() as f64 / tilts.len() as f64;
    let ((t0, p0), (t1, p1)) = (start.expect("steady part"), end.expect("steady part"));
    let speed = (p1[0] - p0[0]).hypot(p1[1] - p0[1]) / (t1 - t0);
    let cmd = s.command_at(0.5 * (from_s + to_s));
    f.speed_share = speed / cmd.velocity_m_s[0].hypot(cmd.velocity_m_s[1]);
    eprintln!(
        "{scenario} {from_s}-{to_s} s, {}: fell {}, worst attitude off the plane of the ground \
         under the standing feet {:.2} deg (99 % of the ticks within {:.2} deg, {:.1} % over 3 deg; \
         off the footprint's {:.2} deg), speed {:.1} % of the \
         command, {} ticks outside the safety rules",
        if feel { "feeling the ground" } else { "blind" },
        f.fell,
        f.worst_tilt_deg,
        f.p99_tilt_deg,
        100.0 * f.over_3_deg,
        f.worst_footprint_tilt_deg,
        100.0 * f.speed_share,
        f.violations
    );
    f
}

/// The issue's bounds for a walk over terrain at 0.05 m/s.
const ATTITUDE_DEG: f64 = 3.0;
const SPEED_TOLERANCE: f64 = 0.15;

/// No fall and every tick within the safety rules, feeling the ground or blind; feeling it, the
/// issue's bounds too: the body within 3 degrees of the plane of the ground it stands on (on 99 %
/// of the ticks), and the speed within 15 % of the command.
fn judge(what: &str, feel: &Figures, blind: &Figures, speed_bound: bool) {
    for (how, f) in [("feeling", feel), ("blind", blind)] {
        assert!(!f.fell, "{what}, {how}: fell");
        assert_eq!(f.violations, 0, "{what}, {how}: outside the safety rules");
    }
    // the attitude on 99 % of the ticks: the plant's contacts flicker as the body settles
    // over feet on two levels, and the rare tick of a jolt (reported as the worst) moves with
    // any change to the gait (docs/TERRAIN.md)
    assert!(
        feel.p99_tilt_deg <= ATTITUDE_DEG,
        "{what}: the body {:.2} deg off the ground's plane on 1 % of the ticks",
        feel.p99_tilt_deg
    );
    if speed_bound {
        assert!(
            (feel.speed_share - 1.0).abs() <= SPEED_TOLERANCE,
            "{what}: {:.1} % of the commanded speed",
            100.0 * feel.speed_share
        );
    } else {
        // short of the bound (docs/TERRAIN.md): feeling the ground at least walks it faster
        // than blind
        assert!(
            feel.speed_share > blind.speed_share,
            "{what}: {:.1} % of the commanded speed feeling the ground, {:.1} % blind",
            100.0 * feel.speed_share,
            100.0 * blind.speed_share
        );
    }
}

#[test]
fn feeling_the_ground_the_gait_walks_up_and_down_a_3_cm_step() {
    for (what, from, to, speed_bound) in [
        ("up the step", 3.0, 12.0, true),
        ("down the step", 13.0, 26.0, true),
    ] {
        let feel = walk("launch/scenarios/step.toml", from, to, true);
        let blind = walk("launch/scenarios/step.toml", from, to, false);
        judge(what, &feel, &blind, speed_bound);
    }
}

#[test]
fn feeling_the_ground_the_gait_walks_over_2_cm_bumps() {
    let feel = walk("launch/scenarios/rough.toml", 3.0, 16.0, true);
    let blind = walk("launch/scenarios/rough.toml", 3.0, 16.0, false);
    judge("over the bumps", &feel, &blind, true);
}

/// A servo breaking on the bumps: walking forward at 0.05 m/s over `rough.toml`'s +-2 cm bumps,
/// one servo of each leg in turn fails at 9 s (0.35 m walked, on the bumps since 0.3 m) and heals
/// at 19 s, each failure kind on two legs. Feeling the ground, every tick keeps the safety rules
/// (the five-legged ones while the leg is parked), no fall, the leg is parked and rejoins, and
/// five legs walk on over the bumps at 40 % of the command or more (the issue's leg-fault bound,
/// here on rough ground).
#[test]
fn a_servo_breaking_on_the_bumps_parks_its_leg_and_five_legs_walk_on() {
    breaking_on(
        "bumps",
        "terrain = \"bumps\"\nat_m = [0.3, 0.0]\nheight_m = 0.02\nlength_m = 0.05\nseed = 1",
        [0.05, 0.0],
    );
}

/// Every servo of every leg failing on the bumps, silent and limp, one joint per test (the test
/// above breaks one servo of each leg; overload and overheating both cut the torque: each is
/// taken on every other leg). A femur or tibia gone silent holds its last goal, and its leg parks where the other two
/// can lift the foot with it there (`Gait::set_held_park`; a middle leg's held femur dragged its
/// foot at 0.015 m/s before).
fn every_leg_breaking_on_the_bumps(joint: usize) {
    let bumps =
        "terrain = \"bumps\"\nat_m = [0.3, 0.0]\nheight_m = 0.02\nlength_m = 0.05\nseed = 1";
    breaking_on_with("bumps", bumps, [0.05, 0.0], |_| (joint, "silent"));
    breaking_on_with("bumps", bumps, [0.05, 0.0], |leg| {
        (joint, if leg % 2 == 0 { "overload" } else { "overheat" })
    });
}

#[test]
fn every_coxa_breaking_on_the_bumps_parks_its_leg_and_five_legs_walk_on() {
    every_leg_breaking_on_the_bumps(0);
}

#[test]
fn every_femur_breaking_on_the_bumps_parks_its_leg_and_five_legs_walk_on() {
    every_leg_breaking_on_the_bumps(1);
}

#[test]
fn every_tibia_breaking_on_the_bumps_parks_its_leg_and_five_legs_walk_on() {
    every_leg_breaking_on_the_bumps(2);
}

/// The same up `step.toml`'s 3 cm step (0.35 m ahead): the front feet are on it by the fault at
/// 9 s, and the five walk the rest of the body up it.
#[test]
fn a_servo_breaking_on_the_step_parks_its_leg_and_five_legs_walk_up_it() {
    breaking_on(
        "the step",
        "terrain = \"step\"\nat_m = [0.35, 0.0]\nheight_m = 0.03",
        [0.05, 0.0],
    );
}

/// The same down a 3 cm step: the front feet are down it by the fault at 9 s, and the five walk
/// the rest of the body down.
#[test]
fn a_servo_breaking_on_the_way_down_a_step_parks_its_leg_and_five_legs_walk_down() {
    breaking_on(
        "the step down",
        "terrain = \"step\"\nat_m = [0.35, 0.0]\nheight_m = -0.03",
        [0.05, 0.0],
    );
}

/// The same over the bumps walking sideways (to the left, the bumps beyond 0.3 m to the left):
/// the five-legged gait's worst direction is across its own length.
#[test]
fn a_servo_breaking_on_the_bumps_walking_sideways_parks_its_leg_and_five_legs_walk_on() {
    breaking_on(
        "the bumps, sideways",
        "terrain = \"bumps\"\nat_m = [0.0, 0.3]\nheading_deg = 90.0\nheight_m = 0.02\n\
         length_m = 0.05\nseed = 1",
        [0.0, 0.05],
    );
}

/// Walks at `velocity` (0.05 m/s) over `terrain` (the keys of a scenario's terrain event) with
/// one servo of each leg failing at 9 s and healing at 19 s; see the tests above.
fn breaking_on(ground: &str, terrain: &str, velocity: [f64; 2]) {
    let kinds = ["silent", "overload", "overheat"];
    breaking_on_with(ground, terrain, velocity, |leg| (leg % 3, kinds[leg % 3]));
}

/// [`breaking_on`] with leg `l` breaking its joint and failure `case(l)` (0 coxa, 1 femur,
/// 2 tibia; "silent", "overload" or "overheat").
fn breaking_on_with(
    ground: &str,
    terrain: &str,
    velocity: [f64; 2],
    case: impl Fn(usize) -> (usize, &'static str),
) {
    let desc = RobotDescription::phantomx();
    let checker = Checker::new(&desc);
    let [vx, vy] = velocity;
    let commanded = vx.hypot(vy);
    for leg in 0..LEGS {
        let (joint, kind) = case(leg);
        let id = desc.servo_id(leg, joint);
        let text = format!(
            r#"
name = "ground-and-a-fault"
[[segment]]
label = "stand"
duration_s = 2.0
mode = "combined"
[[segment]]
label = "walk"
duration_s = 24.0
velocity_m_s = [{vx}, {vy}]
[[event]]
at_s = 0.0
kind = "terrain"
{terrain}
[[event]]
at_s = 9.0
kind = "servo-fault"
servo = {id}
fault = "{kind}"
[[event]]
at_s = 19.0
kind = "servo-fault"
servo = {id}
fault = "none"
"#
        );
        let s = Scenario::from_toml_str(&text).expect("scenario");
        let trace = run_scenario(&desc, &s, &HarnessConfig::default()).expect("harness");
        let what = format!("{} {kind}", desc.joint_label(leg * 3 + joint));
        let (mut parked, mut rejoined) = (None, None);
        let (mut from, mut to) = (None, None);
        let (mut up, mut five) = (0usize, 0usize);
        for (k, t) in trace.t_s.iter().enumerate() {
            let truth = &trace.truth[k];
            assert_eq!(truth.fallen, 0, "{what}: fell at {t:.2} s");
            if let Err(e) = checker.check(&trace.feet[k], &trace.joints[k], truth) {
                panic!("{what}, {t:.2} s: {e}");
            }
            let p = usize::from(trace.feet[k].parked_leg);
            if (13.0..19.0).contains(t) {
                // the speed below is measured on five legs
                assert_eq!(p, leg + 1, "{what}: not parked at {t:.2} s");
            }
            if p != 0 {
                assert_eq!(p, leg + 1, "{what}: parked");
                parked.get_or_insert(*t);
            } else if parked.is_some() {
                rejoined.get_or_insert(*t);
            }
            if (13.0..19.0).contains(t) {
                five += 1;
                up += usize::from(truth.contact[leg] == 0);
                from.get_or_insert((*t, truth.position_m));
                to = Some((*t, truth.position_m));
            }
        }
        let parked = parked.unwrap_or_else(|| panic!("{what}: never parked"));
        let rejoined = rejoined.unwrap_or_else(|| panic!("{what}: never rejoined"));
        let ((t0, a), (t1, b)) = (from.expect("samples"), to.expect("samples"));
        // along the command (the heading starts at 0: body and world agree)
        let speed = ((b[0] - a[0]) * vx + (b[1] - a[1]) * vy) / commanded / (t1 - t0);
        let up = up as f64 / five.max(1) as f64;
        eprintln!(
            "{what} on {ground}: parked at {parked:.2} s, {speed:.4} m/s on five legs, \
             the parked foot up on {:.1} %, rejoined at {rejoined:.2} s",
            100.0 * up
        );
        // a dragged foot is up on none of it; a parked foot 30 mm over its landing height
        // brushes the higher bumps at times (76 % up at worst, LF with its coxa limp)
        assert!(
            up >= 0.6,
            "{what}: the parked foot up on {:.1} %",
            100.0 * up
        );
        assert!(parked < 10.5, "{what}: parked at {parked:.2} s");
        // healthy for the rejoin time (1 s) after the heal at 19 s, then at rest and down
        assert!(
            (20.0..22.0).contains(&rejoined),
            "{what}: rejoined at {rejoined:.2} s"
        );
        assert!(
            speed >= 0.4 * commanded,
            "{what}: {speed:.4} m/s on five legs"
        );
    }
}

/// What the gait feels is what the emulated AX-12As report: standing, the loads of every leg's
/// three servos (`hexapod_gait::foot_forces`, through each leg's Jacobian) add up to the robot's
/// weight (from the description's masses, which the plant's statics balance); with one foot
/// lifted off the floor that foot reads nothing and the other five carry the weight, for each
/// leg in turn.
#[test]
fn the_servos_loads_read_as_the_weight_on_the_feet() {
    use hexapod_sim_plant::{Plant, PlantConfig};
    use hexapod_types::chain::KinematicChain;
    let desc = RobotDescription::phantomx();
    let chain = KinematicChain::new(&desc);
    let stall = GaitConfig::default().ground.stall_torque_nm;
    let m = &desc.mass;
    let weight = 9.80665 * (m.body_kg + LEGS as f64 * (m.coxa_kg + m.femur_kg + m.tibia_kg));
    let mut standing = Plant::new(&desc, PlantConfig::default());
    for _ in 0..50 {
        standing.step(0.01);
    }
    let forces = hexapod_gait::foot_forces(&chain, &desc, &standing.servo_states(), stall);
    let sum: f64 = forces.iter().map(|f| f.expect("every leg live")).sum();
    eprintln!("standing: {forces:.2?} N, {sum:.2} N of {weight:.2} N");
    assert!(
        (sum - weight).abs() < 0.05 * weight,
        "{sum:.2} N of {weight:.2} N"
    );
    for leg in 0..LEGS {
        let mut plant = Plant::new(&desc, PlantConfig::default());
        let ticks = plant.stance_ticks();
        // the femur turned by 15 degrees, the way that raises the foot
        let up = |sign: f64| {
            let mut t = ticks;
            t[3 * leg + 1] = (f64::from(t[3 * leg + 1]) + sign * 51.0) as u16;
            chain.feet_from_ticks(&t)[leg][2]
        };
        let sign = if up(1.0) > up(-1.0) { 1.0 } else { -1.0 };
        let goal = (f64::from(ticks[3 * leg + 1]) + sign * 51.0) as u16;
        plant.set_goal_tick(3 * leg + 1, goal);
        for _ in 0..100 {
            plant.step(0.01);
        }
        let f = hexapod_gait::foot_forces(&chain, &desc, &plant.servo_states(), stall);
        let lifted = f[leg].expect("live");
        let rest: f64 = (0..LEGS)
            .filter(|l| *l != leg)
            .map(|l| f[l].expect("live"))
            .sum();
        eprintln!("leg {leg} lifted: {lifted:.2} N on it, {rest:.2} N on the others");
        assert!(
            lifted.abs() < 0.3,
            "leg {leg}: the lifted foot reads {lifted:.2} N"
        );
        assert!(
            (rest - weight).abs() < 0.05 * weight,
            "leg {leg}: the others carry {rest:.2} N of {weight:.2} N"
        );
    }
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
    // the gait felt for the floor below the step through the loads the real servo-bus read
    // from the emulated AX-12As' present-load registers
    let feet = run.messages_on(hexapod_types::services::GAIT_FEET, |m| match m {
        hexapod_recorder::AnyMessage::FootTargets(f) => Some(*f),
        _ => None,
    });
    let reaching = feet
        .iter()
        .filter(|f| f.flags & hexapod_types::feet_flags::REACHING != 0)
        .count();
    eprintln!(
        "wire set on the step: {reaching} of {} targets with a foot reaching for the ground",
        feet.len()
    );
    // on the step: the last moment by 12 s that both front feet stood (the plant's contact)
    let up = *truth
        .iter()
        .rfind(|t| t.sim_time_s <= 12.0 && t.contact[0] == 1 && t.contact[3] == 1)
        .expect("the front feet standing by 12 s");
    let start = at(1.0);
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
    assert!(reaching > 0, "no foot reached for the floor below the step");
}

/// The bumps through the real processes on the wire face (`rough.toml`, sim time): the robot
/// walks onto them and turns on them without a fall, its feet standing on the bumps' heights
/// (not on the plane: some stance foot more than 5 mm above or below it) and every tick's
/// targets inside the workspace as the IK solved them.
#[test]
fn on_the_wire_the_bumps_are_walked_without_a_fall() {
    use hexapod_tests::sim_run::run_wire_in_sim_time;
    let run = run_wire_in_sim_time("launch/scenarios/rough.toml", "rough-wire")
        .expect("the wire set in sim time");
    let truth = run.truth();
    assert!(truth.iter().all(|t| t.fallen == 0), "the robot fell");
    let off_plane = run.stance_samples_off_the_plane(0.005, f64::NEG_INFINITY, f64::INFINITY);
    assert!(off_plane > 100, "{off_plane} stance samples on the bumps");
    if let Err(e) = run.ik_exact(50 * 18) {
        panic!("{e}");
    }
    eprintln!("wire set on the bumps: {off_plane} stance samples off the plane, no fall");
}
