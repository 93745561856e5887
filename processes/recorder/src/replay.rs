//! When each recorded message is sent again: the original spacing of log times, scaled by a rate
//! factor, optionally looped; and in which order, for a file streamed message by message
//! ([`Reorder`]: log-time order within a bounded look-ahead). Pure data, so the replay binary
//! only reads, waits and sends.

use std::cmp::{Ordering, Reverse};
use std::collections::BinaryHeap;

use crate::read::Recorded;

/// Why a replay cannot be planned.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ReplayError {
    /// The rate factor is not a positive finite number.
    #[error("rate {0} must be a positive number (1 = original speed, 2 = twice as fast)")]
    BadRate(f64),
    /// Nothing selected to replay.
    #[error("the recording has no messages on the selected topics")]
    Empty,
}

/// The timing of a replay.
#[derive(Debug, Clone, PartialEq)]
pub struct Schedule {
    first_ns: u64,
    last_ns: u64,
    rate: f64,
}

impl Schedule {
    /// A schedule for `messages` (sorted by log time) at `rate` times the original speed.
    pub fn new(messages: &[Recorded], rate: f64) -> Result<Self, ReplayError> {
        if !(rate.is_finite() && rate > 0.0) {
            return Err(ReplayError::BadRate(rate));
        }
        let first_ns = messages
            .iter()
            .map(|m| m.log_time_ns)
            .min()
            .ok_or(ReplayError::Empty)?;
        let last_ns = messages
            .iter()
            .map(|m| m.log_time_ns)
            .max()
            .ok_or(ReplayError::Empty)?;
        Ok(Self {
            first_ns,
            last_ns,
            rate,
        })
    }

    /// A schedule for a stream whose earliest log time is `first_ns` (its end not known yet).
    pub fn starting_at(first_ns: u64, rate: f64) -> Result<Self, ReplayError> {
        if !(rate.is_finite() && rate > 0.0) {
            return Err(ReplayError::BadRate(rate));
        }
        Ok(Self {
            first_ns,
            last_ns: first_ns,
            rate,
        })
    }

    /// Notes a message's log time, extending the pass (for a streamed schedule).
    pub fn extend_to(&mut self, log_time_ns: u64) {
        self.last_ns = self.last_ns.max(log_time_ns);
    }

    /// Nanoseconds after the replay's start at which a message logged at `log_time_ns` is sent.
    pub fn offset_ns(&self, log_time_ns: u64) -> u64 {
        (log_time_ns.saturating_sub(self.first_ns) as f64 / self.rate) as u64
    }

    /// Length of one pass, nanoseconds (at the rate). A loop starts its next pass one message
    /// period later, so the last and first message do not coincide.
    pub fn pass_ns(&self) -> u64 {
        self.offset_ns(self.last_ns)
    }
}

/// Sorts messages by log time, keeping file order among equal times (what a replay sends).
pub fn sort_for_replay(messages: &mut [Recorded]) {
    messages.sort_by_key(|m| m.log_time_ns);
}

/// How far ahead in log time [`Reorder`] reads before it lets a message go: messages of
/// different services reach the recorder (and the file) up to a wake-up apart, never seconds.
pub const REORDER_LAG_NS: u64 = 1_000_000_000;

/// Messages held at most by [`Reorder`], whatever their times (bounds memory on odd files).
pub const REORDER_CAP: usize = 100_000;

/// A message waiting in [`Reorder`]: ordered by log time, then by file position.
#[derive(Debug)]
struct Held {
    key: (u64, u64),
    message: Recorded,
}

impl PartialEq for Held {
    fn eq(&self, other: &Self) -> bool {
        self.key == other.key
    }
}
impl Eq for Held {}
impl PartialOrd for Held {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Held {
    fn cmp(&self, other: &Self) -> Ordering {
        self.key.cmp(&other.key)
    }
}

/// Puts a file's messages (file order) into log-time order as they stream, in bounded memory:
/// a message is let go once one at least [`REORDER_LAG_NS`] newer has been read (or more than
/// [`REORDER_CAP`] are held). The same order as [`sort_for_replay`] for any file whose messages
/// are less than the lag out of order; equal times keep file order.
#[derive(Debug, Default)]
pub struct Reorder {
    heap: BinaryHeap<Reverse<Held>>,
    read: u64,
    newest_ns: u64,
}

impl Reorder {
    /// Takes the next message of the file.
    pub fn push(&mut self, message: Recorded) {
        self.newest_ns = self.newest_ns.max(message.log_time_ns);
        self.heap.push(Reverse(Held {
            key: (message.log_time_ns, self.read),
            message,
        }));
        self.read += 1;
    }

    /// The next message in log-time order, if it can no longer be preceded by one still unread.
    pub fn pop_ready(&mut self) -> Option<Recorded> {
        let Reverse(first) = self.heap.peek()?;
        let ready = first.key.0.saturating_add(REORDER_LAG_NS) <= self.newest_ns
            || self.heap.len() > REORDER_CAP;
        if ready { self.pop() } else { None }
    }

    /// The next message in log-time order (at the end of the file: whatever is held).
    pub fn pop(&mut self) -> Option<Recorded> {
        self.heap.pop().map(|Reverse(h)| h.message)
    }

    /// Messages held.
    pub fn len(&self) -> usize {
        self.heap.len()
    }

    /// Whether none is held.
    pub fn is_empty(&self) -> bool {
        self.heap.is_empty()
    }

    /// The held messages, in no particular order (to open their publishers early).
    pub fn held(&self) -> impl Iterator<Item = &Recorded> {
        self.heap.iter().map(|Reverse(h)| &h.message)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinds::Kind;
    use std::sync::Arc;

    fn at(ns: u64) -> Recorded {
        Recorded {
            topic: Arc::from("t"),
            log_time_ns: ns,
            message: Kind::SimControl.default_message(),
        }
    }

    #[test]
    fn offsets_scale_with_rate() {
        let msgs = [at(1_000), at(3_000), at(11_000)];
        let s = Schedule::new(&msgs, 1.0).expect("schedule");
        assert_eq!(s.offset_ns(1_000), 0);
        assert_eq!(s.offset_ns(11_000), 10_000);
        let fast = Schedule::new(&msgs, 2.0).expect("schedule");
        assert_eq!(fast.offset_ns(11_000), 5_000);
        assert_eq!(fast.pass_ns(), 5_000);
        assert_eq!(Schedule::new(&msgs, 0.0), Err(ReplayError::BadRate(0.0)));
        assert_eq!(Schedule::new(&[], 1.0), Err(ReplayError::Empty));
    }

    #[test]
    fn a_streamed_schedule_equals_the_sorted_one() {
        let msgs = [at(1_000), at(3_000), at(11_000)];
        let whole = Schedule::new(&msgs, 2.0).expect("schedule");
        let mut s = Schedule::starting_at(1_000, 2.0).expect("schedule");
        for m in &msgs {
            s.extend_to(m.log_time_ns);
        }
        assert_eq!(s, whole);
        assert!(matches!(
            Schedule::starting_at(0, f64::NAN),
            Err(ReplayError::BadRate(_))
        ));
        assert!(Schedule::starting_at(0, -1.0).is_err());
    }

    #[test]
    fn reorder_gives_the_sorted_order_within_the_lag_and_holds_little() {
        let ms = 1_000_000u64;
        // 20 s of messages every 10 ms, each pair swapped, a few 300 ms late.
        let mut file = Vec::new();
        for i in 0..2_000u64 {
            let j = if i % 2 == 0 { i + 1 } else { i - 1 };
            let late = if i % 97 == 0 { 30 } else { 0 };
            let mut m = at(j.saturating_sub(late) * 10 * ms);
            m.topic = std::sync::Arc::from(format!("t{}", i % 3));
            file.push(m);
        }
        let mut want = file.clone();
        sort_for_replay(&mut want);
        let mut r = Reorder::default();
        let mut got = Vec::new();
        let mut most = 0;
        for m in file {
            r.push(m);
            most = most.max(r.len());
            while let Some(m) = r.pop_ready() {
                got.push(m);
            }
        }
        while let Some(m) = r.pop() {
            got.push(m);
        }
        assert_eq!(got, want);
        // About one lag of messages (100 at 10 ms), not the file.
        assert!(most <= 110, "{most}");
    }

    #[test]
    fn sorting_is_stable() {
        let mut m = vec![at(5), at(1), at(5), at(2)];
        m[0].topic = Arc::from("a");
        m[2].topic = Arc::from("b");
        sort_for_replay(&mut m);
        let order: Vec<(u64, &str)> = m.iter().map(|r| (r.log_time_ns, &*r.topic)).collect();
        assert_eq!(order, [(1, "t"), (2, "t"), (5, "a"), (5, "b")]);
    }
}
