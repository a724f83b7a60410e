//! Histograms (probability densities) and the moments of a sample with blocked errors.

use crate::analysis::stats::{blocked_mean, BlockedMean};
use crate::column;
use crate::error::Result;
use crate::run::table::{Schema, Table, Value};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// How the bins of a [`Histogram`] are spaced.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Binning {
    /// Equal widths between the smallest and the largest sample.
    Linear,
    /// Equal widths in log x (positive samples only), for the log-log plots of the paper.
    Log,
}

/// An estimate of a probability density P(x): counts in bins, normalized so that
/// sum density * width = 1 over the samples inside the range.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Histogram {
    /// Bin edges, ascending (bins + 1 values), in the sample's unit.
    pub edges: Vec<f64>,
    /// Samples in each bin.
    pub counts: Vec<u64>,
    /// counts / (n * width): the density, in 1 / (the sample's unit).
    pub density: Vec<f64>,
}

impl Histogram {
    /// Bins `x` into `bins` bins spaced by `binning` over [min, max] of the (finite; for
    /// `Log`, positive) samples. Empty input gives an empty histogram.
    pub fn new(x: &[f64], bins: usize, binning: Binning) -> Histogram {
        let keep: Vec<f64> = x
            .iter()
            .copied()
            .filter(|v| v.is_finite() && (binning == Binning::Linear || *v > 0.0))
            .collect();
        if keep.is_empty() || bins == 0 {
            return Histogram {
                edges: Vec::new(),
                counts: Vec::new(),
                density: Vec::new(),
            };
        }
        let lo = keep.iter().copied().fold(f64::INFINITY, f64::min);
        let mut hi = keep.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if hi <= lo {
            hi = lo + lo.abs().max(1e-300);
        }
        let mut edges: Vec<f64> = match binning {
            Binning::Linear => (0..=bins)
                .map(|k| lo + (hi - lo) * k as f64 / bins as f64)
                .collect(),
            Binning::Log => {
                let (a, b) = (lo.ln(), hi.ln());
                (0..=bins)
                    .map(|k| (a + (b - a) * k as f64 / bins as f64).exp())
                    .collect()
            }
        };
        // exp(ln x) need not give x back: pin the ends so the extreme samples count
        edges[0] = lo;
        edges[bins] = hi;
        Histogram::with_edges(&keep, edges)
    }

    /// Linear bins between the `q` and `1 - q` quantiles of `x`: for distributions with far
    /// tails (the slopes g, whose soft steps before an instability reach far below g_avg),
    /// so the core is resolved; the tails stay in the normalization, not in the bins.
    pub fn core(x: &[f64], bins: usize, q: f64) -> Histogram {
        let mut s: Vec<f64> = x.iter().copied().filter(|v| v.is_finite()).collect();
        if s.len() < 2 || bins == 0 {
            return Histogram::new(x, bins, Binning::Linear);
        }
        s.sort_by(f64::total_cmp);
        let at = |f: f64| s[((s.len() - 1) as f64 * f).round() as usize];
        let (lo, hi) = (at(q), at(1.0 - q));
        if !(hi > lo) {
            return Histogram::new(x, bins, Binning::Linear);
        }
        let edges = (0..=bins)
            .map(|k| lo + (hi - lo) * k as f64 / bins as f64)
            .collect();
        Histogram::with_edges(x, edges)
    }

    /// Bins `x` into the given ascending `edges`; samples outside them are left out of the
    /// counts but not of the normalization (so a cut-off tail lowers the density honestly).
    pub fn with_edges(x: &[f64], edges: Vec<f64>) -> Histogram {
        let bins = edges.len().saturating_sub(1);
        let mut counts = vec![0u64; bins];
        let n = x.iter().filter(|v| v.is_finite()).count();
        for &v in x {
            if bins == 0 || !v.is_finite() || v < edges[0] || v > edges[bins] {
                continue;
            }
            // first edge above v, minus one; the last edge is inclusive
            let k = edges
                .partition_point(|&e| e <= v)
                .saturating_sub(1)
                .min(bins - 1);
            counts[k] += 1;
        }
        let density = (0..bins)
            .map(|k| counts[k] as f64 / (n.max(1) as f64 * (edges[k + 1] - edges[k])))
            .collect();
        Histogram {
            edges,
            counts,
            density,
        }
    }

    /// Bin centres: arithmetic for linear bins, geometric when all edges are positive and
    /// the ratio of consecutive widths is constant (log bins).
    pub fn centers(&self) -> Vec<f64> {
        let log = self.edges.len() > 2
            && self.edges[0] > 0.0
            && ((self.edges[2] - self.edges[1]) / (self.edges[1] - self.edges[0]) - 1.0).abs()
                > 1e-9;
        self.edges
            .windows(2)
            .map(|w| {
                if log {
                    (w[0] * w[1]).sqrt()
                } else {
                    0.5 * (w[0] + w[1])
                }
            })
            .collect()
    }

    /// The table `lo,hi,center,count,density`, one row per bin ([`HISTOGRAM`]).
    pub fn to_csv(&self) -> String {
        let rows: Vec<HistogramBin> = self
            .centers()
            .iter()
            .enumerate()
            .map(|(k, &center)| HistogramBin {
                lo: self.edges[k],
                hi: self.edges[k + 1],
                center,
                count: self.counts[k],
                density: self.density[k],
            })
            .collect();
        HISTOGRAM.text(&rows)
    }

    /// Reads a table written by [`Histogram::to_csv`].
    pub fn from_csv(path: &Path, text: &str) -> Result<Histogram> {
        let t = Table::parse(path, text)?;
        let lo: Vec<f64> = t.column("lo")?;
        let mut edges: Vec<f64> = lo.first().copied().into_iter().collect();
        edges.extend(t.column::<f64>("hi")?);
        Ok(Histogram {
            edges,
            counts: t.column("count")?,
            density: t.column("density")?,
        })
    }
}

/// One bin of a histogram table.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HistogramBin {
    /// Lower edge.
    pub lo: f64,
    /// Upper edge.
    pub hi: f64,
    /// Centre.
    pub center: f64,
    /// Samples in the bin.
    pub count: u64,
    /// Probability density count / (total width).
    pub density: f64,
}

/// The column list of a histogram table (`hist_<name>.csv` of `jamflow analyze`).
pub static HISTOGRAM: Schema<HistogramBin> = Schema {
    columns: &[
        column!("lo", |b| Value::Real(b.lo)),
        column!("hi", |b| Value::Real(b.hi)),
        column!("center", |b| Value::Real(b.center)),
        column!("count", |b| Value::Int(b.count)),
        column!("density", |b| Value::Real(b.density)),
    ],
};

/// Mean and width of a (possibly correlated, ordered) sample, each with a blocked standard
/// error.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Moments {
    /// Number of samples.
    pub n: usize,
    /// The mean `<x>` with its Flyvbjerg-Petersen error.
    pub mean: Estimate,
    /// The variance `<(x - <x>)^2>`, its error blocked like the mean's (the series of squared
    /// deviations is as correlated as the series itself).
    pub variance: Estimate,
    /// The width sqrt(variance) (the paper's Delta g, Delta z), error propagated from the
    /// variance's: se_std = se_var / (2 std).
    pub std: Estimate,
}

/// The Gaussian core of a sample: its centre (the median) and width Delta = IQR / 1.349 (the
/// interquartile range of a Gaussian of standard deviation s is 1.349 s), the paper's Delta g:
/// the scale that superimposes the cores of P(g), blind to the far tail of soft steps that
/// inflates the standard deviation.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Core {
    /// Samples.
    pub n: usize,
    /// The median, in the sample's unit; its error from the batches.
    pub centre: Estimate,
    /// IQR / 1.349, in the sample's unit; its error from the batches.
    pub width: Estimate,
}

/// Batches of [`Core`]'s errors: the series is cut into this many contiguous pieces, and the
/// error of a statistic is the spread of its per-batch values / sqrt(batches).
pub const CORE_BATCHES: usize = 8;

/// The q-quantile of sorted `s` (linear interpolation between order statistics).
pub fn quantile_sorted(s: &[f64], q: f64) -> f64 {
    if s.is_empty() {
        return f64::NAN;
    }
    let h = (s.len() - 1) as f64 * q.clamp(0.0, 1.0);
    let (lo, f) = (h.floor() as usize, h - h.floor());
    if lo + 1 < s.len() {
        s[lo] + f * (s[lo + 1] - s[lo])
    } else {
        s[lo]
    }
}

impl Core {
    /// The core of the ordered series `x` (non-finite samples dropped). Errors: batch means
    /// over [`CORE_BATCHES`] contiguous batches, marked unconverged when a batch is shorter
    /// than twice the block at which the blocked error of the mean of `x` levelled off (or
    /// that never levelled off): then the batches are correlated and the error a lower bound.
    pub fn of(x: &[f64]) -> Core {
        let x: Vec<f64> = x.iter().copied().filter(|v| v.is_finite()).collect();
        let stat = |v: &[f64]| {
            let mut s = v.to_vec();
            s.sort_by(f64::total_cmp);
            let m = quantile_sorted(&s, 0.5);
            let w = (quantile_sorted(&s, 0.75) - quantile_sorted(&s, 0.25)) / 1.349;
            (m, w)
        };
        let (m, w) = stat(&x);
        let len = x.len() / CORE_BATCHES;
        let nan = Estimate::new(f64::NAN, f64::NAN);
        if len < 4 {
            return Core {
                n: x.len(),
                centre: Estimate { value: m, ..nan },
                width: Estimate { value: w, ..nan },
            };
        }
        let per: Vec<(f64, f64)> = x.chunks_exact(len).take(CORE_BATCHES).map(stat).collect();
        let b = CORE_BATCHES as f64;
        let se = |f: &dyn Fn(&(f64, f64)) -> f64| {
            let mu = per.iter().map(f).sum::<f64>() / b;
            (per.iter().map(|p| (f(p) - mu).powi(2)).sum::<f64>() / (b - 1.0) / b).sqrt()
        };
        let blocked = blocked_mean(&x);
        let converged = blocked.converged && len >= 2 * blocked.block;
        let est = |value, stderr| Estimate {
            value,
            stderr,
            block: Some(len),
            converged,
        };
        Core {
            n: x.len(),
            centre: est(m, se(&|p| p.0)),
            width: est(w, se(&|p| p.1)),
        }
    }
}

/// Serde for an f64 that may be NaN: JSON has no NaN, so it is written as null and read
/// back from null (`#[serde(with = "nullable")]`).
pub mod nullable {
    use serde::{Deserialize, Deserializer, Serializer};

    /// Writes NaN and infinities as null.
    pub fn serialize<S: Serializer>(x: &f64, s: S) -> Result<S::Ok, S::Error> {
        if x.is_finite() {
            s.serialize_f64(*x)
        } else {
            s.serialize_none()
        }
    }

    /// Reads null as NaN.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }
}

/// Serde for a list of f64 that may hold NaN, each written as null ([`nullable`]).
pub mod nullable_vec {
    use serde::{Deserialize, Deserializer, Serializer};

    /// Writes NaN and infinities as null.
    pub fn serialize<S: Serializer>(x: &[f64], s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(x.iter().map(|v| v.is_finite().then_some(*v)))
    }

    /// Reads null as NaN.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
        Ok(Vec::<Option<f64>>::deserialize(d)?
            .into_iter()
            .map(|v| v.unwrap_or(f64::NAN))
            .collect())
    }
}

/// A number with its standard error.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    /// The value (null in JSON when undefined, e.g. the mean of no samples).
    #[serde(with = "nullable")]
    pub value: f64,
    /// Its standard error (null in JSON when it cannot be estimated).
    #[serde(with = "nullable")]
    pub stderr: f64,
    /// Block size (samples) of the Flyvbjerg-Petersen error, when blocked.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub block: Option<usize>,
    /// False when the blocked error had not reached its plateau (the series is too short for
    /// its correlation time, so `stderr` is a lower bound).
    #[serde(default = "yes")]
    pub converged: bool,
}

fn yes() -> bool {
    true
}

impl Estimate {
    /// A value with an error that is not blocked.
    pub fn new(value: f64, stderr: f64) -> Estimate {
        Estimate {
            value,
            stderr,
            block: None,
            converged: true,
        }
    }

    /// From a blocked mean.
    pub fn blocked(b: BlockedMean) -> Estimate {
        Estimate {
            value: b.mean,
            stderr: b.stderr,
            block: Some(b.block),
            converged: b.converged,
        }
    }

    /// a / b with the errors combined as if independent: for two means of one sample (the
    /// usual case here) they correlate positively, so this overstates the error.
    pub fn ratio(self, b: Estimate) -> Estimate {
        let r = self.value / b.value;
        let e =
            r.abs() * ((self.stderr / self.value).powi(2) + (b.stderr / b.value).powi(2)).sqrt();
        Estimate {
            value: r,
            stderr: e,
            block: None,
            converged: self.converged && b.converged,
        }
    }
}

impl Moments {
    /// Moments of the ordered series `x`. Fewer than 2 samples give NaN errors.
    pub fn of(x: &[f64]) -> Moments {
        let n = x.len();
        if n == 0 {
            let nan = Estimate::new(f64::NAN, f64::NAN);
            return Moments {
                n,
                mean: nan,
                variance: nan,
                std: nan,
            };
        }
        let mean = blocked_mean(x);
        let dev: Vec<f64> = x.iter().map(|v| (v - mean.mean).powi(2)).collect();
        let mut var = blocked_mean(&dev);
        // unbiased variance, so a sample of two has its textbook spread
        if n > 1 {
            let c = n as f64 / (n - 1) as f64;
            var.mean *= c;
            var.stderr *= c;
        }
        let sd = var.mean.sqrt();
        Moments {
            n,
            mean: Estimate::blocked(mean),
            variance: Estimate::blocked(var),
            std: Estimate {
                value: sd,
                stderr: var.stderr / (2.0 * sd),
                block: Some(var.block),
                converged: var.converged,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_histogram_integrates_to_one_and_counts_every_sample() {
        let x: Vec<f64> = (0..1000).map(|k| (k as f64 * 0.37).sin()).collect();
        for b in [Binning::Linear, Binning::Log] {
            let h = Histogram::new(&x, 17, b);
            let kept = x
                .iter()
                .filter(|v| b == Binning::Linear || **v > 0.0)
                .count();
            assert_eq!(h.counts.iter().sum::<u64>() as usize, kept);
            let area: f64 = (0..17)
                .map(|k| h.density[k] * (h.edges[k + 1] - h.edges[k]))
                .sum();
            assert!((area - 1.0).abs() < 1e-12, "{area}");
            let back = Histogram::from_csv(Path::new("h.csv"), &h.to_csv()).unwrap();
            assert_eq!(back, h);
        }
    }

    #[test]
    fn the_core_width_is_the_gaussian_sigma_whatever_the_tail() {
        // exact Gaussian quartiles: IQR / 1.349 of N(m, s) is s (to the 1.349 rounding of
        // 2 * 0.674490 = 1.348980)
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let (m, s) = (0.3, 0.02);
        let mut x: Vec<f64> = (0..40_000)
            .map(|_| {
                let (u, v): (f64, f64) = (rng.random(), rng.random());
                m + s * (-2.0 * (1.0 - u).ln()).sqrt() * (std::f64::consts::TAU * v).cos()
            })
            .collect();
        let c = Core::of(&x);
        assert!((c.width.value / s - 1.0).abs() < 0.02, "{:?}", c.width);
        assert!((c.centre.value - m).abs() < 3e-4, "{:?}", c.centre);
        // independent samples: the batch error matches the asymptotic 1.166 s / sqrt(n) of the
        // IQR estimator within its own 1/sqrt(2 (8 - 1)) noise
        let want = 1.166 * s / (x.len() as f64).sqrt();
        assert!(
            (c.width.stderr / want - 1.0).abs() < 0.6,
            "{} vs {want}",
            c.width.stderr
        );
        assert!(c.width.converged);
        // a 5% tail far below (the soft steps before events) leaves the core width alone but
        // triples the standard deviation
        for k in 0..x.len() / 20 {
            x[20 * k] = m - 1.0 - (k % 7) as f64 * 0.1;
        }
        let c = Core::of(&x);
        assert!((c.width.value / s - 1.0).abs() < 0.1, "{:?}", c.width);
        assert!(Moments::of(&x).std.value > 10.0 * s);
        assert_eq!(quantile_sorted(&[1.0, 2.0, 3.0, 4.0], 0.5), 2.5);
    }

    #[test]
    fn moments_of_a_known_sample() {
        // 1..=100: mean 50.5, unbiased variance 100 * 101 / 12 = 841.666...
        let x: Vec<f64> = (1..=100).map(f64::from).collect();
        let m = Moments::of(&x);
        assert!((m.mean.value - 50.5).abs() < 1e-12);
        assert!((m.variance.value - 841.0 - 2.0 / 3.0).abs() < 1e-9);
        assert!((m.std.value - (841.0f64 + 2.0 / 3.0).sqrt()).abs() < 1e-9);
    }
}
