//! One engine over the same consecutive AQS steps: per-step timings and counts.

use super::median;
use anyhow::{Context, Result};
use jamflow::io::lammps::read_data;
use jamflow::minimize::{MinimizeParams, Minimizer, MinimizerKind};
use jamflow::neighbor::NeighborParams;
use jamflow::potential::Harmonic;
use jamflow::protocol::aqs::{Aqs, AqsParams};
use jamflow::system::System;
use std::path::Path;
use std::process::Command;
use std::time::Instant;

/// Where the time of a jamflow run went, in s (all steps).
#[derive(Debug, Default, Clone, Copy)]
pub struct Split {
    /// Everything but the Hessian work and the fallbacks: force evaluations, line searches,
    /// sampling.
    pub forces: f64,
    /// Hessian assembly.
    pub assembly: f64,
    /// Symbolic analyses and numeric factorizations.
    pub factorization: f64,
    /// Triangular solves (preconditioner, modulus, eigenvalue).
    pub solves: f64,
    /// Fallback phases of the Newton minimizer (their force evaluations included).
    pub fallback: f64,
}

/// Per-step timings of one engine over the same steps.
#[derive(Debug, Default, Clone)]
pub struct Trace {
    /// Wall time of each step, in s.
    pub seconds: Vec<f64>,
    /// Force evaluations of each step.
    pub evals: Vec<f64>,
    /// Whether the step was a plastic event (stress drop and energy fall).
    pub event: Vec<bool>,
    /// Pair + Neigh seconds of each step (LAMMPS only).
    pub pair_neigh: Vec<f64>,
    /// Factorizations of each step, the one at the minimum included (jamflow only).
    pub factorizations: Vec<f64>,
    /// Whether the step's minimization ran a fallback phase (jamflow only).
    pub fallback: Vec<bool>,
    /// The time split (jamflow only).
    pub split: Split,
}

impl Trace {
    pub fn total(&self) -> f64 {
        self.seconds.iter().sum()
    }

    /// Median of `v` over the elastic steps.
    pub fn elastic(&self, v: &[f64]) -> f64 {
        let e: Vec<f64> = v
            .iter()
            .zip(&self.event)
            .filter(|(_, &e)| !e)
            .map(|(&x, _)| x)
            .collect();
        median(&e)
    }

    pub fn elastic_evals(&self) -> f64 {
        self.elastic(&self.evals)
    }

    pub fn events(&self) -> usize {
        self.event.iter().filter(|&&e| e).count()
    }

    pub fn fallbacks(&self) -> usize {
        self.fallback.iter().filter(|&&e| e).count()
    }
}

/// How jamflow runs a step in the benchmark.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Mode {
    /// CG from the affine image, no Hessian work at all (LAMMPS's algorithm).
    Plain,
    /// The defaults: the Newton minimizer and the modulus of every step (its cost included).
    Newton,
}

/// jamflow over `steps` steps from the data file, in a rayon pool of `threads`. Returns the
/// trace and the energies' bits (to check thread invariance).
pub fn jamflow_trace(
    data: &Path,
    steps: u64,
    threads: usize,
    mode: Mode,
) -> Result<(Trace, Vec<u64>)> {
    let state = read_data(data)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    pool.install(|| {
        let sys = System::new(state, Harmonic::default(), NeighborParams::default());
        let (params, aqs_params) = match mode {
            Mode::Plain => (
                MinimizeParams {
                    minimizer: MinimizerKind::Cg,
                    ..Default::default()
                },
                AqsParams {
                    steps,
                    modulus: false,
                    eigenvalue: false,
                    predictor: false,
                    ..Default::default()
                },
            ),
            Mode::Newton => (
                MinimizeParams::default(),
                AqsParams {
                    steps,
                    ..Default::default()
                },
            ),
        };
        let mut aqs = Aqs::start(sys, Minimizer::new(params), aqs_params);
        let mut tr = Trace::default();
        let mut bits = Vec::new();
        let p0 = aqs.factor_cache().profile;
        let s0 = aqs.minimizer.newton_stats();
        for _ in 0..steps {
            let (f0, b0) = (
                aqs.factor_cache().factorizations(),
                aqs.minimizer.newton_stats().fallbacks,
            );
            let t = Instant::now();
            let (s, ev) = aqs.advance();
            tr.seconds.push(t.elapsed().as_secs_f64());
            tr.evals.push(s.force_evals as f64);
            tr.event.push(ev.is_some());
            tr.factorizations
                .push((aqs.factor_cache().factorizations() - f0) as f64);
            tr.fallback
                .push(aqs.minimizer.newton_stats().fallbacks > b0);
            bits.push(s.energy.to_bits());
        }
        let (p, st) = (aqs.factor_cache().profile, aqs.minimizer.newton_stats());
        let split = Split {
            assembly: p.assembly - p0.assembly,
            factorization: p.factorization - p0.factorization,
            solves: p.solves - p0.solves,
            fallback: st.fallback_seconds - s0.fallback_seconds,
            forces: 0.0,
        };
        tr.split = Split {
            forces: tr.total()
                - split.assembly
                - split.factorization
                - split.solves
                - split.fallback,
            ..split
        };
        Ok((tr, bits))
    })
}

/// Microseconds per force evaluation of the state in `data` (median of 7 batches).
pub fn jamflow_eval_us(data: &Path) -> Result<f64> {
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
pub fn parse_lammps_log(text: &str) -> Result<Trace> {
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

/// LAMMPS (`lammps-inputs/bench.in`) over the same steps with `min_style` `style`.
pub fn lammps_trace(data: &Path, steps: u64, style: &str, log: &Path) -> Result<Trace> {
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
        .args(["-var", "style", style])
        .args(["-log", log.to_str().unwrap(), "-screen", "none", "-nocite"])
        .status()?;
    anyhow::ensure!(st.success(), "lmp failed (see {})", log.display());
    parse_lammps_log(&std::fs::read_to_string(log)?)
}

pub fn lammps_version(log: &Path) -> String {
    std::fs::read_to_string(log)
        .ok()
        .and_then(|t| t.lines().next().map(str::to_string))
        .unwrap_or_default()
}
