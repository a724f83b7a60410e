//! The force kernel: energy, forces, virial and contact count of one configuration.

use crate::cell::Cell;
use crate::neighbor::Neighbors;
use crate::pair::{pair_force, Contact, PairView};
use crate::potential::PairPotential;
use crate::vec2::Vec2;
use serde::Serialize;

pub use crate::neighbor::{CHUNK, PARALLEL_MIN_PAIRS};

/// The result of one force evaluation, reused across evaluations (the hot loop allocates
/// nothing once `forces` has its length).
#[derive(Clone, Debug, Default)]
pub struct Evaluation {
    /// Total potential energy E, in k d^2.
    pub energy: f64,
    /// Force on each disc, -dE/dr_i, in k d.
    pub forces: Vec<Vec2>,
    /// Virial W_ab = sum over pairs of r_ij,a f_ij,b (r_ij = r_i - r_j, f_ij the force on i
    /// from j), in k d^2. LAMMPS's sign: positive for repulsion.
    pub virial: [[f64; 2]; 2],
    /// Number of pairs in contact (r_ij < r_c,ij).
    pub contacts: usize,
    /// Lattice shift of each image code of the list (scratch).
    shifts: Vec<Vec2>,
    /// Damped contacts and their damping forces on j, of [`evaluate_damped`] (scratch).
    damped: Vec<(u32, Vec2)>,
}

/// Stress of a configuration, from its virial over the box area (2D: energy per area, in k).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Stress {
    /// P_xx = W_xx / A.
    pub pxx: f64,
    /// P_yy = W_yy / A.
    pub pyy: f64,
    /// P_xy = W_xy / A (LAMMPS `pxy`).
    pub pxy: f64,
    /// Pressure p = (P_xx + P_yy) / 2.
    pub pressure: f64,
    /// Shear stress sigma = -P_xy = (1/A) dE/dgamma, positive when sheared forward.
    pub shear_stress: f64,
}

impl Evaluation {
    /// The stress tensor of this evaluation in a box of area `area`.
    pub fn stress(&self, area: f64) -> Stress {
        let w = &self.virial;
        let (pxx, pyy, pxy) = (w[0][0] / area, w[1][1] / area, w[0][1] / area);
        Stress {
            pxx,
            pyy,
            pxy,
            pressure: 0.5 * (pxx + pyy),
            shear_stress: -pxy,
        }
    }

    /// Two-norm of the global force vector (the LAMMPS `min_modify norm two` measure).
    pub fn force_norm(&self) -> f64 {
        crate::vec2::field_norm(&self.forces)
    }
}

/// The dissipative pair force of eq. (2) on disc j, -b [(v_j - v_i) . r_hat] r_hat, for a pair
/// at separation `d` = r_j - r_i (any length > 0) with relative velocity `dv` = v_j - v_i.
/// The force on i is its negative. In k d when b is in sqrt(m k) and v in d sqrt(k/m).
///
/// ```
/// use jamflow::protocol::md::damping_force;
/// use jamflow::vec2::Vec2;
/// // j approaches i head-on along x at speed 2: pushed back with b v_n = 2
/// let f = damping_force(Vec2::new(1.0, 0.0), Vec2::new(-2.0, 0.5), 1.0);
/// assert_eq!(f, Vec2::new(2.0, 0.0)); // the tangential part 0.5 is not damped
/// ```
#[inline(always)]
pub fn damping_force(d: Vec2, dv: Vec2, b: f64) -> Vec2 {
    let vn = dv.dot(d) / d.norm2();
    d * (-b * vn)
}

/// The MD damping of eq. (2), evaluated in the same pass as the contact forces: every contact
/// with a mobile disc (index < `n_mobile`) gets F_ij = -b [(v_i - v_j) . r_hat] r_hat.
/// Pairs of two frozen (wall) discs move rigidly and are not damped.
#[derive(Clone, Copy, Debug)]
pub struct Damping<'a> {
    /// Velocities (lab frame), in d sqrt(k/m).
    pub vel: &'a [Vec2],
    /// Damping coefficient b, in sqrt(m k).
    pub b: f64,
    /// Mobile discs are 0..n_mobile.
    pub n_mobile: usize,
    /// x velocity of the image one box up, gamma_dot L_y (0 with walls).
    pub bdot: f64,
}

/// Pair sums of one damped force pass over the pairs that involve a mobile disc.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, serde::Deserialize)]
pub struct PairSums {
    /// Virial W_ab = sum w r_ij,a f_ij,b of contact + damping forces (LAMMPS sign), in
    /// k d^2, with w = 1 for two mobile discs and 1/2 for a mobile and a wall disc.
    pub wxx: f64,
    /// See `wxx`.
    pub wyy: f64,
    /// See `wxx`.
    pub wxy: f64,
    /// Dissipated power sum b v_n^2 over the contacts, in k d^2 / time.
    pub dissipated: f64,
    /// Power injected through the Lees-Edwards boundary, -gamma_dot L_y sum_pairs n f_j,x.
    pub boundary_power: f64,
    /// Contacts with at least one mobile disc.
    pub contacts: usize,
    /// Contact ends on mobile discs (2 per mobile-mobile contact, 1 per mobile-wall one).
    pub mobile_ends: usize,
}

impl Damping<'_> {
    /// The damping force on j of contact `c` with contact force `f` on j, None for a pair of
    /// two frozen discs; adds the pair's terms to `s`.
    #[inline(always)]
    fn add(&self, c: &Contact, f: Vec2, s: &mut PairSums) -> Option<Vec2> {
        let nm = self.n_mobile;
        if c.i >= nm && c.j >= nm {
            return None;
        }
        let shift = c.image[1] as f64 * self.bdot;
        let dv = self.vel[c.j] - self.vel[c.i] + Vec2::new(shift, 0.0);
        let fd = damping_force(c.d, dv, self.b);
        let vn = dv.dot(c.d) / c.r;
        s.dissipated += self.b * vn * vn;
        let f = f + fd;
        // the mobile discs' share of the virial: half of a pair with a wall disc, as a
        // sum of LAMMPS per-atom virials (compute stress/atom) over the mobile group
        let both = c.i < nm && c.j < nm;
        let w = if both { 1.0 } else { 0.5 };
        s.wxx += w * c.d.x * f.x;
        s.wyy += w * c.d.y * f.y;
        s.wxy += w * c.d.x * f.y;
        s.boundary_power -= shift * f.x;
        s.contacts += 1;
        s.mobile_ends += 1 + usize::from(both);
        Some(fd)
    }
}

/// Lanes of the chunk sums: pair k of a chunk (counted from its first pair) is added to lane
/// k mod `LANES`, and the lanes are added in a fixed tree at the chunk's end. Four chains of
/// additions instead of one, which the batch loop runs side by side; the bits depend on the
/// chunk alone, not on the thread count or the vector width.
const LANES: usize = 4;

/// Partial sums of one chunk of pairs, per lane: energy, W_xx, W_yy, W_xy; and contacts.
#[derive(Clone, Copy, Default)]
struct ChunkSums {
    e: [f64; LANES],
    wxx: [f64; LANES],
    wyy: [f64; LANES],
    wxy: [f64; LANES],
    contacts: usize,
}

impl ChunkSums {
    /// Adds contact `c`, the chunk's pair `k`, with energy `de` and contact force `f` on j.
    #[inline(always)]
    fn add(&mut self, k: usize, c: &Contact, de: f64, f: Vec2) {
        let l = k % LANES;
        self.e[l] += de;
        self.wxx[l] += c.d.x * f.x;
        self.wyy[l] += c.d.y * f.y;
        self.wxy[l] += c.d.x * f.y;
        self.contacts += 1;
    }

    /// The lanes' total, (l0 + l1) + (l2 + l3).
    #[inline(always)]
    fn total(v: &[f64; LANES]) -> f64 {
        (v[0] + v[1]) + (v[2] + v[3])
    }
}

/// Totals of the chunk sums, added in chunk order.
#[derive(Default)]
struct Totals {
    energy: f64,
    virial: [[f64; 2]; 2],
    contacts: usize,
}

impl Totals {
    fn add(&mut self, s: &ChunkSums) {
        self.energy += ChunkSums::total(&s.e);
        self.virial[0][0] += ChunkSums::total(&s.wxx);
        self.virial[1][1] += ChunkSums::total(&s.wyy);
        self.virial[0][1] += ChunkSums::total(&s.wxy);
        self.contacts += s.contacts;
    }

    fn store(mut self, out: &mut Evaluation) {
        self.virial[1][0] = self.virial[0][1];
        out.energy = self.energy;
        out.virial = self.virial;
        out.contacts = self.contacts;
    }
}

/// Evaluates energy, forces, virial and contacts of the pairs of `neighbors` for positions
/// `pos`, radii `radius` and box `cell`, into `out`: in one pass over the rows of the list,
/// or in parallel over its blocks ([`crate::neighbor::PairLayout`]) with the same bits.
///
/// Each disc's force is summed in increasing pair index (in a block, the pairs that enter it
/// from earlier blocks come first), and energy and virial in fixed chunks of whole rows
/// added in chunk order, so the bits do not depend on the thread count.
pub fn evaluate<P: PairPotential>(
    pos: &[Vec2],
    radius: &[f64],
    cell: &Cell,
    neighbors: &Neighbors,
    potential: &P,
    out: &mut Evaluation,
) {
    let layout = &neighbors.layout;
    assert_eq!(
        layout.row_start.len(),
        pos.len() + 1,
        "a neighbor list built for these discs"
    );
    assert_eq!(pos.len(), radius.len(), "one radius per disc");
    out.shifts.clear();
    out.shifts
        .extend(layout.images.iter().map(|&im| cell.lattice_shift(im)));
    let k = Kernel {
        pos,
        radius,
        pairs: &neighbors.pairs,
        code: &layout.code,
        shifts: &out.shifts,
        row_start: &layout.row_start,
        potential,
    };
    out.forces.clear();
    out.forces.resize(pos.len(), Vec2::ZERO);
    let nc = layout.chunk_disc.len() - 1;
    let mut t = Totals::default();
    if layout.blocks.len() > 1 && rayon::current_num_threads() > 1 {
        use rayon::prelude::*;
        let mut slices = Vec::with_capacity(layout.blocks.len());
        let mut rest = &mut out.forces[..];
        for b in &layout.blocks {
            let (h, tail) = rest.split_at_mut(layout.discs(b).len());
            slices.push(h);
            rest = tail;
        }
        let sums: Vec<Vec<ChunkSums>> = layout
            .blocks
            .par_iter()
            .zip(slices)
            .map(|(b, forces)| {
                let discs = layout.discs(b);
                for &p in &b.cross_in {
                    let [i, j] = k.pairs[p as usize];
                    if let Some(f) = k.pair(p as usize, i as usize, j as usize) {
                        forces[j as usize - discs.start] += f;
                    }
                }
                b.chunks
                    .clone()
                    .map(|c| {
                        k.dispatch::<true>(
                            &layout.chunk_disc[c..c + 2],
                            discs.start,
                            discs.end,
                            forces,
                        )
                    })
                    .collect()
            })
            .collect();
        sums.iter().flatten().for_each(|s| t.add(s));
    } else {
        let n = pos.len();
        for c in 0..nc {
            let s = k.dispatch::<false>(&layout.chunk_disc[c..c + 2], 0, n, &mut out.forces);
            t.add(&s);
        }
    }
    t.store(out);
}

/// [`evaluate`] with the MD damping of eq. (2) in the same pass over the pairs: `out.forces`
/// holds contact + damping forces; `out.energy`, `out.virial` and `out.contacts` are those
/// of the contact forces alone, as [`evaluate`] gives them; the returned sums are over the
/// pairs with a mobile disc. The damping forces are added after all contact forces, in pair
/// order, and the sums run in pair order: the bits of a contact pass followed by a damping
/// pass, at any thread count. Sequential (MD runs hold far fewer than
/// [`PARALLEL_MIN_PAIRS`] pairs).
pub fn evaluate_damped<P: PairPotential>(
    view: &PairView,
    potential: &P,
    damping: &Damping,
    out: &mut Evaluation,
) -> PairSums {
    out.forces.clear();
    out.forces.resize(view.pos.len(), Vec2::ZERO);
    out.damped.clear();
    let (forces, damped) = (&mut out.forces, &mut out.damped);
    let mut t = Totals::default();
    let mut sums = PairSums::default();
    let layout = &view.neighbors.layout;
    for w in layout.chunk_disc.windows(2) {
        let range =
            layout.row_start[w[0] as usize] as usize..layout.row_start[w[1] as usize] as usize;
        let p0 = range.start;
        let mut s = ChunkSums::default();
        view.for_each_contact_in(range, |c| {
            let (de, f) = pair_force(potential, &c);
            s.add(c.pair - p0, &c, de, f);
            forces[c.j] += f;
            forces[c.i] -= f;
            if let Some(fd) = damping.add(&c, f, &mut sums) {
                damped.push((c.pair as u32, fd));
            }
        });
        t.add(&s);
    }
    for &(k, fd) in damped.iter() {
        let (i, j) = view.ends(k as usize);
        forces[j] += fd;
        forces[i] -= fd;
    }
    t.store(out);
    sums
}

/// Pairs per batch of the force loop: their separations are gathered, then their forces
/// computed in one vectorizable loop, then added to the discs in pair order.
const BATCH: usize = 64;

/// What the force loop reads: the configuration, the list's rows and the image shifts.
struct Kernel<'a, P> {
    pos: &'a [Vec2],
    radius: &'a [f64],
    pairs: &'a [[u32; 2]],
    code: &'a [u8],
    /// Lattice shift of each image code, m a + n b.
    shifts: &'a [Vec2],
    row_start: &'a [u32],
    potential: &'a P,
}

impl<P: PairPotential> Kernel<'_, P> {
    /// Separation r_ij = (r_j - r_i) + (m a + n b) of pair `p` with discs i, j: the bits of
    /// [`Cell::separation`].
    #[inline(always)]
    fn separation(&self, p: usize, i: usize, j: usize) -> Vec2 {
        (self.pos[j] - self.pos[i]) + self.shifts[self.code[p] as usize]
    }

    /// The force on j of pair `p` if it is in contact (the bits of [`pair_force`] on the
    /// contact of [`PairView::contact`]).
    #[inline(always)]
    fn pair(&self, p: usize, i: usize, j: usize) -> Option<Vec2> {
        let d = self.separation(p, i, j);
        let rc = self.radius[i] + self.radius[j];
        let r2 = d.norm2();
        if r2 < rc * rc && r2 > 0.0 {
            let r = r2.sqrt();
            Some(d * (self.potential.force(r, rc) / r))
        } else {
            None
        }
    }

    /// [`Kernel::chunk`], compiled for AVX2 where the CPU has it: the batch's force loop
    /// runs 4 pairs wide instead of 2. The same bits: the same IEEE operations in the same
    /// order (no fused multiply-adds; Rust never contracts a * b + c on its own).
    #[inline(always)]
    fn dispatch<const BOUNDED: bool>(
        &self,
        chunk: &[u32],
        base: usize,
        end: usize,
        forces: &mut [Vec2],
    ) -> ChunkSums {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, the one requirement of `chunk_avx2`
            return unsafe { self.chunk_avx2::<BOUNDED>(chunk, base, end, forces) };
        }
        self.chunk::<BOUNDED>(chunk, base, end, forces)
    }

    /// [`Kernel::chunk`] with AVX2 enabled.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn chunk_avx2<const BOUNDED: bool>(
        &self,
        chunk: &[u32],
        base: usize,
        end: usize,
        forces: &mut [Vec2],
    ) -> ChunkSums {
        self.chunk::<BOUNDED>(chunk, base, end, forces)
    }

    /// One chunk (discs `chunk[0]..chunk[1]`, whole rows): adds each pair's force to its
    /// two discs in pair order and returns the chunk's sums. `forces` holds discs
    /// `base..end`; with `BOUNDED`, a pair's end j >= `end` (another block's disc) is not
    /// added to.
    #[inline(always)]
    fn chunk<const BOUNDED: bool>(
        &self,
        chunk: &[u32],
        base: usize,
        end: usize,
        forces: &mut [Vec2],
    ) -> ChunkSums {
        let (p0, p1) = (
            self.row_start[chunk[0] as usize] as usize,
            self.row_start[chunk[1] as usize] as usize,
        );
        let mut s = ChunkSums::default();
        let mut dx = [0.0f64; BATCH];
        let mut dy = [0.0f64; BATCH];
        let mut rc = [0.0f64; BATCH];
        let mut fx = [0.0f64; BATCH];
        let mut fy = [0.0f64; BATCH];
        let mut a = p0;
        while a < p1 {
            let m = BATCH.min(p1 - a);
            let pairs = &self.pairs[a..a + m];
            for (k, &[i, j]) in pairs.iter().enumerate() {
                let (i, j) = (i as usize, j as usize);
                let d = self.separation(a + k, i, j);
                dx[k] = d.x;
                dy[k] = d.y;
                rc[k] = self.radius[i] + self.radius[j];
            }
            // pad to whole lanes with pairs at r = 0, which are out of contact
            let m4 = m.div_ceil(LANES) * LANES;
            dx[m..m4].fill(0.0);
            dy[m..m4].fill(0.0);
            rc[m..m4].fill(0.0);
            for k in (0..m4).step_by(LANES) {
                for l in 0..LANES {
                    let (x, y, c) = (dx[k + l], dy[k + l], rc[k + l]);
                    let r2 = x * x + y * y;
                    let inside = r2 < c * c && r2 > 0.0;
                    let r = r2.sqrt();
                    let g = self.potential.force(r, c) / r;
                    let e = self.potential.energy(r, c);
                    // a select, not a product: outside contact g and e may be NaN
                    let (gx, gy) = if inside { (x * g, y * g) } else { (0.0, 0.0) };
                    fx[k + l] = gx;
                    fy[k + l] = gy;
                    // a pair out of contact adds zeros: the same bits as skipping it (no sum
                    // here is ever -0)
                    s.e[l] += if inside { e } else { 0.0 };
                    s.wxx[l] += x * gx;
                    s.wyy[l] += y * gy;
                    s.wxy[l] += x * gy;
                    s.contacts += usize::from(inside);
                }
            }
            for (k, &[i, j]) in pairs.iter().enumerate() {
                let (i, j) = (i as usize, j as usize);
                let f = Vec2::new(fx[k], fy[k]);
                if !BOUNDED || j < end {
                    forces[j - base] += f;
                }
                forces[i - base] -= f;
            }
            a += m;
        }
        s
    }
}

/// The contacts (i, j, r_ij < r_c) among the candidate pairs of `neighbors`, in list order.
pub fn contact_pairs(
    pos: &[Vec2],
    radius: &[f64],
    cell: &Cell,
    neighbors: &Neighbors,
) -> Vec<[u32; 2]> {
    PairView::new(pos, radius, cell, neighbors).contact_pairs()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::neighbor::NeighborParams;
    use crate::protocol::prepare::random_state;

    fn same_bits(a: &Evaluation, b: &Evaluation) -> bool {
        a.energy.to_bits() == b.energy.to_bits()
            && a.virial == b.virial
            && a.contacts == b.contacts
            && a.forces.len() == b.forces.len()
            && a.forces
                .iter()
                .zip(&b.forces)
                .all(|(x, y)| x.x.to_bits() == y.x.to_bits() && x.y.to_bits() == y.y.to_bits())
    }

    fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(f)
    }

    /// The evaluation written plainly over the pair kernel's contacts: each force summed in
    /// pair order, the sums over the layout's chunks.
    fn plain<P: PairPotential>(st: &crate::state::State, nb: &Neighbors, pot: &P) -> Evaluation {
        let view = PairView::of(st, nb);
        let mut out = Evaluation {
            forces: vec![Vec2::ZERO; st.len()],
            ..Default::default()
        };
        let mut t = Totals::default();
        let l = &nb.layout;
        for w in l.chunk_disc.windows(2) {
            let mut s = ChunkSums::default();
            let range = l.row_start[w[0] as usize] as usize..l.row_start[w[1] as usize] as usize;
            let p0 = range.start;
            view.for_each_contact_in(range, |c| {
                let (de, f) = pair_force(pot, &c);
                s.add(c.pair - p0, &c, de, f);
                out.forces[c.j] += f;
                out.forces[c.i] -= f;
            });
            t.add(&s);
        }
        t.store(&mut out);
        out
    }

    /// A threshold of the parallel path low enough for N = 2*10^4 (the default needs ~5*10^4).
    const LOW_THRESHOLD: NeighborParams = NeighborParams {
        skin: 0.3,
        parallel_min_pairs: 16 * CHUNK,
    };

    #[test]
    fn the_kernel_gives_the_bits_of_the_plain_pair_loop_at_any_thread_count() {
        use crate::potential::{Harmonic, Hertzian};
        let mut st = random_state(24_000, 0.88, 7).unwrap();
        st.cell.tilt = -0.41;
        let mut sorted = st.clone();
        sorted.permute(&crate::neighbor::hilbert_order(&st));
        for (what, st) in [("random order", st), ("Hilbert order", sorted)] {
            for build_threads in [1, 2, 3, 4] {
                let mut st = st.clone();
                let nb = in_pool(build_threads, || {
                    let mut nb = Neighbors::new(LOW_THRESHOLD);
                    nb.build(&mut st);
                    nb
                });
                assert!(nb.pairs.len() >= LOW_THRESHOLD.parallel_min_pairs);
                let want = if build_threads == 1 || what == "random order" {
                    1
                } else {
                    (crate::neighbor::BLOCKS_PER_THREAD * build_threads)
                        .min(nb.pairs.len() / (4 * CHUNK))
                };
                assert_eq!(nb.layout.blocks.len(), want, "{what}");
                let hz = Hertzian::default();
                let (want_h, want_z) =
                    (plain(&st, &nb, &Harmonic::default()), plain(&st, &nb, &hz));
                assert!(want_h.contacts > 1000 && want_h.energy > 0.0);
                for threads in [1, 2, 3] {
                    let (h, z) = in_pool(threads, || {
                        let (mut h, mut z) = (Evaluation::default(), Evaluation::default());
                        evaluate(
                            &st.pos,
                            &st.radius,
                            &st.cell,
                            &nb,
                            &Harmonic::default(),
                            &mut h,
                        );
                        evaluate(&st.pos, &st.radius, &st.cell, &nb, &hz, &mut z);
                        (h, z)
                    });
                    let at = format!("{what}, {build_threads} blocks, {threads} threads");
                    assert!(same_bits(&h, &want_h), "harmonic, {at}");
                    assert!(same_bits(&z, &want_z), "hertzian, {at}");
                }
            }
        }
    }

    #[test]
    fn a_deserialized_list_has_the_layout_of_the_built_one() {
        let mut st = random_state(3000, 0.86, 2).unwrap();
        let mut nb = Neighbors::new(NeighborParams::default());
        nb.build(&mut st);
        let back: Neighbors = postcard::from_bytes(&postcard::to_stdvec(&nb).unwrap()).unwrap();
        assert_eq!(back.layout, nb.layout);
        assert!(!nb.layout.row_start.is_empty());
    }

    #[test]
    fn the_parallel_path_gives_the_bits_of_the_sequential_one() {
        let mut st = random_state(20_000, 0.9, 4).unwrap();
        st.cell.tilt = 0.37;
        st.permute(&crate::neighbor::hilbert_order(&st));
        let nb = in_pool(2, || {
            let mut nb = Neighbors::new(LOW_THRESHOLD);
            nb.build(&mut st);
            nb
        });
        assert!(nb.pairs.len() >= LOW_THRESHOLD.parallel_min_pairs);
        assert!(nb.layout.blocks.len() > 1);
        let pot = crate::potential::Harmonic::default();
        let (mut a, mut b) = (Evaluation::default(), Evaluation::default());
        rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap()
            .install(|| evaluate(&st.pos, &st.radius, &st.cell, &nb, &pot, &mut a));
        rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap()
            .install(|| evaluate(&st.pos, &st.radius, &st.cell, &nb, &pot, &mut b));
        assert_eq!(a.energy.to_bits(), b.energy.to_bits());
        assert_eq!(a.virial, b.virial);
        assert_eq!(a.contacts, b.contacts);
        assert!(a
            .forces
            .iter()
            .zip(&b.forces)
            .all(|(x, y)| x.x.to_bits() == y.x.to_bits() && x.y.to_bits() == y.y.to_bits()));
    }
}
