//! The batch model API against its floor, one core, batches of 1,000 poses.
//!
//! Run: `cargo bench --bench batch_model`. Five kernels are timed round-robin in the same
//! run, so load on a shared machine hits them alike: the floor (six `f64::sin_cos` calls
//! per pose, summed), the batch's own vectorised `sin_cos` on the same six angles, batch
//! positions, batch positions with the 3×24 Jacobian, and the Jacobian's store floor (the
//! 55 of its 72 rows that change from pose to pose written with `fill`, no arithmetic).
//! The Jacobian's buffer is reused from batch to batch, as the calibration engine reuses
//! it: its 17 constant entries per pose ([`armcmm::model::CONSTANT_ENTRIES`]) are
//! written on the first call only. Each round times every kernel
//! over a short window (a few batches); the figure is the best window of 200 rounds (the
//! one least disturbed by other processes), with the median beside it as the spread.
//! Targets: positions ≤ 15 ns/pose, with the Jacobian ≤ 30 ns/pose.

use armcmm::model::batch::{
    positions, positions_and_jacobians, sin_cos_columns, Jacobians, JointColumns, Positions,
};
use armcmm::model::CONSTANT_ENTRIES;
use armcmm::{CalibrationFile, Joints};
use rand::{Rng, SeedableRng};
use std::hint::black_box;
use std::time::Instant;

const POSES: usize = 1000;
const ROUNDS: usize = 200;
/// Batches per timing window.
const REPEAT: usize = 20;

/// The floor: the six `sin_cos` calls every pose needs, summed so none is optimised away.
#[inline(never)]
fn six_sin_cos(poses: &[Joints]) -> f64 {
    let mut acc = 0.0;
    for q in poses {
        for x in q {
            let (s, c) = x.sin_cos();
            acc += s + c;
        }
    }
    acc
}

fn main() {
    let params = CalibrationFile::read(concat!(env!("CARGO_MANIFEST_DIR"), "/bags/nominal.yaml"))
        .expect("nominal geometry")
        .params;
    let mut rng = rand::rngs::StdRng::seed_from_u64(7);
    let poses: Vec<Joints> = (0..POSES)
        .map(|_| std::array::from_fn(|_| rng.gen_range(-3.1..3.1)))
        .collect();
    let cols = JointColumns::from_poses(&poses);
    let flat: Vec<f64> = poses.iter().flatten().copied().collect();
    let (mut s, mut c) = (Vec::new(), Vec::new());
    let (mut out, mut out2) = (Positions::new(), Positions::new());
    let mut jac = Jacobians::new();
    let mut stores = vec![0.0; 72 * POSES];
    let variable_rows: Vec<usize> = (0..72)
        .filter(|r| CONSTANT_ENTRIES.iter().all(|(c, _)| c != r))
        .collect();
    let mut fill_value = 0.0;

    let mut kernels: Vec<(&str, Box<dyn FnMut()>)> = vec![
        (
            "floor: six f64::sin_cos per pose",
            Box::new(|| {
                black_box(six_sin_cos(black_box(&poses)));
            }),
        ),
        (
            "batch sin_cos, six per pose",
            Box::new(|| sin_cos_columns(black_box(&flat), &mut s, &mut c)),
        ),
        (
            "batch positions",
            Box::new(|| positions(black_box(&params), black_box(&cols), &mut out)),
        ),
        (
            "batch positions + Jacobian",
            Box::new(|| {
                positions_and_jacobians(black_box(&params), black_box(&cols), &mut out2, &mut jac)
            }),
        ),
        (
            "store floor: 55 f64 per pose (fill)",
            Box::new(|| {
                fill_value += 1.0;
                for &r in &variable_rows {
                    stores[r * POSES..(r + 1) * POSES].fill(black_box(fill_value));
                }
                black_box(&mut stores);
            }),
        ),
    ];
    let mut times: Vec<Vec<f64>> = vec![Vec::new(); kernels.len()];
    for (_, k) in kernels.iter_mut() {
        k(); // warm up: allocations, caches
    }
    for _ in 0..ROUNDS {
        for ((_, k), t) in kernels.iter_mut().zip(times.iter_mut()) {
            // One untimed batch first: each window starts with its own data in cache, not
            // evicted by the kernel before it (the Jacobian and the fill write 576 kB).
            k();
            let t0 = Instant::now();
            for _ in 0..REPEAT {
                k();
            }
            t.push(t0.elapsed().as_secs_f64() * 1e9 / (REPEAT * POSES) as f64);
        }
    }
    println!("batch model, {POSES} poses per batch, one core (ns per pose; best window of {ROUNDS}, median):");
    let mut best = Vec::new();
    for ((name, _), t) in kernels.iter().zip(times.iter_mut()) {
        t.sort_by(f64::total_cmp);
        let (b, m) = (t[0], t[t.len() / 2]);
        best.push(b);
        println!("  {name:<36} {b:>7.2}   (median {m:>7.2})");
    }
    let floor = best[0];
    println!(
        "  positions: {:.2} ns/pose = {:.2}x the floor (target <= 15 ns: {}); with Jacobian: {:.2} ns/pose = {:.2}x the floor (target <= 30 ns: {})",
        best[2],
        best[2] / floor,
        if best[2] <= 15.0 { "met" } else { "NOT met" },
        best[3],
        best[3] / floor,
        if best[3] <= 30.0 { "met" } else { "NOT met" },
    );
    println!(
        "  the Jacobian's {} outputs per pose that change alone take {:.2} ns/pose to write; its arithmetic beyond the positions: {:.2} ns/pose if none of it overlapped the stores",
        variable_rows.len(),
        best[4],
        best[3] - best[2] - best[4],
    );
}
