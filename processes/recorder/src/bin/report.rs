//! `hexapod-report FILE... [-o DIR]`: the run summary of a recording, and with `-o` its PNG plots.
//!
//! The shell only: reading, analysis and drawing are the library's (`report::analyse_files`
//! over `read::RecordingStream`, `report::Analyser`, `plots::PlotData`). The file is read once, message by message, into
//! accumulators whose memory does not grow with the recording's length.

use std::path::PathBuf;

use anyhow::Result;
use clap::Parser;
use hexapod_recorder::{plots, report};
use hexapod_types::RobotDescription;

/// Print a recording's run summary; with -o also draw PNG plots into a folder.
#[derive(Debug, Parser)]
#[command(name = "hexapod-report", version)]
struct Args {
    /// The recording (.mcap, complete or cut short by a kill); several files of one run (a
    /// restarted recorder's `run.mcap run-1.mcap ...`) are read in order as one.
    #[arg(required = true, num_args = 1..)]
    files: Vec<PathBuf>,
    /// Write PNG plots into this folder (created if missing).
    #[arg(short = 'o', long = "output", value_name = "DIR")]
    output: Option<PathBuf>,
    /// Also read what a restarted recorder wrote next to each FILE (`run.mcap` brings in
    /// `run-1.mcap`, `run-2.mcap`, ...), so one run is one report; the launcher's summary uses it.
    #[arg(long)]
    all_parts: bool,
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
    let mut data = match &args.output {
        Some(_) => Some(plots::PlotData::new(&RobotDescription::from_arg(
            args.robot.as_deref(),
        )?)),
        None => None,
    };
    let files: Vec<PathBuf> = if args.all_parts {
        let mut all = Vec::new();
        for f in &args.files {
            let parts = hexapod_recorder::writer::run_parts(f);
            // A missing FILE stays in the list, so the reader names it in its error.
            if parts.is_empty() {
                all.push(f.clone());
            }
            all.extend(parts);
        }
        all
    } else {
        args.files.clone()
    };
    let summary = report::analyse_files(&files, |m| {
        if let Some(d) = &mut data {
            d.push(m);
        }
    })?;
    println!("{summary}");
    if let (Some(dir), Some(data)) = (&args.output, &data) {
        let plots = data.draw(dir)?;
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
