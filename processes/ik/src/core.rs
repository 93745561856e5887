//! The IK process's event core: every rule of the `hexapod-ik` process, without a clock or I/O.
//!
//! It exists so that what the process does with a FootTargets (solve, stamp, report a fault) is
//! unit tested here and run unchanged by the binary, the in-process harness and the tests; the
//! binary only turns wake-ups into [`IkCore::on_feet`] calls and publishes what comes back.
//!
//! Rules:
//! - one JointTargets per FootTargets, the input's `seq` carried (so a gap downstream names the
//!   FootTargets that was lost) and its origin stamp carried, the publish stamp the caller's time;
//! - the gait should only send reachable targets, so any other status is a fault, reported once
//!   when a leg enters it (a leg that stays PROJECTED for a thousand samples is one fault, not a
//!   thousand; leaving to OK and coming back is a new one).

use hexapod_types::time::carried_origin;
use hexapod_types::{FootTargets, Header, JointTargets, LEGS, RobotDescription, leg_status};

use crate::{Ik, IkError, IkOptions};

/// What one FootTargets gives.
#[derive(Debug, Clone, PartialEq)]
pub struct IkOutput {
    /// To publish on `hexapod/ik/joints`.
    pub joints: JointTargets,
    /// Faults to report now (one line each, for the diagnostics), usually none.
    pub faults: Vec<String>,
}

/// The IK process's state: the limited IK and each leg's last reported status.
#[derive(Debug, Clone)]
pub struct IkCore {
    ik: Ik,
    leg_names: [String; LEGS],
    last_status: [u8; LEGS],
}

impl IkCore {
    /// The core for `desc` with `options` (refused if the options are not valid).
    pub fn new(desc: &RobotDescription, options: IkOptions) -> Result<Self, IkError> {
        options.validate()?;
        Ok(Self {
            ik: Ik::new(desc, options),
            leg_names: core::array::from_fn(|leg| desc.legs[leg].name.clone()),
            last_status: [leg_status::OK; LEGS],
        })
    }

    /// The IK the core drives.
    pub fn ik(&self) -> &Ik {
        &self.ik
    }

    /// Foot targets arrived; `now_ns` is the publish stamp (the caller's monotonic clock).
    pub fn on_feet(&mut self, targets: &FootTargets, now_ns: u64) -> IkOutput {
        let mut joints = self.ik.solve(targets);
        joints.header = Header {
            seq: targets.header.seq,
            stamp_ns: now_ns,
            origin_ns: carried_origin(&targets.header),
        };
        let mut faults = Vec::new();
        for (leg, &status) in joints.leg_status.iter().enumerate() {
            if status != leg_status::OK && status != self.last_status[leg] {
                faults.push(format!(
                    "{} target {}",
                    self.leg_names[leg],
                    leg_status::name(status)
                ));
            }
            self.last_status[leg] = status;
        }
        IkOutput { joints, faults }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn core() -> (IkCore, RobotDescription) {
        let desc = RobotDescription::phantomx();
        let core = IkCore::new(&desc, IkOptions::default()).expect("default options are valid");
        (core, desc)
    }

    /// Every foot at its default stance: all legs OK.
    fn standing(core: &IkCore) -> FootTargets {
        let desc = core.ik().description();
        let h = desc.stance.default_height_m;
        let mut t = FootTargets::default();
        for leg in 0..LEGS {
            let (r, b) = desc.stance_at(leg, h);
            t.feet_m[leg] = core
                .ik()
                .kinematics()
                .leg_to_body(leg, [r * b.cos(), r * b.sin(), -h]);
        }
        t
    }

    #[test]
    fn the_header_carries_seq_and_origin_and_takes_the_callers_stamp() {
        let (mut core, _) = core();
        let mut t = standing(&core);
        t.header = Header {
            seq: 41,
            stamp_ns: 1_000,
            origin_ns: 700,
        };
        let out = core.on_feet(&t, 5_000);
        assert_eq!(
            out.joints.header,
            Header {
                seq: 41,
                stamp_ns: 5_000,
                origin_ns: 700
            }
        );
        // No origin on the input: the input's own stamp is the origin.
        t.header.origin_ns = 0;
        assert_eq!(core.on_feet(&t, 6_000).joints.header.origin_ns, 1_000);
        assert!(out.faults.is_empty(), "{:?}", out.faults);
    }

    #[test]
    fn the_output_is_the_ik_solution() {
        let (mut core, desc) = core();
        let t = standing(&core);
        let mut ik = Ik::new(&desc, IkOptions::default());
        let want = ik.solve(&t);
        let got = core.on_feet(&t, 1).joints;
        assert_eq!(
            (got.goal_ticks, got.angles_rad, got.leg_status),
            (want.goal_ticks, want.angles_rad, want.leg_status)
        );
    }

    #[test]
    fn a_fault_is_reported_once_when_a_leg_enters_a_bad_status() {
        let (mut core, _) = core();
        let good = standing(&core);
        let mut far = good;
        far.feet_m[4] = [0.0, -2.0, -0.05]; // RM, far out sideways: projected
        assert!(core.on_feet(&good, 1).faults.is_empty());
        let first = core.on_feet(&far, 2);
        assert_eq!(first.joints.leg_status[4], leg_status::PROJECTED);
        assert_eq!(first.faults, vec!["RM target projected".to_string()]);
        for now in 3..50 {
            let again = core.on_feet(&far, now);
            assert!(again.faults.is_empty(), "{now}: {:?}", again.faults);
        }
        // Another bad status on the same leg is a new fault.
        let mut nan = good;
        nan.feet_m[4] = [f64::NAN; 3];
        assert_eq!(
            core.on_feet(&nan, 50).faults,
            vec!["RM target kept_last".to_string()]
        );
        // Back to OK (no fault), then bad again: reported again.
        assert!(core.on_feet(&good, 51).faults.is_empty());
        assert_eq!(core.on_feet(&far, 52).faults.len(), 1);
    }

    #[test]
    fn each_leg_reports_its_own_fault() {
        let (mut core, _) = core();
        let mut t = standing(&core);
        t.feet_m[0] = [f64::INFINITY, 0.0, 0.0];
        t.feet_m[5] = [f64::NAN, 0.0, 0.0];
        let out = core.on_feet(&t, 1);
        assert_eq!(
            out.faults,
            vec![
                "LF target kept_last".to_string(),
                "RR target kept_last".to_string()
            ]
        );
        assert!(core.on_feet(&t, 2).faults.is_empty());
    }

    #[test]
    fn invalid_options_are_refused() {
        let desc = RobotDescription::phantomx();
        let bad = IkOptions {
            smoothing: true,
            period_s: 0.0,
            ..IkOptions::default()
        };
        assert_eq!(IkCore::new(&desc, bad).err(), Some(IkError::BadPeriod(0.0)));
        let bad = IkOptions {
            preload: Some(crate::Preload {
                gain: 2.0,
                ..crate::Preload::default()
            }),
            ..IkOptions::default()
        };
        assert_eq!(IkCore::new(&desc, bad).err(), Some(IkError::BadPreload));
    }
}
