//! An input device that is opened, lost and opened again: the Commander's serial port and a
//! gamepad's evdev node keep their remote alive through a pulled cable the same way.
//!
//! - A first open that fails gives up (a wrong `--port` is the user's to fix, not to retry
//!   forever), unless the caller says the device may still appear (a gamepad not plugged in yet).
//! - After an open has worked once, a failed open is retried: 250 ms after the first failure,
//!   then doubling to at most every 2 s. The same error is said once, not at every retry.
//! - A device lost while open is asked for again at once (the cable is often back already); the
//!   stop it calls for is the core's, not this state's.
//!
//! Time comes in as arguments, as everywhere in this crate.

/// The longest a remote's binary may wait without an event (its tick): the resolution of its
/// watchdog, back-off and repeat.
pub const TICK_NS: u64 = 10_000_000;
/// Unchanged commands are repeated after this long; with the tick, the gap is at most 100 ms.
pub const REPEAT_NS: u64 = 90_000_000;
/// The first reopen after a failed open waits this long.
pub const REOPEN_FIRST_NS: u64 = 250_000_000;
/// The back-off doubles up to this.
pub const REOPEN_MAX_NS: u64 = 2_000_000_000;

/// Where the device stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum State {
    /// Before [`Reopen::start`].
    Starting,
    /// Open; input comes.
    Open,
    /// An open was asked for and its answer is pending.
    Opening,
    /// Closed; reopen at this time.
    Closed { reopen_at_ns: u64 },
}

/// What a failed open leads to.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Failed {
    /// The first open failed and the device is not one that may appear later: stop trying.
    GiveUp,
    /// Retried at [`Reopen::reopen_at_ns`]; the fault to report, when this error is new.
    Retry { fault: Option<String> },
}

/// The open, lose, reopen state of one device, with its back-off.
#[derive(Debug, Clone)]
pub struct Reopen {
    state: State,
    /// False until the first open succeeded: a failure before that is a wrong device name.
    ever_opened: bool,
    failures: u32,
    last_error: Option<String>,
}

impl Default for Reopen {
    fn default() -> Self {
        Self::new()
    }
}

impl Reopen {
    /// A device not asked for yet.
    pub const fn new() -> Self {
        Self {
            state: State::Starting,
            ever_opened: false,
            failures: 0,
            last_error: None,
        }
    }

    /// The first open is asked for.
    pub fn start(&mut self) {
        self.state = State::Opening;
    }

    /// True while the device is open.
    pub fn is_open(&self) -> bool {
        self.state == State::Open
    }

    /// When the next reopen is due, while the device is closed after a failed open.
    pub fn reopen_at_ns(&self) -> Option<u64> {
        match self.state {
            State::Closed { reopen_at_ns } => Some(reopen_at_ns),
            _ => None,
        }
    }

    /// The back-off before reopen attempt `failures + 1`, after `failures` failed opens in a row.
    pub fn delay_ns(failures: u32) -> u64 {
        let doublings = failures.saturating_sub(1).min(16);
        REOPEN_FIRST_NS
            .saturating_mul(1 << doublings)
            .min(REOPEN_MAX_NS)
    }

    /// The open asked for worked.
    pub fn opened(&mut self) {
        self.state = State::Open;
        self.ever_opened = true;
        self.failures = 0;
        self.last_error = None;
    }

    /// The open asked for failed at `now_ns` with `error`; `may_appear`: the device may be
    /// missing only for now (a gamepad not plugged in yet), so even a first failure is retried.
    pub fn failed(&mut self, error: &str, may_appear: bool, now_ns: u64) -> Failed {
        if !self.ever_opened && !may_appear {
            return Failed::GiveUp;
        }
        self.failures = self.failures.saturating_add(1);
        self.state = State::Closed {
            reopen_at_ns: now_ns.saturating_add(Self::delay_ns(self.failures)),
        };
        let fault = (self.last_error.as_deref() != Some(error)).then(|| {
            self.last_error = Some(error.to_string());
            format!(
                "{error}; retrying, at least every {} s",
                REOPEN_MAX_NS as f64 / 1e9
            )
        });
        Failed::Retry { fault }
    }

    /// A tick at `now_ns`: true when a reopen is due now (it is then asked for).
    pub fn due(&mut self, now_ns: u64) -> bool {
        match self.state {
            State::Closed { reopen_at_ns } if now_ns >= reopen_at_ns => {
                self.state = State::Opening;
                true
            }
            _ => false,
        }
    }

    /// The open device was lost: it is asked for again at once.
    pub fn lost(&mut self) {
        self.state = State::Opening;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn a_first_failure_gives_up_unless_the_device_may_appear() {
        let mut r = Reopen::new();
        r.start();
        assert_eq!(r.failed("no such port", false, 0), Failed::GiveUp);
        assert_eq!(r.reopen_at_ns(), None);
        let mut r = Reopen::new();
        r.start();
        assert!(matches!(
            r.failed("no device", true, 7),
            Failed::Retry { fault: Some(_) }
        ));
        assert_eq!(r.reopen_at_ns(), Some(7 + REOPEN_FIRST_NS));
    }

    #[test]
    fn after_an_open_every_failure_is_retried_with_a_doubling_back_off_to_two_seconds() {
        let mut r = Reopen::new();
        r.start();
        r.opened();
        assert!(r.is_open());
        r.lost();
        assert!(!r.is_open());
        let mut t = 1_000 * MS;
        let mut gaps = Vec::new();
        for n in 0..8 {
            let err = if n < 4 { "gone" } else { "permission denied" };
            let Failed::Retry { fault } = r.failed(err, false, t) else {
                panic!("gave up after having opened");
            };
            // an error is said when it is new, not at every retry
            assert_eq!(fault.is_some(), n == 0 || n == 4, "attempt {n}");
            let at = r.reopen_at_ns().expect("closed");
            gaps.push((at - t) / MS);
            // not due a nanosecond early, due at the time
            assert!(!r.due(at - 1));
            assert!(r.due(at));
            assert!(!r.due(at), "asked for once");
            t = at;
        }
        assert_eq!(gaps, [250, 500, 1000, 2000, 2000, 2000, 2000, 2000]);
        // an open resets the back-off
        r.opened();
        r.lost();
        assert!(matches!(r.failed("gone", false, t), Failed::Retry { .. }));
        assert_eq!(r.reopen_at_ns(), Some(t + REOPEN_FIRST_NS));
    }

    #[test]
    fn the_delay_never_overflows() {
        for n in [0, 1, 2, 16, 17, 64, u32::MAX] {
            let d = Reopen::delay_ns(n);
            assert!((REOPEN_FIRST_NS..=REOPEN_MAX_NS).contains(&d), "{n}: {d}");
        }
    }
}
