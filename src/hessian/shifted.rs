//! The matrix the factor cache holds in AQS: the Hessian of the contact network, with every
//! rattler's own diagonal block shifted to make it definite, on the sparsity pattern of the
//! whole neighbour list; and, for minimizations from unjammed starts, its Gauss-Newton
//! variant ([`assemble_gauss_newton`]).
//!
//! * DOFs: every disc but the pinned one, the first non-rattler (as in [`super::assemble`]).
//! * Network block: exactly [`super::assemble`]'s H over the non-rattlers (contacts between
//!   two non-rattlers), so the shear modulus and the eigenvalue of the network come out of
//!   the same factor.
//! * Rattler i: only its diagonal block, sum over its contacts of K + 2 |V'/r| I (K made
//!   definite), plus [`RATTLER_SHIFT`] I; a disc without contacts gets a one-sided spring of
//!   the contact stiffness toward each listed neighbour (a fixed wall along n_ij), so that a
//!   contact forming during a minimization meets a stiffness of the right scale. Rattler
//!   blocks are decoupled from the network, so they change neither its factor nor its
//!   moduli.
//! * `coupled` (the Newton minimizer's refactorizations inside a step): the rattlers'
//!   contacts couple them to the network, each with its pair block made positive
//!   semi-definite, K+ = V'' n n^T + |V'/r| (I - n n^T): a compressed contact of a rattler is
//!   unstable sideways, which is the rattler sliding off, not a plastic instability, and
//!   must not make the factorization fail.
//! * Solving: [`solve_with_rattlers`] eliminates the decoupled rattler blocks at the current
//!   configuration instead of solving them as they were factored.
//! * Every DOF: + [`DISC_SHIFT`] on the diagonal (floppy modes the rattler rule misses).
//! * Pattern: every listed pair of two DOF discs, explicit zeros where there is no network
//!   contact, so faer's symbolic analysis survives contacts opening and closing and rattler
//!   sets changing; it changes only when the list is rebuilt or the pinned disc changes.

use super::assemble::block_columns;
use super::{FactorCache, Hessian, NO_DOF};
use crate::cell::Cell;
use crate::neighbor::Neighbors;
use crate::pair::{pair_block, Contact, PairView};
use crate::potential::PairPotential;
use crate::vec2::Vec2;

/// Diagonal shift of a rattler's block, in k.
pub const RATTLER_SHIFT: f64 = 1e-4;
/// Diagonal shift of every DOF, in k.
pub const DISC_SHIFT: f64 = 1e-12;

/// Assembles the shifted Hessian of all discs (module docs), `rattler[i]` from
/// [`crate::contacts::rattlers`]. `pos`, `radius` (in d), `cell` and `neighbors` are the
/// force evaluation's. O(list pairs).
pub fn assemble_shifted<P: PairPotential>(
    pos: &[Vec2],
    radius: &[f64],
    cell: &Cell,
    neighbors: &Neighbors,
    potential: &P,
    rattler: &[bool],
    coupled: bool,
) -> Hessian {
    assemble_with(
        pos,
        radius,
        cell,
        neighbors,
        potential,
        rattler,
        coupled,
        Curvature::Hessian,
    )
}

/// The Gauss-Newton matrix of the contact network, sum over contacts of V'' n n^T (the
/// Hessian without its transverse term V'/r (I - n n^T)), over every disc but the pinned one
/// (no rattler blocks: each contact couples its two discs; disc 0 is pinned; a disc without
/// contacts gets the one-sided walls of the module docs), + [`DISC_SHIFT`] I: positive
/// semi-definite at any configuration. The Newton minimizer's curvature from an unjammed
/// start ([`crate::minimize`]), where the transverse terms of the compressed contacts make
/// the Hessian of a floppy network indefinite while the overlaps go to zero along V'' n n^T.
pub fn assemble_gauss_newton<P: PairPotential>(
    pos: &[Vec2],
    radius: &[f64],
    cell: &Cell,
    neighbors: &Neighbors,
    potential: &P,
) -> Hessian {
    let none = vec![false; pos.len()];
    assemble_with(
        pos,
        radius,
        cell,
        neighbors,
        potential,
        &none,
        true,
        Curvature::GaussNewton,
    )
}

/// The pair blocks a matrix holds.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Curvature {
    /// The Hessian's ([`pair_block`]).
    Hessian,
    /// V'' n n^T only ([`assemble_gauss_newton`]).
    GaussNewton,
}

#[allow(clippy::too_many_arguments)]
fn assemble_with<P: PairPotential>(
    pos: &[Vec2],
    radius: &[f64],
    cell: &Cell,
    neighbors: &Neighbors,
    potential: &P,
    rattler: &[bool],
    coupled: bool,
    curvature: Curvature,
) -> Hessian {
    let n = pos.len();
    assert_eq!(rattler.len(), n, "one rattler flag per disc");
    let pinned = rattler.iter().position(|&r| !r);
    let mut block_of = vec![NO_DOF; n];
    let mut disc_of = Vec::with_capacity(n);
    for (i, b) in block_of.iter_mut().enumerate() {
        if Some(i) != pinned {
            *b = disc_of.len() as u32;
            disc_of.push(i as u32);
        }
    }
    let nb = disc_of.len();
    let kc = potential.contact_stiffness();
    let view = PairView::new(pos, radius, cell, neighbors);
    // a disc's own image (tiny boxes only) has a constant energy: no Hessian
    let pairs = |f: &mut dyn FnMut(usize, usize, usize, Option<crate::pair::Contact>)| {
        for k in 0..view.len() {
            let (i, j) = view.ends(k);
            if i != j {
                f(k, i, j, view.contact(k))
            }
        }
    };
    let mut degree = vec![0u32; n];
    pairs(&mut |_, i, j, c| {
        if c.is_some() {
            degree[i] += 1;
            degree[j] += 1;
        }
    });
    // upper neighbours of each block (lo < hi, in column hi), in increasing lo
    let mut start = vec![0usize; nb + 1];
    for &[i, j] in &neighbors.pairs {
        let (a, b) = (block_of[i as usize], block_of[j as usize]);
        if a != NO_DOF && b != NO_DOF && a != b {
            start[a.max(b) as usize + 1] += 1;
        }
    }
    for b in 0..nb {
        start[b + 1] += start[b];
    }
    let mut upper = vec![0u32; start[nb]];
    let mut fill = start.clone();
    for &[i, j] in &neighbors.pairs {
        let (a, b) = (block_of[i as usize], block_of[j as usize]);
        if a != NO_DOF && b != NO_DOF && a != b {
            let (lo, hi) = (a.min(b), a.max(b) as usize);
            upper[fill[hi]] = lo;
            fill[hi] += 1;
        }
    }
    // sort and merge each column's neighbours (a pair listed through two images)
    let mut deg = vec![0usize; nb];
    for b in 0..nb {
        let col = &mut upper[start[b]..fill[b]];
        col.sort_unstable();
        let mut k = 0;
        for t in 0..col.len() {
            if t == 0 || col[t] != col[t - 1] {
                col[k] = col[t];
                k += 1;
            }
        }
        deg[b] = k;
    }
    let (col_ptr, row_idx) = block_columns(&upper, &start, &deg);
    let mut values = vec![0.0; row_idx.len()];
    let mut diag = vec![[0.0f64; 3]; n];
    let add = |t: &mut [f64; 3], k: [f64; 3]| {
        t[0] += k[0];
        t[1] += k[1];
        t[2] += k[2];
    };
    let mut contacts = 0;
    pairs(&mut |k, i, j, c| match c {
        Some(c) => {
            let kb = match curvature {
                Curvature::Hessian => pair_block(potential, &c),
                Curvature::GaussNewton => block(potential.stiffness(c.r, c.rc), 0.0, &c),
            };
            let t = (potential.force(c.r, c.rc) / c.r).abs(); // |V'/r|
            let kd = [kb[0] + 2.0 * t, kb[1], kb[2] + 2.0 * t];
            let network = !rattler[i] && !rattler[j];
            if coupled || network {
                contacts += 1;
                // a rattler's contact enters with its transverse term made positive on both
                // sides (a PSD pair block): a compressed single contact is unstable
                // sideways, which is the rattler sliding off, not a plastic instability
                let kb = if network {
                    kb
                } else {
                    psd_pair_block(potential, &c)
                };
                add(&mut diag[i], kb);
                add(&mut diag[j], kb);
                let (a, b) = (block_of[i], block_of[j]);
                if a != NO_DOF && b != NO_DOF {
                    let (lo, hi) = (a.min(b), a.max(b) as usize);
                    let nbrs = &upper[start[hi]..start[hi] + deg[hi]];
                    let slot = 2 * nbrs.binary_search(&lo).expect("pair in the pattern");
                    let (c0, c1) = (col_ptr[2 * hi], col_ptr[2 * hi + 1]);
                    values[c0 + slot] -= kb[0];
                    values[c0 + slot + 1] -= kb[1];
                    values[c1 + slot] -= kb[1];
                    values[c1 + slot + 1] -= kb[2];
                }
            } else {
                for e in [i, j] {
                    if rattler[e] {
                        add(&mut diag[e], kd);
                    }
                }
            }
        }
        None if degree[i] == 0 || degree[j] == 0 => {
            // a one-sided wall along n_ij toward the listed neighbour of a contactless disc
            let d = cell.separation(pos[i], pos[j], neighbors.images[k]);
            let r2 = d.norm2();
            if r2 > 0.0 {
                let wall = wall_block(kc, d * (1.0 / r2.sqrt()));
                for e in [i, j] {
                    if degree[e] == 0 {
                        add(&mut diag[e], wall);
                    }
                }
            }
        }
        None => {}
    });
    for (b, &disc) in disc_of.iter().enumerate() {
        let e = disc as usize;
        let s = DISC_SHIFT + if rattler[e] { RATTLER_SHIFT } else { 0.0 };
        let k = diag[e];
        let (c0, c1) = (col_ptr[2 * b], col_ptr[2 * b + 1]);
        let dd = 2 * deg[b];
        values[c0 + dd] += k[0] + s;
        values[c1 + dd] += k[1];
        values[c1 + dd + 1] += k[2] + s;
    }
    Hessian {
        n,
        pinned,
        block_of,
        disc_of,
        contacts,
        network: Some(rattler.iter().map(|&r| !r).collect()),
        decoupled: (0..n)
            .map(|i| rattler[i] && (!coupled || degree[i] == 0))
            .collect(),
        col_ptr,
        row_idx,
        values,
    }
}

/// A rattler contact's pair block with its transverse term made positive,
/// K+ = V'' n n^T + |V'/r| (I - n n^T), as (K_xx, K_xy, K_yy), in k.
fn psd_pair_block<P: PairPotential>(potential: &P, c: &Contact) -> [f64; 3] {
    let t = (potential.force(c.r, c.rc) / c.r).abs();
    block(potential.stiffness(c.r, c.rc), t, c)
}

/// s n n^T + t (I - n n^T) along the contact's n, as (K_xx, K_xy, K_yy), in k.
fn block(s: f64, t: f64, c: &Contact) -> [f64; 3] {
    let (nx, ny) = (c.d.x / c.r, c.d.y / c.r);
    [
        s * nx * nx + t * (1.0 - nx * nx),
        (s - t) * nx * ny,
        s * ny * ny + t * (1.0 - ny * ny),
    ]
}

/// The one-sided wall of a contactless disc toward a listed neighbour along the unit vector
/// `n`: k_c n n^T, as (K_xx, K_xy, K_yy), in k.
fn wall_block(kc: f64, n: Vec2) -> [f64; 3] {
    [kc * n.x * n.x, kc * n.x * n.y, kc * n.y * n.y]
}

/// Working memory of [`solve_with_rattlers`].
#[derive(Debug, Default)]
pub struct RattlerScratch {
    rhs: Vec<Vec2>,
    dofs: Vec<f64>,
    degree: Vec<u32>,
    block: Vec<[f64; 3]>,
    touching: Vec<(usize, usize, [i8; 2], Option<Contact>)>,
    coupling: Vec<(u32, u32, [f64; 3])>,
}

/// z = M^-1 F with the factor in `cache` and its decoupled rattler blocks eliminated at the
/// current configuration: the preconditioner of the Newton minimizer.
///
/// The factor holds each rattler as a block of its own, so a plain solve lets a rattler's
/// push move the network as if it were a load: the network cannot balance a net load, and
/// its sum lands on the pinned disc (the largest residual after the predictor). Instead,
/// with D_r the rattler's block at the current configuration (its contacts' K+, walls of
/// k_c toward its listed neighbours if it has none, + [`RATTLER_SHIFT`]) and B_mr = -K_rm
/// its coupling to network disc m (K_rm that pair's block in D_r), this applies the exact
/// inverse of
/// M = [[S + B D^-1 B^T, B], [B^T, D]] (S the factor's network block):
/// S z_n = F_n - B D^-1 F_r, z_r = D^-1 (F_r - B^T z_n). M is positive definite for any
/// positive definite S and D, so the direction is a descent direction. A rattler's push no
/// longer loads the network, and a contactless rattler follows its cage (the
/// stiffness-weighted mean of its neighbours' steps) instead of staying put to be run into.
pub fn solve_with_rattlers<P: PairPotential>(
    cache: &mut FactorCache,
    view: &PairView,
    potential: &P,
    rhs: &[Vec2],
    out: &mut Vec<Vec2>,
    w: &mut RattlerScratch,
) {
    let dec = std::mem::take(&mut cache.decoupled);
    if !dec.iter().any(|&d| d) {
        cache.solve_into(rhs, out, &mut w.dofs);
        cache.decoupled = dec;
        return;
    }
    let t = std::time::Instant::now();
    let (n, pos, cell) = (view.pos.len(), view.pos, view.cell);
    let kc = potential.contact_stiffness();
    w.degree.clear();
    w.degree.resize(n, 0);
    w.touching.clear();
    for k in 0..view.len() {
        let (i, j) = view.ends(k);
        if i != j && (dec[i] || dec[j]) {
            let c = view.contact(k);
            if c.is_some() {
                w.degree[i] += 1;
                w.degree[j] += 1;
            }
            w.touching.push((i, j, view.neighbors.images[k], c));
        }
    }
    w.block.clear();
    w.block.resize(n, [0.0; 3]);
    w.coupling.clear();
    for &(i, j, image, c) in &w.touching {
        for (e, o) in [(i, j), (j, i)] {
            if !dec[e] {
                continue;
            }
            let k = match &c {
                Some(c) => psd_pair_block(potential, c),
                None if w.degree[e] == 0 => {
                    let d = cell.separation(pos[i], pos[j], image);
                    let r2 = d.norm2();
                    if r2 == 0.0 {
                        continue;
                    }
                    wall_block(kc, d * (1.0 / r2.sqrt()))
                }
                None => continue,
            };
            let b = &mut w.block[e];
            b[0] += k[0];
            b[1] += k[1];
            b[2] += k[2];
            if !dec[o] {
                w.coupling.push((e as u32, o as u32, k));
            }
        }
    }
    let shift = RATTLER_SHIFT + DISC_SHIFT;
    let inv = |b: [f64; 3], v: Vec2| {
        let (a, c) = (b[0] + shift, b[2] + shift);
        let det = a * c - b[1] * b[1];
        Vec2::new((c * v.x - b[1] * v.y) / det, (a * v.y - b[1] * v.x) / det)
    };
    let mul = |k: [f64; 3], v: Vec2| Vec2::new(k[0] * v.x + k[1] * v.y, k[1] * v.x + k[2] * v.y);
    w.rhs.clear();
    w.rhs.extend_from_slice(rhs);
    for (e, f) in w.rhs.iter_mut().enumerate() {
        if dec[e] {
            *f = Vec2::ZERO;
        }
    }
    for &(e, o, k) in &w.coupling {
        let y = inv(w.block[e as usize], rhs[e as usize]);
        w.rhs[o as usize] += mul(k, y);
    }
    cache.profile.assembly += t.elapsed().as_secs_f64();
    cache.solve_into(&w.rhs, out, &mut w.dofs);
    let t = std::time::Instant::now();
    // z_r = D^-1 (F_r + sum_m K z_m), accumulated in the rhs slots of the rattlers
    for (e, f) in w.rhs.iter_mut().enumerate() {
        if dec[e] {
            *f = rhs[e];
        }
    }
    for &(e, o, k) in &w.coupling {
        w.rhs[e as usize] += mul(k, out[o as usize]);
    }
    for e in 0..n {
        if dec[e] {
            out[e] = inv(w.block[e], w.rhs[e]);
        }
    }
    cache.profile.assembly += t.elapsed().as_secs_f64();
    cache.decoupled = dec;
}

impl Hessian {
    /// Adds `s` (in k) to every diagonal entry: H + s I.
    pub fn shift_diagonal(&mut self, s: f64) {
        // the diagonal is the last stored entry of each column (rows sorted)
        for c in 0..self.dim() {
            self.values[self.col_ptr[c + 1] - 1] += s;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contacts::rattlers;
    use crate::hessian::{assemble, FactorCache};
    use crate::minimize::{MinimizeParams, Minimizer, MinimizerKind};
    use crate::neighbor::NeighborParams;
    use crate::potential::Harmonic;
    use crate::protocol::prepare::random_state;
    use crate::system::System;

    #[test]
    fn the_network_block_is_the_network_hessian_and_solves_invert_it() {
        let st = random_state(200, 0.86, 3).unwrap();
        let mut sys = System::new(st, Harmonic::default(), NeighborParams::default());
        let p = MinimizeParams {
            minimizer: MinimizerKind::Cg,
            ..Default::default()
        };
        assert!(Minimizer::new(p).minimize(&mut sys).converged());
        let s = &sys.state;
        let rattler = rattlers(s.len(), &sys.contacts());
        let active: Vec<bool> = rattler.iter().map(|&r| !r).collect();
        let m = assemble_shifted(
            &s.pos,
            &s.radius,
            &s.cell,
            &sys.neighbors,
            &sys.potential,
            &rattler,
            false,
        );
        let h = assemble(
            &s.pos,
            &s.radius,
            &s.cell,
            &sys.neighbors,
            &sys.potential,
            &active,
        );
        assert_eq!(m.pinned, h.pinned);
        let v: Vec<Vec2> = (0..s.len())
            .map(|i| {
                if active[i] {
                    Vec2::new((i % 7) as f64 - 3.0, (i % 5) as f64 - 2.0)
                } else {
                    Vec2::ZERO
                }
            })
            .collect();
        let (mv, hv) = (m.apply(&v), h.apply(&v));
        for i in 0..s.len() {
            if active[i] && Some(i) != h.pinned {
                let d = (mv[i] - hv[i] - v[i] * DISC_SHIFT).max_abs();
                assert!(d < 1e-12, "disc {i}: {:?} vs {:?}", mv[i], hv[i]);
            }
        }
        let mut cache = FactorCache::new();
        cache.factorize(&m).unwrap();
        let x = cache.solve(&sys.eval.forces);
        let mx = m.apply(&x);
        for (i, (a, f)) in mx.iter().zip(&sys.eval.forces).enumerate() {
            if Some(i) != m.pinned {
                let d = (*a - *f).max_abs();
                assert!(d < 1e-9, "disc {i}: residual {d:e}");
            }
        }
    }

    /// The predictor step dgamma H^-1 Xi, taken as a solve of the force after an affine
    /// shift: with the rattlers eliminated, the pinned disc carries no residual of the
    /// rattlers' pushes (a plain solve leaves their sum there), and the whole residual falls.
    /// The shift 1e-4 is the benchmark's strain step's scale; 0.1 leaves room for the
    /// second-order residual, which is the same in both.
    #[test]
    fn eliminating_rattlers_leaves_the_pinned_disc_without_their_pushes() {
        // the first seed whose minimum has a rattler touching the network
        let (mut sys, rattler) = (1..=20)
            .find_map(|seed| {
                let st = random_state(400, 0.86, seed).unwrap();
                let mut sys = System::new(st, Harmonic::default(), NeighborParams::default());
                let p = MinimizeParams {
                    minimizer: MinimizerKind::Cg,
                    ..Default::default()
                };
                assert!(Minimizer::new(p).minimize(&mut sys).converged());
                let contacts = sys.contacts();
                let rattler = rattlers(sys.state.len(), &contacts);
                let touching = |&[i, j]: &[u32; 2]| rattler[i as usize] != rattler[j as usize];
                contacts.iter().any(touching).then_some((sys, rattler))
            })
            .expect("no seed with a rattler touching the network");
        let s = &sys.state;
        let m = assemble_shifted(
            &s.pos,
            &s.radius,
            &s.cell,
            &sys.neighbors,
            &sys.potential,
            &rattler,
            false,
        );
        let pinned = m.pinned.unwrap();
        let mut cache = FactorCache::new();
        cache.factorize(&m).unwrap();
        sys.state.shear_affine(1e-4);
        sys.compute();
        let f0 = sys.eval.forces.clone();
        let mut residual = |eliminate: bool| {
            let mut t = System::new(
                sys.state.clone(),
                Harmonic::default(),
                NeighborParams::default(),
            );
            let mut z = Vec::new();
            if eliminate {
                let view = PairView::of(&t.state, &t.neighbors);
                let mut w = RattlerScratch::default();
                solve_with_rattlers(&mut cache, &view, &t.potential, &f0, &mut z, &mut w);
            } else {
                cache.solve_into(&f0, &mut z, &mut Vec::new());
            }
            t.displace(&z, 1.0);
            t.compute();
            let f2 = crate::vec2::field_dot(&t.eval.forces, &t.eval.forces);
            (t.eval.forces[pinned].max_abs(), f2.sqrt())
        };
        let (plain_pin, plain) = residual(false);
        let (pin, all) = residual(true);
        assert!(
            plain_pin > 1e-7,
            "the plain solve should load the pinned disc: {plain_pin:e}"
        );
        assert!(
            pin < 0.1 * plain_pin,
            "pinned disc {pin:e} against {plain_pin:e}"
        );
        assert!(all < plain, "|F| {all:e} against {plain:e}");
    }
}
