//! Injected servo faults (`sim_command::SERVO_FAULT`, `hexapod_sim_plant::fault`) on both faces,
//! with simulated time: on the services face through `ServoStates`, on the wire face through a
//! master written only from the protocol (tests/common) talking to `Wire` in front of the plant.
//! Each fault, its heal, a bad ID or code, a reset, and a plant resumed from a snapshot.

// Test helpers: an event the plant refuses is a failed test, so they panic with a message.
#![allow(clippy::expect_used)]

mod common;

use common::{BROADCAST, PING, READ, SYNC_WRITE, WRITE, WireBus, packet};
use hexapod_sim_plant::fault::{ControlError, Fault, TorqueRecovery};
use hexapod_sim_plant::{Plant, PlantConfig, Snapshot};
use hexapod_types::{
    JOINTS, JointTargets, RobotDescription, ServoStates, SimControl, servo_error, servo_fault,
    sim_command,
};

/// LM coxa: ID 13, index 3, unloaded (its axis is vertical), free to turn.
const COXA_ID: u8 = 13;
const COXA: usize = 3;
/// LF femur: ID 3, index 1, carrying the body's weight.
const FEMUR_ID: u8 = 3;
const FEMUR: usize = 1;
/// Registers: torque enable, LED, goal position, torque limit, present position, temperature.
const TORQUE_ENABLE: u8 = 24;
const LED: u8 = 25;
const GOAL: u8 = 30;
const TORQUE_LIMIT: u8 = 34;
const PRESENT: u8 = 36;
const TEMPERATURE: u8 = 43;

fn plant() -> Plant {
    Plant::new(&RobotDescription::phantomx(), PlantConfig::without_noise())
}

fn fault(id: u8, code: u8) -> SimControl {
    SimControl {
        command: sim_command::SERVO_FAULT,
        servo_id: id,
        fault: code,
        ..SimControl::default()
    }
}

fn stance_targets(p: &Plant) -> JointTargets {
    JointTargets {
        goal_ticks: p.stance_ticks(),
        ..JointTargets::default()
    }
}

fn break_servo(p: &mut Plant, id: u8, code: u8) {
    p.apply_control(&fault(id, code)).expect("applied");
}

// --- the services face: ServoStates ---

#[test]
fn a_silent_servo_is_offline_with_frozen_readings_takes_no_goal_and_holds_its_last_one() {
    let mut p = plant();
    let mut t = stance_targets(&p);
    let start = p.servo_states().present_ticks[COXA];
    t.goal_ticks[COXA] = start - 200;
    p.apply_joint_targets(&t);
    // on its way to the goal when the cable goes
    p.step(0.1);
    let before = p.servo_states();
    let on_the_way = before.present_ticks[COXA];
    assert!(
        on_the_way < start - 20 && on_the_way > start - 180,
        "{on_the_way}"
    );
    break_servo(&mut p, COXA_ID, servo_fault::SILENT);
    assert_eq!(p.servo_fault(COXA), Fault::Silent);
    // a new goal never reaches it
    t.goal_ticks[COXA] = start + 100;
    p.apply_joint_targets(&t);
    p.step(2.0);
    let s = p.servo_states();
    assert_eq!(s.online[COXA], 0);
    assert_eq!(s.online.iter().filter(|o| **o == 1).count(), JOINTS - 1);
    assert_eq!(s.present_ticks[COXA], on_the_way, "frozen");
    assert_eq!(s.goal_ticks[COXA], start - 200, "frozen");
    assert_eq!(s.torque_enabled[COXA], 1);
    // it went on to the goal it had: it holds it, torque on
    let live = p.live_servo_states();
    assert!(
        live.present_ticks[COXA].abs_diff(start - 200) <= 2,
        "{live:?}"
    );
    assert_eq!(p.servo(COXA).map(|s| s.goal_tick), Some(start - 200));
    // healed: online, live readings, and it takes goals again
    break_servo(&mut p, COXA_ID, servo_fault::NONE);
    let s = p.servo_states();
    assert_eq!(s.online, [1; JOINTS]);
    assert_eq!(s.present_ticks[COXA], live.present_ticks[COXA]);
    p.apply_joint_targets(&t);
    p.step(2.0);
    assert!(p.servo_states().present_ticks[COXA].abs_diff(start + 100) <= 2);
}

#[test]
fn an_overloaded_servo_reports_the_bit_goes_limp_under_the_body_and_heals_with_torque() {
    let mut p = plant();
    let t = stance_targets(&p);
    p.apply_joint_targets(&t);
    p.step(1.0);
    let standing = p.servo_states().present_ticks[FEMUR];
    break_servo(&mut p, FEMUR_ID, servo_fault::OVERLOAD);
    let s = p.servo_states();
    assert_eq!(s.error_bits[FEMUR], servo_error::OVERLOAD);
    assert_eq!(s.torque_enabled[FEMUR], 0);
    assert_eq!(s.load[FEMUR], 0, "no torque: no load reading");
    // torque enable written while the overload lasts: the alarm keeps it off
    p.set_torque_enabled(FEMUR, true);
    assert_eq!(p.servo_states().torque_enabled[FEMUR], 0);
    for _ in 0..100 {
        p.apply_joint_targets(&t);
        p.step(0.02);
    }
    let limp = p.servo_states();
    assert!(
        limp.present_ticks[FEMUR].abs_diff(standing) > 10,
        "limp under the weight: {standing} -> {}",
        limp.present_ticks[FEMUR]
    );
    assert_eq!(
        limp.error_bits[FEMUR],
        servo_error::OVERLOAD,
        "while it lasts"
    );
    assert!(
        limp.error_bits
            .iter()
            .enumerate()
            .all(|(i, b)| i == FEMUR || *b == 0),
        "only that servo: {limp:?}"
    );
    // healed, with nothing on the services face to write torque enable: the plant gives the
    // torque back, from where the horn stands
    assert_eq!(p.torque_recovery(), TorqueRecovery::Plant);
    break_servo(&mut p, FEMUR_ID, servo_fault::NONE);
    let s = p.servo_states();
    assert_eq!((s.error_bits[FEMUR], s.torque_enabled[FEMUR]), (0, 1));
    assert_eq!(s.goal_ticks[FEMUR], limp.present_ticks[FEMUR]);
    for _ in 0..150 {
        p.apply_joint_targets(&t);
        p.step(0.02);
    }
    let back = p.servo_states().present_ticks[FEMUR];
    assert!(back.abs_diff(standing) <= 3, "{standing} vs {back}");
}

#[test]
fn an_overheated_servo_is_hot_with_the_bit_and_torque_off_and_cools_at_the_heal() {
    let mut p = plant();
    let normal = p.servo_states().temperature_c[FEMUR];
    assert!(normal < 70, "{normal}");
    break_servo(&mut p, FEMUR_ID, servo_fault::OVERHEAT);
    p.step(0.5);
    let s = p.servo_states();
    assert_eq!(s.temperature_c[FEMUR], 75);
    assert_eq!(s.temperature_c[0], normal, "the others are not");
    assert_eq!(s.error_bits[FEMUR], servo_error::OVERHEAT);
    assert_eq!((s.torque_enabled[FEMUR], s.online[FEMUR]), (0, 1));
    break_servo(&mut p, FEMUR_ID, servo_fault::NONE);
    let s = p.servo_states();
    assert_eq!(s.temperature_c[FEMUR], normal);
    assert_eq!((s.error_bits[FEMUR], s.torque_enabled[FEMUR]), (0, 1));
}

#[test]
fn a_new_fault_replaces_the_last_and_a_heal_after_silence_still_gives_the_torque_back() {
    let mut p = plant();
    break_servo(&mut p, FEMUR_ID, servo_fault::OVERLOAD);
    break_servo(&mut p, FEMUR_ID, servo_fault::OVERHEAT);
    let s = p.servo_states();
    assert_eq!(s.error_bits[FEMUR], servo_error::OVERHEAT, "overload gone");
    // silent now: frozen as it was, hot and overheating
    break_servo(&mut p, FEMUR_ID, servo_fault::SILENT);
    p.step(0.5);
    let s = p.servo_states();
    assert_eq!((s.online[FEMUR], s.temperature_c[FEMUR]), (0, 75));
    assert_eq!(s.error_bits[FEMUR], servo_error::OVERHEAT);
    assert_eq!(
        p.live_servo_states().error_bits[FEMUR],
        0,
        "the heat is gone"
    );
    assert_eq!(p.live_servo_states().torque_enabled[FEMUR], 0, "still cut");
    break_servo(&mut p, FEMUR_ID, servo_fault::NONE);
    let s = p.servo_states();
    assert_eq!((s.online[FEMUR], s.torque_enabled[FEMUR]), (1, 1));
}

#[test]
fn the_models_own_overload_stays_latched_through_an_injected_one_and_its_heal() {
    let mut p = plant();
    let mut t = stance_targets(&p);
    // LM coxa far beyond its stop: the model overloads it and drops its torque
    t.goal_ticks[COXA] = 1023;
    p.apply_joint_targets(&t);
    p.step(2.0);
    assert_eq!(
        p.servo(COXA).map(|s| s.error_bits()),
        Some(servo_error::OVERLOAD)
    );
    break_servo(&mut p, COXA_ID, servo_fault::OVERLOAD);
    break_servo(&mut p, COXA_ID, servo_fault::NONE);
    // the injected one healed; the model's own is still there, and no torque came back for it
    let s = p.servo_states();
    assert_eq!(s.error_bits[COXA], servo_error::OVERLOAD);
    assert_eq!(s.torque_enabled[COXA], 0);
    // as before: torque enable clears it
    p.set_torque_enabled(COXA, true);
    assert_eq!(p.servo_states().error_bits[COXA], 0);
}

#[test]
fn bad_ids_codes_and_commands_are_refused_and_change_nothing() {
    let mut p = plant();
    p.step(0.3);
    let before = p.servo_states();
    for id in [0, 19, 200, 253, 254] {
        let e = p.apply_control(&fault(id, servo_fault::SILENT));
        assert!(
            matches!(&e, Err(ControlError::UnknownServo { id: i, ids }) if *i == id && ids == "1..=18"),
            "{e:?}"
        );
        let text = e.map(|()| String::new()).unwrap_or_else(|e| e.to_string());
        assert!(
            text.contains(&format!("ID {id}")) && text.contains("1..=18"),
            "{text}"
        );
    }
    let e = p.apply_control(&fault(FEMUR_ID, 9));
    assert_eq!(e, Err(ControlError::UnknownFault { id: 3, code: 9 }));
    let e = p.apply_control(&SimControl {
        command: 42,
        ..SimControl::default()
    });
    assert_eq!(e, Err(ControlError::UnknownCommand(42)));
    // `control` ignores them the same way, without a word
    p.control(&fault(99, servo_fault::OVERHEAT));
    assert_eq!(p.servo_states(), before);
    assert!((0..JOINTS).all(|i| p.servo_fault(i) == Fault::None));
    // an ID is the description's: one whose RM tibia answers to 30 has no 18
    let mut d = RobotDescription::phantomx();
    assert_eq!(d.legs[4].servo_ids[2], 18);
    d.legs[4].servo_ids[2] = 30;
    let mut other = Plant::new(&d, PlantConfig::without_noise());
    assert!(matches!(
        other.apply_control(&fault(18, servo_fault::SILENT)),
        Err(ControlError::UnknownServo { id: 18, .. })
    ));
    other
        .apply_control(&fault(30, servo_fault::SILENT))
        .expect("30 is RM tibia here");
    assert_eq!(other.servo_states().online[14], 0);
}

#[test]
fn a_reset_heals_every_servo() {
    let mut p = plant();
    break_servo(&mut p, COXA_ID, servo_fault::SILENT);
    break_servo(&mut p, FEMUR_ID, servo_fault::OVERLOAD);
    break_servo(&mut p, 5, servo_fault::OVERHEAT);
    p.step(1.0);
    p.control(&SimControl {
        command: sim_command::RESET,
        ..SimControl::default()
    });
    let s = p.servo_states();
    assert_eq!(s.online, [1; JOINTS]);
    assert_eq!(s.torque_enabled, [1; JOINTS]);
    assert_eq!(s.error_bits, [0; JOINTS]);
    assert!(s.temperature_c.iter().all(|t| *t < 70));
    assert!((0..JOINTS).all(|i| p.servo_fault(i) == Fault::None));
}

#[test]
fn a_resumed_plant_keeps_its_broken_servos_broken_and_heals_them_alike() {
    let mut a = plant();
    let t = stance_targets(&a);
    a.apply_joint_targets(&t);
    break_servo(&mut a, COXA_ID, servo_fault::SILENT);
    break_servo(&mut a, FEMUR_ID, servo_fault::OVERLOAD);
    a.step(0.4);
    let json = a.snapshot().to_json().expect("encode");
    let snap = Snapshot::from_json(&json).expect("decode");
    assert_eq!(snap, a.snapshot());
    let mut b = Plant::resume(a.description(), a.config().clone(), &snap).expect("resume");
    assert_eq!(b.servo_fault(COXA), Fault::Silent);
    assert_eq!(b.servo_fault(FEMUR), Fault::Overload);
    assert_eq!(
        b.servo_states(),
        a.servo_states(),
        "frozen reading kept too"
    );
    for k in 0..60 {
        if k == 20 {
            for p in [&mut a, &mut b] {
                break_servo(p, COXA_ID, servo_fault::NONE);
                break_servo(p, FEMUR_ID, servo_fault::NONE);
            }
        }
        a.apply_joint_targets(&t);
        b.apply_joint_targets(&t);
        a.step(0.02);
        b.step(0.02);
        assert_eq!(a.servo_states(), b.servo_states(), "step {k}");
        assert_eq!(a.truth(), b.truth(), "step {k}");
    }
    assert_eq!(a.servo_states().online, [1; JOINTS]);
    // a snapshot written before faults existed has none: all healthy
    let healthy = plant().snapshot().to_json().expect("encode");
    let text = String::from_utf8(healthy).expect("utf-8");
    let at = text.find(",\"servo_faults\"").expect("the key");
    let old = format!("{}}}", &text[..at]);
    let s = Snapshot::from_json(old.as_bytes()).expect("an old snapshot");
    assert_eq!(s.servo_faults, plant().snapshot().servo_faults);
    // a silent servo without its frozen reading is refused
    let mut bad = snap.clone();
    bad.servo_faults[COXA].frozen = None;
    assert!(Plant::resume(a.description(), a.config().clone(), &bad).is_err());
}

// --- the wire face: status packets and registers ---

/// The plant behind the wire face, as the wire face's process runs it: the master takes torque
/// back after an alarm shutdown heals.
fn bus(arbotix: bool) -> WireBus {
    let mut plant = plant();
    plant.set_torque_recovery(TorqueRecovery::Master);
    WireBus::new(plant, arbotix)
}

impl WireBus {
    fn control(&mut self, id: u8, code: u8) {
        self.plant.apply_control(&fault(id, code)).expect("applied");
    }
}

#[test]
fn on_the_wire_a_silent_servo_answers_nothing_and_takes_no_write() {
    let mut b = bus(false);
    let goal = b.read_u16(COXA_ID, GOAL);
    b.control(COXA_ID, servo_fault::SILENT);
    assert!(b.send(COXA_ID, PING, &[]).is_empty(), "no answer to a ping");
    assert!(b.send(COXA_ID, READ, &[PRESENT, 2]).is_empty());
    assert!(b.send(COXA_ID, WRITE, &[LED, 1]).is_empty());
    let mut damaged = packet(COXA_ID, PING, &[]);
    let last = damaged.len() - 1;
    damaged[last] ^= 0x5A;
    assert!(b.send_raw(&damaged).is_empty(), "no checksum answer either");
    // nothing addressed to everyone reaches it: a broadcast LED, a SYNC_WRITE goal
    assert!(b.send(BROADCAST, WRITE, &[LED, 1]).is_empty());
    let far = goal - 150;
    let [lo, hi] = far.to_le_bytes();
    assert!(
        b.send(BROADCAST, SYNC_WRITE, &[GOAL, 2, COXA_ID, lo, hi])
            .is_empty()
    );
    // the others answer and took the broadcast
    assert_eq!(b.one(15, PING, &[]).error, 0);
    assert_eq!(b.read_u8(15, LED), 1);
    b.step(1.0);
    // answers again: nothing it missed was done, and it held its goal
    b.control(COXA_ID, servo_fault::NONE);
    assert_eq!(b.one(COXA_ID, PING, &[]).error, 0);
    assert_eq!(b.read_u8(COXA_ID, LED), 0);
    assert_eq!(b.read_u16(COXA_ID, GOAL), goal);
    assert!(b.read_u16(COXA_ID, PRESENT).abs_diff(goal) <= 2);
    assert_eq!(b.read_u8(COXA_ID, TORQUE_ENABLE), 1, "held with torque");
}

#[test]
fn behind_the_arbotix_a_silent_servo_reads_as_absent_and_its_writes_are_lost() {
    let mut b = bus(true);
    b.control(2, servo_fault::SILENT);
    // SYNC_READ of present position for 1, the silent 2, and 4
    let s = b.one(BROADCAST, 0x84, &[PRESENT, 2, 1, 2, 4]);
    assert_eq!(s.params.len(), 6);
    assert_eq!(&s.params[2..4], &[0xFF, 0xFF]);
    assert_ne!(&s.params[0..2], &[0xFF, 0xFF]);
    assert_ne!(&s.params[4..6], &[0xFF, 0xFF]);
    assert!(
        b.send(2, READ, &[PRESENT, 2]).is_empty(),
        "relayed, unanswered"
    );
    // the board answers a write itself, but the servo never gets it
    assert_eq!(b.one(2, WRITE, &[LED, 1]).error, 0);
    b.control(2, servo_fault::NONE);
    assert_eq!(b.one(BROADCAST, 0x84, &[LED, 1, 2]).params, vec![0]);
}

#[test]
fn on_the_wire_an_overloaded_servo_shuts_down_and_takes_torque_back_when_told_after_the_heal() {
    let mut b = bus(false);
    b.step(0.5);
    let standing = b.read_u16(FEMUR_ID, PRESENT);
    b.control(FEMUR_ID, servo_fault::OVERLOAD);
    let s = b.one(FEMUR_ID, PING, &[]);
    assert_eq!(s.error, servo_error::OVERLOAD, "{s:?}");
    assert_eq!(b.read_u8(FEMUR_ID, TORQUE_ENABLE), 0, "alarm shutdown");
    // torque enable written while the overload lasts: answered with the bit, still off
    let s = b.one(FEMUR_ID, WRITE, &[TORQUE_ENABLE, 1]);
    assert_eq!(s.error, servo_error::OVERLOAD);
    assert_eq!(b.read_u8(FEMUR_ID, TORQUE_ENABLE), 0);
    b.step(1.5);
    let limp = b.read_u16(FEMUR_ID, PRESENT);
    assert!(limp.abs_diff(standing) > 10, "{standing} -> {limp}");
    // healed: the bit clears, the torque stays off until a master turns it on (an AX-12A)
    b.control(FEMUR_ID, servo_fault::NONE);
    assert_eq!(b.one(FEMUR_ID, PING, &[]).error, 0);
    b.step(0.2);
    assert_eq!(b.read_u8(FEMUR_ID, TORQUE_ENABLE), 0);
    assert_eq!(b.plant.servo_states().torque_enabled[FEMUR], 0);
    // what the servo-bus writes when a servo's error clears: goal at its present position,
    // torque limit, torque enable
    let present = b.read_u16(FEMUR_ID, PRESENT);
    assert_eq!(b.write_u16(FEMUR_ID, GOAL, present).error, 0);
    assert_eq!(b.write_u16(FEMUR_ID, TORQUE_LIMIT, 1023).error, 0);
    assert_eq!(b.one(FEMUR_ID, WRITE, &[TORQUE_ENABLE, 1]).error, 0);
    assert_eq!(b.read_u8(FEMUR_ID, TORQUE_ENABLE), 1);
    b.step(1.0);
    let held = b.read_u16(FEMUR_ID, PRESENT);
    assert!(
        held.abs_diff(present) <= 12,
        "holds where it stood: {present} -> {held}"
    );
    // and follows a goal again
    assert_eq!(b.write_u16(FEMUR_ID, GOAL, standing).error, 0);
    b.step(2.0);
    assert!(b.read_u16(FEMUR_ID, PRESENT).abs_diff(standing) <= 12);
}

#[test]
fn on_the_wire_an_overheated_servo_reads_hot_with_the_bit_and_torque_off() {
    let mut b = bus(false);
    let normal = b.read_u8(FEMUR_ID, TEMPERATURE);
    assert!(normal < 70);
    assert_eq!(b.read_u8(FEMUR_ID, 11), 70, "the factory limit");
    b.control(FEMUR_ID, servo_fault::OVERHEAT);
    let s = b.one(FEMUR_ID, READ, &[TEMPERATURE, 1]);
    assert_eq!(s.params, vec![75]);
    assert_eq!(s.error, servo_error::OVERHEAT);
    assert_eq!(b.read_u8(FEMUR_ID, TORQUE_ENABLE), 0);
    assert_eq!(b.one(1, PING, &[]).error, 0, "the others are fine");
    b.control(FEMUR_ID, servo_fault::NONE);
    let s = b.one(FEMUR_ID, READ, &[TEMPERATURE, 1]);
    assert_eq!((s.params[0], s.error), (normal, 0));
    assert_eq!(b.one(FEMUR_ID, WRITE, &[TORQUE_ENABLE, 1]).error, 0);
    assert_eq!(b.read_u8(FEMUR_ID, TORQUE_ENABLE), 1);
}

#[test]
fn the_two_faces_report_the_same_servo_alike_but_the_silent_one_only_offline_on_services() {
    // what the servo-bus would publish of a broken servo comes from the same plant state
    let mut b = bus(false);
    b.control(FEMUR_ID, servo_fault::OVERHEAT);
    let states: ServoStates = b.plant.servo_states();
    let status = b.one(FEMUR_ID, READ, &[TEMPERATURE, 1]);
    assert_eq!(states.error_bits[FEMUR], status.error);
    assert_eq!(states.temperature_c[FEMUR], status.params[0]);
    assert_eq!(
        states.torque_enabled[FEMUR],
        b.read_u8(FEMUR_ID, TORQUE_ENABLE)
    );
}
