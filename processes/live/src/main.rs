//! `hexapod-live`: serves a domain's services, the robot in 3D and the diagnostics to Foxglove
//! (Foxglove WebSocket protocol, `ws://127.0.0.1:8765` by default).
//!
//! The shell only: arguments, the server, the subscribers, one WaitSet loop. What is served is
//! the library's [`LiveCore`]; the server is the `foxglove` crate's.
//!
//! - The server listens first, so a taken port is an error at once (exit 1, with what to do),
//!   before anything of the domain is opened; with `--wait-for-port` (the process sets) it says
//!   so once, as a fault, and tries again every 2 s while the rest runs, so a second set on the
//!   machine neither fails nor restarts for its view. It runs on a tokio runtime of one worker
//!   thread.
//! - It subscribes to the fixed services at start and to every `hexapod/*` service of a known
//!   type as it appears (a discovery thread scans the domain every `--rescan-ms`, 5 s, so a slow
//!   scan never stalls the loop; the loop picks the latest scan up on its drain tick).
//! - It drains every subscriber on an interval (`--drain-ms`, a WaitSet interval; not a wake-up
//!   per message: 500 messages a second cost 50 wake-ups), and with no client connected only
//!   twice a second (the core's [`DrainClock`]); it hands each message to the core, which
//!   encodes it only if a client watches its topic.
//! - A client is never waited for: the server queues each client's messages (`--client-backlog`,
//!   dropping the oldest when full; a client whose control queue fills is disconnected), so a
//!   slow or dead client costs this process a queue and the control chain nothing: it is a
//!   subscriber only.
//! - SIGINT/SIGTERM end the loop; the server is stopped and the counters printed.

mod ports;

use std::collections::HashMap;
use std::io::Write as _;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use anyhow::{Context as _, Result, bail};
use clap::Parser;
use foxglove::{ChannelBuilder, Context, FoxgloveError, PartialMetadata, RawChannel, Schema};
use hexapod_live::{DrainClock, LiveConfig, LiveCore, Outlet};
use hexapod_types::RobotDescription;
use hexapod_types::ipc::{Ipc, discover, resolve_domain, spawn_periodic};
use hexapod_types::time::monotonic_ns;
use hexapod_viz::{ChannelSpec, Kind};
use iceoryx2::prelude::CallbackProgression;

use crate::ports::AnySubscriber;

/// Watch the hexapod live in Foxglove: every service, the robot in 3D and the diagnostics, over
/// the Foxglove WebSocket protocol (in Foxglove: Open connection, Foxglove WebSocket,
/// ws://127.0.0.1:8765).
#[derive(Debug, Parser)]
#[command(name = "hexapod-live", version)]
struct Args {
    /// Address and port to listen on: the robot's address (or 0.0.0.0) to watch it from a
    /// laptop; port 0 takes any free port (printed at start).
    #[arg(long, default_value = "127.0.0.1:8765", value_name = "ADDR:PORT")]
    bind: SocketAddr,
    /// The process set's domain (iceoryx2 prefix).
    #[arg(long, env = "HEXAPOD_DOMAIN")]
    domain: Option<String>,
    /// Robot description for the 3D view (default: the built-in PhantomX Mark II).
    #[arg(long, value_name = "FILE")]
    robot: Option<PathBuf>,
    /// Serve the services only, without the 3D view (foxglove/tf, foxglove/scene).
    #[arg(long)]
    no_view: bool,
    /// Most 3D view updates per second of message time.
    #[arg(long, default_value_t = 30.0, value_name = "HZ")]
    scene_rate: f64,
    /// How often the services are drained and sent to the clients, milliseconds.
    #[arg(long, default_value_t = 20, value_name = "MS",
          value_parser = clap::value_parser!(u64).range(5..=500))]
    drain_ms: u64,
    /// Messages queued per client before its oldest are dropped (a slow client loses data, it
    /// never slows this process).
    #[arg(long, default_value_t = 1024, value_name = "N",
          value_parser = clap::value_parser!(u64).range(16..=65536))]
    client_backlog: u64,
    /// How often to look for new services, milliseconds (a scan reads every service's
    /// configuration: a service that appears later is shown within this).
    #[arg(long, default_value_t = 5000, value_name = "MS",
          value_parser = clap::value_parser!(u64).range(50..=60000))]
    rescan_ms: u64,
    /// If the port is taken, say so and try again every 2 s instead of exiting (for process
    /// sets: another set on the machine may hold it).
    #[arg(long)]
    wait_for_port: bool,
}

/// How often `--wait-for-port` tries the port again.
const BIND_RETRY: Duration = Duration::from_secs(2);

fn main() {
    if let Err(e) = run(Args::parse()) {
        eprintln!("hexapod-live: error: {e:#}");
        std::process::exit(1);
    }
}

fn run(args: Args) -> Result<()> {
    if !(args.scene_rate.is_finite() && args.scene_rate > 0.0) {
        bail!("--scene-rate must be a positive number of updates per second");
    }
    let domain = resolve_domain(args.domain.as_deref());
    let robot = if args.no_view {
        None
    } else {
        Some(RobotDescription::from_arg(args.robot.as_deref())?)
    };
    let mut core = LiveCore::new(&LiveConfig {
        robot,
        scene_rate_hz: args.scene_rate,
    });
    let ctx = Context::new();
    let mut channels = Channels::new(Arc::clone(&ctx));
    for spec in core.view_channels() {
        channels.advertise(&spec)?;
    }

    // One worker thread is plenty for a handful of clients; the server's tasks live on it.
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .thread_name("live-ws")
        .enable_all()
        .build()
        .context("starting the WebSocket server's runtime")?;
    let listen = || {
        foxglove::WebSocketServer::new()
            .name(format!("hexapod ({domain})"))
            .bind(args.bind.ip().to_string(), args.bind.port())
            .context(&ctx)
            .message_backlog_size(args.client_backlog as usize)
            .tokio_runtime(runtime.handle())
            .start_blocking()
    };
    let bind_error = |e: FoxgloveError| match e {
        FoxgloveError::Bind(io) => anyhow::anyhow!(
            "cannot listen on {}: {io} (another hexapod-live or Foxglove server may hold the \
             port: stop it, or choose another with --bind ADDR:PORT)",
            args.bind
        ),
        other => anyhow::anyhow!("cannot start the WebSocket server: {other}"),
    };
    let mut server = match listen() {
        Ok(s) => Some(s),
        Err(e @ FoxgloveError::Bind(_)) if args.wait_for_port => {
            let e = bind_error(e);
            eprintln!("hexapod-live: {e:#}; trying again every {BIND_RETRY:?} (--wait-for-port)");
            None
        }
        Err(e) => return Err(bind_error(e)),
    };

    let ipc = Ipc::open("live", &domain)
        .with_context(|| format!("opening the iceoryx2 node `live` in domain `{domain}`"))?;
    if server.is_none() {
        // Short: a fault's text is cut at 32 bytes in the diagnostics.
        ipc.fault(&format!("port taken: {}", args.bind));
    }
    let mut subs: Vec<AnySubscriber> = Vec::new();
    let mut wanted = LiveCore::fixed_services();
    wanted.extend(discover(&domain, "hexapod/", Kind::from_type_name)?);
    open_new(&ipc, &mut core, &mut channels, &mut subs, &wanted);
    let serving = |server: &foxglove::WebSocketServerHandle, channels: &Channels| {
        let url = format!("ws://{}:{}", args.bind.ip(), server.port());
        println!(
            "hexapod-live: serving {} channels of domain `{domain}` on {url} (Foxglove: Open \
             connection > Foxglove WebSocket > {url})",
            channels.len()
        );
        let _ = std::io::stdout().flush();
    };
    if let Some(s) = &server {
        serving(s, &channels);
    }

    let rescan = Duration::from_millis(args.rescan_ms);
    let scans = spawn_periodic("discovery", rescan, {
        let domain = domain.clone();
        move || discover(&domain, "hexapod/", Kind::from_type_name).map_err(|e| e.to_string())
    })
    .context("starting the discovery thread")?;
    let waitset = ipc.waitset()?;
    let drain_tick = waitset
        .attach_interval(Duration::from_millis(args.drain_ms))
        .map_err(|e| anyhow::anyhow!("cannot attach the drain interval: {e:?}"))?;
    let retry_tick = if server.is_none() {
        Some(
            waitset
                .attach_interval(BIND_RETRY)
                .map_err(|e| anyhow::anyhow!("cannot attach the bind retry interval: {e:?}"))?,
        )
    } else {
        None
    };
    let mut clients = 0usize;
    let mut drain_clock = DrainClock::default();
    ipc.run(&waitset, |id| {
        if server.is_none() && retry_tick.as_ref().is_some_and(|t| id.has_event_from(t)) {
            match listen() {
                Ok(s) => {
                    serving(&s, &channels);
                    server = Some(s);
                }
                Err(FoxgloveError::Bind(_)) => {}
                Err(e) => ipc.fault(&format!("{:#}", bind_error(e))),
            }
        }
        if id.has_event_from(&drain_tick) {
            // The discovery thread's latest scan, if one arrived (cheap: no scanning here).
            let mut latest = None;
            while let Ok(scan) = scans.try_recv() {
                latest = Some(scan);
            }
            match latest {
                Some(Ok(found)) => open_new(&ipc, &mut core, &mut channels, &mut subs, &found),
                Some(Err(e)) => ipc.fault(&format!("service discovery failed: {e}")),
                None => {}
            }
            let n = server.as_ref().map_or(0, |s| s.client_count());
            if n != clients {
                eprintln!("[live] {n} client(s) connected");
                clients = n;
            }
            if drain_clock.due(monotonic_ns(), n) {
                for s in &subs {
                    let now = monotonic_ns();
                    if let Err(e) = s.drain(|m| core.message(s.service(), &m, now, &mut channels)) {
                        ipc.fault(&format!("cannot read {}: {e}", s.service()));
                    }
                }
            }
        }
        CallbackProgression::Continue
    })?;
    // Dropping the stop's handle aborts the client tasks at once; the runtime then ends.
    if let Some(s) = server {
        drop(s.stop());
    }
    runtime.shutdown_timeout(Duration::from_secs(1));
    let s = core.stats();
    println!(
        "hexapod-live: stopped: {} messages received, {} sent to clients ({:.2} MB), {} with \
         nobody watching",
        s.received,
        s.sent,
        s.bytes_sent as f64 / 1e6,
        s.unwatched
    );
    Ok(())
}

/// Opens a subscriber and advertises a channel for every service of `found` the core does not
/// know yet. A service that cannot be opened (another type under the same name, no subscriber
/// slot left) is a fault, not the end of the others.
fn open_new(
    ipc: &Ipc,
    core: &mut LiveCore,
    channels: &mut Channels,
    subs: &mut Vec<AnySubscriber>,
    found: &[(String, Kind)],
) {
    for spec in core.services(found) {
        let Some(kind) = found
            .iter()
            .find(|(n, _)| *n == spec.topic)
            .map(|(_, k)| *k)
        else {
            continue;
        };
        match AnySubscriber::open(ipc, kind, &spec.topic) {
            Ok(sub) => {
                if let Err(e) = channels.advertise(&spec) {
                    ipc.fault(&format!("not serving {}: {e:#}", spec.topic));
                    continue;
                }
                subs.push(sub);
            }
            Err(e) => ipc.fault(&format!("not serving {}: {e}", spec.topic)),
        }
    }
}

/// The server's channels by topic: the core's [`Outlet`].
struct Channels {
    ctx: Arc<Context>,
    by_topic: HashMap<String, Arc<RawChannel>>,
}

impl Channels {
    fn new(ctx: Arc<Context>) -> Self {
        Self {
            ctx,
            by_topic: HashMap::new(),
        }
    }

    fn len(&self) -> usize {
        self.by_topic.len()
    }

    /// Advertises `spec` to every client, present and future.
    fn advertise(&mut self, spec: &ChannelSpec) -> Result<()> {
        let schema = (!spec.schema_encoding.is_empty()).then(|| {
            Schema::new(
                spec.schema_name.clone(),
                spec.schema_encoding.clone(),
                spec.schema.clone(),
            )
        });
        let channel = ChannelBuilder::new(spec.topic.clone())
            .context(&self.ctx)
            .message_encoding(spec.message_encoding)
            .schema(schema)
            .metadata(spec.metadata.clone())
            .build_raw()
            .with_context(|| format!("cannot make the channel {}", spec.topic))?;
        self.by_topic.insert(spec.topic.clone(), channel);
        Ok(())
    }
}

impl Outlet for Channels {
    fn wants(&self, topic: &str) -> bool {
        self.by_topic.get(topic).is_some_and(|c| c.has_sinks())
    }

    fn send(&mut self, topic: &str, log_time_ns: u64, data: &[u8]) {
        if let Some(c) = self.by_topic.get(topic) {
            // Queued per client by the server; never blocks.
            c.log_with_meta(data, PartialMetadata::with_log_time(log_time_ns));
        }
    }
}
