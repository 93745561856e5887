//! hexapod-servo-bus: servo ticks to Dynamixel Protocol 1.0 on the wire, servo states back.
//!
//! - The Protocol 1.0 codec is the crate `hexapod_dynamixel` (`dynamixel/`), below this one and
//!   shared with the sim-plant's wire face.
//! - [`port`]: the byte port trait the bus talks through, and its `serialport` implementation.
//! - [`bus`]: the master end: requests and answers, direct or through the ArbotiX-M relay.
//! - [`timing`]: wire time per exchange and the read budget of a control period.
//! - [`core`]: the process as one event-driven core ([`core::ServoCore`]): targets, ticks,
//!   the watchdog and shutdown in; states, faults and the end of a shutdown out.
//! - [`driver`]: start-up, one bus cycle, faults, watchdog hold, sit-down, low voltage.
//! - [`link`]: the servo-level bus operations the rules ask for ([`ServoLink`]), performed by
//!   the [`Bus`] on the wire (or an in-memory link in the unit tests).
//! - [`tools`]: the owner's tools (scan, read, write, torque, set-id).
//!
//! Inputs: `hexapod/ik/joints` (JointTargets). Output: `hexapod/servo/state` (ServoStates), one per
//! cycle. Bad input on the wire (garbage, bad checksums, silence) is counted and survived; a
//! servo that stops answering is marked offline and retried; nothing on the line is fatal.
//!
//! Error policy: the library returns thiserror enums ([`bus::BusError`], [`driver::StartError`],
//! [`hexapod_dynamixel::ProtocolError`]); the binary adds context with anyhow and reports bus events
//! through `Ipc::fault`.

pub mod bus;
pub mod core;
pub mod driver;
pub mod link;
#[cfg(test)]
mod mock;
pub mod port;
pub mod timing;
pub mod tools;

pub use crate::core::{Input, Output, Report, ServoCore};
pub use bus::{Bus, BusError, Transport};
pub use driver::{Driver, DriverConfig, Event, GoalSource, Phase, StartError};
pub use link::ServoLink;
pub use port::{BytePort, Serial};
