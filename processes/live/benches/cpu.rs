//! hexapod-live's CPU at the stack's message rate: with no client, with two clients watching
//! everything, and with two clients of which one has stopped reading.
//!
//! This binary publishes the sim set's traffic in real time into a private domain (ground
//! truth, IMU samples and raw readings at 100 Hz; foot targets, joint targets, servo states and
//! motion commands at 50 Hz; six processes' diagnostics at 1 Hz: 506 messages a second), runs
//! the release `hexapod-live` on it, and for each phase reads the live view's CPU time (the sum
//! over its threads of `/proc/<pid>/task/*/schedstat`, nanoseconds on a CPU, user and kernel)
//! over the same window. The clients are Foxglove's own `FoxgloveClient` (`tests/js/client.js
//! hold`, node), subscribed to every channel; they run as processes of their own and are not
//! counted.
//!
//! Run: `cargo bench -p hexapod-live --bench cpu` (`HEXAPOD_BENCH_SECONDS`, default 10, per
//! phase; needs node and `npm ci --prefix processes/live/tests/js`). Figures in the README.

#![allow(clippy::expect_used)]

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use hexapod_test_support::traffic::{MESSAGES_PER_S, SimTraffic, cpu_ns};
use hexapod_test_support::{Proc, TestDomain};
use hexapod_types::ipc::Ipc;

fn client(url: &str, seconds: f64, stall: bool) -> Child {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/js");
    assert!(
        dir.join("node_modules/@foxglove/ws-protocol").is_dir(),
        "run `npm ci --prefix {}` first",
        dir.display()
    );
    let mut cmd = Command::new("node");
    cmd.current_dir(&dir)
        .args(["client.js", "hold", url, "--seconds", &format!("{seconds}")])
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit());
    if stall {
        cmd.arg("--stall");
    }
    cmd.spawn().expect("node runs the client")
}

fn main() {
    let seconds: f64 = std::env::var("HEXAPOD_BENCH_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(10.0);
    let window = Duration::from_secs_f64(seconds);
    let domain = TestDomain::new("live-cpu");
    let ipc = Ipc::open("bench", domain.name()).expect("node");
    let mut traffic = SimTraffic::open(&ipc);
    let live = Proc::spawn(
        domain
            .command(env!("CARGO_BIN_EXE_hexapod-live"))
            .args(["--bind", "127.0.0.1:0"]),
        Duration::from_secs(600),
    );
    let line = live.wait_for_line("hexapod-live: serving", Duration::from_secs(20));
    let url = line
        .split_whitespace()
        .find(|w| w.starts_with("ws://"))
        .expect("url")
        .to_string();
    // Warm up: every diagnostics service discovered, the first messages through.
    traffic.run_for(Duration::from_secs(3));

    println!(
        "hexapod-live CPU, {seconds:.0} s per phase, the stack's traffic at {MESSAGES_PER_S} messages/s:"
    );
    println!("  phase                          CPU ms   % of a core   us/message   clients got");
    let mut phase = |name: &str, clients: Vec<Child>| {
        // The clients connect and subscribe before the window opens.
        traffic.run_for(Duration::from_secs(2));
        let (c0, s0) = (cpu_ns(live.pid()), traffic.sent);
        traffic.run_for(window);
        let (c1, s1) = (cpu_ns(live.pid()), traffic.sent);
        let mut got = Vec::new();
        for c in clients {
            let out = c.wait_with_output().expect("client ends");
            let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap_or_default();
            let n: u64 = v["counts"]
                .as_object()
                .map(|m| m.values().filter_map(serde_json::Value::as_u64).sum())
                .unwrap_or(0);
            got.push(n.to_string());
        }
        let cpu_ms = (c1 - c0) as f64 / 1e6;
        let msgs = (s1 - s0) as f64;
        println!(
            "  {name:<30} {cpu_ms:>6.0}   {:>11.2}   {:>10.1}   {}",
            cpu_ms / 10.0 / seconds,
            (c1 - c0) as f64 / 1e3 / msgs,
            if got.is_empty() {
                "-".to_string()
            } else {
                got.join(" + ")
            }
        );
    };
    // Each client holds for the warm-up, the window and a margin, subscribed to every channel.
    let hold = seconds + 3.0;
    phase("no client", Vec::new());
    phase(
        "two clients, all channels",
        vec![client(&url, hold, false), client(&url, hold, false)],
    );
    phase(
        "two clients, one stalled",
        vec![client(&url, hold, false), client(&url, hold, true)],
    );
    drop(live);
    drop(traffic);
    drop(ipc);
}
