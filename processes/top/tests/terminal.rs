//! The binary on a real pseudo-terminal (util-linux `script`, as the launcher's terminal test
//! uses): it draws the dashboard on the alternate screen, quits on `q` and on Ctrl-C (a key in
//! raw mode, not a signal), and leaves the alternate screen and raw mode on the way out.

// Test helpers: a failed step is a failed test.
#![allow(clippy::expect_used)]

use std::time::Duration;

use hexapod_test_support::{Proc, TestDomain};

/// Runs hexapod-top under `script` in a fresh domain, types `keys` after a second, and returns
/// the exit code and what the terminal received.
fn run_with_keys(tag: &str, keys: &str) -> (Option<i32>, String) {
    let domain = TestDomain::new(tag);
    let top = env!("CARGO_BIN_EXE_hexapod-top");
    // The keys come after the first screens; the pipe then stays open (a closed stdin would
    // end `script` before the keys have had their effect). `script`'s terminal has no size of
    // its own (its stdin is a pipe): 80x24, the smallest the dashboard is made for.
    let line = format!(
        "(sleep 1.5; printf '{keys}'; sleep 3) | \
         script -qefc 'stty cols 80 rows 24; {top} --rate 10; rc=$?; stty -a; exit $rc' /dev/null"
    );
    let mut p = Proc::spawn(
        domain.command("sh").args(["-c", &line]),
        Duration::from_secs(30),
    );
    let status = p.wait(Duration::from_secs(30));
    (status.code(), p.stdout())
}

fn check_screen(out: &str) {
    assert!(
        out.contains("\x1b[?1049h"),
        "enters the alternate screen: {out:?}"
    );
    assert!(out.contains("hexapod-top"), "{out:?}");
    assert!(out.contains("coxa"), "the servo grid: {out:?}");
    assert!(out.contains("no servo states yet"), "{out:?}");
    let enter = out.find("\x1b[?1049h").expect("enter");
    let leave = out
        .rfind("\x1b[?1049l")
        .expect("leaves the alternate screen");
    assert!(leave > enter, "{out:?}");
    // Afterwards the terminal is back in canonical mode with echo (stty -a prints `-icanon`
    // and `-echo` for a terminal left raw).
    let after = &out[leave..];
    let words: Vec<&str> = after.split_whitespace().collect();
    assert!(
        words.contains(&"icanon;") || words.contains(&"icanon"),
        "{after:?}"
    );
    assert!(words.contains(&"echo"), "{after:?}");
    assert!(
        !words.contains(&"-icanon") && !words.contains(&"-echo"),
        "{after:?}"
    );
}

#[test]
fn q_quits_and_restores_the_terminal() {
    let (code, out) = run_with_keys("top-q", "q");
    assert_eq!(code, Some(0), "{out}");
    check_screen(&out);
}

#[test]
fn ctrl_c_quits_and_restores_the_terminal() {
    let (code, out) = run_with_keys("top-ctrlc", "\\003");
    assert_eq!(code, Some(0), "{out}");
    check_screen(&out);
}
