# reacher-obstacle: thesis 5.3, the modified reacher: move the gripper along the table past four
# box obstacles to the goal; the context is the half-lengths of the two obstacles that vary.
# Thesis: L = 20 basis functions (theta in R^{20x2}), kappa 20, nu 1e-2, M = 100 episodes per
# iteration, RBF policy features ("RBF features in the third [environment]", same grid as the
# value features), the "Modified Reacher" alpha schedule of table A.1. As in the authors' code
# (reach_avoid.py), where the thesis is silent: 150 steps, height held at 0.5, context bounds
# [0.01, 0.09]^2, initial N(0.05, diag(0.04^2)), target N([0.08, 0.08], diag(3e-6)), theta
# bounds +-100, initial policy N(0, 4 I), epsilon 0.5, 400 iterations, an 8 x 8 RBF value grid
# with kernel factors 800. Read by `sprl train` and by the four nodes.
curriculum:
  ros__parameters:
    episodes_per_iteration: 100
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
      kind: rbf
      grid: [8, 8]
      lower: [0.01, 0.01]
      upper: [0.09, 0.09]
      bandwidth: [800.0, 800.0]
environment:
  ros__parameters:
    env: reacher-obstacle
    steps: 150
    basis_functions: 20
    basis_offset: 0.2
    basis_width: 0.03
    kappa: 20.0
    nu: 0.01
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
    policy_ridge: 1.0e-6
    value_ridge: 1.0e-5
    value_features:
      kind: rbf
      grid: [8, 8]
      lower: [0.01, 0.01]
      upper: [0.09, 0.09]
      bandwidth: [800.0, 800.0]
    alpha:
      mode: steps
      iterations: [0, 30, 70, 100, 140, 180, 210, 240, 260, 300]
      values: [0.0, 0.0, 0.0, 5.0e-13, 8.0e-13, 1.0e-12, 2.0e-12, 3.0e-12, 7.0e-12, 1.0e-10]
    evaluation:
      contexts: 100
      seed: 20190401
      # evaluation (100 target contexts, stochastic and greedy: 200 episodes) every 20th iteration and at the last; every iteration would triple the cost of a run (our choice; the thesis plots every iteration)
      every: 20
