//! `cargo xtask validate`: jamflow against LAMMPS on the same inputs, tier by tier.
//!
//! Every row states its tolerance; the reasons are in the README's validation section and
//! in each tier's file:
//!
//! | tier | file | checks |
//! | --- | --- | --- |
//! | T0 | [`sabotage`] | the check can fail: T1 against deliberately wrong engines |
//! | T1 | [`energy_forces`] | one evaluation: energy, stresses, forces |
//! | T2 | [`minimize`] | minimization from a perturbed minimum (cg, fire, fast path) |
//! | T3 | [`aqs_stress`] | deterministic AQS stress-strain up to the first plastic event |
//! | T4 | [`statistics`] | steady-state AQS statistics (committed LAMMPS reference) |
//! | T5 | [`rattlers`] | the rattler set of minima |
//! | T6 | [`md_trajectory`] | 1000 walled MD steps from the same state |
//! | T7 | [`flow_curve`] | the walled MD flow curve at three strain rates, and its self-check |
//! | T8 | [`born`] | the Born shear modulus against `compute born/matrix` |
//! | TH | [`hertzian`] | the Hertzian potential against `pair_style lepton`: energy, stresses, forces |
//! | TR | [`round_trip`] | run files read back by OVITO, ASE, pandas, numpy and signac |

mod aqs_stress;
mod born;
mod energy_forces;
pub mod flow_curve;
mod hertzian;
mod md_trajectory;
mod minimize;
mod rattlers;
mod report;
mod round_trip;
mod sabotage;
pub mod statistics;
pub mod walled_md;

pub use report::{Check, Row};
pub use sabotage::Sabotage;

use crate::lammps_env::{driver, path_arg as s, python, root};
use anyhow::Result;
use jamflow::io::lammps::read_data;
use jamflow::neighbor::NeighborParams;
use jamflow::potential::Harmonic;
use jamflow::state::State;
use jamflow::system::System;
use std::path::{Path, PathBuf};

/// Options of `cargo xtask validate`.
#[derive(clap::Args)]
pub struct ValidateArgs {
    /// T1-T3, T5 and a small fresh T4 (CI; at most 10 minutes).
    #[arg(long)]
    pub quick: bool,
    /// Only these tiers (e.g. --tiers t1,t3).
    #[arg(long, value_delimiter = ',')]
    pub tiers: Vec<String>,
    /// Run against a deliberately wrong engine (the check must then FAIL).
    #[arg(long, value_enum)]
    pub sabotage: Option<Sabotage>,
    /// Where the table goes (markdown and JSON).
    #[arg(long, default_value = "target/validate")]
    pub out: PathBuf,
}

/// The tiers, a closed set.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Tier {
    T0,
    T1,
    T2,
    T3,
    T4,
    T5,
    T6,
    T7,
    T8,
    TH,
    TR,
}

impl Tier {
    /// The order they run in: the exact one-shot comparisons first, then the self-check, then
    /// the statistical and MD tiers.
    const ORDER: [Tier; 11] = [
        Tier::T1,
        Tier::T2,
        Tier::T3,
        Tier::T5,
        Tier::T8,
        Tier::TH,
        Tier::TR,
        Tier::T0,
        Tier::T4,
        Tier::T6,
        Tier::T7,
    ];

    /// The name `--tiers` takes.
    fn name(self) -> &'static str {
        match self {
            Tier::T0 => "t0",
            Tier::T1 => "t1",
            Tier::T2 => "t2",
            Tier::T3 => "t3",
            Tier::T4 => "t4",
            Tier::T5 => "t5",
            Tier::T6 => "t6",
            Tier::T7 => "t7",
            Tier::T8 => "t8",
            Tier::TH => "th",
            Tier::TR => "tr",
        }
    }

    /// The name in the progress lines.
    fn label(self) -> &'static str {
        match self {
            Tier::T0 => "T0 self-check",
            Tier::T1 => "T1",
            Tier::T2 => "T2",
            Tier::T3 => "T3",
            Tier::T4 => "T4",
            Tier::T5 => "T5",
            Tier::T6 => "T6",
            Tier::T7 => "T7",
            Tier::T8 => "T8",
            Tier::TH => "TH",
            Tier::TR => "TR round trips",
        }
    }

    fn run(self, cx: &mut Ctx, quick: bool) -> Result<()> {
        match self {
            Tier::T0 => sabotage::run(cx),
            Tier::T1 => energy_forces::run(cx, quick),
            Tier::T2 => minimize::run(cx, quick),
            Tier::T3 => aqs_stress::run(cx, quick),
            Tier::T4 => statistics::run(cx, quick),
            Tier::T5 => rattlers::run(cx, quick),
            Tier::T6 => md_trajectory::run(cx),
            Tier::T7 => flow_curve::run(cx, quick),
            Tier::T8 => born::run(cx, quick),
            Tier::TH => hertzian::run(cx, quick),
            Tier::TR => round_trip::run(cx),
        }
    }
}

/// What every tier works with: the LAMMPS python, a work directory, the sabotage (if any)
/// applied to jamflow's side, and the table so far.
pub struct Ctx {
    py: PathBuf,
    work: PathBuf,
    sabotage: Option<Sabotage>,
    rows: Vec<Row>,
}

impl Ctx {
    /// The potential, with the spring-constant sabotage applied.
    fn k(&self) -> Harmonic {
        Harmonic {
            k: if self.sabotage == Some(Sabotage::K) {
                1.0 + 1e-6
            } else {
                1.0
            },
        }
    }

    /// jamflow's view of a data file, with the tilt-sign sabotage applied.
    fn read(&self, path: &Path) -> Result<State> {
        let mut s = read_data(path)?;
        if self.sabotage == Some(Sabotage::TiltSign) {
            s.cell.tilt = -s.cell.tilt;
        }
        Ok(s)
    }

    /// LAMMPS pxy of a jamflow shear stress, with the pxy-sign sabotage applied.
    fn pxy(&self, sigma: f64) -> f64 {
        let p = jamflow::io::lammps::pxy_from_shear_stress(sigma);
        if self.sabotage == Some(Sabotage::PxySign) {
            -p
        } else {
            p
        }
    }

    fn system(&self, s: State) -> System<Harmonic> {
        System::new(s, self.k(), NeighborParams::default())
    }

    /// Adds a checked row.
    fn check(&mut self, c: Check<'_>) {
        self.rows.push(c.into());
    }

    /// Adds an informational row (no tolerance).
    fn info(&mut self, tier: &str, case: &str, quantity: &str, j: f64, l: f64) {
        self.check(Check {
            tier,
            case,
            quantity,
            jamflow: j,
            lammps: l,
            difference: (j - l).abs(),
            tolerance: f64::NAN,
        });
    }

    fn file(&self, name: &str) -> PathBuf {
        self.work.join(name)
    }

    fn lmp(&self, sub: &str, args: &[&str]) -> Result<()> {
        driver(&self.py, sub, args)
    }
}

/// |a - b| / |b|.
fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

/// Runs the selected tiers, prints and writes the table; errors if any row fails.
pub fn run(a: ValidateArgs) -> Result<()> {
    let py = python()?;
    let work = root().join(&a.out).join("work");
    std::fs::create_dir_all(&work)?;
    let mut cx = Ctx {
        py,
        work,
        sabotage: a.sabotage,
        rows: Vec::new(),
    };
    let want =
        |t: Tier| a.tiers.is_empty() || a.tiers.iter().any(|x| x.eq_ignore_ascii_case(t.name()));
    let t0 = std::time::Instant::now();
    for tier in Tier::ORDER.into_iter().filter(|&t| want(t)) {
        tier.run(&mut cx, a.quick)?;
        eprintln!(
            "xtask validate: {} done at {:.0} s",
            tier.label(),
            t0.elapsed().as_secs_f64()
        );
    }
    report::write(
        &cx.rows,
        &root().join(&a.out),
        t0.elapsed().as_secs_f64(),
        a.sabotage,
    )
}
