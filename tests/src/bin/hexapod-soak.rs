//! `hexapod-soak`: the simulated hour of random stick input (issue 9), too long for the CI's
//! debug tests, as a release binary. It plays the in-process closed loop (gait, IK, sim-plant)
//! with a seeded random Commander and checks every tick (`hexapod_tests::checks`): no fall, the
//! lift rules, every foot inside the description's workspace, every IK solution exact, no joint
//! target jumping faster than the servos follow. It exits 1 at the first broken rule, naming the
//! seed and the tick (and 1 with `hexapod-soak: error: ...` when it cannot run at all).
//!
//! `cargo run --release -p hexapod-tests --bin hexapod-soak -- [--seconds 3600] [--seed N]`
//! (results in docs/SOAK.md).

use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Parser;
use hexapod_tests::HarnessConfig;
use hexapod_tests::sticks::{RandomSticks, soak};
use hexapod_types::RobotDescription;

/// Random stick input through the in-process closed loop, every tick checked.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Args {
    /// Simulated seconds per run.
    #[arg(long, default_value_t = 3600.0)]
    seconds: f64,
    /// Seed of the first run (the second uses seed + 1).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// A third run on a floor stepping about every 20 s to a random roll and pitch of up to this
    /// many degrees (0: no third run).
    #[arg(long, default_value_t = 0.0, value_name = "DEG")]
    floor_deg: f64,
    /// Robot description TOML (default: the built-in PhantomX AX Mark II).
    #[arg(long, value_name = "FILE")]
    robot: Option<std::path::PathBuf>,
}

fn main() -> ExitCode {
    match run(&Args::parse()) {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::FAILURE,
        Err(e) => {
            eprintln!("hexapod-soak: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(args: &Args) -> Result<bool> {
    if !(args.floor_deg.is_finite() && (0.0..=30.0).contains(&args.floor_deg)) {
        anyhow::bail!("--floor-deg {}: give 0 to 30 degrees", args.floor_deg);
    }
    if !(args.seconds.is_finite() && args.seconds > 0.0 && args.seconds <= 1e6) {
        anyhow::bail!(
            "--seconds {}: give a positive duration up to 1e6 s",
            args.seconds
        );
    }
    let desc = RobotDescription::from_arg(args.robot.as_deref())?;
    let mut all_ok = true;
    // The case (a new input every sample) and spells of about half a second, so the body
    // also walks, turns and changes height at full stick between jumps; with --floor-deg a third
    // run on a floor that steps.
    for (i, (label, change_p, floor_deg)) in [
        ("sticks changing every sample", 1.0, 0.0),
        ("sticks held ~0.5 s", 1.0 / 25.0, 0.0),
        (
            "sticks held ~0.5 s, floor steps",
            1.0 / 25.0,
            args.floor_deg,
        ),
    ]
    .into_iter()
    .enumerate()
    {
        if i == 2 && floor_deg <= 0.0 {
            continue;
        }
        let seed = args.seed.wrapping_add(i as u64);
        let started = Instant::now();
        let sticks = RandomSticks::new(seed)
            .with_change_p(change_p)
            .with_floor_steps(floor_deg);
        let r = soak(&desc, &HarnessConfig::default(), sticks, args.seconds)
            .context("cannot build the closed loop")?;
        let wall = started.elapsed().as_secs_f64();
        println!(
            "{label} (seed {seed}): {:.0} s simulated in {wall:.1} s wall ({:.0}x real time), {} ticks",
            r.sim_s,
            r.sim_s / wall.max(1e-9),
            r.ticks
        );
        println!(
            "  walked {:.1} m, turned {:.0} deg, {} lifts, {} ticks with three legs in the air, {} ticks limited/slowed/halted, {} floor steps",
            r.path_m, r.turned_deg, r.lifts, r.ticks_three_in_air, r.limited_ticks, r.floor_steps
        );
        println!(
            "  ticks per mode [furthest-behind, time-to-boundary, combined, balance-stand, balance-walk]: [{}, {}, {}, {}, {}]",
            r.mode_ticks[1], r.mode_ticks[2], r.mode_ticks[3], r.mode_ticks[6], r.mode_ticks[7]
        );
        println!(
            "  ticks per gait [free, tripod, ripple, wave]: [{}, {}, {}, {}]; posed {}, a leg held up {}",
            r.gait_ticks[1],
            r.gait_ticks[2],
            r.gait_ticks[3],
            r.gait_ticks[4],
            r.posed_ticks,
            r.single_leg_ticks
        );
        println!(
            "  largest joint target step per period: {:.2} deg",
            r.max_joint_step_deg
        );
        match &r.violation {
            None => println!("  no fall, no lift-rule, workspace, IK or joint-step violation"),
            Some((tick, why)) => {
                println!("  VIOLATION at tick {tick}: {why}");
                all_ok = false;
            }
        }
    }
    Ok(all_ok)
}
