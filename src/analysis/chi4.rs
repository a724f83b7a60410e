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
