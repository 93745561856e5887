//! A gamepad's axes and buttons to motion commands: the mapping file (TOML, Xbox-style PhantomX
//! defaults), axis ranges, inversion and dead bands, and the buttons' actions.
//!
//! It exists so that a pad other than the default one is a file, not a code change, and so that
//! every axis value and every button has one tested meaning. The event core
//! ([`crate::gamepad_core`]) holds the state and the timing rules; this file is pure arithmetic.
//!
//! The roles follow the Commander's mapping ([`crate::mapping`]): the left stick is the body
//! velocity (`forward`, `left`), the right stick's horizontal axis the yaw rate (`yaw`), the
//! triggers raise and lower the body (`up`, `down`, proportional to the pull), and buttons select
//! the same modes as the Commander's R1..L6, sit, and stop.
//!
//! ```toml
//! max_speed_m_s = 0.1        # body speed at full stick (as remote.toml)
//! max_yaw_rate_rad_s = 0.6
//! height_rate_m_s = 0.02     # at a full trigger pull
//! stale_ms = 1000            # a stick deflected and no input for this long: stop
//! [axes.forward]             # + walks forward; also left (+ sidesteps left), yaw (+ turns left)
//! code = "ABS_Y"             # ABS_* name or number; "none" leaves the role unmapped
//! min = -32768               # the range, used when the device cannot report it (a FIFO)
//! max = 32767
//! invert = true              # evdev reports stick up as negative
//! dead_band = 0.15           # fraction of the half range (sticks) or of the range (triggers)
//! range = "device"           # "device" (the driver's range, else min/max) or "file"
//! [axes.up]                  # triggers: 0 at min (at max when inverted), 1 at the other end
//! code = "ABS_RZ"
//! [buttons]                  # replaces the default buttons whole when present
//! BTN_SOUTH = "control-mode"      # or next-gait, furthest-behind, time-to-boundary,
//!                                # combined, balance-stand, balance-walk, sit, stop, up, down
//! ```

use std::collections::BTreeMap;
use std::path::Path;

use hexapod_types::{GaitMode, MotionCommand, motion_flags};
use serde::Deserialize;

use crate::input_event::{ABS_MAX, ABS_NAMES, BUTTON_NAMES, KEY_MAX, code_name, parse_code};
use crate::mapping::{ConfigError, MappingConfig};
use crate::sticks::{Control, Selection, Sticks};

/// What an axis drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// Body velocity x, + forward (a centred stick axis).
    Forward,
    /// Body velocity y, + left (a centred stick axis).
    Left,
    /// Yaw rate, + turns left (counter-clockwise; a centred stick axis).
    Yaw,
    /// Raise the body (a trigger: 0 at rest, 1 pulled).
    Up,
    /// Lower the body (a trigger).
    Down,
}

impl Role {
    /// Every role, in the order of [`GamepadMapping::axes`].
    pub const ALL: [Role; 5] = [Role::Forward, Role::Left, Role::Yaw, Role::Up, Role::Down];

    /// The role's key in the mapping file.
    pub fn name(self) -> &'static str {
        match self {
            Role::Forward => "forward",
            Role::Left => "left",
            Role::Yaw => "yaw",
            Role::Up => "up",
            Role::Down => "down",
        }
    }

    /// True for a stick axis (centred, -1..1); false for a trigger (0..1 from its rest end).
    pub fn centred(self) -> bool {
        matches!(self, Role::Forward | Role::Left | Role::Yaw)
    }

    /// The index in [`Role::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }
}

/// Where an axis's range comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RangeFrom {
    /// The driver's range (EVIOCGABS), or the file's `min`/`max` when the device cannot say.
    Device,
    /// Always the file's `min`/`max` (a driver that reports a wrong range; two roles on one axis).
    File,
}

/// One role's axis as the mapping file describes it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisSpec {
    /// The `ABS_*` code, or `None` for an unmapped role.
    pub code: Option<u16>,
    /// The lowest value, when the file's range is used.
    pub min: i32,
    /// The highest value, when the file's range is used.
    pub max: i32,
    /// Negate the stick (or measure the trigger from `max`).
    pub invert: bool,
    /// The rest zone as a fraction of the half range (sticks) or of the range (triggers).
    pub dead_band: f64,
    /// Where the range comes from.
    pub range: RangeFrom,
}

/// What a button does when pressed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PadButton {
    /// Nothing.
    None,
    /// Select thesis mode 1 (the Commander's R1).
    FurthestBehind,
    /// Select thesis mode 2 (R2).
    TimeToBoundary,
    /// Select the combined mode (R3).
    Combined,
    /// Select balancing while standing, thesis mode 6 (L4).
    BalanceStand,
    /// Select balancing while walking (L5).
    BalanceWalk,
    /// Toggle sitting down (L6).
    Sit,
    /// Latch a stop (zero rates, legs to stance, mode kept); pressed again, it lets go once the
    /// sticks are centred.
    Stop,
    /// Raise the body at the full height rate while held (pads with digital triggers).
    Up,
    /// Lower the body while held.
    Down,
    /// Cycle what the sticks do: walk, body translate, body rotate, single leg (the
    /// Commander's R1).
    ControlMode,
    /// The next gait, or in single-leg mode the next leg (R2).
    NextGait,
}

impl PadButton {
    /// The gait mode a mode button selects.
    pub fn mode(self) -> Option<GaitMode> {
        Some(match self {
            PadButton::FurthestBehind => GaitMode::FurthestBehind,
            PadButton::TimeToBoundary => GaitMode::TimeToBoundary,
            PadButton::Combined => GaitMode::Combined,
            PadButton::BalanceStand => GaitMode::BalanceStand,
            PadButton::BalanceWalk => GaitMode::BalanceWalk,
            _ => return None,
        })
    }

    /// The action's name as the mapping file spells it.
    pub fn name(self) -> &'static str {
        match self {
            PadButton::None => "none",
            PadButton::Sit => "sit",
            PadButton::Stop => "stop",
            PadButton::Up => "up",
            PadButton::Down => "down",
            PadButton::ControlMode => "control-mode",
            PadButton::NextGait => "next-gait",
            other => other.mode().map_or("none", GaitMode::name),
        }
    }
}

/// The whole mapping: rates, axes, buttons, and the stale-input time.
#[derive(Debug, Clone, PartialEq)]
pub struct GamepadMapping {
    /// Body speed at full stick, m/s.
    pub max_speed_m_s: f64,
    /// Yaw rate at full stick, rad/s.
    pub max_yaw_rate_rad_s: f64,
    /// Height rate at a full trigger pull (or while an up/down button is held), m/s.
    pub height_rate_m_s: f64,
    /// A stick deflected and no input event for longer than this: stop, milliseconds.
    pub stale_ms: u32,
    /// The axis of each role, in [`Role::ALL`] order.
    pub axes: [AxisSpec; 5],
    /// Button code and action, one entry per code, in code order.
    pub buttons: Vec<(u16, PadButton)>,
}

const STICK: AxisSpec = AxisSpec {
    code: None,
    min: -32768,
    max: 32767,
    invert: true,
    dead_band: 0.15,
    range: RangeFrom::Device,
};

const TRIGGER: AxisSpec = AxisSpec {
    code: None,
    min: 0,
    max: 255,
    invert: false,
    dead_band: 0.1,
    range: RangeFrom::Device,
};

impl Default for GamepadMapping {
    /// An Xbox-style pad on Linux (xpad, xone, hid-playstation give the same codes): left stick
    /// `ABS_X`/`ABS_Y`, right stick horizontal `ABS_RX`, triggers `ABS_Z` (left, down) and
    /// `ABS_RZ` (right, up), the face and shoulder buttons for the Commander's buttons.
    fn default() -> Self {
        let commander = MappingConfig::default();
        let axis = |base: AxisSpec, code: u16| AxisSpec {
            code: Some(code),
            ..base
        };
        Self {
            max_speed_m_s: commander.max_speed_m_s,
            max_yaw_rate_rad_s: commander.max_yaw_rate_rad_s,
            height_rate_m_s: commander.height_rate_m_s,
            stale_ms: 1000,
            axes: [
                axis(STICK, 0x01),   // forward: ABS_Y
                axis(STICK, 0x00),   // left: ABS_X
                axis(STICK, 0x03),   // yaw: ABS_RX
                axis(TRIGGER, 0x05), // up: ABS_RZ, the right trigger
                axis(TRIGGER, 0x02), // down: ABS_Z, the left trigger
            ],
            buttons: vec![
                (0x130, PadButton::ControlMode), // BTN_SOUTH (A, cross): the Commander's R1
                (0x131, PadButton::Stop),        // BTN_EAST (B, circle)
                (0x133, PadButton::NextGait),    // BTN_NORTH (= BTN_X): R2
                (0x134, PadButton::Combined),    // BTN_WEST (= BTN_Y): R3
                (0x136, PadButton::BalanceStand), // BTN_TL (left bumper): L4
                (0x137, PadButton::BalanceWalk), // BTN_TR (right bumper): L5
                (0x13a, PadButton::Sit),         // BTN_SELECT (back, view, share): L6
            ],
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct MappingFile {
    max_speed_m_s: Option<f64>,
    max_yaw_rate_rad_s: Option<f64>,
    height_rate_m_s: Option<f64>,
    stale_ms: Option<u32>,
    axes: Option<AxesFile>,
    buttons: Option<BTreeMap<String, PadButton>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct AxesFile {
    forward: Option<AxisFile>,
    left: Option<AxisFile>,
    yaw: Option<AxisFile>,
    up: Option<AxisFile>,
    down: Option<AxisFile>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct AxisFile {
    code: Option<String>,
    min: Option<i32>,
    max: Option<i32>,
    invert: Option<bool>,
    dead_band: Option<f64>,
    range: Option<RangeFrom>,
}

fn bad(key: &str, problem: impl Into<String>) -> ConfigError {
    ConfigError::Invalid {
        key: key.into(),
        problem: problem.into(),
    }
}

impl GamepadMapping {
    /// Parses and validates a mapping; missing keys keep the defaults (a `[buttons]` table
    /// replaces the default buttons whole).
    pub fn from_toml_str(text: &str) -> Result<Self, ConfigError> {
        let file: MappingFile =
            toml::from_str(text).map_err(|e| ConfigError::Parse(e.to_string()))?;
        let mut m = Self::default();
        if let Some(v) = file.max_speed_m_s {
            m.max_speed_m_s = v;
        }
        if let Some(v) = file.max_yaw_rate_rad_s {
            m.max_yaw_rate_rad_s = v;
        }
        if let Some(v) = file.height_rate_m_s {
            m.height_rate_m_s = v;
        }
        if let Some(v) = file.stale_ms {
            m.stale_ms = v;
        }
        if let Some(axes) = file.axes {
            let given = [axes.forward, axes.left, axes.yaw, axes.up, axes.down];
            for (role, axis) in Role::ALL.into_iter().zip(given) {
                if let Some(a) = axis {
                    m.axes[role.index()] = merge(m.axes[role.index()], a, role)?;
                }
            }
        }
        if let Some(buttons) = file.buttons {
            m.buttons.clear();
            for (name, action) in buttons {
                let code = parse_code(&name, BUTTON_NAMES, KEY_MAX).ok_or_else(|| {
                    bad(
                        &format!("buttons.{name}"),
                        "not a button code (a BTN_* name or a number up to 0x2ff)",
                    )
                })?;
                if let Some((_, other)) = m.buttons.iter().find(|(c, _)| *c == code) {
                    return Err(bad(
                        &format!("buttons.{name}"),
                        format!(
                            "code {code:#x} is mapped twice (also to \"{}\")",
                            other.name()
                        ),
                    ));
                }
                m.buttons.push((code, action));
            }
            // In code order, as the defaults: two mappings that say the same compare equal.
            m.buttons.sort_by_key(|(code, _)| *code);
        }
        m.validate()?;
        Ok(m)
    }

    /// Reads a mapping file, or the defaults when `path` is `None`.
    pub fn load_or_default(path: Option<&Path>) -> Result<Self, ConfigError> {
        let Some(path) = path else {
            return Ok(Self::default());
        };
        let text = std::fs::read_to_string(path).map_err(|error| ConfigError::Io {
            path: path.display().to_string(),
            error,
        })?;
        Self::from_toml_str(&text)
    }

    fn validate(&self) -> Result<(), ConfigError> {
        for (key, v, hi) in [
            ("max_speed_m_s", self.max_speed_m_s, 1.0),
            ("max_yaw_rate_rad_s", self.max_yaw_rate_rad_s, 5.0),
            ("height_rate_m_s", self.height_rate_m_s, 0.2),
        ] {
            if !v.is_finite() || !(0.0..=hi).contains(&v) {
                return Err(bad(key, format!("{v} is outside 0..={hi}")));
            }
        }
        if !(100..=60_000).contains(&self.stale_ms) {
            return Err(bad(
                "stale_ms",
                format!("{} is outside 100..=60000", self.stale_ms),
            ));
        }
        for role in Role::ALL {
            let a = &self.axes[role.index()];
            let key = |k: &str| format!("axes.{}.{k}", role.name());
            if a.min >= a.max {
                return Err(bad(
                    &key("min"),
                    format!("{} must be below max ({})", a.min, a.max),
                ));
            }
            if !a.dead_band.is_finite() || !(0.0..=0.9).contains(&a.dead_band) {
                return Err(bad(
                    &key("dead_band"),
                    format!("{} is outside 0..=0.9", a.dead_band),
                ));
            }
        }
        Ok(())
    }

    /// The action of button `code`, if it is mapped.
    pub fn action(&self, code: u16) -> Option<PadButton> {
        self.buttons
            .iter()
            .find(|(c, _)| *c == code)
            .map(|(_, a)| *a)
    }

    /// The axis spec of `role`.
    pub fn axis(&self, role: Role) -> &AxisSpec {
        &self.axes[role.index()]
    }

    /// One line per role and button, for the operator at start.
    pub fn describe(&self) -> String {
        let axes: Vec<String> = Role::ALL
            .iter()
            .map(|r| {
                let a = self.axis(*r);
                let code = a
                    .code
                    .map_or_else(|| "none".to_string(), |c| code_name(c, ABS_NAMES));
                format!(
                    "{} {}{}",
                    r.name(),
                    code,
                    if a.invert { " (inverted)" } else { "" }
                )
            })
            .collect();
        let buttons: Vec<String> = self
            .buttons
            .iter()
            .map(|(c, a)| format!("{} {}", code_name(*c, BUTTON_NAMES), a.name()))
            .collect();
        format!(
            "axes: {}; buttons: {}",
            axes.join(", "),
            if buttons.is_empty() {
                "none".to_string()
            } else {
                buttons.join(", ")
            }
        )
    }
}

fn merge(base: AxisSpec, a: AxisFile, role: Role) -> Result<AxisSpec, ConfigError> {
    let mut out = base;
    if let Some(code) = a.code {
        out.code = if code.eq_ignore_ascii_case("none") {
            None
        } else {
            Some(parse_code(&code, ABS_NAMES, ABS_MAX).ok_or_else(|| {
                bad(
                    &format!("axes.{}.code", role.name()),
                    format!(
                        "\"{code}\" is not an axis code (an ABS_* name, a number up to 0x3f, or \"none\")"
                    ),
                )
            })?)
        };
    }
    out.min = a.min.unwrap_or(out.min);
    out.max = a.max.unwrap_or(out.max);
    out.invert = a.invert.unwrap_or(out.invert);
    out.dead_band = a.dead_band.unwrap_or(out.dead_band);
    out.range = a.range.unwrap_or(out.range);
    Ok(out)
}

/// An axis range as the driver reports it (EVIOCGABS).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AxisRange {
    /// The `ABS_*` code.
    pub code: u16,
    /// Lowest value.
    pub min: i32,
    /// Highest value.
    pub max: i32,
    /// The driver's rest zone around centre, in axis units.
    pub flat: i32,
}

/// Where a resolved axis's range came from, for the operator.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RangeSource {
    /// The driver reported it.
    Device,
    /// The mapping file's, because the device could not say (a FIFO, an axis it lacks).
    FileFallback,
    /// The mapping file's, because it says `range = "file"`.
    File,
}

/// One role's axis with its range settled: turns raw values into -1..1 (sticks) or 0..1
/// (triggers).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResolvedAxis {
    /// The role.
    pub role: Role,
    /// The code, `None` when unmapped (always 0).
    pub code: Option<u16>,
    /// Lowest value.
    pub min: i32,
    /// Highest value.
    pub max: i32,
    /// From the spec.
    pub invert: bool,
    /// The rest zone in use: the file's or the driver's `flat`, whichever is larger (at most 0.9).
    pub dead_band: f64,
    /// Where `min`/`max` came from.
    pub source: RangeSource,
}

impl ResolvedAxis {
    /// `role`'s axis from `spec`, with the driver's range when `device` has one for its code.
    pub fn resolve(role: Role, spec: &AxisSpec, device: &[AxisRange]) -> Self {
        let found = spec
            .code
            .and_then(|c| device.iter().find(|r| r.code == c && r.min < r.max));
        let (min, max, flat, source) = match (spec.range, found) {
            (RangeFrom::Device, Some(r)) => (r.min, r.max, r.flat, RangeSource::Device),
            (RangeFrom::Device, None) => (spec.min, spec.max, 0, RangeSource::FileFallback),
            (RangeFrom::File, _) => (spec.min, spec.max, 0, RangeSource::File),
        };
        let span = f64::from(max) - f64::from(min);
        let flat_fraction = f64::from(flat.max(0)) / if role.centred() { span / 2.0 } else { span };
        Self {
            role,
            code: spec.code,
            min,
            max,
            invert: spec.invert,
            dead_band: spec.dead_band.max(flat_fraction).min(0.9),
            source,
        }
    }

    /// The raw value at rest: the centre of a stick, the rest end of a trigger.
    pub fn rest(&self) -> i32 {
        if self.role.centred() {
            ((i64::from(self.min) + i64::from(self.max)) / 2) as i32
        } else if self.invert {
            self.max
        } else {
            self.min
        }
    }

    /// `value` scaled: a stick to -1..1, a trigger to 0..1; exactly 0 inside the dead band,
    /// growing from 0 at its edge to exactly ±1 at the range's ends; values past the range count
    /// as its ends.
    pub fn normalise(&self, value: i32) -> f64 {
        if self.code.is_none() {
            return 0.0;
        }
        let (lo, hi) = (f64::from(self.min), f64::from(self.max));
        let v = f64::from(value).clamp(lo, hi);
        let x = if self.role.centred() {
            let x = (v - (lo + hi) / 2.0) / ((hi - lo) / 2.0);
            if self.invert { -x } else { x }
        } else {
            let x = (v - lo) / (hi - lo);
            if self.invert { 1.0 - x } else { x }
        };
        crate::sticks::dead_band(x, self.dead_band, 1.0)
    }
}

/// The roles' values after scaling, and the height buttons held.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PadInputs {
    /// -1..1 per role in [`Role::ALL`] order (triggers 0..1).
    pub axes: [f64; 5],
    /// An `up` button is held.
    pub up_held: bool,
    /// A `down` button is held.
    pub down_held: bool,
}

impl PadInputs {
    /// True when a walking input (forward, left, yaw) is outside its dead band.
    pub fn walking(&self) -> bool {
        self.axes[..3].iter().any(|v| *v != 0.0)
    }

    /// True when anything that moves the robot is off rest (the sticks, the triggers, a height
    /// button).
    pub fn active(&self) -> bool {
        self.walking()
            || self.axes[3] != 0.0
            || self.axes[4] != 0.0
            || self.up_held
            || self.down_held
    }

    /// The command's rates (header default, mode 0, no flags): the velocity limited to the max
    /// speed in any direction (a diagonal is not 1.41 times faster), the height from the pull
    /// of `up` less the pull of `down` (a held button counts as a full pull).
    pub fn rates(&self, m: &GamepadMapping) -> MotionCommand {
        let [vx, vy, yaw, up, down] = self.axes;
        let up = if self.up_held { 1.0 } else { up };
        let down = if self.down_held { 1.0 } else { down };
        MotionCommand {
            velocity_m_s: crate::sticks::planar_velocity(vx, vy, m.max_speed_m_s),
            yaw_rate_rad_s: yaw * m.max_yaw_rate_rad_s,
            height_rate_m_s: (up - down) * m.height_rate_m_s,
            ..MotionCommand::default()
        }
    }

    /// The command of the selected control mode (header default, mode 0, no flags): walking is
    /// [`PadInputs::rates`]; translate, rotate and single leg shape the sticks as the
    /// Commander's do ([`crate::sticks::Sticks::shape`], the Commander's default limits); in
    /// single-leg mode the triggers move the held foot up and down instead of the body.
    pub fn command(&self, m: &GamepadMapping, selection: &Selection) -> MotionCommand {
        let mut cmd = self.rates(m);
        if selection.control == Control::Walk {
            cmd.gait = selection.gait;
            return cmd;
        }
        let [forward, left, turn, _, _] = self.axes;
        let rise = cmd.height_rate_m_s / m.height_rate_m_s.max(f64::MIN_POSITIVE);
        let mut out = MotionCommand {
            height_rate_m_s: cmd.height_rate_m_s,
            ..MotionCommand::default()
        };
        if selection.control == Control::SingleLeg {
            out.height_rate_m_s = 0.0;
        }
        let sticks = Sticks {
            forward,
            left,
            turn,
            rise: rise.clamp(-1.0, 1.0),
        };
        selection.apply(&sticks, &MappingConfig::default().limits(), &mut out);
        out
    }
}

/// A command with `mode` and the sit flag, from `rates`.
pub fn with_mode(rates: MotionCommand, mode: u8, sit: bool) -> MotionCommand {
    MotionCommand {
        mode,
        flags: if sit { motion_flags::SIT } else { 0 },
        ..rates
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn axis(role: Role, min: i32, max: i32, invert: bool, dead_band: f64) -> ResolvedAxis {
        let spec = AxisSpec {
            code: Some(0),
            min,
            max,
            invert,
            dead_band,
            range: RangeFrom::File,
        };
        ResolvedAxis::resolve(role, &spec, &[])
    }

    /// Every value of the range, and past it: exactly 0 inside the dead band, never 0 outside
    /// it, never decreasing, ±1 exactly at the ends, the same on both sides of a stick.
    fn check_every_value(a: &ResolvedAxis) {
        let (lo, hi) = (i64::from(a.min), i64::from(a.max));
        let span = (hi - lo) as f64;
        let sign = if a.invert { -1.0 } else { 1.0 };
        let mut prev = f64::NEG_INFINITY;
        for v in lo..=hi {
            let y = a.normalise(v as i32);
            let x = if a.role.centred() {
                sign * (v as f64 - (lo + hi) as f64 / 2.0) / (span / 2.0)
            } else if a.invert {
                (hi - v) as f64 / span
            } else {
                (v - lo) as f64 / span
            };
            assert!((-1.0..=1.0).contains(&y), "{a:?} {v}: {y}");
            if x.abs() <= a.dead_band {
                assert_eq!(y, 0.0, "{a:?}: {v} is inside the dead band");
            } else {
                assert!(y != 0.0 && y.signum() == x.signum(), "{a:?}: {v} -> {y}");
                let want = x.signum() * (x.abs() - a.dead_band) / (1.0 - a.dead_band);
                assert!((y - want).abs() < 1e-9, "{a:?}: {v} -> {y}, want {want}");
            }
            // Monotonic in the raw value (decreasing when inverted).
            let rising = if a.role.centred() {
                sign * y
            } else if a.invert {
                -y
            } else {
                y
            };
            assert!(rising >= prev, "{a:?}: not monotonic at {v}");
            prev = rising;
        }
        let (at_lo, at_hi) = (a.normalise(a.min), a.normalise(a.max));
        if a.role.centred() {
            assert_eq!((at_lo, at_hi), (-sign, sign), "{a:?}");
        } else if a.invert {
            assert_eq!((at_lo, at_hi), (1.0, 0.0), "{a:?}");
        } else {
            assert_eq!((at_lo, at_hi), (0.0, 1.0), "{a:?}");
        }
        // Past the range: the ends.
        assert_eq!(a.normalise(i32::MIN), at_lo);
        assert_eq!(a.normalise(i32::MAX), at_hi);
        // Rest reads zero, given any dead band (a range with an even count of values has no
        // middle value: without a dead band its rest is half a unit off centre).
        if a.dead_band > 0.0 {
            assert_eq!(a.normalise(a.rest()), 0.0, "{a:?}: rest is zero");
        }
    }

    #[test]
    fn every_stick_value_from_min_to_max_scales_with_its_dead_band() {
        for (min, max) in [
            (-32768, 32767),
            (0, 255),
            (0, 65535),
            (-1, 1),
            (0, 1023),
            (-512, 511),
        ] {
            for invert in [false, true] {
                for db in [0.0, 0.15, 0.5, 0.9] {
                    check_every_value(&axis(Role::Forward, min, max, invert, db));
                }
            }
        }
    }

    #[test]
    fn every_trigger_value_from_rest_to_full_pull_scales_from_zero_to_one() {
        for (min, max) in [(0, 255), (0, 1023), (-32768, 32767), (0, 1)] {
            for invert in [false, true] {
                for db in [0.0, 0.1, 0.9] {
                    let a = axis(Role::Up, min, max, invert, db);
                    check_every_value(&a);
                    // Never negative: a trigger only raises (or only lowers).
                    for v in min..=max {
                        assert!(a.normalise(v) >= 0.0);
                    }
                }
            }
        }
    }

    /// The dead band's edges on the default Xbox stick: 15 % of 32767.5 is 4915.1 units from
    /// centre (-0.5): -4915 is inside, -4916 outside; 4914 inside, 4915 outside.
    #[test]
    fn the_default_stick_dead_band_edges_fall_where_the_arithmetic_says() {
        let m = GamepadMapping::default();
        let a = ResolvedAxis::resolve(Role::Forward, m.axis(Role::Forward), &[]);
        assert_eq!(a.source, RangeSource::FileFallback);
        assert_eq!(a.normalise(-4915), 0.0);
        assert!(a.normalise(-4916) > 0.0, "up is forward (inverted)");
        assert_eq!(a.normalise(4914), 0.0);
        assert!(a.normalise(4915) < 0.0);
        assert_eq!(a.normalise(-32768), 1.0);
        assert_eq!(a.normalise(32767), -1.0);
        // The trigger: 10 % of 255 is 25.5: 25 rests, 26 pulls.
        let t = ResolvedAxis::resolve(Role::Up, m.axis(Role::Up), &[]);
        assert_eq!(t.normalise(25), 0.0);
        assert!(t.normalise(26) > 0.0);
        assert_eq!(t.normalise(255), 1.0);
    }

    #[test]
    fn the_drivers_range_and_flat_are_used_unless_the_file_says_otherwise() {
        let m = GamepadMapping::default();
        let device = [
            AxisRange {
                code: 0x01,
                min: 0,
                max: 255,
                flat: 32, // hid-input's range / 16 ... here a quarter of the half range
            },
            AxisRange {
                code: 0x05,
                min: 0,
                max: 1023,
                flat: 0,
            },
        ];
        let f = ResolvedAxis::resolve(Role::Forward, m.axis(Role::Forward), &device);
        assert_eq!((f.min, f.max, f.source), (0, 255, RangeSource::Device));
        assert!(
            (f.dead_band - 32.0 / 127.5).abs() < 1e-12,
            "the larger rest zone"
        );
        let up = ResolvedAxis::resolve(Role::Up, m.axis(Role::Up), &device);
        assert_eq!((up.max, up.dead_band), (1023, 0.1));
        assert_eq!(up.normalise(1023), 1.0);
        // A degenerate range from the driver is not trusted.
        let broken = [AxisRange {
            code: 0x00,
            min: 5,
            max: 5,
            flat: 0,
        }];
        let l = ResolvedAxis::resolve(Role::Left, m.axis(Role::Left), &broken);
        assert_eq!(l.source, RangeSource::FileFallback);
        // range = "file" wins over the driver.
        let mut spec = *m.axis(Role::Forward);
        spec.range = RangeFrom::File;
        let f = ResolvedAxis::resolve(Role::Forward, &spec, &device);
        assert_eq!((f.min, f.max, f.source), (-32768, 32767, RangeSource::File));
        // An unmapped role is always 0.
        spec.code = None;
        let none = ResolvedAxis::resolve(Role::Forward, &spec, &device);
        assert_eq!(none.normalise(-32768), 0.0);
    }

    /// Both triggers on one axis (-32768 fully left, 32767 fully right): `up` on its upper half,
    /// `down` inverted on its lower half, both from the file's range.
    #[test]
    fn two_roles_share_one_axis_through_file_ranges() {
        let m = GamepadMapping::from_toml_str(
            "[axes.up]\ncode = \"ABS_Z\"\nmin = 0\nmax = 32767\nrange = \"file\"\ndead_band = 0\n\
             [axes.down]\ncode = \"ABS_Z\"\nmin = -32768\nmax = 0\ninvert = true\nrange = \"file\"\ndead_band = 0",
        )
        .expect("valid");
        let device = [AxisRange {
            code: 0x02,
            min: -32768,
            max: 32767,
            flat: 0,
        }];
        let up = ResolvedAxis::resolve(Role::Up, m.axis(Role::Up), &device);
        let down = ResolvedAxis::resolve(Role::Down, m.axis(Role::Down), &device);
        for v in -32768..=32767 {
            let (u, d) = (up.normalise(v), down.normalise(v));
            assert!(u == 0.0 || d == 0.0, "{v}: never both");
            assert_eq!(u > 0.0, v > 0, "{v}");
            assert_eq!(d > 0.0, v < 0, "{v}");
        }
        assert_eq!((up.normalise(32767), down.normalise(-32768)), (1.0, 1.0));
    }

    #[test]
    fn rates_are_limited_in_any_direction_and_height_is_the_pull_difference() {
        let m = GamepadMapping::default();
        let full = PadInputs {
            axes: [1.0, 1.0, -1.0, 1.0, 0.0],
            ..PadInputs::default()
        };
        let c = full.rates(&m);
        let speed = c.velocity_m_s[0].hypot(c.velocity_m_s[1]);
        assert!((speed - 0.1).abs() < 1e-12, "{speed}");
        assert!(c.velocity_m_s[0] > 0.0 && c.velocity_m_s[1] > 0.0);
        assert_eq!(c.yaw_rate_rad_s, -0.6);
        assert_eq!(c.height_rate_m_s, 0.02);
        assert!(full.walking() && full.active());
        let half = PadInputs {
            axes: [0.5, 0.0, 0.0, 0.25, 0.75],
            ..PadInputs::default()
        };
        let c = half.rates(&m);
        assert_eq!(c.velocity_m_s, [0.05, 0.0]);
        assert!((c.height_rate_m_s + 0.01).abs() < 1e-12);
        let buttons = PadInputs {
            up_held: true,
            ..PadInputs::default()
        };
        assert_eq!(buttons.rates(&m).height_rate_m_s, 0.02);
        assert!(!buttons.walking() && buttons.active());
        let both = PadInputs {
            up_held: true,
            down_held: true,
            ..PadInputs::default()
        };
        assert_eq!(both.rates(&m).height_rate_m_s, 0.0);
        assert!(!PadInputs::default().active());
        let c = with_mode(half.rates(&m), 6, true);
        assert_eq!((c.mode, c.flags), (6, motion_flags::SIT));
    }

    proptest::proptest! {
        /// Whatever the axes read, the command stays inside the mapping's limits.
        #[test]
        fn any_axis_values_give_rates_within_the_limits(
            v in proptest::collection::vec(proptest::prelude::any::<i32>(), 5),
            up in proptest::prelude::any::<bool>(),
            down in proptest::prelude::any::<bool>(),
        ) {
            let m = GamepadMapping::default();
            let mut inputs = PadInputs { up_held: up, down_held: down, ..PadInputs::default() };
            for role in Role::ALL {
                let a = ResolvedAxis::resolve(role, m.axis(role), &[]);
                inputs.axes[role.index()] = a.normalise(v[role.index()]);
            }
            let c = inputs.rates(&m);
            let speed = c.velocity_m_s[0].hypot(c.velocity_m_s[1]);
            proptest::prop_assert!(speed <= m.max_speed_m_s + 1e-12);
            proptest::prop_assert!(c.yaw_rate_rad_s.abs() <= m.max_yaw_rate_rad_s + 1e-12);
            proptest::prop_assert!(c.height_rate_m_s.abs() <= m.height_rate_m_s + 1e-12);
        }
    }

    #[test]
    fn the_file_overrides_what_it_names_and_refuses_what_is_wrong_by_key() {
        assert_eq!(
            GamepadMapping::from_toml_str("").expect("empty is the defaults"),
            GamepadMapping::default()
        );
        let m = GamepadMapping::from_toml_str(
            "stale_ms = 300\n[axes.forward]\ncode = \"ABS_HAT0Y\"\nmin = -1\nmax = 1\ndead_band = 0\n\
             [axes.yaw]\ncode = \"none\"\n[axes.up]\ncode = \"ABS_GAS\"\nrange = \"file\"\n\
             [buttons]\nBTN_TR2 = \"up\"\n0x2c0 = \"stop\"\n304 = \"balance-walk\"",
        )
        .expect("valid");
        assert_eq!(m.stale_ms, 300);
        let f = m.axis(Role::Forward);
        assert_eq!(
            (f.code, f.min, f.max, f.invert, f.dead_band),
            (Some(0x11), -1, 1, true, 0.0)
        );
        assert_eq!(m.axis(Role::Yaw).code, None);
        assert_eq!(
            m.axis(Role::Left).code,
            Some(0x00),
            "untouched roles keep the default"
        );
        assert_eq!(m.axis(Role::Up).range, RangeFrom::File);
        assert_eq!(m.action(0x139), Some(PadButton::Up));
        assert_eq!(m.action(0x2c0), Some(PadButton::Stop));
        assert_eq!(m.action(0x130), Some(PadButton::BalanceWalk));
        assert_eq!(
            m.action(0x131),
            None,
            "a [buttons] table replaces the defaults"
        );
        for (text, key) in [
            ("dead_band = 0.1", "dead_band"),
            ("stale_ms = 50", "stale_ms"),
            ("stale_ms = 60001", "stale_ms"),
            ("max_speed_m_s = 2.0", "max_speed_m_s"),
            ("height_rate_m_s = -0.1", "height_rate_m_s"),
            ("[axes.forward]\ncode = \"ABS_NOPE\"", "axes.forward.code"),
            ("[axes.left]\ncode = \"0x40\"", "axes.left.code"),
            ("[axes.yaw]\nmin = 10\nmax = 10", "axes.yaw.min"),
            ("[axes.down]\ndead_band = 0.95", "axes.down.dead_band"),
            ("[axes.up]\nrange = \"driver\"", "driver"),
            ("[axes.sideways]\ncode = \"ABS_X\"", "sideways"),
            ("[axes.up]\ncentre = 3", "centre"),
            ("[buttons]\nBTN_NOPE = \"sit\"", "buttons.BTN_NOPE"),
            ("[buttons]\nBTN_A = \"fly\"", "fly"),
            (
                "[buttons]\nBTN_A = \"sit\"\nBTN_SOUTH = \"stop\"",
                "mapped twice",
            ),
        ] {
            let e = GamepadMapping::from_toml_str(text)
                .expect_err(text)
                .to_string();
            assert!(e.contains(key), "{text}: {e}");
        }
        let e = GamepadMapping::load_or_default(Some(Path::new("/nonexistent/pad.toml")))
            .expect_err("missing");
        assert!(e.to_string().contains("/nonexistent/pad.toml"));
    }

    #[test]
    fn the_defaults_are_the_commanders_rates_on_an_xbox_layout() {
        let m = GamepadMapping::default();
        let c = MappingConfig::default();
        assert_eq!(
            (m.max_speed_m_s, m.max_yaw_rate_rad_s, m.height_rate_m_s),
            (c.max_speed_m_s, c.max_yaw_rate_rad_s, c.height_rate_m_s)
        );
        let d = m.describe();
        for part in [
            "forward ABS_Y (inverted)",
            "left ABS_X (inverted)",
            "yaw ABS_RX (inverted)",
            "up ABS_RZ",
            "down ABS_Z",
            "BTN_SOUTH control-mode",
            "BTN_NORTH next-gait",
            "BTN_WEST combined",
            "BTN_TL balance-stand",
            "BTN_TR balance-walk",
            "BTN_SELECT sit",
            "BTN_EAST stop",
        ] {
            assert!(d.contains(part), "{part}: {d}");
        }
    }
}
