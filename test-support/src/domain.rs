//! A private iceoryx2 domain per test, and the removal of its files.
//!
//! A process killed by a test (SIGKILL, an abort, a time limit) leaves its node's files behind:
//! iceoryx2 only removes a dead node's resources when another node of the same domain is created
//! or dropped, and a test's domain is never used again. [`TestDomain`] does that last step when
//! it drops: it opens and drops one node in the domain (iceoryx2 then removes the dead nodes'
//! resources, and `hexapod_types::ipc` the domain's node counter), then removes whatever still
//! carries the domain's prefix in /dev/shm and /tmp/iceoryx2.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

use hexapod_types::ipc::{DOMAIN_ENV, Ipc, Svc, domain_config};
use iceoryx2::prelude::*;
use iceoryx2::service::messaging_pattern::MessagingPattern;

/// How every test domain starts: `t` and the test process's pid (`t<pid>-<n>-<tag>`), so that
/// `hx_t<digits>` in /dev/shm after a test run is a test's leftover (scripts/test checks).
pub const TEST_DOMAIN_MARK: &str = "t";

/// iceoryx2's default root folder (node and service files); shared memory is in /dev/shm.
const ICEORYX_ROOT: &str = "/tmp/iceoryx2";
const SHM_DIR: &str = "/dev/shm";

/// iceoryx2's prefix of a domain's files (see `hexapod_types::ipc::domain_config`).
fn prefix_of(domain: &str) -> String {
    format!("hx_{domain}_")
}

/// Whether the file `name` belongs to the domain whose prefix is `prefix`: iceoryx2 follows the
/// prefix with a long hash or id (40 hex digits for services and nodes, about 30 decimal digits
/// for event files and ports, 24 for node monitors) or, for a node's own details file, `node.`;
/// so domain `a` does not take the files of a domain `a_b` or `a_beef`.
fn is_of_domain(name: &str, prefix: &str) -> bool {
    let Some(rest) = name.strip_prefix(prefix) else {
        return false;
    };
    if rest.starts_with("node.") {
        return true;
    }
    let token = rest.split(['_', '.']).next().unwrap_or_default();
    token.len() >= 20 && token.bytes().all(|b| b.is_ascii_hexdigit())
}

/// A domain no other test (or run) uses; its iceoryx2 files are removed when it drops.
///
/// Declare it before the processes that use it, so that they drop (and are stopped) first.
#[derive(Debug)]
pub struct TestDomain {
    name: String,
}

impl TestDomain {
    /// A new domain `t<pid>-<n>-<tag>` (the tag cut to fit iceoryx2's 32 characters; characters
    /// a domain cannot hold become `-`).
    pub fn new(tag: &str) -> Self {
        static NEXT: AtomicU32 = AtomicU32::new(0);
        let n = NEXT.fetch_add(1, Ordering::Relaxed);
        let head = format!("{TEST_DOMAIN_MARK}{}-{n}-", std::process::id());
        let tag: String = tag
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || c == '_' || c == '-' {
                    c
                } else {
                    '-'
                }
            })
            .take(32usize.saturating_sub(head.len()))
            .collect();
        let name = format!("{head}{tag}");
        // Remove leftovers of an earlier process with the same pid (pids are reused).
        remove_domain_files(&name);
        Self { name }
    }

    /// The domain's name (for `--domain` or `HEXAPOD_DOMAIN`).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// A command for `program` in this domain: `HEXAPOD_DOMAIN` set, `NO_COLOR`, stdin closed.
    pub fn command(&self, program: impl AsRef<std::ffi::OsStr>) -> Command {
        let mut cmd = Command::new(program);
        cmd.env(DOMAIN_ENV, &self.name)
            .env("NO_COLOR", "1")
            .stdin(Stdio::null());
        cmd
    }

    /// Whether the publish-subscribe `service` exists in this domain.
    pub fn has_service(&self, service: &str) -> bool {
        let config = domain_config(&self.name).unwrap_or_else(|e| panic!("{e}"));
        let name = ServiceName::new(service).unwrap_or_else(|e| panic!("{service}: {e:?}"));
        Svc::does_exist(&name, &config, MessagingPattern::PublishSubscribe).unwrap_or(false)
    }

    /// Waits until a process has opened the publish-subscribe `service`; panics after `limit`.
    pub fn wait_for_service(&self, service: &str, limit: Duration) {
        let start = Instant::now();
        while !self.has_service(service) {
            assert!(
                start.elapsed() < limit,
                "service `{service}` did not appear in domain `{}` within {limit:?}",
                self.name
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// The domain's files now in /dev/shm and under /tmp/iceoryx2.
    pub fn files(&self) -> Vec<PathBuf> {
        domain_files(&self.name)
    }
}

/// A test domain stands wherever a domain name does (`--domain`, `format!`).
impl std::ops::Deref for TestDomain {
    type Target = str;
    fn deref(&self) -> &str {
        &self.name
    }
}

impl std::fmt::Display for TestDomain {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.name)
    }
}

impl Drop for TestDomain {
    fn drop(&mut self) {
        remove_domain_files(&self.name);
    }
}

fn walk(dir: &Path, prefix: &str, found: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let path = e.path();
        if e.file_type().is_ok_and(|t| t.is_dir()) {
            walk(&path, prefix, found);
        } else if is_of_domain(&e.file_name().to_string_lossy(), prefix) {
            found.push(path);
        }
    }
}

/// The files of `domain` in /dev/shm and under /tmp/iceoryx2: all named with the domain's
/// prefix `hx_<domain>_` (node folders under /tmp/iceoryx2/nodes are named by node id, their
/// files by prefix).
pub fn domain_files(domain: &str) -> Vec<PathBuf> {
    let prefix = prefix_of(domain);
    let mut found = Vec::new();
    walk(Path::new(SHM_DIR), &prefix, &mut found);
    walk(Path::new(ICEORYX_ROOT), &prefix, &mut found);
    found
}

/// Removes everything `domain` left: first the iceoryx2 way (a node created and dropped in the
/// domain removes the dead nodes' resources and the domain's counter), then every file that still
/// carries the domain's prefix, and the node folders that leaves empty. Returns the files the
/// second step had to remove (those of nodes still alive, or of a broken node).
///
/// Only for a test's own domain, once its processes are stopped: a file removed under a living
/// process breaks it.
pub fn remove_domain_files(domain: &str) -> Vec<PathBuf> {
    if domain_files(domain).is_empty() {
        return Vec::new();
    }
    if let Ok(ipc) = Ipc::open("test-cleanup", domain) {
        drop(ipc);
    }
    let left = domain_files(domain);
    for f in &left {
        let _ = std::fs::remove_file(f);
        if let Some(dir) = f.parent()
            && dir.parent() == Some(Path::new(ICEORYX_ROOT).join("nodes").as_path())
        {
            // Fails (and is meant to) while the folder still holds another domain's files.
            let _ = std::fs::remove_dir(dir);
        }
    }
    left
}

#[cfg(test)]
mod tests {
    use super::{is_of_domain, prefix_of};

    #[test]
    fn a_domain_takes_its_own_files_and_not_those_of_a_longer_name() {
        let a = prefix_of("a");
        for own in [
            "hx_a_0354a209029e7d094a819e2d4030ea331e6caaf0_237684839435472318318023542522.data",
            "hx_a_9204dd183d1c4d8e1ff592a30766ffa6765aa8b5_node.0_10_0.global_mgmt",
            "hx_a_158456676921196436058546374394.event",
            "hx_a_1e452ba8ed1a8bff137b45f71c9be83a209343d1.service",
            "hx_a_node.details",
            "hx_a_225365730184742880416695.node_monitor_owner_lock",
        ] {
            assert!(is_of_domain(own, &a), "{own}");
        }
        for other in [
            "hx_a_b_0354a209029e7d094a819e2d4030ea331e6caaf0_2376848394354723183.data",
            "hx_a_beef_158456676921196436058546374394.event",
            "hx_ab_1e452ba8ed1a8bff137b45f71c9be83a209343d1.service",
            "hx_a_node_node.details",
            "hx_a_node_9204dd183d1c4d8e1ff592a30766ffa6765aa8b5_node.0_10_0.global_mgmt",
            "hx_a_",
            "iox2_a_1e452ba8ed1a8bff137b45f71c9be83a209343d1.service",
        ] {
            assert!(!is_of_domain(other, &a), "{other}");
        }
    }
}
