//! The 24 parameters of the pair-unit model and the six encoder readings.
//!
//! Order (the paper's): d0..d3, r0..r3, s0..s3, a0..a3, theta_offset0..3, alpha_offset0..3.
//! Lengths are metres, angles radians.

use std::fmt;

/// Number of model parameters.
pub const N_PARAMS: usize = 24;
/// Number of encoders (joint readings).
pub const N_JOINTS: usize = 6;

/// Parameter names in the paper's order.
pub const PARAM_NAMES: [&str; N_PARAMS] = [
    "d0",
    "d1",
    "d2",
    "d3",
    "r0",
    "r1",
    "r2",
    "r3",
    "s0",
    "s1",
    "s2",
    "s3",
    "a0",
    "a1",
    "a2",
    "a3",
    "theta_offset0",
    "theta_offset1",
    "theta_offset2",
    "theta_offset3",
    "alpha_offset0",
    "alpha_offset1",
    "alpha_offset2",
    "alpha_offset3",
];

/// Encoder (joint) names in reading order.
pub const JOINT_NAMES: [&str; N_JOINTS] =
    ["theta0", "theta1", "alpha1", "theta2", "alpha2", "theta3"];

/// Index of the first parameter of each group in [`PARAM_NAMES`].
pub mod idx {
    /// Joint thickness d0..d3 (m).
    pub const D: usize = 0;
    /// Common-perpendicular length r0..r3 (m).
    pub const R: usize = 4;
    /// Common-perpendicular length s0..s3 (m).
    pub const S: usize = 8;
    /// Link length a0..a3 (m).
    pub const A: usize = 12;
    /// Joint-angle zero offsets theta_offset0..3 (rad).
    pub const THETA: usize = 16;
    /// Link-twist zero offsets alpha_offset0..3 (rad).
    pub const ALPHA: usize = 20;
}

/// What kind of quantity a parameter is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParamKind {
    /// A length in metres.
    Length,
    /// An angle in radians.
    Angle,
}

impl ParamKind {
    /// The kind of parameter `i` (paper order).
    pub fn of(i: usize) -> ParamKind {
        if i < idx::THETA {
            ParamKind::Length
        } else {
            ParamKind::Angle
        }
    }
}

/// Index of a parameter by name.
pub fn param_index(name: &str) -> Option<usize> {
    PARAM_NAMES.iter().position(|n| *n == name)
}

/// The 24 model parameters, in the paper's order (metres, radians).
#[derive(Clone, Copy, PartialEq)]
pub struct Params(pub [f64; N_PARAMS]);

impl Params {
    /// Parameters from an array in paper order.
    pub fn from_array(values: [f64; N_PARAMS]) -> Self {
        Params(values)
    }
    /// Parameters from a slice in paper order; `None` unless it has exactly 24 values.
    pub fn from_slice(values: &[f64]) -> Option<Self> {
        let arr: [f64; N_PARAMS] = values.try_into().ok()?;
        Some(Params(arr))
    }
    /// The values in paper order.
    pub fn as_array(&self) -> &[f64; N_PARAMS] {
        &self.0
    }
    /// Value by name.
    pub fn get(&self, name: &str) -> Option<f64> {
        param_index(name).map(|i| self.0[i])
    }
    /// Joint thickness d_i (m).
    pub fn d(&self, i: usize) -> f64 {
        self.0[idx::D + i]
    }
    /// Common perpendicular r_i (m).
    pub fn r(&self, i: usize) -> f64 {
        self.0[idx::R + i]
    }
    /// Common perpendicular s_i (m).
    pub fn s(&self, i: usize) -> f64 {
        self.0[idx::S + i]
    }
    /// Link length a_i (m).
    pub fn a(&self, i: usize) -> f64 {
        self.0[idx::A + i]
    }
    /// Joint-angle zero offset (rad).
    pub fn theta_offset(&self, i: usize) -> f64 {
        self.0[idx::THETA + i]
    }
    /// Link-twist zero offset (rad).
    pub fn alpha_offset(&self, i: usize) -> f64 {
        self.0[idx::ALPHA + i]
    }
}

impl fmt::Debug for Params {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut m = f.debug_map();
        for (n, v) in PARAM_NAMES.iter().zip(self.0.iter()) {
            m.entry(n, v);
        }
        m.finish()
    }
}

/// Six encoder readings (rad), in the order of [`JOINT_NAMES`].
pub type Joints = [f64; N_JOINTS];

/// The range of each encoder reading the arm can reach (rad), [`JOINT_NAMES`] order:
/// `(min, max)` with `min < max`.
///
/// A calibration file gives them under `joint_limits:` (`theta2: [-2.4, 2.4]`); a joint it
/// does not list keeps [`JointLimits::DEFAULT`]'s range. They bound the poses that touch
/// simulation, pose planning and the working-volume uncertainty consider.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits(pub [(f64, f64); N_JOINTS]);

impl JointLimits {
    /// The limits of a calibration file without `joint_limits:` (rad): the simulated
    /// operator's pose ranges, a typical 6-axis arm CMM's reach:
    /// theta0 ±2.9, theta1 ±1.4, alpha1 ±2.9, theta2 ±2.4, alpha2 ±2.9, theta3 ±2.0.
    pub const DEFAULT: JointLimits = JointLimits([
        (-2.9, 2.9), // theta0: base swivel
        (-1.4, 1.4), // theta1: shoulder
        (-2.9, 2.9), // alpha1: upper-arm twist
        (-2.4, 2.4), // theta2: elbow
        (-2.9, 2.9), // alpha2: forearm twist
        (-2.0, 2.0), // theta3: wrist
    ]);

    /// Checks one joint's range: finite, `min < max`, no wider than a full turn.
    pub fn check_range(name: &str, min: f64, max: f64) -> Result<(), String> {
        if !(min.is_finite() && max.is_finite()) {
            return Err(format!("`{name}`: limits must be finite numbers (rad)"));
        }
        if min >= max {
            return Err(format!(
                "`{name}`: the minimum ({min}) must be below the maximum ({max}) (rad)"
            ));
        }
        if max - min > 2.0 * std::f64::consts::PI + 1e-9 {
            return Err(format!(
                "`{name}`: the range [{min}, {max}] is wider than a full turn (2π rad)"
            ));
        }
        Ok(())
    }

    /// The range of joint `i` (rad).
    pub fn range(&self, i: usize) -> (f64, f64) {
        self.0[i]
    }

    /// Whether every reading of `q` is within its limits.
    pub fn contains(&self, q: &Joints) -> bool {
        q.iter()
            .zip(self.0.iter())
            .all(|(v, (lo, hi))| *v >= *lo && *v <= *hi)
    }
}

impl Default for JointLimits {
    fn default() -> Self {
        JointLimits::DEFAULT
    }
}

#[cfg(test)]
impl Params {
    /// A metre-sized arm with small angle offsets, for the unit tests.
    pub(crate) fn example() -> Params {
        Params([
            0.0, 0.06, 0.05, 0.04, 0.03, 0.045, 0.035, 0.025, 0.0, 0.04, 0.04, 0.025, 0.2, 0.6,
            0.55, 0.15, 0.01, -0.02, 0.03, 0.0, 0.0, 0.02, -0.01, 0.0,
        ])
    }
}
