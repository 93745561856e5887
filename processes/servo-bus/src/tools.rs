//! The owner's tools behind the subcommands: scan the bus, read and write registers, torque on or
//! off, change an ID. Plain functions over a [`Bus`], so they are tested with the fake bus and the
//! binary only prints what they return.

use crate::bus::{Bus, BusError, Transport};
use crate::port::BytePort;
use hexapod_dynamixel::{self as dxl, reg};

/// One servo found by [`scan`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Found {
    /// Its ID.
    pub id: u8,
    /// Model number (12 = AX-12A).
    pub model: u16,
    /// Present position, ticks.
    pub position: u16,
    /// Present voltage, tenths of a volt.
    pub voltage_dv: u8,
    /// Present temperature, degrees C.
    pub temperature_c: u8,
    /// Error bits of its answer (0 through the relay's SYNC_READ).
    pub error: u8,
}

/// Registers two bytes wide on the AX-12A (the low address of each pair).
pub const WIDE_REGISTERS: [u8; 11] = [
    reg::MODEL_NUMBER,
    reg::CW_ANGLE_LIMIT,
    reg::CCW_ANGLE_LIMIT,
    reg::MAX_TORQUE,
    reg::GOAL_POSITION,
    reg::MOVING_SPEED,
    reg::TORQUE_LIMIT,
    reg::PRESENT_POSITION,
    reg::PRESENT_SPEED,
    reg::PRESENT_LOAD,
    reg::PUNCH,
];

/// Read-only registers, which a write would not change.
pub const READ_ONLY: [u8; 10] = [0, 1, 2, 36, 38, 40, 42, 43, 44, 46];

/// Why a tool refused or failed.
#[derive(Debug, thiserror::Error)]
pub enum ToolError {
    /// The bus failed.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// A value does not fit its register.
    #[error("{value} does not fit register {address} ({width} byte{}, max {max})", if *.width == 1 { "" } else { "s" })]
    ValueTooLarge {
        /// The address.
        address: u8,
        /// The value given.
        value: u32,
        /// Register width in bytes.
        width: u8,
        /// The largest value.
        max: u32,
    },
    /// The register is read-only.
    #[error("register {0} is read-only")]
    ReadOnly(u8),
    /// The address is outside the AX-12A's control table.
    #[error("address {0} is outside the AX-12A control table (0..49)")]
    BadAddress(u8),
    /// An ID out of range.
    #[error("ID {0} is not a servo ID (0..253)")]
    BadId(u8),
    /// The new ID is taken.
    #[error("ID {0} already answers on this bus: choose a free one (`scan`)")]
    IdTaken(u8),
    /// The old ID does not answer.
    #[error("ID {0} does not answer: check its cable and power, or `scan` to find it")]
    NotFound(u8),
    /// The change did not take.
    #[error("ID {new} does not answer after the change; `scan` to see where the servo went")]
    NotChanged {
        /// The new ID.
        new: u8,
    },
}

/// The width of the register at `address` (1 or 2 bytes).
pub fn register_width(address: u8) -> u8 {
    if WIDE_REGISTERS.contains(&address) {
        2
    } else {
        1
    }
}

/// Reads the state of a found servo (model, position, voltage, temperature) from `id`.
fn describe<P: BytePort>(bus: &mut Bus<P>, id: u8, model: u16) -> Result<Found, BusError> {
    let r = bus.read(id, reg::PRESENT_POSITION, 8)?;
    Ok(Found {
        id,
        model,
        position: r.u16_at(0),
        voltage_dv: r.u8_at(6),
        temperature_c: r.u8_at(7),
        error: r.error,
    })
}

/// Looks for servos at every ID in `ids` (0..=253 for a full scan), calling `progress(id)`
/// before each so a person sees it move. Direct: PING, then reads. Through the relay: SYNC_READ
/// of the model number in batches (the relay drops PING), then reads.
pub fn scan<P: BytePort>(
    bus: &mut Bus<P>,
    ids: impl IntoIterator<Item = u8>,
    mut progress: impl FnMut(u8),
) -> Result<Vec<Found>, BusError> {
    let ids: Vec<u8> = ids.into_iter().filter(|id| *id <= dxl::MAX_ID).collect();
    let mut found = Vec::new();
    match bus.transport() {
        Transport::Direct => {
            for id in ids {
                progress(id);
                match bus.ping(id) {
                    Ok(_) => {}
                    Err(BusError::Io(e)) => return Err(BusError::Io(e)),
                    Err(_) => continue,
                }
                let model = bus.read(id, reg::MODEL_NUMBER, 2).map(|r| r.u16_at(0));
                match model.and_then(|m| describe(bus, id, m)) {
                    Ok(f) => found.push(f),
                    Err(BusError::Io(e)) => return Err(BusError::Io(e)),
                    // Answered PING but not READ: status return level 0. Report what we know.
                    Err(_) => found.push(Found {
                        id,
                        model: 0,
                        position: 0,
                        voltage_dv: 0,
                        temperature_c: 0,
                        error: 0,
                    }),
                }
            }
        }
        Transport::Arbotix => {
            // The board itself is 253: not a servo.
            let ids: Vec<u8> = ids
                .into_iter()
                .filter(|id| *id != dxl::ARBOTIX_ID)
                .collect();
            for batch in ids.chunks(60) {
                if let Some(first) = batch.first() {
                    progress(*first);
                }
                let mut models = Vec::new();
                bus.read_many(batch, reg::MODEL_NUMBER, 2, |i, r| {
                    if let Ok(r) = r {
                        models.push((batch[i], r.u16_at(0)));
                    }
                })?;
                for (id, model) in models {
                    let mut state = Found {
                        id,
                        model,
                        position: 0,
                        voltage_dv: 0,
                        temperature_c: 0,
                        error: 0,
                    };
                    bus.read_many(&[id], reg::PRESENT_POSITION, 8, |_, r| {
                        if let Ok(r) = r {
                            state.position = r.u16_at(0);
                            state.voltage_dv = r.u8_at(6);
                            state.temperature_c = r.u8_at(7);
                        }
                    })?;
                    found.push(state);
                }
            }
        }
    }
    Ok(found)
}

/// Reads `length` bytes from `address` of `id`.
pub fn read_register<P: BytePort>(
    bus: &mut Bus<P>,
    id: u8,
    address: u8,
    length: u8,
) -> Result<Vec<u8>, ToolError> {
    if id > dxl::MAX_ID {
        return Err(ToolError::BadId(id));
    }
    if address >= reg::TABLE_END {
        return Err(ToolError::BadAddress(address));
    }
    let mut out = Vec::new();
    match bus.transport() {
        Transport::Direct => out.extend_from_slice(bus.read(id, address, length)?.data()),
        Transport::Arbotix => {
            let mut res = Err(BusError::Timeout { id, timeout_ms: 0 });
            bus.read_many(&[id], address, length, |_, r| res = r)?;
            out.extend_from_slice(res?.data());
        }
    }
    Ok(out)
}

/// Writes `value` to the register at `address` of `id` (one or two bytes as the table says).
pub fn write_register<P: BytePort>(
    bus: &mut Bus<P>,
    id: u8,
    address: u8,
    value: u32,
) -> Result<(), ToolError> {
    if id > dxl::MAX_ID && id != dxl::BROADCAST_ID {
        return Err(ToolError::BadId(id));
    }
    if address >= reg::TABLE_END {
        return Err(ToolError::BadAddress(address));
    }
    if READ_ONLY.contains(&address) {
        return Err(ToolError::ReadOnly(address));
    }
    let width = register_width(address);
    let max = if width == 2 { 0xFFFF } else { 0xFF };
    if value > max {
        return Err(ToolError::ValueTooLarge {
            address,
            value,
            width,
            max,
        });
    }
    let bytes = (value as u16).to_le_bytes();
    let data = &bytes[..usize::from(width)];
    if id == dxl::BROADCAST_ID {
        // Broadcast as a SYNC_WRITE is not possible without IDs; a WRITE to 0xFE reaches all.
        let mut tx = Vec::new();
        dxl::write(id, address, data, &mut tx).map_err(BusError::from)?;
        bus.send_raw(&tx)?;
    } else {
        bus.write(id, address, data)?;
    }
    Ok(())
}

/// Torque on or off for `ids`, in one SYNC_WRITE. Before torque on, each servo's goal is set to
/// its present position, so nothing jumps to a stale goal; a servo that does not answer is left
/// without torque and named in the error.
pub fn torque<P: BytePort>(bus: &mut Bus<P>, ids: &[u8], on: bool) -> Result<(), ToolError> {
    if on {
        let mut present = Vec::with_capacity(ids.len());
        let mut missing = None;
        for id in ids {
            let mut r = Err(BusError::Timeout {
                id: *id,
                timeout_ms: 0,
            });
            match bus.transport() {
                Transport::Direct => r = bus.read(*id, reg::PRESENT_POSITION, 2),
                Transport::Arbotix => {
                    bus.read_many(&[*id], reg::PRESENT_POSITION, 2, |_, x| r = x)?;
                }
            }
            match r {
                Ok(r) => present.push((*id, r.u16_at(0))),
                Err(BusError::Io(e)) => return Err(BusError::Io(e).into()),
                Err(_) => missing = missing.or(Some(*id)),
            }
        }
        if !present.is_empty() {
            let mut tx = Vec::new();
            dxl::sync_write_u16(reg::GOAL_POSITION, &present, &mut tx).map_err(BusError::from)?;
            bus.send_raw(&tx)?;
            let ids: Vec<u8> = present.iter().map(|(id, _)| *id).collect();
            bus.sync_write(
                reg::TORQUE_ENABLE,
                1,
                ids.iter().map(|id| (*id, &[1u8][..])),
            )?;
        }
        return match missing {
            Some(id) => Err(ToolError::NotFound(id)),
            None => Ok(()),
        };
    }
    let v = [u8::from(on)];
    bus.sync_write(reg::TORQUE_ENABLE, 1, ids.iter().map(|id| (*id, &v[..])))?;
    Ok(())
}

fn answers<P: BytePort>(bus: &mut Bus<P>, id: u8) -> Result<bool, BusError> {
    let r = match bus.transport() {
        Transport::Direct => bus.ping(id).map(|_| ()),
        Transport::Arbotix => {
            let mut res = Err(BusError::Timeout { id, timeout_ms: 0 });
            bus.read_many(&[id], reg::MODEL_NUMBER, 2, |_, r| res = r.map(|_| ()))?;
            res
        }
    };
    match r {
        Ok(()) => Ok(true),
        Err(BusError::Io(e)) => Err(BusError::Io(e)),
        Err(_) => Ok(false),
    }
}

/// Changes a servo's ID from `old` to `new`, checking first that `old` answers and `new` is free,
/// and after that `new` answers.
pub fn set_id<P: BytePort>(bus: &mut Bus<P>, old: u8, new: u8) -> Result<(), ToolError> {
    for id in [old, new] {
        if id > dxl::MAX_ID {
            return Err(ToolError::BadId(id));
        }
    }
    if !answers(bus, old)? {
        return Err(ToolError::NotFound(old));
    }
    if old != new && answers(bus, new)? {
        return Err(ToolError::IdTaken(new));
    }
    bus.write(old, reg::ID, &[new])?;
    if !answers(bus, new)? {
        return Err(ToolError::NotChanged { new });
    }
    Ok(())
}
