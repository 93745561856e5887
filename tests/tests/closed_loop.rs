//! Issue 15's closed-loop grid, judged on the simulated ground truth: speeds 0.02 to 0.12 m/s in
//! 8 directions, yaw rates 0.1 to 0.8 rad/s both ways, and walks with a turn, 10 s each, through
//! the in-process harness with the gait's closed loop on (its default: yaw rate and heading) and
//! off (`--no-closed-loop`), measured over the steady part of each command
//! (`hexapod_tests::tracking`).
//!
//! Asserted on the closed-loop runs, as the issue has them:
//! - the heading drifts by less than 1 degree per 10 s on every straight command;
//! - the yaw rate is within 3 % of every command the gait can follow (0.8 rad/s on the spot is
//!   more than its servo-speed bound lets it ask for, 0.56 rad/s: asserted to be capped there,
//!   and reported);
//! - no fall, every target solved by the IK.
//!
//! Not reached, and so not asserted as the issue has it: the speed within 3 % of the command.
//! Either way about half the walks are within it; the leg odometry's speed errs against the
//! truth by about as much as the open loop's speed does (the simulated stance feet slide by
//! 14 to 25 % of the body's travel, which no leg measures), so correcting the velocity by it
//! (`closed_loop.correct_velocity`, off by default) made the speed worse on average. What is
//! asserted instead is that the closed loop does not make the speed worse than the open loop
//! (mean error within half a point of it). Each test prints its table (`-- --nocapture`); the
//! crate's README and the gait's README have the figures, and `cargo bench -p hexapod-tests
//! --bench closed_loop_grid` prints the whole grid in release, the velocity loop included.
//! On the plant whose feet grip (experimental, docs/CLOSED_LOOP.md) the velocity loop does
//! reach the speed bound on nearly every walk: the last test asserts that.

// Helpers outside #[test] functions panic on a broken fixture, which is a test failure here.
#![allow(clippy::expect_used)]

use hexapod_gait::{Gait, GaitConfig};
use hexapod_tests::HarnessConfig;
use hexapod_tests::tracking::{
    Case, DRIFT_LIMIT_DEG_PER_10S, Tracking, YAW_RATE_TOLERANCE, grid, run_case,
};
use hexapod_types::RobotDescription;

/// Both runs of one case.
struct Pair {
    on: Tracking,
    off: Tracking,
}

fn run_part(part: &str, keep: impl Fn(&Case) -> bool) -> Vec<Pair> {
    let desc = RobotDescription::phantomx();
    let run = |on: bool, c: Case| {
        run_case(&desc, &HarnessConfig::with_closed_loop(on), c)
            .unwrap_or_else(|e| panic!("cannot build the loop: {e}"))
    };
    let pairs: Vec<Pair> = grid()
        .into_iter()
        .filter(|c| keep(c))
        .map(|c| Pair {
            on: run(true, c),
            off: run(false, c),
        })
        .collect();
    eprintln!("{part}: closed loop on, then off");
    for p in &pairs {
        eprintln!("  on  {}", p.on.row());
        eprintln!("  off {}", p.off.row());
    }
    pairs
}

/// Whether the gait follows the case's command as it is (no cap cuts it).
fn followable(c: &Case) -> bool {
    let g = Gait::new(&RobotDescription::phantomx(), GaitConfig::default()).expect("gait");
    let (v, w) = g.followable(c.velocity_m_s, c.yaw_rate_rad_s);
    (v[0] - c.velocity_m_s[0]).abs() < 1e-12
        && (v[1] - c.velocity_m_s[1]).abs() < 1e-12
        && (w - c.yaw_rate_rad_s).abs() < 1e-12
}

fn mean_speed_error(pairs: &[Pair], on: bool) -> f64 {
    let walks: Vec<&Pair> = pairs
        .iter()
        .filter(|p| p.on.case.speed_m_s() > 0.0)
        .collect();
    walks
        .iter()
        .map(|p| (if on { &p.on } else { &p.off }).speed_ratio() - 1.0)
        .map(f64::abs)
        .sum::<f64>()
        / walks.len().max(1) as f64
}

/// The bounds that the closed loop reaches, on every closed-loop run of `pairs`, and
/// the speed no worse than open-loop.
fn check(part: &str, pairs: &[Pair]) {
    for p in pairs {
        let (on, label) = (&p.on, p.on.case.label());
        assert!(!on.fell, "{part}, {label}: fell");
        assert_eq!(
            on.worst_leg_status, 0,
            "{part}, {label}: the IK corrected a target"
        );
        if on.case.yaw_rate_rad_s == 0.0 {
            assert!(
                on.drift_deg_per_10s.abs() < DRIFT_LIMIT_DEG_PER_10S,
                "{part}, {label}: heading drifted {:+.2} deg per 10 s",
                on.drift_deg_per_10s
            );
        } else if followable(&on.case) {
            assert!(
                (on.yaw_ratio() - 1.0).abs() <= YAW_RATE_TOLERANCE,
                "{part}, {label}: yaw rate {:.1} % of the command",
                100.0 * on.yaw_ratio()
            );
        } else {
            // beyond the gait's caps: every tick of the steady part limited, as open-loop
            assert!(
                on.limited_ticks[0] > 0 && p.off.limited_ticks[0] == on.limited_ticks[0],
                "{part}, {label}: a command over the caps is capped ({:?})",
                on.limited_ticks
            );
        }
    }
    let (on, off) = (
        mean_speed_error(pairs, true),
        mean_speed_error(pairs, false),
    );
    eprintln!(
        "{part}: mean speed error {:.1} % closed-loop, {:.1} % open-loop",
        100.0 * on,
        100.0 * off
    );
    assert!(
        on <= off + 0.005,
        "{part}: the closed loop made the speed worse: {:.1} % against {:.1} %",
        100.0 * on,
        100.0 * off
    );
}

#[test]
fn slow_walks_in_eight_directions_hold_their_heading() {
    let pairs = run_part("0.02 and 0.05 m/s", |c| {
        c.yaw_rate_rad_s == 0.0 && c.speed_m_s() > 0.0 && c.speed_m_s() < 0.06
    });
    assert_eq!(pairs.len(), 16);
    check("0.02 and 0.05 m/s", &pairs);
}

#[test]
fn fast_walks_in_eight_directions_hold_their_heading() {
    let pairs = run_part("0.08 and 0.12 m/s", |c| {
        c.yaw_rate_rad_s == 0.0 && c.speed_m_s() > 0.06
    });
    assert_eq!(pairs.len(), 16);
    check("0.08 and 0.12 m/s", &pairs);
}

#[test]
fn turns_on_the_spot_and_walks_with_a_turn_keep_their_yaw_rate() {
    let pairs = run_part("turns", |c| c.yaw_rate_rad_s != 0.0);
    assert_eq!(pairs.len(), 14);
    check("turns", &pairs);
    // what the closed loop buys: open-loop, turns on the spot fall short (the sim's stance legs
    // sag under the body's weight as they carry it round)
    let short = pairs
        .iter()
        .filter(|p| p.off.case.speed_m_s() == 0.0 && followable(&p.off.case))
        .filter(|p| (p.off.yaw_ratio() - 1.0).abs() > YAW_RATE_TOLERANCE)
        .count();
    assert!(short >= 2, "{short} open-loop turns out of 3 %");
}

/// On the plant whose stance feet grip (`BodyParams::grip`, off by default: see
/// docs/CLOSED_LOOP.md), what the default plant's sliding feet hide: the leg odometry follows
/// the truth, and the velocity loop (`--velocity-loop`) brings the speed within the 3 %
/// on nearly every walk of the grid, turns included. Measured: 36 of 38 walks, mean error 0.9 %,
/// odometry within 2.6 % of the truth on every walk; the default plant's feet give 14 of 38.
#[test]
fn with_gripping_feet_the_velocity_loop_holds_the_speed() {
    use hexapod_tests::tracking::SPEED_TOLERANCE;
    let desc = RobotDescription::phantomx();
    let mut gait = GaitConfig::default();
    gait.closed_loop.correct_velocity = true;
    let mut config = HarnessConfig {
        gait: Some(gait),
        ..HarnessConfig::with_closed_loop(true)
    };
    config.plant.body.grip = true;
    let walks: Vec<Tracking> = grid()
        .into_iter()
        .filter(|c| c.speed_m_s() > 0.0)
        .map(|c| run_case(&desc, &config, c).expect("the loop builds"))
        .collect();
    assert_eq!(walks.len(), 38);
    let mut within = 0;
    let mut sum = 0.0;
    for w in &walks {
        eprintln!("  grip {}", w.row());
        let label = w.case.label();
        assert!(!w.fell, "{label}: fell");
        assert!(
            w.estimate_error() < 0.03,
            "{label}: the legs' speed is {:.1} % off the truth",
            100.0 * w.estimate_error()
        );
        let e = (w.speed_ratio() - 1.0).abs();
        sum += e;
        within += usize::from(e <= SPEED_TOLERANCE);
    }
    let mean = sum / walks.len() as f64;
    eprintln!(
        "gripping feet: {within}/38 within 3 %, mean {:.1} %",
        100.0 * mean
    );
    assert!(within >= 35, "{within} of 38 walks within 3 %");
    assert!(mean < 0.015, "mean speed error {:.1} %", 100.0 * mean);
}
