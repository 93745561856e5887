//! An in-memory [`ServoLink`] of AX-12A servos for the unit tests of the rules: replies are
//! scripted by setting a servo's fields (silent, voltage, error bits), with no bytes and no port,
//! and every write is logged so a test can say what went to the bus.

use std::collections::BTreeMap;
use std::time::Duration;

use hexapod_dynamixel::reg;
use hexapod_types::RobotDescription;

use crate::bus::{BusCounters, BusError, Reply, Transport};
use crate::link::ServoLink;

/// One servo's registers, as far as the rules look at them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct MockServo {
    pub model: u16,
    pub position: u16,
    pub goal: u16,
    pub load: u16,
    pub voltage_dv: u8,
    pub temperature_c: u8,
    pub error: u8,
    pub torque: bool,
    pub torque_limit: u16,
    /// Answers nothing (unpowered, cable off).
    pub silent: bool,
    /// This many reads that cover the goal register answer corrupted (the rest of the table
    /// reads; `u32::MAX`: all of them).
    pub goal_unreadable: u32,
}

impl MockServo {
    fn table(&self) -> [u8; reg::TABLE_END as usize] {
        let mut t = [0u8; reg::TABLE_END as usize];
        let mut put16 = |at: u8, v: u16| {
            t[usize::from(at)..usize::from(at) + 2].copy_from_slice(&v.to_le_bytes());
        };
        put16(reg::MODEL_NUMBER, self.model);
        put16(reg::GOAL_POSITION, self.goal);
        put16(reg::TORQUE_LIMIT, self.torque_limit);
        put16(reg::PRESENT_POSITION, self.position);
        put16(reg::PRESENT_LOAD, self.load);
        t[usize::from(reg::TORQUE_ENABLE)] = u8::from(self.torque);
        t[usize::from(reg::PRESENT_VOLTAGE)] = self.voltage_dv;
        t[usize::from(reg::PRESENT_TEMPERATURE)] = self.temperature_c;
        t
    }
}

/// The servos of a robot behind an in-memory link.
#[derive(Debug, Clone)]
pub(crate) struct MockLink {
    pub transport: Transport,
    pub servos: BTreeMap<u8, MockServo>,
    pub counters: BusCounters,
    /// Every goal SYNC_WRITE, in order.
    pub goal_writes: Vec<Vec<(u8, u16, u16)>>,
    /// Every state-block read, by ID, in order.
    pub state_reads: Vec<u8>,
    /// Every read (single or of many), as `(id, address, length)`, in order.
    pub reads: Vec<(u8, u8, u8)>,
    /// Every other write (single or of many), as `(id, address)`, in order.
    pub writes: Vec<(u8, u8)>,
    /// Servos move to their goal at once (an ideal servo), so present = last goal.
    pub follow: bool,
    /// Every operation fails as a dead port would.
    pub port_dead: bool,
}

impl MockLink {
    /// The robot's 18 servos at `position`, 12.0 V, no errors, torque off.
    pub fn robot(robot: &RobotDescription, transport: Transport, position: u16) -> Self {
        let servo = MockServo {
            model: robot.servo.model_number,
            position,
            goal: position,
            load: 0,
            voltage_dv: 120,
            temperature_c: 35,
            error: 0,
            torque: false,
            torque_limit: 1023,
            silent: false,
            goal_unreadable: 0,
        };
        Self {
            transport,
            servos: robot.servo_ids().iter().map(|id| (*id, servo)).collect(),
            counters: BusCounters::default(),
            goal_writes: Vec::new(),
            state_reads: Vec::new(),
            reads: Vec::new(),
            writes: Vec::new(),
            follow: true,
            port_dead: false,
        }
    }

    /// The servo with `id`.
    pub fn servo(&mut self, id: u8) -> &mut MockServo {
        self.servos.entry(id).or_insert(MockServo {
            model: 12,
            position: 512,
            goal: 512,
            load: 0,
            voltage_dv: 120,
            temperature_c: 35,
            error: 0,
            torque: false,
            torque_limit: 1023,
            silent: true,
            goal_unreadable: 0,
        })
    }

    /// Sets every servo's supply reading.
    pub fn set_voltage_dv(&mut self, dv: u8) {
        for s in self.servos.values_mut() {
            s.voltage_dv = dv;
        }
    }

    fn dead(&mut self) -> Result<(), BusError> {
        if self.port_dead {
            self.counters.io_errors += 1;
            return Err(BusError::Io(std::io::Error::other("the mock port is dead")));
        }
        Ok(())
    }

    fn answer(&mut self, id: u8, address: u8, length: u8) -> Result<Reply, BusError> {
        self.counters.requests += 1;
        self.reads.push((id, address, length));
        let timeout_ms = 6;
        let Some(s) = self.servos.get_mut(&id).filter(|s| !s.silent) else {
            self.counters.timeouts += 1;
            return Err(BusError::Timeout { id, timeout_ms });
        };
        let (a, n) = (usize::from(address), usize::from(length));
        let goal = usize::from(reg::GOAL_POSITION);
        if s.goal_unreadable > 0 && a < goal + 2 && goal < a + n {
            s.goal_unreadable -= 1;
            self.counters.checksum_errors += 1;
            return Err(BusError::Corrupt { id });
        }
        let t = s.table();
        match t.get(a..a + n) {
            Some(d) => Ok(Reply::new(s.error, d)),
            None => Err(BusError::ShortAnswer {
                id,
                want: n,
                got: 0,
            }),
        }
    }
}

impl ServoLink for MockLink {
    fn transport(&self) -> Transport {
        self.transport
    }

    fn baud(&self) -> u32 {
        self.transport.default_baud()
    }

    fn reply_timeout(&self) -> Duration {
        self.transport.default_reply_timeout()
    }

    fn counters(&self) -> BusCounters {
        self.counters
    }

    fn probe(&mut self, id: u8) -> Result<u16, BusError> {
        self.dead()?;
        Ok(self.answer(id, reg::MODEL_NUMBER, 2)?.u16_at(0))
    }

    fn read(&mut self, id: u8, address: u8, length: u8) -> Result<Reply, BusError> {
        self.dead()?;
        self.answer(id, address, length)
    }

    fn read_each(
        &mut self,
        ids: &[u8],
        address: u8,
        length: u8,
        f: &mut dyn FnMut(usize, Result<Reply, BusError>) -> bool,
    ) -> Result<(), BusError> {
        self.dead()?;
        for (i, id) in ids.iter().enumerate() {
            if address == reg::PRESENT_POSITION {
                self.state_reads.push(*id);
            }
            let mut r = self.answer(*id, address, length);
            if self.transport == Transport::Arbotix {
                // The relay's SYNC_READ carries no error bits.
                r = r.map(|r| Reply::new(0, r.data()));
            }
            if !f(i, r) && self.transport == Transport::Direct {
                break;
            }
        }
        Ok(())
    }

    fn write(&mut self, id: u8, address: u8, data: &[u8]) -> Result<(), BusError> {
        self.dead()?;
        self.counters.requests += 1;
        self.writes.push((id, address));
        let follow = self.follow;
        let Some(s) = self.servos.get_mut(&id).filter(|s| !s.silent) else {
            return Ok(());
        };
        let v16 = || match data {
            [a, b, ..] => u16::from_le_bytes([*a, *b]),
            [a] => u16::from(*a),
            [] => 0,
        };
        match address {
            reg::GOAL_POSITION => {
                s.goal = v16();
                if follow {
                    s.position = s.goal;
                }
            }
            reg::TORQUE_LIMIT => s.torque_limit = v16(),
            reg::TORQUE_ENABLE => s.torque = data.first().is_some_and(|b| *b != 0),
            _ => {}
        }
        Ok(())
    }

    fn write_byte_all(&mut self, ids: &[u8], address: u8, value: u8) -> Result<(), BusError> {
        self.dead()?;
        self.counters.requests += 1;
        self.writes.extend(ids.iter().map(|id| (*id, address)));
        for id in ids {
            if let Some(s) = self.servos.get_mut(id).filter(|s| !s.silent)
                && address == reg::TORQUE_ENABLE
            {
                s.torque = value != 0;
            }
        }
        Ok(())
    }

    fn write_goals(&mut self, goals: &[(u8, u16, u16)], _with_speed: bool) -> Result<(), BusError> {
        self.dead()?;
        self.counters.requests += 1;
        self.goal_writes.push(goals.to_vec());
        let follow = self.follow;
        for (id, goal, _) in goals {
            if let Some(s) = self.servos.get_mut(id).filter(|s| !s.silent) {
                s.goal = *goal;
                if follow {
                    s.position = *goal;
                }
            }
        }
        Ok(())
    }
}
