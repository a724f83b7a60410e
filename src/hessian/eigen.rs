//! The lowest eigenvalue of a factorized Hessian, by inverse iteration on the factor cache.

use super::FactorCache;

/// Relative tolerance of the inverse iteration of [`lowest_eigenvalue`] and
/// [`lowest_nontrivial_eigenvalue`].
const EIG_TOL: f64 = 1e-7;
/// Iteration cap of the inverse iteration.
const EIG_MAX_ITER: usize = 20_000;
/// Consecutive iterations that must meet the stopping rule.
const EIG_CONFIRM: usize = 3;
/// Fewest iterations of the inverse iteration.
const EIG_MIN_ITER: usize = 6;

/// Deterministic start vector: a fixed pseudo-random sequence (splitmix64), mean-free.
fn start_vector(dim: usize) -> Vec<f64> {
    let mut z: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut v: Vec<f64> = (0..dim)
        .map(|_| {
            z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut x = z;
            x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            x ^= x >> 31;
            (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        })
        .collect();
    let norm = v.iter().map(|a| a * a).sum::<f64>().sqrt();
    v.iter_mut().for_each(|a| *a /= norm);
    v
}

/// Inverse iteration x <- A^+ x / |.| for a PSD operator `apply_inv` on (a subspace of) R^dim,
/// with the Rayleigh quotient of A at y = A^+ x, theta = (x . y) / (y . y) (no product with A
/// needed, since A y = x on the subspace). theta decreases monotonically to the lowest
/// eigenvalue, its change delta_k shrinking by rho = (lambda_1 / lambda_2)^2 per iteration
/// once the higher modes have died out. Stops when the geometrically extrapolated remaining
/// change delta_k rho / (1 - rho) (rho estimated as delta_k / delta_(k-1)) is below
/// `EIG_TOL` theta, or delta_k is at rounding level, on `EIG_CONFIRM` consecutive iterations
/// and not before `EIG_MIN_ITER`: early ratios mix the fast decay of the high modes with the
/// slow one of lambda_2 and can look converged when they are not.
fn inverse_iteration(
    mut x: Vec<f64>,
    mut apply_inv: impl FnMut(&[f64]) -> Vec<f64>,
) -> (f64, usize) {
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(p, q)| p * q).sum::<f64>();
    let mut theta = f64::INFINITY;
    let mut delta_old = f64::NAN;
    let mut hits = 0;
    for it in 1..=EIG_MAX_ITER {
        let y = apply_inv(&x);
        let yy = dot(&y, &y);
        let t = dot(&x, &y) / yy;
        let norm = yy.sqrt();
        x = y.into_iter().map(|a| a / norm).collect();
        let delta = theta - t;
        theta = t;
        let rho = delta / delta_old;
        delta_old = delta;
        let done = delta <= 4.0 * f64::EPSILON * theta
            || (rho > 0.0 && rho < 1.0 && delta * rho / (1.0 - rho) <= EIG_TOL * theta);
        hits = if done { hits + 1 } else { 0 };
        if hits >= EIG_CONFIRM && it >= EIG_MIN_ITER {
            return (theta, it);
        }
    }
    (theta, EIG_MAX_ITER)
}

/// The lowest eigenvalue, in k, of the pinned, rattler-free Hessian held factorized by
/// `solver` (after [`FactorCache::factorize`] or [`super::shear_modulus`]), by inverse iteration
/// with shift 0 from a fixed pseudo-random start vector. NaN if H has no DOF.
///
/// Returns a Rayleigh quotient, so an upper bound of the true value, converged to ~1e-7
/// relative (see the stopping rule of the private `inverse_iteration`; checked against a
/// dense eigensolver to ~1e-7).
///
/// Beware: pinning a disc makes the two translations of the other discs *almost* free, held
/// only through the pinned disc's contacts, like a point force in a 2D elastic sheet. That
/// leaves a spurious soft mode that falls with N, its prefactor set by the pinned disc's
/// neighbourhood: at minima of phi = 0.9 this pinned value is 3.8e-4, 4.3e-4 and 9.7e-6 at
/// N = 256, 900 and 10^4, against 1.4e-2, 2.4e-3 and 7.2e-4 for the lowest physical mode. It is positive exactly when the network is a strict minimum, but it is no
/// measure of how close to an instability the network is; use
/// [`lowest_nontrivial_eigenvalue`] for that. (By Cauchy interlacing it lies between 0 and
/// the lowest non-trivial eigenvalue of the unpinned Hessian.)
///
/// Cost: one solve (two triangular solves, O(nnz(L))) per iteration, at least 6; the count
/// grows like 1 / ln(lambda_2 / lambda_1) (6 to 15 on the minima tested), capped at 20000.
/// At N = 10^4, ~20 ms. Panics if `solver` is not factorized.
pub fn lowest_eigenvalue(solver: &FactorCache) -> f64 {
    lowest_eigenvalue_iter(solver).0
}

/// [`lowest_eigenvalue`] and its iteration count.
pub(crate) fn lowest_eigenvalue_iter(solver: &FactorCache) -> (f64, usize) {
    assert!(
        solver.factorized,
        "lowest_eigenvalue needs a factorized solver"
    );
    let dim = solver.dim();
    if dim == 0 {
        return (f64::NAN, 0);
    }
    inverse_iteration(start_vector(dim), |x| {
        let mut y = x.to_vec();
        solver.solve_dofs(&mut y);
        y
    })
}

/// The lowest eigenvalue, in k, of the *unpinned* rattler-free Hessian on the subspace
/// orthogonal to the two rigid translations: its lowest non-trivial eigenvalue, the stiffness
/// of the softest vibrational mode, independent of the pinned disc. From the pinned
/// factorization held by `solver`. NaN if H has no DOF.
///
/// For x orthogonal to the translations, H^+ x is the pinned solve (with the pinned disc's
/// displacement 0) projected orthogonally to the translations, so inverse iteration runs on
/// that operator over all 2 x active DOFs. Same accuracy and stopping rule as
/// [`lowest_eigenvalue`]; the gap to the next mode is usually smaller, so it takes more
/// iterations (10 to 94 on the minima tested; ~0.2 s at N = 10^4). Panics if `solver` is not
/// factorized.
pub fn lowest_nontrivial_eigenvalue(solver: &FactorCache) -> f64 {
    lowest_nontrivial_eigenvalue_iter(solver).0
}

/// [`lowest_nontrivial_eigenvalue`] and its iteration count.
pub(crate) fn lowest_nontrivial_eigenvalue_iter(solver: &FactorCache) -> (f64, usize) {
    lowest_nontrivial_eigenvalue_from(solver, None)
}

/// [`lowest_nontrivial_eigenvalue`] and its iteration count, on the contact network of the
/// cache (the discs flagged `network`; the shifted rattler blocks are decoupled from it and
/// left out), from a start vector that mixes the per-disc field `hint` (e.g. the non-affine
/// velocity H^+ Xi, dominated by the softest mode as it goes soft) with the fixed
/// pseudo-random one. A function of the factor and `hint` only: the same bits on a resume.
pub fn lowest_nontrivial_eigenvalue_from(
    solver: &FactorCache,
    hint: Option<&[crate::vec2::Vec2]>,
) -> (f64, usize) {
    assert!(
        solver.factorized,
        "lowest_nontrivial_eigenvalue needs a factorized solver"
    );
    let nb = solver.disc_of.len();
    if nb == 0 {
        return (f64::NAN, 0);
    }
    // full vector: block 0 = pinned disc, then the DOF blocks; only network blocks count
    let net: Vec<bool> = std::iter::once(true)
        .chain(solver.disc_of.iter().map(|&d| solver.network[d as usize]))
        .collect();
    let m = net.iter().filter(|&&a| a).count() as f64;
    let project = |v: &mut [f64]| {
        let (mut sx, mut sy) = (0.0, 0.0);
        for b in 0..=nb {
            if net[b] {
                sx += v[2 * b];
                sy += v[2 * b + 1];
            }
        }
        for b in 0..=nb {
            if net[b] {
                v[2 * b] -= sx / m;
                v[2 * b + 1] -= sy / m;
            } else {
                v[2 * b] = 0.0;
                v[2 * b + 1] = 0.0;
            }
        }
    };
    let mut x = start_vector(2 * (nb + 1));
    if let Some(h) = hint {
        let mut y = vec![0.0; x.len()];
        for (b, &d) in solver.disc_of.iter().enumerate() {
            y[2 * b + 2] = h[d as usize].x;
            y[2 * b + 3] = h[d as usize].y;
        }
        project(&mut y);
        let ny = y.iter().map(|a| a * a).sum::<f64>().sqrt();
        if ny > 0.0 && ny.is_finite() {
            // mostly the hint, with every mode present
            for (a, b) in x.iter_mut().zip(&y) {
                *a = 0.1 * *a + b / ny;
            }
        }
    }
    project(&mut x);
    let norm = x.iter().map(|a| a * a).sum::<f64>().sqrt();
    x.iter_mut().for_each(|a| *a /= norm);
    let mut r = Vec::with_capacity(2 * nb);
    inverse_iteration(x, |x| {
        let mut y = vec![0.0; x.len()];
        r.clear();
        r.extend_from_slice(&x[2..]);
        solver.solve_dofs(&mut r);
        y[2..].copy_from_slice(&r);
        project(&mut y);
        y
    })
}
