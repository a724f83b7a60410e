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
    /// Lists of fewer pairs run the force loop in one block ([`PARALLEL_MIN_PAIRS`] by
    /// default). Not a spec key: it changes no bit, only where threads start to pay, and
    /// tests lower it to reach the parallel path at a small N.
    #[serde(skip, default = "parallel_min_pairs")]
    pub parallel_min_pairs: usize,
}

fn parallel_min_pairs() -> usize {
    PARALLEL_MIN_PAIRS
}

impl Default for NeighborParams {
    fn default() -> Self {
        NeighborParams {
            skin: 0.3,
            parallel_min_pairs: PARALLEL_MIN_PAIRS,
        }
    }
}

/// A half Verlet list and the reference it was built from.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(from = "Stored")]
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
    /// [`NeighborParams::parallel_min_pairs`] (a list read from a checkpoint has the default).
    #[serde(skip)]
    parallel_min_pairs: usize,
    /// The force kernel's layout of the pairs (derived from `pairs` and `images`).
    #[serde(skip)]
    pub layout: PairLayout,
    #[serde(skip)]
    scratch: Scratch,
}

/// What a checkpoint holds of a [`Neighbors`]: the same fields, without the derived layout,
/// which deserializing rebuilds.
#[derive(Deserialize)]
struct Stored {
    pairs: Vec<[u32; 2]>,
    images: Vec<[i8; 2]>,
    incident_start: Vec<u32>,
    incident: Vec<u32>,
    skin: f64,
    reference: Vec<Vec2>,
    reference_strain: f64,
    reference_flips: i64,
    builds: u64,
}

impl From<Stored> for Neighbors {
    fn from(s: Stored) -> Neighbors {
        let layout = PairLayout::of(&s.pairs, &s.images, s.reference.len(), PARALLEL_MIN_PAIRS);
        Neighbors {
            pairs: s.pairs,
            images: s.images,
            incident_start: s.incident_start,
            incident: s.incident,
            skin: s.skin,
            reference: s.reference,
            reference_strain: s.reference_strain,
            reference_flips: s.reference_flips,
            builds: s.builds,
            parallel_min_pairs: PARALLEL_MIN_PAIRS,
            layout,
            scratch: Scratch::default(),
        }
    }
}

/// Pairs summed into one partial energy and virial before it is added to the total: a chunk
/// is the whole rows (pairs of one first disc i) up to the first row end at or past each
/// multiple of `CHUNK` pairs. A function of the list alone, so a parallel evaluation over
/// blocks of chunks gives the bits of the sequential one.
pub const CHUNK: usize = 1024;

/// Below this many pairs (about N = 4.7*10^4 at phi = 0.86) the force loop runs in one
/// block: a parallel region pays a wake-up of the sleeping thread, and on a VM whose idle
/// vCPU halts at once that is tens to over a hundred us (`cargo xtask bench --kernel`
/// measures it), so smaller evaluations ran slower on two threads than on one.
pub const PARALLEL_MIN_PAIRS: usize = 128 * CHUNK;

/// Blocks of the parallel force loop per thread: more than one, so that a thread that loses
/// its core for a while (a shared machine) leaves its blocks to the others to steal.
pub const BLOCKS_PER_THREAD: usize = 4;

/// Largest share (as 1/x) of the pairs that may cross blocks: beyond it the list runs in one
/// block (a random disc order, where about half of them cross).
const MAX_CROSSING_SHARE: f64 = 8.0;

/// The force kernel's layout of a list: the pairs grouped in rows by their first disc, each
/// pair's image as a code into a small table, the chunks of the sums, and the blocks of
/// chunks that threads evaluate. Derived from the pairs and images at each build.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PairLayout {
    /// Index into `images` of each pair's lattice image.
    pub code: Vec<u8>,
    /// The distinct lattice images of the list, in increasing order.
    pub images: Vec<[i8; 2]>,
    /// First pair of each disc's row, N + 1 entries (pairs are sorted by their first disc).
    pub row_start: Vec<u32>,
    /// First disc of each chunk of the sums, then N ([`CHUNK`]).
    pub chunk_disc: Vec<u32>,
    /// Blocks of consecutive chunks, [`BLOCKS_PER_THREAD`] per thread of the pool the list
    /// was built in, of at least 4 [`CHUNK`]s each (one block below
    /// [`NeighborParams::parallel_min_pairs`]
    /// pairs, in a one-thread pool, or when more than 1/8 of the pairs cross blocks).
    pub blocks: Vec<Block>,
}

/// A block of the parallel force loop: the discs of chunks `chunks` (whose forces the block
/// owns), and the pairs of earlier blocks that end on them.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Block {
    /// Its chunks, `chunk_disc[start]..chunk_disc[end]` in discs.
    pub chunks: std::ops::Range<usize>,
    /// Pairs (i, j) with i before the block and j in it, in increasing pair index: their
    /// forces on j come before every other contribution to j, in pair order.
    pub cross_in: Vec<u32>,
}

impl PairLayout {
    /// The layout of `pairs` (sorted by i) with `images`, over `n` discs, with blocks for
    /// the threads of the current rayon pool if there are at least `min_pairs` pairs.
    pub fn of(pairs: &[[u32; 2]], images: &[[i8; 2]], n: usize, min_pairs: usize) -> PairLayout {
        let mut table: Vec<[i8; 2]> = images.to_vec();
        table.sort_unstable();
        table.dedup();
        assert!(table.len() <= 256, "more than 256 distinct lattice images");
        let code = images
            .iter()
            .map(|im| table.binary_search(im).expect("in the table") as u8)
            .collect();
        let mut row_start = vec![0u32; n + 1];
        for &[i, _] in pairs {
            row_start[i as usize + 1] += 1;
        }
        for k in 0..n {
            row_start[k + 1] += row_start[k];
        }
        let mut chunk_disc = vec![0u32];
        let mut next = CHUNK;
        for (k, &start) in row_start.iter().enumerate().take(n).skip(1) {
            if start as usize >= next {
                chunk_disc.push(k as u32);
                next = start as usize + CHUNK;
            }
        }
        chunk_disc.push(n as u32);
        let np = pairs.len();
        let threads = if np >= min_pairs && rayon::current_num_threads() > 1 {
            (BLOCKS_PER_THREAD * rayon::current_num_threads()).min(np / (4 * CHUNK))
        } else {
            1
        };
        let nc = chunk_disc.len() - 1;
        // chunk c goes to the block of its middle pair's share of the pairs
        let mut blocks: Vec<Block> = Vec::new();
        for c in 0..nc {
            let mid = (row_start[chunk_disc[c] as usize] as usize
                + row_start[chunk_disc[c + 1] as usize] as usize)
                / 2;
            let b = (mid * threads / np.max(1)).min(threads - 1);
            if blocks.len() <= b {
                blocks.push(Block {
                    chunks: c..c + 1,
                    cross_in: Vec::new(),
                });
            } else {
                blocks.last_mut().expect("a block").chunks.end = c + 1;
            }
        }
        if blocks.len() > 1 {
            let mut block_of = vec![0u32; n];
            for (b, bl) in blocks.iter().enumerate() {
                let (a, e) = (
                    chunk_disc[bl.chunks.start] as usize,
                    chunk_disc[bl.chunks.end] as usize,
                );
                block_of[a..e].fill(b as u32);
            }
            for (p, &[i, j]) in pairs.iter().enumerate() {
                let (bi, bj) = (block_of[i as usize], block_of[j as usize]);
                if bj != bi {
                    blocks[bj as usize].cross_in.push(p as u32);
                }
            }
        }
        // in random disc order most pairs cross blocks and would be computed twice: one
        // block then (sort the discs to run in parallel)
        let crossing: usize = blocks.iter().map(|b| b.cross_in.len()).sum();
        if MAX_CROSSING_SHARE * crossing as f64 > np as f64 {
            blocks = vec![Block {
                chunks: 0..nc,
                cross_in: Vec::new(),
            }];
        }
        PairLayout {
            code,
            images: table,
            row_start,
            chunk_disc,
            blocks,
        }
    }

    /// The discs of block `b`, whose forces it owns.
    pub fn discs(&self, b: &Block) -> std::ops::Range<usize> {
        self.chunk_disc[b.chunks.start] as usize..self.chunk_disc[b.chunks.end] as usize
    }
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
            parallel_min_pairs: params.parallel_min_pairs,
            ..Default::default()
        }
    }

    /// True if a pair outside the list may have come into contact since the last build.
    pub fn is_stale(&self, state: &State) -> bool {
        if self.reference.len() != state.len() || self.reference_flips != state.flips {
            return true;
        }
        let dg = state.strain - self.reference_strain;
        // four running maxima (a max is exact in any order), so that the loop vectorizes;
        // a NaN displacement is ignored, as f64::max ignores it
        let d2 = |p: &Vec2, r: &Vec2| crate::cell::nonaffine_displacement(*r, *p, dg).norm2();
        let mut m = [0.0f64; 4];
        let (pc, rc) = (state.pos.chunks_exact(4), self.reference.chunks_exact(4));
        let tail = pc
            .remainder()
            .iter()
            .zip(rc.remainder())
            .map(|(p, r)| d2(p, r));
        for (p, r) in pc.zip(rc) {
            for k in 0..4 {
                let v = d2(&p[k], &r[k]);
                m[k] = if v > m[k] { v } else { m[k] };
            }
        }
        let dmax2 = tail.chain(m).fold(0.0, f64::max);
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
        self.layout = PairLayout::of(&self.pairs, &self.images, n, self.parallel_min_pairs);
    }
}

/// When an AQS run sorts its discs along the Hilbert curve ([`hilbert_order`], HOOMD's SFC
/// pack): after the minimization of step 0 and of every `every`-th step, in systems of at
/// least `min_discs` discs. A function of the step alone, so a resumed run sorts where the
/// uninterrupted one did, whatever `checkpoint_every` is. Shear is affine to first order,
/// so neighbours stay neighbours and the order ages only through non-affine motion; below
/// about 10^4 discs the whole system sits in L2 and sorting measured no gain
/// (`cargo xtask bench --kernel`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SortSchedule {
    /// Sort every this many steps (0: never).
    pub every: u64,
    /// Sort only systems of at least this many discs.
    pub min_discs: usize,
}

impl Default for SortSchedule {
    fn default() -> Self {
        SortSchedule {
            every: 500,
            min_discs: 5000,
        }
    }
}

impl SortSchedule {
    /// Never sort.
    pub const NEVER: SortSchedule = SortSchedule {
        every: 0,
        min_discs: 0,
    };

    /// True if a system of `n` discs sorts after the minimization of step `step`.
    pub fn due(&self, step: u64, n: usize) -> bool {
        self.every > 0 && n >= self.min_discs && step.is_multiple_of(self.every)
    }
}

/// Index of the point (x, y) of a 2^`bits` x 2^`bits` grid along the Hilbert curve that
/// starts at (0, 0) and ends at (2^bits - 1, 0).
pub fn hilbert_index(mut x: u32, mut y: u32, bits: u32) -> u64 {
    let n = 1u32 << bits;
    let mut d = 0u64;
    let mut s = n >> 1;
    while s > 0 {
        let rx = u32::from(x & s > 0);
        let ry = u32::from(y & s > 0);
        d += u64::from(s) * u64::from(s) * u64::from((3 * rx) ^ ry);
        // rotate the quadrant so that the curve inside it starts where it enters
        if ry == 0 {
            if rx == 1 {
                x = n - 1 - x;
                y = n - 1 - y;
            }
            std::mem::swap(&mut x, &mut y);
        }
        s >>= 1;
    }
    d
}

/// The order of the discs of `state` along a Hilbert curve through the box (in fractional
/// coordinates of the sheared cell, on a 2^16 grid; ties in index order): `order[k]` is the
/// disc that goes to index k. A function of the positions alone.
pub fn hilbert_order(state: &State) -> Vec<u32> {
    const BITS: u32 = 16;
    let side = f64::from(1u32 << BITS);
    let mut keyed: Vec<(u64, u32)> = state
        .pos
        .iter()
        .enumerate()
        .map(|(k, &p)| {
            let (fs, ft) = state.cell.fractional(p);
            let g = |f: f64| ((f - f.floor()) * side).min(side - 1.0) as u32;
            (hilbert_index(g(fs), g(ft), BITS), k as u32)
        })
        .collect();
    keyed.sort_unstable();
    keyed.into_iter().map(|(_, k)| k).collect()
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
    fn the_hilbert_curve_visits_every_grid_point_once_in_unit_steps() {
        let bits = 4;
        let side = 1u32 << bits;
        let mut at = vec![None; (side * side) as usize];
        for x in 0..side {
            for y in 0..side {
                let d = hilbert_index(x, y, bits) as usize;
                assert!(at[d].is_none(), "index {d} twice");
                at[d] = Some((x, y));
            }
        }
        let at: Vec<(u32, u32)> = at.into_iter().map(|p| p.unwrap()).collect();
        assert_eq!(at[0], (0, 0));
        assert_eq!(at[at.len() - 1], (side - 1, 0));
        for w in at.windows(2) {
            let (a, b) = (w[0], w[1]);
            assert_eq!(a.0.abs_diff(b.0) + a.1.abs_diff(b.1), 1, "{a:?} -> {b:?}");
        }
    }

    #[test]
    fn the_hilbert_order_is_a_permutation_that_keeps_neighbours_close() {
        let mut s = random_state(4000, 60.0, 0.3, 5);
        let order = hilbert_order(&s);
        let mut seen = order.clone();
        seen.sort_unstable();
        assert!(seen.iter().enumerate().all(|(k, &v)| k as u32 == v));
        let before = s.clone();
        s.permute(&order);
        for (k, &o) in order.iter().enumerate() {
            assert_eq!(s.pos[k], before.pos[o as usize]);
            assert_eq!(s.species[k], before.species[o as usize]);
        }
        // the mean index distance |i - j| of the list's pairs drops from ~N/3 to ~sqrt(N)
        let spread = |s: &mut State| {
            let mut nb = Neighbors::new(NeighborParams::default());
            nb.build(s);
            nb.pairs.iter().map(|&[i, j]| f64::from(j - i)).sum::<f64>() / nb.pairs.len() as f64
        };
        let (a, b) = (spread(&mut before.clone()), spread(&mut s));
        assert!(
            a > 1000.0 && b < 200.0,
            "mean |i - j|: {a} random, {b} sorted"
        );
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
