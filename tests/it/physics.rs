//! Physics tests of the engine through its public API: analytic two-disc values, forces and
//! stresses against finite differences of the energy, symmetries (translation, box flip),
//! minimizer convergence, elastic reversibility, neighbor-list validity under shear, and
//! bitwise determinism.
//!
//! Every comparison is between two independent computations (an analytic formula, a finite
//! difference of the energy, a brute-force O(N^2) kernel written here, or a physically
//! equivalent configuration), and every tolerance is derived in a comment from a rounding or
//! truncation estimate. Unit roundoff: EPS = 2^-52 ~ 2.2e-16.

use crate::util::{default_aqs, parallel_at_small_n};
use jamflow::cell::Cell;
use jamflow::contacts::contact_stats;
use jamflow::minimize::{MinimizeParams, Minimizer, MinimizerKind};
use jamflow::neighbor::NeighborParams;
use jamflow::potential::Harmonic;
use jamflow::protocol::aqs::{Aqs, AqsParams};
use jamflow::protocol::prepare::random_state;
use jamflow::state::{Species, State};
use jamflow::system::System;
use jamflow::vec2::Vec2;
use std::collections::BTreeSet;

const EPS: f64 = f64::EPSILON;
const K: f64 = 1.0;

// ------------------------------------------------------------------------------------------
// Helpers
// ------------------------------------------------------------------------------------------

fn system(state: State) -> System<Harmonic> {
    System::new(state, Harmonic::default(), NeighborParams::default())
}

fn comp(v: Vec2, c: usize) -> f64 {
    if c == 0 {
        v.x
    } else {
        v.y
    }
}

fn set_comp(v: &mut Vec2, c: usize, x: f64) {
    if c == 0 {
        v.x = x
    } else {
        v.y = x
    }
}

/// Shortest lattice image of `raw` by explicit search over m a + n b (independent of
/// `Cell::min_image` and of the neighbor list's stored images).
fn brute_image(c: &Cell, raw: Vec2) -> Vec2 {
    let bx = c.tilt * c.ly;
    let n0 = -(raw.y / c.ly).round();
    let mut best = Vec2::new(f64::INFINITY, f64::INFINITY);
    for n in [n0 - 1.0, n0, n0 + 1.0] {
        let y = raw.y + n * c.ly;
        let x0 = raw.x + n * bx;
        let m0 = -(x0 / c.lx).round();
        for m in [m0 - 1.0, m0, m0 + 1.0] {
            let v = Vec2::new(x0 + m * c.lx, y);
            if v.norm2() < best.norm2() {
                best = v;
            }
        }
    }
    best
}

/// One pair of the brute-force reference: r_ij = r_j - r_i (minimum image), its length and
/// contact distance.
#[derive(Clone, Copy, Debug)]
struct PairGeom {
    i: usize,
    j: usize,
    d: Vec2,
    r: f64,
    rc: f64,
}

/// Brute-force O(N^2) evaluation, written independently of `jamflow::force`.
struct Reference {
    energy: f64,
    forces: Vec<Vec2>,
    virial: [[f64; 2]; 2],
    /// Pairs in contact (r < rc), i < j in lexicographic order.
    contacts: Vec<PairGeom>,
    /// Pairs with r < rc + margin (contacts and near-contacts).
    near: Vec<PairGeom>,
}

fn reference(s: &State, margin: f64) -> Reference {
    let n = s.len();
    let mut out = Reference {
        energy: 0.0,
        forces: vec![Vec2::ZERO; n],
        virial: [[0.0; 2]; 2],
        contacts: vec![],
        near: vec![],
    };
    for i in 0..n {
        for j in i + 1..n {
            let d = brute_image(&s.cell, s.pos[j] - s.pos[i]);
            let rc = s.radius[i] + s.radius[j];
            let r2 = d.norm2();
            if r2 >= (rc + margin) * (rc + margin) {
                continue;
            }
            let r = r2.sqrt();
            let g = PairGeom { i, j, d, r, rc };
            out.near.push(g);
            if r < rc {
                let delta = rc - r;
                out.energy += K * delta * delta;
                let f = d * (2.0 * K * delta / r); // on j, away from i
                out.forces[j] += f;
                out.forces[i] -= f;
                out.virial[0][0] += d.x * f.x;
                out.virial[1][1] += d.y * f.y;
                out.virial[0][1] += d.x * f.y;
                out.virial[1][0] += d.y * f.x;
                out.contacts.push(g);
            }
        }
    }
    out
}

/// Bound on |d^3 V / dx^3| of one contact along a coordinate axis (a strain that moves d_x by
/// e d_c multiplies it by |d_c|^3). For V = k (rc - r)^2 and r = |d|: along a coordinate axis,
/// V''' = 3 V'' r' r'' + V' r''' with V'' = 2k, |r' r''| <= cos(t) sin^2(t) / r <= 0.385 / r,
/// |r'''| <= 3 cos(t) sin^2(t) / r^2 <= 1.155 / r^2 and |V'| = 2 k delta, so
/// |V'''| <= 2.31 k (1/r + delta/r^2) = 2.31 k rc / r^2.
fn third_derivative_bound(g: &PairGeom) -> f64 {
    2.31 * K * g.rc / (g.r * g.r)
}

/// Absolute error of one separation r_j - r_i + (lattice shift) computed in floating point
/// from coordinates of magnitude <= `scale`: a handful of roundings of size EPS * scale
/// (input coordinates, the subtraction, the lattice shift m lx + n tilt ly).
fn separation_error(scale: f64) -> f64 {
    4.0 * EPS * scale
}

fn max_abs_diff(a: &[Vec2], b: &[Vec2]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| (*p - *q).max_abs())
        .fold(0.0, f64::max)
}

/// Plain CG's minimum of a fresh quench (the cases below were chosen on its minima; the
/// near-flip case needs one with no contact within 1e-5 of opening).
fn minimized(n: usize, phi: f64, seed: u64) -> System<Harmonic> {
    let mut sys = system(random_state(n, phi, seed).unwrap());
    let out = Minimizer::new(plain_cg()).minimize(&mut sys);
    assert!(out.converged(), "preparing N={n} phi={phi}: {out:?}");
    sys
}

fn plain_cg() -> MinimizeParams {
    MinimizeParams {
        minimizer: jamflow::minimize::MinimizerKind::Cg,
        ..Default::default()
    }
}

// ------------------------------------------------------------------------------------------
// 1. Two discs: analytic values
// ------------------------------------------------------------------------------------------

struct PairCase {
    name: &'static str,
    species: [Species; 2],
    tilt: f64,
    p1: Vec2,
    /// Ideal separation r_2 - r_1 (minimum image), r * u.
    r: f64,
    u: Vec2,
    /// Lattice vector added to p1 + r u to place disc 2 (m a + n b, as integers).
    image: [f64; 2],
}

#[test]
fn two_discs_match_the_analytic_energy_force_and_stress() {
    let (l, a) = (10.0, 100.0);
    let s2 = std::f64::consts::FRAC_1_SQRT_2;
    use Species::{Large, Small};
    let cases = [
        PairCase {
            name: "along x",
            species: [Small, Small],
            tilt: 0.0,
            p1: Vec2::new(1.0, 2.0),
            r: 0.9,
            u: Vec2::new(1.0, 0.0),
            image: [0.0, 0.0],
        },
        PairCase {
            name: "along y",
            species: [Small, Small],
            tilt: 0.0,
            p1: Vec2::new(3.0, 1.5),
            r: 0.9,
            u: Vec2::new(0.0, 1.0),
            image: [0.0, 0.0],
        },
        PairCase {
            name: "diagonal",
            species: [Small, Small],
            tilt: 0.0,
            p1: Vec2::new(2.0, 2.0),
            r: 0.9,
            u: Vec2::new(s2, s2),
            image: [0.0, 0.0],
        },
        PairCase {
            name: "anti-diagonal",
            species: [Small, Small],
            tilt: 0.0,
            p1: Vec2::new(2.0, 6.0),
            r: 0.9,
            u: Vec2::new(s2, -s2),
            image: [0.0, 0.0],
        },
        // small-large: rc = 1.2, distance 1.1, overlap 0.1
        PairCase {
            name: "small-large",
            species: [Small, Large],
            tilt: 0.0,
            p1: Vec2::new(4.0, 4.0),
            r: 1.1,
            u: Vec2::new(0.6, 0.8),
            image: [0.0, 0.0],
        },
        PairCase {
            name: "large-small",
            species: [Large, Small],
            tilt: 0.0,
            p1: Vec2::new(4.0, 4.0),
            r: 1.1,
            u: Vec2::new(-0.8, 0.6),
            image: [0.0, 0.0],
        },
        // disc 2 at x = 9.35, disc 1 at x = 0.25: they touch through the x boundary
        PairCase {
            name: "across x",
            species: [Small, Small],
            tilt: 0.0,
            p1: Vec2::new(0.25, 5.0),
            r: 0.9,
            u: Vec2::new(-1.0, 0.0),
            image: [1.0, 0.0],
        },
        PairCase {
            name: "across y",
            species: [Small, Large],
            tilt: 0.0,
            p1: Vec2::new(5.0, 0.3),
            r: 1.1,
            u: Vec2::new(0.6, -0.8),
            image: [0.0, 1.0],
        },
        // through the sheared boundary: b = (3, 10). Without the tilt offset the separation
        // would be (3.64, -0.64) and the discs would not touch at all.
        PairCase {
            name: "across sheared y",
            species: [Small, Small],
            tilt: 0.3,
            p1: Vec2::new(4.0, 0.2),
            r: 0.9,
            u: Vec2::new(s2, -s2),
            image: [0.0, 1.0],
        },
        PairCase {
            name: "across sheared corner",
            species: [Small, Large],
            tilt: 0.3,
            p1: Vec2::new(0.2, 0.2),
            r: 1.1,
            u: Vec2::new(-0.6, -0.8),
            image: [1.0, 1.0],
        },
        PairCase {
            name: "across sheared y, negative tilt",
            species: [Large, Large],
            tilt: -0.45,
            p1: Vec2::new(9.0, 9.9),
            r: 1.3,
            u: Vec2::new(0.8, 0.6),
            image: [0.0, -1.0],
        },
    ];
    for c in &cases {
        let cell = Cell::new(l, l, c.tilt).unwrap();
        let shift = Vec2::new(c.image[0] * l + c.image[1] * c.tilt * l, c.image[1] * l);
        let p2 = c.p1 + c.u * c.r + shift;
        let st = State::new(cell, vec![c.p1, p2], c.species.to_vec()).unwrap();
        let sys = system(st);
        let rc = c.species[0].radius() + c.species[1].radius();
        // ideal values (exact arithmetic on the ideal separation)
        let delta = rc - c.r; // 0.1 in every case
        let e = K * delta * delta;
        let f2 = c.u * (2.0 * K * delta); // force on disc 2, repulsive
        let w = |p: f64, q: f64| 2.0 * K * delta * c.r * p * q; // W_ab = r u_a 2k delta u_b
        let (wxx, wyy, wxy) = (w(c.u.x, c.u.x), w(c.u.y, c.u.y), w(c.u.x, c.u.y));
        // (Wxx + Wyy) / 2A = k delta r / A
        let pressure = K * delta * c.r / a;
        // Tolerance. The inputs p1, p2 are rounded to within EPS/2 of coordinates of size
        // <= pmax (plus the lattice shift), so the separation the engine sees differs from
        // the ideal one by <= err_d ~ 2 EPS pmax. The cancellation rc - r amplifies that to a
        // relative error err_d / delta in delta (x2 in delta^2); the direction u is off by
        // err_d / r; the remaining products add a few EPS. With pmax <= 20 this is ~1e-13
        // through a boundary and ~1e-14 inside; a wrong image or sign would give O(1).
        let pmax =
            c.p1.max_abs()
                .max(p2.max_abs())
                .max(l * (c.image[0].abs() + c.image[1].abs()));
        let err_d = 2.0 * EPS * pmax;
        let tol_e = 2.0 * err_d / delta + 16.0 * EPS;
        let tol_f = err_d / delta + err_d / c.r + 16.0 * EPS;
        let tol_w = err_d / delta + 2.0 * err_d / c.r + 16.0 * EPS;
        let ev = &sys.eval;
        let st = sys.stress();
        let name = c.name;
        assert_eq!(ev.contacts, 1, "{name}");
        assert!(
            (ev.energy - e).abs() <= tol_e * e,
            "{name}: E = {} want {e}",
            ev.energy
        );
        assert!(
            (ev.forces[1] - f2).norm() <= tol_f * f2.norm(),
            "{name}: F2 = {:?} want {f2:?}",
            ev.forces[1]
        );
        assert!(
            (ev.forces[0] + f2).norm() <= tol_f * f2.norm(),
            "{name}: F1 = {:?} want {:?}",
            ev.forces[0],
            -f2
        );
        // |F| = 2 k delta along the line of centres
        assert!(
            (ev.forces[1].norm() - 2.0 * K * delta).abs() <= tol_f * 2.0 * K * delta,
            "{name}"
        );
        let wscale = 2.0 * K * delta * c.r;
        for (got, want, what) in [
            (ev.virial[0][0], wxx, "Wxx"),
            (ev.virial[1][1], wyy, "Wyy"),
            (ev.virial[0][1], wxy, "Wxy"),
            (ev.virial[1][0], wxy, "Wyx"),
            (st.pxx * a, wxx, "A Pxx"),
            (st.pyy * a, wyy, "A Pyy"),
            (st.pxy * a, wxy, "A Pxy"),
            (st.shear_stress * a, -wxy, "A sigma"),
        ] {
            assert!(
                (got - want).abs() <= tol_w * wscale,
                "{name}: {what} = {got:e} want {want:e}"
            );
        }
        assert!(
            (st.pressure - pressure).abs() <= tol_w * pressure,
            "{name}: p = {} want {pressure}",
            st.pressure
        );
    }
}

#[test]
fn discs_just_out_of_contact_do_not_interact() {
    // r = rc + 1e-13 (above the ~1e-15 rounding of the inputs) and r = 1.01 rc, inside the box
    // and through the sheared boundary: E, F, W exactly 0
    for (tilt, image) in [(0.0, 0.0), (0.3, 1.0)] {
        for r in [1.0 + 1e-13, 1.01] {
            let cell = Cell::new(10.0, 10.0, tilt).unwrap();
            let p1 = Vec2::new(4.0, 0.2);
            let p2 = if image == 0.0 {
                p1 + Vec2::new(0.0, r)
            } else {
                p1 + Vec2::new(0.0, -r) + Vec2::new(tilt * 10.0, 10.0)
            };
            let st = State::new(cell, vec![p1, p2], vec![Species::Small; 2]).unwrap();
            let sys = system(st);
            assert_eq!(sys.eval.contacts, 0, "tilt {tilt} r {r}");
            assert_eq!(sys.eval.energy, 0.0);
            assert_eq!(sys.eval.virial, [[0.0; 2]; 2]);
            assert!(sys.eval.forces.iter().all(|f| *f == Vec2::ZERO));
        }
    }
}

// ------------------------------------------------------------------------------------------
// 2. Forces are -grad E
// ------------------------------------------------------------------------------------------

#[test]
fn forces_are_minus_the_gradient_of_the_energy() {
    // Central differences F_fd = -(E(x+h) - E(x-h)) / (x+h - (x-h)); the denominator is the
    // exact difference of the two floats actually used (Sterbenz).
    // Error of F_fd:
    //  * truncation (h^2/6) |E'''| with |E'''| <= sum over the disc's contacts of
    //    2.31 k rc / r^2 (see `third_derivative_bound`), as long as no pair of that disc
    //    crosses contact within +-h (V is only C^1 there: such coordinates are skipped);
    //  * rounding of the two total energies: the sum over n_c contacts loses ~ EPS E per
    //    addition after the changed terms, a random walk of ~sqrt(n_c) EPS E each, divided by
    //    2h.
    // h = 1e-5 balances the two (~1e-9 each for N = 400 at phi = 1); the tolerance is 10x
    // the estimate. Typical forces in these unrelaxed random states are O(0.1 - 1): a wrong
    // factor or sign would exceed it by 7 orders of magnitude.
    let h = 1e-5;
    let (mut tested, mut skipped, mut worst) = (0usize, 0usize, 0.0f64);
    for &(n, phi, seed, stride) in &[(64usize, 0.85, 1u64, 1usize), (400, 1.0, 2, 5)] {
        for &tilt in &[0.0, 0.3, 0.49] {
            let mut st = random_state(n, phi, seed).unwrap();
            st.cell.tilt = tilt;
            let sys = system(st);
            let refr = reference(&sys.state, 2.0 * h);
            let n_c = refr.contacts.len() as f64;
            let round = 4.0 * n_c.sqrt() * EPS * sys.eval.energy;
            let mut probe = sys.clone();
            for i in (0..n).step_by(stride) {
                let mine: Vec<&PairGeom> =
                    refr.near.iter().filter(|g| g.i == i || g.j == i).collect();
                if mine.iter().any(|g| (g.r - g.rc).abs() < 2.0 * h) {
                    skipped += 2;
                    continue;
                }
                let b3: f64 = mine
                    .iter()
                    .filter(|g| g.r < g.rc)
                    .map(|g| third_derivative_bound(g))
                    .sum();
                let tol = 10.0 * (h * h / 6.0 * b3 + round / h);
                for c in 0..2 {
                    let x0 = comp(sys.state.pos[i], c);
                    let (xp, xm) = (x0 + h, x0 - h);
                    set_comp(&mut probe.state.pos[i], c, xp);
                    probe.compute();
                    let ep = probe.eval.energy;
                    set_comp(&mut probe.state.pos[i], c, xm);
                    probe.compute();
                    let em = probe.eval.energy;
                    set_comp(&mut probe.state.pos[i], c, x0);
                    let fd = -(ep - em) / (xp - xm);
                    let f = comp(sys.eval.forces[i], c);
                    let err = (fd - f).abs();
                    worst = worst.max(err / tol);
                    assert!(err <= tol, "N={n} phi={phi} tilt={tilt} disc {i} coord {c}: F = {f:e}, -dE/dx = {fd:e}, err {err:e} > tol {tol:e}");
                    tested += 1;
                }
            }
            // the probe never moved a disc far enough to rebuild, so its list is the original
            assert_eq!(probe.neighbors.builds, sys.neighbors.builds);
        }
    }
    // the skipped coordinates must be rare, or the test would test little
    assert!(skipped * 20 < tested, "tested {tested}, skipped {skipped}");
    eprintln!("forces FD: {tested} coordinates, {skipped} skipped, worst err/tol {worst:.2e}");
}

// ------------------------------------------------------------------------------------------
// 3. Stresses are strain derivatives of the energy
// ------------------------------------------------------------------------------------------

/// Energy and contact set of `base` deformed by `f`, evaluated by a fresh system (fresh list).
fn deformed(base: &State, f: impl FnOnce(&mut State)) -> (f64, BTreeSet<[u32; 2]>) {
    let mut s = base.clone();
    f(&mut s);
    let sys = system(s);
    (sys.eval.energy, sys.contacts().into_iter().collect())
}

fn scaled(base: &State, sx: f64, sy: f64) -> State {
    let c = base.cell;
    // x -> sx x, y -> sy y maps b = (tilt ly, ly) to (sx tilt ly, sy ly): tilt strain sx/sy tilt
    let cell = Cell {
        lx: c.lx * sx,
        ly: c.ly * sy,
        tilt: c.tilt * sx / sy,
    };
    let pos = base
        .pos
        .iter()
        .map(|p| Vec2::new(p.x * sx, p.y * sy))
        .collect();
    State::new(cell, pos, base.species.clone()).unwrap()
}

#[test]
fn stresses_are_strain_derivatives_of_the_energy() {
    // With E(eps) the energy under a homogeneous deformation (positions and box together):
    //   simple shear x += g y:            dE/dg = sum V'(r) dx dy / r = -W_xy  => sigma = -P_xy = (1/A) dE/dg
    //   isotropic (x, y) -> (1+e)(x, y):  dE/de = -(W_xx + W_yy), dA/de = 2A
    //                                     => p = (W_xx + W_yy)/(2A) = -(1/(2A)) dE/de = -dE/dA
    //   uniaxial x -> (1+e) x:            dE/de = -W_xx => P_xx = -(1/A) dE/de (same for y)
    // Central differences with step h; error:
    //  * truncation (h^2/6) |E'''|: per contact |V'''| along the axis (<= 2.31 k rc / r^2,
    //    see `third_derivative_bound`) times |component of d driving the strain|^3. Zero for the
    //    isotropic strain: V((1+e) r) is exactly quadratic in e.
    //  * the pair set must not change within +-h: checked (contact sets equal at -h, 0, +h).
    //  * rounding: energies (sqrt(n_c) EPS E each) and the deformed coordinates (EPS L each,
    //    random signs: ~ EPS L |F|_2 in E), divided by h; plus EPS/h relative from 1 +- h.
    // h = 1e-5; tolerance 10x the estimate. The derivatives themselves are O(1 - 100).
    let h = 1e-5;
    let mut worst = 0.0f64;
    let mut cases: Vec<(String, State)> = vec![];
    for &(tilt, seed) in &[
        (0.0, 3u64),
        (0.3, 4),
        (0.5 - h / 2.0, 5),
        (-0.5 + h / 2.0, 6),
    ] {
        let mut st = random_state(256, 0.9, seed).unwrap();
        st.cell.tilt = tilt;
        cases.push((format!("random tilt {tilt}"), st));
    }
    {
        // a minimized (force-balanced) configuration just below the flip
        let mut sys = minimized(256, 0.9, 7);
        sys.state.shear_affine(0.5 - h / 2.0);
        Minimizer::new(plain_cg()).minimize(&mut sys);
        cases.push(("minimized near flip".into(), sys.state.clone()));
    }
    for (name, st) in &cases {
        let sys = system(st.clone());
        let base = sys.state.clone();
        let a = base.cell.area();
        let l = base.cell.lx.max(base.cell.ly) * 1.5;
        let stress = sys.stress();
        let e0 = sys.eval.energy;
        let refr = reference(&base, 0.0);
        let n_c = refr.contacts.len() as f64;
        let c0: BTreeSet<[u32; 2]> = sys.contacts().into_iter().collect();
        let round = 4.0 * n_c.sqrt() * EPS * e0 + EPS * l * sys.eval.force_norm();
        let b3 = |w: &dyn Fn(&PairGeom) -> f64| -> f64 {
            refr.contacts
                .iter()
                .map(|g| third_derivative_bound(g) * w(g).abs().powi(3))
                .sum()
        };
        type Deform = Box<dyn Fn(&State, f64) -> State>;
        let checks: Vec<(&str, Deform, f64, f64)> = vec![
            (
                "shear: A sigma = dE/dgamma",
                Box::new(|s: &State, g: f64| {
                    let mut s = s.clone();
                    s.shear_affine(g);
                    s
                }),
                a * stress.shear_stress,
                b3(&|g: &PairGeom| g.d.y),
            ),
            (
                "isotropic: -2A p = dE/de",
                Box::new(|s: &State, e: f64| scaled(s, 1.0 + e, 1.0 + e)),
                -2.0 * a * stress.pressure,
                0.0,
            ),
            (
                "uniaxial x: -A Pxx = dE/de",
                Box::new(|s: &State, e: f64| scaled(s, 1.0 + e, 1.0)),
                -a * stress.pxx,
                b3(&|g: &PairGeom| g.d.x),
            ),
            (
                "uniaxial y: -A Pyy = dE/de",
                Box::new(|s: &State, e: f64| scaled(s, 1.0, 1.0 + e)),
                -a * stress.pyy,
                b3(&|g: &PairGeom| g.d.y),
            ),
        ];
        for (what, deform, want, b3) in checks {
            // shrink h (by 4, at most 3 times) until no contact opens or closes within +-h;
            // the shear case keeps h: it must cross the flip at tilt 0.5 - h/2
            let mut h = h;
            let (ep, em) = loop {
                let (ep, cp) = deformed(&base, |s| *s = deform(s, h));
                let (em, cm) = deformed(&base, |s| *s = deform(s, -h));
                if cp == c0 && cm == c0 {
                    break (ep, em);
                }
                assert!(
                    h > 1e-5 / 64.0 && !what.starts_with("shear"),
                    "{name}, {what}: the contact set changes within +-{h:e}"
                );
                h /= 4.0;
            };
            let fd = (ep - em) / (2.0 * h);
            let tol = 10.0 * (h * h / 6.0 * b3 + round / h + EPS / h * want.abs());
            let err = (fd - want).abs();
            worst = worst.max(err / tol);
            assert!(
                err <= tol,
                "{name}, {what}: virial gives {want:e}, FD {fd:e}, err {err:e} > tol {tol:e}"
            );
        }
        // the virial of the engine equals the brute-force virial (same pairs, separations off
        // by <= separation_error(L): see `same_config_tol`)
        let tol_w = same_config_tol(&refr, base.len(), separation_error(l)).virial;
        for (p, q) in [(0, 0), (1, 1), (0, 1), (1, 0)] {
            assert!(
                (sys.eval.virial[p][q] - refr.virial[p][q]).abs() <= tol_w,
                "{name}: W[{p}][{q}]"
            );
        }
    }
    // the shear case near 0.5 really crossed the flip
    {
        let mut s = cases[2].1.clone();
        assert!(s.shear_affine(h), "+h from tilt 0.5 - h/2 must flip");
        let mut s = cases[2].1.clone();
        assert!(!s.shear_affine(-h));
    }
    eprintln!("stress FD: worst err/tol {worst:.2e}");
}

// ------------------------------------------------------------------------------------------
// 4. Translation invariance
// ------------------------------------------------------------------------------------------

/// Tolerances for comparing two evaluations of the same physical configuration whose
/// separations d were computed through different lattice images / wrappings, each off by
/// |dd| <= sep_err (so |dr| <= sep_err). Per contact, with f = 2k delta d / r:
///   |df| <= 2k |dr| + 2k delta (|dd| / r + |dr| / r) = 2k sep_err (1 + 2 delta / r)
///   (the direction term matters for heavily overlapping pairs, r < delta),
///   |dV| <= 2k delta sep_err, |d(d_a f_b)| <= sep_err |f| + r |df| = 2k sep_err (r + 3 delta),
/// plus a few EPS of rounding of each term and, for the totals, of the summation (a random
/// walk, 4 sqrt(n_c) EPS times the sum of absolute values). The bounds add the per-contact
/// errors linearly (worst case) and are doubled.
struct SameConfigTol {
    energy: f64,
    force: Vec<f64>,
    virial: f64,
}

fn same_config_tol(refr: &Reference, n: usize, sep_err: f64) -> SameConfigTol {
    let mut force = vec![0.0; n];
    let (mut energy, mut virial) = (0.0, 0.0);
    let n_c = refr.contacts.len() as f64;
    let mut e_abs = 0.0;
    let mut w_abs = 0.0;
    for g in &refr.contacts {
        let delta = g.rc - g.r;
        let df = 2.0 * K * sep_err * (1.0 + 2.0 * delta / g.r) + 8.0 * EPS * 2.0 * K * delta;
        force[g.i] += df;
        force[g.j] += df;
        energy += 2.0 * K * delta * sep_err;
        virial += 2.0 * K * sep_err * (g.r + 3.0 * delta);
        e_abs += K * delta * delta;
        w_abs += 2.0 * K * delta * g.r;
    }
    SameConfigTol {
        energy: 2.0 * (energy + 4.0 * n_c.sqrt() * EPS * e_abs),
        force: force.into_iter().map(|f| 2.0 * f).collect(),
        virial: 2.0 * (virial + 4.0 * n_c.sqrt() * EPS * w_abs),
    }
}

/// Asserts and returns the worst error / tolerance ratio.
fn assert_same_config(
    a: &System<Harmonic>,
    b: &System<Harmonic>,
    tol: &SameConfigTol,
    what: &str,
) -> f64 {
    assert_eq!(a.eval.contacts, b.eval.contacts, "{what}: contacts");
    let de = (a.eval.energy - b.eval.energy).abs();
    let mut worst = de / tol.energy;
    assert!(
        de <= tol.energy,
        "{what}: E {} vs {} (diff {de:e} > {:e})",
        a.eval.energy,
        b.eval.energy,
        tol.energy
    );
    for i in 0..a.state.len() {
        let df = (a.eval.forces[i] - b.eval.forces[i]).max_abs();
        if tol.force[i] > 0.0 {
            worst = worst.max(df / tol.force[i]);
        }
        assert!(
            df <= tol.force[i],
            "{what}: force on {i} {:?} vs {:?}",
            a.eval.forces[i],
            b.eval.forces[i]
        );
    }
    for (p, q) in [(0, 0), (1, 1), (0, 1), (1, 0)] {
        let dw = (a.eval.virial[p][q] - b.eval.virial[p][q]).abs();
        worst = worst.max(dw / tol.virial);
        assert!(
            dw <= tol.virial,
            "{what}: W[{p}][{q}] {} vs {}",
            a.eval.virial[p][q],
            b.eval.virial[p][q]
        );
    }
    worst
}

#[test]
fn translating_every_disc_changes_nothing() {
    // Tolerance: the translated positions p + v are rounded (EPS |p + v|), wrapped back (EPS
    // of the lattice shift) and differenced again, so every separation is off by
    // <= separation_error(|v| + 2L); see `same_config_tol` for the propagation (~1e-13 here).
    let mut worst = 0.0f64;
    for &(tilt, seed) in &[(0.0, 11u64), (0.3, 12), (-0.5, 13), (0.5, 14)] {
        let mut st = random_state(400, 0.95, seed).unwrap();
        st.cell.tilt = tilt;
        let base = system(st);
        let (lx, ly) = (base.state.cell.lx, base.state.cell.ly);
        let refr = reference(&base.state, 0.0);
        let b = Vec2::new(tilt * ly, ly);
        let a = Vec2::new(lx, 0.0);
        for v in [
            Vec2::new(0.37, -0.61), // small: some discs cross a boundary
            Vec2::new(0.5 * lx + 0.123, 0.5 * ly - 0.321), // half a box
            Vec2::new(-37.7, 51.3), // several boxes
            a * 3.0 - b * 2.0,      // a lattice vector: the same configuration
        ] {
            let mut moved = base.state.clone();
            for p in &mut moved.pos {
                *p += v;
            }
            let tol = same_config_tol(
                &refr,
                moved.len(),
                separation_error(v.norm() + 2.0 * (lx + ly)),
            );
            // a fresh system, and the original one moved in place (its list must rebuild)
            let fresh = system(moved.clone());
            worst = worst.max(assert_same_config(
                &base,
                &fresh,
                &tol,
                &format!("tilt {tilt}, fresh, v = {v:?}"),
            ));
            let mut inplace = base.clone();
            inplace.state.pos = moved.pos.clone();
            inplace.compute();
            worst = worst.max(assert_same_config(
                &base,
                &inplace,
                &tol,
                &format!("tilt {tilt}, in place, v = {v:?}"),
            ));
        }
    }
    eprintln!("translation: worst err/tol {worst:.2e}");
}

// ------------------------------------------------------------------------------------------
// 5. The box flip
// ------------------------------------------------------------------------------------------

#[test]
fn a_flipped_box_is_the_same_configuration() {
    // The boxes of tilt t and t - 1 tile the same lattice, so the same positions give the same
    // energy, forces and stress. Tolerance: the two evaluations wrap the positions into
    // different primary cells and use different lattice images, each separation off by
    // <= separation_error(3L) (see `same_config_tol`).
    for seed in [21u64, 22] {
        let mut st = random_state(256, 0.95, seed).unwrap();
        st.cell.tilt = 0.5 - 1e-9;
        let below = system(st);
        let (lx, ly) = (below.state.cell.lx, below.state.cell.ly);

        // (a) the engine's path: shear by 2e-9 through the flip, then evaluate
        let mut flipped = below.clone();
        assert!(flipped.state.shear_affine(2e-9), "must flip");
        assert_eq!(flipped.state.flips, 1);
        let sheared_pos = flipped.state.pos.clone();
        flipped.compute();
        let t = flipped.state.cell.tilt;
        assert!((t - (-0.5 + 1e-9)).abs() < 1e-15, "tilt after the flip {t}");

        // (b) the unflipped twin at tilt 0.5 + 1e-9 (outside Cell::new's range: built by hand)
        let twin_cell = Cell {
            lx,
            ly,
            tilt: 0.5 + 1e-9,
        };
        assert!((twin_cell.tilt - (t + 1.0)).abs() < 1e-15);
        let twin = system(
            State::new(twin_cell, sheared_pos.clone(), below.state.species.clone()).unwrap(),
        );
        // (c) a fresh system at the flipped tilt with the same positions
        let fresh = system(
            State::new(
                flipped.state.cell,
                sheared_pos.clone(),
                below.state.species.clone(),
            )
            .unwrap(),
        );

        let refr = reference(&twin.state, 0.0);
        let tol = same_config_tol(&refr, twin.state.len(), separation_error(3.0 * (lx + ly)));
        let w1 = assert_same_config(
            &twin,
            &flipped,
            &tol,
            "unflipped twin vs sheared through the flip",
        );
        let w2 = assert_same_config(&twin, &fresh, &tol, "unflipped twin vs fresh flipped box");
        eprintln!("flip twin (seed {seed}): worst err/tol {:.2e}", w1.max(w2));
        // and both agree with the brute-force kernel
        let bf = reference(&flipped.state, 0.0);
        assert!((bf.energy - flipped.eval.energy).abs() <= tol.energy);
        assert!(
            max_abs_diff(&bf.forces, &flipped.eval.forces)
                <= tol.force.iter().cloned().fold(0.0, f64::max)
        );

        // Continuity through the flip: E(2e-9) - E(0) = A sigma dgamma + O(dgamma^2 sum 2k dy^2).
        // The second-order term is ~1e-14; the energies carry ~sqrt(n_c) EPS E rounding each.
        let dg = 2e-9;
        let a = below.state.cell.area();
        let de = flipped.eval.energy - below.eval.energy;
        let want = a * below.stress().shear_stress * dg;
        let curv: f64 = refr
            .contacts
            .iter()
            .map(|g| 2.0 * K * g.d.y * g.d.y)
            .sum::<f64>()
            * dg
            * dg;
        let round = 4.0 * (refr.contacts.len() as f64).sqrt() * EPS * below.eval.energy
            + 2.0 * EPS * (lx + ly) * below.eval.force_norm();
        let tol_de = 10.0 * (curv + 2.0 * round);
        assert!(
            (de - want).abs() <= tol_de,
            "dE {de:e} vs A sigma dgamma {want:e} (tol {tol_de:e})"
        );
        assert!(
            want.abs() > 10.0 * tol_de,
            "the test must resolve the first-order change"
        );
    }

    // A larger tilt twin: t = 0.8 and t - 1 = -0.2, evaluated by the brute-force kernel only
    // (the engine's cell list is specified for |tilt| <= 1/2), checks the reference itself.
    let mut st = random_state(100, 0.9, 23).unwrap();
    st.cell.tilt = 0.8;
    let r1 = reference(&st, 0.0);
    st.cell.tilt = -0.2;
    let r2 = reference(&st, 0.0);
    assert_eq!(r1.contacts.len(), r2.contacts.len());
    assert!((r1.energy - r2.energy).abs() <= 1e-12 * r1.energy);
}

// ------------------------------------------------------------------------------------------
// 6. Minimizers
// ------------------------------------------------------------------------------------------

/// `params` with any fast path that runs before the chosen minimizer switched off, so that
/// CG and FIRE themselves are tested. Goes through serde so that it compiles whether or not
/// `MinimizeParams` has a `newton` table (it is being added concurrently).
fn plain(params: MinimizeParams) -> MinimizeParams {
    let mut v = serde_json::to_value(params).unwrap();
    if let Some(nw) = v.get_mut("newton") {
        nw["enabled"] = serde_json::Value::Bool(false);
    }
    serde_json::from_value(v).unwrap()
}

fn check_minimization(kind: MinimizerKind, dt: f64, n: usize, phi: f64, seed: u64) -> u64 {
    let mut params = plain(MinimizeParams {
        minimizer: kind,
        ..Default::default()
    });
    params.fire.dt = dt;
    let mut sys = system(random_state(n, phi, seed).unwrap());
    let e_start = sys.eval.energy;
    let out = Minimizer::new(params).minimize(&mut sys);
    let what = format!("{kind:?} dt={dt} N={n} phi={phi} seed={seed}");
    assert!(out.converged(), "{what}: {out:?}");
    assert!(out.residual <= 1e-12, "{what}: {out:?}");
    // eval describes the final positions: its norm is the reported residual (the same sum in
    // the same order; 1e-12 relative leaves room for a different summation order only, a stale
    // evaluation would differ by O(1))
    assert!(
        (sys.eval.force_norm() - out.residual).abs() <= 1e-12 * out.residual.max(1e-300),
        "{what}"
    );
    assert!(sys.eval.energy <= e_start, "{what}");
    // An independent recomputation at the final positions (brute force, no wrapping): its
    // forces differ from the engine's by the separation rounding (`same_config_tol` with
    // separation_error(2L)), so by the triangle inequality its norm is <= ftol plus the
    // two-norm of those per-disc bounds (~1e-13 here, against ~0.1 for an unrelaxed state).
    let refr = reference(&sys.state, 0.0);
    let l = sys.state.cell.lx + sys.state.cell.ly;
    let tol = same_config_tol(&refr, n, separation_error(2.0 * l));
    let slack = tol.force.iter().map(|t| 2.0 * t * t).sum::<f64>().sqrt();
    let norm = jamflow::vec2::field_norm(&refr.forces);
    assert!(
        norm <= 1e-12 + slack,
        "{what}: brute-force |F| = {norm:e} (slack {slack:e})"
    );
    assert!(
        (refr.energy - sys.eval.energy).abs() <= tol.energy,
        "{what}: E {} vs brute force {}",
        sys.eval.energy,
        refr.energy
    );
    out.iterations
}

#[test]
fn cg_reaches_ftol_from_random_states() {
    for &(n, phi, seed) in &[
        (64usize, 0.84, 1u64),
        (64, 1.0, 2),
        (256, 0.9, 3),
        (400, 0.86, 4),
        (900, 0.88, 5),
    ] {
        check_minimization(MinimizerKind::Cg, 0.05, n, phi, seed);
    }
}

#[test]
fn fire_reaches_ftol_from_random_states() {
    for &(n, phi, seed) in &[
        (64usize, 0.84, 1u64),
        (64, 1.0, 2),
        (256, 0.9, 3),
        (400, 0.86, 4),
        (900, 0.88, 5),
    ] {
        check_minimization(MinimizerKind::Fire, 0.05, n, phi, seed);
    }
    // LAMMPS's default timestep, on a small system
    check_minimization(MinimizerKind::Fire, 0.005, 64, 0.9, 6);
}

// ------------------------------------------------------------------------------------------
// 7. Elastic reversibility
// ------------------------------------------------------------------------------------------

#[test]
fn an_elastic_step_and_its_reverse_return_to_the_same_minimum() {
    // Tolerances. Each minimum is located to |F|_2 <= ftol = 1e-12, so a position is off the
    // true minimum by <= |F| / lambda_min, with lambda_min the smallest non-zero Hessian
    // eigenvalue outside the rattlers and the global translation (~1e-2 for the lowest
    // transverse phonon at N = 256, phi = 0.9: G (2 pi / L)^2 with G ~ 0.1 and L ~ 18; soft
    // quasi-localized modes can reach ~1e-3). Two minimizations: <= 2e-9; we allow 1e-8.
    // Energy: E - E_min ~ |F|^2 / (2 lambda) ~ 1e-21 and the rounding of E is
    // ~sqrt(n_c) EPS ~ 1e-14 relative; 1e-12 relative is safe.
    // A step is elastic if no event was flagged, the stress rose, and the energy change
    // matches the elastic (trapezoid) prediction A (sigma_0 + sigma_1)/2 dgamma (exact to
    // O(dgamma^3) on a branch; plastic drops break it by orders of magnitude).
    let dg = 1e-5;
    let sys = minimized(256, 0.9, 31);
    let params = AqsParams {
        dgamma: dg,
        ..Default::default()
    };
    let mut aqs = default_aqs(sys, params);
    let (mut elastic, mut worst_pos, mut worst_e) = (0, 0.0f64, 0.0f64);
    let mut worst_moved = f64::INFINITY;
    for trial in 0..8 {
        if trial > 0 {
            // move along the stress-strain curve to a different minimum
            aqs.params.dgamma = 2e-3;
            aqs.advance();
        }
        let base = aqs.sys.clone();
        let s0 = aqs.last;
        let rattler = contact_stats(base.state.len(), &base.contacts()).rattler;
        aqs.params.dgamma = dg;
        let (s1, event) = aqs.advance();
        let fwd = aqs.sys.state.clone();
        aqs.params.dgamma = -dg;
        let (s2, _) = aqs.advance();
        assert!(s1.converged && s2.converged);
        let a = base.state.cell.area();
        let de = s1.energy - s0.energy;
        let predicted = a * 0.5 * (s0.shear_stress + s1.shear_stress) * dg;
        let is_elastic = event.is_none()
            && s1.shear_stress > s0.shear_stress
            && (de - predicted).abs() <= 1e-3 * predicted.abs() + 1e-12 * s0.energy;
        if !is_elastic {
            continue;
        }
        elastic += 1;
        if s0.shear_stress > 0.0 {
            assert!(de > 0.0, "sigma > 0 on an elastic branch: the energy rises");
        }
        // compare positions modulo the global translation, non-rattlers only
        let cell = aqs.sys.state.cell;
        let u: Vec<Vec2> = (0..base.state.len())
            .map(|i| cell.min_image(aqs.sys.state.pos[i] - base.state.pos[i]))
            .collect();
        let idx: Vec<usize> = (0..u.len()).filter(|&i| !rattler[i]).collect();
        let mut mean = Vec2::ZERO;
        for &i in &idx {
            mean += u[i];
        }
        let mean = mean * (1.0 / idx.len() as f64);
        let dmax = idx
            .iter()
            .map(|&i| (u[i] - mean).norm())
            .fold(0.0, f64::max);
        let rel_e = (s2.energy - s0.energy).abs() / s0.energy;
        worst_pos = worst_pos.max(dmax);
        worst_e = worst_e.max(rel_e);
        assert!(
            dmax <= 1e-8,
            "trial {trial}: max displacement after the round trip {dmax:e}"
        );
        assert!(
            rel_e <= 1e-12,
            "trial {trial}: energy {:e} vs {:e}",
            s2.energy,
            s0.energy
        );
        assert!((aqs.sys.state.cell.tilt - base.state.cell.tilt).abs() <= 1e-15);
        // the round trip is not a no-op: the forward step moved the non-rattlers
        // non-affinely by far more than the tolerance (~dgamma = 1e-5 vs 1e-8)
        let na = |i: usize| {
            let p0 = base.state.pos[i];
            fwd.cell
                .min_image(fwd.pos[i] - p0 - Vec2::new(dg * p0.y, 0.0))
        };
        let mut mean_f = Vec2::ZERO;
        for &i in &idx {
            mean_f += na(i);
        }
        let mean_f = mean_f * (1.0 / idx.len() as f64);
        let moved = idx
            .iter()
            .map(|&i| (na(i) - mean_f).norm())
            .fold(0.0, f64::max);
        assert!(
            moved > 100.0 * 1e-8,
            "trial {trial}: the forward step moved the discs by only {moved:e}"
        );
        worst_moved = worst_moved.min(moved);
    }
    eprintln!("reversibility: {elastic} elastic trials, worst |du| {worst_pos:.2e}, worst dE/E {worst_e:.2e}, smallest forward non-affine motion {worst_moved:.2e}");
    assert!(elastic >= 4, "only {elastic} of 8 trial steps were elastic");
}

// ------------------------------------------------------------------------------------------
// 8. Neighbor list validity under long shear
// ------------------------------------------------------------------------------------------

#[test]
fn the_neighbor_list_never_misses_a_contact_under_shear() {
    // At every step, the engine's evaluation equals the brute-force O(N^2) one on the same
    // positions. Same pairs, different separation arithmetic: tolerances as in
    // `same_config_tol` with separation_error(3L) (~1e-13 in forces). A missed contact of
    // overlap delta shows up as a force error 2k delta and as a contact-count mismatch.
    // The contact sets must agree exactly, except for pairs within 1e-12 of contact (where the
    // two separation roundings may disagree on r < rc).
    let mut st = random_state(200, 0.88, 41).unwrap();
    st.cell.tilt = 0.495; // 200 steps of 5e-5 cross the flip at 0.5 after 100 steps
    let sys = system(st);
    let params = AqsParams {
        dgamma: 5e-5,
        ..Default::default()
    };
    let mut aqs = default_aqs(sys, params);
    let builds0 = aqs.sys.neighbors.builds;
    let mut events = 0;
    let check = |sys: &System<Harmonic>, step: usize| {
        let l = sys.state.cell.lx + sys.state.cell.ly;
        // margin 1e-12: `near` also holds the pairs just outside contact
        let refr = reference(&sys.state, 1e-12);
        let tol = same_config_tol(&refr, sys.state.len(), separation_error(3.0 * l));
        let engine: BTreeSet<[u32; 2]> = sys.contacts().into_iter().collect();
        let brute: BTreeSet<[u32; 2]> = refr
            .contacts
            .iter()
            .map(|g| [g.i as u32, g.j as u32])
            .collect();
        for key in engine.symmetric_difference(&brute) {
            let g = refr.near.iter().find(|g| [g.i as u32, g.j as u32] == *key);
            assert!(
                g.is_some_and(|g| (g.r - g.rc).abs() < 1e-12),
                "step {step}: contact {key:?} only in {} ({g:?})",
                if engine.contains(key) {
                    "the engine"
                } else {
                    "the brute force"
                }
            );
        }
        assert!(
            (sys.eval.energy - refr.energy).abs() <= tol.energy,
            "step {step}: E {} vs brute {}",
            sys.eval.energy,
            refr.energy
        );
        for i in 0..sys.state.len() {
            let df = (sys.eval.forces[i] - refr.forces[i]).max_abs();
            assert!(
                df <= tol.force[i],
                "step {step}: force on {i}: {:?} vs brute {:?}",
                sys.eval.forces[i],
                refr.forces[i]
            );
        }
        for (p, q) in [(0, 0), (1, 1), (0, 1)] {
            assert!(
                (sys.eval.virial[p][q] - refr.virial[p][q]).abs() <= tol.virial,
                "step {step}: W[{p}][{q}]"
            );
        }
    };
    check(&aqs.sys, 0);
    for step in 1..=200 {
        let (s, ev) = aqs.advance();
        assert!(s.converged, "step {step}");
        events += ev.is_some() as usize;
        check(&aqs.sys, step);
    }
    assert_eq!(aqs.sys.state.flips, 1, "the run must cross the flip");
    // then large steps (0.25 strain, 0.15 a skin's worth of affine motion per list): many
    // rebuilds from shear and from plastic rearrangements
    aqs.params.dgamma = 2.5e-3;
    for step in 201..=300 {
        let (s, ev) = aqs.advance();
        assert!(s.converged, "step {step}");
        events += ev.is_some() as usize;
        check(&aqs.sys, step);
    }
    let builds = aqs.sys.neighbors.builds - builds0;
    eprintln!(
        "neighbor list: {builds} rebuilds, {events} events, flips {}",
        aqs.sys.state.flips
    );
    assert!(builds >= 3, "the run must exercise rebuilds ({builds})");

    // Pure affine shear without relaxation, from tilt -0.45 to 0.45 in steps of 0.01: no
    // disc moves relative to the affine field, so only the shear term of the staleness
    // criterion (|dgamma| (r_c,max + skin) < skin, ~0.18 of strain per list) can trigger the
    // rebuilds that let new contacts (pairs approaching at |dx| ~ dgamma |dy|) into the list.
    let mut sys = aqs.sys.clone();
    let g = -0.45 - sys.state.cell.tilt;
    sys.state.shear_affine(g);
    sys.compute();
    let builds0 = sys.neighbors.builds;
    let flips0 = sys.state.flips;
    for step in 0..90 {
        sys.state.shear_affine(0.01);
        sys.compute();
        check(&sys, 1000 + step);
    }
    assert_eq!(
        sys.state.flips, flips0,
        "the affine segment stays inside one box"
    );
    assert!(
        sys.neighbors.builds - builds0 >= 4,
        "rebuilds driven by shear alone"
    );
}

// ------------------------------------------------------------------------------------------
// 9. Determinism
// ------------------------------------------------------------------------------------------

fn aqs_trace(kind: MinimizerKind, fast_path: bool, steps: usize) -> Vec<(u64, Vec<u64>)> {
    let mut mp = MinimizeParams {
        minimizer: kind,
        ..Default::default()
    };
    if !fast_path {
        mp = plain(mp);
    }
    mp.fire.dt = 0.05;
    let mut st = random_state(256, 0.9, 51).unwrap();
    st.cell.tilt = 0.499; // crosses the flip after 20 steps
    let sys = system(st);
    let mut aqs = Aqs::start(
        sys,
        Minimizer::new(mp),
        AqsParams {
            dgamma: 5e-5,
            ..Default::default()
        },
    );
    let mut trace = vec![];
    let bits = |sys: &System<Harmonic>| -> Vec<u64> {
        sys.state
            .pos
            .iter()
            .flat_map(|p| [p.x.to_bits(), p.y.to_bits()])
            .collect()
    };
    trace.push((aqs.last.energy.to_bits(), bits(&aqs.sys)));
    for _ in 0..steps {
        let (s, _) = aqs.advance();
        trace.push((s.energy.to_bits(), bits(&aqs.sys)));
    }
    trace
}

#[test]
fn repeated_runs_give_identical_bits_whatever_the_thread_count() {
    // Exact: the engine promises bit-identical results for identical inputs (fixed summation
    // order), independent of the rayon pool it runs in. At N = 256 the force loop is below the
    // parallel threshold (the parallel path has its own test below), so this checks that
    // nothing else (minimizers, any fast path, the list) depends on threads or on earlier runs.
    for (kind, fast) in [
        (MinimizerKind::Cg, true),
        (MinimizerKind::Fire, true),
        (MinimizerKind::Cg, false),
    ] {
        let steps = 50;
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let two = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        let a = one.install(|| aqs_trace(kind, fast, steps));
        let b = two.install(|| aqs_trace(kind, fast, steps));
        let c = std::thread::spawn(move || aqs_trace(kind, fast, steps))
            .join()
            .unwrap();
        assert_eq!(a.len(), steps + 1);
        for (k, ((x, y), z)) in a.iter().zip(&b).zip(&c).enumerate() {
            assert!(
                x.0 == y.0 && x.0 == z.0,
                "{kind:?} (fast path {fast}) step {k}: energies differ"
            );
            assert!(
                x.1 == y.1 && x.1 == z.1,
                "{kind:?} (fast path {fast}) step {k}: positions differ"
            );
        }
    }
}

// ------------------------------------------------------------------------------------------
// 10. The parallel force loop
// ------------------------------------------------------------------------------------------

#[test]
fn the_parallel_force_loop_matches_the_sequential_one_bit_for_bit() {
    // Large enough for the parallel path (with `parallel_at_small_n`'s threshold), which
    // only runs when the rayon pool has more than one thread. The engine promises the same
    // bits at any thread count: compared exactly, for one evaluation and for 100 CG and 100
    // FIRE iterations. The parallel evaluation is also checked against the brute force
    // (tolerances of `same_config_tol`, as in the neighbor-list test).
    // sorted along the Hilbert curve: in random order most pairs cross the list's blocks,
    // and the list runs in one block
    let mut st = random_state(6000, 0.9, 61).unwrap();
    st.permute(&jamflow::neighbor::hilbert_order(&st));
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let two = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let evaluate = |st: State| {
        let sys = System::new(st, Harmonic::default(), parallel_at_small_n());
        let bits = |v: &[Vec2]| -> Vec<u64> {
            v.iter()
                .flat_map(|p| [p.x.to_bits(), p.y.to_bits()])
                .collect()
        };
        let mut out = vec![
            sys.eval.energy.to_bits(),
            sys.eval.virial[0][0].to_bits(),
            sys.eval.virial[1][1].to_bits(),
            sys.eval.virial[0][1].to_bits(),
            sys.eval.contacts as u64,
        ];
        out.extend(bits(&sys.eval.forces));
        let mut traces = vec![out];
        for kind in [MinimizerKind::Cg, MinimizerKind::Fire] {
            let mut mp = plain(MinimizeParams {
                minimizer: kind,
                max_iterations: 100,
                ..Default::default()
            });
            mp.fire.dt = 0.05;
            let mut s = sys.clone();
            Minimizer::new(mp).minimize(&mut s);
            let mut t = vec![s.eval.energy.to_bits()];
            t.extend(bits(&s.state.pos));
            t.extend(bits(&s.eval.forces));
            traces.push(t);
        }
        (sys, traces)
    };
    let (_, a) = one.install(|| evaluate(st.clone()));
    let (par, b) = two.install(|| evaluate(st.clone()));
    assert!(
        par.neighbors.pairs.len() >= parallel_at_small_n().parallel_min_pairs,
        "{} pairs: the parallel path is not exercised",
        par.neighbors.pairs.len()
    );
    assert!(par.neighbors.layout.blocks.len() > 1, "one block");
    assert_eq!(a[0], b[0], "one evaluation: 1 thread vs 2 threads");
    assert_eq!(a[1], b[1], "100 CG iterations: 1 thread vs 2 threads");
    assert_eq!(a[2], b[2], "100 FIRE iterations: 1 thread vs 2 threads");
    // the parallel evaluation is right, not only reproducible
    let refr = reference(&par.state, 0.0);
    let l = par.state.cell.lx + par.state.cell.ly;
    let tol = same_config_tol(&refr, par.state.len(), separation_error(3.0 * l));
    let mut brute = par.clone();
    brute.eval.energy = refr.energy;
    brute.eval.forces = refr.forces.clone();
    brute.eval.virial = refr.virial;
    brute.eval.contacts = refr.contacts.len();
    two.install(|| assert_same_config(&brute, &par, &tol, "parallel evaluation vs brute force"));
}

// ------------------------------------------------------------------------------------------
// The Hessian shear modulus along an AQS run
// ------------------------------------------------------------------------------------------

/// On an elastic branch G = dsigma/dgamma, so the trapezoid (G_k + G_{k+1})/2 dgamma predicts
/// the stress change of step k -> k+1 up to the curvature of the branch, O(dgamma^2 G'') per
/// step: with dgamma = 1e-5 and |G'| ~ G/1e-3 (G changes by ~100% over a branch of ~1e-3),
/// that is ~1e-5 relative, plus the stress noise of ftol = 1e-12 minima (~1e-13 / (G dgamma)
/// ~ 1e-7). Tolerance 1e-3 relative to G dgamma, stated on the steps whose contact network
/// is unchanged (a contact opening or closing is a kink where G jumps).
#[test]
fn the_hessian_modulus_predicts_the_next_stress_change_on_elastic_branches() {
    let sys = minimized(256, 0.9, 3);
    let params = AqsParams {
        steps: 200,
        dgamma: 1e-5,
        modulus: true,
        eigenvalue: true,
        ..Default::default()
    };
    let mut aqs = default_aqs(sys, params);
    let mut prev = aqs.last;
    let mut prev_contacts: BTreeSet<[u32; 2]> = aqs.sys.contacts().into_iter().collect();
    let (mut checked, mut worst) = (0, 0.0f64);
    for _ in 0..params.steps {
        let (s, event) = aqs.advance();
        let contacts: BTreeSet<[u32; 2]> = aqs.sys.contacts().into_iter().collect();
        let r = s.response;
        assert!(r.born_modulus > 0.0 && r.born_modulus.is_finite());
        if event.is_none() && contacts == prev_contacts {
            let g = 0.5 * (prev.response.shear_modulus + r.shear_modulus);
            assert!(g < r.born_modulus, "G = {g} must be below G_Born");
            let predicted = g * params.dgamma;
            let actual = s.shear_stress - prev.shear_stress;
            let rel = (actual - predicted).abs() / predicted.abs();
            worst = worst.max(rel);
            assert!(
                rel < 1e-3,
                "step {}: dsigma {actual:e}, G dgamma {predicted:e}",
                s.step
            );
            // a minimum: the softest mode is stable (and the column is reported)
            assert!(r.lowest_eigenvalue > 0.0, "step {}: {r:?}", s.step);
            checked += 1;
        }
        prev = s;
        prev_contacts = contacts;
    }
    assert!(checked >= 100, "only {checked} elastic steps checked");
    eprintln!("{checked} elastic steps, worst relative misprediction {worst:.2e}");
}

/// The linear-response predictor moves the start of each minimization, not its end: on an
/// elastic branch the minimum is unique in its basin, so with and without the predictor the
/// minimized stresses agree to the stress resolution of an ftol = 1e-12 minimum, |dsigma| <=
/// |F|_2 L / A ~ 1e-13 (tolerance 1e-11), and the predictor start is closer (fewer force
/// evaluations in total).
#[test]
fn the_predictor_lands_in_the_same_minima_on_elastic_branches() {
    let run = |predictor: bool| {
        let params = AqsParams {
            steps: 40,
            dgamma: 1e-5,
            modulus: true,
            predictor,
            ..Default::default()
        };
        let mut aqs = default_aqs(minimized(256, 0.9, 3), params);
        let mut out = Vec::new();
        for _ in 0..params.steps {
            let (s, e) = aqs.advance();
            assert!(s.converged);
            out.push((s.shear_stress, s.force_evals, e.is_some()));
        }
        out
    };
    let (plain, pred) = (run(false), run(true));
    let mut evals = [0, 0];
    for (k, (a, b)) in plain.iter().zip(&pred).enumerate() {
        assert!(
            !a.2 && !b.2,
            "step {k} is an event: pick an elastic stretch"
        );
        assert!((a.0 - b.0).abs() <= 1e-11, "step {k}: {} vs {}", a.0, b.0);
        evals[0] += a.1;
        evals[1] += b.1;
    }
    assert!(
        evals[1] < evals[0],
        "the predictor should save evaluations: {evals:?}"
    );
    eprintln!("force evaluations without / with the predictor: {evals:?}");
}

// ------------------------------------------------------------------------------------------
// 9. The event rule against the same step in substeps
// ------------------------------------------------------------------------------------------

/// The event rule (D > eps_D) against an independent measure of each step's dissipation: the
/// same step redone from the same minimum in 20 substeps. On an elastic branch the
/// trapezoid error of D (-A dgamma^3 sigma'' / 12) then shrinks 20^2 = 400x, while a
/// rearrangement dissipates what it dissipates. A fresh N = 100 quench at phi = 0.86 (seed 3)
/// starts at sigma < 0, where the old rule ("sigma falls and E falls") called every elastic
/// step an event. Probed: every step with D > eps_D / 10 or that the old rule called an event.
/// Checked, on the probes whose substeps end in the same minimum (|dE| < 1e-11 k d^2: two
/// ftol = 1e-12 minima agree to ~1e-19 in E, rounding ~1e-14 relative of E ~ 0.02):
/// - the old rule's events at sigma < 0 that the new rule rejects dissipate nothing in
///   substeps (< 1e-9 k d^2, against eps_D = 1e-7): spurious events (there are some);
/// - an event with D > 10 eps_D dissipates it in substeps too (within 50%: the substeps'
///   own trapezoid error and the path through the instability differ);
/// - some events have a falling stress and a rising energy, and their substeps confirm the
///   dissipation (> eps_D / 2): the events the old rule missed.
#[test]
fn the_event_rule_counts_dissipation_and_not_the_sign_of_the_stress() {
    use jamflow::observables::events::dissipation;
    let sys = minimized(100, 0.86, 3);
    assert!(
        sys.stress().shear_stress < 0.0,
        "this quench starts at sigma < 0"
    );
    let dg = 5e-5;
    let params = AqsParams {
        dgamma: dg,
        modulus: false,
        ..Default::default()
    };
    let mut aqs = default_aqs(sys, params);
    let (area, eps) = (aqs.rule.area, aqs.rule.threshold);
    assert_eq!(eps, 1e-7);
    let (mut spurious, mut missed, mut confirmed) = (0, 0, 0);
    for _ in 0..1500 {
        let (base, s0) = (aqs.sys.clone(), aqs.last);
        let (s1, event) = aqs.advance();
        let d = dissipation(
            area,
            dg,
            s0.shear_stress,
            s0.energy,
            s1.shear_stress,
            s1.energy,
        );
        assert_eq!(event.is_some(), d > eps);
        let old_rule = s0.shear_stress - s1.shear_stress > 1e-9 && s0.energy > s1.energy;
        if !(d > 0.1 * eps || old_rule) {
            continue;
        }
        let mut fine = Aqs::resumed(
            base,
            Minimizer::new(MinimizeParams::default()),
            AqsParams {
                dgamma: dg / 20.0,
                ..params
            },
            s0,
        );
        let (mut d_fine, mut prev) = (0.0, s0);
        for _ in 0..20 {
            let (s, _) = fine.advance();
            d_fine += dissipation(
                area,
                dg / 20.0,
                prev.shear_stress,
                prev.energy,
                s.shear_stress,
                s.energy,
            );
            prev = s;
        }
        if (prev.energy - s1.energy).abs() >= 1e-11 {
            continue; // the substeps took another path: no comparison
        }
        if old_rule && event.is_none() && s0.shear_stress < 0.0 {
            assert!(
                d_fine.abs() < 1e-9,
                "step {}: D {d:e}, substeps {d_fine:e}",
                s1.step
            );
            spurious += 1;
        }
        if d > 10.0 * eps {
            assert!(
                (d_fine / d - 1.0).abs() < 0.5,
                "step {}: D {d:e}, substeps {d_fine:e}",
                s1.step
            );
            confirmed += 1;
        }
        if event.is_some() && s1.shear_stress < s0.shear_stress && s1.energy > s0.energy {
            assert!(
                d_fine > 0.5 * eps,
                "step {}: D {d:e}, substeps {d_fine:e}",
                s1.step
            );
            missed += 1;
        }
    }
    eprintln!("{spurious} spurious old-rule events at sigma < 0, {missed} events with falling sigma and rising E, {confirmed} large events confirmed");
    assert!(spurious >= 5 && missed >= 1 && confirmed >= 5);
}
