//! The Hessian of the contact network, its sparse Cholesky factorization, and what they give:
//! Newton steps, the affine force field, the analytic shear modulus (Maloney & Lemaitre,
//! PRE 74, 016118, 2006) and the lowest eigenvalue.
//!
//! # Conventions
//!
//! * Degrees of freedom: the lab-frame positions of the *active* discs (the non-rattlers),
//!   two per disc, with one active disc (the lowest-index one) *pinned*: its two DOFs are
//!   removed, which removes the two rigid translations of the periodic network. Inactive and
//!   pinned discs carry no DOF; every per-disc field in and out of this module has length N
//!   and holds 0 for them.
//! * Contacts: pairs of the neighbor list with r_ij < r_c = r_i + r_j (the one contact test
//!   of [`crate::pair::PairView::contact`], which the force pass uses too) whose two discs
//!   are both active. Contacts with a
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

mod assemble;
mod cholesky;
pub mod eigen;
mod moduli;
pub mod ordering;
pub mod shifted;

pub use assemble::{assemble, assemble_on_neighbors};
pub use cholesky::{FactorCache, Factorization, NotPositiveDefinite, Ordering, Profile};
pub use eigen::{lowest_eigenvalue, lowest_nontrivial_eigenvalue};
pub use moduli::{
    affine_force, born_modulus, shear_modulus, shear_response, Response, ShearModulus,
};
pub use shifted::{assemble_gauss_newton, assemble_shifted, solve_with_rattlers, RattlerScratch};

use crate::vec2::Vec2;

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
    /// Per disc: its DOFs form a diagonal block of their own, coupled to no other disc (the
    /// rattlers of [`assemble_shifted`]); empty where there are none.
    pub decoupled: Vec<bool>,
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

#[cfg(test)]
mod tests {
    use super::assemble::for_each_contact;
    use super::eigen::{lowest_eigenvalue_iter, lowest_nontrivial_eigenvalue_iter};
    use super::*;
    use crate::cell::Cell;
    use crate::contacts::rattlers;
    use crate::force::{evaluate, Evaluation};
    use crate::minimize::{MinimizeParams, Minimizer};
    use crate::neighbor::NeighborParams;
    use crate::pair::PairView;
    use crate::potential::Harmonic;
    use crate::potential::PairPotential;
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

    fn forces<P: PairPotential>(sys: &System<P>, pos: &[Vec2], cell: &Cell) -> Evaluation {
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

    fn hessian_of<P: PairPotential>(sys: &System<P>, active: &[bool]) -> Hessian {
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
    fn min_distance<P: PairPotential>(sys: &System<P>) -> f64 {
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
    fn min_gap<P: PairPotential>(sys: &System<P>) -> f64 {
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
    fn hertzian_forces_stress_and_hessian_are_finite_differences() {
        use crate::potential::Hertzian;
        let pot = Hertzian { k: 1.3 };
        for (seed, tilt) in [(1u64, 0.0), (2, 0.3)] {
            let mut st = random_state(64, 0.9, seed).unwrap();
            st.cell.tilt = tilt;
            let sys = System::new(st, pot, NeighborParams::default());
            let (pos, cell) = (&sys.state.pos, sys.state.cell);
            // V'' ~ (r_c - r)^(1/2) has unbounded derivatives at contact: central differences
            // with step fd are accurate only while fd << every overlap and gap (checked), with
            // a truncation error ~ (fd / min(gap, r))^2 relative, plus rounding eps |V| / fd
            let fd = 1e-6;
            let gap = min_gap(&sys).min(min_distance(&sys));
            assert!(gap > 100.0 * fd, "a contact changes within the FD step");
            let trunc = 10.0 * (fd / gap).powi(2);
            let energy = |p: &[Vec2], c: &Cell| forces(&sys, p, c).energy;
            // forces = -dE/dx
            for disc in [0, 17, 40, 63] {
                for c in 0..2 {
                    let e = |s: f64| {
                        let mut p = pos.clone();
                        let q = if c == 0 {
                            &mut p[disc].x
                        } else {
                            &mut p[disc].y
                        };
                        let before = *q;
                        *q += s;
                        let taken = *q - before;
                        (energy(&p, &cell), taken)
                    };
                    let ((ep, hp), (em, hm)) = (e(fd), e(-fd));
                    let want = -(ep - em) / (hp - hm);
                    let f = sys.eval.forces[disc];
                    let got = if c == 0 { f.x } else { f.y };
                    assert!(
                        (got - want).abs() <= 1e-8 + trunc * (1.0 + got.abs()),
                        "F[{disc}].{c} = {got} vs FD {want}"
                    );
                }
            }
            // stress: A sigma = dE/dgamma under x += gamma y (tilt strain += gamma), and
            // W_xx = -dE/de under the dilation x *= 1 + e of positions and box
            let sheared = |g: f64| {
                let p: Vec<Vec2> = pos.iter().map(|q| Vec2::new(q.x + g * q.y, q.y)).collect();
                let mut c = cell;
                c.tilt += g;
                energy(&p, &c)
            };
            let a = cell.area();
            let sigma_fd = (sheared(fd) - sheared(-fd)) / (2.0 * fd * a);
            let sigma = sys.stress().shear_stress;
            assert!(
                (sigma - sigma_fd).abs() <= 1e-9 + trunc * sigma.abs(),
                "sigma {sigma} vs FD {sigma_fd}"
            );
            if tilt == 0.0 {
                let dilated = |e: f64| {
                    let p: Vec<Vec2> = pos
                        .iter()
                        .map(|q| Vec2::new(q.x * (1.0 + e), q.y))
                        .collect();
                    let mut c = cell;
                    c.lx *= 1.0 + e;
                    energy(&p, &c)
                };
                let wxx_fd = -(dilated(fd) - dilated(-fd)) / (2.0 * fd);
                let wxx = sys.eval.virial[0][0];
                assert!(
                    (wxx - wxx_fd).abs() <= 1e-8 + trunc * wxx.abs(),
                    "W_xx {wxx} vs FD {wxx_fd}"
                );
            }
            // Hessian = -dF/dx, column by column
            let active = vec![true; 64];
            let h = hessian_of(&sys, &active);
            assert_eq!(h.contacts, sys.eval.contacts);
            for b in 0..h.disc_of.len() {
                let disc = h.disc_of[b] as usize;
                for c in 0..2 {
                    let shift = |s: f64| {
                        let mut p = pos.clone();
                        let q = if c == 0 {
                            &mut p[disc].x
                        } else {
                            &mut p[disc].y
                        };
                        let before = *q;
                        *q += s;
                        let taken = *q - before;
                        (forces(&sys, &p, &cell).forces, taken)
                    };
                    let ((fp, hp), (fm, hm)) = (shift(fd), shift(-fd));
                    for b2 in 0..h.disc_of.len() {
                        let d2 = h.disc_of[b2] as usize;
                        let df = (fp[d2] - fm[d2]) * (-1.0 / (hp - hm));
                        for (row, want) in [(2 * b2, df.x), (2 * b2 + 1, df.y)] {
                            let got = h.get(row, 2 * b + c);
                            assert!(
                                (got - want).abs() <= 1e-9 + trunc * (1.0 + got.abs()),
                                "tilt {tilt}: H[{row}][{}] = {got} vs FD {want}",
                                2 * b + c
                            );
                        }
                    }
                }
            }
        }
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
                &PairView::new(&s.pos, &s.radius, &s.cell, &sys.neighbors),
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
        fn force_sum_bound(&self, energy: f64, contacts: f64) -> f64 {
            Harmonic::default().force_sum_bound(energy, contacts)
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
