//! The launcher with a process that owns the terminal (issue 18): on a pseudo-terminal nothing
//! else reaches the screen while the owner runs, the logs have it all, the launcher says
//! afterwards what happened, and no line staircases; on a pipe everything is relayed as always.

// Test code: a failed expectation is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::process::Command;
use std::time::{Duration, Instant};

use common::*;
use hexapod_test_support::{OnPty, bare_newlines};
use nix::sys::signal::Signal;
use nix::sys::termios::{LocalFlags, tcgetattr};

const LIMIT: Duration = Duration::from_secs(30);

/// The launcher on a pty of its own, as in a terminal window.
fn on_pty(f: &Files, args: &[&str]) -> OnPty {
    let mut cmd = Command::new(LAUNCHER);
    cmd.args(args)
        .arg("--logs")
        .arg(f.logs())
        .env_remove("HEXAPOD_DOMAIN")
        .env("NO_COLOR", "1")
        .env("PATH", path_with_testchild());
    OnPty::spawn(&cmd, 24, 80)
}

/// Waits until `path` holds `text`.
fn wait_for_file_text(path: &std::path::Path, text: &str, limit: Duration) -> String {
    let start = Instant::now();
    loop {
        let s = std::fs::read_to_string(path).unwrap_or_default();
        if s.contains(text) {
            return s;
        }
        assert!(
            start.elapsed() < limit,
            "waited {limit:?} for `{text}` in {}:\n{s}",
            path.display()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The numbers N of the `[name] line N` lines in `text` (prefix padding allowed).
fn numbered(text: &str, tag: &str) -> Vec<u32> {
    text.lines()
        .filter_map(|l| l.trim_end_matches('\r').strip_prefix(tag))
        .filter_map(|l| l.trim().strip_prefix("line ")?.parse().ok())
        .collect()
}

#[test]
fn while_a_process_owns_the_terminal_nothing_else_reaches_it_and_the_user_hears_after() {
    let f = Files::new();
    let file = f.write(
        "set.toml",
        r#"
[[process]]
name = "chatty"
command = "launch-testchild"
args = ["print", "--lines", "100000", "--interval-ms", "50"]

# Leaves raw mode behind, as a crashed teleop would: the launcher must restore the terminal.
[[process]]
name = "screen"
command = "launch-testchild"
args = ["screen", "--leave-raw"]
terminal = true

# Starts after the owner: both of its crashes happen while the owner has the terminal.
[[process]]
name = "crashy"
command = "launch-testchild"
args = ["crash", "--after-ms", "200"]
restart = "on-failure"
max_restarts = 1
backoff_s = 0.05
"#,
    );
    let d = domain("console");
    let _shared = shared_launcher();
    let mut pty = on_pty(&f, &[file.to_str().unwrap(), "--domain", d.name()]);
    pty.wait_for("screen: raw", LIMIT);
    let run = run_dir(&f.logs());
    wait_for_file_text(
        &run.join("launch.log"),
        "crashy: killed by SIGABRT; no restarts left (1 used)",
        LIMIT,
    );
    pty.type_keys(b"q");
    let note = "[launch] while screen had the terminal";
    // Relaying is back after the note: a chatty line comes after it.
    pty.wait_until("a chatty line after the launcher's note", LIMIT, |b| {
        let t = String::from_utf8_lossy(b);
        t.find(note)
            .is_some_and(|i| !numbered(&t[i..], "[chatty]").is_empty())
    });
    pty.signal(Signal::SIGTERM);
    let st = pty.wait_exit(LIMIT);
    let shown = pty.text();
    assert_eq!(st.code(), Some(143), "stopped by SIGTERM: {shown}");

    // While the owner ran: its own screen only.
    let from = shown.find("screen: raw").unwrap();
    let to = shown.find(note).unwrap();
    let held = &shown[from..to];
    for other in ["[chatty]", "[crashy]", "[launch]", "about to crash"] {
        assert!(
            !held.contains(other),
            "`{other}` reached the owner's screen:\n{held}"
        );
    }
    assert!(
        held.contains("\rstatus 2 "),
        "the owner's status line: {held}"
    );
    assert!(held.contains("screen: done (key q)"), "{held}");

    // Then, once, what happened meanwhile and where the logs are.
    assert_eq!(shown.matches(note).count(), 1, "{shown}");
    let report = shown[to..].lines().next().unwrap();
    assert!(
        report.contains(
            "crashy: restarted once (killed by SIGABRT), then failed for good (killed by SIGABRT, 1 restart used)"
        ),
        "{report}"
    );
    assert!(
        report.contains(&format!("logs in {}", run.display())),
        "{report}"
    );

    // No line starts past column 0: the terminal got `\r\n` for every newline, also after the
    // owner left raw mode behind, and the launcher put the user's mode back.
    let bytes = pty.bytes();
    if let Some(&i) = bare_newlines(&bytes).first() {
        panic!(
            "a bare newline at byte {i}: {:?}",
            String::from_utf8_lossy(&bytes[i.saturating_sub(60)..=i])
        );
    }
    let mode = tcgetattr(pty.slave()).unwrap();
    assert!(
        mode.local_flags
            .contains(LocalFlags::ICANON | LocalFlags::ECHO),
        "the terminal is back in cooked mode"
    );

    // The logs are complete: every chatty line, those kept off the screen included...
    let log = std::fs::read_to_string(run.join("chatty.log")).unwrap();
    let logged: Vec<u32> = log
        .lines()
        .filter_map(|l| l.strip_prefix("line ")?.parse().ok())
        .collect();
    let n = logged.len() as u32;
    assert_eq!(logged, (1..=n).collect::<Vec<_>>(), "{log}");
    assert!(log.contains("err 1\n"), "stderr too: {log}");
    let on_screen = numbered(&shown, "[chatty]");
    let kept_off = logged.iter().filter(|n| !on_screen.contains(n)).count();
    assert!(kept_off > 0, "some lines came while the owner ran: {shown}");
    let crashy = std::fs::read_to_string(run.join("crashy.log")).unwrap();
    assert_eq!(crashy.matches("about to crash").count(), 2, "{crashy}");
    // ...and so are the launcher's own lines, the first and the report included.
    let launch = std::fs::read_to_string(run.join("launch.log")).unwrap();
    for said in [
        "process(es), domain",
        "started screen",
        "crashy: killed by SIGABRT; restart 1 of 1",
        "while screen had the terminal",
        "set stopped",
    ] {
        assert!(
            launch.contains(said),
            "launch.log lacks `{said}`:\n{launch}"
        );
    }
}

#[test]
fn with_stdout_a_pipe_everything_is_relayed_as_always() {
    let f = Files::new();
    let file = f.write(
        "set.toml",
        r#"
[[process]]
name = "chatty"
command = "launch-testchild"
args = ["print", "--lines", "10", "--interval-ms", "50"]

[[process]]
name = "owner"
command = "launch-testchild"
args = ["print", "--lines", "2", "--interval-ms", "1000"]
terminal = true
ends_set = true
"#,
    );
    let d = domain("console-pipe");
    let mut l = Launch::start(&f, &[file.to_str().unwrap(), "--domain", d.name()]);
    let st = l.wait(LIMIT);
    let out = l.output();
    assert_eq!(st.code(), Some(0), "{out}");
    let relayed: Vec<String> = l.lines_of("chatty");
    for i in 1..=10 {
        assert!(relayed.contains(&format!("line {i}")), "line {i}: {out}");
        assert!(relayed.contains(&format!("err {i}")), "err {i}: {out}");
    }
    // The terminal process has no screen here: its lines are relayed, prefixed, like any other.
    assert!(l.said("owner", "line 2"), "{out}");
    assert!(l.notes().contains("[launch] started owner"), "{out}");
    assert!(
        !out.contains("had the terminal"),
        "no hold without a terminal: {out}"
    );
}
