//! The force kernel: energy, forces, virial and contact count of one configuration.

use crate::cell::Cell;
use crate::neighbor::Neighbors;
use crate::pair::{pair_force, Contact, PairView};
use crate::potential::PairPotential;
use crate::vec2::Vec2;
use serde::Serialize;

/// Pairs summed into one partial energy/virial before it is added to the total. Fixed, so
/// that a parallel evaluation over chunks gives the same bits as the sequential one.
pub const CHUNK: usize = 4096;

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
    /// Per-pair forces of the parallel path (scratch).
    pair_forces: Vec<Vec2>,
    /// Damped contacts and their damping forces on j, of [`evaluate_damped`] (scratch).
    damped: Vec<(u32, Vec2)>,
}

/// Below this many pairs the force loop runs sequentially (threads cost more than they save).
pub const PARALLEL_MIN_PAIRS: usize = 4 * CHUNK;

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

/// Partial sums of one chunk of pairs: energy, W_xx, W_yy, W_xy, contacts.
#[derive(Clone, Copy, Default)]
struct ChunkSums {
    e: f64,
    wxx: f64,
    wyy: f64,
    wxy: f64,
    contacts: usize,
}

impl ChunkSums {
    /// Adds contact `c` with energy `de` and contact force `f` on j.
    #[inline(always)]
    fn add(&mut self, c: &Contact, de: f64, f: Vec2) {
        self.e += de;
        self.wxx += c.d.x * f.x;
        self.wyy += c.d.y * f.y;
        self.wxy += c.d.x * f.y;
        self.contacts += 1;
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
        self.energy += s.e;
        self.virial[0][0] += s.wxx;
        self.virial[1][1] += s.wyy;
        self.virial[0][1] += s.wxy;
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
/// `pos`, radii `radius` and box `cell`, into `out`: sequentially, or in parallel over fixed
/// chunks with the same bits.
pub fn evaluate<P: PairPotential>(
    pos: &[Vec2],
    radius: &[f64],
    cell: &Cell,
    neighbors: &Neighbors,
    potential: &P,
    out: &mut Evaluation,
) {
    let view = PairView::new(pos, radius, cell, neighbors);
    if view.len() >= PARALLEL_MIN_PAIRS && rayon::current_num_threads() > 1 {
        return evaluate_parallel(&view, potential, out);
    }
    out.forces.clear();
    out.forces.resize(pos.len(), Vec2::ZERO);
    let forces = &mut out.forces;
    let mut t = Totals::default();
    let np = view.len();
    for a in (0..np).step_by(CHUNK) {
        let mut s = ChunkSums::default();
        view.for_each_contact_in(a..(a + CHUNK).min(np), |c| {
            let (de, f) = pair_force(potential, &c);
            s.add(&c, de, f);
            forces[c.j] += f;
            forces[c.i] -= f;
        });
        t.add(&s);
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
    let np = view.len();
    for a in (0..np).step_by(CHUNK) {
        let mut s = ChunkSums::default();
        view.for_each_contact_in(a..(a + CHUNK).min(np), |c| {
            let (de, f) = pair_force(potential, &c);
            s.add(&c, de, f);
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

/// The same evaluation in two parallel passes with the same bits as the sequential loop:
/// pair forces and chunk sums over fixed chunks, then a per-disc gather of the incident
/// pair forces in pair order (`Neighbors::incident`), then the chunk sums added in order.
fn evaluate_parallel<P: PairPotential>(view: &PairView, potential: &P, out: &mut Evaluation) {
    use rayon::prelude::*;
    let np = view.len();
    out.pair_forces.resize(np, Vec2::ZERO);
    let sums: Vec<ChunkSums> = out
        .pair_forces
        .par_chunks_mut(CHUNK)
        .enumerate()
        .map(|(ci, fs)| {
            let a = ci * CHUNK;
            fs.fill(Vec2::ZERO);
            let mut s = ChunkSums::default();
            view.for_each_contact_in(a..a + fs.len(), |c| {
                let (de, f) = pair_force(potential, &c);
                s.add(&c, de, f);
                fs[c.pair - a] = f;
            });
            s
        })
        .collect();
    let pf = &out.pair_forces;
    let nb = view.neighbors;
    let (start, inc) = (&nb.incident_start, &nb.incident);
    out.forces.resize(view.pos.len(), Vec2::ZERO);
    out.forces.par_iter_mut().enumerate().for_each(|(k, fk)| {
        let mut acc = Vec2::ZERO;
        for &e in &inc[start[k] as usize..start[k + 1] as usize] {
            let f = pf[(e >> 1) as usize];
            if f != Vec2::ZERO {
                if e & 1 == 0 {
                    acc += f;
                } else {
                    acc -= f;
                }
            }
        }
        *fk = acc;
    });
    let mut t = Totals::default();
    sums.iter().for_each(|s| t.add(s));
    t.store(out);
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

    #[test]
    fn the_parallel_path_gives_the_bits_of_the_sequential_one() {
        let mut st = random_state(20_000, 0.9, 4).unwrap();
        st.cell.tilt = 0.37;
        let mut nb = Neighbors::new(NeighborParams::default());
        nb.build(&mut st);
        assert!(nb.pairs.len() >= PARALLEL_MIN_PAIRS);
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
