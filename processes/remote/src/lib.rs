//! hexapod-remote: every source of motion commands.
//!
//! - [`commander`]: the ArbotiX Commander frame parser (a streaming decoder, never blocks).
//! - [`scenario`]: timed motion commands and simulator events from `launch/scenarios/*.toml`.
//!
//! The library holds no clock and does no I/O beyond reading files; the binary `hexapod-remote`
//! wires the serial port, the terminal and the iceoryx2 services to it.

pub mod scenario;
