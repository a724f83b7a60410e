//! MD runs after the fact: the velocity profile v_x(y) averaged over blocks of strain and how
//! much of the gap it leaves nearly unsheared (shear localisation), and scans of
//! chi_m(gamma_dot): the plateau at low rates and the crossover rate gamma_dot_qs to it (the
//! paper's figure 10 and its discussion).

use crate::analysis::distribution::Estimate;
use crate::error::Result;
use crate::run::layout;
use crate::run::table::Table;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The velocity profile averaged over the sample rows of one strain interval.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BlockProfile {
    /// The interval [from, to) of cumulative strain that holds the rows' strains.
    pub from: f64,
    /// Its end.
    pub to: f64,
    /// Bin centres y, in d, bottom first.
    pub y: Vec<f64>,
    /// <v_x> per bin over the disc-steps of the interval, in d per time (NaN: no disc).
    #[serde(with = "crate::analysis::distribution::nullable_vec")]
    pub vx: Vec<f64>,
    /// Disc-steps per bin.
    pub samples: Vec<u64>,
}

/// Below this fraction of the mean shear rate a slab counts as nearly unsheared: a band that
/// carries all the shear leaves the rest of the gap at 0, a linear profile none, so any value
/// well between them separates the two; a half keeps slabs sheared at the mean rate clear of
/// it however the slopes of neighbouring bins scatter by tens of percent.
pub const SLOW_FRACTION: f64 = 0.5;

impl BlockProfile {
    /// The profile over [from, to) from the sums of v_x over each bin's disc-steps `sum` and
    /// their counts `samples`.
    fn of_sums(from: f64, to: f64, y: Vec<f64>, sum: &[f64], samples: Vec<u64>) -> BlockProfile {
        BlockProfile {
            from,
            to,
            y,
            vx: sum
                .iter()
                .zip(&samples)
                .map(|(s, &m)| if m > 0 { s / m as f64 } else { f64::NAN })
                .collect(),
            samples,
        }
    }

    /// The share of the profile's span [y_first, y_last] (bins with discs) whose local shear
    /// rate (v_(k+1) - v_k) / (y_(k+1) - y_k) between neighbouring bins is below `fraction`
    /// of the mean rate over the span, (v_last - v_first) / (y_last - y_first): 0 for a
    /// linear profile, 1 - w for a band of width w (as a share of the span) that carries all
    /// the shear. NaN for fewer than two bins with discs or no net shear across the span.
    pub fn slow_share(&self, fraction: f64) -> f64 {
        let p: Vec<(f64, f64)> = self
            .y
            .iter()
            .zip(&self.vx)
            .filter(|(_, v)| v.is_finite())
            .map(|(&y, &v)| (y, v))
            .collect();
        let (Some(first), Some(last)) = (p.first(), p.last()) else {
            return f64::NAN;
        };
        let span = last.0 - first.0;
        let mean = (last.1 - first.1) / span;
        if p.len() < 2 || !(mean > 0.0) {
            return f64::NAN;
        }
        // a fold from +0 (a float sum starts at -0, which prints as -0.00)
        let slow = p
            .windows(2)
            .filter(|w| (w[1].1 - w[0].1) / (w[1].0 - w[0].0) < fraction * mean)
            .fold(0.0, |s, w| s + (w[1].0 - w[0].0));
        slow / span
    }
}

/// A run's velocity profile in equal blocks of strain after its transient, as
/// `cargo xtask paper` keeps it (a few kB where profile.csv takes MB).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProfileBlocks {
    /// The blocks, in strain order.
    pub blocks: Vec<BlockProfile>,
}

impl ProfileBlocks {
    /// The rows (`strain`, `bin`, `y`, `vx`, `samples` of profile.csv) whose strain lies at or
    /// after `transient`, in `blocks` equal intervals up to the last row's strain (the last
    /// interval closed), each bin's <v_x> weighted by its disc-steps.
    pub fn of_rows(
        strain: &[f64],
        bin: &[usize],
        y: &[f64],
        vx: &[f64],
        samples: &[u64],
        transient: f64,
        blocks: usize,
    ) -> ProfileBlocks {
        let bins = bin.iter().max().map_or(0, |b| b + 1);
        // bin centres are fixed for a run: from any row
        let mut centres = vec![f64::NAN; bins];
        for (&b, &yb) in bin.iter().zip(y) {
            centres[b] = yb;
        }
        let end = strain.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let width = (end - transient) / blocks as f64;
        let mut out: Vec<(Vec<f64>, Vec<u64>)> = vec![(vec![0.0; bins], vec![0; bins]); blocks];
        for i in 0..strain.len() {
            if strain[i] < transient || samples[i] == 0 || !(width > 0.0) {
                continue;
            }
            let k = (((strain[i] - transient) / width) as usize).min(blocks - 1);
            out[k].0[bin[i]] += vx[i] * samples[i] as f64;
            out[k].1[bin[i]] += samples[i];
        }
        ProfileBlocks {
            blocks: out
                .into_iter()
                .enumerate()
                .map(|(k, (sum, n))| {
                    let from = transient + k as f64 * width;
                    BlockProfile::of_sums(from, from + width, centres.clone(), &sum, n)
                })
                .collect(),
        }
    }

    /// [`ProfileBlocks::of_rows`] of the MD run directory `dir`'s profile.csv.
    pub fn of_run(dir: &Path, transient: f64, blocks: usize) -> Result<ProfileBlocks> {
        let t = Table::read(&dir.join(layout::PROFILE))?;
        Ok(ProfileBlocks::of_rows(
            &t.column::<f64>("strain")?,
            &t.column::<usize>("bin")?,
            &t.column::<f64>("y")?,
            &t.column::<f64>("vx")?,
            &t.column::<u64>("samples")?,
            transient,
            blocks,
        ))
    }

    /// All blocks as one profile (disc-step weighted). Blocks must share their bins.
    pub fn whole(&self) -> Option<BlockProfile> {
        let first = self.blocks.first()?;
        let bins = first.vx.len();
        let (mut sum, mut n) = (vec![0.0; bins], vec![0u64; bins]);
        for b in &self.blocks {
            for k in 0..bins.min(b.vx.len()) {
                if b.samples[k] > 0 {
                    sum[k] += b.vx[k] * b.samples[k] as f64;
                    n[k] += b.samples[k];
                }
            }
        }
        Some(BlockProfile::of_sums(
            first.from,
            self.blocks.last()?.to,
            first.y.clone(),
            &sum,
            n,
        ))
    }
}

/// One point of a chi_m(gamma_dot) scan: the strain rate (1/time) and chi_m with its error.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RatePoint {
    /// gamma_dot.
    pub rate: f64,
    /// chi_m and its standard error.
    pub chi_m: Estimate,
}

/// The plateau of chi_m at low rates.
#[derive(Clone, Debug, PartialEq)]
pub struct Plateau {
    /// The error-weighted mean of its points, with the error of that mean.
    pub value: Estimate,
    /// The rates it averages, lowest first.
    pub rates: Vec<f64>,
}

/// Two estimates agree when they differ by less than twice their combined standard error.
pub fn agree(a: Estimate, b: Estimate) -> bool {
    (a.value - b.value).abs() < 2.0 * a.stderr.hypot(b.stderr)
}

fn weighted_mean(p: &[RatePoint]) -> Estimate {
    let w: Vec<f64> = p.iter().map(|x| x.chi_m.stderr.powi(-2)).collect();
    let s: f64 = w.iter().sum();
    let m = p
        .iter()
        .zip(&w)
        .map(|(x, w)| x.chi_m.value * w)
        .sum::<f64>()
        / s;
    Estimate::new(m, s.sqrt().recip())
}

/// The plateau of a scan: from the lowest rate up, each next point joins while it agrees
/// ([`agree`]) with the error-weighted mean of the points below it; the plateau is their
/// weighted mean. None unless the two lowest rates agree (chi_m still changes at the lowest
/// rates: no plateau reached), or when a point lacks a finite, positive error.
pub fn plateau(points: &[RatePoint]) -> Option<Plateau> {
    let mut p = points.to_vec();
    if p.iter()
        .any(|x| !(x.chi_m.stderr > 0.0 && x.chi_m.value.is_finite()))
    {
        return None;
    }
    p.sort_by(|a, b| a.rate.total_cmp(&b.rate));
    let mut k = 1;
    while k < p.len() && agree(p[k].chi_m, weighted_mean(&p[..k])) {
        k += 1;
    }
    (k >= 2).then(|| Plateau {
        value: weighted_mean(&p[..k]),
        rates: p[..k].iter().map(|x| x.rate).collect(),
    })
}

/// The crossover rate gamma_dot_qs: the rate above the plateau where chi_m first falls below
/// half the plateau value, interpolated linearly in (ln gamma_dot, ln chi_m) between the two
/// rates that bracket that fall. Its error propagates those of the plateau and of the two
/// points through the interpolation (derivatives in closed form; the lower point, when it is
/// the plateau's top one, shares the plateau's error: their covariance is sigma_P^2 / (P
/// chi) in logs, the weighted mean's). None when no two neighbouring rates above the plateau
/// bracket the half.
pub fn crossover_rate(points: &[RatePoint], plateau: &Plateau) -> Option<Estimate> {
    let mut p: Vec<RatePoint> = points.to_vec();
    p.sort_by(|a, b| a.rate.total_cmp(&b.rate));
    let top = plateau.rates.last()?;
    let start = p.iter().position(|x| x.rate == *top)?;
    let half = plateau.value.value / 2.0;
    let k =
        (start..p.len() - 1).find(|&k| p[k].chi_m.value >= half && p[k + 1].chi_m.value < half)?;
    let (a, b) = (p[k], p[k + 1]);
    let (x1, x2) = (a.rate.ln(), b.rate.ln());
    let (l1, l2, lh) = (a.chi_m.value.ln(), b.chi_m.value.ln(), half.ln());
    // ln r = x1 + (lh - l1) (x2 - x1) / (l2 - l1)
    let d = l2 - l1;
    let x = x1 + (lh - l1) * (x2 - x1) / d;
    // d ln r / d ln(chi): plateau (through lh), point 1 (l1), point 2 (l2)
    let dh = (x2 - x1) / d;
    let d1 = (x2 - x1) * (lh - l2) / (d * d);
    let d2 = -(x2 - x1) * (lh - l1) / (d * d);
    let rel = |e: Estimate| e.stderr / e.value;
    let shared = if plateau.rates.contains(&a.rate) {
        plateau.value.stderr.powi(2) / (plateau.value.value * a.chi_m.value)
    } else {
        0.0
    };
    let var = (dh * rel(plateau.value)).powi(2)
        + (d1 * rel(a.chi_m)).powi(2)
        + (d2 * rel(b.chi_m)).powi(2)
        + 2.0 * dh * d1 * shared;
    let r = x.exp();
    Some(Estimate::new(r, r * var.sqrt()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn profile(y: &[f64], vx: &[f64]) -> BlockProfile {
        BlockProfile {
            from: 0.0,
            to: 1.0,
            y: y.to_vec(),
            vx: vx.to_vec(),
            samples: vec![1; y.len()],
        }
    }

    #[test]
    fn a_linear_profile_has_no_slow_share_and_a_band_leaves_the_rest_of_the_gap() {
        let y: Vec<f64> = (0..24).map(|k| 1.1 + 2.2 * k as f64).collect();
        // affine shear at rate 1e-4, with an empty bin that is skipped
        let mut vx: Vec<f64> = y.iter().map(|y| 1e-4 * y).collect();
        let s = profile(&y, &vx).slow_share(SLOW_FRACTION);
        assert!(s == 0.0 && s.is_sign_positive(), "{s}");
        vx[5] = f64::NAN;
        assert_eq!(profile(&y, &vx).slow_share(SLOW_FRACTION), 0.0);
        // a band over bins 10..=13 carries all the shear: 3 of 23 gaps sheared, the rest
        // at rest, so the slow share is 20 / 23
        let band: Vec<f64> = (0..24)
            .map(|k: usize| 1e-3 * (k.clamp(10, 13) - 10) as f64)
            .collect();
        let s = profile(&y, &band).slow_share(SLOW_FRACTION);
        assert!((s - 20.0 / 23.0).abs() < 1e-12, "{s}");
        // no net shear, or one bin: undefined
        assert!(profile(&y, &[0.0; 24]).slow_share(0.5).is_nan());
        assert!(profile(&y[..1], &vx[..1]).slow_share(0.5).is_nan());
    }

    #[test]
    fn rows_fall_into_equal_strain_blocks_after_the_transient() {
        // two bins, rows at strains 0.0, 0.1 .. 1.0; after the transient 0.15 the blocks
        // [0.15, 0.575), [0.575, 1.0] (edges clear of the rows)
        let (mut strain, mut bin, mut y, mut vx, mut n) = (vec![], vec![], vec![], vec![], vec![]);
        for i in 0..=10 {
            let g = i as f64 / 10.0;
            for b in 0..2usize {
                strain.push(g);
                bin.push(b);
                y.push(b as f64);
                vx.push(g + b as f64); // v_x = strain + bin
                n.push(if b == 0 { 1u64 } else { 3 });
            }
        }
        let p = ProfileBlocks::of_rows(&strain, &bin, &y, &vx, &n, 0.15, 2);
        assert_eq!(p.blocks.len(), 2);
        // block 0 holds strains 0.2..0.5 (mean 0.35), block 1 0.6..1.0 (mean 0.8)
        let b = &p.blocks[0];
        assert!((b.vx[0] - 0.35).abs() < 1e-12 && (b.vx[1] - 1.35).abs() < 1e-12);
        assert_eq!(b.samples, [4, 12]);
        assert!((p.blocks[1].vx[0] - 0.8).abs() < 1e-12);
        assert_eq!(p.blocks[1].samples, [5, 15]);
        // the whole weights each block by its disc-steps: (4 x 0.35 + 5 x 0.8) / 9 = 0.6
        let w = p.whole().unwrap();
        assert!((w.vx[0] - 0.6).abs() < 1e-12 && (w.vx[1] - 1.6).abs() < 1e-12);
        assert_eq!((w.from, w.to, w.samples.clone()), (0.15, 1.0, vec![9, 27]));
        // an empty bin's NaN goes to JSON as null and comes back as NaN
        let mut q = p.clone();
        q.blocks[0].vx[1] = f64::NAN;
        let back: ProfileBlocks =
            serde_json::from_str(&serde_json::to_string(&q).unwrap()).unwrap();
        assert!(back.blocks[0].vx[1].is_nan() && back.blocks[0].vx[0] == q.blocks[0].vx[0]);
        assert_eq!(back.blocks[1], q.blocks[1]);
    }

    /// chi_m = c r0 / r above r0 and c below it, each point with a 2% error.
    fn scan(c: f64, r0: f64, rates: &[f64]) -> Vec<RatePoint> {
        rates
            .iter()
            .map(|&r| {
                let v = if r <= r0 { c } else { c * r0 / r };
                RatePoint {
                    rate: r,
                    chi_m: Estimate::new(v, 0.02 * v),
                }
            })
            .collect()
    }

    #[test]
    fn the_plateau_and_the_crossover_of_a_known_scan() {
        let rates = [1e-2, 3e-3, 1e-3, 3e-4, 1e-4, 3e-5, 1e-5];
        let s = scan(50.0, 1e-4, &rates);
        let p = plateau(&s).unwrap();
        // the three rates at or below 1e-4 sit on the plateau; 3e-4 is at a third of it
        assert_eq!(p.rates, [1e-5, 3e-5, 1e-4]);
        assert!((p.value.value - 50.0).abs() < 1e-12);
        // three points of error 1: the mean's error is 1 / sqrt(3)
        assert!((p.value.stderr - 1.0 / 3f64.sqrt()).abs() < 1e-12);
        // chi = c r0 / r crosses c / 2 at r = 2 r0; 1e-4 (= c) and 3e-4 (= c / 3) bracket it
        // and the log-log line through them is the law itself
        let q = crossover_rate(&s, &p).unwrap();
        assert!((q.value / 2e-4 - 1.0).abs() < 1e-12, "{}", q.value);
        // its error, by finite differences over the independent inputs: every point's chi_m
        // moved by its relative error (the plateau, a mean of three of them, moves with
        // them; 1e-4 is both the plateau's top point and the interpolation's lower one)
        let ln_r = |s: &[RatePoint]| crossover_rate(s, &plateau(s).unwrap()).unwrap().value.ln();
        let h = 1e-6;
        let mut var = 0.0;
        for i in 0..s.len() {
            let moved = |f: f64| {
                let mut m = s.clone();
                m[i].chi_m.value *= f;
                ln_r(&m)
            };
            let slope = (moved(1.0 + h) - moved(1.0 - h)) / ((1.0 + h) / (1.0 - h)).ln();
            var += (slope * s[i].chi_m.stderr / s[i].chi_m.value).powi(2);
        }
        let want = var.sqrt();
        assert!(
            (q.stderr / q.value / want - 1.0).abs() < 1e-6,
            "{} vs {want}",
            q.stderr / q.value
        );
        // still rising at the lowest rates: no plateau
        assert!(plateau(&scan(50.0, 1e-6, &rates)).is_none());
        // never below half: no crossover in the scan
        let flat = scan(50.0, 1e-1, &rates);
        assert!(crossover_rate(&flat, &plateau(&flat).unwrap()).is_none());
        // a point without an error: no plateau can be judged
        let mut s = s;
        s[0].chi_m.stderr = f64::NAN;
        assert!(plateau(&s).is_none());
    }
}
