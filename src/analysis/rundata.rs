//! Reading an AQS run directory back: `observables.csv` by column name (so added columns,
//! such as the analytic `shear_modulus`, are picked up when present and ignored otherwise),
//! `events.csv` (only for what `observables.csv` cannot give: each event's largest non-affine
//! displacement), `instabilities.csv` when the run located its events, `run.toml` and the
//! starting minimum for N, phi, L and the area.

use crate::error::{Error, Result};
use crate::observables::events::{Instability, Point};
use crate::run::layout as files;
use crate::run::spec::AqsSpec;
use crate::run::table::Table;
use std::path::{Path, PathBuf};

/// The recorded series of one AQS run, one entry per minimum (index 0: the starting minimum).
#[derive(Clone, Debug, Default)]
pub struct RunData {
    /// The run directory.
    pub dir: PathBuf,
    /// Number of discs N.
    pub n: usize,
    /// Packing fraction phi.
    pub phi: f64,
    /// Box length L (square box), in d.
    pub box_length: f64,
    /// Strain step Delta gamma.
    pub dgamma: f64,
    /// Box area A, in d^2.
    pub area: f64,
    /// eps_D of the event rule as run.toml sets it (`aqs.dissipation_threshold`; None: the
    /// calibrated default).
    pub dissipation_threshold: Option<f64>,
    /// The old rule's `aqs.stress_drop_tol` when run.toml still sets it (an older run: its
    /// events are recomputed by the dissipation rule).
    pub legacy_stress_drop_tol: Option<f64>,
    /// Cumulative strain gamma.
    pub strain: Vec<f64>,
    /// Energy E, in k d^2.
    pub energy: Vec<f64>,
    /// Pressure p, in k.
    pub pressure: Vec<f64>,
    /// Shear stress sigma, in k.
    pub stress: Vec<f64>,
    /// Contact number z = 2 contacts / N (rattlers included).
    pub z: Vec<f64>,
    /// Contact number of the non-rattlers.
    pub z_nr: Vec<f64>,
    /// The analytic shear modulus G (Hessian, Maloney-Lemaitre), in k, when recorded.
    pub shear_modulus: Option<Vec<f64>>,
    /// Step of each minimum (the `step` column).
    pub steps: Vec<u64>,
    /// Rows of events.csv (the engine's own event list, for a cross-check).
    pub events_csv: usize,
    /// (step, max_nonaffine in d) of each row of events.csv, when it has that column (None:
    /// an older run, or a LAMMPS import, whose displacements are unknown).
    pub max_nonaffine: Option<Vec<(u64, f64)>>,
    /// The events located below the strain step (`instabilities.csv`, with
    /// `aqs.locate_events`), in step order; None without the table.
    pub instabilities: Option<Vec<Instability>>,
}

fn parse_err(path: &Path, line: usize, msg: String) -> Error {
    Error::Parse {
        path: path.to_path_buf(),
        line,
        msg,
    }
}

impl RunData {
    /// The event rule of the run: its area, N, strain step and eps_D.
    pub fn rule(&self) -> crate::observables::events::EventRule {
        crate::observables::events::EventRule::new(
            self.area,
            self.n,
            self.dgamma,
            self.dissipation_threshold,
        )
    }

    /// The run's segmentation by the one event rule, recomputed from `observables.csv`.
    pub fn segmentation(&self) -> crate::observables::events::Segmentation {
        crate::observables::events::Segmentation::new(
            &self.strain,
            &self.stress,
            &self.energy,
            &self.rule(),
        )
    }

    /// Reads the run directory `dir`.
    pub fn read(dir: &Path) -> Result<RunData> {
        let spec = AqsSpec::read(&dir.join(files::SPEC))?;
        let obs = dir.join(files::OBSERVABLES);
        let t = Table::read(&obs)?;
        let strain: Vec<f64> = t.column("strain")?;
        let (energy, pressure, stress) = (
            t.column("energy")?,
            t.column("pressure")?,
            t.column("shear_stress")?,
        );
        let (z, z_nr) = (t.column("z")?, t.column("z_nr")?);
        if strain.len() < 2 {
            return Err(parse_err(
                &obs,
                strain.len() + 1,
                "fewer than two minima: nothing to analyze".into(),
            ));
        }
        let steps: Vec<u64> = match t.optional("step")? {
            Some(v) => v,
            None => (0..strain.len() as u64).collect(),
        };
        let events_path = dir.join(files::EVENTS);
        let (events_csv, max_nonaffine) = match Table::read(&events_path) {
            Ok(e) => {
                let u = match e.optional::<f64>("max_nonaffine")? {
                    Some(u) => {
                        let s: Vec<u64> = e.column("step")?;
                        // an import writes NaN: unknown as for an older run
                        let known = u.iter().any(|v| v.is_finite()) || u.is_empty();
                        known.then(|| s.into_iter().zip(u).collect())
                    }
                    None => None,
                };
                (e.len(), u)
            }
            Err(_) => (0, None),
        };
        let inst = dir.join(files::INSTABILITIES);
        let instabilities = if inst.exists() {
            Some(read_instabilities(&Table::read(&inst)?)?)
        } else {
            None
        };
        // N, phi, L and A from the starting minimum (right also for runs started from a
        // file), or a LAMMPS job's starting configuration
        let (n, phi, box_length, area) =
            match crate::io::lammps::read_data(&dir.join(files::INITIAL))
                .or_else(|_| crate::io::lammps::read_data(&dir.join(files::lammps_job::START)))
            {
                Ok(st) => (st.len(), st.packing_fraction(), st.cell.lx, st.cell.area()),
                Err(_) => {
                    let s = &spec.system;
                    let a = crate::state::disc_area(s.n) / s.phi;
                    (s.n, s.phi, a.sqrt(), a)
                }
            };
        Ok(RunData {
            dir: dir.to_path_buf(),
            n,
            phi,
            box_length,
            dgamma: spec.aqs.dgamma,
            area,
            dissipation_threshold: spec.aqs.dissipation_threshold,
            legacy_stress_drop_tol: spec.aqs.legacy_stress_drop_tol,
            energy,
            pressure,
            stress,
            z,
            z_nr,
            shear_modulus: t.optional("shear_modulus")?,
            strain,
            steps,
            events_csv,
            max_nonaffine,
            instabilities,
        })
    }
}

/// The rows of `instabilities.csv` ([`crate::run::columns::INSTABILITIES`]).
fn read_instabilities(t: &Table) -> Result<Vec<Instability>> {
    let col = |name: &str| t.column::<f64>(name);
    let point = |a: &[f64], b: &[f64], c: &[f64], k: usize| Point {
        strain: a[k],
        stress: b[k],
        energy: c[k],
    };
    let (step, located): (Vec<u64>, Vec<u8>) = (t.column("step")?, t.column("located")?);
    let (sb, tb, eb) = (
        col("strain_before")?,
        col("stress_before")?,
        col("energy_before")?,
    );
    let (sa, ta, ea) = (
        col("strain_after")?,
        col("stress_after")?,
        col("energy_after")?,
    );
    let (d, l0, l1) = (
        col("dissipation")?,
        col("eigenvalue_start")?,
        col("eigenvalue_before")?,
    );
    let (trials, evals): (Vec<u64>, Vec<u64>) = (t.column("trials")?, t.column("force_evals")?);
    Ok((0..t.len())
        .map(|k| Instability {
            step: step[k],
            located: located[k] != 0,
            before: point(&sb, &tb, &eb, k),
            after: point(&sa, &ta, &ea, k),
            dissipation: d[k],
            eigenvalue_start: l0[k],
            eigenvalue_before: l1[k],
            trials: trials[k],
            force_evals: evals[k],
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_added_shear_modulus_column_is_read_and_its_absence_is_fine() {
        let t = tempfile::tempdir().unwrap();
        let d = t.path();
        std::fs::write(d.join(files::SPEC), AqsSpec::default().to_toml()).unwrap();
        let head = "step,strain,energy,pressure,shear_stress,z,z_nr";
        let rows = ["0,0,1,0.01,0.001,4.1,4.2", "1,5e-5,1.1,0.011,0.002,4.1,4.2"];
        std::fs::write(
            d.join(files::OBSERVABLES),
            format!("{head}\n{}\n", rows.join("\n")),
        )
        .unwrap();
        let r = RunData::read(d).unwrap();
        assert!(r.shear_modulus.is_none());
        assert_eq!(r.stress, vec![0.001, 0.002]);
        assert_eq!(r.n, 900); // no initial.data: N from the spec
        let with: Vec<String> = rows.iter().map(|l| format!("{l},0.05")).collect();
        std::fs::write(
            d.join(files::OBSERVABLES),
            format!("{head},shear_modulus\n{}\n", with.join("\n")),
        )
        .unwrap();
        let r = RunData::read(d).unwrap();
        assert_eq!(r.shear_modulus, Some(vec![0.05, 0.05]));
        // a missing required column names itself
        std::fs::write(d.join(files::OBSERVABLES), "step,strain\n0,0\n").unwrap();
        let e = RunData::read(d).unwrap_err().to_string();
        assert!(
            e.contains("observables.csv:1") && e.contains("`energy`"),
            "{e}"
        );
    }
}
