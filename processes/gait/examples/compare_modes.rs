//! Compares the gait modes on the same randomized stick sequences and prints the figures the
//! default mode was chosen by: `cargo run --release -p hexapod-gait --example compare_modes`.
//!
//! Per mode: rule violations (workspace, neighbours, lift rules, IK status, joint speed, stance
//! slip), the share of periods the body was halted or slowed, the mean speed and yaw rate
//! achieved against the mean of the raw sticks (which ask for more than the caps allow, and
//! reverse every sample in some segments), the share of the limited command's path and turn the
//! body really got (what slowing and halting cost), and swings per second.

#[path = "../tests/common/mod.rs"]
mod common;

use common::{Segment, run};
use hexapod_gait::GaitConfig;
use hexapod_types::GaitMode;
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};

fn sequence(rng: &mut SmallRng, seconds: f64, rate: f64) -> Vec<Segment> {
    let mut segs = Vec::new();
    let mut t = 0.0;
    while t < seconds {
        let hold_s: f64 = rng.random_range(0.2..3.0);
        let reverse = rng.random_bool(0.15);
        let stop = rng.random_bool(0.05);
        let still = rng.random_bool(0.1);
        let (v, w) = if still {
            ([0.0, 0.0], 0.0)
        } else {
            (
                [rng.random_range(-0.2..0.2), rng.random_range(-0.2..0.2)],
                if rng.random_bool(0.5) {
                    rng.random_range(-1.0..1.0)
                } else {
                    0.0
                },
            )
        };
        let hr = match rng.random_range(0..6) {
            0 => 0.02,
            1 => -0.02,
            _ => 0.0,
        };
        segs.push(Segment {
            velocity: v,
            yaw_rate: w,
            height_rate: hr,
            periods: (hold_s * rate).ceil() as u32,
            reverse_every_sample: reverse,
            stop,
        });
        t += hold_s;
    }
    segs
}

fn main() {
    let runs = 20;
    let seconds = 60.0;
    let cfg = GaitConfig::default();
    println!(
        "{runs} runs x {seconds} s of random sticks at {} Hz (15 % of segments reverse every sample)",
        cfg.rate_hz
    );
    println!(
        "{:<22} {:>10} {:>8} {:>8} {:>12} {:>12} {:>8} {:>8} {:>9}",
        "mode",
        "violations",
        "halted%",
        "slowed%",
        "speed m/s",
        "yaw rad/s",
        "path%",
        "turn%",
        "swings/s"
    );
    let variants: Vec<(String, GaitMode, GaitConfig)> = std::env::args()
        .skip(1)
        .map(|a| {
            // "LOOKAHEAD:FRACTION" variants of the combined queue, for tuning
            let mut it = a.split(':').map(|x| x.parse::<f64>().unwrap_or(0.0));
            let la = it.next().unwrap_or(20.0);
            let fr = it.next().unwrap_or(0.5);
            let c = GaitConfig {
                combined_lookahead_s: la,
                combined_end_fraction: fr,
                ..cfg.clone()
            };
            (format!("Combined {la}:{fr}"), GaitMode::Combined, c)
        })
        .collect();
    let mut rows: Vec<(String, GaitMode, GaitConfig)> = [
        GaitMode::FurthestBehind,
        GaitMode::TimeToBoundary,
        GaitMode::Combined,
        GaitMode::BalanceWalk,
    ]
    .into_iter()
    .map(|m| (format!("{m:?}"), m, cfg.clone()))
    .collect();
    rows.extend(variants);
    for (name, mode, cfg) in rows {
        let mut rng = SmallRng::seed_from_u64(7);
        let mut total = common::RunFigures::default();
        let mut violations = 0;
        for _ in 0..runs {
            let segs = sequence(&mut rng, seconds, cfg.rate_hz);
            let (v, f, _) = run(mode, cfg.clone(), &segs, [0.0, 0.0]);
            violations += v.total();
            if v.total() > 0 {
                eprintln!("{mode:?}: {:?}", v.first);
            }
            total.steps += f.steps;
            total.halted += f.halted;
            total.slowed += f.slowed;
            total.lifts += f.lifts;
            total.commanded_speed_sum += f.commanded_speed_sum;
            total.achieved_speed_sum += f.achieved_speed_sum;
            total.commanded_yaw_sum += f.commanded_yaw_sum;
            total.achieved_yaw_sum += f.achieved_yaw_sum;
            total.wanted_path_m += f.wanted_path_m;
            total.moved_path_m += f.moved_path_m;
            total.wanted_turn_rad += f.wanted_turn_rad;
            total.moved_turn_rad += f.moved_turn_rad;
        }
        let n = total.steps as f64;
        println!(
            "{:<22} {:>10} {:>8.2} {:>8.2} {:>5.3}/{:<6.3} {:>5.3}/{:<6.3} {:>8.1} {:>8.1} {:>9.2}",
            name,
            violations,
            100.0 * total.halted as f64 / n,
            100.0 * total.slowed as f64 / n,
            total.achieved_speed_sum / n,
            total.commanded_speed_sum / n,
            total.achieved_yaw_sum / n,
            total.commanded_yaw_sum / n,
            100.0 * total.moved_path_m / total.wanted_path_m.max(1e-9),
            100.0 * total.moved_turn_rad / total.wanted_turn_rad.max(1e-9),
            total.lifts as f64 / (n / cfg.rate_hz),
        );
    }
}
