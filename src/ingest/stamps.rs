//! The stamp rules of one input: see [`StampGuard`].

use super::{Reject, Rejection, CLOCK_RESET_AFTER};
use crate::ros::msgs::Time;

/// The stamp rules of one input topic: not zero, not ahead of the receive clock by more
/// than a lead, not before the previous accepted stamp, except that a sustained jump back
/// ([`CLOCK_RESET_AFTER`] ordered stamps) is a clock reset.
#[derive(Debug, Clone, Default)]
pub struct StampGuard {
    last: Option<Time>,
    /// Stamps behind `last` seen in a row, and the newest of them.
    behind: Option<(u32, Time)>,
    /// Clock resets accepted so far.
    pub resets: u64,
}

impl StampGuard {
    /// Forgets the accepted timeline (the source's clock is known to have been reset): the
    /// next stamp starts a new one.
    pub fn restart(&mut self) {
        self.last = None;
        self.behind = None;
    }

    /// Checks `stamp` received at `now` (None: no future check) with `max_lead` (s).
    pub fn check(
        &mut self,
        stamp: Time,
        now: Option<Time>,
        max_lead: f64,
    ) -> std::result::Result<(), Rejection> {
        if stamp == Time::default() {
            return Err(Rejection::new(Reject::ZeroStamp, "stamp is zero".into()));
        }
        if let Some(now) = now {
            let lead = (stamp.to_nanos() as f64 - now.to_nanos() as f64) * 1e-9;
            if lead > max_lead {
                return Err(Rejection::new(
                    Reject::FutureStamp,
                    format!(
                        "stamp {}.{:09} is {lead:.3} s ahead of the receive clock (at most {max_lead} s allowed)",
                        stamp.sec, stamp.nanosec
                    ),
                ));
            }
        }
        if let Some(prev) = self.last {
            if stamp < prev {
                let run = match self.behind {
                    Some((n, newest)) if stamp >= newest => n + 1,
                    _ => 1,
                };
                if run >= CLOCK_RESET_AFTER {
                    log::warn!(
                        "stamps went back from {}.{:09} to {}.{:09} and stayed there: clock reset, following the new timeline",
                        prev.sec, prev.nanosec, stamp.sec, stamp.nanosec
                    );
                    self.behind = None;
                    self.resets += 1;
                    self.last = Some(stamp);
                    return Ok(());
                }
                self.behind = Some((run, stamp));
                return Err(Rejection::new(
                    Reject::BackwardStamp,
                    format!(
                        "stamp {}.{:09} is before the previous {}.{:09}",
                        stamp.sec, stamp.nanosec, prev.sec, prev.nanosec
                    ),
                ));
            }
        }
        self.behind = None;
        self.last = Some(stamp);
        Ok(())
    }
}
