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
    /// Print a table of the jobs and their states; while jobs run (here or elsewhere), their
    /// step, strain and rate and a total with an ETA, measured over a short sample.
    #[command(after_help = help::examples(&[
        ("jamflow sweep status ws", "id, n, phi, seed, state, steps, error per job"),
        ("jamflow sweep status ws --watch", "follow the running jobs until none is left"),
        ("jamflow sweep status ws --sample 0", "the table only, at once"),
    ]))]
    Status {
        /// Workspace root.
        workspace: PathBuf,
        /// Seconds between the two looks at the files that give the rates and the ETA, when a
        /// job runs (0: no rates, no wait) [unit: s] [range: >= 0].
        #[arg(long, default_value_t = 1.0)]
        sample: f64,
        /// Follow the running jobs (bars on a terminal, plain lines otherwise) until none runs.
        #[arg(long)]
        watch: bool,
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
            super::stoppable()?;
            let mut observer = super::progress::sweep_observer(quiet);
            let r = local::run_with(&ws, &exe()?, p, observer.as_mut())?;
            eprintln!("{}: {}", ws.display(), r.counts);
            if !r.failed.is_empty() {
                anyhow::bail!(
                    "{} jobs failed (their error.txt and job.log say why): {}",
                    r.failed.len(),
                    r.failed.join(" ")
                );
            }
        }
        SweepCommand::Status {
            workspace: ws,
            sample,
            watch,
        } => status(&ws, sample, watch)?,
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

/// `sweep status`: the table, then (while jobs run) the progress of the running jobs from two
/// looks at their files `sample` seconds apart, or followed until none runs (`watch`).
fn status(ws: &std::path::Path, sample: f64, watch: bool) -> anyhow::Result<()> {
    use jamflow::sweep::progress::{lines, Tracker};
    use jamflow::sweep::workspace::{self, Counts, JobState};
    if !(sample.is_finite() && sample >= 0.0) {
        anyhow::bail!("--sample {sample}: must be a number of seconds >= 0");
    }
    let jobs = workspace::jobs(ws)?;
    let look = || -> (Counts, Vec<jamflow::sweep::workspace::Job>) {
        let st: Vec<_> = jobs.iter().map(workspace::status).collect();
        let running = st
            .iter()
            .filter(|s| s.state == JobState::Running)
            .map(|s| s.job.clone())
            .collect();
        (Counts::of(&st), running)
    };
    let st: Vec<_> = jobs.iter().map(workspace::status).collect();
    print!("{}", workspace::status_table(&st));
    let (mut counts, mut running) = look();
    if running.is_empty() || (sample == 0.0 && !watch) {
        return Ok(());
    }
    let mut tracker = Tracker::new(jobs.clone());
    tracker.sample(counts, &refs(&running));
    if !watch {
        std::thread::sleep(std::time::Duration::from_secs_f64(sample));
        (counts, running) = look();
        print!("{}", lines(&tracker.sample(counts, &refs(&running))));
        return Ok(());
    }
    let mut observer = super::progress::sweep_observer(false);
    let every = std::time::Duration::from_secs_f64(sample.max(0.2));
    loop {
        std::thread::sleep(every);
        (counts, running) = look();
        let p = tracker.sample(counts, &refs(&running));
        if running.is_empty() {
            observer.end(&p);
            return Ok(());
        }
        observer.update(&p);
    }
}

fn refs(jobs: &[jamflow::sweep::workspace::Job]) -> Vec<&jamflow::sweep::workspace::Job> {
    jobs.iter().collect()
}
