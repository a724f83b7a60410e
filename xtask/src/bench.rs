//! `cargo xtask bench`: jamflow's speed, as medians over repeats (the machines are noisy).

use jamflow::minimize::{MinimizeParams, Minimizer, MinimizerKind};
use jamflow::neighbor::NeighborParams;
use jamflow::potential::Harmonic;
use jamflow::protocol::aqs::{Aqs, AqsParams};
use jamflow::protocol::prepare::random_state;
use jamflow::system::System;
use std::time::Instant;

/// Options of `cargo xtask bench`.
#[derive(clap::Args)]
pub struct BenchArgs {
    /// System sizes.
    #[arg(long, value_delimiter = ',', default_values_t = [900usize, 2500])]
    n: Vec<usize>,
    /// Packing fraction.
    #[arg(long, default_value_t = 0.86)]
    phi: f64,
    /// AQS steps timed per minimizer.
    #[arg(long, default_value_t = 40)]
    steps: u64,
    /// Strain of the coarse pre-shear that takes the state past the transient.
    #[arg(long, default_value_t = 0.1)]
    preshear: f64,
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let k = v.len();
    if k % 2 == 1 {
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

pub fn run(a: BenchArgs) -> anyhow::Result<()> {
    println!(
        "# jamflow bench: phi = {}, ftol = 1e-12 (two-norm), dgamma = 5e-5, single thread",
        a.phi
    );
    println!("| N | quantity | median | note |\n|---|---|---|---|");
    for &n in &a.n {
        let t = Instant::now();
        let base = steady_state(n, a.phi, a.preshear);
        eprintln!(
            "N={n}: pre-shear to {} took {:.1} s",
            a.preshear,
            t.elapsed().as_secs_f64()
        );
        // one force evaluation: time batches of evaluations of the same state
        let mut sys = base.clone();
        let reps = (2_000_000 / n).max(20);
        let mut per_eval: Vec<f64> = (0..7)
            .map(|_| {
                let t = Instant::now();
                for _ in 0..reps {
                    sys.compute();
                }
                t.elapsed().as_secs_f64() * 1e6 / reps as f64
            })
            .collect();
        println!(
            "| {n} | force evaluation | {:.2} us | {} pairs in the list |",
            median(&mut per_eval),
            sys.neighbors.pairs.len()
        );
        for (label, kind, fast) in [
            ("CG, plain", MinimizerKind::Cg, false),
            ("FIRE, plain (dt 0.005)", MinimizerKind::Fire, false),
            (
                "fast path (Hessian-preconditioned CG)",
                MinimizerKind::Cg,
                true,
            ),
        ] {
            let mut params = MinimizeParams {
                minimizer: kind,
                ..Default::default()
            };
            params.newton.enabled = fast;
            let mut aqs = Aqs::start(base.clone(), Minimizer::new(params), AqsParams::default());
            let (mut ms, mut evals) = (Vec::new(), Vec::new());
            let t_all = Instant::now();
            for _ in 0..a.steps {
                let t = Instant::now();
                let (s, _) = aqs.advance();
                ms.push(t.elapsed().as_secs_f64() * 1e3);
                evals.push(s.force_evals as f64);
            }
            let total = t_all.elapsed().as_secs_f64();
            println!(
                "| {n} | AQS step, {label} | {:.2} ms, {:.0} evals | {} steps: {:.1} ms/step mean |",
                median(&mut ms),
                median(&mut evals),
                a.steps,
                1e3 * total / a.steps as f64
            );
        }
    }
    Ok(())
}
