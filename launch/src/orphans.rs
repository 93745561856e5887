//! No orphans: children never outlive the launcher, however it dies (SIGKILL included), and the
//! next start still cleans up after any that did.
//!
//! Three layers, each covering what the one before cannot:
//!
//! 1. **Parent-death signal.** Every child is started through the launcher's trampoline
//!    (`run::exec_trampoline`), which sets `PR_SET_PDEATHSIG` to the child's
//!    [`parent_death_signal`] before it `exec`s the program (the setting survives `exec`), then
//!    checks that its parent is still the launcher ([`still_ours`]): a launcher that died
//!    between the fork and the `prctl` would otherwise leave it unguarded. The kernel sends the
//!    signal when the *thread* that forked exits, so children are forked from the main thread
//!    only, which lives as long as the launcher. This needs no `unsafe` (it runs in the
//!    trampoline, after an `exec`, not in a `pre_exec` closure).
//! 2. **A guard process.** The parent-death signal reaches the children only, not what they
//!    started, and a child that ignores its stop signal would stay. So the launcher also starts
//!    one small guard ([`Guard`]: its own executable with [`GUARD_ARG`]) that reads a pipe only
//!    the launcher writes to; the kernel closes it however the launcher ends, and the guard
//!    then stops every process carrying the launcher's mark ([`LAUNCHER_ENV`], inherited by
//!    grandchildren too): SIGTERM to those the parent-death signal did not reach
//!    ([`ARMED_ENV`]), and SIGKILL to all still running after the longest stop timeout of the
//!    set, the time an orderly stop would have given.
//! 3. **The next start.** If the guard was killed as well (`kill -9` of both), the next launcher
//!    finds processes whose mark names a launcher that is no longer running ([`find_orphans`])
//!    and stops them the same way before it cleans the shared memory ([`stop`]).
//!
//! A launcher is named by pid *and* start time ([`ProcId`]), so a reused pid is never taken for
//! a live launcher, and a reused orphan pid is never signalled.

use std::io::Read;
use std::path::Path;
use std::process::{Child, ChildStdin, Command, Stdio};
use std::time::{Duration, Instant};

use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;

/// The environment variable every child carries: its launcher as `<pid>:<start ticks>`.
pub const LAUNCHER_ENV: &str = "HEXAPOD_LAUNCHER";
/// Set by the trampoline to the pid of the child it armed with the parent-death signal; what
/// that child starts inherits it with a pid not its own, so it tells the guard which processes
/// already have their stop signal (and must not get a SIGTERM on top of, say, a SIGINT).
pub const ARMED_ENV: &str = "HEXAPOD_LAUNCH_ARMED";
/// The first argument that makes the launcher's executable a guard (see [`guard_main`]).
pub const GUARD_ARG: &str = "--hexapod-launch-guard";
/// How long a start-up sweep gives orphans after SIGTERM: the default `stop_timeout_s`.
pub const SWEEP_GRACE: Duration = Duration::from_secs(5);
/// How often [`stop`] looks whether the orphans are gone.
const POLL: Duration = Duration::from_millis(20);

/// The signal a child gets when its launcher dies: its own stop signal, the one it shuts down
/// cleanly on (the recorder finishes its MCAP file on SIGINT, every node removes its iceoryx2
/// resources, which no one else would once the launcher is gone). SIGKILL would be surer but
/// would leave both behind. A stop signal that does not end a process by default (SIGCONT,
/// SIGCHLD, SIGWINCH, SIGURG, SIGSTOP, SIGTSTP, SIGTTIN, SIGTTOU) is no use when no one follows
/// up with SIGKILL: such a child gets SIGTERM.
pub fn parent_death_signal(stop_signal: Signal) -> Signal {
    use Signal::*;
    match stop_signal {
        SIGCONT | SIGCHLD | SIGWINCH | SIGURG | SIGSTOP | SIGTSTP | SIGTTIN | SIGTTOU => SIGTERM,
        s => s,
    }
}

/// Whether a freshly armed child still belongs to its launcher: if the launcher died before
/// the parent-death signal was set, the kernel will never send it, and the parent is now init
/// or a subreaper; the child must then not start its program.
pub fn still_ours(launcher_pid: i32, parent_now: i32) -> bool {
    launcher_pid == parent_now
}

/// A process named so that a reused pid does not pass for it: pid and start time (clock ticks
/// after boot, field 22 of `/proc/<pid>/stat`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ProcId {
    /// The pid.
    pub pid: i32,
    /// Its start time in clock ticks after boot.
    pub start_ticks: u64,
}

impl ProcId {
    /// The process with that pid now, if there is one and it is not a zombie.
    pub fn of(pid: i32) -> Option<Self> {
        let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
        let (state, start_ticks) = parse_stat(&stat)?;
        (!matches!(state, 'Z' | 'X' | 'x')).then_some(Self { pid, start_ticks })
    }

    /// This process.
    pub fn current() -> Option<Self> {
        Self::of(std::process::id() as i32)
    }

    /// Whether this very process is still running (not exited, not a zombie).
    pub fn is_running(&self) -> bool {
        Self::of(self.pid) == Some(*self)
    }

    /// The value of [`LAUNCHER_ENV`] naming this process.
    pub fn marker(&self) -> String {
        format!("{}:{}", self.pid, self.start_ticks)
    }

    /// Reads a [`ProcId::marker`].
    pub fn parse_marker(s: &str) -> Option<Self> {
        let (pid, start) = s.split_once(':')?;
        Some(Self {
            pid: pid.parse().ok().filter(|p| *p > 0)?,
            start_ticks: start.parse().ok()?,
        })
    }
}

/// State and start time from a `/proc/<pid>/stat` line. The command name (field 2) is in
/// parentheses and may itself hold spaces and parentheses, so fields are counted after the
/// last `)`.
pub fn parse_stat(stat: &str) -> Option<(char, u64)> {
    let rest = &stat[stat.rfind(')')? + 1..];
    let mut fields = rest.split_ascii_whitespace();
    let state = fields.next()?.chars().next()?;
    // Field 3 is the state, so field 22 (starttime) is 19 further on.
    let start = fields.nth(18)?.parse().ok()?;
    Some((state, start))
}

/// The value of `key` in a process's environment (`/proc/<pid>/environ`: `\0`-separated).
fn env_value<'a>(environ: &'a [u8], key: &str) -> Option<&'a str> {
    environ
        .split(|b| *b == 0)
        .find_map(|kv| kv.strip_prefix(key.as_bytes())?.strip_prefix(b"="))
        .and_then(|v| std::str::from_utf8(v).ok())
}

/// The launcher named in a process's environment.
pub fn marker_in_environ(environ: &[u8]) -> Option<ProcId> {
    env_value(environ, LAUNCHER_ENV).and_then(ProcId::parse_marker)
}

/// Whether the process `pid` with that environment is the one the trampoline armed (not
/// something it started, which inherited the variable).
pub fn armed(environ: &[u8], pid: i32) -> bool {
    env_value(environ, ARMED_ENV).and_then(|v| v.parse::<i32>().ok()) == Some(pid)
}

/// A process a launcher left behind.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Orphan {
    /// The process.
    pub proc: ProcId,
    /// Its launcher.
    pub launcher: ProcId,
    /// Whether it had the parent-death signal (its stop signal came when the launcher died).
    pub armed: bool,
}

/// Which launchers' processes to take.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Whose {
    /// Those of this launcher (the guard, once it is gone).
    Of(ProcId),
    /// Those of any launcher that is no longer running (the start-up sweep).
    AnyGone,
}

/// From the marked processes, the orphans: never `me`, never a process whose launcher
/// `running` says is alive.
pub fn select_orphans(
    candidates: &[Orphan],
    me: i32,
    whose: Whose,
    running: impl Fn(&ProcId) -> bool,
) -> Vec<Orphan> {
    candidates
        .iter()
        .filter(|o| o.proc.pid != me)
        .filter(|o| match whose {
            Whose::Of(ours) => o.launcher == ours,
            Whose::AnyGone => true,
        })
        .filter(|o| !running(&o.launcher))
        .copied()
        .collect()
}

/// Every process (of those we may read) carrying a launcher mark.
fn marked_processes() -> Vec<Orphan> {
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    dir.filter_map(Result::ok)
        .filter_map(|e| e.file_name().to_str()?.parse::<i32>().ok())
        .filter_map(|pid| {
            // Other users' processes cannot be read, and could not be ours anyway.
            let environ = std::fs::read(format!("/proc/{pid}/environ")).ok()?;
            Some(Orphan {
                launcher: marker_in_environ(&environ)?,
                proc: ProcId::of(pid)?,
                armed: armed(&environ, pid),
            })
        })
        .collect()
}

/// The running processes whose launcher is gone (see [`Whose`]).
pub fn find_orphans(whose: Whose) -> Vec<Orphan> {
    select_orphans(
        &marked_processes(),
        std::process::id() as i32,
        whose,
        ProcId::is_running,
    )
}

/// How many times the guard looks for what its launcher left.
const GUARD_ROUNDS: usize = 3;

/// What [`stop`] did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Stopped {
    /// Orphans that ended within the grace time.
    pub terminated: usize,
    /// Orphans that needed SIGKILL.
    pub killed: usize,
}

/// Whether [`stop`] sends an orphan SIGTERM first: not when it is armed and its launcher died
/// just now (`fresh`: the guard), since it already has its own stop signal and is on its way
/// (a SIGTERM on top could cut short what its SIGINT lets it finish); always in the start-up
/// sweep, where that signal came long ago.
pub fn needs_sigterm(orphan: &Orphan, fresh: bool) -> bool {
    !(fresh && orphan.armed)
}

/// SIGTERM to each orphan that [`needs_sigterm`], SIGKILL to all still running after `grace`;
/// returns once all are gone (or a second after the SIGKILL).
pub fn stop(orphans: &[Orphan], fresh: bool, grace: Duration) -> Stopped {
    let mut report = Stopped::default();
    let signal = |p: &ProcId, s: Signal| {
        // Checked just before: a pid that has been reused since is left alone.
        if p.is_running() {
            let _ = kill(Pid::from_raw(p.pid), s);
        }
    };
    for o in orphans.iter().filter(|o| needs_sigterm(o, fresh)) {
        signal(&o.proc, Signal::SIGTERM);
    }
    let orphans: Vec<ProcId> = orphans.iter().map(|o| o.proc).collect();
    let wait_until = |deadline: Instant| loop {
        let left: Vec<ProcId> = orphans.iter().filter(|p| p.is_running()).copied().collect();
        if left.is_empty() || Instant::now() >= deadline {
            return left;
        }
        std::thread::sleep(POLL);
    };
    let left = wait_until(Instant::now() + grace);
    report.terminated = orphans.len() - left.len();
    report.killed = left.len();
    for p in &left {
        signal(p, Signal::SIGKILL);
    }
    if !left.is_empty() {
        wait_until(Instant::now() + Duration::from_secs(1));
    }
    report
}

/// The launcher's side of the guard: while it is held (or the launcher lives), the guard waits.
#[derive(Debug)]
pub struct Guard {
    // Never written: the guard waits for it to close.
    _pipe: ChildStdin,
    _child: Child,
}

impl Guard {
    /// Starts the guard for launcher `me`, with `grace` between SIGTERM and SIGKILL. It runs
    /// in its own process group, so the terminal's Ctrl-C does not reach it, and keeps the
    /// launcher's blocked signal mask: only SIGKILL ends it early.
    pub fn start(exe: &Path, me: ProcId, grace: Duration) -> std::io::Result<Self> {
        let mut child = {
            use std::os::unix::process::CommandExt;
            Command::new(exe)
                .arg(GUARD_ARG)
                .arg(me.marker())
                .arg(grace.as_millis().to_string())
                .env_remove(LAUNCHER_ENV)
                .stdin(Stdio::piped())
                .stdout(Stdio::null())
                .process_group(0)
                .spawn()?
        };
        let pipe = child
            .stdin
            .take()
            .ok_or_else(|| std::io::Error::other("the guard has no stdin pipe"))?;
        Ok(Self {
            _pipe: pipe,
            _child: child,
        })
    }
}

/// If this process was started as a guard (`<launcher> --hexapod-launch-guard PID:TICKS
/// GRACE_MS`), waits for the launcher to end and stops what it left; returns the exit code.
/// `None` when this is not a guard.
pub fn guard_main() -> Option<u8> {
    let mut args = std::env::args().skip(1);
    if args.next()? != GUARD_ARG {
        return None;
    }
    let (Some(launcher), Some(grace)) = (
        args.next().as_deref().and_then(ProcId::parse_marker),
        args.next().and_then(|g| g.parse::<u64>().ok()),
    ) else {
        eprintln!("hexapod-launch: error: {GUARD_ARG} needs PID:TICKS GRACE_MS");
        return Some(2);
    };
    // Returns at end of file (every writer gone) or on an error: either way, check.
    let mut byte = [0u8; 64];
    while matches!(std::io::stdin().read(&mut byte), Ok(n) if n > 0) {}
    // The pipe closes while the launcher exits; it may take a moment to be gone.
    while launcher.is_running() {
        std::thread::sleep(POLL);
    }
    // A child dying of its parent-death signal may not be gone at the first look, and what it
    // started is found only once it is (seen on a loaded host: a shell's background child
    // outlived the first round): look again until a look finds nothing, a few times at most.
    let mut total = Stopped::default();
    for round in 0..GUARD_ROUNDS {
        let orphans = find_orphans(Whose::Of(launcher));
        if orphans.is_empty() {
            break;
        }
        // after the first round nothing is fresh: whatever is left gets SIGTERM too
        let s = stop(&orphans, round == 0, Duration::from_millis(grace));
        total.terminated += s.terminated;
        total.killed += s.killed;
    }
    if total.terminated + total.killed > 0 {
        let s = total;
        // The launcher's terminal may be gone too.
        let _ = std::io::Write::write_all(
            &mut std::io::stderr(),
            format!(
                "[launch] guard: launcher pid {} is gone; stopped {} orphan(s) ({} needed SIGKILL)\n",
                launcher.pid,
                s.terminated + s.killed,
                s.killed
            )
            .as_bytes(),
        );
    }
    Some(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_death_signal_is_the_stop_signal_when_that_ends_a_process() {
        assert_eq!(parent_death_signal(Signal::SIGINT), Signal::SIGINT);
        assert_eq!(parent_death_signal(Signal::SIGTERM), Signal::SIGTERM);
        assert_eq!(parent_death_signal(Signal::SIGKILL), Signal::SIGKILL);
        assert_eq!(parent_death_signal(Signal::SIGUSR1), Signal::SIGUSR1);
        for harmless in [Signal::SIGCONT, Signal::SIGWINCH, Signal::SIGSTOP] {
            assert_eq!(parent_death_signal(harmless), Signal::SIGTERM, "{harmless}");
        }
    }

    #[test]
    fn a_child_whose_launcher_died_before_arming_does_not_run() {
        assert!(still_ours(4321, 4321));
        assert!(!still_ours(4321, 1), "reparented to init");
        assert!(!still_ours(4321, 977), "reparented to a subreaper");
    }

    #[test]
    fn stat_fields_are_counted_after_the_command_name() {
        let tail = "S 1 2 3 0 -1 4194560 100 0 0 0 5 6 0 0 20 0 1 0 987654 100000 200";
        let (state, start) = parse_stat(&format!("42 (odd) name (x) {tail}")).unwrap();
        assert_eq!((state, start), ('S', 987_654));
        assert_eq!(parse_stat("42 (cut) S 1 2"), None);
        let me = ProcId::current().unwrap();
        assert!(me.is_running());
        let reused = ProcId {
            start_ticks: me.start_ticks + 1,
            ..me
        };
        assert!(!reused.is_running(), "same pid, other start time");
    }

    #[test]
    fn markers_round_trip_and_are_found_in_an_environment() {
        let l = ProcId {
            pid: 812,
            start_ticks: 99_001,
        };
        assert_eq!(ProcId::parse_marker(&l.marker()), Some(l));
        for bad in ["", "812", "x:1", "0:5", "-3:5", "812:"] {
            assert_eq!(ProcId::parse_marker(bad), None, "{bad}");
        }
        let env = format!(
            "PATH=/bin\0HEXAPOD_LAUNCHERX=1:1\0{LAUNCHER_ENV}=812:99001\0{ARMED_ENV}=815\0A=b"
        );
        assert_eq!(marker_in_environ(env.as_bytes()), Some(l));
        assert_eq!(marker_in_environ(b"PATH=/bin\0HOME=/root\0"), None);
        assert!(armed(env.as_bytes(), 815), "the child the trampoline armed");
        assert!(
            !armed(env.as_bytes(), 816),
            "what it started inherits the variable"
        );
        assert!(!armed(b"PATH=/bin\0", 815));
    }

    #[test]
    fn orphans_are_the_processes_of_launchers_that_are_gone() {
        let id = |pid, start_ticks| ProcId { pid, start_ticks };
        let live = id(100, 7);
        let dead = id(200, 7);
        let reused = id(100, 9); // pid 100 now is `live`, a later process
        let o = |pid, launcher| Orphan {
            proc: id(pid, 8),
            launcher,
            armed: false,
        };
        let c = [
            o(101, live),
            o(201, dead),
            o(202, dead),
            o(102, reused),
            o(300, dead), // the sweeping launcher itself, started by a dead one
        ];
        let running = |l: &ProcId| *l == live;
        let pids = |v: Vec<Orphan>| v.iter().map(|o| o.proc.pid).collect::<Vec<_>>();
        assert_eq!(
            pids(select_orphans(&c, 300, Whose::AnyGone, running)),
            vec![201, 202, 102]
        );
        assert_eq!(
            pids(select_orphans(&c, 300, Whose::Of(dead), running)),
            vec![201, 202]
        );
        assert_eq!(
            pids(select_orphans(&c, 300, Whose::Of(live), running)),
            Vec::<i32>::new(),
            "a live launcher's children are never taken"
        );
    }

    #[test]
    fn the_guard_adds_no_sigterm_to_a_child_that_has_its_stop_signal() {
        let id = ProcId {
            pid: 5,
            start_ticks: 1,
        };
        let child = Orphan {
            proc: id,
            launcher: id,
            armed: true,
        };
        let grandchild = Orphan {
            armed: false,
            ..child
        };
        assert!(!needs_sigterm(&child, true), "its SIGINT is on its way");
        assert!(needs_sigterm(&grandchild, true), "nothing reached it");
        assert!(
            needs_sigterm(&child, false),
            "the sweep: that signal came long ago"
        );
    }
}
