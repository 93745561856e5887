//! Helpers for the recorder's process tests: unique domains, children that are killed when a
//! test fails or runs over its time limit, reading their output lines with a deadline.

#![allow(dead_code, clippy::expect_used)]

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::mpsc::{Receiver, channel};
use std::time::{Duration, Instant};

/// A domain no other test (or test run) uses.
pub fn unique_domain(tag: &str) -> String {
    format!("t{}_{tag}", std::process::id())
}

/// A child process that is killed on drop, with its stdout and stderr lines on channels.
pub struct Proc {
    pub child: Child,
    pub stdout: Receiver<String>,
    pub stderr: Receiver<String>,
    pub out_seen: Vec<String>,
    pub err_seen: Vec<String>,
}

impl Proc {
    pub fn spawn(cmd: &mut Command) -> Proc {
        let mut child = cmd
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .stdin(Stdio::null())
            .spawn()
            .expect("spawn child");
        let (tx_out, stdout) = channel();
        let (tx_err, stderr) = channel();
        let out = child.stdout.take().expect("stdout");
        let err = child.stderr.take().expect("stderr");
        std::thread::spawn(move || {
            for line in BufReader::new(out).lines().map_while(Result::ok) {
                let _ = tx_out.send(line);
            }
        });
        std::thread::spawn(move || {
            for line in BufReader::new(err).lines().map_while(Result::ok) {
                let _ = tx_err.send(line);
            }
        });
        Proc {
            child,
            stdout,
            stderr,
            out_seen: Vec::new(),
            err_seen: Vec::new(),
        }
    }

    fn collect(&mut self) {
        while let Ok(l) = self.stdout.try_recv() {
            self.out_seen.push(l);
        }
        while let Ok(l) = self.stderr.try_recv() {
            self.err_seen.push(l);
        }
    }

    /// Waits until a line of stdout or stderr contains `needle`; panics after `limit`.
    pub fn wait_for_line(&mut self, needle: &str, limit: Duration) -> String {
        let end = Instant::now() + limit;
        loop {
            self.collect();
            if let Some(l) = self
                .out_seen
                .iter()
                .chain(&self.err_seen)
                .find(|l| l.contains(needle))
            {
                return l.clone();
            }
            if let Ok(Some(status)) = self.child.try_wait() {
                std::thread::sleep(Duration::from_millis(50));
                self.collect();
                panic!(
                    "child exited ({status}) before printing `{needle}`:\n{}",
                    self.output()
                );
            }
            assert!(
                Instant::now() < end,
                "no line with `{needle}` within {limit:?}:\n{}",
                self.output()
            );
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Sends a signal.
    pub fn signal(&self, sig: nix::sys::signal::Signal) {
        nix::sys::signal::kill(nix::unistd::Pid::from_raw(self.child.id() as i32), sig)
            .expect("signal");
    }

    /// Waits for the exit; kills and panics after `limit`.
    pub fn wait(&mut self, limit: Duration) -> ExitStatus {
        let end = Instant::now() + limit;
        loop {
            if let Some(status) = self.child.try_wait().expect("try_wait") {
                std::thread::sleep(Duration::from_millis(50));
                self.collect();
                return status;
            }
            if Instant::now() > end {
                let _ = self.child.kill();
                self.collect();
                panic!("child did not exit within {limit:?}:\n{}", self.output());
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Everything the child printed so far.
    pub fn output(&mut self) -> String {
        self.collect();
        format!(
            "stdout:\n{}\nstderr:\n{}",
            self.out_seen.join("\n"),
            self.err_seen.join("\n")
        )
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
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
