//! `hexapod-top --teleop` on a pseudo-terminal of its own (test-support's `OnPty`), in a private
//! domain with a subscriber on `hexapod/motion/command` here: typed `w`s become commands with a
//! forward velocity, Esc (a teleop quit key: `q` turns) ends it with
//! code 0, the last command is the core's stop, and the terminal is back out of the alternate
//! screen and raw mode. A SIGTERM ends it with the stop too, and so does a terminal that hangs
//! up (an ssh link that drops: the pty's master closed).

// Test helpers: a failed step is a failed test.
#![allow(clippy::expect_used)]

use std::os::fd::AsFd;
use std::time::{Duration, Instant};

use hexapod_test_support::{OnPty, TestDomain};
use hexapod_types::ipc::{Ipc, Subscriber};
use hexapod_types::{MotionCommand, motion_flags, services};
use nix::fcntl::OFlag;
use nix::sys::signal::Signal;
use nix::sys::termios::{self, LocalFlags};

const LIMIT: Duration = Duration::from_secs(20);

/// The dashboard with the teleop on a 80x24 pty in `domain`, and the test's command reader.
fn start(domain: &TestDomain) -> (OnPty, Ipc, Subscriber<MotionCommand>) {
    let ipc = Ipc::open("teleop-test", domain.name()).expect("node");
    let commands = ipc
        .subscriber::<MotionCommand>(services::MOTION_COMMAND)
        .expect("subscriber");
    let mut cmd = domain.command(env!("CARGO_BIN_EXE_hexapod-top"));
    cmd.args(["--teleop", "--rate", "10"])
        .env_remove("HEXAPOD_RUN_DIR");
    let pty = OnPty::spawn(&cmd, 24, 80);
    pty.wait_for("Esc quit", LIMIT);
    (pty, ipc, commands)
}

/// Every command received until `until` holds for one (or the limit passes: a failed test).
fn commands_until(
    commands: &Subscriber<MotionCommand>,
    pty: &mut OnPty,
    keys: &[u8],
    until: impl Fn(&MotionCommand) -> bool,
) -> Vec<MotionCommand> {
    let start = Instant::now();
    let mut got = Vec::new();
    loop {
        assert!(
            start.elapsed() < LIMIT,
            "no such command within {LIMIT:?}: {got:?}\n{}",
            pty.text()
        );
        if !keys.is_empty() {
            pty.type_keys(keys);
        }
        std::thread::sleep(Duration::from_millis(100));
        let mut done = false;
        commands
            .drain(|c| {
                done |= until(&c);
                got.push(c);
            })
            .expect("receive");
        if done {
            return got;
        }
    }
}

fn is_stop(c: &MotionCommand) -> bool {
    c.flags & motion_flags::STOP != 0 && c.velocity_m_s == [0.0, 0.0] && c.yaw_rate_rad_s == 0.0
}

/// The terminal was left as found: out of the alternate screen, canonical with echo.
fn check_restored(pty: &OnPty) {
    let out = pty.text();
    let enter = out
        .find("\x1b[?1049h")
        .expect("entered the alternate screen");
    let leave = out.rfind("\x1b[?1049l").expect("left the alternate screen");
    assert!(leave > enter, "{out:?}");
    let t = termios::tcgetattr(pty.slave().as_fd()).expect("tcgetattr");
    assert!(
        t.local_flags
            .contains(LocalFlags::ICANON | LocalFlags::ECHO),
        "{:?}",
        t.local_flags
    );
}

#[test]
fn w_drives_forward_esc_quits_with_a_stop_and_the_terminal_is_restored() {
    let domain = TestDomain::new("top-teleop");
    let (mut pty, _ipc, commands) = start(&domain);
    // Stopped and centred until a key: the first commands carry no motion.
    let first = commands_until(&commands, &mut pty, b"", |_| true);
    assert!(
        first.iter().all(|c| c.velocity_m_s == [0.0, 0.0]),
        "{first:?}"
    );
    let forward = commands_until(&commands, &mut pty, b"w", |c| c.velocity_m_s[0] > 0.0);
    let c = forward.last().expect("a forward command");
    assert!(c.velocity_m_s[0] > 0.0 && c.yaw_rate_rad_s == 0.0, "{c:?}");
    assert!(!is_stop(c), "{c:?}");
    // q is the teleop's turn left here, not a quit.
    let turning = commands_until(&commands, &mut pty, b"q", |c| c.yaw_rate_rad_s > 0.0);
    assert!(turning.iter().all(|c| !is_stop(c)), "q did not end it");
    // The teleop pane and its keys were drawn (what it shows is tests/screen.rs's: ratatui
    // sends only the cells that change, so the pty's bytes are no screen to read).
    assert!(pty.text().contains("teleop"), "the pane");

    pty.type_keys(b"\x1b");
    let status = pty.wait_exit(LIMIT);
    assert_eq!(status.code(), Some(0), "{}", pty.text());
    let mut last = None;
    commands.drain(|c| last = Some(c)).expect("receive");
    let last = last.expect("the last command");
    assert!(is_stop(&last), "the last command is a stop: {last:?}");
    check_restored(&pty);
}

#[test]
fn sigterm_ends_it_with_a_stop_too() {
    let domain = TestDomain::new("top-teleop-term");
    let (mut pty, _ipc, commands) = start(&domain);
    commands_until(&commands, &mut pty, b"w", |c| c.velocity_m_s[0] > 0.0);
    pty.signal(Signal::SIGTERM);
    let status = pty.wait_exit(LIMIT);
    assert_eq!(status.code(), Some(0), "{}", pty.text());
    let mut last = None;
    commands.drain(|c| last = Some(c)).expect("receive");
    let last = last.expect("the last command");
    assert!(is_stop(&last), "{last:?}");
    check_restored(&pty);
}

#[test]
fn a_terminal_that_hangs_up_ends_it_with_a_stop() {
    use std::process::{Command, Stdio};
    let domain = TestDomain::new("top-teleop-hup");
    let ipc = Ipc::open("teleop-test", domain.name()).expect("node");
    let commands = ipc
        .subscriber::<MotionCommand>(services::MOTION_COMMAND)
        .expect("subscriber");
    // The pty opened close-on-exec from the start: the other tests' children (started from
    // other threads meanwhile) must not inherit the master, or closing it hangs nothing up.
    let master = nix::pty::posix_openpt(OFlag::O_RDWR | OFlag::O_NOCTTY | OFlag::O_CLOEXEC)
        .expect("posix_openpt");
    nix::pty::grantpt(&master).expect("grantpt");
    nix::pty::unlockpt(&master).expect("unlockpt");
    let slave_name = nix::pty::ptsname_r(&master).expect("ptsname");
    let slave = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(&slave_name)
        .expect("open the slave");
    let fd = || Stdio::from(slave.try_clone().expect("dup"));
    let mut child = Command::new("setsid")
        .arg("-c")
        .arg(env!("CARGO_BIN_EXE_hexapod-top"))
        .args(["--teleop", "--domain", domain.name()])
        .env_remove("HEXAPOD_RUN_DIR")
        .stdin(fd())
        .stdout(fd())
        .stderr(fd())
        .spawn()
        .expect("setsid");
    drop(slave);
    let mut master = std::fs::File::from(std::os::fd::OwnedFd::from(master));
    // Its screen is drawn; keys drive it forward.
    let start = Instant::now();
    let mut forward = false;
    while !forward {
        assert!(start.elapsed() < LIMIT, "no forward command");
        std::io::Write::write_all(&mut master, b"w").expect("key");
        std::thread::sleep(Duration::from_millis(100));
        commands
            .drain(|c| forward |= c.velocity_m_s[0] > 0.0)
            .expect("receive");
    }
    // The link drops: the master closes, the terminal hangs up.
    drop(master);
    let status = loop {
        if let Some(status) = child.try_wait().expect("wait") {
            break status;
        }
        if start.elapsed() > LIMIT {
            let _ = child.kill();
            panic!("still running {LIMIT:?} after the hang-up");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    // It ended its own way, not by SIGHUP's default action nor a panic: the hang-up's SIGCONT
    // ends the loop as a signal does (0), or the terminal fails first (an error, 1).
    assert!(matches!(status.code(), Some(0 | 1)), "{status}");
    let mut last = None;
    commands.drain(|c| last = Some(c)).expect("receive");
    let last = last.expect("the last command");
    assert!(is_stop(&last), "{last:?}");
}
