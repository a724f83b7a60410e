//! `jamflow chi4`: chi4(a, gamma) of run directories (paper Eqs. 6-7).

use super::help;
use anyhow::Context;
use clap::Args;
use std::path::PathBuf;

fn d() -> jamflow::observables::chi4::Chi4Params {
    jamflow::observables::chi4::Chi4Params::default()
}

#[derive(Args)]
#[command(allow_negative_numbers = true, after_help = help::examples(&[
    ("jamflow chi4 runs/aqs_N900_phi0.86_seed1", "from the run's snapshots"),
    ("jamflow chi4 runs/a runs/b --out chi4_ab --plot", "two runs averaged, figures 7-8"),
    ("jamflow chi4 runs/md_x --transient 0.2 --gamma-max 0.1", "an MD run after its start-up"),
]))]
pub struct Chi4Args {
    /// Run directories (snapshots/ with unwrapped positions, or an in-run chi4.json).
    #[arg(required = true)]
    pub runs: Vec<PathBuf>,
    /// Write one result averaged over all runs into this directory (default: one result
    /// per run, into each run directory).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Where the sums come from.
    #[arg(long, value_enum, default_value_t = jamflow::analysis::chi4::Chi4Input::Auto)]
    pub source: jamflow::analysis::chi4::Chi4Input,
    #[arg(long, allow_hyphen_values = true, help = help::opt("Skip window origins below this cumulative strain", "strain", ">= 0", d().transient))]
    pub transient: Option<f64>,
    #[arg(long, allow_hyphen_values = true, help = help::opt("Smallest probing length a", "d", "> 0", d().a_min))]
    pub a_min: Option<f64>,
    #[arg(long, allow_hyphen_values = true, help = help::opt("Largest probing length a", "d", ">= a_min", d().a_max))]
    pub a_max: Option<f64>,
    #[arg(long, help = help::opt("Number of log-spaced a", "lengths", "1..=1000", d().na))]
    pub na: Option<usize>,
    #[arg(long, allow_hyphen_values = true, help = help::opt("Shortest strain window", "strain", "> 0", d().gamma_min))]
    pub gamma_min: Option<f64>,
    #[arg(long, allow_hyphen_values = true, help = help::opt("Longest strain window", "strain", ">= gamma_min", d().gamma_max))]
    pub gamma_max: Option<f64>,
    #[arg(long, help = help::opt("Number of log-spaced windows", "windows", "1..=1000", d().ngamma))]
    pub ngamma: Option<usize>,
    #[arg(long, allow_hyphen_values = true, help = help::unset("Mean elastic branch length dgamma_avg [unit: strain] [range: > 0]", "from observables.csv and events.csv"))]
    pub dgamma_avg: Option<f64>,
    #[arg(long, allow_hyphen_values = true, help = help::unset("Box side L [unit: d] [range: > 0]", "from initial.data"))]
    pub box_length: Option<f64>,
    /// Also draw figures 7 (chi4 against a) and 8 (h/N against gamma/dgamma_avg, one curve
    /// per phi and N, its runs averaged) as PNG and SVG next to chi4.json (of the first run
    /// without --out).
    #[arg(long)]
    pub plot: bool,
}

/// Runs the command.
pub fn run(a: Chi4Args) -> anyhow::Result<()> {
    use jamflow::analysis::chi4::{analyze_run, Chi4Options};
    use jamflow::observables::chi4::{Chi4Result, Chi4Source};
    use jamflow::run::chi4 as files;
    let mut p = jamflow::observables::chi4::Chi4Params::default();
    a.transient.inspect(|&v| p.transient = v);
    a.a_min.inspect(|&v| p.a_min = v);
    a.a_max.inspect(|&v| p.a_max = v);
    a.na.inspect(|&v| p.na = v);
    a.gamma_min.inspect(|&v| p.gamma_min = v);
    a.gamma_max.inspect(|&v| p.gamma_max = v);
    a.ngamma.inspect(|&v| p.ngamma = v);
    p.validate("--")?;
    for (name, v) in [
        ("--dgamma-avg", a.dgamma_avg),
        ("--box-length", a.box_length),
    ] {
        if let Some(x) = v.filter(|x| !(x.is_finite() && *x > 0.0)) {
            return Err(jamflow::Error::invalid(name, x, "must be positive").into());
        }
    }
    let opts = Chi4Options {
        params: p,
        transient_set: a.transient.is_some(),
        input: a.source,
        dgamma_avg: a.dgamma_avg,
        box_length: a.box_length,
    };
    let show = |where_: &std::path::Path, r: &Chi4Result| {
        match &r.peak {
            Some(k) => eprintln!(
                "{}: N={} {} windows; max chi4 h={:.4} (h/N={:.3e}) at gamma={:.3e}, a*={:.3e}; xi/L={:.3} (sqrt(h/N))",
                where_.display(),
                r.sums.n,
                r.windows.len(),
                k.h,
                k.h_over_n,
                k.gamma,
                k.a,
                k.xi_over_l
            ),
            None => eprintln!("{}: no complete window", where_.display()),
        }
    };
    let per_run = a
        .runs
        .iter()
        .map(|d| analyze_run(d, &opts))
        .collect::<Result<Vec<_>, _>>()?;
    let labels: Vec<String> = a
        .runs
        .iter()
        .map(|d| jamflow::analysis::chi4::run_label(d))
        .collect();
    let (fig_dir, combined) = match &a.out {
        Some(out) => {
            let r = Chi4Result::merge(&per_run)?;
            std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
            files::write(&r, out)?;
            show(out, &r);
            (out.clone(), r)
        }
        None => {
            for (dir, r) in a.runs.iter().zip(&per_run) {
                // in-run sums cannot be made again: never replace them with a snapshot result
                let json = dir.join(jamflow::run::layout::CHI4_JSON);
                if r.sums.source == Chi4Source::Snapshots && json.exists() {
                    let old = files::read(&json)?;
                    if old.sums.source == Chi4Source::InRun {
                        return Err(jamflow::Error::invalid(
                            "--source",
                            "snapshots",
                            &format!("{} holds the run's in-run sums; pass --out DIR to write the snapshot result elsewhere", json.display()),
                        )
                        .into());
                    }
                }
            }
            for (dir, r) in a.runs.iter().zip(&per_run) {
                files::write(r, dir)?;
                show(dir, r);
            }
            (a.runs[0].clone(), per_run[0].clone())
        }
    };
    if a.plot {
        use jamflow::figures::chi4::{draw_grouped, Labeled};
        let label7 = if a.out.is_some() && a.runs.len() > 1 {
            format!("{} runs", a.runs.len())
        } else {
            labels[0].clone()
        };
        let runs: Vec<(String, Chi4Result)> = labels.iter().cloned().zip(per_run).collect();
        let files = draw_grouped(
            &fig_dir,
            Some(Labeled {
                label: &label7,
                result: &combined,
            }),
            &runs,
        )?;
        for f in files {
            eprintln!("wrote {}", f.display());
        }
    }
    Ok(())
}
