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

mod md;
mod md_report;
mod plan;
mod report;

use crate::lammps_env::root;
use crate::pool;
use anyhow::{bail, Context, Result};
use jamflow::run::columns::{StressStrainRow, STRESS_STRAIN};
use jamflow::run::layout as files;
use plan::{md_plan, plan, AqsRun, Group};
use std::path::{Path, PathBuf};
use std::process::Command;

/// Arguments of `cargo xtask paper`.
#[derive(clap::Args)]
#[command(group(clap::ArgGroup::new("subset").args(["md_only", "aqs_only"])))]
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
    /// --dir (its analysis.json, chi4.json, events.csv, run.toml and done.json; figure 1's
    /// runs also their stress trace, stress_strain.csv) to
    /// --export-dir, one directory per run, and of every finished MD run under --dir/md
    /// (run.toml, chi4.json and its jackknife blocks, the profile in blocks) to
    /// --export-dir/md, then stop. Runs already exported are skipped.
    #[arg(long, requires = "full")]
    export: bool,
    /// Where --export writes.
    #[arg(long, default_value = "reference/paper/full")]
    export_dir: PathBuf,
    /// With --full: build the report from the compact results under this directory (one
    /// directory per run, as --export writes) instead of running anything: the runs of the
    /// plan not found there are listed as pending, and figure 1 draws the runs with a stress
    /// trace (an exported `stress_strain.csv`, or their own directory on this machine).
    #[arg(long, requires = "full", conflicts_with = "export")]
    from: Option<PathBuf>,
    /// Run (or resume) only the MD set and its chi4, under --dir/md, then stop: no AQS runs,
    /// no report. Kill and re-run at will (each run resumes from its checkpoint, finished
    /// ones are skipped), so the MD set can run in pieces beside the AQS sweep. With --full,
    /// the runs already exported under --export-dir/md are skipped too (their run
    /// directories need not be on this machine).
    #[arg(long, conflicts_with_all = ["export", "from"])]
    md_only: bool,
    /// With --full: run (or resume) only the AQS sweeps, then stop: no MD, no report. The
    /// runs already exported under --export-dir are skipped (their run directories need not
    /// be on this machine), so a new machine takes the plan up where the committed results
    /// end; `--export`, then `--from`, make the report.
    #[arg(long, requires = "full", conflicts_with_all = ["export", "from", "md_only"])]
    aqs_only: bool,
    /// With --aqs-only or --md-only: only the runs of the plan whose name holds every TEXT
    /// given (`--only N1600_ --only seed2`). A sweep workspace that holds other pending jobs
    /// from an earlier invocation runs them too. A damping-scan run's name is its paper
    /// twin's with `_b3` appended, a second seed's its first seed's with `_seed2`, so a run's
    /// whole name selects those too.
    #[arg(long, value_name = "TEXT", requires = "subset")]
    only: Vec<String>,
}

impl PaperArgs {
    /// Whether the run `name` is one that --only selects (all, without --only).
    fn selects(&self, name: &str) -> bool {
        self.only.iter().all(|t| name.contains(t.as_str()))
    }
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

/// Runs (or resumes, or leaves alone when complete) one AQS run.
fn aqs(bin: &Path, dir: &Path, r: &AqsRun) -> Result<()> {
    let what = format!("jamflow aqs {}", dir.display());
    if dir.join("checkpoint.bin").exists() {
        // finished runs resume to their last step at once
        return pool::command(
            Command::new(bin)
                .arg("aqs")
                .arg("--resume")
                .arg(dir)
                .arg("--quiet"),
            &what,
        );
    }
    pool::command(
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
            .args(r.locate().then_some("--locate-events"))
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
/// one workspace per (N, steps, dgamma, seed) under `base`, its grid the phi of those runs
/// (snapshots every 10 steps, a dump every 1000, as the named runs of `--quick`). A re-run
/// resumes the pending jobs. Returns each run's job directory, in the order of `runs`.
fn aqs_sweeps(bin: &Path, base: &Path, runs: &[AqsRun], jobs: usize) -> Result<Vec<PathBuf>> {
    let mut groups: Vec<(&AqsRun, Vec<f64>)> = Vec::new();
    for r in runs {
        match groups
            .iter_mut()
            .find(|g| workspace_name(g.0) == workspace_name(r))
        {
            Some(g) => {
                if !g.1.contains(&r.phi) {
                    g.1.push(r.phi)
                }
            }
            None => groups.push((r, vec![r.phi])),
        }
    }
    std::fs::create_dir_all(base)?;
    // (workspace, phi, job directory): located and stepped runs of one (N, steps, dgamma) are
    // separate workspaces, so the workspace is part of the key
    let mut found: Vec<(String, f64, PathBuf)> = Vec::new();
    for (first, phis) in &groups {
        let (n, steps, dgamma, seed) = (first.n, first.steps, first.dgamma, first.seed);
        let name = workspace_name(first);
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
                "[grid]\nprotocol = \"aqs\"\nn = {n}\nphi = [{phi_list}]\nseed = {seed}\n\
                 [base.aqs]\nsteps = {steps}\ndgamma = {dgamma}\n{}\
                 [base.output]\ndump_every = 1000\nsnapshot_every = 10\n",
                if first.locate() {
                    "locate_events = true\n"
                } else {
                    ""
                }
            ),
        )?;
        pool::command(
            Command::new(bin)
                .args(["sweep", "init"])
                .arg(&spec)
                .arg("--workspace")
                .arg(&ws),
            &format!("jamflow sweep init {}", spec.display()),
        )?;
        let t = std::time::Instant::now();
        pool::command(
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
            found.push((name.clone(), j.point.phi, j.dir));
        }
    }
    runs.iter()
        .map(|r| {
            found
                .iter()
                .find(|f| f.0 == workspace_name(r) && f.1 == r.phi)
                .map(|f| f.2.clone())
                .with_context(|| format!("no sweep job for {}", r.name()))
        })
        .collect()
}

/// The sweep workspace of the runs sharing N, steps, dgamma, event location and seed (seed 1
/// unnamed, as before there were other seeds, so that its workspaces resume).
fn workspace_name(r: &AqsRun) -> String {
    format!(
        "N{}_dg{:e}_steps{}{}{}",
        r.n,
        r.dgamma,
        r.steps,
        if r.locate() { "_located" } else { "" },
        if r.seed == 1 {
            String::new()
        } else {
            format!("_seed{}", r.seed)
        }
    )
}

/// `--export`: for each run of `runs` whose sweep job under `base` has finished (its
/// done.json), `jamflow analyze` it alone, `jamflow chi4` it over its steady state (the
/// scaling set only, as the report does), and copy the compact results to `out/<name>`
/// (written beside it, then renamed, so an export is whole or absent). A run whose export
/// holds the job's done.json already is skipped. Returns how many runs were exported.
fn export_finished(bin: &Path, base: &Path, runs: &[AqsRun], out: &Path) -> Result<usize> {
    let mut exported = 0;
    for r in runs {
        let ws = base.join(workspace_name(r));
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
        if export_is_current(&dst, &done_text, r.group == Group::Main)
            && (!r.traced() || dst.join(files::STRESS_STRAIN).exists())
        {
            continue;
        }
        write_export(out, &r.name(), |tmp| {
            let an = tmp.join("analyze");
            pool::command(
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
                aqs_chi4(bin, &job.dir, &analysis)?;
                copy_chi4(&job.dir, tmp)?;
            }
            std::fs::remove_dir_all(&an)?;
            if r.traced() {
                write_trace(&job.dir, tmp)?;
            }
            for f in ["events.csv", "instabilities.csv", "run.toml", "done.json"] {
                if f == "instabilities.csv" && !job.dir.join(f).exists() {
                    continue; // a run that did not locate its events
                }
                std::fs::copy(job.dir.join(f), tmp.join(f))
                    .with_context(|| format!("copy {}", job.dir.join(f).display()))?;
            }
            Ok(())
        })?;
        exported += 1;
    }
    Ok(exported)
}

/// Writes the stress trace of the run in `run` (its observables.csv) to `out`'s
/// `stress_strain.csv`, for figure 1 of a report rebuilt with --from.
fn write_trace(run: &Path, out: &Path) -> Result<()> {
    let t = jamflow::run::table::Table::read(&run.join(files::OBSERVABLES))?;
    let (step, strain, stress) = (
        t.column::<u64>("step")?,
        t.column::<f64>("strain")?,
        t.column::<f64>("shear_stress")?,
    );
    let rows: Vec<StressStrainRow> = (0..t.len())
        .map(|k| StressStrainRow {
            step: step[k],
            strain: strain[k],
            shear_stress: stress[k],
        })
        .collect();
    std::fs::write(out.join(files::STRESS_STRAIN), STRESS_STRAIN.text(&rows))?;
    Ok(())
}

/// Writes the compact results `fill` puts into a fresh directory beside `out/<name>`, then
/// puts it in place of `out/<name>`: an export is whole or absent.
fn write_export(out: &Path, name: &str, fill: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let tmp = out.join(format!(".{name}.partial"));
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp)?; // our own leftover from a killed export
    }
    std::fs::create_dir_all(&tmp)?;
    fill(&tmp)?;
    // an export of an older state of this run moves aside first and goes only once the new
    // one is in place: a kill at any point leaves a whole export (or the .partial to redo)
    let dst = out.join(name);
    let old = out.join(format!(".{name}.old"));
    if dst.exists() {
        if old.exists() {
            std::fs::remove_dir_all(&old)?;
        }
        std::fs::rename(&dst, &old)?;
    }
    std::fs::rename(&tmp, &dst)?;
    if old.exists() {
        std::fs::remove_dir_all(&old)?;
    }
    eprintln!("paper: exported {name} to {}", dst.display());
    Ok(())
}

/// True when `dst` holds the export of the finished job whose done.json is `done`, analysed
/// by this jamflow (its analysis.json reads, and every table it names is there), with the
/// jackknife blocks of its chi4 when it has one (`chi4`: the scaling set).
fn export_is_current(dst: &Path, done: &str, chi4: bool) -> bool {
    if chi4 && md_report::read_chi4_blocks(dst).map_or(true, |b| b.len() != CHI4_BLOCKS) {
        return false;
    }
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

/// `jamflow chi4` of the AQS run in `dir` over its steady state: window origins from the end
/// of the transient its `analysis` (analysis.json) found, with the jackknife blocks
/// ([`chi4_with_blocks`]) on the default window grid.
fn aqs_chi4(bin: &Path, dir: &Path, analysis: &Path) -> Result<()> {
    let a = jamflow::analysis::summary::read_analysis(analysis)?;
    let transient = a.steady.transient_strain;
    anyhow::ensure!(
        transient.is_finite(),
        "{}: no steady window for chi4 (analysis.json steady.transient_strain = {transient})",
        dir.display()
    );
    chi4_with_blocks(bin, dir, transient, &[])
}

/// `jamflow chi4` of the run in `dir` from its snapshots, window origins after `transient`,
/// on the window grid of the flags `grid` (dir/chi4.json), then again at a = A_MD alone for
/// the jackknife error of chi_m ([`jamflow::analysis::chi4::chi_m_jackknife`]): once per
/// block k of [`CHI4_BLOCKS`], origins from t_k = transient + k (end - transient) / B with
/// `end` the last snapshot's strain, into `dir/chi4_blocks/<k>/`. The passes at one a cost a
/// thirtieth of the full grid's each. Skipped when chi4_blocks/done.txt records the same
/// passes of the same snapshots (written last, so a killed pass is redone).
fn chi4_with_blocks(bin: &Path, dir: &Path, transient: f64, grid: &[String]) -> Result<()> {
    let index = jamflow::run::chi4::read_snapshot_index(dir)?;
    let end = index.last().map_or(0.0, |s| s.1);
    anyhow::ensure!(
        end > transient,
        "{}: no snapshot after the transient {transient}",
        dir.display()
    );
    let blocks = dir.join(md_report::CHI4_BLOCKS_DIR);
    let a = jamflow::figures::md::A_MD.to_string();
    let pass = |from: f64| -> Vec<String> {
        let mut v: Vec<String> = ["--source", "snapshots", "--transient"]
            .map(String::from)
            .into();
        v.push(from.to_string());
        v.extend(grid.iter().cloned());
        v
    };
    let mut passes = vec![(pass(transient), None)];
    for k in 0..CHI4_BLOCKS {
        let from = transient + k as f64 * (end - transient) / CHI4_BLOCKS as f64;
        let mut v = pass(from);
        v.extend(["--a-min", &a, "--a-max", &a, "--na", "1"].map(String::from));
        passes.push((v, Some(blocks.join(k.to_string()))));
    }
    let record = format!(
        "{} snapshots to step {}\n{}\n",
        index.len(),
        index.last().map_or(0, |s| s.0),
        passes
            .iter()
            .map(|(v, _)| v.join(" "))
            .collect::<Vec<_>>()
            .join("\n")
    );
    let done = blocks.join("done.txt");
    if std::fs::read_to_string(&done).ok().as_deref() == Some(record.as_str())
        && dir.join("chi4.json").exists()
    {
        return Ok(());
    }
    if blocks.exists() {
        std::fs::remove_dir_all(&blocks)?; // blocks of other passes
    }
    for (args, out) in &passes {
        let mut c = Command::new(bin);
        c.arg("chi4").arg(dir).args(args);
        if let Some(o) = out {
            c.arg("--out").arg(o);
        }
        pool::command(
            &mut c,
            &format!("jamflow chi4 {} {}", dir.display(), args.join(" ")),
        )?;
    }
    std::fs::write(&done, record)?;
    Ok(())
}

/// Blocks of window origins of chi_m's jackknife error: ten leave nine degrees of freedom,
/// so the error itself is known to ~1 / sqrt(2 x 9) = 24%; each block (strain 0.08 of an MD
/// run of strain 1) stays far longer than gamma_m (1e-3 to 1e-2).
pub const CHI4_BLOCKS: usize = 10;

/// Copies chi4.json of `run` and of its jackknife blocks, with the blocks' done.txt, into
/// `dst` (the compact results).
fn copy_chi4(run: &Path, dst: &Path) -> Result<()> {
    std::fs::copy(run.join("chi4.json"), dst.join("chi4.json"))?;
    let (from, to) = (
        run.join(md_report::CHI4_BLOCKS_DIR),
        dst.join(md_report::CHI4_BLOCKS_DIR),
    );
    std::fs::create_dir_all(&to)?;
    std::fs::copy(from.join("done.txt"), to.join("done.txt"))?;
    for k in 0..CHI4_BLOCKS {
        let d = to.join(k.to_string());
        std::fs::create_dir_all(&d)?;
        let f = from.join(k.to_string()).join("chi4.json");
        std::fs::copy(&f, d.join("chi4.json")).with_context(|| format!("copy {}", f.display()))?;
    }
    Ok(())
}

/// `cargo xtask paper`.
pub fn run(a: PaperArgs) -> Result<()> {
    let t0 = std::time::Instant::now();
    // every run here checkpoints: a stop ends them there, and the same command resumes
    pool::install()?;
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
        let m = md::export_finished(&base.join("md"), &md_plan(true, a.tiny), &out.join("md"))?;
        eprintln!(
            "paper: {k} AQS and {m} MD run(s) exported to {}",
            out.display()
        );
        return Ok(());
    }
    if let Some(from) = &a.from {
        let mode = format!("--full --from {}", from.display());
        return from_compact(&a, &bin, &base, &root().join(from), &runs, &mode, t0);
    }
    if a.md_only {
        md_part(&a, &bin, &base)?;
        return Ok(());
    }
    if a.aqs_only {
        let out = root().join(&a.export_dir);
        let chosen: Vec<AqsRun> = runs.into_iter().filter(|r| a.selects(&r.name())).collect();
        let todo: Vec<AqsRun> = chosen
            .iter()
            .filter(|r| !out.join(r.name()).join("analysis.json").exists())
            .cloned()
            .collect();
        eprintln!(
            "paper: {} of {} AQS runs exported under {} already, skipped",
            chosen.len() - todo.len(),
            chosen.len(),
            out.display()
        );
        aqs_sweeps(&bin, &base.join("sweeps"), &todo, a.jobs)?;
        return Ok(());
    }
    // --quick keeps its named run directories (runs/<name>); --full goes through the sweep
    // machinery (one workspace per N, steps, dgamma and seed under sweeps/, jobs as signac dirs)
    let run_dirs: Vec<PathBuf> = if a.full {
        aqs_sweeps(&bin, &base.join("sweeps"), &runs, a.jobs)?
    } else {
        run_all(&bin, &runs_dir, &runs, a.jobs)?;
        runs.iter().map(|r| runs_dir.join(r.name())).collect()
    };
    let md_dirs = md_part(&a, &bin, &base)?;
    let dirs = |g: Group| group_dirs(&runs, &run_dirs, g);
    let analysis = base.join("analysis");
    let mut scaled: Vec<PathBuf> = dirs(Group::Main);
    scaled.extend(dirs(Group::NearPhiC));
    pool::command(
        Command::new(&bin)
            .arg("analyze")
            .args(&scaled)
            .arg("--out")
            .arg(&analysis),
        "jamflow analyze",
    )?;
    // the runs that locate their events one at a time, each under its own name: sweep jobs
    // of the same state point share a job id, which names analyze's output
    let mut located_analyses = Vec::new();
    for (r, d) in runs.iter().zip(&run_dirs) {
        if !r.locate() {
            continue;
        }
        let out = base.join("located").join(r.name());
        pool::command(
            Command::new(&bin)
                .arg("analyze")
                .arg(d)
                .arg("--out")
                .arg(&out),
            &format!("jamflow analyze {}", d.display()),
        )?;
        located_analyses.push(out.join(d.file_name().unwrap()).join("analysis.json"));
    }
    // chi4 from each main run's snapshots (one chi4.json per run, read by `figures`), over
    // the run's steady state: window origins from the end of the transient `analyze` found
    let main_runs = dirs(Group::Main);
    for d in &main_runs {
        let an = analysis.join(d.file_name().unwrap()).join("analysis.json");
        aqs_chi4(&bin, d, &an)?;
    }
    let (fit, phi_c_only) = fit_and_phi_c_only(&runs, &run_dirs, &[]);
    let an = |v: Vec<PathBuf>| -> Vec<PathBuf> {
        v.iter()
            .map(|d| analysis.join(d.file_name().unwrap()))
            .collect()
    };
    let (sc_dir, figs) = scaling_and_figures(&bin, &base, &an(fit), &an(phi_c_only), &md_dirs)?;
    let report = report_path(&a);
    report::Report {
        mode,
        quick: !a.full,
        runs: &runs,
        run_dirs: &run_dirs,
        main_runs: &main_runs,
        md_dirs: &md_dirs,
        md_pending: &[],
        scaling: &sc_dir,
        located_analyses: &located_analyses,
        analysis: &analysis,
        figures: &figs,
        pending: &[],
        started: t0,
    }
    .write(&report)?;
    Ok(())
}

/// Runs (or resumes) the MD set of the mode under `base/md` with its chi4; returns the run
/// directories.
fn md_part(a: &PaperArgs, bin: &Path, base: &Path) -> Result<Vec<PathBuf>> {
    let t = std::time::Instant::now();
    let mut runs = md_plan(a.full, a.tiny);
    runs.retain(|r| a.selects(&r.name()));
    if a.md_only && a.full {
        let out = root().join(&a.export_dir).join("md");
        let before = runs.len();
        runs.retain(|r| !md::exported(&out, r));
        eprintln!(
            "paper: {} of {before} MD runs exported under {} already, skipped",
            before - runs.len(),
            out.display()
        );
    }
    let dirs = md::run_all(bin, &base.join("md"), &runs, a.jobs)?;
    eprintln!(
        "paper: MD part ({} runs) took {:.0} s",
        runs.len(),
        t.elapsed().as_secs_f64()
    );
    Ok(dirs)
}

/// The runs (directories in `dirs`, parallel to `runs`) of the scaling fits, the main runs
/// and the runs near phi_c at their sizes, and the runs near phi_c at other sizes, which
/// count for phi_c(L) only.
fn fit_and_phi_c_only(
    runs: &[AqsRun],
    dirs: &[PathBuf],
    pending: &[AqsRun],
) -> (Vec<PathBuf>, Vec<PathBuf>) {
    let fitted = |n: usize| runs.iter().any(|r| r.group == Group::Main && r.n == n);
    let (mut fit, mut only) = (group_dirs(runs, dirs, Group::Main), Vec::new());
    for (r, d) in runs.iter().zip(dirs) {
        if r.group == Group::NearPhiC && !plan::held_back(r, pending) {
            if fitted(r.n) { &mut fit } else { &mut only }.push(d.clone());
        }
    }
    (fit, only)
}

/// The directories (in `dirs`, parallel to `runs`) of the runs of group `g`.
fn group_dirs(runs: &[AqsRun], dirs: &[PathBuf], g: Group) -> Vec<PathBuf> {
    runs.iter()
        .zip(dirs)
        .filter(|(r, _)| r.group == g)
        .map(|(_, d)| d.clone())
        .collect()
}

/// `jamflow scaling` of `analyses` (with `phi_c_only` for phi_c(L) only) into
/// `base/scaling` and `jamflow figures` of the same analyses (and the MD runs `md_dirs`) into
/// `base/figures`; returns the two directories.
fn scaling_and_figures(
    bin: &Path,
    base: &Path,
    analyses: &[PathBuf],
    phi_c_only: &[PathBuf],
    md_dirs: &[PathBuf],
) -> Result<(PathBuf, PathBuf)> {
    let only = |c: &mut Command| {
        if !phi_c_only.is_empty() {
            c.arg("--phi-c-only").args(phi_c_only);
        }
    };
    let sc_dir = base.join("scaling");
    let mut c = Command::new(bin);
    c.arg("scaling").args(analyses).arg("--out").arg(&sc_dir);
    only(&mut c);
    pool::command(&mut c, "jamflow scaling")?;
    let figs = base.join("figures");
    let mut c = Command::new(bin);
    c.arg("figures")
        .arg("--analysis")
        .args(analyses)
        .arg("--out")
        .arg(&figs);
    only(&mut c);
    if !md_dirs.is_empty() {
        c.arg("--md").args(md_dirs);
    }
    pool::command(&mut c, "jamflow figures")?;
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
/// (`from/<run name>/analysis.json`, and chi4.json for the scaling set; the MD runs'
/// under `from/md/<run name>`), scaling and figures made under `base`; nothing is run.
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
    let (fit, phi_c_only) = fit_and_phi_c_only(&runs, &run_dirs, &pending);
    // the MD runs' compact results under from/md (as --export writes them)
    let (md_dirs, md_pending): (Vec<PathBuf>, Vec<String>) = {
        let (done, pending): (Vec<_>, Vec<_>) = md_plan(true, a.tiny)
            .into_iter()
            .map(|r| (from.join("md").join(r.name()), r.name()))
            .partition(|(d, _)| d.join("chi4.json").exists());
        (
            done.into_iter().map(|x| x.0).collect(),
            pending.into_iter().map(|x| x.1).collect(),
        )
    };
    let (sc_dir, figs) = scaling_and_figures(bin, base, &fit, &phi_c_only, &md_dirs)?;
    report::Report {
        mode,
        quick: false,
        runs: &runs,
        run_dirs: &run_dirs,
        main_runs: &main_runs,
        md_dirs: &md_dirs,
        md_pending: &md_pending,
        scaling: &sc_dir,
        located_analyses: &runs
            .iter()
            .zip(&run_dirs)
            .filter(|(r, _)| r.locate())
            .map(|(_, d)| d.join("analysis.json"))
            .collect::<Vec<_>>(),
        analysis: from,
        figures: &figs,
        pending: &pending,
        started: t0,
    }
    .write(&report_path(a))
}
