//! A Dynamixel Protocol 1.0 master written only from the protocol (ROBOTIS e-manual, as quoted in
//! `reference/hardware.md`), deliberately not using the stack's codec, so the wire face is checked
//! against the protocol rather than against itself; and a guard that kills a spawned binary.

// Test helpers: a failed I/O step is a failed test, so they panic with a message.
#![allow(dead_code, clippy::expect_used, clippy::unwrap_used)]

use std::io::{BufRead, BufReader, Read, Write};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// `~(ID + LEN + INST + sum(P)) & 0xFF`.
pub fn checksum(body: &[u8]) -> u8 {
    !body.iter().fold(0u8, |a, b| a.wrapping_add(*b))
}

/// `FF FF ID LEN INST P1..Pn CHK` with `LEN = n + 2`.
pub fn packet(id: u8, instruction: u8, params: &[u8]) -> Vec<u8> {
    let mut body = vec![id, (params.len() + 2) as u8, instruction];
    body.extend_from_slice(params);
    let chk = checksum(&body);
    let mut out = vec![0xFF, 0xFF];
    out.extend_from_slice(&body);
    out.push(chk);
    out
}

pub const PING: u8 = 0x01;
pub const READ: u8 = 0x02;
pub const WRITE: u8 = 0x03;
pub const REG_WRITE: u8 = 0x04;
pub const ACTION: u8 = 0x05;
pub const SYNC_WRITE: u8 = 0x83;
pub const BROADCAST: u8 = 0xFE;

/// A status packet: ID, error byte, parameters.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Status {
    pub id: u8,
    pub error: u8,
    pub params: Vec<u8>,
}

/// Parses every whole status packet in `bytes`, checking each checksum.
pub fn parse_statuses(bytes: &[u8]) -> Vec<Status> {
    let mut out = Vec::new();
    let mut i = 0;
    while i + 6 <= bytes.len() {
        if bytes[i] != 0xFF || bytes[i + 1] != 0xFF {
            i += 1;
            continue;
        }
        let len = usize::from(bytes[i + 3]);
        let end = i + 4 + len;
        if len < 2 || end > bytes.len() {
            break;
        }
        assert_eq!(
            checksum(&bytes[i + 2..end - 1]),
            bytes[end - 1],
            "status checksum in {bytes:02X?}"
        );
        out.push(Status {
            id: bytes[i + 2],
            error: bytes[i + 4],
            params: bytes[i + 5..end - 1].to_vec(),
        });
        i = end;
    }
    out
}

/// A master on a serial port (the pseudo-terminal's slave).
pub struct Master {
    port: Box<dyn serialport::SerialPort>,
}

impl Master {
    pub fn open(path: &str) -> Self {
        let port = serialport::new(path, 1_000_000)
            .timeout(Duration::from_millis(20))
            .open()
            .unwrap_or_else(|e| panic!("opening {path}: {e}"));
        Self { port }
    }

    pub fn send(&mut self, bytes: &[u8]) {
        self.port.write_all(bytes).expect("write");
        self.port.flush().expect("flush");
    }

    /// Everything that arrives within `wait`, as status packets.
    pub fn collect(&mut self, wait: Duration) -> Vec<Status> {
        let end = Instant::now() + wait;
        let mut got = Vec::new();
        let mut buf = [0u8; 256];
        while Instant::now() < end {
            match self.port.read(&mut buf) {
                Ok(n) => got.extend_from_slice(&buf[..n]),
                Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
                Err(e) => panic!("read: {e}"),
            }
        }
        parse_statuses(&got)
    }

    /// Sends one instruction and waits for one status (up to 500 ms), or None on silence.
    pub fn request(&mut self, id: u8, instruction: u8, params: &[u8]) -> Option<Status> {
        self.send(&packet(id, instruction, params));
        self.wait_status(Duration::from_millis(500))
    }

    pub fn wait_status(&mut self, limit: Duration) -> Option<Status> {
        let end = Instant::now() + limit;
        let mut got = Vec::new();
        let mut buf = [0u8; 256];
        while Instant::now() < end {
            match self.port.read(&mut buf) {
                Ok(n) => {
                    got.extend_from_slice(&buf[..n]);
                    if let Some(s) = parse_statuses(&got).into_iter().next() {
                        return Some(s);
                    }
                }
                Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
                Err(e) => panic!("read: {e}"),
            }
        }
        None
    }

    pub fn read_u16(&mut self, id: u8, address: u8) -> u16 {
        let s = self
            .request(id, READ, &[address, 2])
            .unwrap_or_else(|| panic!("no answer from {id} to READ {address}"));
        assert_eq!(s.params.len(), 2, "{s:?}");
        u16::from_le_bytes([s.params[0], s.params[1]])
    }
}

/// A child process stopped (and reaped) when the guard goes out of scope, pass or fail: SIGTERM
/// first, so it removes its iceoryx2 resources and its pty symlink, SIGKILL after 3 s
/// (`hexapod_test_support::stop_child`).
pub struct ChildGuard(pub Child);

impl Drop for ChildGuard {
    fn drop(&mut self) {
        hexapod_test_support::stop_child(&mut self.0, Duration::from_secs(3));
    }
}

/// A domain no other test (or run) uses: `t<pid>_<name>`, the same for the same name (a test
/// opens its probe in the domain `start_wire` gave the child), so not a
/// `hexapod_test_support::TestDomain`, which is new on every call.
pub fn unique_domain(name: &str) -> String {
    format!("t{}_{name}", std::process::id())
}

/// Starts `hexapod-sim-plant wire --pty PATH` and waits (at most 20 s) until it printed the path.
pub fn start_wire(name: &str, extra: &[&str]) -> (ChildGuard, String) {
    let dir = std::env::temp_dir();
    let path = dir.join(format!("hexapod-sim-{}-{name}", std::process::id()));
    let path = path.to_string_lossy().into_owned();
    let mut child = Command::new(env!("CARGO_BIN_EXE_hexapod-sim-plant"))
        .args(["wire", "--pty", &path, "--domain", &unique_domain(name)])
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("spawn hexapod-sim-plant");
    let stdout = child.stdout.take().expect("stdout");
    let guard = ChildGuard(child);
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let mut lines = BufReader::new(stdout).lines();
        if let Some(Ok(first)) = lines.next() {
            let _ = tx.send(first);
        }
        // keep draining so the child never blocks on a full pipe
        for _ in lines {}
    });
    let first = rx
        .recv_timeout(Duration::from_secs(20))
        .expect("the wire face prints its path within 20 s");
    assert_eq!(first, path, "the first line is the pty path");
    (guard, path)
}

/// The wire face through its library API with simulated time: a [`Wire`] in front of a
/// [`Plant`], talked to with the protocol-only master above.
pub struct WireBus {
    pub plant: hexapod_sim_plant::Plant,
    pub wire: hexapod_sim_plant::wire::Wire,
    pub now_s: f64,
}

impl WireBus {
    /// `plant` behind the wire face, directly on the bus or behind the ArbotiX's relay.
    pub fn new(plant: hexapod_sim_plant::Plant, arbotix: bool) -> Self {
        let wire = hexapod_sim_plant::wire::Wire::new(
            &plant,
            hexapod_sim_plant::wire::WireConfig {
                arbotix,
                ..hexapod_sim_plant::wire::WireConfig::default()
            },
        );
        Self {
            plant,
            wire,
            now_s: 0.0,
        }
    }

    pub fn send_raw(&mut self, bytes: &[u8]) -> Vec<Status> {
        self.now_s += 0.001;
        let replies = self.wire.receive(&mut self.plant, bytes, self.now_s);
        let all: Vec<u8> = replies.iter().flat_map(|r| r.bytes.clone()).collect();
        parse_statuses(&all)
    }

    pub fn send(&mut self, id: u8, inst: u8, params: &[u8]) -> Vec<Status> {
        self.send_raw(&packet(id, inst, params))
    }

    /// The one status `id` answers.
    pub fn one(&mut self, id: u8, inst: u8, params: &[u8]) -> Status {
        let mut s = self.send(id, inst, params);
        assert_eq!(s.len(), 1, "one status from {id}: {s:?}");
        s.remove(0)
    }

    pub fn read_u8(&mut self, id: u8, address: u8) -> u8 {
        self.one(id, READ, &[address, 1]).params[0]
    }

    pub fn read_u16(&mut self, id: u8, address: u8) -> u16 {
        let s = self.one(id, READ, &[address, 2]);
        u16::from_le_bytes([s.params[0], s.params[1]])
    }

    pub fn write_u16(&mut self, id: u8, address: u8, v: u16) -> Status {
        let [lo, hi] = v.to_le_bytes();
        self.one(id, WRITE, &[address, lo, hi])
    }

    /// The plant steps `dt` and the bus's clock with it.
    pub fn step(&mut self, dt: f64) {
        self.plant.step(dt);
        self.now_s += dt;
    }
}
