//! `cargo xtask validate`: jamflow against LAMMPS on the same inputs, tier by tier.
//!
//! Every row states its tolerance; the reasons are in the README's validation section and
//! next to each tier below.

use crate::lammps::{driver, python, read_csv, read_json, root};
use anyhow::{Context, Result};
use jamflow::analysis::branches::Segmentation;
use jamflow::cell::Cell;
use jamflow::contacts::contact_stats;
use jamflow::io::lammps::{born_modulus_from_c66, read_data, write_data};
use jamflow::minimize::{MinimizeParams, Minimizer, MinimizerKind};
use jamflow::neighbor::NeighborParams;
use jamflow::potential::{Harmonic, PairPotential};
use jamflow::protocol::aqs::{Aqs, AqsParams, Sample};
use jamflow::protocol::prepare::{prepare, random_state};
use jamflow::state::State;
use jamflow::system::System;
use jamflow::vec2::Vec2;
use serde::Serialize;
use std::path::{Path, PathBuf};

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

/// Options of `cargo xtask validate`.
#[derive(clap::Args)]
pub struct ValidateArgs {
    /// T1-T3, T5 and a small fresh T4 (CI; at most 10 minutes).
    #[arg(long)]
    pub quick: bool,
    /// Only these tiers (e.g. --tiers t1,t3).
    #[arg(long, value_delimiter = ',')]
    pub tiers: Vec<String>,
    /// Run against a deliberately wrong engine (the check must then FAIL).
    #[arg(long, value_enum)]
    pub sabotage: Option<Sabotage>,
    /// Where the table goes (markdown and JSON).
    #[arg(long, default_value = "target/validate")]
    pub out: PathBuf,
}

/// One line of the table.
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    tier: String,
    case: String,
    quantity: String,
    jamflow: f64,
    lammps: f64,
    difference: f64,
    /// NaN for an informational row.
    tolerance: f64,
    pass: bool,
}

impl Row {
    /// A row; it passes when `difference <= tolerance` (always, for a NaN tolerance).
    #[allow(clippy::too_many_arguments)]
    pub fn new(tier: &str, case: &str, quantity: &str, j: f64, l: f64, diff: f64, tol: f64) -> Row {
        Row {
            tier: tier.into(),
            case: case.into(),
            quantity: quantity.into(),
            jamflow: j,
            lammps: l,
            difference: diff,
            tolerance: tol,
            pass: tol.is_nan() || diff <= tol,
        }
    }
}

struct Ctx {
    py: PathBuf,
    work: PathBuf,
    sabotage: Option<Sabotage>,
    rows: Vec<Row>,
}

impl Ctx {
    fn k(&self) -> Harmonic {
        Harmonic {
            k: if self.sabotage == Some(Sabotage::K) {
                1.0 + 1e-6
            } else {
                1.0
            },
        }
    }

    /// jamflow's view of a data file, with the tilt-sign sabotage applied.
    fn read(&self, path: &Path) -> Result<State> {
        let mut s = read_data(path)?;
        if self.sabotage == Some(Sabotage::TiltSign) {
            s.cell.tilt = -s.cell.tilt;
        }
        Ok(s)
    }

    /// LAMMPS pxy of a jamflow shear stress, with the pxy-sign sabotage applied.
    fn pxy(&self, sigma: f64) -> f64 {
        let p = jamflow::io::lammps::pxy_from_shear_stress(sigma);
        if self.sabotage == Some(Sabotage::PxySign) {
            -p
        } else {
            p
        }
    }

    fn system(&self, s: State) -> System<Harmonic> {
        System::new(s, self.k(), NeighborParams::default())
    }

    #[allow(clippy::too_many_arguments)]
    fn check(
        &mut self,
        tier: &str,
        case: &str,
        quantity: &str,
        j: f64,
        l: f64,
        diff: f64,
        tol: f64,
    ) {
        let pass = tol.is_nan() || diff <= tol;
        self.rows.push(Row {
            tier: tier.into(),
            case: case.into(),
            quantity: quantity.into(),
            jamflow: j,
            lammps: l,
            difference: diff,
            tolerance: tol,
            pass,
        });
    }

    fn info(&mut self, tier: &str, case: &str, quantity: &str, j: f64, l: f64) {
        self.check(tier, case, quantity, j, l, (j - l).abs(), f64::NAN);
    }

    fn file(&self, name: &str) -> PathBuf {
        self.work.join(name)
    }

    fn lmp(&self, sub: &str, args: &[&str]) -> Result<()> {
        driver(&self.py, sub, args)
    }
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 paths")
}

/// Runs the selected tiers, prints and writes the table; errors if any row fails.
pub fn run(a: ValidateArgs) -> Result<()> {
    let py = python()?;
    let work = root().join(&a.out).join("work");
    std::fs::create_dir_all(&work)?;
    let mut cx = Ctx {
        py,
        work,
        sabotage: a.sabotage,
        rows: Vec::new(),
    };
    let want = |t: &str| a.tiers.is_empty() || a.tiers.iter().any(|x| x.eq_ignore_ascii_case(t));
    let t0 = std::time::Instant::now();
    let timed = |name: &str, t: std::time::Instant| {
        eprintln!(
            "xtask validate: {name} done at {:.0} s",
            t.elapsed().as_secs_f64()
        )
    };
    if want("t1") {
        t1(&mut cx, a.quick)?;
        timed("T1", t0);
    }
    if want("t2") {
        t2(&mut cx, a.quick)?;
        timed("T2", t0);
    }
    if want("t3") {
        t3(&mut cx, a.quick)?;
        timed("T3", t0);
    }
    if want("t5") {
        t5(&mut cx, a.quick)?;
        timed("T5", t0);
    }
    if want("t8") {
        t8(&mut cx, a.quick)?;
        timed("T8", t0);
    }
    if want("t0") || a.tiers.is_empty() {
        self_check(&mut cx)?;
        timed("T0 self-check", t0);
    }
    if want("t4") {
        crate::t4::t4(&mut cx.rows, &cx.py, &cx.work, a.quick)?;
        timed("T4", t0);
    }
    if want("t6") {
        crate::md::t6(&mut cx.rows, &cx.py, &cx.work)?;
        timed("T6", t0);
    }
    if want("t7") {
        crate::md::t7(&mut cx.rows, &cx.py, &cx.work, a.quick)?;
        timed("T7", t0);
    }
    report(
        &cx.rows,
        &root().join(&a.out),
        t0.elapsed().as_secs_f64(),
        a.sabotage,
    )
}

fn report(rows: &[Row], out: &Path, seconds: f64, sabotage: Option<Sabotage>) -> Result<()> {
    let mut md = String::from("| tier | case | quantity | jamflow | LAMMPS | difference | tolerance | result |\n|---|---|---|---|---|---|---|---|\n");
    for r in rows {
        let tol = if r.tolerance.is_nan() {
            "info".to_string()
        } else {
            format!("{:.1e}", r.tolerance)
        };
        let res = if r.tolerance.is_nan() {
            ""
        } else if r.pass {
            "PASS"
        } else {
            "FAIL"
        };
        let esc = |t: &str| t.replace('|', "\\|");
        md.push_str(&format!(
            "| {} | {} | {} | {:.12e} | {:.12e} | {:.3e} | {} | {} |\n",
            r.tier,
            esc(&r.case),
            esc(&r.quantity),
            r.jamflow,
            r.lammps,
            r.difference,
            tol,
            res
        ));
    }
    let fails = rows.iter().filter(|r| !r.pass).count();
    let checked = rows.iter().filter(|r| !r.tolerance.is_nan()).count();
    print!("{md}");
    println!(
        "\n{} passed, {} failed ({} informational rows; {:.0} s)",
        checked - fails,
        fails,
        rows.len() - checked,
        seconds
    );
    std::fs::create_dir_all(out)?;
    std::fs::write(out.join("validate.md"), &md)?;
    let json = serde_json::json!({
        "sabotage": sabotage.map(|s| format!("{s:?}")),
        "seconds": seconds,
        "rows": rows,
    });
    std::fs::write(
        out.join("validate.json"),
        serde_json::to_string_pretty(&json)?,
    )?;
    if fails > 0 {
        anyhow::bail!(
            "{fails} validation rows FAILED (see {}/validate.md)",
            out.display()
        );
    }
    Ok(())
}

/// T1: random overlapping configurations, one evaluation each. Both engines evaluate the same
/// text file; forces are sums of a few pair terms, so they agree to a few ulps of the largest
/// force: 1e-10 leaves six orders of margin and still catches a k off by 1e-6. Stress
/// components are compared relative to the largest |P_ab| of the configuration (pxy of a
/// random configuration is a near-cancelling sum).
fn t1(cx: &mut Ctx, quick: bool) -> Result<()> {
    let ns: &[usize] = if quick {
        &[8, 64, 900]
    } else {
        &[8, 64, 400, 900, 2500]
    };
    t1_cases(cx, ns, &[0.80, 0.90, 1.0], &[0.0, 0.3, 0.4999])
}

fn t1_cases(cx: &mut Ctx, ns: &[usize], phis: &[f64], tilts: &[f64]) -> Result<()> {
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
                cx.check(
                    "T1",
                    &case,
                    "energy",
                    sys.eval.energy,
                    e_l,
                    rel(sys.eval.energy, e_l),
                    1e-10,
                );
                for (q, j) in [
                    ("pxx", stv.pxx),
                    ("pyy", stv.pyy),
                    ("pxy", cx.pxy(stv.shear_stress)),
                ] {
                    let lv = lf(q)?;
                    cx.check("T1", &case, q, j, lv, (j - lv).abs() / scale, 1e-10);
                }
                let lp = lf("press")?;
                cx.check(
                    "T1",
                    &case,
                    "pressure",
                    stv.pressure,
                    lp,
                    (stv.pressure - lp).abs() / scale,
                    1e-10,
                );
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
                cx.check(
                    "T1",
                    &case,
                    "forces (max |dF| / max |F|)",
                    dmax,
                    fmax,
                    dmax / fmax.max(1e-300),
                    1e-10,
                );
            }
        }
    }
    Ok(())
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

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
fn t2(cx: &mut Ctx, quick: bool) -> Result<()> {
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
            cx.check(
                "T2",
                &case,
                "minimized energy",
                sys.eval.energy,
                e_l,
                rel(sys.eval.energy, e_l),
                1e-10,
            );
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
            cx.check(
                "T2",
                &case,
                "non-rattler positions (max deviation)",
                dev,
                0.0,
                dev,
                1e-8,
            );
            cx.check(
                "T2",
                &case,
                "residual |F| <= ftol",
                out.residual,
                l["fnorm"].as_f64().unwrap_or(f64::NAN),
                out.residual,
                1e-12,
            );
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

/// jamflow's AQS samples from a data file: step 0 is the minimization of the input.
fn jamflow_aqs(cx: &Ctx, data: &Path, steps: u64, dgamma: f64, fast: bool) -> Result<Vec<Sample>> {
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
fn t3(cx: &mut Ctx, quick: bool) -> Result<()> {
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
            let tol = AqsParams::default().stress_drop_tol;
            let ev_j = Segmentation::new(&j_sigma, &je, tol).events;
            let ev_l = Segmentation::new(&l_sigma, &le, tol).events;
            let first_j = ev_j.first().copied().unwrap_or(usize::MAX);
            let first_l = ev_l.first().copied().unwrap_or(usize::MAX);
            let upto = first_j.min(first_l).min(j_sigma.len()).min(l_sigma.len());
            let dmax = (0..upto)
                .map(|k| (j_sigma[k] - l_sigma[k]).abs())
                .fold(0.0, f64::max);
            cx.check(
                "T3",
                &case_f,
                "max |d sigma| before the first event",
                dmax,
                0.0,
                dmax,
                1e-9,
            );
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
            cx.check(
                "T3",
                &case_f,
                "step of the first plastic event",
                fj,
                fl,
                (fj - fl).abs(),
                0.0,
            );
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
            cx.check(
                "T3",
                &case,
                "LAMMPS box flips crossed (>= 1)",
                flips_l as f64,
                1.0,
                if flips_l >= 1 { 0.0 } else { 1.0 },
                0.0,
            );
        }
    }
    Ok(())
}

/// T5: the rattler set of minimized states equals LAMMPS `compute rattlers/atom` (same
/// contact rule r < r_i + r_j, iterated to the 3-core): exact, tolerance 0.
fn t5(cx: &mut Ctx, quick: bool) -> Result<()> {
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
        cx.check(
            "T5",
            &case,
            "rattler set (symmetric difference)",
            jset.len() as f64,
            lset.len() as f64,
            sym as f64,
            0.0,
        );
    }
    Ok(())
}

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
fn t8(cx: &mut Ctx, quick: bool) -> Result<()> {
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
                cx.check(
                    "T8",
                    &case,
                    "G_Born vs born/matrix analytic, double count removed",
                    born,
                    an,
                    (born - an).abs() / scale,
                    1e-10,
                );
                let fd = born_modulus_from_c66(lf("c66_numdiff")?, area, pyy);
                cx.check(
                    "T8",
                    &case,
                    "G_Born vs born/matrix numdiff",
                    born,
                    fd,
                    (born - fd).abs() / scale,
                    if minimized { f64::NAN } else { 1e-8 },
                );
            }
        }
    }
    Ok(())
}

/// T0: the check must be able to fail. T1 is re-run on one configuration (N=64, phi=0.9,
/// tilt 0.3) against each deliberately wrong engine setting; the rows that the sabotage
/// touches must FAIL and the others PASS.
fn self_check(cx: &mut Ctx) -> Result<()> {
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
        t1_cases(&mut probe, &[64], &[0.9], &[0.3])?;
        let wrong: Vec<&str> = probe
            .rows
            .iter()
            .filter(|r| r.pass == expect_fail.contains(&r.quantity.as_str()))
            .map(|r| r.quantity.as_str())
            .collect();
        let failed = probe.rows.iter().filter(|r| !r.pass).count();
        let case = format!(
            "sabotage {sab:?}: FAIL expected on {}",
            expect_fail.join(", ")
        );
        cx.check(
            "T0",
            &case,
            "rows whose verdict is not the expected one",
            failed as f64,
            expect_fail.len() as f64,
            wrong.len() as f64,
            0.0,
        );
    }
    Ok(())
}
