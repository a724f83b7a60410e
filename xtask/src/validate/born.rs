//! T8: the Born (affine) shear modulus against LAMMPS `compute born/matrix`.

use super::{s, Check, Ctx};
use crate::lammps_env::read_json;
use anyhow::{Context, Result};
use jamflow::cell::Cell;
use jamflow::io::lammps::{born_modulus_from_c66, write_data};
use jamflow::minimize::MinimizeParams;
use jamflow::potential::PairPotential;
use jamflow::protocol::prepare::{prepare, random_state};

/// T8: the Born (affine) shear modulus against LAMMPS `compute born/matrix`, over every pair
/// (no rattler removal, as LAMMPS), on random overlapping states and prepared minima, at tilt 0
/// and 0.3. LAMMPS's C66 is a Lagrangian-strain derivative; `born_modulus_from_c66` gives the
/// relation G_Born = C66/A - P_yy (derived there). Differences are relative to
/// |G_Born| + |P_yy|, the size of the two parts, which nearly cancel in random states.
///
/// - The analytic path of LAMMPS 2025.7.22 counts the -U'/r x^2 y^2/r^2 term twice with pair
///   harmonic/cut (see lammps-inputs/born.in); with that sum removed (computed here from
///   jamflow's contacts) it is a sum of the same pair terms as ours: 1e-10, as T1.
/// - The `numdiff` path (central differences of the virial at strain 1e-6) has truncation
///   O(delta^2) ~ 1e-12 and rounding ~ EPS |W| / delta ~ 1e-10: 1e-8 on random states. At
///   minima it is information only: minima hold contacts with overlaps ~1e-15, which open
///   and close within +-1e-6 of strain, a kink of U'' = 2k that the difference cannot see
///   (1.4e-4 relative at N = 2500: two such contacts).
pub fn run(cx: &mut Ctx, quick: bool) -> Result<()> {
    let ns: &[usize] = if quick { &[64, 900] } else { &[64, 900, 2500] };
    for &n in ns {
        for &tilt in &[0.0, 0.3] {
            for minimized in [false, true] {
                let kind = if minimized { "minimum" } else { "random" };
                let case = format!("N={n} phi=0.9 tilt={tilt} {kind}");
                let st = if minimized {
                    let (mut st, _) = prepare(n, 0.9, 5, MinimizeParams::default())?;
                    st.cell = Cell::new(st.cell.lx, st.cell.ly, tilt)?;
                    st
                } else {
                    let mut st = random_state(n, 0.9, 23 + n as u64)?;
                    st.cell = Cell::new(st.cell.lx, st.cell.ly, tilt)?;
                    st
                };
                let tag = format!("t8_{n}_{tilt}_{kind}");
                let data = cx.file(&format!("{tag}.data"));
                write_data(&data, &st)?;
                let json = cx.file(&format!("{tag}.json"));
                cx.lmp("born", &["--data", s(&data), "--out", s(&json)])?;
                let l = read_json(&json)?;
                let lf = |k: &str| l[k].as_f64().with_context(|| format!("LAMMPS {k}"));
                let (area, pyy) = (lf("area")?, lf("pyy")?);
                let sys = cx.system(cx.read(&data)?);
                let st = &sys.state;
                let active = vec![true; st.len()];
                let born = jamflow::hessian::born_modulus(
                    &st.pos,
                    &st.radius,
                    &st.cell,
                    &sys.neighbors,
                    &sys.potential,
                    &active,
                );
                // the term LAMMPS's analytic path counts twice, sum -U'/r x^2 y^2 / r^2
                let mut twice = 0.0;
                for [i, j] in sys.contacts() {
                    let (i, j) = (i as usize, j as usize);
                    let d = st.cell.min_image(st.pos[j] - st.pos[i]);
                    let r = d.norm();
                    let du = -sys.potential.force(r, st.radius[i] + st.radius[j]);
                    twice += -du / r * d.x * d.x * d.y * d.y / (r * r);
                }
                // relative to the size of the two parts, which nearly cancel in random states
                let scale = born.abs() + pyy.abs();
                let an = born_modulus_from_c66(lf("c66")? - twice, area, pyy);
                cx.check(Check {
                    tier: "T8",
                    case: &case,
                    quantity: "G_Born vs born/matrix analytic, double count removed",
                    jamflow: born,
                    lammps: an,
                    difference: (born - an).abs() / scale,
                    tolerance: 1e-10,
                });
                let fd = born_modulus_from_c66(lf("c66_numdiff")?, area, pyy);
                cx.check(Check {
                    tier: "T8",
                    case: &case,
                    quantity: "G_Born vs born/matrix numdiff",
                    jamflow: born,
                    lammps: fd,
                    difference: (born - fd).abs() / scale,
                    tolerance: if minimized { f64::NAN } else { 1e-8 },
                });
            }
        }
    }
    Ok(())
}
