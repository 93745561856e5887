//! When to publish a motion command: on change, and at least at a minimum rate.
//!
//! Consumers (the gait) treat a silent command stream as a fault, and the recorder should see
//! every change at the time it happened, so every source sends a command the moment it changes
//! and repeats it at least every `max_period`. Pure: time comes in as nanoseconds.

use hexapod_types::MotionCommand;

/// Decides whether a command is due.
#[derive(Debug, Clone)]
pub struct CommandGate {
    max_period_ns: u64,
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
        Self {
            max_period_ns,
            last: None,
        }
    }

    /// True (and remembered as sent) when `cmd` differs from the last one sent or the last one
    /// was sent `max_period_ns` or more before `now_ns`.
    pub fn due(&mut self, cmd: &MotionCommand, now_ns: u64) -> bool {
        let due = match &self.last {
            None => true,
            Some((last, at)) => {
                !same(last, cmd) || now_ns.saturating_sub(*at) >= self.max_period_ns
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
}
