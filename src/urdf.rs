//! The arm as a URDF kinematic tree, for robot_state_publisher and RViz, and the probe
//! frame's pose (position and orientation) it gives.
//!
//! The pair-unit chain of [`crate::model`] becomes six revolute joints in encoder order
//! (theta0, theta1, alpha1, theta2, alpha2, theta3, named as the node's `joint_names`) and
//! one fixed joint to the probe frame. Every zero offset is folded into a joint origin: a
//! rotation about a joint's own axis commutes with the joint's motion, so `Rot(Z, q + off)`
//! is the origin's `Rot(Z, off)` then the joint's `Rot(Z, q)`. Each origin is a single
//! rotation about one axis (or, once, the base's fixed axis swap), so it is written exactly
//! as `rpy` without a matrix-to-angles conversion near a singularity:
//!
//! | joint | origin `xyz` (m) | origin `rpy` (rad) | axis |
//! |---|---|---|---|
//! | theta0 | (0, 0, a0) | (0, 0, theta_offset0) | z |
//! | theta1 | (d1 - r0, r1, 0) | (0, -pi/2, pi) | z |
//! | alpha1 | Rot(Z, theta_offset1) (a1, -s1, 0) | (alpha_offset1, 0, theta_offset1) | x |
//! | theta2 | (0, -r2, d2) | (0, 0, 0) | z |
//! | alpha2 | Rot(Z, theta_offset2) (a2, -s2, 0) | (alpha_offset2, 0, theta_offset2) | x |
//! | theta3 | (0, -r3, d3) | (0, 0, 0) | z |
//! | probe (fixed) | Rot(Z, theta_offset3) (a3, -s3, 0) | (0, 0, theta_offset3) | |
//!
//! The link after alpha1 is the model's frame 1, after alpha2 frame 2, and the probe link
//! is frame 3 (origin at the probe tip, X along the last link's centre line, Z along the
//! last joint's axis; `alpha3 = 0` as the model defines it, so `alpha_offset3` and, as in
//! the position, `d0` and `s0` do not appear). URDF `rpy` is fixed-axis roll-pitch-yaw:
//! `R = Rot(Z, yaw) Rot(Y, pitch) Rot(X, roll)`.

use crate::error::{Error, Result};
use crate::params::{JointLimits, Joints, Params, N_JOINTS};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use std::f64::consts::{FRAC_PI_2, PI};
use std::fmt::Write as _;

/// The axis a revolute joint turns about, in its own frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Axis {
    X,
    Z,
}

/// A joint's origin: the transform from its parent link's frame to the joint frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Origin {
    /// Translation (m).
    pub xyz: [f64; 3],
    /// Fixed-axis roll, pitch, yaw (rad).
    pub rpy: [f64; 3],
}

impl Origin {
    /// The origin as an isometry.
    pub fn isometry(&self) -> Isometry3<f64> {
        let [r, p, y] = self.rpy;
        Isometry3::from_parts(
            Translation3::new(self.xyz[0], self.xyz[1], self.xyz[2]),
            UnitQuaternion::from_euler_angles(r, p, y),
        )
    }
}

/// The arm's kinematic tree: six revolute joints in encoder order, then the probe.
#[derive(Debug, Clone, PartialEq)]
pub struct Chain {
    /// Origins and axes of the revolute joints, encoder order.
    pub joints: [(Origin, Axis); N_JOINTS],
    /// Origin of the fixed joint from the last link to the probe frame.
    pub probe: Origin,
}

/// `Rot(Z, angle) · (x, y, 0)`.
fn rot_z_xy(angle: f64, x: f64, y: f64) -> [f64; 3] {
    let (s, c) = angle.sin_cos();
    [c * x - s * y, s * x + c * y, 0.0]
}

impl Chain {
    /// The tree of the arm with parameters `p`.
    pub fn new(p: &Params) -> Chain {
        let o = |xyz: [f64; 3], rpy: [f64; 3]| Origin { xyz, rpy };
        let (t, a) = (|i| p.theta_offset(i), |i| p.alpha_offset(i));
        Chain {
            joints: [
                (o([0.0, 0.0, p.a(0)], [0.0, 0.0, t(0)]), Axis::Z),
                // T0's fixed part: Trans(-r0, 0, 0) and the axis swap (x, y, z) -> (z, -y, x),
                // then the next unit's Trans(0, -r1, d1).
                (
                    o([p.d(1) - p.r(0), p.r(1), 0.0], [0.0, -FRAC_PI_2, PI]),
                    Axis::Z,
                ),
                (
                    o(rot_z_xy(t(1), p.a(1), -p.s(1)), [a(1), 0.0, t(1)]),
                    Axis::X,
                ),
                (o([0.0, -p.r(2), p.d(2)], [0.0, 0.0, 0.0]), Axis::Z),
                (
                    o(rot_z_xy(t(2), p.a(2), -p.s(2)), [a(2), 0.0, t(2)]),
                    Axis::X,
                ),
                (o([0.0, -p.r(3), p.d(3)], [0.0, 0.0, 0.0]), Axis::Z),
            ],
            probe: o(rot_z_xy(t(3), p.a(3), -p.s(3)), [0.0, 0.0, t(3)]),
        }
    }

    /// The probe frame in the base frame for encoder readings `q` (rad): its origin is the
    /// probe tip (equal to [`crate::model::position`] to rounding, ~1e-16 m), its rotation
    /// the frame's orientation.
    pub fn probe_pose(&self, q: &Joints) -> Isometry3<f64> {
        let mut t = Isometry3::identity();
        for ((origin, axis), qi) in self.joints.iter().zip(q) {
            let turn = match axis {
                Axis::X => UnitQuaternion::from_axis_angle(&Vector3::x_axis(), *qi),
                Axis::Z => UnitQuaternion::from_axis_angle(&Vector3::z_axis(), *qi),
            };
            t = t * origin.isometry() * turn;
        }
        t * self.probe.isometry()
    }
}

/// The names a URDF of the arm uses.
#[derive(Debug, Clone, PartialEq)]
pub struct UrdfNames {
    /// `<robot name>`.
    pub robot: String,
    /// The root link (the node's `base_frame`).
    pub base_frame: String,
    /// The last link (the node's `probe_frame`).
    pub probe_frame: String,
    /// The six revolute joints, encoder order (the node's `joint_names`).
    pub joint_names: Vec<String>,
}

/// The robot name for a calibration: its `arm_id` metadata, else `armcmm`.
pub fn robot_name(cal: &crate::CalibrationFile) -> String {
    match cal.metadata.get("arm_id") {
        Some(serde_norway::Value::String(s)) if !s.is_empty() => s.clone(),
        Some(serde_norway::Value::Number(n)) => n.to_string(),
        _ => "armcmm".into(),
    }
}

/// XML attribute text.
fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
        .replace('\'', "&apos;")
}

fn triple(v: [f64; 3]) -> String {
    // `{:?}` prints the shortest text that reads back as the same f64.
    format!("{:?} {:?} {:?}", v[0], v[1], v[2])
}

/// Tube radius of the links drawn in RViz (m).
const TUBE_RADIUS: f64 = 0.02;
/// Radius of the probe ball drawn in RViz (m).
const PROBE_RADIUS: f64 = 0.003;

/// A cylinder from a link's origin to `end` (the next joint's origin in the link frame).
fn tube(out: &mut String, end: [f64; 3]) {
    let v = Vector3::from(end);
    let len = v.norm();
    if len < 1e-6 {
        return;
    }
    let mid = [end[0] / 2.0, end[1] / 2.0, end[2] / 2.0];
    // Rot(Z, yaw) Rot(Y, pitch) maps the cylinder's z axis onto v.
    let pitch = v.xy().norm().atan2(v.z);
    let yaw = v.y.atan2(v.x);
    let _ = write!(
        out,
        "    <visual>\n      <origin xyz=\"{}\" rpy=\"0 {pitch:?} {yaw:?}\"/>\n      \
         <geometry><cylinder radius=\"{TUBE_RADIUS}\" length=\"{len:?}\"/></geometry>\n      \
         <material name=\"armcmm_grey\"/>\n    </visual>\n",
        triple(mid)
    );
}

/// The URDF of the arm with parameters `p` and encoder ranges `limits` (the joints'
/// `<limit lower upper>`, rad; see the module documentation for the tree). `source` (e.g.
/// the calibration file's path) is named in a comment.
pub fn to_urdf(
    p: &Params,
    limits: &JointLimits,
    names: &UrdfNames,
    source: &str,
) -> Result<String> {
    if names.joint_names.len() != N_JOINTS {
        return Err(Error::Invalid(format!(
            "URDF: {} joint names given, the arm has {N_JOINTS} (theta0, theta1, alpha1, theta2, alpha2, theta3)",
            names.joint_names.len()
        )));
    }
    let mut link_names: Vec<String> = vec![names.base_frame.clone()];
    link_names.extend(names.joint_names.iter().map(|j| format!("{j}_link")));
    link_names.push(names.probe_frame.clone());
    for (i, n) in link_names.iter().enumerate() {
        if n.is_empty() {
            return Err(Error::Invalid("URDF: empty link name".into()));
        }
        if link_names[..i].contains(n) || names.joint_names.iter().filter(|j| *j == n).count() > 1 {
            return Err(Error::Invalid(format!(
                "URDF: link `{n}` named twice (base_frame, probe_frame and `<joint>_link` must differ)"
            )));
        }
    }
    let chain = Chain::new(p);
    let mut s = String::new();
    let _ = write!(
        s,
        "<?xml version=\"1.0\"?>\n<!-- The calibrated arm ({}) as armcmm's pair-unit model: \
         six revolute joints in encoder order, zero offsets folded into the joint origins, \
         the probe frame at the probe tip. Metres, radians. -->\n\
         <robot name=\"{}\">\n  <material name=\"armcmm_grey\"><color rgba=\"0.6 0.6 0.65 1\"/></material>\n",
        source.replace("--", "- -"),
        escape(&names.robot)
    );
    let next_origin: Vec<[f64; 3]> = chain
        .joints
        .iter()
        .map(|(o, _)| o.xyz)
        .chain(std::iter::once(chain.probe.xyz))
        .collect();
    for (i, link) in link_names.iter().enumerate() {
        let _ = writeln!(s, "  <link name=\"{}\">", escape(link));
        if i < next_origin.len() {
            tube(&mut s, next_origin[i]);
        } else {
            let _ = write!(
                s,
                "    <visual>\n      <geometry><sphere radius=\"{PROBE_RADIUS}\"/></geometry>\n      \
                 <material name=\"armcmm_grey\"/>\n    </visual>\n"
            );
        }
        s.push_str("  </link>\n");
    }
    for (i, ((origin, axis), name)) in chain.joints.iter().zip(&names.joint_names).enumerate() {
        let axis = match axis {
            Axis::X => "1 0 0",
            Axis::Z => "0 0 1",
        };
        // A measuring arm is passive: no effort or velocity limits apply.
        let _ = write!(
            s,
            "  <joint name=\"{}\" type=\"revolute\">\n    <parent link=\"{}\"/>\n    \
             <child link=\"{}\"/>\n    <origin xyz=\"{}\" rpy=\"{}\"/>\n    <axis xyz=\"{axis}\"/>\n    \
             <limit lower=\"{:?}\" upper=\"{:?}\" effort=\"0\" velocity=\"0\"/>\n  </joint>\n",
            escape(name),
            escape(&link_names[i]),
            escape(&link_names[i + 1]),
            triple(origin.xyz),
            triple(origin.rpy),
            limits.0[i].0,
            limits.0[i].1,
        );
    }
    let _ = write!(
        s,
        "  <joint name=\"{}_joint\" type=\"fixed\">\n    <parent link=\"{}\"/>\n    \
         <child link=\"{}\"/>\n    <origin xyz=\"{}\" rpy=\"{}\"/>\n  </joint>\n</robot>\n",
        escape(&names.probe_frame),
        escape(&link_names[N_JOINTS]),
        escape(&names.probe_frame),
        triple(chain.probe.xyz),
        triple(chain.probe.rpy),
    );
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model;
    use nalgebra::Matrix4;
    use rand::{Rng, SeedableRng};

    /// Frame 3 by the 4x4 matrices of [`crate::model`] (alpha3 = 0).
    fn frame3_by_matrices(p: &Params, q: &Joints) -> Matrix4<f64> {
        #[rustfmt::skip]
        let unit = |r: f64, d: f64, th: f64, a: f64, s: f64, al: f64| {
            let (st, ct) = th.sin_cos();
            let (sa, ca) = al.sin_cos();
            Matrix4::new(
                ct, -st * ca, st * sa, a * ct + s * st,
                st, ct * ca, -ct * sa, a * st - s * ct - r,
                0.0, sa, ca, d,
                0.0, 0.0, 0.0, 1.0,
            )
        };
        let (s0, c0) = (q[0] + p.theta_offset(0)).sin_cos();
        #[rustfmt::skip]
        let base = Matrix4::new(
            0.0, s0, c0, -p.r(0) * c0,
            0.0, -c0, s0, -p.r(0) * s0,
            1.0, 0.0, 0.0, p.a(0),
            0.0, 0.0, 0.0, 1.0,
        );
        base * unit(
            p.r(1),
            p.d(1),
            q[1] + p.theta_offset(1),
            p.a(1),
            p.s(1),
            q[2] + p.alpha_offset(1),
        ) * unit(
            p.r(2),
            p.d(2),
            q[3] + p.theta_offset(2),
            p.a(2),
            p.s(2),
            q[4] + p.alpha_offset(2),
        ) * unit(
            p.r(3),
            p.d(3),
            q[5] + p.theta_offset(3),
            p.a(3),
            p.s(3),
            0.0,
        )
    }

    #[test]
    fn chain_is_the_model_frame_by_frame() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(4);
        for _ in 0..200 {
            let p = Params::from_array(std::array::from_fn(|i| {
                if i < 16 {
                    rng.gen_range(-0.4..0.4)
                } else {
                    rng.gen_range(-0.2..0.2)
                }
            }));
            let q: Joints = std::array::from_fn(|_| rng.gen_range(-PI..PI));
            let pose = Chain::new(&p).probe_pose(&q).to_homogeneous();
            let m = frame3_by_matrices(&p, &q);
            assert!((pose - m).amax() < 1e-14, "{pose} vs {m}");
            let tip = model::position(&p, &q);
            assert!((pose.fixed_view::<3, 1>(0, 3) - tip).amax() < 1e-14);
        }
    }

    #[test]
    fn urdf_names_are_checked() {
        let p = Params::from_array([0.1; 24]);
        let mut n = UrdfNames {
            robot: "arm".into(),
            base_frame: crate::defaults::BASE_FRAME.into(),
            probe_frame: crate::defaults::PROBE_FRAME.into(),
            joint_names: vec!["a".into(), "b".into()],
        };
        assert!(to_urdf(&p, &JointLimits::DEFAULT, &n, "x")
            .unwrap_err()
            .to_string()
            .contains("2 joint names"));
        n.joint_names = crate::JOINT_NAMES.iter().map(|s| s.to_string()).collect();
        n.probe_frame = "theta0_link".into();
        assert!(to_urdf(&p, &JointLimits::DEFAULT, &n, "x")
            .unwrap_err()
            .to_string()
            .contains("named twice"));
        n.probe_frame = "tip & \"ball\"".into();
        let u = to_urdf(&p, &JointLimits::DEFAULT, &n, "x").unwrap();
        assert!(
            u.contains("<child link=\"tip &amp; &quot;ball&quot;\"/>"),
            "{u}"
        );
    }
}
