//! Bus time: how long each exchange occupies the wire, and how many servos can be read in the
//! time a control period leaves after the goal write. Computed from the baud rate and the packet
//! sizes, not measured, so the budget is known before the first byte is sent.
//!
//! Direct: a READ of `L` bytes costs its request (8 bytes) and answer (`6 + L`) at the bus baud,
//! plus the servo's return delay and its processing time (22 us at delay 0, `reference/hardware.md`).
//! Through the ArbotiX: a SYNC_READ of `N` servos costs its request (`8 + N`) and answer
//! (`6 + N L`) at the host baud, plus the board's own READ of each servo on its 1 Mbps bus.

use crate::bus::Transport;
use hexapod_dynamixel as dxl;

/// The servos' processing time before answering a READ at return delay 0, microseconds.
pub const SERVO_READ_PROCESSING_US: f64 = 22.0;
/// The relay's own cost per servo of a SYNC_READ besides the servo's answer, microseconds
/// (*inferred*: an ATmega644p at 16 MHz switching direction and copying bytes).
pub const RELAY_OVERHEAD_PER_SERVO_US: f64 = 50.0;
/// What a silent servo costs the relay's SYNC_READ before it moves on, microseconds
/// (*inferred*: the board's own read timeout).
pub const RELAY_SILENT_SERVO_US: f64 = 3_000.0;
/// The servo-side baud rate behind the ArbotiX.
pub const RELAY_SERVO_BAUD: u32 = 1_000_000;
/// Bytes read per servo per state read: present position, speed, load, voltage, temperature.
pub const STATE_BLOCK_LEN: u8 = 8;

/// The bus's timing model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BusTiming {
    /// The transport.
    pub transport: Transport,
    /// The host link's baud.
    pub baud: u32,
    /// The servos' return delay, microseconds.
    pub return_delay_us: f64,
}

/// The return delay register value for a servo bus at `servo_baud`: one byte time, so that a
/// half-duplex adapter (or the relay) has turned its line around before the answer starts, and
/// no longer, since every microsecond is paid once per read.
pub fn return_delay_register(servo_baud: u32) -> u8 {
    let byte_us = dxl::wire_time_us(1, servo_baud.max(1));
    // Units of 2 us, rounded up, within the register's range.
    (byte_us / 2.0).ceil().clamp(0.0, 254.0) as u8
}

/// The status return level used while running: 1 answers PING and READ only, so writes cost no
/// answer time and never collide with the next request.
pub const STATUS_RETURN_LEVEL: u8 = 1;

impl BusTiming {
    /// The model for a transport at `baud` with the return delay register `return_delay`.
    pub fn new(transport: Transport, baud: u32, return_delay: u8) -> Self {
        Self {
            transport,
            baud,
            return_delay_us: 2.0 * f64::from(return_delay),
        }
    }

    /// Wire time of the SYNC_WRITE of goal positions (4 bytes each with moving speeds).
    pub fn goal_write_us(&self, servos: usize, with_speed: bool) -> f64 {
        let len = dxl::sync_write_len(if with_speed { 4 } else { 2 }, servos);
        dxl::wire_time_us(len, self.baud)
    }

    /// Time to read `length` bytes of `servos` servos.
    pub fn read_us(&self, servos: usize, length: u8) -> f64 {
        if servos == 0 {
            return 0.0;
        }
        let l = usize::from(length);
        match self.transport {
            Transport::Direct => {
                let (req, ans) = dxl::read_len(l);
                servos as f64
                    * (dxl::wire_time_us(req + ans, self.baud)
                        + self.return_delay_us
                        + SERVO_READ_PROCESSING_US)
            }
            Transport::Arbotix => {
                let (req, ans) = dxl::sync_read_len(l, servos);
                let (sreq, sans) = dxl::read_len(l);
                dxl::wire_time_us(req + ans, self.baud)
                    + servos as f64
                        * (dxl::wire_time_us(sreq + sans, RELAY_SERVO_BAUD)
                            + self.return_delay_us
                            + SERVO_READ_PROCESSING_US
                            + RELAY_OVERHEAD_PER_SERVO_US)
            }
        }
    }

    /// Time of one plain READ of `length` bytes of one servo (through the relay: forwarded).
    pub fn read_us_single(&self, length: u8) -> f64 {
        let (req, ans) = dxl::read_len(usize::from(length));
        let servo_side = match self.transport {
            Transport::Direct => 0.0,
            Transport::Arbotix => {
                dxl::wire_time_us(req + ans, RELAY_SERVO_BAUD) + RELAY_OVERHEAD_PER_SERVO_US
            }
        };
        dxl::wire_time_us(req + ans, self.baud)
            + servo_side
            + self.return_delay_us
            + SERVO_READ_PROCESSING_US
    }

    /// How many servos' `length` bytes can be read in `budget_us` (at most `max`).
    pub fn servos_readable_in(&self, budget_us: f64, length: u8, max: usize) -> usize {
        (0..=max)
            .rev()
            .find(|n| self.read_us(*n, length) <= budget_us)
            .unwrap_or(0)
    }

    /// Wire time of one full cycle: the goal write and a state read of `servos` servos.
    pub fn cycle_us(&self, servos: usize, with_speed: bool) -> f64 {
        self.goal_write_us(servos, with_speed) + self.read_us(servos, STATE_BLOCK_LEN)
    }
}

/// The read budget of one control period: what the period leaves after the goal write and a
/// safety margin (for the host's scheduling and the adapter's latency).
pub fn read_budget_us(timing: &BusTiming, period_us: f64, servos: usize, margin_us: f64) -> f64 {
    (period_us - timing.goal_write_us(servos, false) - margin_us).max(0.0)
}

/// How many servos' state blocks the driver reads per cycle on a healthy bus at `rate_hz`
/// (through the relay, one plain READ for error bits is kept free too).
pub fn reads_per_cycle(timing: &BusTiming, rate_hz: f64, margin_us: f64) -> usize {
    let period_us = 1e6 / rate_hz.max(1.0);
    let mut budget = read_budget_us(timing, period_us, 18, margin_us);
    if timing.transport == Transport::Arbotix {
        budget -= timing.read_us_single(1);
    }
    timing
        .servos_readable_in(budget, STATE_BLOCK_LEN, 18)
        .max(1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn return_delay_is_one_byte_time() {
        assert_eq!(return_delay_register(1_000_000), 5);
        assert_eq!(return_delay_register(57_600), 87);
    }

    #[test]
    fn direct_reads_all_18_in_a_50_hz_period_the_relay_does_not() {
        let direct = BusTiming::new(Transport::Direct, 1_000_000, 5);
        let relay = BusTiming::new(Transport::Arbotix, 115_200, 5);
        let b = |t: &BusTiming| read_budget_us(t, 20_000.0, 18, 2_000.0);
        assert_eq!(
            direct.servos_readable_in(b(&direct), STATE_BLOCK_LEN, 18),
            18
        );
        let n = relay.servos_readable_in(b(&relay), STATE_BLOCK_LEN, 18);
        assert!((4..18).contains(&n), "{n}");
        // Reading one more than the budget allows must not fit.
        assert!(relay.read_us(n + 1, STATE_BLOCK_LEN) > b(&relay));
    }

    #[test]
    fn goal_write_times_match_the_reference() {
        let direct = BusTiming::new(Transport::Direct, 1_000_000, 0);
        assert!((direct.goal_write_us(18, false) - 620.0).abs() < 1e-6);
        assert!((direct.goal_write_us(18, true) - 980.0).abs() < 1e-6);
        let relay = BusTiming::new(Transport::Arbotix, 115_200, 0);
        assert!((relay.goal_write_us(18, false) - 5381.9).abs() < 0.1);
    }
}
