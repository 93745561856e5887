//! The servo-level operations the servo bus's rules need, as a trait: the line between the
//! behaviour ([`crate::driver`], [`crate::core`]) and the wire ([`crate::bus`]).
//!
//! The rules ask for an operation (write the goals, read these servos' state blocks, write one
//! register) and get its reply or error back; how the operation becomes bytes, which transport
//! carries it, and the port and its timeouts are the link's business. [`Bus`] is the link on the
//! wire; the unit tests of the rules use an in-memory link of servos without any bytes, so a
//! rule's test scripts replies (a servo silent for N cycles, a voltage, error bits) directly.

use std::time::Duration;

use hexapod_dynamixel::{self as dxl, reg};

use crate::bus::{Bus, BusCounters, BusError, Reply, Transport};
use crate::port::BytePort;

/// One servo bus, seen as the operations on servos it performs.
pub trait ServoLink {
    /// How the bus is wired (the rules differ: no PING and no error bits in a relayed read).
    fn transport(&self) -> Transport;
    /// The host link's baud.
    fn baud(&self) -> u32;
    /// How long a silent servo costs one read.
    fn reply_timeout(&self) -> Duration;
    /// The line counters since start.
    fn counters(&self) -> BusCounters;
    /// Is `id` there? Its model number.
    fn probe(&mut self, id: u8) -> Result<u16, BusError>;
    /// READ `length` bytes from `address` of `id`.
    fn read(&mut self, id: u8, address: u8, length: u8) -> Result<Reply, BusError>;
    /// Reads `length` bytes from `address` of each of `ids`, calling `f(index, result)` for each
    /// in order; `f` returns false to stop early (the rest are not read).
    fn read_each(
        &mut self,
        ids: &[u8],
        address: u8,
        length: u8,
        f: &mut dyn FnMut(usize, Result<Reply, BusError>) -> bool,
    ) -> Result<(), BusError>;
    /// Writes `data` at `address` of `id` (no answer).
    fn write(&mut self, id: u8, address: u8, data: &[u8]) -> Result<(), BusError>;
    /// Writes one byte at `address` of every servo of `ids` in one SYNC_WRITE (no answer).
    fn write_byte_all(&mut self, ids: &[u8], address: u8, value: u8) -> Result<(), BusError>;
    /// Writes `(id, goal, speed)` goals in one SYNC_WRITE, with the moving speeds when
    /// `with_speed` (no answer).
    fn write_goals(&mut self, goals: &[(u8, u16, u16)], with_speed: bool) -> Result<(), BusError>;
}

impl<P: BytePort> ServoLink for Bus<P> {
    fn transport(&self) -> Transport {
        Bus::transport(self)
    }

    fn baud(&self) -> u32 {
        Bus::baud(self)
    }

    fn reply_timeout(&self) -> Duration {
        Bus::reply_timeout(self)
    }

    fn counters(&self) -> BusCounters {
        Bus::counters(self)
    }

    fn probe(&mut self, id: u8) -> Result<u16, BusError> {
        Bus::probe(self, id)
    }

    fn read(&mut self, id: u8, address: u8, length: u8) -> Result<Reply, BusError> {
        Bus::read(self, id, address, length)
    }

    fn read_each(
        &mut self,
        ids: &[u8],
        address: u8,
        length: u8,
        f: &mut dyn FnMut(usize, Result<Reply, BusError>) -> bool,
    ) -> Result<(), BusError> {
        match Bus::transport(self) {
            Transport::Direct => {
                for (i, id) in ids.iter().enumerate() {
                    match Bus::read(self, *id, address, length) {
                        Err(BusError::Io(e)) => return Err(BusError::Io(e)),
                        r => {
                            if !f(i, r) {
                                break;
                            }
                        }
                    }
                }
                Ok(())
            }
            // One SYNC_READ carries them all: stopping early saves nothing.
            Transport::Arbotix => Bus::read_many(self, ids, address, length, |i, r| {
                f(i, r);
            }),
        }
    }

    fn write(&mut self, id: u8, address: u8, data: &[u8]) -> Result<(), BusError> {
        Bus::write(self, id, address, data)
    }

    fn write_byte_all(&mut self, ids: &[u8], address: u8, value: u8) -> Result<(), BusError> {
        let v = [value];
        Bus::sync_write(self, address, 1, ids.iter().map(|id| (*id, &v[..])))
    }

    fn write_goals(&mut self, goals: &[(u8, u16, u16)], with_speed: bool) -> Result<(), BusError> {
        let mut tx = Vec::with_capacity(dxl::sync_write_len(4, goals.len()));
        if with_speed {
            dxl::sync_write_goal_and_speed(goals, &mut tx)?;
        } else {
            let g: Vec<(u8, u16)> = goals.iter().map(|(i, g, _)| (*i, *g)).collect();
            dxl::sync_write_u16(reg::GOAL_POSITION, &g, &mut tx)?;
        }
        Bus::send_raw(self, &tx)
    }
}
