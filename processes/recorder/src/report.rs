//! The run summary: what a person wants to know after a run, read from a recording.
//!
//! [`analyse`] turns a [`Recording`] into a [`Report`] (plain numbers, tested on synthetic
//! files); its `Display` is the text the launcher prints at the end of a sim run.
//!
//! - Motion: distance and heading achieved (ground truth) against those commanded (the
//!   MotionCommands integrated with each held until the next, STOP/SIT counting as zero).
//! - Balance: per floor tilt event (SimControl), the body's largest |roll| and |pitch| until the
//!   next event, and how long after the tilt finished the body stayed within 1 degree of level.
//! - Latency per hop from the origin stamps (`stamp_ns - origin_ns`).
//! - Each process's loop timing from its Diagnostics; faults; message counts per topic.

use std::collections::BTreeMap;
use std::fmt;
use std::path::PathBuf;

use hexapod_types::messages::{
    feet_flags, imu_status, leg_status, motion_flags, servo_error, sim_command,
};
use hexapod_types::{read_fixed_text, services};

use crate::kinds::{AnyMessage, Kind};
use crate::read::Recording;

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

/// The run summary.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Report {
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
}

/// Reads the recording into a report.
pub fn analyse(rec: &Recording) -> Report {
    let t0 = rec
        .messages
        .iter()
        .map(|m| m.log_time_ns)
        .min()
        .unwrap_or(0);
    let t_end = rec
        .messages
        .iter()
        .map(|m| m.log_time_ns)
        .max()
        .unwrap_or(0);
    let secs = |ns: u64| ns.saturating_sub(t0) as f64 / 1e9;
    Report {
        path: rec.path.clone(),
        complete: rec.has_summary,
        stopped_early: rec.stopped_early.clone(),
        duration_s: secs(t_end),
        motion: motion(rec, t0, t_end),
        balance: balance(rec, t0, t_end),
        latency: latency(rec),
        loops: loops(rec),
        faults: faults(rec, t0),
        topics: rec
            .topics
            .iter()
            .map(|(topic, info)| TopicCount {
                topic: topic.clone(),
                count: info.count,
                rate_hz: rate(info.count, info.first_ns, info.last_ns),
            })
            .collect(),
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

fn motion(rec: &Recording, t0: u64, t_end: u64) -> Motion {
    let mut m = Motion::default();
    let truths: Vec<_> = rec
        .messages
        .iter()
        .filter_map(|r| match &r.message {
            AnyMessage::BodyTruth(t) => Some((r.log_time_ns, t)),
            _ => None,
        })
        .collect();
    if let (Some((_, first)), Some((_, last))) = (truths.first(), truths.last()) {
        let d = [
            last.position_m[0] - first.position_m[0],
            last.position_m[1] - first.position_m[1],
        ];
        m.achieved_distance_m = Some(d[0].hypot(d[1]));
        let mut path = 0.0;
        let mut heading = 0.0;
        for w in truths.windows(2) {
            let (a, b) = (w[0].1, w[1].1);
            path += (b.position_m[0] - a.position_m[0]).hypot(b.position_m[1] - a.position_m[1]);
            heading += wrap(b.rpy_rad[2] - a.rpy_rad[2]);
        }
        m.achieved_path_m = Some(path);
        m.achieved_heading_deg = Some(heading.to_degrees());
        m.fell_at_s = truths
            .iter()
            .find(|(_, t)| t.fallen != 0)
            .map(|(ns, _)| ns.saturating_sub(t0) as f64 / 1e9);
    }
    let cmds: Vec<_> = rec
        .messages
        .iter()
        .filter_map(|r| match &r.message {
            AnyMessage::MotionCommand(c) => Some((r.log_time_ns, c)),
            _ => None,
        })
        .collect();
    if !cmds.is_empty() {
        let (mut x, mut y, mut th) = (0.0f64, 0.0f64, 0.0f64);
        for (i, (ns, c)) in cmds.iter().enumerate() {
            let until = cmds.get(i + 1).map_or(t_end, |n| n.0);
            let dt = until.saturating_sub(*ns) as f64 / 1e9;
            let stopped = c.is_stop() || c.flags & motion_flags::SIT != 0;
            let finite = |v: f64| if v.is_finite() && !stopped { v } else { 0.0 };
            let (vx, vy, w) = (
                finite(c.velocity_m_s[0]),
                finite(c.velocity_m_s[1]),
                finite(c.yaw_rate_rad_s),
            );
            let th1 = th + w * dt;
            if w.abs() < 1e-9 {
                x += (vx * th.cos() - vy * th.sin()) * dt;
                y += (vx * th.sin() + vy * th.cos()) * dt;
            } else {
                // Exact for a constant body velocity and yaw rate.
                let (ds, dc) = (th1.sin() - th.sin(), th1.cos() - th.cos());
                x += (vx * ds + vy * dc) / w;
                y += (-vx * dc + vy * ds) / w;
            }
            th = th1;
        }
        m.commanded_distance_m = Some(x.hypot(y));
        m.commanded_heading_deg = Some(th.to_degrees());
    }
    m
}

fn wrap(a: f64) -> f64 {
    let tau = core::f64::consts::TAU;
    (a + core::f64::consts::PI).rem_euclid(tau) - core::f64::consts::PI
}

fn balance(rec: &Recording, t0: u64, t_end: u64) -> Vec<TiltEvent> {
    let events: Vec<_> = rec
        .messages
        .iter()
        .filter_map(|r| match &r.message {
            AnyMessage::SimControl(c)
                if c.command == sim_command::FLOOR_STEP || c.command == sim_command::FLOOR_RAMP =>
            {
                Some((r.log_time_ns, *c))
            }
            _ => None,
        })
        .collect();
    if events.is_empty() {
        return Vec::new();
    }
    let has_truth = rec.of_kind(Kind::BodyTruth).next().is_some();
    let attitude: Vec<(u64, [f64; 2])> = rec
        .messages
        .iter()
        .filter_map(|r| match &r.message {
            AnyMessage::BodyTruth(t) => Some((r.log_time_ns, [t.rpy_rad[0], t.rpy_rad[1]])),
            AnyMessage::ImuSample(s) if !has_truth => {
                Some((r.log_time_ns, [s.rpy_rad[0], s.rpy_rad[1]]))
            }
            _ => None,
        })
        .collect();
    let tol = LEVEL_TOLERANCE_DEG.to_radians();
    events
        .iter()
        .enumerate()
        .map(|(i, (at, c))| {
            let next = events.get(i + 1).map_or(t_end.saturating_add(1), |e| e.0);
            let ramp_s = if c.command == sim_command::FLOOR_RAMP && c.duration_s.is_finite() {
                c.duration_s.max(0.0)
            } else {
                0.0
            };
            let done = at.saturating_add((ramp_s * 1e9) as u64);
            let window: Vec<_> = attitude
                .iter()
                .filter(|(ns, _)| *ns >= *at && *ns < next)
                .collect();
            let mut max = [0.0f64; 2];
            for (_, rp) in &window {
                max[0] = max[0].max(rp[0].abs());
                max[1] = max[1].max(rp[1].abs());
            }
            // The last sample out of tolerance after the tilt finished; level from the next one.
            let after: Vec<_> = window.iter().filter(|(ns, _)| *ns >= done).collect();
            let last_bad = after
                .iter()
                .rposition(|(_, rp)| rp[0].abs() > tol || rp[1].abs() > tol);
            let time_to_level_s = match last_bad {
                None if after.is_empty() => None,
                None => Some(0.0),
                Some(k) => after
                    .get(k + 1)
                    .map(|(ns, _)| ns.saturating_sub(done) as f64 / 1e9),
            };
            TiltEvent {
                at_s: at.saturating_sub(t0) as f64 / 1e9,
                duration_s: ramp_s,
                floor_roll_pitch_deg: [
                    c.floor_rpy_rad[0].to_degrees(),
                    c.floor_rpy_rad[1].to_degrees(),
                ],
                max_abs_roll_pitch_deg: [max[0].to_degrees(), max[1].to_degrees()],
                time_to_level_s,
                source: if has_truth { "truth" } else { "imu" },
            }
        })
        .collect()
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

fn latency(rec: &Recording) -> Vec<Hop> {
    LATENCY_TOPICS
        .iter()
        .filter_map(|topic| {
            let mut v: Vec<f64> = latencies_ms(rec, topic)
                .into_iter()
                .map(|(_, l)| l)
                .collect();
            if v.is_empty() {
                return None;
            }
            let (median_ms, p99_ms, max_ms) = percentiles(&mut v);
            Some(Hop {
                topic: topic.to_string(),
                count: v.len(),
                median_ms,
                p99_ms,
                max_ms,
            })
        })
        .collect()
}

fn loops(rec: &Recording) -> Vec<LoopTiming> {
    let mut by: BTreeMap<String, Vec<(u64, hexapod_types::Diagnostics)>> = BTreeMap::new();
    for r in rec.of_kind(Kind::Diagnostics) {
        if let AnyMessage::Diagnostics(d) = &r.message {
            let mut name = read_fixed_text(&d.process);
            if name.is_empty() {
                name = r
                    .topic
                    .strip_prefix(services::DIAG_PREFIX)
                    .unwrap_or(&r.topic)
                    .to_string();
            }
            by.entry(name).or_default().push((r.log_time_ns, *d));
        }
    }
    by.into_iter()
        .map(|(process, ds)| {
            let mut pm: Vec<f64> = ds
                .iter()
                .map(|(_, d)| f64::from(d.period_median_us))
                .collect();
            let mut em: Vec<f64> = ds
                .iter()
                .map(|(_, d)| f64::from(d.exec_median_us))
                .collect();
            let last = ds.last().map(|(_, d)| *d).unwrap_or_default();
            LoopTiming {
                reports: ds.len(),
                period_median_us: percentiles(&mut pm).0,
                period_max_us: ds
                    .iter()
                    .map(|(_, d)| f64::from(d.period_max_us))
                    .fold(0.0, f64::max),
                exec_median_us: percentiles(&mut em).0,
                exec_max_us: ds
                    .iter()
                    .map(|(_, d)| f64::from(d.exec_max_us))
                    .fold(0.0, f64::max),
                wakeups_per_s: ds.iter().map(|(_, d)| f64::from(d.wakeups)).sum::<f64>()
                    / ds.len().max(1) as f64,
                dropped: last.msgs_dropped,
                faults: last.faults,
                process,
            }
        })
        .collect()
}

fn faults(rec: &Recording, t0: u64) -> Vec<String> {
    let mut out = Vec::new();
    let secs = |ns: u64| ns.saturating_sub(t0) as f64 / 1e9;
    // Process faults: each distinct latest-fault text, first seen.
    let mut seen: BTreeMap<(String, String), u64> = BTreeMap::new();
    for r in rec.of_kind(Kind::Diagnostics) {
        if let AnyMessage::Diagnostics(d) = &r.message {
            let text = read_fixed_text(&d.last_fault);
            if d.faults > 0 && !text.is_empty() {
                seen.entry((read_fixed_text(&d.process), text))
                    .or_insert(r.log_time_ns);
            }
        }
    }
    let mut first: Vec<_> = seen.into_iter().collect();
    first.sort_by_key(|(_, ns)| *ns);
    for ((process, text), ns) in first {
        out.push(format!("{:.1} s  {process}: {text}", secs(ns)));
    }
    if let Some((ns, _)) = rec.messages.iter().find_map(|r| match &r.message {
        AnyMessage::BodyTruth(t) if t.fallen != 0 => Some((r.log_time_ns, ())),
        _ => None,
    }) {
        out.push(format!("{:.1} s  the robot fell", secs(ns)));
    }
    let (mut projected, mut kept, mut clamped) = (0u64, 0u64, 0u64);
    let (mut slowed, mut halted) = (0u64, 0u64);
    let mut servo_errors = 0u64;
    let mut error_bits_seen = 0u8;
    let mut offline = 0u64;
    let mut imu_faults = 0u64;
    for r in &rec.messages {
        match &r.message {
            AnyMessage::JointTargets(j) => {
                for s in j.leg_status {
                    match s {
                        leg_status::PROJECTED => projected += 1,
                        leg_status::KEPT_LAST => kept += 1,
                        leg_status::CLAMPED => clamped += 1,
                        _ => {}
                    }
                }
            }
            AnyMessage::FootTargets(f) => {
                slowed += u64::from(f.flags & feet_flags::SLOWED != 0);
                halted += u64::from(f.flags & feet_flags::HALTED != 0);
            }
            AnyMessage::ServoStates(s) => {
                servo_errors += u64::from(s.error_bits.iter().any(|b| *b != 0));
                error_bits_seen |= s.error_bits.iter().fold(0, |acc, b| acc | b);
                offline += u64::from(s.online.contains(&0));
            }
            AnyMessage::ImuSample(s) => imu_faults += u64::from(s.status == imu_status::FAULT),
            _ => {}
        }
    }
    let servo_errors_what = format!(
        "servo states with error bits set ({})",
        servo_error::describe(error_bits_seen)
    );
    for (n, what) in [
        (
            projected,
            "leg targets projected onto the reachable space (IK)",
        ),
        (kept, "leg targets unsolvable, last solution kept (IK)"),
        (clamped, "leg solutions clamped to tick limits (IK)"),
        (
            slowed,
            "control periods slowed for a leg near its workspace edge (gait)",
        ),
        (
            halted,
            "control periods halted for a leg at its workspace edge (gait)",
        ),
        (servo_errors, servo_errors_what.as_str()),
        (offline, "servo states with a servo offline"),
        (imu_faults, "IMU samples with the sensor not answering"),
    ] {
        if n > 0 {
            out.push(format!("{n} {what}"));
        }
    }
    // Messages lost in transit, from the publishers' sequence numbers.
    let mut last: BTreeMap<&str, u64> = BTreeMap::new();
    let mut gaps: BTreeMap<&str, u64> = BTreeMap::new();
    for r in &rec.messages {
        let seq = r.message.header().seq;
        if let Some(prev) = last.insert(&r.topic, seq)
            && seq > prev + 1
        {
            *gaps.entry(&r.topic).or_default() += seq - prev - 1;
        }
    }
    for (topic, n) in gaps {
        out.push(format!("{n} messages missing on {topic} (sequence gaps)"));
    }
    for (topic, info) in &rec.topics {
        if info.undecodable > 0 {
            out.push(format!(
                "{} messages on {topic} do not decode as {} (written by another version?)",
                info.undecodable, info.schema
            ));
        }
    }
    if let Some(why) = &rec.stopped_early {
        out.push(format!(
            "the file ends early ({why}): read up to its last complete chunk"
        ));
    }
    out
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
        let f = faults(&rec, 0);
        assert!(
            f.contains(&"2 servo states with error bits set (overheating, overload)".to_string()),
            "{f:?}"
        );
        let clean = Recording {
            messages: vec![at(1, [0, 0])],
            ..Recording::default()
        };
        assert!(faults(&clean, 0).is_empty(), "{:?}", faults(&clean, 0));
    }

    #[test]
    fn wrap_keeps_small_angles_and_folds_large_ones() {
        assert!((wrap(0.1) - 0.1).abs() < 1e-12);
        assert!((wrap(2.0 * core::f64::consts::PI - 0.1) + 0.1).abs() < 1e-12);
    }
}
