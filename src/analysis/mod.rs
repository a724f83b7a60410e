//! Analysis of run directories: elastic branches and plastic events, the statistics with
//! honest error bars that the paper's quantities need, scaling fits and chi4. Runs are read
//! through the run layer ([`crate::run`]); nothing here reaches back into the engine.

pub mod chi4;
pub mod distribution;
pub mod fit;
pub mod located;
pub mod md;
pub mod paper;
pub mod rundata;
pub mod scaling;
pub mod stats;
pub mod steady;
pub mod summary;
