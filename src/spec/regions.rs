//! The box robustness values a position gives every part of the mission formula.

use crate::coord::Enu;
use crate::mission::{Box3, Mission};

/// The mission's regions, ready to test positions against.
#[derive(Clone, Debug)]
pub struct Regions {
    workspace: Box3,
    keep_out: Vec<Box3>,
    handover: Vec<Box3>,
    approach: Vec<Vec<Box3>>,
    stations: Vec<Box3>,
}

/// What one position gives.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Values {
    /// `min(r_WS(p), min_O -r_O(p))` over obstacles, bodies and behind regions.
    pub safety: f64,
    /// `r_{H_q}(p)` per operator.
    pub handover: Vec<f64>,
    /// `max_d r_{A_{q,d}}(p)` per operator (`+inf` without approach boxes).
    pub approach: Vec<f64>,
    /// `r_{R_m}(p)` per station.
    pub station: Vec<f64>,
}

impl Regions {
    /// The regions of a mission.
    pub fn new(m: &Mission) -> Self {
        Regions {
            workspace: m.workspace,
            keep_out: m.keep_out().into_iter().map(|(_, b)| b).collect(),
            handover: m.operators.iter().map(|o| o.handover).collect(),
            approach: m
                .operators
                .iter()
                .map(|o| o.approach.iter().map(|a| a.region).collect())
                .collect(),
            stations: m.stations.iter().map(|s| s.region).collect(),
        }
    }

    /// The safety value `min(r_WS(p), min_O -r_O(p))` alone.
    pub fn safety(&self, p: Enu) -> f64 {
        self.keep_out
            .iter()
            .fold(self.workspace.robustness(p), |s, b| s.min(-b.robustness(p)))
    }

    /// Every value at `p`, written into `out` (no allocation once sized).
    pub fn eval(&self, p: Enu, out: &mut Values) {
        out.safety = self.safety(p);
        out.handover.clear();
        out.handover
            .extend(self.handover.iter().map(|b| b.robustness(p)));
        out.approach.clear();
        out.approach.extend(self.approach.iter().map(|boxes| {
            if boxes.is_empty() {
                f64::INFINITY
            } else {
                boxes
                    .iter()
                    .map(|b| b.robustness(p))
                    .fold(f64::NEG_INFINITY, f64::max)
            }
        }));
        out.station.clear();
        out.station
            .extend(self.stations.iter().map(|b| b.robustness(p)));
    }
}
