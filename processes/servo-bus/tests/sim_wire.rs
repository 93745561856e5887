//! End to end against the sim-plant's wire face: `hexapod-sim-plant wire` serves 18 emulated
//! AX-12A (or the ArbotiX relay in front of them) on a pseudo-terminal, `hexapod-servo-bus run`
//! drives them from JointTargets, and the positions it reports follow the targets.
//!
//! The sim-plant binary is another crate's: it is taken from the workspace's target directory and
//! built there first if it is missing (a dev-dependency cannot build another package's binary).

// Helpers outside #[test] fns panic on purpose: a failed set-up is a failed test.
#![allow(clippy::expect_used, clippy::unwrap_used)]

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use hexapod_types::ipc::Ipc;
use hexapod_types::{JOINTS, JointTargets, ServoStates, services};

/// Kills the children if the test fails before they exit.
struct Children(Vec<Child>);

impl Drop for Children {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

fn wait_with_limit(child: &mut Child, limit: Duration) -> std::process::ExitStatus {
    let until = Instant::now() + limit;
    loop {
        if let Some(st) = child.try_wait().unwrap() {
            return st;
        }
        if Instant::now() > until {
            let _ = child.kill();
            panic!("a child did not stop within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn sim_plant_binary() -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let path = root.join("target/debug/hexapod-sim-plant");
    if !path.exists() {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let mut build = Command::new(cargo)
            .args([
                "build",
                "-p",
                "hexapod-sim-plant",
                "--bin",
                "hexapod-sim-plant",
            ])
            .current_dir(&root)
            .spawn()
            .expect("run cargo to build hexapod-sim-plant");
        let st = wait_with_limit(&mut build, Duration::from_secs(900));
        assert!(st.success(), "building hexapod-sim-plant failed: {st}");
    }
    path
}

fn signal(child: &Child, sig: nix::sys::signal::Signal) {
    let _ = nix::sys::signal::kill(nix::unistd::Pid::from_raw(child.id() as i32), sig);
}

/// Starts the wire face and the servo bus, moves every coxa by 30 ticks from where the plant
/// stands, and checks that the reported positions follow.
fn drive_through_the_wire(tag: &str, arbotix: bool) {
    let domain = format!("t{}_{}", std::process::id(), tag);
    let dir = std::env::temp_dir().join(format!("hx_servo_bus_{domain}"));
    std::fs::create_dir_all(&dir).unwrap();
    let pty = dir.join("pty");
    let mut sim_args = vec!["wire", "--pty", pty.to_str().unwrap(), "--domain", &domain];
    if arbotix {
        sim_args.push("--arbotix");
    }
    let mut sim = Command::new(sim_plant_binary())
        .args(&sim_args)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("spawn hexapod-sim-plant");
    let stdout = sim.stdout.take().unwrap();
    let mut children = Children(vec![sim]);
    // The wire face prints the pty path once it serves.
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    let first = rx
        .recv_timeout(Duration::from_secs(30))
        .expect("the sim-plant did not print its pty path within 30 s");
    assert_eq!(Path::new(&first), pty);

    let transport = if arbotix { "arbotix" } else { "direct" };
    let bus = Command::new(env!("CARGO_BIN_EXE_hexapod-servo-bus"))
        .args([
            "run",
            "--port",
            pty.to_str().unwrap(),
            "--transport",
            transport,
        ])
        .args(["--domain", &domain])
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("spawn hexapod-servo-bus");
    children.0.push(bus);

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
        for c in &mut children.0 {
            if let Some(st) = c.try_wait().unwrap() {
                panic!("a process exited early: {st}");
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
    let mut bus = children.0.pop().unwrap();
    signal(&bus, nix::sys::signal::Signal::SIGINT);
    assert!(wait_with_limit(&mut bus, Duration::from_secs(15)).success());
    let mut sim = children.0.pop().unwrap();
    signal(&sim, nix::sys::signal::Signal::SIGTERM);
    wait_with_limit(&mut sim, Duration::from_secs(15));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn servo_bus_drives_the_sim_plant_wire_face_directly() {
    drive_through_the_wire("sbwire", false);
}

#[test]
fn servo_bus_drives_the_sim_plant_wire_face_through_the_arbotix() {
    drive_through_the_wire("sbwirea", true);
}
