//! When to publish a motion command: on change, and at least at a minimum rate.
//!
//! Consumers (the gait) treat a silent command stream as a fault, and the recorder should see
//! every change at the time it happened, so every source sends a command the moment it changes
//! and repeats it at least every `max_period`. A source whose input changes far more often than
//! the gait runs (a gamepad's sticks, a few hundred reports a second) can also ask for a minimum
//! gap between sends ([`CommandGate::with_min_gap`]): a change inside the gap waits for the gap's
//! end, except a change to a stop, which always goes out at once. Pure: time comes in as
//! nanoseconds.

use hexapod_types::MotionCommand;

/// Decides whether a command is due.
#[derive(Debug, Clone)]
pub struct CommandGate {
    max_period_ns: u64,
    min_gap_ns: u64,
    last: Option<(MotionCommand, u64)>,
}

/// The payload of a command without its header, for comparing.
fn same(a: &MotionCommand, b: &MotionCommand) -> bool {
    a.velocity_m_s == b.velocity_m_s
        && a.yaw_rate_rad_s == b.yaw_rate_rad_s
        && a.height_rate_m_s == b.height_rate_m_s
        && a.mode == b.mode
        && a.flags == b.flags
}

impl CommandGate {
    /// Repeats unchanged commands every `max_period_ns` (50 ms for 20 Hz).
    pub fn new(max_period_ns: u64) -> Self {
        Self::with_min_gap(max_period_ns, 0)
    }

    /// As [`CommandGate::new`], and a change is sent no sooner than `min_gap_ns` after the last
    /// send unless it is a stop (the caller asks again later: the change is still a change then).
    pub fn with_min_gap(max_period_ns: u64, min_gap_ns: u64) -> Self {
        Self {
            max_period_ns,
            min_gap_ns,
            last: None,
        }
    }

    /// True (and remembered as sent) when `cmd` differs from the last one sent (and the minimum
    /// gap has passed or `cmd` is a stop) or the last one was sent `max_period_ns` or more
    /// before `now_ns`.
    pub fn due(&mut self, cmd: &MotionCommand, now_ns: u64) -> bool {
        let due = match &self.last {
            None => true,
            Some((last, at)) => {
                let since = now_ns.saturating_sub(*at);
                (!same(last, cmd) && (since >= self.min_gap_ns || cmd.is_stop()))
                    || since >= self.max_period_ns
            }
        };
        if due {
            self.last = Some((*cmd, now_ns));
        }
        due
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sends_on_change_and_repeats_at_the_period() {
        let mut g = CommandGate::new(50);
        let a = MotionCommand::default();
        let mut b = a;
        b.velocity_m_s[0] = 0.05;
        assert!(g.due(&a, 0));
        assert!(!g.due(&a, 10));
        assert!(g.due(&b, 20), "a change goes out at once");
        assert!(!g.due(&b, 69));
        assert!(g.due(&b, 70), "repeated 50 after the last send");
        let mut c = b;
        c.header.seq = 99;
        assert!(!g.due(&c, 80), "headers do not count as a change");
    }

    #[test]
    fn with_a_minimum_gap_a_change_waits_for_it_but_a_stop_does_not() {
        let mut g = CommandGate::with_min_gap(90, 10);
        let mut walk = MotionCommand::default();
        walk.velocity_m_s[0] = 0.05;
        let mut faster = walk;
        faster.velocity_m_s[0] = 0.06;
        assert!(g.due(&walk, 0));
        assert!(!g.due(&faster, 9), "inside the gap");
        assert!(
            g.due(&faster, 10),
            "at its end: the change is still a change"
        );
        assert!(g.due(&MotionCommand::stop(), 11), "a stop goes out at once");
        assert!(!g.due(&walk, 20));
        assert!(g.due(&walk, 21));
        assert!(!g.due(&walk, 110));
        assert!(g.due(&walk, 111), "the repeat is unchanged");
    }
}
