# reacher-obstacle-authors: the modified reacher as in the authors' published code
# (psclklnk/self-paced-rl, sprl/envs/reach_avoid.py, sprl/util/gym_envs/reach_avoid.py):
# reward 10 (2 exp(-d_T) - 1e-2 sum ||a||^2) = 20 exp(-d_T) - 0.1 sum ||a||^2, 50 episodes per
# iteration, linear policy features, automatic alpha (p = 0.15, offset 90, cap 5), KL-bounded
# refits, a buffer of the last 10 iterations pre-filled from the initial distributions, and
# their lower bound 3e-5 on the context variances, applied after a refit while the KL
# estimate of that update (mean over the buffered contexts of log mu~_i - log mu) exceeds 20
# (reach_avoid.py: lower_variance_bound, kl_div_thresh; run_experiment.py,
# sprl_iteration_function). Same arm, obstacles and basis as reacher-obstacle.
curriculum:
  ros__parameters:
    episodes_per_iteration: 50
    sampling_retries: 100
    context:
      names: [obstacle_a_half_length, obstacle_b_half_length]
      lower: [0.01, 0.01]
      upper: [0.09, 0.09]
      initial_mean: [0.05, 0.05]
      initial_covariance: [0.0016, 0.0, 0.0, 0.0016]
      target_mean: [0.08, 0.08]
      target_covariance: [3.0e-6, 0.0, 0.0, 3.0e-6]
policy:
  ros__parameters:
    theta_dim: 40
    theta_lower: [-100.0]
    theta_upper: [100.0]
    initial_mean: [0.0]
    initial_variance: 4.0
    sampling_retries: 100
    features:
      kind: linear
environment:
  ros__parameters:
    env: reacher-obstacle
    steps: 150
    basis_functions: 20
    basis_offset: 0.2
    basis_width: 0.03
    kappa: 20.0
    nu: 0.1
    action_scale: 0.05
    # share of the commanded displacement MuJoCo's lagging gripper covers per step (REACH_AVOID_FOLLOW: the authors' reach-avoid model, measured; see envs/src/reacher/mod.rs)
    follow_fraction: 0.68
    success_distance: 0.05
    hold_height: 0.5
    hold_gain: 2.0
    stop_at_goal: true
    ik:
      damping: 0.1
      iterations: 10
      tolerance: 1.0e-4
update:
  ros__parameters:
    algorithm: sprl
    iterations: 400
    epsilon: 0.5
    buffer_iterations: 10
    prefill_buffer: true
    refit: kl-bounded
    policy_ridge: 1.0e-10
    value_ridge: 1.0e-5
    value_features:
      kind: rbf
      grid: [8, 8]
      lower: [0.01, 0.01]
      upper: [0.09, 0.09]
      bandwidth: [800.0, 800.0]
    alpha:
      mode: auto
      share: 0.15
      offset: 90
      cap: 5.0
    # the authors' lower_variance_bound [3e-5, 3e-5] and kl_div_thresh 20 (reach_avoid.py)
    context_variance_floor:
      lower: [3.0e-5, 3.0e-5]
      kl_threshold: 20.0
    # sprl-kl-bound (chapter 7, docs/extensions.md): the automatic threshold, from the
    # automatic alpha's offset on 5 % of the KL estimate less per update, down to 0.1 nats
    target_bound:
      threshold:
        mode: auto
        share: 0.05
        offset: 90
        floor: 0.1
      multiplier_cap: 1.0e6
    # sprl-wasserstein (appendix A.7): weight alpha automatic with this setting's share and
    # offset
    wasserstein:
      alpha:
        mode: auto
        share: 0.15
        offset: 90
        cap: 1000.0
      epsilon_gamma: 1.0
      target_samples: 100
    evaluation:
      contexts: 100
      seed: 20190401
      # evaluation (100 target contexts, stochastic and greedy: 200 episodes) every 20th iteration and at the last; every iteration would quintuple the cost of a run with 50 episodes per iteration (our choice)
      every: 20
