//! What decoding hostile bytes allocates: a length prefix of 2^31 (or any other) must cost no
//! more memory than the input it came in. Every 32-bit word of a valid encoding of each message
//! is set, in turn, to 2^31, 2^32 - 1 and 2^31 - 1 (so every sequence count and string length is
//! hit), and the bytes allocated during the decode are counted by an instrumented global
//! allocator. One test in its own binary, so no other test's allocations are counted.
//!
//! The decoder (cdr-encoding, under rustdds) checks a string's length against the remaining
//! input before copying, and gives serde no size hint for a sequence, so serde's `Vec` reserves
//! nothing from the count; this test is what notices if a new version starts to (serde would
//! then reserve up to 1 MiB per sequence from a count of 2^31).

use std::alloc::System;

use sprl_msgs::foreign::geometry_msgs::Point;
use sprl_msgs::foreign::visualization_msgs::{Marker, MarkerArray};
use sprl_msgs::msg::*;
use sprl_msgs::{decode, encode};
use stats_alloc::{INSTRUMENTED_SYSTEM, Region, StatsAlloc};

#[global_allocator]
static GLOBAL: &StatsAlloc<System> = &INSTRUMENTED_SYSTEM;

/// The bound: a fixed allowance for the error (its text and the field path) and the
/// message's fixed-size parts, plus a multiple of the input for what it holds.
fn bound(input: usize) -> usize {
    4096 + 16 * input
}

/// Bytes allocated while `f` runs.
fn allocated(f: impl FnOnce()) -> usize {
    let region = Region::new(GLOBAL);
    f();
    region.change().bytes_allocated + region.change().bytes_reallocated.max(0) as usize
}

/// The largest allocation of any decode of `valid` with one word replaced, and where.
fn worst<T: serde::de::DeserializeOwned>(valid: &[u8]) -> (usize, usize, u32, usize) {
    let mut worst = (0, 0, 0, 0);
    for at in 4..valid.len().saturating_sub(3) {
        for word in [0x8000_0000u32, u32::MAX, 0x7fff_ffff] {
            let mut bytes = valid.to_vec();
            bytes[at..at + 4].copy_from_slice(&word.to_le_bytes());
            let n = allocated(|| {
                let _ = std::hint::black_box(decode::<T>(&bytes));
            });
            if n > worst.0 {
                worst = (n, at, word, bytes.len());
            }
        }
    }
    worst
}

fn assert_bounded<T: serde::de::DeserializeOwned>(name: &str, valid: Vec<u8>) {
    let (n, at, word, len) = worst::<T>(&valid);
    println!("{name}: at most {n} bytes allocated decoding {len} bytes (word {word:#x} at {at})");
    assert!(
        n <= bound(len),
        "{name}: decoding {len} bytes with {word:#x} at byte {at} allocated {n} bytes (bound {})",
        bound(len)
    );
}

#[test]
fn length_prefixes_allocate_no_more_than_the_input_holds() {
    // The measurement itself sees a decode's allocations: 10,000 floats are 80,000 bytes.
    let big = encode(&Weights {
        policy_weights: vec![0.5; 10_000],
        ..Weights::default()
    })
    .unwrap();
    let n = allocated(|| {
        let _ = std::hint::black_box(decode::<Weights>(&big));
    });
    assert!(
        n >= 80_000,
        "decoding 10,000 floats allocated {n} bytes: the measurement is blind"
    );

    let run_id = "gate-precision/sprl/seed-7".to_string();
    assert_bounded::<ContextBatch>(
        "ContextBatch",
        encode(&ContextBatch {
            run_id: run_id.clone(),
            iteration: 3,
            dim: 2,
            contexts: vec![0.5; 6],
        })
        .unwrap(),
    );
    assert_bounded::<EpisodeRequestBatch>(
        "EpisodeRequestBatch",
        encode(&EpisodeRequestBatch {
            run_id: run_id.clone(),
            iteration: 4,
            episodes: vec![3, 9, 17],
            attempts: vec![0, 1, 0],
            context_dim: 2,
            theta_dim: 14,
            contexts: vec![-4.0, 0.2, 1.0, 0.3, 2.5, 0.1],
            thetas: vec![1.0; 3 * 14],
        })
        .unwrap(),
    );
    assert_bounded::<EpisodeResultBatch>(
        "EpisodeResultBatch",
        encode(&EpisodeResultBatch {
            run_id: run_id.clone(),
            iteration: 4,
            episodes: vec![3, 9, 17],
            rewards: vec![-1.5, 0.25, 3.0],
            successes: vec![false, true, false],
            worker: "environment-1".into(),
        })
        .unwrap(),
    );
    assert_bounded::<EpisodeRetry>(
        "EpisodeRetry",
        encode(&EpisodeRetry {
            run_id: run_id.clone(),
            iteration: 1,
            episodes: vec![1, 2, 3],
        })
        .unwrap(),
    );
    assert_bounded::<ContextDistribution>(
        "ContextDistribution",
        encode(&ContextDistribution {
            run_id: run_id.clone(),
            mean: vec![0.0; 2],
            covariance: vec![1.0; 4],
            ..ContextDistribution::default()
        })
        .unwrap(),
    );
    assert_bounded::<Policy>(
        "Policy",
        encode(&Policy {
            run_id: run_id.clone(),
            mean_weights: vec![0.1; 6],
            covariance: vec![1.0; 4],
            ..Policy::default()
        })
        .unwrap(),
    );
    assert_bounded::<Weights>(
        "Weights",
        encode(&Weights {
            run_id: run_id.clone(),
            iteration: 2,
            policy_weights: vec![0.5; 4],
            context_weights: vec![0.5; 4],
        })
        .unwrap(),
    );
    assert_bounded::<IterationSummary>(
        "IterationSummary",
        encode(&IterationSummary {
            run_id,
            ..IterationSummary::default()
        })
        .unwrap(),
    );
    let marker = Marker {
        ns: "contexts".into(),
        points: vec![Point::default(); 3],
        text: "t".into(),
        ..Marker::default()
    };
    assert_bounded::<MarkerArray>(
        "MarkerArray",
        encode(&MarkerArray {
            markers: vec![marker.clone(), marker],
        })
        .unwrap(),
    );
}
