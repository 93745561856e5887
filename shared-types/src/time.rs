//! Monotonic time stamps and header helpers.
//!
//! All stamps are CLOCK_MONOTONIC nanoseconds, which every process on one machine shares, so a
//! stamp taken in one process can be subtracted from a stamp taken in another.

use crate::messages::Header;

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

    /// The next header, stamped now, carrying `origin_ns` from the input that caused it.
    pub fn next(&mut self, origin_ns: u64) -> Header {
        self.next_at(monotonic_ns(), origin_ns)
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
