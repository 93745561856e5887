//! Streaming report and replay on a long recording: peak memory must not grow with its length.
//!
//! Writes a synthetic recording of `HEXAPOD_BENCH_MINUTES` (60) minutes at the stack's message
//! rate with the recorder's own writer (the Foxglove view included, a flush every 500 ms of
//! stream time as the live recorder does), then runs the release `hexapod-report FILE -o DIR`
//! and `hexapod-replay FILE --rate 100000` on it, each under this binary re-run as a measuring
//! parent (`--measure CMD...`: `getrusage(RUSAGE_CHILDREN)` after the child exits), and prints
//! each one's peak RSS and wall time. The run fails if a peak exceeds 64 MB.
//!
//! Run: `cargo bench -p hexapod-recorder --bench stream` (figures in the crate's README).

#![allow(clippy::expect_used)]

use std::path::Path;
use std::process::{Command, ExitCode};
use std::time::Instant;

use hexapod_recorder::{AnyMessage, Recorder, RecorderOptions};
use hexapod_types::messages::JOINTS;
use hexapod_types::{
    BodyTruth, Diagnostics, FootTargets, Header, ImuRaw, ImuSample, JointTargets, MotionCommand,
    RemoteFrame, ServoStates, services, write_fixed_text,
};

/// The limit the issue sets for the BeagleBone (512 MB, shared with the stack).
const PEAK_LIMIT_KB: u64 = 64 * 1024;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().map(String::as_str) == Some("--measure") {
        return measure(&args[1..]);
    }
    let minutes: u64 = std::env::var("HEXAPOD_BENCH_MINUTES")
        .ok()
        .and_then(|m| m.parse().ok())
        .unwrap_or(60);
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("long.mcap");
    let t = Instant::now();
    let (service, total) = write_recording(&path, minutes * 60);
    let size = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
    println!(
        "wrote {minutes} min: {service} service messages + {} Foxglove = {total} ({:.0}/s), {:.1} MB, in {:.1} s",
        total - service,
        total as f64 / (minutes * 60) as f64,
        size as f64 / 1e6,
        t.elapsed().as_secs_f64()
    );
    let plots = dir.path().join("plots");
    let file = path.to_str().expect("utf-8 path");
    let domain = format!("bench-stream-{}", std::process::id());
    let runs: [(&str, Vec<&str>); 2] = [
        (
            env!("CARGO_BIN_EXE_hexapod-report"),
            vec![file, "-o", plots.to_str().expect("utf-8 path")],
        ),
        (
            env!("CARGO_BIN_EXE_hexapod-replay"),
            vec![
                file,
                "--rate",
                "100000",
                "--domain",
                &domain,
                "--start-delay-ms",
                "0",
                "--linger-ms",
                "0",
            ],
        ),
    ];
    let me = std::env::current_exe().expect("own path");
    let mut ok = true;
    for (bin, bin_args) in runs {
        let t = Instant::now();
        let out = Command::new(&me)
            .arg("--measure")
            .arg(bin)
            .args(&bin_args)
            .output()
            .expect("run the measuring parent");
        let secs = t.elapsed().as_secs_f64();
        let stdout = String::from_utf8_lossy(&out.stdout);
        let peak_kb: u64 = stdout
            .lines()
            .find_map(|l| l.strip_prefix("peak_rss_kb "))
            .and_then(|v| v.trim().parse().ok())
            .unwrap_or(u64::MAX);
        let name = Path::new(bin)
            .file_name()
            .map_or(bin.into(), |n| n.to_string_lossy());
        println!(
            "{name}: peak RSS {:.1} MB, {secs:.1} s{}",
            peak_kb as f64 / 1024.0,
            if out.status.success() {
                ""
            } else {
                " (FAILED)"
            }
        );
        if !out.status.success() || peak_kb > PEAK_LIMIT_KB {
            ok = false;
            eprintln!("{stdout}{}", String::from_utf8_lossy(&out.stderr));
        } else if name == "hexapod-report" {
            // The summary's first lines show what was read.
            for l in stdout.lines().take(4) {
                println!("    {l}");
            }
        }
    }
    if ok {
        ExitCode::SUCCESS
    } else {
        eprintln!("a peak above {} MB or a failed run", PEAK_LIMIT_KB / 1024);
        ExitCode::FAILURE
    }
}

/// Runs `cmd` and prints its peak resident set (this process has no other children).
fn measure(cmd: &[String]) -> ExitCode {
    let Some((bin, args)) = cmd.split_first() else {
        return ExitCode::FAILURE;
    };
    let out = Command::new(bin).args(args).output().expect("run");
    print!("{}", String::from_utf8_lossy(&out.stdout));
    eprint!("{}", String::from_utf8_lossy(&out.stderr));
    let usage = nix::sys::resource::getrusage(nix::sys::resource::UsageWho::RUSAGE_CHILDREN)
        .expect("getrusage");
    // Linux reports ru_maxrss in kilobytes.
    println!("peak_rss_kb {}", usage.max_rss());
    if out.status.success() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}

/// Writes `seconds` of the stack's traffic; returns (service messages, all messages).
fn write_recording(path: &Path, seconds: u64) -> (u64, u64) {
    let opts = RecorderOptions {
        robot: Some(hexapod_types::RobotDescription::phantomx()),
        sync_on_flush: false,
        ..RecorderOptions::default()
    };
    let mut rec = Recorder::create(path, opts).expect("create");
    let mut n = 0u64;
    for sec in 0..seconds {
        for (i, (topic, m)) in one_second(sec).into_iter().enumerate() {
            rec.write(topic, &m, 0).expect("write");
            n += 1;
            if i == 0 || i == 300 {
                rec.flush().expect("flush");
            }
        }
    }
    let stats = rec.finish().expect("finish");
    (n, stats.messages)
}

/// Simulated second `sec` of the sim set with the remote: feet, joints, servo states, remote
/// frames and motion commands at 50 Hz; IMU samples, raw IMU readings and ground truth at
/// 100 Hz; seven processes' diagnostics at 1 Hz (557 service messages); a floor step each minute.
fn one_second(sec: u64) -> Vec<(&'static str, AnyMessage)> {
    let mut out = Vec::with_capacity(560);
    let base = 1_000_000_000 + sec * 1_000_000_000;
    for tick in 0..100u64 {
        let stamp = base + tick * 10_000_000;
        let t = stamp as f64 / 1e9;
        let seq100 = sec * 100 + tick + 1;
        let hdr = |seq: u64, latency_ns: u64| Header {
            seq,
            stamp_ns: stamp,
            origin_ns: stamp - latency_ns,
        };
        // Latencies vary so the percentiles have work to do.
        let jitter = (seq100 * 7919) % 4_000_000;
        let mut imu = ImuSample {
            header: hdr(seq100, 200_000),
            ..ImuSample::default()
        };
        imu.rpy_rad = [0.02 * (t * 0.5).sin(), 0.04, 0.1 * t];
        out.push((services::IMU_SAMPLE, imu.into()));
        let raw = ImuRaw {
            header: hdr(seq100, 0),
            accel_m_s2: [0.1, -0.2, 9.7],
            temperature_c: 30.0,
            ..ImuRaw::default()
        };
        out.push((services::SIM_IMU_RAW, raw.into()));
        let mut truth = BodyTruth {
            header: hdr(seq100, 0),
            sim_time_s: t,
            ..BodyTruth::default()
        };
        truth.position_m = [0.05 * t, 0.001 * t, 0.09];
        truth.orientation_xyzw = [0.0, 0.0, (0.05 * t).sin(), (0.05 * t).cos()];
        truth.rpy_rad = [0.01 * (t * 0.3).sin(), -0.002, 0.1 * t];
        truth.contact = [1, 0, 1, 0, 1, 0];
        out.push((services::SIM_TRUTH, truth.into()));
        if tick % 2 == 0 {
            let seq = sec * 50 + tick / 2 + 1;
            let mut feet = FootTargets {
                header: hdr(seq, 1_000_000 + jitter),
                body_height_m: 0.09,
                mode: 3,
                ..FootTargets::default()
            };
            for leg in 0..6 {
                feet.feet_m[leg] = [
                    0.1 + 0.02 * (t + leg as f64).sin(),
                    0.15,
                    -0.09 + 0.01 * (t * 3.0).sin().max(0.0),
                ];
            }
            out.push((services::GAIT_FEET, feet.into()));
            let mut joints = JointTargets {
                header: hdr(seq, 2_000_000 + jitter),
                ..JointTargets::default()
            };
            let mut servo = ServoStates {
                header: hdr(seq, 6_000_000 + jitter),
                ..ServoStates::default()
            };
            for j in 0..JOINTS {
                joints.angles_rad[j] = 0.3 * (t + j as f64).sin();
                joints.goal_ticks[j] = (512.0 + 100.0 * (t + j as f64).sin()) as u16;
                servo.present_ticks[j] = joints.goal_ticks[j].saturating_sub(3);
                servo.online[j] = 1;
                servo.torque_enabled[j] = 1;
            }
            out.push((services::IK_JOINTS, joints.into()));
            out.push((services::SERVO_STATE, servo.into()));
            let frame = RemoteFrame {
                header: hdr(seq, 0),
                frames_ok: seq as u32,
                ..RemoteFrame::default()
            };
            out.push((services::REMOTE_FRAME, frame.into()));
            let c = MotionCommand {
                header: hdr(seq, 500_000),
                velocity_m_s: [0.05, 0.0],
                yaw_rate_rad_s: 0.1,
                mode: 3,
                ..MotionCommand::default()
            };
            out.push((services::MOTION_COMMAND, c.into()));
        }
        if tick == 50 && sec % 60 == 30 {
            let mut s = hexapod_types::SimControl {
                command: hexapod_types::messages::sim_command::FLOOR_STEP,
                header: hdr(sec / 60 + 1, 0),
                ..hexapod_types::SimControl::default()
            };
            s.floor_rpy_rad[0] = if (sec / 60).is_multiple_of(2) {
                0.1
            } else {
                0.0
            };
            out.push((services::SIM_CONTROL, s.into()));
        }
    }
    for (k, (topic, process)) in [
        ("hexapod/diag/gait", "gait"),
        ("hexapod/diag/ik", "ik"),
        ("hexapod/diag/servo-bus", "servo-bus"),
        ("hexapod/diag/imu", "imu"),
        ("hexapod/diag/remote", "remote"),
        ("hexapod/diag/sim-plant", "sim-plant"),
        ("hexapod/diag/recorder", "recorder"),
    ]
    .into_iter()
    .enumerate()
    {
        let mut d = Diagnostics {
            header: Header {
                seq: sec + 1,
                stamp_ns: base + 999_000_000 - k as u64,
                origin_ns: 0,
            },
            period_median_us: 20_000.0 + (sec % 13) as f32,
            period_max_us: 21_000.0,
            exec_median_us: 150.0 + (sec % 17) as f32,
            exec_max_us: 400.0,
            wakeups: 50,
            ..Diagnostics::default()
        };
        write_fixed_text(&mut d.process, process);
        out.push((topic, d.into()));
    }
    out
}
