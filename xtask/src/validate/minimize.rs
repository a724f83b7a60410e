//! T2: minimization from a slightly perturbed minimum, LAMMPS cg and fire against jamflow's.

use super::{rel, s, Check, Ctx};
use crate::lammps_env::read_json;
use anyhow::{Context, Result};
use jamflow::contacts::contact_stats;
use jamflow::io::lammps::write_data;
use jamflow::minimize::{MinimizeParams, Minimizer, MinimizerKind};
use jamflow::protocol::prepare::prepare;
use jamflow::state::State;
use jamflow::vec2::Vec2;

/// A minimized state, perturbed by `amp` per coordinate so that both engines start off the
/// minimum inside the same basin.
fn perturbed_minimum(n: usize, phi: f64, seed: u64, amp: f64) -> Result<State> {
    let (mut st, _) = prepare(n, phi, seed, MinimizeParams::default())?;
    for (k, p) in st.pos.iter_mut().enumerate() {
        // a fixed, reproducible pattern (no RNG needed)
        let a = (k as f64 * 0.618_033_988_75).fract() - 0.5;
        let b = (k as f64 * 0.414_213_562_37).fract() - 0.5;
        *p += Vec2::new(2.0 * amp * a, 2.0 * amp * b);
    }
    Ok(st)
}

/// T2: minimization from a slightly perturbed minimum (amplitude 1e-4 d: far smaller than the
/// distance to any other basin). At |F| <= 1e-12 the residual displacement is
/// |F| / lambda_min; with lambda_min ~ 1e-4 at these N that is ~1e-8, hence the position
/// tolerance; energies are quadratic in it, hence 1e-10 relative with margin.
pub fn run(cx: &mut Ctx, quick: bool) -> Result<()> {
    let cases: &[(usize, f64)] = if quick {
        &[(64, 0.9), (900, 0.86)]
    } else {
        &[(64, 0.9), (400, 1.0), (900, 0.86), (900, 0.846)]
    };
    for &(n, phi) in cases {
        let st = perturbed_minimum(n, phi, 5, 1e-4)?;
        let data = cx.file(&format!("t2_{n}_{phi}.data"));
        write_data(&data, &st)?;
        // the plain minimizers as LAMMPS runs them, and jamflow's fast path against LAMMPS CG
        for (kind, fast) in [
            (MinimizerKind::Cg, false),
            (MinimizerKind::Fire, false),
            (MinimizerKind::Cg, true),
        ] {
            let style = if kind == MinimizerKind::Cg {
                "cg"
            } else {
                "fire"
            };
            let case = if fast {
                format!("N={n} phi={phi} jamflow fast path vs LAMMPS cg")
            } else {
                format!("N={n} phi={phi} {style}")
            };
            let json = cx.file(&format!("t2_{n}_{phi}_{style}.json"));
            cx.lmp(
                "minimize",
                &[
                    "--data",
                    s(&data),
                    "--style",
                    style,
                    "--ftol",
                    "1e-12",
                    "--dt",
                    "0.005",
                    "--out",
                    s(&json),
                ],
            )?;
            let l = read_json(&json)?;
            let mut sys = cx.system(cx.read(&data)?);
            let params = MinimizeParams {
                // the fast path is the default Newton minimizer
                minimizer: if fast { MinimizerKind::Newton } else { kind },
                ..Default::default()
            };
            let out = Minimizer::new(params).minimize(&mut sys);
            let e_l = l["energy"].as_f64().context("energy")?;
            cx.check(Check {
                tier: "T2",
                case: &case,
                quantity: "minimized energy",
                jamflow: sys.eval.energy,
                lammps: e_l,
                difference: rel(sys.eval.energy, e_l),
                tolerance: 1e-10,
            });
            // non-rattler positions after removing the mean translation
            let rattler = contact_stats(n, &sys.contacts()).rattler;
            let mut d = vec![Vec2::ZERO; n];
            for row in l["positions"].as_array().context("positions")? {
                let id = row[0].as_u64().context("id")? as usize;
                let pl = Vec2::new(row[1].as_f64().context("x")?, row[2].as_f64().context("y")?);
                d[id - 1] = sys.state.cell.min_image(sys.state.pos[id - 1] - pl);
            }
            let keep: Vec<usize> = (0..n).filter(|&i| !rattler[i]).collect();
            let mean =
                keep.iter().fold(Vec2::ZERO, |m, &i| m + d[i]) * (1.0 / keep.len().max(1) as f64);
            let dev = keep
                .iter()
                .map(|&i| (d[i] - mean).norm())
                .fold(0.0, f64::max);
            cx.check(Check {
                tier: "T2",
                case: &case,
                quantity: "non-rattler positions (max deviation)",
                jamflow: dev,
                lammps: 0.0,
                difference: dev,
                tolerance: 1e-8,
            });
            cx.check(Check {
                tier: "T2",
                case: &case,
                quantity: "residual |F| <= ftol",
                jamflow: out.residual,
                lammps: l["fnorm"].as_f64().unwrap_or(f64::NAN),
                difference: out.residual,
                tolerance: 1e-12,
            });
            cx.info(
                "T2",
                &case,
                "iterations",
                out.iterations as f64,
                l["iterations"].as_f64().unwrap_or(f64::NAN),
            );
            cx.info(
                "T2",
                &case,
                "force evaluations",
                out.force_evals as f64,
                l["force_evals"].as_f64().unwrap_or(f64::NAN),
            );
        }
    }
    Ok(())
}
