//! T1: energy, stresses and forces of one evaluation, on random overlapping configurations.

use super::{rel, s, Check, Ctx};
use crate::lammps_env::read_json;
use anyhow::{Context, Result};
use jamflow::cell::Cell;
use jamflow::io::lammps::write_data;
use jamflow::protocol::prepare::random_state;
use jamflow::vec2::Vec2;

/// T1: random overlapping configurations, one evaluation each. Both engines evaluate the same
/// text file; forces are sums of a few pair terms, so they agree to a few ulps of the largest
/// force: 1e-10 leaves six orders of margin and still catches a k off by 1e-6. Stress
/// components are compared relative to the largest |P_ab| of the configuration (pxy of a
/// random configuration is a near-cancelling sum).
pub fn run(cx: &mut Ctx, quick: bool) -> Result<()> {
    let ns: &[usize] = if quick {
        &[8, 64, 900]
    } else {
        &[8, 64, 400, 900, 2500]
    };
    cases(cx, ns, &[0.80, 0.90, 1.0], &[0.0, 0.3, 0.4999])
}

pub(super) fn cases(cx: &mut Ctx, ns: &[usize], phis: &[f64], tilts: &[f64]) -> Result<()> {
    for &n in ns {
        for &phi in phis {
            for &tilt in tilts {
                let case = format!("N={n} phi={phi} tilt={tilt}");
                let mut st = random_state(n, phi, 11 + n as u64)?;
                st.cell = Cell::new(st.cell.lx, st.cell.ly, tilt)?;
                let data = cx.file(&format!("t1_{n}_{phi}_{tilt}.data"));
                write_data(&data, &st)?;
                let json = cx.file(&format!("t1_{n}_{phi}_{tilt}.json"));
                cx.lmp("eval", &["--data", s(&data), "--out", s(&json)])?;
                let l = read_json(&json)?;
                let sys = cx.system(cx.read(&data)?);
                let stv = sys.stress();
                let lf = |k: &str| l[k].as_f64().with_context(|| format!("LAMMPS {k}"));
                let scale = [lf("pxx")?, lf("pyy")?, lf("pxy")?]
                    .iter()
                    .fold(0.0f64, |m, v| m.max(v.abs()));
                let e_l = lf("energy")?;
                cx.check(Check {
                    tier: "T1",
                    case: &case,
                    quantity: "energy",
                    jamflow: sys.eval.energy,
                    lammps: e_l,
                    difference: rel(sys.eval.energy, e_l),
                    tolerance: 1e-10,
                });
                for (q, j) in [
                    ("pxx", stv.pxx),
                    ("pyy", stv.pyy),
                    ("pxy", cx.pxy(stv.shear_stress)),
                ] {
                    let lv = lf(q)?;
                    cx.check(Check {
                        tier: "T1",
                        case: &case,
                        quantity: q,
                        jamflow: j,
                        lammps: lv,
                        difference: (j - lv).abs() / scale,
                        tolerance: 1e-10,
                    });
                }
                let lp = lf("press")?;
                cx.check(Check {
                    tier: "T1",
                    case: &case,
                    quantity: "pressure",
                    jamflow: stv.pressure,
                    lammps: lp,
                    difference: (stv.pressure - lp).abs() / scale,
                    tolerance: 1e-10,
                });
                let lforces = l["forces"].as_array().context("LAMMPS forces")?;
                let mut fmax = 0.0f64;
                let mut dmax = 0.0f64;
                for row in lforces {
                    let id = row[0].as_u64().context("id")? as usize;
                    let fl = Vec2::new(
                        row[1].as_f64().context("fx")?,
                        row[2].as_f64().context("fy")?,
                    );
                    let fj = sys.eval.forces[id - 1];
                    fmax = fmax.max(fl.max_abs());
                    dmax = dmax.max((fj - fl).max_abs());
                }
                cx.check(Check {
                    tier: "T1",
                    case: &case,
                    quantity: "forces (max |dF| / max |F|)",
                    jamflow: dmax,
                    lammps: fmax,
                    difference: dmax / fmax.max(1e-300),
                    tolerance: 1e-10,
                });
            }
        }
    }
    Ok(())
}
