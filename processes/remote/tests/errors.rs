//! What a person gets wrong on the command line is one line in the house style
//! (`hexapod-remote: error: ...`), exit status 1, no backtrace, naming the file to fix. These
//! cases fail before any service is opened; each still runs in a private domain (removed at the
//! end) with a hard time limit (hexapod-test-support), so that a regression which opens one, or
//! waits on the port, neither touches another domain nor hangs the test.

// Test code: a failed expectation is the test failing, with its message.
#![allow(clippy::expect_used)]

use std::time::Duration;

use hexapod_test_support::{Proc, TestDomain};

/// Past this the child is killed and the test fails with its output.
const LIMIT: Duration = Duration::from_secs(30);

#[test]
fn user_errors_use_the_one_error_style() {
    for (args, names) in [
        (
            &["script", "/nonexistent/scenario.toml"][..],
            "/nonexistent/scenario.toml",
        ),
        (
            &[
                "serial",
                "--port",
                "/dev/null",
                "--config",
                "/nonexistent/remote.toml",
            ][..],
            "/nonexistent/remote.toml",
        ),
        (
            &["gamepad", "--mapping", "/nonexistent/gamepad.toml"][..],
            "/nonexistent/gamepad.toml",
        ),
        (
            &[
                "gamepad",
                "--device",
                concat!(env!("CARGO_MANIFEST_DIR"), "/gamepad.toml"),
            ][..],
            "neither an input device nor a FIFO",
        ),
    ] {
        let domain = TestDomain::new("remoteerr");
        let mut p = Proc::spawn(
            domain
                .command(env!("CARGO_BIN_EXE_hexapod-remote"))
                .args(args)
                .env("RUST_BACKTRACE", "1"),
            LIMIT,
        );
        let status = p.wait(LIMIT);
        let stderr = p.stderr();
        assert_eq!(status.code(), Some(1), "{args:?}: {stderr}");
        assert!(
            stderr.starts_with("hexapod-remote: error: ") && stderr.contains(names),
            "{args:?}: {stderr}"
        );
        assert!(
            !stderr.contains("backtrace") && !stderr.contains("Caused by"),
            "{args:?}: {stderr}"
        );
        assert_eq!(stderr.lines().count(), 1, "one line: {stderr}");
    }
}
