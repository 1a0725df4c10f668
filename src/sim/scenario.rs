//! Disturbances and faults: wind and gusts, estimate noise and drift, a lossy, late or dead
//! link, an estimator failure, a low battery and a pilot who takes over — from flags or a
//! TOML file (`sitl/*.toml`, documented in `sitl/README.md`). Times are sim seconds since
//! boot, or on the flags of `handover demo` mission seconds, `m+T`: `T` seconds after the
//! companion's plan starts (the demo's flight tells the sim when that is). Everything random
//! draws from one generator seeded by `seed`, so a scenario replays exactly.

use super::FileError;
use crate::coord::Ned;
use serde::Deserialize;
use std::path::Path;

/// A scenario value out of range. Each message names the file's key and the flag that sets
/// it (`loss (--loss) = 2 must be in 0..1 (a fraction)`).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ScenarioError {
    /// A number outside `0..max`.
    #[error("{} = {value} must be in 0..{max} {unit}", key(name))]
    OutOfRange {
        /// The file's key.
        name: &'static str,
        /// The value given.
        value: f64,
        /// The largest allowed.
        max: f64,
        /// Its unit, as said.
        unit: &'static str,
    },
    /// A ground drift whose move or time is out of range.
    #[error(
        "ground_drift = [{down}, {seconds}] must be a move of at most 100 m (NED down, negative is up) over 0..3600 seconds"
    )]
    GroundDrift {
        /// The move given, m.
        down: f64,
        /// Over how long, s.
        seconds: f64,
    },
    /// A velocity not finite or over 100 m/s on an axis.
    #[error(
        "{} = {value:?} must be finite and at most 100 m/s on each axis",
        key(name)
    )]
    Speed {
        /// The file's key.
        name: &'static str,
        /// The value given, NED m/s.
        value: [f64; 3],
    },
    /// A time not finite or negative.
    #[error("{} = {value} must be a sim time >= 0 seconds", key(name))]
    Time {
        /// The file's key.
        name: &'static str,
        /// The value given, s.
        value: f64,
    },
    /// A blackout that ends before it starts.
    #[error("{} = [{start}, {end}] must end after it starts", key("blackout"))]
    BlackoutOrder {
        /// Its start, s.
        start: f64,
        /// Its end, s.
        end: f64,
    },
    /// A gust whose duration is not positive.
    #[error("a gust (--gust) at {start} s has duration {duration}; it must be positive")]
    GustDuration {
        /// Its start, s.
        start: f64,
        /// Its duration, s.
        duration: f64,
    },
}

/// A file's key and the flag that sets it: `position_noise (--position-noise)`.
fn key(name: &str) -> String {
    format!("{name} (--{})", name.replace('_', "-"))
}

/// A flag's value that is not what it should be (the caller names the flag).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum FlagError {
    /// Not a time at all.
    #[error("\"{0}\" is not a time: write sim seconds (12.5) or mission seconds (m+3.0)")]
    NotATime(String),
    /// A negative or non-finite time.
    #[error("\"{0}\" must be a time >= 0 seconds")]
    NegativeTime(String),
    /// One of a list is not a number.
    #[error("\"{0}\" is not a number")]
    NotANumber(String),
    /// Not as many finite numbers as expected.
    #[error("expected {0} finite numbers separated by commas")]
    Count(usize),
}

/// A gust: extra wind for a while.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Gust {
    /// Start, s.
    pub start: f64,
    /// Duration, s.
    pub duration: f64,
    /// Wind added, NED m/s.
    pub velocity: [f64; 3],
}

/// Everything that can go wrong.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct Scenario {
    /// Seed of the random generator. Default 0.
    pub seed: u64,
    /// Steady wind, NED m/s.
    pub wind: [f64; 3],
    /// Gusts.
    pub gusts: Vec<Gust>,
    /// Standard deviation of the position estimate's noise, m.
    pub position_noise: f64,
    /// Drift of the position estimate, NED m/s (it grows from boot).
    pub position_drift: [f64; 3],
    /// Wander of the position estimate: on each axis a random walk pulled back to the truth
    /// (Ornstein–Uhlenbeck, time constant [`WANDER_TIME`]) whose standard deviation is this,
    /// m. PX4 SIH's estimate wanders 0.3–0.7 m from the truth; `position_wander = 0.3` gives
    /// about 0.5 m of 3-D error, as SIH does. Default 0.
    pub position_wander: f64,
    /// The local estimate's drift on the ground, `[down, seconds]`, as PX4 SIH's at start-up:
    /// from boot, while the vehicle has not yet flown, the local position's `z` moves `down`
    /// metres (NED: negative is up) at an even rate over `seconds` (0: at once), then stays;
    /// once airborne it settles back to the truth (time constant [`GROUND_DRIFT_SETTLE`]).
    /// The altitude AMSL and above home (GLOBAL_POSITION_INT, HOME_POSITION, PX4's take-off
    /// target) do not drift. Real PX4 SIH: `[-0.5, 12.0]`. Default: none.
    pub ground_drift: Option<[f64; 2]>,
    /// Fraction of frames lost, each direction, 0..1.
    pub loss: f64,
    /// Added one-way latency, s.
    pub latency: f64,
    /// A window `[start, end)` in which no frame gets through either way.
    pub blackout: Option<[f64; 2]>,
    /// The estimator fails (no valid position) from this time on.
    pub estimator_failure_at: Option<f64>,
    /// The battery drops to 15% at this time.
    pub low_battery_at: Option<f64>,
    /// A pilot switches the vehicle out of offboard/guided at this time.
    pub pilot_at: Option<f64>,
    /// Arming is refused with this reason (a failing pre-arm check).
    pub deny_arming: Option<String>,
    /// Faults given in mission time, waiting for the mission's start (flags only).
    #[serde(skip)]
    pub deferred: Vec<Deferred>,
}

/// A time as a flag writes it: sim seconds since boot (`12.5`) or mission seconds (`m+3.0`,
/// after the companion's plan starts).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum When {
    /// Sim seconds since boot.
    Sim(f64),
    /// Mission seconds.
    Mission(f64),
}

impl When {
    /// Parses `12.5` or `m+3.0`.
    ///
    /// # Errors
    /// Not a number, or a negative or non-finite one.
    pub fn parse(text: &str) -> Result<When, FlagError> {
        let t = text.trim();
        let (mission, num) = match t.strip_prefix("m+") {
            Some(rest) => (true, rest),
            None => (false, t),
        };
        let x: f64 = num
            .trim()
            .parse()
            .map_err(|_| FlagError::NotATime(t.to_string()))?;
        if !(x.is_finite() && x >= 0.0) {
            return Err(FlagError::NegativeTime(t.to_string()));
        }
        Ok(if mission {
            When::Mission(x)
        } else {
            When::Sim(x)
        })
    }
}

/// When the mission started, in sim seconds: set once by the demo's flight, read by the sim
/// to place the faults given in mission time. Equal when shared.
#[derive(Clone, Debug, Default)]
pub struct MissionStart(pub std::sync::Arc<std::sync::OnceLock<f64>>);

impl PartialEq for MissionStart {
    fn eq(&self, other: &Self) -> bool {
        std::sync::Arc::ptr_eq(&self.0, &other.0)
    }
}

/// A fault given in mission time: its times are mission seconds until [`Scenario::resolve`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Deferred {
    /// A gust.
    Gust(Gust),
    /// A blackout `[start, end)`.
    Blackout([f64; 2]),
    /// An estimator failure.
    EstimatorFailure(f64),
    /// A low battery.
    LowBattery(f64),
    /// A pilot taking over.
    Pilot(f64),
}

/// The time constant of the ground drift's settling once airborne, s: PX4 SIH's local
/// estimate agrees with its AMSL altitude again by the end of its take-off.
pub const GROUND_DRIFT_SETTLE: f64 = 0.5;

/// The time constant of the estimate's wander, s: slow, as an estimator's bias is.
pub const WANDER_TIME: f64 = 5.0;

impl Scenario {
    /// Reads a scenario file.
    ///
    /// # Errors
    /// The file cannot be read, or is not a valid scenario (the message names the line).
    pub fn read(path: &Path) -> Result<Self, FileError> {
        let s: Scenario = super::file::read_toml(path)?;
        s.validate().map_err(|source| FileError::Scenario {
            path: path.to_path_buf(),
            source,
        })?;
        Ok(s)
    }

    /// Checks ranges.
    ///
    /// # Errors
    /// The first field out of range.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        if !self.deferred.is_empty() {
            // Mission times are checked as the sim times they would be at a start of 0.
            let mut at_zero = self.clone();
            at_zero.resolve(0.0);
            return at_zero.validate();
        }
        let within = |name: &'static str, value: f64, max: f64, unit: &'static str| {
            if value.is_finite() && (0.0..=max).contains(&value) {
                Ok(())
            } else {
                Err(ScenarioError::OutOfRange {
                    name,
                    value,
                    max,
                    unit,
                })
            }
        };
        within("loss", self.loss, 1.0, "(a fraction)")?;
        within("latency", self.latency, 10.0, "seconds")?;
        within("position_noise", self.position_noise, 100.0, "metres")?;
        within("position_wander", self.position_wander, 100.0, "metres")?;
        if let Some([down, seconds]) = self.ground_drift {
            let fine = down.is_finite()
                && down.abs() <= 100.0
                && seconds.is_finite()
                && (0.0..=3600.0).contains(&seconds);
            if !fine {
                return Err(ScenarioError::GroundDrift { down, seconds });
            }
        }
        // Speeds of wind and drift: finite and below what any multirotor flies in.
        let speeds = |name: &'static str, value: &[f64; 3]| {
            if value.iter().all(|x| x.is_finite() && x.abs() <= 100.0) {
                Ok(())
            } else {
                Err(ScenarioError::Speed {
                    name,
                    value: *value,
                })
            }
        };
        speeds("wind", &self.wind)?;
        speeds("position_drift", &self.position_drift)?;
        let time = |name: &'static str, value: f64| {
            if value.is_finite() && value >= 0.0 {
                Ok(())
            } else {
                Err(ScenarioError::Time { name, value })
            }
        };
        if let Some([start, end]) = self.blackout {
            time("blackout", start)?;
            time("blackout", end)?;
            if end <= start {
                return Err(ScenarioError::BlackoutOrder { start, end });
            }
        }
        for (name, t) in [
            ("estimator_failure_at", self.estimator_failure_at),
            ("low_battery_at", self.low_battery_at),
            ("pilot_at", self.pilot_at),
        ] {
            if let Some(t) = t {
                time(name, t)?;
            }
        }
        for g in &self.gusts {
            time("gust", g.start)?;
            if !(g.duration.is_finite() && g.duration > 0.0) {
                return Err(ScenarioError::GustDuration {
                    start: g.start,
                    duration: g.duration,
                });
            }
            speeds("gust", &g.velocity)?;
        }
        Ok(())
    }

    /// The faults given in mission time, placed now that the mission started at sim time
    /// `t0`.
    pub fn resolve(&mut self, t0: f64) {
        for d in std::mem::take(&mut self.deferred) {
            match d {
                Deferred::Gust(g) => self.gusts.push(Gust {
                    start: g.start + t0,
                    ..g
                }),
                Deferred::Blackout([a, b]) => self.blackout = Some([a + t0, b + t0]),
                Deferred::EstimatorFailure(t) => self.estimator_failure_at = Some(t + t0),
                Deferred::LowBattery(t) => self.low_battery_at = Some(t + t0),
                Deferred::Pilot(t) => self.pilot_at = Some(t + t0),
            }
        }
    }

    /// The wind at sim time `t`: steady plus every gust in progress.
    pub fn wind_at(&self, t: f64) -> Ned {
        let mut w = self.wind;
        for g in &self.gusts {
            if t >= g.start && t < g.start + g.duration {
                for (wj, gj) in w.iter_mut().zip(g.velocity) {
                    *wj += gj;
                }
            }
        }
        Ned {
            north: w[0],
            east: w[1],
            down: w[2],
        }
    }

    /// Whether the link is dead at `t`.
    pub fn blacked_out(&self, t: f64) -> bool {
        self.blackout.is_some_and(|[a, b]| t >= a && t < b)
    }
}

/// `n` comma-separated numbers, as the flags write them (`0,4,0`).
///
/// # Errors
/// Not numbers, or not `n` of them.
pub fn numbers(text: &str, n: usize) -> Result<Vec<f64>, FlagError> {
    let v: Vec<f64> = text
        .split(',')
        .map(|x| {
            x.trim()
                .parse::<f64>()
                .map_err(|_| FlagError::NotANumber(x.trim().to_string()))
        })
        .collect::<Result<_, _>>()?;
    if v.len() != n || v.iter().any(|x| !x.is_finite()) {
        return Err(FlagError::Count(n));
    }
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gusts_add_to_the_steady_wind_while_they_last() {
        let s = Scenario {
            wind: [1.0, 0.0, 0.0],
            gusts: vec![Gust {
                start: 2.0,
                duration: 1.5,
                velocity: [0.0, 4.0, 0.0],
            }],
            ..Scenario::default()
        };
        assert_eq!(
            s.wind_at(1.9),
            Ned {
                north: 1.0,
                east: 0.0,
                down: 0.0
            }
        );
        assert_eq!(
            s.wind_at(2.0),
            Ned {
                north: 1.0,
                east: 4.0,
                down: 0.0
            }
        );
        assert_eq!(
            s.wind_at(3.5),
            Ned {
                north: 1.0,
                east: 0.0,
                down: 0.0
            }
        );
    }

    #[test]
    fn scenario_files_are_checked() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s.toml");
        std::fs::write(&p, "loss = 0.1\nblackout = [10.0, 12.0]\n[[gusts]]\nstart = 8.0\nduration = 1.5\nvelocity = [0.0, 4.0, 0.0]\n").unwrap();
        let s = Scenario::read(&p).unwrap();
        assert!(s.blacked_out(11.0) && !s.blacked_out(12.0));
        std::fs::write(&p, "los = 0.1\n").unwrap();
        let e = Scenario::read(&p).unwrap_err().to_string();
        assert!(
            e.contains("s.toml:1:1") && e.contains("unknown field `los`"),
            "{e}"
        );
        std::fs::write(&p, "ground_drift = [-0.5, -1.0]\n").unwrap();
        let e = Scenario::read(&p).unwrap_err().to_string();
        assert!(
            e.contains("ground_drift = [-0.5, -1] must be a move of at most 100 m"),
            "{e}"
        );
        std::fs::write(&p, "ground_drift = [-0.5]\n").unwrap();
        let e = Scenario::read(&p).unwrap_err().to_string();
        assert!(e.contains("s.toml:1:"), "{e}");
        std::fs::write(&p, "loss = 2.0\n").unwrap();
        assert!(Scenario::read(&p)
            .unwrap_err()
            .to_string()
            .contains("loss (--loss) = 2 must be in 0..1"));
    }
}
