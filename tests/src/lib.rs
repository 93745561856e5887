//! The in-process closed-loop harness: a scenario played through the gait, IK and sim-plant
//! libraries in one process, as fast as the CPU allows.
//!
//! This is the thesis's model-in-the-loop run in Rust: the very code the processes run, stepped in
//! the same order the process chain runs it (scenario command -> gait tick -> IK -> plant), with
//! the plant's IMU sample fed back to the gait. It gives the same servo commands as the
//! multi-process run up to the timing of command changes (see `tests/equivalence.rs`), and the
//! locomotion checks of `tests/locomotion.rs` stand on it.

use hexapod_gait::{Gait, GaitConfig};
use hexapod_ik::{Ik, IkOptions};
use hexapod_remote::scenario::Scenario;
use hexapod_sim_plant::{Plant, PlantConfig};
use hexapod_types::{BodyTruth, FootTargets, JointTargets, MotionCommand, RobotDescription};

/// How to run the loop.
#[derive(Debug, Clone)]
pub struct HarnessConfig {
    /// Gait control rate, Hz (the process default is 50).
    pub rate_hz: f64,
    /// Plant options (noise, seed).
    pub plant: PlantConfig,
}

impl Default for HarnessConfig {
    fn default() -> Self {
        Self {
            rate_hz: 50.0,
            plant: PlantConfig::default(),
        }
    }
}

/// Everything one run produced, one entry per control tick.
#[derive(Debug, Default, Clone)]
pub struct Trace {
    /// Simulated time of each tick, seconds.
    pub t_s: Vec<f64>,
    /// The command the gait saw.
    pub commands: Vec<MotionCommand>,
    /// The gait's output.
    pub feet: Vec<FootTargets>,
    /// The IK's output.
    pub joints: Vec<JointTargets>,
    /// The plant's ground truth after the tick.
    pub truth: Vec<BodyTruth>,
}

/// The three libraries wired as the process chain wires them.
#[derive(Debug)]
pub struct ClosedLoop {
    gait: Gait,
    ik: Ik,
    plant: Plant,
    period_s: f64,
    tick: u64,
}

/// Why a run could not start.
#[derive(Debug, thiserror::Error)]
pub enum HarnessError {
    /// The gait refused its configuration.
    #[error("gait: {0}")]
    Gait(String),
}

impl ClosedLoop {
    /// A loop for `desc`, the robot standing at its default stance.
    pub fn new(desc: &RobotDescription, config: &HarnessConfig) -> Result<Self, HarnessError> {
        let gait_config = GaitConfig {
            rate_hz: config.rate_hz,
            ..GaitConfig::default()
        };
        let gait = Gait::new(desc, gait_config).map_err(|e| HarnessError::Gait(e.to_string()))?;
        let period_s = 1.0 / config.rate_hz;
        let ik = Ik::new(
            desc,
            IkOptions {
                period_s,
                ..IkOptions::default()
            },
        );
        Ok(Self {
            gait,
            ik,
            plant: Plant::new(desc, config.plant.clone()),
            period_s,
            tick: 0,
        })
    }

    /// One control tick: gait (with the plant's IMU), IK, plant for one period.
    pub fn step(&mut self, cmd: &MotionCommand) -> (FootTargets, JointTargets, BodyTruth) {
        let imu = self.plant.imu_sample();
        let mut feet = self.gait.step(cmd, Some(&imu));
        self.tick += 1;
        feet.header.seq = self.tick;
        let mut joints = self.ik.solve(&feet);
        joints.header.seq = self.tick;
        self.plant.apply_joint_targets(&joints);
        self.plant.step(self.period_s);
        (feet, joints, self.plant.truth())
    }

    /// The plant, for events and inspection.
    pub fn plant_mut(&mut self) -> &mut Plant {
        &mut self.plant
    }

    /// The control period, seconds.
    pub fn period_s(&self) -> f64 {
        self.period_s
    }
}

/// Plays `scenario` from start to end through a fresh loop and returns the trace.
pub fn run_scenario(
    desc: &RobotDescription,
    scenario: &Scenario,
    config: &HarnessConfig,
) -> Result<Trace, HarnessError> {
    let mut lp = ClosedLoop::new(desc, config)?;
    let mut trace = Trace::default();
    let ticks = (scenario.duration_s() / lp.period_s()).ceil() as u64;
    let mut t_prev = -1.0;
    for k in 0..ticks {
        let t = k as f64 * lp.period_s();
        for ev in scenario.events_between(t_prev, t) {
            lp.plant_mut().control(&ev);
        }
        t_prev = t;
        let cmd = scenario.command_at(t);
        let (feet, joints, truth) = lp.step(&cmd);
        trace.t_s.push(t);
        trace.commands.push(cmd);
        trace.feet.push(feet);
        trace.joints.push(joints);
        trace.truth.push(truth);
    }
    Ok(trace)
}
