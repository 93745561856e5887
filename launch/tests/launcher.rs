//! The launcher binary against small test children: restarts, replacement, Ctrl-C cleanup,
//! refused files, variables and includes, --duration, ends_set and the summary.

mod common;

use std::os::unix::process::ExitStatusExt;
use std::time::{Duration, Instant};

use common::*;
use hexapod_types::ipc::Ipc;
use hexapod_types::{LaunchEvent, MotionCommand, launch_event, read_fixed_text, services};
use nix::sys::signal::Signal;

const LIMIT: Duration = Duration::from_secs(30);

fn lines(path: &std::path::Path) -> usize {
    std::fs::read_to_string(path).map_or(0, |s| s.lines().count())
}

#[test]
fn crashing_child_is_restarted_per_policy_while_the_others_keep_running() {
    let f = Files::new();
    let crashy = f.path("crashy.txt");
    let steady = f.path("steady.txt");
    let file = f.write(
        "set.toml",
        &format!(
            r#"
[[process]]
name = "steady"
command = "launch-testchild"
args = ["--mark", "{steady}", "--ready-file", "${{run_dir}}/steady.ready", "sleep"]
ready = {{ file = "${{run_dir}}/steady.ready" }}

[[process]]
name = "crashy"
command = "launch-testchild"
args = ["--mark", "{crashy}", "crash", "--after-ms", "100"]
restart = "on-failure"
max_restarts = 2
backoff_s = 0.05
"#,
            steady = steady.display(),
            crashy = crashy.display()
        ),
    );
    let d = domain("restart");
    let mut l = Launch::start(&f, &[file.to_str().unwrap(), "--domain", &d]);
    l.wait_for(
        "crashy: killed by SIGABRT; no restarts left (2 used)",
        LIMIT,
    );
    assert_eq!(lines(&crashy), 3, "started once and restarted twice");
    assert_eq!(lines(&steady), 1, "the other process was never restarted");
    l.signal(Signal::SIGINT);
    let st = l.wait(LIMIT);
    let out = l.output();
    assert!(
        l.said("steady", "sleep done"),
        "steady ran until the stop: {out}"
    );
    assert_eq!(
        st.code(),
        Some(130),
        "stopped by SIGINT, crashy was optional: {out}"
    );
}

#[test]
fn required_process_failing_for_good_stops_the_set_with_an_error() {
    let f = Files::new();
    let file = f.write(
        "set.toml",
        r#"
[[process]]
name = "sleeper"
command = "launch-testchild"
args = ["--ready-file", "${run_dir}/sleeper.ready", "sleep"]
ready = { file = "${run_dir}/sleeper.ready" }

[[process]]
name = "vital"
command = "launch-testchild"
args = ["print", "--lines", "1", "--exit", "4"]
restart = "on-failure"
max_restarts = 1
backoff_s = 0.05
required = true
"#,
    );
    let d = domain("required");
    let mut l = Launch::start(&f, &[file.to_str().unwrap(), "--domain", &d]);
    let st = l.wait(LIMIT);
    let out = l.output();
    assert_eq!(st.code(), Some(1), "{out}");
    let runs = l
        .lines_of("vital")
        .iter()
        .filter(|s| *s == "line 1")
        .count();
    assert_eq!(runs, 2, "run, then restarted once: {out}");
    assert!(
        out.contains("vital is required and failed for good"),
        "{out}"
    );
    assert!(
        l.said("sleeper", "sleep done"),
        "sleeper was stopped cleanly: {out}"
    );
}

#[test]
fn replaced_process_takes_over_its_services() {
    let f = Files::new();
    let service = "hexapod/test/talk";
    let file = f.write(
        "set.toml",
        &format!(
            r#"
[[process]]
name = "talker"
command = "launch-testchild"
args = ["publish", "{service}", "--value", "1"]
ready = {{ service = "{service}" }}
"#
        ),
    );
    let d = domain("replace");
    let replacement = format!("talker={} publish {service} --value 7", *TESTCHILD);
    let mut l = Launch::start(
        &f,
        &[
            file.to_str().unwrap(),
            "--domain",
            &d,
            "--replace",
            &replacement,
        ],
    );
    l.wait_for("publishing 7 on hexapod/test/talk", LIMIT);
    let values = {
        let ipc = Ipc::open("probe", &d).expect("probe node");
        let sub = ipc
            .subscriber::<MotionCommand>(service)
            .expect("subscriber");
        let mut values = Vec::new();
        let start = Instant::now();
        while values.len() < 5 && start.elapsed() < Duration::from_secs(10) {
            sub.drain(|m| values.push(m.velocity_m_s[0]))
                .expect("drain");
            std::thread::sleep(Duration::from_millis(20));
        }
        values
    };
    assert!(values.len() >= 5, "the replacement publishes: {values:?}");
    assert!(values.iter().all(|v| *v == 7.0), "{values:?}");
    assert!(!l.said("talker", "publishing 1"), "the original never ran");
    l.signal(Signal::SIGTERM);
    assert_eq!(l.wait(LIMIT).code(), Some(143));
}

#[test]
fn ctrl_c_leaves_no_process_and_no_shared_memory_behind() {
    let f = Files::new();
    let file = f.write(
        "set.toml",
        r#"
[[process]]
name = "pub-a"
command = "launch-testchild"
args = ["publish", "hexapod/test/a"]
ready = { service = "hexapod/test/a" }

[[process]]
name = "crasher"
command = "launch-testchild"
args = ["publish", "hexapod/test/b", "--abort-after-ms", "300"]
ready = { service = "hexapod/test/b" }
restart = "on-failure"
max_restarts = 1
backoff_s = 0.05

[[process]]
name = "stubborn"
command = "launch-testchild"
args = ["stubborn"]
stop_timeout_s = 0.5

[[process]]
name = "sleeper"
command = "launch-testchild"
args = ["--ready-file", "${run_dir}/sleeper.ready", "sleep"]
ready = { file = "${run_dir}/sleeper.ready" }

[[process]]
name = "shell"
command = "sh"
# A grandchild in the same group that ignores SIGTERM: it must go too.
args = ["-c", "(trap '' TERM; sleep 300) & echo grandchild $!; wait"]
"#,
    );
    let d = domain("ctrlc");
    let mut l = Launch::start(&f, &[file.to_str().unwrap(), "--domain", &d]);
    l.wait_for("crasher: killed by SIGABRT; no restarts left", LIMIT);
    l.wait_for("grandchild ", LIMIT);
    l.wait_for("ignoring SIGTERM", LIMIT);
    assert!(!shm_files(&d).is_empty(), "the set uses shared memory");
    let grandchild: i32 = l
        .lines_of("shell")
        .iter()
        .find_map(|s| s.strip_prefix("grandchild ")?.parse().ok())
        .expect("grandchild pid");
    l.signal(Signal::SIGINT);
    let st = l.wait(LIMIT);
    let out = l.output();
    assert_eq!(st.code(), Some(130), "{out}");
    assert!(
        out.contains("stubborn: still running 0.5 s after SIGTERM; SIGKILL"),
        "{out}"
    );
    assert!(
        out.contains("removed the iceoryx2 resources of 1 dead node(s) (after crasher)"),
        "{out}"
    );
    let pids = l.child_pids();
    assert_eq!(pids.len(), 6, "five started, one restart: {out}");
    for pid in pids.into_iter().chain([grandchild]) {
        assert!(!alive(pid), "pid {pid} still exists; output:\n{out}");
    }
    assert_eq!(shm_files(&d), Vec::<String>::new(), "{out}");
    // Stop order: newest first.
    let notes = l.notes();
    let pos = |s: &str| {
        notes
            .find(s)
            .unwrap_or_else(|| panic!("`{s}` missing: {out}"))
    };
    assert!(pos("shell: stopped") < pos("sleeper: stopped"));
    assert!(pos("sleeper: stopped") < pos("stubborn: stopped"));
    assert!(pos("stubborn: stopped") < pos("pub-a: stopped"));
}

#[test]
fn bad_launch_files_and_options_are_refused_naming_the_key() {
    let f = Files::new();
    let good = "[[process]]\nname = \"a\"\ncommand = \"true\"\n";
    let cases: Vec<(String, Vec<&str>, &str)> = vec![
        (format!("{good}restrat = \"never\"\n"), vec![], "restrat"),
        (
            format!("{good}restart = \"sometimes\"\n"),
            vec![],
            "sometimes",
        ),
        (
            format!("{good}stop_signal = \"SIGFOO\"\n"),
            vec![],
            "process.a.stop_signal",
        ),
        (format!("{good}{good}"), vec![], "`a` is defined twice"),
        (
            format!("{good}args = [\"${{nope}}\"]\n"),
            vec![],
            "process.a.args[0]",
        ),
        (
            good.to_string(),
            vec!["--replace", "b=true"],
            "--replace: no process named `b`",
        ),
        (
            good.to_string(),
            vec!["--set", "a.colour=red"],
            "unknown key `colour`",
        ),
        (
            good.to_string(),
            vec!["--disable", "zz"],
            "no process named `zz`",
        ),
        (
            good.to_string(),
            vec!["--var", "run_dir=x"],
            "`run_dir` cannot be set",
        ),
        ("[[proces]]\nname = \"a\"\n".to_string(), vec![], "proces"),
    ];
    for (i, (text, extra, expected)) in cases.into_iter().enumerate() {
        let file = f.write(&format!("bad{i}.toml"), &text);
        let mut args = vec![file.to_str().unwrap().to_string()];
        args.extend(extra.iter().map(|s| s.to_string()));
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let mut l = Launch::start(&f, &args);
        let st = l.wait(LIMIT);
        let out = l.output();
        assert_eq!(st.code(), Some(2), "case {i}: {out}");
        assert!(
            out.contains(expected),
            "case {i}: expected `{expected}` in:\n{out}"
        );
    }
    assert!(
        !f.logs().exists(),
        "a refused file starts nothing and creates no run folder"
    );
}

#[test]
fn variables_and_includes_resolve() {
    let f = Files::new();
    f.write(
        "base.toml",
        r#"
[vars]
port = "/dev/ttyS1"
baud = "115200"

[[process]]
name = "echoer"
command = "sh"
args = ["-c", "echo port=${port} baud=${baud} rate=${rate:-50} domain=${domain} run=${run_dir} id=${run_id} dir=${launch_dir}"]
"#,
    );
    let top = f.write(
        "top.toml",
        r#"
include = ["base.toml"]
[vars]
baud = "38400"
"#,
    );
    let d = domain("vars");
    let mut l = Launch::start(
        &f,
        &[
            top.to_str().unwrap(),
            "--domain",
            &d,
            "--var",
            "port=/dev/null",
        ],
    );
    let st = l.wait(LIMIT);
    let out = l.output();
    assert_eq!(st.code(), Some(0), "every process exited: {out}");
    let run = run_dir(&f.logs());
    let id = run.file_name().unwrap().to_str().unwrap();
    let expected = format!(
        "port=/dev/null baud=38400 rate=50 domain={d} run={} id={id} dir={}",
        run.display(),
        f.dir.path().display()
    );
    assert!(l.said("echoer", &expected), "{out}");
    let log = std::fs::read_to_string(run.join("echoer.log")).expect("per-process log");
    assert!(log.contains(&expected), "{log}");

    let mut dry = Launch::start(&f, &[top.to_str().unwrap(), "--dry-run", "--domain", &d]);
    assert_eq!(dry.wait(LIMIT).code(), Some(0));
    assert!(dry.output().contains("1. echoer: "), "{}", dry.output());
    assert_eq!(
        std::fs::read_dir(f.logs()).unwrap().count(),
        2,
        "a dry run creates no run folder (the run folder and `latest` only)"
    );
}

#[test]
fn duration_stops_the_set() {
    let f = Files::new();
    let file = f.write(
        "set.toml",
        r#"
[[process]]
name = "sleeper"
command = "launch-testchild"
args = ["--ready-file", "${run_dir}/sleeper.ready", "sleep"]
ready = { file = "${run_dir}/sleeper.ready" }
"#,
    );
    let d = domain("duration");
    let mut l = Launch::start(
        &f,
        &[file.to_str().unwrap(), "--domain", &d, "--duration", "1"],
    );
    let st = l.wait(LIMIT);
    let out = l.output();
    assert_eq!(st.code(), Some(0), "{out}");
    assert!(out.contains("--duration 1.0 s elapsed"), "{out}");
    assert!(
        l.said("sleeper", "sleep done"),
        "stopped by its signal: {out}"
    );
}

#[test]
fn ends_set_process_stops_the_set_and_the_summary_is_printed() {
    let f = Files::new();
    let file = f.write(
        "set.toml",
        r#"
summary = ["sh", "-c", "echo SUMMARY for $HEXAPOD_DOMAIN in ${run_dir}"]

[[process]]
name = "sleeper"
command = "launch-testchild"
args = ["--ready-file", "${run_dir}/sleeper.ready", "sleep"]
ready = { file = "${run_dir}/sleeper.ready" }

[[process]]
name = "script"
command = "launch-testchild"
args = ["sleep", "--for-ms", "300"]
ends_set = true
"#,
    );
    let d = domain("ends");
    let mut l = Launch::start(&f, &[file.to_str().unwrap(), "--domain", &d]);
    let st = l.wait(LIMIT);
    let out = l.output();
    assert_eq!(st.code(), Some(0), "{out}");
    assert!(out.contains("script: finished; stopping the set"), "{out}");
    assert!(l.said("sleeper", "sleep done"), "{out}");
    let run = run_dir(&f.logs());
    let line = format!("SUMMARY for {d} in {}", run.display());
    assert!(out.contains(&line), "{out}");
    let kept = std::fs::read_to_string(run.join("summary.txt")).expect("summary.txt");
    assert!(kept.contains(&line));
    let notes = std::fs::read_to_string(run.join("launch.log")).expect("launch.log");
    assert!(
        notes.contains("script: finished; stopping the set"),
        "{notes}"
    );
    let log = std::fs::read_to_string(run.join("sleeper.log")).expect("sleeper.log");
    assert!(log.contains("sleep done"), "{log}");
}

#[test]
fn next_process_waits_until_the_service_exists() {
    let f = Files::new();
    let file = f.write(
        "set.toml",
        &format!(
            r#"
[[process]]
name = "slow"
command = "sh"
args = ["-c", "sleep 0.5; exec {testchild} publish hexapod/test/slow"]
ready = {{ service = "hexapod/test/slow" }}

[[process]]
name = "checker"
command = "launch-testchild"
args = ["check-service", "hexapod/test/slow"]
required = true
ends_set = true
"#,
            testchild = *TESTCHILD
        ),
    );
    let d = domain("ready");
    let mut l = Launch::start(&f, &[file.to_str().unwrap(), "--domain", &d]);
    let st = l.wait(LIMIT);
    let out = l.output();
    assert!(
        l.said("checker", "service hexapod/test/slow exists: true"),
        "{out}"
    );
    assert_eq!(st.code(), Some(0), "{out}");
}

#[test]
fn stale_resources_of_a_crashed_earlier_run_are_removed_at_start() {
    let f = Files::new();
    let file = f.write(
        "set.toml",
        "[[process]]\nname = \"sleeper\"\ncommand = \"launch-testchild\"\nargs = [\"sleep\", \"--for-ms\", \"200\"]\n",
    );
    // Any other launcher starting meanwhile would sweep the abandoned domain first.
    let _alone = only_launcher();
    let d = domain("stale");
    leave_stale_resources(&d);
    // A default (run<pid>) domain whose launcher is gone: pid numbers this large never exist.
    let abandoned = "run4999999";
    leave_stale_resources(abandoned);
    let mut l = Launch::start_alone(&f, &[file.to_str().unwrap(), "--domain", &d]);
    let st = l.wait(LIMIT);
    let out = l.output();
    assert_eq!(st.code(), Some(0), "{out}");
    assert!(
        out.contains("removed the iceoryx2 resources of 1 dead node(s) an earlier run left"),
        "{out}"
    );
    assert!(
        out.contains(&format!("abandoned run domain `{abandoned}`")),
        "{out}"
    );
    assert_eq!(shm_files(&d), Vec::<String>::new(), "{out}");
    assert_eq!(shm_files(abandoned), Vec::<String>::new(), "{out}");
}

#[test]
fn file_readiness_and_only_disable_select_what_runs() {
    let f = Files::new();
    let file = f.write(
        "set.toml",
        r#"
[[process]]
name = "maker"
command = "sh"
args = ["-c", "sleep 0.3; touch ${run_dir}/flag; exec sleep 100"]
ready = { file = "${run_dir}/flag" }

[[process]]
name = "unwanted"
command = "sh"
args = ["-c", "echo should not run"]

[[process]]
name = "checker"
command = "sh"
args = ["-c", "test -f ${run_dir}/flag && echo flag found"]
required = true
ends_set = true
"#,
    );
    let d = domain("file");
    let mut l = Launch::start(
        &f,
        &[
            file.to_str().unwrap(),
            "--domain",
            &d,
            "--disable",
            "unwanted",
        ],
    );
    let st = l.wait(LIMIT);
    let out = l.output();
    assert_eq!(st.code(), Some(0), "{out}");
    assert!(l.said("checker", "flag found"), "{out}");
    assert!(
        !out.contains("should not run") && !out.contains("started unwanted"),
        "{out}"
    );

    let mut dry = Launch::start(
        &f,
        &[
            file.to_str().unwrap(),
            "--dry-run",
            "--only",
            "checker,unwanted",
        ],
    );
    assert_eq!(dry.wait(LIMIT).code(), Some(0));
    let plan = dry.stdout();
    assert!(
        plan.contains("1. unwanted: ") && plan.contains("2. checker: "),
        "{plan}"
    );
    assert!(!plan.contains("maker"), "{plan}");
}

/// The shipped process sets resolve, with the command lines HELPERS.md gives for each binary.
#[test]
fn shipped_process_sets_resolve_with_their_documented_command_lines() {
    let launch_dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let f = Files::new();
    let dry = |set: &str, extra: &[&str]| -> String {
        let path = launch_dir.join(set);
        let mut args = vec![path.to_str().unwrap(), "--dry-run"];
        args.extend_from_slice(extra);
        let mut l = Launch::start(&f, &args);
        let st = l.wait(LIMIT);
        assert_eq!(st.code(), Some(0), "{set}: {}", l.output());
        l.stdout()
    };
    let scenario = launch_dir.join("scenarios/demo.toml");
    let sim = dry("sim.toml", &[]);
    for want in [
        "hexapod-record -o ".to_string(),
        "/run.mcap --flush-ms 250\n".to_string(),
        "hexapod-gait --rate 50".to_string(),
        "hexapod-ik".to_string(),
        "hexapod-sim-plant services".to_string(),
        format!("hexapod-remote script {}", scenario.display()),
        "summary: hexapod-report ".to_string(),
        "/run.mcap -o ".to_string(),
    ] {
        assert!(sim.contains(&want), "sim.toml lacks `{want}`:\n{sim}");
    }
    let order: Vec<&str> = sim
        .lines()
        .filter_map(|l| l.split_once(". ")?.1.split(':').next())
        .collect();
    assert_eq!(
        order.first(),
        Some(&"record"),
        "the recorder starts first: {order:?}"
    );
    assert_eq!(
        order.last(),
        Some(&"remote"),
        "the remote starts last: {order:?}"
    );
    let remote = sim.split("remote: ").nth(1).unwrap();
    assert!(remote.contains("ends the set"), "{sim}");

    let wire = dry("sim-wire.toml", &[]);
    assert!(wire.contains("hexapod-sim-plant wire --pty "), "{wire}");
    assert!(wire.contains("/servos.pty --transport direct"), "{wire}");
    assert!(wire.contains("ready: file "), "{wire}");

    let teleop = dry("teleop.toml", &[]);
    assert!(teleop.contains("hexapod-top --teleop"), "{teleop}");
    assert!(teleop.contains("terminal"), "{teleop}");

    // The sims emulate the IMU's sensor and the real imu process fuses it: it has to be up
    // before the plant publishes its first raw reading (the start of its gyro bias estimate).
    for (name, set) in [
        ("sim.toml", &sim),
        ("sim-wire.toml", &wire),
        ("teleop.toml", &teleop),
    ] {
        let imu = set.find("hexapod-imu sim --no-mag --bias-seconds 0.5");
        let plant = set.find("hexapod-sim-plant ");
        assert!(
            matches!((imu, plant), (Some(i), Some(p)) if i < p),
            "{name} should start `hexapod-imu sim` before the plant:\n{set}"
        );
    }

    let bone = dry("beaglebone.toml", &[]);
    for want in [
        "hexapod-remote serial --port /dev/ttyS2 --baud 38400",
        "hexapod-imu run --bus /dev/i2c-2",
        "hexapod-servo-bus run --port /dev/ttyS1 --transport arbotix --baud 115200",
        "hexapod-record -o /var/log/hexapod/",
        "hexapod-link --role robot --listen tcp/0.0.0.0:7447",
    ] {
        assert!(
            bone.contains(want),
            "beaglebone.toml lacks `{want}`:\n{bone}"
        );
    }
    assert!(!bone.contains("sim-plant"), "{bone}");
    assert!(!bone.contains("hexapod-top"), "{bone}");

    // The laptop next to the robot: its link, the live view and the console; no control chain.
    let laptop = dry("laptop.toml", &[]);
    for want in [
        "hexapod-link --role laptop",
        "hexapod-live --bind",
        "hexapod-top --teleop",
    ] {
        assert!(
            laptop.contains(want),
            "laptop.toml lacks `{want}`:\n{laptop}"
        );
    }
    for unwanted in ["hexapod-gait", "hexapod-ik", "sim-plant", "servo-bus"] {
        assert!(!laptop.contains(unwanted), "{laptop}");
    }

    // The robot's side of the laptop demo in the sim: the chain and the robot's link, no remote
    // (its commands come over the link), so nothing of its own ends the set.
    let sim_robot = dry("sim-robot.toml", &[]);
    for want in [
        "hexapod-gait --rate 50",
        "hexapod-ik",
        "hexapod-sim-plant services",
        "hexapod-imu sim --no-mag --bias-seconds 0.5",
        "hexapod-link --role robot --sim --listen tcp/127.0.0.1:7447",
    ] {
        assert!(
            sim_robot.contains(want),
            "sim-robot.toml lacks `{want}`:\n{sim_robot}"
        );
    }
    for unwanted in ["hexapod-remote", "hexapod-top", "ends the set"] {
        assert!(!sim_robot.contains(unwanted), "{sim_robot}");
    }

    // The robot teleop set: the same hardware, the console instead of the XBee remote.
    let bone_teleop = dry("beaglebone-teleop.toml", &[]);
    for want in [
        "hexapod-top --teleop",
        "hexapod-imu run --bus /dev/i2c-2",
        "hexapod-servo-bus run --port /dev/ttyS1 --transport arbotix --baud 115200",
        "hexapod-record -o /var/log/hexapod/",
        "terminal",
    ] {
        assert!(
            bone_teleop.contains(want),
            "beaglebone-teleop.toml lacks `{want}`:\n{bone_teleop}"
        );
    }
    for unwanted in ["sim-plant", "hexapod-remote"] {
        assert!(!bone_teleop.contains(unwanted), "{bone_teleop}");
    }
    let moved = dry(
        "beaglebone.toml",
        &[
            "--var",
            "servo_port=/dev/ttyUSB0",
            "--var",
            "log_dir=/tmp/x",
        ],
    );
    assert!(
        moved.contains("--port /dev/ttyUSB0 --transport arbotix"),
        "{moved}"
    );
    assert!(moved.contains("hexapod-record -o /tmp/x/"), "{moved}");
}

/// A `terminal = true` process owns the terminal's foreground (the keyboard remote reads keys)
/// and writes to it directly; the others do not. Run under `script` (util-linux) to have a terminal.
#[test]
fn terminal_process_gets_the_foreground_and_the_others_do_not() {
    let f = Files::new();
    let file = f.write(
        "set.toml",
        r#"
[[process]]
name = "other"
command = "launch-testchild"
args = ["foreground", "--tty"]
# A file that never appears: the keyboard starts once `other` has answered and exited.
ready = { file = "${run_dir}/never" }
ready_timeout_s = 20

[[process]]
name = "keyboard"
command = "launch-testchild"
args = ["foreground"]
terminal = true
ends_set = true
"#,
    );
    let d = domain("tty");
    let _shared = shared_launcher();
    let line = format!(
        "{LAUNCHER} {} --domain {d} --logs {}",
        file.display(),
        f.logs().display()
    );
    let mut script = std::process::Command::new("script")
        .args(["-qefc", &line, "/dev/null"])
        .env("NO_COLOR", "1")
        .env("PATH", path_with_testchild())
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("`script` (util-linux) runs the launcher on a pseudo-terminal");
    let start = Instant::now();
    while script.try_wait().unwrap().is_none() {
        if start.elapsed() > LIMIT {
            let _ = script.kill();
            panic!("the launcher under `script` did not end");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let out = script.wait_with_output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout).replace('\r', "");
    assert!(out.status.success(), "{text}");
    let said = |name: &str| {
        text.lines()
            .filter_map(|l| l.strip_prefix(&format!("[{name}]")))
            .map(str::trim)
            .find(|l| l.starts_with("foreground:"))
            .map(str::to_string)
    };
    // The terminal process writes to the terminal itself: unprefixed.
    assert!(
        text.lines().any(|l| l.trim() == "foreground: true"),
        "{text}"
    );
    // The other's line may come after the keyboard took the screen (its pump runs on its own):
    // then it is kept off the terminal (tests/console.rs), and always in its log.
    let other = std::fs::read_to_string(run_dir(&f.logs()).join("other.log")).unwrap();
    let answer = said("other").or_else(|| {
        other
            .lines()
            .find(|l| l.starts_with("foreground:"))
            .map(str::to_string)
    });
    assert_eq!(
        answer.as_deref(),
        Some("foreground: false"),
        "{text}\n{other}"
    );
}

/// The test support's domain guard removes what a SIGKILLed node left (iceoryx2's dead-node
/// cleanup, then the prefix sweep): the path every test that kills a child relies on.
#[test]
fn a_killed_childs_files_go_with_its_test_domain() {
    let d = domain("killed");
    let name = d.to_string();
    leave_stale_resources(&d);
    drop(d);
    assert_eq!(shm_files(&name), Vec::<String>::new());
}

/// A set for the orphan tests: a node, a publisher, a shell with a grandchild (which the
/// parent-death signal does not reach) and a child that ignores SIGTERM.
const ORPHAN_SET: &str = r#"
[[process]]
name = "sleeper"
command = "launch-testchild"
args = ["--ready-file", "${run_dir}/sleeper.ready", "sleep"]
ready = { file = "${run_dir}/sleeper.ready" }
stop_timeout_s = 0.5

[[process]]
name = "talker"
command = "launch-testchild"
args = ["publish", "hexapod/test/orphan"]
ready = { service = "hexapod/test/orphan" }
stop_timeout_s = 0.5

[[process]]
name = "shell"
command = "sh"
args = ["-c", "sleep 300 & echo grandchild $!; wait"]
stop_timeout_s = 0.5

[[process]]
name = "stubborn"
command = "launch-testchild"
args = ["stubborn"]
stop_timeout_s = 0.5
"#;

/// Starts [`ORPHAN_SET`] and waits until all four run; returns the launcher and the pids of
/// the children and the grandchild. The caller holds [`only_launcher`]: another launcher
/// starting meanwhile would sweep the orphans before the test looks.
// Test setup: a failed expectation is a failed test.
#[allow(clippy::unwrap_used, clippy::expect_used)]
fn start_orphan_set(f: &Files, d: &str) -> (Launch, Vec<i32>) {
    let file = f.write("set.toml", ORPHAN_SET);
    let mut l = Launch::start_alone(f, &[file.to_str().unwrap(), "--domain", d]);
    l.wait_for("grandchild ", LIMIT);
    l.wait_for("ignoring SIGTERM", LIMIT);
    l.wait_for("started stubborn", LIMIT);
    let grandchild: i32 = l
        .lines_of("shell")
        .iter()
        .find_map(|s| s.strip_prefix("grandchild ")?.parse().ok())
        .expect("grandchild pid");
    let mut pids = l.child_pids();
    assert_eq!(pids.len(), 4, "{}", l.output());
    pids.push(grandchild);
    for pid in &pids {
        assert!(running(*pid), "pid {pid} runs before the kill");
    }
    assert_eq!(
        domain_processes(d).len(),
        5,
        "four children and a grandchild carry the domain: {}",
        l.output()
    );
    (l, pids)
}

/// Polls until none of `pids` runs or `limit` has passed; returns those still running.
fn survivors(pids: &[i32], limit: Duration) -> Vec<i32> {
    let start = Instant::now();
    loop {
        let left: Vec<i32> = pids.iter().copied().filter(|p| running(*p)).collect();
        if left.is_empty() || start.elapsed() >= limit {
            return left;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn a_sigkilled_launcher_leaves_no_process_of_its_domain() {
    let f = Files::new();
    let _alone = only_launcher();
    let d = domain("orphans");
    let (mut l, pids) = start_orphan_set(&f, &d);
    let launcher = l.pid();
    assert!(guard_of(launcher).is_some(), "the launcher has a guard");
    l.signal(Signal::SIGKILL);
    let st = l.wait(LIMIT);
    assert_eq!(st.signal(), Some(9), "{}", l.output());
    let left = survivors(&pids, Duration::from_secs(2));
    let out = l.output();
    assert_eq!(
        left,
        Vec::<i32>::new(),
        "still running 2 s after the kill:\n{out}"
    );
    assert_eq!(domain_processes(&d), Vec::<i32>::new(), "{out}");
    // The grandchild (no parent-death signal) and the stubborn child (ignores it) are the
    // guard's: SIGTERM, then SIGKILL after the set's longest stop timeout.
    let guard_line = out
        .lines()
        .find(|l| l.contains(&format!("guard: launcher pid {launcher} is gone; stopped ")))
        .unwrap_or_else(|| panic!("the guard reports: {out}"));
    assert!(guard_line.ends_with("(1 needed SIGKILL)"), "{out}");
    assert_eq!(guard_of(launcher), None, "the guard has ended: {out}");
}

#[test]
fn the_next_start_stops_what_a_launcher_and_its_guard_left() {
    let f = Files::new();
    let _alone = only_launcher();
    let d = domain("orphans2");
    let (mut l, pids) = start_orphan_set(&f, &d);
    let guard = guard_of(l.pid()).expect("the launcher has a guard");
    nix::sys::signal::kill(nix::unistd::Pid::from_raw(guard), Signal::SIGKILL).unwrap();
    assert_eq!(survivors(&[guard], LIMIT), Vec::<i32>::new());
    l.signal(Signal::SIGKILL);
    l.wait(LIMIT);
    let first = l.output();
    // Without a guard the parent-death signal still ends the children that obey it; the
    // grandchild and the stubborn child stay.
    let [sleeper, talker, shell, stubborn, grandchild] = pids[..] else {
        unreachable!()
    };
    assert_eq!(
        survivors(&[sleeper, talker, shell], LIMIT),
        Vec::<i32>::new(),
        "{first}"
    );
    assert!(running(stubborn) && running(grandchild), "{first}");

    let g = Files::new();
    let next = g.write(
        "set.toml",
        "[[process]]\nname = \"brief\"\ncommand = \"true\"\n",
    );
    let d2 = domain("orphans2next");
    let mut n = Launch::start_alone(&g, &[next.to_str().unwrap(), "--domain", &d2]);
    assert_eq!(n.wait(LIMIT).code(), Some(0), "{}", n.output());
    let out = n.output();
    assert_eq!(
        survivors(&[stubborn, grandchild], Duration::from_secs(1)),
        Vec::<i32>::new(),
        "{out}"
    );
    assert_eq!(domain_processes(&d), Vec::<i32>::new(), "{out}");
    assert!(
        out.contains("that dead launchers left running"),
        "the next start says what it stopped: {out}"
    );
}

/// Reads `hexapod/launch/events` in domain `d` until the launcher has exited. The probe
/// subscribes only once the launcher printed `after`, as the recorder does, so the first events
/// come from the service's history.
// Test setup: a failed expectation is a failed test.
#[allow(clippy::expect_used)]
fn launch_events(l: &mut Launch, d: &str, after: &str) -> Vec<LaunchEvent> {
    l.wait_for(after, LIMIT);
    let ipc = Ipc::open("probe", d).expect("probe node");
    let sub = ipc
        .subscriber::<LaunchEvent>(services::LAUNCH_EVENTS)
        .expect("subscriber");
    let mut got = Vec::new();
    let start = Instant::now();
    // Read while the launcher runs: its publisher takes unread events with it when it goes.
    while l.try_status().is_none() && start.elapsed() < LIMIT {
        sub.drain(|e| got.push(e)).expect("drain");
        std::thread::sleep(Duration::from_millis(5));
    }
    got
}

/// The events of process `name`: (kind, pid, exit code, signal, restarts).
fn of(events: &[LaunchEvent], name: &str) -> Vec<(u8, i32, i32, i32, u32)> {
    events
        .iter()
        .filter(|e| read_fixed_text(&e.process) == name)
        .map(|e| (e.kind, e.pid, e.exit_code, e.signal, e.restarts))
        .collect()
}

/// The pid the launcher printed for the `n`th start (0-based) of `name`.
fn started_pid(l: &Launch, name: &str, n: usize) -> i32 {
    let tag = format!("started {name} (pid ");
    l.notes()
        .lines()
        .filter_map(|line| line.split(&tag).nth(1)?.trim_end_matches(')').parse().ok())
        .nth(n)
        .unwrap_or_else(|| panic!("start {n} of {name}: {}", l.output()))
}

#[test]
fn the_launcher_publishes_every_start_exit_restart_give_up_and_stop() {
    let f = Files::new();
    let file = f.write(
        "set.toml",
        r#"
[[process]]
name = "sleeper"
command = "launch-testchild"
args = ["--ready-file", "${run_dir}/sleeper.ready", "sleep"]
ready = { file = "${run_dir}/sleeper.ready" }

[[process]]
name = "coder"
command = "launch-testchild"
args = ["print", "--lines", "1", "--exit", "3"]
restart = "on-failure"
max_restarts = 1
backoff_s = 0.05

[[process]]
name = "victim"
command = "sh"
# `$$` is the launch file's literal `$`: the shell SIGKILLs itself.
args = ["-c", "kill -KILL $$$$"]

[[process]]
name = "end"
command = "launch-testchild"
args = ["sleep", "--for-ms", "1000"]
ends_set = true
"#,
    );
    let d = domain("events");
    let mut l = Launch::start(&f, &[file.to_str().unwrap(), "--domain", &d]);
    let events = launch_events(&mut l, &d, "started sleeper");
    let st = l.wait(LIMIT);
    let out = l.output();
    assert_eq!(st.code(), Some(0), "{out}");
    let seqs: Vec<u64> = events.iter().map(|e| e.header.seq).collect();
    let expected_seqs: Vec<u64> = (1..=events.len() as u64).collect();
    assert_eq!(
        seqs, expected_seqs,
        "each event once, none lost: {events:?}"
    );
    use launch_event::*;
    let sleeper = started_pid(&l, "sleeper", 0);
    // The test child's sleep ends with exit 0 on the launcher's SIGTERM.
    assert_eq!(
        of(&events, "sleeper"),
        [
            (STARTED, sleeper, 0, 0, 0),
            (READY, sleeper, 0, 0, 0),
            (STOPPED, sleeper, 0, 0, 0)
        ],
        "{events:?}\n{out}"
    );
    let (c1, c2) = (started_pid(&l, "coder", 0), started_pid(&l, "coder", 1));
    assert_ne!(c1, c2);
    assert_eq!(
        of(&events, "coder"),
        [
            (STARTED, c1, 0, 0, 0),
            (READY, c1, 0, 0, 0),
            (EXITED, c1, 3, 0, 0),
            (RESTART_SCHEDULED, 0, 0, 0, 1),
            (STARTED, c2, 0, 0, 1),
            (READY, c2, 0, 0, 1),
            (EXITED, c2, 3, 0, 1),
            (GAVE_UP, c2, 3, 0, 1),
        ],
        "{events:?}\n{out}"
    );
    let backoff: Vec<f64> = events
        .iter()
        .filter(|e| e.kind == RESTART_SCHEDULED)
        .map(|e| e.backoff_s)
        .collect();
    assert_eq!(backoff, [0.05], "the file's backoff_s");
    let victim = started_pid(&l, "victim", 0);
    assert_eq!(
        of(&events, "victim"),
        [
            (STARTED, victim, 0, 0, 0),
            (READY, victim, 0, 0, 0),
            (KILLED, victim, 0, 9, 0)
        ],
        "{events:?}\n{out}"
    );
    let end = started_pid(&l, "end", 0);
    assert_eq!(
        of(&events, "end"),
        [
            (STARTED, end, 0, 0, 0),
            (READY, end, 0, 0, 0),
            (EXITED, end, 0, 0, 0)
        ],
        "{events:?}\n{out}"
    );
    assert_eq!(shm_files(&d), Vec::<String>::new(), "{out}");
}

/// A service is a process's readiness once it has a publisher: a consumer's subscriber creates
/// the service too, and that says nothing of the process (the gait's subscriber creates
/// `hexapod/servo/state` before the plant publishes).
#[test]
fn a_subscriber_alone_does_not_make_a_service_ready_a_publisher_does() {
    let f = Files::new();
    let file = f.write(
        "set.toml",
        r#"
[[process]]
name = "listener"
command = "launch-testchild"
args = ["subscribe", "hexapod/test/ready"]
ready = { service = "hexapod/test/ready" }
ready_timeout_s = 1.5

[[process]]
name = "talker"
command = "launch-testchild"
args = ["publish", "hexapod/test/ready"]
ready = { service = "hexapod/test/ready" }
ready_timeout_s = 20

[[process]]
name = "end"
command = "launch-testchild"
args = ["print", "--lines", "1"]
ends_set = true
"#,
    );
    let d = domain("readypub");
    let mut l = Launch::start(&f, &[file.to_str().unwrap(), "--domain", &d]);
    let events = launch_events(&mut l, &d, "started listener");
    let st = l.wait(LIMIT);
    let out = l.output();
    assert_eq!(st.code(), Some(0), "{out}");
    assert!(
        l.said("listener", "subscribed to hexapod/test/ready"),
        "{out}"
    );
    let notes = l.notes();
    let pos = |s: &str| {
        notes
            .find(s)
            .unwrap_or_else(|| panic!("`{s}` missing: {out}"))
    };
    assert!(
        pos("listener: not ready after 1.5 s; going on") < pos("started talker"),
        "the subscriber alone never made it ready: {out}"
    );
    assert!(!out.contains("talker: not ready"), "{out}");
    let kinds = |name: &str| -> Vec<u8> { of(&events, name).iter().map(|e| e.0).collect() };
    use launch_event::*;
    assert_eq!(
        kinds("listener"),
        [STARTED, NOT_READY, STOPPED],
        "{events:?}"
    );
    assert_eq!(kinds("talker"), [STARTED, READY, STOPPED], "{events:?}");
}
