//! Benchmark of one control period of the gait (`cargo bench -p hexapod-gait`): walking and
//! turning with swings in flight, the common hot path, a full reversal every period, walking
//! while balancing on a slope, balancing in place on a 10 degree floor, and the same walking
//! period through the event core the process runs (command in, tick out).

use hexapod_gait::{Gait, GaitConfig};
use hexapod_types::{GaitMode, ImuSample, MotionCommand, RobotDescription};

fn main() {
    divan::main();
}

fn walking(mode: GaitMode) -> (Gait, MotionCommand) {
    let desc = RobotDescription::phantomx();
    let Ok(mut g) = Gait::new(&desc, GaitConfig::default()) else {
        panic!("the built-in PhantomX description must give a gait");
    };
    let cmd = MotionCommand {
        velocity_m_s: [0.08, 0.03],
        yaw_rate_rad_s: 0.3,
        mode: mode as u8,
        ..MotionCommand::default()
    };
    // walk into steady state so swings and queue decisions are in the measurement
    for _ in 0..200 {
        g.step(&cmd, None);
    }
    (g, cmd)
}

#[divan::bench(args = [GaitMode::Combined, GaitMode::FurthestBehind, GaitMode::TimeToBoundary])]
fn step_walking(bencher: divan::Bencher, mode: GaitMode) {
    let (mut g, cmd) = walking(mode);
    bencher.bench_local(|| divan::black_box(g.step(divan::black_box(&cmd), None)));
}

#[divan::bench]
fn step_reversing_every_sample(bencher: divan::Bencher) {
    let (mut g, cmd) = walking(GaitMode::Combined);
    let back = MotionCommand {
        velocity_m_s: [-cmd.velocity_m_s[0], -cmd.velocity_m_s[1]],
        yaw_rate_rad_s: -cmd.yaw_rate_rad_s,
        ..cmd
    };
    let mut flip = false;
    bencher.bench_local(|| {
        flip = !flip;
        let c = if flip { &back } else { &cmd };
        divan::black_box(g.step(divan::black_box(c), None))
    });
}

#[divan::bench]
fn step_balance_walk_on_a_slope(bencher: divan::Bencher) {
    let (mut g, cmd) = walking(GaitMode::BalanceWalk);
    let floor = [0.08, -0.05];
    let mut imu = ImuSample::default();
    for _ in 0..200 {
        let out = g.step(&cmd, Some(&imu));
        imu.rpy_rad = [
            floor[0] - out.floor_roll_pitch_rad[0],
            floor[1] - out.floor_roll_pitch_rad[1],
            0.0,
        ];
    }
    bencher.bench_local(|| divan::black_box(g.step(divan::black_box(&cmd), Some(&imu))));
}

#[divan::bench]
fn step_balance_stand_on_10_degrees(bencher: divan::Bencher) {
    let desc = RobotDescription::phantomx();
    let Ok(mut g) = Gait::new(&desc, GaitConfig::default()) else {
        panic!("the built-in PhantomX description must give a gait");
    };
    let cmd = MotionCommand {
        mode: GaitMode::BalanceStand as u8,
        ..MotionCommand::default()
    };
    let floor = [10f64.to_radians(), 0.0];
    let mut imu = ImuSample::default();
    for _ in 0..200 {
        let out = g.step(&cmd, Some(&imu));
        imu.rpy_rad = [
            floor[0] - out.floor_roll_pitch_rad[0],
            floor[1] - out.floor_roll_pitch_rad[1],
            0.0,
        ];
    }
    bencher.bench_local(|| divan::black_box(g.step(divan::black_box(&cmd), Some(&imu))));
}

/// What the process runs per control period: the command arriving and the tick through the
/// event core (its stale-command and IMU-age checks around the same step), walking in Combined.
#[divan::bench]
fn core_command_and_tick_walking(bencher: divan::Bencher) {
    let (g, cmd) = walking(GaitMode::Combined);
    let mut core = hexapod_gait::GaitCore::new(g);
    let period = core.period_ns();
    let mut now = 1_000_000_000u64;
    bencher.bench_local(|| {
        now += period;
        core.handle(hexapod_gait::Event::Command {
            command: cmd,
            received_ns: now,
        });
        divan::black_box(core.handle(hexapod_gait::Event::Tick { now_ns: now }))
    });
}

/// What the gait reads of the ground from one `ServoStates` (issue 16): the six feet's forces
/// from their loads through the legs' Jacobians, and which legs still turn, as the event core
/// does for every servo state it takes in.
#[divan::bench]
fn ground_feel_of_one_servo_state(bencher: divan::Bencher) {
    let desc = RobotDescription::phantomx();
    let chain = hexapod_types::chain::KinematicChain::new(&desc);
    let mut before = hexapod_types::ServoStates {
        online: [1; hexapod_types::JOINTS],
        torque_enabled: [1; hexapod_types::JOINTS],
        ..Default::default()
    };
    for (i, t) in before.present_ticks.iter_mut().enumerate() {
        *t = 480 + (i as u16 * 7) % 90;
    }
    let mut now = before;
    for (i, l) in now.load.iter_mut().enumerate() {
        *l = (i as i16 * 37) % 400 - 200;
    }
    now.present_ticks[4] += 12;
    bencher.bench_local(|| {
        let f = hexapod_gait::foot_forces(&chain, &desc, divan::black_box(&now), 1.5);
        let m = hexapod_gait::legs_moving(&desc, &before, &now, 0.02, 3.0);
        divan::black_box((f, m))
    });
}
