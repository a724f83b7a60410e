//! A nested-dissection fill-reducing ordering of a Hessian's disc graph, as an alternative
//! to faer's AMD (measured in `cargo xtask bench --orderings`).
//!
//! A 2D contact network is a planar-like graph: separators of O(sqrt(N)) discs split it in
//! halves, and eliminating the halves first and the separator last bounds the fill of L by
//! O(N log N) (George 1973). Separators here are BFS level sets from a pseudo-peripheral
//! disc: the level where the visited count passes half. Deterministic (it depends on the
//! pattern only).

use super::Hessian;

/// Blocks with at most this many discs are not dissected further.
const LEAF: usize = 64;

/// The elimination order of the DOFs of `h` by nested dissection of its disc graph, as
/// (forward, inverse): `forward[k]` is the DOF eliminated k-th, `inverse[dof]` its position.
pub fn nested_dissection(h: &Hessian) -> (Vec<usize>, Vec<usize>) {
    let nb = h.disc_of.len();
    // symmetric block adjacency from the upper pattern (column 2b holds rows 2a, a <= b)
    let mut deg = vec![0usize; nb + 1];
    let mut edges = Vec::new();
    for b in 0..nb {
        for p in h.col_ptr[2 * b]..h.col_ptr[2 * b + 1] {
            let r = h.row_idx[p];
            if r.is_multiple_of(2) && r / 2 != b {
                edges.push((r / 2, b));
            }
        }
    }
    for &(a, b) in &edges {
        deg[a + 1] += 1;
        deg[b + 1] += 1;
    }
    for b in 0..nb {
        deg[b + 1] += deg[b];
    }
    let mut adj = vec![0usize; deg[nb]];
    let mut fill = deg.clone();
    for &(a, b) in &edges {
        adj[fill[a]] = b;
        fill[a] += 1;
        adj[fill[b]] = a;
        fill[b] += 1;
    }
    let g = Graph { start: deg, adj };
    let mut order = Vec::with_capacity(nb);
    let mut mark = vec![u32::MAX; nb];
    let mut level = vec![0u32; nb];
    let mut seen = vec![0u32; nb];
    // a stack of tasks: a set is emitted (leaf or separator) or split in two halves plus its
    // separator, which is emitted after both halves
    let mut tag = 1u32;
    let mut stamp = 0u32;
    let mut pending: Vec<Task> = vec![Task::Split((0..nb).collect())];
    while let Some(task) = pending.pop() {
        let set = match task {
            Task::Emit(s) => {
                order.extend_from_slice(&s);
                continue;
            }
            Task::Split(s) => s,
        };
        if set.len() <= LEAF {
            order.extend_from_slice(&set);
            continue;
        }
        tag += 1;
        for &v in &set {
            mark[v] = tag;
        }
        // pseudo-peripheral start: the last disc of a BFS from the first, twice
        let mut root = set[0];
        let mut visited = Vec::new();
        for _ in 0..2 {
            stamp += 1;
            g.bfs(
                root,
                [tag, stamp],
                &mark,
                &mut seen,
                &mut level,
                &mut visited,
            );
            root = *visited.last().expect("root visited");
        }
        stamp += 1;
        g.bfs(
            root,
            [tag, stamp],
            &mark,
            &mut seen,
            &mut level,
            &mut visited,
        );
        if visited.len() < set.len() {
            // disconnected: the component and the rest, no separator needed
            tag += 1;
            for &v in &visited {
                mark[v] = tag;
            }
            let rest: Vec<usize> = set.iter().copied().filter(|&v| mark[v] != tag).collect();
            pending.push(Task::Split(rest));
            pending.push(Task::Split(visited));
            continue;
        }
        // the level where the count passes half is the separator
        let half = set.len() / 2;
        let mut cut = level[visited[half]];
        if cut == 0 {
            cut = 1;
        }
        let (mut a, mut b, mut s) = (Vec::new(), Vec::new(), Vec::new());
        for &v in &visited {
            match level[v].cmp(&cut) {
                std::cmp::Ordering::Less => a.push(v),
                std::cmp::Ordering::Equal => s.push(v),
                std::cmp::Ordering::Greater => b.push(v),
            }
        }
        if a.is_empty() || b.is_empty() {
            order.extend_from_slice(&set);
            continue;
        }
        pending.push(Task::Emit(s));
        pending.push(Task::Split(b));
        pending.push(Task::Split(a));
    }
    debug_assert_eq!(order.len(), nb);
    let mut fwd = Vec::with_capacity(2 * nb);
    for &b in &order {
        fwd.push(2 * b);
        fwd.push(2 * b + 1);
    }
    let mut inv = vec![0usize; 2 * nb];
    for (k, &d) in fwd.iter().enumerate() {
        inv[d] = k;
    }
    (fwd, inv)
}

enum Task {
    Split(Vec<usize>),
    Emit(Vec<usize>),
}

struct Graph {
    start: Vec<usize>,
    adj: Vec<usize>,
}

impl Graph {
    /// BFS from `root` over the discs with `mark == tag`; `visited` in BFS order, `level`
    /// their distance from the root.
    /// `seen` holds the stamp `key[1]` of the last call that reached each disc (unique per
    /// call).
    fn bfs(
        &self,
        root: usize,
        key: [u32; 2],
        mark: &[u32],
        seen: &mut [u32],
        level: &mut [u32],
        out: &mut Vec<usize>,
    ) {
        let [tag, stamp] = key;
        out.clear();
        out.push(root);
        seen[root] = stamp;
        level[root] = 0;
        let mut k = 0;
        while k < out.len() {
            let v = out[k];
            k += 1;
            for &w in &self.adj[self.start[v]..self.start[v + 1]] {
                if mark[w] == tag && seen[w] != stamp {
                    seen[w] = stamp;
                    level[w] = level[v] + 1;
                    out.push(w);
                }
            }
        }
    }
}
