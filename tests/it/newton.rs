//! The default Newton minimizer against the plain path, and the trajectory's independence of
//! the checkpoint interval (kill and resume, bytes compared).

use crate::util::{count_lines, default_aqs, ok, start_and_kill, tmp};
use jamflow::minimize::{MinimizeParams, Minimizer, MinimizerKind};
use jamflow::neighbor::NeighborParams;
use jamflow::potential::{Harmonic, Hertzian, PairPotential};
use jamflow::protocol::aqs::{preshear, Aqs, AqsParams, Event, Sample};
use jamflow::protocol::prepare::random_state;
use jamflow::system::System;
use std::path::Path;
use std::time::Instant;

/// 200 AQS steps from a steady state (pre-sheared to 0.05) with the given minimizer, and the
/// number of steps whose minimization fell back.
fn run(n: usize, phi: f64, minimizer: MinimizerKind) -> (Vec<(Sample, Option<Event>)>, u64) {
    run_with(Harmonic::default(), n, phi, minimizer)
}

/// [`run`] with the potential `potential`.
fn run_with<P: PairPotential>(
    potential: P,
    n: usize,
    phi: f64,
    minimizer: MinimizerKind,
) -> (Vec<(Sample, Option<Event>)>, u64) {
    let st = random_state(n, phi, 5).unwrap();
    let sys = preshear(System::new(st, potential, NeighborParams::default()), 0.05);
    let params = MinimizeParams {
        minimizer,
        ..Default::default()
    };
    let mut aqs = Aqs::start(
        sys,
        Minimizer::new(params),
        AqsParams {
            steps: 200,
            eigenvalue: true,
            ..Default::default()
        },
    );
    let mut fallbacks = 0;
    let steps = (0..200)
        .map(|_| {
            let f0 = aqs.minimizer.newton_stats().fallbacks;
            let r = aqs.advance();
            fallbacks += aqs.minimizer.newton_stats().fallbacks - f0;
            r
        })
        .collect();
    (steps, fallbacks)
}

fn median(mut v: Vec<u64>) -> u64 {
    v.sort();
    v[v.len() / 2]
}

/// Both stop at |F| <= 1e-12 in the same basin on elastic branches, so sigma differs by
/// ~|F| |dsigma/dx|, far below 1e-10; the first plastic event falls on the same step; the
/// Newton path needs a fraction of the evaluations and falls back at no elastic step before
/// the first event.
#[test]
fn default_and_plain_paths_agree_before_the_first_event() {
    let (n, phi) = (400, 0.86);
    let (newton, fallbacks) = run(n, phi, MinimizerKind::Newton);
    let (plain, _) = run(n, phi, MinimizerKind::Cg);
    let first = |r: &[(Sample, Option<Event>)]| r.iter().position(|(_, e)| e.is_some());
    let events = |r: &[(Sample, Option<Event>)]| r.iter().filter(|(_, e)| e.is_some()).count();
    let (ef, ep) = (first(&newton), first(&plain));
    eprintln!(
        "N={n} phi={phi}: first event at step {ef:?} (plain {ep:?}); events {} (plain {}); \
         Newton fallback steps {fallbacks}",
        events(&newton),
        events(&plain)
    );
    assert_eq!(ef, ep, "first event");
    let upto = ef.unwrap_or(newton.len());
    assert!(upto > 10, "an elastic branch to compare: {upto} steps");
    for k in 0..upto {
        let (a, b) = (&newton[k].0, &plain[k].0);
        assert!(a.converged && b.converged, "step {k}");
        let d = (a.shear_stress - b.shear_stress).abs();
        assert!(d < 1e-10, "step {k}: sigma differs by {d:e}");
    }
    let evals = |r: &[(Sample, Option<Event>)]| {
        median(r[..upto].iter().map(|(s, _)| s.force_evals).collect())
    };
    let (en, ep) = (evals(&newton), evals(&plain));
    eprintln!("median evaluations per elastic step: Newton {en}, plain CG {ep}");
    let on_events = |r: &[(Sample, Option<Event>)]| -> Vec<(u64, u64)> {
        r.iter()
            .filter(|(_, e)| e.is_some())
            .map(|(s, _)| (s.step, s.force_evals))
            .collect()
    };
    eprintln!(
        "evaluations on event steps (step, evals): Newton {:?}, plain CG {:?}",
        on_events(&newton),
        on_events(&plain)
    );
    assert!(en * 10 < ep, "Newton {en} vs plain {ep}");
    // the modulus and the eigenvalue of every elastic step come from the same factor
    for (s, _) in &newton[..upto] {
        assert!(s.response.shear_modulus.is_finite(), "step {}", s.step);
        assert!(s.response.lowest_eigenvalue > 0.0, "step {}", s.step);
    }
    // every step converged, events included
    assert!(newton.iter().all(|(s, _)| s.converged));
    assert!(
        newton[..upto]
            .iter()
            .all(|(s, _)| s.residual_force <= 1e-12),
        "converged"
    );
}

/// The same agreement for the Hertzian potential, whose contact stiffness vanishes at contact
/// (V'' ~ h^(1/2)): the first event on the same step, sigma equal before it to 1e-12 (both
/// stop at |F| <= 1e-12 in the same basin; sigma is 2.7e-4 here, so the harmonic test's
/// 1e-10 would allow 4e-7 of it; 7e-14 is seen), and a tenth of the plain path's
/// evaluations (15 against 789 seen).
#[test]
fn default_and_plain_paths_agree_for_the_hertzian_potential() {
    let (n, phi) = (256, 0.86);
    let (newton, fallbacks) = run_with(Hertzian::default(), n, phi, MinimizerKind::Newton);
    let (plain, _) = run_with(Hertzian::default(), n, phi, MinimizerKind::Cg);
    let first = |r: &[(Sample, Option<Event>)]| r.iter().position(|(_, e)| e.is_some());
    let (ef, ep) = (first(&newton), first(&plain));
    let upto = ef.unwrap_or(newton.len());
    let worst = (0..upto)
        .map(|k| (newton[k].0.shear_stress - plain[k].0.shear_stress).abs())
        .fold(0.0, f64::max);
    let evals = |r: &[(Sample, Option<Event>)]| {
        median(r[..upto].iter().map(|(s, _)| s.force_evals).collect())
    };
    let (en, ep_evals) = (evals(&newton), evals(&plain));
    eprintln!(
        "Hertzian N={n} phi={phi}: first event at step {ef:?} (plain {ep:?}); worst sigma \
         difference {worst:e} (sigma {:e}); median evaluations {en} vs {ep_evals}; Newton \
         fallback steps {fallbacks}",
        newton[0].0.shear_stress
    );
    assert_eq!(ef, ep, "first event");
    assert!(upto > 10, "an elastic branch to compare: {upto} steps");
    assert!(newton[..upto]
        .iter()
        .all(|(s, _)| s.converged && s.residual_force <= 1e-12));
    assert!(worst < 1e-12, "sigma differs by {worst:e}");
    assert!(en * 10 < ep_evals, "Newton {en} vs plain {ep_evals}");
    assert!(newton[..upto]
        .iter()
        .all(|(s, _)| s.response.shear_modulus > 0.0));
}

// ---------------------------------------------------------------------------------------------
// the trajectory does not depend on checkpoint_every

#[test]
fn trajectory_is_the_same_for_any_checkpoint_interval_killed_and_resumed() {
    same_trajectory_for_any_checkpoint_interval("300", "0.86", false);
}

/// Below phi_c every step starts from an unjammed minimum: the Gauss-Newton path, chosen per
/// step from the previous minimum's pressure, resumes to the same bits too.
#[test]
fn an_unjammed_trajectory_is_the_same_for_any_checkpoint_interval_killed_and_resumed() {
    same_trajectory_for_any_checkpoint_interval("300", "0.83", true);
}

/// `unjammed`: every minimum of the run is unjammed (checked), so every step took the
/// Gauss-Newton path.
fn same_trajectory_for_any_checkpoint_interval(n: &'static str, phi: &'static str, unjammed: bool) {
    let d = tmp();
    let p = d.path();
    let args = |every: &'static str, out: &'static str| -> Vec<&'static str> {
        vec![
            "aqs",
            "--n",
            n,
            "--phi",
            phi,
            "--seed",
            "2",
            "--steps",
            "300",
            "--checkpoint-every",
            every,
            "--snapshot-every",
            "50",
            "--dump-every",
            "100",
            "--quiet",
            "--out",
            out,
        ]
    };
    // the reference, never checkpointed before the end
    ok(p, &args("0", "A"));
    assert_eq!(count_lines(&p.join("A/observables.csv")), 302);
    if unjammed {
        let obs = std::fs::read_to_string(p.join("A/observables.csv")).unwrap();
        let col = obs
            .lines()
            .next()
            .unwrap()
            .split(',')
            .position(|c| c == "pressure");
        for line in obs.lines().skip(1) {
            let pressure: f64 = line.split(',').nth(col.unwrap()).unwrap().parse().unwrap();
            assert!(pressure <= 1e-7, "a jammed minimum: {line}");
        }
    }
    for (every, dir) in [("7", "B"), ("13", "C")] {
        let obs = p.join(dir).join("observables.csv");
        let mut killed = start_and_kill(p, &args(every, dir), &obs, 80);
        let mut kills = u32::from(killed);
        while killed {
            let at = count_lines(&obs) + 60;
            killed = start_and_kill(p, &["aqs", "--resume", dir, "--quiet"], &obs, at);
            kills += u32::from(killed);
        }
        eprintln!("checkpoint_every {every}: killed {kills} times");
        assert!(kills >= 1, "the run ended before the first kill");
        for f in [
            "observables.csv",
            "events.csv",
            "final.data",
            "trajectory.lammpstrj",
            "snapshots/index.csv",
            "snapshots/pos_00000300.npy",
        ] {
            let (a, b) = (
                std::fs::read(p.join("A").join(f)).unwrap(),
                std::fs::read(p.join(dir).join(f)).unwrap(),
            );
            assert!(a == b, "{f} differs (checkpoint_every 0 vs {every})");
        }
    }
}

/// Per-step counts of the default path from a data file (`NEWTON_DATA`, default the
/// benchmark's N = 900 start): `cargo test --release --test it newton:: per_step -- --ignored
/// --nocapture`.
#[test]
#[ignore = "a diagnostic: needs target/bench/start_900_0.86.data from `cargo xtask bench`"]
fn per_step() {
    let path = std::env::var("NEWTON_DATA").unwrap_or_else(|_| {
        concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/target/bench/start_900_0.86.data"
        )
        .into()
    });
    let steps: u64 = std::env::var("NEWTON_STEPS").map_or(200, |s| s.parse().unwrap());
    let st = jamflow::io::lammps::read_data(Path::new(&path)).unwrap();
    let sys = System::new(st, Harmonic::default(), NeighborParams::default());
    let mut params = MinimizeParams::default();
    if let Ok(r) = std::env::var("NEWTON_RATIO") {
        params.newton.refactor_ratio = r.parse().unwrap();
    }
    let aqs_params = AqsParams {
        eigenvalue: std::env::var("NEWTON_EIGENVALUE").is_ok(),
        ..Default::default()
    };
    let mut aqs = Aqs::start(sys, Minimizer::new(params), aqs_params);
    let t0 = Instant::now();
    let (mut evals, mut facts) = (0, 0);
    for _ in 0..steps {
        let f0 = aqs.factor_cache().factorizations();
        let q0 = aqs.factor_cache().profile;
        let s0 = aqs.minimizer.newton_stats();
        let t = Instant::now();
        let (s, e) = aqs.advance();
        let s1 = aqs.minimizer.newton_stats();
        evals += s.force_evals;
        facts += aqs.factor_cache().factorizations() - f0;
        eprintln!(
            "step {:4} evals {:6} iters {:5} fact {:3} shifted {} fallback {} (evals {:6}) \
             {:7.2} ms event {} |F| {:.1e} lambda {:.3e} solves {} ({:.2} ms)",
            s.step,
            s.force_evals,
            s.iterations,
            aqs.factor_cache().factorizations() - f0,
            s1.shifted - s0.shifted,
            s1.fallbacks - s0.fallbacks,
            s1.fallback_evals - s0.fallback_evals,
            t.elapsed().as_secs_f64() * 1e3,
            e.is_some() as u8,
            s.residual_force,
            s.response.lowest_eigenvalue,
            aqs.factor_cache().profile.solve_count - q0.solve_count,
            1e3 * (aqs.factor_cache().profile.solves - q0.solves),
        );
    }
    eprintln!(
        "total {:.2} s, {evals} evaluations, {facts} factorizations; profile {:?}",
        t0.elapsed().as_secs_f64(),
        aqs.factor_cache().profile
    );
}

/// faer's AMD against the nested dissection of `hessian::ordering` on the shifted Hessian of
/// the benchmark's start states: nnz(L) and the numeric factorization time (median of 21).
/// `cargo test --release --test it newton:: orderings -- --ignored --nocapture`
#[test]
#[ignore = "a measurement: needs target/bench/start_*.data from `cargo xtask bench`"]
fn orderings() {
    use jamflow::hessian::{assemble_shifted, FactorCache, Factorization, Ordering};
    for name in [
        "start_900_0.86.data",
        "start_900_0.846.data",
        "start_2500_0.86.data",
    ] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("target/bench")
            .join(name);
        let Ok(st) = jamflow::io::lammps::read_data(&path) else {
            panic!("{} missing", path.display());
        };
        let sys = System::new(st, Harmonic::default(), NeighborParams::default());
        let s = &sys.state;
        let rattler = jamflow::contacts::rattlers(s.len(), &sys.contacts());
        let h = assemble_shifted(
            &s.pos,
            &s.radius,
            &s.cell,
            &sys.neighbors,
            &sys.potential,
            &rattler,
            false,
        );
        for ordering in [Ordering::Amd, Ordering::NestedDissection] {
            for kind in [Factorization::Simplicial, Factorization::Supernodal] {
                let mut c = FactorCache::with_ordering(kind, ordering);
                let t = Instant::now();
                c.factorize(&h).unwrap();
                let first = t.elapsed().as_secs_f64();
                let mut ts: Vec<f64> = (0..21)
                    .map(|_| {
                        let t = Instant::now();
                        c.factorize(&h).unwrap();
                        t.elapsed().as_secs_f64()
                    })
                    .collect();
                ts.sort_by(f64::total_cmp);
                eprintln!(
                    "{name}: {ordering:?} {kind:?}: nnz(L) {}, analysis + factorization {:.2} ms, \
                     factorization {:.2} ms",
                    c.factor_nnz(),
                    1e3 * first,
                    1e3 * ts[10]
                );
            }
        }
    }
}

/// Validation T3's box-flip case (N = 256, phi = 0.9, tilt 0.49, seed 21): at step 236 plain
/// CG from the affine image leaves the elastic branch one step before it ends (so does
/// LAMMPS's CG); the default path, started from the linear-response prediction, stays on it.
/// The branch is real: plain CG in 10 substeps of dgamma / 10 from step 235 lands on the
/// default path's minimum to 1e-9 (and so does 200 substeps, checked by hand), and both
/// paths are together again at step 237.
#[test]
fn the_default_path_follows_a_branch_to_its_end_where_cg_leaves_it_early() {
    use jamflow::cell::Cell;
    let mut st = random_state(256, 0.9, 21).unwrap();
    st.cell = Cell::new(st.cell.lx, st.cell.ly, 0.49).unwrap();
    let mut sys = System::new(st, Harmonic::default(), NeighborParams::default());
    Minimizer::new(MinimizeParams::default()).minimize(&mut sys);
    let params = |minimizer, dgamma| {
        (
            MinimizeParams {
                minimizer,
                ..Default::default()
            },
            AqsParams {
                dgamma,
                ..Default::default()
            },
        )
    };
    let path = |minimizer| {
        let (m, a) = params(minimizer, 5e-5);
        let mut aqs = Aqs::start(sys.clone(), Minimizer::new(m), a);
        let mut out = vec![(aqs.last.shear_stress, aqs.sys.clone())];
        for _ in 0..237 {
            aqs.advance();
            out.push((aqs.last.shear_stress, aqs.sys.clone()));
        }
        out
    };
    let (cg, newton) = (path(MinimizerKind::Cg), path(MinimizerKind::Newton));
    for k in 0..236 {
        let d = (cg[k].0 - newton[k].0).abs();
        assert!(d < 1e-9, "step {k}: |d sigma| = {d:e}");
    }
    let (m, a) = params(MinimizerKind::Cg, 5e-6);
    let mut fine = Aqs::start(cg[235].1.clone(), Minimizer::new(m), a);
    for _ in 0..10 {
        fine.advance();
    }
    let q = fine.last.shear_stress;
    eprintln!(
        "step 236: plain CG {:.10e}, default {:.10e}, 10 substeps {q:.10e}",
        cg[236].0, newton[236].0
    );
    assert!(
        (cg[236].0 - newton[236].0).abs() > 1e-5,
        "CG stayed on the branch"
    );
    assert!(
        (newton[236].0 - q).abs() < 1e-9,
        "the branch ends before step 236"
    );
    assert!(
        (cg[237].0 - newton[237].0).abs() < 1e-9,
        "not together at step 237"
    );
}

/// Below |F|'s rounding floor (ftol 1e-20: positions of size L carry ulp(L), so |F| cannot
/// fall below ~1e-14 here) the minimizer stops after a bounded number of factorizations,
/// on its fallback's line search, instead of refactorizing at every iteration up to the
/// iteration cap (which it did: at N = 10^4 and ftol 2e-12 a step ran for hours).
#[test]
fn the_minimizer_stops_at_the_rounding_floor() {
    let st = random_state(256, 0.86, 4).unwrap();
    let mut sys = System::new(st, Harmonic::default(), NeighborParams::default());
    // the cap makes the old behaviour a failure (MaxIterations), not a hang
    let mut m = Minimizer::new(MinimizeParams {
        ftol: 1e-20,
        max_iterations: 20_000,
        ..Default::default()
    });
    let out = m.minimize(&mut sys);
    let facts = m.newton_stats().factorizations;
    eprintln!("{out:?}, {facts} factorizations");
    assert!(!out.converged(), "1e-20 is below the floor: {out:?}");
    assert_ne!(
        out.stop,
        jamflow::minimize::StopReason::MaxIterations,
        "{out:?}"
    );
    assert!(out.residual < 1e-12, "it reached the floor first: {out:?}");
    assert!(facts < 500, "{facts} factorizations");
}

/// `aqs.stop_unjammed` (the default) touches unjammed steps only. Far above phi_c no energy
/// comes near the certificate's (~0.3 N 1e-14 k d^2), so a jammed run is the same bits with
/// it and without it. Below phi_c every step stops early, as converged and unjammed, for
/// fewer evaluations in all than minimizing each to ftol.
#[test]
fn the_unjammed_stop_leaves_jammed_runs_alone_and_shortens_unjammed_steps() {
    let aqs_run = |phi: f64, seed: u64, stop: bool| {
        let st = random_state(256, phi, seed).unwrap();
        let sys = System::new(st, Harmonic::default(), NeighborParams::default());
        let mut aqs = default_aqs(
            sys,
            AqsParams {
                steps: 60,
                stop_unjammed: stop,
                ..Default::default()
            },
        );
        (0..60).map(|_| aqs.advance().0).collect::<Vec<Sample>>()
    };
    let bits = |r: &[Sample]| {
        r.iter()
            .map(|s| (s.energy.to_bits(), s.shear_stress.to_bits(), s.force_evals))
            .collect::<Vec<_>>()
    };
    assert_eq!(
        bits(&aqs_run(0.86, 3, true)),
        bits(&aqs_run(0.86, 3, false))
    );
    let (stopped, full) = (aqs_run(0.82, 4, true), aqs_run(0.82, 4, false));
    let evals = |r: &[Sample]| r.iter().map(|s| s.force_evals).sum::<u64>();
    for (a, b) in stopped.iter().zip(&full) {
        assert!(a.converged && b.converged, "step {}", a.step);
        assert!(a.pressure <= 1e-7 && b.pressure <= 1e-7, "step {}", a.step);
    }
    assert!(
        stopped.iter().any(|s| s.residual_force > 1e-12),
        "no step stopped early"
    );
    assert!(
        evals(&stopped) < evals(&full),
        "{} against {} to ftol",
        evals(&stopped),
        evals(&full)
    );
}

/// The unjammed stop does not change where the run goes next: from each unjammed state of a
/// run near phi_c (N = 128 at 0.835, where it unjams and jams again), the next strain step,
/// minimized to ftol, jams or stays unjammed alike from the stopped state and from the same
/// state minimized on to ftol. (At N = 400, phi = 0.843, over 2000 steps of two seeds: 1498
/// states, 7 of them jamming on the next step, none differing.)
#[test]
fn the_next_step_jams_alike_from_a_stopped_and_a_fully_minimized_unjammed_state() {
    use jamflow::hessian::FactorCache;
    use jamflow::minimize::Start;
    use jamflow::protocol::prepare::prepare;
    let (st, _) = prepare(128, 0.835, 2, MinimizeParams::default()).unwrap();
    let sys = System::new(st, Harmonic::default(), NeighborParams::default());
    let mut aqs = default_aqs(
        sys,
        AqsParams {
            steps: 100,
            ..Default::default()
        },
    );
    let to_ftol = |sys: &mut System<Harmonic>| {
        let mut m = Minimizer::new(MinimizeParams::default());
        m.start = Start::Unjammed;
        assert!(m
            .minimize_with(sys, &mut FactorCache::default())
            .converged());
        sys.stress().pressure <= 1e-7
    };
    let (mut stays, mut jams) = (0, 0);
    for _ in 0..100 {
        let (s, _) = aqs.advance();
        if s.pressure > 1e-7 {
            continue;
        }
        let mut stopped = aqs.sys.clone();
        let mut full = aqs.sys.clone();
        assert!(to_ftol(&mut full), "step {}: unjammed at ftol too", s.step);
        stopped.state.shear_affine(5e-5);
        full.state.shear_affine(5e-5);
        let unjammed = to_ftol(&mut stopped);
        assert_eq!(unjammed, to_ftol(&mut full), "step {}", s.step);
        if unjammed {
            stays += 1
        } else {
            jams += 1
        }
    }
    eprintln!("{stays} unjammed states stayed unjammed, {jams} jammed on the next step");
    assert!(stays >= 10 && jams > 0, "{stays} stayed, {jams} jammed");
}
