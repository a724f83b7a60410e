//! The force kernel: energy, forces, virial and contact count of one configuration.

use crate::cell::Cell;
use crate::neighbor::Neighbors;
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

/// One pair of the list: `(V, r_ij, f)` if it is in contact (0 < r_ij < r_c), with f the
/// force on j (away from i). The one kernel of both force loops, so they share their bits.
#[inline(always)]
fn pair_term<P: PairPotential>(
    pos: &[Vec2],
    radius: &[f64],
    cell: &Cell,
    potential: &P,
    i: usize,
    j: usize,
    image: [i8; 2],
) -> Option<(f64, Vec2, Vec2)> {
    let d = cell.separation(pos[i], pos[j], image);
    let rc = radius[i] + radius[j];
    let r2 = d.norm2();
    if r2 < rc * rc && r2 > 0.0 {
        let r = r2.sqrt();
        Some((potential.energy(r, rc), d, d * (potential.force(r, rc) / r)))
    } else {
        None
    }
}

/// Evaluates energy, forces, virial and contacts of the pairs of `neighbors` for positions
/// `pos`, radii `radius` and box `cell`, into `out`.
pub fn evaluate<P: PairPotential>(
    pos: &[Vec2],
    radius: &[f64],
    cell: &Cell,
    neighbors: &Neighbors,
    potential: &P,
    out: &mut Evaluation,
) {
    if neighbors.pairs.len() >= PARALLEL_MIN_PAIRS && rayon::current_num_threads() > 1 {
        return evaluate_parallel(pos, radius, cell, neighbors, potential, out);
    }
    out.forces.clear();
    out.forces.resize(pos.len(), Vec2::ZERO);
    let forces = &mut out.forces;
    let mut energy = 0.0;
    let mut virial = [[0.0; 2]; 2];
    let mut contacts = 0;
    for (chunk, images) in neighbors
        .pairs
        .chunks(CHUNK)
        .zip(neighbors.images.chunks(CHUNK))
    {
        let (mut e, mut wxx, mut wyy, mut wxy) = (0.0, 0.0, 0.0, 0.0);
        for (&[i, j], &[m, n]) in chunk.iter().zip(images) {
            let (i, j) = (i as usize, j as usize);
            if let Some((de, d, f)) = pair_term(pos, radius, cell, potential, i, j, [m, n]) {
                e += de;
                forces[j] += f;
                forces[i] -= f;
                wxx += d.x * f.x;
                wyy += d.y * f.y;
                wxy += d.x * f.y;
                contacts += 1;
            }
        }
        energy += e;
        virial[0][0] += wxx;
        virial[1][1] += wyy;
        virial[0][1] += wxy;
    }
    virial[1][0] = virial[0][1];
    out.energy = energy;
    out.virial = virial;
    out.contacts = contacts;
}

/// Partial sums of one chunk of pairs: energy, W_xx, W_yy, W_xy, contacts.
type ChunkSums = (f64, f64, f64, f64, usize);

/// The same evaluation in two parallel passes with the same bits as the sequential loop:
/// pair forces and chunk sums over fixed chunks, then a per-disc gather of the incident
/// pair forces in pair order (`Neighbors::incident`), then the chunk sums added in order.
fn evaluate_parallel<P: PairPotential>(
    pos: &[Vec2],
    radius: &[f64],
    cell: &Cell,
    neighbors: &Neighbors,
    potential: &P,
    out: &mut Evaluation,
) {
    use rayon::prelude::*;
    let np = neighbors.pairs.len();
    out.pair_forces.resize(np, Vec2::ZERO);
    let sums: Vec<ChunkSums> = out
        .pair_forces
        .par_chunks_mut(CHUNK)
        .zip(neighbors.pairs.par_chunks(CHUNK))
        .zip(neighbors.images.par_chunks(CHUNK))
        .map(|((fs, chunk), images)| {
            let (mut e, mut wxx, mut wyy, mut wxy, mut c) = (0.0, 0.0, 0.0, 0.0, 0);
            for ((f, &[i, j]), &[m, n]) in fs.iter_mut().zip(chunk).zip(images) {
                let (i, j) = (i as usize, j as usize);
                *f = Vec2::ZERO;
                if let Some((de, d, fp)) = pair_term(pos, radius, cell, potential, i, j, [m, n]) {
                    e += de;
                    *f = fp;
                    wxx += d.x * fp.x;
                    wyy += d.y * fp.y;
                    wxy += d.x * fp.y;
                    c += 1;
                }
            }
            (e, wxx, wyy, wxy, c)
        })
        .collect();
    let pf = &out.pair_forces;
    let (start, inc) = (&neighbors.incident_start, &neighbors.incident);
    out.forces.resize(pos.len(), Vec2::ZERO);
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
    let (mut energy, mut virial, mut contacts) = (0.0, [[0.0; 2]; 2], 0);
    for (e, wxx, wyy, wxy, c) in sums {
        energy += e;
        virial[0][0] += wxx;
        virial[1][1] += wyy;
        virial[0][1] += wxy;
        contacts += c;
    }
    virial[1][0] = virial[0][1];
    out.energy = energy;
    out.virial = virial;
    out.contacts = contacts;
}

/// The contacts (i, j, r_ij < r_c) among the candidate pairs of `neighbors`, in list order.
pub fn contact_pairs(
    pos: &[Vec2],
    radius: &[f64],
    cell: &Cell,
    neighbors: &Neighbors,
) -> Vec<[u32; 2]> {
    neighbors
        .pairs
        .iter()
        .zip(&neighbors.images)
        .filter(|(&[i, j], &im)| {
            let (i, j) = (i as usize, j as usize);
            let rc = radius[i] + radius[j];
            let r2 = cell.separation(pos[i], pos[j], im).norm2();
            r2 < rc * rc && r2 > 0.0
        })
        .map(|(&p, _)| p)
        .collect()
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
