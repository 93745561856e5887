//! One real run of `hexapod-launch launch/sim.toml` for the cross-process tests: the binaries
//! found (and built when missing or older than the sources), a private log folder and domain, a
//! hard time limit, and the recording read back.
//!
//! `cargo test --workspace` (CI, `scripts/test`) builds every binary first: each process crate
//! has integration tests, and cargo builds the binaries of a package with integration tests
//! before it runs any test (checked on a scratch workspace from a clean target folder: the bin
//! of a package with a `tests/` file was in `target/debug` when another package's test ran,
//! the bin of a package without one was not). A nested `cargo build` from a running test does
//! not deadlock on cargo's lock (the outer cargo waits for the test without holding it). Under
//! `cargo test -p hexapod-tests` alone they may be missing or stale, so [`ensure_binaries`] runs
//! `cargo build --bins` for the packages involved when any binary is missing or older than a
//! source file of the workspace.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::time::{Duration, Instant, SystemTime};

use anyhow::{Context, Result, bail};
use hexapod_recorder::{Recording, TopicFilter, read_recording};
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;

/// The binaries `launch/sim.toml` runs, with their packages.
pub const SIM_BINARIES: [(&str, &str); 7] = [
    ("hexapod-launch", "hexapod-launch"),
    ("hexapod-gait", "hexapod-gait"),
    ("hexapod-ik", "hexapod-ik"),
    ("hexapod-sim-plant", "hexapod-sim-plant"),
    ("hexapod-remote", "hexapod-remote"),
    ("hexapod-recorder", "hexapod-record"),
    ("hexapod-recorder", "hexapod-report"),
];

/// The workspace's root folder.
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map_or_else(|| PathBuf::from("."), Path::to_path_buf)
}

/// The folder the workspace's binaries of this build profile are in (`target/debug` for a test
/// binary in `target/debug/deps`, the binary's own folder otherwise).
pub fn binary_dir() -> Result<PathBuf> {
    let exe = std::env::current_exe().context("cannot find the running executable")?;
    let dir = exe
        .parent()
        .context("the running executable has no folder")?
        .to_path_buf();
    Ok(if dir.file_name().is_some_and(|n| n == "deps") {
        dir.parent().map_or(dir.clone(), Path::to_path_buf)
    } else {
        dir
    })
}

fn newest_source(dir: &Path, newest: &mut SystemTime) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let path = e.path();
        let name = e.file_name();
        if name == "target" || name.to_string_lossy().starts_with('.') {
            continue;
        }
        if path.is_dir() {
            newest_source(&path, newest);
        } else if path
            .extension()
            .is_some_and(|x| x == "rs" || x == "toml" || x == "lock")
            && let Ok(m) = e.metadata().and_then(|m| m.modified())
            && m > *newest
        {
            *newest = m;
        }
    }
}

/// Makes sure the sim set's binaries exist and are not older than the workspace's sources
/// (building them with cargo otherwise); returns their folder.
pub fn ensure_binaries() -> Result<PathBuf> {
    let dir = binary_dir()?;
    let root = workspace_root();
    let mut newest = SystemTime::UNIX_EPOCH;
    for sub in [
        "shared-types",
        "processes",
        "sim-plant",
        "launch/src",
        "launch/robots",
    ] {
        newest_source(&root.join(sub), &mut newest);
    }
    for f in ["Cargo.toml", "Cargo.lock"] {
        if let Ok(m) = std::fs::metadata(root.join(f)).and_then(|m| m.modified()) {
            newest = newest.max(m);
        }
    }
    let stale = SIM_BINARIES.iter().any(|(_, bin)| {
        std::fs::metadata(dir.join(bin))
            .and_then(|m| m.modified())
            .map_or(true, |m| m < newest)
    });
    if stale {
        let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
        let mut cmd = Command::new(cargo);
        cmd.current_dir(&root).arg("build").arg("--bins");
        if dir.file_name().is_some_and(|n| n == "release") {
            cmd.arg("--release");
        }
        let mut pkgs: Vec<&str> = SIM_BINARIES.iter().map(|(p, _)| *p).collect();
        pkgs.dedup();
        for p in pkgs {
            cmd.args(["-p", p]);
        }
        eprintln!("[sim_run] binaries missing or older than the sources: {cmd:?}");
        let status = cmd
            .status()
            .context("cannot run cargo to build the binaries")?;
        if !status.success() {
            bail!("building the sim set's binaries failed ({status})");
        }
    }
    for (_, bin) in SIM_BINARIES {
        if !dir.join(bin).is_file() {
            bail!("{} is missing after the build", dir.join(bin).display());
        }
    }
    Ok(dir)
}

/// What one launcher run left.
#[derive(Debug)]
pub struct SimRun {
    /// The launcher's exit status.
    pub status: ExitStatus,
    /// The launcher's stdout and stderr (its `[name] line` output and the summary).
    pub output: String,
    /// The run folder (`<logs>/<UTC date-time>/`).
    pub run_dir: PathBuf,
    /// `run_dir/run.mcap`.
    pub mcap: PathBuf,
    /// `run_dir/summary.txt`, if written.
    pub summary_txt: Option<String>,
    /// The recording, read back.
    pub recording: Recording,
    /// Wall time of the run.
    pub wall: Duration,
}

/// Removes the log folders `hexapod-tests-<pid>-<tag>` of earlier test processes that are gone.
fn remove_old_logs(tmp: &Path) {
    let Ok(entries) = std::fs::read_dir(tmp) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().to_string();
        let Some(pid) = name
            .strip_prefix("hexapod-tests-")
            .and_then(|r| r.split('-').next())
            .and_then(|p| p.parse::<u32>().ok())
        else {
            continue;
        };
        if pid != std::process::id() && !Path::new(&format!("/proc/{pid}")).exists() {
            let _ = std::fs::remove_dir_all(e.path());
        }
    }
}

/// Runs `hexapod-launch launch/sim.toml --var scenario=SCENARIO --duration CAP_S` with logs in
/// a fresh folder and domain `t<pid>_<tag>`; kills the set after `limit` (SIGTERM, then SIGKILL
/// 15 s later). The log folder is left under the system's temp folder for inspection until a
/// later run finds its test process gone.
pub fn run_sim(scenario: &Path, tag: &str, cap_s: f64, limit: Duration) -> Result<SimRun> {
    let bin = ensure_binaries()?;
    let root = workspace_root();
    remove_old_logs(&std::env::temp_dir());
    let logs = std::env::temp_dir().join(format!("hexapod-tests-{}-{tag}", std::process::id()));
    if logs.exists() {
        std::fs::remove_dir_all(&logs)
            .with_context(|| format!("cannot clear {}", logs.display()))?;
    }
    std::fs::create_dir_all(&logs).with_context(|| format!("cannot create {}", logs.display()))?;
    let out_path = logs.join("launcher-output.txt");
    let out = File::create(&out_path).context("cannot create the output file")?;
    let err = out.try_clone().context("cannot share the output file")?;
    let domain = format!("t{}_{tag}", std::process::id());
    let started = Instant::now();
    let mut child = Command::new(bin.join("hexapod-launch"))
        .current_dir(&root)
        .arg(root.join("launch/sim.toml"))
        .arg("--var")
        .arg(format!("scenario={}", scenario.display()))
        .arg("--duration")
        .arg(format!("{cap_s}"))
        .arg("--logs")
        .arg(&logs)
        .arg("--domain")
        .arg(&domain)
        .env_remove("HEXAPOD_DOMAIN")
        .stdin(Stdio::null())
        .stdout(Stdio::from(out))
        .stderr(Stdio::from(err))
        .spawn()
        .context("cannot start hexapod-launch")?;
    let pid = Pid::from_raw(i32::try_from(child.id()).unwrap_or(i32::MAX));
    let mut termed: Option<Instant> = None;
    let status = loop {
        if let Some(s) = child.try_wait().context("cannot wait for the launcher")? {
            break s;
        }
        let now = Instant::now();
        match termed {
            None if now.duration_since(started) > limit => {
                eprintln!("[sim_run] the set ran past {limit:?}: SIGTERM");
                let _ = kill(pid, Signal::SIGTERM);
                termed = Some(now);
            }
            Some(t) if now.duration_since(t) > Duration::from_secs(15) => {
                let _ = child.kill();
            }
            _ => {}
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    let wall = started.elapsed();
    let output = std::fs::read_to_string(&out_path).unwrap_or_default();
    if termed.is_some() {
        bail!("the sim set did not end within {limit:?}; output:\n{output}");
    }
    let run_dir = std::fs::read_dir(&logs)
        .context("cannot list the log folder")?
        .flatten()
        .map(|e| e.path())
        .find(|p| p.is_dir() && !p.is_symlink())
        .with_context(|| format!("no run folder in {}; output:\n{output}", logs.display()))?;
    let mcap = run_dir.join("run.mcap");
    let recording = read_recording(&mcap, &TopicFilter::all())
        .with_context(|| format!("cannot read the recording; output:\n{output}"))?;
    let summary_txt = std::fs::read_to_string(run_dir.join("summary.txt")).ok();
    Ok(SimRun {
        status,
        output,
        run_dir,
        mcap,
        summary_txt,
        recording,
        wall,
    })
}
