//! Helpers for the tests that start the real `hexapod-remote` binary, on the workspace's test
//! support: a child that is stopped when the test ends (pass or fail), a private domain per test
//! whose iceoryx2 files are removed at the end, and a hard time limit.

#![allow(dead_code, clippy::expect_used)]

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use hexapod_test_support::{STOP_GRACE, TestDomain, stop_child};

/// The binary under test.
pub const BIN: &str = env!("CARGO_BIN_EXE_hexapod-remote");

/// A domain no other test (or run) uses; it stands where a `&str` domain does, and removes its
/// files when it drops (declare it before the children that use it).
pub fn unique_domain(name: &str) -> TestDomain {
    TestDomain::new(name)
}

/// A child process stopped (SIGTERM, then SIGKILL) and reaped on drop.
pub struct ChildGuard(pub Child);

impl Drop for ChildGuard {
    fn drop(&mut self) {
        stop_child(&mut self.0, STOP_GRACE);
    }
}

/// Starts `hexapod-remote ARGS --domain DOMAIN`, its output passed through for failure reports.
pub fn spawn(args: &[&str], domain: &str) -> ChildGuard {
    let child = Command::new(BIN)
        .args(args)
        .args(["--domain", domain])
        .stdin(Stdio::null())
        .stdout(Stdio::inherit())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("start hexapod-remote");
    ChildGuard(child)
}

/// A hard time limit for a test.
pub struct Deadline(Instant);

impl Deadline {
    pub fn after(limit: Duration) -> Self {
        Self(Instant::now() + limit)
    }
    /// Panics (failing the test, killing the child through its guard) once the limit is passed.
    pub fn check(&self, what: &str) {
        assert!(Instant::now() < self.0, "time limit passed while {what}");
    }
}
