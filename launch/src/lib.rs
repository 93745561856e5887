//! hexapod-launch: runs a process set described in a TOML launch file (`launch/*.toml`).
//!
//! - [`config`]: the file format, includes, `${var}` expansion, command-line overrides, checks
//!   that name the offending key, and command lookup (next to the launcher, then PATH).
//! - [`supervisor`]: the decisions (start order and readiness, restart policy with backoff,
//!   when the set ends, reverse-order stop with SIGKILL after a timeout), pure and tested
//!   without processes.
//! - [`run`]: the shell that carries them out: spawns children in their own process groups,
//!   prefixes and logs their output, reaps them, turns SIGINT/SIGTERM into a stop.
//! - [`console`]: who writes on the terminal: nothing but the owner while a `terminal = true`
//!   process has its screen there, then a short report of what happened meanwhile.
//! - [`events`]: the launcher's own events on `hexapod/launch/events` (a history for late
//!   subscribers) and the publisher count that service readiness waits for.
//! - [`cleanup`]: removes iceoryx2 resources that dead processes of a domain left behind.
//! - [`orphans`]: children never outlive the launcher (parent-death signal, a guard process,
//!   the next start's sweep).
//!
//! Error policy: library functions return [`config::ConfigError`] / `std::io::Error` /
//! [`cleanup::CleanupError`]; the binary adds context with anyhow. Nothing here panics on bad
//! input.

pub mod cleanup;
pub mod config;
pub mod console;
pub mod events;
pub mod orphans;
pub mod run;
pub mod supervisor;
pub mod vars;
