//! Benchmark binary: one hop of the event-driven pipeline against a plain Unix-domain socket.
//!
//! Two processes ping-pong a `FootTargets` (the stack's typical message) N times, first through
//! the project's IPC layer (iceoryx2 publish + notify, the peer woken by a WaitSet), then through
//! a `UnixStream` pair carrying the same bytes: what a hand-built stack would use. One-way latency
//! is half the round trip. It prints medians, the 99th percentile, the maximum and the ratio, all
//! measured in the same run so machine noise hits both alike.
//!
//! `cargo run --release -p hexapod-tests --bin hexapod-ipc-bench -- [--rounds N]`

use std::io::{Read, Write};
use std::os::unix::net::UnixStream;
use std::process::{Command, Stdio};

use anyhow::{Context, Result, bail};
use clap::Parser;
use hexapod_types::ipc::{Ipc, Svc};
use hexapod_types::time::monotonic_ns;
use hexapod_types::FootTargets;
use iceoryx2::prelude::{CallbackProgression, WaitSet};

#[derive(Parser, Debug)]
#[command(about = "iceoryx2 + event hop against a Unix-domain socket, same messages, same run")]
struct Args {
    /// Round trips per transport.
    #[arg(long, default_value_t = 5000)]
    rounds: usize,
    /// Internal: run as the echoing peer on this domain.
    #[arg(long, hide = true)]
    peer: Option<String>,
    /// Internal: the peer's socket fd number for the UDS part.
    #[arg(long, hide = true)]
    uds_fd: Option<i32>,
}

const PING: &str = "hexapod/bench/ping";
const PONG: &str = "hexapod/bench/pong";

fn wait_one(ws: &WaitSet<Svc>, ipc: &Ipc, sub: &hexapod_types::ipc::Subscriber<FootTargets>) -> Result<Option<FootTargets>> {
    let guard = ws.attach_notification(sub.listener()).map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let mut got = None;
    while got.is_none() {
        let r = ws
            .wait_and_process_once(|id| {
                if id.has_event_from(&guard) {
                    if let Ok(Some(m)) = sub.latest() {
                        got = Some(m);
                    }
                }
                CallbackProgression::Continue
            })
            .map_err(|e| anyhow::anyhow!("{e:?}"))?;
        if !matches!(r, iceoryx2::waitset::WaitSetRunResult::AllEventsHandled) {
            return Ok(None);
        }
    }
    let _ = ipc;
    Ok(got)
}

fn peer(domain: &str, rounds: usize) -> Result<()> {
    let ipc = Ipc::open("bench-peer", domain)?;
    let ping = ipc.subscriber::<FootTargets>(PING)?;
    let mut pong = ipc.publisher::<FootTargets>(PONG)?;
    let ws = ipc.waitset()?;
    for _ in 0..rounds + 1 {
        match wait_one(&ws, &ipc, &ping)? {
            Some(m) => {
                pong.send_as_is(m)?;
            }
            None => return Ok(()),
        }
    }
    Ok(())
}

fn percentiles(mut v: Vec<f64>) -> (f64, f64, f64) {
    v.sort_by(f64::total_cmp);
    let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
    (at(0.5), at(0.99), v[v.len() - 1])
}

fn main() -> Result<()> {
    let args = Args::parse();
    if let Some(domain) = &args.peer {
        if let Some(fd) = args.uds_fd {
            return uds_peer(fd, args.rounds);
        }
        return peer(domain, args.rounds);
    }
    if args.rounds == 0 {
        bail!("--rounds must be at least 1");
    }
    let exe = std::env::current_exe().context("locating this benchmark's executable")?;
    let domain = format!("bench{}", std::process::id());

    // iceoryx2 + event: the peer echoes every ping as a pong.
    let ipc = Ipc::open("bench", &domain)?;
    let mut ping = ipc.publisher::<FootTargets>(PING)?;
    let pong = ipc.subscriber::<FootTargets>(PONG)?;
    let mut child = Command::new(&exe)
        .args(["--peer", &domain, "--rounds", &args.rounds.to_string()])
        .stdin(Stdio::null())
        .spawn()
        .context("starting the echo peer")?;
    let ws = ipc.waitset()?;
    // Warm-up round: also waits until the peer is connected.
    loop {
        ping.publish(FootTargets::default(), 0)?;
        let guard = ws.attach_notification(pong.listener()).map_err(|e| anyhow::anyhow!("{e:?}"))?;
        let mut got = false;
        ws.wait_and_process_once_with_timeout(
            |id| {
                if id.has_event_from(&guard) && matches!(pong.latest(), Ok(Some(_))) {
                    got = true;
                }
                CallbackProgression::Continue
            },
            core::time::Duration::from_millis(100),
        )
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
        if got {
            break;
        }
    }
    let mut iox = Vec::with_capacity(args.rounds);
    for _ in 0..args.rounds {
        let t0 = monotonic_ns();
        ping.publish(FootTargets::default(), t0)?;
        if wait_one(&ws, &ipc, &pong)?.is_none() {
            bail!("interrupted");
        }
        iox.push((monotonic_ns() - t0) as f64 / 2e3);
    }
    let _ = child.wait();

    // Unix-domain socket: the same bytes, the peer blocked in read().
    let (mine, theirs) = UnixStream::pair().context("creating a socket pair")?;
    let fd = std::os::fd::AsRawFd::as_raw_fd(&theirs);
    nix::fcntl::fcntl(&theirs, nix::fcntl::FcntlArg::F_SETFD(nix::fcntl::FdFlag::empty()))
        .context("passing the socket to the peer")?;
    let mut child = Command::new(&exe)
        .args(["--peer", &domain, "--uds-fd", &fd.to_string(), "--rounds", &args.rounds.to_string()])
        .spawn()
        .context("starting the socket peer")?;
    drop(theirs);
    let mut s = mine;
    let msg = [0u8; core::mem::size_of::<FootTargets>()];
    let mut buf = msg;
    let mut uds = Vec::with_capacity(args.rounds);
    for i in 0..args.rounds + 1 {
        let t0 = monotonic_ns();
        s.write_all(&msg)?;
        s.read_exact(&mut buf)?;
        if i > 0 {
            uds.push((monotonic_ns() - t0) as f64 / 2e3);
        }
    }
    drop(s);
    let _ = child.wait();

    let (im, ip, ix) = percentiles(iox);
    let (um, up, ux) = percentiles(uds);
    println!("one-way latency of a {}-byte FootTargets, {} round trips each (us):", msg.len(), args.rounds);
    println!("  iceoryx2 + event (WaitSet wake-up): median {im:8.1}  p99 {ip:8.1}  max {ix:8.1}");
    println!("  unix-domain socket (blocking read): median {um:8.1}  p99 {up:8.1}  max {ux:8.1}");
    println!("  ratio of medians iceoryx2/uds: {:.2}", im / um);
    Ok(())
}

fn uds_peer(fd: i32, rounds: usize) -> Result<()> {
    use std::os::fd::FromRawFd;
    // The parent cleared close-on-exec on this descriptor for us; we own it from here on.
    #[allow(unsafe_code)]
    let mut s = unsafe { UnixStream::from_raw_fd(fd) };
    let mut buf = [0u8; core::mem::size_of::<FootTargets>()];
    for _ in 0..rounds + 1 {
        if s.read_exact(&mut buf).is_err() {
            return Ok(());
        }
        s.write_all(&buf)?;
    }
    Ok(())
}
