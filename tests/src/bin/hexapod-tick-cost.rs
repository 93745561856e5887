//! Benchmark binary for instruction counts: runs N control ticks of `Gait::step` or `Ik::solve`
//! on a representative walking command, so `valgrind --tool=callgrind` can count the
//! instructions of one tick independently of the machine's noise (a stand-in for the
//! BeagleBone's cost).
//!
//! Start-up (robot description, gait construction, the foot targets the IK replays) is the same
//! for every N, so `(total(N2) - total(N1)) / (N2 - N1)` is the cost of one tick alone;
//! `scripts/perf-callgrind` does exactly that.
//!
//! `hexapod-tick-cost --what gait|ik --ticks N`

use std::hint::black_box;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::{Parser, ValueEnum};
use hexapod_gait::{Gait, GaitConfig};
use hexapod_ik::{Ik, IkOptions};
use hexapod_types::{FootTargets, MotionCommand, RobotDescription};

#[derive(Debug, Clone, Copy, ValueEnum)]
enum What {
    /// One `Gait::step` per tick (50 Hz default config, walking and turning).
    Gait,
    /// One `Ik::solve` of six legs per tick (foot targets of a walking gait, replayed).
    Ik,
}

/// N control ticks of the gait or the IK, for callgrind's instruction counts.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Args {
    /// Which library's tick to run.
    #[arg(long, value_enum)]
    what: What,
    /// How many ticks.
    #[arg(long, default_value_t = 1000)]
    ticks: u64,
}

/// The walking command: forward 0.08 m/s, slightly left, turning 0.2 rad/s, in the default mode.
/// Walking and turning at once exercises every part of the step (stance update, the leg queue,
/// swing trajectories, workspace checks).
fn walking() -> MotionCommand {
    MotionCommand {
        velocity_m_s: [0.08, 0.02],
        yaw_rate_rad_s: 0.2,
        ..MotionCommand::default()
    }
}

/// Foot targets of a few seconds of walking (after the gait has settled), for the IK to replay.
const IK_FRAMES: usize = 500;
/// Ticks the gait runs before its targets are kept: from standing into a steady walk.
const SETTLE_TICKS: usize = 100;

fn main() -> ExitCode {
    match run(&Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("hexapod-tick-cost: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(args: &Args) -> Result<()> {
    if args.ticks == 0 {
        bail!("--ticks must be at least 1");
    }
    let desc = RobotDescription::phantomx();
    let cmd = walking();
    match args.what {
        What::Gait => {
            let mut gait = Gait::new(&desc, GaitConfig::default()).context("building the gait")?;
            let mut sum = 0.0;
            for _ in 0..args.ticks {
                let out = gait.step(black_box(&cmd), None);
                sum += out.feet_m[0][0];
            }
            println!("{} gait ticks (checksum {sum:.6})", args.ticks);
        }
        What::Ik => {
            // Built the same way for every N, so it cancels in the difference.
            let mut gait = Gait::new(&desc, GaitConfig::default()).context("building the gait")?;
            let frames: Vec<FootTargets> = (0..SETTLE_TICKS + IK_FRAMES)
                .map(|_| gait.step(&cmd, None))
                .skip(SETTLE_TICKS)
                .collect();
            let mut ik = Ik::new(&desc, IkOptions::default());
            let mut sum = 0u64;
            for i in 0..args.ticks {
                let f = &frames[(i % IK_FRAMES as u64) as usize];
                let out = ik.solve(black_box(f));
                sum += u64::from(out.goal_ticks[1]);
            }
            println!("{} ik ticks (checksum {sum})", args.ticks);
        }
    }
    Ok(())
}
