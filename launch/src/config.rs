//! The launch file format (TOML) and its resolution into a [`Plan`]: includes merged, command-line
//! overrides applied, values checked, variables expanded, commands found.
//!
//! Every table refuses unknown keys (`deny_unknown_fields`), and every later check names the key it
//! refuses (`process.gait.stop_signal`), so a typo never turns into a silent default.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

use nix::sys::signal::Signal;
use serde::Deserialize;

use crate::vars::{self, Vars, split_words, valid_name};

/// Variables the launcher defines itself; files and `--var` cannot redefine them.
pub const BUILTIN_VARS: [&str; 4] = ["domain", "run_dir", "run_id", "launch_dir"];

/// One launch file as written.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LaunchFile {
    /// A line for `--dry-run` and the start banner.
    #[serde(default)]
    pub description: Option<String>,
    /// Other launch files (relative to this file), merged before this one.
    #[serde(default)]
    pub include: Vec<String>,
    /// Run after the set has stopped, its output printed: command and arguments.
    #[serde(default)]
    pub summary: Option<Vec<String>>,
    /// Folders the launcher creates before starting anything (e.g. the robot's log folder).
    #[serde(default)]
    pub make_dirs: Vec<String>,
    /// Variables with their defaults; this file's values win over included ones.
    #[serde(default)]
    pub vars: BTreeMap<String, String>,
    /// The processes, in start order.
    #[serde(default, rename = "process")]
    pub processes: Vec<ProcessEntry>,
}

/// When a started process counts as ready, so the next one may start.
#[derive(Debug, Clone, PartialEq, Deserialize, Default)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub enum Ready {
    /// As soon as it has been started: `ready = "started"`.
    #[default]
    Started,
    /// Once an iceoryx2 publish-subscribe service of that name exists in the domain:
    /// `ready = { service = "hexapod/ik/joints" }`.
    Service(String),
    /// Once a file exists: `ready = { file = "${run_dir}/servos.pty" }`.
    File(String),
    /// After a fixed delay in seconds: `ready = { delay = 0.5 }`.
    Delay(f64),
}

/// Whether a process that has exited is started again.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum RestartPolicy {
    /// Never.
    #[default]
    Never,
    /// When it exited non-zero or was killed by a signal.
    OnFailure,
    /// Whenever it exited (a process that `ends_set` and exits 0 still ends the set).
    Always,
}

impl std::fmt::Display for RestartPolicy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            RestartPolicy::Never => "never",
            RestartPolicy::OnFailure => "on-failure",
            RestartPolicy::Always => "always",
        })
    }
}

/// One process of a launch file as written.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProcessEntry {
    /// Unique in the set; prefixes its output lines and names its log file.
    pub name: String,
    /// A binary name (looked up next to the launcher, then on PATH) or a path.
    pub command: String,
    /// Arguments.
    #[serde(default)]
    pub args: Vec<String>,
    /// Extra environment variables (the launcher's own environment is inherited).
    #[serde(default)]
    pub env: BTreeMap<String, String>,
    /// Readiness before the next process starts (default: started).
    #[serde(default)]
    pub ready: Ready,
    /// How long to wait for readiness before going on with a warning (default 10 s).
    #[serde(default)]
    pub ready_timeout_s: Option<f64>,
    /// Restart policy (default never).
    #[serde(default)]
    pub restart: RestartPolicy,
    /// Restarts allowed over the run (default 3).
    #[serde(default)]
    pub max_restarts: Option<u32>,
    /// Delay before the first restart; doubles with each further one, up to 10 s (default 0.5 s).
    #[serde(default)]
    pub backoff_s: Option<f64>,
    /// Signal that asks it to stop (default SIGTERM).
    #[serde(default)]
    pub stop_signal: Option<String>,
    /// Time between the stop signal and SIGKILL (default 5 s).
    #[serde(default)]
    pub stop_timeout_s: Option<f64>,
    /// When it fails for good, the set stops and the launcher exits non-zero (default false).
    #[serde(default)]
    pub required: bool,
    /// When it exits successfully, the set stops in order (default false).
    #[serde(default)]
    pub ends_set: bool,
    /// Owns the terminal: stdin, the foreground (so keys and Ctrl-C reach it) and, when the
    /// launcher's stdout is a terminal, its own unprefixed output (keyboard teleop); nothing else
    /// is written on the terminal while it runs ([`crate::console`]). Default false.
    #[serde(default)]
    pub terminal: bool,
}

/// What can go wrong between a file name and a [`Plan`].
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file cannot be read.
    // The OS error is the source, which `{:#}` prints after the message.
    #[error("cannot read launch file {path}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// Not valid TOML, or a key or value the format does not have (the message names it).
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The parser's message, with the line and the key.
        message: String,
    },
    /// A file includes itself, directly or not.
    #[error("include cycle: {0}")]
    IncludeCycle(String),
    /// Two processes with one name.
    #[error("process name `{name}` is defined twice ({first} and {second})")]
    DuplicateName {
        /// The name.
        name: String,
        /// The file of the first definition.
        first: PathBuf,
        /// The file of the second one.
        second: PathBuf,
    },
    /// A value that is out of range or malformed; `key` says where.
    #[error("`{key}`: {reason}")]
    BadValue {
        /// Where, e.g. `process.gait.stop_signal`.
        key: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A command-line option names a process the set does not have.
    #[error("{option}: no process named `{name}` in the set (processes: {known})")]
    UnknownProcess {
        /// The option, e.g. `--replace`.
        option: String,
        /// The name given.
        name: String,
        /// The names that exist.
        known: String,
    },
    /// A malformed command-line override.
    #[error("{option} `{arg}`: {reason}")]
    BadOverride {
        /// The option.
        option: String,
        /// Its argument.
        arg: String,
        /// What is wrong.
        reason: String,
    },
    /// A variable could not be expanded; `key` says where.
    #[error("`{key}`")]
    Var {
        /// Where the string came from.
        key: String,
        /// Why.
        source: vars::VarError,
    },
    /// The command of a process was found neither next to the launcher nor on PATH.
    #[error(
        "process `{process}`: command `{command}` not found next to {beside} or on PATH \
         (build the workspace's binaries with `cargo build --workspace --bins`, or give a path)"
    )]
    CommandNotFound {
        /// The process.
        process: String,
        /// The command.
        command: String,
        /// The launcher's own directory.
        beside: String,
    },
    /// Nothing left to start.
    #[error("no process to start (check --only / --disable)")]
    Empty,
}

fn bad(key: impl Into<String>, reason: impl Into<String>) -> ConfigError {
    ConfigError::BadValue {
        key: key.into(),
        reason: reason.into(),
    }
}

/// A launch file with its includes merged; each process remembers the file that defined it.
#[derive(Debug, Clone, Default)]
pub struct Merged {
    /// The description of the top file.
    pub description: Option<String>,
    /// The summary command of the last file that defined one.
    pub summary: Option<Vec<String>>,
    /// Folders to create, from every file.
    pub make_dirs: Vec<String>,
    /// Variables, later files winning.
    pub vars: BTreeMap<String, String>,
    /// Processes in start order with their file.
    pub processes: Vec<(ProcessEntry, PathBuf)>,
}

/// Parses one launch file's text (no includes followed).
pub fn parse_file(text: &str, path: &Path) -> Result<LaunchFile, ConfigError> {
    toml::from_str(text).map_err(|e| ConfigError::Parse {
        path: path.to_path_buf(),
        message: e.to_string().trim_end().to_string(),
    })
}

/// Loads `path` and, recursively, its includes.
pub fn load(path: &Path) -> Result<Merged, ConfigError> {
    let mut merged = Merged::default();
    let mut stack = Vec::new();
    load_into(path, &mut merged, &mut stack)?;
    Ok(merged)
}

fn load_into(
    path: &Path,
    merged: &mut Merged,
    stack: &mut Vec<PathBuf>,
) -> Result<(), ConfigError> {
    let canonical = path.canonicalize().map_err(|source| ConfigError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    if stack.contains(&canonical) {
        let chain: Vec<String> = stack
            .iter()
            .chain(std::iter::once(&canonical))
            .map(|p| p.display().to_string())
            .collect();
        return Err(ConfigError::IncludeCycle(chain.join(" -> ")));
    }
    let text = std::fs::read_to_string(&canonical).map_err(|source| ConfigError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let file = parse_file(&text, path)?;
    stack.push(canonical);
    let dir = path.parent().unwrap_or(Path::new("."));
    for inc in &file.include {
        load_into(&dir.join(inc), merged, stack)?;
    }
    stack.pop();
    if stack.is_empty() {
        merged.description = file.description.clone();
    }
    if file.summary.is_some() {
        merged.summary = file.summary.clone();
    }
    merged.make_dirs.extend(file.make_dirs.iter().cloned());
    for (k, v) in &file.vars {
        if !valid_name(k) {
            return Err(bad(format!("vars.{k}"), "bad variable name"));
        }
        if BUILTIN_VARS.contains(&k.as_str()) {
            return Err(bad(
                format!("vars.{k}"),
                "is set by the launcher and cannot be redefined",
            ));
        }
        merged.vars.insert(k.clone(), v.clone());
    }
    for p in file.processes {
        if let Some((_, first)) = merged.processes.iter().find(|(q, _)| q.name == p.name) {
            return Err(ConfigError::DuplicateName {
                name: p.name.clone(),
                first: first.clone(),
                second: path.to_path_buf(),
            });
        }
        merged.processes.push((p, path.to_path_buf()));
    }
    Ok(())
}

/// Changes to the set asked for on the command line.
#[derive(Debug, Clone, Default)]
pub struct Overrides {
    /// `--replace NAME=COMMAND LINE`.
    pub replace: Vec<String>,
    /// `--disable NAME`.
    pub disable: Vec<String>,
    /// `--only A,B`.
    pub only: Vec<String>,
    /// `--set NAME.KEY=VALUE`.
    pub set: Vec<String>,
    /// `--var K=V`.
    pub vars: Vec<String>,
}

fn known_names(m: &Merged) -> String {
    let names: Vec<&str> = m.processes.iter().map(|(p, _)| p.name.as_str()).collect();
    names.join(", ")
}

fn find_mut<'a>(
    m: &'a mut Merged,
    name: &str,
    option: &str,
) -> Result<&'a mut ProcessEntry, ConfigError> {
    let known = known_names(m);
    m.processes
        .iter_mut()
        .map(|(p, _)| p)
        .find(|p| p.name == name)
        .ok_or_else(|| ConfigError::UnknownProcess {
            option: option.to_string(),
            name: name.to_string(),
            known,
        })
}

fn split_pair<'a>(option: &str, arg: &'a str) -> Result<(&'a str, &'a str), ConfigError> {
    arg.split_once('=').ok_or_else(|| ConfigError::BadOverride {
        option: option.to_string(),
        arg: arg.to_string(),
        reason: "expected KEY=VALUE".into(),
    })
}

impl Overrides {
    /// Applies the overrides to a merged file (before validation, so they are checked too).
    pub fn apply(&self, m: &mut Merged) -> Result<(), ConfigError> {
        for arg in &self.vars {
            let (k, v) = split_pair("--var", arg)?;
            if !valid_name(k) || BUILTIN_VARS.contains(&k) {
                return Err(ConfigError::BadOverride {
                    option: "--var".into(),
                    arg: arg.clone(),
                    reason: format!(
                        "`{k}` cannot be set (built-in variables: {}; use --domain for the domain)",
                        BUILTIN_VARS.join(", ")
                    ),
                });
            }
            m.vars.insert(k.to_string(), v.to_string());
        }
        for arg in &self.replace {
            let (name, line) = split_pair("--replace", arg)?;
            let words = split_words(line).map_err(|e| ConfigError::BadOverride {
                option: "--replace".into(),
                arg: arg.clone(),
                reason: e.to_string(),
            })?;
            let Some((command, args)) = words.split_first() else {
                return Err(ConfigError::BadOverride {
                    option: "--replace".into(),
                    arg: arg.clone(),
                    reason: "empty command".into(),
                });
            };
            let p = find_mut(m, name, "--replace")?;
            p.command = command.clone();
            p.args = args.to_vec();
        }
        for arg in &self.set {
            let (path, value) = split_pair("--set", arg)?;
            let Some((name, key)) = path.split_once('.') else {
                return Err(ConfigError::BadOverride {
                    option: "--set".into(),
                    arg: arg.clone(),
                    reason: "expected NAME.KEY=VALUE".into(),
                });
            };
            let p = find_mut(m, name, "--set")?;
            set_key(p, key, value).map_err(|reason| ConfigError::BadOverride {
                option: "--set".into(),
                arg: arg.clone(),
                reason,
            })?;
        }
        for name in &self.disable {
            find_mut(m, name, "--disable")?;
            m.processes.retain(|(p, _)| &p.name != name);
        }
        if !self.only.is_empty() {
            for name in &self.only {
                find_mut(m, name, "--only")?;
            }
            m.processes.retain(|(p, _)| self.only.contains(&p.name));
        }
        Ok(())
    }
}

fn set_key(p: &mut ProcessEntry, key: &str, value: &str) -> Result<(), String> {
    fn num<T: std::str::FromStr>(v: &str) -> Result<T, String> {
        v.parse().map_err(|_| format!("`{v}` is not a number"))
    }
    fn flag(v: &str) -> Result<bool, String> {
        v.parse().map_err(|_| format!("`{v}` is not true or false"))
    }
    if let Some(var) = key.strip_prefix("env.") {
        p.env.insert(var.to_string(), value.to_string());
        return Ok(());
    }
    match key {
        "command" => p.command = value.to_string(),
        "args" => p.args = split_words(value).map_err(|e| e.to_string())?,
        "restart" => {
            p.restart = match value {
                "never" => RestartPolicy::Never,
                "on-failure" => RestartPolicy::OnFailure,
                "always" => RestartPolicy::Always,
                _ => return Err(format!("`{value}` is not never, on-failure or always")),
            }
        }
        "max_restarts" => p.max_restarts = Some(num(value)?),
        "backoff_s" => p.backoff_s = Some(num(value)?),
        "stop_signal" => p.stop_signal = Some(value.to_string()),
        "stop_timeout_s" => p.stop_timeout_s = Some(num(value)?),
        "ready_timeout_s" => p.ready_timeout_s = Some(num(value)?),
        "required" => p.required = flag(value)?,
        "ends_set" => p.ends_set = flag(value)?,
        "terminal" => p.terminal = flag(value)?,
        _ => {
            return Err(format!(
                "unknown key `{key}` (known: command, args, env.NAME, restart, max_restarts, \
                 backoff_s, stop_signal, stop_timeout_s, ready_timeout_s, required, ends_set, terminal)"
            ));
        }
    }
    Ok(())
}

/// Readiness, resolved.
#[derive(Debug, Clone, PartialEq)]
pub enum Readiness {
    /// Ready when started.
    Started,
    /// Ready once the service exists in the domain.
    Service(String),
    /// Ready once the file exists.
    File(PathBuf),
    /// Ready after the delay.
    Delay(Duration),
}

/// One process, ready to start.
#[derive(Debug, Clone)]
pub struct ProcessPlan {
    /// Its name.
    pub name: String,
    /// The executable (as written when not found, see `found`).
    pub program: PathBuf,
    /// Whether the executable was found (always true unless resolved leniently).
    pub found: bool,
    /// The command as written (for messages).
    pub command: String,
    /// Arguments, expanded.
    pub args: Vec<String>,
    /// Extra environment, expanded.
    pub env: BTreeMap<String, String>,
    /// Readiness.
    pub ready: Readiness,
    /// How long to wait for readiness.
    pub ready_timeout: Duration,
    /// Restart policy.
    pub restart: RestartPolicy,
    /// Restarts allowed.
    pub max_restarts: u32,
    /// First restart delay.
    pub backoff: Duration,
    /// Stop signal.
    pub stop_signal: Signal,
    /// Time before SIGKILL.
    pub stop_timeout: Duration,
    /// Whether its final failure fails the set.
    pub required: bool,
    /// Whether its success ends the set.
    pub ends_set: bool,
    /// Whether it gets the terminal.
    pub terminal: bool,
}

/// The resolved process set.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The top file's description.
    pub description: Option<String>,
    /// The processes in start order.
    pub processes: Vec<ProcessPlan>,
    /// The summary command, expanded (program found when possible).
    pub summary: Option<Vec<String>>,
    /// Folders to create before starting, expanded.
    pub make_dirs: Vec<PathBuf>,
    /// The variables in effect (built-ins included).
    pub vars: Vars,
}

/// Where commands are looked up.
#[derive(Debug, Clone)]
pub struct Lookup {
    /// The launcher's own directory (searched first).
    pub beside: Option<PathBuf>,
    /// The PATH directories.
    pub path: Vec<PathBuf>,
}

impl Lookup {
    /// Next to the running executable, then the `PATH` of the environment.
    pub fn from_env() -> Self {
        let beside = std::env::current_exe()
            .ok()
            .and_then(|p| p.parent().map(Path::to_path_buf));
        let path = std::env::var_os("PATH")
            .map(|p| std::env::split_paths(&p).collect())
            .unwrap_or_default();
        Self { beside, path }
    }

    /// Finds `command`: a path (with `/`) as it is, else the first executable file of that name.
    pub fn find(&self, command: &str) -> Option<PathBuf> {
        if command.contains('/') {
            let p = PathBuf::from(command);
            return is_executable(&p).then_some(p);
        }
        self.beside
            .iter()
            .chain(self.path.iter())
            .map(|d| d.join(command))
            .find(|p| is_executable(p))
    }
}

fn is_executable(p: &Path) -> bool {
    use std::os::unix::fs::PermissionsExt;
    std::fs::metadata(p)
        .map(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
        .unwrap_or(false)
}

fn seconds(key: String, v: Option<f64>, default: f64, max: f64) -> Result<Duration, ConfigError> {
    let s = v.unwrap_or(default);
    if !s.is_finite() || s < 0.0 || s > max {
        return Err(bad(key, format!("{s} is not a time between 0 and {max} s")));
    }
    Ok(Duration::from_secs_f64(s))
}

/// Parses a signal name: `SIGTERM`, `TERM`, `sigint` or a number.
pub fn parse_signal(s: &str) -> Option<Signal> {
    if let Ok(n) = s.parse::<i32>() {
        return Signal::try_from(n).ok();
    }
    let upper = s.to_ascii_uppercase();
    let full = if upper.starts_with("SIG") {
        upper
    } else {
        format!("SIG{upper}")
    };
    full.parse().ok()
}

/// Checks a merged (and overridden) file, expands its variables and finds its commands.
/// `builtins` are `domain`, `run_dir`, `run_id`, `launch_dir`. `lenient` lets commands that
/// are not found through (for `--dry-run`, which shows them).
pub fn resolve(
    merged: Merged,
    builtins: &[(&str, String)],
    lookup: &Lookup,
    lenient: bool,
) -> Result<Plan, ConfigError> {
    let mut vars = Vars::default();
    for (k, v) in &merged.vars {
        vars.set(k, v);
    }
    for (k, v) in builtins {
        vars.set(k, v);
    }
    let expand = |key: String, s: &str| -> Result<String, ConfigError> {
        vars.expand(s)
            .map_err(|source| ConfigError::Var { key, source })
    };
    if merged.processes.is_empty() {
        return Err(ConfigError::Empty);
    }
    let mut processes = Vec::with_capacity(merged.processes.len());
    for (p, _file) in &merged.processes {
        let name = &p.name;
        let valid = !name.is_empty()
            && name.len() <= 32
            && name
                .bytes()
                .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-');
        if !valid {
            return Err(bad(
                format!("process.name `{name}`"),
                "use 1 to 32 letters, digits, `-` or `_`",
            ));
        }
        let key = |k: &str| format!("process.{name}.{k}");
        let command = expand(key("command"), &p.command)?;
        if command.trim().is_empty() {
            return Err(bad(key("command"), "is empty"));
        }
        let found = lookup.find(&command);
        if found.is_none() && !lenient {
            return Err(ConfigError::CommandNotFound {
                process: name.clone(),
                command: command.clone(),
                beside: lookup
                    .beside
                    .as_ref()
                    .map_or("(unknown)".into(), |b| b.display().to_string()),
            });
        }
        let program = found.clone().unwrap_or_else(|| PathBuf::from(&command));
        let args = p
            .args
            .iter()
            .enumerate()
            .map(|(i, a)| expand(key(&format!("args[{i}]")), a))
            .collect::<Result<Vec<_>, _>>()?;
        let env = p
            .env
            .iter()
            .map(|(k, v)| Ok((k.clone(), expand(key(&format!("env.{k}")), v)?)))
            .collect::<Result<BTreeMap<_, _>, ConfigError>>()?;
        let ready = match &p.ready {
            Ready::Started => Readiness::Started,
            Ready::Service(s) => {
                let s = expand(key("ready.service"), s)?;
                if s.is_empty() {
                    return Err(bad(key("ready.service"), "is empty"));
                }
                Readiness::Service(s)
            }
            Ready::File(f) => Readiness::File(PathBuf::from(expand(key("ready.file"), f)?)),
            Ready::Delay(d) => Readiness::Delay(seconds(key("ready.delay"), Some(*d), 0.0, 600.0)?),
        };
        let stop_signal_text = p.stop_signal.clone().unwrap_or_else(|| "SIGTERM".into());
        let stop_signal = parse_signal(&stop_signal_text).ok_or_else(|| {
            bad(
                key("stop_signal"),
                format!("`{stop_signal_text}` is not a signal (e.g. SIGTERM, SIGINT)"),
            )
        })?;
        if matches!(stop_signal, Signal::SIGKILL | Signal::SIGSTOP) {
            return Err(bad(
                key("stop_signal"),
                "must be a signal the process can handle; SIGKILL follows after stop_timeout_s",
            ));
        }
        let max_restarts = p.max_restarts.unwrap_or(3);
        if max_restarts > 1000 {
            return Err(bad(key("max_restarts"), "at most 1000"));
        }
        processes.push(ProcessPlan {
            name: name.clone(),
            program,
            found: found.is_some(),
            command,
            args,
            env,
            ready,
            ready_timeout: seconds(key("ready_timeout_s"), p.ready_timeout_s, 10.0, 3600.0)?,
            restart: p.restart,
            max_restarts,
            backoff: seconds(key("backoff_s"), p.backoff_s, 0.5, 600.0)?,
            stop_signal,
            stop_timeout: seconds(key("stop_timeout_s"), p.stop_timeout_s, 5.0, 600.0)?,
            required: p.required,
            ends_set: p.ends_set,
            terminal: p.terminal,
        });
    }
    if processes.iter().filter(|p| p.terminal).count() > 1 {
        return Err(bad(
            "process.*.terminal",
            "only one process can have the terminal",
        ));
    }
    let summary = match &merged.summary {
        None => None,
        Some(words) if words.is_empty() => None,
        Some(words) => Some(
            words
                .iter()
                .enumerate()
                .map(|(i, w)| expand(format!("summary[{i}]"), w))
                .collect::<Result<Vec<_>, _>>()?,
        ),
    };
    let make_dirs = merged
        .make_dirs
        .iter()
        .enumerate()
        .map(|(i, d)| expand(format!("make_dirs[{i}]"), d).map(PathBuf::from))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Plan {
        description: merged.description,
        processes,
        summary,
        make_dirs,
        vars,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lookup() -> Lookup {
        Lookup {
            beside: None,
            path: vec![PathBuf::from("/bin"), PathBuf::from("/usr/bin")],
        }
    }

    fn merged(text: &str) -> Merged {
        let f = parse_file(text, Path::new("t.toml")).unwrap();
        let mut m = Merged {
            vars: f.vars.clone(),
            summary: f.summary.clone(),
            make_dirs: f.make_dirs.clone(),
            ..Merged::default()
        };
        for p in f.processes {
            m.processes.push((p, PathBuf::from("t.toml")));
        }
        m
    }

    const SET: &str = r#"
        summary = ["echo", "${run_dir}/run.mcap"]
        make_dirs = ["${run_dir}/sub"]
        [vars]
        port = "/dev/ttyS1"
        [[process]]
        name = "a"
        command = "sh"
        args = ["-c", "echo ${port} ${baud:-115200}"]
        ready = { delay = 0.25 }
        restart = "on-failure"
        [[process]]
        name = "b"
        command = "true"
        ready = { service = "hexapod/x" }
        stop_signal = "INT"
    "#;

    fn builtins() -> Vec<(&'static str, String)> {
        vec![("domain", "d1".into()), ("run_dir", "/tmp/r".into())]
    }

    #[test]
    fn resolves_variables_defaults_and_policies() {
        let plan = resolve(merged(SET), &builtins(), &lookup(), false).unwrap();
        let a = &plan.processes[0];
        assert_eq!(a.args, ["-c", "echo /dev/ttyS1 115200"]);
        assert_eq!(a.ready, Readiness::Delay(Duration::from_millis(250)));
        assert_eq!(a.restart, RestartPolicy::OnFailure);
        assert_eq!(a.stop_signal, Signal::SIGTERM);
        assert_eq!(plan.processes[1].stop_signal, Signal::SIGINT);
        assert_eq!(
            plan.processes[1].ready,
            Readiness::Service("hexapod/x".into())
        );
        assert_eq!(plan.summary.unwrap(), ["echo", "/tmp/r/run.mcap"]);
        assert_eq!(plan.make_dirs, [PathBuf::from("/tmp/r/sub")]);
    }

    #[test]
    fn overrides_replace_set_disable_and_var() {
        let mut m = merged(SET);
        Overrides {
            replace: vec!["b=echo 'hello there'".into()],
            set: vec!["a.args=-c 'exit 3'".into(), "a.env.RUST_LOG=debug".into()],
            vars: vec!["port=/dev/null".into()],
            ..Overrides::default()
        }
        .apply(&mut m)
        .unwrap();
        let plan = resolve(m, &builtins(), &lookup(), false).unwrap();
        assert_eq!(plan.processes[0].args, ["-c", "exit 3"]);
        assert_eq!(plan.processes[0].env["RUST_LOG"], "debug");
        assert_eq!(plan.processes[1].command, "echo");
        assert_eq!(plan.processes[1].args, ["hello there"]);
        assert_eq!(plan.vars.expand("${port}").unwrap(), "/dev/null");

        let mut m = merged(SET);
        Overrides {
            disable: vec!["a".into()],
            ..Overrides::default()
        }
        .apply(&mut m)
        .unwrap();
        assert_eq!(m.processes.len(), 1);
        let mut m = merged(SET);
        Overrides {
            only: vec!["a".into()],
            ..Overrides::default()
        }
        .apply(&mut m)
        .unwrap();
        assert_eq!(m.processes[0].0.name, "a");
    }

    #[test]
    fn unknown_names_in_overrides_are_refused() {
        for o in [
            Overrides {
                replace: vec!["zz=true".into()],
                ..Overrides::default()
            },
            Overrides {
                disable: vec!["zz".into()],
                ..Overrides::default()
            },
            Overrides {
                set: vec!["zz.args=x".into()],
                ..Overrides::default()
            },
        ] {
            let err = o.apply(&mut merged(SET)).unwrap_err().to_string();
            assert!(err.contains("`zz`"), "{err}");
        }
        let err = Overrides {
            set: vec!["a.colour=red".into()],
            ..Overrides::default()
        }
        .apply(&mut merged(SET))
        .unwrap_err()
        .to_string();
        assert!(err.contains("unknown key `colour`"), "{err}");
        let err = Overrides {
            vars: vec!["domain=x".into()],
            ..Overrides::default()
        }
        .apply(&mut merged(SET))
        .unwrap_err()
        .to_string();
        assert!(err.contains("`domain` cannot be set"), "{err}");
    }

    #[test]
    fn bad_values_name_their_key() {
        let cases = [
            ("restrat = \"never\"", "restrat"),
            ("restart = \"sometimes\"", "sometimes"),
            ("ready = { socket = \"x\" }", "socket"),
        ];
        for (line, word) in cases {
            let text = format!("[[process]]\nname = \"a\"\ncommand = \"true\"\n{line}\n");
            let err = parse_file(&text, Path::new("t.toml"))
                .unwrap_err()
                .to_string();
            assert!(err.contains(word) && err.contains("line 4"), "{err}");
        }
        let resolved = |extra: &str| {
            let text = format!("[[process]]\nname = \"a\"\ncommand = \"true\"\n{extra}\n");
            resolve(merged(&text), &builtins(), &lookup(), false)
                .unwrap_err()
                .to_string()
        };
        assert!(resolved("stop_signal = \"SIGNOPE\"").contains("process.a.stop_signal"));
        assert!(resolved("stop_timeout_s = -1.0").contains("process.a.stop_timeout_s"));
        assert!(resolved("args = [\"${missing}\"]").contains("process.a.args[0]"));
        let err = resolve(
            merged("[[process]]\nname = \"a\"\ncommand = \"no-such-binary-xyz\"\n"),
            &builtins(),
            &lookup(),
            false,
        )
        .unwrap_err()
        .to_string();
        assert!(
            err.contains("no-such-binary-xyz") && err.contains("`a`"),
            "{err}"
        );
        let lenient = resolve(
            merged("[[process]]\nname = \"a\"\ncommand = \"no-such-binary-xyz\"\n"),
            &builtins(),
            &lookup(),
            true,
        )
        .unwrap();
        assert!(
            !lenient.processes[0].found,
            "a dry run shows what is missing"
        );
        let err = resolve(
            merged("[[process]]\nname = \"a b\"\ncommand = \"true\"\n"),
            &builtins(),
            &lookup(),
            false,
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("process.name"), "{err}");
    }

    #[test]
    fn includes_merge_and_duplicates_and_cycles_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let base = dir.path().join("base.toml");
        std::fs::write(
            &base,
            "[vars]\nport = \"/dev/ttyS1\"\nbaud = \"1\"\n[[process]]\nname = \"a\"\ncommand = \"true\"\n",
        )
        .unwrap();
        let top = dir.path().join("top.toml");
        std::fs::write(
            &top,
            "include = [\"base.toml\"]\n[vars]\nbaud = \"2\"\n[[process]]\nname = \"b\"\ncommand = \"true\"\n",
        )
        .unwrap();
        let m = load(&top).unwrap();
        let names: Vec<&str> = m.processes.iter().map(|(p, _)| p.name.as_str()).collect();
        assert_eq!(names, ["a", "b"], "included processes start first");
        assert_eq!(m.vars["baud"], "2", "the including file wins");
        assert_eq!(m.vars["port"], "/dev/ttyS1");

        let dup = dir.path().join("dup.toml");
        std::fs::write(
            &dup,
            "include = [\"base.toml\"]\n[[process]]\nname = \"a\"\ncommand = \"true\"\n",
        )
        .unwrap();
        let err = load(&dup).unwrap_err().to_string();
        assert!(err.contains("`a` is defined twice"), "{err}");

        let cyc = dir.path().join("cyc.toml");
        std::fs::write(&cyc, "include = [\"cyc.toml\"]\n").unwrap();
        assert!(matches!(load(&cyc), Err(ConfigError::IncludeCycle(_))));

        let bi = dir.path().join("bi.toml");
        std::fs::write(&bi, "[vars]\nrun_dir = \"x\"\n").unwrap();
        assert!(load(&bi).unwrap_err().to_string().contains("vars.run_dir"));
    }
}
