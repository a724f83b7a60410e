//! The LAMMPS bridge of the run layer: a jamflow AQS spec exported as a LAMMPS job directory
//! (`jamflow export-lammps`), and the job's output imported back as a jamflow run directory.

use super::columns::{EVENTS, OBSERVABLES};
use super::layout::{self, lammps_job};
use super::spec::AqsSpec;
use super::table::Table;
use crate::error::{Error, Result};
use crate::hessian::Response;
use crate::io::lammps::{pxy_from_shear_stress, read_data, write_data};
use crate::io::write_atomic;
use crate::observables::events::EventRule;
use crate::potential::PotentialSpec;
use crate::protocol::aqs::{Event, Sample};
use crate::protocol::prepare::random_state;
use std::path::Path;

/// The decks an exported LAMMPS job runs (copies of `lammps-inputs/`).
const EXPORT_DECKS: [&str; 5] = [
    include_str!("../../lammps-inputs/aqs.in"),
    include_str!("../../lammps-inputs/aqsrow.in"),
    include_str!("../../lammps-inputs/common.in"),
    include_str!("../../lammps-inputs/hertzian.in"),
    include_str!("../../lammps-inputs/minstats.in"),
];

/// Which configuration an exported job starts from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum ExportStart {
    /// jamflow's step-0 minimum (the quench `jamflow aqs` makes, with the spec's minimizer):
    /// LAMMPS's step-0 minimization then stops at once and the job follows the jamflow run.
    Minimized,
    /// The configuration before the quench (`spec.config` or the random one): LAMMPS quenches
    /// it itself, into a different minimum than jamflow's in general.
    Unminimized,
}

impl ExportStart {
    /// What `job.in` says about its start.
    fn describe(self) -> &'static str {
        match self {
            ExportStart::Minimized => {
                "jamflow's step-0 minimum (the same quench as `jamflow aqs`), so LAMMPS's step-0 \
                 minimization stops at once"
            }
            ExportStart::Unminimized => {
                "the unminimized configuration: LAMMPS quenches it itself, in general into \
                 another minimum than jamflow's"
            }
        }
    }
}

/// Writes a LAMMPS job directory `out` for the AQS run of `spec`: the starting
/// configuration (`start`: jamflow's step-0 minimum of `spec.config` or of the random one of
/// `spec.system`, or that configuration unminimized), the decks of `lammps-inputs/`, `job.in`
/// with the run's parameters as `index` variables (a `-var` on the command line still wins),
/// and `run.toml` (the spec, `config` pointing at start.data), which [`import_lammps_run`]
/// reads back. Run it with `mpirun -np K lmp -in job.in` from `out`.
pub fn export_aqs_job(spec: &AqsSpec, out: &Path, force: bool, start: ExportStart) -> Result<()> {
    spec.validate()?;
    // the pair style: common.in's harmonic/cut (k = 1), or hertzian.in's lepton expression
    let pair = match spec.potential {
        PotentialSpec::Harmonic(h) if h.k == 1.0 => String::new(),
        PotentialSpec::Harmonic(h) => {
            return Err(Error::invalid(
                "potential.k",
                h.k,
                "export-lammps writes harmonic/cut with k = 1 (common.in); use k = 1",
            ))
        }
        PotentialSpec::Hertzian(h) => format!(
            "variable        pair_deck  index hertzian.in\n\
             variable        k          index {}\n",
            crate::io::fmt_f64(h.k)
        ),
    };
    let mut state = match &spec.config {
        Some(p) => read_data(p)?,
        None => random_state(spec.system.n, spec.system.phi, spec.system.seed)?,
    };
    if start == ExportStart::Minimized {
        // the quench of `jamflow aqs` at step 0: the same system, neighbor list and minimizer
        state = crate::with_potential!(spec.potential, |p| {
            let mut sys = crate::system::System::new(state, p, spec.neighbor);
            crate::minimize::Minimizer::new(spec.minimize).minimize(&mut sys);
            sys.state
        });
    }
    super::create_run_dir(out, force)?;
    write_data(&out.join(lammps_job::START), &state)?;
    for (name, text) in lammps_job::DECKS.iter().zip(EXPORT_DECKS) {
        write_atomic(&out.join(name), text.as_bytes())?;
    }
    let style = match spec.minimize.minimizer {
        crate::minimize::MinimizerKind::Cg => "cg",
        crate::minimize::MinimizerKind::Fire => "fire",
        // LAMMPS has no Hessian-preconditioned minimizer: its CG finds the same minima
        crate::minimize::MinimizerKind::Newton => "cg",
    };
    let origin = match &spec.config {
        Some(p) => format!("from {}", p.display()),
        None => format!(
            "N = {}, phi = {}, seed = {}",
            spec.system.n, spec.system.phi, spec.system.seed
        ),
    };
    let deck = format!(
        "# job.in -- written by jamflow {} export-lammps: AQS {origin}.\n\
         # Start ({start}): {how}.\n\
         # Run from this directory: lmp -in job.in   or   mpirun -np 4 lmp -in job.in\n\
         # Output: {csv} (one row per step, aqs.in's columns), {fin}; jamflow reads them back\n\
         # with jamflow::run::lammps::import_lammps_run (observables.csv, events.csv).\n\
         # index variables: a -var on the command line wins over these.\n\
         variable        deckdir    index .\n\
         variable        data       index {start}\n\
         variable        steps      index {steps}\n\
         variable        dgamma     index {dgamma:e}\n\
         variable        style      index {style}\n\
         variable        ftol       index {ftol:e}\n\
         variable        maxiter    index {maxiter}\n\
         variable        maxeval    index {maxeval}\n\
         variable        dt         index {dt}\n\
         variable        out        index {csv}\n\
         variable        write_data index {fin}\n\
         {pair}\
         include         ${{deckdir}}/aqs.in\n",
        env!("CARGO_PKG_VERSION"),
        start = lammps_job::START,
        how = start.describe(),
        csv = lammps_job::CSV,
        fin = lammps_job::FINAL,
        steps = spec.aqs.steps,
        dgamma = spec.aqs.dgamma,
        ftol = spec.minimize.ftol,
        maxiter = spec.minimize.max_iterations,
        maxeval = spec.minimize.max_evaluations,
        dt = spec.minimize.fire.dt,
    );
    write_atomic(&out.join(lammps_job::DECK), deck.as_bytes())?;
    let mut rs = spec.clone();
    let start = out.join(lammps_job::START);
    rs.config = Some(std::path::absolute(&start).unwrap_or(start));
    write_atomic(&out.join(layout::SPEC), rs.to_toml().as_bytes())
}

/// What [`import_lammps_run`] wrote.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImportSummary {
    /// Rows of observables.csv (step 0 included).
    pub rows: usize,
    /// Plastic events found.
    pub events: usize,
}

/// Converts the output of a LAMMPS AQS run made by an exported deck ([`export_aqs_job`])
/// into jamflow's run-directory files in `dir`: `observables.csv` (jamflow's columns and
/// signs: shear stress sigma = -pxy, the cumulative strain step * dgamma, never the tilt,
/// which flips; converged = LAMMPS stopped on the force tolerance) and `events.csv` (jamflow's
/// event rule, D > eps_D, with the box of `start.data` and run.toml's
/// `aqs.dissipation_threshold`). LAMMPS writes no per-step positions, so the events'
/// `max_nonaffine` is NaN and `moved` empty.
pub fn import_lammps_run(dir: &Path) -> Result<ImportSummary> {
    let spec = AqsSpec::read(&dir.join(layout::SPEC))?;
    let path = dir.join(lammps_job::CSV);
    let t = Table::read(&path)?;
    for name in LAMMPS_COLUMNS {
        if !t.has(name) {
            return Err(Error::Parse {
                path: path.clone(),
                line: 1,
                msg: format!("no `{name}` column (not aqs.in's CSV?)"),
            });
        }
    }
    let f = |name: &str| t.column::<f64>(name);
    let count = |name: &str| -> Result<Vec<u64>> {
        let v = f(name)?;
        match v.iter().position(|x| *x < 0.0 || x.fract() != 0.0) {
            Some(k) => {
                let (line, row) = t.row(k);
                let c = t.header().iter().position(|h| h == name).expect("checked");
                Err(Error::Parse {
                    path: path.clone(),
                    line,
                    msg: format!("`{}` is not a count ({name})", row[c]),
                })
            }
            None => Ok(v.into_iter().map(|x| x as u64).collect()),
        }
    };
    let (step, strain, energy) = (count("step")?, f("strain")?, f("energy")?);
    let (pxx, pyy, pxy) = (f("pxx")?, f("pyy")?, f("pxy")?);
    let (contacts, z, z_nr, rattlers) =
        (count("contacts")?, f("z")?, f("z_nr")?, count("rattlers")?);
    let (iterations, force_evals, fnorm) =
        (count("iterations")?, count("force_evals")?, f("fnorm")?);
    let stop: Vec<String> = t.column("stop")?;
    let samples: Vec<Sample> = (0..t.len())
        .map(|k| Sample {
            step: step[k],
            strain: strain[k],
            energy: energy[k],
            pressure: 0.5 * (pxx[k] + pyy[k]),
            shear_stress: pxy_from_shear_stress(pxy[k]), // the map is its own inverse
            pxx: pxx[k],
            pyy: pyy[k],
            contacts: contacts[k] as usize,
            z: z[k],
            z_nr: z_nr[k],
            rattlers: rattlers[k] as usize,
            iterations: iterations[k],
            force_evals: force_evals[k],
            residual_force: fnorm[k],
            converged: stop[k] == "force tolerance",
            // LAMMPS gives no Hessian response
            response: Response::UNDEFINED,
        })
        .collect();
    let start = read_data(&dir.join(lammps_job::START))?;
    let rule = EventRule::new(
        start.cell.area(),
        start.len(),
        spec.aqs.dgamma,
        spec.aqs.dissipation_threshold,
    );
    // LAMMPS writes no per-step positions: displacements unknown
    let events: Vec<Event> = samples
        .windows(2)
        .filter_map(|w| Event::of(&w[0], &w[1], &rule))
        .collect();
    write_atomic(
        &dir.join(layout::OBSERVABLES),
        OBSERVABLES.text(&samples).as_bytes(),
    )?;
    write_atomic(&dir.join(layout::EVENTS), EVENTS.text(&events).as_bytes())?;
    Ok(ImportSummary {
        rows: samples.len(),
        events: events.len(),
    })
}

/// The columns of `lammps-inputs/aqs.in`'s CSV that the import reads.
const LAMMPS_COLUMNS: [&str; 14] = [
    "step",
    "strain",
    "energy",
    "pxx",
    "pyy",
    "pxy",
    "contacts",
    "z",
    "z_nr",
    "rattlers",
    "iterations",
    "force_evals",
    "fnorm",
    "stop",
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lammps_csv_imports_with_jamflow_signs_and_names_bad_lines() {
        let d = tempfile::tempdir().unwrap();
        let spec = AqsSpec::default();
        std::fs::write(d.path().join("run.toml"), spec.to_toml()).unwrap();
        let head = "step,strain,energy,pressure,shear_stress,pxx,pyy,iterations,force_evals,fnorm,pxy,xy,stop,contacts,z,z_nr,rattlers";
        // step 2 drops sigma by 1e-3 and E: an event; step 1 is elastic
        let rows = [
            "0,0,1.0,0.1,0.002,0.1,0.1,10,20,1e-13,-0.002,0,force tolerance,100,3.125,3.125,0",
            "1,5.0000000000000002e-05,1.1,0.1,0.003,0.1,0.1,10,20,1e-13,-0.003,0.4,force tolerance,100,3.125,3.125,0",
            "2,0.0001,1.05,0.1,0.002,0.1,0.1,10,20,2e-12,-0.002,0.4,max iterations,100,3.125,3.125,0",
        ];
        let csv = format!("{head}\n{}\n", rows.join("\n"));
        std::fs::write(d.path().join(lammps_job::CSV), &csv).unwrap();
        // the event rule takes the box from the job's start
        let st = random_state(4, 0.5, 1).unwrap();
        write_data(&d.path().join(lammps_job::START), &st).unwrap();
        let r = import_lammps_run(d.path()).unwrap();
        assert_eq!(r, ImportSummary { rows: 3, events: 1 });
        let obs = std::fs::read_to_string(d.path().join("observables.csv")).unwrap();
        let l: Vec<&str> = obs.lines().collect();
        assert_eq!(l[0], OBSERVABLES.header());
        assert_eq!(
            l[2],
            "1,5e-5,1.1,0.1,0.003,0.1,0.1,100,3.125,3.125,0,10,20,1e-13,1,NaN,NaN,NaN"
        );
        assert!(l[3].ends_with(",2e-12,0,NaN,NaN,NaN"), "{}", l[3]);
        let ev = std::fs::read_to_string(d.path().join("events.csv")).unwrap();
        // D = A (sigma_1 + sigma_2) dgamma / 2 + 0.05; displacements unknown
        let row = ev.lines().nth(1).unwrap();
        assert!(
            row.starts_with("2,0.0001,0.001,0.050000000000000044,"),
            "{row}"
        );
        assert!(row.ends_with(",0,NaN,"), "{row}");
        let d_col: f64 = row.split(',').nth(4).unwrap().parse().unwrap();
        let want = st.cell.area() * 0.5 * (0.003 + 0.002) * (0.0001 - 5e-5) + 0.05;
        assert!((d_col - want).abs() < 1e-15, "{d_col} vs {want}");
        std::fs::write(d.path().join(lammps_job::CSV), csv.replace(",1.05,", ",x,")).unwrap();
        let e = import_lammps_run(d.path()).unwrap_err().to_string();
        assert!(e.contains("aqs.csv:4") && e.contains("energy"), "{e}");
    }
}
