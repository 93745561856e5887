//! Subscribers of any message kind behind one type, for the shell: iceoryx2 services are typed
//! at compile time, the live view learns their types at run time (discovery's type names), and
//! the closed set of kinds (shared-types' table of the messages) makes that a `match`.

use hexapod_types::ipc::{Ipc, IpcError, Polled};
use hexapod_viz::{AnyMessage, Kind};

macro_rules! any_subscriber {
    ($($name:ident: $ty:ty => $service:expr),* $(,)?) => {
        /// A subscriber of any kind.
        #[derive(Debug)]
        pub enum AnySubscriber { $(
            #[doc = concat!("Of [`", stringify!($name), "`](hexapod_types::", stringify!($name), ").")]
            $name(Polled<$ty>)
        ),* }

        impl AnySubscriber {
            /// Opens a subscriber of `kind` on `service`, without a listener: the view drains on
            /// its own interval, and a listener nobody waits on costs every publish a
            /// notification.
            pub fn open(ipc: &Ipc, kind: Kind, service: &str) -> Result<Self, IpcError> {
                Ok(match kind { $(Kind::$name => AnySubscriber::$name(ipc.polled_subscriber::<$ty>(service)?)),* })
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
    };
}

hexapod_types::for_each_message!(any_subscriber);
