//! Trajectories: the vehicle model of the mission semantics (docs/semantics.md), the energy figure, and the CSV
//! file every tool reads and writes.
//!
//! Model (docs/semantics.md, "Vehicle model"): a double integrator per axis with zero-order-hold
//! acceleration, `p_{k+1} = p_k + T_s v_k + (T_s^2 / 2) a_k`, `v_{k+1} = v_k + T_s a_k`,
//! `p_0 = start`, `v_0 = 0`, `v_N = 0`, `|v_k^j| <= vmax^j`, `|a_k^j| <= amax^j`.
//! Energy: `E = sum_{k=0}^{N-1} ||a_k||^2 T_s`.

use crate::coord::Enu;
use crate::mission::Mission;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Tolerance of the model checks (dynamics and limits), as docs/semantics.md fixes it.
pub const MODEL_TOL: f64 = 1e-4;
/// Tolerance on starting and ending at rest.
pub const REST_TOL: f64 = 1e-3;

/// A sampled trajectory in the mission frame: samples `k = 0..=N` at `t_k = k T_s`.
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    /// Sample time `T_s`, seconds.
    pub dt: f64,
    /// Positions `p_k`, m.
    pub p: Vec<Enu>,
    /// Velocities `v_k`, m/s.
    pub v: Vec<Enu>,
    /// Accelerations `a_k`, m/s² (the last is 0 in files).
    pub a: Vec<Enu>,
}

/// Why a trajectory file could not be read.
#[derive(Debug, thiserror::Error)]
pub enum CsvError {
    /// The file could not be read.
    #[error("cannot read trajectory file {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        #[source]
        source: std::io::Error,
    },
    /// A malformed file.
    #[error("{file}:{line}: {message}")]
    Format {
        /// The file name.
        file: String,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        message: String,
    },
}

/// The CSV header.
pub const CSV_HEADER: &str = "t,x,y,z,vx,vy,vz,ax,ay,az";

impl Trajectory {
    /// The number of samples (`N + 1`).
    pub fn len(&self) -> usize {
        self.p.len()
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.p.is_empty()
    }

    /// Position, velocity and acceleration at time `t` (s from the first sample) under the
    /// vehicle model: for `t = k T_s + tau`, `p = p_k + tau v_k + tau^2/2 a_k`,
    /// `v = v_k + tau a_k`, `a = a_k`. Before the first sample, the first; after the last,
    /// its position at rest.
    pub fn at(&self, t: f64) -> (Enu, Enu, Enu) {
        let n = self.len();
        if n == 0 {
            return (Enu::default(), Enu::default(), Enu::default());
        }
        let end = (n - 1) as f64 * self.dt;
        if t >= end || n == 1 {
            return (self.p[n - 1], Enu::default(), Enu::default());
        }
        let t = t.max(0.0);
        let k = ((t / self.dt).floor() as usize).min(n - 2);
        let tau = t - k as f64 * self.dt;
        let (p, v, a) = (self.p[k], self.v[k], self.a[k]);
        (p + v * tau + a * (0.5 * tau * tau), v + a * tau, a)
    }

    /// The energy figure `E = sum_{k=0}^{N-1} ||a_k||^2 T_s`.
    pub fn energy(&self) -> f64 {
        let n = self.len().saturating_sub(1);
        self.a[..n]
            .iter()
            .map(|a| a.x * a.x + a.y * a.y + a.z * a.z)
            .sum::<f64>()
            * self.dt
    }

    /// Every way the trajectory departs from the mission's vehicle model, as sentences
    /// (empty when feasible).
    pub fn violations(&self, m: &Mission) -> Vec<String> {
        let mut out = Vec::new();
        let t = &m.timing;
        let n = t.n;
        if self.len() != n + 1 {
            out.push(format!(
                "has {} samples; the mission has N + 1 = {}",
                self.len(),
                n + 1
            ));
            return out;
        }
        if (self.dt - t.sample_time).abs() > 1e-9 {
            out.push(format!(
                "sample time {} s differs from the mission's {} s",
                self.dt, t.sample_time
            ));
        }
        let ts = t.sample_time;
        let d0 = (self.p[0] - m.vehicle.start).norm();
        if d0 > REST_TOL {
            out.push(format!("starts {d0:.4} m from the start point"));
        }
        let dv0 = (self.v[0] - m.vehicle.start_velocity).norm();
        if dv0 > REST_TOL {
            if m.vehicle.start_velocity.norm() == 0.0 {
                out.push(format!("does not start at rest (|v_0| = {dv0:.4} m/s)"));
            } else {
                out.push(format!(
                    "does not start at the vehicle's velocity (off by {dv0:.4} m/s)"
                ));
            }
        }
        if self.v[n].norm() > REST_TOL {
            out.push(format!(
                "does not end at rest (|v_N| = {:.4} m/s)",
                self.v[n].norm()
            ));
        }
        const AX: [&str; 3] = ["x", "y", "z"];
        let (mut dyn_bad, mut v_bad, mut a_bad) = (None, None, None);
        for k in 0..=n {
            let v = self.v[k].to_array();
            let a = self.a[k].to_array();
            for j in 0..3 {
                let over = v[j].abs() - m.vehicle.max_velocity[j];
                if over > MODEL_TOL && v_bad.is_none() {
                    v_bad = Some(format!(
                        "exceeds the {} velocity limit {} m/s at t = {:.2} s (|v| = {:.4})",
                        AX[j],
                        m.vehicle.max_velocity[j],
                        k as f64 * ts,
                        v[j].abs()
                    ));
                }
                if k < n {
                    let over = a[j].abs() - m.vehicle.max_acceleration[j];
                    if over > MODEL_TOL && a_bad.is_none() {
                        a_bad = Some(format!(
                            "exceeds the {} acceleration limit {} m/s² at t = {:.2} s (|a| = {:.4})",
                            AX[j], m.vehicle.max_acceleration[j], k as f64 * ts, a[j].abs()
                        ));
                    }
                }
            }
            if k < n && dyn_bad.is_none() {
                let p = self.p[k].to_array();
                let p1 = self.p[k + 1].to_array();
                let v1 = self.v[k + 1].to_array();
                for j in 0..3 {
                    let ep = p1[j] - (p[j] + ts * v[j] + 0.5 * ts * ts * a[j]);
                    let ev = v1[j] - (v[j] + ts * a[j]);
                    if ep.abs() > MODEL_TOL || ev.abs() > MODEL_TOL {
                        dyn_bad = Some(format!(
                            "breaks the double-integrator dynamics at t = {:.2} s on {} (position error {:.2e} m, velocity error {:.2e} m/s)",
                            k as f64 * ts, AX[j], ep.abs(), ev.abs()
                        ));
                        break;
                    }
                }
            }
        }
        out.extend(dyn_bad);
        out.extend(v_bad);
        out.extend(a_bad);
        out
    }

    /// The samples as rows `t,x,y,z,vx,vy,vz,ax,ay,az` from time `t0`, the last row's
    /// acceleration 0 (the CSV's and the plan file's layout).
    pub fn rows(&self, t0: f64) -> Vec<[f64; 10]> {
        let last = self.len().saturating_sub(1);
        (0..self.len())
            .map(|k| {
                let (p, v) = (self.p[k], self.v[k]);
                let a = if k == last { Enu::default() } else { self.a[k] };
                [
                    t0 + k as f64 * self.dt,
                    p.x,
                    p.y,
                    p.z,
                    v.x,
                    v.y,
                    v.z,
                    a.x,
                    a.y,
                    a.z,
                ]
            })
            .collect()
    }

    /// Writes the CSV (`t,x,y,z,vx,vy,vz,ax,ay,az`, one row per sample, the last row's
    /// acceleration 0).
    pub fn to_csv(&self) -> String {
        let mut s = String::with_capacity(self.len() * 120);
        s.push_str(CSV_HEADER);
        s.push('\n');
        for r in self.rows(0.0) {
            let fields: Vec<String> = r.iter().map(|x| x.to_string()).collect();
            let _ = writeln!(s, "{}", fields.join(","));
        }
        s
    }

    /// Reads a trajectory file.
    ///
    /// # Errors
    /// I/O errors, and malformed files with the line at fault.
    pub fn read_csv(path: &Path) -> Result<Self, CsvError> {
        let text = std::fs::read_to_string(path).map_err(|source| CsvError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse_csv(&text, &path.display().to_string())
    }

    /// Parses CSV text; `file` names it in messages.
    ///
    /// # Errors
    /// A malformed file, with the line at fault.
    pub fn parse_csv(text: &str, file: &str) -> Result<Self, CsvError> {
        let err = |line: usize, message: String| CsvError::Format {
            file: file.to_string(),
            line,
            message,
        };
        let mut lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty());
        let Some((_, header)) = lines.next() else {
            return Err(err(
                1,
                "the file is empty; expected the header ".to_string() + CSV_HEADER,
            ));
        };
        let cols: Vec<&str> = header.split(',').map(str::trim).collect();
        if cols != CSV_HEADER.split(',').collect::<Vec<_>>() {
            return Err(err(
                1,
                format!("the header is `{header}`; expected `{CSV_HEADER}`"),
            ));
        }
        let mut rows: Vec<(usize, [f64; 10])> = Vec::new();
        for (i, line) in lines {
            let fields: Vec<&str> = line.split(',').map(str::trim).collect();
            if fields.len() != 10 {
                return Err(err(
                    i + 1,
                    format!("has {} fields; expected 10 ({CSV_HEADER})", fields.len()),
                ));
            }
            let mut row = [0.0; 10];
            for (j, f) in fields.iter().enumerate() {
                row[j] = f
                    .parse::<f64>()
                    .ok()
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| {
                        err(
                            i + 1,
                            format!("column `{}` is `{f}`, not a finite number", cols[j]),
                        )
                    })?;
            }
            rows.push((i + 1, row));
        }
        if rows.len() < 2 {
            return Err(err(
                2,
                format!("has {} samples; a trajectory needs at least 2", rows.len()),
            ));
        }
        let dt = rows[1].1[0] - rows[0].1[0];
        if dt.is_nan() || dt <= 0.0 {
            return Err(err(
                rows[1].0,
                format!(
                    "time does not increase (t = {} after {})",
                    rows[1].1[0], rows[0].1[0]
                ),
            ));
        }
        for (k, (line, r)) in rows.iter().enumerate() {
            let want = rows[0].1[0] + k as f64 * dt;
            if (r[0] - want).abs() > 1e-6 * dt.max(1.0) {
                return Err(err(
                    *line,
                    format!(
                        "t = {} but uniform samples every {dt} s put sample {k} at {want}",
                        r[0]
                    ),
                ));
            }
        }
        if rows[0].1[0].abs() > 1e-9 {
            return Err(err(
                rows[0].0,
                format!(
                    "the first sample is at t = {}; trajectories start at t = 0",
                    rows[0].1[0]
                ),
            ));
        }
        let dt = (rows.last().map_or(0.0, |r| r.1[0]) - rows[0].1[0]) / (rows.len() - 1) as f64;
        let v3 = |r: &[f64; 10], o: usize| Enu::new(r[o], r[o + 1], r[o + 2]);
        Ok(Trajectory {
            dt,
            p: rows.iter().map(|(_, r)| v3(r, 1)).collect(),
            v: rows.iter().map(|(_, r)| v3(r, 4)).collect(),
            a: rows.iter().map(|(_, r)| v3(r, 7)).collect(),
        })
    }

    /// Integrates the double integrator from rest at `start` under accelerations `a_0..a_{N-1}`.
    pub fn integrate(start: Enu, dt: f64, accel: &[Enu]) -> Self {
        Self::integrate_from(start, Enu::default(), dt, accel)
    }

    /// Integrates the double integrator from `(p0, v0)` under accelerations `a_0..a_{N-1}`.
    pub fn integrate_from(p0: Enu, v0: Enu, dt: f64, accel: &[Enu]) -> Self {
        let mut p = vec![p0];
        let mut v = vec![v0];
        for a in accel {
            let (pk, vk) = (*p.last().expect("non-empty"), *v.last().expect("non-empty"));
            p.push(pk + vk * dt + *a * (0.5 * dt * dt));
            v.push(vk + *a * dt);
        }
        let mut a = accel.to_vec();
        a.push(Enu::default());
        Trajectory { dt, p, v, a }
    }
}
