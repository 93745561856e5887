//! The real `hexapod-imu` binary without hardware: a wrong bus node is refused at once with a
//! message that names it and says what to check, a bad calibration file names its key, and
//! `--help` documents the hardware arguments. (Bus faults after start-up are the supervisor's job
//! and are tested against a mock bus in `src/pipeline.rs`.) Each run has a private domain, whose
//! iceoryx2 files go with the test, and a hard time limit (hexapod-test-support).

// Test helpers outside #[test] functions: a failed set-up should fail the test loudly.
#![allow(clippy::expect_used)]

use std::process::Output;
use std::time::Duration;

use hexapod_test_support::{Proc, TestDomain};

const BIN: &str = env!("CARGO_BIN_EXE_hexapod-imu");

/// Runs the binary in a domain of its own with a hard time limit (the test fails with its output
/// when it is still running after `limit`).
fn run(args: &[&str], limit: Duration) -> Output {
    let domain = TestDomain::new("imucli");
    let mut p = Proc::spawn(domain.command(BIN).args(args), limit);
    let status = p.wait(limit);
    Output {
        status,
        stdout: p.stdout().into_bytes(),
        stderr: p.stderr().into_bytes(),
    }
}

#[test]
fn a_missing_bus_node_is_refused_with_what_to_check() {
    let out = run(
        &["run", "--bus", "/dev/i2c-does-not-exist"],
        Duration::from_secs(20),
    );
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("/dev/i2c-does-not-exist"), "{err}");
    assert!(err.contains("--bus"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn a_bad_address_and_a_bad_calibration_are_refused() {
    let out = run(
        &["run", "--bus", "/dev/i2c-2", "--address", "0x80"],
        Duration::from_secs(20),
    );
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("7-bit"));

    let dir = tempfile::tempdir().expect("tempdir");
    let cal = dir.path().join("cal.toml");
    std::fs::write(
        &cal,
        "accel_offset_m_s2 = [0.0, 0.0, 0.0]\naccel_scale = [1.0, 1.0, 7.0]\n\
         mag_offset_ut = [0.0, 0.0, 0.0]\nmag_scale = [1.0, 1.0, 1.0]\n",
    )
    .expect("write");
    let cal = cal.to_string_lossy().into_owned();
    let out = run(
        &["run", "--bus", "/dev/i2c-2", "--calibration", &cal],
        Duration::from_secs(20),
    );
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("accel_scale[2]"), "{err}");
}

#[test]
fn help_documents_the_hardware_arguments() {
    let out = run(&["run", "--help"], Duration::from_secs(20));
    assert!(out.status.success());
    let help = String::from_utf8_lossy(&out.stdout);
    for word in [
        "--bus",
        "--address",
        "--calibration",
        "--robot",
        "--rate",
        "--domain",
    ] {
        assert!(help.contains(word), "{word} missing from:\n{help}");
    }
}
