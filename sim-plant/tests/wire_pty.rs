//! The `wire` subcommand end to end: the binary serves a pseudo-terminal, and masters that know
//! only the protocol (ours in tests/common, and the ROBOTIS dynamixel-sdk in Python) ping, read and
//! write the 18 servos through it. Every test has a hard limit: the child is killed on drop.

mod common;

use std::process::Command;
use std::time::{Duration, Instant};

use common::{BROADCAST, Master, PING, READ, SYNC_WRITE, WRITE, packet, start_wire};

const IDS: [u8; 18] = [
    1, 3, 5, 13, 15, 17, 7, 9, 11, 2, 4, 6, 14, 16, 18, 8, 10, 12,
];

/// Polls `id`'s present position until it is within 3 ticks of `goal` (or `limit` passes).
fn wait_for(m: &mut Master, id: u8, goal: u16, limit: Duration) -> u16 {
    let end = Instant::now() + limit;
    loop {
        let p = m.read_u16(id, 36);
        if p.abs_diff(goal) <= 3 || Instant::now() > end {
            return p;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn a_protocol_only_master_drives_the_servos_over_the_pty() {
    let (_child, path) = start_wire("pty", &[]);
    let mut m = Master::open(&path);
    for id in IDS {
        let s = m
            .request(id, PING, &[])
            .unwrap_or_else(|| panic!("ping {id}"));
        assert_eq!((s.id, s.error), (id, 0));
        assert_eq!(m.read_u16(id, 0), 12, "model number of {id}");
    }
    // absent IDs and broadcasts: silence
    assert_eq!(m.request(42, PING, &[]), None);
    assert_eq!(m.request(BROADCAST, PING, &[]), None);
    // torque on, a goal, and the present position moves there
    assert_eq!(m.request(13, WRITE, &[24, 1]).map(|s| s.error), Some(0));
    let start = m.read_u16(13, 36);
    let goal = start - 200;
    let s = m.request(13, WRITE, &[30, (goal & 0xFF) as u8, (goal >> 8) as u8]);
    assert_eq!(s.map(|s| s.error), Some(0));
    std::thread::sleep(Duration::from_millis(60));
    let mid = m.read_u16(13, 36);
    assert!(
        mid < start && mid > goal,
        "on its way: {start} -> {mid} -> {goal}"
    );
    let end = wait_for(&mut m, 13, goal, Duration::from_secs(5));
    assert!(end.abs_diff(goal) <= 3, "{end} vs {goal}");
    // SYNC_WRITE moves several, silently
    let ids = [14u8, 1, 2];
    let goals: Vec<u16> = ids.iter().map(|id| m.read_u16(*id, 36) - 80).collect();
    let mut params = vec![30, 2];
    for (id, g) in ids.iter().zip(&goals) {
        params.extend_from_slice(&[*id, (g & 0xFF) as u8, (g >> 8) as u8]);
    }
    m.send(&packet(BROADCAST, SYNC_WRITE, &params));
    assert!(
        m.collect(Duration::from_millis(100)).is_empty(),
        "SYNC_WRITE is not answered"
    );
    for (id, g) in ids.iter().zip(&goals) {
        let p = wait_for(&mut m, *id, *g, Duration::from_secs(5));
        assert!(p.abs_diff(*g) <= 3, "ID {id}: {p} vs {g}");
    }
    // a damaged packet for 13: a status with the checksum bit, nothing executed
    let mut bad = packet(13, WRITE, &[25, 1]);
    let n = bad.len();
    bad[n - 1] ^= 0x01;
    m.send(&bad);
    let s = m
        .wait_status(Duration::from_millis(500))
        .expect("an answer to the bad packet");
    assert_eq!((s.id, s.error), (13, 0x10));
    assert_eq!(
        m.request(13, READ, &[25, 1]).map(|s| s.params),
        Some(vec![0])
    );
}

#[test]
fn the_arbotix_relay_answers_sync_read() {
    let (_child, path) = start_wire("arbotix", &["--arbotix"]);
    let mut m = Master::open(&path);
    let s = m.request(253, PING, &[]).expect("the board answers");
    assert_eq!(s.id, 253);
    let s = m
        .request(BROADCAST, 0x84, &[36, 2, 1, 2, 3, 99])
        .expect("one SYNC_READ answer");
    assert_eq!((s.id, s.error, s.params.len()), (BROADCAST, 0, 8));
    assert_eq!(&s.params[6..], &[0xFF, 0xFF], "absent servo 99");
    assert_eq!(
        m.request(1, PING, &[]),
        None,
        "the relay drops pings to servos"
    );
}

#[test]
fn the_robotis_dynamixel_sdk_can_ping_read_and_write_the_servos() {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/..");
    let ensure = Command::new("python3")
        .arg(format!("{root}/scripts/ensure_python_tools.py"))
        .status()
        .expect("python3 runs");
    assert!(ensure.success(), "installing the Python test tools failed");
    let (_child, path) = start_wire("sdk", &[]);
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/dynamixel_sdk_check.py");
    let mut py = common::ChildGuard(
        Command::new("python3")
            .args([script, &path])
            .stdout(std::process::Stdio::piped())
            .spawn()
            .expect("spawn python3"),
    );
    let end = Instant::now() + Duration::from_secs(60);
    let status = loop {
        if let Some(s) = py.0.try_wait().expect("wait") {
            break s;
        }
        assert!(Instant::now() < end, "the SDK check did not finish in 60 s");
        std::thread::sleep(Duration::from_millis(50));
    };
    let mut out = String::new();
    if let Some(mut o) = py.0.stdout.take() {
        let _ = std::io::Read::read_to_string(&mut o, &mut out);
    }
    assert!(status.success(), "dynamixel-sdk checks failed:\n{out}");
    assert!(out.contains("all checks passed"), "{out}");
    assert!(out.contains("ok: ping 18: model 12"), "{out}");
}

#[test]
fn the_wire_face_publishes_truth_and_raw_imu_on_a_tilted_floor() {
    use hexapod_types::ipc::Ipc;
    use hexapod_types::{BodyTruth, ImuRaw, services};
    let (_child, _path) = start_wire("truth", &["--floor-pitch-deg", "4", "--no-noise"]);
    let ipc = Ipc::open("test", &common::unique_domain("truth")).expect("node");
    let truth = ipc
        .subscriber::<BodyTruth>(services::SIM_TRUTH)
        .expect("truth subscriber");
    let imu = ipc
        .subscriber::<ImuRaw>(services::SIM_IMU_RAW)
        .expect("raw imu subscriber");
    let end = Instant::now() + Duration::from_secs(20);
    let (mut t, mut i) = (None, None);
    while Instant::now() < end && (t.is_none() || i.is_none()) {
        std::thread::sleep(Duration::from_millis(20));
        t = truth.latest().expect("receive").or(t);
        i = imu.latest().expect("receive").or(i);
    }
    let t = t.expect("truth published");
    let i = i.expect("IMU published");
    let pitch = 4f64.to_radians();
    assert!((t.floor_rpy_rad[1] - pitch).abs() < 1e-9, "{t:?}");
    assert!((t.rpy_rad[1] - pitch).abs() < 0.5f64.to_radians(), "{t:?}");
    let [ax, ay, az] = i.accel_m_s2;
    assert!(
        ((-ax).atan2(ay.hypot(az)) - pitch).abs() < 1f64.to_radians(),
        "{i:?}"
    );
    assert!(i.header.seq > 0 && t.header.seq > 0);
}

#[test]
fn a_servo_broken_on_sim_control_goes_silent_or_shuts_down_on_the_pty_and_heals() {
    use hexapod_types::ipc::Ipc;
    use hexapod_types::{SimControl, services, servo_fault, sim_command};
    let (_child, path) = start_wire("fault", &[]);
    let ipc = Ipc::open("test", &common::unique_domain("fault")).expect("node");
    let mut control = ipc
        .publisher::<SimControl>(services::SIM_CONTROL)
        .expect("control publisher");
    let mut m = Master::open(&path);
    let mut send = |id: u8, code: u8| {
        control
            .publish(
                SimControl {
                    command: sim_command::SERVO_FAULT,
                    servo_id: id,
                    fault: code,
                    ..SimControl::default()
                },
                0,
            )
            .expect("publish control");
    };
    // until the plant has it (it subscribes at start): the ping's error byte shows it
    let end = Instant::now() + Duration::from_secs(20);
    let mut error = 0;
    while Instant::now() < end && error != 0x20 {
        send(13, servo_fault::OVERLOAD);
        std::thread::sleep(Duration::from_millis(50));
        error = m.request(13, PING, &[]).map_or(0, |s| s.error);
    }
    assert_eq!(error, 0x20, "overload bit in the status");
    assert_eq!(
        m.request(13, READ, &[24, 1]).map(|s| s.params),
        Some(vec![0])
    );
    send(15, servo_fault::SILENT);
    let end = Instant::now() + Duration::from_secs(20);
    while Instant::now() < end && m.request(15, PING, &[]).is_some() {
        send(15, servo_fault::SILENT);
    }
    assert_eq!(m.request(15, PING, &[]), None, "silent");
    assert_eq!(m.request(17, PING, &[]).map(|s| s.error), Some(0));
    // healed: the bit clears; on the wire the torque waits for the master
    send(13, servo_fault::NONE);
    send(15, servo_fault::NONE);
    let end = Instant::now() + Duration::from_secs(20);
    while Instant::now() < end && m.request(15, PING, &[]).is_none() {}
    assert_eq!(m.request(15, PING, &[]).map(|s| s.error), Some(0));
    assert_eq!(m.request(13, PING, &[]).map(|s| s.error), Some(0));
    assert_eq!(
        m.request(13, READ, &[24, 1]).map(|s| s.params),
        Some(vec![0]),
        "torque off until written"
    );
    assert_eq!(m.request(13, WRITE, &[24, 1]).map(|s| s.error), Some(0));
    assert_eq!(
        m.request(13, READ, &[24, 1]).map(|s| s.params),
        Some(vec![1])
    );
}
