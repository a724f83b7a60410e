//! Verlet neighbor list with a skin, built from a cell list in the sheared frame.
//!
//! The list holds every pair (i < j) closer than r_c,ij + skin at build time, sorted by i,
//! with the lattice image (m, n) of j that is nearest to i: the separation is then
//! r_j - r_i + m a + n b without any rounding in the force loop. Positions move continuously
//! between builds, so the image stays the physical one; a box flip changes b, so it forces a
//! rebuild.
//! It stays valid while no pair outside it can have come into contact. For a disc's
//! displacement d_i = r_i - r_i^0 - (gamma - gamma^0) y_i^0 x_hat relative to the affine image
//! of its position at the build, a pair's separation changes by A r_ij^0 - r_ij^0 + d_j - d_i
//! with A the affine map; |A v| >= (1 - |dgamma|) |v|, so the list is valid while
//! 2 max|d_i| + |gamma - gamma^0| (r_c,max + skin) < skin.

use crate::state::{State, MAX_CONTACT};
use crate::vec2::Vec2;
use serde::{Deserialize, Serialize};

/// Neighbor-list settings.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NeighborParams {
    /// Skin distance beyond the contact distance, in d (LAMMPS `neighbor 0.3 bin` in lj units).
    pub skin: f64,
}

impl Default for NeighborParams {
    fn default() -> Self {
        NeighborParams { skin: 0.3 }
    }
}

/// A half Verlet list and the reference it was built from.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Neighbors {
    /// Candidate pairs (i, j), i < j, sorted.
    pub pairs: Vec<[u32; 2]>,
    /// Lattice image (m, n) of each pair: r_ij = r_j - r_i + m a + n b.
    pub images: Vec<[i8; 2]>,
    /// Pairs incident to each disc, CSR: disc k's entries are
    /// `incident[incident_start[k]..incident_start[k + 1]]`, each `2 p + s` for pair p with
    /// s = 0 if k is the pair's j (force +f) and 1 if it is its i (force -f), in increasing p:
    /// the order in which the sequential loop adds them, so a per-disc gather gives the
    /// same bits.
    pub incident_start: Vec<u32>,
    /// See `incident_start`.
    pub incident: Vec<u32>,
    /// Skin, in d.
    pub skin: f64,
    /// Positions at the last build.
    reference: Vec<Vec2>,
    /// Cumulative strain at the last build.
    reference_strain: f64,
    /// Box flips at the last build.
    reference_flips: i64,
    /// Number of builds so far.
    pub builds: u64,
    #[serde(skip)]
    scratch: Scratch,
}

#[derive(Clone, Debug, Default, PartialEq)]
struct Scratch {
    head: Vec<u32>,
    next: Vec<u32>,
    bin: Vec<u32>,
}

const NONE: u32 = u32::MAX;

impl Neighbors {
    /// An empty list with the given skin; call [`Neighbors::build`] before use.
    pub fn new(params: NeighborParams) -> Neighbors {
        Neighbors {
            skin: params.skin,
            ..Default::default()
        }
    }

    /// True if a pair outside the list may have come into contact since the last build.
    pub fn is_stale(&self, state: &State) -> bool {
        if self.reference.len() != state.len() || self.reference_flips != state.flips {
            return true;
        }
        let dg = state.strain - self.reference_strain;
        let mut dmax2: f64 = 0.0;
        for (p, r) in state.pos.iter().zip(&self.reference) {
            let d = crate::cell::nonaffine_displacement(*r, *p, dg);
            dmax2 = dmax2.max(d.norm2());
        }
        2.0 * dmax2.sqrt() + dg.abs() * (MAX_CONTACT + self.skin) >= self.skin
    }

    /// Rebuilds the list if it is stale. Returns true if it rebuilt.
    pub fn update(&mut self, state: &mut State) -> bool {
        if self.is_stale(state) {
            self.build(state);
            true
        } else {
            false
        }
    }

    /// Wraps the positions into the box and rebuilds the list. O(N) with a cell list; all
    /// pairs are searched when the box holds fewer than 3 cells a side.
    pub fn build(&mut self, state: &mut State) {
        state.wrap();
        self.builds += 1;
        self.reference.clear();
        self.reference.extend_from_slice(&state.pos);
        self.reference_strain = state.strain;
        self.reference_flips = state.flips;
        self.pairs.clear();
        self.images.clear();
        let n = state.len();
        let cell = state.cell;
        let cut = MAX_CONTACT + self.skin;
        // parallelogram bins whose perpendicular widths exceed the cutoff at any |tilt| <= 1/2
        let nx = (cell.lx / (cut * (1.0f64 + 0.25).sqrt())).floor() as usize;
        let ny = (cell.ly / cut).floor() as usize;
        let mut found: Vec<(u32, u32, [i8; 2])> = Vec::with_capacity(4 * n);
        let mut test = |i: usize, j: usize| {
            let raw = state.pos[j] - state.pos[i];
            let d = cell.min_image(raw);
            let rc = state.radius[i] + state.radius[j] + self.skin;
            if d.norm2() < rc * rc {
                // d = raw + m a + n b: recover the integer image
                let nn = ((d.y - raw.y) / cell.ly).round();
                let mm = ((d.x - raw.x - nn * cell.tilt * cell.ly) / cell.lx).round();
                found.push((i as u32, j as u32, [mm as i8, nn as i8]));
            }
        };
        if nx < 3 || ny < 3 {
            for i in 0..n {
                for j in i + 1..n {
                    test(i, j);
                }
            }
            self.store(found);
            return;
        }
        let s = &mut self.scratch;
        s.head.clear();
        s.head.resize(nx * ny, NONE);
        s.next.clear();
        s.next.resize(n, NONE);
        s.bin.clear();
        // insert in reverse so each bin's chain runs in increasing index order
        s.bin.resize(n, 0);
        for i in (0..n).rev() {
            let (fs, ft) = cell.fractional(state.pos[i]);
            let cx = ((fs * nx as f64).floor() as isize).clamp(0, nx as isize - 1) as usize;
            let cy = ((ft * ny as f64).floor() as isize).clamp(0, ny as isize - 1) as usize;
            let b = cy * nx + cx;
            s.bin[i] = b as u32;
            s.next[i] = s.head[b];
            s.head[b] = i as u32;
        }
        for i in 0..n {
            let b = s.bin[i] as usize;
            let (cx, cy) = (b % nx, b / nx);
            for dy in [ny - 1, 0, 1] {
                let yy = (cy + dy) % ny;
                for dx in [nx - 1, 0, 1] {
                    let xx = (cx + dx) % nx;
                    let mut j = s.head[yy * nx + xx];
                    while j != NONE {
                        let ju = j as usize;
                        if ju > i {
                            test(i, ju);
                        }
                        j = s.next[ju];
                    }
                }
            }
        }
        self.store(found);
    }

    /// Sorts the pairs (for locality; the order depends on positions only, so results stay
    /// deterministic) and stores them.
    fn store(&mut self, mut found: Vec<(u32, u32, [i8; 2])>) {
        found.sort_unstable_by_key(|&(i, j, _)| (i, j));
        self.pairs.extend(found.iter().map(|&(i, j, _)| [i, j]));
        self.images.extend(found.iter().map(|&(_, _, im)| im));
        let n = self.reference.len();
        self.incident_start.clear();
        self.incident_start.resize(n + 1, 0);
        for &[i, j] in &self.pairs {
            self.incident_start[i as usize + 1] += 1;
            self.incident_start[j as usize + 1] += 1;
        }
        for k in 0..n {
            self.incident_start[k + 1] += self.incident_start[k];
        }
        let mut fill: Vec<u32> = self.incident_start[..n].to_vec();
        self.incident.clear();
        self.incident.resize(2 * self.pairs.len(), 0);
        for (p, &[i, j]) in self.pairs.iter().enumerate() {
            let p = p as u32;
            for (k, side) in [(j, 0), (i, 1)] {
                self.incident[fill[k as usize] as usize] = 2 * p + side;
                fill[k as usize] += 1;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cell::Cell;
    use crate::state::Species;
    use rand::{RngExt, SeedableRng};

    fn random_state(n: usize, l: f64, tilt: f64, seed: u64) -> State {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let pos = (0..n)
            .map(|_| Vec2::new(rng.random::<f64>() * l, rng.random::<f64>() * l))
            .collect();
        let sp = (0..n)
            .map(|i| {
                if i % 2 == 0 {
                    Species::Small
                } else {
                    Species::Large
                }
            })
            .collect();
        State::new(Cell::new(l, l, tilt).unwrap(), pos, sp).unwrap()
    }

    fn brute_pairs(s: &State, skin: f64) -> Vec<[u32; 2]> {
        let mut v = vec![];
        for i in 0..s.len() {
            for j in i + 1..s.len() {
                let d = s.cell.min_image(s.pos[j] - s.pos[i]);
                let rc = s.radius[i] + s.radius[j] + skin;
                if d.norm2() < rc * rc {
                    v.push([i as u32, j as u32]);
                }
            }
        }
        v
    }

    #[test]
    fn cell_list_finds_exactly_the_brute_force_pairs_at_every_tilt() {
        for (k, tilt) in [-0.5, -0.2, 0.0, 0.3, 0.4999, 0.5].into_iter().enumerate() {
            let mut s = random_state(400, 17.0, tilt, k as u64);
            // displace off the box so the build has to wrap
            for p in s.pos.iter_mut().step_by(7) {
                p.x += 40.0;
                p.y -= 35.0;
            }
            let mut nb = Neighbors::new(NeighborParams::default());
            nb.build(&mut s);
            assert_eq!(nb.pairs, brute_pairs(&s, 0.3), "tilt {tilt}");
            for (&[i, j], &im) in nb.pairs.iter().zip(&nb.images) {
                let (i, j) = (i as usize, j as usize);
                let d = s.pos[j] - s.pos[i] + s.cell.lattice_shift(im);
                assert!((d - s.cell.min_image(s.pos[j] - s.pos[i])).norm() < 1e-12);
            }
        }
    }

    #[test]
    fn staleness_accounts_for_shear_and_displacement() {
        let mut s = random_state(100, 12.0, 0.0, 3);
        let mut nb = Neighbors::new(NeighborParams::default());
        nb.build(&mut s);
        assert!(!nb.is_stale(&s));
        s.pos[5].x += 0.149; // 2 * 0.149 < 0.3
        assert!(!nb.is_stale(&s));
        s.pos[5].x += 0.002;
        assert!(nb.is_stale(&s));
        nb.build(&mut s);
        // a pure affine step moves a top disc by dgamma * y ~ 1.2 but stays valid while
        // dgamma * (1.4 + 0.3) < 0.3
        s.shear_affine(0.1);
        assert!(!nb.is_stale(&s));
        s.shear_affine(0.08);
        assert!(nb.is_stale(&s));
        // a flip changes b and so the stored images
        nb.build(&mut s);
        s.cell.tilt = 0.5;
        nb.build(&mut s);
        s.shear_affine(1e-6);
        assert_eq!(s.flips, 1);
        assert!(nb.is_stale(&s));
    }
}
