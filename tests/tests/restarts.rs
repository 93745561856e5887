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
