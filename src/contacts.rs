//! The contact network: coordination number z and rattler removal.

use serde::Serialize;

/// Minimum number of contacts for a disc to be mechanically stable in 2D (d + 1).
pub const MIN_CONTACTS: usize = 3;

/// Contact statistics of a configuration.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct ContactStats {
    /// Number of contacts (pairs with r_ij < r_c).
    pub contacts: usize,
    /// Mean coordination z = 2 contacts / N.
    pub z: f64,
    /// Mean coordination of the non-rattlers, 2 contacts_nr / (N - rattlers); 0 if all rattle.
    pub z_nr: f64,
    /// Rattler flags, one per disc.
    #[serde(skip)]
    pub rattler: Vec<bool>,
    /// Number of rattlers.
    pub rattlers: usize,
}

/// Marks rattlers: discs with fewer than [`MIN_CONTACTS`] contacts are removed, together with
/// their contacts, repeatedly until every remaining disc has at least that many.
/// Returns the per-disc flags.
pub fn rattlers(n: usize, contacts: &[[u32; 2]]) -> Vec<bool> {
    let mut degree = vec![0usize; n];
    // adjacency in CSR form
    let mut start = vec![0usize; n + 1];
    for &[i, j] in contacts {
        start[i as usize + 1] += 1;
        start[j as usize + 1] += 1;
    }
    for k in 0..n {
        start[k + 1] += start[k];
    }
    let mut fill = start.clone();
    let mut adj = vec![0u32; 2 * contacts.len()];
    for &[i, j] in contacts {
        adj[fill[i as usize]] = j;
        fill[i as usize] += 1;
        adj[fill[j as usize]] = i;
        fill[j as usize] += 1;
    }
    for k in 0..n {
        degree[k] = start[k + 1] - start[k];
    }
    let mut rattler = vec![false; n];
    let mut stack: Vec<usize> = (0..n).filter(|&k| degree[k] < MIN_CONTACTS).collect();
    for &k in &stack {
        rattler[k] = true;
    }
    while let Some(k) = stack.pop() {
        for &m in &adj[start[k]..start[k + 1]] {
            let m = m as usize;
            if !rattler[m] {
                degree[m] -= 1;
                if degree[m] < MIN_CONTACTS {
                    rattler[m] = true;
                    stack.push(m);
                }
            }
        }
    }
    rattler
}

/// z, z without rattlers, and the rattlers, of `n` discs with the given contacts.
pub fn contact_stats(n: usize, contacts: &[[u32; 2]]) -> ContactStats {
    let rattler = rattlers(n, contacts);
    let nr = rattler.iter().filter(|&&r| r).count();
    let c_nr = contacts
        .iter()
        .filter(|&&[i, j]| !rattler[i as usize] && !rattler[j as usize])
        .count();
    ContactStats {
        contacts: contacts.len(),
        z: 2.0 * contacts.len() as f64 / n as f64,
        z_nr: if nr < n {
            2.0 * c_nr as f64 / (n - nr) as f64
        } else {
            0.0
        },
        rattlers: nr,
        rattler,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_triangle_of_triangles_keeps_its_core_and_drops_dangling_discs() {
        // discs 0..4 form K4 (every disc has 3 contacts); 4 hangs on 0 and 1 (2 contacts);
        // 5 hangs on 4 alone.
        let c = [
            [0, 1],
            [0, 2],
            [0, 3],
            [1, 2],
            [1, 3],
            [2, 3],
            [4, 0],
            [4, 1],
            [5, 4],
        ];
        let s = contact_stats(6, &c);
        assert_eq!(s.rattler, vec![false, false, false, false, true, true]);
        assert_eq!(s.rattlers, 2);
        assert_eq!(s.contacts, 9);
        assert!((s.z - 3.0).abs() < 1e-15);
        assert!((s.z_nr - 3.0).abs() < 1e-15); // 6 core contacts among 4 discs
    }

    #[test]
    fn removal_cascades() {
        // a chain of triangles: 0-1-2 triangle, 2-3, 3-4: everything rattles eventually
        let c = [[0, 1], [1, 2], [0, 2], [2, 3], [3, 4]];
        let s = contact_stats(5, &c);
        assert_eq!(s.rattlers, 5);
        assert_eq!(s.z_nr, 0.0);
    }

    #[test]
    fn a_disc_with_three_contacts_to_rattlers_is_a_rattler() {
        // 0 touches 1, 2, 3, which touch only 0
        let c = [[0, 1], [0, 2], [0, 3]];
        assert_eq!(contact_stats(4, &c).rattlers, 4);
    }
}
