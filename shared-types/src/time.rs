//! Monotonic time stamps and header helpers.
//!
//! All stamps are CLOCK_MONOTONIC nanoseconds, which every process on one machine shares, so a
//! stamp taken in one process can be subtracted from a stamp taken in another. A process that
//! follows a set's simulated clock ([`crate::clock`]) stamps with the simulated time instead:
//! [`now_ns`] is that time once [`set_sim_now`] has been called.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use crate::messages::Header;

/// Where simulated time starts, as a CLOCK_MONOTONIC-like stamp: not zero, so no message looks
/// "never stamped". The sim-plant's clock and the in-process harness both start here.
pub const SIM_EPOCH_NS: u64 = 1_000_000_000;

// The process's simulated time: one process follows one clock, and every publisher stamps with
// it, so a process-wide value is what the stamps need (passing it to every publisher would be
// the same value everywhere).
static SIM_MODE: AtomicBool = AtomicBool::new(false);
static SIM_NOW: AtomicU64 = AtomicU64::new(0);

/// Switches this process's stamps to simulated time, now `ns` (called by a clock follower on
/// each tick).
pub fn set_sim_now(ns: u64) {
    SIM_NOW.store(ns, Ordering::Relaxed);
    SIM_MODE.store(true, Ordering::Relaxed);
}

/// The time stamps are taken at: the simulated time after [`set_sim_now`], else
/// [`monotonic_ns`].
pub fn now_ns() -> u64 {
    if SIM_MODE.load(Ordering::Relaxed) {
        SIM_NOW.load(Ordering::Relaxed)
    } else {
        monotonic_ns()
    }
}

/// CLOCK_MONOTONIC now, in nanoseconds.
pub fn monotonic_ns() -> u64 {
    match nix::time::clock_gettime(nix::time::ClockId::CLOCK_MONOTONIC) {
        Ok(ts) => (ts.tv_sec() as u64)
            .saturating_mul(1_000_000_000)
            .saturating_add(ts.tv_nsec() as u64),
        // CLOCK_MONOTONIC cannot fail on Linux; 0 keeps the caller going and is visibly wrong in logs.
        Err(_) => 0,
    }
}

/// Hands out headers with consecutive sequence numbers for one publisher.
#[derive(Debug, Default, Clone)]
pub struct Sequencer {
    last: u64,
}

impl Sequencer {
    /// A sequencer whose first header has `seq` 1.
    pub fn new() -> Self {
        Self::default()
    }

    /// The next header, stamped now ([`now_ns`]: simulated time in a process that follows a
    /// simulated clock), carrying `origin_ns` from the input that caused it.
    pub fn next(&mut self, origin_ns: u64) -> Header {
        self.next_at(now_ns(), origin_ns)
    }

    /// The next header with an explicit stamp (for simulated time and tests).
    pub fn next_at(&mut self, stamp_ns: u64, origin_ns: u64) -> Header {
        self.last += 1;
        Header {
            seq: self.last,
            stamp_ns,
            origin_ns,
        }
    }

    /// The sequence number of the last header handed out (0 if none).
    pub fn last(&self) -> u64 {
        self.last
    }
}

/// The origin to carry forward: the input's own origin if it has one, else its stamp.
pub fn carried_origin(input: &Header) -> u64 {
    if input.origin_ns != 0 {
        input.origin_ns
    } else {
        input.stamp_ns
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sequence_numbers_count_up_from_one() {
        let mut s = Sequencer::new();
        let a = s.next(5);
        let b = s.next(7);
        assert_eq!((a.seq, b.seq), (1, 2));
        assert_eq!((a.origin_ns, b.origin_ns), (5, 7));
        assert!(b.stamp_ns >= a.stamp_ns);
        assert_eq!(s.last(), 2);
    }

    #[test]
    fn monotonic_clock_moves_forward() {
        let a = monotonic_ns();
        let b = monotonic_ns();
        assert!(a > 0 && b >= a);
    }

    #[test]
    fn origin_is_carried_or_started() {
        let h = Header {
            seq: 1,
            stamp_ns: 10,
            origin_ns: 0,
        };
        assert_eq!(carried_origin(&h), 10);
        let h = Header {
            seq: 1,
            stamp_ns: 10,
            origin_ns: 3,
        };
        assert_eq!(carried_origin(&h), 3);
    }
}

/// A UTC calendar date and time, for names of files and folders people sort by eye.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UtcDateTime {
    /// Year.
    pub year: i64,
    /// Month, 1..=12.
    pub month: u32,
    /// Day of the month, 1..=31.
    pub day: u32,
    /// Hour, 0..=23.
    pub hour: u32,
    /// Minute, 0..=59.
    pub minute: u32,
    /// Second, 0..=59.
    pub second: u32,
}

impl UtcDateTime {
    /// The calendar date of `t` (times before 1970 give 1970-01-01 00:00:00).
    ///
    /// Written out rather than taken from a date crate: it is the one calendar computation the
    /// stack needs (Howard Hinnant's civil-from-days), and it needs no time-zone database.
    pub fn from_system_time(t: std::time::SystemTime) -> Self {
        let secs = t
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs()) as i64;
        let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
        let z = days + 719_468;
        let era = z.div_euclid(146_097);
        let doe = z.rem_euclid(146_097);
        let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
        let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
        let mp = (5 * doy + 2) / 153;
        let day = (doy - (153 * mp + 2) / 5 + 1) as u32;
        let month = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
        Self {
            year: yoe + era * 400 + i64::from(month <= 2),
            month,
            day,
            hour: (rem / 3600) as u32,
            minute: (rem % 3600 / 60) as u32,
            second: (rem % 60) as u32,
        }
    }
}

#[cfg(test)]
mod calendar_tests {
    use super::UtcDateTime;
    use std::time::{Duration, UNIX_EPOCH};

    #[test]
    fn known_dates() {
        let at = |s: u64| UtcDateTime::from_system_time(UNIX_EPOCH + Duration::from_secs(s));
        let d = at(0);
        assert_eq!((d.year, d.month, d.day, d.hour), (1970, 1, 1, 0));
        // 2000-02-29 12:34:56, a leap day in a year divisible by 400
        let d = at(951_827_696);
        assert_eq!(
            (d.year, d.month, d.day, d.hour, d.minute, d.second),
            (2000, 2, 29, 12, 34, 56)
        );
        // 2026-12-13 23:59:59
        let d = at(1_797_206_399);
        assert_eq!(
            (d.year, d.month, d.day, d.hour, d.minute, d.second),
            (2026, 12, 13, 23, 59, 59)
        );
    }
}
