//! The in-process closed-loop harness: a scenario played through the gait, IK and sim-plant
//! libraries in one process, as fast as the CPU allows.
//!
//! This is the thesis's model-in-the-loop run in Rust: the very code the processes run, stepped in
//! the same order the process chain runs it (scenario command -> gait tick -> IK -> plant), with
//! the plant's IMU sample fed back to the gait. It gives the same servo commands as the
//! multi-process run for the same command sequence (see `tests/equivalence.rs`), and the
//! locomotion checks of `tests/locomotion.rs` stand on it.
//!
//! - [`run_scenario`] plays a scenario file; [`Trace::summary`] turns the run into the very
//!   [`hexapod_recorder::report::Report`] that `hexapod-report` prints after a launcher sim run
//!   (the harness's messages become an in-memory [`Recording`], stamped in simulated time);
//!   [`Trace::write_mcap`] writes them with the recorder's writer, for Foxglove or the report.
//! - [`checks`] holds the per-tick safety rules (fall, lift rules, workspace, IK status) shared by
//!   the random-stick test and the `hexapod-soak` binary; [`sticks`] the seeded random remote.
//! - [`sim_run`] runs the real `hexapod-launch launch/sim.toml` for the cross-process tests.

pub mod checks;
pub mod sim_run;
pub mod sticks;
pub mod tracking;

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;

use hexapod_gait::{Event, Gait, GaitConfig, GaitCore};
use hexapod_ik::{IkCore, IkOptions};
use hexapod_imu::sim::{SimConfig, SimSource};
use hexapod_recorder::read::TopicInfo;
use hexapod_recorder::report::{Report, analyse};
use hexapod_recorder::{AnyMessage, Recorded, Recording};
use hexapod_remote::scenario::Scenario;
use hexapod_sim_plant::{Plant, PlantConfig};
use hexapod_types::{
    BodyTruth, FootTargets, Header, ImuSample, JointTargets, MotionCommand, Odometry,
    RobotDescription, ServoStates, SimControl, services,
};

/// Where the harness's simulated clock starts: the sim-plant's simulated clock starts there too
/// (a set in sim time computes this harness's joint targets exactly, `tests/tests/sim_time.rs`).
pub use hexapod_types::time::SIM_EPOCH_NS;

/// How to run the loop.
#[derive(Debug, Clone)]
pub struct HarnessConfig {
    /// Gait control rate, Hz (the process default is 50).
    pub rate_hz: f64,
    /// Plant options (noise, seed).
    pub plant: PlantConfig,
    /// Whether the gait corrects its command by its estimate of the body's motion (the
    /// process's default, `hexapod-gait` without `--no-closed-loop`); the estimate is made
    /// either way.
    pub closed_loop: bool,
    /// The gait's tuning, when not its default (its `rate_hz` and `closed_loop.enabled` are
    /// this config's all the same).
    pub gait: Option<GaitConfig>,
    /// The IK's lead of the stance servos by their sag (`hexapod-ik --preload`; off by default).
    pub preload: Option<hexapod_ik::Preload>,
}

impl Default for HarnessConfig {
    fn default() -> Self {
        Self {
            rate_hz: 50.0,
            plant: PlantConfig::default(),
            closed_loop: GaitConfig::default().closed_loop.enabled,
            gait: None,
            preload: None,
        }
    }
}

impl HarnessConfig {
    /// The default loop with the closed loop switched on or off.
    pub fn with_closed_loop(closed_loop: bool) -> Self {
        Self {
            closed_loop,
            ..Self::default()
        }
    }
}

/// Everything one run produced, one entry per control tick (except `events`).
#[derive(Debug, Default, Clone)]
pub struct Trace {
    /// Simulated time of each tick, seconds.
    pub t_s: Vec<f64>,
    /// The command the gait saw.
    pub commands: Vec<MotionCommand>,
    /// The IMU sample the gait saw (the plant's, before the tick).
    pub imu: Vec<ImuSample>,
    /// The gait's output.
    pub feet: Vec<FootTargets>,
    /// The gait's estimate of the body's motion, published with the targets.
    pub odometry: Vec<Odometry>,
    /// The IK's output.
    pub joints: Vec<JointTargets>,
    /// The servos' state after the tick.
    pub servo: Vec<ServoStates>,
    /// The plant's ground truth after the tick.
    pub truth: Vec<BodyTruth>,
    /// Simulator events with the simulated time they were applied at (before that tick).
    pub events: Vec<(f64, SimControl)>,
    /// Control period, seconds.
    pub period_s: f64,
}

/// The three libraries wired as the process chain wires them.
#[derive(Debug)]
pub struct ClosedLoop {
    /// The gait process's own event core: the harness feeds it the events the process's
    /// WaitSet would (a command and an IMU sample with their arrival times, the tick with its
    /// time), so the stale-command and IMU-age rules run here exactly as in the binary.
    core: GaitCore,
    /// The IMU sample last given to the core (a sample is an event only when it is new).
    imu_delivered: Option<ImuSample>,
    ik: IkCore,
    plant: Plant,
    /// The imu process's sim source, fusing the plant's raw readings as `hexapod-imu sim` does.
    imu: SimSource,
    imu_latest: Option<ImuSample>,
    period_s: f64,
    tick: u64,
}

/// Why a run could not start.
#[derive(Debug, thiserror::Error)]
pub enum HarnessError {
    /// The gait refused its configuration.
    #[error("gait: {0}")]
    Gait(String),
    /// The IK refused its options.
    #[error("ik: {0}")]
    Ik(String),
}

impl ClosedLoop {
    /// A loop for `desc`, the robot standing at its default stance.
    pub fn new(desc: &RobotDescription, config: &HarnessConfig) -> Result<Self, HarnessError> {
        let mut gait_config = GaitConfig {
            rate_hz: config.rate_hz,
            ..config.gait.clone().unwrap_or_default()
        };
        gait_config.closed_loop.enabled = config.closed_loop;
        let gait = Gait::new(desc, gait_config).map_err(|e| HarnessError::Gait(e.to_string()))?;
        let period_s = 1.0 / config.rate_hz;
        let ik = IkCore::new(
            desc,
            IkOptions {
                period_s,
                preload: config.preload,
                ..IkOptions::default()
            },
        )
        .map_err(|e| HarnessError::Ik(e.to_string()))?;
        Ok(Self {
            core: GaitCore::new(gait),
            imu_delivered: None,
            ik,
            plant: Plant::new(desc, config.plant.clone()),
            // as launch/sim.toml runs it: `hexapod-imu sim --no-mag --bias-seconds 0.5`
            imu: SimSource::new(
                SimConfig {
                    use_mag: false,
                    bias_seconds: 0.5,
                    ..SimConfig::new(desc)
                },
                SIM_EPOCH_NS,
            ),
            imu_latest: None,
            period_s,
            tick: 0,
        })
    }

    /// The IMU sample the gait sees now: the plant's raw readings since the last call through
    /// the imu process's sim source (the newest sample; `None` before the first reading).
    pub fn imu_sample(&mut self) -> Option<ImuSample> {
        for r in self.plant.take_imu_raw() {
            let t_ns = SIM_EPOCH_NS + (r.sim_time_s * 1e9).round() as u64;
            if let Some((s, _)) = self.imu.on_raw(&r.raw, t_ns).sample {
                self.imu_latest = Some(s);
            }
        }
        self.imu_latest
    }

    /// One control tick: gait (with the plant's IMU), IK, plant for one period.
    pub fn step(&mut self, cmd: &MotionCommand) -> (FootTargets, JointTargets, BodyTruth) {
        let imu = self.imu_sample();
        self.step_with_imu(cmd, imu.as_ref())
    }

    /// One control tick as [`ClosedLoop::step`], with the ik's answer to the previous targets
    /// found by the tick (`true`, as the harness's own ik always answers at once) or not
    /// (`false`: a process's ik that was late on a loaded machine). Once an answer has come, a
    /// tick without one pauses the gait for a period as the process's did (the gait core's hold
    /// for a silent ik, [`hexapod_gait::JOINTS_ANSWER_NS`]); [`ClosedLoop::step`] hands no
    /// answers, so that rule never arms.
    pub fn step_answered(
        &mut self,
        cmd: &MotionCommand,
        ik_answered: bool,
    ) -> (FootTargets, JointTargets, BodyTruth) {
        if ik_answered {
            let now_ns = self.now_ns();
            self.core.handle(Event::Joints {
                received_ns: now_ns,
            });
        }
        self.step(cmd)
    }

    /// One control tick with the IMU sample given by the caller (a recorded one, or none), the
    /// plant still stepped: for replaying what a process saw. The command arrives at the tick's
    /// time; the sample too when it differs from the last one given (else the core keeps the
    /// last and ages it, as the process does when no new sample comes).
    pub fn step_with_imu(
        &mut self,
        cmd: &MotionCommand,
        imu: Option<&ImuSample>,
    ) -> (FootTargets, JointTargets, BodyTruth) {
        let now_ns = self.now_ns();
        self.core.handle(Event::Command {
            command: *cmd,
            received_ns: now_ns,
        });
        self.step_without_command(imu)
    }

    /// One control tick without a command arriving (the command source silent): the core runs
    /// its stale-command rule on the last command. The plant's servo states (after the last
    /// period) arrive at the tick's time, as the plant's publish reaches the process before its
    /// next tick: the gait's estimate of the body's motion stands on them.
    pub fn step_without_command(
        &mut self,
        imu: Option<&ImuSample>,
    ) -> (FootTargets, JointTargets, BodyTruth) {
        let now_ns = self.now_ns();
        let states = Event::ServoStates {
            states: self.plant.servo_states(),
            received_ns: now_ns,
        };
        let event = imu
            .filter(|s| self.imu_delivered.as_ref() != Some(*s))
            .map(|s| Event::Imu {
                sample: *s,
                received_ns: now_ns,
            });
        if let Some(Event::Imu { sample, .. }) = event {
            self.imu_delivered = Some(sample);
        }
        self.tick_with([states].into_iter().chain(event), now_ns)
    }

    /// The gait's estimate published with the last targets.
    pub fn odometry(&self) -> Option<&Odometry> {
        self.core.odometry()
    }

    /// One control tick at `now_ns` after handing the gait core `inputs` (commands, IMU samples,
    /// deadlines with the times the process saw them: a recorded run's, for replaying it), then
    /// the IK and one period of the plant. The core's notices are dropped (the process would
    /// report them as faults; [`ClosedLoop::core`] has the counts).
    pub fn tick_with(
        &mut self,
        inputs: impl IntoIterator<Item = Event>,
        now_ns: u64,
    ) -> (FootTargets, JointTargets, BodyTruth) {
        for e in inputs {
            self.core.handle(e);
        }
        let (publish, _) = self.core.on_tick(now_ns);
        let mut feet = publish.targets;
        self.tick += 1;
        feet.header.seq = self.tick;
        feet.header.origin_ns = publish.origin_ns;
        // The IK process's own core: seq and origin carried as the process carries them.
        let joints = self.ik.on_feet(&feet, now_ns).joints;
        self.plant.apply_joint_targets(&joints);
        self.plant.step(self.period_s);
        (feet, joints, self.plant.truth())
    }

    /// The plant, for events and inspection.
    pub fn plant_mut(&mut self) -> &mut Plant {
        &mut self.plant
    }

    /// The plant, for inspection.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// The gait, for inspection (mode, statistics, workspace).
    pub fn gait(&self) -> &Gait {
        self.core.gait()
    }

    /// The gait's event core, for inspection (its rules' counters).
    pub fn core(&self) -> &GaitCore {
        &self.core
    }

    /// The simulated clock of the next tick, nanoseconds from [`SIM_EPOCH_NS`] (CLOCK_MONOTONIC
    /// in the processes): one control period per tick.
    pub fn now_ns(&self) -> u64 {
        SIM_EPOCH_NS + self.tick * self.core.period_ns()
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
    let mut trace = Trace {
        period_s: lp.period_s(),
        ..Trace::default()
    };
    let ticks = (scenario.duration_s() / lp.period_s()).ceil() as u64;
    let mut t_prev = -1.0;
    let period_ns = lp.core().period_ns();
    for k in 0..ticks {
        // the scenario's time as a process playing it reads its clock: whole nanoseconds
        let t = (k * period_ns) as f64 / 1e9;
        for ev in scenario.events_between(t_prev, t) {
            lp.plant_mut().control(&ev);
            trace.events.push((t, ev));
        }
        t_prev = t;
        let cmd = scenario.command_at(t);
        let imu = lp.imu_sample();
        let (feet, joints, truth) = lp.step_with_imu(&cmd, imu.as_ref());
        trace.t_s.push(t);
        trace.commands.push(cmd);
        trace.imu.push(imu.unwrap_or_default());
        trace.feet.push(feet);
        trace
            .odometry
            .push(lp.odometry().copied().unwrap_or_default());
        trace.joints.push(joints);
        trace.servo.push(lp.plant().servo_states());
        trace.truth.push(truth);
    }
    Ok(trace)
}

impl Trace {
    /// The index of the first tick at or after `t_s` (a nanosecond early counts: the ticks'
    /// times are sums of periods), if the run got there.
    pub fn tick_at(&self, t_s: f64) -> Option<usize> {
        self.t_s.iter().position(|x| *x >= t_s - 1e-9)
    }

    /// The run as a recording, the messages on their services' topics as the recorder would have
    /// written them: stamps are simulated time from [`SIM_EPOCH_NS`]; the command, IMU sample,
    /// foot and joint targets of a tick at its time, the servo state and ground truth one period
    /// later (after the plant step). Origins are left 0: in one process there is no transport
    /// latency to show. `name` becomes the recording's path (`in-process:NAME`).
    pub fn recording(&self, name: &str) -> Recording {
        let period_ns = (self.period_s * 1e9).round() as u64;
        let at = |t: f64| SIM_EPOCH_NS + (t * 1e9).round() as u64;
        let mut rec = Recording {
            path: PathBuf::from(format!("in-process:{name}")),
            has_summary: true,
            ..Recording::default()
        };
        let mut topic_names: BTreeMap<&'static str, Arc<str>> = BTreeMap::new();
        let mut seqs: BTreeMap<&'static str, u64> = BTreeMap::new();
        let mut push = |rec: &mut Recording, topic: &'static str, ns: u64, mut m: AnyMessage| {
            let seq = seqs.entry(topic).or_insert(0);
            *seq += 1;
            let header = Header {
                seq: *seq,
                stamp_ns: ns,
                origin_ns: 0,
            };
            *m.header_mut() = header;
            let info = rec
                .topics
                .entry(topic.to_string())
                .or_insert_with(|| TopicInfo {
                    schema: m.kind().type_name().to_string(),
                    first_ns: ns,
                    ..TopicInfo::default()
                });
            info.count += 1;
            info.first_ns = info.first_ns.min(ns);
            info.last_ns = info.last_ns.max(ns);
            let name = topic_names
                .entry(topic)
                .or_insert_with(|| Arc::from(topic))
                .clone();
            rec.messages.push(Recorded {
                topic: name,
                log_time_ns: ns,
                message: m,
            });
        };
        let mut events = self.events.iter().peekable();
        for k in 0..self.t_s.len() {
            let t = at(self.t_s[k]);
            while let Some((te, ev)) = events.next_if(|(te, _)| at(*te) <= t) {
                push(&mut rec, services::SIM_CONTROL, at(*te), (*ev).into());
            }
            if let Some(c) = self.commands.get(k) {
                push(&mut rec, services::MOTION_COMMAND, t, (*c).into());
            }
            if let Some(s) = self.imu.get(k) {
                push(&mut rec, services::IMU_SAMPLE, t, (*s).into());
            }
            if let Some(f) = self.feet.get(k) {
                push(&mut rec, services::GAIT_FEET, t, (*f).into());
            }
            if let Some(o) = self.odometry.get(k) {
                push(&mut rec, services::GAIT_ODOMETRY, t, (*o).into());
            }
            if let Some(j) = self.joints.get(k) {
                push(&mut rec, services::IK_JOINTS, t, (*j).into());
            }
            if let Some(s) = self.servo.get(k) {
                push(&mut rec, services::SERVO_STATE, t + period_ns, (*s).into());
            }
            if let Some(b) = self.truth.get(k) {
                push(&mut rec, services::SIM_TRUTH, t + period_ns, (*b).into());
            }
        }
        rec
    }

    /// Writes the run to an MCAP file with the recorder's own writer (the messages of
    /// [`Trace::recording`], plus the Foxglove 3D view of `desc`), so a harness run opens in
    /// Foxglove and `hexapod-report` like a launcher run. Replaces an existing file.
    pub fn write_mcap(
        &self,
        path: &std::path::Path,
        name: &str,
        desc: &RobotDescription,
    ) -> Result<(), hexapod_recorder::RecordError> {
        let opts = hexapod_recorder::RecorderOptions {
            robot: Some(desc.clone()),
            overwrite: true,
            sync_on_flush: false,
            ..hexapod_recorder::RecorderOptions::default()
        };
        let mut rec = hexapod_recorder::Recorder::create(path, opts)?;
        for m in self.recording(name).messages {
            rec.write(&m.topic, &m.message, m.log_time_ns)?;
        }
        rec.finish().map(|_| ())
    }

    /// The run summary, computed by the recorder's report code (the text `hexapod-report` prints
    /// after a launcher run; loop timing and latency sections are empty in one process).
    pub fn summary(&self, name: &str) -> Report {
        analyse(&self.recording(name))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn summary_distance_is_the_trace_ground_truth_and_the_commanded_one_the_scenario() {
        let desc = RobotDescription::phantomx();
        let scenario = Scenario::from_toml_str(
            "name = \"s\"\n[[segment]]\nduration_s = 2.0\n[[segment]]\nduration_s = 8.0\nvelocity_m_s = [0.05, 0.0]\n[[segment]]\nduration_s = 2.0\n",
        )
        .expect("scenario");
        // Open loop: this checks the summary against the trace. With the closed loop on, this
        // walk has 15 periods slowed near a leg's workspace edge, which is reported as a
        // fault; the closed loop's own tests judge that (issue 15 note).
        let config = HarnessConfig {
            closed_loop: false,
            ..HarnessConfig::default()
        };
        let trace = run_scenario(&desc, &scenario, &config).expect("run");
        let report = trace.summary("s");
        let (a, b) = (
            trace.truth[0].position_m,
            trace.truth[trace.truth.len() - 1].position_m,
        );
        let truth_distance = (b[0] - a[0]).hypot(b[1] - a[1]);
        let m = &report.motion;
        let achieved = m.achieved_distance_m.expect("distance");
        assert!(
            (achieved - truth_distance).abs() < 1e-12,
            "{achieved} against {truth_distance}"
        );
        // 8 s at 0.05 m/s straight ahead, whatever the harness did.
        let commanded = m.commanded_distance_m.expect("commanded");
        assert!((commanded - 0.4).abs() < 1e-9, "commanded {commanded}");
        assert!(m.commanded_heading_deg.expect("heading").abs() < 1e-9);
        // The body walked (most of) it and the path is at least the straight line.
        assert!(achieved > 0.3, "walked {achieved}");
        assert!(m.achieved_path_m.expect("path") >= achieved);
        assert!(m.fell_at_s.is_none());
        // The whole run is there: 12 s of messages, every tick's targets on their topics.
        assert!(
            (report.duration_s - 12.0).abs() <= 0.021,
            "{}",
            report.duration_s
        );
        let n = |topic: &str| {
            report
                .topics
                .iter()
                .find(|t| t.topic == topic)
                .map_or(0, |t| t.count)
        };
        assert_eq!(n(services::GAIT_FEET), trace.feet.len() as u64);
        assert_eq!(n(services::IK_JOINTS), trace.joints.len() as u64);
        assert!(report.faults.is_empty(), "{:?}", report.faults);
        assert!(report.to_string().contains("in-process:s"));
        // Written with the recorder's writer and read back, the file gives the same summary.
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("harness.mcap");
        trace.write_mcap(&path, "s", &desc).expect("write");
        let read = hexapod_recorder::read_recording(&path, &hexapod_recorder::TopicFilter::all())
            .expect("read back");
        let from_file = analyse(&read);
        assert!(from_file.complete);
        assert_eq!(from_file.motion, report.motion);
        assert_eq!(from_file.balance, report.balance);
        assert_eq!(from_file.faults, report.faults);
        assert_eq!(from_file.duration_s, report.duration_s);
        for t in &report.topics {
            assert!(from_file.topics.contains(t), "{t:?} differs in the file");
        }
    }
}
