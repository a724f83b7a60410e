//! T6: walled MD, deterministic: 1000 steps from the same state in both engines.

use super::walled_md::{spec, LammpsMd};
use super::{Check, Ctx};
use crate::lammps_env::read_csv;
use anyhow::Result;
use jamflow::run::md::start;
use jamflow::run::md::write_md_data;

/// T6: 1000 steps of walled MD from the same state; positions and velocities agree to 1e-9.
pub fn run(cx: &mut Ctx) -> Result<()> {
    let dir = cx.work.join("t6");
    std::fs::create_dir_all(&dir)?;
    for &(n, rate) in &[(400usize, 1e-3), (400, 1e-2)] {
        let sp = spec(n, rate, 1000, 100, 1.0);
        let mut md = start(&sp, jamflow::potential::Harmonic::default())?;
        let data = dir.join(format!("initial_{n}_{rate}.data"));
        write_md_data(&data, &md)?;
        let (out, fin) = (dir.join("lammps.csv"), dir.join("final.csv"));
        LammpsMd {
            data: &data,
            steps: 1000,
            every: 100,
            out: &out,
            profile: None,
            final_state: Some(&fin),
            note: "T6",
        }
        .run(&cx.py, &md)?;
        for _ in 0..1000 {
            md.advance();
        }
        let u = md.state.unwrapped();
        let lx = md.state.cell.lx;
        let l = read_csv(&fin)?;
        let (mut dx, mut dv) = (0.0f64, 0.0f64);
        for r in &l {
            let i = r["id"] as usize - 1;
            let mut ddx = u[i].x - r["x"];
            ddx -= lx * (ddx / lx).round();
            dx = dx.max(ddx.abs()).max((u[i].y - r["y"]).abs());
            dv = dv
                .max((md.vel[i].x - r["vx"]).abs())
                .max((md.vel[i].y - r["vy"]).abs());
        }
        let case = format!("walls N={n} phi=0.9 rate={rate:e}, 1000 steps");
        cx.check(Check {
            tier: "T6",
            case: &case,
            quantity: "max abs position difference",
            jamflow: dx,
            lammps: 0.0,
            difference: dx,
            tolerance: 1e-9,
        });
        cx.check(Check {
            tier: "T6",
            case: &case,
            quantity: "max abs velocity difference",
            jamflow: dv,
            lammps: 0.0,
            difference: dv,
            tolerance: 1e-9,
        });
    }
    Ok(())
}
