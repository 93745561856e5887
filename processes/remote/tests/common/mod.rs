//! Helpers for the tests that start the real `hexapod-remote` binary: a child that is killed
//! when the test ends (pass or fail), a unique domain per test, and a hard time limit.

#![allow(dead_code, clippy::expect_used)]

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The binary under test.
pub const BIN: &str = env!("CARGO_BIN_EXE_hexapod-remote");

/// A domain no other test (or run) uses.
pub fn unique_domain(name: &str) -> String {
    format!("t{}_{}", std::process::id(), name)
}

/// A child process killed and reaped on drop.
pub struct ChildGuard(pub Child);

impl Drop for ChildGuard {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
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
