//! Issue 16's five-legged walk over the range of commands, as a table, in release: for each leg
//! parked in turn (its femur overloads at 5 s, so the leg goes limp), walks in 8 directions at
//! 0.02 to 0.12 m/s through the in-process harness, measured from the simulated ground truth
//! from 9 s (parked and shifted) to 20 s. Prints each leg's speed on five legs as a percentage of
//! the command, per direction, and the worst case per speed: the figures of docs/LEG_FAULTS.md.
//! Not a timing benchmark: it runs the grid once.
//!
//! `cargo bench -p hexapod-tests --bench leg_fault_grid`

use std::time::Instant;

use hexapod_tests::{ClosedLoop, HarnessConfig};
use hexapod_types::{MotionCommand, RobotDescription, SimControl, servo_fault, sim_command};

const RATE_HZ: f64 = 50.0;
const BREAK_S: f64 = 5.0;
const FROM_S: f64 = 9.0;
const TO_S: f64 = 20.0;

/// The body's speed along the command from `FROM_S` to `TO_S`, m/s (`None`: a loop refused).
fn five_legged_speed(desc: &RobotDescription, leg: usize, v: [f64; 2]) -> Option<f64> {
    let mut lp = ClosedLoop::new(desc, &HarnessConfig::default()).ok()?;
    let id = desc.servo_id(leg, 1);
    let cmd = MotionCommand {
        velocity_m_s: v,
        ..MotionCommand::default()
    };
    let (mut from, mut to) = (None, None);
    for k in 0..(TO_S * RATE_HZ) as usize {
        let t = k as f64 / RATE_HZ;
        if k == (BREAK_S * RATE_HZ) as usize {
            lp.plant_mut().control(&SimControl {
                command: sim_command::SERVO_FAULT,
                servo_id: id,
                fault: servo_fault::OVERLOAD,
                ..SimControl::default()
            });
        }
        let c = if t < 1.0 {
            MotionCommand::default()
        } else {
            cmd
        };
        let (_, _, truth) = lp.step(&c);
        if k == (FROM_S * RATE_HZ) as usize {
            from = Some(truth.position_m);
        }
        to = Some(truth.position_m);
    }
    let (a, b) = (from?, to?);
    let len = v[0].hypot(v[1]);
    Some(((b[0] - a[0]) * v[0] + (b[1] - a[1]) * v[1]) / len / (TO_S - FROM_S))
}

fn main() {
    let desc = RobotDescription::phantomx();
    let names = ["LF", "LM", "LR", "RF", "RM", "RR"];
    let started = Instant::now();
    println!(
        "speed on five legs, % of the command; directions 0, 45, ... 315 deg (0 forward, 90 left)"
    );
    for speed in [0.02, 0.035, 0.05, 0.07, 0.1, 0.12] {
        let mut worst = (f64::INFINITY, "", 0);
        println!("command {speed} m/s:");
        for (leg, name) in names.iter().enumerate() {
            let row: Vec<f64> = (0..8)
                .map(|k| {
                    let a = f64::from(k) * std::f64::consts::FRAC_PI_4;
                    let v = [speed * a.cos(), speed * a.sin()];
                    five_legged_speed(&desc, leg, v).map_or(f64::NAN, |s| 100.0 * s / speed)
                })
                .collect();
            for (k, p) in row.iter().enumerate() {
                if *p < worst.0 {
                    worst = (*p, *name, k * 45);
                }
            }
            let cells: Vec<String> = row.iter().map(|p| format!("{p:4.0}")).collect();
            println!("  {name} parked: {}", cells.join(" "));
        }
        println!(
            "  worst {:.0} % ({} parked, {} deg)",
            worst.0, worst.1, worst.2
        );
    }
    println!("({:.0} s)", started.elapsed().as_secs_f64());
}
