//! hexapod-servo-bus: servo ticks to Dynamixel Protocol 1.0 on the wire, servo states back.
//!
//! - [`protocol`]: the Protocol 1.0 codec for both ends of the wire (instruction and status
//!   packets, checksum, SYNC_WRITE, the ArbotiX SYNC_READ, a streaming decoder that resyncs on
//!   `FF FF`). The sim-plant's wire face uses it for the servo side.
//! - [`port`]: the byte port trait the bus talks through, and its `serialport` implementation.
//! - [`bus`]: the master end: requests and answers, direct or through the ArbotiX-M relay.
//! - [`timing`]: wire time per exchange and the read budget of a control period.
//! - [`driver`]: start-up, one cycle per JointTargets, faults, watchdog hold, sit-down.
//! - [`tools`]: the owner's tools (scan, read, write, torque, set-id).
//!
//! Inputs: `hexapod/ik/joints` (JointTargets). Output: `hexapod/servo/state` (ServoStates), one per
//! cycle. Bad input on the wire (garbage, bad checksums, silence) is counted and survived; a
//! servo that stops answering is marked offline and retried; nothing on the line is fatal.
//!
//! Error policy: the library returns thiserror enums ([`bus::BusError`], [`driver::StartError`],
//! [`protocol::ProtocolError`]); the binary adds context with anyhow and reports bus events
//! through `Ipc::fault`.

pub mod bus;
pub mod driver;
pub mod port;
pub mod protocol;
pub mod timing;
pub mod tools;

pub use bus::{Bus, BusError, Transport};
pub use driver::{Driver, DriverConfig, Event, Phase, StartError};
pub use port::{BytePort, Serial};
