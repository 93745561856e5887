//! What every crate's process tests share, so that none of them rewrites process spawning:
//!
//! - [`bin`] / [`find_bin`] / [`example`]: a workspace binary, found the way cargo lays them out
//!   (`CARGO_BIN_EXE_<name>` for a test's own package, else next to the test executable);
//! - [`TestDomain`]: a private iceoryx2 domain per test (`t<pid>-<n>-<tag>`), whose files in
//!   /dev/shm and /tmp/iceoryx2 are removed when it drops, also after a failed assertion;
//!   [`TestDomain::wait_for_service`] waits until a process has opened a service;
//! - [`Proc`]: a child process with its stdout and stderr collected, a hard time limit after
//!   which it is killed, and SIGTERM-then-SIGKILL when the test ends, pass or fail;
//!   [`stop_child`] does the last part for a test that holds a `std::process::Child` itself;
//! - [`OnPty`]: a child on a pseudo-terminal of its own (keys typed, the screen's bytes kept),
//!   and [`bare_newlines`], the staircase check;
//! - [`traffic`]: the sim set's traffic at its rates, and a process's CPU time, for subscriber
//!   benchmarks.
//!
//! ```no_run
//! use std::time::Duration;
//! use hexapod_test_support::{Proc, TestDomain, bin};
//!
//! let domain = TestDomain::new("ik");
//! // In hexapod-ik's own tests: `env!("CARGO_BIN_EXE_hexapod-ik")`.
//! let mut ik = Proc::spawn(&mut domain.command(bin("hexapod-ik")), Duration::from_secs(30));
//! domain.wait_for_service("hexapod/ik/joints", Duration::from_secs(10));
//! ik.signal(nix::sys::signal::Signal::SIGTERM);
//! assert!(ik.wait(Duration::from_secs(5)).success(), "{}", ik.output());
//! // `ik` drops before `domain` (reverse order of declaration): the child is gone before its
//! // domain's files are removed.
//! ```
//!
//! Everything here panics with the child's output on failure: in a test, a panic is the report.

mod bins;
mod domain;
mod proc;
mod pty;
pub mod traffic;

pub use bins::{MissingBinary, bin, binary_dir, example, find_bin};
pub use domain::{TEST_DOMAIN_MARK, TestDomain, domain_files, remove_domain_files};
pub use proc::{ChildHandle, Proc, STOP_GRACE, stop_child};
pub use pty::{OnPty, bare_newlines};
