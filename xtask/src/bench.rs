//! `cargo xtask bench`: jamflow's speed, as medians and ratios (the machines are noisy).
//!
//! - default: jamflow alone, force evaluation and AQS step at N = 900 and 2500;
//! - `--vs-lammps`: LAMMPS (`lmp`, serial, `lammps-inputs/bench.in`) and jamflow one after the
//!   other in the same run, from the same steady-state data file, with the same stopping rule
//!   (|F|_2 <= ftol), over the same consecutive steps; ratios of total wall time, median step,
//!   force evaluations and cost per evaluation; jamflow on 1 and 2 threads; then walled MD,
//!   microseconds per step against `lmp` on `lammps-inputs/md.in`;
//! - `--scaling`: time per elastic AQS step for N = 900 to 10^5 (ftol = 1e-12 sqrt(N/2500)
//!   above N = 2500), a CSV and the log-log slope.

use anyhow::{Context, Result};
use jamflow::io::lammps::{read_data, write_data};
use jamflow::minimize::{MinimizeParams, Minimizer, MinimizerKind};
use jamflow::neighbor::NeighborParams;
use jamflow::potential::Harmonic;
use jamflow::protocol::aqs::{Aqs, AqsParams};
use jamflow::protocol::prepare::random_state;
use jamflow::system::System;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// Options of `cargo xtask bench`.
#[derive(clap::Args)]
pub struct BenchArgs {
    /// System sizes (jamflow-only mode).
    #[arg(long, value_delimiter = ',', default_values_t = [900usize, 2500])]
    n: Vec<usize>,
    /// Packing fraction (jamflow-only mode).
    #[arg(long, default_value_t = 0.86)]
    phi: f64,
    /// Consecutive AQS steps timed per engine (the issue asks for at least 200).
    #[arg(long, default_value_t = 200)]
    steps: u64,
    /// Strain of the coarse pre-shear that takes the state past the transient.
    #[arg(long, default_value_t = 0.1)]
    preshear: f64,
    /// Run LAMMPS side by side: N=2500 phi=0.86, N=900 phi=0.86, N=900 phi=0.846.
    #[arg(long)]
    vs_lammps: bool,
    /// Cases N:phi for --vs-lammps (default the three of the issue).
    #[arg(long, value_delimiter = ',')]
    case: Vec<String>,
    /// MD steps timed per N in --vs-lammps (walled MD at rate 1e-3, N = 900 and 2500).
    #[arg(long, default_value_t = 2000)]
    md_steps: u64,
    /// Time elastic steps for N = 900 to 10^5 instead.
    #[arg(long)]
    scaling: bool,
    /// Sizes for --scaling.
    #[arg(long, value_delimiter = ',', default_values_t = [900usize, 2500, 10000, 30000, 100000])]
    scaling_n: Vec<usize>,
}

fn median(v: &[f64]) -> f64 {
    let mut v = v.to_vec();
    v.sort_by(f64::total_cmp);
    let k = v.len();
    if k == 0 {
        f64::NAN
    } else if k % 2 == 1 {
        v[k / 2]
    } else {
        0.5 * (v[k / 2 - 1] + v[k / 2])
    }
}

/// A minimized state at N, phi, sheared to `preshear` in coarse steps of 1e-3 (ftol 1e-10):
/// a steady-state starting point without paying for a fine transient.
pub fn steady_state(n: usize, phi: f64, preshear: f64) -> System<Harmonic> {
    let state = random_state(n, phi, 1).expect("valid bench parameters");
    let sys = System::new(state, Harmonic::default(), NeighborParams::default());
    jamflow::protocol::aqs::preshear(sys, preshear)
}

/// Per-step timings of one engine over the same steps.
#[derive(Debug, Default, Clone)]
struct Trace {
    /// Wall time of each step, in s.
    seconds: Vec<f64>,
    /// Force evaluations of each step.
    evals: Vec<f64>,
    /// Whether the step was a plastic event (stress drop and energy fall).
    event: Vec<bool>,
    /// Pair + Neigh seconds of each step (LAMMPS only).
    pair_neigh: Vec<f64>,
}

impl Trace {
    fn total(&self) -> f64 {
        self.seconds.iter().sum()
    }
    fn elastic_evals(&self) -> f64 {
        let v: Vec<f64> = self
            .evals
            .iter()
            .zip(&self.event)
            .filter(|(_, &e)| !e)
            .map(|(&x, _)| x)
            .collect();
        median(&v)
    }
}

/// How jamflow runs a step in the benchmark.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Mode {
    /// CG from the affine image, no Hessian (LAMMPS's algorithm).
    Plain,
    /// CG from the linear-response predictor (`aqs.predictor`; needs the modulus).
    Predictor,
    /// The predictor and the Hessian-preconditioned CG fast path.
    Fast,
}

/// jamflow over `steps` steps from the data file, in a rayon pool of `threads`. Returns the
/// trace and the energies' bits (to check thread invariance).
fn jamflow_trace(data: &Path, steps: u64, threads: usize, mode: Mode) -> Result<(Trace, Vec<u64>)> {
    let state = read_data(data)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    pool.install(|| {
        let sys = System::new(state, Harmonic::default(), NeighborParams::default());
        let mut params = MinimizeParams {
            minimizer: MinimizerKind::Cg,
            ..Default::default()
        };
        params.newton.enabled = mode == Mode::Fast;
        let hessian = mode != Mode::Plain;
        let aqs_params = AqsParams {
            steps,
            modulus: hessian,
            predictor: hessian,
            ..Default::default()
        };
        let mut aqs = Aqs::start(sys, Minimizer::new(params), aqs_params);
        let mut tr = Trace::default();
        let mut bits = Vec::new();
        for _ in 0..steps {
            let t = Instant::now();
            let (s, ev) = aqs.advance();
            tr.seconds.push(t.elapsed().as_secs_f64());
            tr.evals.push(s.force_evals as f64);
            tr.event.push(ev.is_some());
            bits.push(s.energy.to_bits());
        }
        Ok((tr, bits))
    })
}

/// Microseconds per force evaluation of the state in `data` (median of 7 batches).
fn jamflow_eval_us(data: &Path) -> Result<f64> {
    let mut sys = System::new(
        read_data(data)?,
        Harmonic::default(),
        NeighborParams::default(),
    );
    let reps = (2_000_000 / sys.state.len()).max(20);
    let per: Vec<f64> = (0..7)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..reps {
                sys.compute();
            }
            t.elapsed().as_secs_f64() * 1e6 / reps as f64
        })
        .collect();
    Ok(median(&per))
}

/// LAMMPS's trace from its log: one minimization per "Loop time" (the first is step 0).
fn parse_lammps_log(text: &str) -> Result<Trace> {
    let mut tr = Trace::default();
    let mut pair = 0.0;
    let num = |l: &str, k: usize| -> Result<f64> {
        l.split_whitespace()
            .nth(k)
            .with_context(|| format!("short line: {l}"))?
            .parse::<f64>()
            .with_context(|| format!("bad number in: {l}"))
    };
    for l in text.lines() {
        if l.starts_with("Loop time of") {
            tr.seconds.push(num(l, 3)?);
        } else if l.trim_start().starts_with("Iterations, force evaluations") {
            tr.evals.push(num(l, 5)?);
        } else if l.starts_with("Pair ") {
            pair = num(l, 4)?; // avg column
        } else if l.starts_with("Neigh ") {
            tr.pair_neigh.push(pair + num(l, 4)?);
        }
    }
    anyhow::ensure!(
        tr.seconds.len() == tr.evals.len() && tr.seconds.len() == tr.pair_neigh.len(),
        "LAMMPS log: {} loops, {} eval lines, {} timing blocks",
        tr.seconds.len(),
        tr.evals.len(),
        tr.pair_neigh.len()
    );
    // drop step 0 (the re-minimization of the input)
    tr.seconds.remove(0);
    tr.evals.remove(0);
    tr.pair_neigh.remove(0);
    Ok(tr)
}

fn lammps_trace(data: &Path, steps: u64, log: &Path) -> Result<Trace> {
    let root = crate::lammps::root();
    let lmp = root.join(".venv/bin/lmp");
    anyhow::ensure!(
        lmp.exists(),
        "{} missing: run `cargo xtask validate --quick` once to create the LAMMPS venv",
        lmp.display()
    );
    let decks = root.join("lammps-inputs");
    let st = Command::new(&lmp)
        .args(["-in", decks.join("bench.in").to_str().unwrap()])
        .args(["-var", "deckdir", decks.to_str().unwrap()])
        .args(["-var", "data", data.to_str().unwrap()])
        .args(["-var", "steps", &steps.to_string()])
        .args(["-log", log.to_str().unwrap(), "-screen", "none", "-nocite"])
        .status()?;
    anyhow::ensure!(st.success(), "lmp failed (see {})", log.display());
    parse_lammps_log(&std::fs::read_to_string(log)?)
}

fn lammps_version(log: &Path) -> String {
    std::fs::read_to_string(log)
        .ok()
        .and_then(|t| t.lines().next().map(str::to_string))
        .unwrap_or_default()
}

fn out_dir() -> Result<PathBuf> {
    let d = crate::lammps::root().join("target/bench");
    std::fs::create_dir_all(&d)?;
    Ok(d)
}

fn commit() -> String {
    Command::new("git")
        .args(["rev-parse", "--short", "HEAD"])
        .output()
        .ok()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_default()
}

fn cpu() -> String {
    let model = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| std::env::consts::ARCH.into());
    format!(
        "{model}, {} cores",
        std::thread::available_parallelism().map_or(1, |n| n.get())
    )
}

fn date() -> String {
    Command::new("date")
        .arg("-u")
        .arg("+%Y-%m-%d %H:%M UTC")
        .output()
        .ok()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_default()
}

fn vs_lammps(a: &BenchArgs) -> Result<()> {
    let cases: Vec<(usize, f64)> = if a.case.is_empty() {
        vec![(2500, 0.86), (900, 0.86), (900, 0.846)]
    } else {
        a.case
            .iter()
            .map(|c| {
                let (n, p) = c.split_once(':').context("--case N:phi")?;
                Ok((n.parse()?, p.parse()?))
            })
            .collect::<Result<_>>()?
    };
    let dir = out_dir()?;
    let mut md = String::new();
    let steps = a.steps;
    writeln!(
        md,
        "jamflow {} ({}), {}; LAMMPS: see below; {} consecutive AQS steps of 5e-5 after a pre-shear \
         to {}, |F|_2 <= 1e-12; jamflow CG without Hessian work (as LAMMPS), then with the linear-response predictor and with the fast path (their Hessian and modulus time included); ratio = LAMMPS / jamflow.\n",
        commit(),
        cpu(),
        date(),
        steps,
        a.preshear
    )?;
    md.push_str("| case | quantity | LAMMPS | jamflow 1 thread | ratio | jamflow 2 threads | ratio | CG + predictor, 1 thread | ratio | fast path, 1 thread | ratio |\n|---|---|---|---|---|---|---|---|---|---|---|\n");
    let mut version = String::new();
    for (n, phi) in cases {
        let t = Instant::now();
        let base = steady_state(n, phi, a.preshear);
        let data = dir.join(format!("start_{n}_{phi}.data"));
        write_data(&data, &base.state)?;
        eprintln!(
            "bench: N={n} phi={phi}: pre-shear {:.1} s",
            t.elapsed().as_secs_f64()
        );
        let log = dir.join(format!("lammps_{n}_{phi}.log"));
        let l = lammps_trace(&data, steps, &log)?;
        version = lammps_version(&log);
        eprintln!("bench: N={n} phi={phi}: LAMMPS {:.1} s", l.total());
        let (j1, bits1) = jamflow_trace(&data, steps, 1, Mode::Plain)?;
        eprintln!("bench: N={n} phi={phi}: jamflow 1T {:.1} s", j1.total());
        let (j2, bits2) = jamflow_trace(&data, steps, 2, Mode::Plain)?;
        eprintln!("bench: N={n} phi={phi}: jamflow 2T {:.1} s", j2.total());
        anyhow::ensure!(
            bits1 == bits2,
            "N={n} phi={phi}: 1 and 2 threads differ in bits"
        );
        let (jp, _) = jamflow_trace(&data, steps, 1, Mode::Predictor)?;
        eprintln!("bench: N={n} phi={phi}: predictor {:.1} s", jp.total());
        let (jf, _) = jamflow_trace(&data, steps, 1, Mode::Fast)?;
        eprintln!("bench: N={n} phi={phi}: fast path {:.1} s", jf.total());
        let l_us: f64 = 1e6 * l.pair_neigh.iter().sum::<f64>() / l.evals.iter().sum::<f64>();
        let j_us = jamflow_eval_us(&data)?;
        let events = |t: &Trace| t.event.iter().filter(|&&e| e).count();
        let case = format!("N={n} phi={phi}");
        let mut row = |q: &str, lv: f64, unit: &str, vals: [f64; 4], prec: usize| {
            let r = |v: f64| {
                if v > 0.0 {
                    format!("{:.1}x", lv / v)
                } else {
                    "-".into()
                }
            };
            let _ = writeln!(
                md,
                "| {case} | {q} | {lv:.prec$} {unit} | {:.prec$} {unit} | {} | {:.prec$} {unit} | {} | {:.prec$} {unit} | {} | {:.prec$} {unit} | {} |",
                vals[0],
                r(vals[0]),
                vals[1],
                r(vals[1]),
                vals[2],
                r(vals[2]),
                vals[3],
                r(vals[3]),
            );
        };
        row(
            &format!("total wall time, {steps} steps"),
            l.total(),
            "s",
            [j1.total(), j2.total(), jp.total(), jf.total()],
            2,
        );
        row(
            "median step",
            1e3 * median(&l.seconds),
            "ms",
            [
                1e3 * median(&j1.seconds),
                1e3 * median(&j2.seconds),
                1e3 * median(&jp.seconds),
                1e3 * median(&jf.seconds),
            ],
            2,
        );
        // LAMMPS does not classify its steps; its elastic median uses jamflow's event flags
        // (the same steps from the same state: trajectories agree until an event)
        let l_el = Trace {
            event: j1.event.clone(),
            ..l.clone()
        };
        row(
            "force evaluations per elastic step (median)",
            l_el.elastic_evals(),
            "",
            [
                j1.elastic_evals(),
                j2.elastic_evals(),
                jp.elastic_evals(),
                jf.elastic_evals(),
            ],
            0,
        );
        row(
            "one force evaluation (LAMMPS: Pair+Neigh / evals)",
            l_us,
            "us",
            [j_us, f64::NAN, f64::NAN, f64::NAN],
            2,
        );
        let _ = writeln!(
            md,
            "| {case} | plastic events in the window | | {} | | {} | | {} | | {} | |",
            events(&j1),
            events(&j2),
            events(&jp),
            events(&jf)
        );
    }
    md.push_str(&format!("\nLAMMPS: {version}\n"));
    md.push_str(
        "\nDissipative MD with rough walls (rate 1e-3, phi 0.9, dt t_c/50, same deck \
         `lammps-inputs/md.in` and start state, one thread each):\n\n\
         | N mobile | steps | jamflow us/step | LAMMPS us/step | ratio |\n|---|---|---|---|---|\n",
    );
    for b in crate::md::bench_md(&[900, 2500], a.md_steps)? {
        writeln!(
            md,
            "| {} | {} | {:.1} | {:.1} | {:.1}x |",
            b.n, b.steps, b.jamflow_us, b.lammps_us, b.ratio
        )?;
    }
    print!("{md}");
    std::fs::write(dir.join("vs_lammps.md"), &md)?;
    eprintln!(
        "bench: table written to {}",
        dir.join("vs_lammps.md").display()
    );
    Ok(())
}

/// Median time per elastic step at each N from a fresh quench (no pre-shear: at N = 10^5 it
/// would take hours); the first step is dropped (warm-up), events are excluded.
fn scaling(a: &BenchArgs) -> Result<()> {
    let dir = out_dir()?;
    let mut csv = String::from("n,ftol,threads,elastic_steps,median_ms,median_evals\n");
    println!("| N | ftol | threads | elastic steps | median ms/step | median evals/step |\n|---|---|---|---|---|---|");
    let mut pts = Vec::new();
    for &n in &a.scaling_n {
        let ftol = if n > 2500 {
            1e-12 * (n as f64 / 2500.0).sqrt()
        } else {
            1e-12
        };
        let t = Instant::now();
        let state = random_state(n, a.phi, 1)?;
        let mut sys = System::new(state, Harmonic::default(), NeighborParams::default());
        let params = MinimizeParams {
            ftol,
            ..Default::default()
        };
        Minimizer::new(params).minimize(&mut sys);
        eprintln!("scaling: N={n}: quench {:.1} s", t.elapsed().as_secs_f64());
        let steps = if n >= 30000 { 4 } else { 8 };
        for threads in [1usize, 2] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()?;
            let (ms, ev) = pool.install(|| {
                let mut aqs = Aqs::start(
                    sys.clone(),
                    Minimizer::new(params),
                    AqsParams {
                        steps,
                        modulus: false,
                        ..Default::default()
                    },
                );
                let (mut ms, mut ev) = (Vec::new(), Vec::new());
                for k in 0..steps {
                    let t = Instant::now();
                    let (s, e) = aqs.advance();
                    if k > 0 && e.is_none() {
                        ms.push(t.elapsed().as_secs_f64() * 1e3);
                        ev.push(s.force_evals as f64);
                    }
                }
                (ms, ev)
            });
            let (m, e) = (median(&ms), median(&ev));
            println!(
                "| {n} | {ftol:.2e} | {threads} | {} | {m:.1} | {e:.0} |",
                ms.len()
            );
            writeln!(csv, "{n},{ftol:e},{threads},{},{m},{e}", ms.len())?;
            pts.push((n, threads, m));
        }
    }
    // least-squares slope of log t against log N, single thread
    let xy: Vec<(f64, f64)> = pts
        .iter()
        .filter(|p| p.1 == 1 && p.2 > 0.0)
        .map(|p| ((p.0 as f64).ln(), p.2.ln()))
        .collect();
    let k = xy.len() as f64;
    let (mx, my) = (
        xy.iter().map(|p| p.0).sum::<f64>() / k,
        xy.iter().map(|p| p.1).sum::<f64>() / k,
    );
    let slope = xy.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>()
        / xy.iter().map(|p| (p.0 - mx).powi(2)).sum::<f64>();
    println!("\nlog-log slope of the single-thread time per elastic step: {slope:.2}");
    std::fs::write(dir.join("scaling.csv"), csv)?;
    plot_scaling(&dir, &pts, slope)?;
    eprintln!("scaling: {}", dir.join("scaling.csv").display());
    Ok(())
}

/// The log-log plot of the time per elastic step against N (1 and 2 threads), with the
/// 1 s target at N = 10^5, as `scaling.svg` and `scaling.png`.
fn plot_scaling(dir: &Path, pts: &[(usize, usize, f64)], slope: f64) -> Result<()> {
    use plotters::prelude::*;
    fn draw<DB: DrawingBackend>(
        root: DrawingArea<DB, plotters::coord::Shift>,
        pts: &[(usize, usize, f64)],
        slope: f64,
    ) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let e = |x: DrawingAreaErrorKind<DB::ErrorType>| anyhow::anyhow!("plot: {x:?}");
        root.fill(&WHITE).map_err(e)?;
        let (tmin, tmax) = pts.iter().fold((f64::INFINITY, 0.0f64), |(a, b), p| {
            (a.min(p.2), b.max(p.2))
        });
        let mut ch = ChartBuilder::on(&root)
            .caption(
                format!("AQS elastic step, phi = 0.86 (slope {slope:.2}, 1 thread)"),
                ("sans-serif", 22),
            )
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(
                (500f64..2e5f64).log_scale(),
                ((tmin / 2.0).min(0.5)..(tmax * 2.0).max(2000.0)).log_scale(),
            )
            .map_err(e)?;
        ch.configure_mesh()
            .x_desc("N (discs)")
            .y_desc("time per elastic step (ms)")
            .label_style(("sans-serif", 16))
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_label_formatter(&|v| format!("{v}"))
            .draw()
            .map_err(e)?;
        for (threads, color) in [(1usize, BLUE), (2, RED)] {
            let line: Vec<(f64, f64)> = pts
                .iter()
                .filter(|p| p.1 == threads)
                .map(|p| (p.0 as f64, p.2))
                .collect();
            ch.draw_series(LineSeries::new(line.clone(), color.stroke_width(2)))
                .map_err(e)?
                .label(format!("jamflow, {threads} thread(s)"))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
            ch.draw_series(line.iter().map(|&p| Circle::new(p, 4, color.filled())))
                .map_err(e)?;
        }
        ch.draw_series(std::iter::once(Cross::new(
            (1e5, 1000.0),
            8,
            BLACK.stroke_width(2),
        )))
        .map_err(e)?
        .label("target: 1 s at N = 10^5")
        .legend(|(x, y)| Cross::new((x + 10, y), 6, BLACK));
        ch.configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperLeft)
            .draw()
            .map_err(e)?;
        root.present().map_err(e)?;
        Ok(())
    }
    draw(
        SVGBackend::new(&dir.join("scaling.svg"), (800, 600)).into_drawing_area(),
        pts,
        slope,
    )?;
    draw(
        BitMapBackend::new(&dir.join("scaling.png"), (800, 600)).into_drawing_area(),
        pts,
        slope,
    )?;
    eprintln!("scaling: plot {}", dir.join("scaling.svg").display());
    Ok(())
}

/// jamflow alone: force evaluation and AQS steps at each N.
fn alone(a: &BenchArgs) -> Result<()> {
    let dir = out_dir()?;
    println!(
        "# jamflow bench: phi = {}, ftol = 1e-12 (two-norm), dgamma = 5e-5, 1 thread",
        a.phi
    );
    println!("| N | quantity | median | note |\n|---|---|---|---|");
    for &n in &a.n {
        let base = steady_state(n, a.phi, a.preshear);
        let data = dir.join(format!("start_{n}_{}.data", a.phi));
        write_data(&data, &base.state)?;
        println!(
            "| {n} | force evaluation | {:.2} us | {} pairs in the list |",
            jamflow_eval_us(&data)?,
            base.neighbors.pairs.len()
        );
        for (label, mode) in [
            ("CG, plain", Mode::Plain),
            ("CG + predictor (default)", Mode::Predictor),
            ("fast path", Mode::Fast),
        ] {
            let (tr, _) = jamflow_trace(&data, a.steps, 1, mode)?;
            println!(
                "| {n} | AQS step, {label} | {:.2} ms, {:.0} evals per elastic step | {} steps: {:.2} s |",
                1e3 * median(&tr.seconds),
                tr.elastic_evals(),
                a.steps,
                tr.total()
            );
        }
    }
    Ok(())
}

/// Runs the selected benchmark.
pub fn run(a: BenchArgs) -> Result<()> {
    if a.vs_lammps {
        vs_lammps(&a)
    } else if a.scaling {
        scaling(&a)
    } else {
        alone(&a)
    }
}
