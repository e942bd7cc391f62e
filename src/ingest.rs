//! Checking live input before it reaches the model: a `sensor_msgs/JointState` becomes six
//! joint readings (matched by name, extra joints ignored, velocity and effort not looked
//! at), a reference `PointStamped` becomes a point in the base frame. Everything else is
//! rejected with a [`Reject`] reason, so no NaN and no stale or reordered stamp ever
//! reaches the output.

use crate::error::{Error, Result};
use crate::msgs::{JointState, PointStamped, Time};
use crate::params::{Joints, N_JOINTS};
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
}

impl Reject {
    /// Every reason, in a stable order (for counters and diagnostics).
    pub const ALL: [Reject; 7] = [
        Reject::MissingJoint,
        Reject::DuplicateJoint,
        Reject::LengthMismatch,
        Reject::NonFinite,
        Reject::ZeroStamp,
        Reject::BackwardStamp,
        Reject::WrongFrame,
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

/// Turns JointState messages into joint readings in model order.
#[derive(Debug, Clone)]
pub struct JointMatcher {
    wanted: [String; N_JOINTS],
    /// The last message's name list and the indices found in it (names rarely change).
    cache: Option<(Vec<String>, [usize; N_JOINTS])>,
    last_stamp: Option<Time>,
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
            last_stamp: None,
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
        check_stamp(msg.header.stamp, &mut self.last_stamp)?;
        Ok(q)
    }
}

fn check_stamp(stamp: Time, last: &mut Option<Time>) -> std::result::Result<(), Rejection> {
    if stamp == Time::default() {
        return Err(Rejection::new(Reject::ZeroStamp, "stamp is zero".into()));
    }
    if let Some(prev) = *last {
        if stamp < prev {
            return Err(Rejection::new(
                Reject::BackwardStamp,
                format!(
                    "stamp {}.{:09} is before the previous {}.{:09}",
                    stamp.sec, stamp.nanosec, prev.sec, prev.nanosec
                ),
            ));
        }
    }
    *last = Some(stamp);
    Ok(())
}

/// Checks reference points: expected frame, finite coordinates, stamps that do not go back.
#[derive(Debug, Clone)]
pub struct ReferenceChecker {
    frame: String,
    last_stamp: Option<Time>,
}

impl ReferenceChecker {
    /// Points must be in `frame` (the base frame).
    pub fn new(frame: &str) -> Self {
        ReferenceChecker {
            frame: frame.to_string(),
            last_stamp: None,
        }
    }

    /// The point (m) and its stamp, or why it cannot be used.
    pub fn check(
        &mut self,
        msg: &PointStamped,
    ) -> std::result::Result<(Time, Vector3<f64>), Rejection> {
        if msg.header.frame_id != self.frame {
            return Err(Rejection::new(
                Reject::WrongFrame,
                format!(
                    "reference point in frame `{}`, expected `{}`",
                    msg.header.frame_id, self.frame
                ),
            ));
        }
        let p = Vector3::new(msg.point.x, msg.point.y, msg.point.z);
        if !p.iter().all(|v| v.is_finite()) {
            return Err(Rejection::new(
                Reject::NonFinite,
                format!("reference point ({}, {}, {})", p.x, p.y, p.z),
            ));
        }
        check_stamp(msg.header.stamp, &mut self.last_stamp)?;
        Ok((msg.header.stamp, p))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msgs::Header;
    use crate::params::JOINT_NAMES;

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
