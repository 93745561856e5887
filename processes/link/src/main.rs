//! hexapod-link binary, a thin shell: it parses the arguments, builds the allow-lists and the
//! Zenoh session, runs iceoryx2's link over upstream's tunnel (wrapped one-way per service,
//! [`hexapod_link::directional`]) and the latency probe ([`hexapod_link::probe`]) in one WaitSet
//! loop. Wake-ups: the carrier's (data or offers from the peer: propagate), this host's outbound
//! services' own events (propagate at once), an interval (propagate what wildcard-named services
//! published, e.g. the diagnostics: the tunnel has no listener on local services), a
//! slower one (discover: list the local services, match the peer's offers, open and close
//! bridges; a directory scan, kept off the per-message path), the probe's interval.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result, anyhow};
use clap::Parser;
use hexapod_link::allow::{AllowLists, LINK_ECHO, LINK_PROBE, Role};
use hexapod_link::directional::Directional;
use hexapod_link::probe::{LinkProbe, ProbeCore, ProbeEvent, ProbeOut};
use hexapod_link::session::{Mode, SessionArgs, tunnel_config, zenoh_config};
use hexapod_types::ipc::{Ipc, domain_config, resolve_domain};
use hexapod_types::time::{carried_origin, monotonic_ns};
use iceoryx2::prelude::*;
use iceoryx2_integrations_zenoh_link_carrier::ZenohCarrier;
use iceoryx2_link::Link;
use iceoryx2_link_tunnel::Tunnel;

/// The hexapod's link between hosts: the robot's services to a laptop and its commands back,
/// over Zenoh (iceoryx2's own tunnel), each service one way only as the allow-lists say.
///
/// Run one on the robot (`--role robot`) and one on the laptop (`--role laptop`); on one LAN
/// they find each other with no further configuration.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    /// Which host this is: picks the default allow-lists (the robot sends servo states, IMU,
    /// feet, odometry, joints, truth, diagnostics and launch events; it takes motion commands).
    #[arg(long, value_enum)]
    role: Role,
    /// A sim runs on the robot's side: `hexapod/sim/control` crosses too (laptop to robot).
    #[arg(long)]
    sim: bool,
    /// A TOML file with `outbound = [..]` and `inbound = [..]` (service-name patterns, `*` and
    /// `?`), replacing the role's defaults.
    #[arg(long, value_name = "FILE")]
    lists: Option<PathBuf>,
    /// Also send this service (pattern) to the peer. Repeatable.
    #[arg(long = "allow-out", value_name = "PATTERN")]
    allow_out: Vec<String>,
    /// Also take this service (pattern) from the peer. Repeatable.
    #[arg(long = "allow-in", value_name = "PATTERN")]
    allow_in: Vec<String>,
    /// Zenoh's mode [default: peer].
    #[arg(long, value_enum)]
    mode: Option<Mode>,
    /// A Zenoh endpoint to listen on, e.g. tcp/0.0.0.0:7447 [default: Zenoh's, a random TCP
    /// port on every interface]. Repeatable.
    #[arg(long, value_name = "ENDPOINT")]
    listen: Vec<String>,
    /// A Zenoh endpoint to connect to, e.g. tcp/192.168.7.2:7447 (the robot's link listens on
    /// 7447 in robot.toml). Repeatable, or comma-separated in the environment variable.
    #[arg(
        long,
        value_name = "ENDPOINT",
        env = "HEXAPOD_LINK_CONNECT",
        value_delimiter = ','
    )]
    connect: Vec<String>,
    /// Turn multicast scouting off (then `--connect` says where the peer is).
    #[arg(long)]
    no_multicast: bool,
    /// A Zenoh configuration file (JSON5); the flags above override it.
    #[arg(long, value_name = "FILE")]
    zenoh_config: Option<PathBuf>,
    /// How often what this host publishes is moved to the peer, milliseconds.
    #[arg(long, value_name = "MS", default_value_t = 5,
          value_parser = clap::value_parser!(u64).range(1..=1000))]
    propagate_ms: u64,
    /// How often services are discovered (bridges opened and closed), milliseconds. Nothing
    /// moves while a cycle runs (a fault says when one takes 200 ms or more): keep it rare.
    #[arg(long, value_name = "MS", default_value_t = 1000,
          value_parser = clap::value_parser!(u64).range(10..=10_000))]
    discover_ms: u64,
    /// Latency probes per second (laptop role; 0: none).
    #[arg(long, value_name = "HZ", default_value_t = 2,
          value_parser = clap::value_parser!(u32).range(0..=1000))]
    probe_hz: u32,
    /// The iceoryx2 domain of this host's stack.
    #[arg(long, env = "HEXAPOD_DOMAIN")]
    domain: Option<String>,
}

type ZenohLink = Link<ipc::Service, Directional<Tunnel<ZenohCarrier>>>;

/// A discovery cycle this long is a fault: commands wait behind it, and at 200 ms they have used
/// 40 % of the robot gait's 500 ms stale-command deadline. Shorter ones (50-100 ms in release on
/// a busy machine) would fill an operator's fault list every second; the 10 s report line gives
/// the slowest.
const DISCOVERY_FAULT_MS: u64 = 200;

fn main() -> Result<()> {
    let args = Args::parse();
    let domain = resolve_domain(args.domain.as_deref());

    let mut lists = match &args.lists {
        Some(path) => AllowLists::load(path)?,
        None => AllowLists::for_role(args.role, args.sim),
    };
    lists.extend(&args.allow_out, &args.allow_in)?;
    let matcher = lists.matcher();

    let session = SessionArgs {
        mode: args.mode,
        listen: args.listen.clone(),
        connect: args.connect.clone(),
        no_multicast: args.no_multicast,
        config_file: args.zenoh_config.clone(),
    };
    let zenoh = zenoh_config(&session)?;

    let ipc = Ipc::open("link", &domain).context("cannot join the hexapod domain")?;
    let config = tunnel_config(&domain_config(&domain)?);
    let node = NodeBuilder::new()
        .name(&NodeName::new("hexapod-link-tunnel").map_err(|e| anyhow!("node name: {e:?}"))?)
        .config(&config)
        .create::<ipc::Service>()
        .map_err(|e| anyhow!("cannot create the tunnel's node: {e:?}"))?;
    let carrier = ZenohCarrier::create(zenoh)
        .map_err(|e| anyhow!("cannot open the zenoh session: {e:?} (check --listen/--connect)"))?;
    let backend = Directional::new(Tunnel::new(carrier, &config), matcher.clone());
    let counts = backend.counts();
    let filter = matcher.clone();
    let mut link: ZenohLink = Link::new(node, backend)
        .with_filter(move |name: &ServiceName| filter.direction(name.as_str()).is_some());
    let wake = link
        .listener()
        .map_err(|e| anyhow!("cannot create the link's wake listener: {e:?}"))?;
    // The tunnel hears the peer (the carrier's wake) but not this host's publishers: listen on
    // the event service of every outbound service named without a wildcard, so a local sample
    // leaves at once (as upstream's CLI does with --listener); the interval covers the rest.
    let mut local_wakes = Vec::new();
    for name in named_in_full(&lists.outbound) {
        let listener = event_service(&link, name)?
            .listener_builder()
            .create()
            .map_err(|e| anyhow!("cannot listen on {name}: {e:?}"))?;
        local_wakes.push(listener);
    }
    // A notifier on every inbound service named in full: its readers are told again once the
    // samples are in (see `Counts::take_fresh`).
    let mut notifiers = Vec::new();
    for name in named_in_full(&lists.inbound) {
        let notifier = event_service(&link, name)?
            .notifier_builder()
            .create()
            .map_err(|e| anyhow!("cannot notify on {name}: {e:?}"))?;
        notifiers.push((name.clone(), notifier));
    }
    let propagate = |link: &mut ZenohLink, ipc: &Ipc| {
        if let Err(e) = link.propagate() {
            ipc.fault(&format!("propagation failed: {e}"));
        }
        for name in counts.take_fresh() {
            if let Some((_, n)) = notifiers.iter().find(|(s, _)| *s == name) {
                let _ = n.notify();
            }
        }
    };

    // The probe: the laptop sends and reads echoes, the robot echoes.
    let (probe_pub, echo_sub, probe_sub, echo_pub) = match args.role {
        Role::Laptop => (
            Some(ipc.publisher::<LinkProbe>(LINK_PROBE)?),
            Some(ipc.subscriber::<LinkProbe>(LINK_ECHO)?),
            None,
            None,
        ),
        Role::Robot => (
            None,
            None,
            Some(ipc.subscriber::<LinkProbe>(LINK_PROBE)?),
            Some(ipc.publisher::<LinkProbe>(LINK_ECHO)?),
        ),
    };
    let mut probe_pub = probe_pub;
    let mut echo_pub = echo_pub;
    let mut core = ProbeCore::new(args.role);

    let waitset = ipc.waitset()?;
    let wake_guard = waitset
        .attach_notification(&wake)
        .map_err(|e| anyhow!("cannot attach the link's wake: {e:?}"))?;
    let mut local_guards = Vec::new();
    for l in &local_wakes {
        local_guards.push(
            waitset
                .attach_notification(l)
                .map_err(|e| anyhow!("cannot attach a local listener: {e:?}"))?,
        );
    }
    let propagate_tick = waitset
        .attach_interval(Duration::from_millis(args.propagate_ms))
        .map_err(|e| anyhow!("cannot attach the propagation interval: {e:?}"))?;
    let discover_tick = waitset
        .attach_interval(Duration::from_millis(args.discover_ms))
        .map_err(|e| anyhow!("cannot attach the discovery interval: {e:?}"))?;
    let probe_tick = match (&probe_pub, args.probe_hz) {
        (Some(_), hz) if hz > 0 => Some(
            waitset
                .attach_interval(Duration::from_secs_f64(1.0 / f64::from(hz)))
                .map_err(|e| anyhow!("cannot attach the probe interval: {e:?}"))?,
        ),
        _ => None,
    };
    let echo_guard = match &echo_sub {
        Some(s) => Some(
            waitset
                .attach_notification(s.listener())
                .map_err(|e| anyhow!("cannot attach the echo listener: {e:?}"))?,
        ),
        None => None,
    };
    let probe_guard = match &probe_sub {
        Some(s) => Some(
            waitset
                .attach_notification(s.listener())
                .map_err(|e| anyhow!("cannot attach the probe listener: {e:?}"))?,
        ),
        None => None,
    };
    let report_tick = waitset
        .attach_interval(Duration::from_secs(10))
        .map_err(|e| anyhow!("cannot attach the report interval: {e:?}"))?;

    eprintln!(
        "hexapod-link: role {:?}, domain `{domain}`; sends {:?}, takes {:?}",
        args.role, lists.outbound, lists.inbound
    );
    if let Err(e) = link.discover() {
        ipc.fault(&format!("discovery failed: {e}"));
    }

    let mut publish = |out: ProbeOut, ipc: &Ipc| {
        let result = match out {
            ProbeOut::Probe(p) => probe_pub.as_mut().map(|pb| pb.publish(p, 0)),
            ProbeOut::Echo(e) => echo_pub
                .as_mut()
                .map(|pb| pb.publish(e, carried_origin(&e.header))),
        };
        if let Some(Err(e)) = result {
            ipc.fault(&format!("cannot publish on {}: {e}", out.service()));
        }
    };

    let mut slowest_discovery_ms = 0u64;
    let shutdown = ipc.run(&waitset, |id| {
        if id.has_event_from(&wake_guard) {
            // Drain the wake so it does not fire again for what is handled now.
            let _ = wake.try_wait(|_| {});
        }
        for (g, l) in local_guards.iter().zip(&local_wakes) {
            if id.has_event_from(g) {
                let _ = l.try_wait(|_| {});
            }
        }
        if id.has_event_from(&discover_tick) {
            let t0 = monotonic_ns();
            if let Err(e) = link.discover() {
                ipc.fault(&format!("discovery failed: {e}"));
            }
            // Nothing moves while discovery runs: the slowest cycle goes in the 10 s report, and
            // a cycle long enough to matter for the robot's safety stop is a fault.
            let ms = (monotonic_ns() - t0) / 1_000_000;
            slowest_discovery_ms = slowest_discovery_ms.max(ms);
            if ms >= DISCOVERY_FAULT_MS {
                ipc.fault(&format!("discovery held propagation up for {ms} ms"));
            }
        }
        if let Some(g) = &probe_tick
            && id.has_event_from(g)
            && let Some(out) = core.handle(ProbeEvent::Tick {
                now_ns: monotonic_ns(),
            })
        {
            publish(out, &ipc);
        }
        if id.has_event_from(&report_tick) {
            let rt = core.round_trips();
            if rt.sent > 0 {
                eprintln!(
                    "hexapod-link: round trip median {:.0} us, max {:.0} us (one hop ~{:.0} us); \
                     probes {} sent, {} answered",
                    rt.median_us,
                    rt.max_us,
                    rt.one_way_us(),
                    rt.sent,
                    rt.answered
                );
            }
            if slowest_discovery_ms > 0 {
                eprintln!("hexapod-link: slowest discovery cycle {slowest_discovery_ms} ms");
                slowest_discovery_ms = 0;
            }
            let refused = counts.refused.get();
            if refused > 0 {
                eprintln!("hexapod-link: {refused} samples came the wrong way and were dropped");
            }
        }
        // Every wake-up moves what is pending, both ways (the interval alone bounds how long a
        // local sample waits).
        let _ = &propagate_tick;
        propagate(&mut link, &ipc);
        if let (Some(g), Some(s)) = (&probe_guard, &probe_sub)
            && id.has_event_from(g)
        {
            let mut probes = Vec::new();
            if let Err(e) = s.drain(|p| probes.push(p)) {
                ipc.fault(&format!("cannot read probes: {e}"));
            }
            for probe in probes {
                let at_ns = monotonic_ns();
                if let Some(out) = core.handle(ProbeEvent::Probe { probe, at_ns }) {
                    publish(out, &ipc);
                }
            }
            // send the echo now rather than at the next interval
            propagate(&mut link, &ipc);
        }
        if let (Some(g), Some(s)) = (&echo_guard, &echo_sub)
            && id.has_event_from(g)
        {
            let mut echoes = Vec::new();
            if let Err(e) = s.drain(|p| echoes.push(p)) {
                ipc.fault(&format!("cannot read echoes: {e}"));
            }
            for echo in echoes {
                core.handle(ProbeEvent::Echo {
                    echo,
                    at_ns: monotonic_ns(),
                });
            }
        }
        CallbackProgression::Continue
    })?;
    eprintln!("hexapod-link: stopped ({shutdown:?})");
    Ok(())
}

/// The patterns of `list` that name one service (no wildcard): only those have an event service
/// of their own to listen or notify on.
fn named_in_full(list: &[String]) -> impl Iterator<Item = &String> {
    list.iter().filter(|p| !p.contains(['*', '?']))
}

/// The event service of `name` in the link's domain, opened or created.
fn event_service(
    link: &ZenohLink,
    name: &str,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>> {
    let service = ServiceName::new(name).map_err(|e| anyhow!("service name {name}: {e:?}"))?;
    link.node()
        .service_builder(&service)
        .event()
        .open_or_create()
        .map_err(|e| anyhow!("cannot open the event service {name}: {e:?}"))
}
