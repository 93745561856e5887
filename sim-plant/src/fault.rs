//! Servo faults injected by `hexapod/sim/control` ([`hexapod_types::sim_command::SERVO_FAULT`]):
//! a servo made silent, overloaded or overheated, and healed again, on both faces of the sim.
//!
//! What PhantomX owners report failing most is a servo dropping out: a cable or ID fault (it stops
//! answering), a load it cannot hold (overload) or heat (overheating). The dashboard (issue 18)
//! and leg-fault handling (issue 16) are tested against these. Each behaves as an AX-12A with its
//! factory settings would ([`crate::plant::Plant::set_servo_fault`] applies them):
//!
//! - [`Fault::Silent`]: no status packet to anything addressed to the servo (PING, READ, WRITE,
//!   its part of a SYNC_READ through the ArbotiX, a damaged packet's checksum answer), and no
//!   write reaches it (unicast, broadcast, SYNC_WRITE, joint targets on the services face). The
//!   services face reports it `online = 0` with its other readings frozen at what the bus last
//!   read ([`Reading`]). It is powered and only cut off, so it **keeps holding its last goal**
//!   (torque as it was): a loose cable does not drop a leg by itself.
//! - [`Fault::Overload`]: the overload bit in every status and in `error_bits`, and the alarm
//!   shutdown of the default mask (0x24, overload and overheating): torque off, so the joint goes
//!   limp under the body's weight. Torque enable reads 0. Writing it 1 while the fault lasts turns
//!   nothing on (the alarm cuts it again at once). The plant's own overload (a servo straining
//!   against a stop, [`crate::servo`]) is separate and stays latched as before; the bits show both.
//! - [`Fault::Overheat`]: the present temperature reads [`OVERHEAT_TEMPERATURE_C`] (75 degrees C,
//!   above the factory limit of [`TEMPERATURE_LIMIT_C`], 70), the overheating bit is set, and the
//!   alarm shutdown cuts torque as for an overload. The temperature is set at once, not warmed up
//!   to: the event stands for the moment the limit is crossed.
//! - Healing ([`Fault::None`]): the servo answers again and its temperature is normal at once (no
//!   cool-down: a scenario that wants one spaces its events); the injected bits clear by
//!   themselves, as an AX-12A's status shows its present condition. Its torque, cut by an alarm
//!   shutdown, does not come back by itself on a real servo ("after returning to a normal
//!   condition, it maintains the torque off status; to recover, Torque Enable needs to be set to
//!   1 again"): [`TorqueRecovery`] says who does it. On the wire the master does (the servo-bus
//!   does when the error bits clear: goal at the present position, torque limit, torque enable);
//!   on the services face, where the plant stands in for the servo-bus, the plant does the same
//!   at once (goal at where the horn stands, torque on), so a controller can take the leg back.
//! - A new fault replaces the servo's previous one (a torque cut stays cut); a RESET heals all.
//!
//! The torque limit register is left alone by the shutdown: newer ROBOTIS manuals say the
//! AX-12A sets it to 0, the plant's own overload never did, and the servo-bus rewrites both it and
//! torque enable when it recovers a servo, so either reading recovers the same way.

use hexapod_types::{servo_error, servo_fault};
use serde::{Deserialize, Serialize};

/// The present temperature an overheated servo reports, degrees Celsius.
pub const OVERHEAT_TEMPERATURE_C: u8 = 75;

/// The AX-12A's factory highest limit temperature (register 11), degrees Celsius.
pub const TEMPERATURE_LIMIT_C: u8 = 70;

/// One servo's injected fault.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Fault {
    /// Healthy.
    #[default]
    None,
    /// Stops answering; writes never reach it.
    Silent,
    /// Overload bit set, torque cut.
    Overload,
    /// Hot, overheating bit set, torque cut.
    Overheat,
}

impl Fault {
    /// The fault of a [`servo_fault`] code, `None` for an unknown code.
    pub fn from_code(code: u8) -> Option<Self> {
        match code {
            servo_fault::NONE => Some(Self::None),
            servo_fault::SILENT => Some(Self::Silent),
            servo_fault::OVERLOAD => Some(Self::Overload),
            servo_fault::OVERHEAT => Some(Self::Overheat),
            _ => None,
        }
    }

    /// The [`servo_fault`] code.
    pub fn code(self) -> u8 {
        match self {
            Self::None => servo_fault::NONE,
            Self::Silent => servo_fault::SILENT,
            Self::Overload => servo_fault::OVERLOAD,
            Self::Overheat => servo_fault::OVERHEAT,
        }
    }

    /// The status error bits the fault sets while it lasts.
    pub fn error_bits(self) -> u8 {
        match self {
            Self::Overload => servo_error::OVERLOAD,
            Self::Overheat => servo_error::OVERHEAT,
            Self::None | Self::Silent => 0,
        }
    }

    /// Whether the AX-12A's default alarm shutdown (overload, overheating) cuts torque for it.
    pub fn shuts_down(self) -> bool {
        self.error_bits() & (servo_error::OVERLOAD | servo_error::OVERHEAT) != 0
    }
}

/// What a bus last read of a servo: its columns of `ServoStates`, kept while it is silent.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Reading {
    /// Present position, ticks.
    pub present_tick: u16,
    /// The goal it holds, ticks.
    pub goal_tick: u16,
    /// Present load, register units, signed.
    pub load: i16,
    /// Present voltage, tenths of a volt.
    pub voltage_dv: u8,
    /// Present temperature, degrees Celsius.
    pub temperature_c: u8,
    /// Status error bits.
    pub error_bits: u8,
    /// 1 when torque was on.
    pub torque_enabled: u8,
}

/// One servo's injected state: part of the plant's dynamic state (and of its snapshot).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ServoFault {
    /// The fault in force.
    pub fault: Fault,
    /// While silent: the reading the services face goes on reporting.
    pub frozen: Option<Reading>,
    /// An injected alarm shutdown cut the servo's torque and nobody has turned it on since.
    pub torque_cut: bool,
}

/// Who gives a servo its torque back after an injected alarm shutdown has healed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum TorqueRecovery {
    /// The plant, at the heal (goal where the horn stands, torque on), as the servo-bus would:
    /// the services face and the in-process harness, where nothing can write torque enable.
    #[default]
    Plant,
    /// The master on the wire, by writing torque enable 1, as on a real AX-12A.
    Master,
}

/// Why a sim control message was not applied (the plant ignores it and goes on).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ControlError {
    /// A servo fault for an ID the robot description does not have.
    #[error("servo fault for ID {id} ignored: this robot has no such servo (its IDs are {ids})")]
    UnknownServo {
        /// The ID asked for.
        id: u8,
        /// The description's IDs, as text.
        ids: String,
    },
    /// A servo fault code not in [`servo_fault`].
    #[error(
        "servo fault code {code} for ID {id} ignored: unknown (0 none, 1 silent, 2 overload, \
         3 overheat)"
    )]
    UnknownFault {
        /// The servo's ID.
        id: u8,
        /// The code asked for.
        code: u8,
    },
    /// A terrain feature of an unknown kind, or with numbers that are not finite (or a length
    /// that is not positive).
    #[error(
        "terrain {kind} ignored: unknown kind, a number that is not finite or a length not above \
         1 mm (kinds: 0 flat, 1 step, 2 ramp, 3 bumps)"
    )]
    BadTerrain {
        /// The kind asked for.
        kind: u8,
    },
    /// A command not in [`hexapod_types::sim_command`].
    #[error(
        "sim command {0} ignored: unknown (1 floor_step, 2 floor_ramp, 3 reset, 4 servo_fault)"
    )]
    UnknownCommand(u8),
}

/// The description's servo IDs as a short text: `1..=18` when they are 1 to 18 in some order.
pub(crate) fn ids_text(ids: &[u8]) -> String {
    let mut sorted = ids.to_vec();
    sorted.sort_unstable();
    let contiguous = sorted.windows(2).all(|w| w[1] == w[0] + 1);
    match (sorted.first(), sorted.last()) {
        (Some(a), Some(b)) if contiguous && sorted.len() > 2 => format!("{a}..={b}"),
        _ => format!("{sorted:?}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_round_trip_and_only_overload_and_overheat_shut_down() {
        for (code, name) in servo_fault::NAMES {
            let f = Fault::from_code(code).expect(name);
            assert_eq!(f.code(), code);
        }
        assert_eq!(Fault::from_code(4), None);
        assert_eq!(Fault::from_code(255), None);
        assert!(Fault::Overload.shuts_down() && Fault::Overheat.shuts_down());
        assert!(!Fault::Silent.shuts_down() && !Fault::None.shuts_down());
        assert_eq!(Fault::Overheat.error_bits(), servo_error::OVERHEAT);
        assert_eq!(Fault::Silent.error_bits(), 0);
    }

    #[test]
    fn ids_are_named_as_a_range_when_they_are_one() {
        assert_eq!(ids_text(&[3, 1, 2]), "1..=3");
        assert_eq!(ids_text(&[1, 5, 2]), "[1, 2, 5]");
    }
}
