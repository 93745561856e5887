//! `hexapod-link`: the stack on two hosts. One link process runs on each host (the robot, the
//! laptop next to it); each joins its host's iceoryx2 domain to a Zenoh session, and the two
//! sessions find each other (on one LAN with no configuration: multicast scouting). What crosses
//! is iceoryx2's own link (`iceoryx2-link`, its tunnel backend and the Zenoh carrier, 0.10): the
//! messages travel as the `#[repr(C)]` bytes they are, headers included, so a command keeps its
//! origin stamp on the way (nothing restamps it).
//!
//! - [`allow`]: which services cross and which way (an allow-list per direction, defaults per
//!   role: the robot sends what watching needs, takes only motion commands).
//! - [`directional`]: the wrapper that makes upstream's two-way bridges one-way.
//! - [`probe`]: the latency over the link, measured as a round trip on one clock.
//! - [`session`]: Zenoh's mode and endpoints; the tunnel node's iceoryx2 settings.
//!
//! Safety across hosts needs nothing here: when the link or the laptop's remote dies, commands
//! stop arriving, and the robot's gait stops on its own stale-command deadline (500 ms after the
//! last arrival, measured on the robot's clock at arrival, never from the laptop's stamp).

pub mod allow;
pub mod directional;
pub mod probe;
pub mod session;
