//! Control-point and joint CSV: any bytes give rows or an error with a line number, never a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(points) = armcmm::csv::read_control_points(data, "fuzz") {
        for p in &points {
            assert!(p.joints.iter().all(|v| v.is_finite()));
            assert!(p.reference.iter().all(|v| v.is_finite()));
        }
        // What was read writes back and reads again to the same values.
        let mut out = Vec::new();
        armcmm::csv::write_control_points(&mut out, &points).unwrap();
        let again = armcmm::csv::read_control_points(&out[..], "again").unwrap();
        assert_eq!(again, points);
    }
    let _ = armcmm::csv::read_joints(data, "fuzz");
});
