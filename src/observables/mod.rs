//! Observables the engine measures while it runs, as pure functions of configurations: the
//! event rule that segments a stress-strain curve, non-affine displacements and D2min, and the
//! overlap and chi4 sums of the paper's section "Dynamical correlations". No file I/O: the
//! run layer ([`crate::run`]) writes them and the analysis ([`crate::analysis`]) reads them.

pub mod chi4;
pub mod d2min;
pub mod events;
