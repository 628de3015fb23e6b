//! The statistics of the paper's Table "results": the Wilson score interval of a
//! success rate, and mean, SD, median, p10 and p90 of the times to recovery.
//!
//! Percentiles use linear interpolation between closest ranks (Hyndman and Fan's
//! type 7, the default of numpy's `percentile` and of R's `quantile`): for sorted
//! values x_0..x_{n-1}, the p-th percentile is at rank h = (n - 1) p / 100, between
//! x_floor(h) and x_ceil(h). The SD is the sample SD (n - 1 in the denominator).

use serde::{Deserialize, Serialize};

/// z of a two-sided 95 % normal interval.
pub const Z95: f64 = 1.959_963_984_540_054;

/// Wilson score interval of `successes` in `n` trials at normal quantile `z`:
/// (p + z^2/2n -/+ z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n). `[0, 1]` for n = 0.
pub fn wilson(successes: usize, n: usize, z: f64) -> [f64; 2] {
    if n == 0 {
        return [0.0, 1.0];
    }
    let nf = n as f64;
    let p = successes as f64 / nf;
    let z2 = z * z;
    let denom = 1.0 + z2 / nf;
    let centre = (p + z2 / (2.0 * nf)) / denom;
    let half = z * (p * (1.0 - p) / nf + z2 / (4.0 * nf * nf)).sqrt() / denom;
    [(centre - half).max(0.0), (centre + half).min(1.0)]
}

/// Type-7 percentile of sorted `xs`, `p` in [0, 100]; `None` when empty.
pub fn percentile_sorted(xs: &[f64], p: f64) -> Option<f64> {
    let n = xs.len();
    if n == 0 {
        return None;
    }
    let h = (n - 1) as f64 * p.clamp(0.0, 100.0) / 100.0;
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(n - 1);
    Some(xs[lo] + (h - lo as f64) * (xs[hi] - xs[lo]))
}

/// Summary of a sample of times, seconds; every field `None` for an empty sample.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TimeStats {
    pub n: usize,
    pub mean: Option<f64>,
    pub sd: Option<f64>,
    pub median: Option<f64>,
    pub p10: Option<f64>,
    pub p90: Option<f64>,
    pub min: Option<f64>,
    pub max: Option<f64>,
}

impl TimeStats {
    /// Summarises `xs` (non-finite values are dropped).
    pub fn of(xs: impl IntoIterator<Item = f64>) -> TimeStats {
        let mut v: Vec<f64> = xs.into_iter().filter(|x| x.is_finite()).collect();
        v.sort_by(f64::total_cmp);
        let n = v.len();
        if n == 0 {
            return TimeStats::default();
        }
        let mean = v.iter().sum::<f64>() / n as f64;
        let sd = if n > 1 {
            (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
        } else {
            0.0
        };
        TimeStats {
            n,
            mean: Some(mean),
            sd: Some(sd),
            median: percentile_sorted(&v, 50.0),
            p10: percentile_sorted(&v, 10.0),
            p90: percentile_sorted(&v, 90.0),
            min: v.first().copied(),
            max: v.last().copied(),
        }
    }
}
