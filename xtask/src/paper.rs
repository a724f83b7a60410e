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

use crate::lammps::root;
use anyhow::{bail, Context, Result};
use jamflow::analysis::distribution::Estimate;
use jamflow::analysis::rundata::RunData;
use jamflow::analysis::scaling::Scaling;
use jamflow::analysis::stats::ks_two_sample;
use jamflow::analysis::steady::{steady_window, Transient};
use jamflow::observables::events::Segmentation;
use std::collections::VecDeque;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;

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
}

/// What a run is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Group {
    /// The scaling set (jammed, outside the intermittent regime).
    Main,
    /// Near phi_c: figure 1's intermittent curve and the jamming-event count.
    NearPhiC,
    /// The strain-step study (same N, phi and strain, three dgamma).
    Convergence,
}

#[derive(Clone, Debug)]
struct RunSpec {
    n: usize,
    phi: f64,
    seed: u64,
    steps: u64,
    dgamma: f64,
    group: Group,
}

impl RunSpec {
    fn name(&self) -> String {
        format!(
            "N{}_phi{}_dg{:e}_steps{}_seed{}",
            self.n, self.phi, self.dgamma, self.steps, self.seed
        )
    }
}

fn plan(full: bool, tiny: bool) -> Vec<RunSpec> {
    let mut v = Vec::new();
    let mut add = |n, phi, steps, dgamma, group| {
        v.push(RunSpec {
            n,
            phi,
            seed: 1,
            steps,
            dgamma,
            group,
        })
    };
    if tiny {
        for phi in [0.86, 0.9] {
            add(64, phi, 500, 2e-4, Group::Main);
        }
        add(64, 0.84, 300, 2e-4, Group::NearPhiC);
        for (dg, steps) in [(1e-4, 600), (2e-4, 300), (4e-4, 150)] {
            add(64, 0.9, steps, dg, Group::Convergence);
        }
    } else if full {
        // strain 1.0 at 5e-5 per run; phi 0.847 for figure 1
        for n in [900, 1600, 2500] {
            for phi in [0.846, 0.848, 0.85, 0.86, 0.9] {
                add(n, phi, 20_000, 5e-5, Group::Main);
            }
            for phi in [0.838, 0.84, 0.842, 0.844] {
                add(n, phi, 20_000, 5e-5, Group::NearPhiC);
            }
        }
        add(900, 0.847, 20_000, 5e-5, Group::Main);
        // the strain-step study: the same strain 0.5 at N = 900, phi = 0.86
        for (dg, steps) in [(2.5e-5, 20_000), (5e-5, 10_000), (1e-4, 5_000)] {
            add(900, 0.86, steps, dg, Group::Convergence);
        }
    } else {
        for phi in [0.846, 0.85, 0.86, 0.9] {
            add(400, phi, 4000, 5e-5, Group::Main);
            add(900, phi, 3000, 5e-5, Group::Main);
        }
        add(400, 0.843, 4000, 5e-5, Group::NearPhiC);
    }
    v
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
fn aqs(bin: &Path, dir: &Path, r: &RunSpec) -> Result<()> {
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
fn run_all(bin: &Path, base: &Path, runs: &[RunSpec], jobs: usize) -> Result<()> {
    let queue = Mutex::new(runs.iter().cloned().collect::<VecDeque<_>>());
    let errors = Mutex::new(Vec::new());
    let t0 = std::time::Instant::now();
    std::thread::scope(|s| {
        for _ in 0..jobs.max(1) {
            s.spawn(|| loop {
                let Some(r) = queue.lock().unwrap().pop_front() else {
                    break;
                };
                let dir = base.join(r.name());
                let t = std::time::Instant::now();
                match aqs(bin, &dir, &r) {
                    Ok(()) => eprintln!(
                        "paper: {} done in {:.0} s (total {:.0} s)",
                        r.name(),
                        t.elapsed().as_secs_f64(),
                        t0.elapsed().as_secs_f64()
                    ),
                    Err(e) => errors.lock().unwrap().push(format!("{e:#}")),
                }
            });
        }
    });
    let e = errors.into_inner().unwrap();
    if !e.is_empty() {
        bail!("{} run(s) failed:\n{}", e.len(), e.join("\n"));
    }
    Ok(())
}

/// The AQS runs of `--full` as sweeps (`jamflow sweep init` + `jamflow sweep run --jobs K`):
/// one workspace per (N, steps, dgamma) under `base`, its grid the phi of those runs (seed 1,
/// snapshots every 10 steps, a dump every 1000, as the named runs of `--quick`). A re-run
/// resumes the pending jobs. Returns each run's job directory, in the order of `runs`.
fn aqs_sweeps(bin: &Path, base: &Path, runs: &[RunSpec], jobs: usize) -> Result<Vec<PathBuf>> {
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
        let name = format!("N{n}_dg{dgamma:e}_steps{steps}");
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

/// One walled MD run of the MD part (figures 9 and 10).
#[derive(Clone, Debug)]
struct MdRun {
    n: usize,
    phi: f64,
    rate: f64,
    /// Total strain gamma_dot t.
    strain: f64,
    /// Wall gap and thickness in d (None: the paper's 52.8 and 4.2).
    walls: Option<(f64, f64)>,
}

/// The default MD timestep t_c / 50 = (pi/2) sqrt(m/k) / 50 at m = k = 1 (README).
const MD_DT: f64 = std::f64::consts::PI / 100.0;

/// Snapshot spacing of MD runs in strain: windows from 2e-3 up (chi4 grid below).
const MD_SNAP_STRAIN: f64 = 1e-3;

impl MdRun {
    fn steps(&self) -> u64 {
        (self.strain / (self.rate * MD_DT)).round() as u64
    }
    fn snapshot_every(&self) -> u64 {
        ((self.snap_strain() / (self.rate * MD_DT)).round() as u64).max(1)
    }
    /// About a tenth of the run, at least 1000 steps, a multiple of the sample interval.
    fn checkpoint_every(&self) -> u64 {
        let k = self.snapshot_every();
        ((self.steps() / 10).max(1000)).div_ceil(k) * k
    }
    fn snap_strain(&self) -> f64 {
        if self.walls.is_some() {
            5e-3
        } else {
            MD_SNAP_STRAIN
        }
    }
    fn name(&self) -> String {
        format!(
            "md_N{}_phi{}_rate{:e}_strain{}",
            self.n, self.phi, self.rate, self.strain
        )
    }
    /// The spec `jamflow md --spec` reads (seed 1; samples every ~strain 1e-3).
    fn spec(&self) -> String {
        let mut s = format!(
            "[system]\nn = {}\nphi = {}\nseed = 1\n[md]\nboundary = \"walls\"\nstrain_rate = {}\nsteps = {}\n\
             [output]\nsample_every = {}\nsnapshot_every = {}\ncheckpoint_every = {}\n",
            self.n,
            self.phi,
            self.rate,
            self.steps(),
            self.snapshot_every(),
            self.snapshot_every(),
            self.checkpoint_every()
        );
        if let Some((gap, th)) = self.walls {
            let _ = write!(s, "[walls]\ngap = {gap}\nthickness = {th}\n");
        }
        s
    }
}

/// The MD set. Sizing, measured on the loaded 2-core machine: a walled step at N = 400
/// (phi = 0.9, L_x ~ 10) costs ~35 us, so `--quick` (four runs, 455k steps) costs about 20 s
/// of MD plus chi4, well under its 4 min budget.
fn md_plan(full: bool, tiny: bool) -> Vec<MdRun> {
    let run = |n, phi, rate, strain| MdRun {
        n,
        phi,
        rate,
        strain,
        walls: None,
    };
    if tiny {
        let t = |phi, rate| MdRun {
            walls: Some((10.0, 2.0)),
            ..run(64, phi, rate, 0.5)
        };
        vec![t(0.9, 1e-2), t(0.9, 3e-3), t(0.85, 1e-2)]
    } else if full {
        let mut v = Vec::new();
        for n in [400, 900, 1600] {
            for rate in [1e-2, 3e-3, 1e-3, 3e-4, 1e-4, 3e-5, 1e-5] {
                // strain 1 (0.5 below 1e-4: 1.6M steps at 1e-5 already)
                v.push(run(n, 0.9, rate, if rate < 1e-4 { 0.5 } else { 1.0 }));
            }
        }
        for phi in [0.85, 0.87, 0.95, 1.0] {
            v.push(run(900, phi, 1e-4, 1.0));
        }
        v
    } else {
        // 1e-4 too: a step costs ~35 us at N = 400, so a third rate for the saturation
        // question adds ~12 s
        vec![
            run(400, 0.9, 1e-2, 3.0),
            run(400, 0.9, 1e-3, 2.0),
            run(400, 0.9, 1e-4, 1.0),
            run(400, 0.85, 1e-3, 2.0),
        ]
    }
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
    let queue = Mutex::new(runs.iter().cloned().collect::<VecDeque<_>>());
    let errors = Mutex::new(Vec::new());
    let t0 = std::time::Instant::now();
    std::thread::scope(|s| {
        for _ in 0..jobs.max(1) {
            s.spawn(|| loop {
                let Some(r) = queue.lock().unwrap().pop_front() else {
                    break;
                };
                let dir = base.join(r.name());
                let t = std::time::Instant::now();
                let res = md_one(bin, &dir, &r).and_then(|()| {
                    let transient = (0.2 * r.strain).min(0.2);
                    run_cmd(
                        Command::new(bin)
                            .arg("chi4")
                            .arg(&dir)
                            .args(["--source", "snapshots"])
                            .args(["--transient", &transient.to_string()])
                            .args(["--gamma-min", &(2.0 * r.snap_strain()).to_string()])
                            .args(["--gamma-max", &((r.strain - transient) / 3.0).to_string()])
                            .args(["--ngamma", "20"]),
                        &format!("jamflow chi4 {}", dir.display()),
                    )
                });
                match res {
                    Ok(()) => eprintln!(
                        "paper: {} done in {:.0} s (MD total {:.0} s)",
                        r.name(),
                        t.elapsed().as_secs_f64(),
                        t0.elapsed().as_secs_f64()
                    ),
                    Err(e) => errors.lock().unwrap().push(format!("{e:#}")),
                }
            });
        }
    });
    let e = errors.into_inner().unwrap();
    if !e.is_empty() {
        bail!("{} MD run(s) failed:\n{}", e.len(), e.join("\n"));
    }
    Ok(runs.iter().map(|r| base.join(r.name())).collect())
}

/// The report's MD section: chi_m per (N, phi, rate) and whether chi_m grows as the rate
/// falls and levels off (the paper: it grows towards the quasistatic value).
fn md_section(md_dirs: &[PathBuf], aqs_runs: &[PathBuf]) -> Result<String> {
    use jamflow::figures::md::{load_md, A_MD};
    let pts = load_md(md_dirs)?;
    let mut t = format!(
        "\n## MD (figures 9 and 10)\n\nWalled dissipative MD, chi4 from snapshots every \
         strain {MD_SNAP_STRAIN:e} (the tiny mode: 5e-3), chi_m = max over gamma of chi4(gamma, a = {A_MD}).\n\n\
         | N | phi | strain rate | gamma_m | chi_m |\n| --- | --- | --- | --- | --- |\n"
    );
    for p in &pts {
        let (g, c) = p.chi_m().unwrap_or((f64::NAN, f64::NAN));
        let _ = writeln!(
            t,
            "| {} | {} | {:e} | {g:.3e} | {c:.3} |",
            p.n, p.phi, p.rate
        );
    }
    // the AQS chi_m of the same N and phi: the quasistatic limit
    let aqs_chi = |n: usize, phi: f64| -> Option<f64> {
        aqs_runs.iter().find_map(|d| {
            let spec = jamflow::run::spec::AqsSpec::read(&d.join("run.toml")).ok()?;
            let r = jamflow::run::chi4::read(&d.join("chi4.json")).ok()?;
            (r.sums.n == n && spec.system.phi == phi)
                .then(|| r.chi_m_at_a(A_MD).map(|c| c.1))
                .flatten()
        })
    };
    let mut scans: Vec<(usize, f64)> = Vec::new();
    for p in &pts {
        if !scans.contains(&(p.n, p.phi)) {
            scans.push((p.n, p.phi));
        }
    }
    t.push('\n');
    for (n, phi) in scans {
        // highest rate first
        let mut s: Vec<(f64, f64)> = pts
            .iter()
            .filter(|p| p.n == n && p.phi == phi)
            .filter_map(|p| p.chi_m().map(|c| (p.rate, c.1)))
            .collect();
        if s.len() < 2 {
            continue;
        }
        s.sort_by(|a, b| b.0.total_cmp(&a.0));
        let grows = s.windows(2).all(|w| w[1].1 >= w[0].1);
        let net = s[s.len() - 1].1 > s[0].1;
        let growth = if grows {
            "grows monotonically as the rate falls"
        } else if net {
            "grows overall as the rate falls (not monotonically)"
        } else {
            "does not grow as the rate falls"
        };
        let sat = if s.len() < 3 {
            "saturation cannot be judged from two rates".to_string()
        } else {
            let (a, b) = (s[s.len() - 2].1, s[s.len() - 1].1);
            let rel = (b - a).abs() / a.abs().max(1e-300);
            if rel < 0.25 {
                format!(
                    "it levels off at the lowest rates (last step {:.0}%)",
                    100.0 * rel
                )
            } else {
                format!("no plateau yet (last step {:.0}%)", 100.0 * rel)
            }
        };
        let q = match aqs_chi(n, phi) {
            Some(c) => format!("; AQS chi_m at this N and phi = {c:.3}"),
            None => String::new(),
        };
        let _ = writeln!(
            t,
            "- N = {n}, phi = {phi}: chi_m {growth} ({} rates, {:e} to {:e}); {sat}{q}.",
            s.len(),
            s[0].0,
            s[s.len() - 1].0
        );
    }
    Ok(t)
}

fn est(e: Option<Estimate>) -> String {
    match e {
        Some(e) if e.value.is_finite() => {
            if e.stderr.is_finite() {
                format!("{:.3} ± {:.3}", e.value, e.stderr)
            } else {
                format!("{:.3} (no error)", e.value)
            }
        }
        _ => "n/a".into(),
    }
}

/// xi / L = sqrt(h_max) / L of each main run's chi4.json, as "min-max (N = .., phi = ..)".
fn xi_over_l(runs: &[PathBuf]) -> Result<String> {
    let mut best: Option<(f64, String)> = None;
    let mut all = Vec::new();
    for d in runs {
        let r = jamflow::run::chi4::read(&d.join("chi4.json"))?;
        if let Some(x) = r
            .peak
            .as_ref()
            .and_then(|p| p.xi_over_l)
            .filter(|x| x.is_finite())
        {
            all.push(x);
            let name = d.file_name().unwrap().to_string_lossy().into_owned();
            if best.as_ref().is_none_or(|b| x > b.0) {
                best = Some((x, name));
            }
        }
    }
    Ok(match best {
        None => "not estimated (no chi4 peak)".into(),
        Some((x, name)) => {
            let lo = all.iter().copied().fold(f64::INFINITY, f64::min);
            format!(
                "{lo:.2} to {x:.2} over {} runs (largest: {name})",
                all.len()
            )
        }
    })
}

fn table(s: &Scaling, quick: bool, conv: &str, xi: &str) -> String {
    let q = |why: &str| {
        if quick {
            format!(" — quick: {why}")
        } else {
            String::new()
        }
    };
    let dphi_note = if s.phi_c_used.1 == "paper" {
        " (δφ from the paper's φc)"
    } else {
        ""
    };
    let exp = |f: Option<jamflow::analysis::fit::PowerLawFit>| est(f.map(|f| f.exponent));
    let mut drop_exps: Vec<String> = s
        .mean_drop_vs_p
        .iter()
        .map(|(n, f)| format!("N={n}: {}", est(Some(f.exponent))))
        .collect();
    if drop_exps.is_empty() {
        drop_exps.push("n/a".into());
    }
    let z0 = s.z_vs_sqrt_p.map(|f| f.intercept);
    let rows = [
        (
            "p ∝ δφ^x".to_string(),
            "1.1".to_string(),
            format!("{}{dphi_note}", exp(s.pressure_vs_dphi)),
            q("δφ needs φc, which needs runs near φc"),
        ),
        (
            "g_avg ∝ p^x".into(),
            "0.5".into(),
            exp(s.g_vs_p),
            String::new(),
        ),
        (
            "Δg = c p^β N^-1/2, β".into(),
            "0.25".into(),
            exp(s.delta_g_vs_p),
            q("two sizes and short runs: widths are rough"),
        ),
        (
            "Δz = c p^β N^-1/2, β".into(),
            "-0.35".into(),
            exp(s.delta_z_vs_p),
            q("two sizes and short runs: widths are rough"),
        ),
        (
            "σy ∝ p^x".into(),
            "0.95".into(),
            exp(s.yield_vs_p),
            String::new(),
        ),
        (
            "Δσ_avg ∝ p^x (per N)".into(),
            "0.8–0.9".into(),
            drop_exps.join("; "),
            String::new(),
        ),
        (
            "σy / p".into(),
            "≈ 0.1".into(),
            est(s.yield_over_p),
            String::new(),
        ),
        (
            "σL / Δσ_avg".into(),
            "≈ 5".into(),
            est(s.sigma_l_over_mean_drop),
            q("tens of events per run: large errors"),
        ),
        (
            "z0 (z = z0 + A p^1/2, rattlers counted)".into(),
            "< 4 (fitted, not stated)".into(),
            est(z0),
            String::new(),
        ),
        (
            "ξ / L (χ4)".into(),
            "≈ 0.3".into(),
            xi.into(),
            q("windows start at 10 steps (snapshots every 10 steps)"),
        ),
        (
            "φc".into(),
            "0.8433".into(),
            est(s.phi_c),
            q("cannot estimate: needs runs in the intermittent regime at several sizes"),
        ),
    ];
    let mut t = String::from("| quantity | paper | jamflow | note |\n| --- | --- | --- | --- |\n");
    for (a, b, c, d) in rows {
        let _ = writeln!(t, "| {a} | {b} | {c} | {d} |");
    }
    t.push_str(conv);
    t
}

/// The strain-step study: dsigma_avg, dgamma_avg and the KS test of P(dsigma) against the
/// dgamma = 5e-5 run.
fn convergence(run_dirs: &[PathBuf], runs: &[RunSpec]) -> Result<String> {
    let (conv, conv_dirs): (Vec<&RunSpec>, Vec<&PathBuf>) = runs
        .iter()
        .zip(run_dirs)
        .filter(|(r, _)| r.group == Group::Convergence)
        .unzip();
    if conv.is_empty() {
        return Ok("\nStrain-step study: not part of `--quick` (it runs in `--full`).\n".into());
    }
    let mut rows = Vec::new();
    for (r, dir) in conv.iter().zip(&conv_dirs) {
        let d = RunData::read(dir)?;
        let w = steady_window(&d.strain, &d.stress, Transient::Auto);
        let seg = Segmentation::new(&d.stress, &d.energy, d.stress_drop_tol);
        let drops = seg.stress_drops(&d.stress, w.first + 1);
        let br = seg.branch_lengths(&d.strain, w.first + 1);
        rows.push((r.dgamma, drops, br));
    }
    let reference = rows
        .iter()
        .find(|r| (r.0 - 5e-5).abs() < 1e-12)
        .or(rows.get(rows.len() / 2))
        .map(|r| r.1.clone())
        .unwrap_or_default();
    let mut t = format!(
        "\nStrain-step study (N = {}, phi = {}, the same strain; KS p-value of P(dsigma) \
         against dgamma = 5e-5, or the middle step):\n\n| dgamma | events | dsigma_avg | \
         dgamma_avg | KS p of P(dsigma) |\n| --- | --- | --- | --- | --- |\n",
        conv[0].n, conv[0].phi
    );
    for (dg, drops, br) in rows {
        let m = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
        let ks = if reference.is_empty() || drops.is_empty() {
            f64::NAN
        } else {
            ks_two_sample(&drops, &reference).1
        };
        let _ = writeln!(
            t,
            "| {dg:e} | {} | {:.3e} | {:.3e} | {ks:.3} |",
            drops.len(),
            m(&drops),
            m(&br)
        );
    }
    Ok(t)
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
    let dirs = |g: Group| -> Vec<PathBuf> {
        runs.iter()
            .zip(&run_dirs)
            .filter(|(r, _)| r.group == g)
            .map(|(_, d)| d.clone())
            .collect()
    };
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
    // chi4 from each main run's snapshots (one chi4.json per run, read by `figures`)
    let main_runs = dirs(Group::Main);
    run_cmd(
        Command::new(&bin).arg("chi4").args(&main_runs),
        "jamflow chi4",
    )?;
    let xi = xi_over_l(&main_runs)?;
    let an_dirs: Vec<PathBuf> = scaled
        .iter()
        .map(|d| analysis.join(d.file_name().unwrap()))
        .collect();
    let sc_dir = base.join("scaling");
    run_cmd(
        Command::new(&bin)
            .arg("scaling")
            .args(&an_dirs)
            .arg("--out")
            .arg(&sc_dir),
        "jamflow scaling",
    )?;
    let figs = base.join("figures");
    run_cmd(
        Command::new(&bin)
            .arg("figures")
            .arg("--analysis")
            .arg(&analysis)
            .arg("--out")
            .arg(&figs)
            .arg("--md")
            .args(&md_dirs),
        "jamflow figures",
    )?;
    let s: Scaling = serde_json::from_str(&std::fs::read_to_string(sc_dir.join("scaling.json"))?)?;
    // the report, with its figures copied beside it
    let report = if a.report.is_absolute() {
        a.report.clone()
    } else {
        root().join(&a.report)
    };
    let rdir = report.parent().unwrap_or(Path::new(".")).to_path_buf();
    std::fs::create_dir_all(rdir.join("figures"))?;
    let mut figure_md = String::new();
    let mut names: Vec<String> = std::fs::read_dir(&figs)?
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".png") || n.ends_with(".svg"))
        .collect();
    names.sort();
    for n in &names {
        if figs != rdir.join("figures") {
            std::fs::copy(figs.join(n), rdir.join("figures").join(n))?;
        }
        if n.ends_with(".png") {
            let _ = writeln!(figure_md, "![{n}](figures/{n})\n");
        }
    }
    let conv = convergence(&run_dirs, &runs)?;
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# jamflow: the paper's quasistatic results\n\nMade by `cargo xtask paper {mode}` \
         (jamflow {}), {} runs; this invocation took {:.0} s (runs finished by an earlier \
         invocation are only resumed, so a re-run is quick). Paper: Heussinger, Chaudhuri & \
         Barrat, Soft Matter 2010, section \"Quasistatic simulations\".\n",
        env!("CARGO_PKG_VERSION"),
        runs.len(),
        t0.elapsed().as_secs_f64()
    );
    let _ = writeln!(
        md,
        "## Runs\n\n| N | phi | dgamma | steps | group |\n| --- | --- | --- | --- | --- |"
    );
    for r in &runs {
        let _ = writeln!(
            md,
            "| {} | {} | {:e} | {} | {:?} |",
            r.n, r.phi, r.dgamma, r.steps, r.group
        );
    }
    let _ = writeln!(
        md,
        "\n## The paper's numbers beside jamflow's\n\nErrors are one standard error (blocked \
         means; fit errors scaled by sqrt(chi2_red) when it exceeds 1).\n\n{}",
        table(&s, !a.full, &conv, &xi)
    );
    if !s.notes.is_empty() {
        let _ = writeln!(md, "\nWhat these runs cannot support:\n");
        for n in &s.notes {
            let _ = writeln!(md, "- {n}");
        }
    }
    md.push_str(&md_section(&md_dirs, &main_runs)?);
    let _ = writeln!(md, "\n## Figures\n\n{figure_md}");
    jamflow::io::write_atomic(&report, md.as_bytes())?;
    eprintln!(
        "paper {mode}: {} in {:.0} s",
        report.display(),
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}
