//! Scenarios: timed motion commands and simulator events, read from a TOML file.
//!
//! One scenario file drives both the scripted remote (`hexapod-remote script FILE`, real time,
//! through the processes) and the in-process closed-loop harness (as fast as the CPU allows,
//! through the libraries), so both runs see exactly the same commands. This module is pure: time
//! comes in as seconds since the scenario's start; it has no clock and does no I/O except
//! [`Scenario::load`] reading the file.
//!
//! # Format
//!
//! ```toml
//! name = "demo"                      # required, shown in progress output and reports
//! description = "what it shows"      # optional
//!
//! # Segments play one after another; a segment lasts `duration_s` seconds and holds its command.
//! [[segment]]
//! label = "stand up"                 # optional, shown in progress output
//! duration_s = 2.0                   # required, > 0
//! velocity_m_s = [0.05, 0.0]         # body frame x forward, y left; default [0, 0]
//! yaw_rate_rad_s = 0.0               # positive turns left; default 0
//! height_rate_m_s = 0.0              # positive raises the body; default 0
//! mode = "combined"                  # a gait mode name (below); default "keep" (mode 0)
//! gait = "tripod"                    # "free", "tripod", "ripple", "wave"; default "keep"
//! body_offset_m = [0.02, 0.0]        # the body over its feet, absolute; default [0, 0]
//! body_rpy_deg = [0.0, 5.0, 0.0]     # the body's roll, pitch, yaw over its feet; default 0
//! single_leg = "LF"                  # hold this leg up (the body stands); default none
//! foot_offset_m = [0.02, 0.0, 0.01]  # the held foot, from just above its home; default 0
//! flags = ["stop"]                   # any of "stop", "sit"; default none
//!
//! # Events fire once, when the scenario's time passes `at_s`.
//! [[event]]
//! at_s = 50.0                        # required, 0 <= at_s <= the scenario's duration
//! kind = "floor-step"                # "floor-step", "floor-ramp", "reset" or "servo-fault"
//! roll_deg = 10.0                    # floor target, degrees; default 0 (floor events only)
//! pitch_deg = 0.0
//! yaw_deg = 0.0
//! duration_s = 2.0                   # required for "floor-ramp" (> 0), refused otherwise
//!
//! # A servo broken (or healed) in the sim, on both of its faces (sim-plant/src/fault.rs).
//! [[event]]
//! at_s = 5.0
//! kind = "servo-fault"
//! servo = 7                          # required: the Dynamixel ID (the robot description's)
//! fault = "silent"                   # required: "silent", "overload", "overheat" or "none" (heal)
//!
//! # Ground on the floor (sim-plant/src/terrain.rs): a feature beyond a line, or flat again.
//! [[event]]
//! at_s = 0.0
//! kind = "terrain"
//! terrain = "step"                   # required: "step", "ramp", "bumps" or "flat"
//! at_m = [0.35, 0.0]                 # a point of the line it starts at (floor x, y); default 0
//! heading_deg = 0.0                  # the direction it rises towards; default 0 (forward)
//! height_m = 0.03                    # step, ramp rise, bumps' amplitude (-0.1..=0.1; < 0: down)
//! length_m = 0.2                     # ramp length, bumps' cell (0.005..=2 m); ramp and bumps only
//! seed = 1                           # bumps only; default 0
//! ```
//!
//! Mode names: `keep` (0, the controller keeps its mode), `furthest-behind` (thesis mode 1),
//! `time-to-boundary` (thesis mode 2), `combined`, `balance-stand` (thesis mode 6),
//! `balance-walk`. Unknown keys, unknown names, non-finite or out-of-range numbers are refused
//! with a message that names the key (`segment[3].velocity_m_s`).
//!
//! # Time
//!
//! [`Scenario::command_at`] gives the command of the segment with `start <= t < end`; before 0 it is
//! the first segment's, and from the end on it is a stop (zero rates, flag STOP, the last segment's
//! mode), so a robot never keeps walking after a script. [`Scenario::events_between`] returns the
//! events with `t0 < at_s <= t1`: a player that starts with `t0 < 0` (e.g. `-1.0`) also fires events
//! at `at_s = 0`, and consecutive calls with the previous `t1` as the next `t0` fire every event
//! exactly once.

use std::path::Path;

use hexapod_types::robot::LEG_NAMES;
use hexapod_types::{
    GaitChoice, GaitMode, MotionCommand, SimControl, motion_flags, servo_fault, sim_command,
    terrain_kind,
};
use serde::Deserialize;

/// The largest speed a scenario may command, m/s: far beyond what a PhantomX walks (~0.1 m/s),
/// so only typos (a value in mm/s) are refused.
pub const MAX_SPEED_M_S: f64 = 1.0;
/// The largest yaw rate a scenario may command, rad/s.
pub const MAX_YAW_RATE_RAD_S: f64 = 5.0;
/// The largest body height rate a scenario may command, m/s.
pub const MAX_HEIGHT_RATE_M_S: f64 = 0.2;
/// The largest body offset a segment may ask for, metres per axis (the gait holds it to its own,
/// smaller limit; this refuses millimetres written as metres).
pub const MAX_BODY_OFFSET_M: f64 = 0.1;
/// The largest body angle a segment may ask for, degrees per axis (the gait's limit is smaller).
pub const MAX_BODY_ANGLE_DEG: f64 = 45.0;
/// The largest floor tilt an event may ask for, degrees.
pub const MAX_FLOOR_DEG: f64 = 45.0;

/// Why a scenario was refused.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("cannot read scenario `{path}`: {error}")]
    Io {
        /// The file.
        path: String,
        /// The OS error (shown in the message, so not also a `source`).
        error: std::io::Error,
    },
    /// The text is not valid TOML or does not have the scenario's shape (names the key).
    #[error("scenario is not valid: {0}")]
    Parse(String),
    /// A value is out of range or inconsistent.
    #[error("scenario key `{key}`: {problem}")]
    Invalid {
        /// The key, e.g. `segment[2].duration_s`.
        key: String,
        /// What is wrong and what is accepted.
        problem: String,
    },
}

fn invalid(key: impl Into<String>, problem: impl Into<String>) -> ScenarioError {
    ScenarioError::Invalid {
        key: key.into(),
        problem: problem.into(),
    }
}

/// A mode as written in a scenario file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ModeName {
    /// Mode 0: the controller keeps its current mode.
    #[default]
    Keep,
    /// [`GaitMode::FurthestBehind`].
    FurthestBehind,
    /// [`GaitMode::TimeToBoundary`].
    TimeToBoundary,
    /// [`GaitMode::Combined`].
    Combined,
    /// [`GaitMode::BalanceStand`].
    BalanceStand,
    /// [`GaitMode::BalanceWalk`].
    BalanceWalk,
}

impl ModeName {
    /// The wire value of [`MotionCommand::mode`].
    pub fn wire(self) -> u8 {
        match self {
            ModeName::Keep => 0,
            ModeName::FurthestBehind => GaitMode::FurthestBehind as u8,
            ModeName::TimeToBoundary => GaitMode::TimeToBoundary as u8,
            ModeName::Combined => GaitMode::Combined as u8,
            ModeName::BalanceStand => GaitMode::BalanceStand as u8,
            ModeName::BalanceWalk => GaitMode::BalanceWalk as u8,
        }
    }
}

/// A flag as written in a scenario file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FlagName {
    /// [`motion_flags::STOP`].
    Stop,
    /// [`motion_flags::SIT`].
    Sit,
}

impl FlagName {
    fn bit(self) -> u8 {
        match self {
            FlagName::Stop => motion_flags::STOP,
            FlagName::Sit => motion_flags::SIT,
        }
    }
}

/// The kind of a simulator event.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EventKind {
    /// [`sim_command::FLOOR_STEP`].
    FloorStep,
    /// [`sim_command::FLOOR_RAMP`].
    FloorRamp,
    /// [`sim_command::RESET`].
    Reset,
    /// [`sim_command::SERVO_FAULT`].
    ServoFault,
    /// [`sim_command::TERRAIN`].
    Terrain,
}

/// A ground feature as written in a scenario file (`terrain = "step"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TerrainName {
    /// [`terrain_kind::FLAT`].
    Flat,
    /// [`terrain_kind::STEP`].
    Step,
    /// [`terrain_kind::RAMP`].
    Ramp,
    /// [`terrain_kind::BUMPS`].
    Bumps,
}

impl TerrainName {
    /// The wire value of [`SimControl::terrain`].
    pub fn wire(self) -> u8 {
        match self {
            TerrainName::Flat => terrain_kind::FLAT,
            TerrainName::Step => terrain_kind::STEP,
            TerrainName::Ramp => terrain_kind::RAMP,
            TerrainName::Bumps => terrain_kind::BUMPS,
        }
    }
}

/// A servo fault as written in a scenario file (`fault = "silent"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FaultName {
    /// [`servo_fault::NONE`]: heal.
    None,
    /// [`servo_fault::SILENT`].
    Silent,
    /// [`servo_fault::OVERLOAD`].
    Overload,
    /// [`servo_fault::OVERHEAT`].
    Overheat,
}

impl FaultName {
    /// The wire value of [`SimControl::fault`].
    pub fn wire(self) -> u8 {
        match self {
            FaultName::None => servo_fault::NONE,
            FaultName::Silent => servo_fault::SILENT,
            FaultName::Overload => servo_fault::OVERLOAD,
            FaultName::Overheat => servo_fault::OVERHEAT,
        }
    }
}

/// The largest Dynamixel ID a servo can have (254 is the broadcast ID).
pub const MAX_SERVO_ID: i64 = 253;

/// One timed segment as written in the file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Segment {
    /// Shown in progress output.
    #[serde(default)]
    pub label: String,
    /// How long the segment lasts, seconds.
    pub duration_s: f64,
    /// Body velocity (x forward, y left), m/s.
    #[serde(default)]
    pub velocity_m_s: [f64; 2],
    /// Yaw rate, rad/s.
    #[serde(default)]
    pub yaw_rate_rad_s: f64,
    /// Height rate, m/s.
    #[serde(default)]
    pub height_rate_m_s: f64,
    /// The gait mode.
    #[serde(default)]
    pub mode: ModeName,
    /// The gait (how many legs swing together).
    #[serde(default)]
    pub gait: GaitName,
    /// The body's offset over its feet (x forward, y left), metres; absolute.
    #[serde(default)]
    pub body_offset_m: [f64; 2],
    /// The body's roll, pitch and yaw over its feet, degrees; absolute.
    #[serde(default)]
    pub body_rpy_deg: [f64; 3],
    /// Single-leg mode: the leg to hold up (`"LF"` .. `"RR"`), none to walk.
    #[serde(default)]
    pub single_leg: Option<String>,
    /// The held foot's offset from just above its default stance (x, y, z), metres.
    #[serde(default)]
    pub foot_offset_m: [f64; 3],
    /// Command flags.
    #[serde(default)]
    pub flags: Vec<FlagName>,
}

/// A gait as written in a scenario file (`gait = "tripod"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum GaitName {
    /// Gait 0: the controller keeps its current gait.
    #[default]
    Keep,
    /// [`GaitChoice::Free`].
    Free,
    /// [`GaitChoice::Tripod`].
    Tripod,
    /// [`GaitChoice::Ripple`].
    Ripple,
    /// [`GaitChoice::Wave`].
    Wave,
}

impl GaitName {
    /// The wire value of [`MotionCommand::gait`].
    pub fn wire(self) -> u8 {
        match self {
            GaitName::Keep => 0,
            GaitName::Free => GaitChoice::Free as u8,
            GaitName::Tripod => GaitChoice::Tripod as u8,
            GaitName::Ripple => GaitChoice::Ripple as u8,
            GaitName::Wave => GaitChoice::Wave as u8,
        }
    }
}

/// One simulator event as written in the file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Event {
    /// When it fires, seconds since the start.
    pub at_s: f64,
    /// What it does.
    pub kind: EventKind,
    /// Floor roll target, degrees.
    #[serde(default)]
    pub roll_deg: f64,
    /// Floor pitch target, degrees.
    #[serde(default)]
    pub pitch_deg: f64,
    /// Floor yaw target, degrees.
    #[serde(default)]
    pub yaw_deg: f64,
    /// Ramp duration (floor-ramp only), seconds.
    #[serde(default)]
    pub duration_s: Option<f64>,
    /// The servo's Dynamixel ID (servo-fault only); wider than `u8` so that a value out of range
    /// is refused by the validation, naming the key, rather than by the TOML reader.
    #[serde(default)]
    pub servo: Option<i64>,
    /// The fault (servo-fault only).
    #[serde(default)]
    pub fault: Option<FaultName>,
    /// The ground feature (terrain only).
    #[serde(default)]
    pub terrain: Option<TerrainName>,
    /// A point of the line the feature starts at, floor (x, y), metres (terrain only).
    #[serde(default)]
    pub at_m: Option<[f64; 2]>,
    /// The direction it rises towards, degrees (terrain only).
    #[serde(default)]
    pub heading_deg: Option<f64>,
    /// Its height, metres (terrain only).
    #[serde(default)]
    pub height_m: Option<f64>,
    /// Its length, metres (ramp and bumps only).
    #[serde(default)]
    pub length_m: Option<f64>,
    /// Which bumps (bumps only).
    #[serde(default)]
    pub seed: Option<u32>,
}

impl Event {
    /// The message this event becomes (header default).
    pub fn to_sim_control(&self) -> SimControl {
        let command = match self.kind {
            EventKind::FloorStep => sim_command::FLOOR_STEP,
            EventKind::FloorRamp => sim_command::FLOOR_RAMP,
            EventKind::Reset => sim_command::RESET,
            EventKind::ServoFault => sim_command::SERVO_FAULT,
            EventKind::Terrain => sim_command::TERRAIN,
        };
        SimControl {
            floor_rpy_rad: [
                self.roll_deg.to_radians(),
                self.pitch_deg.to_radians(),
                self.yaw_deg.to_radians(),
            ],
            duration_s: self.duration_s.unwrap_or(0.0),
            command,
            // validated: 1..=253 for a servo-fault, absent otherwise
            servo_id: self.servo.and_then(|id| u8::try_from(id).ok()).unwrap_or(0),
            fault: self.fault.map_or(servo_fault::NONE, FaultName::wire),
            terrain: self.terrain.map_or(terrain_kind::FLAT, TerrainName::wire),
            terrain_seed: self.seed.unwrap_or(0),
            terrain_at_m: self.at_m.unwrap_or([0.0; 2]),
            terrain_heading_rad: self.heading_deg.unwrap_or(0.0).to_radians(),
            terrain_height_m: self.height_m.unwrap_or(0.0),
            terrain_length_m: self.length_m.unwrap_or(0.0),
            ..SimControl::default()
        }
    }
}

/// One simulator event as a person reads it in progress output: `floor-step to roll 10.0,
/// pitch 0.0, yaw 0.0 deg`, `servo-fault: servo 7 silent`.
pub fn describe_sim_control(c: &SimControl) -> String {
    let [r, p, y] = c.floor_rpy_rad.map(f64::to_degrees);
    match c.command {
        sim_command::FLOOR_STEP => {
            format!("floor-step to roll {r:.1}, pitch {p:.1}, yaw {y:.1} deg")
        }
        sim_command::FLOOR_RAMP => format!(
            "floor-ramp to roll {r:.1}, pitch {p:.1}, yaw {y:.1} deg over {:.1} s",
            c.duration_s
        ),
        sim_command::RESET => "reset".to_string(),
        sim_command::SERVO_FAULT => match c.fault {
            servo_fault::NONE => format!("servo-fault: servo {} healed", c.servo_id),
            f => format!("servo-fault: servo {} {}", c.servo_id, servo_fault::name(f)),
        },
        sim_command::TERRAIN => match c.terrain {
            terrain_kind::FLAT => "terrain: flat".to_string(),
            k => format!(
                "terrain: {} of {:.3} m from ({:.2}, {:.2}) m towards {:.0} deg",
                terrain_kind::name(k),
                c.terrain_height_m,
                c.terrain_at_m[0],
                c.terrain_at_m[1],
                c.terrain_heading_rad.to_degrees()
            ),
        },
        other => format!("sim command {other} ({})", sim_command::name(other)),
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    name: String,
    #[serde(default)]
    description: String,
    #[serde(default)]
    segment: Vec<Segment>,
    #[serde(default)]
    event: Vec<Event>,
}

/// A validated scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// The scenario's name.
    pub name: String,
    /// What it shows.
    pub description: String,
    /// The segments in playing order.
    pub segments: Vec<Segment>,
    /// The events, sorted by time (stable: equal times keep the file's order).
    pub events: Vec<Event>,
    /// Segment start times, seconds; one more entry than segments (the last is the duration).
    starts_s: Vec<f64>,
}

impl Scenario {
    /// Reads, parses and validates a scenario file.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, ScenarioError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|error| ScenarioError::Io {
            path: path.display().to_string(),
            error,
        })?;
        Self::from_toml_str(&text)
    }

    /// Parses and validates a scenario from TOML text.
    pub fn from_toml_str(text: &str) -> Result<Self, ScenarioError> {
        let file: File = toml::from_str(text).map_err(|e| ScenarioError::Parse(e.to_string()))?;
        if file.name.trim().is_empty() {
            return Err(invalid("name", "must not be empty"));
        }
        if file.segment.is_empty() {
            return Err(invalid(
                "segment",
                "a scenario needs at least one [[segment]]",
            ));
        }
        let mut starts_s = Vec::with_capacity(file.segment.len() + 1);
        let mut t = 0.0;
        for (i, s) in file.segment.iter().enumerate() {
            validate_segment(i, s)?;
            starts_s.push(t);
            t += s.duration_s;
        }
        starts_s.push(t);
        let duration = t;
        for (i, e) in file.event.iter().enumerate() {
            validate_event(i, e, duration)?;
        }
        let mut events = file.event;
        events.sort_by(|a, b| a.at_s.total_cmp(&b.at_s));
        Ok(Self {
            name: file.name,
            description: file.description,
            segments: file.segment,
            events,
            starts_s,
        })
    }

    /// The total length, seconds (the sum of the segments' durations).
    pub fn duration_s(&self) -> f64 {
        self.starts_s.last().copied().unwrap_or(0.0)
    }

    /// The index of the segment playing at `t_s`, or `None` from the end on.
    pub fn segment_index_at(&self, t_s: f64) -> Option<usize> {
        if t_s.is_nan() || t_s >= self.duration_s() {
            return None;
        }
        // starts_s is sorted; the segment is the last one starting at or before t.
        let i = self.starts_s.partition_point(|s| *s <= t_s);
        Some(
            i.saturating_sub(1)
                .min(self.segments.len().saturating_sub(1)),
        )
    }

    /// The start time of segment `i`, seconds.
    pub fn segment_start_s(&self, i: usize) -> Option<f64> {
        if i < self.segments.len() {
            self.starts_s.get(i).copied()
        } else {
            None
        }
    }

    /// The command in force at `t_s` (header default); a stop from the end on.
    pub fn command_at(&self, t_s: f64) -> MotionCommand {
        match self.segment_index_at(t_s) {
            Some(i) => segment_command(&self.segments[i]),
            None => {
                let mut stop = MotionCommand::stop();
                stop.mode = self.segments.last().map_or(0, |s| s.mode.wire());
                stop
            }
        }
    }

    /// The events with `t0_s < at_s <= t1_s`, in time order, as simulator commands.
    pub fn events_between(&self, t0_s: f64, t1_s: f64) -> Vec<SimControl> {
        self.events
            .iter()
            .filter(|e| e.at_s > t0_s && e.at_s <= t1_s)
            .map(Event::to_sim_control)
            .collect()
    }
}

/// What the player does at one tick.
#[derive(Debug, Clone, PartialEq)]
pub struct PlayerTick {
    /// The command to publish now, if one is due (on change, or the repeat period passed).
    pub command: Option<MotionCommand>,
    /// Simulator events that became due since the last tick.
    pub events: Vec<SimControl>,
    /// The index of a segment that started since the last tick (for progress output).
    pub entered_segment: Option<usize>,
    /// True from the scenario's end on.
    pub finished: bool,
}

/// Plays a scenario against a clock the caller owns: call [`Player::tick`] with the time since
/// the start; it says what to publish. The same player drives the real-time `script` subcommand
/// and any test that steps time by hand.
#[derive(Debug, Clone)]
pub struct Player {
    scenario: Scenario,
    gate: crate::gate::CommandGate,
    last_t_s: f64,
    segment: Option<usize>,
}

impl Player {
    /// A player that repeats unchanged commands every `repeat_period_s` (0.05 for 20 Hz).
    pub fn new(scenario: Scenario, repeat_period_s: f64) -> Self {
        let period_ns = (repeat_period_s.max(0.001) * 1e9) as u64;
        Self {
            scenario,
            gate: crate::gate::CommandGate::new(period_ns),
            last_t_s: -1.0,
            segment: None,
        }
    }

    /// The scenario being played.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// One tick at `t_s` seconds since the start (monotonic: a smaller `t_s` than before is
    /// treated as the previous time).
    pub fn tick(&mut self, t_s: f64) -> PlayerTick {
        let t = if t_s.is_finite() {
            t_s.max(self.last_t_s)
        } else {
            self.last_t_s
        };
        let events = self.scenario.events_between(self.last_t_s, t);
        self.last_t_s = t;
        let cmd = self.scenario.command_at(t);
        let now_ns = (t.max(0.0) * 1e9) as u64;
        let command = self.gate.due(&cmd, now_ns).then_some(cmd);
        let seg = self.scenario.segment_index_at(t);
        let entered_segment = match seg {
            Some(i) if self.segment != Some(i) => Some(i),
            _ => None,
        };
        self.segment = seg;
        PlayerTick {
            command,
            events,
            entered_segment,
            finished: seg.is_none(),
        }
    }
}

fn segment_command(s: &Segment) -> MotionCommand {
    MotionCommand {
        velocity_m_s: s.velocity_m_s,
        yaw_rate_rad_s: s.yaw_rate_rad_s,
        height_rate_m_s: s.height_rate_m_s,
        body_offset_m: s.body_offset_m,
        body_rpy_rad: s.body_rpy_deg.map(f64::to_radians),
        foot_offset_m: s.foot_offset_m,
        single_leg: s
            .single_leg
            .as_deref()
            .and_then(|n| LEG_NAMES.iter().position(|l| *l == n))
            .map_or(0, |i| i as u8 + 1),
        mode: s.mode.wire(),
        gait: s.gait.wire(),
        flags: s.flags.iter().fold(0, |acc, f| acc | f.bit()),
        ..MotionCommand::default()
    }
}

fn check_range(key: String, v: f64, lo: f64, hi: f64, unit: &str) -> Result<(), ScenarioError> {
    if !v.is_finite() || v < lo || v > hi {
        return Err(invalid(
            key,
            format!("{v} is outside {lo}..={hi} {unit} (or not a finite number)"),
        ));
    }
    Ok(())
}

fn validate_segment(i: usize, s: &Segment) -> Result<(), ScenarioError> {
    let key = |k: &str| format!("segment[{i}].{k}");
    if !s.duration_s.is_finite() || s.duration_s <= 0.0 {
        return Err(invalid(
            key("duration_s"),
            format!("{} must be a positive number of seconds", s.duration_s),
        ));
    }
    let speed = s.velocity_m_s[0].hypot(s.velocity_m_s[1]);
    for (j, v) in s.velocity_m_s.iter().enumerate() {
        check_range(
            format!("segment[{i}].velocity_m_s[{j}]"),
            *v,
            -MAX_SPEED_M_S,
            MAX_SPEED_M_S,
            "m/s",
        )?;
    }
    if speed > MAX_SPEED_M_S {
        return Err(invalid(
            key("velocity_m_s"),
            format!("speed {speed:.3} m/s exceeds {MAX_SPEED_M_S} m/s (metres, not millimetres)"),
        ));
    }
    check_range(
        key("yaw_rate_rad_s"),
        s.yaw_rate_rad_s,
        -MAX_YAW_RATE_RAD_S,
        MAX_YAW_RATE_RAD_S,
        "rad/s",
    )?;
    check_range(
        key("height_rate_m_s"),
        s.height_rate_m_s,
        -MAX_HEIGHT_RATE_M_S,
        MAX_HEIGHT_RATE_M_S,
        "m/s",
    )?;
    for (j, v) in s.body_offset_m.iter().enumerate() {
        check_range(
            format!("segment[{i}].body_offset_m[{j}]"),
            *v,
            -MAX_BODY_OFFSET_M,
            MAX_BODY_OFFSET_M,
            "m (metres, not millimetres)",
        )?;
    }
    if let Some(name) = &s.single_leg
        && !LEG_NAMES.contains(&name.as_str())
    {
        return Err(invalid(
            key("single_leg"),
            format!("`{name}` is no leg (one of {})", LEG_NAMES.join(", ")),
        ));
    }
    for (j, v) in s.foot_offset_m.iter().enumerate() {
        check_range(
            format!("segment[{i}].foot_offset_m[{j}]"),
            *v,
            -MAX_BODY_OFFSET_M,
            MAX_BODY_OFFSET_M,
            "m (metres, not millimetres)",
        )?;
    }
    for (j, v) in s.body_rpy_deg.iter().enumerate() {
        check_range(
            format!("segment[{i}].body_rpy_deg[{j}]"),
            *v,
            -MAX_BODY_ANGLE_DEG,
            MAX_BODY_ANGLE_DEG,
            "degrees",
        )?;
    }
    Ok(())
}

fn validate_event(i: usize, e: &Event, duration_s: f64) -> Result<(), ScenarioError> {
    let key = |k: &str| format!("event[{i}].{k}");
    check_range(
        key("at_s"),
        e.at_s,
        0.0,
        duration_s,
        "s (the scenario's length)",
    )?;
    match e.kind {
        EventKind::FloorStep | EventKind::FloorRamp => {
            for (k, v) in [
                ("roll_deg", e.roll_deg),
                ("pitch_deg", e.pitch_deg),
                ("yaw_deg", e.yaw_deg),
            ] {
                check_range(key(k), v, -MAX_FLOOR_DEG, MAX_FLOOR_DEG, "degrees")?;
            }
        }
        EventKind::Reset | EventKind::ServoFault | EventKind::Terrain => {
            let why = match e.kind {
                EventKind::Reset => "a reset puts the floor level: give no angles",
                EventKind::Terrain => "terrain does not tilt the floor: give no angles",
                _ => "a servo-fault moves no floor: give no angles",
            };
            for (k, v) in [
                ("roll_deg", e.roll_deg),
                ("pitch_deg", e.pitch_deg),
                ("yaw_deg", e.yaw_deg),
            ] {
                if v != 0.0 {
                    return Err(invalid(key(k), why));
                }
            }
        }
    }
    match (e.kind, e.servo, e.fault) {
        (EventKind::ServoFault, Some(id), Some(_)) if (1..=MAX_SERVO_ID).contains(&id) => {}
        (EventKind::ServoFault, Some(id), Some(_)) => {
            return Err(invalid(
                key("servo"),
                format!(
                    "{id} is not a servo's Dynamixel ID (1..={MAX_SERVO_ID}; 1..=18 on the \
                     PhantomX)"
                ),
            ));
        }
        (EventKind::ServoFault, None, _) => {
            return Err(invalid(
                key("servo"),
                "a servo-fault needs the servo's Dynamixel ID, e.g. servo = 7",
            ));
        }
        (EventKind::ServoFault, Some(_), None) => {
            return Err(invalid(
                key("fault"),
                "a servo-fault needs fault = \"silent\", \"overload\", \"overheat\" or \"none\" \
                 (heal)",
            ));
        }
        (_, Some(_), _) => {
            return Err(invalid(key("servo"), "only a servo-fault names a servo"));
        }
        (_, None, Some(_)) => {
            return Err(invalid(key("fault"), "only a servo-fault has a fault"));
        }
        (_, None, None) => {}
    }
    validate_terrain(i, e)?;
    match (e.kind, e.duration_s) {
        (EventKind::FloorRamp, Some(d)) if d.is_finite() && d > 0.0 => Ok(()),
        (EventKind::FloorRamp, Some(d)) => Err(invalid(
            key("duration_s"),
            format!("{d} must be a positive number of seconds"),
        )),
        (EventKind::FloorRamp, None) => Err(invalid(
            key("duration_s"),
            "a floor-ramp needs the ramp's duration in seconds",
        )),
        (_, Some(_)) => Err(invalid(
            key("duration_s"),
            "only a floor-ramp has a duration",
        )),
        (_, None) => Ok(()),
    }
}

/// The terrain keys: all and only on a terrain event, each finite and in range, the length on
/// a ramp and on bumps only (and required there), the seed on bumps only.
fn validate_terrain(i: usize, e: &Event) -> Result<(), ScenarioError> {
    let key = |k: &str| format!("event[{i}].{k}");
    let given = [
        ("terrain", e.terrain.is_some()),
        ("at_m", e.at_m.is_some()),
        ("heading_deg", e.heading_deg.is_some()),
        ("height_m", e.height_m.is_some()),
        ("length_m", e.length_m.is_some()),
        ("seed", e.seed.is_some()),
    ];
    let Some(kind) = e.terrain.filter(|_| e.kind == EventKind::Terrain) else {
        if e.kind == EventKind::Terrain {
            return Err(invalid(
                key("terrain"),
                "a terrain event needs terrain = \"step\", \"ramp\", \"bumps\" or \"flat\"",
            ));
        }
        return match given.iter().find(|(_, g)| *g) {
            Some((k, _)) => Err(invalid(key(k), "only a terrain event has this key")),
            None => Ok(()),
        };
    };
    if kind == TerrainName::Flat {
        return match given[1..].iter().find(|(_, g)| *g) {
            Some((k, _)) => Err(invalid(key(k), "terrain = \"flat\" takes no other key")),
            None => Ok(()),
        };
    }
    for (k, v) in e.at_m.unwrap_or([0.0; 2]).iter().enumerate() {
        check_range(format!("{}[{k}]", key("at_m")), *v, -100.0, 100.0, "m")?;
    }
    check_range(
        key("heading_deg"),
        e.heading_deg.unwrap_or(0.0),
        -360.0,
        360.0,
        "degrees",
    )?;
    let height = e.height_m.ok_or_else(|| {
        invalid(
            key("height_m"),
            "a terrain feature needs its height in metres",
        )
    })?;
    check_range(key("height_m"), height, -MAX_TERRAIN_M, MAX_TERRAIN_M, "m")?;
    let lengthy = matches!(kind, TerrainName::Ramp | TerrainName::Bumps);
    match (lengthy, e.length_m) {
        (true, Some(l)) => check_range(key("length_m"), l, 0.005, 2.0, "m")?,
        (true, None) => {
            return Err(invalid(
                key("length_m"),
                "a ramp needs its length, bumps their cell, in metres",
            ));
        }
        (false, Some(_)) => return Err(invalid(key("length_m"), "a step has no length")),
        (false, None) => {}
    }
    if e.seed.is_some() && kind != TerrainName::Bumps {
        return Err(invalid(key("seed"), "only bumps have a seed"));
    }
    Ok(())
}

/// The highest (and deepest) ground feature a scenario may ask for, metres: past the legs' reach.
const MAX_TERRAIN_M: f64 = 0.1;

#[cfg(test)]
mod tests {
    use super::*;

    const SMALL: &str = r#"
        name = "t"
        [[segment]]
        duration_s = 1.0
        mode = "combined"
        [[segment]]
        duration_s = 2.0
        velocity_m_s = [0.05, -0.02]
        yaw_rate_rad_s = 0.3
        height_rate_m_s = 0.01
        flags = ["sit"]
        [[segment]]
        duration_s = 0.5
        mode = "balance-stand"
        [[event]]
        at_s = 2.0
        kind = "floor-ramp"
        roll_deg = 10.0
        duration_s = 1.5
        [[event]]
        at_s = 0.0
        kind = "reset"
    "#;

    #[test]
    fn segments_play_in_order_and_stop_at_the_end() {
        let s = Scenario::from_toml_str(SMALL).expect("valid");
        assert_eq!(s.duration_s(), 3.5);
        let c = s.command_at(0.5);
        assert_eq!((c.mode, c.flags, c.velocity_m_s), (3, 0, [0.0, 0.0]));
        let c = s.command_at(1.0);
        assert_eq!(c.velocity_m_s, [0.05, -0.02]);
        assert_eq!((c.yaw_rate_rad_s, c.height_rate_m_s), (0.3, 0.01));
        assert_eq!((c.mode, c.flags), (0, motion_flags::SIT));
        assert_eq!(s.command_at(2.999).velocity_m_s, [0.05, -0.02]);
        assert_eq!(s.command_at(3.0).mode, GaitMode::BalanceStand as u8);
        assert_eq!(s.command_at(-1.0).mode, 3, "before 0: the first segment");
        let end = s.command_at(3.5);
        assert_eq!(end.flags, motion_flags::STOP);
        assert_eq!(end.velocity_m_s, [0.0, 0.0]);
        assert_eq!(end.mode, 6);
        assert_eq!(s.command_at(f64::NAN).flags, motion_flags::STOP);
        assert_eq!(s.command_at(3.0).header, Default::default());
    }

    #[test]
    fn events_fire_once_in_half_open_windows() {
        let s = Scenario::from_toml_str(SMALL).expect("valid");
        // Sorted by time although the file lists the reset last.
        assert_eq!(s.events[0].kind, EventKind::Reset);
        assert!(
            s.events_between(0.0, 10.0).len() == 1,
            "at 0 is not after 0"
        );
        let first = s.events_between(-1.0, 0.0);
        assert_eq!(first.len(), 1);
        assert_eq!(first[0].command, sim_command::RESET);
        assert!(s.events_between(0.0, 1.99).is_empty());
        let ramp = s.events_between(1.99, 2.0);
        assert_eq!(ramp.len(), 1);
        assert_eq!(ramp[0].command, sim_command::FLOOR_RAMP);
        assert!((ramp[0].floor_rpy_rad[0] - 10f64.to_radians()).abs() < 1e-12);
        assert_eq!(ramp[0].duration_s, 1.5);
        assert!(s.events_between(2.0, 3.0).is_empty());
        // Stepping in small windows fires every event exactly once.
        let mut n = 0;
        let mut t0 = -1.0;
        for k in 0..=400 {
            let t1 = k as f64 * 0.01;
            n += s.events_between(t0, t1).len();
            t0 = t1;
        }
        assert_eq!(n, 2);
    }

    fn refused(text: &str) -> String {
        match Scenario::from_toml_str(text) {
            Ok(s) => panic!("accepted: {s:?}"),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn bad_files_are_refused_naming_the_key() {
        let seg = "name = \"x\"\n[[segment]]\nduration_s = 1.0\n";
        assert!(refused("name = \"x\"").contains("segment"));
        assert!(refused("[[segment]]\nduration_s = 1.0").contains("name"));
        assert!(
            refused("name = \"x\"\n[[segment]]\nduration_s = 0.0")
                .contains("segment[0].duration_s")
        );
        assert!(
            refused(&format!(
                "{seg}[[segment]]\nduration_s = 1\nvelocity_m_s = [50.0, 0.0]"
            ))
            .contains("segment[1].velocity_m_s[0]")
        );
        assert!(refused(&format!("{seg}speed = 3")).contains("speed"));
        assert!(refused(&format!("{seg}mode = \"run\"")).contains("run"));
        assert!(refused(&format!("{seg}flags = [\"jump\"]")).contains("jump"));
        assert!(refused(&format!("{seg}yaw_rate_rad_s = nan")).contains("yaw_rate_rad_s"));
        assert!(
            refused(&format!("{seg}[[event]]\nat_s = 5.0\nkind = \"reset\""))
                .contains("event[0].at_s")
        );
        assert!(
            refused(&format!(
                "{seg}[[event]]\nat_s = 0.5\nkind = \"floor-ramp\""
            ))
            .contains("event[0].duration_s")
        );
        assert!(
            refused(&format!(
                "{seg}[[event]]\nat_s = 0.5\nkind = \"floor-step\"\nroll_deg = 90"
            ))
            .contains("event[0].roll_deg")
        );
        assert!(refused(&format!("{seg}[[event]]\nat_s = 0.5\nkind = \"tilt\"")).contains("tilt"));
        assert!(refused("not toml [").contains("not valid"));
    }

    #[test]
    fn servo_fault_events_become_servo_fault_controls_for_the_id_and_fault() {
        let text = r#"
            name = "f"
            [[segment]]
            duration_s = 10.0
            [[event]]
            at_s = 1.0
            kind = "servo-fault"
            servo = 7
            fault = "silent"
            [[event]]
            at_s = 2.0
            kind = "servo-fault"
            servo = 18
            fault = "overload"
            [[event]]
            at_s = 3.0
            kind = "servo-fault"
            servo = 1
            fault = "overheat"
            [[event]]
            at_s = 4.0
            kind = "servo-fault"
            servo = 7
            fault = "none"
        "#;
        let s = Scenario::from_toml_str(text).expect("valid");
        let all = s.events_between(-1.0, 10.0);
        let got: Vec<_> = all
            .iter()
            .map(|c| (c.command, c.servo_id, c.fault))
            .collect();
        let f = sim_command::SERVO_FAULT;
        assert_eq!(
            got,
            [
                (f, 7, servo_fault::SILENT),
                (f, 18, servo_fault::OVERLOAD),
                (f, 1, servo_fault::OVERHEAT),
                (f, 7, servo_fault::NONE),
            ]
        );
        assert!(all.iter().all(|c| c.floor_rpy_rad == [0.0; 3]));
        assert_eq!(describe_sim_control(&all[0]), "servo-fault: servo 7 silent");
        assert_eq!(describe_sim_control(&all[3]), "servo-fault: servo 7 healed");
        // the other events carry no servo
        let small = Scenario::from_toml_str(SMALL).expect("valid");
        let ramp = small.events_between(1.99, 2.0);
        assert_eq!((ramp[0].servo_id, ramp[0].fault), (0, 0));
        assert_eq!(
            describe_sim_control(&ramp[0]),
            "floor-ramp to roll 10.0, pitch 0.0, yaw 0.0 deg over 1.5 s"
        );
    }

    #[test]
    fn terrain_events_become_the_plants_terrain_control() {
        let text = "name = \"x\"\n[[segment]]\nduration_s = 5.0\n\
            [[event]]\nat_s = 0.0\nkind = \"terrain\"\nterrain = \"step\"\nat_m = [0.35, -0.1]\n\
            heading_deg = 90.0\nheight_m = -0.03\n\
            [[event]]\nat_s = 1.0\nkind = \"terrain\"\nterrain = \"bumps\"\nheight_m = 0.02\n\
            length_m = 0.05\nseed = 9\n\
            [[event]]\nat_s = 2.0\nkind = \"terrain\"\nterrain = \"flat\"\n";
        let s = Scenario::from_toml_str(text).expect("valid");
        let c: Vec<SimControl> = s.events.iter().map(Event::to_sim_control).collect();
        assert!(c.iter().all(|c| c.command == sim_command::TERRAIN));
        assert_eq!(c[0].terrain, terrain_kind::STEP);
        assert_eq!(c[0].terrain_at_m, [0.35, -0.1]);
        assert!((c[0].terrain_heading_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert_eq!(c[0].terrain_height_m, -0.03);
        assert_eq!(
            (c[1].terrain, c[1].terrain_length_m, c[1].terrain_seed),
            (terrain_kind::BUMPS, 0.05, 9)
        );
        assert_eq!(c[2].terrain, terrain_kind::FLAT);
        assert_eq!(describe_sim_control(&c[2]), "terrain: flat");
        assert!(describe_sim_control(&c[0]).starts_with("terrain: step of -0.030 m"));
    }

    #[test]
    fn bad_terrain_events_are_refused_naming_the_key() {
        let seg = "name = \"x\"\n[[segment]]\nduration_s = 5.0\n[[event]]\nat_s = 1.0\n";
        let terrain = |rest: &str| refused(&format!("{seg}kind = \"terrain\"\n{rest}"));
        for (rest, key, says) in [
            ("height_m = 0.01", "event[0].terrain", "needs terrain"),
            ("terrain = \"step\"", "event[0].height_m", "its height"),
            (
                "terrain = \"step\"\nheight_m = 0.5",
                "event[0].height_m",
                "0.5",
            ),
            (
                "terrain = \"step\"\nheight_m = nan",
                "event[0].height_m",
                "NaN",
            ),
            (
                "terrain = \"ramp\"\nheight_m = 0.02",
                "event[0].length_m",
                "length",
            ),
            (
                "terrain = \"ramp\"\nheight_m = 0.02\nlength_m = 0.0",
                "event[0].length_m",
                "0",
            ),
            (
                "terrain = \"step\"\nheight_m = 0.02\nlength_m = 0.2",
                "event[0].length_m",
                "no length",
            ),
            (
                "terrain = \"step\"\nheight_m = 0.02\nseed = 3",
                "event[0].seed",
                "only bumps",
            ),
            (
                "terrain = \"flat\"\nheight_m = 0.02",
                "event[0].height_m",
                "no other key",
            ),
            (
                "terrain = \"step\"\nheight_m = 0.02\nat_m = [1e9, 0.0]",
                "event[0].at_m[0]",
                "1000000000",
            ),
            (
                "terrain = \"step\"\nheight_m = 0.02\nroll_deg = 3.0",
                "event[0].roll_deg",
                "does not tilt",
            ),
        ] {
            let e = terrain(rest);
            assert!(e.contains(key) && e.contains(says), "{rest}: {e}");
        }
        let e = terrain("terrain = \"cliff\"\nheight_m = 0.01");
        assert!(e.contains("cliff") && e.contains("bumps"), "{e}");
        let e = refused(&format!("{seg}kind = \"reset\"\nheight_m = 0.01"));
        assert!(
            e.contains("event[0].height_m") && e.contains("only a terrain"),
            "{e}"
        );
    }

    #[test]
    fn bad_servo_fault_events_are_refused_naming_the_key() {
        let seg = "name = \"x\"\n[[segment]]\nduration_s = 5.0\n[[event]]\nat_s = 1.0\n";
        let fault = |rest: &str| refused(&format!("{seg}kind = \"servo-fault\"\n{rest}"));
        for (rest, key, says) in [
            ("fault = \"silent\"", "event[0].servo", "Dynamixel ID"),
            (
                "servo = 0\nfault = \"silent\"",
                "event[0].servo",
                "0 is not",
            ),
            (
                "servo = 254\nfault = \"silent\"",
                "event[0].servo",
                "254 is not",
            ),
            (
                "servo = -3\nfault = \"none\"",
                "event[0].servo",
                "-3 is not",
            ),
            ("servo = 7", "event[0].fault", "\"overheat\""),
            (
                "servo = 7\nfault = \"silent\"\nroll_deg = 5.0",
                "event[0].roll_deg",
                "no floor",
            ),
            (
                "servo = 7\nfault = \"silent\"\nduration_s = 1.0",
                "event[0].duration_s",
                "only a floor-ramp",
            ),
        ] {
            let e = fault(rest);
            assert!(e.contains(key) && e.contains(says), "{rest}: {e}");
        }
        // an unknown fault name is refused by the reader, naming it and the names it knows
        let e = fault("servo = 7\nfault = \"broken\"");
        assert!(e.contains("broken") && e.contains("overheat"), "{e}");
        // a servo or a fault on another kind of event
        let e = refused(&format!("{seg}kind = \"floor-step\"\nservo = 7"));
        assert!(
            e.contains("event[0].servo") && e.contains("only a servo-fault"),
            "{e}"
        );
        let e = refused(&format!("{seg}kind = \"reset\"\nfault = \"silent\""));
        assert!(
            e.contains("event[0].fault") && e.contains("only a servo-fault"),
            "{e}"
        );
    }

    #[test]
    fn the_player_sends_changes_at_once_repeats_and_fires_events() {
        let s = Scenario::from_toml_str(SMALL).expect("valid");
        let mut p = Player::new(s, 0.05);
        let t0 = p.tick(0.0);
        assert_eq!(t0.command.map(|c| c.mode), Some(3));
        assert_eq!(t0.events.len(), 1, "the reset at 0 fires on the first tick");
        assert_eq!(t0.entered_segment, Some(0));
        assert!(p.tick(0.01).command.is_none());
        assert!(p.tick(0.05).command.is_some(), "repeat at 20 Hz");
        let t1 = p.tick(1.001);
        assert_eq!(t1.command.map(|c| c.velocity_m_s), Some([0.05, -0.02]));
        assert_eq!(t1.entered_segment, Some(1));
        assert!(p.tick(0.5).events.is_empty(), "time does not run back");
        assert_eq!(p.tick(2.0).events.len(), 1);
        let end = p.tick(3.6);
        assert!(end.finished);
        assert_eq!(end.command.map(|c| c.flags), Some(motion_flags::STOP));
    }

    proptest::proptest! {
        /// Arbitrary text is refused or accepted, never a panic; an accepted scenario answers
        /// every time with a finite command.
        #[test]
        fn arbitrary_text_never_panics(text in "[a-z_=\\[\\]\n\" .0-9-]{0,200}") {
            if let Ok(s) = Scenario::from_toml_str(&text) {
                for t in [-1.0, 0.0, s.duration_s() / 2.0, s.duration_s(), 1e9] {
                    let c = s.command_at(t);
                    proptest::prop_assert!(c.velocity_m_s.iter().all(|v| v.is_finite()));
                }
            }
        }
    }

    #[test]
    fn missing_file_names_the_path() {
        let e = Scenario::load("/nonexistent/x.toml").expect_err("no file");
        assert!(e.to_string().contains("/nonexistent/x.toml"));
    }

    fn scenarios_dir() -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../launch/scenarios")
    }

    #[test]
    fn the_shipped_scenarios_load() {
        let demo = Scenario::load(scenarios_dir().join("demo.toml")).expect("demo.toml");
        assert!(
            (50.0..=70.0).contains(&demo.duration_s()),
            "{}",
            demo.duration_s()
        );
        // The demo ends balancing on a floor tilted by 10 degrees.
        let last = demo.segments.last().expect("segments");
        assert!(
            demo.segments
                .iter()
                .any(|s| s.mode == ModeName::BalanceStand)
        );
        assert!(last.velocity_m_s == [0.0, 0.0]);
        let step = demo
            .events
            .iter()
            .find(|e| e.kind == EventKind::FloorStep)
            .expect("a floor step");
        assert!(step.roll_deg.hypot(step.pitch_deg) >= 9.9);
        let smoke = Scenario::load(scenarios_dir().join("smoke.toml")).expect("smoke.toml");
        assert!((4.0..=10.0).contains(&smoke.duration_s()));
        // Every file in the folder is a valid scenario.
        let mut n = 0;
        for entry in std::fs::read_dir(scenarios_dir()).expect("scenarios folder") {
            let path = entry.expect("entry").path();
            if path.extension().is_some_and(|e| e == "toml") {
                Scenario::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
                n += 1;
            }
        }
        assert!(n >= 5, "{n} scenarios");
        // servo-faults: one servo through each fault in turn, healed in between and at the end
        let f = Scenario::load(scenarios_dir().join("servo-faults.toml")).expect("servo-faults");
        assert!(
            (15.0..=30.0).contains(&f.duration_s()),
            "{}",
            f.duration_s()
        );
        let faults: Vec<_> = f
            .events
            .iter()
            .filter(|e| e.kind == EventKind::ServoFault)
            .map(|e| e.fault)
            .collect();
        for name in [FaultName::Silent, FaultName::Overload, FaultName::Overheat] {
            assert!(faults.contains(&Some(name)), "{name:?} in {faults:?}");
        }
        assert_eq!(
            faults.last(),
            Some(&Some(FaultName::None)),
            "healed at the end"
        );
        assert!(
            faults
                .windows(2)
                .all(|w| w[0] == Some(FaultName::None) || w[1] == Some(FaultName::None)),
            "a heal between faults: {faults:?}"
        );
    }
}
