//! Which vehicles fly the mission: one `[vehicle]`, or a fleet of `[[vehicles]]` with
//! `[fleet]`. Rules (also in `docs/fleet.md`):
//! - one of the two forms, never both, never neither;
//! - every entry has a name, unique among the vehicles; a `system_id`, when given, is a
//!   MAVLink system id (1 to 255) of its own;
//! - `[fleet] separation` is a positive number of metres, required with two vehicles or more,
//!   and only with `[[vehicles]]`;
//! - no two starts closer than the separation.

use super::Checker;
use crate::mission::raw::{RawMission, RawVehicle};
use crate::mission::source::{Diagnostic, FieldPath};
use crate::mission::Vehicle;

/// One `[[vehicles]]` entry, checked.
#[derive(Clone, Debug, PartialEq)]
pub(in crate::mission) struct NamedVehicle {
    pub name: String,
    pub system_id: Option<u8>,
    pub vehicle: Vehicle,
}

impl Checker {
    /// The vehicles as written, each with the path of its table: `[vehicle]`, or every
    /// `[[vehicles]]` entry. Reports a file with both forms or neither.
    pub(super) fn vehicle_entries(&mut self, raw: &RawMission) -> Vec<(FieldPath, RawVehicle)> {
        let fleet: Vec<(FieldPath, RawVehicle)> = raw
            .vehicles
            .iter()
            .enumerate()
            .map(|(i, v)| (FieldPath::root("vehicles").index(i), v.vehicle()))
            .collect();
        match (&raw.vehicle, fleet.is_empty()) {
            (Some(v), true) => vec![(FieldPath::root("vehicle"), v.clone())],
            (None, false) => fleet,
            (Some(_), false) => {
                self.report(
                    Diagnostic::new(
                        FieldPath::root("vehicles"),
                        "the mission has both [vehicle] and [[vehicles]]",
                    )
                    .fix("write one vehicle as [vehicle], or every vehicle of a fleet as [[vehicles]]"),
                );
                fleet
            }
            (None, true) => {
                self.report(
                    Diagnostic::new(FieldPath::default(), "the mission has no vehicle").fix(
                        "add a [vehicle] table, or a [[vehicles]] table for each vehicle of a fleet",
                    ),
                );
                Vec::new()
            }
        }
    }

    /// The fleet's names, system ids and separation (`[[vehicles]]`, `[fleet]`), with its
    /// checked `vehicles` (one per entry, `None` where an entry was refused). Empty names for
    /// a `[vehicle]` file, whose separation is 0.
    pub(super) fn fleet(
        &mut self,
        raw: &RawMission,
        vehicles: &[Option<Vehicle>],
    ) -> (Vec<Option<NamedVehicle>>, f64) {
        let separation = self.separation(raw);
        if raw.vehicles.is_empty() {
            return (Vec::new(), separation.unwrap_or(0.0));
        }
        let path = |i: usize| FieldPath::root("vehicles").index(i);
        let mut named = Vec::new();
        for (i, (entry, v)) in raw.vehicles.iter().zip(vehicles).enumerate() {
            let name = entry.name.trim();
            let mut ok = true;
            if name.is_empty() {
                ok = false;
                self.report(
                    Diagnostic::new(path(i).key("name"), "the vehicle's name is empty")
                        .fix("give every vehicle a short name, e.g. name = \"uav1\""),
                );
            } else if let Some(j) = raw.vehicles[..i].iter().position(|o| o.name.trim() == name) {
                ok = false;
                self.report(
                    Diagnostic::new(
                        path(i).key("name"),
                        format!("the name \"{name}\" is already used by vehicles[{j}]"),
                    )
                    .fix("give every vehicle its own name: logs and --connect NAME=URL use it"),
                );
            }
            let system_id = match entry.system_id {
                None => None,
                Some(id) if (1..=255).contains(&id) => {
                    if let Some(j) = raw.vehicles[..i]
                        .iter()
                        .position(|o| o.system_id == Some(id))
                    {
                        ok = false;
                        self.report(
                            Diagnostic::new(
                                path(i).key("system_id"),
                                format!("system id {id} is already vehicles[{j}]'s"),
                            )
                            .fix("give each vehicle the MAVLink system id its autopilot has (SYSID_THISMAV, MAV_SYS_ID)"),
                        );
                    }
                    u8::try_from(id).ok()
                }
                Some(id) => {
                    ok = false;
                    self.report(
                        Diagnostic::new(
                            path(i).key("system_id"),
                            format!("system id {id} is not a MAVLink system id (1 to 255)"),
                        )
                        .fix("write the autopilot's system id, 1 to 255"),
                    );
                    None
                }
            };
            named.push(v.clone().filter(|_| ok).map(|vehicle| NamedVehicle {
                name: name.to_string(),
                system_id,
                vehicle,
            }));
        }
        let d = match separation {
            Some(d) => d,
            None if raw.vehicles.len() >= 2 => {
                if raw.fleet.as_ref().is_none_or(|f| f.separation.is_none()) {
                    self.report(
                        Diagnostic::new(
                            FieldPath::root("vehicles").index(1),
                            format!(
                                "a fleet of {} vehicles needs [fleet] separation",
                                raw.vehicles.len()
                            ),
                        )
                        .fix("add [fleet] with separation = the least distance between two vehicles, in metres, e.g. 2.0"),
                    );
                }
                return (named, 0.0);
            }
            None => 0.0,
        };
        // No two starts closer than the separation.
        for i in 0..vehicles.len() {
            for j in 0..i {
                let (Some(a), Some(b)) = (&vehicles[i], &vehicles[j]) else {
                    continue;
                };
                let gap = (a.start - b.start).norm();
                if gap < d {
                    self.report(
                        Diagnostic::new(
                            path(i).key("start"),
                            format!(
                                "the start is {gap:.3} m from vehicles[{j}]'s, closer than the separation of {d} m"
                            ),
                        )
                        .fix("move the starts at least the separation apart"),
                    );
                }
            }
        }
        (named, d)
    }

    /// `[fleet] separation`: a positive number of metres, only with `[[vehicles]]`.
    fn separation(&mut self, raw: &RawMission) -> Option<f64> {
        let fleet = raw.fleet.as_ref()?;
        let path = FieldPath::root("fleet").key("separation");
        if raw.vehicles.is_empty() {
            self.report(
                Diagnostic::new(FieldPath::root("fleet"), "[fleet] without [[vehicles]]")
                    .fix("write the vehicles as [[vehicles]] tables, or remove [fleet]"),
            );
            return None;
        }
        self.positive(path, fleet.separation?, "m")
    }
}

#[cfg(test)]
mod tests {
    use super::super::parse;
    use super::super::tests::{mockup_with, only, problems, MOCKUP};

    /// The mock-up's `[vehicle]` table.
    fn vehicle_table() -> String {
        let s = MOCKUP.find("[vehicle]").unwrap();
        let e = s + MOCKUP[s..].find("\n\n").unwrap();
        MOCKUP[s..e].to_string()
    }

    /// The mock-up's `[vehicle]` as `[[vehicles]]` entries named `names`, started `dy` apart
    /// along y, and `extra` after them.
    fn fleet(names: &[&str], dy: f64, extra: &str) -> String {
        let table = vehicle_table();
        let mut entries = String::new();
        for (i, n) in names.iter().enumerate() {
            let t = table
                .replacen("[vehicle]", &format!("[[vehicles]]\nname = \"{n}\""), 1)
                .replacen(
                    "start = [0.5, 2.0, 1.0]",
                    &format!("start = [0.5, {:.2}, 1.0]", 2.0 - dy * i as f64),
                    1,
                );
            entries.push_str(&t);
            entries.push_str("\n\n");
        }
        mockup_with(&[(&table, &format!("{entries}{extra}"))])
    }

    #[test]
    fn a_one_entry_fleet_is_the_same_mission_as_its_vehicle() {
        let one = parse(&fleet(&["uav1"], 0.0, "")).unwrap();
        let twin = parse(MOCKUP).unwrap();
        assert_eq!(one.mission, twin.mission);
        assert_eq!(one.fleet.len(), 1);
        assert_eq!(one.fleet[0].name, "uav1");
        assert_eq!(one.fleet[0].vehicle, twin.mission.vehicle);
    }

    #[test]
    fn a_fleet_is_read_with_its_names_ids_and_separation() {
        let text = fleet(&["uav1", "uav2"], 1.0, "[fleet]\nseparation = 0.8\n").replacen(
            "name = \"uav2\"",
            "name = \"uav2\"\nsystem_id = 7",
            1,
        );
        let p = parse(&text).unwrap();
        assert_eq!(p.separation, 0.8);
        let names: Vec<_> = p
            .fleet
            .iter()
            .map(|v| (v.name.as_str(), v.system_id))
            .collect();
        assert_eq!(names, [("uav1", None), ("uav2", Some(7))]);
        assert_eq!(p.fleet[1].vehicle.start.y, 1.0);
    }

    #[test]
    fn both_forms_or_neither_are_refused() {
        let both = fleet(&["uav1"], 0.0, &format!("{}\n", vehicle_table()));
        let (said, _) = only(&both);
        assert_eq!(
            said,
            "vehicles: the mission has both [vehicle] and [[vehicles]]"
        );
        let none = fleet(&[], 0.0, "");
        let (said, _) = only(&none);
        assert_eq!(said, ": the mission has no vehicle");
    }

    #[test]
    fn a_fleet_needs_unique_names_ids_a_separation_and_starts_apart() {
        let (said, _) = only(&fleet(&["uav1", "uav2"], 1.0, ""));
        assert_eq!(
            said,
            "vehicles[1]: a fleet of 2 vehicles needs [fleet] separation"
        );
        let (said, _) = only(&fleet(
            &["uav1", "uav1"],
            1.0,
            "[fleet]\nseparation = 0.5\n",
        ));
        assert_eq!(
            said,
            "vehicles[1].name: the name \"uav1\" is already used by vehicles[0]"
        );
        let (said, _) = only(&fleet(&["a", "b"], 0.4, "[fleet]\nseparation = 0.5\n"));
        assert_eq!(
            said,
            "vehicles[1].start: the start is 0.400 m from vehicles[0]'s, closer than the separation of 0.5 m"
        );
        let (said, _) = only(&fleet(&["a", "b"], 1.0, "[fleet]\nseparation = -1\n"));
        assert_eq!(
            said,
            "fleet.separation: must be a positive number of m, not -1"
        );
        let ids = fleet(&["a", "b", "c"], 1.0, "[fleet]\nseparation = 0.5\n")
            .replacen("name = \"a\"", "name = \"a\"\nsystem_id = 3", 1)
            .replacen("name = \"b\"", "name = \"b\"\nsystem_id = 3", 1)
            .replacen("name = \"c\"", "name = \"c\"\nsystem_id = 300", 1);
        let said: Vec<String> = problems(&ids)
            .iter()
            .map(|d| format!("{}: {}", d.path, d.message))
            .collect();
        assert_eq!(
            said,
            [
                "vehicles[1].system_id: system id 3 is already vehicles[0]'s",
                "vehicles[2].system_id: system id 300 is not a MAVLink system id (1 to 255)",
            ]
        );
        let (said, _) = only(&mockup_with(&[(
            "[workspace]",
            "[fleet]\nseparation = 1.0\n\n[workspace]",
        )]));
        assert_eq!(said, "fleet: [fleet] without [[vehicles]]");
    }

    #[test]
    fn every_vehicles_start_is_placed_like_the_vehicles() {
        // The second start in the tower, at the origin.
        let text = fleet(&["a", "b"], 1.0, "[fleet]\nseparation = 0.5\n").replacen(
            "start = [0.5, 1.00, 1.0]",
            "start = [0.0, 0.0, 1.0]",
            1,
        );
        let (said, _) = only(&text);
        assert!(
            said.starts_with("vehicles[1].start: the start [0, 0, 1] is inside obstacle \"tower\""),
            "{said}"
        );
    }
}
