//! hexapod-remote: every source of motion commands.
//!
//! The Commander and keyboard teleop's libraries live in `hexapod-teleop` (below the processes,
//! so `hexapod-top --teleop` runs the same keyboard core) and are re-exported here under their
//! old paths:
//!
//! - [`commander`]: the ArbotiX Commander frame decoder (streaming, never blocks, never panics).
//! - [`frame_filter`]: one false frame (past the 8-bit checksum) changes no button and makes no
//!   stick jump: buttons need two consecutive frames that agree, sticks are rate-limited.
//! - [`mapping`]: sticks and buttons to [`hexapod_types::MotionCommand`], the TOML mapping
//!   config with PhantomX defaults, and the link-loss watchdog ([`mapping::CommanderLink`]).
//! - [`gate`]: when a command is due (on change and at a minimum rate).
//! - [`teleop`]: keyboard keys as a virtual Commander (sticks and buttons).
//! - [`keyboard_core`]: the keyboard's repeat and last stop, the virtual Commander's frames.
//! - [`input_event`], [`gamepad`], [`gamepad_core`]: a Linux gamepad (evdev records, the TOML
//!   mapping, the event core with its stale-input, link-loss, hot-plug and arming rules).
//!
//! This crate's own:
//!
//! - [`scenario`]: timed motion commands and simulator events from `launch/scenarios/*.toml`, and
//!   the [`scenario::Player`] that plays them against a clock the caller owns.
//! - The event cores of the `serial` and `script` subcommands, each the whole behaviour of one:
//!   [`serial_core`] (republishing, link loss, the port's reopen back-off, the last stop),
//!   [`script_core`] (playback timing, grace period, the stop when interrupted). Events carry
//!   their time; the cores return what to publish and what to do with the port.
//!
//! The library holds no clock and does no I/O beyond reading files: time comes in as arguments.
//! The binary `hexapod-remote` wires the serial port, the terminal and the iceoryx2 services to
//! the cores and carries out their actions.
//! Error policy: library errors are thiserror enums that name the bad key or path; nothing here
//! panics on input.

pub use hexapod_teleop::{
    commander, frame_filter, gamepad, gamepad_core, gate, input_event, keyboard_core, mapping,
    teleop,
};

pub mod scenario;
pub mod script_core;
pub mod serial_core;
