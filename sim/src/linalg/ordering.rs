//! Fill-reducing orderings of the particle graph for the direct solver.
//!
//! Factoring `A = L D Lᵀ` fills in block `(i, j)` of `L` whenever `i` and
//! `j` are both neighbours of a particle eliminated before them (the
//! *elimination graph*: eliminating a node joins its remaining neighbours
//! into a clique; George & Liu, *Computer Solution of Large Sparse Positive
//! Definite Systems*, 1981, ch. 5). The order of elimination decides the
//! fill and the work, so the particles are renumbered first:
//!
//! * **Minimum degree** (Tinney & Walker 1967; George & Liu 1989, "The
//!   evolution of the minimum degree ordering algorithm"): repeatedly
//!   eliminate a node of least current degree in the elimination graph,
//!   ties broken by the lower index so the result is deterministic. This
//!   is the exact (not approximate) rule, on an explicit elimination graph
//!   of sorted adjacency lists: simple, and cheap next to the many
//!   numerical factorisations it serves (the pattern rarely changes). On a
//!   chain it eliminates from the ends inward with no fill at all; on a
//!   cloth it behaves like a local nested dissection.
//! * **Reverse Cuthill–McKee** (Cuthill & McKee 1969; George 1971):
//!   breadth-first search from a pseudo-peripheral node (George & Liu's
//!   repeated-BFS heuristic), neighbours in increasing degree, the order
//!   reversed. It confines the factor to a narrow envelope (a chain becomes
//!   tridiagonal, a cloth banded with bandwidth ≈ its width).
//! * **Natural**: the particles' own order (for tests and comparisons).
//!
//! The graph has one node per particle taking part in the solve (fixed
//! particles are filtered out, see [`Filter`](super::Filter)) and an edge
//! wherever a force couples two of them (block `(i, j)` or `(j, i)` of `A`
//! is stored).

/// Which fill-reducing ordering the direct solver uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Ordering {
    /// Both minimum degree and reverse Cuthill–McKee, keeping the one whose
    /// factorisation needs fewer floating-point operations (default).
    #[default]
    Auto,
    /// Minimum degree.
    MinimumDegree,
    /// Reverse Cuthill–McKee.
    ReverseCuthillMcKee,
    /// The particles' own order.
    Natural,
}

/// An undirected graph in compressed adjacency form, without self loops:
/// the neighbours of node `i` are `adj[start[i] .. start[i + 1]]`, sorted.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Graph {
    start: Vec<usize>,
    adj: Vec<usize>,
}

impl Graph {
    /// The graph of `m` nodes with the given edges (either direction,
    /// repeats and self loops allowed; they are symmetrised and removed).
    pub fn from_edges(m: usize, edges: impl IntoIterator<Item = (usize, usize)>) -> Self {
        let mut pairs: Vec<(usize, usize)> = Vec::new();
        for (i, j) in edges {
            if i != j {
                pairs.push((i, j));
                pairs.push((j, i));
            }
        }
        pairs.sort_unstable();
        pairs.dedup();
        let mut start = vec![0; m + 1];
        for &(i, _) in &pairs {
            start[i + 1] += 1;
        }
        for i in 0..m {
            start[i + 1] += start[i];
        }
        Self {
            start,
            adj: pairs.into_iter().map(|(_, j)| j).collect(),
        }
    }

    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.start.len().saturating_sub(1)
    }

    /// True for a graph of no node.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The sorted neighbours of node `i`.
    pub fn neighbours(&self, i: usize) -> &[usize] {
        &self.adj[self.start[i]..self.start[i + 1]]
    }

    /// The degree of node `i`.
    pub fn degree(&self, i: usize) -> usize {
        self.start[i + 1] - self.start[i]
    }

    /// The elimination order (position → node) of `ordering`
    /// ([`Ordering::Auto`] is treated as minimum degree here; the choice
    /// between the two is made by the caller, which can count the fill).
    pub fn order(&self, ordering: Ordering) -> Vec<usize> {
        match ordering {
            Ordering::Natural => (0..self.len()).collect(),
            Ordering::ReverseCuthillMcKee => self.reverse_cuthill_mckee(),
            Ordering::Auto | Ordering::MinimumDegree => self.minimum_degree(),
        }
    }

    /// Minimum degree on the explicit elimination graph.
    pub fn minimum_degree(&self) -> Vec<usize> {
        use std::cmp::Reverse;
        use std::collections::BinaryHeap;
        let m = self.len();
        let mut adj: Vec<Vec<usize>> = (0..m).map(|i| self.neighbours(i).to_vec()).collect();
        let mut done = vec![false; m];
        let mut heap: BinaryHeap<Reverse<(usize, usize)>> =
            (0..m).map(|i| Reverse((adj[i].len(), i))).collect();
        let mut order = Vec::with_capacity(m);
        let mut merged = Vec::new();
        while let Some(Reverse((d, v))) = heap.pop() {
            // Stale entries (the degree changed since the push) are skipped.
            if done[v] || adj[v].len() != d {
                continue;
            }
            done[v] = true;
            order.push(v);
            let nb = std::mem::take(&mut adj[v]);
            for &a in &nb {
                // adj[a] ← (adj[a] ∪ nb) \ {a, v}: the clique of v's neighbours.
                merged.clear();
                let old = &adj[a];
                let (mut p, mut q) = (0, 0);
                while p < old.len() || q < nb.len() {
                    let next = match (old.get(p), nb.get(q)) {
                        (Some(&x), Some(&y)) if x == y => {
                            p += 1;
                            q += 1;
                            x
                        }
                        (Some(&x), Some(&y)) if x < y => {
                            p += 1;
                            x
                        }
                        (Some(_), Some(&y)) | (None, Some(&y)) => {
                            q += 1;
                            y
                        }
                        (Some(&x), None) => {
                            p += 1;
                            x
                        }
                        (None, None) => unreachable!("loop condition"),
                    };
                    if next != a && next != v {
                        merged.push(next);
                    }
                }
                std::mem::swap(&mut adj[a], &mut merged);
                heap.push(Reverse((adj[a].len(), a)));
            }
        }
        order
    }

    /// Breadth-first levels from `root` over the nodes not yet `placed`:
    /// the nodes in visiting order (neighbours by increasing degree) and
    /// the number of levels.
    fn bfs(&self, root: usize, placed: &[bool], seen: &mut [bool]) -> (Vec<usize>, usize) {
        let mut out = vec![root];
        seen[root] = true;
        let (mut head, mut levels) = (0, 0);
        let mut level_end = 1;
        let mut scratch = Vec::new();
        while head < out.len() {
            let v = out[head];
            head += 1;
            scratch.clear();
            scratch.extend(
                self.neighbours(v)
                    .iter()
                    .copied()
                    .filter(|&u| !placed[u] && !seen[u]),
            );
            scratch.sort_by_key(|&u| (self.degree(u), u));
            for &u in &scratch {
                seen[u] = true;
                out.push(u);
            }
            if head == level_end {
                levels += 1;
                level_end = out.len();
            }
        }
        for &u in &out {
            seen[u] = false;
        }
        (out, levels)
    }

    /// Reverse Cuthill–McKee, one component after another, each rooted at
    /// a pseudo-peripheral node.
    pub fn reverse_cuthill_mckee(&self) -> Vec<usize> {
        let m = self.len();
        let mut placed = vec![false; m];
        let mut seen = vec![false; m];
        let mut order = Vec::with_capacity(m);
        for start in 0..m {
            if placed[start] {
                continue;
            }
            // Pseudo-peripheral root: move to a least-degree node of the
            // last level while the eccentricity grows.
            let (mut root, mut visit, mut levels) = {
                let (v, l) = self.bfs(start, &placed, &mut seen);
                (start, v, l)
            };
            loop {
                let last_level = last_level_nodes(self, &visit, root, &placed);
                let candidate = last_level
                    .into_iter()
                    .min_by_key(|&u| (self.degree(u), u))
                    .unwrap_or(root);
                let (v, l) = self.bfs(candidate, &placed, &mut seen);
                if l > levels {
                    root = candidate;
                    visit = v;
                    levels = l;
                } else {
                    break;
                }
            }
            for &u in &visit {
                placed[u] = true;
            }
            order.extend(visit);
        }
        order.reverse();
        order
    }
}

/// The nodes of the deepest BFS level from `root` (distances recomputed
/// over the visited set).
fn last_level_nodes(g: &Graph, visit: &[usize], root: usize, placed: &[bool]) -> Vec<usize> {
    let mut dist = std::collections::HashMap::with_capacity(visit.len());
    dist.insert(root, 0usize);
    let mut queue = std::collections::VecDeque::from([root]);
    let mut deepest = 0;
    while let Some(v) = queue.pop_front() {
        let d = dist[&v];
        deepest = deepest.max(d);
        for &u in g.neighbours(v) {
            if !placed[u] && !dist.contains_key(&u) {
                dist.insert(u, d + 1);
                queue.push_back(u);
            }
        }
    }
    visit
        .iter()
        .copied()
        .filter(|u| dist.get(u) == Some(&deepest))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn is_permutation(order: &[usize], m: usize) -> bool {
        let mut seen = vec![false; m];
        order.len() == m
            && order
                .iter()
                .all(|&i| i < m && !std::mem::replace(&mut seen[i], true))
    }

    fn grid(n: usize) -> Graph {
        let p = |i: usize, j: usize| i * n + j;
        let mut e = Vec::new();
        for i in 0..n {
            for j in 0..n {
                if j + 1 < n {
                    e.push((p(i, j), p(i, j + 1)));
                }
                if i + 1 < n {
                    e.push((p(i, j), p(i + 1, j)));
                }
            }
        }
        Graph::from_edges(n * n, e)
    }

    #[test]
    fn every_ordering_is_a_permutation_including_disconnected_graphs() {
        let g = Graph::from_edges(7, [(0, 3), (3, 5), (1, 2), (2, 2), (5, 0)]);
        for o in [
            Ordering::MinimumDegree,
            Ordering::ReverseCuthillMcKee,
            Ordering::Natural,
        ] {
            assert!(is_permutation(&g.order(o), 7), "{o:?}");
        }
        assert_eq!(g.neighbours(2), &[1], "self loop removed");
        assert_eq!(g.neighbours(0), &[3, 5]);
    }

    #[test]
    fn minimum_degree_eliminates_a_shuffled_chain_from_its_ends() {
        // A path 0-1-...-9 numbered in a scrambled way: minimum degree
        // always picks a node of degree ≤ 1, i.e. an end of what is left.
        let label = [4, 9, 0, 7, 2, 5, 8, 1, 6, 3];
        let g = Graph::from_edges(10, (0..9).map(|k| (label[k], label[k + 1])));
        let order = g.minimum_degree();
        assert!(is_permutation(&order, 10));
        let mut remaining: Vec<usize> = label.to_vec();
        for v in order {
            let pos = remaining.iter().position(|&u| u == v).unwrap();
            assert!(pos == 0 || pos == remaining.len() - 1, "{v} is interior");
            remaining.remove(pos);
        }
    }

    #[test]
    fn reverse_cuthill_mckee_gives_a_grid_its_width_as_bandwidth() {
        let n = 8;
        let g = grid(n);
        // Scramble the numbering first so the natural order is bad.
        let scramble: Vec<usize> = (0..n * n).map(|i| (i * 37) % (n * n)).collect();
        let mut e = Vec::new();
        for i in 0..n * n {
            for &j in g.neighbours(i) {
                e.push((scramble[i], scramble[j]));
            }
        }
        let s = Graph::from_edges(n * n, e);
        let order = s.reverse_cuthill_mckee();
        assert!(is_permutation(&order, n * n));
        let mut pos = vec![0; n * n];
        for (k, &v) in order.iter().enumerate() {
            pos[v] = k;
        }
        let band = |pos: &[usize]| {
            (0..n * n)
                .flat_map(|i| s.neighbours(i).iter().map(move |&j| (i, j)))
                .map(|(i, j)| pos[i].abs_diff(pos[j]))
                .max()
                .unwrap()
        };
        let natural: Vec<usize> = (0..n * n).collect();
        assert!(band(&pos) <= n + 1, "bandwidth {}", band(&pos));
        assert!(band(&natural) > 2 * n, "the scrambled order is wide");
    }
}
