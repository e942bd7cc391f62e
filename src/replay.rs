//! Replay: every JointState of a bag through the arm model, as `/probe/position`
//! PointStamped messages with the same stamps and log times, into a new bag (or only a
//! summary). Messages are admitted by [`crate::ingest`] as the node and `armcmm points`
//! admit them ([`AdmitOptions::offline`] by default: a zero stamp becomes the log time).

use crate::bag::{BagReader, BagWriter, Qos, ScanReport, TopicCheck};
use crate::error::Result;
use crate::ingest::{Admission, AdmitOptions, Counts};
use crate::model;
use crate::params::Params;
use crate::ros::msgs::{JointState, PointStamped, Time};
use nalgebra::Vector3;

/// zstd level of replay output: 1, the fastest (the positions of a session are few MB).
pub const REPLAY_ZSTD_LEVEL: u32 = 1;

/// Default output topic.
pub const PROBE_TOPIC: &str = crate::defaults::PROBE_TOPIC;

/// What a replay did.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplaySummary {
    /// JointState messages turned into positions.
    pub positions: u64,
    /// JointState messages refused by admission, by reason.
    pub refused: Counts,
    /// First and last stamp (ns) of the positions.
    pub stamp_span: Option<(i64, i64)>,
    /// Bounding box of the probe positions (m).
    pub min: Vector3<f64>,
    pub max: Vector3<f64>,
    /// The input read.
    pub scan: ScanReport,
}

/// Runs the JointState messages of `joint_topic` through `params`; with `output`, writes
/// each position on `output.1` (frame `frame`) with the input's stamp and log time.
/// Admission by [`AdmitOptions::offline`]; see [`replay_with`].
pub fn replay(
    bag: &BagReader,
    params: &Params,
    joint_topic: &str,
    frame: &str,
    output: Option<(&mut BagWriter, &str)>,
) -> Result<ReplaySummary> {
    replay_with(
        bag,
        params,
        joint_topic,
        frame,
        &AdmitOptions::offline(),
        output,
    )
}

/// As [`replay`], with the admission rules `admit` (the log time as the receive time).
pub fn replay_with(
    bag: &BagReader,
    params: &Params,
    joint_topic: &str,
    frame: &str,
    admit: &AdmitOptions,
    mut output: Option<(&mut BagWriter, &str)>,
) -> Result<ReplaySummary> {
    let mut admission = Admission::new(admit)?;
    let topic = match output.as_mut() {
        Some((w, t)) => Some(w.add_topic::<PointStamped>(t, &Qos::reliable(10))?),
        None => None,
    };
    let mut check = TopicCheck::<JointState>::new(joint_topic);
    let mut s = ReplaySummary {
        positions: 0,
        refused: Counts::default(),
        stamp_span: None,
        min: Vector3::repeat(f64::INFINITY),
        max: Vector3::repeat(f64::NEG_INFINITY),
        scan: ScanReport::default(),
    };
    let mut buf = Vec::with_capacity(64);
    let mut scan = bag.scan(|m| {
        if !check.accept(bag, &m)? {
            return Ok(());
        }
        let now =
            Time::from_nanos(i64::try_from(m.log_time_ns).unwrap_or(i64::MAX)).unwrap_or_default();
        // Fast path (allocation-free, little endian); serde for anything else, which also
        // says what is wrong with a bad message. Both give the same verdict.
        let verdict = match admission.joint_state_cdr(m.data, now) {
            Some(v) => {
                check.count_decoded();
                v
            }
            None => {
                let Some(js) = check.decode_accepted(&m) else {
                    return Ok(());
                };
                admission.joint_state(&js, now)
            }
        };
        let (stamp, q) = match verdict {
            Ok(r) => (r.stamp, r.joints),
            Err(e) => {
                s.refused.add(e.reason);
                return Ok(());
            }
        };
        let p = model::position(params, &q);
        let t = stamp.to_nanos();
        s.positions += 1;
        s.stamp_span = Some(match s.stamp_span {
            None => (t, t),
            Some((a, b)) => (a.min(t), b.max(t)),
        });
        s.min = s.min.inf(&p);
        s.max = s.max.sup(&p);
        if let (Some((w, _)), Some(id)) = (output.as_mut(), topic) {
            buf.clear();
            crate::ros::cdr_fast::encode_point_stamped(&mut buf, stamp, frame, [p.x, p.y, p.z]);
            let log = i64::try_from(m.log_time_ns).unwrap_or(i64::MAX);
            w.write_cdr(id, log, log, &buf)?;
        }
        Ok(())
    })?;
    check.finish(bag, &mut scan)?;
    s.scan = scan;
    Ok(s)
}
