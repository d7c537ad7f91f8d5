# reacher: thesis 5.2, the 3-D reacher (FetchReach) with a 7-joint Fetch-like arm on Rapier.
# Thesis: 50 steps, L = 10 basis functions (theta in R^{10x3}), kappa 10, nu 1e-2, success
# distance 0.05, M = 100 episodes per iteration, linear policy features, the "Reacher" alpha
# schedule of table A.1. Goals uniform in [1.19, 1.49] x [0.60, 0.90] x [0.38, 0.68] (thesis);
# the Gaussian curriculum approximates that uniform the way the authors' code approximates its
# uniform boxes (reach_avoid.py, point_mass.py, ball_in_a_cup.py: N(centre, diag(half-width^2))),
# and the initial distribution equals the target (thesis: "initially wide"). Not in the thesis,
# our choices: 120 iterations (table A.1 stops at 100, "x" from 140), epsilon 0.5 (the authors'
# reach-avoid value), the initial policy N(0, 0.25 I) (total displacement std about 0.4 m per axis,
# covering the goal box), theta bounds +-10 (actions are clipped at +-1), and a 4 x 4 x 4 RBF value
# grid. Basis centres and width as in the authors' det_promp.py. Read by `sprl train` and by the
# four nodes.
curriculum:
  ros__parameters:
    episodes_per_iteration: 100
    sampling_retries: 100
    context:
      names: [goal_x, goal_y, goal_z]
      lower: [1.19, 0.6, 0.38]
      upper: [1.49, 0.9, 0.68]
      initial_mean: [1.34, 0.75, 0.53]
      initial_covariance: [0.0225, 0.0, 0.0, 0.0, 0.0225, 0.0, 0.0, 0.0, 0.0225]
      target_mean: [1.34, 0.75, 0.53]
      target_covariance: [0.0225, 0.0, 0.0, 0.0, 0.0225, 0.0, 0.0, 0.0, 0.0225]
policy:
  ros__parameters:
    theta_dim: 30
    theta_lower: [-10.0]
    theta_upper: [10.0]
    initial_mean: [0.0]
    initial_variance: 0.25
    sampling_retries: 100
    features:
      kind: linear
environment:
  ros__parameters:
    env: reacher
    steps: 50
    basis_functions: 10
    basis_offset: 0.2
    basis_width: 0.06
    kappa: 10.0
    nu: 0.01
    action_scale: 0.05
    # share of the commanded displacement MuJoCo's lagging gripper covers per step (FETCH_REACH_FOLLOW: gym FetchReach, measured; see envs/src/reacher/mod.rs)
    follow_fraction: 0.66
    success_distance: 0.05
    ik:
      damping: 0.1
      iterations: 10
      tolerance: 1.0e-4
update:
  ros__parameters:
    algorithm: sprl
    iterations: 120
    epsilon: 0.5
    buffer_iterations: 10
    prefill_buffer: true
    refit: kl-bounded
    policy_ridge: 1.0e-6
    value_ridge: 1.0e-5
    value_features:
      kind: rbf
      grid: [4, 4, 4]
      lower: [1.19, 0.6, 0.38]
      upper: [1.49, 0.9, 0.68]
      bandwidth: [200.0, 200.0, 200.0]
    alpha:
      mode: steps
      iterations: [0, 30, 70, 100]
      values: [1.0e-5, 1.0e-3, 1.0e-2, 0.1]
    evaluation:
      contexts: 100
      seed: 20190401
      # evaluation (100 target contexts, stochastic and greedy: 200 episodes) every 10th iteration and at the last; every iteration would triple the cost of a run (our choice; the thesis plots every iteration)
      every: 10
