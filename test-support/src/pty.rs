//! A child on a pseudo-terminal of its own, as in a terminal window or an ssh session: the
//! launcher's console rule and the dashboard are about what a *terminal* shows, which a pipe
//! cannot tell (raw mode, the alternate screen, `\r\n` translation all live in the tty layer).
//!
//! The child runs in a session of its own whose controlling terminal is the pty (`setsid -c`,
//! util-linux), so keys written to the master reach it as typed keys, Ctrl-C included (in raw
//! mode a byte, in cooked mode SIGINT to its foreground group). Everything it writes is
//! collected by a thread; the window has the size the test asks for.

use std::fs::File;
use std::io::{Read, Write};
use std::os::fd::OwnedFd;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

use nix::pty::Winsize;
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;

use crate::proc::{STOP_GRACE, stop_child};

/// A child whose stdin, stdout and stderr are one pseudo-terminal; stopped (SIGTERM, then
/// SIGKILL) and reaped on drop, pass or fail.
#[derive(Debug)]
pub struct OnPty {
    child: Child,
    screen: Arc<Mutex<Vec<u8>>>,
    master: File,
    /// Kept open so the terminal's mode can be read after the child ended.
    slave: OwnedFd,
}

impl OnPty {
    /// Runs `cmd` (its program, arguments, environment and directory) on a new `rows` x `cols`
    /// pty, in a session of its own. Panics if the pty or `setsid` is missing.
    pub fn spawn(cmd: &Command, rows: u16, cols: u16) -> Self {
        let size = Winsize {
            ws_row: rows,
            ws_col: cols,
            ws_xpixel: 0,
            ws_ypixel: 0,
        };
        #[allow(clippy::expect_used)]
        let pty = nix::pty::openpty(Some(&size), None).expect("openpty");
        #[allow(clippy::expect_used)]
        let fd = || Stdio::from(pty.slave.try_clone().expect("dup the pty's slave"));
        let mut run = Command::new("setsid");
        run.arg("-c").arg(cmd.get_program()).args(cmd.get_args());
        for (key, value) in cmd.get_envs() {
            match value {
                Some(v) => run.env(key, v),
                None => run.env_remove(key),
            };
        }
        if let Some(dir) = cmd.get_current_dir() {
            run.current_dir(dir);
        }
        run.stdin(fd()).stdout(fd()).stderr(fd());
        #[allow(clippy::expect_used)]
        let child = run
            .spawn()
            .expect("`setsid` (util-linux) runs the command on the pty");
        // The command holds copies of the slave until dropped: the reader below sees the end of
        // the output only once every copy but ours is closed.
        drop(run);
        let master = File::from(pty.master);
        #[allow(clippy::expect_used)]
        let mut reader = master.try_clone().expect("dup the pty's master");
        let screen = Arc::new(Mutex::new(Vec::new()));
        let into = Arc::clone(&screen);
        std::thread::spawn(move || {
            let mut chunk = [0u8; 4096];
            // EIO once the last slave descriptor of the child's session is closed.
            while let Ok(n) = reader.read(&mut chunk) {
                if n == 0 {
                    break;
                }
                into.lock()
                    .unwrap_or_else(PoisonError::into_inner)
                    .extend_from_slice(&chunk[..n]);
            }
        });
        Self {
            child,
            screen,
            master,
            slave: pty.slave,
        }
    }

    /// Every byte the terminal received so far.
    pub fn bytes(&self) -> Vec<u8> {
        self.screen
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .clone()
    }

    /// Everything the terminal received so far, as text (invalid UTF-8 replaced).
    pub fn text(&self) -> String {
        String::from_utf8_lossy(&self.bytes()).into_owned()
    }

    /// Types `keys` (written to the master, as a keyboard would).
    pub fn type_keys(&mut self, keys: &[u8]) {
        #[allow(clippy::expect_used)]
        self.master.write_all(keys).expect("write to the pty");
    }

    /// Waits until `pred` holds for the bytes received; panics with the text after `limit`.
    pub fn wait_until(&self, what: &str, limit: Duration, pred: impl Fn(&[u8]) -> bool) {
        let start = Instant::now();
        while !pred(&self.bytes()) {
            assert!(
                start.elapsed() < limit,
                "waited {limit:?} for {what}; the pty shows:\n{}",
                self.text()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Waits until the text received contains `text`.
    pub fn wait_for(&self, text: &str, limit: Duration) {
        self.wait_until(&format!("`{text}`"), limit, |b| {
            String::from_utf8_lossy(b).contains(text)
        });
    }

    /// The child's pid.
    pub fn pid(&self) -> i32 {
        i32::try_from(self.child.id()).unwrap_or(i32::MAX)
    }

    /// Sends `sig` to the child.
    pub fn signal(&self, sig: Signal) {
        let _ = kill(Pid::from_raw(self.pid()), sig);
    }

    /// Waits for the child to end; panics with the text after `limit`.
    pub fn wait_exit(&mut self, limit: Duration) -> ExitStatus {
        let start = Instant::now();
        loop {
            #[allow(clippy::expect_used)]
            if let Some(st) = self.child.try_wait().expect("try_wait") {
                return st;
            }
            assert!(
                start.elapsed() < limit,
                "the child did not end within {limit:?}; the pty shows:\n{}",
                self.text()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// The pty's slave side, to read the terminal's mode (`tcgetattr`) after the child ended.
    pub fn slave(&self) -> &OwnedFd {
        &self.slave
    }
}

impl Drop for OnPty {
    fn drop(&mut self) {
        stop_child(&mut self.child, STOP_GRACE);
    }
}

/// The byte offsets of every newline in `bytes` not preceded by a carriage return. A terminal
/// in cooked mode turns `\n` into `\r\n` itself (ONLCR), so a bare one on the master side was
/// written while the terminal was raw: the next line starts where the last ended, the
/// "staircase".
pub fn bare_newlines(bytes: &[u8]) -> Vec<usize> {
    bytes
        .iter()
        .enumerate()
        .filter(|&(i, b)| *b == b'\n' && (i == 0 || bytes[i - 1] != b'\r'))
        .map(|(i, _)| i)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::bare_newlines;

    #[test]
    fn only_newlines_without_a_carriage_return_are_bare() {
        assert!(bare_newlines(b"").is_empty());
        assert!(bare_newlines(b"a\r\nb\r\n").is_empty());
        assert_eq!(bare_newlines(b"\nx"), vec![0]);
        assert_eq!(bare_newlines(b"a\r\nb\nc\n\r\n"), vec![4, 6]);
        assert_eq!(bare_newlines(b"\r\r\n\n"), vec![3]);
    }
}
