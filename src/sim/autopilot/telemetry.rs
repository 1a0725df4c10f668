//! The messages the autopilot sends, built from its state on demand: HEARTBEAT, the local
//! and global position (the estimate, or the truth in SIM_STATE), attitude from the thrust
//! vector, status, battery, home and EKF origin, the estimator's flags and the version.

use super::Autopilot;
use crate::link::dialect::{self as d, MavMessage as Msg};
use crate::link::ids;
use crate::sim::Mode;

impl Autopilot {
    pub(super) fn time_ms(&self) -> u32 {
        (self.now * 1000.0) as u32
    }

    /// The message `id` now, when the sim has it.
    pub fn message(&mut self, id: u32) -> Option<Msg> {
        let est = self.estimate();
        let v = &self.vehicle;
        let landed = if v.on_the_ground() {
            d::MavLandedState::MAV_LANDED_STATE_ON_GROUND
        } else if self.mode == Mode::Land {
            d::MavLandedState::MAV_LANDED_STATE_LANDING
        } else {
            d::MavLandedState::MAV_LANDED_STATE_IN_AIR
        };
        let (lat0, lon0, alt0) = self.config.origin;
        let lat = lat0 + v.p.north / 6_371_000.0 * 180.0 / std::f64::consts::PI;
        let lon = lon0
            + v.p.east / (6_371_000.0 * lat0.to_radians().cos()) * 180.0 / std::f64::consts::PI;
        Some(match id {
            ids::HEARTBEAT => {
                let mut base = d::MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
                if v.armed {
                    base |= d::MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
                }
                Msg::HEARTBEAT(d::HEARTBEAT_DATA {
                    custom_mode: self.rules.modes.encode(self.mode),
                    mavtype: d::MavType::MAV_TYPE_QUADROTOR,
                    autopilot: self.rules.mav_autopilot,
                    base_mode: base,
                    system_status: if v.armed { d::MavState::MAV_STATE_ACTIVE } else { d::MavState::MAV_STATE_STANDBY },
                    mavlink_version: 3,
                })
            }
            ids::LOCAL_POSITION_NED => {
                if self.rules.local_position_needs_estimate && !self.ready() {
                    return None;
                }
                Msg::LOCAL_POSITION_NED(d::LOCAL_POSITION_NED_DATA {
                    time_boot_ms: self.time_ms(),
                    x: est.north as f32,
                    y: est.east as f32,
                    z: est.down as f32,
                    vx: v.v.north as f32,
                    vy: v.v.east as f32,
                    vz: v.v.down as f32,
                })
            }
            ids::ATTITUDE => {
                let f = v.force;
                let up = (-f[2]).max(1e-6);
                // Tilt from the thrust vector, in the body frame turned by the yaw.
                let (s, c) = self.yaw.sin_cos();
                let (fwd, right) = (c * f[0] + s * f[1], -s * f[0] + c * f[1]);
                Msg::ATTITUDE(d::ATTITUDE_DATA {
                    time_boot_ms: self.time_ms(),
                    roll: (right / up).atan() as f32,
                    pitch: (-fwd / up).atan() as f32,
                    yaw: self.yaw as f32,
                    ..Default::default()
                })
            }
            ids::EXTENDED_SYS_STATE => Msg::EXTENDED_SYS_STATE(d::EXTENDED_SYS_STATE_DATA { vtol_state: d::MavVtolState::MAV_VTOL_STATE_MC, landed_state: landed }),
            ids::SYS_STATUS => {
                // ArduPilot reports its pre-arm checks passing as the PREARM_CHECK sensor's
                // health ("always healthy when armed"), once its EKF has an origin.
                use d::MavSysStatusSensor as S;
                let prearm = self.rules.prearm_health && (self.ready() || v.armed);
                let health = if prearm { S::MAV_SYS_STATUS_PREARM_CHECK } else { S::empty() };
                Msg::SYS_STATUS(d::SYS_STATUS_DATA {
                    onboard_control_sensors_present: S::MAV_SYS_STATUS_PREARM_CHECK,
                    onboard_control_sensors_enabled: S::MAV_SYS_STATUS_PREARM_CHECK,
                    onboard_control_sensors_health: health,
                    voltage_battery: (14_000.0 + 2_800.0 * self.battery) as u16,
                    current_battery: if v.armed { 1200 } else { 50 },
                    battery_remaining: (100.0 * self.battery) as i8,
                    ..Default::default()
                })
            }
            ids::GPS_GLOBAL_ORIGIN => {
                // The EKF origin: the local frame's geodetic origin, once the estimate is valid.
                if !self.ready() {
                    return None;
                }
                Msg::GPS_GLOBAL_ORIGIN(d::GPS_GLOBAL_ORIGIN_DATA {
                    latitude: (lat0 * 1e7) as i32,
                    longitude: (lon0 * 1e7) as i32,
                    altitude: ((alt0 + self.config.ground_z) * 1000.0) as i32,
                    time_usec: (self.now * 1e6) as u64,
                })
            }
            ids::SIM_STATE => {
                // ArduPilot SITL's ground truth: the true position, not the estimate. Its
                // `lat`/`lon` floats carry degE7, as `lat_int`/`lon_int` do.
                let (la, lo) = ((lat * 1e7).round(), (lon * 1e7).round());
                Msg::SIM_STATE(d::SIM_STATE_DATA {
                    q1: 1.0,
                    yaw: self.yaw as f32,
                    lat: la as f32,
                    lon: lo as f32,
                    lat_int: la as i32,
                    lon_int: lo as i32,
                    alt: (alt0 - (v.p.down - self.config.ground_z)) as f32,
                    vn: v.v.north as f32,
                    ve: v.v.east as f32,
                    vd: v.v.down as f32,
                    ..Default::default()
                })
            }
            ids::BATTERY_STATUS => Msg::BATTERY_STATUS(d::BATTERY_STATUS_DATA {
                battery_remaining: (100.0 * self.battery) as i8,
                current_battery: if v.armed { 1200 } else { 50 },
                ..Default::default()
            }),
            ids::HOME_POSITION => {
                if !self.ready() {
                    return None;
                }
                Msg::HOME_POSITION(d::HOME_POSITION_DATA {
                    latitude: (lat0 * 1e7) as i32,
                    longitude: (lon0 * 1e7) as i32,
                    altitude: (alt0 * 1000.0) as i32,
                    z: self.config.ground_z as f32,
                    q: [1.0, 0.0, 0.0, 0.0],
                    ..Default::default()
                })
            }
            ids::ESTIMATOR_STATUS => {
                use d::EstimatorStatusFlags as E;
                let flags = if self.ready() {
                    E::ESTIMATOR_ATTITUDE | E::ESTIMATOR_VELOCITY_HORIZ | E::ESTIMATOR_VELOCITY_VERT | E::ESTIMATOR_POS_HORIZ_REL | E::ESTIMATOR_POS_HORIZ_ABS | E::ESTIMATOR_POS_VERT_ABS
                } else {
                    E::ESTIMATOR_ATTITUDE
                };
                Msg::ESTIMATOR_STATUS(d::ESTIMATOR_STATUS_DATA { time_usec: (self.now * 1e6) as u64, flags, ..Default::default() })
            }
            ids::EKF_STATUS_REPORT => {
                use d::EkfStatusFlags as E;
                let flags = if self.ready() {
                    E::EKF_ATTITUDE | E::EKF_VELOCITY_HORIZ | E::EKF_VELOCITY_VERT | E::EKF_POS_HORIZ_REL | E::EKF_POS_HORIZ_ABS | E::EKF_POS_VERT_ABS
                } else {
                    E::EKF_ATTITUDE | E::EKF_CONST_POS_MODE
                };
                Msg::EKF_STATUS_REPORT(d::EKF_STATUS_REPORT_DATA { flags, ..Default::default() })
            }
            ids::GLOBAL_POSITION_INT => Msg::GLOBAL_POSITION_INT(d::GLOBAL_POSITION_INT_DATA {
                time_boot_ms: self.time_ms(),
                lat: (lat * 1e7) as i32,
                lon: (lon * 1e7) as i32,
                alt: ((alt0 - (v.p.down - self.config.ground_z)) * 1000.0) as i32,
                relative_alt: (-(v.p.down - self.config.ground_z) * 1000.0) as i32,
                vx: (v.v.north * 100.0) as i16,
                vy: (v.v.east * 100.0) as i16,
                vz: (v.v.down * 100.0) as i16,
                hdg: 0,
            }),
            ids::AUTOPILOT_VERSION => Msg::AUTOPILOT_VERSION(d::AUTOPILOT_VERSION_DATA {
                capabilities: d::MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2
                    | d::MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED,
                flight_sw_version: self.rules.flight_sw_version,
                uid: 0x48414e444f564552,
                ..Default::default()
            }),
            _ => return None,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::super::{Autopilot, AutopilotConfig};
    use crate::link::dialect::MavMessage as Msg;
    use crate::link::ids;
    use crate::sim::Personality;

    #[test]
    fn the_reported_position_is_noisy_as_asked() {
        let mut c = AutopilotConfig::new(Personality::Px4);
        c.scenario.position_noise = 0.05;
        c.scenario.seed = 3;
        let mut ap = Autopilot::new(c);
        let xs: Vec<f64> = (0..2000)
            .map(|_| match ap.message(ids::LOCAL_POSITION_NED) {
                Some(Msg::LOCAL_POSITION_NED(l)) => f64::from(l.x),
                _ => unreachable!("PX4 always reports"),
            })
            .collect();
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let sd = (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / xs.len() as f64).sqrt();
        assert!(
            mean.abs() < 0.01 && (sd - 0.05).abs() < 0.005,
            "mean {mean}, sd {sd}"
        );
        // Seeded: the same noise again.
        let mut c = AutopilotConfig::new(Personality::Px4);
        c.scenario.position_noise = 0.05;
        c.scenario.seed = 3;
        let mut again = Autopilot::new(c);
        let Some(Msg::LOCAL_POSITION_NED(l)) = again.message(ids::LOCAL_POSITION_NED) else {
            unreachable!()
        };
        assert_eq!(f64::from(l.x), xs[0]);
    }
}
