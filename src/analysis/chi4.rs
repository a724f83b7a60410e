//! chi4 of run directories after the fact (`jamflow chi4`): streamed from a run's snapshots,
//! or taken from its in-run sums, and averaged over runs. The estimator itself is
//! [`crate::observables::chi4`]; the files are [`crate::run::chi4`].

use crate::error::{Error, Result};
use crate::observables::chi4::{Chi4Accumulator, Chi4Params, Chi4Result, Chi4Source};
use crate::run::chi4::{
    self as chi4_files, box_length_of_run, dgamma_avg_of_run, md_spec_of_run, read_snapshot_index,
};
use crate::run::layout;
use crate::run::spec::AqsSpec;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The offline path: streams the snapshots of run directory `dir` through a fresh
/// accumulator, one file at a time (memory: the ring of W frames). The frame spacing in
/// strain is the mean over the index.
pub fn stream_run(dir: &Path, params: &Chi4Params) -> Result<Chi4Accumulator> {
    let index = read_snapshot_index(dir)?;
    let path = dir.join(layout::SNAPSHOT_INDEX);
    if index.len() < 2 {
        return Err(Error::Parse {
            path,
            line: 1,
            msg: format!(
                "{} snapshot(s): chi4 needs at least two (write them with --snapshot-every)",
                index.len()
            ),
        });
    }
    let span = index[index.len() - 1].1 - index[0].1;
    // strains are sums of float steps: round the mean spacing to 10 significant digits so
    // that it equals the step the run was given (1e-4, not 9.99999999999996e-5), and the
    // window grid and run merging agree with the in-run path
    let frame_dgamma = round_significant(span / (index.len() - 1) as f64, 10);
    let mut acc: Option<Chi4Accumulator> = None;
    for (step, strain, file) in &index {
        let y = crate::io::npy::read_y(file)?;
        let acc = match &mut acc {
            Some(a) => a,
            None => acc.insert(Chi4Accumulator::new(y.len(), params, frame_dgamma)?),
        };
        acc.push(*step, *strain, &y)?;
    }
    Ok(acc.expect("at least two frames"))
}

fn round_significant(x: f64, digits: i32) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    format!("{:.*e}", (digits - 1) as usize, x)
        .parse()
        .unwrap_or(x)
}

/// Where `jamflow chi4` takes a run's sums from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum Chi4Input {
    /// The run's in-run `chi4.json` if it has one, else its snapshots.
    #[default]
    Auto,
    /// Stream `snapshots/` (windows are multiples of the snapshot spacing).
    Snapshots,
    /// The sums the run accumulated (`[chi4] enabled = true`); its grids and transient hold.
    InRun,
}

/// Options of the chi4 analysis of run directories.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Chi4Options {
    /// Grids and transient for the snapshot path (`enabled` is ignored).
    pub params: Chi4Params,
    /// Whether the user set the transient (an in-run result with another one is refused).
    pub transient_set: bool,
    /// Where the sums come from.
    pub input: Chi4Input,
    /// dgamma_avg to use instead of the one computed from each run's tables.
    pub dgamma_avg: Option<f64>,
    /// L (in d) to use instead of the one read from each run's `initial.data`.
    pub box_length: Option<f64>,
}

/// chi4 of one run directory (see [`Chi4Input`] for where its sums come from).
pub fn analyze_run(dir: &Path, opts: &Chi4Options) -> Result<Chi4Result> {
    let json = dir.join(layout::CHI4_JSON);
    let in_run = match opts.input {
        Chi4Input::Snapshots => None,
        Chi4Input::Auto => json
            .exists()
            .then(|| chi4_files::read(&json))
            .transpose()?
            .filter(|r| r.sums.source == Chi4Source::InRun),
        Chi4Input::InRun => {
            if !json.exists() {
                return Err(Error::invalid(
                    "source",
                    "in-run",
                    &format!(
                        "{} does not exist: the run had no [chi4] section",
                        json.display()
                    ),
                ));
            }
            let r = chi4_files::read(&json)?;
            if r.sums.source != Chi4Source::InRun {
                return Err(Error::invalid(
                    "source",
                    "in-run",
                    &format!(
                        "{} was computed from snapshots, not during the run",
                        json.display()
                    ),
                ));
            }
            Some(r)
        }
    };
    let mut sums = match in_run {
        Some(r) => {
            if opts.transient_set && r.sums.transient != opts.params.transient {
                return Err(Error::invalid(
                    "transient",
                    opts.params.transient,
                    &format!(
                        "the in-run sums of {} start at strain {}; drop --transient or use --source snapshots",
                        dir.display(),
                        r.sums.transient
                    ),
                ));
            }
            r.sums
        }
        None => {
            let acc = stream_run(dir, &opts.params)?;
            acc.result(Chi4Source::Snapshots, vec![], None, None).sums
        }
    };
    sums.runs = vec![dir.to_path_buf()];
    sums.box_length = match opts.box_length {
        Some(l) => Some(l),
        None => box_length_of_run(dir)?.or(sums.box_length),
    };
    sums.dgamma_avg = match opts.dgamma_avg {
        Some(d) => Some(d),
        None => dgamma_avg_of_run(dir, sums.transient)?,
    };
    Ok(Chi4Result::from_sums(sums))
}

/// A legend label for a run directory: `φ = 0.9` (its phi) from its `run.toml` when it has one,
/// `MD γ̇ = 1e-3, φ = 0.9` for an MD run, else the directory's name.
pub fn run_label(dir: &Path) -> String {
    let name = dir
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| dir.display().to_string());
    if let Some(md) = md_spec_of_run(dir) {
        return format!("MD γ̇ = {:e}, φ = {}", md.md.strain_rate, md.system.phi);
    }
    match AqsSpec::read(&dir.join(layout::SPEC)) {
        Ok(s) if s.config.is_none() => format!("φ = {}", s.system.phi),
        _ => name,
    }
}

/// chi4 averaged over several run directories of one N (their sums added).
pub fn analyze_runs(dirs: &[PathBuf], opts: &Chi4Options) -> Result<Chi4Result> {
    let rs = dirs
        .iter()
        .map(|d| analyze_run(d, opts))
        .collect::<Result<Vec<_>>>()?;
    Chi4Result::merge(&rs)
}

/// chi_m = max over gamma of chi4(gamma, a) with its standard error by the delete-one-block
/// jackknife. `cumulative` are chi4 results of one run on one window grid whose window
/// origins start at increasing strains t_0 < t_1 < ... < t_(B-1) (`jamflow chi4 --transient
/// t_k`; any order, sorted here by transient). Block k, the windows whose origin lies in
/// `[t_k, t_(k+1))`, then has the sums `cumulative[k] - cumulative[k+1]` (the last block
/// `cumulative[B-1]`). With theta_k the chi_m of the sums of all blocks but k, the error is
/// sqrt((B - 1) / B sum_k (theta_k - mean theta)^2); the value is chi_m of all blocks
/// (`cumulative[0]`). The blocks count as independent when each is much longer in strain than
/// gamma_m and than the strain over which Q decorrelates. None with fewer than two blocks or a
/// replicate without a finite peak; an error when the results do not share N, a and windows.
pub fn chi_m_jackknife(
    cumulative: &[Chi4Result],
    a: f64,
) -> Result<Option<crate::analysis::distribution::Estimate>> {
    use crate::observables::chi4::chi4_from_sums;
    let mut runs: Vec<&Chi4Result> = cumulative.iter().collect();
    runs.sort_by(|x, y| x.sums.transient.total_cmp(&y.sums.transient));
    let Some(first) = runs.first() else {
        return Ok(None);
    };
    if let Some(w) = runs
        .windows(2)
        .find(|w| w[0].sums.transient == w[1].sums.transient)
    {
        // two results from one strain would make an empty block that still counts in B
        return Err(Error::invalid(
            "chi4 blocks",
            format!("transient {}", w[0].sums.transient),
            "two blocks of one jackknife start at the same strain",
        ));
    }
    let (n, lags): (usize, Vec<usize>) = (
        first.sums.n,
        first.sums.windows.iter().map(|w| w.lag).collect(),
    );
    // per origin-from: per window (samples, sum gamma, sum Q, sum Q^2) at a
    let mut at_a: Vec<Vec<[f64; 4]>> = Vec::new();
    for r in &runs {
        let k = r.nearest_a(a);
        let same = r.sums.n == n
            && r.sums
                .windows
                .iter()
                .map(|w| w.lag)
                .eq(lags.iter().copied())
            && (r.sums.a[k] / first.sums.a[first.nearest_a(a)] - 1.0).abs() < 1e-12;
        if !same {
            return Err(Error::invalid(
                "chi4 blocks",
                format!("transient {}", r.sums.transient),
                "the blocks of one jackknife need one N, a and window grid",
            ));
        }
        at_a.push(
            r.sums
                .windows
                .iter()
                .map(|w| [w.samples as f64, w.sum_gamma, w.sum_q[k], w.sum_q2[k]])
                .collect(),
        );
    }
    let b = at_a.len();
    if b < 2 {
        return Ok(None);
    }
    // the peak over windows of sums `s` (windows without samples skipped)
    let chi_m = |s: &[[f64; 4]]| -> f64 {
        s.iter()
            .filter(|w| w[0] > 0.5)
            .map(|w| chi4_from_sums(n, w[0].round() as u64, w[2], w[3]))
            .filter(|c| c.is_finite())
            .fold(f64::NAN, f64::max)
    };
    let total = &at_a[0];
    let mut theta = Vec::with_capacity(b);
    for k in 0..b {
        let rest: Vec<[f64; 4]> = (0..lags.len())
            .map(|w| {
                let next = at_a.get(k + 1).map_or([0.0; 4], |c| c[w]);
                std::array::from_fn(|j| total[w][j] - (at_a[k][w][j] - next[j]))
            })
            .collect();
        let t = chi_m(&rest);
        if !t.is_finite() {
            return Ok(None);
        }
        theta.push(t);
    }
    let mean = theta.iter().sum::<f64>() / b as f64;
    let var = theta.iter().map(|t| (t - mean).powi(2)).sum::<f64>() * (b - 1) as f64 / b as f64;
    Ok(Some(crate::analysis::distribution::Estimate::new(
        chi_m(total),
        var.sqrt(),
    )))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observables::chi4::Chi4Params;
    use rand::{RngExt, SeedableRng};

    /// `blocks` cumulative results of one stream of `frames` frames (t = 0, 1, ...) in which all
    /// `n` discs move by 1 together with probability p per frame: the window of one frame has
    /// Q = 0 or 1 (a = 0.01), so chi4 = N var(Q) = N p (1 - p) in expectation.
    fn bernoulli_blocks(n: usize, frames: u64, p: f64, blocks: u64, seed: u64) -> Vec<Chi4Result> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let moves: Vec<bool> = (0..frames).map(|_| rng.random_bool(p)).collect();
        blocks_of(n, &moves, blocks)
    }

    /// Cumulative chi4 results of `blocks` equal blocks of a run in which every disc moves by
    /// 1 (far beyond a = 0.01) on frame t + 1 where `moves[t]`, and stays put otherwise.
    fn blocks_of(n: usize, moves: &[bool], blocks: u64) -> Vec<Chi4Result> {
        let frames = moves.len() as u64;
        let params = Chi4Params {
            a_min: 0.01,
            a_max: 0.01,
            na: 1,
            gamma_min: 1.0,
            gamma_max: 1.0,
            ngamma: 1,
            ..Default::default()
        };
        (0..blocks)
            .map(|k| {
                let transient = (k * frames / blocks) as f64;
                let mut acc = Chi4Accumulator::new(
                    n,
                    &Chi4Params {
                        transient,
                        ..params
                    },
                    1.0,
                )
                .unwrap();
                let mut y = vec![0.0; n];
                for t in 0..=frames {
                    if t > 0 && moves[t as usize - 1] {
                        y.iter_mut().for_each(|v| *v += 1.0);
                    }
                    acc.push(t, t as f64, &y).unwrap();
                }
                acc.result(Chi4Source::Snapshots, vec![], None, None)
            })
            .collect()
    }

    #[test]
    fn the_jackknife_error_of_chi_m_is_that_of_a_sample_variance() {
        // Q is Bernoulli(p): chi4 = N s^2 with s^2 the sample variance of m = 4000 windows,
        // whose standard error is sqrt((mu4 - sigma^4) / m), mu4 = p(1-p)(1 - 3p + 3p^2).
        // 40 blocks: the jackknife error itself scatters by ~1 / sqrt(2 x 39) = 11%, so a
        // 35% band is three of its standard deviations.
        let (n, m, p) = (100, 4000, 0.3);
        let cum = bernoulli_blocks(n, m, p, 40, 11);
        let e = chi_m_jackknife(&cum, 0.01).unwrap().unwrap();
        let s2 = p * (1.0 - p);
        let mu4 = s2 * (1.0 - 3.0 * p + 3.0 * p * p);
        let want = n as f64 * ((mu4 - s2 * s2) / m as f64).sqrt();
        assert!(
            (e.stderr / want - 1.0).abs() < 0.35,
            "jackknife {} vs {want}",
            e.stderr
        );
        // the value is chi_m of the whole stream, and within 4 errors of N p (1 - p)
        assert_eq!(Some(e.value), cum[0].chi_m_at_a(0.01).map(|c| c.1));
        assert!((e.value - n as f64 * s2).abs() < 4.0 * want, "{}", e.value);
        // the order of the results does not matter; one block has no jackknife
        let mut rev = cum.clone();
        rev.reverse();
        assert_eq!(chi_m_jackknife(&rev, 0.01).unwrap(), Some(e));
        assert_eq!(chi_m_jackknife(&cum[..1], 0.01).unwrap(), None);
    }

    #[test]
    fn identical_blocks_have_no_jackknife_error_and_mixed_grids_are_refused() {
        // one frame in five moves, in the same phase in each 50-frame block: every block has
        // Q = 1 in 40 of its 50 windows, so every delete-one replicate has the chi_m of the
        // whole run and the jackknife error is zero, while chi_m = N var(Q) = 50 x 0.16 = 8
        // (up to the estimator's m / (m - 1) = 400 / 399)
        let moves: Vec<bool> = (0..400).map(|t| t % 5 == 4).collect();
        let cum = blocks_of(50, &moves, 8);
        let e = chi_m_jackknife(&cum, 0.01).unwrap().unwrap();
        assert!((e.value - 8.0).abs() < 8.0 * 0.01, "chi_m {}", e.value);
        assert!(e.stderr <= 1e-12 * e.value, "stderr {}", e.stderr);
        let other = bernoulli_blocks(60, 400, 0.5, 2, 1);
        let mixed = [cum[0].clone(), other[1].clone()];
        assert!(chi_m_jackknife(&mixed, 0.01).is_err());
        // one block twice: refused, not an empty block that shrinks the error
        let twice = [cum[0].clone(), cum[1].clone(), cum[1].clone()];
        assert!(chi_m_jackknife(&twice, 0.01).is_err());
    }
}
