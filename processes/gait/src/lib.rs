//! hexapod-gait: the hexapod's main controller (thesis sections 2.2, 3.5-3.8, 4.3), without the
//! failures the thesis reports in its section 5.
//!
//! Input: [`hexapod_types::MotionCommand`] (body velocity, yaw rate, height rate, mode, flags)
//! and, for balancing, the latest [`hexapod_types::ImuSample`]. Output: one
//! [`hexapod_types::FootTargets`] per control period (default 50 Hz): six feet in the body frame,
//! each leg's phase, the body's velocity and height after limiting, the floor estimate, the lift
//! quota and the active mode. The library has no clock and no I/O: [`Gait::step`] is one period.
//!
//! The process's whole behaviour is [`GaitCore`] ([`events`]): [`GaitCore::handle`] takes an
//! [`Event`] (`Command { command, received_ns }`, `Imu { sample, received_ns }`,
//! `ServoStates { states, received_ns }`, `CommandDeadline`, `Tick { now_ns }`) and returns an
//! [`Output`] (the [`Publish`]ed targets with the origin to carry, and [`Notice`]s for the
//! diagnostics). Its rules: the gait starts from the feet the first servo states give (or from
//! its default stance after [`STARTUP_WAIT_NS`] without them) and moves them to its stance
//! within its per-period bounds ([`Gait::take_up`]); it holds its targets while the servo states
//! are silent for over [`SERVO_STATES_TIMEOUT_NS`] and resumes from where they say the feet are,
//! and while the ik leaves its targets unanswered for over [`JOINTS_ANSWER_NS`];
//! a command older than
//! 500 ms at a tick (or a missed command deadline) is a stop of that command, said once; an IMU
//! sample older than 200 ms is not used; the targets carry the command's origin; a late tick is
//! one nominal period of motion and is counted ([`CoreStats::late_ticks`]), never a longer step
//! (every bound of the gait is per period, see [`events`]). The `hexapod-gait` binary only
//! turns WaitSet wake-ups into these events; the `tests` crate's harness and equivalence test
//! drive the same core.
//!
//! What it does:
//! - default stance from the description's per-leg table, interpolated by height; the height
//!   follows the height command at the description's rate inside the table ([`motion`]);
//! - stance feet move by eq. 3.1, walking and turning combined ([`motion::stance_update`]);
//! - leg queues: mode 1 (eq. 4.2, s1 = 3 s, s2 = 1 s), mode 2 (time to the workspace boundary by
//!   virtual steps), and the combined queue (eq. 4.2 plus an urgency bonus for legs about to
//!   leave their workspace, lifting only legs near their boundary), all under the quota of
//!   Table 4.1 and the lift rules ([`quota`]); Combined is the default, the best-behaved in the
//!   randomized comparison (`examples/compare_modes.rs`, figures in the crate's README);
//! - swings on the upper half of an ellipse to the end position of eq. 3.12 ([`swing`]);
//! - each leg's workspace: radii per depth, bearing interval and the neighbour constraint
//!   ([`workspace`]), with stance feet kept where they can still lift;
//! - with the sticks released (or on STOP), the legs go back to the default stance one at a time,
//!   the furthest first;
//! - balancing: mode 6 levels the body from the IMU by eq. 2.9 with gain 0.2 and keeps the floor
//!   estimate, its feet using the whole workspace depth (a 10 degree floor needs more than the
//!   stance region has), the body's height moved to give the legs room, and a model of the
//!   servos' lag against overshoot; BalanceWalk walks on that estimate ([`balance`]).
//!
//! - closed loop ([`odometry`], [`closed_loop`], run by [`GaitCore`]): every tick estimates the
//!   body's motion from the legs (footholds of the standing feet, through forward kinematics of
//!   the servos' present ticks) and the IMU's yaw, publishes it ([`Output::odometry`],
//!   `hexapod/gait/odometry`), and corrects the yaw rate the planner is asked for so the body
//!   turns at the commanded rate and holds its heading while the yaw command is zero; the
//!   velocity too with `closed_loop.correct_velocity` (off by default: the figures are in the
//!   crate's README). `--no-closed-loop` walks open-loop.
//!
//! What it fixes:
//! - the command is limited to what the legs can follow: speed and yaw caps, the rotation limit
//!   while walking and turning, the stance feet's speed under the servos' bound, and
//!   acceleration limits (flag `COMMAND_LIMITED`);
//! - no stance foot ever leaves its workspace: the body is slowed ahead of time when a foot would
//!   reach its boundary before it may lift, and slowed or halted exactly at the boundary (flags
//!   `SLOWED`, `HALTED`); every target is checked before it is published;
//! - no foot moves further in one period than the servos can carry it (AX-12A saturation through
//!   the leg's Jacobian for commands, [`Gait::foot_speed_bound_m_s`], and per joint and period
//!   for the stance motion and the swings, [`Gait::joint_step_bound_rad`]); long swings are
//!   stretched in time.
//!
//! Bad input: non-finite command values are treated as a stop and counted, unknown modes are
//! ignored and counted, unusable IMU samples are skipped ([`GaitStats`]). Nothing panics.

pub mod balance;
pub mod closed_loop;
pub mod config;
pub mod events;
mod gait;
pub mod motion;
pub mod odometry;
pub mod quota;
pub mod swing;
pub mod workspace;

pub use closed_loop::{ClosedLoopConfig, Corrector};
pub use config::{GaitConfig, GaitError, LegFaultConfig};
pub use events::{
    COMMAND_TIMEOUT_NS, CoreStats, Event, GaitCore, IMU_TIMEOUT_NS, JOINTS_ANSWER_NS, Notice,
    Notices, Output, Publish, RESUME_TOLERANCE_RAD, REWIND_S, SERVO_STATES_TIMEOUT_NS,
    STARTUP_WAIT_NS,
};
pub use gait::{
    FAULT_BITS, Gait, GaitState, GaitStats, GroundConfig, START_TOLERANCE_RAD, expected_forces,
    foot_forces, leg_faults, legs_moving, support_margin_m,
};
pub use odometry::{Estimator, OdometryConfig};
