//! The hexapod stack's contract: messages, service names, the robot description, time stamps and
//! the IPC layer that every process uses.
//!
//! Everything that crosses a process boundary is defined here, once, so that separately built
//! processes agree on it (iceoryx2 refuses to connect two differently compiled copies of a type).

pub mod catalog;
pub mod chain;
pub mod clock;
pub mod geometry;
pub mod ipc;
pub mod messages;
pub mod robot;
pub mod services;
pub mod ticker;
pub mod time;

pub use messages::*;
pub use robot::{DescriptionError, RobotArgError, RobotDescription};
