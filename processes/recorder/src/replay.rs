//! When each recorded message is sent again: the original spacing of log times, scaled by a rate
//! factor, optionally looped. Pure arithmetic, so the replay binary only waits and sends.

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
    fn sorting_is_stable() {
        let mut m = vec![at(5), at(1), at(5), at(2)];
        m[0].topic = Arc::from("a");
        m[2].topic = Arc::from("b");
        sort_for_replay(&mut m);
        let order: Vec<(u64, &str)> = m.iter().map(|r| (r.log_time_ns, &*r.topic)).collect();
        assert_eq!(order, [(1, "t"), (2, "t"), (5, "a"), (5, "b")]);
    }
}
