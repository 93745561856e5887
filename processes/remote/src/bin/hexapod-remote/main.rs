//! `hexapod-remote`: the thin shell around the library. It only parses arguments, opens the
//! serial port, terminal and iceoryx2 services, waits on a WaitSet, turns what arrives into events
//! for the library's cores (`serial_core`, `script_core`, `keyboard_core`, `gamepad_core`) and carries out what
//! they return. Every subcommand publishes the same `MotionCommand` on
//! `hexapod/motion/command`, so any of them replaces the Commander.

mod fdwait;
mod gamepad;
mod keyboard;
mod script;
mod serial;

use std::path::PathBuf;

use anyhow::Context;
use clap::{Parser, Subcommand};
use hexapod_remote::gamepad::GamepadMapping;
use hexapod_remote::mapping::MappingConfig;
use hexapod_types::ipc::{DOMAIN_ENV, Ipc, resolve_domain};

/// Motion commands for the hexapod from the Commander remote, a scenario script, the keyboard or
/// a gamepad.
#[derive(Debug, Parser)]
#[command(name = "hexapod-remote", version, about, long_about = None)]
struct Cli {
    /// The process set's domain (iceoryx2 prefix); processes in other domains are not seen.
    #[arg(long, global = true, env = DOMAIN_ENV)]
    domain: Option<String>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Read ArbotiX Commander frames from the XBee serial port and publish them.
    Serial {
        /// The serial device of the XBee (BeagleBone UART1 is /dev/ttyS1, a USB XBee /dev/ttyUSB0).
        #[arg(long)]
        port: String,
        /// Baud rate (the Commander sends at 38400).
        #[arg(long, default_value_t = 38400)]
        baud: u32,
        /// Stick and button mapping (TOML; see `hexapod_remote::mapping::MappingConfig`).
        /// Without it the PhantomX defaults apply.
        #[arg(long)]
        config: Option<PathBuf>,
    },
    /// Play a scenario file (launch/scenarios/*.toml) in real time, then exit.
    Script {
        /// The scenario file.
        file: PathBuf,
        /// Seconds to keep sending the final stop after the end, so readers get the last samples.
        #[arg(long, default_value_t = 1.0)]
        grace_s: f64,
        /// Print only the summary, not each segment.
        #[arg(long)]
        quiet: bool,
        /// real: play on this machine's clock. sim: play on the sim-plant's simulated clock, one
        /// step at each tick's INPUT phase (hexapod_types::clock).
        #[arg(
            long,
            env = "HEXAPOD_CLOCK",
            default_value = "real",
            value_name = "real|sim"
        )]
        clock: hexapod_types::clock::ClockMode,
    },
    /// Drive the robot from this terminal (w/a/s/d, q/e, t/g, r/f, 1-6, space; Ctrl-C quits).
    Keyboard {
        /// Stick and button mapping, as for `serial`.
        #[arg(long)]
        config: Option<PathBuf>,
    },
    /// Drive the robot from a Linux gamepad (evdev): left stick walks, right stick turns,
    /// triggers raise and lower the body, buttons select the modes, sit and stop.
    ///
    /// Default mapping (an Xbox-style pad; processes/remote/gamepad.toml): left stick
    /// ABS_X/ABS_Y velocity, right stick ABS_RX yaw, RT (ABS_RZ) up, LT (ABS_Z) down;
    /// BTN_SOUTH (A) what the sticks do (walk, translate, rotate, single leg), BTN_NORTH (X on
    /// xpad) next gait (or leg), BTN_WEST (Y) combined, BTN_TL (LB) balance-stand, BTN_TR (RB) balance-walk, BTN_SELECT (back) sit,
    /// BTN_EAST (B) stop (press again, sticks at rest, to drive). A stick deflected with no
    /// input for stale_ms (1 s), an unplugged pad or a read error: stop; the pad is reopened
    /// when it comes back. Sticks must be at rest once after the pad opens before they drive.
    Gamepad {
        /// The pad's event device (/dev/input/by-id/*-event-joystick or /dev/input/eventN), or
        /// a FIFO carrying raw input_event records (tests, a replayed capture; the mapping
        /// file's axis ranges apply there). Default: the first joystick found, looked for
        /// again until one is plugged in.
        #[arg(long)]
        device: Option<PathBuf>,
        /// Axis and button mapping (TOML; see processes/remote/gamepad.toml). Without it the
        /// Xbox-style defaults apply.
        #[arg(long)]
        mapping: Option<PathBuf>,
        /// List the input devices, which of them are joysticks and which one would be used,
        /// then exit.
        #[arg(long)]
        list: bool,
    },
    /// Send Commander frames from this terminal's keyboard to an XBee on a serial port (the
    /// thesis's computer remote); the robot's `hexapod-remote serial` receives them.
    VirtualCommander {
        /// The serial device of the sending XBee.
        #[arg(long)]
        port: String,
        /// Baud rate.
        #[arg(long, default_value_t = 38400)]
        baud: u32,
    },
}

fn main() -> std::process::ExitCode {
    match run(Cli::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            // The whole chain on one line, without a backtrace: a message a person can act on.
            eprintln!("hexapod-remote: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<()> {
    let domain = resolve_domain(cli.domain.as_deref());
    match cli.command {
        Command::Serial { port, baud, config } => {
            let config = load_config(config.as_deref())?;
            let ipc = open(&domain)?;
            serial::run(&ipc, &port, baud, config)
        }
        Command::Script {
            file,
            grace_s,
            quiet,
            clock,
        } => {
            let scenario = hexapod_remote::scenario::Scenario::load(&file)
                .with_context(|| format!("cannot play {}", file.display()))?;
            let ipc = open(&domain)?;
            script::run(&ipc, scenario, grace_s, quiet, clock)
        }
        Command::Keyboard { config } => {
            let config = load_config(config.as_deref())?;
            let ipc = open(&domain)?;
            keyboard::run_keyboard(&ipc, config)
        }
        Command::Gamepad {
            device,
            mapping,
            list,
        } => {
            if list {
                return gamepad::list();
            }
            let mapping = GamepadMapping::load_or_default(mapping.as_deref())
                .context("loading the gamepad mapping (--mapping)")?;
            gamepad::check_device(device.as_deref())?;
            let ipc = open(&domain)?;
            gamepad::run(&ipc, device.as_deref(), mapping)
        }
        Command::VirtualCommander { port, baud } => {
            let ipc = open(&domain)?;
            keyboard::run_virtual_commander(&ipc, &port, baud)
        }
    }
}

fn load_config(path: Option<&std::path::Path>) -> anyhow::Result<MappingConfig> {
    // The library's error names the file and the key; the context says which option to fix.
    MappingConfig::load_or_default(path).context("loading the stick and button mapping (--config)")
}

fn open(domain: &str) -> anyhow::Result<Ipc> {
    Ipc::open("remote", domain).with_context(|| format!("cannot join domain `{domain}`"))
}
