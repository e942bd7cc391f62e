//! Calibration YAML: any text gives a validated file or an error naming the file, never a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    match armcmm::CalibrationFile::parse(text, Path::new("fuzz.yaml")) {
        Ok(f) => {
            assert!(f.params.0.iter().all(|v| v.is_finite()));
            assert!(f.search_range.iter().all(|v| *v >= 0.0));
            // What was accepted writes back and reads again to the same parameters.
            let back = armcmm::CalibrationFile::parse(&f.to_yaml(), Path::new("again.yaml"))
                .expect("re-read of written file");
            assert_eq!(back.params, f.params);
        }
        Err(e) => assert!(e.to_string().contains("fuzz.yaml")),
    }
});
