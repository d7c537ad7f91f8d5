# gate-precision: thesis 5.1, the "precision" setting of the gate environment.
# Thesis dynamics and reward (kappa 100, nu 1e-4, clipped at -100, noise N(0, 1e-3 I)) and the
# step alpha schedule of table A.1; distributions, bounds, features, epsilon and iteration
# counts as in the authors' code (shared/NOTES.md). Read by `sprl train` and by the four nodes.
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
    theta_dim: 14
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
    reward: thesis
    noise_std: 0.0316227766016838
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
      mode: steps
      iterations: [0, 80, 150, 200]
      values: [0.0, 1.0e-6, 0.1, 2.5]
    evaluation:
      contexts: 100
      seed: 20190401
      every: 1
