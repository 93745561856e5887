//! The `sim` source: the simulated MPU-9150's raw readings (`hexapod/sim/imu_raw`, published by
//! the sim-plant) through the very [`Pipeline`] the chip's readings go through (calibration,
//! mounting rotation, start-up gyro bias, fusion), so that in simulation the controller sees the
//! real fusion's behaviour, not a copy of it inside the simulator.
//!
//! [`SimSource`] is the whole behaviour of `hexapod-imu sim` as an event core: raw samples and
//! ticks come in with the time they were seen, samples to publish and notices come out; no clock,
//! no I/O. The binary and the in-process harness (`hexapod-tests`) both drive it.
//!
//! Its rules, mirroring what the chip's [`crate::pipeline::Supervisor`] does on the bus:
//!
//! - every raw sample gives one [`ImuSample`], whose `origin_ns` is the raw sample's (the
//!   simulated read), so latency is measured from the read as on the robot;
//! - a raw sample with a non-finite value counts as a failed read: the last good values are
//!   repeated, not fed to the filter again, marked `RETRIED`;
//! - when raw samples stop for [`SimConfig::stale_periods`] periods (0.1 s at 100 Hz, the chip's
//!   10 failed reads), every tick publishes a `FAULT` sample (the last good values, stale) and the
//!   operator hears it once; the first raw sample after that is marked `REINITIALISED`;
//! - before the first raw sample nothing is published (no sensor has been read yet, and consumers
//!   tolerate a missing IMU); after [`SimConfig::waiting_notice_s`] the operator is told once that
//!   nothing arrives.

use hexapod_types::time::carried_origin;
use hexapod_types::{ImuRaw, ImuSample, RobotDescription, imu_status};

use crate::calibration::Calibration;
use crate::mpu9150::RawSample;
use crate::pipeline::Pipeline;

/// How the sim source runs.
#[derive(Debug, Clone, PartialEq)]
pub struct SimConfig {
    /// The raw samples' rate, Hz (the sim-plant's model rate, 100).
    pub rate_hz: f64,
    /// Calibration applied to the raw values (default: none, as an uncalibrated chip).
    pub calibration: Calibration,
    /// The description's `imu.mount_rpy_deg` (body frame to sensor frame).
    pub mount_rpy_deg: [f64; 3],
    /// Seconds of raw samples at start-up used for the gyro bias (status `CALIBRATING` until then).
    pub bias_seconds: f64,
    /// Feed the magnetometer to the fusion when a raw sample has a fresh one.
    pub use_mag: bool,
    /// Periods without a raw sample after which samples are `FAULT`.
    pub stale_periods: u32,
    /// Seconds without any raw sample since start before the operator is told.
    pub waiting_notice_s: f64,
}

impl SimConfig {
    /// The defaults for the robot `desc`: 100 Hz, its mount, 2 s of bias, magnetometer used,
    /// stale after 10 periods, a notice after 2 s of silence at start.
    pub fn new(desc: &RobotDescription) -> Self {
        Self {
            rate_hz: 100.0,
            calibration: Calibration::default(),
            mount_rpy_deg: desc.imu.mount_rpy_deg,
            bias_seconds: 2.0,
            use_mag: true,
            stale_periods: 10,
            waiting_notice_s: 2.0,
        }
    }

    fn rate(&self) -> f64 {
        if self.rate_hz.is_finite() && self.rate_hz > 0.0 {
            self.rate_hz
        } else {
            100.0
        }
    }
}

/// Something the operator should hear about.
#[derive(Debug, Clone, PartialEq)]
pub enum SimNotice {
    /// The first raw sample arrived.
    FirstSample,
    /// No raw sample has arrived since start for this long, seconds.
    NothingYet {
        /// Seconds since start.
        waited_s: f64,
    },
    /// Raw samples stopped; samples are `FAULT` from now on.
    Stopped {
        /// Seconds since the last raw sample.
        silent_s: f64,
    },
    /// Raw samples came back after a stop.
    Resumed {
        /// Seconds without raw samples.
        silent_s: f64,
    },
    /// The gyro bias is known; the orientation is trustworthy from now on.
    Calibrated {
        /// Roll and pitch at that moment, rad.
        roll_pitch_rad: [f64; 2],
    },
}

/// What one event produced.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SimOutput {
    /// A sample to publish on `hexapod/imu/sample`, with the origin stamp to carry.
    pub sample: Option<(ImuSample, u64)>,
    /// What to tell the operator.
    pub notice: Option<SimNotice>,
}

/// The sim source's state (see the module documentation).
#[derive(Debug, Clone)]
pub struct SimSource {
    config: SimConfig,
    pipeline: Pipeline,
    period_ns: u64,
    started_ns: u64,
    last_raw_ns: Option<u64>,
    last_good: RawSample,
    stale: bool,
    told_waiting: bool,
    told_calibrated: bool,
}

fn finite3(v: &[f64; 3]) -> bool {
    v.iter().all(|x| x.is_finite())
}

impl SimSource {
    /// A source started at `now_ns` (any monotonic clock; the events' times use the same one).
    pub fn new(config: SimConfig, now_ns: u64) -> Self {
        let rate = config.rate();
        let bias_samples = (config.bias_seconds.clamp(0.1, 60.0) * rate).round() as usize;
        Self {
            pipeline: Pipeline::new(rate, config.calibration, config.mount_rpy_deg, bias_samples),
            period_ns: (1e9 / rate).round() as u64,
            started_ns: now_ns,
            last_raw_ns: None,
            last_good: RawSample::default(),
            stale: false,
            told_waiting: false,
            told_calibrated: false,
            config,
        }
    }

    /// The configuration in force.
    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    /// True once the start-up gyro bias is known.
    pub fn calibrated(&self) -> bool {
        self.pipeline.calibrated()
    }

    /// True while raw samples have stopped (samples are `FAULT`).
    pub fn stale(&self) -> bool {
        self.stale
    }

    /// One raw sample, seen at `now_ns`.
    pub fn on_raw(&mut self, raw: &ImuRaw, now_ns: u64) -> SimOutput {
        let mut notice = match (self.last_raw_ns, self.stale) {
            (None, _) => Some(SimNotice::FirstSample),
            (Some(last), true) => Some(SimNotice::Resumed {
                silent_s: now_ns.saturating_sub(last) as f64 * 1e-9,
            }),
            (Some(_), false) => None,
        };
        let status = if self.stale {
            imu_status::REINITIALISED
        } else {
            imu_status::OK
        };
        self.last_raw_ns = Some(now_ns);
        self.stale = false;
        let usable =
            finite3(&raw.accel_m_s2) && finite3(&raw.gyro_rad_s) && raw.temperature_c.is_finite();
        let sample = if usable {
            self.last_good = RawSample {
                accel_m_s2: raw.accel_m_s2,
                gyro_rad_s: raw.gyro_rad_s,
                temperature_c: raw.temperature_c,
                bytes: [0; 14],
            };
            let mag = (self.config.use_mag && raw.mag_fresh != 0 && finite3(&raw.mag_ut))
                .then_some(raw.mag_ut);
            self.pipeline.process(&self.last_good, mag, true, status)
        } else {
            self.pipeline
                .process(&self.last_good, None, false, imu_status::RETRIED)
        };
        if notice.is_none() && !self.told_calibrated && self.pipeline.calibrated() {
            self.told_calibrated = true;
            notice = Some(SimNotice::Calibrated {
                roll_pitch_rad: [sample.rpy_rad[0], sample.rpy_rad[1]],
            });
        }
        SimOutput {
            sample: Some((sample, carried_origin(&raw.header))),
            notice,
        }
    }

    /// A tick at `now_ns` without a raw sample (the binary's deadline on the raw samples, 1.5
    /// sample periods; any rate works): the stale and waiting rules.
    pub fn on_tick(&mut self, now_ns: u64) -> SimOutput {
        match self.last_raw_ns {
            None => {
                let waited_s = now_ns.saturating_sub(self.started_ns) as f64 * 1e-9;
                if !self.told_waiting && waited_s >= self.config.waiting_notice_s {
                    self.told_waiting = true;
                    return SimOutput {
                        sample: None,
                        notice: Some(SimNotice::NothingYet { waited_s }),
                    };
                }
                SimOutput::default()
            }
            Some(last) => {
                let silent_ns = now_ns.saturating_sub(last);
                let limit_ns = self.period_ns * u64::from(self.config.stale_periods.max(1));
                if silent_ns < limit_ns {
                    return SimOutput::default();
                }
                let notice = (!self.stale).then_some(SimNotice::Stopped {
                    silent_s: silent_ns as f64 * 1e-9,
                });
                self.stale = true;
                let sample = self
                    .pipeline
                    .process(&self.last_good, None, false, imu_status::FAULT);
                SimOutput {
                    sample: Some((sample, now_ns)),
                    notice,
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fusion::GRAVITY_M_S2;
    use hexapod_types::Header;

    const MS: u64 = 1_000_000;

    fn config() -> SimConfig {
        SimConfig {
            bias_seconds: 0.2,
            ..SimConfig::new(&RobotDescription::phantomx())
        }
    }

    /// A still sensor tilted by `roll` (rad), read at `origin_ns`.
    fn raw(roll: f64, origin_ns: u64) -> ImuRaw {
        ImuRaw {
            header: Header {
                seq: 1,
                stamp_ns: origin_ns + 5,
                origin_ns,
            },
            accel_m_s2: [0.0, GRAVITY_M_S2 * roll.sin(), GRAVITY_M_S2 * roll.cos()],
            gyro_rad_s: [0.001, -0.002, 0.0005],
            mag_ut: [16.0, 0.0, -48.0],
            temperature_c: 31.0,
            mag_fresh: 1,
            ..ImuRaw::default()
        }
    }

    /// Feeds `n` raw samples 10 ms apart from `t0`; returns the last output and the next time.
    fn feed(s: &mut SimSource, roll: f64, t0: u64, n: u64) -> (SimOutput, u64) {
        let mut out = SimOutput::default();
        let mut t = t0;
        for _ in 0..n {
            out = s.on_raw(&raw(roll, t), t);
            t += 10 * MS;
        }
        (out, t)
    }

    #[test]
    fn each_raw_sample_is_fused_and_carries_its_origin() {
        let mut s = SimSource::new(config(), 0);
        let first = s.on_raw(&raw(0.1, 7 * MS), 7 * MS);
        assert_eq!(first.notice, Some(SimNotice::FirstSample));
        let (sample, origin) = first.sample.expect("a sample per raw sample");
        assert_eq!(origin, 7 * MS, "origin is the raw sample's read");
        assert_eq!(sample.status, imu_status::CALIBRATING);
        let (out, _) = feed(&mut s, 0.1, 17 * MS, 30);
        let (sample, _) = out.sample.expect("sample");
        assert_eq!(sample.status, imu_status::OK, "bias known after 0.2 s");
        assert!(s.calibrated());
        assert!((sample.rpy_rad[0] - 0.1).abs() < 1e-3, "{sample:?}");
        assert_eq!(sample.mag_ut, [16.0, 0.0, -48.0]);
    }

    #[test]
    fn the_mount_of_the_description_turns_the_raw_axes_into_the_body_frame() {
        let mut c = config();
        c.mount_rpy_deg = [180.0, 0.0, 0.0];
        let mut s = SimSource::new(c, 0);
        // upside down: the level body's gravity shows on the sensor's -z
        let mut r = raw(0.0, 1);
        r.accel_m_s2[2] = -GRAVITY_M_S2;
        let (sample, _) = s.on_raw(&r, 1).sample.expect("sample");
        assert!((sample.accel_m_s2[2] - GRAVITY_M_S2).abs() < 1e-9);
        assert!(sample.rpy_rad[0].abs() < 1e-6, "{sample:?}");
    }

    #[test]
    fn the_bias_is_told_once_when_known() {
        let mut s = SimSource::new(config(), 0);
        let mut told = 0;
        let mut t = 0;
        for _ in 0..100 {
            if let Some(SimNotice::Calibrated { roll_pitch_rad }) = s.on_raw(&raw(0.0, t), t).notice
            {
                told += 1;
                assert!(roll_pitch_rad[0].abs() < 1e-3);
            }
            t += 10 * MS;
        }
        assert_eq!(told, 1);
    }

    #[test]
    fn stopped_raw_samples_turn_into_fault_after_ten_periods_and_back() {
        let mut s = SimSource::new(config(), 0);
        let (_, t) = feed(&mut s, 0.0, 0, 40);
        let last = t - 10 * MS;
        // nine periods of silence: nothing yet
        assert_eq!(s.on_tick(last + 95 * MS), SimOutput::default());
        assert!(!s.stale());
        let out = s.on_tick(last + 100 * MS);
        let (sample, origin) = out.sample.expect("a FAULT sample on the tick");
        assert_eq!(sample.status, imu_status::FAULT);
        assert_eq!(origin, last + 100 * MS);
        assert!(
            matches!(out.notice, Some(SimNotice::Stopped { silent_s }) if (silent_s - 0.1).abs() < 1e-9)
        );
        // told once, FAULT every tick while it lasts
        let out = s.on_tick(last + 110 * MS);
        assert_eq!(out.notice, None);
        assert_eq!(out.sample.expect("sample").0.status, imu_status::FAULT);
        // back: the first sample says the sensor came back, then OK
        let back = last + 500 * MS;
        let out = s.on_raw(&raw(0.0, back), back);
        assert!(
            matches!(out.notice, Some(SimNotice::Resumed { silent_s }) if (silent_s - 0.5).abs() < 1e-9)
        );
        assert_eq!(
            out.sample.expect("sample").0.status,
            imu_status::REINITIALISED
        );
        let out = s.on_raw(&raw(0.0, back + 10 * MS), back + 10 * MS);
        assert_eq!(out.sample.expect("sample").0.status, imu_status::OK);
        assert!(!s.stale());
        assert_eq!(s.on_tick(back + 20 * MS), SimOutput::default());
    }

    #[test]
    fn nothing_is_published_before_the_first_raw_sample_and_the_wait_is_told_once() {
        let mut s = SimSource::new(config(), 1_000 * MS);
        assert_eq!(s.on_tick(1_500 * MS), SimOutput::default());
        let out = s.on_tick(3_000 * MS);
        assert_eq!(out.sample, None);
        assert!(
            matches!(out.notice, Some(SimNotice::NothingYet { waited_s }) if (waited_s - 2.0).abs() < 1e-9)
        );
        assert_eq!(s.on_tick(60_000 * MS), SimOutput::default());
    }

    #[test]
    fn a_raw_sample_with_a_non_finite_value_repeats_the_last_good_one() {
        let mut s = SimSource::new(config(), 0);
        let (out, t) = feed(&mut s, 0.05, 0, 40);
        let good = out.sample.expect("sample").0;
        let mut bad = raw(0.05, t);
        bad.gyro_rad_s[1] = f64::NAN;
        let (sample, _) = s.on_raw(&bad, t).sample.expect("sample");
        assert_eq!(sample.status, imu_status::RETRIED);
        assert_eq!(sample.gyro_rad_s, good.gyro_rad_s);
        assert!(sample.orientation_xyzw.iter().all(|v| v.is_finite()));
        assert_eq!(sample.orientation_xyzw, good.orientation_xyzw, "not fused");
    }

    #[test]
    fn the_magnetometer_is_fused_only_when_fresh_and_wanted() {
        // a field 90 degrees to the left of x: the heading follows it only with the magnetometer
        let turned = |use_mag: bool, mag_fresh: u8| {
            let mut c = config();
            c.use_mag = use_mag;
            let mut s = SimSource::new(c, 0);
            let mut yaw = 0.0;
            for k in 0..10u64 {
                let mut r = raw(0.0, k * 10 * MS);
                r.mag_ut = [0.0, 16.0, -48.0];
                r.mag_fresh = mag_fresh;
                yaw = s.on_raw(&r, k * 10 * MS).sample.expect("sample").0.rpy_rad[2];
            }
            yaw
        };
        assert!((turned(true, 1).abs() - 90f64.to_radians()).abs() < 0.05);
        assert!(turned(false, 1).abs() < 1e-3);
        assert!(turned(true, 0).abs() < 1e-3);
    }
}
