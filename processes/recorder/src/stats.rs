//! Accumulators whose memory does not grow with a recording's length, so the report and its
//! plots are made in one streaming pass over a file of any size.
//!
//! - [`Quantiles`]: median, p99, max and a histogram's bins. Exact while it holds at most
//!   [`EXACT_CAP`] values; beyond that the values are counted in log-linear buckets of 12
//!   mantissa bits (a bucket's midpoint is within 2^-13, 0.012 %, of every value in it), so the
//!   memory is bounded by the number of distinct buckets the values touch.
//! - [`Envelope`]: a time series kept as the lowest and highest sample per time bucket, at most
//!   [`ENVELOPE_BUCKETS`] buckets (the width doubles as the series grows), so a plot still shows
//!   every spike.
//! - [`Thinned`]: a path (x-y points, no time axis) keeping every k-th point, k doubling when
//!   [`THINNED_CAP`] points are held.

use std::collections::BTreeMap;

/// Values kept exactly before [`Quantiles`] switches to buckets.
pub const EXACT_CAP: usize = 8192;
/// Time buckets of an [`Envelope`].
pub const ENVELOPE_BUCKETS: usize = 2048;
/// Points of a [`Thinned`] path.
pub const THINNED_CAP: usize = 4096;

/// Bits below the kept mantissa bits (52 - 12).
const SHIFT: u32 = 40;

/// Maps an f64 onto a u64 with the same order (negative values below positive ones).
fn ordered(x: f64) -> u64 {
    let b = x.to_bits();
    if b >> 63 == 1 { !b } else { b | 1 << 63 }
}

fn unordered(k: u64) -> f64 {
    f64::from_bits(if k >> 63 == 1 { k & !(1 << 63) } else { !k })
}

/// Order statistics of a stream of values in bounded memory (see the module doc).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Quantiles {
    exact: Vec<f64>,
    buckets: BTreeMap<u64, u64>,
    n: u64,
    min: f64,
    max: f64,
}

impl Quantiles {
    /// Adds one value; NaN and infinities are ignored.
    pub fn push(&mut self, x: f64) {
        if !x.is_finite() {
            return;
        }
        if self.n == 0 {
            (self.min, self.max) = (x, x);
        } else {
            self.min = self.min.min(x);
            self.max = self.max.max(x);
        }
        self.n += 1;
        if self.buckets.is_empty() && self.exact.len() < EXACT_CAP {
            self.exact.push(x);
            return;
        }
        for v in std::mem::take(&mut self.exact) {
            *self.buckets.entry(ordered(v) >> SHIFT).or_default() += 1;
        }
        *self.buckets.entry(ordered(x) >> SHIFT).or_default() += 1;
    }

    /// Values added.
    pub fn len(&self) -> u64 {
        self.n
    }

    /// Whether no value was added.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Whether the values are still held exactly.
    pub fn is_exact(&self) -> bool {
        self.buckets.is_empty()
    }

    /// The smallest value (exact), 0 when empty.
    pub fn min(&self) -> f64 {
        self.min
    }

    /// The largest value (exact), 0 when empty.
    pub fn max(&self) -> f64 {
        self.max
    }

    /// The value of rank `k` (0-based, clamped to the last) in sorted order.
    fn nth(&self, sorted: &[f64], k: u64) -> f64 {
        if self.is_exact() {
            return sorted
                .get((k as usize).min(sorted.len().saturating_sub(1)))
                .copied()
                .unwrap_or(0.0);
        }
        let mut seen = 0u64;
        for (&b, &c) in &self.buckets {
            seen += c;
            if seen > k {
                return midpoint(b).clamp(self.min, self.max);
            }
        }
        self.max
    }

    fn sorted(&self) -> Vec<f64> {
        let mut v = self.exact.clone();
        v.sort_by(f64::total_cmp);
        v
    }

    /// Median, 99th percentile and maximum, as [`crate::report::percentiles`] computes them on
    /// the values themselves; zeros when empty.
    pub fn median_p99_max(&self) -> (f64, f64, f64) {
        if self.n == 0 {
            return (0.0, 0.0, 0.0);
        }
        let sorted = self.sorted();
        let n = self.n;
        let median = if n % 2 == 1 {
            self.nth(&sorted, n / 2)
        } else {
            (self.nth(&sorted, n / 2 - 1) + self.nth(&sorted, n / 2)) / 2.0
        };
        let p99 = self.nth(&sorted, ((n as f64 * 0.99).ceil() as u64).clamp(1, n) - 1);
        (median, p99, self.max)
    }

    /// The value of rank `floor(q * n)` (clamped to the last), e.g. 0.999 for a plot's range.
    pub fn quantile(&self, q: f64) -> f64 {
        let sorted = self.sorted();
        self.nth(
            &sorted,
            ((self.n as f64 * q) as u64).min(self.n.saturating_sub(1)),
        )
    }

    /// Every value with its count (bucket midpoints once no longer exact), in ascending order.
    pub fn counts(&self) -> Vec<(f64, u64)> {
        if self.is_exact() {
            return self.sorted().into_iter().map(|v| (v, 1)).collect();
        }
        self.buckets
            .iter()
            .map(|(&b, &c)| (midpoint(b).clamp(self.min, self.max), c))
            .collect()
    }
}

fn midpoint(bucket: u64) -> f64 {
    unordered((bucket << SHIFT) | (1 << (SHIFT - 1)))
}

/// One time bucket of an [`Envelope`]: its lowest and highest sample with their times.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Bucket {
    lo: (u64, f64),
    hi: (u64, f64),
}

/// A time series in bounded memory (see the module doc).
#[derive(Debug, Clone, PartialEq)]
pub struct Envelope {
    start_ns: Option<u64>,
    width_ns: u64,
    buckets: Vec<Option<Bucket>>,
}

impl Default for Envelope {
    fn default() -> Self {
        Self {
            start_ns: None,
            // 1 ms: finer than any loop of the stack, so a short series keeps every sample.
            width_ns: 1_000_000,
            buckets: Vec::new(),
        }
    }
}

impl Envelope {
    /// Adds the sample `y` at `ns`; non-finite values are ignored. A sample older than the
    /// first lands in the first bucket.
    pub fn push(&mut self, ns: u64, y: f64) {
        if !y.is_finite() {
            return;
        }
        let start = *self.start_ns.get_or_insert(ns);
        let mut idx = ns.saturating_sub(start) / self.width_ns;
        while idx >= ENVELOPE_BUCKETS as u64 {
            self.merge();
            idx = ns.saturating_sub(start) / self.width_ns;
        }
        let idx = idx as usize;
        if self.buckets.len() <= idx {
            self.buckets.resize(idx + 1, None);
        }
        let b = self.buckets[idx].get_or_insert(Bucket {
            lo: (ns, y),
            hi: (ns, y),
        });
        if y < b.lo.1 {
            b.lo = (ns, y);
        }
        if y > b.hi.1 {
            b.hi = (ns, y);
        }
    }

    fn merge(&mut self) {
        self.width_ns = self.width_ns.saturating_mul(2);
        let old = std::mem::take(&mut self.buckets);
        self.buckets = old
            .chunks(2)
            .map(|pair| {
                pair.iter().flatten().copied().reduce(|a, b| Bucket {
                    lo: if b.lo.1 < a.lo.1 { b.lo } else { a.lo },
                    hi: if b.hi.1 > a.hi.1 { b.hi } else { a.hi },
                })
            })
            .collect();
    }

    /// The kept samples in time order: one per bucket holding one value, else its low and high.
    pub fn points(&self) -> Vec<(u64, f64)> {
        let mut out = Vec::with_capacity(self.buckets.len() * 2);
        for b in self.buckets.iter().flatten() {
            if b.lo == b.hi {
                out.push(b.lo);
            } else if b.lo.0 <= b.hi.0 {
                out.extend([b.lo, b.hi]);
            } else {
                out.extend([b.hi, b.lo]);
            }
        }
        out
    }

    /// Whether no sample was added.
    pub fn is_empty(&self) -> bool {
        self.start_ns.is_none()
    }
}

/// A path of points in bounded memory (see the module doc).
#[derive(Debug, Clone, PartialEq)]
pub struct Thinned {
    stride: u64,
    seen: u64,
    points: Vec<(f64, f64)>,
}

impl Default for Thinned {
    fn default() -> Self {
        Self {
            stride: 1,
            seen: 0,
            points: Vec::new(),
        }
    }
}

impl Thinned {
    /// Adds one point (kept if it is a multiple of the current stride).
    pub fn push(&mut self, p: (f64, f64)) {
        if self.seen.is_multiple_of(self.stride) {
            self.points.push(p);
            if self.points.len() >= THINNED_CAP {
                // Keep the points whose index is a multiple of the doubled stride.
                let mut i = 0u64;
                self.points.retain(|_| {
                    i += 1;
                    (i - 1u64).is_multiple_of(2)
                });
                self.stride *= 2;
            }
        }
        self.seen += 1;
    }

    /// The kept points, in order.
    pub fn points(&self) -> &[(f64, f64)] {
        &self.points
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::percentiles;

    #[test]
    fn quantiles_are_exact_up_to_the_cap() {
        let mut q = Quantiles::default();
        let mut v: Vec<f64> = (1..=100).map(f64::from).collect();
        for x in &v {
            q.push(*x);
        }
        assert!(q.is_exact());
        assert_eq!(q.median_p99_max(), percentiles(&mut v));
        assert_eq!(Quantiles::default().median_p99_max(), (0.0, 0.0, 0.0));
    }

    #[test]
    fn quantiles_beyond_the_cap_stay_within_the_bucket_precision() {
        let mut q = Quantiles::default();
        let mut v = Vec::new();
        // A skewed spread over four decades, 20 times the exact cap.
        let mut s = 12345u64;
        for _ in 0..20 * EXACT_CAP {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let u = (s >> 11) as f64 / (1u64 << 53) as f64;
            let x = 0.01 * 10f64.powf(4.0 * u * u);
            q.push(x);
            v.push(x);
        }
        q.push(-3.5);
        v.push(-3.5);
        assert!(!q.is_exact());
        let (m, p, x) = q.median_p99_max();
        let (em, ep, ex) = percentiles(&mut v);
        for (a, e) in [(m, em), (p, ep)] {
            assert!((a - e).abs() <= e.abs() * 2f64.powi(-12), "{a} against {e}");
        }
        assert_eq!(x, ex);
        assert_eq!(q.min(), -3.5);
        assert_eq!(q.counts().iter().map(|c| c.1).sum::<u64>(), v.len() as u64);
        // Memory: the buckets the values touch (4096 per octave, 13.3 octaves), not the values.
        assert!(q.buckets.len() <= 14 * 4096 + 1, "{}", q.buckets.len());
    }

    #[test]
    fn ordered_bits_keep_the_order_of_floats() {
        let xs = [-1e9, -2.5, -0.0, 0.0, 1e-300, 0.5, 2.0, 1e300];
        for w in xs.windows(2) {
            assert!(ordered(w[0]) <= ordered(w[1]), "{w:?}");
            assert_eq!(unordered(ordered(w[0])).to_bits(), w[0].to_bits());
        }
    }

    #[test]
    fn an_envelope_keeps_short_series_whole_and_spikes_of_long_ones() {
        let mut e = Envelope::default();
        for i in 0..600u64 {
            e.push(i * 20_000_000, i as f64);
        }
        assert_eq!(e.points().len(), 600);
        assert_eq!(e.points()[599], (599 * 20_000_000, 599.0));
        // An hour at 100 Hz with one spike.
        let mut long = Envelope::default();
        for i in 0..360_000u64 {
            let y = if i == 200_001 { 50.0 } else { (i % 7) as f64 };
            long.push(i * 10_000_000, y);
        }
        let p = long.points();
        assert!(p.len() <= 2 * ENVELOPE_BUCKETS, "{}", p.len());
        assert!(p.contains(&(200_001 * 10_000_000, 50.0)));
        assert!(p.windows(2).all(|w| w[0].0 <= w[1].0));
    }

    #[test]
    fn a_thinned_path_is_capped_and_evenly_spaced() {
        let mut t = Thinned::default();
        for i in 0..100_000 {
            t.push((f64::from(i), 0.0));
        }
        let p = t.points();
        assert!(
            p.len() < THINNED_CAP && p.len() > THINNED_CAP / 4,
            "{}",
            p.len()
        );
        let step = p[1].0 - p[0].0;
        assert!(p.windows(2).all(|w| w[1].0 - w[0].0 == step));
        assert_eq!(p[0].0, 0.0);
    }
}
