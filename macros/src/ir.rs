//! The expression IR: a hash-consed scalar DAG.
//!
//! A behaviour function is lowered to scalar expressions over the inputs
//!
//! ```text
//! x_{i,a}   position of particle i, component a ∈ {x, y, z}
//! v_{i,a}   velocity of particle i (used only by Ċ = Σ J·v + ∂C/∂t)
//! p_k       the f64 parameters
//! t         time (when the function has a `#[time]` argument)
//! ```
//!
//! Vectors never appear in the graph: every `Vec3` value is scalarised into
//! three component ids while parsing, so `a.dot(&b)` is
//! `a_x b_x + a_y b_y + a_z b_z`.
//!
//! Like egg's `RecExpr`, the graph is a flat `Vec` of [`Node`]s whose
//! children are [`Id`]s of *earlier* nodes (checked on insertion), so the
//! vector is already in topological order. Like egg's memo table, every node
//! is interned: inserting a node equal to an existing one returns the existing
//! id. Equal subexpressions are one node by construction, and common
//! subexpression elimination across `C`, `J`, `Ċ` and `H` costs nothing.
//!
//! Nodes are only created through the smart constructors of
//! [`simplify`](crate::simplify), which fold constants and apply algebraic
//! identities before interning.

use proc_macro2::TokenStream;
use std::collections::HashMap;

/// Index of a node in a [`Graph`]. Children always have smaller ids.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Id(u32);

impl Id {
    /// The position of the node in [`Graph::nodes`].
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

/// A leaf that is read from the evaluation's arguments.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Input {
    /// Component `axis` of the position of particle `particle`.
    Pos { particle: usize, axis: usize },
    /// Component `axis` of the velocity of particle `particle`.
    Vel { particle: usize, axis: usize },
    /// The `k`-th `f64` parameter.
    Param(usize),
    /// The time argument.
    Time,
}

/// The comparison of a [`Node::Select`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum CmpOp {
    Lt,
    Le,
    Gt,
    Ge,
    Eq,
    Ne,
}

impl CmpOp {
    /// Evaluate the comparison on constants.
    pub fn eval(self, a: f64, b: f64) -> bool {
        match self {
            CmpOp::Lt => a < b,
            CmpOp::Le => a <= b,
            CmpOp::Gt => a > b,
            CmpOp::Ge => a >= b,
            CmpOp::Eq => a == b,
            CmpOp::Ne => a != b,
        }
    }

    /// The Rust operator.
    pub fn symbol(self) -> &'static str {
        match self {
            CmpOp::Lt => "<",
            CmpOp::Le => "<=",
            CmpOp::Gt => ">",
            CmpOp::Ge => ">=",
            CmpOp::Eq => "==",
            CmpOp::Ne => "!=",
        }
    }
}

/// A sum written as one fused multiply-add (see [`Graph::fused_sums`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fused {
    /// `a · b + c`
    MulAdd { a: Id, b: Id, c: Id },
    /// `a · b − c`
    MulSub { a: Id, b: Id, c: Id },
    /// `c − a · b`
    NegMulAdd { a: Id, b: Id, c: Id },
}

/// One scalar operation. Subtraction is `a + (−b)` and division `a · (1/b)`,
/// so that `a − b` and `b − a`, or `a/b` and `c/b`, share nodes; the emitter
/// turns them back into `-` and `/` where that is cheaper.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum Node {
    /// A literal, stored by its bits (`-0.0` is normalised to `0.0`).
    Const(u64),
    /// An argument of the evaluation.
    Input(Input),
    /// A constant named by a path in the user's code (`MY_CONST`), read at
    /// run time; index into [`Graph::externs`]. Its derivative is zero.
    Extern(usize),
    Add(Id, Id),
    Mul(Id, Id),
    Neg(Id),
    Recip(Id),
    Sqrt(Id),
    Exp(Id),
    Ln(Id),
    Sin(Id),
    Cos(Id),
    Tan(Id),
    /// `sinh a`.
    Sinh(Id),
    /// `cosh a`.
    Cosh(Id),
    /// `tanh a`.
    Tanh(Id),
    Asin(Id),
    Acos(Id),
    Atan(Id),
    /// `y.atan2(x)`, children `(y, x)`.
    Atan2(Id, Id),
    Powi(Id, i32),
    Powf(Id, Id),
    Abs(Id),
    /// `if a op b { then } else { else }`, children `[a, b, then, else]`.
    /// Both branches are computed; the comparison picks one.
    Select(CmpOp, [Id; 4]),
}

impl Node {
    /// The children, in order.
    pub fn children(&self) -> Vec<Id> {
        match *self {
            Node::Const(_) | Node::Input(_) | Node::Extern(_) => vec![],
            Node::Neg(a)
            | Node::Recip(a)
            | Node::Sqrt(a)
            | Node::Exp(a)
            | Node::Ln(a)
            | Node::Sin(a)
            | Node::Cos(a)
            | Node::Tan(a)
            | Node::Sinh(a)
            | Node::Cosh(a)
            | Node::Tanh(a)
            | Node::Asin(a)
            | Node::Acos(a)
            | Node::Atan(a)
            | Node::Powi(a, _)
            | Node::Abs(a) => vec![a],
            Node::Add(a, b) | Node::Mul(a, b) | Node::Atan2(a, b) | Node::Powf(a, b) => {
                vec![a, b]
            }
            Node::Select(_, ids) => ids.to_vec(),
        }
    }

    /// Whether the node is an operation (emitted as a `let`), not a leaf.
    pub fn is_op(&self) -> bool {
        !matches!(self, Node::Const(_) | Node::Input(_) | Node::Extern(_))
    }
}

/// A constant of the user's code, named by its path.
#[derive(Clone)]
pub struct Extern {
    /// The path as written (tokens carry the user's span).
    pub path: TokenStream,
    /// Its text, the interning key and the name shown in dumps.
    pub text: String,
}

/// The hash-consed expression DAG.
#[derive(Default)]
pub struct Graph {
    nodes: Vec<Node>,
    memo: HashMap<Node, Id>,
    /// The constants named by path, see [`Node::Extern`].
    pub externs: Vec<Extern>,
}

impl Graph {
    /// An empty graph.
    pub fn new() -> Self {
        Self::default()
    }

    /// All nodes, in topological order.
    pub fn nodes(&self) -> &[Node] {
        &self.nodes
    }

    /// The id of the `i`-th node.
    pub fn node_id(&self, i: usize) -> Id {
        assert!(i < self.nodes.len());
        Id(i as u32)
    }

    /// The node behind `id`.
    pub fn node(&self, id: Id) -> &Node {
        &self.nodes[id.index()]
    }

    /// Intern `node` as is (no simplification): the existing id when an equal
    /// node exists. Panics if a child id does not come earlier (the RecExpr
    /// invariant).
    pub(crate) fn intern(&mut self, node: Node) -> Id {
        if let Some(&id) = self.memo.get(&node) {
            return id;
        }
        let id = Id(u32::try_from(self.nodes.len()).expect("expression graph too large"));
        for child in node.children() {
            assert!(
                child < id,
                "child {child:?} of a new node must come earlier"
            );
        }
        self.nodes.push(node.clone());
        self.memo.insert(node, id);
        id
    }

    /// The existing node equal to `node` as written (children in the order
    /// the smart constructors intern them), without creating it.
    pub fn find(&self, node: &Node) -> Option<Id> {
        self.memo.get(node).copied()
    }

    /// The value of a constant node.
    pub fn as_const(&self, id: Id) -> Option<f64> {
        match self.node(id) {
            Node::Const(bits) => Some(f64::from_bits(*bits)),
            _ => None,
        }
    }

    /// True when `id` is the constant 0.
    pub fn is_zero(&self, id: Id) -> bool {
        self.as_const(id) == Some(0.0)
    }

    /// Intern a leaf input.
    pub fn input(&mut self, input: Input) -> Id {
        self.intern(Node::Input(input))
    }

    /// Intern a constant named by a path.
    pub fn external(&mut self, path: TokenStream) -> Id {
        let text = path.to_string().replace(' ', "");
        let index = match self.externs.iter().position(|e| e.text == text) {
            Some(i) => i,
            None => {
                self.externs.push(Extern { path, text });
                self.externs.len() - 1
            }
        };
        self.intern(Node::Extern(index))
    }

    /// Every node reachable from `roots` (a mask indexed by node).
    pub fn live(&self, roots: &[Id]) -> Vec<bool> {
        let mut live = vec![false; self.nodes.len()];
        for &r in roots {
            live[r.index()] = true;
        }
        for i in (0..self.nodes.len()).rev() {
            if live[i] {
                for c in self.nodes[i].children() {
                    live[c.index()] = true;
                }
            }
        }
        live
    }

    /// How many times each node's value is used: once by each live node
    /// (`live` from [`live`](Self::live)) that has it as an operand, and
    /// once for each time it appears in `roots` (an output).
    pub fn uses(&self, roots: &[Id], live: &[bool]) -> Vec<usize> {
        let mut uses = vec![0usize; self.nodes.len()];
        for (i, n) in self.nodes.iter().enumerate() {
            if live[i] {
                for c in n.children() {
                    uses[c.index()] += 1;
                }
            }
        }
        for r in roots {
            uses[r.index()] += 1;
        }
        uses
    }

    /// Whether `id` is a negation `−b`.
    pub fn is_neg(&self, id: Id) -> bool {
        matches!(self.node(id), Node::Neg(_))
    }

    /// The live negations (`live` from [`live`](Self::live)) whose value
    /// nothing needs: every user is a sum, which an emitter writes as
    /// `a − b` instead of `a + (−b)` (exactly the same number), and none is
    /// an output in `roots`.
    pub fn subtracted_negations(&self, roots: &[Id], live: &[bool]) -> Vec<bool> {
        let mut value_uses = vec![0usize; self.nodes.len()];
        for (i, n) in self.nodes.iter().enumerate() {
            if live[i] {
                let sum = matches!(n, Node::Add(..));
                for c in n.children() {
                    if !(sum && self.is_neg(c)) {
                        value_uses[c.index()] += 1;
                    }
                }
            }
        }
        for r in roots {
            value_uses[r.index()] += 1;
        }
        (0..self.nodes.len())
            .map(|i| live[i] && matches!(self.nodes[i], Node::Neg(_)) && value_uses[i] == 0)
            .collect()
    }

    /// The sums an emitter writes as a fused multiply-add of a product of
    /// their own, and the products they absorb (then not written
    /// themselves).
    ///
    /// A live sum `x + y` (or `x − y`, `y − x`: the subtracted negations of
    /// [`subtracted_negations`](Self::subtracted_negations)) absorbs its
    /// operand `m = a · b` when `product(m)` gives `(a, b)` (a product the
    /// emitter would write as `a · b`), `m` is not an output and this sum
    /// is its only use (`uses`, outputs counted); through a negation, the
    /// negation must have no other use either. The first operand is tried
    /// first. With `every`, each such sum is fused whatever the latency
    /// model says (for code whose evaluations overlap, where the number of
    /// operations counts and not the length of one chain).
    pub fn fused_sums(
        &self,
        roots: &[Id],
        live: &[bool],
        uses: &[usize],
        every: bool,
        product: impl Fn(Id) -> Option<(Id, Id)>,
    ) -> (Vec<Option<Fused>>, Vec<bool>) {
        let n = self.nodes.len();
        let root = {
            let mut r = vec![false; n];
            roots.iter().for_each(|id| r[id.index()] = true);
            r
        };
        let mut fused = vec![None; n];
        let mut absorbed = vec![false; n];
        // When each value is ready in a rough latency model (cycles: a sum
        // or product 3, a fused multiply-add 4, a division 13, a square
        // root 15, anything else 20). A sum absorbs its product only if the
        // fused form is ready no later: `a·b + c` with `c` late is faster
        // as a product computed early and a sum (a chain of fused
        // multiply-adds through their addends waits 4 cycles per link
        // instead of 3).
        let mut ready = vec![0u32; n];
        let single = |id: Id, absorbed: &[bool]| {
            let i = id.index();
            if uses[i] == 1 && !root[i] && !absorbed[i] {
                product(id)
            } else {
                None
            }
        };
        for i in 0..n {
            let after =
                |ids: &[Id], ready: &[u32]| ids.iter().map(|c| ready[c.index()]).max().unwrap_or(0);
            let node = &self.nodes[i];
            ready[i] = match node {
                Node::Const(_) | Node::Input(_) | Node::Extern(_) => 0,
                Node::Neg(a) => ready[a.index()],
                Node::Add(..) | Node::Mul(..) => after(&node.children(), &ready) + 3,
                Node::Recip(_) => after(&node.children(), &ready) + 13,
                Node::Sqrt(_) => after(&node.children(), &ready) + 15,
                _ => after(&node.children(), &ready) + 20,
            };
            let Node::Add(x, y) = self.nodes[i] else {
                continue;
            };
            if !live[i] {
                continue;
            }
            // Whether a·b + c fused is ready no later than unfused.
            let worth = |a: Id, b: Id, c: Id, ready: &[u32]| {
                let (p, c) = (ready[a.index()].max(ready[b.index()]), ready[c.index()]);
                every || p.max(c) + 4 <= (p + 3).max(c) + 3
            };
            let lone_neg = |id: Id| uses[id.index()] == 1 && !root[id.index()];
            let inner = |id: Id| match self.nodes[id.index()] {
                Node::Neg(c) => c,
                _ => id,
            };
            let good = |m: Id, c: Id, absorbed: &[bool]| {
                single(m, absorbed).filter(|&(a, b)| worth(a, b, c, &ready))
            };
            let choice = match (self.is_neg(x), self.is_neg(y)) {
                (false, false) => good(x, y, &absorbed)
                    .map(|(a, b)| (x, Fused::MulAdd { a, b, c: y }))
                    .or_else(|| {
                        good(y, x, &absorbed).map(|(a, b)| (y, Fused::MulAdd { a, b, c: x }))
                    }),
                (false, true) | (true, false) => {
                    // p − q with p = x or y, q under the negation.
                    let (p, nq) = if self.is_neg(y) { (x, y) } else { (y, x) };
                    let q = inner(nq);
                    good(p, q, &absorbed)
                        .map(|(a, b)| (p, Fused::MulSub { a, b, c: q }))
                        .or_else(|| {
                            if lone_neg(nq) {
                                good(q, p, &absorbed)
                                    .map(|(a, b)| (q, Fused::NegMulAdd { a, b, c: p }))
                            } else {
                                None
                            }
                        })
                }
                (true, true) => None,
            };
            if let Some((m, f)) = choice {
                absorbed[m.index()] = true;
                fused[i] = Some(f);
                let (a, b, c) = match f {
                    Fused::MulAdd { a, b, c }
                    | Fused::MulSub { a, b, c }
                    | Fused::NegMulAdd { a, b, c } => (a, b, c),
                };
                ready[i] = after(&[a, b, c], &ready) + 4;
            }
        }
        (fused, absorbed)
    }

    /// The number of operations needed to compute `roots` as independent
    /// trees, without any sharing (the size before CSE).
    pub fn tree_ops(&self, roots: &[Id]) -> f64 {
        let mut size = vec![0.0f64; self.nodes.len()];
        for (i, n) in self.nodes.iter().enumerate() {
            if n.is_op() {
                size[i] = 1.0 + n.children().iter().map(|c| size[c.index()]).sum::<f64>();
            }
        }
        roots.iter().map(|r| size[r.index()]).sum()
    }

    #[cfg(test)]
    /// An s-expression, for tests: `(+ x_0_0 (- x_1_0))`.
    pub fn show(&self, id: Id) -> String {
        let mut s = String::new();
        self.show_into(id, &mut s);
        s
    }

    #[cfg(test)]
    fn show_into(&self, id: Id, s: &mut String) {
        use std::fmt::Write as _;
        let op = match self.node(id) {
            Node::Const(bits) => {
                let _ = write!(s, "{}", f64::from_bits(*bits));
                return;
            }
            Node::Input(Input::Pos { particle, axis }) => {
                let _ = write!(s, "x{particle}{}", ["x", "y", "z"][*axis]);
                return;
            }
            Node::Input(Input::Vel { particle, axis }) => {
                let _ = write!(s, "v{particle}{}", ["x", "y", "z"][*axis]);
                return;
            }
            Node::Input(Input::Param(k)) => {
                let _ = write!(s, "p{k}");
                return;
            }
            Node::Input(Input::Time) => {
                s.push('t');
                return;
            }
            Node::Extern(i) => {
                s.push_str(&self.externs[*i].text);
                return;
            }
            Node::Add(..) => "+".to_string(),
            Node::Mul(..) => "*".to_string(),
            Node::Neg(_) => "-".to_string(),
            Node::Recip(_) => "/".to_string(),
            Node::Sqrt(_) => "sqrt".to_string(),
            Node::Exp(_) => "exp".to_string(),
            Node::Ln(_) => "ln".to_string(),
            Node::Sin(_) => "sin".to_string(),
            Node::Cos(_) => "cos".to_string(),
            Node::Tan(_) => "tan".to_string(),
            Node::Sinh(_) => "sinh".to_string(),
            Node::Cosh(_) => "cosh".to_string(),
            Node::Tanh(_) => "tanh".to_string(),
            Node::Asin(_) => "asin".to_string(),
            Node::Acos(_) => "acos".to_string(),
            Node::Atan(_) => "atan".to_string(),
            Node::Atan2(..) => "atan2".to_string(),
            Node::Powi(_, n) => format!("powi{n}"),
            Node::Powf(..) => "powf".to_string(),
            Node::Abs(_) => "abs".to_string(),
            Node::Select(op, _) => format!("if{}", op.symbol()),
        };
        s.push('(');
        s.push_str(&op);
        for c in self.node(id).children() {
            s.push(' ');
            self.show_into(c, s);
        }
        s.push(')');
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equal_nodes_are_one_node() {
        let mut g = Graph::new();
        let a = g.input(Input::Pos {
            particle: 0,
            axis: 0,
        });
        let b = g.input(Input::Param(0));
        let s1 = g.intern(Node::Mul(a, b));
        let s2 = g.intern(Node::Mul(a, b));
        assert_eq!(s1, s2);
        assert_eq!(g.nodes().len(), 3);
    }

    #[test]
    fn tree_size_counts_shared_nodes_once_per_use() {
        let mut g = Graph::new();
        let a = g.input(Input::Param(0));
        let s = g.intern(Node::Sqrt(a));
        let m = g.intern(Node::Mul(s, s));
        assert_eq!(g.tree_ops(&[m]), 3.0);
    }
}
