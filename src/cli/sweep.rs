//! `jamflow sweep`: workspaces of runs, run locally, with row or with Slurm.

use super::help;
use anyhow::Context;
use clap::Subcommand;
use std::path::PathBuf;

#[derive(Subcommand)]
pub enum SweepCommand {
    /// Expand a grid spec into job directories (adds new points, keeps existing ones).
    #[command(after_help = help::examples(&[
        ("jamflow sweep init sweep.toml --workspace ws", "one job directory per grid point"),
        ("jamflow sweep init bigger.toml --workspace ws", "again with more points: adds only those"),
    ]))]
    Init {
        /// Sweep spec (TOML: [grid] lists and a [base] run spec).
        spec: PathBuf,
        /// Workspace root (created if missing).
        #[arg(long)]
        workspace: PathBuf,
    },
    /// Run the pending jobs of a workspace on this machine, K at a time.
    #[command(after_help = help::examples(&[
        ("jamflow sweep run ws --jobs 2", "two at a time; a killed sweep resumes"),
        ("jamflow sweep run ws --retry-failed", "also the jobs that failed before"),
    ]))]
    Run {
        /// Workspace root.
        workspace: PathBuf,
        /// Jobs at a time [unit: jobs] [range: >= 1].
        #[arg(long, short = 'j', default_value_t = jamflow::sweep::local::LocalParams::default().jobs)]
        jobs: usize,
        /// Also run the jobs that failed before.
        #[arg(long)]
        retry_failed: bool,
        /// No progress output.
        #[arg(long)]
        quiet: bool,
    },
    /// Print a table of the jobs and their states.
    #[command(after_help = help::examples(&[("jamflow sweep status ws", "id, n, phi, seed, state, steps, error per job")]))]
    Status {
        /// Workspace root.
        workspace: PathBuf,
    },
    /// Write a Slurm job-array script, one array task per pending job.
    #[command(after_help = help::examples(&[
        ("jamflow sweep slurm ws --time 04:00:00", "ws/sweep.sbatch, then `sbatch ws/sweep.sbatch`"),
        ("jamflow sweep slurm ws --partition short --max-running 50", "at most 50 tasks at once"),
    ]))]
    Slurm {
        /// Workspace root.
        workspace: PathBuf,
        /// Script file (default WORKSPACE/sweep.sbatch).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Wall time of each task [unit: HH:MM:SS].
        #[arg(long, default_value_t = jamflow::sweep::slurm::SlurmParams::default().time)]
        time: String,
        /// Slurm partition.
        #[arg(long)]
        partition: Option<String>,
        /// At most this many tasks at once.
        #[arg(long)]
        max_running: Option<usize>,
        /// Also include the jobs that failed before.
        #[arg(long)]
        retry_failed: bool,
    },
}

/// Runs the command.
pub fn run(c: SweepCommand) -> anyhow::Result<()> {
    use jamflow::sweep::{local, slurm, spec::SweepSpec, workspace};
    let exe = || std::env::current_exe().context("finding the jamflow binary");
    match c {
        SweepCommand::Init {
            spec,
            workspace: ws,
        } => {
            let spec = SweepSpec::read(&spec)?;
            let r = workspace::init(&spec, &ws, &exe()?)?;
            eprintln!(
                "{}: {} jobs created, {} existing kept{}",
                ws.display(),
                r.created.len(),
                r.existing.len(),
                if r.wrote_workflow {
                    "; wrote workflow.toml (row)"
                } else {
                    ""
                }
            );
        }
        SweepCommand::Run {
            workspace: ws,
            jobs,
            retry_failed,
            quiet,
        } => {
            let p = local::LocalParams {
                jobs,
                retry_failed,
                quiet,
            };
            let r = local::run(&ws, &exe()?, p)?;
            eprintln!("{}: {}", ws.display(), r.counts);
            if !r.failed.is_empty() {
                anyhow::bail!(
                    "{} jobs failed (their error.txt and job.log say why): {}",
                    r.failed.len(),
                    r.failed.join(" ")
                );
            }
        }
        SweepCommand::Status { workspace: ws } => {
            let st: Vec<_> = workspace::jobs(&ws)?
                .iter()
                .map(workspace::status)
                .collect();
            print!("{}", workspace::status_table(&st));
        }
        SweepCommand::Slurm {
            workspace: ws,
            out,
            time,
            partition,
            max_running,
            retry_failed,
        } => {
            let p = slurm::SlurmParams {
                time,
                partition,
                max_running,
                retry_failed,
            };
            let (text, n) = slurm::script(&ws, &exe()?, &p)?;
            if n == 0 {
                eprintln!("{}: no pending jobs, no script written", ws.display());
                return Ok(());
            }
            let out = out.unwrap_or_else(|| ws.join("sweep.sbatch"));
            jamflow::io::write_atomic(&out, text.as_bytes())?;
            eprintln!(
                "wrote {}: {n} array tasks; submit with `sbatch {}`",
                out.display(),
                out.display()
            );
        }
    }
    Ok(())
}
