//! After a clean run of a single binary (started, running its loop, stopped by SIGTERM), nothing
//! of its domain is left in /dev/shm or /tmp/iceoryx2 (issue 12, "Shown by"): the node removes
//! its own files and, being the domain's last, the domain's node counter (`hexapod_types::ipc`).
//!
//! The check runs before the test's [`TestDomain`] drops, so it sees what the process left, not
//! what the test support's cleanup would remove. The servo-bus needs a bus (its process tests
//! run it on a pseudo-terminal); the launcher's own test checks a whole set.

// Test helpers: a failed step is a failed test.
#![allow(clippy::expect_used)]

use std::time::{Duration, Instant};

use hexapod_test_support::{Proc, TestDomain, bin};
use hexapod_types::ipc::Ipc;
use hexapod_types::{Diagnostics, services};
use nix::sys::signal::Signal;

const LIMIT: Duration = Duration::from_secs(20);

/// Runs `binary ARGS` in a fresh domain until it has published its diagnostics (so its loop
/// runs), stops it with SIGTERM and returns the domain's files after its exit.
fn files_left_by(binary: &str, args: &[&str], process: &str) -> Vec<std::path::PathBuf> {
    let domain = TestDomain::new(process);
    let mut cmd = domain.command(bin(binary));
    cmd.args(args);
    let mut p = Proc::spawn(&mut cmd, Duration::from_secs(60));
    {
        // The probe's node drops before the process stops: the process is the domain's last.
        let probe = Ipc::open("probe", domain.name()).expect("probe node");
        let diag = probe
            .subscriber::<Diagnostics>(&services::diag(process))
            .expect("diagnostics subscriber");
        let start = Instant::now();
        while diag.latest().expect("receive").is_none() {
            assert!(
                start.elapsed() < LIMIT && p.try_status().is_none(),
                "{binary} published no diagnostics:\n{}",
                p.output()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }
    p.signal(Signal::SIGTERM);
    let status = p.wait(LIMIT);
    assert!(
        status.success(),
        "{binary} on SIGTERM: {status}\n{}",
        p.output()
    );
    domain.files()
}

#[test]
fn ik_leaves_nothing_after_a_clean_exit() {
    assert_eq!(
        files_left_by("hexapod-ik", &[], "ik"),
        Vec::<std::path::PathBuf>::new()
    );
}

#[test]
fn gait_leaves_nothing_after_a_clean_exit() {
    assert_eq!(
        files_left_by("hexapod-gait", &[], "gait"),
        Vec::<std::path::PathBuf>::new()
    );
}

#[test]
fn sim_plant_leaves_nothing_after_a_clean_exit() {
    assert_eq!(
        files_left_by("hexapod-sim-plant", &["services"], "sim-plant"),
        Vec::<std::path::PathBuf>::new()
    );
}

#[test]
fn recorder_leaves_nothing_after_a_clean_exit() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().join("run.mcap");
    let out = out.to_str().expect("utf-8 path");
    assert_eq!(
        files_left_by("hexapod-record", &["-o", out], "recorder"),
        Vec::<std::path::PathBuf>::new()
    );
}

#[test]
fn imu_sim_source_leaves_nothing_after_a_clean_exit() {
    assert_eq!(
        files_left_by("hexapod-imu", &["sim"], "imu"),
        Vec::<std::path::PathBuf>::new()
    );
}

#[test]
fn remote_script_leaves_nothing_when_it_ends_by_itself() {
    let dir = tempfile::tempdir().expect("temp dir");
    let scenario = dir.path().join("short.toml");
    std::fs::write(
        &scenario,
        "name = \"short\"\n[[segment]]\nduration_s = 0.3\nvelocity_m_s = [0.02, 0.0]\n",
    )
    .expect("write the scenario");
    let domain = TestDomain::new("remote");
    let mut cmd = domain.command(bin("hexapod-remote"));
    cmd.arg("script")
        .arg(&scenario)
        .args(["--quiet", "--grace-s", "0.2"]);
    let mut p = Proc::spawn(&mut cmd, Duration::from_secs(60));
    let status = p.wait(LIMIT);
    assert!(status.success(), "{status}\n{}", p.output());
    assert_eq!(domain.files(), Vec::<std::path::PathBuf>::new());
}
