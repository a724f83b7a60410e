//! The run directory: every file name jamflow writes into one, in one place.
//!
//! A run directory holds the run's own files ([`RUN_FILES`]), and may later receive the files
//! of `analyze`, `chi4` and of a sweep job ([`ADDED_FILES`], [`ADDED_PREFIXES`]). A directory
//! holding only those (and a `run.toml`) is a jamflow run directory.

/// The fully resolved spec, with the jamflow version.
pub const SPEC: &str = "run.toml";
/// One row per step (AQS) or per sample (MD).
pub const OBSERVABLES: &str = "observables.csv";
/// One row per plastic event (AQS).
pub const EVENTS: &str = "events.csv";
/// One row per plastic event located below the strain step (AQS with `aqs.locate_events`).
pub const INSTABILITIES: &str = "instabilities.csv";
/// The folder of position snapshots `pos_<step>.npy`.
pub const SNAPSHOTS: &str = "snapshots";
/// Snapshot index (step, strain, file), inside [`SNAPSHOTS`].
pub const SNAPSHOT_INDEX: &str = "snapshots/index.csv";
/// LAMMPS dump trajectory (AQS).
pub const DUMP: &str = "trajectory.lammpstrj";
/// One LAMMPS dump frame per plastic event, with non-affine displacements and D2min (AQS).
pub const EVENT_DUMP: &str = "events.lammpstrj";
/// The binned velocity profile (MD).
pub const PROFILE: &str = "profile.csv";
/// The checkpoint.
pub const CHECKPOINT: &str = "checkpoint.bin";
/// The run's wall time up to its checkpoint, over every invocation (beside the checkpoint,
/// not in it: a clock would make the checkpoint's bits differ between identical runs).
pub const WALL_TIME: &str = "wall_time.json";
/// The starting minimum (or the walled MD start).
pub const INITIAL: &str = "initial.data";
/// The final configuration.
pub const FINAL: &str = "final.data";
/// Held (flock) while a process writes the run.
pub const LOCK: &str = "job.lock";

/// chi4 result with its sums (in-run, or from `jamflow chi4`).
pub const CHI4_JSON: &str = "chi4.json";
/// chi4(a, gamma), one row per (window, a).
pub const CHI4_TABLE: &str = "chi4.csv";
/// Peaks a*(gamma), h(gamma), xi per window.
pub const CHI4_PEAKS: &str = "chi4_peaks.csv";
/// The analysis of `jamflow analyze`.
pub const ANALYSIS: &str = "analysis.json";
/// A run's stress trace beside its compact results ([`crate::run::columns::STRESS_STRAIN`]).
pub const STRESS_STRAIN: &str = "stress_strain.csv";
/// The scaling fits of `jamflow scaling`.
pub const SCALING: &str = "scaling.json";

/// signac's state point file of a sweep job.
pub const STATEPOINT: &str = "signac_statepoint.json";
/// The marker of a finished sweep job, written last.
pub const DONE: &str = "done.json";
/// The error of a failed sweep job.
pub const ERROR: &str = "error.txt";
/// The job's stderr under `jamflow sweep run`.
pub const LOG: &str = "job.log";

/// A sweep workspace's folder of job directories, inside the workspace root.
pub const WORKSPACE: &str = "workspace";
/// row's workflow, at a sweep workspace's root.
pub const WORKFLOW: &str = "workflow.toml";

/// Files of an exported LAMMPS job directory (`jamflow export-lammps`).
pub mod lammps_job {
    /// The starting configuration.
    pub const START: &str = "start.data";
    /// The top deck: `lmp -in job.in` from the directory.
    pub const DECK: &str = "job.in";
    /// LAMMPS's per-step CSV (aqs.in's columns).
    pub const CSV: &str = "aqs.csv";
    /// LAMMPS's final configuration.
    pub const FINAL: &str = "final.data";
    /// The decks the job runs, copies of `lammps-inputs/`.
    pub const DECKS: [&str; 5] = [
        "aqs.in",
        "aqsrow.in",
        "common.in",
        "hertzian.in",
        "minstats.in",
    ];
}

/// What a run itself writes at the top of its directory (AQS and MD together).
pub const RUN_FILES: &[&str] = &[
    SPEC,
    OBSERVABLES,
    EVENTS,
    INSTABILITIES,
    SNAPSHOTS,
    DUMP,
    EVENT_DUMP,
    PROFILE,
    CHECKPOINT,
    WALL_TIME,
    INITIAL,
    FINAL,
    LOCK,
    CHI4_JSON,
    CHI4_TABLE,
    CHI4_PEAKS,
];

/// What `analyze`, `chi4`, a sweep job or an imported LAMMPS job add to a run directory.
pub const ADDED_FILES: &[&str] = &[
    ANALYSIS,
    SCALING,
    STATEPOINT,
    DONE,
    ERROR,
    LOG,
    lammps_job::START,
    lammps_job::DECK,
    lammps_job::CSV,
    lammps_job::DECKS[0],
    lammps_job::DECKS[1],
    lammps_job::DECKS[2],
    lammps_job::DECKS[3],
    lammps_job::DECKS[4],
    "log.lammps",
];

/// Name prefixes of added files: `analyze`'s histogram tables and the figures.
pub const ADDED_PREFIXES: &[&str] = &["hist_", "fig"];

/// The snapshot file of `step`, inside [`SNAPSHOTS`].
pub fn snapshot_name(step: u64) -> String {
    format!("pos_{step:08}.npy")
}

/// True if `name` (a file name inside [`SNAPSHOTS`]) is one jamflow writes there.
pub fn is_snapshot_file(name: &str) -> bool {
    name == "index.csv"
        || (name.starts_with("pos_") && name.ends_with(".npy"))
        || name.ends_with(".tmp")
}

/// True if `name` (a file name at the top of a run directory) is one jamflow writes there.
pub fn is_jamflow_file(name: &str) -> bool {
    RUN_FILES.contains(&name)
        || ADDED_FILES.contains(&name)
        || ADDED_PREFIXES.iter().any(|p| name.starts_with(p))
        || name.ends_with(".tmp")
}
