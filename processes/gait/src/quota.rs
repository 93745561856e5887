//! How many legs may be in the air (thesis Table 4.1) and which combinations may (section 3.7).

use hexapod_types::LEGS;

use crate::workspace::SIDE_NEIGHBOURS;

/// Below this speed the body counts as not translating (m/s): the table's "|v| = 0".
pub const STILL_SPEED_M_S: f64 = 1e-4;
/// Below this yaw rate the body counts as not turning (rad/s): the table's "rot = 0".
pub const STILL_YAW_RAD_S: f64 = 1e-4;

/// Table 4.1: legs allowed in the air for a body speed (m/s) and yaw rate (rad/s), by magnitude.
pub fn quota(speed_m_s: f64, yaw_rate_rad_s: f64) -> u8 {
    let v_mm = speed_m_s.abs() * 1000.0;
    let rot_deg = yaw_rate_rad_s.abs().to_degrees();
    let still = speed_m_s.abs() < STILL_SPEED_M_S || !speed_m_s.is_finite();
    let not_turning = yaw_rate_rad_s.abs() < STILL_YAW_RAD_S || !yaw_rate_rad_s.is_finite();
    match (still, not_turning) {
        (true, _) if rot_deg < 5.0 || not_turning => 1,
        (true, _) if rot_deg < 18.0 => 2,
        (true, _) => 3,
        (false, true) if v_mm < 5.0 => 1,
        (false, true) if v_mm < 40.0 => 2,
        (false, true) => 3,
        (false, false) => 3,
    }
}

/// The lift rules: at most 3 legs in the air, never two neighbours on one side (LF-LM, LM-LR,
/// RF-RM, RM-RR), never both front legs (LF+RF) nor both rear legs (LR+RR).
pub fn lift_allowed(in_air: &[bool; LEGS]) -> bool {
    lift_allowed_in(in_air)
}

/// [`lift_allowed`] for legs as bits, leg `i` at bit `i`.
pub fn lift_allowed_mask(in_air: u8) -> bool {
    lift_allowed_in(&std::array::from_fn(|i| in_air & (1 << i) != 0))
}

fn lift_allowed_in(in_air: &[bool; LEGS]) -> bool {
    let n = in_air.iter().filter(|a| **a).count();
    n <= 3
        && SIDE_NEIGHBOURS
            .iter()
            .all(|&(a, b)| !(in_air[a] && in_air[b]))
        && !(in_air[0] && in_air[3])
        && !(in_air[2] && in_air[5])
}

#[cfg(test)]
mod tests {
    use super::*;

    const MM: f64 = 0.001;
    const DEG: f64 = std::f64::consts::PI / 180.0;

    #[test]
    fn table_4_1() {
        // |v| = 0
        assert_eq!(quota(0.0, 0.0), 1);
        assert_eq!(quota(0.0, 4.9 * DEG), 1);
        assert_eq!(quota(0.0, 5.1 * DEG), 2);
        assert_eq!(quota(0.0, -17.9 * DEG), 2);
        assert_eq!(quota(0.0, 18.1 * DEG), 3);
        // rot = 0
        assert_eq!(quota(4.9 * MM, 0.0), 1);
        assert_eq!(quota(-5.1 * MM, 0.0), 2);
        assert_eq!(quota(39.9 * MM, 0.0), 2);
        assert_eq!(quota(40.1 * MM, 0.0), 3);
        // both
        assert_eq!(quota(1.0 * MM, 1.0 * DEG), 3);
        assert_eq!(quota(-0.1, -0.5), 3);
        assert_eq!(quota(f64::NAN, 0.0), 1);
    }

    fn set(legs: &[usize]) -> [bool; LEGS] {
        let mut a = [false; LEGS];
        for &l in legs {
            a[l] = true;
        }
        a
    }

    #[test]
    fn lift_rules() {
        // LF LM LR RF RM RR = 0..6
        assert!(lift_allowed(&set(&[])));
        assert!(lift_allowed(&set(&[0, 4, 2])), "tripod LF RM LR");
        assert!(lift_allowed(&set(&[3, 1, 5])), "tripod RF LM RR");
        assert!(lift_allowed(&set(&[0, 5])), "diagonal");
        assert!(!lift_allowed(&set(&[0, 1])), "LF-LM neighbours");
        assert!(!lift_allowed(&set(&[1, 2])), "LM-LR neighbours");
        assert!(!lift_allowed(&set(&[3, 4])), "RF-RM neighbours");
        assert!(!lift_allowed(&set(&[4, 5])), "RM-RR neighbours");
        assert!(!lift_allowed(&set(&[0, 3])), "both front");
        assert!(!lift_allowed(&set(&[2, 5])), "both rear");
        assert!(!lift_allowed(&set(&[0, 2, 4, 1])), "four");
        // exhaustively: every allowed set has at most 3 legs and only the two tripods have 3
        let mut threes = 0;
        for bits in 0u32..64 {
            let a: [bool; LEGS] = std::array::from_fn(|i| bits & (1 << i) != 0);
            if lift_allowed(&a) && bits.count_ones() == 3 {
                threes += 1;
            }
        }
        assert_eq!(threes, 2);
    }
}
