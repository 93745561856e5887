//! The workspace's shape (issue 12, "Shown by"): no process crate has another process crate as a
//! normal dependency. The plant and the controller would otherwise share their kinematics and IMU
//! fusion, so a sign or convention error there could not show up in the simulation; what they
//! share lives in the libraries below them (shared-types, the protocol codec).
//!
//! Read from `cargo metadata`, so a dependency added to any Cargo.toml is seen, whatever the code
//! uses of it. Dev-dependencies are allowed: a test may check one process against another.

// Test helpers: a failed step is a failed test.
#![allow(clippy::expect_used)]

use std::process::Command;

/// The process crates: every package under processes/, the sim-plant and the launcher.
const PROCESS_CRATES: [&str; 11] = [
    "hexapod-ik",
    "hexapod-gait",
    "hexapod-remote",
    "hexapod-imu",
    "hexapod-servo-bus",
    "hexapod-recorder",
    "hexapod-sim-plant",
    "hexapod-launch",
    "hexapod-top",
    "hexapod-live",
    "hexapod-link",
];

fn metadata() -> serde_json::Value {
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("workspace root");
    let out = Command::new(cargo)
        .current_dir(root)
        .args([
            "metadata",
            "--format-version",
            "1",
            "--no-deps",
            "--offline",
        ])
        .output()
        .expect("run cargo metadata");
    assert!(
        out.status.success(),
        "cargo metadata failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("cargo metadata prints JSON")
}

/// `(package, dependency, kind)` for every normal or build dependency of a process crate on
/// another process crate.
fn process_to_process(meta: &serde_json::Value) -> Vec<(String, String, String)> {
    let mut found = Vec::new();
    for pkg in meta["packages"].as_array().expect("packages") {
        let name = pkg["name"].as_str().unwrap_or_default();
        if !PROCESS_CRATES.contains(&name) {
            continue;
        }
        for dep in pkg["dependencies"].as_array().expect("dependencies") {
            let dep_name = dep["name"].as_str().unwrap_or_default();
            // `kind` is null for a normal dependency, "dev" or "build" otherwise.
            let kind = dep["kind"].as_str().unwrap_or("normal");
            if kind != "dev" && PROCESS_CRATES.contains(&dep_name) && dep_name != name {
                found.push((name.to_string(), dep_name.to_string(), kind.to_string()));
            }
        }
    }
    found
}

#[test]
fn every_process_crate_is_in_the_workspace() {
    // Guards the list above: a renamed crate would make the rule below pass vacuously.
    let meta = metadata();
    let names: Vec<&str> = meta["packages"]
        .as_array()
        .expect("packages")
        .iter()
        .filter_map(|p| p["name"].as_str())
        .collect();
    for c in PROCESS_CRATES {
        assert!(
            names.contains(&c),
            "{c} is not a workspace package: {names:?}"
        );
    }
    // and the other way: a new crate under processes/ is in the list (else the rule below would
    // not see it)
    for p in meta["packages"].as_array().expect("packages") {
        let (name, manifest) = (p["name"].as_str(), p["manifest_path"].as_str());
        if let (Some(name), Some(manifest)) = (name, manifest)
            && manifest.contains("/processes/")
        {
            assert!(
                PROCESS_CRATES.contains(&name),
                "{name} ({manifest}) is a process crate missing from PROCESS_CRATES"
            );
        }
    }
}

#[test]
fn no_process_crate_depends_on_another() {
    let found = process_to_process(&metadata());
    let list: Vec<String> = found
        .iter()
        .map(|(p, d, k)| format!("{p} -> {d} ({k})"))
        .collect();
    assert!(
        found.is_empty(),
        "process crates depend on other process crates; move what they share into a library \
         below them (shared-types, the codec) or make it a dev-dependency:\n  {}",
        list.join("\n  ")
    );
}

#[test]
fn the_rule_sees_a_normal_dependency_and_ignores_a_dev_one() {
    let meta = serde_json::json!({ "packages": [
        { "name": "hexapod-sim-plant", "dependencies": [
            { "name": "hexapod-ik", "kind": null },
            { "name": "hexapod-servo-bus", "kind": "dev" },
            { "name": "hexapod-types", "kind": null },
        ]},
        { "name": "hexapod-tests", "dependencies": [{ "name": "hexapod-gait", "kind": null }] },
    ]});
    assert_eq!(
        process_to_process(&meta),
        vec![(
            "hexapod-sim-plant".to_string(),
            "hexapod-ik".to_string(),
            "normal".to_string()
        )]
    );
}
