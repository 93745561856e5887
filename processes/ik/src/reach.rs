//! The legs' radial reach at a foot depth, measured the way the thesis measures its workspace
//! (section 3.6: "pushing the leg IK to its limit for discrete heights of 10 mm"): the IK's
//! solutions whose femur and tibia ticks stay a margin inside the hard limits on every leg.
//!
//! It exists so that a robot description's `[workspace] rows` can be produced for a new robot
//! (`hexapod-ik reach`) and checked against the IK, instead of being copied by hand. The margins
//! and the rounding of the rows ([`workspace_rows`]) live here too, so the tool's output is the
//! rule the tests check.

use hexapod_types::{LEGS, RobotDescription};

use crate::IkError;
use crate::kinematics::Kinematics;

/// How `hexapod-ik reach` turns the measured reach into `[workspace] rows`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReachOptions {
    /// Stay this many ticks inside every femur and tibia limit.
    pub margin_ticks: f64,
    /// Added to the measured inner radius, metres.
    pub inner_margin_m: f64,
    /// Taken from the measured outer radius, metres.
    pub outer_margin_m: f64,
    /// The smallest inner radius written (keeps feet out from under the body), metres.
    pub min_inner_m: f64,
    /// First foot depth below the coxa axis, metres.
    pub from_m: f64,
    /// Last foot depth, metres.
    pub to_m: f64,
    /// Depth step, metres.
    pub step_m: f64,
}

impl Default for ReachOptions {
    /// The margins the PhantomX file's rows were made with (its comment says so).
    fn default() -> Self {
        Self {
            margin_ticks: 8.0,
            inner_margin_m: 0.010,
            outer_margin_m: 0.015,
            min_inner_m: 0.070,
            from_m: 0.03,
            to_m: 0.15,
            step_m: 0.01,
        }
    }
}

impl ReachOptions {
    /// Checks the margins (finite, not negative) and the depths (`0 < from <= to < 1 m`, a step
    /// of at least 1 mm).
    pub fn validate(&self) -> Result<(), IkError> {
        let sane = |v: f64| v.is_finite() && v >= 0.0;
        if !(sane(self.margin_ticks)
            && sane(self.inner_margin_m)
            && sane(self.outer_margin_m)
            && sane(self.min_inner_m))
        {
            return Err(IkError::BadReachMargins);
        }
        if !(self.from_m > 0.0
            && self.to_m >= self.from_m
            && self.step_m >= 0.001
            && self.to_m < 1.0)
        {
            return Err(IkError::BadReachDepths);
        }
        Ok(())
    }
}

/// One depth of [`workspace_rows`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ReachRow {
    /// `[depth m, inner m, outer m]`, ready for the robot file.
    Row([f64; 3]),
    /// Some leg cannot reach this depth within the tick margin: no row.
    OutOfReach(f64),
    /// The radial margins leave no room at this depth: no row.
    NoRoom(f64),
}

/// The `[workspace] rows` of `desc` measured with `options`: per depth, the reach band with the
/// inner margin added (at least `min_inner_m`) and the outer margin taken off, rounded to 0.5 mm
/// towards the middle of the band (so rounding never adds reach).
pub fn workspace_rows(
    desc: &RobotDescription,
    options: &ReachOptions,
) -> Result<Vec<ReachRow>, IkError> {
    options.validate()?;
    let o = options;
    let n = ((o.to_m - o.from_m) / o.step_m + 1e-9).floor() as usize;
    Ok((0..=n)
        .map(|i| {
            let depth = o.from_m + o.step_m * i as f64;
            let Some((inner, outer)) = radial_reach(desc, depth, o.margin_ticks) else {
                return ReachRow::OutOfReach(depth);
            };
            // Towards the middle, ignoring float dust (0.09350000001 is 0.0935, not 0.0940).
            let inner =
                ((inner + o.inner_margin_m).max(o.min_inner_m) * 2000.0 - 1e-6).ceil() / 2000.0;
            let outer = ((outer - o.outer_margin_m) * 2000.0 + 1e-6).floor() / 2000.0;
            if outer <= inner {
                ReachRow::NoRoom(depth)
            } else {
                ReachRow::Row([depth, inner, outer])
            }
        })
        .collect())
}

/// Radial step of the scan, metres.
const STEP_M: f64 = 0.0001;

/// The band of horizontal distances from the coxa axis `(inner, outer)`, metres, at which a foot
/// `depth_m` below the coxa axis solves on every leg with femur and tibia at least
/// `margin_ticks` inside their limits: the outermost reachable radius and every radius inward
/// that stays reachable. `None` if no radius does. Scanned every 0.1 mm.
pub fn radial_reach(
    desc: &RobotDescription,
    depth_m: f64,
    margin_ticks: f64,
) -> Option<(f64, f64)> {
    let kin = Kinematics::new(desc);
    let g = *kin.geometry();
    let max_r = g.coxa_m + g.femur_m + g.tibia_m;
    let n = (max_r / STEP_M).ceil() as usize;
    let feasible = |r: f64| {
        kin.planar_ik(r - g.coxa_m, -depth_m)
            .is_some_and(|[femur, tibia]| {
                (0..LEGS).all(|leg| {
                    [(1, femur), (2, tibia)].iter().all(|&(joint, angle)| {
                        let [lo, hi] = desc.tick_limits(leg, joint);
                        let t = desc.angle_to_tick(leg, joint, angle);
                        t >= f64::from(lo) + margin_ticks && t <= f64::from(hi) - margin_ticks
                    })
                })
            })
    };
    // From the outside in: the outermost reachable radius, then inward while it stays reachable.
    // Deep feet may also be reachable again right under the coxa; that separate patch is not a
    // place to walk (the body is above it), so it is not part of the band.
    let outer = (1..=n)
        .rev()
        .map(|i| i as f64 * STEP_M)
        .find(|r| feasible(*r))?;
    let mut inner = outer;
    while inner - STEP_M > 0.0 && feasible(inner - STEP_M) {
        inner -= STEP_M;
    }
    Some((inner, outer))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The robot file's rows are what the tool writes with its default margins, to the digit.
    #[test]
    fn default_margins_reproduce_the_phantomx_workspace_rows() {
        let desc = RobotDescription::phantomx();
        let rows = workspace_rows(&desc, &ReachOptions::default()).expect("default options");
        let got: Vec<[f64; 3]> = rows
            .iter()
            .map(|r| match r {
                ReachRow::Row(row) => *row,
                other => panic!("every default depth has a row: {other:?}"),
            })
            .collect();
        assert_eq!(got.len(), desc.workspace.rows.len());
        for (g, want) in got.iter().zip(&desc.workspace.rows) {
            for k in 0..3 {
                assert!((g[k] - want[k]).abs() < 1e-9, "{g:?} vs {want:?}");
            }
        }
    }

    #[test]
    fn rows_are_rounded_to_half_millimetres_towards_the_middle() {
        let desc = RobotDescription::phantomx();
        let o = ReachOptions {
            from_m: 0.05,
            to_m: 0.05,
            ..ReachOptions::default()
        };
        let (inner, outer) = radial_reach(&desc, 0.05, o.margin_ticks).expect("reachable");
        let rows = workspace_rows(&desc, &o).expect("valid");
        let [ReachRow::Row([_, i, r])] = rows[..] else {
            panic!("one row expected: {rows:?}");
        };
        let half_mm = |v: f64| ((v * 2000.0) - (v * 2000.0).round()).abs() < 1e-6;
        assert!(half_mm(i) && half_mm(r), "{i} {r}");
        assert!(i >= inner + o.inner_margin_m - 1e-9 && i < inner + o.inner_margin_m + 0.0005);
        assert!(r <= outer - o.outer_margin_m + 1e-9 && r > outer - o.outer_margin_m - 0.0005);
    }

    #[test]
    fn the_inner_floor_holds_and_margins_that_leave_no_room_drop_the_row() {
        let desc = RobotDescription::phantomx();
        let deep = ReachOptions {
            from_m: 0.12,
            to_m: 0.12,
            min_inner_m: 0.09,
            ..ReachOptions::default()
        };
        let rows = workspace_rows(&desc, &deep).expect("valid");
        assert!(matches!(rows[..], [ReachRow::Row([_, i, _])] if (i - 0.09).abs() < 1e-12));
        let greedy = ReachOptions {
            outer_margin_m: 0.2,
            ..deep
        };
        assert_eq!(
            workspace_rows(&desc, &greedy).expect("valid"),
            vec![ReachRow::NoRoom(0.12)]
        );
        let below = ReachOptions {
            from_m: 0.5,
            to_m: 0.5,
            ..ReachOptions::default()
        };
        assert_eq!(
            workspace_rows(&desc, &below).expect("valid"),
            vec![ReachRow::OutOfReach(0.5)]
        );
    }

    #[test]
    fn bad_margins_and_depths_are_refused() {
        let desc = RobotDescription::phantomx();
        let d = ReachOptions::default();
        for bad in [
            ReachOptions {
                margin_ticks: -1.0,
                ..d
            },
            ReachOptions {
                inner_margin_m: f64::NAN,
                ..d
            },
            ReachOptions {
                min_inner_m: f64::INFINITY,
                ..d
            },
        ] {
            assert_eq!(workspace_rows(&desc, &bad), Err(IkError::BadReachMargins));
        }
        for bad in [
            ReachOptions { from_m: 0.0, ..d },
            ReachOptions { to_m: 0.02, ..d },
            ReachOptions {
                step_m: 0.0005,
                ..d
            },
            ReachOptions { to_m: 1.0, ..d },
        ] {
            assert_eq!(workspace_rows(&desc, &bad), Err(IkError::BadReachDepths));
        }
    }

    #[test]
    fn reach_shrinks_with_the_margin_and_stays_inside_the_segments() {
        let desc = RobotDescription::phantomx();
        let (a_in, a_out) = radial_reach(&desc, 0.09, 0.0).expect("reachable at 90 mm");
        let (b_in, b_out) = radial_reach(&desc, 0.09, 30.0).expect("reachable at 90 mm");
        assert!(
            a_in <= b_in && b_out <= a_out,
            "{a_in} {a_out} {b_in} {b_out}"
        );
        assert!(a_out < 0.053 + 0.066 + 0.133);
        assert_eq!(
            radial_reach(&desc, 0.5, 0.0),
            None,
            "0.5 m is below any foot"
        );
    }
}
