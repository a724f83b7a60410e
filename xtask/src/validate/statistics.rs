//! T4: steady-state statistics of jamflow and LAMMPS, and `cargo xtask reference`, which
//! makes LAMMPS's side once and commits it to `reference/t4/`.
//!
//! Design, from measurement (README, "How jamflow is validated"): the pressure correlates
//! over strains of 0.1 and more, longer than any window one engine can afford at N = 900.
//! So each (N, phi) is sampled by S independent runs ("seeds"), each from its own steady
//! state (a random quench pre-sheared to strain 0.3 in coarse steps of 1e-3), each a short
//! fine window. Seed means are independent, and the standard error of a quantity is the
//! larger of (a) the spread of the seed means, std / sqrt(S), and (b) the Flyvbjerg-Petersen
//! blocked error within seeds, combined. Both engines start from the same committed states.

use super::{Check, Ctx};
use crate::lammps_env::{driver, read_csv, root};
use crate::pool;
use anyhow::{Context, Result};
use jamflow::analysis::stats::{blocked_mean, ks_two_sample};
use jamflow::io::lammps::{read_data, write_data};
use jamflow::minimize::{MinimizeParams, Minimizer};
use jamflow::neighbor::NeighborParams;
use jamflow::observables::events::{EventRule, Segmentation};
use jamflow::potential::Harmonic;
use jamflow::protocol::aqs::{Aqs, AqsParams};
use jamflow::protocol::prepare::random_state;
use jamflow::system::System;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// One T4 ensemble.
#[derive(Clone, Copy, Debug)]
pub struct Ensemble {
    n: usize,
    phi: f64,
    seeds: u64,
    steps: u64,
    /// Fine steps discarded after the switch from coarse pre-shear.
    transient: usize,
}

const PRESHEAR: f64 = 0.3;
const DGAMMA: f64 = 5e-5;
/// LAMMPS runs are cut into chunks of this many steps, so `reference` can resume.
const CHUNK: u64 = 500;
/// Workers of T4 and `reference`: this machine has two cores.
const WORKERS: usize = 2;

/// The committed ensembles (full validate and `cargo xtask reference`).
pub const FULL: [Ensemble; 2] = [
    Ensemble {
        n: 900,
        phi: 0.86,
        seeds: 8,
        steps: 3000,
        transient: 500,
    },
    Ensemble {
        n: 900,
        phi: 0.90,
        seeds: 8,
        steps: 3000,
        transient: 500,
    },
];
/// The smoke ensemble of `validate --quick` (fresh LAMMPS runs).
pub const QUICK: [Ensemble; 1] = [Ensemble {
    n: 256,
    phi: 0.90,
    seeds: 4,
    steps: 2000,
    transient: 300,
}];

impl Ensemble {
    fn name(&self, seed: u64) -> String {
        format!("N{}_phi{}_seed{seed}", self.n, self.phi)
    }
}

/// A steady state: seed `seed`'s random quench, pre-sheared to strain 0.3 in steps of 1e-3
/// at ftol 1e-10 (cheap; the fine protocol's own transient is discarded afterwards).
fn steady_start(n: usize, phi: f64, seed: u64) -> Result<jamflow::state::State> {
    let st = random_state(n, phi, 1000 + seed)?;
    let sys = System::new(st, Harmonic::default(), NeighborParams::default());
    Ok(jamflow::protocol::aqs::preshear(sys, PRESHEAR).state)
}

/// The start data file of one seed, made (and kept) in `dir` if missing.
fn start_file(dir: &Path, e: &Ensemble, seed: u64) -> Result<PathBuf> {
    let p = dir.join(format!("start_{}.data", e.name(seed)));
    if !p.exists() {
        write_data(&p, &steady_start(e.n, e.phi, seed)?)?;
    }
    Ok(p)
}

/// A recorded run: per-step series from the fine window.
#[derive(Default)]
struct Series {
    strain: Vec<f64>,
    energy: Vec<f64>,
    stress: Vec<f64>,
    pressure: Vec<f64>,
    z: Vec<f64>,
    z_nr: Vec<f64>,
}

fn jamflow_series(start: &Path, steps: u64) -> Result<Series> {
    let sys = System::new(
        read_data(start)?,
        Harmonic::default(),
        NeighborParams::default(),
    );
    let mut aqs = Aqs::start(
        sys,
        Minimizer::new(MinimizeParams::default()),
        AqsParams {
            steps,
            dgamma: DGAMMA,
            ..Default::default()
        },
    );
    let mut s = Series::default();
    let mut push = |x: &jamflow::protocol::aqs::Sample| {
        s.strain.push(x.strain);
        s.energy.push(x.energy);
        s.stress.push(x.shear_stress);
        s.pressure.push(x.pressure);
        s.z.push(x.z);
        s.z_nr.push(x.z_nr);
    };
    push(&aqs.last);
    for _ in 0..steps {
        push(&aqs.advance().0);
    }
    Ok(s)
}

fn lammps_series(csv: &Path) -> Result<Series> {
    let rows = read_csv(csv)?;
    let col = |k: &str| -> Result<Vec<f64>> {
        rows.iter()
            .map(|r| {
                r.get(k)
                    .copied()
                    .with_context(|| format!("{}: no column {k}", csv.display()))
            })
            .collect()
    };
    Ok(Series {
        strain: col("strain")?,
        energy: col("energy")?,
        stress: col("pxy")?.iter().map(|p| -p).collect(),
        pressure: col("pressure")?,
        z: col("z")?,
        z_nr: col("z_nr")?,
    })
}

/// Runs LAMMPS AQS from `start` for `steps` steps in resumable chunks under `work`, and
/// writes the concatenated CSV (with `header` comment lines) to `out`.
fn lammps_run(
    py: &Path,
    start: &Path,
    steps: u64,
    work: &Path,
    out: &Path,
    header: &str,
) -> Result<()> {
    std::fs::create_dir_all(work)?;
    let mut data = start.to_path_buf();
    let mut body = String::new();
    for c in 0..steps.div_ceil(CHUNK) {
        let first = c * CHUNK;
        let n = CHUNK.min(steps - first);
        let csv = work.join(format!("chunk{c:04}.csv"));
        let fin = work.join(format!("chunk{c:04}.data"));
        if !(csv.exists() && fin.exists()) {
            let (f, n) = (first.to_string(), n.to_string());
            let tmp = work.join(format!("chunk{c:04}.csv.part"));
            let tmpd = work.join(format!("chunk{c:04}.data.part"));
            driver(
                py,
                "aqs",
                &[
                    "--data",
                    data.to_str().unwrap(),
                    "--steps",
                    &n,
                    "--dgamma",
                    "5e-5",
                    "--ftol",
                    "1e-12",
                    "--style",
                    "cg",
                    "--first-step",
                    &f,
                    "--out",
                    tmp.to_str().unwrap(),
                    "--write-data",
                    tmpd.to_str().unwrap(),
                ],
            )?;
            std::fs::rename(&tmpd, &fin)?;
            std::fs::rename(&tmp, &csv)?;
        }
        let text = std::fs::read_to_string(&csv)?;
        let mut lines = text.lines().filter(|l| !l.starts_with('#'));
        let head = lines.next().context("empty chunk")?;
        if c == 0 {
            body.push_str(head);
            body.push('\n');
        }
        // each chunk's first row re-minimizes the previous chunk's last state: keep it once
        for l in lines.skip(usize::from(c > 0)) {
            body.push_str(l);
            body.push('\n');
        }
        data = fin;
    }
    jamflow::io::write_atomic(out, format!("{header}{body}").as_bytes())?;
    Ok(())
}

fn header(py: &Path, e: &Ensemble, seed: u64, start: &Path) -> Result<String> {
    let version = std::process::Command::new(py)
        .args([
            "-c",
            "import importlib.metadata as m; print(m.version('lammps'))",
        ])
        .output()?;
    let date = std::process::Command::new("date")
        .arg("-u")
        .arg("+%Y-%m-%dT%H:%M:%SZ")
        .output()?;
    Ok(format!(
        "# jamflow T4 reference: LAMMPS athermal quasistatic shear\n\
         # lammps_version: 22 Jul 2025 (PyPI lammps {})\n\
         # date: {}\n\
         # deck: lammps-inputs/aqs.in via reference/lammps_driver.py aqs (chunks of {CHUNK} steps)\n\
         # parameters: N={} phi={} seed={seed} start={} steps={} dgamma={DGAMMA} ftol=1e-12 (two-norm) min_style=cg\n\
         # tolerance: T4 means agree with jamflow within 3 combined standard errors; KS on stress drops must not reject at 1%\n",
        String::from_utf8_lossy(&version.stdout).trim(),
        String::from_utf8_lossy(&date.stdout).trim(),
        e.n,
        e.phi,
        start.file_name().unwrap().to_string_lossy(),
        e.steps
    ))
}

/// `cargo xtask reference`: (re)makes every committed LAMMPS reference file. Resumes: finished
/// files and finished chunks are kept. Runs two LAMMPS processes at a time.
pub fn reference(py: &Path) -> Result<()> {
    let dir = root().join("reference/t4");
    std::fs::create_dir_all(&dir)?;
    let mut jobs = Vec::new();
    for e in FULL {
        for seed in 1..=e.seeds {
            jobs.push((e, seed));
        }
    }
    // starting states first (jamflow, fast), then LAMMPS
    pool::run(jobs.clone(), WORKERS, "starting state", |(e, seed)| {
        start_file(&dir, &e, seed).map(|_| ())
    })?;
    pool::run(jobs, WORKERS, "LAMMPS run", |(e, seed)| {
        let out = dir.join(format!("lammps_{}.csv", e.name(seed)));
        if out.exists() {
            return Ok(());
        }
        let start = start_file(&dir, &e, seed)?;
        let work = root().join("target/reference-work").join(e.name(seed));
        eprintln!("reference: LAMMPS {} ({} steps)", e.name(seed), e.steps);
        lammps_run(
            py,
            &start,
            e.steps,
            &work,
            &out,
            &header(py, &e, seed, &start)?,
        )
    })
}

/// Per-seed statistics of one engine.
#[derive(Default)]
struct Stats {
    /// quantity -> per-seed samples
    samples: HashMap<&'static str, Vec<Vec<f64>>>,
    drops: Vec<f64>,
}

fn collect(stats: &mut Stats, s: &Series, transient: usize, rule: &EventRule) {
    let seg = Segmentation::new(&s.strain, &s.stress, &s.energy, rule);
    let t = transient;
    let mut add = |k: &'static str, v: Vec<f64>| stats.samples.entry(k).or_default().push(v);
    add("shear stress", s.stress[t..].to_vec());
    add("pressure", s.pressure[t..].to_vec());
    add("z", s.z[t..].to_vec());
    add("z_nr", s.z_nr[t..].to_vec());
    add(
        "g (elastic slope)",
        seg.elastic_slopes(&s.strain, &s.stress, t + 1),
    );
    let drops = seg.stress_drops(&s.stress, t + 1);
    stats.drops.extend(&drops);
    add("stress drop", drops);
    add(
        "elastic branch length",
        seg.branch_lengths(&s.strain, t + 1),
    );
}

/// Mean over seeds and its standard error: the larger of the seed-to-seed spread and the
/// blocked within-seed error. Returns (mean, stderr, mean block size, samples).
fn combine(per_seed: &[Vec<f64>]) -> (f64, f64, f64, usize) {
    let seeds: Vec<&Vec<f64>> = per_seed.iter().filter(|v| !v.is_empty()).collect();
    let all: Vec<f64> = seeds.iter().flat_map(|v| v.iter().copied()).collect();
    let n = all.len();
    let mean = all.iter().sum::<f64>() / n.max(1) as f64;
    let s = seeds.len() as f64;
    let means: Vec<f64> = seeds
        .iter()
        .map(|v| v.iter().sum::<f64>() / v.len() as f64)
        .collect();
    let mm = means.iter().sum::<f64>() / s;
    let between = (means.iter().map(|m| (m - mm).powi(2)).sum::<f64>() / (s - 1.0).max(1.0)).sqrt()
        / s.sqrt();
    let blocked: Vec<_> = seeds
        .iter()
        .filter(|v| v.len() >= 16)
        .map(|v| blocked_mean(v))
        .collect();
    let within = if blocked.is_empty() {
        f64::NAN
    } else {
        blocked.iter().map(|b| b.stderr.powi(2)).sum::<f64>().sqrt() / blocked.len() as f64
    };
    let block = blocked.iter().map(|b| b.block as f64).sum::<f64>() / blocked.len().max(1) as f64;
    (
        mean,
        between.max(if within.is_nan() { 0.0 } else { within }),
        block,
        n,
    )
}

/// Compares jamflow (run fresh) with LAMMPS (committed reference, or fresh in quick mode).
pub fn run(cx: &mut Ctx, quick: bool) -> Result<()> {
    let (py, work) = (cx.py.clone(), cx.work.clone());
    let (py, work) = (py.as_path(), work.as_path());
    let (ensembles, refdir): (&[Ensemble], PathBuf) = if quick {
        (&QUICK, work.join("t4"))
    } else {
        (&FULL, root().join("reference/t4"))
    };
    std::fs::create_dir_all(&refdir)?;
    for e in ensembles {
        let case = format!(
            "N={} phi={} {} seeds x {} steps",
            e.n, e.phi, e.seeds, e.steps
        );
        let seeds: Vec<u64> = (1..=e.seeds).collect();
        for &seed in &seeds {
            start_file(&refdir, e, seed)?;
        }
        if quick {
            pool::run(seeds.clone(), WORKERS, "LAMMPS run", |seed| {
                let out = refdir.join(format!("lammps_{}.csv", e.name(seed)));
                let start = start_file(&refdir, e, seed)?;
                let w = work.join("t4work").join(e.name(seed));
                let _ = std::fs::remove_dir_all(&w);
                lammps_run(py, &start, e.steps, &w, &out, &header(py, e, seed, &start)?)
            })?;
        }
        let results = Mutex::new(Vec::new());
        pool::run(seeds.clone(), WORKERS, "jamflow run", |seed| {
            let s = jamflow_series(&start_file(&refdir, e, seed)?, e.steps)?;
            results.lock().unwrap().push((seed, s));
            Ok(())
        })?;
        let mut js = results.into_inner().unwrap();
        js.sort_by_key(|(s, _)| *s);
        let (mut sj, mut sl) = (Stats::default(), Stats::default());
        for (seed, s) in &js {
            // one event rule for both engines: the box of the shared start
            let st = read_data(&start_file(&refdir, e, *seed)?)?;
            let rule = EventRule::new(st.cell.area(), st.len(), DGAMMA, None);
            collect(&mut sj, s, e.transient, &rule);
            let csv = refdir.join(format!("lammps_{}.csv", e.name(*seed)));
            let l = lammps_series(&csv)
                .with_context(|| format!("{}: run `cargo xtask reference` first", csv.display()))?;
            collect(&mut sl, &l, e.transient, &rule);
        }
        for q in [
            "shear stress",
            "pressure",
            "z",
            "z_nr",
            "g (elastic slope)",
            "stress drop",
            "elastic branch length",
        ] {
            let (mj, ej, bj, nj) = combine(&sj.samples[q]);
            let (ml, el, bl, nl) = combine(&sl.samples[q]);
            let comb = (ej * ej + el * el).sqrt();
            let blocks = |b: f64| {
                if b >= 1.0 {
                    format!("{b:.0}")
                } else {
                    "-".into()
                }
            };
            cx.check(Check { tier: "T4", case: &case, quantity: &format!(
                    "mean {q} (n = {nj} / {nl}; Flyvbjerg-Petersen block {} / {}; SE {ej:.2e} / {el:.2e}); difference in combined SEs",
                    blocks(bj),
                    blocks(bl)
                ), jamflow: mj, lammps: ml, difference: (mj - ml).abs() / comb, tolerance: 3.0 });
        }
        let (d, p) = ks_two_sample(&sj.drops, &sl.drops);
        cx.check(Check {
            tier: "T4",
            case: &case,
            quantity: &format!("KS p-value of stress drops (D = {d:.3}, pass if p >= 0.01)"),
            jamflow: p,
            lammps: p,
            difference: if p >= 0.01 { 0.0 } else { 1.0 },
            tolerance: 0.0,
        });
        let count = |s: &Stats| {
            s.samples["stress drop"]
                .iter()
                .map(|v| v.len())
                .sum::<usize>() as f64
        };
        let (cj, cl) = (count(&sj), count(&sl));
        let enough = if quick { 0.0 } else { 100.0 };
        cx.check(Check {
            tier: "T4",
            case: &case,
            quantity: &format!("plastic events in the window (>= {enough} each)"),
            jamflow: cj,
            lammps: cl,
            difference: if cj.min(cl) >= enough { 0.0 } else { 1.0 },
            tolerance: 0.0,
        });
    }
    Ok(())
}
