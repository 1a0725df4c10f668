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
    with_logs(
        vec![(log, s)],
        |out, _| connected(out),
        |mut each| flight(each.pop().expect("one flight's settings")),
    )
    .await
}

/// [`with_log`] for several flights flown together (a fleet): each vehicle's log (`None`: no
/// log) and settings, every log created before anything flies, `connected(out, v)` saying
/// whether vehicle `v` reached its autopilot.
///
/// # Errors
/// A log cannot be created: nothing has flown (the logs created already are removed).
pub async fn with_logs<T, F, Fut>(
    each: Vec<(Option<(LogSettings, LogHeader)>, FlySettings)>,
    connected: impl Fn(&T, usize) -> bool,
    flight: F,
) -> Result<T, LogError>
where
    F: FnOnce(Vec<FlySettings>) -> Fut,
    Fut: std::future::Future<Output = T>,
{
    let mut logs: Vec<Option<FlightLog>> = Vec::new();
    let mut settings = Vec::new();
    for (log, mut s) in each {
        let quiet = s.quiet;
        let opened = match log {
            None => None,
            Some((ls, header)) => match FlightLog::create(&ls, &header).await {
                Ok(l) => Some((l, ls.live)),
                Err(e) => {
                    for l in logs.into_iter().flatten() {
                        let stats = l.finish().await;
                        let _ = std::fs::remove_file(&stats.path);
                    }
                    return Err(e);
                }
            },
        };
        if let Some((log, live)) = &opened {
            s.log = log.recorder();
            if !quiet {
                say(format_args!("log: writing {}\n", log.path().display()));
                if let (Some(port), Some(a)) = (log.live_port(), live) {
                    say(format_args!(
                        "live: Foxglove WebSocket on ws://{}:{port} (Foxglove: Open connection, Foxglove WebSocket)\n",
                        a.ip()
                    ));
                }
            }
        }
        logs.push(opened.map(|(l, _)| l));
        settings.push(s);
    }
    let quiet: Vec<bool> = settings.iter().map(|s| s.quiet).collect();
    let out = flight(settings).await;
    for (v, log) in logs.into_iter().enumerate() {
        let Some(log) = log else { continue };
        let stats = log.finish().await;
        if connected(&out, v) {
            say(format_args!("{stats}\n"));
        } else if std::fs::remove_file(&stats.path).is_ok() && !quiet[v] {
            say(format_args!(
                "log: no autopilot was reached, so {} was removed\n",
                stats.path.display()
            ));
        }
    }
    Ok(out)
}
