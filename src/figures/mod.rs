//! The paper's figures as PNG and SVG (plotters): figures 1-6 from analyzed runs
//! ([`quasistatic`]); figures 7-8 from the runs' chi4.json ([`chi4`]).

pub mod chi4;
pub mod panel;
pub mod quasistatic;

use crate::analysis::scaling::{read_analyses, scaling, state_points};
use crate::error::{Error, Result};
use crate::io::write_atomic;
use panel::DrawResult;
use plotters::coord::Shift;
use plotters::prelude::*;
use quasistatic::FigureData;
use std::path::{Path, PathBuf};

/// Pixel size of every figure (two panels).
pub const SIZE: (u32, u32) = (900, 1100);
/// Pixel size of side-by-side figures (fig. 2).
pub const WIDE: (u32, u32) = (1300, 560);

/// The analysis directories under `dirs`: each dir that holds an analysis.json, else its
/// immediate subdirectories that do (the layout `jamflow analyze --out DIR` writes).
pub fn find_analyses(dirs: &[PathBuf]) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for d in dirs {
        if d.join("analysis.json").exists() {
            out.push(d.clone());
        } else if let Ok(rd) = std::fs::read_dir(d) {
            let mut sub: Vec<PathBuf> = rd
                .flatten()
                .map(|e| e.path())
                .filter(|p| p.join("analysis.json").exists())
                .collect();
            sub.sort();
            out.extend(sub);
        }
    }
    out
}

/// Reads the analyses in `dirs` (see [`find_analyses`]) and the scaling analysis of them.
pub fn load(dirs: &[PathBuf]) -> Result<FigureData> {
    let found = find_analyses(dirs);
    if found.is_empty() {
        return Err(Error::invalid(
            "analysis",
            dirs.iter()
                .map(|d| d.display().to_string())
                .collect::<Vec<_>>()
                .join(", "),
            "no analysis.json there or one level below: run `jamflow analyze` first",
        ));
    }
    let runs = read_analyses(&found)?;
    let scaling = scaling(state_points(&runs));
    Ok(FigureData { runs, scaling })
}

fn draw_err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::io(path, std::io::Error::other(e.to_string()))
}

/// Draws one figure into `out/<name>.png` and `out/<name>.svg`, each written atomically.
pub fn save(
    out: &Path,
    name: &str,
    size: (u32, u32),
    png: impl Fn(&DrawingArea<BitMapBackend, Shift>) -> DrawResult,
    svg: impl Fn(&DrawingArea<SVGBackend, Shift>) -> DrawResult,
) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let p = out.join(format!("{name}.png"));
    // the bitmap backend picks its encoder from the extension: keep .png on the temp file
    let tmp = out.join(format!(".{name}.{}.tmp.png", std::process::id()));
    {
        let root = BitMapBackend::new(&tmp, size).into_drawing_area();
        png(&root).map_err(|e| draw_err(&p, e))?;
        root.present().map_err(|e| draw_err(&p, e))?;
    }
    std::fs::rename(&tmp, &p).map_err(|e| Error::io(&p, e))?;
    let s = out.join(format!("{name}.svg"));
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
        svg(&root).map_err(|e| draw_err(&s, e))?;
        root.present().map_err(|e| draw_err(&s, e))?;
    }
    write_atomic(&s, text.as_bytes())?;
    Ok(vec![p, s])
}

/// Draws figures 1-6 of `d` into `out`; returns the files written.
pub fn draw_all(d: &FigureData, out: &Path) -> Result<Vec<PathBuf>> {
    use quasistatic::*;
    let mut files = Vec::new();
    files.extend(save(
        out,
        "fig1_stress_strain",
        SIZE,
        |r| fig1(r, d),
        |r| fig1(r, d),
    )?);
    files.extend(save(
        out,
        "fig2_yield_stress",
        WIDE,
        |r| fig2(r, d),
        |r| fig2(r, d),
    )?);
    files.extend(save(out, "fig3_g", SIZE, |r| fig3(r, d), |r| fig3(r, d))?);
    files.extend(save(out, "fig4_z", SIZE, |r| fig4(r, d), |r| fig4(r, d))?);
    files.extend(save(
        out,
        "fig5_stress_drops",
        SIZE,
        |r| fig5(r, d),
        |r| fig5(r, d),
    )?);
    files.extend(save(
        out,
        "fig6_branches",
        SIZE,
        |r| fig6(r, d),
        |r| fig6(r, d),
    )?);
    // figures 7 and 8 from the runs that have a chi4.json (`jamflow chi4`)
    let mut with_chi4 = Vec::new();
    for (_, a) in &d.runs {
        let p = a.run.dir.join("chi4.json");
        if p.exists() {
            // the packing fraction of the box, to the digits of a state point
            let label = format!("φ = {}", (a.run.phi * 1e4).round() / 1e4);
            with_chi4.push((label, crate::analysis::chi4::Chi4Result::read(&p)?));
        }
    }
    files.extend(chi4::draw_grouped(out, None, &with_chi4)?);
    Ok(files)
}
