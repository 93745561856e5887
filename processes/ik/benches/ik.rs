//! Benchmarks of the IK's hot path: one `Ik::solve` for all six legs, as the process runs it once
//! per control period, for reachable targets (the normal case), unreachable ones (projection),
//! with smoothing on and with the sag led; and forward kinematics of six legs. Run with
//! `cargo bench -p hexapod-ik`.

use divan::{Bencher, black_box};
use hexapod_ik::{Ik, IkOptions, Kinematics, Preload};
use hexapod_types::{FootTargets, LEGS, RobotDescription};

fn main() {
    divan::main();
}

/// The default stance at the default height, every leg.
fn stance() -> FootTargets {
    let desc = RobotDescription::phantomx();
    let kin = Kinematics::new(&desc);
    let h = desc.stance.default_height_m;
    let mut t = FootTargets::default();
    for leg in 0..LEGS {
        let (r, b) = desc.stance_at(leg, h);
        t.feet_m[leg] = kin.leg_to_body(leg, [r * b.cos(), r * b.sin(), -h]);
    }
    t
}

/// Every foot 0.5 m out: every leg is projected.
fn unreachable() -> FootTargets {
    let desc = RobotDescription::phantomx();
    let kin = Kinematics::new(&desc);
    let mut t = FootTargets::default();
    for leg in 0..LEGS {
        t.feet_m[leg] = kin.leg_to_body(leg, [0.5, 0.05, 0.1]);
    }
    t
}

#[divan::bench]
fn solve_six_legs_stance(bencher: Bencher) {
    let mut ik = Ik::new(&RobotDescription::phantomx(), IkOptions::default());
    let t = stance();
    bencher.bench_local(|| ik.solve(black_box(&t)));
}

#[divan::bench]
fn solve_six_legs_projected(bencher: Bencher) {
    let mut ik = Ik::new(&RobotDescription::phantomx(), IkOptions::default());
    let t = unreachable();
    bencher.bench_local(|| ik.solve(black_box(&t)));
}

#[divan::bench]
fn solve_six_legs_smoothing(bencher: Bencher) {
    let options = IkOptions {
        smoothing: true,
        ..IkOptions::default()
    };
    let mut ik = Ik::new(&RobotDescription::phantomx(), options);
    let t = stance();
    bencher.bench_local(|| ik.solve(black_box(&t)));
}

/// With the sag led (`hexapod-ik --preload`): the weight shared among six feet, each foot's
/// force through its leg's Jacobian (two forward kinematics per joint).
#[divan::bench]
fn solve_six_legs_preload(bencher: Bencher) {
    let options = IkOptions {
        preload: Some(Preload::default()),
        ..IkOptions::default()
    };
    let mut ik = Ik::new(&RobotDescription::phantomx(), options);
    let t = stance();
    bencher.bench_local(|| ik.solve(black_box(&t)));
}

/// Forward kinematics of six legs, as the sim-plant and the recorder run it per sample.
#[divan::bench]
fn fk_body_six_legs(bencher: Bencher) {
    let kin = Kinematics::new(&RobotDescription::phantomx());
    let q = [0.1, -0.3, 0.4];
    bencher.bench_local(|| {
        let mut feet = [[0.0; 3]; LEGS];
        for (leg, foot) in feet.iter_mut().enumerate() {
            *foot = kin.fk_body(leg, black_box(q));
        }
        feet
    });
}
