//! The `services` subcommand end to end: joint targets and sim control in through iceoryx2,
//! servo states, raw IMU readings and ground truth out, the origin stamp carried. Hard time limits; the
//! child is killed on drop; a domain of its own.

mod common;

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{ChildGuard, unique_domain};
use hexapod_types::ipc::Ipc;
use hexapod_types::{
    BodyTruth, ImuRaw, JointTargets, RobotDescription, ServoStates, SimControl, services,
    sim_command,
};

#[test]
fn services_face_follows_joint_targets_and_floor_steps_and_carries_the_origin() {
    let domain = unique_domain("services");
    let _child = ChildGuard(
        Command::new(env!("CARGO_BIN_EXE_hexapod-sim-plant"))
            .args(["services", "--domain", &domain, "--no-noise"])
            .stdout(Stdio::null())
            .spawn()
            .expect("spawn hexapod-sim-plant services"),
    );
    let ipc = Ipc::open("test", &domain).expect("test node");
    let mut joints = ipc
        .publisher::<JointTargets>(services::IK_JOINTS)
        .expect("joints publisher");
    let mut control = ipc
        .publisher::<SimControl>(services::SIM_CONTROL)
        .expect("control publisher");
    let states = ipc
        .subscriber::<ServoStates>(services::SERVO_STATE)
        .expect("servo state subscriber");
    let imu = ipc
        .subscriber::<ImuRaw>(services::SIM_IMU_RAW)
        .expect("raw imu subscriber");
    // the sim emulates the sensor, not the imu process: nothing of its own on the samples' service
    let fused = ipc
        .subscriber::<hexapod_types::ImuSample>(services::IMU_SAMPLE)
        .expect("imu sample subscriber");
    let truth = ipc
        .subscriber::<BodyTruth>(services::SIM_TRUTH)
        .expect("truth subscriber");

    // the stance goals with LM coxa (index 3) turned 60 ticks, stamped with a known origin
    let d = RobotDescription::phantomx();
    let plant = hexapod_sim_plant::Plant::new(&d, hexapod_sim_plant::PlantConfig::without_noise());
    let mut targets = JointTargets {
        goal_ticks: plant.stance_ticks(),
        ..JointTargets::default()
    };
    targets.goal_ticks[3] -= 60;
    let origin = 4_242_424_242;
    let deadline = Instant::now() + Duration::from_secs(20);
    let mut last_state = None;
    let mut imu_seen = 0;
    let mut last_truth = None;
    while Instant::now() < deadline {
        joints.publish(targets, origin).expect("publish joints");
        std::thread::sleep(Duration::from_millis(20));
        states
            .drain(|s| last_state = Some(s))
            .expect("receive states");
        imu.drain(|r| {
            let now = hexapod_types::time::monotonic_ns();
            assert!(
                r.header.origin_ns <= now && now - r.header.origin_ns < 5_000_000_000,
                "a reading's origin is its read time: {:?}",
                r.header
            );
            assert_eq!(r.mag_fresh, 1);
            imu_seen += 1;
        })
        .expect("receive imu");
        truth
            .drain(|t| last_truth = Some(t))
            .expect("receive truth");
        if let Some(s) = last_state
            && s.header.origin_ns == origin
            && s.present_ticks[3].abs_diff(targets.goal_ticks[3]) <= 3
        {
            break;
        }
    }
    let s = last_state.expect("servo states arrive");
    assert_eq!(
        s.header.origin_ns, origin,
        "origin carried into ServoStates"
    );
    assert!(
        s.present_ticks[3].abs_diff(targets.goal_ticks[3]) <= 3,
        "LM coxa followed: {s:?}"
    );
    assert!(imu_seen > 5, "raw IMU readings arrive");
    assert_eq!(
        fused.drain(|_| {}).expect("receive imu samples"),
        0,
        "no hexapod/imu/sample from the sim-plant"
    );
    let t = last_truth.expect("truth arrives");
    assert_eq!(t.header.origin_ns, origin, "origin carried into BodyTruth");
    assert_eq!(t.fallen, 0);

    // a floor step: the body rolls with the floor
    let roll = 6f64.to_radians();
    let deadline = Instant::now() + Duration::from_secs(20);
    let mut rolled = None;
    while Instant::now() < deadline && rolled.is_none() {
        control
            .publish(
                SimControl {
                    command: sim_command::FLOOR_STEP,
                    floor_rpy_rad: [roll, 0.0, 0.0],
                    ..SimControl::default()
                },
                0,
            )
            .expect("publish control");
        std::thread::sleep(Duration::from_millis(30));
        truth
            .drain(|t| {
                if (t.floor_rpy_rad[0] - roll).abs() < 1e-9 {
                    rolled = Some(t);
                }
            })
            .expect("receive truth");
    }
    let t = rolled.expect("the floor step shows in the truth");
    assert!((t.rpy_rad[0] - roll).abs() < 1f64.to_radians(), "{t:?}");
}

#[test]
fn services_face_breaks_and_heals_a_servo_on_request() {
    let domain = unique_domain("services-fault");
    let _child = ChildGuard(
        Command::new(env!("CARGO_BIN_EXE_hexapod-sim-plant"))
            .args(["services", "--domain", &domain, "--no-noise"])
            .stdout(Stdio::null())
            .spawn()
            .expect("spawn hexapod-sim-plant services"),
    );
    let ipc = Ipc::open("test", &domain).expect("test node");
    let mut control = ipc
        .publisher::<SimControl>(services::SIM_CONTROL)
        .expect("control publisher");
    let states = ipc
        .subscriber::<ServoStates>(services::SERVO_STATE)
        .expect("servo state subscriber");
    // LR coxa (ID 7, index 6) overheats, then heals; published until it shows
    for (code, shows) in [
        (
            hexapod_types::servo_fault::OVERHEAT,
            (|s: &ServoStates| s.temperature_c[6] == 75 && s.torque_enabled[6] == 0)
                as fn(&ServoStates) -> bool,
        ),
        (hexapod_types::servo_fault::NONE, |s: &ServoStates| {
            s.temperature_c[6] < 70 && s.error_bits[6] == 0 && s.torque_enabled[6] == 1
        }),
    ] {
        let deadline = Instant::now() + Duration::from_secs(20);
        let mut seen = None;
        while Instant::now() < deadline && seen.is_none() {
            control
                .publish(
                    SimControl {
                        command: sim_command::SERVO_FAULT,
                        servo_id: 7,
                        fault: code,
                        ..SimControl::default()
                    },
                    0,
                )
                .expect("publish control");
            std::thread::sleep(Duration::from_millis(30));
            states
                .drain(|s| {
                    if shows(&s) {
                        seen = Some(s);
                    }
                })
                .expect("receive states");
        }
        let s = seen.unwrap_or_else(|| panic!("fault {code} never showed in the servo states"));
        assert_eq!(s.online, [1; 18]);
    }
}
