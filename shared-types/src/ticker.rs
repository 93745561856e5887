//! A fixed-rate control tick a WaitSet can wait on, precise to the kernel's timer, not to the
//! millisecond.
//!
//! iceoryx2 0.10's `WaitSet::attach_interval` waits with `epoll_wait`, whose timeout is whole
//! milliseconds (iceoryx2 rounds it up): every tick lands 0 to 1 ms after its time, uniformly, so
//! the gait's lateness against its 50 Hz grid had a median near 0.5 ms and a p99 near 1 ms before
//! any load (docs/PERFORMANCE.md). A `timerfd` on CLOCK_MONOTONIC fires from the kernel's
//! high-resolution timers on a fixed grid (no drift: the next expiry is the last one plus the
//! period, not the wake-up plus the period) and is a file descriptor, which the WaitSet attaches
//! like any other (`attach_notification`).

use std::os::fd::{AsFd, AsRawFd};
use std::time::Duration;

use iceoryx2::prelude::{FileDescriptor, FileDescriptorBased, SynchronousMultiplexing};
use nix::errno::Errno;
use nix::sys::time::TimeSpec;
use nix::sys::timerfd::{ClockId, Expiration, TimerFd, TimerFlags, TimerSetTimeFlags};

/// Why a ticker could not be made.
#[derive(Debug, thiserror::Error)]
pub enum TickerError {
    /// The period is zero or longer than a minute.
    #[error("a tick period of {0:?} is not between 1 us and 60 s")]
    Period(Duration),
    /// The kernel refused the timer.
    #[error("cannot create the tick timer: {0}")]
    Timer(#[from] Errno),
    /// The timer's descriptor could not be handed to the WaitSet.
    #[error("the tick timer's file descriptor is not usable")]
    Descriptor,
}

/// A periodic timer: attach it to a WaitSet with `attach_notification(&ticker)`; on each wake-up
/// from it call [`Ticker::take`], which clears it and says how many periods passed.
#[derive(Debug)]
pub struct Ticker {
    // Declared before the timer so it is dropped first: it borrows the timer's descriptor.
    handle: FileDescriptor,
    timer: TimerFd,
    period: Duration,
}

impl Ticker {
    /// A ticker firing every `period`, the first time one period from now.
    pub fn new(period: Duration) -> Result<Self, TickerError> {
        if period < Duration::from_micros(1) || period > Duration::from_secs(60) {
            return Err(TickerError::Period(period));
        }
        let timer = TimerFd::new(
            ClockId::CLOCK_MONOTONIC,
            TimerFlags::TFD_NONBLOCK | TimerFlags::TFD_CLOEXEC,
        )?;
        timer.set(
            Expiration::Interval(TimeSpec::from_duration(period)),
            TimerSetTimeFlags::empty(),
        )?;
        let handle = FileDescriptor::non_owning_new(timer.as_fd().as_raw_fd())
            .ok_or(TickerError::Descriptor)?;
        Ok(Self {
            handle,
            timer,
            period,
        })
    }

    /// The period.
    pub fn period(&self) -> Duration {
        self.period
    }

    /// Clears the pending expiries and returns how many periods ended since the last call (1
    /// on time, more after a stall, 0 when the wake-up was not this timer's).
    pub fn take(&self) -> u64 {
        let mut buf = [0u8; 8];
        match nix::unistd::read(self.timer.as_fd(), &mut buf) {
            Ok(8) => u64::from_ne_bytes(buf),
            // EAGAIN: nothing expired; a short read cannot happen on a timerfd
            _ => 0,
        }
    }
}

impl FileDescriptorBased for Ticker {
    fn file_descriptor(&self) -> &FileDescriptor {
        &self.handle
    }
}

impl SynchronousMultiplexing for Ticker {}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Instant;

    #[test]
    fn periods_out_of_range_are_refused() {
        for p in [
            Duration::ZERO,
            Duration::from_nanos(999),
            Duration::from_secs(61),
        ] {
            assert!(
                matches!(Ticker::new(p), Err(TickerError::Period(_))),
                "{p:?}"
            );
        }
        assert!(Ticker::new(Duration::from_micros(1)).is_ok());
        assert!(Ticker::new(Duration::from_secs(60)).is_ok());
    }

    #[test]
    fn take_counts_the_periods_that_ended_and_clears_them() {
        let t = Ticker::new(Duration::from_millis(5)).expect("ticker");
        assert_eq!(t.take(), 0, "nothing has expired yet");
        let start = Instant::now();
        std::thread::sleep(Duration::from_millis(23));
        let n = t.take();
        // at least the four whole periods slept, and no more than the time that really passed
        let most = (start.elapsed().as_micros() / 5_000) as u64;
        assert!(n >= 4 && n <= most, "{n} periods in {:?}", start.elapsed());
        assert_eq!(t.take(), 0, "taken expiries are cleared");
    }

    #[test]
    fn a_waitset_wakes_on_it() {
        use iceoryx2::prelude::*;
        let ws = WaitSetBuilder::new()
            .create::<ipc::Service>()
            .expect("waitset");
        let t = Ticker::new(Duration::from_millis(2)).expect("ticker");
        let guard = ws.attach_notification(&t).expect("attach");
        let mut ticks = 0u64;
        let start = Instant::now();
        while ticks < 5 && start.elapsed() < Duration::from_secs(5) {
            ws.wait_and_process_once_with_timeout(
                |id| {
                    if id.has_event_from(&guard) {
                        ticks += t.take();
                    }
                    CallbackProgression::Continue
                },
                Duration::from_millis(100),
            )
            .expect("wait");
        }
        assert!(ticks >= 5, "{ticks} ticks");
    }
}
