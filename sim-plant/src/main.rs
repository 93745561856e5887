//! `hexapod-sim-plant`: the simulated robot as a process. This file only parses arguments, opens
//! services and the pseudo-terminal, keeps real time and moves bytes; the plant and the servos'
//! protocol are in the `hexapod_sim_plant` library.
//!
//! - `hexapod-sim-plant services`: `hexapod/ik/joints` and `hexapod/sim/control` in;
//!   `hexapod/servo/state`, `hexapod/imu/sample` (100 Hz) and `hexapod/sim/truth` out. Replaces
//!   servo-bus and imu in a process set.
//! - `hexapod-sim-plant wire --pty PATH`: 18 AX-12A on a pseudo-terminal (PATH becomes a symlink
//!   to its slave side) for servo-bus or any Dynamixel tool; `hexapod/sim/control` in,
//!   `hexapod/imu/sample` and `hexapod/sim/truth` out.

use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand};
use hexapod_sim_plant::wire::{Wire, WireConfig};
use hexapod_sim_plant::{Plant, PlantConfig};
use hexapod_types::ipc::{Ipc, resolve_domain};
use hexapod_types::time::monotonic_ns;
use hexapod_types::{
    BodyTruth, ImuSample, JointTargets, RobotDescription, ServoStates, SimControl, services,
};
use iceoryx2::prelude::CallbackProgression;

/// The simulated PhantomX: servos, body, floor and IMU.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// On services: joint targets in; servo states, IMU samples and ground truth out.
    Services(ServicesArgs),
    /// On the wire: 18 AX-12A (Dynamixel Protocol 1.0) on a pseudo-terminal; IMU and truth out.
    Wire(WireArgs),
}

#[derive(Debug, Args)]
struct Common {
    /// The process set's domain (iceoryx2 prefix).
    #[arg(long, env = "HEXAPOD_DOMAIN")]
    domain: Option<String>,
    /// Robot description TOML (default: the built-in PhantomX Mark II).
    #[arg(long, value_name = "FILE")]
    robot: Option<PathBuf>,
    /// Floor roll at start, degrees (positive: left side up).
    #[arg(
        long,
        default_value_t = 0.0,
        allow_negative_numbers = true,
        value_name = "DEG"
    )]
    floor_roll_deg: f64,
    /// Floor pitch at start, degrees (positive: front down).
    #[arg(
        long,
        default_value_t = 0.0,
        allow_negative_numbers = true,
        value_name = "DEG"
    )]
    floor_pitch_deg: f64,
    /// Seed of the sensor noise (the same seed, the same noise).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Exact IMU values: no noise, bias or drift.
    #[arg(long)]
    no_noise: bool,
    /// How often the plant is stepped and its outputs published, Hz.
    #[arg(long, default_value_t = 100.0, value_name = "HZ")]
    rate_hz: f64,
}

#[derive(Debug, Args)]
struct ServicesArgs {
    #[command(flatten)]
    common: Common,
}

#[derive(Debug, Args)]
struct WireArgs {
    #[command(flatten)]
    common: Common,
    /// Where to put the symlink to the pseudo-terminal's slave side (open this as the serial port).
    #[arg(long, value_name = "PATH")]
    pty: PathBuf,
    /// Answer as the ArbotiX-M relay (ID 253, SYNC_READ 0x84) in front of the servos.
    #[arg(long)]
    arbotix: bool,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Services(a) => services_face(&a),
        Command::Wire(a) => wire_face(&a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("hexapod-sim-plant: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn build_plant(c: &Common) -> Result<Plant> {
    let desc =
        RobotDescription::load_or_default(c.robot.as_deref()).with_context(|| match &c.robot {
            Some(p) => format!("loading the robot description {}", p.display()),
            None => "loading the built-in robot description".to_string(),
        })?;
    for (name, v) in [
        ("--floor-roll-deg", c.floor_roll_deg),
        ("--floor-pitch-deg", c.floor_pitch_deg),
    ] {
        if !(v.is_finite() && v.abs() < 60.0) {
            bail!("{name} {v}: give an angle between -60 and 60 degrees");
        }
    }
    if !(c.rate_hz.is_finite() && (1.0..=1000.0).contains(&c.rate_hz)) {
        bail!("--rate-hz {}: give a rate between 1 and 1000 Hz", c.rate_hz);
    }
    let mut config = if c.no_noise {
        PlantConfig::without_noise()
    } else {
        PlantConfig::default()
    };
    config.seed = c.seed;
    config.floor_rpy_rad = [
        c.floor_roll_deg.to_radians(),
        c.floor_pitch_deg.to_radians(),
        0.0,
    ];
    Ok(Plant::new(&desc, config))
}

/// Steps the plant up to now in real time (the time since the last call, capped so a stalled
/// process does not run minutes of simulation at once).
struct Clock {
    last_ns: u64,
}

impl Clock {
    fn new() -> Self {
        Self {
            last_ns: monotonic_ns(),
        }
    }

    fn advance(&mut self, plant: &mut Plant) {
        let now = monotonic_ns();
        let dt = now.saturating_sub(self.last_ns) as f64 * 1e-9;
        self.last_ns = now;
        plant.step(dt.min(1.0));
    }
}

/// What both faces publish about the world: ground truth every tick, and an IMU sample for
/// each model sample the plant ran since the last one (a wake-up that ran none repeats nothing).
struct WorldOut {
    imu_pub: hexapod_types::ipc::Publisher<ImuSample>,
    truth_pub: hexapod_types::ipc::Publisher<BodyTruth>,
    last_imu_s: f64,
}

impl WorldOut {
    fn open(ipc: &Ipc) -> Result<Self> {
        Ok(Self {
            imu_pub: ipc
                .publisher::<ImuSample>(services::IMU_SAMPLE)
                .context("opening the IMU publisher")?,
            truth_pub: ipc
                .publisher::<BodyTruth>(services::SIM_TRUTH)
                .context("opening the truth publisher")?,
            last_imu_s: -1.0,
        })
    }

    /// The IMU sample due this tick, if the plant has run a model sample since the last one.
    fn due_imu(&mut self, plant: &Plant) -> Option<ImuSample> {
        let fresh = plant.sim_time_s() > self.last_imu_s;
        self.last_imu_s = plant.sim_time_s();
        fresh.then(|| plant.imu_sample())
    }

    fn publish(
        &mut self,
        truth: BodyTruth,
        imu: Option<ImuSample>,
        origin: u64,
    ) -> Result<(), hexapod_types::ipc::IpcError> {
        self.truth_pub.publish(truth, origin)?;
        if let Some(imu) = imu {
            self.imu_pub.publish(imu, origin)?;
        }
        Ok(())
    }
}

fn services_face(args: &ServicesArgs) -> Result<()> {
    let c = &args.common;
    let mut plant = build_plant(c)?;
    let domain = resolve_domain(c.domain.as_deref());
    let ipc = Ipc::open("sim-plant", &domain).context("opening the IPC node")?;
    let joints = ipc
        .subscriber::<JointTargets>(services::IK_JOINTS)
        .context("subscribing to the joint targets")?;
    let control = ipc
        .subscriber::<SimControl>(services::SIM_CONTROL)
        .context("subscribing to the sim control")?;
    let mut servo_pub = ipc
        .publisher::<ServoStates>(services::SERVO_STATE)
        .context("opening the servo state publisher")?;
    let mut world = WorldOut::open(&ipc)?;
    let waitset = ipc.waitset().context("creating the WaitSet")?;
    let on_joints = waitset
        .attach_notification(joints.listener())
        .context("attaching the joint targets listener")?;
    let on_control = waitset
        .attach_notification(control.listener())
        .context("attaching the sim control listener")?;
    let tick = waitset
        .attach_interval(Duration::from_secs_f64(1.0 / c.rate_hz))
        .context("attaching the step interval")?;
    eprintln!(
        "[sim-plant] services, domain `{domain}`, robot `{}`, floor roll {} pitch {} deg, {} Hz",
        plant.description().name,
        c.floor_roll_deg,
        c.floor_pitch_deg,
        c.rate_hz
    );
    let mut clock = Clock::new();
    let mut watch = Watch::default();
    let shutdown = ipc
        .run(&waitset, |id| {
            if id.has_event_from(&on_joints) {
                // the plant follows the newest goals; older ones in the same wake-up are superseded
                match joints.latest() {
                    Ok(Some(t)) => {
                        clock.advance(&mut plant);
                        plant.apply_joint_targets(&t);
                    }
                    Ok(None) => {}
                    Err(e) => ipc.fault(&format!("receive joints: {e}")),
                }
            }
            if id.has_event_from(&on_control) {
                clock.advance(&mut plant);
                if let Err(e) = control.drain(|c| plant.control(&c)) {
                    ipc.fault(&format!("receive control: {e}"));
                }
            }
            if id.has_event_from(&tick) {
                clock.advance(&mut plant);
                watch.check(&plant, |text| ipc.fault(text));
                let origin = plant.origin_ns();
                let imu = world.due_imu(&plant);
                let published = servo_pub
                    .publish(plant.servo_states(), origin)
                    .and_then(|_| world.publish(plant.truth(), imu, origin));
                if let Err(e) = published {
                    ipc.fault(&format!("publish: {e}"));
                }
            }
            CallbackProgression::Continue
        })
        .context("running the plant loop")?;
    eprintln!("[sim-plant] stopped ({shutdown:?})");
    Ok(())
}

/// Turns the plant's events into faults a person reads: a servo overloading, the robot falling.
#[derive(Debug, Default)]
struct Watch {
    overloaded: [bool; hexapod_types::JOINTS],
    fallen: bool,
}

impl Watch {
    fn check(&mut self, plant: &Plant, mut fault: impl FnMut(&str)) {
        let states = plant.servo_states();
        for (i, was) in self.overloaded.iter_mut().enumerate() {
            let now = states.error_bits[i] & hexapod_types::servo_error::OVERLOAD != 0;
            if now && !*was {
                fault(&format!(
                    "{} overload: limp until torque is enabled",
                    plant.description().joint_label(i)
                ));
            }
            *was = now;
        }
        let fallen = plant.truth().fallen != 0;
        if fallen && !self.fallen {
            fault("the robot fell (send RESET on hexapod/sim/control)");
        }
        self.fallen = fallen;
    }
}

/// The plant, its bus and its clock, shared by the serial thread and the publishing loop.
struct Shared {
    plant: Plant,
    wire: Wire,
    clock: Clock,
}

fn lock(shared: &Mutex<Shared>) -> MutexGuard<'_, Shared> {
    // a panicking holder cannot leave the plant half-stepped in a way that matters more than
    // stopping the simulation would: keep serving
    shared
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Replaces `link` by a symlink to `target`; refuses to replace anything but a symlink.
fn make_link(link: &Path, target: &Path) -> Result<()> {
    match std::fs::symlink_metadata(link) {
        Ok(m) if m.file_type().is_symlink() => std::fs::remove_file(link)
            .with_context(|| format!("removing the old symlink {}", link.display()))?,
        Ok(_) => bail!(
            "{} exists and is not a symlink: choose another --pty path",
            link.display()
        ),
        Err(_) => {}
    }
    std::os::unix::fs::symlink(target, link).with_context(|| {
        format!(
            "creating the symlink {} -> {}",
            link.display(),
            target.display()
        )
    })
}

fn serve_serial(
    mut master: serialport::TTYPort,
    shared: Arc<Mutex<Shared>>,
    stop: Arc<AtomicBool>,
) -> Result<()> {
    let mut buf = [0u8; 512];
    let start = std::time::Instant::now();
    while !stop.load(Ordering::Relaxed) {
        let n = match master.read(&mut buf) {
            Ok(0) => continue,
            Ok(n) => n,
            Err(e) if e.kind() == std::io::ErrorKind::TimedOut => continue,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            // EIO: no process has the slave open right now (we keep one open, so only briefly)
            Err(e) if e.raw_os_error() == Some(5) => {
                std::thread::sleep(Duration::from_millis(5));
                continue;
            }
            Err(e) => return Err(e).context("reading the pseudo-terminal"),
        };
        let replies = {
            let mut s = lock(&shared);
            let Shared { plant, wire, clock } = &mut *s;
            clock.advance(plant);
            wire.receive(plant, &buf[..n], start.elapsed().as_secs_f64())
        };
        for r in replies {
            if r.delay_us > 0 {
                std::thread::sleep(Duration::from_micros(u64::from(r.delay_us)));
            }
            master
                .write_all(&r.bytes)
                .context("writing to the pseudo-terminal")?;
        }
    }
    Ok(())
}

fn wire_face(args: &WireArgs) -> Result<()> {
    let c = &args.common;
    let plant = build_plant(c)?;
    let wire = Wire::new(
        &plant,
        WireConfig {
            arbotix: args.arbotix,
            ..WireConfig::default()
        },
    );
    let (mut master, slave) =
        serialport::TTYPort::pair().context("opening a pseudo-terminal pair")?;
    serialport::SerialPort::set_timeout(&mut master, Duration::from_millis(100))
        .context("setting the pseudo-terminal timeout")?;
    let slave_name = serialport::SerialPort::name(&slave)
        .context("the pseudo-terminal's slave has no device name")?;
    make_link(&args.pty, Path::new(&slave_name))?;
    let domain = resolve_domain(c.domain.as_deref());
    let ipc = Ipc::open("sim-plant", &domain).context("opening the IPC node")?;
    let control = ipc
        .subscriber::<SimControl>(services::SIM_CONTROL)
        .context("subscribing to the sim control")?;
    let mut world = WorldOut::open(&ipc)?;
    let waitset = ipc.waitset().context("creating the WaitSet")?;
    let on_control = waitset
        .attach_notification(control.listener())
        .context("attaching the sim control listener")?;
    let tick = waitset
        .attach_interval(Duration::from_secs_f64(1.0 / c.rate_hz))
        .context("attaching the step interval")?;
    let ids = plant.description().servo_ids();
    let shared = Arc::new(Mutex::new(Shared {
        plant,
        wire,
        clock: Clock::new(),
    }));
    let stop = Arc::new(AtomicBool::new(false));
    let serial = {
        let (shared, stop) = (Arc::clone(&shared), Arc::clone(&stop));
        std::thread::Builder::new()
            .name("wire".into())
            .spawn(move || serve_serial(master, shared, stop))
            .context("starting the serial thread")?
    };
    println!("{}", args.pty.display());
    println!(
        "[sim-plant] wire: {} -> {slave_name}, {} AX-12A (IDs {ids:?}){}, domain `{domain}`",
        args.pty.display(),
        ids.len(),
        if args.arbotix {
            ", behind an ArbotiX relay (ID 253)"
        } else {
            ""
        }
    );
    let _ = std::io::stdout().flush();
    let mut watch = Watch::default();
    let result = ipc.run(&waitset, |id| {
        if id.has_event_from(&on_control) {
            let mut s = lock(&shared);
            let Shared { plant, clock, .. } = &mut *s;
            clock.advance(plant);
            if let Err(e) = control.drain(|c| plant.control(&c)) {
                ipc.fault(&format!("receive control: {e}"));
            }
        }
        if id.has_event_from(&tick) {
            let (imu, truth, origin) = {
                let mut s = lock(&shared);
                let Shared { plant, clock, .. } = &mut *s;
                clock.advance(plant);
                watch.check(plant, |text| ipc.fault(text));
                (world.due_imu(plant), plant.truth(), plant.origin_ns())
            };
            if let Err(e) = world.publish(truth, imu, origin) {
                ipc.fault(&format!("publish: {e}"));
            }
        }
        if serial.is_finished() {
            return CallbackProgression::Stop;
        }
        CallbackProgression::Continue
    });
    stop.store(true, Ordering::Relaxed);
    let serial_result = serial
        .join()
        .map_err(|_| anyhow::anyhow!("the serial thread panicked"));
    let _ = std::fs::remove_file(&args.pty);
    drop(slave);
    let shutdown = result.context("running the plant loop")?;
    serial_result??;
    eprintln!("[sim-plant] stopped ({shutdown:?})");
    Ok(())
}
