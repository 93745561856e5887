//! One control tick of the whole controller chain in one process: `Gait::step` (with the
//! plant's IMU sample) -> `Ik::solve` -> the plant applies the targets and simulates the 20 ms
//! period. This is the in-process harness's cost per tick, and the CPU the controller itself
//! needs per 50 Hz period, without any IPC (compare `hexapod-latency-bench`'s CPU per tick of the
//! processes, which is mostly wake-ups).
//!
//! `cargo bench -p hexapod-tests --bench closed_loop`

#![allow(clippy::expect_used)]

use divan::{Bencher, black_box};
use hexapod_gait::{Gait, GaitConfig};
use hexapod_ik::{Ik, IkOptions};
use hexapod_imu::sim::{SimConfig, SimSource};
use hexapod_sim_plant::{Plant, PlantConfig};
use hexapod_types::{MotionCommand, RobotDescription};

fn main() {
    divan::main();
}

fn walking() -> MotionCommand {
    MotionCommand {
        velocity_m_s: [0.08, 0.02],
        yaw_rate_rad_s: 0.2,
        ..MotionCommand::default()
    }
}

/// Controller only: gait step and IK of one tick (what the two processes compute per period).
#[divan::bench]
fn gait_and_ik_tick(bencher: Bencher) {
    let d = RobotDescription::phantomx();
    let mut gait = Gait::new(&d, GaitConfig::default()).expect("gait");
    let mut ik = Ik::new(&d, IkOptions::default());
    let cmd = walking();
    for _ in 0..100 {
        let _ = ik.solve(&gait.step(&cmd, None));
    }
    bencher.bench_local(|| {
        let feet = gait.step(black_box(&cmd), None);
        black_box(ik.solve(&feet))
    });
}

/// The closed loop: gait (with IMU) -> IK -> plant for one 20 ms period.
#[divan::bench]
fn closed_loop_tick(bencher: Bencher) {
    let d = RobotDescription::phantomx();
    let mut gait = Gait::new(&d, GaitConfig::default()).expect("gait");
    let mut ik = Ik::new(&d, IkOptions::default());
    let mut plant = Plant::new(&d, PlantConfig::default());
    let cmd = walking();
    let period = 1.0 / GaitConfig::default().rate_hz;
    // the plant's raw readings fused by the imu process's sim source, as in the harness
    let mut imu = SimSource::new(SimConfig::new(&d), 0);
    let mut latest = None;
    let mut tick = |gait: &mut Gait, ik: &mut Ik, plant: &mut Plant| {
        for r in plant.take_imu_raw() {
            let t_ns = (r.sim_time_s * 1e9) as u64;
            latest = imu.on_raw(&r.raw, t_ns).sample.map(|s| s.0).or(latest);
        }
        let feet = gait.step(&cmd, latest.as_ref());
        let joints = ik.solve(&feet);
        plant.apply_joint_targets(&joints);
        plant.step(period);
    };
    for _ in 0..100 {
        tick(&mut gait, &mut ik, &mut plant);
    }
    bencher.bench_local(|| {
        tick(&mut gait, &mut ik, &mut plant);
        black_box(plant.truth())
    });
}
