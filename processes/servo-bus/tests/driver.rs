//! The driver's behaviour against an in-memory fake bus of 18 AX-12A servos: start-up checks,
//! the ramp from the present pose, one SYNC_WRITE per targets, round-robin reads, offline servos,
//! error bits and torque recovery, low voltage, the watchdog hold, the sit-down, and the ArbotiX
//! transport's rules (no PING, reads through 0x84).

// Helpers outside #[test] fns panic on purpose: a failed start is a failed test.
#![allow(clippy::expect_used)]

mod common;

use common::{FakeBus, FakePort};
use hexapod_dynamixel::{inst, reg};
use hexapod_servo_bus::{Bus, Driver, DriverConfig, Event, Phase, StartError, Transport};
use hexapod_types::{JointTargets, RobotDescription, servo_error};

const DT: f64 = 0.02;

fn robot() -> RobotDescription {
    RobotDescription::phantomx()
}

fn start_with(
    bus: FakeBus,
    transport: Transport,
) -> (
    Driver<Bus<FakePort>>,
    std::sync::Arc<std::sync::Mutex<FakeBus>>,
) {
    let (port, shared) = FakePort::new(bus);
    let bus = Bus::new(port, transport, transport.default_baud());
    let d = Driver::start(bus, &robot(), DriverConfig::default()).expect("start");
    (d, shared)
}

fn targets(ticks: u16) -> JointTargets {
    JointTargets {
        goal_ticks: [ticks; 18],
        ..JointTargets::default()
    }
}

/// Runs `n` cycles from `t0`, returning the time after and every event.
fn run(d: &mut Driver<Bus<FakePort>>, t0: f64, n: usize) -> (f64, Vec<Event>) {
    let mut events = Vec::new();
    let mut t = t0;
    for _ in 0..n {
        t += DT;
        events.extend(d.cycle(t).1);
    }
    (t, events)
}

#[test]
fn start_configures_the_servos_and_enables_torque_where_they_are() {
    let mut fake = FakeBus::phantomx(400);
    fake.servo(7).write_position(650);
    let (d, bus) = start_with(fake, Transport::Direct);
    let bus = bus.lock().unwrap();
    for (id, s) in &bus.servos {
        assert_eq!(s.u8(reg::TORQUE_ENABLE), 1, "ID {id} torque");
        assert_eq!(
            s.u8(reg::RETURN_DELAY),
            5,
            "ID {id} return delay: one byte at 1 Mbps"
        );
        assert_eq!(s.u8(reg::STATUS_RETURN_LEVEL), 1, "ID {id} status level");
        // Torque came on at the servo's own position: nothing moved.
        assert_eq!(s.u16(reg::GOAL_POSITION), if *id == 7 { 650 } else { 400 });
    }
    let ids = robot().servo_ids();
    let j7 = ids.iter().position(|i| *i == 7).unwrap();
    assert_eq!(d.rest_pose()[j7], 650);
    assert_eq!(d.phase(), Phase::Waiting);
}

#[test]
fn start_names_a_missing_servo_by_its_joint() {
    let mut fake = FakeBus::phantomx(512);
    fake.servos.remove(&15);
    let (port, shared) = FakePort::new(fake);
    let err = Driver::start(
        Bus::new(port, Transport::Direct, 1_000_000),
        &robot(),
        DriverConfig::default(),
    )
    .unwrap_err();
    let text = err.to_string();
    assert!(
        matches!(err, StartError::Missing(ref m) if m.len() == 1),
        "{text}"
    );
    assert!(text.contains("LM femur (ID 15)"), "{text}");
    // Nobody got torque.
    assert!(
        shared
            .lock()
            .unwrap()
            .servos
            .values()
            .all(|s| s.u8(reg::TORQUE_ENABLE) == 0)
    );
}

#[test]
fn start_refuses_torque_below_the_minimum_voltage() {
    let mut fake = FakeBus::phantomx(512);
    fake.servo(6).table[reg::PRESENT_VOLTAGE as usize] = 95;
    let (port, shared) = FakePort::new(fake);
    let err = Driver::start(
        Bus::new(port, Transport::Direct, 1_000_000),
        &robot(),
        DriverConfig::default(),
    )
    .unwrap_err();
    assert!(matches!(err, StartError::LowVoltage { .. }), "{err}");
    assert!(err.to_string().contains("RF tibia"), "{err}");
    assert!(err.to_string().contains("9.5 V"), "{err}");
    assert!(
        shared
            .lock()
            .unwrap()
            .servos
            .values()
            .all(|s| s.u8(reg::TORQUE_ENABLE) == 0)
    );
}

#[test]
fn start_refuses_a_servo_of_another_model() {
    let mut fake = FakeBus::phantomx(512);
    fake.servo(3).table[0] = 18; // an AX-18A
    let (port, _) = FakePort::new(fake);
    let err = Driver::start(
        Bus::new(port, Transport::Direct, 1_000_000),
        &robot(),
        DriverConfig::default(),
    )
    .unwrap_err();
    assert!(
        matches!(
            err,
            StartError::WrongModel {
                id: 3,
                model: 18,
                ..
            }
        ),
        "{err}"
    );
}

#[test]
fn first_targets_are_reached_by_a_ramp_not_a_jump() {
    let (mut d, bus) = start_with(FakeBus::phantomx(300), Transport::Direct);
    let cfg = DriverConfig::default();
    let max_step = cfg.catch_up_ticks_s * DT + 1.0;
    d.set_targets(&targets(700));
    let mut last = 300.0;
    let mut t = 0.0;
    let mut reached = false;
    for _ in 0..200 {
        t += DT;
        d.cycle(t);
        let g = f64::from(bus.lock().unwrap().servo(1).u16(reg::GOAL_POSITION));
        assert!((g - last).abs() <= max_step, "jump from {last} to {g}");
        last = g;
        if g == 700.0 {
            reached = true;
            break;
        }
    }
    assert!(reached, "the ramp never reached the target: {last}");
    // Caught up: now the targets are followed directly, a step the servo can make in a period
    // (22 ticks at 50 Hz) at once; a bigger one (up to `max_step_ticks`, not caught up to) is cut
    // to the servo's speed limit, period by period.
    d.set_targets(&targets(722));
    d.cycle(t + DT);
    assert_eq!(bus.lock().unwrap().servo(1).u16(reg::GOAL_POSITION), 722);
    d.set_targets(&targets(782));
    for (k, want) in [744u16, 766, 782].into_iter().enumerate() {
        d.cycle(t + DT * (2.0 + k as f64));
        assert_eq!(bus.lock().unwrap().servo(1).u16(reg::GOAL_POSITION), want);
    }
}

#[test]
fn each_cycle_sends_one_goal_sync_write_with_speeds_only_when_given() {
    let (mut d, bus) = start_with(FakeBus::phantomx(512), Transport::Direct);
    d.set_targets(&targets(512));
    let (t, _) = run(&mut d, 0.0, 3);
    bus.lock().unwrap().log.sync_writes.clear();
    d.cycle(t + DT);
    assert_eq!(
        bus.lock().unwrap().log.sync_writes,
        [(reg::GOAL_POSITION, 2)]
    );
    let mut with_speed = targets(512);
    with_speed.moving_speed = [200; 18];
    d.set_targets(&with_speed);
    bus.lock().unwrap().log.sync_writes.clear();
    d.cycle(t + 2.0 * DT);
    assert_eq!(
        bus.lock().unwrap().log.sync_writes,
        [(reg::GOAL_POSITION, 4)]
    );
    assert_eq!(bus.lock().unwrap().servo(9).u16(reg::MOVING_SPEED), 200);
}

#[test]
fn states_follow_the_servos() {
    let mut fake = FakeBus::phantomx(512);
    fake.servo(2).table[reg::PRESENT_LOAD as usize..][..2]
        .copy_from_slice(&(0x400u16 | 120).to_le_bytes());
    fake.servo(2).table[reg::PRESENT_TEMPERATURE as usize] = 44;
    let (mut d, bus) = start_with(fake, Transport::Direct);
    d.set_targets(&targets(600));
    let (_, _) = run(&mut d, 0.0, 100);
    let (s, _) = d.cycle(100.0 * DT + DT);
    let j = robot().servo_ids().iter().position(|i| *i == 2).unwrap();
    assert_eq!(s.present_ticks, [600; 18]);
    assert_eq!(s.load[j], -120);
    assert_eq!(s.temperature_c[j], 44);
    assert_eq!(s.voltage_dv, [120; 18]);
    assert_eq!(s.online, [1; 18]);
    assert_eq!(s.torque_enabled, [1; 18]);
    drop(bus);
}

#[test]
fn a_silent_servo_goes_offline_is_retried_sparingly_and_comes_back() {
    let (mut d, bus) = start_with(FakeBus::phantomx(512), Transport::Direct);
    d.set_targets(&targets(512));
    bus.lock().unwrap().servo(5).silent = true;
    let (t, events) = run(&mut d, 0.0, 10);
    let j = robot().servo_ids().iter().position(|i| *i == 5).unwrap();
    assert!(events.contains(&Event::Offline(j)), "{events:?}");
    assert!(d.describe(&Event::Offline(j)).contains("LF tibia (ID 5)"));
    // Over the next 100 cycles it is tried once per retry period, the others every cycle.
    bus.lock().unwrap().log.reads_by_id.clear();
    let (t, events) = run(&mut d, t, 100);
    assert!(!events.iter().any(|e| matches!(e, Event::Online(_))));
    let reads = bus.lock().unwrap().log.reads_by_id.clone();
    let retries = reads.get(&5).copied().unwrap_or(0);
    assert!(
        (5..=15).contains(&retries),
        "retries of the silent servo: {retries}"
    );
    assert!(
        reads
            .iter()
            .filter(|(id, _)| **id != 5)
            .all(|(_, n)| *n >= 100),
        "{reads:?}"
    );
    let (s, _) = d.cycle(t + DT);
    assert_eq!(s.online[j], 0);
    assert_eq!(s.online.iter().map(|x| u32::from(*x)).sum::<u32>(), 17);
    // It answers again: back online, with torque restored from where it is.
    {
        let mut b = bus.lock().unwrap();
        let s5 = b.servo(5);
        s5.silent = false;
        s5.table[reg::TORQUE_ENABLE as usize] = 0;
        s5.write_position(480);
    }
    let (_, events) = run(&mut d, t + DT, 20);
    assert!(events.contains(&Event::Online(j)), "{events:?}");
    let b = bus.lock().unwrap();
    assert_eq!(b.servos[&5].u8(reg::TORQUE_ENABLE), 1);
}

/// Moves every target by `step` ticks a cycle with servo `id` silent (it takes no write) until
/// it is offline, and checks the states report it at the goal its register holds from then on;
/// returns the time after.
fn silence_until_offline(
    d: &mut Driver<Bus<FakePort>>,
    bus: &std::sync::Mutex<FakeBus>,
    id: u8,
    from: (f64, u16),
    step: i32,
) -> f64 {
    let j = robot()
        .servo_ids()
        .iter()
        .position(|i| *i == id)
        .expect("a servo of the robot");
    let (mut t, start) = from;
    let holds = {
        let mut b = bus.lock().expect("the fake bus");
        b.servo(id).silent = true;
        b.servos[&id].u16(reg::GOAL_POSITION)
    };
    let mut offline = false;
    for k in 1..=60 {
        let tick = u16::try_from(i32::from(start) + step * k).expect("a tick");
        d.set_targets(&targets(tick));
        t += DT;
        let (s, events) = d.cycle(t);
        offline |= events.contains(&Event::Offline(j));
        if offline {
            assert_eq!(s.online[j], 0);
            assert_eq!(
                s.goal_ticks[j],
                holds,
                "ID {id}: offline, reporting goal {} while it holds {holds} (the others at {})",
                s.goal_ticks[j],
                s.goal_ticks[(j + 1) % 18]
            );
        }
    }
    assert!(offline, "ID {id} never went offline");
    t
}

/// A servo that stops answering holds the last goal that reached it. The goals written while
/// its misses add up (before it is called offline) do not: the states report the goal it
/// holds (the one written before its last answer), for every servo, targets moving either way,
/// on both transports (through the ArbotiX a servo is read only every few cycles); and directly,
/// for a servo that came back and drops out again right after its first answer.
#[test]
fn an_offline_servo_reports_the_goal_written_before_its_last_answer() {
    for transport in [Transport::Direct, Transport::Arbotix] {
        for id in robot().servo_ids() {
            for step in [4i32, -4] {
                let mut fake = FakeBus::phantomx(512);
                fake.relay = transport == Transport::Arbotix;
                let (mut d, bus) = start_with(fake, transport);
                d.set_targets(&targets(512));
                let (t, _) = run(&mut d, 0.0, 20);
                let j = robot().servo_ids().iter().position(|i| *i == id).unwrap();
                let mut t = silence_until_offline(&mut d, &bus, id, (t, 512), step);
                if transport == Transport::Arbotix {
                    continue;
                }
                // it answers again, and goes silent right after
                bus.lock().unwrap().servo(id).silent = false;
                let mut online = false;
                for _ in 0..100 {
                    t += DT;
                    if d.cycle(t).1.contains(&Event::Online(j)) {
                        online = true;
                        break;
                    }
                }
                assert!(online, "ID {id} never came back");
                let last = u16::try_from(512 + step * 60).unwrap();
                silence_until_offline(&mut d, &bus, id, (t, last), step);
            }
        }
    }
}

#[test]
fn error_bits_are_reported_and_torque_comes_back_when_they_clear() {
    let (mut d, bus) = start_with(FakeBus::phantomx(512), Transport::Direct);
    d.set_targets(&targets(512));
    let (t, _) = run(&mut d, 0.0, 3);
    bus.lock()
        .unwrap()
        .servo(4)
        .set_error(servo_error::OVERLOAD);
    let (t, events) = run(&mut d, t, 3);
    let j = robot().servo_ids().iter().position(|i| *i == 4).unwrap();
    assert!(
        events.contains(&Event::ErrorBits(j, servo_error::OVERLOAD)),
        "{events:?}"
    );
    assert!(
        d.describe(&Event::ErrorBits(j, servo_error::OVERLOAD))
            .contains("RF femur (ID 4) reports overload")
    );
    let (s, _) = d.cycle(t + DT);
    assert_eq!(s.error_bits[j], servo_error::OVERLOAD);
    assert_eq!(s.torque_enabled[j], 0);
    assert_eq!(bus.lock().unwrap().servos[&4].u16(reg::TORQUE_LIMIT), 0);
    bus.lock().unwrap().servo(4).set_error(0);
    let (t, events) = run(&mut d, t + DT, 3);
    assert!(events.contains(&Event::ErrorCleared(j)), "{events:?}");
    assert_eq!(bus.lock().unwrap().servos[&4].u16(reg::TORQUE_LIMIT), 1023);
    assert_eq!(bus.lock().unwrap().servos[&4].u8(reg::TORQUE_ENABLE), 1);
    let (s, _) = d.cycle(t + DT);
    assert_eq!((s.error_bits[j], s.torque_enabled[j]), (0, 1));
}

#[test]
fn low_voltage_sits_down_relaxes_and_recovers() {
    let (mut d, bus) = start_with(FakeBus::phantomx(300), Transport::Direct);
    d.set_targets(&targets(600));
    let (t, _) = run(&mut d, 0.0, 100);
    assert_eq!(bus.lock().unwrap().servo(1).u16(reg::GOAL_POSITION), 600);
    for s in bus.lock().unwrap().servos.values_mut() {
        s.table[reg::PRESENT_VOLTAGE as usize] = 96;
    }
    let (t, events) = run(&mut d, t, 12);
    assert!(
        events
            .iter()
            .any(|e| matches!(e, Event::LowVoltage(v) if (*v - 9.6).abs() < 1e-9)),
        "{events:?}"
    );
    assert!(matches!(d.phase(), Phase::Sitting(_)));
    // Targets are ignored now; the robot goes back to the rest pose slowly, then relaxes.
    d.set_targets(&targets(900));
    let (t, events) = run(&mut d, t, 150);
    assert!(events.contains(&Event::Relaxed), "{events:?}");
    assert!(d.is_relaxed());
    {
        let b = bus.lock().unwrap();
        assert!(b.servos.values().all(|s| s.u8(reg::TORQUE_ENABLE) == 0));
        assert!(b.servos.values().all(|s| s.u16(reg::GOAL_POSITION) == 300));
    }
    for s in bus.lock().unwrap().servos.values_mut() {
        s.table[reg::PRESENT_VOLTAGE as usize] = 115;
    }
    let (_, events) = run(&mut d, t, 2);
    assert!(
        events
            .iter()
            .any(|e| matches!(e, Event::VoltageRecovered(_))),
        "{events:?}"
    );
    assert_eq!(d.phase(), Phase::Waiting);
    assert!(
        bus.lock()
            .unwrap()
            .servos
            .values()
            .all(|s| s.u8(reg::TORQUE_ENABLE) == 1)
    );
}

#[test]
fn watchdog_holds_the_last_pose_and_resumes_with_a_ramp() {
    let (mut d, bus) = start_with(FakeBus::phantomx(500), Transport::Direct);
    d.set_targets(&targets(500));
    let (t, _) = run(&mut d, 0.0, 5);
    d.set_targets(&targets(510));
    let (t, _) = run(&mut d, t, 1);
    assert_eq!(d.watchdog_expired(), Some(Event::Hold));
    assert_eq!(d.phase(), Phase::Holding);
    let (t, _) = run(&mut d, t, 20);
    assert_eq!(bus.lock().unwrap().servo(1).u16(reg::GOAL_POSITION), 510);
    // A far target after the hold is approached at the catch-up speed.
    assert_eq!(d.set_targets(&targets(900)), Some(Event::Resume));
    d.cycle(t + DT);
    let g = bus.lock().unwrap().servo(1).u16(reg::GOAL_POSITION);
    assert!(g > 510 && g < 520, "{g}");
}

#[test]
fn shutdown_sits_down_then_disables_torque() {
    let (mut d, bus) = start_with(FakeBus::phantomx(350), Transport::Direct);
    d.set_targets(&targets(650));
    let (t, _) = run(&mut d, 0.0, 100);
    d.sit_down();
    let (_, events) = run(&mut d, t, 200);
    assert!(events.contains(&Event::Relaxed), "{events:?}");
    let b = bus.lock().unwrap();
    assert!(b.servos.values().all(|s| s.u16(reg::GOAL_POSITION) == 350));
    assert!(b.servos.values().all(|s| s.u8(reg::TORQUE_ENABLE) == 0));
}

#[test]
fn through_the_arbotix_nothing_is_pinged_and_reads_use_sync_read() {
    let mut fake = FakeBus::phantomx(420);
    fake.relay = true;
    let (mut d, bus) = start_with(fake, Transport::Arbotix);
    d.set_targets(&targets(430));
    let (_, _) = run(&mut d, 0.0, 30);
    let (s, _) = d.cycle(31.0 * DT);
    assert_eq!(s.present_ticks, [430; 18]);
    assert_eq!(s.online, [1; 18]);
    let b = bus.lock().unwrap();
    assert_eq!(b.log.pings_to_relay, 0);
    assert!(!b.log.instructions.iter().any(|(_, c)| *c == inst::PING));
    assert!(
        b.log
            .instructions
            .iter()
            .any(|(id, c)| *id == 0xFE && *c == inst::ARBOTIX_SYNC_READ)
    );
    // The relay's budget does not fit 18 servos a cycle at 50 Hz: reads are spread, but all get read.
    assert!(
        b.log.reads_by_id.values().all(|n| *n >= 10),
        "{:?}",
        b.log.reads_by_id
    );
}

#[test]
fn through_the_arbotix_a_silent_servo_is_named_and_marked_offline() {
    let mut fake = FakeBus::phantomx(512);
    fake.relay = true;
    let (mut d, bus) = start_with(fake, Transport::Arbotix);
    d.set_targets(&targets(512));
    bus.lock().unwrap().servo(18).silent = true;
    let (_, events) = run(&mut d, 0.0, 30);
    let j = robot().servo_ids().iter().position(|i| *i == 18).unwrap();
    assert!(events.contains(&Event::Offline(j)), "{events:?}");
    assert!(d.describe(&Event::Offline(j)).contains("RM tibia (ID 18)"));
}

#[test]
fn garbage_before_every_answer_is_counted_not_fatal() {
    let mut fake = FakeBus::phantomx(512);
    fake.garbage = vec![0x00, 0xFF, 0x13, 0xFF];
    let (mut d, _bus) = start_with(fake, Transport::Direct);
    d.set_targets(&targets(512));
    let (_, events) = run(&mut d, 0.0, 10);
    assert!(
        !events.iter().any(|e| matches!(e, Event::Offline(_))),
        "{events:?}"
    );
    assert!(d.counters().bytes_skipped > 0);
}

#[test]
fn through_the_arbotix_error_bits_come_from_a_relayed_read() {
    let mut fake = FakeBus::phantomx(512);
    fake.relay = true;
    let (mut d, bus) = start_with(fake, Transport::Arbotix);
    d.set_targets(&targets(512));
    bus.lock()
        .unwrap()
        .servo(12)
        .set_error(servo_error::OVERLOAD);
    // One servo's error byte per cycle: within 18 cycles every servo has been asked.
    let (t, events) = run(&mut d, 0.0, 19);
    let j = robot().servo_ids().iter().position(|i| *i == 12).unwrap();
    assert!(
        events.contains(&Event::ErrorBits(j, servo_error::OVERLOAD)),
        "{events:?}"
    );
    let (s, _) = d.cycle(t + DT);
    assert_eq!(s.error_bits[j], servo_error::OVERLOAD);
    assert_eq!(s.error_bits.iter().filter(|b| **b != 0).count(), 1);
}

#[test]
fn targets_outside_the_tick_limits_are_clamped() {
    let (mut d, bus) = start_with(FakeBus::phantomx(512), Transport::Direct);
    d.set_targets(&targets(1000));
    let (_, _) = run(&mut d, 0.0, 200);
    let r = robot();
    let b = bus.lock().unwrap();
    for (j, id) in r.servo_ids().iter().enumerate() {
        let [_, hi] = r.tick_limits(j / 3, j % 3);
        assert_eq!(
            b.servos[id].u16(reg::GOAL_POSITION),
            hi,
            "{}",
            r.joint_label(j)
        );
    }
}

#[test]
fn a_servo_left_at_status_return_level_0_is_still_found() {
    let mut fake = FakeBus::phantomx(512);
    fake.servo(8).table[reg::STATUS_RETURN_LEVEL as usize] = 0;
    let (d, _bus) = start_with(fake, Transport::Direct);
    assert_eq!(d.phase(), Phase::Waiting);
}

#[test]
fn targets_faster_than_the_configured_rate_shrink_the_read_budget() {
    let (mut d, bus) = start_with(FakeBus::phantomx(512), Transport::Direct);
    let mut t = 0.0;
    let reads = |bus: &std::sync::Arc<std::sync::Mutex<FakeBus>>| -> u32 {
        bus.lock().unwrap().log.reads_by_id.values().sum()
    };
    d.set_targets(&targets(512));
    for _ in 0..3 {
        t += DT;
        d.cycle(t);
    }
    let before = reads(&bus);
    t += DT;
    d.cycle(t);
    assert_eq!(reads(&bus) - before, 18, "at 50 Hz all 18 fit");
    // 500 Hz targets: 2 ms periods leave no room for 18 reads.
    for _ in 0..100 {
        t += 0.002;
        d.set_targets(&targets(512));
        d.cycle(t);
    }
    let before = reads(&bus);
    d.cycle(t + 0.002);
    assert!(reads(&bus) - before <= 2, "{}", reads(&bus) - before);
}

#[test]
fn a_glitch_in_the_targets_is_ramped_not_jumped() {
    let (mut d, bus) = start_with(FakeBus::phantomx(500), Transport::Direct);
    d.set_targets(&targets(500));
    let (t, _) = run(&mut d, 0.0, 3);
    // Following directly now; a 300-tick step is no motion a servo can make in 20 ms.
    d.set_targets(&targets(800));
    d.cycle(t + DT);
    let g = bus.lock().unwrap().servo(1).u16(reg::GOAL_POSITION);
    assert!((500..=507).contains(&g), "{g}");
    let (_, _) = run(&mut d, t + DT, 100);
    assert_eq!(bus.lock().unwrap().servo(1).u16(reg::GOAL_POSITION), 800);
}
