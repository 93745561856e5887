//! hexapod-top: the operator's console, the robot's health at a glance in a terminal (issue 18).
//!
//! Input: the stack's services as any reader sees them: [`hexapod_types::ServoStates`]
//! (`hexapod/servo/state`), [`hexapod_types::MotionCommand`] (`hexapod/motion/command`),
//! [`hexapod_types::FootTargets`] (`hexapod/gait/feet`), [`hexapod_types::ImuSample`]
//! (`hexapod/imu/sample`), every process's [`hexapod_types::Diagnostics`]
//! (`hexapod/diag/<process>`) and the launcher's [`hexapod_types::LaunchEvent`]s
//! (`hexapod/launch/events`), and with a log folder (`--logs`, or the launcher's
//! `HEXAPOD_RUN_DIR`) the processes' `*.log` files. Output: a screen, redrawn a few times a
//! second; it publishes nothing but its own Diagnostics, and with `--teleop` the keyboard
//! teleop's [`hexapod_types::MotionCommand`]s (`hexapod/motion/command`, through the same core
//! as `hexapod-remote keyboard`: `hexapod_teleop::keyboard_core`).
//!
//! - [`dashboard::Dashboard`] is the whole behaviour without terminal or iceoryx2: messages
//!   with their arrival time in, [`dashboard::Dashboard::tick`] with the refresh's time, and
//!   what the screen shows out (servos, command and plan, processes, the fault list).
//! - [`rules`] holds every warning threshold (voltage, temperature, load, error bits, silence)
//!   as a named constant with its reason, each unit-tested over its range.
//! - [`render::render`] draws a dashboard with ratatui into any backend, 80x24 and up, with
//!   colours and text markers (`!` warn, `X` critical) for monochrome terminals.
//! - [`keys`] says what each key does, in the dashboard and in teleop mode, and translates
//!   crossterm's key events to the bytes the teleop's core takes.
//! - [`logtail::LogTail`] follows a folder's `*.log` files for the log pane: only new bytes,
//!   bounded per poll, never blocking, whatever the files hold.
//! - [`demo`] makes a plausible second of messages, for the benchmark, the tests and the
//!   README's captures.
//!
//! The `hexapod-top` binary only subscribes, drains on its refresh interval, ticks, draws,
//! reads keys, runs the teleop's core and the log tail, and publishes what the core returns. Bad input (any field value, a process name of bytes that are not UTF-8, a
//! terminal of 1x1) never panics.

pub mod dashboard;
pub mod demo;
pub mod keys;
pub mod logtail;
pub mod render;
pub mod rules;

pub use dashboard::{Dashboard, FaultEntry, ServoView};
pub use render::render;
pub use rules::Level;
