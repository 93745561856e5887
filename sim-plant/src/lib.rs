//! The simulated PhantomX: 18 AX-12A servos with the thesis's identified model, the legs'
//! kinematics, the body standing and walking on a floor that can tilt, and the MPU-9150 on top.
//!
//! It stands in for the servo bus and the IMU. The library is a plain [`Plant`] with a step API
//! (inputs and elapsed time in, messages out; no clock, no I/O):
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
//! let _imu = plant.imu_sample();
//! ```
//!
//! Inputs: [`hexapod_types::JointTargets`] (goal ticks and moving speeds), [`hexapod_types::SimControl`]
//! (floor step, ramp, reset). Outputs: [`hexapod_types::ServoStates`], [`hexapod_types::ImuSample`]
//! at 100 Hz, [`hexapod_types::BodyTruth`]. Headers carry the origin stamp of the last applied
//! targets; the publisher stamps `seq` and `stamp_ns`. Bad input (non-finite times or angles,
//! out-of-range ticks, unknown commands) is clamped or ignored, never a panic.
//!
//! The binary `hexapod-sim-plant` has two faces: `services` (iceoryx2 topics) and `wire` (Dynamixel
//! Protocol 1.0 on a pseudo-terminal, see [`wire`]).

pub mod body;
pub mod floor;
pub mod imu;
pub mod kinematics;
pub mod plant;
pub mod servo;
pub mod wire;

pub use plant::{MAX_STEP_S, Plant, PlantConfig};
