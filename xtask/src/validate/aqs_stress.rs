//! T3: the deterministic AQS stress-strain curve from the same minimum, up to the first
//! plastic event, and across a box flip.

use super::{s, Check, Ctx};
use crate::lammps_env::read_csv;
use anyhow::Result;
use jamflow::cell::Cell;
use jamflow::io::lammps::write_data;
use jamflow::minimize::{MinimizeParams, Minimizer, MinimizerKind};
use jamflow::neighbor::NeighborParams;
use jamflow::observables::events::{EventRule, Segmentation};
use jamflow::potential::Harmonic;
use jamflow::protocol::aqs::{Aqs, AqsParams, Sample};
use jamflow::protocol::prepare::random_state;
use jamflow::system::System;
use std::path::Path;

/// jamflow's AQS samples from a data file (step 0 is the minimization of the input), with
/// the system at each minimum.
fn jamflow_aqs(
    cx: &Ctx,
    data: &Path,
    steps: u64,
    dgamma: f64,
    fast: bool,
) -> Result<Vec<(Sample, System<Harmonic>)>> {
    let sys = cx.system(cx.read(data)?);
    let params = MinimizeParams {
        // the fast path is the default Newton minimizer
        minimizer: if fast {
            MinimizerKind::Newton
        } else {
            MinimizerKind::Cg
        },
        ..Default::default()
    };
    let mut aqs = Aqs::start(
        sys,
        Minimizer::new(params),
        AqsParams {
            steps,
            dgamma,
            ..Default::default()
        },
    );
    let mut out = vec![(aqs.last, aqs.sys.clone())];
    for _ in 0..steps {
        let s = aqs.advance().0;
        out.push((s, aqs.sys.clone()));
    }
    Ok(out)
}

/// Substeps of the quasistatic reference.
const FINE: u32 = 10;

/// The quasistatic reference of one strain step: plain CG from the minimum `sys` (the step's
/// start) in [`FINE`] substeps of dgamma / FINE. A minimizer started from the affine image
/// of a whole step can leave an elastic branch one step before it ends (when the affine
/// displacement opens a contact of nearly zero overlap, the unloaded start lies in the next
/// basin): the finer steps follow the branch, as dgamma -> 0 does.
fn quasistatic_step(sys: &System<Harmonic>, dgamma: f64) -> Sample {
    let cg = MinimizeParams {
        minimizer: MinimizerKind::Cg,
        ..Default::default()
    };
    let mut aqs = Aqs::start(
        sys.clone(),
        Minimizer::new(cg),
        AqsParams {
            dgamma: dgamma / f64::from(FINE),
            ..Default::default()
        },
    );
    let mut last = aqs.last;
    for _ in 0..FINE {
        last = aqs.advance().0;
    }
    last
}

/// T3: deterministic AQS from the same minimum, 300 steps of 5e-5, once across a box flip.
/// On an elastic branch both engines track the same minimum; each stops at |F| <= 1e-12, so
/// sigma differs by ~|F| |d sigma / d x| ~ 1e-14 per step: 1e-9 absolute is the issue's
/// bound, with margin. After the first plastic event the paths may part (chaotic
/// avalanches), so the comparison stops there and we report how long they stay together.
///
/// The default (Newton) path starts each step from the linear-response prediction, not the
/// affine image, and so follows a branch to its end. Where LAMMPS's CG left the branch one
/// step early, the reference at that step is the quasistatic one ([`quasistatic_step`], from
/// the previous minimum, which both engines share to 1e-9); each such step is listed, and it
/// must agree with the LAMMPS curve again one step later.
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
            let j_sigma: Vec<f64> = j.iter().map(|x| -cx.pxy(x.0.shear_stress)).collect();
            let je: Vec<f64> = j.iter().map(|x| x.0.energy).collect();
            // the reference: LAMMPS's curve, with the quasistatic step where it left a branch
            // early (the default path only; the plain path is LAMMPS's algorithm)
            let (mut r_sigma, mut re) = (l_sigma.clone(), le.clone());
            let mut early = Vec::new();
            if fast {
                for k in 1..j.len().min(l_sigma.len()) {
                    let off = |r: &[f64]| (j_sigma[k] - r[k]).abs() > 1e-9;
                    let before = (j_sigma[k - 1] - r_sigma[k - 1]).abs() <= 1e-9;
                    if off(&l_sigma) && before && early.last() != Some(&(k - 1)) {
                        let q = quasistatic_step(&j[k - 1].1, 5e-5);
                        let q_sigma = -cx.pxy(q.shear_stress);
                        if (j_sigma[k] - q_sigma).abs() <= 1e-9 {
                            r_sigma[k] = q_sigma;
                            re[k] = q.energy;
                            early.push(k);
                        }
                    }
                }
                cx.info(
                    "T3",
                    &case_f,
                    &format!(
                        "steps where LAMMPS cg left a branch early (quasistatic reference, {FINE} substeps): {early:?}"
                    ),
                    early.len() as f64,
                    0.0,
                );
            }
            // one event rule for both engines: the box of the shared start
            let rule = EventRule::new(sys.state.cell.area(), n, 5e-5, None);
            let strain: Vec<f64> = (0..j.len().max(l.len())).map(|k| k as f64 * 5e-5).collect();
            let ev_j = Segmentation::new(&strain, &j_sigma, &je, &rule).events;
            let ev_l = Segmentation::new(&strain, &r_sigma, &re, &rule).events;
            let first_j = ev_j.first().copied().unwrap_or(usize::MAX);
            let first_l = ev_l.first().copied().unwrap_or(usize::MAX);
            let upto = first_j.min(first_l).min(j_sigma.len()).min(l_sigma.len());
            let dmax = (0..upto)
                .map(|k| (j_sigma[k] - r_sigma[k]).abs())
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
            let together = (0..j_sigma.len().min(r_sigma.len()))
                .take_while(|&k| (j_sigma[k] - r_sigma[k]).abs() <= 1e-9)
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
