//! Accelerometer and magnetometer calibration from min/max over six orientations (as the thesis
//! did, section 3.9), saved to a TOML file that `hexapod-imu run --calibration FILE` loads.
//!
//! The thesis recorded each axis's minimum and maximum while the sensor was turned so that +x, -x,
//! +y, -y, +z and -z pointed at the floor. From them: offset = (max + min) / 2 per axis;
//! accelerometer scale = g / ((max - min) / 2), so each axis reads exactly g at its extremes;
//! magnetometer scale = mean radius / own radius (hard iron removed by the offset, the soft-iron
//! ellipsoid's axes equalised). The accelerometer takes the mean of each still orientation (one
//! noisy sample does not set an extreme); the magnetometer takes every sample while the sensor is
//! turned between and within the orientations.
//!
//! File format (`hexapod-imu calibrate` writes it):
//!
//! ```toml
//! accel_offset_m_s2 = [0.12, -0.05, 0.30]
//! accel_scale = [1.002, 0.998, 0.991]
//! mag_offset_ut = [12.0, -30.5, 4.2]
//! mag_scale = [1.05, 0.97, 0.98]
//! ```

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::fusion::GRAVITY_M_S2;

/// Why a calibration was refused.
#[derive(Debug, thiserror::Error)]
pub enum CalibrationError {
    /// The file could not be read or written.
    #[error("calibration file `{path}`: {error}")]
    Io {
        /// The file.
        path: String,
        /// The OS error.
        error: std::io::Error,
    },
    /// Not valid TOML or a missing / unknown key (the message names it).
    #[error("calibration file is not valid: {0}")]
    Parse(String),
    /// A value is out of range.
    #[error("calibration key `{key}`: {problem}")]
    Invalid {
        /// The key.
        key: String,
        /// What is wrong.
        problem: String,
    },
    /// The recorded data do not span the orientations needed.
    #[error("not enough data: {0}")]
    Incomplete(String),
}

/// Per-axis offsets and scales for the accelerometer and magnetometer.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Calibration {
    /// Subtracted from the accelerometer, m/s^2.
    pub accel_offset_m_s2: [f64; 3],
    /// Multiplies the accelerometer after the offset.
    pub accel_scale: [f64; 3],
    /// Subtracted from the magnetometer, microtesla.
    pub mag_offset_ut: [f64; 3],
    /// Multiplies the magnetometer after the offset.
    pub mag_scale: [f64; 3],
}

impl Default for Calibration {
    fn default() -> Self {
        Self {
            accel_offset_m_s2: [0.0; 3],
            accel_scale: [1.0; 3],
            mag_offset_ut: [0.0; 3],
            mag_scale: [1.0; 3],
        }
    }
}

fn apply(v: [f64; 3], offset: [f64; 3], scale: [f64; 3]) -> [f64; 3] {
    [
        (v[0] - offset[0]) * scale[0],
        (v[1] - offset[1]) * scale[1],
        (v[2] - offset[2]) * scale[2],
    ]
}

impl Calibration {
    /// The calibrated accelerometer.
    pub fn accel(&self, raw: [f64; 3]) -> [f64; 3] {
        apply(raw, self.accel_offset_m_s2, self.accel_scale)
    }

    /// The calibrated magnetometer.
    pub fn mag(&self, raw: [f64; 3]) -> [f64; 3] {
        apply(raw, self.mag_offset_ut, self.mag_scale)
    }

    /// Parses and validates a calibration.
    pub fn from_toml_str(text: &str) -> Result<Self, CalibrationError> {
        let c: Calibration =
            toml::from_str(text).map_err(|e| CalibrationError::Parse(e.to_string()))?;
        c.validate()?;
        Ok(c)
    }

    /// Reads a calibration file, or the identity when `path` is `None`.
    pub fn load_or_default(path: Option<&Path>) -> Result<Self, CalibrationError> {
        let Some(path) = path else {
            return Ok(Self::default());
        };
        let text = std::fs::read_to_string(path).map_err(|error| CalibrationError::Io {
            path: path.display().to_string(),
            error,
        })?;
        Self::from_toml_str(&text)
    }

    /// The file's text.
    pub fn to_toml_string(&self) -> String {
        // Serialising four arrays of floats cannot fail; an empty string would fail to load loudly.
        toml::to_string(self).unwrap_or_default()
    }

    /// Writes the file.
    pub fn save(&self, path: &Path) -> Result<(), CalibrationError> {
        let text = format!(
            "# MPU-9150 calibration written by `hexapod-imu calibrate` (six-orientation min/max).\n{}",
            self.to_toml_string()
        );
        std::fs::write(path, text).map_err(|error| CalibrationError::Io {
            path: path.display().to_string(),
            error,
        })
    }

    fn validate(&self) -> Result<(), CalibrationError> {
        let bad = |key: &str, problem: String| CalibrationError::Invalid {
            key: key.into(),
            problem,
        };
        for (key, v, lim) in [
            ("accel_offset_m_s2", self.accel_offset_m_s2, 5.0),
            ("mag_offset_ut", self.mag_offset_ut, 500.0),
        ] {
            for (i, x) in v.iter().enumerate() {
                if !x.is_finite() || x.abs() > lim {
                    return Err(bad(
                        &format!("{key}[{i}]"),
                        format!("{x} is outside +-{lim}"),
                    ));
                }
            }
        }
        for (key, v) in [
            ("accel_scale", self.accel_scale),
            ("mag_scale", self.mag_scale),
        ] {
            for (i, x) in v.iter().enumerate() {
                if !x.is_finite() || !(0.5..=2.0).contains(x) {
                    return Err(bad(
                        &format!("{key}[{i}]"),
                        format!("{x} is outside 0.5..=2"),
                    ));
                }
            }
        }
        Ok(())
    }
}

/// Per-axis minimum and maximum.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MinMax {
    /// Minima.
    pub min: [f64; 3],
    /// Maxima.
    pub max: [f64; 3],
    /// Values pushed.
    pub count: u64,
}

impl Default for MinMax {
    fn default() -> Self {
        Self {
            min: [f64::INFINITY; 3],
            max: [f64::NEG_INFINITY; 3],
            count: 0,
        }
    }
}

impl MinMax {
    /// Adds a value (non-finite values are ignored).
    pub fn push(&mut self, v: [f64; 3]) {
        if !v.iter().all(|x| x.is_finite()) {
            return;
        }
        for (i, x) in v.into_iter().enumerate() {
            self.min[i] = self.min[i].min(x);
            self.max[i] = self.max[i].max(x);
        }
        self.count += 1;
    }

    fn centre_radius(&self) -> ([f64; 3], [f64; 3]) {
        let mut c = [0.0; 3];
        let mut r = [0.0; 3];
        for i in 0..3 {
            c[i] = (self.max[i] + self.min[i]) / 2.0;
            r[i] = (self.max[i] - self.min[i]) / 2.0;
        }
        (c, r)
    }
}

/// Collects the six orientations and the magnetometer sweep.
#[derive(Debug, Clone, Default)]
pub struct Collector {
    /// Means of the still orientations.
    pub accel: MinMax,
    /// Every magnetometer sample.
    pub mag: MinMax,
}

/// The six orientations, in the order the tool asks for them.
pub const ORIENTATIONS: [&str; 6] = [
    "+z up (flat, as mounted)",
    "+z down (upside down)",
    "+x up (nose up)",
    "+x down (nose down)",
    "+y up (left side up)",
    "+y down (right side up)",
];

impl Collector {
    /// A collector with nothing recorded.
    pub fn new() -> Self {
        Self::default()
    }

    /// The mean accelerometer reading of one still orientation.
    pub fn push_accel_mean(&mut self, mean_m_s2: [f64; 3]) {
        self.accel.push(mean_m_s2);
    }

    /// One magnetometer sample.
    pub fn push_mag(&mut self, ut: [f64; 3]) {
        self.mag.push(ut);
    }

    /// The calibration, if every axis was seen at both extremes.
    pub fn finish(&self) -> Result<Calibration, CalibrationError> {
        if self.accel.count < 6 {
            return Err(CalibrationError::Incomplete(format!(
                "{} of the 6 orientations recorded",
                self.accel.count
            )));
        }
        let (ac, ar) = self.accel.centre_radius();
        let mut accel_scale = [1.0; 3];
        for i in 0..3 {
            // Each axis must have pointed up and down: a span near 2 g.
            if ar[i] < 0.75 * GRAVITY_M_S2 {
                return Err(CalibrationError::Incomplete(format!(
                    "accelerometer axis {} spans only {:.2} m/s^2: turn that axis up and down",
                    ["x", "y", "z"][i],
                    2.0 * ar[i]
                )));
            }
            accel_scale[i] = GRAVITY_M_S2 / ar[i];
        }
        let (mag_offset_ut, mag_scale) = if self.mag.count >= 10 {
            let (mc, mr) = self.mag.centre_radius();
            if mr.iter().any(|r| *r < 5.0) {
                return Err(CalibrationError::Incomplete(format!(
                    "magnetometer spans {:.1}/{:.1}/{:.1} uT: turn the sensor through all orientations",
                    2.0 * mr[0],
                    2.0 * mr[1],
                    2.0 * mr[2]
                )));
            }
            let mean = (mr[0] + mr[1] + mr[2]) / 3.0;
            (mc, [mean / mr[0], mean / mr[1], mean / mr[2]])
        } else {
            ([0.0; 3], [1.0; 3])
        };
        let c = Calibration {
            accel_offset_m_s2: ac,
            accel_scale,
            mag_offset_ut,
            mag_scale,
        };
        c.validate()?;
        Ok(c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sensor with known errors: offset and gain per axis.
    fn sensor(truth: [f64; 3], offset: [f64; 3], gain: [f64; 3]) -> [f64; 3] {
        [
            truth[0] * gain[0] + offset[0],
            truth[1] * gain[1] + offset[1],
            truth[2] * gain[2] + offset[2],
        ]
    }

    #[test]
    fn six_orientations_recover_offsets_and_gains() {
        let (off, gain) = ([0.3, -0.2, 0.5], [1.02, 0.97, 1.05]);
        let (moff, mgain) = ([20.0, -35.0, 8.0], [1.1, 0.9, 1.0]);
        let g = GRAVITY_M_S2;
        let mut c = Collector::new();
        for truth in [
            [0.0, 0.0, g],
            [0.0, 0.0, -g],
            [g, 0.0, 0.0],
            [-g, 0.0, 0.0],
            [0.0, g, 0.0],
            [0.0, -g, 0.0],
        ] {
            c.push_accel_mean(sensor(truth, off, gain));
        }
        // The field (45 uT) swept over a sphere.
        for k in 0..400 {
            let th = k as f64 * 0.37;
            let ph = (k as f64 * 0.11).sin() * 1.5;
            let f = [
                45.0 * ph.cos() * th.cos(),
                45.0 * ph.cos() * th.sin(),
                45.0 * ph.sin(),
            ];
            c.push_mag(sensor(f, moff, mgain));
        }
        let cal = c.finish().expect("complete");
        for truth in [[0.0, 0.0, g], [g, 0.0, 0.0], [0.0, -g, 0.0]] {
            let got = cal.accel(sensor(truth, off, gain));
            for i in 0..3 {
                assert!((got[i] - truth[i]).abs() < 1e-9, "{got:?} vs {truth:?}");
            }
        }
        for (i, want) in moff.iter().enumerate() {
            assert!(
                (cal.mag_offset_ut[i] - want).abs() < 1.0,
                "{:?}",
                cal.mag_offset_ut
            );
        }
        // After calibration the axes have equal radius: the field's magnitude no longer depends
        // on the direction.
        let a = cal.mag(sensor([45.0, 0.0, 0.0], moff, mgain));
        let b = cal.mag(sensor([0.0, 45.0, 0.0], moff, mgain));
        let n = |v: [f64; 3]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        assert!((n(a) - n(b)).abs() < 1.5, "{} vs {}", n(a), n(b));
        // Round trip through the file format.
        let back = Calibration::from_toml_str(&cal.to_toml_string()).expect("parse");
        assert_eq!(back, cal);
    }

    #[test]
    fn missing_orientations_are_refused() {
        let mut c = Collector::new();
        c.push_accel_mean([0.0, 0.0, 9.8]);
        assert!(
            c.finish()
                .expect_err("one")
                .to_string()
                .contains("1 of the 6")
        );
        for _ in 0..5 {
            c.push_accel_mean([0.0, 0.0, 9.8]);
        }
        assert!(
            c.finish()
                .expect_err("flat only")
                .to_string()
                .contains("axis x")
        );
    }

    #[test]
    fn bad_files_name_the_key() {
        let ok = Calibration::default().to_toml_string();
        assert_eq!(
            Calibration::from_toml_str(&ok).expect("ok"),
            Calibration::default()
        );
        let e = Calibration::from_toml_str(&ok.replace(
            "accel_scale = [1.0, 1.0, 1.0]",
            "accel_scale = [1.0, 9.0, 1.0]",
        ))
        .expect_err("scale");
        assert!(e.to_string().contains("accel_scale[1]"), "{e}");
        let e = Calibration::from_toml_str("accel_scale = [1.0, 1.0, 1.0]").expect_err("missing");
        assert!(e.to_string().contains("accel_offset_m_s2"), "{e}");
        let e = Calibration::load_or_default(Some(Path::new("/nonexistent/cal.toml")))
            .expect_err("no file");
        assert!(e.to_string().contains("/nonexistent/cal.toml"));
    }
}
