//! What a person gets wrong on the command line is one line in the house style
//! (`hexapod-remote: error: ...`), exit status 1, no backtrace, naming the file to fix. These
//! cases fail before any service is opened, so no domain is touched.

// Test code: a failed expectation is the test failing, with its message.
#![allow(clippy::expect_used)]

use std::process::Command;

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
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_hexapod-remote"))
            .args(args)
            .env("RUST_BACKTRACE", "1")
            .output()
            .expect("run hexapod-remote");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {stderr}");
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
