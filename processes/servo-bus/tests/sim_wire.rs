//! End to end against the sim-plant's wire face: `hexapod-sim-plant wire` serves 18 emulated
//! AX-12A (or the ArbotiX relay in front of them) on a pseudo-terminal, `hexapod-servo-bus run`
//! drives them from JointTargets, and the positions it reports follow the targets; a servo-bus
//! SIGKILLed while the servos hold torque and restarted goes on from the goals they hold.
//!
//! The sim-plant binary is another crate's: it is taken from the workspace's target directory
//! (`hexapod_test_support::bin`, which says how to build it when it is missing; a dev-dependency
//! cannot build another package's binary, and a test never runs a nested `cargo build`). Both
//! children share a private domain, whose iceoryx2 files go with the test, and have a hard time
//! limit (hexapod-test-support).

// Helpers outside #[test] fns panic on purpose: a failed set-up is a failed test.
#![allow(clippy::expect_used, clippy::unwrap_used)]

use std::path::Path;
use std::time::{Duration, Instant};

use hexapod_test_support::{Proc, TestDomain, bin};
use hexapod_types::ipc::Ipc;
use hexapod_types::{JOINTS, JointTargets, ServoStates, services};

/// A hard limit for each child: past it, it is killed and the test fails with its output.
const LIMIT: Duration = Duration::from_secs(120);

/// Starts the wire face and the servo bus, moves every coxa by 30 ticks from where the plant
/// stands, and checks that the reported positions follow.
fn drive_through_the_wire(tag: &str, arbotix: bool) {
    let domain = TestDomain::new(tag);
    let dir = std::env::temp_dir().join(format!("hx_servo_bus_{domain}"));
    std::fs::create_dir_all(&dir).unwrap();
    let pty = dir.join("pty");
    let mut sim_args = vec!["wire", "--pty", pty.to_str().unwrap()];
    if arbotix {
        sim_args.push("--arbotix");
    }
    let mut sim = Proc::spawn(
        domain.command(bin("hexapod-sim-plant")).args(&sim_args),
        LIMIT,
    );
    // The wire face prints the pty path once it serves (panics after 30 s).
    sim.wait_for_line(pty.to_str().unwrap(), Duration::from_secs(30));
    let stdout = sim.stdout();
    let first = stdout.lines().next().unwrap_or_default();
    assert_eq!(Path::new(first), pty);

    let transport = if arbotix { "arbotix" } else { "direct" };
    let mut bus = Proc::spawn(
        domain
            .command(env!("CARGO_BIN_EXE_hexapod-servo-bus"))
            .args([
                "run",
                "--port",
                pty.to_str().unwrap(),
                "--transport",
                transport,
            ]),
        LIMIT,
    );

    let ipc = Ipc::open("sbwiretest", &domain).unwrap();
    let mut joints = ipc.publisher::<JointTargets>(services::IK_JOINTS).unwrap();
    let states = ipc
        .subscriber::<ServoStates>(services::SERVO_STATE)
        .unwrap();

    let limit = Instant::now() + Duration::from_secs(30);
    let mut base = None;
    while base.is_none() && Instant::now() < limit {
        std::thread::sleep(Duration::from_millis(20));
        if let Some(s) = states.latest().unwrap()
            && s.online == [1; JOINTS]
            && s.present_ticks.iter().all(|t| *t > 0)
        {
            base = Some(s.present_ticks);
        }
        for c in [&sim, &bus] {
            if let Some(st) = c.try_status() {
                panic!("a process exited early: {st}\n{}", c.output());
            }
        }
    }
    let base = base.expect("no ServoStates with all 18 online within 30 s");
    let mut goal = base;
    for j in (0..JOINTS).step_by(3) {
        goal[j] = base[j] + 30;
    }
    let targets = JointTargets {
        goal_ticks: goal,
        ..JointTargets::default()
    };
    let mut last = None;
    let mut followed = false;
    while Instant::now() < limit {
        joints.publish(targets, 0).unwrap();
        std::thread::sleep(Duration::from_millis(20));
        if let Some(s) = states.latest().unwrap() {
            last = Some(s.present_ticks);
            // Coxae carry little load: within a few ticks. The others hold the body: their
            // compliance under load may leave a larger error.
            followed = (0..JOINTS).all(|j| {
                let err = (i32::from(s.present_ticks[j]) - i32::from(goal[j])).abs();
                err <= if j % 3 == 0 { 6 } else { 15 }
            });
            if followed {
                break;
            }
        }
    }
    assert!(
        followed,
        "positions did not follow: goal {goal:?}, last reported {last:?}"
    );
    stop_bus_then_sim(&mut bus, &mut sim, &dir);
}

#[test]
fn servo_bus_drives_the_sim_plant_wire_face_directly() {
    drive_through_the_wire("sbwire", false);
}

#[test]
fn servo_bus_drives_the_sim_plant_wire_face_through_the_arbotix() {
    drive_through_the_wire("sbwirea", true);
}

/// The latest ServoStates stamped after `after_ns` with all 18 servos online, within `limit`.
fn states_after(
    states: &hexapod_types::ipc::Subscriber<ServoStates>,
    after_ns: u64,
    limit: Duration,
    procs: &[&Proc],
) -> ServoStates {
    let end = Instant::now() + limit;
    while Instant::now() < end {
        std::thread::sleep(Duration::from_millis(20));
        if let Some(s) = states.latest().unwrap()
            && s.header.stamp_ns > after_ns
            && s.online == [1; JOINTS]
        {
            return s;
        }
        for c in procs {
            if let Some(st) = c.try_status() {
                panic!("a process exited early: {st}\n{}", c.output());
            }
        }
    }
    panic!("no ServoStates with all 18 online within {limit:?}");
}

/// Each joint's mean present position over `window` of distinct ServoStates (all 18 online),
/// calling `each` between reads. A loaded servo of the plant dithers by a tick or two about its
/// sag, as a real AX-12A does, so one reading against another can differ by 4 ticks with
/// nothing having moved; the mean over half a second is steady to a fraction of a tick.
fn mean_present(
    states: &hexapod_types::ipc::Subscriber<ServoStates>,
    window: Duration,
    procs: &[&Proc],
    mut each: impl FnMut(),
) -> [f64; JOINTS] {
    let end = Instant::now() + window;
    let mut sum = [0.0; JOINTS];
    let mut n = 0u32;
    let mut last_stamp = 0;
    while Instant::now() < end || n == 0 {
        each();
        let s = states_after(states, last_stamp, Duration::from_secs(5), procs);
        last_stamp = s.header.stamp_ns;
        for (acc, t) in sum.iter_mut().zip(s.present_ticks) {
            *acc += f64::from(t);
        }
        n += 1;
    }
    sum.map(|v| v / f64::from(n))
}

/// Starts the wire face and a servo bus, moves every joint a little so the goals are the bus's
/// own, SIGKILLs the bus (the servos keep torque and goals), starts another on the same pty and
/// checks that it reports exactly the goals the first one wrote, says it took them up, and that
/// the loaded servos do not give way by their sag.
fn restart_through_the_wire(tag: &str, arbotix: bool) {
    let domain = TestDomain::new(tag);
    let dir = std::env::temp_dir().join(format!("hx_servo_bus_{domain}"));
    std::fs::create_dir_all(&dir).unwrap();
    let pty = dir.join("pty");
    let mut sim_args = vec!["wire", "--pty", pty.to_str().unwrap()];
    if arbotix {
        sim_args.push("--arbotix");
    }
    let mut sim = Proc::spawn(
        domain.command(bin("hexapod-sim-plant")).args(&sim_args),
        LIMIT,
    );
    sim.wait_for_line(pty.to_str().unwrap(), Duration::from_secs(30));
    let transport = if arbotix { "arbotix" } else { "direct" };
    let bus_cmd = || {
        let mut c = domain.command(env!("CARGO_BIN_EXE_hexapod-servo-bus"));
        c.args([
            "run",
            "--port",
            pty.to_str().unwrap(),
            "--transport",
            transport,
        ]);
        c
    };
    let first = Proc::spawn(&mut bus_cmd(), LIMIT);

    let ipc = Ipc::open("sbrestarttest", &domain).unwrap();
    let mut joints = ipc.publisher::<JointTargets>(services::IK_JOINTS).unwrap();
    let states = ipc
        .subscriber::<ServoStates>(services::SERVO_STATE)
        .unwrap();
    let s0 = states_after(&states, 0, Duration::from_secs(30), &[&sim, &first]);
    assert!(s0.goal_ticks.iter().all(|g| *g > 0), "{:?}", s0.goal_ticks);

    // Every joint 12 ticks off its goal: the goals are then the first bus's writes.
    let goal: [u16; JOINTS] = std::array::from_fn(|j| s0.goal_ticks[j] + 12);
    let targets = JointTargets {
        goal_ticks: goal,
        ..JointTargets::default()
    };
    let end = Instant::now() + Duration::from_secs(20);
    let mut written = false;
    while !written && Instant::now() < end {
        joints.publish(targets, 0).unwrap();
        std::thread::sleep(Duration::from_millis(20));
        written = states
            .latest()
            .unwrap()
            .is_some_and(|s| s.goal_ticks == goal);
    }
    assert!(written, "the first bus's goal_ticks never reached {goal:?}");
    // Let the servos settle on the goals, still receiving them.
    for _ in 0..50 {
        joints.publish(targets, 0).unwrap();
        std::thread::sleep(Duration::from_millis(20));
    }
    let before = mean_present(&states, Duration::from_millis(500), &[&sim, &first], || {
        joints.publish(targets, 0).unwrap();
    });
    let sag = (0..JOINTS)
        .map(|j| before[j] - f64::from(goal[j]))
        .fold(0.0_f64, |a, d| if d.abs() > a.abs() { d } else { a });

    // SIGKILL: no sit-down, torque and goals stay as they are.
    first.signal(nix::sys::signal::Signal::SIGKILL);
    let mut first = first;
    first.wait(Duration::from_secs(10));
    let killed_ns = hexapod_types::time::monotonic_ns();
    let mut second = Proc::spawn(&mut bus_cmd(), LIMIT);
    let line = second.wait_for_line("all 18 servos found", Duration::from_secs(30));
    let after = states_after(
        &states,
        killed_ns,
        Duration::from_secs(10),
        &[&sim, &second],
    );
    // (After the first states: a fault of the start-up is printed with the first cycle.)
    assert!(
        line.contains("18 go on from the goal they held"),
        "{line}\n{}",
        second.output()
    );
    assert_eq!(
        after.goal_ticks, goal,
        "the restarted bus's goals are the first one's (largest sag {sag} ticks)"
    );
    // Waiting for targets, the second bus holds them: nothing gives way.
    std::thread::sleep(Duration::from_millis(600));
    let held = states_after(
        &states,
        hexapod_types::time::monotonic_ns(),
        Duration::from_secs(5),
        &[&sim, &second],
    );
    assert_eq!(held.goal_ticks, goal);
    let later = mean_present(&states, Duration::from_millis(500), &[&sim, &second], || {});
    // Giving way would be the sag (about 18 ticks on a loaded femur); the dither averages out.
    for j in 0..JOINTS {
        let moved = later[j] - before[j];
        assert!(
            moved.abs() <= 2.0,
            "joint {j} moved {moved:.1} ticks across the restart (largest sag {sag:.1}): \
             before {before:.1?}, after {later:.1?}"
        );
    }
    stop_bus_then_sim(&mut second, &mut sim, &dir);
}

/// Stops the bus (SIGINT: it sits the robot down and exits cleanly), then the sim, and removes
/// the test's folder.
fn stop_bus_then_sim(bus: &mut Proc, sim: &mut Proc, dir: &Path) {
    bus.signal(nix::sys::signal::Signal::SIGINT);
    assert!(
        bus.wait(Duration::from_secs(15)).success(),
        "{}",
        bus.output()
    );
    sim.signal(nix::sys::signal::Signal::SIGTERM);
    sim.wait(Duration::from_secs(15));
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn a_servo_bus_killed_and_restarted_goes_on_from_the_goals_the_sim_servos_hold() {
    restart_through_the_wire("sbrestart", false);
}

#[test]
fn through_the_arbotix_a_restarted_servo_bus_goes_on_from_the_held_goals() {
    restart_through_the_wire("sbrestarta", true);
}
