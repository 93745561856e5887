//! A fake bus of AX-12A servos (and optionally the ArbotiX relay in front of them) for the tests:
//! the servo side of the wire, built on the crate's own codec, with faults that tests switch on
//! (silence, corrupted answers, error bits, low voltage). It runs in memory ([`FakePort`]) for
//! deterministic behaviour tests, or on a pseudo-terminal master in a thread ([`PtyPeer`]) so the
//! real serial path is exercised.

// Test scaffolding: a panic here is a failed test, which is what it should be.
#![allow(dead_code, clippy::expect_used, clippy::unwrap_used)]

use std::collections::BTreeMap;
use std::io::{Read, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use hexapod_dynamixel::{self as dxl, Decoded, Decoder, Instruction, inst, reg};
use hexapod_servo_bus::BytePort;

/// One emulated servo.
#[derive(Debug, Clone)]
pub struct FakeServo {
    pub table: [u8; 64],
    pub silent: bool,
    pub error: u8,
}

impl FakeServo {
    pub fn new(id: u8, position: u16) -> Self {
        let mut t = [0u8; 64];
        t[0..2].copy_from_slice(&12u16.to_le_bytes());
        t[reg::ID as usize] = id;
        t[reg::BAUD_RATE as usize] = 1;
        t[reg::RETURN_DELAY as usize] = 250;
        t[reg::CCW_ANGLE_LIMIT as usize..][..2].copy_from_slice(&1023u16.to_le_bytes());
        t[reg::STATUS_RETURN_LEVEL as usize] = 2;
        t[reg::MAX_TORQUE as usize..][..2].copy_from_slice(&1023u16.to_le_bytes());
        t[reg::TORQUE_LIMIT as usize..][..2].copy_from_slice(&1023u16.to_le_bytes());
        t[reg::GOAL_POSITION as usize..][..2].copy_from_slice(&position.to_le_bytes());
        t[reg::PRESENT_POSITION as usize..][..2].copy_from_slice(&position.to_le_bytes());
        t[reg::PRESENT_VOLTAGE as usize] = 120;
        t[reg::PRESENT_TEMPERATURE as usize] = 35;
        Self {
            table: t,
            silent: false,
            error: 0,
        }
    }

    pub fn u16(&self, addr: u8) -> u16 {
        u16::from_le_bytes([self.table[addr as usize], self.table[addr as usize + 1]])
    }

    /// Puts the horn at `position` (goal and present), as if moved by hand.
    pub fn write_position(&mut self, position: u16) {
        self.table[reg::GOAL_POSITION as usize..][..2].copy_from_slice(&position.to_le_bytes());
        self.table[reg::PRESENT_POSITION as usize..][..2].copy_from_slice(&position.to_le_bytes());
    }

    pub fn u8(&self, addr: u8) -> u8 {
        self.table[addr as usize]
    }

    fn write(&mut self, addr: u8, data: &[u8]) {
        for (k, b) in data.iter().enumerate() {
            if let Some(x) = self.table.get_mut(addr as usize + k) {
                *x = *b;
            }
        }
        // A servo with torque follows its goal at once (enough for these tests).
        if self.table[reg::TORQUE_ENABLE as usize] == 1 && self.u16(reg::TORQUE_LIMIT) > 0 {
            let g = self.u16(reg::GOAL_POSITION);
            self.table[reg::PRESENT_POSITION as usize..][..2].copy_from_slice(&g.to_le_bytes());
        }
    }

    /// Sets error bits; overload and overheating cut the torque like the AX-12A's shutdown mask.
    pub fn set_error(&mut self, bits: u8) {
        self.error = bits;
        if bits & 0x24 != 0 {
            self.table[reg::TORQUE_LIMIT as usize..][..2].copy_from_slice(&[0, 0]);
        }
    }
}

/// Everything the tests want to know about what the master sent.
#[derive(Debug, Default, Clone)]
pub struct Log {
    pub instructions: Vec<(u8, u8)>,
    pub sync_writes: Vec<(u8, u8)>,
    pub pings_to_relay: u32,
    pub reads_by_id: BTreeMap<u8, u32>,
}

/// The servos on one bus, optionally behind the ArbotiX relay.
#[derive(Debug)]
pub struct FakeBus {
    pub servos: BTreeMap<u8, FakeServo>,
    pub relay: bool,
    /// Corrupt one byte of every n-th answer (0: never).
    pub corrupt_every: u32,
    /// Prepend these bytes to every answer.
    pub garbage: Vec<u8>,
    /// Answer nothing at all.
    pub dead: bool,
    pub log: Log,
    answers: u32,
    decoder: Decoder,
}

impl FakeBus {
    /// The 18 PhantomX servos at `position`.
    pub fn phantomx(position: u16) -> Self {
        let servos = (1..=18)
            .map(|id| (id, FakeServo::new(id, position)))
            .collect();
        Self {
            servos,
            relay: false,
            corrupt_every: 0,
            garbage: Vec::new(),
            dead: false,
            log: Log::default(),
            answers: 0,
            decoder: Decoder::new(),
        }
    }

    pub fn servo(&mut self, id: u8) -> &mut FakeServo {
        self.servos.get_mut(&id).expect("no such fake servo")
    }

    fn answer(&mut self, id: u8, error: u8, params: &[u8], out: &mut Vec<u8>) {
        if self.dead {
            return;
        }
        self.answers += 1;
        out.extend_from_slice(&self.garbage);
        let start = out.len();
        dxl::status(id, error, params, out).expect("status");
        if self.corrupt_every > 0 && self.answers.is_multiple_of(self.corrupt_every) {
            let k = start + 5.min(out.len() - start - 1);
            out[k] ^= 0x5A;
        }
    }

    /// Takes the master's bytes, returns the answers on the wire.
    pub fn handle(&mut self, bytes: &[u8]) -> Vec<u8> {
        self.decoder.push(bytes);
        let mut out = Vec::new();
        while let Some(d) = self.decoder.next_packet() {
            let Decoded::Packet(p) = d else { continue };
            self.log.instructions.push((p.id, p.code));
            let Ok(ins) = p.instruction() else { continue };
            match ins {
                Instruction::SyncWrite(sw) => {
                    self.log.sync_writes.push((sw.address, sw.data_len));
                    for (id, data) in sw.entries() {
                        if let Some(s) = self.servos.get_mut(&id)
                            && !s.silent
                        {
                            s.write(sw.address, data);
                        }
                    }
                }
                Instruction::SyncRead {
                    address,
                    length,
                    ids,
                } if self.relay && p.id == dxl::BROADCAST_ID => {
                    let mut data = Vec::new();
                    for id in ids {
                        *self.log.reads_by_id.entry(*id).or_default() += 1;
                        match self.servos.get(id) {
                            Some(s) if !s.silent => {
                                let a = address as usize;
                                data.extend_from_slice(&s.table[a..a + length as usize]);
                            }
                            _ => data.extend(std::iter::repeat_n(0xFF, length as usize)),
                        }
                    }
                    self.answer(dxl::BROADCAST_ID, 0, &data, &mut out);
                }
                Instruction::Ping if self.relay => self.log.pings_to_relay += 1,
                _ if p.id == dxl::BROADCAST_ID => {}
                ins => {
                    let Some(s) = self.servos.get(&p.id).cloned() else {
                        continue;
                    };
                    if s.silent {
                        if let Instruction::Read { .. } = ins {
                            *self.log.reads_by_id.entry(p.id).or_default() += 1;
                        }
                        continue;
                    }
                    let level = s.u8(reg::STATUS_RETURN_LEVEL);
                    match ins {
                        Instruction::Ping => self.answer(p.id, s.error, &[], &mut out),
                        Instruction::Read { address, length } => {
                            *self.log.reads_by_id.entry(p.id).or_default() += 1;
                            let a = address as usize;
                            let data = s.table[a..(a + length as usize).min(64)].to_vec();
                            if level >= 1 {
                                self.answer(p.id, s.error, &data, &mut out);
                            }
                        }
                        Instruction::Write { address, data } => {
                            self.servo(p.id).write(address, data);
                            // A new ID moves the servo.
                            let new_id = self.servos[&p.id].u8(reg::ID);
                            if new_id != p.id
                                && let Some(moved) = self.servos.remove(&p.id)
                            {
                                self.servos.insert(new_id, moved);
                            }
                            if self.relay || level >= 2 {
                                self.answer(p.id, 0, &[], &mut out);
                            }
                        }
                        _ => {
                            if level >= 2 {
                                self.answer(p.id, 0x40, &[], &mut out);
                            }
                        }
                    }
                }
            }
        }
        let _ = inst::PING;
        out
    }
}

/// An in-memory port: answers appear as soon as the request is written; a timeout is instant.
#[derive(Debug, Clone)]
pub struct FakePort {
    pub bus: Arc<Mutex<FakeBus>>,
    rx: Vec<u8>,
}

impl FakePort {
    pub fn new(bus: FakeBus) -> (Self, Arc<Mutex<FakeBus>>) {
        let bus = Arc::new(Mutex::new(bus));
        (
            Self {
                bus: Arc::clone(&bus),
                rx: Vec::new(),
            },
            bus,
        )
    }
}

impl BytePort for FakePort {
    fn write_all(&mut self, bytes: &[u8]) -> std::io::Result<()> {
        let answer = self.bus.lock().expect("lock").handle(bytes);
        self.rx.extend(answer);
        Ok(())
    }

    fn read_some(&mut self, buf: &mut [u8], _timeout: Duration) -> std::io::Result<usize> {
        let n = buf.len().min(self.rx.len());
        buf[..n].copy_from_slice(&self.rx[..n]);
        self.rx.drain(..n);
        Ok(n)
    }

    fn discard_input(&mut self) -> std::io::Result<()> {
        self.rx.clear();
        Ok(())
    }
}

/// The fake bus on the master side of a pseudo-terminal, served by a thread.
pub struct PtyPeer {
    pub bus: Arc<Mutex<FakeBus>>,
    pub slave_path: String,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    // Kept open so the pty stays alive.
    _slave: serialport::TTYPort,
}

impl PtyPeer {
    pub fn start(bus: FakeBus) -> Self {
        let (mut master, slave) = serialport::TTYPort::pair().expect("pty pair");
        let slave_path = serialport::SerialPort::name(&slave).expect("slave path");
        serialport::SerialPort::set_timeout(&mut master, Duration::from_millis(5))
            .expect("timeout");
        let bus = Arc::new(Mutex::new(bus));
        let stop = Arc::new(AtomicBool::new(false));
        let (b, s) = (Arc::clone(&bus), Arc::clone(&stop));
        let thread = std::thread::spawn(move || {
            let mut buf = [0u8; 512];
            while !s.load(Ordering::Relaxed) {
                match master.read(&mut buf) {
                    Ok(n) if n > 0 => {
                        let answer = b.lock().expect("lock").handle(&buf[..n]);
                        if !answer.is_empty() {
                            let _ = master.write_all(&answer);
                            let _ = master.flush();
                        }
                    }
                    _ => {}
                }
            }
        });
        Self {
            bus,
            slave_path,
            stop,
            thread: Some(thread),
            _slave: slave,
        }
    }
}

impl Drop for PtyPeer {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
