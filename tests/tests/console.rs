//! The operator's console on a real terminal (issue 18, "Shown by"), read back as a terminal
//! would show it (the `vt100` crate parses the bytes into a screen of cells with colours):
//!
//! - the teleop set (`hexapod-launch launch/teleop.toml`) on an 80x24 pseudo-terminal, driven
//!   with typed keys: the dashboard's servo grid and status are on the screen, the others'
//!   output is in its log pane (not on the terminal), no line starts past column 0 for want of
//!   a carriage return (the staircase), and the recording shows that the robot walked where the
//!   keys said;
//! - servos made hot, overloaded and silent by the sim's `servo_fault` event, on both faces of
//!   the sim (the plant's services; the emulated AX-12A on a pty read by the real servo-bus):
//!   the dashboard shows each in the critical colour, with its own marking.

// Test helpers: a failed step is a failed test.
#![allow(clippy::expect_used, clippy::unwrap_used)]

use std::process::Command;
use std::time::{Duration, Instant};

use hexapod_recorder::{AnyMessage, TopicFilter, read_recording};
use hexapod_test_support::{OnPty, Proc, TestDomain, bare_newlines, find_bin};
use hexapod_tests::sim_run::{find_binaries, workspace_root};
use hexapod_types::ipc::Ipc;
use hexapod_types::{RobotDescription, SimControl, services, servo_fault, sim_command};

const ROWS: u16 = 24;
const COLS: u16 = 80;

/// The screen the bytes so far make on a `ROWS` x `COLS` terminal.
fn screen(bytes: &[u8]) -> vt100::Screen {
    let mut parser = vt100::Parser::new(ROWS, COLS, 0);
    parser.process(bytes);
    parser.screen().clone()
}

/// Waits until the screen satisfies `pred`; panics with the screen's text after `limit`.
fn wait_screen(
    pty: &OnPty,
    what: &str,
    limit: Duration,
    pred: impl Fn(&vt100::Screen) -> bool,
) -> vt100::Screen {
    let start = Instant::now();
    loop {
        let s = screen(&pty.bytes());
        if pred(&s) {
            return s;
        }
        assert!(
            start.elapsed() < limit,
            "waited {limit:?} for {what}; the screen shows:\n{}",
            s.contents()
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

fn row_text(s: &vt100::Screen, row: u16) -> String {
    s.contents_between(row, 0, row, COLS)
}

fn no_staircase(bytes: &[u8]) {
    if let Some(&i) = bare_newlines(bytes).first() {
        panic!(
            "a bare newline at byte {i} (the next line starts past column 0): {:?}",
            String::from_utf8_lossy(&bytes[i.saturating_sub(80)..=i])
        );
    }
}

#[test]
fn the_teleop_set_on_a_terminal_shows_the_console_walks_on_keys_and_never_staircases() {
    let bin = find_binaries().expect("the sim set's binaries");
    find_bin("hexapod-top").expect("hexapod-top");
    let root = workspace_root();
    let logs = tempfile::tempdir().expect("a log folder");
    let domain = TestDomain::new("console-teleop");
    let mut cmd = Command::new(bin.join("hexapod-launch"));
    cmd.current_dir(&root)
        .arg(root.join("launch/teleop.toml"))
        .arg("--logs")
        .arg(logs.path())
        .arg("--domain")
        .arg(domain.name())
        .env_remove("HEXAPOD_DOMAIN")
        .env_remove("NO_COLOR")
        .env("TERM", "xterm-256color");
    let mut pty = OnPty::spawn(&cmd, ROWS, COLS);

    // The console is up, the servos answer, the gait plans: the robot has stood up.
    let limit = Duration::from_secs(60);
    let up = wait_screen(&pty, "the dashboard with answering servos", limit, |s| {
        let t = s.contents();
        t.contains("hexapod-top") && t.contains("coxa") && t.contains("answering 18/18")
    });
    assert!(
        up.alternate_screen(),
        "the dashboard draws on the alternate screen"
    );
    wait_screen(&pty, "the gait's plan", limit, |s| {
        s.contents()
            .lines()
            .any(|l| l.trim_start().starts_with("gait v"))
    });
    std::thread::sleep(Duration::from_secs(2));

    // Three presses of w: the left stick up three steps; it stays there (a terminal has no
    // key releases).
    for _ in 0..3 {
        pty.type_keys(b"w");
        std::thread::sleep(Duration::from_millis(150));
    }
    let walking = wait_screen(&pty, "a forward command", Duration::from_secs(10), |s| {
        s.contents()
            .lines()
            .any(|l| l.trim_start().starts_with("cmd  v +0.") && !l.contains("+0.000 +0.000"))
    });
    // Every row of the servo grid is there, each servo answering.
    let text = walking.contents();
    for leg in ["LF", "LM", "LR", "RF", "RM", "RR"] {
        let row = text
            .lines()
            .find(|l| l.starts_with(leg))
            .unwrap_or_else(|| panic!("no {leg} row:\n{text}"));
        assert_eq!(row.matches('C').count(), 3, "three temperatures: {row}");
        assert!(!row.contains(" off "), "{row}");
    }
    eprintln!("the console while walking:\n{text}");

    // `l`: the others' output, kept off the terminal by the launcher, is in the log pane.
    pty.type_keys(b"l");
    let logs_shown = wait_screen(&pty, "the log pane", Duration::from_secs(10), |s| {
        let t = s.contents();
        let Some(pane) = t.split("\n logs ").nth(1) else {
            return false;
        };
        // The launcher's own log and the set's processes, by their names in teleop.toml.
        let names = [
            "launch ", "record ", "ik ", "gait ", "imu ", "plant ", "live ",
        ];
        pane.lines()
            .filter(|l| names.iter().any(|n| l.starts_with(n)))
            .count()
            >= 3
    });
    eprintln!("the log pane:\n{}", logs_shown.contents());
    std::thread::sleep(Duration::from_secs(5));

    // Space centres the sticks, Esc quits: the set ends with the console, status 0.
    pty.type_keys(b" ");
    std::thread::sleep(Duration::from_secs(1));
    pty.type_keys(b"\x1b");
    let status = pty.wait_exit(Duration::from_secs(60));
    let bytes = pty.bytes();
    assert_eq!(status.code(), Some(0), "{}", pty.text());
    no_staircase(&bytes);
    let after = screen(&bytes);
    assert!(
        !after.alternate_screen(),
        "the console left the alternate screen"
    );

    // The recording: commands forward, then a stop last; the body walked forward.
    let run_dir = std::fs::read_dir(logs.path())
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .find(|p| p.is_dir() && !p.is_symlink())
        .expect("a run folder");
    let rec = read_recording(&run_dir.join("run.mcap"), &TopicFilter::all()).expect("recording");
    let commands: Vec<_> = rec
        .messages
        .iter()
        .filter_map(|m| match m.message {
            AnyMessage::MotionCommand(c) => Some(c),
            _ => None,
        })
        .collect();
    assert!(
        commands.iter().any(|c| c.velocity_m_s[0] > 0.0),
        "a forward command was recorded"
    );
    let last = commands.last().expect("commands");
    assert!(
        last.is_stop() && last.velocity_m_s == [0.0, 0.0] && last.yaw_rate_rad_s == 0.0,
        "the last command is a stop: {last:?}"
    );
    let truths: Vec<_> = rec
        .messages
        .iter()
        .filter_map(|m| match m.message {
            AnyMessage::BodyTruth(t) => Some(t),
            _ => None,
        })
        .collect();
    let (first, end) = (truths.first().unwrap(), truths.last().unwrap());
    let forward = end.position_m[0] - first.position_m[0];
    let sideways = (end.position_m[1] - first.position_m[1]).abs();
    assert!(
        forward > 0.1 && sideways < forward / 3.0,
        "the robot walked forward: {forward:.3} m forward, {sideways:.3} m sideways"
    );
    assert!(truths.iter().all(|t| t.fallen == 0), "no fall");
}

/// Which face of the sim the dashboard reads.
#[derive(Debug, Clone, Copy)]
enum Face {
    /// The plant publishes ServoStates itself.
    Services,
    /// The plant emulates the AX-12A on a pty; the real servo-bus reads them.
    Wire,
}

/// The cell of servo `(leg, joint)` in the dashboard's grid: its row (found by the leg's name)
/// and its columns (from the joint names in the header row).
fn cell(s: &vt100::Screen, leg: &str, joint: usize) -> (u16, std::ops::Range<u16>) {
    let rows: Vec<String> = (0..ROWS).map(|r| row_text(s, r)).collect();
    let header = rows
        .iter()
        .position(|r| r.starts_with("leg ") && r.contains("coxa"))
        .unwrap_or_else(|| panic!("no grid header:\n{}", s.contents()));
    let starts: Vec<u16> = ["coxa", "femur", "tibia"]
        .iter()
        .map(|n| rows[header].find(n).expect("joint name") as u16 - 3)
        .collect();
    let row = rows
        .iter()
        .position(|r| r.starts_with(leg))
        .unwrap_or_else(|| panic!("no {leg} row:\n{}", s.contents())) as u16;
    let end = starts.get(joint + 1).copied().unwrap_or(COLS);
    (row, starts[joint]..end)
}

fn cell_text(s: &vt100::Screen, leg: &str, joint: usize) -> String {
    let (row, cols) = cell(s, leg, joint);
    s.contents_between(row, cols.start, row, cols.end)
}

/// Whether any character of the cell is drawn in red (ANSI colour 1), the critical colour.
fn cell_is_red(s: &vt100::Screen, leg: &str, joint: usize) -> bool {
    let (row, cols) = cell(s, leg, joint);
    cols.filter_map(|c| s.cell(row, c))
        .any(|c| !c.contents().trim().is_empty() && c.fgcolor() == vt100::Color::Idx(1))
}

const LEGS: [&str; 6] = ["LF", "LM", "LR", "RF", "RM", "RR"];

fn faults_on_a_face(face: Face) {
    let tag = match face {
        Face::Services => "console-fault-svc",
        Face::Wire => "console-fault-wire",
    };
    let domain = TestDomain::new(tag);
    let limit = Duration::from_secs(90);
    let dir = tempfile::tempdir().expect("a folder");
    let _plant_and_bus: Vec<Proc> = match face {
        Face::Services => vec![Proc::spawn(
            domain
                .command(find_bin("hexapod-sim-plant").unwrap())
                .arg("services"),
            limit,
        )],
        Face::Wire => {
            let pty = dir.path().join("servos.pty");
            let plant = Proc::spawn(
                domain
                    .command(find_bin("hexapod-sim-plant").unwrap())
                    .arg("wire")
                    .arg("--pty")
                    .arg(&pty),
                limit,
            );
            let start = Instant::now();
            while !pty.exists() {
                assert!(
                    start.elapsed() < Duration::from_secs(20),
                    "{}",
                    plant.output()
                );
                std::thread::sleep(Duration::from_millis(50));
            }
            let bus = Proc::spawn(
                domain
                    .command(find_bin("hexapod-servo-bus").unwrap())
                    .args(["run", "--transport", "direct", "--port"])
                    .arg(&pty),
                limit,
            );
            vec![plant, bus]
        }
    };
    domain.wait_for_service(services::SERVO_STATE, Duration::from_secs(30));

    let mut top = domain.command(find_bin("hexapod-top").unwrap());
    top.env_remove("NO_COLOR").env("TERM", "xterm-256color");
    let mut console = OnPty::spawn(&top, ROWS, COLS);
    wait_screen(&console, "every servo answering", limit, |s| {
        s.contents().contains("answering 18/18")
    });

    // Three servos of three legs, one fault each.
    let robot = RobotDescription::phantomx();
    let broken = [
        (0, 2, servo_fault::OVERHEAT), // LF tibia
        (2, 1, servo_fault::OVERLOAD), // LR femur
        (4, 0, servo_fault::SILENT),   // RM coxa
    ];
    let ipc = Ipc::open("console-test", domain.name()).expect("ipc");
    let mut control = ipc
        .publisher::<SimControl>(services::SIM_CONTROL)
        .expect("publisher");
    // The plant subscribes once it runs; give its subscriber time to connect before the first
    // event, and send each event once (they are applied on arrival).
    std::thread::sleep(Duration::from_millis(500));
    for (leg, joint, fault) in broken {
        let msg = SimControl {
            command: sim_command::SERVO_FAULT,
            servo_id: robot.servo_id(leg, joint),
            fault,
            ..SimControl::default()
        };
        control.publish(msg, 0).expect("publish");
    }
    let shown = wait_screen(&console, "the three faults on the grid", limit, |s| {
        let t = s.contents();
        t.contains("answering 17/18")
            && cell_text(s, LEGS[0], 2).contains('H')
            && cell_text(s, LEGS[2], 1).contains('O')
            && cell_text(s, LEGS[4], 0).contains("off")
    });
    eprintln!("{face:?} face, the dashboard shows:\n{}", shown.contents());
    for (leg, joint, fault) in broken {
        let text = cell_text(&shown, LEGS[leg], joint);
        assert!(
            cell_is_red(&shown, LEGS[leg], joint),
            "{face:?}: {} {} ({}) is not red: `{text}`\n{}",
            LEGS[leg],
            joint,
            servo_fault::name(fault),
            shown.contents()
        );
        assert!(text.contains('X'), "the critical marker: `{text}`");
    }
    // The hot servo reads over the AX-12A's 70 C limit.
    let hot = cell_text(&shown, LEGS[0], 2);
    let temp: u32 = hot
        .split_whitespace()
        .find_map(|w| w.strip_suffix('C')?.parse().ok())
        .unwrap_or_else(|| panic!("a temperature in `{hot}`"));
    assert!(temp >= 70, "{hot}");
    // The other fifteen servos stay as they were: none red.
    for (leg, name) in LEGS.iter().enumerate() {
        for joint in 0..3 {
            if broken.iter().any(|&(l, j, _)| (l, j) == (leg, joint)) {
                continue;
            }
            assert!(
                !cell_is_red(&shown, name, joint),
                "{face:?}: {name} joint {joint} is red:\n{}",
                shown.contents()
            );
        }
    }

    // Quit restores the terminal: Esc (no teleop here, q works too).
    console.type_keys(b"q");
    let status = console.wait_exit(Duration::from_secs(20));
    assert_eq!(status.code(), Some(0), "{}", console.text());
    no_staircase(&console.bytes());
}

#[test]
fn a_hot_an_overloaded_and_a_silent_servo_show_in_red_from_the_plants_services() {
    faults_on_a_face(Face::Services);
}

#[test]
fn a_hot_an_overloaded_and_a_silent_servo_show_in_red_through_the_real_servo_bus() {
    faults_on_a_face(Face::Wire);
}
