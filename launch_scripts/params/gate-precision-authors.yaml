# gate-precision-authors: the gate as in the authors' published code (psclklnk/self-paced-rl, sprl/envs/gate.py):
# reward 100 + max(-100, 10 exp(-min(300, ||s_T||)) - 1e-4 sum ||a||^2), noise std 0.05,
# theta in R^16 (the last two entries unused), automatic alpha, KL-bounded refits (A.6),
# a buffer of the last 10 iterations pre-filled from the initial distributions.
curriculum:
  ros__parameters:
    episodes_per_iteration: 100
    sampling_retries: 100
    context:
      names: [gate_x, gate_half_width]
      lower: [-5.0, 0.1]
      upper: [5.0, 0.5]
      initial_mean: [0.0, 0.25]
      initial_covariance: [7.0, 0.0, 0.0, 0.003]
      target_mean: [-4.0, 0.2]
      target_covariance: [0.1, 0.0, 0.0, 0.001]
policy:
  ros__parameters:
    theta_dim: 16
    theta_lower: [-10.0]
    theta_upper: [10.0]
    initial_mean: [0.0]
    initial_variance: 100.0
    sampling_retries: 100
    features:
      kind: linear
environment:
  ros__parameters:
    env: gate
    theta_dim: 16
    reward: authors
    noise_std: 0.05
    steps: 100
    dt: 0.05
update:
  ros__parameters:
    algorithm: sprl
    iterations: 350
    epsilon: 0.4
    buffer_iterations: 10
    prefill_buffer: true
    refit: kl-bounded
    policy_ridge: 1.0e-10
    value_ridge: 1.0e-5
    value_features:
      kind: rbf
      grid: [10, 5]
      lower: [-5.0, 0.1]
      upper: [5.0, 0.5]
      bandwidth: [0.6, 150.0]
    alpha:
      mode: auto
      share: 0.02
      offset: 140
      cap: 2.5
    evaluation:
      contexts: 100
      seed: 20190401
      every: 1
