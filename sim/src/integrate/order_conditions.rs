//! Butcher's order conditions, for the tableau tests (test-only).
//!
//! A Runge–Kutta method `(A, b)` has order `p` when, for every rooted tree
//! `τ` with `ρ(τ) ≤ p` vertices,
//!
//! ```text
//! Σᵢ bᵢ Φᵢ(τ) = 1/γ(τ)
//! Φᵢ(•) = 1,   Φᵢ([τ₁ … τₘ]) = Π_k Σⱼ aᵢⱼ Φⱼ(τ_k)
//! γ(•) = 1,    γ([τ₁ … τₘ]) = ρ · Π_k γ(τ_k)
//! ```
//!
//! (HNW I, §II.2, Theorem 2.13). A continuous extension `bᵢ(θ)` has order
//! `p` when `Σᵢ bᵢ(θ) Φᵢ(τ) = θ^ρ(τ)/γ(τ)` for the same trees and every
//! `θ ∈ [0, 1]` (HNW I, §II.6). There are 1, 1, 2, 4, 9, 20, 48, 115
//! trees of orders 1…8: checking them all catches any mistyped digit.

/// A rooted tree: its order, `γ`, and its children (indices into the list).
struct Tree {
    order: usize,
    gamma: f64,
    children: Vec<usize>,
}

/// All rooted trees with at most `max_order` vertices, by increasing order.
fn trees(max_order: usize) -> Vec<Tree> {
    let mut list = vec![Tree {
        order: 1,
        gamma: 1.0,
        children: Vec::new(),
    }];
    for n in 2..=max_order {
        let known = list.len();
        let mut found = Vec::new();
        multisets(&list[..known], n - 1, 0, &mut Vec::new(), &mut found);
        for children in found {
            let gamma = n as f64 * children.iter().map(|&c| list[c].gamma).product::<f64>();
            list.push(Tree {
                order: n,
                gamma,
                children,
            });
        }
    }
    list
}

/// Every non-decreasing index sequence from `from` whose trees' orders sum
/// to `remaining` (a multiset of subtrees).
fn multisets(
    list: &[Tree],
    remaining: usize,
    from: usize,
    cur: &mut Vec<usize>,
    out: &mut Vec<Vec<usize>>,
) {
    if remaining == 0 {
        out.push(cur.clone());
        return;
    }
    for i in from..list.len() {
        if list[i].order <= remaining {
            cur.push(i);
            multisets(list, remaining - list[i].order, i, cur, out);
            cur.pop();
        }
    }
}

/// `Φᵢ(τ)` for every tree and stage of the `s × s` matrix `a`.
fn elementary_weights(a: &[Vec<f64>], list: &[Tree]) -> Vec<Vec<f64>> {
    let s = a.len();
    let mut phi: Vec<Vec<f64>> = Vec::with_capacity(list.len());
    for tree in list {
        let mut v = vec![1.0; s];
        for &c in &tree.children {
            for (i, vi) in v.iter_mut().enumerate() {
                *vi *= (0..s)
                    .map(|j| a[i].get(j).copied().unwrap_or(0.0) * phi[c][j])
                    .sum::<f64>();
            }
        }
        phi.push(v);
    }
    phi
}

/// The worst relative residual `|γ Σ bᵢΦᵢ(τ) − 1|` over the trees of order ≤ `p`.
pub(crate) fn check_tableau(a: &[Vec<f64>], b: &[f64], p: usize) -> f64 {
    let list = trees(p);
    let phi = elementary_weights(a, &list);
    list.iter()
        .zip(&phi)
        .map(|(t, ph)| {
            let sum: f64 = b.iter().zip(ph).map(|(bi, p)| bi * p).sum();
            (t.gamma * sum - 1.0).abs()
        })
        .fold(0.0, f64::max)
}

/// The worst residual `γ |Σ bᵢ(θ) Φᵢ(τ) − θ^ρ/γ|` over trees of order ≤ `p`
/// and a set of `θ` in `(0, 1]`, for dense weights `weights(θ)`.
pub(crate) fn check_dense(a: &[Vec<f64>], weights: &dyn Fn(f64) -> Vec<f64>, p: usize) -> f64 {
    let list = trees(p);
    let phi = elementary_weights(a, &list);
    let mut worst: f64 = 0.0;
    for theta in [0.1, 0.25, 0.4, 0.5, 0.6, 0.75, 0.9, 1.0] {
        let b = weights(theta);
        for (t, ph) in list.iter().zip(&phi) {
            let sum: f64 = b.iter().zip(ph).map(|(bi, p)| bi * p).sum();
            worst = worst.max((t.gamma * sum - theta.powi(t.order as i32)).abs());
        }
    }
    worst
}

/// The worst `|cᵢ − Σⱼ aᵢⱼ|`.
pub(crate) fn row_sum_defect(a: &[Vec<f64>], c: &[f64]) -> f64 {
    a.iter()
        .zip(c)
        .map(|(row, ci)| (row.iter().sum::<f64>() - ci).abs())
        .fold(0.0, f64::max)
}

#[test]
fn tree_counts_are_the_known_ones() {
    let list = trees(8);
    let counts: Vec<usize> = (1..=8)
        .map(|n| list.iter().filter(|t| t.order == n).count())
        .collect();
    assert_eq!(counts, [1, 1, 2, 4, 9, 20, 48, 115]);
}

#[test]
fn classical_rk4_is_exactly_fourth_order() {
    let a = vec![
        vec![0.0; 4],
        vec![0.5, 0.0, 0.0, 0.0],
        vec![0.0, 0.5, 0.0, 0.0],
        vec![0.0, 0.0, 1.0, 0.0],
    ];
    let b = [1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0];
    assert!(check_tableau(&a, &b, 4) < 1e-15);
    assert!(check_tableau(&a, &b, 5) > 0.1);
}
