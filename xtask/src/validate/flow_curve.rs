//! T7: the walled MD flow curve at three strain rates against LAMMPS, steady-state means
//! within 3 combined standard errors, with a wrong-b self-check that must fail; and
//! `cargo xtask reference-md`, which makes LAMMPS's side once and commits it to
//! `reference/t7/`. Both engines start from the `initial.data` jamflow writes.

use super::walled_md::{spec, LammpsMd};
use super::{Check, Ctx, Row};
use crate::lammps_env::{read_csv, root};
use anyhow::{Context, Result};
use jamflow::analysis::stats::blocked_mean;
use jamflow::run::md::{start, write_md_data};
use std::path::{Path, PathBuf};

/// One T7 ensemble: strain rate, steps of transient discarded, steps measured.
struct Rate {
    rate: f64,
    transient: u64,
    measured: u64,
    every: u64,
}

fn rates(quick: bool) -> Vec<Rate> {
    let dt = jamflow::protocol::md::default_timestep(1.0, 2.0);
    // strains: transient and window, converted to steps at the default dt
    let (gt, gw) = if quick { (0.1, 0.3) } else { (0.3, 2.0) };
    [1e-2, 1e-3, 1e-4]
        .into_iter()
        .map(|rate: f64| {
            // fast rates are cheap per unit strain and noisy per sample: longer windows
            let scale = if rate >= 1e-2 {
                5.0
            } else if rate >= 1e-3 {
                2.0
            } else {
                1.0
            };
            let steps = |g: f64| ((scale * g / rate / dt / 1000.0).round() as u64) * 1000;
            // about 200 rows in the window, enough for the blocked error
            let every = (steps(gw) / 200).max(10) / 10 * 10;
            Rate {
                rate,
                transient: steps(gt) / every * every,
                measured: steps(gw) / every * every,
                every,
            }
        })
        .collect()
}

const T7_N: usize = 400;
const T7_NOTE: &str = "tolerance: steady-state means (after the transient) within 3 combined standard errors (Flyvbjerg-Petersen blocked)";

/// Means after the transient of the T7 columns, from jamflow's samples.
/// Per-quantity series after the transient, and the profile's (mean, SE) per bin.
type Series = (Vec<Vec<f64>>, Vec<(f64, f64)>);

fn jamflow_t7(rate: &Rate, damping: f64) -> Result<Series> {
    let total = rate.transient + rate.measured;
    let sp = spec(T7_N, rate.rate, total, rate.every, damping);
    let dir = std::env::temp_dir().join(format!(
        "jamflow-t7-{}-{}-{damping}",
        std::process::id(),
        rate.rate
    ));
    jamflow::run::md::run(&sp, &dir, true, &mut jamflow::run::progress::Quiet)?;
    let obs = read_csv(&dir.join("observables.csv"))?;
    let cols = columns(&obs, rate);
    let prof = profile_means(&read_csv(&dir.join("profile.csv"))?, rate);
    let _ = std::fs::remove_dir_all(&dir);
    Ok((cols, prof))
}

const T7_QUANTITIES: [&str; 4] = [
    "shear_stress_wall",
    "normal_stress_wall",
    "shear_stress_virial",
    "pressure",
];

fn columns(rows: &[std::collections::HashMap<String, f64>], rate: &Rate) -> Vec<Vec<f64>> {
    T7_QUANTITIES
        .iter()
        .map(|q| {
            rows.iter()
                .filter(|r| r["step"] as u64 > rate.transient)
                .map(|r| r[*q])
                .collect()
        })
        .collect()
}

/// Per bin: mean v_x after the transient and its standard error over the output rows.
fn profile_means(rows: &[std::collections::HashMap<String, f64>], rate: &Rate) -> Vec<(f64, f64)> {
    let bins = rows.iter().map(|r| r["bin"] as usize).max().unwrap_or(0) + 1;
    (0..bins)
        .map(|b| {
            let x: Vec<f64> = rows
                .iter()
                .filter(|r| r["bin"] as usize == b && r["step"] as u64 > rate.transient)
                .filter_map(|r| r.get("vx").copied().filter(|v| v.is_finite()))
                .collect();
            let m = blocked_mean(&x);
            (m.mean, m.stderr)
        })
        .collect()
}

/// The z at which the worst of `m` independent normal bins exceeds it with the probability
/// that one value exceeds 3 (0.27%, two-sided): the 3 SE rule for one quantity, applied to a
/// profile of m bins without m-fold false alarms (m = 24: z = 3.86).
fn bonferroni_z(m: usize) -> f64 {
    // two-sided tail 2 Q(z) = erfc(z / sqrt 2); erfc by Abramowitz-Stegun 7.1.26 (|err| < 1.5e-7)
    let erfc = |x: f64| {
        let t = 1.0 / (1.0 + 0.3275911 * x);
        let poly = t
            * (0.254829592
                + t * (-0.284496736 + t * (1.421413741 + t * (-1.453152027 + t * 1.061405429))));
        poly * (-x * x).exp()
    };
    let target = erfc(3.0 / std::f64::consts::SQRT_2) / m.max(1) as f64;
    let (mut lo, mut hi) = (3.0, 8.0);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if erfc(mid / std::f64::consts::SQRT_2) > target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

fn reference_files(dir: &Path, rate: &Rate) -> (PathBuf, PathBuf) {
    (
        dir.join(format!("lammps_rate{:e}.csv", rate.rate)),
        dir.join(format!("lammps_rate{:e}_profile.csv", rate.rate)),
    )
}

/// Makes the LAMMPS side of T7 into `dir` (fresh in `--quick`, `reference/t7/` otherwise).
pub fn t7_reference(py: &Path, dir: &Path, quick: bool) -> Result<()> {
    std::fs::create_dir_all(dir)?;
    for r in rates(quick) {
        let total = r.transient + r.measured;
        let sp = spec(T7_N, r.rate, total, r.every, 1.0);
        let md = start(&sp, jamflow::potential::Harmonic::default())?;
        let data = dir.join(format!("initial_rate{:e}.data", r.rate));
        write_md_data(&data, &md)?;
        let (csv, prof) = reference_files(dir, &r);
        let note = format!(
            "{T7_NOTE}; transient {} steps, measured {} steps, N = {T7_N} mobile, phi = 0.9, seed 1",
            r.transient, r.measured
        );
        LammpsMd {
            data: &data,
            steps: total,
            every: r.every,
            out: &csv,
            profile: Some(&prof),
            final_state: None,
            note: &note,
        }
        .run(py, &md)?;
    }
    Ok(())
}

/// Compares one ensemble; returns the rows and how many comparisons failed.
fn compare(rate: &Rate, dir: &Path, damping: f64, tier: &str) -> Result<(Vec<Row>, usize)> {
    let (j, jp) = jamflow_t7(rate, damping)?;
    let (csv, prof) = reference_files(dir, rate);
    let l = read_csv(&csv)
        .with_context(|| format!("{}: run `cargo xtask reference` first", csv.display()))?;
    let lc = columns(&l, rate);
    let lp = profile_means(&read_csv(&prof)?, rate);
    let case = format!(
        "walls N={T7_N} phi=0.9 rate={:e}{}",
        rate.rate,
        if damping != 1.0 {
            format!(" (jamflow b={damping})")
        } else {
            String::new()
        }
    );
    let mut rows = Vec::new();
    let mut failed = 0;
    for (k, q) in T7_QUANTITIES.iter().enumerate() {
        let (a, b) = (blocked_mean(&j[k]), blocked_mean(&lc[k]));
        let se = (a.stderr.powi(2) + b.stderr.powi(2)).sqrt();
        let d = (a.mean - b.mean).abs();
        failed += if d <= 3.0 * se { 0 } else { 1 };
        rows.push(Row::from(Check {
            tier,
            case: &case,
            quantity: &format!("mean {q} (diff in k; tol 3 SE)"),
            jamflow: a.mean,
            lammps: b.mean,
            difference: d,
            tolerance: 3.0 * se,
        }));
    }
    // the profile: the worst bin, in units of its combined standard error
    let mut worst: (f64, usize, f64, f64) = (0.0, 0, 0.0, 0.0);
    for (k, (a, b)) in jp.iter().zip(&lp).enumerate() {
        let se = (a.1.powi(2) + b.1.powi(2)).sqrt();
        let d = (a.0 - b.0).abs();
        // identical trajectories (a short window from the same start) have se = d = 0
        let z = if d <= 1e-12 * a.0.abs().max(1e-12) {
            0.0
        } else {
            d / se
        };
        if z > worst.0 {
            worst = (z, k, a.0, b.0);
        }
    }
    let zc = bonferroni_z(jp.len());
    failed += if worst.0 <= zc { 0 } else { 1 };
    rows.push(Row::from(Check {
        tier,
        case: &case,
        quantity: &format!(
            "v_x profile, worst of {} bins (bin {}; diff in SE, tol 3 SE Bonferroni-corrected)",
            jp.len(),
            worst.1
        ),
        jamflow: worst.2,
        lammps: worst.3,
        difference: worst.0,
        tolerance: zc,
    }));
    Ok((rows, failed))
}

/// T7 and its self-check: the flow curve against LAMMPS (committed reference data, or a fresh
/// short run with `quick`), then jamflow with b = 3 at the highest rate, which must fail.
pub fn run(cx: &mut Ctx, quick: bool) -> Result<()> {
    let dir = if quick {
        let d = cx.work.join("t7");
        t7_reference(&cx.py, &d, true)?;
        d
    } else {
        root().join("reference/t7")
    };
    let rs = rates(quick);
    for r in &rs {
        cx.rows.extend(compare(r, &dir, 1.0, "T7")?.0);
    }
    // the check can fail: a wrong damping coefficient must be caught
    let (bad, failed) = compare(&rs[0], &dir, 3.0, "T7 sabotage")?;
    let nbad = bad.len();
    eprintln!("T7 self-check rows (expected to FAIL):");
    for r in &bad {
        eprintln!("  {r:?}");
    }
    cx.check(Check {
        tier: "T7 self-check",
        case: &format!("rate={:e}, jamflow b=3 vs LAMMPS b=1", rs[0].rate),
        quantity: "comparisons that FAIL (must be >= 1)",
        jamflow: failed as f64,
        lammps: nbad as f64,
        difference: if failed >= 1 { 0.0 } else { 1.0 },
        tolerance: 0.5,
    });
    Ok(())
}

#[cfg(test)]
mod tests {
    #[test]
    fn bonferroni_threshold_is_3_for_one_bin_and_3_86_for_24() {
        assert!((super::bonferroni_z(1) - 3.0).abs() < 1e-3);
        assert!(
            (super::bonferroni_z(24) - 3.86).abs() < 0.01,
            "{}",
            super::bonferroni_z(24)
        );
    }
}
