//! The iceoryx2 face shared by `hexapod-record` and `hexapod-replay`: subscribers and publishers
//! of any [`Kind`] behind one type, and discovery of the services of a domain.
//!
//! iceoryx2 services are typed at compile time; a recorder opens services whose types it learns at
//! run time (from discovery's type names). The closed set of kinds (shared-types' table of the
//! messages) makes that a `match`.

use hexapod_types::ipc::{self, Ipc, IpcError, Publisher, Subscriber, Svc};
use iceoryx2::port::listener::Listener;

use crate::kinds::{AnyMessage, Kind};

macro_rules! any_port {
    ($($name:ident: $ty:ty => $service:expr),* $(,)?) => {
        /// A subscriber of any kind.
        #[derive(Debug)]
        pub enum AnySubscriber { $(
            #[doc = concat!("Of [`", stringify!($name), "`](hexapod_types::", stringify!($name), ").")]
            $name(Subscriber<$ty, Option<Listener<Svc>>>)
        ),* }

        /// A publisher of any kind.
        #[derive(Debug)]
        pub enum AnyPublisher { $(
            #[doc = concat!("Of [`", stringify!($name), "`](hexapod_types::", stringify!($name), ").")]
            $name(Publisher<$ty>)
        ),* }

        impl AnySubscriber {
            /// Opens a subscriber of `kind` on `service`, with a listener to wait on (`listen`) or
            /// without, for a reader that drains on its own interval (a listener nobody waits on
            /// still costs every publish a notification).
            pub fn open(ipc: &Ipc, kind: Kind, service: &str, listen: bool) -> Result<Self, IpcError> {
                Ok(match kind { $(Kind::$name => AnySubscriber::$name(ipc.subscriber_listening::<$ty>(service, listen)?)),* })
            }

            /// The listener to attach to a WaitSet, if opened with one.
            pub fn listener(&self) -> Option<&Listener<Svc>> {
                match self { $(AnySubscriber::$name(s) => s.listener()),* }
            }

            /// Every message received since the last call, oldest first.
            pub fn drain(&self, mut f: impl FnMut(AnyMessage)) -> Result<usize, IpcError> {
                match self { $(AnySubscriber::$name(s) => s.drain(|m| f(AnyMessage::$name(m)))),* }
            }

            /// The service read.
            pub fn service(&self) -> &str {
                match self { $(AnySubscriber::$name(s) => s.service()),* }
            }
        }

        impl AnyPublisher {
            /// Opens a publisher of `kind` on `service`.
            pub fn open(ipc: &Ipc, kind: Kind, service: &str) -> Result<Self, IpcError> {
                Ok(match kind { $(Kind::$name => AnyPublisher::$name(ipc.publisher::<$ty>(service)?)),* })
            }

            /// Sends `msg` with its recorded header (`restamp` false) or with a fresh sequence
            /// number and stamp, its origin carried (`restamp` true). A message of another kind
            /// than the publisher's is refused.
            pub fn send(&mut self, msg: &AnyMessage, restamp: bool) -> Result<(), IpcError> {
                match (self, msg) {
                    $((AnyPublisher::$name(p), AnyMessage::$name(m)) => {
                        if restamp {
                            p.publish(*m, hexapod_types::time::carried_origin(&m.header)).map(|_| ())
                        } else {
                            p.send_as_is(*m)
                        }
                    })*
                    (p, m) => Err(IpcError::Iceoryx {
                        what: format!("cannot send on `{}`", p.service()),
                        detail: format!("a {} does not fit this service", m.kind().short_name()),
                    }),
                }
            }

            /// The service written.
            pub fn service(&self) -> &str {
                match self { $(AnyPublisher::$name(p) => p.service()),* }
            }
        }
    };
}

hexapod_types::for_each_message!(any_port);

/// The publish-subscribe services of `domain` whose name starts with `prefix` and whose payload
/// is one of the known kinds, sorted by name ([`hexapod_types::ipc::discover`] over [`Kind`]).
pub fn discover(domain: &str, prefix: &str) -> Result<Vec<(String, Kind)>, IpcError> {
    ipc::discover(domain, prefix, Kind::from_type_name)
}
