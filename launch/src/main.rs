//! `hexapod-launch FILE.toml`: parses the command line, resolves the launch file into a plan and
//! runs it; the logic is in the library (`hexapod_launch::{config, supervisor, run}`).

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Context, bail};
use clap::Parser;
use hexapod_launch::config::{self, Lookup, Overrides};
use hexapod_launch::run::{self, RunOptions, Signals};

/// Runs a hexapod process set (launch/*.toml): starts the processes in order, prefixes and logs
/// their output, restarts them per policy, and stops them in reverse order on Ctrl-C.
///
/// Exit status: 0 when the set ended as planned (a process marked ends_set finished,
/// --duration elapsed, or every process exited), 1 when a required process failed for good,
/// 2 for a bad launch file or command line, 128+N when stopped by signal N.
#[derive(Debug, Parser)]
#[command(version, about, long_about)]
struct Args {
    /// The launch file (e.g. launch/sim.toml).
    file: PathBuf,
    /// Run another command in place of a process: NAME=COMMAND [ARGS...] (quotes group words).
    #[arg(long, value_name = "NAME=COMMAND")]
    replace: Vec<String>,
    /// Leave a process out (repeatable).
    #[arg(long, value_name = "NAME")]
    disable: Vec<String>,
    /// Start only these processes (comma-separated).
    #[arg(long, value_name = "NAMES", value_delimiter = ',')]
    only: Vec<String>,
    /// Change one setting of a process: NAME.KEY=VALUE, e.g. gait.args="--rate 100",
    /// ik.env.RUST_LOG=debug, remote.restart=on-failure.
    #[arg(long = "set", value_name = "NAME.KEY=VALUE")]
    set: Vec<String>,
    /// Set a launch-file variable: K=V (wins over the file's [vars]).
    #[arg(long = "var", value_name = "K=V")]
    vars: Vec<String>,
    /// The iceoryx2 domain of the set. Default: a fresh one per run, `run<pid>`, so two runs never
    /// see each other; give one to attach tools (hexapod-replay, iox2) by a known name.
    #[arg(long, env = "HEXAPOD_DOMAIN")]
    domain: Option<String>,
    /// Stop the set this many seconds after the launch (then exit 0, summary included).
    #[arg(long, value_name = "SECONDS")]
    duration: Option<f64>,
    /// Print the resolved set (commands, variables expanded) and exit without starting anything.
    #[arg(long)]
    dry_run: bool,
    /// Folder for the run folders (`<logs>/<date-time>/`, also `${run_dir}`).
    #[arg(long, env = "HEXAPOD_LOGS", default_value = "logs", value_name = "DIR")]
    logs: PathBuf,
    /// Do not run the file's summary command after the set stops.
    #[arg(long)]
    no_summary: bool,
}

fn absolute(p: &Path) -> anyhow::Result<PathBuf> {
    if p.is_absolute() {
        return Ok(p.to_path_buf());
    }
    Ok(std::env::current_dir()
        .context("cannot read the current directory")?
        .join(p))
}

fn main() -> ExitCode {
    if let Some(code) = run::exec_trampoline() {
        return ExitCode::from(code);
    }
    if let Some(code) = hexapod_launch::orphans::guard_main() {
        return ExitCode::from(code);
    }
    let args = Args::parse();
    // Before any thread exists, so every thread inherits the blocked mask.
    let signals = match Signals::install() {
        Ok(s) => s,
        Err(e) => {
            eprintln!("hexapod-launch: error: {e}");
            return ExitCode::from(1);
        }
    };
    match launch(&args, &signals) {
        Ok(code) => ExitCode::from(code),
        Err(e) => {
            eprintln!("hexapod-launch: error: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn launch(args: &Args, signals: &Signals) -> anyhow::Result<u8> {
    let domain = args
        .domain
        .clone()
        .filter(|d| !d.is_empty())
        .unwrap_or_else(|| format!("run{}", std::process::id()));
    hexapod_types::ipc::domain_config(&domain).context("--domain")?;
    let duration = match args.duration {
        None => None,
        Some(s) if s.is_finite() && s > 0.0 => Some(Duration::from_secs_f64(s)),
        Some(s) => bail!("--duration {s}: give a positive number of seconds"),
    };
    let file = absolute(&args.file)?;
    let launch_dir = file
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("/"));
    let run_dir = run::run_dir_path(&absolute(&args.logs)?);

    let mut merged = config::load(&file)?;
    Overrides {
        replace: args.replace.clone(),
        disable: args.disable.clone(),
        only: args.only.clone(),
        set: args.set.clone(),
        vars: args.vars.clone(),
    }
    .apply(&mut merged)
    .with_context(|| format!("launch file {}", file.display()))?;
    let lookup = Lookup::from_env();
    let builtins = [
        ("domain", domain.clone()),
        ("run_dir", run_dir.display().to_string()),
        (
            "run_id",
            run_dir
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default(),
        ),
        ("launch_dir", launch_dir.display().to_string()),
    ];
    let plan = config::resolve(merged, &builtins, &lookup, args.dry_run)
        .with_context(|| format!("launch file {}", file.display()))?;

    if args.dry_run {
        print!("{}", run::describe(&plan, &domain, &run_dir));
        return Ok(0);
    }
    run::create_run_dir(&run_dir)?;
    // Before the first message, so that launch.log has every one.
    run::open_launch_log(&run_dir);
    for (i, dir) in plan.make_dirs.iter().enumerate() {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("`make_dirs[{i}]`: cannot create {}", dir.display()))?;
    }
    run::note(&format!(
        "{}: {} process(es), domain `{domain}`, logs in {}",
        args.file.display(),
        plan.processes.len(),
        run_dir.display()
    ));
    let opts = RunOptions {
        domain,
        run_dir,
        duration,
    };
    let outcome = run::run(&plan, &opts, signals)?;
    if !args.no_summary && !matches!(outcome, hexapod_launch::supervisor::Outcome::Signal(_)) {
        run::summarize(&plan, &opts, &lookup, signals);
    }
    Ok(u8::try_from(outcome.exit_code()).unwrap_or(1))
}
