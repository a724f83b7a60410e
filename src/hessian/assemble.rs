//! Assembly of the sparse Hessian from the contacts of the one pair kernel.

use super::{Hessian, NO_DOF};
use crate::cell::Cell;
use crate::neighbor::Neighbors;
use crate::pair::{pair_block, PairView};
use crate::potential::PairPotential;
use crate::vec2::Vec2;

/// The upper-triangle CSC pattern of a 2x2-block matrix: block column b holds the blocks of
/// its upper neighbours `upper[start[b]..start[b] + deg[b]]` (increasing) and its diagonal
/// block, so DOF column 2b has 2 deg + 1 rows and 2b + 1 has 2 deg + 2 (rows sorted).
pub(super) fn block_columns(
    upper: &[u32],
    start: &[usize],
    deg: &[usize],
) -> (Vec<usize>, Vec<usize>) {
    let nb = deg.len();
    let mut col_ptr = Vec::with_capacity(2 * nb + 1);
    col_ptr.push(0usize);
    let mut row_idx = Vec::new();
    for b in 0..nb {
        let nbrs = &upper[start[b]..start[b] + deg[b]];
        for c in 0..2 {
            for &a in nbrs {
                row_idx.push(2 * a as usize);
                row_idx.push(2 * a as usize + 1);
            }
            row_idx.push(2 * b);
            if c == 1 {
                row_idx.push(2 * b + 1);
            }
            col_ptr.push(row_idx.len());
        }
    }
    (col_ptr, row_idx)
}

/// Calls `f(i, j, r_ij, K)` for every contact between active discs, in list order, with K
/// the contact's [`pair_block`]. The contacts are the force pass's, through the one pair
/// kernel [`PairView::contact`].
pub(super) fn for_each_contact<P: PairPotential, F: FnMut(usize, usize, Vec2, [f64; 3])>(
    view: &PairView,
    potential: &P,
    active: &[bool],
    mut f: F,
) {
    for_each_pair(view, potential, active, false, |i, j, c| {
        if let Some((d, k)) = c {
            f(i, j, d, k)
        }
    })
}

/// Calls `f(i, j, Some((r_ij, K)))` for every contact between active discs, in list order;
/// with `all`, also `f(i, j, None)` for every other list pair of active discs.
fn for_each_pair<P: PairPotential, F: FnMut(usize, usize, Option<(Vec2, [f64; 3])>)>(
    view: &PairView,
    potential: &P,
    active: &[bool],
    all: bool,
    mut f: F,
) {
    assert_eq!(view.pos.len(), active.len(), "one active flag per disc");
    view.for_each_pair(|i, j, c| {
        if !(active[i] && active[j]) {
            return;
        }
        match c {
            Some(c) => f(i, j, Some((c.d, pair_block(potential, &c)))),
            None if all => f(i, j, None),
            None => {}
        }
    });
}

/// Assembles the Hessian H = d^2E/dx dx, in k, of the contacts between active discs
/// (`active[i]` false for rattlers), over the active discs' DOFs with the lowest-index active
/// disc pinned. `pos`, `radius` (in d), `cell` and `neighbors` are those of the force
/// evaluation ([`crate::system::System`]'s state and list). O(contacts).
pub fn assemble<P: PairPotential>(
    pos: &[Vec2],
    radius: &[f64],
    cell: &Cell,
    neighbors: &Neighbors,
    potential: &P,
    active: &[bool],
) -> Hessian {
    let view = PairView::new(pos, radius, cell, neighbors);
    assemble_with(&view, potential, active, false)
}

/// The same matrix as [`assemble`], with explicit zero blocks for every neighbor-list pair
/// of active discs that is not in contact: its sparsity pattern, and so faer's symbolic
/// analysis in [`super::FactorCache`], survives contacts opening and closing until the neighbor
/// list is rebuilt. Costs ~30% more fill.
pub fn assemble_on_neighbors<P: PairPotential>(
    pos: &[Vec2],
    radius: &[f64],
    cell: &Cell,
    neighbors: &Neighbors,
    potential: &P,
    active: &[bool],
) -> Hessian {
    let view = PairView::new(pos, radius, cell, neighbors);
    assemble_with(&view, potential, active, true)
}

fn assemble_with<P: PairPotential>(
    view: &PairView,
    potential: &P,
    active: &[bool],
    on_neighbors: bool,
) -> Hessian {
    let n = view.pos.len();
    let mut block_of = vec![NO_DOF; n];
    let mut disc_of = Vec::new();
    let pinned = active.iter().position(|&a| a);
    for i in 0..n {
        if active[i] && Some(i) != pinned {
            block_of[i] = disc_of.len() as u32;
            disc_of.push(i as u32);
        }
    }
    let nb = disc_of.len();
    // the contacts, as (block of i, block of j, K); blocks increase with the disc index, so
    // bi < bj whenever both exist
    let mut list: Vec<(u32, u32, [f64; 3])> = Vec::new();
    let mut contacts = 0;
    for_each_pair(view, potential, active, on_neighbors, |i, j, c| {
        let k = c.map_or([0.0; 3], |(_, k)| k);
        contacts += usize::from(k != [0.0; 3]);
        list.push((block_of[i], block_of[j], k));
    });
    // upper neighbours of each block (lo < hi, in column hi), in increasing lo: counting sort
    // by hi of a list already ordered by lo
    let mut start = vec![0usize; nb + 1];
    for &(a, b, _) in &list {
        if a != NO_DOF && b != NO_DOF {
            start[b as usize + 1] += 1;
        }
    }
    for b in 0..nb {
        start[b + 1] += start[b];
    }
    let mut upper = vec![0u32; start[nb]];
    let mut fill = start.clone();
    // slot of each contact's off-diagonal block within its column's neighbour list
    let mut slot = vec![usize::MAX; list.len()];
    for (c, &(a, b, _)) in list.iter().enumerate() {
        if a == NO_DOF || b == NO_DOF {
            continue;
        }
        let b = b as usize;
        let f = fill[b];
        if f > start[b] && upper[f - 1] == a {
            slot[c] = f - 1 - start[b]; // the same pair twice (through two images): merge
        } else {
            upper[f] = a;
            slot[c] = f - start[b];
            fill[b] += 1;
        }
    }
    let deg: Vec<usize> = (0..nb).map(|b| fill[b] - start[b]).collect();
    let (col_ptr, row_idx) = block_columns(&upper, &start, &deg);
    let mut values = vec![0.0; row_idx.len()];
    let diag = |values: &mut [f64], b: usize, k: &[f64; 3]| {
        let (c0, c1) = (col_ptr[2 * b], col_ptr[2 * b + 1]);
        let d = 2 * deg[b];
        values[c0 + d] += k[0]; // (2b, 2b)
        values[c1 + d] += k[1]; // (2b, 2b+1)
        values[c1 + d + 1] += k[2]; // (2b+1, 2b+1)
    };
    for (c, &(a, b, k)) in list.iter().enumerate() {
        if a != NO_DOF {
            diag(&mut values, a as usize, &k);
        }
        if b != NO_DOF {
            diag(&mut values, b as usize, &k);
        }
        if a != NO_DOF && b != NO_DOF {
            let (b, s) = (b as usize, 2 * slot[c]);
            let (c0, c1) = (col_ptr[2 * b], col_ptr[2 * b + 1]);
            values[c0 + s] -= k[0]; // (2a, 2b)
            values[c0 + s + 1] -= k[1]; // (2a+1, 2b)
            values[c1 + s] -= k[1]; // (2a, 2b+1)
            values[c1 + s + 1] -= k[2]; // (2a+1, 2b+1)
        }
    }
    Hessian {
        n,
        pinned,
        block_of,
        disc_of,
        contacts,
        network: None,
        decoupled: Vec::new(),
        col_ptr,
        row_idx,
        values,
    }
}
