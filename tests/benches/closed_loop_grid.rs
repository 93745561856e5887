//! Issue 15's closed-loop grid as a table, in release: every command of
//! `hexapod_tests::tracking::grid` (speeds 0.02 to 0.12 m/s in 8 directions, yaw rates 0.1 to
//! 0.8 rad/s both ways, walks with a turn; 10 s each) through the in-process harness open-loop,
//! with the gait's default closed loop (yaw rate and heading) and with the velocity loop too, each
//! on the default plant and on the plant whose stance feet grip (`BodyParams::grip`), measured from the simulated ground truth over the steady part. Prints one row per command and
//! a summary per variant (how many commands meet the bounds, mean and worst errors), the
//! figures of the gait's README. Not a timing benchmark: it runs the grid once.
//!
//! `cargo bench -p hexapod-tests --bench closed_loop_grid`

use std::time::Instant;

use hexapod_gait::GaitConfig;
use hexapod_tests::HarnessConfig;
use hexapod_tests::tracking::{
    DRIFT_LIMIT_DEG_PER_10S, SPEED_TOLERANCE, Tracking, YAW_RATE_TOLERANCE, grid, run_case,
};
use hexapod_types::RobotDescription;

fn main() {
    let desc = RobotDescription::phantomx();
    let mut velocity = GaitConfig::default();
    velocity.closed_loop.correct_velocity = true;
    let variants = [
        (
            "open loop (--no-closed-loop)",
            HarnessConfig::with_closed_loop(false),
        ),
        (
            "closed loop (default: yaw rate, heading)",
            HarnessConfig::with_closed_loop(true),
        ),
        (
            "closed loop with the velocity (--velocity-loop)",
            HarnessConfig {
                gait: Some(velocity.clone()),
                ..HarnessConfig::with_closed_loop(true)
            },
        ),
        (
            "gripping feet: open loop",
            gripping(HarnessConfig::with_closed_loop(false)),
        ),
        (
            "gripping feet: closed loop (default)",
            gripping(HarnessConfig::with_closed_loop(true)),
        ),
        (
            "gripping feet: closed loop with the velocity",
            gripping(HarnessConfig {
                gait: Some(velocity),
                ..HarnessConfig::with_closed_loop(true)
            }),
        ),
    ];
    let mut summaries = Vec::new();
    for (name, config) in variants {
        let started = Instant::now();
        let mut rows: Vec<Tracking> = Vec::new();
        for case in grid() {
            match run_case(&desc, &config, case) {
                Ok(r) => rows.push(r),
                Err(e) => {
                    eprintln!("{name}: cannot build the loop: {e}");
                    return;
                }
            }
        }
        println!("{name} ({:.1} s):", started.elapsed().as_secs_f64());
        for r in &rows {
            println!("  {}", r.row());
        }
        summaries.push((name, summary(&rows)));
    }
    println!();
    for (name, s) in summaries {
        println!("{name}: {s}");
    }
}

/// `config` on the plant whose stance feet grip (`BodyParams::grip`): no slide of a loaded foot.
fn gripping(mut config: HarnessConfig) -> HarnessConfig {
    config.plant.body.grip = true;
    config
}

/// The variant's figures against the bounds.
fn summary(rows: &[Tracking]) -> String {
    let walks: Vec<&Tracking> = rows.iter().filter(|r| r.case.speed_m_s() > 0.0).collect();
    let speed: Vec<f64> = walks
        .iter()
        .map(|r| (r.speed_ratio() - 1.0).abs())
        .collect();
    let straight: Vec<f64> = rows
        .iter()
        .filter(|r| r.case.yaw_rate_rad_s == 0.0)
        .map(|r| r.drift_deg_per_10s.abs())
        .collect();
    let yaw: Vec<f64> = rows
        .iter()
        .filter(|r| r.case.yaw_rate_rad_s != 0.0)
        .map(|r| (r.yaw_ratio() - 1.0).abs())
        .collect();
    let estimate: Vec<f64> = walks.iter().map(|r| r.estimate_error()).collect();
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    let worst = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
    format!(
        "speed within 3 %: {}/{} (mean {:.1} %, worst {:.1} %); heading drift under 1 deg/10 s: \
         {}/{} (worst {:.2}); yaw rate within 3 %: {}/{} (worst {:.1} %); leg odometry's speed \
         against the truth: mean {:.1} %, worst {:.1} %",
        speed.iter().filter(|e| **e <= SPEED_TOLERANCE).count(),
        speed.len(),
        100.0 * mean(&speed),
        100.0 * worst(&speed),
        straight
            .iter()
            .filter(|d| **d < DRIFT_LIMIT_DEG_PER_10S)
            .count(),
        straight.len(),
        worst(&straight),
        yaw.iter().filter(|e| **e <= YAW_RATE_TOLERANCE).count(),
        yaw.len(),
        100.0 * worst(&yaw),
        100.0 * mean(&estimate),
        100.0 * worst(&estimate),
    )
}
