//! The factor cache: a sparse Cholesky factorization H = L L^T of a pinned Hessian, kept
//! with faer's symbolic analysis so that a new matrix on the same sparsity pattern costs a
//! numeric factorization only. One cache serves the Newton minimizer (as its
//! preconditioner), the shear modulus, the lowest eigenvalue and the next strain step's
//! linear-response predictor.

use super::Hessian;
use crate::vec2::Vec2;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::{LltError, LltRegularization};
use faer::perm::PermRef;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, LltRef, SymbolicCholesky,
    SymbolicCholeskyRaw, SymmetricOrdering,
};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};

/// The pinned Hessian is not (numerically) positive definite: a Cholesky pivot was <= 0.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error(
    "the Hessian is not positive definite: Cholesky pivot {pivot} of {dim} is not positive \
     (DOF {dof}, disc {disc}); the configuration is not a strict minimum"
)]
pub struct NotPositiveDefinite {
    /// 0-based position of the failing pivot in the fill-reducing elimination order.
    pub pivot: usize,
    /// Number of DOFs of the matrix.
    pub dim: usize,
    /// The DOF (in [`Hessian`] numbering) eliminated at that pivot.
    pub dof: usize,
    /// The disc owning that DOF (its x DOF if `dof` is even, y if odd).
    pub disc: usize,
}

/// Which of faer's two sparse Cholesky variants to use.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Factorization {
    /// faer's choice from the flop count per nonzero of L (its default). On these networks it
    /// picks simplicial at N = 900 and supernodal at N = 10000.
    #[default]
    Auto,
    /// Column by column, scalar code: the same bits on any x86-64 CPU for a given binary.
    /// About 6x slower than supernodal to factorize at N = 10000 (2x at N = 900).
    Simplicial,
    /// Blocked, with faer's dense kernels, which pick SIMD code paths (AVX2/FMA, AVX-512) at
    /// run time: fastest, the same bits on the same CPU, possibly not across CPUs.
    Supernodal,
}

/// The fill-reducing ordering of the symbolic analysis.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Ordering {
    /// faer's approximate minimum degree (its default).
    #[default]
    Amd,
    /// Nested dissection of the disc graph by BFS level sets
    /// ([`super::ordering::nested_dissection`]),
    /// separators last; AMD-like fill on a 2D network is its target.
    NestedDissection,
}

/// Where the Hessian work of a cache went (wall time; results never depend on it).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Profile {
    /// Assembly of the matrices factorized into this cache, in s (added by the callers).
    pub assembly: f64,
    /// Symbolic analyses and numeric factorizations, in s.
    pub factorization: f64,
    /// Triangular solves, in s.
    pub solves: f64,
    /// Solves done.
    pub solve_count: u64,
}

/// Sparse Cholesky H = L L^T of the pinned Hessian, for Newton steps H dx = F and for the
/// linear response. Caches faer's symbolic analysis (AMD ordering, elimination tree, the
/// pattern of L) and reuses it while the sparsity pattern of H (the contact network between
/// active discs, and the active set) is unchanged; re-analyses when it changes.
///
/// Sequential (`Par::Seq`) and deterministic.
#[derive(Debug, Default)]
pub struct FactorCache {
    kind: Factorization,
    ordering: Ordering,
    symbolic: Option<SymbolicCholesky<usize>>,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    l_values: Vec<f64>,
    pub(super) factorized: bool,
    n: usize,
    pub(super) disc_of: Vec<u32>,
    /// Per-disc flag of the discs whose DOFs belong to the contact network (the rest are
    /// shifted rattler blocks, decoupled from it); all true for [`super::assemble`].
    pub(super) network: Vec<bool>,
    /// Per disc: its DOF block is decoupled from every other ([`super::Hessian::decoupled`]).
    pub(super) decoupled: Vec<bool>,
    /// The pinned disc of the factorized matrix.
    pub(super) pinned: Option<usize>,
    analyses: u64,
    factorizations: u64,
    /// Time spent, for the benchmark's split.
    pub profile: Profile,
}

impl FactorCache {
    /// An empty solver ([`Factorization::Auto`]); the first [`FactorCache::factorize`]
    /// analyses.
    pub fn new() -> FactorCache {
        FactorCache::default()
    }

    /// An empty solver using the given factorization variant.
    pub fn with_factorization(kind: Factorization) -> FactorCache {
        FactorCache {
            kind,
            ..Default::default()
        }
    }

    /// An empty cache with this variant and ordering.
    pub fn with_ordering(kind: Factorization, ordering: Ordering) -> FactorCache {
        FactorCache {
            kind,
            ordering,
            ..Default::default()
        }
    }

    /// The pinned disc of the factorized matrix.
    pub fn pinned(&self) -> Option<usize> {
        self.pinned
    }

    /// Number of discs of the factorized matrix (0 before the first factorization).
    pub fn discs(&self) -> usize {
        self.n
    }

    /// Forgets the numeric factor (keeps the symbolic analysis, a pure function of the
    /// pattern): the next solve needs a new factorization.
    pub fn invalidate(&mut self) {
        self.factorized = false;
    }

    /// Symbolic analyses done so far (one per change of sparsity pattern).
    pub fn analyses(&self) -> u64 {
        self.analyses
    }

    /// Numeric factorizations attempted so far.
    pub fn factorizations(&self) -> u64 {
        self.factorizations
    }

    /// True if the last [`FactorCache::factorize`] succeeded (solves are available).
    pub fn is_factorized(&self) -> bool {
        self.factorized
    }

    /// Number of DOFs of the factorized matrix.
    pub fn dim(&self) -> usize {
        2 * self.disc_of.len()
    }

    /// Stored entries of the factor L (0 before the first analysis).
    pub fn factor_nnz(&self) -> usize {
        self.symbolic.as_ref().map_or(0, |s| s.len_val())
    }

    /// True if faer chose its supernodal (blocked, dense-kernel) factorization for the current
    /// pattern rather than the simplicial (column-by-column) one.
    pub fn is_supernodal(&self) -> bool {
        matches!(
            self.symbolic.as_ref().map(|s| s.raw()),
            Some(SymbolicCholeskyRaw::Supernodal(_))
        )
    }

    /// Factorizes H = L L^T, re-running the symbolic analysis only if the sparsity pattern of
    /// `h` differs from the one analysed last. Fails, leaving the solver unfactorized, if a
    /// pivot is not positive (H is indefinite or singular to rounding: not a strict minimum).
    /// Cost: an O(nnz) pattern comparison, plus the analysis when the pattern changed, plus
    /// the numeric factorization (O(nnz(L)) memory, roughly O(N^1.5) flops for a 2D network
    /// under nested-dissection-like orderings).
    pub fn factorize(&mut self, h: &Hessian) -> Result<(), NotPositiveDefinite> {
        let t = std::time::Instant::now();
        let r = self.factorize_timed(h);
        self.profile.factorization += t.elapsed().as_secs_f64();
        r
    }

    fn factorize_timed(&mut self, h: &Hessian) -> Result<(), NotPositiveDefinite> {
        self.factorized = false;
        self.factorizations += 1;
        self.n = h.n;
        self.disc_of.clone_from(&h.disc_of);
        self.pinned = h.pinned;
        self.decoupled.clone_from(&h.decoupled);
        match &h.network {
            Some(net) => self.network.clone_from(net),
            None => {
                self.network.clear();
                self.network.resize(h.n, false);
                for &d in &h.disc_of {
                    self.network[d as usize] = true;
                }
                if let Some(p) = h.pinned {
                    self.network[p] = true;
                }
            }
        }
        let dim = h.dim();
        if dim == 0 {
            self.factorized = true;
            return Ok(());
        }
        let pattern = SymbolicSparseColMatRef::new_checked(dim, dim, &h.col_ptr, None, &h.row_idx);
        if self.symbolic.is_none() || self.col_ptr != h.col_ptr || self.row_idx != h.row_idx {
            let perm = match self.ordering {
                Ordering::Amd => None,
                Ordering::NestedDissection => Some(super::ordering::nested_dissection(h)),
            };
            let ordering = match &perm {
                None => SymmetricOrdering::Amd,
                Some((fwd, inv)) => SymmetricOrdering::Custom(PermRef::new_checked(fwd, inv, dim)),
            };
            let symbolic = factorize_symbolic_cholesky(
                pattern,
                Side::Upper,
                ordering,
                CholeskySymbolicParams {
                    supernodal_flop_ratio_threshold: match self.kind {
                        Factorization::Auto => SupernodalThreshold::AUTO,
                        Factorization::Simplicial => SupernodalThreshold::FORCE_SIMPLICIAL,
                        Factorization::Supernodal => SupernodalThreshold::FORCE_SUPERNODAL,
                    },
                    ..Default::default()
                },
            )
            .expect("symbolic Cholesky analysis failed (out of memory or index overflow)");
            self.l_values.clear();
            self.l_values.resize(symbolic.len_val(), 0.0);
            self.symbolic = Some(symbolic);
            self.col_ptr.clone_from(&h.col_ptr);
            self.row_idx.clone_from(&h.row_idx);
            self.analyses += 1;
        }
        let symbolic = self.symbolic.as_ref().expect("analysed above");
        let mat = SparseColMatRef::new(pattern, &h.values);
        let mut mem = MemBuffer::new(
            symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
        );
        let result = symbolic.factorize_numeric_llt::<f64>(
            &mut self.l_values,
            mat,
            Side::Upper,
            LltRegularization::default(), // no regularization: a pivot <= 0 is an error
            Par::Seq,
            MemStack::new(&mut mem),
            Default::default(),
        );
        match result {
            Ok(_) => {
                self.factorized = true;
                Ok(())
            }
            Err(LltError::NonPositivePivot { index }) => {
                // faer reports the simplicial pivot 1-based and the supernodal one 0-based
                let pivot = match symbolic.raw() {
                    SymbolicCholeskyRaw::Simplicial(_) => index.saturating_sub(1),
                    SymbolicCholeskyRaw::Supernodal(_) => index,
                }
                .min(dim - 1);
                let dof = match symbolic.perm() {
                    Some(p) => p.arrays().0[pivot],
                    None => pivot,
                };
                Err(NotPositiveDefinite {
                    pivot,
                    dim,
                    dof,
                    disc: h.disc_of[dof / 2] as usize,
                })
            }
        }
    }

    /// Solves H dx = rhs for a per-disc field `rhs` (length N; entries of inactive and pinned
    /// discs are ignored) and returns dx per disc (0 on inactive and pinned discs). With
    /// rhs = F (forces, k d) this is the Newton step dx (in d) to the minimum of the local
    /// quadratic model; with rhs = Xi dgamma it is the non-affine linear response.
    /// Cost: two sparse triangular solves, O(nnz(L)). Panics if not factorized.
    pub fn solve(&mut self, rhs: &[Vec2]) -> Vec<Vec2> {
        let mut v = Vec::new();
        self.solve_into(rhs, &mut v, &mut Vec::new());
        v
    }

    /// [`FactorCache::solve`] into `out`, with `dofs` as working memory (no allocation once
    /// both have grown). Timed into [`FactorCache::profile`].
    pub fn solve_into(&mut self, rhs: &[Vec2], out: &mut Vec<Vec2>, dofs: &mut Vec<f64>) {
        assert_eq!(rhs.len(), self.n, "one vector per disc");
        let t = std::time::Instant::now();
        dofs.clear();
        for &d in &self.disc_of {
            let p = rhs[d as usize];
            dofs.push(p.x);
            dofs.push(p.y);
        }
        self.solve_dofs(dofs);
        out.clear();
        out.resize(self.n, Vec2::ZERO);
        for (b, &d) in self.disc_of.iter().enumerate() {
            out[d as usize] = Vec2::new(dofs[2 * b], dofs[2 * b + 1]);
        }
        self.profile.solves += t.elapsed().as_secs_f64();
        self.profile.solve_count += 1;
    }

    /// Overwrites the DOF vector `x` with H^-1 x.
    pub(super) fn solve_dofs(&self, x: &mut [f64]) {
        assert!(
            self.factorized,
            "FactorCache::solve before a successful factorize"
        );
        let dim = self.dim();
        assert_eq!(x.len(), dim);
        if dim == 0 {
            return;
        }
        let symbolic = self.symbolic.as_ref().expect("factorized");
        let llt = LltRef::<'_, usize, f64>::new(symbolic, &self.l_values);
        let mut mem = MemBuffer::new(symbolic.solve_in_place_scratch::<f64>(1, Par::Seq));
        llt.solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(x, dim, 1),
            Par::Seq,
            MemStack::new(&mut mem),
        );
    }
}
