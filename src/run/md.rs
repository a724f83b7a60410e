//! An MD run directory: the [`Md`] stepper driven by [`super::driver`], sampled every
//! `sample_every` steps into `observables.csv` and `profile.csv`, with position snapshots.

use super::columns::{SnapshotRow, MD_OBSERVABLES, PROFILE, SNAPSHOT_INDEX};
use super::driver::{self, Protocol, TableFile, Tables};
use super::layout;
use super::progress::Observer;
use super::spec::MdSpec;
use crate::error::{Error, Result};
use crate::io::lammps::{read_md_data, sphere_data_text, MdData};
use crate::io::npy::write_npy_xy;
use crate::potential::PairPotential;
use crate::protocol::md::{Accumulator, Boundary, Md, MdSample, MdSaved};
use crate::protocol::walls::{build_walls_with, WalledState};
use serde::Serialize;
use std::path::Path;

/// What a finished MD run reports.
#[derive(Clone, Debug, Serialize)]
pub struct MdSummary {
    /// Timesteps done in total.
    pub steps: u64,
    /// Wall time of this invocation (its preparation included), in s.
    pub seconds: f64,
    /// Wall time of the run over every invocation, in s, from `wall_time.json` (NaN after
    /// resuming a run of an older jamflow, which wrote none).
    pub seconds_total: f64,
    /// Timesteps of this invocation.
    pub steps_now: u64,
}

/// The starting configuration of `spec` (walls quenched from a liquid, or a quenched
/// Lees-Edwards box) with the pair potential `potential` (the spec's, dispatched by the
/// caller), with the forces evaluated once.
pub fn start<P: PairPotential>(spec: &MdSpec, potential: P) -> Result<Md<P>> {
    spec.validate()?;
    if let Some(path) = &spec.config {
        return start_from_data(spec, path, potential);
    }
    let sp = &spec.system;
    Ok(match spec.md.boundary {
        Boundary::Walls => {
            let ws = build_walls_with(sp.n, sp.phi, sp.seed, spec.walls, spec.minimize, potential)?;
            Md::walled(ws, potential, spec.md, spec.walls, spec.neighbor.skin)
        }
        Boundary::LeesEdwards => {
            let (state, _) = crate::protocol::prepare::prepare_with(
                sp.n,
                sp.phi,
                sp.seed,
                spec.minimize,
                potential,
            )?;
            Md::lees_edwards(state, potential, spec.md, spec.neighbor.skin)
        }
    })
}

/// The starting configuration of a walled run read from the MD data file `path` (as
/// [`write_md_data`] writes it): positions, species, roles and the mobile discs' velocities
/// from the file (zero if it has none); the bottom wall at rest and the top wall at the
/// spec's V, whatever the file says; step, time and strain start at 0. The forces are then
/// evaluated once from these full-step velocities, as LAMMPS does at the setup of a `run`
/// (a run that stopped had its last damping forces from half-step velocities, so stresses
/// of the first sample differ from its last by O(b dt |a|); positions, velocities and
/// energies carry over exactly). The box must be the spec's: orthogonal, of height
/// gap + 2 thickness + [`crate::protocol::walls::Y_MARGIN`], with both walls present.
pub fn start_from_data<P: PairPotential>(
    spec: &MdSpec,
    path: &Path,
    potential: P,
) -> Result<Md<P>> {
    let bad = |msg: String| Error::invalid("config", path.display(), &msg);
    if spec.md.boundary != Boundary::Walls {
        return Err(bad(
            "only walled runs (md.boundary = \"walls\") start from a data file".into(),
        ));
    }
    let d = read_md_data(path)?;
    if d.n_bottom == 0 || d.n_top == 0 {
        return Err(bad(format!(
            "has no {} wall discs (types {}): a walled run needs a walled data file, as `jamflow md` writes",
            if d.n_bottom == 0 { "bottom" } else { "top" },
            if d.n_bottom == 0 { "3/4" } else { "5/6" }
        )));
    }
    if d.tilted && d.state.cell.tilt != 0.0 {
        return Err(bad(
            "has a tilted box (xy != 0): a Lees-Edwards box, not a walled one".into(),
        ));
    }
    let want = spec.walls.height() + crate::protocol::walls::Y_MARGIN;
    let ly = d.state.cell.ly;
    if (ly - want).abs() > 1e-9 * want {
        return Err(bad(format!(
            "box height {ly} d does not match [walls]: gap {} + 2 x thickness {} + margin {} = {want} d",
            spec.walls.gap,
            spec.walls.thickness,
            crate::protocol::walls::Y_MARGIN
        )));
    }
    let (nm, nb) = (d.n_mobile, d.n_bottom);
    let y = |i: usize| d.state.pos[i].y;
    let top_lo = (nm + nb..d.state.len()).map(y).fold(f64::MAX, f64::min);
    let bottom_hi = (nm..nm + nb).map(y).fold(f64::MIN, f64::max);
    if !(bottom_hi < top_lo
        && (0..d.state.len()).all(|i| (0.0..=spec.walls.height()).contains(&y(i))))
    {
        return Err(bad(format!(
            "discs outside the walls' band 0 <= y <= {} d, or a bottom-wall disc above the top wall",
            spec.walls.height()
        )));
    }
    let vel = d.vel;
    // the neighbor list stays valid while no disc moves more than half the skin per step
    let (dt, skin) = (
        spec.md.timestep(potential.contact_stiffness()),
        spec.neighbor.skin,
    );
    let speed = |i: usize| vel[i].x.hypot(vel[i].y);
    if let Some(i) = (0..nm).find(|&i| !(speed(i) * dt <= 0.5 * skin)) {
        return Err(bad(format!(
            "atom id {} (Velocities): |v| = {:e} d/t moves it {:e} d per timestep dt = {dt:e}, more than half the neighbor skin ({skin} d / 2)",
            i + 1,
            speed(i),
            speed(i) * dt
        )));
    }
    let ws = WalledState {
        state: d.state,
        n_mobile: nm,
        n_bottom: nb,
    };
    let mut md = Md::walled(ws, potential, spec.md, spec.walls, spec.neighbor.skin);
    md.vel[..nm].copy_from_slice(&vel[..nm]);
    md.compute_forces();
    Ok(md)
}

/// Writes an MD data file of `md` (atom_style sphere, [`sphere_data_text`]), atomically.
pub fn write_md_data<P: PairPotential>(path: &Path, md: &Md<P>) -> Result<()> {
    let state = &md.state;
    let title = format!(
        "LAMMPS data file written by jamflow {} md (step {}, strain {}, mobile {}, bottom wall {}, top wall {})",
        env!("CARGO_PKG_VERSION"),
        md.step,
        state.strain,
        md.n_mobile,
        md.n_bottom,
        state.len() - md.n_mobile - md.n_bottom
    );
    let d = MdData {
        state: state.clone(),
        vel: md.vel.clone(),
        has_velocities: true,
        n_mobile: md.n_mobile,
        n_bottom: md.n_bottom,
        n_top: state.len() - md.n_mobile - md.n_bottom,
        // walled boxes stay orthogonal (LAMMPS bins chunks in box units only then)
        tilted: md.params.boundary == Boundary::LeesEdwards,
    };
    crate::io::write_atomic(path, sphere_data_text(&d, &title).as_bytes())
}

/// Runs the MD run of `spec` in directory `dir` (a fresh one, or `force` to replace a run
/// directory).
pub fn run(
    spec: &MdSpec,
    dir: &Path,
    force: bool,
    observer: &mut dyn Observer,
) -> Result<MdSummary> {
    let since = std::time::Instant::now();
    spec.validate()?;
    if dir.exists() && !force {
        super::create_run_dir(dir, false)?; // the "exists" error, before any work
    }
    // the start (a quench, or reading `config`) may fail on bad input: before writing
    crate::with_potential!(spec.potential, |p| {
        let md = start(spec, p)?;
        let replaced = super::replace_run_dir(dir, force)?;
        let lock = super::RunLock::take(dir)?;
        run_from(spec, dir, md, &lock, replaced, observer, since)
    })
}

/// Starts the MD run of `spec` in the existing directory `dir`, keeping the files it holds
/// besides the run's own (a sweep job's state point, lock and log): the run's tables are
/// created anew, so a leftover of a run killed before its first checkpoint is overwritten.
/// The caller holds the directory's `lock`.
pub fn run_in_place(
    spec: &MdSpec,
    dir: &Path,
    lock: &super::RunLock,
    observer: &mut dyn Observer,
) -> Result<MdSummary> {
    let since = std::time::Instant::now();
    spec.validate()?;
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    crate::with_potential!(spec.potential, |p| run_from(
        spec,
        dir,
        start(spec, p)?,
        lock,
        super::Replaced::none(),
        observer,
        since
    ))
}

/// Continues the MD run in `dir` from its checkpoint, bit-identically, under its lock.
pub fn resume(dir: &Path, observer: &mut dyn Observer) -> Result<MdSummary> {
    let lock = super::RunLock::take(dir)?;
    resume_locked(dir, &lock, observer)
}

/// [`resume`] by a caller that holds the directory's `lock` (a sweep job).
pub fn resume_locked(
    dir: &Path,
    lock: &super::RunLock,
    observer: &mut dyn Observer,
) -> Result<MdSummary> {
    let spec = MdSpec::read(&dir.join(layout::SPEC))?;
    crate::with_potential!(spec.potential, |p| driver::resume(
        dir,
        lock,
        observer,
        |spec: MdSpec, saved| Ok(MdRun::restore(spec, saved, p))
    ))
}

fn run_from<P: PairPotential>(
    spec: &MdSpec,
    dir: &Path,
    md: Md<P>,
    lock: &super::RunLock,
    replaced: super::Replaced,
    observer: &mut dyn Observer,
    since: std::time::Instant,
) -> Result<MdSummary> {
    let mut spec = spec.clone();
    spec.md.dt = Some(md.dt());
    let run = MdRun {
        spec: spec.clone(),
        md,
        acc: Accumulator::default(),
        last: None,
    };
    driver::start(run, &spec, dir, lock, replaced, observer, since)
}

const TABLE_OBSERVABLES: usize = 0;
const TABLE_PROFILE: usize = 1;
const TABLE_INDEX: usize = 2;

/// An MD run in a run directory.
struct MdRun<P: PairPotential> {
    spec: MdSpec,
    md: Md<P>,
    /// Sums over the current output interval (empty at a checkpoint).
    acc: Accumulator,
    /// The latest sample.
    last: Option<MdSample>,
}

impl<P: PairPotential> Protocol for MdRun<P> {
    type Spec = MdSpec;
    type Saved = MdSaved;
    type Summary = MdSummary;
    const COMMAND: &'static str = "md";

    fn read_spec(dir: &Path) -> Result<MdSpec> {
        let spec = MdSpec::read(&dir.join(layout::SPEC))?;
        spec.validate()?;
        Ok(spec)
    }

    fn frozen(spec: &MdSpec) -> String {
        let mut s = spec.clone();
        s.md.steps = 0;
        s.jamflow_version.clear();
        s.to_toml()
    }

    fn tables(_spec: &MdSpec) -> Vec<TableFile> {
        vec![
            TableFile {
                path: layout::OBSERVABLES,
                header: Some(MD_OBSERVABLES.header()),
            },
            TableFile {
                path: layout::PROFILE,
                header: Some(PROFILE.header()),
            },
            TableFile {
                path: layout::SNAPSHOT_INDEX,
                header: Some(SNAPSHOT_INDEX.header()),
            },
        ]
    }

    fn done(&self) -> u64 {
        self.md.step
    }

    fn total(&self) -> u64 {
        self.spec.md.steps
    }

    fn begin(&mut self, dir: &Path, tables: &mut Tables) -> Result<()> {
        crate::io::write_atomic(&dir.join(layout::SPEC), self.spec.to_toml().as_bytes())?;
        write_md_data(&dir.join(layout::INITIAL), &self.md)?;
        self.md
            .accumulate(&mut self.acc, self.spec.output.profile_bins);
        self.write_sample(dir, tables)
    }

    fn advance(
        &mut self,
        dir: &Path,
        tables: &mut Tables,
        _observer: &mut dyn Observer,
    ) -> Result<bool> {
        let o = self.spec.output;
        self.md.advance();
        self.md.accumulate(&mut self.acc, o.profile_bins);
        let step = self.md.step;
        // before a checkpoint at this step, so a resumed run never skips it
        if o.snapshot_every > 0 && step.is_multiple_of(o.snapshot_every) {
            self.write_snapshot(dir, tables)?;
        }
        if step.is_multiple_of(o.sample_every) || step == self.spec.md.steps {
            self.write_sample(dir, tables)?;
            return Ok(o.checkpoint_every > 0 && step.is_multiple_of(o.checkpoint_every));
        }
        Ok(false)
    }

    fn save(&self) -> MdSaved {
        self.md.save()
    }

    fn finish(&mut self, dir: &Path, _observer: &mut dyn Observer) -> Result<()> {
        write_md_data(&dir.join(layout::FINAL), &self.md)
    }

    fn status(&self) -> String {
        match &self.last {
            Some(s) => format!(
                "sigma_wall {:.3e}  sigma_vir {:.3e}  KE {:.3e}",
                s.shear_stress_wall, s.shear_stress_virial, s.kinetic_energy
            ),
            None => String::new(),
        }
    }

    fn summary(&self, steps_now: u64, seconds: f64, seconds_total: f64) -> MdSummary {
        MdSummary {
            steps: self.md.step,
            seconds,
            seconds_total,
            steps_now,
        }
    }
}

impl<P: PairPotential> MdRun<P> {
    /// The run a checkpoint saved, continued with the spec's potential `potential`.
    fn restore(spec: MdSpec, saved: MdSaved, potential: P) -> Self {
        let md = Md::restore(saved, potential, spec.md, spec.walls);
        MdRun {
            spec,
            md,
            acc: Accumulator::default(),
            last: None,
        }
    }

    fn write_snapshot(&self, dir: &Path, tables: &mut Tables) -> Result<()> {
        let md = &self.md;
        let file = layout::snapshot_name(md.step);
        let u = md.state.unwrapped();
        write_npy_xy(&dir.join(layout::SNAPSHOTS).join(&file), &u[..md.n_mobile])?;
        let index = tables.get(TABLE_INDEX);
        index.write_line(&SNAPSHOT_INDEX.row(&SnapshotRow {
            step: md.step,
            strain: md.state.strain,
            file,
        }))?;
        index.flush()?;
        Ok(())
    }

    /// Writes the sample of the interval summed so far, and starts the next interval.
    fn write_sample(&mut self, dir: &Path, tables: &mut Tables) -> Result<()> {
        let s = self.md.sample(&self.acc);
        // the wall stress is NaN by definition without walls
        let walls = self.spec.md.boundary == Boundary::Walls;
        for (what, x) in [
            ("kinetic energy", s.kinetic_energy),
            ("potential energy", s.potential_energy),
            ("virial shear stress", s.shear_stress_virial),
            (
                "wall shear stress",
                if walls { s.shear_stress_wall } else { 0.0 },
            ),
            ("pressure", s.pressure),
        ] {
            if !x.is_finite() {
                return Err(driver::diverged(dir, s.step, what, x));
            }
        }
        let obs = tables.get(TABLE_OBSERVABLES);
        obs.write_line(&MD_OBSERVABLES.row(&s))?;
        obs.flush()?;
        let bins = self.md.profile(&self.acc, self.spec.output.profile_bins);
        let profile = tables.get(TABLE_PROFILE);
        for b in &bins {
            profile.write_line(&PROFILE.row(b))?;
        }
        profile.flush()?;
        if s.step == 0 && self.spec.output.snapshot_every > 0 {
            self.write_snapshot(dir, tables)?;
        }
        self.acc = Accumulator::default();
        self.last = Some(s);
        Ok(())
    }
}
