//! The thin IPC layer every process uses: iceoryx2 does the work, this only removes repetition.
//!
//! - [`Ipc::open`] creates the node in the process set's domain (`--domain` / `HEXAPOD_DOMAIN`,
//!   mapped to iceoryx2's `global.prefix`, so two process sets never see each other).
//! - [`Ipc::publisher`] / [`Ipc::subscriber`] open a topic: the pub-sub service and the event
//!   service of the same name. A publisher notifies after every send; a subscriber's listener is
//!   what a WaitSet waits on, so nothing polls.
//! - Dropping the [`Ipc`] leaves nothing of the process in /dev/shm or /tmp/iceoryx2 (see
//!   [`remove_domain_counter`] for the one file iceoryx2 keeps on purpose).
//! - [`Ipc::run`] runs the WaitSet loop, measures each wake-up, and publishes the process's
//!   [`Diagnostics`] on `hexapod/diag/<process>` once a second. It returns on SIGINT/SIGTERM
//!   (iceoryx2 reports them through the WaitSet), which is every process's clean shutdown path.
//!
//! ```no_run
//! use hexapod_types::{ipc::Ipc, services, time::carried_origin, FootTargets, JointTargets};
//! use iceoryx2::prelude::CallbackProgression;
//! # fn main() -> Result<(), hexapod_types::ipc::IpcError> {
//! let ipc = Ipc::open("ik", "default")?;
//! let feet = ipc.subscriber::<FootTargets>(services::GAIT_FEET)?;
//! let mut joints = ipc.publisher::<JointTargets>(services::IK_JOINTS)?;
//! let waitset = ipc.waitset()?;
//! let on_feet = waitset.attach_notification(feet.listener()).expect("attach");
//! ipc.run(&waitset, |id| {
//!     if id.has_event_from(&on_feet) {
//!         let _ = feet.drain(|f| {
//!             let _ = joints.publish(JointTargets::default(), carried_origin(&f.header));
//!         });
//!     }
//!     CallbackProgression::Continue
//! })?;
//! # Ok(()) }
//! ```

use core::time::Duration;
use std::cell::{Cell, RefCell};
use std::fmt;
use std::rc::Rc;

use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use iceoryx2::waitset::WaitSetRunResult;

use crate::messages::{Diagnostics, Message, write_fixed_text};
use crate::services;
use crate::time::{Sequencer, monotonic_ns};

/// The environment variable that selects the domain when `--domain` is not given.
pub const DOMAIN_ENV: &str = "HEXAPOD_DOMAIN";
/// The domain used when neither `--domain` nor `HEXAPOD_DOMAIN` is given.
pub const DEFAULT_DOMAIN: &str = "default";

/// iceoryx2's service type for processes on one machine.
pub type Svc = ipc::Service;

/// How often a [`Woken`] wakes its loop without a notification.
pub const REARM_INTERVAL: Duration = Duration::from_millis(200);

/// A listener attached to a WaitSet, with a safety net against a lost wake-up.
///
/// iceoryx2 0.10's events (iceoryx2-cal `event::common`) can leave a listener deaf for good. A
/// notifier sends no datagram while the listener's state says NOTIFIED. A listener woken by a
/// first notification sets the state to IDLE and then empties its socket. A second
/// notification that lands in between sends its datagram and sets NOTIFIED again. The emptying
/// takes both datagrams, which leaves NOTIFIED over an empty socket: epoll never wakes the
/// loop again, and every later notifier skips its datagram. This was seen once: a set in sim
/// time stalled for good on the imu's clock, the imu alive. Reading the subscriber resets the
/// state (its `drain` clears the listener first). So the loop also wakes every
/// [`REARM_INTERVAL`] and reads as if notified: a deaf listener costs at most that long, and a
/// loop that reads nothing new does nothing.
pub struct Woken<'w, 'a> {
    notified: WaitSetGuard<'w, 'a, Svc>,
    rearm: WaitSetGuard<'w, 'static, Svc>,
}

impl<'w, 'a> Woken<'w, 'a> {
    /// Attaches `listener` and the rearm interval to `waitset`.
    pub fn attach(
        waitset: &'w WaitSet<Svc>,
        listener: &'a Listener<Svc>,
    ) -> Result<Self, IpcError> {
        Ok(Self {
            notified: waitset
                .attach_notification(listener)
                .map_err(iox("cannot attach a listener to the WaitSet"))?,
            rearm: waitset
                .attach_interval(REARM_INTERVAL)
                .map_err(iox("cannot attach the rearm interval to the WaitSet"))?,
        })
    }

    /// Whether `id` is this listener's notification or its rearm interval: read it.
    pub fn is(&self, id: &WaitSetAttachmentId<Svc>) -> bool {
        id.has_event_from(&self.notified) || id.has_event_from(&self.rearm)
    }
}

impl fmt::Debug for Woken<'_, '_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("Woken")
    }
}

/// What can go wrong in the IPC layer.
#[derive(Debug, thiserror::Error)]
pub enum IpcError {
    /// The domain name cannot be used as an iceoryx2 prefix.
    #[error("domain `{0}` is invalid: use 1 to 32 letters, digits, `-` or `_`")]
    BadDomain(String),
    /// A service name was refused.
    #[error("service name `{0}` is invalid")]
    BadServiceName(String),
    /// iceoryx2 refused an operation; the text is iceoryx2's own.
    #[error("{what}: {detail}")]
    Iceoryx {
        /// What we were doing.
        what: String,
        /// iceoryx2's error.
        detail: String,
    },
}

fn iox<E: core::fmt::Debug>(what: impl Into<String>) -> impl FnOnce(E) -> IpcError {
    let what = what.into();
    move |e| IpcError::Iceoryx {
        what,
        detail: format!("{e:?}"),
    }
}

/// [`iox`] for the per-message paths (send, receive, clear): the text is only formatted when
/// there is an error, not on every call (it was 8 % of the recorder's CPU).
fn iox_with<E: core::fmt::Debug>(what: impl FnOnce() -> String) -> impl FnOnce(E) -> IpcError {
    move |e| IpcError::Iceoryx {
        what: what(),
        detail: format!("{e:?}"),
    }
}

/// Resolves the domain: the explicit value, else `HEXAPOD_DOMAIN`, else [`DEFAULT_DOMAIN`].
pub fn resolve_domain(explicit: Option<&str>) -> String {
    match explicit {
        Some(d) if !d.is_empty() => d.to_string(),
        _ => std::env::var(DOMAIN_ENV)
            .ok()
            .filter(|d| !d.is_empty())
            .unwrap_or_else(|| DEFAULT_DOMAIN.to_string()),
    }
}

/// The iceoryx2 configuration of a domain: the default config with the domain's own prefix.
pub fn domain_config(domain: &str) -> Result<Config, IpcError> {
    let valid = !domain.is_empty()
        && domain.len() <= 32
        && domain
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_');
    if !valid {
        return Err(IpcError::BadDomain(domain.to_string()));
    }
    let mut config = Config::default();
    config.global.prefix = FileName::new(format!("hx_{domain}_").as_bytes())
        .map_err(|_| IpcError::BadDomain(domain.to_string()))?;
    Ok(config)
}

/// Message counters shared between a process's ports and its diagnostics.
#[derive(Debug, Default)]
struct Counters {
    msgs_in: Cell<u64>,
    msgs_out: Cell<u64>,
    dropped: Cell<u64>,
    faults: Cell<u64>,
    last_fault: RefCell<String>,
}

/// A process's connection to its domain.
#[derive(Debug)]
pub struct Ipc {
    // Fields drop in order: the node (and with it the node's own files) before the janitor,
    // which then sees whether the domain is empty.
    node: Node<Svc>,
    _janitor: DomainJanitor,
    domain: String,
    process: String,
    counters: Rc<Counters>,
}

/// Removes the domain's node counter once the last node of the domain is gone.
///
/// iceoryx2 0.10 removes a node's own resources when the node drops and, by default
/// (`global.node.cleanup_dead_nodes_on_creation` / `_on_destruction`), the resources of dead
/// nodes of the same domain whenever a node is created or dropped. What stays is the domain's
/// "global management segment" (`<prefix><hash>_node.<version>.global_mgmt`, 16 bytes in
/// /dev/shm): a node counter created without ownership, so that it outlives every process.
/// iceoryx2 only offers a hidden, `unsafe` test helper to remove it, whose condition is that no
/// other process uses the domain. This checks that condition with [`Node::list`] and removes the
/// file itself.
#[derive(Debug)]
struct DomainJanitor {
    config: Config,
}

impl Drop for DomainJanitor {
    fn drop(&mut self) {
        let mut nodes = 0_usize;
        // Any node listed (alive, dead but not removable by us, inaccessible) keeps the counter.
        let listed = Node::<Svc>::list(&self.config, |_| {
            nodes += 1;
            CallbackProgression::Stop
        });
        if listed.is_ok() && nodes == 0 {
            remove_domain_counter(&self.config);
        }
    }
}

/// Where POSIX shared memory lives on Linux (iceoryx2's `ipc` service keeps its segments there).
const SHM_DIR: &str = "/dev/shm";

/// Removes the domain's global management segment (see [`DomainJanitor`]); returns how many
/// files it removed.
///
/// Safe to do while no node of the domain exists: the segment only holds the counter that is one
/// part of new node ids, the others being the process id and the creation time in nanoseconds, so
/// a counter that starts again at 0 (also in the short race with a node being created right now)
/// cannot give two nodes the same id.
pub fn remove_domain_counter(config: &Config) -> usize {
    let prefix = config.global.prefix.as_bytes();
    let suffix = config.global.node.global_mgmt_suffix.as_bytes();
    let Ok(entries) = std::fs::read_dir(SHM_DIR) else {
        return 0;
    };
    let mut removed = 0;
    for entry in entries.flatten() {
        let name = entry.file_name();
        if is_domain_counter(name.as_encoded_bytes(), prefix, suffix)
            && std::fs::remove_file(entry.path()).is_ok()
        {
            removed += 1;
        }
    }
    removed
}

/// Whether `name` is the global management segment of the domain with `prefix`:
/// `<prefix><hex hash>_node.<version><suffix>`. The hash right after the prefix keeps a domain
/// `a` from matching the files of a domain `a_b` (prefix `hx_a_b_`).
fn is_domain_counter(name: &[u8], prefix: &[u8], suffix: &[u8]) -> bool {
    let Some(middle) = name
        .strip_prefix(prefix)
        .and_then(|rest| rest.strip_suffix(suffix))
    else {
        return false;
    };
    let Some(split) = middle.iter().position(|b| *b == b'_') else {
        return false;
    };
    let (hash, rest) = middle.split_at(split);
    !hash.is_empty() && hash.iter().all(u8::is_ascii_hexdigit) && rest.starts_with(b"_node.")
}

impl Ipc {
    /// Opens the node `hexapod-<process>` in `domain` (see [`resolve_domain`]).
    pub fn open(process: &str, domain: &str) -> Result<Self, IpcError> {
        let config = domain_config(domain)?;
        let name = NodeName::new(&format!("hexapod-{process}"))
            .map_err(iox(format!("node name for {process}")))?;
        // Creating the node also removes what dead nodes of the domain left (iceoryx2's
        // default `cleanup_dead_nodes_on_creation`), e.g. after a crash or a SIGKILL.
        let node = NodeBuilder::new()
            .name(&name)
            .config(&config)
            .create::<Svc>()
            .map_err(iox(format!(
                "cannot create the iceoryx2 node in domain `{domain}`"
            )))?;
        Ok(Self {
            node,
            _janitor: DomainJanitor { config },
            domain: domain.to_string(),
            process: process.to_string(),
            counters: Rc::default(),
        })
    }

    /// The domain this process runs in.
    pub fn domain(&self) -> &str {
        &self.domain
    }

    /// The process name used for the node and the diagnostics service.
    pub fn process(&self) -> &str {
        &self.process
    }

    /// The underlying iceoryx2 node, for what this layer does not cover (service discovery).
    pub fn node(&self) -> &Node<Svc> {
        &self.node
    }

    fn pubsub<T: Message>(&self, service: &str) -> Result<PubSubFactory<Svc, T, ()>, IpcError> {
        let name: ServiceName = service
            .try_into()
            .map_err(|_| IpcError::BadServiceName(service.to_string()))?;
        self.node
            .service_builder(&name)
            .publish_subscribe::<T>()
            // Several sources may command motion (remote, script, teleop) and every service is
            // read by the recorder and tools besides its consumer: room for all of them.
            .max_publishers(4)
            .max_subscribers(12)
            .max_nodes(24)
            .subscriber_max_buffer_size(64)
            .history_size(1)
            .open_or_create()
            .map_err(iox(format!("cannot open service `{service}`")))
    }

    fn event(
        &self,
        service: &str,
    ) -> Result<iceoryx2::service::port_factory::event::PortFactory<Svc>, IpcError> {
        let name: ServiceName = service
            .try_into()
            .map_err(|_| IpcError::BadServiceName(service.to_string()))?;
        self.node
            .service_builder(&name)
            .event()
            .max_notifiers(8)
            .max_listeners(16)
            .max_nodes(24)
            .open_or_create()
            .map_err(iox(format!("cannot open event service `{service}`")))
    }

    /// Opens a publisher on `service` and its notifier.
    pub fn publisher<T: Message>(&self, service: &str) -> Result<Publisher<T>, IpcError> {
        let port = self
            .pubsub::<T>(service)?
            .publisher_builder()
            .create()
            .map_err(iox(format!("cannot create a publisher on `{service}`")))?;
        let notifier = self
            .event(service)?
            .notifier_builder()
            .create()
            .map_err(iox(format!("cannot create a notifier on `{service}`")))?;
        Ok(Publisher {
            port,
            notifier,
            seq: Sequencer::new(),
            counters: Some(Rc::clone(&self.counters)),
            service: service.to_string(),
        })
    }

    /// Opens a subscriber on `service` and its listener (attach [`Subscriber::listener`] to a WaitSet).
    pub fn subscriber<T: Message>(&self, service: &str) -> Result<Subscriber<T>, IpcError> {
        let listener = self.listener(service)?;
        self.subscriber_with(service, listener)
    }

    /// A subscriber without a listener, for a loop that reads it on its own schedule (on its
    /// tick, on a drain interval) and never waits on it. Every listener of a service costs each
    /// publish a notification (a datagram) and its owner a read to clear it, whether anybody
    /// waits on it or not: a polled reader should not have one.
    pub fn polled_subscriber<T: Message>(&self, service: &str) -> Result<Polled<T>, IpcError> {
        self.subscriber_with(service, ())
    }

    /// A subscriber with a listener or without one (`listen`), decided at run time (the
    /// recorder's `--drain-ms 0` waits on every service, its drain interval on none).
    pub fn subscriber_listening<T: Message>(
        &self,
        service: &str,
        listen: bool,
    ) -> Result<Subscriber<T, Option<Listener<Svc>>>, IpcError> {
        let listener = if listen {
            Some(self.listener(service)?)
        } else {
            None
        };
        self.subscriber_with(service, listener)
    }

    fn listener(&self, service: &str) -> Result<Listener<Svc>, IpcError> {
        self.event(service)?
            .listener_builder()
            .create()
            .map_err(iox(format!("cannot create a listener on `{service}`")))
    }

    fn subscriber_with<T: Message, L: Wake>(
        &self,
        service: &str,
        listener: L,
    ) -> Result<Subscriber<T, L>, IpcError> {
        let port = self
            .pubsub::<T>(service)?
            .subscriber_builder()
            .buffer_size(64)
            .create()
            .map_err(iox(format!("cannot create a subscriber on `{service}`")))?;
        Ok(Subscriber {
            port,
            listener,
            last_seq: Cell::new(0),
            counters: Rc::clone(&self.counters),
            service: service.to_string(),
        })
    }

    /// A new WaitSet for this process's loop.
    pub fn waitset(&self) -> Result<WaitSet<Svc>, IpcError> {
        WaitSetBuilder::new()
            .create::<Svc>()
            .map_err(iox("cannot create a WaitSet"))
    }

    /// Records a fault: counted in Diagnostics, its text kept as the latest, and printed.
    pub fn fault(&self, text: &str) {
        self.counters.faults.set(self.counters.faults.get() + 1);
        *self.counters.last_fault.borrow_mut() = text.to_string();
        eprintln!("[{}] fault: {text}", self.process);
    }

    /// Runs the WaitSet loop until SIGINT/SIGTERM or until `on_event` returns
    /// [`CallbackProgression::Stop`]. Diagnostics are published once a second meanwhile.
    pub fn run<F>(&self, waitset: &WaitSet<Svc>, mut on_event: F) -> Result<Shutdown, IpcError>
    where
        F: FnMut(&WaitSetAttachmentId<Svc>) -> CallbackProgression,
    {
        let mut diag = self.diagnostics()?;
        let diag_tick = waitset
            .attach_interval(Duration::from_secs(1))
            .map_err(iox("cannot attach the diagnostics interval"))?;
        let result = waitset
            .wait_and_process(|id| {
                if id.has_event_from(&diag_tick) {
                    diag.publish(&self.counters);
                    return CallbackProgression::Continue;
                }
                let start = monotonic_ns();
                let progress = on_event(&id);
                diag.record(start, monotonic_ns());
                progress
            })
            .map_err(iox("the WaitSet loop failed"))?;
        Ok(match result {
            WaitSetRunResult::TerminationRequest => Shutdown::Terminated,
            WaitSetRunResult::Interrupt => Shutdown::Interrupted,
            _ => Shutdown::Stopped,
        })
    }

    /// The diagnostics publisher of this process, for loops that do not use [`Ipc::run`].
    pub fn diagnostics(&self) -> Result<DiagnosticsReporter, IpcError> {
        let mut publisher = self.publisher::<Diagnostics>(&services::diag(&self.process))?;
        // Diagnostics are not counted as the process's own output.
        publisher.counters = None;
        Ok(DiagnosticsReporter {
            publisher,
            process: self.process.clone(),
            periods_us: Vec::with_capacity(1024),
            execs_us: Vec::with_capacity(1024),
            last_start_ns: 0,
        })
    }
}

/// Why [`Ipc::run`] returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shutdown {
    /// SIGTERM.
    Terminated,
    /// SIGINT (Ctrl-C).
    Interrupted,
    /// The callback asked to stop.
    Stopped,
}

/// A publisher that stamps headers, notifies its listeners and counts what it sends.
#[derive(Debug)]
pub struct Publisher<T: Message> {
    port: iceoryx2::port::publisher::Publisher<Svc, T, ()>,
    notifier: iceoryx2::port::notifier::Notifier<Svc>,
    seq: Sequencer,
    counters: Option<Rc<Counters>>,
    service: String,
}

impl<T: Message> Publisher<T> {
    /// Stamps `msg`'s header (next sequence number, now, `origin_ns`), sends it and notifies.
    /// Returns the header that was sent.
    pub fn publish(&mut self, mut msg: T, origin_ns: u64) -> Result<crate::Header, IpcError> {
        let header = self.seq.next(origin_ns);
        *msg.header_mut() = header;
        self.send_as_is(msg)?;
        Ok(header)
    }

    /// Sends `msg` with the header it already has (replay, tests), then notifies.
    pub fn send_as_is(&mut self, msg: T) -> Result<(), IpcError> {
        self.port
            .send_copy(msg)
            .map_err(iox_with(|| format!("cannot send on `{}`", self.service)))?;
        // A failed notify only delays the consumer until its next wake-up: not a send failure.
        let _ = self.notifier.notify();
        if let Some(c) = &self.counters {
            c.msgs_out.set(c.msgs_out.get() + 1);
        }
        Ok(())
    }

    /// The service this publisher sends on.
    pub fn service(&self) -> &str {
        &self.service
    }
}

/// How a subscriber is woken: by its listener ([`Subscriber`]), by nothing ([`Polled`]: its
/// owner reads it on its own schedule), or either, decided at run time (`Option`).
pub trait Wake: fmt::Debug {
    /// Consumes the pending notifications, if there is a listener.
    fn clear(&self, service: &str) -> Result<(), IpcError>;
}

impl Wake for Listener<Svc> {
    fn clear(&self, service: &str) -> Result<(), IpcError> {
        self.try_wait(|_| {}).map(drop).map_err(iox_with(|| {
            format!("cannot read notifications of `{service}`")
        }))
    }
}

impl Wake for () {
    fn clear(&self, _: &str) -> Result<(), IpcError> {
        Ok(())
    }
}

impl Wake for Option<Listener<Svc>> {
    fn clear(&self, service: &str) -> Result<(), IpcError> {
        self.as_ref().map_or(Ok(()), |l| l.clear(service))
    }
}

/// A subscriber read without a listener ([`Ipc::polled_subscriber`]).
pub type Polled<T> = Subscriber<T, ()>;

/// A subscriber with its listener (or without, see [`Wake`]); counts what it receives and the
/// gaps in sequence numbers.
#[derive(Debug)]
pub struct Subscriber<T: Message, L: Wake = Listener<Svc>> {
    port: iceoryx2::port::subscriber::Subscriber<Svc, T, ()>,
    listener: L,
    // A Cell so that receiving takes `&self`: the listener stays borrowed by a WaitSet guard
    // while the loop receives.
    last_seq: Cell<u64>,
    counters: Rc<Counters>,
    service: String,
}

impl<T: Message> Subscriber<T> {
    /// The listener to attach to a WaitSet (notification or deadline).
    pub fn listener(&self) -> &Listener<Svc> {
        &self.listener
    }
}

impl<T: Message> Subscriber<T, Option<Listener<Svc>>> {
    /// The listener to attach to a WaitSet, if this subscriber has one.
    pub fn listener(&self) -> Option<&Listener<Svc>> {
        self.listener.as_ref()
    }
}

impl<T: Message, L: Wake> Subscriber<T, L> {
    /// Consumes pending notifications and returns every message received since the last call,
    /// oldest first, through `f`. Returns how many arrived.
    pub fn drain(&self, mut f: impl FnMut(T)) -> Result<usize, IpcError> {
        // Consume the wake-ups first, so a message arriving during the receive loop wakes us again.
        self.listener.clear(&self.service)?;
        let mut n = 0;
        while let Some(sample) = self
            .port
            .receive()
            .map_err(iox_with(|| format!("cannot receive on `{}`", self.service)))?
        {
            let msg = *sample.payload();
            self.count(msg.header().seq);
            f(msg);
            n += 1;
        }
        Ok(n)
    }

    /// Like [`Subscriber::drain`] but keeps only the newest message.
    pub fn latest(&self) -> Result<Option<T>, IpcError> {
        let mut last = None;
        self.drain(|m| last = Some(m))?;
        Ok(last)
    }

    fn count(&self, seq: u64) {
        let c = &self.counters;
        c.msgs_in.set(c.msgs_in.get() + 1);
        let last = self.last_seq.get();
        // A restarted publisher starts again at 1: a smaller number is a new stream, not a loss.
        if last != 0 && seq > last + 1 {
            c.dropped.set(c.dropped.get() + (seq - last - 1));
        }
        self.last_seq.set(seq);
    }

    /// The service this subscriber reads.
    pub fn service(&self) -> &str {
        &self.service
    }
}

/// Collects loop timing and publishes [`Diagnostics`] once a second.
#[derive(Debug)]
pub struct DiagnosticsReporter {
    publisher: Publisher<Diagnostics>,
    process: String,
    periods_us: Vec<f32>,
    execs_us: Vec<f32>,
    last_start_ns: u64,
}

impl DiagnosticsReporter {
    /// Records one handled wake-up that ran from `start_ns` to `end_ns`.
    pub fn record(&mut self, start_ns: u64, end_ns: u64) {
        if self.last_start_ns != 0 {
            push_bounded(
                &mut self.periods_us,
                (start_ns.saturating_sub(self.last_start_ns)) as f32 / 1e3,
            );
        }
        self.last_start_ns = start_ns;
        push_bounded(
            &mut self.execs_us,
            (end_ns.saturating_sub(start_ns)) as f32 / 1e3,
        );
    }

    fn publish(&mut self, counters: &Counters) {
        let mut d = Diagnostics {
            msgs_in: counters.msgs_in.get(),
            msgs_out: counters.msgs_out.get(),
            msgs_dropped: counters.dropped.get(),
            faults: counters.faults.get(),
            wakeups: self.execs_us.len() as u32,
            ..Diagnostics::default()
        };
        (d.period_median_us, d.period_max_us) = median_max(&mut self.periods_us);
        (d.exec_median_us, d.exec_max_us) = median_max(&mut self.execs_us);
        write_fixed_text(&mut d.process, &self.process);
        write_fixed_text(&mut d.last_fault, &counters.last_fault.borrow());
        self.periods_us.clear();
        self.execs_us.clear();
        if let Err(e) = self.publisher.publish(d, 0) {
            eprintln!("[{}] cannot publish diagnostics: {e}", self.process);
        }
    }
}

/// Keeps the per-second sample buffers bounded even if a loop spins far faster than expected.
fn push_bounded(v: &mut Vec<f32>, x: f32) {
    if v.len() < 100_000 {
        v.push(x);
    }
}

/// Median and maximum of `v` (0, 0 when empty). Reorders `v`.
pub fn median_max(v: &mut [f32]) -> (f32, f32) {
    if v.is_empty() {
        return (0.0, 0.0);
    }
    let mid = v.len() / 2;
    let (_, median, _) = v.select_nth_unstable_by(mid, f32::total_cmp);
    let median = *median;
    let max = v.iter().copied().fold(f32::MIN, f32::max);
    (median, max)
}

/// The publish-subscribe services of `domain` whose name starts with `prefix` and whose payload
/// `select` accepts, each with what `select` made of its iceoryx2 type name (`hexapod::Diagnostics`,
/// [`crate::catalog::MessageInfo::type_name`]), sorted by name and without duplicates.
///
/// For tools that find services as they appear (the recorder takes every kind it knows,
/// `hexapod-top` every `hexapod/diag/*` of [`Diagnostics`]). Each service's static config is read,
/// which is slow (tens of milliseconds in a debug build): run it on [`spawn_periodic`]'s thread,
/// not in a loop that must keep its period.
pub fn discover<K: Ord>(
    domain: &str,
    prefix: &str,
    mut select: impl FnMut(&str) -> Option<K>,
) -> Result<Vec<(String, K)>, IpcError> {
    use iceoryx2::service::static_config::messaging_pattern::MessagingPattern;
    let config = domain_config(domain)?;
    let mut found = Vec::new();
    Svc::list(&config, |details| {
        let cfg = &details.static_details;
        let name = cfg.name().as_str();
        if name.starts_with(prefix)
            && let MessagingPattern::PublishSubscribe(ps) = cfg.messaging_pattern()
            && let Some(k) = select(&ps.message_type_details().payload.type_name().to_string())
        {
            found.push((name.to_string(), k));
        }
        CallbackProgression::Continue
    })
    .map_err(iox(format!(
        "cannot list the services of domain `{domain}`"
    )))?;
    found.sort();
    found.dedup();
    Ok(found)
}

/// Runs `scan` every `every` on a thread of its own (named `name`) and hands each result to the
/// returned channel; a WaitSet that cannot be set up is one `Err` on it. For work too slow for a
/// process's loop, such as listing a domain's services (each one's static config is read: tens
/// of milliseconds in a debug build). The thread ends when the receiver is dropped. Its WaitSet
/// handles no signals: iceoryx2 keeps the last signal in one process-wide slot that the first
/// reader clears, and the loop's WaitSet must be the one that sees SIGINT.
pub fn spawn_periodic<T: Send + 'static>(
    name: &str,
    every: Duration,
    mut scan: impl FnMut() -> Result<T, String> + Send + 'static,
) -> std::io::Result<std::sync::mpsc::Receiver<Result<T, String>>> {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::Builder::new()
        .name(name.to_string())
        .spawn(move || {
            let Ok(ws) = WaitSetBuilder::new()
                .signal_handling_mode(SignalHandlingMode::Disabled)
                .create::<Svc>()
            else {
                let _ = tx.send(Err("cannot create a WaitSet for the scan".to_string()));
                return;
            };
            let Ok(tick) = ws.attach_interval(every) else {
                let _ = tx.send(Err("cannot attach the scan interval".to_string()));
                return;
            };
            let _ = ws.wait_and_process(|id| {
                if id.has_event_from(&tick) && tx.send(scan()).is_err() {
                    return CallbackProgression::Stop;
                }
                CallbackProgression::Continue
            });
        })?;
    Ok(rx)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::messages::{FootTargets, read_fixed_text};

    fn unique_domain(tag: &str) -> String {
        format!("t{}{}", std::process::id(), tag)
    }

    #[test]
    fn domain_is_resolved_and_validated() {
        assert_eq!(resolve_domain(Some("robot1")), "robot1");
        assert!(domain_config("bad domain").is_err());
        assert!(domain_config("").is_err());
        assert!(domain_config(&"x".repeat(33)).is_err());
        let c = domain_config("ok-1_a").expect("valid");
        assert_eq!(c.global.prefix.as_bytes(), b"hx_ok-1_a_");
    }

    /// The files of `domain` in /dev/shm and under /tmp/iceoryx2 (iceoryx2's default root).
    fn files_of(domain: &str) -> Vec<String> {
        fn walk(dir: &std::path::Path, prefix: &str, found: &mut Vec<String>) {
            for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
                let path = e.path();
                if path.is_dir() {
                    walk(&path, prefix, found);
                } else if e.file_name().to_string_lossy().starts_with(prefix) {
                    found.push(path.display().to_string());
                }
            }
        }
        let prefix = format!("hx_{domain}_");
        let mut found = Vec::new();
        walk(std::path::Path::new(SHM_DIR), &prefix, &mut found);
        walk(std::path::Path::new("/tmp/iceoryx2"), &prefix, &mut found);
        found
    }

    #[test]
    fn dropping_the_last_ipc_of_a_domain_leaves_no_file() {
        let domain = unique_domain("clean");
        {
            let a = Ipc::open("a", &domain).expect("node a");
            let b = Ipc::open("b", &domain).expect("node b");
            let mut p = a
                .publisher::<FootTargets>("hexapod/test/clean")
                .expect("pub");
            let s = b
                .subscriber::<FootTargets>("hexapod/test/clean")
                .expect("sub");
            p.publish(FootTargets::default(), 0).expect("send");
            assert!(s.latest().expect("receive").is_some());
            drop((p, s));
            drop(a);
            // b still runs: the domain's counter must stay for it.
            assert!(
                files_of(&domain)
                    .iter()
                    .any(|f| f.ends_with(".global_mgmt")),
                "{:?}",
                files_of(&domain)
            );
        }
        assert_eq!(files_of(&domain), Vec::<String>::new());
    }

    #[test]
    fn only_the_domains_own_counter_matches() {
        let (pre, suf) = (b"hx_a_".as_slice(), b".global_mgmt".as_slice());
        let hash = "9204dd183d1c4d8e1ff592a30766ffa6765aa8b5";
        let own = format!("hx_a_{hash}_node.0_10_0.global_mgmt");
        let other = format!("hx_a_b_{hash}_node.0_10_0.global_mgmt");
        let data = format!("hx_a_{hash}_1234.data");
        assert!(is_domain_counter(own.as_bytes(), pre, suf));
        assert!(!is_domain_counter(other.as_bytes(), pre, suf));
        assert!(!is_domain_counter(data.as_bytes(), pre, suf));
    }

    #[test]
    fn discovery_finds_by_prefix_and_payload_type() {
        let domain = unique_domain("disc");
        let ipc = Ipc::open("test", &domain).expect("node");
        let _a = ipc
            .publisher::<Diagnostics>("hexapod/diag/alpha")
            .expect("publisher");
        let _b = ipc
            .subscriber::<Diagnostics>("hexapod/diag/beta")
            .expect("subscriber");
        // Under the prefix but of another type; of the type but under another prefix.
        let _c = ipc
            .publisher::<FootTargets>("hexapod/diag/gamma")
            .expect("publisher");
        let _d = ipc
            .publisher::<Diagnostics>("hexapod/other/delta")
            .expect("publisher");
        let diag = |t: &str| (t == Diagnostics::INFO.type_name).then_some(());
        let names: Vec<String> = discover(&domain, services::DIAG_PREFIX, diag)
            .expect("list")
            .into_iter()
            .map(|(n, ())| n)
            .collect();
        assert_eq!(names, ["hexapod/diag/alpha", "hexapod/diag/beta"]);
        // What `select` makes of the type name comes back with each.
        let all = discover(&domain, "hexapod/", |t| Some(t.to_string())).expect("list");
        assert!(
            all.contains(&(
                "hexapod/diag/gamma".to_string(),
                FootTargets::INFO.type_name.to_string()
            )),
            "{all:?}"
        );
        // The event services of the same names are not publish-subscribe: listed once each.
        assert_eq!(all.len(), 4, "{all:?}");
        assert!(matches!(
            discover(&domain, "", diag),
            Ok(v) if v.len() == 3
        ));
        assert!(discover("bad domain", "", diag).is_err());
    }

    #[test]
    fn median_and_max() {
        let mut v = [5.0, 1.0, 3.0, 2.0, 4.0];
        assert_eq!(median_max(&mut v), (3.0, 5.0));
        assert_eq!(median_max(&mut []), (0.0, 0.0));
    }

    #[test]
    fn publish_notifies_and_subscriber_counts_gaps() {
        let domain = unique_domain("pub");
        let ipc = Ipc::open("test", &domain).expect("node");
        let mut p = ipc
            .publisher::<FootTargets>("hexapod/test/feet")
            .expect("publisher");
        let s = ipc
            .subscriber::<FootTargets>("hexapod/test/feet")
            .expect("subscriber");
        let h = p.publish(FootTargets::default(), 42).expect("send");
        assert_eq!((h.seq, h.origin_ns), (1, 42));
        // The notification is pending on the listener: a WaitSet would wake.
        let mut woke = 0;
        s.listener().try_wait(|_| woke += 1).expect("try_wait");
        assert!(woke >= 1, "publish must notify");
        let got = s.latest().expect("receive").expect("one message");
        assert_eq!(got.header, h);
        // Skip seq 2 and 3: the subscriber must count two dropped messages.
        let mut m = FootTargets::default();
        m.header.seq = 4;
        p.send_as_is(m).expect("send");
        assert_eq!(s.latest().expect("receive").map(|m| m.header.seq), Some(4));
        assert_eq!(ipc.counters.dropped.get(), 2);
        assert_eq!(ipc.counters.msgs_in.get(), 2);
        assert_eq!(ipc.counters.msgs_out.get(), 2);
    }

    #[test]
    fn domains_do_not_see_each_other() {
        let a = Ipc::open("a", &unique_domain("da")).expect("node a");
        let b = Ipc::open("b", &unique_domain("db")).expect("node b");
        let mut p = a
            .publisher::<FootTargets>("hexapod/test/iso")
            .expect("publisher");
        let s = b
            .subscriber::<FootTargets>("hexapod/test/iso")
            .expect("subscriber");
        p.publish(FootTargets::default(), 0).expect("send");
        assert_eq!(s.latest().expect("receive"), None);
    }

    #[test]
    fn run_publishes_diagnostics_and_stops_on_request() {
        let domain = unique_domain("diag");
        let ipc = Ipc::open("diagtest", &domain).expect("node");
        let probe = Ipc::open("probe", &domain).expect("probe node");
        let diag = probe
            .subscriber::<Diagnostics>(&services::diag("diagtest"))
            .expect("diag subscriber");
        ipc.fault("something broke");
        let ws = ipc.waitset().expect("waitset");
        let tick = ws
            .attach_interval(Duration::from_millis(20))
            .expect("interval");
        let mut ticks = 0;
        let mut got = None;
        // Read while the run is alive: a dropped publisher takes its unread samples with it.
        let end = ipc
            .run(&ws, |id| {
                if id.has_event_from(&tick) {
                    ticks += 1;
                    got = got.or(diag.latest().expect("receive"));
                }
                if got.is_some() || ticks >= 150 {
                    CallbackProgression::Stop
                } else {
                    CallbackProgression::Continue
                }
            })
            .expect("run");
        assert_eq!(end, Shutdown::Stopped);
        let d = got.expect("diagnostics published within 3 s");
        assert_eq!(read_fixed_text(&d.process), "diagtest");
        assert_eq!(read_fixed_text(&d.last_fault), "something broke");
        assert_eq!(d.faults, 1);
        assert!(d.wakeups > 10, "{d:?}");
        assert!(d.period_median_us > 1_000.0, "20 ms ticks: {d:?}");
    }
}
