//! `jamflow run DIR`: start or resume the job in a directory from its run.toml.

use super::help;
use clap::Args;
use std::path::PathBuf;

#[derive(Args)]
#[command(after_help = help::examples(&[
    ("jamflow run ws/workspace/<id>", "one sweep job: start, or resume from checkpoint.bin"),
    ("jamflow run runs/x", "any run directory with a run.toml"),
]))]
pub struct RunArgs {
    /// Job directory holding run.toml (a sweep job, or any jamflow run directory).
    pub dir: PathBuf,
    /// No progress output.
    #[arg(long)]
    pub quiet: bool,
}

/// Runs the command.
pub fn run(a: RunArgs) -> anyhow::Result<()> {
    super::stoppable()?;
    jamflow::sweep::local::die_with_parent();
    match jamflow::sweep::job::run_job(&a.dir, &mut *super::progress::observer(a.quiet))? {
        jamflow::sweep::job::JobOutcome::AlreadyDone => {
            eprintln!("{}: done already (done.json)", a.dir.display())
        }
        jamflow::sweep::job::JobOutcome::Finished(r) => eprintln!(
            "{}: done, {} steps{}, {:.1} s{}",
            a.dir.display(),
            r.steps,
            if r.resumed { " (resumed)" } else { "" },
            r.seconds,
            if r.resumed {
                format!(", {}", super::over_every_invocation(r.seconds_total))
            } else {
                String::new()
            }
        ),
    }
    Ok(())
}
