//! A seeded random Commander: new stick positions every control sample, the height triggers and
//! now and then a mode button, turned into motion commands by the remote's own mapping
//! ([`hexapod_remote::mapping::Mapper`]), exactly as frames from the XBee would be.
//!
//! The sit button is never pressed: sitting down ends on the floor, which the checks count as a
//! fall. The buttons are mapped so that every press reaches something: R1 cycles what the
//! sticks do (walk, body translate, body rotate, single leg), R2 the gait (or, in single-leg
//! mode, the leg), R3, L4, L5 and L6 the modes furthest-behind, time-to-boundary, combined and
//! balance-walk ([`RandomSticks::buttons`]). The generator is SplitMix64, so a seed names a run
//! on every machine.

use hexapod_remote::commander::CommanderFrame;
use hexapod_remote::mapping::{ButtonAction, ButtonMap, Mapper, MappingConfig};
use hexapod_types::{MotionCommand, buttons};

/// The Commander's stick range (signed byte - 128, about +-102 on the stock remote).
pub const STICK_MAX: i64 = 102;

/// A random remote.
#[derive(Debug, Clone)]
pub struct RandomSticks {
    state: u64,
    mapper: Mapper,
    /// Chance per sample that one mode button is pressed.
    pub mode_press_p: f64,
    /// Chance per sample that the sticks and triggers move (1: every sample).
    pub change_p: f64,
    /// Largest random floor roll and pitch, degrees (0: the floor stays level).
    pub floor_max_deg: f64,
    /// Chance per sample of a floor step when `floor_max_deg` > 0.
    pub floor_step_p: f64,
    held: (i8, i8, i8, i8, u8),
}

impl RandomSticks {
    /// The side buttons' actions: the PhantomX mapping's control-mode and next-gait on R1 and
    /// R2, and a walking or balancing mode on each other button (never sit).
    pub fn buttons() -> ButtonMap {
        ButtonMap {
            r1: ButtonAction::ControlMode,
            r2: ButtonAction::NextGait,
            r3: ButtonAction::FurthestBehind,
            l4: ButtonAction::TimeToBoundary,
            l5: ButtonAction::Combined,
            l6: ButtonAction::BalanceWalk,
        }
    }

    /// A remote whose inputs are fixed by `seed`, with the PhantomX mapping's sticks and limits
    /// and [`RandomSticks::buttons`].
    pub fn new(seed: u64) -> Self {
        Self {
            state: seed,
            mapper: Mapper::new(MappingConfig {
                buttons: Self::buttons(),
                ..MappingConfig::default()
            }),
            // about one mode change every 10 s at 50 Hz
            mode_press_p: 1.0 / 500.0,
            change_p: 1.0,
            floor_max_deg: 0.0,
            // about one floor step every 20 s at 50 Hz
            floor_step_p: 1.0 / 1000.0,
            held: (0, 0, 0, 0, 0),
        }
    }

    /// The same remote on a floor that steps now and then to a random roll and pitch of up to
    /// `max_deg` (the plant's `FLOOR_STEP`, thesis Figure 4.10).
    pub fn with_floor_steps(mut self, max_deg: f64) -> Self {
        self.floor_max_deg = max_deg;
        self
    }

    /// A floor step due at this sample, if any (never when `floor_max_deg` is 0, so the stick
    /// sequence of a seed does not depend on whether floor steps are asked for elsewhere).
    pub fn floor_event(&mut self) -> Option<hexapod_types::SimControl> {
        if self.floor_max_deg <= 0.0 || self.unit() >= self.floor_step_p {
            return None;
        }
        let m = self.floor_max_deg;
        let (roll, pitch) = ((2.0 * self.unit() - 1.0) * m, (2.0 * self.unit() - 1.0) * m);
        Some(hexapod_types::SimControl {
            floor_rpy_rad: [roll.to_radians(), pitch.to_radians(), 0.0],
            command: hexapod_types::sim_command::FLOOR_STEP,
            ..hexapod_types::SimControl::default()
        })
    }

    /// The same remote, its sticks moving with chance `p` per sample (held meanwhile).
    pub fn with_change_p(mut self, p: f64) -> Self {
        self.change_p = p;
        self
    }

    fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    fn stick(&mut self) -> i8 {
        let span = 2 * STICK_MAX as u64 + 1;
        // the range fits an i8 by construction
        let v = (self.next_u64() % span) as i64 - STICK_MAX;
        i8::try_from(v).unwrap_or(0)
    }

    /// The next frame: all four sticks and the triggers new (with chance `change_p`, else
    /// held), sometimes a mode button.
    pub fn frame(&mut self) -> CommanderFrame {
        if self.change_p >= 1.0 || self.unit() < self.change_p {
            let (rv, rh, lv, lh) = (self.stick(), self.stick(), self.stick(), self.stick());
            let trig = match self.next_u64() % 3 {
                1 => buttons::RT,
                2 => buttons::LT,
                _ => 0,
            };
            self.held = (rv, rh, lv, lh, trig);
        }
        let (rv, rh, lv, lh, mut b) = self.held;
        if self.unit() < self.mode_press_p {
            const MODES: [u8; 6] = [
                buttons::R1,
                buttons::R2,
                buttons::R3,
                buttons::L4,
                buttons::L5,
                buttons::L6,
            ];
            b |= MODES[(self.next_u64() % MODES.len() as u64) as usize];
        }
        CommanderFrame::new(rv, rh, lv, lh, b, 0)
    }

    /// The next motion command (header default).
    pub fn command(&mut self) -> MotionCommand {
        let f = self.frame();
        self.mapper.map(&f)
    }
}

/// What a random-stick run did, and the first rule it broke.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SoakResult {
    /// Control ticks run.
    pub ticks: u64,
    /// Simulated seconds.
    pub sim_s: f64,
    /// Ground-truth path length walked, metres.
    pub path_m: f64,
    /// Total |yaw| turned, degrees.
    pub turned_deg: f64,
    /// Legs lifted (stance to swing transitions).
    pub lifts: u64,
    /// Ticks with three legs in the air.
    pub ticks_three_in_air: u64,
    /// Ticks spent in each gait mode (index = mode value).
    pub mode_ticks: [u64; 8],
    /// Ticks spent in each gait (index = gait value).
    pub gait_ticks: [u64; 5],
    /// Ticks with the body posed over its feet (an offset or an angle not zero).
    pub posed_ticks: u64,
    /// Ticks with a leg held up in single-leg mode.
    pub single_leg_ticks: u64,
    /// Ticks the gait limited the command, slowed or halted the body.
    pub limited_ticks: u64,
    /// The largest joint target step in one period, degrees.
    pub max_joint_step_deg: f64,
    /// Floor steps applied.
    pub floor_steps: u64,
    /// The first broken rule: tick and text.
    pub violation: Option<(u64, String)>,
}

/// Runs the closed loop for `sim_s` simulated seconds with the random remote `sticks`, checking every rule of [`crate::checks::Checker`] each tick; stops at the first
/// broken rule.
pub fn soak(
    desc: &hexapod_types::RobotDescription,
    config: &crate::HarnessConfig,
    mut sticks: RandomSticks,
    sim_s: f64,
) -> Result<SoakResult, crate::HarnessError> {
    use hexapod_types::{feet_flags, phase};
    let mut lp = crate::ClosedLoop::new(desc, config)?;
    let checker = crate::checks::Checker::new(desc);
    let period = lp.period_s();
    let ticks = (sim_s / period).ceil() as u64;
    let mut r = SoakResult::default();
    let mut prev: Option<(
        hexapod_types::FootTargets,
        hexapod_types::JointTargets,
        hexapod_types::BodyTruth,
    )> = None;
    for k in 0..ticks {
        if let Some(ev) = sticks.floor_event() {
            lp.plant_mut().control(&ev);
            r.floor_steps += 1;
        }
        let cmd = sticks.command();
        let (feet, joints, truth) = lp.step(&cmd);
        r.ticks = k + 1;
        let mut verdict = checker.check(&feet, &joints, &truth);
        if let Some((pf, pj, pt)) = &prev {
            if verdict.is_ok() {
                verdict = checker.check_step(pj, &joints, period);
            }
            for leg in 0..hexapod_types::LEGS {
                r.lifts +=
                    u64::from(pf.phase[leg] == phase::STANCE && feet.phase[leg] == phase::SWING);
            }
            r.path_m += (truth.position_m[0] - pt.position_m[0])
                .hypot(truth.position_m[1] - pt.position_m[1]);
            let dyaw = truth.rpy_rad[2] - pt.rpy_rad[2];
            let dyaw = (dyaw + core::f64::consts::PI).rem_euclid(core::f64::consts::TAU)
                - core::f64::consts::PI;
            r.turned_deg += dyaw.abs().to_degrees();
            let step = pj
                .angles_rad
                .iter()
                .zip(&joints.angles_rad)
                .map(|(a, b)| (b - a).abs())
                .fold(0.0, f64::max);
            r.max_joint_step_deg = r.max_joint_step_deg.max(step.to_degrees());
        }
        r.ticks_three_in_air +=
            u64::from(feet.phase.iter().filter(|p| **p == phase::SWING).count() == 3);
        if let Some(slot) = r.mode_ticks.get_mut(usize::from(feet.mode)) {
            *slot += 1;
        }
        if let Some(slot) = r.gait_ticks.get_mut(usize::from(feet.gait)) {
            *slot += 1;
        }
        r.posed_ticks += u64::from(feet.body_offset_m != [0.0; 2] || feet.body_rpy_rad != [0.0; 3]);
        r.single_leg_ticks += u64::from(feet.single_leg != 0);
        r.limited_ticks += u64::from(
            feet.flags & (feet_flags::COMMAND_LIMITED | feet_flags::SLOWED | feet_flags::HALTED)
                != 0,
        );
        if let Err(why) = verdict {
            r.violation = Some((
                k,
                format!("t = {:.2} s: {why}; command {cmd:?}", k as f64 * period),
            ));
            break;
        }
        prev = Some((feet, joints, truth));
    }
    r.sim_s = r.ticks as f64 * period;
    Ok(r)
}
