//! The one pair kernel: the separation and the contact test of a neighbor-list pair, shared
//! by the force pass (with MD damping fused in), the contact network, the Hessian assembly
//! and the moduli. Because every consumer goes through [`PairView::contact`], they agree on
//! which pairs touch and on r_ij bit for bit, by construction.

use crate::cell::Cell;
use crate::neighbor::Neighbors;
use crate::potential::PairPotential;
use crate::state::State;
use crate::vec2::Vec2;

/// A configuration as the pair kernel sees it: positions and radii (in d), the box, and the
/// candidate pairs of its neighbor list.
#[derive(Clone, Copy, Debug)]
pub struct PairView<'a> {
    /// Positions, in d.
    pub pos: &'a [Vec2],
    /// Radii, in d.
    pub radius: &'a [f64],
    /// The Lees-Edwards box.
    pub cell: &'a Cell,
    /// Candidate pairs and their lattice images.
    pub neighbors: &'a Neighbors,
}

/// A pair of the list in contact: 0 < r < r_c.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    /// Index of the pair in the neighbor list.
    pub pair: usize,
    /// First disc (i < j in list order).
    pub i: usize,
    /// Second disc.
    pub j: usize,
    /// Lattice image (m, n) of the pair.
    pub image: [i8; 2],
    /// Separation r_ij = r_j - r_i + m a + n b ([`Cell::separation`]), in d.
    pub d: Vec2,
    /// Distance r = |r_ij|, in d.
    pub r: f64,
    /// Contact distance r_c = r_i + r_j, in d.
    pub rc: f64,
}

impl<'a> PairView<'a> {
    /// The view of `pos`, `radius`, `cell` and the pairs of `neighbors`.
    pub fn new(
        pos: &'a [Vec2],
        radius: &'a [f64],
        cell: &'a Cell,
        neighbors: &'a Neighbors,
    ) -> PairView<'a> {
        assert_eq!(pos.len(), radius.len(), "one radius per disc");
        PairView {
            pos,
            radius,
            cell,
            neighbors,
        }
    }

    /// The view of a state and its neighbor list.
    pub fn of(state: &'a State, neighbors: &'a Neighbors) -> PairView<'a> {
        PairView::new(&state.pos, &state.radius, &state.cell, neighbors)
    }

    /// Number of candidate pairs.
    pub fn len(&self) -> usize {
        self.neighbors.pairs.len()
    }

    /// True if the list has no pairs.
    pub fn is_empty(&self) -> bool {
        self.neighbors.pairs.is_empty()
    }

    /// The discs (i, j) of pair `k`.
    #[inline(always)]
    pub fn ends(&self, k: usize) -> (usize, usize) {
        let [i, j] = self.neighbors.pairs[k];
        (i as usize, j as usize)
    }

    /// Pair `k` if it is in contact: r^2 < r_c^2 and r^2 > 0 (the one contact test).
    #[inline(always)]
    pub fn contact(&self, k: usize) -> Option<Contact> {
        let (i, j) = self.ends(k);
        let image = self.neighbors.images[k];
        let d = self.cell.separation(self.pos[i], self.pos[j], image);
        let rc = self.radius[i] + self.radius[j];
        let r2 = d.norm2();
        if r2 < rc * rc && r2 > 0.0 {
            Some(Contact {
                pair: k,
                i,
                j,
                image,
                d,
                r: r2.sqrt(),
                rc,
            })
        } else {
            None
        }
    }

    /// Calls `f(i, j, contact)` for every pair of the list in order, with `contact` None for
    /// the pairs not in contact.
    #[inline]
    pub fn for_each_pair<F: FnMut(usize, usize, Option<Contact>)>(&self, mut f: F) {
        for k in 0..self.len() {
            let (i, j) = self.ends(k);
            f(i, j, self.contact(k));
        }
    }

    /// Calls `f` for every contact among the pairs `range` of the list, in list order.
    #[inline(always)]
    pub fn for_each_contact_in<F: FnMut(Contact)>(&self, range: std::ops::Range<usize>, mut f: F) {
        for k in range {
            if let Some(c) = self.contact(k) {
                f(c);
            }
        }
    }

    /// Calls `f` for every contact of the list, in list order.
    #[inline]
    pub fn for_each_contact<F: FnMut(Contact)>(&self, f: F) {
        self.for_each_contact_in(0..self.len(), f)
    }

    /// The contacts (i, j) in list order.
    pub fn contact_pairs(&self) -> Vec<[u32; 2]> {
        let mut out = Vec::new();
        self.for_each_contact(|c| out.push(self.neighbors.pairs[c.pair]));
        out
    }
}

/// Energy V(r), in k d^2, and force on j, f = (-dV/dr) r_ij / r, in k d, of one contact (the
/// force on i is -f).
#[inline(always)]
pub fn pair_force<P: PairPotential>(potential: &P, c: &Contact) -> (f64, Vec2) {
    (
        potential.energy(c.r, c.rc),
        c.d * (potential.force(c.r, c.rc) / c.r),
    )
}

/// The 2x2 Hessian block of one contact, K = V'' n n^T + (V'/r)(I - n n^T) with
/// n = r_ij / r, V' = dV/dr = -force and V'' = stiffness, as (K_xx, K_xy, K_yy), in k.
#[inline(always)]
pub fn pair_block<P: PairPotential>(potential: &P, c: &Contact) -> [f64; 3] {
    let (d, r, rc) = (c.d, c.r, c.rc);
    let s = potential.stiffness(r, rc);
    let t = -potential.force(r, rc) / r; // V'/r
    let (nx, ny) = (d.x / r, d.y / r);
    [
        s * nx * nx + t * (1.0 - nx * nx),
        (s - t) * nx * ny,
        s * ny * ny + t * (1.0 - ny * ny),
    ]
}
