//! hexapod-servo-bus: the shell around the library. It only parses arguments, opens the port and
//! the services, turns WaitSet wake-ups into [`Input`]s for the [`ServoCore`], and publishes and
//! prints what it returns; the behaviour lives in the library (`core`, `driver`, `tools`).

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use hexapod_dynamixel as dxl;
use hexapod_servo_bus::core::{Input, Output, Report, ServoCore};
use hexapod_servo_bus::driver::{DriverConfig, GoalSource, HELD_BLOCK_LEN, WATCHDOG};
use hexapod_servo_bus::timing::{self, BusTiming, STATE_BLOCK_LEN};
use hexapod_servo_bus::{Bus, Serial, Transport, tools};
use hexapod_types::clock::{ClockFollower, ClockMode};
use hexapod_types::ipc::{Ipc, resolve_domain};
use hexapod_types::time::SIM_EPOCH_NS;
use hexapod_types::{
    JOINTS, JointTargets, RobotDescription, ServoStates, clock_phase, services, servo_error,
};
use iceoryx2::prelude::CallbackProgression;

/// Dynamixel Protocol 1.0 servo bus for the hexapod: JointTargets in, ServoStates out, plus the
/// tools to find, inspect and configure AX-12A servos.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// How to reach the bus.
#[derive(Debug, clap::Args)]
struct PortArgs {
    /// Serial port: a USB adapter (/dev/ttyUSB0), the BeagleBone UART (/dev/ttyS1), or the pty
    /// printed by `hexapod-sim-plant wire`.
    #[arg(long)]
    port: String,
    /// direct: the servos' TTL bus itself; arbotix: through the ArbotiX-M `ros` relay firmware.
    #[arg(long, value_enum, default_value = "direct")]
    transport: Transport,
    /// Baud rate [default: 1000000 direct, 115200 arbotix].
    #[arg(long)]
    baud: Option<u32>,
    /// How long to wait for an answer, milliseconds [default: 6 direct, 40 arbotix].
    #[arg(long)]
    reply_timeout_ms: Option<u64>,
}

impl PortArgs {
    fn baud(&self) -> u32 {
        self.baud.unwrap_or(self.transport.default_baud())
    }

    fn open(&self) -> Result<Bus<Serial>> {
        let port = Serial::open(&self.port, self.baud())?;
        let mut bus = Bus::new(port, self.transport, self.baud());
        if let Some(ms) = self.reply_timeout_ms {
            bus = bus.with_reply_timeout(Duration::from_millis(ms));
        }
        Ok(bus)
    }
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Drive the 18 servos from hexapod/ik/joints and publish hexapod/servo/state.
    Run {
        #[command(flatten)]
        port: PortArgs,
        /// Robot description TOML [default: the built-in PhantomX Mark II].
        #[arg(long)]
        robot: Option<PathBuf>,
        /// Domain of the process set (default: `default`).
        #[arg(long, env = "HEXAPOD_DOMAIN")]
        domain: Option<String>,
        /// Rate of the joint targets, Hz: sets the bus-time budget per cycle.
        #[arg(long, default_value_t = 50.0)]
        rate: f64,
        /// Return delay register to set (units of 2 us) [default: one byte time on the servo bus].
        #[arg(long)]
        return_delay: Option<u8>,
        /// real: cycle on the joint targets and this machine's clock. sim: follow the
        /// sim-plant's simulated clock (its wire face, hexapod_types::clock): one bus cycle at
        /// each tick's BUS phase, with the tick's joint targets, then the answer.
        #[arg(
            long,
            env = "HEXAPOD_CLOCK",
            default_value = "real",
            value_name = "real|sim"
        )]
        clock: ClockMode,
    },
    /// Ping IDs 0 to 253 and print ID, model, position, voltage and temperature of each servo.
    Scan {
        #[command(flatten)]
        port: PortArgs,
        /// First ID.
        #[arg(long, default_value_t = 0)]
        from: u8,
        /// Last ID.
        #[arg(long, default_value_t = 253)]
        to: u8,
    },
    /// Read LEN bytes from ADDR of servo ID.
    Read {
        #[command(flatten)]
        port: PortArgs,
        /// Servo ID.
        id: u8,
        /// Control table address (36 = present position).
        addr: u8,
        /// Number of bytes (1 to 16).
        len: u8,
    },
    /// Write VALUE to the register at ADDR of servo ID (1 or 2 bytes, as the table says).
    Write {
        #[command(flatten)]
        port: PortArgs,
        /// Servo ID (254 = all).
        id: u8,
        /// Control table address (30 = goal position).
        addr: u8,
        /// Value.
        value: u32,
    },
    /// Torque on or off for the robot's 18 servos (or --id).
    Torque {
        #[command(flatten)]
        port: PortArgs,
        /// on or off.
        #[arg(value_parser = ["on", "off"])]
        state: String,
        /// Only these IDs.
        #[arg(long, value_delimiter = ',')]
        id: Vec<u8>,
        /// Robot description TOML [default: the built-in PhantomX Mark II].
        #[arg(long)]
        robot: Option<PathBuf>,
    },
    /// Change a servo's ID (servos reset to ID 1 after a brownout: `set-id 1 <its ID>`).
    SetId {
        #[command(flatten)]
        port: PortArgs,
        /// The servo's ID now.
        old: u8,
        /// The ID it should have.
        new: u8,
    },
    /// Print the wire time of one bus cycle and the read budget for both transports.
    Timing {
        /// Rate of the joint targets, Hz.
        #[arg(long, default_value_t = 50.0)]
        rate: f64,
    },
}

fn main() {
    let cli = Cli::parse();
    if let Err(e) = dispatch(cli) {
        eprintln!("hexapod-servo-bus: error: {e:#}");
        std::process::exit(1);
    }
}

fn dispatch(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Run {
            port,
            robot,
            domain,
            rate,
            return_delay,
            clock,
        } => run(&port, robot, domain, rate, return_delay, clock),
        Command::Scan { port, from, to } => scan(&port, from, to),
        Command::Read {
            port,
            id,
            addr,
            len,
        } => {
            let mut bus = port.open()?;
            let data = tools::read_register(&mut bus, id, addr, len)
                .with_context(|| format!("reading {len} bytes at {addr} of ID {id}"))?;
            let hex: Vec<String> = data.iter().map(|b| format!("{b:02X}")).collect();
            print!("ID {id} addr {addr}: {}", hex.join(" "));
            if let [a, b] = data[..] {
                print!("  (u16 {})", u16::from_le_bytes([a, b]));
            } else if let [a] = data[..] {
                print!("  ({a})");
            }
            println!();
            Ok(())
        }
        Command::Write {
            port,
            id,
            addr,
            value,
        } => {
            let mut bus = port.open()?;
            tools::write_register(&mut bus, id, addr, value)
                .with_context(|| format!("writing {value} at {addr} of ID {id}"))?;
            if id <= dxl::MAX_ID {
                let width = tools::register_width(addr);
                match tools::read_register(&mut bus, id, addr, width) {
                    Ok(d) => println!("ID {id} addr {addr} now reads {d:02X?}"),
                    Err(e) => println!("written; reading it back failed: {e}"),
                }
            } else {
                println!("written to all servos (broadcast, no answer)");
            }
            Ok(())
        }
        Command::Torque {
            port,
            state,
            id,
            robot,
        } => {
            let ids = if id.is_empty() {
                load_robot(robot)?.servo_ids().to_vec()
            } else {
                id
            };
            let mut bus = port.open()?;
            tools::torque(&mut bus, &ids, state == "on").context("torque")?;
            println!("torque {state} for IDs {ids:?}");
            Ok(())
        }
        Command::SetId { port, old, new } => {
            let mut bus = port.open()?;
            tools::set_id(&mut bus, old, new)
                .with_context(|| format!("changing ID {old} to {new}"))?;
            println!("ID {old} is now ID {new}");
            Ok(())
        }
        Command::Timing { rate } => {
            print_timing(rate);
            Ok(())
        }
    }
}

fn load_robot(path: Option<PathBuf>) -> Result<RobotDescription> {
    Ok(RobotDescription::from_arg(path.as_deref())?)
}

fn print_timing(rate: f64) {
    for (t, baud) in [
        (Transport::Direct, 1_000_000),
        (Transport::Arbotix, 115_200),
    ] {
        let timing = BusTiming::new(t, baud, timing::return_delay_register(1_000_000));
        let n = timing::reads_per_cycle(&timing, rate, DriverConfig::default().margin_us);
        println!(
            "{t:?} at {baud} baud: goal SYNC_WRITE {:.2} ms ({:.2} ms with speeds), state read of \
             18 servos {:.2} ms, full cycle {:.2} ms; at {rate} Hz {n} servos are read per cycle \
             (each servo every {:.0} ms); once at start-up, the held goals' read {:.2} ms",
            timing.goal_write_us(18, false) / 1e3,
            timing.goal_write_us(18, true) / 1e3,
            timing.read_us(18, STATE_BLOCK_LEN) / 1e3,
            timing.cycle_us(18, false) / 1e3,
            (18.0 / n as f64).ceil() * 1e3 / rate.max(1.0),
            timing.read_us(18, HELD_BLOCK_LEN) / 1e3,
        );
    }
}

fn scan(port: &PortArgs, from: u8, to: u8) -> Result<()> {
    if from > to {
        bail!("--from {from} is above --to {to}");
    }
    let mut bus = port.open()?;
    eprintln!(
        "scanning IDs {from}..={to} on {} at {} baud ({:?})",
        port.port,
        port.baud(),
        port.transport
    );
    let found = tools::scan(&mut bus, from..=to, |id| {
        if id % 32 == 0 {
            eprintln!("  ... ID {id}");
        }
    })
    .context("scanning")?;
    if found.is_empty() {
        println!(
            "no servo answered at {} baud ({:?}): check power (the servos need the battery, not \
             USB), the cable, --transport (arbotix only with the ArbotiX `ros` firmware), and try \
             --baud 57600 or 115200 if a servo's baud was changed",
            port.baud(),
            port.transport
        );
        return Ok(());
    }
    println!("  ID  model  position  voltage  temperature");
    for f in &found {
        println!(
            "{:4}  {:5}  {:8}  {:5.1} V  {:8} C{}",
            f.id,
            f.model,
            f.position,
            f64::from(f.voltage_dv) / 10.0,
            f.temperature_c,
            if f.error != 0 {
                format!("  error: {}", servo_error::describe(f.error))
            } else {
                String::new()
            }
        );
    }
    println!("{} servos", found.len());
    Ok(())
}

fn run(
    port: &PortArgs,
    robot: Option<PathBuf>,
    domain: Option<String>,
    rate: f64,
    return_delay: Option<u8>,
    clock: ClockMode,
) -> Result<()> {
    if !(rate.is_finite() && rate > 0.0 && rate <= 1000.0) {
        bail!("--rate {rate} must be between 0 and 1000 Hz");
    }
    let robot = load_robot(robot)?;
    let bus = port.open()?;
    let cfg = DriverConfig {
        rate_hz: rate,
        return_delay,
        ..DriverConfig::default()
    };
    eprintln!(
        "[servo-bus] {} at {} baud ({:?}): looking for the 18 servos",
        port.port,
        port.baud(),
        port.transport
    );
    let mut core = ServoCore::start(bus, &robot, cfg).with_context(|| {
        format!(
            "starting the servo bus on {} at {} baud ({:?})",
            port.port,
            port.baud(),
            port.transport
        )
    })?;
    let sources = core.driver().start_sources();
    let count = |want: GoalSource| sources.iter().filter(|s| **s == want).count();
    let (held, unseen) = (count(GoalSource::Held), count(GoalSource::Unseen));
    if unseen == 0 {
        eprintln!(
            "[servo-bus] all 18 servos found, torque on: {held} go on from the goal they held, {} \
             from where they stand",
            JOINTS - held
        );
    } else {
        let missing: Vec<&str> = (0..JOINTS)
            .filter(|j| sources[*j] == GoalSource::Unseen)
            .map(|j| core.driver().label(j))
            .collect();
        eprintln!(
            "[servo-bus] a restart: {} of 18 servos found, each holding torque; {} did not \
             answer: going on without them (offline, retried; nothing is written to them \
             until they answer)",
            JOINTS - unseen,
            missing.join(", ")
        );
    }

    let ipc = Ipc::open("servo-bus", &resolve_domain(domain.as_deref()))?;
    let joints = ipc.subscriber::<JointTargets>(services::IK_JOINTS)?;
    let mut states = ipc.publisher::<ServoStates>(services::SERVO_STATE)?;
    let waitset = ipc.waitset()?;
    let period = Duration::from_secs_f64(1.0 / rate);
    let t0 = Instant::now();
    let mut emit = |out: Output| {
        if let Some(s) = out.states
            && let Err(e) = states.publish(s, s.header.origin_ns)
        {
            ipc.fault(&format!("cannot publish {}: {e}", services::SERVO_STATE));
        }
        for r in &out.reports {
            match r {
                Report::Fault(text) => ipc.fault(text),
                Report::Info(text) => eprintln!("[servo-bus] {text}"),
            }
        }
        out.finished
    };
    // In simulated time the core's clock is the plant's; after the loop (the sit-down) it goes
    // on from the last tick.
    let mut sim_s: Option<f64> = None;
    let shutdown = match clock {
        ClockMode::Real => {
            let on_joints = waitset
                .attach_deadline(joints.listener(), WATCHDOG)
                .with_context(|| {
                    format!("cannot attach the deadline of {}", services::IK_JOINTS)
                })?;
            let tick = waitset
                .attach_interval(period)
                .context("cannot attach the cycle interval")?;
            ipc.run(&waitset, |id| {
                let now_s = t0.elapsed().as_secs_f64();
                // A missed deadline reads the targets too: a listener iceoryx2 left deaf
                // (hexapod_types::ipc::Woken) would otherwise hold the robot for good while the
                // ik publishes; the read clears it.
                let notified = id.has_event_from(&on_joints);
                if notified || id.has_missed_deadline(&on_joints) {
                    let mut latest = None;
                    if let Err(e) = joints.drain(|t| latest = Some(t)) {
                        ipc.fault(&format!("cannot read {}: {e}", services::IK_JOINTS));
                    }
                    if let Some(targets) = &latest {
                        emit(core.handle(Input::Targets { targets, now_s }));
                    } else if !notified {
                        emit(core.handle(Input::TargetsLate));
                    }
                }
                if id.has_event_from(&tick) {
                    emit(core.handle(Input::Tick { now_s }));
                }
                CallbackProgression::Continue
            })
        }
        // One cycle per BUS phase: the tick's joint targets when the ik answered, else a tick
        // (states keep flowing); a lockstep cannot be late, so no watchdog.
        ClockMode::Sim => {
            let follower = ClockFollower::new(&ipc, clock_phase::bit(clock_phase::BUS))
                .context("cannot follow the simulated clock")?;
            let on_clock = hexapod_types::ipc::Woken::attach(&waitset, follower.listener())
                .context("cannot attach the clock")?;
            ipc.run(&waitset, |id| {
                if !on_clock.is(id) {
                    return CallbackProgression::Continue;
                }
                let Some(c) = follower.next(&ipc) else {
                    return CallbackProgression::Continue;
                };
                let now_s = c.now_ns.saturating_sub(SIM_EPOCH_NS) as f64 * 1e-9;
                sim_s = Some(now_s);
                let mut latest = None;
                if let Err(e) = joints.drain(|t| latest = Some(t)) {
                    ipc.fault(&format!("cannot read {}: {e}", services::IK_JOINTS));
                }
                let seq = latest.map_or(0, |t| t.header.seq);
                emit(match &latest {
                    Some(targets) => core.handle(Input::Targets { targets, now_s }),
                    None => core.handle(Input::Tick { now_s }),
                });
                follower.answer(&ipc, &c, seq);
                CallbackProgression::Continue
            })
        }
    };
    // The sit-down's clock: real time, or in simulated time on from the last tick (the world is
    // frozen then, so the sit-down ends on its time bound without waiting for it).
    let t_end = Instant::now();
    let now_s = move || match sim_s {
        Some(s) => s + 10.0 * t_end.elapsed().as_secs_f64(),
        None => t0.elapsed().as_secs_f64(),
    };

    // Whatever ended the loop (a signal, or a failing WaitSet), the robot sits down first.
    match &shutdown {
        Ok(how) => eprintln!("[servo-bus] {how:?}: sitting down, then torque off"),
        Err(e) => eprintln!("[servo-bus] the loop failed ({e}): sitting down, then torque off"),
    }
    // The WaitSet returns at once after a signal, so the sit-down's ticks come from sleeping;
    // the core bounds it (SIT_DOWN_TIMEOUT_S) and ends with torque off.
    let mut finished = emit(core.handle(Input::Shutdown { now_s: now_s() }));
    while finished.is_none() {
        std::thread::sleep(period);
        finished = emit(core.handle(Input::Tick { now_s: now_s() }));
    }
    if let Some(f) = finished {
        let summary = f.summary();
        f.torque_off
            .with_context(|| format!("disabling torque on {} ({summary})", port.port))?;
        eprintln!("[servo-bus] torque off. {summary}");
    }
    shutdown.context("the servo bus loop failed")?;
    Ok(())
}
