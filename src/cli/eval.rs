//! `jamflow eval`: energy, stresses, contacts and the Hessian response of one configuration.

use anyhow::Context;
use clap::Args;
use jamflow::io::fmt_f64;
use jamflow::potential::{PotentialKind, PotentialSpec};
use std::path::PathBuf;

#[derive(Args)]
pub struct EvalArgs {
    /// LAMMPS data file: atom_style atomic, or an MD file (atom_style sphere: every disc,
    /// walls included, as a plain disc in the periodic box; contact forces only).
    pub data: PathBuf,
    /// Print one flat JSON object (default: aligned text).
    #[arg(long)]
    pub json: bool,
    /// Also write per-disc forces (id fx fy) to this file.
    #[arg(long)]
    pub forces: Option<PathBuf>,
    /// Also write the rattler ids, one per line, to this file.
    #[arg(long)]
    pub rattlers: Option<PathBuf>,
    /// Pair potential (k = 1).
    #[arg(long, value_enum, default_value_t = PotentialKind::Harmonic)]
    pub potential: PotentialKind,
}

/// Runs the command.
pub fn run(a: EvalArgs) -> anyhow::Result<()> {
    let state = jamflow::io::lammps::read_any_data(&a.data)?;
    let potential = PotentialSpec::new(a.potential, 1.0);
    let r = jamflow::with_potential!(potential, |p| {
        jamflow::protocol::evaluate_state_with(state, p)
    });
    if let Some(p) = &a.forces {
        let mut t = String::from("# id fx fy\n");
        for (i, f) in r.forces.iter().enumerate() {
            t.push_str(&format!("{} {} {}\n", i + 1, fmt_f64(f.x), fmt_f64(f.y)));
        }
        jamflow::io::write_atomic(p, t.as_bytes()).context("writing forces")?;
    }
    if let Some(p) = &a.rattlers {
        let t: String = r.rattler_ids.iter().map(|i| format!("{i}\n")).collect();
        jamflow::io::write_atomic(p, t.as_bytes()).context("writing rattlers")?;
    }
    if a.json {
        println!("{}", serde_json::to_string(&r.summary)?);
    } else {
        let v = serde_json::to_value(&r.summary)?;
        for (k, x) in v.as_object().into_iter().flatten() {
            println!("{k:>14} {x}");
        }
    }
    Ok(())
}
