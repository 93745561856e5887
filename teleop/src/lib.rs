//! hexapod-teleop: the Commander and keyboard teleop, a library below the processes.
//!
//! Two processes drive the robot from a person's hands: `hexapod-remote` (the Commander on its
//! XBee, the keyboard on a raw terminal, the virtual Commander) and `hexapod-top --teleop` (the
//! keyboard inside the dashboard). No process crate may depend on another
//! (`tests/tests/structure.rs`), so what they share lives here, and a key, a stick or a button
//! means the same thing in both:
//!
//! - [`commander`]: the ArbotiX Commander frame and its streaming decoder (never blocks, never
//!   panics).
//! - [`frame_filter`]: one false frame (past the 8-bit checksum) changes no button and makes no
//!   stick jump: buttons need two consecutive frames that agree, sticks are rate-limited.
//! - [`mapping`]: sticks and buttons to [`hexapod_types::MotionCommand`], the TOML mapping
//!   config with PhantomX defaults, and the link-loss watchdog ([`mapping::CommanderLink`]).
//! - [`gate`]: when a command is due (on change and at a minimum rate).
//! - [`teleop`]: keyboard keys as a virtual Commander (sticks and buttons).
//! - [`keyboard_core`]: the keyboard teleop's event core (key bytes and ticks in, commands out;
//!   the repeat, what ends a session, the last stop) and the virtual Commander's.
//! - [`input_event`]: Linux evdev `struct input_event` records (16 bytes on armv7, 24 on
//!   x86-64) as a streaming decoder, the axis and button code names, the joystick test.
//! - [`gamepad`]: a gamepad's axes and buttons to motion commands: the TOML mapping file with
//!   Xbox-style PhantomX defaults, ranges, inversion, dead bands.
//! - [`gamepad_core`]: the gamepad teleop's event core (`hexapod-remote gamepad`): evdev bytes,
//!   ticks and device loss in, commands out; the stale-input, link-loss, hot-plug, arming and
//!   last-stop rules.
//! - [`sticks`]: the dead band and the diagonal limit every stick source shares.
//! - [`reopen`]: a device opened, lost and opened again (the Commander's serial port, a
//!   gamepad): give up on a wrong name, back off from 250 ms to 2 s, say an error once.
//!
//! No clock, no terminal, no iceoryx2: time comes in as arguments, the shells do the I/O.
//! Error policy: the only errors are the mapping files' ([`mapping::ConfigError`], naming the
//! file or the key); nothing here panics on input.

pub mod commander;
pub mod frame_filter;
pub mod gamepad;
pub mod gamepad_core;
pub mod gate;
pub mod input_event;
pub mod keyboard_core;
pub mod mapping;
pub mod reopen;
pub mod sticks;
pub mod teleop;
