//! The gait's tuning: one typed struct with the PhantomX defaults, checked once at construction.
//!
//! Everything the robot description does not say (rates, durations, limits, queue weights) lives
//! here, so a test or the binary can change one number without touching the algorithm. The defaults
//! are the thesis's values where it gives them (s1 = 3, s2 = 1, balancing gain 0.2, lift height
//! 30 mm) and measured choices where it does not (see the crate docs for the figures).

use hexapod_types::{GaitChoice, GaitMode};

use crate::closed_loop::ClosedLoopConfig;

/// Why a gait could not be built.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum GaitError {
    /// A configuration value is out of range.
    #[error("gait config `{field}`: {problem}")]
    Config {
        /// The field of [`GaitConfig`].
        field: &'static str,
        /// What is wrong and what is expected.
        problem: String,
    },
    /// The robot description's default stance is not inside the workspace the gait keeps to.
    #[error(
        "robot description: the default stance of leg {leg} at height {height_m:.3} m is outside \
         the workspace a swing needs (radius {radius_m:.4} m, allowed {lo_m:.4}..{hi_m:.4} m); \
         fix stance.rows or workspace.rows"
    )]
    StanceOutsideWorkspace {
        /// Leg name.
        leg: String,
        /// Body height, metres.
        height_m: f64,
        /// The stance radius, metres.
        radius_m: f64,
        /// The allowed inner radius, metres.
        lo_m: f64,
        /// The allowed outer radius, metres.
        hi_m: f64,
    },
    /// The neighbour constraint leaves a leg no room around its mount direction.
    #[error("robot description: leg {leg} has no bearing left after the neighbour constraint")]
    NoBearingRoom {
        /// Leg name.
        leg: String,
    },
    /// The servos are too slow for the configured stance motion limits.
    #[error(
        "the servos carry a foot at most {foot_speed_m_s:.3} m/s, which leaves nothing for \
         walking after height and balancing motion; lower max_floor_rate_rad_s"
    )]
    ServosTooSlow {
        /// The derived foot-speed bound, m/s.
        foot_speed_m_s: f64,
    },
}

/// Tuning of the gait. `GaitConfig::default()` is the PhantomX at 50 Hz.
#[derive(Debug, Clone, PartialEq)]
pub struct GaitConfig {
    /// Control rate, Hz (20..=1000); one [`crate::Gait::step`] is one period.
    pub rate_hz: f64,
    /// Shortest swing (lift) duration, seconds; a long swing is stretched so the servos keep up.
    pub lift_duration_s: f64,
    /// Rise of the swing above its start in the first quarter (thesis b1), metres.
    pub lift_height_m: f64,
    /// Largest body speed, m/s.
    pub max_speed_m_s: f64,
    /// Largest yaw rate, rad/s.
    pub max_yaw_rate_rad_s: f64,
    /// Walking and turning together: `|v|/max_speed + |yaw|/max_yaw <= walk_turn_limit`
    /// (the thesis's rotation-speed limit that sets in when walking and turning).
    pub walk_turn_limit: f64,
    /// Largest change of the body velocity, m/s^2.
    pub max_accel_m_s2: f64,
    /// Largest change of the yaw rate, rad/s^2.
    pub max_yaw_accel_rad_s2: f64,
    /// Deceleration on STOP, SIT or a stale command, m/s^2 (and the same number in rad/s^2).
    pub stop_decel_m_s2: f64,
    /// Equation 4.2's time ahead for the velocity, seconds (thesis: 3).
    pub queue_s1_s: f64,
    /// Equation 4.2's time ahead for the rotation, seconds (thesis: 1).
    pub queue_s2_s: f64,
    /// Virtual step of mode 2's time-to-boundary search, seconds.
    pub virtual_step_s: f64,
    /// How far mode 2 looks ahead, seconds.
    pub horizon_s: f64,
    /// Mode 2 lifts a leg when it would leave its workspace within this time, seconds.
    pub lift_lookahead_s: f64,
    /// Combined queue: metres of "behind" (eq. 4.2) a leg about to leave its workspace is worth.
    pub urgency_weight_m: f64,
    /// Combined queue: a leg counts as about to leave when its time to the boundary is below this.
    pub urgency_time_s: f64,
    /// Combined queue (and BalanceWalk): a leg is lifted only when its time to the boundary is
    /// below this, seconds (mode 1 lifts whenever the quota allows, mode 2 at `lift_lookahead_s`).
    pub combined_lookahead_s: f64,
    /// Combined queue: eq. 3.12's `s` as a fraction of the stand time (mode 1: 0.5, mode 2: 1).
    pub combined_end_fraction: f64,
    /// A leg is only lifted when its swing would move it at least this far, metres.
    pub min_step_m: f64,
    /// Balancing gain per control period at [`GaitConfig::balance_reference_hz`] (thesis: 0.2).
    pub balance_gain: f64,
    /// The same while walking (BalanceWalk), where the IMU is noisier, for a tilt up to
    /// [`GaitConfig::balance_walk_fast_from_rad`]; from
    /// [`GaitConfig::balance_walk_fast_to_rad`] the standing gain, linear between
    /// ([`crate::balance::walking_gain`]): a walk's own rocking is levelled slowly, a floor step
    /// fast.
    pub balance_walk_gain: f64,
    /// See [`GaitConfig::balance_walk_gain`], rad.
    pub balance_walk_fast_from_rad: f64,
    /// See [`GaitConfig::balance_walk_gain`], rad.
    pub balance_walk_fast_to_rad: f64,
    /// How fast balancing raises or lowers the body while walking in BalanceWalk when a tilted
    /// floor leaves a foot no room at its depth, m/s (standing, and the operator's own height
    /// changes, keep the description's `height_rate_m_s`, 20 mm/s). Walking onto 10 degrees of
    /// roll the body must rise about 17 mm before the legs can level it.
    pub balance_height_rate_m_s: f64,
    /// How far a foot standing in BalanceWalk, and a default stance (where its swings land),
    /// must still be able to rise, metres: the full swing height ([`GaitConfig::lift_height_m`])
    /// keeps them in the stance region; less lets a tilted floor put them higher, and a foot
    /// up there lifts by what fits (at least 10 mm, 2 mm under the table's top). A 10 degree
    /// roll needs 97 mm of depth between the middle feet, which the stance region's 90 mm cannot
    /// give.
    pub balance_walk_rise_m: f64,
    /// The control rate the balancing gains are meant for, Hz; at other rates the time constant is kept.
    pub balance_reference_hz: f64,
    /// Time constant of the body following the floor estimate (servos, then the IMU a period
    /// later), seconds; 0 leaves eq. 2.9 as the thesis wrote it. The IMU reads the tilt the body
    /// has, while part of the estimate's last change is still on its way through the servos;
    /// balancing corrects by the reading minus that part (a Smith predictor with a first-order
    /// model), so the loop settles like eq. 2.9 without the lag, without overshoot.
    pub balance_lag_s: f64,
    /// Largest floor angle the estimate may take, rad.
    pub max_floor_angle_rad: f64,
    /// Fastest change of the floor estimate, rad/s.
    pub max_floor_rate_rad_s: f64,
    /// Fraction of the servos' saturation speed the planner uses (headroom for load and lag).
    pub servo_speed_fraction: f64,
    /// Swing end positions keep this far inside the radial limits, metres.
    pub end_margin_m: f64,
    /// Swing end positions keep this far inside the bearing limits, rad.
    pub end_margin_rad: f64,
    /// The mode of a fresh controller.
    pub initial_mode: GaitMode,
    /// The gait of a fresh controller.
    pub initial_gait: GaitChoice,
    /// Largest body offset over the feet a command may ask for, metres (its length).
    pub body_offset_max_m: f64,
    /// Largest body roll, pitch and yaw over the feet a command may ask for, rad.
    pub body_rpy_max_rad: [f64; 3],
    /// Fastest change of the body offset, m/s.
    pub body_offset_rate_m_s: f64,
    /// Fastest change of each body angle, rad/s.
    pub body_rotate_rate_rad_s: f64,
    /// Largest offset of a single leg's foot from above its default stance, metres (per axis).
    pub foot_offset_max_m: f64,
    /// Fastest motion of a single leg's foot, m/s.
    pub foot_rate_m_s: f64,
    /// How far the corner legs' default stances turn towards the sides on a pitched floor in
    /// BalanceWalk, rad of bearing per unit of the floor estimate's `tan(pitch)` beyond
    /// `slope_from_rad` (0: they do not; bounded by the bearing range).
    pub slope_turn_gain: f64,
    /// How far each foot's default radius follows its own depth on a tilted floor in
    /// BalanceWalk: the stance table's radius at the depth the floor estimate beyond
    /// `slope_from_rad` puts the foot at, times this of the difference (0: the body's height for
    /// every foot, 1: the whole of it).
    pub slope_depth_gain: f64,
    /// The floor tilt (per axis, roll and pitch) below which BalanceWalk fits no stance to the
    /// slope (no turn, no depth), rad: the estimate's wobble while walking on the level or
    /// across a slope would move them every period.
    pub slope_from_rad: f64,
    /// The closed loop on body velocity and heading ([`crate::closed_loop`]) and its estimator
    /// ([`crate::odometry`]); run by [`crate::GaitCore`], not by [`crate::Gait::step`].
    pub closed_loop: ClosedLoopConfig,
    /// Walking on five legs when a leg's servo fails ([`crate::Gait::set_leg_faults`]).
    pub leg_fault: LegFaultConfig,
    /// Ground contact from the servos' loads ([`crate::GroundConfig`]).
    pub ground: crate::GroundConfig,
}

/// Tuning of the five-legged gait a leg fault switches to (issue 16).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegFaultConfig {
    /// Fastest walk on five legs, m/s (the command is scaled down to it).
    pub speed_m_s: f64,
    /// Fastest turn on five legs, rad/s.
    pub yaw_rate_rad_s: f64,
    /// How far the body moves away from a parked front or rear leg, over the other five, metres.
    pub shift_m: f64,
    /// ... and from a parked middle leg (its side is left with its front and rear feet only).
    pub middle_shift_m: f64,
    /// A leg lifts on five legs only if the body's centre stays this far inside the polygon of
    /// the feet left standing, metres.
    pub support_margin_m: f64,
    /// How long a parked leg's servos must be healthy before it rejoins, seconds.
    pub rejoin_after_s: f64,
    /// How far the parked foot is pulled in towards its mount from its default stance, metres.
    pub park_pull_in_m: f64,
    /// How far a parked corner leg's two neighbours move their default stance towards the
    /// parked leg's, as a fraction of the way (less where their stance region ends).
    pub cover_fraction: f64,
    /// How far a parked middle leg's side neighbours (the front and rear legs of its side) move
    /// their default stance along the body towards its own, as a fraction of the way (less
    /// where their stance region ends): gathered, each one's foot stands nearer the diagonal
    /// the other's lift needs.
    pub middle_cover_fraction: f64,
}

impl Default for LegFaultConfig {
    fn default() -> Self {
        Self {
            speed_m_s: 0.05,
            yaw_rate_rad_s: 0.3,
            shift_m: 0.035,
            middle_shift_m: 0.035,
            support_margin_m: 0.008,
            rejoin_after_s: 1.0,
            park_pull_in_m: 0.03,
            cover_fraction: 0.35,
            middle_cover_fraction: 0.5,
        }
    }
}

impl Default for GaitConfig {
    fn default() -> Self {
        Self {
            rate_hz: 50.0,
            lift_duration_s: 0.3,
            lift_height_m: 0.03,
            max_speed_m_s: 0.15,
            max_yaw_rate_rad_s: 0.8,
            walk_turn_limit: 1.3,
            max_accel_m_s2: 0.4,
            max_yaw_accel_rad_s2: 2.0,
            stop_decel_m_s2: 1.5,
            queue_s1_s: 3.0,
            queue_s2_s: 1.0,
            virtual_step_s: 0.05,
            horizon_s: 2.0,
            lift_lookahead_s: 0.4,
            urgency_weight_m: 0.3,
            urgency_time_s: 0.8,
            combined_lookahead_s: 0.5,
            combined_end_fraction: 0.9,
            min_step_m: 0.008,
            balance_gain: 0.2,
            balance_walk_gain: 0.05,
            balance_walk_fast_from_rad: 0.026,
            balance_walk_fast_to_rad: 0.07,
            // measured walking at 0.05 m/s into a 10 degree step (tests/balance.rs): 0.5 s after
            // it 2.1-4.4 degrees off level at 20 mm/s, 1.9-3.6 at 35 mm/s; 50 mm/s (1.8-2.9)
            // slowed one of the 32 walks on 10 degrees to 86 % of the speed
            balance_height_rate_m_s: 0.035,
            balance_walk_rise_m: 0.015,
            balance_reference_hz: 50.0,
            balance_lag_s: 0.08,
            max_floor_angle_rad: 0.25,
            max_floor_rate_rad_s: 0.5,
            servo_speed_fraction: 0.8,
            end_margin_m: 0.006,
            end_margin_rad: 0.035,
            initial_mode: GaitMode::DEFAULT,
            initial_gait: GaitChoice::DEFAULT,
            // Phoenix's sticks reach about this far on a PhantomX; the workspace may stop the
            // body short of it (the legs' reach, not the limit, is then what holds it)
            body_offset_max_m: 0.04,
            body_rpy_max_rad: [15f64.to_radians(), 15f64.to_radians(), 20f64.to_radians()],
            body_offset_rate_m_s: 0.05,
            body_rotate_rate_rad_s: 0.5,
            foot_offset_max_m: 0.05,
            // measured on BalanceWalk into a 10 degree step at 0.05 m/s (tests/balance.rs):
            // uphill 60 % of the speed without the turn, 86 % with it; downhill 97 and 108 %
            slope_turn_gain: 1.6,
            // measured the same way: across 10 degrees 0.045 and 0.041 m/s without it (LM's
            // foot on the uphill side ran out of room to lift), 0.050 both ways with it;
            // uphill 0.043 -> 0.050
            slope_depth_gain: 1.0,
            slope_from_rad: 4f64.to_radians(),
            foot_rate_m_s: 0.08,
            closed_loop: ClosedLoopConfig::default(),
            leg_fault: LegFaultConfig::default(),
            ground: crate::GroundConfig::default(),
        }
    }
}

impl GaitConfig {
    /// The default config at another control rate.
    pub fn at_rate(rate_hz: f64) -> Self {
        Self {
            rate_hz,
            ..Self::default()
        }
    }

    /// Checks every field; the first bad one is named.
    pub fn validate(&self) -> Result<(), GaitError> {
        let bad = |field: &'static str, problem: String| Err(GaitError::Config { field, problem });
        if !(self.rate_hz.is_finite() && (20.0..=1000.0).contains(&self.rate_hz)) {
            return bad(
                "rate_hz",
                format!("{} Hz is outside 20..=1000 Hz", self.rate_hz),
            );
        }
        let f = &self.leg_fault;
        let gr = &self.ground;
        let checks: [(&'static str, f64, f64, f64); 62] = [
            ("ground.contact_share", gr.contact_share, 0.0, 1.0),
            ("ground.min_expected_n", gr.min_expected_n, 0.0, 100.0),
            ("ground.min_weight_n", gr.min_weight_n, 0.0, 1000.0),
            ("ground.settle_s", gr.settle_s, 0.0, 1.0),
            ("ground.confirm_s", gr.confirm_s, 0.0, 1.0),
            ("ground.still_rad_s", gr.still_rad_s, 0.01, 100.0),
            ("ground.still_wait_s", gr.still_wait_s, 0.0, 5.0),
            ("ground.reach_speed_m_s", gr.reach_speed_m_s, 0.0, 1.0),
            ("ground.max_reach_m", gr.max_reach_m, 0.0, 0.1),
            ("ground.max_raise_m", gr.max_raise_m, 0.0, 0.1),
            ("ground.follow_s", gr.follow_s, 0.0, 60.0),
            ("ground.follow_rate_m_s", gr.follow_rate_m_s, 0.0, 1.0),
            ("ground.stall_torque_nm", gr.stall_torque_nm, 0.01, 100.0),
            ("leg_fault.middle_shift_m", f.middle_shift_m, 0.0, 0.1),
            ("leg_fault.cover_fraction", f.cover_fraction, 0.0, 1.0),
            ("leg_fault.speed_m_s", f.speed_m_s, 0.0, 1.0),
            (
                "leg_fault.middle_cover_fraction",
                f.middle_cover_fraction,
                0.0,
                1.0,
            ),
            ("leg_fault.yaw_rate_rad_s", f.yaw_rate_rad_s, 0.0, 5.0),
            ("leg_fault.shift_m", f.shift_m, 0.0, 0.1),
            ("leg_fault.support_margin_m", f.support_margin_m, 0.0, 0.1),
            ("leg_fault.rejoin_after_s", f.rejoin_after_s, 0.0, 600.0),
            ("leg_fault.park_pull_in_m", f.park_pull_in_m, 0.0, 0.1),
            ("body_offset_max_m", self.body_offset_max_m, 0.0, 0.1),
            ("body_rpy_max_rad[0]", self.body_rpy_max_rad[0], 0.0, 0.6),
            ("body_rpy_max_rad[1]", self.body_rpy_max_rad[1], 0.0, 0.6),
            ("body_rpy_max_rad[2]", self.body_rpy_max_rad[2], 0.0, 0.8),
            (
                "body_offset_rate_m_s",
                self.body_offset_rate_m_s,
                0.001,
                1.0,
            ),
            (
                "body_rotate_rate_rad_s",
                self.body_rotate_rate_rad_s,
                0.01,
                10.0,
            ),
            ("foot_offset_max_m", self.foot_offset_max_m, 0.0, 0.1),
            ("foot_rate_m_s", self.foot_rate_m_s, 0.001, 1.0),
            (
                "combined_lookahead_s",
                self.combined_lookahead_s,
                0.0,
                1000.0,
            ),
            (
                "combined_end_fraction",
                self.combined_end_fraction,
                0.0,
                1.0,
            ),
            ("lift_duration_s", self.lift_duration_s, 0.05, 5.0),
            ("lift_height_m", self.lift_height_m, 0.005, 0.08),
            ("max_speed_m_s", self.max_speed_m_s, 0.0, 1.0),
            ("max_yaw_rate_rad_s", self.max_yaw_rate_rad_s, 0.0, 5.0),
            ("walk_turn_limit", self.walk_turn_limit, 0.1, 2.0),
            ("max_accel_m_s2", self.max_accel_m_s2, 0.001, 20.0),
            (
                "max_yaw_accel_rad_s2",
                self.max_yaw_accel_rad_s2,
                0.001,
                100.0,
            ),
            ("stop_decel_m_s2", self.stop_decel_m_s2, 0.001, 50.0),
            ("queue_s1_s", self.queue_s1_s, 0.0, 20.0),
            ("queue_s2_s", self.queue_s2_s, 0.0, 20.0),
            ("virtual_step_s", self.virtual_step_s, 0.005, 1.0),
            ("horizon_s", self.horizon_s, 0.05, 20.0),
            ("lift_lookahead_s", self.lift_lookahead_s, 0.0, 20.0),
            ("urgency_weight_m", self.urgency_weight_m, 0.0, 10.0),
            ("urgency_time_s", self.urgency_time_s, 0.001, 20.0),
            ("min_step_m", self.min_step_m, 0.0, 0.1),
            ("balance_gain", self.balance_gain, 0.0, 1.0),
            ("balance_walk_gain", self.balance_walk_gain, 0.0, 1.0),
            (
                "balance_walk_fast_from_rad",
                self.balance_walk_fast_from_rad,
                0.0,
                0.5,
            ),
            (
                "balance_walk_fast_to_rad",
                self.balance_walk_fast_to_rad,
                0.0,
                0.5,
            ),
            ("slope_turn_gain", self.slope_turn_gain, 0.0, 10.0),
            ("slope_depth_gain", self.slope_depth_gain, 0.0, 1.0),
            // above zero: without it a walk on a steep floor never makes room and halts
            (
                "balance_height_rate_m_s",
                self.balance_height_rate_m_s,
                0.001,
                0.2,
            ),
            ("slope_from_rad", self.slope_from_rad, 0.0, 0.5),
            // a foot must keep room for the lowest swing (10 mm, with 2 mm under the table's top)
            ("balance_walk_rise_m", self.balance_walk_rise_m, 0.012, 0.1),
            (
                "balance_reference_hz",
                self.balance_reference_hz,
                1.0,
                1000.0,
            ),
            ("balance_lag_s", self.balance_lag_s, 0.0, 1.0),
            ("max_floor_angle_rad", self.max_floor_angle_rad, 0.0, 0.6),
            ("max_floor_rate_rad_s", self.max_floor_rate_rad_s, 0.0, 10.0),
            ("servo_speed_fraction", self.servo_speed_fraction, 0.05, 1.0),
        ];
        for (field, v, lo, hi) in checks {
            if !(v.is_finite() && v >= lo && v <= hi) {
                return bad(field, format!("{v} is outside {lo}..={hi}"));
            }
        }
        if !(self.end_margin_m.is_finite() && (0.0..0.05).contains(&self.end_margin_m)) {
            return bad(
                "end_margin_m",
                format!("{} is outside 0..0.05 m", self.end_margin_m),
            );
        }
        if !(self.end_margin_rad.is_finite() && (0.0..0.3).contains(&self.end_margin_rad)) {
            return bad(
                "end_margin_rad",
                format!("{} is outside 0..0.3 rad", self.end_margin_rad),
            );
        }
        if let Some((field, problem)) = self.closed_loop.invalid_field() {
            return bad(field, problem);
        }
        if self.virtual_step_s > self.horizon_s {
            return bad(
                "virtual_step_s",
                "must not be longer than horizon_s".to_string(),
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_valid_and_50_hz() {
        let c = GaitConfig::default();
        assert_eq!(c.rate_hz, 50.0);
        assert_eq!((c.queue_s1_s, c.queue_s2_s), (3.0, 1.0));
        assert_eq!(c.balance_gain, 0.2);
        assert_eq!(c.validate(), Ok(()));
    }

    #[test]
    fn out_of_range_fields_are_named() {
        let e = GaitConfig::at_rate(10.0).validate().unwrap_err();
        assert!(e.to_string().contains("rate_hz"), "{e}");
        let e = GaitConfig {
            lift_duration_s: f64::NAN,
            ..GaitConfig::default()
        }
        .validate()
        .unwrap_err();
        assert!(e.to_string().contains("lift_duration_s"), "{e}");
        assert!(GaitConfig::at_rate(1000.0).validate().is_ok());
        assert!(GaitConfig::at_rate(1000.5).validate().is_err());
    }
}
