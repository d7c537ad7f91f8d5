//! Gate rollouts per second (thesis 5.1 gate, Rapier wall): a working two-stage controller
//! through the target gate, and theta drawn from the authors' wide initial policy (N(0, 100 I)
//! clipped to +-10, most of which crash or diverge), each with the Rapier wall and with the
//! closed-form wall for comparison.
//!
//! `cargo bench -p sprl-envs --bench gate`

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;
use sprl_core::env::Environment;
use sprl_core::seed::StreamRng;
use sprl_envs::gate::{Gate, GateConfig};
use std::hint::black_box;

const BATCH: usize = 1_000;

/// A named batch of contexts and controller parameters.
type Batch = (&'static str, Vec<[f64; 2]>, Vec<Vec<f64>>);

fn inputs() -> Vec<Batch> {
    let mut r = StreamRng::seed_from_u64(1);
    let contexts: Vec<[f64; 2]> = (0..BATCH)
        .map(|_| [r.random_range(-4.5..-3.5), r.random_range(0.15..0.25)])
        .collect();
    // K1 = 2 I, k1 = -drift, x1 = gate_x; K2 = 5 I, k2 = -drift, x2 = 0: passes and succeeds.
    let good: Vec<Vec<f64>> = contexts
        .iter()
        .map(|c| {
            vec![
                2.0, 0.0, 0.0, 2.0, -5.0, 1.0, c[0], 5.0, 0.0, 0.0, 5.0, -5.0, 1.0, 0.0,
            ]
        })
        .collect();
    let wide: Vec<Vec<f64>> = (0..BATCH)
        .map(|_| {
            (0..14)
                .map(|_| (10.0 * r.sample::<f64, _>(StandardNormal)).clamp(-10.0, 10.0))
                .collect()
        })
        .collect();
    vec![
        ("good-controller", contexts.clone(), good),
        ("initial-policy", contexts, wide),
    ]
}

fn bench(c: &mut Criterion) {
    let gate = Gate::new(&GateConfig::thesis()).expect("valid config");
    let mut group = c.benchmark_group("gate-rollout");
    group.throughput(Throughput::Elements(BATCH as u64));
    for (name, contexts, thetas) in inputs() {
        group.bench_function(format!("{name}/rapier"), |b| {
            b.iter(|| {
                let mut rng = StreamRng::seed_from_u64(2);
                let mut sum = 0.0;
                for (c, t) in contexts.iter().zip(&thetas) {
                    sum += gate.rollout(c, t, &mut rng, None).expect("valid").reward;
                }
                black_box(sum)
            })
        });
        group.bench_function(format!("{name}/analytic"), |b| {
            b.iter(|| {
                let mut rng = StreamRng::seed_from_u64(2);
                let mut sum = 0.0;
                for (c, t) in contexts.iter().zip(&thetas) {
                    sum += gate
                        .simulate_analytic(c, t, &mut rng, None)
                        .expect("valid")
                        .action_cost;
                }
                black_box(sum)
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
