//! The Hessian of the contact network, its sparse Cholesky factorization, and what they give:
//! Newton steps, the affine force field, the analytic shear modulus (Maloney & Lemaitre,
//! PRE 74, 016118, 2006) and the lowest eigenvalue.
//!
//! Assembly and moduli here; the factor cache in [`cholesky`], the eigenvalue in [`eigen`],
//! the shifted all-disc matrix of the Newton minimizer in [`shifted`], a nested-dissection
//! ordering in [`ordering`].
//!
//! # Conventions
//!
//! * Degrees of freedom: the lab-frame positions of the *active* discs (the non-rattlers),
//!   two per disc, with one active disc (the lowest-index one) *pinned*: its two DOFs are
//!   removed, which removes the two rigid translations of the periodic network. Inactive and
//!   pinned discs carry no DOF; every per-disc field in and out of this module has length N
//!   and holds 0 for them.
//! * Contacts: pairs of the neighbor list with r_ij < r_c = r_i + r_j (exactly the test of
//!   [`crate::force::evaluate`], bit for bit) whose two discs are both active. Contacts with a
//!   rattler are left out of H, Xi and G_Born alike: a rattler is free to move, so whatever
//!   affine stiffness it brings is relaxed away exactly.
//! * Pair block: with r_ij = r_j - r_i + lattice shift, r = |r_ij|, n = r_ij / r,
//!   V' = dV/dr = -force and V'' = stiffness,
//!   K = V'' n n^T + (V'/r)(I - n n^T), the Hessian of V(|r_ij|) in r_ij. Then
//!   H_ii += K, H_jj += K, H_ij = H_ji -= K.
//! * Affine simple shear x += dgamma * y carries every separation along:
//!   d r_ij / d gamma = (y_ij, 0) (the lattice shift too, since its y component is n ly).
//! * Shear stress sigma = -P_xy = (1/A) dE/dgamma, in k (2D stress, energy per area).
//!
//! # Determinism
//!
//! Assembly sums in neighbor-list order; faer runs with `Par::Seq`, its AMD ordering and its
//! symbolic analysis depend on the sparsity pattern only. The same input gives the same bits
//! on every run of the same binary on the same CPU. faer's dense kernels (used by its
//! supernodal factorization) select SIMD code paths at run time, so bits may differ between
//! CPUs with different vector extensions.

use crate::cell::Cell;
use crate::neighbor::Neighbors;
use crate::potential::PairPotential;
use crate::vec2::Vec2;

pub mod cholesky;
pub mod eigen;
pub mod ordering;
pub mod response;
pub mod shifted;

pub use cholesky::{FactorCache, Factorization, NotPositiveDefinite, Ordering};
pub use eigen::{lowest_eigenvalue, lowest_nontrivial_eigenvalue};
pub use response::Response;
pub use shifted::assemble_shifted;

/// Marks a disc without DOFs (inactive or pinned) in [`Hessian::block_of`].
pub const NO_DOF: u32 = u32::MAX;

/// The sparse symmetric Hessian H = d^2E / dx dx, in k, of the contacts between active
/// discs, over the 2 DOFs of every active disc except the pinned one.
///
/// Stored as the upper triangle in compressed sparse columns, rows sorted in each column.
/// Disc `i` with block `b = block_of[i]` owns DOFs `2b` (x) and `2b + 1` (y); blocks follow
/// the disc order.
#[derive(Clone, Debug, PartialEq)]
pub struct Hessian {
    /// Number of discs N (the length of every per-disc field).
    pub n: usize,
    /// The pinned disc (the lowest-index active disc), None if no disc is active.
    pub pinned: Option<usize>,
    /// Block (DOF pair) of each disc, [`NO_DOF`] for inactive and pinned discs.
    pub block_of: Vec<u32>,
    /// Disc of each block.
    pub disc_of: Vec<u32>,
    /// Contacts between active discs that entered H (pinned disc included).
    pub contacts: usize,
    /// The contact-network discs when the matrix also holds decoupled rattler blocks
    /// ([`assemble_shifted`]); None: every DOF disc (and the pinned one) is in the network.
    pub network: Option<Vec<bool>>,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    values: Vec<f64>,
}

impl Hessian {
    /// Number of DOFs, 2 x (active discs - 1).
    pub fn dim(&self) -> usize {
        2 * self.disc_of.len()
    }

    /// Stored nonzeros of the upper triangle.
    pub fn nnz(&self) -> usize {
        self.values.len()
    }

    /// The product H v for a per-disc field `v` (length N; entries of inactive and pinned
    /// discs are ignored), as a per-disc field in k d per d of `v` (0 on discs without DOFs).
    pub fn apply(&self, v: &[Vec2]) -> Vec<Vec2> {
        assert_eq!(v.len(), self.n, "one vector per disc");
        let x = self.gather(v);
        let y = self.mul_dofs(&x);
        self.scatter(&y)
    }

    /// H x for a DOF vector `x` (length [`Hessian::dim`]), from the upper triangle.
    fn mul_dofs(&self, x: &[f64]) -> Vec<f64> {
        let mut y = vec![0.0; x.len()];
        for c in 0..x.len() {
            for p in self.col_ptr[c]..self.col_ptr[c + 1] {
                let (r, h) = (self.row_idx[p], self.values[p]);
                y[r] += h * x[c];
                if r != c {
                    y[c] += h * x[r];
                }
            }
        }
        y
    }

    /// Per-disc field -> DOF vector.
    fn gather(&self, v: &[Vec2]) -> Vec<f64> {
        let mut x = Vec::with_capacity(self.dim());
        for &d in &self.disc_of {
            let p = v[d as usize];
            x.push(p.x);
            x.push(p.y);
        }
        x
    }

    /// DOF vector -> per-disc field, 0 on discs without DOFs.
    fn scatter(&self, x: &[f64]) -> Vec<Vec2> {
        let mut v = vec![Vec2::ZERO; self.n];
        for (b, &d) in self.disc_of.iter().enumerate() {
            v[d as usize] = Vec2::new(x[2 * b], x[2 * b + 1]);
        }
        v
    }

    /// Entry H[r][c] of the full symmetric matrix (test helper, O(column length)).
    #[cfg(test)]
    fn get(&self, r: usize, c: usize) -> f64 {
        let (r, c) = if r <= c { (r, c) } else { (c, r) };
        let col = &self.row_idx[self.col_ptr[c]..self.col_ptr[c + 1]];
        match col.binary_search(&r) {
            Ok(k) => self.values[self.col_ptr[c] + k],
            Err(_) => 0.0,
        }
    }
}

/// The 2x2 pair block K = V'' n n^T + (V'/r)(I - n n^T) as (K_xx, K_xy, K_yy), in k.
#[inline(always)]
pub(crate) fn pair_block<P: PairPotential>(potential: &P, d: Vec2, r: f64, rc: f64) -> [f64; 3] {
    let s = potential.stiffness(r, rc);
    let t = -potential.force(r, rc) / r; // V'/r
    let (nx, ny) = (d.x / r, d.y / r);
    [
        s * nx * nx + t * (1.0 - nx * nx),
        (s - t) * nx * ny,
        s * ny * ny + t * (1.0 - ny * ny),
    ]
}

/// Calls `f(i, j, r_ij, K)` for every contact between active discs, in list order. The
/// separation and the contact test repeat [`crate::force::evaluate`] operation for operation.
fn for_each_contact<P: PairPotential, F: FnMut(usize, usize, Vec2, [f64; 3])>(
    pos: &[Vec2],
    radius: &[f64],
    cell: &Cell,
    neighbors: &Neighbors,
    potential: &P,
    active: &[bool],
    f: F,
) {
    for_each_pair(pos, radius, cell, neighbors, potential, active, false, f)
}

/// As [`for_each_contact`]; with `all`, also every other list pair of active discs, with
/// K = 0.
#[allow(clippy::too_many_arguments)]
fn for_each_pair<P: PairPotential, F: FnMut(usize, usize, Vec2, [f64; 3])>(
    pos: &[Vec2],
    radius: &[f64],
    cell: &Cell,
    neighbors: &Neighbors,
    potential: &P,
    active: &[bool],
    all: bool,
    mut f: F,
) {
    assert_eq!(pos.len(), radius.len(), "one radius per disc");
    assert_eq!(pos.len(), active.len(), "one active flag per disc");
    for (&[i, j], &[m, n]) in neighbors.pairs.iter().zip(&neighbors.images) {
        let (i, j) = (i as usize, j as usize);
        if !(active[i] && active[j]) {
            continue;
        }
        let d = cell.separation(pos[i], pos[j], [m, n]);
        let rc = radius[i] + radius[j];
        let r2 = d.norm2();
        if r2 < rc * rc && r2 > 0.0 {
            let r = r2.sqrt();
            f(i, j, d, pair_block(potential, d, r, rc));
        } else if all {
            f(i, j, d, [0.0; 3]);
        }
    }
}

/// Assembles the Hessian H = d^2E/dx dx, in k, of the contacts between active discs
/// (`active[i]` false for rattlers), over the active discs' DOFs with the lowest-index active
/// disc pinned. `pos`, `radius` (in d), `cell` and `neighbors` are those of the force
/// evaluation ([`crate::system::System`]'s state and list). O(contacts).
pub fn assemble<P: PairPotential>(
    pos: &[Vec2],
    radius: &[f64],
    cell: &Cell,
    neighbors: &Neighbors,
    potential: &P,
    active: &[bool],
) -> Hessian {
    assemble_with(pos, radius, cell, neighbors, potential, active, false)
}

/// The same matrix as [`assemble`], with explicit zero blocks for every neighbor-list pair
/// of active discs that is not in contact: its sparsity pattern, and so faer's symbolic
/// analysis in [`FactorCache`], survives contacts opening and closing until the neighbor
/// list is rebuilt. Costs ~30% more fill.
pub fn assemble_on_neighbors<P: PairPotential>(
    pos: &[Vec2],
    radius: &[f64],
    cell: &Cell,
    neighbors: &Neighbors,
    potential: &P,
    active: &[bool],
) -> Hessian {
    assemble_with(pos, radius, cell, neighbors, potential, active, true)
}

#[allow(clippy::too_many_arguments)]
fn assemble_with<P: PairPotential>(
    pos: &[Vec2],
    radius: &[f64],
    cell: &Cell,
    neighbors: &Neighbors,
    potential: &P,
    active: &[bool],
    on_neighbors: bool,
) -> Hessian {
    let n = pos.len();
    let mut block_of = vec![NO_DOF; n];
    let mut disc_of = Vec::new();
    let pinned = active.iter().position(|&a| a);
    for i in 0..n {
        if active[i] && Some(i) != pinned {
            block_of[i] = disc_of.len() as u32;
            disc_of.push(i as u32);
        }
    }
    let nb = disc_of.len();
    // the contacts, as (block of i, block of j, K); blocks increase with the disc index, so
    // bi < bj whenever both exist
    let mut list: Vec<(u32, u32, [f64; 3])> = Vec::new();
    let mut contacts = 0;
    for_each_pair(
        pos,
        radius,
        cell,
        neighbors,
        potential,
        active,
        on_neighbors,
        |i, j, _, k| {
            contacts += usize::from(k != [0.0; 3]);
            list.push((block_of[i], block_of[j], k));
        },
    );
    // upper neighbours of each block (lo < hi, in column hi), in increasing lo: counting sort
    // by hi of a list already ordered by lo
    let mut start = vec![0usize; nb + 1];
    for &(a, b, _) in &list {
        if a != NO_DOF && b != NO_DOF {
            start[b as usize + 1] += 1;
        }
    }
    for b in 0..nb {
        start[b + 1] += start[b];
    }
    let mut upper = vec![0u32; start[nb]];
    let mut fill = start.clone();
    // slot of each contact's off-diagonal block within its column's neighbour list
    let mut slot = vec![usize::MAX; list.len()];
    for (c, &(a, b, _)) in list.iter().enumerate() {
        if a == NO_DOF || b == NO_DOF {
            continue;
        }
        let b = b as usize;
        let f = fill[b];
        if f > start[b] && upper[f - 1] == a {
            slot[c] = f - 1 - start[b]; // the same pair twice (through two images): merge
        } else {
            upper[f] = a;
            slot[c] = f - start[b];
            fill[b] += 1;
        }
    }
    let deg: Vec<usize> = (0..nb).map(|b| fill[b] - start[b]).collect();
    // columns 2b (2 deg + 1 rows) and 2b + 1 (2 deg + 2 rows)
    let dim = 2 * nb;
    let mut col_ptr = Vec::with_capacity(dim + 1);
    col_ptr.push(0usize);
    let mut row_idx = Vec::new();
    for b in 0..nb {
        let nbrs = &upper[start[b]..start[b] + deg[b]];
        for c in 0..2 {
            for &a in nbrs {
                row_idx.push(2 * a as usize);
                row_idx.push(2 * a as usize + 1);
            }
            row_idx.push(2 * b);
            if c == 1 {
                row_idx.push(2 * b + 1);
            }
            col_ptr.push(row_idx.len());
        }
    }
    let mut values = vec![0.0; row_idx.len()];
    let diag = |values: &mut [f64], b: usize, k: &[f64; 3]| {
        let (c0, c1) = (col_ptr[2 * b], col_ptr[2 * b + 1]);
        let d = 2 * deg[b];
        values[c0 + d] += k[0]; // (2b, 2b)
        values[c1 + d] += k[1]; // (2b, 2b+1)
        values[c1 + d + 1] += k[2]; // (2b+1, 2b+1)
    };
    for (c, &(a, b, k)) in list.iter().enumerate() {
        if a != NO_DOF {
            diag(&mut values, a as usize, &k);
        }
        if b != NO_DOF {
            diag(&mut values, b as usize, &k);
        }
        if a != NO_DOF && b != NO_DOF {
            let (b, s) = (b as usize, 2 * slot[c]);
            let (c0, c1) = (col_ptr[2 * b], col_ptr[2 * b + 1]);
            values[c0 + s] -= k[0]; // (2a, 2b)
            values[c0 + s + 1] -= k[1]; // (2a+1, 2b)
            values[c1 + s] -= k[1]; // (2a, 2b+1)
            values[c1 + s + 1] -= k[2]; // (2a+1, 2b+1)
        }
    }
    Hessian {
        n,
        pinned,
        block_of,
        disc_of,
        contacts,
        network: None,
        col_ptr,
        row_idx,
        values,
    }
}

/// The affine force field Xi_i = dF_i/dgamma |_affine, in k d per unit strain: the rate of
/// change of the force F_i = -dE/dx_i on disc `i` when the configuration is sheared affinely
/// (x += dgamma y, tilt += dgamma) without relaxing. Equivalently Xi = -d^2E/(dx dgamma) in
/// Maloney & Lemaitre's affine coordinates. After an affine step dgamma from a minimum the
/// forces are Xi dgamma + O(dgamma^2), and the non-affine relaxation u solves
/// H u = Xi dgamma (the linear response dx/dgamma = (y, 0) + H^+ Xi).
///
/// Per contact, F_j = -V'(r) n and F_i = -F_j depend on r_ij only, and
/// d r_ij/dgamma = (y_ij, 0), so dF_j/dgamma = -K (y_ij, 0) = -y_ij (K_xx, K_xy) and
/// dF_i/dgamma = +y_ij (K_xx, K_xy). Over the contacts between active discs (see
/// [`assemble`]); inactive discs get 0, the pinned disc gets its value. O(contacts).
pub fn affine_force<P: PairPotential>(
    pos: &[Vec2],
    radius: &[f64],
    cell: &Cell,
    neighbors: &Neighbors,
    potential: &P,
    active: &[bool],
) -> Vec<Vec2> {
    let mut xi = vec![Vec2::ZERO; pos.len()];
    for_each_contact(
        pos,
        radius,
        cell,
        neighbors,
        potential,
        active,
        |i, j, d, k| {
            let f = Vec2::new(k[0], k[1]) * d.y;
            xi[j] -= f;
            xi[i] += f;
        },
    );
    xi
}

/// The Born (affine) shear modulus G_Born = (1/A) d^2E/dgamma^2 |_affine, in k, of the
/// contacts between active discs.
///
/// Per contact, r(gamma) = |(x + gamma y, y)| with (x, y) = r_ij, so dr/dgamma = x y / r and
/// d^2r/dgamma^2 = (y^2 - (x y / r)^2) / r, hence
/// d^2V/dgamma^2 = V'' (x y / r)^2 + (V'/r) (y^2 - (x y / r)^2) = y^2 K_xx. O(contacts).
pub fn born_modulus<P: PairPotential>(
    pos: &[Vec2],
    radius: &[f64],
    cell: &Cell,
    neighbors: &Neighbors,
    potential: &P,
    active: &[bool],
) -> f64 {
    let mut b = 0.0;
    for_each_contact(
        pos,
        radius,
        cell,
        neighbors,
        potential,
        active,
        |_, _, d, k| {
            b += d.y * d.y * k[0];
        },
    );
    b / cell.area()
}

/// The shear modulus of a minimum and its two parts, in k (2D stress per unit strain).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct ShearModulus {
    /// Born (affine) term G_Born = (1/A) d^2E/dgamma^2 |_affine, in k.
    pub born: f64,
    /// Non-affine relaxation Xi^T H^+ Xi / A >= 0, in k.
    pub relaxation: f64,
    /// G = born - relaxation, in k: d sigma / d gamma along the elastic branch.
    pub g: f64,
}

/// The shear modulus G = G_Born - Xi^T H^+ Xi / A, in k, of the minimum `pos` (Maloney &
/// Lemaitre 2006), over the contacts between active discs (`active[i]` false for rattlers).
///
/// G is d sigma / d gamma along the elastic branch, with sigma = (1/A) dE/dgamma = -P_xy:
/// the slope of the stress-strain curve of AQS at this minimum, as long as no contact opens or
/// closes. Along the branch dx/dgamma = (y, 0) + v with H v = Xi, and
/// d(A sigma)/dx_i = -Xi_i - F_i,x e_y, so A dsigma/dgamma = A G_Born - Xi . v - sum F_x v_y:
/// the last term vanishes at force balance, which is where this G holds. Xi^T H^+ Xi is computed as Xi . u with H u = Xi solved on the
/// pinned Hessian: u is H^+ Xi up to a translation, which Xi (summing to zero) does not see.
///
/// Assembles and factorizes H in `solver` (reusing its symbolic analysis when the contact
/// network is unchanged; on return `solver` holds this factorization, ready for
/// [`lowest_eigenvalue`]). Fails if the pinned Hessian is not positive definite: the
/// configuration is not a strict minimum of the active network (saddle, floppy modes,
/// undetected rattler clusters). Cost: one assembly, one factorization, one solve.
pub fn shear_modulus<P: PairPotential>(
    pos: &[Vec2],
    radius: &[f64],
    cell: &Cell,
    neighbors: &Neighbors,
    potential: &P,
    active: &[bool],
    solver: &mut FactorCache,
) -> Result<ShearModulus, NotPositiveDefinite> {
    shear_response(pos, radius, cell, neighbors, potential, active, solver).map(|(m, _)| m)
}

/// [`shear_modulus`] and the non-affine velocity v = H^+ Xi (in d per unit strain, 0 on
/// inactive discs, up to a rigid translation): along the elastic branch
/// dx/dgamma = (y, 0) + v, so after an affine step dgamma the linear-response predictor of
/// the next minimum is x + (dgamma y, 0) + v dgamma.
pub fn shear_response<P: PairPotential>(
    pos: &[Vec2],
    radius: &[f64],
    cell: &Cell,
    neighbors: &Neighbors,
    potential: &P,
    active: &[bool],
    solver: &mut FactorCache,
) -> Result<(ShearModulus, Vec<Vec2>), NotPositiveDefinite> {
    let h = assemble(pos, radius, cell, neighbors, potential, active);
    solver.factorize(&h)?;
    let xi = affine_force(pos, radius, cell, neighbors, potential, active);
    let u = solver.solve(&xi);
    let a = cell.area();
    let born = born_modulus(pos, radius, cell, neighbors, potential, active);
    let relaxation = crate::vec2::field_dot(&xi, &u) / a;
    Ok((
        ShearModulus {
            born,
            relaxation,
            g: born - relaxation,
        },
        u,
    ))
}

#[cfg(test)]
mod tests {
    use super::eigen::{lowest_eigenvalue_iter, lowest_nontrivial_eigenvalue_iter};
    use super::*;
    use crate::contacts::rattlers;
    use crate::force::{evaluate, Evaluation};
    use crate::minimize::{MinimizeParams, Minimizer, MinimizerKind};
    use crate::neighbor::NeighborParams;
    use crate::potential::Harmonic;
    use crate::protocol::prepare::random_state;
    use crate::state::{Species, State};
    use crate::system::System;
    use crate::vec2::field_norm;
    use faer::Side;

    fn system(n: usize, phi: f64, seed: u64, tilt: f64) -> System<Harmonic> {
        let mut st = random_state(n, phi, seed).unwrap();
        st.cell.tilt = tilt;
        System::new(st, Harmonic::default(), NeighborParams::default())
    }

    fn forces(sys: &System<Harmonic>, pos: &[Vec2], cell: &Cell) -> Evaluation {
        let mut e = Evaluation::default();
        evaluate(
            pos,
            &sys.state.radius,
            cell,
            &sys.neighbors,
            &sys.potential,
            &mut e,
        );
        e
    }

    fn hessian_of(sys: &System<Harmonic>, active: &[bool]) -> Hessian {
        let s = &sys.state;
        assemble(
            &s.pos,
            &s.radius,
            &s.cell,
            &sys.neighbors,
            &sys.potential,
            active,
        )
    }

    fn active_of(sys: &System<Harmonic>) -> Vec<bool> {
        rattlers(sys.state.len(), &sys.contacts())
            .iter()
            .map(|r| !r)
            .collect()
    }

    /// Smallest pair distance among the candidate pairs.
    fn min_distance(sys: &System<Harmonic>) -> f64 {
        let s = &sys.state;
        sys.neighbors
            .pairs
            .iter()
            .zip(&sys.neighbors.images)
            .map(|(&[i, j], &im)| {
                (s.pos[j as usize] - s.pos[i as usize] + s.cell.lattice_shift(im)).norm()
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// Smallest |r - r_c| over the candidate pairs: FD with step h is exact to rounding
    /// only if no contact opens or closes within the perturbation.
    fn min_gap(sys: &System<Harmonic>) -> f64 {
        let s = &sys.state;
        sys.neighbors
            .pairs
            .iter()
            .zip(&sys.neighbors.images)
            .map(|(&[i, j], &im)| {
                let (i, j) = (i as usize, j as usize);
                let d = s.pos[j] - s.pos[i] + s.cell.lattice_shift(im);
                (d.norm() - s.radius[i] - s.radius[j]).abs()
            })
            .fold(f64::INFINITY, f64::min)
    }

    fn minimized(n: usize, phi: f64, seed: u64) -> (System<Harmonic>, f64) {
        let mut sys = system(n, phi, seed, 0.0);
        for ftol in [1e-13, 1e-12] {
            let params = MinimizeParams {
                minimizer: MinimizerKind::Cg,
                ftol,
                ..Default::default()
            };
            if Minimizer::new(params).minimize(&mut sys).converged() {
                return (sys, ftol);
            }
        }
        panic!("CG did not reach ftol 1e-12");
    }

    #[test]
    fn hessian_is_the_finite_difference_jacobian_of_minus_the_force() {
        for (seed, tilt) in [(1u64, 0.0), (2, 0.3)] {
            let sys = system(64, 0.9, seed, tilt);
            let active = vec![true; 64];
            let h = hessian_of(&sys, &active);
            assert_eq!(h.pinned, Some(0));
            assert_eq!(h.dim(), 126);
            assert_eq!(h.contacts, sys.eval.contacts);
            // V is quadratic in r, but r and n are not linear in x, so the central difference
            // of F is not exact: per pair its truncation error is ~ (h/r)^2 |K| (the third
            // derivative of V(|r_ij|) is ~ |V'|/r^2 + V''/r), relative (h/r_min)^2 to an
            // entry. Rounding adds ~ eps sum|f| / h ~ 1e-9. Random states hold nearly
            // coincident discs (r_min ~ 0.01 here), hence the per-entry bound below; no
            // contact may open or close within +-h (checked), else FD sees a jump.
            let fd = 1e-6;
            assert!(
                min_gap(&sys) > 10.0 * fd,
                "a contact changes within the FD step"
            );
            let r_min = min_distance(&sys);
            let trunc = 10.0 * (fd / r_min).powi(2);
            let (mut worst, mut worst_rel): (f64, f64) = (0.0, 0.0);
            for b in 0..h.disc_of.len() {
                let disc = h.disc_of[b] as usize;
                for c in 0..2 {
                    let col = 2 * b + c;
                    // the step actually taken, (p + s) - p, not s (rounding of p + s)
                    let shift = |s: f64| {
                        let mut p = sys.state.pos.clone();
                        let q = if c == 0 {
                            &mut p[disc].x
                        } else {
                            &mut p[disc].y
                        };
                        let before = *q;
                        *q += s;
                        let taken = *q - before;
                        (forces(&sys, &p, &sys.state.cell).forces, taken)
                    };
                    let ((fp, hp), (fm, hm)) = (shift(fd), shift(-fd));
                    let width = hp - hm;
                    for b2 in 0..h.disc_of.len() {
                        let d2 = h.disc_of[b2] as usize;
                        let df = (fp[d2] - fm[d2]) * (-1.0 / width);
                        for (row, want) in [(2 * b2, df.x), (2 * b2 + 1, df.y)] {
                            let got = h.get(row, col);
                            let err = (got - want).abs();
                            worst = worst.max(err);
                            worst_rel = worst_rel.max(err / (1.0 + got.abs()));
                            assert!(
                                err <= 1e-9 + trunc * (1.0 + got.abs()),
                                "tilt {tilt}: H[{row}][{col}] = {got} vs FD {want}"
                            );
                        }
                    }
                }
            }
            eprintln!(
                "tilt {tilt}: r_min {r_min:.4}, bound (h/r_min)^2 = {:.1e}: max |H - FD| = \
                 {worst:.2e}, max |H - FD| / (1 + |H|) = {worst_rel:.2e}",
                (fd / r_min).powi(2)
            );
            // symmetric matvec agrees with the entries
            let v: Vec<Vec2> = (0..64).map(|i| Vec2::new(i as f64, 1.0)).collect();
            let hv = h.apply(&v);
            let (b, disc) = (5, h.disc_of[5] as usize);
            let want: f64 = (0..h.disc_of.len())
                .map(|b2| {
                    let p = v[h.disc_of[b2] as usize];
                    h.get(2 * b, 2 * b2) * p.x + h.get(2 * b, 2 * b2 + 1) * p.y
                })
                .sum();
            assert!((hv[disc].x - want).abs() < 1e-12 * (1.0 + want.abs()));
        }
    }

    #[test]
    fn affine_force_and_born_term_are_finite_differences_under_affine_shear() {
        for (seed, tilt) in [(3u64, 0.0), (4, 0.3)] {
            let sys = system(64, 0.9, seed, tilt);
            let active = vec![true; 64];
            let s = &sys.state;
            let xi = affine_force(
                &s.pos,
                &s.radius,
                &s.cell,
                &sys.neighbors,
                &sys.potential,
                &active,
            );
            let born = born_modulus(
                &s.pos,
                &s.radius,
                &s.cell,
                &sys.neighbors,
                &sys.potential,
                &active,
            );
            let sheared = |g: f64| {
                let mut st = s.clone();
                st.shear_affine(g);
                forces(&sys, &st.pos, &st.cell)
            };
            // Affine shear changes each separation by h y_ij, |y_ij| < 1.4, so the central
            // differences carry the truncation error of the Hessian test with h -> 1.4 h:
            // relative ~ (1.4 h / r_min)^2 to the pair terms (bounded via their absolute
            // sums below). Rounding: x += h y is rounded to ~ eps L per disc, a relative error
            // eps L / (h |y_ij|) of the change of r_ij, so ~ 2 eps L |K| / h per pair (~4e-9)
            let h = 1e-6;
            assert!(
                min_gap(&sys) > 20.0 * h * 1.4,
                "a contact changes within the FD step"
            );
            let r_min = min_distance(&sys);
            let trunc = 10.0 * (1.4 * h / r_min).powi(2);
            let a = s.cell.area();
            // absolute sums of the pair terms of Xi and of A G_Born
            let mut xi_abs = vec![0.0; 64];
            let mut xi_round = vec![0.0; 64];
            let mut born_abs = 0.0;
            for_each_contact(
                &s.pos,
                &s.radius,
                &s.cell,
                &sys.neighbors,
                &sys.potential,
                &active,
                |i, j, d, k| {
                    let t = d.y.abs() * (k[0].abs() + k[1].abs());
                    xi_abs[i] += t;
                    xi_abs[j] += t;
                    xi_round[i] += k[0].abs() + k[1].abs();
                    xi_round[j] += k[0].abs() + k[1].abs();
                    born_abs += d.y * d.y * k[0].abs();
                },
            );
            let (p, m) = (sheared(h), sheared(-h));
            let mut worst: f64 = 0.0;
            for i in 0..64 {
                let err = ((p.forces[i] - m.forces[i]) * (0.5 / h) - xi[i]).max_abs();
                worst = worst.max(err);
                let round = 2.0 * f64::EPSILON * s.cell.lx.max(s.cell.ly) * xi_round[i] / h;
                assert!(
                    err <= 1e-12 + trunc * xi_abs[i] + round,
                    "tilt {tilt}: Xi[{i}] off by {err}"
                );
            }
            // G_Born from the first difference of A sigma = dE/dgamma (the virial): rounding
            // ~ eps sum|W| / (h A), truncation as for Xi
            let (sp, sm) = (p.stress(a).shear_stress, m.stress(a).shear_stress);
            let born_fd1 = (sp - sm) / (2.0 * h);
            let tol1 = 1e-9 + trunc * born_abs / a;
            // and from the second difference of E, as asked: E is a sum of ~contacts terms,
            // rounded to ~ eps E sqrt(contacts), so (E+ - 2 E0 + E-) / (h^2 A) is good to
            // ~ 4 eps E sqrt(contacts) / (h^2 A); h = 1e-4 balances it against truncation
            // (which grows as h^2 and, at larger h, against contacts changing within +-h)
            let hb = 1e-4;
            let (ep, e0, em) = (sheared(hb).energy, sys.eval.energy, sheared(-hb).energy);
            let born_fd2 = (ep - 2.0 * e0 + em) / (hb * hb) / a;
            let tol2 = 4.0 * f64::EPSILON * e0 * (sys.eval.contacts as f64).sqrt() / (hb * hb * a);
            eprintln!(
                "tilt {tilt}: r_min {r_min:.4}: max |Xi - FD| = {worst:.2e}; G_Born {born:.10}, \
                 from sigma {born_fd1:.10} (tol {tol1:.1e}), from E {born_fd2:.10} (tol {tol2:.1e})"
            );
            assert!((born - born_fd1).abs() <= tol1, "{born} vs {born_fd1}");
            assert!((born - born_fd2).abs() <= tol2, "{born} vs {born_fd2}");
            // Xi sums to zero (translation invariance)
            let sum = xi.iter().fold(Vec2::ZERO, |a, &b| a + b);
            assert!(sum.max_abs() < 1e-12);
        }
    }

    #[test]
    fn shear_modulus_is_the_slope_of_the_stress_strain_curve() {
        let (sys, ftol) = minimized(256, 0.9, 11);
        let active = active_of(&sys);
        let s = &sys.state;
        let mut solver = FactorCache::new();
        let g = shear_modulus(
            &s.pos,
            &s.radius,
            &s.cell,
            &sys.neighbors,
            &sys.potential,
            &active,
            &mut solver,
        )
        .unwrap();
        let (lam, it) = lowest_eigenvalue_iter(&solver);
        eprintln!("N=256: lambda_min {lam:.6e} in {it} inverse iterations");
        // slope of sigma(gamma) from CG re-minimized states at +-h. CG from the sheared
        // state sometimes stops on its line search just above ftol = 1e-13; any residual
        // below 1e-12 is accepted and enters the error estimate.
        let h = 1e-6;
        let sigma = |g: f64| {
            let mut c = sys.clone();
            c.state.shear_affine(g);
            let params = MinimizeParams {
                minimizer: MinimizerKind::Cg,
                ftol,
                ..Default::default()
            };
            let out = Minimizer::new(params).minimize(&mut c);
            assert!(out.residual <= 1e-12, "{out:?}");
            assert_eq!(c.contacts(), sys.contacts(), "a contact changed within +-h");
            (c.stress().shear_stress, out.residual)
        };
        let ((sp, rp), (sm, rm)) = (sigma(h), sigma(-h));
        let slope = (sp - sm) / (2.0 * h);
        let rel = (g.g - slope).abs() / g.g;
        // A state with residual force f is off its minimum by dx = H^-1 f, |dx| <= f/lambda,
        // and its stress by Xi . dx / A <= |Xi| f / (lambda A); the slope by that over 2h.
        // (sigma(gamma) is smooth between contact changes: the O(h^2) truncation is nil.)
        let xi = affine_force(
            &s.pos,
            &s.radius,
            &s.cell,
            &sys.neighbors,
            &sys.potential,
            &active,
        );
        let bound = field_norm(&xi) * (rp + rm) / (lam * s.cell.area() * 2.0 * h) / g.g;
        eprintln!(
            "ftol {ftol:e} (residuals {rp:.1e}, {rm:.1e}): G_Born {:.8} relaxation {:.8} \
             G {:.10}, slope {slope:.10}, rel {rel:.1e} (bound {bound:.1e}), lambda_min \
             {lam:.3e}, |Xi| {:.2}",
            g.born,
            g.relaxation,
            g.g,
            field_norm(&xi)
        );
        assert!(g.g > 0.0 && g.relaxation > 0.0 && g.g < g.born);
        assert!(
            rel < 1e-4 && rel <= bound,
            "G {} vs slope {slope}: {rel}",
            g.g
        );
    }

    #[test]
    fn one_newton_step_relaxes_an_affine_strain_step() {
        let (sys, ftol) = minimized(256, 0.9, 11);
        let active = active_of(&sys);
        let mut a = sys.clone();
        a.state.shear_affine(1e-5);
        a.compute();
        let f0 = a.eval.force_norm();
        let mut solver = FactorCache::new();
        let mut history = vec![f0];
        for _ in 0..2 {
            let s = &a.state;
            let h = assemble(
                &s.pos,
                &s.radius,
                &s.cell,
                &a.neighbors,
                &a.potential,
                &active,
            );
            solver.factorize(&h).unwrap();
            let dx = solver.solve(&a.eval.forces);
            a.displace(&dx, 1.0);
            a.compute();
            history.push(a.eval.force_norm());
        }
        let fmt: Vec<String> = history.iter().map(|f| format!("{f:.3e}")).collect();
        eprintln!(
            "|F| over Newton steps: {fmt:?}; analyses {}",
            solver.analyses()
        );
        assert_eq!(a.contacts(), sys.contacts(), "no contact changed");
        assert_eq!(
            solver.analyses(),
            1,
            "same contacts: symbolic analysis reused"
        );
        assert!(f0 > 1e-6 && f0 < 1e-3, "{f0}");
        // E is quadratic in the overlaps, not in the positions (r = |r_ij| and n are
        // nonlinear in x), so one Newton step is not exact: it leaves ~ (third derivative)
        // |dx|^2, i.e. |F_1| ~ |F_0|^2 in these units; the second step reaches rounding
        assert!(history[1] < 1e-3 * f0, "{history:?}");
        assert!(
            history[1] < 10.0 * f0 * f0,
            "quadratic convergence: {history:?}"
        );
        assert!(history[2] < 1e-12, "{history:?}");
        // the same minimum as CG from the same affine step, up to a rigid translation (CG
        // keeps the centre of mass, Newton keeps the pinned disc); rattlers excluded
        let mut b = sys.clone();
        b.state.shear_affine(1e-5);
        let params = MinimizeParams {
            minimizer: MinimizerKind::Cg,
            ftol,
            ..Default::default()
        };
        let out = Minimizer::new(params).minimize(&mut b);
        assert!(out.residual <= 1e-12, "{out:?}");
        let diff: Vec<Vec2> = (0..256)
            .filter(|&i| active[i])
            .map(|i| a.state.pos[i] - b.state.pos[i])
            .collect();
        let t = diff.iter().fold(Vec2::ZERO, |s, &d| s + d) * (1.0 / diff.len() as f64);
        let dmax = diff.iter().map(|&d| (d - t).max_abs()).fold(0.0, f64::max);
        let (sa, sb) = (a.stress().shear_stress, b.stress().shear_stress);
        eprintln!(
            "translation {:.2e}, max |x_newton - x_cg - t| (non-rattlers) = {dmax:.2e}, \
             stress {sa:.15} vs {sb:.15}",
            t.norm()
        );
        // both are off the exact minimum by <= residual / lambda_min ~ 1e-13 / 1e-2
        assert!(dmax < 1e-9, "{dmax}");
        assert!((sa - sb).abs() < 1e-12, "{sa} {sb}");
    }

    #[test]
    fn lowest_eigenvalue_matches_a_dense_eigendecomposition() {
        for (n, seed) in [(32, 5), (32, 6), (256, 11)] {
            let (sys, _) = minimized(n, 0.9, seed);
            let active = active_of(&sys);
            let h = hessian_of(&sys, &active);
            let mut solver = FactorCache::new();
            solver.factorize(&h).unwrap();
            let (lam, it) = lowest_eigenvalue_iter(&solver);
            let (lam_nt, it_nt) = lowest_nontrivial_eigenvalue_iter(&solver);
            eprintln!("N={n}: inverse iterations: pinned {it}, non-trivial {it_nt}");
            // dense pinned matrix
            let d = h.dim();
            let dense = faer::Mat::<f64>::from_fn(d, d, |r, c| h.get(r, c));
            let ev = dense.self_adjoint_eigenvalues(Side::Lower).unwrap();
            // dense unpinned matrix, pinned disc first: its blocks follow from translation
            // invariance (every block column of the full H sums to zero)
            let m = d + 2;
            let full = faer::Mat::<f64>::from_fn(m, m, |r, c| {
                let entry = |r: usize, c: usize| -> f64 {
                    // indices: 0,1 = pinned disc; 2.. = DOFs
                    match (r < 2, c < 2) {
                        (false, false) => h.get(r - 2, c - 2),
                        (true, false) => -(0..d / 2).map(|b| h.get(2 * b + r, c - 2)).sum::<f64>(),
                        (false, true) => -(0..d / 2).map(|b| h.get(r - 2, 2 * b + c)).sum::<f64>(),
                        (true, true) => (0..d / 2)
                            .flat_map(|b| (0..d / 2).map(move |b2| (b, b2)))
                            .map(|(b, b2)| h.get(2 * b + r, 2 * b2 + c))
                            .sum::<f64>(),
                    }
                };
                entry(r, c)
            });
            let ev_full = full.self_adjoint_eigenvalues(Side::Lower).unwrap();
            eprintln!(
                "N={n}: lowest pinned {lam:.10e} dense {:.10e}; non-trivial {lam_nt:.10e} dense \
             {:.10e} (trivial {:.1e} {:.1e})",
                ev[0], ev_full[2], ev_full[0], ev_full[1]
            );
            assert!(lam > 0.0);
            assert!((lam - ev[0]).abs() < 1e-6 * ev[0], "{lam} vs {}", ev[0]);
            assert!(ev_full[0].abs() < 1e-12 && ev_full[1].abs() < 1e-12);
            assert!(
                (lam_nt - ev_full[2]).abs() < 1e-6 * ev_full[2],
                "{lam_nt} vs {}",
                ev_full[2]
            );
            assert!(lam <= lam_nt * (1.0 + 1e-6), "interlacing");
        }
    }

    #[test]
    fn a_buckling_chain_is_not_positive_definite() {
        // three small discs in a compressed line: the middle disc's transverse stiffness is
        // 2 V'/r < 0 (it buckles), so H (disc 0 pinned) has a negative eigenvalue
        let cell = Cell::new(10.0, 10.0, 0.0).unwrap();
        let pos = vec![
            Vec2::new(3.0, 5.0),
            Vec2::new(3.9, 5.0),
            Vec2::new(4.8, 5.0),
        ];
        let st = State::new(cell, pos, vec![Species::Small; 3]).unwrap();
        let sys = System::new(st, Harmonic::default(), NeighborParams::default());
        assert_eq!(sys.eval.contacts, 2);
        let h = hessian_of(&sys, &[true; 3]);
        let k_perp = -2.0 * 0.1 / 0.9; // V'/r = -2k (r_c - r) / r
        assert!((h.get(1, 1) - 2.0 * k_perp).abs() < 1e-14); // disc 1, y
        assert!((h.get(0, 0) - 4.0).abs() < 1e-14); // disc 1, x: 2 V''
        for kind in [
            Factorization::Auto,
            Factorization::Simplicial,
            Factorization::Supernodal,
        ] {
            let mut solver = FactorCache::with_factorization(kind);
            let err = solver.factorize(&h).unwrap_err();
            eprintln!("{kind:?}: {err}");
            assert_eq!(err.dim, 4);
            // x and y decouple (the chain lies along x) and the x block is definite, so the
            // first failing pivot must be a y DOF, whichever the order and the variant
            assert!(err.dof % 2 == 1 && err.disc == 1 + err.dof / 2, "{err:?}");
            assert!(!solver.is_factorized());
        }
        // a single compressed pair (disc 0 pinned): K itself, whose transverse entry
        // V'/r < 0 makes it indefinite
        let pos = vec![Vec2::new(3.0, 5.0), Vec2::new(3.9, 5.0)];
        let st = State::new(cell, pos, vec![Species::Small; 2]).unwrap();
        let sys = System::new(st, Harmonic::default(), NeighborParams::default());
        let h = hessian_of(&sys, &[true; 2]);
        assert_eq!(h.dim(), 2);
        assert!(FactorCache::new().factorize(&h).is_err());
    }

    /// A harmonic force with the stiffness sign flipped: every contact is a saddle.
    #[derive(Clone, Copy)]
    struct Softening;

    impl PairPotential for Softening {
        fn energy(&self, r: f64, rc: f64) -> f64 {
            Harmonic::default().energy(r, rc)
        }
        fn force(&self, r: f64, rc: f64) -> f64 {
            Harmonic::default().force(r, rc)
        }
        fn stiffness(&self, _r: f64, _rc: f64) -> f64 {
            -2.0
        }
        fn contact_stiffness(&self) -> f64 {
            2.0
        }
    }

    #[test]
    fn a_minimum_seen_through_a_negative_stiffness_is_rejected() {
        let (sys, _) = minimized(64, 0.9, 2);
        let active = active_of(&sys);
        let s = &sys.state;
        let h = assemble(
            &s.pos,
            &s.radius,
            &s.cell,
            &sys.neighbors,
            &Softening,
            &active,
        );
        let mut solver = FactorCache::new();
        let err = solver.factorize(&h).unwrap_err();
        assert!(active[err.disc] && Some(err.disc) != h.pinned, "{err:?}");
        // the true potential at the same minimum factorizes, reusing the same analysis
        // (same pattern)
        solver.factorize(&hessian_of(&sys, &active)).unwrap();
        assert_eq!(solver.analyses(), 1);
        assert!(lowest_eigenvalue(&solver) > 0.0);
    }

    #[test]
    fn symbolic_analysis_is_reused_and_solves_are_deterministic() {
        let (sys, _) = minimized(128, 0.9, 8);
        let active = active_of(&sys);
        let h = hessian_of(&sys, &active);
        let mut s1 = FactorCache::new();
        s1.factorize(&h).unwrap();
        let mut rhs = sys.eval.forces.clone();
        for (k, r) in rhs.iter_mut().enumerate() {
            *r = Vec2::new((k % 7) as f64 - 3.0, (k % 5) as f64 - 2.0);
        }
        let x1 = s1.solve(&rhs);
        // residual of the solve (on DOF discs)
        let hx = h.apply(&x1);
        let mut res: f64 = 0.0;
        for &d in &h.disc_of {
            res = res.max((hx[d as usize] - rhs[d as usize]).max_abs());
        }
        assert!(res < 1e-9, "{res}");
        for (i, x) in x1.iter().enumerate() {
            if h.block_of[i] == NO_DOF {
                assert_eq!(*x, Vec2::ZERO);
            }
        }
        // same pattern, new values: no new analysis, and the bits of a fresh solver
        let mut sheared = sys.clone();
        sheared.state.shear_affine(1e-7);
        let h2 = hessian_of(&sheared, &active);
        assert_ne!(h2.values, h.values);
        s1.factorize(&h2).unwrap();
        assert_eq!((s1.analyses(), s1.factorizations()), (1, 2));
        let mut s2 = FactorCache::new();
        s2.factorize(&h2).unwrap();
        let (a, b) = (s1.solve(&rhs), s2.solve(&rhs));
        assert!(a
            .iter()
            .zip(&b)
            .all(|(p, q)| p.x.to_bits() == q.x.to_bits() && p.y.to_bits() == q.y.to_bits()));
        // a changed pattern re-analyses
        let mut fewer = active.clone();
        let first_active = fewer.iter().rposition(|&a| a).unwrap();
        fewer[first_active] = false;
        let h3 = hessian_of(&sys, &fewer);
        let _ = s1.factorize(&h3);
        assert_eq!(s1.analyses(), 2);
        assert!(field_norm(&a) > 0.0);
    }

    /// Timings of assemble / factorize / solve at minima of N = 900 and N = 10000.
    /// `cargo test --release --lib hessian::tests::timings -- --ignored --nocapture`
    #[test]
    #[ignore]
    fn timings() {
        use std::time::Instant;
        for n in [900usize, 10000] {
            let mut sys = system(n, 0.9, 1, 0.0);
            let t = Instant::now();
            let out = Minimizer::new(MinimizeParams {
                minimizer: MinimizerKind::Cg,
                ftol: 1e-10,
                ..Default::default()
            })
            .minimize(&mut sys);
            let t_min = t.elapsed();
            let active = active_of(&sys);
            let s = &sys.state;
            let reps = if n < 5000 { 50 } else { 10 };
            let t = Instant::now();
            let mut h = None;
            for _ in 0..reps {
                h = Some(assemble(
                    &s.pos,
                    &s.radius,
                    &s.cell,
                    &sys.neighbors,
                    &sys.potential,
                    &active,
                ));
            }
            let h = h.unwrap();
            let t_asm = t.elapsed() / reps;
            for kind in [
                Factorization::Auto,
                Factorization::Simplicial,
                Factorization::Supernodal,
            ] {
                let mut solver = FactorCache::with_factorization(kind);
                let t = Instant::now();
                solver.factorize(&h).unwrap();
                let t_first = t.elapsed();
                let t = Instant::now();
                for _ in 0..reps {
                    solver.factorize(&h).unwrap();
                }
                let t_fact = t.elapsed() / reps;
                let t = Instant::now();
                let mut x = Vec::new();
                for _ in 0..reps {
                    x = solver.solve(&sys.eval.forces);
                }
                let t_solve = t.elapsed() / reps;
                let t = Instant::now();
                let (lam, it) = lowest_eigenvalue_iter(&solver);
                let t_eig = t.elapsed();
                let (lam_nt, it_nt) = lowest_nontrivial_eigenvalue_iter(&solver);
                eprintln!("N={n}: lambda_min pinned {lam:.6e} ({it} it), non-trivial {lam_nt:.6e} ({it_nt} it)");
                let t = Instant::now();
                let g = shear_modulus(
                    &s.pos,
                    &s.radius,
                    &s.cell,
                    &sys.neighbors,
                    &sys.potential,
                    &active,
                    &mut solver,
                )
                .unwrap();
                let t_g = t.elapsed();
                eprintln!(
                "N={n} {kind:?}: minimize {t_min:.2?} ({} evals); dim {} nnz(H upper) {} nnz(L) {} \
                 supernodal {}; assemble {t_asm:.3?}, analyse+factorize {t_first:.3?}, \
                 factorize {t_fact:.3?}, solve {t_solve:.3?}, lowest_eigenvalue {t_eig:.3?} \
                 ({lam:.3e}), shear_modulus {t_g:.3?} (G {:.5}); |x| {:.2e}",
                out.force_evals,
                h.dim(),
                h.nnz(),
                solver.factor_nnz(),
                solver.is_supernodal(),
                g.g,
                field_norm(&x)
            );
            }
        }
    }
}
