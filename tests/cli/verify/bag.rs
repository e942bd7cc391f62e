//! A verification session from a bag: the simulator's recording read back and every figure
//! against the numpy/scipy reference reading the bag with the `mcap` packages; the shipped
//! bag giving the figures recorded beside it, and remade by the command bags/README.md
//! gives.

use super::*;

fn bags() -> PathBuf {
    common::repo().join("bags")
}

/// The reference's figures of a bag through `cal`.
fn reference_bag(cal: &Path, bag: &Path, d: &str, pd: &str) -> serde_json::Value {
    common::python_json(
        "verify_reference.py",
        [
            cal.as_os_str(),
            "--bag".as_ref(),
            bag.as_os_str(),
            "--sphere-diameter".as_ref(),
            d.as_ref(),
            "--probe-diameter".as_ref(),
            pd.as_ref(),
        ],
    )
}

fn verify_bag(cal: &Path, bag: &Path, d: &str, pd: &str, extra: &[&str]) -> Output {
    let mut a = vec![
        os("--params"),
        cal.as_os_str(),
        os("--bag"),
        bag.as_os_str(),
        os("--sphere-diameter"),
        os(d),
        os("--probe-diameter"),
        os(pd),
    ];
    a.extend(extra.iter().map(|e| os(e)));
    verify(&a)
}

/// The six headline figures of a JSON output (ours or the reference's).
fn headline(j: &serde_json::Value) -> [(&'static str, f64); 6] {
    [
        ("spat.max", f(&j["spat"]["max"])),
        ("spat.two_rms", f(&j["spat"]["two_rms"])),
        ("e_uni.max_abs", f(&j["e_uni"]["max_abs"])),
        ("p_size", f(&j["p_size"])),
        ("p_form", f(&j["p_form"])),
        ("l_dia", f(&j["l_dia"])),
    ]
}

#[test]
fn a_recorded_session_read_from_its_bag_matches_the_reference() {
    let dir = common::temp_dir("verify-bag");
    let bag = dir.join("v.mcap");
    let o = common::armcmm()
        .args(["simulate-verification", "--nominal"])
        .arg(common::nominal_path())
        .args([
            "--seed",
            "5",
            "--geometry-seed",
            "2",
            "--seats",
            "3",
            "--touches-per-seat",
            "5",
            "--placements",
            "2",
            "--sphere-groups",
            "3",
            "--output",
        ])
        .arg(&bag)
        .output()
        .expect("run armcmm");
    assert!(o.status.success(), "{}", stderr(&o));
    let truth = dir.join("v.truth.yaml");
    assert!(truth.exists(), "truth beside the bag");
    let (d, pd) = ("0.025", "0.006");
    for cal in [common::nominal_path(), truth.clone()] {
        let o = verify_bag(&cal, &bag, d, pd, &["--json"]);
        assert!(o.status.success(), "{}", stderr(&o));
        let ours = json(&o);
        let theirs = reference_bag(&cal, &bag, d, pd);
        for ((name, a), (_, b)) in headline(&ours).into_iter().zip(headline(&theirs)) {
            close(name, a, b);
        }
        let (a, b) = (
            ours["e_uni"]["errors"].as_array().expect("errors"),
            theirs["e_uni"]["errors"].as_array().expect("errors"),
        );
        assert_eq!(a.len(), 4, "2 lengths x 2 placements");
        for (i, (x, y)) in a.iter().zip(b).enumerate() {
            close(&format!("E of placement {}", i + 1), f(x), f(y));
        }
        let seats = ours["spat"]["seats"].as_array().expect("seats");
        assert_eq!(seats.len(), 3);
        assert!(seats.iter().all(|s| s["touches"] == 5));
        assert_eq!(
            ours["articulation"]["groups"].as_array().map(Vec::len),
            Some(3)
        );
        assert_eq!(ours["files"][1]["role"], "bag");
    }
    // Through the truth the figures are the simulated scatter (µm); the bag's truth
    // passes 30 µm MPEs, the nominal geometry fails them.
    let mpes = [
        "--mpe-spat",
        "3e-5",
        "--mpe-e",
        "3e-5",
        "--mpe-p-size",
        "3e-5",
        "--mpe-p-form",
        "3e-5",
        "--mpe-l-dia",
        "3e-5",
        "--json",
    ];
    let o = verify_bag(&truth, &bag, d, pd, &mpes);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let o = verify_bag(&common::nominal_path(), &bag, d, pd, &mpes);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert_eq!(json(&o)["passed"], false);

    // A rosbag2 directory (what `ros2 bag record` makes): the same figures, and the hash
    // of its bag file.
    let rb = dir.join("rosbag2");
    std::fs::create_dir_all(&rb).expect("dir");
    std::fs::copy(&bag, rb.join("v_0.mcap")).expect("copy");
    std::fs::write(
        rb.join("metadata.yaml"),
        "rosbag2_bagfile_information:\n  version: 9\n  storage_identifier: mcap\n  relative_file_paths:\n    - v_0.mcap\n",
    )
    .expect("metadata");
    let a = json(&verify_bag(&truth, &bag, d, pd, &["--json"]));
    let o = verify_bag(&truth, &rb, d, pd, &["--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let b = json(&o);
    for ((name, x), (_, y)) in headline(&a).into_iter().zip(headline(&b)) {
        assert_eq!(x, y, "{name}");
    }
    assert_eq!(b["files"][1]["sha256"], a["files"][1]["sha256"]);
    assert!(b["files"][1]["path"]
        .as_str()
        .is_some_and(|p| p.ends_with("v_0.mcap")));

    // A bag without the touch topic.
    let o = verify_bag(&truth, &bags().join("measurement.mcap"), d, pd, &["--json"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("/verification/touch"), "{}", stderr(&o));
}

#[test]
fn the_shipped_verification_bag_gives_its_recorded_figures() {
    let bag = bags().join("verification.mcap");
    let truth = bags().join("verification.truth.yaml");
    let want: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(bags().join("verification.figures.json")).expect("figures"),
    )
    .expect("figures json");
    let (d, pd) = ("0.025", "0.006");
    for (key, cal) in [
        ("truth", truth.clone()),
        ("nominal", common::nominal_path()),
    ] {
        let o = verify_bag(&cal, &bag, d, pd, &["--json"]);
        assert!(o.status.success(), "{}", stderr(&o));
        let ours = json(&o);
        let theirs = reference_bag(&cal, &bag, d, pd);
        for (((name, a), (_, b)), (_, w)) in headline(&ours)
            .into_iter()
            .zip(headline(&theirs))
            .zip(headline(&want[key]))
        {
            close(name, a, b);
            assert!(
                (a - w).abs() <= 1e-12,
                "{key}: {name} {a:e} m, recorded {w:e} m"
            );
        }
    }

    // The command in bags/README.md remakes the bag and its truth.
    let readme = std::fs::read_to_string(bags().join("README.md")).expect("bags/README.md");
    let text = readme.replace("\\\n", " ");
    let line = text
        .lines()
        .find(|l| {
            l.trim_start()
                .starts_with("target/release/armcmm simulate-verification")
        })
        .expect("the command in bags/README.md");
    let dir = common::temp_dir("verify-bag-remake");
    let mut cmd = common::armcmm();
    cmd.current_dir(common::repo());
    let args: Vec<&str> = line.split_whitespace().skip(1).collect();
    let out = args
        .iter()
        .position(|a| *a == "--output")
        .expect("--output")
        + 1;
    for (i, a) in args.iter().enumerate() {
        if i == out {
            cmd.arg(dir.join("verification.mcap"));
        } else {
            cmd.arg(a);
        }
    }
    let o = cmd.output().expect("run armcmm");
    assert!(o.status.success(), "{}", stderr(&o));
    let read = |p: &Path| {
        armcmm::bag::BagReader::open(p)
            .expect("bag")
            .read_topic::<armcmm::ros::msgs::JointState>(armcmm::verify::bag::TOUCH_TOPIC)
            .expect("touches")
            .0
    };
    assert_eq!(read(&dir.join("verification.mcap")), read(&bag));
    let t = |p: PathBuf| CalibrationFile::read(p).expect("truth");
    let (a, b) = (t(dir.join("verification.truth.yaml")), t(truth));
    assert_eq!(a.params, b.params);
    for key in ["verification", "session"] {
        assert_eq!(a.metadata[key], b.metadata[key], "{key}");
    }
}
