//! PNG figures from a recording: the thesis's plots, redrawn from any run.
//!
//! - `feet.png`: commanded (FootTargets) against achieved (servo ticks through forward
//!   kinematics) foot trajectories per leg, side view x-z in the body frame (thesis Figure 4.6),
//!   and `feet_lf.png`: the front-left foot's x and z against time.
//! - `balance.png`: body roll and pitch with the floor's, around tilt events (Figure 4.10).
//! - `loop_timing.png`: histograms of the publish intervals of each control-loop topic (the loop
//!   period as the next process sees it, Figures 4.13 and 4.17) and of each process's
//!   per-second median handling time from Diagnostics.
//! - `latency.png`: end-to-end latency (stamp - origin) of foot targets, joints and servo state.
//!
//! Text needs a TrueType font: DejaVu Sans from Debian's `fonts-dejavu-core`
//! (`/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf`) or the file in `HEXAPOD_PLOT_FONT`. Without
//! one the plots are drawn without titles, tick labels and legends, and the report says so.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use hexapod_types::messages::LEGS;
use hexapod_types::robot::LEG_NAMES;
use hexapod_types::{RobotDescription, services};
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::fk::LegModel;
use crate::kinds::AnyMessage;
use crate::read::{Recorded, Recording};
use crate::report::LATENCY_TOPICS;
use crate::stats::{Envelope, Quantiles, Thinned};

/// Why a plot could not be drawn.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The output folder could not be created.
    #[error("cannot create {path}: {error}")]
    Dir {
        /// The folder.
        path: PathBuf,
        /// The cause.
        error: std::io::Error,
    },
    /// plotters failed drawing or encoding a figure.
    #[error("cannot draw {path}: {detail}")]
    Draw {
        /// The figure.
        path: PathBuf,
        /// plotters' error.
        detail: String,
    },
}

/// What was written.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Plots {
    /// The PNG files.
    pub files: Vec<PathBuf>,
    /// Figures skipped for lack of data, with the reason.
    pub skipped: Vec<String>,
    /// Whether text (titles, labels) could be drawn.
    pub with_text: bool,
}

const FONT_PATHS: [&str; 3] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
];

/// Registers a TrueType font as "sans-serif" once; false when none is found.
pub fn font_available() -> bool {
    static FONT: OnceLock<bool> = OnceLock::new();
    *FONT.get_or_init(|| {
        let env = std::env::var("HEXAPOD_PLOT_FONT").ok();
        for path in env.iter().map(String::as_str).chain(FONT_PATHS) {
            if let Ok(bytes) = std::fs::read(path) {
                // Registered once per process; plotters keeps a reference for its lifetime.
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                    return true;
                }
            }
        }
        false
    })
}

/// One line of a chart.
struct Series {
    label: String,
    color: RGBColor,
    points: Vec<(f64, f64)>,
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

fn draw_err(path: &Path) -> impl Fn(String) -> PlotError + '_ {
    move |detail| PlotError::Draw {
        path: path.to_path_buf(),
        detail,
    }
}

fn bounds(series: &[Series]) -> Option<((f64, f64), (f64, f64))> {
    let pts = series
        .iter()
        .flat_map(|s| s.points.iter())
        .filter(|(x, y)| x.is_finite() && y.is_finite());
    let mut b: Option<((f64, f64), (f64, f64))> = None;
    for &(x, y) in pts {
        b = Some(match b {
            None => ((x, x), (y, y)),
            Some(((x0, x1), (y0, y1))) => ((x0.min(x), x1.max(x)), (y0.min(y), y1.max(y))),
        });
    }
    b.map(|((x0, x1), (y0, y1))| (pad(x0, x1), pad(y0, y1)))
}

fn pad(lo: f64, hi: f64) -> (f64, f64) {
    let span = hi - lo;
    if span < 1e-9 {
        (lo - 1.0, hi + 1.0)
    } else {
        (lo - 0.05 * span, hi + 0.05 * span)
    }
}

fn line_chart(
    area: &Area<'_>,
    title: &str,
    x_desc: &str,
    y_desc: &str,
    series: &[Series],
    text: bool,
) -> Result<(), String> {
    let Some(((x0, x1), (y0, y1))) = bounds(series) else {
        return Ok(());
    };
    let mut builder = ChartBuilder::on(area);
    builder.margin(10);
    if text {
        builder
            .caption(title, ("sans-serif", 20))
            .x_label_area_size(35)
            .y_label_area_size(55);
    }
    let mut chart = builder
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| e.to_string())?;
    {
        let mut mesh = chart.configure_mesh();
        if text {
            mesh.x_desc(x_desc)
                .y_desc(y_desc)
                .label_style(("sans-serif", 13));
        } else {
            mesh.x_labels(0).y_labels(0);
        }
        mesh.light_line_style(WHITE.mix(0.0))
            .draw()
            .map_err(|e| e.to_string())?;
    }
    for s in series {
        let color = s.color;
        let drawn = chart
            .draw_series(LineSeries::new(
                s.points.iter().copied(),
                color.stroke_width(2),
            ))
            .map_err(|e| e.to_string())?;
        if text {
            drawn.label(s.label.clone()).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
            });
        }
    }
    if text {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .draw()
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

fn histogram(
    area: &Area<'_>,
    title: &str,
    x_desc: &str,
    values: &Quantiles,
    color: RGBColor,
    text: bool,
) -> Result<(), String> {
    if values.is_empty() {
        return Ok(());
    }
    // Up to the 99.9th percentile, so one outlier does not squash the shape; the rest is the last bin.
    let (mut lo, mut hi) = (values.min(), values.quantile(0.999));
    if hi - lo < 1e-9 * lo.abs().max(1.0) {
        // All (nearly) equal: centre one bar in a window around the value.
        let half = (lo.abs() * 0.1).max(1e-3);
        (lo, hi) = (lo - half, hi + half);
    }
    let bins = 40usize;
    let w = (hi - lo) / bins as f64;
    let mut counts = vec![0u32; bins];
    for (x, n) in values.counts() {
        let i = (((x - lo) / w) as usize).min(bins - 1);
        counts[i] = counts[i].saturating_add(u32::try_from(n).unwrap_or(u32::MAX));
    }
    let top = f64::from(counts.iter().copied().max().unwrap_or(1)) * 1.1;
    let mut builder = ChartBuilder::on(area);
    builder.margin(10);
    if text {
        builder
            .caption(title, ("sans-serif", 16))
            .x_label_area_size(30)
            .y_label_area_size(45);
    }
    let mut chart = builder
        .build_cartesian_2d(lo..hi + w, 0.0..top)
        .map_err(|e| e.to_string())?;
    {
        let mut mesh = chart.configure_mesh();
        if text {
            mesh.x_desc(x_desc)
                .y_desc("count")
                .label_style(("sans-serif", 12));
        } else {
            mesh.x_labels(0).y_labels(0);
        }
        mesh.light_line_style(WHITE.mix(0.0))
            .draw()
            .map_err(|e| e.to_string())?;
    }
    chart
        .draw_series(counts.iter().enumerate().map(|(i, c)| {
            let x = lo + i as f64 * w;
            Rectangle::new([(x, 0.0), (x + w * 0.9, f64::from(*c))], color.filled())
        }))
        .map_err(|e| e.to_string())?;
    Ok(())
}

fn figure<'a>(path: &'a Path, size: (u32, u32)) -> Result<Area<'a>, PlotError> {
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| PlotError::Draw {
        path: path.to_path_buf(),
        detail: e.to_string(),
    })?;
    Ok(root)
}

fn secs(t0: u64, ns: u64) -> f64 {
    ns.saturating_sub(t0) as f64 / 1e9
}

/// Draws every figure an in-memory recording has data for into `dir` (through [`PlotData`]).
pub fn draw_all(rec: &Recording, desc: &RobotDescription, dir: &Path) -> Result<Plots, PlotError> {
    let mut data = PlotData::new(desc);
    for m in &rec.messages {
        data.push(m);
    }
    data.draw(dir)
}

/// Publish intervals of these topics are the loop timing histograms.
const LOOP_TOPICS: [&str; 5] = [
    services::GAIT_FEET,
    services::IK_JOINTS,
    services::SERVO_STATE,
    services::IMU_SAMPLE,
    services::SIM_TRUTH,
];

/// The figures' data gathered message by message, in memory that does not grow with the
/// recording's length: time series as [`Envelope`]s (each bucket's lowest and highest sample,
/// so spikes stay visible), the feet's side views as [`Thinned`] paths, histograms as
/// [`Quantiles`]. A recording of a few minutes keeps every sample.
#[derive(Debug, Clone)]
pub struct PlotData {
    model: LegModel,
    t0: Option<u64>,
    /// Per leg, the (x, z) side view: commanded, achieved.
    side: [[Thinned; LEGS]; 2],
    /// The front-left foot's x and z against time: commanded, achieved.
    lf: [[Envelope; 2]; 2],
    has_truth: bool,
    /// Body roll and pitch from the truth, floor roll and pitch, body roll and pitch from the IMU.
    attitude: [Envelope; 6],
    last_stamp: [u64; LOOP_TOPICS.len()],
    intervals: [Quantiles; LOOP_TOPICS.len()],
    exec: std::collections::BTreeMap<String, Quantiles>,
    latency: [Envelope; 3],
}

impl PlotData {
    /// Empty figures; achieved feet are computed with `desc`'s kinematics.
    pub fn new(desc: &RobotDescription) -> Self {
        Self {
            model: LegModel::new(desc),
            t0: None,
            side: Default::default(),
            lf: Default::default(),
            has_truth: false,
            attitude: Default::default(),
            last_stamp: [0; LOOP_TOPICS.len()],
            intervals: Default::default(),
            exec: Default::default(),
            latency: Default::default(),
        }
    }

    /// Takes one message, in file order.
    pub fn push(&mut self, r: &Recorded) {
        let ns = r.log_time_ns;
        self.t0 = Some(self.t0.map_or(ns, |t| t.min(ns)));
        let deg = |v: f64| v.to_degrees();
        match &r.message {
            AnyMessage::FootTargets(f) => self.feet(0, ns, &f.feet_m),
            AnyMessage::ServoStates(s) => {
                let feet = self.model.from_ticks(&s.present_ticks).map(|p| p[3]);
                self.feet(1, ns, &feet);
            }
            AnyMessage::BodyTruth(t) => {
                self.has_truth = true;
                for (k, v) in [
                    t.rpy_rad[0],
                    t.rpy_rad[1],
                    t.floor_rpy_rad[0],
                    t.floor_rpy_rad[1],
                ]
                .into_iter()
                .enumerate()
                {
                    self.attitude[k].push(ns, deg(v));
                }
            }
            AnyMessage::ImuSample(s) => {
                self.attitude[4].push(ns, deg(s.rpy_rad[0]));
                self.attitude[5].push(ns, deg(s.rpy_rad[1]));
            }
            AnyMessage::Diagnostics(d) => {
                let process = hexapod_types::read_fixed_text(&d.process);
                let q = match self.exec.get_mut(&process) {
                    Some(q) => q,
                    None => self.exec.entry(process).or_default(),
                };
                q.push(f64::from(d.exec_median_us) / 1e3);
            }
            _ => {}
        }
        let h = r.message.header();
        if let Some(i) = LOOP_TOPICS.iter().position(|t| *t == &*r.topic)
            && h.stamp_ns != 0
        {
            let prev = std::mem::replace(&mut self.last_stamp[i], h.stamp_ns);
            if prev != 0 && h.stamp_ns > prev {
                self.intervals[i].push((h.stamp_ns - prev) as f64 / 1e6);
            }
        }
        if let Some(i) = LATENCY_TOPICS.iter().position(|t| *t == &*r.topic)
            && h.origin_ns != 0
            && h.stamp_ns >= h.origin_ns
        {
            self.latency[i].push(ns, (h.stamp_ns - h.origin_ns) as f64 / 1e6);
        }
    }

    fn feet(&mut self, which: usize, ns: u64, feet: &[[f64; 3]; LEGS]) {
        for (leg, f) in feet.iter().enumerate() {
            self.side[which][leg].push((f[0], f[2]));
        }
        self.lf[which][0].push(ns, feet[0][0]);
        self.lf[which][1].push(ns, feet[0][2]);
    }

    /// Draws every figure there is data for into `dir`.
    pub fn draw(&self, dir: &Path) -> Result<Plots, PlotError> {
        std::fs::create_dir_all(dir).map_err(|error| PlotError::Dir {
            path: dir.to_path_buf(),
            error,
        })?;
        let text = font_available();
        let mut plots = Plots {
            with_text: text,
            ..Plots::default()
        };
        let t0 = self.t0.unwrap_or(0);
        let timed = |e: &Envelope| -> Vec<(f64, f64)> {
            e.points()
                .into_iter()
                .map(|(ns, y)| (secs(t0, ns), y))
                .collect()
        };

        // Foot trajectories.
        if self.lf[0][0].is_empty() && self.lf[1][0].is_empty() {
            plots
                .skipped
                .push("feet.png: no FootTargets or ServoStates".into());
        } else {
            let path = dir.join("feet.png");
            let root = figure(&path, (1500, 900))?;
            let e = draw_err(&path);
            // Rows: left legs on top, right legs below; columns front to rear.
            for (idx, area) in root.split_evenly((2, 3)).iter().enumerate() {
                let series = vec![
                    Series {
                        label: "commanded".into(),
                        color: BLUE,
                        points: self.side[0][idx].points().to_vec(),
                    },
                    Series {
                        label: "achieved (servo ticks, FK)".into(),
                        color: RED,
                        points: self.side[1][idx].points().to_vec(),
                    },
                ];
                line_chart(
                    area,
                    &format!("{} foot, side view", LEG_NAMES[idx]),
                    "x forward (m)",
                    "z up (m)",
                    &series,
                    text,
                )
                .map_err(&e)?;
            }
            root.present().map_err(|x| e(x.to_string()))?;
            plots.files.push(path.clone());

            let path = dir.join("feet_lf.png");
            let root = figure(&path, (1400, 800))?;
            let e = draw_err(&path);
            let areas = root.split_evenly((2, 1));
            for (axis, (area, name)) in areas.iter().zip(["x forward", "z up"]).enumerate() {
                let series = vec![
                    Series {
                        label: "commanded".into(),
                        color: BLUE,
                        points: timed(&self.lf[0][axis]),
                    },
                    Series {
                        label: "achieved".into(),
                        color: RED,
                        points: timed(&self.lf[1][axis]),
                    },
                ];
                line_chart(
                    area,
                    &format!("LF foot {name}, body frame"),
                    "time (s)",
                    "m",
                    &series,
                    text,
                )
                .map_err(&e)?;
            }
            root.present().map_err(|x| e(x.to_string()))?;
            plots.files.push(path.clone());
        }

        // Balance.
        let body = if self.has_truth { 0 } else { 4 };
        if self.attitude[body].is_empty() {
            plots
                .skipped
                .push("balance.png: no BodyTruth or ImuSample".into());
        } else {
            let path = dir.join("balance.png");
            let root = figure(&path, (1400, 700))?;
            let e = draw_err(&path);
            let mut series = vec![
                Series {
                    label: "body roll".into(),
                    color: RED,
                    points: timed(&self.attitude[body]),
                },
                Series {
                    label: "body pitch".into(),
                    color: BLUE,
                    points: timed(&self.attitude[body + 1]),
                },
            ];
            if self.has_truth {
                series.push(Series {
                    label: "floor roll".into(),
                    color: RGBColor(240, 160, 160),
                    points: timed(&self.attitude[2]),
                });
                series.push(Series {
                    label: "floor pitch".into(),
                    color: RGBColor(150, 170, 240),
                    points: timed(&self.attitude[3]),
                });
            }
            let source = if self.has_truth {
                "ground truth"
            } else {
                "IMU"
            };
            line_chart(
                &root,
                &format!("Body roll and pitch ({source})"),
                "time (s)",
                "degrees",
                &series,
                text,
            )
            .map_err(&e)?;
            root.present().map_err(|x| e(x.to_string()))?;
            plots.files.push(path.clone());
        }

        // Loop timing.
        let mut hists: Vec<(String, &Quantiles, RGBColor)> = Vec::new();
        for (topic, q) in LOOP_TOPICS.iter().zip(&self.intervals) {
            if !q.is_empty() {
                hists.push((format!("{topic}: publish interval"), q, BLUE));
            }
        }
        for (process, q) in &self.exec {
            hists.push((
                format!("{process}: handling time (median per s)"),
                q,
                RGBColor(0, 140, 70),
            ));
        }
        if hists.is_empty() {
            plots
                .skipped
                .push("loop_timing.png: no loop topics or diagnostics".into());
        } else {
            let path = dir.join("loop_timing.png");
            let cols = 3usize;
            let rows = hists.len().div_ceil(cols);
            let root = figure(&path, (1500, 330 * rows as u32))?;
            let e = draw_err(&path);
            for (area, (title, q, color)) in root.split_evenly((rows, cols)).iter().zip(&hists) {
                histogram(area, title, "ms", q, *color, text).map_err(&e)?;
            }
            root.present().map_err(|x| e(x.to_string()))?;
            plots.files.push(path.clone());
        }

        // Latency.
        let colors = [BLUE, RED, RGBColor(0, 140, 70)];
        let series: Vec<Series> = LATENCY_TOPICS
            .iter()
            .zip(colors)
            .zip(&self.latency)
            .map(|((topic, color), env)| Series {
                label: topic.to_string(),
                color,
                points: timed(env),
            })
            .filter(|s| !s.points.is_empty())
            .collect();
        if series.is_empty() {
            plots
                .skipped
                .push("latency.png: no messages with origin stamps".into());
        } else {
            let path = dir.join("latency.png");
            let root = figure(&path, (1400, 700))?;
            let e = draw_err(&path);
            line_chart(
                &root,
                "End-to-end latency (stamp - origin)",
                "time (s)",
                "ms",
                &series,
                text,
            )
            .map_err(&e)?;
            root.present().map_err(|x| e(x.to_string()))?;
            plots.files.push(path.clone());
        }
        Ok(plots)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hexapod_types::{FootTargets, Header};
    use std::sync::Arc;

    #[test]
    fn plot_data_of_an_hour_is_capped() {
        let mut d = PlotData::new(&RobotDescription::phantomx());
        let topic: Arc<str> = Arc::from(services::GAIT_FEET);
        for i in 0..180_000u64 {
            let stamp = 1_000_000_000 + i * 20_000_000;
            let mut f = FootTargets {
                header: Header {
                    seq: i + 1,
                    stamp_ns: stamp,
                    origin_ns: stamp - 1_000_000 - (i % 50) * 10_000,
                },
                ..FootTargets::default()
            };
            f.feet_m[0] = [0.1 + 0.01 * (i as f64 * 0.1).sin(), 0.15, -0.09];
            d.push(&Recorded {
                topic: topic.clone(),
                log_time_ns: stamp,
                message: f.into(),
            });
        }
        let side = d.side[0][0].points().len();
        assert!(side <= crate::stats::THINNED_CAP, "{side}");
        let lf = d.lf[0][0].points().len();
        assert!(lf <= 2 * crate::stats::ENVELOPE_BUCKETS, "{lf}");
        let lat = d.latency[0].points();
        assert!(lat.len() <= 2 * crate::stats::ENVELOPE_BUCKETS);
        // The envelope keeps the extremes of the latency (1.0 and 1.49 ms).
        let hi = lat.iter().map(|p| p.1).fold(f64::MIN, f64::max);
        let lo = lat.iter().map(|p| p.1).fold(f64::MAX, f64::min);
        assert!(
            (hi - 1.49).abs() < 1e-9 && (lo - 1.0).abs() < 1e-9,
            "{lo} {hi}"
        );
        assert_eq!(d.intervals[0].len(), 179_999);
    }
}
