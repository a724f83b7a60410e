//! Pair potentials. One generic trait, used statically in the force loop.

use serde::{Deserialize, Serialize};

/// A contact pair potential V(r; r_c) that vanishes for r >= r_c, with r_c = r_i + r_j.
pub trait PairPotential: Copy + Send + Sync {
    /// Energy V(r), in k d^2, for a pair at distance `r` with contact distance `rc` (r < rc).
    fn energy(&self, r: f64, rc: f64) -> f64;
    /// Magnitude of the repulsive force -dV/dr, in k d, at distance `r < rc`.
    fn force(&self, r: f64, rc: f64) -> f64;
    /// Stiffness d^2V/dr^2, in k, at distance `r < rc` (for the Hessian).
    fn stiffness(&self, r: f64, rc: f64) -> f64;
    /// A typical contact stiffness d^2V/dr^2, in k, for preconditioners and the MD time step:
    /// the stiffness at the reference overlap r_c - r = [`REFERENCE_OVERLAP`] (2k for the
    /// harmonic potential, at any overlap).
    fn contact_stiffness(&self) -> f64 {
        self.stiffness(1.0 - REFERENCE_OVERLAP, 1.0)
    }
}

/// The reference overlap h_ref = r_c - r = 0.01 d of [`PairPotential::contact_stiffness`].
///
/// A Hertzian contact has zero stiffness at contact (V'' ~ h^(1/2)), so a typical stiffness
/// needs a typical overlap. 0.01 d is about the mean overlap of the paper's densest states
/// (harmonic pressures up to ~1e-2 k at phi = 0.9, with h ~ p d / k) and an upper end for
/// states near jamming: a time step that resolves a contact at h_ref resolves the softer,
/// shallower contacts too (the Hertzian contact time grows as h^(-1/4)).
pub const REFERENCE_OVERLAP: f64 = 0.01;

/// The paper's eq. (1): V(r) = k (r - r_c)^2 for r < r_c (LAMMPS `pair_style harmonic/cut`).
///
/// ```
/// use jamflow::potential::{Harmonic, PairPotential};
/// let h = Harmonic::default();
/// assert_eq!(h.energy(0.75, 1.0), 0.0625); // k (r - r_c)^2 = (1/4)^2
/// assert_eq!(h.force(0.75, 1.0), 0.5); // 2 k (r_c - r)
/// assert_eq!(h.stiffness(0.75, 1.0), 2.0);
/// assert_eq!(h.contact_stiffness(), 2.0);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Harmonic {
    /// Spring constant k, in k d^2 / d^2 (1 in reduced units).
    pub k: f64,
}

impl Default for Harmonic {
    fn default() -> Self {
        Harmonic { k: 1.0 }
    }
}

impl PairPotential for Harmonic {
    #[inline(always)]
    fn energy(&self, r: f64, rc: f64) -> f64 {
        let h = rc - r;
        self.k * h * h
    }

    #[inline(always)]
    fn force(&self, r: f64, rc: f64) -> f64 {
        2.0 * self.k * (rc - r)
    }

    #[inline(always)]
    fn stiffness(&self, _r: f64, _rc: f64) -> f64 {
        2.0 * self.k
    }

    fn contact_stiffness(&self) -> f64 {
        2.0 * self.k
    }
}

/// The Hertzian contact V(r) = k (r_c - r)^(5/2) for r < r_c.
///
/// The same unnormalized form as [`Harmonic`] with the other standard exponent. O'Hern et
/// al. (PRE 68, 011306, 2003) write V = (eps/alpha) (1 - r/sigma)^alpha with alpha = 5/2;
/// that is this form with k = eps / (alpha sigma^alpha), a factor that differs per pair type
/// (sigma = r_c). LAMMPS: `pair_style lepton` with `k*(rc-r)^2.5` per pair type.
///
/// ```
/// use jamflow::potential::{Hertzian, PairPotential};
/// let h = Hertzian::default();
/// assert_eq!(h.energy(0.75, 1.0), 0.03125); // k (r_c - r)^(5/2) = (1/4)^(5/2) = 1/32
/// assert_eq!(h.force(0.75, 1.0), 0.3125); // (5/2) k (r_c - r)^(3/2) = 5/16
/// assert_eq!(h.stiffness(0.75, 1.0), 1.875); // (15/4) k (r_c - r)^(1/2)
/// assert!((h.contact_stiffness() - 0.375).abs() < 1e-15); // (15/4) k sqrt(0.01)
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Hertzian {
    /// Prefactor k, in k d^2 / d^(5/2) (1 in reduced units).
    pub k: f64,
}

impl Default for Hertzian {
    fn default() -> Self {
        Hertzian { k: 1.0 }
    }
}

impl PairPotential for Hertzian {
    #[inline(always)]
    fn energy(&self, r: f64, rc: f64) -> f64 {
        let h = rc - r;
        self.k * h * h * h.sqrt()
    }

    #[inline(always)]
    fn force(&self, r: f64, rc: f64) -> f64 {
        let h = rc - r;
        2.5 * self.k * h * h.sqrt()
    }

    #[inline(always)]
    fn stiffness(&self, r: f64, rc: f64) -> f64 {
        3.75 * self.k * (rc - r).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn force_and_stiffness_are_derivatives_of_the_energy() {
        let h = Harmonic { k: 1.7 };
        let (rc, h_fd) = (1.2, 1e-6);
        for r in [0.6, 0.9, 1.1, 1.19] {
            let f_fd = -(h.energy(r + h_fd, rc) - h.energy(r - h_fd, rc)) / (2.0 * h_fd);
            // central difference of a quadratic is exact up to rounding ~ eps * V / h
            assert!((f_fd - h.force(r, rc)).abs() < 1e-9);
            let k_fd = -(h.force(r + h_fd, rc) - h.force(r - h_fd, rc)) / (2.0 * h_fd);
            assert!((k_fd - h.stiffness(r, rc)).abs() < 1e-8);
        }
        assert_eq!(h.contact_stiffness(), h.stiffness(1.0, 1.0));
    }

    #[test]
    fn hertzian_force_and_stiffness_are_derivatives_of_the_energy() {
        let p = Hertzian { k: 1.7 };
        let (rc, d) = (1.2, 1e-6);
        for r in [0.6, 0.9, 1.1, 1.19] {
            // central differences: truncation (d^2/6) V''' ~ 1e-12 plus rounding eps V / d
            let f_fd = -(p.energy(r + d, rc) - p.energy(r - d, rc)) / (2.0 * d);
            let f = p.force(r, rc);
            assert!((f_fd - f).abs() < 1e-9, "r = {r}: {f_fd} vs {f}");
            let k_fd = -(p.force(r + d, rc) - p.force(r - d, rc)) / (2.0 * d);
            let k = p.stiffness(r, rc);
            assert!((k_fd - k).abs() < 1e-8, "r = {r}: {k_fd} vs {k}");
        }
        // the closed forms (rc - r)^(5/2), (5/2) (rc - r)^(3/2), (15/4) (rc - r)^(1/2)
        let h: f64 = 1.2 - 0.9;
        assert!((p.energy(0.9, rc) - 1.7 * h.powf(2.5)).abs() < 1e-15);
        assert!((p.force(0.9, rc) - 1.7 * 2.5 * h.powf(1.5)).abs() < 1e-15);
        assert!((p.stiffness(0.9, rc) - 1.7 * 3.75 * h.sqrt()).abs() < 1e-15);
        // energy, force and stiffness all vanish at contact
        assert_eq!(p.energy(rc, rc), 0.0);
        assert_eq!(p.force(rc, rc), 0.0);
        assert_eq!(p.stiffness(rc, rc), 0.0);
        let kc = p.contact_stiffness();
        assert!((kc - 1.7 * 3.75 * 0.1).abs() < 1e-14, "{kc}");
    }
}
