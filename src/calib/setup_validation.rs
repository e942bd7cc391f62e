//! Cross-validation of a set-up calibration ([`super::calibrate_setup`]): how well the
//! calibrated arm predicts observations it was not fitted to, with the instrument's pose,
//! the seats' positions and the bar lengths handled as a metrologist would.
//!
//! The observations are split into units that are left out whole: each control point, each
//! cone seat (all its touches: a seat's position is an unknown of the fit, so leaving out
//! single touches would still fit the seat) and each bar placement. Unit u goes to fold
//! u mod k, k = min(units, [`super::Options::folds`]), units taken in the order points,
//! seats, bars. Each fold is predicted by a set-up calibration on the others; the held-out
//! residuals (m) are
//! - a control point: |FK(q) − (R·p + t)| with the fold's registration (or p itself in the
//!   base frame);
//! - a seat: |FK(qᵢ) − mean of the seat's touches| for each touch (the seat's own position
//!   is unknown to the fold, so its spread is what can be predicted);
//! - a bar placement: | |FK(q_a) − FK(q_b)| − L |.
//!
//! The cross-validated RMS is the RMS of all held-out residuals. When a fold cannot be
//! calibrated (too few observations left for the unknowns), cross-validation is skipped
//! and says so.

use super::setup::{self, Problem, Setup};
use super::{Options, Progress, Stage};
use crate::calfile::CalibrationFile;
use crate::model;
use crate::observation::{BarPlacement, ControlPoint, SeatTouch};
use nalgebra::Vector3;

/// The cross-validated RMS (m) and the number of folds, or `None` when it was skipped
/// (fewer than two folds asked for or possible, or a fold that cannot be calibrated).
/// `Err` only when the progress callback cancelled the calibration.
pub(crate) fn cross_validate(
    nominal: &CalibrationFile,
    observations: &Setup<'_>,
    opts: &Options,
    progress: &mut dyn FnMut(&Progress) -> bool,
) -> crate::error::Result<Option<(f64, usize)>> {
    let (seat_labels, _) = crate::observation::seats_of(observations.seats);
    let (n_points, n_seats) = (observations.points.len(), seat_labels.len());
    let units = n_points + n_seats + observations.bars.len();
    let folds = opts.folds.min(units);
    if opts.folds < 2 || folds < 2 {
        return Ok(None);
    }
    let fold_of_seat = |label: &str| {
        seat_labels
            .iter()
            .position(|s| *s == label)
            .map(|i| (n_points + i) % folds)
    };
    let mut sum_sq = 0.0;
    let mut count = 0usize;
    for f in 0..folds {
        let points: Vec<ControlPoint> = (0..n_points)
            .filter(|i| i % folds != f)
            .map(|i| observations.points[i])
            .collect();
        let seats: Vec<SeatTouch> = observations
            .seats
            .iter()
            .filter(|t| fold_of_seat(&t.seat) != Some(f))
            .cloned()
            .collect();
        let bars: Vec<BarPlacement> = (0..observations.bars.len())
            .filter(|i| (n_points + n_seats + i) % folds != f)
            .map(|i| observations.bars[i])
            .collect();
        let train = Setup {
            points: &points,
            register: observations.register,
            seats: &seats,
            bars: &bars,
        };
        let mut on_step = |p: &Progress| {
            progress(&Progress {
                stage: Stage::Validation { fold: f + 1, folds },
                ..*p
            })
        };
        let fitted = Problem::new(train).and_then(|mut problem| {
            let fit = setup::solve(&nominal.params, &mut problem, opts, &mut on_step)?;
            Ok((Problem::params(&fit.x), problem.registration(&fit.x)))
        });
        let (params, registration) = match fitted {
            Ok(v) => v,
            Err(crate::Error::Cancelled) => return Err(crate::Error::Cancelled),
            Err(e) => {
                log::warn!("cross-validation skipped: fold {} of {folds}: {e}", f + 1);
                return Ok(None);
            }
        };
        for i in (0..n_points).filter(|i| i % folds == f) {
            let p = &observations.points[i];
            let reference = match &registration {
                Some(r) => r.to_base(&p.reference),
                None => p.reference,
            };
            sum_sq += (model::position(&params, &p.joints) - reference).norm_squared();
            count += 1;
        }
        for (s, label) in seat_labels.iter().enumerate() {
            if (n_points + s) % folds != f {
                continue;
            }
            let at: Vec<Vector3<f64>> = observations
                .seats
                .iter()
                .filter(|t| t.seat == *label)
                .map(|t| model::position(&params, &t.joints))
                .collect();
            let mean = at.iter().sum::<Vector3<f64>>() / at.len() as f64;
            sum_sq += at.iter().map(|p| (p - mean).norm_squared()).sum::<f64>();
            count += at.len();
        }
        for (i, b) in observations.bars.iter().enumerate() {
            if (n_points + n_seats + i) % folds != f {
                continue;
            }
            let e =
                (model::position(&params, &b.a) - model::position(&params, &b.b)).norm() - b.length;
            sum_sq += e * e;
            count += 1;
        }
    }
    Ok((count > 0).then(|| ((sum_sq / count as f64).sqrt(), folds)))
}
