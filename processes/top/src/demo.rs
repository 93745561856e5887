//! A made-up second of a walking robot, fed to a [`Dashboard`] at the stack's rates: for the
//! benchmark (one refresh's work), the README's screen capture (`examples/screen.rs`) and the
//! rendering tests. The numbers are plausible for the PhantomX, not recorded.
//!
//! Rates (DESIGN.md's table): servo states and foot targets at 50 Hz, commands at about
//! 22 Hz (the remote's 45 ms repeat), IMU samples at 100 Hz, one Diagnostics a second from
//! each of [`PROCESSES`]. The messages arrive in four bursts a second, as the binary drains
//! them on its 4 Hz refresh.

use hexapod_types::{
    Diagnostics, FootTargets, GaitMode, ImuSample, JOINTS, MotionCommand, ServoStates, phase,
    read_fixed_text, write_fixed_text,
};

use crate::dashboard::Dashboard;
use crate::logtail::LogLine;

/// The processes of the sim set that report Diagnostics, with their loop period (ms).
pub const PROCESSES: [(&str, f32); 8] = [
    ("remote", 10.0),
    ("gait", 20.0),
    ("ik", 20.0),
    ("sim-plant", 5.0),
    ("imu", 10.0),
    ("recorder", 2.0),
    ("launch", 100.0),
    ("top", 250.0),
];

/// Servo states per second.
pub const STATES_HZ: u64 = 50;
/// Foot targets per second.
pub const FEET_HZ: u64 = 50;
/// Commands per second.
pub const COMMAND_HZ: u64 = 22;
/// IMU samples per second.
pub const IMU_HZ: u64 = 100;
/// Refreshes (drains) per second.
pub const REFRESH_HZ: u64 = 4;

const S: u64 = 1_000_000_000;

/// Servo states of a robot walking for `t_s` seconds: warm servos, loads that move with
/// the gait, a 3S pack at 11.4 V.
pub fn servo_states(t_s: f64) -> ServoStates {
    let mut s = ServoStates::default();
    for i in 0..JOINTS {
        let k = i as f64;
        s.present_ticks[i] = 512;
        s.goal_ticks[i] = 512;
        s.temperature_c[i] = 38 + (i % 5) as u8;
        s.voltage_dv[i] = 114 - (i % 3) as u8;
        s.load[i] = (250.0 + 150.0 * (t_s * 6.0 + k).sin()) as i16;
        s.online[i] = 1;
        s.torque_enabled[i] = 1;
    }
    s
}

/// Foot targets of a tripod-ish walk at 8 cm/s, turning slowly.
pub fn feet(t_s: f64) -> FootTargets {
    let mut f = FootTargets {
        body_velocity_m_s: [0.075, 0.0],
        body_yaw_rate_rad_s: 0.1,
        body_height_m: 0.1,
        legs_allowed_in_air: 3,
        mode: GaitMode::Combined as u8,
        ..FootTargets::default()
    };
    let first = ((t_s * 2.0) as u64).is_multiple_of(2);
    for (leg, p) in f.phase.iter_mut().enumerate() {
        *p = if (leg % 2 == 0) == first {
            phase::SWING
        } else {
            phase::STANCE
        };
    }
    f
}

/// The command the remote sends.
pub fn command() -> MotionCommand {
    MotionCommand {
        velocity_m_s: [0.08, 0.0],
        yaw_rate_rad_s: 0.1,
        mode: GaitMode::Combined as u8,
        ..MotionCommand::default()
    }
}

/// A process's Diagnostics at its loop period.
pub fn diagnostics(process: &str, period_ms: f32, seq: u64) -> Diagnostics {
    let mut d = Diagnostics {
        msgs_in: seq * 50,
        msgs_out: seq * 50,
        period_median_us: period_ms * 1e3,
        period_max_us: period_ms * 1.3e3,
        exec_median_us: 40.0,
        exec_max_us: 180.0,
        wakeups: (1e3 / period_ms) as u32,
        ..Diagnostics::default()
    };
    d.header.seq = seq;
    write_fixed_text(&mut d.process, process);
    d
}

/// Feeds one second of messages starting at `start_ns`, in [`REFRESH_HZ`] bursts, each
/// followed by a tick, as the binary does. `second` numbers the second (sequence numbers,
/// the walk's phase).
pub fn feed_second(d: &mut Dashboard, start_ns: u64, second: u64) {
    feed_second_with(d, start_ns, second, |_| {}, |_| {});
}

/// [`feed_second`] with every servo states message and every Diagnostics changed by `states`
/// and `diag` first (a hot servo, a fault).
pub fn feed_second_with(
    d: &mut Dashboard,
    start_ns: u64,
    second: u64,
    states: impl Fn(&mut ServoStates),
    diag: impl Fn(&mut Diagnostics),
) {
    let burst_ns = S / REFRESH_HZ;
    for b in 0..REFRESH_HZ {
        let at = start_ns + (b + 1) * burst_ns;
        let t0 = second as f64 + b as f64 / REFRESH_HZ as f64;
        for k in 0..STATES_HZ / REFRESH_HZ {
            let mut s = servo_states(t0 + k as f64 / STATES_HZ as f64);
            states(&mut s);
            d.on_servo_states(&s, at);
        }
        for k in 0..FEET_HZ / REFRESH_HZ {
            d.on_feet(&feet(t0 + k as f64 / FEET_HZ as f64), at);
        }
        for _ in 0..COMMAND_HZ.div_ceil(REFRESH_HZ) {
            d.on_command(&command(), at);
        }
        for _ in 0..IMU_HZ / REFRESH_HZ {
            d.on_imu(&ImuSample::default(), at);
        }
        if b == 0 {
            for (name, period) in PROCESSES {
                let mut g = diagnostics(name, period, second + 1);
                diag(&mut g);
                d.on_diagnostics(&g, at);
            }
        }
        d.tick(at);
    }
}

/// A dashboard after `seconds` of walking.
pub fn walking(seconds: u64) -> Dashboard {
    let mut d = Dashboard::new();
    d.set_label("default");
    for s in 0..seconds {
        feed_second(&mut d, s * S, s);
    }
    d
}

/// The README's screen: a robot walking for a minute, with a hot servo (RM femur, 64 °C), an
/// overloaded one (LR tibia, OVERLOAD), one that stopped answering (RF coxa), a fault from the
/// gait and the launcher restarting the plant.
pub fn troubled() -> Dashboard {
    let mut d = walking(58);
    let mut plant = hexapod_types::LaunchEvent {
        kind: hexapod_types::launch_event::KILLED,
        signal: 9,
        ..Default::default()
    };
    write_fixed_text(&mut plant.process, "plant");
    d.on_launch_event(&plant, 38 * S);
    plant.kind = hexapod_types::launch_event::RESTART_SCHEDULED;
    plant.signal = 0;
    plant.restarts = 1;
    plant.max_restarts = 3;
    plant.backoff_s = 0.5;
    d.on_launch_event(&plant, 38 * S);
    let troubles = |s: &mut ServoStates| {
        s.temperature_c[13] = 64;
        s.error_bits[8] = hexapod_types::servo_error::OVERLOAD;
        s.load[8] = -1010;
        s.online[9] = 0;
    };
    let gait_fault = |g: &mut Diagnostics| {
        if read_fixed_text(&g.process) == "gait" {
            g.faults = 1;
            write_fixed_text(&mut g.last_fault, "leg LR kept its last target");
        }
    };
    for second in 58..60 {
        feed_second_with(&mut d, second * S, second, troubles, gait_fault);
    }
    d
}

/// The README's teleop screen: `hexapod-top --teleop` in the launcher's run folder, the robot
/// walking forward in the combined mode on keys `w w w w 3` (through the real keyboard core),
/// a log pane with some lines of the processes' logs.
pub fn teleop() -> Dashboard {
    use hexapod_teleop::keyboard_core::{KeyEvent, KeyboardCore};
    use hexapod_teleop::mapping::MappingConfig;
    let mut d = walking(20);
    d.enable_logs("/home/robot/runs/teleop-0412");
    let mut core = KeyboardCore::new(MappingConfig::default());
    let at = 20 * S;
    core.on_event(KeyEvent::Keys {
        bytes: b"wwww3",
        now_ns: at,
    });
    let view = core.view(at);
    d.on_command(&view.command, at);
    d.set_teleop(Some(view));
    let lines = [
        ("launch", "2025-04-12T09:14:02Z started imu (pid 4102)"),
        ("launch", "2025-04-12T09:14:02Z started plant (pid 4107)"),
        ("launch", "2025-04-12T09:14:03Z started gait (pid 4113)"),
        ("launch", "2025-04-12T09:14:03Z started ik (pid 4118)"),
        ("launch", "2025-04-12T09:14:03Z started recorder (pid 4121)"),
        (
            "recorder",
            "recording to /home/robot/runs/teleop-0412/run.mcap",
        ),
        ("launch", "2025-04-12T09:14:04Z started top (pid 4127)"),
        ("recorder", "new service hexapod/motion/command"),
        ("gait", "mode combined"),
        ("recorder", "new service hexapod/diag/top"),
    ];
    for (source, text) in lines {
        d.on_log_line(LogLine {
            source: source.to_string(),
            text: text.to_string(),
            marker: false,
        });
    }
    d.tick(at);
    d
}
