//! `armcmm paper-table`: the paper's Table 1 reproduced on a simulated arm, beside the
//! default method on the same data.
//!
//! The simulated arm: true geometry = nominal + errors drawn uniformly within each
//! parameter's search range; 10 control points at poses drawn uniformly over every joint's
//! full circle; positions noise-free, or with uniform noise in [-0.5, 0.5] mm per
//! coordinate. The paper's GA runs with its settings (n = 100, Pc = 0.6, Pm = 0.03) and no
//! outlier rounds or cross-validation, so it is exactly the paper's algorithm; its best E
//! is read at the paper's generations. Held-out errors are against the true geometry on
//! 1000 fresh poses.

use anyhow::Context;
use armcmm::calib::{calibrate, rms, Method, Options, Progress, Stage};
use armcmm::{model, CalibrationFile, ControlPoint, Joints};
use rand::{Rng, SeedableRng};
use std::path::PathBuf;
use std::time::Instant;

#[derive(clap::Args)]
pub struct Args {
    /// Nominal geometry (its search ranges bound the truth's errors and the GA).
    #[arg(long)]
    nominal: Option<PathBuf>,
    /// Seed of the simulation and of the GA.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// GA generations (the paper's table goes to 40000).
    #[arg(long, default_value_t = 40_000, allow_hyphen_values = true, value_parser = super::at_least_one)]
    generations: usize,
    /// GA population size n.
    #[arg(long, default_value_t = 100, allow_hyphen_values = true, value_parser = super::at_least_one)]
    population: usize,
    /// Number of control points (the paper: 10; at least 7).
    #[arg(long, default_value_t = 10, allow_hyphen_values = true, value_parser = super::at_least_one)]
    points: usize,
    /// The truth's errors, as a fraction of each search half-width (0.5: about 1 mm and
    /// 0.5 degree with the default ranges, a realistic manufacturing error).
    #[arg(long, default_value_t = 0.5)]
    error_fraction: f64,
    /// Scale applied to the nominal file's search ranges (for the truth's errors, the GA
    /// and the default method's starts). The paper does not give its ranges; 0.25 (±0.5 mm,
    /// ±0.25° with the default ranges) gives the GA about the paper's pace; 1 is the file's
    /// own ranges, where the paper's GA stalls above 0.02 mm.
    #[arg(long, default_value_t = 0.25)]
    range_scale: f64,
}

/// The nominal geometry read when `--nominal` is not given (relative to the working
/// directory: the repository's shipped arm).
const DEFAULT_NOMINAL: &str = "bags/nominal.yaml";

/// Fewest control points the table is computed for: 3 m equations above the 18
/// identifiable combinations, with one point left out in cross-validation.
const MIN_POINTS: usize = 7;

/// The paper's Table 1: (noisy, generation, best E in mm); generation 22529 is where the
/// noise-free run reached epsilon = 0.02 mm.
const PAPER: [(bool, usize, f64); 8] = [
    (false, 2_000, 0.095878),
    (false, 10_000, 0.061898),
    (false, 20_000, 0.021427),
    (false, 22_529, 0.02),
    (true, 2_000, 0.355370),
    (true, 10_000, 0.342625),
    (true, 20_000, 0.341313),
    (true, 40_000, 0.341029),
];

/// Epsilon of the paper's noise-free run (m).
const EPSILON: f64 = 2e-5;

/// A simulated arm and its control points.
pub struct Simulation {
    /// Control points (noise-free or noisy).
    pub points: Vec<ControlPoint>,
    /// Noise-free fresh poses for held-out errors.
    pub holdout: Vec<ControlPoint>,
}

/// Builds the simulated arm: truth within the ranges, `m` poses, uniform noise of
/// half-width `noise` (m) per coordinate.
pub fn simulate(
    nominal: &CalibrationFile,
    fraction: f64,
    m: usize,
    noise: f64,
    seed: u64,
) -> Simulation {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let mut truth = nominal.params;
    for (v, r) in truth.0.iter_mut().zip(nominal.search_range.iter()) {
        if *r > 0.0 {
            *v += fraction * rng.gen_range(-*r..*r);
        }
    }
    let pose = |rng: &mut rand::rngs::StdRng| -> Joints {
        std::array::from_fn(|_| rng.gen_range(-std::f64::consts::PI..std::f64::consts::PI))
    };
    let points = (0..m)
        .map(|_| {
            let q = pose(&mut rng);
            let mut p = model::position(&truth, &q);
            if noise > 0.0 {
                for k in 0..3 {
                    p[k] += rng.gen_range(-noise..noise);
                }
            }
            ControlPoint {
                joints: q,
                reference: p,
            }
        })
        .collect();
    let holdout = (0..1000)
        .map(|_| {
            let q = pose(&mut rng);
            ControlPoint {
                joints: q,
                reference: model::position(&truth, &q),
            }
        })
        .collect();
    Simulation { points, holdout }
}

struct GaRun {
    /// Best E (m) after each generation (index = generation).
    e: Vec<f64>,
    first_below_eps: Option<usize>,
    holdout: f64,
    seconds: f64,
    evaluations: u64,
}

fn run_ga(nominal: &CalibrationFile, sim: &Simulation, args: &Args) -> anyhow::Result<GaRun> {
    let opts = Options {
        method: Method::Ga,
        seed: args.seed,
        generations: args.generations,
        population: args.population,
        threshold: 0.0,
        keep_outliers: true,
        folds: 0,
        ..Options::default()
    };
    let mut e = vec![f64::NAN; args.generations + 1];
    let mut first = None;
    let t = Instant::now();
    let r = calibrate(nominal, &sim.points, &opts, &mut |p: &Progress| {
        if p.stage == Stage::Fit && p.step < e.len() {
            e[p.step] = p.rms;
            if first.is_none() && p.rms < EPSILON {
                first = Some(p.step);
            }
        }
        true
    })?;
    Ok(GaRun {
        e,
        first_below_eps: first,
        holdout: rms(&r.params, &sim.holdout),
        seconds: t.elapsed().as_secs_f64(),
        evaluations: r.evaluations,
    })
}

pub fn run(args: Args) -> anyhow::Result<()> {
    if args.points < MIN_POINTS {
        anyhow::bail!(
            "--points {}: expected at least {MIN_POINTS} control points (3 equations each for the 18 identifiable combinations, with one left out for cross-validation)",
            args.points
        );
    }
    if !(args.range_scale > 0.0 && args.range_scale.is_finite()) {
        anyhow::bail!(
            "--range-scale {}: expected a number greater than 0",
            args.range_scale
        );
    }
    if !(args.error_fraction >= 0.0 && args.error_fraction.is_finite()) {
        anyhow::bail!(
            "--error-fraction {}: expected a number, 0 or more",
            args.error_fraction
        );
    }
    let path = args
        .nominal
        .clone()
        .unwrap_or_else(|| PathBuf::from(DEFAULT_NOMINAL));
    let mut nominal = super::read_geometry(&path, "--nominal").with_context(|| {
        format!(
            "paper-table needs a nominal geometry ({})",
            super::default_note(&path, "--nominal", args.nominal.is_some())
        )
    })?;
    for r in nominal.search_range.iter_mut() {
        *r *= args.range_scale;
    }
    println!(
        "Table 1 of the paper beside this implementation: {} control points, simulated arm (truth = nominal + uniform errors within {} of the search ranges, ranges {} x the file's), seed {}, GA n = {}, Pc = 0.6, Pm = 0.03.",
        args.points, args.error_fraction, args.range_scale, args.seed, args.population
    );
    println!(
        "E = RMS over the control points; held-out = RMS against the truth on 1000 fresh poses.\n"
    );
    println!("| data | generation | paper E (mm) | GA E (mm) |");
    println!("|---|---|---|---|");
    let mut summary = Vec::new();
    for (noisy, label) in [
        (false, "noise-free"),
        (true, "uniform noise [-0.5, 0.5] mm"),
    ] {
        let sim = simulate(
            &nominal,
            args.error_fraction,
            args.points,
            if noisy { 0.5e-3 } else { 0.0 },
            args.seed.wrapping_mul(2).wrapping_add(noisy as u64),
        );
        let ga = run_ga(&nominal, &sim, &args)?;
        let mut rows: Vec<(usize, Option<f64>)> = PAPER
            .iter()
            .filter(|r| r.0 == noisy)
            .map(|r| (r.1, Some(r.2)))
            .collect();
        for generation in [30_000usize, 40_000] {
            if !rows.iter().any(|r| r.0 == generation) {
                rows.push((generation, None));
            }
        }
        rows.sort_by_key(|r| r.0);
        for (generation, paper) in rows {
            let paper_text = paper.map_or("-".to_string(), |v| v.to_string());
            if !noisy && generation == 22_529 {
                let ours = ga.first_below_eps.map_or(
                    format!("not within {} generations", args.generations),
                    |g| format!("reached ε = 0.02 at generation {g}"),
                );
                println!(
                    "| {label} | {generation} (paper: reached ε = 0.02) | {paper_text} | {ours} |"
                );
                continue;
            }
            let Some(v) = ga.e.get(generation).filter(|v| v.is_finite()) else {
                continue;
            };
            println!("| {label} | {generation} | {paper_text} | {:.6} |", v * 1e3);
        }
        let t = Instant::now();
        let d = calibrate(
            &nominal,
            &sim.points,
            &Options {
                seed: args.seed,
                ..Options::default()
            },
            &mut |_| true,
        )?;
        let secs = t.elapsed().as_secs_f64();
        summary.push(format!(
            "{label}: paper GA {} generations: E {:.6} mm, held-out {:.6} mm, {} evaluations, {:.2} s | default: E {:.6} mm, cross-validated {:.6} mm, held-out {:.6} mm, {} evaluations ({} with validation), {:.4} s | nominal held-out {:.6} mm",
            ga.e.len() - 1,
            ga.e.last().copied().unwrap_or(f64::NAN) * 1e3,
            ga.holdout * 1e3,
            ga.evaluations,
            ga.seconds,
            d.rms_after * 1e3,
            d.rms_validation * 1e3,
            rms(&d.params, &sim.holdout) * 1e3,
            d.evaluations,
            d.total_evaluations,
            secs,
            rms(&nominal.params, &sim.holdout) * 1e3,
        ));
    }
    println!();
    for s in summary {
        println!("- {s}");
    }
    Ok(())
}
