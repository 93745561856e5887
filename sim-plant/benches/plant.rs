//! How fast the whole plant runs: one simulated second (100 model samples of 18 servos, leg
//! kinematics, contact fit, loads and the raw IMU reading) per iteration, standing and walking.
//! Target (issue 4): well under 1 ms of CPU per simulated second. And what keeping the world
//! costs the binary per publish tick (`--snapshot`, issue 14): taking, encoding and writing it.
//!
//! `cargo bench -p hexapod-sim-plant --bench plant`

use divan::{Bencher, black_box};
use hexapod_sim_plant::{Plant, PlantConfig, SnapshotFile};
use hexapod_types::{JointTargets, RobotDescription};

fn main() {
    divan::main();
}

/// Standing still with sensor noise on (the IMU and fusion run every sample).
#[divan::bench]
fn one_sim_second_standing(bencher: Bencher) {
    let d = RobotDescription::phantomx();
    let mut plant = Plant::new(&d, PlantConfig::default());
    bencher.bench_local(|| {
        plant.step(black_box(1.0));
        black_box(plant.truth())
    });
}

/// Every servo moving: goals change every 20 ms (the gait's rate) in a tripod pattern that lifts
/// and sets down legs, so contacts change and the fit iterates.
#[divan::bench]
fn one_sim_second_stepping(bencher: Bencher) {
    let d = RobotDescription::phantomx();
    let mut plant = Plant::new(&d, PlantConfig::default());
    let stance = plant.stance_ticks();
    let mut k: u32 = 0;
    bencher.bench_local(|| {
        for _ in 0..50 {
            k += 1;
            let phase = f64::from(k % 50) / 50.0 * std::f64::consts::TAU;
            let mut t = JointTargets {
                goal_ticks: stance,
                ..JointTargets::default()
            };
            for leg in 0..6 {
                let s = if leg % 2 == 0 { 1.0 } else { -1.0 };
                let lift = (s * phase.sin()).max(0.0) * 60.0;
                let swing = s * phase.cos() * 25.0;
                let i = leg * 3;
                t.goal_ticks[i] = (f64::from(stance[i]) + swing) as u16;
                let fdir = if leg < 3 { -1.0 } else { 1.0 };
                t.goal_ticks[i + 1] = (f64::from(stance[i + 1]) + fdir * lift) as u16;
            }
            plant.apply_joint_targets(&t);
            plant.step(0.02);
        }
        black_box(plant.truth())
    });
}

/// A walked plant (legs in the air, goals queued), as the snapshots see it mid-run.
fn walked_plant() -> Plant {
    let d = RobotDescription::phantomx();
    let mut plant = Plant::new(&d, PlantConfig::default());
    let stance = plant.stance_ticks();
    for k in 0..100u32 {
        let mut t = JointTargets {
            goal_ticks: stance,
            moving_speed: [300; 18],
            ..JointTargets::default()
        };
        let lift = if k % 20 < 10 { 40 } else { 0 };
        t.goal_ticks[1] = stance[1].saturating_sub(lift);
        plant.apply_joint_targets(&t);
        plant.step(0.02);
    }
    plant
}

/// `Plant::snapshot` alone: copying the state out.
#[divan::bench]
fn snapshot_take(bencher: Bencher) {
    let plant = walked_plant();
    bencher.bench_local(|| black_box(plant.snapshot()));
}

/// `Plant::snapshot` and its JSON text, in memory.
#[divan::bench]
fn snapshot_to_json(bencher: Bencher) {
    let plant = walked_plant();
    bencher.bench_local(|| black_box(plant.snapshot().to_json()));
}

/// What the binary does after every publish tick with `--snapshot`: take the snapshot, encode
/// it, write it to a temporary file and rename that over the snapshot (here in the system's
/// temporary folder).
#[divan::bench]
fn snapshot_store(bencher: Bencher) {
    let plant = walked_plant();
    let dir = std::env::temp_dir().join(format!("hexapod-sim-plant-bench-{}", std::process::id()));
    let _ = std::fs::create_dir_all(&dir);
    let file = SnapshotFile::new(dir.join("plant-snapshot.json"));
    bencher.bench_local(|| black_box(file.store(&plant.snapshot())));
    let _ = std::fs::remove_dir_all(&dir);
}
