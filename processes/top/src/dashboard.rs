//! The dashboard's model: what the screen shows, kept from the messages and their arrival times.
//!
//! [`Dashboard`] is the process's whole behaviour without a terminal or iceoryx2: the binary
//! feeds it every message with the time it was read (`on_*`), calls [`Dashboard::tick`] with
//! the time before each refresh, and draws it ([`crate::render()`]). Tests and the benchmark feed
//! it hand-made messages and times.
//!
//! It keeps the latest of each stream with its arrival time, when each servo last answered,
//! each process's latest [`Diagnostics`] (loop timing, drops, faults) and when its drops or
//! faults last grew, and the recent troubles as a bounded list, newest first
//! ([`FAULT_LIST_LEN`]): faults that processes report (a grown fault count in their
//! Diagnostics), the launcher's crashes and restarts, servos that stop answering or raise an
//! error bit, and streams or processes that go silent. Every input is taken as it comes: no
//! value of any field makes it panic.

use std::collections::{BTreeMap, VecDeque};

use hexapod_teleop::keyboard_core::TeleopView;
use hexapod_types::{
    Diagnostics, FootTargets, ImuSample, JOINTS, LaunchEvent, MotionCommand, Odometry, ServoStates,
    launch_event, read_fixed_text, servo_error,
};

use crate::logtail::LogLine;
use crate::rules::{
    self, Level, PROCESS_SILENT_NS, RECENT_TROUBLE_NS, STREAM_SILENT_NS, is_silent,
};

/// Entries kept in the fault list (newest first; the oldest falls off).
///
/// More than any terminal shows at once (a 24-line screen shows about ten), so scrolling back
/// has something to show, and bounded, so a fault that repeats for hours costs no memory.
pub const FAULT_LIST_LEN: usize = 64;

/// Log lines kept for the log pane (the newest; a 200-row terminal shows no more).
pub const LOG_LINES_KEPT: usize = 200;

/// Processes tracked; Diagnostics from further names are ignored (a stack has about ten, so
/// more is bad input, and the screen could not show them anyway).
pub const MAX_PROCESSES: usize = 32;

/// The legs' short names, in the contract's order.
pub const LEG_NAMES: [&str; 6] = ["LF", "LM", "LR", "RF", "RM", "RR"];
/// The joints' names, in the contract's order.
pub const JOINT_NAMES: [&str; 3] = ["coxa", "femur", "tibia"];

/// The name of servo `index` (`leg * 3 + joint`), e.g. `RM femur`.
pub fn servo_name(index: usize) -> String {
    let leg = LEG_NAMES.get(index / 3).copied().unwrap_or("??");
    let joint = JOINT_NAMES.get(index % 3).copied().unwrap_or("?");
    format!("{leg} {joint}")
}

/// One entry of the fault list.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FaultEntry {
    /// When the dashboard learnt of it (the arrival time of the message that told).
    pub at_ns: u64,
    /// Who it is about: a process's name, `servo` or `launch`.
    pub source: String,
    /// What happened.
    pub text: String,
    /// How bad it is.
    pub level: Level,
}

/// One process's row: its latest Diagnostics and what changed.
#[derive(Debug, Clone, PartialEq)]
pub struct ProcessRow {
    /// The latest report.
    pub diag: Diagnostics,
    /// When it arrived.
    pub received_ns: u64,
    /// When its drops or faults last grew (None: never since the dashboard started).
    pub trouble_ns: Option<u64>,
    /// Whether the fault list was told that it went silent (said once per silence).
    silence_told: bool,
}

impl ProcessRow {
    /// The row's level at `now_ns`: critical once silent, a warning while a drop or fault is
    /// recent.
    pub fn level(&self, now_ns: u64) -> Level {
        if is_silent(Some(self.received_ns), now_ns, PROCESS_SILENT_NS) {
            Level::Critical
        } else if self
            .trouble_ns
            .is_some_and(|t| now_ns.saturating_sub(t) <= RECENT_TROUBLE_NS)
        {
            Level::Warn
        } else {
            Level::Ok
        }
    }
}

/// Messages per second of one stream, counted over windows of about a second.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct RateMeter {
    window_start_ns: Option<u64>,
    count: u32,
    rate_hz: f64,
}

impl RateMeter {
    fn arrived(&mut self) {
        self.count = self.count.saturating_add(1);
    }

    fn tick(&mut self, now_ns: u64) {
        let Some(start) = self.window_start_ns else {
            self.window_start_ns = Some(now_ns);
            self.count = 0;
            return;
        };
        let elapsed = now_ns.saturating_sub(start);
        if elapsed >= 1_000_000_000 {
            self.rate_hz = f64::from(self.count) / (elapsed as f64 / 1e9);
            self.count = 0;
            self.window_start_ns = Some(now_ns);
        }
    }
}

/// What the screen shows of one servo.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ServoView {
    /// Degrees Celsius.
    pub temperature_c: u8,
    /// Load register, signed.
    pub load: i16,
    /// Tenths of a volt.
    pub voltage_dv: u8,
    /// Status error bits.
    pub error_bits: u8,
    /// Whether it answers now (online in fresh states).
    pub answering: bool,
    /// When it last answered (None: not since the dashboard started).
    pub last_answer_ns: Option<u64>,
}

impl ServoView {
    /// The temperature's level (Ok while silent: a stale value is not a warning of its own).
    pub fn temperature_level(&self) -> Level {
        self.when_answering(rules::temperature_level(self.temperature_c))
    }

    /// The load's level.
    pub fn load_level(&self) -> Level {
        self.when_answering(rules::load_level(self.load))
    }

    /// The supply voltage's level.
    pub fn voltage_level(&self) -> Level {
        self.when_answering(rules::voltage_level(self.voltage_dv))
    }

    /// The error bits' level.
    pub fn error_level(&self) -> Level {
        self.when_answering(rules::error_level(self.error_bits))
    }

    /// The servo's worst level: a servo that does not answer is critical.
    pub fn level(&self) -> Level {
        if !self.answering {
            return Level::Critical;
        }
        self.temperature_level()
            .max(self.load_level())
            .max(self.voltage_level())
            .max(self.error_level())
    }

    fn when_answering(&self, level: Level) -> Level {
        if self.answering { level } else { Level::Ok }
    }
}

/// The dashboard's state (see the module doc).
#[derive(Debug, Clone)]
pub struct Dashboard {
    now_ns: u64,
    started_ns: Option<u64>,
    servo_states: Option<(ServoStates, u64)>,
    servo_rate: RateMeter,
    last_answer_ns: [Option<u64>; JOINTS],
    states_silence_told: bool,
    command: Option<(MotionCommand, u64)>,
    command_rate: RateMeter,
    feet: Option<(FootTargets, u64)>,
    odometry: Option<(Odometry, u64)>,
    feet_rate: RateMeter,
    imu: Option<(ImuSample, u64)>,
    processes: BTreeMap<String, ProcessRow>,
    faults: VecDeque<FaultEntry>,
    faults_total: u64,
    restarts: u32,
    scroll: usize,
    label: String,
    teleop: Option<TeleopView>,
    logs: Option<Logs>,
}

/// The log pane's state: where the logs are read, the newest lines, and whether the pane has
/// the whole lower part of the screen.
#[derive(Debug, Clone)]
struct Logs {
    label: String,
    lines: VecDeque<LogLine>,
    full: bool,
}

impl Default for Dashboard {
    fn default() -> Self {
        Self::new()
    }
}

impl Dashboard {
    /// An empty dashboard: nothing heard yet.
    pub fn new() -> Self {
        Self {
            now_ns: 0,
            started_ns: None,
            servo_states: None,
            servo_rate: RateMeter::default(),
            last_answer_ns: [None; JOINTS],
            states_silence_told: false,
            command: None,
            command_rate: RateMeter::default(),
            feet: None,
            odometry: None,
            feet_rate: RateMeter::default(),
            imu: None,
            processes: BTreeMap::new(),
            faults: VecDeque::with_capacity(FAULT_LIST_LEN),
            faults_total: 0,
            restarts: 0,
            scroll: 0,
            label: String::new(),
            teleop: None,
            logs: None,
        }
    }

    fn saw(&mut self, at_ns: u64) {
        self.started_ns.get_or_insert(at_ns);
        self.now_ns = self.now_ns.max(at_ns);
    }

    fn push_fault(&mut self, at_ns: u64, source: &str, text: String, level: Level) {
        if self.faults.len() == FAULT_LIST_LEN {
            self.faults.pop_back();
        }
        self.faults.push_front(FaultEntry {
            at_ns,
            source: source.to_string(),
            text,
            level,
        });
        self.faults_total += 1;
        // Someone scrolled back: keep the entries they look at where they are.
        if self.scroll > 0 {
            self.scroll = (self.scroll + 1).min(self.faults.len().saturating_sub(1));
        }
    }

    /// Servo states from the bus or the plant, read at `received_ns`.
    pub fn on_servo_states(&mut self, states: &ServoStates, received_ns: u64) {
        self.saw(received_ns);
        let previous = self.servo_states.map(|(s, _)| s);
        let stream_was_silent = self.states_silent();
        for i in 0..JOINTS {
            let online = states.online[i] != 0;
            if online {
                self.last_answer_ns[i] = Some(received_ns);
            }
            let Some(prev) = previous else { continue };
            if prev.online[i] != 0 && !online && !stream_was_silent {
                self.push_fault(
                    received_ns,
                    "servo",
                    format!("{} stopped answering", servo_name(i)),
                    Level::Critical,
                );
            }
            let new_bits = states.error_bits[i] & !prev.error_bits[i];
            if online && new_bits != 0 {
                self.push_fault(
                    received_ns,
                    "servo",
                    format!("{}: {}", servo_name(i), servo_error::describe(new_bits)),
                    rules::error_level(new_bits),
                );
            }
        }
        if previous.is_none() {
            // The first states: the servos that already carry errors are news too.
            for i in 0..JOINTS {
                if states.online[i] != 0 && states.error_bits[i] != 0 {
                    self.push_fault(
                        received_ns,
                        "servo",
                        format!(
                            "{}: {}",
                            servo_name(i),
                            servo_error::describe(states.error_bits[i])
                        ),
                        rules::error_level(states.error_bits[i]),
                    );
                }
            }
        }
        self.servo_states = Some((*states, received_ns));
        self.servo_rate.arrived();
        self.states_silence_told = false;
    }

    /// A motion command, read at `received_ns`.
    pub fn on_command(&mut self, command: &MotionCommand, received_ns: u64) {
        self.saw(received_ns);
        self.command = Some((*command, received_ns));
        self.command_rate.arrived();
    }

    /// The gait's foot targets, read at `received_ns`.
    pub fn on_feet(&mut self, feet: &FootTargets, received_ns: u64) {
        self.saw(received_ns);
        self.feet = Some((*feet, received_ns));
        self.feet_rate.arrived();
    }

    /// The gait's odometry estimate, read at `received_ns`.
    pub fn on_odometry(&mut self, odometry: &Odometry, received_ns: u64) {
        self.saw(received_ns);
        self.odometry = Some((*odometry, received_ns));
    }

    /// An IMU sample, read at `received_ns`.
    pub fn on_imu(&mut self, sample: &ImuSample, received_ns: u64) {
        self.saw(received_ns);
        self.imu = Some((*sample, received_ns));
    }

    /// A process's Diagnostics (from `hexapod/diag/<process>`), read at `received_ns`.
    pub fn on_diagnostics(&mut self, diag: &Diagnostics, received_ns: u64) {
        self.saw(received_ns);
        let mut name = read_fixed_text(&diag.process);
        if name.trim().is_empty() {
            name = "(unnamed)".to_string();
        }
        if !self.processes.contains_key(&name) && self.processes.len() >= MAX_PROCESSES {
            return;
        }
        let text = read_fixed_text(&diag.last_fault);
        let (new_faults, grew) = match self.processes.get(&name) {
            // A restarted process counts from 0 again: all its faults are new.
            Some(row) if diag.faults < row.diag.faults || diag.header.seq < row.diag.header.seq => {
                (diag.faults, diag.faults > 0 || diag.msgs_dropped > 0)
            }
            Some(row) => (
                diag.faults - row.diag.faults,
                diag.faults > row.diag.faults || diag.msgs_dropped > row.diag.msgs_dropped,
            ),
            // Faults from before the dashboard started: listed once, they may explain the
            // state the robot is in.
            None => (diag.faults, false),
        };
        if new_faults > 0 {
            let text = if text.is_empty() {
                "fault (no text)".to_string()
            } else {
                text
            };
            let text = if new_faults > 1 {
                format!("{text} (+{} more)", new_faults - 1)
            } else {
                text
            };
            self.push_fault(received_ns, &name, text, Level::Warn);
        }
        let row = self.processes.entry(name).or_insert(ProcessRow {
            diag: *diag,
            received_ns,
            trouble_ns: None,
            silence_told: false,
        });
        if grew {
            row.trouble_ns = Some(received_ns);
        }
        row.diag = *diag;
        row.received_ns = received_ns;
        row.silence_told = false;
    }

    /// One of the launcher's events, read at `received_ns`: crashes, restarts and give-ups go
    /// to the fault list.
    pub fn on_launch_event(&mut self, event: &LaunchEvent, received_ns: u64) {
        self.saw(received_ns);
        let name = read_fixed_text(&event.process);
        let ended = if event.signal != 0 {
            format!("signal {}", event.signal)
        } else {
            format!("exit code {}", event.exit_code)
        };
        let (text, level) = match event.kind {
            launch_event::KILLED => (
                format!("killed by signal {}", event.signal),
                Level::Critical,
            ),
            launch_event::EXITED if event.exit_code != 0 => (
                format!("exited with code {}", event.exit_code),
                Level::Critical,
            ),
            launch_event::GAVE_UP => (
                format!("gave up after {} restarts ({ended})", event.restarts),
                Level::Critical,
            ),
            launch_event::NOT_READY => ("not ready in time".to_string(), Level::Warn),
            launch_event::RESTART_SCHEDULED => {
                self.restarts = self.restarts.saturating_add(1);
                let backoff = if event.backoff_s.is_finite() {
                    event.backoff_s
                } else {
                    0.0
                };
                (
                    format!(
                        "restart {}/{} in {backoff:.1} s",
                        event.restarts, event.max_restarts
                    ),
                    Level::Warn,
                )
            }
            _ => return,
        };
        self.push_fault(received_ns, &format!("launch:{name}"), text, level);
    }

    /// A trouble of the dashboard's own (a service it cannot read), listed under `top`.
    pub fn note(&mut self, at_ns: u64, text: impl Into<String>) {
        self.saw(at_ns);
        self.push_fault(at_ns, "top", text.into(), Level::Warn);
    }

    /// The refresh's time: streams and processes that went silent are told to the fault list
    /// (once per silence) and the rates are updated.
    pub fn tick(&mut self, now_ns: u64) {
        self.saw(now_ns);
        let now = self.now_ns;
        self.servo_rate.tick(now);
        self.command_rate.tick(now);
        self.feet_rate.tick(now);
        if self.servo_states.is_some() && self.states_silent() && !self.states_silence_told {
            self.states_silence_told = true;
            self.push_fault(
                now,
                "servo",
                "no servo states for 0.5 s".to_string(),
                Level::Critical,
            );
        }
        let mut silent = Vec::new();
        for (name, row) in &mut self.processes {
            if !row.silence_told && is_silent(Some(row.received_ns), now, PROCESS_SILENT_NS) {
                row.silence_told = true;
                silent.push(name.clone());
            }
        }
        for name in silent {
            self.push_fault(
                now,
                &name,
                "no diagnostics for 3 s".to_string(),
                Level::Critical,
            );
        }
    }

    /// The latest time the dashboard knows (the latest tick or arrival).
    pub fn now_ns(&self) -> u64 {
        self.now_ns
    }

    /// Nanoseconds since the first message or tick.
    pub fn uptime_ns(&self) -> u64 {
        self.started_ns.map_or(0, |s| self.now_ns.saturating_sub(s))
    }

    /// A label for the title line (the binary puts the domain there).
    pub fn label(&self) -> &str {
        &self.label
    }

    /// Sets the title line's label.
    pub fn set_label(&mut self, label: impl Into<String>) {
        self.label = label.into();
    }

    /// Whether the servo states are silent now (none yet, or none for [`STREAM_SILENT_NS`]).
    pub fn states_silent(&self) -> bool {
        is_silent(
            self.servo_states.map(|(_, t)| t),
            self.now_ns,
            STREAM_SILENT_NS,
        )
    }

    /// Whether any servo states arrived since the dashboard started.
    pub fn has_servo_states(&self) -> bool {
        self.servo_states.is_some()
    }

    /// The latest servo states and their arrival.
    pub fn servo_states(&self) -> Option<&(ServoStates, u64)> {
        self.servo_states.as_ref()
    }

    /// Servo states per second over the last window.
    pub fn servo_rate_hz(&self) -> f64 {
        self.servo_rate.rate_hz
    }

    /// What the screen shows of servo `index` (`leg * 3 + joint`; out of range: a silent one).
    pub fn servo(&self, index: usize) -> ServoView {
        let silent = self.states_silent();
        let last_answer_ns = self.last_answer_ns.get(index).copied().flatten();
        match self.servo_states {
            Some((s, _)) if index < JOINTS => ServoView {
                temperature_c: s.temperature_c[index],
                load: s.load[index],
                voltage_dv: s.voltage_dv[index],
                error_bits: s.error_bits[index],
                answering: !silent && s.online[index] != 0,
                last_answer_ns,
            },
            _ => ServoView {
                temperature_c: 0,
                load: 0,
                voltage_dv: 0,
                error_bits: 0,
                answering: false,
                last_answer_ns,
            },
        }
    }

    /// The latest command and its arrival.
    pub fn command(&self) -> Option<&(MotionCommand, u64)> {
        self.command.as_ref()
    }

    /// Whether the command stream is silent now.
    pub fn command_silent(&self) -> bool {
        is_silent(self.command.map(|(_, t)| t), self.now_ns, STREAM_SILENT_NS)
    }

    /// Commands per second over the last window.
    pub fn command_rate_hz(&self) -> f64 {
        self.command_rate.rate_hz
    }

    /// The latest foot targets and their arrival.
    pub fn feet(&self) -> Option<&(FootTargets, u64)> {
        self.feet.as_ref()
    }

    /// Whether the gait's targets are silent now.
    pub fn feet_silent(&self) -> bool {
        is_silent(self.feet.map(|(_, t)| t), self.now_ns, STREAM_SILENT_NS)
    }

    /// Foot targets per second over the last window.
    pub fn feet_rate_hz(&self) -> f64 {
        self.feet_rate.rate_hz
    }

    /// The latest odometry estimate and its arrival (none from a gait without the estimator).
    pub fn odometry(&self) -> Option<&(Odometry, u64)> {
        self.odometry.as_ref()
    }

    /// Whether the odometry estimate is silent now.
    pub fn odometry_silent(&self) -> bool {
        is_silent(self.odometry.map(|(_, t)| t), self.now_ns, STREAM_SILENT_NS)
    }

    /// The latest IMU sample and its arrival.
    pub fn imu(&self) -> Option<&(ImuSample, u64)> {
        self.imu.as_ref()
    }

    /// Whether the IMU stream is silent now.
    pub fn imu_silent(&self) -> bool {
        is_silent(self.imu.map(|(_, t)| t), self.now_ns, STREAM_SILENT_NS)
    }

    /// Every process heard of, by name.
    pub fn processes(&self) -> impl Iterator<Item = (&str, &ProcessRow)> {
        self.processes.iter().map(|(n, r)| (n.as_str(), r))
    }

    /// The fault list, newest first.
    pub fn faults(&self) -> impl Iterator<Item = &FaultEntry> {
        self.faults.iter()
    }

    /// Entries ever added to the fault list (also those that fell off).
    pub fn faults_total(&self) -> u64 {
        self.faults_total
    }

    /// Restarts the launcher scheduled since the dashboard started.
    pub fn restarts(&self) -> u32 {
        self.restarts
    }

    /// How many of the newest entries the fault list's view skips (0: it shows the newest).
    pub fn scroll(&self) -> usize {
        self.scroll
    }

    /// The keyboard teleop's state, when the dashboard drives the robot (`--teleop`); `None`
    /// removes the teleop pane.
    pub fn set_teleop(&mut self, view: Option<TeleopView>) {
        self.teleop = view;
    }

    /// The keyboard teleop's state, in teleop mode.
    pub fn teleop(&self) -> Option<&TeleopView> {
        self.teleop.as_ref()
    }

    /// Gives the dashboard a log pane, for the logs of `label` (the folder read).
    pub fn enable_logs(&mut self, label: impl Into<String>) {
        self.logs = Some(Logs {
            label: label.into(),
            lines: VecDeque::with_capacity(LOG_LINES_KEPT),
            full: false,
        });
    }

    /// The folder the log pane reads, when there is a log pane.
    pub fn logs_label(&self) -> Option<&str> {
        self.logs.as_ref().map(|l| l.label.as_str())
    }

    /// A line read from a log (ignored without a log pane); the oldest falls off after
    /// [`LOG_LINES_KEPT`].
    pub fn on_log_line(&mut self, line: LogLine) {
        if let Some(logs) = &mut self.logs {
            if logs.lines.len() == LOG_LINES_KEPT {
                logs.lines.pop_front();
            }
            logs.lines.push_back(line);
        }
    }

    /// The log lines kept, oldest first.
    pub fn log_lines(&self) -> impl DoubleEndedIterator<Item = &LogLine> + ExactSizeIterator {
        static NONE: VecDeque<LogLine> = VecDeque::new();
        self.logs.as_ref().map_or(&NONE, |l| &l.lines).iter()
    }

    /// Whether the log pane takes the whole lower part of the screen (the `l` key).
    pub fn logs_full(&self) -> bool {
        self.logs.as_ref().is_some_and(|l| l.full)
    }

    /// Gives the log pane the whole lower part of the screen, or gives it back to the processes
    /// and faults; false (and nothing changes) without a log pane.
    pub fn toggle_logs(&mut self) -> bool {
        match &mut self.logs {
            Some(l) => {
                l.full = !l.full;
                true
            }
            None => false,
        }
    }

    /// Scrolls the fault list's view by `delta` entries (positive: back to older ones),
    /// within the list.
    pub fn scroll_faults(&mut self, delta: isize) {
        let max = self.faults.len().saturating_sub(1);
        self.scroll = self.scroll.saturating_add_signed(delta).min(max);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hexapod_types::write_fixed_text;

    const MS: u64 = 1_000_000;
    const S: u64 = 1_000_000_000;

    fn healthy_states() -> ServoStates {
        ServoStates {
            temperature_c: [40; JOINTS],
            voltage_dv: [111; JOINTS],
            load: [100; JOINTS],
            online: [1; JOINTS],
            ..ServoStates::default()
        }
    }

    fn diag(process: &str, faults: u64, dropped: u64, fault_text: &str, seq: u64) -> Diagnostics {
        let mut d = Diagnostics {
            faults,
            msgs_dropped: dropped,
            ..Diagnostics::default()
        };
        d.header.seq = seq;
        write_fixed_text(&mut d.process, process);
        write_fixed_text(&mut d.last_fault, fault_text);
        d
    }

    #[test]
    fn a_servo_answering_in_fresh_states_is_not_silent() {
        let mut d = Dashboard::new();
        d.on_servo_states(&healthy_states(), 10 * S);
        d.tick(10 * S);
        for i in 0..JOINTS {
            assert!(d.servo(i).answering, "servo {i}");
            assert_eq!(d.servo(i).level(), Level::Ok);
            assert_eq!(d.servo(i).last_answer_ns, Some(10 * S));
        }
    }

    #[test]
    fn servos_go_silent_when_the_states_stop_for_half_a_second() {
        let mut d = Dashboard::new();
        d.on_servo_states(&healthy_states(), 10 * S);
        d.tick(10 * S + STREAM_SILENT_NS);
        assert!(!d.states_silent(), "exactly 0.5 s old still counts");
        assert!(d.servo(4).answering);
        d.tick(10 * S + STREAM_SILENT_NS + 1);
        assert!(d.states_silent());
        let v = d.servo(4);
        assert!(!v.answering);
        assert_eq!(v.level(), Level::Critical);
        assert_eq!(
            v.last_answer_ns,
            Some(10 * S),
            "when it last answered stays"
        );
        // Told once, however many ticks see the silence.
        d.tick(11 * S);
        d.tick(12 * S);
        let told: Vec<_> = d
            .faults()
            .filter(|f| f.text.contains("no servo states"))
            .collect();
        assert_eq!(told.len(), 1);
        // States come back: answering again, and a new silence is told again.
        d.on_servo_states(&healthy_states(), 13 * S);
        d.tick(13 * S);
        assert!(d.servo(4).answering);
        d.tick(14 * S);
        assert_eq!(
            d.faults()
                .filter(|f| f.text.contains("no servo states"))
                .count(),
            2
        );
    }

    #[test]
    fn before_any_states_every_servo_is_silent_but_nothing_is_told() {
        let mut d = Dashboard::new();
        d.tick(5 * S);
        assert!(d.states_silent());
        assert!((0..JOINTS).all(|i| !d.servo(i).answering));
        assert_eq!(d.servo(0).last_answer_ns, None);
        assert_eq!(d.faults().count(), 0);
    }

    #[test]
    fn a_servo_offline_in_fresh_states_is_silent_and_told_once() {
        let mut d = Dashboard::new();
        d.on_servo_states(&healthy_states(), S);
        let mut s = healthy_states();
        s.online[7] = 0;
        d.on_servo_states(&s, S + 20 * MS);
        d.on_servo_states(&s, S + 40 * MS);
        d.tick(S + 40 * MS);
        assert!(!d.servo(7).answering);
        assert_eq!(d.servo(7).level(), Level::Critical);
        assert_eq!(d.servo(7).last_answer_ns, Some(S));
        assert!(d.servo(6).answering);
        let told: Vec<_> = d.faults().collect();
        assert_eq!(told.len(), 1);
        assert_eq!(told[0].text, "LR femur stopped answering");
        assert_eq!(told[0].at_ns, S + 20 * MS);
    }

    #[test]
    fn stale_values_of_a_silent_servo_do_not_warn_by_themselves() {
        let mut d = Dashboard::new();
        let mut s = healthy_states();
        s.temperature_c[0] = 75;
        s.online[0] = 0;
        d.on_servo_states(&s, S);
        let v = d.servo(0);
        assert_eq!(v.temperature_level(), Level::Ok);
        assert_eq!(v.level(), Level::Critical, "silent is critical");
    }

    #[test]
    fn new_error_bits_are_listed_with_their_names() {
        let mut d = Dashboard::new();
        d.on_servo_states(&healthy_states(), S);
        let mut s = healthy_states();
        s.error_bits[17] = servo_error::OVERLOAD;
        d.on_servo_states(&s, 2 * S);
        d.on_servo_states(&s, 3 * S);
        s.error_bits[17] |= servo_error::CHECKSUM;
        d.on_servo_states(&s, 4 * S);
        let texts: Vec<_> = d.faults().map(|f| (f.text.clone(), f.level)).collect();
        assert_eq!(
            texts,
            [
                ("RR tibia: checksum".to_string(), Level::Warn),
                ("RR tibia: overload".to_string(), Level::Critical),
            ]
        );
        assert_eq!(d.servo(17).level(), Level::Critical);
    }

    #[test]
    fn process_faults_are_listed_when_their_count_grows() {
        let mut d = Dashboard::new();
        d.on_diagnostics(&diag("gait", 0, 0, "", 1), S);
        d.on_diagnostics(&diag("gait", 1, 0, "command stale", 2), 2 * S);
        d.on_diagnostics(&diag("gait", 1, 0, "command stale", 3), 3 * S);
        d.on_diagnostics(&diag("gait", 4, 0, "imu old", 4), 4 * S);
        let f: Vec<_> = d
            .faults()
            .map(|f| (f.source.clone(), f.text.clone(), f.at_ns))
            .collect();
        assert_eq!(
            f,
            [
                ("gait".to_string(), "imu old (+2 more)".to_string(), 4 * S),
                ("gait".to_string(), "command stale".to_string(), 2 * S),
            ]
        );
    }

    #[test]
    fn faults_from_before_the_start_and_after_a_restart_are_listed() {
        let mut d = Dashboard::new();
        d.on_diagnostics(&diag("ik", 2, 0, "leg kept last", 50), S);
        assert_eq!(d.faults().count(), 1);
        // The process restarted: its counters start again.
        d.on_diagnostics(&diag("ik", 1, 0, "again", 1), 2 * S);
        let first = d.faults().next().map(|f| f.text.clone());
        assert_eq!(first.as_deref(), Some("again"));
        assert_eq!(d.faults().count(), 2);
    }

    #[test]
    fn a_process_row_warns_for_ten_seconds_after_a_drop_and_is_critical_when_silent() {
        let mut d = Dashboard::new();
        d.on_diagnostics(&diag("ik", 0, 0, "", 1), S);
        d.tick(S);
        let level = |d: &Dashboard| {
            d.processes()
                .find(|(n, _)| *n == "ik")
                .map(|(_, r)| r.level(d.now_ns()))
        };
        assert_eq!(level(&d), Some(Level::Ok));
        d.on_diagnostics(&diag("ik", 0, 3, "", 2), 2 * S);
        assert_eq!(level(&d), Some(Level::Warn));
        for k in 3..=12 {
            d.on_diagnostics(&diag("ik", 0, 3, "", k), k * S);
        }
        d.tick(12 * S);
        assert_eq!(level(&d), Some(Level::Warn), "10 s after the drop");
        d.on_diagnostics(&diag("ik", 0, 3, "", 13), 12 * S + 1);
        assert_eq!(level(&d), Some(Level::Ok), "just over 10 s");
        d.tick(12 * S + 1 + PROCESS_SILENT_NS);
        assert_eq!(level(&d), Some(Level::Ok), "exactly 3 s without a report");
        d.tick(12 * S + 2 + PROCESS_SILENT_NS);
        assert_eq!(level(&d), Some(Level::Critical));
        d.tick(20 * S);
        assert_eq!(
            d.faults()
                .filter(|f| f.source == "ik" && f.text.contains("no diagnostics"))
                .count(),
            1
        );
    }

    #[test]
    fn launch_failures_are_listed_and_restarts_counted() {
        let mut d = Dashboard::new();
        let mut e = LaunchEvent::default();
        write_fixed_text(&mut e.process, "plant");
        for (kind, signal, code) in [
            (launch_event::STARTED, 0, 0),
            (launch_event::READY, 0, 0),
            (launch_event::KILLED, 9, 0),
            (launch_event::RESTART_SCHEDULED, 0, 0),
            (launch_event::EXITED, 0, 0),
            (launch_event::EXITED, 0, 2),
            (launch_event::GAVE_UP, 0, 2),
            (launch_event::STOPPED, 15, 0),
        ] {
            e.kind = kind;
            e.signal = signal;
            e.exit_code = code;
            e.restarts = 1;
            e.max_restarts = 3;
            e.backoff_s = f64::NAN;
            d.on_launch_event(&e, S);
        }
        let texts: Vec<_> = d.faults().map(|f| f.text.clone()).collect();
        assert_eq!(
            texts,
            [
                "gave up after 1 restarts (exit code 2)",
                "exited with code 2",
                "restart 1/3 in 0.0 s",
                "killed by signal 9",
            ]
        );
        assert!(d.faults().all(|f| f.source == "launch:plant"));
        assert_eq!(d.restarts(), 1);
    }

    #[test]
    fn the_fault_list_is_bounded_newest_first_and_scrolls() {
        let mut d = Dashboard::new();
        for k in 0..(FAULT_LIST_LEN as u64 + 10) {
            d.on_diagnostics(&diag("gait", k + 1, 0, &format!("fault {k}"), k + 1), k * S);
        }
        assert_eq!(d.faults().count(), FAULT_LIST_LEN);
        assert_eq!(d.faults_total(), FAULT_LIST_LEN as u64 + 10);
        let newest = d.faults().next().map(|f| f.text.clone());
        assert_eq!(newest.as_deref(), Some("fault 73"));
        let oldest = d.faults().last().map(|f| f.text.clone());
        assert_eq!(oldest.as_deref(), Some("fault 10"));
        assert!(
            d.faults()
                .zip(d.faults().skip(1))
                .all(|(a, b)| a.at_ns >= b.at_ns)
        );
        d.scroll_faults(-3);
        assert_eq!(d.scroll(), 0);
        d.scroll_faults(5);
        assert_eq!(d.scroll(), 5);
        // A new entry keeps the scrolled view on the same entries.
        d.on_diagnostics(&diag("gait", 1000, 0, "newer", 1000), 100 * S);
        assert_eq!(d.scroll(), 6);
        d.scroll_faults(1000);
        assert_eq!(d.scroll(), FAULT_LIST_LEN - 1);
    }

    #[test]
    fn too_many_process_names_are_ignored_and_nameless_ones_named() {
        let mut d = Dashboard::new();
        for k in 0..(MAX_PROCESSES + 5) {
            d.on_diagnostics(&diag(&format!("p{k}"), 0, 0, "", 1), S);
        }
        assert_eq!(d.processes().count(), MAX_PROCESSES);
        let mut d = Dashboard::new();
        d.on_diagnostics(&Diagnostics::default(), S);
        assert_eq!(
            d.processes().map(|(n, _)| n).collect::<Vec<_>>(),
            ["(unnamed)"]
        );
    }

    #[test]
    fn rates_are_messages_per_second_of_the_last_window() {
        let mut d = Dashboard::new();
        d.tick(0);
        for k in 0..50u64 {
            d.on_feet(&FootTargets::default(), k * 20 * MS);
        }
        d.tick(S);
        assert!(
            (d.feet_rate_hz() - 50.0).abs() < 1e-9,
            "{}",
            d.feet_rate_hz()
        );
        assert!(!d.feet_silent());
        d.tick(S + STREAM_SILENT_NS + 1);
        assert!(d.feet_silent());
        d.tick(2 * S);
        assert_eq!(d.feet_rate_hz(), 0.0);
    }

    #[test]
    fn time_never_goes_back_and_bad_values_do_not_panic() {
        let mut d = Dashboard::new();
        d.tick(10 * S);
        d.on_command(&MotionCommand::default(), 5 * S);
        assert_eq!(d.now_ns(), 10 * S);
        let s = ServoStates {
            load: [i16::MIN; JOINTS],
            error_bits: [0xff; JOINTS],
            online: [0xff; JOINTS],
            temperature_c: [255; JOINTS],
            ..ServoStates::default()
        };
        d.on_servo_states(&s, u64::MAX);
        d.tick(u64::MAX);
        assert_eq!(d.servo(3).level(), Level::Critical);
        assert!(!d.servo(JOINTS).answering, "out of range is silent");
        let bad = Diagnostics {
            process: [0xff; hexapod_types::DIAG_TEXT],
            faults: u64::MAX,
            ..Diagnostics::default()
        };
        d.on_diagnostics(&bad, u64::MAX);
        assert_eq!(servo_name(99), "?? coxa");
    }

    #[test]
    fn the_log_pane_keeps_the_newest_lines_and_toggles_only_when_there_is_one() {
        let line = |k: usize| LogLine {
            source: "gait".to_string(),
            text: format!("l{k}"),
            marker: false,
        };
        let mut d = Dashboard::new();
        d.on_log_line(line(0));
        assert_eq!(d.log_lines().count(), 0, "no pane, nothing kept");
        assert!(!d.toggle_logs() && !d.logs_full());
        assert_eq!(d.logs_label(), None);
        d.enable_logs("/run/x");
        assert_eq!(d.logs_label(), Some("/run/x"));
        for k in 0..LOG_LINES_KEPT + 5 {
            d.on_log_line(line(k));
        }
        assert_eq!(d.log_lines().len(), LOG_LINES_KEPT);
        assert_eq!(d.log_lines().next().map(|l| l.text.as_str()), Some("l5"));
        let newest = format!("l{}", LOG_LINES_KEPT + 4);
        assert_eq!(
            d.log_lines().last().map(|l| l.text.as_str()),
            Some(newest.as_str())
        );
        assert!(d.toggle_logs() && d.logs_full());
        assert!(d.toggle_logs() && !d.logs_full());
    }
}
