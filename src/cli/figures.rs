//! `jamflow figures`: the paper's figures from analyzed runs.

use super::help;
use clap::Args;
use std::path::PathBuf;

#[derive(Args)]
#[command(after_help = help::examples(&[
    ("jamflow figures --analysis runs/aqs_N900_phi0.86_seed1 --out figures", "one analyzed run"),
    ("jamflow figures --analysis runs --out figures", "every analyzed run in runs/"),
    ("jamflow figures --analysis runs --md md_runs --out figures", "also figures 9-10"),
]))]
pub struct FiguresArgs {
    /// Analyzed run directories, or directories holding them one level below.
    #[arg(long, num_args = 1.., default_value = ".")]
    pub analysis: Vec<PathBuf>,
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
    /// Analyzed runs that count only for phi_c(L) (as `jamflow scaling --phi-c-only`): not
    /// drawn, but the delta phi of figure 2 uses the same phi_c.
    #[arg(long, num_args = 1..)]
    pub phi_c_only: Vec<PathBuf>,
    /// MD run directories with chi4.json (or directories holding them one level below):
    /// also draw figures 9 and 10.
    #[arg(long, num_args = 1..)]
    pub md: Vec<PathBuf>,
}

/// Runs the command.
pub fn run(a: FiguresArgs) -> anyhow::Result<()> {
    let d = jamflow::figures::load(&a.analysis, &a.phi_c_only)?;
    let files = jamflow::figures::draw_all_with_md(&d, &a.out, &a.md)?;
    eprintln!(
        "{} runs -> {} files in {}",
        d.runs.len(),
        files.len(),
        a.out.display()
    );
    Ok(())
}
