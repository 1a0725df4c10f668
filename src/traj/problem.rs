//! The one place typed trajectories become solver vectors: the sparse convex QP of a
//! trajectory, solved with Clarabel.
//!
//! Variables `x = (p_0..p_M, v_0..v_M, a_0..a_{M-1}, r)` (`M` steps of `T_s`). Constraints:
//!
//! ```text
//! p_0 = p0, v_0 = v0, v_M = 0                                   (start, end at rest)
//! p_{k+1} = p_k + T_s v_k + (T_s²/2) a_k,  v_{k+1} = v_k + T_s a_k   (docs/semantics.md, vehicle model)
//! |v_k^j| <= vmax^j,  |a_k^j| <= amax^j
//! c_i · p_{k_i} + d_i >= r                                      (every margin row)
//! c_i · p_{k_i} + d_i >= 0                                      (every floor row)
//! |p_k^j - c_k^j| <= Δ                                          (trust region, when given)
//! ```
//!
//! Objective, by [`Goal`]: maximize `r - W E` (`E = T_s sum |a_k|²`), minimize `E` with
//! `r = R` fixed, or maximize a linear model `g · p - W E` (smooth robustness, linearized).
//! The problem data is explicit; the solver keeps no state between calls.

use crate::coord::Enu;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};

/// An affine margin on the position at step `k`: `c · p_k + d >= r`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Margin {
    /// The step.
    pub k: usize,
    /// Coefficients on `p_k`.
    pub c: Enu,
    /// Constant.
    pub d: f64,
}

impl Margin {
    /// The row's value on positions `p`: `c · p_k + d`.
    pub fn at(&self, p: &[Enu]) -> f64 {
        let x = p[self.k];
        self.c.x * x.x + self.c.y * x.y + self.c.z * x.z + self.d
    }
}

/// What the QP optimizes.
#[derive(Clone, Debug, PartialEq)]
pub enum Goal {
    /// Maximize the common margin `r` minus `energy_weight · E`.
    MaxMargin {
        /// `W >= 0`.
        energy_weight: f64,
    },
    /// Minimize `E` with every margin at least `margin`.
    MinEnergy {
        /// `R`.
        margin: f64,
    },
    /// Maximize `g · p - energy_weight · E` (no margin rows are used).
    Linear {
        /// `g_k` per step.
        gradient: Vec<Enu>,
        /// `W >= 0`.
        energy_weight: f64,
    },
}

/// A trajectory QP.
#[derive(Clone, Debug, PartialEq)]
pub struct Qp {
    /// `T_s`.
    pub dt: f64,
    /// Steps `M`.
    pub steps: usize,
    /// Initial position and velocity.
    pub p0: Enu,
    /// Initial velocity.
    pub v0: Enu,
    /// Per-axis limits.
    pub vmax: [f64; 3],
    /// Per-axis limits.
    pub amax: [f64; 3],
    /// Margin rows (`>= r`).
    pub margins: Vec<Margin>,
    /// Floor rows (`>= 0`): a margin that is held, not maximized (the safety floor of a
    /// best-effort plan, its offset already in `d`).
    pub floors: Vec<Margin>,
    /// The objective.
    pub goal: Goal,
    /// Trust region: centres per step and half-width, metres.
    pub trust: Option<(Vec<Enu>, f64)>,
}

/// The solver's answer.
#[derive(Clone, Debug, PartialEq)]
pub struct QpSolution {
    /// Accelerations `a_0..a_{M-1}`, clamped to the limits.
    pub accel: Vec<Enu>,
    /// The common margin `r` reached.
    pub margin: f64,
    /// Interior-point iterations.
    pub iterations: u32,
}

/// Why the QP has no answer.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum QpError {
    /// No trajectory meets the constraints (for example the margin asked for).
    #[error("no trajectory meets the constraints (the solver proved the problem infeasible)")]
    Infeasible,
    /// The solver stopped without an answer.
    #[error("the QP solver stopped without a solution ({0})")]
    Solver(String),
    /// Non-finite problem data.
    #[error("the QP has non-finite data ({0})")]
    NotFinite(&'static str),
}

struct Builder {
    rows: usize,
    i: Vec<usize>,
    j: Vec<usize>,
    v: Vec<f64>,
    b: Vec<f64>,
}

impl Builder {
    /// Adds the row `sum coef x + s = rhs`.
    fn row(&mut self, terms: &[(usize, f64)], rhs: f64) {
        for &(j, v) in terms {
            if v != 0.0 {
                self.i.push(self.rows);
                self.j.push(j);
                self.v.push(v);
            }
        }
        self.b.push(rhs);
        self.rows += 1;
    }
}

impl Qp {
    fn p(&self, k: usize, j: usize) -> usize {
        3 * k + j
    }
    fn v(&self, k: usize, j: usize) -> usize {
        3 * (self.steps + 1) + 3 * k + j
    }
    fn a(&self, k: usize, j: usize) -> usize {
        6 * (self.steps + 1) + 3 * k + j
    }
    fn r(&self) -> usize {
        6 * (self.steps + 1) + 3 * self.steps
    }

    fn check(&self) -> Result<(), QpError> {
        let finite = |e: &Enu| e.x.is_finite() && e.y.is_finite() && e.z.is_finite();
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(QpError::NotFinite("sample time"));
        }
        if !finite(&self.p0) || !finite(&self.v0) {
            return Err(QpError::NotFinite("initial state"));
        }
        if self
            .margins
            .iter()
            .chain(&self.floors)
            .any(|m| !finite(&m.c) || !m.d.is_finite() || m.k > self.steps)
        {
            return Err(QpError::NotFinite("margin rows"));
        }
        if let Goal::Linear { gradient, .. } = &self.goal {
            if gradient.len() != self.steps + 1 || !gradient.iter().all(finite) {
                return Err(QpError::NotFinite("gradient"));
            }
        }
        Ok(())
    }

    /// Solves the QP.
    ///
    /// # Errors
    /// Infeasible constraints, a solver failure, or non-finite data.
    pub fn solve(&self) -> Result<QpSolution, QpError> {
        self.check()?;
        let m = self.steps;
        let n = self.r() + 1;
        let dt = self.dt;
        let mut bd = Builder {
            rows: 0,
            i: Vec::new(),
            j: Vec::new(),
            v: Vec::new(),
            b: Vec::new(),
        };
        // Equalities.
        let (p0, v0) = (self.p0.to_array(), self.v0.to_array());
        for j in 0..3 {
            bd.row(&[(self.p(0, j), 1.0)], p0[j]);
            bd.row(&[(self.v(0, j), 1.0)], v0[j]);
            bd.row(&[(self.v(m, j), 1.0)], 0.0);
        }
        for k in 0..m {
            for j in 0..3 {
                bd.row(
                    &[
                        (self.p(k + 1, j), 1.0),
                        (self.p(k, j), -1.0),
                        (self.v(k, j), -dt),
                        (self.a(k, j), -0.5 * dt * dt),
                    ],
                    0.0,
                );
                bd.row(
                    &[
                        (self.v(k + 1, j), 1.0),
                        (self.v(k, j), -1.0),
                        (self.a(k, j), -dt),
                    ],
                    0.0,
                );
            }
        }
        let fixed_r = match self.goal {
            Goal::MinEnergy { margin } => Some(margin),
            Goal::Linear { .. } => Some(0.0),
            Goal::MaxMargin { .. } => None,
        };
        if let Some(r) = fixed_r {
            bd.row(&[(self.r(), 1.0)], r);
        }
        let n_eq = bd.rows;
        // Inequalities: s = b - A x >= 0.
        for k in 0..=m {
            for j in 0..3 {
                bd.row(&[(self.v(k, j), 1.0)], self.vmax[j]);
                bd.row(&[(self.v(k, j), -1.0)], self.vmax[j]);
            }
        }
        for k in 0..m {
            for j in 0..3 {
                bd.row(&[(self.a(k, j), 1.0)], self.amax[j]);
                bd.row(&[(self.a(k, j), -1.0)], self.amax[j]);
            }
        }
        if !matches!(self.goal, Goal::Linear { .. }) {
            for mg in &self.margins {
                let c = mg.c.to_array();
                bd.row(
                    &[
                        (self.p(mg.k, 0), -c[0]),
                        (self.p(mg.k, 1), -c[1]),
                        (self.p(mg.k, 2), -c[2]),
                        (self.r(), 1.0),
                    ],
                    mg.d,
                );
            }
        }
        for mg in &self.floors {
            let c = mg.c.to_array();
            bd.row(
                &[
                    (self.p(mg.k, 0), -c[0]),
                    (self.p(mg.k, 1), -c[1]),
                    (self.p(mg.k, 2), -c[2]),
                ],
                mg.d,
            );
        }
        if let Some((centres, radius)) = &self.trust {
            for (k, c) in centres.iter().enumerate().take(m + 1) {
                for (j, cj) in c.to_array().iter().enumerate() {
                    bd.row(&[(self.p(k, j), 1.0)], cj + radius);
                    bd.row(&[(self.p(k, j), -1.0)], radius - cj);
                }
            }
        }
        let n_ineq = bd.rows - n_eq;
        // Objective: (1/2) x' P x + q' x.
        let (w, mut q) = match &self.goal {
            Goal::MaxMargin { energy_weight } => (*energy_weight, vec![0.0; n]),
            Goal::MinEnergy { .. } => (1.0, vec![0.0; n]),
            Goal::Linear { energy_weight, .. } => (*energy_weight, vec![0.0; n]),
        };
        if let Goal::MaxMargin { .. } = self.goal {
            q[self.r()] = -1.0;
        }
        if let Goal::Linear { gradient, .. } = &self.goal {
            for (k, g) in gradient.iter().enumerate() {
                for (j, gj) in g.to_array().iter().enumerate() {
                    q[self.p(k, j)] = -gj;
                }
            }
        }
        // A tiny weight keeps the energy-free problems strictly convex in a (a unique, smooth
        // answer among equally robust ones).
        let w = w.max(1e-6);
        let diag: Vec<usize> = (0..m)
            .flat_map(|k| (0..3).map(move |j| (k, j)))
            .map(|(k, j)| self.a(k, j))
            .collect();
        let pmat = CscMatrix::new_from_triplets(
            n,
            n,
            diag.clone(),
            diag.clone(),
            vec![2.0 * w * dt; diag.len()],
        );
        let amat = CscMatrix::new_from_triplets(bd.rows, n, bd.i, bd.j, bd.v);
        let cones = [
            SupportedConeT::ZeroConeT(n_eq),
            SupportedConeT::NonnegativeConeT(n_ineq),
        ];
        // Micrometre accuracy is plenty for metres of robustness; the defaults (1e-8) cost
        // a third more iterations. Iterative refinement of each KKT solve doubles the time
        // per iteration and changes neither the iterations nor the plans (measured on the
        // missions: same rho to 1e-6; `tests/plan.rs` checks the plans).
        let settings = DefaultSettings {
            verbose: false,
            iterative_refinement_enable: false,
            max_iter: 200,
            presolve_enable: false,
            tol_gap_abs: 1e-6,
            tol_gap_rel: 1e-6,
            tol_feas: 1e-6,
            tol_ktratio: 1e-5,
            ..DefaultSettings::default()
        };
        let mut solver = DefaultSolver::new(&pmat, &q, &amat, &bd.b, &cones, settings)
            .map_err(|e| QpError::Solver(e.to_string()))?;
        solver.solve();
        let status = solver.solution.status;
        match status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {}
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                return Err(QpError::Infeasible)
            }
            other => return Err(QpError::Solver(format!("{other:?}"))),
        }
        let x = &solver.solution.x;
        // Clamped to the limits: the solver meets them only to its tolerance.
        let accel = (0..m)
            .map(|k| {
                let c = |j: usize| x[self.a(k, j)].clamp(-self.amax[j], self.amax[j]);
                Enu::new(c(0), c(1), c(2))
            })
            .collect();
        Ok(QpSolution {
            accel,
            margin: x[self.r()],
            iterations: solver.solution.iterations,
        })
    }
}
