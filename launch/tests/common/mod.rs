//! Running the real launcher binary in a test: a private folder and domain, output collected
//! from both streams, a hard time limit, and no process left behind when a test fails.

// Test support: a failed expectation is a failed test.
#![allow(dead_code, clippy::expect_used, clippy::unwrap_used)]

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;

pub const LAUNCHER: &str = env!("CARGO_BIN_EXE_hexapod-launch");
pub const TESTCHILD: &str = env!("CARGO_BIN_EXE_hexapod-launch-testchild");

/// A unique domain for this test process and tag.
pub fn domain(tag: &str) -> String {
    format!("t{}_{tag}", std::process::id())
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
    child: Option<Child>,
    out: Arc<Mutex<String>>,
    err: Arc<Mutex<String>>,
    status: Option<ExitStatus>,
}

fn collect(mut pipe: impl Read + Send + 'static, out: Arc<Mutex<String>>) {
    std::thread::spawn(move || {
        let mut buf = [0u8; 4096];
        while let Ok(n) = pipe.read(&mut buf) {
            if n == 0 {
                break;
            }
            out.lock()
                .expect("output lock")
                .push_str(&String::from_utf8_lossy(&buf[..n]));
        }
    });
}

impl Launch {
    /// Starts `hexapod-launch ARGS` with logs under `files`.
    pub fn start(files: &Files, args: &[&str]) -> Self {
        let mut child = Command::new(LAUNCHER)
            .args(args)
            .arg("--logs")
            .arg(files.logs())
            .env_remove("HEXAPOD_DOMAIN")
            .env("NO_COLOR", "1")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start the launcher");
        let out = Arc::new(Mutex::new(String::new()));
        let err = Arc::new(Mutex::new(String::new()));
        collect(child.stdout.take().expect("stdout"), Arc::clone(&out));
        collect(child.stderr.take().expect("stderr"), Arc::clone(&err));
        Self {
            child: Some(child),
            out,
            err,
            status: None,
        }
    }

    /// Both streams, stderr (the launcher's notes and the children's stderr) first: each is
    /// in order, but two pipes read apart do not interleave by line.
    pub fn output(&self) -> String {
        format!("{}\n--- stdout ---\n{}", self.notes(), self.stdout())
    }

    /// The launcher's stderr.
    pub fn notes(&self) -> String {
        self.err.lock().expect("output lock").clone()
    }

    /// The launcher's stdout.
    pub fn stdout(&self) -> String {
        self.out.lock().expect("output lock").clone()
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

    /// Waits until the output contains `text`; panics (after cleanup) after `limit`.
    pub fn wait_for(&mut self, text: &str, limit: Duration) {
        let start = Instant::now();
        while !self.output().contains(text) {
            if start.elapsed() > limit {
                panic!(
                    "`{text}` did not appear within {limit:?}; output:\n{}",
                    self.output()
                );
            }
            if let Some(c) = self.child.as_mut()
                && let Ok(Some(st)) = c.try_wait()
            {
                // Let the reader threads catch up before judging.
                std::thread::sleep(Duration::from_millis(100));
                if !self.output().contains(text) {
                    panic!(
                        "launcher ended ({st}) without `{text}`; output:\n{}",
                        self.output()
                    );
                }
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Counts occurrences of `text` in the output.
    pub fn count(&self, text: &str) -> usize {
        self.output().matches(text).count()
    }

    pub fn signal(&self, sig: Signal) {
        if let Some(c) = &self.child {
            kill(Pid::from_raw(c.id() as i32), sig).expect("signal the launcher");
        }
    }

    /// Waits for the launcher to exit; kills it and panics after `limit`.
    pub fn wait(&mut self, limit: Duration) -> ExitStatus {
        let start = Instant::now();
        let child = self.child.as_mut().expect("running");
        loop {
            if let Some(st) = child.try_wait().expect("try_wait") {
                self.status = Some(st);
                // The reader threads end at EOF; give them a moment.
                std::thread::sleep(Duration::from_millis(100));
                return st;
            }
            if start.elapsed() > limit {
                panic!(
                    "launcher still running after {limit:?}; output:\n{}",
                    self.output()
                );
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// The pids the launcher reported starting (`started NAME (pid N)`).
    pub fn child_pids(&self) -> Vec<i32> {
        self.output()
            .lines()
            .filter_map(|l| {
                let rest = l.split("(pid ").nth(1)?;
                rest.trim_end_matches(')').parse().ok()
            })
            .collect()
    }
}

/// Whether a process with that pid exists.
pub fn alive(pid: i32) -> bool {
    Path::new(&format!("/proc/{pid}")).exists()
}

impl Drop for Launch {
    fn drop(&mut self) {
        let pids = self.child_pids();
        if let Some(mut c) = self.child.take()
            && self.status.is_none()
        {
            // A failed test: ask the launcher to stop its set, then make sure.
            let _ = kill(Pid::from_raw(c.id() as i32), Signal::SIGTERM);
            let start = Instant::now();
            while start.elapsed() < Duration::from_secs(8) {
                if let Ok(Some(_)) = c.try_wait() {
                    break;
                }
                std::thread::sleep(Duration::from_millis(20));
            }
            let _ = c.kill();
            let _ = c.wait();
        }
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
    fn walk(dir: &Path, prefix: &str, found: &mut Vec<String>) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for e in entries.filter_map(Result::ok) {
            let path = e.path();
            if path.is_dir() {
                walk(&path, prefix, found);
            } else if e
                .file_name()
                .to_str()
                .is_some_and(|n| n.starts_with(prefix))
            {
                found.push(path.display().to_string());
            }
        }
    }
    let prefix = format!("hx_{domain}_");
    let mut found = Vec::new();
    walk(Path::new("/dev/shm"), &prefix, &mut found);
    walk(Path::new("/tmp/iceoryx2"), &prefix, &mut found);
    found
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
    let mut child = std::process::Command::new(TESTCHILD)
        .args(["--domain", domain, "publish", "hexapod/test/stale"])
        .stdout(std::process::Stdio::piped())
        .spawn()
        .expect("testchild");
    let mut line = String::new();
    std::io::BufRead::read_line(
        &mut std::io::BufReader::new(child.stdout.take().expect("stdout")),
        &mut line,
    )
    .expect("first line");
    assert!(line.starts_with("publishing"), "{line}");
    child.kill().expect("SIGKILL");
    child.wait().expect("reap");
    assert!(!shm_files(domain).is_empty(), "a killed node leaves files");
}
