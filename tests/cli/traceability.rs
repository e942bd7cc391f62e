//! What a calibration file written by `armcmm calibrate` claims is true: what it says it
//! held at nominal is at nominal, its inputs' SHA-256 are those of the files (recomputed
//! by `sha256sum`), its version is the binary's, its options and damage are recorded, and
//! its description is its own.

use crate::support::common;

use armcmm::{CalibrationFile, PARAM_NAMES};
use serde_norway::Value;
use std::path::Path;
use std::process::Output;

fn calibrate(args: &[&str]) -> Output {
    common::armcmm()
        .arg("calibrate")
        .args(args)
        .env("RUST_LOG", "warn")
        .output()
        .expect("run armcmm")
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

fn entry(cal: &CalibrationFile) -> &Value {
    cal.metadata.get("calibration").expect("calibration: entry")
}

fn names(v: &Value, key: &str) -> Vec<String> {
    match v.get(key) {
        None => Vec::new(),
        Some(seq) => seq
            .as_sequence()
            .unwrap_or_else(|| panic!("{key} is a list"))
            .iter()
            .map(|x| x.as_str().expect("a name").to_string())
            .collect(),
    }
}

/// Every parameter the file lists as held at nominal has exactly its nominal value; the
/// four that do not enter the position are always listed; every unidentifiable
/// combination is listed either as held or as not held.
fn check_held(cal: &CalibrationFile, nominal: &CalibrationFile) -> (Vec<String>, Vec<String>) {
    let e = entry(cal);
    let held = names(e, "unidentifiable_held_at_nominal");
    let not_held = names(e, "unidentifiable_not_held");
    for single in ["d0", "s0", "alpha_offset0", "alpha_offset3"] {
        assert!(held.iter().any(|h| h == single), "{single} held: {held:?}");
    }
    for name in &held {
        if let Some(i) = PARAM_NAMES.iter().position(|p| p == name) {
            assert_eq!(
                cal.params.0[i], nominal.params.0[i],
                "{name} is listed as held at nominal"
            );
        }
        assert!(!not_held.contains(name), "{name} both held and not");
    }
    assert_eq!(held.len() + not_held.len(), 6, "{held:?} {not_held:?}");
    (held, not_held)
}

#[test]
fn ga_result_file_holds_at_nominal_every_parameter_it_lists_as_held() {
    let dir = common::temp_dir("trace-ga");
    let out = dir.join("ga.yaml");
    let nominal = CalibrationFile::read(common::nominal_path()).expect("nominal");
    let bag = common::repo().join("bags").join("calibration.mcap");
    let o = calibrate(&[
        "--method",
        "ga",
        "--generations",
        "2000",
        "--folds",
        "0",
        "--nominal",
        s(&common::nominal_path()),
        "--bag",
        s(&bag),
        "--output",
        s(&out),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let cal = CalibrationFile::read(&out).expect("GA result");
    let (_, not_held) = check_held(&cal, &nominal);
    // On this session the GA's best is kept for the combinations (projecting it would
    // raise E): the file says so rather than claiming them held.
    assert!(
        !not_held.is_empty(),
        "the GA's combinations are not held here"
    );
    // The default method holds every direction.
    let out = dir.join("default.yaml");
    let o = calibrate(&[
        "--nominal",
        s(&common::nominal_path()),
        "--bag",
        s(&bag),
        "--output",
        s(&out),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (held, not_held) = check_held(&CalibrationFile::read(&out).expect("result"), &nominal);
    assert_eq!((held.len(), not_held.len()), (6, 0));
}

fn sha256sum(p: &Path) -> String {
    let o = std::process::Command::new("sha256sum")
        .arg(p)
        .output()
        .expect("run sha256sum");
    assert!(o.status.success());
    String::from_utf8(o.stdout).expect("utf-8")[..64].to_string()
}

fn inputs(cal: &CalibrationFile) -> Vec<(String, String, String)> {
    entry(cal)
        .get("inputs")
        .and_then(Value::as_sequence)
        .expect("inputs: list")
        .iter()
        .map(|i| {
            let f = |k: &str| i.get(k).and_then(Value::as_str).expect(k).to_string();
            (f("role"), f("path"), f("sha256"))
        })
        .collect()
}

#[test]
fn calibration_file_records_inputs_with_sha256_version_options_and_its_own_description() {
    let dir = common::temp_dir("trace-inputs");
    let nominal_path = dir.join("nominal.yaml");
    std::fs::copy(common::nominal_path(), &nominal_path).expect("copy nominal");
    let nominal = CalibrationFile::read(&nominal_path).expect("nominal");
    let bag = common::repo().join("bags").join("calibration.mcap");
    let version = {
        let o = common::armcmm().arg("--version").output().expect("run");
        String::from_utf8(o.stdout)
            .expect("utf-8")
            .trim()
            .to_string()
    };
    assert_eq!(version, format!("armcmm {}", env!("CARGO_PKG_VERSION")));

    // From the bag.
    let out = dir.join("from-bag.yaml");
    let o = calibrate(&[
        "--nominal",
        s(&nominal_path),
        "--bag",
        s(&bag),
        "--seed",
        "7",
        "--window",
        "0.04",
        "--output",
        s(&out),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let cal = CalibrationFile::read(&out).expect("result");
    assert_eq!(
        inputs(&cal),
        vec![
            (
                "nominal".into(),
                s(&nominal_path).into(),
                sha256sum(&nominal_path)
            ),
            ("bag".into(), s(&bag).into(), sha256sum(&bag)),
        ]
    );
    let e = entry(&cal);
    assert_eq!(
        e.get("armcmm_version").and_then(Value::as_str),
        Some(env!("CARGO_PKG_VERSION"))
    );
    let opt = e.get("options").expect("options");
    assert_eq!(opt.get("method").and_then(Value::as_str), Some("default"));
    assert_eq!(opt.get("seed").and_then(Value::as_u64), Some(7));
    assert_eq!(opt.get("window_s").and_then(Value::as_f64), Some(0.04));
    assert_eq!(opt.get("prior").and_then(Value::as_bool), Some(true));
    assert!(e
        .get("pairing")
        .and_then(Value::as_str)
        .expect("pairing")
        .contains("paired"));
    assert_eq!(
        e.get("input_damage")
            .and_then(Value::as_sequence)
            .map(Vec::len),
        Some(0),
        "the shipped bag is intact"
    );
    let desc = cal
        .metadata
        .get("description")
        .and_then(Value::as_str)
        .expect("description");
    assert_ne!(
        Some(desc),
        nominal.metadata.get("description").and_then(Value::as_str)
    );
    assert!(
        desc.contains("calibration.mcap") && desc.contains(env!("CARGO_PKG_VERSION")),
        "{desc}"
    );

    // From a points file, and from a damaged (truncated) copy of the bag.
    let csv = dir.join("points.csv");
    let o = common::armcmm()
        .args(["points", "--bag", s(&bag)])
        .output()
        .expect("run points");
    assert!(o.status.success());
    std::fs::write(&csv, &o.stdout).expect("write points");
    let out = dir.join("from-points.yaml");
    let o = calibrate(&[
        "--nominal",
        s(&nominal_path),
        "--points",
        s(&csv),
        "--output",
        s(&out),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let cal = CalibrationFile::read(&out).expect("result");
    assert_eq!(
        inputs(&cal)[1],
        ("points".into(), s(&csv).into(), sha256sum(&csv))
    );

    let bytes = std::fs::read(&bag).expect("read bag");
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 4 / 5]).expect("write cut bag");
    let out = dir.join("from-cut.yaml");
    let o = calibrate(&[
        "--nominal",
        s(&nominal_path),
        "--bag",
        s(&cut),
        "--output",
        s(&out),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let cal = CalibrationFile::read(&out).expect("result");
    assert_eq!(
        inputs(&cal)[1],
        ("bag".into(), s(&cut).into(), sha256sum(&cut))
    );
    let damage = entry(&cal)
        .get("input_damage")
        .and_then(Value::as_sequence)
        .expect("input_damage");
    assert!(!damage.is_empty(), "the truncation is recorded");
    assert!(
        damage
            .iter()
            .all(|d| d.as_str().is_some_and(|d| d.contains("cut.mcap"))),
        "{damage:?}"
    );
}
