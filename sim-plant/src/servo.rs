//! One AX-12A as the thesis identified it, plus the behaviour the thesis saw on the robot.
//!
//! The dynamics are equation 4.1 with Table A.1: a discrete PID from position error (in the
//! description's `error_unit`, ticks for the PhantomX) to
//! speed (degrees per second), saturated at 336.88 deg/s (or at the moving-speed register when one is
//! set), integrated over Ts = 0.01 s. Equation 4.1 is taken literally:
//!
//! `C(z) = P + I*Ts/(1 - z) + D*N / (1 + N*Ts/(z - 1))`
//!
//! so the integrator is `y[k+1] = y[k] - I*Ts*e[k]` (with the identified negative I this integrates
//! the error with a small positive gain, the stable reading) and the filtered derivative is
//! `y[k] = (1 - N*Ts)*y[k-1] + D*N*(e[k] - e[k-1])` (with the negative D it is the short backwards
//! kick that the thesis measured as a response delay).
//!
//! What the identified model leaves out, and the robot shows, is modelled on top:
//! - The encoder: present position is reported in whole ticks. (The error itself is taken on the
//!   continuous horn position: on the rounded one a loaded servo hunts between two ticks, which
//!   would shake the simulated body at the micrometre level and show as accelerometer noise.)
//! - Compliance under load: an external torque `tau` on the horn shifts the equilibrium by
//!   `tau / K`, with `K` the holding stiffness (stall torque reached at `full_torque_error_ticks`,
//!   the AX-12A's default compliance slope of 32), so a loaded servo stands a little off its goal
//!   (thesis Figures 4.2 and 4.3).
//! - The response delay with a speed limit (thesis Figure 4.7: 10 ms without a limit, which the
//!   derivative kick already gives, up to 50 ms at a limit of 11.1 rpm, register 100): a goal sent
//!   while a moving speed is set takes effect `speed_limit_delay_s * min(1, 100 / speed)` later.
//!   Goals are queued, so a stream of goals is delayed, not starved.
//! - The mechanical stops of the robot description: the horn cannot pass them.
//! - The AX-12A's overload: when the torque the servo would need exceeds its torque limit while it
//!   does not move (pushing against a stop, or a load it cannot hold) for `overload_time_s`, it sets
//!   the overload bit and drops its torque. It stays limp (the load back-drives it) until torque is
//!   enabled again, as the thesis saw on the robot.

use hexapod_types::servo_error;

use crate::snapshot::ServoSnapshot;

/// Degrees per second of one moving-speed register unit (0.111 rpm).
pub const SPEED_UNIT_DEG_S: f64 = 0.111 * 6.0;

/// Parameters shared by all servos of the plant.
#[derive(Debug, Clone, PartialEq)]
pub struct ServoParams {
    /// Proportional gain, (deg/s) per error unit.
    pub p: f64,
    /// Integral gain of equation 4.1.
    pub i: f64,
    /// Derivative gain of equation 4.1.
    pub d: f64,
    /// Derivative filter coefficient, 1/s.
    pub n: f64,
    /// Speed saturation, deg/s.
    pub saturation_deg_s: f64,
    /// Model sample time, s.
    pub ts_s: f64,
    /// Degrees per tick.
    pub deg_per_tick: f64,
    /// Model error units per tick: 1 when the gains apply to ticks, `deg_per_tick` for degrees
    /// (see `hexapod_types::robot::ErrorUnit`).
    pub error_per_tick: f64,
    /// Torque at full output, N m (AX-12A: 1.5 N m at 12 V).
    pub stall_torque_nm: f64,
    /// Position error, ticks, at which the servo gives its stall torque (compliance slope).
    pub full_torque_error_ticks: f64,
    /// How long the servo may strain at its limit without moving before it reports overload, s.
    pub overload_time_s: f64,
    /// Below this fraction of the saturation speed the servo counts as not moving.
    pub stall_speed_fraction: f64,
    /// Last valid tick (1023).
    pub max_tick: u16,
    /// Extra response delay at a moving speed of 100 (11.1 rpm), s; shorter at higher speeds.
    pub speed_limit_delay_s: f64,
}

impl ServoParams {
    /// Holding stiffness, N m per degree.
    pub fn stiffness_nm_per_deg(&self) -> f64 {
        self.stall_torque_nm / (self.full_torque_error_ticks * self.deg_per_tick)
    }
}

/// The state of one simulated servo.
#[derive(Debug, Clone, PartialEq)]
pub struct Servo {
    /// Goal position register, ticks.
    pub goal_tick: u16,
    /// Moving speed register (0 = no limit).
    pub moving_speed: u16,
    /// Torque limit register, 0..1023 of the stall torque.
    pub torque_limit: u16,
    torque_enabled: bool,
    /// Horn position, ticks, continuous (the encoder reports it rounded).
    position_ticks: f64,
    speed_deg_s: f64,
    integral: f64,
    derivative: f64,
    last_error_ticks: f64,
    strained_s: f64,
    motor_torque_nm: f64,
    error_bits: u8,
    stops: [u16; 2],
    /// Goals received but not yet acted on (speed-limit delay): tick and time left, oldest first.
    pending: [(u16, f64); PENDING],
    pending_len: usize,
}

/// Goals that can wait for the speed-limit delay at once (50 ms of a 200 Hz stream).
pub(crate) const PENDING: usize = 10;

impl Servo {
    /// A servo at rest at `tick`, holding it (torque as given), between the mechanical `stops`.
    pub fn new(tick: u16, stops: [u16; 2], torque_enabled: bool) -> Self {
        let tick = tick.clamp(stops[0], stops[1]);
        Self {
            goal_tick: tick,
            moving_speed: 0,
            torque_limit: 1023,
            torque_enabled,
            position_ticks: f64::from(tick),
            speed_deg_s: 0.0,
            integral: 0.0,
            derivative: 0.0,
            last_error_ticks: 0.0,
            strained_s: 0.0,
            motor_torque_nm: 0.0,
            error_bits: 0,
            stops,
            pending: [(0, 0.0); PENDING],
            pending_len: 0,
        }
    }

    /// A goal from the bus: acted on at once, or after the speed-limit delay when a moving speed
    /// is set.
    pub fn command_goal(&mut self, params: &ServoParams, tick: u16) {
        let tick = tick.min(params.max_tick);
        let delay = if self.moving_speed == 0 {
            0.0
        } else {
            params.speed_limit_delay_s * (100.0 / f64::from(self.moving_speed)).min(1.0)
        };
        if delay.is_nan() || delay <= 0.0 {
            self.pending_len = 0;
            self.goal_tick = tick;
            return;
        }
        if self.pending_len == PENDING {
            // the oldest has waited long enough
            self.goal_tick = self.pending[0].0;
            self.pending.copy_within(1.., 0);
            self.pending_len -= 1;
        }
        self.pending[self.pending_len] = (tick, delay);
        self.pending_len += 1;
    }

    /// The goal the bus wrote last (the register a READ gives back), even while the servo still
    /// waits out its speed-limit delay before acting on it.
    pub fn written_goal_tick(&self) -> u16 {
        match self.pending_len {
            0 => self.goal_tick,
            n => self.pending[n - 1].0,
        }
    }

    fn take_due_goals(&mut self, ts: f64) {
        // a goal whose delay has run out at the start of this sample is acted on in it
        let mut due = 0;
        for k in 0..self.pending_len {
            if self.pending[k].1 <= 1e-9 {
                self.goal_tick = self.pending[k].0;
                due = k + 1;
            }
            self.pending[k].1 -= ts;
        }
        if due > 0 {
            self.pending.copy_within(due..self.pending_len, 0);
            self.pending_len -= due;
        }
    }

    /// Present position, whole ticks.
    pub fn present_tick(&self) -> u16 {
        // the position is clamped to the stops, which are valid ticks
        self.position_ticks.round() as u16
    }

    /// Horn position, ticks, unrounded (what the leg's geometry sees).
    pub fn position_ticks(&self) -> f64 {
        self.position_ticks
    }

    /// Present speed, deg/s, positive towards larger ticks.
    pub fn speed_deg_s(&self) -> f64 {
        self.speed_deg_s
    }

    /// The torque the motor gives, N m, positive towards larger ticks.
    pub fn motor_torque_nm(&self) -> f64 {
        self.motor_torque_nm
    }

    /// Whether torque is on.
    pub fn torque_enabled(&self) -> bool {
        self.torque_enabled
    }

    /// Latched error bits (overload).
    pub fn error_bits(&self) -> u8 {
        self.error_bits
    }

    /// Turns torque on or off. Turning it on clears a latched overload, as on the AX-12A.
    pub fn set_torque_enabled(&mut self, on: bool) {
        if on && !self.torque_enabled {
            self.error_bits &= !servo_error::OVERLOAD;
            self.integral = 0.0;
            self.derivative = 0.0;
            self.last_error_ticks = f64::from(self.goal_tick) - self.position_ticks;
            self.strained_s = 0.0;
        }
        self.torque_enabled = on;
    }

    /// An alarm shutdown: torque off at once (the motor gives nothing from this instant).
    pub(crate) fn shut_down(&mut self) {
        self.torque_enabled = false;
        self.motor_torque_nm = 0.0;
        self.strained_s = 0.0;
    }

    /// Drops the queued goals and takes the horn's present position as the goal (a servo given
    /// its torque back after a shutdown holds where it stands, as the servo-bus recovers one).
    pub(crate) fn hold_where_it_stands(&mut self) {
        self.pending_len = 0;
        self.goal_tick = self.present_tick();
    }

    /// Puts the horn at `tick` at rest with the goal there too (start-up, reset).
    pub fn place(&mut self, tick: f64) {
        self.pending_len = 0;
        self.position_ticks = tick.clamp(f64::from(self.stops[0]), f64::from(self.stops[1]));
        self.speed_deg_s = 0.0;
        self.integral = 0.0;
        self.derivative = 0.0;
        self.last_error_ticks = f64::from(self.goal_tick) - self.position_ticks;
        self.strained_s = 0.0;
    }

    /// Moves the horn by `ticks` from outside within the sample [`Self::advance`] began: a foot
    /// held by the ground back-drives the joints of its leg (the gear train yields to the closed
    /// chain). The controller sees the new error on its next sample; the speed is the horn's net
    /// motion, which the overload check of [`Self::finish_sample`] judges.
    pub(crate) fn back_drive(&mut self, params: &ServoParams, ticks: f64) {
        if ticks.is_finite() {
            let (lo, hi) = (f64::from(self.stops[0]), f64::from(self.stops[1]));
            let before = self.position_ticks;
            self.position_ticks = (before + ticks).clamp(lo, hi);
            self.speed_deg_s += (self.position_ticks - before) * params.deg_per_tick / params.ts_s;
        }
    }

    fn demand_nm(&self, params: &ServoParams) -> f64 {
        let error_deg = (f64::from(self.goal_tick) - self.position_ticks) * params.deg_per_tick;
        (params.stiffness_nm_per_deg() * error_deg).abs()
    }

    fn torque_max_nm(&self, params: &ServoParams) -> f64 {
        params.stall_torque_nm * f64::from(self.torque_limit.min(1023)) / 1023.0
    }

    /// Whether the servo is still travelling to its goal (the `moving` register).
    pub fn moving(&self) -> bool {
        self.speed_deg_s.abs() > 0.5
            || (f64::from(self.goal_tick) - self.position_ticks).abs() > 1.5
    }

    /// One model sample of `params.ts_s` with an external torque on the horn (N m, positive
    /// towards larger ticks).
    pub fn tick(&mut self, params: &ServoParams, external_torque_nm: f64) {
        self.advance(params, external_torque_nm);
        self.finish_sample(params);
    }

    /// The overload check that ends a sample, on the horn's net motion in it.
    pub(crate) fn finish_sample(&mut self, params: &ServoParams) {
        if self.torque_enabled {
            self.check_overload(params);
        }
    }

    /// The servo's own motion in one sample, before anything outside moves the horn.
    pub(crate) fn advance(&mut self, params: &ServoParams, external_torque_nm: f64) {
        if self.pending_len > 0 {
            self.take_due_goals(params.ts_s);
        }
        let k_deg = params.stiffness_nm_per_deg();
        let ext = if external_torque_nm.is_finite() {
            external_torque_nm
        } else {
            0.0
        };
        // how far the load would push the horn against the servo's stiffness, degrees
        let load_shift_deg = ext / k_deg;
        let load_shift_model = load_shift_deg / params.deg_per_tick * params.error_per_tick;
        let speed = if self.torque_enabled {
            let error_ticks = f64::from(self.goal_tick) - self.position_ticks;
            let error_deg = error_ticks * params.deg_per_tick;
            let error_model = error_ticks * params.error_per_tick;
            let ts = params.ts_s;
            self.derivative = (1.0 - params.n * ts) * self.derivative
                + params.d
                    * params.n
                    * (error_ticks - self.last_error_ticks)
                    * params.error_per_tick;
            self.last_error_ticks = error_ticks;
            let limit = self.speed_limit_deg_s(params);
            let u = params.p * error_model + self.integral + self.derivative;
            let u_sat = u.clamp(-limit, limit);
            // integrate only while not saturated, so a long saturated move does not wind up
            if u == u_sat {
                self.integral = (self.integral - params.i * ts * error_model).clamp(-limit, limit);
            }
            let torque_max =
                params.stall_torque_nm * f64::from(self.torque_limit.min(1023)) / 1023.0;
            self.motor_torque_nm = (k_deg * error_deg).clamp(-torque_max, torque_max);
            u_sat + params.p * load_shift_model
        } else {
            self.motor_torque_nm = 0.0;
            // limp: the load back-drives the gear train
            (params.p * load_shift_model).clamp(-params.saturation_deg_s, params.saturation_deg_s)
        };
        let step_ticks = speed * params.ts_s / params.deg_per_tick;
        let (lo, hi) = (f64::from(self.stops[0]), f64::from(self.stops[1]));
        let before = self.position_ticks;
        self.position_ticks = (before + step_ticks).clamp(lo, hi);
        self.speed_deg_s = (self.position_ticks - before) * params.deg_per_tick / params.ts_s;
    }

    fn speed_limit_deg_s(&self, params: &ServoParams) -> f64 {
        if self.moving_speed == 0 {
            params.saturation_deg_s
        } else {
            (f64::from(self.moving_speed.min(1023)) * SPEED_UNIT_DEG_S).min(params.saturation_deg_s)
        }
    }

    fn check_overload(&mut self, params: &ServoParams) {
        let demand = self.demand_nm(params);
        let torque_max = self.torque_max_nm(params);
        let still = self.speed_deg_s.abs() < params.stall_speed_fraction * params.saturation_deg_s;
        if demand > torque_max && still {
            self.strained_s += params.ts_s;
            if self.strained_s >= params.overload_time_s {
                self.error_bits |= servo_error::OVERLOAD;
                self.torque_enabled = false;
                self.motor_torque_nm = 0.0;
                self.strained_s = 0.0;
            }
        } else {
            self.strained_s = 0.0;
        }
    }
}

impl Servo {
    /// The servo's whole dynamic state (registers, horn, controller, strain, queued goals).
    pub(crate) fn to_snapshot(&self) -> ServoSnapshot {
        ServoSnapshot {
            goal_tick: self.goal_tick,
            moving_speed: self.moving_speed,
            torque_limit: self.torque_limit,
            torque_enabled: self.torque_enabled,
            position_ticks: self.position_ticks,
            speed_deg_s: self.speed_deg_s,
            integral: self.integral,
            derivative: self.derivative,
            last_error_ticks: self.last_error_ticks,
            strained_s: self.strained_s,
            motor_torque_nm: self.motor_torque_nm,
            error_bits: self.error_bits,
            pending_goals: self.pending[..self.pending_len].to_vec(),
        }
    }

    /// Puts the state of `s` back (the stops stay this servo's, from the description); `s` has
    /// been checked by `crate::snapshot` (at most [`PENDING`] queued goals).
    pub(crate) fn restore(&mut self, s: &ServoSnapshot) {
        self.goal_tick = s.goal_tick;
        self.moving_speed = s.moving_speed;
        self.torque_limit = s.torque_limit;
        self.torque_enabled = s.torque_enabled;
        self.position_ticks = s.position_ticks;
        self.speed_deg_s = s.speed_deg_s;
        self.integral = s.integral;
        self.derivative = s.derivative;
        self.last_error_ticks = s.last_error_ticks;
        self.strained_s = s.strained_s;
        self.motor_torque_nm = s.motor_torque_nm;
        self.error_bits = s.error_bits;
        self.pending = [(0, 0.0); PENDING];
        let n = s.pending_goals.len().min(PENDING);
        self.pending[..n].copy_from_slice(&s.pending_goals[..n]);
        self.pending_len = n;
    }

    /// The mechanical stops, ticks.
    pub(crate) fn stops(&self) -> [u16; 2] {
        self.stops
    }
}
