//! T5: the rattler set of minimized states against LAMMPS `compute rattlers/atom`.

use super::{s, Check, Ctx};
use crate::lammps_env::read_json;
use anyhow::{Context, Result};
use jamflow::contacts::contact_stats;
use jamflow::io::lammps::write_data;
use jamflow::minimize::MinimizeParams;
use jamflow::protocol::prepare::prepare;

/// T5: the rattler set of minimized states equals LAMMPS `compute rattlers/atom` (same
/// contact rule r < r_i + r_j, iterated to the 3-core): exact, tolerance 0.
pub fn run(cx: &mut Ctx, quick: bool) -> Result<()> {
    let phis: &[f64] = if quick {
        &[0.846, 0.86, 0.9]
    } else {
        &[0.846, 0.85, 0.86, 0.9, 1.0]
    };
    for &phi in phis {
        let n = 900;
        let case = format!("N={n} phi={phi}");
        let (st, _) = prepare(n, phi, 9, MinimizeParams::default())?;
        let data = cx.file(&format!("t5_{phi}.data"));
        write_data(&data, &st)?;
        let json = cx.file(&format!("t5_{phi}.json"));
        cx.lmp("rattlers", &["--data", s(&data), "--out", s(&json)])?;
        let l = read_json(&json)?;
        let lset: Vec<u64> = l["rattlers"]
            .as_array()
            .context("rattlers")?
            .iter()
            .filter_map(|v| v.as_u64())
            .collect();
        let sys = cx.system(cx.read(&data)?);
        let c = contact_stats(n, &sys.contacts());
        let jset: Vec<u64> = (0..n)
            .filter(|&i| c.rattler[i])
            .map(|i| i as u64 + 1)
            .collect();
        let sym = jset.iter().filter(|i| !lset.contains(i)).count()
            + lset.iter().filter(|i| !jset.contains(i)).count();
        cx.check(Check {
            tier: "T5",
            case: &case,
            quantity: "rattler set (symmetric difference)",
            jamflow: jset.len() as f64,
            lammps: lset.len() as f64,
            difference: sym as f64,
            tolerance: 0.0,
        });
    }
    Ok(())
}
