//! The integration tests: one binary (as ripgrep does), one module per area, and the helpers
//! they share in `util`. Tests that need an outside program (row, the LAMMPS venv, a Python
//! package) are `#[ignore = "needs ..."]`; the LAMMPS ones are named `lammps_*`, so CI runs
//! them by name once `.venv` exists: `cargo test --release --test it -- --ignored lammps_`.

mod analysis;
mod chi4;
mod cli;
mod layers;
mod md;
mod md_chi4;
mod md_config;
mod newcomer;
mod newton;
mod order;
mod physics;
mod potential;
mod safety;
mod sweep;
mod util;
