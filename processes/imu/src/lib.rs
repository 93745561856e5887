//! hexapod-imu (work in progress).
