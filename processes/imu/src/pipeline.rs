//! From driver readings to [`ImuSample`]s: calibration, the mounting rotation, the start-up gyro
//! bias, fusion; and the supervisor that keeps a flaky bus producing samples.
//!
//! [`Pipeline`] is pure arithmetic (sensor frame in, body frame and orientation out).
//! [`Supervisor`] owns the driver and applies the fault policy, one call per sample period:
//!
//! - a failed read is retried once at once; if the retry works the sample is fresh but marked
//!   `RETRIED`; if it fails too, the sample repeats the last good values, marked `RETRIED`;
//! - after [`Supervisor::MAX_FAILURES`] failed periods in a row (0.1 s at 100 Hz), or when the
//!   sensor returns the same 14 bytes for [`Supervisor::MAX_IDENTICAL`] periods (a chip that reset
//!   and went back to sleep reads constant values, and real noise never repeats that long), the
//!   sensor is initialised again; the first sample after that is marked `REINITIALISED`;
//! - while initialisation fails, samples are marked `FAULT` (values stale) and it is tried again
//!   every [`Supervisor::REINIT_PERIOD`] periods (1 s at 100 Hz). Nothing here ever gives up.

use embedded_hal::i2c::I2c;
use hexapod_types::{ImuSample, imu_status};
use nalgebra::{Rotation3, Vector3};

use crate::calibration::Calibration;
use crate::fusion::{Fusion, GyroBiasEstimator};
use crate::mpu9150::{Error, Mpu9150, RawSample};

/// Sensor frame to body frame, calibration, bias and fusion.
///
/// While the gyro bias is being estimated the filter runs on the uncorrected gyro (samples are
/// `CALIBRATING`), so its orientation carries the bias's error and its integral term has started
/// to learn it. When the bias is known the filter therefore starts afresh, the bias subtracted,
/// its orientation set from the accelerometer averaged over the still start-up (time constant
/// [`Pipeline::ACCEL_AVERAGE_S`]) and the last magnetometer reading: the first trustworthy sample
/// is as good as the still start-up allows instead of seconds of the bias's transient. (Measured
/// in the closed loop: with a 0.5 deg/s turn-on bias, a 10 degree floor step one second after
/// calibration levelled with 0.31 degrees of overshoot without the restart, 0.2 with it.)
#[derive(Debug, Clone)]
pub struct Pipeline {
    calibration: Calibration,
    sensor_to_body: Rotation3<f64>,
    bias: GyroBiasEstimator,
    fusion: Fusion,
    rate_hz: f64,
    accel_average: Option<[f64; 3]>,
    last_mag_ut: Option<[f64; 3]>,
}

impl Pipeline {
    /// A pipeline for `rate_hz` samples. `mount_rpy_deg` is the robot description's
    /// `imu.mount_rpy_deg` (the rotation from the body frame to the sensor frame), and the gyro bias
    /// is averaged over `bias_samples` still samples at start-up.
    pub fn new(
        rate_hz: f64,
        calibration: Calibration,
        mount_rpy_deg: [f64; 3],
        bias_samples: usize,
    ) -> Self {
        let [r, p, y] = mount_rpy_deg.map(f64::to_radians);
        Self {
            calibration,
            // A vector's sensor coordinates map to body coordinates through the same rotation
            // that turns the body's axes into the sensor's.
            sensor_to_body: Rotation3::from_euler_angles(r, p, y),
            bias: GyroBiasEstimator::new(bias_samples),
            fusion: Fusion::new(rate_hz),
            rate_hz,
            accel_average: None,
            last_mag_ut: None,
        }
    }

    /// Time constant of the accelerometer average that seeds the orientation once the gyro bias
    /// is known, seconds.
    pub const ACCEL_AVERAGE_S: f64 = 0.5;

    fn to_body(&self, v: [f64; 3]) -> [f64; 3] {
        (self.sensor_to_body * Vector3::from(v)).into()
    }

    fn average_accel(&mut self, accel: [f64; 3]) {
        if !accel.iter().all(|v| v.is_finite()) {
            return;
        }
        let k = (1.0 / (self.rate_hz * Self::ACCEL_AVERAGE_S)).min(1.0);
        self.accel_average = Some(match self.accel_average {
            None => accel,
            Some(avg) => core::array::from_fn(|i| avg[i] + (accel[i] - avg[i]) * k),
        });
    }

    /// True once the start-up gyro bias is known.
    pub fn calibrated(&self) -> bool {
        self.bias.bias().is_some()
    }

    /// One sample (header default). `fresh` is false when `raw` repeats old values (they are then
    /// not fed to the filter again). `status` is the supervisor's; `CALIBRATING` replaces `OK` until
    /// the gyro bias is known.
    pub fn process(
        &mut self,
        raw: &RawSample,
        mag_ut: Option<[f64; 3]>,
        fresh: bool,
        status: u8,
    ) -> ImuSample {
        let accel = self.to_body(self.calibration.accel(raw.accel_m_s2));
        let gyro = self.to_body(raw.gyro_rad_s);
        let mag = mag_ut.map(|m| self.to_body(self.calibration.mag(m)));
        if let Some(m) = mag {
            self.last_mag_ut = Some(m);
        }
        if fresh {
            if !self.calibrated() {
                self.average_accel(accel);
                if let Some(b) = self.bias.push(gyro, accel) {
                    // start afresh (see the type's documentation); the first update of a new
                    // filter sets its orientation from the vectors it is given
                    let mut fusion = Fusion::new(self.rate_hz);
                    fusion.set_gyro_bias(b);
                    fusion.update(gyro, self.accel_average.unwrap_or(accel), self.last_mag_ut);
                    self.fusion = fusion;
                }
            }
            self.fusion.update(gyro, accel, mag);
        }
        let status = if status == imu_status::OK && !self.calibrated() {
            imu_status::CALIBRATING
        } else {
            status
        };
        ImuSample {
            accel_m_s2: accel,
            gyro_rad_s: gyro,
            mag_ut: self.last_mag_ut.unwrap_or([0.0; 3]),
            orientation_xyzw: self.fusion.quaternion_xyzw(),
            rpy_rad: self.fusion.rpy_rad(),
            temperature_c: raw.temperature_c,
            status,
            ..ImuSample::default()
        }
    }
}

/// Something the operator should hear about (the binary prints it and records a fault).
#[derive(Debug, Clone, PartialEq)]
pub enum Notice {
    /// The sensor was initialised (after start-up or a re-initialisation).
    Initialised,
    /// Initialisation failed; tried again later.
    InitFailed {
        /// The driver's error.
        text: String,
        /// True when nothing answered at the address (wrong address or wiring).
        nack: bool,
    },
    /// A read failed and its retry failed too.
    ReadFailed(String),
    /// The sensor is being initialised again.
    Reinitialising(String),
}

/// One period's result.
#[derive(Debug, Clone, PartialEq)]
pub struct Reading {
    /// The values (the last good ones when not fresh).
    pub raw: RawSample,
    /// A new magnetometer measurement, if one was ready.
    pub mag_ut: Option<[f64; 3]>,
    /// True when `raw` was read in this period.
    pub fresh: bool,
    /// See `hexapod_types::imu_status`.
    pub status: u8,
    /// What to tell the operator, if anything.
    pub notice: Option<Notice>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum State {
    /// Not initialised; try when the countdown reaches 0.
    Down {
        countdown: u32,
        ever_up: bool,
    },
    Up,
}

/// The driver with its fault policy (see the module documentation).
#[derive(Debug)]
pub struct Supervisor<I2C> {
    driver: Mpu9150<I2C>,
    state: State,
    last_good: RawSample,
    failures: u32,
    identical: u32,
    just_reinitialised: bool,
}

impl<I2C: I2c> Supervisor<I2C> {
    /// Failed periods in a row before the sensor is initialised again.
    pub const MAX_FAILURES: u32 = 10;
    /// Periods of identical data before the sensor is initialised again.
    pub const MAX_IDENTICAL: u32 = 50;
    /// Periods between initialisation attempts while the sensor does not answer.
    pub const REINIT_PERIOD: u32 = 100;

    /// Takes the driver; the first [`Supervisor::tick`] initialises it.
    pub fn new(driver: Mpu9150<I2C>) -> Self {
        Self {
            driver,
            state: State::Down {
                countdown: 0,
                ever_up: false,
            },
            last_good: RawSample::default(),
            failures: 0,
            identical: 0,
            just_reinitialised: false,
        }
    }

    /// The driver, for tools (calibration).
    pub fn driver(&mut self) -> &mut Mpu9150<I2C> {
        &mut self.driver
    }

    fn stale(&self, status: u8, notice: Option<Notice>) -> Reading {
        Reading {
            raw: self.last_good,
            mag_ut: None,
            fresh: false,
            status,
            notice,
        }
    }

    fn go_down(&mut self, reason: String) -> Reading {
        self.state = State::Down {
            countdown: 0,
            ever_up: true,
        };
        self.failures = 0;
        self.identical = 0;
        self.stale(imu_status::FAULT, Some(Notice::Reinitialising(reason)))
    }

    /// One sample period.
    pub fn tick(&mut self) -> Reading
    where
        I2C::Error: core::fmt::Debug,
    {
        if let State::Down { countdown, ever_up } = self.state {
            if countdown > 0 {
                self.state = State::Down {
                    countdown: countdown - 1,
                    ever_up,
                };
                return self.stale(imu_status::FAULT, None);
            }
            return match self.driver.init() {
                Ok(()) => {
                    self.state = State::Up;
                    self.just_reinitialised = ever_up;
                    self.failures = 0;
                    self.identical = 0;
                    let mut r = self.read_up();
                    r.notice = Some(Notice::Initialised);
                    r
                }
                Err(e) => {
                    self.state = State::Down {
                        countdown: Self::REINIT_PERIOD - 1,
                        ever_up,
                    };
                    let notice = Notice::InitFailed {
                        text: e.to_string(),
                        nack: is_nack(&e),
                    };
                    self.stale(imu_status::FAULT, Some(notice))
                }
            };
        }
        self.read_up()
    }

    fn read_up(&mut self) -> Reading
    where
        I2C::Error: core::fmt::Debug,
    {
        let (raw, retried) = match self.driver.read() {
            Ok(r) => (r, false),
            Err(_) => match self.driver.read() {
                Ok(r) => (r, true),
                Err(e) => {
                    self.failures += 1;
                    if self.failures >= Self::MAX_FAILURES {
                        return self.go_down(format!(
                            "{} reads in a row failed (last: {e})",
                            self.failures
                        ));
                    }
                    return self
                        .stale(imu_status::RETRIED, Some(Notice::ReadFailed(e.to_string())));
                }
            },
        };
        self.failures = 0;
        if raw.bytes == self.last_good.bytes {
            self.identical += 1;
            if self.identical >= Self::MAX_IDENTICAL {
                return self.go_down(format!(
                    "the sensor returned the same data {} times: it stopped measuring",
                    self.identical
                ));
            }
        } else {
            self.identical = 0;
        }
        self.last_good = raw;
        // A magnetometer hiccup costs only the magnetometer for one period.
        let (mag_ut, mag_failed) = match self.driver.read_mag() {
            Ok(m) => (m, false),
            Err(_) => (None, true),
        };
        let status = if self.just_reinitialised {
            self.just_reinitialised = false;
            imu_status::REINITIALISED
        } else if retried || mag_failed {
            imu_status::RETRIED
        } else {
            imu_status::OK
        };
        Reading {
            raw,
            mag_ut,
            fresh: true,
            status,
            notice: None,
        }
    }
}

/// True when a driver error means nothing answers at the address (a NACK).
pub fn is_nack<E: embedded_hal::i2c::Error>(e: &Error<E>) -> bool {
    matches!(e, Error::I2c(inner) if matches!(inner.kind(), embedded_hal::i2c::ErrorKind::NoAcknowledge(_)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fusion::GRAVITY_M_S2;
    use crate::mpu9150::{ADDRESS_AD0_LOW as A, Config, reg};
    use embedded_hal::i2c::ErrorKind;
    use embedded_hal_mock::eh1::i2c::{Mock, Transaction as T};

    fn no_mag() -> Config {
        Config {
            magnetometer: false,
            ..Config::default()
        }
    }

    fn init() -> Vec<T> {
        vec![
            T::write_read(A, vec![reg::WHO_AM_I], vec![0x68]),
            T::write(A, vec![reg::PWR_MGMT_1, 0x01]),
            T::write(A, vec![reg::SMPLRT_DIV, 9]),
            T::write(A, vec![reg::CONFIG, 3]),
            T::write(A, vec![reg::GYRO_CONFIG, 1 << 3]),
            T::write(A, vec![reg::ACCEL_CONFIG, 1 << 3]),
        ]
    }

    /// A burst with accel z = 1 g and a varying gyro x (so consecutive reads differ).
    fn burst(k: i16) -> Vec<u8> {
        let mut d = Vec::new();
        for v in [0i16, 0, 8192, 0, k, 0, 0] {
            d.extend_from_slice(&v.to_be_bytes());
        }
        d
    }

    fn read(k: i16) -> T {
        T::write_read(A, vec![reg::ACCEL_XOUT_H], burst(k))
    }

    fn read_err() -> T {
        T::write_read(A, vec![reg::ACCEL_XOUT_H], vec![0; 14]).with_error(ErrorKind::Bus)
    }

    #[test]
    fn a_failed_read_is_retried_and_marked() {
        let mut t = init();
        t.push(read(1));
        t.extend([read_err(), read(2)]);
        t.extend([read_err(), read_err()]);
        t.push(read(3));
        let mut bus = Mock::new(&t);
        let mut s = Supervisor::new(Mpu9150::new(bus.clone(), A, no_mag()));
        let r = s.tick();
        assert_eq!(
            (r.status, r.fresh, r.notice),
            (imu_status::OK, true, Some(Notice::Initialised))
        );
        let r = s.tick();
        assert_eq!(
            (r.status, r.fresh),
            (imu_status::RETRIED, true),
            "retry worked"
        );
        let r = s.tick();
        assert_eq!(
            (r.status, r.fresh),
            (imu_status::RETRIED, false),
            "retry failed"
        );
        assert_eq!(
            r.raw.bytes.to_vec(),
            burst(2),
            "repeats the last good values"
        );
        assert!(matches!(r.notice, Some(Notice::ReadFailed(_))));
        let r = s.tick();
        assert_eq!((r.status, r.fresh), (imu_status::OK, true));
        bus.done();
    }

    #[test]
    fn a_silent_sensor_is_initialised_again() {
        let mut t = init();
        t.push(read(1));
        for _ in 0..Supervisor::<Mock>::MAX_FAILURES {
            t.extend([read_err(), read_err()]);
        }
        // The first re-initialisation fails (still silent), the next one, a second later, works.
        t.push(T::write_read(A, vec![reg::WHO_AM_I], vec![0]).with_error(ErrorKind::Bus));
        t.extend(init());
        t.push(read(5));
        let mut bus = Mock::new(&t);
        let mut s = Supervisor::new(Mpu9150::new(bus.clone(), A, no_mag()));
        s.tick();
        let mut last = None;
        for _ in 0..Supervisor::<Mock>::MAX_FAILURES {
            last = Some(s.tick());
        }
        let r = last.expect("ticked");
        assert_eq!(r.status, imu_status::FAULT);
        assert!(matches!(r.notice, Some(Notice::Reinitialising(_))));
        let r = s.tick();
        assert_eq!(r.status, imu_status::FAULT);
        assert!(matches!(
            r.notice,
            Some(Notice::InitFailed { nack: false, .. })
        ));
        // Nothing touches the bus until the retry period has passed.
        for _ in 0..Supervisor::<Mock>::REINIT_PERIOD - 1 {
            let r = s.tick();
            assert_eq!((r.status, r.notice), (imu_status::FAULT, None));
        }
        let r = s.tick();
        assert_eq!(r.status, imu_status::REINITIALISED);
        assert!(r.fresh);
        bus.done();
    }

    #[test]
    fn a_sensor_that_stops_measuring_is_initialised_again() {
        let mut t = init();
        for _ in 0..=Supervisor::<Mock>::MAX_IDENTICAL {
            t.push(read(7));
        }
        t.extend(init());
        t.push(read(8));
        let mut bus = Mock::new(&t);
        let mut s = Supervisor::new(Mpu9150::new(bus.clone(), A, no_mag()));
        let mut last = None;
        for _ in 0..=Supervisor::<Mock>::MAX_IDENTICAL {
            last = Some(s.tick());
        }
        let r = last.expect("ticked");
        assert!(matches!(r.notice, Some(Notice::Reinitialising(ref m)) if m.contains("same data")));
        assert_eq!(s.tick().status, imu_status::REINITIALISED);
        bus.done();
    }

    #[test]
    fn nack_is_told_apart() {
        let e: Error<ErrorKind> = Error::I2c(ErrorKind::NoAcknowledge(
            embedded_hal::i2c::NoAcknowledgeSource::Address,
        ));
        assert!(is_nack(&e));
        assert!(!is_nack(&Error::I2c(ErrorKind::Bus)));
        assert!(!is_nack(&Error::<ErrorKind>::WrongDevice { found: 0 }));
    }

    fn still(accel: [f64; 3]) -> RawSample {
        RawSample {
            accel_m_s2: accel,
            gyro_rad_s: [0.01, -0.02, 0.005],
            temperature_c: 30.0,
            bytes: [0; 14],
        }
    }

    #[test]
    fn the_pipeline_calibrates_the_bias_then_reports_ok() {
        let mut p = Pipeline::new(100.0, Calibration::default(), [0.0; 3], 20);
        let raw = still([0.0, 0.0, GRAVITY_M_S2]);
        for _ in 0..19 {
            assert_eq!(
                p.process(&raw, None, true, imu_status::OK).status,
                imu_status::CALIBRATING
            );
        }
        let s = p.process(&raw, Some([20.0, 0.0, -40.0]), true, imu_status::OK);
        assert_eq!(s.status, imu_status::OK);
        assert_eq!(s.mag_ut, [20.0, 0.0, -40.0]);
        assert_eq!(s.temperature_c, 30.0);
        // With the bias removed, standing still for 10 s leaves yaw where it was (uncorrected, the
        // 0.005 rad/s bias would turn it by 0.05 rad).
        let yaw0 = s.rpy_rad[2];
        let mut s = s;
        for _ in 0..1000 {
            s = p.process(&raw, None, true, imu_status::OK);
        }
        assert!(
            (s.rpy_rad[2] - yaw0).abs() < 1e-4,
            "{}",
            s.rpy_rad[2] - yaw0
        );
        assert_eq!(s.mag_ut, [20.0, 0.0, -40.0], "the last field is kept");
        assert_eq!(
            p.process(&raw, None, false, imu_status::FAULT).status,
            imu_status::FAULT
        );
    }

    #[test]
    fn the_orientation_starts_afresh_when_the_bias_is_known() {
        // a 0.5 deg/s roll-rate bias, level and still: during calibration the filter tilts with
        // the uncorrected bias; from the first OK sample on it is level
        let bias = 0.5f64.to_radians();
        let mut p = Pipeline::new(100.0, Calibration::default(), [0.0; 3], 200);
        let mut raw = still([0.0, 0.0, GRAVITY_M_S2]);
        raw.gyro_rad_s = [bias, 0.0, 0.0];
        let mut during = 0.0f64;
        let mut s = p.process(&raw, None, true, imu_status::OK);
        while s.status == imu_status::CALIBRATING {
            during = during.max(s.rpy_rad[0].abs());
            s = p.process(&raw, None, true, imu_status::OK);
        }
        assert!(during > 0.3f64.to_radians(), "the bias showed: {during}");
        assert!(s.rpy_rad[0].abs() < 1e-3f64.to_radians(), "{:?}", s.rpy_rad);
        for _ in 0..300 {
            s = p.process(&raw, None, true, imu_status::OK);
            assert!(s.rpy_rad[0].abs() < 0.01f64.to_radians(), "{:?}", s.rpy_rad);
        }
    }

    #[test]
    fn the_mount_rotation_turns_sensor_axes_into_body_axes() {
        // A sensor mounted upside down (rolled 180 degrees) reads -g on its z when the body is level.
        let mut p = Pipeline::new(100.0, Calibration::default(), [180.0, 0.0, 0.0], 1);
        let s = p.process(
            &still([0.0, 0.0, -GRAVITY_M_S2]),
            None,
            true,
            imu_status::OK,
        );
        assert!(
            (s.accel_m_s2[2] - GRAVITY_M_S2).abs() < 1e-9,
            "{:?}",
            s.accel_m_s2
        );
        assert!(
            s.rpy_rad[0].abs() < 1e-6 && s.rpy_rad[1].abs() < 1e-6,
            "{:?}",
            s.rpy_rad
        );
        // Yawed 90 degrees: the sensor's x is the body's y.
        let mut p = Pipeline::new(100.0, Calibration::default(), [0.0, 0.0, 90.0], 1);
        let mut raw = still([0.0, 0.0, GRAVITY_M_S2]);
        raw.gyro_rad_s = [1.0, 0.0, 0.0];
        let s = p.process(&raw, None, true, imu_status::OK);
        assert!((s.gyro_rad_s[1] - 1.0).abs() < 1e-9 && s.gyro_rad_s[0].abs() < 1e-9);
    }
}
