//! hexapod-recorder: every service of a process set to MCAP, and back.
//!
//! - [`writer::Recorder`] writes MCAP: one channel per service (the topic is the service name),
//!   messages as JSON with a `jsonschema` schema per type ([`kinds::Kind::json_schema`]), zstd
//!   chunks, indexes and summary; log and publish time are the message's `stamp_ns`
//!   (CLOCK_MONOTONIC, the `hexapod` metadata record gives the wall-clock offset). It also writes
//!   Foxglove's `foxglove.FrameTransforms` and `foxglove.SceneUpdate` (protobuf, built by
//!   `hexapod_viz::Scene`, the same code as the live view's), so the 3D panel shows the robot
//!   walking. Flushes bound the loss on a kill; a write error leaves the
//!   file valid up to the last flush.
//! - [`read::RecordingStream`] decodes a file (complete or cut short) message by message, in
//!   memory that does not grow with the file; [`read::read_recording`] collects it for tests.
//! - [`replay::Schedule`] times a replay and [`replay::Reorder`] orders a streamed one;
//!   [`report::Analyser`] turns a recording into the run summary and [`plots::PlotData`] into
//!   PNG figures, both in one pass with the bounded accumulators of [`stats`]; [`story`] is
//!   its "restarts" part (the launcher's events, the simulated world's resets).
//! - [`live`] is the iceoryx2 face the binaries share: type-erased subscribers and publishers
//!   over the closed set of message kinds, and service discovery.
//!
//! Binaries: `hexapod-record`, `hexapod-replay`, `hexapod-report` (each `--help`).
//! Errors: thiserror enums here, anyhow with context in the binaries; bad input never panics.

pub mod live;
pub mod plots;
pub mod read;
pub mod replay;
pub mod report;
pub mod stats;
pub mod story;
mod sync;
pub mod topics;
pub mod writer;

// The messages' kinds and the legs' kinematics live below the processes (the live view needs
// them too); their old paths stay.
pub use hexapod_viz::{fk, kinds};

pub use kinds::{AnyMessage, Kind};
pub use read::{Recorded, Recording, read_recording};
pub use topics::TopicFilter;
pub use writer::{RecordError, Recorder, RecorderOptions};
