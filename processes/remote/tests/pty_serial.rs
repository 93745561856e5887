//! The real `hexapod-remote serial` binary on a pseudo-terminal: Commander frames written to the
//! pty come out as MotionCommands on `hexapod/motion/command`, garbage between them changes
//! nothing, and silence brings the stop (flag STOP, zero velocity) with RemoteFrame.link LOST.

mod common;

use std::io::Write;
use std::time::Duration;

use common::{Deadline, spawn, unique_domain};
use hexapod_remote::commander::CommanderFrame;
use hexapod_types::ipc::Ipc;
use hexapod_types::{GaitMode, MotionCommand, RemoteFrame, buttons, link, motion_flags, services};
use serialport::{SerialPort, TTYPort};

#[test]
fn frames_on_a_pty_become_commands_and_silence_brings_the_stop() {
    let deadline = Deadline::after(Duration::from_secs(40));
    let domain = unique_domain("pty");
    let ipc = Ipc::open("pty-test", &domain).expect("node");
    let commands = ipc
        .subscriber::<MotionCommand>(services::MOTION_COMMAND)
        .expect("command subscriber");
    let frames = ipc
        .subscriber::<RemoteFrame>(services::REMOTE_FRAME)
        .expect("frame subscriber");
    let (mut master, slave) = TTYPort::pair().expect("pty pair");
    let name = slave.name().expect("slave name");
    let _child = spawn(&["serial", "--port", &name], &domain);

    // Walk forward at full stick with the combined mode button, sent like the Commander at ~30 Hz,
    // with line noise between frames.
    let walk = CommanderFrame::new(0, 0, 100, 0, buttons::R3, 0);
    let mut got_walk: Option<MotionCommand> = None;
    let mut got_ok_frame: Option<RemoteFrame> = None;
    let mut sent = 0;
    while got_walk.is_none() || got_ok_frame.is_none() || sent < 30 {
        deadline.check("waiting for the walk command");
        master.write_all(&walk.raw).expect("write frame");
        master.write_all(&[0x00, 0x42]).expect("write noise");
        sent += 1;
        std::thread::sleep(Duration::from_millis(33));
        commands
            .drain(|c| {
                if c.velocity_m_s[0] > 0.09 {
                    got_walk = Some(c);
                }
            })
            .expect("receive commands");
        frames
            .drain(|f| {
                if f.link == link::OK {
                    got_ok_frame = Some(f);
                }
            })
            .expect("receive frames");
    }
    let walk_cmd = got_walk.expect("walk command");
    assert!(
        (walk_cmd.velocity_m_s[0] - 0.1).abs() < 1e-9,
        "{walk_cmd:?}"
    );
    assert_eq!(walk_cmd.velocity_m_s[1], 0.0);
    assert_eq!(walk_cmd.mode, GaitMode::Combined as u8);
    assert_eq!(walk_cmd.flags & motion_flags::STOP, 0);
    assert!(walk_cmd.header.origin_ns > 0 && walk_cmd.header.stamp_ns >= walk_cmd.header.origin_ns);
    let f = got_ok_frame.expect("frame");
    assert_eq!((f.left_v, f.buttons), (100, buttons::R3));
    assert!(f.bytes_skipped > 0, "the noise was counted: {f:?}");

    // Silence: within the link timeout (500 ms) plus slack, a stop and LOST.
    let mut stop: Option<MotionCommand> = None;
    let mut lost: Option<RemoteFrame> = None;
    while stop.is_none() || lost.is_none() {
        deadline.check("waiting for the stop after silence");
        std::thread::sleep(Duration::from_millis(20));
        commands
            .drain(|c| {
                if c.flags & motion_flags::STOP != 0 {
                    stop = Some(c);
                }
            })
            .expect("receive commands");
        frames
            .drain(|f| {
                if f.link == link::LOST {
                    lost = Some(f);
                }
            })
            .expect("receive frames");
    }
    let stop = stop.expect("stop");
    assert_eq!(stop.velocity_m_s, [0.0, 0.0]);
    assert_eq!((stop.yaw_rate_rad_s, stop.height_rate_m_s), (0.0, 0.0));
    assert_eq!(
        stop.mode,
        GaitMode::Combined as u8,
        "mode survives the loss"
    );
    // The stop is a steady stream, not a single message (>= 10 Hz).
    let mut stops = 0;
    for _ in 0..25 {
        deadline.check("counting repeated stops");
        std::thread::sleep(Duration::from_millis(20));
        commands
            .drain(|c| {
                assert!(
                    c.flags & motion_flags::STOP != 0,
                    "nothing but stops: {c:?}"
                );
                stops += 1;
            })
            .expect("receive");
    }
    assert!(stops >= 2, "stops repeated: {stops}");
    drop(slave);
}

/// The XBee's port disappears (a USB adapter unplugged; here the pty's master closes): the
/// process does not exit, and keeps publishing the stop at >= 10 Hz while it tries to reopen.
#[test]
fn a_vanished_port_keeps_the_stop_going() {
    let deadline = Deadline::after(Duration::from_secs(40));
    let domain = unique_domain("ptyloss");
    let ipc = Ipc::open("pty-loss-test", &domain).expect("node");
    let commands = ipc
        .subscriber::<MotionCommand>(services::MOTION_COMMAND)
        .expect("command subscriber");
    // A pty whose master the child does not inherit (TTYPort::pair's master is not close-on-exec,
    // and an inherited copy would keep the port alive).
    let pty = nix::pty::openpty(None, None).expect("openpty");
    for fd in [&pty.master, &pty.slave] {
        nix::fcntl::fcntl(
            fd,
            nix::fcntl::FcntlArg::F_SETFD(nix::fcntl::FdFlag::FD_CLOEXEC),
        )
        .expect("cloexec");
    }
    let mut raw = nix::sys::termios::tcgetattr(&pty.slave).expect("tcgetattr");
    nix::sys::termios::cfmakeraw(&mut raw);
    nix::sys::termios::tcsetattr(&pty.slave, nix::sys::termios::SetArg::TCSANOW, &raw)
        .expect("raw");
    let name = nix::unistd::ttyname(&pty.slave).expect("ttyname");
    let name = name.to_string_lossy().into_owned();
    let mut master = std::fs::File::from(pty.master);
    let slave = pty.slave;
    let mut child = spawn(&["serial", "--port", &name], &domain);
    let walk = CommanderFrame::new(0, 0, 100, 0, 0, 0);
    let mut walking = false;
    while !walking {
        deadline.check("waiting for the walk command");
        master.write_all(&walk.raw).expect("write frame");
        std::thread::sleep(Duration::from_millis(33));
        commands
            .drain(|c| walking |= c.velocity_m_s[0] > 0.09)
            .expect("receive");
    }
    drop(master);
    drop(slave);
    // For three seconds after the loss: the process lives and the commands end in steady stops.
    let mut stops = 0;
    for _ in 0..150 {
        deadline.check("watching the stop stream");
        std::thread::sleep(Duration::from_millis(20));
        commands
            .drain(|c| {
                if c.flags & motion_flags::STOP != 0 && c.velocity_m_s == [0.0, 0.0] {
                    stops += 1;
                }
            })
            .expect("receive");
    }
    assert!(
        child.0.try_wait().expect("wait").is_none(),
        "the process must not exit"
    );
    assert!(stops >= 20, "stops in 3 s after the loss: {stops}");
}
