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
    /// A typical contact stiffness, in k: the scale of the preconditioners (rattlers,
    /// discs without contacts). Harmonic: V'' = 2k.
    fn contact_stiffness(&self) -> f64;
}

/// The paper's eq. (1): V(r) = k (r - r_c)^2 for r < r_c (LAMMPS `pair_style harmonic/cut`).
///
/// ```
/// use jamflow::potential::{Harmonic, PairPotential};
/// let h = Harmonic::default();
/// assert_eq!(h.energy(0.75, 1.0), 0.0625); // k (r - r_c)^2 = (1/4)^2
/// assert_eq!(h.force(0.75, 1.0), 0.5); // 2 k (r_c - r)
/// assert_eq!(h.stiffness(0.75, 1.0), 2.0);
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
    }
}
