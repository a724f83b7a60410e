//! The Lees-Edwards box: lengths, tilt strain, minimum image, wrapping and the flip.
//!
//! The box spans `[0, lx) x [0, ly)` with its origin at (0, 0). Its lattice vectors are
//! `a = (lx, 0)` and `b = (tilt * ly, ly)`, where `tilt` is a *strain* (LAMMPS's `xy` divided
//! by `ly`). Shearing about y = 0 agrees with LAMMPS `change_box ... remap`, which shears
//! about `ylo = 0`.

use crate::error::Error;
use crate::vec2::Vec2;
use serde::{Deserialize, Serialize};

/// Largest tilt strain before the box flips to the equivalent lattice `tilt - 1`.
pub const MAX_TILT: f64 = 0.5;

/// A periodic, possibly sheared, 2D box.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    /// Box length along x, in d.
    pub lx: f64,
    /// Box length along y, in d.
    pub ly: f64,
    /// Tilt strain gamma_box = xy / ly, kept in [-1/2, 1/2] by flipping.
    pub tilt: f64,
}

/// Non-affine displacement u = r_after - r_before - dgamma y_before x_hat of a disc over a
/// simple-shear strain step dgamma along x, from unwrapped positions, in d.
#[inline]
pub fn nonaffine_displacement(before: Vec2, after: Vec2, dgamma: f64) -> Vec2 {
    Vec2::new(after.x - before.x - dgamma * before.y, after.y - before.y)
}

impl Cell {
    /// A box of lengths `lx` x `ly` and tilt strain `tilt`.
    pub fn new(lx: f64, ly: f64, tilt: f64) -> Result<Cell, Error> {
        for (field, v) in [("lx", lx), ("ly", ly)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::invalid(
                    field,
                    v,
                    "box lengths must be positive and finite",
                ));
            }
        }
        if !(tilt.is_finite() && tilt.abs() <= MAX_TILT + 1e-12) {
            return Err(Error::invalid(
                "tilt",
                tilt,
                "the tilt strain xy/ly must lie in [-1/2, 1/2]",
            ));
        }
        Ok(Cell { lx, ly, tilt })
    }

    /// Box area A = lx * ly (the shear does not change it).
    pub fn area(&self) -> f64 {
        self.lx * self.ly
    }

    /// LAMMPS's tilt factor `xy`, a length.
    pub fn tilt_length(&self) -> f64 {
        self.tilt * self.ly
    }

    /// Perpendicular width of the box across its slanted sides: lx / sqrt(1 + tilt^2).
    pub fn min_width(&self) -> f64 {
        (self.lx / (1.0 + self.tilt * self.tilt).sqrt()).min(self.ly)
    }

    /// Minimum-image of a separation vector `d`. Exact for every |d| < min(lx, ly)/2 at
    /// any tilt: the y image is chosen first, then x in the sheared frame.
    #[inline(always)]
    pub fn min_image(&self, d: Vec2) -> Vec2 {
        let ny = (d.y / self.ly).round();
        let dy = d.y - ny * self.ly;
        let dx = d.x - ny * self.tilt * self.ly;
        Vec2::new(dx - self.lx * (dx / self.lx).round(), dy)
    }

    /// The lattice vector m a + n b for an image `[m, n]`.
    #[inline(always)]
    pub fn lattice_shift(&self, [m, n]: [i8; 2]) -> Vec2 {
        let (m, n) = (m as f64, n as f64);
        Vec2::new(m * self.lx + n * (self.tilt * self.ly), n * self.ly)
    }

    /// The separation r_j - r_i + m a + n b of a neighbor-list pair with image `[m, n]`. Every
    /// pair loop (forces, contacts, Hessian) uses this one expression, so they agree to the
    /// bit on which pairs are in contact.
    #[inline(always)]
    pub fn separation(&self, ri: Vec2, rj: Vec2, image: [i8; 2]) -> Vec2 {
        rj - ri + self.lattice_shift(image)
    }

    /// Fractional coordinates (s, t) of `p` in the lattice basis: p = s a + t b.
    #[inline]
    pub fn fractional(&self, p: Vec2) -> (f64, f64) {
        let t = p.y / self.ly;
        ((p.x - self.tilt * p.y) / self.lx, t)
    }

    /// Wraps `p` into the primary cell. Returns the wrapped point and the lattice shifts
    /// `(m, n)` subtracted, p_wrapped = p - m a - n b.
    #[inline]
    pub fn wrap(&self, p: Vec2) -> (Vec2, i32, i32) {
        let n = (p.y / self.ly).floor();
        let y = p.y - n * self.ly;
        let x = p.x - n * self.tilt * self.ly;
        let m = ((x - self.tilt * y) / self.lx).floor();
        (Vec2::new(x - m * self.lx, y), m as i32, n as i32)
    }

    /// Adds `dgamma` to the tilt strain and flips the box (tilt -= 1 or += 1) when it leaves
    /// [-1/2, 1/2]. Discs do not move at a flip: both boxes tile the same lattice.
    /// Returns +1 or -1 for a flip, 0 otherwise.
    pub fn shear(&mut self, dgamma: f64) -> i64 {
        self.tilt += dgamma;
        if self.tilt > MAX_TILT {
            self.tilt -= 1.0;
            1
        } else if self.tilt < -MAX_TILT {
            self.tilt += 1.0;
            -1
        } else {
            0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brute_min_image(c: &Cell, d: Vec2) -> Vec2 {
        let mut best = d;
        let n0 = -(d.y / c.ly).round() as i64;
        for n in n0 - 2..=n0 + 2 {
            let m0 = -((d.x + n as f64 * c.tilt * c.ly) / c.lx).round() as i64;
            for m in m0 - 2..=m0 + 2 {
                let e = Vec2::new(
                    d.x + m as f64 * c.lx + n as f64 * c.tilt * c.ly,
                    d.y + n as f64 * c.ly,
                );
                if e.norm2() < best.norm2() {
                    best = e;
                }
            }
        }
        best
    }

    #[test]
    fn min_image_matches_brute_force_for_short_vectors_at_every_tilt() {
        use proptest::prelude::*;
        proptest!(|(tilt in -0.5f64..=0.5, x in -100.0f64..100.0, y in -100.0f64..100.0,
                    rx in -2.9f64..2.9, ry in -2.9f64..2.9)| {
            let c = Cell::new(6.0, 6.0, tilt).unwrap();
            // a short vector (|r| < 3 = L/2) shifted by an arbitrary lattice image
            let r = Vec2::new(rx, ry);
            prop_assume!(r.norm() < 2.95);
            let (nm, nn) = ((x / 6.0).round(), (y / 6.0).round());
            let d = Vec2::new(r.x + nm * 6.0 + nn * tilt * 6.0, r.y + nn * 6.0);
            let got = c.min_image(d);
            let want = brute_min_image(&c, d);
            prop_assert!((got - want).norm() < 1e-9, "{got:?} vs {want:?}");
            prop_assert!((got - r).norm() < 1e-9);
        });
    }

    #[test]
    fn flip_keeps_the_lattice() {
        let mut c = Cell::new(10.0, 10.0, 0.49995).unwrap();
        let d = Vec2::new(3.0, 4.2);
        let before = c.min_image(d + Vec2::new(c.tilt * c.ly, c.ly));
        assert_eq!(c.shear(1e-4), 1);
        assert!((c.tilt - (0.50005 - 1.0)).abs() < 1e-12);
        // the same physical separation plus the new b vector maps to the same minimum image
        let after = c.min_image(d + Vec2::new(c.tilt * c.ly, c.ly));
        assert!((before - after).norm() < 1e-12);
        assert_eq!(c.shear(-1e-4), -1);
    }

    #[test]
    fn wrap_returns_shifts() {
        let c = Cell::new(10.0, 8.0, 0.3).unwrap();
        let p = Vec2::new(-23.0, 17.5);
        let (w, m, n) = c.wrap(p);
        let (s, t) = c.fractional(w);
        assert!((0.0..1.0).contains(&s) && (0.0..1.0).contains(&t));
        let back = w + Vec2::new(m as f64 * c.lx + n as f64 * c.tilt * c.ly, n as f64 * c.ly);
        assert!((back - p).norm() < 1e-12);
    }
}
