//! `hexapod-record`: records every `hexapod/*` service of a domain to MCAP.
//!
//! The shell only: arguments, the iceoryx2 ports, one WaitSet loop. It opens the fixed services
//! at start, discovers the rest (`hexapod/diag/*`, anything new under `hexapod/` with a known
//! type) on a WaitSet interval, and re-creates the WaitSet with every listener when services are
//! added. Writing, flushing, splitting and the Foxglove view are the library's `Recorder`.
//! SIGINT/SIGTERM end the WaitSet loop and the file is finished with its summary.

use std::collections::{BTreeMap, BTreeSet};
use std::io::Write as _;
use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result, bail};
use clap::Parser;
use hexapod_recorder::live::{AnySubscriber, discover};
use hexapod_recorder::{Kind, RecordError, Recorder, RecorderOptions, TopicFilter};
use hexapod_types::clock::{ClockFollower, ClockMode};
use hexapod_types::ipc::{Ipc, Shutdown, resolve_domain, spawn_periodic};
use hexapod_types::time::monotonic_ns;
use hexapod_types::{RobotDescription, clock_phase, services};
use iceoryx2::prelude::CallbackProgression;
use std::sync::mpsc::Receiver;

/// Record every hexapod service of a domain to an MCAP file (opens in Foxglove, 3D included).
#[derive(Debug, Parser)]
#[command(name = "hexapod-record", version)]
struct Args {
    /// Output file; default: a new file under logs/ named by the UTC date and time.
    #[arg(short = 'o', long = "output")]
    output: Option<PathBuf>,
    /// Record only these topics (comma separated; `prefix*` matches a prefix, e.g. hexapod/diag/*).
    #[arg(long, value_delimiter = ',')]
    topics: Vec<String>,
    /// Start a new file (NAME_000.mcap, NAME_001.mcap, ...) when the current one reaches this size.
    #[arg(long, value_name = "MB")]
    split_size: Option<f64>,
    /// Start a new file when the current one spans this many seconds of messages.
    #[arg(long, value_name = "S")]
    split_duration: Option<f64>,
    /// The process set's domain (iceoryx2 prefix).
    #[arg(long, env = "HEXAPOD_DOMAIN")]
    domain: Option<String>,
    /// Robot description for the 3D view (default: the built-in PhantomX Mark II).
    #[arg(long, value_name = "FILE")]
    robot: Option<PathBuf>,
    /// Replace PATH if it exists (default: write PATH-1.mcap, PATH-2.mcap, ... next to it).
    #[arg(long)]
    overwrite: bool,
    /// Do not write the Foxglove 3D topics (foxglove/tf, foxglove/scene).
    #[arg(long)]
    no_foxglove: bool,
    /// Most Foxglove 3D updates per second of message time.
    #[arg(long, default_value_t = 30.0)]
    scene_rate: f64,
    /// Flush interval in milliseconds (at most 1000: a kill loses at most this much).
    #[arg(long, default_value_t = 500, value_parser = clap::value_parser!(u64).range(10..=1000))]
    flush_ms: u64,
    /// Drain every subscriber on this interval, milliseconds, instead of waking on each message
    /// (0: wake on each, as before). 20 ms is one control period at 50 Hz: ~50 wake-ups a second
    /// instead of ~580 for the sim set; nothing is lost (each subscriber buffers 64 samples,
    /// 640 ms of a 100 Hz service), and log times are the messages' own stamps, not the drain's.
    #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u64).range(0..=100))]
    drain_ms: u64,
    /// How often to look for new services, milliseconds. The fixed services and the stack's
    /// own processes' diagnostics are subscribed at start; a scan reads every service's static
    /// config (4 ms in release for a sim set, 0.1 % of a core at 1 s), so 5 s by default.
    #[arg(long, default_value_t = 5000, value_parser = clap::value_parser!(u64).range(50..=60000))]
    rescan_ms: u64,
    /// real: drain on the wall clock (--drain-ms). sim: follow the sim-plant's simulated clock
    /// (hexapod_types::clock): drain every service at each tick's INPUT phase, then answer, so a
    /// set running faster than real time loses nothing (the answers themselves,
    /// `hexapod/sim/ack/*`, are not recorded; the clock is).
    #[arg(
        long,
        env = "HEXAPOD_CLOCK",
        default_value = "real",
        value_name = "real|sim"
    )]
    clock: ClockMode,
    /// Seconds between progress lines on stderr (0: none).
    #[arg(long, default_value_t = 10.0)]
    progress_s: f64,
}

fn main() {
    if let Err(e) = run(Args::parse()) {
        eprintln!("hexapod-record: error: {e:#}");
        std::process::exit(1);
    }
}

fn run(args: Args) -> Result<()> {
    let domain = resolve_domain(args.domain.as_deref());
    let filter = TopicFilter::new(&args.topics);
    let robot = if args.no_foxglove {
        None
    } else {
        Some(RobotDescription::from_arg(args.robot.as_deref())?)
    };
    let path = match args.output {
        Some(p) => p,
        None => {
            let dir = PathBuf::from("logs");
            std::fs::create_dir_all(&dir)
                .with_context(|| format!("cannot create {}", dir.display()))?;
            dir.join(format!("{}.mcap", utc_stamp()))
        }
    };
    let mb = |v: f64| (v * 1e6) as u64;
    if args.split_size.is_some_and(|v| !v.is_finite() || v <= 0.0)
        || args
            .split_duration
            .is_some_and(|v| !v.is_finite() || v <= 0.0)
    {
        bail!("--split-size and --split-duration must be positive");
    }
    let mut metadata = BTreeMap::new();
    metadata.insert("domain".to_string(), domain.clone());
    metadata.insert(
        "monotonic_ns_at_start".to_string(),
        monotonic_ns().to_string(),
    );
    metadata.insert("unix_ns_at_start".to_string(), unix_ns().to_string());
    metadata.insert(
        "clock".to_string(),
        "log_time and publish_time are CLOCK_MONOTONIC ns (the message stamp)".to_string(),
    );
    if let Some(r) = &robot {
        metadata.insert("robot".to_string(), r.name.clone());
    }
    let split = args.split_size.is_some() || args.split_duration.is_some();
    let opts = RecorderOptions {
        split_size_bytes: args.split_size.map(mb),
        split_duration_ns: args.split_duration.map(|s| (s * 1e9) as u64),
        filter: filter.clone(),
        robot,
        metadata,
        overwrite: args.overwrite,
        scene_rate_hz: args.scene_rate,
        ..RecorderOptions::default()
    };
    let mut recorder = Recorder::create(&path, opts)?;
    let ipc = Ipc::open("recorder", &domain)
        .with_context(|| format!("opening the iceoryx2 node `recorder` in domain `{domain}`"))?;

    let mut subs: Vec<AnySubscriber> = Vec::new();
    let mut known: BTreeSet<String> = BTreeSet::new();
    let mut wanted: Vec<(String, Kind)> = services::ALL
        .iter()
        .filter_map(|(name, _)| Kind::for_service(name).map(|k| (name.to_string(), k)))
        .collect();
    // The stack's own diagnostics from the start, not from the first scan after each process
    // appears; discovery is then for services nobody here knows of.
    wanted.extend(
        services::PROCESSES
            .iter()
            .map(|p| (services::diag(p), Kind::Diagnostics)),
    );
    wanted.extend(discover(&domain, "hexapod/")?);
    // With a drain interval nothing waits on a subscriber: no listeners (each would cost every
    // publish of the set a notification, and this loop a read to clear it).
    let listen = args.drain_ms == 0 && args.clock == ClockMode::Real;
    let follower = match args.clock {
        ClockMode::Real => None,
        ClockMode::Sim => Some(
            ClockFollower::new(&ipc, clock_phase::bit(clock_phase::INPUT))
                .context("following the simulated clock")?,
        ),
    };
    open_new(&ipc, &filter, &mut subs, &mut known, wanted, listen);
    let actual = recorder
        .current_path()
        .map(|p| p.display().to_string())
        .unwrap_or_default();
    if !args.overwrite && actual != path.display().to_string() && !split {
        eprintln!(
            "hexapod-record: {} exists; writing {actual} instead (--overwrite replaces it)",
            path.display()
        );
    }
    println!(
        "hexapod-record: recording {} services of domain `{domain}` to {actual}",
        subs.len()
    );
    let _ = std::io::stdout().flush();

    let scans = spawn_discovery(domain.clone(), Duration::from_millis(args.rescan_ms))?;
    let mut progress = Progress::new(args.progress_s);
    loop {
        let ws = ipc.waitset()?;
        let mut guards = Vec::with_capacity(subs.len());
        if listen {
            for s in &subs {
                let Some(l) = s.listener() else {
                    anyhow::bail!("{} was opened without a listener", s.service());
                };
                guards.push(
                    ws.attach_notification(l)
                        .map_err(|e| anyhow::anyhow!("cannot wait on {}: {e:?}", s.service()))?,
                );
            }
        }
        let on_clock = match &follower {
            Some(f) => Some(
                hexapod_types::ipc::Woken::attach(&ws, f.listener())
                    .map_err(|e| anyhow::anyhow!("cannot wait on the clock: {e}"))?,
            ),
            None => None,
        };
        let drain_tick = match args.drain_ms {
            _ if follower.is_some() => None,
            0 => None,
            ms => Some(ws.attach_interval(Duration::from_millis(ms)).map_err(|e| {
                anyhow::anyhow!("cannot attach the drain interval to the WaitSet: {e:?}")
            })?),
        };
        let flush_tick = ws
            .attach_interval(Duration::from_millis(args.flush_ms))
            .map_err(|e| {
                anyhow::anyhow!("cannot attach the flush interval to the WaitSet: {e:?}")
            })?;
        let rescan_tick = ws
            .attach_interval(Duration::from_millis(args.rescan_ms))
            .map_err(|e| {
                anyhow::anyhow!("cannot attach the rescan interval to the WaitSet: {e:?}")
            })?;
        let mut failure: Option<anyhow::Error> = None;
        let mut found: Vec<(String, Kind)> = Vec::new();
        let end = ipc.run(&ws, |id| {
            for (g, s) in guards.iter().zip(&subs) {
                if id.has_event_from(g)
                    && let Err(e) = drain_into(s, &mut recorder, None)
                {
                    failure = Some(e);
                    return CallbackProgression::Stop;
                }
            }
            if let Some(t) = &drain_tick
                && id.has_event_from(t)
                && let Err(e) = drain_all(&subs, &mut recorder, None)
            {
                failure = Some(e);
                return CallbackProgression::Stop;
            }
            // The flush tick reads every service the listeners wait for: one iceoryx2 left deaf
            // (hexapod_types::ipc::Woken) is read again within flush_ms. The clock is a Woken.
            if listen
                && id.has_event_from(&flush_tick)
                && let Err(e) = drain_all(&subs, &mut recorder, None)
            {
                failure = Some(e);
                return CallbackProgression::Stop;
            }
            if let (Some(f), Some(g)) = (&follower, &on_clock)
                && g.is(id)
                && let Some(c) = f.next(&ipc)
            {
                if let Err(e) = drain_all(&subs, &mut recorder, Some(c.now_ns)) {
                    failure = Some(e);
                    return CallbackProgression::Stop;
                }
                f.answer(&ipc, &c, 0);
            }
            if id.has_event_from(&flush_tick) {
                if let Err(e) = recorder.flush() {
                    failure = Some(e.into());
                    return CallbackProgression::Stop;
                }
                progress.tick(&recorder);
            }
            if id.has_event_from(&rescan_tick) {
                // The discovery thread's latest scan, if one arrived (cheap: no scanning here).
                let mut latest = None;
                while let Ok(scan) = scans.try_recv() {
                    latest = Some(scan);
                }
                match latest {
                    Some(Ok(list)) => {
                        found = list
                            .into_iter()
                            .filter(|(n, _)| !known.contains(n) && filter.matches(n))
                            .collect();
                        if !found.is_empty() {
                            return CallbackProgression::Stop;
                        }
                    }
                    Some(Err(e)) => ipc.fault(&format!("service discovery failed: {e}")),
                    None => {}
                }
            }
            CallbackProgression::Continue
        })?;
        drop(guards);
        drop(drain_tick);
        drop(on_clock);
        if let Some(e) = failure {
            return Err(e);
        }
        if end != Shutdown::Stopped {
            break;
        }
        let names = open_new(&ipc, &filter, &mut subs, &mut known, found, listen);
        // Printed once subscribed: from here on nothing published on it is missed.
        for name in names {
            eprintln!("[recorder] new service {name}");
        }
    }
    // What arrived between the last wake-up and the signal.
    let sim_now = follower.as_ref().map(|_| hexapod_types::time::now_ns());
    drain_all(&subs, &mut recorder, sim_now)?;
    let stats = recorder.finish()?;
    let files: Vec<String> = stats
        .files
        .iter()
        .map(|p| p.display().to_string())
        .collect();
    // iceoryx2 reports a signal that interrupts the wait as Interrupt whichever it was (SIGINT or
    // SIGTERM), so the text does not name it.
    println!(
        "hexapod-record: finished: wrote {} messages ({} from services), {:.2} MB to {}",
        stats.messages,
        stats.service_messages,
        stats.bytes as f64 / 1e6,
        files.join(", ")
    );
    Ok(())
}

/// One discovery scan: the services found, or why scanning failed.
type Scan = Result<Vec<(String, Kind)>, String>;

/// Scans the domain on a thread of its own (`hexapod_types::ipc::spawn_periodic`): a scan reads
/// every service's static config, which must not stall the loop; the loop picks the latest scan
/// up on its own tick.
fn spawn_discovery(domain: String, every: Duration) -> Result<Receiver<Scan>> {
    spawn_periodic("discovery", every, move || {
        discover(&domain, "hexapod/").map_err(|e| e.to_string())
    })
    .context("starting the discovery thread")
}

fn open_new(
    ipc: &Ipc,
    filter: &TopicFilter,
    subs: &mut Vec<AnySubscriber>,
    known: &mut BTreeSet<String>,
    wanted: Vec<(String, Kind)>,
    listen: bool,
) -> Vec<String> {
    let mut opened = Vec::new();
    for (name, kind) in wanted {
        if known.contains(&name) || !filter.matches(&name) {
            continue;
        }
        // The lockstep's answers are the clock's business, not the run's: known, not recorded
        // (left unknown, every rescan found them new and rebuilt the WaitSet).
        if name.starts_with(services::SIM_ACK_PREFIX) {
            known.insert(name);
            continue;
        }
        // One service that cannot be opened (another type under the same name, no subscriber
        // slot left) is a fault, not the end of the recording of all the others.
        match AnySubscriber::open(ipc, kind, &name, listen) {
            Ok(sub) => {
                subs.push(sub);
                opened.push(name.clone());
            }
            Err(e) => ipc.fault(&format!("not recording {name}: {e}")),
        }
        known.insert(name);
    }
    opened
}

fn drain_all(subs: &[AnySubscriber], recorder: &mut Recorder, sim_now: Option<u64>) -> Result<()> {
    subs.iter()
        .try_for_each(|s| drain_into(s, recorder, sim_now))
}

/// How far a message's stamp may be from the simulated time it is drained at and still be
/// taken as simulated time (a set in sim time runs a tick in about a millisecond, so a second
/// is thousands of ticks; processes off the clock, the launcher, stamp with CLOCK_MONOTONIC,
/// which is hours or days away).
const SIM_STAMP_SLACK_NS: u64 = 10_000_000_000;

fn drain_into(s: &AnySubscriber, recorder: &mut Recorder, sim_now: Option<u64>) -> Result<()> {
    let mut err: Option<RecordError> = None;
    let service = s.service().to_string();
    s.drain(|m| {
        let written = match sim_now {
            None => recorder.write(&service, &m, monotonic_ns()),
            Some(now) => {
                let stamp = m.header().stamp_ns;
                let on_clock = stamp != 0 && stamp.abs_diff(now) <= SIM_STAMP_SLACK_NS;
                recorder.write_logged(&service, &m, if on_clock { stamp } else { now })
            }
        };
        if err.is_none()
            && let Err(e) = written
        {
            err = Some(e);
        }
    })?;
    match err {
        Some(e) => Err(e.into()),
        None => Ok(()),
    }
}

/// Progress lines: size, messages and rate, every few seconds.
struct Progress {
    every_ns: u64,
    last_ns: u64,
    last_messages: u64,
}

impl Progress {
    fn new(every_s: f64) -> Self {
        Self {
            every_ns: (every_s.max(0.0) * 1e9) as u64,
            last_ns: monotonic_ns(),
            last_messages: 0,
        }
    }

    fn tick(&mut self, r: &Recorder) {
        let now = monotonic_ns();
        if self.every_ns == 0 || now.saturating_sub(self.last_ns) < self.every_ns {
            return;
        }
        let s = r.stats();
        let rate = (s.messages - self.last_messages) as f64 / ((now - self.last_ns) as f64 / 1e9);
        eprintln!(
            "[recorder] {:.2} MB, {} messages ({rate:.0}/s) -> {}",
            s.bytes as f64 / 1e6,
            s.messages,
            r.current_path()
                .map(|p| p.display().to_string())
                .unwrap_or_default()
        );
        self.last_ns = now;
        self.last_messages = s.messages;
    }
}

fn unix_ns() -> u128 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0)
}

/// `YYYYMMDD-HHMMSS` in UTC, for default file names.
fn utc_stamp() -> String {
    let u = hexapod_types::time::UtcDateTime::from_system_time(std::time::SystemTime::now());
    format!(
        "{:04}{:02}{:02}-{:02}{:02}{:02}",
        u.year, u.month, u.day, u.hour, u.minute, u.second
    )
}
