//! The sim set's traffic without the sim set: every service the default set publishes, at its
//! rate (truth, IMU samples and raw readings at 100 Hz; feet, joints, servo states and commands at
//! 50 Hz; six processes' diagnostics at 1 Hz: 506 messages a second), for benchmarks of a
//! subscriber's CPU (the live view, the recorder) that must not measure the set's own noise.

use std::time::{Duration, Instant};

use hexapod_types::ipc::{Ipc, Publisher};
use hexapod_types::messages::JOINTS;
use hexapod_types::{
    BodyTruth, Diagnostics, FootTargets, ImuRaw, ImuSample, JointTargets, Message, MotionCommand,
    ServoStates, services, write_fixed_text,
};

/// Messages a second [`SimTraffic::run_for`] publishes.
pub const MESSAGES_PER_S: u64 = 506;

/// The sim set's traffic: publishers of every service the sim set has, paced at their rates.
#[derive(Debug)]
pub struct SimTraffic {
    truth: Publisher<BodyTruth>,
    imu: Publisher<ImuSample>,
    raw: Publisher<ImuRaw>,
    feet: Publisher<FootTargets>,
    joints: Publisher<JointTargets>,
    servo: Publisher<ServoStates>,
    command: Publisher<MotionCommand>,
    diags: Vec<Publisher<Diagnostics>>,
    tick: u64,
    /// Messages published so far.
    pub sent: u64,
}

/// The processes whose diagnostics the traffic carries.
pub const DIAG_PROCESSES: [&str; 6] = ["gait", "ik", "imu", "sim-plant", "remote", "recorder"];

impl SimTraffic {
    /// Publishers of the sim set's services in `ipc`'s domain.
    pub fn open(ipc: &Ipc) -> Self {
        Self {
            truth: ipc
                .publisher(services::SIM_TRUTH)
                .unwrap_or_else(|e| panic!("publisher: {e}")),
            imu: ipc
                .publisher(services::IMU_SAMPLE)
                .unwrap_or_else(|e| panic!("publisher: {e}")),
            raw: ipc
                .publisher(services::SIM_IMU_RAW)
                .unwrap_or_else(|e| panic!("publisher: {e}")),
            feet: ipc
                .publisher(services::GAIT_FEET)
                .unwrap_or_else(|e| panic!("publisher: {e}")),
            joints: ipc
                .publisher(services::IK_JOINTS)
                .unwrap_or_else(|e| panic!("publisher: {e}")),
            servo: ipc
                .publisher(services::SERVO_STATE)
                .unwrap_or_else(|e| panic!("publisher: {e}")),
            command: ipc
                .publisher(services::MOTION_COMMAND)
                .unwrap_or_else(|e| panic!("publisher: {e}")),
            diags: DIAG_PROCESSES
                .iter()
                .map(|p| {
                    ipc.publisher(&services::diag(p))
                        .unwrap_or_else(|e| panic!("publisher: {e}"))
                })
                .collect(),
            tick: 0,
            sent: 0,
        }
    }

    fn send<T: Message>(p: &mut Publisher<T>, m: T, sent: &mut u64) {
        p.publish(m, 0).unwrap_or_else(|e| panic!("publish: {e}"));
        *sent += 1;
    }

    /// One 10 ms step of the stack: what it publishes in it.
    pub fn step(&mut self) {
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
                p.publish(d, 0).unwrap_or_else(|e| panic!("publish: {e}"));
                self.sent += 1;
            }
        }
        self.tick += 1;
    }

    /// Publishes in real time for `d` (steps on a 10 ms grid; a late step catches up).
    pub fn run_for(&mut self, d: Duration) {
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

/// CPU time of every thread of `pid` so far, nanoseconds (the sum over its threads of
/// `/proc/<pid>/task/*/schedstat`: time on a CPU, user and kernel).
pub fn cpu_ns(pid: i32) -> u64 {
    let Ok(tasks) = std::fs::read_dir(format!("/proc/{pid}/task")) else {
        return 0;
    };
    tasks
        .flatten()
        .filter_map(|t| std::fs::read_to_string(t.path().join("schedstat")).ok())
        .filter_map(|s| s.split_whitespace().next()?.parse::<u64>().ok())
        .sum()
}
