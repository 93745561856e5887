//! `hexapod-top`: the operator's console in a terminal (over ssh on the robot too).
//!
//! The shell only: arguments, the subscribers, one WaitSet loop, the terminal. Everything the
//! screen says is decided by the library's [`Dashboard`] and drawn by [`hexapod_top::render`];
//! what a key does is [`hexapod_top::keys`]; the teleop's rules are `hexapod_teleop`'s
//! [`KeyboardCore`]; the log pane's reading is [`hexapod_top::logtail`].
//!
//! - It subscribes to the fixed services at start and to every `hexapod/diag/<process>` as it
//!   appears (a discovery thread scans the domain once a second, as the recorder does, so a
//!   slow scan never stalls the screen).
//! - It drains every subscriber on its refresh interval (`--rate`, a WaitSet interval; not a
//!   wake-up per message, so 400 messages a second cost 4 wake-ups), ticks the dashboard with
//!   the time and draws.
//! - Keys are read without blocking on an interval of their own (50 ms; in teleop mode the
//!   teleop's tick, 20 ms). No mouse capture: ssh terminals keep their own selection.
//! - `--teleop`: the keys drive the robot through the same [`KeyboardCore`] as
//!   `hexapod-remote keyboard`: each key interval hands the core the keys read (as the bytes a
//!   raw terminal sends) and then its tick, and the commands it returns are published on
//!   `hexapod/motion/command` with the event's time as their origin, as that shell does.
//!   Whatever ends the dashboard (a quit key through the core, SIGINT/SIGTERM, an error, a
//!   terminal that hangs up, a panic's unwinding), the core's stop is the last command
//!   published, before the terminal is restored. SIGHUP is blocked so that a hang-up takes
//!   that way out too instead of killing the process on the spot.
//! - `--logs DIR` (default `$HEXAPOD_RUN_DIR`, which the launcher gives its children): a thread
//!   tails `DIR/*.log` at the refresh rate, so file reads never hold up the screen; the loop
//!   picks the new lines up on its refresh.
//! - The terminal is restored on every way out: a quit key, SIGINT/SIGTERM (the IPC loop
//!   returns on them), an error (restored before the message is printed) and a panic (the hook
//!   leaves raw mode and the alternate screen before the panic message).

use std::collections::BTreeSet;
use std::io::{Stdout, Write as _};
use std::path::PathBuf;
use std::sync::mpsc::Receiver;
use std::time::Duration;

use anyhow::{Context, Result, bail};
use clap::Parser;
use hexapod_teleop::keyboard_core::{KEYBOARD_TICK_NS, KeyEvent, KeyboardAction, KeyboardCore};
use hexapod_teleop::mapping::MappingConfig;
use hexapod_top::Dashboard;
use hexapod_top::keys::{self, KeyAction};
use hexapod_top::logtail::{LogTail, TailPoll};
use hexapod_types::ipc::{
    Ipc, IpcError, Publisher, Subscriber, discover, resolve_domain, spawn_periodic,
};
use hexapod_types::time::monotonic_ns;
use hexapod_types::{
    Diagnostics, FootTargets, ImuSample, LaunchEvent, Message, MotionCommand, Odometry,
    ServoStates, services,
};
use iceoryx2::prelude::{CallbackProgression, LogLevel, set_log_level, set_log_level_from_env_or};
use ratatui::Terminal;
use ratatui::backend::CrosstermBackend;
use ratatui::crossterm::event::{self, Event, KeyEventKind};
use ratatui::crossterm::terminal::{
    EnterAlternateScreen, LeaveAlternateScreen, disable_raw_mode, enable_raw_mode,
};
use ratatui::crossterm::{cursor, execute};

/// The hexapod's health at a glance: servos, command and gait, processes, faults (q quits);
/// with --teleop it drives the robot from the keyboard too (Esc quits).
#[derive(Debug, Parser)]
#[command(name = "hexapod-top", version)]
struct Args {
    /// The process set's domain (iceoryx2 prefix).
    #[arg(long, env = "HEXAPOD_DOMAIN")]
    domain: Option<String>,
    /// Screen refreshes per second (0.5 to 30).
    #[arg(long, default_value_t = 4.0, value_name = "HZ")]
    rate: f64,
    /// Drive the robot from this keyboard, as `hexapod-remote keyboard` does (w/s a/d move, q/e
    /// turn, t/g the held foot, r/f body up/down, 1 what the sticks do, 2 gait, 3-6 modes and
    /// sit, space centres; Ctrl-C, Ctrl-D or Esc quit with a stop), publishing on
    /// hexapod/motion/command.
    #[arg(long)]
    teleop: bool,
    /// The teleop's stick and button mapping (TOML, the file `hexapod-remote keyboard --config`
    /// takes; processes/remote/remote.toml has the defaults). Without it the PhantomX defaults.
    #[arg(long, value_name = "FILE", requires = "teleop")]
    mapping: Option<PathBuf>,
    /// Show a log pane with the newest lines of DIR/*.log (the launcher's run folder: one
    /// `<process>.log` per process and `launch.log`). Default: $HEXAPOD_RUN_DIR, which the
    /// launcher sets for its children; neither: no log pane.
    #[arg(long, value_name = "DIR", env = RUN_DIR_ENV)]
    logs: Option<PathBuf>,
}

/// The variable in which the launcher tells its children their run folder
/// (`hexapod_launch::run::RUN_DIR_ENV`; a process crate cannot import another).
const RUN_DIR_ENV: &str = "HEXAPOD_RUN_DIR";
/// How often keys are looked at without the teleop: a quit or a scroll answers within this, at
/// the cost of one `poll` system call per interval (negligible next to a refresh).
const KEY_POLL: Duration = Duration::from_millis(50);
/// How often the domain is scanned for new `hexapod/diag/*` services.
const RESCAN: Duration = Duration::from_secs(1);

fn main() {
    // A terminal that hangs up (an ssh link that drops) sends SIGHUP, whose default action
    // ends the process on the spot: no stop, no restored terminal. Blocked (before any thread
    // starts, so every thread inherits it), the hang-up shows as the terminal failing instead,
    // and the loop ends the way every error does, the teleop's stop first.
    let mut hangup = nix::sys::signal::SigSet::empty();
    hangup.add(nix::sys::signal::Signal::SIGHUP);
    if let Err(e) = hangup.thread_block() {
        let _ = writeln!(
            std::io::stderr(),
            "hexapod-top: warning: cannot block SIGHUP: {e}"
        );
    }
    if let Err(e) = run(Args::parse()) {
        // Not `eprintln!`: it panics when stderr is a terminal that hung up.
        let _ = writeln!(std::io::stderr(), "hexapod-top: error: {e:#}");
        std::process::exit(1);
    }
}

fn run(args: Args) -> Result<()> {
    if !(args.rate.is_finite() && (0.5..=30.0).contains(&args.rate)) {
        bail!("--rate must be between 0.5 and 30 refreshes per second");
    }
    let refresh_period = Duration::from_secs_f64(1.0 / args.rate);
    // The library's error names the file and the key; the context says which option to fix.
    let mapping = if args.teleop {
        Some(
            MappingConfig::load_or_default(args.mapping.as_deref())
                .context("loading the teleop's stick and button mapping (--mapping)")?,
        )
    } else {
        None
    };
    let domain = resolve_domain(args.domain.as_deref());
    let ipc = Ipc::open("top", &domain)
        .with_context(|| format!("opening the iceoryx2 node `top` in domain `{domain}`"))?;
    let mut dashboard = Dashboard::new();
    dashboard.set_label(domain.clone());
    let mut streams = Streams::open(&ipc, &mut dashboard);
    match discover_diagnostics(&domain) {
        Ok(found) => streams.add_diagnostics(&ipc, found, &mut dashboard),
        Err(e) => dashboard.note(monotonic_ns(), format!("service discovery failed: {e}")),
    }
    let scans = spawn_discovery(domain.clone(), RESCAN)?;
    let logs = match args.logs.filter(|d| !d.as_os_str().is_empty()) {
        Some(dir) => {
            dashboard.enable_logs(dir.display().to_string());
            Some(spawn_tail(LogTail::new(dir), refresh_period)?)
        }
        None => None,
    };
    let commands = match &mapping {
        Some(_) => Some(
            ipc.publisher::<MotionCommand>(services::MOTION_COMMAND)
                .with_context(|| {
                    format!("opening the publisher of {}", services::MOTION_COMMAND)
                })?,
        ),
        None => None,
    };

    let waitset = ipc.waitset()?;
    let refresh = waitset
        .attach_interval(refresh_period)
        .map_err(|e| anyhow::anyhow!("cannot attach the refresh interval: {e:?}"))?;
    // In teleop mode the keys are read on the teleop's own tick (the core's period), which
    // also ticks the core: one interval, no busy loop.
    let key_period = if mapping.is_some() {
        Duration::from_nanos(KEYBOARD_TICK_NS)
    } else {
        KEY_POLL
    };
    let key_tick = waitset
        .attach_interval(key_period)
        .map_err(|e| anyhow::anyhow!("cannot attach the key interval: {e:?}"))?;

    let mut screen = Screen::enter()?;
    // After the screen, so that it drops (and publishes its stop) before the terminal is
    // restored, on every way out of this function.
    let mut teleop = mapping
        .zip(commands)
        .map(|(config, commands)| TeleopSession::new(KeyboardCore::new(config), commands));
    let mut failure: Option<anyhow::Error> = None;
    // The first screen at once, not after a refresh period.
    streams.drain(&mut dashboard);
    dashboard.tick(monotonic_ns());
    show_teleop(&mut dashboard, teleop.as_ref());
    if let Err(e) = screen.draw(&dashboard) {
        failure = Some(e);
    }
    let mut result = Ok(hexapod_types::ipc::Shutdown::Stopped);
    if failure.is_none() {
        result = ipc.run(&waitset, |id| {
            let mut redraw = false;
            if id.has_event_from(&key_tick) {
                let now_ns = monotonic_ns();
                let read = match read_keys(teleop.is_some()) {
                    Ok(read) => read,
                    Err(e) => {
                        failure = Some(e);
                        return CallbackProgression::Stop;
                    }
                };
                redraw |= read.resized;
                let mut bytes = Vec::new();
                for action in read.actions {
                    match action {
                        KeyAction::Quit => return CallbackProgression::Stop,
                        KeyAction::Clear => {
                            if let Err(e) = screen.clear() {
                                failure = Some(e);
                                return CallbackProgression::Stop;
                            }
                            redraw = true;
                        }
                        KeyAction::Scroll(delta) => {
                            dashboard.scroll_faults(delta);
                            redraw = true;
                        }
                        KeyAction::ToggleLogs => redraw |= dashboard.toggle_logs(),
                        KeyAction::Teleop(b) => bytes.push(b),
                        KeyAction::None => {}
                    }
                }
                if let Some(t) = &mut teleop {
                    // The keys first, then the tick, as `hexapod-remote keyboard` does when
                    // both wake it; no key read is no key event (an empty one means hang-up).
                    let mut ended = false;
                    if !bytes.is_empty() {
                        ended = t.on_event(
                            KeyEvent::Keys {
                                bytes: &bytes,
                                now_ns,
                            },
                            &mut dashboard,
                        );
                        redraw = true;
                    }
                    if !ended {
                        ended = t.on_event(KeyEvent::Tick { now_ns }, &mut dashboard);
                    }
                    if ended {
                        return CallbackProgression::Stop;
                    }
                }
            }
            if id.has_event_from(&refresh) {
                let mut latest = None;
                while let Ok(scan) = scans.try_recv() {
                    latest = Some(scan);
                }
                match latest {
                    Some(Ok(found)) => streams.add_diagnostics(&ipc, found, &mut dashboard),
                    Some(Err(e)) => {
                        dashboard.note(monotonic_ns(), format!("service discovery failed: {e}"))
                    }
                    None => {}
                }
                if let Some(logs) = &logs {
                    take_log_lines(logs, &mut dashboard);
                }
                streams.drain(&mut dashboard);
                dashboard.tick(monotonic_ns());
                redraw = true;
            }
            if redraw {
                show_teleop(&mut dashboard, teleop.as_ref());
                if let Err(e) = screen.draw(&dashboard) {
                    failure = Some(e);
                    return CallbackProgression::Stop;
                }
            }
            CallbackProgression::Continue
        });
    }
    // The teleop's stop, whatever ended the loop (a quit key has had it already), then the
    // terminal, so that an error's message lands on the normal screen.
    if let Some(t) = &mut teleop {
        t.on_event(
            KeyEvent::Shutdown {
                now_ns: monotonic_ns(),
            },
            &mut dashboard,
        );
    }
    drop(teleop);
    drop(screen);
    result?;
    match failure {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

/// The keyboard teleop inside the dashboard: [`KeyboardCore`] and the command publisher, as in
/// `hexapod-remote keyboard`. Dropped before its session ended (an early return, a panic's
/// unwinding), it still publishes the core's stop.
struct TeleopSession {
    core: KeyboardCore,
    commands: Publisher<MotionCommand>,
    /// The last publish error told to the dashboard (told again only when it changes).
    last_error: Option<String>,
}

impl TeleopSession {
    fn new(core: KeyboardCore, commands: Publisher<MotionCommand>) -> Self {
        Self {
            core,
            commands,
            last_error: None,
        }
    }

    /// Hands `event` to the core and publishes what it returns; true when the session is over.
    fn on_event(&mut self, event: KeyEvent<'_>, d: &mut Dashboard) -> bool {
        let mut ended = false;
        for action in self.core.on_event(event) {
            match action {
                KeyboardAction::PublishCommand { command, origin_ns } => {
                    match self.commands.publish(command, origin_ns) {
                        Ok(_) => self.last_error = None,
                        Err(e) => {
                            let text = format!("cannot publish the teleop's command: {e}");
                            if self.last_error.as_ref() != Some(&text) {
                                d.note(origin_ns, text.clone());
                                self.last_error = Some(text);
                            }
                        }
                    }
                }
                // The screen shows the core's view instead of its status line.
                KeyboardAction::Status(_) => {}
                KeyboardAction::Exit => ended = true,
            }
        }
        ended
    }
}

impl Drop for TeleopSession {
    fn drop(&mut self) {
        for action in self.core.on_event(KeyEvent::Shutdown {
            now_ns: monotonic_ns(),
        }) {
            if let KeyboardAction::PublishCommand { command, origin_ns } = action {
                let _ = self.commands.publish(command, origin_ns);
            }
        }
    }
}

/// The teleop's state on the dashboard, for the next draw.
fn show_teleop(d: &mut Dashboard, teleop: Option<&TeleopSession>) {
    d.set_teleop(teleop.map(|t| t.core.view(monotonic_ns())));
}

/// Tails the logs on a thread of its own ([`spawn_periodic`]): reading files must never hold
/// up the screen; the loop takes the lines on its refresh.
fn spawn_tail(mut tail: LogTail, every: Duration) -> Result<Receiver<Result<TailPoll, String>>> {
    spawn_periodic("logs", every, move || Ok(tail.poll())).context("starting the log thread")
}

/// The lines the log thread has read since the last refresh, onto the dashboard.
fn take_log_lines(logs: &Receiver<Result<TailPoll, String>>, d: &mut Dashboard) {
    while let Ok(poll) = logs.try_recv() {
        match poll {
            Ok(poll) => {
                if let Some(e) = poll.error {
                    d.note(monotonic_ns(), e);
                }
                for line in poll.lines {
                    d.on_log_line(line);
                }
            }
            Err(e) => d.note(monotonic_ns(), format!("log pane: {e}")),
        }
    }
}

/// The subscribers: the fixed services and one per process's diagnostics.
struct Streams {
    states: Option<Subscriber<ServoStates>>,
    command: Option<Subscriber<MotionCommand>>,
    feet: Option<Subscriber<FootTargets>>,
    imu: Option<Subscriber<ImuSample>>,
    odometry: Option<Subscriber<Odometry>>,
    launch: Option<Subscriber<LaunchEvent>>,
    diags: Vec<Subscriber<Diagnostics>>,
    known: BTreeSet<String>,
}

/// A subscriber on `service`, or a note on the dashboard saying why not: one service that
/// cannot be opened (another type under its name, no slot left) leaves the others shown.
fn open<T: Message>(ipc: &Ipc, service: &str, d: &mut Dashboard) -> Option<Subscriber<T>> {
    match ipc.subscriber::<T>(service) {
        Ok(s) => Some(s),
        Err(e) => {
            d.note(monotonic_ns(), format!("cannot read {service}: {e}"));
            None
        }
    }
}

impl Streams {
    fn open(ipc: &Ipc, d: &mut Dashboard) -> Self {
        Self {
            states: open(ipc, services::SERVO_STATE, d),
            command: open(ipc, services::MOTION_COMMAND, d),
            feet: open(ipc, services::GAIT_FEET, d),
            imu: open(ipc, services::IMU_SAMPLE, d),
            odometry: open(ipc, services::GAIT_ODOMETRY, d),
            launch: open(ipc, services::LAUNCH_EVENTS, d),
            diags: Vec::new(),
            known: BTreeSet::new(),
        }
    }

    fn add_diagnostics(&mut self, ipc: &Ipc, found: Vec<String>, d: &mut Dashboard) {
        for name in found {
            if self.known.insert(name.clone())
                && let Some(s) = open(ipc, &name, d)
            {
                self.diags.push(s);
            }
        }
    }

    /// Everything that arrived since the last refresh, all stamped with the drain's time.
    fn drain(&self, d: &mut Dashboard) {
        let now = monotonic_ns();
        let mut errors: Vec<String> = Vec::new();
        let mut note = |r: Result<usize, IpcError>| {
            if let Err(e) = r {
                errors.push(e.to_string());
            }
        };
        if let Some(s) = &self.states {
            note(s.drain(|m| d.on_servo_states(&m, now)));
        }
        if let Some(s) = &self.command {
            note(s.drain(|m| d.on_command(&m, now)));
        }
        if let Some(s) = &self.feet {
            note(s.drain(|m| d.on_feet(&m, now)));
        }
        if let Some(s) = &self.imu {
            note(s.drain(|m| d.on_imu(&m, now)));
        }
        if let Some(s) = &self.odometry {
            note(s.drain(|m| d.on_odometry(&m, now)));
        }
        if let Some(s) = &self.launch {
            note(s.drain(|m| d.on_launch_event(&m, now)));
        }
        for s in &self.diags {
            note(s.drain(|m| d.on_diagnostics(&m, now)));
        }
        for e in errors {
            d.note(now, e);
        }
    }
}

/// The `hexapod/diag/*` services of `domain` that carry [`Diagnostics`], sorted.
fn discover_diagnostics(domain: &str) -> Result<Vec<String>, IpcError> {
    let is_diag = |type_name: &str| (type_name == Diagnostics::INFO.type_name).then_some(());
    Ok(discover(domain, services::DIAG_PREFIX, is_diag)?
        .into_iter()
        .map(|(name, ())| name)
        .collect())
}

/// One discovery scan: the services found, or why scanning failed.
type Scan = Result<Vec<String>, String>;

/// Scans the domain on a thread of its own (`hexapod_types::ipc::spawn_periodic`): a scan reads
/// every service's static config, which must not stall the loop; the loop picks the latest scan
/// up on its own tick.
fn spawn_discovery(domain: String, every: Duration) -> Result<Receiver<Scan>> {
    spawn_periodic("discovery", every, move || {
        discover_diagnostics(&domain).map_err(|e| e.to_string())
    })
    .context("starting the discovery thread")
}

/// The keys read in one go, and whether the terminal changed size.
#[derive(Debug, Default)]
struct KeysRead {
    actions: Vec<KeyAction>,
    resized: bool,
}

/// Reads every pending terminal event without blocking; `teleop`: keys are meant for it.
fn read_keys(teleop: bool) -> Result<KeysRead> {
    let mut read = KeysRead::default();
    while event::poll(Duration::ZERO).context("reading the terminal")? {
        match event::read().context("reading the terminal")? {
            Event::Key(key) if key.kind != KeyEventKind::Release => {
                read.actions.push(keys::action(&key, teleop));
            }
            Event::Resize(..) => read.resized = true,
            _ => {}
        }
    }
    Ok(read)
}

/// The terminal in raw mode on the alternate screen, restored when dropped (and by the panic
/// hook this installs).
struct Screen {
    /// Taken on drop (see there).
    terminal: Option<Terminal<CrosstermBackend<Stdout>>>,
}

/// Leaves raw mode and the alternate screen and shows the cursor; every step is tried even if
/// one fails (there is nothing better to do with a failure here).
fn restore_terminal() {
    // iceoryx2's own level again (its default, or IOX2_LOG_LEVEL), for what it says at exit.
    set_log_level_from_env_or(LogLevel::Info);
    let _ = disable_raw_mode();
    let mut out = std::io::stdout();
    let _ = execute!(out, LeaveAlternateScreen, cursor::Show);
    let _ = out.flush();
}

impl Screen {
    fn enter() -> Result<Self> {
        // iceoryx2 logs to stderr, which would scribble over the screen (and stay there: ratatui
        // redraws only the cells it changes). Its errors reach the dashboard as notes instead.
        set_log_level(LogLevel::Fatal);
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            restore_terminal();
            previous(info);
        }));
        enable_raw_mode().context("cannot put the terminal in raw mode (is stdout a terminal?)")?;
        let mut out = std::io::stdout();
        if let Err(e) = execute!(out, EnterAlternateScreen) {
            restore_terminal();
            return Err(e).context("cannot switch to the alternate screen");
        }
        match Terminal::new(CrosstermBackend::new(out)) {
            Ok(terminal) => Ok(Self {
                terminal: Some(terminal),
            }),
            Err(e) => {
                restore_terminal();
                Err(e).context("cannot set the terminal up")
            }
        }
    }

    fn draw(&mut self, d: &Dashboard) -> Result<()> {
        let Some(terminal) = &mut self.terminal else {
            return Ok(());
        };
        terminal
            .draw(|frame| hexapod_top::render(d, frame))
            .context("cannot draw on the terminal")?;
        Ok(())
    }

    fn clear(&mut self) -> Result<()> {
        match &mut self.terminal {
            Some(terminal) => terminal.clear().context("cannot clear the terminal"),
            None => Ok(()),
        }
    }
}

impl Drop for Screen {
    fn drop(&mut self) {
        if let Some(mut terminal) = self.terminal.take()
            && terminal.show_cursor().is_err()
        {
            // A terminal that hung up: ratatui's own drop would try again and report the
            // failure with `eprintln!`, which panics when stderr is that dead terminal. Nothing
            // is left to restore on it; its buffers go with the process.
            std::mem::forget(terminal);
        }
        restore_terminal();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(rate: f64) -> Args {
        Args {
            domain: Some("unused".into()),
            rate,
            teleop: false,
            mapping: None,
            logs: None,
        }
    }

    #[test]
    fn rates_outside_the_range_are_refused() {
        for rate in [0.0, 0.4, 31.0, f64::NAN, f64::INFINITY, -1.0] {
            assert!(run(args(rate)).is_err(), "{rate}");
        }
    }

    #[test]
    fn a_bad_mapping_file_is_refused_before_the_screen_and_names_the_option() {
        let e = run(Args {
            teleop: true,
            mapping: Some("/nonexistent/remote.toml".into()),
            ..args(4.0)
        });
        let text = match e {
            Err(e) => format!("{e:#}"),
            Ok(()) => panic!("a missing mapping file was taken"),
        };
        assert!(
            text.contains("--mapping") && text.contains("/nonexistent/remote.toml"),
            "{text}"
        );
    }

    #[test]
    fn the_mapping_needs_the_teleop() {
        let e = Args::try_parse_from(["hexapod-top", "--mapping", "remote.toml"]);
        assert!(e.is_err());
        let a = Args::try_parse_from([
            "hexapod-top",
            "--teleop",
            "--mapping",
            "m.toml",
            "--logs",
            "/tmp/run",
        ])
        .map_err(|e| e.to_string());
        assert!(
            matches!(&a, Ok(a) if a.teleop && a.mapping.is_some() && a.logs.is_some()),
            "{a:?}"
        );
    }
}
