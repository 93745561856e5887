//! Benchmark binary: how much faster than real time the real processes run a scenario in
//! simulated time (`hexapod-launch launch/sim.toml --var clock=sim`, hexapod_types::clock).
//!
//! Each run launches the sim set (recorder, ik, gait, imu, sim-plant, scripted remote; not the
//! live view, which drives nothing) in a private domain and log folder, without the summary,
//! and reads two figures:
//! - **in lockstep**: the sim-plant's own line at its stop, simulated time over the wall time
//!   from its first tick (every follower there) to the stop;
//! - **end to end**: simulated time over the launcher's whole wall time, process start-up and
//!   the MCAP's finishing included.
//!
//! Prints each run and the medians. `cargo build --release --workspace --bins`, then
//! `target/release/hexapod-simtime-bench [--runs 5] [--scenario launch/scenarios/demo.toml]`.

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Parser;

/// The sim set in simulated time: how many times real time.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Args {
    /// Runs (the medians are printed).
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u32).range(1..=100))]
    runs: u32,
    /// The scenario [default: the workspace's launch/scenarios/demo.toml].
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// The gait's control rate, Hz.
    #[arg(long, default_value_t = 50, value_parser = clap::value_parser!(u32).range(20..=1000))]
    rate: u32,
    /// Folder of the stack's binaries [default: this program's folder].
    #[arg(long)]
    bin_dir: Option<PathBuf>,
}

/// The plant's figures from its last line: (simulated s, wall s).
fn plant_line(output: &str) -> Option<(f64, f64)> {
    let line = output
        .lines()
        .rev()
        .find(|l| l.contains("[sim-plant] stopped") && l.contains("of simulated time in"))?;
    let words: Vec<&str> = line.split_whitespace().collect();
    // "... tick N: S s of simulated time in W s of wall time (R x real time)": the number
    // three words before `key`
    let before = |key: &str| {
        words
            .iter()
            .position(|w| *w == key)
            .and_then(|i| words.get(i.checked_sub(3)?))
            .and_then(|w| w.parse::<f64>().ok())
    };
    Some((before("simulated")?, before("wall")?))
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        return f64::NAN;
    }
    if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    }
}

fn main() -> std::process::ExitCode {
    match run() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("hexapod-simtime-bench: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn run() -> Result<()> {
    let args = Args::parse();
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(PathBuf::from)
        .context("the workspace folder")?;
    let bin = match &args.bin_dir {
        Some(d) => d.clone(),
        None => hexapod_test_support::binary_dir().context("locating this program's folder")?,
    };
    let launcher = bin.join("hexapod-launch");
    if !launcher.is_file() {
        bail!(
            "{} not found: build the stack first (cargo build --release --workspace --bins)",
            launcher.display()
        );
    }
    let scenario = args
        .scenario
        .clone()
        .unwrap_or_else(|| root.join("launch/scenarios/demo.toml"));
    let logs = std::env::temp_dir().join(format!("hexapod-simtime-bench-{}", std::process::id()));
    let (mut lockstep, mut end_to_end) = (Vec::new(), Vec::new());
    println!(
        "hexapod-simtime-bench: {} in simulated time, gait at {} Hz, {} runs ({} CPUs, load {})",
        scenario.display(),
        args.rate,
        args.runs,
        std::thread::available_parallelism().map_or(0, |n| n.get()),
        std::fs::read_to_string("/proc/loadavg")
            .ok()
            .and_then(|s| s.split_whitespace().next().map(String::from))
            .unwrap_or_default()
    );
    for i in 0..args.runs {
        let _ = std::fs::remove_dir_all(&logs);
        let started = Instant::now();
        let out = Command::new(&launcher)
            .current_dir(&root)
            .arg(root.join("launch/sim.toml"))
            .args(["--var", "clock=sim", "--disable", "live", "--no-summary"])
            .arg("--var")
            .arg(format!("scenario={}", scenario.display()))
            .arg("--var")
            .arg(format!("gait_rate={}", args.rate))
            .arg("--domain")
            .arg(format!("simbench{}x{i}", std::process::id()))
            .arg("--logs")
            .arg(&logs)
            .env_remove("HEXAPOD_DOMAIN")
            .stdin(Stdio::null())
            .output()
            .context("running hexapod-launch")?;
        let wall = started.elapsed().as_secs_f64();
        let text = format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        if !out.status.success() {
            bail!("run {i}: the set failed ({}):\n{text}", out.status);
        }
        let (sim_s, ls_wall) = plant_line(&text)
            .with_context(|| format!("run {i}: no sim-plant speed line in:\n{text}"))?;
        lockstep.push(sim_s / ls_wall);
        end_to_end.push(sim_s / wall);
        println!(
            "  run {}: {sim_s:.2} s simulated; lockstep {ls_wall:.3} s ({:.1} x real time); whole launch {wall:.3} s ({:.1} x)",
            i + 1,
            sim_s / ls_wall,
            sim_s / wall
        );
    }
    let _ = std::fs::remove_dir_all(&logs);
    println!(
        "median: {:.1} x real time in lockstep, {:.1} x for the whole launch",
        median(lockstep),
        median(end_to_end)
    );
    Ok(())
}
