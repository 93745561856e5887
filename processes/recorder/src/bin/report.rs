//! `hexapod-report FILE [-o DIR]`: the run summary of a recording, and with `-o` its PNG plots.
//!
//! The shell only: reading, analysis and drawing are the library's (`report`, `plots`).

use std::path::PathBuf;

use anyhow::Result;
use clap::Parser;
use hexapod_recorder::{TopicFilter, plots, read_recording, report};
use hexapod_types::RobotDescription;

/// Print a recording's run summary; with -o also draw PNG plots into a folder.
#[derive(Debug, Parser)]
#[command(name = "hexapod-report", version)]
struct Args {
    /// The recording (.mcap, complete or cut short by a kill).
    file: PathBuf,
    /// Write PNG plots into this folder (created if missing).
    #[arg(short = 'o', long = "output", value_name = "DIR")]
    output: Option<PathBuf>,
    /// Robot description for forward kinematics (default: the built-in PhantomX Mark II).
    #[arg(long, value_name = "FILE")]
    robot: Option<PathBuf>,
}

fn main() {
    if let Err(e) = run(Args::parse()) {
        eprintln!("hexapod-report: error: {e:#}");
        std::process::exit(1);
    }
}

fn run(args: Args) -> Result<()> {
    let rec = read_recording(&args.file, &TopicFilter::all())?;
    let summary = report::analyse(&rec);
    println!("{summary}");
    if let Some(dir) = &args.output {
        let desc = RobotDescription::from_arg(args.robot.as_deref())?;
        let plots = plots::draw_all(&rec, &desc, dir)?;
        for f in &plots.files {
            println!("  plot       {}", f.display());
        }
        for s in &plots.skipped {
            println!("  no plot    {s}");
        }
        if !plots.with_text {
            println!(
                "  note       no font found: plots have no text (install fonts-dejavu-core or set HEXAPOD_PLOT_FONT)"
            );
        }
    }
    Ok(())
}
