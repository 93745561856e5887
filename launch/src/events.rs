//! The launcher's own face on iceoryx2: it publishes what happens to its processes as
//! [`LaunchEvent`]s on `hexapod/launch/events` (so a recording tells the run's story itself), and
//! it reads how many publishers a service has (readiness: a process is ready when its service
//! has a publisher, not merely when some subscriber has created it).
//!
//! Late subscribers: the launcher creates its service with a history of [`HISTORY`] events
//! before it starts anything. iceoryx2 hands a new subscriber the history on the publisher's
//! next send, so the recorder (started first; its own `started` event comes before it listens)
//! and a restarted recorder (its predecessor's exit and the restart come while none listens) get
//! them with the launcher's next event, at the latest its `ready`. A restarted recorder so
//! records some events its predecessor had already recorded: the report counts each sequence
//! number once.
//!
//! Nothing here may stop the supervision: a failure to open or to publish is reported once and
//! the set runs on without the events.

use hexapod_types::ipc::{Ipc, Publisher, Svc};
use hexapod_types::{LaunchEvent, Message, services};
use iceoryx2::prelude::*;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenError;
use iceoryx2::service::messaging_pattern::MessagingPattern;
use iceoryx2::service::static_config::messaging_pattern::MessagingPattern as StaticPattern;

/// Events kept for late subscribers: more than a run's start and several restarts produce
/// before the recorder listens, and no more than a subscriber's buffer (64) holds.
pub const HISTORY: usize = 32;

/// The launcher's node in the set's domain and its event publisher.
#[derive(Debug)]
pub struct Events {
    // Drop order: the publisher and the factory before the node.
    publisher: Option<Publisher<LaunchEvent>>,
    service: Option<PubSubFactory>,
    ipc: Ipc,
    failed: bool,
}

type PubSubFactory =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<Svc, LaunchEvent, ()>;

impl Events {
    /// Opens the node `hexapod-launch` in `domain` and the event service. Returns the events and,
    /// if the service could not be opened (the node could), why: the caller says so once.
    pub fn open(domain: &str) -> Result<(Self, Option<String>), String> {
        let ipc = Ipc::open("launch", domain).map_err(|e| e.to_string())?;
        // Created here with a history; every other opener (Ipc's own settings: history 1) only
        // asks for at least what it needs, which this service has.
        let service = ServiceName::new(services::LAUNCH_EVENTS)
            .ok()
            .and_then(|name| {
                ipc.node()
                    .service_builder(&name)
                    .publish_subscribe::<LaunchEvent>()
                    .max_publishers(4)
                    .max_subscribers(12)
                    .max_nodes(24)
                    .subscriber_max_buffer_size(64)
                    .history_size(HISTORY)
                    .open_or_create()
                    .ok()
            });
        let (publisher, why) = match ipc.publisher::<LaunchEvent>(services::LAUNCH_EVENTS) {
            Ok(p) => (Some(p), None),
            Err(e) => (None, Some(e.to_string())),
        };
        Ok((
            Self {
                failed: publisher.is_none(),
                publisher,
                service,
                ipc,
            },
            why,
        ))
    }

    /// Publishes one event. Returns the error text the first time publishing fails (to be
    /// reported once), `None` otherwise; the event is lost either way.
    pub fn publish(&mut self, event: LaunchEvent) -> Option<String> {
        let publisher = self.publisher.as_mut()?;
        match publisher.publish(event, 0) {
            Ok(_) => None,
            Err(e) if !self.failed => {
                self.failed = true;
                Some(e.to_string())
            }
            Err(_) => None,
        }
    }

    /// How many subscribers read the launcher's events now (0 when unknown).
    pub fn subscribers(&self) -> usize {
        self.service
            .as_ref()
            .map_or(0, |f| f.dynamic_config().number_of_subscribers())
    }

    /// How many publishers `service` has now: `Ok(None)` when the service does not exist.
    pub fn publishers(&self, service: &str) -> Result<Option<usize>, CountError> {
        publishers(&self.ipc, service)
    }
}

/// Why the publishers of a service could not be counted.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CountError {
    /// It carries a type outside the contract's table: only its existence can be checked.
    #[error("it carries `{0}`, not a type of the contract")]
    Foreign(String),
    /// iceoryx2 refused to read or open it (it may be being created right now).
    #[error("{0}")]
    Failed(String),
}

/// See [`Events::publishers`].
fn publishers(ipc: &Ipc, service: &str) -> Result<Option<usize>, CountError> {
    let failed = |e: &dyn core::fmt::Debug| CountError::Failed(format!("{e:?}"));
    let name = ServiceName::new(service).map_err(|e| failed(&e))?;
    let details = Svc::details(
        &name,
        ipc.node().config(),
        MessagingPattern::PublishSubscribe,
    )
    .map_err(|e| failed(&e))?;
    let Some(details) = details else {
        return Ok(None);
    };
    let StaticPattern::PublishSubscribe(ps) = details.static_details.messaging_pattern() else {
        return Ok(None);
    };
    let type_name = ps.message_type_details().payload.type_name().to_string();
    macro_rules! count {
        ($($n:ident: $ty:ty => $s:expr),* $(,)?) => {
            match type_name.as_str() {
                $(t if t == <$ty as Message>::INFO.type_name => count_of::<$ty>(ipc, &name),)*
                other => Err(CountError::Foreign(other.to_string())),
            }
        };
    }
    hexapod_types::for_each_message!(count)
}

/// Opens (never creates) `name` as a service of `T` and counts its publishers.
fn count_of<T: Message>(ipc: &Ipc, name: &ServiceName) -> Result<Option<usize>, CountError> {
    match ipc
        .node()
        .service_builder(name)
        .publish_subscribe::<T>()
        .open()
    {
        Ok(f) => Ok(Some(f.dynamic_config().number_of_publishers())),
        // Gone between the look-up and the open.
        Err(PublishSubscribeOpenError::DoesNotExist) => Ok(None),
        Err(e) => Err(CountError::Failed(format!("{e:?}"))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hexapod_test_support::TestDomain;
    use hexapod_types::MotionCommand;

    /// A subscriber alone does not count; a publisher does; an unknown service is `None`.
    #[test]
    fn publishers_are_counted_not_subscribers() {
        let d = TestDomain::new("evcount");
        let (events, why) = Events::open(d.name()).expect("node");
        assert_eq!(why, None);
        let other = Ipc::open("other", d.name()).expect("other node");
        let service = "hexapod/test/count";
        assert_eq!(events.publishers(service), Ok(None));
        let sub = other
            .subscriber::<MotionCommand>(service)
            .expect("subscriber");
        assert_eq!(events.publishers(service), Ok(Some(0)));
        let publisher = other
            .publisher::<MotionCommand>(service)
            .expect("publisher");
        assert_eq!(events.publishers(service), Ok(Some(1)));
        drop(publisher);
        assert_eq!(events.publishers(service), Ok(Some(0)));
        drop(sub);
        // A type outside the contract cannot be opened by the launcher: it says which.
        let name = ServiceName::new("hexapod/test/foreign").expect("name");
        let _foreign = other
            .node()
            .service_builder(&name)
            .publish_subscribe::<u64>()
            .create()
            .expect("a service of u64");
        assert_eq!(
            events.publishers("hexapod/test/foreign"),
            Err(CountError::Foreign("u64".into()))
        );
    }

    /// A subscriber that connects after the events were published still gets them (the
    /// history), with the launcher's next event.
    #[test]
    fn a_late_subscriber_gets_the_earlier_events() {
        let d = TestDomain::new("evlate");
        let (mut events, _) = Events::open(d.name()).expect("node");
        let mut e = LaunchEvent::default();
        for kind in 1..=3 {
            e.kind = kind;
            assert_eq!(events.publish(e), None);
        }
        let other = Ipc::open("late", d.name()).expect("node");
        let sub = other
            .subscriber::<LaunchEvent>(services::LAUNCH_EVENTS)
            .expect("subscriber");
        e.kind = 4;
        assert_eq!(events.publish(e), None);
        let mut got = Vec::new();
        sub.drain(|m| got.push((m.header.seq, m.kind)))
            .expect("drain");
        assert_eq!(got, [(1, 1), (2, 2), (3, 3), (4, 4)]);
    }
}
