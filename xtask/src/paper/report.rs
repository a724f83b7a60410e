//! The report of `cargo xtask paper`: the runs, the paper's numbers (from
//! `jamflow::analysis::paper`) beside jamflow's, the strain-step study, the MD section and
//! the figures.

use super::plan::{AqsRun, Group, MD_SNAP_STRAIN};
use anyhow::Result;
use jamflow::analysis::distribution::Estimate;
use jamflow::analysis::paper;
use jamflow::analysis::rundata::RunData;
use jamflow::analysis::scaling::Scaling;
use jamflow::analysis::stats::ks_two_sample;
use jamflow::analysis::steady::{steady_window, Transient};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The report's MD section: chi_m per (N, phi, rate) and whether chi_m grows as the rate
/// falls and levels off (the paper: it grows towards the quasistatic value).
pub fn md_section(md_dirs: &[PathBuf], aqs_runs: &[PathBuf]) -> Result<String> {
    use jamflow::figures::md::{load_md, A_MD};
    let pts = load_md(md_dirs)?;
    let mut t = format!(
        "\n## MD (figures 9 and 10)\n\nWalled dissipative MD, chi4 from snapshots every \
         strain {MD_SNAP_STRAIN:e} (the tiny mode: 5e-3), chi_m = max over gamma of chi4(gamma, a = {A_MD}).\n\n\
         | N | phi | strain rate | gamma_m | chi_m |\n| --- | --- | --- | --- | --- |\n"
    );
    for p in &pts {
        let (g, c) = p.chi_m().unwrap_or((f64::NAN, f64::NAN));
        let _ = writeln!(
            t,
            "| {} | {} | {:e} | {g:.3e} | {c:.3} |",
            p.n, p.phi, p.rate
        );
    }
    // the AQS chi_m of the same N and phi: the quasistatic limit
    let aqs_chi = |n: usize, phi: f64| -> Option<f64> {
        aqs_runs.iter().find_map(|d| {
            let spec = jamflow::run::spec::AqsSpec::read(&d.join("run.toml")).ok()?;
            let r = jamflow::run::chi4::read(&d.join("chi4.json")).ok()?;
            (r.sums.n == n && spec.system.phi == phi)
                .then(|| r.chi_m_at_a(A_MD).map(|c| c.1))
                .flatten()
        })
    };
    let mut scans: Vec<(usize, f64)> = Vec::new();
    for p in &pts {
        if !scans.contains(&(p.n, p.phi)) {
            scans.push((p.n, p.phi));
        }
    }
    t.push('\n');
    for (n, phi) in scans {
        // highest rate first
        let mut s: Vec<(f64, f64)> = pts
            .iter()
            .filter(|p| p.n == n && p.phi == phi)
            .filter_map(|p| p.chi_m().map(|c| (p.rate, c.1)))
            .collect();
        if s.len() < 2 {
            continue;
        }
        s.sort_by(|a, b| b.0.total_cmp(&a.0));
        let grows = s.windows(2).all(|w| w[1].1 >= w[0].1);
        let net = s[s.len() - 1].1 > s[0].1;
        let growth = if grows {
            "grows monotonically as the rate falls"
        } else if net {
            "grows overall as the rate falls (not monotonically)"
        } else {
            "does not grow as the rate falls"
        };
        let sat = if s.len() < 3 {
            "saturation cannot be judged from two rates".to_string()
        } else {
            let (a, b) = (s[s.len() - 2].1, s[s.len() - 1].1);
            let rel = (b - a).abs() / a.abs().max(1e-300);
            if rel < 0.25 {
                format!(
                    "it levels off at the lowest rates (last step {:.0}%)",
                    100.0 * rel
                )
            } else {
                format!("no plateau yet (last step {:.0}%)", 100.0 * rel)
            }
        };
        let q = match aqs_chi(n, phi) {
            Some(c) => format!("; AQS chi_m at this N and phi = {c:.3}"),
            None => String::new(),
        };
        let _ = writeln!(
            t,
            "- N = {n}, phi = {phi}: chi_m {growth} ({} rates, {:e} to {:e}); {sat}{q}.",
            s.len(),
            s[0].0,
            s[s.len() - 1].0
        );
    }
    Ok(t)
}

fn est(e: Option<Estimate>) -> String {
    match e {
        Some(e) if e.value.is_finite() => {
            if e.stderr.is_finite() && !e.converged {
                // a blocked error short of its plateau bounds the error from below only
                format!(
                    "{:.3} ± >{:.3} (one run, blocking unconverged: a lower bound)",
                    e.value, e.stderr
                )
            } else if e.stderr.is_finite() {
                format!("{:.3} ± {:.3}", e.value, e.stderr)
            } else {
                format!("{:.3} (no error)", e.value)
            }
        }
        _ => "n/a".into(),
    }
}

/// What the main runs' chi4.json files say about the paper's claims of sec. 3.2.
#[derive(Default)]
pub struct Chi4Readings {
    /// xi / L = sqrt(h_max / N) per run (run name, value).
    pub xi_over_l: Vec<(String, f64)>,
    /// h_max / N per run, grouped by N: the paper finds it N-independent.
    pub h_over_n: std::collections::BTreeMap<usize, Vec<f64>>,
    /// Per run: the lowest and highest <Q(gamma, a*(gamma))> over its windows whose a* is
    /// inside the grid, and the share of consecutive windows where a* does not fall.
    pub q_at_a_star: Vec<(String, f64, f64, f64)>,
}

impl Chi4Readings {
    /// Reads `chi4.json` of each run directory.
    pub fn of(runs: &[PathBuf]) -> Result<Chi4Readings> {
        let mut c = Chi4Readings::default();
        for d in runs {
            let r = jamflow::run::chi4::read(&d.join("chi4.json"))?;
            let name = d.file_name().unwrap().to_string_lossy().into_owned();
            if let Some(p) = r.peak.as_ref().filter(|p| p.xi_over_l.is_finite()) {
                c.xi_over_l.push((name.clone(), p.xi_over_l));
                c.h_over_n.entry(r.sums.n).or_default().push(p.h_over_n);
            }
            let inside: Vec<&jamflow::observables::chi4::Chi4Window> =
                r.windows.iter().filter(|w| !w.peak_at_edge).collect();
            let q: Vec<f64> = inside
                .iter()
                .filter_map(|w| {
                    let k = r.sums.a.iter().position(|&a| a == w.a_star)?;
                    w.q_mean.get(k).copied()
                })
                .collect();
            if !q.is_empty() {
                let rising = inside
                    .windows(2)
                    .filter(|p| p[1].a_star >= p[0].a_star)
                    .count();
                c.q_at_a_star.push((
                    name,
                    q.iter().copied().fold(f64::INFINITY, f64::min),
                    q.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                    rising as f64 / (inside.len() - 1).max(1) as f64,
                ));
            }
        }
        Ok(c)
    }
}

/// One line of the paper table: jamflow's estimates (one, or one per N, phi or run) and
/// what a quick set cannot support.
struct Line {
    key: &'static str,
    ours: Vec<(String, Estimate)>,
    extra: String,
    note: String,
    /// Show the estimates as their range ("lo to hi over n"), each still judged.
    range: bool,
}

impl Line {
    fn one(key: &'static str, e: Option<Estimate>, note: String) -> Line {
        Line {
            key,
            ours: e.map(|e| vec![(String::new(), e)]).unwrap_or_default(),
            extra: String::new(),
            note,
            range: false,
        }
    }

    fn shown(&self) -> String {
        if self.ours.is_empty() {
            return format!("n/a{}", self.extra);
        }
        if self.range {
            let v = self.ours.iter().map(|(_, e)| e.value);
            let lo = v.clone().fold(f64::INFINITY, f64::min);
            let hi = v.fold(f64::NEG_INFINITY, f64::max);
            return format!("{lo:.3} to {hi:.3}{}", self.extra);
        }
        let v: Vec<String> = self
            .ours
            .iter()
            .map(|(label, e)| {
                let x = est(Some(*e));
                if label.is_empty() {
                    x
                } else {
                    format!("{label}: {x}")
                }
            })
            .collect();
        format!("{}{}", v.join("; "), self.extra)
    }

    /// The verdict of each estimate against the paper's number, summed up.
    fn verdict(&self) -> String {
        use paper::Verdict;
        let stated = paper::get(self.key).stated;
        let v: Vec<Verdict> = self
            .ours
            .iter()
            .map(|(_, e)| stated.verdict(e.value, e.stderr, e.converged))
            .collect();
        if v.is_empty() {
            return Verdict::Missing.to_string();
        }
        if v.iter().all(|x| *x == v[0]) {
            return v[0].to_string();
        }
        let agree = v.iter().filter(|x| **x == Verdict::Agrees).count();
        format!("{agree} of {} agree", v.len())
    }
}

/// The paper's numbers (from [`paper::PAPER`]) beside jamflow's estimates, with a verdict
/// each, then the strain-step study `conv`.
fn table(s: &Scaling, quick: bool, conv: &str, chi4: &Chi4Readings) -> String {
    let q = |why: &str| {
        if quick {
            format!(" — quick: {why}")
        } else {
            String::new()
        }
    };
    let dphi_note = if s.phi_c_used.1 == "paper" {
        " (δφ from the paper's φc)"
    } else {
        ""
    };
    let exp = |f: Option<jamflow::analysis::fit::PowerLawFit>| f.map(|f| f.exponent);
    let per = |m: &std::collections::BTreeMap<String, jamflow::analysis::fit::PowerLawFit>,
               what: &str| {
        m.iter()
            .map(|(k, f)| (format!("{what}={k}"), f.exponent))
            .collect::<Vec<_>>()
    };
    let drop_vs_p: Vec<(String, Estimate)> = s
        .mean_drop_vs_p
        .iter()
        .map(|(n, f)| (format!("N={n}"), f.exponent))
        .collect();
    let no_error = |v: f64| Estimate::new(v, f64::NAN);
    let mut lines = vec![
        Line {
            extra: dphi_note.into(),
            ..Line::one(
                "pressure_vs_dphi",
                exp(s.pressure_vs_dphi),
                q("δφ needs φc, which needs runs near φc"),
            )
        },
        Line::one("g_vs_p", exp(s.g_vs_p), {
            // g / sqrt(p) per point: flat where g ~ p^1/2 holds
            let r: Vec<String> = s
                .points
                .iter()
                .filter(|p| p.unjammed_fraction == 0.0 && p.pressure.value > 0.0)
                .map(|p| {
                    format!(
                        "{:.3} (N={}, φ={:.3})",
                        p.g.value / p.pressure.value.sqrt(),
                        p.n,
                        p.phi
                    )
                })
                .collect();
            format!("g_avg / √p per point: {}", r.join(", "))
        }),
        Line::one(
            "beta_g",
            exp(s.delta_g_vs_p),
            q("two sizes and short runs: widths are rough"),
        ),
        Line::one(
            "beta_z",
            exp(s.delta_z_vs_p),
            q("two sizes and short runs: widths are rough"),
        ),
        Line::one("yield_vs_p", exp(s.yield_vs_p), String::new()),
        Line {
            key: "mean_drop_vs_p",
            ours: drop_vs_p,
            extra: String::new(),
            note: String::new(),
            range: false,
        },
        Line::one("yield_over_p", s.yield_over_p, String::new()),
        Line::one("flow_strain_vs_dphi", exp(s.flow_strain_vs_dphi), {
            // the exponent the three fits above imply: sigma_y / g ~ p^(x_y - x_g), p ~ dphi^x_p
            let implied = match (s.pressure_vs_dphi, s.yield_vs_p, s.g_vs_p) {
                (Some(p), Some(y), Some(g)) => format!(
                    "the fits above imply x_p (x_σy - x_g) = {:.3} × ({:.3} - {:.3}) = {:.3}; \
                     the paper's own 1.1 × (0.95 - 0.5) = 0.495",
                    p.exponent.value,
                    y.exponent.value,
                    g.exponent.value,
                    p.exponent.value * (y.exponent.value - g.exponent.value)
                ),
                _ => String::new(),
            };
            format!("{implied}{}", q("δφ from the paper's φc"))
        }),
        Line::one(
            "relative_drop_vs_p",
            exp(s.relative_drop_vs_p),
            String::new(),
        ),
        Line::one(
            "relative_stress_std_vs_p",
            exp(s.relative_stress_std_vs_p),
            String::new(),
        ),
        Line::one(
            "sigma_l_over_mean_drop",
            s.sigma_l_over_mean_drop,
            q("tens of events per run: large errors"),
        ),
        Line {
            key: "drop_exponent",
            ours: s
                .drop_exponent
                .iter()
                .map(|(n, e)| (format!("N={n}"), *e))
                .collect(),
            extra: String::new(),
            note: "maximum likelihood above the x_min of the σL fit".into(),
            range: false,
        },
        Line::one(
            "drop_branch_over_g",
            s.drop_branch_over_g,
            s.consistency_ratio.map_or(String::new(), |c| {
                format!(
                    "Δγ_avg counts the branches that stress-raising events end, Δσ_avg only \
                     the drops; with every event's stress change (rising ones negative) the \
                     ratio is {}",
                    est(Some(c))
                )
            }),
        ),
        Line {
            key: "mean_drop_vs_n",
            ours: per(&s.mean_drop_vs_n, "φ"),
            extra: String::new(),
            note: {
                let fixed: Vec<String> = s
                    .mean_drop_vs_n_fixed_p
                    .iter()
                    .map(|(k, f)| format!("φ={k}: {}", est(Some(f.exponent))))
                    .collect();
                let why = if fixed.is_empty() {
                    String::new()
                } else {
                    format!(
                        "at fixed φ the pressure falls with N too (φc(L) shifts); with \
                         Δσ_avg / p^x (x from the line Δσ_avg ∝ p^x) the N exponent is {}",
                        fixed.join("; ")
                    )
                };
                format!("{why}{}", q("two sizes"))
            },
            range: false,
        },
        Line {
            key: "mean_branch_vs_n",
            ours: per(&s.mean_branch_vs_n, "φ"),
            extra: String::new(),
            note: q("two sizes"),
            range: false,
        },
        Line::one("z0", s.z_vs_sqrt_p.map(|f| f.intercept), String::new()),
        Line::one(
            "g_tail_vs_p",
            exp(s.g_tail_vs_p),
            "unweighted fit: the error is the scatter about the line".into(),
        ),
        Line::one(
            "g_small_tail",
            s.small_g_tail_ratio,
            format!(
            "tail: g below median - 3 Δg; states within {:.0}% of a branch before an event removed",
            100.0 * jamflow::analysis::summary::NEAR_EVENT_SHARE
        ),
        ),
        Line {
            key: "xi_over_l",
            ours: chi4
                .xi_over_l
                .iter()
                .map(|(n, x)| (n.clone(), no_error(*x)))
                .collect(),
            extra: format!(" over {} runs", chi4.xi_over_l.len()),
            note: q("windows start at 10 steps (snapshots every 10 steps)"),
            range: true,
        },
        Line {
            key: "h_over_n",
            ours: chi4
                .h_over_n
                .iter()
                .map(|(n, h)| {
                    let m = h.iter().sum::<f64>() / h.len() as f64;
                    let sd = (h.iter().map(|x| (x - m).powi(2)).sum::<f64>()
                        / (h.len().max(2) - 1) as f64)
                        .sqrt();
                    // one phi: no spread to take an error from
                    let se = if h.len() > 1 {
                        sd / (h.len() as f64).sqrt()
                    } else {
                        f64::NAN
                    };
                    (format!("N={n} ({} φ)", h.len()), Estimate::new(m, se))
                })
                .collect(),
            extra: String::new(),
            note: "mean over φ of each N, error the spread over φ / √(count)".into(),
            range: false,
        },
        Line {
            key: "q_at_a_star",
            ours: chi4
                .q_at_a_star
                .iter()
                .flat_map(|(n, lo, hi, _)| {
                    [
                        (format!("{n} lowest"), no_error(*lo)),
                        (format!("{n} highest"), no_error(*hi)),
                    ]
                })
                .collect(),
            extra: {
                let m: Vec<String> = chi4
                    .q_at_a_star
                    .iter()
                    .map(|(_, _, _, r)| format!("{:.0}%", 100.0 * r))
                    .collect();
                format!(
                    ", the lowest and highest of each of {} runs (a* does not fall between \
                     windows: {})",
                    m.len(),
                    m.join(", ")
                )
            },
            note: String::new(),
            range: true,
        },
        Line::one(
            "phi_c",
            s.phi_c,
            q("cannot estimate: needs runs in the intermittent regime at several sizes"),
        ),
    ];
    if chi4.q_at_a_star.is_empty() {
        lines.retain(|l| l.key != "q_at_a_star");
    }
    let mut t = String::from(
        "| quantity | paper | jamflow | verdict | note |\n| --- | --- | --- | --- | --- |\n",
    );
    for l in &lines {
        let p = paper::get(l.key);
        let _ = writeln!(
            t,
            "| {} | {} | {} | {} | {} |",
            p.what,
            p.shown(),
            l.shown(),
            l.verdict(),
            l.note
        );
    }
    t.push_str(conv);
    t
}

/// Per analyzed run: its events by the dissipation rule, the smallest stress drop it
/// resolves (sigma_L / dsigma_avg = ln(sigma_L / dsigma_min) - 0.58 for the fitted form, so the
/// ratio measures the resolution too), Delta g (core width) beside the plain std, and whether
/// it is intermittent (marked in figures 3-6, left out of the fits).
pub fn events_section(analysis: &Path) -> Result<String> {
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(analysis)?
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.join("analysis.json").exists())
        .collect();
    dirs.sort();
    let mut t = String::from(
        "\n## Events, resolution and widths per run\n\nEvents: steps that dissipate \
         D = A (sigma_{k-1} + sigma_k) dgamma / 2 - dE > eps_D (steady window); the stress drops \
         are the events that lower the stress. sigma_L / dsigma_avg from the fit, and what the fitted \
         form predicts from the smallest drop resolved alone, ln(sigma_L / dsigma_min) - 0.58. \
         The elastic trapezoid error of D takes both signs and no rearrangement gives D < 0, so \
         the steps with D < -eps_D mirror the elastic steps counted as events (false events), \
         and the 99.9% quantile of -D over D < 0 is the elastic tail eps_D has to clear.\n\n\
         | run | events | raising sigma | eps_D | false events (mirror) | elastic tail | smallest drop | sigma_L / dsigma_avg | ln(sigma_L / dsigma_min) - 0.58 | Delta g (IQR/1.349) | std g | intermittent |\n\
         | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
    );
    for d in dirs {
        let a = jamflow::analysis::summary::read_analysis(&d.join("analysis.json"))?;
        let pl = &a.plasticity;
        let _ = writeln!(
            t,
            "| {} | {} | {} | {:.1e} | {} | {:.1e} | {:.2e} | {} | {} | {} | {:.3e} | {} |",
            d.file_name().unwrap().to_string_lossy(),
            a.run.events,
            a.run.stress_raising_events,
            a.run.dissipation_threshold,
            a.run.mirror_events,
            a.run.elastic_tail,
            pl.smallest_drop,
            est(pl.sigma_l_over_mean_drop),
            pl.sigma_l_over_mean_drop_predicted
                .map_or("n/a".into(), |v| format!("{v:.2}")),
            est(Some(a.g_core.width)),
            a.g.std.value,
            if a.jamming.intermittent { "yes" } else { "no" },
        );
    }
    Ok(t)
}

/// The strain-step study: dsigma_avg, dgamma_avg and the KS test of P(dsigma) against the
/// dgamma = 5e-5 run.
pub fn convergence(run_dirs: &[PathBuf], runs: &[AqsRun], quick: bool) -> Result<String> {
    let (conv, conv_dirs): (Vec<&AqsRun>, Vec<&PathBuf>) = runs
        .iter()
        .zip(run_dirs)
        .filter(|(r, _)| r.group == Group::Convergence)
        .unzip();
    if conv.is_empty() {
        return Ok(if quick {
            "\nStrain-step study: not part of `--quick` (it runs in `--full`).\n".into()
        } else {
            "\nStrain-step study: not in these results (its runs are pending, or only compact \
             results are at hand: the study reads the per-step data).\n"
                .into()
        });
    }
    let mut rows = Vec::new();
    for (r, dir) in conv.iter().zip(&conv_dirs) {
        let d = RunData::read(dir)?;
        let w = steady_window(&d.strain, &d.stress, Transient::Auto);
        let seg = d.segmentation();
        let drops = seg.stress_drops(&d.stress, w.first + 1);
        let br = seg.branch_lengths(&d.strain, w.first + 1);
        rows.push((r.dgamma, drops, br));
    }
    let reference = rows
        .iter()
        .find(|r| (r.0 - 5e-5).abs() < 1e-12)
        .or(rows.get(rows.len() / 2))
        .map(|r| r.1.clone())
        .unwrap_or_default();
    let mut t = format!(
        "\nStrain-step study (N = {}, phi = {}, the same strain; KS p-value of P(dsigma) \
         against dgamma = 5e-5, or the middle step):\n\n| dgamma | events | dsigma_avg | \
         dgamma_avg | KS p of P(dsigma) |\n| --- | --- | --- | --- | --- |\n",
        conv[0].n, conv[0].phi
    );
    for (dg, drops, br) in rows {
        let m = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
        let ks = if reference.is_empty() || drops.is_empty() {
            f64::NAN
        } else {
            ks_two_sample(&drops, &reference).1
        };
        let _ = writeln!(
            t,
            "| {dg:e} | {} | {:.3e} | {:.3e} | {ks:.3} |",
            drops.len(),
            m(&drops),
            m(&br)
        );
    }
    Ok(t)
}

/// What the report is made of: the runs and the outputs of analyze, chi4, scaling and figures.
pub struct Report<'a> {
    /// The mode as the report names it, e.g. "--quick".
    pub mode: &'a str,
    /// A `--quick` set: the table says what it cannot estimate.
    pub quick: bool,
    /// The AQS runs.
    pub runs: &'a [AqsRun],
    /// Their directories, in the same order.
    pub run_dirs: &'a [PathBuf],
    /// The directories of the main group (chi4 per run).
    pub main_runs: &'a [PathBuf],
    /// The MD run directories.
    pub md_dirs: &'a [PathBuf],
    /// The directory of `scaling.json`.
    pub scaling: &'a Path,
    /// The directory `jamflow analyze` wrote (one `<run name>/analysis.json` each).
    pub analysis: &'a Path,
    /// The directory `jamflow figures` wrote.
    pub figures: &'a Path,
    /// Runs of the plan without results yet (`--from`).
    pub pending: &'a [AqsRun],
    /// When this invocation started.
    pub started: Instant,
}

impl Report<'_> {
    /// Writes the report to `report`, its figures copied into `figures/` beside it.
    pub fn write(&self, report: &Path) -> Result<()> {
        let s: Scaling =
            serde_json::from_str(&std::fs::read_to_string(self.scaling.join("scaling.json"))?)?;
        // the report, with its figures copied beside it
        let rdir = report.parent().unwrap_or(Path::new(".")).to_path_buf();
        std::fs::create_dir_all(rdir.join("figures"))?;
        let mut figure_md = String::new();
        let mut names: Vec<String> = std::fs::read_dir(self.figures)?
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".png") || n.ends_with(".svg"))
            .collect();
        names.sort();
        for n in &names {
            if self.figures != rdir.join("figures") {
                std::fs::copy(self.figures.join(n), rdir.join("figures").join(n))?;
            }
            if n.ends_with(".png") {
                let _ = writeln!(figure_md, "![{n}](figures/{n})\n");
            }
        }
        let conv = convergence(self.run_dirs, self.runs, self.quick)?;
        let mut md = String::new();
        let _ = writeln!(
            md,
            "# jamflow: the paper's quasistatic results\n\nMade by `cargo xtask paper {}` \
             (jamflow {}), {} runs; this invocation took {:.0} s (runs finished by an earlier \
             invocation are only resumed, so a re-run is quick). Paper: Heussinger, Chaudhuri & \
             Barrat, Soft Matter 2010, section \"Quasistatic simulations\".\n",
            self.mode,
            env!("CARGO_PKG_VERSION"),
            self.runs.len(),
            self.started.elapsed().as_secs_f64()
        );
        let _ = writeln!(
            md,
            "## Runs\n\n| N | phi | dgamma | steps | group |\n| --- | --- | --- | --- | --- |"
        );
        for r in self.runs {
            let _ = writeln!(
                md,
                "| {} | {} | {:e} | {} | {:?} |",
                r.n, r.phi, r.dgamma, r.steps, r.group
            );
        }
        if !self.pending.is_empty() {
            let names: Vec<String> = self.pending.iter().map(|r| r.name()).collect();
            let _ = writeln!(
                md,
                "\nNot run yet ({} of the plan's runs): {}.",
                self.pending.len(),
                names.join(", ")
            );
        }
        let _ = writeln!(
            md,
            "\n## The paper's numbers beside jamflow's\n\nErrors are one standard error: blocked \
             means where blocking converged, else the spread of independent seeds of the state \
             point (sd / sqrt(seeds)); a single run whose blocking did not converge is marked \
             as a lower bound. Fit errors are scaled by sqrt(chi2_red) when it exceeds 1. Delta g \
             is the core width IQR / 1.349 of P(g); xi / L = sqrt(h / N); events are steps that \
             dissipate D > eps_D. Verdict: agrees when within two standard errors of the \
             paper's value (of its range; below its bound; \"≈ x\" also allows 20% of x), \
             disagrees beyond that, undecided when the error is unknown or only a lower \
             bound; a line of several estimates counts those that agree.\n\n{}",
            table(&s, self.quick, &conv, &Chi4Readings::of(self.main_runs)?)
        );
        md.push_str(&events_section(self.analysis)?);
        if !s.notes.is_empty() {
            let _ = writeln!(md, "\nWhat these runs cannot support:\n");
            for n in &s.notes {
                let _ = writeln!(md, "- {n}");
            }
        }
        md.push_str(&md_section(self.md_dirs, self.main_runs)?);
        let _ = writeln!(md, "\n## Figures\n\n{figure_md}");
        jamflow::io::write_atomic(report, md.as_bytes())?;
        eprintln!(
            "paper {}: {} in {:.0} s",
            self.mode,
            report.display(),
            self.started.elapsed().as_secs_f64()
        );
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_line_judges_each_estimate_and_counts_the_agreeing_ones() {
        let e = |v: f64, se: f64| Estimate::new(v, se);
        // the paper's g ~ p^0.5: 0.52 +- 0.02 agrees, 0.6 +- 0.02 does not
        let mut l = Line {
            key: "g_vs_p",
            ours: vec![
                ("N=900".into(), e(0.52, 0.02)),
                ("N=1600".into(), e(0.6, 0.02)),
            ],
            extra: String::new(),
            note: String::new(),
            range: false,
        };
        assert_eq!(l.verdict(), "1 of 2 agree");
        assert_eq!(l.shown(), "N=900: 0.520 ± 0.020; N=1600: 0.600 ± 0.020");
        l.ours.truncate(1);
        assert_eq!(l.verdict(), "agrees");
        l.range = true;
        l.extra = " over 1 run".into();
        assert_eq!(l.shown(), "0.520 to 0.520 over 1 run");
        l.ours.clear();
        assert_eq!(l.verdict(), "not measured");
        assert_eq!(l.shown(), "n/a over 1 run");
        // a value outside whose error is unknown cannot be judged
        let l = Line::one("g_vs_p", Some(e(0.7, f64::NAN)), String::new());
        assert_eq!(l.verdict(), "undecided (no error, or only a lower bound)");
    }
}
