//! One admission path: the same joint states and reference readings, good and bad, get the
//! same verdicts in the live session, from a bag (`armcmm points` / `calibrate --bag`) and
//! in replay (whose fast CDR path and serde path must agree), message by message where
//! the path shows it, and the same probe positions.

use crate::support::common;
use crate::support::live::*;
use armcmm::bag::{pair_bag, BagReader, BagWriteOptions, BagWriter, PairingTopics, Qos};
use armcmm::ingest::{AdmitOptions, Counts, Reject, ZeroStamp};
use armcmm::live::session::Input;
use armcmm::pairing::PairingConfig;
use armcmm::replay::replay_with;
use armcmm::ros::msgs::{JointState, PointStamped, Time};
use armcmm::JOINT_NAMES;

const MS: i64 = 1_000_000;
const T0: i64 = armcmm::sim::DEFAULT_START_NS;

enum Msg {
    Joints(JointState),
    Reference(PointStamped),
}

/// One message, its receive (log) time and the verdict every path must give it.
struct Case {
    log_ns: i64,
    msg: Msg,
    want: Option<Reject>,
}

fn names() -> Vec<String> {
    JOINT_NAMES.iter().map(|s| s.to_string()).collect()
}

/// A still arm at 100 Hz for 3 s with a reference reading every 250 ms, and among them
/// one of each kind of bad message, an equal stamp, an unnamed six-position message, a
/// zero stamp and messages matched by name in another order.
fn cases() -> Vec<Case> {
    let q = [0.3, -0.4, 1.1, 0.2, -0.7, 0.5];
    let mut out = Vec::new();
    let mut last_stamp = T0;
    for i in 0..300i64 {
        let t = T0 + i * 10 * MS;
        let log_ns = t + MS;
        let good = joint_state(t, &q);
        out.push(Case {
            log_ns,
            msg: Msg::Joints(good.clone()),
            want: None,
        });
        last_stamp = t;
        let bad = |f: &dyn Fn(&mut JointState), want: Option<Reject>| {
            let mut js = good.clone();
            f(&mut js);
            Case {
                log_ns: log_ns + 100_000,
                msg: Msg::Joints(js),
                want,
            }
        };
        match i {
            20 => out.push(bad(&|js| js.name.clear(), Some(Reject::MissingJoint))),
            30 => out.push(bad(&|_| {}, None)), // the same stamp again: accepted
            40 => out.push(bad(
                &|js| {
                    js.header.stamp = Time::from_nanos(t - 5 * MS).unwrap();
                },
                Some(Reject::BackwardStamp),
            )),
            50 => out.push(bad(
                &|js| {
                    js.name.truncate(5);
                    js.position.truncate(5);
                },
                Some(Reject::MissingJoint),
            )),
            60 => out.push(bad(
                &|js| {
                    js.name.push("theta1".into());
                    js.position.push(0.0);
                },
                Some(Reject::DuplicateJoint),
            )),
            70 => out.push(bad(
                &|js| js.position.push(0.0),
                Some(Reject::LengthMismatch),
            )),
            80 => out.push(bad(
                &|js| js.position[4] = f64::NAN,
                Some(Reject::NonFinite),
            )),
            90 => out.push(bad(
                &|js| {
                    js.name.extend((0..300).map(|k| format!("extra{k}")));
                    js.position.extend((0..300).map(|_| 0.0));
                },
                Some(Reject::TooLarge),
            )),
            100 => out.push(bad(
                &|js| js.header.stamp = Time::default(),
                Some(Reject::ZeroStamp),
            )),
            110 => out.push(bad(
                &|js| {
                    // Reordered with an extra joint, and velocities: matched by name.
                    js.name = vec!["gripper".into()];
                    js.name.extend(names().into_iter().rev());
                    js.position = vec![0.02];
                    js.position.extend(q.iter().rev());
                    js.velocity = vec![0.0; 7];
                    js.header.stamp = Time::from_nanos(t + 5 * MS).unwrap();
                },
                None,
            )),
            _ => {}
        }
        if i % 25 == 12 && i < 270 {
            let mut want = None;
            let mut r = reference(t - 3 * MS, "base_link", [0.5, 0.1, 0.2]);
            match i {
                37 => {
                    r.header.frame_id = "tracker".into();
                    want = Some(Reject::WrongFrame);
                }
                62 => {
                    r.point.y = f64::INFINITY;
                    want = Some(Reject::NonFinite);
                }
                87 => {
                    r.header.stamp = Time::from_nanos(T0).unwrap();
                    want = Some(Reject::BackwardStamp);
                }
                _ => {}
            }
            out.push(Case {
                log_ns: log_ns + 200_000,
                msg: Msg::Reference(r),
                want,
            });
        }
    }
    assert!(last_stamp > T0);
    out
}

fn write_bag(path: &std::path::Path, cases: &[Case]) {
    let mut w = BagWriter::create(path, &BagWriteOptions::default()).unwrap();
    let jt = w
        .add_topic::<JointState>("/joint_states", &Qos::reliable(10))
        .unwrap();
    let rt = w
        .add_topic::<PointStamped>("/reference_point", &Qos::reliable(10))
        .unwrap();
    for c in cases {
        match &c.msg {
            Msg::Joints(js) => w.write(jt, c.log_ns, js).unwrap(),
            Msg::Reference(p) => w.write(rt, c.log_ns, p).unwrap(),
        }
    }
    w.finish().unwrap();
}

fn expected(cases: &[Case], joints: bool) -> (u64, Counts) {
    let mut counts = Counts::default();
    let mut accepted = 0;
    for c in cases {
        if matches!(c.msg, Msg::Joints(_)) != joints {
            continue;
        }
        match c.want {
            Some(r) => counts.add(r),
            None => accepted += 1,
        }
    }
    (accepted, counts)
}

#[test]
fn the_same_messages_get_the_same_verdicts_live_from_a_bag_and_in_replay() {
    let cases = cases();
    let (joints_ok, joints_bad) = expected(&cases, true);
    let (refs_ok, refs_bad) = expected(&cases, false);
    assert_eq!(joints_bad.total(), 8);
    assert_eq!(refs_bad.total(), 3);

    // Live: message by message.
    let mut h = Harness::new("admission-live", &[]);
    for (k, c) in cases.iter().enumerate() {
        h.now_ns = c.log_ns;
        let before_pos = h.positions.len();
        let (before_j, before_r) = (
            h.session.joint_stats().rejected,
            h.session.reference_stats().rejected,
        );
        match &c.msg {
            Msg::Joints(js) => h.feed(Input::JointState(js)),
            Msg::Reference(p) => h.feed(Input::ReferencePoint(p)),
        }
        let (after_j, after_r) = (
            h.session.joint_stats().rejected,
            h.session.reference_stats().rejected,
        );
        let got = Reject::ALL
            .iter()
            .find(|r| {
                after_j[r.index()] + after_r[r.index()] > before_j[r.index()] + before_r[r.index()]
            })
            .copied();
        assert_eq!(got, c.want, "live, message {k}");
        if let Msg::Joints(_) = c.msg {
            assert_eq!(
                h.positions.len() - before_pos,
                usize::from(c.want.is_none())
            );
        }
    }
    h.wait(1.0);
    assert_eq!(h.session.joint_stats().accepted, joints_ok);
    assert_eq!(h.session.joint_stats().rejected, joints_bad.0);
    assert_eq!(h.session.reference_stats().accepted, refs_ok);
    assert_eq!(h.session.reference_stats().rejected, refs_bad.0);
    let live_pairing = h.session.pairing_report().clone();
    assert_eq!(live_pairing.references, refs_ok);
    assert_eq!(live_pairing.paired, refs_ok, "{live_pairing}");

    // The same messages in a bag, with the live zero-stamp rule.
    let dir = common::temp_dir("admission-bag");
    let bag_path = dir.join("same.mcap");
    write_bag(&bag_path, &cases);
    let bag = BagReader::open(&bag_path).unwrap();
    let live_rules = AdmitOptions {
        zero_stamp: ZeroStamp::Reject,
        ..AdmitOptions::offline()
    };
    let p = pair_bag(
        &bag,
        &PairingTopics::default(),
        &PairingConfig::default(),
        &live_rules,
    )
    .unwrap();
    assert!(p.scan.damage.is_empty(), "{:?}", p.scan.damage);
    assert_eq!(p.report.joint_samples, joints_ok);
    assert_eq!(p.report.joints_refused, joints_bad);
    assert_eq!(p.report.references, refs_ok);
    assert_eq!(p.report.references_refused, refs_bad);
    assert_eq!(p.report.paired, live_pairing.paired);
    assert_eq!(p.report.unpaired, live_pairing.unpaired);
    assert_eq!(
        armcmm::pairing::control_points(&p.outcomes),
        h.session.control_points(),
        "the bag's control points are the live session's"
    );

    // Replay: the same verdicts, and positions with the live stamps and values.
    let out_path = dir.join("probe.mcap");
    let mut w = BagWriter::create(&out_path, &BagWriteOptions::default()).unwrap();
    let cal = h.session.calibration().clone();
    let s = replay_with(
        &bag,
        &cal.params,
        "/joint_states",
        "base_link",
        &live_rules,
        Some((&mut w, "/probe/position")),
    )
    .unwrap();
    w.finish().unwrap();
    assert_eq!(s.positions, joints_ok);
    assert_eq!(s.refused, joints_bad);
    let out = BagReader::open(&out_path).unwrap();
    let mut replayed = Vec::new();
    let mut topic = armcmm::bag::TopicCheck::<PointStamped>::new("/probe/position");
    out.scan(|m| {
        if let Some(p) = topic.decode(&out, &m)? {
            replayed.push(p);
        }
        Ok(())
    })
    .unwrap();
    assert_eq!(replayed.len(), h.positions.len());
    for (a, b) in replayed.iter().zip(&h.positions) {
        assert_eq!(a.header.stamp, b.header.stamp);
        // Replay computes with the batch kernels (polynomial sin_cos, fused multiply-adds),
        // live with the scalar model: within 1e-15 m of each other (model::batch).
        let d = [
            a.point.x - b.point.x,
            a.point.y - b.point.y,
            a.point.z - b.point.z,
        ];
        assert!(
            d.iter().all(|d| d.abs() <= 1e-14),
            "replayed {a:?}, live {b:?}"
        );
    }

    // Offline by default, the one zero-stamped message takes its log time instead, in
    // both offline paths alike (and is reported).
    let offline = AdmitOptions::offline();
    let p = pair_bag(
        &bag,
        &PairingTopics::default(),
        &PairingConfig::default(),
        &offline,
    )
    .unwrap();
    assert_eq!(p.report.joint_samples, joints_ok + 1);
    assert_eq!(p.report.joints_refused.get(Reject::ZeroStamp), 0);
    assert_eq!(p.report.joints_refused.total(), joints_bad.total() - 1);
    assert!(p.scan.damage.iter().any(|d| d
        .to_string()
        .contains("1 messages have a zero header stamp")));
    let s = replay_with(
        &bag,
        &cal.params,
        "/joint_states",
        "base_link",
        &offline,
        None,
    )
    .unwrap();
    assert_eq!(s.positions, joints_ok + 1);
    assert_eq!(s.refused.total(), joints_bad.total() - 1);
}
