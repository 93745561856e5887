//! The warning rules: when a value on the dashboard is worth a yellow `!` or a red `X`.
//!
//! Each threshold is a named constant with the reason for its value, and each rule is a plain
//! function of the value, so the tests below pin every rule just under, at and over its
//! threshold. The AX-12A's numbers come from its control table (`reference/hardware.md`):
//! temperature limit 70 °C (address 11), voltage window 6.0..14.0 V (addresses 12-13), load
//! register 0..1023 per direction (address 40), and its status error bits.

use hexapod_types::servo_error;

/// How bad a value is. Ordered, so the worst of several is their `max`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Default)]
pub enum Level {
    /// Nothing to say.
    #[default]
    Ok,
    /// Worth a look: yellow, marked `!`.
    Warn,
    /// Act now: red, marked `X`.
    Critical,
}

impl Level {
    /// The text marker, so a monochrome terminal tells the levels apart: ` `, `!`, `X`.
    pub fn marker(self) -> char {
        match self {
            Level::Ok => ' ',
            Level::Warn => '!',
            Level::Critical => 'X',
        }
    }
}

/// Supply voltage under which a servo warns, tenths of a volt (10.5 V).
///
/// The PhantomX runs from a 3S LiPo (11.1 V nominal, 12.6 V full). 3.5 V a cell is where a
/// LiPo under load has little charge left: time to land the robot and charge.
pub const VOLTAGE_WARN_DV: u8 = 105;

/// Supply voltage under which a servo is critical, tenths of a volt (9.6 V).
///
/// 3.2 V a cell: below it a LiPo is being damaged, and the AX-12A (rated 9..12 V) loses the
/// torque to hold the body; the sag under load makes the servos brown out one by one.
pub const VOLTAGE_CRITICAL_DV: u8 = 96;

/// Temperature at and over which a servo warns, degrees Celsius.
///
/// 10 °C under the AX-12A's default temperature limit: a servo that climbs this far while
/// walking reaches the limit within minutes; rest it before it shuts itself down.
pub const TEMPERATURE_WARN_C: u8 = 60;

/// Temperature at and over which a servo is critical, degrees Celsius.
///
/// The AX-12A's default temperature limit (control table address 11 is 70): at it the servo
/// raises its overheating error and, with the default alarm shutdown, drops its torque.
pub const TEMPERATURE_CRITICAL_C: u8 = 70;

/// Load magnitude over which a servo warns, in the load register's units (of 1023).
///
/// 80 % of the register's full scale (1023 x 0.8 = 818.4): a leg held this hard for long
/// heats its servo, and a little more (a foot caught, a fall) trips the overload shutdown.
pub const LOAD_WARN: u16 = 818;

/// Full scale of the load register (`ServoStates::load`), for percentages.
pub const LOAD_FULL_SCALE: u16 = 1023;

/// Error bits that are critical: the servo stops holding (overload, overheating: the AX-12A's
/// default alarm shutdown drops the torque on these) or its supply is out of range.
///
/// The other bits (angle limit, range, checksum, instruction, and bit 7 that the AX-12A does
/// not define) say a packet was refused: the servo still holds its last goal, so they warn.
pub const CRITICAL_ERROR_BITS: u8 =
    servo_error::OVERLOAD | servo_error::OVERHEAT | servo_error::VOLTAGE;

/// Age of the latest message over which a stream counts as silent, nanoseconds (0.5 s).
///
/// Servo states, foot targets and commands come at 10..100 Hz, so half a second is many
/// missed messages, never one late message; it is also two refreshes of the default 4 Hz
/// dashboard, so a stream that died shows within half a second of its end and a live one
/// never flickers (the binary drains every subscriber right before it ticks).
pub const STREAM_SILENT_NS: u64 = 500_000_000;

/// Age of a process's latest Diagnostics over which the process counts as silent (3 s).
///
/// Every process reports once a second; three missed reports is a process that is gone or
/// stuck, not one whose report was a little late behind a busy loop.
pub const PROCESS_SILENT_NS: u64 = 3_000_000_000;

/// How long a new drop or fault keeps a process's row yellow, nanoseconds (10 s).
///
/// Long enough to be seen at a glance between two looks at the screen, short enough that a
/// single old hiccup does not leave the row yellow for the rest of the run.
pub const RECENT_TROUBLE_NS: u64 = 10_000_000_000;

/// The level of a servo's supply voltage (tenths of a volt).
pub fn voltage_level(voltage_dv: u8) -> Level {
    if voltage_dv < VOLTAGE_CRITICAL_DV {
        Level::Critical
    } else if voltage_dv < VOLTAGE_WARN_DV {
        Level::Warn
    } else {
        Level::Ok
    }
}

/// The level of a servo's temperature (degrees Celsius).
pub fn temperature_level(temperature_c: u8) -> Level {
    if temperature_c >= TEMPERATURE_CRITICAL_C {
        Level::Critical
    } else if temperature_c >= TEMPERATURE_WARN_C {
        Level::Warn
    } else {
        Level::Ok
    }
}

/// The load's magnitude in the register's units, whatever the sign or a corrupt value
/// (`i16::MIN` included).
pub fn load_magnitude(load: i16) -> u16 {
    load.unsigned_abs()
}

/// The load as a percentage of full scale (values past full scale show as over 100).
pub fn load_percent(load: i16) -> u32 {
    (u32::from(load_magnitude(load)) * 100 + u32::from(LOAD_FULL_SCALE) / 2)
        / u32::from(LOAD_FULL_SCALE)
}

/// The level of a servo's load (signed register value; the sign is only the direction).
pub fn load_level(load: i16) -> Level {
    if load_magnitude(load) > LOAD_WARN {
        Level::Warn
    } else {
        Level::Ok
    }
}

/// The level of a servo's status error bits.
pub fn error_level(error_bits: u8) -> Level {
    if error_bits & CRITICAL_ERROR_BITS != 0 {
        Level::Critical
    } else if error_bits != 0 {
        Level::Warn
    } else {
        Level::Ok
    }
}

/// One letter per error bit, lowest bit first, for a narrow cell: V(oltage), A(ngle limit),
/// H(eat), R(ange), C(hecksum), O(verload), I(nstruction), `?` for bit 7.
pub fn error_letters(error_bits: u8) -> String {
    const LETTERS: [(u8, char); 8] = [
        (servo_error::VOLTAGE, 'V'),
        (servo_error::ANGLE_LIMIT, 'A'),
        (servo_error::OVERHEAT, 'H'),
        (servo_error::RANGE, 'R'),
        (servo_error::CHECKSUM, 'C'),
        (servo_error::OVERLOAD, 'O'),
        (servo_error::INSTRUCTION, 'I'),
        (0x80, '?'),
    ];
    LETTERS
        .iter()
        .filter(|(bit, _)| error_bits & bit != 0)
        .map(|(_, c)| *c)
        .collect()
}

/// Whether a stream whose latest message arrived at `last_ns` (None: never) is silent at
/// `now_ns`, given its silence threshold. A message stamped after `now_ns` (a clock that went
/// back, a bad input) counts as fresh.
pub fn is_silent(last_ns: Option<u64>, now_ns: u64, threshold_ns: u64) -> bool {
    match last_ns {
        None => true,
        Some(t) => now_ns.saturating_sub(t) > threshold_ns,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn voltage_warns_under_10_5_and_is_critical_under_9_6() {
        assert_eq!(voltage_level(126), Level::Ok, "a full 3S pack");
        assert_eq!(voltage_level(106), Level::Ok);
        assert_eq!(voltage_level(105), Level::Ok, "10.5 V itself is still fine");
        assert_eq!(voltage_level(104), Level::Warn);
        assert_eq!(voltage_level(97), Level::Warn);
        assert_eq!(voltage_level(96), Level::Warn, "9.6 V itself warns");
        assert_eq!(voltage_level(95), Level::Critical);
        assert_eq!(voltage_level(0), Level::Critical);
        assert_eq!(voltage_level(255), Level::Ok);
    }

    #[test]
    fn temperature_warns_at_60_and_is_critical_at_the_servos_limit() {
        assert_eq!(temperature_level(25), Level::Ok);
        assert_eq!(temperature_level(59), Level::Ok);
        assert_eq!(temperature_level(60), Level::Warn);
        assert_eq!(temperature_level(61), Level::Warn);
        assert_eq!(temperature_level(69), Level::Warn);
        assert_eq!(temperature_level(70), Level::Critical);
        assert_eq!(temperature_level(71), Level::Critical);
        assert_eq!(temperature_level(255), Level::Critical);
    }

    #[test]
    fn load_warns_over_80_percent_in_either_direction() {
        assert_eq!(load_level(0), Level::Ok);
        assert_eq!(load_level(817), Level::Ok);
        assert_eq!(load_level(818), Level::Ok, "818 is 79.96 %");
        assert_eq!(load_level(819), Level::Warn);
        assert_eq!(load_level(-818), Level::Ok);
        assert_eq!(
            load_level(-819),
            Level::Warn,
            "the sign is the direction only"
        );
        assert_eq!(load_level(1023), Level::Warn);
        assert_eq!(
            load_level(i16::MIN),
            Level::Warn,
            "a corrupt value does not panic"
        );
        assert_eq!(load_level(i16::MAX), Level::Warn);
    }

    #[test]
    fn load_percent_rounds_and_survives_corrupt_values() {
        assert_eq!(load_percent(0), 0);
        assert_eq!(load_percent(1023), 100);
        assert_eq!(load_percent(-1023), 100);
        assert_eq!(load_percent(512), 50);
        assert_eq!(load_percent(819), 80);
        assert_eq!(load_percent(i16::MIN), 3203);
    }

    #[test]
    fn every_error_bit_has_its_level_and_letter() {
        let cases = [
            (servo_error::VOLTAGE, Level::Critical, "V"),
            (servo_error::ANGLE_LIMIT, Level::Warn, "A"),
            (servo_error::OVERHEAT, Level::Critical, "H"),
            (servo_error::RANGE, Level::Warn, "R"),
            (servo_error::CHECKSUM, Level::Warn, "C"),
            (servo_error::OVERLOAD, Level::Critical, "O"),
            (servo_error::INSTRUCTION, Level::Warn, "I"),
            (0x80, Level::Warn, "?"),
        ];
        for (bit, level, letter) in cases {
            assert_eq!(error_level(bit), level, "bit {bit:#04x}");
            assert_eq!(error_letters(bit), letter, "bit {bit:#04x}");
        }
        assert_eq!(error_level(0), Level::Ok);
        assert_eq!(error_letters(0), "");
        // A warning bit with a critical one is critical.
        assert_eq!(
            error_level(servo_error::CHECKSUM | servo_error::OVERLOAD),
            Level::Critical
        );
        assert_eq!(error_letters(0xff), "VAHRCOI?");
    }

    #[test]
    fn a_stream_is_silent_only_past_its_threshold() {
        let t = STREAM_SILENT_NS;
        assert!(is_silent(None, 0, t), "never heard of is silent");
        assert!(!is_silent(Some(1_000), 1_000, t));
        assert!(!is_silent(Some(1_000), 1_000 + t - 1, t));
        assert!(
            !is_silent(Some(1_000), 1_000 + t, t),
            "exactly at it is not"
        );
        assert!(is_silent(Some(1_000), 1_000 + t + 1, t));
        assert!(
            !is_silent(Some(5_000), 1_000, t),
            "a message from the future is fresh"
        );
    }

    #[test]
    fn levels_order_and_mark() {
        assert!(Level::Ok < Level::Warn && Level::Warn < Level::Critical);
        assert_eq!(Level::Warn.max(Level::Critical), Level::Critical);
        let marks: Vec<char> = [Level::Ok, Level::Warn, Level::Critical]
            .iter()
            .map(|l| l.marker())
            .collect();
        assert_eq!(marks, [' ', '!', 'X']);
    }
}
