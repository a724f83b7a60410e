//! Tier TH: the Hertzian potential V = k (r_c - r)^(5/2) against LAMMPS `pair_style lepton`
//! (`lammps-inputs/hertzian.in`, included by common.in with `-var pair_deck hertzian.in`).
//!
//! Cases: random (overlapping, not minimized) states at two packing fractions, untilted and
//! tilted, and one minimized Hertzian state; each evaluated once (`run 0`) by both engines.
//! Quantities: energy, pressure and the pressure tensor, and per-disc forces.
//!
//! **Tolerance 1e-10**, relative (the energy to itself, stresses to the largest |P_ab|,
//! forces as below), as T1. Both engines sum the same terms: jamflow evaluates
//! k h^2 sqrt(h) and (5/2) k h sqrt(h), lepton pow(h, 2.5) through its own expression tree and
//! its symbolic derivative, so each term differs by a few ulp (~1e-15 relative); the sums of
//! N_c ~ 1e3 contacts in a different order add ~N_c eps. Expected ~1e-13; 1e-10 leaves three
//! decades and still catches any wrong exponent, prefactor or cutoff (those are O(1)).
//! Forces are measured against the largest of |F_i| and the pair forces |f_ij|, since at a
//! minimum the net forces are only ~ftol.

use super::{s, Check, Ctx};
use crate::lammps_env::read_json;
use anyhow::{Context, Result};
use jamflow::cell::Cell;
use jamflow::io::lammps::{pxy_from_shear_stress, read_data, write_data};
use jamflow::minimize::MinimizeParams;
use jamflow::neighbor::NeighborParams;
use jamflow::pair::{pair_force, PairView};
use jamflow::potential::Hertzian;
use jamflow::protocol::prepare::{prepare_with, random_state};
use jamflow::system::System;
use jamflow::vec2::Vec2;

const TIER: &str = "TH";
const TOL: f64 = 1e-10;

/// Runs tier TH, appending its rows.
pub fn run(cx: &mut Ctx, quick: bool) -> Result<()> {
    let ns: &[usize] = if quick { &[64, 400] } else { &[64, 400, 2500] };
    let k = 1.0;
    let mut states = Vec::new();
    for &n in ns {
        for phi in [0.85, 0.95] {
            for tilt in [0.0, 0.3] {
                let mut st = random_state(n, phi, 21 + n as u64)?;
                st.cell = Cell::new(st.cell.lx, st.cell.ly, tilt)?;
                states.push((format!("hertzian N={n} phi={phi} tilt={tilt}"), st));
            }
        }
    }
    let (min, _) = prepare_with(400, 0.9, 5, MinimizeParams::default(), Hertzian { k })?;
    states.push(("hertzian minimized N=400 phi=0.9".into(), min));
    for (i, (case, st)) in states.into_iter().enumerate() {
        let data = cx.file(&format!("th_{i}.data"));
        write_data(&data, &st)?;
        let json = cx.file(&format!("th_{i}.json"));
        let ks = format!("{k}");
        cx.lmp(
            "eval",
            &[
                "--data",
                s(&data),
                "--out",
                s(&json),
                "--pair-deck",
                "hertzian.in",
                "--k",
                &ks,
            ],
        )?;
        let l = read_json(&json)?;
        let lf = |q: &str| l[q].as_f64().with_context(|| format!("LAMMPS {q}"));
        let sys = System::new(read_data(&data)?, Hertzian { k }, NeighborParams::default());
        let st = sys.stress();
        let e_l = lf("energy")?;
        let e = sys.eval.energy;
        cx.check(Check {
            tier: TIER,
            case: &case,
            quantity: "energy",
            jamflow: e,
            lammps: e_l,
            difference: (e - e_l).abs() / e_l.abs().max(1e-300),
            tolerance: TOL,
        });
        let scale = [lf("pxx")?, lf("pyy")?, lf("pxy")?]
            .iter()
            .fold(0.0f64, |m, v| m.max(v.abs()));
        for (q, j) in [
            ("pxx", st.pxx),
            ("pyy", st.pyy),
            ("pxy", pxy_from_shear_stress(st.shear_stress)),
            ("press", st.pressure),
        ] {
            let lv = lf(q)?;
            cx.check(Check {
                tier: TIER,
                case: &case,
                quantity: q,
                jamflow: j,
                lammps: lv,
                difference: (j - lv).abs() / scale,
                tolerance: TOL,
            });
        }
        let (mut fmax, mut dmax) = (0.0f64, 0.0f64);
        for row in l["forces"].as_array().context("LAMMPS forces")? {
            let id = row[0].as_u64().context("id")? as usize;
            let fl = Vec2::new(
                row[1].as_f64().context("fx")?,
                row[2].as_f64().context("fy")?,
            );
            fmax = fmax.max(fl.max_abs());
            dmax = dmax.max((sys.eval.forces[id - 1] - fl).max_abs());
        }
        // at a minimum the net forces are ~ftol: measure against the largest pair force
        let mut fpair = 0.0f64;
        PairView::of(&sys.state, &sys.neighbors).for_each_contact(|c| {
            fpair = fpair.max(pair_force(&sys.potential, &c).1.norm());
        });
        let scale = fmax.max(fpair);
        cx.check(Check {
            tier: TIER,
            case: &case,
            quantity: "forces (max |dF| / max(|F|, |f_pair|))",
            jamflow: dmax,
            lammps: scale,
            difference: dmax / scale.max(1e-300),
            tolerance: TOL,
        });
    }
    Ok(())
}
