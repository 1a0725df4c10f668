//! The fence over the mission protocol: `MISSION_COUNT`, then each `MISSION_ITEM_INT` the
//! autopilot asks for (`MISSION_REQUEST_INT`), until its `MISSION_ACK`. PX4 and ArduPilot
//! both take an inclusion polygon this way (`MAV_MISSION_TYPE_FENCE`).

use crate::coord::Geodetic;
use crate::link::dialect as d;
use crate::link::Message;

/// An inclusion polygon fence, ready to upload to one vehicle.
#[derive(Clone, Debug)]
pub struct FenceUpload {
    items: Vec<d::MISSION_ITEM_INT_DATA>,
    target_system: u8,
}

impl FenceUpload {
    /// The polygon through `vertices` (in order; the autopilot closes it), for the vehicle
    /// `target_system` (component 1, the autopilot). Positions go as 1e-7 degrees.
    pub fn inclusion_polygon(vertices: &[Geodetic], target_system: u8) -> Self {
        let n = vertices.len();
        let items = vertices
            .iter()
            .enumerate()
            .map(|(i, g)| d::MISSION_ITEM_INT_DATA {
                param1: n as f32,
                x: (g.lat * 1e7).round() as i32,
                y: (g.lon * 1e7).round() as i32,
                seq: i as u16,
                command: d::MavCmd::MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                target_system,
                target_component: 1,
                frame: d::MavFrame::MAV_FRAME_GLOBAL,
                mission_type: d::MavMissionType::MAV_MISSION_TYPE_FENCE,
                ..Default::default()
            })
            .collect();
        FenceUpload {
            items,
            target_system,
        }
    }

    /// How many items the fence has.
    pub fn len(&self) -> usize {
        self.items.len()
    }

    /// Whether the fence has no item.
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    /// The message that opens the upload: how many items follow.
    pub fn count(&self) -> Message {
        Message::MISSION_COUNT(d::MISSION_COUNT_DATA {
            count: self.items.len() as u16,
            target_system: self.target_system,
            target_component: 1,
            mission_type: d::MavMissionType::MAV_MISSION_TYPE_FENCE,
            ..Default::default()
        })
    }

    /// The item the autopilot asked for, or `None` past the end.
    pub fn item(&self, seq: u16) -> Option<Message> {
        self.items
            .get(usize::from(seq))
            .map(|it| Message::MISSION_ITEM_INT(it.clone()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_polygon_goes_as_vertices_of_the_fence_in_1e7_degrees() {
        let g = |lat, lon| Geodetic { lat, lon, alt: 0.0 };
        let f = FenceUpload::inclusion_polygon(
            &[
                g(47.0, 8.0),
                g(47.001, 8.0),
                g(47.001, 8.001),
                g(47.0, 8.001),
            ],
            7,
        );
        assert_eq!(f.len(), 4);
        let Message::MISSION_COUNT(c) = f.count() else {
            panic!("a count")
        };
        assert_eq!((c.count, c.target_system), (4, 7));
        assert_eq!(c.mission_type, d::MavMissionType::MAV_MISSION_TYPE_FENCE);
        let Some(Message::MISSION_ITEM_INT(it)) = f.item(2) else {
            panic!("item 2")
        };
        assert_eq!(
            (it.seq, it.x, it.y, it.param1),
            (2, 470_010_000, 80_010_000, 4.0)
        );
        assert_eq!(
            it.command,
            d::MavCmd::MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
        );
        assert!(f.item(4).is_none());
    }
}
