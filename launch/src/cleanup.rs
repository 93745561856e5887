//! Removing what dead processes of a domain left in shared memory.
//!
//! iceoryx2 keeps liveness in file locks: a process that crashed (or was SIGKILLed) leaves its
//! node's resources behind, and they stay until someone removes them. The launcher does, with
//! iceoryx2's own API ([`iceoryx2::node::DeadNodeView::try_remove_stale_resources`]), at start, after every
//! child that ended badly, and at the end. Only nodes iceoryx2 reports as dead are touched, so
//! this is safe while other processes of the domain run.
//!
//! One file outlives the nodes: the domain's global management segment (a node counter,
//! `hx_<domain>_<hash>_node.<version>.global_mgmt`). The last process of a domain to exit
//! cleanly removes it (`hexapod_types::ipc`); after a crash, when no node of the domain is alive
//! any more, the launcher removes it the same way, so a finished run leaves nothing in `/dev/shm`.
//!
//! Runs in launcher-made domains (`run<pid>`) whose launcher is gone are swept at start the same
//! way: a crashed earlier run's leftovers do not pile up.

use std::path::PathBuf;

use hexapod_types::ipc::{IpcError, Svc, domain_config, remove_domain_counter};
use iceoryx2::prelude::*;

/// Where POSIX shared memory lives on Linux.
pub const SHM_DIR: &str = "/dev/shm";

/// What can go wrong.
#[derive(Debug, thiserror::Error)]
pub enum CleanupError {
    /// The domain is not a valid iceoryx2 prefix.
    #[error(transparent)]
    Domain(#[from] IpcError),
    /// iceoryx2 could not list the nodes.
    #[error("cannot list the iceoryx2 nodes of domain `{domain}`: {detail}")]
    List {
        /// The domain.
        domain: String,
        /// iceoryx2's error.
        detail: String,
    },
}

/// What a cleanup pass found.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Report {
    /// Nodes still alive.
    pub alive: usize,
    /// Dead nodes whose resources were removed.
    pub removed: usize,
    /// Dead nodes whose removal failed (permissions, another cleaner).
    pub failed: usize,
}

/// Removes the resources of every dead node of `domain`.
pub fn remove_dead_nodes(domain: &str) -> Result<Report, CleanupError> {
    let config = domain_config(domain)?;
    let mut report = Report::default();
    Node::<Svc>::list(&config, |state| {
        match state {
            NodeState::Alive(_) => report.alive += 1,
            NodeState::Dead(view) => match view.try_remove_stale_resources() {
                Ok(()) => report.removed += 1,
                Err(_) => report.failed += 1,
            },
            NodeState::Inaccessible(_) | NodeState::Undefined(_) => report.failed += 1,
        }
        CallbackProgression::Continue
    })
    .map_err(|e| CleanupError::List {
        domain: domain.to_string(),
        detail: format!("{e:?}"),
    })?;
    Ok(report)
}

/// Whether `file` (a name in [`SHM_DIR`]) belongs to `domain`: `hx_<domain>_` followed by
/// iceoryx2's 40-digit hex hash and `_`, so domain `run1` does not claim `run1_x`'s files.
pub fn belongs_to(file: &str, domain: &str) -> bool {
    let Some(rest) = file.strip_prefix(&format!("hx_{domain}_")) else {
        return false;
    };
    let hash = rest.as_bytes();
    hash.len() > 41 && hash[..40].iter().all(u8::is_ascii_hexdigit) && hash[40] == b'_'
}

/// The files of `domain` in [`SHM_DIR`].
pub fn leftover_files(domain: &str) -> Vec<PathBuf> {
    let Ok(dir) = std::fs::read_dir(SHM_DIR) else {
        return Vec::new();
    };
    let mut files: Vec<PathBuf> = dir
        .filter_map(Result::ok)
        .filter(|e| {
            e.file_name()
                .to_str()
                .is_some_and(|n| belongs_to(n, domain))
        })
        .map(|e| e.path())
        .collect();
    files.sort();
    files
}

/// The end of a run: dead nodes' resources removed, and when no node of the domain is alive,
/// the management segment too. Returns the files that are still there.
pub fn finish_domain(domain: &str) -> Result<(Report, Vec<PathBuf>), CleanupError> {
    let report = remove_dead_nodes(domain)?;
    if report.alive == 0 {
        // Another launcher may race us on an abandoned domain: a vanished file is fine.
        remove_domain_counter(&domain_config(domain)?);
    }
    Ok((report, leftover_files(domain)))
}

/// The default domains of earlier launcher runs (`run<pid>`) whose launcher is no longer
/// running, cleaned like [`finish_domain`]. Returns the domains that were swept.
pub fn sweep_abandoned_runs(own_domain: &str) -> Vec<String> {
    let Ok(dir) = std::fs::read_dir(SHM_DIR) else {
        return Vec::new();
    };
    let mut domains: Vec<String> = dir
        .filter_map(Result::ok)
        .filter_map(|e| e.file_name().to_str().map(str::to_string))
        .filter_map(|n| {
            let digits: String = n
                .strip_prefix("hx_run")?
                .chars()
                .take_while(char::is_ascii_digit)
                .collect();
            let domain = format!("run{digits}");
            (!digits.is_empty() && belongs_to(&n, &domain)).then_some(domain)
        })
        .collect();
    domains.sort();
    domains.dedup();
    domains.retain(|d| d != own_domain && !launcher_alive(&d[3..]));
    for d in &domains {
        let _ = finish_domain(d);
    }
    domains
}

/// Whether the process with that pid is a running hexapod-launch.
fn launcher_alive(pid: &str) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/comm"))
        .map(|c| c.trim().starts_with("hexapod-launch"))
        .unwrap_or(false)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn files_belong_to_exactly_their_domain() {
        let h = "9204dd183d1c4d8e1ff592a30766ffa6765aa8b5";
        let f = format!("hx_run1_{h}_node.0_10_0.global_mgmt");
        assert!(belongs_to(&f, "run1"));
        assert!(!belongs_to(&f, "run"));
        let g = format!("hx_run1_x_{h}_node.0_10_0.global_mgmt");
        assert!(!belongs_to(&g, "run1"), "another domain with a longer name");
        assert!(belongs_to(&g, "run1_x"));
    }

    #[test]
    fn a_domain_without_nodes_reports_nothing_alive() {
        let d = format!("t{}_cleanempty", std::process::id());
        let (report, left) = finish_domain(&d).unwrap();
        assert_eq!(report, Report::default());
        assert!(left.is_empty());
        assert!(remove_dead_nodes("bad domain").is_err());
    }
}
