//! `cargo xtask paper --quick|--full`: the paper's quasistatic results from scratch. AQS runs
//! through the built `jamflow` binary (two at a time, each resumable from its own
//! checkpoint), then `jamflow analyze`, `scaling` and `figures`, then a report with the
//! figures and one table of the paper's numbers beside jamflow's.
//!
//! Sizing of `--quick`, measured: CG at ftol 1e-12 and dgamma 5e-5 costs per step about
//! 4700 force evaluations at N = 400, phi = 0.843; 2000 at 0.846; 1600 at 0.85; 1100 at 0.86;
//! 740 at 0.9; and 3100 at N = 900, phi = 0.846. At 9 us (N = 400) and 20 us (N = 900) per
//! evaluation that is about 850 core-seconds for the quick set (5 runs of 4000 steps at
//! N = 400, 4 of 3000 at N = 900), 8-12 minutes on two free cores; on a machine shared with
//! other jobs it takes several times longer (seen: 0.2 s per step at N = 400, phi = 0.846).

mod plan;
mod report;

use crate::lammps_env::root;
use crate::pool;
use anyhow::{bail, Context, Result};
use plan::{md_plan, plan, AqsRun, Group, MdRun};
use std::path::{Path, PathBuf};
use std::process::Command;

/// Arguments of `cargo xtask paper`.
#[derive(clap::Args)]
pub struct PaperArgs {
    /// The quick set (N = 400 and 900 at phi 0.846-0.9, short strains; ~15 min on 2 cores).
    #[arg(long, conflicts_with = "full", required_unless_present = "full")]
    quick: bool,
    /// The paper's set (N = 900, 1600, 2500; the runs near phi_c; the strain-step study).
    #[arg(long)]
    full: bool,
    /// Working directory (runs, analyses, figures); re-running resumes.
    #[arg(long, default_value = "target/paper")]
    dir: PathBuf,
    /// Where the report goes (its figures are copied beside it, into figures/).
    #[arg(long, default_value = "target/paper/report.md")]
    report: PathBuf,
    /// AQS runs at a time.
    #[arg(long, default_value_t = 2)]
    jobs: usize,
    /// A smoke test of the whole pipeline in seconds (N = 64, coarse steps; N = 64 MD in a
    /// gap of 10 d): its numbers mean nothing. With --quick, or with --full to run the tiny
    /// set through the sweep machinery as --full does.
    #[arg(long, hide = true)]
    tiny: bool,
    /// With --full: copy the compact results of every finished AQS run of the sweeps under
    /// --dir (its analysis.json, chi4.json, events.csv, run.toml and done.json) to
    /// --export-dir, one directory per run, then stop. Runs already exported are skipped.
    #[arg(long, requires = "full")]
    export: bool,
    /// Where --export writes.
    #[arg(long, default_value = "reference/paper/full")]
    export_dir: PathBuf,
    /// With --full: build the report from the compact results under this directory (one
    /// directory per run, as --export writes) instead of running anything: the runs of the
    /// plan not found there are listed as pending, and figure 1, which needs the per-step
    /// data, is drawn only from runs whose own directories are still on this machine.
    #[arg(long, requires = "full", conflicts_with = "export")]
    from: Option<PathBuf>,
}

fn jamflow_bin() -> Result<PathBuf> {
    let st = Command::new("cargo")
        .args(["build", "--release", "--bin", "jamflow"])
        .current_dir(root())
        .status()
        .context("cargo build --release --bin jamflow")?;
    if !st.success() {
        bail!("building jamflow failed");
    }
    Ok(root().join("target/release/jamflow"))
}

fn run_cmd(c: &mut Command, what: &str) -> Result<()> {
    let out = c.output().with_context(|| what.to_string())?;
    if !out.status.success() {
        bail!("{what} failed:\n{}", String::from_utf8_lossy(&out.stderr));
    }
    Ok(())
}

/// Runs (or resumes, or leaves alone when complete) one AQS run.
fn aqs(bin: &Path, dir: &Path, r: &AqsRun) -> Result<()> {
    let what = format!("jamflow aqs {}", dir.display());
    if dir.join("checkpoint.bin").exists() {
        // finished runs resume to their last step at once
        return run_cmd(
            Command::new(bin)
                .arg("aqs")
                .arg("--resume")
                .arg(dir)
                .arg("--quiet"),
            &what,
        );
    }
    run_cmd(
        Command::new(bin)
            .args(["aqs", "--quiet", "--force", "--dump-every", "1000"])
            .args(["--n", &r.n.to_string(), "--phi", &r.phi.to_string()])
            .args([
                "--seed",
                &r.seed.to_string(),
                "--steps",
                &r.steps.to_string(),
            ])
            .args(["--dgamma", &r.dgamma.to_string()])
            // every 10 steps: windows of 5e-4 and up for chi4 from snapshots
            .args(["--snapshot-every", "10"])
            .arg("--out")
            .arg(dir),
        &what,
    )
}

/// Runs `runs` with `jobs` workers.
fn run_all(bin: &Path, base: &Path, runs: &[AqsRun], jobs: usize) -> Result<()> {
    let t0 = std::time::Instant::now();
    pool::run(runs.iter().cloned(), jobs, "run", |r| {
        let t = std::time::Instant::now();
        aqs(bin, &base.join(r.name()), &r)?;
        eprintln!(
            "paper: {} done in {:.0} s (total {:.0} s)",
            r.name(),
            t.elapsed().as_secs_f64(),
            t0.elapsed().as_secs_f64()
        );
        Ok(())
    })
}

/// The AQS runs of `--full` as sweeps (`jamflow sweep init` + `jamflow sweep run --jobs K`):
/// one workspace per (N, steps, dgamma) under `base`, its grid the phi of those runs (seed 1,
/// snapshots every 10 steps, a dump every 1000, as the named runs of `--quick`). A re-run
/// resumes the pending jobs. Returns each run's job directory, in the order of `runs`.
fn aqs_sweeps(bin: &Path, base: &Path, runs: &[AqsRun], jobs: usize) -> Result<Vec<PathBuf>> {
    let mut groups: Vec<(usize, u64, f64, Vec<f64>)> = Vec::new();
    for r in runs {
        match groups
            .iter_mut()
            .find(|g| g.0 == r.n && g.1 == r.steps && g.2 == r.dgamma)
        {
            Some(g) => {
                if !g.3.contains(&r.phi) {
                    g.3.push(r.phi)
                }
            }
            None => groups.push((r.n, r.steps, r.dgamma, vec![r.phi])),
        }
    }
    std::fs::create_dir_all(base)?;
    let mut found: Vec<(usize, u64, f64, f64, PathBuf)> = Vec::new();
    for (n, steps, dgamma, phis) in &groups {
        let name = workspace_name(*n, *steps, *dgamma);
        let ws = base.join(&name);
        let spec = base.join(format!("{name}.toml"));
        let phi_list = phis
            .iter()
            .map(|p| p.to_string())
            .collect::<Vec<_>>()
            .join(", ");
        std::fs::write(
            &spec,
            format!(
                "[grid]\nprotocol = \"aqs\"\nn = {n}\nphi = [{phi_list}]\nseed = 1\n\
                 [base.aqs]\nsteps = {steps}\ndgamma = {dgamma}\n\
                 [base.output]\ndump_every = 1000\nsnapshot_every = 10\n"
            ),
        )?;
        run_cmd(
            Command::new(bin)
                .args(["sweep", "init"])
                .arg(&spec)
                .arg("--workspace")
                .arg(&ws),
            &format!("jamflow sweep init {}", spec.display()),
        )?;
        let t = std::time::Instant::now();
        run_cmd(
            Command::new(bin).args(["sweep", "run"]).arg(&ws).args([
                "--jobs",
                &jobs.max(1).to_string(),
                "--quiet",
            ]),
            &format!("jamflow sweep run {}", ws.display()),
        )?;
        eprintln!(
            "paper: sweep {name} ({} jobs) done in {:.0} s",
            phis.len(),
            t.elapsed().as_secs_f64()
        );
        for j in jamflow::sweep::workspace::jobs(&ws)? {
            found.push((j.point.n, *steps, *dgamma, j.point.phi, j.dir));
        }
    }
    runs.iter()
        .map(|r| {
            found
                .iter()
                .find(|f| f.0 == r.n && f.1 == r.steps && f.2 == r.dgamma && f.3 == r.phi)
                .map(|f| f.4.clone())
                .with_context(|| format!("no sweep job for {}", r.name()))
        })
        .collect()
}

/// The sweep workspace of the runs sharing N, steps and dgamma.
fn workspace_name(n: usize, steps: u64, dgamma: f64) -> String {
    format!("N{n}_dg{dgamma:e}_steps{steps}")
}

/// `--export`: for each run of `runs` whose sweep job under `base` has finished (its
/// done.json), `jamflow analyze` it alone, `jamflow chi4` it over its steady state (the
/// scaling set only, as the report does), and copy the compact results to `out/<name>`
/// (written beside it, then renamed, so an export is whole or absent). A run whose export
/// holds the job's done.json already is skipped. Returns how many runs were exported.
fn export_finished(bin: &Path, base: &Path, runs: &[AqsRun], out: &Path) -> Result<usize> {
    let mut exported = 0;
    for r in runs {
        let ws = base.join(workspace_name(r.n, r.steps, r.dgamma));
        if !ws.exists() {
            continue;
        }
        let Some(job) = jamflow::sweep::workspace::jobs(&ws)?
            .into_iter()
            .find(|j| j.point.n == r.n && j.point.phi == r.phi && j.point.seed == r.seed)
        else {
            continue;
        };
        let done = job.dir.join("done.json");
        let Ok(done_text) = std::fs::read_to_string(&done) else {
            continue; // not finished
        };
        let dst = out.join(r.name());
        if export_is_current(&dst, &done_text) {
            continue;
        }
        let tmp = out.join(format!(".{}.partial", r.name()));
        if tmp.exists() {
            std::fs::remove_dir_all(&tmp)?; // our own leftover from a killed export
        }
        std::fs::create_dir_all(&tmp)?;
        let an = tmp.join("analyze");
        run_cmd(
            Command::new(bin)
                .arg("analyze")
                .arg(&job.dir)
                .arg("--out")
                .arg(&an),
            &format!("jamflow analyze {}", job.dir.display()),
        )?;
        // analysis.json and its histogram tables (figures 3-6 read them)
        for f in std::fs::read_dir(an.join(&job.id))? {
            let f = f?.path();
            std::fs::copy(&f, tmp.join(f.file_name().expect("a file")))
                .with_context(|| format!("copy {}", f.display()))?;
        }
        let analysis = tmp.join("analysis.json");
        if r.group == Group::Main {
            let a = jamflow::analysis::summary::read_analysis(&analysis)?;
            let transient = a.steady.transient_strain;
            anyhow::ensure!(
                transient.is_finite(),
                "{}: no steady window for chi4 (steady.transient_strain = {transient})",
                job.dir.display()
            );
            run_cmd(
                Command::new(bin)
                    .arg("chi4")
                    .arg(&job.dir)
                    .args(["--transient", &transient.to_string()]),
                &format!("jamflow chi4 {}", job.dir.display()),
            )?;
            std::fs::copy(job.dir.join("chi4.json"), tmp.join("chi4.json"))?;
        }
        std::fs::remove_dir_all(&an)?;
        for f in ["events.csv", "run.toml", "done.json"] {
            std::fs::copy(job.dir.join(f), tmp.join(f))
                .with_context(|| format!("copy {}", job.dir.join(f).display()))?;
        }
        if dst.exists() {
            std::fs::remove_dir_all(&dst)?; // an export of an older state of this run
        }
        std::fs::rename(&tmp, &dst)?;
        eprintln!("paper: exported {} to {}", r.name(), dst.display());
        exported += 1;
    }
    Ok(exported)
}

/// True when `dst` holds the export of the finished job whose done.json is `done`, analysed
/// by this jamflow (its analysis.json reads, and every table it names is there).
fn export_is_current(dst: &Path, done: &str) -> bool {
    if std::fs::read_to_string(dst.join("done.json"))
        .ok()
        .as_deref()
        != Some(done)
    {
        return false;
    }
    jamflow::analysis::summary::read_analysis(&dst.join("analysis.json"))
        .is_ok_and(|a| a.tables.values().all(|t| dst.join(t).exists()))
}

/// Runs (or resumes, or leaves alone when complete) one MD run from its spec file.
fn md_one(bin: &Path, dir: &Path, r: &MdRun) -> Result<()> {
    let what = format!("jamflow md {}", dir.display());
    if dir.join("checkpoint.bin").exists() {
        return run_cmd(
            Command::new(bin)
                .args(["md", "--quiet", "--resume"])
                .arg(dir),
            &what,
        );
    }
    // beside the run (not with_extension: the name holds dots)
    let parent = dir.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(parent)?;
    let spec = parent.join(format!("{}.toml", r.name()));
    std::fs::write(&spec, r.spec())?;
    run_cmd(
        Command::new(bin)
            .args(["md", "--quiet", "--force", "--spec"])
            .arg(&spec)
            .arg("--out")
            .arg(dir),
        &what,
    )
}

/// Runs the MD set with `jobs` workers, then `jamflow chi4` on each run (strain windows from
/// two snapshots to a third of the run, origins after strain 0.2 of start-up).
fn md_all(bin: &Path, base: &Path, runs: &[MdRun], jobs: usize) -> Result<Vec<PathBuf>> {
    let t0 = std::time::Instant::now();
    pool::run(runs.iter().cloned(), jobs, "MD run", |r| {
        let dir = base.join(r.name());
        let t = std::time::Instant::now();
        md_one(bin, &dir, &r)?;
        let transient = (0.2 * r.strain).min(0.2);
        run_cmd(
            Command::new(bin)
                .arg("chi4")
                .arg(&dir)
                .args(["--source", "snapshots"])
                .args(["--transient", &transient.to_string()])
                .args(["--gamma-min", &(2.0 * r.snap_strain).to_string()])
                .args(["--gamma-max", &((r.strain - transient) / 3.0).to_string()])
                .args(["--ngamma", "20"]),
            &format!("jamflow chi4 {}", dir.display()),
        )?;
        eprintln!(
            "paper: {} done in {:.0} s (MD total {:.0} s)",
            r.name(),
            t.elapsed().as_secs_f64(),
            t0.elapsed().as_secs_f64()
        );
        Ok(())
    })?;
    Ok(runs.iter().map(|r| base.join(r.name())).collect())
}

/// `cargo xtask paper`.
pub fn run(a: PaperArgs) -> Result<()> {
    let t0 = std::time::Instant::now();
    let mode = match (a.full, a.tiny) {
        (true, true) => "--full --tiny (smoke test of the sweep path: numbers meaningless)",
        (true, false) => "--full",
        (false, true) => "--quick --tiny (smoke test: numbers meaningless)",
        _ => "--quick",
    };
    let base = root().join(&a.dir);
    let runs_dir = base.join("runs");
    std::fs::create_dir_all(&runs_dir)?;
    let bin = jamflow_bin()?;
    let runs = plan(a.full, a.tiny);
    if a.export {
        let out = root().join(&a.export_dir);
        std::fs::create_dir_all(&out)?;
        let k = export_finished(&bin, &base.join("sweeps"), &runs, &out)?;
        eprintln!("paper: {k} run(s) exported to {}", out.display());
        return Ok(());
    }
    if let Some(from) = &a.from {
        let mode = format!("--full --from {}", from.display());
        return from_compact(&a, &bin, &base, &root().join(from), &runs, &mode, t0);
    }
    // --quick keeps its named run directories (runs/<name>); --full goes through the sweep
    // machinery (one workspace per N, steps and dgamma under sweeps/, jobs as signac dirs)
    let run_dirs: Vec<PathBuf> = if a.full {
        aqs_sweeps(&bin, &base.join("sweeps"), &runs, a.jobs)?
    } else {
        run_all(&bin, &runs_dir, &runs, a.jobs)?;
        runs.iter().map(|r| runs_dir.join(r.name())).collect()
    };
    let t_md = std::time::Instant::now();
    let md_runs = md_plan(a.full, a.tiny);
    let md_dirs = md_all(&bin, &base.join("md"), &md_runs, a.jobs)?;
    eprintln!(
        "paper: MD part ({} runs) took {:.0} s",
        md_runs.len(),
        t_md.elapsed().as_secs_f64()
    );
    let dirs = |g: Group| group_dirs(&runs, &run_dirs, g);
    let analysis = base.join("analysis");
    let mut scaled: Vec<PathBuf> = dirs(Group::Main);
    scaled.extend(dirs(Group::NearPhiC));
    run_cmd(
        Command::new(&bin)
            .arg("analyze")
            .args(&scaled)
            .arg("--out")
            .arg(&analysis),
        "jamflow analyze",
    )?;
    if !dirs(Group::Convergence).is_empty() {
        run_cmd(
            Command::new(&bin)
                .arg("analyze")
                .args(dirs(Group::Convergence))
                .arg("--out")
                .arg(base.join("convergence")),
            "jamflow analyze (strain-step study)",
        )?;
    }
    // chi4 from each main run's snapshots (one chi4.json per run, read by `figures`), over
    // the run's steady state: window origins from the end of the transient `analyze` found
    let main_runs = dirs(Group::Main);
    for d in &main_runs {
        let a = jamflow::analysis::summary::read_analysis(
            &analysis.join(d.file_name().unwrap()).join("analysis.json"),
        )?;
        let transient = a.steady.transient_strain;
        anyhow::ensure!(
            transient.is_finite(),
            "{}: no steady window for chi4 (analysis.json steady.transient_strain = {transient})",
            d.display()
        );
        run_cmd(
            Command::new(&bin)
                .arg("chi4")
                .arg(d)
                .args(["--transient", &transient.to_string()]),
            &format!("jamflow chi4 {} --transient {transient}", d.display()),
        )?;
    }
    let an_dirs: Vec<PathBuf> = scaled
        .iter()
        .map(|d| analysis.join(d.file_name().unwrap()))
        .collect();
    let (sc_dir, figs) = scaling_and_figures(&bin, &base, &an_dirs, &md_dirs)?;
    let report = report_path(&a);
    report::Report {
        mode,
        quick: !a.full,
        runs: &runs,
        run_dirs: &run_dirs,
        main_runs: &main_runs,
        md_dirs: &md_dirs,
        scaling: &sc_dir,
        analysis: &analysis,
        figures: &figs,
        pending: &[],
        started: t0,
    }
    .write(&report)?;
    Ok(())
}

/// The directories (in `dirs`, parallel to `runs`) of the runs of group `g`.
fn group_dirs(runs: &[AqsRun], dirs: &[PathBuf], g: Group) -> Vec<PathBuf> {
    runs.iter()
        .zip(dirs)
        .filter(|(r, _)| r.group == g)
        .map(|(_, d)| d.clone())
        .collect()
}

/// `jamflow scaling` of `analyses` into `base/scaling` and `jamflow figures` of the same
/// analyses (and the MD runs `md_dirs`) into `base/figures`; returns the two directories.
fn scaling_and_figures(
    bin: &Path,
    base: &Path,
    analyses: &[PathBuf],
    md_dirs: &[PathBuf],
) -> Result<(PathBuf, PathBuf)> {
    let sc_dir = base.join("scaling");
    run_cmd(
        Command::new(bin)
            .arg("scaling")
            .args(analyses)
            .arg("--out")
            .arg(&sc_dir),
        "jamflow scaling",
    )?;
    let figs = base.join("figures");
    let mut c = Command::new(bin);
    c.arg("figures")
        .arg("--analysis")
        .args(analyses)
        .arg("--out")
        .arg(&figs);
    if !md_dirs.is_empty() {
        c.arg("--md").args(md_dirs);
    }
    run_cmd(&mut c, "jamflow figures")?;
    Ok((sc_dir, figs))
}

fn report_path(a: &PaperArgs) -> PathBuf {
    if a.report.is_absolute() {
        a.report.clone()
    } else {
        root().join(&a.report)
    }
}

/// `--full --from DIR`: the report of the runs whose compact results are under `from`
/// (`from/<run name>/analysis.json`, and chi4.json for the scaling set), scaling and figures
/// made under `base`; nothing is run.
fn from_compact(
    a: &PaperArgs,
    bin: &Path,
    base: &Path,
    from: &Path,
    plan: &[AqsRun],
    mode: &str,
    t0: std::time::Instant,
) -> Result<()> {
    let (runs, pending): (Vec<AqsRun>, Vec<AqsRun>) = plan
        .iter()
        .cloned()
        .partition(|r| from.join(r.name()).join("analysis.json").exists());
    anyhow::ensure!(
        !runs.is_empty(),
        "{}: no run of the --full plan there (expected <run name>/analysis.json, as --export \
         writes)",
        from.display()
    );
    let run_dirs: Vec<PathBuf> = runs.iter().map(|r| from.join(r.name())).collect();
    let of = |g: Group| group_dirs(&runs, &run_dirs, g);
    let main_runs = of(Group::Main);
    let mut scaled = main_runs.clone();
    scaled.extend(of(Group::NearPhiC));
    let (sc_dir, figs) = scaling_and_figures(bin, base, &scaled, &[])?;
    // the strain-step study reads the per-step data, which compact results do not hold
    let (runs, run_dirs): (Vec<AqsRun>, Vec<PathBuf>) = runs
        .into_iter()
        .zip(run_dirs)
        .filter(|(r, _)| r.group != Group::Convergence)
        .unzip();
    report::Report {
        mode,
        quick: false,
        runs: &runs,
        run_dirs: &run_dirs,
        main_runs: &main_runs,
        md_dirs: &[],
        scaling: &sc_dir,
        analysis: from,
        figures: &figs,
        pending: &pending,
        started: t0,
    }
    .write(&report_path(a))
}
