//! `jamflow analyze`: the paper's quasistatic observables of one AQS run (section
//! "Quasistatic simulations", figs. 1-6), every mean with a blocked standard error, written as
//! `analysis.json` plus histogram tables.

use crate::analysis::distribution::{quantile_sorted, Binning, Core, Estimate, Histogram, Moments};
use crate::analysis::fit::{
    fit_cutoff_power_law, fit_free_cutoff_power_law, CutoffPowerLawFit, FreeCutoffPowerLawFit,
};
use crate::analysis::located::Located;
use crate::analysis::rundata::RunData;
use crate::analysis::steady::{steady_window, SteadyWindow, Transient};
use crate::error::{Error, Result};
use crate::io::write_atomic;
use crate::observables::events::Segmentation;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The version tag of `analysis.json`.
///
/// 2: events by the dissipation rule (D > eps_D, stress-raising events included, drops only in
/// the Delta sigma statistics), `g_core` (Delta g = IQR / 1.349, the collapse centred on the
/// median), `plasticity.dissipation`, `max_nonaffine`, `smallest_drop`, `jamming.intermittent`.
/// 3: `g_small_tail`. 4: `plasticity.drop_fit_free`. 5: `run.mirror_events`,
/// `run.elastic_tail`.
pub const SCHEMA: &str = "jamflow-analysis/5";

/// The paper's rescaling of the width of P(g): Delta g ~ p^0.25 N^-1/2 (fig. 3).
pub const PAPER_BETA_G: f64 = crate::analysis::paper::get("beta_g").stated.value();
/// The paper's rescaling of the width of P(z): Delta z ~ p^-0.35 N^-1/2 (fig. 4).
pub const PAPER_BETA_Z: f64 = crate::analysis::paper::get("beta_z").stated.value();

/// Euler's constant gamma_E.
const EULER_GAMMA: f64 = 0.577_215_664_901_532_9;

/// The choices of an analysis.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct AnalysisParams {
    /// How much strain to discard.
    pub transient: Transient,
    /// Bins of each histogram.
    pub bins: usize,
    /// Lower cut-off of the stress-drop fit, in k; None: chosen by minimizing the
    /// Kolmogorov-Smirnov distance over candidates in the lower half of the drops (Clauset,
    /// Shalizi & Newman, SIAM Rev. 51, 661 (2009)).
    pub fit_x_min: Option<f64>,
    /// A minimum is "freely flowing" (unjammed) when its pressure is at or below this, in k
    /// (default [`crate::observables::events::UNJAMMED_PRESSURE`]).
    pub zero_pressure: f64,
}

impl Default for AnalysisParams {
    fn default() -> Self {
        AnalysisParams {
            transient: Transient::Auto,
            bins: 30,
            fit_x_min: None,
            zero_pressure: crate::observables::events::UNJAMMED_PRESSURE,
        }
    }
}

impl AnalysisParams {
    /// Checks ranges (flag names in the errors).
    pub fn validate(&self) -> Result<()> {
        if let Transient::Strain(g) = self.transient {
            if !(g.is_finite() && g >= 0.0) {
                return Err(Error::invalid("transient", g, "must be a strain >= 0"));
            }
        }
        if self.bins < 2 {
            return Err(Error::invalid("bins", self.bins, "must be >= 2"));
        }
        if let Some(x) = self.fit_x_min {
            if !(x.is_finite() && x > 0.0) {
                return Err(Error::invalid("fit-xmin", x, "must be a positive stress"));
            }
        }
        if !(self.zero_pressure.is_finite() && self.zero_pressure >= 0.0) {
            return Err(Error::invalid(
                "zero-pressure",
                self.zero_pressure,
                "must be a pressure >= 0",
            ));
        }
        Ok(())
    }
}

/// The run an analysis describes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunInfo {
    /// The run directory.
    pub dir: PathBuf,
    /// Number of discs N.
    pub n: usize,
    /// Packing fraction phi.
    pub phi: f64,
    /// Box length L, in d.
    pub box_length: f64,
    /// Strain step Delta gamma.
    pub dgamma: f64,
    /// Strain steps recorded.
    pub steps: usize,
    /// Total strain.
    pub strain: f64,
    /// Box area A, in d^2.
    pub area: f64,
    /// eps_D of the event rule used, in k d^2 (run.toml's `aqs.dissipation_threshold`, or the
    /// calibrated default for this A, N and Delta gamma).
    pub dissipation_threshold: f64,
    /// Plastic events in the steady window (D > eps_D, recomputed from observables.csv by
    /// the one rule, [`crate::observables::events::Segmentation`]).
    pub events: usize,
    /// Of those, the stress-raising ones (no drop; they end a branch).
    pub stress_raising_events: usize,
    /// Steady steps with D < -eps_D. No rearrangement gives D < 0, so these are elastic
    /// steps whose trapezoid error -A Delta gamma^3 sigma'' / 12 exceeds eps_D; that error
    /// takes both signs, so about as many elastic steps lie above eps_D and are counted as
    /// events: the mirror estimate of the false events.
    pub mirror_events: usize,
    /// The 99.9% quantile of -D over the steady steps with D < 0, in k d^2: the scale of the
    /// elastic tail that eps_D has to clear.
    #[serde(with = "crate::analysis::distribution::nullable")]
    pub elastic_tail: f64,
    /// Whether events.csv gave each event's largest non-affine displacement (false for an
    /// older run or a LAMMPS import: `plasticity.max_nonaffine` is then undefined).
    pub max_nonaffine_known: bool,
    /// Rows of events.csv (the engine's events over the whole run, transient included).
    pub events_csv: usize,
}

/// Plastic events and elastic branches.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Plasticity {
    /// Branch lengths Delta gamma (elastic strain between consecutive events, stress-raising
    /// ones included: the strain from the minimum after one event to the minimum before the
    /// next), dimensionless; branches that touch a freely flowing minimum are left out.
    pub branch_length: Moments,
    /// Branches left out of `branch_length` because they touch a freely flowing minimum.
    pub flowing_branches: usize,
    /// Mean strain between consecutive events (branch length + the event step), with error.
    pub event_spacing: Estimate,
    /// Stress drops Delta sigma > 0 (the stress-dropping events), in k.
    pub stress_drop: Moments,
    /// The smallest stress drop of the window, in k: the resolution of the drop statistics
    /// (null without drops).
    #[serde(with = "crate::analysis::distribution::nullable")]
    pub smallest_drop: f64,
    /// Energy drops E_before - E_after of the stress-dropping events, in k d^2 (negative
    /// where the step's work exceeded the release).
    pub energy_drop: Moments,
    /// Dissipation D of every event, in k d^2.
    pub dissipation: Moments,
    /// Largest single-disc non-affine displacement of each event, in d (NaN when events.csv
    /// does not give it: `run.max_nonaffine_known`).
    pub max_nonaffine: Moments,
    /// The yield stress sigma_y: the stress at the top of each branch (just before each
    /// event), in k (fig. 2).
    pub yield_stress: Moments,
    /// The fit P(dsigma) ~ dsigma^-1 exp(-dsigma / sigma_L) (fig. 5), when there are enough
    /// drops.
    pub drop_fit: Option<CutoffPowerLawFit>,
    /// The same fit with the exponent free, P ~ dsigma^-tau exp(-dsigma / s), from the same
    /// x_min: the paper's tau = 1 tested.
    pub drop_fit_free: Option<FreeCutoffPowerLawFit>,
    /// sigma_L / dsigma_avg (the paper: about 5).
    pub sigma_l_over_mean_drop: Option<Estimate>,
    /// What the fitted form predicts for sigma_L / dsigma_avg from the resolution alone:
    /// ln(sigma_L / dsigma_min) - 0.5772 (the mean of P ~ x^-1 exp(-x / sigma_L) cut at
    /// x_min << sigma_L is sigma_L / (ln(sigma_L / x_min) - Euler's gamma)).
    pub sigma_l_over_mean_drop_predicted: Option<f64>,
    /// dsigma_avg / dgamma_avg (drops over branches), a modulus to compare with g_avg (fig. 6
    /// caption).
    pub mean_drop_over_mean_branch: Estimate,
    /// (<sigma_before - sigma_after> over every event, rising ones negative) / dgamma_avg /
    /// g_avg: 1 when branches are straight and every event is resolved (the stress a
    /// branch gains is what the next event changes).
    pub consistency_ratio: Estimate,
}

/// Share of a branch, counted back from its event, whose states [`SmallGTail`] leaves out as
/// "close to a plastic event": a saddle-node instability softens the modulus as
/// (gamma_c - gamma)^1/2, so the softening is felt over a fraction of the branch, not a
/// fixed number of steps.
pub const NEAR_EVENT_SHARE: f64 = 0.2;

/// The small-g tail of P(g) (sec. 3.1.1 on fig. 3): the weight of the elastic steps whose
/// slope g lies below `threshold` = centre - 3 Delta g (0.13% for a Gaussian), over all of
/// them and over those more than `excluded_steps` steps before the next event (the paper:
/// suppressing the states close to plastic events reduces the small-g tail).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SmallGTail {
    /// centre - 3 width of [`Core`], in k.
    #[serde(with = "crate::analysis::distribution::nullable")]
    pub threshold: f64,
    /// Steps before each event left out: [`NEAR_EVENT_SHARE`] of the mean branch, at least 1.
    pub excluded_steps: usize,
    /// Fraction of all elastic slopes below the threshold.
    #[serde(with = "crate::analysis::distribution::nullable")]
    pub weight: f64,
    /// The same over the slopes kept.
    #[serde(with = "crate::analysis::distribution::nullable")]
    pub weight_away: f64,
    /// Slopes kept.
    pub kept: usize,
}

impl SmallGTail {
    /// From the slopes `g[i]` of elastic steps `step[i]`, the event indices `events`
    /// (ascending), the core of P(g) and the mean branch length in steps.
    pub fn of(g: &[f64], step: &[usize], events: &[usize], core: &Core, branch_steps: f64) -> Self {
        let threshold = core.centre.value - 3.0 * core.width.value;
        let excluded_steps = if branch_steps.is_finite() {
            ((NEAR_EVENT_SHARE * branch_steps).round() as usize).max(1)
        } else {
            1
        };
        let near = |k: usize| {
            let next = events.partition_point(|&e| e <= k);
            events.get(next).is_some_and(|&e| e - k <= excluded_steps)
        };
        let below =
            |v: &[f64]| v.iter().filter(|&&x| x < threshold).count() as f64 / v.len() as f64;
        let away: Vec<f64> = g
            .iter()
            .zip(step)
            .filter(|(_, &k)| !near(k))
            .map(|(&x, _)| x)
            .collect();
        SmallGTail {
            threshold,
            excluded_steps,
            weight: below(g),
            weight_away: below(&away),
            kept: away.len(),
        }
    }
}

/// Intermittency: passages between freely flowing (p <= threshold) and jammed minima.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Jamming {
    /// The pressure threshold, in k.
    pub zero_pressure: f64,
    /// Fraction of steady minima that are freely flowing.
    pub unjammed_fraction: f64,
    /// Jamming events: passages free -> jammed that return to free within the window.
    pub events: usize,
    /// Jamming events per unit strain.
    #[serde(with = "crate::analysis::distribution::nullable")]
    pub rate: f64,
    /// Some steady minimum is freely flowing: the run is intermittent, and its P(g), branch
    /// and drop statistics mix flowing stretches with jammed ones (figures 3 and 6 mark or
    /// leave out such runs).
    pub intermittent: bool,
}

/// Everything `jamflow analyze` reports for one run (`analysis.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Analysis {
    /// [`SCHEMA`].
    pub schema: String,
    /// jamflow version.
    pub jamflow_version: String,
    /// The run.
    pub run: RunInfo,
    /// The choices made.
    pub params: AnalysisParams,
    /// The steady window.
    pub steady: SteadyWindow,
    /// Shear stress sigma over the steady minima, in k: its variance is the paper's stress
    /// fluctuation `<(sigma - <sigma>)^2>`.
    pub stress: Moments,
    /// Pressure p, in k.
    pub pressure: Moments,
    /// Energy per disc E / N, in k d^2.
    pub energy_per_disc: Moments,
    /// Contact number z (rattlers included, the paper's fig. 4).
    pub z: Moments,
    /// Contact number of the non-rattlers z_nr.
    pub z_nr: Moments,
    /// The local slope g = d sigma / d gamma on elastic steps between jammed minima (the
    /// paper's nonlinear modulus, fig. 3), in k; g_avg = mean. Its std includes the far tail
    /// of soft steps.
    pub g: Moments,
    /// The Gaussian core of P(g): the paper's Delta g = IQR / 1.349 (`width`), centred on the
    /// median, in k.
    pub g_core: Core,
    /// The small-g tail of P(g), with and without the states close to events.
    pub g_small_tail: SmallGTail,
    /// The analytic shear modulus G of each steady minimum, when observables.csv has a
    /// `shear_modulus` column, in k.
    pub g_analytic: Option<Moments>,
    /// Plastic events and branches.
    pub plasticity: Plasticity,
    /// Intermittency near phi_c.
    pub jamming: Jamming,
    /// The events located below the strain step, when the run located them
    /// (`aqs.locate_events`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub located: Option<Located>,
    /// Table name -> file name of the histograms written beside analysis.json.
    pub tables: BTreeMap<String, String>,
    /// Things the reader should know (too few events, no steady state, ...).
    pub warnings: Vec<String>,
}

/// Histogram tables of an analysis, by name.
pub type Tables = BTreeMap<String, Histogram>;

/// Histogram edges for a quantity on a lattice of spacing `step` (z = 2 contacts / N takes
/// values 2k/N): one bin per lattice value, grouped `group` at a time, so bins never alias.
fn lattice_edges(x: &[f64], step: f64, max_bins: usize) -> Vec<f64> {
    let lo = x.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = x.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if !(lo.is_finite() && hi.is_finite()) {
        return Vec::new();
    }
    let values = ((hi - lo) / step).round() as usize + 1;
    let group = values.div_ceil(max_bins.max(1)).max(1);
    let bins = values.div_ceil(group);
    (0..=bins)
        .map(|k| lo - 0.5 * step + (k * group) as f64 * step)
        .collect()
}

/// The lower cut-off minimizing the KS distance of the fit, over up to 60 candidates among
/// the lower half of the samples.
pub(crate) fn choose_x_min(drops: &[f64]) -> Option<f64> {
    let mut s: Vec<f64> = drops.iter().copied().filter(|v| *v > 0.0).collect();
    s.sort_by(f64::total_cmp);
    let half = s.len() / 2;
    if half < 3 {
        return s.first().copied();
    }
    let stride = half.div_ceil(60).max(1);
    (0..half)
        .step_by(stride)
        .filter_map(|i| fit_cutoff_power_law(&s, s[i]).map(|f| (s[i], f.ks_distance)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(x, _)| x)
}

/// Counts jamming events in the pressure series: maximal runs of jammed minimum
/// (p > threshold) with a free minimum on both sides.
pub fn count_jamming_events(pressure: &[f64], threshold: f64) -> usize {
    let mut events = 0;
    let mut seen_free = false;
    let mut in_jam = false;
    for &p in pressure {
        let free = p <= threshold;
        if free {
            if in_jam && seen_free {
                events += 1;
            }
            in_jam = false;
            seen_free = true;
        } else {
            in_jam = true;
        }
    }
    events
}

/// The warning for a run still in its start-up transient: how long a run would be needed and
/// the command that makes it. The automatic rule wants the stress to reach its late mean in the
/// first half; a longer run raises that mean, so the estimate is four times the strain where the
/// stress first reached it (or the whole run's when it never did), in steps of the run's dgamma,
/// rounded up to a thousand.
fn no_steady_state(data: &RunData, w: &crate::analysis::steady::SteadyWindow) -> String {
    let total =
        data.strain.last().copied().unwrap_or(0.0) - data.strain.first().copied().unwrap_or(0.0);
    let reach = if w.transient_strain.is_finite() && w.transient_strain > 0.0 {
        w.transient_strain
    } else {
        total
    };
    let steps = if data.dgamma > 0.0 {
        ((4.0 * reach.max(total / 2.0) / data.dgamma / 1000.0).ceil() as u64).max(1) * 1000
    } else {
        0
    };
    let dir = data.dir.display().to_string();
    let long = format!("{}_long", dir.trim_end_matches('/'));
    format!(
        "no steady state: the stress did not reach its second-half mean in the first half of \
         the run (or the transient cuts everything); statistics are of a transient. This run \
         covers strain {}; about {steps} steps of {} (strain {}) would be needed: \
         `jamflow aqs --spec {dir}/run.toml --steps {steps} --out {long}`, then \
         `jamflow analyze {long}`",
        crate::io::fmt_human(total),
        crate::io::fmt_human(data.dgamma),
        crate::io::fmt_human(steps as f64 * data.dgamma),
    )
}

/// Analyzes one run: the result and its histogram tables.
pub fn analyze(data: &RunData, params: &AnalysisParams) -> Result<(Analysis, Tables)> {
    let mut warnings = Vec::new();
    let nmin = data.strain.len();
    let w = steady_window(&data.strain, &data.stress, params.transient);
    if w.samples < 2 {
        return Err(Error::invalid(
            "transient",
            w.transient_strain,
            &format!(
                "leaves fewer than two minima of {} ({})",
                nmin,
                data.dir.display()
            ),
        ));
    }
    if !w.reached {
        warnings.push(no_steady_state(data, &w));
    }
    let from = w.first;
    let rule = data.rule();
    let seg = Segmentation::new(&data.strain, &data.stress, &data.energy, &rule);
    if let Some(t) = data.legacy_stress_drop_tol {
        warnings.push(format!(
            "run.toml sets the old rule's aqs.stress_drop_tol = {t:e}, which is ignored: events \
             are recomputed from observables.csv as steps that dissipate D > eps_D = {:e} k d^2",
            rule.threshold
        ));
    }
    if data.max_nonaffine.is_none() {
        warnings.push(
            "events.csv gives no max_nonaffine (an older run, or a LAMMPS import): events are \
             recomputed from observables.csv, and their largest non-affine displacement is \
             unknown (NaN)"
                .into(),
        );
    }
    // an event at k uses the minimum k - 1 (the top of its branch): keep k - 1 >= from
    let from_ev = from + 1;
    // freely flowing minima (p <= zero_pressure, sigma ~ 0) are no elastic branch: the slopes
    // and branches of an intermittent run keep the jammed stretches only
    let jammed = |k: usize| data.pressure[k] > params.zero_pressure;
    let steps = seg.elastic_steps(nmin, from_ev);
    let slope_steps: Vec<usize> = steps
        .iter()
        .copied()
        .filter(|&k| jammed(k - 1) && jammed(k))
        .collect();
    let slopes: Vec<f64> = slope_steps
        .iter()
        .map(|&k| (data.stress[k] - data.stress[k - 1]) / (data.strain[k] - data.strain[k - 1]))
        .collect();
    let all_branches = seg.branches(from_ev);
    let branches: Vec<f64> = all_branches
        .iter()
        .filter(|&&(a, b)| (a..=b).all(jammed))
        .map(|&(a, b)| data.strain[b] - data.strain[a])
        .collect();
    let flowing_steps = steps.len() - slopes.len();
    let flowing_branches = all_branches.len() - branches.len();
    let drops = seg.stress_drops(&data.stress, from_ev);
    let edrops = seg.energy_drops(&data.energy, from_ev);
    let dissipations = seg.dissipations(from_ev);
    let changes = seg.event_stress_changes(&data.stress, from_ev);
    let (_, rising) = seg.counts(from_ev);
    let tops = seg.yield_stresses(&data.stress, from_ev);
    let events: Vec<usize> = seg
        .events
        .iter()
        .copied()
        .filter(|&k| k >= from_ev)
        .collect();
    let spacing: Vec<f64> = events
        .windows(2)
        .map(|p| data.strain[p[1]] - data.strain[p[0]])
        .collect();
    let max_u: Vec<f64> = events
        .iter()
        .map(|&k| {
            let step = data.steps.get(k).copied();
            data.max_nonaffine
                .as_ref()
                .and_then(|m| m.iter().find(|e| Some(e.0) == step))
                .map_or(f64::NAN, |e| e.1)
        })
        .collect();
    if events.len() < 10 {
        warnings.push(format!(
            "only {} plastic events in the steady window: event statistics are rough",
            events.len()
        ));
    }
    // -D of the steady steps that dissipate less than nothing (elastic by energy balance)
    let mut negative_d: Vec<f64> = (from_ev..nmin)
        .map(|k| {
            -crate::observables::events::dissipation(
                data.area,
                data.strain[k] - data.strain[k - 1],
                data.stress[k - 1],
                data.energy[k - 1],
                data.stress[k],
                data.energy[k],
            )
        })
        .filter(|&d| d > 0.0)
        .collect();
    negative_d.sort_by(f64::total_cmp);
    let win = |v: &[f64]| v[from..].to_vec();
    let stress = Moments::of(&win(&data.stress));
    let pressure = Moments::of(&win(&data.pressure));
    let epd: Vec<f64> = win(&data.energy)
        .iter()
        .map(|e| e / data.n as f64)
        .collect();
    let z = Moments::of(&win(&data.z));
    let z_nr = Moments::of(&win(&data.z_nr));
    let g = Moments::of(&slopes);
    let g_core = Core::of(&slopes);
    let branch_length = Moments::of(&branches);
    let g_small_tail = SmallGTail::of(
        &slopes,
        &slope_steps,
        &seg.events,
        &g_core,
        branch_length.mean.value / data.dgamma,
    );
    let g_analytic = data.shear_modulus.as_ref().map(|gm| Moments::of(&win(gm)));
    let stress_drop = Moments::of(&drops);
    let x_min = params.fit_x_min.or_else(|| choose_x_min(&drops));
    let drop_fit = x_min.and_then(|x| fit_cutoff_power_law(&drops, x));
    let drop_fit_free = x_min.and_then(|x| fit_free_cutoff_power_law(&drops, x));
    if drop_fit.is_none() {
        warnings.push("too few stress drops for the fit of P(dsigma)".into());
    }
    let mean_drop_over_mean_branch = stress_drop.mean.ratio(branch_length.mean);
    let smallest_drop = drops.iter().copied().fold(f64::NAN, f64::min);
    let free = data.pressure[from..]
        .iter()
        .filter(|&&p| p <= params.zero_pressure)
        .count();
    let jam_events = count_jamming_events(&data.pressure[from..], params.zero_pressure);
    let window_strain = data.strain[nmin - 1] - data.strain[from];
    if free > 0 {
        warnings.push(format!(
            "{free} freely flowing minima (p <= {:e}): the run is in the intermittent regime; \
             P(g) leaves out the {flowing_steps} elastic steps and the branch lengths the \
             {flowing_branches} branches that touch a flowing minimum, but z, the stress and the \
             event statistics still mix jammed and unjammed states",
            params.zero_pressure
        ));
    }
    let plasticity = Plasticity {
        event_spacing: Moments::of(&spacing).mean,
        energy_drop: Moments::of(&edrops),
        dissipation: Moments::of(&dissipations),
        max_nonaffine: Moments::of(&max_u),
        yield_stress: Moments::of(&tops),
        sigma_l_over_mean_drop: drop_fit.map(|f| f.scale.ratio(stress_drop.mean)),
        sigma_l_over_mean_drop_predicted: drop_fit
            .map(|f| (f.scale.value / smallest_drop).ln() - EULER_GAMMA)
            .filter(|v| v.is_finite()),
        smallest_drop,
        consistency_ratio: Moments::of(&changes)
            .mean
            .ratio(branch_length.mean)
            .ratio(g.mean),
        mean_drop_over_mean_branch,
        drop_fit,
        drop_fit_free,
        branch_length,
        flowing_branches,
        stress_drop,
    };
    // tables: about sqrt(n) bins (5 at least, `bins` at most), so sparse samples stay readable
    let nb = |n: usize| ((n as f64).sqrt().round() as usize).clamp(5, params.bins.max(5));
    let mut t = Tables::new();
    let scaled = |x: &[f64], m: f64| x.iter().map(|v| v / m).collect::<Vec<f64>>();
    t.insert(
        "stress_drop".into(),
        Histogram::new(&drops, nb(drops.len()), Binning::Linear),
    );
    t.insert(
        "stress_drop_log".into(),
        Histogram::new(&drops, nb(drops.len()), Binning::Log),
    );
    let md = plasticity.stress_drop.mean.value;
    t.insert(
        "stress_drop_scaled".into(),
        Histogram::new(&scaled(&drops, md), nb(drops.len()), Binning::Linear),
    );
    t.insert(
        "stress_drop_scaled_log".into(),
        Histogram::new(&scaled(&drops, md), nb(drops.len()), Binning::Log),
    );
    t.insert(
        "energy_drop_log".into(),
        Histogram::new(&edrops, nb(edrops.len()), Binning::Log),
    );
    t.insert(
        "branch_length".into(),
        Histogram::new(&branches, nb(branches.len()), Binning::Linear),
    );
    let mb = plasticity.branch_length.mean.value;
    t.insert(
        "branch_length_scaled".into(),
        Histogram::new(&scaled(&branches, mb), nb(branches.len()), Binning::Linear),
    );
    t.insert(
        "yield_stress".into(),
        Histogram::new(&tops, nb(tops.len()), Binning::Linear),
    );
    t.insert(
        "g".into(),
        Histogram::core(&slopes, nb(slopes.len()), 0.005),
    );
    if let Some(gm) = &data.shear_modulus {
        t.insert(
            "g_analytic".into(),
            Histogram::new(&win(gm), nb(gm.len() - from), Binning::Linear),
        );
    }
    let zs = win(&data.z);
    let zstep = 2.0 / data.n as f64;
    t.insert(
        "z".into(),
        Histogram::with_edges(&zs, lattice_edges(&zs, zstep, params.bins)),
    );
    let zn = win(&data.z_nr);
    // z_nr = 2 C / (N - rattlers) is not on one lattice: plain bins
    t.insert(
        "z_nr".into(),
        Histogram::new(&zn, nb(zn.len()), Binning::Linear),
    );
    // the paper's collapses: x = (q - q_avg) / (p^beta N^-1/2), P scaled by the same factor
    let p = pressure.mean.value;
    let nf = data.n as f64;
    // P(g) is centred on its core (the median), not on a mean pulled down by the soft tail
    for (name, q, m, beta, hist) in [
        (
            "g_collapse",
            &slopes,
            g_core.centre.value,
            PAPER_BETA_G,
            None,
        ),
        (
            "z_collapse",
            &zs,
            z.mean.value,
            PAPER_BETA_Z,
            Some(lattice_edges(&zs, zstep, params.bins)),
        ),
    ] {
        let s = p.powf(beta) / nf.sqrt();
        let x: Vec<f64> = q.iter().map(|v| (v - m) / s).collect();
        let h = match hist {
            Some(e) => Histogram::with_edges(&x, e.iter().map(|v| (v - m) / s).collect()),
            None => Histogram::core(&x, nb(x.len()), 0.005),
        };
        t.insert(name.into(), h);
    }
    let tables = t
        .keys()
        .map(|k| (k.clone(), format!("hist_{k}.csv")))
        .collect();
    let a = Analysis {
        schema: SCHEMA.into(),
        jamflow_version: env!("CARGO_PKG_VERSION").into(),
        run: RunInfo {
            dir: std::path::absolute(&data.dir).unwrap_or_else(|_| data.dir.clone()),
            n: data.n,
            phi: data.phi,
            box_length: data.box_length,
            dgamma: data.dgamma,
            steps: nmin - 1,
            strain: data.strain[nmin - 1] - data.strain[0],
            area: data.area,
            dissipation_threshold: rule.threshold,
            events: events.len(),
            stress_raising_events: rising,
            mirror_events: negative_d.iter().filter(|&&d| d > rule.threshold).count(),
            elastic_tail: quantile_sorted(&negative_d, 0.999),
            max_nonaffine_known: data.max_nonaffine.is_some(),
            events_csv: data.events_csv,
        },
        params: *params,
        steady: w,
        stress,
        pressure,
        energy_per_disc: Moments::of(&epd),
        z,
        z_nr,
        g,
        g_core,
        g_small_tail,
        g_analytic,
        plasticity,
        jamming: Jamming {
            zero_pressure: params.zero_pressure,
            unjammed_fraction: free as f64 / w.samples as f64,
            events: jam_events,
            rate: if window_strain > 0.0 {
                jam_events as f64 / window_strain
            } else {
                f64::NAN
            },
            intermittent: free > 0,
        },
        located: data.instabilities.as_ref().map(|rows| {
            Located::of(
                rows,
                &data.steps,
                &data.stress,
                &data.energy,
                data.n,
                from_ev,
                g.mean.value,
                data.dgamma,
            )
        }),
        tables,
        warnings,
    };
    Ok((a, t))
}

/// Writes `analysis.json` and the tables into `out` (created if needed), atomically.
pub fn write_analysis(out: &Path, a: &Analysis, t: &Tables) -> Result<()> {
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    for (k, h) in t {
        write_atomic(&out.join(&a.tables[k]), h.to_csv().as_bytes())?;
    }
    let json = serde_json::to_string_pretty(a).expect("analysis serializes");
    write_atomic(&out.join("analysis.json"), json.as_bytes())
}

/// Reads an `analysis.json` written by [`write_analysis`].
pub fn read_analysis(path: &Path) -> Result<Analysis> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let a: Analysis = serde_json::from_str(&text).map_err(|e| Error::Parse {
        path: path.to_path_buf(),
        line: e.line(),
        msg: e.to_string(),
    })?;
    if a.schema != SCHEMA {
        return Err(Error::Parse {
            path: path.to_path_buf(),
            line: 1,
            msg: format!("schema `{}`, expected `{SCHEMA}`", a.schema),
        });
    }
    Ok(a)
}

/// Reads a histogram table of an analysis in `dir`.
pub fn read_table(dir: &Path, a: &Analysis, name: &str) -> Option<Histogram> {
    let p = dir.join(a.tables.get(name)?);
    Histogram::from_csv(&p, &std::fs::read_to_string(&p).ok()?).ok()
}

/// Reads, analyzes and writes one run; `out` None writes into the run directory.
pub fn analyze_run(dir: &Path, out: Option<&Path>, params: &AnalysisParams) -> Result<Analysis> {
    // a LAMMPS job made by `jamflow export-lammps`: convert its aqs.csv first
    if dir.join(crate::run::layout::lammps_job::CSV).exists()
        && !dir.join(crate::run::layout::OBSERVABLES).exists()
    {
        crate::run::lammps::import_lammps_run(dir)?;
    }
    let data = RunData::read(dir)?;
    let (a, t) = analyze(&data, params)?;
    write_analysis(out.unwrap_or(dir), &a, &t)?;
    Ok(a)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_small_g_tail_is_the_soft_steps_before_events() {
        // branches of 100 steps with a core spread uniformly over [0.99, 1.01]; the last 5
        // steps before each event are soft (g = 0.5): 5% of the slopes lie in the tail, none
        // of those more than 20 steps (NEAR_EVENT_SHARE of a branch) before an event
        let (mut g, mut step, mut events) = (Vec::new(), Vec::new(), Vec::new());
        for k in 0..1000usize {
            if k % 100 == 99 {
                events.push(k);
                continue;
            }
            let to_event = 99 - k % 100;
            step.push(k);
            g.push(if to_event <= 5 {
                0.5
            } else {
                0.99 + 0.02 * ((k * 37) % 101) as f64 / 100.0
            });
        }
        let core = Core::of(&g);
        let t = SmallGTail::of(&g, &step, &events, &core, 100.0);
        assert_eq!(t.excluded_steps, 20);
        assert!(
            (t.threshold - (1.0 - 3.0 * 0.02 / 2.0 / 1.349)).abs() < 2e-3,
            "{t:?}"
        );
        assert!((t.weight - 50.0 / 990.0).abs() < 1e-12, "{t:?}");
        assert_eq!(t.weight_away, 0.0);
        assert_eq!(t.kept, 10 * (99 - 20));
    }

    /// A sawtooth: teeth of slope g0 with `k` elastic steps each, then a drop to 0; the energy
    /// rises on elastic steps and falls at events, as it does for a real run.
    fn sawtooth(teeth: usize, k: usize, g0: f64, dg: f64) -> RunData {
        let mut d = RunData {
            n: 100,
            phi: 0.9,
            box_length: 10.0,
            dgamma: dg,
            area: 100.0,
            ..Default::default()
        };
        let (mut s, mut e) = (0.0, 0.0);
        for i in 0..=teeth * (k + 1) {
            if i > 0 && i % (k + 1) == 0 {
                s = 0.0;
                e -= 1.0;
            } else if i > 0 {
                // elastic: dE = A sigma dgamma exactly on a straight branch (D = 0)
                e += d.area * (s + 0.5 * g0 * dg) * dg;
                s += g0 * dg;
            }
            d.strain.push(i as f64 * dg);
            d.stress.push(s);
            d.energy.push(e);
            d.pressure.push(0.01);
            d.z.push(4.0 + 0.02 * (i % 3) as f64);
            d.z_nr.push(4.1);
        }
        d
    }

    #[test]
    fn an_elastic_step_storing_more_than_its_work_is_a_mirror_event() {
        // one elastic step of a sawtooth stores 3 eps_D more than the work done on it (D < 0,
        // which no rearrangement gives): it stays elastic and is counted as a mirror event
        let (teeth, k, g0, dg) = (40, 19, 0.5, 1e-4);
        let mut d = sawtooth(teeth, k, g0, dg);
        let eps = d.rule().threshold;
        for e in &mut d.energy[105..] {
            *e += 3.0 * eps;
        }
        let p = AnalysisParams {
            transient: Transient::Strain(0.0),
            ..Default::default()
        };
        let (a, _) = analyze(&d, &p).unwrap();
        assert_eq!(a.run.events, teeth);
        assert_eq!(a.run.mirror_events, 1);
        // the 99.9% quantile of a few hundred rounding-sized -D and the one 3 eps_D falls
        // between its two largest values
        assert!(
            a.run.elastic_tail > eps && a.run.elastic_tail <= 3.0 * eps,
            "{} against eps_D {eps}",
            a.run.elastic_tail
        );
    }

    #[test]
    fn a_sawtooth_gives_its_branches_drops_slopes_and_yield_stress() {
        let (teeth, k, g0, dg) = (40, 19, 0.5, 1e-4);
        let d = sawtooth(teeth, k, g0, dg);
        let p = AnalysisParams {
            transient: Transient::Strain(0.0),
            ..Default::default()
        };
        let (a, t) = analyze(&d, &p).unwrap();
        assert_eq!(a.run.events, teeth);
        // straight branches: D = 0 to rounding on every elastic step, so no mirror events
        assert_eq!(a.run.mirror_events, 0);
        assert!(
            a.run.elastic_tail < 1e-12 * d.area,
            "{}",
            a.run.elastic_tail
        );
        let pl = &a.plasticity;
        // every tooth climbs k steps of g0 dg: drop = k g0 dg, branch = k dg of elastic
        // strain from the minimum after one drop to the one before the next
        let drop = k as f64 * g0 * dg;
        assert!((pl.stress_drop.mean.value - drop).abs() < 1e-12);
        assert!(pl.stress_drop.std.value < 1e-12);
        assert!((pl.yield_stress.mean.value - drop).abs() < 1e-12);
        assert!((pl.branch_length.mean.value - k as f64 * dg).abs() < 1e-12);
        assert!((pl.event_spacing.value - (k + 1) as f64 * dg).abs() < 1e-12);
        assert!((a.g.mean.value - g0).abs() < 1e-9 && a.g.std.value < 1e-9);
        assert!((a.g_core.centre.value - g0).abs() < 1e-9 && a.g_core.width.value < 1e-9);
        assert_eq!(a.run.stress_raising_events, 0);
        assert!(!a.run.max_nonaffine_known && a.plasticity.max_nonaffine.mean.value.is_nan());
        assert!((pl.smallest_drop - drop).abs() < 1e-12);
        // straight branches, every drop resolved: dsigma_avg / dgamma_avg = g_avg
        assert!((pl.consistency_ratio.value - 1.0).abs() < 1e-9);
        assert_eq!(t["stress_drop"].counts.iter().sum::<u64>(), teeth as u64);
        assert_eq!(
            t["branch_length"].counts.iter().sum::<u64>(),
            teeth as u64 - 1
        );
        // mean stress of a sawtooth: g0 dg k (k+1)/2 / (k+1) over each period
        assert!((a.stress.mean.value - g0 * dg * k as f64 / 2.0).abs() < 1e-5);
        assert_eq!(a.jamming.events, 0);
        assert_eq!(a.jamming.unjammed_fraction, 0.0);
        // z alternates 4, 4.02, 4.04 on the 2/N = 0.02 lattice: three full bins
        let hz = &t["z"];
        assert_eq!(hz.counts.iter().filter(|&&c| c > 0).count(), 3);
    }

    #[test]
    fn a_freely_flowing_stretch_is_left_out_of_the_slopes_and_branches() {
        // tooth 10 (minima 200..=219) flows freely: p = 0 (its sigma and E are left as the
        // sawtooth's, so only the pressure tells)
        let (teeth, k, g0, dg) = (40, 19, 0.5, 1e-4);
        let mut d = sawtooth(teeth, k, g0, dg);
        for p in &mut d.pressure[200..220] {
            *p = 0.0;
        }
        let p = AnalysisParams {
            transient: Transient::Strain(0.0),
            ..Default::default()
        };
        let (a, _) = analyze(&d, &p).unwrap();
        let (b, _) = analyze(&sawtooth(teeth, k, g0, dg), &p).unwrap();
        assert!(a.jamming.intermittent && !b.jamming.intermittent);
        // events every 20 steps: the branch of minima 200..=219 flows and is left out
        assert_eq!(a.plasticity.flowing_branches, 1);
        assert_eq!(
            a.plasticity.branch_length.n,
            b.plasticity.branch_length.n - 1
        );
        // and so are its 19 elastic steps 201..=219 (steps 200 and 220 are events)
        assert_eq!(a.g.n, b.g.n - 19);
        assert!(a.warnings.iter().any(|w| w.contains("19 elastic steps")));
    }

    #[test]
    fn jamming_events_are_passages_from_free_to_jammed_and_back() {
        let th = 1e-7;
        let p = [0.0, 1e-3, 1e-3, 0.0, 0.0, 2e-3, 0.0, 5e-3, 5e-3];
        // free, jam, free, jam, free, jam (not closed): 2 complete events
        assert_eq!(count_jamming_events(&p, th), 2);
        assert_eq!(count_jamming_events(&[1e-3; 5], th), 0);
    }
}
