//! From Commander frames to motion commands: stick mapping, buttons, and the link-loss watchdog.
//!
//! The mapping follows the thesis (section 3.9 and `reference/hardware.md`) and Phoenix: the two
//! top buttons (RT, LT) raise and lower the body while held; R1 cycles what the sticks do
//! ([`Control`], Phoenix's mode button): walk (left stick the body velocity in any direction,
//! right stick's horizontal axis the yaw rate), body translate, body rotate, single leg; R2 picks
//! the next gait (free, tripod, ripple, wave), or in single-leg mode the next leg; R3, L4 and L5
//! select the gait modes combined, balance-stand and balance-walk, L6 sits. Dead band,
//! full-scale stick value, limits and what each side button does come from a TOML file
//! ([`MappingConfig`]) with the PhantomX defaults built in.
//!
//! [`CommanderLink`] is the whole remote as a pure state machine: bytes and the time they arrived
//! in, [`RemoteFrame`] and [`MotionCommand`] out. With no valid frame for `link_timeout_ms`
//! (500 ms by default) the command becomes a stop (flag STOP, zero rates) and the frame's link
//! status LOST, so the robot never keeps walking on the last command it heard. Between decoder and
//! mapper, a [`FrameFilter`] keeps one false frame (one that passed the 8-bit checksum by chance)
//! from changing a button or making a stick jump.

use std::path::Path;

use hexapod_types::{GaitMode, MotionCommand, RemoteFrame, buttons, link, motion_flags};
use serde::Deserialize;

use crate::commander::{CommanderFrame, Decoder};
use crate::frame_filter::FrameFilter;
pub use crate::sticks::Control;
use crate::sticks::{Selection, StickLimits, Sticks};

/// Why a mapping configuration was refused.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read remote config `{path}`: {error}")]
    Io {
        /// The file.
        path: String,
        /// The OS error (shown in the message, so not also a `source`).
        error: std::io::Error,
    },
    /// Not valid TOML or an unknown key (the message names it).
    #[error("remote config is not valid: {0}")]
    Parse(String),
    /// A value is out of range.
    #[error("remote config key `{key}`: {problem}")]
    Invalid {
        /// The key.
        key: String,
        /// What is wrong.
        problem: String,
    },
}

/// What each of the six side buttons does when pressed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ButtonAction {
    /// Nothing.
    None,
    /// Select thesis mode 1.
    FurthestBehind,
    /// Select thesis mode 2.
    TimeToBoundary,
    /// Select the combined mode.
    Combined,
    /// Select balancing while standing (thesis mode 6).
    BalanceStand,
    /// Select balancing while walking.
    BalanceWalk,
    /// Toggle sitting down.
    Sit,
    /// Phoenix's mode button: cycle what the sticks do, walk, body translate, body rotate,
    /// single leg, walk again ([`Control`]).
    ControlMode,
    /// The next gait: free, tripod, ripple, wave, free again; in single-leg mode, the next leg
    /// (LF, LM, LR, RF, RM, RR).
    NextGait,
}

impl ButtonAction {
    fn mode(self) -> Option<u8> {
        let mode = match self {
            ButtonAction::FurthestBehind => GaitMode::FurthestBehind,
            ButtonAction::TimeToBoundary => GaitMode::TimeToBoundary,
            ButtonAction::Combined => GaitMode::Combined,
            ButtonAction::BalanceStand => GaitMode::BalanceStand,
            ButtonAction::BalanceWalk => GaitMode::BalanceWalk,
            ButtonAction::None
            | ButtonAction::Sit
            | ButtonAction::ControlMode
            | ButtonAction::NextGait => return None,
        };
        Some(mode as u8)
    }
}

/// The six side buttons' actions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ButtonMap {
    /// Right button 1.
    pub r1: ButtonAction,
    /// Right button 2.
    pub r2: ButtonAction,
    /// Right button 3.
    pub r3: ButtonAction,
    /// Left button 4.
    pub l4: ButtonAction,
    /// Left button 5.
    pub l5: ButtonAction,
    /// Left button 6.
    pub l6: ButtonAction,
}

impl Default for ButtonMap {
    fn default() -> Self {
        // Phoenix's layout for a PhantomX owner's thumbs: the mode and gait buttons on the
        // right; the thesis's modes 1 and 2 stay one line of config away
        Self {
            r1: ButtonAction::ControlMode,
            r2: ButtonAction::NextGait,
            r3: ButtonAction::Combined,
            l4: ButtonAction::BalanceStand,
            l5: ButtonAction::BalanceWalk,
            l6: ButtonAction::Sit,
        }
    }
}

/// How sticks and buttons become a motion command.
///
/// ```toml
/// dead_band = 8                 # stick units (the remote sends about -102..102)
/// full_scale = 100              # stick value that commands the full rate
/// max_speed_m_s = 0.1           # body speed at full left stick
/// max_yaw_rate_rad_s = 0.6      # yaw rate at full right stick
/// height_rate_m_s = 0.02        # while RT / LT is held (thesis: 20 mm/s)
/// body_offset_m = 0.04          # body shift at full left stick (translate)
/// body_tilt_deg = 10.0          # body roll and pitch at full left stick (rotate)
/// body_yaw_deg = 15.0           # body yaw at full right stick (translate, rotate)
/// foot_offset_m = 0.05          # the held foot's reach at full stick (single leg)
/// link_timeout_ms = 500         # no valid frame for this long: stop
/// [buttons]
/// r1 = "control-mode"           # none, control-mode, next-gait, furthest-behind,
/// r2 = "next-gait"              # time-to-boundary, combined, balance-stand,
/// r3 = "combined"               # balance-walk, sit
/// l4 = "balance-stand"
/// l5 = "balance-walk"
/// l6 = "sit"
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MappingConfig {
    /// Stick values within this of centre count as centre.
    pub dead_band: u8,
    /// The stick value (after the dead band's start) that commands the full rate.
    pub full_scale: u8,
    /// Body speed at full left stick, m/s.
    pub max_speed_m_s: f64,
    /// Yaw rate at full right stick, rad/s.
    pub max_yaw_rate_rad_s: f64,
    /// Height rate while RT or LT is held, m/s.
    pub height_rate_m_s: f64,
    /// Body offset at full left stick in translate mode, metres.
    pub body_offset_m: f64,
    /// Body roll and pitch at full left stick in rotate mode, degrees.
    pub body_tilt_deg: f64,
    /// Body yaw at full right stick in translate and rotate modes, degrees.
    pub body_yaw_deg: f64,
    /// The held foot's offset at full stick in single-leg mode, metres.
    pub foot_offset_m: f64,
    /// Link-loss timeout, milliseconds.
    pub link_timeout_ms: u32,
    /// Side buttons.
    pub buttons: ButtonMap,
}

impl Default for MappingConfig {
    fn default() -> Self {
        Self {
            dead_band: 8,
            full_scale: 100,
            max_speed_m_s: 0.1,
            max_yaw_rate_rad_s: 0.6,
            height_rate_m_s: 0.02,
            // the gait's own limits (40 mm, 15 and 20 degrees, 50 mm) or a little inside; the
            // legs' reach may stop the body sooner, which the gait does on its own
            body_offset_m: 0.04,
            body_tilt_deg: 10.0,
            body_yaw_deg: 15.0,
            foot_offset_m: 0.05,
            link_timeout_ms: 500,
            buttons: ButtonMap::default(),
        }
    }
}

impl MappingConfig {
    /// Parses and validates a configuration; missing keys keep the PhantomX defaults.
    pub fn from_toml_str(text: &str) -> Result<Self, ConfigError> {
        let c: MappingConfig =
            toml::from_str(text).map_err(|e| ConfigError::Parse(e.to_string()))?;
        c.validate()?;
        Ok(c)
    }

    /// Reads a configuration file, or the defaults when `path` is `None`.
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
        let bad = |key: &str, problem: String| ConfigError::Invalid {
            key: key.into(),
            problem,
        };
        if self.full_scale <= self.dead_band || self.full_scale > 127 {
            return Err(bad(
                "full_scale",
                format!(
                    "{} must be above dead_band ({}) and at most 127",
                    self.full_scale, self.dead_band
                ),
            ));
        }
        for (key, v, hi) in [
            ("max_speed_m_s", self.max_speed_m_s, 1.0),
            ("max_yaw_rate_rad_s", self.max_yaw_rate_rad_s, 5.0),
            ("height_rate_m_s", self.height_rate_m_s, 0.2),
            ("body_offset_m", self.body_offset_m, 0.1),
            ("body_tilt_deg", self.body_tilt_deg, 30.0),
            ("body_yaw_deg", self.body_yaw_deg, 45.0),
            ("foot_offset_m", self.foot_offset_m, 0.1),
        ] {
            if !v.is_finite() || v < 0.0 || v > hi {
                return Err(bad(key, format!("{v} is outside 0..={hi}")));
            }
        }
        if !(50..=10_000).contains(&self.link_timeout_ms) {
            return Err(bad(
                "link_timeout_ms",
                format!("{} is outside 50..=10000", self.link_timeout_ms),
            ));
        }
        Ok(())
    }

    /// What full sticks command in each [`Control`] mode.
    pub fn limits(&self) -> StickLimits {
        StickLimits {
            max_speed_m_s: self.max_speed_m_s,
            max_yaw_rate_rad_s: self.max_yaw_rate_rad_s,
            body_offset_m: self.body_offset_m,
            body_tilt_rad: self.body_tilt_deg.to_radians(),
            body_yaw_rad: self.body_yaw_deg.to_radians(),
            foot_offset_m: self.foot_offset_m,
        }
    }

    /// A stick value scaled to -1..1 with the dead band removed.
    pub fn axis(&self, v: i8) -> f64 {
        crate::sticks::dead_band(
            f64::from(v),
            f64::from(self.dead_band),
            f64::from(self.full_scale),
        )
    }
}

/// Sticks and buttons to commands; remembers the selected mode, gait, control mode, leg and
/// the sit toggle.
#[derive(Debug, Clone)]
pub struct Mapper {
    config: MappingConfig,
    mode: u8,
    sit: bool,
    last_buttons: u8,
    selection: Selection,
}

impl Mapper {
    /// A mapper that keeps the controller's mode until a mode button is pressed.
    pub fn new(config: MappingConfig) -> Self {
        Self {
            config,
            mode: 0,
            sit: false,
            last_buttons: 0,
            selection: Selection::default(),
        }
    }

    /// What the sticks do now.
    pub fn control(&self) -> Control {
        self.selection.control
    }

    /// The configuration in use.
    pub fn config(&self) -> &MappingConfig {
        &self.config
    }

    /// The command for one frame (header default). Mode and sit change on a press, not while held.
    pub fn map(&mut self, f: &CommanderFrame) -> MotionCommand {
        let c = &self.config;
        let pressed = f.buttons() & !self.last_buttons;
        self.last_buttons = f.buttons();
        let side = [
            (buttons::R1, c.buttons.r1),
            (buttons::R2, c.buttons.r2),
            (buttons::R3, c.buttons.r3),
            (buttons::L4, c.buttons.l4),
            (buttons::L5, c.buttons.l5),
            (buttons::L6, c.buttons.l6),
        ];
        for (bit, action) in side {
            if pressed & bit == 0 {
                continue;
            }
            if let Some(m) = action.mode() {
                self.mode = m;
                self.sit = false;
            }
            match action {
                ButtonAction::Sit => self.sit = !self.sit,
                ButtonAction::ControlMode => {
                    self.selection.cycle_control();
                }
                ButtonAction::NextGait => {
                    self.selection.next_gait_or_leg();
                }
                _ => {}
            }
        }
        let up = f.buttons() & buttons::RT != 0;
        let down = f.buttons() & buttons::LT != 0;
        let height = match (up, down) {
            (true, false) => c.height_rate_m_s,
            (false, true) => -c.height_rate_m_s,
            _ => 0.0,
        };
        let mut cmd = MotionCommand {
            height_rate_m_s: height,
            mode: self.mode,
            flags: if self.sit { motion_flags::SIT } else { 0 },
            ..MotionCommand::default()
        };
        // Stick up is forward (+x), stick right is -y (y is left) and a right turn (-yaw).
        let sticks = Sticks {
            forward: c.axis(f.left_v()),
            left: -c.axis(f.left_h()),
            turn: -c.axis(f.right_h()),
            rise: c.axis(f.right_v()),
        };
        self.selection.apply(&sticks, &c.limits(), &mut cmd);
        cmd
    }

    /// The stop command: zero rates, flag STOP, the selected mode kept.
    pub fn stop(&self) -> MotionCommand {
        let mut stop = MotionCommand::stop();
        stop.mode = self.mode;
        stop.gait = self.selection.gait;
        stop
    }

    /// Forgets the held buttons (after a link loss, a button still held counts as a new press).
    pub fn release_all(&mut self) {
        self.last_buttons = 0;
    }
}

/// The state of the remote after the latest input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkState {
    /// The latest raw frame with counters and link status (header default; `origin_ns` left 0).
    /// Raw, as received: the log shows what the remote sent, the command what was made of it.
    pub frame: RemoteFrame,
    /// The command in force (header default).
    pub command: MotionCommand,
    /// Arrival time of the latest valid frame (ns), the origin to carry; 0 if none yet.
    pub last_frame_ns: u64,
}

/// The whole Commander remote: decoder, frame filter, mapper and link watchdog.
#[derive(Debug, Clone)]
pub struct CommanderLink {
    decoder: Decoder,
    filter: FrameFilter,
    mapper: Mapper,
    timeout_ns: u64,
    last_frame: Option<CommanderFrame>,
    last_frame_ns: u64,
    command: MotionCommand,
    link: u8,
}

impl CommanderLink {
    /// A link that has not heard a frame yet (status WAITING, command stop).
    pub fn new(config: MappingConfig) -> Self {
        Self::with_filter(config, FrameFilter::new())
    }

    /// As [`CommanderLink::new`] with the given frame filter ([`FrameFilter::passthrough`] gives
    /// the behaviour before the filter, for measuring it).
    pub fn with_filter(config: MappingConfig, filter: FrameFilter) -> Self {
        let mapper = Mapper::new(config);
        Self {
            decoder: Decoder::new(),
            filter,
            command: mapper.stop(),
            timeout_ns: u64::from(config.link_timeout_ms) * 1_000_000,
            mapper,
            last_frame: None,
            last_frame_ns: 0,
            link: link::WAITING,
        }
    }

    /// Bytes that arrived at `now_ns`; returns how many valid frames they completed.
    pub fn feed(&mut self, bytes: &[u8], now_ns: u64) -> usize {
        let mut frames = Vec::new();
        self.decoder.feed(bytes, |f| frames.push(f));
        for f in &frames {
            if self.link != link::OK {
                self.mapper.release_all();
                self.filter.reset();
            }
            let filtered = self.filter.filter(f);
            self.command = self.mapper.map(&filtered);
            self.last_frame = Some(*f);
            self.last_frame_ns = now_ns;
            self.link = link::OK;
        }
        frames.len()
    }

    /// Checks the watchdog at `now_ns` and returns the state.
    pub fn poll(&mut self, now_ns: u64) -> LinkState {
        if self.link == link::OK && now_ns.saturating_sub(self.last_frame_ns) > self.timeout_ns {
            self.link = link::LOST;
            self.command = self.mapper.stop();
        }
        self.state()
    }

    /// What the sticks do now ([`Mapper::control`]).
    pub fn control(&self) -> Control {
        self.mapper.control()
    }

    /// The port itself is gone: stop now rather than after the timeout.
    pub fn port_lost(&mut self) {
        if self.link != link::LOST {
            self.link = link::LOST;
            self.command = self.mapper.stop();
        }
    }

    /// The state without checking the watchdog.
    pub fn state(&self) -> LinkState {
        let stats = self.decoder.stats();
        let mut frame = RemoteFrame {
            frames_ok: stats.frames_ok,
            frames_bad: stats.frames_bad,
            bytes_skipped: stats.bytes_skipped,
            link: self.link,
            ..RemoteFrame::default()
        };
        // After a loss the frame keeps the last values heard, marked LOST, for the log.
        if let Some(f) = self.last_frame {
            frame.right_v = f.right_v();
            frame.right_h = f.right_h();
            frame.left_v = f.left_v();
            frame.left_h = f.left_h();
            frame.buttons = f.buttons();
            frame.ext = f.ext();
        }
        LinkState {
            frame,
            command: self.command,
            last_frame_ns: self.last_frame_ns,
        }
    }

    /// The link status (see `hexapod_types::link`).
    pub fn link(&self) -> u8 {
        self.link
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hexapod_types::GaitChoice;
    use hexapod_types::GaitMode;

    const MS: u64 = 1_000_000;

    #[test]
    fn sticks_map_to_velocity_and_yaw_with_dead_band_and_limits() {
        let mut m = Mapper::new(MappingConfig::default());
        // Inside the dead band: nothing moves.
        let c = m.map(&CommanderFrame::new(5, -8, 7, -3, 0, 0));
        assert_eq!(c.velocity_m_s, [0.0, 0.0]);
        assert_eq!(c.yaw_rate_rad_s, 0.0);
        // Full left stick up: full speed forward; right: -y.
        let c = m.map(&CommanderFrame::new(0, 0, 100, 0, 0, 0));
        assert!((c.velocity_m_s[0] - 0.1).abs() < 1e-12 && c.velocity_m_s[1] == 0.0);
        let c = m.map(&CommanderFrame::new(0, 0, 0, 100, 0, 0));
        assert!((c.velocity_m_s[1] + 0.1).abs() < 1e-12);
        // Diagonal at full deflection is limited to the max speed, not 1.41 times it.
        let c = m.map(&CommanderFrame::new(0, 0, 127, -128, 0, 0));
        let speed = c.velocity_m_s[0].hypot(c.velocity_m_s[1]);
        assert!((speed - 0.1).abs() < 1e-9, "{speed}");
        assert!(c.velocity_m_s[0] > 0.0 && c.velocity_m_s[1] > 0.0);
        // Right stick right: turn right (negative yaw), limited.
        let c = m.map(&CommanderFrame::new(0, 127, 0, 0, 0, 0));
        assert!((c.yaw_rate_rad_s + 0.6).abs() < 1e-12);
        // Half way past the dead band: half the rate.
        let c = m.map(&CommanderFrame::new(0, -54, 0, 0, 0, 0));
        assert!(
            (c.yaw_rate_rad_s - 0.3).abs() < 1e-9,
            "{}",
            c.yaw_rate_rad_s
        );
    }

    #[test]
    fn top_buttons_move_the_body_and_side_buttons_select_modes() {
        let mut m = Mapper::new(MappingConfig::default());
        let c = m.map(&CommanderFrame::new(0, 0, 0, 0, buttons::RT, 0));
        assert_eq!(c.height_rate_m_s, 0.02);
        let c = m.map(&CommanderFrame::new(0, 0, 0, 0, buttons::LT, 0));
        assert_eq!(c.height_rate_m_s, -0.02);
        let c = m.map(&CommanderFrame::new(
            0,
            0,
            0,
            0,
            buttons::LT | buttons::RT,
            0,
        ));
        assert_eq!(c.height_rate_m_s, 0.0);
        assert_eq!(c.mode, 0, "no mode button yet: keep");
        let c = m.map(&CommanderFrame::new(0, 0, 0, 0, buttons::L4, 0));
        assert_eq!(c.mode, GaitMode::BalanceStand as u8);
        // The mode stays after release.
        let c = m.map(&CommanderFrame::new(0, 0, 0, 0, 0, 0));
        assert_eq!(c.mode, 6);
        let c = m.map(&CommanderFrame::new(0, 0, 0, 0, buttons::R3, 0));
        assert_eq!(c.mode, GaitMode::Combined as u8);
        // Sit toggles on the press, not while held.
        let c = m.map(&CommanderFrame::new(0, 0, 0, 0, buttons::L6, 0));
        assert_eq!(c.flags, motion_flags::SIT);
        let c = m.map(&CommanderFrame::new(0, 0, 0, 0, buttons::L6, 0));
        assert_eq!(c.flags, motion_flags::SIT);
        m.map(&CommanderFrame::new(0, 0, 0, 0, 0, 0));
        let c = m.map(&CommanderFrame::new(0, 0, 0, 0, buttons::L6, 0));
        assert_eq!(c.flags, 0);
    }

    #[test]
    fn silence_brings_the_stop_and_a_frame_brings_the_link_back() {
        let mut l = CommanderLink::new(MappingConfig::default());
        let s = l.poll(0);
        assert_eq!(s.frame.link, link::WAITING);
        assert_eq!(s.command.flags, motion_flags::STOP);
        let walk = CommanderFrame::new(0, 0, 100, 0, buttons::R3, 0);
        // Three frames: the frame filter takes the mode on the second, full stick on the third.
        let three: Vec<u8> = [walk.raw; 3].concat();
        assert_eq!(l.feed(&three, 10 * MS), 3);
        let s = l.poll(10 * MS);
        assert_eq!(s.frame.link, link::OK);
        assert!(s.command.velocity_m_s[0] > 0.09);
        assert_eq!(s.command.mode, 3);
        assert_eq!(s.frame.frames_ok, 3);
        assert_eq!(s.last_frame_ns, 10 * MS);
        // Garbage does not keep the link alive.
        l.feed(&[0x00, 0x12, 0x34], 300 * MS);
        assert_eq!(l.poll(510 * MS).frame.link, link::OK, "500 ms not yet over");
        let s = l.poll(511 * MS);
        assert_eq!(s.frame.link, link::LOST);
        assert_eq!(s.command.flags, motion_flags::STOP);
        assert_eq!(s.command.velocity_m_s, [0.0, 0.0]);
        assert_eq!(s.command.mode, 3, "the selected mode survives the loss");
        assert_eq!(s.frame.left_v, 100, "the last values heard stay in the log");
        l.feed(&walk.raw, 600 * MS);
        let s = l.poll(600 * MS);
        assert_eq!(s.frame.link, link::OK);
        assert_eq!(s.command.flags, 0);
        // A vanished port stops at once, without waiting for the timeout.
        l.port_lost();
        let s = l.poll(601 * MS);
        assert_eq!(
            (s.frame.link, s.command.flags),
            (link::LOST, motion_flags::STOP)
        );
    }

    #[test]
    fn through_the_link_a_press_counts_on_its_second_frame_and_a_lone_frame_changes_nothing() {
        let mut l = CommanderLink::new(MappingConfig::default());
        let idle = CommanderFrame::new(0, 0, 0, 0, 0, 0);
        let r3 = CommanderFrame::new(0, 0, 0, 0, buttons::R3, 0);
        l.feed(&idle.raw, 0);
        l.feed(&r3.raw, 33 * MS);
        assert_eq!(l.poll(33 * MS).command.mode, 0, "first frame of the press");
        l.feed(&r3.raw, 66 * MS);
        assert_eq!(l.poll(66 * MS).command.mode, 3, "second frame: taken");
        for k in 3..6 {
            l.feed(&idle.raw, k * 33 * MS);
        }
        // One false frame (valid checksum) pressing sit and a mode, sticks at the stops.
        let lone = CommanderFrame::new(-128, 127, -128, 127, buttons::L6 | buttons::L4, 0);
        l.feed(&lone.raw, 200 * MS);
        let c = l.poll(200 * MS).command;
        assert_eq!((c.mode, c.flags), (3, 0));
        assert!(
            c.velocity_m_s[0].abs() < 0.06 && c.yaw_rate_rad_s.abs() < 0.32,
            "{c:?}"
        );
        l.feed(&idle.raw, 233 * MS);
        let c = l.poll(233 * MS).command;
        assert_eq!((c.mode, c.flags, c.velocity_m_s), (3, 0, [0.0; 2]));
        // After a loss, a button still held is a new press, from its second frame again.
        let sit = CommanderFrame::new(0, 0, 0, 0, buttons::L6, 0);
        l.feed(&sit.raw, 300 * MS);
        assert_eq!(l.poll(2000 * MS).frame.link, link::LOST);
        l.feed(&sit.raw, 2000 * MS);
        assert_eq!(l.poll(2000 * MS).command.flags, 0);
        l.feed(&sit.raw, 2033 * MS);
        assert_eq!(l.poll(2033 * MS).command.flags, motion_flags::SIT);
    }

    proptest::proptest! {
        /// Whatever the sticks and buttons say, the command stays inside the configured limits
        /// (the gait never sees a speed the config does not allow).
        #[test]
        fn any_frame_gives_a_command_within_the_limits(
            rv in proptest::prelude::any::<i8>(),
            rh in proptest::prelude::any::<i8>(),
            lv in proptest::prelude::any::<i8>(),
            lh in proptest::prelude::any::<i8>(),
            b in proptest::prelude::any::<u8>(),
        ) {
            let c = MappingConfig::default();
            let mut m = Mapper::new(c);
            let cmd = m.map(&CommanderFrame::new(rv, rh, lv, lh, b, 0));
            let speed = cmd.velocity_m_s[0].hypot(cmd.velocity_m_s[1]);
            proptest::prop_assert!(speed <= c.max_speed_m_s + 1e-12);
            proptest::prop_assert!(cmd.yaw_rate_rad_s.abs() <= c.max_yaw_rate_rad_s + 1e-12);
            proptest::prop_assert!(cmd.height_rate_m_s.abs() <= c.height_rate_m_s);
            proptest::prop_assert!(cmd.mode == 0 || GaitMode::from_u8(cmd.mode).is_some());
        }

        /// Any sequence of frames, whatever control mode, gait and leg its presses select: every
        /// number within the configured limits, the gait and leg valid, and the sticks drive one
        /// thing at a time (no walking while the body is posed or a leg is held up).
        #[test]
        fn any_sequence_of_frames_stays_within_every_limit(
            frames in proptest::collection::vec(
                proptest::prelude::any::<(i8, i8, i8, i8, u8)>(), 1..60),
        ) {
            let c = MappingConfig::default();
            let mut m = Mapper::new(c);
            for (rv, rh, lv, lh, b) in frames {
                let cmd = m.map(&CommanderFrame::new(rv, rh, lv, lh, b, 0));
                let speed = cmd.velocity_m_s[0].hypot(cmd.velocity_m_s[1]);
                let offset = cmd.body_offset_m[0].hypot(cmd.body_offset_m[1]);
                proptest::prop_assert!(speed <= c.max_speed_m_s + 1e-12);
                proptest::prop_assert!(offset <= c.body_offset_m + 1e-12);
                let tilt = c.body_tilt_deg.to_radians() + 1e-12;
                proptest::prop_assert!(cmd.body_rpy_rad[0].abs() <= tilt);
                proptest::prop_assert!(cmd.body_rpy_rad[1].abs() <= tilt);
                proptest::prop_assert!(
                    cmd.body_rpy_rad[2].abs() <= c.body_yaw_deg.to_radians() + 1e-12
                );
                proptest::prop_assert!(
                    cmd.foot_offset_m.iter().all(|v| v.abs() <= c.foot_offset_m + 1e-12)
                );
                proptest::prop_assert!(cmd.gait == 0 || GaitChoice::from_u8(cmd.gait).is_some());
                proptest::prop_assert!(cmd.single_leg <= hexapod_types::LEGS as u8);
                proptest::prop_assert!(cmd.is_finite());
                let walking = speed > 0.0 || cmd.yaw_rate_rad_s != 0.0;
                let posed = offset > 0.0 || cmd.body_rpy_rad.iter().any(|a| *a != 0.0);
                let leg = cmd.single_leg != 0;
                proptest::prop_assert!(
                    u8::from(walking) + u8::from(posed) + u8::from(leg) <= 1,
                    "{cmd:?}"
                );
                proptest::prop_assert_eq!(leg, m.control() == Control::SingleLeg);
            }
        }
    }

    #[test]
    fn r1_cycles_the_sticks_through_walk_translate_rotate_and_single_leg() {
        let c = MappingConfig::default();
        let mut m = Mapper::new(c);
        let press = |m: &mut Mapper, b: u8| {
            m.map(&CommanderFrame::new(0, 0, 0, 0, b, 0));
            m.map(&CommanderFrame::new(0, 0, 0, 0, 0, 0));
        };
        // full stick up and left, right stick full right and up, in each mode
        let sticks = CommanderFrame::new(127, 127, 127, -128, 0, 0);
        let cmd = m.map(&sticks);
        assert_eq!(m.control(), Control::Walk);
        assert!(cmd.velocity_m_s[0] > 0.0 && cmd.velocity_m_s[1] > 0.0 && cmd.yaw_rate_rad_s < 0.0);
        press(&mut m, buttons::R1);
        let cmd = m.map(&sticks);
        assert_eq!(m.control(), Control::Translate);
        assert_eq!(cmd.velocity_m_s, [0.0; 2]);
        let o = cmd.body_offset_m;
        assert!(o[0] > 0.0 && o[1] > 0.0 && (o[0].hypot(o[1]) - c.body_offset_m).abs() < 1e-12);
        assert!((cmd.body_rpy_rad[2] + c.body_yaw_deg.to_radians()).abs() < 1e-12);
        press(&mut m, buttons::R1);
        let cmd = m.map(&sticks);
        assert_eq!(m.control(), Control::Rotate);
        let tilt = c.body_tilt_deg.to_radians();
        // stick up: nose down (positive pitch); stick left: left side down (negative roll)
        assert!((cmd.body_rpy_rad[1] - tilt).abs() < 1e-12);
        assert!((cmd.body_rpy_rad[0] + tilt).abs() < 1e-12);
        press(&mut m, buttons::R1);
        let cmd = m.map(&sticks);
        assert_eq!(m.control(), Control::SingleLeg);
        assert_eq!(cmd.single_leg, 1, "LF first");
        let f = cmd.foot_offset_m;
        assert!(f[0] > 0.0 && f[1] > 0.0 && (f[2] - c.foot_offset_m).abs() < 1e-12);
        // R2 in single-leg mode: the next leg, round all six
        for want in [2, 3, 4, 5, 6, 1] {
            press(&mut m, buttons::R2);
            assert_eq!(m.map(&sticks).single_leg, want);
        }
        assert_eq!(m.map(&sticks).gait, 0, "R2 chose legs, not gaits");
        press(&mut m, buttons::R1);
        assert_eq!(m.control(), Control::Walk);
        assert_eq!(m.map(&sticks).single_leg, 0);
        // R2 walking: the gaits in turn, round to the free gait
        for want in [
            GaitChoice::Tripod,
            GaitChoice::Ripple,
            GaitChoice::Wave,
            GaitChoice::Free,
        ] {
            press(&mut m, buttons::R2);
            assert_eq!(m.map(&sticks).gait, want as u8);
            assert_eq!(m.stop().gait, want as u8, "the stop keeps the gait");
        }
    }

    #[test]
    fn config_defaults_and_refusals_name_the_key() {
        let c = MappingConfig::from_toml_str("").expect("empty is the defaults");
        assert_eq!(c, MappingConfig::default());
        let c = MappingConfig::from_toml_str("dead_band = 4\n[buttons]\nr1 = \"sit\"").expect("ok");
        assert_eq!((c.dead_band, c.buttons.r1), (4, ButtonAction::Sit));
        assert_eq!(c.buttons.r2, ButtonAction::NextGait);
        for (text, key) in [
            ("dead_zone = 3", "dead_zone"),
            ("full_scale = 5", "full_scale"),
            ("max_speed_m_s = 50.0", "max_speed_m_s"),
            ("link_timeout_ms = 0", "link_timeout_ms"),
            ("[buttons]\nr1 = \"fly\"", "fly"),
        ] {
            let e = MappingConfig::from_toml_str(text)
                .expect_err(text)
                .to_string();
            assert!(e.contains(key), "{text}: {e}");
        }
        let e = MappingConfig::load_or_default(Some(Path::new("/nonexistent.toml")))
            .expect_err("missing");
        assert!(e.to_string().contains("/nonexistent.toml"));
    }
}
