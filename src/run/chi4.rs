//! chi4 files of a run directory: `chi4.json` with its tables, and what the chi4 of a run needs
//! from its other files (the snapshot index, dgamma_avg from the event table, the box side L).

use super::columns::{Chi4PeakRow, Chi4Row, CHI4_PEAKS, CHI4_TABLE};
use super::layout;
use super::spec::{AqsSpec, MdSpec};
use super::table::Table;
use crate::error::{Error, Result};
use crate::io::write_atomic;
use crate::observables::chi4::Chi4Result;
use crate::observables::events::{EventRule, Segmentation};
use crate::protocol::md::Boundary;
use std::path::{Path, PathBuf};

/// Writes `chi4.json`, `chi4.csv` (gamma, a, `<Q>`, chi4 per row) and `chi4_peaks.csv`
/// (gamma, a*, h, h/N, gamma/dgamma_avg, xi, xi/L per window) into `dir`, atomically.
pub fn write(r: &Chi4Result, dir: &Path) -> Result<()> {
    let json = serde_json::to_string_pretty(r).expect("a chi4 result always serializes");
    write_atomic(&dir.join(layout::CHI4_JSON), json.as_bytes())?;
    let rows: Vec<Chi4Row> = r
        .windows
        .iter()
        .flat_map(|w| {
            r.sums.a.iter().enumerate().map(move |(k, &a)| Chi4Row {
                lag: w.lag,
                gamma: w.gamma,
                samples: w.samples,
                a,
                q_mean: w.q_mean[k],
                chi4: w.chi4[k],
            })
        })
        .collect();
    write_atomic(
        &dir.join(layout::CHI4_TABLE),
        CHI4_TABLE.text(&rows).as_bytes(),
    )?;
    let n = r.sums.n as f64;
    let peaks: Vec<Chi4PeakRow> = r
        .windows
        .iter()
        .map(|w| {
            let xi = w.h.max(0.0).sqrt();
            Chi4PeakRow {
                lag: w.lag,
                gamma: w.gamma,
                samples: w.samples,
                a_star: w.a_star,
                h: w.h,
                h_over_n: w.h / n,
                gamma_over_dgamma_avg: r.sums.dgamma_avg.map(|d| w.gamma / d),
                xi,
                xi_over_l: crate::observables::chi4::xi_over_l(w.h, r.sums.n),
                peak_at_edge: w.peak_at_edge,
            }
        })
        .collect();
    write_atomic(
        &dir.join(layout::CHI4_PEAKS),
        CHI4_PEAKS.text(&peaks).as_bytes(),
    )
}

/// Reads a `chi4.json` of this jamflow's format
/// ([`crate::observables::chi4::FORMAT`]); an older one is refused with how to
/// remake it.
pub fn read(path: &Path) -> Result<Chi4Result> {
    let text = crate::io::read_text(path)?;
    let r: Chi4Result = serde_json::from_str(&text).map_err(|e| Error::Parse {
        path: path.to_path_buf(),
        line: e.line(),
        msg: e.to_string(),
    })?;
    let want = crate::observables::chi4::FORMAT;
    if r.format != want {
        return Err(Error::Parse {
            path: path.to_path_buf(),
            line: 1,
            msg: format!(
                "chi4.json format {}, this jamflow reads format {want} (xi / L = sqrt(h / N), \
                 dgamma_avg by the dissipation event rule): remake it with `jamflow chi4` on \
                 the run directory",
                r.format
            ),
        });
    }
    Ok(r)
}

/// The snapshot index of a run directory: (step, strain, file) rows in order.
pub fn read_snapshot_index(dir: &Path) -> Result<Vec<(u64, f64, PathBuf)>> {
    let t = Table::read(&dir.join(layout::SNAPSHOT_INDEX))?;
    let steps: Vec<u64> = t.column("step")?;
    let strains: Vec<f64> = t.column("strain")?;
    let names: Vec<String> = t.column("file")?;
    Ok(steps
        .into_iter()
        .zip(strains)
        .zip(names)
        .map(|((s, g), f)| (s, g, dir.join(layout::SNAPSHOTS).join(f)))
        .collect())
}

/// Mean elastic branch length dgamma_avg of an AQS run directory, from its
/// `observables.csv` segmented by the one event rule
/// ([`crate::observables::events::Segmentation`], D > eps_D with the box of `initial.data`
/// and `run.toml`'s threshold), so an older run's `events.csv` of another rule is not used;
/// branches that start before strain `transient` are skipped. None when the run has no
/// observables, spec or starting minimum, or fewer than two steady-state events.
pub fn dgamma_avg_of_run(dir: &Path, transient: f64) -> Result<Option<f64>> {
    let (obs, spec, init) = (
        dir.join(layout::OBSERVABLES),
        dir.join(layout::SPEC),
        dir.join(layout::INITIAL),
    );
    if !obs.exists() || !spec.exists() || !init.exists() {
        return Ok(None);
    }
    let Ok(spec) = AqsSpec::read(&spec) else {
        return Ok(None); // an MD run: no events
    };
    let start = crate::io::lammps::read_data(&init)?;
    let rule = EventRule::new(
        start.cell.area(),
        start.len(),
        spec.aqs.dgamma,
        spec.aqs.dissipation_threshold,
    );
    let o = Table::read(&obs)?;
    let strain: Vec<f64> = o.column("strain")?;
    let stress: Vec<f64> = o.column("shear_stress")?;
    let energy: Vec<f64> = o.column("energy")?;
    let from = strain
        .iter()
        .position(|&g| g >= transient)
        .unwrap_or(strain.len());
    let seg = Segmentation::new(&strain, &stress, &energy, &rule);
    let l = seg.branch_lengths(&strain, from);
    Ok((!l.is_empty()).then(|| l.iter().sum::<f64>() / l.len() as f64))
}

/// The box side L in d of a run directory (None without `initial.data`). AQS: sqrt(area) of
/// `initial.data`. MD (`run.toml` an [`MdSpec`]): walled runs take the mobile region,
/// L = sqrt(L_x gap), since only the N mobile discs between the walls enter chi4 (the walls'
/// area is not part of the sample xi is compared with); Lees-Edwards runs take sqrt(area) of
/// their (sphere) `initial.data`.
pub fn box_length_of_run(dir: &Path) -> Result<Option<f64>> {
    let p = dir.join(layout::INITIAL);
    if !p.exists() {
        return Ok(None);
    }
    if let Some(md) = md_spec_of_run(dir) {
        let s = crate::io::lammps::read_any_data(&p)?;
        return Ok(Some(match md.md.boundary {
            Boundary::Walls => (s.cell.lx * md.walls.gap).sqrt(),
            Boundary::LeesEdwards => s.cell.area().sqrt(),
        }));
    }
    let s = crate::io::lammps::read_data(&p)?;
    Ok(Some(s.cell.area().sqrt()))
}

/// The run's `run.toml` as an MD spec, when it is one (None for AQS runs or no spec).
pub fn md_spec_of_run(dir: &Path) -> Option<MdSpec> {
    MdSpec::read(&dir.join(layout::SPEC)).ok()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observables::chi4::{Chi4Sums, FORMAT};

    #[test]
    fn a_chi4_json_of_the_old_format_is_refused_with_how_to_remake_it() {
        let d = tempfile::tempdir().unwrap();
        let r = Chi4Result::from_sums(Chi4Sums {
            source: crate::observables::chi4::Chi4Source::Snapshots,
            runs: vec![],
            n: 4,
            box_length: Some(2.0),
            transient: 0.0,
            frame_dgamma: 1e-4,
            dgamma_avg: None,
            a: vec![0.1],
            windows: vec![],
        });
        assert_eq!(r.format, FORMAT);
        write(&r, d.path()).unwrap();
        let p = d.path().join(layout::CHI4_JSON);
        assert_eq!(read(&p).unwrap(), r);
        // format 1 had no `format` key
        let mut v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
        v.as_object_mut().unwrap().remove("format");
        std::fs::write(&p, v.to_string()).unwrap();
        let e = read(&p).unwrap_err().to_string();
        assert!(e.contains("format 1") && e.contains("jamflow chi4"), "{e}");
    }
}
