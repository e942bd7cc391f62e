//! Calibration benchmarks (a bench binary, `harness = false`): every figure is compared
//! with a baseline measured in the same run.
//!
//! 1. The paper's noise-free setup (10 control points): model evaluations and time for the
//!    paper's GA to reach epsilon = 0.02 mm, against the default method (first point of its
//!    convergence history below epsilon, and its whole run).
//! 2. Calibration time for 10, 100 and 1000 noisy points (default, lm, gn; with and without
//!    cross-validation).
//! 3. The whole `armcmm calibrate` process on a 100-noisy-point file against a vectorised
//!    numpy + scipy `least_squares` fit of the same model on the same file (the fit alone,
//!    timed inside Python; best and median of 31 each).
//! 4. Set-ups against the independent reference `tests/scipy_setup.py` on the same data:
//!    a registered calibration of 100 tracker points (tracker 2 m away, turned 30°) and a
//!    cone-seat + ball-bar calibration of 100 touches (10 seats × 10) and 10 bar
//!    placements. `calibrate_setup` in-process (with the reference's σ, and with σ
//!    estimated as the CLI does) and the whole `armcmm calibrate` process against scipy's
//!    `least_squares` fit alone (timed inside Python); best and median of 21 each.
//!
//! Run: `cargo bench --bench calibration` (needs `target/release/armcmm`, built by
//! `cargo build --release`, and ARMCMM_PYTHON or `.ci/venv/bin/python` with numpy+scipy).

use armcmm::calib::{calibrate, calibrate_setup, Method, Options, Setup, Sigmas};
use armcmm::sim::touch;
use armcmm::{model, CalibrationFile, ControlPoint, Joints, Params};
use nalgebra::{Rotation3, Vector3};
use rand::{Rng, SeedableRng};
use std::path::{Path, PathBuf};
use std::time::Instant;

#[path = "../tests/support/calib.rs"]
mod calib;
use calib::{frame_free, write_bars, write_seats};

const EPSILON: f64 = 2e-5;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn truth(nom: &CalibrationFile, seed: u64) -> Params {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let mut p = nom.params;
    for (v, r) in p.0.iter_mut().zip(nom.search_range.iter()) {
        *v += 0.5 * r * rng.gen_range(-1.0..1.0);
    }
    p
}

fn points(t: &Params, m: usize, noise: f64, seed: u64) -> Vec<ControlPoint> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    (0..m)
        .map(|_| {
            let q: Joints = std::array::from_fn(|_| rng.gen_range(-3.1..3.1));
            let mut p = model::position(t, &q);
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
        .collect()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn time_calibration(nom: &CalibrationFile, pts: &[ControlPoint], opts: &Options) -> (f64, u64) {
    let reps = if pts.len() >= 1000 { 5 } else { 21 };
    let mut times = Vec::new();
    let mut evals = 0;
    for _ in 0..reps {
        let t = Instant::now();
        let r = calibrate(nom, pts, opts, &mut |_| true).expect("calibrates");
        times.push(t.elapsed().as_secs_f64());
        evals = r.total_evaluations;
    }
    (median(times), evals)
}

fn paper_setup(nom: &CalibrationFile) {
    println!("## 1. Reaching epsilon = 0.02 mm on the paper's noise-free setup (10 points)\n");
    println!("Search ranges scaled by `range scale` (1 = the file's ±2 mm, ±1°); truth errors within half of them.\n");
    println!("| range scale | seed | GA generations | GA evaluations | GA time (s) | default evaluations to eps | default evaluations (whole fit) | default time (s, fit + 10-fold CV) | evaluations ratio | time ratio |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    let mut ratios = Vec::new();
    for (scale, seed) in [(0.25, 2u64), (0.25, 3), (0.25, 4), (1.0, 2)] {
        let mut nom = nom.clone();
        for r in nom.search_range.iter_mut() {
            *r *= scale;
        }
        let nom = &nom;
        let t = truth(nom, seed);
        let pts = points(&t, 10, 0.0, seed + 100);
        let ga_opts = Options {
            method: Method::Ga,
            generations: 60_000,
            threshold: EPSILON,
            folds: 0,
            keep_outliers: true,
            seed,
            ..Options::default()
        };
        let t0 = Instant::now();
        let ga = calibrate(nom, &pts, &ga_opts, &mut |_| true).expect("GA");
        let ga_s = t0.elapsed().as_secs_f64();
        let d_opts = Options {
            seed,
            ..Options::default()
        };
        let (d_s, _) = time_calibration(nom, &pts, &d_opts);
        let d = calibrate(nom, &pts, &d_opts, &mut |_| true).expect("default");
        let to_eps = d
            .history
            .iter()
            .find(|h| h.rms < EPSILON)
            .map(|h| h.evaluations)
            .unwrap_or(d.evaluations);
        let reached = if ga.converged {
            String::new()
        } else {
            " (not reached: lower bound)".into()
        };
        let ratio = ga.evaluations as f64 / to_eps as f64;
        if ga.converged {
            ratios.push(ratio);
        }
        println!(
            "| {scale} | {seed} | {}{reached} | {} | {:.2} | {} | {} | {:.5} | {:.0}x | {:.0}x |",
            ga.generations,
            ga.evaluations,
            ga_s,
            to_eps,
            d.evaluations,
            d_s,
            ratio,
            ga_s / d_s
        );
    }
    println!(
        "\nMedian evaluations ratio (GA / default to epsilon) where the GA reached epsilon: {:.0}x (target: >= 1000x).\n",
        if ratios.is_empty() { f64::NAN } else { median(ratios) }
    );
}

fn sizes(nom: &CalibrationFile) {
    println!("## 2. Calibration time by number of points (uniform noise ±0.5 mm)\n");
    println!("| points | method | folds | median time (s) | total evaluations | time per point-evaluation (ns) |");
    println!("|---|---|---|---|---|---|");
    let t = truth(nom, 7);
    for m in [10usize, 100, 1000] {
        let pts = points(&t, m, 0.5e-3, 8);
        for (method, folds) in [
            (Method::Default, 10),
            (Method::Default, 0),
            (Method::Lm, 0),
            (Method::Gn, 0),
        ] {
            let opts = Options {
                method,
                folds,
                ..Options::default()
            };
            let (s, e) = time_calibration(nom, &pts, &opts);
            println!(
                "| {m} | {method} | {folds} | {s:.6} | {e} | {:.0} |",
                s * 1e9 / (e as f64 * m as f64)
            );
        }
    }
    println!();
}

fn python() -> Option<PathBuf> {
    std::env::var_os("ARMCMM_PYTHON")
        .map(PathBuf::from)
        .or_else(|| Some(repo().join(".ci/venv/bin/python")))
        .filter(|p| p.exists())
}

fn write_csv(path: &Path, pts: &[ControlPoint]) {
    let f = std::fs::File::create(path).expect("csv");
    armcmm::csv::write_control_points(std::io::BufWriter::new(f), pts).expect("write");
}

fn process_vs_scipy(nom: &CalibrationFile) {
    println!(
        "## 3. `armcmm calibrate` process vs numpy + scipy least_squares (100 noisy points)\n"
    );
    let bin = repo().join("target/release/armcmm");
    if !bin.exists() {
        println!("target/release/armcmm missing: run `cargo build --release` first\n");
        return;
    }
    let dir = std::env::temp_dir().join(format!("armcmm-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let t = truth(nom, 9);
    let csv = dir.join("points100.csv");
    write_csv(&csv, &points(&t, 100, 0.5e-3, 10));
    let nominal = repo().join("bags/nominal.yaml");
    let out = dir.join("cal.yaml");
    let mut times = Vec::new();
    for _ in 0..31 {
        let t0 = Instant::now();
        let o = std::process::Command::new(&bin)
            .args(["calibrate", "--json", "--nominal"])
            .arg(&nominal)
            .arg("--points")
            .arg(&csv)
            .arg("--output")
            .arg(&out)
            .env("RUST_LOG", "warn")
            .output()
            .expect("armcmm");
        times.push(t0.elapsed().as_secs_f64());
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let ours = median(times.clone());
    let best = times.iter().cloned().fold(f64::INFINITY, f64::min);
    let Some(py) = python() else {
        println!("no Python with numpy+scipy (ARMCMM_PYTHON or .ci/venv): comparison skipped\n");
        return;
    };
    let o = std::process::Command::new(py)
        .arg(repo().join("tests/scipy_fit.py"))
        .arg(&nominal)
        .arg(&csv)
        .args(["--repeat", "31"])
        .output()
        .expect("python");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    let fit = j["fit_s"].as_f64().expect("fit_s");
    let fit_median = j["fit_median_s"].as_f64().expect("fit_median_s");
    let cal = CalibrationFile::read(&out).expect("output");
    let rms_ours = armcmm::calib::rms(&cal.params, &points(&t, 100, 0.5e-3, 10));
    println!("| what (31 runs each) | best (s) | median (s) |");
    println!("|---|---|---|");
    println!("| `armcmm calibrate` whole process (default, 10-fold CV, JSON, fsynced output file) | {best:.5} | {ours:.5} |");
    println!(
        "| scipy least_squares fit alone (trf, x_scale=jac, 2-point; nfev {}) | {fit:.5} | {fit_median:.5} |",
        j["nfev"]
    );
    println!(
        "\nRatio (armcmm process / scipy fit): best {:.3}x, median {:.3}x (target: <= 0.25x: {}); scipy fit / armcmm process: best {:.1}x, median {:.1}x. Training RMS: armcmm {:.9e} m, scipy {:.9e} m. Load average {}.\n",
        best / fit,
        ours / fit_median,
        if best / fit <= 0.25 && ours / fit_median <= 0.25 { "met" } else { "NOT met" },
        fit / best,
        fit_median / ours,
        rms_ours,
        j["rms"].as_f64().unwrap_or(f64::NAN),
        std::fs::read_to_string("/proc/loadavg")
            .ok()
            .and_then(|l| l.split_whitespace().next().map(str::to_string))
            .unwrap_or_else(|| "?".into())
    );
    let _ = std::fs::remove_dir_all(&dir);
}

fn main() {
    // `cargo bench` passes `--bench`; a filter argument selects sections 1, 2, 3 or 4.
    let filter: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--"))
        .collect();
    let want = |k: &str| filter.is_empty() || filter.iter().any(|f| f == k);
    let nom = CalibrationFile::read(repo().join("bags/nominal.yaml")).expect("nominal");
    if want("4") {
        setups_vs_scipy(&nom);
    }
    if want("3") {
        process_vs_scipy(&nom);
    }
    if want("2") {
        sizes(&nom);
    }
    if want("1") {
        paper_setup(&nom);
    }
}

/// Normal noise (Box–Muller).
fn gauss(rng: &mut rand::rngs::StdRng) -> f64 {
    let u1: f64 = 1.0 - rng.gen::<f64>();
    let u2: f64 = rng.gen();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

/// Best and median (s) of `reps` runs of `f`.
fn best_median(reps: usize, mut f: impl FnMut()) -> (f64, f64) {
    let mut times = Vec::with_capacity(reps);
    for _ in 0..reps {
        let t = Instant::now();
        f();
        times.push(t.elapsed().as_secs_f64());
    }
    let best = times.iter().cloned().fold(f64::INFINITY, f64::min);
    (best, median(times))
}

fn scipy_setup(py: &Path, nominal: &Path, args: &[&std::ffi::OsStr]) -> serde_json::Value {
    let o = std::process::Command::new(py)
        .arg(repo().join("tests/scipy_setup.py"))
        .arg(nominal)
        .args(args)
        .args(["--repeat", "21"])
        .output()
        .expect("python");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).expect("json")
}

fn scipy_params(j: &serde_json::Value) -> Params {
    let v: Vec<f64> = armcmm::PARAM_NAMES
        .iter()
        .map(|n| j["parameters"][n].as_f64().expect("parameter"))
        .collect();
    Params::from_slice(&v).expect("24 parameters")
}

/// One row of section 4's table: ours (best, median) against scipy's fit (best, median).
fn setup_row(what: &str, ours: (f64, f64), scipy: (f64, f64)) {
    println!(
        "| {what} | {:.2} | {:.2} | {:.3} / {:.3} |",
        ours.0 * 1e3,
        ours.1 * 1e3,
        ours.0 / scipy.0,
        ours.1 / scipy.1
    );
}

fn setups_vs_scipy(nom: &CalibrationFile) {
    println!(
        "## 4. Set-up calibrations vs the scipy reference (tests/scipy_setup.py), same data\n"
    );
    let Some(py) = python() else {
        println!("no Python with numpy+scipy (ARMCMM_PYTHON or .ci/venv): section skipped\n");
        return;
    };
    let bin = repo().join("target/release/armcmm");
    let nominal = repo().join("bags/nominal.yaml");
    let dir = std::env::temp_dir().join(format!("armcmm-bench-setup-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let t = truth(nom, 91);
    let limits = calib::elbow_limits();
    let mut rng = rand::rngs::StdRng::seed_from_u64(91);
    let fresh: Vec<Joints> = (0..200)
        .map(|_| touch::random_pose(&limits, &mut rng))
        .collect();
    let reps = 21;
    let process = |args: &[&std::ffi::OsStr]| {
        let out = dir.join("cal.yaml");
        let o = std::process::Command::new(&bin)
            .args(["calibrate", "--json", "--nominal"])
            .arg(&nominal)
            .args(args)
            .arg("--output")
            .arg(&out)
            .env("RUST_LOG", "warn")
            .output()
            .expect("armcmm");
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };

    // (a) A tracker 2 m away, turned 30° about the vertical and tilted: p_base = R p + t.
    let r_true = Rotation3::from_euler_angles(0.05, -0.03, 30f64.to_radians());
    let t_true = Vector3::new(2.0, 0.4, -0.3);
    let inst: Vec<ControlPoint> = (0..100)
        .map(|_| {
            let q = touch::random_pose(&limits, &mut rng);
            let n = Vector3::new(gauss(&mut rng), gauss(&mut rng), gauss(&mut rng)) * 15e-6;
            ControlPoint {
                joints: q,
                reference: r_true.inverse() * (model::position(&t, &q) + n - t_true),
            }
        })
        .collect();
    let tracker_csv = dir.join("tracker.csv");
    write_csv(&tracker_csv, &inst);
    let reg_setup = Setup {
        points: &inst,
        register: Some("tracker"),
        ..Setup::default()
    };
    let opts = Options::default();
    let run_reg = || calibrate_setup(nom, &reg_setup, &opts, &mut |_| true).expect("registered");
    let reg = run_reg();
    let reg_lib = best_median(reps, || {
        run_reg();
    });
    let reg_proc = if bin.exists() {
        Some(best_median(reps, || {
            process(&[
                "--register".as_ref(),
                "--points".as_ref(),
                tracker_csv.as_os_str(),
            ])
        }))
    } else {
        None
    };
    let j = scipy_setup(
        &py,
        &nominal,
        &[
            "--points".as_ref(),
            tracker_csv.as_os_str(),
            "--register".as_ref(),
        ],
    );
    let reg_py = (
        j["fit_s"].as_f64().expect("fit_s"),
        j["fit_median_s"].as_f64().expect("fit_median_s"),
    );
    let their_rms = (j["cost"].as_f64().expect("cost") / inst.len() as f64).sqrt();
    let reg_between = frame_free(&reg.params, &scipy_params(&j), &fresh);

    // (b) 10 cone seats × 10 touches (3 µm) and 10 placements of a 0.8 m bar (2 µm).
    let seats = touch::seat_positions(&t, 10, &limits, &mut rng);
    let touches = touch::seat_touches(&t, &seats, 10, 3e-6, &limits, &mut rng).expect("touches");
    let (bars, _) =
        touch::bar_placements(&t, 0.8, 10, 2e-6, &limits, &mut rng).expect("placements");
    let seats_csv = dir.join("seats.csv");
    let bars_csv = dir.join("bars.csv");
    write_seats(&seats_csv, &touches);
    write_bars(&bars_csv, &bars);
    let sb_setup = Setup {
        seats: &touches,
        bars: &bars,
        ..Setup::default()
    };
    let given = Options {
        sigma: Sigmas {
            points: None,
            seats: Some(3e-6),
            lengths: Some(2e-6),
        },
        ..Options::default()
    };
    let run_sb = |o: &Options| calibrate_setup(nom, &sb_setup, o, &mut |_| true).expect("seats");
    let sb = run_sb(&given);
    let sb_lib = best_median(reps, || {
        run_sb(&given);
    });
    let sb_est = best_median(reps, || {
        run_sb(&opts);
    });
    let sb_proc = if bin.exists() {
        Some(best_median(reps, || {
            process(&[
                "--seats".as_ref(),
                seats_csv.as_os_str(),
                "--lengths".as_ref(),
                bars_csv.as_os_str(),
            ])
        }))
    } else {
        None
    };
    let k = scipy_setup(
        &py,
        &nominal,
        &[
            "--seats".as_ref(),
            seats_csv.as_os_str(),
            "--lengths".as_ref(),
            bars_csv.as_os_str(),
            "--sigma-seats".as_ref(),
            "3e-6".as_ref(),
            "--sigma-lengths".as_ref(),
            "2e-6".as_ref(),
        ],
    );
    let sb_py = (
        k["fit_s"].as_f64().expect("fit_s"),
        k["fit_median_s"].as_f64().expect("fit_median_s"),
    );
    // The reference has no outlier rule: the same minimum is the fit that keeps them all.
    let sb_all = run_sb(&Options {
        keep_outliers: true,
        ..given.clone()
    });
    let sb_between = frame_free(&sb_all.params, &scipy_params(&k), &fresh);
    let sb_default_between = frame_free(&sb.params, &scipy_params(&k), &fresh);

    println!("| what ({reps} runs each) | best (ms) | median (ms) | ratio to scipy's fit (best / median) |");
    println!("|---|---|---|---|");
    println!(
        "| **registered, 100 tracker points**: scipy `least_squares` fit alone (nfev {}) | {:.2} | {:.2} | 1 |",
        j["nfev"],
        reg_py.0 * 1e3,
        reg_py.1 * 1e3
    );
    setup_row(
        "`calibrate_setup` in-process (σ estimated)",
        reg_lib,
        reg_py,
    );
    if let Some(p) = reg_proc {
        setup_row("`armcmm calibrate --register` whole process", p, reg_py);
    }
    println!(
        "| **10 seats × 10 touches + 10 bar placements**: scipy fit alone, σ given (nfev {}) | {:.2} | {:.2} | 1 |",
        k["nfev"],
        sb_py.0 * 1e3,
        sb_py.1 * 1e3
    );
    setup_row("`calibrate_setup` in-process, σ given", sb_lib, sb_py);
    setup_row("`calibrate_setup` in-process, σ estimated", sb_est, sb_py);
    if let Some(p) = sb_proc {
        setup_row(
            "`armcmm calibrate --seats --lengths` whole process (σ estimated)",
            p,
            sb_py,
        );
    }
    println!(
        "\nSame minimum: registered training RMS armcmm {:.9e} m, scipy {:.9e} m; held-out predictions (200 poses, frame-free) apart by {:.2e} m (registered) and {:.2e} m (seats + bar). Iterations / evaluations: registered {} / {}, seats + bar {} / {}. Target: ratio <= 0.5.\n",
        reg.rms_after,
        their_rms,
        reg_between,
        sb_between,
        reg.iterations,
        reg.total_evaluations,
        sb_all.iterations,
        sb_all.total_evaluations
    );
    println!(
        "Seats + bar with the default outlier rule (the timed runs): {} of {} observations flagged (indices, touches then placements: {:?}), excluded: {}; held-out predictions {:.2e} m from scipy's (which keeps all).\n",
        sb.outliers.len(),
        sb.points_total,
        sb.outliers,
        sb.outliers_excluded,
        sb_default_between,
    );
    let _ = std::fs::remove_dir_all(&dir);
}
