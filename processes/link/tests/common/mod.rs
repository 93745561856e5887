//! What the link's process tests share: two domains joined by two `hexapod-link` processes over
//! Zenoh on loopback only (multicast scouting off, explicit tcp/127.0.0.1 endpoints), or in two
//! network namespaces joined by a veth pair ([`Lan`]), so a test never reaches the real network
//! nor another test's links.

// Each test file uses its own part of these.
#![allow(dead_code)]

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

/// Two network namespaces joined by a veth pair, as a robot and a laptop on one LAN
/// (10.200.<n>.1 and .2/24, a multicast route on each side), removed on drop. Only the links run
/// inside them; everything else stays in this namespace (shared memory does not care), so what
/// crosses between the hosts crosses the veth and nothing else, and nothing reaches the real
/// network (the namespaces have no other interface than their loopback).
pub struct Lan {
    robot_ns: String,
    laptop_ns: String,
}

impl Lan {
    /// The two namespaces, or `None` (said on stderr) where this machine does not allow them.
    pub fn create() -> Option<Self> {
        let id = std::process::id();
        let lan = Self {
            robot_ns: format!("hx{id}r"),
            laptop_ns: format!("hx{id}l"),
        };
        // Drop removes whatever was made if a step fails.
        if let Err(e) = lan.build(id) {
            eprintln!(
                "skipped: cannot make network namespaces here ({e}); needs root or CAP_NET_ADMIN"
            );
            return None;
        }
        Some(lan)
    }

    fn build(&self, id: u32) -> Result<(), String> {
        let subnet = format!("10.200.{}", id % 250);
        let (veth_r, veth_l) = (format!("hx{id}a"), format!("hx{id}b"));
        ip(&["netns", "add", &self.robot_ns])?;
        ip(&["netns", "add", &self.laptop_ns])?;
        ip(&[
            "link", "add", &veth_r, "type", "veth", "peer", "name", &veth_l,
        ])?;
        for (ns, veth, host) in [(&self.robot_ns, &veth_r, 1), (&self.laptop_ns, &veth_l, 2)] {
            ip(&["link", "set", veth, "netns", ns])?;
            let addr = format!("{subnet}.{host}/24");
            ip(&["-n", ns, "addr", "add", &addr, "dev", veth])?;
            ip(&["-n", ns, "link", "set", veth, "up"])?;
            ip(&["-n", ns, "link", "set", "lo", "up"])?;
            ip(&["-n", ns, "route", "add", "224.0.0.0/4", "dev", veth])?;
        }
        Ok(())
    }

    /// The robot's link in the robot's namespace with the defaults (peer mode, multicast
    /// scouting, listening on every interface).
    pub fn robot_link(&self, domain: &TestDomain, extra: &[&str]) -> Proc {
        self.link(&self.robot_ns, domain, "robot", extra)
    }

    /// The laptop's link in the laptop's namespace, with the defaults too.
    pub fn laptop_link(&self, domain: &TestDomain, extra: &[&str]) -> Proc {
        self.link(&self.laptop_ns, domain, "laptop", extra)
    }

    fn link(&self, ns: &str, domain: &TestDomain, role: &str, extra: &[&str]) -> Proc {
        // `ip netns exec` execs the program itself, so signals reach the link directly.
        let mut cmd = domain.command("ip");
        cmd.args(["netns", "exec", ns])
            .arg(env!("CARGO_BIN_EXE_hexapod-link"))
            .args(["--role", role])
            .args(extra);
        Proc::spawn(&mut cmd, Duration::from_secs(120))
    }
}

impl Drop for Lan {
    fn drop(&mut self) {
        // deleting a namespace deletes the veth end in it, and with it its peer
        for ns in [&self.robot_ns, &self.laptop_ns] {
            let _ = ip(&["netns", "del", ns]);
        }
    }
}

fn ip(args: &[&str]) -> Result<(), String> {
    let out = std::process::Command::new("ip")
        .args(args)
        .output()
        .map_err(|e| format!("ip {}: {e}", args.join(" ")))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "ip {}: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        ))
    }
}
