//! hexapod-imu: the MPU-9150 on the robot's I2C bus and the orientation fusion.
//!
//! - [`fusion`]: gyro + accelerometer (+ magnetometer) to a quaternion; shared with the sim-plant.
//!
//! The library has no clock and does no I/O of its own; the binary `hexapod-imu` opens the bus and
//! the iceoryx2 services.

pub mod fusion;
pub mod mpu9150;
