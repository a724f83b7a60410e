//! `cargo xtask bench --scaling`: time per elastic AQS step against N.

use super::{median, out_dir, BenchArgs};
use anyhow::Result;
use jamflow::minimize::{MinimizeParams, Minimizer};
use jamflow::neighbor::NeighborParams;
use jamflow::potential::Harmonic;
use jamflow::protocol::aqs::{Aqs, AqsParams};
use jamflow::protocol::prepare::random_state;
use jamflow::system::System;
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

/// Median time per elastic step at each N from a fresh quench (no pre-shear: at N = 10^5 it
/// would take hours), with the default (Newton) path and the factorization's share of the
/// elastic steps' time; the first step is dropped (warm-up), events are excluded.
pub fn scaling(a: &BenchArgs) -> Result<()> {
    let dir = out_dir()?;
    let mut csv =
        String::from("n,ftol,threads,elastic_steps,median_ms,median_evals,factorization_share\n");
    println!("| N | ftol | threads | elastic steps | median ms/step | median evals/step | factorization share |\n|---|---|---|---|---|---|---|");
    let mut pts = Vec::new();
    for &n in &a.scaling_n {
        let ftol = if n > 2500 {
            1e-12 * (n as f64 / 2500.0).sqrt()
        } else {
            1e-12
        };
        let t = Instant::now();
        let state = random_state(n, a.phi, 1)?;
        let mut sys = System::new(state, Harmonic::default(), NeighborParams::default());
        let params = MinimizeParams {
            ftol,
            ..Default::default()
        };
        Minimizer::new(params.for_quench()).minimize(&mut sys);
        eprintln!("scaling: N={n}: quench {:.1} s", t.elapsed().as_secs_f64());
        let steps = if n >= 30000 { 4 } else { 8 };
        for threads in [1usize, 2] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()?;
            let ms = pool.install(|| {
                let mut aqs = Aqs::start(
                    sys.clone(),
                    Minimizer::new(params),
                    AqsParams {
                        steps,
                        ..Default::default()
                    },
                );
                let (mut ms, mut ev) = (Vec::new(), Vec::new());
                let (mut total, mut fact) = (0.0, 0.0);
                for k in 0..steps {
                    let f0 = aqs.factor_cache().profile.factorization;
                    let t = Instant::now();
                    let (s, e) = aqs.advance();
                    if k > 0 && e.is_none() {
                        let dt = t.elapsed().as_secs_f64();
                        ms.push(dt * 1e3);
                        ev.push(s.force_evals as f64);
                        total += dt;
                        fact += aqs.factor_cache().profile.factorization - f0;
                    }
                }
                (ms, ev, fact / total)
            });
            let (ms, ev, share) = (ms.0, ms.1, ms.2);
            let (m, e) = (median(&ms), median(&ev));
            println!(
                "| {n} | {ftol:.2e} | {threads} | {} | {m:.1} | {e:.0} | {:.0}% |",
                ms.len(),
                100.0 * share
            );
            writeln!(csv, "{n},{ftol:e},{threads},{},{m},{e},{share}", ms.len())?;
            pts.push((n, threads, m));
        }
    }
    // least-squares slope of log t against log N, single thread
    let xy: Vec<(f64, f64)> = pts
        .iter()
        .filter(|p| p.1 == 1 && p.2 > 0.0)
        .map(|p| ((p.0 as f64).ln(), p.2.ln()))
        .collect();
    let k = xy.len() as f64;
    let (mx, my) = (
        xy.iter().map(|p| p.0).sum::<f64>() / k,
        xy.iter().map(|p| p.1).sum::<f64>() / k,
    );
    let slope = xy.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>()
        / xy.iter().map(|p| (p.0 - mx).powi(2)).sum::<f64>();
    println!("\nlog-log slope of the single-thread time per elastic step: {slope:.2}");
    std::fs::write(dir.join("scaling.csv"), csv)?;
    plot_scaling(&dir, &pts, slope)?;
    eprintln!("scaling: {}", dir.join("scaling.csv").display());
    Ok(())
}

/// The log-log plot of the time per elastic step against N (1 and 2 threads), with the
/// 2 s target at N = 10^5, as `scaling.svg` and `scaling.png`.
fn plot_scaling(dir: &Path, pts: &[(usize, usize, f64)], slope: f64) -> Result<()> {
    use plotters::prelude::*;
    fn draw<DB: DrawingBackend>(
        root: DrawingArea<DB, plotters::coord::Shift>,
        pts: &[(usize, usize, f64)],
        slope: f64,
    ) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let e = |x: DrawingAreaErrorKind<DB::ErrorType>| anyhow::anyhow!("plot: {x:?}");
        root.fill(&WHITE).map_err(e)?;
        let (tmin, tmax) = pts.iter().fold((f64::INFINITY, 0.0f64), |(a, b), p| {
            (a.min(p.2), b.max(p.2))
        });
        let mut ch = ChartBuilder::on(&root)
            .caption(
                format!("AQS elastic step, phi = 0.86 (slope {slope:.2}, 1 thread)"),
                ("sans-serif", 22),
            )
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(
                (500f64..2e5f64).log_scale(),
                ((tmin / 2.0).min(0.5)..(tmax * 2.0).max(2000.0)).log_scale(),
            )
            .map_err(e)?;
        ch.configure_mesh()
            .x_desc("N (discs)")
            .y_desc("time per elastic step (ms)")
            .label_style(("sans-serif", 16))
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_label_formatter(&|v| format!("{v}"))
            .draw()
            .map_err(e)?;
        for (threads, color) in [(1usize, BLUE), (2, RED)] {
            let line: Vec<(f64, f64)> = pts
                .iter()
                .filter(|p| p.1 == threads)
                .map(|p| (p.0 as f64, p.2))
                .collect();
            ch.draw_series(LineSeries::new(line.clone(), color.stroke_width(2)))
                .map_err(e)?
                .label(format!("jamflow, {threads} thread(s)"))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
            ch.draw_series(line.iter().map(|&p| Circle::new(p, 4, color.filled())))
                .map_err(e)?;
        }
        ch.draw_series(std::iter::once(Cross::new(
            (1e5, 2000.0),
            8,
            BLACK.stroke_width(2),
        )))
        .map_err(e)?
        .label("target: 2 s at N = 10^5")
        .legend(|(x, y)| Cross::new((x + 10, y), 6, BLACK));
        ch.configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperLeft)
            .draw()
            .map_err(e)?;
        root.present().map_err(e)?;
        Ok(())
    }
    draw(
        SVGBackend::new(&dir.join("scaling.svg"), (800, 600)).into_drawing_area(),
        pts,
        slope,
    )?;
    draw(
        BitMapBackend::new(&dir.join("scaling.png"), (800, 600)).into_drawing_area(),
        pts,
        slope,
    )?;
    eprintln!("scaling: plot {}", dir.join("scaling.svg").display());
    Ok(())
}
