//! hexapod-servo-bus: servo ticks to Dynamixel Protocol 1.0 on the wire, servo states back.
//!
//! - [`protocol`]: the Protocol 1.0 codec for both ends of the wire (instruction and status
//!   packets, checksum, SYNC_WRITE, the ArbotiX SYNC_READ, a streaming decoder that resyncs on
//!   `FF FF`). The sim-plant's wire face uses it for the servo side.

pub mod protocol;
