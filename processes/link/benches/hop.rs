//! One hop through the link next to one local iceoryx2 hop, in the same run, with the CPU each
//! message costs. Two domains joined by two `hexapod-link` processes over Zenoh on loopback
//! (multicast off, tcp/127.0.0.1). The hop is a round trip halved, on one clock:
//!
//! - link: this process publishes a probe in the laptop's domain; the laptop's link carries it to
//!   the robot's, whose link echoes it back the same way; halved, one crossing.
//! - local: the same probe published in the robot's domain, echoed by the same robot link; no
//!   Zenoh, the same process and code: one local iceoryx2 hop (publish, notify, wake, read).
//!
//! CPU per message is the links' user+system time (/proc/PID/stat) over the run divided by the
//! messages they moved. A benchmark binary rather than divan: the work being timed happens in
//! other processes.
//!
//!   cargo bench -p hexapod-link --bench hop [-- ROUND_TRIPS]

use std::net::TcpListener;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use hexapod_link::allow::{LINK_ECHO, LINK_PROBE};
use hexapod_link::probe::LinkProbe;
use hexapod_types::ipc::{Ipc, Publisher, Subscriber};
use hexapod_types::time::monotonic_ns;

fn cpu_ticks(pid: u32) -> Result<u64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat"))?;
    // after the command name's closing parenthesis: state is field 3, utime 14, stime 15
    let rest = stat.rsplit_once(')').map(|(_, r)| r).context("bad stat")?;
    let f: Vec<&str> = rest.split_whitespace().collect();
    Ok(f[11].parse::<u64>()? + f[12].parse::<u64>()?)
}

fn ticks_per_s() -> f64 {
    // CLK_TCK is 100 on Linux's every common configuration
    100.0
}

struct Links(Vec<Child>);

impl Drop for Links {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// `n` round trips of probes through `probe` and back on `echo`, the ids from `first_id`;
/// returns the round trips in ns.
fn round_trips(
    probe: &mut Publisher<LinkProbe>,
    echo: &Subscriber<LinkProbe>,
    n: usize,
    first_id: u64,
) -> Result<Vec<u64>> {
    let mut rtts = Vec::with_capacity(n);
    for i in 0..n as u64 {
        let id = first_id + i;
        let sent_ns = monotonic_ns();
        probe.publish(
            LinkProbe {
                id,
                sent_ns,
                ..LinkProbe::default()
            },
            0,
        )?;
        let deadline = Instant::now() + Duration::from_secs(2);
        let mut back = None;
        while back.is_none() {
            if Instant::now() > deadline {
                bail!("probe {id} got no echo in 2 s");
            }
            echo.listener()
                .timed_wait(|_| {}, Duration::from_millis(50))
                .map_err(|e| anyhow::anyhow!("{e:?}"))?;
            echo.drain(|e| {
                if e.id == id {
                    back = Some(monotonic_ns());
                }
            })?;
        }
        if let Some(at) = back {
            rtts.push(at - sent_ns);
        }
    }
    Ok(rtts)
}

fn report(what: &str, mut rtts: Vec<u64>, cpu_s: f64, messages: usize) {
    rtts.sort_unstable();
    let q = |p: f64| rtts[((rtts.len() - 1) as f64 * p) as usize] as f64 / 2e3;
    println!(
        "{what:<28} one hop (rtt/2): median {:>7.1} us  p90 {:>7.1} us  max {:>7.1} us   cpu/message {:>6.1} us",
        q(0.5),
        q(0.9),
        q(1.0),
        cpu_s * 1e6 / messages as f64
    );
}

fn main() -> Result<()> {
    let n: usize = std::env::args()
        .skip(1)
        .find(|a| !a.starts_with('-'))
        .and_then(|a| a.parse().ok())
        .unwrap_or(500);
    let tag = std::process::id();
    let robot = format!("bench{tag}-robot");
    let laptop = format!("bench{tag}-laptop");
    let port = TcpListener::bind("127.0.0.1:0")?.local_addr()?.port();
    let exe = env!("CARGO_BIN_EXE_hexapod-link");
    let spawn = |domain: &str, args: &[String]| -> Result<Child> {
        Ok(Command::new(exe)
            .env("HEXAPOD_DOMAIN", domain)
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()?)
    };
    let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    let robot_link = spawn(
        &robot,
        &s(&[
            "--role",
            "robot",
            "--no-multicast",
            "--listen",
            &format!("tcp/127.0.0.1:{port}"),
        ]),
    )?;
    let laptop_link = spawn(
        &laptop,
        &s(&[
            "--role",
            "laptop",
            "--no-multicast",
            "--probe-hz",
            "0",
            "--listen",
            "tcp/127.0.0.1:0",
            "--connect",
            &format!("tcp/127.0.0.1:{port}"),
        ]),
    )?;
    let (rpid, lpid) = (robot_link.id(), laptop_link.id());
    let _links = Links(vec![robot_link, laptop_link]);

    let l = Ipc::open("bench-laptop", &laptop)?;
    let r = Ipc::open("bench-robot", &robot)?;
    let mut lprobe = l.publisher::<LinkProbe>(LINK_PROBE)?;
    let lecho = l.subscriber::<LinkProbe>(LINK_ECHO)?;
    let mut rprobe = r.publisher::<LinkProbe>(LINK_PROBE)?;
    let recho = r.subscriber::<LinkProbe>(LINK_ECHO)?;

    // Until the link carries a probe both ways (discovery, the sessions meeting).
    let up = Instant::now();
    while round_trips(&mut lprobe, &lecho, 1, 1).is_err() {
        if up.elapsed() > Duration::from_secs(60) {
            bail!("the links did not connect in 60 s");
        }
    }
    // warm-up
    round_trips(&mut lprobe, &lecho, 50, 10)?;
    round_trips(&mut rprobe, &recho, 50, 1_000_010)?;

    println!("{n} round trips each (release build, loopback, two domains)");
    let (r0, l0) = (cpu_ticks(rpid)?, cpu_ticks(lpid)?);
    let link = round_trips(&mut lprobe, &lecho, n, 100_000)?;
    let (r1, l1) = (cpu_ticks(rpid)?, cpu_ticks(lpid)?);
    let local = round_trips(&mut rprobe, &recho, n, 2_000_000)?;
    let r2 = cpu_ticks(rpid)?;
    // link: each round trip is 2 crossings, each costs both links' work
    let link_cpu = ((r1 - r0) + (l1 - l0)) as f64 / ticks_per_s();
    report("through the link (Zenoh)", link, link_cpu, 2 * n);
    // local: the robot link reads the probe and publishes the echo: 2 messages per round trip
    // (it also offers the echo to the laptop, which the Zenoh side carries: counted in)
    let local_cpu = (r2 - r1) as f64 / ticks_per_s();
    report("local iceoryx2 hop", local, local_cpu, 2 * n);
    Ok(())
}
