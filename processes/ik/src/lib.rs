//! `hexapod_ik`: foot targets to joint angles and servo ticks for the PhantomX (thesis section 3.5).
//!
//! Input: [`hexapod_types::FootTargets`] (body frame, metres) from the gait planner. Output:
//! [`hexapod_types::JointTargets`]: joint angles relative to the servo centres (radians), goal ticks
//! always inside the robot description's hard limits, optional moving speeds, and a status per leg.
//! One output per input; the library holds no clock and does no I/O (the `hexapod-ik` binary maps
//! messages to [`Ik::solve`]).
//!
//! - [`Kinematics`]: frames (body <-> leg), forward kinematics, the thesis's closed-form IK
//!   (equations 3.2 to 3.10) without limits, leg points for drawing.
//! - [`Ik`]: the limited IK. Unreachable targets never give NaN or an out-of-limit tick: a target
//!   with a bearing goes to the nearest reachable point on that bearing
//!   ([`hexapod_types::leg_status::PROJECTED`]); NaN, infinite targets and targets behind the coxa
//!   keep the last good solution ([`hexapod_types::leg_status::KEPT_LAST`]); ticks are clamped to
//!   the hard limits as the very last step ([`hexapod_types::leg_status::CLAMPED`] if that changed
//!   one).
//! - [`smoothing`]: moving speeds so a leg's servos arrive together (thesis section 2.2), off by
//!   default.
//! - [`IkCore`]: the process's event core (FootTargets in; JointTargets with the header carried,
//!   and faults to report once per leg, out); [`reach`]: the workspace measurement behind
//!   `hexapod-ik reach`.
//!
//! ```
//! use hexapod_ik::{Ik, IkOptions};
//! use hexapod_types::{RobotDescription, leg_status};
//! let desc = RobotDescription::phantomx();
//! let mut ik = Ik::new(&desc, IkOptions::default());
//! // The thesis's CAD point: all three servos centred.
//! let foot = ik.kinematics().leg_to_body(1, [0.2094, 0.0, -0.1114]);
//! let s = ik.solve_leg(1, foot);
//! assert_eq!(s.status, leg_status::OK);
//! assert!(s.ticks.iter().all(|t| t.abs_diff(512) <= 1));
//! ```
//!
//! Error policy: the solver has no errors (every input has an answer and a status); [`IkError`]
//! covers what a person types (leg names, options).

pub mod core;
pub mod ik;
pub mod kinematics;
pub mod preload;
pub mod reach;
pub mod smoothing;

pub use crate::core::{IkCore, IkOutput};
pub use ik::{Ik, IkOptions, LegSolution};
pub use kinematics::{Kinematics, LegGeometry};
pub use preload::Preload;

use hexapod_types::RobotDescription;

/// What a caller can get wrong.
#[derive(Debug, Clone, thiserror::Error, PartialEq)]
pub enum IkError {
    /// The leg name is not one of the description's.
    #[error("unknown leg `{0}`: use one of LF, LM, LR, RF, RM, RR")]
    UnknownLeg(String),
    /// The preload's stiffness or gain is not usable.
    #[error("the preload needs a positive stall torque and compliance slope and a gain in 0..=1")]
    BadPreload,
    /// The smoothing period is not a positive number of seconds.
    #[error("control period {0} s is not a positive number of seconds")]
    BadPeriod(f64),
    /// A reach margin is negative or not a number.
    #[error("reach margins must be finite and not negative")]
    BadReachMargins,
    /// The reach depths are not an increasing range below 1 m with a step of at least 1 mm.
    #[error("depths must satisfy 0 < --from-m <= --to-m < 1 m with --step-m >= 0.001 m")]
    BadReachDepths,
}

/// The index of the leg called `name` (case-insensitive) in `desc`.
pub fn leg_by_name(desc: &RobotDescription, name: &str) -> Result<usize, IkError> {
    desc.leg_index(name)
        .ok_or_else(|| IkError::UnknownLeg(name.to_string()))
}

impl IkOptions {
    /// Checks the options (a period that is not a positive finite number is refused).
    pub fn validate(&self) -> Result<(), IkError> {
        if !(self.period_s > 0.0 && self.period_s.is_finite()) {
            return Err(IkError::BadPeriod(self.period_s));
        }
        match self.preload {
            Some(p) if !p.is_valid() => Err(IkError::BadPreload),
            _ => Ok(()),
        }
    }
}
