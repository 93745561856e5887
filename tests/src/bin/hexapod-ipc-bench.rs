//! Benchmark binary: one hop of the event-driven pipeline against a plain Unix-domain socket,
//! the same message between the same two processes, in the same run.
//!
//! Two processes ping-pong a `FootTargets` (the stack's typical message, 272 bytes). Every round
//! does three round trips, in rotating order, so machine noise hits all three alike:
//! - `iceoryx2`: the project's IPC layer (`Publisher::publish` = shared-memory send + notify), the
//!   peer woken by a WaitSet on the subscriber's listener, exactly as every process of the stack
//!   waits; the answer comes back the same way.
//! - `uds-waitset`: a `UnixStream` carrying the same bytes, the socket attached to the same
//!   WaitSets (the peer's and the main side's): what a hand-built event-loop stack would do.
//! - `uds-blocking`: a `UnixStream`, the peer's thread blocked in `read()` and the main side
//!   blocked in `read()`: the cheapest possible socket hop.
//! - `iceoryx2-listener`: the project's IPC layer with both sides blocked in the listener's own
//!   `timed_wait` instead of a WaitSet (one syscall per wake-up instead of `epoll_wait` and the
//!   read): what a process with one input could do, keeping the WaitSet's semantics by hand (a
//!   timeout for its diagnostics, a look at the termination flag after each wake-up).
//!
//! One-way latency is half the round trip. With `--pace-us` the round trips are spaced like the
//! stack's 50 Hz control loop (20000), so both sides are asleep when a message arrives, as in the
//! running stack; without it they ping-pong back to back. WaitSet attachments are made once, not
//! per message (as in the processes).
//!
//! `cargo build --release -p hexapod-tests --bins && target/release/hexapod-ipc-bench [--rounds N] [--pace-us U]`

use std::io::{Read, Write};
use std::os::fd::AsRawFd;
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use anyhow::{Context, Result, anyhow, bail};
use clap::Parser;
use hexapod_types::FootTargets;
use hexapod_types::ipc::{Ipc, Publisher, Subscriber, Svc};
use hexapod_types::time::monotonic_ns;
use iceoryx2::prelude::{
    CallbackProgression, FileDescriptor, FileDescriptorBased, SynchronousMultiplexing, WaitSet,
};
use iceoryx2::waitset::WaitSetGuard;

#[derive(Parser, Debug)]
#[command(
    about = "iceoryx2 + event hop against a Unix-domain socket, same messages, same processes, same run"
)]
struct Args {
    /// Rounds (each one round trip per transport).
    #[arg(long, default_value_t = 5000)]
    rounds: usize,
    /// Pause before every round trip, microseconds (20000 = the 50 Hz control period).
    #[arg(long, default_value_t = 0)]
    pace_us: u64,
    /// Internal: run as the echoing peer on this domain, connecting to this socket path.
    #[arg(long, hide = true)]
    peer: Option<String>,
    /// Internal: the socket path for the peer.
    #[arg(long, hide = true)]
    socket: Option<PathBuf>,
}

const PING: &str = "hexapod/bench/ping";
const PONG: &str = "hexapod/bench/pong";
const PING_LISTENER: &str = "hexapod/bench/ping-listener";
const PONG_LISTENER: &str = "hexapod/bench/pong-listener";
const MSG_LEN: usize = core::mem::size_of::<FootTargets>();

/// A borrowed socket descriptor a WaitSet can wait on.
#[derive(Debug)]
struct Readable(FileDescriptor);

impl FileDescriptorBased for Readable {
    fn file_descriptor(&self) -> &FileDescriptor {
        &self.0
    }
}
impl SynchronousMultiplexing for Readable {}

fn readable(s: &UnixStream) -> Result<Readable> {
    FileDescriptor::non_owning_new(s.as_raw_fd())
        .map(Readable)
        .ok_or_else(|| anyhow!("the socket has no usable descriptor"))
}

/// A message with real content (not zeros), so nothing special is sent.
fn message() -> FootTargets {
    let mut m = FootTargets::default();
    for (i, f) in m.feet_m.iter_mut().enumerate() {
        *f = [0.1 + i as f64 * 0.01, -0.05, -0.11];
    }
    m.body_velocity_m_s = [0.05, 0.0];
    m.body_height_m = 0.11;
    m
}

fn to_bytes(m: &FootTargets) -> [u8; MSG_LEN] {
    // A fixed layout: the header and the body's numbers in order, enough to carry MSG_LEN bytes.
    let mut b = [0u8; MSG_LEN];
    let mut w = 0;
    let mut put = |x: &[u8]| {
        let n = x.len().min(MSG_LEN - w);
        b[w..w + n].copy_from_slice(&x[..n]);
        w += n;
    };
    put(&m.header.seq.to_le_bytes());
    put(&m.header.stamp_ns.to_le_bytes());
    put(&m.header.origin_ns.to_le_bytes());
    for f in &m.feet_m {
        for v in f {
            put(&v.to_le_bytes());
        }
    }
    put(&m.body_velocity_m_s[0].to_le_bytes());
    b
}

/// Waits on `ws` until `guard` fires; runs `on` for it. False on a termination request.
fn wait_for(
    ws: &WaitSet<Svc>,
    guard: &WaitSetGuard<Svc>,
    mut on: impl FnMut() -> bool,
) -> Result<bool> {
    let mut done = false;
    while !done {
        let r = ws
            .wait_and_process_once(|id| {
                if id.has_event_from(guard) && on() {
                    done = true;
                }
                CallbackProgression::Continue
            })
            .map_err(|e| anyhow!("{e:?}"))?;
        if !matches!(r, iceoryx2::waitset::WaitSetRunResult::AllEventsHandled) {
            return Ok(false);
        }
    }
    Ok(true)
}

fn peer(domain: &str, socket: &PathBuf) -> Result<()> {
    let ipc = Ipc::open("bench-peer", domain)?;
    let ping = ipc.subscriber::<FootTargets>(PING)?;
    let mut pong = ipc.publisher::<FootTargets>(PONG)?;
    let mut ev_sock = UnixStream::connect(socket).context("connecting the event-loop socket")?;
    let mut blk_sock = UnixStream::connect(socket).context("connecting the blocking socket")?;
    // The listener echo: a thread with its own node, blocked in the listener's timed_wait.
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let listening = {
        let (stop, domain) = (std::sync::Arc::clone(&stop), domain.to_string());
        std::thread::spawn(move || -> Result<()> {
            let ipc = Ipc::open("bench-peer-listener", &domain)?;
            let ping = ipc.subscriber::<FootTargets>(PING_LISTENER)?;
            let mut pong = ipc.publisher::<FootTargets>(PONG_LISTENER)?;
            while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                ping.listener()
                    .timed_wait(|_| {}, Duration::from_millis(100))
                    .map_err(|e| anyhow!("{e:?}"))?;
                let _ = ping.drain(|m| {
                    let _ = pong.send_as_is(m);
                });
            }
            Ok(())
        })
    };
    // The blocking echo: a thread of this same process, blocked in read().
    let blocking = std::thread::spawn(move || {
        let mut buf = [0u8; MSG_LEN];
        while blk_sock.read_exact(&mut buf).is_ok() {
            if blk_sock.write_all(&buf).is_err() {
                break;
            }
        }
    });
    let ws = ipc.waitset()?;
    let on_ping = ws
        .attach_notification(ping.listener())
        .map_err(|e| anyhow!("{e:?}"))?;
    let sock_fd = readable(&ev_sock)?;
    let on_sock = ws
        .attach_notification(&sock_fd)
        .map_err(|e| anyhow!("{e:?}"))?;
    let mut buf = [0u8; MSG_LEN];
    let mut closed = false;
    ws.wait_and_process(|id| {
        if id.has_event_from(&on_ping) {
            let _ = ping.drain(|m| {
                let _ = pong.send_as_is(m);
            });
        }
        if id.has_event_from(&on_sock) {
            match ev_sock.read_exact(&mut buf) {
                Ok(()) => {
                    if ev_sock.write_all(&buf).is_err() {
                        closed = true;
                    }
                }
                Err(_) => closed = true,
            }
        }
        if closed {
            CallbackProgression::Stop
        } else {
            CallbackProgression::Continue
        }
    })
    .map_err(|e| anyhow!("{e:?}"))?;
    let _ = blocking.join();
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let _ = listening.join();
    Ok(())
}

fn percentiles(mut v: Vec<f64>) -> (f64, f64, f64) {
    if v.is_empty() {
        return (0.0, 0.0, 0.0);
    }
    let (m, p, x) = hexapod_recorder::report::percentiles(&mut v);
    (m, p, x)
}

/// The peer, stopped (SIGTERM, SIGKILL after 2 s) when the run ends, also on an error.
struct StopOnDrop(Child);
impl Drop for StopOnDrop {
    fn drop(&mut self) {
        hexapod_test_support::stop_child(&mut self.0, Duration::from_secs(2));
    }
}

/// This run's own domain: it holds the process id, so nothing of anyone else's matches it.
fn own_domain() -> String {
    format!("bench{}", std::process::id())
}

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    let leader = args.peer.is_none();
    let result = run(&args);
    // Clean exits of both nodes leave nothing; a peer that had to be killed leaves its node's
    // files, which the leader removes (once both processes are gone).
    if leader {
        hexapod_test_support::remove_domain_files(&own_domain());
    }
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("hexapod-ipc-bench: error: {e:#}");
            std::process::ExitCode::from(1)
        }
    }
}

fn run(args: &Args) -> Result<()> {
    if let Some(domain) = &args.peer {
        let socket = args
            .socket
            .as_ref()
            .context("--socket is required with --peer")?;
        return peer(domain, socket);
    }
    if args.rounds == 0 {
        bail!("--rounds must be at least 1");
    }
    let exe = std::env::current_exe().context("locating this benchmark's executable")?;
    let domain = own_domain();
    let socket =
        std::env::temp_dir().join(format!("hexapod-ipc-bench-{}.sock", std::process::id()));
    let _ = std::fs::remove_file(&socket);
    let listener = UnixListener::bind(&socket).context("binding the socket")?;

    let ipc = Ipc::open("bench", &domain)?;
    let mut ping: Publisher<FootTargets> = ipc.publisher::<FootTargets>(PING)?;
    let pong: Subscriber<FootTargets> = ipc.subscriber::<FootTargets>(PONG)?;
    let mut ping_l: Publisher<FootTargets> = ipc.publisher::<FootTargets>(PING_LISTENER)?;
    let pong_l: Subscriber<FootTargets> = ipc.subscriber::<FootTargets>(PONG_LISTENER)?;
    let child = Command::new(&exe)
        .args(["--peer", &domain, "--socket"])
        .arg(&socket)
        .stdin(Stdio::null())
        .spawn()
        .context("starting the echo peer")?;
    let mut child = StopOnDrop(child);
    let (mut ev_sock, _) = listener
        .accept()
        .context("accepting the peer's event-loop socket")?;
    let (mut blk_sock, _) = listener
        .accept()
        .context("accepting the peer's blocking socket")?;
    let _ = std::fs::remove_file(&socket);

    let ws = ipc.waitset()?;
    let on_pong = ws
        .attach_notification(pong.listener())
        .map_err(|e| anyhow!("{e:?}"))?;
    let sock_fd = readable(&ev_sock)?;
    let on_sock = ws
        .attach_notification(&sock_fd)
        .map_err(|e| anyhow!("{e:?}"))?;

    // Warm-up: until the peer's subscriber is connected, a ping can go unanswered.
    let mut connected = false;
    for _ in 0..100 {
        ping.publish(message(), 0)?;
        let mut got = false;
        ws.wait_and_process_once_with_timeout(
            |id| {
                if id.has_event_from(&on_pong) && matches!(pong.latest(), Ok(Some(_))) {
                    got = true;
                }
                CallbackProgression::Continue
            },
            Duration::from_millis(100),
        )
        .map_err(|e| anyhow!("{e:?}"))?;
        if got {
            connected = true;
            break;
        }
    }
    if !connected {
        bail!("the peer never answered on iceoryx2");
    }
    let mut connected = false;
    for _ in 0..100 {
        ping_l.publish(message(), 0)?;
        pong_l
            .listener()
            .timed_wait(|_| {}, Duration::from_millis(100))
            .map_err(|e| anyhow!("{e:?}"))?;
        if matches!(pong_l.latest(), Ok(Some(_))) {
            connected = true;
            break;
        }
    }
    if !connected {
        bail!("the peer's listener thread never answered");
    }
    // Drain late answers of the warm-up.
    std::thread::sleep(Duration::from_millis(50));
    let _ = pong.latest();
    let _ = pong_l.latest();

    let msg = message();
    let bytes = to_bytes(&msg);
    let mut buf = [0u8; MSG_LEN];
    let (mut iox, mut uev, mut ublk, mut ilst) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for round in 0..args.rounds {
        for k in 0..4 {
            // Paced: every round trip starts from both processes asleep, as in the stack.
            if args.pace_us > 0 {
                std::thread::sleep(Duration::from_micros(args.pace_us));
            }
            match (round + k) % 4 {
                0 => {
                    let t0 = monotonic_ns();
                    ping.publish(msg, t0)?;
                    let ok = wait_for(&ws, &on_pong, || matches!(pong.latest(), Ok(Some(_))))?;
                    if !ok {
                        bail!("interrupted");
                    }
                    iox.push((monotonic_ns() - t0) as f64 / 2e3);
                }
                1 => {
                    let t0 = monotonic_ns();
                    ev_sock.write_all(&bytes)?;
                    let mut err = None;
                    let ok = wait_for(&ws, &on_sock, || match ev_sock.read_exact(&mut buf) {
                        Ok(()) => true,
                        Err(e) => {
                            err = Some(e);
                            true
                        }
                    })?;
                    if let Some(e) = err {
                        return Err(e).context("event-loop socket");
                    }
                    if !ok {
                        bail!("interrupted");
                    }
                    uev.push((monotonic_ns() - t0) as f64 / 2e3);
                }
                2 => {
                    let t0 = monotonic_ns();
                    blk_sock.write_all(&bytes)?;
                    blk_sock.read_exact(&mut buf)?;
                    ublk.push((monotonic_ns() - t0) as f64 / 2e3);
                }
                _ => {
                    let t0 = monotonic_ns();
                    ping_l.publish(msg, t0)?;
                    let mut got = false;
                    for _ in 0..50 {
                        pong_l
                            .listener()
                            .timed_wait(|_| {}, Duration::from_millis(100))
                            .map_err(|e| anyhow!("{e:?}"))?;
                        if matches!(pong_l.latest(), Ok(Some(_))) {
                            got = true;
                            break;
                        }
                    }
                    if !got {
                        bail!("no answer on the listener path within 5 s");
                    }
                    ilst.push((monotonic_ns() - t0) as f64 / 2e3);
                }
            }
        }
    }
    // Detach before the socket closes (the WaitSet still holds its descriptor), then close, which
    // ends the peer.
    drop(on_sock);
    drop(on_pong);
    drop(ev_sock);
    drop(blk_sock);
    // The peer ends on the closed sockets; give it time to clean up before StopOnDrop.
    for _ in 0..100 {
        if let Ok(Some(_)) = child.0.try_wait() {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    drop(child);
    drop(ws);
    drop(ping);
    drop(pong);
    drop(ping_l);
    drop(pong_l);
    drop(ipc);

    let (im, ip, ix) = percentiles(iox);
    let (em, ep, ex) = percentiles(uev);
    let (bm, bp, bx) = percentiles(ublk);
    let (lm, lp, lx) = percentiles(ilst);
    println!(
        "one-way latency of a {MSG_LEN}-byte FootTargets between the same two processes, {} rounds, {} (us):",
        args.rounds,
        if args.pace_us > 0 {
            format!("{} us pause before every round trip", args.pace_us)
        } else {
            "back to back".to_string()
        }
    );
    println!("  iceoryx2 + event (WaitSet wake-up): median {im:8.1}  p99 {ip:8.1}  max {ix:8.1}");
    println!("  unix socket, same WaitSets        : median {em:8.1}  p99 {ep:8.1}  max {ex:8.1}");
    println!("  unix socket, blocking read()      : median {bm:8.1}  p99 {bp:8.1}  max {bx:8.1}");
    println!("  iceoryx2, listener timed_wait     : median {lm:8.1}  p99 {lp:8.1}  max {lx:8.1}");
    println!(
        "  ratio of medians iceoryx2 / socket-in-WaitSet: {:.2}; iceoryx2 / blocking socket: {:.2}; iceoryx2 WaitSet / listener timed_wait: {:.2}",
        im / em,
        im / bm,
        im / lm
    );
    Ok(())
}
