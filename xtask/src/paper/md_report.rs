//! The report's MD section (figures 9 and 10, and a test of the paper's conjecture): chi_m per
//! state point with its jackknife error (the mean over its seeds), the plateau and crossover
//! rate of each rate scan, how they scale with N, chi_m(phi), walls against Lees-Edwards
//! against AQS, the damping scan (is inertia why Lees-Edwards MD lies above AQS?), shear
//! localisation from the velocity profiles, and Ono et al.'s correlation length.

use super::plan::{MD_SNAP_STRAIN, PAPER_DAMPING};
use anyhow::Result;
use jamflow::analysis::distribution::Estimate;
use jamflow::analysis::fit::{fit_line, fit_power_law, PowerLawFit};
use jamflow::analysis::md::{
    agree, crossover_rate, plateau, Plateau, ProfileBlocks, RatePoint, SLOW_FRACTION,
};
use jamflow::figures::md::{load_md, MdPoint, A_MD};
use jamflow::observables::chi4::Chi4Result;
use jamflow::protocol::md::Boundary;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Where `cargo xtask paper` puts the passes of chi4 for the jackknife error of chi_m, inside
/// a run directory (and its compact results): `<k>/chi4.json`, window origins from the start
/// of block k on.
pub const CHI4_BLOCKS_DIR: &str = "chi4_blocks";

/// The MD run's velocity profile in blocks of strain ([`ProfileBlocks`]), beside its
/// profile.csv (and in its compact results, instead of it).
pub const PROFILE_BLOCKS: &str = "profile_blocks.json";

/// A time-averaged profile whose slow share ([`jamflow::analysis::md::BlockProfile::slow_share`])
/// reaches this is called localised: a quarter of the gap or more sheared at less than half
/// the mean rate, as a band no wider than three quarters of the gap leaves it. A linear
/// profile gives 0; one slow bin gap in seven (the N = 400 boxes' resolution) stays below.
pub const LOCALISED_SHARE: f64 = 0.25;

/// The rate of the paper's phi scan and of Ono et al.'s lowest rate, in 1/time.
const RATE_1E4: f64 = 1e-4;

/// Ono et al.'s correlation length at their lowest rate 1e-4 ("on the order of 3"), in d.
const ONO_XI: f64 = 3.0;

/// The chi4 results of the jackknife blocks of the run (or compact results) in `dir`, in
/// block order; empty when it has none.
pub fn read_chi4_blocks(dir: &Path) -> Result<Vec<Chi4Result>> {
    let d = dir.join(CHI4_BLOCKS_DIR);
    let mut v = Vec::new();
    for k in 0.. {
        let f = d.join(k.to_string()).join("chi4.json");
        if !f.exists() {
            break;
        }
        v.push(jamflow::run::chi4::read(&f)?);
    }
    Ok(v)
}

/// chi_m = chi4(gamma_m, a = A_MD) with its error: of one run (a jackknife error) or the
/// mean of a state point's seeds ([`ChiM::of_runs`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ChiM {
    /// gamma_m.
    pub gamma: f64,
    /// chi_m, and its standard error (NaN without blocks).
    pub value: Estimate,
    /// gamma_m at the first or last window: chi_m is then a lower bound.
    pub bound: bool,
}

impl ChiM {
    /// chi_m of `result`, the chi4 of the run in `dir`, with the error from its blocks when
    /// it has them. The blocks' own chi_m (one a, the same windows) must be `result`'s to
    /// 1e-9 relative: the grids differ only by the rounding of a.
    pub fn of(result: &Chi4Result, dir: &Path) -> Result<Option<ChiM>> {
        let Some(p) = result.slice_peak_at_a(A_MD) else {
            return Ok(None);
        };
        let jk = jamflow::analysis::chi4::chi_m_jackknife(&read_chi4_blocks(dir)?, A_MD)?;
        if let Some(e) = jk {
            anyhow::ensure!(
                (e.value - p.chi4).abs() <= 1e-9 * p.chi4.abs(),
                "{}: chi_m of its chi4 blocks {} is not that of chi4.json {}: remake them",
                dir.display(),
                e.value,
                p.chi4
            );
        }
        Ok(Some(ChiM {
            gamma: p.gamma,
            value: Estimate::new(p.chi4, jk.map_or(f64::NAN, |e| e.stderr)),
            bound: p.at_edge,
        }))
    }

    /// chi_m of the seeds of one state point, each run's chi4 with its directory: each
    /// run's chi_m ([`ChiM::of`]) and their [`ChiM::mean`], so a state point of several seeds
    /// has the bias of one run's peak, as one of a single seed has (the peak of their merged
    /// chi4 would have a smaller bias). Runs without chi4 at a = [`A_MD`] are left out;
    /// None if every run is.
    pub fn of_runs<'a>(
        runs: impl IntoIterator<Item = (&'a Chi4Result, &'a Path)>,
    ) -> Result<Option<ChiM>> {
        let mut seeds = Vec::new();
        for (r, d) in runs {
            seeds.extend(ChiM::of(r, d)?);
        }
        Ok((!seeds.is_empty()).then(|| ChiM::mean(&seeds)))
    }

    /// The mean of k independent seeds' chi_m (at least one): gamma_m and chi_m averaged
    /// (unweighted: a jackknife error grows with its value and is itself uncertain by about a
    /// quarter), the error the larger of sqrt(sum of the seeds' squared errors) / k (NaN if
    /// one has none) and their spread sd / sqrt(k), as the AQS table combines seeds; a bound
    /// if one is.
    pub fn mean(seeds: &[ChiM]) -> ChiM {
        let k = seeds.len() as f64;
        let sum = |f: &dyn Fn(&ChiM) -> f64| seeds.iter().map(f).sum::<f64>();
        let m = sum(&|c| c.value.value) / k;
        let propagated = sum(&|c| c.value.stderr.powi(2)).sqrt() / k;
        let spread = if seeds.len() > 1 {
            (sum(&|c| (c.value.value - m).powi(2)) / (k - 1.0) / k).sqrt()
        } else {
            0.0
        };
        // NaN stays NaN: f64::max would drop it
        let err = if propagated < spread {
            spread
        } else {
            propagated
        };
        ChiM {
            gamma: sum(&|c| c.gamma) / k,
            value: Estimate::new(m, err),
            bound: seeds.iter().any(|c| c.bound),
        }
    }

    /// `12.3 ± 0.4`, `≥ 12.3` for a bound, `12.3 (no error)`.
    pub fn shown(&self) -> String {
        let (v, e) = (self.value.value, self.value.stderr);
        if self.bound {
            format!("≥ {v:.3}")
        } else if e.is_finite() {
            format!("{v:.3} ± {e:.3}")
        } else {
            format!("{v:.3} (no error)")
        }
    }

    /// The value when it is one (not a bound) with a finite error.
    fn estimate(&self) -> Option<Estimate> {
        (!self.bound && self.value.stderr.is_finite()).then_some(self.value)
    }
}

/// What the report calls MD boundaries.
pub fn boundary_label(b: Boundary) -> &'static str {
    match b {
        Boundary::Walls => "walls",
        Boundary::LeesEdwards => "Lees-Edwards",
    }
}

/// `0.12`, or `n/a` for NaN.
fn f2(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.2}")
    } else {
        "n/a".into()
    }
}

/// `1.234 ± 0.056`, `1.234 (no error)`, or `n/a`.
fn pm(e: Estimate) -> String {
    if !e.value.is_finite() {
        "n/a".into()
    } else if e.stderr.is_finite() {
        format!("{:.3} ± {:.3}", e.value, e.stderr)
    } else {
        format!("{:.3} (no error)", e.value)
    }
}

/// Whether `e` agrees with `want` (within two standard errors), as a phrase.
fn judged(e: Estimate, want: f64) -> &'static str {
    if !e.stderr.is_finite() {
        "undecided (no error)"
    } else if (e.value - want).abs() < 2.0 * e.stderr {
        "agrees"
    } else {
        "disagrees"
    }
}

/// The mean of `x` and its standard error (the sample deviation over sqrt(len); NaN for an
/// empty `x`).
fn mean_and_error(x: &[f64]) -> Estimate {
    let k = x.len() as f64;
    let m = x.iter().sum::<f64>() / k;
    let sd = (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (k - 1.0)).sqrt();
    Estimate::new(m, sd / k.sqrt())
}

/// One MD state point (its seeds' runs) as the section reads it.
#[derive(Clone, Debug)]
pub struct Row {
    pub n: usize,
    pub phi: f64,
    pub boundary: Boundary,
    pub rate: f64,
    /// Contact damping b, in sqrt(m k).
    pub damping: f64,
    /// The seeds of its runs.
    pub seeds: Vec<u64>,
    /// chi_m at a = A_MD ([`ChiM::of_runs`]).
    pub chi: Option<ChiM>,
    /// xi = sqrt(h) at the absolute maximum of chi4 over a and gamma, the runs' mean (NaN
    /// without one; [`MdPoint::xi_peak`]).
    pub xi_peak: f64,
    /// The slow share of each run's steady time-averaged velocity profile (empty without
    /// profiles).
    pub slow_runs: Vec<f64>,
    /// The mean slow share of the block profiles of all runs, with its standard error over
    /// the blocks.
    pub slow_blocks: Estimate,
}

impl Row {
    /// The row of a state point: chi_m by [`ChiM::of_runs`], the slow shares from every
    /// run's profile blocks (none unless each has them).
    fn of_point(p: &MdPoint) -> Result<Row> {
        let mut blocks = Vec::new();
        for d in &p.dirs {
            let f = d.join(PROFILE_BLOCKS);
            if !f.exists() {
                blocks.clear();
                break;
            }
            blocks.push(serde_json::from_str::<ProfileBlocks>(
                &std::fs::read_to_string(f)?,
            )?);
        }
        let shares: Vec<f64> = blocks
            .iter()
            .flat_map(|b| &b.blocks)
            .map(|x| x.slow_share(SLOW_FRACTION))
            .filter(|x| x.is_finite())
            .collect();
        Ok(Row {
            n: p.n,
            phi: p.phi,
            boundary: p.boundary,
            rate: p.rate,
            damping: p.damping,
            seeds: p.seeds.clone(),
            chi: ChiM::of_runs(p.runs.iter().zip(p.dirs.iter().map(PathBuf::as_path)))?,
            xi_peak: p.xi_peak(),
            slow_runs: blocks
                .iter()
                .map(|b| b.whole().map_or(f64::NAN, |w| w.slow_share(SLOW_FRACTION)))
                .collect(),
            slow_blocks: mean_and_error(&shares),
        })
    }

    /// The mean slow share of the runs' time-averaged profiles (NaN without them).
    fn slow_whole(&self) -> f64 {
        self.slow_runs.iter().sum::<f64>() / self.slow_runs.len() as f64
    }

    /// chi_m as the tables show it ([`ChiM::shown`]), with the number of seeds where it is
    /// more than one.
    fn chi_shown(&self) -> String {
        self.chi.map_or("n/a".into(), |k| {
            if self.seeds.len() > 1 {
                format!("{} ({} seeds)", k.shown(), self.seeds.len())
            } else {
                k.shown()
            }
        })
    }

    /// The state point's point of its rate scan: chi_m with an error, gamma_m inside the
    /// grid.
    fn rate_point(&self) -> Option<RatePoint> {
        Some(RatePoint {
            rate: self.rate,
            chi_m: self.chi?.estimate()?,
        })
    }
}

/// The distinct `key`s of `items`, in order of first appearance.
fn distinct<T, K: PartialEq>(items: &[T], key: impl Fn(&T) -> K) -> Vec<K> {
    let mut keys = Vec::new();
    for r in items {
        let k = key(r);
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    keys
}

/// The AQS chi_m at N = `n` and `phi`, when it is a value with an error.
fn aqs_at(aqs: &[(usize, f64, ChiM)], n: usize, phi: f64) -> Option<Estimate> {
    aqs.iter()
        .find(|x| (x.0, x.1) == (n, phi))
        .and_then(|x| x.2.estimate())
}

/// A rate scan: the runs of one N, phi and boundary, their plateau and crossover rate.
#[derive(Clone, Debug)]
pub struct Scan {
    pub n: usize,
    pub phi: f64,
    pub boundary: Boundary,
    /// The runs with a chi_m value and error, lowest rate first.
    pub points: Vec<RatePoint>,
    pub plateau: Option<Plateau>,
    /// gamma_dot_qs: where chi_m falls to half the plateau.
    pub qs: Option<Estimate>,
}

impl Scan {
    /// The scans of `rows`, in order of first appearance.
    pub fn all(rows: &[Row]) -> Vec<Scan> {
        distinct(rows, |r| (r.n, r.phi, r.boundary))
            .into_iter()
            .map(|(n, phi, boundary)| {
                let mut points: Vec<RatePoint> = rows
                    .iter()
                    .filter(|r| (r.n, r.phi, r.boundary) == (n, phi, boundary))
                    .filter_map(Row::rate_point)
                    .collect();
                points.sort_by(|a, b| a.rate.total_cmp(&b.rate));
                let plateau = plateau(&points);
                let qs = plateau.as_ref().and_then(|p| crossover_rate(&points, p));
                Scan {
                    n,
                    phi,
                    boundary,
                    points,
                    plateau,
                    qs,
                }
            })
            .collect()
    }

    /// chi_m at low rate: the plateau, else the lowest rate's (with whether it is a plateau).
    fn low_rate(&self) -> Option<(Estimate, bool)> {
        match &self.plateau {
            Some(p) => Some((p.value, true)),
            None => self.points.first().map(|p| (p.chi_m, false)),
        }
    }
}

/// How the scans of one boundary at one phi scale with N.
#[derive(Clone, Debug, Default)]
pub struct NScaling {
    /// plateau(N) = c N^x (the paper: chi_m ~ N in the quasistatic regime, x = 1).
    pub plateau: Option<PowerLawFit>,
    /// chi_m(N) = c N^x at each rate run at two N or more, highest rate first (the paper:
    /// no significant N dependence at high rates, x = 0).
    pub per_rate: Vec<(f64, PowerLawFit)>,
    /// gamma_dot_qs(N) = c N^x (Lemaitre & Caroli, Picard et al.: 1/N, x = -1).
    pub qs: Option<PowerLawFit>,
}

impl NScaling {
    /// The fits over the scans of `boundary` at `phi`, weighted by the errors.
    pub fn of(scans: &[Scan], boundary: Boundary, phi: f64) -> NScaling {
        let s: Vec<&Scan> = scans
            .iter()
            .filter(|s| s.boundary == boundary && s.phi == phi)
            .collect();
        let fit = |v: Vec<(usize, Estimate)>| power_law_in_n(&v);
        let mut rates: Vec<f64> = s
            .iter()
            .flat_map(|x| x.points.iter().map(|p| p.rate))
            .collect();
        rates.sort_by(|a, b| b.total_cmp(a));
        rates.dedup();
        NScaling {
            plateau: fit(s
                .iter()
                .filter_map(|x| Some((x.n, x.plateau.as_ref()?.value)))
                .collect()),
            per_rate: rates
                .into_iter()
                .filter_map(|r| {
                    let v = s
                        .iter()
                        .filter_map(|x| Some((x.n, x.points.iter().find(|p| p.rate == r)?.chi_m)))
                        .collect();
                    Some((r, fit(v)?))
                })
                .collect(),
            qs: fit(s.iter().filter_map(|x| Some((x.n, x.qs?))).collect()),
        }
    }
}

/// The answer to the paper's conjecture at one N: are the rough walls why MD's chi_m stays
/// below the AQS value?
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Answer {
    /// Walled MD does not lie below AQS: there is no reduction to explain.
    NoReduction,
    /// Lees-Edwards MD lies above walled MD and agrees with AQS: the walls explain it.
    Walls,
    /// Lees-Edwards MD lies above walled MD but still below AQS: the walls explain this share
    /// of the gap (L - W) / (A - W).
    Partly(Estimate),
    /// Lees-Edwards MD lies as far below AQS as walled MD: the walls are not the cause.
    NotWalls,
    /// Lees-Edwards MD lies above AQS.
    AboveAqs,
    /// The errors do not separate the cases.
    Undecided,
}

/// `a` lies below `b` by more than two combined standard errors.
fn below(a: Estimate, b: Estimate) -> bool {
    a.value < b.value && !agree(a, b)
}

impl Answer {
    /// The answer from the walled and Lees-Edwards chi_m at low rate and the AQS chi_m (all at
    /// one N and phi); differences count when they exceed two combined standard errors.
    pub fn of(walls: Estimate, le: Estimate, aqs: Estimate) -> Answer {
        if [walls, le, aqs].iter().any(|e| !e.stderr.is_finite()) {
            return Answer::Undecided;
        }
        if !below(walls, aqs) {
            return Answer::NoReduction;
        }
        if below(aqs, le) {
            return Answer::AboveAqs;
        }
        match (agree(le, aqs), below(walls, le)) {
            (true, true) => Answer::Walls,
            (false, true) => {
                // share of the gap: f = (L - W) / (A - W), errors propagated, independent
                let (gap, up) = (aqs.value - walls.value, le.value - walls.value);
                let f = up / gap;
                let df_dl = 1.0 / gap;
                let df_da = -up / (gap * gap);
                let df_dw = (up - gap) / (gap * gap);
                let e = ((df_dl * le.stderr).powi(2)
                    + (df_da * aqs.stderr).powi(2)
                    + (df_dw * walls.stderr).powi(2))
                .sqrt();
                Answer::Partly(Estimate::new(f, e))
            }
            (false, false) => Answer::NotWalls,
            (true, false) => Answer::Undecided,
        }
    }

    fn sentence(&self) -> String {
        match self {
            Answer::NoReduction => {
                "walled MD is not below AQS here: no reduction to explain".into()
            }
            Answer::Walls => "yes: Lees-Edwards MD lies above walled MD and agrees with AQS, \
                 so the rough walls account for the reduction"
                .into(),
            Answer::Partly(f) => format!(
                "partly: Lees-Edwards MD lies above walled MD but still below AQS; the walls \
                 account for a share {} of the gap to AQS",
                pm(*f)
            ),
            Answer::NotWalls => "no: Lees-Edwards MD lies as far below AQS as walled MD (the \
                 two agree), so the walls are not why MD's chi_m stays below AQS"
                .into(),
            Answer::AboveAqs => "Lees-Edwards MD lies above AQS".into(),
            Answer::Undecided => "undecided: the errors do not separate walls, Lees-Edwards \
                 and AQS"
                .into(),
        }
    }
}

/// The rows of the MD runs under `md_dirs` (one per state point, walls first).
pub fn rows(md_dirs: &[PathBuf]) -> Result<Vec<Row>> {
    load_md(md_dirs)?.iter().map(Row::of_point).collect()
}

/// The AQS chi_m of each (N, phi) of the runs `aqs_runs` (run or compact-results directories
/// with run.toml and chi4.json), the seeds of one state point combined ([`ChiM::of_runs`]).
fn aqs_chi_m(aqs_runs: &[PathBuf]) -> Result<Vec<(usize, f64, ChiM)>> {
    type Runs<'a> = Vec<(Chi4Result, &'a Path)>;
    let mut seeds: Vec<((usize, f64), Runs)> = Vec::new();
    for d in aqs_runs {
        let spec = jamflow::run::spec::AqsSpec::read(&d.join("run.toml"))?;
        let r = jamflow::run::chi4::read(&d.join("chi4.json"))?;
        let key = (r.sums.n, spec.system.phi);
        match seeds.iter_mut().find(|s| s.0 == key) {
            Some(s) => s.1.push((r, d)),
            None => seeds.push((key, vec![(r, d)])),
        }
    }
    let mut out = Vec::new();
    for ((n, phi), runs) in &seeds {
        if let Some(c) = ChiM::of_runs(runs.iter().map(|(r, d)| (r, *d)))? {
            out.push((*n, *phi, c));
        }
    }
    Ok(out)
}

/// The report's MD section from the MD runs under `md_dirs` and the AQS scaling runs
/// `aqs_runs` (for the quasistatic chi_m at the same N and phi); `pending` names the MD
/// runs of the plan without results yet.
pub fn md_section(md_dirs: &[PathBuf], aqs_runs: &[PathBuf], pending: &[String]) -> Result<String> {
    let rows = rows(md_dirs)?;
    let mut t = section(&rows, &aqs_chi_m(aqs_runs)?);
    if !pending.is_empty() {
        let _ = writeln!(
            t,
            "\nMD runs not in these results yet ({}): {}.",
            pending.len(),
            pending.join(", ")
        );
    }
    Ok(t)
}

/// The section's text from its rows and the AQS chi_m per (N, phi): the rows at the paper's
/// damping everywhere but in the damping scan, which compares the others with them.
fn section(all: &[Row], aqs: &[(usize, f64, ChiM)]) -> String {
    let (rows, damped): (Vec<Row>, Vec<Row>) = all
        .iter()
        .cloned()
        .partition(|r| r.damping == PAPER_DAMPING);
    let rows = rows.as_slice();
    let mut t = format!(
        "\n## MD (figures 9 and 10)\n\nDissipative MD between rough walls (the paper's walls, \
         in a square box: L_x = gap + 2 x 4.2 d; the paper keeps the gap at 52.8 d for every \
         N and changes L_x, so the geometries are the same only at N = 2500, phi = 0.9 (gap 52.8 d)) and \
         in a square Lees-Edwards box of the same N and phi. chi4 from snapshots every strain {MD_SNAP_STRAIN:e} (the AQS frames' spacing; \
         5e-3 in the --tiny smoke test), windows from one snapshot to a third of the run (30, \
         log-spaced), origins after strain 0.2; chi_m = max over gamma of chi4(gamma, a = \
         {A_MD}) at gamma_m. Errors: one standard error by the delete-one-block jackknife over \
         {} blocks of window origins (chi4 of all blocks but one, its peak over gamma, the \
         spread of those peaks); with nine degrees of freedom an error is itself uncertain \
         by about a quarter. A state point of k seeds (k beside chi_m) has the mean of their \
         chi_m, gamma_m and xi_peak (figure 10 too), with the larger of sqrt(sum of their \
         squared errors) / k and their spread sd / sqrt(k) as its error, and slow shares over \
         all their blocks. A gamma_m at the first or last window of its grid leaves the \
         peak outside the grid: that chi_m is a lower bound (≥) and is left out of every fit \
         and comparison below. xi = sqrt(chi_m) as the paper relates chi4 to a length \
         (xi^2 = h, in units of the disc spacing); xi_peak = sqrt(h) at the absolute \
         maximum over a and gamma. Slow share: the share of the profile's span sheared at \
         less than {SLOW_FRACTION} of the span's mean rate (bins 2.2 d wide; see \
         Localisation).\n\n\
         | N | phi | boundary | strain rate | gamma_m | chi_m | xi | xi_peak | slow share (time average) | slow share (blocks of strain) |\n\
         | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
        super::CHI4_BLOCKS
    );
    for r in rows {
        let (g, c, xi) = match r.chi {
            Some(k) => (
                format!(
                    "{:.3e}{}",
                    k.gamma,
                    if k.bound { " (grid edge)" } else { "" }
                ),
                r.chi_shown(),
                xi_of(k),
            ),
            None => ("n/a".into(), "n/a".into(), "n/a".into()),
        };
        let _ = writeln!(
            t,
            "| {} | {} | {} | {:e} | {g} | {c} | {xi} | {} | {} | {} |",
            r.n,
            r.phi,
            boundary_label(r.boundary),
            r.rate,
            f2(r.xi_peak),
            f2(r.slow_whole()),
            pm(r.slow_blocks)
        );
    }
    let scans = Scan::all(rows);
    t.push_str(&plateaus(&scans));
    t.push_str(&n_dependence(&scans, aqs));
    t.push_str(&phi_dependence(rows));
    t.push_str(&conjecture(&scans, aqs));
    t.push_str(&damping_scan(&scans, rows, &damped, aqs));
    t.push_str(&localisation(rows));
    t.push_str(&ono(rows));
    t
}

/// What the damping scan says of inertia at one N, phi and boundary: chi_m at low rate
/// ([`Scan::low_rate`]) at the paper's b, at a larger b and in AQS; differences count
/// beyond two combined standard errors.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Inertia {
    /// chi_m at the paper's b is not above AQS: no excess for inertia to explain.
    NoExcess,
    /// The larger b lies below the paper's b and agrees with AQS: inertia lifts chi_m.
    Yes,
    /// The larger b lies below the paper's b but still above AQS: damping removes a part.
    Partly,
    /// The larger b lies at or above the paper's b, and above AQS: that damping does not
    /// reduce the excess.
    No,
    /// The larger b lies below AQS.
    BelowAqs,
    /// The errors do not separate the cases.
    Undecided,
}

impl Inertia {
    /// The answer from chi_m at the paper's damping `paper`, at a larger damping `damped`
    /// and in AQS `aqs`.
    pub fn of(paper: Estimate, damped: Estimate, aqs: Estimate) -> Inertia {
        if [paper, damped, aqs].iter().any(|e| !e.stderr.is_finite()) {
            return Inertia::Undecided;
        }
        if !below(aqs, paper) {
            Inertia::NoExcess
        } else if below(damped, aqs) {
            Inertia::BelowAqs
        } else if !below(damped, paper) {
            if below(aqs, damped) {
                Inertia::No
            } else {
                Inertia::Undecided
            }
        } else if agree(damped, aqs) {
            Inertia::Yes
        } else {
            Inertia::Partly
        }
    }

    /// The answer's sentence; `plateau`: the damped value is its scan's plateau.
    fn sentence(&self, plateau: bool) -> &'static str {
        match self {
            Inertia::NoExcess => "chi_m at b = 1 is not above AQS here: no excess to explain",
            Inertia::Yes => {
                "yes: with more damping chi_m falls below its b = 1 value to AQS's, so inertia \
                 lifts chi_m at b = 1"
            }
            Inertia::Partly => {
                "partly: with more damping chi_m falls below its b = 1 value but stays above \
                 AQS"
            }
            Inertia::No => {
                "no reduction: with more damping chi_m stays at or above its b = 1 value, above \
                 AQS (soft modes stay underdamped at this b, so inertia is not ruled out)"
            }
            Inertia::BelowAqs if plateau => {
                "with more damping chi_m falls below AQS, on a plateau of its rates: the damped \
                 flow reaches other minima than the quasistatic minimizer, beyond any excess"
            }
            Inertia::BelowAqs => {
                "not answered: with more damping chi_m falls below AQS without a plateau, so \
                 these runs are not quasistatic (a slower event moves the crossover); the \
                 damped scan must go lower in rate"
            }
            Inertia::Undecided => {
                "undecided: the errors do not separate b = 1, b > 1 and AQS (more independent \
                 seeds would shrink them)"
            }
        }
    }
}

/// `e - of` with its combined error and in units of it, or `n/a`.
fn minus(e: Option<Estimate>, of: Option<Estimate>) -> String {
    match (e, of) {
        (Some(e), Some(o)) => {
            let d = Estimate::new(e.value - o.value, e.stderr.hypot(o.stderr));
            format!("{} ({:.1} σ)", pm(d), d.value / d.stderr)
        }
        _ => "n/a".into(),
    }
}

/// A scan's low-rate value ([`Scan::low_rate`]) as the report shows it, marked when it is
/// the lowest rate's and not a plateau.
fn low_shown(x: Option<(Estimate, bool)>) -> String {
    x.map_or("n/a".into(), |(e, plateau)| {
        format!(
            "{}{}",
            pm(e),
            if plateau {
                ""
            } else {
                " (lowest rate, no plateau)"
            }
        )
    })
}

/// The damping scan: the rate scans at a contact damping other than the paper's beside the
/// paper's b at the same N, phi, boundary and rates, and AQS at that N and phi; one answer
/// per (N, phi, boundary, b) from their low-rate values.
fn damping_scan(
    paper_scans: &[Scan],
    paper: &[Row],
    damped: &[Row],
    aqs: &[(usize, f64, ChiM)],
) -> String {
    if damped.is_empty() {
        return String::new();
    }
    let mut t = String::from(
        "\n### Inertia: contact damping\n\nThe paper's b = 1 leaves a contact underdamped \
         (the two-disc mode's damping ratio b / (2 sqrt(k_c m / 2)) = b / 2 = 0.5 at k_c = \
         2k), and inertia carries a rearrangement past the quasistatic path: underdamped \
         flow has larger avalanches (Salerno and Robbins, PRE 88, 062206 (2013)). If that is \
         why Lees-Edwards chi_m lies above AQS, more damping brings it down toward AQS. \
         Contact damping acts on normal relative velocities only, so a collective mode of \
         frequency omega has damping ratio about b omega / (2 k_c): b = 3 damps every mode \
         three times harder than b = 1, but modes below omega = 2 k_c / b (4/3 at b = 3), \
         the soft ones that carry plastic events, stay underdamped; a fall toward AQS is \
         evidence for inertia, its absence does not rule it out. A larger b also slows each \
         event, which at a fixed rate moves a run toward the quasistatic crossover, where \
         chi_m falls too; so the larger b runs at two rates, and its value is a plateau (as \
         above) only where they agree. Differences in units of their combined standard \
         error.\n\n\
         | N | phi | boundary | strain rate | b | gamma_m | chi_m | b = 1 at this rate | minus b = 1 | minus AQS |\n\
         | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
    );
    let mut answers = Vec::new();
    for (n, phi, boundary, b) in distinct(damped, |r| (r.n, r.phi, r.boundary, r.damping)) {
        let a = aqs_at(aqs, n, phi);
        let mut rows: Vec<Row> = damped
            .iter()
            .filter(|r| (r.n, r.phi, r.boundary, r.damping) == (n, phi, boundary, b))
            .cloned()
            .collect();
        rows.sort_by(|x, y| x.rate.total_cmp(&y.rate));
        for r in &rows {
            let e = r.chi.and_then(|k| k.estimate());
            let base = paper
                .iter()
                .find(|p| (p.n, p.phi, p.boundary, p.rate) == (n, phi, boundary, r.rate));
            let _ = writeln!(
                t,
                "| {n} | {phi} | {} | {:e} | {b} | {} | {} | {} | {} | {} |",
                boundary_label(boundary),
                r.rate,
                r.chi.map_or("n/a".into(), |k| format!("{:.3e}", k.gamma)),
                r.chi_shown(),
                base.map_or("n/a".into(), Row::chi_shown),
                minus(e, base.and_then(|p| p.chi?.estimate())),
                minus(e, a),
            );
        }
        let (ours, theirs) = (
            Scan::all(&rows).first().and_then(Scan::low_rate),
            paper_scans
                .iter()
                .find(|s| (s.n, s.phi, s.boundary) == (n, phi, boundary))
                .and_then(Scan::low_rate),
        );
        let answer = match (theirs, ours, a) {
            (Some(p), Some(d), Some(a)) => Inertia::of(p.0, d.0, a),
            _ => Inertia::Undecided,
        };
        let provisional = [theirs, ours].iter().any(|x| x.is_some_and(|x| !x.1));
        answers.push(format!(
            "N = {n}, phi = {phi}, {}: b = {b}: {}, b = 1: {}, AQS: {}; {}{}",
            boundary_label(boundary),
            low_shown(ours),
            low_shown(theirs),
            a.map_or("n/a".into(), pm),
            if provisional {
                "provisionally (a value without a plateau), "
            } else {
                ""
            },
            answer.sentence(ours.is_some_and(|x| x.1))
        ));
    }
    let _ = writeln!(t, "\n**Answer**: {}.", answers.join("; "));
    t
}

/// `xi = sqrt(chi_m)` with its error, or a bound.
fn xi_of(k: ChiM) -> String {
    let x = k.value.value.max(0.0).sqrt();
    if k.bound {
        format!("≥ {x:.2}")
    } else if k.value.stderr.is_finite() {
        format!("{x:.2} ± {:.2}", k.value.stderr / (2.0 * x))
    } else {
        format!("{x:.2}")
    }
}

/// The plateau and gamma_dot_qs of every scan.
fn plateaus(scans: &[Scan]) -> String {
    let mut t = String::from(
        "\n### Plateau and crossover\n\nThe plateau: from the lowest rate up, each next rate \
         joins while its chi_m agrees (within two combined standard errors) with the \
         error-weighted mean of those below; the plateau is that mean (none unless the two \
         lowest rates agree). gamma_dot_qs: the rate above the plateau where chi_m falls below \
         half the plateau, interpolated linearly in (ln rate, ln chi_m) between the two rates \
         that bracket it, its error propagated from the plateau's and the two points'.\n\n",
    );
    for s in scans {
        let head = format!(
            "- N = {}, phi = {}, {}",
            s.n,
            s.phi,
            boundary_label(s.boundary)
        );
        let Some(low) = s.points.first() else {
            let _ = writeln!(t, "{head}: no chi_m with an error.");
            continue;
        };
        let _ = match (&s.plateau, s.qs) {
            (Some(p), qs) => writeln!(
                t,
                "{head}: plateau {} over {} rates ({:e} to {:e}); gamma_dot_qs {}.",
                pm(p.value),
                p.rates.len(),
                p.rates[0],
                p.rates[p.rates.len() - 1],
                match qs {
                    Some(q) => format!("= {:.2e} ± {:.1e}", q.value, q.stderr),
                    None => format!(
                        "above the highest rate {:e} (chi_m never falls to half the plateau)",
                        s.points[s.points.len() - 1].rate
                    ),
                }
            ),
            (None, _) if s.points.len() < 2 => writeln!(
                t,
                "{head}: one rate with an error ({:e}: chi_m = {}), no plateau to judge.",
                low.rate,
                pm(low.chi_m)
            ),
            (None, _) => writeln!(
                t,
                "{head}: no plateau: chi_m still changes between the two lowest rates; at the \
                 lowest, {:e}, chi_m = {} (the plateau, if any, lies beyond).",
                low.rate,
                pm(low.chi_m)
            ),
        };
    }
    t
}

/// The phi of the rate scans (the one with the most scans, ties: nearest 0.9).
fn scan_phi(scans: &[Scan]) -> Option<f64> {
    let mut best: Option<(f64, usize)> = None;
    for s in scans {
        let k = scans.iter().filter(|x| x.phi == s.phi).count();
        let better = match best {
            None => true,
            Some((phi, c)) => k > c || (k == c && (s.phi - 0.9).abs() < (phi - 0.9).abs()),
        };
        if better {
            best = Some((s.phi, k));
        }
    }
    best.map(|b| b.0)
}

fn boundaries(scans: &[Scan]) -> Vec<Boundary> {
    distinct(scans, |s| s.boundary)
}

/// The N exponents of the plateau, of chi_m at each rate, and of gamma_dot_qs.
fn n_dependence(scans: &[Scan], aqs: &[(usize, f64, ChiM)]) -> String {
    let mut t = String::from(
        "\n### Scaling with N\n\nPower laws c N^x fitted to the values of each N, weighted \
         by their errors (fit errors scaled by sqrt(chi2_red) when it exceeds 1; two sizes \
         leave no scatter to judge). Agrees: within two standard errors. AQS chi_m at the \
         same N and phi is the quasistatic reference: a plateau exponent that differs from \
         1 but not from AQS's describes chi_m at these sizes, not MD.\n\n",
    );
    let Some(phi) = scan_phi(scans) else {
        return t;
    };
    let mut quasistatic: Vec<(usize, Estimate)> = aqs
        .iter()
        .filter(|x| x.1 == phi && scans.iter().any(|s| (s.n, s.phi) == (x.0, phi)))
        .filter_map(|x| Some((x.0, x.2.estimate()?)))
        .collect();
    quasistatic.sort_by_key(|x| x.0);
    let aqs_fit = power_law_in_n(&quasistatic);
    let mut versus = Vec::new();
    for b in boundaries(scans) {
        let f = NScaling::of(scans, b, phi);
        let head = format!("- {}, phi = {phi}", boundary_label(b));
        if f.per_rate.is_empty() {
            let _ = writeln!(t, "{head}: one N only, no fit.");
            continue;
        }
        let x = |f: &PowerLawFit| pm(f.exponent);
        let _ = match &f.plateau {
            Some(p) => {
                versus.push(format!(
                    "{} {}",
                    boundary_label(b),
                    minus(Some(p.exponent), aqs_fit.map(|a| a.exponent))
                ));
                writeln!(
                    t,
                    "{head}: plateau ∝ N^x with x = {} ({} with the paper's chi_m ~ N, x = 1).",
                    x(p),
                    judged(p.exponent, 1.0)
                )
            }
            None => writeln!(t, "{head}: fewer than two N with a plateau, no fit."),
        };
        let per: Vec<String> = f
            .per_rate
            .iter()
            .map(|(r, p)| {
                format!(
                    "{r:e}: {} ({} N; {} with x = 0, {} with x = 1)",
                    x(p),
                    p.n,
                    judged(p.exponent, 0.0),
                    judged(p.exponent, 1.0)
                )
            })
            .collect();
        let _ = writeln!(
            t,
            "  chi_m ∝ N^x at each rate (the paper: no significant N dependence at high \
             rates, x = 0, and chi_m ~ N in the quasistatic regime, x = 1; which applies \
             depends on the rate against gamma_dot_qs(N)): {}.",
            per.join("; ")
        );
        let _ = match &f.qs {
            Some(q) => writeln!(
                t,
                "  gamma_dot_qs ∝ N^x with x = {} ({} with 1/N, x = -1).",
                x(q),
                judged(q.exponent, -1.0)
            ),
            None => writeln!(t, "  fewer than two N with a gamma_dot_qs, no fit."),
        };
    }
    if let Some(a) = aqs_fit {
        let _ = writeln!(
            t,
            "- AQS, phi = {phi}, at the same N ({}): chi_m ∝ N^x with x = {} ({} with x = 1); \
             each MD plateau's x minus it: {}.",
            quasistatic
                .iter()
                .map(|x| x.0.to_string())
                .collect::<Vec<_>>()
                .join(", "),
            pm(a.exponent),
            judged(a.exponent, 1.0),
            if versus.is_empty() {
                "none".into()
            } else {
                versus.join("; ")
            }
        );
    }
    t
}

/// chi_m(N) = c N^x fitted to (N, chi_m) weighted by the errors; None below two N.
fn power_law_in_n(v: &[(usize, Estimate)]) -> Option<PowerLawFit> {
    let x: Vec<f64> = v.iter().map(|p| p.0 as f64).collect();
    let y: Vec<f64> = v.iter().map(|p| p.1.value).collect();
    let e: Vec<f64> = v.iter().map(|p| p.1.stderr).collect();
    (v.len() >= 2)
        .then(|| fit_power_law(&x, &y, Some(&e)))
        .flatten()
}

/// chi_m against phi for the walled runs at the rate of the phi scan (the rate, nearest 1e-4
/// in log, with the most phi at the largest N).
fn phi_dependence(rows: &[Row]) -> String {
    let walled: Vec<&Row> = rows
        .iter()
        .filter(|r| r.boundary == Boundary::Walls)
        .collect();
    let Some(n) = walled.iter().map(|r| r.n).max() else {
        return String::new();
    };
    let at_n: Vec<&&Row> = walled.iter().filter(|r| r.n == n).collect();
    let count = |rate: f64| at_n.iter().filter(|r| r.rate == rate).count();
    let Some(rate) = at_n.iter().map(|r| r.rate).max_by(|a, b| {
        let d = |r: f64| -(r.ln() - RATE_1E4.ln()).abs();
        (count(*a), d(*a)).partial_cmp(&(count(*b), d(*b))).unwrap()
    }) else {
        return String::new();
    };
    let mut pts: Vec<(f64, ChiM)> = at_n
        .iter()
        .filter(|r| r.rate == rate)
        .filter_map(|r| Some((r.phi, r.chi?)))
        .collect();
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut t = format!(
        "\n### chi_m(phi) (figure 10, right)\n\nWalls, N = {n}, rate {rate:e}: {}.",
        pts.iter()
            .map(|(phi, c)| format!("phi = {phi}: {}", c.shown()))
            .collect::<Vec<_>>()
            .join("; ")
    );
    let ok: Vec<(f64, Estimate)> = pts
        .iter()
        .filter_map(|(phi, c)| Some((*phi, c.estimate()?)))
        .collect();
    let x: Vec<f64> = ok.iter().map(|p| p.0).collect();
    let y: Vec<f64> = ok.iter().map(|p| p.1.value).collect();
    let e: Vec<f64> = ok.iter().map(|p| p.1.stderr).collect();
    match fit_line(&x, &y, Some(&e)) {
        Some(f) => {
            let s = f.slope;
            let trend = if s.value > 2.0 * s.stderr {
                "chi_m rises with phi"
            } else if s.value < -2.0 * s.stderr {
                "chi_m falls with phi"
            } else {
                "no significant trend"
            };
            let _ = writeln!(
                t,
                " Line chi_m = a + b phi: b = {} ({trend}; the paper: a mild increase with phi).",
                pm(s)
            );
        }
        None => t.push_str(" Fewer than two values: no trend.\n"),
    }
    t
}

/// Walls against Lees-Edwards against AQS at each N of the scan phi, and the answer.
fn conjecture(scans: &[Scan], aqs: &[(usize, f64, ChiM)]) -> String {
    let mut t = String::from(
        "\n### The paper's conjecture: walls, Lees-Edwards and AQS\n\nThe paper finds chi_m \
         of walled MD below the AQS value and blames the rough walls. Here both boundaries \
         at the same N and phi, and AQS (Lees-Edwards, quasistatic) at that N and phi (a \
         walled box's phi counts its wall discs, as the paper's does). At low \
         rate: the plateau of the scan, else its lowest rate (marked). Two values differ \
         when they lie more than two combined standard errors apart.\n\n",
    );
    let Some(phi) = scan_phi(scans) else {
        return t;
    };
    let mut ns: Vec<usize> = scans.iter().filter(|s| s.phi == phi).map(|s| s.n).collect();
    ns.sort();
    ns.dedup();
    let mut answers = Vec::new();
    for n in ns {
        let of = |b: Boundary| {
            scans
                .iter()
                .find(|s| s.n == n && s.phi == phi && s.boundary == b)
        };
        let (w, l) = (of(Boundary::Walls), of(Boundary::LeesEdwards));
        // per rate, both boundaries
        if let (Some(w), Some(l)) = (w, l) {
            let _ = writeln!(
                t,
                "N = {n}, phi = {phi}:\n\n| strain rate | walls | Lees-Edwards | Lees-Edwards - walls |\n| --- | --- | --- | --- |"
            );
            for p in &w.points {
                let Some(q) = l.points.iter().find(|q| q.rate == p.rate) else {
                    continue;
                };
                let _ = writeln!(
                    t,
                    "| {:e} | {} | {} | {} |",
                    p.rate,
                    pm(p.chi_m),
                    pm(q.chi_m),
                    minus(Some(q.chi_m), Some(p.chi_m))
                );
            }
            t.push('\n');
        }
        let a = aqs_at(aqs, n, phi);
        let low = |s: Option<&Scan>| {
            s.and_then(Scan::low_rate)
                .map(|x| (x.0, low_shown(Some(x))))
        };
        let (lw, ll) = (low(w), low(l));
        // a lowest-rate value is not yet the plateau: chi_m may still rise below it
        let provisional = [w, l]
            .iter()
            .any(|s| s.is_some_and(|s| s.plateau.is_none()));
        let shown =
            |x: &Option<(Estimate, String)>| x.as_ref().map_or("n/a".to_string(), |x| x.1.clone());
        let answer = match (lw.as_ref(), ll.as_ref(), a) {
            (Some(w), Some(l), Some(a)) => Answer::of(w.0, l.0, a),
            _ => Answer::Undecided,
        };
        // without a plateau, a lowest rate whose chi_m is below half the AQS value still lies
        // above the quasistatic crossover (gamma_dot_qs is where chi_m falls to half): such
        // a scan answers nothing yet
        let unreached = provisional
            && a.is_some_and(|a| {
                [&lw, &ll]
                    .iter()
                    .any(|x| x.as_ref().is_some_and(|x| x.0.value < a.value / 2.0))
            });
        let _ = writeln!(
            t,
            "- N = {n}: walls {}, Lees-Edwards {}, AQS {}: {}.\n",
            shown(&lw),
            shown(&ll),
            a.map_or(
                "n/a (no AQS run at this N and phi with an error)".into(),
                pm
            ),
            if !(lw.is_some() && ll.is_some() && a.is_some()) {
                "not every value is there: no answer".into()
            } else if unreached {
                "no answer yet: MD's lowest rate lies above the quasistatic crossover (chi_m \
                 below half the AQS value, no plateau); the scan must go lower"
                    .into()
            } else {
                sentence(answer, provisional)
            }
        );
        if lw.is_some() && ll.is_some() && a.is_some() && !unreached {
            answers.push((n, answer, provisional));
        }
    }
    let _ = match answers.as_slice() {
        [] => writeln!(
            t,
            "**Answer**: not measured (no N with all three values and an MD scan that reached \
             the quasistatic crossover)."
        ),
        [(_, first, p), ..] if answers.iter().all(|x| (x.1, x.2) == (*first, *p)) => writeln!(
            t,
            "**Answer** (N = {}): {}.",
            answers
                .iter()
                .map(|x| x.0.to_string())
                .collect::<Vec<_>>()
                .join(", "),
            sentence(*first, *p)
        ),
        // one answer, provisional at some N only
        [(_, first, _), ..] if answers.iter().all(|x| x.1 == *first) => writeln!(
            t,
            "**Answer** (N = {}): {}; at N = {} only provisionally (MD at its lowest rate, no \
             plateau reached: its chi_m may still rise).",
            answers
                .iter()
                .map(|x| x.0.to_string())
                .collect::<Vec<_>>()
                .join(", "),
            first.sentence(),
            answers
                .iter()
                .filter(|x| x.2)
                .map(|x| x.0.to_string())
                .collect::<Vec<_>>()
                .join(", "),
        ),
        _ => writeln!(
            t,
            "**Answer**: it depends on N: {}.",
            answers
                .iter()
                .map(|(n, a, p)| format!("N = {n}: {}", sentence(*a, *p)))
                .collect::<Vec<_>>()
                .join("; ")
        ),
    };
    t
}

/// The answer's sentence, marked provisional when an MD value is not a plateau.
fn sentence(a: Answer, provisional: bool) -> String {
    if provisional {
        format!(
            "provisionally (MD at its lowest rate, no plateau reached: its chi_m may still \
             rise), {}",
            a.sentence()
        )
    } else {
        a.sentence()
    }
}

/// Which runs localise, and whether walled flow is more heterogeneous than Lees-Edwards flow.
fn localisation(rows: &[Row]) -> String {
    let mut t = format!(
        "\n### Localisation\n\nFrom profile.csv: v_x(y) averaged per bin over the steady state \
         (strain 0.2 on) and over each of {} equal blocks of it. Slow share: the share of the \
         span between the first and last bin sheared at a local rate dv_x/dy (between \
         neighbouring bins) below {SLOW_FRACTION} of the span's mean rate (v_last - v_first) / \
         (y_last - y_first): 0 for a linear profile, 1 - w for a band of width w carrying all \
         the shear. A time-averaged profile with a slow share of {LOCALISED_SHARE} or more is \
         called localised (a band no wider than three quarters of the gap). Blocks catch bands \
         that wander and average out; plastic flow is heterogeneous over short strains in any \
         box, so the walled blocks are judged against the Lees-Edwards ones at the same N and \
         rate (no walls to hold a band): more heterogeneous when their mean slow share is \
         higher by more than two combined standard errors. The paper reports no \
         localisation.\n\n",
        super::CHI4_BLOCKS
    );
    let with: Vec<&Row> = rows.iter().filter(|r| r.slow_whole().is_finite()).collect();
    if with.is_empty() {
        t.push_str("No velocity profiles in these results.\n");
        return t;
    }
    for b in [Boundary::Walls, Boundary::LeesEdwards] {
        // each run's profile, so that one localised seed is not averaged away
        let of_b: Vec<(&Row, u64, f64)> = with
            .iter()
            .filter(|r| r.boundary == b)
            .flat_map(|r| r.seeds.iter().zip(&r.slow_runs).map(|(&s, &x)| (*r, s, x)))
            .collect();
        if of_b.is_empty() {
            continue;
        }
        let loc: Vec<String> = of_b
            .iter()
            .filter(|x| x.2 >= LOCALISED_SHARE)
            .map(|(r, seed, x)| {
                format!(
                    "N = {}, phi = {}, {:e}{} ({x:.2})",
                    r.n,
                    r.phi,
                    r.rate,
                    if r.seeds.len() > 1 {
                        format!(", seed {seed}")
                    } else {
                        String::new()
                    }
                )
            })
            .collect();
        let max = of_b.iter().map(|x| x.2).fold(0.0, f64::max);
        let _ = writeln!(
            t,
            "- {}: {} of {} time-averaged profiles localised{} (largest slow share {max:.2}).",
            boundary_label(b),
            loc.len(),
            of_b.len(),
            if loc.is_empty() {
                String::new()
            } else {
                format!(": {}", loc.join("; "))
            }
        );
    }
    let mut higher = Vec::new();
    let mut pairs = 0;
    for w in with.iter().filter(|r| r.boundary == Boundary::Walls) {
        let Some(l) = with.iter().find(|l| {
            l.boundary == Boundary::LeesEdwards && (l.n, l.phi, l.rate) == (w.n, w.phi, w.rate)
        }) else {
            continue;
        };
        pairs += 1;
        let (a, b) = (w.slow_blocks, l.slow_blocks);
        if a.value > b.value && !agree(a, b) {
            higher.push(format!(
                "N = {}, {:e}: {} against {}",
                w.n,
                w.rate,
                pm(a),
                pm(b)
            ));
        }
    }
    if pairs > 0 {
        let _ = writeln!(
            t,
            "- Blocks: walled flow more heterogeneous than Lees-Edwards flow in {} of {pairs} \
             (N, rate){}.",
            higher.len(),
            if higher.is_empty() {
                String::new()
            } else {
                format!(": {}", higher.join("; "))
            }
        );
    }
    t
}

/// xi = sqrt(chi_m) at 1e-4 against Ono et al.'s ~3.
fn ono(rows: &[Row]) -> String {
    let mut t = format!(
        "\n### Ono et al.\n\nOno et al. (PRE 2003) found a correlation length on the order of \
         {ONO_XI} d at their lowest rate, {RATE_1E4:e}; the paper finds its data in agreement. \
         Here xi = sqrt(chi_m) at that rate (xi^2 = h, the paper's relation, with h = chi_m at \
         a = {A_MD}), and sqrt(h) at the absolute maximum over a and gamma. \"On the order \
         of\" read as within a factor of two: {} to {}, to two standard errors.\n\n",
        ONO_XI / 2.0,
        2.0 * ONO_XI
    );
    let at: Vec<&Row> = rows.iter().filter(|r| r.rate == RATE_1E4).collect();
    if at.is_empty() {
        t.push_str("No run at this rate.\n");
    }
    for r in at {
        let Some(c) = r.chi else { continue };
        let x = c.value.value.max(0.0).sqrt();
        // within the band, or within two standard errors of it (xi's error from chi_m's)
        let se = if x > 0.0 {
            c.value.stderr / (2.0 * x)
        } else {
            f64::NAN
        };
        let margin = if se.is_finite() { 2.0 * se } else { 0.0 };
        let within = x + margin >= ONO_XI / 2.0 && x - margin <= 2.0 * ONO_XI;
        // a peak at the edge of the window grid bounds chi_m from below only
        let verdict = match (c.bound, within) {
            (false, true) => "consistent with Ono et al",
            (false, false) => "not of that order",
            (true, _) if x - margin > 2.0 * ONO_XI => "not of that order (a lower bound above it)",
            (true, _) => "undecided (a lower bound: the peak is at the window grid's edge)",
        };
        let _ = writeln!(
            t,
            "- N = {}, phi = {}, {}: xi = {}, xi_peak = {:.2}: {}.",
            r.n,
            r.phi,
            boundary_label(r.boundary),
            xi_of(c),
            r.xi_peak,
            verdict
        );
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    fn e(v: f64, se: f64) -> Estimate {
        Estimate::new(v, se)
    }

    /// Rows of scans that follow chi_m = c N / (1 + rate N / k) with 2% errors: a plateau
    /// c N at low rate, c k / rate (no N) at high rate, half the plateau at rate k / N.
    fn known_rows(boundary: Boundary) -> Vec<Row> {
        let (c, k) = (0.02, 0.09);
        let mut v = Vec::new();
        for n in [900, 1600, 2500] {
            for rate in [
                1e-1, 3e-2, 1e-2, 3e-3, 1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 3e-6, 1e-6, 3e-7,
            ] {
                let x = c * n as f64 / (1.0 + rate * n as f64 / k);
                v.push(Row {
                    n,
                    phi: 0.9,
                    boundary,
                    rate,
                    damping: PAPER_DAMPING,
                    seeds: vec![1],
                    chi: Some(ChiM {
                        gamma: 1e-3,
                        value: e(x, 0.02 * x),
                        bound: false,
                    }),
                    xi_peak: f64::NAN,
                    slow_runs: vec![0.0],
                    slow_blocks: e(0.1, 0.01),
                });
            }
        }
        v
    }

    #[test]
    fn a_known_law_gives_chi_m_n_in_the_plateau_n_free_at_high_rates_and_qs_one_over_n() {
        let scans = Scan::all(&known_rows(Boundary::Walls));
        assert_eq!(scans.len(), 3);
        let f = NScaling::of(&scans, Boundary::Walls, 0.9);
        // the plateau holds rates well below k / N where chi_m is within 2 sigma of c N: its
        // mean sits a little below c N, by the same share at every N, so x = 1 holds to the
        // spread of that share (1e-2)
        let p = f.plateau.unwrap();
        assert!((p.exponent.value - 1.0).abs() < 0.02, "{:?}", p.exponent);
        // at rate 0.1 chi_m = c k / rate / (1 + k / (rate N)): N-free to within k / (rate N)
        let (r, high) = &f.per_rate[0];
        assert_eq!(*r, 1e-1);
        assert!(high.exponent.value.abs() < 0.1, "{:?}", high.exponent);
        // gamma_dot_qs: the law halves at exactly k / N; log-log interpolation between rates
        // a factor ~3 apart is off by a few percent, alike for every N: x = -1 within 0.05
        let q = f.qs.unwrap();
        assert!((q.exponent.value + 1.0).abs() < 0.05, "{:?}", q.exponent);
        for s in &scans {
            let qs = s.qs.unwrap().value;
            assert!(
                (qs * s.n as f64 / 0.09 - 1.0).abs() < 0.1,
                "N = {}: {qs}",
                s.n
            );
        }
    }

    /// Seeds average with independent errors: two of 10 ± 3 and 14 ± 4 give 12 ± 2.5 (their
    /// spread, 2 = sd / sqrt(2), is smaller); where the spread is larger it is the error.
    #[test]
    fn seeds_of_a_state_point_average_their_chi_m() {
        let c = |v: f64, err: f64, bound: bool| ChiM {
            gamma: v / 100.0,
            value: e(v, err),
            bound,
        };
        let m = ChiM::mean(&[c(10.0, 3.0, false), c(14.0, 4.0, false)]);
        assert_eq!((m.value.value, m.value.stderr, m.bound), (12.0, 2.5, false));
        assert!((m.gamma - 0.12).abs() < 1e-15);
        let m = ChiM::mean(&[c(10.0, 0.3, false), c(14.0, 0.4, false)]);
        assert!((m.value.stderr - 2.0).abs() < 1e-12, "{:?}", m.value);
        assert_eq!(ChiM::mean(&[c(10.0, 3.0, false)]).value, e(10.0, 3.0));
        assert!(ChiM::mean(&[c(10.0, 3.0, false), c(14.0, 4.0, true)]).bound);
        assert!(ChiM::mean(&[c(10.0, 3.0, false), c(14.0, f64::NAN, false)])
            .value
            .stderr
            .is_nan());
    }

    /// Two seeds of an MD state point make one row: the mean of their chi_m with the
    /// combined error (figure 10's value), and slow shares over both runs' blocks. The runs
    /// are exported ones, Lees-Edwards N = 1600 at 1e-6 with b = 1 and b = 3 (the same
    /// windows), the second given the first's run.toml with seed 2, so that the two read as
    /// seeds of one state point.
    #[test]
    fn seeds_of_an_md_state_point_make_one_row_of_their_mean() {
        let full = Path::new(env!("CARGO_MANIFEST_DIR")).join("../reference/paper/full/md");
        let a = full.join("md_N1600_phi0.9_rate1e-6_strain1_le");
        let b = full.join("md_N1600_phi0.9_rate1e-6_strain1_le_b3");
        let tmp = std::env::temp_dir().join(format!("jamflow-xtask-seeds-{}", std::process::id()));
        for (src, name) in [(&a, "s1"), (&b, "s2")] {
            let d = tmp.join(name);
            std::fs::create_dir_all(&d).unwrap();
            super::super::copy_chi4(src, &d).unwrap();
            let mut spec = jamflow::run::spec::MdSpec::read(&a.join("run.toml")).unwrap();
            spec.system.seed = if name == "s1" { 1 } else { 2 };
            std::fs::write(d.join("run.toml"), spec.to_toml()).unwrap();
            std::fs::copy(src.join(PROFILE_BLOCKS), d.join(PROFILE_BLOCKS)).unwrap();
        }
        let one = |d: &Path| rows(&[d.to_path_buf()]).unwrap().remove(0);
        let (ra, rb) = (one(&a), one(&b));
        let point = load_md(std::slice::from_ref(&tmp)).unwrap();
        let both = rows(std::slice::from_ref(&tmp)).unwrap();
        // without one run's profile blocks the point has no slow shares
        std::fs::remove_file(tmp.join("s2").join(PROFILE_BLOCKS)).unwrap();
        let bare = rows(std::slice::from_ref(&tmp)).unwrap().remove(0);
        std::fs::remove_dir_all(&tmp).unwrap();
        assert_eq!(both.len(), 1);
        let r = &both[0];
        assert_eq!(
            (ra.seeds.as_slice(), r.seeds.as_slice()),
            (&[1][..], &[1, 2][..])
        );
        let (ca, cb) = (ra.chi.unwrap(), rb.chi.unwrap());
        assert!(ca.value.stderr.is_finite() && ca.value.value != cb.value.value);
        let c = r.chi.unwrap();
        assert_eq!(c, ChiM::mean(&[ca, cb]));
        assert_eq!(point[0].chi_m(), Some((c.gamma, c.value.value)));
        assert!(r.chi_shown().ends_with("(2 seeds)"), "{}", r.chi_shown());
        assert!(!ra.chi_shown().contains("seeds"), "{}", ra.chi_shown());
        assert_eq!(r.xi_peak, (ra.xi_peak + rb.xi_peak) / 2.0);
        // the time averages per run; the blocks pooled: their mean and spread over all 20
        assert_eq!(r.slow_runs, [ra.slow_runs[0], rb.slow_runs[0]]);
        let blocks = |d: &Path| -> Vec<f64> {
            let b: ProfileBlocks =
                serde_json::from_str(&std::fs::read_to_string(d.join(PROFILE_BLOCKS)).unwrap())
                    .unwrap();
            b.blocks
                .iter()
                .map(|x| x.slow_share(SLOW_FRACTION))
                .collect()
        };
        let mut all = blocks(&a);
        all.extend(blocks(&b));
        assert_eq!(all.len(), 20);
        assert_eq!(r.slow_blocks, mean_and_error(&all));
        assert!(r.slow_blocks.stderr.is_finite() && r.slow_blocks.stderr > 0.0);
        assert!(bare.slow_runs.is_empty() && bare.slow_blocks.value.is_nan());
        assert!(bare.slow_whole().is_nan());
    }

    #[test]
    fn the_answer_to_the_conjecture_follows_the_three_values() {
        let aqs = e(30.0, 1.0);
        for (walls, le, want) in [
            (e(20.0, 1.0), e(29.0, 1.0), Answer::Walls),
            (e(20.0, 1.0), e(21.0, 1.0), Answer::NotWalls),
            (e(29.5, 1.0), e(30.0, 1.0), Answer::NoReduction),
            (e(20.0, 1.0), e(40.0, 1.0), Answer::AboveAqs),
            // Lees-Edwards agrees with both walls and AQS
            (e(20.0, 1.0), e(25.0, 5.0), Answer::Undecided),
            (e(20.0, 1.0), e(21.0, f64::NAN), Answer::Undecided),
        ] {
            assert_eq!(Answer::of(walls, le, aqs), want, "{walls:?} {le:?}");
        }
        // half way: L - W = 5 of A - W = 10; errors 0.3 each give
        // sqrt((0.3/10)^2 (1 + 0.25 + 0.25)) = 0.0367
        match Answer::of(e(20.0, 0.3), e(25.0, 0.3), e(30.0, 0.3)) {
            Answer::Partly(f) => {
                assert!((f.value - 0.5).abs() < 1e-12);
                assert!(
                    (f.stderr - 0.03 * 1.5f64.sqrt()).abs() < 1e-12,
                    "{}",
                    f.stderr
                );
            }
            a => panic!("{a:?}"),
        }
    }

    #[test]
    fn the_damping_answer_follows_the_three_values() {
        let aqs = e(100.0, 2.0);
        for (paper, damped, want) in [
            (e(101.0, 2.0), e(99.0, 2.0), Inertia::NoExcess),
            (e(120.0, 2.0), e(101.0, 2.0), Inertia::Yes),
            (e(120.0, 2.0), e(110.0, 2.0), Inertia::Partly),
            (e(120.0, 2.0), e(119.0, 2.0), Inertia::No),
            (e(120.0, 2.0), e(130.0, 2.0), Inertia::No),
            (e(120.0, 2.0), e(90.0, 2.0), Inertia::BelowAqs),
            // between b = 1 and AQS, agreeing with both
            (e(120.0, 2.0), e(110.0, 6.0), Inertia::Undecided),
            (e(120.0, 2.0), e(101.0, f64::NAN), Inertia::Undecided),
        ] {
            assert_eq!(
                Inertia::of(paper, damped, aqs),
                want,
                "{paper:?} {damped:?}"
            );
        }
    }

    /// The damping scan's runs stay out of the rate scans and answer in their own section:
    /// Lees-Edwards at b = 3 a plateau at AQS's value, b = 1's 20% above it.
    #[test]
    fn damped_runs_answer_the_inertia_question_and_stay_out_of_the_rate_scans() {
        let paper: Vec<Row> = known_rows(Boundary::LeesEdwards)
            .into_iter()
            .filter(|r| r.n == 1600)
            .collect();
        let pl = Scan::all(&paper)[0].plateau.as_ref().unwrap().value;
        let aqs = vec![(
            1600,
            0.9,
            ChiM {
                gamma: 2e-3,
                value: e(pl.value / 1.2, pl.stderr),
                bound: false,
            },
        )];
        let damped = |rate: f64, scale: f64| {
            let mut r = paper.iter().find(|r| r.rate == rate).unwrap().clone();
            r.damping = 3.0;
            let c = r.chi.as_mut().unwrap();
            c.value = e(scale * c.value.value, c.value.stderr);
            r
        };
        let mut rows = paper.clone();
        rows.extend([damped(3e-6, 1.0 / 1.2), damped(1e-6, 1.0 / 1.2)]);
        let t = section(&rows, &aqs);
        let inertia = &t[t.find("### Inertia").unwrap()..];
        assert!(
            inertia.contains("**Answer**: N = 1600, phi = 0.9, Lees-Edwards: b = 3: ")
                && inertia.contains("; yes: "),
            "{inertia}"
        );
        assert_eq!(inertia.matches("| 1600 | 0.9 | Lees-Edwards |").count(), 2);
        // the rate scans and the main table hold b = 1 only: as without the damped runs
        let plain = section(&paper, &aqs);
        assert_eq!(
            &t[..t.find("### Inertia").unwrap()],
            &plain[..plain.find("### Localisation").unwrap()]
        );
        // b = 3 at one rate only: no plateau, so the answer is provisional
        let one: Vec<Row> = rows
            .iter()
            .filter(|r| r.rate != 1e-6 || r.damping == 1.0)
            .cloned()
            .collect();
        let t = section(&one, &aqs);
        assert!(
            t.contains("provisionally (a value without a plateau)"),
            "{t}"
        );
        // a state point of two seeds says so in the main table and in the damping table's
        // b = 1 column, and nowhere else
        let mut two = rows.clone();
        let i = two
            .iter()
            .position(|r| r.rate == 1e-6 && r.damping == 1.0)
            .unwrap();
        two[i].seeds = vec![1, 2];
        let t = section(&two, &aqs);
        let (main, inertia) = t.split_at(t.find("### Inertia").unwrap());
        assert_eq!(main.matches("(2 seeds)").count(), 1, "{main}");
        let b1 = inertia
            .lines()
            .find(|l| l.starts_with("| 1600 | 0.9 | Lees-Edwards | 1e-6 | 3 |"))
            .unwrap();
        assert!(b1.contains("(2 seeds)"), "{b1}");
        assert_eq!(inertia.matches("(2 seeds)").count(), 1, "{inertia}");
    }

    /// The N-scaling section fits AQS at the MD scans' phi and sizes only (not at another
    /// phi or N) and sets each plateau's exponent beside it: the known law's plateau goes as
    /// N, an AQS of N^1.5 lies 0.5 above it.
    #[test]
    fn the_plateau_exponent_is_set_beside_aqs_at_the_same_sizes() {
        let scans = Scan::all(&known_rows(Boundary::Walls));
        let c = |n: usize, phi: f64, x: f64| {
            let v = 0.01 * (n as f64).powf(x);
            (
                n,
                phi,
                ChiM {
                    gamma: 2e-3,
                    value: e(v, 0.02 * v),
                    bound: false,
                },
            )
        };
        let mut aqs: Vec<_> = [2500, 900, 1600].iter().map(|&n| c(n, 0.9, 1.5)).collect();
        aqs.extend([c(400, 0.9, 3.0), c(900, 0.86, 3.0)]);
        let t = n_dependence(&scans, &aqs);
        let line = t.lines().find(|l| l.starts_with("- AQS")).unwrap();
        assert!(
            line.starts_with(
                "- AQS, phi = 0.9, at the same N (900, 1600, 2500): chi_m ∝ N^x with x = 1.500 ± "
            ) && line.contains("(disagrees with x = 1)"),
            "{line}"
        );
        let d = NScaling::of(&scans, Boundary::Walls, 0.9)
            .plateau
            .unwrap()
            .exponent
            .value
            - 1.5;
        assert!((d + 0.5).abs() < 0.02, "{d}");
        assert!(line.contains(&format!("walls {d:.3} ± ")), "{line}");
        assert!(!n_dependence(&scans, &[]).contains("- AQS"));
    }

    #[test]
    fn the_section_states_the_answer_and_flags_bounds() {
        let mut rows = known_rows(Boundary::Walls);
        // Lees-Edwards: 20% above walls everywhere
        rows.extend(known_rows(Boundary::LeesEdwards).into_iter().map(|mut r| {
            let c = r.chi.as_mut().unwrap();
            c.value = e(1.2 * c.value.value, 1.2 * c.value.stderr);
            r
        }));
        rows[0].chi.as_mut().unwrap().bound = true;
        // AQS at N = 900 equal to Lees-Edwards' plateau, well above walls
        let le = Scan::all(&rows)
            .into_iter()
            .find(|s| s.n == 900 && s.boundary == Boundary::LeesEdwards)
            .unwrap();
        let pl = le.plateau.unwrap().value;
        let aqs = vec![(
            900,
            0.9,
            ChiM {
                gamma: 2e-3,
                value: e(pl.value, pl.stderr),
                bound: false,
            },
        )];
        let t = section(&rows, &aqs);
        assert!(t.contains("≥ "), "a bound is shown as one");
        assert!(
            t.contains("**Answer** (N = 900): yes"),
            "{}",
            &t[t.find("### The paper's").unwrap()..]
        );
        assert!(
            t.contains("0 of 36 time-averaged profiles localised"),
            "{t}"
        );
        // without the rates of the plateau the same values answer provisionally only (at
        // 3e-5 chi_m is 0.77 of the plateau: past the crossover at 1e-4, where it is half)
        let fast: Vec<Row> = rows.iter().filter(|r| r.rate >= 3e-5).cloned().collect();
        let t = section(&fast, &aqs);
        assert!(
            t.contains("**Answer** (N = 900): provisionally"),
            "{}",
            &t[t.find("### The paper's").unwrap()..]
        );
        // the same answer at two N, provisional at one: one answer, its provisional N named
        let mixed: Vec<Row> = rows
            .iter()
            .filter(|r| r.n == 900 || (r.n == 1600 && r.rate >= 3e-5))
            .cloned()
            .collect();
        let at = |b: Boundary| {
            let r = mixed
                .iter()
                .find(|r| r.n == 1600 && r.rate == 3e-5 && r.boundary == b)
                .unwrap();
            r.chi.unwrap()
        };
        let mut aqs2 = aqs.clone();
        aqs2.push((1600, 0.9, at(Boundary::LeesEdwards)));
        let t = section(&mixed, &aqs2);
        assert!(
            t.contains("**Answer** (N = 900, 1600): yes")
                && t.contains("at N = 1600 only provisionally"),
            "{}",
            &t[t.find("### The paper's").unwrap()..]
        );
        // from 1e-3 up chi_m is a tenth of the plateau: the scans answer nothing yet
        let faster: Vec<Row> = rows.into_iter().filter(|r| r.rate >= 1e-3).collect();
        let t = section(&faster, &aqs);
        assert!(
            t.contains("no answer yet") && t.contains("**Answer**: not measured"),
            "{}",
            &t[t.find("### The paper's").unwrap()..]
        );
    }
}
