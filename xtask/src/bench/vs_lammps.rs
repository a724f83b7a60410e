//! `cargo xtask bench --vs-lammps`: jamflow against LAMMPS CG, FIRE and HFTN on the same
//! steps from the same steady state.

use super::trace::{jamflow_eval_us, jamflow_trace, lammps_trace, lammps_version, Mode, Trace};
use super::{commit, cpu, date, median, out_dir, steady_state, BenchArgs};
use anyhow::{Context, Result};
use jamflow::io::lammps::write_data;
use std::fmt::Write as _;
use std::time::Instant;

/// The three LAMMPS minimizers timed, in table order.
const STYLES: [&str; 3] = ["cg", "fire", "hftn"];

pub fn vs_lammps(a: &BenchArgs) -> Result<()> {
    let cases: Vec<(usize, f64)> = if a.case.is_empty() {
        vec![(2500, 0.86), (900, 0.86), (900, 0.846)]
    } else {
        a.case
            .iter()
            .map(|c| {
                let (n, p) = c.split_once(':').context("--case N:phi")?;
                Ok((n.parse()?, p.parse()?))
            })
            .collect::<Result<_>>()?
    };
    let dir = out_dir()?;
    let mut md = String::new();
    let steps = a.steps;
    writeln!(
        md,
        "jamflow {} ({}), {}; LAMMPS: see below; {} consecutive AQS steps of 5e-5 after a \
         pre-shear to {}, |F|_2 <= 1e-12, one thread each. LAMMPS `min_style` cg, fire and \
         hftn (`lammps-inputs/bench.in`); jamflow plain CG (no Hessian work, as LAMMPS) and its \
         default (the Newton minimizer, with the shear modulus of every step included in its \
         time). Ratios: LAMMPS CG / jamflow default, and the \
         fastest LAMMPS / jamflow default.\n",
        commit(),
        cpu(),
        date(),
        steps,
        a.preshear
    )?;
    md.push_str(
        "| case | quantity | LAMMPS cg | LAMMPS fire | LAMMPS hftn | jamflow plain CG | \
         jamflow default | vs LAMMPS cg | vs fastest LAMMPS |\n\
         |---|---|---|---|---|---|---|---|---|\n",
    );
    let mut split_md = String::from(
        "\nTime split of jamflow's default path (s, share of its total):\n\n\
         | case | forces and line searches | assembly | factorization | solves | fallback |\n\
         |---|---|---|---|---|---|\n",
    );
    let mut version = String::new();
    for (n, phi) in cases {
        let t = Instant::now();
        let base = steady_state(n, phi, a.preshear);
        let data = dir.join(format!("start_{n}_{phi}.data"));
        write_data(&data, &base.state)?;
        eprintln!(
            "bench: N={n} phi={phi}: pre-shear {:.1} s",
            t.elapsed().as_secs_f64()
        );
        anyhow::ensure!(
            a.lammps_styles.iter().any(|s| s == "cg"),
            "--lammps-styles must include cg (the targets' reference)"
        );
        let mut lmp: Vec<Option<Trace>> = Vec::new();
        for style in STYLES {
            if !a.lammps_styles.iter().any(|s| s == style) {
                lmp.push(None);
                continue;
            }
            let log = dir.join(format!("lammps_{style}_{n}_{phi}.log"));
            let l = lammps_trace(&data, steps, style, &log)?;
            version = lammps_version(&log);
            eprintln!("bench: N={n} phi={phi}: LAMMPS {style} {:.1} s", l.total());
            lmp.push(Some(l));
        }
        let (jp, _) = jamflow_trace(&data, steps, 1, Mode::Plain)?;
        eprintln!(
            "bench: N={n} phi={phi}: jamflow plain CG {:.1} s",
            jp.total()
        );
        let (jn, _) = jamflow_trace(&data, steps, 1, Mode::Newton)?;
        eprintln!(
            "bench: N={n} phi={phi}: jamflow default {:.1} s",
            jn.total()
        );
        // LAMMPS does not classify its steps; its elastic medians use jamflow plain CG's
        // event flags (the same algorithm from the same state: they agree until an event)
        let lmp: Vec<Option<Trace>> = lmp
            .into_iter()
            .map(|l| {
                l.map(|l| Trace {
                    event: jp.event.clone(),
                    ..l
                })
            })
            .collect();
        let cg = lmp[0].as_ref().expect("cg ran");
        let case = format!("N={n} phi={phi}");
        let mut row = |q: &str, v: [f64; 5], unit: &str, prec: usize, ratio: bool| {
            let best = v[..3].iter().copied().fold(f64::INFINITY, f64::min);
            let r = |x: f64| {
                if ratio && v[4] > 0.0 && x.is_finite() {
                    format!("{:.1}x", x / v[4])
                } else {
                    "-".into()
                }
            };
            let cell = |x: f64| {
                if x.is_finite() {
                    format!("{x:.prec$} {unit}")
                } else {
                    "-".into()
                }
            };
            let _ = writeln!(
                md,
                "| {case} | {q} | {} | {} | {} | {} | {} | {} | {} |",
                cell(v[0]),
                cell(v[1]),
                cell(v[2]),
                cell(v[3]),
                cell(v[4]),
                r(v[0]),
                r(best),
            );
        };
        let all = |f: &dyn Fn(&Trace) -> f64| {
            let l = |k: usize| lmp[k].as_ref().map_or(f64::NAN, f);
            [l(0), l(1), l(2), f(&jp), f(&jn)]
        };
        row(
            &format!("total wall time, {steps} steps"),
            all(&|t| t.total()),
            "s",
            2,
            true,
        );
        row(
            "median step",
            all(&|t| 1e3 * median(&t.seconds)),
            "ms",
            2,
            true,
        );
        row(
            "force evaluations per elastic step (median)",
            all(&|t| t.elastic_evals()),
            "",
            0,
            true,
        );
        row(
            "factorizations per elastic step (median)",
            [
                f64::NAN,
                f64::NAN,
                f64::NAN,
                0.0,
                jn.elastic(&jn.factorizations),
            ],
            "",
            1,
            false,
        );
        let l_us = 1e6 * cg.pair_neigh.iter().sum::<f64>() / cg.evals.iter().sum::<f64>();
        let j_us = jamflow_eval_us(&data)?;
        row(
            "one force evaluation (LAMMPS cg: Pair+Neigh / evals)",
            [l_us, f64::NAN, f64::NAN, j_us, j_us],
            "us",
            2,
            false,
        );
        let _ = writeln!(
            md,
            "| {case} | plastic events (fallback steps) | | | | {} | {} ({}) | | |",
            jp.events(),
            jn.events(),
            jn.fallbacks()
        );
        let s = jn.split;
        let tot = jn.total();
        let pc = |x: f64| format!("{x:.2} ({:.0}%)", 100.0 * x / tot);
        let _ = writeln!(
            split_md,
            "| {case} | {} | {} | {} | {} | {} |",
            pc(s.forces),
            pc(s.assembly),
            pc(s.factorization),
            pc(s.solves),
            pc(s.fallback)
        );
    }
    md.push_str(&split_md);
    md.push_str(&format!("\nLAMMPS: {version}\n"));
    if a.md_steps > 0 {
        md.push_str(
            "\nDissipative MD with rough walls (rate 1e-3, phi 0.9, dt t_c/50, same deck \
             `lammps-inputs/md.in` and start state, one thread each):\n\n\
             | N mobile | steps | jamflow us/step | LAMMPS us/step | ratio |\n|---|---|---|---|---|\n",
        );
        for b in crate::md::bench_md(&[900, 2500], a.md_steps)? {
            writeln!(
                md,
                "| {} | {} | {:.1} | {:.1} | {:.1}x |",
                b.n, b.steps, b.jamflow_us, b.lammps_us, b.ratio
            )?;
        }
    }
    print!("{md}");
    std::fs::write(dir.join("vs_lammps.md"), &md)?;
    eprintln!(
        "bench: table written to {}",
        dir.join("vs_lammps.md").display()
    );
    Ok(())
}
