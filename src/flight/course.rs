//! The course being flown: the mission as it stands (site updates change it), where it lies
//! in the autopilot's frame, the plan and its track, mission time 0, and the live monitor
//! that watches the flight along it.
//!
//! Owns what the executor and the replanner both read. It is set once by the preparation
//! (the anchor, the first plan), changed by a replan taken or a resume (a new plan, a new
//! mission time 0) and by site updates (the mission); it knows nothing of the link.

use super::anchor::Anchor;
use super::state::VehicleState;
use super::track::Track;
use crate::coord::{Enu, Ned};
use crate::flightlog::{Record, Recorder};
use crate::mission::Mission;
use crate::monitor::{Live, TaskState};
use crate::traj::{self, Plan};

/// Where the vehicle was when the mission was placed (see [`GroundDrift`](super::GroundDrift)).
#[derive(Clone, Copy, Debug)]
pub(super) struct Placed {
    /// Its local position.
    pub(super) at: Ned,
    /// The autopilot time, s.
    pub(super) time: f64,
    /// Its height above home in the local estimate, m (when home was beside it).
    pub(super) above_home: Option<f64>,
}

/// The mission, its placement, the plan along it, and the monitor of the flight.
pub(super) struct Course {
    /// The mission as it stands now.
    mission: Mission,
    /// Where the mission is in the autopilot's frame, and where the vehicle was then (from
    /// the preparation on).
    anchor: Option<(Anchor, Placed)>,
    /// The plan being flown, as setpoints.
    track: Option<Track>,
    /// The plan being flown.
    plan: Option<Plan>,
    /// Autopilot time of mission time 0 (meaningful once `started`).
    t0: f64,
    /// Whether mission time 0 has begun (before it, the vehicle takes off and flies to the
    /// start).
    started: bool,
    /// The live monitor (from mission time 0).
    live: Option<Live>,
    /// The latest prediction of `rho`.
    predicted: Option<f64>,
}

impl Course {
    /// Mission `m`, not yet placed or planned.
    pub(super) fn new(m: Mission) -> Self {
        Course {
            mission: m,
            anchor: None,
            track: None,
            plan: None,
            t0: 0.0,
            started: false,
            live: None,
            predicted: None,
        }
    }

    /// The mission as it stands now.
    pub(super) fn mission(&self) -> &Mission {
        &self.mission
    }

    /// The mission is placed by `anchor`, the vehicle where `placed` says.
    pub(super) fn place(&mut self, anchor: Anchor, placed: Placed) {
        self.anchor = Some((anchor, placed));
    }

    /// Where the mission is in the autopilot's frame (from the preparation on).
    pub(super) fn anchor(&self) -> Option<&Anchor> {
        self.anchor.as_ref().map(|(a, _)| a)
    }

    /// Where the vehicle was when the mission was placed.
    pub(super) fn placed(&self) -> Option<Placed> {
        self.anchor.as_ref().map(|(_, p)| *p)
    }

    /// Mission time 0 begins at autopilot time `t0`, watched by `live` from now on.
    pub(super) fn start(&mut self, t0: f64, live: Option<Live>) {
        self.t0 = t0;
        self.started = true;
        self.live = live;
    }

    /// Mission time 0 is now autopilot time `t0` (a resume: the rest of the plan flown from
    /// now).
    pub(super) fn restart_clock(&mut self, t0: f64) {
        self.t0 = t0;
    }

    /// Autopilot time of mission time 0, s (meaningful once [`started`](Self::started)).
    pub(super) fn t0(&self) -> f64 {
        self.t0
    }

    /// Whether mission time 0 has begun.
    pub(super) fn started(&self) -> bool {
        self.started
    }

    /// The live monitor (from mission time 0).
    pub(super) fn live(&self) -> Option<&Live> {
        self.live.as_ref()
    }

    /// The live monitor, to feed it (from mission time 0).
    pub(super) fn live_mut(&mut self) -> Option<&mut Live> {
        self.live.as_mut()
    }

    /// The latest prediction of `rho` ([`predict`](Self::predict)).
    pub(super) fn predicted(&self) -> Option<f64> {
        self.predicted
    }

    /// The plan being flown, as setpoints (from the preparation on).
    pub(super) fn track(&self) -> Option<&Track> {
        self.track.as_ref()
    }

    /// The plan being flown (from the preparation on).
    pub(super) fn plan(&self) -> Option<&Plan> {
        self.plan.as_ref()
    }

    /// The site changed: the mission is now `m`, and the plan's track aims at its boxes; the
    /// live monitor watches the flight so far against it.
    pub(super) fn change_site(&mut self, m: Mission) {
        self.mission = m;
        if let Some(track) = self.track.as_mut() {
            track.retarget(&self.mission);
        }
        if let Some(live) = self.live.as_mut() {
            let _ = live.rebuild(&self.mission);
        }
    }

    /// The live monitor's prediction of the flight along the plan being flown (version
    /// `version`, the error now decaying over `recovery` s), kept as the latest.
    pub(super) fn predict(&mut self, version: u64, recovery: f64) -> Option<f64> {
        let (live, track) = (self.live.as_mut(), self.track.as_ref());
        self.predicted = live
            .zip(track)
            .and_then(|(live, track)| live.predict(&track.trajectory, version, recovery));
        self.predicted
    }

    /// The vehicle's position and velocity in the mission frame (needs the anchor).
    pub(super) fn here(&self, st: &VehicleState) -> Option<(Enu, Enu)> {
        let a = self.anchor()?;
        let p = st.position?;
        Some((a.to_mission(p.p), p.v.to_enu()))
    }

    /// What is done by sample `k`: operators served and tools on board, as the live monitor
    /// saw them (the plan's schedule says it before the monitor starts).
    pub(super) fn progress(&self, k: usize) -> (Vec<bool>, usize) {
        match (self.live.as_ref(), self.track.as_ref()) {
            (Some(l), _) => {
                let st = l.status();
                let served = st
                    .operators
                    .iter()
                    .map(|o| *o == TaskState::Served)
                    .collect();
                (served, st.tools_left)
            }
            (None, Some(track)) => track.progress(&self.mission, k),
            (None, None) => (
                vec![false; self.mission.operators.len()],
                self.mission.vehicle.tools_at_start,
            ),
        }
    }

    /// From now on the course flies `plan` along `track` (the plan as setpoints, spliced
    /// onto what was flown), as version `version` (0 the first plan), adopted for `reason`:
    /// recorded to `log` with the planner's `settings`.
    pub(super) fn adopt(
        &mut self,
        track: Track,
        plan: Plan,
        version: u64,
        reason: &str,
        log: &Recorder,
        settings: &traj::TrajSettings,
    ) {
        self.track = Some(track);
        self.plan = Some(plan);
        self.log_plan(log, settings, version, reason);
    }

    /// Records the plan being flown, `version` (0-based; 1-based in the log), to `log`.
    fn log_plan(&self, log: &Recorder, settings: &traj::TrajSettings, version: u64, reason: &str) {
        let (Some(plan), Some(track)) = (&self.plan, &self.track) else {
            return;
        };
        if !log.is_on() {
            return;
        }
        log.record(Record::Plan {
            version: version + 1,
            reason: reason.to_string(),
            plan: Box::new(plan.clone()),
            settings: traj::SettingsRecord::of(settings),
            mission: Box::new(self.mission.clone()),
            path: track.trajectory.p.iter().map(|p| p.to_array()).collect(),
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn before_a_plan_nothing_is_served_and_every_tool_is_on_board() {
        let m = crate::mission::load(std::path::Path::new("missions/mockup.toml")).unwrap();
        let c = Course::new(m.clone());
        let (served, tools) = c.progress(10);
        assert_eq!(served, vec![false; m.operators.len()]);
        assert_eq!(tools, m.vehicle.tools_at_start);
        assert!(
            c.here(&VehicleState::new(1)).is_none(),
            "no anchor, no place"
        );
    }
}
