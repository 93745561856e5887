//! Running the real launcher binary in a test, on the workspace's test support
//! (`hexapod-test-support`: a private domain whose files are removed at the end, output collected
//! from both streams, a hard time limit, no process left behind when a test fails), plus what
//! only the launcher's tests need: launch files in a folder, the pids the launcher reported, and
//! a crashed publisher's leftovers.

// Test support: a failed expectation is a failed test.
#![allow(dead_code, clippy::expect_used, clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus};
use std::sync::{LazyLock, PoisonError, RwLock, RwLockReadGuard, RwLockWriteGuard};
use std::time::Duration;

pub use hexapod_test_support::TestDomain;
use hexapod_test_support::{Proc, domain_files, example};
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;

pub const LAUNCHER: &str = env!("CARGO_BIN_EXE_hexapod-launch");

/// The test child (an example of this package, built by `cargo test`).
pub static TESTCHILD: LazyLock<String> =
    LazyLock::new(|| example("launch-testchild").display().to_string());

/// A hard limit for one launcher run: past it the launcher is killed and the test fails.
const HARD_LIMIT: Duration = Duration::from_secs(120);

/// Every launcher sweeps the abandoned `run<pid>` domains of the machine at start, so a test
/// that leaves such a domain for its own launcher to find must not run beside another launcher:
/// launchers run under a shared hold of this lock, that test under an exclusive one.
static LAUNCHERS: RwLock<()> = RwLock::new(());

/// Held while a launcher of a test runs (taken by [`Launch::start`]).
pub fn shared_launcher() -> RwLockReadGuard<'static, ()> {
    LAUNCHERS.read().unwrap_or_else(PoisonError::into_inner)
}

/// Held by a test whose launcher must be the only one running (start it with
/// [`Launch::start_alone`]).
pub fn only_launcher() -> RwLockWriteGuard<'static, ()> {
    LAUNCHERS.write().unwrap_or_else(PoisonError::into_inner)
}

/// A private domain for this test; its iceoryx2 files are removed when it drops.
pub fn domain(tag: &str) -> TestDomain {
    TestDomain::new(tag)
}

/// `PATH` with the test child's folder first, so launch files can name `launch-testchild`
/// (the launcher looks next to itself, then on PATH).
pub fn path_with_testchild() -> std::ffi::OsString {
    let dir = Path::new(TESTCHILD.as_str())
        .parent()
        .expect("examples folder")
        .to_path_buf();
    let rest = std::env::var_os("PATH").unwrap_or_default();
    std::env::join_paths(std::iter::once(dir).chain(std::env::split_paths(&rest))).expect("PATH")
}

/// A temporary folder with launch files in it.
pub struct Files {
    pub dir: tempfile::TempDir,
}

impl Files {
    pub fn new() -> Self {
        Self {
            dir: tempfile::tempdir().expect("tempdir"),
        }
    }

    pub fn write(&self, name: &str, text: &str) -> PathBuf {
        let p = self.dir.path().join(name);
        std::fs::write(&p, text).expect("write launch file");
        p
    }

    pub fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    pub fn logs(&self) -> PathBuf {
        self.dir.path().join("logs")
    }
}

/// A running launcher.
pub struct Launch {
    proc: Option<Proc>,
    // Dropped after the launcher has stopped (see `Drop`).
    _shared: Option<RwLockReadGuard<'static, ()>>,
}

impl Launch {
    /// Starts `hexapod-launch ARGS` with logs under `files`.
    pub fn start(files: &Files, args: &[&str]) -> Self {
        let shared = shared_launcher();
        let mut l = Self::start_alone(files, args);
        l._shared = Some(shared);
        l
    }

    /// Like [`Launch::start`], for a test that holds [`only_launcher`].
    pub fn start_alone(files: &Files, args: &[&str]) -> Self {
        let mut cmd = Command::new(LAUNCHER);
        cmd.args(args)
            .arg("--logs")
            .arg(files.logs())
            .env_remove("HEXAPOD_DOMAIN")
            .env("NO_COLOR", "1")
            .env("PATH", path_with_testchild())
            .stdin(std::process::Stdio::null());
        Self {
            proc: Some(Proc::spawn(&mut cmd, HARD_LIMIT)),
            _shared: None,
        }
    }

    fn proc(&self) -> &Proc {
        self.proc.as_ref().expect("running")
    }

    /// Both streams, stderr (the launcher's notes and the children's stderr) first.
    pub fn output(&self) -> String {
        self.proc().output()
    }

    /// The launcher's stderr.
    pub fn notes(&self) -> String {
        self.proc().stderr()
    }

    /// The launcher's stdout.
    pub fn stdout(&self) -> String {
        self.proc().stdout()
    }

    /// The lines process `name` printed (either stream), prefix and padding removed.
    pub fn lines_of(&self, name: &str) -> Vec<String> {
        let tag = format!("[{name}]");
        self.output()
            .lines()
            .filter_map(|l| l.strip_prefix(&tag).map(|r| r.trim().to_string()))
            .collect()
    }

    /// Whether process `name` printed a line starting with `text`.
    pub fn said(&self, name: &str, text: &str) -> bool {
        self.lines_of(name).iter().any(|l| l.starts_with(text))
    }

    /// Waits until a line of the output contains `text`; panics (after cleanup) after `limit`.
    pub fn wait_for(&mut self, text: &str, limit: Duration) {
        self.proc().wait_for_line(text, limit);
    }

    /// Counts occurrences of `text` in the output.
    pub fn count(&self, text: &str) -> usize {
        self.output().matches(text).count()
    }

    pub fn signal(&self, sig: Signal) {
        self.proc().signal(sig);
    }

    /// Waits for the launcher to exit; kills it and panics after `limit`.
    pub fn wait(&mut self, limit: Duration) -> ExitStatus {
        self.proc.as_mut().expect("running").wait(limit)
    }

    /// The launcher's exit status, if it has exited.
    pub fn try_status(&self) -> Option<ExitStatus> {
        self.proc().try_status()
    }

    /// The launcher's pid.
    pub fn pid(&self) -> i32 {
        self.proc().pid()
    }

    /// The pids the launcher reported starting (`started NAME (pid N)`).
    pub fn child_pids(&self) -> Vec<i32> {
        pids_in(&self.output())
    }
}

fn pids_in(output: &str) -> Vec<i32> {
    output
        .lines()
        .filter_map(|l| {
            let rest = l.split("(pid ").nth(1)?;
            rest.trim_end_matches(')').parse().ok()
        })
        .collect()
}

/// Whether a process with that pid exists.
pub fn alive(pid: i32) -> bool {
    Path::new(&format!("/proc/{pid}")).exists()
}

/// Whether a process with that pid runs (exists and is not a zombie: an orphan's zombie waits
/// for a parent that may never reap it).
pub fn running(pid: i32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|s| {
        let state = s
            .rfind(')')
            .and_then(|i| s[i + 1..].trim_start().chars().next());
        !matches!(state, Some('Z' | 'X') | None)
    })
}

/// The running processes whose environment holds `KEY=VALUE` (of those this user may read).
pub fn processes_with_env(key: &str, value: &str) -> Vec<i32> {
    let entry = format!("{key}={value}");
    std::fs::read_dir("/proc")
        .expect("/proc")
        .filter_map(Result::ok)
        .filter_map(|e| e.file_name().to_str()?.parse::<i32>().ok())
        .filter(|pid| {
            std::fs::read(format!("/proc/{pid}/environ"))
                .is_ok_and(|env| env.split(|b| *b == 0).any(|kv| kv == entry.as_bytes()))
        })
        .filter(|pid| running(*pid))
        .collect()
}

/// The running processes of a domain: every child and grandchild of its launcher carries it.
pub fn domain_processes(domain: &str) -> Vec<i32> {
    processes_with_env("HEXAPOD_DOMAIN", domain)
}

/// The orphan guard of the launcher with that pid (`hexapod-launch --hexapod-launch-guard
/// PID:TICKS GRACE_MS`).
pub fn guard_of(launcher: i32) -> Option<i32> {
    let mark = format!("{launcher}:");
    std::fs::read_dir("/proc")
        .expect("/proc")
        .filter_map(Result::ok)
        .filter_map(|e| e.file_name().to_str()?.parse::<i32>().ok())
        .find(|pid| {
            let Ok(c) = std::fs::read(format!("/proc/{pid}/cmdline")) else {
                return false;
            };
            let args: Vec<&[u8]> = c.split(|b| *b == 0).collect();
            args.windows(2).any(|w| {
                w[0] == hexapod_launch::orphans::GUARD_ARG.as_bytes()
                    && w[1].starts_with(mark.as_bytes())
            })
        })
}

impl Drop for Launch {
    fn drop(&mut self) {
        let pids = self
            .proc
            .as_ref()
            .map(|p| pids_in(&p.output()))
            .unwrap_or_default();
        // Stops the launcher first (SIGTERM: it stops its set; SIGKILL after a grace period)...
        drop(self.proc.take());
        // ...then whatever of its set survived a killed launcher.
        for pid in pids {
            if alive(pid) {
                let _ = kill(Pid::from_raw(pid), Signal::SIGKILL);
            }
        }
    }
}

/// The files of a domain: shared memory in /dev/shm and iceoryx2's node and service files
/// under /tmp/iceoryx2, all named with the domain's prefix `hx_<domain>_`.
pub fn shm_files(domain: &str) -> Vec<String> {
    domain_files(domain)
        .iter()
        .map(|p| p.display().to_string())
        .collect()
}

/// The only run folder under `logs` (not `latest`).
pub fn run_dir(logs: &Path) -> PathBuf {
    let dirs: Vec<PathBuf> = std::fs::read_dir(logs)
        .expect("logs folder")
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.file_name().is_some_and(|n| n != "latest"))
        .collect();
    assert_eq!(dirs.len(), 1, "one run folder: {dirs:?}");
    dirs[0].clone()
}

/// Starts a publisher outside any launcher and SIGKILLs it: its node's resources stay behind,
/// as after a crashed run.
pub fn leave_stale_resources(domain: &str) {
    let mut cmd = Command::new(TESTCHILD.as_str());
    cmd.args(["--domain", domain, "publish", "hexapod/test/stale"]);
    let p = Proc::spawn(&mut cmd, HARD_LIMIT);
    let line = p.wait_for_line("publishing", Duration::from_secs(20));
    assert!(line.starts_with("publishing"), "{line}");
    p.signal(Signal::SIGKILL);
    let mut p = p;
    p.wait(Duration::from_secs(10));
    assert!(!shm_files(domain).is_empty(), "a killed node leaves files");
}
