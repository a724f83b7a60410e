//! The configuration: positions, species, box and cumulative strain.

use crate::cell::Cell;
use crate::error::{Error, Result};
use crate::vec2::Vec2;
use serde::{Deserialize, Serialize};

/// The two disc species of the 50:50 mixture (LAMMPS types 1 and 2).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Species {
    /// Radius 0.5 d (LAMMPS type 1).
    Small,
    /// Radius 0.7 d (LAMMPS type 2).
    Large,
}

impl Species {
    /// Radius in units of the small diameter d.
    pub fn radius(self) -> f64 {
        match self {
            Species::Small => 0.5,
            Species::Large => 0.7,
        }
    }

    /// LAMMPS atom type (1 small, 2 large).
    pub fn lammps_type(self) -> u32 {
        match self {
            Species::Small => 1,
            Species::Large => 2,
        }
    }

    /// Species of a LAMMPS atom type.
    pub fn from_lammps_type(t: u32) -> Option<Species> {
        match t {
            1 => Some(Species::Small),
            2 => Some(Species::Large),
            _ => None,
        }
    }
}

/// Largest contact distance of the mixture, 2 * 0.7 d.
pub const MAX_CONTACT: f64 = 1.4;

/// Mean disc area pi (r_s^2 + r_l^2) / 2 of the 50:50 mixture, in d^2.
pub const MEAN_DISC_AREA: f64 = std::f64::consts::PI * (0.25 + 0.49) / 2.0;

/// Total disc area sum_i pi r_i^2 of N/2 small and N/2 large discs.
pub fn disc_area(n: usize) -> f64 {
    let half = (n / 2) as f64;
    std::f64::consts::PI * half * (0.25 + 0.49)
}

/// Positions and species of N discs in a Lees-Edwards box. Disc `i` is LAMMPS atom `id[i]`:
/// `i + 1` until the discs are sorted for locality ([`State::permute`]); everything written
/// out is in id order ([`State::by_id`]).
///
/// Positions are kept near the primary cell (they are wrapped at each neighbor-list build);
/// `image` counts the lattice shifts removed so that [`State::unwrapped`] is continuous in time.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct State {
    /// The box.
    pub cell: Cell,
    /// Positions, in d.
    pub pos: Vec<Vec2>,
    /// Species of each disc.
    pub species: Vec<Species>,
    /// Radii, in d (derived from `species`, stored for the hot loop).
    pub radius: Vec<f64>,
    /// Lattice shifts (m, n) removed by wrapping, in the basis a, b_total (see [`State::unwrapped`]).
    pub image: Vec<[i64; 2]>,
    /// Box flips since the run began (+1 each time the tilt passes 1/2).
    pub flips: i64,
    /// Cumulative shear strain since the run began (not the box tilt, which flips).
    pub strain: f64,
    /// LAMMPS atom id of each disc, a permutation of 1..=N.
    pub id: Vec<u32>,
}

impl State {
    /// A state from positions and species; checks that the box is large enough that no pair
    /// interacts through two images (L >= 2 * 1.4 d).
    pub fn new(cell: Cell, pos: Vec<Vec2>, species: Vec<Species>) -> Result<State> {
        if pos.len() != species.len() {
            return Err(Error::invalid(
                "species",
                species.len(),
                "one species per position",
            ));
        }
        let n = pos.len();
        if n < 2 {
            return Err(Error::invalid("n", n, "need at least 2 discs"));
        }
        let rmax = species.iter().map(|s| s.radius()).fold(0.0, f64::max);
        if cell.lx.min(cell.ly) < 4.0 * rmax {
            return Err(Error::invalid(
                "box",
                format!("{} x {}", cell.lx, cell.ly),
                &format!(
                    "box shorter than twice the largest contact distance ({}): a pair would interact through two images",
                    4.0 * rmax
                ),
            ));
        }
        if pos.iter().any(|p| !(p.x.is_finite() && p.y.is_finite())) {
            return Err(Error::invalid(
                "positions",
                "NaN/inf",
                "positions must be finite",
            ));
        }
        let radius = species.iter().map(|s| s.radius()).collect();
        Ok(State {
            cell,
            pos,
            species,
            radius,
            image: vec![[0, 0]; n],
            flips: 0,
            strain: 0.0,
            id: (1..=n as u32).collect(),
        })
    }

    /// Number of discs N.
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    /// True for an empty state (never, for a valid one).
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// Packing fraction phi = sum pi r^2 / A.
    pub fn packing_fraction(&self) -> f64 {
        let a: f64 = self
            .radius
            .iter()
            .map(|r| std::f64::consts::PI * r * r)
            .sum();
        a / self.cell.area()
    }

    /// Affine simple shear by `dgamma`: x += dgamma * y for every disc, tilt += dgamma, with a
    /// box flip when the tilt passes 1/2. Returns true if the box flipped.
    pub fn shear_affine(&mut self, dgamma: f64) -> bool {
        for p in &mut self.pos {
            p.x += dgamma * p.y;
        }
        self.strain += dgamma;
        let flip = self.cell.shear(dgamma);
        self.flips += flip;
        flip != 0
    }

    /// Wraps every position into the primary cell, recording the shifts in `image`.
    pub fn wrap(&mut self) {
        let cell = self.cell;
        for (p, im) in self.pos.iter_mut().zip(&mut self.image) {
            let (w, m, n) = cell.wrap(*p);
            if m != 0 || n != 0 {
                *p = w;
                // p -= m a + n b_box with b_box = b_total - flips a (see `unwrapped`)
                im[1] += n as i64;
                im[0] += m as i64 - n as i64 * self.flips;
            }
        }
    }

    /// Unwrapped positions: continuous in time under shear, flips and wrapping.
    ///
    /// r_u = r + n b_total + m a, with a = (lx, 0) and b_total = ((tilt + flips) ly, ly), the
    /// lattice vector that the affine shear carries along. Between two strains g1 < g2 the
    /// non-affine displacement is u = r_u(g2) - r_u(g1) - (g2 - g1) y_u(g1) x_hat.
    pub fn unwrapped(&self) -> Vec<Vec2> {
        let c = &self.cell;
        let bx = (c.tilt + self.flips as f64) * c.ly;
        self.pos
            .iter()
            .zip(&self.image)
            .map(|(p, im)| {
                let (m, n) = (im[0] as f64, im[1] as f64);
                Vec2::new(p.x + n * bx + m * c.lx, p.y + n * c.ly)
            })
            .collect()
    }

    /// Reorders the discs: disc `order[k]` becomes disc k (`order` a permutation of 0..N),
    /// each keeping its atom id.
    pub fn permute(&mut self, order: &[u32]) {
        assert_eq!(order.len(), self.len(), "a permutation of the discs");
        fn apply<T: Copy>(v: &mut Vec<T>, order: &[u32]) {
            *v = order.iter().map(|&k| v[k as usize]).collect();
        }
        apply(&mut self.pos, order);
        apply(&mut self.species, order);
        apply(&mut self.radius, order);
        apply(&mut self.image, order);
        apply(&mut self.id, order);
    }

    /// The disc indices in increasing atom id: the order of every output.
    pub fn by_id(&self) -> Vec<usize> {
        let mut k = vec![0usize; self.len()];
        for (i, &id) in self.id.iter().enumerate() {
            k[id as usize - 1] = i;
        }
        k
    }

    /// A per-disc array `v` (in disc order) rearranged in atom-id order.
    pub fn in_id_order<T: Copy>(&self, v: &[T]) -> Vec<T> {
        assert_eq!(v.len(), self.len(), "one value per disc");
        self.by_id().into_iter().map(|i| v[i]).collect()
    }

    /// Positions wrapped into the primary cell, without touching the state (for output).
    pub fn wrapped_positions(&self) -> Vec<Vec2> {
        self.pos.iter().map(|p| self.cell.wrap(*p).0).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two_species(n: usize) -> Vec<Species> {
        (0..n)
            .map(|i| {
                if i < n / 2 {
                    Species::Small
                } else {
                    Species::Large
                }
            })
            .collect()
    }

    #[test]
    fn rejects_a_box_smaller_than_two_contact_distances() {
        let c = Cell::new(2.7, 2.7, 0.0).unwrap();
        let e = State::new(c, vec![Vec2::ZERO, Vec2::new(1.0, 1.0)], two_species(2)).unwrap_err();
        assert!(e.to_string().contains("two images"), "{e}");
        let c = Cell::new(2.8, 2.8, 0.0).unwrap();
        assert!(State::new(c, vec![Vec2::ZERO, Vec2::new(1.0, 1.0)], two_species(2)).is_ok());
    }

    #[test]
    fn unwrapped_positions_are_continuous_across_wraps_and_flips() {
        let c = Cell::new(5.0, 5.0, 0.45).unwrap();
        let pos = vec![Vec2::new(4.9, 4.95), Vec2::new(0.1, 0.05)];
        let mut s = State::new(c, pos, two_species(2)).unwrap();
        let mut prev = s.unwrapped();
        for step in 0..40 {
            let dg = 0.01;
            // affine image of the previous unwrapped positions
            let want: Vec<Vec2> = prev
                .iter()
                .map(|p| Vec2::new(p.x + dg * p.y, p.y))
                .collect();
            s.shear_affine(dg);
            // a small non-affine kick pushes disc 0 across the top and disc 1 across the bottom
            s.pos[0].y += 0.01;
            s.pos[1].y -= 0.01;
            if step % 3 == 0 {
                s.wrap();
            }
            let now = s.unwrapped();
            assert!(
                (now[0] - (want[0] + Vec2::new(0.0, 0.01))).norm() < 1e-9,
                "step {step}"
            );
            assert!(
                (now[1] - (want[1] - Vec2::new(0.0, 0.01))).norm() < 1e-9,
                "step {step}"
            );
            prev = now;
        }
        assert_eq!(s.flips, 1);
        assert!((s.strain - 0.4).abs() < 1e-12);
    }
}
