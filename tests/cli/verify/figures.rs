//! Every figure against the independent numpy/scipy computation.

use super::*;

#[test]
fn every_figure_matches_the_numpy_scipy_reference() {
    let dir = common::temp_dir("verify-ref");
    let nom = nominal();
    let d = format!("{SPHERE_D:?}");
    let pd = format!("{PROBE_D:?}");
    // The nominal geometry under test on a session of a true arm (figures of tens of µm to
    // mm), and a nearly right geometry, 0.2 % of the way from the truth to the nominal
    // (figures of µm): both through both computations.
    for (k, seed) in [81u64, 82].into_iter().enumerate() {
        let t = calib_support::truth(&nom, 0.5, seed);
        let sdir = dir.join(format!("s{k}"));
        std::fs::create_dir_all(&sdir).expect("session dir");
        let s = session(&sdir, &t, seed + 10);
        let cal = dir.join(format!("cal{k}.yaml"));
        let mut p = nom.params;
        if k == 1 {
            for (v, w) in p.0.iter_mut().zip(t.0.iter()) {
                *v = 0.002 * *v + 0.998 * w;
            }
        }
        write_cal(&cal, &p);
        let o = verify(&[session_args(&cal, &s, &d, &pd), vec![os("--json")]].concat());
        assert!(o.status.success(), "{}", stderr(&o));
        let ours = json(&o);

        let theirs = common::python_json(
            "verify_reference.py",
            [
                cal.as_os_str(),
                "--seats".as_ref(),
                s.seats.as_os_str(),
                "--lengths".as_ref(),
                s.lengths.as_os_str(),
                "--sphere".as_ref(),
                s.sphere.as_os_str(),
                "--sphere-diameter".as_ref(),
                d.as_ref(),
                "--probe-diameter".as_ref(),
                pd.as_ref(),
            ],
        );

        close(
            "spat.max",
            f(&ours["spat"]["max"]),
            f(&theirs["spat"]["max"]),
        );
        close(
            "spat.two_rms",
            f(&ours["spat"]["two_rms"]),
            f(&theirs["spat"]["two_rms"]),
        );
        let seats = ours["spat"]["seats"].as_array().expect("seats");
        assert_eq!(seats.len(), 5);
        for seat in seats {
            let label = seat["seat"].as_str().expect("label");
            let r = &theirs["spat"]["seats"][label];
            close(&format!("seat {label} max"), f(&seat["max"]), f(&r["max"]));
            close(
                &format!("seat {label} two_rms"),
                f(&seat["two_rms"]),
                f(&r["two_rms"]),
            );
            let (a, b) = (
                seat["deviations"].as_array().expect("deviations"),
                r["deviations"].as_array().expect("deviations"),
            );
            assert_eq!(a.len(), 8);
            assert_eq!(a.len(), b.len());
            for (i, (x, y)) in a.iter().zip(b).enumerate() {
                close(&format!("seat {label} δ{i}"), f(x), f(y));
            }
        }
        let (a, b) = (
            ours["e_uni"]["errors"].as_array().expect("errors"),
            theirs["e_uni"]["errors"].as_array().expect("errors"),
        );
        assert_eq!(a.len(), 7);
        assert_eq!(a.len(), b.len());
        for (i, (x, y)) in a.iter().zip(b).enumerate() {
            close(&format!("E of placement {}", i + 1), f(x), f(y));
        }
        close(
            "e_uni.max_abs",
            f(&ours["e_uni"]["max_abs"]),
            f(&theirs["e_uni"]["max_abs"]),
        );
        close("p_size", f(&ours["p_size"]), f(&theirs["p_size"]));
        close("p_form", f(&ours["p_form"]), f(&theirs["p_form"]));
        close("l_dia", f(&ours["l_dia"]), f(&theirs["l_dia"]));
        // The groups entering l_dia: the five of 5 touches, not the one of 3.
        let groups = ours["articulation"]["groups"].as_array().expect("groups");
        assert_eq!(groups.len(), 5, "{groups:?}");
        assert_eq!(
            theirs["groups"].as_object().expect("groups").len(),
            5,
            "{}",
            theirs["groups"]
        );
        for g in groups {
            let label = g["group"].as_str().expect("label");
            for axis in 0..3 {
                close(
                    &format!("group {label} centre[{axis}]"),
                    f(&g["centre"][axis]),
                    f(&theirs["groups"][label][axis]),
                );
            }
        }
        assert_eq!(ours["articulation"]["ignored"][0]["group"], "short");
        for axis in 0..3 {
            close(
                &format!("sphere centre[{axis}]"),
                f(&ours["sphere"]["centre"][axis]),
                f(&theirs["sphere"]["centre"][axis]),
            );
        }
        // No MPE given: nothing judged, and the data's hashes are reported.
        assert_eq!(ours["pass"], serde_json::json!({}));
        assert_eq!(ours["files"].as_array().map(Vec::len), Some(4));
        // The figures are what they claim to be in size: the nominal geometry (errors of
        // up to 1 mm and 0.5°) is far off; the nearly right one within tens of µm.
        let spat_max = f(&ours["spat"]["max"]);
        if k == 0 {
            assert!(spat_max > 1e-4, "nominal geometry: spat.max {spat_max}");
        } else {
            assert!(spat_max < 1e-4, "near-true geometry: spat.max {spat_max}");
        }
    }
}
