//! The wire face: the plant's 18 servos as AX-12A on a Dynamixel Protocol 1.0 bus.
//!
//! [`Wire`] is the servos' side of the bus, pure like the plant: bytes in (with the time they
//! arrived), the servos' answers out (each with the servo's return delay), and the plant's servo
//! registers changed through [`Plant`]'s setters. Packets are decoded and status packets encoded
//! with `hexapod_dynamixel`, the stack's one codec, so this side and the servo-bus
//! process cannot disagree about framing.
//!
//! Each servo has the AX-12A control table of `reference/hardware.md` (model number 12, ID from the
//! robot description, EEPROM and RAM areas, read-only registers refused with the range bit) and
//! behaves as the ROBOTIS manual describes it:
//! - PING is always answered; READ at status return level 1 or 2; everything else only at level 2
//!   (the default). Broadcasts (ID 254) are executed and never answered; absent IDs are silent.
//! - Error bits in every status: voltage (supply outside the min/max registers), angle limit (a
//!   goal outside the CW/CCW limits, which is then not taken), overheating, range (a write past the
//!   table, to a read-only register or with a value out of range), checksum (a damaged packet for
//!   this ID, answered with the bit set and nothing else done), overload (latched by the plant
//!   until torque is enabled again), instruction (unknown instruction or bad parameters).
//! - REG_WRITE / ACTION with the Registered flag; SYNC_WRITE; FACTORY RESET (keeps the ID, so the
//!   robot's bus stays addressable: the only deliberate difference from a real servo).
//! - Injected faults ([`crate::fault`]): a silent servo answers nothing (PING included, and no
//!   checksum answer) and takes no write, unicast, broadcast or SYNC_WRITE, as if its cable were
//!   cut; its table still follows the plant, so it reads true once it answers again. An
//!   overloaded or overheated one answers with the bit set, its present temperature register
//!   hot for overheating, and torque enable 0 after the alarm shutdown; it takes its torque back
//!   only when torque enable is written 1 after the fault healed (the plant is told
//!   [`crate::fault::TorqueRecovery::Master`] by the process).
//! - A partial packet is dropped when the bus stays quiet for `partial_timeout_s` (the servo's
//!   receiver starts over), and the decoder resynchronises on `FF FF` inside garbage.
//!
//! With `arbotix` set it answers as the ArbotiX-M `ros` relay firmware in front of the servos
//! (ID 253 is the board, model 300): SYNC_READ 0x84 answered in one packet (0xFF bytes for an absent
//! servo), READ relayed, WRITE answered by the board with error 0 (one byte at LEN 4, else only the
//! first two bytes written), PING, REG_WRITE, ACTION and FACTORY RESET to servos dropped. A silent
//! servo's part of a SYNC_READ is 0xFF bytes, as an absent one's; a READ relayed to it gets
//! nothing; a WRITE to it is answered by the board (which cannot know) and not executed.

use hexapod_dynamixel::{self as protocol, Decoded, Decoder, Instruction, ProtocolError, reg};
use hexapod_types::{JOINTS, servo_error};

use crate::plant::Plant;
use crate::servo::SPEED_UNIT_DEG_S;

/// Bytes in the AX-12A's control table (addresses 0..49).
pub const TABLE_LEN: usize = reg::TABLE_END as usize;
/// The ArbotiX board's own ID.
pub const ARBOTIX_ID: u8 = protocol::ARBOTIX_ID;
/// The ArbotiX-M's model number.
pub const ARBOTIX_MODEL: u16 = 300;
/// The AX-12A's firmware version we report.
pub const FIRMWARE_VERSION: u8 = 24;

/// Options of the wire face.
#[derive(Debug, Clone, PartialEq)]
pub struct WireConfig {
    /// Answer as the ArbotiX-M relay (ID 253, SYNC_READ 0x84) instead of bare servos.
    pub arbotix: bool,
    /// A packet not completed within this time of quiet is dropped, seconds.
    pub partial_timeout_s: f64,
}

impl Default for WireConfig {
    fn default() -> Self {
        Self {
            arbotix: false,
            partial_timeout_s: 0.05,
        }
    }
}

/// One answer on the bus: the bytes and how long the servo waits before sending them.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Reply {
    /// The return delay, microseconds.
    pub delay_us: u32,
    /// One status packet.
    pub bytes: Vec<u8>,
}

/// Counters of what the bus saw.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct WireStats {
    /// Instruction packets taken.
    pub packets: u64,
    /// Damaged packets (bad checksum or framing).
    pub bad_packets: u64,
    /// Partial packets dropped after the quiet timeout.
    pub partial_dropped: u64,
    /// Status packets sent.
    pub replies: u64,
}

/// Which bytes of the table a master may write (false: read-only or reserved).
const WRITABLE: [bool; TABLE_LEN] = {
    let mut w = [false; TABLE_LEN];
    // EEPROM 3..=9 and 11..=18, RAM 24..=35 and 47..=49; the rest is read-only or reserved
    let ranges: [(usize, usize); 4] = [(3, 9), (11, 18), (24, 35), (47, 49)];
    let mut r = 0;
    while r < ranges.len() {
        let (a, b) = ranges[r];
        let mut i = a;
        while i <= b {
            w[i] = true;
            i += 1;
        }
        r += 1;
    }
    w
};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Registered {
    address: u8,
    len: u8,
    data: [u8; TABLE_LEN],
}

/// The servos' side of the bus.
#[derive(Debug, Clone)]
pub struct Wire {
    config: WireConfig,
    tables: [[u8; TABLE_LEN]; JOINTS],
    registered: [Option<Registered>; JOINTS],
    decoder: Decoder,
    last_rx_s: f64,
    stats: WireStats,
}

fn put_u16(t: &mut [u8; TABLE_LEN], address: u8, v: u16) {
    let a = usize::from(address);
    t[a] = (v & 0xFF) as u8;
    t[a + 1] = (v >> 8) as u8;
}

fn get_u16(t: &[u8; TABLE_LEN], address: u8) -> u16 {
    let a = usize::from(address);
    u16::from(t[a]) | (u16::from(t[a + 1]) << 8)
}

/// Register value with the AX-12A's direction bit 10 (set for CW, decreasing ticks).
fn signed_register(v: f64) -> u16 {
    let mag = v.abs().round().min(1023.0) as u16;
    if v < 0.0 { mag | 0x400 } else { mag }
}

impl Wire {
    /// The bus in front of `plant`'s servos, with their IDs from the robot description.
    pub fn new(plant: &Plant, config: WireConfig) -> Self {
        let ids = plant.description().servo_ids();
        let mut tables = [[0u8; TABLE_LEN]; JOINTS];
        for (i, t) in tables.iter_mut().enumerate() {
            *t = factory_table(ids[i]);
            // the plant's registers (a resumed plant's are not the factory's)
            if let Some(s) = plant.servo(i) {
                put_u16(t, reg::GOAL_POSITION, s.written_goal_tick());
                put_u16(t, reg::MOVING_SPEED, s.moving_speed);
                put_u16(t, reg::TORQUE_LIMIT, s.torque_limit);
                t[usize::from(reg::TORQUE_ENABLE)] = u8::from(s.torque_enabled());
            }
        }
        let mut w = Self {
            config,
            tables,
            registered: [None; JOINTS],
            decoder: Decoder::new(),
            last_rx_s: f64::NEG_INFINITY,
            stats: WireStats::default(),
        };
        w.refresh(plant);
        w
    }

    /// The counters.
    pub fn stats(&self) -> WireStats {
        self.stats
    }

    /// The control table of the servo at `index` (`leg * 3 + joint`), as a master would read it.
    pub fn table(&self, index: usize) -> Option<&[u8; TABLE_LEN]> {
        self.tables.get(index)
    }

    /// Takes `bytes` received at `now_s` (any clock, seconds) and returns the answers to every
    /// packet they complete, in order.
    pub fn receive(&mut self, plant: &mut Plant, bytes: &[u8], now_s: f64) -> Vec<Reply> {
        if self.decoder.buffered() > 0 && now_s - self.last_rx_s > self.config.partial_timeout_s {
            self.decoder.clear();
            self.stats.partial_dropped += 1;
        }
        self.last_rx_s = now_s;
        self.decoder.push(bytes);
        let mut replies = Vec::new();
        while let Some(d) = self.decoder.next_packet() {
            match d {
                Decoded::Packet(p) => {
                    self.stats.packets += 1;
                    self.refresh(plant);
                    self.handle(plant, &p, &mut replies);
                }
                Decoded::Error(e) => {
                    self.stats.bad_packets += 1;
                    if let ProtocolError::Checksum { id, .. } = e {
                        self.refresh(plant);
                        self.checksum_error(plant, id, &mut replies);
                    }
                }
            }
        }
        self.stats.replies += replies.len() as u64;
        replies
    }

    fn index_of(&self, id: u8) -> Option<usize> {
        self.tables
            .iter()
            .position(|t| t[usize::from(reg::ID)] == id)
    }

    /// Copies the plant's present values into the RAM area (a silent servo's too: what it would
    /// say if it answered).
    pub fn refresh(&mut self, plant: &Plant) {
        let states = plant.live_servo_states();
        for (i, t) in self.tables.iter_mut().enumerate() {
            let Some(s) = plant.servo(i) else { continue };
            put_u16(t, reg::PRESENT_POSITION, states.present_ticks[i]);
            put_u16(
                t,
                reg::PRESENT_SPEED,
                signed_register(s.speed_deg_s() / SPEED_UNIT_DEG_S),
            );
            put_u16(
                t,
                reg::PRESENT_LOAD,
                signed_register(f64::from(states.load[i])),
            );
            t[usize::from(reg::PRESENT_VOLTAGE)] = states.voltage_dv[i];
            t[usize::from(reg::PRESENT_TEMPERATURE)] = states.temperature_c[i];
            t[usize::from(reg::MOVING)] = u8::from(s.moving());
            t[usize::from(reg::TORQUE_ENABLE)] = u8::from(s.torque_enabled());
            t[usize::from(reg::REGISTERED)] = u8::from(self.registered[i].is_some());
        }
    }

    /// The error byte servo `i` reports: its lasting conditions plus `extra`.
    fn error_byte(&self, plant: &Plant, i: usize, extra: u8) -> u8 {
        let t = &self.tables[i];
        let mut e = extra;
        let v = t[usize::from(reg::PRESENT_VOLTAGE)];
        if v < t[usize::from(reg::MIN_VOLTAGE)] || v > t[usize::from(reg::MAX_VOLTAGE)] {
            e |= servo_error::VOLTAGE;
        }
        if t[usize::from(reg::PRESENT_TEMPERATURE)] > t[usize::from(reg::TEMPERATURE_LIMIT)] {
            e |= servo_error::OVERHEAT;
        }
        e | plant.servo_error_bits(i)
    }

    fn status_level(&self, i: usize) -> u8 {
        self.tables[i][usize::from(reg::STATUS_RETURN_LEVEL)]
    }

    fn delay_us(&self, i: usize) -> u32 {
        if self.config.arbotix {
            0
        } else {
            u32::from(self.tables[i][usize::from(reg::RETURN_DELAY)]) * 2
        }
    }

    fn reply(&self, out: &mut Vec<Reply>, i: usize, error: u8, params: &[u8]) {
        let id = self.tables[i][usize::from(reg::ID)];
        let mut bytes = Vec::with_capacity(protocol::OVERHEAD + params.len());
        if protocol::status(id, error, params, &mut bytes).is_ok() {
            out.push(Reply {
                delay_us: self.delay_us(i),
                bytes,
            });
        }
    }

    fn checksum_error(&mut self, plant: &Plant, id: u8, out: &mut Vec<Reply>) {
        if self.config.arbotix {
            // the relay drops damaged packets
            return;
        }
        if let Some(i) = self.index_of(id)
            && !plant.servo_silent(i)
            && self.status_level(i) >= 2
        {
            let id = self.tables[i][usize::from(reg::ID)];
            let mut bytes = Vec::new();
            if protocol::status(id, servo_error::CHECKSUM, &[], &mut bytes).is_ok() {
                out.push(Reply {
                    delay_us: self.delay_us(i),
                    bytes,
                });
            }
        }
    }

    fn handle(&mut self, plant: &mut Plant, p: &protocol::Packet, out: &mut Vec<Reply>) {
        let instruction = p.instruction();
        if p.id == protocol::BROADCAST_ID {
            self.broadcast(plant, instruction, out);
            return;
        }
        if self.config.arbotix {
            self.relay(plant, p.id, instruction, out);
            return;
        }
        let Some(i) = self.index_of(p.id) else {
            return;
        };
        if plant.servo_silent(i) {
            return;
        }
        self.unicast(plant, i, instruction, out);
    }

    fn unicast(
        &mut self,
        plant: &mut Plant,
        i: usize,
        instruction: Result<Instruction<'_>, ProtocolError>,
        out: &mut Vec<Reply>,
    ) {
        let level = self.status_level(i);
        match instruction {
            Ok(Instruction::Ping) => {
                let e = self.error_byte(plant, i, 0);
                self.reply(out, i, e, &[]);
            }
            Ok(Instruction::Read { address, length }) => {
                if level < 1 {
                    return;
                }
                let (a, n) = (usize::from(address), usize::from(length));
                if n == 0 || a + n > TABLE_LEN {
                    let e = self.error_byte(plant, i, servo_error::RANGE);
                    self.reply(out, i, e, &[]);
                } else {
                    let e = self.error_byte(plant, i, 0);
                    let data = self.tables[i][a..a + n].to_vec();
                    self.reply(out, i, e, &data);
                }
            }
            Ok(Instruction::Write { address, data }) => {
                let extra = self.write(plant, i, address, data);
                if level >= 2 {
                    let e = self.error_byte(plant, i, extra);
                    self.reply(out, i, e, &[]);
                }
            }
            Ok(Instruction::RegWrite { address, data }) => {
                let extra = self.check_write(i, address, data);
                if extra == 0 {
                    let mut r = Registered {
                        address,
                        len: data.len() as u8,
                        data: [0; TABLE_LEN],
                    };
                    r.data[..data.len()].copy_from_slice(data);
                    self.registered[i] = Some(r);
                    self.tables[i][usize::from(reg::REGISTERED)] = 1;
                }
                if level >= 2 {
                    let e = self.error_byte(plant, i, extra);
                    self.reply(out, i, e, &[]);
                }
            }
            Ok(Instruction::Action) => {
                let extra = self.action(plant, i);
                if level >= 2 {
                    let e = self.error_byte(plant, i, extra);
                    self.reply(out, i, e, &[]);
                }
            }
            Ok(Instruction::FactoryReset) => {
                self.factory_reset(plant, i);
                if level >= 2 {
                    let e = self.error_byte(plant, i, 0);
                    self.reply(out, i, e, &[]);
                }
            }
            // SYNC_WRITE is only valid broadcast; SYNC_READ is not an AX-12A instruction
            Ok(
                Instruction::SyncWrite(_) | Instruction::SyncRead { .. } | Instruction::Unknown(_),
            )
            | Err(_) => {
                if level >= 2 {
                    let e = self.error_byte(plant, i, servo_error::INSTRUCTION);
                    self.reply(out, i, e, &[]);
                }
            }
        }
    }

    fn broadcast(
        &mut self,
        plant: &mut Plant,
        instruction: Result<Instruction<'_>, ProtocolError>,
        out: &mut Vec<Reply>,
    ) {
        match instruction {
            Ok(Instruction::Write { address, data }) => {
                for i in 0..JOINTS {
                    self.write(plant, i, address, data);
                }
            }
            Ok(Instruction::RegWrite { address, data }) => {
                for i in 0..JOINTS {
                    if !plant.servo_silent(i) && self.check_write(i, address, data) == 0 {
                        let mut r = Registered {
                            address,
                            len: data.len() as u8,
                            data: [0; TABLE_LEN],
                        };
                        r.data[..data.len()].copy_from_slice(data);
                        self.registered[i] = Some(r);
                    }
                }
            }
            Ok(Instruction::Action) => {
                for i in 0..JOINTS {
                    self.action(plant, i);
                }
            }
            Ok(Instruction::SyncWrite(sw)) => {
                for (id, data) in sw.entries() {
                    if let Some(i) = self.index_of(id) {
                        self.write(plant, i, sw.address, data);
                    }
                }
            }
            Ok(Instruction::FactoryReset) => {
                for i in 0..JOINTS {
                    self.factory_reset(plant, i);
                }
            }
            Ok(Instruction::SyncRead {
                address,
                length,
                ids,
            }) if self.config.arbotix => {
                let n = usize::from(length);
                let mut data = Vec::with_capacity(n * ids.len());
                for id in ids {
                    let a = usize::from(address);
                    match self.index_of(*id) {
                        Some(i) if a + n <= TABLE_LEN && !plant.servo_silent(i) => {
                            data.extend_from_slice(&self.tables[i][a..a + n]);
                        }
                        _ => data.extend(core::iter::repeat_n(0xFF, n)),
                    }
                }
                let mut bytes = Vec::new();
                if protocol::encode_sync_read_answer(&data, &mut bytes).is_ok() {
                    out.push(Reply { delay_us: 0, bytes });
                }
            }
            // PING and READ to everyone would collide on a real bus: servos do not answer them
            _ => {}
        }
    }

    /// The ArbotiX `ros` firmware's handling of a packet for one ID.
    fn relay(
        &mut self,
        plant: &mut Plant,
        id: u8,
        instruction: Result<Instruction<'_>, ProtocolError>,
        out: &mut Vec<Reply>,
    ) {
        if id == ARBOTIX_ID {
            let params: Option<Vec<u8>> = match instruction {
                Ok(Instruction::Ping) => Some(Vec::new()),
                Ok(Instruction::Read { address, length }) => {
                    let mut board = [0u8; TABLE_LEN];
                    put_u16(&mut board, reg::MODEL_NUMBER, ARBOTIX_MODEL);
                    board[usize::from(reg::FIRMWARE)] = 1;
                    board[usize::from(reg::ID)] = ARBOTIX_ID;
                    let (a, n) = (usize::from(address), usize::from(length));
                    (a + n <= TABLE_LEN).then(|| board[a..a + n].to_vec())
                }
                _ => None,
            };
            if let Some(p) = params {
                let mut bytes = Vec::new();
                if protocol::status(ARBOTIX_ID, 0, &p, &mut bytes).is_ok() {
                    out.push(Reply { delay_us: 0, bytes });
                }
            }
            return;
        }
        let Some(i) = self.index_of(id) else {
            return;
        };
        match instruction {
            Ok(Instruction::Read { .. }) if !plant.servo_silent(i) => {
                self.unicast(plant, i, instruction, out);
            }
            Ok(Instruction::Write { address, data }) => {
                let n = if data.len() == 1 {
                    1
                } else {
                    2.min(data.len())
                };
                self.write(plant, i, address, &data[..n]);
                let mut bytes = Vec::new();
                if protocol::status(id, 0, &[], &mut bytes).is_ok() {
                    out.push(Reply { delay_us: 0, bytes });
                }
            }
            _ => {}
        }
    }

    /// The range bit if writing `data` at `address` of servo `i` is not allowed, else 0.
    fn check_write(&self, i: usize, address: u8, data: &[u8]) -> u8 {
        let a = usize::from(address);
        if data.is_empty() || a + data.len() > TABLE_LEN {
            return servo_error::RANGE;
        }
        let locked = self.tables[i][usize::from(reg::LOCK)] != 0;
        if (a..a + data.len()).any(|k| !WRITABLE[k] || (locked && k < 24)) {
            return servo_error::RANGE;
        }
        // values out of range, checked on a scratch copy of the table
        let mut t = self.tables[i];
        t[a..a + data.len()].copy_from_slice(data);
        let touches = |r: u8, len: usize| {
            let r = usize::from(r);
            a < r + len && r < a + data.len()
        };
        let bad_u16 = [
            reg::CW_ANGLE_LIMIT,
            reg::CCW_ANGLE_LIMIT,
            reg::MAX_TORQUE,
            reg::GOAL_POSITION,
            reg::MOVING_SPEED,
            reg::TORQUE_LIMIT,
        ]
        .iter()
        .any(|r| touches(*r, 2) && get_u16(&t, *r) > 1023);
        let bad_u8 = (touches(reg::ID, 1) && t[usize::from(reg::ID)] > 253)
            || (touches(reg::STATUS_RETURN_LEVEL, 1)
                && t[usize::from(reg::STATUS_RETURN_LEVEL)] > 2)
            || (touches(reg::TORQUE_ENABLE, 1) && t[usize::from(reg::TORQUE_ENABLE)] > 1)
            || (touches(reg::LED, 1) && t[usize::from(reg::LED)] > 1)
            || (touches(reg::LOCK, 1) && t[usize::from(reg::LOCK)] > 1)
            || (touches(reg::TEMPERATURE_LIMIT, 1) && t[usize::from(reg::TEMPERATURE_LIMIT)] > 150);
        if bad_u16 || bad_u8 {
            servo_error::RANGE
        } else {
            0
        }
    }

    /// Writes `data` at `address` of servo `i` and applies it to the plant; returns the
    /// instruction's error bits (range, angle limit). A silent servo never receives it.
    fn write(&mut self, plant: &mut Plant, i: usize, address: u8, data: &[u8]) -> u8 {
        if plant.servo_silent(i) {
            return 0;
        }
        let bad = self.check_write(i, address, data);
        if bad != 0 {
            return bad;
        }
        let a = usize::from(address);
        let old_goal = get_u16(&self.tables[i], reg::GOAL_POSITION);
        self.tables[i][a..a + data.len()].copy_from_slice(data);
        let touches = |r: u8, len: usize| {
            let r = usize::from(r);
            a < r + len && r < a + data.len()
        };
        let t = &mut self.tables[i];
        let mut error = 0;
        if touches(reg::GOAL_POSITION, 2) {
            let goal = get_u16(t, reg::GOAL_POSITION);
            let (cw, ccw) = (
                get_u16(t, reg::CW_ANGLE_LIMIT),
                get_u16(t, reg::CCW_ANGLE_LIMIT),
            );
            let wheel = cw == 0 && ccw == 0;
            if !wheel && (goal < cw || goal > ccw) {
                // refused: the servo keeps its previous goal
                put_u16(t, reg::GOAL_POSITION, old_goal);
                error |= servo_error::ANGLE_LIMIT;
            } else if !wheel {
                plant.set_goal_tick(i, goal);
            }
        }
        if touches(reg::MOVING_SPEED, 2) {
            plant.set_moving_speed(i, get_u16(t, reg::MOVING_SPEED));
        }
        if touches(reg::TORQUE_LIMIT, 2) {
            plant.set_torque_limit(i, get_u16(t, reg::TORQUE_LIMIT));
        }
        if touches(reg::MAX_TORQUE, 2) {
            // the EEPROM maximum is copied into the torque limit at power-on; here at once
            let m = get_u16(t, reg::MAX_TORQUE);
            if get_u16(t, reg::TORQUE_LIMIT) > m {
                put_u16(t, reg::TORQUE_LIMIT, m);
                plant.set_torque_limit(i, m);
            }
        }
        if touches(reg::TORQUE_ENABLE, 1) {
            plant.set_torque_enabled(i, t[usize::from(reg::TORQUE_ENABLE)] == 1);
        }
        error
    }

    fn action(&mut self, plant: &mut Plant, i: usize) -> u8 {
        if plant.servo_silent(i) {
            return 0;
        }
        match self.registered[i].take() {
            Some(r) => {
                self.tables[i][usize::from(reg::REGISTERED)] = 0;
                let data = r.data;
                self.write(plant, i, r.address, &data[..usize::from(r.len)])
            }
            None => 0,
        }
    }

    fn factory_reset(&mut self, plant: &mut Plant, i: usize) {
        if plant.servo_silent(i) {
            return;
        }
        let id = self.tables[i][usize::from(reg::ID)];
        let present = get_u16(&self.tables[i], reg::PRESENT_POSITION);
        self.tables[i] = factory_table(id);
        self.registered[i] = None;
        // torque off, as after power-up; the goal follows the horn so nothing jumps later
        put_u16(&mut self.tables[i], reg::GOAL_POSITION, present);
        plant.set_torque_enabled(i, false);
        plant.set_goal_tick(i, present);
        plant.set_moving_speed(i, 0);
        plant.set_torque_limit(i, 1023);
        self.refresh(plant);
    }
}

/// The AX-12A's table as it leaves the factory (hardware.md), with `id`.
fn factory_table(id: u8) -> [u8; TABLE_LEN] {
    let mut t = [0u8; TABLE_LEN];
    put_u16(&mut t, reg::MODEL_NUMBER, 12);
    t[usize::from(reg::FIRMWARE)] = FIRMWARE_VERSION;
    t[usize::from(reg::ID)] = id;
    t[usize::from(reg::BAUD_RATE)] = 1;
    t[usize::from(reg::RETURN_DELAY)] = 250;
    put_u16(&mut t, reg::CW_ANGLE_LIMIT, 0);
    put_u16(&mut t, reg::CCW_ANGLE_LIMIT, 1023);
    t[usize::from(reg::TEMPERATURE_LIMIT)] = 70;
    t[usize::from(reg::MIN_VOLTAGE)] = 60;
    t[usize::from(reg::MAX_VOLTAGE)] = 140;
    put_u16(&mut t, reg::MAX_TORQUE, 1023);
    t[usize::from(reg::STATUS_RETURN_LEVEL)] = 2;
    t[usize::from(reg::ALARM_LED)] = 36;
    t[usize::from(reg::SHUTDOWN)] = 36;
    t[26] = 1;
    t[27] = 1;
    t[28] = 32;
    t[29] = 32;
    put_u16(&mut t, reg::TORQUE_LIMIT, 1023);
    put_u16(&mut t, reg::PUNCH, 32);
    t
}
