//! The column list of every table a run writes: each generates the table's header and rows
//! (and names the columns its readers take), so the schema is written once.

use super::table::{Column, Schema, Value};
use crate::protocol::aqs::{Event, Sample};
use crate::protocol::md::{MdSample, ProfileBin};

/// `observables.csv` of an AQS run: one row per minimum (step 0: the starting minimum).
pub static OBSERVABLES: Schema<Sample> = Schema {
    columns: &[
        Column {
            name: "step",
            value: |s| Value::Int(s.step),
        },
        Column {
            name: "strain",
            value: |s| Value::Real(s.strain),
        },
        Column {
            name: "energy",
            value: |s| Value::Real(s.energy),
        },
        Column {
            name: "pressure",
            value: |s| Value::Real(s.pressure),
        },
        Column {
            name: "shear_stress",
            value: |s| Value::Real(s.shear_stress),
        },
        Column {
            name: "pxx",
            value: |s| Value::Real(s.pxx),
        },
        Column {
            name: "pyy",
            value: |s| Value::Real(s.pyy),
        },
        Column {
            name: "contacts",
            value: |s| Value::Int(s.contacts as u64),
        },
        Column {
            name: "z",
            value: |s| Value::Real(s.z),
        },
        Column {
            name: "z_nr",
            value: |s| Value::Real(s.z_nr),
        },
        Column {
            name: "rattlers",
            value: |s| Value::Int(s.rattlers as u64),
        },
        Column {
            name: "iterations",
            value: |s| Value::Int(s.iterations),
        },
        Column {
            name: "force_evals",
            value: |s| Value::Int(s.force_evals),
        },
        Column {
            name: "residual_force",
            value: |s| Value::Real(s.residual_force),
        },
        Column {
            name: "converged",
            value: |s| Value::Flag(s.converged),
        },
        Column {
            name: "born_modulus",
            value: |s| Value::Real(s.response.born_modulus),
        },
        Column {
            name: "shear_modulus",
            value: |s| Value::Real(s.response.shear_modulus),
        },
        Column {
            name: "lowest_eigenvalue",
            value: |s| Value::Real(s.response.lowest_eigenvalue),
        },
    ],
};

/// `events.csv` of an AQS run: one row per plastic event.
pub static EVENTS: Schema<Event> = Schema {
    columns: &[
        Column {
            name: "step",
            value: |e| Value::Int(e.step),
        },
        Column {
            name: "strain",
            value: |e| Value::Real(e.strain),
        },
        Column {
            name: "stress_drop",
            value: |e| Value::Real(e.stress_drop),
        },
        Column {
            name: "energy_drop",
            value: |e| Value::Real(e.energy_drop),
        },
        Column {
            name: "moved",
            value: |e| Value::MaybeInt(e.moved.map(|m| m as u64)),
        },
    ],
};

/// `observables.csv` of an MD run: one row per output interval.
pub static MD_OBSERVABLES: Schema<MdSample> = Schema {
    columns: &[
        Column {
            name: "step",
            value: |s| Value::Int(s.step),
        },
        Column {
            name: "time",
            value: |s| Value::Real(s.time),
        },
        Column {
            name: "strain",
            value: |s| Value::Real(s.strain),
        },
        Column {
            name: "shear_stress_wall",
            value: |s| Value::Real(s.shear_stress_wall),
        },
        Column {
            name: "shear_stress_bottom",
            value: |s| Value::Real(s.shear_stress_bottom),
        },
        Column {
            name: "normal_stress_wall",
            value: |s| Value::Real(s.normal_stress_wall),
        },
        Column {
            name: "shear_stress_virial",
            value: |s| Value::Real(s.shear_stress_virial),
        },
        Column {
            name: "pressure",
            value: |s| Value::Real(s.pressure),
        },
        Column {
            name: "pxx",
            value: |s| Value::Real(s.pxx),
        },
        Column {
            name: "pyy",
            value: |s| Value::Real(s.pyy),
        },
        Column {
            name: "kinetic_energy",
            value: |s| Value::Real(s.kinetic_energy),
        },
        Column {
            name: "potential_energy",
            value: |s| Value::Real(s.potential_energy),
        },
        Column {
            name: "contacts",
            value: |s| Value::Real(s.contacts),
        },
        Column {
            name: "z",
            value: |s| Value::Real(s.z),
        },
        Column {
            name: "power_injected",
            value: |s| Value::Real(s.power_injected),
        },
        Column {
            name: "power_dissipated",
            value: |s| Value::Real(s.power_dissipated),
        },
        Column {
            name: "work_injected",
            value: |s| Value::Real(s.work_injected),
        },
        Column {
            name: "work_dissipated",
            value: |s| Value::Real(s.work_dissipated),
        },
    ],
};

/// `profile.csv` of an MD run.
pub static PROFILE: Schema<ProfileBin> = Schema {
    columns: &[
        Column {
            name: "step",
            value: |r| Value::Int(r.step),
        },
        Column {
            name: "strain",
            value: |r| Value::Real(r.strain),
        },
        Column {
            name: "bin",
            value: |r| Value::Int(r.bin as u64),
        },
        Column {
            name: "y",
            value: |r| Value::Real(r.y),
        },
        Column {
            name: "vx",
            value: |r| Value::Real(r.vx),
        },
        Column {
            name: "samples",
            value: |r| Value::Int(r.samples),
        },
    ],
};

/// One row of `snapshots/index.csv`.
#[derive(Clone, Debug, PartialEq)]
pub struct SnapshotRow {
    /// The step of the snapshot.
    pub step: u64,
    /// Its cumulative strain.
    pub strain: f64,
    /// Its file name inside `snapshots/`.
    pub file: String,
}

/// `snapshots/index.csv`.
pub static SNAPSHOT_INDEX: Schema<SnapshotRow> = Schema {
    columns: &[
        Column {
            name: "step",
            value: |r| Value::Int(r.step),
        },
        Column {
            name: "strain",
            value: |r| Value::Real(r.strain),
        },
        Column {
            name: "file",
            value: |r| Value::Text(&r.file),
        },
    ],
};

/// One row of `chi4.csv`: chi4 of one window length at one probing length.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Chi4Row {
    /// Window length in frames.
    pub lag: usize,
    /// Mean strain of the window.
    pub gamma: f64,
    /// Windows averaged.
    pub samples: u64,
    /// Probing length a, in d.
    pub a: f64,
    /// <Q(gamma, a)>.
    pub q_mean: f64,
    /// chi4(a, gamma).
    pub chi4: f64,
}

/// `chi4.csv`.
pub static CHI4_TABLE: Schema<Chi4Row> = Schema {
    columns: &[
        Column {
            name: "lag",
            value: |r| Value::Int(r.lag as u64),
        },
        Column {
            name: "gamma",
            value: |r| Value::Real(r.gamma),
        },
        Column {
            name: "samples",
            value: |r| Value::Int(r.samples),
        },
        Column {
            name: "a",
            value: |r| Value::Real(r.a),
        },
        Column {
            name: "q_mean",
            value: |r| Value::Real(r.q_mean),
        },
        Column {
            name: "chi4",
            value: |r| Value::Real(r.chi4),
        },
    ],
};

/// One row of `chi4_peaks.csv`: the peak of chi4 over a for one window length.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Chi4PeakRow {
    /// Window length in frames.
    pub lag: usize,
    /// Mean strain of the window.
    pub gamma: f64,
    /// Windows averaged.
    pub samples: u64,
    /// a*(gamma), in d.
    pub a_star: f64,
    /// h(gamma) = chi4(a*, gamma).
    pub h: f64,
    /// h / N.
    pub h_over_n: f64,
    /// gamma / dgamma_avg (absent without dgamma_avg).
    pub gamma_over_dgamma_avg: Option<f64>,
    /// xi = sqrt(h), in d.
    pub xi: f64,
    /// xi / L (absent without L).
    pub xi_over_l: Option<f64>,
    /// a* at an edge of the a grid.
    pub peak_at_edge: bool,
}

/// `chi4_peaks.csv`.
pub static CHI4_PEAKS: Schema<Chi4PeakRow> = Schema {
    columns: &[
        Column {
            name: "lag",
            value: |r| Value::Int(r.lag as u64),
        },
        Column {
            name: "gamma",
            value: |r| Value::Real(r.gamma),
        },
        Column {
            name: "samples",
            value: |r| Value::Int(r.samples),
        },
        Column {
            name: "a_star",
            value: |r| Value::Real(r.a_star),
        },
        Column {
            name: "h",
            value: |r| Value::Real(r.h),
        },
        Column {
            name: "h_over_n",
            value: |r| Value::Real(r.h_over_n),
        },
        Column {
            name: "gamma_over_dgamma_avg",
            value: |r| Value::Maybe(r.gamma_over_dgamma_avg),
        },
        Column {
            name: "xi",
            value: |r| Value::Real(r.xi),
        },
        Column {
            name: "xi_over_l",
            value: |r| Value::Maybe(r.xi_over_l),
        },
        Column {
            name: "peak_at_edge",
            value: |r| Value::Flag(r.peak_at_edge),
        },
    ],
};
