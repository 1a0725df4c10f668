//! The parameter protocol (PARAM_REQUEST_LIST, PARAM_REQUEST_READ, PARAM_SET, answered with
//! PARAM_VALUE) over the parameters a personality's [`Rules`](super::Rules) name, with the
//! stacks' defaults. Only known parameters can be set; all are REAL32.

use super::{Autopilot, Personality, Rules};
use crate::link::dialect::{self as d, MavMessage as Msg};
use std::collections::BTreeMap;

/// The parameters the sim knows (PARAM_* protocol), with the stacks' defaults.
pub fn default_params(p: Personality) -> BTreeMap<String, f32> {
    Rules::of(p)
        .params
        .iter()
        .map(|(k, v)| ((*k).to_string(), *v))
        .collect()
}

impl Autopilot {
    /// A parameter's value (0 for one the vehicle does not have).
    pub(super) fn param(&self, name: &str) -> f64 {
        f64::from(self.params.get(name).copied().unwrap_or(0.0))
    }

    /// PARAM_REQUEST_LIST: every parameter, in name order.
    pub(super) fn param_list(&mut self) {
        let n = self.params.len() as u16;
        let all: Vec<(String, f32)> = self.params.iter().map(|(k, v)| (k.clone(), *v)).collect();
        for (i, (k, v)) in all.into_iter().enumerate() {
            self.param_value(&k, v, i as u16, n);
        }
    }

    /// PARAM_REQUEST_READ: one parameter, by index (>= 0) or by name.
    pub(super) fn param_read(&mut self, r: &d::PARAM_REQUEST_READ_DATA) {
        let name = r
            .param_id
            .to_str()
            .unwrap_or("")
            .trim_end_matches('\0')
            .to_string();
        let found = if r.param_index >= 0 {
            self.params
                .iter()
                .nth(r.param_index as usize)
                .map(|(k, v)| (k.clone(), *v))
        } else {
            self.params.get(&name).map(|v| (name.clone(), *v))
        };
        if let Some((k, v)) = found {
            let i = self.params.keys().position(|x| *x == k).unwrap_or(0) as u16;
            self.param_value(&k, v, i, self.params.len() as u16);
        }
    }

    /// PARAM_SET: a known parameter takes the value and is echoed back; others are ignored.
    pub(super) fn param_set(&mut self, s: &d::PARAM_SET_DATA) {
        let name = s
            .param_id
            .to_str()
            .unwrap_or("")
            .trim_end_matches('\0')
            .to_string();
        if self.params.contains_key(&name) {
            self.params.insert(name.clone(), s.param_value);
            let i = self.params.keys().position(|x| *x == name).unwrap_or(0) as u16;
            self.param_value(&name, s.param_value, i, self.params.len() as u16);
        }
    }

    fn param_value(&mut self, name: &str, v: f32, index: u16, count: u16) {
        self.outbox.push(Msg::PARAM_VALUE(d::PARAM_VALUE_DATA {
            param_value: v,
            param_count: count,
            param_index: index,
            param_id: name.into(),
            param_type: d::MavParamType::MAV_PARAM_TYPE_REAL32,
        }));
    }
}

#[cfg(test)]
mod tests {
    use super::super::testkit::*;
    use super::*;
    use crate::sim::Mode;

    #[test]
    fn params_read_and_write() {
        let mut ap = px4();
        ap.handle(&Msg::PARAM_SET(d::PARAM_SET_DATA {
            param_value: 0.0,
            param_id: "COM_OBL_RC_ACT".into(),
            ..Default::default()
        }));
        let out = fly(&mut ap, 0.01, None);
        let v: Vec<(String, f32)> = out
            .iter()
            .filter_map(|m| {
                if let Msg::PARAM_VALUE(p) = m {
                    Some((
                        p.param_id
                            .to_str()
                            .unwrap_or("")
                            .trim_end_matches('\0')
                            .to_string(),
                        p.param_value,
                    ))
                } else {
                    None
                }
            })
            .collect();
        assert_eq!(v, vec![("COM_OBL_RC_ACT".to_string(), 0.0)]);
        // With COM_OBL_RC_ACT = 0 a lost stream leaves the vehicle sinking in POSCTL.
        go_offboard(&mut ap);
        fly(&mut ap, 5.0, Some((0.0, 0.0, -2.0)));
        fly(&mut ap, 4.0, None);
        assert_eq!(ap.mode, Mode::Position);
        assert!(ap.vehicle.p.down > -1.0, "sinking: {}", ap.vehicle.p.down);
    }
}
