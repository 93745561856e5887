//! One real run of `hexapod-launch launch/sim.toml` for the cross-process tests: the binaries
//! found, a private log folder and domain (its iceoryx2 files removed afterwards, also when the
//! run fails), a hard time limit, and the recording read back.
//!
//! The binaries are other packages' (an integration test only gets `CARGO_BIN_EXE_*` for its own
//! package's), so they are looked up where cargo put them, next to the running test
//! (`hexapod_test_support::find_bin`), and never built from here: a nested `cargo build` inside a
//! test decided on file times rebuilt at surprising moments, in the middle of a test run, with
//! options that need not be the outer build's. `cargo test --workspace` builds them anyway (each
//! process crate has integration tests, and cargo builds a package's binaries before running any
//! test when the package has some); scripts/test runs `cargo build --workspace --bins` first to
//! say so plainly, and `cargo test -p hexapod-tests` alone fails with the command to run when one
//! is missing. Whether a found binary is older than its sources is not guessed from file times:
//! the command that built the tests decides what is fresh.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use hexapod_recorder::{Recording, TopicFilter, read_recording};
use hexapod_test_support::{TestDomain, binary_dir, find_bin};
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;

/// The binaries `launch/sim.toml` runs (and the launcher).
pub const SIM_BINARIES: [&str; 9] = [
    "hexapod-launch",
    "hexapod-live",
    "hexapod-gait",
    "hexapod-ik",
    "hexapod-imu",
    "hexapod-sim-plant",
    "hexapod-remote",
    "hexapod-record",
    "hexapod-report",
];

/// The workspace's root folder.
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map_or_else(|| PathBuf::from("."), Path::to_path_buf)
}

/// Finds the sim set's binaries (see the module doc) and returns their folder; an error names
/// the missing one and the command that builds it.
pub fn find_binaries() -> Result<PathBuf> {
    for name in SIM_BINARIES {
        find_bin(name)?;
    }
    Ok(binary_dir()?)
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

impl SimRun {
    /// The simulator's ground truth of the run, in recording order.
    pub fn truth(&self) -> Vec<hexapod_types::BodyTruth> {
        self.recording
            .messages
            .iter()
            .filter_map(|m| match &m.message {
                hexapod_recorder::AnyMessage::BodyTruth(t) => Some(*t),
                _ => None,
            })
            .collect()
    }

    /// The messages recorded on `topic` that `pick` takes, in recording order.
    pub fn messages_on<T>(
        &self,
        topic: &str,
        pick: impl Fn(&hexapod_recorder::AnyMessage) -> Option<T>,
    ) -> Vec<T> {
        self.recording
            .messages
            .iter()
            .filter(|m| &*m.topic == topic)
            .filter_map(|m| pick(&m.message))
            .collect()
    }

    /// How many stance samples of the ground truth (a foot in contact) stand more than
    /// `off_m` above or below the floor's plane, from `from_s` to `to_s` of sim time: feet on
    /// the terrain's heights, not on the plane.
    pub fn stance_samples_off_the_plane(&self, off_m: f64, from_s: f64, to_s: f64) -> usize {
        self.truth()
            .iter()
            .filter(|t| (from_s..to_s).contains(&t.sim_time_s))
            .flat_map(|t| {
                (0..hexapod_types::LEGS)
                    .filter(move |l| t.contact[*l] != 0)
                    .map(move |l| t.feet_world_m[l][2])
            })
            .filter(|z| z.abs() > off_m)
            .count()
    }

    /// The ik's joint targets of the run, with an error naming the first one the ik had to
    /// correct (a leg status not 0) or fewer than `at_least`.
    pub fn ik_exact(&self, at_least: usize) -> Result<usize> {
        let joints = self.messages_on(hexapod_types::services::IK_JOINTS, |m| match m {
            hexapod_recorder::AnyMessage::JointTargets(j) => Some(*j),
            _ => None,
        });
        if joints.len() < at_least {
            bail!("{} joint targets, fewer than {at_least}", joints.len());
        }
        if let Some(j) = joints.iter().find(|j| j.leg_status.iter().any(|s| *s != 0)) {
            bail!("the ik corrected a target: leg status {:?}", j.leg_status);
        }
        Ok(joints.len())
    }

    /// How far the body ended from where it started, metres (horizontal), and whether it fell
    /// at any time; `None` without ground truth.
    pub fn travel(&self) -> Option<(f64, bool)> {
        let truth = self.truth();
        let (first, last) = (truth.first()?, truth.last()?);
        let moved = (last.position_m[0] - first.position_m[0])
            .hypot(last.position_m[1] - first.position_m[1]);
        Some((moved, truth.iter().any(|t| t.fallen != 0)))
    }
}

/// The pids of the processes running `program` in `domain` (from /proc: their command name and
/// the `HEXAPOD_DOMAIN` the launcher gave them).
pub fn pids_of(program: &str, domain: &str) -> Vec<i32> {
    let want_env = format!("HEXAPOD_DOMAIN={domain}");
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    entries
        .flatten()
        .filter_map(|e| e.file_name().to_str()?.parse::<i32>().ok())
        .filter(|pid| {
            let comm = std::fs::read_to_string(format!("/proc/{pid}/comm")).unwrap_or_default();
            let env = std::fs::read(format!("/proc/{pid}/environ")).unwrap_or_default();
            // `comm` is cut at 15 characters.
            program.starts_with(comm.trim_end())
                && !comm.trim_end().is_empty()
                && env.split(|b| *b == 0).any(|kv| kv == want_env.as_bytes())
        })
        .collect()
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
/// a fresh folder and a private domain (a [`TestDomain`], removed when the run returns); stops
/// the set after `limit` (SIGTERM to the launcher, which stops its processes; SIGKILL 15 s later). The log folder is left under the system's temp folder for inspection until a
/// later run finds its test process gone.
pub fn run_sim(scenario: &Path, tag: &str, cap_s: f64, limit: Duration) -> Result<SimRun> {
    run_sim_with(scenario, tag, cap_s, limit, |_, _| {})
}

/// [`run_sim`], calling `during(elapsed, domain)` about every 100 ms while the set runs (to kill
/// a process of the set mid-run, say).
pub fn run_sim_with(
    scenario: &Path,
    tag: &str,
    cap_s: f64,
    limit: Duration,
    during: impl FnMut(Duration, &str),
) -> Result<SimRun> {
    run_set_with("launch/sim.toml", scenario, tag, cap_s, limit, during)
}

/// [`run_sim`] with more arguments for the launcher (e.g. `--set` to change one process's
/// arguments: `["--set", "gait.args=--rate 50 --no-closed-loop"]`).
pub fn run_sim_args(
    scenario: &Path,
    tag: &str,
    cap_s: f64,
    limit: Duration,
    launcher_args: &[&str],
) -> Result<SimRun> {
    run_set_args(
        "launch/sim.toml",
        scenario,
        tag,
        cap_s,
        limit,
        launcher_args,
        |_, _| {},
    )
}

/// [`run_sim_with`] for another process set of the workspace's `launch/` folder (`set` relative
/// to the workspace root, e.g. `launch/sim-wire.toml`) that takes a `scenario` variable.
pub fn run_set_with(
    set: &str,
    scenario: &Path,
    tag: &str,
    cap_s: f64,
    limit: Duration,
    during: impl FnMut(Duration, &str),
) -> Result<SimRun> {
    run_set_args(set, scenario, tag, cap_s, limit, &[], during)
}

/// `launch/sim-wire.toml` (the real servo-bus on the plant's wire face) in simulated time, without
/// the live view, playing `scenario` (relative to the workspace root): the run, which must have
/// succeeded (an error with the launcher's output otherwise).
pub fn run_wire_in_sim_time(scenario: &str, tag: &str) -> Result<SimRun> {
    let run = run_set_args(
        "launch/sim-wire.toml",
        &workspace_root().join(scenario),
        tag,
        120.0,
        Duration::from_secs(180),
        &["--var", "clock=sim", "--disable", "live"],
        |_, _| {},
    )?;
    if !run.status.success() {
        bail!("the wire set failed: {}\n{}", run.status, run.output);
    }
    Ok(run)
}

/// [`run_set_with`] with more arguments for the launcher.
pub fn run_set_args(
    set: &str,
    scenario: &Path,
    tag: &str,
    cap_s: f64,
    limit: Duration,
    launcher_args: &[&str],
    mut during: impl FnMut(Duration, &str),
) -> Result<SimRun> {
    let bin = find_binaries()?;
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
    let domain = TestDomain::new(tag);
    let started = Instant::now();
    let mut child = Command::new(bin.join("hexapod-launch"))
        .current_dir(&root)
        .arg(root.join(set))
        .arg("--var")
        .arg(format!("scenario={}", scenario.display()))
        .arg("--duration")
        .arg(format!("{cap_s}"))
        .arg("--logs")
        .arg(&logs)
        .arg("--domain")
        .arg(domain.name())
        .args(launcher_args)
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
        during(started.elapsed(), domain.name());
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
