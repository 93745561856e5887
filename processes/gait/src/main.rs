//! hexapod-gait binary, a thin shell around [`hexapod_gait::GaitCore`]: it parses arguments, loads
//! the robot, opens the services, turns each control tick into core [`Event`]s (the newest
//! command, IMU sample and servo states, the ik's answers, then the tick, all with the tick's
//! time) and publishes what the core returns. Every rule (the stale-command stop, the IMU
//! age, the start from the servos' pose, the hold while they or the ik are silent, origin
//! carrying, what is reported) is the core's, tested in the library.
//!
//! Every tick that publishes foot targets also publishes the estimate of the body's motion
//! (`hexapod/gait/odometry`); `--no-closed-loop` keeps the estimate but walks open-loop.
//!
//! The process wakes only on its control tick (a `timerfd`, [`Ticker`], precise to the kernel's
//! timers where the WaitSet's own interval is precise to the millisecond) and reads every input
//! there: the commands, the IMU sample, the servo states and the ik's answers have no listener.
//! The core only uses them on a tick, so waking on each would only cost wake-ups.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Context, Result, anyhow, bail};
use clap::Parser;
use hexapod_gait::{Event, Gait, GaitConfig, GaitCore, Output};
use hexapod_types::clock::{ClockFollower, ClockMode};
use hexapod_types::ipc::{Ipc, Polled, Publisher, resolve_domain};
use hexapod_types::ticker::Ticker;
use hexapod_types::time::monotonic_ns;
use hexapod_types::{
    FootTargets, ImuSample, JointTargets, MotionCommand, Odometry, RobotDescription, ServoStates,
    clock_phase, services,
};
use iceoryx2::prelude::CallbackProgression;

/// The hexapod's gait planner: motion commands in, foot targets out at a fixed rate.
#[derive(Debug, Parser)]
#[command(version, about, long_about = None)]
struct Args {
    /// Domain (iceoryx2 prefix) of the process set.
    #[arg(long, env = "HEXAPOD_DOMAIN")]
    domain: Option<String>,
    /// Robot description TOML (default: the built-in PhantomX AX Mark II).
    #[arg(long, value_name = "FILE")]
    robot: Option<PathBuf>,
    /// Control rate in Hz, 20 to 1000.
    #[arg(long, value_name = "HZ", default_value_t = 50,
          value_parser = clap::value_parser!(u32).range(20..=1000))]
    rate: u32,
    /// Walk open-loop: plan the commanded velocity and yaw rate as they come, without correcting
    /// them by the estimate of the body's motion (the estimate is still published on
    /// `hexapod/gait/odometry`).
    #[arg(long)]
    no_closed_loop: bool,
    /// Correct the body's velocity by the leg odometry too, not only its yaw rate and heading
    /// (off by default: against the simulator's truth the leg odometry's speed errs by more
    /// than the open loop's; see the README's figures).
    #[arg(long, conflicts_with = "no_closed_loop")]
    velocity_loop: bool,
    /// Walk blind: every foot stands on the plane the gait plans, whatever the servos' loads say
    /// (by default a landed foot that carries no load reaches down for the ground, and the body
    /// follows the ground under its feet; docs/TERRAIN.md).
    #[arg(long)]
    blind: bool,
    /// real: tick on this machine's clock. sim: tick on the sim-plant's simulated clock, in
    /// lockstep with the set (hexapod_types::clock).
    #[arg(
        long,
        env = "HEXAPOD_CLOCK",
        default_value = "real",
        value_name = "real|sim"
    )]
    clock: ClockMode,
}

fn main() -> ExitCode {
    match run(&Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("hexapod-gait: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(args: &Args) -> Result<()> {
    let desc = RobotDescription::from_arg(args.robot.as_deref())?;
    let mut cfg = GaitConfig::at_rate(f64::from(args.rate));
    cfg.closed_loop.enabled = !args.no_closed_loop;
    cfg.closed_loop.correct_velocity = args.velocity_loop;
    cfg.ground.enabled = !args.blind;
    let gait = Gait::new(&desc, cfg).context("cannot build the gait for this robot")?;
    let mut core = GaitCore::new(gait);
    let domain = resolve_domain(args.domain.as_deref());
    let ipc = Ipc::open("gait", &domain)
        .with_context(|| format!("cannot open the IPC domain `{domain}`"))?;
    // Every input is read on the tick, the only time the core uses it: one wake-up per period
    // instead of one per command, IMU sample and servo state as well (230 a second at 50 Hz,
    // docs/PERFORMANCE.md). None of them has a listener, so their publishers notify nobody for
    // the gait. A sample's arrival time is then the tick that read it: the age rules (a command
    // 500 ms, an IMU sample 200 ms, servo states 100 ms) count from at most one period later than
    // the sample came, which is the resolution the gait acts at anyway.
    let commands = polled::<MotionCommand>(&ipc, services::MOTION_COMMAND)?;
    let imu = polled::<ImuSample>(&ipc, services::IMU_SAMPLE)?;
    let servos = polled::<ServoStates>(&ipc, services::SERVO_STATE)?;
    let joints = polled::<JointTargets>(&ipc, services::IK_JOINTS)?;
    let feet = ipc
        .publisher::<FootTargets>(services::GAIT_FEET)
        .with_context(|| format!("cannot publish `{}`", services::GAIT_FEET))?;
    let odometry = ipc
        .publisher::<Odometry>(services::GAIT_ODOMETRY)
        .with_context(|| format!("cannot publish `{}`", services::GAIT_ODOMETRY))?;
    let mut out = Outputs { feet, odometry };
    // One control tick at `now_ns`: the newest inputs, then the tick; the foot targets'
    // sequence number (0: none published).
    let mut tick_at = |ipc: &Ipc, now_ns: u64| -> u64 {
        if let Some(command) = received(ipc, commands.latest(), "motion command") {
            emit(
                ipc,
                &mut out,
                core.handle(Event::Command {
                    command,
                    received_ns: now_ns,
                }),
            );
        }
        if let Some(sample) = received(ipc, imu.latest(), "IMU") {
            emit(
                ipc,
                &mut out,
                core.handle(Event::Imu {
                    sample,
                    received_ns: now_ns,
                }),
            );
        }
        if let Some(states) = received(ipc, servos.latest(), "servo state") {
            emit(
                ipc,
                &mut out,
                core.handle(Event::ServoStates {
                    states,
                    received_ns: now_ns,
                }),
            );
        }
        if received(
            ipc,
            joints.drain(|_| {}).map(|n| (n > 0).then_some(())),
            "joint targets",
        )
        .is_some()
        {
            emit(
                ipc,
                &mut out,
                core.handle(Event::Joints {
                    received_ns: now_ns,
                }),
            );
        }
        emit(ipc, &mut out, core.handle(Event::Tick { now_ns }))
    };
    let waitset = ipc.waitset().context("cannot create the WaitSet")?;
    let end = match args.clock {
        ClockMode::Real => {
            let ticker = Ticker::new(Duration::from_secs_f64(1.0 / f64::from(args.rate)))
                .context("cannot start the control tick")?;
            let tick = waitset
                .attach_notification(&ticker)
                .map_err(|e| anyhow!("cannot attach the control tick: {e:?}"))?;
            ipc.run(&waitset, |id| {
                if id.has_event_from(&tick) && ticker.take() > 0 {
                    tick_at(&ipc, monotonic_ns());
                }
                CallbackProgression::Continue
            })
        }
        // The plant's clock: one tick per CONTROL phase, at its time.
        ClockMode::Sim => {
            let follower = ClockFollower::new(&ipc, clock_phase::bit(clock_phase::CONTROL))
                .context("cannot follow the simulated clock")?;
            let on_clock = hexapod_types::ipc::Woken::attach(&waitset, follower.listener())
                .context("cannot attach the clock")?;
            ipc.run(&waitset, |id| {
                if on_clock.is(id)
                    && let Some(c) = follower.next(&ipc)
                {
                    let seq = tick_at(&ipc, c.now_ns);
                    follower.answer(&ipc, &c, seq);
                }
                CallbackProgression::Continue
            })
        }
    };
    match end {
        Ok(_) => Ok(()),
        Err(e) => bail!("the gait loop failed: {e}"),
    }
}

/// What a receive gave, its error reported as a fault naming `what` (the tick goes on without).
fn received<T>(
    ipc: &Ipc,
    r: Result<Option<T>, hexapod_types::ipc::IpcError>,
    what: &str,
) -> Option<T> {
    r.unwrap_or_else(|e| {
        ipc.fault(&format!("{what} receive: {e}"));
        None
    })
}

/// A subscriber the tick reads, with the error naming the service.
fn polled<T: hexapod_types::Message>(ipc: &Ipc, service: &str) -> Result<Polled<T>> {
    ipc.polled_subscriber::<T>(service)
        .with_context(|| format!("cannot subscribe to `{service}`"))
}

/// The gait's two publishers.
struct Outputs {
    feet: Publisher<FootTargets>,
    odometry: Publisher<Odometry>,
}

/// Publishes what the core returned (the targets, then the estimate that goes with them) and
/// reports its notices as faults; returns the targets' sequence number (0: none published).
fn emit(ipc: &Ipc, to: &mut Outputs, out: Output) -> u64 {
    for notice in out.notices.iter() {
        ipc.fault(&notice.to_string());
    }
    let mut seq = 0;
    if let Some(p) = out.publish {
        match to.feet.publish(p.targets, p.origin_ns) {
            Ok(h) => seq = h.seq,
            Err(e) => ipc.fault(&format!("publish feet: {e}")),
        }
    }
    if let Some(o) = out.odometry
        && let Err(e) = to.odometry.publish(o, o.header.origin_ns)
    {
        ipc.fault(&format!("publish odometry: {e}"));
    }
    seq
}
