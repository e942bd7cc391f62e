//! Calibration from real set-ups against an independent reference (tests/scipy_setup.py:
//! numpy model, scipy least_squares, no shared code): a laser tracker in its own frame
//! (registration), cone seats and a ball bar without a tracker, cone seats alone (the
//! scale is named and held), bad inputs, and the honesty of the reported uncertainty.
//! Accuracy is judged frame-free: held-out predictions against the truth after the best
//! rigid alignment.

use crate::support::calib as calib_support;
use crate::support::common;

use armcmm::calib::{calibrate, calibrate_setup, Options, Setup};
use armcmm::observation::{BarPlacement, SeatTouch};
use armcmm::params::JointLimits;
use armcmm::sim::touch;
use armcmm::{model, CalibrationFile, ControlPoint, Joints, Params};
use calib_support::{truth, write_points};
use nalgebra::{Rotation3, Vector3};
use rand::{Rng, SeedableRng};

fn limits() -> JointLimits {
    crate::support::calib::elbow_limits()
}

fn random_poses(n: usize, seed: u64) -> Vec<Joints> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    (0..n)
        .map(|_| touch::random_pose(&limits(), &mut rng))
        .collect()
}

/// Normal noise of `sd` per coordinate (Box–Muller).
fn gauss(rng: &mut rand::rngs::StdRng) -> f64 {
    let u1: f64 = 1.0 - rng.gen::<f64>();
    let u2: f64 = rng.gen();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

fn noisy_points(t: &Params, poses: &[Joints], sd: f64, seed: u64) -> Vec<ControlPoint> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    poses
        .iter()
        .map(|q| {
            let p = model::position(t, q);
            let n = Vector3::new(gauss(&mut rng), gauss(&mut rng), gauss(&mut rng)) * sd;
            ControlPoint {
                joints: *q,
                reference: p + n,
            }
        })
        .collect()
}

use crate::support::calib::{frame_free, write_bars, write_seats};

fn reference(args: &[&std::ffi::OsStr]) -> serde_json::Value {
    common::python_json("scipy_setup.py", args)
}

fn calibrate_cli(args: &[&std::ffi::OsStr]) -> (serde_json::Value, std::process::Output) {
    let o = common::armcmm()
        .args(["calibrate", "--json", "--nominal"])
        .arg(common::nominal_path())
        .args(args)
        .env("RUST_LOG", "warn")
        .output()
        .expect("armcmm");
    let j = serde_json::from_slice(&o.stdout).unwrap_or(serde_json::Value::Null);
    (j, o)
}

#[test]
fn a_tracker_two_metres_away_turned_30_degrees_registers_as_the_reference_does() {
    let dir = common::temp_dir("setup-register");
    let nom = CalibrationFile::read(common::nominal_path()).unwrap();
    let t = truth(&nom, 0.5, 81);
    // The tracker 2 m away, turned 30° about the vertical and tilted 5°: p_base = R p + t.
    let r_true = Rotation3::from_euler_angles(0.05, -0.03, 30f64.to_radians());
    let t_true = Vector3::new(2.0, 0.4, -0.3);
    let poses = random_poses(60, 81);
    let base = noisy_points(&t, &poses, 15e-6, 81);
    let inst: Vec<ControlPoint> = base
        .iter()
        .map(|c| ControlPoint {
            joints: c.joints,
            reference: r_true.inverse() * (c.reference - t_true),
        })
        .collect();
    let train = dir.join("tracker.csv");
    write_points(&train, &inst);
    let fresh = random_poses(500, 1081);
    let holdout: Vec<ControlPoint> = fresh
        .iter()
        .map(|q| ControlPoint {
            joints: *q,
            reference: model::position(&t, q),
        })
        .collect();
    let truth_csv = dir.join("truth.csv");
    write_points(&truth_csv, &holdout);
    let out = dir.join("cal.yaml");
    let (ours, o) = calibrate_cli(&[
        "--register".as_ref(),
        "--instrument-frame".as_ref(),
        "tracker".as_ref(),
        "--points".as_ref(),
        train.as_os_str(),
        "--output".as_ref(),
        out.as_os_str(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let cal = CalibrationFile::read(&out).unwrap();
    let reg = cal
        .registration()
        .unwrap()
        .expect("registration: in the file");
    assert_eq!(reg.frame_id, "tracker");
    // The file's registration maps the instrument's points onto the calibrated arm.
    let rms_file = (inst
        .iter()
        .map(|c| {
            (reg.to_base(&c.reference) - model::position(&cal.params, &c.joints)).norm_squared()
        })
        .sum::<f64>()
        / inst.len() as f64)
        .sqrt();
    let rms_after = ours["rms_after"].as_f64().unwrap();
    assert!(
        (rms_file - rms_after).abs() <= 1e-9,
        "{rms_file} vs {rms_after}"
    );
    // Near the true pose (the base height and heading trade against the instrument's, and
    // are held at nominal).
    assert!(
        (reg.translation - t_true).norm() < 0.05,
        "{:?}",
        reg.translation
    );
    let angle = (reg.rotation.to_rotation_matrix() * r_true.inverse()).angle();
    assert!(angle < 1f64.to_radians(), "{angle}");
    // The identifiability names what the registration makes unidentifiable.
    let names: Vec<String> = ours["unidentifiable"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap().to_string())
        .collect();
    assert!(
        names
            .iter()
            .any(|n| n.starts_with("a0") && n.contains("registration.tz")),
        "{names:?}"
    );
    assert!(
        names
            .iter()
            .any(|n| n.starts_with("theta_offset0") && n.contains("registration.rz")),
        "{names:?}"
    );

    let theirs = reference(&[
        common::nominal_path().as_os_str(),
        "--points".as_ref(),
        train.as_os_str(),
        "--register".as_ref(),
        "--holdout".as_ref(),
        truth_csv.as_os_str(),
    ]);
    // The same minimum: training RMS and predictions in the instrument's frame (which no
    // held direction changes) agree.
    let their_rms = (theirs["cost"].as_f64().unwrap() / inst.len() as f64).sqrt();
    assert!(
        (rms_after - their_rms).abs() <= 1e-6 * their_rms,
        "training RMS {rms_after} vs scipy {their_rms}"
    );
    let pred = theirs["holdout_instrument"].as_array().unwrap();
    let mut worst = 0.0f64;
    for (q, p) in fresh.iter().zip(pred) {
        let p: Vec<f64> = p
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let mine = reg.to_instrument(&model::position(&cal.params, q));
        worst = worst.max((mine - Vector3::new(p[0], p[1], p[2])).norm());
    }
    assert!(
        worst < 1e-7,
        "held-out predictions differ from scipy's by {worst} m"
    );
    let ours_ff = frame_free(&cal.params, &t, &fresh);
    let their_ff = theirs["holdout_frame_free_rms"].as_f64().unwrap();
    let nominal_ff = frame_free(&nom.params, &t, &fresh);
    eprintln!("registered: frame-free {ours_ff:.3e} m, scipy {their_ff:.3e} m, nominal {nominal_ff:.3e} m; registration {:?}", reg);
    assert!(
        (ours_ff - their_ff).abs() <= 0.02 * their_ff,
        "{ours_ff} vs {their_ff}"
    );
    assert!(ours_ff < 20e-6, "{ours_ff}");
    assert!(ours_ff < 0.05 * nominal_ff);
    // `fk --uncertainty`: positions with their 1σ from the file's covariance.
    let joints_csv = dir.join("joints.csv");
    let mut text = String::from("theta0,theta1,alpha1,theta2,alpha2,theta3\n");
    for q in &fresh[..5] {
        text += &q
            .iter()
            .map(|v| format!("{v:?}"))
            .collect::<Vec<_>>()
            .join(",");
        text.push('\n');
    }
    std::fs::write(&joints_csv, text).unwrap();
    let o = common::armcmm()
        .args(["fk", "--params"])
        .arg(&out)
        .arg("--uncertainty")
        .arg(&joints_csv)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    let mut lines = stdout.lines();
    assert_eq!(lines.next(), Some("x,y,z,sx,sy,sz"));
    let cov = cal.covariance().unwrap().expect("covariance: in the file");
    for (q, line) in fresh[..5].iter().zip(lines) {
        let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        let p = model::position(&cal.params, q);
        let s = cov.position_sigma(&cal.params, q);
        assert!((Vector3::new(v[0], v[1], v[2]) - p).norm() < 1e-12);
        assert!((Vector3::new(v[3], v[4], v[5]) - s).norm() < 1e-15);
        assert!(s.iter().all(|x| *x > 0.0 && *x < 20e-6), "{s:?}");
    }
    let o = common::armcmm()
        .args(["fk", "--params"])
        .arg(common::nominal_path())
        .arg("--uncertainty")
        .arg(&joints_csv)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("no `covariance:`"),
        "{err}"
    );
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    // The working-volume figure is reported.
    let vol = &ours["volume_uncertainty"];
    assert!(
        vol["rms"].as_f64().unwrap() > 0.0
            && vol["max"].as_f64().unwrap() >= vol["rms"].as_f64().unwrap()
    );
    // The estimated noise is the simulated 15 µm.
    let sigma = ours["kinds"][0]["sigma"].as_f64().unwrap();
    assert!((sigma / 15e-6 - 1.0).abs() < 0.2, "{sigma}");
}

/// Touches of `n_seats` seats × `per_seat` articulations (3 µm scatter) and `n_bars`
/// placements of a 0.8 m bar (2 µm) on `truth`.
fn seat_and_bar_data(
    truth: &Params,
    n_seats: usize,
    per_seat: usize,
    n_bars: usize,
    seed: u64,
) -> (Vec<SeatTouch>, Vec<BarPlacement>) {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let seats = touch::seat_positions(truth, n_seats, &limits(), &mut rng);
    let touches = touch::seat_touches(truth, &seats, per_seat, 3e-6, &limits(), &mut rng).unwrap();
    let (bars, _) = touch::bar_placements(truth, 0.8, n_bars, 2e-6, &limits(), &mut rng).unwrap();
    (touches, bars)
}

#[test]
fn cone_seats_and_a_ball_bar_without_a_tracker_calibrate_to_a_few_micrometres() {
    let dir = common::temp_dir("setup-seats-bar");
    let nom = CalibrationFile::read(common::nominal_path()).unwrap();
    let t = truth(&nom, 0.5, 82);
    let (touches, bars) = seat_and_bar_data(&t, 8, 10, 8, 82);
    let seats_csv = dir.join("seats.csv");
    let bars_csv = dir.join("bars.csv");
    write_seats(&seats_csv, &touches);
    write_bars(&bars_csv, &bars);
    let out = dir.join("cal.yaml");
    let (ours, o) = calibrate_cli(&[
        "--seats".as_ref(),
        seats_csv.as_os_str(),
        "--lengths".as_ref(),
        bars_csv.as_os_str(),
        "--output".as_ref(),
        out.as_os_str(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let cal = CalibrationFile::read(&out).unwrap();
    let fresh = random_poses(500, 1082);
    let ours_ff = frame_free(&cal.params, &t, &fresh);
    let nominal_ff = frame_free(&nom.params, &t, &fresh);
    // Each kind's σ estimated from its own residuals and reported.
    let kinds = ours["kinds"].as_array().unwrap();
    assert_eq!(kinds.len(), 2);
    let s_seats = kinds[0]["sigma"].as_f64().unwrap();
    let s_bars = kinds[1]["sigma"].as_f64().unwrap();
    eprintln!("seats+bar: frame-free {ours_ff:.3e} m (nominal {nominal_ff:.3e}); sigma seats {s_seats:.3e}, bar {s_bars:.3e}; unidentifiable {}", ours["unidentifiable"]);
    assert!(ours_ff < 5e-6, "frame-free {ours_ff} m");
    assert!((s_seats / 3e-6 - 1.0).abs() < 0.35, "{s_seats}");
    let names = ours["unidentifiable"].to_string();
    assert!(!names.contains("\"scale\""), "{names}");
    assert!(names.contains("base frame"), "{names}");

    // The reference, weighted with the same σ.
    let theirs = reference(&[
        common::nominal_path().as_os_str(),
        "--seats".as_ref(),
        seats_csv.as_os_str(),
        "--lengths".as_ref(),
        bars_csv.as_os_str(),
        "--sigma-seats".as_ref(),
        format!("{s_seats:e}").as_ref(),
        "--sigma-lengths".as_ref(),
        format!("{s_bars:e}").as_ref(),
    ]);
    let their = Params::from_slice(
        &armcmm::PARAM_NAMES
            .iter()
            .map(|n| theirs["parameters"][n].as_f64().unwrap())
            .collect::<Vec<_>>(),
    )
    .unwrap();
    let their_ff = frame_free(&their, &t, &fresh);
    let between = frame_free(&cal.params, &their, &fresh);
    eprintln!("seats+bar: scipy frame-free {their_ff:.3e} m; ours vs scipy {between:.3e} m");
    assert!(
        between < 0.05 * ours_ff.max(1e-7),
        "ours and scipy's differ by {between} m"
    );
}

#[test]
fn cone_seats_alone_name_the_scale_and_hold_it() {
    let nom = CalibrationFile::read(common::nominal_path()).unwrap();
    let t = truth(&nom, 0.5, 83);
    let (touches, _) = seat_and_bar_data(&t, 8, 10, 0, 83);
    let r = calibrate_setup(
        &nom,
        &Setup {
            seats: &touches,
            ..Setup::default()
        },
        &Options::default(),
        &mut |_| true,
    )
    .unwrap();
    assert!(
        r.unidentifiable.iter().any(|n| n == "scale"),
        "{:?}",
        r.unidentifiable
    );
    assert!(
        r.unidentifiable.iter().any(|n| n.starts_with("base frame")),
        "{:?}",
        r.unidentifiable
    );
    // Held: the lengths' overall scale stays the nominal's, and the result is no worse
    // than the nominal geometry.
    let fresh = random_poses(500, 1083);
    let ours = frame_free(&r.params, &t, &fresh);
    let nominal = frame_free(&nom.params, &t, &fresh);
    eprintln!("seats alone: frame-free {ours:.3e} m, nominal {nominal:.3e} m; rms {:.3e} -> {:.3e}; params {:?} nominal {:?} truth {:?}", r.rms_before, r.rms_after, r.params, nom.params, t);
    assert!(ours <= nominal, "{ours} vs nominal {nominal}");
    assert!(r.rms_after < r.rms_before);
}

#[test]
fn bad_set_ups_give_clear_errors() {
    let dir = common::temp_dir("setup-bad");
    let nom = CalibrationFile::read(common::nominal_path()).unwrap();
    let (mut touches, bars) = seat_and_bar_data(&nom.params, 3, 4, 2, 84);
    // A seat label with one touch.
    touches.push(SeatTouch {
        seat: "lonely".into(),
        joints: touches[0].joints,
        line: 14,
    });
    let seats_csv = dir.join("seats.csv");
    write_seats(&seats_csv, &touches);
    let out = dir.join("cal.yaml");
    let (_, o) = calibrate_cli(&[
        "--seats".as_ref(),
        seats_csv.as_os_str(),
        "--output".as_ref(),
        out.as_os_str(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        err.contains("seat `lonely`") && err.contains("only one touch"),
        "{err}"
    );
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(!out.exists());
    // A length of 0 and a NaN length.
    for (bad, word) in [("0.0", "positive"), ("NaN", "finite")] {
        let bars_csv = dir.join("bars.csv");
        write_bars(&bars_csv, &bars);
        let text = std::fs::read_to_string(&bars_csv).unwrap();
        let mut lines: Vec<String> = text.lines().map(String::from).collect();
        let rest = lines[1].split_once(',').unwrap().1.to_string();
        lines[1] = format!("{bad},{rest}");
        std::fs::write(&bars_csv, lines.join("\n") + "\n").unwrap();
        let (_, o) = calibrate_cli(&[
            "--lengths".as_ref(),
            bars_csv.as_os_str(),
            "--output".as_ref(),
            out.as_os_str(),
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success());
        assert!(
            err.contains("bars.csv:2:") && err.contains("length") && err.contains(word),
            "{bad}: {err}"
        );
        assert_eq!(err.trim().lines().count(), 1, "{err}");
    }
    // The library checks too (observations not from a file).
    let e = calibrate_setup(
        &nom,
        &Setup {
            bars: &[BarPlacement {
                length: f64::NAN,
                ..bars[0]
            }],
            ..Setup::default()
        },
        &Options::default(),
        &mut |_| true,
    )
    .unwrap_err();
    assert!(e.to_string().contains("positive calibrated length"), "{e}");
    // Registration without points.
    let (_, o) = calibrate_cli(&[
        "--register".as_ref(),
        "--seats".as_ref(),
        seats_csv.as_os_str(),
        "--output".as_ref(),
        out.as_os_str(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("--register needs control points"), "{err}");
}

#[test]
fn the_reported_uncertainty_matches_the_spread_of_repeated_calibrations() {
    let nom = CalibrationFile::read(common::nominal_path()).unwrap();
    let t = truth(&nom, 0.5, 85);
    let poses = random_poses(60, 85);
    let unseen = random_poses(40, 1085);
    let opts = Options {
        folds: 0,
        ..Options::default()
    };
    let runs = 60;
    let mut preds: Vec<Vec<Vector3<f64>>> = Vec::new();
    let mut reported = vec![Vector3::zeros(); unseen.len()];
    for k in 0..runs {
        let pts = noisy_points(&t, &poses, 20e-6, 2000 + k);
        let r = calibrate(&nom, &pts, &opts, &mut |_| true).unwrap();
        let c = r.covariance.as_ref().expect("covariance");
        preds.push(
            unseen
                .iter()
                .map(|q| model::position(&r.params, q))
                .collect(),
        );
        for (i, q) in unseen.iter().enumerate() {
            reported[i] += c.position_sigma(&r.params, q).map(|s| s * s) / runs as f64;
        }
    }
    // Spread about the truth (the estimator is unbiased to first order) against the
    // reported 1σ, over all unseen poses and coordinates.
    let (mut spread, mut claim) = (0.0, 0.0);
    for (i, q) in unseen.iter().enumerate() {
        let p = model::position(&t, q);
        for run in &preds {
            spread += (run[i] - p).norm_squared() / runs as f64;
        }
        claim += reported[i].sum();
    }
    let ratio = (spread / claim).sqrt();
    eprintln!("uncertainty honesty: observed/reported 1σ = {ratio:.3}");
    assert!((0.8..=1.25).contains(&ratio), "{ratio}");
}

#[test]
fn set_up_cross_validation_leaves_out_whole_seats_and_bar_placements() {
    let nom = CalibrationFile::read(common::nominal_path()).unwrap();
    let t = truth(&nom, 0.5, 86);
    let (touches, bars) = seat_and_bar_data(&t, 6, 8, 3, 86);
    // Nine units (six seats, three placements), fewer than the ten folds: leave-one-out.
    let r = calibrate_setup(
        &nom,
        &Setup {
            seats: &touches,
            bars: &bars,
            ..Setup::default()
        },
        &Options::default(),
        &mut |_| true,
    )
    .unwrap();
    assert_eq!(r.folds, 9, "one fold per seat and per placement");

    // Independently, through the public API: calibrate without one seat (all its touches)
    // or one placement, then predict what was left out.
    let no_cv = Options {
        folds: 0,
        ..Options::default()
    };
    let mut labels: Vec<&str> = Vec::new();
    for s in &touches {
        if !labels.contains(&s.seat.as_str()) {
            labels.push(&s.seat);
        }
    }
    assert_eq!(labels.len(), 6);
    let mut sq = Vec::new();
    for label in &labels {
        let rest: Vec<SeatTouch> = touches
            .iter()
            .filter(|s| s.seat != *label)
            .cloned()
            .collect();
        let fit = calibrate_setup(
            &nom,
            &Setup {
                seats: &rest,
                bars: &bars,
                ..Setup::default()
            },
            &no_cv,
            &mut |_| true,
        )
        .unwrap();
        let at: Vec<Vector3<f64>> = touches
            .iter()
            .filter(|s| s.seat == *label)
            .map(|s| model::position(&fit.params, &s.joints))
            .collect();
        let mean = at.iter().sum::<Vector3<f64>>() / at.len() as f64;
        sq.extend(at.iter().map(|p| (p - mean).norm_squared()));
    }
    for i in 0..bars.len() {
        let mut rest = bars.clone();
        let out = rest.remove(i);
        let fit = calibrate_setup(
            &nom,
            &Setup {
                seats: &touches,
                bars: &rest,
                ..Setup::default()
            },
            &no_cv,
            &mut |_| true,
        )
        .unwrap();
        let e = (model::position(&fit.params, &out.a) - model::position(&fit.params, &out.b))
            .norm()
            - out.length;
        sq.push(e * e);
    }
    let loo = (sq.iter().sum::<f64>() / sq.len() as f64).sqrt();
    eprintln!(
        "set-up leave-one-out RMS {:.3e} m, ours {:.3e} m, fit {:.3e} m",
        loo, r.rms_validation, r.rms_after
    );
    assert!(
        (r.rms_validation - loo).abs() <= 1e-6 * loo,
        "cross-validated RMS {} m, independent leave-one-out {loo} m",
        r.rms_validation
    );
    // Held-out residuals are noise-sized (3 µm touches, 2 µm bar), not the nominal's error.
    assert!(
        loo < 20e-6 && loo < r.rms_before,
        "{loo} m vs before {} m",
        r.rms_before
    );

    // Folds disabled: no figure.
    let r0 = calibrate_setup(
        &nom,
        &Setup {
            seats: &touches,
            bars: &bars,
            ..Setup::default()
        },
        &no_cv,
        &mut |_| true,
    )
    .unwrap();
    assert_eq!(r0.folds, 0);
    assert!(r0.rms_validation.is_nan());
}

#[test]
fn a_mis_seated_touch_and_a_bad_placement_are_flagged_per_kind_and_left_out() {
    let nom = CalibrationFile::read(common::nominal_path()).unwrap();
    let t = truth(&nom, 0.5, 87);
    let (mut touches, mut bars) = seat_and_bar_data(&t, 8, 10, 8, 87);
    let fresh = random_poses(500, 1087);
    let clean = calibrate_setup(
        &nom,
        &Setup {
            seats: &touches,
            bars: &bars,
            ..Setup::default()
        },
        &Options::default(),
        &mut |_| true,
    )
    .unwrap();
    assert!(clean.outliers.is_empty(), "{:?}", clean.outliers);
    // Touch 13 (seat S2) rests on a chip 0.3 mm off the cone; placement 5's bar is read as
    // 0.2 mm longer than it is.
    let bad_touch = 13;
    let q = touches[bad_touch].joints;
    let off = model::position(&t, &q) + Vector3::new(3e-4, 0.0, -1e-4);
    touches[bad_touch].joints = touch::solve_position(&t, &off, &q, &limits()).expect("reachable");
    bars[5].length += 2e-4;
    let n_seats = touches.len();
    let all = Setup {
        seats: &touches,
        bars: &bars,
        ..Setup::default()
    };
    let r = calibrate_setup(&nom, &all, &Options::default(), &mut |_| true).unwrap();
    assert_eq!(
        r.outliers,
        vec![bad_touch, n_seats + 5],
        "points, touches, placements in order"
    );
    assert!(r.outliers_excluded);
    assert_eq!(r.points_used, r.points_total - 2);
    assert_eq!(r.residuals_after.len(), r.points_total);
    assert!(r.residuals_after[bad_touch] > 2e-4 && r.residuals_after[n_seats + 5] > 1.5e-4);
    let ff = frame_free(&r.params, &t, &fresh);
    let ff_clean = frame_free(&clean.params, &t, &fresh);
    eprintln!("outliers: frame-free {ff:.3e} m with them left out, {ff_clean:.3e} m without them");
    assert!(ff < 5e-6, "{ff}");
    // Kept: flagged, fitted with them, worse.
    let kept = calibrate_setup(
        &nom,
        &all,
        &Options {
            keep_outliers: true,
            ..Options::default()
        },
        &mut |_| true,
    )
    .unwrap();
    assert_eq!(kept.outliers, r.outliers);
    assert!(!kept.outliers_excluded);
    assert!(frame_free(&kept.params, &t, &fresh) > ff);
}
