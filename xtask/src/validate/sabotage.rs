//! T0: the check must be able to fail. Deliberately wrong engine settings (`--sabotage`, and
//! the self-check that runs T1 against each of them).

use super::{Check, Ctx};
use anyhow::Result;

/// A deliberately wrong engine setting, to show that the comparison can fail.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Sabotage {
    /// Spring constant k = 1 + 1e-6 on the jamflow side.
    K,
    /// jamflow reads the box tilt with the wrong sign.
    TiltSign,
    /// jamflow reports LAMMPS's pxy as +sigma instead of -sigma.
    PxySign,
}

/// T0: the check must be able to fail. T1 is re-run on one configuration (N=64, phi=0.9,
/// tilt 0.3) against each deliberately wrong engine setting; the rows that the sabotage
/// touches must FAIL and the others PASS.
pub fn run(cx: &mut Ctx) -> Result<()> {
    let all = [
        "energy",
        "pxx",
        "pyy",
        "pxy",
        "pressure",
        "forces (max |dF| / max |F|)",
    ];
    for (sab, expect_fail) in [
        (Sabotage::K, &all[..]),
        (Sabotage::TiltSign, &all[..]),
        (Sabotage::PxySign, &["pxy"][..]),
    ] {
        let mut probe = Ctx {
            py: cx.py.clone(),
            work: cx.work.clone(),
            sabotage: Some(sab),
            rows: Vec::new(),
        };
        super::energy_forces::cases(&mut probe, &[64], &[0.9], &[0.3])?;
        let wrong: Vec<&str> = probe
            .rows
            .iter()
            .filter(|r| r.pass() == expect_fail.contains(&r.quantity()))
            .map(|r| r.quantity())
            .collect();
        let failed = probe.rows.iter().filter(|r| !r.pass()).count();
        let case = format!(
            "sabotage {sab:?}: FAIL expected on {}",
            expect_fail.join(", ")
        );
        cx.check(Check {
            tier: "T0",
            case: &case,
            quantity: "rows whose verdict is not the expected one",
            jamflow: failed as f64,
            lammps: expect_fail.len() as f64,
            difference: wrong.len() as f64,
            tolerance: 0.0,
        });
    }
    Ok(())
}
