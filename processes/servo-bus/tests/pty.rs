//! Fault tests over a real pseudo-terminal: the bus opens the pty slave by path through the same
//! `Serial` port the robot uses, and a thread on the pty master plays the 18 servos. The peer
//! corrupts bytes, goes silent and answers with error bits; the driver must count, mark and
//! recover, and never stall or fail.

// Helpers outside #[test] fns panic on purpose: a failed start is a failed test.
#![allow(clippy::expect_used)]

mod common;

use std::time::Duration;

use common::{FakeBus, PtyPeer};
use hexapod_dynamixel::reg;
use hexapod_servo_bus::{Bus, Driver, DriverConfig, Event, Serial, Transport, tools};
use hexapod_types::{JointTargets, RobotDescription, servo_error};

const DT: f64 = 0.02;

fn open(peer: &PtyPeer, transport: Transport) -> Bus<Serial> {
    let port = Serial::open(&peer.slave_path, transport.default_baud()).expect("open the pty");
    // A pty answers in microseconds; keep the tests fast but tolerant of a loaded machine.
    Bus::new(port, transport, transport.default_baud())
        .with_reply_timeout(Duration::from_millis(30))
}

fn start(peer: &PtyPeer, transport: Transport) -> Driver<Bus<Serial>> {
    Driver::start(
        open(peer, transport),
        &RobotDescription::phantomx(),
        DriverConfig::default(),
    )
    .expect("start over the pty")
}

fn targets(ticks: u16) -> JointTargets {
    JointTargets {
        goal_ticks: [ticks; 18],
        ..JointTargets::default()
    }
}

fn joint_of(id: u8) -> usize {
    RobotDescription::phantomx()
        .servo_ids()
        .iter()
        .position(|i| *i == id)
        .expect("id in the description")
}

#[test]
fn pty_positions_follow_the_targets() {
    let peer = PtyPeer::start(FakeBus::phantomx(500));
    let mut d = start(&peer, Transport::Direct);
    d.set_targets(&targets(530));
    let mut t = 0.0;
    let mut last = None;
    for _ in 0..20 {
        t += DT;
        last = Some(d.cycle(t).0);
    }
    let s = last.expect("states");
    assert_eq!(s.present_ticks, [530; 18]);
    assert_eq!(s.online, [1; 18]);
    assert_eq!(
        peer.bus.lock().unwrap().servo(11).u16(reg::GOAL_POSITION),
        530
    );
}

#[test]
fn pty_corrupted_answers_are_counted_and_survived() {
    let mut fake = FakeBus::phantomx(512);
    fake.garbage = vec![0x00, 0xFF, 0x42];
    let peer = PtyPeer::start(fake);
    let mut d = start(&peer, Transport::Direct);
    d.set_targets(&targets(512));
    // Every fourth answer has a flipped byte: a checksum error, then a miss for that servo, but
    // never three in a row for one servo (18 reads a cycle shift the pattern by 2 each cycle).
    peer.bus.lock().unwrap().corrupt_every = 4;
    let mut events = Vec::new();
    let mut t = 0.0;
    for _ in 0..15 {
        t += DT;
        events.extend(d.cycle(t).1);
    }
    let c = d.counters();
    assert!(c.checksum_errors >= 10, "{c:?}");
    assert!(c.bytes_skipped > 0, "{c:?}");
    // A servo misses at most twice in a row: nobody goes offline.
    assert!(
        !events.iter().any(|e| matches!(e, Event::Offline(_))),
        "{events:?}"
    );
    peer.bus.lock().unwrap().corrupt_every = 0;
    let (s, _) = d.cycle(t + DT);
    assert_eq!(s.online, [1; 18]);
}

#[test]
fn pty_silent_peer_marks_servos_offline_without_stalling_and_they_come_back() {
    let peer = PtyPeer::start(FakeBus::phantomx(512));
    let mut d = start(&peer, Transport::Direct);
    d.set_targets(&targets(512));
    peer.bus.lock().unwrap().dead = true;
    let mut events = Vec::new();
    let mut t = 0.0;
    for _ in 0..40 {
        t += DT;
        let before = d.counters().timeouts;
        events.extend(d.cycle(t).1);
        // A dead bus costs a cycle at most two reply timeouts.
        assert!(d.counters().timeouts - before <= 2);
    }
    let offline = events
        .iter()
        .filter(|e| matches!(e, Event::Offline(_)))
        .count();
    assert_eq!(offline, 18, "{events:?}");
    // Offline servos cost one retry per retry period, so cycles go on at once.
    let before = d.counters().timeouts;
    for _ in 0..20 {
        t += DT;
        let (s, _) = d.cycle(t);
        assert_eq!(s.online, [0; 18]);
    }
    let retries = d.counters().timeouts - before;
    assert!(retries <= 3, "{retries} timeouts in 20 cycles");
    peer.bus.lock().unwrap().dead = false;
    let mut back = 0;
    for _ in 0..(18 * 10 + 10) {
        t += DT;
        back += d
            .cycle(t)
            .1
            .iter()
            .filter(|e| matches!(e, Event::Online(_)))
            .count();
    }
    assert_eq!(back, 18);
}

#[test]
fn pty_error_bits_reach_the_states_and_torque_is_restored() {
    let peer = PtyPeer::start(FakeBus::phantomx(512));
    let mut d = start(&peer, Transport::Direct);
    d.set_targets(&targets(512));
    peer.bus
        .lock()
        .unwrap()
        .servo(10)
        .set_error(servo_error::OVERHEAT);
    let mut t = 0.0;
    let mut events = Vec::new();
    for _ in 0..3 {
        t += DT;
        events.extend(d.cycle(t).1);
    }
    let j = joint_of(10);
    assert!(
        events.contains(&Event::ErrorBits(j, servo_error::OVERHEAT)),
        "{events:?}"
    );
    let (s, _) = d.cycle(t + DT);
    assert_eq!(s.error_bits[j], servo_error::OVERHEAT);
    assert_eq!(s.torque_enabled[j], 0);
    peer.bus.lock().unwrap().servo(10).set_error(0);
    let mut events = Vec::new();
    for _ in 0..3 {
        t += DT;
        events.extend(d.cycle(t).1);
    }
    assert!(events.contains(&Event::ErrorCleared(j)), "{events:?}");
    // Writes are unanswered (status return level 1); give the peer a moment to apply them.
    let mut ok = false;
    for _ in 0..100 {
        if peer.bus.lock().unwrap().servo(10).u16(reg::TORQUE_LIMIT) == 1023 {
            ok = true;
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    assert!(ok, "torque limit was not restored");
}

#[test]
fn pty_arbotix_relay_reads_through_sync_read_and_never_pings() {
    let mut fake = FakeBus::phantomx(600);
    fake.relay = true;
    let peer = PtyPeer::start(fake);
    let mut d = start(&peer, Transport::Arbotix);
    d.set_targets(&targets(610));
    let mut t = 0.0;
    let mut last = None;
    for _ in 0..10 {
        t += DT;
        last = Some(d.cycle(t).0);
    }
    assert_eq!(last.expect("states").present_ticks, [610; 18]);
    assert_eq!(peer.bus.lock().unwrap().log.pings_to_relay, 0);
}

#[test]
fn pty_tools_scan_read_write_and_set_id() {
    let mut fake = FakeBus::phantomx(512);
    fake.servos.retain(|id, _| *id <= 3);
    fake.servo(2).write_position(700);
    let peer = PtyPeer::start(fake);
    // 40 ms, not the adapter's few: the peer is a thread on a machine shared with builds, and a
    // scheduling delay past the timeout made a present servo look absent (ID 3 missed at 5 ms).
    let mut bus = open(&peer, Transport::Direct).with_reply_timeout(Duration::from_millis(40));
    let found = tools::scan(&mut bus, 0..=8, |_| {}).expect("scan");
    let ids: Vec<u8> = found.iter().map(|f| f.id).collect();
    assert_eq!(ids, [1, 2, 3]);
    assert_eq!(
        (found[1].model, found[1].position, found[1].voltage_dv),
        (12, 700, 120)
    );
    assert_eq!(
        tools::read_register(&mut bus, 2, 36, 2).expect("read"),
        [0xBC, 0x02]
    );
    tools::write_register(&mut bus, 3, reg::GOAL_POSITION, 300).expect("write");
    assert_eq!(
        tools::read_register(&mut bus, 3, 30, 2).expect("read"),
        [0x2C, 0x01]
    );
    assert!(tools::write_register(&mut bus, 3, reg::LED, 256).is_err());
    assert!(tools::write_register(&mut bus, 3, reg::PRESENT_POSITION, 1).is_err());
    assert!(matches!(
        tools::set_id(&mut bus, 1, 2),
        Err(tools::ToolError::IdTaken(2))
    ));
    assert!(matches!(
        tools::set_id(&mut bus, 9, 10),
        Err(tools::ToolError::NotFound(9))
    ));
    // Torque on first puts each goal at the present position: servo 3's goal was 300, its horn
    // is at 512; nothing may move.
    peer.bus.lock().unwrap().servo(3).write_position(512);
    peer.bus.lock().unwrap().servo(3).table[reg::GOAL_POSITION as usize..][..2]
        .copy_from_slice(&300u16.to_le_bytes());
    tools::torque(&mut bus, &[2, 3], true).expect("torque on");
    assert_eq!(
        tools::read_register(&mut bus, 3, 30, 2).expect("read"),
        [0x00, 0x02]
    );
    assert_eq!(tools::read_register(&mut bus, 3, 24, 1).expect("read"), [1]);
    assert!(matches!(
        tools::torque(&mut bus, &[2, 5], true),
        Err(tools::ToolError::NotFound(5))
    ));
    tools::torque(&mut bus, &[2, 3], false).expect("torque off");
    assert_eq!(tools::read_register(&mut bus, 2, 24, 1).expect("read"), [0]);
    tools::set_id(&mut bus, 1, 7).expect("set-id");
    let ids: Vec<u8> = tools::scan(&mut bus, 0..=8, |_| {})
        .expect("scan")
        .iter()
        .map(|f| f.id)
        .collect();
    assert_eq!(ids, [2, 3, 7]);
}
