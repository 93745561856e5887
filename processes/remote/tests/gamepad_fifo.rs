//! The real `hexapod-remote gamepad` reading a FIFO of raw `struct input_event` records (this
//! machine's layout), as it reads a joystick's event node: events become MotionCommands on
//! `hexapod/motion/command`, a deflected stick that falls silent stops, closing the writer (an
//! unplugged pad) stops and keeps stopping, a new writer (the pad plugged in again) drives
//! again, and SIGTERM leaves a stop as the last word. No /dev/input or /dev/uinput needed.

// Test code: a failed set-up is the test failing, with its message.
#![allow(clippy::expect_used)]

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::os::unix::fs::OpenOptionsExt;
use std::path::Path;
use std::time::{Duration, Instant};

use hexapod_remote::input_event::{InputEvent, RecordLayout};
use hexapod_test_support::{Proc, TestDomain};
use hexapod_types::ipc::{Ipc, Subscriber};
use hexapod_types::{GaitMode, MotionCommand, services};
use nix::sys::stat::Mode;

const LIMIT: Duration = Duration::from_secs(60);
const ABS_Y: u16 = 0x01;
const ABS_RX: u16 = 0x03;
const BTN_WEST: u16 = 0x134;

/// A writer end of the FIFO once the process has opened its reader (ENXIO until then).
fn writer(fifo: &Path, until: Instant) -> File {
    loop {
        match OpenOptions::new()
            .write(true)
            .custom_flags(nix::fcntl::OFlag::O_NONBLOCK.bits())
            .open(fifo)
        {
            Ok(f) => return f,
            Err(e) if e.raw_os_error() == Some(nix::errno::Errno::ENXIO as i32) => {
                assert!(Instant::now() < until, "the process never opened the FIFO");
                std::thread::sleep(Duration::from_millis(20));
            }
            Err(e) => panic!("cannot open the FIFO for writing: {e}"),
        }
    }
}

/// One frame (the events and their SYN_REPORT) as the kernel would write it.
fn frame(w: &mut File, events: &[InputEvent]) {
    let mut all = events.to_vec();
    all.push(InputEvent::syn());
    w.write_all(&RecordLayout::native().encode_all(&all))
        .expect("write to the FIFO");
}

/// Drains commands until one satisfies `want`; returns it and every command seen before it.
fn wait_for(
    sub: &Subscriber<MotionCommand>,
    p: &Proc,
    what: &str,
    want: impl Fn(&MotionCommand) -> bool,
) -> (MotionCommand, Vec<MotionCommand>) {
    let until = Instant::now() + Duration::from_secs(10);
    let mut seen = Vec::new();
    loop {
        let mut found = None;
        sub.drain(|c| {
            if found.is_none() {
                if want(&c) {
                    found = Some(c);
                } else {
                    seen.push(c);
                }
            }
        })
        .expect("receive");
        if let Some(c) = found {
            return (c, seen);
        }
        assert!(
            Instant::now() < until,
            "waiting for {what}; seen {seen:?}\n{}",
            p.output()
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Every command received during `span`.
fn collect(sub: &Subscriber<MotionCommand>, span: Duration) -> Vec<MotionCommand> {
    let until = Instant::now() + span;
    let mut all = Vec::new();
    while Instant::now() < until {
        sub.drain(|c| all.push(c)).expect("receive");
        std::thread::sleep(Duration::from_millis(10));
    }
    all
}

fn walking(c: &MotionCommand) -> bool {
    !c.is_stop() && c.velocity_m_s[0] > 0.09
}

fn stop_in_combined(c: &MotionCommand) -> bool {
    c.is_stop() && c.velocity_m_s == [0.0; 2] && c.mode == GaitMode::Combined as u8
}

#[test]
fn a_fifo_of_input_events_drives_and_every_loss_ends_in_a_stop() {
    let domain = TestDomain::new("pad");
    let dir = tempfile::tempdir().expect("tempdir");
    let fifo = dir.path().join("pad.fifo");
    nix::unistd::mkfifo(&fifo, Mode::S_IRUSR | Mode::S_IWUSR).expect("mkfifo");
    let mapping = dir.path().join("pad.toml");
    std::fs::write(&mapping, "stale_ms = 400\n").expect("mapping file");
    let ipc = Ipc::open("pad-test", domain.name()).expect("node");
    let commands = ipc
        .subscriber::<MotionCommand>(services::MOTION_COMMAND)
        .expect("subscriber");
    let mut p = Proc::spawn(
        domain
            .command(env!("CARGO_BIN_EXE_hexapod-remote"))
            .arg("gamepad")
            .arg("--device")
            .arg(&fifo)
            .arg("--mapping")
            .arg(&mapping),
        LIMIT,
    );
    let until = Instant::now() + LIMIT;

    // No writer yet: nothing is known about a pad, the stream is stops.
    let (first, _) = wait_for(&commands, &p, "the first command", |_| true);
    assert!(first.is_stop(), "{first:?}");
    let before = collect(&commands, Duration::from_millis(500));
    assert!(before.len() >= 3, "a stream before any input: {before:?}");
    assert!(before.iter().all(MotionCommand::is_stop), "{before:?}");

    // The pad: at rest first (the sticks must be seen at rest once), the combined mode, forward.
    let mut w = writer(&fifo, until);
    frame(&mut w, &[InputEvent::abs(ABS_Y, 0)]);
    frame(&mut w, &[InputEvent::key(BTN_WEST, true)]);
    frame(&mut w, &[InputEvent::key(BTN_WEST, false)]);
    frame(&mut w, &[InputEvent::abs(ABS_Y, -32768)]);
    let (walk, _) = wait_for(&commands, &p, "the walk", walking);
    assert_eq!(walk.velocity_m_s, [0.1, 0.0], "full stick up: full speed");
    assert_eq!(walk.mode, GaitMode::Combined as u8);
    assert!(walk.header.origin_ns > 0 && walk.header.stamp_ns >= walk.header.origin_ns);

    // The writer stays, silent, with the stick pushed: stale after 400 ms, a stop.
    let (stale, seen) = wait_for(&commands, &p, "the stale stop", stop_in_combined);
    assert!(seen.iter().all(walking), "walking until then: {seen:?}");
    assert_eq!((stale.yaw_rate_rad_s, stale.height_rate_m_s), (0.0, 0.0));
    assert!(p.stderr().contains("no input from the gamepad for 400 ms"));
    // Any input resumes: now a left turn.
    frame(
        &mut w,
        &[InputEvent::abs(ABS_Y, 0), InputEvent::abs(ABS_RX, -32768)],
    );
    let (turn, _) = wait_for(&commands, &p, "the turn", |c| {
        !c.is_stop() && c.yaw_rate_rad_s > 0.59
    });
    assert_eq!(turn.velocity_m_s, [0.0, 0.0]);

    // Unplugged (the writer closes): a stop at once, then stops at >= 10 Hz, nothing else.
    drop(w);
    wait_for(&commands, &p, "the stop after the loss", stop_in_combined);
    let gone = collect(&commands, Duration::from_secs(1));
    assert!(gone.len() >= 8, "stops keep coming: {}", gone.len());
    assert!(gone.iter().all(stop_in_combined), "{gone:?}");
    assert!(
        p.try_status().is_none(),
        "the process stays: {}",
        p.output()
    );

    // Plugged in again: drives again (at rest first), the mode kept.
    let mut w = writer(&fifo, until);
    frame(
        &mut w,
        &[InputEvent::abs(ABS_RX, 0), InputEvent::abs(ABS_Y, 0)],
    );
    frame(&mut w, &[InputEvent::abs(ABS_Y, -32768)]);
    let (again, _) = wait_for(&commands, &p, "the walk after the replug", walking);
    assert_eq!(again.mode, GaitMode::Combined as u8);

    // SIGTERM while walking: exit 0, the last command a stop that keeps the mode.
    frame(&mut w, &[InputEvent::abs(ABS_Y, -32000)]);
    wait_for(&commands, &p, "the walk before the signal", |c| {
        !c.is_stop() && (c.velocity_m_s[0] - 0.1).abs() > 1e-6 && c.velocity_m_s[0] > 0.09
    });
    p.signal(nix::sys::signal::Signal::SIGTERM);
    let mut last = None;
    while p.try_status().is_none() {
        assert!(
            Instant::now() < until,
            "no exit after SIGTERM: {}",
            p.output()
        );
        commands.drain(|c| last = Some(c)).expect("receive");
        std::thread::sleep(Duration::from_millis(5));
    }
    let status = p.wait(Duration::from_secs(10));
    assert!(status.success(), "{status}: {}", p.output());
    commands.drain(|c| last = Some(c)).expect("receive");
    let last = last.expect("a last command");
    assert!(stop_in_combined(&last), "{last:?}");
    let err = p.stderr();
    assert!(err.contains("mapping file's apply"), "{err}");
    assert!(err.contains("gamepad link LOST"), "{err}");
}
