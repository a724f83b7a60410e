//! The walled MD setup that T6, T7 and the MD benchmark share: the spec both engines run,
//! and the LAMMPS side of a run (`lammps-inputs/md.in` through the driver), which reads the
//! `initial.data` jamflow writes.

use super::s;
use crate::lammps_env::driver;
use anyhow::Result;
use jamflow::potential::Harmonic;
use jamflow::protocol::md::{Md, MdParams};
use jamflow::protocol::prepare::SystemParams;
use jamflow::run::spec::MdSpec;
use std::path::Path;

/// The walled spec of the MD tiers: N mobile discs at phi = 0.9, the paper's walls.
pub fn spec(n: usize, rate: f64, steps: u64, every: u64, damping: f64) -> MdSpec {
    let mut sp = MdSpec {
        system: SystemParams {
            n,
            phi: 0.9,
            seed: 1,
        },
        md: MdParams {
            strain_rate: rate,
            steps,
            damping,
            ..Default::default()
        },
        ..Default::default()
    };
    sp.minimize.ftol = 1e-10;
    sp.output.sample_every = every;
    sp.output.snapshot_every = 0;
    sp.output.checkpoint_every = 0;
    sp
}

/// One LAMMPS run of walled MD from a data file, with the walls, rate, time step and damping
/// of the jamflow run it is compared with.
pub struct LammpsMd<'a> {
    /// The start state (jamflow's `initial.data` of the run).
    pub data: &'a Path,
    /// Steps to run.
    pub steps: u64,
    /// Steps per output row.
    pub every: u64,
    /// The observables CSV.
    pub out: &'a Path,
    /// The velocity profile CSV, if wanted.
    pub profile: Option<&'a Path>,
    /// The final positions and velocities CSV, if wanted.
    pub final_state: Option<&'a Path>,
    /// A comment line for the CSV headers.
    pub note: &'a str,
}

impl LammpsMd<'_> {
    /// Runs LAMMPS for the run of `md`.
    pub fn run(&self, py: &Path, md: &Md<Harmonic>) -> Result<()> {
        let w = md.walls;
        let (v, dt, b) = (md.wall_speed(), md.dt(), md.params.damping);
        let (ylo, yhi) = (w.thickness, w.thickness + w.gap);
        let strs = [
            v.to_string(),
            dt.to_string(),
            self.steps.to_string(),
            self.every.to_string(),
            b.to_string(),
            ylo.to_string(),
            yhi.to_string(),
        ];
        let mut args = vec![
            "--data",
            s(self.data),
            "--V",
            &strs[0],
            "--dt",
            &strs[1],
            "--steps",
            &strs[2],
            "--every",
            &strs[3],
            "--damping",
            &strs[4],
            "--ylo",
            &strs[5],
            "--yhi",
            &strs[6],
            "--out",
            s(self.out),
            "--note",
            self.note,
        ];
        if let Some(p) = self.profile {
            args.extend(["--profile", s(p)]);
        }
        if let Some(p) = self.final_state {
            args.extend(["--final", s(p)]);
        }
        driver(py, "md", &args)
    }
}
