//! Compiling a formula against a signal's channels and sample time: names become channel
//! indices, intervals become sample counts, `in_box` becomes a polytope (a conjunction of
//! half-spaces).

use super::formula::{Cmp, Formula, Interval, LinExpr, Predicate, VectorRef};
use super::signal::Signal;

/// Why a formula cannot be evaluated on a signal.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum CompileError {
    /// A signal name the signal does not have.
    #[error("the formula reads `{0}`, which the signal does not have (channels: {1})")]
    UnknownChannel(String, String),
    /// A vector name the signal does not declare.
    #[error("the formula tests vector `{0}`, which the signal does not declare")]
    UnknownVector(String),
    /// An interval bound that is not a whole number of samples.
    #[error("the interval bound {bound} s is not a whole number of samples of {dt} s")]
    Interval {
        /// The bound, seconds.
        bound: f64,
        /// The sample time.
        dt: f64,
    },
    /// `in_box` corners that do not match the vector.
    #[error("in_box on `{vector}` ({n} channels) has corners with {m} components")]
    BoxDimension {
        /// The vector.
        vector: String,
        /// Its channel count.
        n: usize,
        /// The corner length.
        m: usize,
    },
}

/// A half-space `sum_i c_i x_i + c_0`, robustness of a predicate.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Affine {
    pub terms: Vec<(usize, f64)>,
    pub constant: f64,
}

impl Affine {
    #[inline]
    pub fn eval(&self, signal: &Signal, k: usize) -> f64 {
        let mut v = self.constant;
        for &(i, c) in &self.terms {
            v += c * signal.samples(i)[k];
        }
        v
    }
}

/// A window in samples, relative to the evaluation sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Window {
    pub lo: usize,
    pub hi: usize,
}

#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Op {
    True,
    False,
    Affine(Affine),
    /// The conjunction of half-spaces (an `in_box`), evaluated without a node per face.
    Polytope(Vec<Affine>),
    Not(usize),
    And(Vec<usize>),
    Or(Vec<usize>),
    Implies(usize, usize),
    /// `None`: to the end of the trace.
    Always(Option<Window>, usize),
    Eventually(Option<Window>, usize),
    Until(Window, usize, usize),
    Next(usize),
    Once(Window, usize),
    Historically(Window, usize),
}

/// A formula ready to evaluate: nodes in post-order (children before parents), the root last.
#[derive(Clone, Debug, PartialEq)]
pub struct Compiled {
    pub(crate) nodes: Vec<Op>,
}

impl Compiled {
    /// Compiles `f` for `signal`'s channels and sample time.
    ///
    /// # Errors
    /// Unknown channels or vectors, interval bounds that are not whole numbers of samples.
    pub fn new(f: &Formula, signal: &Signal) -> Result<Self, CompileError> {
        let mut c = Compiled { nodes: Vec::new() };
        c.add(f, signal)?;
        Ok(c)
    }

    /// The root node.
    pub(crate) fn root(&self) -> usize {
        self.nodes.len() - 1
    }

    fn push(&mut self, op: Op) -> usize {
        self.nodes.push(op);
        self.nodes.len() - 1
    }

    fn add(&mut self, f: &Formula, s: &Signal) -> Result<usize, CompileError> {
        let dt = s.dt();
        let op = match f {
            Formula::True => Op::True,
            Formula::False => Op::False,
            Formula::Atom(p) => return self.atom(p, s),
            Formula::Not(g) => Op::Not(self.add(g, s)?),
            Formula::And(fs) => Op::And(
                fs.iter()
                    .map(|g| self.add(g, s))
                    .collect::<Result<_, _>>()?,
            ),
            Formula::Or(fs) => Op::Or(
                fs.iter()
                    .map(|g| self.add(g, s))
                    .collect::<Result<_, _>>()?,
            ),
            Formula::Implies(a, b) => {
                let a = self.add(a, s)?;
                Op::Implies(a, self.add(b, s)?)
            }
            Formula::Always(iv, g) => {
                let w = iv.map(|iv| window(iv, dt)).transpose()?;
                Op::Always(w, self.add(g, s)?)
            }
            Formula::Eventually(iv, g) => {
                let w = iv.map(|iv| window(iv, dt)).transpose()?;
                Op::Eventually(w, self.add(g, s)?)
            }
            Formula::Until(iv, a, b) => {
                let w = window(*iv, dt)?;
                let a = self.add(a, s)?;
                Op::Until(w, a, self.add(b, s)?)
            }
            Formula::Next(g) => Op::Next(self.add(g, s)?),
            Formula::Once(iv, g) => Op::Once(window(*iv, dt)?, self.add(g, s)?),
            Formula::Historically(iv, g) => Op::Historically(window(*iv, dt)?, self.add(g, s)?),
        };
        Ok(self.push(op))
    }

    fn atom(&mut self, p: &Predicate, s: &Signal) -> Result<usize, CompileError> {
        match p {
            Predicate::Linear { lhs, cmp, rhs } => {
                // <=, <: rhs - lhs;  >=, >: lhs - rhs.
                let (pos, neg) = match cmp {
                    Cmp::Le | Cmp::Lt => (rhs, lhs),
                    Cmp::Ge | Cmp::Gt => (lhs, rhs),
                };
                let mut a = Affine {
                    terms: Vec::new(),
                    constant: 0.0,
                };
                add_scaled(&mut a, pos, 1.0, s)?;
                add_scaled(&mut a, neg, -1.0, s)?;
                Ok(self.push(Op::Affine(a)))
            }
            Predicate::InBox {
                vector,
                lo,
                hi,
                yaw,
            } => {
                let (label, chans): (String, Vec<String>) = match vector {
                    VectorRef::Named(n) => (
                        n.clone(),
                        s.vector(n)
                            .ok_or_else(|| CompileError::UnknownVector(n.clone()))?
                            .to_vec(),
                    ),
                    VectorRef::Channels(c) => (format!("[{}]", c.join(", ")), c.clone()),
                };
                if lo.len() != chans.len() || hi.len() != chans.len() {
                    return Err(CompileError::BoxDimension {
                        vector: label,
                        n: chans.len(),
                        m: lo.len(),
                    });
                }
                let idx: Vec<usize> = chans
                    .iter()
                    .map(|c| channel(c, s))
                    .collect::<Result<_, _>>()?;
                Ok(self.push(Op::Polytope(box_faces(&idx, lo, hi, *yaw))))
            }
        }
    }
}

/// The faces of a box as half-spaces `lo_j <= q_j` and `q_j <= hi_j`, where `q` is the vector
/// in the box's frame (the first two components turned by `-yaw` about the box centre).
fn box_faces(idx: &[usize], lo: &[f64], hi: &[f64], yaw: f64) -> Vec<Affine> {
    let mut faces = Vec::with_capacity(2 * idx.len());
    for j in 0..idx.len() {
        if yaw != 0.0 && j < 2 && idx.len() >= 2 {
            // q_0 = c_0 + cos(yaw)(v_0 - c_0) + sin(yaw)(v_1 - c_1)
            // q_1 = c_1 - sin(yaw)(v_0 - c_0) + cos(yaw)(v_1 - c_1)
            let (sn, cs) = yaw.sin_cos();
            let c0 = (lo[0] + hi[0]) / 2.0;
            let c1 = (lo[1] + hi[1]) / 2.0;
            let (a0, a1) = if j == 0 { (cs, sn) } else { (-sn, cs) };
            let cj = if j == 0 { c0 } else { c1 };
            let offset = cj - a0 * c0 - a1 * c1;
            faces.push(Affine {
                terms: vec![(idx[0], a0), (idx[1], a1)],
                constant: offset - lo[j],
            });
            faces.push(Affine {
                terms: vec![(idx[0], -a0), (idx[1], -a1)],
                constant: hi[j] - offset,
            });
        } else {
            faces.push(Affine {
                terms: vec![(idx[j], 1.0)],
                constant: -lo[j],
            });
            faces.push(Affine {
                terms: vec![(idx[j], -1.0)],
                constant: hi[j],
            });
        }
    }
    faces
}

fn channel(name: &str, s: &Signal) -> Result<usize, CompileError> {
    s.channel(name)
        .ok_or_else(|| CompileError::UnknownChannel(name.to_string(), s.names().join(", ")))
}

fn add_scaled(a: &mut Affine, e: &LinExpr, sign: f64, s: &Signal) -> Result<(), CompileError> {
    a.constant += sign * e.constant;
    for (c, name) in &e.terms {
        a.terms.push((channel(name, s)?, sign * c));
    }
    Ok(())
}

/// Seconds to samples: each bound must be a whole number of `dt` (within 1e-9).
fn window(iv: Interval, dt: f64) -> Result<Window, CompileError> {
    let n = |bound: f64| {
        let r = bound / dt;
        if (r - r.round()).abs() > 1e-9 || r < 0.0 {
            Err(CompileError::Interval { bound, dt })
        } else {
            Ok(r.round() as usize)
        }
    };
    Ok(Window {
        lo: n(iv.lo)?,
        hi: n(iv.hi)?,
    })
}
