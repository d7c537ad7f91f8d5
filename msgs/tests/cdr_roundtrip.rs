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

#[test]
fn every_message_round_trips() {
    roundtrip(ContextBatch {
        run_id: run(),
        iteration: -9,
        dim: 2,
        contexts: vec![-4.0, 0.2, 1.0 / 3.0, 0.1, f64::MIN_POSITIVE, 0.5],
    });
    roundtrip(EpisodeRequest {
        run_id: run(),
        iteration: 4,
        episode: 99,
        context: vec![-4.0, 0.2],
        theta: (0..14).map(|i| f64::from(i) * 0.7 - 3.0).collect(),
        attempt: 2,
    });
    roundtrip(EpisodeResult {
        run_id: run(),
        iteration: 349,
        episode: 0,
        reward: -100.0,
        success: true,
        worker: "/sprl/environment_2".into(),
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
    let message = EpisodeResult {
        run_id: run(),
        iteration: 1,
        episode: 2,
        reward: f64::NAN,
        success: false,
        worker: String::new(),
    };
    let back: EpisodeResult = decode(&encode(&message).unwrap()).unwrap();
    assert_eq!(back.reward.to_bits(), f64::NAN.to_bits());
    let found = back.first_non_finite().expect("NaN reward is reported");
    assert_eq!((found.field, found.index), ("reward", None));

    let request = EpisodeRequest {
        run_id: run(),
        theta: vec![0.0, 1.0, f64::INFINITY],
        ..Default::default()
    };
    let found = request
        .first_non_finite()
        .expect("infinite theta[2] is reported");
    assert_eq!(
        (found.field, found.index, found.value),
        ("theta", Some(2), f64::INFINITY)
    );
    assert_eq!(EpisodeRetry::default().first_non_finite(), None);
}

#[test]
fn episode_result_has_the_ros2_wire_layout() {
    let message = EpisodeResult {
        run_id: "ab".into(),
        iteration: -3,
        episode: 258,
        reward: 1.5,
        success: true,
        worker: "w".into(),
    };
    let mut expected = vec![0x00, 0x01, 0x00, 0x00];
    // string run_id: length including the NUL, bytes, NUL, then 1 byte of padding to 4.
    expected.extend([3, 0, 0, 0, b'a', b'b', 0, 0]);
    expected.extend((-3i64).to_le_bytes()); // iteration, offset 8 (8-aligned)
    expected.extend(258u32.to_le_bytes()); // episode, offset 16
    expected.extend([0, 0, 0, 0]); // padding to 8
    expected.extend(1.5f64.to_le_bytes()); // reward, offset 24
    expected.push(1); // success, offset 32
    expected.extend([0, 0, 0]); // padding to 4 for the string length
    expected.extend([2, 0, 0, 0, b'w', 0]); // worker
    let bytes = encode(&message).unwrap();
    assert_eq!(bytes, expected);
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
