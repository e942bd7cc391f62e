//! Outliers of a set-up calibration ([`super::calibrate_setup`]), judged per kind: a
//! control point, a cone-seat touch (a probe not seated, a chip in the cone) or a bar
//! placement whose residual stands out from the others of its kind.
//!
//! After the fit, each kind's robust scale is σ = max(1.4826 · median|e|, floor) over its
//! residual coordinates (three per point or touch, one length error per placement). A
//! touch's residual is taken from its seat's coordinate-wise median, not from the fitted
//! seat position: the seat's position is an unknown of the fit that a bad touch drags
//! along, which would put every touch of that seat off by a share of the error. An
//! observation whose residual norm exceeds `outlier_threshold · σ` is flagged, at most
//! `max_outlier_fraction` of its kind (the largest first). Unless outliers are kept, the
//! flagged observations are left out and the set-up is fitted once more; if the rest
//! cannot be fitted (a seat left with one touch, too little for the unknowns), nothing is
//! left out and the log says why.

use super::procedure::{median, median_abs};
use super::setup::{Problem, Setup};
use super::Options;
use crate::model;
use crate::observation::{BarPlacement, ControlPoint, SeatTouch};
use nalgebra::{DVector, Vector3};

/// The flagged observations, as indices in the order points, touches, placements (the
/// order of [`Problem::norms`]).
pub(crate) fn flag(
    problem: &Problem<'_>,
    e: &DVector<f64>,
    all: &Setup<'_>,
    opts: &Options,
) -> Vec<usize> {
    let mut e = e.clone();
    let [_, touches, _] = problem.kind_ranges();
    recentre_on_seat_medians(&mut e, touches.start, all.seats);
    let norms = problem.norms(&e);
    let mut out = Vec::new();
    let mut first = 0;
    for (k, range) in problem.kind_ranges().into_iter().enumerate() {
        let per = if k == 2 { 1 } else { 3 };
        let n = range.len() / per;
        if n == 0 {
            continue;
        }
        let mut coords: Vec<f64> = e.rows(range.start, range.len()).iter().copied().collect();
        let sigma = (1.4826 * median_abs(&mut coords)).max(opts.outlier_scale_floor);
        let limit = opts.outlier_threshold * sigma;
        let mut flagged: Vec<usize> = (first..first + n).filter(|&i| norms[i] > limit).collect();
        flagged.sort_by(|&a, &b| norms[b].total_cmp(&norms[a]));
        flagged.truncate((opts.max_outlier_fraction * n as f64).floor() as usize);
        out.extend(flagged);
        first += n;
    }
    out.sort_unstable();
    out
}

/// Replaces each touch's residual (rows from `start`, three per touch, in `seats` order)
/// by its offset from the coordinate-wise median of its seat's residuals.
fn recentre_on_seat_medians(e: &mut DVector<f64>, start: usize, seats: &[SeatTouch]) {
    let (labels, seat_of) = crate::observation::seats_of(seats);
    for k in 0..labels.len() {
        let rows: Vec<usize> = (0..seats.len())
            .filter(|&i| seat_of[i] == k)
            .map(|i| start + 3 * i)
            .collect();
        for c in 0..3 {
            let mut v: Vec<f64> = rows.iter().map(|r| e[r + c]).collect();
            let median = median(&mut v);
            for r in &rows {
                e[r + c] -= median;
            }
        }
    }
}

/// The observations without the `flagged` ones (indices as from [`flag`]).
pub(crate) struct Kept {
    pub points: Vec<ControlPoint>,
    pub seats: Vec<SeatTouch>,
    pub bars: Vec<BarPlacement>,
}

impl Kept {
    pub(crate) fn new(all: &Setup<'_>, flagged: &[usize]) -> Kept {
        let out = |i: usize| flagged.binary_search(&i).is_ok();
        let (np, ns) = (all.points.len(), all.seats.len());
        Kept {
            points: (0..np)
                .filter(|&i| !out(i))
                .map(|i| all.points[i])
                .collect(),
            seats: (0..ns)
                .filter(|&i| !out(np + i))
                .map(|i| all.seats[i].clone())
                .collect(),
            bars: (0..all.bars.len())
                .filter(|&i| !out(np + ns + i))
                .map(|i| all.bars[i])
                .collect(),
        }
    }

    pub(crate) fn setup<'a>(&'a self, register: Option<&'a str>) -> Setup<'a> {
        Setup {
            points: &self.points,
            register,
            seats: &self.seats,
            bars: &self.bars,
        }
    }
}

/// Residual norms (m) of every observation of `all` under a fit of `fitted` with parameter
/// vector `x`: a point through the fit's registration, a touch against its seat's fitted
/// position (the mean of the seat's touches if the fit had none left of it), a placement's
/// length error.
pub(crate) fn norms_of_all(all: &Setup<'_>, fitted: &Problem<'_>, x: &DVector<f64>) -> Vec<f64> {
    let params = Problem::params(x);
    let registration = fitted.registration(x);
    let positions = fitted.seat_positions(x);
    let mut out = Vec::with_capacity(all.points.len() + all.seats.len() + all.bars.len());
    for p in all.points {
        let reference = match &registration {
            Some(r) => r.to_base(&p.reference),
            None => p.reference,
        };
        out.push((model::position(&params, &p.joints) - reference).norm());
    }
    for t in all.seats {
        let seat = match fitted.seat_labels.iter().position(|l| *l == t.seat) {
            Some(k) => positions[k],
            None => {
                let at: Vec<Vector3<f64>> = all
                    .seats
                    .iter()
                    .filter(|s| s.seat == t.seat)
                    .map(|s| model::position(&params, &s.joints))
                    .collect();
                at.iter().sum::<Vector3<f64>>() / at.len() as f64
            }
        };
        out.push((model::position(&params, &t.joints) - seat).norm());
    }
    for b in all.bars {
        let l = (model::position(&params, &b.a) - model::position(&params, &b.b)).norm();
        out.push((l - b.length).abs());
    }
    out
}
