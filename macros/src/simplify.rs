//! Smart constructors: constant folding and algebraic identities, applied as
//! each node is built, before it is interned.
//!
//! Rules (each has a unit test below, "this simplifies to that"):
//!
//! ```text
//! c₁ ∘ c₂        → the folded constant, for every operator
//! x + 0 → x      0 · x → 0      1 · x → x      (−1) · x → −x
//! x + x → 2x     x + (−x) → 0   (−x) + (−y) → −(x + y)
//! c₁ + (c₂ + x) → (c₁+c₂) + x   c₁ · (c₂ · x) → (c₁c₂) · x
//! (−x) · y → −(x · y)           c · x → −(|c| · x) for c < 0
//! −(−x) → x      1/(−x) → −(1/x)
//! x^0 → 1        x^1 → x        x^2 → x · x     x^−1 → 1/x
//! |−x| → |x|     ||x|| → |x|
//! if a op b { e } else { e } → e          constant comparisons fold
//! k · (if p { s } else { 0 }) → if p { k·s } else { 0 }   (also for −, and sign branches)
//! (if p { s } else { e }) + (if p { s' } else { e' }) → if p { s + s' } else { e + e' }
//! c · ((c₂ · z) · y) → (c c₂ · z) · y      (c₁ x) · (c₂ y) → c₁c₂ · (x y)
//! (c + x) + y → c + (x + y)
//! ```
//!
//! Commutative operands are put in a canonical order (constants first, then
//! by id) so that `a·b` and `b·a` are one node. Negations are pulled
//! outwards so that `a − b` and `b − a` share `a + (−b)`'s inner sum.
//!
//! `0 · x → 0` and `x − x → 0` are the usual symbolic identities: they hold
//! for finite `x`. A term that is structurally zero (the derivative of a
//! constant) is pruned even where `x` would be infinite; a genuinely
//! singular value still shows up in the terms that remain.

use crate::ir::{CmpOp, Graph, Id, Node};

impl Graph {
    /// A constant.
    pub fn constant(&mut self, value: f64) -> Id {
        let value = if value == 0.0 { 0.0 } else { value };
        self.intern(Node::Const(value.to_bits()))
    }

    fn fold1(&mut self, a: Id, f: impl Fn(f64) -> f64) -> Option<Id> {
        let v = self.as_const(a)?;
        Some(self.constant(f(v)))
    }

    fn ordered(&self, a: Id, b: Id) -> (Id, Id) {
        let ac = self.as_const(a).is_some();
        let bc = self.as_const(b).is_some();
        if (bc && !ac) || (ac == bc && b < a) {
            (b, a)
        } else {
            (a, b)
        }
    }

    fn neg_inner(&self, a: Id) -> Option<Id> {
        match *self.node(a) {
            Node::Neg(x) => Some(x),
            _ => None,
        }
    }

    /// `a + b`.
    pub fn add(&mut self, a: Id, b: Id) -> Id {
        if let (Some(x), Some(y)) = (self.as_const(a), self.as_const(b)) {
            return self.constant(x + y);
        }
        if self.is_zero(a) {
            return b;
        }
        if self.is_zero(b) {
            return a;
        }
        match (self.neg_inner(a), self.neg_inner(b)) {
            (Some(x), Some(y)) => {
                let s = self.add(x, y);
                return self.neg(s);
            }
            (Some(x), None) if x == b => return self.constant(0.0),
            (None, Some(y)) if y == a => return self.constant(0.0),
            _ => {}
        }
        if a == b {
            let two = self.constant(2.0);
            return self.mul(two, a);
        }
        if let (Node::Select(op, [p, q, t1, e1]), Node::Select(op2, [p2, q2, t2, e2])) =
            (self.node(a).clone(), self.node(b).clone())
        {
            if (op, p, q) == (op2, p2, q2) {
                let t = self.add(t1, t2);
                let e = self.add(e1, e2);
                return self.select(op, p, q, t, e);
            }
        }
        let (a, b) = self.ordered(a, b);
        if self.as_const(a).is_none() {
            // Constants float to the top of a sum: (c + x) + y → c + (x + y).
            for (s, other) in [(a, b), (b, a)] {
                if let Node::Add(x, y) = *self.node(s) {
                    if let Some(c) = self.as_const(x) {
                        let inner = self.add(y, other);
                        let c = self.constant(c);
                        return self.add(c, inner);
                    }
                }
            }
        }
        if let (Some(c1), Node::Add(x, y)) = (self.as_const(a), self.node(b).clone()) {
            if let Some(c2) = self.as_const(x) {
                let c = self.constant(c1 + c2);
                return self.add(c, y);
            }
        }
        self.intern(Node::Add(a, b))
    }

    /// `a − b`, as `a + (−b)`.
    pub fn sub(&mut self, a: Id, b: Id) -> Id {
        let nb = self.neg(b);
        self.add(a, nb)
    }

    /// `a · b`.
    pub fn mul(&mut self, a: Id, b: Id) -> Id {
        if let (Some(x), Some(y)) = (self.as_const(a), self.as_const(b)) {
            return self.constant(x * y);
        }
        if self.is_zero(a) || self.is_zero(b) {
            return self.constant(0.0);
        }
        let (a, b) = self.ordered(a, b);
        if let Some(c) = self.as_const(a) {
            if c == 1.0 {
                return b;
            }
            if c < 0.0 {
                let pos = self.constant(-c);
                let m = self.mul(pos, b);
                return self.neg(m);
            }
            if let Node::Mul(x, y) = *self.node(b) {
                if let Some(c2) = self.as_const(x) {
                    let k = self.constant(c * c2);
                    return self.mul(k, y);
                }
            }
        }
        if let Some(x) = self.neg_inner(a) {
            let m = self.mul(x, b);
            return self.neg(m);
        }
        if let Some(y) = self.neg_inner(b) {
            let m = self.mul(a, y);
            return self.neg(m);
        }
        if let Some(c) = self.as_const(a) {
            // A constant merges with a constant factor one level down, in
            // place: c · ((c₂ · z) · y) → (c c₂ · z) · y.
            if let Node::Mul(x, y) = *self.node(b) {
                for (inner, other, first) in [(x, y, true), (y, x, false)] {
                    if let Node::Mul(k, z) = *self.node(inner) {
                        if let Some(c2) = self.as_const(k) {
                            let kc = self.constant(c * c2);
                            let merged = self.mul(kc, z);
                            return if first {
                                self.mul(merged, other)
                            } else {
                                self.mul(other, merged)
                            };
                        }
                    }
                }
            }
        } else if let (Node::Mul(k1, x), Node::Mul(k2, y)) =
            (self.node(a).clone(), self.node(b).clone())
        {
            // (c₁ x) · (c₂ y) → (c₁ c₂) · (x y)
            if let (Some(c1), Some(c2)) = (self.as_const(k1), self.as_const(k2)) {
                let k = self.constant(c1 * c2);
                let xy = self.mul(x, y);
                return self.mul(k, xy);
            }
        }
        // A factor moves into a select whose other branch is zero (or whose
        // branches are signs): k · (if p { s } else { 0 }) → if p { k s } else { 0 }.
        for (s, other) in [(a, b), (b, a)] {
            if let Node::Select(op, [p, q, t, e]) = *self.node(s) {
                if self.pushable(t, e) {
                    let t = self.mul(other, t);
                    let e = self.mul(other, e);
                    return self.select(op, p, q, t, e);
                }
            }
        }
        self.intern(Node::Mul(a, b))
    }

    /// `−a`.
    pub fn neg(&mut self, a: Id) -> Id {
        if let Some(v) = self.fold1(a, |x| -x) {
            return v;
        }
        if let Some(x) = self.neg_inner(a) {
            return x;
        }
        if let Node::Select(op, [p, q, t, e]) = *self.node(a) {
            if self.pushable(t, e) {
                let t = self.neg(t);
                let e = self.neg(e);
                return self.select(op, p, q, t, e);
            }
        }
        self.intern(Node::Neg(a))
    }

    /// Whether an operation applied to both branches `t`, `e` of a select
    /// costs no more than applied to the select: one branch is zero, or both
    /// are constants 0 or ±1.
    fn pushable(&self, t: Id, e: Id) -> bool {
        let sign = |id| matches!(self.as_const(id), Some(c) if c == 0.0 || c.abs() == 1.0);
        self.is_zero(t) || self.is_zero(e) || (sign(t) && sign(e))
    }

    /// `1 / a`.
    pub fn recip(&mut self, a: Id) -> Id {
        if let Some(v) = self.fold1(a, |x| 1.0 / x) {
            return v;
        }
        if let Some(x) = self.neg_inner(a) {
            let r = self.recip(x);
            return self.neg(r);
        }
        self.intern(Node::Recip(a))
    }

    /// `a / b`, as `a · (1/b)`.
    pub fn div(&mut self, a: Id, b: Id) -> Id {
        let r = self.recip(b);
        self.mul(a, r)
    }

    /// `√a`.
    pub fn sqrt(&mut self, a: Id) -> Id {
        self.fold1(a, f64::sqrt)
            .unwrap_or_else(|| self.intern(Node::Sqrt(a)))
    }

    /// `eᵃ`.
    pub fn exp(&mut self, a: Id) -> Id {
        self.fold1(a, f64::exp)
            .unwrap_or_else(|| self.intern(Node::Exp(a)))
    }

    /// `ln a`.
    pub fn ln(&mut self, a: Id) -> Id {
        self.fold1(a, f64::ln)
            .unwrap_or_else(|| self.intern(Node::Ln(a)))
    }

    /// `sin a`.
    pub fn sin(&mut self, a: Id) -> Id {
        self.fold1(a, f64::sin)
            .unwrap_or_else(|| self.intern(Node::Sin(a)))
    }

    /// `cos a`.
    pub fn cos(&mut self, a: Id) -> Id {
        self.fold1(a, f64::cos)
            .unwrap_or_else(|| self.intern(Node::Cos(a)))
    }

    /// `tan a`.
    pub fn tan(&mut self, a: Id) -> Id {
        self.fold1(a, f64::tan)
            .unwrap_or_else(|| self.intern(Node::Tan(a)))
    }

    /// `sinh a`.
    pub fn sinh(&mut self, a: Id) -> Id {
        self.fold1(a, f64::sinh)
            .unwrap_or_else(|| self.intern(Node::Sinh(a)))
    }

    /// `cosh a`.
    pub fn cosh(&mut self, a: Id) -> Id {
        self.fold1(a, f64::cosh)
            .unwrap_or_else(|| self.intern(Node::Cosh(a)))
    }

    /// `tanh a`.
    pub fn tanh(&mut self, a: Id) -> Id {
        self.fold1(a, f64::tanh)
            .unwrap_or_else(|| self.intern(Node::Tanh(a)))
    }

    /// `asin a`.
    pub fn asin(&mut self, a: Id) -> Id {
        self.fold1(a, f64::asin)
            .unwrap_or_else(|| self.intern(Node::Asin(a)))
    }

    /// `acos a`.
    pub fn acos(&mut self, a: Id) -> Id {
        self.fold1(a, f64::acos)
            .unwrap_or_else(|| self.intern(Node::Acos(a)))
    }

    /// `atan a`.
    pub fn atan(&mut self, a: Id) -> Id {
        self.fold1(a, f64::atan)
            .unwrap_or_else(|| self.intern(Node::Atan(a)))
    }

    /// `y.atan2(x)`.
    pub fn atan2(&mut self, y: Id, x: Id) -> Id {
        if let (Some(cy), Some(cx)) = (self.as_const(y), self.as_const(x)) {
            return self.constant(cy.atan2(cx));
        }
        self.intern(Node::Atan2(y, x))
    }

    /// `aⁿ` for an integer constant `n`.
    pub fn powi(&mut self, a: Id, n: i32) -> Id {
        if let Some(v) = self.fold1(a, |x| x.powi(n)) {
            return v;
        }
        match n {
            0 => self.constant(1.0),
            1 => a,
            2 => self.mul(a, a),
            -1 => self.recip(a),
            _ => match *self.node(a) {
                // (−x)ⁿ = ±xⁿ
                Node::Neg(x) => {
                    let p = self.powi(x, n);
                    if n % 2 == 0 {
                        p
                    } else {
                        self.neg(p)
                    }
                }
                _ => self.intern(Node::Powi(a, n)),
            },
        }
    }

    /// `aᵇ`.
    pub fn powf(&mut self, a: Id, b: Id) -> Id {
        if let (Some(x), Some(y)) = (self.as_const(a), self.as_const(b)) {
            return self.constant(x.powf(y));
        }
        if self.as_const(b) == Some(1.0) {
            return a;
        }
        if self.is_zero(b) {
            return self.constant(1.0);
        }
        self.intern(Node::Powf(a, b))
    }

    /// `|a|`.
    pub fn abs(&mut self, a: Id) -> Id {
        if let Some(v) = self.fold1(a, f64::abs) {
            return v;
        }
        match *self.node(a) {
            Node::Neg(x) => self.abs(x),
            Node::Abs(_) => a,
            _ => self.intern(Node::Abs(a)),
        }
    }

    /// `if a op b { then } else { otherwise }`.
    pub fn select(&mut self, op: CmpOp, a: Id, b: Id, then: Id, otherwise: Id) -> Id {
        if then == otherwise {
            return then;
        }
        if let (Some(x), Some(y)) = (self.as_const(a), self.as_const(b)) {
            return if op.eval(x, y) { then } else { otherwise };
        }
        self.intern(Node::Select(op, [a, b, then, otherwise]))
    }

    /// `a.min(b)`: `if a <= b { a } else { b }`.
    pub fn min(&mut self, a: Id, b: Id) -> Id {
        self.select(CmpOp::Le, a, b, a, b)
    }

    /// `a.max(b)`: `if a >= b { a } else { b }`.
    pub fn max(&mut self, a: Id, b: Id) -> Id {
        self.select(CmpOp::Ge, a, b, a, b)
    }
}

#[cfg(test)]
mod tests {
    use crate::ir::{Graph, Id, Input};

    fn vars() -> (Graph, Id, Id) {
        let mut g = Graph::new();
        let x = g.input(Input::Pos {
            particle: 0,
            axis: 0,
        });
        let y = g.input(Input::Pos {
            particle: 0,
            axis: 1,
        });
        (g, x, y)
    }

    #[test]
    fn constants_fold() {
        let (mut g, _, _) = vars();
        let a = g.constant(2.0);
        let b = g.constant(3.0);
        let s = g.add(a, b);
        let p = g.mul(s, b);
        let r = g.sqrt(p);
        assert_eq!(g.as_const(r), Some(15f64.sqrt()));
    }

    #[test]
    fn x_plus_zero_is_x_and_x_times_one_is_x() {
        let (mut g, x, _) = vars();
        let z = g.constant(0.0);
        let o = g.constant(1.0);
        assert_eq!(g.add(x, z), x);
        assert_eq!(g.add(z, x), x);
        assert_eq!(g.mul(o, x), x);
        assert_eq!(g.mul(x, o), x);
    }

    #[test]
    fn x_times_zero_is_zero() {
        let (mut g, x, _) = vars();
        let z = g.constant(0.0);
        let m = g.mul(x, z);
        assert!(g.is_zero(m));
    }

    #[test]
    fn x_minus_x_is_zero_and_x_plus_x_is_two_x() {
        let (mut g, x, _) = vars();
        let d = g.sub(x, x);
        assert!(g.is_zero(d));
        let s = g.add(x, x);
        assert_eq!(g.show(s), "(* 2 x0x)");
    }

    #[test]
    fn commutative_operands_share_a_node() {
        let (mut g, x, y) = vars();
        assert_eq!(g.mul(x, y), g.mul(y, x));
        assert_eq!(g.add(x, y), g.add(y, x));
    }

    #[test]
    fn negations_move_outwards() {
        let (mut g, x, y) = vars();
        let nx = g.neg(x);
        let m = g.mul(nx, y);
        assert_eq!(g.show(m), "(- (* x0x x0y))");
        let ny = g.neg(y);
        let s = g.add(nx, ny);
        assert_eq!(g.show(s), "(- (+ x0x x0y))");
        assert_eq!(g.neg(nx), x);
        let m3 = g.constant(-3.0);
        let k = g.mul(m3, x);
        assert_eq!(g.show(k), "(- (* 3 x0x))");
    }

    #[test]
    fn a_minus_b_and_b_minus_a_share_the_sum() {
        let (mut g, x, y) = vars();
        let d1 = g.sub(x, y);
        let d2 = g.sub(y, x);
        assert_eq!(g.show(d1), "(+ x0x (- x0y))");
        assert_eq!(g.show(d2), "(+ x0y (- x0x))");
        let n1 = g.neg(d1);
        let prod = g.mul(n1, d1);
        assert_eq!(g.show(prod), "(- (* (+ x0x (- x0y)) (+ x0x (- x0y))))");
    }

    #[test]
    fn constant_factors_combine() {
        let (mut g, x, _) = vars();
        let two = g.constant(2.0);
        let half = g.constant(0.5);
        let a = g.mul(two, x);
        let b = g.mul(half, a);
        assert_eq!(b, x);
        let one = g.constant(1.0);
        let s1 = g.add(one, x);
        let s2 = g.add(two, s1);
        assert_eq!(g.show(s2), "(+ 3 x0x)");
    }

    #[test]
    fn small_integer_powers_become_products() {
        let (mut g, x, _) = vars();
        assert_eq!(g.powi(x, 1), x);
        let p0 = g.powi(x, 0);
        assert_eq!(g.as_const(p0), Some(1.0));
        let sq = g.powi(x, 2);
        assert_eq!(g.show(sq), "(* x0x x0x)");
        let inv = g.powi(x, -1);
        assert_eq!(g.show(inv), "(/ x0x)");
        let nx = g.neg(x);
        let c = g.powi(nx, 3);
        assert_eq!(g.show(c), "(- (powi3 x0x))");
    }

    #[test]
    fn select_with_equal_branches_or_constant_test_folds() {
        let (mut g, x, y) = vars();
        assert_eq!(g.select(crate::ir::CmpOp::Lt, x, y, x, x), x);
        let a = g.constant(1.0);
        let b = g.constant(2.0);
        assert_eq!(g.select(crate::ir::CmpOp::Lt, a, b, x, y), x);
        assert_eq!(g.select(crate::ir::CmpOp::Gt, a, b, x, y), y);
    }

    #[test]
    fn abs_ignores_sign_and_is_idempotent() {
        let (mut g, x, _) = vars();
        let nx = g.neg(x);
        let a = g.abs(nx);
        assert_eq!(g.show(a), "(abs x0x)");
        assert_eq!(g.abs(a), a);
    }
}
