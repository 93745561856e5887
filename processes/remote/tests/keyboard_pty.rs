//! The real `hexapod-remote keyboard` and `virtual-commander` with a pseudo-terminal as their
//! terminal: keys become MotionCommands (or Commander frames on a second pty), Ctrl-C quits with
//! exit status 0 and a stop, and the terminal's settings are restored afterwards.

// Test helpers outside #[test] functions: a failed set-up should fail the test loudly.
#![allow(clippy::expect_used)]

mod common;

use std::io::{Read, Write};
use std::os::fd::{AsFd, OwnedFd};
use std::process::{Command, Stdio};
use std::time::Duration;

use common::{BIN, ChildGuard, Deadline, unique_domain};
use hexapod_remote::commander::Decoder;
use hexapod_types::ipc::Ipc;
use hexapod_types::{MotionCommand, motion_flags, services};
use nix::sys::termios::{self, LocalFlags, SetArg};
use serialport::{SerialPort, TTYPort};

/// A pty whose slave is in ordinary cooked mode (echo, canonical), as a user's terminal is.
/// Returns the master, the slave port (kept open) and the slave opened again as the terminal.
fn cooked_terminal() -> (TTYPort, TTYPort, OwnedFd) {
    let (master, slave) = TTYPort::pair().expect("pty pair");
    let name = slave.name().expect("slave name");
    let file = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(&name)
        .expect("open the pty slave");
    let fd = OwnedFd::from(file);
    let mut t = termios::tcgetattr(fd.as_fd()).expect("tcgetattr");
    t.local_flags |= LocalFlags::ECHO | LocalFlags::ICANON | LocalFlags::ISIG;
    termios::tcsetattr(fd.as_fd(), SetArg::TCSANOW, &t).expect("tcsetattr");
    (master, slave, fd)
}

fn spawn_on(args: &[&str], domain: &str, tty: &OwnedFd) -> ChildGuard {
    let stdin = tty.try_clone().expect("dup tty");
    ChildGuard(
        Command::new(BIN)
            .args(args)
            .args(["--domain", domain])
            .stdin(Stdio::from(stdin))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("start hexapod-remote"),
    )
}

#[test]
fn keyboard_keys_become_commands_and_the_terminal_is_restored() {
    let deadline = Deadline::after(Duration::from_secs(30));
    let domain = unique_domain("kbd");
    let ipc = Ipc::open("kbd-test", &domain).expect("node");
    let commands = ipc
        .subscriber::<MotionCommand>(services::MOTION_COMMAND)
        .expect("subscriber");
    let (mut master, _slave, tty) = cooked_terminal();
    let before = termios::tcgetattr(tty.as_fd()).expect("tcgetattr");
    let mut child = spawn_on(&["keyboard"], &domain, &tty);
    // Three steps forward, one turn left, balance mode (L4 = key 4).
    let mut forward: Option<MotionCommand> = None;
    while forward.is_none() {
        deadline.check("waiting for the forward command");
        std::thread::sleep(Duration::from_millis(100));
        master.write_all(b"w").expect("key");
        commands
            .drain(|c| {
                if c.velocity_m_s[0] > 0.05 && c.yaw_rate_rad_s == 0.0 {
                    forward = Some(c);
                }
            })
            .expect("receive");
    }
    master.write_all(b"q4").expect("keys");
    let mut turning: Option<MotionCommand> = None;
    while turning.is_none() {
        deadline.check("waiting for the turn");
        std::thread::sleep(Duration::from_millis(20));
        commands
            .drain(|c| {
                if c.yaw_rate_rad_s > 0.0 && c.mode == 6 {
                    turning = Some(c);
                }
            })
            .expect("receive");
    }
    // Ctrl-C is a key in raw mode: the teleop quits cleanly and leaves a stop.
    master.write_all(&[0x03]).expect("ctrl-c");
    let status = loop {
        deadline.check("waiting for the teleop to quit");
        if let Some(s) = child.0.try_wait().expect("wait") {
            break s;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(status.success(), "{status}");
    let mut last = None;
    commands.drain(|c| last = Some(c)).expect("receive");
    let last = last.expect("the final stop");
    assert_eq!(
        last.flags & motion_flags::STOP,
        motion_flags::STOP,
        "{last:?}"
    );
    assert_eq!(last.velocity_m_s, [0.0, 0.0]);
    let after = termios::tcgetattr(tty.as_fd()).expect("tcgetattr");
    assert_eq!(after.local_flags, before.local_flags, "terminal restored");
    assert_eq!(after.input_flags, before.input_flags);
    assert_eq!(after.output_flags, before.output_flags);
}

#[test]
fn virtual_commander_sends_frames_from_keys() {
    let deadline = Deadline::after(Duration::from_secs(30));
    let domain = unique_domain("vcmd");
    let (mut keys, _slave, tty) = cooked_terminal();
    let (mut xbee, xbee_slave) = TTYPort::pair().expect("pty pair");
    xbee.set_timeout(Duration::from_millis(50))
        .expect("timeout");
    let port = xbee_slave.name().expect("name");
    let mut child = spawn_on(&["virtual-commander", "--port", &port], &domain, &tty);
    let mut decoder = Decoder::new();
    let mut centred = 0;
    let mut forward = None;
    let mut buf = [0u8; 256];
    while forward.is_none() {
        deadline.check("waiting for a forward frame");
        keys.write_all(b"w").expect("key");
        if let Ok(n) = xbee.read(&mut buf) {
            decoder.feed(&buf[..n], |f| {
                if f.left_v() == 0 {
                    centred += 1;
                } else if f.left_v() > 0 {
                    forward = Some(f);
                }
            });
        }
    }
    let f = forward.expect("frame");
    assert!(f.checksum_ok());
    assert_eq!(f.left_v() % hexapod_remote::teleop::STICK_STEP, 0);
    keys.write_all(&[0x04]).expect("ctrl-d");
    let status = loop {
        deadline.check("waiting for the virtual commander to quit");
        if let Some(s) = child.0.try_wait().expect("wait") {
            break s;
        }
        let _ = xbee.read(&mut buf);
    };
    assert!(status.success(), "{status}");
    drop(xbee_slave);
}
