//! hexapod-dynamixel: Dynamixel Protocol 1.0, the one codec of the stack, for both ends of the wire.
//!
//! The servo bus (the master, `hexapod-servo-bus`) encodes instruction packets and decodes status
//! packets; the sim-plant's wire face (the servos) decodes instruction packets and encodes status
//! packets. Both use this crate, so the two sides cannot drift apart, and neither process crate
//! imports the other. Everything here is pure: bytes in, bytes or packets out; no serial port, no
//! IPC, no clock, no panics on any input. The only dependency is `thiserror`.
//!
//! # What it offers
//!
//! | capability | items |
//! |---|---|
//! | framing constants | [`HEADER`], [`BROADCAST_ID`], [`MAX_ID`], [`ARBOTIX_ID`], [`MAX_PARAMS`], [`MAX_PACKET_LEN`], [`OVERHEAD`] |
//! | instruction codes, AX-12A control table | [`inst`], [`reg`] |
//! | checksum | [`checksum`], [`Packet::checksum`] |
//! | one packet, either kind | [`Packet`]: [`new`](Packet::new), [`parse`](Packet::parse), [`encode`](Packet::encode), [`to_bytes`](Packet::to_bytes), [`params`](Packet::params), [`error`](Packet::error), [`instruction`](Packet::instruction) |
//! | building instructions (master side) | [`ping`], [`read`], [`write()`], [`sync_write`], [`sync_write_u16`], [`sync_write_goal_and_speed`], [`instruction`] |
//! | answering (servo side) | [`status`], [`Instruction`], [`SyncWrite`] |
//! | the ArbotiX-M relay's SYNC_READ | [`sync_read_request`], [`SyncReadAnswer`], [`encode_sync_read_answer`] |
//! | a byte stream in any chunks | [`Decoder`], [`Decoded`], [`DecoderStats`] |
//! | wire sizes and times | [`BITS_PER_BYTE`], [`wire_time_us`], [`read_len`], [`sync_write_len`], [`sync_read_len`] |
//! | what is refused | [`ProtocolError`] (matchable, `Copy`) |
//! | goals never faster than the servo turns | [`limit::SlewLimit`], [`limit::GoalLimiter`] |
//!
//! # Framing and the checksum
//!
//! Instruction `FF FF ID LEN INST P1..Pn CHK`, status `FF FF ID LEN ERR P1..Pn CHK`, with
//! `LEN = n + 2` and `CHK = !(ID + LEN + INST/ERR + sum(P)) & 0xFF`. Both share one layout, so one
//! type, [`Packet`], carries either: `code` is the instruction of an instruction packet and the
//! error byte of a status packet. [`Packet::instruction`] interprets it as an instruction (servo
//! side), [`Packet::error`] as a status error (master side; the bits are those of
//! `hexapod_types::servo_error`).
//!
//! ```
//! use hexapod_dynamixel::{self as dxl, Packet};
//! // The e-manual's worked example `FF FF 01 05 03 0C 64 AA`: checksum DC.
//! assert_eq!(dxl::checksum(&[0x01, 0x05, 0x03, 0x0C, 0x64, 0xAA]), 0xDC);
//! let p = Packet::new(1, dxl::inst::WRITE, &[0x0C, 0x64, 0xAA]).unwrap();
//! assert_eq!((p.checksum(), p.wire_len(), p.length_byte()), (0xDC, 9, 5));
//! let (back, used) = Packet::parse(&p.to_bytes()).unwrap();
//! assert_eq!((back, used), (p, 9));
//! ```
//!
//! # Building packets (master side)
//!
//! ```
//! use hexapod_dynamixel::{self as dxl, reg};
//! let mut out = Vec::new();
//! // WRITE to ID 1 from address 12 the bytes 0x64 0xAA.
//! dxl::write(1, reg::MIN_VOLTAGE, &[0x64, 0xAA], &mut out).unwrap();
//! assert_eq!(out, [0xFF, 0xFF, 0x01, 0x05, 0x03, 0x0C, 0x64, 0xAA, 0xDC]);
//! out.clear();
//! dxl::ping(1, &mut out).unwrap();
//! dxl::read(1, reg::PRESENT_POSITION, 8, &mut out).unwrap();
//! // One SYNC_WRITE of goal positions for two servos, and one with moving speeds too.
//! dxl::sync_write_u16(reg::GOAL_POSITION, &[(1, 512), (2, 600)], &mut out).unwrap();
//! dxl::sync_write_goal_and_speed(&[(1, 512, 100), (2, 600, 0)], &mut out).unwrap();
//! // Any instruction by its code; bad arguments are typed errors, never panics.
//! dxl::instruction(1, dxl::inst::ACTION, &[], &mut out).unwrap();
//! assert_eq!(dxl::ping(255, &mut out), Err(dxl::ProtocolError::InvalidId(255)));
//! ```
//!
//! # Decoding a byte stream (either side)
//!
//! [`Decoder`] takes bytes as they arrive (any chunking), finds `FF FF`, checks the length and the
//! checksum, and hands out whole packets. A corrupted frame is reported once and scanning resumes
//! one byte after its header, so a real packet hidden behind a false `FF FF` is still found.
//! Skipped bytes and bad frames are counted, never fatal.
//!
//! ```
//! use hexapod_dynamixel::{Decoded, Decoder};
//! let mut d = Decoder::new();
//! d.push(&[0x13, 0xFF, 0xFF, 0x01, 0x02]); // garbage, then half a status packet
//! assert!(d.next_packet().is_none());
//! d.push(&[0x00, 0xFC]);
//! match d.next_packet() {
//!     Some(Decoded::Packet(p)) => assert_eq!((p.id, p.error(), p.params()), (1, 0, &[][..])),
//!     other => panic!("{other:?}"),
//! }
//! assert_eq!(d.stats().bytes_skipped, 1);
//! assert_eq!(d.buffered(), 0);
//! ```
//!
//! # Serving instructions (servo side)
//!
//! ```
//! use hexapod_dynamixel::{self as dxl, Decoded, Decoder, Instruction, reg};
//! let mut wire = Vec::new();
//! dxl::read(3, reg::PRESENT_POSITION, 2, &mut wire).unwrap(); // what the master sent
//! dxl::sync_write_u16(reg::GOAL_POSITION, &[(3, 700), (4, 300)], &mut wire).unwrap();
//! let mut d = Decoder::new();
//! d.push(&wire);
//! let (mut answer, mut goal) = (Vec::new(), None);
//! while let Some(Decoded::Packet(p)) = d.next_packet() {
//!     match p.instruction() {
//!         Ok(Instruction::Read { address, length }) if p.id == 3 => {
//!             assert_eq!((address, length), (36, 2));
//!             dxl::status(3, 0, &512u16.to_le_bytes(), &mut answer).unwrap();
//!         }
//!         Ok(Instruction::SyncWrite(sw)) => goal = sw.data_for(3).map(|d| d.to_vec()),
//!         _ => {}
//!     }
//! }
//! assert_eq!(answer, [0xFF, 0xFF, 0x03, 0x04, 0x00, 0x00, 0x02, 0xF6]);
//! assert_eq!(goal, Some(700u16.to_le_bytes().to_vec()));
//! ```
//!
//! # The ArbotiX-M relay
//!
//! The ArbotiX `ros` firmware adds a SYNC_READ (instruction `0x84` to ID `0xFE`, parameters
//! `[start, n, id1..idN]`) answered by one status packet from `0xFE` with `n` bytes per servo, `FF`
//! bytes for a servo that did not answer: [`sync_read_request`] and [`SyncReadAnswer`]; the servo
//! side of the relay is [`encode_sync_read_answer`].
//!
//! ```
//! use hexapod_dynamixel::{self as dxl, Packet, SyncReadAnswer, reg};
//! let mut req = Vec::new();
//! dxl::sync_read_request(reg::PRESENT_POSITION, 2, &[1, 2], &mut req).unwrap();
//! let mut ans = Vec::new(); // servo 1 at 512, servo 2 silent
//! dxl::encode_sync_read_answer(&[0x00, 0x02, 0xFF, 0xFF], &mut ans).unwrap();
//! let (p, _) = Packet::parse(&ans).unwrap();
//! let a = SyncReadAnswer::parse(&p, 2, &[1, 2]).unwrap();
//! let got: Vec<_> = a.entries().collect();
//! assert_eq!(got, [(1, Some(&[0x00, 0x02][..])), (2, None)]);
//! ```
//!
//! # Wire time
//!
//! Sizes of the exchanges and their time at a baud rate (8N1, 10 bits a byte), from which the
//! servo bus computes its read budget before the first byte is sent.
//!
//! ```
//! use hexapod_dynamixel as dxl;
//! // 18 goal positions in one SYNC_WRITE: 62 bytes, 0.62 ms at 1 Mbps.
//! assert_eq!(dxl::sync_write_len(2, 18), 62);
//! assert!((dxl::wire_time_us(62, 1_000_000) - 620.0).abs() < 1e-9);
//! assert_eq!(dxl::read_len(8), (8, 14));
//! assert_eq!(dxl::sync_read_len(8, 18), (26, 150));
//! ```
//!
//! # Why not rustypot
//!
//! `rustypot` 1.13 (Pollen Robotics) was checked (`cargo info rustypot`, its `dynamixel_protocol`
//! module) and not used for the master side: its reader takes a fixed 4-byte header and trusts it,
//! so one stray byte desynchronises the stream (no resync on `FF FF`), which is exactly the failure
//! this bus must survive; its errors are `Box<dyn Error>` that callers cannot match on; it panics on
//! some bad input (`assert_eq!` on the header, `unwrap` on sizes); its Protocol 1.0 SYNC_READ is
//! `0x82`, not the ArbotiX's `0x84`; it allocates per packet; it has no servo side, which the
//! sim-plant needs; and it brings clap, env_logger, log, signal-hook, num_enum and paste as
//! non-optional dependencies. The codec is small and fully tested here, so owning it is cheaper
//! than working around those.

use core::fmt;

/// The two header bytes that start every packet.
pub const HEADER: [u8; 2] = [0xFF, 0xFF];
/// The broadcast ID: every servo executes, none answers.
pub const BROADCAST_ID: u8 = 0xFE;
/// The highest ID a servo can have.
pub const MAX_ID: u8 = 0xFD;
/// The ID of the ArbotiX-M board itself under the `ros` firmware.
pub const ARBOTIX_ID: u8 = 0xFD;
/// The most parameters a packet can carry (`LEN` is one byte and counts two more).
pub const MAX_PARAMS: usize = 253;
/// The longest packet on the wire: header, ID, LEN, code, parameters, checksum.
pub const MAX_PACKET_LEN: usize = 2 + 1 + 1 + 1 + MAX_PARAMS + 1;
/// Bytes of a packet besides its parameters.
pub const OVERHEAD: usize = 6;

pub mod limit;

/// Instruction codes.
pub mod inst {
    /// Is anyone there? Answered even at status return level 0.
    pub const PING: u8 = 0x01;
    /// Read `length` bytes from `address`.
    pub const READ: u8 = 0x02;
    /// Write bytes from `address`.
    pub const WRITE: u8 = 0x03;
    /// Write, but only on ACTION.
    pub const REG_WRITE: u8 = 0x04;
    /// Run the registered write.
    pub const ACTION: u8 = 0x05;
    /// Back to factory settings (ID 1, 1 Mbps).
    pub const FACTORY_RESET: u8 = 0x06;
    /// Write the same registers of many servos in one packet (to [`super::BROADCAST_ID`]).
    pub const SYNC_WRITE: u8 = 0x83;
    /// The ArbotiX-M `ros` firmware's SYNC_READ (to [`super::BROADCAST_ID`]); not a servo instruction.
    pub const ARBOTIX_SYNC_READ: u8 = 0x84;
}

/// AX-12A control table addresses (see `reference/hardware.md`).
pub mod reg {
    /// Model number, 2 bytes (12 for the AX-12A).
    pub const MODEL_NUMBER: u8 = 0;
    /// Firmware version, 1 byte.
    pub const FIRMWARE: u8 = 2;
    /// ID, 1 byte.
    pub const ID: u8 = 3;
    /// Baud rate divisor, 1 byte: bps = 2_000_000 / (v + 1).
    pub const BAUD_RATE: u8 = 4;
    /// Return delay, 1 byte, units of 2 us.
    pub const RETURN_DELAY: u8 = 5;
    /// CW angle limit, 2 bytes.
    pub const CW_ANGLE_LIMIT: u8 = 6;
    /// CCW angle limit, 2 bytes.
    pub const CCW_ANGLE_LIMIT: u8 = 8;
    /// Temperature limit, 1 byte.
    pub const TEMPERATURE_LIMIT: u8 = 11;
    /// Minimum voltage, 1 byte, 0.1 V.
    pub const MIN_VOLTAGE: u8 = 12;
    /// Maximum voltage, 1 byte, 0.1 V.
    pub const MAX_VOLTAGE: u8 = 13;
    /// Maximum torque, 2 bytes.
    pub const MAX_TORQUE: u8 = 14;
    /// Status return level, 1 byte (0 PING only, 1 PING and READ, 2 all).
    pub const STATUS_RETURN_LEVEL: u8 = 16;
    /// Alarm LED error mask, 1 byte.
    pub const ALARM_LED: u8 = 17;
    /// Shutdown error mask, 1 byte.
    pub const SHUTDOWN: u8 = 18;
    /// Torque enable, 1 byte.
    pub const TORQUE_ENABLE: u8 = 24;
    /// LED, 1 byte.
    pub const LED: u8 = 25;
    /// Goal position, 2 bytes.
    pub const GOAL_POSITION: u8 = 30;
    /// Moving speed, 2 bytes.
    pub const MOVING_SPEED: u8 = 32;
    /// Torque limit, 2 bytes.
    pub const TORQUE_LIMIT: u8 = 34;
    /// Present position, 2 bytes.
    pub const PRESENT_POSITION: u8 = 36;
    /// Present speed, 2 bytes.
    pub const PRESENT_SPEED: u8 = 38;
    /// Present load, 2 bytes (bit 10 = CW).
    pub const PRESENT_LOAD: u8 = 40;
    /// Present voltage, 1 byte, 0.1 V.
    pub const PRESENT_VOLTAGE: u8 = 42;
    /// Present temperature, 1 byte, degrees C.
    pub const PRESENT_TEMPERATURE: u8 = 43;
    /// Registered, 1 byte.
    pub const REGISTERED: u8 = 44;
    /// Moving, 1 byte.
    pub const MOVING: u8 = 46;
    /// Lock, 1 byte.
    pub const LOCK: u8 = 47;
    /// Punch, 2 bytes.
    pub const PUNCH: u8 = 48;
    /// One past the last address of the AX-12A's table.
    pub const TABLE_END: u8 = 50;
}

/// What the codec refuses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum ProtocolError {
    /// More parameters than `LEN` can count.
    #[error("{0} parameters do not fit in one packet (at most 253)")]
    TooManyParams(usize),
    /// An ID that cannot be addressed (255) or cannot be a sender.
    #[error("ID {0} is not valid here (servos use 0..=253, 254 is broadcast)")]
    InvalidId(u8),
    /// The bytes do not start with `FF FF`.
    #[error("no FF FF header")]
    NoHeader,
    /// Fewer bytes than the packet's `LEN` announces.
    #[error("truncated packet: {need} bytes needed, {have} given")]
    Truncated {
        /// Bytes the packet needs.
        need: usize,
        /// Bytes there were.
        have: usize,
    },
    /// `LEN` below 2 (there is always a code and a checksum).
    #[error("LEN {0} is below the minimum of 2")]
    BadLength(u8),
    /// The checksum does not match.
    #[error(
        "checksum mismatch on a packet for ID {id}: computed {computed:#04x}, received {received:#04x}"
    )]
    Checksum {
        /// The packet's ID byte.
        id: u8,
        /// The checksum of the bytes received.
        computed: u8,
        /// The checksum byte received.
        received: u8,
    },
    /// An instruction whose parameters do not have the shape the instruction needs.
    #[error("instruction {instruction:#04x}: {problem}")]
    BadParams {
        /// The instruction code.
        instruction: u8,
        /// What is wrong.
        problem: &'static str,
    },
    /// A SYNC_WRITE entry of the wrong length, or a write with no data.
    #[error("data of {got} bytes where {want} were expected")]
    DataLength {
        /// Expected length.
        want: usize,
        /// Given length.
        got: usize,
    },
    /// A status packet from another ID than the one asked.
    #[error("answer from ID {got} while waiting for ID {want}")]
    WrongId {
        /// The ID asked.
        want: u8,
        /// The ID that answered.
        got: u8,
    },
}

/// The checksum of the bytes after the header up to the last parameter (ID, LEN, code, params).
pub fn checksum(body: &[u8]) -> u8 {
    !body.iter().fold(0u8, |acc, b| acc.wrapping_add(*b))
}

/// One packet, instruction or status: the ID, the code byte, and up to 253 parameters.
///
/// Fixed size and `Copy`, so decoding allocates nothing.
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct Packet {
    /// The servo's ID (or [`BROADCAST_ID`]).
    pub id: u8,
    /// The instruction (instruction packet) or the error byte (status packet).
    pub code: u8,
    len: u8,
    params: [u8; MAX_PARAMS],
}

impl fmt::Debug for Packet {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Packet")
            .field("id", &self.id)
            .field("code", &format_args!("{:#04x}", self.code))
            .field("params", &self.params())
            .finish()
    }
}

impl Packet {
    /// A packet with these fields; refuses more than [`MAX_PARAMS`] parameters and ID 255.
    pub fn new(id: u8, code: u8, params: &[u8]) -> Result<Self, ProtocolError> {
        if id == 0xFF {
            return Err(ProtocolError::InvalidId(id));
        }
        if params.len() > MAX_PARAMS {
            return Err(ProtocolError::TooManyParams(params.len()));
        }
        let mut p = Packet {
            id,
            code,
            len: params.len() as u8,
            params: [0; MAX_PARAMS],
        };
        p.params[..params.len()].copy_from_slice(params);
        Ok(p)
    }

    /// The parameters.
    pub fn params(&self) -> &[u8] {
        &self.params[..usize::from(self.len)]
    }

    /// The error byte of a status packet (bits in `hexapod_types::servo_error`).
    pub fn error(&self) -> u8 {
        self.code
    }

    /// The number of bytes of this packet on the wire.
    pub fn wire_len(&self) -> usize {
        OVERHEAD + usize::from(self.len)
    }

    /// The `LEN` byte.
    pub fn length_byte(&self) -> u8 {
        self.len + 2
    }

    /// The checksum this packet has on the wire.
    pub fn checksum(&self) -> u8 {
        let sum = self.params().iter().fold(
            self.id
                .wrapping_add(self.length_byte())
                .wrapping_add(self.code),
            |a, b| a.wrapping_add(*b),
        );
        !sum
    }

    /// Appends the packet's bytes to `out`.
    pub fn encode(&self, out: &mut Vec<u8>) {
        out.reserve(self.wire_len());
        out.extend_from_slice(&HEADER);
        out.extend_from_slice(&[self.id, self.length_byte(), self.code]);
        out.extend_from_slice(self.params());
        out.push(self.checksum());
    }

    /// The packet's bytes.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut v = Vec::with_capacity(self.wire_len());
        self.encode(&mut v);
        v
    }

    /// Parses one packet that starts at `bytes[0]`; returns it and the bytes it used.
    ///
    /// Unlike [`Decoder`] this does not search: the header must be first.
    pub fn parse(bytes: &[u8]) -> Result<(Packet, usize), ProtocolError> {
        if bytes.len() < 2 || bytes[..2] != HEADER {
            return Err(ProtocolError::NoHeader);
        }
        if bytes.len() < 4 {
            return Err(ProtocolError::Truncated {
                need: OVERHEAD,
                have: bytes.len(),
            });
        }
        let id = bytes[2];
        if id == 0xFF {
            return Err(ProtocolError::InvalidId(id));
        }
        let len = bytes[3];
        if len < 2 {
            return Err(ProtocolError::BadLength(len));
        }
        let total = 4 + usize::from(len);
        if bytes.len() < total {
            return Err(ProtocolError::Truncated {
                need: total,
                have: bytes.len(),
            });
        }
        let computed = checksum(&bytes[2..total - 1]);
        let received = bytes[total - 1];
        if computed != received {
            return Err(ProtocolError::Checksum {
                id,
                computed,
                received,
            });
        }
        let p = Packet::new(id, bytes[4], &bytes[5..total - 1])?;
        Ok((p, total))
    }

    /// Interprets this packet as an instruction (the servo side's view), checking its parameters.
    pub fn instruction(&self) -> Result<Instruction<'_>, ProtocolError> {
        let p = self.params();
        let bad = |problem| ProtocolError::BadParams {
            instruction: self.code,
            problem,
        };
        Ok(match self.code {
            inst::PING => Instruction::Ping,
            inst::READ => match p {
                [address, length] => Instruction::Read {
                    address: *address,
                    length: *length,
                },
                _ => return Err(bad("READ takes exactly address and length")),
            },
            inst::WRITE | inst::REG_WRITE => match p {
                [address, data @ ..] if !data.is_empty() => {
                    if self.code == inst::WRITE {
                        Instruction::Write {
                            address: *address,
                            data,
                        }
                    } else {
                        Instruction::RegWrite {
                            address: *address,
                            data,
                        }
                    }
                }
                _ => return Err(bad("WRITE takes an address and at least one byte")),
            },
            inst::ACTION => Instruction::Action,
            inst::FACTORY_RESET => Instruction::FactoryReset,
            inst::SYNC_WRITE => {
                let [address, data_len, entries @ ..] = p else {
                    return Err(bad("SYNC_WRITE takes address, length and entries"));
                };
                let stride = usize::from(*data_len) + 1;
                if *data_len == 0 || entries.is_empty() || entries.len() % stride != 0 {
                    return Err(bad("SYNC_WRITE entries are not (ID, L bytes) repeated"));
                }
                Instruction::SyncWrite(SyncWrite {
                    address: *address,
                    data_len: *data_len,
                    entries,
                })
            }
            inst::ARBOTIX_SYNC_READ => {
                let [address, length, ids @ ..] = p else {
                    return Err(bad("SYNC_READ takes start, length and IDs"));
                };
                if *length == 0 || ids.is_empty() {
                    return Err(bad("SYNC_READ needs a length and at least one ID"));
                }
                Instruction::SyncRead {
                    address: *address,
                    length: *length,
                    ids,
                }
            }
            other => Instruction::Unknown(other),
        })
    }
}

/// A decoded instruction, borrowing its data from the [`Packet`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Instruction<'a> {
    /// PING.
    Ping,
    /// READ `length` bytes from `address`.
    Read {
        /// First address.
        address: u8,
        /// Number of bytes.
        length: u8,
    },
    /// WRITE `data` from `address`.
    Write {
        /// First address.
        address: u8,
        /// Bytes to write.
        data: &'a [u8],
    },
    /// REG_WRITE `data` from `address` (runs on ACTION).
    RegWrite {
        /// First address.
        address: u8,
        /// Bytes to write.
        data: &'a [u8],
    },
    /// ACTION.
    Action,
    /// FACTORY RESET.
    FactoryReset,
    /// SYNC_WRITE.
    SyncWrite(SyncWrite<'a>),
    /// The ArbotiX SYNC_READ (0x84).
    SyncRead {
        /// First address.
        address: u8,
        /// Bytes per servo.
        length: u8,
        /// The servos, in answer order.
        ids: &'a [u8],
    },
    /// An instruction code this codec does not know (a servo answers it with the INSTRUCTION bit).
    Unknown(u8),
}

/// The body of a SYNC_WRITE: `address`, `data_len`, then `(id, data_len bytes)` repeated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SyncWrite<'a> {
    /// First address written.
    pub address: u8,
    /// Bytes written per servo.
    pub data_len: u8,
    entries: &'a [u8],
}

impl<'a> SyncWrite<'a> {
    /// Every `(id, data)` entry in packet order.
    pub fn entries(&self) -> impl Iterator<Item = (u8, &'a [u8])> + 'a {
        self.entries
            .chunks_exact(usize::from(self.data_len) + 1)
            .map(|c| (c[0], &c[1..]))
    }

    /// The data for servo `id`, if the packet has an entry for it (the servo side's question).
    pub fn data_for(&self, id: u8) -> Option<&'a [u8]> {
        self.entries().find(|(i, _)| *i == id).map(|(_, d)| d)
    }
}

fn check_target(id: u8) -> Result<(), ProtocolError> {
    if id > MAX_ID && id != BROADCAST_ID {
        Err(ProtocolError::InvalidId(id))
    } else {
        Ok(())
    }
}

/// Appends an instruction packet to `out`.
pub fn instruction(
    id: u8,
    code: u8,
    params: &[u8],
    out: &mut Vec<u8>,
) -> Result<(), ProtocolError> {
    check_target(id)?;
    Packet::new(id, code, params)?.encode(out);
    Ok(())
}

/// Appends a status packet (the servo side's answer) to `out`.
pub fn status(id: u8, error: u8, params: &[u8], out: &mut Vec<u8>) -> Result<(), ProtocolError> {
    check_target(id)?;
    Packet::new(id, error, params)?.encode(out);
    Ok(())
}

/// Appends a PING to `out`.
pub fn ping(id: u8, out: &mut Vec<u8>) -> Result<(), ProtocolError> {
    instruction(id, inst::PING, &[], out)
}

/// Appends a READ of `length` bytes from `address` to `out`.
pub fn read(id: u8, address: u8, length: u8, out: &mut Vec<u8>) -> Result<(), ProtocolError> {
    if length == 0 {
        return Err(ProtocolError::DataLength { want: 1, got: 0 });
    }
    instruction(id, inst::READ, &[address, length], out)
}

/// Appends a WRITE of `data` at `address` to `out`.
pub fn write(id: u8, address: u8, data: &[u8], out: &mut Vec<u8>) -> Result<(), ProtocolError> {
    if data.is_empty() {
        return Err(ProtocolError::DataLength { want: 1, got: 0 });
    }
    if data.len() > MAX_PARAMS - 1 {
        return Err(ProtocolError::TooManyParams(data.len() + 1));
    }
    let mut params = [0u8; MAX_PARAMS];
    params[0] = address;
    params[1..=data.len()].copy_from_slice(data);
    instruction(id, inst::WRITE, &params[..=data.len()], out)
}

/// Appends one SYNC_WRITE of `data_len` bytes per servo at `address` to `out`.
///
/// Each entry must have exactly `data_len` bytes and an ID in 0..=253.
pub fn sync_write<'e>(
    address: u8,
    data_len: u8,
    entries: impl IntoIterator<Item = (u8, &'e [u8])>,
    out: &mut Vec<u8>,
) -> Result<(), ProtocolError> {
    if data_len == 0 {
        return Err(ProtocolError::DataLength { want: 1, got: 0 });
    }
    let mut params = [0u8; MAX_PARAMS];
    params[0] = address;
    params[1] = data_len;
    let mut n = 2;
    for (id, data) in entries {
        if id > MAX_ID {
            return Err(ProtocolError::InvalidId(id));
        }
        if data.len() != usize::from(data_len) {
            return Err(ProtocolError::DataLength {
                want: usize::from(data_len),
                got: data.len(),
            });
        }
        let end = n + 1 + data.len();
        if end > MAX_PARAMS {
            return Err(ProtocolError::TooManyParams(end));
        }
        params[n] = id;
        params[n + 1..end].copy_from_slice(data);
        n = end;
    }
    if n == 2 {
        return Err(ProtocolError::BadParams {
            instruction: inst::SYNC_WRITE,
            problem: "a SYNC_WRITE needs at least one entry",
        });
    }
    instruction(BROADCAST_ID, inst::SYNC_WRITE, &params[..n], out)
}

/// Appends a SYNC_WRITE of one little-endian u16 per servo (goal positions, speeds).
pub fn sync_write_u16(
    address: u8,
    values: &[(u8, u16)],
    out: &mut Vec<u8>,
) -> Result<(), ProtocolError> {
    let mut data = [[0u8; 4]; MAX_PARAMS / 3];
    if values.len() > data.len() {
        return Err(ProtocolError::TooManyParams(2 + 3 * values.len()));
    }
    for (d, (_, v)) in data.iter_mut().zip(values) {
        d[..2].copy_from_slice(&v.to_le_bytes());
    }
    sync_write(
        address,
        2,
        values.iter().zip(&data).map(|((id, _), d)| (*id, &d[..2])),
        out,
    )
}

/// Appends a SYNC_WRITE of goal position and moving speed (4 bytes from address 30) per servo.
pub fn sync_write_goal_and_speed(
    values: &[(u8, u16, u16)],
    out: &mut Vec<u8>,
) -> Result<(), ProtocolError> {
    let mut data = [[0u8; 4]; MAX_PARAMS / 5];
    if values.len() > data.len() {
        return Err(ProtocolError::TooManyParams(2 + 5 * values.len()));
    }
    for (d, (_, goal, speed)) in data.iter_mut().zip(values) {
        d[..2].copy_from_slice(&goal.to_le_bytes());
        d[2..].copy_from_slice(&speed.to_le_bytes());
    }
    sync_write(
        reg::GOAL_POSITION,
        4,
        values
            .iter()
            .zip(&data)
            .map(|((id, _, _), d)| (*id, &d[..])),
        out,
    )
}

/// Appends the ArbotiX SYNC_READ request (0x84) for `length` bytes from `address` of `ids`.
pub fn sync_read_request(
    address: u8,
    length: u8,
    ids: &[u8],
    out: &mut Vec<u8>,
) -> Result<(), ProtocolError> {
    if length == 0 || ids.is_empty() {
        return Err(ProtocolError::BadParams {
            instruction: inst::ARBOTIX_SYNC_READ,
            problem: "SYNC_READ needs a length and at least one ID",
        });
    }
    if 2 + ids.len() > MAX_PARAMS || usize::from(length) * ids.len() > MAX_PARAMS {
        return Err(ProtocolError::TooManyParams(
            (2 + ids.len()).max(usize::from(length) * ids.len()),
        ));
    }
    if let Some(bad) = ids.iter().find(|id| **id > MAX_ID) {
        return Err(ProtocolError::InvalidId(*bad));
    }
    let mut params = [0u8; MAX_PARAMS];
    params[0] = address;
    params[1] = length;
    params[2..2 + ids.len()].copy_from_slice(ids);
    instruction(
        BROADCAST_ID,
        inst::ARBOTIX_SYNC_READ,
        &params[..2 + ids.len()],
        out,
    )
}

/// Appends the relay's answer to a SYNC_READ: one status packet from `0xFE`, error 0, `data`
/// being `n` bytes per servo in request order (`FF` bytes for a servo that did not answer).
pub fn encode_sync_read_answer(data: &[u8], out: &mut Vec<u8>) -> Result<(), ProtocolError> {
    status(BROADCAST_ID, 0, data, out)
}

/// The relay's answer to a SYNC_READ, split per servo.
#[derive(Debug, Clone, Copy)]
pub struct SyncReadAnswer<'a> {
    length: u8,
    ids: &'a [u8],
    data: &'a [u8],
}

impl<'a> SyncReadAnswer<'a> {
    /// Checks that `answer` is the relay's answer to a SYNC_READ of `length` bytes of `ids`.
    pub fn parse(answer: &'a Packet, length: u8, ids: &'a [u8]) -> Result<Self, ProtocolError> {
        if answer.id != BROADCAST_ID {
            return Err(ProtocolError::WrongId {
                want: BROADCAST_ID,
                got: answer.id,
            });
        }
        let want = usize::from(length) * ids.len();
        if answer.params().len() != want {
            return Err(ProtocolError::DataLength {
                want,
                got: answer.params().len(),
            });
        }
        Ok(Self {
            length,
            ids,
            data: answer.params(),
        })
    }

    /// `(id, Some(bytes))` for each servo that answered, `(id, None)` for one that did not (all `FF`).
    pub fn entries(&self) -> impl Iterator<Item = (u8, Option<&'a [u8]>)> + 'a {
        let ids = self.ids;
        self.data
            .chunks_exact(usize::from(self.length).max(1))
            .zip(ids.iter())
            .map(|(d, id)| (*id, (!d.iter().all(|b| *b == 0xFF)).then_some(d)))
    }
}

/// What the [`Decoder`] hands out.
// Boxing the packet would allocate per packet on the hot path; the value only lives briefly on
// the stack, so its size does not matter.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Decoded {
    /// A whole packet with a valid checksum.
    Packet(Packet),
    /// A frame that started with `FF FF` but was bad; scanning resumed after its header.
    Error(ProtocolError),
}

/// What the decoder has seen since it was created.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DecoderStats {
    /// Packets with a valid checksum.
    pub packets: u64,
    /// Bytes thrown away while looking for a header.
    pub bytes_skipped: u64,
    /// Frames with a bad checksum.
    pub checksum_errors: u64,
    /// Frames with an impossible `LEN` or ID.
    pub framing_errors: u64,
}

/// A streaming Protocol 1.0 decoder: push bytes in any chunks, take packets out.
///
/// The buffer never grows beyond [`MAX_PACKET_LEN`] plus what was pushed since the last take,
/// and every input, however broken, is consumed without panicking.
#[derive(Debug, Default, Clone)]
pub struct Decoder {
    buf: Vec<u8>,
    start: usize,
    stats: DecoderStats,
}

impl Decoder {
    /// An empty decoder.
    pub fn new() -> Self {
        Self {
            buf: Vec::with_capacity(2 * MAX_PACKET_LEN),
            start: 0,
            stats: DecoderStats::default(),
        }
    }

    /// Adds received bytes.
    pub fn push(&mut self, bytes: &[u8]) {
        if self.start > 0 && self.start >= self.buf.len() / 2 {
            self.buf.drain(..self.start);
            self.start = 0;
        }
        self.buf.extend_from_slice(bytes);
    }

    /// Forgets everything buffered (after a timeout, before a new request).
    pub fn clear(&mut self) {
        self.stats.bytes_skipped += (self.buf.len() - self.start) as u64;
        self.buf.clear();
        self.start = 0;
    }

    /// Bytes waiting in the buffer.
    pub fn buffered(&self) -> usize {
        self.buf.len() - self.start
    }

    /// The counters.
    pub fn stats(&self) -> DecoderStats {
        self.stats
    }

    /// The next packet or framing error, or `None` when more bytes are needed.
    pub fn next_packet(&mut self) -> Option<Decoded> {
        let pending = &self.buf[self.start..];
        // Find FF FF; a lone trailing FF may be the first half of a header.
        let Some(pos) = pending.windows(2).position(|w| w == HEADER) else {
            let keep = usize::from(pending.last() == Some(&0xFF));
            let skip = pending.len() - keep;
            self.stats.bytes_skipped += skip as u64;
            self.start += skip;
            return None;
        };
        self.stats.bytes_skipped += pos as u64;
        self.start += pos;
        // Extra FF bytes before the ID are part of the header (the ArbotiX accepts them too).
        let mut at = self.start + 2;
        while self.buf.get(at) == Some(&0xFF) {
            at += 1;
        }
        let extra = at - self.start - 2;
        if extra > 0 {
            self.stats.bytes_skipped += extra as u64;
            self.start += extra;
        }
        let frame = &self.buf[self.start..];
        match Packet::parse(frame) {
            Ok((p, used)) => {
                self.start += used;
                self.stats.packets += 1;
                Some(Decoded::Packet(p))
            }
            Err(ProtocolError::Truncated { .. }) => None,
            Err(e) => {
                match e {
                    ProtocolError::Checksum { .. } => self.stats.checksum_errors += 1,
                    _ => self.stats.framing_errors += 1,
                }
                // Resume one byte in: a real header may hide inside the bad frame.
                self.start += 1;
                self.stats.bytes_skipped += 1;
                Some(Decoded::Error(e))
            }
        }
    }
}

/// Bits on the wire per byte (8N1: start, 8 data, stop).
pub const BITS_PER_BYTE: u32 = 10;

/// Time to send `bytes` at `baud`, microseconds.
pub fn wire_time_us(bytes: usize, baud: u32) -> f64 {
    if baud == 0 {
        return f64::INFINITY;
    }
    bytes as f64 * f64::from(BITS_PER_BYTE) * 1e6 / f64::from(baud)
}

/// Bytes on the wire of a SYNC_WRITE of `data_len` bytes to `servos` servos.
pub fn sync_write_len(data_len: usize, servos: usize) -> usize {
    OVERHEAD + 2 + servos * (data_len + 1)
}

/// Bytes of a READ request and of its status answer for `length` bytes.
pub fn read_len(length: usize) -> (usize, usize) {
    (OVERHEAD + 2, OVERHEAD + length)
}

/// Bytes of an ArbotiX SYNC_READ request and of its answer for `length` bytes of `servos` servos.
pub fn sync_read_len(length: usize, servos: usize) -> (usize, usize) {
    (OVERHEAD + 2 + servos, OVERHEAD + length * servos)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn manual_worked_example_has_checksum_dc() {
        // `FF FF 01 05 03 0C 64 AA` + checksum: ~(01 + 05 + 03 + 0C + 64 + AA) = ~0x23 = 0xDC.
        assert_eq!(checksum(&[0x01, 0x05, 0x03, 0x0C, 0x64, 0xAA]), 0xDC);
        let mut out = Vec::new();
        write(1, 0x0C, &[0x64, 0xAA], &mut out).unwrap();
        assert_eq!(out, [0xFF, 0xFF, 0x01, 0x05, 0x03, 0x0C, 0x64, 0xAA, 0xDC]);
        let (p, used) = Packet::parse(&out).unwrap();
        assert_eq!(used, 9);
        assert_eq!(
            p.instruction().unwrap(),
            Instruction::Write {
                address: 0x0C,
                data: &[0x64, 0xAA]
            }
        );
    }
}
