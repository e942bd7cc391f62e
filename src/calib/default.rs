//! The default method: a global multi-start over the search ranges, then an exact
//! Levenberg–Marquardt polish.
//!
//! Starts: the nominal geometry, plus `starts − 1` points of a randomly shifted Halton
//! sequence (Cranley–Patterson rotation seeded by `seed`) filling the box
//! `nominal ± search_range`, each projected onto the identifiable subspace. Every start
//! gets a short LM run (the model is smooth and mildly non-linear, so a few iterations
//! tell the basins apart); the best is polished to convergence. This keeps the GA's
//! robustness to a poor nominal (it searches the same ranges) with least squares'
//! exactness and cost: tens of evaluations instead of millions.

use super::lsq::{self, Local, LocalResult, LocalSettings};
use super::problem::Subspace;
use super::{HistoryPoint, Progress, Stage};
use crate::csv::ControlPoint;
use crate::error::{Error, Result};
use crate::params::{Params, N_PARAMS};
use nalgebra::DVector;
use rand::{Rng, SeedableRng};

/// LM iterations per start before the best start is polished.
const SCREEN_ITERATIONS: usize = 4;

/// The first 24 primes: Halton bases, one per parameter.
const PRIMES: [u64; N_PARAMS] = [
    2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47, 53, 59, 61, 67, 71, 73, 79, 83, 89,
];

/// Radical inverse of `i` in base `b`, in [0, 1).
fn radical_inverse(mut i: u64, b: u64) -> f64 {
    let inv = 1.0 / b as f64;
    let mut f = inv;
    let mut x = 0.0;
    while i > 0 {
        x += f * (i % b) as f64;
        i /= b;
        f *= inv;
    }
    x
}

/// Starting points in the box `nominal ± range`: nominal first, then shifted Halton points.
pub(crate) fn starts(
    nominal: &Params,
    range: &[f64; N_PARAMS],
    count: usize,
    seed: u64,
) -> Vec<Params> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let shift: [f64; N_PARAMS] = std::array::from_fn(|_| rng.gen::<f64>());
    let mut out = vec![*nominal];
    for k in 1..count as u64 {
        let p = std::array::from_fn(|i| {
            let u = (radical_inverse(k, PRIMES[i]) + shift[i]).fract();
            nominal.0[i] + range[i] * (2.0 * u - 1.0)
        });
        out.push(Params(p));
    }
    out
}

/// Runs the default method from the nominal geometry and the starts.
#[allow(clippy::too_many_arguments)]
pub(crate) fn run(
    sub: &Subspace,
    range: &[f64; N_PARAMS],
    points: &[ControlPoint],
    starts_count: usize,
    max_iterations: usize,
    seed: u64,
    stage: Stage,
    evaluations_before: u64,
    progress: &mut dyn FnMut(&Progress) -> bool,
) -> Result<LocalResult> {
    let mut evals = 0u64;
    let mut iterations = 0usize;
    let mut history: Vec<HistoryPoint> = Vec::new();
    let mut best: Option<LocalResult> = None;
    let mut best_rms = f64::INFINITY;
    let push = |history: &mut Vec<HistoryPoint>, h: &[HistoryPoint], best_rms: &mut f64| {
        for p in h {
            *best_rms = best_rms.min(p.rms);
            history.push(HistoryPoint {
                step: history.len(),
                evaluations: p.evaluations,
                rms: *best_rms,
            });
        }
    };
    for start in starts(&sub.nominal, range, starts_count.max(1), seed) {
        let z0: DVector<f64> = sub.project(&start);
        let r = lsq::solve(
            sub,
            points,
            z0,
            LocalSettings {
                method: Local::LevenbergMarquardt,
                max_iterations: SCREEN_ITERATIONS.min(max_iterations),
                initial_damping: lsq::COLD,
                stage,
                evaluations_before: evaluations_before + evals,
                progress,
            },
        )?;
        evals += r.evaluations;
        iterations += r.iterations;
        push(&mut history, &r.history, &mut best_rms);
        if best.as_ref().map_or(true, |b| r.cost < b.cost) {
            best = Some(r);
        }
    }
    let best = best.ok_or_else(|| Error::Calibration("no starting point".into()))?;
    let polish = lsq::solve(
        sub,
        points,
        best.z.clone(),
        LocalSettings {
            method: Local::LevenbergMarquardt,
            max_iterations,
            initial_damping: lsq::WARM,
            stage,
            evaluations_before: evaluations_before + evals,
            progress,
        },
    )?;
    evals += polish.evaluations;
    iterations += polish.iterations;
    push(&mut history, &polish.history, &mut best_rms);
    Ok(LocalResult {
        evaluations: evals,
        iterations,
        history,
        ..polish
    })
}
