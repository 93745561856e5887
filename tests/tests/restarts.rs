//! Restarts through the real launcher (issue 14): a recorder killed with SIGKILL mid-run is
//! restarted, writes `run-1.mcap`, and the run's summary covers both files and names the gap.

// Test helpers: a failed step is a failed test.
#![allow(clippy::expect_used)]

use std::time::Duration;

use hexapod_tests::sim_run::{run_sim_with, workspace_root};
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;

/// The pids of the processes running `program` in `domain` (from /proc: their command name and
/// the `HEXAPOD_DOMAIN` the launcher gave them).
fn pids_of(program: &str, domain: &str) -> Vec<i32> {
    let want_env = format!("HEXAPOD_DOMAIN={domain}");
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    entries
        .flatten()
        .filter_map(|e| e.file_name().to_str()?.parse::<i32>().ok())
        .filter(|pid| {
            let comm = std::fs::read_to_string(format!("/proc/{pid}/comm")).unwrap_or_default();
            let env = std::fs::read(format!("/proc/{pid}/environ")).unwrap_or_default();
            // `comm` is cut at 15 characters.
            program.starts_with(comm.trim_end())
                && !comm.trim_end().is_empty()
                && env.split(|b| *b == 0).any(|kv| kv == want_env.as_bytes())
        })
        .collect()
}

#[test]
fn a_killed_recorder_is_restarted_and_the_summary_tells_both_files_and_the_gap() {
    let scenario = workspace_root().join("launch/scenarios/smoke.toml");
    let mut killed = None;
    let run = run_sim_with(
        &scenario,
        "reckill",
        12.0,
        Duration::from_secs(90),
        |elapsed, domain| {
            if killed.is_none() && elapsed > Duration::from_secs(4) {
                let pids = pids_of("hexapod-record", domain);
                if let [pid] = pids[..] {
                    kill(Pid::from_raw(pid), Signal::SIGKILL).expect("SIGKILL the recorder");
                    killed = Some(pid);
                }
            }
        },
    )
    .expect("the sim set runs");
    assert!(
        killed.is_some(),
        "no recorder found to kill:\n{}",
        run.output
    );
    assert!(
        run.run_dir.join("run-1.mcap").is_file(),
        "the restarted recorder wrote no run-1.mcap:\n{}",
        run.output
    );
    let summary = run.summary_txt.expect("summary.txt");
    assert!(
        summary.contains("2 files, 1 gaps"),
        "the summary does not cover both files:\n{summary}"
    );
    let gap_s: f64 = summary
        .lines()
        .find_map(|l| {
            l.trim()
                .strip_prefix("gap ")?
                .split(' ')
                .next()?
                .parse()
                .ok()
        })
        .expect("a gap line");
    assert!(
        gap_s > 0.0 && gap_s < 1.0,
        "gap {gap_s} s (the launcher restarts in 0.5 s):\n{summary}"
    );
}

/// The largest per-message step of any servo goal on `hexapod/ik/joints`, over the messages whose
/// stamp is in `from_ns..to_ns`.
fn largest_goal_step(recording: &hexapod_recorder::Recording, from_ns: u64, to_ns: u64) -> u16 {
    let joints: Vec<hexapod_types::JointTargets> = recording
        .messages
        .iter()
        .filter_map(|m| match m.message {
            hexapod_recorder::AnyMessage::JointTargets(j) => Some(j),
            _ => None,
        })
        .collect();
    joints
        .windows(2)
        .filter(|w| (from_ns..to_ns).contains(&w[1].header.stamp_ns))
        .flat_map(|w| {
            w[0].goal_ticks
                .iter()
                .zip(&w[1].goal_ticks)
                .map(|(a, b)| a.abs_diff(*b))
        })
        .max()
        .unwrap_or(0)
}

#[test]
fn a_gait_killed_mid_walk_takes_up_the_legs_where_they_are() {
    let scenario = workspace_root().join("launch/scenarios/smoke.toml");
    let mut killed_ns = None;
    let run = run_sim_with(
        &scenario,
        "gaitkill",
        12.0,
        Duration::from_secs(90),
        |elapsed, domain| {
            // The remote starts last, about a second in: 3.5 s is in the walk segment.
            if killed_ns.is_none() && elapsed > Duration::from_millis(3500) {
                let pids = pids_of("hexapod-gait", domain);
                if let [pid] = pids[..] {
                    kill(Pid::from_raw(pid), Signal::SIGKILL).expect("SIGKILL the gait");
                    killed_ns = Some(hexapod_types::time::monotonic_ns());
                }
            }
        },
    )
    .expect("the sim set runs");
    let killed_ns = killed_ns.expect("a gait to kill");
    assert!(
        run.output.contains("gait: killed by SIGKILL"),
        "the launcher did not see the kill:\n{}",
        run.output
    );
    let before = largest_goal_step(&run.recording, 0, killed_ns);
    let after = largest_goal_step(&run.recording, killed_ns, killed_ns + 3_000_000_000);
    eprintln!("largest goal step: {before} ticks before the kill, {after} within 3 s after");
    assert!(
        before > 5,
        "the robot was not walking before the kill ({before} ticks)"
    );
    assert!(after > 0, "no joint targets after the restart");
    assert!(
        after <= before + 5,
        "the restarted gait jumped the goals by {after} ticks (the run's largest before: {before})"
    );
    let truth_fell =
        run.recording.messages.iter().any(
            |m| matches!(m.message, hexapod_recorder::AnyMessage::BodyTruth(t) if t.fallen != 0),
        );
    assert!(!truth_fell, "the robot fell");
}
