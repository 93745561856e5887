//! A small, controllable child for the launcher's own tests: it prints, exits, crashes, ignores
//! SIGTERM, publishes or only subscribes on a service, takes the terminal like a teleop, so the
//! tests need none of the real processes.
//!
//! An example rather than a `[[bin]]`: `cargo test -p hexapod-launch` builds it with the tests,
//! while release builds, `cargo install` and scripts/install-beaglebone never see it. The tests
//! find it in `target/<profile>/examples/` (`hexapod_test_support::example`) and put that folder
//! on the launcher's PATH. Its name has no `hexapod-` prefix, so that neither a `hexapod-*` glob
//! nor the binary of that name older builds left next to the launcher (which the launcher
//! would find before PATH) is ever taken for it.

use std::io::{Read, Write};
use std::os::fd::AsFd;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use clap::{Parser, Subcommand};
use hexapod_types::MotionCommand;
use hexapod_types::ipc::{Ipc, Svc, resolve_domain};
use iceoryx2::prelude::*;
use iceoryx2::service::messaging_pattern::MessagingPattern;
use nix::sys::signal::Signal;
use nix::sys::signalfd::SigSet;

/// Test child for hexapod-launch.
#[derive(Debug, Parser)]
#[command(about)]
struct Args {
    /// Append `<pid> <mode>` to this file at start (to count starts).
    #[arg(long, global = true)]
    mark: Option<PathBuf>,
    /// `sleep`: create this file once SIGTERM/SIGINT are handled (readiness for the launcher).
    #[arg(long, global = true)]
    ready_file: Option<PathBuf>,
    /// Domain (else HEXAPOD_DOMAIN).
    #[arg(long, global = true)]
    domain: Option<String>,
    #[command(subcommand)]
    mode: Mode,
}

#[derive(Debug, Subcommand)]
enum Mode {
    /// Print `line N` lines, then exit with the code.
    Print {
        #[arg(long, default_value_t = 3)]
        lines: u32,
        #[arg(long, default_value_t = 0)]
        interval_ms: u64,
        #[arg(long, default_value_t = 0)]
        exit: i32,
    },
    /// Run (sleeping) until SIGTERM/SIGINT, or exit 0 after --for-ms.
    Sleep {
        #[arg(long)]
        for_ms: Option<u64>,
    },
    /// Abort (SIGABRT) after a delay.
    Crash {
        #[arg(long, default_value_t = 100)]
        after_ms: u64,
    },
    /// Block SIGTERM and SIGINT and sleep forever: only SIGKILL ends it.
    Stubborn,
    /// Publish MotionCommands with `velocity_m_s[0]` = VALUE on SERVICE at 50 Hz until stopped;
    /// --abort-after-ms crashes it while it holds its iceoryx2 resources.
    Publish {
        service: String,
        #[arg(long, default_value_t = 1.0)]
        value: f64,
        #[arg(long)]
        abort_after_ms: Option<u64>,
    },
    /// Subscribe to MotionCommands on SERVICE (creating it, as a consumer that starts first
    /// does) and read them until stopped; never publishes.
    Subscribe { service: String },
    /// Exit 0 if the publish-subscribe SERVICE exists in the domain, else 3.
    CheckService { service: String },
    /// Print whether this process's group owns the terminal on stdin (teleop's keyboard needs
    /// it), then exit 0.
    Foreground {
        /// Ask about the controlling terminal (/dev/tty) instead of stdin.
        #[arg(long)]
        tty: bool,
    },
    /// Take the terminal on stdin like a teleop: raw mode, `screen: raw`, then a status line
    /// redrawn with `\r` every 0.1 s until a key arrives (or --for-ms), `screen: done`, exit 0.
    Screen {
        #[arg(long, default_value_t = 20_000)]
        for_ms: u64,
        /// Exit without restoring the terminal's mode, as a crashed teleop would.
        #[arg(long)]
        leave_raw: bool,
    },
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    if let Some(path) = &args.mark {
        let mut f = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)?;
        writeln!(f, "{} {:?}", std::process::id(), args.mode)?;
    }
    let domain = resolve_domain(args.domain.as_deref());
    match args.mode {
        Mode::Print {
            lines,
            interval_ms,
            exit,
        } => {
            for i in 1..=lines {
                println!("line {i}");
                eprintln!("err {i}");
                std::thread::sleep(Duration::from_millis(interval_ms));
            }
            std::process::exit(exit);
        }
        Mode::Sleep { for_ms } => {
            let ipc = Ipc::open("testchild-sleep", &domain)?;
            let start = Instant::now();
            let mut first = true;
            while ipc.node().wait(Duration::from_millis(20)).is_ok() {
                // iceoryx2 handles the stop signals from the first wait on.
                if first && let Some(path) = &args.ready_file {
                    std::fs::write(path, "ready\n")?;
                }
                first = false;
                if for_ms.is_some_and(|ms| start.elapsed() >= Duration::from_millis(ms)) {
                    break;
                }
            }
            println!("sleep done");
        }
        Mode::Crash { after_ms } => {
            println!("about to crash");
            std::thread::sleep(Duration::from_millis(after_ms));
            std::process::abort();
        }
        Mode::Stubborn => {
            let mut set = SigSet::empty();
            set.add(Signal::SIGTERM);
            set.add(Signal::SIGINT);
            set.thread_block()?;
            println!("ignoring SIGTERM");
            loop {
                std::thread::sleep(Duration::from_secs(1));
            }
        }
        Mode::Publish {
            service,
            value,
            abort_after_ms,
        } => {
            let ipc = Ipc::open("testchild-pub", &domain)?;
            let mut publisher = ipc.publisher::<MotionCommand>(&service)?;
            println!("publishing {value} on {service}");
            let start = Instant::now();
            while ipc.node().wait(Duration::from_millis(20)).is_ok() {
                let msg = MotionCommand {
                    velocity_m_s: [value, 0.0],
                    ..MotionCommand::default()
                };
                publisher.publish(msg, 0)?;
                if abort_after_ms.is_some_and(|ms| start.elapsed() >= Duration::from_millis(ms)) {
                    std::process::abort();
                }
            }
            println!("publisher stopping");
        }
        Mode::Subscribe { service } => {
            let ipc = Ipc::open("testchild-sub", &domain)?;
            let subscriber = ipc.subscriber::<MotionCommand>(&service)?;
            println!("subscribed to {service}");
            let mut read = 0;
            while ipc.node().wait(Duration::from_millis(20)).is_ok() {
                read += subscriber.drain(|_| {})?;
            }
            println!("subscriber stopping after {read} messages");
        }
        Mode::CheckService { service } => {
            let config = hexapod_types::ipc::domain_config(&domain)?;
            let name = ServiceName::new(&service)?;
            let exists = Svc::does_exist(&name, &config, MessagingPattern::PublishSubscribe)?;
            println!("service {service} exists: {exists}");
            std::process::exit(if exists { 0 } else { 3 });
        }
        Mode::Foreground { tty } => {
            let owner = if tty {
                let t = std::fs::File::open("/dev/tty")?;
                nix::unistd::tcgetpgrp(&t).ok()
            } else {
                nix::unistd::tcgetpgrp(std::io::stdin()).ok()
            };
            let ours = nix::unistd::getpgrp();
            println!("foreground: {}", owner == Some(ours));
        }
        Mode::Screen { for_ms, leave_raw } => {
            use nix::sys::termios::{self, SetArg, SpecialCharacterIndices};
            let mut tty = std::fs::File::from(std::io::stdin().as_fd().try_clone_to_owned()?);
            let saved = termios::tcgetattr(&tty)?;
            let mut raw = saved.clone();
            termios::cfmakeraw(&mut raw);
            // A read returns after 0.1 s without a key: the status line's refresh.
            raw.control_chars[SpecialCharacterIndices::VMIN as usize] = 0;
            raw.control_chars[SpecialCharacterIndices::VTIME as usize] = 1;
            termios::tcsetattr(&tty, SetArg::TCSANOW, &raw)?;
            let mut out = std::io::stdout().lock();
            write!(out, "screen: raw\r\n")?;
            out.flush()?;
            let start = Instant::now();
            let mut key = [0u8; 1];
            let mut n = 0u64;
            let got = loop {
                n += 1;
                write!(out, "\rstatus {n} ")?;
                out.flush()?;
                if tty.read(&mut key)? == 1 {
                    break Some(key[0]);
                }
                if start.elapsed() >= Duration::from_millis(for_ms) {
                    break None;
                }
            };
            match got {
                Some(k) => write!(out, "\r\nscreen: done (key {})\r\n", k.escape_ascii())?,
                None => write!(out, "\r\nscreen: done (no key)\r\n")?,
            }
            out.flush()?;
            if !leave_raw {
                termios::tcsetattr(&tty, SetArg::TCSANOW, &saved)?;
            }
        }
    }
    Ok(())
}
