//! Why a replan runs, and what comes of it when it returns: [`judge`] decides from what the
//! flight knows then (the clock, the site, the dwell it counted on, both plans' predictions),
//! apart from applying the decision, so that every rule is tested on its own.

use crate::monitor::Trigger;
use std::fmt;

/// Why the flight replans.
#[derive(Clone, Debug, PartialEq)]
pub enum Cause {
    /// The live monitor: the prediction, the tracking error, or a task out of reach.
    Monitor(Trigger),
    /// The site changed (a site update), as described.
    SiteUpdate(String),
    /// The link came back after a loss, and the flight resumes.
    LinkBack,
    /// A fleet's separation is predicted lost: to `with` by `margin` m (below 0) at mission
    /// time `at`.
    Separation {
        /// The other vehicle.
        with: String,
        /// The predicted `|p - q| - D`, m.
        margin: f64,
        /// When, mission time, s.
        at: f64,
    },
}

impl fmt::Display for Cause {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Cause::Monitor(t) => write!(f, "{t}"),
            Cause::SiteUpdate(what) => write!(f, "site update: {what}"),
            Cause::LinkBack => f.write_str("the link came back"),
            Cause::Separation { with, margin, at } => write!(
                f,
                "separation from {with} predicted lost by {:.2} m at {at:.2} s",
                -margin
            ),
        }
    }
}

/// Why a finished replan was not used.
#[derive(Clone, Debug, PartialEq)]
pub enum Discard {
    /// The site changed while it ran: it plans for a site that no longer is.
    SiteChanged,
    /// It counted on the dwell in progress finishing under the current plan, and the vehicle
    /// left that box meanwhile.
    DwellBroken,
    /// Ready at mission time `ready`, after its takeover at `takeover`, and too near the end
    /// for any later join.
    TooLate {
        /// Mission time it was ready, s.
        ready: f64,
        /// Mission time it was to take over, s.
        takeover: f64,
    },
}

impl fmt::Display for Discard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Discard::SiteChanged => f.write_str("the site changed meanwhile"),
            Discard::DwellBroken => {
                f.write_str("the dwell it counted on finishing was broken meanwhile")
            }
            Discard::TooLate { ready, takeover } => write!(
                f,
                "ready at {ready:.2} s, {:.0} ms after its takeover at {takeover:.2} s, too near the end to join",
                (ready - takeover) * 1000.0
            ),
        }
    }
}

/// Why the current plan flies on.
#[derive(Clone, Debug, PartialEq)]
pub enum Keep {
    /// The current plan is predicted at least as good.
    NotBetter {
        /// The current plan's prediction, m.
        current: f64,
        /// The replan's, m.
        new: f64,
        /// Neither plan meets the rest: the flight serves as well as time allows.
        best_effort: bool,
    },
    /// The planner found no plan, for this reason.
    Failed(String),
}

/// Why the flight ends in its safe action.
#[derive(Clone, Debug, PartialEq)]
pub enum Abort {
    /// The rest cannot be satisfied, and the flight was asked not to serve on
    /// (`--if-unsatisfiable`), or no plan of the rest keeps clear (`safe` false).
    Unsatisfiable {
        /// Whether the best plan of the rest keeps clear of people and obstacles.
        safe: bool,
    },
    /// The replan's task itself failed (a panic in the planner), for this reason.
    Failed(String),
}

/// What came of a finished replan.
#[derive(Clone, Debug, PartialEq)]
pub enum Verdict {
    /// It takes over at sample `at`; `late` is how much after its own takeover (s; negative:
    /// too close before it to join) it was ready, when it joins at a later sample.
    Taken {
        /// The sample it takes over at.
        at: usize,
        /// Seconds after its planned takeover it came in, when it joins later.
        late: Option<f64>,
        /// Neither plan meets the rest: the flight serves as well as time allows.
        best_effort: bool,
    },
    /// The current plan flies on.
    Kept(Keep),
    /// Not used, for this reason.
    Discarded(Discard),
    /// The flight ends in its safe action.
    Abort(Abort),
}

impl fmt::Display for Verdict {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Verdict::Taken { .. } => "taken",
            Verdict::Kept(_) => "kept",
            Verdict::Discarded(_) => "discarded",
            Verdict::Abort(_) => "abort",
        })
    }
}

/// What the flight knows when a replan returns.
#[derive(Clone, Copy, Debug)]
pub struct Facts {
    /// Mission time now, s.
    pub now: f64,
    /// The sample the replan starts from (its planned takeover).
    pub k0: usize,
    /// The mission's sample time, s, and its last sample `N`.
    pub dt: f64,
    pub n: usize,
    /// The setpoint period, s: a join needs one before its takeover.
    pub period: f64,
    /// Whether the site changed while the replan ran.
    pub site_changed: bool,
    /// Whether the replan counted on a dwell in progress that the vehicle has since left.
    pub dwell_broken: bool,
    /// The replan's own score of the rest, `(rho, S)`.
    pub rest: (f64, f64),
    /// The predictions of the whole flight, `(rho, S)`: flying on, and with the replan.
    pub current: (f64, f64),
    pub new: (f64, f64),
    /// Whether the flight serves on when the rest cannot be met (`--if-unsatisfiable
    /// continue`, the default).
    pub keep_serving: bool,
    /// The planner's safety margin, m.
    pub margin: f64,
}

/// What comes of a replan, by these rules in turn:
/// 1. one for a site that changed meanwhile is discarded;
/// 2. one ready later than a setpoint period before its takeover joins at the first sample
///    two periods ahead; when that is past the end (`k1 + 1 >= N`) it is discarded;
/// 3. one that counted on a dwell the vehicle has left is discarded;
/// 4. when neither it nor the current plan meets the rest, the flight serves on with the
///    better of the two if it keeps serving and the replan keeps clear, and aborts otherwise;
/// 5. it is taken when [`prefer`] puts its prediction above flying on, else kept.
pub fn judge(x: &Facts) -> Verdict {
    if x.site_changed {
        return Verdict::Discarded(Discard::SiteChanged);
    }
    let takeover = x.k0 as f64 * x.dt;
    let mut at = x.k0;
    let mut late = None;
    if x.now > takeover - x.period {
        let k1 = ((x.now + 2.0 * x.period) / x.dt).ceil() as usize;
        if k1 + 1 >= x.n {
            return Verdict::Discarded(Discard::TooLate {
                ready: x.now,
                takeover,
            });
        }
        late = Some(x.now - takeover);
        at = k1;
    }
    if x.dwell_broken {
        return Verdict::Discarded(Discard::DwellBroken);
    }
    let best_effort = x.rest.0 <= 0.0 && x.current.0 <= 0.0;
    if best_effort {
        let safe = x.rest.1 > 0.0;
        if !(x.keep_serving && safe) {
            return Verdict::Abort(Abort::Unsatisfiable { safe });
        }
    }
    if prefer(x.new, x.current, x.margin) {
        Verdict::Taken {
            at,
            late,
            best_effort,
        }
    } else {
        Verdict::Kept(Keep::NotBetter {
            current: x.current.0,
            new: x.new.0,
            best_effort,
        })
    }
}

/// Whether prediction `a` beats `b`, each `(rho, S)`, by the planner's rule: a satisfied
/// one beats an unsatisfied one; between satisfied ones the higher `rho`; between unsatisfied
/// ones safety first, up to the margin (`min(S, margin)`), then `rho`. A replan must win by
/// more than a millimetre to be worth a join.
pub fn prefer(a: (f64, f64), b: (f64, f64), margin: f64) -> bool {
    const BY: f64 = 1e-3;
    let (sa, sb) = (a.0 > 0.0, b.0 > 0.0);
    if sa != sb {
        return sa;
    }
    if !sa {
        let (fa, fb) = (a.1.min(margin), b.1.min(margin));
        if (fa - fb).abs() > BY {
            return fa > fb;
        }
    }
    a.0 > b.0 + BY
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A replan back in time for its takeover at 6 s, satisfied and better than flying on.
    fn facts() -> Facts {
        Facts {
            now: 5.0,
            k0: 60,
            dt: 0.1,
            n: 230,
            period: 0.02,
            site_changed: false,
            dwell_broken: false,
            rest: (0.05, 0.3),
            current: (-0.04, 0.3),
            new: (0.05, 0.3),
            keep_serving: true,
            margin: 0.1,
        }
    }

    #[test]
    fn a_better_replan_in_time_is_taken_at_its_own_sample() {
        assert_eq!(
            judge(&facts()),
            Verdict::Taken {
                at: 60,
                late: None,
                best_effort: false
            }
        );
        let worse = Facts {
            new: (-0.05, 0.3),
            ..facts()
        };
        assert_eq!(
            judge(&worse),
            Verdict::Kept(Keep::NotBetter {
                current: -0.04,
                new: -0.05,
                best_effort: false
            })
        );
    }

    #[test]
    fn a_late_replan_joins_at_the_next_sample_it_can_and_is_lost_only_at_the_end() {
        // Ready 0.3 s after its takeover at 6 s: it joins two periods on, at 6.34 s.
        let late = Facts {
            now: 6.3,
            ..facts()
        };
        match judge(&late) {
            Verdict::Taken {
                at, late: Some(l), ..
            } => {
                assert_eq!(at, 64);
                assert!((l - 0.3).abs() < 1e-9);
            }
            v => panic!("{v:?}"),
        }
        // Ready 10 ms before: too close for a join there, so it joins later too.
        let close = Facts {
            now: 5.99,
            ..facts()
        };
        assert!(matches!(
            judge(&close),
            Verdict::Taken { at: 61, late: Some(l), .. } if l < 0.0
        ));
        // At the very end there is no later sample.
        let end = Facts {
            now: 22.9,
            ..facts()
        };
        assert!(matches!(
            judge(&end),
            Verdict::Discarded(Discard::TooLate { .. })
        ));
    }

    #[test]
    fn a_replan_for_another_site_or_a_broken_dwell_is_discarded_whatever_it_scores() {
        let site = Facts {
            site_changed: true,
            ..facts()
        };
        assert_eq!(judge(&site), Verdict::Discarded(Discard::SiteChanged));
        let dwell = Facts {
            dwell_broken: true,
            ..facts()
        };
        assert_eq!(judge(&dwell), Verdict::Discarded(Discard::DwellBroken));
    }

    #[test]
    fn when_nothing_meets_the_rest_the_flight_serves_on_only_if_it_keeps_clear() {
        let unmet = Facts {
            rest: (-0.02, 0.3),
            new: (-0.02, 0.3),
            ..facts()
        };
        assert_eq!(
            judge(&unmet),
            Verdict::Taken {
                at: 60,
                late: None,
                best_effort: true
            }
        );
        // Asked not to serve on: the safe action.
        let stop = Facts {
            keep_serving: false,
            ..unmet
        };
        assert_eq!(
            judge(&stop),
            Verdict::Abort(Abort::Unsatisfiable { safe: true })
        );
        // The best plan of the rest does not keep clear: the safe action whatever was asked.
        let unsafe_rest = Facts {
            rest: (-0.02, -0.01),
            ..unmet
        };
        assert_eq!(
            judge(&unsafe_rest),
            Verdict::Abort(Abort::Unsatisfiable { safe: false })
        );
        // A rest the replan cannot meet while flying on still does: no best effort, the
        // better prediction wins.
        let current_meets = Facts {
            current: (0.02, 0.3),
            ..unmet
        };
        assert!(matches!(
            judge(&current_meets),
            Verdict::Kept(Keep::NotBetter {
                best_effort: false,
                ..
            })
        ));
    }

    #[test]
    fn a_replan_wins_only_by_the_planners_rule() {
        // Satisfied beats unsatisfied; more robust beats less, by more than a millimetre.
        assert!(prefer((0.01, 0.3), (-0.01, 0.5), 0.1));
        assert!(prefer((0.12, 0.3), (0.11, 0.3), 0.1));
        assert!(!prefer((0.1105, 0.3), (0.11, 0.3), 0.1));
        // Unsatisfied: clearance up to the margin first, whatever the tasks.
        assert!(prefer((-0.3, 0.2), (-0.05, -0.05), 0.1));
        assert!(!prefer((-0.3, 0.2), (-0.05, 0.15), 0.1));
        assert!(prefer((-0.05, 0.15), (-0.3, 0.2), 0.1));
    }

    #[test]
    fn causes_and_verdicts_read_as_the_summary_says_them() {
        assert_eq!(Cause::LinkBack.to_string(), "the link came back");
        assert_eq!(
            Cause::SiteUpdate("operator ho1 moved".into()).to_string(),
            "site update: operator ho1 moved"
        );
        assert_eq!(judge(&facts()).to_string(), "taken");
        assert_eq!(
            Verdict::Discarded(Discard::DwellBroken).to_string(),
            "discarded"
        );
        let late = Discard::TooLate {
            ready: 22.9,
            takeover: 22.8,
        };
        assert_eq!(
            late.to_string(),
            "ready at 22.90 s, 100 ms after its takeover at 22.80 s, too near the end to join"
        );
    }
}
