//! The paper's figures, drawn with plotters as PNG and SVG.

pub mod chi4;
