//! Accounting for the node's health report: message rate, lag (receive time minus stamp),
//! rejected messages by reason, and throttled warnings. Times are seconds (f64, any epoch
//! the caller uses consistently). Also builds the `diagnostic_msgs/DiagnosticStatus`.

use crate::ingest::Reject;
use crate::ros::msgs::{DiagnosticStatus, KeyValue};

/// Lets one warning through per `period` (s) for each key, counting the ones held back.
#[derive(Debug, Clone)]
pub struct Throttle {
    period: f64,
    last: Vec<(String, f64, u64)>,
}

impl Throttle {
    /// At most one message per key every `period` seconds.
    pub fn new(period: f64) -> Self {
        Throttle {
            period,
            last: Vec::new(),
        }
    }

    /// Changes the period; warnings already held back stay counted.
    pub fn set_period(&mut self, period: f64) {
        self.period = period;
    }

    /// `Some(n)` if a warning for `key` may be logged now (`n` = how many were held back
    /// since the last one), `None` if it must be held back.
    pub fn allow(&mut self, key: &str, now: f64) -> Option<u64> {
        match self.last.iter_mut().find(|(k, _, _)| k == key) {
            Some((_, t, held)) => {
                if now - *t >= self.period {
                    *t = now;
                    let n = *held;
                    *held = 0;
                    Some(n)
                } else {
                    *held += 1;
                    None
                }
            }
            None => {
                self.last.push((key.to_string(), now, 0));
                Some(0)
            }
        }
    }
}

/// Counts for one input topic: accepted and rejected messages, rate and lag over the
/// current reporting window and over the node's life.
#[derive(Debug, Clone, Default)]
pub struct InputStats {
    /// Accepted messages since start.
    pub accepted: u64,
    /// Rejected messages since start, by [`Reject::index`].
    pub rejected: [u64; Reject::ALL.len()],
    window_start: Option<f64>,
    window_count: u64,
    window_lag_sum: f64,
    window_lag_max: f64,
    /// Last completed window: (rate Hz, mean lag s, max lag s).
    last_window: Option<(f64, f64, f64)>,
    /// Receive time of the newest accepted message (s).
    pub last_accepted_at: Option<f64>,
}

impl InputStats {
    /// Records an accepted message received at `now` with stamp `stamp` (both s).
    pub fn accept(&mut self, now: f64, stamp: f64) {
        self.accepted += 1;
        self.last_accepted_at = Some(now);
        if self.window_start.is_none() {
            self.window_start = Some(now);
        }
        self.window_count += 1;
        let lag = now - stamp;
        self.window_lag_sum += lag;
        if self.window_count == 1 || lag > self.window_lag_max {
            self.window_lag_max = lag;
        }
    }

    /// Records a rejected message.
    pub fn reject(&mut self, reason: Reject) {
        self.rejected[reason.index()] += 1;
    }

    /// Seconds since the newest accepted message at `now` (None if none yet).
    pub fn age(&self, now: f64) -> Option<f64> {
        self.last_accepted_at.map(|t| (now - t).max(0.0))
    }

    /// Total rejected.
    pub fn rejected_total(&self) -> u64 {
        self.rejected.iter().sum()
    }

    /// Closes the reporting window at `now`: returns (rate Hz, mean lag s, max lag s) of the
    /// messages since the previous call (rate 0 and no lag if none came).
    pub fn roll(&mut self, now: f64) -> (f64, Option<(f64, f64)>) {
        let start = self.window_start.unwrap_or(now);
        let span = now - start;
        let n = self.window_count;
        let out = if n == 0 {
            (0.0, None)
        } else {
            let rate = if span > 0.0 { n as f64 / span } else { 0.0 };
            (
                rate,
                Some((self.window_lag_sum / n as f64, self.window_lag_max)),
            )
        };
        self.last_window = out.1.map(|(m, x)| (out.0, m, x));
        self.window_start = Some(now);
        self.window_count = 0;
        self.window_lag_sum = 0.0;
        self.window_lag_max = 0.0;
        out
    }

    /// Key/value pairs for a diagnostic status, each key prefixed with `prefix`.
    pub fn key_values(&self, prefix: &str, rate: f64, lag: Option<(f64, f64)>) -> Vec<KeyValue> {
        let mut v = vec![
            kv(format!("{prefix}rate_hz"), format!("{rate:.1}")),
            kv(format!("{prefix}accepted"), self.accepted.to_string()),
            kv(
                format!("{prefix}rejected"),
                self.rejected_total().to_string(),
            ),
        ];
        match lag {
            Some((mean, max)) => {
                v.push(kv(format!("{prefix}lag_mean_s"), format!("{mean:.6}")));
                v.push(kv(format!("{prefix}lag_max_s"), format!("{max:.6}")));
            }
            None => {
                v.push(kv(format!("{prefix}lag_mean_s"), "n/a"));
                v.push(kv(format!("{prefix}lag_max_s"), "n/a"));
            }
        }
        for r in Reject::ALL {
            v.push(kv(
                format!("{prefix}rejected_{}", r.key()),
                self.rejected[r.index()].to_string(),
            ));
        }
        v
    }
}

/// A diagnostic key/value pair.
pub fn kv(key: impl Into<String>, value: impl Into<String>) -> KeyValue {
    KeyValue {
        key: key.into(),
        value: value.into(),
    }
}

/// Diagnostic level constants (diagnostic_msgs/DiagnosticStatus).
pub mod level {
    pub const OK: u8 = 0;
    pub const WARN: u8 = 1;
    pub const ERROR: u8 = 2;
    pub const STALE: u8 = 3;
}

/// The level and message for the joint input: STALE when nothing came in the window,
/// WARN when anything was rejected in it, else OK.
pub fn input_level(rate: f64, rejected_in_window: u64) -> (u8, String) {
    if rate == 0.0 {
        (level::STALE, "no joint states received".into())
    } else if rejected_in_window > 0 {
        (
            level::WARN,
            format!("{rejected_in_window} joint states rejected"),
        )
    } else {
        (level::OK, "receiving joint states".into())
    }
}

/// The level and message for an input topic (`what`: e.g. "joint states") given the
/// window's rate, the rejections in it and the age of the newest accepted message (s):
/// STALE when nothing ever came or nothing for longer than `stale_after` (s), with the
/// age; WARN when something was rejected in the window; OK otherwise. Data coming back
/// returns the status to OK at the next report.
pub fn input_status(
    what: &str,
    rate: f64,
    rejected_in_window: u64,
    age: Option<f64>,
    stale_after: f64,
) -> (u8, String) {
    match age {
        None => (level::STALE, format!("no {what} received yet")),
        Some(a) if a > stale_after => (
            level::STALE,
            format!("no {what} for {a:.1} s (stale after {stale_after} s)"),
        ),
        Some(_) if rejected_in_window > 0 => {
            (level::WARN, format!("{rejected_in_window} {what} rejected"))
        }
        Some(_) => (level::OK, format!("receiving {what} ({rate:.1} Hz)")),
    }
}

/// A DiagnosticStatus.
pub fn status(
    level: u8,
    name: &str,
    message: String,
    hardware_id: &str,
    values: Vec<KeyValue>,
) -> DiagnosticStatus {
    DiagnosticStatus {
        level,
        name: name.to_string(),
        message,
        hardware_id: hardware_id.to_string(),
        values,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn throttle_counts_held_back_warnings() {
        let mut t = Throttle::new(1.0);
        assert_eq!(t.allow("a", 0.0), Some(0));
        assert_eq!(t.allow("a", 0.5), None);
        assert_eq!(t.allow("b", 0.5), Some(0));
        assert_eq!(t.allow("a", 0.9), None);
        assert_eq!(t.allow("a", 1.0), Some(2));
        assert_eq!(t.allow("a", 1.1), None);
    }

    #[test]
    fn stale_and_recovered() {
        assert_eq!(input_status("x", 0.0, 0, None, 2.0).0, level::STALE);
        let (l, m) = input_status("joint states", 0.0, 0, Some(3.5), 2.0);
        assert_eq!(l, level::STALE);
        assert!(m.contains("3.5 s"), "{m}");
        assert_eq!(input_status("x", 0.0, 0, Some(1.0), 2.0).0, level::OK);
        assert_eq!(input_status("x", 10.0, 2, Some(0.0), 2.0).0, level::WARN);
        let mut s = InputStats::default();
        assert_eq!(s.age(5.0), None);
        s.accept(5.0, 4.9);
        assert_eq!(s.age(7.5), Some(2.5));
    }

    #[test]
    fn rate_and_lag_over_a_window() {
        let mut s = InputStats::default();
        s.roll(10.0);
        for i in 0..100 {
            let t = 10.0 + i as f64 * 0.01;
            s.accept(t + 0.002, t);
        }
        s.reject(Reject::NonFinite);
        s.reject(Reject::NonFinite);
        let (rate, lag) = s.roll(11.0);
        assert!((rate - 100.0).abs() < 1e-9, "{rate}");
        let (mean, max) = lag.unwrap();
        assert!((mean - 0.002).abs() < 1e-9 && (max - 0.002).abs() < 1e-9);
        assert_eq!(s.rejected_total(), 2);
        assert_eq!(s.rejected[Reject::NonFinite.index()], 2);
        let (rate, lag) = s.roll(12.0);
        assert_eq!((rate, lag), (0.0, None));
        let kv = s.key_values("joint_states.", rate, lag);
        assert!(kv
            .iter()
            .any(|k| k.key == "joint_states.rejected_non_finite" && k.value == "2"));
    }
}
