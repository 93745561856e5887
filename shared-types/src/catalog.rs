//! The table of the messages: every message type of the contract with the service it travels on,
//! written once.
//!
//! Tools that handle every message (the recorder's type-erased `Kind`, `AnyMessage`,
//! `AnySubscriber` and `AnyPublisher`, [`crate::services::ALL`], the [`crate::Message`] impls)
//! are all made from this one list, so adding a message type is one line in
//! [`for_each_message!`](crate::for_each_message) (plus its struct in [`crate::messages`] and its service name in
//! [`crate::services`]). [`MESSAGES`] is the same list as data, for code that looks types up at
//! run time (by service, by iceoryx2 type name), and every message type carries its own entry as
//! [`crate::Message::INFO`] (`FootTargets::INFO.service` is `hexapod/gait/feet`).

/// Calls `callback!` with the table of the messages, one entry per message type:
///
/// ```text
/// Name: path::to::Type => service_name_expression,
/// ```
///
/// `Name` is the type's own name (an identifier, usable as an enum variant), the path is
/// `$crate`-rooted (the caller needs no imports), and the service is a `&'static str` constant
/// of [`crate::services`]: the service the type is published on, or for a per-process service a
/// prefix ending in `/` ([`crate::services::DIAG_PREFIX`]).
///
/// ```
/// macro_rules! names {
///     ($($name:ident: $ty:ty => $service:expr),* $(,)?) => {
///         [$((stringify!($name), core::mem::size_of::<$ty>(), $service)),*]
///     };
/// }
/// let table = hexapod_types::for_each_message!(names);
/// assert_eq!(table[0], ("RemoteFrame", 48, "hexapod/remote/frame"));
/// ```
#[macro_export]
macro_rules! for_each_message {
    ($callback:ident) => {
        $callback! {
            RemoteFrame: $crate::RemoteFrame => $crate::services::REMOTE_FRAME,
            MotionCommand: $crate::MotionCommand => $crate::services::MOTION_COMMAND,
            ImuSample: $crate::ImuSample => $crate::services::IMU_SAMPLE,
            ImuRaw: $crate::ImuRaw => $crate::services::SIM_IMU_RAW,
            FootTargets: $crate::FootTargets => $crate::services::GAIT_FEET,
            Odometry: $crate::Odometry => $crate::services::GAIT_ODOMETRY,
            JointTargets: $crate::JointTargets => $crate::services::IK_JOINTS,
            ServoStates: $crate::ServoStates => $crate::services::SERVO_STATE,
            BodyTruth: $crate::BodyTruth => $crate::services::SIM_TRUTH,
            SimControl: $crate::SimControl => $crate::services::SIM_CONTROL,
            SimClock: $crate::SimClock => $crate::services::SIM_CLOCK,
            ClockAck: $crate::ClockAck => $crate::services::SIM_ACK_PREFIX,
            LaunchEvent: $crate::LaunchEvent => $crate::services::LAUNCH_EVENTS,
            Diagnostics: $crate::Diagnostics => $crate::services::DIAG_PREFIX,
        }
    };
}

/// One message type of the contract, as tools see it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MessageInfo {
    /// The type's own name, e.g. `FootTargets`.
    pub name: &'static str,
    /// The iceoryx2 type name, e.g. `hexapod::FootTargets` (also the MCAP schema name).
    pub type_name: &'static str,
    /// The service the type is published on; for per-process services the prefix, ending in `/`.
    pub service: &'static str,
    /// Size of the `#[repr(C)]` payload, bytes.
    pub size: usize,
}

impl MessageInfo {
    /// True when the type travels on one service per process ([`MessageInfo::service`] is a
    /// prefix, e.g. `hexapod/diag/`), false for one fixed service.
    pub const fn per_process(&self) -> bool {
        let b = self.service.as_bytes();
        !b.is_empty() && b[b.len() - 1] == b'/'
    }

    /// True when `service` carries this type: the fixed service itself, or a service under the
    /// prefix of a per-process type.
    pub fn carries(&self, service: &str) -> bool {
        if self.per_process() {
            service.len() > self.service.len() && service.starts_with(self.service)
        } else {
            service == self.service
        }
    }

    /// The entry of the type whose iceoryx2 type name is `type_name` (`hexapod::FootTargets`).
    pub fn by_type_name(type_name: &str) -> Option<&'static MessageInfo> {
        MESSAGES.iter().find(|m| m.type_name == type_name)
    }

    /// The entry of the type named `name` (`FootTargets`).
    pub fn by_name(name: &str) -> Option<&'static MessageInfo> {
        MESSAGES.iter().find(|m| m.name == name)
    }

    /// The entry of the type `service` carries, if it is one of the contract's services.
    pub fn by_service(service: &str) -> Option<&'static MessageInfo> {
        MESSAGES.iter().find(|m| m.carries(service))
    }
}

/// The [`MessageInfo`] of one entry of the table (for [`MESSAGES`] and [`crate::Message::INFO`]).
macro_rules! message_info {
    ($name:ident: $ty:ty => $service:expr) => {
        $crate::catalog::MessageInfo {
            name: stringify!($name),
            // The `#[type_name]` of every message follows this rule; a test below holds them to it.
            type_name: concat!("hexapod::", stringify!($name)),
            service: $service,
            size: core::mem::size_of::<$ty>(),
        }
    };
}
pub(crate) use message_info;

macro_rules! message_infos {
    ($($name:ident: $ty:ty => $service:expr),* $(,)?) => {
        &[$(message_info!($name: $ty => $service)),*]
    };
}

/// Every message type, in the order of [`for_each_message!`](crate::for_each_message).
pub const MESSAGES: &[MessageInfo] = crate::for_each_message!(message_infos);

/// How many message types travel on one fixed service (the length of [`crate::services::ALL`]).
pub const FIXED_SERVICES: usize = {
    let mut n = 0;
    let mut i = 0;
    while i < MESSAGES.len() {
        if !MESSAGES[i].per_process() {
            n += 1;
        }
        i += 1;
    }
    n
};

/// `(service, type name)` of every fixed service, in table order: [`crate::services::ALL`].
pub(crate) const fn fixed_services() -> [(&'static str, &'static str); FIXED_SERVICES] {
    let mut out = [("", ""); FIXED_SERVICES];
    let (mut i, mut j) = (0, 0);
    while i < MESSAGES.len() {
        if !MESSAGES[i].per_process() {
            out[j] = (MESSAGES[i].service, MESSAGES[i].name);
            j += 1;
        }
        i += 1;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::services;

    // `type_name` is an unsafe fn only because implementors promise the name is unique; reading
    // it has no safety condition.
    #[allow(unsafe_code)]
    #[test]
    fn the_table_matches_the_types() {
        use iceoryx2::prelude::ZeroCopySend;
        macro_rules! check {
            ($($name:ident: $ty:ty => $service:expr),* $(,)?) => {
                let mut i = 0;
                $(
                    let info = &MESSAGES[i];
                    assert_eq!(info.name, stringify!($name));
                    assert_eq!(info.type_name, unsafe { <$ty as ZeroCopySend>::type_name() });
                    assert_eq!(info.size, core::mem::size_of::<$ty>());
                    assert_eq!(info.service, $service);
                    assert_eq!(&<$ty as crate::Message>::INFO, info);
                    i += 1;
                )*
                assert_eq!(i, MESSAGES.len());
            };
        }
        crate::for_each_message!(check);
    }

    #[test]
    fn names_services_and_type_names_are_unique() {
        for (i, a) in MESSAGES.iter().enumerate() {
            for b in &MESSAGES[i + 1..] {
                assert_ne!(a.name, b.name);
                assert_ne!(a.type_name, b.type_name);
                assert!(
                    !a.carries(b.service) && !b.carries(a.service),
                    "{a:?} {b:?}"
                );
            }
        }
    }

    #[test]
    fn lookups_find_fixed_and_per_process_services() {
        let imu = MessageInfo::by_service(services::SIM_IMU_RAW).expect("imu raw");
        assert_eq!((imu.name, imu.type_name), ("ImuRaw", "hexapod::ImuRaw"));
        assert!(!imu.per_process());
        let diag = MessageInfo::by_service(&services::diag("gait")).expect("diag");
        assert_eq!(diag.name, "Diagnostics");
        assert!(diag.per_process());
        assert_eq!(MessageInfo::by_service(services::DIAG_PREFIX), None);
        assert_eq!(MessageInfo::by_service("hexapod/unknown"), None);
        assert_eq!(MessageInfo::by_service("hexapod/sim/imu_raw/x"), None);
        assert_eq!(
            MessageInfo::by_type_name("hexapod::FootTargets").map(|m| m.service),
            Some(services::GAIT_FEET)
        );
        assert_eq!(MessageInfo::by_name("BodyTruth").map(|m| m.size), Some(288));
        assert_eq!(
            MessageInfo::by_service(services::LAUNCH_EVENTS).map(|m| m.name),
            Some("LaunchEvent")
        );
        assert_eq!(MessageInfo::by_type_name("other::Thing"), None);
    }

    #[test]
    fn fixed_services_are_every_entry_but_the_per_process_ones() {
        let fixed: Vec<(&str, &str)> = MESSAGES
            .iter()
            .filter(|m| !m.per_process())
            .map(|m| (m.service, m.name))
            .collect();
        assert_eq!(fixed, services::ALL);
        let per_process: Vec<&str> = MESSAGES
            .iter()
            .filter(|m| m.per_process())
            .map(|m| m.name)
            .collect();
        assert_eq!(
            per_process,
            ["ClockAck", "Diagnostics"],
            "the per-process types: the clock's answers and the diagnostics"
        );
        assert_eq!(FIXED_SERVICES, MESSAGES.len() - per_process.len());
    }
}
