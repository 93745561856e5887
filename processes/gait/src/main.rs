//! hexapod-gait binary, a thin shell around [`hexapod_gait::GaitCore`]: it parses arguments, loads
//! the robot, opens the services, turns WaitSet wake-ups into core [`Event`]s (a command, an IMU
//! sample or the servo states with its arrival time, the command deadline, the control tick with
//! its time) and publishes what the core returns. Every rule (the stale-command stop, the IMU
//! age, the start from the servos' pose, the hold while they or the ik are silent, origin
//! carrying, what is reported) is the core's, tested in the library.
//!
//! Every tick that publishes foot targets also publishes the estimate of the body's motion
//! (`hexapod/gait/odometry`); `--no-closed-loop` keeps the estimate but walks open-loop.
//!
//! The ik's joint targets are only looked at on each tick, with no listener of their own: the
//! hold needs to know that they came, not when to the microsecond, and a wake-up per answer
//! would double the gait's wake-ups.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Context, Result, anyhow, bail};
use clap::Parser;
use hexapod_gait::{COMMAND_TIMEOUT_NS, Event, Gait, GaitConfig, GaitCore, Output};
use hexapod_types::ipc::{Ipc, Publisher, resolve_domain};
use hexapod_types::time::monotonic_ns;
use hexapod_types::{
    FootTargets, ImuSample, JointTargets, MotionCommand, Odometry, RobotDescription, ServoStates,
    services,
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
    let gait = Gait::new(&desc, cfg).context("cannot build the gait for this robot")?;
    let mut core = GaitCore::new(gait);
    let domain = resolve_domain(args.domain.as_deref());
    let ipc = Ipc::open("gait", &domain)
        .with_context(|| format!("cannot open the IPC domain `{domain}`"))?;
    let commands = ipc
        .subscriber::<MotionCommand>(services::MOTION_COMMAND)
        .with_context(|| format!("cannot subscribe to `{}`", services::MOTION_COMMAND))?;
    let imu = ipc
        .subscriber::<ImuSample>(services::IMU_SAMPLE)
        .with_context(|| format!("cannot subscribe to `{}`", services::IMU_SAMPLE))?;
    let servos = ipc
        .subscriber::<ServoStates>(services::SERVO_STATE)
        .with_context(|| format!("cannot subscribe to `{}`", services::SERVO_STATE))?;
    let joints = ipc
        .subscriber::<JointTargets>(services::IK_JOINTS)
        .with_context(|| format!("cannot subscribe to `{}`", services::IK_JOINTS))?;
    let feet = ipc
        .publisher::<FootTargets>(services::GAIT_FEET)
        .with_context(|| format!("cannot publish `{}`", services::GAIT_FEET))?;
    let odometry = ipc
        .publisher::<Odometry>(services::GAIT_ODOMETRY)
        .with_context(|| format!("cannot publish `{}`", services::GAIT_ODOMETRY))?;
    let mut out = Outputs { feet, odometry };
    let waitset = ipc.waitset().context("cannot create the WaitSet")?;
    let period = Duration::from_secs_f64(1.0 / f64::from(args.rate));
    let tick = waitset
        .attach_interval(period)
        .map_err(|e| anyhow!("cannot attach the control interval: {e:?}"))?;
    let on_command = waitset
        .attach_deadline(
            commands.listener(),
            Duration::from_nanos(COMMAND_TIMEOUT_NS),
        )
        .map_err(|e| anyhow!("cannot attach the command deadline: {e:?}"))?;
    let on_imu = waitset
        .attach_notification(imu.listener())
        .map_err(|e| anyhow!("cannot attach the IMU listener: {e:?}"))?;
    let on_servos = waitset
        .attach_notification(servos.listener())
        .map_err(|e| anyhow!("cannot attach the servo state listener: {e:?}"))?;

    let end = ipc.run(&waitset, |id| {
        if id.has_event_from(&on_command) {
            match commands.latest() {
                Ok(Some(command)) => emit(
                    &ipc,
                    &mut out,
                    core.handle(Event::Command {
                        command,
                        received_ns: monotonic_ns(),
                    }),
                ),
                Ok(None) => {}
                Err(e) => ipc.fault(&format!("motion command receive: {e}")),
            }
        }
        if id.has_missed_deadline(&on_command) {
            emit(&ipc, &mut out, core.handle(Event::CommandDeadline));
        }
        if id.has_event_from(&on_imu) {
            match imu.latest() {
                Ok(Some(sample)) => emit(
                    &ipc,
                    &mut out,
                    core.handle(Event::Imu {
                        sample,
                        received_ns: monotonic_ns(),
                    }),
                ),
                Ok(None) => {}
                Err(e) => ipc.fault(&format!("IMU receive: {e}")),
            }
        }
        if id.has_event_from(&on_servos) {
            match servos.latest() {
                Ok(Some(states)) => emit(
                    &ipc,
                    &mut out,
                    core.handle(Event::ServoStates {
                        states,
                        received_ns: monotonic_ns(),
                    }),
                ),
                Ok(None) => {}
                Err(e) => ipc.fault(&format!("servo state receive: {e}")),
            }
        }
        if id.has_event_from(&tick) {
            let now_ns = monotonic_ns();
            match joints.drain(|_| {}) {
                Ok(0) => {}
                Ok(_) => emit(
                    &ipc,
                    &mut out,
                    core.handle(Event::Joints {
                        received_ns: now_ns,
                    }),
                ),
                Err(e) => ipc.fault(&format!("joint targets receive: {e}")),
            }
            emit(&ipc, &mut out, core.handle(Event::Tick { now_ns }));
        }
        CallbackProgression::Continue
    });
    match end {
        Ok(_) => Ok(()),
        Err(e) => bail!("the gait loop failed: {e}"),
    }
}

/// The gait's two publishers.
struct Outputs {
    feet: Publisher<FootTargets>,
    odometry: Publisher<Odometry>,
}

/// Publishes what the core returned (the targets, then the estimate that goes with them) and
/// reports its notices as faults.
fn emit(ipc: &Ipc, to: &mut Outputs, out: Output) {
    for notice in out.notices.iter() {
        ipc.fault(&notice.to_string());
    }
    if let Some(p) = out.publish
        && let Err(e) = to.feet.publish(p.targets, p.origin_ns)
    {
        ipc.fault(&format!("publish feet: {e}"));
    }
    if let Some(o) = out.odometry
        && let Err(e) = to.odometry.publish(o, o.header.origin_ns)
    {
        ipc.fault(&format!("publish odometry: {e}"));
    }
}
