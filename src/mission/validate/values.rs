//! The checks every part of the mission file uses: a positive number, a finite point, a whole
//! number of samples (`T / T_s` within 1e-9 of its rounding, never `fmod`), a box with
//! `min < max` on every axis and a finite yaw, a named region, a name that is not empty.

use super::Checker;
use crate::coord::Enu;
use crate::mission::raw::{RawBox, RawNamedBox};
use crate::mission::source::{Diagnostic, FieldPath};
use crate::mission::{Box3, Region};

/// The most samples any duration may have (`10^7`: 5.8 days at 50 ms).
const MAX_SAMPLES: usize = 10_000_000;

/// Tolerance for "a whole number of samples".
const WHOLE_SAMPLES_TOL: f64 = 1e-9;

impl Checker {
    pub(super) fn positive(&mut self, path: FieldPath, v: f64, unit: &str) -> Option<f64> {
        if !v.is_finite() || v <= 0.0 {
            self.report(
                Diagnostic::new(
                    path,
                    format!("must be a positive number of {unit}, not {v}"),
                )
                .fix(format!("write a value greater than 0 {unit}")),
            );
            None
        } else {
            Some(v)
        }
    }

    pub(super) fn finite3(&mut self, path: FieldPath, v: [f64; 3]) -> Option<Enu> {
        if let Some(j) = v.iter().position(|x| !x.is_finite()) {
            self.report(
                Diagnostic::new(
                    path,
                    format!("{} = {} is not a finite number", AXES[j], v[j]),
                )
                .fix("write a finite number of metres"),
            );
            None
        } else {
            Some(Enu::from_array(v))
        }
    }

    /// A whole number of samples: `T / T_s` within 1e-9 of its rounding.
    pub(super) fn samples(
        &mut self,
        path: FieldPath,
        t: f64,
        ts: f64,
        min: usize,
    ) -> Option<usize> {
        let r = t / ts;
        let n = r.round();
        if (r - n).abs() > WHOLE_SAMPLES_TOL {
            let lo = (r.floor() * ts * 1e9).round() / 1e9;
            let hi = (r.ceil() * ts * 1e9).round() / 1e9;
            self.report(
                Diagnostic::new(
                    path,
                    format!("{t} s is not a whole number of samples of {ts} s ({r:.6} samples)"),
                )
                .fix(format!("use a multiple of sample_time, e.g. {lo} or {hi}")),
            );
            return None;
        }
        if n > MAX_SAMPLES as f64 {
            self.report(
                Diagnostic::new(path, format!("{t} s is {n:.0} samples of {ts} s, more than the {MAX_SAMPLES} a mission may have"))
                    .fix("shorten the duration or lengthen the sample time"),
            );
            return None;
        }
        if (n as usize) < min {
            self.report(
                Diagnostic::new(
                    path,
                    format!("{t} s is shorter than {min} sample(s) of {ts} s"),
                )
                .fix("make it longer, or the sample time shorter"),
            );
            return None;
        }
        Some(n as usize)
    }

    pub(super) fn boxed(&mut self, path: &FieldPath, b: &RawBox) -> Option<Box3> {
        let lo = self.finite3(path.key("min"), b.min);
        let hi = self.finite3(path.key("max"), b.max);
        if !b.yaw.is_finite() {
            self.report(
                Diagnostic::new(
                    path.key("yaw"),
                    format!("yaw = {} is not a finite angle", b.yaw),
                )
                .fix("write the rotation about z in radians, e.g. yaw = 0.5"),
            );
            return None;
        }
        let (lo, hi) = (lo?, hi?);
        let mut ok = true;
        for ((a, z), ax) in lo.to_array().into_iter().zip(hi.to_array()).zip(AXES) {
            if a >= z {
                ok = false;
                self.report(
                    Diagnostic::new(
                        path.key("min"),
                        format!("min.{ax} = {a} is not below max.{ax} = {z}"),
                    )
                    .fix(format!(
                        "swap the two values, or check the sign of max.{ax}"
                    )),
                );
            }
        }
        ok.then_some(Box3 {
            min: lo,
            max: hi,
            yaw: b.yaw,
        })
    }

    pub(super) fn regions(&mut self, raw: &[RawNamedBox], key: &str) -> Vec<Option<Region>> {
        raw.iter()
            .enumerate()
            .map(|(i, r)| {
                let path = FieldPath::root(key).index(i);
                self.name(&path, &r.name);
                Some(Region {
                    name: r.name.clone(),
                    region: self.boxed(&path, &r.bounds())?,
                })
            })
            .collect()
    }

    pub(super) fn name(&mut self, path: &FieldPath, name: &str) {
        if name.trim().is_empty() {
            self.report(
                Diagnostic::new(path.key("name"), "the name is empty")
                    .fix("give it a unique name: sequences and logs refer to it"),
            );
        }
    }
}

pub(super) const AXES: [&str; 3] = ["x", "y", "z"];

/// The parts that were valid, each with its index in the file.
pub(super) fn indexed<T: Clone>(parts: &[Option<T>]) -> Vec<(usize, T)> {
    parts
        .iter()
        .enumerate()
        .filter_map(|(i, p)| p.clone().map(|p| (i, p)))
        .collect()
}

pub(super) fn fmt3(p: Enu) -> String {
    format!("[{}, {}, {}]", p.x, p.y, p.z)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_whole_number_of_samples_is_judged_by_rounding_not_fmod() {
        let mut c = Checker::default();
        let p = || FieldPath::root("timing").key("horizon");
        // 23 / 0.05 is 459.99999999999994 in floating point: still 460 samples.
        assert_eq!(c.samples(p(), 23.0, 0.05, 1), Some(460));
        assert_eq!(c.samples(p(), 0.0, 0.05, 0), Some(0));
        assert!(c.problems.is_empty());
        assert_eq!(c.samples(p(), 23.01, 0.05, 1), None);
        assert_eq!(c.samples(p(), 0.0, 0.05, 1), None);
        assert_eq!(c.samples(p(), 1e9, 0.05, 1), None);
        let said: Vec<&str> = c.problems.iter().map(|d| d.message.as_str()).collect();
        assert_eq!(said.len(), 3);
        assert!(
            said[0].contains("is not a whole number of samples"),
            "{}",
            said[0]
        );
        assert!(said[1].contains("shorter than 1 sample(s)"), "{}", said[1]);
        assert!(said[2].contains("more than the 10000000"), "{}", said[2]);
    }

    #[test]
    fn a_box_needs_min_below_max_on_every_axis_and_a_finite_yaw() {
        let mut c = Checker::default();
        let p = FieldPath::root("workspace");
        let b = |min, max, yaw| RawBox { min, max, yaw };
        let ok = c.boxed(&p, &b([0.0; 3], [1.0; 3], 0.5)).unwrap();
        assert_eq!(
            (ok.min, ok.max, ok.yaw),
            (Enu::default(), Enu::new(1.0, 1.0, 1.0), 0.5)
        );
        assert!(c.problems.is_empty());
        assert!(c.boxed(&p, &b([0.0, 2.0, 0.0], [1.0; 3], 0.0)).is_none());
        assert_eq!(c.problems[0].message, "min.y = 2 is not below max.y = 1");
        assert!(c.boxed(&p, &b([0.0; 3], [1.0; 3], f64::NAN)).is_none());
        assert!(c
            .boxed(&p, &b([0.0, f64::INFINITY, 0.0], [1.0; 3], 0.0))
            .is_none());
        assert_eq!(c.problems.len(), 3);
        assert_eq!(fmt3(Enu::new(1.0, -2.5, 0.0)), "[1, -2.5, 0]");
        assert_eq!(indexed(&[Some('a'), None, Some('c')]), [(0, 'a'), (2, 'c')]);
    }
}
