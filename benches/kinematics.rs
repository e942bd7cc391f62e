//! Forward kinematics and position+Jacobian against the floor: six `sin_cos` calls.
//!
//! Run: `cargo bench --bench kinematics`. Each group measures the floor in the same run,
//! so the README's ratios compare like with like.

use armcmm::model::{position, position_and_jacobian_into, Jacobian};
use armcmm::{CalibrationFile, Joints};
use criterion::{black_box, criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use rand::{Rng, SeedableRng};

fn poses(n: usize) -> Vec<Joints> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(7);
    (0..n)
        .map(|_| std::array::from_fn(|_| rng.gen_range(-3.1..3.1)))
        .collect()
}

/// The floor: the six `sin_cos` calls every pose needs, summed so none is optimised away.
#[inline(never)]
fn six_sin_cos(q: &Joints) -> f64 {
    let mut acc = 0.0;
    for x in q {
        let (s, c) = x.sin_cos();
        acc += s + c;
    }
    acc
}

fn bench(c: &mut Criterion) {
    let params = CalibrationFile::read(concat!(env!("CARGO_MANIFEST_DIR"), "/bags/nominal.yaml"))
        .expect("nominal geometry")
        .params;
    let one = poses(1)[0];
    let batch = poses(100);

    let mut g = c.benchmark_group("one_pose");
    g.bench_function("floor_six_sin_cos", |b| {
        b.iter(|| six_sin_cos(black_box(&one)))
    });
    g.bench_function("position", |b| {
        b.iter(|| position(black_box(&params), black_box(&one)))
    });
    let mut jac = Jacobian::zeros();
    g.bench_function("position_and_jacobian", |b| {
        b.iter(|| position_and_jacobian_into(black_box(&params), black_box(&one), &mut jac))
    });
    g.finish();

    let mut g = c.benchmark_group("batch_100");
    g.throughput(Throughput::Elements(batch.len() as u64));
    g.bench_function("floor_six_sin_cos", |b| {
        b.iter(|| batch.iter().map(|q| six_sin_cos(black_box(q))).sum::<f64>())
    });
    g.bench_function("position", |b| {
        b.iter_batched_ref(
            || Vec::with_capacity(batch.len()),
            |out| {
                out.clear();
                out.extend(batch.iter().map(|q| position(black_box(&params), q)));
            },
            BatchSize::SmallInput,
        )
    });
    g.bench_function("position_and_jacobian", |b| {
        b.iter_batched_ref(
            || vec![(nalgebra::Vector3::zeros(), Jacobian::zeros()); batch.len()],
            |out| {
                for (q, (p, j)) in batch.iter().zip(out.iter_mut()) {
                    *p = position_and_jacobian_into(black_box(&params), q, j);
                }
            },
            BatchSize::SmallInput,
        )
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
