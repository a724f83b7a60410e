//! `jamflow scaling`: scaling laws, collapses and phi_c across analyzed runs.

use super::help;
use clap::Args;
use std::path::PathBuf;

#[derive(Args)]
#[command(after_help = help::examples(&[
    ("jamflow scaling runs --out scaling", "every analyzed run in runs/"),
    ("jamflow scaling analysis/* --out scaling", "analyses written with analyze --out"),
]))]
pub struct ScalingArgs {
    /// Analyzed run directories (each with an analysis.json; see `jamflow analyze`).
    #[arg(required = true)]
    pub runs: Vec<PathBuf>,
    /// Analyzed runs that count only for phi_c(L), the maximum of the jamming rate over phi,
    /// not in the fits and collapses (e.g. runs near phi_c at sizes outside the scaling set).
    #[arg(long, num_args = 1..)]
    pub phi_c_only: Vec<PathBuf>,
    /// Output directory for scaling.json and the collapse tables.
    #[arg(long, default_value = "scaling")]
    pub out: PathBuf,
}

/// Runs the command.
pub fn run(a: ScalingArgs) -> anyhow::Result<()> {
    use jamflow::analysis::scaling;
    let analyses = scaling::read_analyses(&a.runs)?;
    let extra = scaling::read_analyses(&a.phi_c_only)?;
    let s = scaling::scaling(
        scaling::state_points(&analyses),
        &scaling::state_points(&extra),
    );
    scaling::write_scaling(&a.out, &s)?;
    eprintln!(
        "{} runs, {} state points -> {}",
        analyses.len(),
        s.points.len(),
        a.out.join("scaling.json").display()
    );
    for n in &s.notes {
        eprintln!("  note: {n}");
    }
    Ok(())
}
