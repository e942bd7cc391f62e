//! Admission: the one place where a message becomes a sample, live and offline alike. A
//! `sensor_msgs/JointState` becomes six joint readings (matched by the configured names,
//! extra joints ignored, velocity and effort not looked at; a message without names is
//! refused, since nothing says which position is which joint), a reference `PointStamped`
//! becomes a point in the base frame. Everything else is refused with a [`Reject`] reason,
//! so no NaN and no stale or reordered stamp ever reaches the model or the pairer.
//!
//! [`Admission`] holds the rules of both inputs for one session: the live node feeds it
//! with the receive time, a bag (points, calibrate, replay) with the log time, and the
//! allocation-free CDR path ([`Admission::joint_state_cdr`]) gives the verdict the decoded
//! message would get. Where offline differs, [`AdmitOptions`] says so (a zero stamp may
//! fall back to the log time). Stamps must not go back on either input (an equal stamp is
//! fine); a sustained jump back is a clock reset of the joint source, and the reference
//! instrument's clock is taken to have reset with it.

use crate::error::{Error, Result};
use crate::params::{Joints, N_JOINTS};
use crate::ros::msgs::{JointState, PointStamped, Time};
use nalgebra::Vector3;

/// Why an input message was not used.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Reject {
    /// A configured joint name is not in the message.
    MissingJoint,
    /// A configured joint name appears more than once.
    DuplicateJoint,
    /// `position` and `name` have different lengths.
    LengthMismatch,
    /// A used joint position is NaN or infinite (or a point coordinate is).
    NonFinite,
    /// The stamp is zero (never set).
    ZeroStamp,
    /// The stamp is earlier than the previous accepted one on the same topic.
    BackwardStamp,
    /// A reference point not in the expected frame.
    WrongFrame,
    /// More than [`MAX_JOINTS`] names or positions (a malformed or hostile message).
    TooLarge,
    /// The stamp is further ahead of the receive clock than the allowed lead.
    FutureStamp,
    /// The bytes did not decode as the topic's type.
    Undecodable,
}

/// Most names (and array entries) a JointState may carry; larger messages are rejected
/// before the name matching, which is linear in the count.
pub const MAX_JOINTS: usize = 256;

/// Consecutive stamps behind the accepted timeline, themselves in order, after which the
/// source is taken to have restarted its clock (a looping bag, a restarted driver): the new
/// timeline is accepted from then on.
pub const CLOCK_RESET_AFTER: u32 = 20;

impl Reject {
    /// Every reason, in a stable order (for counters and diagnostics).
    pub const ALL: [Reject; 10] = [
        Reject::MissingJoint,
        Reject::DuplicateJoint,
        Reject::LengthMismatch,
        Reject::NonFinite,
        Reject::ZeroStamp,
        Reject::BackwardStamp,
        Reject::WrongFrame,
        Reject::TooLarge,
        Reject::FutureStamp,
        Reject::Undecodable,
    ];

    /// A short snake_case key.
    pub fn key(self) -> &'static str {
        match self {
            Reject::MissingJoint => "missing_joint",
            Reject::DuplicateJoint => "duplicate_joint",
            Reject::LengthMismatch => "length_mismatch",
            Reject::NonFinite => "non_finite",
            Reject::ZeroStamp => "zero_stamp",
            Reject::BackwardStamp => "backward_stamp",
            Reject::WrongFrame => "wrong_frame",
            Reject::TooLarge => "too_large",
            Reject::FutureStamp => "future_stamp",
            Reject::Undecodable => "undecodable",
        }
    }

    /// Index into [`Reject::ALL`].
    pub fn index(self) -> usize {
        Reject::ALL.iter().position(|r| *r == self).unwrap_or(0)
    }
}

/// A rejection with the detail a warning should show.
#[derive(Debug, Clone, PartialEq)]
pub struct Rejection {
    pub reason: Reject,
    pub detail: String,
}

impl Rejection {
    fn new(reason: Reject, detail: String) -> Self {
        Rejection { reason, detail }
    }
}

/// Per-reason counts of refused messages ([`Reject::ALL`] order).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counts(pub [u64; Reject::ALL.len()]);

impl Counts {
    /// Counts one refusal.
    pub fn add(&mut self, r: Reject) {
        self.0[r.index()] += 1;
    }
    /// Refusals for `r`.
    pub fn get(&self, r: Reject) -> u64 {
        self.0[r.index()]
    }
    /// All refusals.
    pub fn total(&self) -> u64 {
        self.0.iter().sum()
    }
    /// The non-zero counts, in [`Reject::ALL`] order.
    pub fn nonzero(&self) -> impl Iterator<Item = (Reject, u64)> + '_ {
        Reject::ALL
            .iter()
            .zip(self.0)
            .filter(|(_, n)| *n > 0)
            .map(|(r, n)| (*r, n))
    }
}

/// What to do with a zero stamp (a publisher that never sets its header stamps).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ZeroStamp {
    /// Refuse the message ([`Reject::ZeroStamp`]): live, where the receive time is not the
    /// measurement's time.
    #[default]
    Reject,
    /// Use the time the message was received (a bag's log time) instead.
    ReceiveTime,
}

/// The admission rules of one session.
#[derive(Debug, Clone, PartialEq)]
pub struct AdmitOptions {
    /// The six message joint names for theta0, theta1, alpha1, theta2, alpha2, theta3.
    pub joint_names: Vec<String>,
    /// The frame reference points must be in (`None`: any frame).
    pub reference_frame: Option<String>,
    /// Largest lead (s) of a stamp over the receive time; infinite: not checked.
    pub max_stamp_lead: f64,
    /// What a zero stamp means.
    pub zero_stamp: ZeroStamp,
}

impl Default for AdmitOptions {
    /// The live rules with the default names and base frame.
    fn default() -> Self {
        AdmitOptions {
            joint_names: crate::params::JOINT_NAMES
                .iter()
                .map(|s| s.to_string())
                .collect(),
            reference_frame: Some(crate::defaults::BASE_FRAME.to_string()),
            max_stamp_lead: f64::INFINITY,
            zero_stamp: ZeroStamp::Reject,
        }
    }
}

impl AdmitOptions {
    /// The offline rules (bags): as [`Default`], with a zero stamp falling back to the log
    /// time.
    pub fn offline() -> Self {
        AdmitOptions {
            zero_stamp: ZeroStamp::ReceiveTime,
            ..AdmitOptions::default()
        }
    }
}

/// An admitted joint state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointReading {
    /// The stamp used (the header stamp, or the receive time for a zero stamp offline).
    pub stamp: Time,
    /// The six readings (rad), model order.
    pub joints: Joints,
    /// The stamp was zero and the receive time stands in.
    pub restamped: bool,
    /// This reading starts a new timeline (the source's clock was reset): joint history
    /// from before must not be paired with what follows.
    pub clock_reset: bool,
}

/// An admitted reference reading.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceReading {
    /// The stamp used (as for [`JointReading::stamp`]).
    pub stamp: Time,
    /// The point (m) in the reference frame.
    pub point: Vector3<f64>,
    /// The stamp was zero and the receive time stands in.
    pub restamped: bool,
}

impl ReferenceReading {
    /// As a sample for the pairer (`frame`: the message's frame).
    pub fn sample(&self, frame: &str) -> crate::pairing::ReferenceSample {
        crate::pairing::ReferenceSample {
            stamp_ns: self.stamp.to_nanos(),
            point: self.point,
            frame_id: frame.to_string(),
        }
    }
}

/// The admission of both inputs of one session (see the module docs).
#[derive(Debug, Clone)]
pub struct Admission {
    joints: JointMatcher,
    refs: ReferenceChecker,
    max_stamp_lead: f64,
    zero_stamp: ZeroStamp,
    /// Joint clock resets followed so far.
    pub clock_resets: u64,
}

impl Admission {
    /// Admission by `opts` (an error for unusable joint names).
    pub fn new(opts: &AdmitOptions) -> Result<Self> {
        if opts.max_stamp_lead.is_nan() || opts.max_stamp_lead <= 0.0 {
            return Err(Error::Invalid(format!(
                "max stamp lead must be positive (or infinite: off), got {}",
                opts.max_stamp_lead
            )));
        }
        Ok(Admission {
            joints: JointMatcher::new(&opts.joint_names)?,
            refs: match &opts.reference_frame {
                Some(f) => ReferenceChecker::new(f),
                None => ReferenceChecker::any_frame(),
            },
            max_stamp_lead: opts.max_stamp_lead,
            zero_stamp: opts.zero_stamp,
            clock_resets: 0,
        })
    }

    /// The configured joint names.
    pub fn joint_names(&self) -> &[String; N_JOINTS] {
        self.joints.names()
    }

    fn clock(&self, now: Time) -> Option<Time> {
        self.max_stamp_lead.is_finite().then_some(now)
    }

    /// The stamp to judge: a zero stamp becomes `now` when the options say so.
    fn stamp(&self, stamp: Time, now: Time) -> (Time, bool) {
        if stamp == Time::default() && self.zero_stamp == ZeroStamp::ReceiveTime {
            (now, true)
        } else {
            (stamp, false)
        }
    }

    /// Admits a joint state received at `now`.
    pub fn joint_state(
        &mut self,
        msg: &JointState,
        now: Time,
    ) -> std::result::Result<JointReading, Rejection> {
        let q = self.joints.check_content(msg)?;
        self.joint_stamp(msg.header.stamp, q, now)
    }

    /// Admits a JointState CDR payload received at `now` without decoding it when it can
    /// (the allocation-free path of [`crate::ros::cdr_fast`]); `None` when that path does
    /// not apply: decode the payload and call [`Admission::joint_state`], which gives the
    /// verdict (the same one the fast path would give).
    pub fn joint_state_cdr(
        &mut self,
        payload: &[u8],
        now: Time,
    ) -> Option<std::result::Result<JointReading, Rejection>> {
        let (stamp, q) =
            crate::ros::cdr_fast::joint_state_joints_for(payload, self.joints.names())?;
        Some(self.joint_stamp(stamp, q, now))
    }

    fn joint_stamp(
        &mut self,
        stamp: Time,
        joints: Joints,
        now: Time,
    ) -> std::result::Result<JointReading, Rejection> {
        let (stamp, restamped) = self.stamp(stamp, now);
        let resets = self.joints.stamps.resets;
        self.joints
            .stamps
            .check(stamp, self.clock(now), self.max_stamp_lead)?;
        let clock_reset = self.joints.stamps.resets != resets;
        if clock_reset {
            self.clock_resets += 1;
            // The reference instrument's clock is the same session's: it went back too.
            self.refs.stamps.restart();
        }
        Ok(JointReading {
            stamp,
            joints,
            restamped,
            clock_reset,
        })
    }

    /// Admits a reference reading received at `now`.
    pub fn reference(
        &mut self,
        msg: &PointStamped,
        now: Time,
    ) -> std::result::Result<ReferenceReading, Rejection> {
        let point = self.refs.check_content(msg)?;
        let (stamp, restamped) = self.stamp(msg.header.stamp, now);
        self.refs
            .stamps
            .check(stamp, self.clock(now), self.max_stamp_lead)?;
        Ok(ReferenceReading {
            stamp,
            point,
            restamped,
        })
    }
}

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

/// Turns JointState messages into joint readings in model order.
#[derive(Debug, Clone)]
pub struct JointMatcher {
    wanted: [String; N_JOINTS],
    /// The last message's name list and the indices found in it (names rarely change).
    cache: Option<(Vec<String>, [usize; N_JOINTS])>,
    /// Stamp rules (public for the clock-reset count).
    pub stamps: StampGuard,
}

impl JointMatcher {
    /// `names`: the six message joint names for theta0, theta1, alpha1, theta2, alpha2,
    /// theta3, in that order (distinct, non-empty).
    pub fn new(names: &[String]) -> Result<Self> {
        if names.len() != N_JOINTS {
            return Err(Error::Invalid(format!(
                "joint_names: expected {N_JOINTS} names, got {} ({names:?})",
                names.len()
            )));
        }
        for (i, n) in names.iter().enumerate() {
            if n.is_empty() {
                return Err(Error::Invalid(format!("joint_names: name {i} is empty")));
            }
            if names[..i].contains(n) {
                return Err(Error::Invalid(format!("joint_names: `{n}` is given twice")));
            }
        }
        Ok(JointMatcher {
            wanted: std::array::from_fn(|i| names[i].clone()),
            cache: None,
            stamps: StampGuard::default(),
        })
    }

    /// The configured names.
    pub fn names(&self) -> &[String; N_JOINTS] {
        &self.wanted
    }

    fn indices(&mut self, names: &[String]) -> std::result::Result<[usize; N_JOINTS], Rejection> {
        if let Some((cached, idx)) = &self.cache {
            if cached.as_slice() == names {
                return Ok(*idx);
            }
        }
        let mut idx = [0usize; N_JOINTS];
        for (k, w) in self.wanted.iter().enumerate() {
            let mut found = names.iter().enumerate().filter(|(_, n)| *n == w);
            let Some((i, _)) = found.next() else {
                return Err(Rejection::new(
                    Reject::MissingJoint,
                    format!("joint `{w}` not in message names {names:?}"),
                ));
            };
            if found.next().is_some() {
                return Err(Rejection::new(
                    Reject::DuplicateJoint,
                    format!("joint `{w}` appears more than once in {names:?}"),
                ));
            }
            idx[k] = i;
        }
        self.cache = Some((names.to_vec(), idx));
        Ok(idx)
    }

    /// The six readings (rad) in model order, or why the message cannot be used. An
    /// accepted message's stamp becomes the one later stamps must not go back from.
    pub fn extract(&mut self, msg: &JointState) -> std::result::Result<Joints, Rejection> {
        self.extract_at(msg, None, f64::INFINITY)
    }

    /// As [`JointMatcher::extract`], also rejecting a stamp more than `max_lead` (s) ahead
    /// of `now` (the receive time), so one stamp from the future cannot block the stream.
    pub fn extract_at(
        &mut self,
        msg: &JointState,
        now: Option<Time>,
        max_lead: f64,
    ) -> std::result::Result<Joints, Rejection> {
        let q = self.check_content(msg)?;
        self.stamps.check(msg.header.stamp, now, max_lead)?;
        Ok(q)
    }

    /// The readings of `msg` judged on its content only (sizes, names, finite values),
    /// not its stamp.
    pub fn check_content(&mut self, msg: &JointState) -> std::result::Result<Joints, Rejection> {
        let longest = msg
            .name
            .len()
            .max(msg.position.len())
            .max(msg.velocity.len())
            .max(msg.effort.len());
        if longest > MAX_JOINTS {
            return Err(Rejection::new(
                Reject::TooLarge,
                format!("{longest} entries (at most {MAX_JOINTS})"),
            ));
        }
        if msg.name.is_empty() {
            return Err(Rejection::new(
                Reject::MissingJoint,
                format!(
                    "the message has no joint names ({} positions): which position is which joint is unknown",
                    msg.position.len()
                ),
            ));
        }
        let idx = self.indices(&msg.name)?;
        if msg.position.len() != msg.name.len() {
            return Err(Rejection::new(
                Reject::LengthMismatch,
                format!(
                    "{} names but {} positions",
                    msg.name.len(),
                    msg.position.len()
                ),
            ));
        }
        let q: Joints = std::array::from_fn(|k| msg.position[idx[k]]);
        if let Some(k) = q.iter().position(|v| !v.is_finite()) {
            return Err(Rejection::new(
                Reject::NonFinite,
                format!("joint `{}` position is {}", self.wanted[k], q[k]),
            ));
        }
        Ok(q)
    }
}

/// Checks reference points: expected frame, finite coordinates, stamps that do not go back.
#[derive(Debug, Clone)]
pub struct ReferenceChecker {
    /// `None`: any frame.
    frame: Option<String>,
    /// Stamp rules (public for the clock-reset count).
    pub stamps: StampGuard,
}

impl ReferenceChecker {
    /// Points must be in `frame` (the base frame).
    pub fn new(frame: &str) -> Self {
        ReferenceChecker {
            frame: Some(frame.to_string()),
            stamps: StampGuard::default(),
        }
    }

    /// Points may be in any frame.
    pub fn any_frame() -> Self {
        ReferenceChecker {
            frame: None,
            stamps: StampGuard::default(),
        }
    }

    /// The point (m) and its stamp, or why it cannot be used.
    pub fn check(
        &mut self,
        msg: &PointStamped,
    ) -> std::result::Result<(Time, Vector3<f64>), Rejection> {
        self.check_at(msg, None, f64::INFINITY)
    }

    /// As [`ReferenceChecker::check`], also rejecting stamps more than `max_lead` (s) ahead
    /// of `now`.
    pub fn check_at(
        &mut self,
        msg: &PointStamped,
        now: Option<Time>,
        max_lead: f64,
    ) -> std::result::Result<(Time, Vector3<f64>), Rejection> {
        let p = self.check_content(msg)?;
        self.stamps.check(msg.header.stamp, now, max_lead)?;
        Ok((msg.header.stamp, p))
    }

    /// The point (m) of `msg` judged on its frame and values only, not its stamp.
    pub fn check_content(
        &self,
        msg: &PointStamped,
    ) -> std::result::Result<Vector3<f64>, Rejection> {
        if let Some(frame) = &self.frame {
            if msg.header.frame_id != *frame {
                return Err(Rejection::new(
                    Reject::WrongFrame,
                    format!(
                        "reference point in frame `{}`, expected `{frame}`",
                        msg.header.frame_id
                    ),
                ));
            }
        }
        let p = Vector3::new(msg.point.x, msg.point.y, msg.point.z);
        if !p.iter().all(|v| v.is_finite()) {
            return Err(Rejection::new(
                Reject::NonFinite,
                format!("reference point ({}, {}, {})", p.x, p.y, p.z),
            ));
        }
        Ok(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::JOINT_NAMES;
    use crate::ros::msgs::Header;

    fn names() -> Vec<String> {
        JOINT_NAMES.iter().map(|s| s.to_string()).collect()
    }

    fn msg(names: &[&str], pos: &[f64], sec: i32) -> JointState {
        JointState {
            header: Header {
                stamp: Time { sec, nanosec: 0 },
                frame_id: String::new(),
            },
            name: names.iter().map(|s| s.to_string()).collect(),
            position: pos.to_vec(),
            velocity: vec![f64::NAN; pos.len()],
            effort: vec![],
        }
    }

    #[test]
    fn matches_by_name_ignoring_extras_and_order() {
        let mut m = JointMatcher::new(&names()).unwrap();
        let js = msg(
            &[
                "gripper", "theta3", "alpha2", "theta2", "alpha1", "theta1", "theta0",
            ],
            &[9.0, 6.0, 5.0, 4.0, 3.0, 2.0, 1.0],
            5,
        );
        assert_eq!(m.extract(&js).unwrap(), [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        // Cached indices give the same answer.
        let mut js2 = js.clone();
        js2.header.stamp.sec = 6;
        assert_eq!(m.extract(&js2).unwrap(), [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
    }

    #[test]
    fn rejects_bad_messages() {
        let mut m = JointMatcher::new(&names()).unwrap();
        let n = JOINT_NAMES;
        let ok = [0.1; 6];
        assert_eq!(
            m.extract(&msg(&n[..5], &ok[..5], 1)).unwrap_err().reason,
            Reject::MissingJoint
        );
        assert_eq!(
            m.extract(&msg(&n, &ok[..5], 1)).unwrap_err().reason,
            Reject::LengthMismatch
        );
        let mut nan = ok;
        nan[2] = f64::NAN;
        assert_eq!(
            m.extract(&msg(&n, &nan, 1)).unwrap_err().reason,
            Reject::NonFinite
        );
        assert_eq!(
            m.extract(&msg(&n, &ok, 0)).unwrap_err().reason,
            Reject::ZeroStamp
        );
        let mut dup: Vec<&str> = n.to_vec();
        dup.push("theta0");
        assert_eq!(
            m.extract(&msg(&dup, &[0.0; 7], 1)).unwrap_err().reason,
            Reject::DuplicateJoint
        );
        assert!(m.extract(&msg(&n, &ok, 10)).is_ok());
        assert_eq!(
            m.extract(&msg(&n, &ok, 9)).unwrap_err().reason,
            Reject::BackwardStamp
        );
        assert!(m.extract(&msg(&n, &ok, 10)).is_ok(), "equal stamp is fine");
    }

    #[test]
    fn huge_future_and_looping_stamps() {
        let mut m = JointMatcher::new(&names()).unwrap();
        let n = JOINT_NAMES;
        let ok = [0.1; 6];
        let mut big: Vec<String> = (0..MAX_JOINTS + 1).map(|i| format!("j{i}")).collect();
        big[..6].clone_from_slice(&names());
        let mut js = msg(&n, &ok, 1);
        js.name = big;
        js.position = vec![0.0; MAX_JOINTS + 1];
        assert_eq!(m.extract(&js).unwrap_err().reason, Reject::TooLarge);
        let now = Time {
            sec: 100,
            nanosec: 0,
        };
        assert_eq!(
            m.extract_at(&msg(&n, &ok, 102), Some(now), 1.0)
                .unwrap_err()
                .reason,
            Reject::FutureStamp
        );
        // The future stamp did not become the floor.
        assert!(m.extract_at(&msg(&n, &ok, 100), Some(now), 1.0).is_ok());
        // A loop back to 10: rejected until CLOCK_RESET_AFTER ordered stamps, then followed.
        for k in 0..CLOCK_RESET_AFTER - 1 {
            assert_eq!(
                m.extract(&msg(&n, &ok, 10 + k as i32)).unwrap_err().reason,
                Reject::BackwardStamp
            );
        }
        assert_eq!(m.stamps.resets, 0);
        assert!(m
            .extract(&msg(&n, &ok, 10 + CLOCK_RESET_AFTER as i32))
            .is_ok());
        assert_eq!(m.stamps.resets, 1);
        assert!(m.extract(&msg(&n, &ok, 99)).is_ok());
        // A single reordered message never resets: the run restarts when stamps disorder.
        for k in 0..3 * CLOCK_RESET_AFTER {
            let sec = if k % 2 == 0 { 50 } else { 40 };
            assert!(m.extract(&msg(&n, &ok, sec)).is_err());
        }
        assert_eq!(m.stamps.resets, 1);
    }

    #[test]
    fn bad_configuration_is_an_error() {
        assert!(JointMatcher::new(&names()[..5]).is_err());
        let mut n = names();
        n[3] = "theta0".into();
        assert!(JointMatcher::new(&n).is_err());
    }

    #[test]
    fn reference_points() {
        let mut c = ReferenceChecker::new("base");
        let mut p = PointStamped {
            header: Header {
                stamp: Time { sec: 3, nanosec: 1 },
                frame_id: "tool".into(),
            },
            point: Default::default(),
        };
        assert_eq!(c.check(&p).unwrap_err().reason, Reject::WrongFrame);
        p.header.frame_id = "base".into();
        p.point.y = f64::INFINITY;
        assert_eq!(c.check(&p).unwrap_err().reason, Reject::NonFinite);
        p.point.y = 0.5;
        assert_eq!(c.check(&p).unwrap().1, Vector3::new(0.0, 0.5, 0.0));
    }
}
