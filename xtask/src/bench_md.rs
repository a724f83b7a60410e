//! The MD benchmark of `cargo xtask bench --vs-lammps`: microseconds per walled MD step,
//! jamflow against `lmp` on the same deck and start state. It shares the walled spec of the
//! MD tiers; it moves into bench/ when bench.rs is split there.

use crate::lammps_env::{path_arg as s, root};
use crate::validate::walled_md::spec;
use anyhow::{Context, Result};
use jamflow::run::md::start;
use jamflow::run::md::write_md_data;

/// One line of the MD benchmark.
#[derive(Clone, Debug, serde::Serialize)]
pub struct MdBench {
    /// Mobile discs.
    pub n: usize,
    /// Steps timed.
    pub steps: u64,
    /// jamflow, us per step.
    pub jamflow_us: f64,
    /// LAMMPS (`lmp`, its "Loop time"), us per step.
    pub lammps_us: f64,
    /// lammps_us / jamflow_us (> 1: jamflow faster).
    pub ratio: f64,
}

/// Microseconds per walled MD step at rate 1e-3 for each N, jamflow vs `lmp` on the same
/// deck and start state, in the same run (single thread both).
pub fn bench_md(ns: &[usize], steps: u64) -> Result<Vec<MdBench>> {
    let dir = root().join("target/bench-md");
    std::fs::create_dir_all(&dir)?;
    let lmp = root().join(".venv/bin/lmp");
    let mut out = Vec::new();
    for &n in ns {
        let sp = spec(n, 1e-3, steps, 100, 1.0);
        let mut md = start(&sp, jamflow::potential::Harmonic::default())?;
        let data = dir.join(format!("initial_{n}.data"));
        write_md_data(&data, &md)?;
        let t0 = std::time::Instant::now();
        for _ in 0..steps {
            md.advance();
        }
        let jus = t0.elapsed().as_secs_f64() * 1e6 / steps as f64;
        let o = std::process::Command::new(&lmp)
            .current_dir(&dir)
            .env("LD_LIBRARY_PATH", root().join(".venv/lib"))
            .env("OMP_NUM_THREADS", "1")
            .args([
                "-in",
                s(&root().join("lammps-inputs/md.in")),
                "-log",
                "none",
            ])
            .args(["-var", "data", s(&data)])
            .args(["-var", "V", &md.wall_speed().to_string()])
            .args(["-var", "dt", &md.dt().to_string()])
            .args(["-var", "steps", &steps.to_string()])
            .output()
            .context("running lmp")?;
        let text = String::from_utf8_lossy(&o.stdout);
        let loop_s: f64 = text
            .lines()
            .find_map(|l| l.strip_prefix("Loop time of "))
            .and_then(|l| l.split_whitespace().next())
            .and_then(|x| x.parse().ok())
            .with_context(|| format!("no `Loop time` in lmp output:\n{text}"))?;
        let lus = loop_s * 1e6 / steps as f64;
        out.push(MdBench {
            n,
            steps,
            jamflow_us: jus,
            lammps_us: lus,
            ratio: lus / jus,
        });
    }
    Ok(out)
}
