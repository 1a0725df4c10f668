//! The Foxglove (and Lichtblick) layout of a log: which panels show which channels
//! (`docs/logs.md`, "Opening a log in Foxglove or Lichtblick").
//!
//! One vehicle's layout is `docs/foxglove-layout.json`: the 3D view of the site following
//! the vehicle above the map, robustness and tracking error plots, the events and the
//! monitor. A fleet's shows every vehicle: the 3D view of the site with each vehicle's
//! paths and pose (not following any one), the map with each track in its colour, each
//! vehicle's robustness and tracking error in the two plots, and each vehicle's events.

use super::records::topics as t;
use serde_json::{json, Value};

/// The tracks' colours on the map, the vehicles' in turn (the first is one vehicle's).
const COLOURS: [&str; 6] = [
    "#e67814", "#9628aa", "#0096a0", "#e1008c", "#826e00", "#5a3cd2",
];

/// A plotted path.
fn path(value: String, label: String) -> Value {
    json!({"value": value, "enabled": true, "timestampMethod": "receiveTime", "label": label})
}

/// Panels `ids` side by side in `direction`, each an equal share.
fn split(direction: &str, ids: &[Value]) -> Value {
    match ids {
        [] => Value::Null,
        [one] => one.clone(),
        [first, rest @ ..] => json!({
            "direction": direction,
            "first": first,
            "second": split(direction, rest),
            "splitPercentage": 100.0 / ids.len() as f64,
        }),
    }
}

/// The layout of a log of `vehicles` (their names, a fleet's; empty: one vehicle's log,
/// topics without a name before them).
pub fn foxglove_layout(vehicles: &[&str]) -> Value {
    let fleet = !vehicles.is_empty();
    let prefixes: Vec<String> = if fleet {
        vehicles.iter().map(|v| format!("/{v}")).collect()
    } else {
        vec![String::new()]
    };
    // A plotted path's label: the vehicle's name before it in a fleet's.
    let of = |p: &str, label: &str| {
        if fleet {
            format!("{} {label}", &p[1..])
        } else {
            label.to_string()
        }
    };
    let mut topics = serde_json::Map::new();
    for p in &prefixes {
        for s in [t::SCENE_SITE, t::SCENE_PATHS] {
            topics.insert(format!("{p}{s}"), json!({"visible": true}));
        }
        topics.insert(
            format!("{p}{}", t::POSE),
            json!({"visible": true, "type": "axis", "axisScale": 0.4}),
        );
    }
    let mut three_d = json!({
        "followMode": "follow-position",
        "followTf": "base_link",
        "scene": {"enableStats": false},
        "cameraState": {
            "distance": 14, "perspective": true, "phi": 55, "thetaOffset": 30,
            "targetOffset": [0, 0, 1], "target": [0, 0, 0], "targetOrientation": [0, 0, 0, 1],
            "fovy": 45, "near": 0.5, "far": 500
        },
        "topics": topics,
    });
    if fleet {
        // The site, not one vehicle: every vehicle stays in view.
        three_d["followMode"] = json!("follow-none");
        three_d["followTf"] = json!("site");
        three_d["cameraState"]["distance"] = json!(30);
    }
    let robustness: Vec<Value> = prefixes
        .iter()
        .flat_map(|p| {
            [
                ("rho_predicted", "predicted rho"),
                ("rho_lo", "interval low"),
                ("rho_hi", "interval high"),
            ]
            .map(|(f, l)| path(format!("{p}{}.{f}", t::MONITOR), of(p, l)))
        })
        .collect();
    let errors: Vec<Value> = prefixes
        .iter()
        .map(|p| path(format!("{p}{}.error", t::FLOWN), of(p, "error")))
        .collect();
    let colours: serde_json::Map<String, Value> = prefixes
        .iter()
        .enumerate()
        .map(|(i, p)| {
            (
                format!("{p}{}", t::LOCATION),
                json!(COLOURS[i % COLOURS.len()]),
            )
        })
        .collect();
    let mut config = json!({
        "3D!site": three_d,
        "Plot!robustness": {
            "title": "robustness [m]",
            "paths": robustness,
            "showLegend": true, "legendDisplay": "floating", "xAxisVal": "timestamp",
            "minYValue": -0.5, "maxYValue": 1.0
        },
        "Plot!error": {
            "title": "tracking error [m]",
            "paths": errors,
            "showLegend": true, "legendDisplay": "floating", "xAxisVal": "timestamp"
        },
        "map!location": {
            "layer": "map", "zoomLevel": 19,
            "followTopic": format!("{}{}", prefixes[0], t::LOCATION),
            "topicColors": colours,
            "disabledTopics": []
        },
    });
    let mut events = Vec::new();
    for p in &prefixes {
        let id = if fleet {
            format!("RosOut!events-{}", &p[1..])
        } else {
            "RosOut!events".to_string()
        };
        config[&id] = json!({"topicToRender": format!("{p}{}", t::EVENTS), "minLogLevel": 1});
        events.push(json!(id));
    }
    // One vehicle: its monitor's task states beside its events.
    let bottom = if fleet {
        split("row", &events)
    } else {
        config["RawMessages!monitor"] =
            json!({"topicPath": t::MONITOR, "diffEnabled": false, "expansion": "all"});
        split("row", &[events[0].clone(), json!("RawMessages!monitor")])
    };
    json!({
        "configById": config,
        "globalVariables": {},
        "userNodes": {},
        "playbackConfig": {"speed": 1},
        "layout": {
            "direction": "row",
            "first": {"direction": "column", "first": "3D!site", "second": "map!location", "splitPercentage": 65},
            "second": {
                "direction": "column",
                "first": {"direction": "column", "first": "Plot!robustness", "second": "Plot!error", "splitPercentage": 60},
                "second": bottom,
                "splitPercentage": 60
            },
            "splitPercentage": 55
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_vehicles_layout_is_the_one_in_the_docs() {
        let text = std::fs::read_to_string("docs/foxglove-layout.json").unwrap();
        let docs: Value = serde_json::from_str(&text).unwrap();
        assert_eq!(foxglove_layout(&[]), docs);
    }

    #[test]
    fn a_fleets_layout_shows_every_vehicle() {
        let l = foxglove_layout(&["uav1", "uav2"]);
        let c = &l["configById"];
        for v in ["uav1", "uav2"] {
            for topic in ["scene/site", "scene/paths", "vehicle/pose"] {
                assert_eq!(
                    c["3D!site"]["topics"][format!("/{v}/{topic}")]["visible"],
                    true
                );
            }
            assert!(c["map!location"]["topicColors"][format!("/{v}/vehicle/location")].is_string());
            assert_eq!(
                c[format!("RosOut!events-{v}")]["topicToRender"],
                format!("/{v}/events")
            );
        }
        let paths: Vec<&str> = c["Plot!error"]["paths"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| p["value"].as_str().unwrap())
            .collect();
        assert_eq!(paths, ["/uav1/flown.error", "/uav2/flown.error"]);
        assert_eq!(c["3D!site"]["followMode"], "follow-none");
    }
}
