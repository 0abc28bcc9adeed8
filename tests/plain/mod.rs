//! A plain, obviously-correct implementation of the training step, kept in the test suite as the
//! reference the fast engine (`auv_dgm::net::engine`) is checked against (issue #4, point 5).
//!
//! It shares nothing with the engine but the parameter layout (tensor names and offsets) and the
//! sampled batches. It uses a *different* differentiation method: the network is evaluated on
//! dual numbers with five tangents (forward mode gives `dV/dX` exactly), every scalar operation
//! of which is recorded on a tape of plain `f64` nodes; one reverse sweep of the tape gives the
//! loss gradient with respect to every parameter. The engine instead does reverse over reverse
//! on batched matrices. Slow (one tape node per scalar operation), so only for small networks.

use auv_dgm::net::engine::{InteriorBatch, TerminalBatch};
use auv_dgm::net::{Architecture, INPUTS, Output};
use std::cell::RefCell;
use std::ops::{Add, Mul, Neg, Sub};

/// One tape node: up to two parents with their local partial derivatives.
#[derive(Clone, Copy)]
struct Node {
    parents: [(usize, f64); 2],
}

thread_local! {
    static TAPE: RefCell<Vec<Node>> = const { RefCell::new(Vec::new()) };
}

const NONE: usize = usize::MAX;

/// A scalar on the tape.
#[derive(Clone, Copy)]
pub struct Var {
    index: usize,
    /// Its value.
    pub value: f64,
}

fn push(value: f64, parents: [(usize, f64); 2]) -> Var {
    TAPE.with(|t| {
        let mut t = t.borrow_mut();
        t.push(Node { parents });
        Var {
            index: t.len() - 1,
            value,
        }
    })
}

impl Var {
    /// A leaf (a parameter or a constant).
    pub fn leaf(value: f64) -> Var {
        push(value, [(NONE, 0.0); 2])
    }
    /// `tanh`, local derivative `1 - tanh^2`.
    pub fn tanh(self) -> Var {
        let y = self.value.tanh();
        push(y, [(self.index, 1.0 - y * y), (NONE, 0.0)])
    }
    /// `sqrt`, local derivative `1 / (2 sqrt)`.
    pub fn sqrt(self) -> Var {
        let y = self.value.sqrt();
        push(y, [(self.index, 0.5 / y), (NONE, 0.0)])
    }
}

impl Add for Var {
    type Output = Var;
    fn add(self, o: Var) -> Var {
        push(self.value + o.value, [(self.index, 1.0), (o.index, 1.0)])
    }
}
impl Sub for Var {
    type Output = Var;
    fn sub(self, o: Var) -> Var {
        push(self.value - o.value, [(self.index, 1.0), (o.index, -1.0)])
    }
}
impl Mul for Var {
    type Output = Var;
    fn mul(self, o: Var) -> Var {
        push(
            self.value * o.value,
            [(self.index, o.value), (o.index, self.value)],
        )
    }
}
impl Neg for Var {
    type Output = Var;
    fn neg(self) -> Var {
        push(-self.value, [(self.index, -1.0), (NONE, 0.0)])
    }
}

/// Clears the tape.
fn reset() {
    TAPE.with(|t| t.borrow_mut().clear());
}

/// `d out / d leaf` for the leaves `0..n` (the parameters, created first).
fn gradient(out: Var, n: usize) -> Vec<f64> {
    TAPE.with(|t| {
        let t = t.borrow();
        let mut adj = vec![0.0; t.len()];
        adj[out.index] = 1.0;
        for i in (0..=out.index).rev() {
            let a = adj[i];
            if a == 0.0 {
                continue;
            }
            for (p, w) in t[i].parents {
                if p != NONE {
                    adj[p] += a * w;
                }
            }
        }
        adj.truncate(n);
        adj
    })
}

/// A dual number: value and its derivatives along the five inputs, all on the tape.
#[derive(Clone, Copy)]
struct Dual {
    v: Var,
    d: [Var; INPUTS],
}

impl Dual {
    fn constant(v: f64, d: [f64; INPUTS]) -> Dual {
        Dual {
            v: Var::leaf(v),
            d: d.map(Var::leaf),
        }
    }
    /// `a + b`.
    fn add(self, o: Dual) -> Dual {
        Dual {
            v: self.v + o.v,
            d: std::array::from_fn(|k| self.d[k] + o.d[k]),
        }
    }
    /// `a * b`: `(a b)' = a' b + a b'`.
    fn mul(self, o: Dual) -> Dual {
        Dual {
            v: self.v * o.v,
            d: std::array::from_fn(|k| self.d[k] * o.v + self.v * o.d[k]),
        }
    }
    /// `a * p` for a parameter `p` (no tangent).
    fn scale(self, p: Var) -> Dual {
        Dual {
            v: self.v * p,
            d: self.d.map(|d| d * p),
        }
    }
    /// `a + p` for a parameter `p`.
    fn shift(self, p: Var) -> Dual {
        Dual {
            v: self.v + p,
            d: self.d,
        }
    }
    /// `tanh(a)`: `tanh(a)' = (1 - tanh(a)^2) a'`.
    fn tanh(self) -> Dual {
        let y = self.v.tanh();
        let one = Var::leaf(1.0);
        let k = one - y * y;
        Dual {
            v: y,
            d: self.d.map(|d| k * d),
        }
    }
    /// `1 - a`.
    fn one_minus(self) -> Dual {
        Dual {
            v: Var::leaf(1.0) - self.v,
            d: self.d.map(|d| -d),
        }
    }
}

/// The parameters, as tape leaves, by the authors' tensor names.
struct Params {
    arch: Architecture,
    leaves: Vec<Var>,
    tensors: Vec<auv_dgm::net::TensorSpec>,
}

impl Params {
    /// `tensor[row, col]`.
    fn at(&self, name: &str, row: usize, col: usize) -> Var {
        let t = self
            .tensors
            .iter()
            .find(|t| t.name == name)
            .unwrap_or_else(|| panic!("no tensor {name}"));
        self.leaves[t.offset + row * t.shape[1] + col]
    }
    /// Suffix of DGM layer `l`'s tensor names: `""`, `"_1"`, `"_2"`, ...
    fn suffix(l: usize) -> String {
        if l == 0 {
            String::new()
        } else {
            format!("_{l}")
        }
    }
}

/// `sum_i x_i A[i, j] + (sum_i s_i B[i, j]) + b_j` for every column `j`, then `tanh`.
fn dense(p: &Params, x: &[Dual], a: &str, s: Option<(&[Dual], &str)>, b: &str) -> Vec<Dual> {
    let w = p.arch.width;
    (0..w)
        .map(|j| {
            let mut acc = x[0].scale(p.at(a, 0, j));
            for (i, xi) in x.iter().enumerate().skip(1) {
                acc = acc.add(xi.scale(p.at(a, i, j)));
            }
            if let Some((s, bn)) = s {
                for (i, si) in s.iter().enumerate() {
                    acc = acc.add(si.scale(p.at(bn, i, j)));
                }
            }
            acc.shift(p.at(b, 0, j)).tanh()
        })
        .collect()
}

/// `V(X)` with its input tangents, straight from the paper's Figure 1 (see `auv_dgm::net`).
fn network(p: &Params, input: &[f64]) -> Dual {
    let x: Vec<Dual> = (0..INPUTS)
        .map(|k| Dual::constant(input[k], std::array::from_fn(|j| f64::from(j == k))))
        .collect();
    let mut s = dense(p, &x, "W", None, "b");
    for l in 0..p.arch.layers {
        let sfx = Params::suffix(l);
        let n = |g: &str, m: &str| format!("{m}{g}{sfx}");
        let z = dense(p, &x, &n("z", "U"), Some((&s, &n("z", "W"))), &n("z", "b"));
        let g = dense(p, &x, &n("g", "U"), Some((&s, &n("g", "W"))), &n("g", "b"));
        let r = dense(p, &x, &n("r", "U"), Some((&s, &n("r", "W"))), &n("r", "b"));
        let sr: Vec<Dual> = s.iter().zip(&r).map(|(a, b)| a.mul(*b)).collect();
        let h = dense(p, &x, &n("h", "U"), Some((&sr, &n("h", "W"))), &n("h", "b"));
        s = (0..p.arch.width)
            .map(|i| g[i].one_minus().mul(h[i]).add(z[i].mul(s[i])))
            .collect();
    }
    let mut v = s[0].scale(p.at("W_1", 0, 0));
    for (i, si) in s.iter().enumerate().skip(1) {
        v = v.add(si.scale(p.at("W_1", i, 0)));
    }
    let n = v.shift(p.at("b_1", 0, 0));
    match p.arch.output {
        Output::Value => n,
        // V = (T - t) N; (T - t) has tangent (-1, 0, 0, 0, 0).
        Output::TimeToGo { horizon } => {
            Dual::constant(horizon - input[0], [-1.0, 0.0, 0.0, 0.0, 0.0]).mul(n)
        }
    }
}

/// The loss `mean r^2 + mean (V(T, s) - K)^2` with `r = dV/dX . d - a |(dV/dvx, dV/dvy)| + c`
/// (`a` the batch's thrust)
/// (eqs. 8, 9 and 15), and its gradient. Returns `(interior, terminal, gradient)`.
pub fn loss_and_gradient(
    arch: Architecture,
    params: &[f64],
    interior: &InteriorBatch<f64>,
    terminal: &TerminalBatch<f64>,
) -> (f64, f64, Vec<f64>) {
    reset();
    let leaves: Vec<Var> = params.iter().map(|v| Var::leaf(*v)).collect();
    let p = Params {
        arch,
        leaves,
        tensors: arch.tensors(),
    };
    let (ni, nt) = (interior.c.len(), terminal.target.len());
    let mut li = Var::leaf(0.0);
    for i in 0..ni {
        let x = &interior.x[i * INPUTS..(i + 1) * INPUTS];
        let d = &interior.d[i * INPUTS..(i + 1) * INPUTS];
        let v = network(&p, x);
        let mut r = Var::leaf(interior.c[i]);
        for (vk, dk) in v.d.iter().zip(d) {
            r = r + *vk * Var::leaf(*dk);
        }
        let j = interior.control;
        r = r - Var::leaf(interior.gain) * (v.d[j] * v.d[j] + v.d[j + 1] * v.d[j + 1]).sqrt();
        li = li + r * r;
    }
    let mut lt = Var::leaf(0.0);
    for i in 0..nt {
        let v = network(&p, &terminal.x[i * INPUTS..(i + 1) * INPUTS]);
        let e = v.v - Var::leaf(terminal.target[i]);
        lt = lt + e * e;
    }
    let li = li * Var::leaf(1.0 / ni.max(1) as f64);
    let lt = lt * Var::leaf(1.0 / nt.max(1) as f64);
    let total = li + lt;
    let g = gradient(total, params.len());
    (li.value, lt.value, g)
}

/// Plain Adam (Kingma & Ba 2015, Algorithm 1, with the bias corrections applied to `m` and `v`).
pub struct PlainAdam {
    m: Vec<f64>,
    v: Vec<f64>,
    t: i32,
}

impl PlainAdam {
    /// Zero moments.
    pub fn new(n: usize) -> Self {
        PlainAdam {
            m: vec![0.0; n],
            v: vec![0.0; n],
            t: 0,
        }
    }
    /// One step.
    pub fn step(&mut self, params: &mut [f64], grad: &[f64], lr: f64, b1: f64, b2: f64, eps: f64) {
        self.t += 1;
        for i in 0..params.len() {
            self.m[i] = b1 * self.m[i] + (1.0 - b1) * grad[i];
            self.v[i] = b2 * self.v[i] + (1.0 - b2) * grad[i] * grad[i];
            let m_hat = self.m[i] / (1.0 - b1.powi(self.t));
            let v_hat = self.v[i] / (1.0 - b2.powi(self.t));
            params[i] -= lr * m_hat / (v_hat.sqrt() + eps);
        }
    }
}
