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
