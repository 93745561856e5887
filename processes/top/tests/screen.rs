//! The dashboard's screen through ratatui's `TestBackend`: the grid and the values where the
//! layout puts them at 80x24, each warning in its colour and with its text marker, the fault
//! list's scrolling, the teleop pane and the log pane and where they go, and drawing at any
//! size without a panic.

// Test helpers: a failed step is a failed test.
#![allow(clippy::expect_used)]

use hexapod_teleop::keyboard_core::{KeyEvent, KeyboardCore};
use hexapod_teleop::mapping::MappingConfig;
use hexapod_top::dashboard::{Dashboard, FAULT_LIST_LEN};
use hexapod_top::logtail::LogLine;
use hexapod_top::render::{
    CELL_WIDTH, FIXED_ROWS, LOG_PANE_TALL_ROWS, PROCESS_PANE_WIDTH, TELEOP_HELP, TELEOP_ROWS,
    render, screen_text,
};
use hexapod_top::{demo, rules};
use hexapod_types::{
    FootTargets, GaitMode, ImuSample, JOINTS, MotionCommand, Odometry, ServoStates, feet_flags,
    imu_status, odometry_status, phase, servo_error, write_fixed_text,
};
use ratatui::Terminal;
use ratatui::backend::TestBackend;
use ratatui::buffer::Buffer;
use ratatui::style::{Color, Modifier};

const S: u64 = 1_000_000_000;
/// Rows of the layout at 80x24: title, grid header, six legs, summary, cmd, gait, legs, imu,
/// then the processes and the faults.
const GRID_HEADER_ROW: u16 = 1;
const FIRST_LEG_ROW: u16 = 2;
const SUMMARY_ROW: u16 = 8;
const CMD_ROW: u16 = 9;
const GAIT_ROW: u16 = 10;
const LEGS_ROW: u16 = 11;
const IMU_ROW: u16 = 12;
const BOTTOM_ROW: u16 = 13;
/// Columns of the grid: the leg's label is 4 wide, then one cell per joint.
const LABEL_WIDTH: u16 = 4;

fn draw(d: &Dashboard, width: u16, height: u16) -> Buffer {
    let mut terminal = Terminal::new(TestBackend::new(width, height)).expect("terminal");
    terminal.draw(|f| render(d, f)).expect("draw");
    terminal.backend().buffer().clone()
}

fn row(buf: &Buffer, y: u16) -> String {
    (0..buf.area.width)
        .map(|x| buf.cell((x, y)).map_or(" ", |c| c.symbol()))
        .collect()
}

fn text_at(buf: &Buffer, x: u16, y: u16, len: u16) -> String {
    (x..x + len)
        .map(|x| buf.cell((x, y)).map_or(" ", |c| c.symbol()))
        .collect()
}

fn fg(buf: &Buffer, x: u16, y: u16) -> Color {
    buf.cell((x, y)).expect("cell").fg
}

/// The screen position of servo `index`'s cell: its first column (the marker) and its row.
fn cell_of(index: usize) -> (u16, u16) {
    let (leg, joint) = ((index / 3) as u16, (index % 3) as u16);
    (LABEL_WIDTH + joint * CELL_WIDTH as u16, FIRST_LEG_ROW + leg)
}

/// Offsets inside a cell: marker, temperature ("nnC"), load ("nnn%"), voltage, errors.
const MARKER: u16 = 0;
const TEMPERATURE: u16 = 2;
const LOAD: u16 = 7;
const VOLTAGE: u16 = 12;
const ERRORS: u16 = 18;

/// Servo states where every servo has its own temperature (30 + index), load (10 % x joint)
/// and voltage, all answering, nothing near a threshold.
fn distinct_states() -> ServoStates {
    let mut s = ServoStates::default();
    for i in 0..JOINTS {
        s.temperature_c[i] = 30 + i as u8;
        s.load[i] = [0, 102, -205][i % 3];
        s.voltage_dv[i] = 110 + (i % 4) as u8;
        s.online[i] = 1;
    }
    s
}

fn fed(states: &ServoStates) -> Dashboard {
    let mut d = Dashboard::new();
    d.on_servo_states(states, S);
    d.tick(S);
    d
}

#[test]
fn the_grid_and_its_values_are_where_they_belong_at_80x24() {
    let d = fed(&distinct_states());
    let buf = draw(&d, 80, 24);
    let header = row(&buf, GRID_HEADER_ROW);
    assert!(header.starts_with("leg "), "{header}");
    for (j, name) in ["coxa", "femur", "tibia"].iter().enumerate() {
        let x = LABEL_WIDTH + j as u16 * CELL_WIDTH as u16 + 1;
        assert_eq!(text_at(&buf, x, GRID_HEADER_ROW, name.len() as u16), *name);
    }
    for (leg, name) in ["LF", "LM", "LR", "RF", "RM", "RR"].iter().enumerate() {
        assert_eq!(text_at(&buf, 0, FIRST_LEG_ROW + leg as u16, 2), *name);
    }
    for i in 0..JOINTS {
        let (x, y) = cell_of(i);
        assert_eq!(
            text_at(&buf, x + TEMPERATURE, y, 4),
            format!("{:>3}C", 30 + i),
            "servo {i}"
        );
        assert_eq!(
            text_at(&buf, x + LOAD, y, 4),
            ["  0%", " 10%", " 20%"][i % 3],
            "servo {i}: {}",
            row(&buf, y)
        );
        let v = 110 + (i % 4);
        assert_eq!(
            text_at(&buf, x + VOLTAGE, y, 5),
            format!("{}.{}V", v / 10, v % 10),
            "servo {i}"
        );
        assert_eq!(text_at(&buf, x + ERRORS, y, 2), "ok");
        assert_eq!(text_at(&buf, x + MARKER, y, 1), " ", "nothing to mark");
        assert_eq!(fg(&buf, x + TEMPERATURE, y), Color::Reset);
    }
    let summary = row(&buf, SUMMARY_ROW);
    assert!(summary.contains("supply 11.0 V (LF coxa)"), "{summary}");
    assert!(summary.contains("hottest 47 C (RR tibia)"), "{summary}");
    assert!(summary.contains("answering 18/18"), "{summary}");
    // The grid fits: nothing of it is cut at 80 columns.
    let last = row(&buf, FIRST_LEG_ROW + 5);
    assert!(
        last.trim_end().len() <= 80 && last.contains("47C"),
        "{last}"
    );
}

#[test]
fn the_command_stands_against_what_the_gait_plans() {
    let mut d = Dashboard::new();
    let cmd = MotionCommand {
        velocity_m_s: [0.08, -0.02],
        yaw_rate_rad_s: 0.3,
        mode: GaitMode::BalanceWalk as u8,
        ..MotionCommand::default()
    };
    let mut feet = FootTargets {
        body_velocity_m_s: [0.05, -0.01],
        body_yaw_rate_rad_s: 0.25,
        legs_allowed_in_air: 2,
        mode: GaitMode::Combined as u8,
        flags: feet_flags::HOLDING | feet_flags::SLOWED,
        ..FootTargets::default()
    };
    feet.phase[1] = phase::SWING;
    feet.phase[5] = phase::SWING;
    d.on_command(&cmd, S);
    d.on_feet(&feet, S);
    d.tick(S);
    let buf = draw(&d, 80, 24);
    let c = row(&buf, CMD_ROW);
    assert!(c.contains("cmd"), "{c}");
    assert!(c.contains("+0.080 -0.020 m/s"), "{c}");
    assert!(c.contains("yaw +0.30 rad/s"), "{c}");
    assert!(c.contains("balance-walk"), "{c}");
    let g = row(&buf, GAIT_ROW);
    assert!(g.contains("gait"), "{g}");
    assert!(g.contains("+0.050 -0.010 m/s"), "{g}");
    assert!(g.contains("yaw +0.25 rad/s"), "{g}");
    assert!(g.contains("combined"), "{g}");
    let l = row(&buf, LEGS_ROW);
    assert!(l.contains("in air LM RR  quota 2"), "{l}");
    // The worst flag first, each with its marker and colour.
    assert!(l.contains("XHOLDING  !SLOWED"), "{l}");
    let x = l.find("XHOLDING").expect("holding") as u16;
    assert_eq!(fg(&buf, x + 1, LEGS_ROW), Color::Red);
    let x = l.find("!SLOWED").expect("slowed") as u16;
    assert_eq!(fg(&buf, x + 1, LEGS_ROW), Color::Yellow);
    // A gait chosen, the body posed, a leg held up: said, on the same 80 columns.
    let posed = FootTargets {
        gait: hexapod_types::GaitChoice::Tripod as u8,
        body_rpy_rad: [0.0, 0.05, 0.0],
        single_leg: 2,
        ..feet
    };
    d.on_feet(&posed, S);
    let buf = draw(&d, 80, 24);
    let g = row(&buf, GAIT_ROW);
    assert!(g.trim_end().ends_with("combined  posed  LM up"), "{g}");
    assert!(row(&buf, LEGS_ROW).contains("quota 2 tripod"));
    // A leg parked for a failed servo: a warning on the gait row and its flag on the legs row;
    // two failed legs are critical.
    let parked = FootTargets {
        parked_leg: 4,
        flags: hexapod_types::feet_flags::LEG_PARKED,
        ..feet
    };
    d.on_feet(&parked, S);
    let buf = draw(&d, 80, 24);
    let g = row(&buf, GAIT_ROW);
    assert!(g.trim_end().ends_with("combined  !RF parked"), "{g}");
    let x = g.find("!RF parked").expect("parked") as u16;
    assert_eq!(fg(&buf, x + 1, GAIT_ROW), Color::Yellow);
    assert!(row(&buf, LEGS_ROW).contains("!LEG_PARKED"));
    let faulty = FootTargets {
        flags: hexapod_types::feet_flags::LEGS_FAULTY,
        ..feet
    };
    d.on_feet(&faulty, S);
    let buf = draw(&d, 80, 24);
    let l = row(&buf, LEGS_ROW);
    let x = l.find("XLEGS_FAULTY").expect("faulty") as u16;
    assert_eq!(fg(&buf, x + 1, LEGS_ROW), Color::Red);
    d.on_feet(&feet, S);
    let buf = draw(&d, 80, 24);
    assert!(!row(&buf, GAIT_ROW).contains("posed"));
    assert!(!row(&buf, LEGS_ROW).contains("tripod"));
    // Silent for a second: both say so.
    d.tick(2 * S);
    let buf = draw(&d, 80, 24);
    assert!(row(&buf, CMD_ROW).contains("X silent"));
    assert!(row(&buf, GAIT_ROW).contains("X silent"));
}

#[test]
fn the_odometry_estimate_is_on_the_imu_line_with_its_status() {
    // Without an estimator nothing is said about one.
    let mut d = Dashboard::new();
    d.on_imu(
        &ImuSample {
            status: imu_status::OK,
            ..ImuSample::default()
        },
        S,
    );
    d.tick(S);
    assert!(!row(&draw(&d, 80, 24), IMU_ROW).contains("odom"));

    // Each status: ok and waiting plain, one source short a warning, silent critical.
    for (status, name, colour) in [
        (odometry_status::OK, " ok", Color::Reset),
        (odometry_status::WAITING, " waiting", Color::Reset),
        (odometry_status::LEGS_ONLY, "!legs_only", Color::Yellow),
        (odometry_status::FEW_FEET, "!few_feet", Color::Yellow),
        (odometry_status::STALE, "!stale", Color::Yellow),
    ] {
        let odometry = Odometry {
            velocity_m_s: [0.071, -0.004],
            yaw_rate_rad_s: -0.12,
            status,
            ..Odometry::default()
        };
        d.on_odometry(&odometry, S);
        d.tick(S);
        let buf = draw(&d, 80, 24);
        let line = row(&buf, IMU_ROW);
        assert!(line.contains("imu"), "{line}");
        assert!(
            line.contains(&format!("odom v +0.071 -0.004 yaw -0.12 {name}")),
            "{line}"
        );
        let x = line.rfind(name.trim()).expect("status") as u16;
        assert_eq!(fg(&buf, x, IMU_ROW), colour, "{name}: {line}");
    }
    // The estimate stops (the IMU goes on): critical.
    d.on_imu(
        &ImuSample {
            status: imu_status::OK,
            ..ImuSample::default()
        },
        2 * S,
    );
    d.tick(2 * S);
    let buf = draw(&d, 80, 24);
    let line = row(&buf, IMU_ROW);
    let x = line.find("Xsilent").unwrap_or_else(|| panic!("{line}")) as u16;
    assert_eq!(fg(&buf, x, IMU_ROW), Color::Red);
}

#[test]
fn a_hot_servo_is_yellow_then_red_and_marked() {
    let mut s = distinct_states();
    s.temperature_c[13] = rules::TEMPERATURE_WARN_C + 5;
    let buf = draw(&fed(&s), 80, 24);
    let (x, y) = cell_of(13);
    assert_eq!(text_at(&buf, x + TEMPERATURE, y, 4), " 65C");
    assert_eq!(fg(&buf, x + TEMPERATURE + 1, y), Color::Yellow);
    assert_eq!(text_at(&buf, x + MARKER, y, 1), "!");
    assert_eq!(fg(&buf, x + MARKER, y), Color::Yellow);
    // Its neighbours are not marked.
    let (nx, ny) = cell_of(12);
    assert_eq!(text_at(&buf, nx + MARKER, ny, 1), " ");
    assert!(row(&buf, SUMMARY_ROW).contains("!hottest 65 C (RM femur)"));

    s.temperature_c[13] = rules::TEMPERATURE_CRITICAL_C;
    let buf = draw(&fed(&s), 80, 24);
    assert_eq!(fg(&buf, x + TEMPERATURE + 1, y), Color::Red);
    assert_eq!(text_at(&buf, x + MARKER, y, 1), "X");
    assert!(
        buf.cell((x + TEMPERATURE + 1, y))
            .expect("cell")
            .modifier
            .contains(Modifier::BOLD)
    );
}

#[test]
fn an_overloaded_servo_is_red_and_marked() {
    let mut s = distinct_states();
    s.error_bits[8] = servo_error::OVERLOAD;
    s.load[8] = -1010;
    let buf = draw(&fed(&s), 80, 24);
    let (x, y) = cell_of(8);
    assert_eq!(text_at(&buf, x + ERRORS, y, 2), "O ");
    assert_eq!(fg(&buf, x + ERRORS, y), Color::Red);
    assert_eq!(text_at(&buf, x + MARKER, y, 1), "X");
    assert_eq!(fg(&buf, x + MARKER, y), Color::Red);
    // 1010 of 1023 is 99 %, over the 80 % warning.
    assert_eq!(text_at(&buf, x + LOAD, y, 4), " 99%");
    assert_eq!(fg(&buf, x + LOAD + 1, y), Color::Yellow);
    // The fault list tells it, in red.
    let (fx, fy) = (PROCESS_PANE_WIDTH, BOTTOM_ROW + 1);
    let entry = text_at(&buf, fx, fy, 80 - fx);
    assert!(entry.contains("LR tibia: overload"), "{entry}");
    assert_eq!(fg(&buf, fx, fy), Color::Red);
}

#[test]
fn a_checksum_error_only_warns() {
    let mut s = distinct_states();
    s.error_bits[0] = servo_error::CHECKSUM;
    let buf = draw(&fed(&s), 80, 24);
    let (x, y) = cell_of(0);
    assert_eq!(text_at(&buf, x + ERRORS, y, 1), "C");
    assert_eq!(fg(&buf, x + ERRORS, y), Color::Yellow);
    assert_eq!(text_at(&buf, x + MARKER, y, 1), "!");
}

#[test]
fn a_silent_servo_is_red_and_says_when_it_last_answered() {
    let mut d = Dashboard::new();
    d.on_servo_states(&distinct_states(), S);
    let mut s = distinct_states();
    s.online[9] = 0;
    d.on_servo_states(&s, 3 * S);
    d.tick(3 * S);
    let buf = draw(&d, 80, 24);
    let (x, y) = cell_of(9);
    let cell = text_at(&buf, x, y, CELL_WIDTH as u16);
    assert!(cell.starts_with("X off  last 2.0s ago"), "{cell}");
    assert_eq!(fg(&buf, x, y), Color::Red);
    assert_eq!(fg(&buf, x + 2, y), Color::Red);
    assert!(row(&buf, SUMMARY_ROW).contains("Xanswering 17/18"));
    // The others still show their values.
    let (ox, oy) = cell_of(10);
    assert_eq!(text_at(&buf, ox + TEMPERATURE, oy, 4), " 40C");
}

#[test]
fn every_servo_is_off_when_the_states_stop() {
    let mut d = fed(&distinct_states());
    d.tick(S + rules::STREAM_SILENT_NS + 1);
    let buf = draw(&d, 80, 24);
    for i in 0..JOINTS {
        let (x, y) = cell_of(i);
        assert_eq!(text_at(&buf, x, y, 5), "X off", "servo {i}");
        assert_eq!(fg(&buf, x, y), Color::Red);
    }
    assert!(row(&buf, SUMMARY_ROW).contains("answering 0/18"));
    let empty = draw(&Dashboard::new(), 80, 24);
    let (x, y) = cell_of(0);
    assert!(text_at(&empty, x, y, CELL_WIDTH as u16).contains("never answered"));
    assert!(row(&empty, SUMMARY_ROW).contains("no servo states yet"));
}

#[test]
fn a_low_voltage_is_yellow_then_red_and_marked() {
    let mut s = distinct_states();
    s.voltage_dv = [rules::VOLTAGE_WARN_DV - 1; JOINTS];
    let buf = draw(&fed(&s), 80, 24);
    let (x, y) = cell_of(5);
    assert_eq!(text_at(&buf, x + VOLTAGE, y, 5), "10.4V");
    assert_eq!(fg(&buf, x + VOLTAGE, y), Color::Yellow);
    assert_eq!(text_at(&buf, x + MARKER, y, 1), "!");
    let summary = row(&buf, SUMMARY_ROW);
    assert!(summary.starts_with("!supply 10.4 V"), "{summary}");
    assert_eq!(fg(&buf, 0, SUMMARY_ROW), Color::Yellow);

    s.voltage_dv = [rules::VOLTAGE_CRITICAL_DV - 1; JOINTS];
    let buf = draw(&fed(&s), 80, 24);
    assert_eq!(text_at(&buf, x + VOLTAGE, y, 5), " 9.5V");
    assert_eq!(fg(&buf, x + VOLTAGE + 1, y), Color::Red);
    assert_eq!(text_at(&buf, x + MARKER, y, 1), "X");
    assert!(row(&buf, SUMMARY_ROW).starts_with("Xsupply 9.5 V"));
}

#[test]
fn processes_show_their_timing_drops_and_faults() {
    let mut d = Dashboard::new();
    let mut g = demo::diagnostics("gait", 20.0, 1);
    d.on_diagnostics(&g, S);
    g.header.seq = 2;
    g.msgs_dropped = 7;
    g.faults = 2;
    write_fixed_text(&mut g.last_fault, "command stale");
    d.on_diagnostics(&g, 2 * S);
    d.on_diagnostics(&demo::diagnostics("ik", 20.0, 1), 2 * S);
    d.tick(2 * S);
    let buf = draw(&d, 80, 24);
    let rows: Vec<String> = (BOTTOM_ROW..24)
        .map(|y| text_at(&buf, 0, y, PROCESS_PANE_WIDTH))
        .collect();
    assert!(rows[0].contains("process"), "{rows:?}");
    let gait = rows
        .iter()
        .position(|r| r.contains("gait"))
        .expect("gait row");
    // Median period 20.0 ms, max 26.0 ms, exec 0.04 / 0.18 ms, 7 drops, 2 faults.
    let cols: Vec<&str> = rows[gait].split_whitespace().collect();
    assert_eq!(
        cols,
        ["!", "gait", "20.0", "26.0", "0.04", "0.18", "7", "2"]
    );
    assert_eq!(fg(&buf, 0, BOTTOM_ROW + gait as u16), Color::Yellow);
    let ik = rows.iter().position(|r| r.contains("ik")).expect("ik row");
    assert!(rows[ik].starts_with("  ik "), "{}", rows[ik]);
    let faults = text_at(
        &buf,
        PROCESS_PANE_WIDTH,
        BOTTOM_ROW + 1,
        80 - PROCESS_PANE_WIDTH,
    );
    assert!(faults.contains("gait: command stale"), "{faults}");
    // Three seconds without a report: red X.
    d.tick(2 * S + 3 * S + 1);
    let buf = draw(&d, 80, 24);
    let ik_row = text_at(&buf, 0, BOTTOM_ROW + ik as u16, PROCESS_PANE_WIDTH);
    assert!(ik_row.starts_with("X ik"), "{ik_row}");
    assert_eq!(fg(&buf, 0, BOTTOM_ROW + ik as u16), Color::Red);
}

#[test]
fn the_fault_list_scrolls_newest_first_and_is_bounded() {
    let mut d = Dashboard::new();
    for k in 0..100u64 {
        d.note(k * S, format!("n{k}"));
    }
    d.tick(100 * S);
    let pane = |d: &Dashboard| -> Vec<String> {
        let buf = draw(d, 80, 24);
        (BOTTOM_ROW..24)
            .map(|y| text_at(&buf, PROCESS_PANE_WIDTH, y, 80 - PROCESS_PANE_WIDTH))
            .collect()
    };
    let p = pane(&d);
    assert!(
        p[0].contains(&format!("faults ({FAULT_LIST_LEN}, newest first)")),
        "{p:?}"
    );
    assert!(p[1].contains("top: n99"), "{p:?}");
    assert!(p[2].contains("top: n98"), "{p:?}");
    assert!(p[1].contains("1.0s"), "its age: {p:?}");
    let shown = 24 - BOTTOM_ROW as usize - 1;
    assert!(
        p[shown].contains(&format!("top: n{}", 100 - shown)),
        "{p:?}"
    );
    d.scroll_faults(5);
    let p = pane(&d);
    assert!(
        p[0].contains(&format!("faults 6-{} of 64", 5 + shown)),
        "{p:?}"
    );
    assert!(p[1].contains("top: n94"), "{p:?}");
    d.scroll_faults(1000);
    let p = pane(&d);
    // The oldest kept is the 64th newest: n36; nothing older is left.
    assert!(p[1].contains("top: n36"), "{p:?}");
    assert!(p.iter().all(|l| !l.contains("top: n35")), "{p:?}");
}

/// A teleop view after `keys` at 1 s, through the real keyboard core.
fn teleop_after(keys: &[u8]) -> hexapod_teleop::keyboard_core::TeleopView {
    let mut core = KeyboardCore::new(MappingConfig::default());
    core.on_event(KeyEvent::Keys {
        bytes: keys,
        now_ns: S,
    });
    core.view(S)
}

fn log_line(source: &str, text: &str) -> LogLine {
    LogLine {
        source: source.to_string(),
        text: text.to_string(),
        marker: false,
    }
}

#[test]
fn the_teleop_pane_shows_sticks_mode_command_and_keys_and_the_processes_still_fit() {
    let mut d = demo::walking(3);
    // Forward two steps, sidestep left one, turn right one, balance-walk (L5), RT held.
    d.set_teleop(Some(teleop_after(b"wwaE5r")));
    let buf = draw(&d, 80, 24);
    let title = row(&buf, 0);
    assert!(
        title.contains("Esc quit") && !title.contains("q quit"),
        "{title}"
    );
    let pane = row(&buf, FIXED_ROWS);
    assert!(pane.starts_with("  teleop balance-walk"), "{pane}");
    assert!(pane.contains("L +40/-20 R +0/+20"), "{pane}");
    assert!(pane.contains("  RT L5  "), "the buttons held: {pane}");
    // Left stick up and left: forward and to the left (+y); right stick right: turn right.
    let command = pane.split("  v ").nth(1).expect("the command");
    let words: Vec<&str> = command.split_whitespace().collect();
    assert_eq!(words.len(), 4, "whole at 80 columns: {pane}");
    assert!(
        words[0].starts_with("+0.0") && words[0] != "+0.000",
        "{pane}"
    );
    assert!(
        words[1].starts_with("+0.0") && words[1] != "+0.000",
        "{pane}"
    );
    assert_eq!(words[2], "yaw");
    assert!(words[3].starts_with("-0."), "{pane}");
    assert_eq!(row(&buf, FIXED_ROWS + 1).trim_end(), TELEOP_HELP);
    assert!(TELEOP_HELP.chars().count() <= 80);
    for key in [
        "w/s", "a/d", "q/e", "t/g", "r/f", "1 sticks", "2 gait", "3-6", "space", "Esc quit",
    ] {
        assert!(TELEOP_HELP.contains(key), "{key}");
    }
    // The processes' pane moved down by the pane's rows, and every process of the set is there.
    let bottom = FIXED_ROWS + TELEOP_ROWS;
    assert!(
        row(&buf, bottom).contains("process"),
        "{}",
        row(&buf, bottom)
    );
    for (name, _) in demo::PROCESSES {
        assert!(
            (bottom + 1..24).any(|y| text_at(&buf, 0, y, PROCESS_PANE_WIDTH).contains(name)),
            "{name} is on the screen:\n{}",
            screen_text(&buf)
        );
    }
    // The grid and the command lines are where they always are.
    assert!(row(&buf, CMD_ROW).contains("cmd"));
    assert!(row(&buf, GRID_HEADER_ROW).starts_with("leg "));
}

#[test]
fn the_teleop_pane_tells_sit_and_the_last_stop() {
    let mut d = Dashboard::new();
    // L6 toggles sitting.
    d.set_teleop(Some(teleop_after(b"6")));
    let pane = row(&draw(&d, 80, 24), FIXED_ROWS);
    assert!(pane.contains("SIT"), "{pane}");
    let x = pane.find("SIT").expect("sit") as u16;
    assert_eq!(fg(&draw(&d, 80, 24), x, FIXED_ROWS), Color::Yellow);
    let mut core = KeyboardCore::new(MappingConfig::default());
    core.on_event(KeyEvent::Keys {
        bytes: b"ww\x1b",
        now_ns: S,
    });
    d.set_teleop(Some(core.view(S)));
    let pane = row(&draw(&d, 80, 24), FIXED_ROWS);
    assert!(
        pane.contains("keep STOP") && pane.contains("v +0.000 +0.000"),
        "{pane}"
    );
    // Without the teleop, no pane: the processes are where they were.
    d.set_teleop(None);
    let buf = draw(&d, 80, 24);
    assert!(row(&buf, BOTTOM_ROW).contains("process"));
    assert!(row(&buf, 0).contains("q quit"));
}

#[test]
fn the_log_pane_needs_l_at_80x24_and_takes_the_bottom_rows_when_tall() {
    let mut d = demo::walking(3);
    let plain = screen_text(&draw(&d, 80, 24));
    d.enable_logs("/run/x");
    for k in 0..30 {
        d.on_log_line(log_line("gait", &format!("line {k}")));
    }
    d.on_log_line(LogLine {
        marker: true,
        ..log_line("launch", "(log truncated: reading it again from its start)")
    });
    // 80x24: the processes and faults as before, the title says `l logs`.
    let buf = draw(&d, 80, 24);
    assert!(row(&buf, 0).contains("l logs"), "{}", row(&buf, 0));
    assert_eq!(
        screen_text(&buf).lines().skip(1).collect::<Vec<_>>(),
        plain.lines().skip(1).collect::<Vec<_>>(),
        "nothing but the title changed"
    );
    // `l`: the log pane has the lower part, newest last, each line with its process.
    assert!(d.toggle_logs());
    let buf = draw(&d, 80, 24);
    let header = row(&buf, BOTTOM_ROW);
    assert!(
        header.contains("logs /run/x") && header.contains("l: processes"),
        "{header}"
    );
    let last = row(&buf, 23);
    assert!(last.starts_with("launch    (log truncated"), "{last}");
    assert!(
        buf.cell((10, 23))
            .expect("cell")
            .modifier
            .contains(Modifier::DIM),
        "a marker is dim"
    );
    assert!(
        row(&buf, 22).starts_with("gait      line 29"),
        "{}",
        row(&buf, 22)
    );
    let shown = (BOTTOM_ROW + 1..24)
        .filter(|&y| row(&buf, y).starts_with("gait"))
        .count();
    assert_eq!(
        shown,
        usize::from(24 - BOTTOM_ROW - 2),
        "the newest that fit"
    );
    assert!(!screen_text(&buf).contains("process  per ms"));
    // Tall enough: both, the processes on top with their usual rows, the logs below.
    assert!(d.toggle_logs());
    let rows = FIXED_ROWS + LOG_PANE_TALL_ROWS;
    let buf = draw(&d, 80, rows);
    assert!(row(&buf, BOTTOM_ROW).contains("process"));
    let log_header = (0..rows)
        .find(|&y| row(&buf, y).starts_with(" logs /run/x"))
        .expect("the log pane");
    assert!(
        log_header > BOTTOM_ROW + 8,
        "below the processes: {log_header}"
    );
    assert!(
        row(&buf, rows - 1).starts_with("launch"),
        "{}",
        row(&buf, rows - 1)
    );
    // One row less: no room beside the processes, the pane waits for `l`.
    let buf = draw(&d, 80, rows - 1);
    assert!(!screen_text(&buf).contains(" logs /run/x"));
}

#[test]
fn a_log_pane_with_nothing_yet_says_so_and_long_lines_are_clipped() {
    let mut d = Dashboard::new();
    d.enable_logs("/run/y");
    d.toggle_logs();
    assert!(screen_text(&draw(&d, 80, 24)).contains("no log lines yet"));
    d.on_log_line(log_line("a-very-long-process-name", &"x".repeat(2000)));
    let buf = draw(&d, 80, 24);
    let last = row(&buf, BOTTOM_ROW + 1);
    assert!(last.starts_with("a-very-lo x"), "{last}");
    assert_eq!(last.chars().count(), 80);
}

#[test]
fn drawing_at_any_size_never_panics() {
    let mut teleop = demo::teleop();
    teleop.on_log_line(log_line("wide", &"日本語のログ".repeat(50)));
    let mut full = demo::teleop();
    full.toggle_logs();
    let dashboards = [
        Dashboard::new(),
        demo::walking(2),
        demo::troubled(),
        teleop,
        full,
    ];
    for d in &dashboards {
        for (w, h) in [
            (1, 1),
            (2, 1),
            (1, 2),
            (20, 5),
            (40, 10),
            (79, 23),
            (80, 24),
            (81, 25),
            (200, 60),
            (500, 200),
        ] {
            let buf = draw(d, w, h);
            assert_eq!((buf.area.width, buf.area.height), (w, h));
        }
    }
}

#[test]
fn the_troubled_screen_tells_each_trouble_in_text() {
    let buf = draw(&demo::troubled(), 80, 24);
    // Monochrome: the markers alone tell the hot (!), the overloaded and the silent (X).
    let (x, y) = cell_of(13);
    assert_eq!(text_at(&buf, x, y, 1), "!");
    let (x, y) = cell_of(8);
    assert_eq!(text_at(&buf, x, y, 1), "X");
    let (x, y) = cell_of(9);
    assert_eq!(text_at(&buf, x, y, 5), "X off");
    // The fault list's texts are cut at 80 columns; a wider terminal shows them whole.
    let wide = screen_text(&draw(&demo::troubled(), 120, 30));
    assert!(wide.contains("servo: RF coxa stopped answering"), "{wide}");
    assert!(wide.contains("servo: LR tibia: overload"), "{wide}");
    assert!(wide.contains("launch:plant: killed by signal 9"), "{wide}");
    assert!(wide.contains("gait: leg LR kept its last target"), "{wide}");
}

/// The README's captures are these screens: regenerate them with
/// `cargo run -p hexapod-top --example screen [-- teleop | logs]` when the layout changes.
#[test]
fn the_readme_shows_the_current_screens() {
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md"))
        .expect("README.md");
    let mut logs = demo::teleop();
    logs.toggle_logs();
    for (name, d) in [
        ("", demo::troubled()),
        ("teleop", demo::teleop()),
        ("logs", logs),
    ] {
        let capture: String = screen_text(&draw(&d, 80, 24))
            .lines()
            .map(|l| format!("{}\n", l.trim_end()))
            .collect();
        assert!(
            readme.contains(&format!("```text\n{capture}```")),
            "README.md's capture `{name}` is out of date; put this in its place:\n{capture}"
        );
    }
}
