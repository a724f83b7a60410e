//! The report of `cargo xtask paper`: the runs, the paper's numbers (from
//! `jamflow::analysis::paper`) beside jamflow's, the strain-step study, the MD section and
//! the figures.

use super::plan::{AqsRun, Group};
use anyhow::Result;
use jamflow::analysis::distribution::Estimate;
use jamflow::analysis::paper;
use jamflow::analysis::scaling::Scaling;
use jamflow::analysis::stats::ks_two_sample;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The jammed state points of `s` ([`jamflow::analysis::scaling::StatePoint::jammed`]), over
/// which the scaling laws are fitted.
fn jammed_points(s: &Scaling) -> Vec<&jamflow::analysis::scaling::StatePoint> {
    s.points.iter().filter(|p| p.jammed()).collect()
}

fn est(e: Option<Estimate>) -> String {
    match e {
        Some(e) if e.value.is_finite() => {
            // an error below the third decimal keeps a digit of its own
            let se = if e.stderr.abs() >= 5e-4 {
                format!("{:.3}", e.stderr)
            } else {
                format!("{:.1e}", e.stderr)
            };
            if e.stderr.is_finite() && !e.converged {
                // a blocked error short of its plateau bounds the error from below only
                format!(
                    "{:.3} ± >{se} (blocking unconverged: a lower bound)",
                    e.value
                )
            } else if e.stderr.is_finite() {
                format!("{:.3} ± {se}", e.value)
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

/// What the per-N estimates of one line say: whether the sizes agree with each other (chi^2
/// of the values about their weighted mean below dof + 2 sqrt(2 dof), about its 95%
/// quantile), and if not, which sizes carry the disagreement with the paper, in order of N.
fn sizes_apart(sizes: &[(usize, Estimate)], judge: &dyn Fn(&Estimate) -> paper::Verdict) -> String {
    use paper::Verdict;
    let w: Vec<f64> = sizes.iter().map(|(_, e)| e.stderr.powi(-2)).collect();
    let mean = sizes
        .iter()
        .zip(&w)
        .map(|((_, e), w)| w * e.value)
        .sum::<f64>()
        / w.iter().sum::<f64>();
    let chi2: f64 = sizes
        .iter()
        .zip(&w)
        .map(|((_, e), w)| w * (e.value - mean).powi(2))
        .sum();
    let dof = (sizes.len() - 1) as f64;
    let fit = format!("χ² = {chi2:.1} for {dof} degrees of freedom");
    if chi2 <= dof + 2.0 * (2.0 * dof).sqrt() {
        return format!("the sizes agree with each other ({fit}): no one size carries it");
    }
    let pick = |v: Verdict| -> Vec<usize> {
        sizes
            .iter()
            .filter(|(_, e)| judge(e) == v)
            .map(|(n, _)| *n)
            .collect()
    };
    let (off, ok) = (pick(Verdict::Disagrees), pick(Verdict::Agrees));
    let list = |v: &[usize]| {
        v.iter()
            .map(|n| n.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    };
    let verb = |v: &[usize], one: &'static str, many: &'static str| {
        if v.len() == 1 {
            one
        } else {
            many
        }
    };
    if ok.is_empty() || off.is_empty() {
        let each = if ok.is_empty() { "disagrees" } else { "agrees" };
        return format!("the sizes differ ({fit}), though each alone {each}");
    }
    let order = if off.iter().all(|n| ok.iter().all(|m| n < m)) {
        verb(
            &off,
            "the smallest size carries it, as a finite-size correction would",
            "the smallest sizes carry it, as a finite-size correction would",
        )
    } else if off.iter().all(|n| ok.iter().all(|m| n > m)) {
        verb(
            &off,
            "the largest size carries it: no correction that fades with N",
            "the largest sizes carry it: no correction that fades with N",
        )
    } else {
        "in no order of N"
    };
    format!(
        "the sizes differ ({fit}): N = {} {} and N = {} {}: {order}",
        list(&off),
        verb(&off, "disagrees", "disagree"),
        list(&ok),
        verb(&ok, "agrees", "agree"),
    )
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
    /// Why the estimates are shown but not judged (the verdict says "undecided" with it,
    /// and the tally of deviations leaves them out).
    undecided: Option<&'static str>,
    /// Other estimates of the same number from the same runs, judged alike: where the line
    /// disagrees, the ones that agree locate the disagreement ([`Line::why`]).
    evidence: Vec<(Subset, Estimate)>,
}

/// Which part of the runs, or which other route, an estimate of [`Line::evidence`] takes.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Subset {
    /// The runs of one N alone.
    Size(usize),
    /// The state points within the lowest decade of p (p <= 10 p_min), nearest phi_c.
    LowestDecade,
    /// The value the other lines' fits imply (over all p, or over the lowest decade).
    Implied { lowest_decade: bool },
    /// Another measure of the same trend.
    Measure(&'static str),
}

impl std::fmt::Display for Subset {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Subset::Size(n) => write!(f, "N={n} alone"),
            Subset::LowestDecade => f.write_str("the lowest decade of p"),
            Subset::Implied {
                lowest_decade: false,
            } => f.write_str("implied by the fits over all p"),
            Subset::Implied {
                lowest_decade: true,
            } => f.write_str("implied by σy and g over the lowest decade of p (x_p over all p)"),
            Subset::Measure(m) => f.write_str(m),
        }
    }
}

impl Line {
    fn one(key: &'static str, e: Option<Estimate>, note: String) -> Line {
        Line {
            key,
            ours: e.map(|e| vec![(String::new(), e)]).unwrap_or_default(),
            extra: String::new(),
            note,
            range: false,
            undecided: None,
            evidence: Vec::new(),
        }
    }

    /// A line of several estimates, labelled.
    fn many(key: &'static str, ours: Vec<(String, Estimate)>, note: String) -> Line {
        Line {
            ours,
            ..Line::one(key, None, note)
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

    /// Where the line disagrees with the paper: its other estimates ([`Line::evidence`]),
    /// each judged alike, and what they say of where the disagreement lies. None where no
    /// estimate disagrees.
    fn why(&self) -> Option<String> {
        use paper::Verdict;
        let p = paper::get(self.key);
        let judge = |e: &Estimate| p.stated.verdict(e.value, e.stderr, e.converged);
        if self.undecided.is_some()
            || !self
                .ours
                .iter()
                .any(|(_, e)| judge(e) == Verdict::Disagrees)
        {
            return None;
        }
        let mut t = format!("- {} ({}; the paper: {})", p.what, self.shown(), p.shown());
        if self.evidence.is_empty() {
            t.push_str(": no other estimate of it from these runs.");
            return Some(t);
        }
        let shown: Vec<String> = self
            .evidence
            .iter()
            .map(|(k, e)| {
                let v = match judge(e) {
                    Verdict::Disagrees => {
                        format!("disagrees, {:.1} σ", p.stated.deviation(e.value, e.stderr))
                    }
                    v => v.to_string(),
                };
                format!("{k}: {} ({v})", est(Some(*e)))
            })
            .collect();
        let _ = write!(t, ": {}.", shown.join("; "));
        // how far apart two estimates are, in combined standard errors
        let apart = |a: &Estimate, b: &Estimate| {
            (a.value - b.value).abs() / (a.stderr.powi(2) + b.stderr.powi(2)).sqrt()
        };
        let own = self.ours.first().map(|(_, e)| *e);
        let mut why: Vec<String> = Vec::new();
        let sizes: Vec<(usize, Estimate)> = self
            .evidence
            .iter()
            .filter_map(|(k, e)| match k {
                Subset::Size(n) => Some((*n, *e)),
                _ => None,
            })
            .collect();
        if sizes.len() >= 2 {
            why.push(sizes_apart(&sizes, &judge));
        }
        for (k, e) in &self.evidence {
            match (k, judge(e)) {
                (Subset::LowestDecade, Verdict::Agrees) => {
                    let z = own.map_or(f64::NAN, |o| apart(&o, e));
                    why.push(if z > 2.0 {
                        format!(
                            "over the lowest decade of p, nearest φc, it agrees, {z:.1} combined \
                             σ from the fit over all p: the effective exponent drifts with p, \
                             and the paper's value is the one near φc"
                        )
                    } else {
                        format!(
                            "over the lowest decade of p it agrees, but lies {z:.1} combined σ \
                             from the fit over all p: no drift with p resolved"
                        )
                    });
                }
                (Subset::LowestDecade, Verdict::Disagrees) => {
                    why.push("it disagrees over the lowest decade of p too".into())
                }
                (
                    Subset::Implied {
                        lowest_decade: false,
                    },
                    _,
                ) => {
                    if let Some(o) = own {
                        let z = apart(&o, e);
                        why.push(format!(
                            "the other lines' fits {} its value ({z:.1} combined σ apart; they \
                             share its runs, so this checks consistency, not new data)",
                            if z <= 2.0 { "imply" } else { "do not imply" }
                        ));
                    }
                }
                (
                    Subset::Implied {
                        lowest_decade: true,
                    },
                    Verdict::Agrees,
                ) => why.push(
                    "with σy and g fitted over the lowest decade of p it agrees: it follows \
                     their drift with p"
                        .into(),
                ),
                (Subset::Measure(m), Verdict::Agrees) => {
                    why.push(format!("{m} agrees: the disagreement lies in the measure"))
                }
                (Subset::Measure(m), Verdict::Disagrees) => why.push(format!(
                    "{m} disagrees too: the trend of these runs, not its measure, differs from \
                     the paper's"
                )),
                _ => {}
            }
        }
        if !self
            .evidence
            .iter()
            .any(|(_, e)| judge(e) == Verdict::Agrees)
        {
            why.push("no other estimate agrees: the runs differ from the paper here".into());
        }
        let _ = write!(t, " So: {}.", why.join("; "));
        Some(t)
    }

    /// The deviations (in standard errors) of the estimates that can be judged: a converged
    /// error, as the verdict requires.
    fn deviations(&self) -> Vec<f64> {
        if self.undecided.is_some() {
            return Vec::new();
        }
        let stated = paper::get(self.key).stated;
        self.ours
            .iter()
            .filter(|(_, e)| e.value.is_finite() && e.converged && e.stderr.is_finite())
            .map(|(_, e)| stated.deviation(e.value, e.stderr))
            .collect()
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
        if let Some(why) = self.undecided {
            return format!("undecided ({why})");
        }
        if v.len() == 1 && v[0] == Verdict::Disagrees {
            let (_, e) = &self.ours[0];
            return format!("disagrees ({:.1} σ)", stated.deviation(e.value, e.stderr));
        }
        // a decrease that 0 fits as well is not resolved, though nothing contradicts it
        let zero_too = self.ours.iter().all(|(_, e)| {
            e.stderr.is_finite() && paper::Stated::Is(0.0).deviation(e.value, e.stderr) <= 2.0
        });
        if stated.is_a_decrease() && v.iter().all(|x| *x == Verdict::Agrees) && zero_too {
            return "agrees, as does 0 (the decrease is not resolved)".into();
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
    // one exponent of every N, as a note: a finite-size correction shows as exponents that
    // differ between sizes
    let by_n = |f: &dyn Fn(
        &jamflow::analysis::scaling::ExponentsOfN,
    ) -> Option<jamflow::analysis::fit::PowerLawFit>| {
        let v: Vec<String> = s
            .by_n
            .iter()
            .filter_map(|(n, e)| f(e).map(|f| format!("N={n}: {}", est(Some(f.exponent)))))
            .collect();
        if v.len() < 2 {
            String::new()
        } else {
            format!("per N: {}", v.join("; "))
        }
    };
    // the same fit over the lowest decade of p: an effective exponent that drifts with p
    // differs from the fit over all points
    let low_p = |f: &dyn Fn(
        &jamflow::analysis::scaling::ExponentsOfN,
    ) -> Option<jamflow::analysis::fit::PowerLawFit>,
                 rest: String| {
        match f(&s.low_p) {
            Some(f) => {
                let low = format!(
                    "over the lowest decade of p (p ≤ 10 p_min): {}",
                    est(Some(f.exponent))
                );
                if rest.is_empty() {
                    low
                } else {
                    format!("{rest}; {low}")
                }
            }
            None => rest,
        }
    };
    let no_error = |v: f64| Estimate::new(v, f64::NAN);
    // delta phi from jamflow's phi_c, which has a standard error
    let measured_phi_c = s.phi_c_used.1 != "paper" && s.phi_c.is_some_and(|e| e.stderr.is_finite());
    // the exponents against delta phi with phi_c shifted both ways: the paper's is given to
    // four digits with no error (a few 1e-4 move the exponent by about its standard error);
    // an estimate of jamflow's is shifted by its own error. Over the points whose delta phi
    // the shift changes by at most half (one at phi_c itself would dominate a log fit).
    // Returns the note, the two shifted exponents and the fit at phi_c over the same points.
    type DphiFit<'a> = &'a dyn Fn(
        &[&jamflow::analysis::scaling::StatePoint],
        f64,
    ) -> Option<jamflow::analysis::fit::PowerLawFit>;
    let phi_c_shift = |fit: DphiFit| {
        let pc = s.phi_c_used.0;
        let (shift, source) = match s.phi_c {
            Some(e) if measured_phi_c => (e.stderr, "jamflow's φc ± its standard error"),
            _ => (3e-4, "the paper gives φc to four digits, no error"),
        };
        let jammed: Vec<_> = jammed_points(s)
            .into_iter()
            .filter(|p| p.phi - pc > 2.0 * shift)
            .collect();
        let refit = |shift: f64| fit(&jammed, pc + shift).map(|f| f.exponent.value);
        let at_pc = fit(&jammed, pc).map(|f| f.exponent);
        match (refit(-shift), refit(shift)) {
            (Some(lo), Some(hi)) => (
                format!(
                    "{source}; with φc = {:.4} / {:.4}: x = {lo:.3} / {hi:.3}",
                    pc - shift,
                    pc + shift
                ),
                Some((lo, hi)),
                at_pc,
                jammed.len(),
            ),
            _ => (String::new(), None, at_pc, jammed.len()),
        }
    };
    // an exponent against delta phi. With jamflow's phi_c: the fit over the points that
    // phi_c's error leaves at delta phi > 2 sigma (those of the swing), its error the fit's
    // and half the swing in quadrature. phi_c comes from the jamming rates near phi_c, not
    // from p(phi), so the two errors are independent; no swing, no error. With the paper's
    // phi_c, which has no error to propagate: the fit over every jammed point.
    let dphi_exp =
        |f: Option<jamflow::analysis::fit::PowerLawFit>,
         (note, swing, at_pc, points): (String, Option<(f64, f64)>, Option<Estimate>, usize)|
         -> (Option<Estimate>, String, Option<(f64, f64)>) {
            if !measured_phi_c {
                return (exp(f), note, swing);
            }
            let e = at_pc.map(|e| Estimate {
                stderr: match swing {
                    Some((lo, hi)) => e.stderr.hypot(0.5 * (hi - lo).abs()),
                    None => f64::NAN,
                },
                ..e
            });
            let note = format!(
                "{note}; over the {points} points at φ - φc > 2 σ(φc), the error of x adds half \
             that swing in quadrature"
            );
            (e, note, swing)
        };
    let (pressure_vs_dphi, phi_c_note, phi_c_swing) = dphi_exp(
        s.pressure_vs_dphi,
        phi_c_shift(&jamflow::analysis::scaling::pressure_vs_dphi),
    );
    let (flow_strain_vs_dphi, flow_note, flow_swing) = dphi_exp(
        s.flow_strain_vs_dphi,
        phi_c_shift(&jamflow::analysis::scaling::flow_strain_vs_dphi),
    );
    // with the paper's phi_c, which has no error to propagate: undecided where the estimate
    // disagrees but one of its phi_c-shifted values does not, since the choice of phi_c, not
    // the data, then decides the verdict
    let phi_c_decides = |key: &str, e: Option<Estimate>, shifted: Option<(f64, f64)>| {
        let stated = paper::get(key).stated;
        let (e, (lo, hi)) = (e.filter(|_| !measured_phi_c)?, shifted?);
        let within = |v: f64| stated.deviation(v, e.stderr) <= 2.0;
        (!within(e.value) && (within(lo) || within(hi)))
            .then_some("moving φc within its uncertainty moves x to the paper's")
    };
    // the other estimates of an exponent across p: each N alone, and the lowest decade of p
    let sizes_and_low_p = |f: &dyn Fn(
        &jamflow::analysis::scaling::ExponentsOfN,
    ) -> Option<jamflow::analysis::fit::PowerLawFit>| {
        let mut v: Vec<(Subset, Estimate)> = s
            .by_n
            .iter()
            .filter_map(|(&n, e)| Some((Subset::Size(n), f(e)?.exponent)))
            .collect();
        if v.len() < 2 {
            v.clear();
        }
        v.extend(f(&s.low_p).map(|f| (Subset::LowestDecade, f.exponent)));
        v
    };
    // sigma_y / g ~ dphi^x that p ~ dphi^x_p, sigma_y ~ p^x_y and g ~ p^x_g imply:
    // x_p (x_y - x_g), the errors propagated as independent
    let all_p = jamflow::analysis::scaling::ExponentsOfN {
        g_vs_p: s.g_vs_p,
        delta_g_vs_p: s.delta_g_vs_p,
        yield_vs_p: s.yield_vs_p,
        g_tail_vs_p: s.g_tail_vs_p,
    };
    let implied_flow_strain = |e: &jamflow::analysis::scaling::ExponentsOfN| {
        let (xp, xy, xg) = (
            pressure_vs_dphi?,
            e.yield_vs_p?.exponent,
            e.g_vs_p?.exponent,
        );
        let d = xy.value - xg.value;
        Some(Estimate::new(
            xp.value * d,
            ((d * xp.stderr).powi(2) + xp.value.powi(2) * (xy.stderr.powi(2) + xg.stderr.powi(2)))
                .sqrt(),
        ))
    };
    let mut lines = vec![
        Line {
            extra: dphi_note.into(),
            undecided: phi_c_decides("pressure_vs_dphi", pressure_vs_dphi, phi_c_swing),
            ..Line::one(
                "pressure_vs_dphi",
                pressure_vs_dphi,
                format!("{phi_c_note}{}", q("δφ needs φc, which needs runs near φc")),
            )
        },
        Line {
            evidence: sizes_and_low_p(&|e| e.g_vs_p),
            ..Line::one("g_vs_p", exp(s.g_vs_p), {
                // g / sqrt(p) per point: flat where g ~ p^1/2 holds
                let r: Vec<String> = jammed_points(s)
                    .into_iter()
                    .map(|p| {
                        format!(
                            "{:.3} (N={}, φ={:.3})",
                            p.g.value / p.pressure.value.sqrt(),
                            p.n,
                            p.phi
                        )
                    })
                    .collect();
                let per_point = format!("g_avg / √p per point: {}", r.join(", "));
                match low_p(&|e| e.g_vs_p, by_n(&|e| e.g_vs_p)) {
                    n if n.is_empty() => per_point,
                    n => format!("{n}; {per_point}"),
                }
            })
        },
        Line::one(
            "beta_g",
            exp(s.delta_g_vs_p),
            format!(
                "{}{}",
                by_n(&|e| e.delta_g_vs_p),
                q("two sizes and short runs: widths are rough")
            ),
        ),
        Line::one(
            "beta_z",
            exp(s.delta_z_vs_p),
            q("two sizes and short runs: widths are rough"),
        ),
        Line {
            evidence: sizes_and_low_p(&|e| e.yield_vs_p),
            ..Line::one(
                "yield_vs_p",
                exp(s.yield_vs_p),
                low_p(&|e| e.yield_vs_p, by_n(&|e| e.yield_vs_p)),
            )
        },
        Line::many("mean_drop_vs_p", drop_vs_p, String::new()),
        Line::one("yield_over_p", s.yield_over_p, String::new()),
        Line {
            undecided: phi_c_decides("flow_strain_vs_dphi", flow_strain_vs_dphi, flow_swing),
            evidence: [(false, &all_p), (true, &s.low_p)]
                .into_iter()
                .filter_map(|(low, e)| {
                    Some((
                        Subset::Implied { lowest_decade: low },
                        implied_flow_strain(e)?,
                    ))
                })
                .collect(),
            ..Line::one("flow_strain_vs_dphi", flow_strain_vs_dphi, {
                // the exponent the three fits above imply: sigma_y / g ~ p^(x_y - x_g), p ~ dphi^x_p
                let implied = match (pressure_vs_dphi, s.yield_vs_p, s.g_vs_p) {
                    (Some(p), Some(y), Some(g)) => format!(
                        "the fits above imply x_p (x_σy - x_g) = {:.3} × ({:.3} - {:.3}) = {}; \
                     the paper's own 1.1 × (0.95 - 0.5) = 0.495",
                        p.value,
                        y.exponent.value,
                        g.exponent.value,
                        est(implied_flow_strain(&all_p))
                    ),
                    _ => String::new(),
                };
                format!("{implied}; {flow_note}{}", q("δφ from the paper's φc"))
            })
        },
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
        Line::many(
            "drop_exponent",
            s.drop_exponent
                .iter()
                .map(|(n, e)| (format!("N={n}"), *e))
                .collect(),
            "maximum likelihood above the x_min of the σL fit".into(),
        ),
        Line::one("drop_over_branch_vs_p", exp(s.drop_over_branch_vs_p), {
            let g = exp(s.g_vs_p).map_or("n/a".into(), |e| est(Some(e)));
            let of_g = s.drop_branch_over_g.map_or("n/a".into(), |e| est(Some(e)));
            let every = s.consistency_ratio.map_or("n/a".into(), |e| est(Some(e)));
            format!(
                "g_avg's exponent: {g}; the ratio itself over g_avg: {of_g} (Δγ_avg counts \
                     the branches that stress-raising events end, Δσ_avg only the drops; with \
                     every event's stress change, rising ones negative: {every})"
            )
        }),
        Line::many("mean_drop_vs_n", per(&s.mean_drop_vs_n, "φ"), {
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
        }),
        Line::many(
            "mean_branch_vs_n",
            per(&s.mean_branch_vs_n, "φ"),
            q("two sizes"),
        ),
        Line::one("z0", s.z_vs_sqrt_p.map(|f| f.intercept), String::new()),
        Line {
            evidence: {
                // per N and near phi_c, and the weight of the small-g tail alone
                let mut v = sizes_and_low_p(&|e| e.g_tail_vs_p);
                v.extend(s.small_g_weight_vs_p.map(|f| {
                    (
                        Subset::Measure(
                            "the weight of the small-g tail (g below median - 3 Δg) ∝ p^x",
                        ),
                        f.exponent,
                    )
                }));
                v
            },
            ..Line::one("g_tail_vs_p", exp(s.g_tail_vs_p), {
                // the evidence: the ratio per point, by N and rising phi (the paper reads a
                // "slight trend", "quite small", off its figure 3, with no number)
                let per_n: Vec<String> = s
                    .by_n
                    .keys()
                    .map(|&n| {
                        let v: Vec<String> = jammed_points(s)
                            .into_iter()
                            .filter(|p| p.n == n)
                            .map(|p| format!("{:.2}", p.g_tail))
                            .collect();
                        format!("N={n}: {}", v.join(", "))
                    })
                    .collect();
                format!(
                    "unweighted fit: the error is the scatter about the line; std g / Δg per \
                     point, φ rising: {}",
                    per_n.join("; ")
                )
            })
        },
        Line::one(
            "g_small_tail",
            s.small_g_tail_ratio,
            format!(
            "tail: g below median - 3 Δg; states within {:.0}% of a branch before an event removed",
            100.0 * jamflow::analysis::summary::NEAR_EVENT_SHARE
        ),
        ),
        Line {
            extra: format!(" over {} runs", chi4.xi_over_l.len()),
            range: true,
            ..Line::many(
                "xi_over_l",
                chi4.xi_over_l
                    .iter()
                    .map(|(n, x)| (n.clone(), no_error(*x)))
                    .collect(),
                q("windows start at 10 steps (snapshots every 10 steps)"),
            )
        },
        Line::many(
            "h_over_n",
            chi4.h_over_n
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
                    (format!("N={n} ({} runs)", h.len()), Estimate::new(m, se))
                })
                .collect(),
            "mean over the runs of each N (every φ and seed), error their spread / √(count)".into(),
        ),
        Line {
            extra: {
                let m: Vec<String> = chi4
                    .q_at_a_star
                    .iter()
                    .map(|(_, _, _, r)| format!("{:.0}%", 100.0 * r))
                    .collect();
                let runs = m.len();
                let shares = match m.first() {
                    Some(one) if m.iter().all(|x| x == one) => format!("{one} in every run"),
                    _ => m.join(", "),
                };
                format!(
                    ", the lowest and highest of each of {runs} runs (the share of consecutive \
                     windows where a* rises or stays, as the decay of ⟨Q⟩ moves to larger a \
                     with γ: {shares})"
                )
            },
            range: true,
            ..Line::many(
                "q_at_a_star",
                chi4.q_at_a_star
                    .iter()
                    .flat_map(|(n, lo, hi, _)| {
                        [
                            (format!("{n} lowest"), no_error(*lo)),
                            (format!("{n} highest"), no_error(*hi)),
                        ]
                    })
                    .collect(),
                String::new(),
            )
        },
        Line {
            // two sizes do not test the 1/L form the extrapolation assumes
            undecided: (s.phi_c.is_some() && s.phi_c_used.1 == "paper")
                .then_some("too few sizes to test φc(L) = φc + a / L"),
            ..Line::one("phi_c", s.phi_c, {
                let per_l: Vec<String> = s
                    .phi_c_of_l
                    .iter()
                    .map(|p| {
                        let rates: Vec<String> = p
                            .rates
                            .iter()
                            .map(|(phi, r)| format!("{phi:.3}: {r:.0}"))
                            .collect();
                        format!(
                            "N={}: {:.4} ± {:.4}{} (jamming passages per unit strain by φ: {})",
                            p.n,
                            p.phi_c.value,
                            p.phi_c.stderr,
                            if !p.bracketed {
                                ", at the grid's edge: a bound"
                            } else {
                                ""
                            },
                            rates.join(", ")
                        )
                    })
                    .collect();
                let why =
                    q("cannot estimate: needs runs in the intermittent regime at several sizes");
                if per_l.is_empty() {
                    why
                } else {
                    let inf = match (s.phi_c, s.phi_c_used.1.as_str()) {
                        (Some(_), "paper") => format!(
                            "φc(L → ∞) from φc(L) = φc + a / L; two sizes do not test the 1/L \
                         form, so δφ keeps the paper's φc until {} do",
                            jamflow::analysis::scaling::PHI_C_SIZES_FOR_DELTA_PHI
                        ),
                        (Some(_), _) => "φc(L → ∞) from φc(L) = φc + a / L; δφ uses it".into(),
                        (None, _) => {
                            "φc(L → ∞) needs two sizes with the maximum inside their grids".into()
                        }
                    };
                    format!(
                        "φc(L), the maximum of the jamming rate over φ (error: half the grid \
                     spacing there and the maximum's spread under the Poisson noise of the \
                     passage counts, in quadrature): {}; {inf}{why}",
                        per_l.join("; ")
                    )
                }
            })
        },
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
    // the look-elsewhere count: were jamflow's true values the paper's, each judged estimate
    // would still fall beyond z standard errors by noise: both ways of a stated value (4.55%
    // beyond 2), one way at most outside a range, a band or a bound (2.28%: the true value at
    // its edge), Gaussian errors
    let (mut dev, mut rate2, mut rate3) = (Vec::new(), 0.0, 0.0);
    for l in &lines {
        let two_sided = matches!(paper::get(l.key).stated, paper::Stated::Is(_));
        for d in l.deviations() {
            dev.push(d);
            let k = if two_sided { 2.0 } else { 1.0 };
            rate2 += k * 0.02275;
            rate3 += k * 0.00135;
        }
    }
    let beyond = |z: f64| dev.iter().filter(|&&d| d > z).count();
    let _ = writeln!(
        t,
        "\nOf {} estimates with a standard error, {} lie beyond 2 σ of the paper ({} beyond 3 σ). \
         Were every one consistent with the paper, noise alone would put at most {rate2:.1} \
         beyond 2 σ and {rate3:.2} beyond 3 σ (Gaussian errors; both ways of a stated value, \
         one way outside a range, band or bound, the true value at its edge; the estimates \
         share runs, so they are not independent and the count is a guide, not a test); the \
         errors of the paper's own numbers, which it does not state, are not in σ.",
        dev.len(),
        beyond(2.0),
        beyond(3.0),
    );
    let why: Vec<String> = lines.iter().filter_map(Line::why).collect();
    if !why.is_empty() {
        let _ = writeln!(
            t,
            "\nWhere a line disagrees, other estimates of its number from the same runs (one \
             size alone, the lowest decade of p, the value the other lines' fits imply, another \
             measure of the same trend), judged the same way, locate the disagreement:\n\n{}",
            why.join("\n")
        );
    }
    t.push_str(conv);
    t
}

/// A packing fraction kept in units of 1e-4 (the digits of a state point), as the report
/// prints it: three decimals (0.846, 0.900), four where the fourth is set (0.8475).
fn phi_label(key: i64) -> String {
    if key % 10 == 0 {
        format!("{:.3}", key as f64 / 1e4)
    } else {
        format!("{:.4}", key as f64 / 1e4)
    }
}

/// Per analyzed run: its events by the dissipation rule, the smallest stress drop it
/// resolves (sigma_L / dsigma_avg = ln(sigma_L / dsigma_min) - 0.58 for the fitted form, so the
/// ratio measures the resolution too), Delta g (core width) beside the plain std, and whether
/// it is intermittent (marked in figures 5 and 6, left out of the fits and of the collapses of figures 3 and 4).
/// `located` names the analyses of the runs that locate their events when they lie outside
/// `analysis`: their held steps count the rule's false events directly.
pub fn events_section(analysis: &Path, located: &[(String, PathBuf)]) -> Result<String> {
    let mut dirs: Vec<(String, PathBuf)> = std::fs::read_dir(analysis)?
        .flatten()
        .map(|e| e.path())
        .map(|p| {
            (
                p.file_name().unwrap().to_string_lossy().into_owned(),
                p.join("analysis.json"),
            )
        })
        .filter(|(_, p)| p.exists())
        .collect();
    for (name, an) in located {
        if !dirs.iter().any(|(_, p)| p == an) {
            dirs.push((name.clone(), an.clone()));
        }
    }
    dirs.sort();
    let mut t = String::from(
        "\n## Events, resolution and widths per run\n\nEvents: steps that dissipate \
         D = A (sigma_{k-1} + sigma_k) dgamma / 2 - dE > eps_D (steady window); the stress drops \
         are the events that lower the stress. sigma_L / dsigma_avg from the fit, and what the fitted \
         form predicts from the smallest drop resolved alone, ln(sigma_L / dsigma_min) - 0.58. \
         The elastic trapezoid error of D takes both signs and no rearrangement gives D < 0, so \
         the steps with D < -eps_D mirror the elastic steps counted as events (false events), \
         and the 99.9% quantile of -D over D < 0 is the elastic tail eps_D has to clear. Runs \
         that locate their events count them directly: an event step whose branch held to the \
         end of the step crossed no instability. Written a + b: a held steps that ended on the \
         branch (the run's minimum has the branch's energy: elastic steps counted, false \
         events), b that ended in a lower minimum (rearrangements the finite step induced: its \
         affine jump left a basin that still exists).\n\n\
         | run | events | raising sigma | eps_D | false events (mirror) | held steps (located): false + step-induced | elastic tail | smallest drop | sigma_L / dsigma_avg | ln(sigma_L / dsigma_min) - 0.58 | Delta g (IQR/1.349) | std g | intermittent |\n\
         | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
    );
    // (run, mirror events / events) and the runs whose elastic tail is above eps_D
    let mut false_share: Vec<(String, f64)> = Vec::new();
    let mut above = 0;
    // per (N, phi in units of 1e-4, the digits of a state point) at the default strain step,
    // over its seeds: mirror events, events, runs, the largest elastic tail; and over the
    // located runs, (held on the branch, mirror)
    let mut by_state: std::collections::BTreeMap<(usize, i64), (usize, usize, usize, f64)> =
        Default::default();
    let mut located_check = (0, 0);
    let dgamma = jamflow::protocol::aqs::AqsParams::default().dgamma;
    // sigma_L / dsigma_avg measured and predicted by the fitted form from the smallest drop
    let (mut measured, mut predicted) = (Vec::new(), Vec::new());
    for (name, an) in dirs {
        let a = jamflow::analysis::summary::read_analysis(&an)?;
        let pl = &a.plasticity;
        if a.run.events > 0 {
            false_share.push((
                name.clone(),
                a.run.mirror_events as f64 / a.run.events as f64,
            ));
        }
        above += usize::from(a.run.events > 0 && a.run.elastic_tail > a.run.dissipation_threshold);
        // the located runs repeat a seed's trajectory: counted in the check below only
        if a.run.events > 0
            && (a.run.dgamma / dgamma - 1.0).abs() < 1e-9
            && !a.jamming.intermittent
            && a.located.is_none()
        {
            let e = by_state
                .entry((a.run.n, (a.run.phi * 1e4).round() as i64))
                .or_default();
            e.0 += a.run.mirror_events;
            e.1 += a.run.events;
            e.2 += 1;
            e.3 = e.3.max(a.run.elastic_tail);
        }
        if let Some(l) = a.located.as_ref() {
            if let Some(r) = l.held_rearranged {
                located_check.0 += l.held - r;
                located_check.1 += a.run.mirror_events;
            }
        }
        if let (Some(m), Some(p)) = (
            pl.sigma_l_over_mean_drop,
            pl.sigma_l_over_mean_drop_predicted,
        ) {
            if m.value.is_finite() && p.is_finite() {
                measured.push(m.value);
                predicted.push(p);
            }
        }
        let _ = writeln!(
            t,
            "| {} | {} | {} | {:.1e} | {} | {} | {:.1e} | {:.2e} | {} | {} | {} | {:.3e} | {} |",
            name,
            a.run.events,
            a.run.stress_raising_events,
            a.run.dissipation_threshold,
            a.run.mirror_events,
            a.located
                .as_ref()
                .map_or("n/a".into(), |l| format!("{} of {}", held(l), l.events)),
            a.run.elastic_tail,
            pl.smallest_drop,
            est(pl.sigma_l_over_mean_drop),
            pl.sigma_l_over_mean_drop_predicted
                .map_or("n/a".into(), |v| format!("{v:.2}")),
            est(Some(a.g_core.width)),
            a.g.std.value,
            if a.jamming.intermittent {
                format!("yes ({:.2}% flowing)", 100.0 * a.jamming.unjammed_fraction)
            } else {
                "no".into()
            },
        );
    }
    let (m_measured, m_predicted) = {
        let mut m = measured.clone();
        let mut p = predicted.clone();
        m.sort_by(f64::total_cmp);
        p.sort_by(f64::total_cmp);
        (m.get(m.len() / 2).copied(), p.get(p.len() / 2).copied())
    };
    let below = measured
        .iter()
        .zip(&predicted)
        .filter(|(m, p)| m < p)
        .count();
    // the reading holds only where most runs fall short of the prediction
    if let (Some(mm), Some(mp), true) = (m_measured, m_predicted, 2 * below > measured.len()) {
        let _ = writeln!(
            t,
            "\nsigma_L / dsigma_avg: median {mm:.2} over {} runs, against {mp:.2} that the fitted \
             form P ~ dsigma^-1 exp(-dsigma / sigma_L) predicts when cut at each run's smallest \
             drop (lower in {below} runs): the runs have fewer small drops than a dsigma^-1 \
             regime reaching down to the smallest one would give, so the ratio is set by where \
             that regime ends, above the resolution, more than by the resolution itself.",
            measured.len(),
        );
    }
    let worst = false_share.iter().max_by(|a, b| a.1.total_cmp(&b.1));
    if let Some((worst, share)) = worst.filter(|_| above > 0) {
        let _ = writeln!(
            t,
            "\nThe elastic tail is above eps_D in {above} of the {} runs with events: eps_D \
             was calibrated at N = 100 and 400, and the tail grows with N and phi (the column \
             above; a longer run reaches further into the tail at the same quantile too). The \
             mirror counts say what that costs: false events are at most {:.1}% of a run's \
             events ({worst}); each splits a branch, so the event count is high and Delta \
             gamma_avg low by about that fraction.",
            false_share.len(),
            100.0 * share
        );
    }
    if located_check.0 + located_check.1 > 0 {
        let _ = writeln!(
            t,
            "\nThe mirror estimate against a direct count: of the events located by the runs \
             that locate theirs, {} event steps held on their branch to the end of the step \
             (elastic steps counted as events), against {} mirror events. {}",
            located_check.0,
            located_check.1,
            if located_check.0.abs_diff(located_check.1) as f64
                <= 2.0 * ((located_check.0 + located_check.1) as f64).sqrt()
            {
                "They agree within their Poisson errors: the elastic D is as likely positive \
                 as negative, so the mirror count measures the false events."
            } else {
                "They differ beyond their Poisson errors: the mirror count misjudges the \
                 false events."
            }
        );
    }
    if !by_state.is_empty() {
        let _ = writeln!(
            t,
            "\nFalse events per state point (the default dgamma, steady, jammed runs; \
             seeds summed): eps_D per N. If the elastic tail outgrew eps_D with N, the false \
             share would grow with N at fixed phi.\n\n\
             | N | phi | runs | events | mirror | false share | largest elastic tail |\n\
             | --- | --- | --- | --- | --- | --- | --- |"
        );
        for ((n, phi), (mirror, events, runs, tail)) in &by_state {
            let share = if *mirror == 0 {
                // the one-sided 68% Poisson bound of a count of zero, -ln 0.32
                format!("< {:.1}%", 100.0 * 1.14 / *events as f64)
            } else {
                // the Poisson error of the mirror count
                let (m, e) = (*mirror as f64, *events as f64);
                format!("{:.1}% ± {:.1}%", 100.0 * m / e, 100.0 * m.sqrt() / e)
            };
            let _ = writeln!(
                t,
                "| {n} | {} | {runs} | {events} | {mirror} | {share} | {tail:.1e} |",
                phi_label(*phi)
            );
        }
        // (N, mirror, events) of each phi
        let mut phis: std::collections::BTreeMap<i64, Vec<(f64, f64, f64)>> = Default::default();
        for ((n, phi), (mirror, events, _, _)) in &by_state {
            phis.entry(*phi)
                .or_default()
                .push((*n as f64, *mirror as f64, *events as f64));
        }
        let groups: Vec<Vec<(f64, f64, f64)>> = phis.values().cloned().collect();
        if let Some(f) = jamflow::analysis::fit::fit_rate_slope(&groups) {
            let (a, se) = (f.slope.value, f.slope.stderr);
            // each phi alone, and those whose share moves with N beyond 2 sigma
            let (mut each, mut moving) = (Vec::new(), Vec::new());
            for (phi, g) in &phis {
                if let Some(s) = jamflow::analysis::fit::fit_rate_slope(std::slice::from_ref(g)) {
                    let (v, e) = (s.slope.value, s.slope.stderr);
                    let phi = phi_label(*phi);
                    each.push(format!("{phi}: {v:.2} ± {e:.2}"));
                    if v.abs() > 2.0 * e {
                        moving.push(format!("{phi} ({v:.2} ± {e:.2})"));
                    }
                }
            }
            let _ = writeln!(
                t,
                "\nThe false share against N at fixed phi, share ∝ N^a, by maximum likelihood \
                 on the mirror counts (Poisson, one a and a prefactor per phi, {} values of \
                 phi): a = {a:.2} ± {se:.2} (Pearson chi2 = {:.1} for {} degrees of freedom; \
                 each phi alone: {}). {}{}",
                f.groups,
                f.chi2,
                f.dof,
                each.join(", "),
                if a.abs() <= 2.0 * se {
                    format!(
                        "The common slope resolves no N dependence (within 2 σ of 0) and \
                         allows none steeper than N^{:.2} (a + 2 σ).",
                        a + 2.0 * se
                    )
                } else if a > 0.0 {
                    "The share grows with N: eps_D would need an N term.".into()
                } else {
                    "The share falls with N.".into()
                },
                if moving.is_empty() {
                    String::new()
                } else {
                    format!(
                        " Alone, the share moves with N beyond 2 σ at phi = {}.",
                        moving.join(", ")
                    )
                }
            );
        }
        // the phi dependence, pooled over N
        let pooled: Vec<String> = phis
            .iter()
            .map(|(phi, v)| {
                let (m, e) = v.iter().fold((0.0, 0.0), |(m, e), p| (m + p.1, e + p.2));
                format!("{}: {:.1}%", phi_label(*phi), 100.0 * m / e)
            })
            .collect();
        let _ = writeln!(
            t,
            "\nThe false share by phi, pooled over N: {}.",
            pooled.join(", ")
        );
    }
    Ok(t)
}

/// The held steps of a run that located its events: "a + b", a that ended on the branch and
/// b in a lower minimum (false events, and rearrangements the finite step induced).
fn held(l: &jamflow::analysis::located::Located) -> String {
    match l.held_rearranged {
        Some(r) => format!("{} + {r}", l.held - r),
        None => format!("{} (split unknown: an older table)", l.held),
    }
}

/// The strain-step study: per dgamma, the drop, branch and yield statistics stepped and
/// located below the step (the runs locate their events), and the KS test of P(dsigma)
/// against the dgamma = 5e-5 run. Reads each run's `analysis.json` (`located`, parallel to
/// the runs that locate their events, in plan order) and its `events.csv`, which the compact
/// results hold too.
pub fn convergence(
    located: &[PathBuf],
    run_dirs: &[PathBuf],
    runs: &[AqsRun],
    pending: &[AqsRun],
) -> Result<String> {
    let with_location: Vec<(&AqsRun, &PathBuf)> = runs
        .iter()
        .zip(run_dirs)
        .filter(|(r, _)| r.locate())
        .collect();
    anyhow::ensure!(
        located.len() == with_location.len(),
        "{} analyses for {} runs that locate their events",
        located.len(),
        with_location.len()
    );
    let study: Vec<((&AqsRun, &PathBuf), &PathBuf)> = with_location
        .into_iter()
        .zip(located)
        .filter(|((r, _), _)| r.group == Group::Convergence)
        .collect();
    let conv: Vec<&AqsRun> = study.iter().map(|((r, _), _)| *r).collect();
    if conv.is_empty() {
        let waiting = pending.iter().any(|r| r.group == Group::Convergence);
        return Ok(format!(
            "\nStrain-step study: not in these results{}.\n",
            if waiting {
                " (its runs are pending)"
            } else {
                ""
            }
        ));
    }
    let mut rows = Vec::new();
    for ((r, dir), an) in &study {
        let a = jamflow::analysis::summary::read_analysis(an)?;
        // the steady window's stress drops, from events.csv (index = step in these runs)
        let ev = jamflow::run::table::Table::read(&dir.join("events.csv"))?;
        let (step, drop, rising): (Vec<u64>, Vec<f64>, Vec<u8>) = (
            ev.column("step")?,
            ev.column("stress_drop")?,
            ev.column("raises_stress")?,
        );
        let first = a.steady.first as u64;
        let drops: Vec<f64> = (0..step.len())
            .filter(|&k| step[k] > first && rising[k] == 0)
            .map(|k| drop[k])
            .collect();
        rows.push((r.dgamma, a, drops));
    }
    let reference_dg = rows
        .iter()
        .find(|r| (r.0 - 5e-5).abs() < 1e-12)
        .or(rows.get(rows.len() / 2))
        .map(|r| r.0);
    let reference = rows
        .iter()
        .find(|r| Some(r.0) == reference_dg)
        .map(|r| r.2.clone())
        .unwrap_or_default();
    let mut t = format!(
        "\nStrain-step study (N = {}, phi = {}, the same strain, every event located below the \
         step to 1e-3 dgamma, `aqs.locate_events`): stepped statistics use the minima of the \
         steps; located ones the bracket [gamma_-, gamma_+] of each instability. Held: event \
         steps whose branch held to the end of the step, a + b: a ended on the branch (elastic \
         steps counted), b in a lower minimum (rearrangements the finite step induced). \
         Drop shift: the median of located minus stepped drop, in units of g_avg dgamma (1 on \
         straight branches). Lift: the median of sigma(gamma_-) - sigma_(k-1), the top of a \
         branch above its last stepped minimum, in units of g_avg dgamma (1/2 on straight \
         branches). KS p of P(dsigma) against dgamma = 5e-5 (or the middle step).\n\n\
         | dgamma | events | held | dsigma_avg stepped | dsigma_avg located | smallest drop stepped / located | drop shift / (g dgamma) | dgamma_avg stepped | dgamma_avg located | sigma_y (branch tops) | lift / (g dgamma) | softened branches | KS p |\n\
         | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
        conv[0].n, conv[0].phi
    );
    let e = |x: Estimate| format!("{:.3e} ± {:.1e}", x.value, x.stderr);
    for (dg, a, drops) in &rows {
        let pl = &a.plasticity;
        let ks = if Some(*dg) == reference_dg {
            "— (the reference)".to_string()
        } else if reference.is_empty() || drops.is_empty() {
            "n/a".to_string()
        } else {
            format!("{:.3}", ks_two_sample(drops, &reference).1)
        };
        let located = a.located.as_ref();
        let l = |f: &dyn Fn(&jamflow::analysis::located::Located) -> String| {
            located.map_or("n/a".to_string(), f)
        };
        let _ = writeln!(
            t,
            "| {dg:e} | {} | {} | {} | {} | {:.1e} / {} | {} | {} | {} | {} | {} | {} | {ks} |",
            a.run.events,
            l(&held),
            e(pl.stress_drop.mean),
            l(&|x| e(x.stress_drop.mean)),
            pl.smallest_drop,
            l(&|x| format!("{:.1e}", x.smallest_drop)),
            l(&|x| format!("{:.2}", x.drop_shift_median / x.expected_shift)),
            e(pl.branch_length.mean),
            l(&|x| e(x.branch_length.mean)),
            e(pl.yield_stress.mean),
            l(&|x| format!("{:.2}", x.yield_shift_median / x.expected_shift)),
            l(&|x| format!("{:.0}%", 100.0 * x.softened_fraction)),
        );
    }
    // what halving the step from the reference changes (the finest step against it)
    let fine = rows
        .iter()
        .filter(|r| Some(r.0) < reference_dg)
        .min_by(|a, b| a.0.total_cmp(&b.0));
    let coarse = rows.iter().find(|r| Some(r.0) == reference_dg);
    if let (Some((dg_f, f, _)), Some((dg_c, c, _))) = (fine, coarse) {
        let change = |what: &str, x: Estimate, y: Estimate| {
            let d = x.value - y.value;
            let sd = (x.stderr.powi(2) + y.stderr.powi(2)).sqrt();
            format!(
                "{what} {:+.0}% ({:.1} σ)",
                100.0 * d / y.value,
                (d / sd).abs()
            )
        };
        let (pf, pc) = (&f.plasticity, &c.plasticity);
        let _ = writeln!(
            t,
            "\nFrom dgamma = {dg_c:e} to {dg_f:e}: events {:+.0}% (eps_D scales as dgamma^3, so \
             the finer step also resolves smaller events), {}, {}, {}. A change beyond 2 σ is \
             a bias of the coarser step that the finer one removes, at least in part.",
            100.0 * (f.run.events as f64 - c.run.events as f64) / c.run.events as f64,
            change("dsigma_avg", pf.stress_drop.mean, pc.stress_drop.mean),
            change("dgamma_avg", pf.branch_length.mean, pc.branch_length.mean),
            change("sigma_y", pf.yield_stress.mean, pc.yield_stress.mean),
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
    /// The MD runs of the plan without results yet (`--from`), by name.
    pub md_pending: &'a [String],
    /// The directory of `scaling.json`.
    pub scaling: &'a Path,
    /// The `analysis.json` of each run that locates its events (the strain-step study and
    /// the audit), in plan order.
    pub located_analyses: &'a [PathBuf],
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
        let conv = convergence(
            self.located_analyses,
            self.run_dirs,
            self.runs,
            self.pending,
        )?;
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
            "## Runs\n\n| N | phi | seed | dgamma | steps | group |\n| --- | --- | --- | --- | --- | --- |"
        );
        for r in self.runs {
            let _ = writeln!(
                md,
                "| {} | {} | {} | {:e} | {} | {:?} |",
                r.n, r.phi, r.seed, r.dgamma, r.steps, r.group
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
            let held: Vec<String> = self
                .runs
                .iter()
                .filter(|r| super::plan::held_back(r, self.pending))
                .map(|r| r.name())
                .collect();
            if !held.is_empty() {
                let _ = writeln!(
                    md,
                    "\nHeld back from the analysis until their size's grid near φc is whole (a \
                     partial grid puts the maximum of the jamming rate between the runs that are \
                     in): {}.",
                    held.join(", ")
                );
            }
        }
        let _ = writeln!(
            md,
            "\n## The paper's numbers beside jamflow's\n\nErrors are one standard error: blocked \
             means where blocking converged, else the spread of independent seeds of the state \
             point (sd / sqrt(seeds), floored at the runs' own blocked bounds, sqrt(sum \
             se_i^2) / seeds, since a few seeds can agree by chance); a single run whose \
             blocking did not converge is marked as a lower bound. Fit errors are scaled by \
             sqrt(chi2_red) when it exceeds 1; an exponent against δφ from jamflow's φc is fitted \
             over the points at φ - φc > 2 σ(φc) and adds, in quadrature, half its swing under \
             φc ± its error. Delta g \
             is the core width IQR / 1.349 of P(g); xi / L = sqrt(h / N) (h = xi^2 counts \
             discs, so xi is in units of the mean disc spacing, L / sqrt(N); in d, L^2 / N = \
             1.3 to 1.4 here); events are steps that dissipate D > eps_D. Verdict: agrees \
             when within two standard errors of the paper's value (of its range; below its \
             bound; \"≈ x\" also allows 20% of x; a value inside needs no error), disagrees \
             beyond that, undecided when the error is unknown or only a lower bound, or when a \
             line says why; a line of several estimates counts those that agree.\n\n{}",
            table(&s, self.quick, &conv, &Chi4Readings::of(self.main_runs)?)
        );
        let located: Vec<(String, PathBuf)> = self
            .runs
            .iter()
            .filter(|r| r.locate())
            .map(|r| r.name())
            .zip(self.located_analyses.iter().cloned())
            .collect();
        md.push_str(&events_section(self.analysis, &located)?);
        if !s.notes.is_empty() {
            let _ = writeln!(md, "\nWhat these runs cannot support:\n");
            for n in &s.notes {
                let _ = writeln!(md, "- {n}");
            }
        }
        md.push_str(&super::md_report::md_section(
            self.md_dirs,
            self.main_runs,
            self.md_pending,
        )?);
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
    fn a_phi_key_prints_three_decimals_and_a_fourth_where_set() {
        let key = |phi: f64| (phi * 1e4).round() as i64;
        assert_eq!(phi_label(key(0.846)), "0.846");
        assert_eq!(phi_label(key(0.9)), "0.900");
        assert_eq!(phi_label(key(0.8475)), "0.8475");
        assert_ne!(key(0.8475), key(0.848));
    }

    #[test]
    fn a_line_judges_each_estimate_and_counts_the_agreeing_ones() {
        let e = |v: f64, se: f64| Estimate::new(v, se);
        // the paper's g ~ p^0.5: 0.52 +- 0.02 agrees, 0.6 +- 0.02 does not
        let mut l = Line::many(
            "g_vs_p",
            vec![
                ("N=900".into(), e(0.52, 0.02)),
                ("N=1600".into(), e(0.6, 0.02)),
            ],
            String::new(),
        );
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
        assert!(l.deviations().is_empty(), "no error: not judged");
        // one estimate outside: how far, in standard errors
        let l = Line::one("g_vs_p", Some(e(0.55, 0.02)), String::new());
        assert_eq!(l.verdict(), "disagrees (2.5 σ)");
    }

    #[test]
    fn a_disagreeing_line_says_which_other_estimates_agree() {
        let e = |v: f64, se: f64| Estimate::new(v, se);
        // the why of `l` with `evidence`, checked to hold each of `want`
        let says = |l: &mut Line, evidence: Vec<(Subset, Estimate)>, want: &[&str]| {
            l.evidence = evidence;
            let why = l.why().unwrap();
            for w in want {
                assert!(why.contains(w), "{w}: {why}");
            }
            why
        };
        let mut l = Line::one("g_vs_p", Some(e(0.55, 0.02)), String::new());
        assert_eq!(
            l.why().unwrap(),
            "- g_avg ∝ p^x (0.550 ± 0.020; the paper: 0.5): no other estimate of it from these runs."
        );
        // the smallest size alone off, and off the others; the lowest decade on the paper's
        // value but within the pooled fit's errors: no drift claimed
        let why = says(
            &mut l,
            vec![
                (Subset::Size(900), e(0.6, 0.02)),
                (Subset::Size(1600), e(0.51, 0.02)),
                (Subset::Size(2500), e(0.5, 0.02)),
                (Subset::LowestDecade, e(0.52, 0.03)),
            ],
            &[
                "N=900 alone: 0.600 ± 0.020 (disagrees, 5.0 σ); N=1600 alone: 0.510 ± 0.020 (agrees)",
                "the sizes differ (χ² = ",
                "N = 900 disagrees and N = 1600, 2500 agree: the smallest size carries it",
                "over the lowest decade of p it agrees, but lies 0.8 combined σ from the fit over all p: no drift",
            ],
        );
        assert!(!why.contains("no other estimate agrees"), "{why}");
        // the largest size off
        says(
            &mut l,
            vec![
                (Subset::Size(900), e(0.5, 0.01)),
                (Subset::Size(2500), e(0.6, 0.01)),
            ],
            &["N = 2500 disagrees and N = 900 agrees: the largest size carries it"],
        );
        // sizes that agree with each other carry nothing apart, whatever their verdicts;
        // a lowest decade away from the pooled fit is a drift
        says(
            &mut l,
            vec![
                (Subset::Size(900), e(0.54, 0.01)),
                (Subset::Size(1600), e(0.545, 0.03)),
                (Subset::LowestDecade, e(0.5, 0.01)),
            ],
            &[
                "the sizes agree with each other (χ² = 0.0 for 1 degrees of freedom): no one size carries it",
                "combined σ from the fit over all p: the effective exponent drifts with p",
            ],
        );
        // every route off: said so; an estimate without an error is not counted as off
        let why = says(
            &mut l,
            vec![
                (Subset::Size(900), e(0.6, 0.01)),
                (Subset::Size(1600), e(0.7, 0.01)),
                (Subset::LowestDecade, e(0.6, 0.02)),
                (Subset::Measure("another measure"), e(0.7, f64::NAN)),
            ],
            &[
                "though each alone disagrees",
                "it disagrees over the lowest decade of p too",
                "another measure: 0.700 (no error) (undecided",
                "no other estimate agrees",
            ],
        );
        assert!(!why.contains("another measure disagrees"), "{why}");
        // an agreeing line, or one left undecided, needs no why
        assert!(Line::one("g_vs_p", Some(e(0.51, 0.02)), String::new())
            .why()
            .is_none());
        l.undecided = Some("a reason");
        assert!(l.why().is_none());
    }
}
