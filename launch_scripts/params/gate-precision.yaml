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
    # sprl-kl-bound (chapter 7, docs/extensions.md): KL(mu~ || mu) <= kappa_i instead of the
    # penalty; a step table at about the pace SPRL's penalty moves the distribution (seed 1:
    # KL 105 at 160, 44 at 200, 4.3 at 240, 0.4 at 260); unreachable thresholds are relaxed
    # to the nearest reachable at eta_t = multiplier_cap
    target_bound:
      threshold:
        mode: steps
        iterations: [0, 150, 175, 200, 225, 250, 275, 300]
        values: [.inf, 100.0, 60.0, 30.0, 10.0, 2.0, 0.5, 0.1]
      multiplier_cap: 1.0e6
    # sprl-wasserstein (appendix A.7, docs/extensions.md): the transport cost under the
    # box-scaled Euclidean metric; a step table like this setting's alpha, its values such
    # that alpha W is about what SPRL's alpha KL is where its steps begin (seed 1: 0.1 x 125
    # at 150, 2.5 x 44 at 200, against W about 0.45 and 0.3)
    wasserstein:
      alpha:
        mode: steps
        iterations: [0, 150, 200]
        values: [0.0, 30.0, 300.0]
      epsilon_gamma: 1.0
      target_samples: 100
    evaluation:
      contexts: 100
      seed: 20190401
      every: 1
