//! `hexapod-imu sim` end to end: raw samples of a tilted, still sensor published on
//! `hexapod/sim/imu_raw` come back as fused `hexapod/imu/sample`s with the raw samples' origin
//! stamps, and samples turn FAULT when the raw ones stop; a bad robot file is refused naming it.
//! Hard time limits; the child is stopped at the end and its domain's files removed (through
//! hexapod-test-support, even when a test fails). (The rules themselves are unit-tested in
//! `src/sim.rs`.)

// Test helpers: a failed set-up should fail the test loudly.
#![allow(clippy::expect_used)]

use std::process::Stdio;
use std::time::{Duration, Instant};

use hexapod_test_support::{Proc, TestDomain};

use hexapod_types::ipc::Ipc;
use hexapod_types::{ImuRaw, ImuSample, imu_status, services};

const BIN: &str = env!("CARGO_BIN_EXE_hexapod-imu");

#[test]
fn raw_samples_are_fused_with_their_origin_and_turn_fault_when_they_stop() {
    let domain = TestDomain::new("imusim");
    let _child = Proc::spawn(
        domain.command(BIN).args(["sim", "--bias-seconds", "0.2"]),
        Duration::from_secs(60),
    );
    let ipc = Ipc::open("test", domain.name()).expect("test node");
    let mut raw = ipc
        .publisher::<ImuRaw>(services::SIM_IMU_RAW)
        .expect("raw publisher");
    let samples = ipc
        .subscriber::<ImuSample>(services::IMU_SAMPLE)
        .expect("sample subscriber");
    let roll = 5f64.to_radians();
    let g = 9.80665;
    let reading = ImuRaw {
        accel_m_s2: [0.0, g * roll.sin(), g * roll.cos()],
        mag_ut: [16.0, 0.0, -48.0],
        temperature_c: 31.0,
        mag_fresh: 1,
        ..ImuRaw::default()
    };
    let deadline = Instant::now() + Duration::from_secs(20);
    let mut origin = 1_000_000_000u64;
    let mut last_ok = None;
    while Instant::now() < deadline && last_ok.is_none() {
        origin += 10_000_000;
        raw.publish(reading, origin).expect("publish raw");
        std::thread::sleep(Duration::from_millis(10));
        samples
            .drain(|s| {
                if s.status == imu_status::OK {
                    last_ok = Some(s);
                }
            })
            .expect("receive samples");
    }
    let s = last_ok.expect("OK samples arrive once the bias is known");
    assert!(
        s.header.origin_ns > 1_000_000_000 && s.header.origin_ns <= origin,
        "origin carried from the raw sample: {:?}",
        s.header
    );
    assert!((s.rpy_rad[0] - roll).abs() < 0.5f64.to_radians(), "{s:?}");

    // the raw samples stop: FAULT samples follow
    let deadline = Instant::now() + Duration::from_secs(20);
    let mut fault = None;
    while Instant::now() < deadline && fault.is_none() {
        std::thread::sleep(Duration::from_millis(20));
        samples
            .drain(|s| {
                if s.status == imu_status::FAULT {
                    fault = Some(s);
                }
            })
            .expect("receive samples");
    }
    assert!(fault.is_some(), "FAULT samples after the raw ones stopped");
}

#[test]
fn a_bad_robot_file_is_refused_naming_it() {
    let domain = TestDomain::new("imusimbad");
    let out = domain
        .command(BIN)
        .args(["sim", "--robot", "/nonexistent/robot.toml"])
        .stdin(Stdio::null())
        .output()
        .expect("run hexapod-imu sim");
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.starts_with("hexapod-imu: error: ") && err.contains("/nonexistent/robot.toml"),
        "{err}"
    );
}
