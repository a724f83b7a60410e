//! TR: round trips through the tools physicists use. A short AQS run (60 steps of 1e-2 at
//! N = 64, through a box flip, every step dumped and snapshotted, chi4 on), a walled and a
//! Lees-Edwards MD run (400 steps) and a sweep workspace are read back by OVITO 3.17
//! (headless), ASE 3.30, pandas, numpy and signac 2.4.1 in one Python process
//! (`round_trip.py`), and what they read is compared with what jamflow knows:
//!
//! - OVITO, `trajectory.lammpstrj`: frame count, timesteps, ids, types, radii; the cell of
//!   every frame against jamflow's box replayed step by step ([`jamflow::cell::Cell::shear`]), the flip
//!   included; positions against `snapshots/*.npy` (numpy), modulo the lattice.
//! - OVITO, `events.lammpstrj`: one frame per row of `events.csv`; `ux uy u` against the
//!   snapshots before and after the event, and `d2min` against a numpy recomputation of
//!   Falk-Langer's D2min (the definition in `jamflow::observables::d2min`).
//! - OVITO and ASE, the AQS `initial.data` and `final.data` (atomic, tilted); OVITO the MD
//!   ones (`Atoms # sphere`, which ASE 3.30 does not read; walled and tilted): disc count,
//!   ids, types, cell and positions against jamflow's reader of the same file.
//! - pandas, every CSV of every run directory: the columns of `jamflow::run::columns`,
//!   numeric dtypes, and every value against Python's exact `float()` of the text.
//! - numpy, every `.npy`: (N, 2) float64, one per row of `snapshots/index.csv`.
//! - signac, the workspace of `jamflow sweep init`: `get_project` opens it; its job ids and
//!   statepoints are jamflow's, and signac's own id of each statepoint is its directory.
//!
//! A self-check runs the same checks against wrong expectations (a tilt of the wrong sign, a
//! misnamed column, swapped types): those rows must exceed their tolerances.
//!
//! The table's LAMMPS column holds the tool's value here (NaN where a row is a maximum over
//! discs or frames; the difference column holds it). About 5 s, most of it importing OVITO.

use super::{s, Check, Ctx};
use crate::lammps_env::read_json;
use anyhow::{bail, Context, Result};
use jamflow::io::lammps::{read_data, read_md_data};
use jamflow::run::columns;
use jamflow::run::progress::Quiet;
use jamflow::run::spec::{AqsSpec, MdSpec};
use jamflow::state::State;
use jamflow::sweep::{spec::SweepSpec, workspace};
use serde_json::{json, Value};
use std::path::Path;
use std::process::Command;

/// Counts and names: exact.
const EXACT: f64 = 0.0;
/// Lengths (positions, radii, cells), in d. jamflow writes every float in the shortest form
/// that reads back to the same double, so a correct reader gets the bits back; comparisons
/// modulo the lattice (numpy's minimum image against Rust's wrap) and OVITO's cell origin add
/// a few ulp of the box length (L = 9 d: ulp 2e-15 d). 1e-12 d leaves a factor of 500 for that,
/// while every format mistake (a tilt of the wrong sign or as a strain, the bounding-box
/// bounds taken for the box, a swapped column) moves discs by 0.01 d or more.
const LENGTH: f64 = 1e-12;
/// Radii, in d. OVITO keeps its `Radius` property in single precision (its graphics type):
/// 0.5 and 0.7 come back within 2^-24 relative (4e-8 d). 1e-7 d; a wrong species is 0.2 d.
const RADIUS: f64 = 1e-7;
/// D2min, in d^2. numpy sums the residuals |w - E d0|^2 directly, jamflow as
/// sum |w|^2 - tr(X Y^-1 X^T); both over 10-20 neighbors with |w| up to 1 d at an event, so
/// they differ by rounding of sums of order 1-10 d^2 (1e-15 relative). 1e-10 d^2 allows that
/// and catches a wrong cutoff, lattice or neighbor set (differences of 1e-3 d^2 and more).
const D2MIN: f64 = 1e-10;
/// CSV values, relative. pandas' default C parser (`float_precision=None`) is documented as
/// not always correctly rounded; it is within one ulp (1.1e-16 relative) of the exact double.
/// Two ulp, 4.5e-16: a value written with too few digits (6 significant: 1e-7) fails.
const CSV: f64 = 4.5e-16;

/// The AQS run: N = 64, dgamma = 1e-2 for 60 steps, so the tilt passes 1/2 at step 51 and
/// the box flips; events occur from step 2 on at this step size (eps_D set explicitly: the default
/// grows as dgamma^3 and at 1e-2 would count none; this tier checks the file formats).
const AQS: &str = "[system]\nn = 64\nphi = 0.9\nseed = 3\n\n[aqs]\nsteps = 60\ndgamma = 1e-2\n\
                   dissipation_threshold = 1e-6\n\n\
                   [output]\ncheckpoint_every = 20\ndump_every = 1\nsnapshot_every = 1\n\n\
                   [chi4]\nenabled = true\n";
/// The walled MD run: 64 mobile discs in a gap of 8 d.
const MD_WALLS: &str = "[system]\nn = 64\nphi = 0.9\nseed = 4\n\n[md]\nstrain_rate = 1e-2\n\
                        steps = 400\n\n[walls]\ngap = 8.0\nthickness = 3.0\n\n[output]\n\
                        sample_every = 50\nsnapshot_every = 100\ncheckpoint_every = 200\n\
                        profile_bins = 4\n";
/// The Lees-Edwards MD run (a tilted sphere data file).
const MD_LE: &str = "[system]\nn = 64\nphi = 0.9\nseed = 5\n\n[md]\nboundary = \"lees-edwards\"\n\
                     strain_rate = 1e-2\nsteps = 400\n\n[output]\nsample_every = 50\n\
                     snapshot_every = 100\ncheckpoint_every = 200\nprofile_bins = 4\n";
/// The sweep: two seeds at two phi, AQS (init only: signac reads the workspace, not runs).
const SWEEP: &str = "[grid]\nprotocol = \"aqs\"\nn = 32\nphi = [0.86, 0.9]\nseed = [1, 2]\n\n\
                     [base.aqs]\nsteps = 10\n";

/// The reader-side script, beside this file.
const SCRIPT: &str = include_str!("round_trip.py");

/// A data file as jamflow reads it: cell (lx, ly, xy), types and positions in id order.
fn structure(st: &State, types: Vec<u32>) -> Value {
    let c = &st.cell;
    json!({
        "cell": [c.lx, c.ly, c.tilt_length()],
        "types": types,
        "pos": st.pos.iter().map(|p| [p.x, p.y]).collect::<Vec<_>>(),
    })
}

fn names<R>(schema: &jamflow::run::table::Schema<R>) -> Vec<&'static str> {
    schema.names().collect()
}

/// Runs the tier.
pub fn run(cx: &mut Ctx) -> Result<()> {
    let root = cx.file("tr");
    if root.exists() {
        std::fs::remove_dir_all(&root).with_context(|| format!("clearing {}", root.display()))?;
    }
    std::fs::create_dir_all(&root)?;

    // the AQS run, and jamflow's box of every step, replayed from the starting minimum
    let aqs_dir = root.join("aqs");
    let spec = AqsSpec::parse(Path::new("TR aqs"), AQS)?;
    jamflow::run::aqs::run(&spec, &aqs_dir, false, &mut Quiet)?;
    let initial = read_data(&aqs_dir.join("initial.data"))?;
    let mut cell = initial.cell;
    let mut flips = 0i64;
    let mut frames = vec![json!([0, cell.lx, cell.ly, cell.tilt_length(), 0])];
    for step in 1..=spec.aqs.steps {
        flips += cell.shear(spec.aqs.dgamma);
        frames.push(json!([step, cell.lx, cell.ly, cell.tilt_length(), flips]));
    }
    if flips == 0 {
        bail!("TR: the AQS run must cross a box flip");
    }
    let aqs_types = |st: &State| st.species.iter().map(|s| s.lammps_type()).collect();
    let mut aqs_files = serde_json::Map::new();
    for name in ["initial.data", "final.data"] {
        let st = read_data(&aqs_dir.join(name))?;
        aqs_files.insert(name.into(), structure(&st, aqs_types(&st)));
    }

    // the MD runs
    let mut data = vec![json!(["AQS", {"dir": s(&aqs_dir), "atomic": true, "files": aqs_files}])];
    let mut tables = vec![json!({
        "case": "AQS",
        "dir": s(&aqs_dir),
        "n": initial.len(),
        "schemas": {
            "observables.csv": names(&columns::OBSERVABLES),
            "events.csv": names(&columns::EVENTS),
            "snapshots/index.csv": names(&columns::SNAPSHOT_INDEX),
            "chi4.csv": names(&columns::CHI4_TABLE),
            "chi4_peaks.csv": names(&columns::CHI4_PEAKS),
        },
    })];
    for (case, text) in [("MD walls", MD_WALLS), ("MD Lees-Edwards", MD_LE)] {
        let dir = root.join(case.replace(' ', "_"));
        let spec = MdSpec::parse(Path::new(case), text)?;
        jamflow::run::md::run(&spec, &dir, false, &mut Quiet)?;
        let mut files = serde_json::Map::new();
        for name in ["initial.data", "final.data"] {
            let d = read_md_data(&dir.join(name))?;
            // ids run mobile, bottom wall, top wall: the sphere type of each group
            let types = (0..d.state.len())
                .map(|i| {
                    let group = if i < d.n_mobile {
                        0
                    } else if i < d.n_mobile + d.n_bottom {
                        1
                    } else {
                        2
                    };
                    jamflow::io::lammps::sphere_type(d.state.species[i], group)
                })
                .collect();
            files.insert(name.into(), structure(&d.state, types));
        }
        data.push(json!([case, {"dir": s(&dir), "atomic": false, "files": files}]));
        tables.push(json!({
            "case": case,
            "dir": s(&dir),
            "n": spec.system.n,
            "schemas": {
                "observables.csv": names(&columns::MD_OBSERVABLES),
                "profile.csv": names(&columns::PROFILE),
                "snapshots/index.csv": names(&columns::SNAPSHOT_INDEX),
            },
        }));
    }

    // the sweep workspace
    let ws = root.join("ws");
    let sweep = SweepSpec::parse(Path::new("TR sweep"), SWEEP)?;
    workspace::init(&sweep, &ws, Path::new("jamflow"))?;
    let jobs: Vec<Value> = workspace::jobs(&ws)?
        .iter()
        .map(|j| json!({"id": j.id, "statepoint": j.point.statepoint()}))
        .collect();
    if jobs.len() != sweep.points().len() {
        bail!(
            "TR: jamflow lists {} jobs of {} points",
            jobs.len(),
            sweep.points().len()
        );
    }

    let want = json!({
        "aqs": {
            "dir": s(&aqs_dir),
            "n": initial.len(),
            "types": aqs_types(&initial),
            "radius": initial.radius,
            "dgamma": spec.aqs.dgamma,
            "cutoff": spec.event_dump.d2min_cutoff,
            "flips": flips,
            "frames": frames,
        },
        "data": data,
        "tables": tables,
        "signac": {"ws": s(&ws), "jobs": jobs},
    });
    let expected = root.join("expected.json");
    std::fs::write(&expected, serde_json::to_string(&want)?)?;
    let script = root.join("round_trip.py");
    std::fs::write(&script, SCRIPT)?;
    let rows_path = root.join("rows.json");
    let out = Command::new(&cx.py)
        .arg(&script)
        .arg(&expected)
        .arg(&rows_path)
        .env("QT_QPA_PLATFORM", "offscreen")
        .output()
        .context("running round_trip.py")?;
    if !out.status.success() {
        bail!(
            "round_trip.py failed:\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let rows = read_json(&rows_path)?;
    for r in rows.as_array().context("rows.json: a list")? {
        let f = |k: &str| r[k].as_f64().unwrap_or(f64::NAN);
        let tolerance = match r["tol"].as_str() {
            Some("exact") => EXACT,
            Some("length") => LENGTH,
            Some("radius") => RADIUS,
            Some("d2min") => D2MIN,
            Some("csv") => CSV,
            t => bail!("round_trip.py: unknown tolerance {t:?}"),
        };
        let (case, quantity) = (
            r["case"].as_str().unwrap_or(""),
            r["quantity"].as_str().unwrap_or(""),
        );
        if r["expect_fail"].as_bool() == Some(true) {
            // the self-check: this row compares with a wrong expectation and must fail; the
            // jamflow column holds its difference, the LAMMPS column its tolerance
            let d = f("difference");
            let failed = d.is_nan() || d > tolerance;
            cx.check(Check {
                tier: "TR",
                case,
                quantity: &format!("must exceed its tolerance: {quantity}"),
                jamflow: f("difference"),
                lammps: tolerance,
                difference: if failed { 0.0 } else { 1.0 },
                tolerance: 0.0,
            });
            continue;
        }
        cx.check(Check {
            tier: "TR",
            case,
            quantity,
            jamflow: f("jamflow"),
            lammps: f("tool"),
            difference: f("difference"),
            tolerance,
        });
    }
    Ok(())
}
