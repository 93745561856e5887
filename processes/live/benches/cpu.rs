//! hexapod-live's CPU at the stack's message rate: with no client, with two clients watching
//! everything, and with two clients of which one has stopped reading.
//!
//! This binary publishes the sim set's traffic in real time into a private domain (ground
//! truth, IMU samples and raw readings at 100 Hz; foot targets, joint targets, servo states and
//! motion commands at 50 Hz; six processes' diagnostics at 1 Hz: 506 messages a second), runs
//! the release `hexapod-live` on it, and for each phase reads the live view's CPU time (the sum
//! over its threads of `/proc/<pid>/task/*/schedstat`, nanoseconds on a CPU, user and kernel)
//! over the same window. The clients are Foxglove's own `FoxgloveClient` (`tests/js/client.js
//! hold`, node), subscribed to every channel; they run as processes of their own and are not
//! counted.
//!
//! Run: `cargo bench -p hexapod-live --bench cpu` (`HEXAPOD_BENCH_SECONDS`, default 10, per
//! phase; needs node and `npm ci --prefix processes/live/tests/js`). Figures in the README.

#![allow(clippy::expect_used)]

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use hexapod_test_support::{Proc, TestDomain};
use hexapod_types::ipc::{Ipc, Publisher};
use hexapod_types::messages::JOINTS;
use hexapod_types::{
    BodyTruth, Diagnostics, FootTargets, ImuRaw, ImuSample, JointTargets, Message, MotionCommand,
    ServoStates, services, write_fixed_text,
};

/// The sim set's traffic: publishers of every service the sim set has, paced at their rates.
struct Traffic {
    truth: Publisher<BodyTruth>,
    imu: Publisher<ImuSample>,
    raw: Publisher<ImuRaw>,
    feet: Publisher<FootTargets>,
    joints: Publisher<JointTargets>,
    servo: Publisher<ServoStates>,
    command: Publisher<MotionCommand>,
    diags: Vec<Publisher<Diagnostics>>,
    tick: u64,
    sent: u64,
}

const DIAG_PROCESSES: [&str; 6] = ["gait", "ik", "imu", "sim-plant", "remote", "recorder"];

impl Traffic {
    fn open(ipc: &Ipc) -> Self {
        Self {
            truth: ipc.publisher(services::SIM_TRUTH).expect("pub"),
            imu: ipc.publisher(services::IMU_SAMPLE).expect("pub"),
            raw: ipc.publisher(services::SIM_IMU_RAW).expect("pub"),
            feet: ipc.publisher(services::GAIT_FEET).expect("pub"),
            joints: ipc.publisher(services::IK_JOINTS).expect("pub"),
            servo: ipc.publisher(services::SERVO_STATE).expect("pub"),
            command: ipc.publisher(services::MOTION_COMMAND).expect("pub"),
            diags: DIAG_PROCESSES
                .iter()
                .map(|p| ipc.publisher(&services::diag(p)).expect("pub"))
                .collect(),
            tick: 0,
            sent: 0,
        }
    }

    fn send<T: Message>(p: &mut Publisher<T>, m: T, sent: &mut u64) {
        p.publish(m, 0).expect("publish");
        *sent += 1;
    }

    /// One 10 ms step of the stack: what it publishes in it.
    fn step(&mut self) {
        let t = self.tick as f64 * 0.01;
        let mut truth = BodyTruth {
            sim_time_s: t,
            position_m: [0.05 * t, 0.0, 0.09],
            orientation_xyzw: [0.0, 0.0, (0.05 * t).sin(), (0.05 * t).cos()],
            contact: [1, 0, 1, 0, 1, 0],
            ..BodyTruth::default()
        };
        for (leg, foot) in truth.feet_world_m.iter_mut().enumerate() {
            *foot = [0.05 * t + 0.1 * leg as f64, 0.15, 0.0];
        }
        Self::send(&mut self.truth, truth, &mut self.sent);
        let imu = ImuSample {
            orientation_xyzw: [0.01, 0.02, 0.0, 0.9997],
            rpy_rad: [0.02, 0.04, 0.1 * t],
            ..ImuSample::default()
        };
        Self::send(&mut self.imu, imu, &mut self.sent);
        let raw = ImuRaw {
            accel_m_s2: [0.1, -0.2, 9.7],
            temperature_c: 30.0,
            ..ImuRaw::default()
        };
        Self::send(&mut self.raw, raw, &mut self.sent);
        if self.tick.is_multiple_of(2) {
            let mut feet = FootTargets {
                body_height_m: 0.09,
                mode: 3,
                ..FootTargets::default()
            };
            for (leg, f) in feet.feet_m.iter_mut().enumerate() {
                *f = [0.1 + 0.02 * (t + leg as f64).sin(), 0.15, -0.09];
            }
            Self::send(&mut self.feet, feet, &mut self.sent);
            let mut joints = JointTargets::default();
            let mut servo = ServoStates::default();
            for j in 0..JOINTS {
                joints.angles_rad[j] = 0.3 * (t + j as f64).sin();
                joints.goal_ticks[j] = (512.0 + 100.0 * (t + j as f64).sin()) as u16;
                servo.present_ticks[j] = joints.goal_ticks[j].saturating_sub(3);
                servo.online[j] = 1;
            }
            Self::send(&mut self.joints, joints, &mut self.sent);
            Self::send(&mut self.servo, servo, &mut self.sent);
            let c = MotionCommand {
                velocity_m_s: [0.05, 0.0],
                mode: 3,
                ..MotionCommand::default()
            };
            Self::send(&mut self.command, c, &mut self.sent);
        }
        if self.tick.is_multiple_of(100) {
            for (p, name) in self.diags.iter_mut().zip(DIAG_PROCESSES) {
                let mut d = Diagnostics {
                    wakeups: 50,
                    ..Diagnostics::default()
                };
                write_fixed_text(&mut d.process, name);
                p.publish(d, 0).expect("publish");
                self.sent += 1;
            }
        }
        self.tick += 1;
    }

    /// Publishes in real time for `d` (steps on a 10 ms grid; a late step catches up).
    fn run_for(&mut self, d: Duration) {
        let start = Instant::now();
        let mut n = 0u32;
        while start.elapsed() < d {
            self.step();
            n += 1;
            let next = start + Duration::from_millis(10) * n;
            if let Some(wait) = next.checked_duration_since(Instant::now()) {
                std::thread::sleep(wait);
            }
        }
    }
}

/// CPU time of every thread of `pid` so far, nanoseconds.
fn cpu_ns(pid: i32) -> u64 {
    let Ok(tasks) = std::fs::read_dir(format!("/proc/{pid}/task")) else {
        return 0;
    };
    tasks
        .flatten()
        .filter_map(|t| std::fs::read_to_string(t.path().join("schedstat")).ok())
        .filter_map(|s| s.split_whitespace().next()?.parse::<u64>().ok())
        .sum()
}

fn client(url: &str, seconds: f64, stall: bool) -> Child {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/js");
    assert!(
        dir.join("node_modules/@foxglove/ws-protocol").is_dir(),
        "run `npm ci --prefix {}` first",
        dir.display()
    );
    let mut cmd = Command::new("node");
    cmd.current_dir(&dir)
        .args(["client.js", "hold", url, "--seconds", &format!("{seconds}")])
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit());
    if stall {
        cmd.arg("--stall");
    }
    cmd.spawn().expect("node runs the client")
}

fn main() {
    let seconds: f64 = std::env::var("HEXAPOD_BENCH_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(10.0);
    let window = Duration::from_secs_f64(seconds);
    let domain = TestDomain::new("live-cpu");
    let ipc = Ipc::open("bench", domain.name()).expect("node");
    let mut traffic = Traffic::open(&ipc);
    let live = Proc::spawn(
        domain
            .command(env!("CARGO_BIN_EXE_hexapod-live"))
            .args(["--bind", "127.0.0.1:0"]),
        Duration::from_secs(600),
    );
    let line = live.wait_for_line("hexapod-live: serving", Duration::from_secs(20));
    let url = line
        .split_whitespace()
        .find(|w| w.starts_with("ws://"))
        .expect("url")
        .to_string();
    // Warm up: every diagnostics service discovered, the first messages through.
    traffic.run_for(Duration::from_secs(3));

    println!(
        "hexapod-live CPU, {seconds:.0} s per phase, the stack's traffic at {} messages/s:",
        506
    );
    println!("  phase                          CPU ms   % of a core   us/message   clients got");
    let mut phase = |name: &str, clients: Vec<Child>| {
        // The clients connect and subscribe before the window opens.
        traffic.run_for(Duration::from_secs(2));
        let (c0, s0) = (cpu_ns(live.pid()), traffic.sent);
        traffic.run_for(window);
        let (c1, s1) = (cpu_ns(live.pid()), traffic.sent);
        let mut got = Vec::new();
        for c in clients {
            let out = c.wait_with_output().expect("client ends");
            let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap_or_default();
            let n: u64 = v["counts"]
                .as_object()
                .map(|m| m.values().filter_map(serde_json::Value::as_u64).sum())
                .unwrap_or(0);
            got.push(n.to_string());
        }
        let cpu_ms = (c1 - c0) as f64 / 1e6;
        let msgs = (s1 - s0) as f64;
        println!(
            "  {name:<30} {cpu_ms:>6.0}   {:>11.2}   {:>10.1}   {}",
            cpu_ms / 10.0 / seconds,
            (c1 - c0) as f64 / 1e3 / msgs,
            if got.is_empty() {
                "-".to_string()
            } else {
                got.join(" + ")
            }
        );
    };
    // Each client holds for the warm-up, the window and a margin, subscribed to every channel.
    let hold = seconds + 3.0;
    phase("no client", Vec::new());
    phase(
        "two clients, all channels",
        vec![client(&url, hold, false), client(&url, hold, false)],
    );
    phase(
        "two clients, one stalled",
        vec![client(&url, hold, false), client(&url, hold, true)],
    );
    drop(live);
    drop(traffic);
    drop(ipc);
}
