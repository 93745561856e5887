//! Who may write on the terminal, and what the user is told when they get it back.
//!
//! A `terminal = true` process whose screen is the terminal (the launcher's stdout is one) owns
//! it while it runs: the keyboard teleop's status line, a dashboard. Anything else written there
//! breaks that screen, and in raw mode a `\n` does not return the carriage, so lines staircase.
//! So while such an owner runs, the launcher writes nothing on a stream that is a terminal: the
//! children's lines still go to their `<name>.log` (the pumps in `crate::run` always write
//! those), the launcher's own to `launch.log`, and a [`Meanwhile`] keeps what matters of them.
//! When the owner ends, the launcher puts back the terminal mode it saved at start (the owner's
//! raw mode goes with it, even when the owner crashed and could not restore it), then says in a
//! few plain lines what happened and where the logs are ([`Meanwhile::report`]). A stream that is
//! not a terminal (a file, a pipe: tests, CI, systemd) is written as always, hold or not.
//!
//! Defence in depth: a write on a terminal that does not turn `\n` into `\r\n` itself (raw mode
//! left by someone else, a failed restore) gets `\r\n` from [`crlf`].
//!
//! The rules ([`Meanwhile`], [`matters`], [`crlf`]) are pure and unit-tested; the rest is the
//! one global place that writes the launcher's output, so that a hold cannot be bypassed.

use std::io::{IsTerminal, Write};
use std::path::Path;
use std::sync::{Mutex, MutexGuard, PoisonError};
use std::time::{Duration, Instant};

use hexapod_types::{LaunchEvent, launch_event, read_fixed_text};
use nix::sys::termios::{OutputFlags, SetArg, Termios, tcgetattr, tcsetattr};

use crate::supervisor::ExitKind;

/// The most launcher messages quoted in a report; the rest are counted (all are in launch.log).
pub const MAX_QUOTED: usize = 8;

/// What one process went through during a hold.
#[derive(Debug, Clone, Default, PartialEq)]
struct Tally {
    name: String,
    restarts: u32,
    /// How it last ended before a restart.
    last_failure: Option<String>,
    /// How it last ended and the restarts it had used, when the launcher gave up on it.
    gave_up: Option<(String, u32)>,
    /// How it ended for good without a restart being wanted (a finished job).
    ended: Option<String>,
    not_ready: bool,
}

/// What happened while a process owned the terminal, kept for the report at its end.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Meanwhile {
    tallies: Vec<Tally>,
    quoted: Vec<String>,
    held_lines: u64,
}

/// How a launch event says its process ended.
fn how(e: &LaunchEvent) -> String {
    if e.signal != 0 {
        ExitKind::Signal(e.signal).to_string()
    } else {
        ExitKind::Code(e.exit_code).to_string()
    }
}

fn times(n: u32) -> String {
    match n {
        1 => "once".into(),
        2 => "twice".into(),
        n => format!("{n} times"),
    }
}

/// Whether a launcher message is worth repeating to the user after a hold: warnings, failures,
/// kills and the set's stop. Starts, restarts and give-ups are not (the report tallies them from
/// the launch events); nothing is lost either way, launch.log has every message.
pub fn matters(note: &str) -> bool {
    let n = note.to_ascii_lowercase();
    [
        "warning",
        "fail",
        "cannot",
        // "still running ... after SIGTERM; SIGKILL", not "killed by SIGKILL; restart ..."
        "; sigkill",
        "stopping",
        "received",
        "giving up",
        "not found",
    ]
    .iter()
    .any(|w| n.contains(w))
}

impl Meanwhile {
    fn tally(&mut self, name: &str) -> &mut Tally {
        let i = match self.tallies.iter().position(|t| t.name == name) {
            Some(i) => i,
            None => {
                self.tallies.push(Tally {
                    name: name.to_string(),
                    ..Tally::default()
                });
                self.tallies.len() - 1
            }
        };
        &mut self.tallies[i]
    }

    /// One of the launcher's events (as published on `hexapod/launch/events`).
    pub fn event(&mut self, e: &LaunchEvent) {
        let name = read_fixed_text(&e.process);
        match e.kind {
            launch_event::EXITED | launch_event::KILLED => {
                let how = how(e);
                let t = self.tally(&name);
                // Final unless a restart or a give-up follows (the supervisor says that next).
                t.ended = Some(how.clone());
                t.last_failure = Some(how);
            }
            launch_event::RESTART_SCHEDULED => {
                let t = self.tally(&name);
                t.restarts += 1;
                t.ended = None;
            }
            launch_event::GAVE_UP => {
                let how = how(e);
                let t = self.tally(&name);
                t.ended = None;
                t.gave_up = Some((how, e.restarts));
            }
            launch_event::NOT_READY => self.tally(&name).not_ready = true,
            // Starts are routine; a stop is quoted from the launcher's own message.
            _ => {}
        }
    }

    /// One of the launcher's messages.
    pub fn note(&mut self, text: &str) {
        if matters(text) {
            self.quoted.push(text.to_string());
        }
    }

    /// A line that was not written on the terminal (it is in its log).
    pub fn held_line(&mut self) {
        self.held_lines += 1;
    }

    /// The lines to say when `owner` gives the terminal back after `held_for`: first one line
    /// with what happened to the processes and where the logs are, then the messages that
    /// matter, quoted (at most [`MAX_QUOTED`]).
    pub fn report(&self, owner: &str, held_for: Duration, run_dir: &Path) -> Vec<String> {
        let mut parts = Vec::new();
        for t in &self.tallies {
            let mut what = Vec::new();
            if t.not_ready {
                what.push("not ready in time".to_string());
            }
            if t.restarts > 0 {
                what.push(format!(
                    "restarted {} ({})",
                    times(t.restarts),
                    t.last_failure.as_deref().unwrap_or("?")
                ));
            }
            if let Some((how, used)) = &t.gave_up {
                what.push(format!(
                    "failed for good ({how}, {used} restart{} used)",
                    if *used == 1 { "" } else { "s" }
                ));
            }
            if let Some(how) = &t.ended {
                what.push(format!("ended ({how})"));
            }
            if !what.is_empty() {
                parts.push(format!("{}: {}", t.name, what.join(", then ")));
            }
        }
        let what = if parts.is_empty() {
            "no restarts, no failures".to_string()
        } else {
            parts.join("; ")
        };
        let held = match self.held_lines {
            0 => String::new(),
            1 => " (1 line kept off the terminal)".to_string(),
            n => format!(" ({n} lines kept off the terminal)"),
        };
        let mut out = vec![format!(
            "while {owner} had the terminal ({:.1} s): {what}; logs in {}{held}",
            held_for.as_secs_f64(),
            run_dir.display()
        )];
        out.extend(
            self.quoted
                .iter()
                .take(MAX_QUOTED)
                .map(|q| format!("  meanwhile: {q}")),
        );
        if self.quoted.len() > MAX_QUOTED {
            out.push(format!(
                "  ... and {} more in launch.log",
                self.quoted.len() - MAX_QUOTED
            ));
        }
        out
    }
}

/// `bytes` with every `\n` that has no `\r` before it turned into `\r\n`: what a terminal in
/// cooked mode (`ONLCR`) does itself, for one that does not.
pub fn crlf(bytes: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(bytes.len() + 8);
    let mut prev = 0u8;
    for &b in bytes {
        if b == b'\n' && prev != b'\r' {
            out.push(b'\r');
        }
        out.push(b);
        prev = b;
    }
    out
}

/// One of the launcher's output streams.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    /// stdout (the children's stdout lines, the summary).
    Out,
    /// stderr (the children's stderr lines, the launcher's messages).
    Err,
}

struct Hold {
    owner: String,
    since: Instant,
    meanwhile: Meanwhile,
}

struct State {
    hold: Option<Hold>,
    /// The terminal's mode when the launcher started.
    saved: Option<Termios>,
    /// Whether stdout and stderr are terminals (asked once).
    ttys: Option<(bool, bool)>,
}

static STATE: Mutex<State> = Mutex::new(State {
    hold: None,
    saved: None,
    ttys: None,
});

fn state() -> MutexGuard<'static, State> {
    // A writer that panicked leaves the state usable.
    STATE.lock().unwrap_or_else(PoisonError::into_inner)
}

impl State {
    fn is_tty(&mut self, stream: Stream) -> bool {
        let (out, err) = *self.ttys.get_or_insert_with(|| {
            (
                std::io::stdout().is_terminal(),
                std::io::stderr().is_terminal(),
            )
        });
        match stream {
            Stream::Out => out,
            Stream::Err => err,
        }
    }
}

/// Whether the terminal behind `stream` writes `\n` as it is (no `OPOST`/`ONLCR`: raw mode).
fn raw(stream: Stream) -> bool {
    let mode = match stream {
        Stream::Out => tcgetattr(std::io::stdout()),
        Stream::Err => tcgetattr(std::io::stderr()),
    };
    mode.is_ok_and(|m| {
        !m.output_flags
            .contains(OutputFlags::OPOST | OutputFlags::ONLCR)
    })
}

/// Writes, with `\r\n` on a raw terminal. Output failures (a closed terminal) are ignored: the
/// pumps must go on reading, or the children would block on full pipes.
fn emit(stream: Stream, tty: bool, bytes: &[u8]) {
    let fixed;
    let bytes = if tty && raw(stream) {
        fixed = crlf(bytes);
        &fixed[..]
    } else {
        bytes
    };
    match stream {
        Stream::Out => {
            let mut o = std::io::stdout().lock();
            let _ = o.write_all(bytes);
            let _ = o.flush();
        }
        Stream::Err => {
            let _ = std::io::stderr().lock().write_all(bytes);
        }
    }
}

/// Saves the terminal's mode (stdout's, if it is a terminal) to put back when an owner ends.
/// Call once at start, before any child runs; later calls keep the first.
pub fn save_terminal_mode() {
    let mut st = state();
    if st.saved.is_none() && st.is_tty(Stream::Out) {
        st.saved = tcgetattr(std::io::stdout()).ok();
    }
}

/// Writes one line (or any complete chunk) of output on `stream`, unless the terminal is held
/// and `stream` is a terminal. One write per call, so lines of different writers do not mix.
pub fn write(stream: Stream, bytes: &[u8]) {
    let mut st = state();
    let tty = st.is_tty(stream);
    if tty && let Some(h) = &mut st.hold {
        h.meanwhile.held_line();
        return;
    }
    emit(stream, tty, bytes);
}

/// Writes one of the launcher's messages (`[launch] TEXT` on stderr), or keeps it for the
/// report while the terminal is held.
pub fn note(text: &str) {
    let mut st = state();
    let tty = st.is_tty(Stream::Err);
    if let Some(h) = &mut st.hold {
        h.meanwhile.note(text);
        if tty {
            return;
        }
    }
    emit(Stream::Err, tty, format!("[launch] {text}\n").as_bytes());
}

/// Tells the current hold (if any) of one of the launcher's events.
pub fn event(e: &LaunchEvent) {
    if let Some(h) = &mut state().hold {
        h.meanwhile.event(e);
    }
}

/// From now on `owner` has the terminal: nothing else is written on it until [`release`].
pub fn hold(owner: &str) {
    state().hold = Some(Hold {
        owner: owner.to_string(),
        since: Instant::now(),
        meanwhile: Meanwhile::default(),
    });
}

/// Drops a hold taken for an owner that never started (its spawn failed): nothing to report,
/// the terminal mode untouched.
pub fn unhold() {
    state().hold = None;
}

/// Whether the terminal is held.
pub fn held() -> bool {
    state().hold.is_some()
}

/// Ends the hold: puts back the terminal mode saved at start and returns the report's lines
/// (`None` when there was no hold). The caller says them, so that they also go to launch.log.
pub fn release(run_dir: &Path) -> Option<Vec<String>> {
    let mut st = state();
    let h = st.hold.take()?;
    if let Some(mode) = &st.saved {
        // Now, not after draining: the owner is gone, and a terminal nobody reads (a hung-up
        // ssh session) would never drain. Its output was post-processed when it was written.
        let _ = tcsetattr(std::io::stdout(), SetArg::TCSANOW, mode);
    }
    Some(h.meanwhile.report(&h.owner, h.since.elapsed(), run_dir))
}

#[cfg(test)]
mod tests {
    use super::*;
    use hexapod_types::write_fixed_text;

    fn ev(kind: u8, name: &str, code: i32, signal: i32, restarts: u32) -> LaunchEvent {
        let mut e = LaunchEvent {
            kind,
            exit_code: code,
            signal,
            restarts,
            ..LaunchEvent::default()
        };
        write_fixed_text(&mut e.process, name);
        e
    }

    fn first(m: &Meanwhile) -> String {
        m.report(
            "keyboard",
            Duration::from_millis(2500),
            Path::new("/logs/x"),
        )[0]
        .clone()
    }

    #[test]
    fn a_quiet_hold_says_so_and_where_the_logs_are() {
        let mut m = Meanwhile::default();
        m.event(&ev(launch_event::STARTED, "plant", 0, 0, 0));
        m.note("started plant (pid 12)");
        let r = m.report(
            "keyboard",
            Duration::from_millis(2500),
            Path::new("/logs/x"),
        );
        assert_eq!(
            r,
            vec![
                "while keyboard had the terminal (2.5 s): no restarts, no failures; logs in /logs/x"
            ]
        );
    }

    #[test]
    fn restarts_are_counted_with_how_the_process_last_ended() {
        let mut m = Meanwhile::default();
        for n in 1..=2 {
            m.event(&ev(launch_event::KILLED, "plant", 0, 6, n - 1));
            m.event(&ev(launch_event::RESTART_SCHEDULED, "plant", 0, 0, n));
        }
        m.held_line();
        let line = first(&m);
        assert!(
            line.contains("plant: restarted twice (killed by SIGABRT); logs in /logs/x"),
            "{line}"
        );
        assert!(line.ends_with("(1 line kept off the terminal)"), "{line}");
        m.event(&ev(launch_event::KILLED, "plant", 0, 6, 2));
        m.event(&ev(launch_event::RESTART_SCHEDULED, "plant", 0, 0, 3));
        assert!(first(&m).contains("restarted 3 times"), "{}", first(&m));
    }

    #[test]
    fn a_give_up_and_a_finished_job_are_told_apart_from_restarts() {
        let mut m = Meanwhile::default();
        m.event(&ev(launch_event::EXITED, "imu", 1, 0, 0));
        m.event(&ev(launch_event::RESTART_SCHEDULED, "imu", 0, 0, 1));
        m.event(&ev(launch_event::EXITED, "imu", 1, 0, 1));
        m.event(&ev(launch_event::GAVE_UP, "imu", 1, 0, 1));
        m.event(&ev(launch_event::EXITED, "job", 0, 0, 0));
        let line = first(&m);
        assert!(
            line.contains(
                "imu: restarted once (exit code 1), then failed for good (exit code 1, 1 restart used); job: ended (exit code 0)"
            ),
            "{line}"
        );
        assert!(
            !line.contains("imu: ended"),
            "a give-up is not an end: {line}"
        );
    }

    #[test]
    fn warnings_and_the_stop_are_quoted_routine_messages_are_not() {
        let mut m = Meanwhile::default();
        for n in [
            "started plant (pid 3)",
            "plant: killed by SIGABRT; restart 1 of 2 in 0.5 s",
            "removed the iceoryx2 resources of 1 dead node(s) (after plant)",
            "stale resource cleanup failed: busy",
            "warning: cannot publish on hexapod/launch/events: full",
            "SIGTERM received: stopping",
            "plant: killed by SIGKILL; restart 2 of 2 in 1.0 s",
            "imu: still running 5.0 s after SIGTERM; SIGKILL",
        ] {
            m.note(n);
        }
        let r = m.report("top", Duration::ZERO, Path::new("/l"));
        assert_eq!(
            r[1..],
            [
                "  meanwhile: stale resource cleanup failed: busy",
                "  meanwhile: warning: cannot publish on hexapod/launch/events: full",
                "  meanwhile: SIGTERM received: stopping",
                "  meanwhile: imu: still running 5.0 s after SIGTERM; SIGKILL",
            ]
        );
    }

    #[test]
    fn at_most_a_few_messages_are_quoted() {
        let mut m = Meanwhile::default();
        for i in 0..MAX_QUOTED + 3 {
            m.note(&format!("warning: number {i}"));
        }
        let r = m.report("top", Duration::ZERO, Path::new("/l"));
        assert_eq!(r.len(), 1 + MAX_QUOTED + 1);
        assert_eq!(
            r.last().map(String::as_str),
            Some("  ... and 3 more in launch.log")
        );
    }

    #[test]
    fn crlf_adds_a_carriage_return_only_where_one_is_missing() {
        assert_eq!(crlf(b"a\nb\r\nc"), b"a\r\nb\r\nc");
        assert_eq!(crlf(b"\n\n"), b"\r\n\r\n");
        assert_eq!(crlf(b"no newline"), b"no newline");
    }
}
