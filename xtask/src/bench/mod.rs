//! `cargo xtask bench`: jamflow's speed, as medians and ratios (the machines are noisy).
//!
//! - default: jamflow alone, force evaluation and AQS step at N = 900 and 2500;
//! - `--vs-lammps` ([`vs_lammps`]): LAMMPS (`lmp`, serial, `lammps-inputs/bench.in` with
//!   `min_style` cg, fire and hftn) and jamflow (plain CG and the default Newton path) one
//!   after the other in the same run, from the same steady-state data file, with the same
//!   stopping rule (|F|_2 <= ftol), over the same consecutive steps: total wall time, median
//!   step, force evaluations and factorizations per elastic step, fallbacks beside events,
//!   cost per evaluation, and the time split of the default path; then walled MD,
//!   microseconds per step against `lmp` on `lammps-inputs/md.in`;
//! - `--scaling` ([`scaling`]): time per elastic AQS step (default path) for N = 900 to 10^5
//!   (ftol = 1e-12 sqrt(N/2500) above N = 2500), the factorization's share, a CSV and the
//!   log-log slope;
//! - `--kernel` ([`kernel`]): microseconds per force evaluation and nanoseconds per disc for
//!   N = 900 to 10^5, 1 and 2 threads, and the 2-thread speed-up.

mod kernel;
mod scaling;
mod trace;
mod vs_lammps;

use anyhow::Result;
use jamflow::io::lammps::write_data;
use jamflow::neighbor::NeighborParams;
use jamflow::potential::Harmonic;
use jamflow::protocol::prepare::random_state;
use jamflow::system::System;
use std::path::PathBuf;
use std::process::Command;
use trace::{jamflow_eval_us, jamflow_trace, Mode};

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
    /// LAMMPS minimizers timed in --vs-lammps (cg is needed for the ratios; fire and hftn
    /// can take 10x longer at ftol 1e-12).
    #[arg(long, value_delimiter = ',', default_values_t = ["cg".to_string(), "fire".to_string(), "hftn".to_string()])]
    lammps_styles: Vec<String>,
    /// MD steps timed per N in --vs-lammps (walled MD at rate 1e-3, N = 900 and 2500; 0: no MD).
    #[arg(long, default_value_t = 2000)]
    md_steps: u64,
    /// Time elastic steps for N = 900 to 10^5 instead.
    #[arg(long)]
    scaling: bool,
    /// Sizes for --scaling.
    #[arg(long, value_delimiter = ',', default_values_t = [900usize, 2500, 10000, 30000, 100000])]
    scaling_n: Vec<usize>,
    /// Time one force evaluation for N = 900 to 10^5 instead (1 and 2 threads).
    #[arg(long)]
    kernel: bool,
    /// Sizes for --kernel.
    #[arg(long, value_delimiter = ',', default_values_t = [900usize, 2500, 10000, 30000, 100000])]
    kernel_n: Vec<usize>,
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
            ("default (Newton)", Mode::Newton),
        ] {
            let (tr, _) = jamflow_trace(&data, a.steps, 1, mode)?;
            let s = tr.split;
            println!(
                "| {n} | AQS step, {label} | {:.2} ms, {:.0} evals and {:.1} factorizations per \
                 elastic step | {} steps: {:.2} s, {} events, {} fallback steps; split: forces \
                 {:.2} s, assembly {:.2}, factorization {:.2}, solves {:.2}, fallback {:.2} |",
                1e3 * median(&tr.seconds),
                tr.elastic_evals(),
                tr.elastic(&tr.factorizations),
                a.steps,
                tr.total(),
                tr.events(),
                tr.fallbacks(),
                s.forces,
                s.assembly,
                s.factorization,
                s.solves,
                s.fallback
            );
        }
    }
    Ok(())
}

/// Runs the selected benchmark.
pub fn run(a: BenchArgs) -> Result<()> {
    if a.vs_lammps {
        vs_lammps::vs_lammps(&a)
    } else if a.kernel {
        kernel::kernel(&a)
    } else if a.scaling {
        scaling::scaling(&a)
    } else {
        alone(&a)
    }
}
