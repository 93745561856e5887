//! hexapod-top: the operator's console, the robot's health at a glance in a terminal (issue 18).
//!
//! Input: the stack's services as any reader sees them: [`hexapod_types::ServoStates`]
//! (`hexapod/servo/state`), [`hexapod_types::MotionCommand`] (`hexapod/motion/command`),
//! [`hexapod_types::FootTargets`] (`hexapod/gait/feet`), [`hexapod_types::ImuSample`]
//! (`hexapod/imu/sample`), every process's [`hexapod_types::Diagnostics`]
//! (`hexapod/diag/<process>`) and the launcher's [`hexapod_types::LaunchEvent`]s
//! (`hexapod/launch/events`). Output: a screen, redrawn a few times a second; it publishes
//! nothing but its own Diagnostics.
//!
//! - [`dashboard::Dashboard`] is the whole behaviour without terminal or iceoryx2: messages
//!   with their arrival time in, [`dashboard::Dashboard::tick`] with the refresh's time, and
//!   what the screen shows out (servos, command and plan, processes, the fault list).
//! - [`rules`] holds every warning threshold (voltage, temperature, load, error bits, silence)
//!   as a named constant with its reason, each unit-tested over its range.
//! - [`render::render`] draws a dashboard with ratatui into any backend, 80x24 and up, with
//!   colours and text markers (`!` warn, `X` critical) for monochrome terminals.
//! - [`demo`] makes a plausible second of messages, for the benchmark, the tests and the
//!   README's capture.
//!
//! The `hexapod-top` binary only subscribes, drains on its refresh interval, ticks, draws and
//! reads keys. Bad input (any field value, a process name of bytes that are not UTF-8, a
//! terminal of 1x1) never panics.

pub mod dashboard;
pub mod demo;
pub mod render;
pub mod rules;

pub use dashboard::{Dashboard, FaultEntry, ServoView};
pub use render::render;
pub use rules::Level;
