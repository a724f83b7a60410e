//! The MD branch of the sweep machinery: an MD grid point's run spec, and starting or
//! resuming its run in the job directory with [`crate::protocol::md`].
//!
//! An MD job's `run.toml` is an [`MdSpec`]: `[system]` from the point (n, phi, seed),
//! `md.strain_rate` from the point, the rest of `[md]` from `[base.md]`, `[walls]` from
//! `[base.walls]`, `[output]` from `[base.md_output]` (MD intervals are in timesteps, so they
//! are not AQS's `[base.output]`), `[minimize]` (the quench) and `[neighbor]` shared with AQS.

use super::spec::{Base, Point};
use crate::error::{Error, Result};
use crate::protocol::md::MdParams;
use crate::protocol::prepare::SystemParams;
use crate::run::md;
use crate::run::progress::Observer;
use crate::run::spec::MdSpec;
use std::path::Path;

/// The resolved MD run spec of an MD point. The timestep is resolved here (t_c / 50 unless
/// `[base.md]` sets `dt`), so that the run.toml a run writes back equals the one `sweep init`
/// wrote, and re-running init finds the job unchanged.
pub fn md_spec(base: &Base, point: &Point) -> Result<MdSpec> {
    let rate = point
        .strain_rate
        .ok_or_else(|| Error::invalid("strain_rate", "none", "an MD point needs a strain rate"))?;
    let mut params = match &base.md {
        Some(t) => {
            if t.contains_key("strain_rate") {
                return Err(Error::invalid(
                    "base.md.strain_rate",
                    &t["strain_rate"],
                    "the strain rate is a grid coordinate: list it in grid.strain_rate",
                ));
            }
            toml::Value::Table(t.clone())
                .try_into::<MdParams>()
                .map_err(|e| Error::invalid("base.md", "", e.to_string().trim_end()))?
        }
        None => MdParams::default(),
    };
    params.strain_rate = rate;
    params.dt = Some(params.timestep(point.potential.contact_stiffness()));
    Ok(MdSpec {
        system: SystemParams {
            n: point.n,
            phi: point.phi,
            seed: point.seed,
        },
        potential: point.potential,
        md: params,
        walls: base.walls,
        minimize: base.minimize,
        neighbor: base.neighbor,
        output: base.md_output,
        ..MdSpec::default()
    })
}

/// The text of an MD job's `run.toml` (see [`md_spec`]).
pub fn run_toml(base: &Base, point: &Point) -> Result<String> {
    Ok(md_spec(base, point)?.to_toml())
}

/// Starts the MD run of `dir/run.toml` in `dir`, or resumes it from its checkpoint; returns
/// what the run reports.
pub fn run_job(
    dir: &Path,
    lock: &crate::run::RunLock,
    observer: &mut dyn Observer,
) -> Result<md::MdSummary> {
    let spec_path = dir.join(crate::run::layout::SPEC);
    if dir.join(crate::run::layout::CHECKPOINT).exists() {
        return md::resume_locked(dir, lock, observer);
    }
    let spec = MdSpec::read(&spec_path)?;
    spec.validate()?;
    clear_run_files(dir)?;
    md::run_in_place(&spec, dir, lock, observer)
}

/// Removes what an MD run killed before its first checkpoint left, so a fresh start is
/// clean (the job's state point, run.toml, lock and log stay).
fn clear_run_files(dir: &Path) -> Result<()> {
    use crate::run::layout::{FINAL, INITIAL, OBSERVABLES, PROFILE};
    for f in [OBSERVABLES, PROFILE, INITIAL, FINAL] {
        let p = dir.join(f);
        if p.exists() {
            std::fs::remove_file(&p).map_err(|e| Error::io(&p, e))?;
        }
    }
    let snaps = dir.join("snapshots");
    if snaps.exists() {
        std::fs::remove_dir_all(&snaps).map_err(|e| Error::io(&snaps, e))?;
    }
    crate::run::remove_stale_temps(dir)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sweep::Protocol;

    fn point(rate: f64) -> Point {
        Point {
            protocol: Protocol::Md,
            n: 64,
            phi: 0.9,
            seed: 3,
            strain_rate: Some(rate),
            potential: Default::default(),
        }
    }

    #[test]
    fn md_spec_takes_the_point_and_the_base() {
        let mut base = Base {
            md: Some(toml::from_str("steps = 500\ndamping = 2.0\n").unwrap()),
            ..Base::default()
        };
        base.walls.gap = 12.0;
        base.md_output.sample_every = 50;
        let s = md_spec(&base, &point(1e-3)).unwrap();
        assert_eq!((s.system.n, s.system.phi, s.system.seed), (64, 0.9, 3));
        assert_eq!(
            (s.md.strain_rate, s.md.steps, s.md.damping),
            (1e-3, 500, 2.0)
        );
        assert_eq!(
            s.md.dt,
            Some(crate::protocol::md::default_timestep(1.0, 2.0))
        );
        assert_eq!((s.walls.gap, s.output.sample_every), (12.0, 50));
        // the text round-trips, and is told apart from AQS by its [md] table
        let t = run_toml(&base, &point(1e-3)).unwrap();
        assert_eq!(MdSpec::parse(Path::new("run.toml"), &t).unwrap(), s);
        assert_eq!(
            Protocol::of_run_toml(Path::new("run.toml"), &t).unwrap(),
            Protocol::Md
        );
    }

    #[test]
    fn bad_base_md_is_named() {
        let mut base = Base {
            md: Some(toml::from_str("strain_rate = 1e-3\n").unwrap()),
            ..Base::default()
        };
        let e = md_spec(&base, &point(1e-3)).unwrap_err().to_string();
        assert!(
            e.contains("base.md.strain_rate") && e.contains("grid"),
            "{e}"
        );
        base.md = Some(toml::from_str("stepz = 3\n").unwrap());
        let e = md_spec(&base, &point(1e-3)).unwrap_err().to_string();
        assert!(e.contains("base.md") && e.contains("stepz"), "{e}");
    }
}
