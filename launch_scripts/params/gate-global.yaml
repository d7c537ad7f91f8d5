# gate-global: thesis 5.1, the "global" setting of the gate environment.
# Thesis dynamics and reward (kappa 100, nu 1e-4, clipped at -100, noise N(0, 1e-3 I)) and the
# step alpha schedule of table A.1 ("Gate - Global"); distributions, bounds, features, epsilon and iteration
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
      target_mean: [0.0, 0.25]
      target_covariance: [7.0, 0.0, 0.0, 0.003]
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
    iterations: 600
    epsilon: 0.25
    buffer_iterations: 10
    prefill_buffer: true
    refit: kl-bounded
    policy_ridge: 1.0e-10
    value_ridge: 1.0e-5
    value_features:
      kind: rbf
      grid: [10, 5]
      lower: [-5.0, 0.1]
      upper: [5.0, 1.0]
      bandwidth: [0.6, 150.0]
    alpha:
      mode: steps
      iterations: [0, 120, 200, 300, 350, 400, 450, 500]
      values: [0.0, 0.05, 2.5, 50.0, 500.0, 1.0e4, 1.0e5, 1.0e6]
    # sprl-kl-bound (chapter 7, docs/extensions.md): a step table at about the pace SPRL's
    # penalty brings the distribution back (seed 1: KL 2.9 at 200, 1.1 at 240, 0.45 at 280)
    target_bound:
      threshold:
        mode: steps
        iterations: [0, 200, 225, 250, 275, 300, 350]
        values: [.inf, 2.0, 1.0, 0.5, 0.2, 0.1, 0.05]
      multiplier_cap: 1.0e6
    # sprl-wasserstein (appendix A.7): a step table like this setting's alpha, alpha W about
    # SPRL's alpha KL where its large steps begin (seed 1: 2.5 x 2.9 at 200, 50 x 0.14 at 300)
    wasserstein:
      alpha:
        mode: steps
        iterations: [0, 200, 300]
        values: [0.0, 50.0, 500.0]
      epsilon_gamma: 1.0
      target_samples: 100
    evaluation:
      contexts: 100
      seed: 20190401
      every: 1
