//! Chapter 7's two variants of SPRL (`sprl-kl-bound`, `sprl-wasserstein`, docs/extensions.md)
//! go through the same `sprl train`, recording and `sprl bag verify` as SPRL: a run is a pure
//! function of setting and seed (two runs give the same metrics.csv byte for byte), its bag
//! recomputes bit for bit, and the variant's dual is the one that ran (the target bound is
//! active, the transport penalty weight is on).

use std::path::Path;

mod bag_support;
use bag_support::{scratch, sprl};

/// The schedules of the shipped gate-precision setting start at iteration 150; these start
/// at 3, so that 8 iterations exercise the variants' duals: a reachable threshold, then one
/// the step bound cannot reach (relaxed at the multiplier cap), and the penalty weight 30.
const OVERRIDES: [&str; 4] = [
    "-p",
    "update.target_bound.threshold:={mode: steps, iterations: [0, 3, 6], values: [.inf, 108.0, 1.0]}",
    "-p",
    "update.wasserstein.alpha:={mode: steps, iterations: [0, 3], values: [0.0, 30.0]}",
];

fn train(cwd: &Path, algorithm: &str, out: &str, bag: &str) -> String {
    let mut args = vec![
        "train",
        "--quiet",
        "--algorithm",
        algorithm,
        "--iterations",
        "8",
        "--seed",
        "5",
        "--out",
        out,
        "--bag",
        bag,
    ];
    args.extend(OVERRIDES);
    let (ok, stdout, stderr) = sprl(cwd, &args);
    assert!(ok, "{stdout}{stderr}");
    std::fs::read_to_string(cwd.join(out).join("metrics.csv")).unwrap()
}

/// The `alpha` column (the target multiplier of `sprl-kl-bound`, the penalty weight of
/// `sprl-wasserstein`) of each metrics row.
fn alphas(metrics: &str) -> Vec<f64> {
    metrics
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(1).unwrap().parse().unwrap())
        .collect()
}

#[test]
fn both_variants_train_deterministically_and_their_bags_recompute() {
    let cwd = scratch("extensions");
    for algorithm in ["sprl-kl-bound", "sprl-wasserstein"] {
        let a = train(
            &cwd,
            algorithm,
            &format!("runs/{algorithm}-a"),
            &format!("bags/{algorithm}-a"),
        );
        let b = train(
            &cwd,
            algorithm,
            &format!("runs/{algorithm}-b"),
            &format!("bags/{algorithm}-b"),
        );
        assert_eq!(a, b, "{algorithm}: two runs of one seed differ");
        let alpha = alphas(&a);
        assert!(
            alpha[..3].iter().all(|v| *v == 0.0),
            "{algorithm}: {alpha:?}"
        );
        match algorithm {
            // the bound bites at iteration 3 (later the distribution keeps it by itself);
            // from 6 on it is out of reach: the cap
            "sprl-kl-bound" => {
                assert!(alpha[3] > 0.0 && alpha[3] < 1e6, "{alpha:?}");
                assert!(alpha[4..6].iter().all(|v| *v < 1e6), "{alpha:?}");
                assert!(alpha[6..].iter().all(|v| *v == 1e6), "{alpha:?}");
            }
            _ => assert!(alpha[3..].iter().all(|v| *v == 30.0), "{alpha:?}"),
        }
        let (ok, out, err) = sprl(&cwd, &["bag", "verify", &format!("bags/{algorithm}-a")]);
        assert!(ok, "{algorithm}: {out}{err}");
        assert!(
            out.contains("8 of 8 updates recomputed bit for bit"),
            "{algorithm}: {out}"
        );
    }
}

/// The shipped gate-precision schedule of `sprl-kl-bound`, seed 8, holds the target
/// multiplier at its cap (1e6) in iterations 257 to 259. At iteration 260 an inner solve of
/// the SPRL dual (eta_mu held, temperature about 4e6) fell to L-BFGS, which then ran its
/// 20,000 iterations: its gradient in the solver's coordinates (`omega / t`) stayed at 1e-5,
/// where the gradient in `omega` was 8e-11, long converged. L-BFGS now also stops on the
/// natural gradient, and the run goes on past that update.
#[test]
fn kl_bound_at_its_multiplier_cap_solves_where_the_scaled_gradient_cannot_reach_tolerance() {
    let cwd = scratch("extensions-cap");
    let (ok, stdout, stderr) = sprl(
        &cwd,
        &[
            "train",
            "--quiet",
            "--no-record",
            "--setting",
            "gate-precision",
            "--algorithm",
            "sprl-kl-bound",
            "--seed",
            "8",
            "--iterations",
            "262",
            "--out",
            "run",
        ],
    );
    assert!(ok, "{stdout}{stderr}");
    let metrics = std::fs::read_to_string(cwd.join("run/metrics.csv")).unwrap();
    let alpha = alphas(&metrics);
    assert_eq!(alpha.len(), 262, "one row per update: {metrics}");
    assert!(
        alpha[257..260].iter().all(|a| *a == 1e6),
        "the multiplier is at its cap before iteration 260: {:?}",
        &alpha[250..]
    );
    assert!(
        alpha[260..].iter().all(|a| a.is_finite() && *a >= 0.0),
        "iterations 260 and 261 solved: {:?}",
        &alpha[250..]
    );
}
