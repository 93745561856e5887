//! The run summary: what a person wants to know after a run, read from a recording.
//!
//! [`Analyser`] takes a recording message by message (streamed from the file by
//! [`analyse_file`], or from memory by [`analyse`]) in memory that does not grow with its length
//! and gives a [`Report`] (plain numbers, tested on synthetic files); its `Display` is the text
//! the launcher prints at the end of a sim run.
//!
//! - Motion: distance and heading achieved (ground truth) against those commanded (the
//!   MotionCommands integrated with each held until the next, STOP/SIT counting as zero).
//! - Balance: per floor tilt event (SimControl), the body's largest |roll| and |pitch| until the
//!   next event, and how long after the tilt finished the body stayed within 1 degree of level.
//! - Latency per hop from the origin stamps (`stamp_ns - origin_ns`).
//! - Each process's loop timing from its Diagnostics; faults; message counts per topic.
//! - Restarts: every process end that was not the plan, its restart or the give-up, from the
//!   launcher's own events, and the simulated world's resets ([`crate::story`]).

use std::collections::{BTreeMap, VecDeque};
use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use hexapod_types::messages::{
    feet_flags, imu_status, leg_status, motion_flags, servo_error, servo_fault, sim_command,
};
use hexapod_types::{Diagnostics, MotionCommand, SimControl, read_fixed_text, services};

use crate::TopicFilter;
use crate::kinds::AnyMessage;
use crate::read::{ReadError, Recorded, Recording, RecordingStream, TopicInfo};
use crate::stats::Quantiles;
use crate::story::{Story, StoryAcc};

/// Level means within this of zero roll and pitch.
pub const LEVEL_TOLERANCE_DEG: f64 = 1.0;

/// Distance and heading, achieved against commanded.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Motion {
    /// Straight-line distance from the first to the last ground-truth position, metres.
    pub achieved_distance_m: Option<f64>,
    /// Length of the path walked, metres.
    pub achieved_path_m: Option<f64>,
    /// Heading change, degrees (positive = left), unwrapped.
    pub achieved_heading_deg: Option<f64>,
    /// Whether the ground truth reported a fall.
    pub fell_at_s: Option<f64>,
    /// Straight-line distance of the integrated commands, metres.
    pub commanded_distance_m: Option<f64>,
    /// Integrated commanded yaw, degrees.
    pub commanded_heading_deg: Option<f64>,
}

/// One floor tilt and how the body answered it.
#[derive(Debug, Clone, PartialEq)]
pub struct TiltEvent {
    /// When the tilt started, seconds from the start of the recording.
    pub at_s: f64,
    /// Step or ramp duration, seconds (0 for a step).
    pub duration_s: f64,
    /// Target floor roll and pitch, degrees.
    pub floor_roll_pitch_deg: [f64; 2],
    /// Largest |roll| and |pitch| of the body from the event to the next one, degrees.
    pub max_abs_roll_pitch_deg: [f64; 2],
    /// Seconds after the tilt finished until the body stayed within 1 degree; `None` if it never did.
    pub time_to_level_s: Option<f64>,
    /// Where the attitude came from: "truth" or "imu".
    pub source: &'static str,
}

/// Latency of one hop.
#[derive(Debug, Clone, PartialEq)]
pub struct Hop {
    /// The topic whose `stamp_ns - origin_ns` this is.
    pub topic: String,
    /// Samples with an origin.
    pub count: usize,
    /// Median, 99th percentile and maximum, milliseconds.
    pub median_ms: f64,
    /// See `median_ms`.
    pub p99_ms: f64,
    /// See `median_ms`.
    pub max_ms: f64,
}

/// One process's loop timing from its Diagnostics.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LoopTiming {
    /// The process name.
    pub process: String,
    /// Diagnostics messages read.
    pub reports: usize,
    /// Median of the per-second median wake-up periods, microseconds.
    pub period_median_us: f64,
    /// Largest wake-up period, microseconds.
    pub period_max_us: f64,
    /// Median of the per-second median handling times, microseconds.
    pub exec_median_us: f64,
    /// Largest handling time, microseconds.
    pub exec_max_us: f64,
    /// Mean wake-ups per second.
    pub wakeups_per_s: f64,
    /// Messages missed (sequence gaps) as last reported.
    pub dropped: u64,
    /// Faults as last reported.
    pub faults: u64,
}

/// Messages of one topic.
#[derive(Debug, Clone, PartialEq)]
pub struct TopicCount {
    /// The topic.
    pub topic: String,
    /// Messages.
    pub count: u64,
    /// Mean rate over the topic's own span, Hz.
    pub rate_hz: f64,
}

/// One file of a run that spans several (a recorder restarted: `run.mcap`, `run-1.mcap`, ...).
#[derive(Debug, Clone, PartialEq)]
pub struct FilePart {
    /// The file.
    pub path: PathBuf,
    /// Its first and last message, seconds from the start of the run.
    pub first_s: f64,
    /// See `first_s`.
    pub last_s: f64,
    /// Whether the file had its summary.
    pub complete: bool,
}

/// The run summary.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Report {
    /// The files of a run read as one, in order, when there is more than one (else empty).
    pub files: Vec<FilePart>,
    /// The file.
    pub path: PathBuf,
    /// Whether the file had its summary (false: cut short, read as a stream).
    pub complete: bool,
    /// Why reading stopped early, if it did.
    pub stopped_early: Option<String>,
    /// Stream time from the first to the last message, seconds.
    pub duration_s: f64,
    /// Distance and heading.
    pub motion: Motion,
    /// Floor tilts.
    pub balance: Vec<TiltEvent>,
    /// Latency per hop.
    pub latency: Vec<Hop>,
    /// Loop timing per process.
    pub loops: Vec<LoopTiming>,
    /// Faults and anomalies, one line each.
    pub faults: Vec<String>,
    /// Messages per topic.
    pub topics: Vec<TopicCount>,
    /// Process ends, restarts, give-ups and the simulated world's resets.
    pub story: Story,
}

/// Reads an in-memory recording into a report (the same numbers [`Analyser`] gives when the
/// file is streamed).
pub fn analyse(rec: &Recording) -> Report {
    let mut a = Analyser::default();
    for m in &rec.messages {
        a.push(m);
    }
    a.finish(
        &rec.path,
        rec.has_summary,
        rec.stopped_early.clone(),
        &rec.topics,
    )
}

/// Streams `path` into a report: memory does not grow with the file's length.
pub fn analyse_file(path: &Path) -> Result<Report, ReadError> {
    let mut stream = RecordingStream::open(path, &TopicFilter::all())?;
    let mut a = Analyser::default();
    for m in stream.by_ref() {
        a.push(&m);
    }
    Ok(a.finish(
        path,
        stream.has_summary(),
        stream.stopped_early().map(str::to_string),
        stream.topics(),
    ))
}

/// Streams several files of one run (in the order given) into one report, calling `each` with
/// every message (for the plots); with more than one file the report lists them and the gaps
/// between them. Memory does not grow with the files' length.
pub fn analyse_files(
    paths: &[PathBuf],
    mut each: impl FnMut(&Recorded),
) -> Result<Report, ReadError> {
    let mut a = Analyser::default();
    let mut topics: BTreeMap<String, TopicInfo> = BTreeMap::new();
    let mut spans: Vec<(PathBuf, u64, u64, bool)> = Vec::new();
    let mut complete = true;
    let mut stopped_early: Option<String> = None;
    for path in paths {
        let mut stream = RecordingStream::open(path, &TopicFilter::all())?;
        for m in stream.by_ref() {
            a.push(&m);
            each(&m);
        }
        complete &= stream.has_summary();
        if let Some(why) = stream.stopped_early()
            && stopped_early.is_none()
        {
            stopped_early = Some(if paths.len() > 1 {
                format!("{}: {why}", path.display())
            } else {
                why.to_string()
            });
        }
        // A restarted recorder is handed the last message of every service again (iceoryx2
        // keeps it for late subscribers; the launcher's events keep 32), with their old stamps:
        // they would open the file before the previous one ended. The file's span starts when
        // its recorder did (its metadata), or at its first message if that is later.
        let started = stream
            .metadata()
            .get("monotonic_ns_at_start")
            .and_then(|v| v.parse::<u64>().ok());
        let first = stream.topics().values().map(|t| t.first_ns).min();
        let last = stream.topics().values().map(|t| t.last_ns).max();
        let first = match (first, started, last) {
            (Some(f), Some(s), Some(l)) => Some(f.max(s.min(l))),
            _ => first,
        };
        spans.push((
            path.clone(),
            first.unwrap_or(0),
            last.unwrap_or(0),
            stream.has_summary(),
        ));
        for (topic, info) in stream.topics() {
            match topics.get_mut(topic) {
                Some(t) => {
                    t.count += info.count;
                    t.undecodable += info.undecodable;
                    t.first_ns = t.first_ns.min(info.first_ns);
                    t.last_ns = t.last_ns.max(info.last_ns);
                }
                None => {
                    topics.insert(topic.clone(), info.clone());
                }
            }
        }
    }
    let t0 = a.t0.unwrap_or(0);
    let first_path = paths.first().cloned().unwrap_or_default();
    let mut report = a.finish(&first_path, complete, stopped_early, &topics);
    if spans.len() > 1 {
        let secs = |ns: u64| ns.saturating_sub(t0) as f64 / 1e9;
        report.files = spans
            .into_iter()
            .map(|(path, first, last, complete)| FilePart {
                path,
                first_s: secs(first),
                last_s: secs(last),
                complete,
            })
            .collect();
    }
    Ok(report)
}

/// How far (log time) a floor event may come after attitude samples it covers in the file, and
/// still have them counted in its window: the samples wait this long before they are judged.
pub const REORDER_LAG_NS: u64 = 5_000_000_000;

/// Distinct process fault texts listed; more are counted in one line.
pub const MAX_FAULT_TEXTS: usize = 256;

/// The run summary computed message by message, in memory bounded by the number of topics,
/// processes, floor events and distinct fault texts (not by the recording's length).
///
/// Every number equals the in-memory computation except the latency and loop medians and p99
/// beyond [`crate::stats::EXACT_CAP`] samples per hop or process, which are then within 2^-13
/// (0.012 %) of the exact value ([`Quantiles`]); and a floor event that arrives in the file
/// more than [`REORDER_LAG_NS`] after the attitude samples of its window does not see them.
#[derive(Debug, Clone, Default)]
pub struct Analyser {
    t0: Option<u64>,
    t_end: u64,
    truth_first: Option<[f64; 3]>,
    truth_prev: Option<([f64; 3], f64)>,
    path_m: f64,
    heading_rad: f64,
    fell_ns: Option<u64>,
    cmd_pending: Option<(u64, MotionCommand)>,
    cmd_pose: [f64; 3],
    any_cmd: bool,
    has_truth: bool,
    events: Vec<EventAcc>,
    attitude: VecDeque<Attitude>,
    latency: [Quantiles; 3],
    loops: BTreeMap<String, LoopAcc>,
    fault_first: BTreeMap<(String, String), u64>,
    fault_texts_over: u64,
    projected: u64,
    kept: u64,
    clamped: u64,
    slowed: u64,
    halted: u64,
    servo_errors: u64,
    error_bits_seen: u8,
    offline: u64,
    /// Servo faults the sim was told to inject (time, ID, fault), the first
    /// [`MAX_FAULT_TEXTS`]: so the error bits and offline servos they cause read as what they
    /// are; and how many more.
    servo_faults: Vec<(u64, u8, u8)>,
    servo_faults_over: u64,
    /// The gait's parked leg as it changed (time, `FootTargets::parked_leg`: 1-6, or 0 when the
    /// leg rejoined), the first [`MAX_FAULT_TEXTS`], and the leg last seen parked.
    parked: Vec<(u64, u8)>,
    parked_now: u8,
    /// Control periods the body stood for two or more failed legs.
    legs_faulty: u64,
    imu_faults: u64,
    last_seq: BTreeMap<Arc<str>, u64>,
    gaps: BTreeMap<Arc<str>, u64>,
    story: StoryAcc,
}

#[derive(Debug, Clone, Copy)]
struct Attitude {
    ns: u64,
    rp: [f64; 2],
    truth: bool,
}

#[derive(Debug, Clone)]
struct EventAcc {
    at: u64,
    done: u64,
    command: SimControl,
    ramp_s: f64,
    truth: LevelAcc,
    imu: LevelAcc,
}

/// The body's attitude over one event's window, for one source.
#[derive(Debug, Clone, Copy, Default)]
struct LevelAcc {
    max: [f64; 2],
    after_any: bool,
    /// Whether the latest sample after the tilt finished was out of tolerance.
    bad: bool,
    /// The first sample back in tolerance after the latest bad one.
    level_ns: Option<u64>,
    any_bad: bool,
}

impl LevelAcc {
    fn add(&mut self, ns: u64, rp: [f64; 2], done: u64) {
        self.max[0] = self.max[0].max(rp[0].abs());
        self.max[1] = self.max[1].max(rp[1].abs());
        if ns < done {
            return;
        }
        self.after_any = true;
        let tol = LEVEL_TOLERANCE_DEG.to_radians();
        if rp[0].abs() > tol || rp[1].abs() > tol {
            self.bad = true;
            self.any_bad = true;
            self.level_ns = None;
        } else if self.bad {
            self.bad = false;
            self.level_ns = Some(ns);
        }
    }

    fn time_to_level_s(&self, done: u64) -> Option<f64> {
        if !self.any_bad {
            return self.after_any.then_some(0.0);
        }
        self.level_ns.map(|ns| ns.saturating_sub(done) as f64 / 1e9)
    }
}

#[derive(Debug, Clone, Default)]
struct LoopAcc {
    reports: usize,
    period_median: Quantiles,
    exec_median: Quantiles,
    period_max: f64,
    exec_max: f64,
    wakeups: f64,
    last: Diagnostics,
}

impl Analyser {
    /// Takes one message, in file order.
    pub fn push(&mut self, r: &Recorded) {
        let ns = r.log_time_ns;
        self.t0 = Some(self.t0.map_or(ns, |t| t.min(ns)));
        self.t_end = self.t_end.max(ns);
        match &r.message {
            AnyMessage::BodyTruth(t) => {
                self.has_truth = true;
                let pos = t.position_m;
                self.truth_first.get_or_insert(pos);
                // A reset's jump is not walked.
                let walked = self.story.truth(ns, t);
                if let Some((p, yaw)) = self.truth_prev
                    && walked
                {
                    self.path_m += (pos[0] - p[0]).hypot(pos[1] - p[1]);
                    self.heading_rad += wrap(t.rpy_rad[2] - yaw);
                }
                self.truth_prev = Some((pos, t.rpy_rad[2]));
                if t.fallen != 0 && self.fell_ns.is_none() {
                    self.fell_ns = Some(ns);
                }
                self.attitude.push_back(Attitude {
                    ns,
                    rp: [t.rpy_rad[0], t.rpy_rad[1]],
                    truth: true,
                });
            }
            AnyMessage::ImuSample(s) => {
                self.imu_faults += u64::from(s.status == imu_status::FAULT);
                self.attitude.push_back(Attitude {
                    ns,
                    rp: [s.rpy_rad[0], s.rpy_rad[1]],
                    truth: false,
                });
            }
            AnyMessage::MotionCommand(c) => {
                if let Some((at, prev)) = self.cmd_pending.replace((ns, *c)) {
                    self.integrate(at, &prev, ns);
                }
                self.any_cmd = true;
            }
            AnyMessage::SimControl(c)
                if c.command == sim_command::FLOOR_STEP || c.command == sim_command::FLOOR_RAMP =>
            {
                let ramp_s = if c.command == sim_command::FLOOR_RAMP && c.duration_s.is_finite() {
                    c.duration_s.max(0.0)
                } else {
                    0.0
                };
                self.events.push(EventAcc {
                    at: ns,
                    done: ns.saturating_add((ramp_s * 1e9) as u64),
                    command: *c,
                    ramp_s,
                    truth: LevelAcc::default(),
                    imu: LevelAcc::default(),
                });
            }
            AnyMessage::SimControl(c) if c.command == sim_command::SERVO_FAULT => {
                if self.servo_faults.len() < MAX_FAULT_TEXTS {
                    self.servo_faults.push((ns, c.servo_id, c.fault));
                } else {
                    self.servo_faults_over += 1;
                }
            }
            AnyMessage::Diagnostics(d) => self.diagnostics(r, d),
            AnyMessage::LaunchEvent(e) => self.story.launch(ns, e),
            AnyMessage::JointTargets(j) => {
                for s in j.leg_status {
                    match s {
                        leg_status::PROJECTED => self.projected += 1,
                        leg_status::KEPT_LAST => self.kept += 1,
                        leg_status::CLAMPED => self.clamped += 1,
                        _ => {}
                    }
                }
            }
            AnyMessage::FootTargets(f) => {
                self.slowed += u64::from(f.flags & feet_flags::SLOWED != 0);
                self.halted += u64::from(f.flags & feet_flags::HALTED != 0);
                self.legs_faulty += u64::from(f.flags & feet_flags::LEGS_FAULTY != 0);
                if f.parked_leg != self.parked_now {
                    if self.parked.len() < MAX_FAULT_TEXTS {
                        // a rejoin names the leg that was parked
                        let leg = if f.parked_leg == 0 {
                            self.parked_now | 0x80
                        } else {
                            f.parked_leg
                        };
                        self.parked.push((ns, leg));
                    }
                    self.parked_now = f.parked_leg;
                }
            }
            AnyMessage::ServoStates(s) => {
                self.servo_errors += u64::from(s.error_bits.iter().any(|b| *b != 0));
                self.error_bits_seen |= s.error_bits.iter().fold(0, |acc, b| acc | b);
                self.offline += u64::from(s.online.contains(&0));
            }
            _ => {}
        }
        if let Some(i) = LATENCY_TOPICS.iter().position(|t| *t == &*r.topic) {
            let h = r.message.header();
            if h.origin_ns != 0 && h.stamp_ns >= h.origin_ns {
                self.latency[i].push((h.stamp_ns - h.origin_ns) as f64 / 1e6);
            }
        }
        let seq = r.message.header().seq;
        match self.last_seq.get_mut(&r.topic) {
            Some(prev) => {
                if seq > *prev + 1 {
                    *self.gaps.entry(r.topic.clone()).or_default() += seq - *prev - 1;
                }
                *prev = seq;
            }
            None => {
                self.last_seq.insert(r.topic.clone(), seq);
            }
        }
        // Attitude samples are judged once no floor event can still come for them.
        while let Some(a) = self.attitude.front() {
            if a.ns.saturating_add(REORDER_LAG_NS) >= self.t_end {
                break;
            }
            let a = *a;
            self.attitude.pop_front();
            self.judge(a);
        }
    }

    fn judge(&mut self, a: Attitude) {
        let i = self.events.partition_point(|e| e.at <= a.ns);
        let Some(e) = i.checked_sub(1).and_then(|i| self.events.get_mut(i)) else {
            return;
        };
        let done = e.done;
        if a.truth {
            e.truth.add(a.ns, a.rp, done);
        } else {
            e.imu.add(a.ns, a.rp, done);
        }
    }

    fn integrate(&mut self, at: u64, c: &MotionCommand, until: u64) {
        let [x, y, th] = &mut self.cmd_pose;
        let dt = until.saturating_sub(at) as f64 / 1e9;
        let stopped = c.is_stop() || c.flags & motion_flags::SIT != 0;
        let finite = |v: f64| if v.is_finite() && !stopped { v } else { 0.0 };
        let (vx, vy, w) = (
            finite(c.velocity_m_s[0]),
            finite(c.velocity_m_s[1]),
            finite(c.yaw_rate_rad_s),
        );
        let th1 = *th + w * dt;
        if w.abs() < 1e-9 {
            *x += (vx * th.cos() - vy * th.sin()) * dt;
            *y += (vx * th.sin() + vy * th.cos()) * dt;
        } else {
            // Exact for a constant body velocity and yaw rate.
            let (ds, dc) = (th1.sin() - th.sin(), th1.cos() - th.cos());
            *x += (vx * ds + vy * dc) / w;
            *y += (-vx * dc + vy * ds) / w;
        }
        *th = th1;
    }

    fn diagnostics(&mut self, r: &Recorded, d: &Diagnostics) {
        let process = read_fixed_text(&d.process);
        let text = read_fixed_text(&d.last_fault);
        if d.faults > 0 && !text.is_empty() {
            let key = (process.clone(), text);
            if !self.fault_first.contains_key(&key) {
                if self.fault_first.len() < MAX_FAULT_TEXTS {
                    self.fault_first.insert(key, r.log_time_ns);
                } else {
                    self.fault_texts_over += 1;
                }
            }
        }
        let name = if process.is_empty() {
            r.topic
                .strip_prefix(services::DIAG_PREFIX)
                .unwrap_or(&r.topic)
                .to_string()
        } else {
            process
        };
        let l = self.loops.entry(name).or_default();
        l.reports += 1;
        l.period_median.push(f64::from(d.period_median_us));
        l.exec_median.push(f64::from(d.exec_median_us));
        l.period_max = l.period_max.max(f64::from(d.period_max_us));
        l.exec_max = l.exec_max.max(f64::from(d.exec_max_us));
        l.wakeups += f64::from(d.wakeups);
        l.last = *d;
    }

    /// The report, with the file's facts the stream gathered.
    pub fn finish(
        mut self,
        path: &Path,
        complete: bool,
        stopped_early: Option<String>,
        topics: &BTreeMap<String, TopicInfo>,
    ) -> Report {
        while let Some(a) = self.attitude.pop_front() {
            self.judge(a);
        }
        let t0 = self.t0.unwrap_or(0);
        let t_end = self.t_end;
        let secs = |ns: u64| ns.saturating_sub(t0) as f64 / 1e9;
        let mut motion = Motion::default();
        if let (Some(first), Some((last, _))) = (self.truth_first, self.truth_prev) {
            let d = [last[0] - first[0], last[1] - first[1]];
            motion.achieved_distance_m = Some(d[0].hypot(d[1]));
            motion.achieved_path_m = Some(self.path_m);
            motion.achieved_heading_deg = Some(self.heading_rad.to_degrees());
            motion.fell_at_s = self.fell_ns.map(secs);
        }
        if let Some((at, c)) = self.cmd_pending.take() {
            self.integrate(at, &c, t_end);
        }
        if self.any_cmd {
            let [x, y, th] = self.cmd_pose;
            motion.commanded_distance_m = Some(x.hypot(y));
            motion.commanded_heading_deg = Some(th.to_degrees());
        }
        let has_truth = self.has_truth;
        let balance = self
            .events
            .iter()
            .map(|e| {
                let acc = if has_truth { &e.truth } else { &e.imu };
                TiltEvent {
                    at_s: secs(e.at),
                    duration_s: e.ramp_s,
                    floor_roll_pitch_deg: [
                        e.command.floor_rpy_rad[0].to_degrees(),
                        e.command.floor_rpy_rad[1].to_degrees(),
                    ],
                    max_abs_roll_pitch_deg: [acc.max[0].to_degrees(), acc.max[1].to_degrees()],
                    time_to_level_s: acc.time_to_level_s(e.done),
                    source: if has_truth { "truth" } else { "imu" },
                }
            })
            .collect();
        let latency = LATENCY_TOPICS
            .iter()
            .zip(&self.latency)
            .filter(|(_, q)| !q.is_empty())
            .map(|(topic, q)| {
                let (median_ms, p99_ms, max_ms) = q.median_p99_max();
                Hop {
                    topic: topic.to_string(),
                    count: q.len() as usize,
                    median_ms,
                    p99_ms,
                    max_ms,
                }
            })
            .collect();
        let loops = std::mem::take(&mut self.loops)
            .into_iter()
            .map(|(process, l)| LoopTiming {
                reports: l.reports,
                period_median_us: l.period_median.median_p99_max().0,
                period_max_us: l.period_max,
                exec_median_us: l.exec_median.median_p99_max().0,
                exec_max_us: l.exec_max,
                wakeups_per_s: l.wakeups / l.reports.max(1) as f64,
                dropped: l.last.msgs_dropped,
                faults: l.last.faults,
                process,
            })
            .collect();
        let story = std::mem::take(&mut self.story).finish(&secs);
        let mut faults = self.fault_lines(&secs, topics, stopped_early.as_deref());
        for (at_s, process) in &story.not_ready {
            faults.push(format!(
                "{at_s:.1} s  {process}: not ready within its timeout (the launcher went on)"
            ));
        }
        Report {
            files: Vec::new(),
            path: path.to_path_buf(),
            complete,
            stopped_early,
            duration_s: secs(t_end),
            motion,
            balance,
            latency,
            loops,
            faults,
            story,
            topics: topics
                .iter()
                .map(|(topic, info)| TopicCount {
                    topic: topic.clone(),
                    count: info.count,
                    rate_hz: rate(info.count, info.first_ns, info.last_ns),
                })
                .collect(),
        }
    }

    fn fault_lines(
        &self,
        secs: &dyn Fn(u64) -> f64,
        topics: &BTreeMap<String, TopicInfo>,
        stopped_early: Option<&str>,
    ) -> Vec<String> {
        let mut out = Vec::new();
        let mut timed: Vec<(u64, String)> = self
            .fault_first
            .iter()
            .map(|((process, text), ns)| (*ns, format!("{:.1} s  {process}: {text}", secs(*ns))))
            .collect();
        // the sim's injected servo faults, among the faults they explain
        timed.extend(self.servo_faults.iter().map(|(ns, id, fault)| {
            let what = match *fault {
                servo_fault::NONE => "healed".to_string(),
                servo_fault::SILENT => "made silent (injected)".to_string(),
                servo_fault::OVERLOAD => "overloaded (injected)".to_string(),
                servo_fault::OVERHEAT => "overheated (injected)".to_string(),
                f => format!("given unknown fault {f} (ignored by the sim)"),
            };
            (
                *ns,
                format!("{:.1} s  sim event: servo ID {id} {what}", secs(*ns)),
            )
        }));
        // the gait's answer to them: a leg parked (five legs walk) and back
        timed.extend(self.parked.iter().map(|(ns, leg)| {
            let name = |l: u8| {
                hexapod_types::robot::LEG_NAMES
                    .get(usize::from(l & 0x7f).wrapping_sub(1))
                    .copied()
                    .unwrap_or("?")
            };
            let what = if leg & 0x80 != 0 {
                format!("{} rejoined the gait", name(*leg))
            } else {
                format!("{} parked, walking on five legs", name(*leg))
            };
            (*ns, format!("{:.1} s  gait: {what}", secs(*ns)))
        }));
        timed.sort_by_key(|(ns, _)| *ns);
        out.extend(timed.into_iter().map(|(_, line)| line));
        if self.servo_faults_over > 0 {
            out.push(format!(
                "{} more servo fault sim events (only the first {MAX_FAULT_TEXTS} are listed)",
                self.servo_faults_over
            ));
        }
        if self.fault_texts_over > 0 {
            out.push(format!(
                "{} more reports of other fault texts (only the first {MAX_FAULT_TEXTS} are listed)",
                self.fault_texts_over
            ));
        }
        if let Some(ns) = self.fell_ns {
            out.push(format!("{:.1} s  the robot fell", secs(ns)));
        }
        let servo_errors_what = format!(
            "servo states with error bits set ({})",
            servo_error::describe(self.error_bits_seen)
        );
        for (n, what) in [
            (
                self.projected,
                "leg targets projected onto the reachable space (IK)",
            ),
            (self.kept, "leg targets unsolvable, last solution kept (IK)"),
            (self.clamped, "leg solutions clamped to tick limits (IK)"),
            (
                self.slowed,
                "control periods slowed for a leg near its workspace edge (gait)",
            ),
            (
                self.halted,
                "control periods halted for a leg at its workspace edge (gait)",
            ),
            (
                self.legs_faulty,
                "control periods standing for two or more failed legs (gait)",
            ),
            (self.servo_errors, servo_errors_what.as_str()),
            (self.offline, "servo states with a servo offline"),
            (self.imu_faults, "IMU samples with the sensor not answering"),
        ] {
            if n > 0 {
                out.push(format!("{n} {what}"));
            }
        }
        for (topic, n) in &self.gaps {
            out.push(format!("{n} messages missing on {topic} (sequence gaps)"));
        }
        for (topic, info) in topics {
            if info.undecodable > 0 {
                out.push(format!(
                    "{} messages on {topic} do not decode as {} (written by another version?)",
                    info.undecodable, info.schema
                ));
            }
        }
        if let Some(why) = stopped_early {
            out.push(format!(
                "the file ends early ({why}): read up to its last complete chunk"
            ));
        }
        out
    }
}

fn rate(count: u64, first_ns: u64, last_ns: u64) -> f64 {
    let span = last_ns.saturating_sub(first_ns) as f64 / 1e9;
    if count > 1 && span > 0.0 {
        (count - 1) as f64 / span
    } else {
        0.0
    }
}

fn wrap(a: f64) -> f64 {
    let tau = core::f64::consts::TAU;
    (a + core::f64::consts::PI).rem_euclid(tau) - core::f64::consts::PI
}

/// Median, 99th percentile and maximum of `v` (sorted in place); zeros when empty.
pub fn percentiles(v: &mut [f64]) -> (f64, f64, f64) {
    if v.is_empty() {
        return (0.0, 0.0, 0.0);
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    let median = if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    };
    let p99 = v[((n as f64 * 0.99).ceil() as usize).clamp(1, n) - 1];
    (median, p99, v[n - 1])
}

/// The hops whose latency the report shows: foot targets, joints, servo state.
pub const LATENCY_TOPICS: [&str; 3] = [
    services::GAIT_FEET,
    services::IK_JOINTS,
    services::SERVO_STATE,
];

/// `stamp - origin` in milliseconds of each message on `topic` with an origin, with log times.
pub fn latencies_ms(rec: &Recording, topic: &str) -> Vec<(u64, f64)> {
    rec.of_topic(topic)
        .filter_map(|r| {
            let h = r.message.header();
            (h.origin_ns != 0 && h.stamp_ns >= h.origin_ns)
                .then(|| (r.log_time_ns, (h.stamp_ns - h.origin_ns) as f64 / 1e6))
        })
        .collect()
}

fn opt(v: Option<f64>, unit: &str, digits: usize) -> String {
    v.map_or_else(|| "n/a".to_string(), |v| format!("{v:.digits$} {unit}"))
}

impl fmt::Display for Report {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let state = if self.complete {
            "complete"
        } else {
            "no summary: cut short, read as a stream"
        };
        writeln!(f, "Run summary: {} ({state})", self.path.display())?;
        writeln!(f, "  duration   {:.1} s of messages", self.duration_s)?;
        if self.files.len() > 1 {
            writeln!(
                f,
                "  files      {} files, {} gaps (the recorder restarted)",
                self.files.len(),
                self.files.len() - 1
            )?;
            for (i, p) in self.files.iter().enumerate() {
                if let Some(prev) = i.checked_sub(1).and_then(|k| self.files.get(k)) {
                    writeln!(
                        f,
                        "             gap {:.2} s ({:.1} s to {:.1} s)",
                        p.first_s - prev.last_s,
                        prev.last_s,
                        p.first_s
                    )?;
                }
                writeln!(
                    f,
                    "             {} {:.1} s to {:.1} s ({})",
                    p.path.display(),
                    p.first_s,
                    p.last_s,
                    if p.complete { "complete" } else { "no summary" }
                )?;
            }
        }
        let m = &self.motion;
        let pct = match (m.achieved_distance_m, m.commanded_distance_m) {
            (Some(a), Some(c)) if c > 1e-6 => format!(", {:.0}% of commanded", 100.0 * a / c),
            _ => String::new(),
        };
        writeln!(
            f,
            "  walked     {} (path {}), heading {} deg; commanded {}, heading {} deg{pct}",
            opt(m.achieved_distance_m, "m", 3),
            opt(m.achieved_path_m, "m", 3),
            m.achieved_heading_deg
                .map_or("n/a".into(), |v| format!("{v:.1}")),
            opt(m.commanded_distance_m, "m", 3),
            m.commanded_heading_deg
                .map_or("n/a".into(), |v| format!("{v:.1}")),
        )?;
        if let Some(t) = m.fell_at_s {
            writeln!(f, "  FELL       at {t:.1} s")?;
        }
        if self.balance.is_empty() {
            writeln!(f, "  balance    no floor tilt in this run")?;
        }
        for e in &self.balance {
            let kind = if e.duration_s > 0.0 {
                format!("ramp over {:.1} s", e.duration_s)
            } else {
                "step".into()
            };
            let level = e.time_to_level_s.map_or_else(
                || format!("NOT back within {LEVEL_TOLERANCE_DEG} deg"),
                |s| format!("level within {LEVEL_TOLERANCE_DEG} deg {s:.2} s after the tilt"),
            );
            writeln!(
                f,
                "  balance    {:.1} s floor {kind} to roll {:+.1} pitch {:+.1} deg: body max |roll| {:.2} |pitch| {:.2} deg, {level} ({})",
                e.at_s,
                e.floor_roll_pitch_deg[0],
                e.floor_roll_pitch_deg[1],
                e.max_abs_roll_pitch_deg[0],
                e.max_abs_roll_pitch_deg[1],
                e.source
            )?;
        }
        if self.latency.is_empty() {
            writeln!(f, "  latency    no messages with origin stamps")?;
        } else {
            writeln!(
                f,
                "  latency    {:<24} {:>7} {:>9} {:>9} {:>9}   (stamp - origin)",
                "hop", "n", "median", "p99", "max"
            )?;
            for h in &self.latency {
                writeln!(
                    f,
                    "             {:<24} {:>7} {:>6.2} ms {:>6.2} ms {:>6.2} ms",
                    h.topic, h.count, h.median_ms, h.p99_ms, h.max_ms
                )?;
            }
        }
        if self.loops.is_empty() {
            writeln!(f, "  loops      no diagnostics recorded")?;
        } else {
            writeln!(
                f,
                "  loops      {:<14} {:>9} {:>22} {:>22} {:>8} {:>7}",
                "process",
                "wakeups/s",
                "period median/max ms",
                "exec median/max ms",
                "dropped",
                "faults"
            )?;
            for l in &self.loops {
                writeln!(
                    f,
                    "             {:<14} {:>9.1} {:>10.2} / {:>9.2} {:>10.3} / {:>9.3} {:>8} {:>7}",
                    l.process,
                    l.wakeups_per_s,
                    l.period_median_us / 1e3,
                    l.period_max_us / 1e3,
                    l.exec_median_us / 1e3,
                    l.exec_max_us / 1e3,
                    l.dropped,
                    l.faults
                )?;
            }
        }
        let story = self.story.lines();
        if story.is_empty() {
            let none = if self.story.launch_events == 0 {
                "no restarts (no launcher events recorded)"
            } else {
                "no restarts"
            };
            writeln!(f, "  restarts   {none}")?;
        }
        for (i, (at_s, line)) in story.iter().enumerate() {
            writeln!(
                f,
                "  {}  {at_s:.1} s  {line}",
                if i == 0 { "restarts " } else { "         " }
            )?;
        }
        if self.story.left_out > 0 {
            writeln!(
                f,
                "             {} more restarts and resets (only the first {} are listed)",
                self.story.left_out,
                crate::story::MAX_LINES
            )?;
        }
        if self.faults.is_empty() {
            writeln!(f, "  faults     none")?;
        } else {
            for (i, line) in self.faults.iter().enumerate() {
                writeln!(
                    f,
                    "  {}  {line}",
                    if i == 0 { "faults   " } else { "         " }
                )?;
            }
        }
        writeln!(
            f,
            "  topics     {:<28} {:>8} {:>9}",
            "topic", "messages", "rate"
        )?;
        for t in &self.topics {
            writeln!(
                f,
                "             {:<28} {:>8} {:>6.1} Hz",
                t.topic, t.count, t.rate_hz
            )?;
        }
        write!(f, "  file       {}", self.path.display())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_of_a_known_set() {
        let mut v: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(percentiles(&mut v), (50.5, 99.0, 100.0));
        assert_eq!(percentiles(&mut []), (0.0, 0.0, 0.0));
        assert_eq!(percentiles(&mut [3.0]), (3.0, 3.0, 3.0));
    }

    #[test]
    fn injected_servo_faults_are_listed_in_time_order_among_the_faults() {
        use crate::read::Recorded;
        let sim = |ns: u64, id: u8, fault: u8| Recorded {
            topic: services::SIM_CONTROL.into(),
            log_time_ns: ns,
            message: SimControl {
                command: sim_command::SERVO_FAULT,
                servo_id: id,
                fault,
                ..SimControl::default()
            }
            .into(),
        };
        let mut diag = Diagnostics {
            faults: 1,
            ..Diagnostics::default()
        };
        hexapod_types::write_fixed_text(&mut diag.process, "gait");
        hexapod_types::write_fixed_text(&mut diag.last_fault, "servo ID 9 offline");
        let rec = Recording {
            messages: vec![
                sim(1_000_000_000, 9, servo_fault::SILENT),
                Recorded {
                    topic: "hexapod/diag/gait".into(),
                    log_time_ns: 2_000_000_000,
                    message: diag.into(),
                },
                sim(4_000_000_000, 9, servo_fault::NONE),
                sim(5_000_000_000, 9, servo_fault::OVERHEAT),
            ],
            ..Recording::default()
        };
        let f = analyse(&rec).faults;
        assert_eq!(
            f,
            [
                "0.0 s  sim event: servo ID 9 made silent (injected)",
                "1.0 s  gait: servo ID 9 offline",
                "3.0 s  sim event: servo ID 9 healed",
                "4.0 s  sim event: servo ID 9 overheated (injected)",
            ],
        );
    }

    #[test]
    fn a_parked_leg_and_its_rejoin_are_listed_among_the_faults() {
        use crate::read::Recorded;
        use hexapod_types::FootTargets;
        let feet = |ns: u64, parked: u8, flags: u8| Recorded {
            topic: services::GAIT_FEET.into(),
            log_time_ns: ns,
            message: FootTargets {
                parked_leg: parked,
                flags,
                ..FootTargets::default()
            }
            .into(),
        };
        let parked = feet_flags::LEG_PARKED;
        let rec = Recording {
            messages: vec![
                feet(1_000_000_000, 0, 0),
                feet(2_000_000_000, 2, parked),
                feet(3_000_000_000, 2, parked),
                feet(6_500_000_000, 0, 0),
                feet(7_000_000_000, 6, parked),
                feet(8_000_000_000, 6, parked | feet_flags::LEGS_FAULTY),
            ],
            ..Recording::default()
        };
        let f = analyse(&rec).faults;
        assert_eq!(
            f,
            [
                "1.0 s  gait: LM parked, walking on five legs",
                "5.5 s  gait: LM rejoined the gait",
                "6.0 s  gait: RR parked, walking on five legs",
                "1 control periods standing for two or more failed legs (gait)",
            ],
        );
    }

    #[test]
    fn servo_errors_are_named_by_the_contracts_table() {
        use crate::read::Recorded;
        use hexapod_types::ServoStates;
        let at = |ns: u64, bits: [u8; 2]| {
            let mut s = ServoStates {
                online: [1; 18],
                ..ServoStates::default()
            };
            s.error_bits[4] = bits[0];
            s.error_bits[11] = bits[1];
            Recorded {
                topic: services::SERVO_STATE.into(),
                log_time_ns: ns,
                message: s.into(),
            }
        };
        let rec = Recording {
            messages: vec![
                at(1, [0, 0]),
                at(2, [servo_error::OVERLOAD, 0]),
                at(3, [0, servo_error::OVERHEAT]),
            ],
            ..Recording::default()
        };
        let f = analyse(&rec).faults;
        assert!(
            f.contains(&"2 servo states with error bits set (overheating, overload)".to_string()),
            "{f:?}"
        );
        let clean = Recording {
            messages: vec![at(1, [0, 0])],
            ..Recording::default()
        };
        assert!(
            analyse(&clean).faults.is_empty(),
            "{:?}",
            analyse(&clean).faults
        );
    }

    #[test]
    fn wrap_keeps_small_angles_and_folds_large_ones() {
        assert!((wrap(0.1) - 0.1).abs() < 1e-12);
        assert!((wrap(2.0 * core::f64::consts::PI - 0.1) + 0.1).abs() < 1e-12);
    }
}
