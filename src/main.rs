//! The `jamflow` command line: argument parsing only; the work is in the library.

use anyhow::Context;
use clap::{Args, Parser, Subcommand};
use jamflow::io::fmt_f64;
use jamflow::io::spec::AqsSpec;
use jamflow::minimize::MinimizerKind;
use std::path::PathBuf;
use std::process::ExitCode;

/// Shear flow of soft frictionless discs near jamming (Heussinger, Chaudhuri & Barrat 2010).
///
/// Units: length d (small-disc diameter), energy k d^2, stress k.
#[derive(Parser)]
#[command(version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Random discs at phi, minimized to an inherent state, written as a LAMMPS data file.
    Prepare(PrepareArgs),
    /// Athermal quasistatic shear: affine strain steps, each followed by a minimization.
    Aqs(AqsArgs),
    /// Energy, stress and contacts of one configuration, without minimizing (LAMMPS `run 0`).
    Eval(EvalArgs),
    /// The paper's quasistatic observables of AQS runs: analysis.json + histogram tables.
    Analyze(AnalyzeArgs),
    /// Scaling laws, collapses and phi_c across analyzed runs: scaling.json + tables.
    Scaling(ScalingArgs),
    /// The paper's figures 1-6 (PNG and SVG) from analyzed runs.
    Figures(FiguresArgs),
}

#[derive(Args)]
#[command(allow_negative_numbers = true)]
struct PrepareArgs {
    /// Number of discs (even; half small, half large).
    #[arg(long, default_value_t = 900)]
    n: usize,
    /// Packing fraction.
    #[arg(long, allow_hyphen_values = true, default_value_t = 0.86)]
    phi: f64,
    /// Seed of the position stream.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Minimizer for the quench.
    #[arg(long, value_enum, default_value_t = MinimizerKind::Cg)]
    minimizer: MinimizerKind,
    /// Force tolerance |F|_2 of the quench.
    #[arg(long, allow_hyphen_values = true, default_value_t = 1e-12)]
    ftol: f64,
    /// Output data file.
    #[arg(long)]
    out: PathBuf,
}

#[derive(Args)]
#[command(allow_negative_numbers = true)]
struct AqsArgs {
    /// Run spec (TOML); flags below override it.
    #[arg(long)]
    spec: Option<PathBuf>,
    /// Continue the killed or finished run in this directory (takes no other flags).
    #[arg(long, conflicts_with_all = ["spec", "config", "out", "n", "phi", "seed", "steps", "dgamma", "ftol", "minimizer", "checkpoint_every", "dump_every", "snapshot_every", "force"])]
    resume: Option<PathBuf>,
    /// Start from this LAMMPS data file instead of a random quench.
    #[arg(long, conflicts_with_all = ["n", "phi", "seed"])]
    config: Option<PathBuf>,
    /// Number of discs.
    #[arg(long)]
    n: Option<usize>,
    /// Packing fraction.
    #[arg(long, allow_hyphen_values = true)]
    phi: Option<f64>,
    /// Seed.
    #[arg(long)]
    seed: Option<u64>,
    /// Strain steps.
    #[arg(long)]
    steps: Option<u64>,
    /// Strain step.
    #[arg(long, allow_hyphen_values = true)]
    dgamma: Option<f64>,
    /// Force tolerance |F|_2.
    #[arg(long, allow_hyphen_values = true)]
    ftol: Option<f64>,
    /// Minimizer.
    #[arg(long, value_enum)]
    minimizer: Option<MinimizerKind>,
    /// Steps between checkpoints.
    #[arg(long)]
    checkpoint_every: Option<u64>,
    /// Steps between LAMMPS dump frames.
    #[arg(long)]
    dump_every: Option<u64>,
    /// Steps between position snapshots.
    #[arg(long)]
    snapshot_every: Option<u64>,
    /// Run directory (default runs/aqs_N<n>_phi<phi>_seed<seed>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Overwrite an existing run directory.
    #[arg(long)]
    force: bool,
    /// No progress output.
    #[arg(long)]
    quiet: bool,
}

#[derive(Args)]
struct EvalArgs {
    /// LAMMPS data file.
    data: PathBuf,
    /// Print one flat JSON object (default: aligned text).
    #[arg(long)]
    json: bool,
    /// Also write per-disc forces (id fx fy) to this file.
    #[arg(long)]
    forces: Option<PathBuf>,
    /// Also write the rattler ids, one per line, to this file.
    #[arg(long)]
    rattlers: Option<PathBuf>,
}

#[derive(Args)]
#[command(allow_negative_numbers = true)]
struct AnalyzeArgs {
    /// AQS run directories.
    #[arg(required = true)]
    runs: Vec<PathBuf>,
    /// Write into DIR/<run name>/ instead of into each run directory.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Strain to discard as transient (default: automatic, the first minimum whose stress
    /// reaches the mean of the run's second half).
    #[arg(long, allow_hyphen_values = true)]
    transient: Option<f64>,
    /// Bins per histogram.
    #[arg(long, default_value_t = 30)]
    bins: usize,
    /// Lower cut-off of the stress-drop fit, in k (default: minimum KS distance).
    #[arg(long, allow_hyphen_values = true)]
    fit_xmin: Option<f64>,
    /// Pressure (k) at or below which a minimum counts as freely flowing.
    #[arg(long, allow_hyphen_values = true, default_value_t = 1e-7)]
    zero_pressure: f64,
}

#[derive(Args)]
struct ScalingArgs {
    /// Analyzed run directories (each with an analysis.json; see `jamflow analyze`).
    #[arg(required = true)]
    runs: Vec<PathBuf>,
    /// Output directory for scaling.json and the collapse tables.
    #[arg(long, default_value = "scaling")]
    out: PathBuf,
}

#[derive(Args)]
struct FiguresArgs {
    /// Analyzed run directories, or directories holding them one level below.
    #[arg(long, num_args = 1.., default_value = ".")]
    analysis: Vec<PathBuf>,
    /// Output directory.
    #[arg(long)]
    out: PathBuf,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Prepare(a) => prepare(a),
        Command::Aqs(a) => aqs(a),
        Command::Eval(a) => eval(a),
        Command::Analyze(a) => analyze(a),
        Command::Scaling(a) => scaling(a),
        Command::Figures(a) => figures(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            let input = e
                .downcast_ref::<jamflow::Error>()
                .is_some_and(jamflow::Error::is_input_error);
            ExitCode::from(if input { 2 } else { 1 })
        }
    }
}

fn prepare(a: PrepareArgs) -> anyhow::Result<()> {
    let params = jamflow::minimize::MinimizeParams {
        minimizer: a.minimizer,
        ftol: a.ftol,
        ..Default::default()
    };
    let (state, out) = jamflow::protocol::prepare::prepare(a.n, a.phi, a.seed, params)?;
    jamflow::io::lammps::write_data(&a.out, &state)?;
    eprintln!(
        "wrote {}: N={} phi={} |F|={:.3e} after {} iterations ({} force evaluations)",
        a.out.display(),
        a.n,
        a.phi,
        out.residual,
        out.iterations,
        out.force_evals
    );
    Ok(())
}

fn aqs(a: AqsArgs) -> anyhow::Result<()> {
    if let Some(dir) = a.resume {
        let s = jamflow::protocol::aqs::resume(&dir, a.quiet)?;
        return report(&dir, &s);
    }
    let mut spec = match &a.spec {
        Some(p) => AqsSpec::read(p)?,
        None => AqsSpec::default(),
    };
    if let Some(c) = a.config {
        spec.config = Some(c);
    }
    // run.toml must work from any directory: record the data file's absolute path
    if let Some(c) = &spec.config {
        if let Ok(abs) = std::path::absolute(c) {
            spec.config = Some(abs);
        }
    }
    let sys = &mut spec.system;
    a.n.inspect(|&v| sys.n = v);
    a.phi.inspect(|&v| sys.phi = v);
    a.seed.inspect(|&v| sys.seed = v);
    a.steps.inspect(|&v| spec.aqs.steps = v);
    a.dgamma.inspect(|&v| spec.aqs.dgamma = v);
    a.ftol.inspect(|&v| spec.minimize.ftol = v);
    a.minimizer.inspect(|&v| spec.minimize.minimizer = v);
    a.checkpoint_every
        .inspect(|&v| spec.output.checkpoint_every = v);
    a.dump_every.inspect(|&v| spec.output.dump_every = v);
    a.snapshot_every
        .inspect(|&v| spec.output.snapshot_every = v);
    let dir = a.out.unwrap_or_else(|| {
        let name = match &spec.config {
            Some(c) => format!(
                "aqs_{}",
                c.file_stem().unwrap_or_default().to_string_lossy()
            ),
            None => format!(
                "aqs_N{}_phi{}_seed{}",
                spec.system.n, spec.system.phi, spec.system.seed
            ),
        };
        PathBuf::from("runs").join(name)
    });
    let s = jamflow::protocol::aqs::run(&spec, &dir, a.force, a.quiet)?;
    report(&dir, &s)
}

fn report(dir: &std::path::Path, s: &jamflow::protocol::aqs::Summary) -> anyhow::Result<()> {
    eprintln!(
        "{}: {} steps, {:.1} s, {:.1} ms/step, {} force evaluations, {} unconverged",
        dir.display(),
        s.steps,
        s.seconds,
        1e3 * s.seconds / (s.steps.max(1) as f64),
        s.force_evals,
        s.unconverged
    );
    Ok(())
}

fn eval(a: EvalArgs) -> anyhow::Result<()> {
    let state = jamflow::io::lammps::read_data(&a.data)?;
    let r = jamflow::protocol::evaluate_state(state);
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

fn analyze(a: AnalyzeArgs) -> anyhow::Result<()> {
    use jamflow::analysis::steady::Transient;
    use jamflow::analysis::summary::{analyze_run, AnalysisParams};
    let params = AnalysisParams {
        transient: a.transient.map_or(Transient::Auto, Transient::Strain),
        bins: a.bins,
        fit_x_min: a.fit_xmin,
        zero_pressure: a.zero_pressure,
    };
    params.validate()?;
    for run in &a.runs {
        let out = a.out.as_ref().map(|o| {
            o.join(
                run.canonicalize()
                    .unwrap_or_else(|_| run.clone())
                    .file_name()
                    .unwrap_or_default(),
            )
        });
        let r = analyze_run(run, out.as_deref(), &params)?;
        eprintln!(
            "{}: N={} phi={} {} events, <sigma> {:.4e}, <p> {:.4e}, g_avg {:.4e}, dsigma_avg {:.3e}, dgamma_avg {:.3e} -> {}",
            run.display(),
            r.run.n,
            r.run.phi,
            r.run.events,
            r.stress.mean.value,
            r.pressure.mean.value,
            r.g.mean.value,
            r.plasticity.stress_drop.mean.value,
            r.plasticity.branch_length.mean.value,
            out.as_deref().unwrap_or(run).join("analysis.json").display()
        );
        for w in &r.warnings {
            eprintln!("  warning: {w}");
        }
    }
    Ok(())
}

fn scaling(a: ScalingArgs) -> anyhow::Result<()> {
    use jamflow::analysis::scaling;
    let analyses = scaling::read_analyses(&a.runs)?;
    let s = scaling::scaling(scaling::state_points(&analyses));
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

fn figures(a: FiguresArgs) -> anyhow::Result<()> {
    let d = jamflow::figures::load(&a.analysis)?;
    let files = jamflow::figures::draw_all(&d, &a.out)?;
    eprintln!(
        "{} runs -> {} files in {}",
        d.runs.len(),
        files.len(),
        a.out.display()
    );
    Ok(())
}
