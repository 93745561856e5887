//! The wire face through its library API with simulated time: a master written only from the
//! protocol (tests/common) talks to [`Wire`] in front of a [`Plant`], so speeds can be checked
//! against the servo model exactly, without wall-clock timing.

mod common;

use common::{
    ACTION, BROADCAST, PING, READ, REG_WRITE, SYNC_WRITE, WRITE, WireBus, packet, parse_statuses,
};
use hexapod_sim_plant::{Plant, PlantConfig};
use hexapod_types::RobotDescription;

/// The plant without noise behind the wire face, so speeds can be checked exactly.
fn bus(arbotix: bool) -> WireBus {
    WireBus::new(
        Plant::new(&RobotDescription::phantomx(), PlantConfig::without_noise()),
        arbotix,
    )
}

const IDS: [u8; 18] = [
    1, 3, 5, 13, 15, 17, 7, 9, 11, 2, 4, 6, 14, 16, 18, 8, 10, 12,
];

#[test]
fn all_18_answer_ping_with_their_id_and_report_model_12() {
    let mut b = bus(false);
    for id in IDS {
        let s = b.one(id, PING, &[]);
        assert_eq!((s.id, s.error, s.params.len()), (id, 0, 0));
        assert_eq!(b.read_u16(id, 0), 12, "model number of {id}");
    }
    // the return delay the servo waits is its register (default 250 x 2 us)
    let r = b.wire.receive(&mut b.plant, &packet(1, PING, &[]), 1.0);
    assert_eq!(r[0].delay_us, 500);
}

#[test]
fn absent_ids_and_broadcasts_stay_silent() {
    let mut b = bus(false);
    for id in [0, 19, 100, 200, 253] {
        assert!(b.send(id, PING, &[]).is_empty(), "ID {id}");
        assert!(b.send(id, READ, &[0, 2]).is_empty(), "ID {id}");
    }
    assert!(b.send(BROADCAST, PING, &[]).is_empty());
    // a broadcast WRITE is executed by all without a word: LED on everywhere
    assert!(b.send(BROADCAST, WRITE, &[25, 1]).is_empty());
    for id in IDS {
        assert_eq!(b.one(id, READ, &[25, 1]).params, vec![1]);
    }
}

#[test]
fn a_goal_moves_the_servo_at_the_models_saturation_speed() {
    let mut b = bus(false);
    // LM coxa (ID 13, unloaded: its axis is vertical): torque on, then a goal 330 ticks (97 deg)
    // away. The model is saturated from about 70 ms (after the derivative kick) until the error
    // falls to sat / (P / (1 + D)) = 66 deg, about 130 ms.
    assert_eq!(b.one(13, WRITE, &[24, 1]).error, 0);
    let start = b.read_u16(13, 36);
    let goal = start - 330;
    assert_eq!(
        b.one(13, WRITE, &[30, (goal & 0xFF) as u8, (goal >> 8) as u8])
            .error,
        0
    );
    b.step(0.08);
    let p1 = b.read_u16(13, 36);
    assert_eq!(b.one(13, READ, &[46, 1]).params, vec![1], "moving");
    b.step(0.05);
    let p2 = b.read_u16(13, 36);
    let speed = f64::from(p1 - p2) * (300.0 / 1024.0) / 0.05;
    assert!((speed - 336.88).abs() < 336.88 * 0.04, "{speed} deg/s");
    // the speed register says the same (units of 0.111 rpm, bit 10 set = CW, towards 0)
    let reg = b.read_u16(13, 38);
    assert!(reg & 0x400 != 0, "{reg:#x}");
    assert!(
        (f64::from(reg & 0x3FF) * 0.666 - 336.88).abs() < 15.0,
        "{reg}"
    );
    b.step(2.0);
    let end = b.read_u16(13, 36);
    assert!(end.abs_diff(goal) <= 2, "{end} vs {goal}");
    assert_eq!(b.one(13, READ, &[46, 1]).params, vec![0], "stopped");
}

#[test]
fn sync_write_moves_several_servos_and_answers_nothing() {
    let mut b = bus(false);
    let ids = [13u8, 14, 1, 2];
    let before: Vec<u16> = ids.iter().map(|id| b.read_u16(*id, 36)).collect();
    let mut params = vec![30, 2];
    for (id, p) in ids.iter().zip(&before) {
        let g = p - 100;
        params.extend_from_slice(&[*id, (g & 0xFF) as u8, (g >> 8) as u8]);
    }
    assert!(b.send(BROADCAST, SYNC_WRITE, &params).is_empty());
    b.step(1.5);
    for (id, p) in ids.iter().zip(&before) {
        let now = b.read_u16(*id, 36);
        assert!(now.abs_diff(p - 100) <= 2, "ID {id}: {p} -> {now}");
    }
}

#[test]
fn a_corrupted_checksum_is_answered_with_the_checksum_bit_and_not_executed() {
    let mut b = bus(false);
    let mut bad = packet(13, WRITE, &[25, 1]);
    let last = bad.len() - 1;
    bad[last] ^= 0x5A;
    let s = b.send_raw(&bad);
    assert_eq!(s.len(), 1, "{s:?}");
    assert_eq!((s[0].id, s[0].error), (13, 0x10));
    assert_eq!(b.one(13, READ, &[25, 1]).params, vec![0], "LED not written");
    // garbage before a good packet is skipped
    let mut noisy = vec![0x00, 0x13, 0xFF, 0x42];
    noisy.extend(packet(13, PING, &[]));
    assert_eq!(b.send_raw(&noisy)[0].id, 13);
    // a partial packet followed by silence is dropped; the next packet is served
    let ping = packet(13, PING, &[]);
    assert!(b.send_raw(&ping[..4]).is_empty());
    b.now_s += 0.2;
    assert_eq!(b.send_raw(&ping).len(), 1);
}

#[test]
fn error_bits_angle_limits_range_and_instruction() {
    let mut b = bus(false);
    // limits 400..600: a goal of 700 is refused with the angle limit bit
    assert_eq!(b.one(13, WRITE, &[6, 0x90, 0x01, 0x58, 0x02]).error, 0);
    let s = b.one(13, WRITE, &[30, 0xBC, 0x02]);
    assert_eq!(s.error & 0x02, 0x02);
    assert_ne!(b.read_u16(13, 30), 700);
    // read-only present position, a goal above 1023, a read past the table: range
    assert_eq!(b.one(13, WRITE, &[36, 0, 0]).error & 0x08, 0x08);
    assert_eq!(b.one(13, WRITE, &[30, 0xFF, 0x07]).error & 0x08, 0x08);
    assert_eq!(b.one(13, READ, &[45, 10]).error & 0x08, 0x08);
    // unknown instruction
    assert_eq!(b.one(13, 0x77, &[]).error & 0x40, 0x40);
}

#[test]
fn status_return_level_decides_what_is_answered() {
    let mut b = bus(false);
    assert_eq!(b.one(15, WRITE, &[16, 1]).error, 0);
    assert!(
        b.send(15, WRITE, &[25, 1]).is_empty(),
        "level 1: writes silent"
    );
    assert_eq!(
        b.one(15, READ, &[25, 1]).params,
        vec![1],
        "but executed, reads answered"
    );
    b.one(15, PING, &[]);
    assert!(b.send(15, WRITE, &[16, 0]).is_empty());
    assert!(
        b.send(15, READ, &[25, 1]).is_empty(),
        "level 0: reads silent"
    );
    assert_eq!(b.one(15, PING, &[]).id, 15, "ping always answered");
}

#[test]
fn reg_write_waits_for_action() {
    let mut b = bus(false);
    assert_eq!(b.one(13, REG_WRITE, &[25, 1]).error, 0);
    assert_eq!(b.one(13, READ, &[44, 1]).params, vec![1], "registered");
    assert_eq!(b.one(13, READ, &[25, 1]).params, vec![0]);
    assert!(b.send(BROADCAST, ACTION, &[]).is_empty());
    assert_eq!(b.one(13, READ, &[25, 1]).params, vec![1]);
    assert_eq!(b.one(13, READ, &[44, 1]).params, vec![0]);
}

#[test]
fn overload_shows_in_the_status_until_torque_is_enabled_again() {
    let mut b = bus(false);
    // LM coxa towards 1023, beyond its stop at 850
    b.one(13, WRITE, &[30, 0xFF, 0x03]);
    b.step(2.0);
    let s = b.one(13, PING, &[]);
    assert_eq!(s.error & 0x20, 0x20, "{s:?}");
    assert_eq!(b.one(13, READ, &[24, 1]).params, vec![0], "torque dropped");
    b.one(13, WRITE, &[30, 0x00, 0x02]);
    assert_eq!(b.one(13, WRITE, &[24, 1]).error, 0);
    b.step(2.0);
    assert!(b.read_u16(13, 36).abs_diff(512) <= 2);
}

#[test]
fn the_arbotix_relay_sync_reads_and_answers_writes_itself() {
    let mut b = bus(true);
    assert_eq!(b.one(253, PING, &[]).id, 253);
    assert_eq!(b.read_u16(253, 0), 300, "the board's model number");
    // SYNC_READ of present position for 1, 2 and the absent 30
    let s = b.one(BROADCAST, 0x84, &[36, 2, 1, 2, 30]);
    assert_eq!(s.id, BROADCAST);
    assert_eq!(s.params.len(), 6);
    assert_eq!(
        u16::from_le_bytes([s.params[0], s.params[1]]),
        b.plant.servo_states().present_ticks[0]
    );
    assert_eq!(&s.params[4..], &[0xFF, 0xFF]);
    // servos are not pinged through the relay; writes are answered by the board
    assert!(b.send(1, PING, &[]).is_empty());
    assert_eq!(b.one(1, WRITE, &[25, 1]).error, 0);
    assert!(
        b.send(BROADCAST, SYNC_WRITE, &[25, 1, 1, 0, 2, 1])
            .is_empty()
    );
    let s = b.one(BROADCAST, 0x84, &[25, 1, 1, 2]);
    assert_eq!(s.params, vec![0, 1]);
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(200))]
    /// Any bytes, in any chunks, relay or not: no panic, and every answer is a well-formed status
    /// packet from one of the robot's IDs (or the relay's).
    #[test]
    fn any_bytes_get_only_well_formed_answers(
        chunks in proptest::collection::vec(proptest::collection::vec(proptest::num::u8::ANY, 0..40), 1..8),
        valid_ping in proptest::bool::ANY,
        arbotix in proptest::bool::ANY,
    ) {
        let mut b = bus(arbotix);
        for c in &chunks {
            let mut bytes = c.clone();
            if valid_ping {
                bytes.extend(packet(13, READ, &[0, 2]));
            }
            b.now_s += 0.001;
            let replies = b.wire.receive(&mut b.plant, &bytes, b.now_s);
            for r in replies {
                let parsed = parse_statuses(&r.bytes);
                proptest::prop_assert_eq!(parsed.len(), 1);
                let id = parsed[0].id;
                proptest::prop_assert!(IDS.contains(&id) || id == 253 || id == BROADCAST, "{}", id);
                proptest::prop_assert!(parsed[0].error < 0x80);
            }
        }
    }
}
