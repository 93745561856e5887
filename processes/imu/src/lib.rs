//! hexapod-imu: the MPU-9150 on the robot's I2C bus, calibration and orientation fusion.
//!
//! - [`mpu9150`]: the chip's driver, generic over embedded-hal 1.0 `I2c` (no maintained crate
//!   covers the MPU-9150 with its AK8975 magnetometer, so this one is ours).
//! - [`fusion`]: gyro + accelerometer (+ magnetometer) to a quaternion, and the start-up gyro bias;
//!   one filter for the chip and the simulation.
//! - [`calibration`]: six-orientation min/max calibration and its TOML file.
//! - [`pipeline`]: calibration, mounting rotation, bias and fusion per sample, and the
//!   [`pipeline::Supervisor`] that retries reads and re-initialises a silent sensor.
//! - [`sim`]: the `sim` source, the sim-plant's raw readings (`hexapod/sim/imu_raw`) through the
//!   same pipeline, as an event core with its stale rule.
//!
//! The library has no clock and does no I/O of its own beyond the bus it is given and the
//! calibration file; the binary `hexapod-imu` opens the bus and the iceoryx2 services.
//! Errors: `mpu9150::Error<E>` carries the bus's own error; file errors name the key or path.

pub mod calibration;
pub mod fusion;
pub mod mpu9150;
pub mod pipeline;
pub mod sim;
