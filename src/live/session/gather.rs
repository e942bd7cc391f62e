//! Gathering control points live: admitted reference readings paired with the joint
//! readings by [`crate::pairing`] (only while the arm is still). The gatherer holds the
//! points; the session records them (a [`crate::live::persist::Write`]) after every new one.
//! Times are nanoseconds: stamps on the sources' clock, `now` on the receive clock.

use crate::error::Result;
use crate::ingest::Reject;
use crate::observation::ControlPoint;
use crate::pairing::{Outcome, Pairer, PairingConfig, PairingReport, ReferenceSample};
use crate::params::Joints;

/// What became of one reference reading.
#[derive(Debug, Clone, PartialEq)]
pub enum Settled {
    /// It became control point `index` (0-based).
    Added { stamp_ns: i64, index: usize },
    /// It was not paired; `reason` is the text for its reply or warning.
    Rejected { stamp_ns: i64, reason: String },
}

/// The control points and the pairer that makes them.
#[derive(Debug, Clone)]
pub struct Gatherer {
    pairer: Pairer,
    points: Vec<ControlPoint>,
    /// Newest joint stamp and its receive time (ns), for expiring references by the
    /// joints' clock.
    last_joint: Option<(i64, i64)>,
    /// With auto_capture off: the latest reference reading, waiting for a capture request.
    pub held: Option<ReferenceSample>,
    /// Bumped whenever `points` changes.
    generation: u64,
}

/// Grace (ns) for joint messages still in flight when references are expired.
const IN_FLIGHT_GRACE_NS: i64 = 20_000_000;

impl Gatherer {
    /// A gatherer resuming with `points`.
    pub fn new(cfg: PairingConfig, points: Vec<ControlPoint>) -> Result<Self> {
        Ok(Gatherer {
            pairer: Pairer::new(cfg)?,
            points,
            last_joint: None,
            held: None,
            generation: 0,
        })
    }

    /// The control points so far.
    pub fn points(&self) -> &[ControlPoint] {
        &self.points
    }

    /// Changes whenever the points change.
    pub fn generation(&self) -> u64 {
        self.generation
    }

    /// The pairer's counts.
    pub fn report(&self) -> &PairingReport {
        self.pairer.report()
    }

    /// An admitted joint reading, received at `now_ns`.
    pub fn push_joints(&mut self, stamp_ns: i64, q: Joints, now_ns: i64) {
        // Admitted readings are finite and never go back.
        let _ = self.pairer.push_joints(stamp_ns, q);
        self.last_joint = Some((stamp_ns, now_ns));
    }

    /// The joints' clock went back: the joint history and waiting references are dropped.
    pub fn restart_timeline(&mut self) {
        self.pairer.restart_timeline();
        self.last_joint = None;
        self.held = None;
    }

    /// An admitted reference reading, to be paired (a non-finite one is refused).
    pub fn push_reference(&mut self, r: ReferenceSample) -> std::result::Result<(), Reject> {
        self.pairer.push_reference(r)
    }

    /// Settles references whose window has passed on the joints' clock (the newest joint
    /// stamp advanced by the receive time since it came), so a point is judged even when
    /// the joint stream stops.
    pub fn expire(&mut self, now_ns: i64) {
        if let Some((stamp, at)) = self.last_joint {
            let joints_now = stamp.saturating_add(now_ns.saturating_sub(at).max(0));
            self.pairer
                .expire(joints_now.saturating_sub(IN_FLIGHT_GRACE_NS));
        }
    }

    /// Collects the pairer's verdicts; paired readings join the points.
    pub fn poll(&mut self) -> Vec<Settled> {
        let mut out = Vec::new();
        while let Some(o) = self.pairer.poll() {
            match o {
                Outcome::Paired(p) => {
                    self.points.push(p.point);
                    self.generation += 1;
                    out.push(Settled::Added {
                        stamp_ns: p.stamp_ns,
                        index: self.points.len() - 1,
                    });
                }
                Outcome::Rejected {
                    reference,
                    reason,
                    speed,
                } => out.push(Settled::Rejected {
                    stamp_ns: reference.stamp_ns,
                    reason: if speed > 0.0 {
                        format!("{reason} (joint speed {speed:.4} rad/s)")
                    } else {
                        reason.to_string()
                    },
                }),
            }
        }
        out
    }

    /// Drops the gathered points (after their recording was set aside); returns how many.
    pub fn clear(&mut self) -> usize {
        let n = self.points.len();
        self.points.clear();
        self.held = None;
        self.generation += 1;
        n
    }
}
