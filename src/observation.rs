//! What a calibration (or a verification) learns from: observations of the probe made by
//! the arm at known joint readings. Angles rad, lengths m.
//!
//! - [`ControlPoint`]: joint readings with reference coordinates measured by an instrument
//!   (a laser tracker).
//! - [`SeatTouch`]: the probe ball resting in a cone seat; every touch of one seat puts the
//!   probe centre on the same (unknown) point.
//! - [`BarPlacement`]: the two ends of a calibrated ball bar touched in turn; the probe
//!   centres are the bar's length apart.
//! - [`SphereTouch`]: the probe touching a calibrated sphere; touches of one group share
//!   one articulation of the arm.
//!
//! `line` fields give the 1-based line of the CSV row an observation came from (0 when it
//! did not come from a file), so results can point back to the input.

use crate::params::Joints;
use nalgebra::Vector3;

/// Joint readings and the reference coordinates measured for them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlPoint {
    /// Encoder readings (rad).
    pub joints: Joints,
    /// Reference position in the base frame (m).
    pub reference: Vector3<f64>,
}

/// A touch of a cone seat: the probe centre is at the seat's (unknown) position.
#[derive(Debug, Clone, PartialEq)]
pub struct SeatTouch {
    /// The seat's label (any text; touches with the same label share one position).
    pub seat: String,
    /// Encoder readings (rad).
    pub joints: Joints,
    /// Line of the CSV row (0 if not from a file).
    pub line: usize,
}

/// The seats of `touches` (their labels) in order of first appearance, and for each
/// touch the index of its seat in that list.
pub fn seats_of(touches: &[SeatTouch]) -> (Vec<&str>, Vec<usize>) {
    let mut labels: Vec<&str> = Vec::new();
    let seat = touches
        .iter()
        .map(|t| match labels.iter().position(|l| *l == t.seat) {
            Some(k) => k,
            None => {
                labels.push(&t.seat);
                labels.len() - 1
            }
        })
        .collect();
    (labels, seat)
}

/// One placement of a ball bar: the joints with the probe in the nest at end `a` and at
/// end `b`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BarPlacement {
    /// The bar's calibrated length, centre to centre (m, positive).
    pub length: f64,
    /// Encoder readings at end `a` (rad).
    pub a: Joints,
    /// Encoder readings at end `b` (rad).
    pub b: Joints,
    /// Line of the CSV row (0 if not from a file).
    pub line: usize,
}

/// A touch of a calibrated sphere; the joints give the probe centre.
#[derive(Debug, Clone, PartialEq)]
pub struct SphereTouch {
    /// The articulation group (any text).
    pub group: String,
    /// Encoder readings (rad).
    pub joints: Joints,
    /// Line of the CSV row (0 if not from a file).
    pub line: usize,
}
