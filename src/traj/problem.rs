//! The one place typed trajectories become solver vectors: the sparse convex QP of a
//! trajectory, solved with Clarabel.
//!
//! The acceleration is held over blocks of `B` steps (`B = 1` on every mission up to
//! [`MAX_BLOCKS`] steps; longer ones get the least `B` that keeps `NB = ceil(M / B)` within
//! it, [`steps_per_block`]). Variables, per block boundary `b = 0..NB` (steps `s_b = bB`,
//! `s_NB = M`, block lengths `L_b = s_{b+1} - s_b`):
//! `x = (P_0..P_NB, V_0..V_NB, A_0..A_{NB-1}, r_0..r_NB)`. Constraints:
//!
//! ```text
//! P_0 = p0, V_0 = v0, V_NB = 0                                   (start, end at rest)
//! P_{b+1} = P_b + L_b T_s V_b + (L_b T_s)²/2 A_b,  V_{b+1} = V_b + L_b T_s A_b
//! |V_b^j| <= vmax^j,  |A_b^j| <= amax^j
//! r_b = r_{b+1}                                                  (one margin, chained)
//! c_i · p_{k_i} + d_i >= r_{b(k_i)}                              (every margin row)
//! c_i · p_{k_i} + d_i >= 0                                       (every floor row)
//! |p_k^j - c_k^j| <= Δ                                           (trust region, when given)
//! ```
//!
//! with `p_k = P_b + τ T_s V_b + (τ T_s)²/2 A_b` for step `k = s_b + τ`. A constant
//! acceleration over `L` steps is exactly the vehicle model's `L` steps
//! (`docs/semantics.md`: `p_{k+1} = p_k + T_s v_k + (T_s²/2) a_k`, `v_{k+1} = v_k + T_s a_k`),
//! so every step's position is exact, and the velocity, affine within a block, meets its
//! limits at every step when it meets them at the boundaries. Blocks only narrow the choice
//! of accelerations: a solution is a trajectory of the model, scored exactly as any other.
//! They bound the QP's size, and its cost, by [`MAX_BLOCKS`] whatever the horizon. The
//! margin's chained copies keep the KKT system banded (a single `r` in every row would
//! couple them all, and the solver's ordering of a long mission costs more than its
//! factorizations).
//!
//! Objective, by [`Goal`]: maximize `r - W E` (`E = T_s sum_k |a_k|² = sum_b L_b T_s |A_b|²`),
//! minimize `E` with `r = R` fixed, or maximize a linear model `g · p - W E` (smooth
//! robustness, linearized). The problem data is explicit; the solver keeps no state between
//! calls.

use crate::coord::Enu;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};

/// The most blocks a trajectory QP has: 2,400 (120 s at 50 ms samples). Up to it every step
/// has its own acceleration.
pub const MAX_BLOCKS: usize = 2400;

/// Steps per block `B` for a QP of `steps` steps: `ceil(steps / MAX_BLOCKS)`, at least 1.
pub fn steps_per_block(steps: usize) -> usize {
    steps.div_ceil(MAX_BLOCKS).max(1)
}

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
    /// Steps per block `B >= 1`: the acceleration is one value over each block of `B` steps
    /// (the last block may be shorter). `B = 1` is the vehicle model's every step.
    pub block: usize,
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
    /// Blocks `NB`: `ceil(M / B)`.
    fn blocks(&self) -> usize {
        self.steps.div_ceil(self.block.max(1))
    }
    /// The first step of block `b` (`b = NB` is step `M`).
    fn first(&self, b: usize) -> usize {
        (b * self.block.max(1)).min(self.steps)
    }
    fn p(&self, b: usize, j: usize) -> usize {
        3 * b + j
    }
    fn v(&self, b: usize, j: usize) -> usize {
        3 * (self.blocks() + 1) + 3 * b + j
    }
    fn a(&self, b: usize, j: usize) -> usize {
        6 * (self.blocks() + 1) + 3 * b + j
    }
    /// The copy of the common margin at block boundary `b` (module docs: one copy per
    /// block, chained).
    fn r(&self, b: usize) -> usize {
        6 * (self.blocks() + 1) + 3 * self.blocks() + b
    }
    /// Step `k` as the block it lies in and its offset `τ` in it (`τ = 0` at a boundary,
    /// step `M` the boundary `NB`).
    fn locate(&self, k: usize) -> (usize, usize) {
        let bl = self.block.max(1);
        if k >= self.steps {
            (self.blocks(), 0)
        } else {
            (k / bl, k % bl)
        }
    }
    /// `p_k^j` in the variables, times `c`: `c (P_b + τ T_s V_b + (τ T_s)²/2 A_b)`.
    fn position(&self, k: usize, j: usize, c: f64) -> Vec<(usize, f64)> {
        let (b, tau) = self.locate(k);
        let t = tau as f64 * self.dt;
        let mut terms = vec![(self.p(b, j), c)];
        if tau > 0 {
            terms.push((self.v(b, j), c * t));
            terms.push((self.a(b, j), c * 0.5 * t * t));
        }
        terms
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
        let nb = self.blocks();
        let n = self.r(nb) + 1;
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
            bd.row(&[(self.v(nb, j), 1.0)], 0.0);
        }
        for b in 0..nb {
            // A block of L steps at one acceleration is the model's L steps, exactly.
            let t = (self.first(b + 1) - self.first(b)) as f64 * dt;
            for j in 0..3 {
                bd.row(
                    &[
                        (self.p(b + 1, j), 1.0),
                        (self.p(b, j), -1.0),
                        (self.v(b, j), -t),
                        (self.a(b, j), -0.5 * t * t),
                    ],
                    0.0,
                );
                bd.row(
                    &[
                        (self.v(b + 1, j), 1.0),
                        (self.v(b, j), -1.0),
                        (self.a(b, j), -t),
                    ],
                    0.0,
                );
            }
        }
        // The margin's copies are one value: r_b = r_{b+1}. A margin row in block b then
        // reads r_b, so the KKT system stays banded (one shared r would couple every row).
        for b in 0..nb {
            bd.row(&[(self.r(b), 1.0), (self.r(b + 1), -1.0)], 0.0);
        }
        let fixed_r = match self.goal {
            Goal::MinEnergy { margin } => Some(margin),
            Goal::Linear { .. } => Some(0.0),
            Goal::MaxMargin { .. } => None,
        };
        if let Some(r) = fixed_r {
            bd.row(&[(self.r(0), 1.0)], r);
        }
        let n_eq = bd.rows;
        // Inequalities: s = b - A x >= 0. The velocity is affine in a block, so its limits
        // at the boundaries hold at every step between.
        for b in 0..=nb {
            for j in 0..3 {
                bd.row(&[(self.v(b, j), 1.0)], self.vmax[j]);
                bd.row(&[(self.v(b, j), -1.0)], self.vmax[j]);
            }
        }
        for b in 0..nb {
            for j in 0..3 {
                bd.row(&[(self.a(b, j), 1.0)], self.amax[j]);
                bd.row(&[(self.a(b, j), -1.0)], self.amax[j]);
            }
        }
        // `c · p_k + d >= r`, as `-c · p_k + r_b <= d`.
        let row_of = |mg: &Margin, with_r: bool| -> Vec<(usize, f64)> {
            let c = mg.c.to_array();
            let mut terms: Vec<(usize, f64)> =
                (0..3).flat_map(|j| self.position(mg.k, j, -c[j])).collect();
            if with_r {
                terms.push((self.r(self.locate(mg.k).0), 1.0));
            }
            terms
        };
        if !matches!(self.goal, Goal::Linear { .. }) {
            for mg in &self.margins {
                bd.row(&row_of(mg, true), mg.d);
            }
        }
        for mg in &self.floors {
            bd.row(&row_of(mg, false), mg.d);
        }
        if let Some((centres, radius)) = &self.trust {
            for (k, c) in centres.iter().enumerate().take(m + 1) {
                for (j, cj) in c.to_array().iter().enumerate() {
                    bd.row(&self.position(k, j, 1.0), cj + radius);
                    bd.row(&self.position(k, j, -1.0), radius - cj);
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
            q[self.r(0)] = -1.0;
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
        // E = T_s sum_k |a_k|² = sum_b L_b T_s |A_b|².
        let diag: Vec<usize> = (0..nb)
            .flat_map(|b| (0..3).map(move |j| (b, j)))
            .map(|(b, j)| self.a(b, j))
            .collect();
        let weight: Vec<f64> = (0..nb)
            .flat_map(|b| {
                let l = (self.first(b + 1) - self.first(b)) as f64;
                [2.0 * w * dt * l; 3]
            })
            .collect();
        let pmat = CscMatrix::new_from_triplets(n, n, diag.clone(), diag, weight);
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
                let b = self.locate(k).0;
                let c = |j: usize| x[self.a(b, j)].clamp(-self.amax[j], self.amax[j]);
                Enu::new(c(0), c(1), c(2))
            })
            .collect();
        Ok(QpSolution {
            accel,
            margin: x[self.r(0)],
            iterations: solver.solution.iterations,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::Trajectory;

    /// A 10-step QP from rest at the origin that must reach `x >= 0.5` at step 4 and be back
    /// at rest at the end, least energy.
    fn reach(block: usize) -> Qp {
        Qp {
            dt: 0.1,
            steps: 10,
            p0: Enu::new(0.0, 0.0, 0.0),
            v0: Enu::new(0.0, 0.0, 0.0),
            vmax: [20.0; 3],
            amax: [200.0; 3],
            margins: vec![Margin {
                k: 4,
                c: Enu::new(1.0, 0.0, 0.0),
                d: -0.5,
            }],
            floors: Vec::new(),
            goal: Goal::MinEnergy { margin: 0.0 },
            trust: None,
            block,
        }
    }

    fn energy(dt: f64, a: &[Enu]) -> f64 {
        dt * a.iter().map(|a| a.norm().powi(2)).sum::<f64>()
    }

    #[test]
    fn a_blocked_qp_is_a_trajectory_of_the_model_meeting_rows_between_boundaries() {
        // Blocks of 3 steps: 0-2, 3-5, 6-8, 9; step 4 lies inside the second.
        let q = reach(3);
        let sol = q.solve().unwrap();
        assert_eq!(sol.accel.len(), 10);
        for b in [0..3, 3..6, 6..9] {
            let a0 = sol.accel[b.start];
            assert!(sol.accel[b].iter().all(|a| (*a - a0).norm() < 1e-12));
        }
        let t = Trajectory::integrate_from(q.p0, q.v0, q.dt, &sol.accel);
        assert!(
            t.p[4].x >= 0.5 - 1e-5,
            "the row inside a block holds: {}",
            t.p[4].x
        );
        assert!(t.v[10].norm() < 1e-5, "at rest at the end: {:?}", t.v[10]);
        // Blocks only narrow the choice: one step per block needs no more energy.
        let free = reach(1).solve().unwrap();
        let tf = Trajectory::integrate_from(q.p0, q.v0, q.dt, &free.accel);
        assert!(tf.p[4].x >= 0.5 - 1e-5);
        assert!(energy(0.1, &free.accel) <= energy(0.1, &sol.accel) + 1e-6);
        assert!(energy(0.1, &free.accel) < 0.99 * energy(0.1, &sol.accel));
    }

    #[test]
    fn blocks_bound_the_qp_whatever_the_horizon() {
        assert_eq!(steps_per_block(320), 1);
        assert_eq!(steps_per_block(MAX_BLOCKS), 1);
        assert_eq!(steps_per_block(MAX_BLOCKS + 1), 2);
        for steps in [4_800, 12_000, 100_000, 1_000_001] {
            let b = steps_per_block(steps);
            assert!(
                steps.div_ceil(b) <= MAX_BLOCKS,
                "{steps} steps in blocks of {b}"
            );
            assert!(steps.div_ceil(b - 1) > MAX_BLOCKS, "{b} is the least block");
        }
    }
}
