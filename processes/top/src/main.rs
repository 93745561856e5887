//! `hexapod-top`: the operator's console in a terminal (over ssh on the robot too).
//!
//! The shell only: arguments, the subscribers, one WaitSet loop, the terminal. Everything the
//! screen says is decided by the library's [`Dashboard`] and drawn by [`hexapod_top::render`].
//!
//! - It subscribes to the fixed services at start and to every `hexapod/diag/<process>` as it
//!   appears (a discovery thread scans the domain once a second, as the recorder does, so a
//!   slow scan never stalls the screen).
//! - It drains every subscriber on its refresh interval (`--rate`, a WaitSet interval; not a
//!   wake-up per message, so 400 messages a second cost 4 wake-ups), ticks the dashboard with
//!   the time and draws.
//! - Keys are read without blocking on a short interval of their own: `q`, Esc and Ctrl-C quit;
//!   Up/Down, PgUp/PgDn and Home scroll the fault list; `r` or Ctrl-L redraws the whole screen.
//!   No mouse capture: ssh terminals keep their own selection.
//! - The terminal is restored on every way out: a quit key, SIGINT/SIGTERM (the IPC loop
//!   returns on them), an error (restored before the message is printed) and a panic (the hook
//!   leaves raw mode and the alternate screen before the panic message).

use std::collections::BTreeSet;
use std::io::{Stdout, Write as _};
use std::sync::mpsc::Receiver;
use std::time::Duration;

use anyhow::{Context, Result, bail};
use clap::Parser;
use hexapod_top::Dashboard;
use hexapod_types::ipc::{Ipc, IpcError, Subscriber, discover, resolve_domain, spawn_periodic};
use hexapod_types::time::monotonic_ns;
use hexapod_types::{
    Diagnostics, FootTargets, ImuSample, LaunchEvent, Message, MotionCommand, ServoStates, services,
};
use iceoryx2::prelude::{CallbackProgression, LogLevel, set_log_level, set_log_level_from_env_or};
use ratatui::Terminal;
use ratatui::backend::CrosstermBackend;
use ratatui::crossterm::event::{self, Event, KeyCode, KeyEvent, KeyEventKind, KeyModifiers};
use ratatui::crossterm::terminal::{
    EnterAlternateScreen, LeaveAlternateScreen, disable_raw_mode, enable_raw_mode,
};
use ratatui::crossterm::{cursor, execute};

/// The hexapod's health at a glance: servos, command and gait, processes, faults (q quits).
#[derive(Debug, Parser)]
#[command(name = "hexapod-top", version)]
struct Args {
    /// The process set's domain (iceoryx2 prefix).
    #[arg(long, env = "HEXAPOD_DOMAIN")]
    domain: Option<String>,
    /// Screen refreshes per second (0.5 to 30).
    #[arg(long, default_value_t = 4.0, value_name = "HZ")]
    rate: f64,
}

/// How often keys are looked at: a quit or a scroll answers within this, at the cost of one
/// `poll` system call per interval (negligible next to a refresh).
const KEY_POLL: Duration = Duration::from_millis(50);
/// How often the domain is scanned for new `hexapod/diag/*` services.
const RESCAN: Duration = Duration::from_secs(1);
/// Entries a PgUp/PgDn scrolls the fault list by.
const PAGE: isize = 10;

fn main() {
    if let Err(e) = run(Args::parse()) {
        eprintln!("hexapod-top: error: {e:#}");
        std::process::exit(1);
    }
}

fn run(args: Args) -> Result<()> {
    if !(args.rate.is_finite() && (0.5..=30.0).contains(&args.rate)) {
        bail!("--rate must be between 0.5 and 30 refreshes per second");
    }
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

    let waitset = ipc.waitset()?;
    let refresh = waitset
        .attach_interval(Duration::from_secs_f64(1.0 / args.rate))
        .map_err(|e| anyhow::anyhow!("cannot attach the refresh interval: {e:?}"))?;
    let keys = waitset
        .attach_interval(KEY_POLL)
        .map_err(|e| anyhow::anyhow!("cannot attach the key interval: {e:?}"))?;

    let mut screen = Screen::enter()?;
    let mut failure: Option<anyhow::Error> = None;
    // The first screen at once, not after a refresh period.
    streams.drain(&mut dashboard);
    dashboard.tick(monotonic_ns());
    if let Err(e) = screen.draw(&dashboard) {
        failure = Some(e);
    }
    if failure.is_none() {
        ipc.run(&waitset, |id| {
            let mut redraw = false;
            if id.has_event_from(&keys) {
                match read_keys(&mut dashboard) {
                    Ok(KeyAction::Quit) => return CallbackProgression::Stop,
                    Ok(KeyAction::Redraw) => redraw = true,
                    Ok(KeyAction::Clear) => {
                        if let Err(e) = screen.clear() {
                            failure = Some(e);
                            return CallbackProgression::Stop;
                        }
                        redraw = true;
                    }
                    Ok(KeyAction::None) => {}
                    Err(e) => {
                        failure = Some(e);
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
                streams.drain(&mut dashboard);
                dashboard.tick(monotonic_ns());
                redraw = true;
            }
            if redraw && let Err(e) = screen.draw(&dashboard) {
                failure = Some(e);
                return CallbackProgression::Stop;
            }
            CallbackProgression::Continue
        })?;
    }
    // The terminal first, so that an error's message lands on the normal screen.
    drop(screen);
    match failure {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

/// The subscribers: the fixed services and one per process's diagnostics.
struct Streams {
    states: Option<Subscriber<ServoStates>>,
    command: Option<Subscriber<MotionCommand>>,
    feet: Option<Subscriber<FootTargets>>,
    imu: Option<Subscriber<ImuSample>>,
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

/// What the keys read asked for.
#[derive(Debug, PartialEq, Eq)]
enum KeyAction {
    None,
    Redraw,
    Clear,
    Quit,
}

/// Reads every pending terminal event without blocking.
fn read_keys(d: &mut Dashboard) -> Result<KeyAction> {
    let mut action = KeyAction::None;
    while event::poll(Duration::ZERO).context("reading the terminal")? {
        match event::read().context("reading the terminal")? {
            Event::Key(key) if key.kind != KeyEventKind::Release => match on_key(key, d) {
                KeyAction::Quit => return Ok(KeyAction::Quit),
                KeyAction::Clear => action = KeyAction::Clear,
                KeyAction::Redraw if action == KeyAction::None => action = KeyAction::Redraw,
                _ => {}
            },
            Event::Resize(..) if action == KeyAction::None => action = KeyAction::Redraw,
            _ => {}
        }
    }
    Ok(action)
}

fn on_key(key: KeyEvent, d: &mut Dashboard) -> KeyAction {
    let ctrl = key.modifiers.contains(KeyModifiers::CONTROL);
    match key.code {
        KeyCode::Char('q') | KeyCode::Char('Q') | KeyCode::Esc => KeyAction::Quit,
        // Raw mode turns Ctrl-C into a key, not a SIGINT.
        KeyCode::Char('c') if ctrl => KeyAction::Quit,
        KeyCode::Char('l') if ctrl => KeyAction::Clear,
        KeyCode::Char('r') => KeyAction::Clear,
        KeyCode::Up | KeyCode::Char('k') => scrolled(d, -1),
        KeyCode::Down | KeyCode::Char('j') => scrolled(d, 1),
        KeyCode::PageUp => scrolled(d, -PAGE),
        KeyCode::PageDown => scrolled(d, PAGE),
        KeyCode::Home => scrolled(d, isize::MIN / 2),
        _ => KeyAction::None,
    }
}

fn scrolled(d: &mut Dashboard, delta: isize) -> KeyAction {
    d.scroll_faults(delta);
    KeyAction::Redraw
}

/// The terminal in raw mode on the alternate screen, restored when dropped (and by the panic
/// hook this installs).
struct Screen {
    terminal: Terminal<CrosstermBackend<Stdout>>,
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
            Ok(terminal) => Ok(Self { terminal }),
            Err(e) => {
                restore_terminal();
                Err(e).context("cannot set the terminal up")
            }
        }
    }

    fn draw(&mut self, d: &Dashboard) -> Result<()> {
        self.terminal
            .draw(|frame| hexapod_top::render(d, frame))
            .context("cannot draw on the terminal")?;
        Ok(())
    }

    fn clear(&mut self) -> Result<()> {
        self.terminal.clear().context("cannot clear the terminal")
    }
}

impl Drop for Screen {
    fn drop(&mut self) {
        restore_terminal();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn key(code: KeyCode, modifiers: KeyModifiers) -> KeyEvent {
        KeyEvent::new(code, modifiers)
    }

    #[test]
    fn quit_keys_quit_and_others_do_not() {
        let mut d = Dashboard::new();
        for k in [
            key(KeyCode::Char('q'), KeyModifiers::NONE),
            key(KeyCode::Esc, KeyModifiers::NONE),
            key(KeyCode::Char('c'), KeyModifiers::CONTROL),
        ] {
            assert_eq!(on_key(k, &mut d), KeyAction::Quit, "{k:?}");
        }
        assert_eq!(
            on_key(key(KeyCode::Char('c'), KeyModifiers::NONE), &mut d),
            KeyAction::None
        );
        assert_eq!(
            on_key(key(KeyCode::Char('w'), KeyModifiers::NONE), &mut d),
            KeyAction::None
        );
        assert_eq!(
            on_key(key(KeyCode::Char('l'), KeyModifiers::CONTROL), &mut d),
            KeyAction::Clear
        );
    }

    #[test]
    fn scroll_keys_move_the_fault_list_within_it() {
        let mut d = Dashboard::new();
        for k in 0..30 {
            d.note(k, format!("n{k}"));
        }
        assert_eq!(
            on_key(key(KeyCode::PageDown, KeyModifiers::NONE), &mut d),
            KeyAction::Redraw
        );
        assert_eq!(d.scroll(), 10);
        on_key(key(KeyCode::Up, KeyModifiers::NONE), &mut d);
        assert_eq!(d.scroll(), 9);
        on_key(key(KeyCode::Home, KeyModifiers::NONE), &mut d);
        assert_eq!(d.scroll(), 0);
    }

    #[test]
    fn rates_outside_the_range_are_refused() {
        for rate in [0.0, 0.4, 31.0, f64::NAN, f64::INFINITY, -1.0] {
            let e = run(Args {
                domain: Some("unused".into()),
                rate,
            });
            assert!(e.is_err(), "{rate}");
        }
    }
}
