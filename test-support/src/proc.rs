//! A child process under test: output collected from both streams, a hard time limit, and no
//! process left behind when the test ends, pass or fail.

use std::io::Read;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;

/// How long a child gets to stop on SIGTERM before SIGKILL, when a test ends with it running.
pub const STOP_GRACE: Duration = Duration::from_secs(5);

/// Stops `child` if it still runs: SIGTERM, so that it removes its iceoryx2 node's files (and
/// whatever else it cleans up on a clean exit), then SIGKILL after `grace`; always reaps it.
/// For tests that hold a [`Child`] of their own (a custom stdin, a pseudo-terminal).
pub fn stop_child(child: &mut Child, grace: Duration) {
    if matches!(child.try_wait(), Ok(None)) {
        if let Ok(pid) = i32::try_from(child.id()) {
            let _ = kill(Pid::from_raw(pid), Signal::SIGTERM);
        }
        let end = Instant::now() + grace;
        while Instant::now() < end && matches!(child.try_wait(), Ok(None)) {
            std::thread::sleep(Duration::from_millis(10));
        }
        let _ = child.kill();
    }
    let _ = child.wait();
}

/// A shareable view of a [`Proc`]'s exit status (`try_wait` without owning the child).
#[derive(Debug, Clone)]
pub struct ChildHandle(Arc<Mutex<Child>>);

impl ChildHandle {
    /// The exit status if the child has exited, without waiting (as [`Child::try_wait`]).
    pub fn try_wait(&self) -> std::io::Result<Option<ExitStatus>> {
        lock(&self.0).try_wait()
    }
}

/// A running child: stdout and stderr read by threads into buffers, killed (SIGKILL) by a
/// watchdog once its time limit has passed, stopped (SIGTERM, then SIGKILL) and reaped on drop.
#[derive(Debug)]
pub struct Proc {
    program: String,
    pid: i32,
    child: Arc<Mutex<Child>>,
    out: Arc<Mutex<String>>,
    err: Arc<Mutex<String>>,
    readers: Vec<JoinHandle<()>>,
    over_limit: Arc<AtomicBool>,
    done: Arc<AtomicBool>,
    limit: Duration,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // A reader thread that panicked leaves its text usable.
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// `text` up to and with its last newline. A child's unbuffered stderr writes a formatted line
/// in several pieces (`eprintln!` writes each argument as it comes), so a line read mid-way
/// would match a needle early and be returned cut short.
fn complete_lines(text: &str) -> &str {
    text.rfind('\n').map_or("", |i| &text[..=i])
}

fn reader(mut pipe: impl Read + Send + 'static, into: Arc<Mutex<String>>) -> JoinHandle<()> {
    std::thread::spawn(move || {
        let mut buf = [0u8; 4096];
        while let Ok(n) = pipe.read(&mut buf) {
            if n == 0 {
                break;
            }
            lock(&into).push_str(&String::from_utf8_lossy(&buf[..n]));
        }
    })
}

impl Proc {
    /// Starts `cmd` with stdout and stderr piped (stdin as `cmd` has it, closed by
    /// [`crate::TestDomain::command`]); the child is killed once `limit` has passed.
    pub fn spawn(cmd: &mut Command, limit: Duration) -> Self {
        let program = cmd.get_program().to_string_lossy().into_owned();
        let mut child = cmd
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {program}: {e}"));
        let out = Arc::new(Mutex::new(String::new()));
        let err = Arc::new(Mutex::new(String::new()));
        let mut readers = Vec::new();
        if let Some(p) = child.stdout.take() {
            readers.push(reader(p, Arc::clone(&out)));
        }
        if let Some(p) = child.stderr.take() {
            readers.push(reader(p, Arc::clone(&err)));
        }
        let pid = i32::try_from(child.id()).unwrap_or(i32::MAX);
        let child = Arc::new(Mutex::new(child));
        let over_limit = Arc::new(AtomicBool::new(false));
        let done = Arc::new(AtomicBool::new(false));
        {
            let (child, over_limit, done) = (
                Arc::clone(&child),
                Arc::clone(&over_limit),
                Arc::clone(&done),
            );
            let end = Instant::now() + limit;
            std::thread::spawn(move || {
                while !done.load(Ordering::Relaxed) {
                    if Instant::now() >= end {
                        let mut c = lock(&child);
                        // Under the lock and only while not reaped: the pid is still ours.
                        if matches!(c.try_wait(), Ok(None)) {
                            over_limit.store(true, Ordering::Relaxed);
                            let _ = c.kill();
                        }
                        return;
                    }
                    std::thread::sleep(Duration::from_millis(20));
                }
            });
        }
        Self {
            program,
            pid,
            child,
            out,
            err,
            readers,
            over_limit,
            done,
            limit,
        }
    }

    /// The child's pid.
    pub fn pid(&self) -> i32 {
        self.pid
    }

    /// A handle that tells whether the child has exited (for a loop that also reads services).
    pub fn handle(&self) -> ChildHandle {
        ChildHandle(Arc::clone(&self.child))
    }

    /// What the child wrote on stdout so far.
    pub fn stdout(&self) -> String {
        lock(&self.out).clone()
    }

    /// What the child wrote on stderr so far.
    pub fn stderr(&self) -> String {
        lock(&self.err).clone()
    }

    /// Both streams, stderr first (each in order; two pipes read apart do not interleave by
    /// line), with a note when the time limit killed the child.
    pub fn output(&self) -> String {
        let note = if self.over_limit.load(Ordering::Relaxed) {
            format!("(killed: ran past its time limit of {:?})\n", self.limit)
        } else {
            String::new()
        };
        format!(
            "{note}--- {} stderr ---\n{}\n--- stdout ---\n{}",
            self.program,
            self.stderr(),
            self.stdout()
        )
    }

    /// Whether the child has exited (and its exit status), without waiting.
    pub fn try_status(&self) -> Option<ExitStatus> {
        lock(&self.child).try_wait().ok().flatten()
    }

    /// Waits until a line of either stream contains `text` and returns that line; panics with
    /// the output after `limit`, or when the child exits without it. While the child runs only
    /// whole lines (ended by a newline) are read; after it has exited, its last line too.
    pub fn wait_for_line(&self, text: &str, limit: Duration) -> String {
        let start = Instant::now();
        let find = |p: &Self, ended: bool| {
            let (out, err) = (p.stdout(), p.stderr());
            let (out, err) = if ended {
                (out.as_str(), err.as_str())
            } else {
                (complete_lines(&out), complete_lines(&err))
            };
            out.lines()
                .chain(err.lines())
                .find(|l| l.contains(text))
                .map(str::to_string)
        };
        loop {
            if let Some(line) = find(self, false) {
                return line;
            }
            if let Some(status) = self.try_status() {
                self.join_readers_briefly();
                if let Some(line) = find(self, true) {
                    return line;
                }
                panic!(
                    "{} ended ({status}) without `{text}`:\n{}",
                    self.program,
                    self.output()
                );
            }
            assert!(
                start.elapsed() < limit,
                "`{text}` did not appear within {limit:?}:\n{}",
                self.output()
            );
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Sends `sig` to the child (nothing if it has already been reaped).
    pub fn signal(&self, sig: Signal) {
        // try_wait under the lock: a reaped child's pid may belong to another process by now.
        let mut c = lock(&self.child);
        if matches!(c.try_wait(), Ok(None)) {
            let _ = kill(Pid::from_raw(self.pid), sig);
        }
    }

    /// Waits for the child to exit and for its output to be read to the end (or 2 s, when a
    /// grandchild keeps the pipes open); kills it and panics with the output after `limit`.
    pub fn wait(&mut self, limit: Duration) -> ExitStatus {
        let start = Instant::now();
        loop {
            if let Some(status) = self.try_status() {
                self.join_readers_briefly();
                return status;
            }
            if start.elapsed() > limit {
                let _ = lock(&self.child).kill();
                panic!(
                    "{} still running after {limit:?}:\n{}",
                    self.program,
                    self.output()
                );
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Whether the watchdog killed the child for running past its time limit.
    pub fn killed_by_limit(&self) -> bool {
        self.over_limit.load(Ordering::Relaxed)
    }

    /// After the exit, the readers need a moment to reach EOF; a grandchild holding the pipe
    /// open must not hang the test, so this waits at most 2 s and does not join.
    fn join_readers_briefly(&self) {
        let end = Instant::now() + Duration::from_secs(2);
        while Instant::now() < end && self.readers.iter().any(|r| !r.is_finished()) {
            std::thread::sleep(Duration::from_millis(10));
        }
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        self.done.store(true, Ordering::Relaxed);
        // A test that ended with the child running (a failed assertion): let it stop cleanly
        // (its iceoryx2 node removes its files), then make sure.
        stop_child(&mut lock(&self.child), STOP_GRACE);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_line_written_in_pieces_is_returned_whole() {
        // The needle is in the first piece; the rest of the line comes 300 ms later.
        let mut cmd = Command::new("sh");
        cmd.args([
            "-c",
            "printf 'found 18' >&2; sleep 0.3; printf ' go on\\n' >&2; sleep 5",
        ]);
        let p = Proc::spawn(&mut cmd, Duration::from_secs(20));
        assert_eq!(
            p.wait_for_line("found 18", Duration::from_secs(10)),
            "found 18 go on"
        );
    }

    #[test]
    fn a_last_line_without_newline_is_found_once_the_child_has_ended() {
        let mut cmd = Command::new("sh");
        cmd.args(["-c", "printf 'first\\nlast words'"]);
        let p = Proc::spawn(&mut cmd, Duration::from_secs(20));
        assert_eq!(
            p.wait_for_line("last", Duration::from_secs(10)),
            "last words"
        );
    }

    #[test]
    fn complete_lines_stops_at_the_last_newline() {
        assert_eq!(complete_lines("a\nb"), "a\n");
        assert_eq!(complete_lines("a\nb\n"), "a\nb\n");
        assert_eq!(complete_lines("partial"), "");
    }
}
