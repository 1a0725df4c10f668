//! A flight with its log: the log is created (and checked) before anything flies, the flight
//! records into it, and it is closed and said where it is after. A flight that never
//! reached an autopilot leaves no log.

use super::{say, FlySettings};
use crate::flightlog::{FlightLog, LogError, LogHeader, LogSettings};

/// Runs `flight` with the log `log` open (`None`: no log), passing it the settings with the
/// log's recorder in; `connected` says from the flight's result whether an autopilot was
/// reached, else the log is removed.
///
/// # Errors
/// The log cannot be created: nothing has flown.
pub async fn with_log<T, F, Fut>(
    log: Option<(LogSettings, LogHeader)>,
    s: FlySettings,
    connected: impl Fn(&T) -> bool,
    flight: F,
) -> Result<T, LogError>
where
    F: FnOnce(FlySettings) -> Fut,
    Fut: std::future::Future<Output = T>,
{
    with_logs(log, vec![s], connected, |mut each| {
        flight(each.pop().expect("one flight's settings"))
    })
    .await
}

/// [`with_log`] for the flights of a fleet flown together, into one log (its header names
/// the vehicles, [`LogHeader::vehicles`]): vehicle `v`'s settings get the log's recorder for
/// `v`; `connected` says whether any vehicle reached its autopilot.
///
/// # Errors
/// The log cannot be created: nothing has flown.
pub async fn with_logs<T, F, Fut>(
    log: Option<(LogSettings, LogHeader)>,
    mut each: Vec<FlySettings>,
    connected: impl Fn(&T) -> bool,
    flight: F,
) -> Result<T, LogError>
where
    F: FnOnce(Vec<FlySettings>) -> Fut,
    Fut: std::future::Future<Output = T>,
{
    let Some((ls, header)) = log else {
        return Ok(flight(each).await);
    };
    let quiet = each.iter().all(|s| s.quiet);
    let log = FlightLog::create(&ls, &header).await?;
    for (v, s) in each.iter_mut().enumerate() {
        s.log = log.recorder().for_vehicle(v);
    }
    if !quiet {
        say(format_args!("log: writing {}\n", log.path().display()));
        if let (Some(port), Some(a)) = (log.live_port(), ls.live) {
            say(format_args!(
                "live: Foxglove WebSocket on ws://{}:{port} (Foxglove: Open connection, Foxglove WebSocket)\n",
                a.ip()
            ));
        }
    }
    let out = flight(each).await;
    let stats = log.finish().await;
    if connected(&out) {
        say(format_args!("{stats}\n"));
    } else if std::fs::remove_file(&stats.path).is_ok() && !quiet {
        say(format_args!(
            "log: no autopilot was reached, so {} was removed\n",
            stats.path.display()
        ));
    }
    Ok(out)
}
