//! The geofence over the mission protocol (`MAV_MISSION_TYPE_FENCE`): MISSION_COUNT,
//! MISSION_REQUEST_INT / MISSION_ITEM_INT one item at a time, MISSION_ACK; inclusion polygons
//! and circles in the local frame (flat earth about the origin), and the breach check: a
//! vehicle outside its fence holds, once per breach. Other mission types are UNSUPPORTED.

use super::{Autopilot, Mode};
use crate::link::dialect::{self as d, MavMessage as Msg};

/// The geofence uploaded with the mission protocol (`MAV_MISSION_TYPE_FENCE`): inclusion
/// polygons and circles in the local frame. Outside any of them, the vehicle holds.
#[derive(Clone, Debug, Default)]
pub(super) struct Fence {
    /// Items expected and received so far of an upload in progress.
    expected: u16,
    items: Vec<d::MISSION_ITEM_INT_DATA>,
    polygons: Vec<Vec<(f64, f64)>>,
    circles: Vec<((f64, f64), f64)>,
    breached: bool,
}

impl Fence {
    pub(super) fn active(&self) -> bool {
        !self.polygons.is_empty() || !self.circles.is_empty()
    }

    /// Inside every inclusion zone (north, east).
    pub(super) fn contains(&self, n: f64, e: f64) -> bool {
        let in_poly = |poly: &Vec<(f64, f64)>| {
            let mut inside = false;
            let mut j = poly.len() - 1;
            for i in 0..poly.len() {
                let (ni, ei) = poly[i];
                let (nj, ej) = poly[j];
                if (ei > e) != (ej > e) && n < (nj - ni) * (e - ei) / (ej - ei) + ni {
                    inside = !inside;
                }
                j = i;
            }
            inside
        };
        self.polygons.iter().all(in_poly)
            && self
                .circles
                .iter()
                .all(|((cn, ce), r)| (n - cn).hypot(e - ce) <= *r)
    }
}

impl Autopilot {
    /// MISSION_COUNT: a fence upload begins (a count of 0 clears the fence).
    pub(super) fn mission_count(&mut self, c: &d::MISSION_COUNT_DATA) {
        let fence = c.mission_type == d::MavMissionType::MAV_MISSION_TYPE_FENCE;
        if !fence {
            return self.mission_ack(c.mission_type, d::MavMissionResult::MAV_MISSION_UNSUPPORTED);
        }
        self.fence.expected = c.count;
        self.fence.items.clear();
        if c.count == 0 {
            self.fence.polygons.clear();
            self.fence.circles.clear();
            return self.mission_ack(c.mission_type, d::MavMissionResult::MAV_MISSION_ACCEPTED);
        }
        self.request_item(0);
    }

    /// MISSION_ITEM_INT of a fence: the next item, or the one expected asked for again; the
    /// last one builds the fence.
    pub(super) fn fence_item(&mut self, it: &d::MISSION_ITEM_INT_DATA) {
        if usize::from(it.seq) != self.fence.items.len() {
            return self.request_item(self.fence.items.len() as u16);
        }
        self.fence.items.push(it.clone());
        if self.fence.items.len() < usize::from(self.fence.expected) {
            return self.request_item(self.fence.items.len() as u16);
        }
        let result = self.build_fence();
        self.mission_ack(d::MavMissionType::MAV_MISSION_TYPE_FENCE, result);
    }

    /// Outside the geofence, armed and airborne: hold (once per breach).
    pub(super) fn check_fence(&mut self) {
        if self.fence.active() && self.vehicle.armed && !self.vehicle.on_the_ground() {
            let inside = self
                .fence
                .contains(self.vehicle.p.north, self.vehicle.p.east);
            if !inside && !self.fence.breached {
                self.fence.breached = true;
                self.text(
                    d::MavSeverity::MAV_SEVERITY_CRITICAL,
                    "Geofence breached: holding",
                );
                self.set_mode(Mode::Hold);
            } else if inside {
                self.fence.breached = false;
            }
        }
    }

    pub(super) fn mission_ack(
        &mut self,
        mission_type: d::MavMissionType,
        mavtype: d::MavMissionResult,
    ) {
        self.outbox.push(Msg::MISSION_ACK(d::MISSION_ACK_DATA {
            mavtype,
            mission_type,
            ..Default::default()
        }));
    }

    fn request_item(&mut self, seq: u16) {
        self.outbox
            .push(Msg::MISSION_REQUEST_INT(d::MISSION_REQUEST_INT_DATA {
                seq,
                mission_type: d::MavMissionType::MAV_MISSION_TYPE_FENCE,
                ..Default::default()
            }));
    }

    /// Local (north, east) of a fence item's lat/lon (degE7), flat earth about the origin.
    fn local(&self, lat: i32, lon: i32) -> (f64, f64) {
        let (lat0, lon0, _) = self.config.origin;
        let r = 6_371_000.0;
        let n = (f64::from(lat) * 1e-7 - lat0).to_radians() * r;
        let e = (f64::from(lon) * 1e-7 - lon0).to_radians() * r * lat0.to_radians().cos();
        (n, e)
    }

    fn build_fence(&mut self) -> d::MavMissionResult {
        use d::MavCmd as C;
        let items = std::mem::take(&mut self.fence.items);
        let (mut polygons, mut circles) = (Vec::new(), Vec::new());
        let mut i = 0;
        while i < items.len() {
            let it = &items[i];
            match it.command {
                C::MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION => {
                    let n = it.param1 as usize;
                    if n < 3 || i + n > items.len() {
                        return d::MavMissionResult::MAV_MISSION_INVALID_PARAM1;
                    }
                    polygons.push(
                        items[i..i + n]
                            .iter()
                            .map(|v| self.local(v.x, v.y))
                            .collect(),
                    );
                    i += n;
                }
                C::MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION => {
                    circles.push((self.local(it.x, it.y), f64::from(it.param1)));
                    i += 1;
                }
                _ => return d::MavMissionResult::MAV_MISSION_UNSUPPORTED,
            }
        }
        self.fence.polygons = polygons;
        self.fence.circles = circles;
        self.fence.breached = false;
        self.text(d::MavSeverity::MAV_SEVERITY_INFO, "Geofence uploaded");
        d::MavMissionResult::MAV_MISSION_ACCEPTED
    }
}

#[cfg(test)]
mod tests {
    use super::super::testkit::*;
    use super::*;

    #[test]
    fn an_uploaded_fence_holds_the_vehicle_at_its_edge() {
        let mut ap = offboard_hover(crate::sim::Scenario::default());
        // A 4 m square around the origin, uploaded with the mission protocol.
        let (lat0, lon0, _) = ap.config.origin;
        let deg = |m: f64| m / 6_371_000.0_f64 * 180.0 / std::f64::consts::PI;
        let corner = |n: f64, e: f64| {
            (
                (1e7 * (lat0 + deg(n))) as i32,
                (1e7 * (lon0 + deg(e) / lat0.to_radians().cos())) as i32,
            )
        };
        let corners = [
            corner(-2.0, -2.0),
            corner(-2.0, 2.0),
            corner(2.0, 2.0),
            corner(2.0, -2.0),
        ];
        ap.handle(&Msg::MISSION_COUNT(d::MISSION_COUNT_DATA {
            count: 4,
            mission_type: d::MavMissionType::MAV_MISSION_TYPE_FENCE,
            ..Default::default()
        }));
        for (seq, (x, y)) in corners.iter().enumerate() {
            let out = fly(&mut ap, 0.01, Some((0.0, 0.0, -2.0)));
            assert!(
                out.iter()
                    .any(|m| matches!(m, Msg::MISSION_REQUEST_INT(r) if usize::from(r.seq) == seq)),
                "asks for item {seq}"
            );
            ap.handle(&Msg::MISSION_ITEM_INT(d::MISSION_ITEM_INT_DATA {
                seq: seq as u16,
                x: *x,
                y: *y,
                param1: 4.0,
                command: d::MavCmd::MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                mission_type: d::MavMissionType::MAV_MISSION_TYPE_FENCE,
                ..Default::default()
            }));
        }
        let out = fly(&mut ap, 0.01, Some((0.0, 0.0, -2.0)));
        assert!(out.iter().any(|m| matches!(m, Msg::MISSION_ACK(a) if a.mavtype == d::MavMissionResult::MAV_MISSION_ACCEPTED)));
        // Sent towards 5 m north, it stops at the fence and holds.
        fly(&mut ap, 8.0, Some((5.0, 0.0, -2.0)));
        assert_eq!(ap.mode, Mode::Hold);
        assert!(
            ap.vehicle.p.north < 3.0 && ap.vehicle.p.north > 1.5,
            "{}",
            ap.vehicle.p.north
        );
    }
}
