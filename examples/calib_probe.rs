use armcmm::calib::*;
use armcmm::*;
use rand::{Rng, SeedableRng};
fn main() {
    let nom = CalibrationFile::read("bags/nominal.yaml").unwrap();
    let mut rng = rand::rngs::StdRng::seed_from_u64(1);
    let mut truth = nom.params;
    for i in 0..24 {
        truth.0[i] += nom.search_range[i] * rng.gen_range(-0.5..0.5);
    }
    let m: usize = std::env::args()
        .nth(1)
        .map(|s| s.parse().unwrap())
        .unwrap_or(100);
    let pts: Vec<ControlPoint> = (0..m)
        .map(|_| {
            let q: Joints = std::array::from_fn(|_| rng.gen_range(-3.1..3.1));
            ControlPoint {
                joints: q,
                reference: model::position(&truth, &q),
            }
        })
        .collect();
    let id = identifiability(&nom.params, &pts, 1e-8).unwrap();
    println!(
        "rank {} cond {:e} smallest {:e}",
        id.rank, id.condition_number, id.smallest_singular_value
    );
    println!("sv {:?}", id.singular_values);
    println!("null {:?}", id.names());
    for meth in ["lm", "gn", "default"] {
        let opts = Options {
            method: meth.parse().unwrap(),
            ..Default::default()
        };
        let t = std::time::Instant::now();
        let r = calibrate(&nom, &pts, &opts, &mut |_| true).unwrap();
        println!(
            "{meth}: before {:e} after {:e} val {:e} it {} ev {} tot {} {:?} out {:?} conv {}",
            r.rms_before,
            r.rms_after,
            r.rms_validation,
            r.iterations,
            r.evaluations,
            r.total_evaluations,
            t.elapsed(),
            r.outliers,
            r.converged
        );
    }
}
