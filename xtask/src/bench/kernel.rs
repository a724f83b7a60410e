//! `cargo xtask bench --kernel`: the cost of one force evaluation against N, 1 and 2 threads.

use super::{median, out_dir, BenchArgs};
use anyhow::Result;
use jamflow::io::lammps::read_data;
use jamflow::minimize::{MinimizeParams, Minimizer, MinimizerKind};
use jamflow::neighbor::{hilbert_order, NeighborParams};
use jamflow::potential::Harmonic;
use jamflow::protocol::prepare::random_state;
use jamflow::state::State;
use jamflow::system::System;
use std::fmt::Write as _;
use std::time::Instant;

/// A jammed state at N: the bench's steady state (`start_N_phi.data`) where `cargo xtask
/// bench` wrote one, else a random state quenched loosely (CG to |F|_2 <= 1e-3 sqrt(N), at
/// most 5000 iterations): the kernel's cost depends on the pair count and the contact
/// fraction, which a loose quench already has, and on the disc order, which stays random.
fn jammed(n: usize, phi: f64) -> Result<State> {
    let data = out_dir()?.join(format!("start_{n}_{phi}.data"));
    if data.exists() {
        return Ok(read_data(&data)?);
    }
    let t = Instant::now();
    let mut sys = System::new(
        random_state(n, phi, 1)?,
        Harmonic::default(),
        NeighborParams::default(),
    );
    let params = MinimizeParams {
        minimizer: MinimizerKind::Cg,
        ftol: 1e-3 * (n as f64).sqrt(),
        max_iterations: 5000,
        ..Default::default()
    };
    Minimizer::new(params).minimize(&mut sys);
    eprintln!(
        "kernel: N={n}: quench {:.1} s, |F| = {:.2e}",
        t.elapsed().as_secs_f64(),
        sys.eval.force_norm()
    );
    Ok(sys.state)
}

/// Microseconds per `System::compute` (list staleness check + evaluation), median of 9
/// batches of about 0.2 s each.
fn eval_us(sys: &mut System<Harmonic>) -> f64 {
    let reps = (4_000_000 / sys.state.len()).max(10);
    sys.compute();
    let per: Vec<f64> = (0..9)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..reps {
                sys.compute();
            }
            t.elapsed().as_secs_f64() * 1e6 / reps as f64
        })
        .collect();
    median(&per)
}

/// The 2-thread speed-up of two independent arithmetic loops (no memory traffic): what the
/// machine gives a second thread right now. On a shared VM it is often well below 2, and
/// the kernel's own speed-up is to be read against it.
fn machine_speedup() -> Result<f64> {
    let spin = |threads: usize| -> Result<f64> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()?;
        let per: Vec<f64> = (0..5)
            .map(|_| {
                let t = Instant::now();
                let x: f64 = pool.install(|| {
                    use rayon::prelude::*;
                    (0..2u64)
                        .into_par_iter()
                        .map(|k| {
                            let mut x = 1.0 + k as f64;
                            for _ in 0..20_000_000 {
                                x = (x * x + 1.0).sqrt();
                            }
                            x
                        })
                        .sum()
                });
                std::hint::black_box(x);
                t.elapsed().as_secs_f64()
            })
            .collect();
        Ok(median(&per))
    };
    Ok(spin(1)? / spin(2)?)
}

/// What a parallel region of two jobs of `work` us costs over `work` when the second thread
/// has idled for 200 us before it (as between two force evaluations): median over 200
/// regions, in us. On a VM whose idle vCPU halts at once this is the wake-up of the sleeping
/// thread, and it sets the grain below which threads do not pay
/// ([`jamflow::force::PARALLEL_MIN_PAIRS`]).
fn wake_us(work: f64) -> Result<f64> {
    use std::time::Duration;
    let spin = |us: f64| {
        let t = Instant::now();
        while t.elapsed() < Duration::from_secs_f64(us * 1e-6) {
            std::hint::spin_loop();
        }
    };
    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build()?;
    let per: Vec<f64> = pool.install(|| {
        (0..200)
            .map(|_| {
                spin(200.0);
                let t = Instant::now();
                rayon::join(|| spin(work), || spin(work));
                t.elapsed().as_secs_f64() * 1e6 - work
            })
            .collect()
    });
    Ok(median(&per))
}

/// The force kernel at each N, in random disc order (as a quench leaves it) and sorted along
/// the Hilbert curve: us per evaluation and ns per disc, 1 and 2 threads, the 2-thread
/// speed-up and the ideal one of the list's blocks (with the pairs that cross blocks counted
/// twice); `kernel.csv` in target/bench.
pub fn kernel(a: &BenchArgs) -> Result<()> {
    let mut csv =
        String::from("n,order,pairs,contacts,threads,us_per_eval,ns_per_disc,ideal_speedup\n");
    println!(
        "# force evaluation (System::compute), phi = {}, median of 9 batches\n",
        a.phi
    );
    println!(
        "2-thread speed-up of two independent arithmetic loops on this machine now: {:.2}x\n",
        machine_speedup()?
    );
    println!(
        "cost of a two-job parallel region after the second thread idled 200 us: {:.0} us \
         (jobs of 50 us), {:.0} us (jobs of 500 us)\n",
        wake_us(50.0)?,
        wake_us(500.0)?
    );
    println!("| N | disc order | pairs | contacts | threads | us/eval | ns/disc | speed-up | ideal |\n|---|---|---|---|---|---|---|---|---|");
    for &n in &a.kernel_n {
        let random = jammed(n, a.phi)?;
        let mut sorted = random.clone();
        sorted.permute(&hilbert_order(&random));
        for (order, state) in [("random", random), ("Hilbert", sorted)] {
            let mut one = 0.0;
            for threads in [1usize, 2] {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()?;
                let (us, pairs, contacts, ideal) = pool.install(|| {
                    let mut sys = System::new(
                        state.clone(),
                        Harmonic::default(),
                        NeighborParams::default(),
                    );
                    let us = eval_us(&mut sys);
                    // the ideal speed-up of the list's blocks: the threads share all pairs plus
                    // the crossing ones (computed twice), and no thread does less than the
                    // largest block
                    let l = &sys.neighbors.layout;
                    let (mut most, mut crossing) = (1usize, 0usize);
                    for b in &l.blocks {
                        let d = l.discs(b);
                        let w =
                            (l.row_start[d.end] - l.row_start[d.start]) as usize + b.cross_in.len();
                        most = most.max(w);
                        crossing += b.cross_in.len();
                    }
                    let np = sys.neighbors.pairs.len();
                    let ideal = (threads as f64 * np as f64 / (np + crossing) as f64)
                        .min(np as f64 / most as f64)
                        .min(l.blocks.len() as f64);
                    (us, np, sys.eval.contacts, ideal)
                });
                if threads == 1 {
                    one = us;
                }
                let ns = 1e3 * us / n as f64;
                println!(
                    "| {n} | {order} | {pairs} | {contacts} | {threads} | {us:.2} | {ns:.1} | {:.2}x | {ideal:.2}x |",
                    one / us
                );
                writeln!(
                    csv,
                    "{n},{order},{pairs},{contacts},{threads},{us},{ns},{ideal}"
                )?;
            }
        }
    }
    std::fs::write(out_dir()?.join("kernel.csv"), csv)?;
    Ok(())
}
