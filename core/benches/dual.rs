//! One evaluation of the stable SPRL dual (4.15) on a gate-like buffer (1000 samples, 51
//! value features), with and without its Hessian: the work of one Newton step and of one
//! line-search trial.
//!
//! `cargo bench -p sprl-core --bench dual`

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{DMatrix, DVector};
use rand::Rng;
use sprl_core::dual::SprlDual;
use sprl_core::seed::{Stream, stream};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let (n, f) = (1000, 51);
    let mut rng = stream(1, Stream::Episode, 0, 0);
    let phi = DMatrix::from_fn(n, f, |_, j| if j == 0 { 1.0 } else { rng.random::<f64>() });
    let rewards: Vec<f64> = (0..n)
        .map(|i| 10.0 * rng.random::<f64>() + 5.0 * phi[(i, 1)])
        .collect();
    let ratio: Vec<f64> = (0..n).map(|_| rng.random_range(-3.0..1.0)).collect();
    let dual = SprlDual::new(&rewards, &phi, &ratio, 1.0, 0.25, 1e-8).expect("valid dual");
    let mut x = DVector::from_fn(f + 2, |i, _| 0.01 * i as f64);
    x[0] = 2.0;
    x[1] = 0.5;
    // The dual keeps its last evaluation without Hessian for a Hessian at the same point
    // (`LastPoint`): two points in turn, so that every call evaluates.
    let mut y = x.clone();
    y[2] += 1e-3;
    let points = [x, y];
    let mut group = c.benchmark_group("sprl dual, 1000 x 51");
    let mut k = 0;
    group.bench_function("value and gradient", |b| {
        b.iter(|| {
            k ^= 1;
            dual.evaluate(black_box(&points[k]), false)
        })
    });
    group.bench_function("value, gradient and Hessian", |b| {
        b.iter(|| {
            k ^= 1;
            dual.evaluate(black_box(&points[k]), true)
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
