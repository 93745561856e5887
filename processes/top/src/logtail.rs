//! Tailing the run folder's logs for the dashboard's log pane: `<run_dir>/*.log`, one file per
//! process (the launcher writes each child's output to `<name>.log` and its own to
//! `launch.log`), read as they grow.
//!
//! It exists because a process set with one terminal process (the teleop set) sends every other
//! process's output to these files: the log pane is where the operator still sees it. The
//! tailing is a plain type so its rules are unit-tested here; the binary runs [`LogTail::poll`]
//! on a thread of its own, so reading files never holds up the screen.
//!
//! Rules:
//! - Each poll lists the folder again: files that appear later are picked up (from their
//!   start), files that vanish are forgotten. Files already there at the first poll start at
//!   their last [`TailLimits::start_backlog`] bytes (the last lines, not an hour of history).
//! - Only new bytes are read: a file is stat'ed, and opened and read only when it grew; at most
//!   [`TailLimits::bytes_per_poll`] a poll over all files, shared among those that grew. A file
//!   more than [`TailLimits::max_behind`] behind (a process printing faster than the pane can
//!   follow) skips ahead to its newest bytes, and says how much it skipped.
//! - A line is given out once its newline arrives; a partial line waits (bounded by
//!   [`TailLimits::max_line`]: a longer line is cut there, marked with `…`, and the rest of it up
//!   to its newline is dropped).
//! - A file that gets shorter (truncated) or is another file under the same name (replaced:
//!   another inode) is read again from its start, with a marker line saying so.
//! - Bytes that are not UTF-8 become U+FFFD; control characters and ANSI escape sequences (a
//!   child's colours) are removed, tabs become a space, so a log line can never move the cursor
//!   or repaint the dashboard.
//! - Opening never blocks (`O_NONBLOCK`, and only regular files are opened: a FIFO named `x.log`
//!   is skipped), and nothing here panics: an unreadable folder or file is an error text, given
//!   out once until it changes.
//!
//! Lines of one poll come file by file (in name order): the files carry no common clock, and at
//! a few polls a second the order within one poll is the only thing lost.

use std::collections::{BTreeMap, VecDeque};
use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, SeekFrom};
use std::os::unix::fs::{MetadataExt, OpenOptionsExt};
use std::path::{Path, PathBuf};

/// The bounds of one poll.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TailLimits {
    /// Bytes read in one poll over all files.
    pub bytes_per_poll: u64,
    /// The longest line kept, bytes (a longer line is cut).
    pub max_line: usize,
    /// Files followed (the first ones by name; more are ignored, and said once).
    pub max_files: usize,
    /// Bytes read back from the end of files already there at the first poll.
    pub start_backlog: u64,
    /// A file further behind than this skips ahead to its newest bytes.
    pub max_behind: u64,
    /// Lines one poll gives out at most (the newest; a pane shows a screenful).
    pub max_lines_per_poll: usize,
}

impl Default for TailLimits {
    /// 64 KiB a poll (at 4 polls a second, 256 KiB/s of logs followed line by line: far more
    /// than the stack prints); lines of 512 bytes (wider than any terminal); 32 files (a set has
    /// about ten); the last 4 KiB of each file at start (some fifty lines); 256 KiB behind
    /// before skipping; 256 lines a poll.
    fn default() -> Self {
        Self {
            bytes_per_poll: 64 * 1024,
            max_line: 512,
            max_files: 32,
            start_backlog: 4 * 1024,
            max_behind: 256 * 1024,
            max_lines_per_poll: 256,
        }
    }
}

/// One line of a log.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogLine {
    /// The process: the file's name without `.log` (`gait`, `launch`).
    pub source: String,
    /// The line, cleaned (no control characters, valid UTF-8, at most the line limit).
    pub text: String,
    /// True for the tailer's own notes (a file truncated, replaced, skipped ahead).
    pub marker: bool,
}

/// What one poll found.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct TailPoll {
    /// New lines, oldest first within each file.
    pub lines: Vec<LogLine>,
    /// A problem with the folder or a file, given once until it changes.
    pub error: Option<String>,
}

/// A log found in the folder.
#[derive(Debug, Clone)]
struct Listed {
    /// The process: the file's name without `.log`.
    name: String,
    path: PathBuf,
    /// Device and inode.
    identity: (u64, u64),
    len: u64,
}

/// What is known of one followed file.
#[derive(Debug, Clone)]
struct Followed {
    /// Device and inode: another pair under the same name is another file.
    identity: (u64, u64),
    /// Bytes read so far.
    offset: u64,
    /// The start of a line whose newline has not come yet.
    partial: Vec<u8>,
    /// Dropping the rest of a line (cut at the limit, or started before the first byte read).
    discarding: bool,
}

/// Follows `*.log` in one folder.
#[derive(Debug)]
pub struct LogTail {
    dir: PathBuf,
    limits: TailLimits,
    /// By path: two names could clean to the same process name.
    files: BTreeMap<PathBuf, Followed>,
    polled: bool,
    last_error: Option<String>,
}

impl LogTail {
    /// Follows `dir` with the default limits.
    pub fn new(dir: impl Into<PathBuf>) -> Self {
        Self::with_limits(dir, TailLimits::default())
    }

    /// Follows `dir` with `limits`.
    pub fn with_limits(dir: impl Into<PathBuf>, limits: TailLimits) -> Self {
        Self {
            dir: dir.into(),
            limits,
            files: BTreeMap::new(),
            polled: false,
            last_error: None,
        }
    }

    /// The folder followed.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Reads what is new in every log since the last poll (see the module doc for the rules).
    pub fn poll(&mut self) -> TailPoll {
        let first = !self.polled;
        self.polled = true;
        let mut errors: Vec<String> = Vec::new();
        let listed = match self.list() {
            Ok(listed) => listed,
            Err(e) => {
                return TailPoll {
                    lines: Vec::new(),
                    error: self.once(Some(e)),
                };
            }
        };
        if listed.len() > self.limits.max_files {
            errors.push(format!(
                "{} logs in {}: following the first {} by name",
                listed.len(),
                self.dir.display(),
                self.limits.max_files
            ));
        }
        let listed: Vec<Listed> = listed.into_iter().take(self.limits.max_files).collect();
        self.files
            .retain(|path, _| listed.iter().any(|l| l.path == *path));

        let mut lines: VecDeque<LogLine> = VecDeque::new();
        // First what changed under each name, then who has bytes to read.
        let mut growing: Vec<(String, PathBuf, u64)> = Vec::new();
        for Listed {
            name,
            path,
            identity,
            len,
        } in listed
        {
            let f = self.files.entry(path.clone()).or_insert_with(|| {
                let offset = if first {
                    len.saturating_sub(self.limits.start_backlog)
                } else {
                    0
                };
                Followed {
                    identity,
                    offset,
                    partial: Vec::new(),
                    // Read from the middle of a file: its first line is a tail of one.
                    discarding: offset > 0,
                }
            });
            let restart = if f.identity != identity {
                Some("log replaced: reading the new file from its start")
            } else if len < f.offset {
                Some("log truncated: reading it again from its start")
            } else {
                None
            };
            if let Some(why) = restart {
                *f = Followed {
                    identity,
                    offset: 0,
                    partial: Vec::new(),
                    discarding: false,
                };
                push_bounded(
                    &mut lines,
                    marker(&name, why),
                    self.limits.max_lines_per_poll,
                );
            }
            let behind = len - f.offset;
            if behind > self.limits.max_behind {
                let to = (len - self.limits.bytes_per_poll.min(len)).max(f.offset);
                let skipped = to - f.offset;
                f.offset = to;
                f.partial.clear();
                f.discarding = true;
                push_bounded(
                    &mut lines,
                    marker(&name, &format!("{skipped} bytes skipped to keep up")),
                    self.limits.max_lines_per_poll,
                );
            }
            if len > f.offset {
                growing.push((name, path, len));
            }
        }

        let share = if growing.is_empty() {
            0
        } else {
            (self.limits.bytes_per_poll / growing.len() as u64).max(1)
        };
        for (name, path, len) in growing {
            let Some(f) = self.files.get_mut(&path) else {
                continue;
            };
            let want = (len - f.offset).min(share);
            match read_at(&path, f.identity, f.offset, want) {
                Ok(bytes) => {
                    f.offset += bytes.len() as u64;
                    split_lines(f, &bytes, self.limits.max_line, |text| {
                        push_bounded(
                            &mut lines,
                            LogLine {
                                source: name.clone(),
                                text,
                                marker: false,
                            },
                            self.limits.max_lines_per_poll,
                        );
                    });
                }
                Err(e) => errors.push(format!("cannot read {}: {e}", path.display())),
            }
        }
        let error = if errors.is_empty() {
            None
        } else {
            Some(errors.join("; "))
        };
        TailPoll {
            lines: lines.into(),
            error: self.once(error),
        }
    }

    /// The folder's regular `*.log` files, sorted by name.
    fn list(&self) -> Result<Vec<Listed>, String> {
        let entries = std::fs::read_dir(&self.dir)
            .map_err(|e| format!("cannot read the log folder {}: {e}", self.dir.display()))?;
        let mut found = Vec::new();
        for entry in entries.flatten() {
            let file_name = entry.file_name();
            let file_name = file_name.to_string_lossy();
            let Some(stem) = file_name.strip_suffix(".log") else {
                continue;
            };
            if stem.is_empty() {
                continue;
            }
            let path = entry.path();
            // Follows a symlink; a FIFO or a folder named x.log is not a log.
            let Ok(meta) = std::fs::metadata(&path) else {
                continue;
            };
            if meta.is_file() {
                found.push(Listed {
                    name: clean(stem.as_bytes()),
                    path,
                    identity: (meta.dev(), meta.ino()),
                    len: meta.len(),
                });
            }
        }
        found.sort_by(|a, b| a.name.cmp(&b.name));
        Ok(found)
    }

    /// `error` when it differs from the last one given out; `None` otherwise (or when clear).
    fn once(&mut self, error: Option<String>) -> Option<String> {
        if error == self.last_error {
            return None;
        }
        self.last_error.clone_from(&error);
        error
    }
}

fn marker(source: &str, text: &str) -> LogLine {
    LogLine {
        source: source.to_string(),
        text: format!("({text})"),
        marker: true,
    }
}

/// Keeps the newest `max` lines.
fn push_bounded(lines: &mut VecDeque<LogLine>, line: LogLine, max: usize) {
    if max == 0 {
        return;
    }
    if lines.len() == max {
        lines.pop_front();
    }
    lines.push_back(line);
}

/// Up to `want` bytes of the file at `path` from `offset`, if it is still the file `identity`
/// names (else nothing: the next poll sees the change).
fn read_at(path: &Path, identity: (u64, u64), offset: u64, want: u64) -> std::io::Result<Vec<u8>> {
    let file: File = OpenOptions::new()
        .read(true)
        .custom_flags(nix::fcntl::OFlag::O_NONBLOCK.bits())
        .open(path)?;
    let meta = file.metadata()?;
    if !meta.is_file() || (meta.dev(), meta.ino()) != identity {
        return Ok(Vec::new());
    }
    let mut file = file;
    file.seek(SeekFrom::Start(offset))?;
    let mut bytes = Vec::with_capacity(usize::try_from(want).unwrap_or(0).min(1 << 20));
    file.take(want).read_to_end(&mut bytes)?;
    Ok(bytes)
}

/// Feeds `bytes` to `f`'s line in progress; every completed line goes to `out`, cleaned.
fn split_lines(f: &mut Followed, bytes: &[u8], max_line: usize, mut out: impl FnMut(String)) {
    let mut rest = bytes;
    loop {
        let newline = rest.iter().position(|b| *b == b'\n');
        let segment = &rest[..newline.unwrap_or(rest.len())];
        if !f.discarding {
            let room = max_line.saturating_sub(f.partial.len());
            if segment.len() > room {
                f.partial.extend_from_slice(&segment[..room]);
                let mut text = clean(&f.partial);
                text.push('…');
                out(text);
                f.partial.clear();
                f.discarding = true;
            } else {
                f.partial.extend_from_slice(segment);
            }
        }
        let Some(at) = newline else {
            return;
        };
        if f.discarding {
            f.discarding = false;
        } else {
            out(clean(&f.partial));
        }
        f.partial.clear();
        rest = &rest[at + 1..];
    }
}

/// A log's bytes as text that cannot disturb the screen: UTF-8 (invalid bytes as U+FFFD),
/// without ANSI escape sequences and control characters, a tab as one space, no trailing `\r`.
pub fn clean(bytes: &[u8]) -> String {
    let text = String::from_utf8_lossy(bytes);
    let mut out = String::with_capacity(text.len());
    let mut chars = text.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '\u{1b}' => match chars.next() {
                // CSI (`ESC [`, colours and cursor moves): parameters and intermediates up to
                // a final character in 0x40..=0x7e.
                Some('[') => {
                    for c in chars.by_ref() {
                        if ('\u{40}'..='\u{7e}').contains(&c) {
                            break;
                        }
                    }
                }
                // OSC (`ESC ]`, a window title): up to BEL or ST (`ESC \`).
                Some(']') => {
                    while let Some(c) = chars.next() {
                        if c == '\u{7}' || (c == '\u{1b}' && chars.next_if_eq(&'\\').is_some()) {
                            break;
                        }
                    }
                }
                // Any other (`ESC ( B`, `ESC 7`): intermediates in 0x20..=0x2f, then one final.
                Some(c) if ('\u{20}'..='\u{2f}').contains(&c) => {
                    while chars
                        .next_if(|c| ('\u{20}'..='\u{2f}').contains(c))
                        .is_some()
                    {}
                    chars.next();
                }
                _ => {}
            },
            '\t' => out.push(' '),
            c if c.is_control() => {}
            c => out.push(c),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    fn append(dir: &Path, name: &str, bytes: &[u8]) {
        let mut f = OpenOptions::new()
            .create(true)
            .append(true)
            .open(dir.join(name))
            .expect("open");
        f.write_all(bytes).expect("write");
    }

    fn texts(p: &TailPoll) -> Vec<(String, String)> {
        p.lines
            .iter()
            .map(|l| (l.source.clone(), l.text.clone()))
            .collect()
    }

    fn pair(source: &str, text: &str) -> (String, String) {
        (source.to_string(), text.to_string())
    }

    #[test]
    fn only_new_lines_come_and_files_that_appear_later_are_read_from_their_start() {
        let dir = tempfile::tempdir().expect("tempdir");
        append(dir.path(), "gait.log", b"one\ntwo\n");
        append(dir.path(), "notes.txt", b"not a log\n");
        let mut t = LogTail::new(dir.path());
        assert_eq!(texts(&t.poll()), [pair("gait", "one"), pair("gait", "two")]);
        assert!(t.poll().lines.is_empty(), "nothing new, nothing given");
        append(dir.path(), "gait.log", b"three\n");
        append(dir.path(), "ik.log", b"ik up\n");
        append(dir.path(), "launch.log", b"2024-01-01T00:00:00Z started\n");
        let p = t.poll();
        assert_eq!(
            texts(&p),
            [
                pair("gait", "three"),
                pair("ik", "ik up"),
                pair("launch", "2024-01-01T00:00:00Z started")
            ]
        );
        assert_eq!(p.error, None);
    }

    #[test]
    fn files_already_there_start_at_their_last_lines() {
        let dir = tempfile::tempdir().expect("tempdir");
        let mut old = Vec::new();
        for k in 0..1000 {
            old.extend_from_slice(format!("line {k}\n").as_bytes());
        }
        append(dir.path(), "gait.log", &old);
        let limits = TailLimits {
            start_backlog: 30,
            ..TailLimits::default()
        };
        let mut t = LogTail::with_limits(dir.path(), limits);
        let p = t.poll();
        // 30 bytes back from the end is inside "line 996": that tail of a line is dropped.
        assert_eq!(
            texts(&p),
            [
                pair("gait", "line 997"),
                pair("gait", "line 998"),
                pair("gait", "line 999")
            ]
        );
    }

    #[test]
    fn a_partial_line_waits_for_its_newline() {
        let dir = tempfile::tempdir().expect("tempdir");
        let mut t = LogTail::new(dir.path());
        assert!(t.poll().lines.is_empty());
        append(dir.path(), "ik.log", b"half a ");
        assert!(t.poll().lines.is_empty(), "no newline yet");
        append(dir.path(), "ik.log", b"line\r\nnext");
        assert_eq!(texts(&t.poll()), [pair("ik", "half a line")]);
        append(dir.path(), "ik.log", b"\n");
        assert_eq!(texts(&t.poll()), [pair("ik", "next")]);
    }

    #[test]
    fn a_truncated_or_replaced_file_is_read_again_from_its_start() {
        let dir = tempfile::tempdir().expect("tempdir");
        let mut t = LogTail::new(dir.path());
        t.poll();
        append(dir.path(), "plant.log", b"first run\nmore\n");
        assert_eq!(t.poll().lines.len(), 2);
        // Truncated in place (same inode), then shorter content.
        std::fs::write(dir.path().join("plant.log"), b"new\n").expect("truncate");
        let p = t.poll();
        assert!(
            p.lines[0].marker && p.lines[0].text.contains("truncated"),
            "{p:?}"
        );
        assert_eq!(texts(&p)[1..], [pair("plant", "new")]);
        // Replaced: another file renamed over it, longer than what was read.
        let other = dir.path().join("other");
        std::fs::write(&other, b"replacement one\nreplacement two\n").expect("write");
        std::fs::rename(&other, dir.path().join("plant.log")).expect("rename");
        let p = t.poll();
        assert!(
            p.lines[0].marker && p.lines[0].text.contains("replaced"),
            "{p:?}"
        );
        assert_eq!(
            texts(&p)[1..],
            [
                pair("plant", "replacement one"),
                pair("plant", "replacement two")
            ]
        );
        // Removed: forgotten; back again: read from its start.
        std::fs::remove_file(dir.path().join("plant.log")).expect("remove");
        assert!(t.poll().lines.is_empty());
        append(dir.path(), "plant.log", b"again\n");
        assert_eq!(texts(&t.poll()), [pair("plant", "again")]);
    }

    #[test]
    fn bytes_that_are_not_utf8_and_escapes_cannot_reach_the_screen() {
        let dir = tempfile::tempdir().expect("tempdir");
        let mut t = LogTail::new(dir.path());
        t.poll();
        append(
            dir.path(),
            "imu.log",
            b"bad \xff\xfe bytes\n\x1b[31mred\x1b[0m\tand\x07 bell\x1b7\n\xe2\x82",
        );
        assert_eq!(
            texts(&t.poll()),
            [
                pair("imu", "bad \u{fffd}\u{fffd} bytes"),
                pair("imu", "red and bell")
            ]
        );
        // A character split between two reads is whole once its last byte comes.
        append(dir.path(), "imu.log", b"\xac euro\n");
        assert_eq!(texts(&t.poll()), [pair("imu", "€ euro")]);
        assert_eq!(clean(b"\x1b[12;3H\x1b(B\x00x\r"), "x");
        assert_eq!(clean(b"\x1b]0;title\x07a\x1b]2;t\x1b\\b\x1b"), "ab");
    }

    #[test]
    fn a_very_long_line_is_cut_and_the_next_one_comes_whole() {
        let dir = tempfile::tempdir().expect("tempdir");
        let limits = TailLimits {
            max_line: 10,
            ..TailLimits::default()
        };
        let mut t = LogTail::with_limits(dir.path(), limits);
        t.poll();
        append(dir.path(), "gait.log", b"0123456789abcdef");
        assert_eq!(texts(&t.poll()), [pair("gait", "0123456789…")]);
        append(dir.path(), "gait.log", &[b'x'; 5000]);
        assert!(
            t.poll().lines.is_empty(),
            "the rest of the cut line is dropped"
        );
        append(dir.path(), "gait.log", b"yz\nshort\n");
        assert_eq!(texts(&t.poll()), [pair("gait", "short")]);
        // A multi-byte character cut in half becomes U+FFFD, never a panic.
        append(dir.path(), "gait.log", "aéééééé\n".as_bytes());
        let p = t.poll();
        assert_eq!(texts(&p), [pair("gait", "aéééé\u{fffd}…")]);
    }

    #[test]
    fn a_poll_reads_a_bounded_share_and_a_file_far_behind_skips_ahead() {
        let dir = tempfile::tempdir().expect("tempdir");
        let limits = TailLimits {
            bytes_per_poll: 100,
            max_behind: 1000,
            ..TailLimits::default()
        };
        let mut t = LogTail::with_limits(dir.path(), limits);
        t.poll();
        // Two files of 20 lines of 10 bytes: 50 bytes each a poll.
        let mut block = Vec::new();
        for k in 0..20 {
            block.extend_from_slice(format!("line {k:04}\n").as_bytes());
        }
        append(dir.path(), "a.log", &block);
        append(dir.path(), "b.log", &block);
        let p = t.poll();
        let count = |p: &TailPoll, s: &str| p.lines.iter().filter(|l| l.source == s).count();
        assert_eq!((count(&p, "a"), count(&p, "b")), (5, 5), "{p:?}");
        let mut total = 10;
        for _ in 0..10 {
            total += t.poll().lines.len();
        }
        assert_eq!(total, 40, "every line comes, a share at a time");
        // Far behind: skipped to the newest bytes, said so.
        let mut flood = Vec::new();
        for k in 0..500 {
            flood.extend_from_slice(format!("flood {k:04}\n").as_bytes());
        }
        append(dir.path(), "a.log", &flood);
        let p = t.poll();
        assert!(
            p.lines[0].marker && p.lines[0].text.contains("skipped"),
            "{p:?}"
        );
        assert_eq!(
            p.lines.last().map(|l| l.text.as_str()),
            Some("flood 0499"),
            "{p:?}"
        );
        assert!(p.lines.len() <= 11);
    }

    #[test]
    fn many_files_are_bounded_and_said_once() {
        let dir = tempfile::tempdir().expect("tempdir");
        for k in 0..40 {
            append(dir.path(), &format!("p{k:02}.log"), b"hello\n");
        }
        let limits = TailLimits {
            max_files: 32,
            ..TailLimits::default()
        };
        let mut t = LogTail::with_limits(dir.path(), limits);
        let p = t.poll();
        assert_eq!(p.lines.len(), 32);
        assert_eq!(p.lines.last().map(|l| l.source.as_str()), Some("p31"));
        assert!(
            p.error.as_deref().is_some_and(|e| e.contains("40 logs")),
            "{p:?}"
        );
        assert_eq!(t.poll().error, None, "said once");
        // The lines a poll gives are bounded too (the newest kept).
        let limits = TailLimits {
            max_lines_per_poll: 3,
            ..TailLimits::default()
        };
        let mut t = LogTail::with_limits(dir.path(), limits);
        let p = t.poll();
        let sources: Vec<&str> = p.lines.iter().map(|l| l.source.as_str()).collect();
        assert_eq!(sources, ["p29", "p30", "p31"]);
    }

    #[test]
    fn a_missing_folder_or_a_fifo_is_an_error_or_skipped_never_a_hang() {
        let dir = tempfile::tempdir().expect("tempdir");
        let missing = dir.path().join("not-yet");
        let mut t = LogTail::new(&missing);
        let p = t.poll();
        assert!(
            p.error.as_deref().is_some_and(|e| e.contains("not-yet")),
            "{p:?}"
        );
        assert_eq!(t.poll().error, None, "said once");
        std::fs::create_dir(&missing).expect("mkdir");
        append(&missing, "gait.log", b"up\n");
        nix::unistd::mkfifo(&missing.join("fifo.log"), nix::sys::stat::Mode::S_IRWXU)
            .expect("mkfifo");
        std::fs::create_dir(missing.join("dir.log")).expect("mkdir");
        let p = t.poll();
        assert_eq!(texts(&p), [pair("gait", "up")]);
    }
}
