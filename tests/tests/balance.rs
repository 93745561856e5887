//! Closed-loop balancing checks against the simulated ground truth (issue 9): "in balance mode
//! the body is level within 1 degree within 0.6 s of a 10-degree floor step, without
//! oscillation; no fall; no workspace or lift-rule violation", and the cases around it: both
//! signs of roll and pitch, the step back to level, a ramp, walking while balancing (BalanceWalk)
//! and the demo scenario's own step.
//!
//! Every run goes through the in-process harness (gait, IK and sim-plant, the plant's noisy IMU
//! fed back through `hexapod_imu`'s fusion) and is judged on `BodyTruth`, the plant's ground
//! truth, never on what the controller believes. The figures of each case are printed
//! (`cargo test -p hexapod-tests --test balance -- --nocapture`).
//!
//! What "without oscillation" means here: once the tilt has first come within 1 degree it never
//! leaves it again, and it passes its settled value (the mean of the last second) by at most
//! [`OVERSHOOT_DEG`]. The settled value itself is not zero: the simulated IMU has a turn-on
//! accelerometer bias (seeded; a few tenths of a degree for the harness's seed), which the
//! controller cannot see and which the 1 degree bound must absorb.

// A test: a panic with its message is the failure report.
#![allow(clippy::expect_used)]

use hexapod_remote::scenario::Scenario;
use hexapod_tests::{HarnessConfig, Trace, run_scenario};
use hexapod_types::{BodyTruth, LEGS, RobotDescription, leg_status, phase};

/// Level means a tilt of at most this, degrees (issue 9).
const LEVEL_DEG: f64 = 1.0;
/// ... reached within this long after a floor step, seconds (issue 9).
const WITHIN_S: f64 = 0.6;
/// How far the tilt may pass its settled value, degrees.
const OVERSHOOT_DEG: f64 = 0.3;

fn run(toml: &str) -> Trace {
    let desc = RobotDescription::phantomx();
    let scenario = Scenario::from_toml_str(toml).expect("scenario");
    run_scenario(&desc, &scenario, &HarnessConfig::default()).expect("run")
}

/// The body's tilt from level, degrees: the angle between its z axis and the vertical.
fn tilt_deg(t: &BodyTruth) -> f64 {
    let [r, p, _] = t.rpy_rad;
    (r.cos() * p.cos()).clamp(-1.0, 1.0).acos().to_degrees()
}

/// Index of the first tick at or after `t`.
fn at(trace: &Trace, t: f64) -> usize {
    trace.tick_at(t).expect("time inside the run")
}

/// No fall, the lift rules, every foot target inside the description's workspace (checked from
/// the description, not from the gait's code) and passed by the IK without correction.
fn no_fall_and_no_violation(trace: &Trace) {
    let d = RobotDescription::phantomx();
    let rows = &d.workspace.rows;
    let (d_lo, d_hi) = (rows[0][0], rows[rows.len() - 1][0]);
    let (b_lo, b_hi) = d.bearing_limits_rad();
    let eps = 1e-9;
    for (k, (truth, feet)) in trace.truth.iter().zip(&trace.feet).enumerate() {
        let t = trace.t_s[k];
        assert_eq!(truth.fallen, 0, "fell at t = {t:.2} s");
        let air: Vec<usize> = (0..LEGS)
            .filter(|l| feet.phase[*l] == phase::SWING)
            .collect();
        assert!(
            air.len() <= 3,
            "{} legs in the air at t = {t:.2} s",
            air.len()
        );
        for (a, b) in [(0, 1), (1, 2), (3, 4), (4, 5), (0, 3), (2, 5)] {
            assert!(
                !(air.contains(&a) && air.contains(&b)),
                "legs {a} and {b} in the air together at t = {t:.2} s"
            );
        }
        for (leg, p) in feet.feet_m.iter().enumerate() {
            let (m, yaw) = d.mount(leg);
            let (dx, dy) = (p[0] - m[0], p[1] - m[1]);
            let r = dx.hypot(dy);
            let bearing = (dy.atan2(dx) - yaw + std::f64::consts::PI)
                .rem_euclid(2.0 * std::f64::consts::PI)
                - std::f64::consts::PI;
            let depth = -p[2];
            let (inner, outer) = d.workspace_at(depth);
            assert!(
                depth >= d_lo - eps
                    && depth <= d_hi + eps
                    && r >= inner - eps
                    && r <= outer + eps
                    && bearing >= b_lo - eps
                    && bearing <= b_hi + eps,
                "leg {leg} outside its workspace at t = {t:.2} s: depth {depth:.4} m, radius \
                 {r:.4} m ({inner:.4}..{outer:.4}), bearing {:.1} deg",
                bearing.to_degrees()
            );
        }
        for (f, r) in [(0, 1), (1, 2), (3, 4), (4, 5)] {
            let gap = feet.feet_m[f][0] - feet.feet_m[r][0];
            assert!(
                gap >= d.workspace.neighbour_margin_m - eps,
                "legs {f} and {r} {gap:.4} m apart along x at t = {t:.2} s"
            );
        }
        let j = &trace.joints[k];
        assert!(
            j.leg_status.iter().all(|s| *s == leg_status::OK),
            "IK had to correct a target at t = {t:.2} s: {:?}",
            j.leg_status
        );
    }
}

/// How the body answered a floor step at `t_step`.
#[derive(Debug)]
struct Response {
    /// Tilt right after the step, degrees.
    initial_deg: f64,
    /// From the step until the tilt is first within [`LEVEL_DEG`], seconds.
    time_to_level_s: f64,
    /// The largest tilt after that, degrees.
    max_after_deg: f64,
    /// The settled roll and pitch (mean of the window's last second), degrees.
    settled_deg: [f64; 2],
    /// How far roll or pitch passed its settled value against the step's direction, degrees.
    overshoot_deg: f64,
    /// The controller's floor estimate at the end, roll and pitch, degrees (for the figures).
    estimate_deg: [f64; 2],
}

/// Measures the response to a floor step at `t_step` over the following `window_s` seconds.
fn response(trace: &Trace, t_step: f64, window_s: f64) -> Response {
    let dt = trace.t_s[1] - trace.t_s[0];
    let k0 = at(trace, t_step);
    let k_end = at(trace, t_step + window_s);
    let k_last_second = at(trace, t_step + window_s - 1.0);
    let truth = &trace.truth[k0..k_end];
    let mut settled = [0.0; 2];
    for t in &trace.truth[k_last_second..k_end] {
        for (s, a) in settled.iter_mut().zip(t.rpy_rad) {
            *s += a.to_degrees();
        }
    }
    let n = (k_end - k_last_second) as f64;
    let settled = settled.map(|s| s / n);
    // the direction the body was tipped in by the step, per axis
    let first = truth[0].rpy_rad.map(f64::to_degrees);
    let first_level = truth.iter().position(|t| tilt_deg(t) <= LEVEL_DEG);
    let (time_to_level_s, max_after_deg) = match first_level {
        // truth[i] is the state after tick k0 + i, (i + 1) periods after the step
        Some(i) => (
            (i + 1) as f64 * dt,
            truth[i..].iter().map(tilt_deg).fold(0.0, f64::max),
        ),
        None => (f64::INFINITY, f64::INFINITY),
    };
    let mut overshoot_deg: f64 = 0.0;
    for t in truth {
        for axis in 0..2 {
            let away = first[axis] - settled[axis];
            if away.abs() > 2.0 {
                let past = -(t.rpy_rad[axis].to_degrees() - settled[axis]) * away.signum();
                overshoot_deg = overshoot_deg.max(past);
            }
        }
    }
    Response {
        initial_deg: tilt_deg(&truth[0]),
        time_to_level_s,
        max_after_deg,
        settled_deg: settled,
        overshoot_deg,
        estimate_deg: trace.feet[k_end].floor_roll_pitch_rad.map(f64::to_degrees),
    }
}

fn assert_levels(name: &str, r: &Response) {
    println!(
        "{name}: tipped {:.2} deg, level (<= {LEVEL_DEG} deg) after {:.2} s, at most {:.2} deg \
         after that, settled at roll {:+.2} pitch {:+.2} deg, overshoot {:.2} deg (floor \
         estimate roll {:+.2} pitch {:+.2} deg)",
        r.initial_deg,
        r.time_to_level_s,
        r.max_after_deg,
        r.settled_deg[0],
        r.settled_deg[1],
        r.overshoot_deg,
        r.estimate_deg[0],
        r.estimate_deg[1]
    );
    assert!(
        r.initial_deg > 8.0,
        "{name}: the step did not tip the body: {r:?}"
    );
    assert!(r.time_to_level_s <= WITHIN_S, "{name}: too slow: {r:?}");
    assert!(
        r.max_after_deg <= LEVEL_DEG,
        "{name}: left level again: {r:?}"
    );
    assert!(r.overshoot_deg <= OVERSHOOT_DEG, "{name}: overshoot: {r:?}");
}

/// Balance-stand from the start (so the body settles on the level floor first), a floor step at
/// 3 s, then `after_s` seconds.
fn step_scenario(roll_deg: f64, pitch_deg: f64, after_s: f64) -> String {
    format!(
        r#"
name = "balance step"
[[segment]]
label = "balance on the level floor"
duration_s = 3.0
mode = "balance-stand"
[[segment]]
label = "after the step"
duration_s = {after_s}
[[event]]
at_s = 3.0
kind = "floor-step"
roll_deg = {roll_deg}
pitch_deg = {pitch_deg}
"#
    )
}

fn floor_step_levels(name: &str, roll_deg: f64, pitch_deg: f64) {
    let trace = run(&step_scenario(roll_deg, pitch_deg, 4.0));
    no_fall_and_no_violation(&trace);
    let r = response(&trace, 3.0, 3.9);
    assert_levels(name, &r);
}

#[test]
fn roll_step_of_plus_10_degrees_levels_within_0_6_s() {
    floor_step_levels("roll +10", 10.0, 0.0);
}

#[test]
fn roll_step_of_minus_10_degrees_levels_within_0_6_s() {
    floor_step_levels("roll -10", -10.0, 0.0);
}

#[test]
fn pitch_step_of_plus_10_degrees_levels_within_0_6_s() {
    floor_step_levels("pitch +10", 0.0, 10.0);
}

#[test]
fn pitch_step_of_minus_10_degrees_levels_within_0_6_s() {
    floor_step_levels("pitch -10", 0.0, -10.0);
}

#[test]
fn the_body_levels_again_when_the_floor_steps_back_to_level() {
    let trace = run(r#"
name = "step and back"
[[segment]]
duration_s = 3.0
mode = "balance-stand"
[[segment]]
duration_s = 8.0
[[event]]
at_s = 3.0
kind = "floor-step"
roll_deg = 10.0
[[event]]
at_s = 7.0
kind = "floor-step"
roll_deg = 0.0
"#);
    no_fall_and_no_violation(&trace);
    assert_levels("roll +10", &response(&trace, 3.0, 3.9));
    assert_levels("roll back to 0", &response(&trace, 7.0, 3.9));
}

#[test]
fn a_floor_ramping_to_10_degrees_keeps_the_body_level_all_the_way() {
    // 10 degrees of roll and 5 of pitch over 2 s (5.6 deg/s): eq. 2.9 follows a ramp with a
    // lag of rate / (gain * rate_hz) = 5.6 / 10, about half a degree.
    let trace = run(r#"
name = "ramp"
[[segment]]
duration_s = 3.0
mode = "balance-stand"
[[segment]]
duration_s = 5.0
[[event]]
at_s = 3.0
kind = "floor-ramp"
roll_deg = 10.0
pitch_deg = -5.0
duration_s = 2.0
"#);
    no_fall_and_no_violation(&trace);
    let (a, b) = (at(&trace, 3.0), at(&trace, 7.9));
    let worst = trace.truth[a..b].iter().map(tilt_deg).fold(0.0, f64::max);
    let floor = trace.truth[b].floor_rpy_rad.map(f64::to_degrees);
    println!("ramp to roll 10 pitch -5 over 2 s: tilt at most {worst:.2} deg");
    assert!((floor[0] - 10.0).abs() < 1e-6 && (floor[1] + 5.0).abs() < 1e-6);
    assert!(worst <= LEVEL_DEG, "tilted {worst:.2} deg on the ramp");
}

/// The mean of roll and pitch over `n` ticks around each tick (a gait cycle's worth smooths out
/// the tilt each step gives the body), degrees.
fn moving_mean(truth: &[BodyTruth], n: usize) -> Vec<[f64; 2]> {
    truth
        .windows(n)
        .map(|w| {
            let mut m = [0.0; 2];
            for t in w {
                m[0] += t.rpy_rad[0].to_degrees() / n as f64;
                m[1] += t.rpy_rad[1].to_degrees() / n as f64;
            }
            m
        })
        .collect()
}

/// BalanceWalk standing on a `roll`/`pitch` floor stepped in at 1 s, then 12 s of walking at
/// 0.04 m/s from 4 s: the slope is levelled out (the 1 s mean of roll and pitch within
/// [`WALK_MEAN_DEG`]), the body's tilt stays within [`WALK_TILT_DEG`], and it walks at the
/// command's speed along the floor within 10 %.
///
/// For scale, walking the same way on a level floor without balancing (Combined) tips the body
/// by up to 1.89 degrees as each leg lifts (the servos' compliance under the changing load), with
/// a 1 s mean up to 0.77 degrees; levelling by the IMU adds its bias (about 0.45 degrees for the
/// harness's seed); without balancing the slope alone would be 6 degrees.
fn balance_walk_on(name: &str, roll_deg: f64, pitch_deg: f64) {
    let trace = run(&format!(
        r#"
name = "balance walk"
[[segment]]
duration_s = 1.0
mode = "balance-walk"
[[segment]]
label = "level on the slope"
duration_s = 3.0
[[segment]]
label = "walk"
duration_s = 12.0
velocity_m_s = [0.04, 0.0]
[[event]]
at_s = 1.0
kind = "floor-step"
roll_deg = {roll_deg}
pitch_deg = {pitch_deg}
"#
    ));
    no_fall_and_no_violation(&trace);
    let (a, b) = (at(&trace, 4.0), at(&trace, 15.9));
    let walking = &trace.truth[a..b];
    let worst = walking.iter().map(tilt_deg).fold(0.0, f64::max);
    let worst_mean = worst_mean_tilt(walking);
    // speed along the floor, once the start is over
    let speed = floor_speed(&trace, 6.0, 15.9);
    println!(
        "{name}: walking, tilt at most {worst:.2} deg, 1 s mean of roll and pitch at most \
         {worst_mean:.2} deg, speed {speed:.4} m/s for 0.04"
    );
    assert!(
        worst_mean <= WALK_MEAN_DEG,
        "{name}: the slope is not levelled out: {worst_mean:.2} deg"
    );
    assert!(
        worst <= WALK_TILT_DEG,
        "{name}: tilted {worst:.2} deg while walking"
    );
    assert!(
        (speed - 0.04).abs() <= 0.004,
        "{name}: walked at {speed:.4} m/s"
    );
}

/// The largest 1 s mean of roll or pitch over `truth`, degrees.
fn worst_mean_tilt(truth: &[BodyTruth]) -> f64 {
    moving_mean(truth, 50)
        .iter()
        .map(|m| m[0].abs().max(m[1].abs()))
        .fold(0.0, f64::max)
}

/// The body's speed along the floor (the 3D distance, up or down a slope) from `t0` to `t1`, m/s.
fn floor_speed(trace: &Trace, t0: f64, t1: f64) -> f64 {
    let (a, b) = (at(trace, t0), at(trace, t1));
    let (pa, pb) = (trace.truth[a].position_m, trace.truth[b].position_m);
    let path = ((pb[0] - pa[0]).powi(2) + (pb[1] - pa[1]).powi(2) + (pb[2] - pa[2]).powi(2)).sqrt();
    path / (trace.t_s[b] - trace.t_s[a])
}

/// The largest tilt while walking in BalanceWalk on a 6 degree slope, degrees.
const WALK_TILT_DEG: f64 = 3.5;
/// The largest 1 s mean of roll or pitch while walking so, degrees.
const WALK_MEAN_DEG: f64 = 1.5;

#[test]
fn balance_walk_levels_a_6_degree_slope_walking_uphill() {
    balance_walk_on("uphill 6", 0.0, -6.0);
}

#[test]
fn balance_walk_levels_a_6_degree_slope_walking_downhill() {
    balance_walk_on("downhill 6", 0.0, 6.0);
}

#[test]
fn balance_walk_levels_a_6_degree_slope_walking_across_it() {
    balance_walk_on("across 6", 6.0, 0.0);
}

/// BalanceWalk: a second standing, then `walk_s` of walking at `velocity`, the floor stepped to
/// `roll`/`pitch` degrees at `step_at_s`.
fn walk_into_floor_step(
    velocity: [f64; 2],
    walk_s: f64,
    step_at_s: f64,
    roll: f64,
    pitch: f64,
) -> Trace {
    walk_into_floor_step_in(
        &HarnessConfig::default(),
        velocity,
        walk_s,
        step_at_s,
        roll,
        pitch,
    )
}

/// [`walk_into_floor_step`] through the harness `config`.
fn walk_into_floor_step_in(
    config: &HarnessConfig,
    velocity: [f64; 2],
    walk_s: f64,
    step_at_s: f64,
    roll: f64,
    pitch: f64,
) -> Trace {
    let [vx, vy] = velocity;
    let toml = format!(
        r#"
name = "balance walk into a floor step"
[[segment]]
duration_s = 1.0
mode = "balance-walk"
[[segment]]
label = "walk"
duration_s = {walk_s}
velocity_m_s = [{vx}, {vy}]
[[event]]
at_s = {step_at_s}
kind = "floor-step"
roll_deg = {roll}
pitch_deg = {pitch}
"#
    );
    let scenario = Scenario::from_toml_str(&toml).expect("scenario");
    run_scenario(&RobotDescription::phantomx(), &scenario, config).expect("run")
}

/// BalanceWalk walking at 0.05 m/s into a 10 degree floor step (uphill, downhill, across both
/// ways): it levels and keeps walking at the command's speed along the floor within 10 %
/// (issue 15). Before the stance feet's time to their boundary followed the floor plane,
/// walking down a 10 degree slope halted for good within a second of the step (the rear feet
/// reached the top of the stance region's depths, which the box at their old depth did not
/// show, so they were never due to lift: 0.000 m/s); across it walked 0.018 m/s. Uphill made
/// 0.030 m/s before the corner feet turned to the sides on the slope
/// (`GaitConfig::slope_turn_gain`), 0.043 with that; across 0.045 and 0.041 before each foot's
/// radius fitted its own depth on the slope (`GaitConfig::slope_depth_gain`). Measured with
/// both: 0.049-0.054 m/s; since the standing feet keep only 15 mm of rise
/// (`GaitConfig::balance_walk_rise_m`, 2026-12-24): 0.0501-0.0524 m/s.
#[test]
fn balance_walk_into_a_10_degree_step_levels_and_keeps_walking() {
    for (name, roll, pitch) in [
        ("downhill 10", 0.0, 10.0),
        ("uphill 10", 0.0, -10.0),
        ("across 10", 10.0, 0.0),
        ("across the other way 10", -10.0, 0.0),
    ] {
        let trace = walk_into_floor_step([0.05, 0.0], 14.0, 5.0, roll, pitch);
        no_fall_and_no_violation(&trace);
        let speed = floor_speed(&trace, 8.0, 14.9);
        let worst_mean = worst_mean_tilt(&trace.truth[at(&trace, 8.0)..at(&trace, 14.9)]);
        let after = |t: f64| tilt_deg(&trace.truth[at(&trace, 5.0 + t)]);
        println!(
            "{name}: tilt {:.2} deg 0.5 s after the step, {:.2} after 1 s; then 1 s mean at \
             most {worst_mean:.2} deg; speed {speed:.4} m/s for 0.05",
            after(0.5),
            after(1.0)
        );
        assert!(
            (speed - 0.05).abs() <= 0.005,
            "{name}: walked at {speed:.4} m/s for 0.05"
        );
        assert!(
            worst_mean <= WALK_MEAN_DEG,
            "{name}: the slope is not levelled out: {worst_mean:.2} deg"
        );
    }
}

/// The largest 1 s mean of roll or pitch walking so on 10 degrees in any direction, degrees.
const WALK_MEAN_10_DEG: f64 = 2.0;

/// BalanceWalk on a 10 degree slope (down, up, across both ways) in each of 8 directions at
/// 0.05 m/s, the floor stepped in at 1 s: no fall, no violation, the slope levelled out (the
/// 1 s mean of roll and pitch within [`WALK_MEAN_10_DEG`] from 4 s; measured at most 1.75),
/// and every walk at the command's speed along the floor within 10 % (issue 15). Before the
/// walking defaults kept 5 mm of depth at both ends (`Gait::clamp_floor`), walking
/// diagonally on a 10 degree roll halted for good (0 m/s), and sideways too before each foot's
/// radius fitted its depth; measured since: 0.0463-0.0546 m/s.
#[test]
fn balance_walk_on_10_degrees_walks_every_direction() {
    let mut worst = f64::INFINITY;
    for (name, roll, pitch) in [
        ("down", 0.0, 10.0),
        ("up", 0.0, -10.0),
        ("across", 10.0, 0.0),
        ("across the other way", -10.0, 0.0),
    ] {
        for k in 0..8 {
            let a = f64::from(k) * std::f64::consts::FRAC_PI_4;
            let (vx, vy) = (0.05 * a.cos(), 0.05 * a.sin());
            let trace = walk_into_floor_step([vx, vy], 10.0, 1.0, roll, pitch);
            no_fall_and_no_violation(&trace);
            let speed = floor_speed(&trace, 4.0, 10.9);
            // ... and the way it was told (the heading starts at 0: body and world agree)
            let (pa, pb) = (
                trace.truth[at(&trace, 4.0)].position_m,
                trace.truth[at(&trace, 10.9)].position_m,
            );
            let (dx, dy) = (pb[0] - pa[0], pb[1] - pa[1]);
            let off = (dx * vy - dy * vx).atan2(dx * vx + dy * vy).to_degrees();
            assert!(
                off.abs() < 10.0,
                "{name} 10 at {} deg: {off:.1} deg off",
                k * 45
            );
            let mean = worst_mean_tilt(&trace.truth[at(&trace, 4.0)..at(&trace, 10.9)]);
            println!(
                "{name} 10, walking at {} deg: {speed:.4} m/s for 0.05, {off:.1} deg off its \
                 way, 1 s mean tilt at most {mean:.2} deg",
                k * 45
            );
            worst = worst.min(speed);
            assert!(
                (speed - 0.05).abs() <= 0.005,
                "{name} 10 at {} deg: walked at {speed:.4} m/s for 0.05",
                k * 45
            );
            assert!(
                mean <= WALK_MEAN_10_DEG,
                "{name} 10 at {} deg: the slope is not levelled out: {mean:.2} deg",
                k * 45
            );
        }
    }
    println!("slowest: {worst:.4} m/s");
}

#[test]
fn the_demo_scenarios_10_degree_roll_step_levels_within_0_6_s() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../launch/scenarios/demo.toml");
    let scenario = Scenario::load(path).expect("demo scenario");
    // the demo's balance events, read from the file so the test follows it
    let steps: Vec<(f64, f64)> = scenario
        .events
        .iter()
        .filter(|e| e.kind == hexapod_remote::scenario::EventKind::FloorStep)
        .map(|e| (e.at_s, e.roll_deg))
        .collect();
    assert!(
        steps.iter().any(|(_, r)| (*r - 10.0).abs() < 1e-9),
        "the demo has no 10 degree roll step: {steps:?}"
    );
    let trace = run_scenario(
        &RobotDescription::phantomx(),
        &scenario,
        &HarnessConfig::default(),
    )
    .expect("run");
    no_fall_and_no_violation(&trace);
    let end = scenario.duration_s();
    for (i, (t, roll)) in steps.iter().enumerate() {
        let next = steps.get(i + 1).map_or(end, |s| s.0);
        let window = (next - t - 0.1).min(8.0);
        assert!(window >= 2.0, "too little time after the step at {t} s");
        let r = response(&trace, *t, window);
        assert_levels(&format!("demo, roll step to {roll} deg at {t} s"), &r);
    }
}

/// Mode 6 levels a 10 degree roll step, then the robot walks on at 0.04 m/s in `mode`; every
/// rule holds; returns the speed along the floor over the last 8 s and the tilt at the end.
fn walk_on_after_balancing(mode: &str) -> (f64, f64) {
    let trace = run(&format!(
        r#"
name = "balance then walk"
[[segment]]
duration_s = 3.0
mode = "balance-stand"
[[segment]]
duration_s = 3.0
[[segment]]
duration_s = 10.0
mode = "{mode}"
velocity_m_s = [0.04, 0.0]
[[event]]
at_s = 3.0
kind = "floor-step"
roll_deg = 10.0
"#
    ));
    no_fall_and_no_violation(&trace);
    let (c, e) = (at(&trace, 8.0), at(&trace, 15.9));
    let (pa, pb) = (trace.truth[c].position_m, trace.truth[e].position_m);
    let path = ((pb[0] - pa[0]).powi(2) + (pb[1] - pa[1]).powi(2) + (pb[2] - pa[2]).powi(2)).sqrt();
    let speed = path / (trace.t_s[e] - trace.t_s[c]);
    let tilt = tilt_deg(&trace.truth[e]);
    println!("mode 6 on 10 deg, then {mode}: speed {speed:.4} m/s, tilt at the end {tilt:.2} deg");
    (speed, tilt)
}

#[test]
fn after_balancing_a_10_degree_floor_the_robot_walks_on() {
    // Combined lets the estimate relax: the body tilts with the floor and walks at speed.
    let (speed, tilt) = walk_on_after_balancing("combined");
    assert!((speed - 0.04).abs() <= 0.004, "walked at {speed:.4} m/s");
    assert!(tilt > 9.0, "{tilt:.2} deg");
    // BalanceWalk keeps the body level and walks on at the command's speed. Before its standing
    // feet could stand higher than a full swing allows (`GaitConfig::balance_walk_rise_m`) it
    // reached 9.5 degrees of roll and walked on slowly, its feet at the ends of their depths;
    // measured since: 0.0418 m/s, 0.53 degrees off level at the end.
    let (speed, tilt) = walk_on_after_balancing("balance-walk");
    assert!((speed - 0.04).abs() <= 0.004, "walked at {speed:.4} m/s");
    assert!(tilt < 1.0, "{tilt:.2} deg");
}

/// The largest tilt on any tick, and of its 0.2 s moving mean, from `from_s` to `to_s`, degrees.
fn worst_tilts(trace: &Trace, from_s: f64, to_s: f64) -> (f64, f64) {
    let tilts: Vec<f64> = trace.truth[at(trace, from_s)..at(trace, to_s)]
        .iter()
        .map(tilt_deg)
        .collect();
    let n = (0.2 / trace.period_s).round() as usize;
    let tick = tilts.iter().copied().fold(0.0, f64::max);
    let mean = tilts
        .windows(n)
        .map(|w| w.iter().sum::<f64>() / n as f64)
        .fold(0.0, f64::max);
    (tick, mean)
}

/// BalanceWalk at 0.05 m/s with `preload` (the IK's lead of the stance servos by their sag),
/// on the level and into a 10 degree step (at 5 s) of each sign of roll and pitch: the worst
/// tilt on a tick and of its 0.2 s mean, from 1 s after the step to 3 s after (on the level:
/// 6 s to 8 s), and the speed along the floor within 10 % of the command from 1.5 s after it.
fn walking_tilts(preload: Option<hexapod_ik::Preload>) -> Vec<(&'static str, f64, f64, f64)> {
    let config = HarnessConfig {
        preload,
        ..HarnessConfig::default()
    };
    [
        ("level", 0.0, 0.0),
        ("downhill 10", 0.0, 10.0),
        ("uphill 10", 0.0, -10.0),
        ("across 10", 10.0, 0.0),
        ("across the other way 10", -10.0, 0.0),
    ]
    .into_iter()
    .map(|(name, roll, pitch)| {
        let trace = walk_into_floor_step_in(&config, [0.05, 0.0], 12.0, 5.0, roll, pitch);
        no_fall_and_no_violation(&trace);
        let speed = floor_speed(&trace, 6.5, 12.9);
        println!("{name}: {speed:.4} m/s");
        assert!(
            (speed - 0.05).abs() <= 0.005,
            "{name}: walked at {speed:.4} m/s for 0.05"
        );
        let (tick, mean) = worst_tilts(&trace, 6.0, 8.0);
        (name, tick, mean, tilt_deg(&trace.truth[at(&trace, 5.5)]))
    })
    .collect()
}

/// The AX-12A's compliance tips the walking body at every lift: the three feet left carry the
/// weight of six and sag further. With the IK leading the stance servos by the sag it predicts
/// (`hexapod-ik --preload`), BalanceWalk at 0.05 m/s keeps the body within 1 degree on every
/// tick on the level, and from 1 s after a 10 degree floor step the 0.2 s mean within 1 degree
/// (every tick within 1.6). Measured (2026-12-24): on the level 0.98 deg on a tick with the lead
/// against 2.55 without; from 1 s after the steps 0.81-1.48 deg on a tick (0.2 s mean 0.59-0.80)
/// against 1.96-2.56 (1.62-2.22) without; 0.5 s after the steps 1.54-3.84 deg (1.21-3.27
/// without).
#[test]
fn with_the_sag_led_the_walking_body_stays_level_within_a_degree() {
    let without = walking_tilts(None);
    let with = walking_tilts(Some(hexapod_ik::Preload::default()));
    for ((name, tick0, mean0, half0), (_, tick, mean, half)) in without.iter().zip(&with) {
        println!(
            "{name}: worst tilt on a tick {tick:.2} deg with the lead, {tick0:.2} without; \
             of the 0.2 s mean {mean:.2} and {mean0:.2}; 0.5 s after the step {half:.2} and \
             {half0:.2}"
        );
    }
    let level_tick = with[0].1;
    assert!(level_tick <= 1.0, "on the level: {level_tick:.2} deg");
    assert!(
        without[0].1 > 1.5,
        "without the lead: {:.2} deg",
        without[0].1
    );
    for (name, tick, mean, _) in &with[1..] {
        assert!(*mean <= 1.0, "{name}: 0.2 s mean {mean:.2} deg");
        assert!(*tick <= 1.6, "{name}: {tick:.2} deg on a tick");
    }
}
