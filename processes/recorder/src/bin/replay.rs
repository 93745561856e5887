//! `hexapod-replay FILE`: publishes a recording's services onto iceoryx2 again with their
//! original timing, so a process can be run against recorded inputs.
//!
//! The shell only: it streams the file with the library (`RecordingStream`, put in log-time
//! order by `Reorder` within a bounded look-ahead, so memory does not grow with the file), asks
//! the library's `Schedule` when each message is due, waits on a WaitSet until then
//! (SIGINT/SIGTERM end it) and sends. A loop reads the file again for each pass.

use std::collections::BTreeMap;
use std::io::Write as _;
use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result, bail};
use clap::Parser;
use hexapod_recorder::live::AnyPublisher;
use hexapod_recorder::read::RecordingStream;
use hexapod_recorder::replay::{REORDER_LAG_NS, Reorder, ReplayError, Schedule};
use hexapod_recorder::{Recorded, TopicFilter};
use hexapod_types::ipc::{Ipc, resolve_domain};
use hexapod_types::time::monotonic_ns;
use iceoryx2::prelude::CallbackProgression;
use iceoryx2::waitset::WaitSetRunResult;

/// Publish a recorded MCAP file's hexapod services again, with the original timing.
#[derive(Debug, Parser)]
#[command(name = "hexapod-replay", version)]
struct Args {
    /// The recording (.mcap, complete or cut short by a kill).
    file: PathBuf,
    /// Speed factor: 2 plays twice as fast, 0.5 at half speed.
    #[arg(long, default_value_t = 1.0)]
    rate: f64,
    /// Replay only these topics (comma separated; `prefix*` matches a prefix).
    #[arg(long, value_delimiter = ',')]
    topics: Vec<String>,
    /// Start again from the beginning after the end, until stopped.
    #[arg(long = "loop")]
    looping: bool,
    /// Send with fresh sequence numbers and stamps (origins carried) instead of the recorded headers.
    #[arg(long)]
    restamp: bool,
    /// The domain to publish in (iceoryx2 prefix).
    #[arg(long, env = "HEXAPOD_DOMAIN")]
    domain: Option<String>,
    /// Wait before starting, milliseconds (gives subscribers time to connect).
    #[arg(long, default_value_t = 200)]
    start_delay_ms: u64,
    /// Keep the publishers alive this long after the last message, milliseconds, so readers
    /// can take what was sent (a dropped publisher takes its unread samples with it).
    #[arg(long, default_value_t = 500)]
    linger_ms: u64,
}

fn main() {
    if let Err(e) = run(Args::parse()) {
        eprintln!("hexapod-replay: error: {e:#}");
        std::process::exit(1);
    }
}

fn run(args: Args) -> Result<()> {
    let filter = TopicFilter::new(&args.topics);
    Schedule::starting_at(0, args.rate)
        .with_context(|| format!("replaying {}", args.file.display()))?;
    let open = || -> Result<(RecordingStream, Reorder)> {
        let mut stream = RecordingStream::open(&args.file, &filter)?;
        // The first look-ahead: its messages give the pass's start and the first publishers.
        let mut reorder = Reorder::default();
        let mut oldest = u64::MAX;
        for m in stream.by_ref() {
            let newest = m.log_time_ns;
            oldest = oldest.min(newest);
            reorder.push(m);
            if newest.saturating_sub(oldest) >= REORDER_LAG_NS {
                break;
            }
        }
        Ok((stream, reorder))
    };
    let (mut stream, mut reorder) = open()?;
    if reorder.is_empty() {
        return Err(ReplayError::Empty)
            .with_context(|| format!("replaying {}", args.file.display()));
    }
    let domain = resolve_domain(args.domain.as_deref());
    let ipc = Ipc::open("replay", &domain)
        .with_context(|| format!("opening the iceoryx2 node `replay` in domain `{domain}`"))?;
    let mut publishers: BTreeMap<String, AnyPublisher> = BTreeMap::new();
    let open_publisher =
        |publishers: &mut BTreeMap<String, AnyPublisher>, m: &Recorded| -> Result<()> {
            if !publishers.contains_key(&*m.topic) {
                let p = AnyPublisher::open(&ipc, m.message.kind(), &m.topic)
                    .with_context(|| format!("publishing on {}", m.topic))?;
                publishers.insert(m.topic.to_string(), p);
            }
            Ok(())
        };
    for m in reorder.held() {
        open_publisher(&mut publishers, m)?;
    }
    println!(
        "hexapod-replay: streaming {} at rate {} into domain `{domain}` ({} topics in its first second)",
        args.file.display(),
        args.rate,
        publishers.len(),
    );
    let _ = std::io::stdout().flush();

    let ws = ipc.waitset()?;
    // The WaitSet needs an attachment to wait on; the tick also paces progress lines.
    let tick = ws.attach_interval(Duration::from_secs(5)).map_err(|e| {
        anyhow::anyhow!("cannot attach the progress interval to the WaitSet: {e:?}")
    })?;
    let wait_until = |deadline_ns: u64, sent: u64| -> Result<bool> {
        loop {
            let now = monotonic_ns();
            if now >= deadline_ns {
                return Ok(true);
            }
            let r = ws
                .wait_and_process_once_with_timeout(
                    |id| {
                        if id.has_event_from(&tick) {
                            eprintln!("[replay] {sent} messages sent");
                        }
                        CallbackProgression::Continue
                    },
                    Duration::from_nanos(deadline_ns - now),
                )
                .map_err(|e| anyhow::anyhow!("waiting failed: {e:?}"))?;
            if matches!(
                r,
                WaitSetRunResult::Interrupt | WaitSetRunResult::TerminationRequest
            ) {
                return Ok(false);
            }
        }
    };
    if !wait_until(monotonic_ns() + args.start_delay_ms * 1_000_000, 0)? {
        return Ok(());
    }
    let mut sent = 0u64;
    let mut late_max_ns = 0u64;
    let mut stop = false;
    let mut first_pass = true;
    'passes: loop {
        let mut schedule: Option<Schedule> = None;
        let mut start = monotonic_ns();
        let mut in_pass = 0u64;
        loop {
            let next = match reorder.pop_ready() {
                Some(m) => Some(m),
                None => match stream.next() {
                    Some(m) => {
                        reorder.push(m);
                        continue;
                    }
                    None => reorder.pop(),
                },
            };
            let Some(m) = next else { break };
            let s = match &mut schedule {
                Some(s) => s,
                None => {
                    start = monotonic_ns();
                    schedule.insert(Schedule::starting_at(m.log_time_ns, args.rate)?)
                }
            };
            s.extend_to(m.log_time_ns);
            let due = start + s.offset_ns(m.log_time_ns);
            if !wait_until(due, sent)? {
                stop = true;
                break 'passes;
            }
            late_max_ns = late_max_ns.max(monotonic_ns().saturating_sub(due));
            open_publisher(&mut publishers, &m)?;
            if let Some(p) = publishers.get_mut(&*m.topic) {
                p.send(&m.message, args.restamp)
                    .with_context(|| format!("sending on {}", m.topic))?;
                sent += 1;
                in_pass += 1;
            }
        }
        if first_pass && let Some(why) = stream.stopped_early() {
            eprintln!(
                "hexapod-replay: note: the file ends early ({why}); replayed what is readable"
            );
        }
        first_pass = false;
        if !args.looping {
            break;
        }
        // The next pass starts one mean message period after this one's last message.
        let period_ns = schedule
            .as_ref()
            .map_or(0, |s| s.pass_ns() / in_pass.saturating_sub(1).max(1));
        (stream, reorder) = open()?;
        if !wait_until(monotonic_ns() + period_ns, sent)? {
            stop = true;
            break;
        }
    }
    if !stop {
        let _ = wait_until(monotonic_ns() + args.linger_ms * 1_000_000, sent)?;
    }
    println!(
        "hexapod-replay: sent {sent} messages (latest send {:.1} ms behind schedule)",
        late_max_ns as f64 / 1e6
    );
    if sent == 0 {
        bail!(
            "nothing was sent from {} (stopped before the first message was due)",
            args.file.display()
        );
    }
    Ok(())
}
