//! Hot paths of the IMU: one fusion update (both filters, with and without magnetometer) and one
//! whole pipeline sample. At 100 Hz the budget is 10 ms; these take microseconds.
//! `cargo bench -p hexapod-imu`.

use hexapod_imu::calibration::Calibration;
use hexapod_imu::fusion::{FilterKind, Fusion};
use hexapod_imu::mpu9150::RawSample;
use hexapod_imu::pipeline::Pipeline;
use hexapod_types::imu_status;

fn main() {
    divan::main();
}

const GYRO: [f64; 3] = [0.01, -0.02, 0.3];
const ACCEL: [f64; 3] = [0.3, -0.2, 9.7];
const MAG: [f64; 3] = [20.0, 3.0, -40.0];

#[divan::bench(args = [false, true])]
fn mahony_update(b: divan::Bencher, with_mag: bool) {
    let mut f = Fusion::with_filter(100.0, FilterKind::DEFAULT);
    f.update(GYRO, ACCEL, Some(MAG));
    b.bench_local(|| {
        f.update(divan::black_box(GYRO), ACCEL, with_mag.then_some(MAG));
        f.quaternion_xyzw()
    });
}

#[divan::bench(args = [false, true])]
fn madgwick_update(b: divan::Bencher, with_mag: bool) {
    let mut f = Fusion::with_filter(100.0, FilterKind::Madgwick { beta: 0.1 });
    f.update(GYRO, ACCEL, Some(MAG));
    b.bench_local(|| {
        f.update(divan::black_box(GYRO), ACCEL, with_mag.then_some(MAG));
        f.quaternion_xyzw()
    });
}

#[divan::bench]
fn pipeline_sample(b: divan::Bencher) {
    let mut p = Pipeline::new(100.0, Calibration::default(), [0.0, 0.0, 90.0], 10);
    let raw = RawSample {
        accel_m_s2: ACCEL,
        gyro_rad_s: GYRO,
        temperature_c: 30.0,
        bytes: [0; 14],
    };
    b.bench_local(|| p.process(divan::black_box(&raw), Some(MAG), true, imu_status::OK));
}
