//! hexapod-viz: how the hexapod looks in Foxglove, written once for the recording
//! (`hexapod-record`) and the live view (`hexapod-live`), so the two always agree.
//!
//! - [`kinds`]: the closed set of message types ([`Kind`], [`AnyMessage`]) with each one's JSON
//!   form and JSON schema, the encoding of every hexapod service's channel.
//! - [`scene`]: the robot in 3D ([`Scene`]): Foxglove's `foxglove.FrameTransforms` and
//!   `foxglove.SceneUpdate` as the `foxglove` crate's typed structs, rate-limited by message
//!   stamps, encoded as protobuf.
//! - [`channels`]: each channel's topic, encodings and schema ([`ChannelSpec`]).
//! - [`fk`]: joint angles and servo ticks to the legs' points, through the shared kinematic chain.
//!
//! No I/O and no clock here: messages in, Foxglove messages out. Bad numbers (NaN, infinities)
//! are drawn at zero rather than sent to Foxglove.

pub mod channels;
pub mod fk;
pub mod kinds;
pub mod scene;

pub use channels::ChannelSpec;
/// The Foxglove SDK the view is built on (its message types, for readers and tests).
pub use foxglove;
pub use kinds::{AnyMessage, Kind};
pub use scene::{Scene, View, ViewChannel};
