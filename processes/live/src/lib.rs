//! hexapod-live: the stack served live to Foxglove over its WebSocket protocol, so the robot can
//! be watched while it runs (the recording shows it only afterwards).
//!
//! What a client sees: every hexapod service as a channel named as the service (JSON, with the
//! same JSON schema as the recording's channel), the diagnostics of every process
//! (`hexapod/diag/<process>`) as they appear, and the robot in 3D (`foxglove/tf`,
//! `foxglove/scene`: Foxglove's typed messages in protobuf, built by the same
//! `hexapod_viz::Scene` as the recording's).
//!
//! - [`core::LiveCore`] is the process's whole behaviour (which channels, what goes on them,
//!   what is skipped when nobody watches), driven by the binary and by the tests alike.
//! - The binary (`hexapod-live`) only subscribes, drains on an interval, and hands the bytes to
//!   the `foxglove` crate's server, which queues them per client: a slow or dead client loses
//!   its oldest messages and never holds up this process, let alone the control chain (this
//!   process only subscribes).
//!
//! Errors: the library has none to give (bad numbers are drawn at zero by the view); the binary
//! reports a taken port or a bad option with what to do, and exits 1.

pub mod core;

pub use core::{DrainClock, IDLE_DRAIN_NS, LiveConfig, LiveCore, LiveStats, Outlet};
