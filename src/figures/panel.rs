//! One plot panel: points with error bars, lines, histograms as steps, on linear or log
//! axes. Log axes are drawn as log10 of the data on a linear axis with tick labels written
//! back as powers (so one code path serves every combination of axes).

use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;

/// What drawing returns: plotters' backend errors, boxed (figures are not a hot loop).
pub type DrawResult = std::result::Result<(), Box<dyn std::error::Error + Send + Sync>>;

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Style {
    /// Markers (with error bars when given).
    Points,
    /// A polyline.
    Line,
    /// A dashed reference line (fits, the paper's forms).
    Dashed,
}

/// One series of a panel.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend text ("" for none).
    pub label: String,
    /// (x, y) in data units.
    pub points: Vec<(f64, f64)>,
    /// Standard errors of y (empty for none).
    pub yerr: Vec<f64>,
    /// Colour.
    pub color: RGBColor,
    /// Style.
    pub style: Style,
}

/// Where a panel's legend goes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Legend {
    /// Upper left corner (rising data).
    #[default]
    UpperLeft,
    /// Upper right corner (peaked or falling data).
    UpperRight,
    /// Lower right corner.
    LowerRight,
    /// No legend.
    Hidden,
}

/// Axes and labels of a panel.
#[derive(Clone, Debug, Default)]
pub struct Panel {
    /// Title above the panel.
    pub title: String,
    /// x-axis label with its symbol.
    pub xlabel: String,
    /// y-axis label with its symbol.
    pub ylabel: String,
    /// Log x axis.
    pub logx: bool,
    /// Log y axis.
    pub logy: bool,
    /// Legend placement.
    pub legend: Legend,
    /// Fixed x range (data units), instead of the data's extent.
    pub xrange: Option<(f64, f64)>,
}

/// The colour of the k-th series (a qualitative palette readable on white).
pub fn color(k: usize) -> RGBColor {
    const C: [RGBColor; 10] = [
        RGBColor(31, 119, 180),
        RGBColor(214, 39, 40),
        RGBColor(44, 160, 44),
        RGBColor(148, 103, 189),
        RGBColor(255, 127, 14),
        RGBColor(23, 190, 207),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
        RGBColor(188, 189, 34),
    ];
    C[k % C.len()]
}

/// Colours of a figure's state points (N, phi): the hue is phi's (the palette by phi's
/// rank among the figure's), the shade N's (the smallest N palest, the largest darkest).
/// Up to the palette's ten phi every point gets its own colour (more wrap around), and one
/// phi reads as one hue across sizes.
#[derive(Clone, Debug)]
pub struct StateColors<K> {
    phis: Vec<K>,
    ns: Vec<usize>,
}

impl<K: PartialOrd + Clone> StateColors<K> {
    /// The colours of the points `(N, phi)` (repeats and any order allowed); phi may be a
    /// number or a label that sorts like one.
    pub fn new(points: impl IntoIterator<Item = (usize, K)>) -> Self {
        let (mut phis, mut ns) = (Vec::<K>::new(), Vec::<usize>::new());
        for (n, phi) in points {
            if !phis.contains(&phi) {
                phis.push(phi);
            }
            if !ns.contains(&n) {
                ns.push(n);
            }
        }
        phis.sort_by(|a, b| a.partial_cmp(b).unwrap_or(std::cmp::Ordering::Equal));
        ns.sort_unstable();
        StateColors { phis, ns }
    }

    /// The colour of (n, phi); a point not given to `new` gets the first hue, full shade.
    pub fn get(&self, n: usize, phi: &K) -> RGBColor {
        let hue = color(self.phis.iter().position(|p| p == phi).unwrap_or(0));
        let Some(k) = self
            .ns
            .iter()
            .position(|&m| m == n)
            .filter(|_| self.ns.len() > 1)
        else {
            return hue;
        };
        // t in [-1, 1]: -1 the smallest N (half way to white), 1 the largest (a third of
        // the way to black)
        let t = 2.0 * k as f64 / (self.ns.len() - 1) as f64 - 1.0;
        if t < 0.0 {
            mix(hue, WHITE, -0.5 * t)
        } else {
            mix(hue, BLACK, t / 3.0)
        }
    }
}

/// `c` moved the fraction `f` of the way to `to` (white: paler, black: darker).
pub fn mix(c: RGBColor, to: RGBColor, f: f64) -> RGBColor {
    let m = |a: u8, b: u8| (a as f64 + f * (b as f64 - a as f64)).round() as u8;
    RGBColor(m(c.0, to.0), m(c.1, to.1), m(c.2, to.2))
}

fn tf(v: f64, log: bool) -> Option<f64> {
    if log {
        (v > 0.0 && v.is_finite()).then(|| v.log10())
    } else {
        v.is_finite().then_some(v)
    }
}

fn tick(v: f64, log: bool) -> String {
    if log {
        let x = 10f64.powf(v);
        if (v - v.round()).abs() < 1e-9 {
            format!("1e{}", v.round() as i64)
        } else {
            format!("{x:.1e}")
        }
    } else if v == 0.0 {
        "0".into()
    } else if v.abs() >= 1e-2 && v.abs() < 1e4 {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{v:.1e}")
    }
}

/// Draws `series` into `area`. An empty panel says "no data" instead of failing.
pub fn draw<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    p: &Panel,
    series: &[Series],
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let mut xs = Vec::new();
    let mut ys = Vec::new();
    for s in series {
        for (k, &(x, y)) in s.points.iter().enumerate() {
            if let (Some(a), Some(b)) = (tf(x, p.logx), tf(y, p.logy)) {
                xs.push(a);
                ys.push(b);
                if let Some(&e) = s.yerr.get(k) {
                    if e.is_finite() && s.style == Style::Points {
                        if let Some(hi) = tf(y + e, p.logy) {
                            ys.push(hi);
                        }
                    }
                }
            }
        }
    }
    let range = |v: &[f64]| {
        let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let pad = if hi > lo {
            0.06 * (hi - lo)
        } else {
            0.5 * lo.abs().max(1.0)
        };
        (lo - pad)..(hi + pad)
    };
    if xs.is_empty() {
        area.titled(&p.title, ("sans-serif", 18))?.draw(&Text::new(
            "no data",
            (40, 40),
            ("sans-serif", 16).into_font(),
        ))?;
        return Ok(());
    }
    if let Some((a, b)) = p.xrange {
        if let (Some(a), Some(b)) = (tf(a, p.logx), tf(b, p.logx)) {
            // the y range follows the points inside the x range
            let keep: Vec<usize> = (0..xs.len())
                .filter(|&i| xs[i] >= a && xs[i] <= b)
                .collect();
            ys = keep.iter().map(|&i| ys[i]).collect();
            xs = vec![a, b];
        }
    }
    if ys.is_empty() {
        ys.push(0.0);
    }
    let (xr, yr) = (range(&xs), range(&ys));
    let mut chart = ChartBuilder::on(area)
        .caption(&p.title, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(42)
        .y_label_area_size(70)
        .build_cartesian_2d(xr.clone(), yr.clone())?;
    let (lx, ly) = (p.logx, p.logy);
    let fx = move |v: &f64| tick(*v, lx);
    let fy = move |v: &f64| tick(*v, ly);
    chart
        .configure_mesh()
        .x_desc(p.xlabel.as_str())
        .y_desc(p.ylabel.as_str())
        .x_labels(7)
        .y_labels(7)
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .light_line_style(WHITE.mix(0.0))
        .draw()?;
    let mut any_label = false;
    for s in series {
        let pts: Vec<(f64, f64)> = s
            .points
            .iter()
            .filter_map(|&(x, y)| Some((tf(x, lx)?, tf(y, ly)?)))
            .filter(|(x, y)| xr.contains(x) && yr.contains(y))
            .collect();
        let c = s.color;
        let anno = match s.style {
            Style::Points => {
                for (k, &(x, y)) in s.points.iter().enumerate() {
                    let (Some(tx), Some(ty)) = (tf(x, lx), tf(y, ly)) else {
                        continue;
                    };
                    if let Some(&e) = s.yerr.get(k) {
                        if e.is_finite() && e > 0.0 {
                            let lo = tf(y - e, ly).unwrap_or(yr.start).max(yr.start);
                            let hi = tf(y + e, ly).unwrap_or(ty).min(yr.end);
                            chart.draw_series(std::iter::once(PathElement::new(
                                vec![(tx, lo), (tx, hi)],
                                c.stroke_width(1),
                            )))?;
                        }
                    }
                }
                chart.draw_series(pts.iter().map(|&q| Circle::new(q, 4, c.filled())))?
            }
            // dense curves: one pixel wide (the bitmap backend's thick-line joins throw
            // spikes across the panel at near-vertical segments)
            Style::Line if pts.len() > 400 => {
                chart.draw_series(LineSeries::new(decimate(&pts, 400), c.stroke_width(1)))?
            }
            Style::Line => chart.draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))?,
            // 6 px dashes, 4 px gaps (the pattern runs on across vertices)
            Style::Dashed => {
                chart.draw_series(DashedLineSeries::new(pts.clone(), 6, 4, c.stroke_width(2)))?
            }
        };
        if !s.label.is_empty() {
            any_label = true;
            let style = s.style;
            anno.label(s.label.as_str()).legend(move |(x, y)| {
                let e: DynElement<DB, (i32, i32)> = match style {
                    Style::Points => Circle::new((x + 8, y), 4, c.filled()).into_dyn(),
                    Style::Dashed => {
                        DashedPathElement::new(vec![(x, y), (x + 16, y)], 4, 2, c.stroke_width(2))
                            .into_dyn()
                    }
                    _ => PathElement::new(vec![(x, y), (x + 16, y)], c.stroke_width(2)).into_dyn(),
                };
                e
            });
        }
    }
    let pos = match p.legend {
        Legend::UpperLeft => SeriesLabelPosition::UpperLeft,
        Legend::UpperRight => SeriesLabelPosition::UpperRight,
        Legend::LowerRight => SeriesLabelPosition::LowerRight,
        Legend::Hidden => return Ok(()),
    };
    if any_label {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.4))
            .label_font(("sans-serif", 13))
            .position(pos)
            .draw()?;
    }
    Ok(())
}

/// Thins a dense polyline to the first, lowest, highest and last point of each of `bins`
/// equal slices in x, in their original order: the envelope survives, and the bitmap
/// backend is spared thousands of sub-pixel segments (which it rasterized as stray spikes
/// across panels).
pub fn decimate(pts: &[(f64, f64)], bins: usize) -> Vec<(f64, f64)> {
    if pts.len() <= 4 * bins {
        return pts.to_vec();
    }
    let lo = pts.iter().map(|p| p.0).fold(f64::INFINITY, f64::min);
    let hi = pts.iter().map(|p| p.0).fold(f64::NEG_INFINITY, f64::max);
    let w = (hi - lo) / bins as f64;
    let mut keep: Vec<usize> = Vec::new();
    let mut start = 0;
    while start < pts.len() {
        let b = ((pts[start].0 - lo) / w).floor();
        let mut end = start;
        while end + 1 < pts.len() && ((pts[end + 1].0 - lo) / w).floor() == b {
            end += 1;
        }
        let slice = start..=end;
        let imin = slice
            .clone()
            .min_by(|&i, &j| pts[i].1.total_cmp(&pts[j].1))
            .unwrap_or(start);
        let imax = slice
            .max_by(|&i, &j| pts[i].1.total_cmp(&pts[j].1))
            .unwrap_or(start);
        let mut idx = [start, imin, imax, end];
        idx.sort_unstable();
        for i in idx {
            if keep.last() != Some(&i) {
                keep.push(i);
            }
        }
        start = end + 1;
    }
    keep.into_iter().map(|i| pts[i]).collect()
}

/// A histogram as points at its bin centres; `log` leaves empty bins out (for log axes).
pub fn histogram_points(centers: &[f64], density: &[f64], log: bool) -> Vec<(f64, f64)> {
    centers
        .iter()
        .zip(density)
        .filter(|(_, d)| !log || **d > 0.0)
        .map(|(c, d)| (*c, *d))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn state_colors_are_distinct_with_one_hue_per_phi() {
        let pts = [
            (900, 0.846),
            (1600, 0.846),
            (2500, 0.846),
            (900, 0.9),
            (2500, 0.9),
        ];
        let c = StateColors::new(pts.iter().rev().copied());
        let all: Vec<RGBColor> = pts.iter().map(|(n, p)| c.get(*n, p)).collect();
        for i in 0..all.len() {
            for j in 0..i {
                assert_ne!(all[i], all[j], "points {i} and {j} share a colour");
            }
        }
        // the middle N is the palette's hue itself; phi = 0.9 is the second hue
        assert_eq!(c.get(1600, &0.846), color(0));
        assert_eq!(c.get(900, &0.9), RGBColor(235, 147, 148)); // color(1) half way to white
        assert_eq!(c.get(2500, &0.9), RGBColor(143, 26, 27)); // a third of the way to black
                                                              // one size: the hues themselves
        let one = StateColors::new([(900, 0.85), (900, 0.86)]);
        assert_eq!(one.get(900, &0.86), color(1));
    }

    #[test]
    fn decimation_keeps_the_envelope_and_the_ends() {
        let pts: Vec<(f64, f64)> = (0..10_000)
            .map(|k| {
                (
                    k as f64,
                    if k == 4321 {
                        5.0
                    } else {
                        (k as f64 * 0.1).sin()
                    },
                )
            })
            .collect();
        let d = decimate(&pts, 100);
        assert!(d.len() <= 400 && d.len() >= 200);
        assert_eq!(d[0], pts[0]);
        assert_eq!(*d.last().unwrap(), pts[9999]);
        assert!(d.contains(&(4321.0, 5.0)));
        assert!(d.windows(2).all(|w| w[0].0 < w[1].0));
    }

    #[test]
    fn log_ticks_read_as_powers() {
        assert_eq!(tick(-3.0, true), "1e-3");
        assert_eq!(tick(0.5, false), "0.5");
        assert_eq!(tick(2.5e-5, false), "2.5e-5");
        assert!(tf(-1.0, true).is_none());
    }
}
