//! Helpers for the recorder's process tests, on the workspace's test support: private domains
//! whose iceoryx2 files are removed at the end, children with a hard time limit that are stopped
//! when a test fails, their output lines waited for with a deadline.

#![allow(dead_code, clippy::expect_used)]

use std::process::{Command, ExitStatus};
use std::time::{Duration, Instant};

use hexapod_test_support::{ChildHandle, TestDomain};

/// A hard limit for one child: past it the child is killed and the test fails.
const HARD_LIMIT: Duration = Duration::from_secs(120);

/// A domain no other test (or test run) uses; it stands where a `&str` domain does, and
/// removes its files when it drops (declare it before the children that use it).
pub fn unique_domain(tag: &str) -> TestDomain {
    TestDomain::new(tag)
}

/// A child process ([`hexapod_test_support::Proc`]) with `child` to poll its exit.
pub struct Proc {
    inner: hexapod_test_support::Proc,
    pub child: ChildHandle,
}

impl Proc {
    pub fn spawn(cmd: &mut Command) -> Proc {
        let inner = hexapod_test_support::Proc::spawn(cmd, HARD_LIMIT);
        let child = inner.handle();
        Proc { inner, child }
    }

    /// Waits until a line of stdout or stderr contains `needle`; panics after `limit`.
    pub fn wait_for_line(&mut self, needle: &str, limit: Duration) -> String {
        self.inner.wait_for_line(needle, limit)
    }

    /// Sends a signal.
    pub fn signal(&self, sig: nix::sys::signal::Signal) {
        self.inner.signal(sig);
    }

    /// Waits for the exit; kills and panics after `limit`.
    pub fn wait(&mut self, limit: Duration) -> ExitStatus {
        self.inner.wait(limit)
    }

    /// Everything the child printed so far.
    pub fn output(&mut self) -> String {
        self.inner.output()
    }
}

/// The recorder binary with the fast flush and discovery the tests rely on.
pub fn recorder(domain: &str, out: &std::path::Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_hexapod-record"));
    c.args([
        "--domain",
        domain,
        "--flush-ms",
        "100",
        "--rescan-ms",
        "100",
        "--progress-s",
        "0",
        "-o",
    ])
    .arg(out);
    c
}

/// Polls `f` until it returns Some, panicking after `limit`.
pub fn eventually<T>(limit: Duration, what: &str, mut f: impl FnMut() -> Option<T>) -> T {
    let end = Instant::now() + limit;
    loop {
        if let Some(v) = f() {
            return v;
        }
        assert!(Instant::now() < end, "{what}: not within {limit:?}");
        std::thread::sleep(Duration::from_millis(20));
    }
}
