//! Benchmark binary: end-to-end and per-hop latency of the running stack, gait tick jitter and
//! CPU time per process per tick, from one live run of the real processes.
//!
//! It starts the real chain in a fresh domain: `hexapod-record` (to a temporary MCAP),
//! `hexapod-sim-plant wire --pty` (18 simulated AX-12A on a pseudo-terminal),
//! `hexapod-servo-bus run --transport direct`, `hexapod-ik`, `hexapod-gait --rate 50` and
//! `hexapod-remote serial` on a pseudo-terminal this program feeds Commander frames into (30 Hz,
//! as the real remote sends, each frame up to 20 ms late at random so it meets the gait's tick at
//! every phase; the stick moves a little every frame so every frame changes the command). Between the servo-bus and the sim-plant sits a byte relay of this program (a
//! second pty pair): it time-stamps every goal-position SYNC_WRITE the moment its bytes come out
//! of the servo-bus's side of the pty, which is the "bytes leaving for the wire" moment no
//! message carries, and checks its goals against the JointTargets that caused it.
//!
//! After the run it reads the MCAP and prints, for the measurement window (after a warm-up):
//! per hop `stamp - origin` and stamp-to-stamp figures (median, p99, max), end to end from the
//! frame's arrival to the SYNC_WRITE, the gait's tick jitter (periods and lateness against the
//! ideal grid), each process's Diagnostics timing
//! and its CPU time per gait tick (from `/proc/<pid>/task/*/schedstat`).
//!
//! `cargo build --release -p hexapod-tests --bins` (and the stack's binaries), then
//! `target/release/hexapod-latency-bench --duration 25`.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{Read, Write};
use std::os::fd::OwnedFd;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::Parser;
use hexapod_recorder::{AnyMessage, TopicFilter, read_recording};
use hexapod_types::time::monotonic_ns;
use hexapod_types::{RobotDescription, read_fixed_text, services};
use nix::fcntl::OFlag;
use nix::sys::signal::{Signal, kill};
use nix::sys::termios::{SetArg, cfmakeraw, tcgetattr, tcsetattr};
use nix::unistd::Pid;

/// End-to-end latency of the live stack, from Commander bytes to the SYNC_WRITE on the wire.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Args {
    /// Seconds of measurement (after the warm-up).
    #[arg(long, default_value_t = 25.0)]
    duration: f64,
    /// Seconds of walking before the measurement starts (servo catch-up, gait start).
    #[arg(long, default_value_t = 3.0)]
    warmup: f64,
    /// Gait control rate, Hz.
    #[arg(long, default_value_t = 50)]
    rate: u32,
    /// Commander frames per second written into the remote's pty.
    #[arg(long, default_value_t = 30.0)]
    frame_hz: f64,
    /// Each frame is sent up to this many ms late (uniform, pseudo-random): 30 Hz frames against
    /// 50 Hz ticks would otherwise meet the tick at only three fixed phases, set by chance at
    /// start-up, and the tick wait would depend on that chance. The real remote's clock is not
    /// the gait's, so every phase occurs.
    #[arg(long, default_value_t = 20.0)]
    frame_dither_ms: f64,
    /// Folder of the stack's binaries [default: this program's folder].
    #[arg(long)]
    bin_dir: Option<PathBuf>,
    /// Keep the run folder (recording, process logs) here instead of a temporary one.
    #[arg(long)]
    keep: Option<PathBuf>,
    /// Pin the robot set (recorder, imu, servo-bus, ik, gait, remote) to this one CPU with
    /// `taskset`, as on the BeagleBone's single core; the sim-plant, which stands in for the
    /// servos and the sensor, and this program's own threads go to the other CPUs, so the figure
    /// is the set's own. Without it nothing is pinned.
    #[arg(long, value_name = "CPU")]
    pin: Option<usize>,
    /// How the servo-bus reaches the servos: `direct` (one READ per servo per cycle) or
    /// `arbotix` (through the ArbotiX-M relay at 115200 baud, one SYNC_READ per cycle), as
    /// launch/robot.toml runs the robot; the sim-plant answers as that relay.
    #[arg(long, default_value = "direct", value_parser = ["direct", "arbotix"])]
    transport: String,
}

/// A goal-position SYNC_WRITE seen on the servo-bus's side of the pty.
#[derive(Debug, Clone)]
struct SyncWrite {
    /// CLOCK_MONOTONIC when the read that brought its first byte returned.
    at_ns: u64,
    /// Goal ticks by joint index (`leg * 3 + joint`), `None` for joints not in the packet.
    goals: [Option<u16>; 18],
}

/// The children, killed if the bench fails half-way.
struct Stack {
    children: Vec<(String, Child)>,
    /// `--pin`: the robot set's CPU and the list of the others (for the sim-plant).
    pin: Option<(String, String)>,
}

impl Drop for Stack {
    fn drop(&mut self) {
        // SIGTERM first, so each process removes its iceoryx2 node's files.
        for (_, c) in self.children.iter_mut().rev() {
            hexapod_test_support::stop_child(c, Duration::from_secs(2));
        }
    }
}

impl Stack {
    fn spawn(
        &mut self,
        dir: &Path,
        name: &str,
        exe: &Path,
        args: &[&str],
        domain: &str,
    ) -> Result<u32> {
        let log = File::create(dir.join(format!("{name}.log")))
            .with_context(|| format!("creating {name}.log"))?;
        let err = log.try_clone().context("log file")?;
        // taskset execs the program in its own process: the pid is the program's.
        let mut cmd = match self.cpus_for(name) {
            Some(cpus) => {
                let mut c = Command::new("taskset");
                c.arg("-c").arg(cpus).arg(exe);
                c
            }
            None => Command::new(exe),
        };
        let child = cmd
            .args(args)
            .env("HEXAPOD_DOMAIN", domain)
            .env("RUST_LOG", "warn")
            .stdin(Stdio::null())
            .stdout(log)
            .stderr(err)
            .spawn()
            .with_context(|| format!("starting {}", exe.display()))?;
        let pid = child.id();
        self.children.push((name.to_string(), child));
        Ok(pid)
    }

    /// Signals `name` and waits up to `timeout` for it, then kills it.
    fn stop(&mut self, name: &str, sig: Signal, timeout: Duration) {
        let Some(i) = self.children.iter().position(|(n, _)| n == name) else {
            return;
        };
        let (_, mut c) = self.children.remove(i);
        let _ = kill(Pid::from_raw(c.id() as i32), sig);
        let until = Instant::now() + timeout;
        while Instant::now() < until {
            if let Ok(Some(_)) = c.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        eprintln!("[bench] {name} did not stop within {timeout:?}: killed");
        let _ = c.kill();
        let _ = c.wait();
    }

    /// The `taskset -c` list for process `name`, if pinning: the sim-plant stands in for the
    /// hardware and goes to the other CPUs, every other process to the robot's one.
    fn cpus_for(&self, name: &str) -> Option<&str> {
        self.pin.as_ref().map(|(robot, others)| {
            if name == "sim-plant" {
                others.as_str()
            } else {
                robot.as_str()
            }
        })
    }

    fn check_alive(&mut self) -> Result<()> {
        for (name, c) in &mut self.children {
            if let Ok(Some(st)) = c.try_wait() {
                bail!("{name} exited early ({st}); see its log");
            }
        }
        Ok(())
    }
}

/// Waits (bench set-up only, bounded) until `cond` holds.
fn wait_until(what: &str, timeout: Duration, mut cond: impl FnMut() -> bool) -> Result<()> {
    let until = Instant::now() + timeout;
    while !cond() {
        if Instant::now() > until {
            bail!("timed out waiting for {what}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    Ok(())
}

fn log_has(dir: &Path, name: &str, text: &str) -> bool {
    std::fs::read_to_string(dir.join(format!("{name}.log")))
        .map(|s| s.contains(text))
        .unwrap_or(false)
}

/// A pty pair in raw mode: the master as a File, the slave's path, and the slave held open (so
/// the master never reads EIO while the process on the slave side reopens it).
fn raw_pty() -> Result<(File, String, File)> {
    let master = nix::pty::posix_openpt(OFlag::O_RDWR | OFlag::O_NOCTTY).context("posix_openpt")?;
    nix::pty::grantpt(&master).context("grantpt")?;
    nix::pty::unlockpt(&master).context("unlockpt")?;
    let name = nix::pty::ptsname_r(&master).context("ptsname")?;
    let slave = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(&name)
        .with_context(|| format!("opening {name}"))?;
    make_raw(&slave)?;
    Ok((File::from(OwnedFd::from(master)), name, slave))
}

fn make_raw(f: &File) -> Result<()> {
    let mut t = tcgetattr(f).context("tcgetattr")?;
    cfmakeraw(&mut t);
    tcsetattr(f, SetArg::TCSANOW, &t).context("tcsetattr")?;
    Ok(())
}

/// Finds goal-position SYNC_WRITEs (`FF FF FE LEN 83 1E ...`) in the servo-bus's output stream.
#[derive(Debug, Default)]
struct SyncWriteScanner {
    buf: Vec<u8>,
    /// Arrival time of the first byte of `buf` at each offset where a read's bytes start.
    chunks: Vec<(usize, u64)>,
}

impl SyncWriteScanner {
    fn arrival(&self, offset: usize) -> u64 {
        self.chunks
            .iter()
            .rev()
            .find(|(o, _)| *o <= offset)
            .map(|(_, t)| *t)
            .unwrap_or(0)
    }

    fn feed(&mut self, bytes: &[u8], at_ns: u64, ids: &[u8; 18], out: &mut Vec<SyncWrite>) {
        self.chunks.push((self.buf.len(), at_ns));
        self.buf.extend_from_slice(bytes);
        let mut consumed = 0;
        loop {
            let rest = &self.buf[consumed..];
            let Some(i) = rest.windows(3).position(|w| w == [0xFF, 0xFF, 0xFE]) else {
                // keep a possible partial header
                consumed = self.buf.len().saturating_sub(2).max(consumed);
                break;
            };
            let start = consumed + i;
            if self.buf.len() < start + 5 {
                consumed = start;
                break;
            }
            let len = usize::from(self.buf[start + 3]);
            let total = 4 + len;
            if self.buf[start + 4] != 0x83 || len < 4 {
                consumed = start + 2;
                continue;
            }
            if self.buf.len() < start + total {
                consumed = start;
                break;
            }
            let params = &self.buf[start + 5..start + total - 1];
            if params.len() >= 2 && params[0] == 30 && params[1] >= 2 {
                let dlen = usize::from(params[1]);
                let mut goals = [None; 18];
                for e in params[2..].chunks_exact(1 + dlen) {
                    if let Some(j) = ids.iter().position(|id| *id == e[0]) {
                        goals[j] = Some(u16::from_le_bytes([e[1], e[2]]));
                    }
                }
                out.push(SyncWrite {
                    at_ns: self.arrival(start),
                    goals,
                });
            }
            consumed = start + total;
        }
        self.buf.drain(..consumed);
        self.chunks = self
            .chunks
            .iter()
            // Filter first: the subtraction must not run for a consumed chunk (it overflows).
            .filter(|(o, _)| *o >= consumed)
            .map(|(o, t)| (*o - consumed, *t))
            .collect();
        // the chunk holding the new first byte
        if self.chunks.first().is_none_or(|(o, _)| *o > 0) && !self.buf.is_empty() {
            self.chunks.insert(0, (0, at_ns));
        }
    }
}

/// Copies bytes between the servo-bus's pty and the sim-plant's, time-stamping SYNC_WRITEs.
fn start_relay(
    bus_master: File,
    plant_pty: &Path,
    ids: [u8; 18],
    seen: Arc<Mutex<Vec<SyncWrite>>>,
) -> Result<()> {
    let plant = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(plant_pty)
        .with_context(|| format!("opening the plant's pty {}", plant_pty.display()))?;
    make_raw(&plant)?;
    let mut plant_w = plant.try_clone().context("pty handle")?;
    let mut plant_r = plant;
    let mut bus_r = bus_master.try_clone().context("pty handle")?;
    let mut bus_w = bus_master;
    std::thread::Builder::new()
        .name("relay-out".into())
        .spawn(move || {
            let mut scanner = SyncWriteScanner::default();
            let mut buf = [0u8; 1024];
            let mut found = Vec::new();
            loop {
                let n = match bus_r.read(&mut buf) {
                    Ok(0) | Err(_) => {
                        std::thread::sleep(Duration::from_millis(5));
                        continue;
                    }
                    Ok(n) => n,
                };
                let t = monotonic_ns();
                if plant_w.write_all(&buf[..n]).is_err() {
                    return;
                }
                scanner.feed(&buf[..n], t, &ids, &mut found);
                if !found.is_empty()
                    && let Ok(mut s) = seen.lock()
                {
                    s.append(&mut found);
                }
            }
        })
        .context("starting the relay")?;
    std::thread::Builder::new()
        .name("relay-in".into())
        .spawn(move || {
            let mut buf = [0u8; 1024];
            loop {
                let n = match plant_r.read(&mut buf) {
                    Ok(0) | Err(_) => {
                        std::thread::sleep(Duration::from_millis(5));
                        continue;
                    }
                    Ok(n) => n,
                };
                if bus_w.write_all(&buf[..n]).is_err() {
                    return;
                }
            }
        })
        .context("starting the relay")?;
    Ok(())
}

/// A Commander frame: left stick forward (walking), right stick a little right (turning), the
/// forward value alternating by one step each frame so every frame is a new command.
fn commander_frame(i: u64) -> [u8; 8] {
    let left_v: u8 = 128 + 70 + (i % 2) as u8 * 4;
    let mut f = [0xFF, 128, 128 + 30, left_v, 128, 0, 0, 0];
    let sum = f[1..7].iter().fold(0u8, |a, b| a.wrapping_add(*b));
    f[7] = 255u8.wrapping_sub(sum);
    f
}

/// The 1-minute load average, as text.
/// Pins this process (and the threads it starts afterwards) to `cpus`.
fn pin_self(cpus: &[usize]) -> Result<()> {
    let mut set = nix::sched::CpuSet::new();
    for c in cpus {
        set.set(*c).context("a CPU number")?;
    }
    nix::sched::sched_setaffinity(Pid::from_raw(0), &set).context("pinning the bench's threads")
}

fn loadavg() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|s| s.split_whitespace().next().map(str::to_string))
        .unwrap_or_else(|| "?".into())
}

/// CPU time (ns) of all threads of `pid`, from schedstat.
fn cpu_ns(pid: u32) -> Option<u64> {
    let mut total = 0;
    for t in std::fs::read_dir(format!("/proc/{pid}/task")).ok()? {
        let path = t.ok()?.path().join("schedstat");
        let s = std::fs::read_to_string(path).ok()?;
        total += s.split_whitespace().next()?.parse::<u64>().ok()?;
    }
    Some(total)
}

#[derive(Debug, Default, Clone, Copy)]
struct Stats {
    n: usize,
    median: f64,
    p99: f64,
    max: f64,
}

fn stats(mut v: Vec<f64>) -> Stats {
    if v.is_empty() {
        return Stats::default();
    }
    let (median, p99, max) = hexapod_recorder::report::percentiles(&mut v);
    Stats {
        n: v.len(),
        median,
        p99,
        max,
    }
}

fn row(label: &str, s: Stats, unit: &str) {
    println!(
        "  {label:<58} n={:<5} median {:>9.3}  p99 {:>9.3}  max {:>9.3} {unit}",
        s.n, s.median, s.p99, s.max
    );
}

fn ms(ns: u64) -> f64 {
    ns as f64 / 1e6
}

/// This run's own domain: it holds the process id, so nothing of anyone else's matches it.
fn own_domain() -> String {
    format!("lat{}", std::process::id())
}

fn main() -> std::process::ExitCode {
    let result = run();
    // Clean exits leave nothing; a process that had to be killed leaves its node's files, which
    // this removes once the whole stack is gone.
    hexapod_test_support::remove_domain_files(&own_domain());
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("hexapod-latency-bench: error: {e:#}");
            std::process::ExitCode::from(1)
        }
    }
}

fn run() -> Result<()> {
    let args = Args::parse();
    let valid = args.duration > 0.0
        && args.warmup >= 0.0
        && args.frame_hz > 0.0
        && args.frame_dither_ms >= 0.0
        && args.frame_dither_ms < 1e3 / args.frame_hz;
    if !valid {
        bail!(
            "--duration and --frame-hz must be positive, --warmup not negative, --frame-dither-ms below the frame period"
        );
    }
    let bin_dir = match &args.bin_dir {
        Some(d) => d.clone(),
        None => hexapod_test_support::binary_dir().context("locating this program's folder")?,
    };
    let exe = |n: &str| bin_dir.join(n);
    for n in [
        "hexapod-record",
        "hexapod-imu",
        "hexapod-sim-plant",
        "hexapod-servo-bus",
        "hexapod-ik",
        "hexapod-gait",
        "hexapod-remote",
    ] {
        if !exe(n).is_file() {
            bail!(
                "{} not found: build the stack first (cargo build --release)",
                exe(n).display()
            );
        }
    }
    let pid = std::process::id();
    let domain = own_domain();
    let dir = match &args.keep {
        Some(d) => d.clone(),
        None => std::env::temp_dir().join(format!("hexapod-latency-{pid}")),
    };
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let mcap = dir.join("run.mcap");
    let _ = std::fs::remove_file(&mcap);
    let plant_pty = dir.join("plant.pty");
    let desc = RobotDescription::phantomx();
    let ids = desc.servo_ids();

    let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
    let pin = match args.pin {
        None => None,
        Some(cpu) if cpu >= cpus || cpus < 2 => bail!(
            "--pin {cpu}: this machine has CPUs 0..{} and the sim-plant needs one besides the robot's",
            cpus.saturating_sub(1)
        ),
        Some(cpu) => {
            let others: Vec<String> = (0..cpus)
                .filter(|c| *c != cpu)
                .map(|c| c.to_string())
                .collect();
            // this program's relay and frame feeder stand in for hardware too
            let set: Vec<usize> = (0..cpus).filter(|c| *c != cpu).collect();
            pin_self(&set)?;
            Some((cpu.to_string(), others.join(",")))
        }
    };
    let mut stack = Stack {
        children: Vec::new(),
        pin,
    };
    let mut pids: BTreeMap<&str, u32> = BTreeMap::new();
    let mcap_s = mcap.to_string_lossy().to_string();
    pids.insert(
        "recorder",
        stack.spawn(
            &dir,
            "recorder",
            &exe("hexapod-record"),
            &["-o", &mcap_s, "--overwrite"],
            &domain,
        )?,
    );
    wait_until("the recorder's file", Duration::from_secs(10), || {
        mcap.exists()
    })?;
    // As launch/sim-wire.toml runs it: the real imu process fusing the plant's raw readings,
    // started before the plant so it hears the first one.
    pids.insert(
        "imu",
        stack.spawn(
            &dir,
            "imu",
            &exe("hexapod-imu"),
            &["sim", "--no-mag", "--bias-seconds", "0.5"],
            &domain,
        )?,
    );
    let plant_s = plant_pty.to_string_lossy().to_string();
    pids.insert(
        "sim-plant",
        stack.spawn(
            &dir,
            "sim-plant",
            &exe("hexapod-sim-plant"),
            &if args.transport == "arbotix" {
                vec!["wire", "--pty", &plant_s, "--arbotix"]
            } else {
                vec!["wire", "--pty", &plant_s]
            },
            &domain,
        )?,
    );
    wait_until("the plant's pty", Duration::from_secs(10), || {
        plant_pty.exists()
    })?;

    let seen = Arc::new(Mutex::new(Vec::new()));
    let (bus_master, bus_slave_name, _bus_slave) = raw_pty()?;
    start_relay(bus_master, &plant_pty, ids, Arc::clone(&seen))?;
    pids.insert(
        "servo-bus",
        stack.spawn(
            &dir,
            "servo-bus",
            &exe("hexapod-servo-bus"),
            &[
                "run",
                "--port",
                &bus_slave_name,
                "--transport",
                &args.transport,
                "--rate",
                &args.rate.to_string(),
            ],
            &domain,
        )?,
    );
    wait_until(
        "the servo-bus to find the servos",
        Duration::from_secs(15),
        || log_has(&dir, "servo-bus", "all 18 servos found"),
    )?;
    pids.insert(
        "ik",
        stack.spawn(&dir, "ik", &exe("hexapod-ik"), &[], &domain)?,
    );
    wait_until("the ik", Duration::from_secs(10), || {
        log_has(&dir, "ik", "[ik] domain")
    })?;
    pids.insert(
        "gait",
        stack.spawn(
            &dir,
            "gait",
            &exe("hexapod-gait"),
            &["--rate", &args.rate.to_string()],
            &domain,
        )?,
    );
    std::thread::sleep(Duration::from_millis(500));
    let (mut cmdr_master, cmdr_slave_name, _cmdr_slave) = raw_pty()?;
    pids.insert(
        "remote",
        stack.spawn(
            &dir,
            "remote",
            &exe("hexapod-remote"),
            &["serial", "--port", &cmdr_slave_name],
            &domain,
        )?,
    );
    wait_until("the remote", Duration::from_secs(10), || {
        log_has(&dir, "remote", "waiting for Commander frames")
    })?;
    stack.check_alive()?;
    eprintln!(
        "[bench] stack up in domain `{domain}` ({}): walking {:.0} s warm-up + {:.0} s measured",
        dir.display(),
        args.warmup,
        args.duration
    );

    // Feed frames at the Commander's pace from a timer thread; record each write's time.
    let written = Arc::new(Mutex::new(Vec::<u64>::new()));
    let stop = Arc::new(AtomicBool::new(false));
    let feeder = {
        let (written, stop) = (Arc::clone(&written), Arc::clone(&stop));
        let period = Duration::from_secs_f64(1.0 / args.frame_hz);
        let dither = Duration::from_secs_f64(args.frame_dither_ms.clamp(0.0, 1e3) / 1e3);
        std::thread::Builder::new()
            .name("commander".into())
            .spawn(move || {
                let start = Instant::now();
                let mut i = 0u64;
                let mut rng: u64 = 0x9E37_79B9_7F4A_7C15;
                while !stop.load(Ordering::Relaxed) {
                    let f = commander_frame(i);
                    let t = monotonic_ns();
                    if cmdr_master.write_all(&f).is_err() {
                        return;
                    }
                    if let Ok(mut w) = written.lock() {
                        w.push(t);
                    }
                    i += 1;
                    // xorshift: a fixed, reproducible sequence of offsets in [0, dither)
                    rng ^= rng << 13;
                    rng ^= rng >> 7;
                    rng ^= rng << 17;
                    let late = dither.mul_f64((rng >> 11) as f64 / (1u64 << 53) as f64);
                    let next = start + period * (i as u32) + late;
                    if let Some(d) = next.checked_duration_since(Instant::now()) {
                        std::thread::sleep(d);
                    }
                }
            })
            .context("starting the frame feeder")?
    };

    std::thread::sleep(Duration::from_secs_f64(args.warmup));
    let load0 = loadavg();
    let win_start = monotonic_ns();
    let cpu0: BTreeMap<&str, Option<u64>> = pids.iter().map(|(n, p)| (*n, cpu_ns(*p))).collect();
    let run_start = Instant::now();
    while run_start.elapsed().as_secs_f64() < args.duration {
        std::thread::sleep(Duration::from_millis(200));
        stack.check_alive()?;
    }
    let cpu1: BTreeMap<&str, Option<u64>> = pids.iter().map(|(n, p)| (*n, cpu_ns(*p))).collect();
    let win_end = monotonic_ns();
    let load1 = loadavg();
    stop.store(true, Ordering::Relaxed);
    let _ = feeder.join();

    // Stop the chain upstream first; the servo-bus sits down meanwhile; the recorder last.
    for n in ["remote", "gait", "ik"] {
        stack.stop(n, Signal::SIGINT, Duration::from_secs(5));
    }
    // SIGTERM: it sits down (over the relay, still running) and turns torque off, like on the robot.
    stack.stop("servo-bus", Signal::SIGTERM, Duration::from_secs(8));
    stack.stop("sim-plant", Signal::SIGINT, Duration::from_secs(5));
    stack.stop("recorder", Signal::SIGINT, Duration::from_secs(10));
    drop(stack);

    let rec = read_recording(&mcap, &TopicFilter::all()).context("reading the recording")?;
    let seen = seen.lock().map(|s| s.clone()).unwrap_or_default();
    let written = written.lock().map(|w| w.clone()).unwrap_or_default();
    println!(
        "machine: {cpus} CPUs online, load average (1 min) {load0} at the start of the window, {load1} at its end"
    );
    analyse(
        &args, &rec, &seen, &written, win_start, win_end, &cpu0, &cpu1,
    );
    if args.keep.is_none() {
        let _ = std::fs::remove_dir_all(&dir);
    }
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn analyse(
    args: &Args,
    rec: &hexapod_recorder::Recording,
    seen: &[SyncWrite],
    written: &[u64],
    win_start: u64,
    win_end: u64,
    cpu0: &BTreeMap<&str, Option<u64>>,
    cpu1: &BTreeMap<&str, Option<u64>>,
) {
    let in_win = |t: u64| t >= win_start && t <= win_end;
    let mut commands = Vec::new();
    let mut feet = Vec::new();
    let mut joints = Vec::new();
    let mut states = Vec::new();
    let mut diags: BTreeMap<String, Vec<hexapod_types::Diagnostics>> = BTreeMap::new();
    for m in &rec.messages {
        match &m.message {
            AnyMessage::MotionCommand(c) if &*m.topic == services::MOTION_COMMAND => {
                commands.push(c.header)
            }
            AnyMessage::FootTargets(f) => feet.push(f.header),
            AnyMessage::JointTargets(j) => joints.push((j.header, j.goal_ticks)),
            AnyMessage::ServoStates(s) => states.push(s.header),
            AnyMessage::Diagnostics(d) if in_win(d.header.stamp_ns) => diags
                .entry(read_fixed_text(&d.process).to_string())
                .or_default()
                .push(*d),
            _ => {}
        }
    }
    feet.sort_by_key(|h| h.stamp_ns);
    joints.sort_by_key(|(h, _)| h.stamp_ns);

    println!(
        "hexapod-latency-bench: {:.0} s measured after {:.0} s warm-up, gait at {} Hz, servo-bus {}, Commander frames at {:.0} Hz (each up to {:.0} ms late, pseudo-random)",
        ms(win_end - win_start) / 1e3,
        args.warmup,
        args.rate,
        args.transport,
        args.frame_hz,
        args.frame_dither_ms
    );
    println!("all times CLOCK_MONOTONIC, in ms unless stated; n = samples in the window");

    // 1. Hops.
    println!("\nper hop:");
    // frame bytes written by the bench -> the remote's read (its origin stamp)
    let origins: Vec<u64> = commands
        .iter()
        .filter(|h| in_win(h.origin_ns))
        .map(|h| h.origin_ns)
        .collect();
    let delivery: Vec<f64> = origins
        .iter()
        .filter_map(|o| {
            let i = written.partition_point(|w| w <= o);
            (i > 0).then(|| ms(o - written[i - 1]))
        })
        .collect();
    row(
        "frame written to pty -> remote reads it (origin)",
        stats(delivery),
        "ms",
    );
    row(
        "remote: origin -> MotionCommand published",
        stats(
            commands
                .iter()
                .filter(|h| in_win(h.stamp_ns))
                .map(|h| ms(h.stamp_ns - h.origin_ns))
                .collect(),
        ),
        "ms",
    );
    // first FootTargets carrying each origin: the frame's first effect
    let mut first_use: HashMap<u64, u64> = HashMap::new();
    for h in &feet {
        first_use.entry(h.origin_ns).or_insert(h.stamp_ns);
    }
    let fresh: Vec<(u64, u64)> = first_use
        .iter()
        .filter(|(o, s)| **o != 0 && in_win(**s))
        .map(|(o, s)| (*o, *s))
        .collect();
    row(
        "origin -> FootTargets (first tick using the frame; incl. tick wait)",
        stats(fresh.iter().map(|(o, s)| ms(s - o)).collect()),
        "ms",
    );
    row(
        "origin -> FootTargets (every tick, as hexapod-report)",
        stats(
            feet.iter()
                .filter(|h| h.origin_ns != 0 && in_win(h.stamp_ns))
                .map(|h| ms(h.stamp_ns - h.origin_ns))
                .collect(),
        ),
        "ms",
    );
    row(
        "origin -> JointTargets (every tick, as hexapod-report)",
        stats(
            joints
                .iter()
                .filter(|(h, _)| h.origin_ns != 0 && in_win(h.stamp_ns))
                .map(|(h, _)| ms(h.stamp_ns - h.origin_ns))
                .collect(),
        ),
        "ms",
    );
    let feet_by_seq: HashMap<u64, u64> = feet.iter().map(|h| (h.seq, h.stamp_ns)).collect();
    let ik_hop: Vec<f64> = joints
        .iter()
        .filter(|(h, _)| in_win(h.stamp_ns))
        .filter_map(|(h, _)| {
            feet_by_seq
                .get(&h.seq)
                .map(|f| (h.stamp_ns - f) as f64 / 1e3)
        })
        .collect();
    row(
        "ik: FootTargets stamp -> JointTargets stamp",
        stats(ik_hop),
        "us",
    );

    // SYNC_WRITE matching: the first one after each JointTargets, before the next.
    let mut matched = 0usize;
    let mut goal_equal = 0usize;
    let mut sw_hop = Vec::new();
    let mut sw_after_tick = Vec::new();
    let mut e2e_fresh = Vec::new();
    let mut e2e_written = Vec::new();
    let mut sw_to_state = Vec::new();
    let fresh_set: HashMap<u64, u64> = fresh.iter().copied().collect();
    let states_sorted: Vec<u64> = {
        let mut v: Vec<u64> = states.iter().map(|h| h.stamp_ns).collect();
        v.sort_unstable();
        v
    };
    let mut n_joints_win = 0usize;
    for (k, (h, goals)) in joints.iter().enumerate() {
        if !in_win(h.stamp_ns) {
            continue;
        }
        n_joints_win += 1;
        let next = joints
            .get(k + 1)
            .map(|(n, _)| n.stamp_ns)
            .unwrap_or(u64::MAX);
        let i = seen.partition_point(|s| s.at_ns < h.stamp_ns);
        let Some(sw) = seen.get(i).filter(|s| s.at_ns < next) else {
            continue;
        };
        matched += 1;
        if sw
            .goals
            .iter()
            .zip(goals)
            .all(|(g, t)| g.is_none_or(|g| g == *t))
        {
            goal_equal += 1;
        }
        sw_hop.push((sw.at_ns - h.stamp_ns) as f64 / 1e3);
        if let Some(f) = feet_by_seq.get(&h.seq) {
            sw_after_tick.push(ms(sw.at_ns - f));
        }
        if fresh_set
            .get(&h.origin_ns)
            .is_some_and(|f| feet_by_seq.get(&h.seq) == Some(f))
        {
            e2e_fresh.push(ms(sw.at_ns - h.origin_ns));
            let wi = written.partition_point(|w| *w <= h.origin_ns);
            if wi > 0 {
                e2e_written.push(ms(sw.at_ns - written[wi - 1]));
            }
        }
        let si = states_sorted.partition_point(|s| *s < sw.at_ns);
        if let Some(s) = states_sorted.get(si) {
            sw_to_state.push(ms(s - sw.at_ns));
        }
    }
    row(
        "servo-bus: JointTargets stamp -> SYNC_WRITE bytes out of its pty",
        stats(sw_hop),
        "us",
    );
    row(
        "servo-bus: SYNC_WRITE out -> ServoStates stamp (18 reads over the pty)",
        stats(sw_to_state),
        "ms",
    );
    row(
        "origin -> ServoStates stamp (every cycle, as hexapod-report)",
        stats(
            states
                .iter()
                .filter(|h| h.origin_ns != 0 && in_win(h.stamp_ns))
                .map(|h| ms(h.stamp_ns - h.origin_ns))
                .collect(),
        ),
        "ms",
    );
    println!(
        "  SYNC_WRITEs matched to JointTargets: {matched} of {n_joints_win}; goals equal to the targets' ticks: {goal_equal}"
    );

    println!("\nend to end (Commander frame -> goal SYNC_WRITE bytes leaving the servo-bus):");
    row(
        "frame arrival (remote's origin stamp) -> SYNC_WRITE, incl. gait tick wait",
        stats(e2e_fresh),
        "ms",
    );
    row(
        "frame bytes written into the remote's pty -> SYNC_WRITE",
        stats(e2e_written),
        "ms",
    );
    row(
        "after the gait tick: FootTargets stamp -> SYNC_WRITE",
        stats(sw_after_tick),
        "ms",
    );

    // 2. Jitter and CPU.
    println!(
        "\ngait control tick (FootTargets stamp intervals, nominal {:.3} ms):",
        1e3 / f64::from(args.rate)
    );
    let nominal = 1e9 / f64::from(args.rate);
    let win_feet: Vec<u64> = feet
        .iter()
        .map(|h| h.stamp_ns)
        .filter(|t| in_win(*t))
        .collect();
    let periods: Vec<f64> = win_feet.windows(2).map(|w| (w[1] - w[0]) as f64).collect();
    row(
        "period",
        stats(periods.iter().map(|p| p / 1e6).collect()),
        "ms",
    );
    row(
        "|period - nominal| (jitter)",
        stats(periods.iter().map(|p| (p - nominal).abs() / 1e3).collect()),
        "us",
    );
    // Lateness against the ideal grid: a fixed-rate timer keeps its average, so single periods
    // alternate long and short around a late wake-up; how late each tick is against the best
    // (earliest) phase of the window says that directly.
    if let Some(first) = win_feet.first() {
        let offsets: Vec<f64> = win_feet
            .iter()
            .map(|t| {
                // the grid slot nearest to this tick, so a missed tick does not shift the rest
                let dt = (t - first) as f64;
                dt - (dt / nominal).round() * nominal
            })
            .collect();
        let earliest = offsets.iter().copied().fold(f64::INFINITY, f64::min);
        row(
            "tick lateness against the ideal-rate grid (earliest tick = 0)",
            stats(offsets.iter().map(|o| (o - earliest) / 1e3).collect()),
            "us",
        );
    }
    if let (Some(first), Some(last)) = (win_feet.first(), win_feet.last()) {
        let ideal = (last - first) as f64 / nominal;
        println!(
            "  ticks in window: {} (drift against the nominal rate: {:+.3} ticks)",
            win_feet.len(),
            (win_feet.len() - 1) as f64 - ideal
        );
    }
    let ticks = win_feet.len().max(1) as f64;

    println!(
        "\nper process: CPU time per gait tick (schedstat, all threads) and Diagnostics (per-second medians of the window):"
    );
    println!(
        "  {:<10} {:>12} {:>9} {:>14} {:>14} {:>12} {:>12}",
        "process",
        "cpu/tick us",
        "cpu %",
        "exec median us",
        "exec max us",
        "wakeups/s",
        "period med us"
    );
    let mut robot_ns = 0u64;
    for (name, c0) in cpu0 {
        let cpu = match (c0, cpu1.get(name).copied().flatten()) {
            (Some(a), Some(b)) => Some(b.saturating_sub(*a)),
            _ => None,
        };
        if *name != "sim-plant" {
            robot_ns += cpu.unwrap_or(0);
        }
        let d = diags.get(*name);
        let med = |f: fn(&hexapod_types::Diagnostics) -> f64| -> f64 {
            d.map(|v| stats(v.iter().map(f).collect()).median)
                .unwrap_or(f64::NAN)
        };
        let maxv = d
            .map(|v| {
                v.iter()
                    .map(|x| f64::from(x.exec_max_us))
                    .fold(0.0, f64::max)
            })
            .unwrap_or(f64::NAN);
        println!(
            "  {:<10} {:>12} {:>9} {:>14.1} {:>14.1} {:>12.1} {:>12.1}",
            name,
            cpu.map(|c| format!("{:.1}", c as f64 / 1e3 / ticks))
                .unwrap_or("-".into()),
            cpu.map(|c| format!("{:.2}", c as f64 * 100.0 / (win_end - win_start) as f64))
                .unwrap_or("-".into()),
            med(|x| f64::from(x.exec_median_us)),
            maxv,
            med(|x| f64::from(x.wakeups)),
            med(|x| f64::from(x.period_median_us)),
        );
    }
    println!(
        "  robot set (all but the sim-plant): {:.2} % of one core{}",
        robot_ns as f64 * 100.0 / (win_end - win_start) as f64,
        match args.pin {
            Some(cpu) => format!(", every process pinned to CPU {cpu} (taskset)"),
            None => ", not pinned".to_string(),
        }
    );
}
