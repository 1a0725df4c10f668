//! The sim's settings from what a command line asks ([`merge`]): the vehicle file and the
//! scenario file, with the flags' values on top. A flag beats the scenario's value and the
//! scenario beats the default; gusts and the faults given in mission time (`m+T`) add to the
//! scenario's. Every flag's value is checked here, and its error names the flag, so that a
//! program only turns its arguments into [`Overrides`] and reads the files.

use super::autopilot::{default_params, AutopilotConfig, Personality};
use super::run::{SettingsError, SimSettings};
use super::scenario::{numbers, Deferred, FlagError, Gust, Scenario, When};
use super::vehicle::VehicleParams;

/// What the flags ask of the sim, as they write it: `None` (or empty) leaves the scenario's
/// value, or the default. Lists and times are the flags' text (`0,4,0`, `m+3`), checked by
/// [`merge`].
#[derive(Clone, Debug, PartialEq)]
pub struct Overrides {
    /// Which autopilot to behave like (`--autopilot`).
    pub personality: Personality,
    /// Sim seconds per wall second (`--speed`). Default: the caller's.
    pub speed: Option<f64>,
    /// Parameters set at start, `NAME=VALUE` (`--param`).
    pub params: Vec<String>,
    /// Geodetic origin, `LAT,LON,ALT` (`--origin`).
    pub origin: Option<String>,
    /// Sim seconds until the estimate is valid (`--ready-after`).
    pub ready_after: Option<f64>,
    /// Sim seconds of spool-up after a takeoff (`--takeoff-delay`).
    pub takeoff_delay: Option<f64>,
    /// Steady wind, `N,E,D` m/s (`--wind`).
    pub wind: Option<String>,
    /// Gusts, each `START,DURATION,N,E,D` (`--gust`), added to the scenario's.
    pub gusts: Vec<String>,
    /// Standard deviation of the estimate's noise, m (`--position-noise`).
    pub position_noise: Option<f64>,
    /// Wander of the estimate, m (`--position-wander`).
    pub position_wander: Option<f64>,
    /// Drift of the estimate, `N,E,D` m/s (`--position-drift`).
    pub position_drift: Option<String>,
    /// Fraction of frames lost (`--loss`).
    pub loss: Option<f64>,
    /// Added one-way latency, s (`--latency`).
    pub latency: Option<f64>,
    /// A dead link, `START,END` (`--blackout`).
    pub blackout: Option<String>,
    /// When the estimator fails (`--estimator-failure-at`).
    pub estimator_failure_at: Option<String>,
    /// When the battery drops to 15% (`--low-battery-at`).
    pub low_battery_at: Option<String>,
    /// When a pilot takes over (`--pilot-at`).
    pub pilot_at: Option<String>,
    /// Why arming is refused (`--deny-arming`).
    pub deny_arming: Option<String>,
    /// Seed of the random faults (`--seed`).
    pub seed: Option<u64>,
    /// Sim time runs on the wall clock alone, not waiting for a companion's setpoints
    /// (`--free-run`).
    pub free_run: bool,
}

impl Overrides {
    /// No flag given, for an autopilot.
    pub fn new(personality: Personality) -> Self {
        Overrides {
            personality,
            speed: None,
            params: Vec::new(),
            origin: None,
            ready_after: None,
            takeoff_delay: None,
            wind: None,
            gusts: Vec::new(),
            position_noise: None,
            position_wander: None,
            position_drift: None,
            loss: None,
            latency: None,
            blackout: None,
            estimator_failure_at: None,
            low_battery_at: None,
            pilot_at: None,
            deny_arming: None,
            seed: None,
            free_run: false,
        }
    }
}

/// A flag's value the sim cannot take, named as the flag with the value given.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum OverrideError {
    /// A time or a list of numbers that does not parse.
    #[error("--{flag} {given}: {source}")]
    Value {
        /// The flag, without its dashes.
        flag: &'static str,
        /// Its value as given.
        given: String,
        /// What is wrong with it.
        #[source]
        source: FlagError,
    },
    /// `--blackout` without a comma.
    #[error("--blackout {0}: expected START,END")]
    BlackoutForm(String),
    /// `--blackout` with one end in sim seconds and the other in mission seconds.
    #[error("--blackout {0}: both ends in sim seconds or both in mission seconds (m+12,m+15)")]
    BlackoutClocks(String),
    /// `--param` without `=`.
    #[error("--param {0}: expected NAME=VALUE")]
    ParamForm(String),
    /// `--param` naming a parameter the stack does not have.
    #[error(
        "--param {given}: unknown parameter {name}; {}known: {}",
        suggestion.as_ref().map_or(String::new(), |s| format!("did you mean {s}? ")),
        known.join(", ")
    )]
    UnknownParam {
        /// The flag's value, `NAME=VALUE`.
        given: String,
        /// The name.
        name: String,
        /// The known name closest to it, when one is close.
        suggestion: Option<String>,
        /// Every parameter the stack has.
        known: Vec<String>,
    },
    /// `--param` whose value is not a finite number.
    #[error("--param {given}: {value} is not a finite number")]
    ParamValue {
        /// The flag's value, `NAME=VALUE`.
        given: String,
        /// The parameter.
        name: String,
        /// Its value.
        value: String,
    },
    /// A setting out of range once merged (the speed, the timing, the scenario's values).
    #[error(transparent)]
    Settings(#[from] SettingsError),
}

/// The sim's settings: the defaults of `o.personality`, the vehicle file's `vehicle` and the
/// scenario file's `scenario` when given, the flags `o` on top (speed `default_speed`
/// unless given); checked as [`SimSettings::validate`] does.
///
/// # Errors
/// The first of: a flag's value that does not parse (the origin, then the faults), a
/// parameter that is unknown or not a number, a setting out of range.
pub fn merge(
    scenario: Option<Scenario>,
    vehicle: Option<VehicleParams>,
    o: &Overrides,
    default_speed: f64,
) -> Result<SimSettings, OverrideError> {
    let mut ap = AutopilotConfig::new(o.personality);
    ap.ready_after = o.ready_after.unwrap_or(ap.ready_after);
    ap.takeoff_delay = o.takeoff_delay.unwrap_or(ap.takeoff_delay);
    if let Some(v) = vehicle {
        ap.vehicle = v;
    }
    if let Some(text) = &o.origin {
        let x = list("origin", text, text, 3)?;
        ap.origin = (x[0], x[1], x[2]);
    }
    ap.scenario = faults(scenario.unwrap_or_default(), o)?;
    ap.params = params(o.personality, &o.params)?;
    let mut settings = SimSettings::new(ap);
    settings.speed = o.speed.unwrap_or(default_speed);
    settings.lockstep = !o.free_run;
    settings.validate()?;
    Ok(settings)
}

/// `scenario` with the flags' faults on top.
fn faults(mut sc: Scenario, o: &Overrides) -> Result<Scenario, OverrideError> {
    if let Some(w) = &o.wind {
        sc.wind = triple(list("wind", w, w, 3)?);
    }
    for g in &o.gusts {
        // The start is a time (sim or mission seconds), the rest numbers.
        let (start, rest) = g.split_once(',').unwrap_or((g.as_str(), ""));
        let x = list("gust", g, &format!("0,{rest}"), 5)?;
        let gust = |start| Gust {
            start,
            duration: x[1],
            velocity: [x[2], x[3], x[4]],
        };
        match when("gust", g, start)? {
            When::Sim(t) => sc.gusts.push(gust(t)),
            When::Mission(t) => sc.deferred.push(Deferred::Gust(gust(t))),
        }
    }
    if let Some(d) = &o.position_drift {
        sc.position_drift = triple(list("position-drift", d, d, 3)?);
    }
    if let Some(b) = &o.blackout {
        let (a, e) = b
            .split_once(',')
            .ok_or_else(|| OverrideError::BlackoutForm(b.clone()))?;
        match (when("blackout", b, a)?, when("blackout", b, e)?) {
            (When::Sim(a), When::Sim(e)) => sc.blackout = Some([a, e]),
            (When::Mission(a), When::Mission(e)) => sc.deferred.push(Deferred::Blackout([a, e])),
            _ => return Err(OverrideError::BlackoutClocks(b.clone())),
        }
    }
    for (flag, given, field, deferred) in [
        (
            "estimator-failure-at",
            &o.estimator_failure_at,
            &mut sc.estimator_failure_at,
            Deferred::EstimatorFailure as fn(f64) -> Deferred,
        ),
        (
            "low-battery-at",
            &o.low_battery_at,
            &mut sc.low_battery_at,
            Deferred::LowBattery,
        ),
        ("pilot-at", &o.pilot_at, &mut sc.pilot_at, Deferred::Pilot),
    ] {
        match given.as_deref().map(|x| when(flag, x, x)).transpose()? {
            Some(When::Sim(t)) => *field = Some(t),
            Some(When::Mission(t)) => sc.deferred.push(deferred(t)),
            None => {}
        }
    }
    sc.position_noise = o.position_noise.unwrap_or(sc.position_noise);
    sc.position_wander = o.position_wander.unwrap_or(sc.position_wander);
    sc.loss = o.loss.unwrap_or(sc.loss);
    sc.latency = o.latency.unwrap_or(sc.latency);
    sc.deny_arming = o.deny_arming.clone().or(sc.deny_arming);
    sc.seed = o.seed.unwrap_or(sc.seed);
    Ok(sc)
}

/// `--param NAME=VALUE`s: each a parameter the stack has, with a finite value.
fn params(p: Personality, given: &[String]) -> Result<Vec<(String, f32)>, OverrideError> {
    let known = default_params(p);
    given
        .iter()
        .map(|g| {
            let (name, value) = g
                .split_once('=')
                .ok_or_else(|| OverrideError::ParamForm(g.clone()))?;
            if !known.contains_key(name) {
                let names: Vec<&str> = known.keys().map(String::as_str).collect();
                return Err(OverrideError::UnknownParam {
                    given: g.clone(),
                    name: name.to_string(),
                    suggestion: crate::text::did_you_mean(name, &names).map(str::to_string),
                    known: names.iter().map(|n| n.to_string()).collect(),
                });
            }
            let x = value
                .parse::<f32>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| OverrideError::ParamValue {
                    given: g.clone(),
                    name: name.to_string(),
                    value: value.to_string(),
                })?;
            Ok((name.to_string(), x))
        })
        .collect()
}

/// `n` numbers of `text`, a part of `--flag given`.
fn list(flag: &'static str, given: &str, text: &str, n: usize) -> Result<Vec<f64>, OverrideError> {
    numbers(text, n).map_err(|source| value_error(flag, given, source))
}

/// The time `text`, a part of `--flag given`.
fn when(flag: &'static str, given: &str, text: &str) -> Result<When, OverrideError> {
    When::parse(text).map_err(|source| value_error(flag, given, source))
}

fn value_error(flag: &'static str, given: &str, source: FlagError) -> OverrideError {
    OverrideError::Value {
        flag,
        given: given.to_string(),
        source,
    }
}

/// Three numbers as a vector.
fn triple(x: Vec<f64>) -> [f64; 3] {
    [x[0], x[1], x[2]]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn px4() -> Overrides {
        Overrides::new(Personality::Px4)
    }

    fn merged(scenario: Option<Scenario>, o: &Overrides) -> SimSettings {
        merge(scenario, None, o, 1.0).unwrap_or_else(|e| panic!("{e}"))
    }

    fn error(o: &Overrides) -> String {
        merge(None, None, o, 1.0).unwrap_err().to_string()
    }

    #[test]
    fn a_flag_beats_the_scenario_and_the_scenario_beats_the_default() {
        let file = Scenario {
            loss: 0.1,
            latency: 0.2,
            wind: [1.0, 0.0, 0.0],
            seed: 7,
            pilot_at: Some(30.0),
            deny_arming: Some("from the file".into()),
            ..Scenario::default()
        };
        // No flag: the scenario's values; no scenario either: the defaults.
        assert_eq!(merged(Some(file.clone()), &px4()).autopilot.scenario, file);
        assert_eq!(merged(None, &px4()).autopilot.scenario, Scenario::default());
        // Flags: theirs, and the scenario's where none is given.
        let o = Overrides {
            loss: Some(0.3),
            wind: Some("0,2,0".into()),
            pilot_at: Some("12".into()),
            deny_arming: Some("from the flag".into()),
            ..px4()
        };
        let sc = merged(Some(file), &o).autopilot.scenario;
        assert_eq!(sc.loss, 0.3);
        assert_eq!(sc.wind, [0.0, 2.0, 0.0]);
        assert_eq!(sc.pilot_at, Some(12.0));
        assert_eq!(sc.deny_arming.as_deref(), Some("from the flag"));
        assert_eq!((sc.latency, sc.seed), (0.2, 7));
    }

    #[test]
    fn the_speed_and_the_stack_timing_are_the_flags_or_the_defaults() {
        let s = merge(None, None, &px4(), 5.0).unwrap();
        assert_eq!(s.speed, 5.0);
        let ardu = AutopilotConfig::new(Personality::ArduPilot);
        let s = merged(None, &Overrides::new(Personality::ArduPilot));
        assert_eq!(
            (s.autopilot.ready_after, s.autopilot.takeoff_delay),
            (ardu.ready_after, ardu.takeoff_delay)
        );
        let o = Overrides {
            speed: Some(2.0),
            ready_after: Some(3.0),
            takeoff_delay: Some(0.5),
            origin: Some("-33.9,151.2,10".into()),
            ..Overrides::new(Personality::ArduPilot)
        };
        let vehicle = VehicleParams {
            mass: 2.5,
            ..VehicleParams::default()
        };
        let s = merge(None, Some(vehicle.clone()), &o, 5.0).unwrap();
        assert_eq!(s.speed, 2.0);
        assert_eq!(
            (s.autopilot.ready_after, s.autopilot.takeoff_delay),
            (3.0, 0.5)
        );
        assert_eq!(s.autopilot.origin, (-33.9, 151.2, 10.0));
        assert_eq!(s.autopilot.vehicle, vehicle);
    }

    #[test]
    fn gusts_add_to_the_scenario_and_mission_times_wait_for_the_mission() {
        let file = Scenario {
            gusts: vec![Gust {
                start: 1.0,
                duration: 1.0,
                velocity: [1.0, 0.0, 0.0],
            }],
            blackout: Some([40.0, 41.0]),
            ..Scenario::default()
        };
        let o = Overrides {
            gusts: vec!["5,2,0,4,0".into(), "m+3,2,8,0,0".into()],
            blackout: Some("m+12,m+15".into()),
            low_battery_at: Some("m+20".into()),
            ..px4()
        };
        let sc = merged(Some(file.clone()), &o).autopilot.scenario;
        let at = |start, velocity| Gust {
            start,
            duration: 2.0,
            velocity,
        };
        assert_eq!(sc.gusts, vec![file.gusts[0], at(5.0, [0.0, 4.0, 0.0])]);
        assert_eq!(sc.blackout, Some([40.0, 41.0]));
        assert_eq!(
            sc.deferred,
            vec![
                Deferred::Gust(at(3.0, [8.0, 0.0, 0.0])),
                Deferred::Blackout([12.0, 15.0]),
                Deferred::LowBattery(20.0),
            ]
        );
    }

    #[test]
    fn an_unknown_parameter_gets_a_did_you_mean_and_a_bad_value_names_the_parameter() {
        let with = |p: &str| Overrides {
            params: vec![p.to_string()],
            ..px4()
        };
        let s = merged(None, &with("COM_OBL_RC_ACT=0"));
        assert_eq!(
            s.autopilot.params,
            vec![("COM_OBL_RC_ACT".to_string(), 0.0)]
        );
        let e = error(&with("COM_OBL_RC_AC=0"));
        assert!(
            e.starts_with("--param COM_OBL_RC_AC=0: unknown parameter COM_OBL_RC_AC; did you mean COM_OBL_RC_ACT? known: ")
                && e.contains("MIS_TAKEOFF_ALT"),
            "{e}"
        );
        // Nothing close: no guess, only the list.
        let e = error(&with("XYZZY=1"));
        assert!(
            e.starts_with("--param XYZZY=1: unknown parameter XYZZY; known: COM_"),
            "{e}"
        );
        // The other stack's parameter is unknown to this one.
        assert!(error(&with("GUID_TIMEOUT=3")).contains("unknown parameter GUID_TIMEOUT"));
        assert_eq!(
            error(&with("COM_OF_LOSS_T=soon")),
            "--param COM_OF_LOSS_T=soon: soon is not a finite number"
        );
        assert_eq!(
            error(&with("COM_OF_LOSS_T=inf")),
            "--param COM_OF_LOSS_T=inf: inf is not a finite number"
        );
        assert_eq!(
            error(&with("COM_OF_LOSS_T")),
            "--param COM_OF_LOSS_T: expected NAME=VALUE"
        );
    }

    #[test]
    fn a_bad_value_names_its_flag() {
        let e = error(&Overrides {
            wind: Some("1,2".into()),
            ..px4()
        });
        assert_eq!(
            e,
            "--wind 1,2: expected 3 finite numbers separated by commas"
        );
        let e = error(&Overrides {
            gusts: vec!["soon,2,0,4,0".into()],
            ..px4()
        });
        assert!(
            e.starts_with("--gust soon,2,0,4,0: \"soon\" is not a time"),
            "{e}"
        );
        let e = error(&Overrides {
            blackout: Some("12".into()),
            ..px4()
        });
        assert_eq!(e, "--blackout 12: expected START,END");
        let e = error(&Overrides {
            blackout: Some("12,m+15".into()),
            ..px4()
        });
        assert!(
            e.contains("both ends in sim seconds or both in mission seconds"),
            "{e}"
        );
        let e = error(&Overrides {
            pilot_at: Some("-1".into()),
            ..px4()
        });
        assert_eq!(e, "--pilot-at -1: \"-1\" must be a time >= 0 seconds");
        // Parsed but out of range: the scenario's check, and the sim's.
        let e = error(&Overrides {
            loss: Some(1.5),
            ..px4()
        });
        assert!(e.contains("loss (--loss) = 1.5 must be in 0..1"), "{e}");
        let e = error(&Overrides {
            speed: Some(0.0),
            ..px4()
        });
        assert!(e.starts_with("--speed must be in (0, 100]"), "{e}");
    }
}
