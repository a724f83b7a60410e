//! T3: the deterministic AQS stress-strain curve from the same minimum, up to the first
//! plastic event, and across a box flip.

use super::{s, Check, Ctx};
use crate::lammps_env::read_csv;
use anyhow::Result;
use jamflow::cell::Cell;
use jamflow::io::lammps::write_data;
use jamflow::minimize::{MinimizeParams, Minimizer};
use jamflow::neighbor::NeighborParams;
use jamflow::observables::events::{EventRule, Segmentation};
use jamflow::potential::Harmonic;
use jamflow::protocol::aqs::{Aqs, AqsParams, Sample};
use jamflow::protocol::prepare::random_state;
use jamflow::system::System;
use std::path::Path;

/// jamflow's AQS samples from a data file: step 0 is the minimization of the input.
fn jamflow_aqs(cx: &Ctx, data: &Path, steps: u64, dgamma: f64, fast: bool) -> Result<Vec<Sample>> {
    let sys = cx.system(cx.read(data)?);
    let mut params = MinimizeParams::default();
    params.newton.enabled = fast;
    let mut aqs = Aqs::start(
        sys,
        Minimizer::new(params),
        AqsParams {
            steps,
            dgamma,
            ..Default::default()
        },
    );
    let mut out = vec![aqs.last];
    for _ in 0..steps {
        out.push(aqs.advance().0);
    }
    Ok(out)
}

/// T3: deterministic AQS from the same minimum, 300 steps of 5e-5, once across a box flip.
/// On an elastic branch both engines track the same minimum; each stops at |F| <= 1e-12, so
/// sigma differs by ~|F| |d sigma / d x| ~ 1e-14 per step: 1e-9 absolute is the issue's
/// bound, with margin. After the first plastic event the paths may part (chaotic
/// avalanches), so the comparison stops there and we report how long they stay together.
pub fn run(cx: &mut Ctx, quick: bool) -> Result<()> {
    let cases: &[(usize, f64, f64, u64)] = if quick {
        &[(256, 0.9, 0.0, 300), (256, 0.9, 0.49, 300)]
    } else {
        &[
            (256, 0.9, 0.0, 400),
            (256, 0.9, 0.49, 400),
            (900, 0.86, 0.0, 300),
        ]
    };
    for &(n, phi, tilt, steps) in cases {
        let case = format!("N={n} phi={phi} tilt0={tilt}");
        let mut st = random_state(n, phi, 21)?;
        st.cell = Cell::new(st.cell.lx, st.cell.ly, tilt)?;
        let mut sys = System::new(st, Harmonic::default(), NeighborParams::default());
        Minimizer::new(MinimizeParams::default()).minimize(&mut sys);
        let data = cx.file(&format!("t3_{n}_{phi}_{tilt}.data"));
        write_data(&data, &sys.state)?;
        let csv = cx.file(&format!("t3_{n}_{phi}_{tilt}.csv"));
        let steps_s = steps.to_string();
        cx.lmp(
            "aqs",
            &[
                "--data",
                s(&data),
                "--steps",
                &steps_s,
                "--dgamma",
                "5e-5",
                "--ftol",
                "1e-12",
                "--style",
                "cg",
                "--out",
                s(&csv),
            ],
        )?;
        let l = read_csv(&csv)?;
        let le: Vec<f64> = l.iter().map(|r| r["energy"]).collect();
        let l_sigma: Vec<f64> = l.iter().map(|r| -r["pxy"]).collect();
        // jamflow's plain path and its fast path, each against the same LAMMPS curve
        for fast in [false, true] {
            let case_f = format!("{case}{}", if fast { " fast path" } else { "" });
            let j = jamflow_aqs(cx, &data, steps, 5e-5, fast)?;
            // jamflow's sigma as LAMMPS would report it (-pxy), through the convention layer
            let j_sigma: Vec<f64> = j.iter().map(|x| -cx.pxy(x.shear_stress)).collect();
            let je: Vec<f64> = j.iter().map(|x| x.energy).collect();
            // one event rule for both engines: the box of the shared start
            let rule = EventRule::new(sys.state.cell.area(), n, 5e-5, None);
            let strain: Vec<f64> = (0..j.len().max(l.len())).map(|k| k as f64 * 5e-5).collect();
            let ev_j = Segmentation::new(&strain, &j_sigma, &je, &rule).events;
            let ev_l = Segmentation::new(&strain, &l_sigma, &le, &rule).events;
            let first_j = ev_j.first().copied().unwrap_or(usize::MAX);
            let first_l = ev_l.first().copied().unwrap_or(usize::MAX);
            let upto = first_j.min(first_l).min(j_sigma.len()).min(l_sigma.len());
            let dmax = (0..upto)
                .map(|k| (j_sigma[k] - l_sigma[k]).abs())
                .fold(0.0, f64::max);
            cx.check(Check {
                tier: "T3",
                case: &case_f,
                quantity: "max |d sigma| before the first event",
                jamflow: dmax,
                lammps: 0.0,
                difference: dmax,
                tolerance: 1e-9,
            });
            let fj = if first_j == usize::MAX {
                -1.0
            } else {
                first_j as f64
            };
            let fl = if first_l == usize::MAX {
                -1.0
            } else {
                first_l as f64
            };
            cx.check(Check {
                tier: "T3",
                case: &case_f,
                quantity: "step of the first plastic event",
                jamflow: fj,
                lammps: fl,
                difference: (fj - fl).abs(),
                tolerance: 0.0,
            });
            let together = (0..j_sigma.len().min(l_sigma.len()))
                .take_while(|&k| (j_sigma[k] - l_sigma[k]).abs() <= 1e-9)
                .count();
            cx.info(
                "T3",
                &case_f,
                "steps with |d sigma| <= 1e-9 (together)",
                together as f64,
                l_sigma.len() as f64,
            );
        }
        let flips_l = l.windows(2).filter(|w| w[1]["xy"] < w[0]["xy"]).count();
        if tilt > 0.0 {
            cx.check(Check {
                tier: "T3",
                case: &case,
                quantity: "LAMMPS box flips crossed (>= 1)",
                jamflow: flips_l as f64,
                lammps: 1.0,
                difference: if flips_l >= 1 { 0.0 } else { 1.0 },
                tolerance: 0.0,
            });
        }
    }
    Ok(())
}
