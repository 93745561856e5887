//! Closed-loop yaw rate and heading (and, switched on, body velocity): the command the planner
//! is asked for, corrected so that what the body achieves (the [`crate::odometry`] estimate)
//! follows what was commanded.
//!
//! Why: open loop, the body turns 4 to 11 % short of the commanded yaw rate and its heading
//! drifts by up to 3.6 degrees per 10 s on straight walks (servo lag, and the AX-12A's
//! compliance under load: a servo sags about 18 ticks at 55 % load); its speed is off by up to
//! 13 % (measured over the grid of `tests/tests/closed_loop.rs`, figures in the crate's README).
//!
//! What it does, per control tick ([`Corrector::command`]):
//! - **Reference**: the command as the gait can follow it ([`crate::Gait::followable`]: its
//!   speed, yaw and foot-speed caps), ramped at the gait's own acceleration limits, and compared
//!   with the estimate [`ClosedLoopConfig::reference_delay_periods`] later (the servos' lag), so
//!   the start of a walk, which the planner ramps too, is not taken for a shortfall. A period in
//!   which the planner slowed or halted the body counts in the reference at the fraction it
//!   made ([`Corrector::after_step`]): its slowing is a safety rule, not a shortfall to make up.
//! - **Tracking error**, integrated from displacements rather than differenced velocities (one
//!   reading's velocity is noisy by the servo ticks' quantisation, displacements telescope):
//!   `e_psi = e_psi + w_ref dt - dpsi` and `e_v = e_v + v_ref dt - dx`, in the body frame and
//!   not turned with the body: the integral of the body-frame error, so a constant shortfall is
//!   corrected to zero in a turn too (a position error turned with the body would leave `w x e`).
//!   A tick without new servo states measures no translation; its reference waits for the next
//!   reading, which covers both periods.
//! - **Correction**: `dw = e_psi / tau_psi`, `dv = e_v / tau_v` (a proportional law on the
//!   integrated error, an integral law on the rate error: a constant shortfall ratio is
//!   corrected to zero rate error). The planner is asked for the command plus the correction
//!   (the command exactly, bit for bit, while the correction is zero); everything it does with
//!   that (its caps and their flag, acceleration limits, workspace, lift quota, slowing and
//!   halting, the goal slew limits, the stale-command stop, the holds) stays as it was: the
//!   correction only changes what velocity and yaw rate it is asked for.
//! - **Heading hold**: while the yaw command is zero the yaw reference is zero, so `e_psi` is the
//!   heading lost since the yaw command became zero (it is cleared at that moment: the body
//!   holds the heading it has when the stick comes back), and `dw` turns the body back to it.
//!   The heading is the IMU's in all but name ([`crate::odometry`]: the legs' heading drifts
//!   with the feet's slides), so the hold holds against what the gyro sees.
//! - **The velocity** is corrected only with [`ClosedLoopConfig::correct_velocity`] (off by
//!   default): against the simulator's ground truth the leg odometry's speed errs by 4 % on
//!   average and up to 10 % (the sim's stance feet slide, which no leg can measure), about as
//!   much as the open loop's speed does (4.1 % on average), and correcting by it made the speed
//!   worse on average (5.3 % against 4.1 %, worst 25 % against 13.5 %) and pushed the fastest
//!   diagonal walks over what the legs can step, into the planner's slowing
//!   (`docs/CLOSED_LOOP.md`).
//! - **Bounds**: `|dv| <= fraction |v_ref| + max_velocity_correction_m_s` and
//!   `|dw| <= fraction |w_ref| + max_yaw_correction_rad_s` (15 %, 5 mm/s, 0.05 rad/s). The open
//!   loop's shortfalls over the grid are up to 11 % in yaw rate and 13.5 % in speed: 15 % covers
//!   them, while an estimate gone wrong (a frozen servo reading, feet slipping together) changes
//!   the motion by no more than that (and the heading hold turns the body at no more than 3
//!   degrees per second) before the operator sees it; 25 % pushed the fastest diagonal walks into
//!   the planner's slowing.
//! - **Anti-windup**: the error is clamped so its correction stays at the bound; where the
//!   gait's caps cut the corrected command, the error is set back to what got through
//!   (back-calculation), so it neither grows against the caps nor has to unwind after them;
//!   while the planner slows the body the correction backs off by the fraction it made (the
//!   heading hold keeps its error: slowing is no reason to lose the heading); a reading on too
//!   few feet integrates nothing.
//! - **Reset** (nothing kept): on stop, sit, a non-finite command, released sticks, a mode
//!   change, while a taken-up pose settles, and on the core's holds, take-ups and rewinds
//!   ([`Corrector::reset`]).
//! - **Walking modes only** (FurthestBehind, TimeToBoundary, Combined): not in the balancing
//!   modes. BalanceWalk on a steep floor walks at the end of the legs' reach, where a heading
//!   correction's yaw halts it (measured: after balancing a 10 degree floor, 0.005 m/s of the
//!   commanded 0.04 with the correction, more than 0.01 without, `tests/tests/balance.rs`);
//!   balancing while walking is the third part.
//!
//! Pure code: the period, the estimate's increment and the gait's limits come in as arguments.

use hexapod_types::{GaitMode, MotionCommand, motion_flags, odometry_flags, odometry_status};

use crate::Gait;
use crate::odometry::{Increment, OdometryConfig};

/// The longest reference delay, periods.
const DELAY_MAX: usize = 15;

/// The closed loop's tuning.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClosedLoopConfig {
    /// Whether the command is corrected (the estimate is made and published either way).
    pub enabled: bool,
    /// Whether the velocity is corrected too, not only the yaw rate and the heading (off by
    /// default: over the grid of `tests/tests/closed_loop.rs` the leg odometry's speed errs
    /// against the sim's ground truth by more than the open loop's speed does, so correcting by
    /// it made the speed worse on average; see the crate's README).
    pub correct_velocity: bool,
    /// Time constant of the velocity correction, seconds (`dv = e_v / tau_v`).
    pub velocity_time_constant_s: f64,
    /// Time constant of the yaw-rate correction and the heading hold, seconds.
    pub yaw_time_constant_s: f64,
    /// The correction may add at most this fraction of the reference's speed and yaw rate ...
    pub max_correction_fraction: f64,
    /// ... plus this much velocity, m/s ...
    pub max_velocity_correction_m_s: f64,
    /// ... and this much yaw rate, rad/s (all the heading hold has: the yaw command is zero).
    pub max_yaw_correction_rad_s: f64,
    /// How many periods more than one the estimate shows the planned motion late (the servos'
    /// lag; the one is the servo reading after the period's targets): the reference is compared
    /// with the estimate that late, so a start or a change of the command is not taken for a
    /// shortfall (at most 15).
    pub reference_delay_periods: u32,
    /// The estimator's tuning.
    pub odometry: OdometryConfig,
}

impl Default for ClosedLoopConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            correct_velocity: false,
            velocity_time_constant_s: 0.7,
            yaw_time_constant_s: 0.5,
            max_correction_fraction: 0.15,
            max_velocity_correction_m_s: 0.005,
            max_yaw_correction_rad_s: 0.05,
            reference_delay_periods: 2,
            odometry: OdometryConfig::default(),
        }
    }
}

impl ClosedLoopConfig {
    /// The first field out of range, with what is wrong.
    pub fn invalid_field(&self) -> Option<(&'static str, String)> {
        let o = &self.odometry;
        let checks: [(&'static str, f64, f64, f64); 10] = [
            (
                "closed_loop.velocity_time_constant_s",
                self.velocity_time_constant_s,
                0.05,
                60.0,
            ),
            (
                "closed_loop.yaw_time_constant_s",
                self.yaw_time_constant_s,
                0.05,
                60.0,
            ),
            (
                "closed_loop.max_correction_fraction",
                self.max_correction_fraction,
                0.0,
                1.0,
            ),
            (
                "closed_loop.max_velocity_correction_m_s",
                self.max_velocity_correction_m_s,
                0.0,
                0.1,
            ),
            (
                "closed_loop.max_yaw_correction_rad_s",
                self.max_yaw_correction_rad_s,
                0.0,
                1.0,
            ),
            (
                "closed_loop.odometry.lift_off_m",
                o.lift_off_m,
                0.0001,
                0.02,
            ),
            (
                "closed_loop.odometry.touch_down_m",
                o.touch_down_m,
                0.0001,
                0.02,
            ),
            ("closed_loop.odometry.slip_m", o.slip_m, 0.001, 0.1),
            (
                "closed_loop.odometry.fusion_time_constant_s",
                o.fusion_time_constant_s,
                0.05,
                3600.0,
            ),
            (
                "closed_loop.odometry.velocity_time_constant_s",
                o.velocity_time_constant_s,
                0.01,
                10.0,
            ),
        ];
        checks
            .into_iter()
            .find(|(_, v, lo, hi)| !(v.is_finite() && *v >= *lo && *v <= *hi))
            .map(|(f, v, lo, hi)| (f, format!("{v} is outside {lo}..={hi}")))
    }
}

/// The corrector: the reference, the integrated tracking error and the correction it gives.
#[derive(Debug, Clone)]
pub struct Corrector {
    cfg: ClosedLoopConfig,
    active: bool,
    v_ref: [f64; 2],
    w_ref: f64,
    e_v: [f64; 2],
    e_yaw: f64,
    pending_v: [f64; 2],
    pending_w: f64,
    delay: [([f64; 2], f64); DELAY_MAX + 1],
    delay_at: usize,
    dt_s: f64,
    last_yaw_command: f64,
    correction: ([f64; 2], f64),
    flags: u8,
    /// The body pose's motion of the period ([`Corrector::body_posed`]), for the reference.
    posed: ([f64; 2], f64),
}

impl Corrector {
    /// A corrector at rest.
    pub fn new(cfg: ClosedLoopConfig) -> Self {
        Self {
            cfg,
            active: false,
            v_ref: [0.0; 2],
            w_ref: 0.0,
            e_v: [0.0; 2],
            e_yaw: 0.0,
            pending_v: [0.0; 2],
            pending_w: 0.0,
            delay: [([0.0; 2], 0.0); DELAY_MAX + 1],
            delay_at: 0,
            dt_s: 0.0,
            last_yaw_command: 0.0,
            correction: ([0.0; 2], 0.0),
            flags: Self::base_flags(&cfg),
            posed: ([0.0; 2], 0.0),
        }
    }

    /// The body-frame velocity and yaw rate the change of the body's pose moved the body by this
    /// period ([`crate::Gait::pose_motion`]), to be called before [`Corrector::after_step`]:
    /// the estimate sees that motion too, and it is no shortfall nor excess of the walk (a yaw
    /// pose while walking straight must not be turned back by the heading hold).
    pub fn body_posed(&mut self, motion: ([f64; 2], f64)) {
        self.posed = motion;
    }

    fn base_flags(cfg: &ClosedLoopConfig) -> u8 {
        if cfg.enabled {
            odometry_flags::CLOSED_LOOP
        } else {
            0
        }
    }

    /// The tuning.
    pub fn config(&self) -> &ClosedLoopConfig {
        &self.cfg
    }

    /// Forgets the reference and the error: no correction until the sticks ask again.
    pub fn reset(&mut self) {
        *self = Self::new(self.cfg);
    }

    /// The correction of the last tick: velocity (m/s, body frame) and yaw rate (rad/s).
    pub fn correction(&self) -> ([f64; 2], f64) {
        self.correction
    }

    /// The integrated tracking error: position (m, body frame) and heading (rad).
    pub fn error(&self) -> ([f64; 2], f64) {
        (self.e_v, self.e_yaw)
    }

    /// The [`hexapod_types::odometry_flags`] of the last tick (without `FOOT_REJECTED`, the
    /// estimator's).
    pub fn flags(&self) -> u8 {
        self.flags
    }

    /// The command to give the planner this tick for `cmd`, with `inc` the estimate's motion
    /// since the previous tick (`None`: no estimate), `gait` the planner (its mode, caps and
    /// acceleration limits, its motion now). Disabled, or when the module docs say to reset, the
    /// command as it came.
    pub fn command(
        &mut self,
        cmd: &MotionCommand,
        inc: Option<&Increment>,
        gait: &Gait,
    ) -> MotionCommand {
        if !self.cfg.enabled {
            self.flags = 0;
            return *cmd;
        }
        let finite = cmd.is_finite();
        let stopping = cmd.flags & (motion_flags::STOP | motion_flags::SIT) != 0;
        let mode = match cmd.mode {
            0 => gait.mode(),
            m => GaitMode::from_u8(m).unwrap_or(gait.mode()),
        };
        let sticks = cmd.velocity_m_s != [0.0; 2] || cmd.yaw_rate_rad_s != 0.0;
        if !finite
            || stopping
            || !sticks
            || mode != gait.mode()
            || matches!(mode, GaitMode::BalanceStand | GaitMode::BalanceWalk)
            || gait.settling()
        {
            self.reset();
            return *cmd;
        }
        let cfg = gait.config();
        let dt = 1.0 / cfg.rate_hz;
        self.dt_s = dt;
        let mut flags = odometry_flags::CLOSED_LOOP;

        // the reference: the followable command at the planner's own acceleration limits
        let (v_lim, w_lim) = gait.followable(cmd.velocity_m_s, cmd.yaw_rate_rad_s);
        if !self.active {
            self.active = true;
            self.v_ref = gait.velocity_m_s();
            self.w_ref = gait.yaw_rate_rad_s();
            self.delay = [(self.v_ref, self.w_ref); DELAY_MAX + 1];
        }
        let dv_max = cfg.max_accel_m_s2 * dt;
        let d = [v_lim[0] - self.v_ref[0], v_lim[1] - self.v_ref[1]];
        let k = (dv_max / d[0].hypot(d[1]).max(f64::MIN_POSITIVE)).min(1.0);
        self.v_ref = [self.v_ref[0] + k * d[0], self.v_ref[1] + k * d[1]];
        let dw_max = cfg.max_yaw_accel_rad_s2 * dt;
        self.w_ref += (w_lim - self.w_ref).clamp(-dw_max, dw_max);
        // this period's reference, to be compared with the estimate when it can show it
        let n = (self.cfg.reference_delay_periods as usize).min(DELAY_MAX);
        self.delay[self.delay_at % (n + 1)] = (self.v_ref, self.w_ref);

        // the yaw stick just came back: hold the heading the body has now
        if cmd.yaw_rate_rad_s == 0.0 && self.last_yaw_command != 0.0 {
            self.e_yaw = 0.0;
        }
        self.last_yaw_command = cmd.yaw_rate_rad_s;

        // the tracking error, from displacements: the reference's motion since the last
        // measurement (gathered by `after_step`) against the estimate's (a tick without new
        // servo states measures no translation; the next reading covers both periods)
        match inc {
            Some(i) if i.measured => {
                if self.cfg.correct_velocity {
                    self.e_v = [
                        self.e_v[0] + self.pending_v[0] - i.dx_m[0],
                        self.e_v[1] + self.pending_v[1] - i.dx_m[1],
                    ];
                }
                self.pending_v = [0.0; 2];
            }
            // new states the legs could not measure by (too few feet): what they covered and
            // what was asked meanwhile are dropped together
            Some(i) if i.status != odometry_status::STALE => {
                flags |= odometry_flags::FROZEN;
                self.pending_v = [0.0; 2];
            }
            _ => flags |= odometry_flags::FROZEN,
        }
        // the heading is measured at every tick of an estimate (the IMU's, or the legs')
        match inc {
            Some(i) if i.status != odometry_status::WAITING => {
                self.e_yaw += self.pending_w - i.dyaw_rad;
                self.pending_w = 0.0;
            }
            _ => self.pending_w = 0.0,
        }

        // the correction, bounded, the error clamped to what the bound uses (anti-windup)
        let frac = self.cfg.max_correction_fraction;
        let bound_v =
            frac * self.v_ref[0].hypot(self.v_ref[1]) + self.cfg.max_velocity_correction_m_s;
        let bound_w = frac * self.w_ref.abs() + self.cfg.max_yaw_correction_rad_s;
        let tau_v = self.cfg.velocity_time_constant_s;
        let tau_w = self.cfg.yaw_time_constant_s;
        let e_len = self.e_v[0].hypot(self.e_v[1]);
        if e_len / tau_v > bound_v {
            let k = bound_v * tau_v / e_len;
            self.e_v = [self.e_v[0] * k, self.e_v[1] * k];
            flags |= odometry_flags::SATURATED;
        }
        if self.e_yaw.abs() / tau_w > bound_w {
            self.e_yaw = self.e_yaw.signum() * bound_w * tau_w;
            flags |= odometry_flags::SATURATED;
        }
        let dv = [self.e_v[0] / tau_v, self.e_v[1] / tau_v];
        let dw = self.e_yaw / tau_w;
        if dv == [0.0; 2] && dw == 0.0 {
            self.correction = ([0.0; 2], 0.0);
            self.flags = flags;
            return *cmd;
        }
        flags |= odometry_flags::CORRECTING;
        let ask = MotionCommand {
            velocity_m_s: [cmd.velocity_m_s[0] + dv[0], cmd.velocity_m_s[1] + dv[1]],
            yaw_rate_rad_s: cmd.yaw_rate_rad_s + dw,
            ..*cmd
        };
        // what of the correction the gait's caps let through (the planner caps the asked
        // command itself, and flags it as ever); the error is set back to what got through, so
        // it neither grows against the caps nor has to unwind when the command leaves them
        let (v_ok, w_ok) = gait.followable(ask.velocity_m_s, ask.yaw_rate_rad_s);
        let got = ([v_ok[0] - v_lim[0], v_ok[1] - v_lim[1]], w_ok - w_lim);
        if (got.0[0] - dv[0]).hypot(got.0[1] - dv[1]) > 1e-9 || (got.1 - dw).abs() > 1e-9 {
            flags |= odometry_flags::SATURATED;
            self.e_v = [got.0[0] * tau_v, got.0[1] * tau_v];
            self.e_yaw = got.1 * tau_w;
        }
        self.correction = got;
        self.flags = flags;
        ask
    }

    /// What the planner made of the corrected command this period: the fractions of the
    /// asked velocity and yaw rate it moved the body by (1 unless it slowed or halted the body
    /// to keep a foot in its workspace). The period's reference is scaled by them: the planner's
    /// slowing is its rule, not a shortfall to make up afterwards (which would only push into
    /// more slowing).
    ///
    /// The reference of the period [`ClosedLoopConfig::reference_delay_periods`] before this
    /// one then joins what the next estimate is compared with: the servo states that come
    /// before the next tick show this period's targets, the servos' lag more periods later.
    pub fn after_step(&mut self, made_velocity: f64, made_yaw: f64) {
        let (pv, pw) = std::mem::take(&mut self.posed);
        if !self.active {
            return;
        }
        let n = (self.cfg.reference_delay_periods as usize).min(DELAY_MAX);
        let slot = self.delay_at % (n + 1);
        let (v, w) = self.delay[slot];
        let kv = if made_velocity.is_finite() {
            made_velocity.clamp(0.0, 1.0)
        } else {
            1.0
        };
        let kw = if made_yaw.is_finite() {
            made_yaw.clamp(0.0, 1.0)
        } else {
            1.0
        };
        self.delay[slot] = ([v[0] * kv + pv[0], v[1] * kv + pv[1]], w * kw + pw);
        // and the correction backs off by as much: at the edge of what the legs can step, more
        // speed asked only makes the planner slow down further
        // (the heading hold keeps what it holds: slowing is no reason to lose the heading)
        self.e_v = [self.e_v[0] * kv, self.e_v[1] * kv];
        if self.last_yaw_command != 0.0 {
            self.e_yaw *= kw;
        }
        self.delay_at = self.delay_at.wrapping_add(1);
        let dt = self.dt_s;
        let (v, w) = self.delay[self.delay_at % (n + 1)];
        // (with no delay, the slot just written: the delay line is one long)
        let (v, w) = if n == 0 { self.delay[slot] } else { (v, w) };
        self.pending_v = [self.pending_v[0] + v[0] * dt, self.pending_v[1] + v[1] * dt];
        self.pending_w += w * dt;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::GaitConfig;
    use hexapod_types::RobotDescription;

    fn gait() -> Gait {
        Gait::new(&RobotDescription::phantomx(), GaitConfig::default()).expect("gait")
    }

    /// The default tuning with the velocity corrected too (these tests are of both).
    fn both() -> ClosedLoopConfig {
        ClosedLoopConfig {
            correct_velocity: true,
            ..ClosedLoopConfig::default()
        }
    }

    fn walk(v: [f64; 2], w: f64) -> MotionCommand {
        MotionCommand {
            velocity_m_s: v,
            yaw_rate_rad_s: w,
            ..MotionCommand::default()
        }
    }

    fn inc(dx: [f64; 2], dyaw: f64) -> Increment {
        Increment {
            dx_m: dx,
            dyaw_rad: dyaw,
            measured: true,
            status: odometry_status::OK,
        }
    }

    /// One period: the command for `cmd`, the planner making all of it.
    fn period(
        c: &mut Corrector,
        cmd: &MotionCommand,
        i: Option<&Increment>,
        g: &Gait,
    ) -> MotionCommand {
        let asked = c.command(cmd, i, g);
        c.after_step(1.0, 1.0);
        asked
    }

    /// A plant that gives `ratio` of the planned motion, one period late (the estimate's lag):
    /// the corrected command settles where the achieved motion is the command.
    fn run(ratio: [f64; 3], cmd: MotionCommand, ticks: usize) -> (Corrector, Gait, Vec<[f64; 3]>) {
        let mut g = gait();
        let mut c = Corrector::new(both());
        let mut last: Option<Increment> = None;
        let mut achieved = Vec::new();
        for _ in 0..ticks {
            let asked = c.command(&cmd, last.as_ref(), &g);
            let out = g.step(&asked, None);
            c.after_step(1.0, 1.0);
            let dt = 0.02;
            let v = out.body_velocity_m_s;
            let i = inc(
                [ratio[0] * v[0] * dt, ratio[1] * v[1] * dt],
                ratio[2] * out.body_yaw_rate_rad_s * dt,
            );
            achieved.push([i.dx_m[0] / dt, i.dx_m[1] / dt, i.dyaw_rad / dt]);
            last = Some(i);
        }
        (c, g, achieved)
    }

    fn mean(v: &[[f64; 3]]) -> [f64; 3] {
        let n = v.len() as f64;
        [0, 1, 2].map(|i| v.iter().map(|a| a[i]).sum::<f64>() / n)
    }

    #[test]
    fn a_constant_shortfall_is_corrected_to_the_command() {
        // 90 % of the forward motion, 105 % of the sideways, 93 % of the turn
        let (c, _, achieved) = run([0.9, 1.05, 0.93], walk([0.06, 0.03], 0.2), 500);
        let m = mean(&achieved[250..]);
        assert!((m[0] - 0.06).abs() < 0.0006, "{m:?}");
        assert!((m[1] - 0.03).abs() < 0.0003, "{m:?}");
        assert!((m[2] - 0.2).abs() < 0.002, "{m:?}");
        let (dv, dw) = c.correction();
        assert!(dv[0] > 0.005 && dv[1] < 0.0 && dw > 0.01, "{dv:?} {dw}");
        assert_eq!(c.flags() & odometry_flags::SATURATED, 0);
    }

    #[test]
    fn the_heading_is_held_while_the_yaw_command_is_zero() {
        // the body turns by itself at 0.01 rad/s while walking straight (a pull to one side)
        let mut g = gait();
        let mut c = Corrector::new(both());
        let cmd = walk([0.05, 0.0], 0.0);
        let (mut last, mut heading) = (None::<Increment>, 0.0f64);
        for k in 0..1000 {
            let asked = c.command(&cmd, last.as_ref(), &g);
            let out = g.step(&asked, None);
            let dt = 0.02;
            let dyaw = (out.body_yaw_rate_rad_s + 0.01) * dt;
            heading += dyaw;
            last = Some(inc([out.body_velocity_m_s[0] * dt, 0.0], dyaw));
            if k > 300 {
                assert!(heading.abs() < 0.01, "tick {k}: heading {heading}");
            }
        }
        assert!(
            (c.correction().1 + 0.01).abs() < 0.002,
            "{:?}",
            c.correction()
        );
    }

    #[test]
    fn the_correction_is_bounded_and_does_not_wind_up() {
        // the estimate says the body does not move at all (a frozen servo reading)
        let cmd = walk([0.08, 0.0], 0.0);
        let (c, _, _) = run([0.0, 0.0, 0.0], cmd, 300);
        let (dv, dw) = c.correction();
        let d = ClosedLoopConfig::default();
        let bound = d.max_correction_fraction * 0.08 + d.max_velocity_correction_m_s;
        assert!((dv[0] - bound).abs() < 1e-9, "{dv:?}");
        assert!(dw.abs() < 1e-12);
        assert_ne!(c.flags() & odometry_flags::SATURATED, 0);
        // the error held at what the bound needs: back on a good estimate, the correction
        // leaves the bound at once instead of unwinding a long integral
        let (e, _) = c.error();
        assert!(
            (e[0] - bound * d.velocity_time_constant_s).abs() < 1e-9,
            "{e:?}"
        );
    }

    #[test]
    fn the_gaits_caps_stay_and_stop_the_integration() {
        let g = gait();
        let mut c = Corrector::new(both());
        // far over the yaw cap on the spot, and the estimate says the body does not turn: the
        // cap lets no correction through, and the error stops growing against it
        let cmd = walk([0.0, 0.0], 3.0);
        let (_, w_cap) = g.followable(cmd.velocity_m_s, cmd.yaw_rate_rad_s);
        let mut errors = Vec::new();
        for _ in 0..200 {
            let asked = period(&mut c, &cmd, Some(&inc([0.0; 2], 0.0)), &g);
            let (_, w) = g.followable(asked.velocity_m_s, asked.yaw_rate_rad_s);
            assert_eq!(w, w_cap, "the planner still caps what it is asked");
            errors.push(c.error().1);
        }
        assert!(c.correction().1.abs() < 1e-9, "{:?}", c.correction());
        assert_ne!(c.flags() & odometry_flags::SATURATED, 0);
        let bound = (0.25 * w_cap + 0.05) * 0.5;
        assert!(errors.iter().all(|e| *e <= bound + 1e-12), "{bound}");
    }

    #[test]
    fn stop_release_mode_change_and_disabled_pass_the_command_through_and_reset() {
        let g = gait();
        let mut c = Corrector::new(both());
        let cmd = walk([0.05, 0.0], 0.0);
        for _ in 0..50 {
            period(&mut c, &cmd, Some(&inc([0.0; 2], 0.0)), &g);
        }
        assert!(c.correction().0[0] > 0.0);
        for other in [
            MotionCommand::stop(),
            MotionCommand::default(),
            MotionCommand {
                mode: GaitMode::FurthestBehind as u8,
                ..cmd
            },
            MotionCommand {
                mode: GaitMode::BalanceStand as u8,
                ..cmd
            },
            MotionCommand {
                mode: GaitMode::BalanceWalk as u8,
                ..cmd
            },
            MotionCommand {
                velocity_m_s: [f64::NAN, 0.0],
                ..cmd
            },
        ] {
            let mut c2 = c.clone();
            // (Debug text: a NaN is not equal to itself)
            let passed = c2.command(&other, Some(&inc([0.0; 2], 0.0)), &g);
            assert_eq!(format!("{passed:?}"), format!("{other:?}"));
            assert_eq!(c2.correction(), ([0.0; 2], 0.0));
            assert_eq!(c2.error(), ([0.0; 2], 0.0));
        }
        let mut off = Corrector::new(ClosedLoopConfig {
            enabled: false,
            ..both()
        });
        for _ in 0..50 {
            assert_eq!(off.command(&cmd, Some(&inc([0.0; 2], 0.0)), &g), cmd);
        }
        assert_eq!(off.flags(), 0);
    }

    #[test]
    fn a_slowed_body_and_an_estimate_without_measurement_are_no_shortfall() {
        let g = gait();
        let cfg = ClosedLoopConfig {
            reference_delay_periods: 0,
            ..both()
        };
        let mut c = Corrector::new(cfg);
        let cmd = walk([0.05, 0.0], 0.0);
        let still = inc([0.0; 2], 0.0);
        // the reference ramps from rest: 8 mm/s in the first period, compared with the next
        // reading (which shows that period)
        period(&mut c, &cmd, Some(&still), &g);
        c.command(&cmd, Some(&still), &g);
        let e0 = c.error().0[0];
        assert!((e0 - 0.008 * 0.02).abs() < 1e-12, "{e0}");
        // the planner halts the body in this period: its reference is nothing, and the
        // correction backs off all the way
        let mut halted = c.clone();
        halted.after_step(0.0, 0.0);
        halted.command(&cmd, Some(&still), &g);
        assert_eq!(halted.error().0[0], 0.0);
        // slowed to half: half of it, on half the error
        let mut half = c.clone();
        half.after_step(0.5, 0.5);
        half.command(&cmd, Some(&still), &g);
        assert!((half.error().0[0] - 0.5 * e0 - 0.5 * 0.016 * 0.02).abs() < 1e-12);
        // a reading on too few feet: neither its motion nor the reference of its period count
        c.after_step(1.0, 1.0);
        let e1 = c.error();
        let blind = Increment {
            measured: false,
            status: odometry_status::FEW_FEET,
            ..inc([0.01, 0.0], 0.0)
        };
        c.command(&cmd, Some(&blind), &g);
        assert_eq!(c.error().0, e1.0);
        assert_ne!(c.flags() & odometry_flags::FROZEN, 0);
        // no estimate at all: nothing counts either
        c.after_step(1.0, 1.0);
        let e2 = c.error();
        c.command(&cmd, None, &g);
        assert_eq!(c.error(), e2);
    }

    #[test]
    fn the_yaw_stick_coming_back_holds_the_heading_of_that_moment() {
        let g = gait();
        let mut c = Corrector::new(ClosedLoopConfig {
            reference_delay_periods: 0,
            ..both()
        });
        // turning, the body lagging: a heading error builds up
        for _ in 0..20 {
            period(
                &mut c,
                &walk([0.0, 0.0], 0.3),
                Some(&inc([0.0; 2], 0.0)),
                &g,
            );
        }
        assert!(c.error().1 > 0.0);
        let before = c.error().1;
        period(
            &mut c,
            &walk([0.05, 0.0], 0.0),
            Some(&inc([0.0; 2], 0.0)),
            &g,
        );
        // the error of the turn is dropped; only the last turning period's reference (0.3 rad/s
        // for 20 ms, which this reading shows) is in it
        let ramp = 0.3 * 0.02;
        assert!(before > 2.0 * ramp, "{before}");
        assert!((c.error().1 - ramp).abs() < 1e-9, "{:?}", c.error());
    }

    /// By default only the yaw rate and the heading are corrected: a body that falls short keeps
    /// its shortfall, a body that turns short gets its turn.
    #[test]
    fn by_default_the_velocity_is_left_as_commanded() {
        let mut g = gait();
        let mut c = Corrector::new(ClosedLoopConfig::default());
        let cmd = walk([0.06, 0.0], 0.2);
        let mut last: Option<Increment> = None;
        for _ in 0..300 {
            let asked = c.command(&cmd, last.as_ref(), &g);
            let out = g.step(&asked, None);
            c.after_step(1.0, 1.0);
            let v = out.body_velocity_m_s;
            last = Some(inc(
                [0.9 * v[0] * 0.02, 0.9 * v[1] * 0.02],
                0.9 * out.body_yaw_rate_rad_s * 0.02,
            ));
        }
        let (dv, dw) = c.correction();
        assert_eq!(dv, [0.0; 2]);
        assert!((dw - 0.2 / 9.0).abs() < 0.005, "{dw}");
    }

    #[test]
    fn bad_config_values_are_named() {
        assert_eq!(ClosedLoopConfig::default().invalid_field(), None);
        let bad = ClosedLoopConfig {
            velocity_time_constant_s: 0.0,
            ..ClosedLoopConfig::default()
        };
        assert_eq!(
            bad.invalid_field().map(|(f, _)| f),
            Some("closed_loop.velocity_time_constant_s")
        );
    }
}
