//! Every message survives a CDR round trip bit for bit, and the bytes on the wire are the ones
//! a ROS 2 (rmw_cyclonedds / rmw_fastrtps) peer expects: encapsulation header, NUL-terminated
//! strings, natural alignment of each primitive relative to the start of the body.

use sprl_msgs::msg::*;
use sprl_msgs::{SprlMessage, decode, encode};

fn roundtrip<T: SprlMessage + PartialEq>(message: T) {
    let bytes = encode(&message).expect("encode");
    assert_eq!(&bytes[..4], &[0x00, 0x01, 0x00, 0x00], "{}", T::NAME);
    let back: T = decode(&bytes).expect("decode");
    assert_eq!(back, message, "{}", T::NAME);
    // Re-encoding gives the same bytes: floats are carried bit for bit.
    assert_eq!(encode(&back).expect("re-encode"), bytes, "{}", T::NAME);
}

fn run() -> String {
    "gate-precision/sprl/seed-7".to_string()
}

/// The episodes the request and result batches of the tests carry.
const EPISODES: [u32; 4] = [0, 3, 58, 99];

/// A gate iteration's request batch of four episodes (context 2, theta 14), one a repetition.
fn request_batch() -> EpisodeRequestBatch {
    EpisodeRequestBatch {
        run_id: run(),
        iteration: 4,
        episodes: EPISODES.to_vec(),
        attempts: vec![0, 0, 2, 0],
        context_dim: 2,
        theta_dim: 14,
        contexts: vec![-4.0, 0.2, 3.5, 0.05, 0.0, 4.0, f64::MIN_POSITIVE, 1e-300],
        thetas: (0..4 * 14).map(|i| f64::from(i) * 0.7 - 3.0).collect(),
    }
}

/// The results of those four episodes.
fn result_batch() -> EpisodeResultBatch {
    EpisodeResultBatch {
        run_id: run(),
        iteration: 349,
        episodes: EPISODES.to_vec(),
        rewards: vec![-100.0, 1.0 / 3.0, 0.0, 41.25],
        successes: vec![true, false, false, true],
        worker: "/sprl/environment_2".into(),
    }
}

#[test]
fn every_message_round_trips() {
    roundtrip(ContextBatch {
        run_id: run(),
        iteration: -9,
        dim: 2,
        contexts: vec![-4.0, 0.2, 1.0 / 3.0, 0.1, f64::MIN_POSITIVE, 0.5],
    });
    roundtrip(request_batch());
    roundtrip(result_batch());
    // A retry's batch: some episodes of the iteration, asked for again.
    roundtrip(EpisodeRequestBatch {
        episodes: vec![17],
        attempts: vec![3],
        contexts: vec![1.0 / 3.0, 0.25],
        thetas: vec![-0.0; 14],
        ..request_batch()
    });
    // Empty batches are valid on the wire (the graph never publishes one).
    roundtrip(EpisodeRequestBatch {
        run_id: run(),
        iteration: -9,
        ..Default::default()
    });
    roundtrip(EpisodeResultBatch {
        run_id: run(),
        iteration: -9,
        ..Default::default()
    });
    roundtrip(ContextDistribution {
        run_id: run(),
        iteration: 5,
        dim: 2,
        mean: vec![0.0, 0.25],
        covariance: vec![7.0, 1e-300, 1e-300, 0.003],
    });
    roundtrip(Policy {
        run_id: run(),
        iteration: 5,
        features: r#"{"kind":"linear"}"#.into(),
        theta_dim: 2,
        feature_dim: 3,
        mean_weights: vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
        covariance: vec![100.0, 0.5, 0.5, 100.0],
    });
    roundtrip(IterationSummary {
        run_id: run(),
        iteration: 7,
        iterations: 350,
        algorithm: "sprl".into(),
        epsilon: 0.4,
        alpha: 1e-6,
        eta_p: 12.5,
        eta_mu: 0.003,
        mean_reward: 41.25,
        success_rate: 0.07,
        buffer_mean_reward: 30.5,
        evaluated: true,
        eval_reward: 3.5,
        eval_success: 0.0,
        greedy_success: 0.01,
        kl_to_target: 83.2,
        context_entropy: -1.7,
        policy_entropy: 12.25,
        dual_value: 7.5,
        dual_iterations: 31,
        policy_weights_kl: 0.9,
        context_weights_kl: 0.2,
        refit_eta: 0.0,
        refit_kl: 0.39,
        refit_capped: false,
    });
    roundtrip(Weights {
        run_id: run(),
        iteration: 7,
        policy_weights: vec![0.25; 4],
        context_weights: vec![],
    });
    roundtrip(EpisodeRetry {
        run_id: run(),
        iteration: 7,
        episodes: vec![3, 17, 99],
    });
}

#[test]
fn non_finite_values_cross_the_wire_unchanged_and_are_found() {
    let message = EpisodeResultBatch {
        rewards: vec![1.0, -2.0, f64::NAN, f64::INFINITY],
        ..result_batch()
    };
    let back: EpisodeResultBatch = decode(&encode(&message).unwrap()).unwrap();
    assert_eq!(back.rewards[2].to_bits(), f64::NAN.to_bits());
    assert_eq!(back.rewards[3], f64::INFINITY);
    let found = back.first_non_finite().expect("NaN rewards[2] is reported");
    assert_eq!((found.field, found.index), ("rewards", Some(2)));
    assert_eq!(result_batch().first_non_finite(), None);

    let mut request = request_batch();
    request.thetas[16] = f64::INFINITY;
    let found = request
        .first_non_finite()
        .expect("infinite thetas[16] is reported");
    assert_eq!(
        (found.field, found.index, found.value),
        ("thetas", Some(16), f64::INFINITY)
    );
    // The contexts come first on the wire and are reported first.
    request.contexts[5] = f64::NEG_INFINITY;
    let found = request.first_non_finite().expect("contexts[5] is reported");
    assert_eq!(
        (found.field, found.index, found.value),
        ("contexts", Some(5), f64::NEG_INFINITY)
    );
    assert_eq!(request_batch().first_non_finite(), None);
    assert_eq!(EpisodeRetry::default().first_non_finite(), None);
}

/// The wire carries each sequence with its own count: per-episode fields whose lengths do not
/// agree (with the episodes, or with the dimensions) cross unchanged; rejecting them is the
/// nodes' check (nodes/src/convert.rs, which names the field).
#[test]
fn per_episode_fields_of_disagreeing_lengths_cross_unchanged() {
    let full = request_batch();
    for bad in [
        EpisodeRequestBatch {
            attempts: vec![0; 3],
            ..full.clone()
        },
        EpisodeRequestBatch {
            contexts: vec![0.5; 7],
            ..full.clone()
        },
        EpisodeRequestBatch {
            thetas: vec![0.5; 4 * 14 + 1],
            ..full.clone()
        },
        EpisodeRequestBatch {
            theta_dim: 13,
            ..full.clone()
        },
        EpisodeRequestBatch {
            episodes: vec![],
            ..full.clone()
        },
    ] {
        roundtrip(bad);
    }
    let full = result_batch();
    for bad in [
        EpisodeResultBatch {
            rewards: vec![1.0; 5],
            ..full.clone()
        },
        EpisodeResultBatch {
            successes: vec![true],
            ..full.clone()
        },
        EpisodeResultBatch {
            episodes: vec![7; 9],
            ..full.clone()
        },
    ] {
        roundtrip(bad);
    }
}

/// The fields named by the rejections of every cut of `bytes` (each cut must be rejected).
fn named_by_cuts<T: serde::de::DeserializeOwned + std::fmt::Debug>(bytes: &[u8]) -> Vec<String> {
    let mut names = Vec::new();
    for cut in 4..bytes.len() {
        let e = decode::<T>(&bytes[..cut]).expect_err("a cut message is rejected");
        let sprl_msgs::CdrError::Field { field, len, .. } = e else {
            panic!("the cut at {cut} is not a field error: {e}");
        };
        assert_eq!(len, cut);
        if !names.contains(&field) {
            names.push(field);
        }
    }
    names
}

/// A sequence holding fewer elements than its count says (the message cut inside it, or the
/// count overstated) is rejected, naming the sequence and the missing element.
#[test]
fn sequences_shorter_than_their_count_are_rejected_by_field() {
    let names = named_by_cuts::<EpisodeRequestBatch>(&encode(&request_batch()).unwrap());
    for field in [
        "episodes[0]",
        "episodes[3]",
        "attempts[3]",
        "contexts[7]",
        "thetas[0]",
        "thetas[55]",
    ] {
        assert!(names.iter().any(|n| n == field), "{field} not in {names:?}");
    }
    let names = named_by_cuts::<EpisodeResultBatch>(&encode(&result_batch()).unwrap());
    for field in [
        "episodes[3]",
        "rewards[0]",
        "rewards[3]",
        "successes[3]",
        "worker",
    ] {
        assert!(names.iter().any(|n| n == field), "{field} not in {names:?}");
    }

    // thetas, a request batch's last field, counted one more than it holds: its count is
    // followed by 4 bytes of padding (to 8) and the 56 values.
    let mut bytes = encode(&request_batch()).unwrap();
    let count = bytes.len() - 4 * 14 * 8 - 4 - 4;
    assert_eq!(&bytes[count..count + 4], &(4u32 * 14).to_le_bytes());
    bytes[count..count + 4].copy_from_slice(&(4u32 * 14 + 1).to_le_bytes());
    let text = decode::<EpisodeRequestBatch>(&bytes)
        .unwrap_err()
        .to_string();
    assert!(text.contains("field `thetas[56]`"), "{text}");
    // Counted one less, the last value is ignored as padding would be: a batch one theta
    // short, which the nodes reject (thetas has 55 values, expected 56).
    bytes[count..count + 4].copy_from_slice(&(4u32 * 14 - 1).to_le_bytes());
    let short: EpisodeRequestBatch = decode(&bytes).unwrap();
    assert_eq!(short.thetas[..], request_batch().thetas[..4 * 14 - 1]);

    // successes counted five for four flags: the worker's length after them is read as the
    // fifth flag, and 20 is not a boolean.
    let mut bytes = encode(&result_batch()).unwrap();
    let worker = 4 + "/sprl/environment_2".len() + 1;
    let count = bytes.len() - worker - 4 - 4;
    assert_eq!(&bytes[count..count + 4], &4u32.to_le_bytes());
    bytes[count..count + 4].copy_from_slice(&5u32.to_le_bytes());
    let text = decode::<EpisodeResultBatch>(&bytes)
        .unwrap_err()
        .to_string();
    assert!(text.contains("field `successes[4]`"), "{text}");
}

#[test]
fn episode_result_batch_has_the_ros2_wire_layout() {
    let message = EpisodeResultBatch {
        run_id: "ab".into(),
        iteration: -3,
        episodes: vec![258, 7, 9],
        rewards: vec![1.5, -2.0, 0.25],
        successes: vec![true, false, true],
        worker: "w".into(),
    };
    let mut expected = vec![0x00, 0x01, 0x00, 0x00];
    // string run_id: length including the NUL, bytes, NUL, then 1 byte of padding to 4.
    expected.extend([3, 0, 0, 0, b'a', b'b', 0, 0]);
    expected.extend((-3i64).to_le_bytes()); // iteration, offset 8 (8-aligned)
    expected.extend(3u32.to_le_bytes()); // episodes: the count at offset 16
    for e in [258u32, 7, 9] {
        expected.extend(e.to_le_bytes()); // offsets 20, 24, 28
    }
    expected.extend(3u32.to_le_bytes()); // rewards: the count at offset 32
    expected.extend([0, 0, 0, 0]); // padding to 8
    for r in [1.5f64, -2.0, 0.25] {
        expected.extend(r.to_le_bytes()); // offsets 40, 48, 56
    }
    expected.extend(3u32.to_le_bytes()); // successes: the count at offset 64
    expected.extend([1, 0, 1]); // offsets 68 to 70
    expected.push(0); // padding to 4 for the string length
    expected.extend([2, 0, 0, 0, b'w', 0]); // worker
    assert_eq!(encode(&message).unwrap(), expected);
}

#[test]
fn episode_request_batch_has_the_ros2_wire_layout() {
    let message = EpisodeRequestBatch {
        run_id: "abc".into(),
        iteration: 5,
        episodes: vec![4],
        attempts: vec![1],
        context_dim: 2,
        theta_dim: 1,
        contexts: vec![0.5, -4.0],
        thetas: vec![3.0],
    };
    let mut expected = vec![0x00, 0x01, 0x00, 0x00];
    expected.extend([4, 0, 0, 0, b'a', b'b', b'c', 0]); // run_id, no padding
    expected.extend(5i64.to_le_bytes()); // iteration, offset 8
    expected.extend(1u32.to_le_bytes()); // episodes: the count at offset 16
    expected.extend(4u32.to_le_bytes());
    expected.extend(1u32.to_le_bytes()); // attempts: the count at offset 24
    expected.extend(1u32.to_le_bytes());
    expected.extend(2u32.to_le_bytes()); // context_dim, offset 32
    expected.extend(1u32.to_le_bytes()); // theta_dim, offset 36
    expected.extend(2u32.to_le_bytes()); // contexts: the count at offset 40
    expected.extend([0, 0, 0, 0]); // padding to 8
    expected.extend(0.5f64.to_le_bytes()); // offset 48
    expected.extend((-4.0f64).to_le_bytes());
    expected.extend(1u32.to_le_bytes()); // thetas: the count at offset 64
    expected.extend([0, 0, 0, 0]); // padding to 8
    expected.extend(3.0f64.to_le_bytes()); // offset 72
    assert_eq!(encode(&message).unwrap(), expected);
}

#[test]
fn truncated_or_foreign_bytes_are_rejected() {
    let bytes = encode(&EpisodeRetry {
        run_id: run(),
        iteration: 1,
        episodes: vec![1, 2, 3],
    })
    .unwrap();
    assert!(decode::<EpisodeRetry>(&bytes[..2]).is_err());
    assert!(decode::<EpisodeRetry>(&bytes[..bytes.len() - 3]).is_err());
    let mut pl_cdr = bytes.clone();
    pl_cdr[1] = 0x03; // PL_CDR_LE: not what these topics carry
    assert!(decode::<EpisodeRetry>(&pl_cdr).is_err());
}
