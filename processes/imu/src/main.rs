//! `hexapod-imu`: the thin shell. It parses arguments, opens the I2C bus and the iceoryx2
//! services, and drives the library from a WaitSet interval: `run` publishes
//! `hexapod/imu/sample` at the sample rate, stamped at the read; `sim` does the same from the
//! sim-plant's raw readings (`hexapod/sim/imu_raw`) through `hexapod_imu::sim::SimSource`;
//! `calibrate` records the six orientations and writes the calibration file.

use std::io::BufRead;
use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::Context;
use clap::{Parser, Subcommand};
use hexapod_imu::calibration::{Calibration, Collector, ORIENTATIONS};
use hexapod_imu::mpu9150::{Config, Mpu9150};
use hexapod_imu::pipeline::{Notice, Pipeline, Supervisor};
use hexapod_imu::sim::{SimConfig, SimNotice, SimSource};
use hexapod_types::clock::{ClockFollower, ClockMode};
use hexapod_types::ipc::{DOMAIN_ENV, Ipc, Svc, resolve_domain};
use hexapod_types::time::monotonic_ns;
use hexapod_types::{ImuRaw, ImuSample, RobotDescription, clock_phase, imu_status, services};
use iceoryx2::prelude::{CallbackProgression, WaitSetBuilder};
use linux_embedded_hal::I2cdev;

/// The MPU-9150 IMU: samples at 100 Hz with fused orientation (from the chip or the simulator), or calibration.
#[derive(Debug, Parser)]
#[command(name = "hexapod-imu", version, about, long_about = None)]
struct Cli {
    /// The process set's domain (iceoryx2 prefix).
    #[arg(long, global = true, env = DOMAIN_ENV)]
    domain: Option<String>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Read the sensor and publish hexapod/imu/sample (never exits on a bus error).
    Run {
        #[command(flatten)]
        bus: BusArgs,
        /// Calibration file written by `hexapod-imu calibrate` (default: uncalibrated).
        #[arg(long)]
        calibration: Option<PathBuf>,
        /// Robot description (for imu.mount_rpy_deg); default: the built-in PhantomX.
        #[arg(long)]
        robot: Option<PathBuf>,
        /// Seconds of stillness at start-up used to estimate the gyro bias.
        #[arg(long, default_value_t = 2.0)]
        bias_seconds: f64,
    },
    /// Fuse the simulated sensor's raw readings (hexapod/sim/imu_raw, from hexapod-sim-plant) and
    /// publish hexapod/imu/sample, exactly as `run` does the chip's.
    Sim {
        /// Calibration file (default: uncalibrated, as the simulated chip is).
        #[arg(long)]
        calibration: Option<PathBuf>,
        /// Robot description (for imu.mount_rpy_deg); default: the built-in PhantomX.
        #[arg(long)]
        robot: Option<PathBuf>,
        /// Seconds of stillness at start-up used to estimate the gyro bias.
        #[arg(long, default_value_t = 2.0)]
        bias_seconds: f64,
        /// The raw samples' rate, Hz (the sim-plant's model rate).
        #[arg(long, default_value_t = 100)]
        rate: u16,
        /// Do not fuse the magnetometer (gyro and accelerometer only, as the thesis's DMP).
        #[arg(long)]
        no_mag: bool,
        /// real: fuse each raw sample as it arrives. sim: follow the sim-plant's simulated clock
        /// (hexapod_types::clock): fuse the readings of the last step at each tick's INPUT
        /// phase, each at its own simulated read time, then answer.
        #[arg(
            long,
            env = "HEXAPOD_CLOCK",
            default_value = "real",
            value_name = "real|sim"
        )]
        clock: ClockMode,
    },
    /// Record min/max over six orientations and write the calibration file.
    Calibrate {
        #[command(flatten)]
        bus: BusArgs,
        /// Where to write the calibration (TOML).
        #[arg(short, long)]
        output: PathBuf,
        /// Seconds to record in each orientation.
        #[arg(long, default_value_t = 2.0)]
        seconds: f64,
        /// Seconds to turn the sensor through all directions for the magnetometer (0 skips it).
        #[arg(long, default_value_t = 20.0)]
        sweep_seconds: f64,
    },
}

#[derive(Debug, clap::Args)]
struct BusArgs {
    /// The I2C bus device (BeagleBone I2C2 on P9_19/P9_20 is /dev/i2c-2; /dev/i2c-1 on 3.8 kernels).
    #[arg(long)]
    bus: PathBuf,
    /// The MPU-9150's address: 0x68 with AD0 low (the breakout's default), 0x69 with AD0 high.
    #[arg(long, default_value = "0x68", value_parser = parse_address)]
    address: u8,
    /// Sample rate, Hz (must divide 1000).
    #[arg(long, default_value_t = 100)]
    rate: u16,
    /// Do not use the AK8975 magnetometer.
    #[arg(long)]
    no_mag: bool,
}

fn parse_address(s: &str) -> Result<u8, String> {
    let v = match s.strip_prefix("0x").or_else(|| s.strip_prefix("0X")) {
        Some(hex) => u8::from_str_radix(hex, 16),
        None => s.parse::<u8>(),
    };
    match v {
        Ok(a) if a < 0x80 => Ok(a),
        _ => Err(format!("`{s}` is not a 7-bit I2C address (e.g. 0x68)")),
    }
}

fn main() -> std::process::ExitCode {
    match run_cli(Cli::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("hexapod-imu: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn run_cli(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Run {
            bus,
            calibration,
            robot,
            bias_seconds,
        } => {
            let robot = load_robot(robot.as_deref())?;
            let calibration = Calibration::load_or_default(calibration.as_deref())?;
            let driver = open_driver(&bus)?;
            let domain = resolve_domain(cli.domain.as_deref());
            let ipc = Ipc::open("imu", &domain)
                .with_context(|| format!("cannot join domain `{domain}`"))?;
            run(&ipc, &bus, driver, calibration, &robot, bias_seconds)
        }
        Command::Sim {
            calibration,
            robot,
            bias_seconds,
            rate,
            no_mag,
            clock,
        } => {
            let robot = load_robot(robot.as_deref())?;
            if rate == 0 {
                anyhow::bail!(
                    "--rate 0: give the raw samples' rate in Hz (the sim-plant's is 100)"
                );
            }
            let config = SimConfig {
                rate_hz: f64::from(rate),
                calibration: Calibration::load_or_default(calibration.as_deref())?,
                bias_seconds,
                use_mag: !no_mag,
                ..SimConfig::new(&robot)
            };
            let domain = resolve_domain(cli.domain.as_deref());
            let ipc = Ipc::open("imu", &domain)
                .with_context(|| format!("cannot join domain `{domain}`"))?;
            match clock {
                ClockMode::Real => run_sim(&ipc, config),
                ClockMode::Sim => run_sim_clocked(&ipc, config),
            }
        }
        Command::Calibrate {
            bus,
            output,
            seconds,
            sweep_seconds,
        } => {
            let driver = open_driver(&bus)?;
            calibrate(&bus, driver, &output, seconds, sweep_seconds)
        }
    }
}

fn load_robot(path: Option<&Path>) -> anyhow::Result<RobotDescription> {
    Ok(RobotDescription::from_arg(path)?)
}

/// The `sim` source: raw samples, and a deadline when they are late, into [`SimSource`], its
/// samples out on `hexapod/imu/sample`.
fn run_sim(ipc: &Ipc, config: SimConfig) -> anyhow::Result<()> {
    let raw = ipc
        .subscriber::<ImuRaw>(services::SIM_IMU_RAW)
        .with_context(|| format!("cannot subscribe to `{}`", services::SIM_IMU_RAW))?;
    let mut samples = ipc
        .publisher::<ImuSample>(services::IMU_SAMPLE)
        .with_context(|| format!("cannot publish on `{}`", services::IMU_SAMPLE))?;
    let waitset = ipc.waitset()?;
    // The source's tick only matters once the raw samples are late (its waiting and stale
    // rules): a deadline on the raw listener, half a period past the next sample's time, gives
    // it then, and while samples flow the process wakes once per sample instead of twice.
    // While they have stopped the deadline fires every 1.5 periods, and so come the FAULT
    // samples.
    let on_raw = waitset
        .attach_deadline(
            raw.listener(),
            Duration::from_secs_f64(1.5 / config.rate_hz),
        )
        .context("cannot attach the raw sample listener")?;
    eprintln!(
        "[imu] sim: {} -> {}, {} Hz, magnetometer {}, mount rpy {:?} deg, domain `{}`; gyro bias \
         over the first {:.1} s",
        services::SIM_IMU_RAW,
        services::IMU_SAMPLE,
        config.rate_hz,
        if config.use_mag { "on" } else { "off" },
        config.mount_rpy_deg,
        ipc.domain(),
        config.bias_seconds
    );
    let mut source = SimSource::new(config, monotonic_ns());
    let mut emit = |out: hexapod_imu::sim::SimOutput, ipc: &Ipc| {
        if let Some((sample, origin)) = out.sample
            && let Err(e) = samples.publish(sample, origin)
        {
            ipc.fault(&format!("cannot publish: {e}"));
        }
        match out.notice {
            None => {}
            Some(SimNotice::FirstSample) => eprintln!("[imu] raw samples arrive"),
            Some(SimNotice::Calibrated { roll_pitch_rad: [r, p] }) => eprintln!(
                "[imu] gyro bias known; roll {:+.2} pitch {:+.2} deg",
                r.to_degrees(),
                p.to_degrees()
            ),
            Some(SimNotice::NothingYet { waited_s }) => ipc.fault(&format!(
                "no raw sample on `{}` for {waited_s:.1} s: is hexapod-sim-plant running in this domain?",
                services::SIM_IMU_RAW
            )),
            Some(SimNotice::Stopped { silent_s }) => ipc.fault(&format!(
                "raw samples stopped ({silent_s:.2} s without one): publishing FAULT samples"
            )),
            Some(SimNotice::Resumed { silent_s }) => {
                eprintln!("[imu] raw samples back after {silent_s:.2} s")
            }
        }
    };
    ipc.run(&waitset, |id| {
        // A missed deadline reads the samples too: a listener iceoryx2 left deaf
        // (hexapod_types::ipc::Woken) would otherwise make every sample a fault for good; the
        // read clears it.
        let missed = id.has_missed_deadline(&on_raw);
        if missed || id.has_event_from(&on_raw) {
            let now = monotonic_ns();
            let mut outs = Vec::new();
            if let Err(e) = raw.drain(|r| outs.push(source.on_raw(&r, now))) {
                ipc.fault(&format!("cannot receive raw samples: {e}"));
            }
            if missed && outs.is_empty() {
                outs.push(source.on_tick(monotonic_ns()));
            }
            for out in outs {
                emit(out, ipc);
            }
        }
        CallbackProgression::Continue
    })?;
    eprintln!("[imu] stopped");
    Ok(())
}

/// The `sim` source in simulated time: at each INPUT phase the raw readings the plant published
/// after its last step, each at its own read time (their origin stamp: simulated time), as the
/// in-process harness fuses them; then the answer. No stale rule runs: in lockstep a reading
/// cannot be late.
fn run_sim_clocked(ipc: &Ipc, config: SimConfig) -> anyhow::Result<()> {
    let raw = ipc
        .polled_subscriber::<ImuRaw>(services::SIM_IMU_RAW)
        .with_context(|| format!("cannot subscribe to `{}`", services::SIM_IMU_RAW))?;
    let mut samples = ipc
        .publisher::<ImuSample>(services::IMU_SAMPLE)
        .with_context(|| format!("cannot publish on `{}`", services::IMU_SAMPLE))?;
    let follower = ClockFollower::new(ipc, clock_phase::bit(clock_phase::INPUT))
        .context("cannot follow the simulated clock")?;
    let waitset = ipc.waitset()?;
    let on_clock = hexapod_types::ipc::Woken::attach(&waitset, follower.listener())
        .context("cannot attach the clock")?;
    eprintln!(
        "[imu] sim in simulated time: {} -> {}, {} Hz, domain `{}`",
        services::SIM_IMU_RAW,
        services::IMU_SAMPLE,
        config.rate_hz,
        ipc.domain()
    );
    let mut source = SimSource::new(config, hexapod_types::time::SIM_EPOCH_NS);
    ipc.run(&waitset, |id| {
        if !on_clock.is(id) {
            return CallbackProgression::Continue;
        }
        let Some(c) = follower.next(ipc) else {
            return CallbackProgression::Continue;
        };
        let mut outs = Vec::new();
        if let Err(e) = raw.drain(|r| outs.push(source.on_raw(&r, r.header.origin_ns))) {
            ipc.fault(&format!("cannot receive raw samples: {e}"));
        }
        for out in outs {
            if let Some((sample, origin)) = out.sample
                && let Err(e) = samples.publish(sample, origin)
            {
                ipc.fault(&format!("cannot publish: {e}"));
            }
        }
        follower.answer(ipc, &c, 0);
        CallbackProgression::Continue
    })?;
    eprintln!("[imu] stopped");
    Ok(())
}

fn open_driver(bus: &BusArgs) -> anyhow::Result<Mpu9150<I2cdev>> {
    let dev = I2cdev::new(&bus.bus).with_context(|| {
        format!(
            "cannot open the I2C bus `{}` (check --bus: the BeagleBone's I2C2 is /dev/i2c-2, \
             /dev/i2c-1 on 3.8 kernels; `ls /dev/i2c-*` lists them; the user needs the `i2c` group)",
            bus.bus.display()
        )
    })?;
    let config = Config {
        sample_rate_hz: bus.rate,
        magnetometer: !bus.no_mag,
        ..Config::default()
    };
    Ok(Mpu9150::new(dev, bus.address, config))
}

fn nack_help(bus: &BusArgs) -> String {
    let n = bus
        .bus
        .to_string_lossy()
        .rsplit('-')
        .next()
        .unwrap_or("2")
        .to_string();
    format!(
        "nothing answers at {:#04x} on {}: check --address (0x68 with AD0 low, 0x69 with AD0 high) \
         and the wiring; `i2cdetect -y -r {n}` lists what answers",
        bus.address,
        bus.bus.display()
    )
}

fn run(
    ipc: &Ipc,
    bus: &BusArgs,
    driver: Mpu9150<I2cdev>,
    calibration: Calibration,
    robot: &RobotDescription,
    bias_seconds: f64,
) -> anyhow::Result<()> {
    let rate = f64::from(bus.rate);
    let bias_samples = (bias_seconds.clamp(0.1, 60.0) * rate) as usize;
    let mut supervisor = Supervisor::new(driver);
    let mut pipeline = Pipeline::new(rate, calibration, robot.imu.mount_rpy_deg, bias_samples);
    let mut samples = ipc.publisher::<ImuSample>(services::IMU_SAMPLE)?;
    let waitset = ipc.waitset()?;
    let tick = waitset
        .attach_interval(Duration::from_secs_f64(1.0 / rate))
        .map_err(|e| anyhow::anyhow!("cannot attach the sample interval: {e:?}"))?;
    eprintln!(
        "[imu] MPU-9150 at {:#04x} on {}, {} Hz, magnetometer {}, mount rpy {:?} deg, domain `{}`; \
         keep the robot still for {bias_seconds:.1} s (gyro bias)",
        bus.address,
        bus.bus.display(),
        bus.rate,
        if bus.no_mag { "off" } else { "on" },
        robot.imu.mount_rpy_deg,
        ipc.domain()
    );
    let mut last_notice = String::new();
    let mut repeats = 0u64;
    let mut was_calibrated = false;
    ipc.run(&waitset, |id| {
        if !id.has_event_from(&tick) {
            return CallbackProgression::Continue;
        }
        // Stamped at the read: the origin of everything this sample causes.
        let read_ns = monotonic_ns();
        let reading = supervisor.tick();
        let sample = pipeline.process(&reading.raw, reading.mag_ut, reading.fresh, reading.status);
        if let Err(e) = samples.publish(sample, read_ns) {
            ipc.fault(&format!("cannot publish: {e}"));
        }
        if let Some(n) = reading.notice {
            let text = match &n {
                Notice::Initialised => "sensor initialised".to_string(),
                Notice::InitFailed { text, nack: true } => format!("{text}; {}", nack_help(bus)),
                Notice::InitFailed { text, nack: false } => {
                    format!("initialisation failed: {text}; retrying every second")
                }
                Notice::ReadFailed(t) => format!("read failed after a retry: {t}"),
                Notice::Reinitialising(t) => format!("initialising the sensor again: {t}"),
            };
            // The same failure every second is one message, with a count when it changes.
            if text != last_notice {
                if repeats > 0 {
                    eprintln!("[imu] (previous message repeated {repeats} times)");
                }
                if n == Notice::Initialised {
                    eprintln!("[imu] {text}");
                } else {
                    ipc.fault(&text);
                }
                last_notice = text;
                repeats = 0;
            } else {
                repeats += 1;
            }
        }
        if !was_calibrated && pipeline.calibrated() {
            was_calibrated = true;
            eprintln!(
                "[imu] gyro bias known; roll {:+.2} pitch {:+.2} deg",
                sample.rpy_rad[0].to_degrees(),
                sample.rpy_rad[1].to_degrees()
            );
        }
        debug_assert!(sample.status != imu_status::CALIBRATING || !pipeline.calibrated());
        CallbackProgression::Continue
    })?;
    eprintln!("[imu] stopped");
    Ok(())
}

/// Reads `n` samples at the sample rate from a WaitSet interval; `f` gets each good one.
fn record(
    driver: &mut Mpu9150<I2cdev>,
    rate: u16,
    n: usize,
    mut f: impl FnMut(&hexapod_imu::mpu9150::RawSample, Option<[f64; 3]>),
) -> anyhow::Result<usize> {
    let waitset = WaitSetBuilder::new()
        .create::<Svc>()
        .map_err(|e| anyhow::anyhow!("cannot create a WaitSet: {e:?}"))?;
    let tick = waitset
        .attach_interval(Duration::from_secs_f64(1.0 / f64::from(rate)))
        .map_err(|e| anyhow::anyhow!("cannot attach the interval: {e:?}"))?;
    let (mut ticks, mut good) = (0usize, 0usize);
    waitset
        .wait_and_process(|id| {
            if id.has_event_from(&tick) {
                ticks += 1;
                if let Ok(s) = driver.read() {
                    let mag = driver.read_mag().ok().flatten();
                    f(&s, mag);
                    good += 1;
                }
            }
            if ticks >= n {
                CallbackProgression::Stop
            } else {
                CallbackProgression::Continue
            }
        })
        .map_err(|e| anyhow::anyhow!("interrupted: {e:?}"))?;
    Ok(good)
}

fn calibrate(
    bus: &BusArgs,
    mut driver: Mpu9150<I2cdev>,
    output: &Path,
    seconds: f64,
    sweep_seconds: f64,
) -> anyhow::Result<()> {
    driver.init().map_err(|e| {
        let nack =
            matches!(&e, hexapod_imu::mpu9150::Error::I2c(_)) && hexapod_imu::pipeline::is_nack(&e);
        if nack {
            anyhow::anyhow!("{e}; {}", nack_help(bus))
        } else {
            anyhow::anyhow!("cannot initialise the MPU-9150: {e}")
        }
    })?;
    let n = (seconds.clamp(0.5, 30.0) * f64::from(bus.rate)) as usize;
    let mut collector = Collector::new();
    let stdin = std::io::stdin();
    for (i, name) in ORIENTATIONS.iter().enumerate() {
        eprintln!(
            "[{}/6] hold the sensor still with {name}, then press Enter",
            i + 1
        );
        let mut line = String::new();
        stdin
            .lock()
            .read_line(&mut line)
            .context("cannot read the terminal")?;
        let mut sum = [0.0; 3];
        let good = record(&mut driver, bus.rate, n, |s, mag| {
            for (acc, v) in sum.iter_mut().zip(s.accel_m_s2) {
                *acc += v;
            }
            if let Some(m) = mag {
                collector.push_mag(m);
            }
        })?;
        if good == 0 {
            anyhow::bail!("no sample could be read in this orientation: check the wiring");
        }
        let mean = sum.map(|v| v / good as f64);
        eprintln!(
            "      mean accel [{:+.3}, {:+.3}, {:+.3}] m/s^2 over {good} samples",
            mean[0], mean[1], mean[2]
        );
        collector.push_accel_mean(mean);
    }
    if sweep_seconds > 0.0 && !bus.no_mag {
        eprintln!(
            "Now turn the sensor slowly through every direction for {sweep_seconds:.0} s (press Enter to start)"
        );
        let mut line = String::new();
        stdin
            .lock()
            .read_line(&mut line)
            .context("cannot read the terminal")?;
        let n = (sweep_seconds.min(120.0) * f64::from(bus.rate)) as usize;
        record(&mut driver, bus.rate, n, |_, mag| {
            if let Some(m) = mag {
                collector.push_mag(m);
            }
        })?;
    }
    let cal = collector.finish()?;
    cal.save(output)?;
    eprintln!("{}", cal.to_toml_string());
    eprintln!(
        "written to {}; use it with `hexapod-imu run --calibration {}`",
        output.display(),
        output.display()
    );
    Ok(())
}
