# What the update of one iteration found and did (thesis 4.3, algorithm 2): the multipliers, the
# rewards and successes of the training episodes and of an evaluation on the target distribution,
# and where the context distribution stands. Published by the update node after each update;
# latched (transient-local, depth 1). The new distributions are on the policy and
# context_distribution topics; the sample weights on weights.

# Identifies the run; messages of other runs are rejected.
string run_id
# The iteration i whose episodes this update used (0-based).
int64 iteration
# The number of iterations of the run; iteration = iterations - 1 is the last.
uint32 iterations
# The algorithm ("sprl" or "creps").
string algorithm
# The KL bound epsilon used in this update.
float64 epsilon
# The alpha tau(i) used in this update (0 for C-REPS).
float64 alpha
# The policy multiplier eta_p found by the dual minimisation.
float64 eta_p
# The context multiplier eta_mu found by the dual minimisation (0 for C-REPS, which has none).
float64 eta_mu
# The mean reward of this iteration's training episodes.
float64 mean_reward
# The fraction of this iteration's training episodes that succeeded (0 to 1).
float64 success_rate
# The mean reward over the whole sample buffer of the update.
float64 buffer_mean_reward
# Whether this update was followed by an evaluation; if not, the three eval fields are 0.
bool evaluated
# The mean reward of the evaluation episodes (contexts from the target distribution, theta sampled).
float64 eval_reward
# The fraction of evaluation episodes that succeeded (0 to 1).
float64 eval_success
# The fraction of evaluation episodes that succeeded with theta at the policy mean (0 to 1).
float64 greedy_success
# KL(mu_{i+1} || mu) from the new context distribution to the target (nats).
float64 kl_to_target
# The differential entropy of the new context distribution (nats).
float64 context_entropy
# The differential entropy of the new policy's Gaussian (nats).
float64 policy_entropy
# The value of the dual at its minimum.
float64 dual_value
# The iterations the dual minimisation took.
uint32 dual_iterations
# KL of the normalised policy weights from uniform (nats).
float64 policy_weights_kl
# KL of the normalised context weights from uniform (nats; 0 for C-REPS).
float64 context_weights_kl
# The multiplier of the KL-bounded refit (appendix A.6; 0 when the plain fit was within the bound).
float64 refit_eta
# The KL of the refit distribution from the old one.
float64 refit_kl
# Whether the refit's multiplier search hit its cap.
bool refit_capped
