//! The MPU-9150 as it would sit on the simulated body.
//!
//! From the body's true motion it makes what the chip reports: specific force (gravity and
//! acceleration) and angular rate in the sensor frame, through the chip's 44 Hz low-pass (the
//! DLPF setting the imu process uses), plus the AK8975's view of the Earth's field; each with white
//! noise and a bias. Only the sensor: the fusion is `hexapod-imu`'s, which reads these values
//! (published as `hexapod_types::ImuRaw`) as it reads the chip's.
//!
//! The gyroscope has a turn-on bias (the zero-rate offset), which the imu process's start-up
//! estimate measures and removes, and on top of it a bias that builds up as the die warms
//! ([`ImuParams::warm_up_s`]) to the drift the thesis measured after calibration (Table 4.2:
//! roll -3.91e-6, pitch -2.17e-6, yaw -3.51e-3 deg/s). The start-up estimate cannot see that part,
//! so a fusion without a magnetometer drifts in yaw as the robot's did. The noise comes from a
//! seeded RNG: a run is repeatable, and noise can be switched off for tests that compare against
//! exact values.

use nalgebra::{UnitQuaternion, Vector3};
use rand::{SeedableRng, rngs::SmallRng};
use rand_distr::{Distribution, StandardNormal};

use crate::body::GRAVITY;
use crate::snapshot::{ImuSnapshot, quat_from_xyzw, quat_xyzw};

/// Noise and bias of the simulated sensor (1-sigma values per sample).
#[derive(Debug, Clone, PartialEq)]
pub struct ImuParams {
    /// Add noise and turn-on biases (false: exact values, drift only if `drift` is set).
    pub noise: bool,
    /// Apply the thesis's gyro drift (Table 4.2) as a gyro bias.
    pub drift: bool,
    /// Accelerometer white noise, m/s^2 (MPU-6050: 400 ug/sqrt(Hz) over ~69 Hz noise bandwidth).
    pub accel_noise_m_s2: f64,
    /// Gyroscope white noise, rad/s (0.005 deg/s/sqrt(Hz)).
    pub gyro_noise_rad_s: f64,
    /// Magnetometer white noise, microtesla (AK8975: about one 0.3 uT LSB).
    pub mag_noise_ut: f64,
    /// Spread of the accelerometer's turn-on bias, m/s^2.
    pub accel_bias_m_s2: f64,
    /// Spread of the magnetometer's hard-iron bias, microtesla.
    pub mag_bias_ut: f64,
    /// Spread of the gyroscope's turn-on bias (zero-rate offset), rad/s; removed by the imu
    /// process's start-up estimate.
    pub gyro_bias_rad_s: f64,
    /// Gyro bias that builds up after start-up, rad/s (Table 4.2's drift after calibration).
    pub gyro_drift_rad_s: [f64; 3],
    /// Time constant of that build-up (the die warming), seconds.
    pub warm_up_s: f64,
    /// Earth's field in the world frame (x forward at start, z up), microtesla.
    pub earth_field_ut: [f64; 3],
    /// Low-pass corner of the chip, Hz.
    pub dlpf_hz: f64,
    /// Die temperature, degrees Celsius.
    pub temperature_c: f64,
    /// Sensor frame relative to the body, roll, pitch, yaw (rad): the rotation from the body
    /// frame to the sensor frame, as the description's `imu.mount_rpy_deg` (the plant sets it
    /// from the description).
    pub mount_rpy_rad: [f64; 3],
}

impl Default for ImuParams {
    fn default() -> Self {
        Self {
            noise: true,
            drift: true,
            accel_noise_m_s2: 0.033,
            gyro_noise_rad_s: 0.04f64.to_radians(),
            mag_noise_ut: 0.3,
            accel_bias_m_s2: 0.05,
            mag_bias_ut: 2.0,
            gyro_bias_rad_s: 0.5f64.to_radians(),
            gyro_drift_rad_s: [
                (-3.91e-6f64).to_radians(),
                (-2.17e-6f64).to_radians(),
                (-3.51e-3f64).to_radians(),
            ],
            warm_up_s: 20.0,
            // southern Sweden (where the thesis robot walked): ~16 uT horizontal, ~48 uT down
            earth_field_ut: [16.0, 0.0, -48.0],
            dlpf_hz: 44.0,
            temperature_c: 31.0,
            mount_rpy_rad: [0.0; 3],
        }
    }
}

/// One raw reading in the sensor frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ImuReading {
    /// Specific force, m/s^2.
    pub accel_m_s2: [f64; 3],
    /// Angular rate, rad/s.
    pub gyro_rad_s: [f64; 3],
    /// Magnetic field, microtesla.
    pub mag_ut: [f64; 3],
    /// Die temperature, degrees Celsius.
    pub temperature_c: f64,
    /// True when the magnetometer has a new measurement (the imu process starts the AK8975's
    /// next single measurement after each read, and it takes 7.3 ms: one per 10 ms sample).
    pub mag_fresh: bool,
}

/// The simulated sensor's state: motion history, filters, biases and the RNG.
#[derive(Debug, Clone)]
pub struct ImuModel {
    params: ImuParams,
    mount: UnitQuaternion<f64>,
    rng: SmallRng,
    accel_bias: Vector3<f64>,
    gyro_bias: Vector3<f64>,
    mag_bias: Vector3<f64>,
    elapsed_s: f64,
    last_pos: [Vector3<f64>; 2],
    last_rot: UnitQuaternion<f64>,
    samples: u64,
    accel_filtered: Vector3<f64>,
    gyro_filtered: Vector3<f64>,
}

impl ImuModel {
    /// A sensor at rest on a body at `position`, `rotation`; `seed` makes its noise repeatable.
    pub fn new(
        params: ImuParams,
        seed: u64,
        position: Vector3<f64>,
        rotation: UnitQuaternion<f64>,
    ) -> Self {
        let mut rng = SmallRng::seed_from_u64(seed);
        let mut normal3 = |s: f64| {
            Vector3::new(
                gauss(&mut rng) * s,
                gauss(&mut rng) * s,
                gauss(&mut rng) * s,
            )
        };
        let (accel_bias, gyro_bias, mag_bias) = if params.noise {
            (
                normal3(params.accel_bias_m_s2),
                normal3(params.gyro_bias_rad_s),
                normal3(params.mag_bias_ut),
            )
        } else {
            (Vector3::zeros(), Vector3::zeros(), Vector3::zeros())
        };
        let mount = UnitQuaternion::from_euler_angles(
            params.mount_rpy_rad[0],
            params.mount_rpy_rad[1],
            params.mount_rpy_rad[2],
        );
        let sensor = (rotation * mount).inverse();
        Self {
            accel_filtered: sensor * Vector3::new(0.0, 0.0, GRAVITY),
            gyro_filtered: Vector3::zeros(),
            params,
            mount,
            rng,
            accel_bias,
            gyro_bias,
            mag_bias,
            elapsed_s: 0.0,
            last_pos: [position; 2],
            last_rot: rotation,
            samples: 0,
        }
    }

    /// The sensor's orientation relative to the body.
    pub fn mount(&self) -> &UnitQuaternion<f64> {
        &self.mount
    }

    /// Samples the sensor after the body moved to `position`, `rotation` over `dt_s`.
    pub fn sample(
        &mut self,
        position: Vector3<f64>,
        rotation: UnitQuaternion<f64>,
        dt_s: f64,
    ) -> ImuReading {
        let dt = dt_s.max(1e-6);
        let accel_world = if self.samples >= 2 {
            (position - self.last_pos[0] * 2.0 + self.last_pos[1]) / (dt * dt)
        } else {
            Vector3::zeros()
        };
        let body_rate = (self.last_rot.inverse() * rotation).scaled_axis() / dt;
        self.last_pos = [position, self.last_pos[0]];
        self.last_rot = rotation;
        self.samples += 1;
        self.elapsed_s += dt;
        let sensor = (rotation * self.mount).inverse();
        let specific = sensor * (accel_world + Vector3::new(0.0, 0.0, GRAVITY));
        let gyro = self.mount.inverse() * body_rate;
        // first-order DLPF at the chip's corner frequency
        let tau = 1.0 / (2.0 * core::f64::consts::PI * self.params.dlpf_hz.max(1.0));
        let a = dt / (dt + tau);
        self.accel_filtered += (specific - self.accel_filtered) * a;
        self.gyro_filtered += (gyro - self.gyro_filtered) * a;
        let mut accel = self.accel_filtered;
        let mut gyro = self.gyro_filtered;
        let mut mag = sensor * Vector3::from(self.params.earth_field_ut);
        if self.params.drift {
            let warm = 1.0 - (-self.elapsed_s / self.params.warm_up_s.max(1e-3)).exp();
            gyro += Vector3::from(self.params.gyro_drift_rad_s) * warm;
        }
        let mut temperature_c = self.params.temperature_c;
        if self.params.noise {
            accel += self.accel_bias + self.noise3(self.params.accel_noise_m_s2);
            gyro += self.gyro_bias + self.noise3(self.params.gyro_noise_rad_s);
            mag += self.mag_bias + self.noise3(self.params.mag_noise_ut);
            temperature_c += gauss(&mut self.rng) * 0.05;
        }
        ImuReading {
            accel_m_s2: accel.into(),
            gyro_rad_s: gyro.into(),
            mag_ut: mag.into(),
            temperature_c,
            mag_fresh: true,
        }
    }

    /// The sensor's state (biases, elapsed time, motion history, filters, sample count), as
    /// plain data. The noise RNG is not in it: see [`ImuModel::restore`].
    pub(crate) fn to_snapshot(&self) -> ImuSnapshot {
        let v = |p: &Vector3<f64>| [p.x, p.y, p.z];
        ImuSnapshot {
            accel_bias_m_s2: v(&self.accel_bias),
            gyro_bias_rad_s: v(&self.gyro_bias),
            mag_bias_ut: v(&self.mag_bias),
            elapsed_s: self.elapsed_s,
            last_positions_m: self.last_pos.map(|p| v(&p)),
            last_rotation_xyzw: quat_xyzw(&self.last_rot),
            samples: self.samples,
            accel_filtered_m_s2: v(&self.accel_filtered),
            gyro_filtered_rad_s: v(&self.gyro_filtered),
        }
    }

    /// Puts the state of `s` back (checked by `crate::snapshot`) and reseeds the noise from
    /// `seed` and the sample count. The RNG's own state is not kept (rand's `SmallRng` has no
    /// portable serialisation without its serde feature): a resumed sensor's white noise is
    /// another, equally repeatable draw (the same snapshot gives the same noise), its biases and
    /// everything else the very same.
    pub(crate) fn restore(&mut self, s: &ImuSnapshot, seed: u64) {
        let v = Vector3::from;
        self.accel_bias = v(s.accel_bias_m_s2);
        self.gyro_bias = v(s.gyro_bias_rad_s);
        self.mag_bias = v(s.mag_bias_ut);
        self.elapsed_s = s.elapsed_s;
        self.last_pos = s.last_positions_m.map(v);
        self.last_rot = quat_from_xyzw(s.last_rotation_xyzw);
        self.samples = s.samples;
        self.accel_filtered = v(s.accel_filtered_m_s2);
        self.gyro_filtered = v(s.gyro_filtered_rad_s);
        self.rng = SmallRng::seed_from_u64(resume_seed(seed, s.samples));
    }

    fn noise3(&mut self, sigma: f64) -> Vector3<f64> {
        Vector3::new(
            gauss(&mut self.rng) * sigma,
            gauss(&mut self.rng) * sigma,
            gauss(&mut self.rng) * sigma,
        )
    }
}

/// The noise seed of a sensor resumed after `samples` readings: `seed` and the count mixed
/// (SplitMix64's finaliser), so resumes at different points draw different noise.
fn resume_seed(seed: u64, samples: u64) -> u64 {
    let mut z = seed ^ samples.wrapping_add(1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn gauss(rng: &mut SmallRng) -> f64 {
    StandardNormal.sample(rng)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quiet() -> ImuParams {
        ImuParams {
            noise: false,
            drift: false,
            ..ImuParams::default()
        }
    }

    #[test]
    fn at_rest_it_feels_gravity_up_and_no_rotation() {
        let rot = UnitQuaternion::from_euler_angles(0.2, 0.0, 0.0);
        let p = Vector3::new(0.0, 0.0, 0.09);
        let mut imu = ImuModel::new(quiet(), 1, p, rot);
        let mut r = ImuReading::default();
        for _ in 0..10 {
            r = imu.sample(p, rot, 0.01);
        }
        // rolled by +0.2 rad (left side up), gravity shows on +y and +z of the sensor
        assert!(
            (r.accel_m_s2[1] - GRAVITY * 0.2f64.sin()).abs() < 1e-9,
            "{r:?}"
        );
        assert!(
            (r.accel_m_s2[2] - GRAVITY * 0.2f64.cos()).abs() < 1e-9,
            "{r:?}"
        );
        assert!(r.gyro_rad_s.iter().all(|g| g.abs() < 1e-12));
    }

    #[test]
    fn turning_shows_on_the_gyro_after_the_low_pass() {
        let p = Vector3::new(0.0, 0.0, 0.09);
        let mut imu = ImuModel::new(quiet(), 1, p, UnitQuaternion::identity());
        let mut r = ImuReading::default();
        for k in 1..=100 {
            let rot = UnitQuaternion::from_euler_angles(0.0, 0.0, 0.5 * 0.01 * f64::from(k));
            r = imu.sample(p, rot, 0.01);
        }
        assert!((r.gyro_rad_s[2] - 0.5).abs() < 1e-6, "{r:?}");
    }

    #[test]
    fn the_drift_builds_up_after_start_so_a_start_up_bias_estimate_misses_it() {
        let params = ImuParams {
            noise: false,
            drift: true,
            ..ImuParams::default()
        };
        let p = Vector3::new(0.0, 0.0, 0.09);
        let q = UnitQuaternion::identity();
        let mut imu = ImuModel::new(params.clone(), 1, p, q);
        let mut early = 0.0;
        for _ in 0..200 {
            early += imu.sample(p, q, 0.01).gyro_rad_s[2] / 200.0;
        }
        let mut late = 0.0;
        for _ in 0..20_000 {
            late = imu.sample(p, q, 0.01).gyro_rad_s[2];
        }
        let drift = params.gyro_drift_rad_s[2];
        // the first 2 s see about 5 % of it; 200 s later all of it
        assert!(early.abs() < 0.06 * drift.abs(), "{early} vs {drift}");
        assert!(
            (late - drift).abs() < 1e-3 * drift.abs(),
            "{late} vs {drift}"
        );
    }

    #[test]
    fn same_seed_same_noise_and_noise_is_there() {
        let p = Vector3::new(0.0, 0.0, 0.09);
        let q = UnitQuaternion::identity();
        let mut a = ImuModel::new(ImuParams::default(), 7, p, q);
        let mut b = ImuModel::new(ImuParams::default(), 7, p, q);
        let mut c = ImuModel::new(ImuParams::default(), 8, p, q);
        let (ra, rb, rc) = (
            a.sample(p, q, 0.01),
            b.sample(p, q, 0.01),
            c.sample(p, q, 0.01),
        );
        assert_eq!(ra, rb);
        assert_ne!(ra, rc);
        assert!(ra.gyro_rad_s[0] != 0.0);
    }
}
