//! The servo's speed limit as a bound on goal steps: defence in depth for the servo bus and the
//! sim's services face, so that no goal written moves further since the last one than the servo
//! itself can move in the time between them, whatever arrives from upstream (a restarted gait or
//! ik, a glitch). It lives here, below both process crates, so the two apply one rule.
//!
//! The rule ([`SlewLimit::step`]): a goal may move at most `floor(ticks_per_s * dt)` whole ticks
//! from the previous goal written, `dt` being the real time since that write, capped at
//! [`SlewLimit::max_dt_s`] (two nominal periods: a write after a pause is no licence for a jump;
//! one late period still lets the goal catch up the step it missed). A target within the bound
//! is passed unchanged; one beyond it is cut to the bound, on the target's side, never past it.
//! The first goal after start ([`GoalLimiter::new`]) is bounded from the servo's present
//! position, as if one nominal period had passed. Goals are clamped to the servo's tick range.
//! Whole ticks and the floor keep the bound exact in what reaches the servo (a write sooner than
//! one tick's time, 0.87 ms for an AX-12A, holds).
//!
//! Pure: no clock (every call takes its time), no I/O, no panics on any input; garbage (a NaN or
//! negative speed, period or time) falls on the safe side: no motion.

/// How far a goal may move in a given time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlewLimit {
    ticks_per_s: f64,
    nominal_period_s: f64,
    max_tick: u16,
}

/// Elapsed times beyond this many nominal periods count as this many.
pub const MAX_DT_PERIODS: f64 = 2.0;

/// `v` if finite and positive, else 0.
fn sane(v: f64) -> f64 {
    if v.is_finite() && v > 0.0 { v } else { 0.0 }
}

impl SlewLimit {
    /// A servo that turns at most `ticks_per_s`, sent goals every `nominal_period_s`, with ticks
    /// `0..=max_tick`.
    pub fn new(ticks_per_s: f64, nominal_period_s: f64, max_tick: u16) -> Self {
        Self {
            ticks_per_s: sane(ticks_per_s),
            nominal_period_s: sane(nominal_period_s),
            max_tick,
        }
    }

    /// The same from a speed in degrees per second and the size of a tick in degrees.
    pub fn from_deg(
        speed_deg_s: f64,
        deg_per_tick: f64,
        nominal_period_s: f64,
        max_tick: u16,
    ) -> Self {
        let ticks_per_s = if sane(deg_per_tick) > 0.0 {
            sane(speed_deg_s) / deg_per_tick
        } else {
            0.0
        };
        Self::new(ticks_per_s, nominal_period_s, max_tick)
    }

    /// The servo's speed, ticks per second.
    pub fn ticks_per_s(&self) -> f64 {
        self.ticks_per_s
    }

    /// The nominal time between goals, seconds.
    pub fn nominal_period_s(&self) -> f64 {
        self.nominal_period_s
    }

    /// The longest elapsed time a step is granted, seconds ([`MAX_DT_PERIODS`] nominal periods).
    pub fn max_dt_s(&self) -> f64 {
        MAX_DT_PERIODS * self.nominal_period_s
    }

    /// The servo's last tick.
    pub fn max_tick(&self) -> u16 {
        self.max_tick
    }

    /// The most whole ticks a goal may move `dt_s` after the previous one.
    pub fn max_step(&self, dt_s: f64) -> u16 {
        let dt = sane(dt_s).min(self.max_dt_s());
        // Both factors are finite and non-negative, so the product is too; `as` saturates.
        (self.ticks_per_s * dt).floor().min(f64::from(u16::MAX)) as u16
    }

    /// The goal to write `dt_s` after `from`, towards `target`.
    pub fn step(&self, from: u16, target: u16, dt_s: f64) -> u16 {
        self.step_by(from, target, self.max_step(dt_s))
    }

    /// [`SlewLimit::step`] with the step already worked out (one per set of goals).
    fn step_by(&self, from: u16, target: u16, max: u16) -> u16 {
        let from = from.min(self.max_tick);
        let target = target.min(self.max_tick);
        if target >= from {
            from.saturating_add(max).min(target)
        } else {
            from.saturating_sub(max).max(target)
        }
    }
}

/// The goals last written to `N` servos, and when: each new set is bounded by [`SlewLimit`].
#[derive(Debug, Clone, PartialEq)]
pub struct GoalLimiter<const N: usize> {
    limit: SlewLimit,
    last: [u16; N],
    last_s: Option<f64>,
}

impl<const N: usize> GoalLimiter<N> {
    /// Starts from the servos' present positions: the first goals are bounded from there, as if
    /// one nominal period had passed.
    pub fn new(limit: SlewLimit, present: [u16; N]) -> Self {
        Self {
            limit,
            last: present.map(|p| p.min(limit.max_tick)),
            last_s: None,
        }
    }

    /// The rule.
    pub fn rule(&self) -> &SlewLimit {
        &self.limit
    }

    /// The goals last written (or the present positions before any).
    pub fn last(&self) -> [u16; N] {
        self.last
    }

    /// The goals to write at `now_s` for `targets`, remembered as written.
    pub fn limit(&mut self, now_s: f64, targets: &[u16; N]) -> [u16; N] {
        let dt = match self.last_s {
            None => self.limit.nominal_period_s,
            // Time going backwards, or a NaN, grants nothing (and is not remembered).
            Some(t) => now_s - t,
        };
        let max = self.limit.max_step(dt);
        for (last, target) in self.last.iter_mut().zip(targets) {
            *last = self.limit.step_by(*last, *target, max);
        }
        if now_s.is_finite() && self.last_s.is_none_or(|t| now_s >= t) {
            self.last_s = Some(now_s);
        }
        self.last
    }

    /// Servo `index` is at `present` and its goal was set there outside the limiter (it came
    /// back online, its torque was restored): bound its next goal from there.
    pub fn reset(&mut self, index: usize, present: u16) {
        if let Some(last) = self.last.get_mut(index) {
            *last = present.min(self.limit.max_tick);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The AX-12A: 336.88 deg/s, 300 degrees over 1024 ticks, 50 Hz.
    fn ax12() -> SlewLimit {
        SlewLimit::from_deg(336.88, 300.0 / 1024.0, 0.02, 1023)
    }

    #[test]
    fn the_ax12a_moves_22_whole_ticks_in_a_50_hz_period_and_45_at_most() {
        let l = ax12();
        assert!((l.ticks_per_s() - 1149.884).abs() < 1e-3);
        assert_eq!(l.max_step(0.02), 22);
        assert_eq!(l.max_step(0.04), 45);
        assert_eq!(l.max_step(0.5), 45, "a pause is capped at two periods");
        assert_eq!(l.max_step(60.0), 45);
    }

    #[test]
    fn every_step_at_every_period_from_1_to_100_ms_is_cut_to_the_limit_and_never_overshoots() {
        let l = ax12();
        for ms in 1..=100u32 {
            let dt = f64::from(ms) * 1e-3;
            let bound = (l.ticks_per_s() * dt.min(0.04)).floor() as u16;
            for from in [0u16, 1, 300, 512, 1000, 1023] {
                for target in 0..=1023u16 {
                    let g = l.step(from, target, dt);
                    let (lo, hi) = (from.min(target), from.max(target));
                    assert!(
                        (lo..=hi).contains(&g),
                        "{ms} ms {from}->{target}: {g} overshoots"
                    );
                    let want = if from.abs_diff(target) <= bound {
                        target
                    } else if target > from {
                        from + bound
                    } else {
                        from - bound
                    };
                    assert_eq!(g, want, "{ms} ms {from}->{target}");
                }
            }
        }
    }

    #[test]
    fn a_target_within_the_limit_is_passed_unchanged() {
        let l = ax12();
        for d in 0..=22u16 {
            assert_eq!(l.step(500, 500 + d, 0.02), 500 + d);
            assert_eq!(l.step(500, 500 - d, 0.02), 500 - d);
        }
        assert_eq!(l.step(500, 523, 0.02), 522, "one tick beyond is cut");
    }

    #[test]
    fn garbage_cannot_move_a_goal_out_of_range_or_at_all() {
        let l = ax12();
        for dt in [f64::NAN, -1.0, f64::NEG_INFINITY, f64::INFINITY, 0.0] {
            assert_eq!(l.step(500, 900, dt), 500, "dt {dt}");
        }
        assert_eq!(l.step(500, 900, 1e300), 545, "capped");
        assert_eq!(l.step(1023, u16::MAX, 0.02), 1023, "clamped to the range");
        assert_eq!(l.step(u16::MAX, 0, 0.02), 1001, "from beyond the range");
        for bad in [
            SlewLimit::new(f64::NAN, 0.02, 1023),
            SlewLimit::new(-5.0, 0.02, 1023),
            SlewLimit::new(1000.0, f64::NAN, 1023),
            SlewLimit::from_deg(336.88, 0.0, 0.02, 1023),
        ] {
            assert_eq!(bad.step(500, 900, 0.02), 500, "{bad:?}");
        }
    }

    #[test]
    fn the_first_goal_after_start_is_limited_from_the_present_position() {
        let mut g = GoalLimiter::new(ax12(), [300u16, 700, 512]);
        // however long after start the first targets come, one nominal period's step
        assert_eq!(g.limit(1_000.0, &[900, 100, 512]), [322, 678, 512]);
        // then the real time since the last write, capped
        assert_eq!(g.limit(1_000.01, &[900, 100, 512]), [333, 667, 512]);
        assert_eq!(g.limit(1_005.0, &[900, 100, 512]), [378, 622, 512]);
        assert_eq!(g.last(), [378, 622, 512]);
    }

    #[test]
    fn time_going_backwards_grants_nothing_and_a_reset_servo_starts_from_where_it_is() {
        let mut g = GoalLimiter::new(ax12(), [500u16; 2]);
        g.limit(10.0, &[500, 500]);
        assert_eq!(g.limit(9.0, &[900, 900]), [500, 500]);
        assert_eq!(g.limit(f64::NAN, &[900, 900]), [500, 500]);
        // the clock was not moved back: 20 ms after the last good time
        assert_eq!(g.limit(10.02, &[900, 900]), [522, 522]);
        g.reset(1, 800);
        g.reset(7, 800); // no such servo: nothing
        assert_eq!(g.limit(10.04, &[900, 900]), [544, 822]);
    }

    #[test]
    fn a_walk_below_the_servos_speed_is_followed_exactly() {
        // the gait plans at 0.8 of the saturation speed: 18.4 ticks per 20 ms period
        let mut g = GoalLimiter::new(ax12(), [512u16]);
        let mut t = 0.0;
        for k in 0..500u32 {
            t += 0.02;
            let phase = f64::from(k) * 0.02 * std::f64::consts::TAU;
            let target = (512.0 + 150.0 * phase.sin()).round() as u16;
            assert_eq!(g.limit(t, &[target]), [target], "period {k}");
        }
    }
}
