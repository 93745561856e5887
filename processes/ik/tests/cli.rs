//! The one-shot tools as a person uses them: `hexapod-ik solve` and `hexapod-ik fk`, their `--json`
//! objects, and clear errors (non-zero exit, a message, never a panic) for bad input. Each run has
//! a private domain (the `run` cases open one before they fail) and a hard time limit
//! (hexapod-test-support).

// Test code: a failed expectation in a helper is the test failing, with its message.
#![allow(clippy::expect_used)]

use std::process::{Command, Output};
use std::time::Duration;

use hexapod_test_support::{Proc, TestDomain};
use serde_json::Value;

/// A one-shot run is killed, and the test fails with its output, past this.
const LIMIT: Duration = Duration::from_secs(60);

/// Runs `hexapod-ik` as `cmd` (made by [`TestDomain::command`]) to its end, within [`LIMIT`].
fn output_of(cmd: &mut Command) -> Output {
    let mut p = Proc::spawn(cmd, LIMIT);
    let status = p.wait(LIMIT);
    Output {
        status,
        stdout: p.stdout().into_bytes(),
        stderr: p.stderr().into_bytes(),
    }
}

fn ik(args: &[&str]) -> Output {
    let domain = TestDomain::new("ikcli");
    output_of(
        domain
            .command(env!("CARGO_BIN_EXE_hexapod-ik"))
            .args(args)
            .env_remove("RUST_BACKTRACE"),
    )
}

fn json(args: &[&str]) -> Value {
    let out = ik(args);
    assert!(
        out.status.success(),
        "{args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("one JSON object on stdout")
}

fn f(v: &Value) -> f64 {
    v.as_f64().expect("a number")
}

fn refused(args: &[&str], mentions: &str) {
    let out = ik(args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{args:?} was accepted");
    assert!(!stderr.contains("panicked"), "{args:?} panicked: {stderr}");
    assert!(
        stderr.to_lowercase().contains(mentions),
        "{args:?}: error does not mention `{mentions}`: {stderr}"
    );
}

#[test]
fn solve_json_gives_centred_ticks_for_the_thesis_point() {
    let v = json(&[
        "solve", "--leg", "LM", "--frame", "leg", "--json", "0.2094", "0", "-0.1114",
    ]);
    assert_eq!(v["status"], "ok");
    let ticks = v["ticks"].as_array().expect("ticks");
    assert_eq!(ticks.len(), 3);
    for t in ticks {
        assert!((f(t) - 512.0).abs() <= 1.0, "{v}");
    }
    for a in v["angles_deg"].as_array().expect("angles") {
        assert!(f(a).abs() < 0.5, "{v}");
    }
    let leg = v["foot_m"]["leg"].as_array().expect("foot_m.leg");
    assert!(
        (f(&leg[0]) - 0.2094).abs() < 1e-6 && (f(&leg[2]) + 0.1114).abs() < 1e-6,
        "{v}"
    );
    // LM is mounted at (0, 0.1) facing +y: the same point in the body frame.
    let body = v["foot_m"]["body"].as_array().expect("foot_m.body");
    assert!(
        f(&body[0]).abs() < 1e-6 && (f(&body[1]) - 0.3094).abs() < 1e-6,
        "{v}"
    );
}

#[test]
fn solve_in_body_frame_then_fk_of_its_ticks_comes_back() {
    let v = json(&[
        "solve", "--leg", "rf", "--frame", "body", "--json", "0.24", "-0.19", "-0.08",
    ]);
    assert_eq!(v["status"], "ok");
    let ticks: Vec<String> = v["ticks"]
        .as_array()
        .expect("ticks")
        .iter()
        .map(|t| t.to_string())
        .collect();
    let mut args = vec!["fk", "--leg", "RF", "--json"];
    args.extend(ticks.iter().map(String::as_str));
    let back = json(&args);
    let body = back["foot_m"]["body"].as_array().expect("foot_m.body");
    let err = [0.24, -0.19, -0.08]
        .iter()
        .zip(body)
        .map(|(want, got)| (want - f(got)).powi(2))
        .sum::<f64>()
        .sqrt();
    // The ticks are rounded: about a millimetre at most.
    assert!(err < 0.0015, "fk of solve's ticks is {err} m off: {back}");
    assert!(back.get("status").is_none(), "fk has no status: {back}");
}

#[test]
fn fk_json_of_centred_servos_is_the_cad_point() {
    let v = json(&["fk", "--leg", "LR", "--json", "512", "512", "512"]);
    let leg = v["foot_m"]["leg"].as_array().expect("foot_m.leg");
    assert!((f(&leg[0]) - 0.2094).abs() < 0.0005, "{v}");
    assert!(f(&leg[1]).abs() < 1e-9, "{v}");
    assert!((f(&leg[2]) + 0.1114).abs() < 0.0005, "{v}");
    assert_eq!(v["ticks"], serde_json::json!([512, 512, 512]));
    assert_eq!(v["in_limits"], true);
    // Right tibia limits are 130..700: 800 is a pose the robot cannot take, said so, still shown.
    let out = ik(&["fk", "--leg", "RM", "--json", "512", "512", "800"]);
    assert!(out.status.success());
    let v: Value = serde_json::from_slice(&out.stdout).expect("JSON");
    assert_eq!(v["in_limits"], false);
    assert!(String::from_utf8_lossy(&out.stderr).contains("outside the hard limits"));
}

#[test]
fn unreachable_solve_says_projected_and_reports_where_the_foot_goes() {
    let v = json(&["solve", "--leg", "LF", "--json", "0.6", "0", "0"]);
    assert_eq!(v["status"], "projected");
    let leg = v["foot_m"]["leg"].as_array().expect("foot_m.leg");
    assert!(
        f(&leg[0]) < 0.053 + 0.066 + 0.133 + 1e-9 && f(&leg[0]) > 0.2,
        "{v}"
    );
}

#[test]
fn text_output_names_the_joints() {
    let out = ik(&["solve", "--leg", "LM", "0.17", "0", "-0.09"]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for word in ["coxa", "femur", "tibia", "tick", "id 13"] {
        assert!(text.contains(word), "missing `{word}`: {text}");
    }
}

#[test]
fn bad_input_is_refused_with_a_clear_error() {
    refused(&["solve", "--leg", "XX", "0.1", "0", "0"], "unknown leg");
    refused(
        &["fk", "--leg", "middle", "512", "512", "512"],
        "unknown leg",
    );
    refused(&["solve", "--leg", "LM", "NaN", "0", "0"], "not finite");
    refused(&["solve", "--leg", "LM", "-0.1", "0", "-0.05"], "behind");
    refused(&["fk", "--leg", "LM", "1024", "512", "512"], "beyond");
    refused(
        &["fk", "--leg", "LM", "70000", "512", "512"],
        "invalid value",
    );
    refused(&["solve", "--leg", "LM", "0.1", "0"], "required");
    refused(&["--robot", "/nonexistent/robot.toml"], "robot description");
    refused(&["--period-s", "0"], "period");
}

/// `hexapod-ik reach` with its defaults (the method the robot file names) reproduces the robot
/// file's `[workspace] rows`, to the table's 0.5 mm rounding.
#[test]
fn reach_reproduces_the_robot_files_workspace_rows() {
    let out = ik(&["reach"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    let rows: Vec<[f64; 3]> = text
        .lines()
        .filter_map(|l| {
            l.trim()
                .strip_prefix('[')?
                .strip_suffix("],")
                .map(str::to_string)
        })
        .map(|l| {
            let v: Vec<f64> = l
                .split(',')
                .map(|x| x.trim().parse().expect("number"))
                .collect();
            [v[0], v[1], v[2]]
        })
        .collect();
    let desc = hexapod_types::RobotDescription::phantomx();
    assert_eq!(rows.len(), desc.workspace.rows.len(), "{text}");
    for (got, want) in rows.iter().zip(&desc.workspace.rows) {
        for k in 0..3 {
            assert!(
                (got[k] - want[k]).abs() <= 0.0005 + 1e-9,
                "{got:?} vs {want:?}"
            );
        }
    }
}

#[test]
fn every_subcommand_has_help() {
    for (args, mentions) in [
        (vec!["--help"], "--smoothing"),
        (vec!["run", "--help"], "--domain"),
        (vec!["solve", "--help"], "--frame"),
        (vec!["fk", "--help"], "COXA"),
        (vec!["reach", "--help"], "--margin-ticks"),
    ] {
        let out = ik(&args);
        assert!(out.status.success(), "{args:?}");
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(text.contains(mentions), "{args:?}: {text}");
    }
}

/// Errors a person can make are one line in the house style, exit status 1, no backtrace (even
/// with RUST_BACKTRACE set), naming what to fix.
#[test]
fn user_errors_use_the_one_error_style() {
    for (args, names) in [
        (
            &["--robot", "/nonexistent/robot.toml"][..],
            "/nonexistent/robot.toml",
        ),
        (&["reach", "--margin-ticks=-1"][..], "margins"),
        (
            &["reach", "--from-m", "0.2", "--to-m", "0.1"][..],
            "--from-m",
        ),
    ] {
        let domain = TestDomain::new("ikcli");
        let out = output_of(
            domain
                .command(env!("CARGO_BIN_EXE_hexapod-ik"))
                .args(args)
                .env("RUST_BACKTRACE", "1"),
        );
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {stderr}");
        assert!(
            stderr.starts_with("hexapod-ik: error: ") && stderr.contains(names),
            "{args:?}: {stderr}"
        );
        assert!(
            !stderr.contains("backtrace") && !stderr.contains("Caused by"),
            "{args:?}: {stderr}"
        );
    }
}
