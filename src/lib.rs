//! # jamflow
//!
//! Shear flow of soft frictionless discs near the jamming transition, after Heussinger,
//! Chaudhuri and Barrat, Soft Matter 2010: a 50:50 mixture of discs of radii 0.5 and 0.7
//! with harmonic contacts E = k (r - r_c)^2 for r < r_c = r_i + r_j, in a Lees-Edwards box,
//! driven by athermal quasistatic shear.
//!
//! Units: length d (the small diameter), energy k d^2, so forces are in k d and 2D stresses
//! (energy per area) in k.
//!
//! Data flows one way: [`protocol::prepare`] makes a [`state::State`], [`system::System`]
//! bundles it with a [`neighbor::Neighbors`] list and a [`potential::PairPotential`],
//! [`minimize`] relaxes it, [`protocol::aqs`] strains it and writes a run directory through
//! [`io`]. LAMMPS conventions live only in [`io::lammps`].

#![warn(missing_docs)]
// `!(x > 0.0)` is deliberate throughout: it rejects NaN along with the out-of-range values.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod analysis;
pub mod cell;
pub mod contacts;
pub mod error;
#[cfg(feature = "cli")]
pub mod figures;
pub mod force;
pub mod hessian;
pub mod io;
pub mod minimize;
pub mod neighbor;
pub mod observables;
pub mod pair;
pub mod potential;
pub mod protocol;
pub mod run;
pub mod state;
pub mod sweep;
pub mod system;
pub mod vec2;

pub use error::{Error, Result};
