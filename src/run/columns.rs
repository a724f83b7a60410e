//! The column list of every table a run writes: each generates the table's header and rows
//! (and names the columns its readers take), so the schema is written once.

use super::table::{Schema, Value};
use crate::column;
use crate::observables::events::Instability;
use crate::protocol::aqs::{Event, Sample};
use crate::protocol::md::{MdSample, ProfileBin};

/// `observables.csv` of an AQS run: one row per minimum (step 0: the starting minimum).
pub static OBSERVABLES: Schema<Sample> = Schema {
    columns: &[
        column!("step", |s| Value::Int(s.step)),
        column!("strain", |s| Value::Real(s.strain)),
        column!("energy", |s| Value::Real(s.energy)),
        column!("pressure", |s| Value::Real(s.pressure)),
        column!("shear_stress", |s| Value::Real(s.shear_stress)),
        column!("pxx", |s| Value::Real(s.pxx)),
        column!("pyy", |s| Value::Real(s.pyy)),
        column!("contacts", |s| Value::Int(s.contacts as u64)),
        column!("z", |s| Value::Real(s.z)),
        column!("z_nr", |s| Value::Real(s.z_nr)),
        column!("rattlers", |s| Value::Int(s.rattlers as u64)),
        column!("iterations", |s| Value::Int(s.iterations)),
        column!("force_evals", |s| Value::Int(s.force_evals)),
        column!("residual_force", |s| Value::Real(s.residual_force)),
        column!("converged", |s| Value::Flag(s.converged)),
        column!("born_modulus", |s| Value::Real(s.response.born_modulus)),
        column!("shear_modulus", |s| Value::Real(s.response.shear_modulus)),
        column!("lowest_eigenvalue", |s| Value::Real(
            s.response.lowest_eigenvalue
        )),
    ],
};

/// One row of `stress_strain.csv`: a minimum's strain and shear stress.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StressStrainRow {
    /// The step (0: the starting minimum).
    pub step: u64,
    /// The strain gamma = step dgamma.
    pub strain: f64,
    /// The shear stress sigma_xy of the minimum, in k (the `shear_stress` of
    /// `observables.csv`).
    pub shear_stress: f64,
}

/// `stress_strain.csv`: the stress trace of a run kept where its `observables.csv` is not
/// (the compact results `cargo xtask paper --export` commits), for figure 1.
pub static STRESS_STRAIN: Schema<StressStrainRow> = Schema {
    columns: &[
        column!("step", |r| Value::Int(r.step)),
        column!("strain", |r| Value::Real(r.strain)),
        column!("shear_stress", |r| Value::Real(r.shear_stress)),
    ],
};

/// `events.csv` of an AQS run: one row per plastic event (a step with D > eps_D,
/// [`crate::observables::events`]). The header is the table's schema, which every
/// checkpoint records: a run checkpointed under the old rule's header
/// (`step,strain,stress_drop,energy_drop,moved`) is refused on resume, and `analyze`
/// recomputes an older run's events from its `observables.csv` (`max_nonaffine` unknown).
pub static EVENTS: Schema<Event> = Schema {
    columns: &[
        column!("step", |e| Value::Int(e.step)),
        column!("strain", |e| Value::Real(e.strain)),
        column!("stress_drop", |e| Value::Real(e.stress_drop)),
        column!("energy_drop", |e| Value::Real(e.energy_drop)),
        column!("dissipation", |e| Value::Real(e.dissipation)),
        column!("raises_stress", |e| Value::Flag(e.raises_stress)),
        column!("max_nonaffine", |e| Value::Real(e.max_nonaffine)),
        column!("moved", |e| Value::MaybeInt(e.moved.map(|m| m as u64))),
    ],
};

/// `instabilities.csv` of an AQS run with `aqs.locate_events`: one row per event of
/// `events.csv` (the same `step`), its instability bracketed to 1e-3 dgamma
/// ([`crate::protocol::instability`]). A table of its own, so that `events.csv` keeps one
/// header (and the checkpoints of runs without location keep resuming).
pub static INSTABILITIES: Schema<Instability> = Schema {
    columns: &[
        column!("step", |i| Value::Int(i.step)),
        column!("located", |i| Value::Flag(i.located)),
        column!("strain_before", |i| Value::Real(i.before.strain)),
        column!("stress_before", |i| Value::Real(i.before.stress)),
        column!("energy_before", |i| Value::Real(i.before.energy)),
        column!("strain_after", |i| Value::Real(i.after.strain)),
        column!("stress_after", |i| Value::Real(i.after.stress)),
        column!("energy_after", |i| Value::Real(i.after.energy)),
        column!("dissipation", |i| Value::Real(i.dissipation)),
        column!("eigenvalue_start", |i| Value::Real(i.eigenvalue_start)),
        column!("eigenvalue_before", |i| Value::Real(i.eigenvalue_before)),
        column!("trials", |i| Value::Int(i.trials)),
        column!("force_evals", |i| Value::Int(i.force_evals)),
    ],
};

/// `observables.csv` of an MD run: one row per output interval.
pub static MD_OBSERVABLES: Schema<MdSample> = Schema {
    columns: &[
        column!("step", |s| Value::Int(s.step)),
        column!("time", |s| Value::Real(s.time)),
        column!("strain", |s| Value::Real(s.strain)),
        column!("shear_stress_wall", |s| Value::Real(s.shear_stress_wall)),
        column!("shear_stress_bottom", |s| Value::Real(
            s.shear_stress_bottom
        )),
        column!("normal_stress_wall", |s| Value::Real(s.normal_stress_wall)),
        column!("shear_stress_virial", |s| Value::Real(
            s.shear_stress_virial
        )),
        column!("pressure", |s| Value::Real(s.pressure)),
        column!("pxx", |s| Value::Real(s.pxx)),
        column!("pyy", |s| Value::Real(s.pyy)),
        column!("kinetic_energy", |s| Value::Real(s.kinetic_energy)),
        column!("potential_energy", |s| Value::Real(s.potential_energy)),
        column!("contacts", |s| Value::Real(s.contacts)),
        column!("z", |s| Value::Real(s.z)),
        column!("power_injected", |s| Value::Real(s.power_injected)),
        column!("power_dissipated", |s| Value::Real(s.power_dissipated)),
        column!("work_injected", |s| Value::Real(s.work_injected)),
        column!("work_dissipated", |s| Value::Real(s.work_dissipated)),
    ],
};

/// `profile.csv` of an MD run.
pub static PROFILE: Schema<ProfileBin> = Schema {
    columns: &[
        column!("step", |r| Value::Int(r.step)),
        column!("strain", |r| Value::Real(r.strain)),
        column!("bin", |r| Value::Int(r.bin as u64)),
        column!("y", |r| Value::Real(r.y)),
        column!("vx", |r| Value::Real(r.vx)),
        column!("samples", |r| Value::Int(r.samples)),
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
        column!("step", |r| Value::Int(r.step)),
        column!("strain", |r| Value::Real(r.strain)),
        column!("file", |r| Value::Text(&r.file)),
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
        column!("lag", |r| Value::Int(r.lag as u64)),
        column!("gamma", |r| Value::Real(r.gamma)),
        column!("samples", |r| Value::Int(r.samples)),
        column!("a", |r| Value::Real(r.a)),
        column!("q_mean", |r| Value::Real(r.q_mean)),
        column!("chi4", |r| Value::Real(r.chi4)),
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
    /// xi = sqrt(h) (h counts correlated discs).
    pub xi: f64,
    /// xi / L = sqrt(h / N).
    pub xi_over_l: f64,
    /// a* at an edge of the a grid.
    pub peak_at_edge: bool,
}

/// `chi4_peaks.csv`.
pub static CHI4_PEAKS: Schema<Chi4PeakRow> = Schema {
    columns: &[
        column!("lag", |r| Value::Int(r.lag as u64)),
        column!("gamma", |r| Value::Real(r.gamma)),
        column!("samples", |r| Value::Int(r.samples)),
        column!("a_star", |r| Value::Real(r.a_star)),
        column!("h", |r| Value::Real(r.h)),
        column!("h_over_n", |r| Value::Real(r.h_over_n)),
        column!("gamma_over_dgamma_avg", |r| Value::Maybe(
            r.gamma_over_dgamma_avg
        )),
        column!("xi", |r| Value::Real(r.xi)),
        column!("xi_over_l", |r| Value::Real(r.xi_over_l)),
        column!("peak_at_edge", |r| Value::Flag(r.peak_at_edge)),
    ],
};
