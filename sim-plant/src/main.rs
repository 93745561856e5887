//! `hexapod-sim-plant`: the simulated robot as a process. This file only parses arguments, opens
//! services and the pseudo-terminal, turns wake-ups into events for the library's
//! `events::SimCore` (which holds the real-time clock and every publishing rule) and publishes
//! what it returns, and moves bytes between the pseudo-terminal and `wire::Wire`.
//!
//! - `hexapod-sim-plant services`: `hexapod/ik/joints` and `hexapod/sim/control` in;
//!   `hexapod/servo/state`, `hexapod/sim/imu_raw` (100 Hz) and `hexapod/sim/truth` out. Replaces
//!   servo-bus in a process set; `hexapod-imu sim` turns the raw readings into IMU samples.
//! - `hexapod-sim-plant wire --pty PATH`: 18 AX-12A on a pseudo-terminal (PATH becomes a symlink
//!   to its slave side) for servo-bus or any Dynamixel tool; `hexapod/sim/control` in,
//!   `hexapod/sim/imu_raw` and `hexapod/sim/truth` out.
//! - `--snapshot FILE` (both faces): the world is written to FILE at ticks that change it (the
//!   core says which), before their outputs are published, and, when FILE holds one at start,
//!   resumed from it (`hexapod_sim_plant::snapshot`).

use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand};
use hexapod_sim_plant::events::{Event, Face, Output, SimCore};
use hexapod_sim_plant::fault::TorqueRecovery;
use hexapod_sim_plant::lockstep::{Lockstep, Stage};
use hexapod_sim_plant::wire::{Wire, WireConfig};
use hexapod_sim_plant::{Plant, PlantConfig, Snapshot, SnapshotFile};
use hexapod_types::clock::ClockMode;
use hexapod_types::ipc::{Ipc, Publisher, resolve_domain};
use hexapod_types::time::monotonic_ns;
use hexapod_types::{
    BodyTruth, ClockAck, ImuRaw, JointTargets, RobotDescription, ServoStates, SimClock, SimControl,
    services,
};
use iceoryx2::prelude::CallbackProgression;

/// What `hexapod/sim/control` does, for `--help`.
const SIM_CONTROL_HELP: &str = "\
hexapod/sim/control (SimControl, both faces; a scenario's events send these):
  floor_step (1)   the floor's roll and pitch set at once
  floor_ramp (2)   the floor moved to them over duration_s
  reset (3)        back at the origin, standing, level floor, every servo healthy
  servo_fault (4)  the servo with Dynamixel ID servo_id (1..=18) broken or healed, by fault:
                     0 none      heal: answers again, normal 35 C, bits clear; torque back at
                                 once on services, on the wire when torque enable is written 1
                     1 silent    answers nothing (no status packet, not even to PING), takes
                                 no write, holds its last goal; services: online 0, readings
                                 frozen
                     2 overload  overload bit (0x20) in its status and error_bits, torque off
                                 (alarm shutdown): the joint goes limp under the body
                     3 overheat  present temperature 75 C (limit 70), overheating bit (0x04),
                                 torque off
                   An unknown ID or fault code is reported as a fault and ignored.";

/// The simulated PhantomX: servos, body, floor and IMU.
#[derive(Debug, Parser)]
#[command(version, about, after_help = SIM_CONTROL_HELP)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// On services: joint targets in; servo states, raw IMU readings and ground truth out.
    #[command(after_help = SIM_CONTROL_HELP)]
    Services(ServicesArgs),
    /// On the wire: 18 AX-12A (Dynamixel Protocol 1.0) on a pseudo-terminal; raw IMU and truth out.
    #[command(after_help = SIM_CONTROL_HELP)]
    Wire(WireArgs),
}

#[derive(Debug, Clone, Args)]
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
    /// Keep the world in FILE (written atomically after every publish tick that changed it) and
    /// resume it from there at start: a restarted plant goes on where it was killed, the time it
    /// was down not simulated. A missing FILE is a fresh start; an unreadable one, or one of
    /// another robot or configuration, is reported and the world starts fresh.
    #[arg(long, value_name = "FILE")]
    snapshot: Option<PathBuf>,
}

#[derive(Debug, Args)]
struct ServicesArgs {
    #[command(flatten)]
    common: Common,
    #[command(flatten)]
    clock: ClockArgs,
}

/// Simulated time (both faces).
#[derive(Debug, Clone, Args)]
struct ClockArgs {
    /// real: the plant keeps pace with the wall clock. sim: it owns the set's simulated clock
    /// (`hexapod/sim/clock`) and steps the world one control period at a time, once every
    /// follower has answered, as fast as they allow (hexapod_types::clock). The snapshot is
    /// not kept in sim time.
    #[arg(
        long,
        env = "HEXAPOD_CLOCK",
        default_value = "real",
        value_name = "real|sim"
    )]
    clock: ClockMode,
    /// In sim time, the processes (iceoryx2 node names) to wait for at every tick, comma
    /// separated: those the set runs with `--clock sim` (on the wire face add `servo-bus`).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "remote,imu,gait,recorder",
        value_name = "NAMES"
    )]
    followers: Vec<String>,
    /// The gait's control rate, Hz, 20 to 1000: the joint targets' period, which the servos'
    /// speed limit allows two of between targets; in sim time also the period the world is
    /// stepped by.
    #[arg(long, default_value_t = 50.0, value_name = "HZ")]
    control_rate: f64,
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
    #[command(flatten)]
    clock: ClockArgs,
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

/// How the world started: fresh, resumed from the snapshot, or fresh because the snapshot was
/// refused (the fault to report once the process is on its domain).
enum Start {
    Fresh,
    Resumed,
    Reset(String),
}

impl Start {
    fn word(&self) -> &'static str {
        match self {
            Self::Fresh => "fresh",
            Self::Resumed => "resumed",
            Self::Reset(_) => "reset",
        }
    }
}

fn build_plant(c: &Common) -> Result<(Plant, Start)> {
    let desc = RobotDescription::from_arg(c.robot.as_deref())?;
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
    let Some(path) = &c.snapshot else {
        return Ok((Plant::new(&desc, config), Start::Fresh));
    };
    let file = SnapshotFile::new(path);
    let resumed = file.load().and_then(|s| {
        s.map(|s| Plant::resume(&desc, config.clone(), &s))
            .transpose()
    });
    Ok(match resumed {
        // the run's first start
        Ok(None) => (Plant::new(&desc, config), Start::Fresh),
        Ok(Some(plant)) => {
            // The world was frozen while no process ran it: the outage's wall time is not
            // simulated, the sim time goes on from the snapshot's.
            eprintln!(
                "[sim-plant] resuming the world of {} at sim time {:.3} s (the time it was \
                 down is not simulated)",
                path.display(),
                plant.sim_time_s()
            );
            (plant, Start::Resumed)
        }
        Err(e) => {
            // put aside for a person to look at: the fresh world overwrites FILE at once
            let mut aside = path.clone().into_os_string();
            aside.push(".refused");
            let aside = PathBuf::from(aside);
            let kept = match std::fs::rename(path, &aside) {
                Ok(()) => format!(", kept as {}", aside.display()),
                Err(_) => String::new(),
            };
            (
                Plant::new(&desc, config),
                Start::Reset(format!(
                    "snapshot {} refused ({e}{kept}): world reset",
                    path.display()
                )),
            )
        }
    })
}

/// Writes the core's snapshots, before the outputs of the same tick are published: whatever a
/// reader saw of the world, the file holds that or later, so a plant killed at any moment
/// resumes no earlier than the last truth it published (with the writes on a thread of their
/// own, a loaded host let the file fall periods behind, and the resumed body stepped back by
/// more than a sample's motion). A failure (a full disk, a removed folder) is reported when it
/// starts and when it clears, not every tick.
struct Keeper {
    file: SnapshotFile,
    failing: bool,
}

impl Keeper {
    fn start(path: &Path) -> Result<Self> {
        Ok(Self {
            file: SnapshotFile::new(path),
            failing: false,
        })
    }

    fn keep(&mut self, ipc: &Ipc, snapshot: &Snapshot) {
        let result = self.file.store(snapshot);
        if result.is_err() == self.failing {
            return;
        }
        self.failing = result.is_err();
        match result {
            Err(e) => ipc.fault(&format!(
                "snapshot: {e} (the world is not kept until this clears)"
            )),
            Ok(()) => eprintln!(
                "[sim-plant] snapshot {} written again",
                self.file.path().display()
            ),
        }
    }
}

/// Reports how the world started, once on the domain; keeps snapshots from now on if asked.
fn started(ipc: &Ipc, start: &Start, c: &Common, core: &mut SimCore) -> Result<Option<Keeper>> {
    if let Start::Reset(fault) = start {
        ipc.fault(fault);
    }
    let Some(path) = c.snapshot.as_ref() else {
        return Ok(None);
    };
    core.keep_snapshots(true);
    Keeper::start(path).map(Some)
}

/// What both faces publish: truth, raw IMU readings and (services face) servo states, in the
/// order the core returns them; its faults reported.
struct Out {
    servo_pub: Option<Publisher<ServoStates>>,
    truth_pub: Publisher<BodyTruth>,
    raw_pub: Publisher<ImuRaw>,
    keeper: Option<Keeper>,
}

impl Out {
    fn open(ipc: &Ipc, face: Face) -> Result<Self> {
        let servo_pub = match face {
            Face::Services => Some(
                ipc.publisher::<ServoStates>(services::SERVO_STATE)
                    .with_context(|| {
                        format!("opening the publisher on `{}`", services::SERVO_STATE)
                    })?,
            ),
            Face::Wire => None,
        };
        Ok(Self {
            servo_pub,
            truth_pub: ipc
                .publisher::<BodyTruth>(services::SIM_TRUTH)
                .with_context(|| format!("opening the publisher on `{}`", services::SIM_TRUTH))?,
            raw_pub: ipc
                .publisher::<ImuRaw>(services::SIM_IMU_RAW)
                .with_context(|| format!("opening the publisher on `{}`", services::SIM_IMU_RAW))?,
            keeper: None,
        })
    }

    fn publish(&mut self, ipc: &Ipc, out: Output) {
        // first the snapshot: it holds the world these outputs show
        if let (Some(k), Some(s)) = (self.keeper.as_mut(), out.snapshot.as_ref()) {
            k.keep(ipc, s);
        }
        for f in &out.faults {
            ipc.fault(f);
        }
        for n in &out.notes {
            eprintln!("[sim-plant] {n}");
        }
        let mut sent = Ok(());
        if let (Some(p), Some((s, origin))) = (self.servo_pub.as_mut(), out.servo_states) {
            sent = sent.and(p.publish(s, origin).map(drop));
        }
        if let Some((t, origin)) = out.truth {
            sent = sent.and(self.truth_pub.publish(t, origin).map(drop));
        }
        for (raw, origin) in out.imu_raw {
            sent = sent.and(self.raw_pub.publish(raw, origin).map(drop));
        }
        if let Err(e) = sent {
            ipc.fault(&format!("publish: {e}"));
        }
    }
}

fn services_face(args: &ServicesArgs) -> Result<()> {
    if args.clock.clock == ClockMode::Sim {
        return lockstep_face(args);
    }
    let c = &args.common;
    let rate = args.clock.control_rate;
    if !(rate.is_finite() && (20.0..=1000.0).contains(&rate)) {
        bail!("--control-rate {rate}: give the gait's rate, 20 to 1000 Hz");
    }
    let (plant, start) = build_plant(c)?;
    let domain = resolve_domain(c.domain.as_deref());
    let ipc = Ipc::open("sim-plant", &domain)
        .with_context(|| format!("joining the domain `{domain}`"))?;
    let joints = ipc
        .subscriber::<JointTargets>(services::IK_JOINTS)
        .with_context(|| format!("subscribing to `{}`", services::IK_JOINTS))?;
    let control = ipc
        .subscriber::<SimControl>(services::SIM_CONTROL)
        .with_context(|| format!("subscribing to `{}`", services::SIM_CONTROL))?;
    let mut out = Out::open(&ipc, Face::Services)?;
    let waitset = ipc.waitset().context("creating the WaitSet")?;
    let on_joints = hexapod_types::ipc::Woken::attach(&waitset, joints.listener())
        .context("attaching the joint targets listener")?;
    let on_control = hexapod_types::ipc::Woken::attach(&waitset, control.listener())
        .context("attaching the sim control listener")?;
    let tick = waitset
        .attach_interval(Duration::from_secs_f64(1.0 / c.rate_hz))
        .context("attaching the step interval")?;
    eprintln!(
        "[sim-plant] services, domain `{domain}`, robot `{}`, floor roll {} pitch {} deg, {} Hz, \
         world {}",
        plant.description().name,
        c.floor_roll_deg,
        c.floor_pitch_deg,
        c.rate_hz,
        start.word()
    );
    let mut core = SimCore::new(plant, Face::Services, monotonic_ns());
    core.set_targets_period(1.0 / rate);
    out.keeper = started(&ipc, &start, c, &mut core)?;
    let shutdown = ipc
        .run(&waitset, |id| {
            if on_joints.is(id) {
                // the newest goals of a wake-up supersede older ones
                match joints.latest() {
                    Ok(Some(t)) => {
                        out.publish(&ipc, core.handle(&Event::Joints(t), monotonic_ns()))
                    }
                    Ok(None) => {}
                    Err(e) => ipc.fault(&format!("receive joints: {e}")),
                }
            }
            if on_control.is(id) {
                let mut events = Vec::new();
                if let Err(e) = control.drain(|c| events.push(Event::Control(c))) {
                    ipc.fault(&format!("receive control: {e}"));
                }
                for e in &events {
                    out.publish(&ipc, core.handle(e, monotonic_ns()));
                }
            }
            if id.has_event_from(&tick) {
                out.publish(&ipc, core.handle(&Event::Tick, monotonic_ns()));
            }
            CallbackProgression::Continue
        })
        .context("running the plant loop")?;
    eprintln!("[sim-plant] stopped ({shutdown:?})");
    Ok(())
}

/// The services face in simulated time: the plant's own core, the joint targets from the ik.
fn lockstep_face(args: &ServicesArgs) -> Result<()> {
    let c = Common {
        snapshot: None,
        ..args.common.clone()
    };
    let k = &args.clock;
    let lockstep = Lockstep::new(k.followers.iter().cloned(), k.control_rate)
        .context("--followers / --control-rate")?;
    let (plant, _) = build_plant(&c)?;
    let domain = resolve_domain(c.domain.as_deref());
    let ipc = Ipc::open("sim-plant", &domain)
        .with_context(|| format!("joining the domain `{domain}`"))?;
    eprintln!(
        "[sim-plant] services in sim time, domain `{domain}`, robot `{}`, control at {} Hz, \
         followers {}",
        plant.description().name,
        k.control_rate,
        k.followers.join(",")
    );
    let mut core = SimCore::new(plant, Face::Services, lockstep.now_ns());
    core.set_targets_period(lockstep.period_s());
    let core = std::cell::RefCell::new(core);
    let out = Out::open(&ipc, Face::Services)?;
    run_lockstep(&ipc, lockstep, &k.followers, &core, out, true, || false)
}

/// How the lockstep loop reaches the core: the services face owns it, the wire face shares it
/// with its serial thread.
trait CoreAccess {
    fn with<R>(&self, f: impl FnOnce(&mut SimCore) -> R) -> R;
}

impl CoreAccess for std::cell::RefCell<SimCore> {
    fn with<R>(&self, f: impl FnOnce(&mut SimCore) -> R) -> R {
        f(&mut self.borrow_mut())
    }
}

impl CoreAccess for Mutex<Shared> {
    fn with<R>(&self, f: impl FnOnce(&mut SimCore) -> R) -> R {
        f(&mut lock(self).core)
    }
}

/// The lockstep loop of both faces (the stages' rules are `hexapod_sim_plant::lockstep`'s, the
/// order of each tick `hexapod_types::clock`'s). `apply_joints`: the services face applies the
/// ik's joint targets itself; on the wire the servo-bus writes them (its BUS phase), and the
/// ik's targets only say which sequence number the bus carries. `done`: the wire face's serial
/// thread ended.
fn run_lockstep(
    ipc: &Ipc,
    mut lockstep: Lockstep,
    followers: &[String],
    core: &impl CoreAccess,
    mut out: Out,
    apply_joints: bool,
    done: impl Fn() -> bool,
) -> Result<()> {
    let joints = ipc
        .subscriber::<JointTargets>(services::IK_JOINTS)
        .with_context(|| format!("subscribing to `{}`", services::IK_JOINTS))?;
    let control = ipc
        .polled_subscriber::<SimControl>(services::SIM_CONTROL)
        .with_context(|| format!("subscribing to `{}`", services::SIM_CONTROL))?;
    let mut acks = Vec::new();
    for f in followers {
        let service = format!("{}{f}", services::SIM_ACK_PREFIX);
        let sub = ipc
            .subscriber::<ClockAck>(&service)
            .with_context(|| format!("subscribing to `{service}`"))?;
        acks.push((f.clone(), sub));
    }
    let mut clock = ipc
        .publisher::<SimClock>(services::SIM_CLOCK)
        .with_context(|| format!("publishing `{}`", services::SIM_CLOCK))?;
    let waitset = ipc.waitset().context("creating the WaitSet")?;
    let on_joints = waitset
        .attach_notification(joints.listener())
        .context("attaching the joint targets listener")?;
    let mut on_acks = Vec::new();
    for (_, a) in &acks {
        on_acks.push(
            waitset
                .attach_notification(a.listener())
                .context("attaching a follower's listener")?,
        );
    }
    // Again every 200 ms of wall time while a stage waits: a follower that started (or
    // restarted) after the clock was published gets it, and a stall is said.
    let repeat = waitset
        .attach_interval(Duration::from_millis(200))
        .context("attaching the repeat interval")?;
    hexapod_types::time::set_sim_now(lockstep.now_ns());
    let mut latest_joints: Option<JointTargets> = None;
    let mut first_tick: Option<std::time::Instant> = None;
    let mut stalled_since: Option<std::time::Instant> = None;
    let mut told_stall = false;
    let mut send_clock = |ipc: &Ipc, l: &Lockstep| {
        if let Err(e) = clock.publish(l.clock(), 0) {
            ipc.fault(&format!("publish the clock: {e}"));
        }
    };
    send_clock(ipc, &lockstep);
    let shutdown = ipc
        .run(&waitset, |id| {
            // the repeat reads every answer and the joints too: a listener iceoryx2 left deaf
            // (hexapod_types::ipc::Woken) is read again within 200 ms
            let rearm = id.has_event_from(&repeat);
            for ((name, sub), guard) in acks.iter().zip(&on_acks) {
                if (rearm || id.has_event_from(guard))
                    && let Err(e) = sub.drain(|a| lockstep.on_ack(name, &a))
                {
                    ipc.fault(&format!("receive the answers of {name}: {e}"));
                }
            }
            if (rearm || id.has_event_from(&on_joints))
                && let Err(e) = joints.drain(|j| {
                    lockstep.on_joints(j.header.seq);
                    latest_joints = Some(j);
                })
            {
                ipc.fault(&format!("receive joints: {e}"));
            }
            let mut moved = false;
            while lockstep.complete() {
                moved = true;
                let now = lockstep.now_ns();
                match lockstep.stage() {
                    // the readings of standing up, for the imu's first INPUT
                    Stage::Hello => {
                        first_tick = Some(std::time::Instant::now());
                        let o = core.with(|c| c.handle(&Event::Tick, now));
                        out.publish(
                            ipc,
                            Output {
                                servo_states: None,
                                ..o
                            },
                        );
                    }
                    // the remote's events, then the servo states the gait ticks on
                    Stage::Input => {
                        let mut events = Vec::new();
                        if let Err(e) = control.drain(|c| events.push(Event::Control(c))) {
                            ipc.fault(&format!("receive control: {e}"));
                        }
                        for e in &events {
                            let o = core.with(|c| c.handle(e, now));
                            out.publish(ipc, o);
                        }
                        let o = core.with(|c| c.handle(&Event::Tick, now));
                        out.publish(
                            ipc,
                            Output {
                                truth: None,
                                imu_raw: Vec::new(),
                                ..o
                            },
                        );
                    }
                    // the services face applies the tick's joints; on the wire the bus is next
                    Stage::Control => {
                        if let Some(j) = latest_joints.take()
                            && apply_joints
                        {
                            let o = core.with(|c| c.handle(&Event::Joints(j), now));
                            out.publish(ipc, o);
                        }
                    }
                    // one period of the world, its truth and readings
                    Stage::Bus => {
                        let next = now + lockstep.clock().period_ns;
                        hexapod_types::time::set_sim_now(next);
                        let period_s = lockstep.period_s();
                        let o = core.with(|c| {
                            c.step_exact(period_s, next);
                            c.handle(&Event::Tick, next)
                        });
                        out.publish(
                            ipc,
                            Output {
                                servo_states: None,
                                ..o
                            },
                        );
                    }
                }
                lockstep.advance();
                send_clock(ipc, &lockstep);
            }
            if done() {
                return CallbackProgression::Stop;
            }
            if moved {
                stalled_since = None;
                told_stall = false;
            } else if id.has_event_from(&repeat) {
                let since = *stalled_since.get_or_insert_with(std::time::Instant::now);
                if lockstep.on_stall(since.elapsed().as_secs_f64()) {
                    ipc.fault(&format!(
                        "sim time: no joint targets from the ik for tick {} (restarted?): the \
                         world steps on without them",
                        lockstep.tick()
                    ));
                    // the stage is complete now: the next wake-up (at the latest the next
                    // repeat) goes on
                    stalled_since = None;
                    return CallbackProgression::Continue;
                }
                if since.elapsed() > Duration::from_secs(2) && !told_stall {
                    told_stall = true;
                    ipc.fault(&format!(
                        "sim time waits for {} at tick {}",
                        lockstep.waiting().join(", "),
                        lockstep.tick()
                    ));
                }
                send_clock(ipc, &lockstep);
            }
            CallbackProgression::Continue
        })
        .context("running the plant loop")?;
    // The speed of the set, for hexapod-simtime-bench: simulated time over the wall time from
    // the first tick (every follower there) to the stop.
    let sim_s = (lockstep.now_ns() - hexapod_types::time::SIM_EPOCH_NS) as f64 * 1e-9;
    let wall_s = first_tick.map_or(0.0, |t| t.elapsed().as_secs_f64());
    eprintln!(
        "[sim-plant] stopped ({shutdown:?}) at tick {}: {sim_s:.2} s of simulated time in \
         {wall_s:.3} s of wall time ({:.1} x real time)",
        lockstep.tick(),
        if wall_s > 0.0 { sim_s / wall_s } else { 0.0 }
    );
    Ok(())
}

/// The core and its bus, shared by the serial thread and the publishing loop.
struct Shared {
    core: SimCore,
    wire: Wire,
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

/// Ends the wire face: the serial thread told to stop and joined, the pty's link removed and its
/// slave closed; the thread's own result.
fn end_serial(
    stop: &AtomicBool,
    serial: std::thread::JoinHandle<Result<()>>,
    pty: &Path,
    slave: serialport::TTYPort,
) -> Result<()> {
    stop.store(true, Ordering::Relaxed);
    let joined = serial
        .join()
        .map_err(|_| anyhow::anyhow!("the serial thread panicked"));
    let _ = std::fs::remove_file(pty);
    drop(slave);
    joined?
}

fn serve_serial(
    mut master: serialport::TTYPort,
    shared: Arc<Mutex<Shared>>,
    stop: Arc<AtomicBool>,
    sim: bool,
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
            let Shared { core, wire } = &mut *s;
            // in simulated time the world moves only at the lockstep's steps
            if !sim {
                core.advance(monotonic_ns());
            }
            wire.receive(core.plant_mut(), &buf[..n], start.elapsed().as_secs_f64())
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
    let sim = args.clock.clock == ClockMode::Sim;
    let lockstep = if sim {
        Some(
            Lockstep::new(
                args.clock.followers.iter().cloned(),
                args.clock.control_rate,
            )
            .context("--followers / --control-rate")?,
        )
    } else {
        None
    };
    let mut common = args.common.clone();
    if sim {
        common.snapshot = None;
    }
    let c = &common;
    let (mut plant, start) = build_plant(c)?;
    // on the wire the master (the servo-bus) gives a servo its torque back after a shutdown
    plant.set_torque_recovery(TorqueRecovery::Master);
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
    let ipc = Ipc::open("sim-plant", &domain)
        .with_context(|| format!("joining the domain `{domain}`"))?;
    let control = ipc
        .subscriber::<SimControl>(services::SIM_CONTROL)
        .with_context(|| format!("subscribing to `{}`", services::SIM_CONTROL))?;
    let mut out = Out::open(&ipc, Face::Wire)?;
    let ids = plant.description().servo_ids();
    let t0 = lockstep
        .as_ref()
        .map_or_else(monotonic_ns, Lockstep::now_ns);
    let mut core = SimCore::new(plant, Face::Wire, t0);
    out.keeper = started(&ipc, &start, c, &mut core)?;
    let shared = Arc::new(Mutex::new(Shared { core, wire }));
    let stop = Arc::new(AtomicBool::new(false));
    let serial = {
        let (shared, stop) = (Arc::clone(&shared), Arc::clone(&stop));
        std::thread::Builder::new()
            .name("wire".into())
            .spawn(move || serve_serial(master, shared, stop, sim))
            .context("starting the serial thread")?
    };
    println!("{}", args.pty.display());
    println!(
        "[sim-plant] wire: {} -> {slave_name}, {} AX-12A (IDs {ids:?}){}, domain `{domain}`, \
         world {}",
        args.pty.display(),
        ids.len(),
        if args.arbotix {
            ", behind an ArbotiX relay (ID 253)"
        } else {
            ""
        },
        start.word()
    );
    let _ = std::io::stdout().flush();
    if let Some(lockstep) = lockstep {
        drop(control);
        eprintln!(
            "[sim-plant] wire in sim time, control at {} Hz, followers {}",
            args.clock.control_rate,
            args.clock.followers.join(",")
        );
        let result = run_lockstep(
            &ipc,
            lockstep,
            &args.clock.followers,
            &*shared,
            out,
            false,
            || serial.is_finished(),
        );
        let serial_result = end_serial(&stop, serial, &args.pty, slave);
        result?;
        return serial_result;
    }
    let waitset = ipc.waitset().context("creating the WaitSet")?;
    let on_control = hexapod_types::ipc::Woken::attach(&waitset, control.listener())
        .context("attaching the sim control listener")?;
    let tick = waitset
        .attach_interval(Duration::from_secs_f64(1.0 / c.rate_hz))
        .context("attaching the step interval")?;
    let result = ipc.run(&waitset, |id| {
        if on_control.is(id) {
            let mut events = Vec::new();
            if let Err(e) = control.drain(|c| events.push(Event::Control(c))) {
                ipc.fault(&format!("receive control: {e}"));
            }
            for e in &events {
                let o = lock(&shared).core.handle(e, monotonic_ns());
                out.publish(&ipc, o);
            }
        }
        if id.has_event_from(&tick) {
            // publish outside the lock: the serial thread answers the servo bus meanwhile
            let o = lock(&shared).core.handle(&Event::Tick, monotonic_ns());
            out.publish(&ipc, o);
        }
        if serial.is_finished() {
            return CallbackProgression::Stop;
        }
        CallbackProgression::Continue
    });
    let serial_result = end_serial(&stop, serial, &args.pty, slave);
    let shutdown = result.context("running the plant loop")?;
    serial_result?;
    eprintln!("[sim-plant] stopped ({shutdown:?})");
    Ok(())
}
