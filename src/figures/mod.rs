//! The paper's figures as PNG and SVG (plotters): figures 1-6 from analyzed runs
//! ([`quasistatic`]); figures 7-8 from the runs' chi4.json ([`chi4`]); figures 9-10 from MD
//! runs' chi4.json ([`md`]).

pub mod chi4;
pub mod md;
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

/// Reads the analyses in `dirs` (see [`find_analyses`]) and the scaling analysis of them,
/// with the analyses in `phi_c_only` counted for phi_c(L) only (not drawn).
pub fn load(dirs: &[PathBuf], phi_c_only: &[PathBuf]) -> Result<FigureData> {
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
    let extra = read_analyses(&find_analyses(phi_c_only))?;
    let scaling = scaling(state_points(&runs), &state_points(&extra));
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

/// Draws figures 1-8 of `d` into `out`; returns the files written.
pub fn draw_all(d: &FigureData, out: &Path) -> Result<Vec<PathBuf>> {
    draw_all_with_md(d, out, &[])
}

/// Draws figures 1-8 of `d` and, from the MD run directories under `md_dirs` (each with
/// chi4.json, see [`md::find_md_runs`]), figures 9-10 into `out`; returns the files written.
pub fn draw_all_with_md(d: &FigureData, out: &Path, md_dirs: &[PathBuf]) -> Result<Vec<PathBuf>> {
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
    for (dir, a) in &d.runs {
        if let Some(p) = chi4_of(dir, a) {
            // the packing fraction of the box, to the digits of a state point
            let label = format!("φ = {}", (a.run.phi * 1e4).round() / 1e4);
            with_chi4.push((label, crate::run::chi4::read(&p)?));
        }
    }
    files.extend(chi4::draw_grouped(out, None, &with_chi4)?);
    if !md_dirs.is_empty() {
        let points = md::paper_damping(&md::load_md(md_dirs)?);
        // phi to 4 decimals: analyses carry float noise (0.8599999999999997)
        let aqs: Vec<(String, crate::observables::chi4::Chi4Result)> = d
            .runs
            .iter()
            .filter_map(|(dir, a)| {
                let phi = (a.run.phi * 1e4).round() / 1e4;
                chi4_of(dir, a)
                    .map(|p| crate::run::chi4::read(&p).map(|r| (format!("φ = {phi}"), r)))
            })
            .collect::<Result<_>>()?;
        files.extend(md::draw_md(out, &points, &aqs_groups(&aqs)?)?);
    }
    Ok(files)
}

/// The chi4.json of the run analysed in `dir`: beside its analysis.json (compact results,
/// `cargo xtask paper --full --export`), else in the run directory.
fn chi4_of(dir: &Path, a: &crate::analysis::summary::Analysis) -> Option<PathBuf> {
    [dir.join("chi4.json"), a.run.dir.join("chi4.json")]
        .into_iter()
        .find(|p| p.exists())
}

/// The AQS chi4 results merged per (label, N), sorted by N then label (figure 9's right
/// panel and figure 10's quasistatic limit).
fn aqs_groups(
    runs: &[(String, crate::observables::chi4::Chi4Result)],
) -> Result<Vec<(String, crate::observables::chi4::Chi4Result)>> {
    let mut groups: Vec<(String, usize, Vec<crate::observables::chi4::Chi4Result>)> = Vec::new();
    for (l, r) in runs {
        match groups.iter_mut().find(|g| &g.0 == l && g.1 == r.sums.n) {
            Some(g) => g.2.push(r.clone()),
            None => groups.push((l.clone(), r.sums.n, vec![r.clone()])),
        }
    }
    groups.sort_by(|a, b| a.1.cmp(&b.1).then(a.0.cmp(&b.0)));
    groups
        .into_iter()
        .map(|(l, _, rs)| Ok((l, crate::observables::chi4::Chi4Result::merge(&rs)?)))
        .collect()
}
