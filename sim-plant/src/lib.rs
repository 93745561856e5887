//! The simulated PhantomX: 18 AX-12A servos with the thesis's identified model, the legs'
//! kinematics, the body standing and walking on a floor that can tilt, and the MPU-9150 on top.
//!
//! It stands in for the servos (on services or on the wire) and emulates the IMU's sensor, not the
//! process that reads it: raw readings come out, and the real `hexapod-imu sim` fuses them. The
//! library is a plain [`Plant`] with a step API (inputs and elapsed time in, messages out; no
//! clock, no I/O), and the process's rules (real time, what to publish when) are the event core
//! [`events::SimCore`]:
//!
//! ```
//! use hexapod_sim_plant::{Plant, PlantConfig};
//! use hexapod_types::{JointTargets, RobotDescription};
//!
//! let desc = RobotDescription::phantomx();
//! let mut plant = Plant::new(&desc, PlantConfig::default());
//! let mut targets = JointTargets::default();
//! targets.goal_ticks = plant.stance_ticks();
//! plant.apply_joint_targets(&targets);
//! plant.step(1.0);
//! assert_eq!(plant.truth().fallen, 0);
//! let _servos = plant.servo_states();
//! let raw = plant.imu_raw();
//! assert!(raw.accel_m_s2[2] > 9.0, "gravity on the sensor's z");
//! // one reading per model sample, the newest second of them kept for the reader
//! assert_eq!(plant.take_imu_raw().count(), hexapod_sim_plant::IMU_READINGS_KEPT);
//! ```
//!
//! Inputs: [`hexapod_types::JointTargets`] (goal ticks and moving speeds), [`hexapod_types::SimControl`]
//! (floor step, ramp, reset, and a servo made silent, overloaded or overheated and healed:
//! [`fault`]). Outputs: [`hexapod_types::ServoStates`], [`hexapod_types::ImuRaw`]
//! (sensor frame, 100 Hz, with the noise, bias and drift of thesis Table 4.2),
//! [`hexapod_types::BodyTruth`]. Headers carry the origin stamp of the last applied
//! targets; the publisher stamps `seq` and `stamp_ns`. Bad input (non-finite times or angles,
//! out-of-range ticks, unknown commands) is clamped or ignored, never a panic.
//!
//! A plant's whole dynamic state is a [`Snapshot`] ([`Plant::snapshot`], [`Plant::resume`]); the
//! binary keeps one in a file ([`SnapshotFile`], `--snapshot FILE`) so that a restarted process
//! resumes the world it had (see [`snapshot`]).
//!
//! The binary `hexapod-sim-plant` has two faces: `services` (iceoryx2 topics) and `wire` (Dynamixel
//! Protocol 1.0 on a pseudo-terminal, see [`wire`]).

pub mod body;
pub mod events;
pub mod fault;
pub mod floor;
pub mod imu;
pub mod kinematics;
pub mod lockstep;
pub mod plant;
pub mod servo;
pub mod snapshot;
pub mod terrain;
pub mod wire;

pub use plant::{IMU_READINGS_KEPT, ImuRead, MAX_STEP_S, Plant, PlantConfig};
pub use snapshot::{Snapshot, SnapshotError, SnapshotFile};
pub use terrain::{Feature, Terrain};
