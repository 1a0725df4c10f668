//! Formulas: predicates over named real channels, combined by boolean and temporal operators.
//!
//! The grammar is the seed paper's (not, and, or, implies, always, eventually, until, next)
//! plus the past-time `once` and `historically`, and unbounded `always`/`eventually` that
//! run to the end of the trace. Intervals are in seconds ([`Interval`]); they are turned into
//! sample counts once, against the signal's sample time, when a formula is compiled
//! ([`super::Compiled`]).

/// A closed time interval `[lo, hi]`, seconds, relative to the time of evaluation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interval {
    /// Lower bound, seconds (>= 0).
    pub lo: f64,
    /// Upper bound, seconds (>= lo).
    pub hi: f64,
}

impl Interval {
    /// `[lo, hi]` seconds.
    pub const fn new(lo: f64, hi: f64) -> Self {
        Interval { lo, hi }
    }
}

/// A comparison in a linear predicate.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Cmp {
    /// `<=`
    Le,
    /// `<`
    Lt,
    /// `>=`
    Ge,
    /// `>`
    Gt,
}

impl Cmp {
    /// The operator as written.
    pub fn symbol(self) -> &'static str {
        match self {
            Cmp::Le => "<=",
            Cmp::Lt => "<",
            Cmp::Ge => ">=",
            Cmp::Gt => ">",
        }
    }
}

/// A linear expression `c_0 + sum_i c_i x_i` over named channels.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct LinExpr {
    /// `(coefficient, channel)` terms, in the order written.
    pub terms: Vec<(f64, String)>,
    /// The constant term.
    pub constant: f64,
}

impl LinExpr {
    /// A single channel `x`.
    pub fn var(name: &str) -> Self {
        LinExpr {
            terms: vec![(1.0, name.to_string())],
            constant: 0.0,
        }
    }

    /// A constant.
    pub fn constant(c: f64) -> Self {
        LinExpr {
            terms: Vec::new(),
            constant: c,
        }
    }
}

/// The channels a box test reads: a named vector of the signal or an explicit list.
#[derive(Clone, Debug, PartialEq)]
pub enum VectorRef {
    /// A vector declared by the signal's schema, e.g. `p` for `[x, y, z]`.
    Named(String),
    /// Channels listed in place, e.g. `[x, y, z]`.
    Channels(Vec<String>),
}

/// An atomic proposition.
#[derive(Clone, Debug, PartialEq)]
pub enum Predicate {
    /// `lhs CMP rhs`, robustness `rhs - lhs` for `<=`/`<` and `lhs - rhs` for `>=`/`>`.
    Linear {
        /// Left side.
        lhs: LinExpr,
        /// The comparison.
        cmp: Cmp,
        /// Right side.
        rhs: LinExpr,
    },
    /// `in_box(v, lo, hi[, yaw])`: the vector lies in the box, robustness
    /// `min_j min(v_j - lo_j, hi_j - v_j)` (the box robustness of the mission semantics). With a
    /// `yaw`, the first two components are turned by `-yaw` about the box centre first.
    InBox {
        /// The vector tested.
        vector: VectorRef,
        /// Lower corner.
        lo: Vec<f64>,
        /// Upper corner.
        hi: Vec<f64>,
        /// Rotation of the box about its centre in the plane of the first two components.
        yaw: f64,
    },
}

/// An STL formula.
#[derive(Clone, Debug, PartialEq)]
pub enum Formula {
    /// Always satisfied: robustness `+inf`.
    True,
    /// Never satisfied: robustness `-inf`.
    False,
    /// An atomic proposition.
    Atom(Predicate),
    /// `not f`: `rho = -rho_f`.
    Not(Box<Formula>),
    /// `f_1 and f_2 and ...`: `rho = min_i rho_i`.
    And(Vec<Formula>),
    /// `f_1 or f_2 or ...`: `rho = max_i rho_i`.
    Or(Vec<Formula>),
    /// `f implies g`: `rho = max(-rho_f, rho_g)`.
    Implies(Box<Formula>, Box<Formula>),
    /// `always[a,b] f`, or `always f` to the end of the trace (`None`).
    Always(Option<Interval>, Box<Formula>),
    /// `eventually[a,b] f`, or `eventually f` to the end of the trace.
    Eventually(Option<Interval>, Box<Formula>),
    /// `f until[a,b] g`: `max_{t' in t+[a,b]} min(rho_g(t'), min_{t'' in [t,t']} rho_f(t''))`
    /// (the seed's definition; `f` must hold up to and including `t'`).
    Until(Interval, Box<Formula>, Box<Formula>),
    /// `next f`: `rho_f` at the next sample.
    Next(Box<Formula>),
    /// `once[a,b] f` (past): `max_{t' in t-[a,b]} rho_f(t')`.
    Once(Interval, Box<Formula>),
    /// `historically[a,b] f` (past): `min_{t' in t-[a,b]} rho_f(t')`.
    Historically(Interval, Box<Formula>),
}

impl Formula {
    /// `in_box(vector, lo, hi)` on a named vector.
    pub fn in_box(vector: &str, lo: [f64; 3], hi: [f64; 3], yaw: f64) -> Formula {
        Formula::Atom(Predicate::InBox {
            vector: VectorRef::Named(vector.to_string()),
            lo: lo.to_vec(),
            hi: hi.to_vec(),
            yaw,
        })
    }

    /// `always[lo,hi] self`.
    pub fn always(self, lo: f64, hi: f64) -> Formula {
        Formula::Always(Some(Interval::new(lo, hi)), Box::new(self))
    }

    /// `eventually[lo,hi] self`.
    pub fn eventually(self, lo: f64, hi: f64) -> Formula {
        Formula::Eventually(Some(Interval::new(lo, hi)), Box::new(self))
    }

    /// The number of nodes in the formula tree.
    pub fn size(&self) -> usize {
        1 + self.children().iter().map(|c| c.size()).sum::<usize>()
    }

    /// The direct subformulas.
    pub fn children(&self) -> Vec<&Formula> {
        match self {
            Formula::True | Formula::False | Formula::Atom(_) => vec![],
            Formula::Not(f)
            | Formula::Always(_, f)
            | Formula::Eventually(_, f)
            | Formula::Next(f)
            | Formula::Once(_, f)
            | Formula::Historically(_, f) => vec![f],
            Formula::And(fs) | Formula::Or(fs) => fs.iter().collect(),
            Formula::Implies(a, b) | Formula::Until(_, a, b) => vec![a, b],
        }
    }
}

impl std::ops::Not for Formula {
    type Output = Formula;
    /// `not self`.
    fn not(self) -> Formula {
        Formula::Not(Box::new(self))
    }
}
