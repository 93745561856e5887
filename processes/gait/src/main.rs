//! hexapod-gait binary: only parses arguments, opens the services and drives [`hexapod_gait::Gait`]
//! from a WaitSet: a periodic tick at the control rate, the motion commands (with a 500 ms
//! deadline: a silent source means stop) and the IMU samples (the latest is kept).

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result, bail};
use clap::Parser;
use hexapod_gait::{Gait, GaitConfig, GaitStats};
use hexapod_types::ipc::{Ipc, resolve_domain};
use hexapod_types::time::{carried_origin, monotonic_ns};
use hexapod_types::{
    FootTargets, ImuSample, MotionCommand, RobotDescription, motion_flags, services,
};
use iceoryx2::prelude::CallbackProgression;

/// A command older than this means the source is gone: stop.
const COMMAND_TIMEOUT: Duration = Duration::from_millis(500);
/// An IMU sample older than this is not used for balancing.
const IMU_TIMEOUT_NS: u64 = 200_000_000;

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
}

fn main() -> Result<()> {
    let args = Args::parse();
    let desc = RobotDescription::load_or_default(args.robot.as_deref())
        .context("cannot load the robot description (check --robot)")?;
    let cfg = GaitConfig::at_rate(f64::from(args.rate));
    let mut gait = Gait::new(&desc, cfg).context("cannot build the gait for this robot")?;
    let domain = resolve_domain(args.domain.as_deref());
    let ipc = Ipc::open("gait", &domain).context("cannot open the IPC domain")?;
    let commands = ipc
        .subscriber::<MotionCommand>(services::MOTION_COMMAND)
        .context("cannot subscribe to motion commands")?;
    let imu = ipc
        .subscriber::<ImuSample>(services::IMU_SAMPLE)
        .context("cannot subscribe to IMU samples")?;
    let mut feet = ipc
        .publisher::<FootTargets>(services::GAIT_FEET)
        .context("cannot publish foot targets")?;
    let waitset = ipc.waitset().context("cannot create the WaitSet")?;
    let period = Duration::from_secs_f64(1.0 / f64::from(args.rate));
    let tick = waitset
        .attach_interval(period)
        .map_err(|e| anyhow::anyhow!("cannot attach the control interval: {e:?}"))?;
    let on_command = waitset
        .attach_deadline(commands.listener(), COMMAND_TIMEOUT)
        .map_err(|e| anyhow::anyhow!("cannot attach the command deadline: {e:?}"))?;
    let on_imu = waitset
        .attach_notification(imu.listener())
        .map_err(|e| anyhow::anyhow!("cannot attach the IMU listener: {e:?}"))?;

    let mut shell = Shell::default();
    let end = ipc.run(&waitset, |id| {
        if id.has_event_from(&on_command) {
            match commands.latest() {
                Ok(Some(c)) => shell.command(c, monotonic_ns()),
                Ok(None) => {}
                Err(e) => ipc.fault(&format!("motion command receive: {e}")),
            }
        }
        if id.has_missed_deadline(&on_command) {
            shell.silence(&ipc);
        }
        if id.has_event_from(&on_imu) {
            match imu.latest() {
                Ok(Some(s)) => shell.imu = Some((s, monotonic_ns())),
                Ok(None) => {}
                Err(e) => ipc.fault(&format!("IMU receive: {e}")),
            }
        }
        if id.has_event_from(&tick) {
            let now = monotonic_ns();
            let (cmd, origin) = shell.effective_command(now, &ipc);
            let imu_now = shell
                .imu
                .filter(|(_, at)| now.saturating_sub(*at) <= IMU_TIMEOUT_NS)
                .map(|(s, _)| s);
            let before = *gait.stats();
            let out = gait.step(&cmd, imu_now.as_ref());
            shell.report(&before, gait.stats(), &cmd, &ipc);
            if let Err(e) = feet.publish(out, origin) {
                ipc.fault(&format!("publish feet: {e}"));
            }
        }
        CallbackProgression::Continue
    });
    match end {
        Ok(_) => Ok(()),
        Err(e) => bail!("the gait loop failed: {e}"),
    }
}

/// What the shell remembers between wake-ups: the latest inputs and whether the source is silent.
#[derive(Debug, Default)]
struct Shell {
    command: Option<(MotionCommand, u64)>,
    imu: Option<(ImuSample, u64)>,
    silent: bool,
    reported_mode: Option<u8>,
    reported_bad: bool,
}

impl Shell {
    fn command(&mut self, c: MotionCommand, now: u64) {
        self.command = Some((c, now));
        self.silent = false;
    }

    fn silence(&mut self, ipc: &Ipc) {
        if !self.silent {
            self.silent = true;
            ipc.fault("no motion command for 500 ms: stopping");
        }
    }

    /// Says once (per new value, per burst) what the library ignored.
    fn report(&mut self, before: &GaitStats, after: &GaitStats, cmd: &MotionCommand, ipc: &Ipc) {
        if after.unknown_modes > before.unknown_modes {
            if self.reported_mode != Some(cmd.mode) {
                self.reported_mode = Some(cmd.mode);
                ipc.fault(&format!("unknown gait mode {} ignored", cmd.mode));
            }
        } else if cmd.mode != 0 {
            self.reported_mode = None;
        }
        if after.bad_commands > before.bad_commands {
            if !self.reported_bad {
                self.reported_bad = true;
                ipc.fault("non-finite motion command: stopping");
            }
        } else {
            self.reported_bad = false;
        }
    }

    /// The command to run this period: the latest, or a stop when it is too old (or none came).
    fn effective_command(&mut self, now: u64, ipc: &Ipc) -> (MotionCommand, u64) {
        let timeout = COMMAND_TIMEOUT.as_nanos() as u64;
        match self.command {
            Some((c, at)) if now.saturating_sub(at) <= timeout && !self.silent => {
                (c, carried_origin(&c.header))
            }
            Some((c, at)) => {
                if now.saturating_sub(at) > timeout {
                    self.silence(ipc);
                }
                (stop_from(&c), carried_origin(&c.header))
            }
            None => (stop_from(&MotionCommand::default()), 0),
        }
    }
}

/// A stop that keeps the mode of the last command.
fn stop_from(c: &MotionCommand) -> MotionCommand {
    MotionCommand {
        velocity_m_s: [0.0; 2],
        yaw_rate_rad_s: 0.0,
        height_rate_m_s: 0.0,
        flags: motion_flags::STOP,
        ..*c
    }
}
