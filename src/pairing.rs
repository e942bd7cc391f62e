//! Pairing: a reference point (a laser tracker's reading of the probe tip) becomes a
//! [`ControlPoint`] with the joint readings interpolated at its stamp, but only if the arm
//! was still around that stamp. Readings that cannot be paired are counted by reason,
//! never silently dropped.
//!
//! Streaming and DDS-free: the same [`Pairer`] serves a recorded bag (feed the messages in
//! log-time order, then [`Pairer::finish`]) and a live node (feed samples as they arrive;
//! call [`Pairer::expire`] with the current time to settle references whose joint data
//! will not come). Times are nanoseconds on the stamps' clock; angles rad; lengths m.
//!
//! A reference at stamp `t` is judged on the joint samples in `[t - window, t + window]`:
//! - there must be a sample at or before `t` and one at or after `t` in that interval
//!   (else [`Rejection::NoJointData`]);
//! - the arm's speed there, per joint `(max - min) / (t_last - t_first)` over those
//!   samples (angles unwrapped), must not exceed `speed_limit` on any joint (else
//!   [`Rejection::ArmMoving`]). This is conservative: any motion in the window counts.
//!   Encoder noise adds about `noise_range / (2 window)`; keep the limit well above that.
//!
//! The joints of the control point are linearly interpolated at `t` between the two
//! samples that bracket it (angles unwrapped across ±pi).

use crate::error::{Error, Result};
use crate::observation::ControlPoint;
use crate::params::{Joints, JOINT_NAMES, N_JOINTS};
use crate::ros::msgs::{JointState, PointStamped};
use nalgebra::Vector3;
use std::collections::VecDeque;
use std::f64::consts::PI;
use std::fmt;

/// Pairing parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct PairingConfig {
    /// Half-width of the interval around a reference stamp whose joint samples judge it (s).
    pub window: f64,
    /// Largest joint speed at which the arm still counts as still (rad/s).
    pub speed_limit: f64,
    /// How much joint history to keep behind the newest sample (s). References older than
    /// that are rejected as [`Rejection::Expired`].
    pub history: f64,
    /// Hard cap on buffered joint samples (memory bound for a live node).
    pub max_samples: usize,
    /// The frame references must be in (`None`: any frame).
    pub frame: Option<String>,
}

/// Default half-window: 50 ms.
pub const DEFAULT_WINDOW: f64 = 0.05;
/// Default speed limit: 0.002 rad/s (2.4 mm/s at 1.2 m reach).
pub const DEFAULT_SPEED_LIMIT: f64 = 0.002;
/// Default base frame of reference points.
pub const DEFAULT_FRAME: &str = "base_link";

impl Default for PairingConfig {
    fn default() -> Self {
        PairingConfig {
            window: DEFAULT_WINDOW,
            speed_limit: DEFAULT_SPEED_LIMIT,
            history: 10.0,
            max_samples: 100_000,
            frame: Some(DEFAULT_FRAME.to_string()),
        }
    }
}

impl PairingConfig {
    /// Checks the parameters are usable (positive, finite, history covers the window).
    pub fn validate(&self) -> Result<()> {
        let bad = |what: &str, v: f64| {
            Error::Invalid(format!(
                "pairing: {what} must be positive and finite, got {v}"
            ))
        };
        if !(self.window.is_finite() && self.window > 0.0) {
            return Err(bad("window (s)", self.window));
        }
        if !(self.speed_limit.is_finite() && self.speed_limit > 0.0) {
            return Err(bad("speed limit (rad/s)", self.speed_limit));
        }
        if !(self.history.is_finite() && self.history >= 2.0 * self.window) {
            return Err(Error::Invalid(format!(
                "pairing: history ({} s) must be finite and at least twice the window ({} s)",
                self.history, self.window
            )));
        }
        if self.max_samples < 2 {
            return Err(Error::Invalid(
                "pairing: max_samples must be at least 2".into(),
            ));
        }
        Ok(())
    }
}

/// One joint reading: stamp (ns) and the six encoder values (rad, [`JOINT_NAMES`] order).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointSample {
    pub stamp_ns: i64,
    pub joints: Joints,
}

/// One reference reading: stamp (ns), position (m) and its frame.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceSample {
    pub stamp_ns: i64,
    pub point: Vector3<f64>,
    pub frame_id: String,
}

impl ReferenceSample {
    /// From a PointStamped message (its header stamp and frame).
    pub fn from_msg(msg: &PointStamped) -> Self {
        ReferenceSample {
            stamp_ns: msg.header.stamp.to_nanos(),
            point: Vector3::new(msg.point.x, msg.point.y, msg.point.z),
            frame_id: msg.header.frame_id.clone(),
        }
    }
}

/// Why a reference point was not paired.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Rejection {
    /// A coordinate is NaN or infinite.
    NonFinite,
    /// Its frame is not the configured one.
    WrongFrame,
    /// No joint sample within the window on one side of its stamp (or both).
    NoJointData,
    /// Older than the buffered joint history (it came too late to be judged).
    Expired,
    /// The arm moved faster than the speed limit within the window.
    ArmMoving,
}

impl Rejection {
    /// All reasons, in report order.
    pub const ALL: [Rejection; 5] = [
        Rejection::NonFinite,
        Rejection::WrongFrame,
        Rejection::NoJointData,
        Rejection::Expired,
        Rejection::ArmMoving,
    ];
    /// A short machine-friendly name (`arm_moving`, ...).
    pub fn name(self) -> &'static str {
        match self {
            Rejection::NonFinite => "non_finite",
            Rejection::WrongFrame => "wrong_frame",
            Rejection::NoJointData => "no_joint_data",
            Rejection::Expired => "expired",
            Rejection::ArmMoving => "arm_moving",
        }
    }
}

impl fmt::Display for Rejection {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Why a joint sample was not buffered.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum JointRejection {
    /// A joint of [`JOINT_NAMES`] is missing from the message (or the arrays are short).
    MissingJoint,
    /// A reading is NaN or infinite.
    NonFinite,
    /// Its stamp is not after the previous sample's.
    OutOfOrder,
}

impl JointRejection {
    /// All reasons, in report order.
    pub const ALL: [JointRejection; 3] = [
        JointRejection::MissingJoint,
        JointRejection::NonFinite,
        JointRejection::OutOfOrder,
    ];
    /// A short machine-friendly name.
    pub fn name(self) -> &'static str {
        match self {
            JointRejection::MissingJoint => "missing_joint",
            JointRejection::NonFinite => "non_finite",
            JointRejection::OutOfOrder => "out_of_order",
        }
    }
}

/// A paired reference: the control point plus what the judgement saw.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Paired {
    /// The reference stamp (ns).
    pub stamp_ns: i64,
    /// Interpolated joints (rad) and the reference position (m).
    pub point: ControlPoint,
    /// Largest joint speed seen in the window (rad/s).
    pub speed: f64,
    /// Joint samples in the window.
    pub samples: usize,
}

/// What became of one reference point.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    Paired(Paired),
    Rejected {
        reference: ReferenceSample,
        reason: Rejection,
        /// For [`Rejection::ArmMoving`]: the speed seen (rad/s); otherwise 0.
        speed: f64,
    },
}

/// Counts of what the pairer saw and did.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct PairingReport {
    /// Joint samples accepted into the buffer.
    pub joint_samples: u64,
    /// Joint samples refused, by reason ([`JointRejection::ALL`] order).
    pub joint_rejected: [u64; 3],
    /// Reference points received.
    pub references: u64,
    /// Reference points paired.
    pub paired: u64,
    /// Reference points rejected, by reason ([`Rejection::ALL`] order).
    pub rejected: [u64; 5],
}

impl PairingReport {
    /// Rejected references for `reason`.
    pub fn rejected_for(&self, reason: Rejection) -> u64 {
        self.rejected[Rejection::ALL
            .iter()
            .position(|r| *r == reason)
            .unwrap_or(0)]
    }
    /// Refused joint samples for `reason`.
    pub fn joint_rejected_for(&self, reason: JointRejection) -> u64 {
        self.joint_rejected[JointRejection::ALL
            .iter()
            .position(|r| *r == reason)
            .unwrap_or(0)]
    }
    /// Reference points still waiting for joint data (received - paired - rejected).
    pub fn pending(&self) -> u64 {
        self.references - self.paired - self.rejected.iter().sum::<u64>()
    }
}

impl fmt::Display for PairingReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "pairing: {} reference points, {} paired",
            self.references, self.paired
        )?;
        for (r, n) in Rejection::ALL.iter().zip(self.rejected) {
            if n > 0 {
                write!(f, ", {n} rejected ({r})")?;
            }
        }
        if self.pending() > 0 {
            write!(f, ", {} pending", self.pending())?;
        }
        write!(f, "; {} joint samples", self.joint_samples)?;
        for (r, n) in JointRejection::ALL.iter().zip(self.joint_rejected) {
            if n > 0 {
                write!(f, ", {n} refused ({})", r.name())?;
            }
        }
        Ok(())
    }
}

/// The six joints of a JointState in [`JOINT_NAMES`] order, matched by name (any order,
/// extra joints ignored). A message without names but with exactly six positions is
/// taken in [`JOINT_NAMES`] order.
pub fn joints_from_msg(msg: &JointState) -> std::result::Result<Joints, JointRejection> {
    let mut q = [0.0; N_JOINTS];
    if msg.name.is_empty() {
        if msg.position.len() != N_JOINTS {
            return Err(JointRejection::MissingJoint);
        }
        q.copy_from_slice(&msg.position);
    } else {
        for (k, want) in JOINT_NAMES.iter().enumerate() {
            // Fast path: the usual layout has the names in order.
            let i = if msg.name.get(k).map(String::as_str) == Some(*want) {
                k
            } else {
                msg.name
                    .iter()
                    .position(|n| n == want)
                    .ok_or(JointRejection::MissingJoint)?
            };
            q[k] = *msg.position.get(i).ok_or(JointRejection::MissingJoint)?;
        }
    }
    if q.iter().all(|v| v.is_finite()) {
        Ok(q)
    } else {
        Err(JointRejection::NonFinite)
    }
}

/// `b - a` wrapped to [-pi, pi).
#[inline]
fn wrapped_diff(a: f64, b: f64) -> f64 {
    let d = b - a;
    if (-PI..PI).contains(&d) {
        d
    } else {
        (d + PI).rem_euclid(2.0 * PI) - PI
    }
}

/// Streaming pairer of joint samples and reference points. See the module docs.
#[derive(Debug, Clone)]
pub struct Pairer {
    cfg: PairingConfig,
    window_ns: i64,
    history_ns: i64,
    joints: VecDeque<JointSample>,
    /// Oldest stamp ever dropped from the buffer's front (ns), if any.
    dropped_before: Option<i64>,
    pending: VecDeque<ReferenceSample>,
    out: VecDeque<Outcome>,
    report: PairingReport,
}

impl Pairer {
    /// A pairer with validated parameters.
    pub fn new(cfg: PairingConfig) -> Result<Self> {
        cfg.validate()?;
        Ok(Pairer {
            window_ns: (cfg.window * 1e9).round() as i64,
            history_ns: (cfg.history * 1e9).round() as i64,
            cfg,
            joints: VecDeque::new(),
            dropped_before: None,
            pending: VecDeque::new(),
            out: VecDeque::new(),
            report: PairingReport::default(),
        })
    }

    /// The parameters.
    pub fn config(&self) -> &PairingConfig {
        &self.cfg
    }

    /// Changes the window, speed limit and history (validated first; on error nothing
    /// changes). The joint samples and waiting references are kept; references are judged
    /// by the new parameters from now on.
    pub fn reconfigure(&mut self, cfg: PairingConfig) -> Result<()> {
        cfg.validate()?;
        self.window_ns = (cfg.window * 1e9).round() as i64;
        self.history_ns = (cfg.history * 1e9).round() as i64;
        self.cfg = cfg;
        Ok(())
    }

    /// The counts so far.
    pub fn report(&self) -> &PairingReport {
        &self.report
    }

    /// Feeds a JointState message (stamp from its header).
    pub fn push_joint_state(
        &mut self,
        msg: &JointState,
    ) -> std::result::Result<(), JointRejection> {
        match joints_from_msg(msg) {
            Ok(q) => self.push_joints(msg.header.stamp.to_nanos(), q),
            Err(r) => {
                self.count_joint_rejection(r);
                Err(r)
            }
        }
    }

    fn count_joint_rejection(&mut self, r: JointRejection) {
        let i = JointRejection::ALL
            .iter()
            .position(|x| *x == r)
            .unwrap_or(0);
        self.report.joint_rejected[i] += 1;
    }

    /// Feeds one joint sample (ns, rad). Samples must come in increasing stamp order.
    pub fn push_joints(
        &mut self,
        stamp_ns: i64,
        joints: Joints,
    ) -> std::result::Result<(), JointRejection> {
        if !joints.iter().all(|v| v.is_finite()) {
            self.count_joint_rejection(JointRejection::NonFinite);
            return Err(JointRejection::NonFinite);
        }
        if let Some(last) = self.joints.back() {
            if stamp_ns <= last.stamp_ns {
                self.count_joint_rejection(JointRejection::OutOfOrder);
                return Err(JointRejection::OutOfOrder);
            }
        }
        self.joints.push_back(JointSample { stamp_ns, joints });
        self.report.joint_samples += 1;
        // Settle the references whose window is now complete.
        while let Some(r) = self.pending.front() {
            if r.stamp_ns.saturating_add(self.window_ns) < stamp_ns {
                if let Some(r) = self.pending.pop_front() {
                    self.settle(r);
                }
            } else {
                break;
            }
        }
        self.trim(stamp_ns);
        Ok(())
    }

    /// Drops joint samples older than the history (keeping what pending references need).
    fn trim(&mut self, newest_ns: i64) {
        let mut keep_from = newest_ns.saturating_sub(self.history_ns);
        if let Some(r) = self.pending.front() {
            keep_from = keep_from.min(r.stamp_ns.saturating_sub(self.window_ns));
        }
        while self.joints.len() > 2
            && (self.joints[1].stamp_ns < keep_from || self.joints.len() > self.cfg.max_samples)
        {
            if let Some(s) = self.joints.pop_front() {
                self.dropped_before = Some(s.stamp_ns);
            }
        }
    }

    /// Forgets the joint history after the source's clock jumped back (a looping bag, a
    /// restarted driver): references still waiting are settled as `no_joint_data`, so no
    /// point is ever paired across the two timelines.
    pub fn restart_timeline(&mut self) {
        let pending: Vec<_> = self.pending.drain(..).collect();
        for r in pending {
            self.reject(r, Rejection::NoJointData, 0.0);
        }
        self.joints.clear();
        self.dropped_before = None;
    }

    /// Feeds a PointStamped message (stamp and frame from its header).
    pub fn push_point_stamped(&mut self, msg: &PointStamped) {
        self.push_reference(ReferenceSample::from_msg(msg));
    }

    /// Feeds one reference point. It is judged at once if the joint data after its stamp
    /// already covers the window, else when it does (or at [`Pairer::expire`] /
    /// [`Pairer::finish`]).
    pub fn push_reference(&mut self, r: ReferenceSample) {
        self.report.references += 1;
        if !(r.point.x.is_finite() && r.point.y.is_finite() && r.point.z.is_finite()) {
            return self.reject(r, Rejection::NonFinite, 0.0);
        }
        if let Some(frame) = &self.cfg.frame {
            if r.frame_id != *frame {
                return self.reject(r, Rejection::WrongFrame, 0.0);
            }
        }
        if let Some(dropped) = self.dropped_before {
            if r.stamp_ns.saturating_sub(self.window_ns) <= dropped {
                return self.reject(r, Rejection::Expired, 0.0);
            }
        }
        let complete = self
            .joints
            .back()
            .is_some_and(|s| s.stamp_ns > r.stamp_ns.saturating_add(self.window_ns));
        if complete {
            self.settle(r);
        } else {
            // Keep pending references in stamp order.
            let at = self.pending.partition_point(|p| p.stamp_ns <= r.stamp_ns);
            self.pending.insert(at, r);
        }
    }

    fn reject(&mut self, reference: ReferenceSample, reason: Rejection, speed: f64) {
        let i = Rejection::ALL
            .iter()
            .position(|x| *x == reason)
            .unwrap_or(0);
        self.report.rejected[i] += 1;
        self.out.push_back(Outcome::Rejected {
            reference,
            reason,
            speed,
        });
    }

    /// Judges `r` on the buffered joint samples.
    fn settle(&mut self, r: ReferenceSample) {
        let t = r.stamp_ns;
        let lo = t.saturating_sub(self.window_ns);
        let hi = t.saturating_add(self.window_ns);
        let start = self.joints.partition_point(|s| s.stamp_ns < lo);
        let end = self.joints.partition_point(|s| s.stamp_ns <= hi);
        let split = self.joints.partition_point(|s| s.stamp_ns <= t);
        // `before`: last sample <= t; `after`: first sample >= t (both within the window).
        let before = (split > start).then(|| split - 1);
        let after = if before.is_some_and(|b| self.joints[b].stamp_ns == t) {
            before
        } else {
            (split < end).then_some(split)
        };
        let (Some(b), Some(a)) = (before, after) else {
            return self.reject(r, Rejection::NoJointData, 0.0);
        };
        // Speed: per joint, range of the unwrapped angle over the window / its span.
        let first = self.joints[start];
        let span_ns = self.joints[end - 1].stamp_ns - first.stamp_ns;
        let mut speed = 0.0f64;
        if span_ns > 0 {
            let mut min = [0.0f64; N_JOINTS];
            let mut max = [0.0f64; N_JOINTS];
            for s in self.joints.range(start + 1..end) {
                for k in 0..N_JOINTS {
                    let d = wrapped_diff(first.joints[k], s.joints[k]);
                    min[k] = min[k].min(d);
                    max[k] = max[k].max(d);
                }
            }
            let span = span_ns as f64 * 1e-9;
            for k in 0..N_JOINTS {
                speed = speed.max((max[k] - min[k]) / span);
            }
        }
        if speed > self.cfg.speed_limit {
            return self.reject(r, Rejection::ArmMoving, speed);
        }
        let (sb, sa) = (self.joints[b], self.joints[a]);
        let f = if sa.stamp_ns > sb.stamp_ns {
            (t - sb.stamp_ns) as f64 / (sa.stamp_ns - sb.stamp_ns) as f64
        } else {
            0.0
        };
        let joints: Joints = std::array::from_fn(|k| {
            let v = sb.joints[k] + f * wrapped_diff(sb.joints[k], sa.joints[k]);
            // Keep the result in the readings' convention when it crosses ±pi.
            if (-PI..PI).contains(&sb.joints[k]) && !(-PI..PI).contains(&v) {
                (v + PI).rem_euclid(2.0 * PI) - PI
            } else {
                v
            }
        });
        self.report.paired += 1;
        self.out.push_back(Outcome::Paired(Paired {
            stamp_ns: t,
            point: ControlPoint {
                joints,
                reference: r.point,
            },
            speed,
            samples: end - start,
        }));
    }

    /// Settles every pending reference whose window ended before `now_ns` (ns), with the
    /// joint data there is: for a live node whose joint stream may stop.
    pub fn expire(&mut self, now_ns: i64) {
        while let Some(r) = self.pending.front() {
            if r.stamp_ns.saturating_add(self.window_ns) < now_ns {
                if let Some(r) = self.pending.pop_front() {
                    self.settle(r);
                }
            } else {
                break;
            }
        }
    }

    /// Settles every pending reference with the joint data there is (end of a bag).
    pub fn finish(&mut self) {
        while let Some(r) = self.pending.pop_front() {
            self.settle(r);
        }
    }

    /// The next outcome, in the order references were settled.
    pub fn poll(&mut self) -> Option<Outcome> {
        self.out.pop_front()
    }

    /// Takes every outcome so far.
    pub fn drain(&mut self) -> Vec<Outcome> {
        self.out.drain(..).collect()
    }
}

/// Pairs whole recorded streams: joint samples and references, each in any order (they
/// are sorted by stamp), then [`Pairer::finish`]. Returns every outcome, in reference
/// stamp order, and the report.
pub fn pair_all(
    cfg: PairingConfig,
    mut joints: Vec<JointSample>,
    mut references: Vec<ReferenceSample>,
) -> Result<(Vec<Outcome>, PairingReport)> {
    let mut p = Pairer::new(PairingConfig {
        // Offline, the whole recording is the history.
        history: f64::MAX / 4.0,
        max_samples: usize::MAX,
        ..cfg
    })?;
    joints.sort_by_key(|s| s.stamp_ns);
    references.sort_by_key(|r| r.stamp_ns);
    let mut refs = references.into_iter().peekable();
    for s in joints {
        while let Some(r) = refs.next_if(|r| r.stamp_ns < s.stamp_ns) {
            p.push_reference(r);
        }
        // Equal stamps are refused as out of order and counted.
        let _ = p.push_joints(s.stamp_ns, s.joints);
    }
    for r in refs {
        p.push_reference(r);
    }
    p.finish();
    let mut out = p.drain();
    out.sort_by_key(|o| match o {
        Outcome::Paired(pp) => pp.stamp_ns,
        Outcome::Rejected { reference, .. } => reference.stamp_ns,
    });
    Ok((out, p.report().clone()))
}

/// The control points of paired outcomes.
pub fn control_points(outcomes: &[Outcome]) -> Vec<ControlPoint> {
    outcomes
        .iter()
        .filter_map(|o| match o {
            Outcome::Paired(p) => Some(p.point),
            Outcome::Rejected { .. } => None,
        })
        .collect()
}
