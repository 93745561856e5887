//! What the link's process tests share: two domains joined by two `hexapod-link` processes over
//! Zenoh on loopback only (multicast scouting off, explicit tcp/127.0.0.1 endpoints), so a test
//! never reaches the real network nor another test's links.

use std::net::TcpListener;
use std::time::Duration;

use hexapod_test_support::{Proc, TestDomain};

/// A free TCP port on loopback (bound and released; the robot's link takes it right after).
pub fn free_port() -> u16 {
    let l = TcpListener::bind("127.0.0.1:0").unwrap_or_else(|e| panic!("no free port: {e}"));
    l.local_addr()
        .map(|a| a.port())
        .unwrap_or_else(|e| panic!("{e}"))
}

/// The robot's link, listening on `port`.
pub fn robot_link(domain: &TestDomain, port: u16, extra: &[&str]) -> Proc {
    let mut cmd = domain.command(env!("CARGO_BIN_EXE_hexapod-link"));
    cmd.args(["--role", "robot", "--no-multicast", "--listen"])
        .arg(format!("tcp/127.0.0.1:{port}"))
        .args(extra);
    Proc::spawn(&mut cmd, Duration::from_secs(120))
}

/// The laptop's link, connecting to the robot's on `port`.
pub fn laptop_link(domain: &TestDomain, port: u16, extra: &[&str]) -> Proc {
    let mut cmd = domain.command(env!("CARGO_BIN_EXE_hexapod-link"));
    cmd.args(["--role", "laptop", "--no-multicast"])
        .args(["--listen", "tcp/127.0.0.1:0", "--connect"])
        .arg(format!("tcp/127.0.0.1:{port}"))
        .args(extra);
    Proc::spawn(&mut cmd, Duration::from_secs(120))
}
