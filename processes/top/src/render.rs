//! Drawing the dashboard with ratatui, into any backend: the terminal in the binary, a
//! `TestBackend` in the tests, the benchmark and the README's capture.
//!
//! The layout is made for 80x24, the smallest terminal an ssh session gets, and grows with
//! the terminal: a title line; the 18 servos as a grid (legs down, joints across; each cell
//! temperature, load, voltage and error letters, or `off` with how long ago it last answered);
//! a summary of the supply and the worst servo; the command against what the gait plans, the
//! legs in the air and the gait's flags; the IMU; in teleop mode two rows for the teleop (the
//! virtual sticks, the buttons held, the selected mode and what they command; the keys); then
//! the processes' loop timing, drops and faults beside the fault list (its texts are cut at 80
//! columns; a wider terminal shows more).
//!
//! The log pane (when there are logs to read) needs rows the 80x24 screen does not have: it
//! takes the bottom rows once the terminal is tall enough for it beside the processes
//! ([`LOG_PANE_TALL_ROWS`] rows below the fixed part), and `l` gives it the whole lower part at
//! any size (the processes and faults come back with `l` again).
//!
//! Every warning has a colour (yellow warn, red critical) and a text marker (`!`, `X`) next to
//! it, so a monochrome terminal tells them too. Drawing never panics: a terminal too small
//! only shows less (ratatui clips every line to its area).

use std::fmt::Write as _;

use hexapod_types::{
    FootTargets, GaitChoice, GaitMode, JOINTS, LEGS, feet_flags, imu_status, motion_flags,
    odometry_status, phase,
};
use ratatui::Frame;
use ratatui::buffer::Buffer;
use ratatui::layout::{Constraint, Layout};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::Paragraph;

use crate::dashboard::{Dashboard, JOINT_NAMES, LEG_NAMES, ServoView, servo_name};
use crate::rules::{self, Level};
use hexapod_teleop::keyboard_core::TeleopView;
use hexapod_types::buttons;

/// Width of one servo cell, characters (three cells and the leg's label fill 79 columns).
pub const CELL_WIDTH: usize = 25;
/// Width of the processes' pane; the fault list takes the rest.
pub const PROCESS_PANE_WIDTH: u16 = 47;
/// Rows above the processes and faults: title, the grid's header and six legs, the summary,
/// cmd, gait and legs, the IMU.
pub const FIXED_ROWS: u16 = 13;
/// Rows of the teleop pane (its state, its keys), in teleop mode.
pub const TELEOP_ROWS: u16 = 2;
/// Rows the processes and faults keep when the log pane shares the lower part with them: the
/// header and ten processes (a set has eight or so).
pub const PROCESS_ROWS: u16 = 11;
/// The log pane's smallest height beside the processes (a header and four lines).
pub const LOG_PANE_MIN_ROWS: u16 = 5;
/// Rows below the fixed part from which the log pane is shown beside the processes: 29 rows
/// in all for the dashboard, 31 in teleop mode.
pub const LOG_PANE_TALL_ROWS: u16 = PROCESS_ROWS + LOG_PANE_MIN_ROWS;
/// Width of a log line's process name.
const LOG_SOURCE_WIDTH: usize = 9;

/// The teleop's key help, one row of 80 columns.
pub const TELEOP_HELP: &str =
    "  w/s a/d q/e t/g  r/f up/down  1 sticks 2 gait 3-6 mode  space centre  Esc quit";

/// The style of a level: yellow for a warning, bold red for a critical value.
pub fn level_style(level: Level) -> Style {
    match level {
        Level::Ok => Style::new(),
        Level::Warn => Style::new().fg(Color::Yellow),
        Level::Critical => Style::new().fg(Color::Red).add_modifier(Modifier::BOLD),
    }
}

fn heading() -> Style {
    Style::new().add_modifier(Modifier::BOLD)
}

/// Draws the whole dashboard into the frame.
pub fn render(d: &Dashboard, frame: &mut Frame) {
    let area = frame.area();
    let teleop_rows = if d.teleop().is_some() { TELEOP_ROWS } else { 0 };
    let [title, grid, summary, motion, imu, teleop, bottom] = Layout::vertical([
        Constraint::Length(1),
        Constraint::Length(1 + LEGS as u16),
        Constraint::Length(1),
        Constraint::Length(3),
        Constraint::Length(1),
        Constraint::Length(teleop_rows),
        Constraint::Min(0),
    ])
    .areas(area);
    frame.render_widget(Paragraph::new(title_line(d, title.width)), title);
    frame.render_widget(Paragraph::new(grid_lines(d)), grid);
    frame.render_widget(Paragraph::new(summary_line(d)), summary);
    frame.render_widget(Paragraph::new(motion_lines(d)), motion);
    frame.render_widget(Paragraph::new(imu_line(d)), imu);
    if let Some(view) = d.teleop() {
        frame.render_widget(Paragraph::new(teleop_lines(view)), teleop);
    }
    let (processes_area, logs_area) = if d.logs_label().is_none() {
        (Some(bottom), None)
    } else if d.logs_full() {
        (None, Some(bottom))
    } else if bottom.height >= LOG_PANE_TALL_ROWS {
        let [top, rest] =
            Layout::vertical([Constraint::Length(PROCESS_ROWS), Constraint::Min(0)]).areas(bottom);
        (Some(top), Some(rest))
    } else {
        (Some(bottom), None)
    };
    if let Some(area) = processes_area {
        let [processes, faults] =
            Layout::horizontal([Constraint::Length(PROCESS_PANE_WIDTH), Constraint::Min(0)])
                .areas(area);
        frame.render_widget(Paragraph::new(process_lines(d)), processes);
        frame.render_widget(
            Paragraph::new(fault_lines(d, usize::from(faults.height))),
            faults,
        );
    }
    if let Some(area) = logs_area {
        frame.render_widget(Paragraph::new(log_lines(d, usize::from(area.height))), area);
    }
}

/// The text of a buffer, one line per row (trailing spaces kept), for captures and tests.
pub fn screen_text(buffer: &Buffer) -> String {
    let area = buffer.area;
    let mut out = String::with_capacity(usize::from(area.width + 1) * usize::from(area.height));
    for y in area.top()..area.bottom() {
        for x in area.left()..area.right() {
            if let Some(cell) = buffer.cell((x, y)) {
                out.push_str(cell.symbol());
            }
        }
        out.push('\n');
    }
    out
}

/// An age as a short text: `0.4s`, `12s`, `5m`, `3h`.
pub fn age_text(age_ns: u64) -> String {
    let s = age_ns as f64 / 1e9;
    if s < 10.0 {
        format!("{s:.1}s")
    } else if s < 120.0 {
        format!("{s:.0}s")
    } else if s < 7200.0 {
        format!("{:.0}m", s / 60.0)
    } else {
        format!("{:.0}h", s / 3600.0)
    }
}

fn title_line(d: &Dashboard, width: u16) -> Line<'static> {
    let mut text = String::from(" hexapod-top");
    if !d.label().is_empty() {
        let _ = write!(text, " {}", d.label());
    }
    let _ = write!(
        text,
        "  up {}  states {:.0}/s feet {:.0}/s cmd {:.0}/s",
        age_text(d.uptime_ns()),
        d.servo_rate_hz(),
        d.feet_rate_hz(),
        d.command_rate_hz()
    );
    if d.restarts() > 0 {
        let _ = write!(text, "  restarts {}", d.restarts());
    }
    // The quit key (and the log pane's) where there is room (the README lists every key).
    let quit = if d.teleop().is_some() {
        "  Esc quit"
    } else {
        "  q quit"
    };
    for hint in [
        quit,
        if d.logs_label().is_some() {
            "  l logs"
        } else {
            ""
        },
    ] {
        if text.len() + hint.len() <= usize::from(width) {
            text.push_str(hint);
        }
    }
    Line::from(Span::styled(
        text,
        Style::new().add_modifier(Modifier::REVERSED),
    ))
}

fn grid_lines(d: &Dashboard) -> Vec<Line<'static>> {
    let mut header = String::from("leg ");
    for name in JOINT_NAMES {
        // The joint's name over the marker and temperature, then load, voltage, errors.
        let _ = write!(
            header,
            " {name:<5} load  volt {:<w$}",
            "err",
            w = CELL_WIDTH - 18
        );
    }
    let mut lines = vec![Line::from(Span::styled(header, heading()))];
    for (leg, leg_name) in LEG_NAMES.iter().enumerate() {
        let mut spans = vec![Span::styled(format!("{leg_name:<4}"), heading())];
        for joint in 0..3 {
            let index = leg * 3 + joint;
            spans.extend(servo_cell(&d.servo(index), d.now_ns()));
        }
        lines.push(Line::from(spans));
    }
    lines
}

/// The spans of one servo cell, [`CELL_WIDTH`] characters: marker, temperature, load,
/// voltage, error letters; or `off` and when it last answered.
pub fn servo_cell(v: &ServoView, now_ns: u64) -> Vec<Span<'static>> {
    let level = v.level();
    let marker = Span::styled(format!("{} ", level.marker()), level_style(level));
    if !v.answering {
        let last = match v.last_answer_ns {
            Some(t) => format!("last {} ago", age_text(now_ns.saturating_sub(t))),
            None => "never answered".to_string(),
        };
        let text = format!("{:<w$}", format!("off  {last}"), w = CELL_WIDTH - 2);
        return vec![marker, Span::styled(text, level_style(Level::Critical))];
    }
    let errors = if v.error_bits == 0 {
        "ok".to_string()
    } else {
        rules::error_letters(v.error_bits)
    };
    vec![
        marker,
        Span::styled(
            format!("{:>3}C", v.temperature_c),
            level_style(v.temperature_level()),
        ),
        Span::raw(" "),
        Span::styled(
            format!("{:>3}%", rules::load_percent(v.load).min(999)),
            level_style(v.load_level()),
        ),
        Span::raw(" "),
        Span::styled(
            format!("{:>4.1}V", f64::from(v.voltage_dv) / 10.0),
            level_style(v.voltage_level()),
        ),
        Span::raw(" "),
        Span::styled(format!("{errors:<7.7}"), level_style(v.error_level())),
    ]
}

fn summary_line(d: &Dashboard) -> Line<'static> {
    if !d.has_servo_states() {
        return Line::from(Span::styled(
            "X servos: no servo states yet (is servo-bus or sim-plant running?)",
            level_style(Level::Critical),
        ));
    }
    let views: Vec<(usize, ServoView)> = (0..JOINTS).map(|i| (i, d.servo(i))).collect();
    let answering: Vec<&(usize, ServoView)> = views.iter().filter(|(_, v)| v.answering).collect();
    let silent = JOINTS - answering.len();
    let mut spans = Vec::new();
    let lowest = answering.iter().min_by_key(|(_, v)| v.voltage_dv);
    if let Some((i, v)) = lowest {
        let level = v.voltage_level();
        spans.push(Span::styled(
            format!(
                "{}supply {:.1} V ({})",
                level.marker(),
                f64::from(v.voltage_dv) / 10.0,
                servo_name(*i)
            ),
            level_style(level),
        ));
    }
    let hottest = answering.iter().max_by_key(|(_, v)| v.temperature_c);
    if let Some((i, v)) = hottest {
        let level = v.temperature_level();
        spans.push(Span::styled(
            format!(
                "  {}hottest {} C ({})",
                level.marker(),
                v.temperature_c,
                servo_name(*i)
            ),
            level_style(level),
        ));
    }
    let level = if silent > 0 {
        Level::Critical
    } else {
        Level::Ok
    };
    spans.push(Span::styled(
        format!("  {}answering {}/{JOINTS}", level.marker(), JOINTS - silent),
        level_style(level),
    ));
    Line::from(spans)
}

fn signed(v: f64, decimals: usize) -> String {
    if !v.is_finite() {
        return "nan".to_string();
    }
    let text = format!("{v:+.decimals$}");
    // -0.0 (a stick's sign flipped at centre) or a value that rounds to zero: no minus sign.
    if text.bytes().skip(1).all(|b| b == b'0' || b == b'.') {
        format!("{:+.decimals$}", 0.0)
    } else {
        text
    }
}

fn motion_lines(d: &Dashboard) -> Vec<Line<'static>> {
    let mut lines = Vec::with_capacity(2);
    match d.command() {
        None => lines.push(Line::from(Span::styled(
            "! cmd  none yet (no remote, script or teleop)",
            level_style(Level::Warn),
        ))),
        Some((c, _)) => {
            let mut spans = vec![Span::styled("  cmd", heading())];
            spans.push(Span::raw(format!(
                "  v {} {} m/s  yaw {} rad/s  {}",
                signed(c.velocity_m_s[0], 3),
                signed(c.velocity_m_s[1], 3),
                signed(c.yaw_rate_rad_s, 2),
                GaitMode::wire_name(c.mode)
            )));
            for name in motion_flags::names(c.flags) {
                spans.push(Span::raw(format!("  {}", name.to_uppercase())));
            }
            if d.command_silent() {
                spans.push(Span::styled("  X silent", level_style(Level::Critical)));
            }
            lines.push(Line::from(spans));
        }
    }
    match d.feet() {
        None => lines.push(Line::from(Span::styled(
            "X gait none yet (is hexapod-gait running?)",
            level_style(Level::Critical),
        ))),
        Some((f, _)) => {
            let mut spans = vec![Span::styled("  gait", heading())];
            spans.push(Span::raw(format!(
                " v {} {} m/s  yaw {} rad/s  {}",
                signed(f.body_velocity_m_s[0], 3),
                signed(f.body_velocity_m_s[1], 3),
                signed(f.body_yaw_rate_rad_s, 2),
                GaitMode::wire_name(f.mode),
            )));
            // (80 columns: the pose's numbers are Foxglove's and the log's, here only that it
            // is posed)
            if f.body_offset_m != [0.0; 2] || f.body_rpy_rad != [0.0; 3] {
                spans.push(Span::raw("  posed"));
            }
            if let Some(name) = usize::from(f.single_leg)
                .checked_sub(1)
                .and_then(|l| LEG_NAMES.get(l))
            {
                spans.push(Span::raw(format!("  {name} up")));
            }
            if let Some(name) = usize::from(f.parked_leg)
                .checked_sub(1)
                .and_then(|l| LEG_NAMES.get(l))
            {
                // a servo of it failed: five legs walk
                spans.push(Span::styled(
                    format!("  !{name} parked"),
                    level_style(Level::Warn),
                ));
            }
            if d.feet_silent() {
                spans.push(Span::styled("  X silent", level_style(Level::Critical)));
            }
            lines.push(Line::from(spans));
            lines.push(legs_line(f));
        }
    }
    lines
}

/// The legs in the air (swing phase) and the lift quota, then the gait's flags, the worst
/// first (HOLDING, HALTED and LEGS_FAULTY: the robot does not walk; SLOWED, COMMAND_LIMITED and
/// LEG_PARKED: it walks less than asked).
fn legs_line(f: &FootTargets) -> Line<'static> {
    let air: Vec<&str> = (0..LEGS)
        .filter(|&l| f.phase[l] == phase::SWING)
        .map(|l| LEG_NAMES[l])
        .collect();
    let air = if air.is_empty() {
        "-".to_string()
    } else {
        air.join(" ")
    };
    let mut spans = vec![
        Span::styled("  legs", heading()),
        Span::raw(format!(" in air {air}  quota {}", f.legs_allowed_in_air)),
    ];
    if let Some(g) = GaitChoice::from_u8(f.gait).filter(|g| *g != GaitChoice::Free) {
        spans.push(Span::raw(format!(" {}", g.name())));
    }
    let mut flags: Vec<(Level, &str)> = feet_flags::NAMES
        .iter()
        .filter(|(bit, _)| f.flags & bit != 0)
        .map(|(bit, name)| {
            let level = match *bit {
                feet_flags::HOLDING | feet_flags::HALTED | feet_flags::LEGS_FAULTY => {
                    Level::Critical
                }
                feet_flags::SLOWED | feet_flags::COMMAND_LIMITED | feet_flags::LEG_PARKED => {
                    Level::Warn
                }
                _ => Level::Ok,
            };
            (level, *name)
        })
        .collect();
    flags.sort_by_key(|(level, _)| std::cmp::Reverse(*level));
    for (level, name) in flags {
        spans.push(Span::raw("  "));
        spans.push(Span::styled(
            format!("{}{}", level.marker(), name.to_uppercase()),
            level_style(level),
        ));
    }
    Line::from(spans)
}

/// The IMU's attitude, then the gait's odometry estimate when it publishes one (what the
/// robot achieves, from its legs and the IMU, next to the command and the plan above).
fn imu_line(d: &Dashboard) -> Line<'static> {
    let mut spans = match d.imu() {
        None => vec![Span::styled(
            "  imu  none",
            Style::new().add_modifier(Modifier::DIM),
        )],
        Some((s, _)) => {
            let status = imu_status::name(s.status);
            let level = if d.imu_silent() || s.status == imu_status::FAULT {
                Level::Critical
            } else if s.status == imu_status::OK {
                Level::Ok
            } else {
                Level::Warn
            };
            let deg = |r: f64| signed(r.to_degrees(), 1);
            let silent = if d.imu_silent() { "  silent" } else { "" };
            vec![
                Span::styled("  imu ", heading()),
                Span::raw(format!(
                    " roll {} pitch {} deg  ",
                    deg(s.rpy_rad[0]),
                    deg(s.rpy_rad[1])
                )),
                Span::styled(
                    format!("{}{status}{silent}", level.marker()),
                    level_style(level),
                ),
            ]
        }
    };
    if let Some((o, _)) = d.odometry() {
        let level = odometry_level(o.status, d.odometry_silent());
        let status = if d.odometry_silent() {
            "silent"
        } else {
            odometry_status::name(o.status)
        };
        spans.push(Span::styled("   odom", heading()));
        spans.push(Span::raw(format!(
            " v {} {} yaw {} ",
            signed(o.velocity_m_s[0], 3),
            signed(o.velocity_m_s[1], 3),
            signed(o.yaw_rate_rad_s, 2),
        )));
        spans.push(Span::styled(
            format!("{}{status}", level.marker()),
            level_style(level),
        ));
    }
    Line::from(spans)
}

/// An estimate from the legs and the IMU is fine, and so is waiting (standing, holding); one
/// source missing is a warning (the closed loop corrects on less); a silent estimate while the
/// gait publishes it is critical.
fn odometry_level(status: u8, silent: bool) -> Level {
    match status {
        _ if silent => Level::Critical,
        odometry_status::OK | odometry_status::WAITING => Level::Ok,
        _ => Level::Warn,
    }
}

fn ms(us: f32, decimals: usize, width: usize) -> String {
    if us.is_finite() && us >= 0.0 {
        format!("{:>width$.decimals$}", f64::from(us) / 1e3)
    } else {
        format!("{:>width$}", "?")
    }
}

fn process_lines(d: &Dashboard) -> Vec<Line<'static>> {
    let mut lines = vec![Line::from(Span::styled(
        "  process  per ms   max  exec   max drops  flt",
        heading(),
    ))];
    let now = d.now_ns();
    for (name, row) in d.processes() {
        let level = row.level(now);
        let g = &row.diag;
        let name: String = name.chars().take(9).collect();
        lines.push(Line::from(Span::styled(
            format!(
                "{} {name:<9} {} {} {} {} {:>5} {:>4}",
                level.marker(),
                ms(g.period_median_us, 1, 5),
                ms(g.period_max_us, 1, 5),
                ms(g.exec_median_us, 2, 5),
                ms(g.exec_max_us, 2, 5),
                g.msgs_dropped.min(99_999),
                g.faults.min(9999)
            ),
            level_style(level),
        )));
    }
    if lines.len() == 1 {
        lines.push(Line::from(Span::styled(
            "  no diagnostics yet",
            Style::new().add_modifier(Modifier::DIM),
        )));
    }
    lines
}

fn fault_lines(d: &Dashboard, height: usize) -> Vec<Line<'static>> {
    let total = d.faults().count();
    let header = if d.scroll() > 0 {
        format!(
            " faults {}-{} of {total} (Home: newest)",
            d.scroll() + 1,
            (d.scroll() + height.saturating_sub(1)).min(total)
        )
    } else if total == 0 {
        " faults: none".to_string()
    } else {
        format!(" faults ({total}, newest first)")
    };
    let mut lines = vec![Line::from(Span::styled(header, heading()))];
    let now = d.now_ns();
    for f in d.faults().skip(d.scroll()).take(height.saturating_sub(1)) {
        lines.push(Line::from(Span::styled(
            format!(
                "{}{:>5} {}: {}",
                f.level.marker(),
                age_text(now.saturating_sub(f.at_ns)),
                f.source,
                f.text
            ),
            level_style(f.level),
        )));
    }
    lines
}

/// The Commander buttons' names, in the order the teleop's keys press them (r f 1-6).
const BUTTON_NAMES: [(u8, &str); 8] = [
    (buttons::RT, "RT"),
    (buttons::LT, "LT"),
    (buttons::R1, "R1"),
    (buttons::R2, "R2"),
    (buttons::R3, "R3"),
    (buttons::L4, "L4"),
    (buttons::L5, "L5"),
    (buttons::L6, "L6"),
];

/// The teleop's two rows: the selected mode (and SIT or the last STOP), the virtual sticks
/// (left vertical/horizontal, right horizontal, in stick units) and the buttons held, what
/// they command (velocity x y, yaw rate; the body's height follows RT/LT); then the keys.
fn teleop_lines(v: &TeleopView) -> Vec<Line<'static>> {
    let c = &v.command;
    let held: Vec<&str> = BUTTON_NAMES
        .iter()
        .filter(|(bit, _)| v.buttons & bit != 0)
        .map(|(_, name)| *name)
        .collect();
    let mut spans = vec![
        Span::styled("  teleop", heading()),
        Span::raw(format!(" {}", GaitMode::wire_name(c.mode))),
    ];
    if v.control != hexapod_teleop::mapping::Control::Walk {
        spans.push(Span::raw(format!(" sticks {}", v.control.name())));
    }
    for name in motion_flags::names(c.flags) {
        // SIT while driving is worth a look; the STOP after the end is the normal last word.
        let level = if v.done { Level::Ok } else { Level::Warn };
        spans.push(Span::styled(
            format!(" {}", name.to_uppercase()),
            level_style(level),
        ));
    }
    spans.push(Span::raw(format!(
        "  L {:+}/{:+} R {:+}/{:+}  {}  v {} {} yaw {}",
        v.left_v,
        v.left_h,
        v.right_v,
        v.right_h,
        if held.is_empty() {
            "-".to_string()
        } else {
            held.join(" ")
        },
        signed(c.velocity_m_s[0], 3),
        signed(c.velocity_m_s[1], 3),
        signed(c.yaw_rate_rad_s, 2)
    )));
    vec![
        Line::from(spans),
        Line::from(Span::styled(
            TELEOP_HELP,
            Style::new().add_modifier(Modifier::DIM),
        )),
    ]
}

/// The log pane: a header, then the newest lines that fit, oldest first (as `tail` shows them),
/// each with its process.
fn log_lines(d: &Dashboard, height: usize) -> Vec<Line<'static>> {
    let label = d.logs_label().unwrap_or_default();
    let total = d.log_lines().len();
    let header = if d.logs_full() {
        format!(" logs {label}  (l: processes and faults)")
    } else {
        format!(" logs {label}")
    };
    let mut lines = vec![Line::from(Span::styled(header, heading()))];
    if total == 0 {
        lines.push(Line::from(Span::styled(
            "  no log lines yet",
            Style::new().add_modifier(Modifier::DIM),
        )));
        return lines;
    }
    let shown = height.saturating_sub(1).min(total);
    for l in d.log_lines().skip(total - shown) {
        let source: String = l.source.chars().take(LOG_SOURCE_WIDTH).collect();
        let style = if l.marker {
            Style::new().add_modifier(Modifier::DIM)
        } else {
            Style::new()
        };
        lines.push(Line::from(vec![
            Span::styled(format!("{source:<LOG_SOURCE_WIDTH$} "), heading()),
            Span::styled(l.text.clone(), style),
        ]));
    }
    lines
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn signed_values_never_show_a_negative_zero() {
        assert_eq!(signed(-0.0, 3), "+0.000");
        assert_eq!(signed(-0.0004, 3), "+0.000");
        assert_eq!(signed(-0.0006, 3), "-0.001");
        assert_eq!(signed(0.25, 2), "+0.25");
        assert_eq!(signed(-12.5, 1), "-12.5");
        assert_eq!(signed(f64::NAN, 1), "nan");
    }

    #[test]
    fn ages_are_short() {
        assert_eq!(age_text(400_000_000), "0.4s");
        assert_eq!(age_text(12_000_000_000), "12s");
        assert_eq!(age_text(300_000_000_000), "5m");
        assert_eq!(age_text(3 * 3_600_000_000_000), "3h");
    }

    #[test]
    fn a_cell_is_as_wide_as_its_column() {
        let v = ServoView {
            temperature_c: 45,
            load: -1023,
            voltage_dv: 111,
            error_bits: 0xff,
            answering: true,
            last_answer_ns: Some(0),
        };
        let width = |spans: &[Span]| {
            spans
                .iter()
                .map(|s| s.content.chars().count())
                .sum::<usize>()
        };
        assert_eq!(width(&servo_cell(&v, 0)), CELL_WIDTH);
        let off = ServoView {
            answering: false,
            ..v
        };
        assert_eq!(width(&servo_cell(&off, 5_000_000_000)), CELL_WIDTH);
        let never = ServoView {
            answering: false,
            last_answer_ns: None,
            ..v
        };
        assert_eq!(width(&servo_cell(&never, 0)), CELL_WIDTH);
    }
}
