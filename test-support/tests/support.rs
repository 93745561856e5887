//! The test-support crate against real children (`sh`, `sleep`) and a real iceoryx2 domain.

use std::path::Path;
use std::process::Command;
use std::time::Duration;

use hexapod_test_support::{Proc, TestDomain, domain_files, remove_domain_files};
use hexapod_types::FootTargets;
use hexapod_types::ipc::Ipc;

const LIMIT: Duration = Duration::from_secs(20);

fn sh(script: &str) -> Command {
    let mut c = Command::new("sh");
    c.args(["-c", script]);
    c
}

#[test]
fn both_streams_are_collected_and_the_exit_status_kept() {
    let mut p = Proc::spawn(
        &mut sh("echo out1; echo err1 >&2; echo out2; exit 3"),
        LIMIT,
    );
    let status = p.wait(LIMIT);
    assert_eq!(status.code(), Some(3));
    assert_eq!(p.stdout(), "out1\nout2\n");
    assert_eq!(p.stderr(), "err1\n");
    assert!(!p.killed_by_limit());
}

#[test]
fn a_grandchild_holding_the_pipes_does_not_hang_the_wait() {
    // `sh` exits at once; its background `sleep` keeps stdout and stderr open.
    let mut p = Proc::spawn(&mut sh("sleep 600 & echo $!"), LIMIT);
    let (tx, rx) = std::sync::mpsc::channel();
    let waiter = std::thread::spawn(move || {
        let status = p.wait(LIMIT);
        let _ = tx.send(status);
        p
    });
    // Far more than the bounded wait for the readers; a join on them would block for 600 s.
    let status = rx
        .recv_timeout(Duration::from_secs(60))
        .expect("wait returns while a grandchild holds the pipes");
    let p = waiter.join().expect("waiter");
    assert!(status.success(), "{status}");
    let grandchild: i32 = p.stdout().trim().parse().expect("the grandchild's pid");
    let _ = nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(grandchild),
        nix::sys::signal::Signal::SIGKILL,
    );
}

#[test]
fn the_time_limit_kills_the_child() {
    let mut p = Proc::spawn(&mut sh("exec sleep 30"), Duration::from_millis(200));
    let status = p.wait(LIMIT);
    assert!(!status.success(), "{status}");
    assert!(p.killed_by_limit());
    assert!(p.output().contains("time limit"), "{}", p.output());
}

#[test]
fn a_running_child_is_stopped_and_reaped_when_the_test_ends() {
    let p = Proc::spawn(&mut sh("echo started; exec sleep 30"), LIMIT);
    p.wait_for_line("started", LIMIT);
    let pid = p.pid();
    assert!(Path::new(&format!("/proc/{pid}")).exists());
    drop(p);
    // Reaped, not a zombie: the pid's /proc entry is gone.
    assert!(!Path::new(&format!("/proc/{pid}")).exists(), "pid {pid}");
}

#[test]
fn waiting_for_a_line_that_never_comes_fails_with_the_output() {
    let p = Proc::spawn(&mut sh("echo something else"), LIMIT);
    let failure = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        p.wait_for_line("ready", LIMIT);
    }))
    .expect_err("the child ended without `ready`");
    let text = failure
        .downcast_ref::<String>()
        .cloned()
        .unwrap_or_default();
    assert!(text.contains("without `ready`"), "{text}");
    assert!(text.contains("something else"), "{text}");
}

#[test]
fn domains_are_unique_valid_and_marked_as_test_domains() {
    let a = TestDomain::new("walk");
    let b = TestDomain::new("walk");
    let long = TestDomain::new("a tag far too long for iceoryx2's thirty-two characters");
    assert_ne!(a.name(), b.name());
    for d in [&a, &b, &long] {
        assert!(
            d.name().starts_with(&format!("t{}-", std::process::id())),
            "{}",
            d.name()
        );
        assert!(d.name().len() <= 32, "{}", d.name());
        hexapod_types::ipc::domain_config(d.name()).expect("a valid domain");
    }
}

#[test]
fn a_service_is_seen_once_it_is_opened() {
    let domain = TestDomain::new("svc");
    assert!(!domain.has_service("hexapod/test/seen"));
    let ipc = Ipc::open("svc-test", domain.name()).expect("node");
    let _p = ipc
        .publisher::<FootTargets>("hexapod/test/seen")
        .expect("publisher");
    domain.wait_for_service("hexapod/test/seen", LIMIT);
    let missing = std::panic::catch_unwind(|| {
        domain.wait_for_service("hexapod/test/never", Duration::from_millis(100));
    });
    assert!(missing.is_err(), "a missing service must fail the wait");
}

#[test]
fn a_domain_leaves_no_file_behind_even_with_a_node_never_closed() {
    let name;
    {
        let domain = TestDomain::new("leak");
        name = domain.name().to_string();
        let ipc = Ipc::open("leaky", domain.name()).expect("node");
        let p = ipc
            .publisher::<FootTargets>("hexapod/test/leak")
            .expect("publisher");
        // As if the test had lost track of it: the node is never dropped.
        std::mem::forget(p);
        std::mem::forget(ipc);
        assert!(!domain.files().is_empty(), "an open node has files");
    }
    assert_eq!(domain_files(&name), Vec::<std::path::PathBuf>::new());
    assert!(remove_domain_files(&name).is_empty());
}
