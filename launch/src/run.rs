//! The shell around [`Supervisor`]: the only place that spawns, signals and reaps.
//!
//! - Children run in their own process groups, so the terminal's Ctrl-C reaches only the
//!   launcher, which then stops them in its own order. Signals go to the whole group, and a
//!   group is SIGKILLed once its leader has been reaped, so nothing a child started outlives it.
//! - The launcher blocks SIGINT/SIGTERM/SIGHUP/SIGCHLD and reads them from a signalfd on a
//!   thread (no signal handler, no `unsafe`); std resets the mask in every child.
//! - The launcher is a child subreaper and reaps with `waitpid(-1)`: every child and every
//!   orphaned grandchild is reaped, so a crashed child never lingers as a zombie that iceoryx2
//!   would still count as alive.
//! - Children get their stop signal when the launcher dies (armed by the trampoline), carry
//!   the launcher's mark, and a guard process stops what is left once it is gone
//!   ([`orphans`]); children are spawned from the main thread only, the one the parent-death
//!   signal is tied to.
//! - Each output line is printed as `[name] line` (stdout to stdout, stderr to stderr) and
//!   appended to `<run_dir>/<name>.log` by one thread per pipe. All of the launcher's output
//!   goes through [`console`], which keeps it off the terminal while a `terminal = true`
//!   process has its screen there, and says afterwards what happened meanwhile.

use std::collections::HashMap;
use std::fs::File;
use std::io::{BufRead, BufReader, IsTerminal, Read, Write};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant, SystemTime};

use hexapod_types::ipc::{DOMAIN_ENV, Svc, domain_config};
use iceoryx2::prelude::*;
use iceoryx2::service::messaging_pattern::MessagingPattern;
use nix::errno::Errno;
use nix::sys::signal::{Signal, killpg};
use nix::sys::signalfd::{SigSet, SignalFd};
use nix::sys::wait::{Id, WaitPidFlag, WaitStatus, waitid, waitpid};
use nix::unistd::Pid;

use crate::cleanup;
use crate::config::{Plan, ProcessPlan, Readiness};
use crate::console::{self, Stream};
use crate::events::{CountError, Events};
use crate::orphans;
use crate::supervisor::{Action, Event, ExitKind, Outcome, Policy, Supervisor};

/// The first argument that makes the launcher's executable a trampoline (see [`exec_trampoline`]).
pub const TRAMPOLINE_ARG: &str = "--hexapod-launch-exec";
/// After [`TRAMPOLINE_ARG`]: take the terminal's foreground before running the program.
const TRAMPOLINE_TERMINAL: &str = "--terminal";
/// After [`TRAMPOLINE_ARG`] (and [`TRAMPOLINE_TERMINAL`]): `PID:SIGNAL`, arm the parent-death
/// signal and run the program only if the launcher PID is still the parent.
const TRAMPOLINE_PARENT_DEATH: &str = "--parent-death";

/// The environment variable that tells children where the run's files go.
pub const RUN_DIR_ENV: &str = "HEXAPOD_RUN_DIR";
/// How often service/file readiness is checked.
const READY_POLL: Duration = Duration::from_millis(50);
/// How long the launcher's event publisher stays after the set stopped, when someone reads it.
const EVENTS_LINGER: Duration = Duration::from_millis(300);
/// The longest the summary command may take.
const SUMMARY_TIMEOUT: Duration = Duration::from_secs(120);

/// What can go wrong in the shell itself (children failing is an [`Outcome`], not an error).
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// Signal setup failed.
    // The causes are part of the messages, not `source`s: this error is printed both alone
    // (`{}`, a child's log note) and in an anyhow chain (`{:#}`), which would print them twice.
    #[error("cannot set up signal handling: {0}")]
    Signals(nix::Error),
    /// A file of the run could not be written.
    #[error("{what}: {error}")]
    Io {
        /// What we were doing.
        what: String,
        /// The OS error.
        error: std::io::Error,
    },
}

fn io(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> RunError {
    let what = what.into();
    move |error| RunError::Io { what, error }
}

/// How to run a plan.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// The domain (`HEXAPOD_DOMAIN` of every child).
    pub domain: String,
    /// The run's folder (logs, recording).
    pub run_dir: PathBuf,
    /// Stop after this long.
    pub duration: Option<Duration>,
}

/// Blocks the launcher's stop signals and SIGCHLD and delivers them on a channel.
///
/// Must be created before any other thread exists, so that every thread inherits the mask.
#[derive(Debug)]
pub struct Signals {
    rx: Receiver<Signal>,
}

impl Signals {
    /// Blocks the signals and starts the reading thread.
    pub fn install() -> Result<Self, RunError> {
        let mut set = SigSet::empty();
        for s in [
            Signal::SIGINT,
            Signal::SIGTERM,
            Signal::SIGHUP,
            Signal::SIGCHLD,
        ] {
            set.add(s);
        }
        let mut mask = set;
        // Blocked, not read: giving the terminal back to ourselves from the background must not
        // stop us.
        mask.add(Signal::SIGTTOU);
        mask.thread_block().map_err(RunError::Signals)?;
        let fd = SignalFd::new(&set).map_err(RunError::Signals)?;
        let (tx, rx) = mpsc::channel();
        std::thread::Builder::new()
            .name("signals".into())
            .spawn(move || {
                while let Ok(Some(info)) = fd.read_signal() {
                    let Ok(sig) = Signal::try_from(info.ssi_signo as i32) else {
                        continue;
                    };
                    if tx.send(sig).is_err() {
                        break;
                    }
                }
            })
            .map_err(io("cannot start the signal thread"))?;
        Ok(Self { rx })
    }
}

/// If this process was started as a trampoline (`<launcher> --hexapod-launch-exec [--terminal]
/// [--parent-death PID:SIGNAL] PROGRAM ARGS...`), unblocks every signal and replaces itself
/// with PROGRAM; returns only if that fails (with the exit code to use), or `None` when this is
/// not a trampoline.
///
/// Why: the launcher blocks its stop signals to read them from a signalfd, a blocked mask
/// survives `exec`, and std's `Command` leaves it as it is; a child with SIGTERM blocked could
/// never be stopped. Unblocking in `pre_exec` would need `unsafe`; a second `exec` does not.
/// The same holds for the parent-death signal ([`orphans`]), set here before the `exec`.
pub fn exec_trampoline() -> Option<u8> {
    let mut args = std::env::args_os().skip(1).peekable();
    if args.next()? != TRAMPOLINE_ARG {
        return None;
    }
    if args.peek().is_some_and(|a| a == TRAMPOLINE_TERMINAL) {
        args.next();
        // Still with SIGTTOU blocked, so a background group may take the foreground; done here,
        // before the program runs, so it never finds itself in the background.
        let stdin = std::io::stdin();
        if stdin.is_terminal() {
            let _ = nix::unistd::tcsetpgrp(&stdin, nix::unistd::getpgrp());
        }
    }
    let armed = args.peek().is_some_and(|a| a == TRAMPOLINE_PARENT_DEATH);
    if armed {
        args.next();
        let guard = args.next().and_then(|a| parse_parent_death(a.to_str()?));
        let Some((launcher, signal)) = guard else {
            eprintln!("hexapod-launch: error: {TRAMPOLINE_PARENT_DEATH} needs PID:SIGNAL");
            return Some(127);
        };
        // Armed while the signals are still blocked: if the launcher dies from here on, the
        // signal stays pending and ends this process when they are unblocked, before the exec.
        if let Err(e) = nix::sys::prctl::set_pdeathsig(signal) {
            eprintln!("hexapod-launch: error: cannot set the parent-death signal: {e}");
            return Some(127);
        }
        if !orphans::still_ours(launcher, nix::unistd::getppid().as_raw()) {
            eprintln!(
                "hexapod-launch: the launcher (pid {launcher}) is gone; not starting the program"
            );
            return Some(127);
        }
    }
    let Some(program) = args.next() else {
        eprintln!("hexapod-launch: error: {TRAMPOLINE_ARG} needs a program");
        return Some(127);
    };
    if let Err(e) = SigSet::all().thread_unblock() {
        eprintln!("hexapod-launch: error: cannot unblock signals for the child: {e}");
        return Some(127);
    }
    let mut cmd = Command::new(&program);
    if armed {
        cmd.env(orphans::ARMED_ENV, std::process::id().to_string());
    }
    let err = cmd.args(args).exec();
    eprintln!(
        "hexapod-launch: error: cannot run {}: {err}",
        program.to_string_lossy()
    );
    Some(127)
}

/// The value after [`TRAMPOLINE_PARENT_DEATH`]: the launcher's pid and the signal number.
fn parent_death_value(launcher: i32, signal: Signal) -> String {
    format!("{launcher}:{}", signal as i32)
}

fn parse_parent_death(s: &str) -> Option<(i32, Signal)> {
    let (pid, sig) = s.split_once(':')?;
    Some((
        pid.parse().ok()?,
        Signal::try_from(sig.parse::<i32>().ok()?).ok()?,
    ))
}

/// The launcher's own executable. /proc/self/exe still runs when the launcher's file has been
/// replaced meanwhile (a rebuild during a long run), where the path current_exe() returns no
/// longer exists.
fn own_exe() -> std::io::Result<PathBuf> {
    let me = Path::new("/proc/self/exe");
    if me.exists() {
        Ok(me.to_path_buf())
    } else {
        std::env::current_exe()
    }
}

/// A command for `program` that starts with no signal blocked (through [`exec_trampoline`]),
/// owning the terminal's foreground if `terminal`, getting `death_signal` when the launcher
/// dies ([`orphans::parent_death_signal`]) and carrying the launcher's mark
/// ([`orphans::LAUNCHER_ENV`]).
fn clean_command(program: &Path, terminal: bool, death_signal: Signal) -> Command {
    let mut c = match own_exe() {
        Ok(me) => {
            let mut c = Command::new(me);
            c.arg(TRAMPOLINE_ARG);
            if terminal {
                c.arg(TRAMPOLINE_TERMINAL);
            }
            // The kernel sends it when the forking *thread* ends: only the main thread, which
            // lives as long as the launcher, may arm it (children are spawned there).
            let pid = nix::unistd::getpid();
            if nix::unistd::gettid() == pid {
                c.arg(TRAMPOLINE_PARENT_DEATH)
                    .arg(parent_death_value(pid.as_raw(), death_signal));
            }
            c.arg(program);
            c
        }
        // Without our own path the child keeps the mask; it still runs, and SIGKILL still works.
        Err(_) => Command::new(program),
    };
    if let Some(me) = orphans::ProcId::current() {
        c.env(orphans::LAUNCHER_ENV, me.marker());
    }
    c
}

/// Today's UTC date and time as `YYYY-MM-DD_HH-MM-SS`, for run folder names.
pub fn utc_stamp(t: SystemTime) -> String {
    let u = hexapod_types::time::UtcDateTime::from_system_time(t);
    format!(
        "{:04}-{:02}-{:02}_{:02}-{:02}-{:02}",
        u.year, u.month, u.day, u.hour, u.minute, u.second
    )
}

/// The folder for a new run under `root`: `root/<date-time>` (with `-2`, `-3`... if taken).
pub fn run_dir_path(root: &Path) -> PathBuf {
    let stamp = utc_stamp(SystemTime::now());
    let mut dir = root.join(&stamp);
    let mut n = 2;
    while dir.exists() {
        dir = root.join(format!("{stamp}-{n}"));
        n += 1;
    }
    dir
}

/// Creates the run folder and points `root/latest` at it.
pub fn create_run_dir(dir: &Path) -> Result<(), RunError> {
    std::fs::create_dir_all(dir).map_err(io(format!("cannot create {}", dir.display())))?;
    if let (Some(root), Some(name)) = (dir.parent(), dir.file_name()) {
        let latest = root.join("latest");
        // Only a convenience: a failure (another run racing) is not worth stopping for.
        let _ = std::fs::remove_file(&latest);
        let _ = std::os::unix::fs::symlink(name, &latest);
    }
    Ok(())
}

/// A readable account of a plan: what `--dry-run` prints and what goes into `launch.txt`.
pub fn describe(plan: &Plan, domain: &str, run_dir: &Path) -> String {
    let mut s = String::new();
    if let Some(d) = &plan.description {
        s.push_str(&format!("# {d}\n"));
    }
    s.push_str(&format!(
        "domain:  {domain}\nrun dir: {}\n",
        run_dir.display()
    ));
    for (i, p) in plan.processes.iter().enumerate() {
        s.push_str(&format!(
            "{}. {}: {}{} {}\n",
            i + 1,
            p.name,
            if p.found { "" } else { "NOT FOUND: " },
            p.program.display(),
            shell_words(&p.args)
        ));
        for (k, v) in &p.env {
            s.push_str(&format!("     env {k}={v}\n"));
        }
        let ready = match &p.ready {
            Readiness::Started => "started".to_string(),
            Readiness::Service(x) => format!("service {x}"),
            Readiness::File(f) => format!("file {}", f.display()),
            Readiness::Delay(d) => format!("after {:.2} s", d.as_secs_f64()),
        };
        let mut flags = Vec::new();
        if p.required {
            flags.push("required");
        }
        if p.ends_set {
            flags.push("ends the set");
        }
        if p.terminal {
            flags.push("terminal");
        }
        s.push_str(&format!(
            "     ready: {ready}; restart: {} (max {}, backoff {:.2} s); stop: {} then SIGKILL after {:.1} s{}{}\n",
            p.restart,
            p.max_restarts,
            p.backoff.as_secs_f64(),
            p.stop_signal.as_str(),
            p.stop_timeout.as_secs_f64(),
            if flags.is_empty() { "" } else { "; " },
            flags.join(", ")
        ));
    }
    for d in &plan.make_dirs {
        s.push_str(&format!("creates: {}\n", d.display()));
    }
    if let Some(cmd) = &plan.summary {
        s.push_str(&format!("summary: {}\n", shell_words(cmd)));
    }
    s
}

fn shell_words(words: &[String]) -> String {
    words
        .iter()
        .map(|w| {
            if !w.is_empty()
                && w.bytes()
                    .all(|b| b.is_ascii_alphanumeric() || b"-_./=:,@%+".contains(&b))
            {
                w.clone()
            } else {
                format!("'{}'", w.replace('\'', r"'\''"))
            }
        })
        .collect::<Vec<_>>()
        .join(" ")
}

/// Where a child's output goes.
#[derive(Debug, Clone)]
struct Sink {
    prefix: String,
    log: Arc<Mutex<File>>,
}

impl Sink {
    fn pump(
        self,
        pipe: impl Read + Send + 'static,
        to_stderr: bool,
    ) -> std::io::Result<JoinHandle<()>> {
        std::thread::Builder::new()
            .name(format!("out {}", self.prefix.trim()))
            .spawn(move || {
                let mut reader = BufReader::new(pipe);
                let mut line = Vec::with_capacity(256);
                let mut tagged = Vec::with_capacity(256);
                loop {
                    line.clear();
                    match reader.read_until(b'\n', &mut line) {
                        Ok(0) | Err(_) => break,
                        Ok(_) => {}
                    }
                    if line.last() != Some(&b'\n') {
                        line.push(b'\n');
                    }
                    // One write per line, so lines of different writers on one terminal do
                    // not interleave; none while another process owns the terminal. Output
                    // failures (a closed terminal) must not stop the pump: the child would
                    // block on a full pipe.
                    tagged.clear();
                    tagged.extend_from_slice(self.prefix.as_bytes());
                    tagged.extend_from_slice(&line);
                    let stream = if to_stderr { Stream::Err } else { Stream::Out };
                    console::write(stream, &tagged);
                    // Always, hold or not: the log is complete.
                    if let Ok(mut f) = self.log.lock() {
                        let _ = f.write_all(&line);
                    }
                }
            })
    }
}

/// The launcher's own log file in the run folder, once there is one.
static LAUNCH_LOG: std::sync::OnceLock<Mutex<File>> = std::sync::OnceLock::new();

/// Opens `<run_dir>/launch.log` for the launcher's messages (once; later calls keep it).
pub fn open_launch_log(run_dir: &Path) {
    if LAUNCH_LOG.get().is_some() {
        return;
    }
    if let Ok(f) = File::create(run_dir.join("launch.log")) {
        let _ = LAUNCH_LOG.set(Mutex::new(f));
    }
}

/// The launcher's own messages: in `<run_dir>/launch.log` (every one, once it is open) and as
/// `[launch] TEXT` on stderr, unless another process owns the terminal ([`console::note`]).
pub fn note(text: &str) {
    if let Some(Ok(mut f)) = LAUNCH_LOG.get().map(Mutex::lock) {
        let _ = writeln!(f, "{} {text}", utc_stamp(SystemTime::now()));
    }
    console::note(text);
}

struct Shell<'a> {
    plan: &'a Plan,
    opts: &'a RunOptions,
    pids: Vec<Option<i32>>,
    by_pid: HashMap<i32, usize>,
    logs: Vec<Option<Arc<Mutex<File>>>>,
    pumps: Vec<JoinHandle<()>>,
    prefixes: Vec<String>,
    terminal_owner: Option<i32>,
    /// The process whose screen the terminal is (see [`console`]): its pid.
    screen_owner: Option<i32>,
    our_pgrp: Pid,
    ice_config: Option<Config>,
    /// The launcher's node and event publisher; `None` when iceoryx2 could not be opened.
    events: Option<Events>,
    /// Processes whose service readiness could only be checked by existence (said once each).
    existence_only: Vec<bool>,
}

impl Shell<'_> {
    fn log_for(&mut self, idx: usize) -> Result<Arc<Mutex<File>>, RunError> {
        if let Some(Some(l)) = self.logs.get(idx) {
            return Ok(Arc::clone(l));
        }
        let path = self
            .opts
            .run_dir
            .join(format!("{}.log", self.plan.processes[idx].name));
        let f = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .map_err(io(format!("cannot open {}", path.display())))?;
        let l = Arc::new(Mutex::new(f));
        self.logs[idx] = Some(Arc::clone(&l));
        Ok(l)
    }

    fn spawn(&mut self, idx: usize) -> Result<i32, String> {
        let p: &ProcessPlan = &self.plan.processes[idx];
        let log = self.log_for(idx).map_err(|e| e.to_string())?;
        let mut cmd = clean_command(
            &p.program,
            p.terminal,
            orphans::parent_death_signal(p.stop_signal),
        );
        cmd.args(&p.args)
            .envs(&p.env)
            .env(DOMAIN_ENV, &self.opts.domain)
            .env(RUN_DIR_ENV, &self.opts.run_dir)
            .stdin(if p.terminal {
                Stdio::inherit()
            } else {
                Stdio::null()
            })
            .process_group(0);
        // A terminal process's screen is its interface (a status line redrawn with `\r`):
        // it writes to the terminal itself, unprefixed, when there is one.
        let own_screen = p.terminal && std::io::stdout().is_terminal();
        if own_screen {
            cmd.stdout(Stdio::inherit()).stderr(Stdio::inherit());
            // Before it exists, not after the spawn: the owner may draw at once, and a line of
            // another process relayed between its start and the hold would land on its screen
            // (seen on a loaded machine: `[chatty] line 1` after the owner's first line).
            console::hold(&p.name);
        } else {
            cmd.stdout(Stdio::piped()).stderr(Stdio::piped());
        }
        let mut child = cmd.spawn().map_err(|e| {
            if own_screen {
                console::unhold();
            }
            format!("{}: {e}", p.program.display())
        })?;
        let pid = child.id() as i32;
        if let Ok(mut f) = log.lock() {
            let _ = writeln!(
                f,
                "--- {} started: pid {pid}: {} {}",
                utc_stamp(SystemTime::now()),
                p.program.display(),
                shell_words(&p.args)
            );
            if own_screen {
                let _ = writeln!(f, "--- its output goes to the terminal, not into this log");
            }
        }
        let sink = Sink {
            prefix: self.prefixes[idx].clone(),
            log,
        };
        if let Some(out) = child.stdout.take()
            && let Ok(h) = sink.clone().pump(out, false)
        {
            self.pumps.push(h);
        }
        if let Some(err) = child.stderr.take()
            && let Ok(h) = sink.pump(err, true)
        {
            self.pumps.push(h);
        }
        // The Child handle is not needed: reaping is done with waitpid(-1).
        drop(child);
        if own_screen {
            self.screen_owner = Some(pid);
        }
        if p.terminal {
            self.give_terminal(pid);
        }
        self.pids[idx] = Some(pid);
        self.by_pid.insert(pid, idx);
        note(&format!("started {} (pid {pid})", p.name));
        Ok(pid)
    }

    fn give_terminal(&mut self, pid: i32) {
        let stdin = std::io::stdin();
        if !stdin.is_terminal() {
            return;
        }
        if nix::unistd::tcsetpgrp(&stdin, Pid::from_raw(pid)).is_ok() {
            self.terminal_owner = Some(pid);
            // It may have tried to read before it owned the terminal and been stopped for it.
            let _ = killpg(Pid::from_raw(pid), Signal::SIGCONT);
        }
    }

    fn take_terminal_back(&mut self) {
        if self.terminal_owner.take().is_some() {
            let _ = nix::unistd::tcsetpgrp(std::io::stdin(), self.our_pgrp);
        }
    }

    /// The screen owner is gone: the terminal is the launcher's again (its mode restored), and
    /// the user hears once what happened meanwhile.
    fn end_hold(&mut self) {
        self.screen_owner = None;
        if let Some(lines) = console::release(&self.opts.run_dir) {
            for l in lines {
                note(&l);
            }
        }
    }

    fn signal(&self, idx: usize, sig: Signal) {
        if let Some(pid) = self.pids[idx] {
            // ESRCH: it is already gone; its exit is on the way.
            let _ = killpg(Pid::from_raw(pid), sig);
        }
    }

    /// Reaps every child that has ended; returns the events for the supervisor.
    fn reap(&mut self, events: &mut Vec<Event>) {
        loop {
            // Peek first (WNOWAIT): while the ended child is not yet reaped its pid, and so its
            // process group id, cannot be reused, so the group kill below cannot hit a stranger.
            let peek = waitid(
                Id::All,
                WaitPidFlag::WEXITED | WaitPidFlag::WNOHANG | WaitPidFlag::WNOWAIT,
            );
            let (pid, how) = match peek {
                Ok(WaitStatus::Exited(pid, code)) => (pid, ExitKind::Code(code)),
                Ok(WaitStatus::Signaled(pid, sig, _)) => (pid, ExitKind::Signal(sig as i32)),
                Ok(WaitStatus::StillAlive) | Err(Errno::ECHILD) => return,
                Err(Errno::EINTR) => continue,
                Ok(_) | Err(_) => return,
            };
            let raw = pid.as_raw();
            // Whatever it left in its group goes with it.
            if self.by_pid.contains_key(&raw) {
                let _ = killpg(pid, Signal::SIGKILL);
            }
            let _ = waitpid(pid, Some(WaitPidFlag::WNOHANG));
            let Some(idx) = self.by_pid.remove(&raw) else {
                continue; // an orphaned grandchild, reaped as subreaper
            };
            self.pids[idx] = None;
            if self.terminal_owner == Some(raw) {
                self.take_terminal_back();
            }
            if self.screen_owner == Some(raw) {
                self.end_hold();
            }
            if !how.success() {
                self.remove_stale(&self.plan.processes[idx].name);
            }
            events.push(Event::Exited { idx, how });
        }
    }

    fn remove_stale(&self, after: &str) {
        match cleanup::remove_dead_nodes(&self.opts.domain) {
            Ok(r) if r.removed > 0 => note(&format!(
                "removed the iceoryx2 resources of {} dead node(s) (after {after})",
                r.removed
            )),
            Ok(_) => {}
            Err(e) => note(&format!("stale resource cleanup failed: {e}")),
        }
    }

    /// Publishes one of the supervisor's events; a failure is said once and changes nothing.
    fn publish(&mut self, event: hexapod_types::LaunchEvent) {
        if let Some(e) = &mut self.events
            && let Some(why) = e.publish(event)
        {
            note(&format!(
                "warning: cannot publish on {}: {why}; the set runs on without the launcher's events",
                hexapod_types::services::LAUNCH_EVENTS
            ));
        }
    }

    /// Whether process `idx`'s readiness condition holds. A service counts once it has a
    /// publisher: a subscriber of another process creates the service too (the gait's creates
    /// `hexapod/servo/state` before the plant runs), and that says nothing of the process.
    fn ready_now(&mut self, idx: usize) -> bool {
        match &self.plan.processes[idx].ready {
            Readiness::Service(name) => {
                let counted = self.events.as_ref().map(|e| e.publishers(name));
                match counted {
                    Some(Ok(n)) => return n.is_some_and(|n| n > 0),
                    // Perhaps being created right now: asked again at the next poll.
                    Some(Err(CountError::Failed(_))) => return false,
                    Some(Err(why @ CountError::Foreign(_))) if !self.existence_only[idx] => {
                        self.existence_only[idx] = true;
                        note(&format!(
                            "{}: cannot count the publishers of {name} ({why}); its existence counts as ready",
                            self.plan.processes[idx].name
                        ));
                    }
                    Some(Err(CountError::Foreign(_))) | None => {}
                }
                let (Some(config), Ok(name)) = (&self.ice_config, ServiceName::new(name)) else {
                    return false;
                };
                Svc::does_exist(&name, config, MessagingPattern::PublishSubscribe).unwrap_or(false)
            }
            Readiness::File(path) => path.exists(),
            Readiness::Started | Readiness::Delay(_) => true,
        }
    }
}

fn prefixes(plan: &Plan) -> Vec<String> {
    let width = plan
        .processes
        .iter()
        .map(|p| p.name.len())
        .max()
        .unwrap_or(0);
    let color = std::io::stdout().is_terminal() && std::env::var_os("NO_COLOR").is_none();
    const PALETTE: [u8; 6] = [36, 33, 32, 35, 34, 31];
    plan.processes
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let tag = format!("[{}]{:pad$} ", p.name, "", pad = width - p.name.len());
            if color {
                format!("\x1b[{}m{tag}\x1b[0m", PALETTE[i % PALETTE.len()])
            } else {
                tag
            }
        })
        .collect()
}

/// The guard of this launcher's children ([`orphans::Guard`]): held until the process ends, so
/// it also covers the summary command.
static GUARD: std::sync::OnceLock<orphans::Guard> = std::sync::OnceLock::new();

/// Starts the guard, giving the orphans as long after SIGTERM as an orderly stop would have.
fn start_guard(plan: &Plan) {
    if GUARD.get().is_some() {
        return;
    }
    let grace = plan
        .processes
        .iter()
        .map(|p| p.stop_timeout)
        .max()
        .unwrap_or(orphans::SWEEP_GRACE);
    let started = orphans::ProcId::current()
        .ok_or_else(|| std::io::Error::other("cannot read /proc/self/stat"))
        .and_then(|me| {
            // Its real path if there is one (at start there is): `ps` then shows the guard as
            // hexapod-launch, where /proc/self/exe would name it `exe`.
            let exe = std::env::current_exe()
                .ok()
                .filter(|p| p.exists())
                .map_or_else(own_exe, Ok)?;
            orphans::Guard::start(&exe, me, grace)
        });
    match started {
        Ok(g) => {
            let _ = GUARD.set(g);
        }
        // The parent-death signal and the next start's sweep still cover the children.
        Err(e) => note(&format!("warning: cannot start the orphan guard: {e}")),
    }
}

/// Runs the plan to its end: starts, supervises, stops; then cleans the domain.
/// `signals` must have been installed before any thread was started.
pub fn run(plan: &Plan, opts: &RunOptions, signals: &Signals) -> Result<Outcome, RunError> {
    open_launch_log(&opts.run_dir);
    // The user's mode, before any child can change it: put back when a screen owner ends.
    console::save_terminal_mode();
    // Orphaned grandchildren come to us to be reaped instead of to init.
    let _ = nix::sys::prctl::set_child_subreaper(true);
    // Before the shared memory is cleaned: what they hold is released only once they are gone.
    let orphans = orphans::find_orphans(orphans::Whose::AnyGone);
    if !orphans.is_empty() {
        let s = orphans::stop(&orphans, false, orphans::SWEEP_GRACE);
        note(&format!(
            "stopped {} process(es) that dead launchers left running ({} needed SIGKILL)",
            orphans.len(),
            s.killed
        ));
    }
    start_guard(plan);
    for d in cleanup::sweep_abandoned_runs(&opts.domain) {
        note(&format!(
            "cleaned up the leftovers of abandoned run domain `{d}`"
        ));
    }
    match cleanup::remove_dead_nodes(&opts.domain) {
        Ok(r) if r.removed > 0 => note(&format!(
            "removed the iceoryx2 resources of {} dead node(s) an earlier run left in domain `{}`",
            r.removed, opts.domain
        )),
        Ok(r) if r.alive > 0 => note(&format!(
            "warning: {} iceoryx2 node(s) already alive in domain `{}`",
            r.alive, opts.domain
        )),
        Ok(_) => {}
        Err(e) => note(&format!("stale resource cleanup failed: {e}")),
    }
    std::fs::write(
        opts.run_dir.join("launch.txt"),
        describe(plan, &opts.domain, &opts.run_dir),
    )
    .map_err(io("cannot write launch.txt"))?;
    // After the cleanup (it counts the nodes alive), before the first child: the event service
    // and its history exist before anyone can subscribe.
    let events = match Events::open(&opts.domain) {
        Ok((e, None)) => Some(e),
        Ok((e, Some(why))) => {
            note(&format!(
                "warning: cannot publish on {}: {why}; the set runs on without the launcher's events",
                hexapod_types::services::LAUNCH_EVENTS
            ));
            Some(e)
        }
        Err(why) => {
            note(&format!(
                "warning: cannot open the launcher's iceoryx2 node: {why}; no launch events, and service readiness only checks that the service exists"
            ));
            None
        }
    };

    let n = plan.processes.len();
    let mut shell = Shell {
        plan,
        opts,
        pids: vec![None; n],
        by_pid: HashMap::new(),
        logs: vec![None; n],
        pumps: Vec::new(),
        prefixes: prefixes(plan),
        terminal_owner: None,
        screen_owner: None,
        our_pgrp: nix::unistd::getpgrp(),
        ice_config: domain_config(&opts.domain).ok(),
        events,
        existence_only: vec![false; n],
    };
    let mut sup = Supervisor::new(
        plan.processes.iter().map(Policy::from).collect(),
        opts.duration,
    );
    let start = Instant::now();
    let mut events: Vec<Event> = Vec::new();
    let outcome = loop {
        let now = start.elapsed();
        let consumed = std::mem::take(&mut events);
        for action in sup.step(now, &consumed) {
            match action {
                Action::Spawn(i) => match shell.spawn(i) {
                    Ok(pid) => events.push(Event::Spawned { idx: i, pid }),
                    Err(error) => events.push(Event::SpawnFailed { idx: i, error }),
                },
                Action::Signal(i, sig) => shell.signal(i, sig),
                Action::Kill(i) => shell.signal(i, Signal::SIGKILL),
                Action::Note(text) => note(&text),
                Action::Publish(event) => {
                    console::event(&event);
                    shell.publish(event);
                }
            }
        }
        if let Some(o) = sup.outcome() {
            break o.clone();
        }
        if !events.is_empty() {
            continue;
        }
        let now = start.elapsed();
        let mut wait = sup
            .next_deadline()
            .map_or(Duration::from_millis(500), |d| d.saturating_sub(now))
            .min(Duration::from_millis(500));
        let awaiting = sup.awaiting_readiness();
        if !awaiting.is_empty() {
            wait = wait.min(READY_POLL);
        }
        let mut got = match signals.rx.recv_timeout(wait) {
            Ok(s) => vec![s],
            Err(RecvTimeoutError::Timeout) => vec![],
            Err(RecvTimeoutError::Disconnected) => {
                std::thread::sleep(wait);
                vec![]
            }
        };
        got.extend(signals.rx.try_iter());
        for s in got {
            if s != Signal::SIGCHLD {
                events.push(Event::StopRequested(s));
            }
        }
        shell.reap(&mut events);
        for idx in sup.awaiting_readiness() {
            if shell.ready_now(idx) {
                events.push(Event::Ready { idx });
            }
        }
    };
    shell.take_terminal_back();
    // An owner never reaped (given up on after SIGKILL) still gets its report.
    shell.end_hold();
    note(&format!("set stopped: {outcome}"));
    // Give the pumps a moment to print the last lines of the processes.
    let deadline = Instant::now() + Duration::from_secs(2);
    while shell.pumps.iter().any(|h| !h.is_finished()) && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(10));
    }
    // Orphaned grandchildren (we are their subreaper) that are still on their way out.
    let deadline = Instant::now() + Duration::from_secs(1);
    loop {
        match waitpid(Pid::from_raw(-1), Some(WaitPidFlag::WNOHANG)) {
            Ok(WaitStatus::StillAlive) if Instant::now() < deadline => {
                std::thread::sleep(Duration::from_millis(10));
            }
            Ok(WaitStatus::StillAlive) | Err(_) => break,
            Ok(_) => {}
        }
    }
    // A dropped publisher takes its unread samples with it: a reader still attached (a tool, a
    // test; the recorder has gone by now) gets a moment for the last events. Then the node goes,
    // before the domain is cleaned.
    if let Some(events) = shell.events.take() {
        if events.subscribers() > 0 {
            std::thread::sleep(EVENTS_LINGER);
        }
        drop(events);
    }
    match cleanup::finish_domain(&opts.domain) {
        Ok((_, left)) if !left.is_empty() => note(&format!(
            "warning: shared memory of domain `{}` still present: {}",
            opts.domain,
            left.iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        )),
        Ok(_) => {}
        Err(e) => note(&format!("final cleanup failed: {e}")),
    }
    Ok(outcome)
}

/// Runs the summary command, prints its output and keeps it in `<run_dir>/summary.txt`.
/// Returns whether it succeeded.
/// A Ctrl-C meanwhile ends it.
pub fn summarize(
    plan: &Plan,
    opts: &RunOptions,
    lookup: &crate::config::Lookup,
    signals: &Signals,
) -> bool {
    let Some((cmd, args)) = plan.summary.as_ref().and_then(|s| s.split_first()) else {
        return true;
    };
    let Some(program) = lookup.find(cmd) else {
        note(&format!(
            "summary: `{cmd}` not found next to the launcher or on PATH"
        ));
        return false;
    };
    let child = clean_command(&program, false, Signal::SIGTERM)
        .args(args)
        .env(DOMAIN_ENV, &opts.domain)
        .env(RUN_DIR_ENV, &opts.run_dir)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .process_group(0)
        .spawn();
    let child = match child {
        Ok(c) => c,
        Err(e) => {
            note(&format!("summary: cannot run {}: {e}", program.display()));
            return false;
        }
    };
    let pid = child.id() as i32;
    let (tx, rx) = mpsc::channel();
    let waiter = std::thread::spawn(move || {
        let _ = tx.send(child.wait_with_output());
    });
    let start = Instant::now();
    let result = loop {
        match rx.recv_timeout(Duration::from_millis(50)) {
            Ok(r) => break r,
            Err(RecvTimeoutError::Disconnected) => return false,
            Err(RecvTimeoutError::Timeout) => {}
        }
        let stop = signals.rx.try_iter().find(|s| *s != Signal::SIGCHLD);
        if stop.is_some() || start.elapsed() > SUMMARY_TIMEOUT {
            let _ = killpg(Pid::from_raw(pid), Signal::SIGKILL);
            let _ = waiter.join();
            note(match stop {
                Some(_) => "summary: interrupted",
                None => "summary: timed out",
            });
            return false;
        }
    };
    let _ = waiter.join();
    match result {
        Ok(out) => {
            console::write(Stream::Out, &out.stdout);
            let _ = std::fs::write(opts.run_dir.join("summary.txt"), &out.stdout);
            if !out.status.success() {
                note(&format!("summary: {} ended with {}", cmd, out.status));
            }
            out.status.success()
        }
        Err(e) => {
            note(&format!("summary: {e}"));
            false
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::UNIX_EPOCH;

    #[test]
    fn utc_stamps_are_calendar_dates() {
        assert_eq!(utc_stamp(UNIX_EPOCH), "1970-01-01_00-00-00");
        let t = UNIX_EPOCH + Duration::from_secs(951_782_400 + 3_723); // 2000-02-29 01:02:03
        assert_eq!(utc_stamp(t), "2000-02-29_01-02-03");
        let t = UNIX_EPOCH + Duration::from_secs(1_798_761_599); // 2026-12-31 23:59:59
        assert_eq!(utc_stamp(t), "2026-12-31_23-59-59");
    }

    #[test]
    fn the_parent_death_argument_round_trips() {
        let v = parent_death_value(4242, Signal::SIGINT);
        assert_eq!(parse_parent_death(&v), Some((4242, Signal::SIGINT)));
        for bad in ["4242", "4242:", "x:2", "4242:999", "4242:SIGINT"] {
            assert_eq!(parse_parent_death(bad), None, "{bad}");
        }
    }

    #[test]
    fn words_are_quoted_only_when_needed() {
        let w = |v: &[&str]| shell_words(&v.iter().map(|s| s.to_string()).collect::<Vec<_>>());
        assert_eq!(w(&["-o", "/tmp/a.mcap"]), "-o /tmp/a.mcap");
        assert_eq!(w(&["two words", ""]), "'two words' ''");
        assert_eq!(w(&["it's"]), r"'it'\''s'");
    }
}
