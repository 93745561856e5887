//! hexapod-record's CPU at the stack's message rate, waking on every message (`--drain-ms 0`,
//! as before) against draining on an interval (`--drain-ms 20`, the default), in one run.
//!
//! This binary publishes the sim set's traffic in real time into a private domain
//! (`hexapod_test_support::traffic`: 506 messages a second) and runs two release recorders on it
//! at once, one of each kind, so both see the same traffic and the same machine's noise. Each
//! window reads both recorders' CPU time (`/proc/<pid>/task/*/schedstat`, user and kernel); the
//! windows repeat, and the medians and their ratio are printed. Both files are then checked to
//! hold the same number of messages of every service (interval draining loses nothing).
//!
//! Run: `cargo bench -p hexapod-recorder --bench cpu` (`HEXAPOD_BENCH_SECONDS`, default 5, per
//! window; `HEXAPOD_BENCH_WINDOWS`, default 5). Figures in the recorder's README.

#![allow(clippy::expect_used)]

use std::collections::BTreeMap;
use std::time::Duration;

use hexapod_recorder::{TopicFilter, read_recording};
use hexapod_test_support::traffic::{MESSAGES_PER_S, SimTraffic, cpu_ns};
use hexapod_test_support::{Proc, TestDomain};
use hexapod_types::ipc::Ipc;
use nix::sys::signal::Signal;

fn env_or<T: std::str::FromStr>(name: &str, default: T) -> T {
    std::env::var(name)
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let seconds: f64 = env_or("HEXAPOD_BENCH_SECONDS", 5.0);
    let windows: usize = env_or("HEXAPOD_BENCH_WINDOWS", 5);
    let dir = tempfile::tempdir().expect("temp dir");
    let domain = TestDomain::new("rec-cpu");
    let ipc = Ipc::open("bench", domain.name()).expect("node");
    let mut traffic = SimTraffic::open(&ipc);
    let recorder = |drain_ms: u32| {
        let out = dir.path().join(format!("drain{drain_ms}.mcap"));
        let mut cmd = domain.command(env!("CARGO_BIN_EXE_hexapod-record"));
        cmd.arg("-o")
            .arg(&out)
            .args(["--drain-ms", &drain_ms.to_string(), "--no-foxglove"]);
        (Proc::spawn(&mut cmd, Duration::from_secs(3600)), out)
    };
    let (mut each, each_file) = recorder(0);
    let (mut interval, interval_file) = recorder(20);
    // Both subscribed to the contract's services before the first message, so both files can hold
    // the same ones.
    for p in [&each, &interval] {
        p.wait_for_line("hexapod-record: recording", Duration::from_secs(30));
    }
    // Warm up: every service discovered by both (their rescan is 1 s), the first messages through.
    traffic.run_for(Duration::from_secs(4));

    println!(
        "hexapod-record CPU, {windows} windows of {seconds:.0} s, the stack's traffic at {MESSAGES_PER_S} messages/s:"
    );
    println!("  window   wake on each message   drain every 20 ms   ratio");
    let (mut a, mut b) = (Vec::new(), Vec::new());
    for w in 0..windows {
        let (a0, b0) = (cpu_ns(each.pid()), cpu_ns(interval.pid()));
        traffic.run_for(Duration::from_secs_f64(seconds));
        let (a1, b1) = (cpu_ns(each.pid()), cpu_ns(interval.pid()));
        let share = |c0: u64, c1: u64| (c1 - c0) as f64 / 1e9 / seconds * 100.0;
        let (sa, sb) = (share(a0, a1), share(b0, b1));
        println!(
            "  {:>6}   {sa:>17.2} %   {sb:>14.2} %   {:>5.2}",
            w + 1,
            sa / sb
        );
        a.push(sa);
        b.push(sb);
    }
    let (ma, mb) = (median(&mut a), median(&mut b));
    println!(
        "  median   {ma:>17.2} %   {mb:>14.2} %   {:>5.2}  (% of one core)",
        ma / mb
    );
    for p in [&mut each, &mut interval] {
        p.signal(Signal::SIGINT);
        assert!(p.wait(Duration::from_secs(20)).success(), "{}", p.output());
    }
    // What each wrote: the same messages of every service (both subscribed before the windows
    // and were stopped after the traffic ended).
    let count = |path: &std::path::Path| {
        let rec = read_recording(path, &TopicFilter::all()).expect("recording");
        let n: BTreeMap<String, u64> = rec
            .topics
            .into_iter()
            .filter(|(t, _)| t.starts_with("hexapod/") && !t.starts_with("hexapod/diag/"))
            .map(|(t, i)| (t, i.count))
            .collect();
        n
    };
    let (na, nb) = (count(&each_file), count(&interval_file));
    assert_eq!(na, nb, "both recorders wrote the same messages per service");
    println!(
        "  both files: {} messages of {} services each, equal per service",
        na.values().sum::<u64>(),
        na.len()
    );
}
