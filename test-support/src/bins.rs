//! Finding the workspace's binaries from a test or a tool without building anything.
//!
//! Cargo gives an integration test `CARGO_BIN_EXE_<name>` only for the binaries of its own
//! package (and builds them first). A test of another package (the workspace `tests/` crate
//! runs the whole set) finds them where cargo put them: the folder of the running executable,
//! or its parent when the executable is a test in `deps/`. They are built by
//! `cargo build --workspace --bins` (scripts/test does that before `cargo test`); a missing one
//! is an error that says so, never a nested `cargo build` from inside a test.

use std::path::{Path, PathBuf};

/// A binary that is not where cargo would have put it.
#[derive(Debug, thiserror::Error)]
pub enum MissingBinary {
    /// The running executable's path is unknown.
    #[error("cannot find the running executable: {0}")]
    NoExe(#[source] std::io::Error),
    /// The binary has not been built (for this profile and target).
    #[error(
        "`{name}` is not built ({path}): run `cargo build --workspace --bins` first \
         (scripts/test does), with the same profile and target as the tests"
    )]
    NotBuilt {
        /// The binary's name.
        name: String,
        /// Where it was looked for.
        path: PathBuf,
    },
}

/// The folder of the workspace's binaries for the running build (`target/<profile>`, or
/// `target/<triple>/<profile>`): the running executable's folder, its parent for a test in `deps/`
/// or an example in `examples/`.
pub fn binary_dir() -> Result<PathBuf, MissingBinary> {
    let exe = std::env::current_exe().map_err(MissingBinary::NoExe)?;
    let dir = exe.parent().unwrap_or(Path::new(".")).to_path_buf();
    Ok(match dir.file_name().and_then(|n| n.to_str()) {
        Some("deps" | "examples") => dir.parent().map_or(dir.clone(), Path::to_path_buf),
        _ => dir,
    })
}

/// The workspace binary `name`: `CARGO_BIN_EXE_<name>` when cargo set it in the environment,
/// else in [`binary_dir`].
pub fn find_bin(name: &str) -> Result<PathBuf, MissingBinary> {
    if let Some(p) = std::env::var_os(format!("CARGO_BIN_EXE_{name}")) {
        return Ok(PathBuf::from(p));
    }
    let path = binary_dir()?.join(name);
    if path.is_file() {
        Ok(path)
    } else {
        Err(MissingBinary::NotBuilt {
            name: name.to_string(),
            path,
        })
    }
}

/// Like [`find_bin`], panicking with the instructions when the binary is missing (for tests).
/// A test of the binary's own package should prefer `env!("CARGO_BIN_EXE_<name>")`, which
/// cargo guarantees is built and fresh.
pub fn bin(name: &str) -> PathBuf {
    find_bin(name).unwrap_or_else(|e| panic!("{e}"))
}

/// The example `name` of a workspace package (`<binary_dir>/examples/<name>`), which
/// `cargo test -p <package>` builds along with the package's tests. Panics with the command that
/// builds it when missing.
pub fn example(name: &str) -> PathBuf {
    let path = binary_dir()
        .unwrap_or_else(|e| panic!("{e}"))
        .join("examples")
        .join(name);
    assert!(
        path.is_file(),
        "example `{name}` is not built ({}): `cargo test -p <its package>` builds it, one \
         narrowed with --test does not; run `cargo build --example {name}` first",
        path.display()
    );
    path
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_binary_says_how_to_build_it() {
        let e = find_bin("hexapod-no-such-binary").expect_err("not built");
        let text = e.to_string();
        assert!(text.contains("hexapod-no-such-binary"), "{text}");
        assert!(text.contains("cargo build --workspace --bins"), "{text}");
    }

    #[test]
    fn the_binary_folder_is_above_deps() {
        // A unit test runs from target/<profile>/deps.
        let dir = binary_dir().expect("dir");
        assert!(dir.join("deps").is_dir(), "{}", dir.display());
    }
}
