//! The robot description: geometry, servos, limits, stance and workspace, from a TOML file.
//!
//! The file (`launch/robots/phantomx-mk2.toml` for the stock robot) is parsed with serde and then
//! validated; a bad file is refused with an error that names the key and the problem. The rest of
//! the stack reads only the validated [`RobotDescription`]. Angles are degrees in the file (what a
//! person measures) and radians through the accessors (what the code computes with).

use serde::Deserialize;
use std::path::Path;

use crate::messages::LEGS;

/// The stock PhantomX AX Hexapod Mark II description, built into every binary so that a
/// process runs with the right defaults when no `--robot` file is given.
pub const PHANTOMX_MK2_TOML: &str = include_str!("../../launch/robots/phantomx-mk2.toml");

/// Leg names in the contract's order.
pub const LEG_NAMES: [&str; LEGS] = ["LF", "LM", "LR", "RF", "RM", "RR"];
/// Joint names in the contract's order.
pub const JOINT_NAMES: [&str; 3] = ["coxa", "femur", "tibia"];

/// Why a description was refused.
#[derive(Debug, thiserror::Error)]
pub enum DescriptionError {
    /// The file could not be read.
    #[error("cannot read robot description {path}")]
    Io {
        /// The path given.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The TOML did not parse or a key is missing or of the wrong type (toml names the key and line).
    #[error("robot description is not valid TOML for this schema: {0}")]
    Parse(String),
    /// A value is out of range or inconsistent with another.
    #[error("robot description key `{key}`: {problem}")]
    Invalid {
        /// The offending key, as a TOML path.
        key: String,
        /// What is wrong and what is expected.
        problem: String,
    },
}

/// A `--robot FILE` that was refused ([`RobotDescription::from_arg`]).
#[derive(Debug, thiserror::Error)]
#[error(
    "cannot load the robot description {path} (give a valid --robot file, or none for the \
     built-in PhantomX)"
)]
pub struct RobotArgError {
    /// The file given.
    pub path: String,
    /// Why it was refused (names the key where a key is at fault).
    #[source]
    pub source: DescriptionError,
}

fn invalid(key: impl Into<String>, problem: impl Into<String>) -> DescriptionError {
    DescriptionError::Invalid {
        key: key.into(),
        problem: problem.into(),
    }
}

/// Which side of the body a leg is on; left and right legs are mirrored.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    /// Legs LF, LM, LR.
    Left,
    /// Legs RF, RM, RR.
    Right,
}

/// Segment lengths and IK offsets (thesis Table 3.4).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Geometry {
    /// Coxa axis to femur axis, metres.
    pub coxa_m: f64,
    /// Femur axis to tibia axis, metres.
    pub femur_m: f64,
    /// Tibia axis to the foot, metres.
    pub tibia_m: f64,
    /// Femur offset, degrees.
    pub femur_offset_deg: f64,
    /// Tibia offset, degrees.
    pub tibia_offset_deg: f64,
}

/// The unit of the position error that enters the identified servo model.
///
/// The thesis gives equation 4.1's gains without the error's unit. Read in degrees, the model's
/// time constant near the goal is 1/P = 0.24 s, five to ten times slower than an AX-12A settles
/// with its default compliance slope of 32 ticks; read in the servo's own ticks (the unit of the
/// positions the identification was fitted to) it is 0.07 s. The PhantomX file uses ticks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ErrorUnit {
    /// Error in ticks, output in deg/s.
    Tick,
    /// Error in degrees, output in deg/s.
    Degree,
}

/// The identified servo model (thesis Table A.1, equation 4.1).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServoModel {
    /// The unit of the position error the gains apply to.
    pub error_unit: ErrorUnit,
    /// Proportional gain.
    pub p: f64,
    /// Integral gain.
    pub i: f64,
    /// Derivative gain.
    pub d: f64,
    /// Derivative filter coefficient.
    pub n: f64,
    /// Output (speed) saturation, degrees per second.
    pub saturation_deg_s: f64,
    /// Sample time of the discrete model, seconds.
    pub sample_time_s: f64,
}

/// Servo conversions and supply limits.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServoSpec {
    /// The servo model number the bus expects (12 for the AX-12A).
    pub model_number: u16,
    /// Tick of the servo's centre (150 degrees).
    pub center_tick: u16,
    /// Number of ticks over `range_deg`.
    pub ticks: u16,
    /// Mechanical range covered by `ticks`, degrees.
    pub range_deg: f64,
    /// Below this voltage the walk stops and the servos relax.
    pub min_voltage_v: f64,
    /// Above this voltage torque may be enabled again.
    pub resume_voltage_v: f64,
    /// The identified dynamic model.
    pub model: ServoModel,
}

/// Hard tick limits of one side (thesis Table 3.5), `[min, max]` per joint.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SideLimits {
    /// Coxa `[min, max]` ticks.
    pub coxa: [u16; 2],
    /// Femur `[min, max]` ticks.
    pub femur: [u16; 2],
    /// Tibia `[min, max]` ticks.
    pub tibia: [u16; 2],
    /// Direction signs coxa, femur, tibia: +1 when the tick grows with the IK angle, -1 when mirrored.
    pub direction: [i8; 3],
}

impl SideLimits {
    fn joint(&self, joint: usize) -> [u16; 2] {
        match joint {
            0 => self.coxa,
            1 => self.femur,
            _ => self.tibia,
        }
    }
}

/// Both sides' limits.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sides {
    /// Left legs.
    pub left: SideLimits,
    /// Right legs.
    pub right: SideLimits,
}

/// One leg's mounting.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Leg {
    /// LF, LM, LR, RF, RM or RR.
    pub name: String,
    /// Which side's limits and mirroring apply.
    pub side: Side,
    /// Coxa axis position in the body frame (x forward, y left), metres.
    pub mount_m: [f64; 2],
    /// Direction the leg points at rest, from body x, counter-clockwise, degrees.
    pub mount_yaw_deg: f64,
    /// Servo IDs of coxa, femur, tibia.
    pub servo_ids: [u8; 3],
    /// This leg's own stance table, when it differs from `stance.rows`.
    #[serde(default)]
    pub stance_rows: Option<Vec<[f64; 3]>>,
}

/// The default stance table (thesis section 3.5).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stance {
    /// Body height at start-up, metres.
    pub default_height_m: f64,
    /// How fast the height follows the height command, m/s (thesis: 20 mm/s).
    pub height_rate_m_s: f64,
    /// Rows `[body height m, radius m from the coxa axis, bearing deg from the mount yaw]`,
    /// one every 10 mm of height, heights increasing.
    pub rows: Vec<[f64; 3]>,
}

/// The legs' workspace (thesis section 3.6, Figures 3.21 and 3.22).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Workspace {
    /// Rows `[foot depth below the coxa axis m, inner radius m, outer radius m]`, depths increasing,
    /// measured from the IK's reach within the tick limits (with a margin).
    pub rows: Vec<[f64; 3]>,
    /// The allowed bearing interval around the mount yaw, `[min, max]` degrees.
    pub bearing_deg: [f64; 2],
    /// Extra clearance kept from the neighbouring legs' feet along the body's length, metres.
    pub neighbour_margin_m: f64,
}

/// Masses (thesis Table A.2), kilograms.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Masses {
    /// The whole robot.
    pub total_kg: f64,
    /// The body with the small battery.
    pub body_kg: f64,
    /// One coxa segment.
    pub coxa_kg: f64,
    /// One femur segment.
    pub femur_kg: f64,
    /// One tibia segment.
    pub tibia_kg: f64,
}

/// How the IMU sits in the body.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImuMount {
    /// Rotation from the body frame to the sensor frame, roll, pitch, yaw in degrees.
    pub mount_rpy_deg: [f64; 3],
}

/// A validated robot description.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotDescription {
    /// A human-readable name.
    pub name: String,
    /// Segment lengths and offsets.
    pub geometry: Geometry,
    /// Servo conversions and model.
    pub servo: ServoSpec,
    /// Per-side limits and mirroring.
    pub sides: Sides,
    /// The six legs in the contract's order.
    pub legs: Vec<Leg>,
    /// The default stance.
    pub stance: Stance,
    /// The workspace.
    pub workspace: Workspace,
    /// Masses.
    pub mass: Masses,
    /// The IMU's mounting.
    pub imu: ImuMount,
}

impl RobotDescription {
    /// Parses and validates a description from TOML text.
    pub fn from_toml_str(text: &str) -> Result<Self, DescriptionError> {
        let d: RobotDescription =
            toml::from_str(text).map_err(|e| DescriptionError::Parse(e.to_string()))?;
        d.validate()?;
        Ok(d)
    }

    /// Reads, parses and validates a description file.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, DescriptionError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| DescriptionError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_toml_str(&text)
    }

    /// The built-in PhantomX Mark II description.
    pub fn phantomx() -> Self {
        // The built-in file is validated by a unit test, so this cannot fail in a released build;
        // a broken edit fails that test (and every process start) loudly.
        match Self::from_toml_str(PHANTOMX_MK2_TOML) {
            Ok(d) => d,
            Err(e) => panic!("built-in PhantomX description is invalid: {e}"),
        }
    }

    /// `path` if given, else the built-in PhantomX description.
    pub fn load_or_default(path: Option<&Path>) -> Result<Self, DescriptionError> {
        match path {
            Some(p) => Self::load(p),
            None => Ok(Self::phantomx()),
        }
    }

    /// What every binary's `--robot FILE` option gives: the file when one is named, else the
    /// built-in PhantomX; a refused file is one message naming it and what to do, the same in
    /// every process.
    pub fn from_arg(path: Option<&Path>) -> Result<Self, RobotArgError> {
        Self::load_or_default(path).map_err(|source| RobotArgError {
            path: path.map(|p| p.display().to_string()).unwrap_or_default(),
            source,
        })
    }

    /// The index (0..6) of the leg called `name` (case-insensitive).
    pub fn leg_index(&self, name: &str) -> Option<usize> {
        self.legs
            .iter()
            .position(|l| l.name.eq_ignore_ascii_case(name))
    }

    /// The limits and mirroring of `leg`'s side.
    pub fn side_limits(&self, leg: usize) -> &SideLimits {
        match self.legs[leg].side {
            Side::Left => &self.sides.left,
            Side::Right => &self.sides.right,
        }
    }

    /// `[min, max]` ticks of a joint.
    pub fn tick_limits(&self, leg: usize, joint: usize) -> [u16; 2] {
        self.side_limits(leg).joint(joint)
    }

    /// Direction sign (+1 or -1) of a joint.
    pub fn direction(&self, leg: usize, joint: usize) -> f64 {
        f64::from(self.side_limits(leg).direction[joint])
    }

    /// Radians per tick.
    pub fn rad_per_tick(&self) -> f64 {
        self.servo.range_deg.to_radians() / f64::from(self.servo.ticks)
    }

    /// The (unrounded, unclamped) tick for a joint angle relative to the servo's centre.
    pub fn angle_to_tick(&self, leg: usize, joint: usize, angle_rad: f64) -> f64 {
        f64::from(self.servo.center_tick)
            + self.direction(leg, joint) * angle_rad / self.rad_per_tick()
    }

    /// The joint angle relative to the servo's centre for a tick.
    pub fn tick_to_angle(&self, leg: usize, joint: usize, tick: f64) -> f64 {
        (tick - f64::from(self.servo.center_tick)) * self.rad_per_tick()
            / self.direction(leg, joint)
    }

    /// The servo ID of a joint.
    pub fn servo_id(&self, leg: usize, joint: usize) -> u8 {
        self.legs[leg].servo_ids[joint]
    }

    /// All 18 servo IDs in `leg * 3 + joint` order.
    pub fn servo_ids(&self) -> [u8; 18] {
        let mut ids = [0; 18];
        for (leg, l) in self.legs.iter().enumerate() {
            ids[leg * 3..leg * 3 + 3].copy_from_slice(&l.servo_ids);
        }
        ids
    }

    /// "LF femur" for the joint at `index` (`leg * 3 + joint`), for messages people read.
    pub fn joint_label(&self, index: usize) -> String {
        let leg = self.legs.get(index / 3).map_or("?", |l| l.name.as_str());
        format!("{leg} {}", JOINT_NAMES[index % 3])
    }

    /// Coxa axis position `(x, y)` and mount yaw (rad) of a leg.
    pub fn mount(&self, leg: usize) -> ([f64; 2], f64) {
        let l = &self.legs[leg];
        (l.mount_m, l.mount_yaw_deg.to_radians())
    }

    /// The stance table of a leg.
    pub fn stance_rows(&self, leg: usize) -> &[[f64; 3]] {
        self.legs[leg]
            .stance_rows
            .as_deref()
            .unwrap_or(&self.stance.rows)
    }

    /// The body height range covered by the stance table, metres.
    pub fn height_range_m(&self) -> (f64, f64) {
        let rows = &self.stance.rows;
        (rows[0][0], rows[rows.len() - 1][0])
    }

    /// Default stance of a leg at `height_m` (clamped to the table) as `(radius m, bearing rad)`
    /// around its mount, linearly interpolated between the table's rows.
    pub fn stance_at(&self, leg: usize, height_m: f64) -> (f64, f64) {
        let [r, b] = interpolate(self.stance_rows(leg), height_m);
        (r, b.to_radians())
    }

    /// Workspace radii `(inner, outer)` at a foot depth below the coxa axis (clamped to the table).
    pub fn workspace_at(&self, depth_m: f64) -> (f64, f64) {
        let [a, b] = interpolate(&self.workspace.rows, depth_m);
        (a, b)
    }

    /// The workspace's bearing interval around the mount yaw, radians.
    pub fn bearing_limits_rad(&self) -> (f64, f64) {
        let [a, b] = self.workspace.bearing_deg;
        (a.to_radians(), b.to_radians())
    }

    fn validate(&self) -> Result<(), DescriptionError> {
        let g = &self.geometry;
        for (key, v) in [
            ("geometry.coxa_m", g.coxa_m),
            ("geometry.femur_m", g.femur_m),
            ("geometry.tibia_m", g.tibia_m),
        ] {
            positive(key, v, 1.0)?;
        }
        for (key, v) in [
            ("geometry.femur_offset_deg", g.femur_offset_deg),
            ("geometry.tibia_offset_deg", g.tibia_offset_deg),
        ] {
            if !v.is_finite() || v.abs() > 360.0 {
                return Err(invalid(
                    key,
                    format!("{v} is not an angle in -360..360 degrees"),
                ));
            }
        }
        let s = &self.servo;
        if s.ticks < 2 || s.center_tick >= s.ticks {
            return Err(invalid(
                "servo.center_tick",
                format!(
                    "{} must lie inside 0..servo.ticks ({})",
                    s.center_tick, s.ticks
                ),
            ));
        }
        positive("servo.range_deg", s.range_deg, 360.0)?;
        positive("servo.min_voltage_v", s.min_voltage_v, 30.0)?;
        if !(s.resume_voltage_v >= s.min_voltage_v && s.resume_voltage_v < 30.0) {
            return Err(invalid(
                "servo.resume_voltage_v",
                "must be at least servo.min_voltage_v and below 30 V",
            ));
        }
        positive(
            "servo.model.saturation_deg_s",
            s.model.saturation_deg_s,
            10_000.0,
        )?;
        positive("servo.model.sample_time_s", s.model.sample_time_s, 1.0)?;
        for (key, v) in [
            ("servo.model.p", s.model.p),
            ("servo.model.i", s.model.i),
            ("servo.model.d", s.model.d),
            ("servo.model.n", s.model.n),
        ] {
            if !v.is_finite() {
                return Err(invalid(key, "must be a finite number"));
            }
        }
        for (side, lim) in [("left", &self.sides.left), ("right", &self.sides.right)] {
            for (j, name) in JOINT_NAMES.iter().enumerate() {
                let [lo, hi] = lim.joint(j);
                let key = format!("sides.{side}.{name}");
                if lo >= hi {
                    return Err(invalid(
                        key,
                        format!("min tick {lo} is not below max tick {hi}"),
                    ));
                }
                if hi >= s.ticks {
                    return Err(invalid(
                        key,
                        format!(
                            "max tick {hi} is beyond the servo's last tick {}",
                            s.ticks - 1
                        ),
                    ));
                }
                if !(lo..=hi).contains(&s.center_tick) {
                    return Err(invalid(
                        key,
                        format!(
                            "the centre tick {} must lie inside [{lo}, {hi}]",
                            s.center_tick
                        ),
                    ));
                }
            }
            for (j, d) in lim.direction.iter().enumerate() {
                if *d != 1 && *d != -1 {
                    return Err(invalid(
                        format!("sides.{side}.direction[{j}]"),
                        format!("{d} is not +1 or -1"),
                    ));
                }
            }
        }
        if self.legs.len() != LEGS {
            return Err(invalid(
                "legs",
                format!("{} legs given, 6 expected", self.legs.len()),
            ));
        }
        let mut seen_ids = Vec::new();
        for (i, leg) in self.legs.iter().enumerate() {
            let key = |k: &str| format!("legs[{i}].{k}");
            if leg.name != LEG_NAMES[i] {
                return Err(invalid(
                    key("name"),
                    format!(
                        "`{}` found, `{}` expected: legs are listed LF, LM, LR, RF, RM, RR",
                        leg.name, LEG_NAMES[i]
                    ),
                ));
            }
            let expected = if i < 3 { Side::Left } else { Side::Right };
            if leg.side != expected {
                return Err(invalid(
                    key("side"),
                    format!("{} is on the {expected:?} side", leg.name),
                ));
            }
            if !leg.mount_m.iter().all(|v| v.is_finite() && v.abs() < 2.0) {
                return Err(invalid(
                    key("mount_m"),
                    "must be finite and within 2 m of the body centre",
                ));
            }
            if !leg.mount_yaw_deg.is_finite() || leg.mount_yaw_deg.abs() > 180.0 {
                return Err(invalid(
                    key("mount_yaw_deg"),
                    "must be within -180..180 degrees",
                ));
            }
            for id in leg.servo_ids {
                if id > 252 {
                    return Err(invalid(
                        key("servo_ids"),
                        format!("ID {id} is reserved (253 is the ArbotiX, 254 broadcast)"),
                    ));
                }
                if seen_ids.contains(&id) {
                    return Err(invalid(key("servo_ids"), format!("ID {id} is used twice")));
                }
                seen_ids.push(id);
            }
            if let Some(rows) = &leg.stance_rows {
                check_rows(
                    &key("stance_rows"),
                    rows,
                    |r| r[1] > 0.0 && r[2].abs() <= 90.0,
                    "radius > 0 and bearing within 90 degrees",
                )?;
            }
        }
        let st = &self.stance;
        check_rows(
            "stance.rows",
            &st.rows,
            |r| r[0] > 0.0 && r[1] > 0.0 && r[2].abs() <= 90.0,
            "height > 0, radius > 0 and bearing within 90 degrees",
        )?;
        let (lo, hi) = self.height_range_m();
        if !(lo..=hi).contains(&st.default_height_m) {
            return Err(invalid(
                "stance.default_height_m",
                format!(
                    "{} m is outside the table's heights {lo}..{hi} m",
                    st.default_height_m
                ),
            ));
        }
        positive("stance.height_rate_m_s", st.height_rate_m_s, 1.0)?;
        let ws = &self.workspace;
        check_rows(
            "workspace.rows",
            &ws.rows,
            |r| r[0] > 0.0 && r[1] > 0.0 && r[2] > r[1],
            "depth > 0 and 0 < inner radius < outer radius",
        )?;
        let [b0, b1] = ws.bearing_deg;
        if !(b0.is_finite() && b1.is_finite() && b0 < b1 && b0 >= -90.0 && b1 <= 90.0) {
            return Err(invalid(
                "workspace.bearing_deg",
                "must be [min, max] with -90 <= min < max <= 90",
            ));
        }
        if !(ws.neighbour_margin_m.is_finite() && (0.0..0.2).contains(&ws.neighbour_margin_m)) {
            return Err(invalid(
                "workspace.neighbour_margin_m",
                "must be within 0..0.2 m",
            ));
        }
        let m = &self.mass;
        for (key, v) in [
            ("mass.total_kg", m.total_kg),
            ("mass.body_kg", m.body_kg),
            ("mass.coxa_kg", m.coxa_kg),
            ("mass.femur_kg", m.femur_kg),
            ("mass.tibia_kg", m.tibia_kg),
        ] {
            positive(key, v, 100.0)?;
        }
        if !self
            .imu
            .mount_rpy_deg
            .iter()
            .all(|v| v.is_finite() && v.abs() <= 180.0)
        {
            return Err(invalid(
                "imu.mount_rpy_deg",
                "must be three angles within -180..180 degrees",
            ));
        }
        Ok(())
    }
}

fn positive(key: &str, v: f64, max: f64) -> Result<(), DescriptionError> {
    if v.is_finite() && v > 0.0 && v <= max {
        Ok(())
    } else {
        Err(invalid(
            key,
            format!("{v} must be above 0 and at most {max}"),
        ))
    }
}

fn check_rows(
    key: &str,
    rows: &[[f64; 3]],
    ok: impl Fn(&[f64; 3]) -> bool,
    what: &str,
) -> Result<(), DescriptionError> {
    if rows.len() < 2 {
        return Err(invalid(
            key,
            "needs at least two rows to interpolate between",
        ));
    }
    for (i, r) in rows.iter().enumerate() {
        if !r.iter().all(|v| v.is_finite()) || !ok(r) {
            return Err(invalid(
                format!("{key}[{i}]"),
                format!("{r:?}: expected {what}"),
            ));
        }
        if i > 0 && r[0] <= rows[i - 1][0] {
            return Err(invalid(
                format!("{key}[{i}]"),
                "the first column must increase from row to row",
            ));
        }
    }
    Ok(())
}

/// Linear interpolation of columns 1 and 2 of a table keyed by column 0, clamped at both ends.
/// The tables are validated to have at least two rows with increasing keys.
fn interpolate(rows: &[[f64; 3]], key: f64) -> [f64; 2] {
    let first = rows[0];
    let last = rows[rows.len() - 1];
    if key.is_nan() || key <= first[0] {
        // also catches NaN: the first row is a safe answer
        return [first[1], first[2]];
    }
    if key >= last[0] {
        return [last[1], last[2]];
    }
    let i = rows.partition_point(|r| r[0] <= key);
    let (a, b) = (rows[i - 1], rows[i]);
    let t = (key - a[0]) / (b[0] - a[0]);
    [a[1] + t * (b[1] - a[1]), a[2] + t * (b[2] - a[2])]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn with(edit: impl Fn(&str) -> String) -> Result<RobotDescription, DescriptionError> {
        RobotDescription::from_toml_str(&edit(PHANTOMX_MK2_TOML))
    }

    fn refused_naming(edit: impl Fn(&str) -> String, key: &str) {
        match with(edit) {
            Err(e) => assert!(
                e.to_string().contains(key),
                "error `{e}` does not name `{key}`"
            ),
            Ok(_) => panic!("edited description was accepted; expected an error naming {key}"),
        }
    }

    #[test]
    fn built_in_phantomx_is_valid_and_has_the_kit_numbers() {
        let d = RobotDescription::phantomx();
        assert_eq!(d.geometry.coxa_m, 0.053);
        assert_eq!(d.geometry.femur_m, 0.066);
        assert_eq!(d.geometry.tibia_m, 0.133);
        assert_eq!(
            d.servo_ids(),
            [
                1, 3, 5, 13, 15, 17, 7, 9, 11, 2, 4, 6, 14, 16, 18, 8, 10, 12
            ]
        );
        assert_eq!(d.tick_limits(0, 2), [280, 880]);
        assert_eq!(d.tick_limits(3, 2), [130, 700]);
        assert_eq!(d.leg_index("rm"), Some(4));
        assert_eq!(d.joint_label(7), "LR femur");
    }

    #[test]
    fn ticks_and_angles_are_inverse_and_mirrored() {
        let d = RobotDescription::phantomx();
        let a = 0.3;
        let left = d.angle_to_tick(0, 2, a);
        let right = d.angle_to_tick(3, 2, a);
        assert!(
            (left - 512.0 - (512.0 - right)).abs() < 1e-9,
            "tibias are mirrored"
        );
        assert!((d.tick_to_angle(3, 2, right) - a).abs() < 1e-12);
        assert!((d.angle_to_tick(0, 0, 150f64.to_radians()) - (512.0 + 512.0)).abs() < 1e-9);
    }

    #[test]
    fn interpolation_is_linear_between_rows_and_clamped_outside() {
        let rows = [[0.06, 0.2, 0.0], [0.07, 0.18, 10.0], [0.08, 0.17, 0.0]];
        assert_eq!(interpolate(&rows, 0.065), [0.19, 5.0].map(|v: f64| v));
        let [r, b] = interpolate(&rows, 0.0725);
        assert!((r - 0.1775).abs() < 1e-12 && (b - 7.5).abs() < 1e-12);
        assert_eq!(interpolate(&rows, 0.01), [0.2, 0.0]);
        assert_eq!(interpolate(&rows, 1.0), [0.17, 0.0]);
        assert_eq!(interpolate(&rows, f64::NAN), [0.2, 0.0]);
    }

    #[test]
    fn missing_key_is_named() {
        refused_naming(|t| t.replace("tibia_m = 0.133\n", ""), "tibia_m");
    }

    #[test]
    fn wrong_type_is_named() {
        refused_naming(
            |t| t.replace("coxa_m = 0.053", "coxa_m = \"long\""),
            "coxa_m",
        );
    }

    #[test]
    fn unknown_key_is_named() {
        refused_naming(
            |t| t.replace("coxa_m = 0.053", "coxa_m = 0.053\ncoxa_mm = 53"),
            "coxa_mm",
        );
    }

    #[test]
    fn min_tick_above_max_is_refused() {
        refused_naming(
            |t| t.replacen("tibia = [280, 880]", "tibia = [900, 880]", 1),
            "sides.left.tibia",
        );
    }

    #[test]
    fn out_of_range_values_are_refused() {
        refused_naming(
            |t| t.replace("femur_m = 0.066", "femur_m = -0.066"),
            "geometry.femur_m",
        );
        refused_naming(
            |t| t.replace("default_height_m = 0.09", "default_height_m = 0.5"),
            "stance.default_height_m",
        );
        refused_naming(
            |t| t.replacen("direction = [1, 1, 1]", "direction = [1, 0, 1]", 1),
            "sides.left.direction[1]",
        );
    }

    #[test]
    fn duplicate_servo_id_is_refused() {
        refused_naming(
            |t| t.replace("servo_ids = [13, 15, 17]", "servo_ids = [1, 15, 17]"),
            "legs[1].servo_ids",
        );
    }

    #[test]
    fn legs_out_of_order_are_refused() {
        refused_naming(
            |t| t.replacen("name = \"LM\"", "name = \"LR\"", 1),
            "legs[1].name",
        );
    }
}
