//! The paper's figures 7 and 8: chi4 against the probing length a for several strain
//! windows gamma, and the peak height h / N against gamma / dgamma_avg. PNG and SVG.

use crate::error::{Error, Result};
use crate::figures::panel::{color, StateColors};
use crate::observables::chi4::Chi4Result;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// The strain windows of the paper's figure 7: gamma = (5, 20, 50, 200, 500, 2000) 1e-5.
pub const PAPER_GAMMAS: [f64; 6] = [5e-5, 2e-4, 5e-4, 2e-3, 5e-3, 2e-2];

/// One curve set of figure 8: a result and its legend label (e.g. "phi = 0.9, N = 900").
#[derive(Clone, Copy, Debug)]
pub struct Labeled<'a> {
    /// The legend text (figure 8: name phi and N, e.g. "φ = 0.9, N = 900").
    pub label: &'a str,
    /// The chi4 result (with dgamma_avg for the rescaled axis).
    pub result: &'a Chi4Result,
}

/// Pixel size of both PNGs and SVGs.
const SIZE: (u32, u32) = (1050, 650);

/// Draws figures 7 and 8 from per-run results labelled by state point (e.g. "φ = 0.9"):
/// figure 8 gets one curve per (label, N), its runs merged; figure 7 shows `fig7` if given,
/// else the merged group with the largest N. Returns the files written.
pub fn draw_grouped(
    dir: &Path,
    fig7: Option<Labeled<'_>>,
    runs: &[(String, Chi4Result)],
) -> Result<Vec<PathBuf>> {
    // (label, N) -> runs
    let mut groups: Vec<(String, usize, Vec<Chi4Result>)> = Vec::new();
    for (l, r) in runs {
        match groups.iter_mut().find(|g| g.0 == *l && g.1 == r.sums.n) {
            Some(g) => g.2.push(r.clone()),
            None => groups.push((l.clone(), r.sums.n, vec![r.clone()])),
        }
    }
    let mut merged: Vec<(String, String, Chi4Result)> = groups
        .into_iter()
        .map(|(l, n, rs)| Ok((format!("{l}, N = {n}"), l, Chi4Result::merge(&rs)?)))
        .collect::<Result<_>>()?;
    merged.sort_by(|x, y| x.2.sums.n.cmp(&y.2.sums.n).then(x.0.cmp(&y.0)));
    let fig8: Vec<Labeled> = merged
        .iter()
        .map(|(key, _, r)| Labeled {
            label: key,
            result: r,
        })
        .collect();
    // figure 7's title names N itself
    let Some((_, base, largest)) = merged.last() else {
        return Ok(Vec::new());
    };
    let fallback = Labeled {
        label: base,
        result: largest,
    };
    draw(dir, fig7.unwrap_or(fallback), &fig8)
}

/// Draws figure 7 from `fig7` (one run set, e.g. phi = 0.9) and figure 8 from `fig8` (one
/// entry per phi and N) into `dir` as `fig7_chi4.{png,svg}` and `fig8_h.{png,svg}`.
/// Returns the files written.
pub fn draw(dir: &Path, fig7: Labeled<'_>, fig8: &[Labeled<'_>]) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    let stem7 = dir.join("fig7_chi4");
    let stem8 = dir.join("fig8_h");
    for (stem, which) in [(&stem7, 7), (&stem8, 8)] {
        let png = stem.with_extension("png");
        let svg = stem.with_extension("svg");
        {
            let root = BitMapBackend::new(&png, SIZE).into_drawing_area();
            render(&root, which, fig7, fig8).map_err(|e| plot_error(&png, e))?;
            root.present().map_err(|e| plot_error(&png, e))?;
        }
        {
            let root = SVGBackend::new(&svg, SIZE).into_drawing_area();
            render(&root, which, fig7, fig8).map_err(|e| plot_error(&svg, e))?;
            root.present().map_err(|e| plot_error(&svg, e))?;
        }
        out.push(png);
        out.push(svg);
    }
    Ok(out)
}

fn render<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    which: u8,
    fig7: Labeled<'_>,
    fig8: &[Labeled<'_>],
) -> std::result::Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    // the legend goes in a column right of the plot, where no curve can hide it
    let (plot, side) = root.split_horizontally(SIZE.0 - LEGEND_WIDTH);
    let entries = if which == 7 {
        chi4_vs_a(&plot, fig7)?
    } else {
        h_vs_gamma(&plot, fig8)?
    };
    side_legend(&side, &entries)
}

/// Width of the legend column, in pixels.
const LEGEND_WIDTH: u32 = 260;

/// A legend entry's symbol.
#[derive(Clone, Copy)]
enum Mark {
    Line(RGBColor),
    Dot(RGBColor),
    Ring(RGBColor),
}

fn side_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[(String, Mark)],
) -> std::result::Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let font = ("sans-serif", 18).into_font().color(&BLACK);
    for (k, (text, mark)) in entries.iter().enumerate() {
        let y = 80 + 30 * k as i32;
        match *mark {
            Mark::Line(c) => {
                area.draw(&PathElement::new(vec![(6, y), (34, y)], c.stroke_width(3)))?
            }
            Mark::Dot(c) => area.draw(&Circle::new((20, y), 6, c.filled()))?,
            Mark::Ring(c) => area.draw(&Circle::new((20, y), 6, c.stroke_width(2)))?,
        }
        area.draw(&Text::new(text.clone(), (44, y - 9), font.clone()))?;
    }
    Ok(())
}

fn plot_error(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::io(
        path,
        std::io::Error::other(format!("drawing the figure: {e}")),
    )
}

/// Tick labels of a log axis: 1e-3, 0.01, 0.1, 1, 10, 100, 1e3.
fn log_label(v: &f64) -> String {
    let a = v.abs();
    if a == 0.0 {
        "0".into()
    } else if (1e-2..1e3).contains(&a) {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        let s = format!("{v:.0e}");
        s.replace("e-0", "e-")
    }
}

/// A log range that holds every value of `v` with a margin of `pad` (a factor).
fn log_range(v: impl Iterator<Item = f64>, pad: f64) -> (f64, f64) {
    let (lo, hi) = v
        .filter(|x| x.is_finite() && *x > 0.0)
        .fold((f64::INFINITY, 0.0f64), |(l, h), x| (l.min(x), h.max(x)));
    if !lo.is_finite() {
        return (1e-3, 1.0);
    }
    (lo / pad, hi * pad)
}

/// Indices of the windows nearest (in log gamma) to the paper's figure 7 windows; each
/// window once, and only within a factor 2 of the wanted gamma.
pub fn figure7_windows(r: &Chi4Result) -> Vec<usize> {
    let mut out: Vec<usize> = Vec::new();
    for g in PAPER_GAMMAS {
        let best = r
            .windows
            .iter()
            .enumerate()
            .map(|(k, w)| (k, (w.gamma.ln() - g.ln()).abs()))
            .min_by(|a, b| a.1.total_cmp(&b.1));
        if let Some((k, d)) = best {
            if d < 2f64.ln() && !out.contains(&k) {
                out.push(k);
            }
        }
    }
    out
}

type Entries = Vec<(String, Mark)>;

fn chi4_vs_a<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    fig: Labeled<'_>,
) -> std::result::Result<Entries, DrawingAreaErrorKind<DB::ErrorType>> {
    let mut entries = Entries::new();
    let r = fig.result;
    let picks = figure7_windows(r);
    let a = &r.sums.a;
    // a little room on both sides, so that the end ticks (1e-3, 1) get their labels
    let (x0, x1) = (a[0] / 1.15, a[a.len() - 1] * 1.15);
    let ys = picks
        .iter()
        .flat_map(|&k| r.windows[k].chi4.iter().copied());
    let (mut y0, y1) = log_range(ys, 1.6);
    // chi4 falls to rounding noise at small a; show three decades below the highest peak
    y0 = y0.max(y1 * 1e-3);
    let mut chart = ChartBuilder::on(root)
        .caption(
            format!("χ₄(a, γ)   {}   N = {}", fig.label, r.sums.n),
            ("sans-serif", 26),
        )
        .margin(20)
        .x_label_area_size(55)
        .y_label_area_size(75)
        .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())?;
    chart
        .configure_mesh()
        .x_desc("probing length a / d")
        .y_desc("χ₄")
        .x_label_formatter(&log_label)
        .y_label_formatter(&log_label)
        .label_style(("sans-serif", 18))
        .axis_desc_style(("sans-serif", 22))
        .light_line_style(WHITE.mix(0.0))
        .draw()?;
    for (c, &k) in picks.iter().enumerate() {
        let w = &r.windows[k];
        let col = color(c);
        let pts: Vec<(f64, f64)> = a
            .iter()
            .zip(&w.chi4)
            .map(|(&x, &y)| (x, y))
            .filter(|p| p.1 >= y0)
            .collect();
        chart.draw_series(LineSeries::new(pts, col.stroke_width(2)))?;
        entries.push((format!("γ = {}", sci(w.gamma)), Mark::Line(col)));
    }
    let peaks = |edge: bool| -> Vec<(f64, f64)> {
        picks
            .iter()
            .map(|&k| &r.windows[k])
            .filter(|w| w.peak_at_edge == edge && w.h >= y0)
            .map(|w| (w.a_star, w.h))
            .collect()
    };
    chart.draw_series(
        peaks(false)
            .into_iter()
            .map(|p| Circle::new(p, 6, BLACK.filled())),
    )?;
    entries.push(("peak h(γ) at a*(γ)".into(), Mark::Dot(BLACK)));
    let edge = peaks(true);
    if !edge.is_empty() {
        chart.draw_series(
            edge.into_iter()
                .map(|p| Circle::new(p, 6, BLACK.stroke_width(2))),
        )?;
        entries.push(("max. at the a-grid edge".into(), Mark::Ring(BLACK)));
    }
    Ok(entries)
}

/// gamma in the legend: 5e-5, 2e-4, 0.005, ...
fn sci(g: f64) -> String {
    let s = format!("{g:.1e}");
    s.replace(".0e", "e").replace("e-0", "e-")
}

fn h_vs_gamma<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    series: &[Labeled<'_>],
) -> std::result::Result<Entries, DrawingAreaErrorKind<DB::ErrorType>> {
    let mut entries = Entries::new();
    // rescale by dgamma_avg when every set has it; otherwise plain gamma (the x label says so)
    let rescale = !series.is_empty() && series.iter().all(|s| s.result.sums.dgamma_avg.is_some());
    let xy = |s: &Labeled<'_>| -> Vec<(f64, f64)> {
        let d = if rescale {
            s.result.sums.dgamma_avg.unwrap_or(1.0)
        } else {
            1.0
        };
        let n = s.result.sums.n as f64;
        s.result
            .windows
            .iter()
            .filter(|w| w.h.is_finite())
            .map(|w| (w.gamma / d, w.h / n))
            .collect()
    };
    let all: Vec<(f64, f64)> = series.iter().flat_map(xy).collect();
    let (x0, x1) = log_range(all.iter().map(|p| p.0), 1.3);
    let ymax = all.iter().map(|p| p.1).fold(0.0f64, f64::max);
    let y1 = if ymax > 0.0 { 1.15 * ymax } else { 1.0 };
    let mut chart = ChartBuilder::on(root)
        .caption("peak height of χ₄", ("sans-serif", 26))
        .margin(20)
        .x_label_area_size(55)
        .y_label_area_size(85)
        .build_cartesian_2d((x0..x1).log_scale(), 0.0..y1)?;
    chart
        .configure_mesh()
        .x_desc(if rescale {
            "γ / Δγ_avg"
        } else {
            "γ   (Δγ_avg unknown: not rescaled)"
        })
        .y_desc("h / N")
        .x_label_formatter(&log_label)
        .y_label_formatter(&|v| format!("{v:.3}"))
        .label_style(("sans-serif", 18))
        .axis_desc_style(("sans-serif", 22))
        .light_line_style(WHITE.mix(0.0))
        .draw()?;
    // hue by phi, shade by N: a label's phi is its text before draw_grouped's ", N = n"
    fn phi<'a>(s: &Labeled<'a>) -> &'a str {
        s.label.rsplit_once(", N = ").map_or(s.label, |x| x.0)
    }
    let colors = StateColors::new(series.iter().map(|s| (s.result.sums.n, phi(s))));
    for s in series {
        let col = colors.get(s.result.sums.n, &phi(s));
        let pts = xy(s);
        chart.draw_series(LineSeries::new(pts.clone(), col.stroke_width(2)))?;
        chart.draw_series(
            pts.into_iter()
                .map(move |p| Circle::new(p, 4, col.filled())),
        )?;
        entries.push((s.label.to_string(), Mark::Dot(col)));
    }
    Ok(entries)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_tick_labels_are_short() {
        assert_eq!(log_label(&1e-3), "1e-3");
        assert_eq!(log_label(&0.01), "0.01");
        assert_eq!(log_label(&1.0), "1");
        assert_eq!(log_label(&100.0), "100");
        assert_eq!(log_label(&1e4), "1e4");
        assert_eq!(sci(5e-5), "5e-5");
        assert_eq!(sci(2e-3), "2e-3");
    }
}
