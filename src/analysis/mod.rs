//! Analysis of AQS runs: elastic branches and plastic events, and the statistics with honest
//! error bars that the paper's quantities need. Pure functions of recorded series; nothing
//! here touches the engine.

pub mod branches;
pub mod chi4;
pub mod d2min;
pub mod distribution;
pub mod fit;
pub mod paper;
pub mod rundata;
pub mod scaling;
pub mod stats;
pub mod steady;
pub mod summary;
