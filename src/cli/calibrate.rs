//! `armcmm calibrate`: a calibrated geometry from a nominal one and control points.

use super::report_svg;
use anyhow::{bail, Context};
use armcmm::calib::{calibrate, Method, Options, Progress, Report, Stage};
use armcmm::{csv, CalibrationFile, ControlPoint};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// Nominal geometry (calibration file, YAML); its `search_range` bounds `ga` and the
    /// starts of `default`.
    #[arg(long)]
    nominal: PathBuf,
    /// Control points CSV: theta0,theta1,alpha1,theta2,alpha2,theta3,x,y,z (rad, m).
    #[arg(long)]
    points: Option<PathBuf>,
    /// A recorded session (rosbag2 MCAP): JointState and reference PointStamped topics,
    /// paired into control points where the arm was still (report on stderr).
    #[arg(long)]
    bag: Option<PathBuf>,
    #[command(flatten)]
    pairing: super::points::BagPairingArgs,
    /// Method: default (multi-start + least-squares polish), ga (the paper's GA),
    /// gn (the paper's Gauss–Newton iteration), lm (Levenberg–Marquardt).
    #[arg(long, default_value = armcmm::defaults::CALIBRATION_METHOD)]
    method: Method,
    /// Seed of the random generator (ga, default): equal seeds give identical runs.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// GA: largest number of generations T_max.
    #[arg(long)]
    generations: Option<usize>,
    /// GA: population size n.
    #[arg(long)]
    population: Option<usize>,
    /// GA: stop threshold epsilon on the RMS error (m).
    #[arg(long)]
    threshold: Option<f64>,
    /// Keep points flagged as outliers in the fit (they are still reported).
    #[arg(long)]
    keep_outliers: bool,
    /// default: plain least squares, without reading the search ranges as a prior.
    #[arg(long)]
    no_prior: bool,
    /// Cross-validation folds (k = min(points, folds)); 0 disables.
    #[arg(long)]
    folds: Option<usize>,
    /// Where to write the calibrated file (atomically; never written if the calibration
    /// fails or is worse than the nominal geometry).
    #[arg(long)]
    output: PathBuf,
    /// Print one JSON object instead of the readable summary.
    #[arg(long)]
    json: bool,
    /// Write an SVG picture of the convergence and the per-point residuals.
    #[arg(long)]
    report: Option<PathBuf>,
}

/// The control points and a name for their source. Exactly one source must be given.
pub fn load_points(args: &Args) -> anyhow::Result<(Vec<ControlPoint>, String)> {
    let sources = usize::from(args.points.is_some()) + usize::from(args.bag.is_some());
    if sources != 1 {
        bail!("give exactly one source of control points (--points CSV or --bag MCAP)");
    }
    if let Some(path) = &args.bag {
        let pts = super::points::read_bag_points(path, &args.pairing)?;
        return Ok((pts, path.display().to_string()));
    }
    if let Some(path) = &args.points {
        let f = std::fs::File::open(path)
            .with_context(|| format!("{}: cannot open", path.display()))?;
        let name = path.display().to_string();
        let pts = csv::read_control_points(std::io::BufReader::new(f), &name)?;
        return Ok((pts, name));
    }
    bail!("no source of control points")
}

fn options(args: &Args) -> Options {
    let mut o = Options {
        method: args.method,
        seed: args.seed,
        keep_outliers: args.keep_outliers,
        prior: !args.no_prior,
        ..Options::default()
    };
    if let Some(g) = args.generations {
        o.generations = g;
    }
    if let Some(n) = args.population {
        o.population = n;
    }
    if let Some(t) = args.threshold {
        o.threshold = t;
    }
    if let Some(k) = args.folds {
        o.folds = k;
    }
    o
}

/// A progress bar on a terminal, hidden otherwise.
fn progress_bar() -> ProgressBar {
    if !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::with_draw_target(Some(1), ProgressDrawTarget::stderr());
    bar.set_style(
        ProgressStyle::with_template("{prefix:>14} [{bar:30}] {pos}/{len} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar
}

fn stage_name(s: Stage) -> String {
    match s {
        Stage::Fit => "fit".into(),
        Stage::Outliers { round } => format!("outliers {round}"),
        Stage::Validation { fold, folds } => format!("fold {fold}/{folds}"),
    }
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let nominal = CalibrationFile::read(&args.nominal)?;
    let (points, source) = load_points(&args)?;
    let opts = options(&args);
    let bar = progress_bar();
    let mut last_stage = None;
    let mut on_progress = |p: &Progress| {
        if !bar.is_hidden() {
            if last_stage != Some(p.stage) {
                last_stage = Some(p.stage);
                bar.set_prefix(stage_name(p.stage));
                bar.set_length(p.max_steps as u64);
            }
            bar.set_position(p.step as u64);
            bar.set_message(format!("E {:.4} mm", p.rms * 1e3));
        }
        true
    };
    let result = calibrate(&nominal, &points, &opts, &mut on_progress);
    bar.finish_and_clear();
    let report = result.with_context(|| format!("calibrating against {source}"))?;
    check_acceptable(&report)?;
    let cal = report.calibration_file(&nominal);
    cal.write_atomic(&args.output)?;
    if let Some(path) = &args.report {
        armcmm::calfile::write_atomic(path, report_svg::render(&report).as_bytes())?;
    }
    if args.json {
        let mut j = report.to_json();
        if let Some(obj) = j.as_object_mut() {
            obj.insert("output".into(), args.output.display().to_string().into());
            obj.insert("points_source".into(), source.clone().into());
        }
        println!("{j}");
    } else {
        print_summary(&report, &source, &args);
    }
    Ok(())
}

/// A calibration that fits or predicts worse than the nominal geometry is refused
/// ([`armcmm::calib::acceptance::improves_on_start`]).
fn check_acceptable(r: &Report) -> anyhow::Result<()> {
    armcmm::calib::acceptance::improves_on_start(r.into())
        .map_err(|why| anyhow::anyhow!("calibration rejected: {why} (--nominal); nothing written"))
}

fn mm(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.6e} m ({:.4} mm)", x * 1e3)
    } else {
        "n/a".into()
    }
}

fn print_summary(r: &Report, source: &str, args: &Args) {
    let id = &r.identifiability;
    println!(
        "calibration of {} with {} (method {}, seed {})",
        args.nominal.display(),
        source,
        r.method,
        r.seed
    );
    println!(
        "  points: {} given, {} used, {} outlier(s){}",
        r.points_total,
        r.points_used,
        r.outliers.len(),
        if r.outliers.is_empty() {
            String::new()
        } else {
            format!(
                " {:?} {}",
                r.outliers,
                if r.outliers_excluded {
                    "excluded"
                } else {
                    "kept"
                }
            )
        }
    );
    println!("  RMS before:          {}", mm(r.rms_before));
    println!("  RMS after:           {}", mm(r.rms_after));
    println!(
        "  RMS cross-validated: {}{}",
        mm(r.rms_validation),
        if r.folds > 0 {
            format!(" ({}-fold)", r.folds)
        } else {
            String::new()
        }
    );
    if r.generations > 0 {
        println!("  generations: {}", r.generations);
    } else {
        println!("  iterations: {}", r.iterations);
    }
    println!(
        "  evaluations: {} ({} with validation), {:.3} s, {}",
        r.evaluations,
        r.total_evaluations,
        r.elapsed_s,
        if r.converged {
            "converged"
        } else {
            "stopped at the step limit"
        }
    );
    println!(
        "  identifiable: rank {} of 24, condition number {:.3}, smallest singular value {:.3e}",
        id.rank, id.condition_number, id.smallest_singular_value
    );
    println!("  held at nominal: {}", r.unidentifiable.join(", "));
    println!("  wrote {}", args.output.display());
    if let Some(p) = &args.report {
        println!("  report {}", p.display());
    }
}
