//! hexapod-live against an outside Foxglove client, not our code: the simulated plant
//! (`hexapod-sim-plant services`) in a private domain, this binary serving it, and Foxglove's own
//! `FoxgloveClient` (npm `@foxglove/ws-protocol`, run with node from `tests/js/client.js`) that
//! lists the channels, subscribes to the truth, the servo states, the diagnostics and the 3D
//! view, and decodes every message against the schema its channel advertises (Ajv for the JSON
//! schemas, protobufjs for the view's descriptors). A client that stops reading neither stops
//! another client nor the plant; a dead one is dropped; a taken port is a clear error.
//!
//! Needs node and the test client's packages: `npm ci --prefix processes/live/tests/js`
//! (nothing is skipped without them: the test fails and says so).

// Test helpers: a failed step is a failed test.
#![allow(clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use hexapod_test_support::{Proc, TestDomain, bin};
use hexapod_types::messages::JOINTS;
use hexapod_types::robot::LEG_NAMES;
use hexapod_types::{BodyTruth, Diagnostics, ServoStates, read_fixed_text, services};
use hexapod_viz::Kind;
use serde_json::Value;

const LIMIT: Duration = Duration::from_secs(60);

fn js_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/js")
}

/// `node` with the test client's packages installed, or a failure that says how to get them.
fn node() -> Command {
    let version = Command::new("node").arg("--version").output();
    assert!(
        version.as_ref().is_ok_and(|o| o.status.success()),
        "node is needed for the outside Foxglove client (Debian: apt-get install nodejs npm): {version:?}"
    );
    assert!(
        js_dir().join("node_modules/@foxglove/ws-protocol").is_dir(),
        "the test client's packages are not installed: run `npm ci --prefix {}` (it reads \
         package-lock.json from the npm registry)",
        js_dir().display()
    );
    let mut cmd = Command::new("node");
    cmd.current_dir(js_dir()).arg("client.js");
    cmd
}

/// The plant and the live view in a domain of their own. Fields drop in order: the processes
/// stop before the domain's files are removed.
struct Set {
    live: Proc,
    plant: Proc,
    domain: TestDomain,
    url: String,
}

impl Set {
    fn start(tag: &str, live_args: &[&str]) -> Self {
        let domain = TestDomain::new(tag);
        let plant = Proc::spawn(
            domain.command(bin("hexapod-sim-plant")).arg("services"),
            LIMIT,
        );
        domain.wait_for_service(services::SIM_TRUTH, Duration::from_secs(20));
        let live = Proc::spawn(
            domain
                .command(env!("CARGO_BIN_EXE_hexapod-live"))
                .args(["--bind", "127.0.0.1:0"])
                .args(live_args),
            LIMIT,
        );
        let line = live.wait_for_line("hexapod-live: serving", Duration::from_secs(20));
        let url = line
            .split_whitespace()
            .find(|w| w.starts_with("ws://127.0.0.1:"))
            .expect("the URL in the start line")
            .to_string();
        Self {
            live,
            plant,
            domain,
            url,
        }
    }
}

/// Runs the client in `check` mode: the JSON it prints.
fn check(url: &str, topics: &[&str], count: usize) -> Value {
    let out = node()
        .args(["check", url, "--topics", &topics.join(",")])
        .args(["--count", &count.to_string(), "--timeout", "40"])
        .output()
        .expect("run node");
    assert!(
        out.status.success(),
        "the Foxglove client failed:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("the client prints JSON")
}

fn decoded<'a>(v: &'a Value, topic: &str) -> Vec<&'a Value> {
    v["messages"][topic]
        .as_array()
        .unwrap_or_else(|| panic!("no messages on {topic}: {v}"))
        .iter()
        .collect()
}

fn xyz(v: &Value) -> [f64; 3] {
    ["x", "y", "z"].map(|k| v[k].as_f64().unwrap_or(f64::NAN))
}

#[test]
fn an_outside_client_lists_subscribes_and_decodes() {
    let set = Set::start("live-client", &[]);
    let diag = services::diag("sim-plant");
    let topics = [
        services::SIM_TRUTH,
        services::SERVO_STATE,
        "foxglove/tf",
        "foxglove/scene",
        diag.as_str(),
    ];
    let v = check(&set.url, &topics, 5);
    assert!(
        v["server"]["name"]
            .as_str()
            .is_some_and(|n| n.contains(set.domain.name())),
        "{}",
        v["server"]
    );

    // Every fixed service is a JSON channel named by its type, the view is protobuf.
    let channels = v["channels"].as_array().expect("channels");
    let channel = |topic: &str| {
        channels
            .iter()
            .find(|c| c["topic"] == topic)
            .unwrap_or_else(|| panic!("{topic} is not advertised: {channels:?}"))
    };
    for (service, _) in services::ALL {
        let c = channel(service);
        let kind = Kind::for_service(service).expect("a kind");
        assert_eq!(c["encoding"], "json", "{c}");
        assert_eq!(c["schemaEncoding"], "jsonschema", "{c}");
        assert_eq!(c["schemaName"], kind.type_name(), "{c}");
        assert_eq!(c["metadata"]["iceoryx2_type"], kind.type_name(), "{c}");
    }
    assert_eq!(channel(&diag)["schemaName"], "hexapod::Diagnostics");
    for (topic, schema) in [
        ("foxglove/tf", "foxglove.FrameTransforms"),
        ("foxglove/scene", "foxglove.SceneUpdate"),
    ] {
        let c = channel(topic);
        assert_eq!(
            (&c["encoding"], &c["schemaEncoding"], &c["schemaName"]),
            (
                &Value::from("protobuf"),
                &Value::from("protobuf"),
                &Value::from(schema)
            ),
            "{c}"
        );
    }

    // The truth: our own struct, read back from what the client decoded, in order, its log
    // time its stamp.
    let truths: Vec<(u64, BodyTruth)> = decoded(&v, services::SIM_TRUTH)
        .into_iter()
        .map(|m| {
            let t: BodyTruth = serde_json::from_value(m["value"].clone()).expect("a BodyTruth");
            (m["logTime"].as_u64().expect("log time"), t)
        })
        .collect();
    assert_eq!(truths.len(), 5);
    for (log_time, t) in &truths {
        assert_eq!(*log_time, t.header.stamp_ns);
    }
    for w in truths.windows(2) {
        assert!(
            w[1].1.header.seq > w[0].1.header.seq,
            "in order: {truths:?}"
        );
        // the plant publishes its truth every wake-up and steps its model in 10 ms samples: a
        // wake-up that comes before the next sample (a late one before it, on a loaded machine)
        // publishes the same sim time again (CI saw it once)
        assert!(
            w[1].1.sim_time_s >= w[0].1.sim_time_s,
            "sim time went back: {truths:?}"
        );
    }
    // Standing on the level floor: the body above it, all feet down.
    let (_, last) = truths[truths.len() - 1];
    assert!(last.position_m[2] > 0.05, "{last:?}");
    assert_eq!(last.contact, [1; 6], "{last:?}");

    for m in decoded(&v, services::SERVO_STATE) {
        let s: ServoStates = serde_json::from_value(m["value"].clone()).expect("ServoStates");
        assert_eq!(s.online, [1; JOINTS], "{s:?}");
        assert!(s.present_ticks.iter().all(|&t| (100..=924).contains(&t)));
    }
    for m in decoded(&v, &diag) {
        let d: Diagnostics = serde_json::from_value(m["value"].clone()).expect("Diagnostics");
        assert_eq!(read_fixed_text(&d.process), "sim-plant");
    }

    // The 3D view: the legs' frames under the body, feet below it; world -> body from the truth.
    let mut leg_updates = 0;
    for m in decoded(&v, "foxglove/tf") {
        let tfs = m["value"]["transforms"].as_array().expect("transforms");
        for t in tfs {
            let q = &t["rotation"];
            let norm: f64 = ["x", "y", "z", "w"]
                .iter()
                .map(|k| q[k].as_f64().unwrap_or(0.0).powi(2))
                .sum();
            assert!((norm - 1.0).abs() < 1e-9, "{t}");
        }
        if tfs.len() == 1 {
            assert_eq!(
                (&tfs[0]["parentFrameId"], &tfs[0]["childFrameId"]),
                (&Value::from("world"), &Value::from("body"))
            );
            continue;
        }
        leg_updates += 1;
        assert_eq!(
            tfs.len(),
            LEG_NAMES.len() * 4,
            "with truth: the body's frames only"
        );
        for leg in LEG_NAMES {
            let foot = tfs
                .iter()
                .find(|t| t["childFrameId"] == format!("{leg}_foot"))
                .unwrap_or_else(|| panic!("no {leg}_foot"));
            assert_eq!(foot["parentFrameId"], "body");
            assert!(xyz(&foot["translation"])[2] < -0.05, "{foot}");
        }
    }
    assert!(leg_updates > 0, "no leg update among the transforms: {v}");
    for m in decoded(&v, "foxglove/scene") {
        let ents = m["value"]["entities"].as_array().expect("entities");
        let ids: Vec<(&str, &str)> = ents
            .iter()
            .map(|e| {
                (
                    e["id"].as_str().unwrap_or(""),
                    e["frameId"].as_str().unwrap_or(""),
                )
            })
            .collect();
        assert_eq!(ids, [("hexapod", "body"), ("floor", "world")]);
        let robot = &ents[0];
        assert_eq!(robot["lines"].as_array().map(Vec::len), Some(7));
        let feet = robot["spheres"].as_array().expect("feet");
        assert_eq!(feet.len(), 6);
        // All feet on the ground: green.
        assert!(feet.iter().all(|f| f["color"]["g"] == 0.9), "{robot}");
    }
    drop(set);
}

#[test]
fn a_stalled_client_stops_neither_another_client_nor_the_plant() {
    // A small queue per client, so the stalled one's overflows at once.
    let set = Set::start("live-stall", &["--client-backlog", "16"]);
    let mut stalled = Proc::spawn(
        // Held longer than the test takes on a loaded machine; it is killed below.
        node().args(["hold", &set.url, "--seconds", "50", "--stall"]),
        LIMIT,
    );
    set.live
        .wait_for_line("1 client(s) connected", Duration::from_secs(20));
    // Let its queue and socket fill with everything (it subscribes to every channel).
    std::thread::sleep(Duration::from_secs(2));
    // Another client meanwhile gets two seconds of the truth, every message in order: the
    // plant kept publishing and the live view kept draining.
    let v = check(&set.url, &[services::SIM_TRUTH], 200);
    let seqs: Vec<u64> = decoded(&v, services::SIM_TRUTH)
        .iter()
        .map(|m| m["value"]["header"]["seq"].as_u64().expect("seq"))
        .collect();
    assert_eq!(seqs.len(), 200);
    assert!(
        seqs.windows(2).all(|w| w[1] == w[0] + 1),
        "the truth with gaps: {seqs:?}"
    );
    assert!(
        stalled.try_status().is_none(),
        "the stalled client is still connected: {}",
        stalled.output()
    );
    // A client that dies is dropped; the others' count goes back to none.
    stalled.signal(nix::sys::signal::Signal::SIGKILL);
    stalled.wait(LIMIT);
    set.live
        .wait_for_line("0 client(s) connected", Duration::from_secs(20));
    assert!(set.plant.try_status().is_none(), "{}", set.plant.output());
}

#[test]
fn a_taken_port_is_a_clear_error() {
    let domain = TestDomain::new("live-port");
    let taken = std::net::TcpListener::bind("127.0.0.1:0").expect("a port");
    let addr = taken.local_addr().expect("its address");
    let mut live = Proc::spawn(
        domain
            .command(env!("CARGO_BIN_EXE_hexapod-live"))
            .args(["--bind", &addr.to_string()]),
        LIMIT,
    );
    let status = live.wait(LIMIT);
    assert_eq!(status.code(), Some(1), "{}", live.output());
    let err = live.stderr();
    assert!(
        err.contains(&format!("cannot listen on {addr}")) && err.contains("--bind"),
        "{err}"
    );
    // It failed before opening anything of the domain.
    assert!(!domain.has_service(&services::diag("live")), "{err}");
}

#[test]
fn with_wait_for_port_a_taken_port_is_waited_for() {
    let domain = TestDomain::new("live-wait");
    let taken = std::net::TcpListener::bind("127.0.0.1:0").expect("a port");
    let addr = taken.local_addr().expect("its address");
    let live = Proc::spawn(
        domain.command(env!("CARGO_BIN_EXE_hexapod-live")).args([
            "--bind",
            &addr.to_string(),
            "--wait-for-port",
        ]),
        LIMIT,
    );
    let said = live.wait_for_line("trying again", Duration::from_secs(20));
    assert!(said.contains(&format!("cannot listen on {addr}")), "{said}");
    // Running meanwhile: its own diagnostics count the fault.
    domain.wait_for_service(&services::diag("live"), Duration::from_secs(20));
    drop(taken);
    let line = live.wait_for_line("hexapod-live: serving", Duration::from_secs(20));
    assert!(line.contains(&format!("ws://{addr}")), "{line}");
    // And it serves: an outside client reads its diagnostics, the fault among them.
    let v = check(&format!("ws://{addr}"), &["hexapod/diag/live"], 1);
    let d: Diagnostics =
        serde_json::from_value(decoded(&v, "hexapod/diag/live")[0]["value"].clone())
            .expect("Diagnostics");
    assert_eq!(read_fixed_text(&d.process), "live");
    assert!(d.faults >= 1, "{d:?}");
    assert!(
        read_fixed_text(&d.last_fault).contains("port taken"),
        "{d:?}"
    );
}

#[test]
fn help_names_the_options() {
    let out = Command::new(env!("CARGO_BIN_EXE_hexapod-live"))
        .arg("--help")
        .output()
        .expect("run");
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for opt in [
        "--bind",
        "127.0.0.1:8765",
        "--domain",
        "HEXAPOD_DOMAIN",
        "--robot",
    ] {
        assert!(text.contains(opt), "{opt}: {text}");
    }
}
